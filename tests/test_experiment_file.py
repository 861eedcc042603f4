"""Experiment files: a sweep's options in TOML, read in place of the file's path."""

from pathlib import Path

import pytest
import tyro

from mjxher.core.config import ConfigError
from mjxher.host.experiment_file import expand_experiment_files
from mjxher.host.grid import SweepConfig

ROOT = Path(__file__).resolve().parents[1]


def sweep_of(*argv) -> SweepConfig:
    expanded = expand_experiment_files(["sweep", *map(str, argv)])
    return tyro.cli(SweepConfig, args=expanded[1:])


def test_the_report_variant_of_experiment_2_reads_as_written():
    sweep = sweep_of(ROOT / "experiments" / "exp2_reacher_report.toml")
    assert sweep.name == "exp2_reacher_report" and sweep.seeds == 5
    assert sweep.grid == ("strategy=final,kfinal,future",)
    base = sweep.base
    assert (base.env, base.threshold, base.k) == ("reacher", 0.015, 4)
    assert base.relabel == "insert" and base.normalize_observations is False


def test_options_after_the_file_override_it():
    sweep = sweep_of(ROOT / "experiments" / "exp2_reacher_report.toml", "--seeds", "2", "--k", "8")
    assert sweep.seeds == 2 and sweep.base.k == 8


@pytest.mark.parametrize(
    "path", sorted((ROOT / "experiments").glob("*.toml")), ids=lambda p: p.name
)
def test_every_shipped_experiment_file_is_valid(path):
    sweep = sweep_of(path)
    assert sweep.name == path.stem
    sweep.base.validate()


@pytest.mark.parametrize(
    "text, message",
    [
        ('colour = "red"\n', "key 'colour' is not an option"),
        (
            '[run]\nenviron = "reacher"\n',
            "[run] key 'environ' is not an option (did you mean env?)",
        ),
        ("seeds = \n", "is not valid TOML"),
        ("run = 3\n", "run must be a table, [run]"),
    ],
)
def test_a_bad_file_is_named_with_its_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ConfigError, match="experiment file") as error:
        expand_experiment_files(["sweep", str(path)])
    assert str(path) in str(error.value) and message in str(error.value)
