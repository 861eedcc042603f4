"""The host side: single runs and sweeps, checkpoints, signals, run folders, grids and
their tables (imports mjxher.core)."""
