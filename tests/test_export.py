"""The NumPy policy of `mjxher.trained.policy` against the JAX actor it was exported from, and the
layout written beside it against the envs' own goal methods."""

import json
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from envs import goals
from mjxher.core import normalizer
from mjxher.core.config import TrainConfig
from mjxher.core.sac import SAC, SACState
from mjxher.trained.export import numpy_policy, observation_layout
from mjxher.trained.policy import NumpyPolicy

REFERENCE = Path(__file__).parent / "reference"
EXPORTED = sorted(REFERENCE.glob("exported_*.npz"))
POLICY_FILE = Path(__file__).resolve().parents[1] / "mjxher" / "trained" / "policy.py"


def jax_actor(policy: NumpyPolicy):
    """The policy's weights as the flax actor's parameters, acting through `SAC.act`."""
    params = {"MLP_0": {f"Dense_{i}": {"kernel": k, "bias": b}
                        for i, (k, b) in enumerate(policy.hidden)}}  # fmt: skip
    params["mu"] = dict(zip(("kernel", "bias"), policy.mu, strict=True))
    params["sigma"] = dict(zip(("kernel", "bias"), policy.sigma, strict=True))
    network = policy.layout["network"]
    sac = SAC(policy.observation_size, policy.action_size, tuple(network["hidden_sizes"]),
              normalize_observations=policy.layout["normalizer"]["enabled"])  # fmt: skip
    state = SACState(
        actor_params=jax.tree.map(jnp.asarray, {"params": params}),
        critic_params=None, target_critic_params=None, log_alpha=None,
        actor_opt_state=None, critic_opt_state=None, alpha_opt_state=None,
        normalizer=normalizer.NormalizerState(*map(jnp.asarray, (
            policy.obs_count, policy.obs_mean, policy.obs_m2))),
    )  # fmt: skip
    return jax.jit(lambda obs: sac.act(state, obs, None))


def observations(policy: NumpyPolicy, count: int, seed: int = 0) -> np.ndarray:
    """Observations around the training statistics, out to where both clips act: +-5
    normalised standard deviations, and raw values beyond +-200."""
    rng = np.random.default_rng(seed)
    std = np.sqrt(policy.obs_m2 / max(float(policy.obs_count), 1.0) + 1e-4)
    obs = policy.obs_mean + std * rng.normal(0, 2.5, (count, policy.observation_size))
    obs[: count // 10] = rng.uniform(-400, 400, (count // 10, policy.observation_size))
    return obs.astype(np.float32)


@pytest.mark.parametrize("path", EXPORTED, ids=lambda p: p.stem)
def test_numpy_policy_matches_the_jax_actor(path):
    policy = NumpyPolicy.load(path)
    obs = observations(policy, 20_000)
    numpy_actions = policy(obs)
    jax_actions = np.asarray(jax_actor(policy)(obs))
    assert numpy_actions.dtype == np.float32
    assert numpy_actions.shape == (20_000, policy.layout["action"]["size"])
    np.testing.assert_allclose(numpy_actions, jax_actions, atol=1e-5, rtol=0)
    assert np.abs(numpy_actions).max() > 0.9  # saturated actions are among those compared
    # One observation at a time gives the batch's rows.
    np.testing.assert_allclose(policy(obs[7]), numpy_actions[7], atol=1e-6)


def test_numpy_normaliser_is_the_identity_before_any_data():
    """An actor exported before training saw data: no division by the eps floor."""
    policy = NumpyPolicy.load(EXPORTED[0])
    size = policy.observation_size
    fresh = NumpyPolicy(
        policy.hidden, policy.mu, policy.sigma, np.zeros((), np.float32),
        np.zeros(size, np.float32), np.zeros(size, np.float32), policy.layout,
    )  # fmt: skip
    obs = observations(policy, 1000, seed=1)
    want = normalizer.normalize(normalizer.init(size), jnp.asarray(obs))
    np.testing.assert_allclose(fresh.normalize(obs), np.asarray(want), atol=1e-6)
    np.testing.assert_allclose(fresh(obs), np.asarray(jax_actor(fresh)(obs)), atol=1e-5)


@pytest.mark.parametrize(
    "env, control, action_size",
    [("reacher", "ee", 2), ("reacher-analytic", "ee", 2), ("panda-reach", "ee", 3),
     ("panda-reach", "joints", 7), ("panda-push", "ee", 3), ("panda-slide", "ee", 3),
     ("panda-pick-and-place", "ee", 4), ("panda-pick-and-place", "joints", 8)],
)  # fmt: skip
def test_layout_reads_the_goals_as_the_env_does(env, control, action_size):
    config = TrainConfig(env=env, control=control, hidden_sizes=(4,))
    task = config.make_env()
    layout = observation_layout(config, task)
    slices = [part["slice"] for part in layout["observation"]]
    assert slices[0][0] == 0 and slices[-1][1] == task.observation_size
    assert all(a[1] == b[0] for a, b in zip(slices, slices[1:], strict=False))  # contiguous
    assert layout["action"]["size"] == task.action_size == action_size
    size = task.observation_size
    stats = {"count": 1.0, "mean": np.zeros(size), "m2": np.zeros(size)}
    zero = lambda shape: np.zeros(shape, np.float32)  # noqa: E731
    actor = {
        "params": {
            "MLP_0": {"Dense_0": {"kernel": zero((size, 4)), "bias": zero(4)}},
            "mu": {"kernel": zero((4, action_size)), "bias": zero(action_size)},
            "sigma": {"kernel": zero((4, action_size)), "bias": zero(action_size)},
        }
    }
    policy = numpy_policy(config, actor, stats, provenance={})  # fmt: skip
    obs = np.random.default_rng(2).normal(0, 0.3, (64, size)).astype(np.float32)
    np.testing.assert_allclose(policy.desired_goal(obs), task.desired_goal(obs))
    np.testing.assert_allclose(policy.achieved_goal(obs), task.achieved_goal(obs), atol=1e-7)
    success = np.asarray(
        goals.success(task.achieved_goal(obs), task.desired_goal(obs), config.resolved_threshold)
    )
    np.testing.assert_array_equal(policy.success(obs), success.astype(bool))


def test_a_file_that_is_not_a_policy_is_refused(tmp_path):
    path = tmp_path / "other.npz"
    np.savez(path, layout=np.array('{"format": "something-else"}'))
    with pytest.raises(ValueError, match="not an exported mjxher policy"):
        NumpyPolicy.load(path)


def test_the_policy_file_runs_where_jax_is_not_installed():
    """mjxher/trained/policy.py alone, in a process where importing jax fails."""
    script = f"""
import importlib.util, sys
import numpy as np
sys.modules["jax"] = None  # any import of jax now raises ImportError
spec = importlib.util.spec_from_file_location("policy", {str(POLICY_FILE)!r})
policy_module = sys.modules["policy"] = importlib.util.module_from_spec(spec)
spec.loader.exec_module(policy_module)
policy = policy_module.NumpyPolicy.load({str(EXPORTED[0])!r})
print(policy(np.zeros(policy.observation_size, np.float32)).tolist())
"""
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert out.returncode == 0, out.stderr
    policy = NumpyPolicy.load(EXPORTED[0])
    want = policy(np.zeros(policy.observation_size, np.float32))
    np.testing.assert_allclose(json.loads(out.stdout), want, atol=1e-7)
