"""For the object-task tests (push, slide, pick and place): their MJX hand is panda.xml's
hand on the closed-form arm's grasp site. Their scripted policies and C MuJoCo episodes
are in tools/object_tasks/."""

import mujoco
import numpy as np

from envs.panda import MODEL_PATH as REACH_MODEL_PATH


def assert_hand_is_reach_hand(model: mujoco.MjModel) -> None:
    """`model`'s hand (body "ee" and everything below it) is panda.xml's welded hand and
    fingers: its mass, and its centre of mass above the grasp site with the hand
    pointing down; three world-axis slides at the grasp site come first in qpos."""
    reach = mujoco.MjModel.from_xml_path(str(REACH_MODEL_PATH))
    hand, ee = reach.body("hand"), model.body("ee")
    np.testing.assert_allclose(model.body_subtreemass[ee.id], hand.mass[0], rtol=1e-12)
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    offset = hand.ipos - reach.site("grasp").pos  # hand frame: z toward the fingers
    np.testing.assert_allclose(data.subtree_com[ee.id], offset * [1, -1, -1], atol=1e-4)
    np.testing.assert_allclose(model.site("grasp").pos, 0.0)
    assert model.site("grasp").bodyid == ee.id
    slides = [model.jnt_type[j] == mujoco.mjtJoint.mjJNT_SLIDE for j in range(3)]
    assert all(slides) and np.allclose(model.jnt_axis[:3], np.eye(3))
    assert list(model.jnt_bodyid[:3]) == [ee.id] * 3
