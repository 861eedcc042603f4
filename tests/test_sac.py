"""The SAC update on probe tasks whose answers are known in closed form.

Networks are set by hand where a known answer needs them (a policy that is the same
in every state, critics constant or piecewise linear in the action), and each
optimizer's rate is zero unless a test trains that network, so that each test
isolates one part of the update: the critic's target, the Polyak average, the
actor's loss, alpha's loss. Every test runs one compiled program per SAC variant.
"""

import functools

import jax
import jax.numpy as jnp
import numpy as np
import optax
import pytest

from mjxher.core.config import TrainConfig
from mjxher.core.relabel import Transition
from mjxher.core.sac import SAC

OBS = 3  # states are one-hot
ROWS = 256  # transitions per batch, in every test (one program shape)


def make_sac(**options) -> SAC:
    return SAC(obs_size=OBS, action_size=1, hidden_sizes=(16,), normalize_observations=False,
               **options)  # fmt: skip


def hparams(**values):
    """The traced settings, with the given ones replaced."""
    hp = TrainConfig().hparams()
    return hp.replace(**{name: jnp.float32(value) for name, value in values.items()})


@functools.cache
def _init():
    return jax.jit(make_sac().init)  # every variant's state has this shape


def with_rate(opt_state, rate: float):
    """An optimizer state whose learning rate is `rate` (0 holds its network still)."""
    return opt_state._replace(
        hyperparams={**opt_state.hyperparams, "learning_rate": jnp.float32(rate)}
    )


def start(seed=0, *, alpha=0.2, critic_rate=0.0, actor_rate=0.0, alpha_rate=0.0,
          actor=None, critic=None, target=None):  # fmt: skip
    """A fresh state; `actor` = (mu, sigma) sets a constant policy, `critic` and `target`
    map the critics' and target critics' parameters to hand-set ones."""
    state = _init()(jax.random.PRNGKey(seed), hparams())
    if actor is not None:
        state = state.replace(actor_params=constant_actor(state.actor_params, *actor))
    if critic is not None:
        state = state.replace(critic_params=critic(state.critic_params))
    if target is not None:
        state = state.replace(target_critic_params=target(state.target_critic_params))
    return state.replace(
        log_alpha=jnp.log(jnp.float32(alpha)),
        critic_opt_state=with_rate(state.critic_opt_state, critic_rate),
        actor_opt_state=with_rate(state.actor_opt_state, actor_rate),
        alpha_opt_state=with_rate(state.alpha_opt_state, alpha_rate),
    )


def constant_actor(params, mu: float, sigma: float):
    """The policy tanh(N(mu, sigma^2)) in every state: zero head kernels, set biases."""
    heads = dict(params["params"])
    heads["mu"] = {"kernel": jnp.zeros_like(heads["mu"]["kernel"]), "bias": jnp.full((1,), mu)}
    heads["sigma"] = {
        "kernel": jnp.zeros_like(heads["sigma"]["kernel"]),
        "bias": jnp.full((1,), np.log(np.expm1(sigma))),  # softplus(bias) = sigma
    }
    return {"params": heads}


def critics(action_weights, hidden_biases, out_weights, out_bias):
    """Twin critics Q_i(s, a) = out_bias_i + sum_j out_weights_ij relu(action_weights_j a +
    hidden_biases_j), the same in every state (the first layer reads the action only)."""

    def set_params(params):
        net = params["params"]["VmapCritic_0"]
        units = len(action_weights)
        first = jnp.zeros_like(net["MLP_0"]["Dense_0"]["kernel"])  # [2, OBS + 1, hidden]
        first = first.at[:, OBS, :units].set(jnp.float32(action_weights))
        bias = jnp.zeros_like(net["MLP_0"]["Dense_0"]["bias"])
        bias = bias.at[:, :units].set(jnp.float32(hidden_biases))
        out = (
            jnp.zeros_like(net["Dense_0"]["kernel"]).at[:, :units, 0].set(jnp.float32(out_weights))
        )
        return {"params": {"VmapCritic_0": {
            "MLP_0": {"Dense_0": {"kernel": first, "bias": bias}},
            "Dense_0": {"kernel": out, "bias": jnp.float32(out_bias).reshape(2, 1)},
        }}}  # fmt: skip

    return set_params


def constant_critics(q1: float, q2: float):
    return critics([0.0], [0.0], [[0.0], [0.0]], [q1, q2])


# Q(a) = -2 |a - 0.4| for both critics: relu(a - 0.4) and relu(0.4 - a), weighted -2.
VEE = critics([1.0, -1.0], [-0.4, 0.4], [[-2.0, -2.0], [-2.0, -2.0]], [0.0, 0.0])


def squashed_log_prob_moments(mu: float, sigma: float, order: int = 200):
    """E and Var of log pi(a) for a = tanh(u), u ~ N(mu, sigma^2): Gauss-Hermite
    quadrature in float64, independent of mjxher's own log-prob."""
    x, w = np.polynomial.hermite_e.hermegauss(order)
    w = w / np.sqrt(2 * np.pi)
    u = mu + sigma * x
    log_normal = -0.5 * x**2 - np.log(sigma) - 0.5 * np.log(2 * np.pi)
    log_det = 2 * (np.logaddexp(u, -u) - np.log(2))  # -log(1 - tanh(u)^2) = 2 log cosh u
    log_pi = log_normal + log_det
    mean = float(np.sum(w * log_pi))
    return mean, float(np.sum(w * (log_pi - mean) ** 2))


def one_hot(states):
    return jnp.eye(OBS)[jnp.asarray(states)]


def batch(states, next_states, actions, rewards) -> Transition:
    """`ROWS` transitions; scalars broadcast to every row."""
    rows = lambda x: jnp.broadcast_to(jnp.asarray(x), (ROWS,))  # noqa: E731
    return Transition(
        obs=one_hot(rows(states)), action=rows(actions).astype(jnp.float32)[:, None],
        reward=rows(rewards).astype(jnp.float32), next_obs=one_hot(rows(next_states)),
        relabelled=jnp.zeros(ROWS, bool),
    )  # fmt: skip


@functools.cache
def _program(sac: SAC):
    def run(state, transitions, hp, key, steps):
        def step(i, carry):
            state, total = carry
            state, metrics = sac.update(state, transitions, jax.random.fold_in(key, i), hp)
            return state, jax.tree.map(jnp.add, total, metrics)

        shapes = jax.eval_shape(sac.update, state, transitions, key, hp)[1]
        zeros = jax.tree.map(lambda m: jnp.zeros(m.shape, m.dtype), shapes)
        state, total = jax.lax.fori_loop(0, steps, step, (state, zeros))
        return state, jax.tree.map(lambda x: x / steps, total)

    return jax.jit(run)


def train(sac, state, transitions, hp, steps, seed=0):
    """`steps` updates on the same transitions (fresh policy samples each step): the
    state, and the metrics averaged over the steps."""
    return _program(sac)(state, transitions, hp, jax.random.PRNGKey(seed), steps)


def q_values(sac, state, states, actions):
    actions = jnp.asarray(actions, jnp.float32)[:, None]
    states = jnp.broadcast_to(jnp.asarray(states), actions.shape[:1])
    return np.asarray(sac.critic.apply(state.critic_params, one_hot(states), actions))


# ---------------------------------------------------------------------------------------
# The critic's target


def test_bandit_critic_learns_reward_plus_discounted_min_twin_target_minus_entropy():
    """One step from state 0 to state 1, reward r = a. The target critics are held at
    Q'_1 = 1 and Q'_2 = -1 (tau = 0), the policy at tanh(N(0.3, 0.1^2)) with log-prob mean
    l. The critics must learn Q(0, a) = a + gamma (min(Q'_1, Q'_2) - alpha l); with max
    instead of min, without the entropy term or without gamma they would be off by 1.8,
    0.44 and 0.15."""
    gamma, alpha, mu, sigma = 0.9, 0.5, 0.3, 0.1
    sac = make_sac()
    hp = hparams(gamma=gamma, tau=0.0)
    state = start(alpha=alpha, critic_rate=3e-3, actor=(mu, sigma),
                  target=constant_critics(1.0, -1.0))  # fmt: skip
    actions = jnp.linspace(-1, 1, ROWS)
    transitions = batch(0, 1, actions, actions)
    state, _ = train(sac, state, transitions, hp, steps=1000)
    # A lower rate to finish: the targets' entropy term is noisy (std 0.3 a sample).
    state = state.replace(critic_opt_state=with_rate(state.critic_opt_state, 3e-4))
    state, _ = train(sac, state, transitions, hp, steps=1000, seed=1)
    log_pi, _ = squashed_log_prob_moments(mu, sigma)
    probe = np.linspace(-0.9, 0.9, 7)
    expected = probe + gamma * (min(1.0, -1.0) - alpha * log_pi)
    q = q_values(sac, state, 0, probe)
    np.testing.assert_allclose(q, np.broadcast_to(expected, q.shape), atol=0.03)


def test_two_step_chain_learns_its_discounted_value_with_entropy():
    """States 0 -> 1 -> 2 -> 2 ...: reward 1 on leaving state 1, else 0, and a constant
    policy of log-prob mean l. Bootstrapping through the target critics (tau > 0) gives
    Q(2) = -gamma alpha l / (1 - gamma), Q(1) = 1 + Q(2), Q(0) = gamma + Q(2)."""
    gamma, alpha, mu, sigma = 0.5, 1.0, 0.0, 0.5
    sac = make_sac()
    hp = hparams(gamma=gamma, tau=0.05)
    state = start(1, alpha=alpha, critic_rate=3e-3, actor=(mu, sigma))
    states = np.arange(ROWS) % 3
    actions = jax.random.uniform(jax.random.PRNGKey(2), (ROWS,), minval=-1, maxval=1)
    transitions = batch(states, np.minimum(states + 1, 2), actions, states == 1)
    state, _ = train(sac, state, transitions, hp, steps=2000)
    state = state.replace(critic_opt_state=with_rate(state.critic_opt_state, 3e-4))
    state, _ = train(sac, state, transitions, hp, steps=1000, seed=1)
    log_pi, _ = squashed_log_prob_moments(mu, sigma)
    end = -gamma * alpha * log_pi / (1 - gamma)
    q = q_values(sac, state, [0, 1, 2], [0.0, 0.0, 0.0])
    np.testing.assert_allclose(q, np.broadcast_to([gamma + end, 1 + end, end], q.shape), atol=0.03)


# ---------------------------------------------------------------------------------------
# The target critics' Polyak average


def test_target_critics_move_by_exactly_tau_toward_the_updated_critics():
    tau = 0.3
    sac = make_sac()
    other = start(1).critic_params  # targets unlike the critics
    state = start(critic_rate=1e-2, target=lambda _: other)
    states = np.arange(ROWS) % 3
    transitions = batch(states, (states + 1) % 3, jnp.linspace(-1, 1, ROWS), states == 1)
    new, _ = train(sac, state, transitions, hparams(tau=tau), steps=1)
    for target, critic, old, before in zip(
        jax.tree.leaves(new.target_critic_params), jax.tree.leaves(new.critic_params),
        jax.tree.leaves(state.target_critic_params), jax.tree.leaves(state.critic_params),
        strict=True,
    ):  # fmt: skip
        assert np.any(critic != before)  # the critics took a step: not trivially equal
        expected = tau * np.float64(critic) + (1 - tau) * np.float64(old)
        np.testing.assert_allclose(target, expected, rtol=1e-6, atol=1e-7)


# ---------------------------------------------------------------------------------------
# The actor's loss


def test_actor_loss_is_alpha_log_pi_minus_the_min_twin_q():
    """Critics held at Q_1 = 0.7 and Q_2 = -0.4, the policy at tanh(N(0.2, 0.3^2)): the
    loss is alpha E[log pi] - min(Q_1, Q_2), and the reported entropy -E[log pi]."""
    alpha, mu, sigma, steps = 0.4, 0.2, 0.3, 80
    state = start(alpha=alpha, actor=(mu, sigma), critic=constant_critics(0.7, -0.4))
    transitions = batch(np.arange(ROWS) % 3, 0, 0.0, 0.0)
    _, metrics = train(make_sac(), state, transitions, hparams(), steps=steps)
    entropy, loss = float(metrics["entropy"]), float(metrics["actor_loss"])
    # Both from the same sampled actions: an identity, to rounding.
    np.testing.assert_allclose(loss, -alpha * entropy - (-0.4), rtol=1e-5)
    log_pi, variance = squashed_log_prob_moments(mu, sigma)
    assert abs(-entropy - log_pi) < 5 * np.sqrt(variance / (steps * ROWS))


def test_actor_learns_the_best_action_of_a_known_q():
    """Critics held at Q(a) = -2 |a - 0.4|: with a small alpha the policy's deterministic
    action tanh(mu) moves to 0.4 in every state."""
    sac = make_sac()
    state = start(alpha=1e-3, actor_rate=3e-3, critic=VEE)
    np.testing.assert_allclose(  # the critics as built
        q_values(sac, state, 0, [-1.0, 0.0, 0.4, 1.0]), [[-2.8, -0.8, 0.0, -1.2]] * 2, atol=1e-6
    )
    states = np.arange(ROWS) % 3
    state, _ = train(sac, state, batch(states, states, 0.0, 0.0), hparams(), steps=1500)
    action = np.asarray(sac.act(state, one_hot(jnp.arange(3)), None))
    np.testing.assert_allclose(action, 0.4, atol=0.03)


# ---------------------------------------------------------------------------------------
# Alpha


@pytest.mark.parametrize("target_entropy, sigma", [(-0.5, 0.5), (-1.5, 0.02)])
def test_alpha_loss_gradient_is_the_entropy_minus_the_target_entropy(target_entropy, sigma):
    """d/d log(alpha) of -log(alpha) (log pi + H_target), averaged: entropy - H_target,
    positive for the broad policy (sigma 0.5), negative for the narrow one. Adam's first
    moment after one step is (1 - b1) times it, and its first step moves log(alpha) by
    the learning rate against its sign."""
    rate = 1e-2
    sac = make_sac(learn_alpha=True, target_entropy=target_entropy)
    state = start(alpha=0.2, alpha_rate=rate, actor=(0.0, sigma))
    transitions = batch(np.arange(ROWS) % 3, 0, 0.0, 0.0)
    new, metrics = train(sac, state, transitions, hparams(), steps=1)
    gradient = float(metrics["entropy"]) - target_entropy
    assert abs(gradient) > 0.5
    first_moment = optax.tree_utils.tree_get(new.alpha_opt_state, "mu")
    np.testing.assert_allclose(first_moment, 0.1 * gradient, rtol=1e-5)
    step = float(new.log_alpha - state.log_alpha)
    np.testing.assert_allclose(step, -rate * np.sign(gradient), rtol=1e-4)
    assert float(metrics["entropy_coefficient"]) == pytest.approx(0.2)


def test_fixed_alpha_stays_fixed():
    state = start(alpha=0.2, alpha_rate=1e-2, actor_rate=1e-2, critic_rate=1e-2)
    transitions = batch(np.arange(ROWS) % 3, 0, 0.0, -1.0)
    new, _ = train(make_sac(learn_alpha=False), state, transitions, hparams(), steps=20)
    assert float(new.log_alpha) == float(state.log_alpha) == pytest.approx(np.log(0.2))


@pytest.mark.parametrize("target_entropy", [-1.5, -0.5])
def test_learned_alpha_brings_the_policy_entropy_to_the_target(target_entropy):
    """Critics held at Q(a) = -2 |a - 0.4|: precision pays, entropy is bought with alpha.
    From alpha = 1 (entropy far above either target) the learned alpha falls until the
    policy's entropy settles at the target."""
    sac = make_sac(learn_alpha=True, target_entropy=target_entropy)
    state = start(alpha=1.0, actor_rate=1e-2, alpha_rate=1e-2, critic=VEE)
    states = np.arange(ROWS) % 3
    transitions = batch(states, states, 0.0, 0.0)
    state, first = train(sac, state, transitions, hparams(), steps=1)
    assert float(first["entropy"]) > target_entropy + 0.5
    state, _ = train(sac, state, transitions, hparams(), steps=2500, seed=1)
    _, last = train(sac, state, transitions, hparams(), steps=500, seed=2)
    assert float(last["entropy_coefficient"]) < 0.5
    assert abs(float(last["entropy"]) - target_entropy) < 0.1
