"""The closed-form Reacher against MuJoCo's C library and against the MJX Reacher.

Its trajectories against Gymnasium's are in test_reacher_env.py, beside the MJX ones.
"""

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from fresh_process import run_script
from reacher_reference import load_references

from envs import make_env
from envs.reacher import MODEL_PATH
from envs.reacher_analytic import ArmParameters

# float64 needs its own process: the suite runs in float32.
ACCELERATION_SCRIPT = """
import json
import jax.numpy as jnp, mujoco, numpy as np
from envs import make_env
env = make_env("reacher-analytic")
model, data = env.mj_model, mujoco.MjData(env.mj_model)
rng = np.random.default_rng(0)
worst, limited = 0.0, 0
for _ in range(2000):
    # angles beyond joint1's limit of +-3 rad too, so that the limit is often active
    q, v, ctrl = rng.uniform(-3.2, 3.2, 2), rng.uniform(-30, 30, 2), rng.uniform(-1.2, 1.2, 2)
    data.qpos[:] = np.concatenate([q, rng.uniform(-0.2, 0.2, 2)])
    data.qvel[:] = np.concatenate([v, np.zeros(2)])
    data.ctrl[:] = ctrl
    mujoco.mj_forward(model, data)
    limited += data.nefc > 0
    torque = env.arm.gear * np.clip(ctrl, -1, 1)
    ours = np.asarray(env.acceleration(jnp.asarray(q), jnp.asarray(v), jnp.asarray(torque)))
    scale = max(1.0, np.abs(data.qacc[:2]).max())
    worst = max(worst, float(np.abs(ours - data.qacc[:2]).max() / scale))
    assert np.all(data.qacc[2:] == 0)
print(json.dumps({"error": worst, "limited": int(limited)}))
"""


def test_accelerations_match_mujoco_c_with_and_without_the_limit():
    """2,000 random states, 132 with joint1 past its limit: MuJoCo's forward dynamics
    with the MJCF's solver settings (one Newton step from the unconstrained
    acceleration, exact for one scalar constraint) against the closed form, float64."""
    result = run_script(ACCELERATION_SCRIPT, JAX_ENABLE_X64="1")
    print("max relative acceleration error", result)
    assert result["limited"] > 100
    assert result["error"] < 1e-12


@pytest.mark.slow  # both backends' float32 episodes are held to Gymnasium's in test_reacher_env
def test_follows_the_mjx_reacher_in_float32(reacher):
    """Random-policy episodes from the same resets: the two backends agree as closely
    as float32 lets two orders of arithmetic agree (measured: 5.5e-5, the fingertip
    6.3e-7; each leaves Gymnasium's reference by up to ~2e-4 in float32), and give the
    same sparse rewards."""
    analytic = make_env("reacher-analytic")

    def episodes(env, key):
        reset_key, action_key = jax.random.split(key)
        state = jax.vmap(env.reset)(jax.random.split(reset_key, 64))
        actions = jax.random.uniform(action_key, (50, 64, 2), minval=-1, maxval=1)

        def step(state, action):
            state = jax.vmap(env.step)(state, action)
            return state, (state.obs, state.reward)

        return jax.lax.scan(step, state, actions)[1]

    key = jax.random.PRNGKey(7)
    obs_mjx, reward_mjx = jax.jit(lambda k: episodes(reacher, k))(key)
    obs_ours, reward_ours = jax.jit(lambda k: episodes(analytic, k))(key)
    gap = np.abs(np.asarray(obs_ours) - np.asarray(obs_mjx))
    print(f"max gap: observations {gap.max():.1e}, fingertip part {gap[..., 8:].max():.1e}")
    np.testing.assert_allclose(obs_ours, obs_mjx, atol=5e-4)
    # the fingertip part (what the sparse reward reads) is far closer than velocities
    np.testing.assert_allclose(obs_ours[..., 8:], obs_mjx[..., 8:], atol=2e-5)
    assert float(jnp.mean(reward_ours == reward_mjx)) > 0.999


def test_the_fingertip_is_read_at_rk4s_last_stage_as_mujoco_leaves_it():
    """Why ArmState carries the fingertip: Gymnasium reads data.xpos after mj_step,
    which holds RK4's last stage (q + h v_3); the fingertip at the new q misses the
    reference by millimetres where the arm moves fast."""
    env = make_env("reacher-analytic")
    ref = load_references()

    def episode(qpos, qvel, actions):
        def step(state, action):
            state = env.step(state, action)
            return state, (state.pipeline_state.tip, env._tip(state.pipeline_state.qpos[:2]))

        return jax.lax.scan(step, env.reset_to(qpos, qvel), actions)[1]

    args = (jnp.asarray(ref[name], jnp.float32) for name in ("qpos0", "qvel0", "actions"))
    last_stage, new_q = jax.jit(jax.vmap(episode))(*args)
    error_last_stage = float(np.abs(np.asarray(last_stage) - ref["fingertip_xy"]).max())
    error_new_q = float(np.abs(np.asarray(new_q) - ref["fingertip_xy"]).max())
    print(f"fingertip error: last RK4 stage {error_last_stage:.1e}, new q {error_new_q:.1e}")
    assert error_last_stage < 1e-4 and error_new_q > 1e-3


def test_refuses_a_model_that_the_closed_form_does_not_describe():
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    model.jnt_axis[model.joint("joint1").id] = (0, 1, 0)  # the elbow no longer planar
    with pytest.raises(ValueError, match="planar two-link arm"):
        ArmParameters.from_model(model)
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    model.opt.integrator = mujoco.mjtIntegrator.mjINT_EULER
    with pytest.raises(ValueError, match="RK4"):
        ArmParameters.from_model(model)
    model = mujoco.MjModel.from_xml_path(str(MODEL_PATH))
    model.jnt_solimp[model.joint("joint1").id, :2] = (0.95, 0.9)  # dmin above dmax
    with pytest.raises(ValueError, match="solref/solimp"):
        ArmParameters.from_model(model)
