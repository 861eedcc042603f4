"""The closed-form Panda against MuJoCo's C library and against the MJX PandaReach.

Its behaviour as a task (reset pose, holding, 5 cm steps, the scripted policy) is in
test_panda_env.py, parametrized over both envs. It has no table: it equals the MJX env
only while the MJX env's fingers stay above the table top (their one contact), so the
comparisons with MJX keep to states and episodes that do (docs/PANDA.md says how
often the fingers reach it: under random actions and toward the goal box).
"""

import json

import jax
import jax.numpy as jnp
import mujoco
import numpy as np
import pytest
from fresh_process import run_script

from envs.panda import MODEL_PATH, PandaReach, arm_alone
from envs.panda_analytic import ArmDynamics, PandaReachAnalytic

# float64 needs its own process: the suite runs in float32.
DYNAMICS_SCRIPT = """
import json
import jax, jax.numpy as jnp, mujoco, numpy as np
from envs.panda import MODEL_PATH, arm_alone
from envs.panda_analytic import ArmDynamics

def errors(model, states):
    arm, data = ArmDynamics.from_model(model), mujoco.MjData(model)
    q, v, ctrl = (jnp.asarray(x) for x in states)

    def one(q, v, ctrl):  # one program for all of them: a compile costs more than a run
        qpos, qvel = arm.step(q, v, ctrl)
        return dict(
            M=jnp.stack([jnp.stack(row) for row in arm.mass_matrix(q)]),
            gravity=arm.gravity_force(q), bias=arm.coriolis(q, v) + arm.gravity_force(q),
            qacc=arm.acceleration(q, v, ctrl), qpos=qpos, qvel=qvel,
        )

    ours = jax.jit(jax.vmap(one))(q, v, ctrl)
    worst = dict.fromkeys(ours, 0.0)
    rel = lambda a, b: float(np.abs(np.asarray(a) - b).max() / max(1.0, np.abs(b).max()))
    for i in range(len(states[0])):
        data.qpos[:], data.qvel[:], data.ctrl[:] = states[0][i], 0, states[2][i]
        mujoco.mj_forward(model, data)  # at rest: qfrc_bias is gravity alone
        # what acts: gravity's bias force less what gravcomp (in qfrc_passive) cancels
        theirs = dict(gravity=data.qfrc_bias - data.qfrc_gravcomp)
        data.qvel[:] = states[1][i]
        mujoco.mj_forward(model, data)
        full = np.zeros((model.nv, model.nv))
        mujoco.mj_fullM(model, data, full)
        theirs.update(M=full, bias=data.qfrc_bias - data.qfrc_gravcomp, qacc=data.qacc.copy())
        mujoco.mj_step(model, data)
        theirs.update(qpos=data.qpos, qvel=data.qvel)
        for name, value in theirs.items():
            worst[name] = max(worst[name], rel(ours[name][i], value))
    return worst

model = arm_alone(mujoco.MjModel.from_xml_path(str(MODEL_PATH)))  # the table's contact off
rng = np.random.default_rng(0)
n = 300
low, high = model.jnt_range.T
torque = model.actuator_ctrlrange[:, 1]
# torques beyond the motors' range too, which MuJoCo clamps
states = (rng.uniform(low, high, (n, 7)), rng.uniform(-3, 3, (n, 7)),
          rng.uniform(-1.2 * torque, 1.2 * torque, (n, 7)))
result = {"panda": errors(model, states)}
# Every other code path at once (50 states): joint damping (implicit), ctrl past its
# range acting unclamped on every other motor, and half of gravity cancelled on every
# moving body (in the spec: MuJoCo skips gravcomp in a model compiled with none).
spec = mujoco.MjSpec.from_file(str(MODEL_PATH))
for body in spec.bodies:
    body.gravcomp = 0.0 if body.name in ("world", "link0") else 0.5
for joint, damping in zip(spec.joints, rng.uniform(0.5, 5.0, 7)):
    joint.damping = [damping, 0.0, 0.0]  # MjSpec: a 3-vector, dof_damping its first
for actuator in spec.actuators[::2]:
    actuator.ctrllimited = 0
result["damped, some ctrl unlimited, gravcomp 0.5"] = errors(
    arm_alone(spec.compile()), tuple(x[:50] for x in states))
print(json.dumps(result))
"""


@pytest.mark.slow  # a fresh x64 process; the float32 episodes below pin it to MJX in use
def test_dynamics_match_mujoco_c_in_float64():
    """300 random states (angles over the joint ranges, speeds to 3 rad/s, torques past
    the motors' range too): mass matrix, gravity, all bias forces, mj_forward's qacc
    and one mj_step, relative to max(1, |MuJoCo's|); and the same with joint damping,
    every other motor's ctrl unlimited and gravcomp 0.5 (50 states)."""
    result = run_script(DYNAMICS_SCRIPT, JAX_ENABLE_X64="1")
    print("max relative errors against MuJoCo C:", json.dumps(result, indent=1))
    for errors in result.values():
        assert max(errors.values()) < 1e-10, errors


BATCH = 64


@pytest.fixture(scope="module")
def envs():
    return PandaReach(), PandaReachAnalytic()


@pytest.fixture(scope="module")
def steps(envs):
    """Each env's batched step, compiled once for both tests (MJX's takes ~30 s)."""
    return tuple(jax.jit(jax.vmap(env.step)) for env in envs)


def _random_states(env, key, n):
    """States at random angles (within the joint ranges), speeds and goals."""
    q_key, v_key, goal_key = jax.random.split(key, 3)
    q = jax.random.uniform(q_key, (n, 7), minval=env._low, maxval=env._high)
    v = jax.random.uniform(v_key, (n, 7), minval=-1.0, maxval=1.0)
    goal = jax.random.uniform(
        goal_key, (n, 3), minval=jnp.asarray(env.goal_low), maxval=jnp.asarray(env.goal_high)
    )
    state = jax.vmap(env.reset_to)(q, goal)
    return state.replace(pipeline_state=state.pipeline_state.replace(qvel=v))


# A step that starts and ends with the fingers this far above the table top does not
# touch it in between: a step moves the ee at most 0.1 m (test_panda_motion), mostly
# along the action, and no state below dips this deep and comes back.
CLEAR_M = 0.03


@pytest.mark.slow  # the scripted episodes below compare the same float32 steps in use
def test_one_step_follows_the_mjx_panda_in_float32(envs, steps):
    """One env step (20 substeps and the IK) from 64 random states and actions, of which
    those whose fingers stay 3 cm above the table (the closed form has none)."""
    key, action_key = jax.random.split(jax.random.PRNGKey(3))
    actions = jax.random.uniform(action_key, (BATCH, 3), minval=-1, maxval=1)
    results = []
    for env, step in zip(envs, steps, strict=True):
        start = _random_states(env, key, BATCH)
        state = step(start, actions)
        results.append(
            (state.pipeline_state.qpos, state.pipeline_state.qvel, state.obs, state.reward)
        )
    clear = np.minimum(
        envs[0].table_clearance(start.pipeline_state.qpos), envs[0].table_clearance(results[0][0])
    )
    above = clear > CLEAR_M
    print(f"{above.sum()} of {BATCH} steps 3 cm above the table")
    assert above.sum() >= BATCH // 2  # measured 58 (the fingers below the table in 6)
    results = [tuple(x[above] for x in r) for r in results]
    (q_mjx, v_mjx, obs_mjx, r_mjx), (q_ours, v_ours, obs_ours, r_ours) = results
    errors = {
        "qpos": float(jnp.abs(q_ours - q_mjx).max()),
        "qvel": float(jnp.abs(v_ours - v_mjx).max()),
        "ee": float(jnp.abs(obs_ours[:, :3] - obs_mjx[:, :3]).max()),
    }
    print("one step, closed form vs MJX (float32), max abs:", errors)
    # measured 1.9e-6 rad, 5.4e-7 m and 9.2e-5 rad/s (58 of the 64 steps): float32
    # rounding in two orders of arithmetic (the servos pull at up to 1e5 N m/rad, so
    # speeds show it most)
    assert errors["qpos"] < 1e-5 and errors["ee"] < 1e-5
    assert errors["qvel"] < 1e-3
    np.testing.assert_array_equal(r_ours, r_mjx)


@pytest.mark.long  # 64 MJX Panda episodes compiled; test_panda_env keeps its reset and hold
def test_scripted_episodes_follow_the_mjx_panda(envs, steps):
    """64 50-step episodes of the scripted policy clip((goal - ee) / 0.05, -1, 1), of
    which those whose fingers stay above the table (the closed form has none)."""
    keys = jax.random.split(jax.random.PRNGKey(4), BATCH)
    trajectories = []
    for env, step in zip(envs, steps, strict=True):
        state = jax.jit(jax.vmap(env.reset))(keys)
        ee, rewards, clearance = [], [], []
        for _ in range(env.episode_length):  # a Python loop: one compile of the step
            obs = state.obs
            action = jnp.clip((env.desired_goal(obs) - env.achieved_goal(obs)) / 0.05, -1, 1)
            state = step(state, action)
            ee.append(state.obs[:, :3])
            rewards.append(state.reward)
            clearance.append(env.table_clearance(state.pipeline_state.qpos))
        trajectories.append((np.stack(ee), np.stack(rewards), np.stack(clearance)))
    (ee_mjx, r_mjx, clear_mjx), (ee_ours, r_ours, clear_ours) = trajectories
    # MJX's fingers stop on the table (its soft contact lets them 7 mm in at most, on
    # landing); the closed form's pass through. Compare the episodes that stay 1 cm
    # above it in both.
    above = (np.minimum(clear_mjx, clear_ours) > 0.01).all(axis=0)
    print(f"{above.sum()} of {BATCH} scripted episodes 1 cm above the table; lowest clearance "
          f"MJX {clear_mjx.min():.4f} m, closed form {clear_ours.min():.4f} m")  # fmt: skip
    # measured 52: 11 of the 64 touch the table (the policy's saturated approach to a low
    # goal lands the fingers on it, as held -z does), MJX's at most 4.7 mm deep, the
    # closed form's 5.7 cm through it
    assert above.sum() >= BATCH // 2
    assert clear_mjx.min() > -0.01  # MJX's fingers stop at the table
    ee_mjx, r_mjx, ee_ours, r_ours = (x[:, above] for x in (ee_mjx, r_mjx, ee_ours, r_ours))
    error = float(np.abs(ee_ours - ee_mjx).max())
    print(f"scripted episodes: max ee difference {error:.1e} m, rewards equal "
          f"{float((r_ours == r_mjx).mean()):.4f}")  # fmt: skip
    assert error < 1e-5  # measured 3.0e-7 m
    assert (r_ours == r_mjx).mean() > 0.999  # a rare float32 tie at the threshold
    # The MJX Panda's own scripted success (test_panda_env runs 1,000 closed-form ones)
    print(f"MJX final-step success {float((r_mjx[-1] == 0).mean()):.3f} of {BATCH}")
    assert (r_mjx[-1] == 0).mean() >= 0.98


def _edited(edit):
    model = arm_alone(mujoco.MjModel.from_xml_path(str(MODEL_PATH)))
    edit(model)
    return model


def test_refuses_the_reach_model_with_its_table_contact():
    """The MJX env's model, fingers-table contact on: the equations have no contacts
    (the envs build their ArmDynamics from `arm_alone`, contacts off)."""
    with pytest.raises(ValueError, match="contacts and joint limits disabled"):
        ArmDynamics.from_model(mujoco.MjModel.from_xml_path(str(MODEL_PATH)))


@pytest.mark.parametrize(
    ("edit", "message"),
    [
        (lambda m: m.body_gravcomp.__setitem__(m.body("link3").id, 1), "same gravcomp"),
        (lambda m: m.body_gravcomp.__setitem__(m.body("hand").id, 0.5), "same gravcomp"),
        (lambda m: setattr(m.opt, "integrator", mujoco.mjtIntegrator.mjINT_EULER), "implicitfast"),
        (lambda m: m.jnt_axis.__setitem__(2, (0, 1, 0)), "serial chain of hinges"),
        (lambda m: m.jnt_pos.__setitem__(4, (0.01, 0, 0)), "serial chain of hinges"),
        (lambda m: m.qpos0.__setitem__(3, 0.1), "serial chain of hinges"),  # joint ref
        (lambda m: setattr(m.opt, "disableflags", 0), "contacts and joint limits disabled"),
        (lambda m: m.dof_frictionloss.__setitem__(0, 0.1), "no friction loss"),
        (lambda m: m.jnt_stiffness.__setitem__(1, 10.0), "no joint stiffness"),
        (lambda m: setattr(m.opt, "viscosity", 1e-5), "no fluid forces"),
        (lambda m: m.actuator_forcelimited.__setitem__(3, True), "no force limits"),
        (lambda m: m.actuator_gear.__setitem__(0, (2, 0, 0, 0, 0, 0)), "gear 1"),
    ],
)
def test_refuses_a_model_that_the_equations_do_not_describe(edit, message):
    with pytest.raises(ValueError, match=message):
        ArmDynamics.from_model(_edited(edit))


def test_reads_the_panda_as_seven_links_with_the_hand_on_the_last():
    model = arm_alone(mujoco.MjModel.from_xml_path(str(MODEL_PATH)))
    arm = ArmDynamics.from_model(model)
    hand, link7 = model.body("hand").id, model.body("link7").id
    assert arm.n == 7
    np.testing.assert_allclose(arm.mass[-1], model.body_mass[link7] + model.body_mass[hand])
    np.testing.assert_allclose(arm.mass[:-1], model.body_mass[model.body("link1").id : link7])
    np.testing.assert_allclose(arm.armature, 0.0)  # none, as in PyBullet
    np.testing.assert_allclose(arm.servo_gain, 1.0)  # torque motors: force = ctrl
    np.testing.assert_allclose(arm.servo_bias, 0.0)
    np.testing.assert_allclose(arm.ctrl_high, [87, 87, 87, 87, 12, 120, 120])  # panda-gym's
