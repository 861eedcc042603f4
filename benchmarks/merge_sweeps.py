"""One study run as several sweeps (parts), merged into one sweep folder.

    python -m benchmarks.merge_sweeps runs/gpu/kstudy-push-{none,future} --out runs/kstudy-push
    python -m benchmarks.sweep_markdown runs/kstudy-push       # its tables, as of one sweep
    python -m benchmarks.intervals runs/kstudy-push            # IQM and bootstrap CIs

A study that does not fit one session runs in parts (`train.py sweep` per strategy, say);
this writes the parts as one sweep folder with a sweep's files: results.csv (the runs
numbered anew, 0, 1, ..., part by part), summary.csv (computed as the sweep computes it,
`tables.summarize_setups`, with each setup's fewest and most epochs trained added),
sweep.json (every run's settings, with the part, its run number there, its program and
epochs trained; each part's grid, devices and provenance under `parts`) and timings.json
(the parts' programs, each naming its part). A merged folder is not a sweep to resume.

It refuses, with one `error:` line, parts that are not one study: base settings that
differ other than the grid's axes, the seed and where files go (another env, epochs or
learning rate, say), the same run (settings and seed) in two parts, or a part without
results.csv, sweep.json or timings.json. Parts cut short (fewer epochs trained than
their `epochs`) merge; the merge says so, and summary.csv shows it per setup.
"""

from __future__ import annotations

import dataclasses
import datetime
import json
import sys
from pathlib import Path

import tyro

from mjxher.core.config import ConfigError
from mjxher.host.grid import STATIC, TRACED, parse_grid, stored_programs
from mjxher.host.rundir import config_from_json, read_json, write_json
from mjxher.host.tables import read_table, summarize_setups, write_table

# What a part must hold: a finished or stopped sweep writes all three (a sweep killed
# outright has no timings.json yet).
PART_FILES = ("results.csv", "sweep.json", "timings.json")
# Base settings that may differ between parts: the seed (a part may run other seeds) and
# where and how often a part saved, which no number depends on.
MAY_DIFFER = ("seed", "out_dir", "run_name", "checkpoint", "keep_checkpoints")
SETTINGS = (*TRACED, *STATIC, "seed")


@dataclasses.dataclass(frozen=True)
class Args:
    parts: tyro.conf.Positional[tuple[Path, ...]]
    """Sweep folders of one study (each holds results.csv, sweep.json and timings.json)."""
    out: Path
    """The merged folder to write (new, or empty)."""


@dataclasses.dataclass
class Part:
    folder: Path
    settings: dict  # sweep.json
    rows: list[dict]  # results.csv
    timings: list[dict]  # timings.json


def read_part(folder: Path) -> Part:
    if not folder.is_dir():
        raise ConfigError(f"{folder} is not a folder")
    missing = [name for name in PART_FILES if not (folder / name).exists()]
    if missing:
        raise ConfigError(
            f"{folder} lacks {', '.join(missing)}: not a sweep that ended (a sweep writes "
            "results.csv after its first epoch, sweep.json when it starts, timings.json "
            "when it ends or is stopped)"
        )
    settings = read_json(folder / "sweep.json", hint="")
    rows = read_table(folder / "results.csv")
    try:
        timings = json.loads((folder / "timings.json").read_text())
    except ValueError as error:
        raise ConfigError(f"cannot read {folder / 'timings.json'} ({error})") from None
    if not isinstance(timings, list):
        raise ConfigError(f"{folder / 'timings.json'} is not a sweep's list of programs")
    runs = settings["runs"]
    for row in rows:
        index = row.get("run")
        if not isinstance(index, int) or not 0 <= index < len(runs):
            raise ConfigError(f"{folder}: results.csv has run {index}, sweep.json "
                              f"{len(runs)} runs (0 to {len(runs) - 1})")  # fmt: skip
        stored = runs[index]
        differ = [n for n in SETTINGS if n in row and n in stored and row[n] != stored[n]]
        if differ:
            raise ConfigError(f"{folder}: results.csv's run {index} is not sweep.json's "
                              f"(its {', '.join(differ)} differ)")  # fmt: skip
    return Part(folder, settings, rows, timings)


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_one_study(parts: list[Part]) -> list[str]:
    """The axes of the study (every part's grid axes); a `ConfigError` where the parts'
    base settings differ elsewhere (the seed and output settings apart), or where one run
    (its settings and seed) is in two parts."""
    axes = list(union_of_grids(parts))
    first = parts[0]
    for part in parts[1:]:
        names = dict.fromkeys([*first.settings["base"], *part.settings["base"]])
        differences = [
            f"{_flag(name)} ({first.settings['base'].get(name)!r} in {first.folder}, "
            f"{part.settings['base'].get(name)!r} in {part.folder})"
            for name in names
            if name not in (*axes, *MAY_DIFFER)
            and first.settings["base"].get(name) != part.settings["base"].get(name)
        ]
        if differences:
            raise ConfigError(
                f"the parts are not one study: their base settings differ other than the "
                f"grid's axes ({', '.join(axes) or 'none'}) and the seed: {'; '.join(differences)}"
            )
    seen: dict[str, tuple[Path, int]] = {}
    for part in parts:
        for index, run in enumerate(part.settings["runs"]):
            key = json.dumps({n: run.get(n) for n in SETTINGS}, sort_keys=True)
            if key in seen:
                where, other = seen[key]
                described = ", ".join(f"{n}={run.get(n)}" for n in [*axes, "seed"])
                raise ConfigError(
                    f"the same run ({described}) is in two parts: run {other} of {where} and "
                    f"run {index} of {part.folder}; merge each run once"
                )
            seen[key] = (part.folder, index)
    return axes


def union_of_grids(parts: list[Part]) -> dict[str, list]:
    """Each axis of the parts' grids with every value any part gives it, in order."""
    axes: dict[str, list] = {}
    for part in parts:
        for axis, values in parse_grid(tuple(part.settings.get("grid", ()))).items():
            axes.setdefault(axis, [])
            axes[axis] += [value for value in values if value not in axes[axis]]
    return axes


def _grid_value(value) -> str:
    return str(value).lower() if isinstance(value, bool) else str(value)


def merge(part_folders: list[Path], out: Path, print_fn=print) -> dict:
    """Write the merged folder; returns its summary rows. A `ConfigError` for parts that
    are not one study, and for an `out` that is a part or holds files."""
    if not part_folders:
        raise ConfigError("give the sweep folders to merge")
    if len(set(map(Path.resolve, part_folders))) < len(part_folders):
        raise ConfigError("a part is given twice")
    if out.resolve() in {folder.resolve() for folder in part_folders}:
        raise ConfigError(f"--out {out} is one of the parts; give a new folder")
    if out.exists() and (not out.is_dir() or any(out.iterdir())):
        raise ConfigError(f"--out {out} exists and is not an empty folder; choose another "
                          "or delete it")  # fmt: skip
    parts = [read_part(folder) for folder in part_folders]
    check_one_study(parts)
    base = parts[0].settings["base"]
    config = config_from_json(base, source=str(parts[0].folder / "sweep.json"))

    rows, runs, timings = [], [], []
    for number, part in enumerate(parts):
        # The label of the program that trained each run (timings.json's `program`).
        source = str(part.folder / "sweep.json")
        programs = {index: program["label"] for program in stored_programs(part.settings, source)
                    for index in program["runs"]}  # fmt: skip
        renumbered: dict[int, int] = {}
        epochs_done: dict[int, int] = {}
        for row in part.rows:
            epochs_done[row["run"]] = epochs_done.get(row["run"], 0) + 1
        for index, run in enumerate(part.settings["runs"]):
            if index not in epochs_done:
                continue  # no epoch of it finished: not in any table
            renumbered[index] = len(runs)
            runs.append({**run, "part": number, "part_dir": str(part.folder), "part_run": index,
                         "program": programs[index],
                         "epochs_done": epochs_done[index]})  # fmt: skip
        rows += [{**row, "run": renumbered[row["run"]]} for row in part.rows]
        timings += [{**timing, "part": str(part.folder)} for timing in part.timings]

    rows.sort(key=lambda row: (row["epoch"], row["run"]))  # as a sweep writes them
    summary = summarize_setups(rows)
    by_setup: dict[tuple, list[int]] = {}
    for run in runs:
        by_setup.setdefault(tuple(run.get(n) for n in SETTINGS if n != "seed"), []).append(
            run["epochs_done"]
        )
    for row in summary:
        done = by_setup[tuple(row.get(n) for n in SETTINGS if n != "seed")]
        row["epochs_done_min"], row["epochs_done_max"] = min(done), max(done)

    out.mkdir(parents=True, exist_ok=True)
    grid = [f"{axis}=" + ",".join(_grid_value(v) for v in values)
            for axis, values in union_of_grids(parts).items()]  # fmt: skip
    write_table(out / "results.csv", rows)
    write_table(out / "summary.csv", summary)
    write_json(out / "sweep.json", {
        "base": base, "grid": grid, "seeds": len({run["seed"] for run in runs}), "runs": runs,
        "parts": [{"dir": str(part.folder), "runs": len(part.settings["runs"]),
                   **{k: v for k, v in part.settings.items() if k not in ("base", "runs")}}
                  for part in parts],
        "merged": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
    })  # fmt: skip
    write_json(out / "timings.json", timings)

    trained = sorted({run["epochs_done"] for run in runs})
    if len(trained) > 1 or trained[-1] != config.epochs:
        per_part = []
        for number, part in enumerate(parts):
            done = sorted({run["epochs_done"] for run in runs if run["part"] == number})
            per_part.append(f"{part.folder}: {', '.join(map(str, done))}")
        print_fn(f"note: the runs trained {trained[0]} to {trained[-1]} of {config.epochs} "
                 f"epochs ({'; '.join(per_part)}); summary.csv gives each setup's "
                 "epochs_done_min and epochs_done_max")  # fmt: skip
    for key in ("commit", "device", "versions"):
        values = {json.dumps(part.settings.get(key), sort_keys=True) for part in parts}
        if len(values) > 1:
            print_fn(f"note: the parts differ in {key} (sweep.json's parts list each one's)")
    print_fn(f"merged {len(parts)} parts, {len(runs)} runs in {len(summary)} setups, into {out}")
    return {"summary": summary, "runs": runs, "rows": rows}


def main(argv: list[str] | None = None) -> int:
    args = tyro.cli(Args, args=argv)
    try:
        merge(list(args.parts), args.out)
    except ConfigError as error:
        print(f"error: {error}", file=sys.stderr)
        return 2
    except OSError as error:
        where = f"{error.filename}: " if error.filename else ""
        print(f"error: {where}{error.strerror or error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
