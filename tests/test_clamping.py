"""ctrl_bounds against where MuJoCo's C library clamps ctrl, for both closed forms' models."""

import mujoco
import numpy as np
import pytest

from envs.clamping import ctrl_bounds
from envs.panda import MODEL_PATH as PANDA_MODEL
from envs.reacher import MODEL_PATH as REACHER_MODEL


def _unlimit_every_other(model):
    model.actuator_ctrllimited[::2] = 0  # MuJoCo then ignores their ctrlrange


def _disable_clamping(model):
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CLAMPCTRL


@pytest.mark.parametrize("path", [PANDA_MODEL, REACHER_MODEL], ids=["panda", "reacher"])
@pytest.mark.parametrize("edit", [None, _unlimit_every_other, _disable_clamping])
def test_ctrl_bounds_are_where_mujoco_clamps(path, edit):
    model = mujoco.MjModel.from_xml_path(str(path))
    if edit:
        edit(model)
    data = mujoco.MjData(model)
    rng = np.random.default_rng(0)
    low, high = model.actuator_ctrlrange.T
    data.qpos[:] = rng.uniform(-0.5, 0.5, model.nq)
    data.ctrl[:] = rng.uniform(low - 1, high + 1)  # past the range on both sides
    mujoco.mj_forward(model, data)
    bounds = ctrl_bounds(model, np.arange(model.nu))
    # at rest, an affine actuator on a joint gives gain ctrl + bias0 + bias1 q
    q = data.qpos[model.jnt_qposadr[model.actuator_trnid[:, 0]]]
    gain, bias = model.actuator_gainprm[:, 0], model.actuator_biasprm[:, :2]
    expected = gain * np.clip(data.ctrl, *bounds) + bias[:, 0] + bias[:, 1] * q
    np.testing.assert_allclose(data.actuator_force, expected, rtol=1e-12, atol=1e-12)
