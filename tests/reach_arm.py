"""For the object-task tests (push, slide, pick and place): their arm is the reach task's.
Their scripted policies and C MuJoCo episodes are in tools/object_tasks/."""

import mujoco
import numpy as np

from envs.panda import MODEL_PATH as REACH_MODEL_PATH
from envs.panda_push import N_ARM

ARM_LINKS = ("link0", *(f"link{i}" for i in range(1, 8)))


def assert_arm_is_reach_arm(model, hand=True, armature=True) -> mujoco.MjModel:
    """`model`'s arm is panda.xml's (returned): the links' bodies (with `hand`, the
    hand's too), the joints' ranges, the motors (with `armature`, the joints' armature),
    the grasp site and the timestep."""
    reach = mujoco.MjModel.from_xml_path(str(REACH_MODEL_PATH))
    for name in (*ARM_LINKS, "hand") if hand else ARM_LINKS:
        a, b = reach.body(name), model.body(name)
        for field in ("pos", "quat", "mass", "inertia", "ipos", "iquat"):
            np.testing.assert_allclose(getattr(a, field), getattr(b, field), err_msg=name)
    np.testing.assert_allclose(reach.jnt_range, model.jnt_range[:N_ARM])
    motors = ("actuator_ctrlrange", "actuator_gainprm", "actuator_biasprm")
    for field in (*motors, "dof_armature") if armature else motors:
        np.testing.assert_allclose(getattr(reach, field), getattr(model, field)[: reach.nu])
    np.testing.assert_allclose(reach.site("grasp").pos, model.site("grasp").pos)
    assert model.opt.timestep == reach.opt.timestep
    return reach
