"""The compiled core: settings, HER, the buffer, SAC and the trainer (imports envs, never
mjxher.host or mjxher.trained)."""
