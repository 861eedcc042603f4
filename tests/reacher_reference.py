"""Gymnasium's Reacher-v5 trajectories that the Reacher tests replay (MuJoCo's C library,
float64): the shared file's 64 episodes and the 512 that
tools/make_reacher_reference.py made, 340 of them driving joint1 into its limit
(at up to 43 rad/s)."""

from pathlib import Path

import numpy as np

REFERENCE_DIR = Path(__file__).parent / "reference"
REFERENCES = (REFERENCE_DIR / "reacher_v5_traj.npz", REFERENCE_DIR / "reacher_v5_set.npz")
FIELDS = ("qpos0", "qvel0", "actions", "observations", "fingertip_xy", "dense_reward")
EPISODES = 576


def load_references() -> dict:
    """Every reference episode, each field read once (an npz decompresses per access)."""
    files = [np.load(path) for path in REFERENCES]
    reference = {key: np.concatenate([f[key] for f in files]) for key in FIELDS}
    assert len(reference["qpos0"]) == EPISODES
    return reference
