"""Settings: bad values refused before anything is built, and the one static/traced split."""

import dataclasses
import json

import flax.struct
import jax
import jax.numpy as jnp
import pytest

from envs import ENV_NAMES, env_class, make_env
from mjxher.core import config as config_module
from mjxher.core.config import PROGRAM, TRACED, ConfigError, HParams, TrainConfig, settings_of_role
from mjxher.core.config import _setting as setting
from mjxher.core.trainer import Trainer
from mjxher.host import grid
from mjxher.host.grid import SweepConfig, compiled_in, expand, group_runs, parse_grid, program_label
from mjxher.host.presets import QUICK, REPORT
from mjxher.host.programs import program_key

TINY = dict(env="reacher-analytic", cycles=2, episodes=2, updates=2, eval_episodes=4,
            batch_size=32, buffer_capacity=2000, hidden_sizes=(32, 32))  # fmt: skip


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"learning_rate": float("inf")}, "--learning-rate must be finite"),
        ({"alpha": float("inf")}, "--alpha must be finite"),
        ({"threshold": float("inf")}, "--threshold must be finite"),
        ({"learn_alpha": True, "target_entropy": float("nan")}, "--target-entropy must be finite"),
        ({"learning_rate": float("nan")}, "--learning-rate must be finite"),
    ],
)
def test_infinite_and_nan_settings_are_refused(settings, message):
    with pytest.raises(ConfigError, match=message):
        TrainConfig(**settings).validate()


@pytest.mark.parametrize(
    "settings, message",
    [
        ({"env": "panda-push", "grasp_start": 0.5}, "panda-push has none"),
        ({"env": "panda-pick-and-place", "grasp_start": 1.5}, "share of episodes in"),
        ({"env": "panda-pick-and-place", "grasp_start": float("nan")}, "share of episodes in"),
    ],
)
def test_grasp_start_is_a_share_and_only_where_a_cube_can_be_held(settings, message):
    with pytest.raises(ConfigError, match=message):
        TrainConfig(**settings).validate()
    TrainConfig(env="panda-pick-and-place", grasp_start=1.0).validate()


@pytest.mark.parametrize("env", ENV_NAMES)
def test_steps_default_to_the_envs_episode_and_may_not_exceed_it(env):
    length = env_class(env).episode_length
    assert TrainConfig(env=env).steps == length
    TrainConfig(env=env, steps=1).validate()
    with pytest.raises(ConfigError, match=f"--steps {length + 1} is longer than {env}'s"):
        TrainConfig(env=env, steps=length + 1).validate()


@pytest.mark.parametrize("strategy", ["kfinal", "future", "episode", "random"])
def test_k_zero_is_refused_where_k_sets_the_relabelling(strategy):
    with pytest.raises(ConfigError, match="relabels nothing"):
        TrainConfig(strategy=strategy, k=0).validate()


@pytest.mark.parametrize("strategy", ["none", "final"])
def test_k_zero_is_accepted_where_k_is_not_used(strategy):
    TrainConfig(strategy=strategy, k=0).validate()


def test_a_grid_axis_named_twice_is_refused():
    with pytest.raises(ConfigError, match="names k twice"):
        parse_grid(("k=1,2", "k=4"))
    with pytest.raises(ConfigError, match="repeats a value"):
        parse_grid(("k=1,1",))


def test_flags_parse_as_true_and_false_in_a_grid():
    assert parse_grid(("normalize_observations=true,False",)) == {
        "normalize_observations": [True, False]
    }
    with pytest.raises(ConfigError, match="true/false"):
        parse_grid(("normalize_observations=yes",))


def _count_validations(monkeypatch) -> list:
    calls = []
    original = TrainConfig.validate
    monkeypatch.setattr(TrainConfig, "validate", lambda self: calls.append(1) or original(self))
    return calls


def test_a_huge_sweep_is_refused_before_any_run_is_built(monkeypatch):
    calls = _count_validations(monkeypatch)
    with pytest.raises(ConfigError, match="100,000 runs"):
        expand(SweepConfig(seeds=100_000))
    assert calls == []


def test_a_sweep_whose_buffers_exceed_host_memory_is_refused_on_a_cpu(monkeypatch):
    calls = _count_validations(monkeypatch)
    # 10,000 buffers of 10^6 transitions: over a terabyte, more than any CI machine has
    with pytest.raises(ConfigError, match="replay buffers need up to"):
        expand(SweepConfig(seeds=10_000))
    assert calls == []
    assert len(expand(SweepConfig(base=TrainConfig(buffer_capacity=10_000), seeds=3))) == 3


def test_every_env_stores_at_most_the_bound_the_size_check_assumes():
    for name in ENV_NAMES:
        env = make_env(name)
        floats = env.observation_size + env.action_size + env.goal_size
        assert floats <= grid.MAX_FLOATS_PER_TRANSITION, name


def test_hparams_hold_exactly_the_settings_declared_traced():
    names = {f.name for f in dataclasses.fields(HParams)}
    declared = {"dense" if name == "reward" else name for name in settings_of_role(TRACED)}
    assert names == declared
    assert set(grid.TRACED) == set(settings_of_role(TRACED))
    assert set(grid.STATIC) == set(settings_of_role(PROGRAM))


def _declarations_agree(config_class, hparams_class) -> bool:
    """Whether each traced setting of `config_class` has its field in `hparams_class`, and
    each field there a traced setting."""
    declared = set(config_module.hparam_names(config_class).values())
    return declared == {f.name for f in dataclasses.fields(hparams_class)}


def test_hparams_hold_one_field_per_traced_setting_in_its_declared_form():
    assert _declarations_agree(TrainConfig, HParams)
    hp = TrainConfig(reward="dense", k=3).hparams()
    assert hp.dense.dtype == jnp.bool_ and bool(hp.dense)
    assert hp.threshold == jnp.float32(TrainConfig().resolved_threshold)  # the env's default
    assert hp.strategy.dtype == jnp.int32 and hp.k.dtype == jnp.float32 and hp.k == 3


@dataclasses.dataclass(frozen=True)
class _WiderConfig(TrainConfig):
    """A traced setting added to `TrainConfig` only, and a program one."""

    beta: float = setting(0.5, TRACED)
    depth: int = setting(2, PROGRAM)


@flax.struct.dataclass
class _WiderHParams(HParams):
    """A traced field added to `HParams` only."""

    beta: jnp.ndarray


def test_a_traced_setting_added_in_one_place_only_is_caught(monkeypatch):
    assert not _declarations_agree(_WiderConfig, HParams)
    with pytest.raises(TypeError, match="beta"):
        _WiderConfig().hparams()
    assert not _declarations_agree(TrainConfig, _WiderHParams)
    monkeypatch.setattr(config_module, "HParams", _WiderHParams)
    with pytest.raises(TypeError, match="beta"):
        TrainConfig().hparams()


def test_what_a_program_compiles_in_follows_the_declared_roles():
    assert "beta" not in compiled_in(_WiderConfig()) and "depth" in compiled_in(_WiderConfig())
    assert _WiderConfig().traced_settings() == (*TrainConfig().traced_settings(), "beta")
    insert = TrainConfig(relabel="insert")
    assert set(TrainConfig().traced_settings()) - set(insert.traced_settings()) == {"strategy", "k"}
    assert {"strategy", "k"} <= set(compiled_in(insert))


def test_a_sweeps_programs_are_the_runs_with_equal_program_keys():
    axes = ("relabel=sample,insert", "strategy=final,future", "k=1,2", "alpha=0.1,0.2",
            "env=reacher,panda-reach", "reward=sparse,dense")  # fmt: skip
    runs = expand(SweepConfig(base=TrainConfig(buffer_capacity=10_000), grid=axes, seeds=2))
    by_program = {}
    for index, run in enumerate(runs):
        by_program.setdefault(program_key(run), []).append(index)
        # The sweep's key is the program key's swept part, named by PROGRAM_LABEL.
        named = dict(zip(grid.PROGRAM_LABEL, program_label(run), strict=False))
        assert named.items() <= json.loads(program_key(run)).items()
    assert sorted(group_runs(runs).values()) == sorted(by_program.values())
    assert len(by_program) == 2 * (1 + 3)  # per env: sample; insert x (final, future x k)


@pytest.mark.parametrize(
    "name, a, b",
    [("env", "reacher", "reacher-analytic"), ("control", "ee", "joints"),
     ("relabel", "sample", "insert"), ("hidden_dtype", "float32", "bfloat16"),
     ("normalize_observations", True, False)],
)  # fmt: skip
def test_every_program_setting_splits_programs(name, a, b):
    assert set(grid.STATIC) == {"env", "control", "relabel", "hidden_dtype",
                                "normalize_observations"}  # fmt: skip
    base = TrainConfig()
    runs = [dataclasses.replace(base, **{name: value}) for value in (a, b)]
    assert program_label(runs[0]) != program_label(runs[1])
    assert program_key(runs[0]) != program_key(runs[1])


def test_the_program_key_holds_every_compiled_setting_and_no_resumable_one():
    base = TrainConfig()
    assert program_key(dataclasses.replace(base, batch_size=128)) != program_key(base)
    for name, value in (("seed", 3), ("epochs", 7)):
        assert program_key(dataclasses.replace(base, **{name: value})) == program_key(base)


@pytest.mark.parametrize("name, value", [("k", 8), ("strategy", "final"), ("alpha", 0.1)])
def test_traced_settings_share_a_program_in_sample_mode_only_where_they_are_traced(name, value):
    other = dataclasses.replace(TrainConfig(), **{name: value})
    assert program_label(other) == program_label(TrainConfig())
    assert program_key(other) == program_key(TrainConfig())
    insert = dataclasses.replace(TrainConfig(relabel="insert"), **{name: value})
    split = name in ("k", "strategy")  # they set the copies stored in insert mode
    assert (program_label(insert) != program_label(TrainConfig(relabel="insert"))) == split
    assert (program_key(insert) != program_key(TrainConfig(relabel="insert"))) == split


def test_insert_mode_keeps_strategy_and_k_out_of_the_traced_settings():
    hp = TrainConfig(relabel="insert").hparams()
    assert hp.strategy is None and hp.k is None
    assert TrainConfig().hparams().strategy is not None


def test_an_insert_mode_trainer_refuses_traced_strategies_even_under_vmap():
    trainer = Trainer(TrainConfig(relabel="insert", strategy="kfinal", **TINY))
    traced = TrainConfig(strategy="future", **TINY).hparams()
    with pytest.raises(ValueError, match="compiled in"):
        trainer.epoch(None, traced)
    stacked = jax.tree.map(lambda *x: jnp.stack(x), traced, traced)
    with pytest.raises(ValueError, match="compiled in"):
        jax.vmap(trainer.epoch, in_axes=(None, 0))(None, stacked)


def test_report_is_the_reports_algorithm_and_quick_keeps_the_improvements():
    assert REPORT.relabel == "insert" and not REPORT.normalize_observations
    protocol = (REPORT.epochs, REPORT.eval_episodes, REPORT.k, REPORT.strategy)
    assert protocol == (40, 500, 4, "future")
    assert QUICK.relabel == "sample" and QUICK.normalize_observations
    assert dataclasses.replace(QUICK, epochs=40, eval_episodes=500) == TrainConfig()
