"""Where MuJoCo clamps an actuator's ctrl, for the envs that write its dynamics out."""

from __future__ import annotations

import mujoco
import numpy as np


def ctrl_bounds(model: mujoco.MjModel, actuators) -> tuple[np.ndarray, np.ndarray]:
    """Lower and upper ctrl bounds of `actuators` as MuJoCo applies them.

    MuJoCo clamps ctrl to ctrlrange only for a ctrl-limited actuator, and not at all
    with the clampctrl disable flag; elsewhere the bounds are infinite (MuJoCo ignores
    an unlimited actuator's ctrlrange, by default (0, 0)).
    """
    actuators = np.asarray(actuators)
    clamped = model.actuator_ctrllimited[actuators].astype(bool)
    if model.opt.disableflags & mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL:
        clamped[:] = False
    low = np.where(clamped, model.actuator_ctrlrange[actuators, 0], -np.inf)
    high = np.where(clamped, model.actuator_ctrlrange[actuators, 1], np.inf)
    return low, high
