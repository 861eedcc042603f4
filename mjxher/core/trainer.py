"""The report's protocol as one pure, compiled epoch: cycles of rollout, store, updates."""

from __future__ import annotations

import flax.struct
import jax
import jax.numpy as jnp

from mjxher.core import normalizer
from mjxher.core.buffer import EpisodeBuffer, EpisodeBufferState
from mjxher.core.config import HParams, TrainConfig, hparam_names
from mjxher.core.relabel import relabelled_episodes, sample_transitions, store_episodes
from mjxher.core.rollout import episode_metrics, rollout, training_reset
from mjxher.core.sac import SAC, SACState


@flax.struct.dataclass
class TrainState:
    sac: SACState
    buffer: EpisodeBufferState
    key: jax.Array
    epoch: jax.Array


def distinct_buffers(state):
    """A copy with one device buffer per leaf.

    The target critics start equal to the critics, and jit may return both as one
    buffer; donating that state would donate one buffer twice, which is an error.
    """
    return jax.tree.map(jnp.copy, state)


class Trainer:
    """Builds the static parts of a run; `init` and `epoch` are pure and vmappable."""

    def __init__(self, config: TrainConfig):
        config.validate()
        self.config = config
        self.relabelling = config.relabelling()
        self.env = config.make_env()
        self.sac = SAC(
            obs_size=self.env.observation_size,
            action_size=self.env.action_size,
            hidden_sizes=tuple(config.hidden_sizes),
            hidden_dtype=config.hidden_dtype,
            weight_init=config.weight_init,
            learn_alpha=config.learn_alpha,
            target_entropy=config.target_entropy,
            normalize_observations=config.normalize_observations,
        )
        self.buffer = EpisodeBuffer.from_capacity(
            config.buffer_capacity,
            config.steps,
            obs_size=self.env.observation_size,
            action_size=self.env.action_size,
            goal_size=self.env.goal_size,
            copies=self.relabelling.copies,
        )

    def init(self, key: jax.Array, hp: HParams) -> TrainState:
        sac_key, key = jax.random.split(key)
        return TrainState(
            sac=self.sac.init(sac_key, hp),
            buffer=self.buffer.init(),
            key=key,
            epoch=jnp.zeros((), jnp.int32),
        )

    def cycle(self, state: TrainState, hp: HParams):
        """Collect `episodes` episodes, store them, then `updates` fused SAC steps."""
        cfg = self.config
        key, rollout_key, store_key, update_key = jax.random.split(state.key, 4)
        policy = lambda obs, k: self.sac.act(state.sac, obs, k)  # noqa: E731
        reset = training_reset(self.env, hp.grasp_start)
        obs, actions = rollout(self.env, policy, rollout_key, cfg.episodes, cfg.steps, reset)
        buffer = self.store(state.buffer, obs, actions, store_key, hp)
        sac_state = state.sac.replace(
            normalizer=self.updated_normalizer(state.sac, obs, store_key, hp)
        )

        def update(sac_state, key):
            sample_key, step_key = jax.random.split(key)
            batch = self.sample(buffer, sample_key, hp)
            sac_state, metrics = self.sac.update(sac_state, batch, step_key, hp)
            metrics["relabelled_share"] = batch.relabelled.mean()
            return sac_state, metrics

        sac_state, metrics = jax.lax.scan(
            update, sac_state, jax.random.split(update_key, cfg.updates)
        )
        metrics = jax.tree.map(jnp.mean, metrics)
        train = episode_metrics(self.env, obs, hp.threshold, hp.dense)
        metrics["train_success_rate"] = train["success_rate"]
        return state.replace(sac=sac_state, buffer=buffer, key=key), metrics

    def store(self, buffer: EpisodeBufferState, obs, actions, key: jax.Array, hp: HParams):
        """Add a cycle's episodes; in insert mode with their hindsight copies, drawn by the
        strategy that the buffer's copy count was built for (a compiled-in constant)."""
        strategy = self.relabelling.strategy_of(hp)
        return store_episodes(self.env, self.buffer, buffer, obs, actions, key, strategy)

    def check_hparams(self, hp: HParams) -> None:
        """Refuse traced values of the settings that this run compiles in (those not in
        `TrainConfig.traced_settings`), which would be ignored."""
        traced = self.config.traced_settings()
        compiled = [
            hparam
            for setting, hparam in hparam_names(type(self.config)).items()
            if setting not in traced and getattr(hp, hparam) is not None
        ]
        if compiled:
            names = " and ".join(compiled)
            raise ValueError(
                f"{names} are compiled in here (relabel {self.relabelling.mode}, "
                f"{self.relabelling.copies} copies stored per transition); build HParams with "
                f"TrainConfig.hparams(), which leaves them out, and one Trainer per {names}"
            )

    def sample(self, buffer: EpisodeBufferState, key: jax.Array, hp: HParams):
        """One training batch from the buffer, relabelled with this run's strategy and k."""
        # In insert mode the stored copies carry the hindsight goals; a strategy that
        # stores none (`none`) relabels nothing at sample time either.
        strategy, k = self.relabelling.strategy_of(hp), self.relabelling.k_of(hp)
        return sample_transitions(
            self.env, self.buffer, buffer, key, self.config.batch_size, strategy, k,
            hp.threshold, hp.dense,
        )  # fmt: skip

    def updated_normalizer(self, sac_state, obs: jax.Array, key: jax.Array, hp: HParams):
        """Input statistics with this cycle's episodes, their goals relabelled as training
        relabels them: by the run's strategy, in the share of hindsight goals it samples."""
        strategy = self.relabelling.strategy_of(hp)
        probability = self.relabelling.probability(hp)
        key = jax.random.fold_in(key, 1)  # not the draw that stored the copies
        inputs = relabelled_episodes(self.env, obs, key, strategy, probability)
        return normalizer.update(sac_state.normalizer, inputs)

    def evaluate(self, sac_state: SACState, key: jax.Array, hp: HParams) -> dict:
        """`eval_episodes` deterministic episodes (actions tanh(mu)) in parallel."""
        policy = lambda obs, _: self.sac.act(sac_state, obs, None)  # noqa: E731
        obs, _ = rollout(self.env, policy, key, self.config.eval_episodes, self.config.steps)
        return {
            f"eval_{name}": value
            for name, value in episode_metrics(self.env, obs, hp.threshold, hp.dense).items()
        }

    def epoch(self, state: TrainState, hp: HParams):
        """One epoch: `cycles` cycles in a scan, then the evaluation."""
        self.check_hparams(hp)
        state, metrics = jax.lax.scan(
            lambda s, _: self.cycle(s, hp), state, None, length=self.config.cycles
        )
        metrics = jax.tree.map(jnp.mean, metrics)
        key, eval_key = jax.random.split(state.key)
        metrics.update(self.evaluate(state.sac, eval_key, hp))
        return state.replace(key=key, epoch=state.epoch + 1), metrics
