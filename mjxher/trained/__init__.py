"""What reads a trained run: eval, export, the NumPy policy, plots and videos (imports
mjxher.host and mjxher.core)."""
