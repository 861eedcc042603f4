"""Command line of mjxher: `python train.py [quick|report] [--option value ...]`.

With no subcommand it runs `quick`: a short run that reaches a high success
rate on a CPU in a few minutes. `report` starts from the report's protocol and
settings. Every option of either is listed by `python train.py report --help`.
"""

from __future__ import annotations

import dataclasses
import sys
from typing import Annotated

import tyro

from mjxher.config import ConfigError, TrainConfig

REPORT = TrainConfig()
QUICK = dataclasses.replace(REPORT, epochs=5, cycles=20, eval_episodes=200, threshold=0.05)

Command = (
    Annotated[
        TrainConfig,
        tyro.conf.subcommand(
            "quick", default=QUICK, description="A short run that learns on a CPU in minutes."
        ),
    ]
    | Annotated[
        TrainConfig,
        tyro.conf.subcommand(
            "report", default=REPORT, description="The report's protocol and settings."
        ),
    ]
)


def main(argv: list[str] | None = None) -> int:
    config = tyro.cli(Command, args=argv, default=QUICK, description=__doc__)
    try:
        config.validate()
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    from mjxher.run import train  # imports jax and MuJoCo only once the settings are valid

    summary = train(config)
    best = summary["best_success_rate"]
    print(
        f"done ({summary['status']}): {summary['epochs_done']} epochs, final success "
        f"{summary['final_success_rate']:.1%}, best {best:.1%}, compile "
        f"{summary['compile_seconds']:.1f} s, results in {summary['run_dir']}"
    )
    return 0 if summary["status"] == "finished" else 130


if __name__ == "__main__":
    sys.exit(main())
