"""Command line of mjxher: `python train.py [quick|report|sweep] [--option value ...]`.

With no subcommand it runs `quick`: a short run that reaches a high success
rate on a CPU in a few minutes, with mjxher's improvements (sample-time
relabelling, normalised inputs). `report` runs the report's algorithm as written
(relabelling at insertion, raw inputs) with its protocol and settings; `sweep`
trains a grid of runs in one compiled program. Each subcommand's `--help` lists
every option.
"""

from __future__ import annotations

import signal

# Run as a script, Ctrl-C and SIGTERM are noted from here on, before the imports below
# (seconds): main() then stops cleanly (mjxher.host.signals.EARLY).
_early_signals: list[int] | None = None
if __name__ == "__main__":
    _early_signals = []
    for _signum in (signal.SIGINT, signal.SIGTERM):
        signal.signal(_signum, lambda signum, frame: _early_signals.append(signum))

# ruff: noqa: E402
import os
import sys
from typing import Annotated

# MuJoCo picks its OpenGL backend when first imported (below, through mjxher): without a
# display, `eval --video` renders off-screen through EGL unless MUJOCO_GL says otherwise.
if sys.platform == "linux" and not (os.environ.get("DISPLAY") or os.environ.get("WAYLAND_DISPLAY")):
    os.environ.setdefault("MUJOCO_GL", "egl")

import tyro

from mjxher.core.config import ConfigError
from mjxher.host import compile_cache, signals
from mjxher.host.experiment_file import expand_experiment_files
from mjxher.host.grid import SweepConfig
from mjxher.host.options import CLI_HELP, TrainCommand
from mjxher.host.orbax_quiet import drop_closed_loop_reports
from mjxher.host.presets import QUICK, REPORT
from mjxher.trained.evaluate import EvalConfig
from mjxher.trained.export import ExportConfig
from mjxher.trained.plot import PlotConfig

Command = (
    Annotated[
        TrainCommand,
        tyro.conf.subcommand(
            "quick",
            default=TrainCommand(QUICK),
            description="A short run that learns on a CPU in minutes: the report's protocol "
            "for 3 epochs, with sample-time relabelling and normalised inputs.",
        ),
    ]
    | Annotated[
        TrainCommand,
        tyro.conf.subcommand(
            "report",
            default=TrainCommand(REPORT),
            description="The report's algorithm as written (k relabelled copies stored per "
            "transition, raw inputs), protocol and settings.",
        ),
    ]
    | Annotated[
        SweepConfig,
        tyro.conf.subcommand(
            "sweep",
            default=SweepConfig(),
            description="A grid of runs (settings × seeds) trained together, e.g. "
            "`sweep --grid strategy=final,kfinal,future k=1,2,4,8 --seeds 5`; an "
            "experiment file (`sweep experiments/exp1_panda_report.toml`) gives its options.",
        ),
    ]
    | Annotated[
        PlotConfig,
        tyro.conf.subcommand(
            "plot",
            description="Success rate and return per epoch of run and sweep folders, one "
            "line per setup with its min-max band over seeds (`plot DIR ... --out fig.png`).",
        ),
    ]
    | Annotated[
        EvalConfig,
        tyro.conf.subcommand(
            "eval",
            description="Deterministic episodes of a trained run's checkpoint: success rate and "
            "average return (`eval RUN_DIR [--epoch E] [--run I] [--video FILE.gif]`).",
        ),
    ]
    | Annotated[
        ExportConfig,
        tyro.conf.subcommand(
            "export",
            description="A trained run's policy as plain arrays with its input layout, for "
            "mjxher.trained.policy's NumPy forward pass (`export RUN_DIR --out policy.npz`).",
        ),
    ]
)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else list(argv)
    if argv and argv[0].startswith("-") and argv[0] not in ("-h", "--help"):
        argv = ["quick", *argv]  # `train.py --epochs 5` means the default subcommand
    given = list(argv)  # as typed: the command a stopped run prints to resume it
    from mjxher.host.rundir import EXIT_CODES, RunError, resume_command

    if _early_signals is not None and _take_over_early_signals(argv):
        return _stopped(signals.EARLY[0])

    try:
        argv = expand_experiment_files(argv)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    config = tyro.cli(
        Command, args=argv, default=TrainCommand(QUICK), description=__doc__, registry=CLI_HELP
    )
    if isinstance(config, TrainCommand | SweepConfig):
        _name_versions_not_pinned()
    compile_cache.enable()
    drop_closed_loop_reports()  # the process's exception hooks: this entry point's to set
    try:
        if isinstance(config, PlotConfig):
            from mjxher.trained.plot import plot

            print(f"wrote {plot(config)}")
            return 0
        if isinstance(config, EvalConfig):
            from mjxher.trained.evaluate import main as eval_main

            return eval_main(config)
        if isinstance(config, ExportConfig):
            from mjxher.trained.export import main as export_main

            return export_main(config)
        if isinstance(config, SweepConfig):
            return sweep_main(config, given)
        from mjxher.host.run import train  # which validates the settings first

        summary = train(config.config, config.options)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except OSError as error:  # a full disk or a folder gone, where no finer message is given
        return _os_error(error)
    except KeyboardInterrupt as stop:  # before the run took signals over (or after)
        return _stopped(getattr(stop, "signum", signal.SIGINT))
    if summary["epochs_done"]:
        print(
            f"done ({summary['status']}): {summary['epochs_done']} epochs, final success "
            f"{summary['final_success_rate']:.1%}, best {summary['best_success_rate']:.1%}, "
            f"compile {summary['compile_seconds']:.1f} s, results in {summary['run_dir']}"
        )
    else:
        print(f"done ({summary['status']}): no epoch finished, results in {summary['run_dir']}")
    if summary["status"] in STOPPED_BY:
        print(f"resume with: {resume_command(given, '--run-name', summary['run_dir'])}")
        return _stopped(STOPPED_BY[summary["status"]])
    return EXIT_CODES[summary["status"]]


def sweep_main(sweep: SweepConfig, argv: list[str] | None = None) -> int:
    from mjxher.host.grid import expand, parse_grid
    from mjxher.host.rundir import EXIT_CODES, RunError, resume_command
    from mjxher.host.sweep import run_sweep

    expand(sweep)  # every run validated before anything is compiled
    if sweep.distributed:
        import dataclasses

        import jax

        try:
            jax.distributed.initialize(
                coordinator_address=sweep.coordinator_address,
                num_processes=sweep.num_processes,
                process_id=sweep.process_id,
            )
        except ValueError as error:  # no cluster JAX knows, and a setting left unset
            raise ConfigError(
                f"--distributed: {str(error).rstrip('.')}; outside a cluster JAX detects "
                "(SLURM, Open MPI, ...), give --coordinator-address HOST:PORT, "
                "--num-processes N and --process-id I"
            ) from None
        if sweep.memory_limit_gb is None:
            # Plan memory with this process's own device: another host's cannot be queried.
            limit = (jax.local_devices()[0].memory_stats() or {}).get("bytes_limit")
            sweep = dataclasses.replace(
                sweep, memory_limit_gb=limit / 2**30 if limit else float("inf")
            )
    try:
        result = run_sweep(sweep)
    except RunError as error:
        print(f"error: {error}", file=sys.stderr)
        return 1
    except OSError as error:
        return _os_error(error)
    except KeyboardInterrupt as stop:  # before the sweep took signals over
        return _stopped(getattr(stop, "signum", signal.SIGINT))
    status = result["status"]
    print(f"done ({status}): {len(result['summary'])} setups, results in {result['dir']}")
    axes = list(parse_grid(sweep.grid)) or ["strategy"]  # a setup is named by what varies
    for row in result["summary"]:
        print(
            "  " + " ".join(f"{axis}={row[axis]}" for axis in axes) + f" ({row['seeds']} seeds)"
            f"  final {row['final_success_mean']:6.1%} [{row['final_success_min']:.1%}, "
            f"{row['final_success_max']:.1%}]  best {row['best_success_mean']:6.1%}"
            + (f"  {row['diverged']} diverged" if row["diverged"] else "")
        )
    if status != "finished":
        print(f"resume with: {resume_command(argv or sys.argv[1:], '--name', result['dir'])}")
    if status in STOPPED_BY:
        return _stopped(STOPPED_BY[status])
    return EXIT_CODES[status]


def _take_over_early_signals(argv: list[str]) -> bool:
    """Hand the signals noted since the first line to mjxher.host.signals: a training command
    keeps noting them until its run takes them over; the tools get Python's usual
    KeyboardInterrupt back. Whether one came already."""
    if argv and argv[0] in ("plot", "eval", "export"):
        signal.signal(signal.SIGINT, signal.default_int_handler)
        signal.signal(signal.SIGTERM, signal.SIG_DFL)
        signals.EARLY.extend(_early_signals)  # once the first line's handler is gone
    else:
        signals.record_early(_early_signals)
    return bool(signals.EARLY)


def _name_versions_not_pinned() -> None:
    """A training run's first line, where its packages are not the tested set: results
    from other versions (a GPU machine's own, say) must say so (they record them too)."""
    from mjxher.host.provenance import differing_from_pins

    differ = differing_from_pins()
    if differ:
        print(f"note: not the tested set (constraints.txt): {', '.join(differ)}", flush=True)


def _os_error(error: OSError) -> int:
    """One line for a file that could not be written or read: which, and why."""
    where = f"{error.filename}: " if error.filename else ""
    print(f"error: {where}{error.strerror or error}", file=sys.stderr)
    return 1


# A stopped run's status, and the signal that stopped it.
STOPPED_BY = {"interrupted": signal.SIGINT, "terminated": signal.SIGTERM}


def _stopped(signum: int) -> int:
    """The last line of stderr and the shell's exit code (128 + the signal's number) of
    every stop by a signal, wherever it came: before the run began (all it prints), or
    while it sets up, compiles or trains (after the run's own lines, on stdout)."""
    print("terminated" if signum == signal.SIGTERM else "interrupted", file=sys.stderr)
    return 128 + signum


if __name__ == "__main__":
    sys.exit(main())
