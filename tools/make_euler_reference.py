"""PyBullet's quaternion-to-Euler conversion on fixed quaternions, for the parity test.

    python -m tools.make_euler_reference --out tests/reference/pybullet_euler.npz

panda-gym reports an object's orientation as `pybullet.getEulerFromQuaternion`;
`envs.panda_push.euler_from_quaternion` must give the same angles. pybullet is a tool
here, not a dependency, so the test reads this file. Writes `quat` (w, x, y, z; 200
unit quaternions: two exactly at pitch +-90 degrees, two near it, the rest random) and
`euler` (PyBullet's roll, pitch, yaw of each).
"""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import tyro


@dataclasses.dataclass
class Args:
    out: Path = Path("tests/reference/pybullet_euler.npz")
    """Where the npz file goes."""
    count: int = 200
    """How many quaternions."""


def quaternions(count: int) -> np.ndarray:
    """Unit quaternions (w, x, y, z); rows 0-3 at or near pitch +-90 degrees, where
    the conversion changes branch."""
    quat = np.random.default_rng(0).normal(size=(count, 4))
    quat[:2] = [[0.5, 0.5, 0.5, -0.5], [0.5, -0.5, -0.5, -0.5]]  # exactly +-90 degrees
    quat[2:4] = [[np.cos(0.7), 0.1, np.sin(0.7), 0.0], [np.cos(0.7), 0.0, -np.sin(0.7), 0.1]]
    return quat / np.linalg.norm(quat, axis=1, keepdims=True)


def main(args: Args) -> None:
    import pybullet

    quat = quaternions(args.count)
    euler = np.array([pybullet.getEulerFromQuaternion([x, y, z, w]) for w, x, y, z in quat])
    np.savez_compressed(args.out, quat=quat, euler=euler)
    print(f"wrote {args.out}: {len(quat)} quaternions")


if __name__ == "__main__":
    main(tyro.cli(Args))
