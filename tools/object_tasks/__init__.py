"""The object tasks' scripted policies and their C MuJoCo episodes, for tests and benchmarks."""
