"""Soft Actor-Critic as the report specifies it (Algorithm 1, Table I)."""

from __future__ import annotations

import dataclasses

import flax.struct
import jax
import jax.numpy as jnp
import optax

from mjxher.core import normalizer
from mjxher.core.config import HParams
from mjxher.core.distributions import sample_squashed
from mjxher.core.networks import Actor, TwinCritic
from mjxher.core.relabel import Transition


@flax.struct.dataclass
class SACState:
    actor_params: dict
    critic_params: dict
    target_critic_params: dict
    log_alpha: jax.Array
    actor_opt_state: optax.OptState
    critic_opt_state: optax.OptState
    alpha_opt_state: optax.OptState
    normalizer: normalizer.NormalizerState


def _adam() -> optax.GradientTransformation:
    # The rate lives in the optimizer state (inject_hyperparams), so that a traced,
    # per-run learning rate never leaks into a static field.
    return optax.inject_hyperparams(optax.adam)(learning_rate=0.0)


def _with_rate(opt_state, learning_rate):
    return opt_state._replace(
        hyperparams={**opt_state.hyperparams, "learning_rate": jnp.asarray(learning_rate)}
    )


@dataclasses.dataclass(frozen=True)
class SAC:
    """Networks and the fused update; every traced setting comes in through `HParams`."""

    obs_size: int
    action_size: int
    hidden_sizes: tuple[int, ...] = (256, 256, 256)
    hidden_dtype: str = "float32"
    weight_init: str = "lecun_normal"
    learn_alpha: bool = False
    target_entropy: float | None = None
    normalize_observations: bool = True

    @property
    def actor(self) -> Actor:
        return Actor(self.action_size, self.hidden_sizes, jnp.dtype(self.hidden_dtype),
                     self.weight_init)  # fmt: skip

    @property
    def critic(self) -> TwinCritic:
        return TwinCritic(self.hidden_sizes, jnp.dtype(self.hidden_dtype), self.weight_init)

    def init(self, key: jax.Array, hp: HParams) -> SACState:
        actor_key, critic_key = jax.random.split(key)
        obs = jnp.zeros((1, self.obs_size))
        action = jnp.zeros((1, self.action_size))
        actor_params = self.actor.init(actor_key, obs)
        critic_params = self.critic.init(critic_key, obs, action)
        log_alpha = jnp.log(hp.alpha)
        tx = _adam()
        return SACState(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=critic_params,
            log_alpha=log_alpha,
            actor_opt_state=_with_rate(tx.init(actor_params), hp.learning_rate),
            critic_opt_state=_with_rate(tx.init(critic_params), hp.learning_rate),
            alpha_opt_state=_with_rate(tx.init(log_alpha), hp.learning_rate),
            normalizer=normalizer.init(self.obs_size),
        )

    def inputs(self, state: SACState, obs: jax.Array) -> jax.Array:
        """What the networks see: normalised observations, or the raw ones."""
        if self.normalize_observations:
            return normalizer.normalize(state.normalizer, obs)
        return obs

    def act(self, state: SACState, obs: jax.Array, key: jax.Array | None) -> jax.Array:
        """A sampled action, or the deterministic tanh(mu) when `key` is None."""
        mu, sigma = self.actor.apply(state.actor_params, self.inputs(state, obs))
        if key is None:
            return jnp.tanh(mu)
        return sample_squashed(key, mu, sigma)[0]

    def update(self, state: SACState, batch: Transition, key: jax.Array, hp: HParams):
        """One gradient step of critics, actor and (if learned) alpha, then Polyak."""
        next_key, actor_key = jax.random.split(key)
        tx = _adam()
        alpha = jnp.exp(state.log_alpha)
        obs, next_obs = self.inputs(state, batch.obs), self.inputs(state, batch.next_obs)

        mu, sigma = self.actor.apply(state.actor_params, next_obs)
        next_action, next_log_prob = sample_squashed(next_key, mu, sigma)
        next_q = self.critic.apply(state.target_critic_params, next_obs, next_action)
        # Episodes have a fixed length and no terminal state: always bootstrap.
        target = batch.reward + hp.gamma * (next_q.min(axis=0) - alpha * next_log_prob)
        target = jax.lax.stop_gradient(target)

        def critic_loss_fn(params):
            q = self.critic.apply(params, obs, batch.action)
            return jnp.mean((q - target) ** 2, axis=-1).sum(), q

        (critic_loss, q), grads = jax.value_and_grad(critic_loss_fn, has_aux=True)(
            state.critic_params
        )
        updates, critic_opt_state = tx.update(grads, state.critic_opt_state)
        critic_params = optax.apply_updates(state.critic_params, updates)

        def actor_loss_fn(params):
            mu, sigma = self.actor.apply(params, obs)
            action, log_prob = sample_squashed(actor_key, mu, sigma)
            q_pi = self.critic.apply(critic_params, obs, action).min(axis=0)
            return jnp.mean(alpha * log_prob - q_pi), log_prob

        (actor_loss, log_prob), grads = jax.value_and_grad(actor_loss_fn, has_aux=True)(
            state.actor_params
        )
        updates, actor_opt_state = tx.update(grads, state.actor_opt_state)
        actor_params = optax.apply_updates(state.actor_params, updates)

        log_alpha, alpha_opt_state = state.log_alpha, state.alpha_opt_state
        if self.learn_alpha:
            target_entropy = (
                -float(self.action_size) if self.target_entropy is None else self.target_entropy
            )
            slack = jax.lax.stop_gradient(log_prob + target_entropy)
            grad = jax.grad(lambda la: -jnp.mean(la * slack))(log_alpha)
            updates, alpha_opt_state = tx.update(grad, alpha_opt_state)
            log_alpha = optax.apply_updates(log_alpha, updates)

        target_critic_params = optax.incremental_update(
            critic_params, state.target_critic_params, hp.tau
        )
        new_state = state.replace(
            actor_params=actor_params,
            critic_params=critic_params,
            target_critic_params=target_critic_params,
            log_alpha=log_alpha,
            actor_opt_state=actor_opt_state,
            critic_opt_state=critic_opt_state,
            alpha_opt_state=alpha_opt_state,
        )
        metrics = {
            "critic_loss": critic_loss,
            "actor_loss": actor_loss,
            "q_mean": q.mean(),
            "entropy_coefficient": alpha,
            "entropy": -log_prob.mean(),
        }
        return new_state, metrics
