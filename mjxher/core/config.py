"""A run's settings, and the one declaration of which are compiled in and which are traced.

These are the algorithm's settings only, plain values with no command-line parser: where
a run's files go and how it keeps checkpoints are the host's (`mjxher.host.options`).

Each `TrainConfig` field says its role in its metadata (`traced`, `program`, or
neither): traced settings (`HParams`) may differ between runs vmapped in one compiled
program; `program` settings are static, and a sweep over one compiles one program per
value; every other setting is static and shared by all runs of a sweep. A traced
setting also declares the form it enters `HParams` in, and whether insert-time
relabelling compiles it in instead (`static_in_insert_mode`, where
`her.Relabelling.static`). `TrainConfig.traced_settings` applies that rule to a run;
`TrainConfig.hparams`, the `Trainer`'s check and `mjxher.host.grid` (a sweep's axes and
program keys) all derive from it.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Literal, get_args

import flax.struct
import jax.numpy as jnp

from envs import ENV_NAMES, env_class, make_env
from envs.base import CONTROLS, EPISODE_LENGTH, Control
from envs.goals import REWARD_TYPES, RewardType
from mjxher.core import her
from mjxher.core.her import RELABEL_MODES, RelabelMode

HiddenDtype = Literal["float32", "bfloat16"]
HIDDEN_DTYPES = get_args(HiddenDtype)
WeightInit = Literal["lecun_normal", "glorot_uniform"]
WEIGHT_INITS = get_args(WeightInit)

# jax.random.PRNGKey keeps a seed's low 32 bits (x64 off): 2**32 + 5 is seed 5 again.
SEED_LIMIT = 2**32


class ConfigError(ValueError):
    """A setting that cannot work; the message names it and what would."""


TRACED, PROGRAM = "traced", "program"
# A field's metadata key for what its default (None) stands for, as `--help` says it: the
# command line turns it into its help (mjxher.host.options), the core knows no parser.
DEFAULT_MEANS = "default_means"


def _setting(default, role: str, *, static_in_insert_mode=False, hparam=None, traced=None,
             default_means=None):  # fmt: skip
    """A field with its role: `traced` (may differ per vmapped run) or `program`.

    A traced setting enters `HParams` as the field `hparam` (default: its own name) with
    the value `traced(config)` (default: the setting as float32); `static_in_insert_mode`
    marks one that insert-time relabelling compiles in instead. `default_means`: what a
    default of None stands for (`DEFAULT_MEANS`).
    """
    metadata = {"role": role, "static_in_insert_mode": static_in_insert_mode}
    if role == TRACED:
        metadata.update(hparam=hparam, traced=traced)
    if default_means is not None:
        metadata[DEFAULT_MEANS] = default_means
    return dataclasses.field(default=default, metadata=metadata)


def settings_of_role(role: str) -> tuple[str, ...]:
    """The names of the `TrainConfig` fields declared with `role`."""
    return tuple(f.name for f in dataclasses.fields(TrainConfig) if f.metadata.get("role") == role)


def static_in_insert_mode() -> tuple[str, ...]:
    """Traced settings that insert-time relabelling compiles in (strategy and k)."""
    fields = dataclasses.fields(TrainConfig)
    return tuple(f.name for f in fields if f.metadata.get("static_in_insert_mode"))


def _traced_fields(config_class) -> list[dataclasses.Field]:
    return [f for f in dataclasses.fields(config_class) if f.metadata.get("role") == TRACED]


def _hparam_name(field: dataclasses.Field) -> str:
    return field.metadata["hparam"] or field.name


def hparam_names(config_class=None) -> dict[str, str]:
    """The `HParams` field of each traced setting, by setting (`config_class` defaults to
    `TrainConfig`); a test checks that these are exactly `HParams`'s fields."""
    return {f.name: _hparam_name(f) for f in _traced_fields(config_class or TrainConfig)}


def _traced_value(field: dataclasses.Field, config) -> jnp.ndarray:
    """The setting `field` of `config` in the form `HParams` holds it."""
    if field.metadata["traced"] is not None:
        return field.metadata["traced"](config)
    return jnp.float32(getattr(config, field.name))


# The traced forms of the settings that are not float32 as they are.
def _is_dense(config) -> jnp.ndarray:
    """The reward as a traced bool: dense -distance where True, else sparse 0/-1."""
    return jnp.bool_(config.reward == "dense")


def _threshold(config) -> jnp.ndarray:
    """The threshold set, or the env's default where it is None."""
    return jnp.float32(config.resolved_threshold)


def _strategy_id(config) -> jnp.ndarray:
    return jnp.int32(her.strategy_id(config.strategy))


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """SAC+HER on a sparse MJX reaching task.

    The defaults are the report's protocol and settings (Table I, section V) with
    mjxher's two improvements: relabelling at sample time and normalised inputs.
    `mjxher.host.presets.REPORT` turns both off: the report's algorithm as written.
    """

    env: str = _setting("reacher", PROGRAM)
    """Task: reacher (Gymnasium Reacher-v5 as MJX), reacher-analytic (the same model and
    physics in closed form, far fewer kernels per step), panda-reach (MJX),
    panda-reach-analytic (the same Panda, MuJoCo's equations in plain JAX), and
    panda-gym's object tasks with MJX contacts: panda-push (push a cube on the table),
    panda-slide (strike a puck to a goal out of reach) and panda-pick-and-place
    (gripper free, 4-D action: carry a cube to a goal on or above the table)."""
    reward: RewardType = _setting("sparse", TRACED, hparam="dense", traced=_is_dense)
    """Reward: sparse 0/-1 within the threshold, or dense -distance."""
    threshold: float | None = _setting(
        None, TRACED, traced=_threshold, default_means="the env's: 0.015 reacher, 0.05 panda"
    )
    """Success threshold delta in metres."""
    control: Control = _setting("ee", PROGRAM)
    """Panda control: ee (action x 0.05 m moves the end effector, IK on the device) or joints
    (action x 0.05 rad moves the joint targets). The Reacher's actions are always torques."""
    strategy: str = _setting("future", TRACED, static_in_insert_mode=True, traced=_strategy_id)
    """Goal strategy: none, final, kfinal, future, episode or random."""
    k: int = _setting(4, TRACED, static_in_insert_mode=True)
    """Hindsight goals per real transition (final has one, whatever k).
    With --relabel insert, k relabelled copies are stored with each;
    with --relabel sample, a sampled transition is relabelled with probability 1 - 1/(1+k)."""
    relabel: RelabelMode = _setting("sample", PROGRAM)
    """When to relabel: when sampling (HER paper) or when storing k copies (the report)."""
    epochs: int = 40
    """Epochs; after each, the success rate is measured."""
    cycles: int = 50
    """Cycles per epoch."""
    episodes: int = 16
    """Episodes collected per cycle, as one batched rollout."""
    steps: int = EPISODE_LENGTH
    """Steps per episode: at most the env's episode length (50, its reference task's time
    limit); fewer for a quick run."""
    updates: int = 40
    """SAC gradient steps per cycle, fused in one scan."""
    batch_size: int = 256
    """Transitions per gradient step."""
    eval_episodes: int = 500
    """Deterministic evaluation episodes after each epoch, run in parallel."""
    buffer_capacity: int = 1_000_000
    """Replay buffer capacity in transitions (relabelled copies count in insert mode)."""
    hidden_sizes: tuple[int, ...] = (256, 256, 256)
    """Hidden ReLU layer widths of the actor and of each critic."""
    hidden_dtype: HiddenDtype = _setting("float32", PROGRAM)
    """Dtype of the hidden layers' matmuls and activations: float32, or bfloat16 for half
    their memory traffic. Parameters, output heads, losses and Adam stay float32."""
    weight_init: WeightInit = "lecun_normal"
    """Initial weights of every dense layer: Flax's default (LeCun normal), or Keras's
    (Glorot uniform), which the report's networks had. Biases start at 0."""
    learning_rate: float = _setting(3e-4, TRACED)
    """Adam learning rate of actor, critics and alpha."""
    gamma: float = _setting(0.99, TRACED)
    """Discount factor."""
    tau: float = _setting(0.005, TRACED)
    """Polyak averaging factor of the target critics."""
    alpha: float = _setting(0.05, TRACED)
    """Entropy coefficient (the initial value when it is learned)."""
    learn_alpha: bool = False
    """Learn alpha towards the target entropy instead of keeping it fixed."""
    target_entropy: float | None = dataclasses.field(
        default=None, metadata={DEFAULT_MEANS: "-action size"}
    )
    """Target entropy for a learned alpha."""
    grasp_start: float = _setting(0.0, TRACED)
    """Share of training episodes that start with the cube held in the closed gripper in the
    air (panda-pick-and-place only; the HER paper's aid to explore it). Evaluation always
    starts from panda-gym's reset."""
    normalize_observations: bool = _setting(True, PROGRAM)
    """Normalise network inputs by running mean and std, clipped to +-5 (OpenAI HER's practice)."""
    seed: int = 0
    """Random seed: network init, env resets, exploration and sampling."""

    def validate(self) -> None:
        """Raise `ConfigError` for any setting that cannot work, before anything compiles."""
        if self.env not in ENV_NAMES:
            raise ConfigError(
                f"--env {self.env!r} is unknown; choose one of {', '.join(ENV_NAMES)}"
            )
        if self.strategy not in her.STRATEGIES:
            choices = ", ".join(her.STRATEGIES)
            raise ConfigError(f"--strategy {self.strategy!r} is unknown; choose one of {choices}")
        for name, choices in (("reward", REWARD_TYPES), ("relabel", RELABEL_MODES),
                              ("control", CONTROLS), ("hidden_dtype", HIDDEN_DTYPES),
                              ("weight_init", WEIGHT_INITS)):  # fmt: skip
            if getattr(self, name) not in choices:
                flag, value = name.replace("_", "-"), getattr(self, name)
                raise ConfigError(
                    f"--{flag} {value!r} is unknown; choose one of {', '.join(choices)}"
                )
        if not 0 <= self.seed < SEED_LIMIT:
            raise ConfigError(f"--seed must be in [0, 2**32), got {self.seed}")
        if self.k < 0:
            raise ConfigError(f"--k must be >= 0, got {self.k}")
        if self.k == 0 and self.strategy in her.STRATEGIES_WITH_K:
            raise ConfigError(
                f"--strategy {self.strategy} with --k 0 relabels nothing (plain SAC): "
                "give --k >= 1, or --strategy none for SAC without HER"
            )
        for name in ("threshold", "learning_rate", "alpha", "target_entropy"):
            value = getattr(self, name)
            if value is not None and not math.isfinite(value):
                raise ConfigError(f"--{name.replace('_', '-')} must be finite, got {value}")
        if self.threshold is not None and not self.threshold > 0:
            raise ConfigError(f"--threshold must be > 0, got {self.threshold}")
        for name in ("epochs", "cycles", "episodes", "steps", "updates", "batch_size"):
            if getattr(self, name) < 1:
                raise ConfigError(
                    f"--{name.replace('_', '-')} must be >= 1, got {getattr(self, name)}"
                )
        episode_length = env_class(self.env).episode_length
        if self.steps > episode_length:
            raise ConfigError(
                f"--steps {self.steps} is longer than {self.env}'s episodes "
                f"({episode_length} steps, its reference task's time limit); give --steps <= "
                f"{episode_length}"
            )
        if self.eval_episodes < 1:
            raise ConfigError(f"--eval-episodes must be >= 1, got {self.eval_episodes}")
        if not self.hidden_sizes or min(self.hidden_sizes) < 1:
            raise ConfigError(f"--hidden-sizes must be positive widths, got {self.hidden_sizes}")
        for name, low, high in (("gamma", 0, 1), ("tau", 0, 1)):
            if not low < getattr(self, name) <= high:
                raise ConfigError(f"--{name} must be in ({low}, {high}], got {getattr(self, name)}")
        if not self.learning_rate > 0:
            raise ConfigError(f"--learning-rate must be > 0, got {self.learning_rate}")
        if not self.alpha > 0:
            raise ConfigError(f"--alpha must be > 0, got {self.alpha}")
        if not 0 <= self.grasp_start <= 1:
            raise ConfigError(
                f"--grasp-start is a share of episodes in [0, 1], got {self.grasp_start}"
            )
        if self.grasp_start > 0 and not hasattr(env_class(self.env), "reset_grasped"):
            raise ConfigError(
                f"--grasp-start starts episodes with a cube in the gripper; {self.env} has none "
                "(only panda-pick-and-place)"
            )
        per_episode = self.steps * (1 + self.copies)
        if self.buffer_capacity < per_episode * self.episodes:
            raise ConfigError(
                f"--buffer-capacity {self.buffer_capacity} cannot hold one cycle's "
                f"{self.episodes} episodes of {per_episode} transitions"
            )
        if self.batch_size > self.buffer_capacity:
            raise ConfigError(
                f"--batch-size {self.batch_size} is larger than the buffer "
                f"({self.buffer_capacity} transitions)"
            )

    def relabelling(self) -> her.Relabelling:
        return her.Relabelling(self.relabel, self.strategy, self.k)

    @property
    def copies(self) -> int:
        """Relabelled copies stored per transition (0 unless relabelling at insertion)."""
        return self.relabelling().copies

    def make_env(self):
        return make_env(self.env, control=self.control)

    @property
    def resolved_threshold(self) -> float:
        """The success threshold: the one set, or the env's default."""
        if self.threshold is not None:
            return self.threshold
        return env_class(self.env).default_threshold

    def traced_settings(self) -> tuple[str, ...]:
        """The traced settings that this run's program takes as arguments: all but those
        its relabelling compiles in (`static_in_insert_mode`, where `Relabelling.static`)."""
        compiled = static_in_insert_mode() if self.relabelling().static else ()
        return tuple(f.name for f in _traced_fields(type(self)) if f.name not in compiled)

    def hparams(self) -> HParams:
        """The traced settings of this run, each in its declared form; those its program
        compiles in (see `traced_settings`) are None, and the `Trainer` reads them from
        its config."""
        traced = self.traced_settings()
        values = {
            _hparam_name(f): _traced_value(f, self) if f.name in traced else None
            for f in _traced_fields(type(self))
        }
        return HParams(**values)


@flax.struct.dataclass
class HParams:
    """Settings that may differ between runs vmapped in one compiled program: one field per
    traced `TrainConfig` setting (`hparam_names`), in the form that setting declares."""

    learning_rate: jnp.ndarray
    gamma: jnp.ndarray
    tau: jnp.ndarray
    alpha: jnp.ndarray
    threshold: jnp.ndarray
    grasp_start: jnp.ndarray
    dense: jnp.ndarray  # the reward: dense -distance where True, else sparse 0/-1
    strategy: jnp.ndarray | None  # None where compiled in (TrainConfig.traced_settings)
    k: jnp.ndarray | None
