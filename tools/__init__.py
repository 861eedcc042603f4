"""Tools, not benchmarks: transfer and motion checks, reference makers, scripted policies."""
