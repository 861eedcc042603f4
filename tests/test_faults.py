"""What a run survives: bad names and directories, signals, damaged checkpoints, a failed
save, a resume with other settings, a second process, divergence (docs/FAULTS.md).

All on the tiny closed-form protocol: one program, compiled once for the session
(subprocesses load it from the persistent compile cache)."""

import contextlib
import errno
import io
import json
import os
import queue
import resource
import shlex
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import jax
import pytest
from protocols import (
    CLI,
    ROOT,
    TINY,
    TINY_FLAGS,
    Run,
    cli,
    largest_data_file,
    one_error_line,
    train_process,
    truncate,
)

from mjxher import ConfigError
from mjxher.host.checkpoint import FINGERPRINT, Checkpointer
from mjxher.host.grid import SweepConfig
from mjxher.host.lock import DirectoryLock
from mjxher.host.resume import SWEEP, check_resume
from mjxher.host.run import train
from mjxher.host.tables import read_history

SINGLE = Run(TINY).but(epochs=2, checkpoint=True)
TIMES = ("epoch_seconds", "env_steps_per_s", "updates_per_s")


def quiet(*_):
    pass


def without_times(rows: list[dict]) -> list[dict]:
    return [{k: v for k, v in row.items() if k not in TIMES} for row in rows]


@pytest.fixture(scope="module")
def finished(tmp_path_factory):
    """A 2-epoch run trained straight: two checkpoints, two rows."""
    out = tmp_path_factory.mktemp("runs")
    run = SINGLE.but(out_dir=out, run_name="straight")
    train(*run, print_fn=quiet, tensorboard=False)
    return run


def copy_of(finished, tmp_path, name="copy"):
    shutil.copytree(finished.dir, tmp_path / name)
    return finished.but(out_dir=tmp_path, run_name=name)


def snapshot(run_dir: Path) -> dict:
    return {str(p.relative_to(run_dir)): p.read_bytes() for p in sorted(run_dir.rglob("*"))
            if p.is_file() and p.name != ".lock"}  # fmt: skip


def command(*args) -> tuple[int, str, str]:
    """train.py ARGS in a subprocess, as a user runs it: exit code, stdout, stderr."""
    done = train_process(*args)
    return done.returncode, done.stdout, done.stderr


# Names and directories.


@pytest.mark.parametrize(
    "flag", ["--run-name", pytest.param("sweep --name", marks=pytest.mark.long)]
)
@pytest.mark.parametrize("name", ["../x", "a/b", "..", "."])
def test_names_that_leave_the_out_dir_are_refused(flag, name, tmp_path):
    out = tmp_path / "out"
    command, _, option = flag.rpartition(" ")
    code, _, err = cli(command or "quick", *TINY_FLAGS, "--out-dir", out, option, name)
    assert code == 2
    assert "must be a plain directory name" in one_error_line(err)
    assert sorted(p.name for p in tmp_path.iterdir()) == []  # nothing made, in or beside it


@pytest.mark.parametrize("flag", ["--run-name", "sweep --name"])
@pytest.mark.parametrize(
    "name, message",
    [("x" * 300, "is 300 bytes long; a directory name may have at most 255"),
     (b"caf\xe9".decode("utf-8", "surrogateescape"), "is not valid UTF-8")],
)  # fmt: skip
def test_names_no_directory_can_have_are_refused_by_their_flag(flag, name, message, tmp_path):
    verb, _, option = flag.rpartition(" ")
    code, _, err = command(verb or "quick", *TINY_FLAGS, "--out-dir", tmp_path, option, name)
    line = one_error_line(err)
    assert code == 2 and line.startswith(f"error: {option} ") and message in line
    assert list(tmp_path.iterdir()) == []


@pytest.mark.long  # two fresh processes; the other folder checks stay in the default tier
def test_a_run_and_a_sweep_refuse_each_others_directory(finished, tmp_path):
    (tmp_path / "sw").mkdir()
    (tmp_path / "sw" / "sweep.json").write_text('{"base": {}, "runs": []}')
    code, _, err = command("report", *TINY_FLAGS, "--out-dir", tmp_path, "--run-name", "sw")
    assert code == 2 and "holds a sweep (sweep.json); choose another --run-name" in one_error_line(
        err
    )
    copy_of(finished, tmp_path)
    code, _, err = command("sweep", *TINY_FLAGS, "--out-dir", tmp_path, "--name", "copy")
    assert (
        code == 2
        and "holds a single run (config.json); choose another --name" in one_error_line(err)
    )


# One fresh process each; the long tier has the other shapes.
@pytest.mark.parametrize(
    "content",
    [
        "[]",
        *(pytest.param(c, marks=pytest.mark.long) for c in ("{}", '"text"', '{"env": "reacher"}')),
    ],
)
def test_a_settings_file_that_is_not_mjxhers_is_one_error_line(finished, tmp_path, content):
    copy_of(finished, tmp_path)
    (tmp_path / "copy" / "config.json").write_text(content)
    before = snapshot(tmp_path / "copy")
    for args in (["quick", *TINY_FLAGS, "--out-dir", tmp_path, "--run-name", "copy"],
                 ["eval", tmp_path / "copy"], ["export", tmp_path / "copy"]):  # fmt: skip
        code, _, err = command(*args)
        line = one_error_line(err)
        assert code == 2 and "config.json is not mjxher's config.json: it " in line, line
    assert snapshot(tmp_path / "copy") == before


@pytest.mark.parametrize("command", ["quick", "sweep"])
def test_an_out_dir_that_cannot_be_made_or_written_is_refused(command, tmp_path):
    file = tmp_path / "file"
    file.write_text("")
    code, _, err = cli(command, *TINY_FLAGS, "--out-dir", file / "runs")
    assert code == 2 and "Not a directory" in one_error_line(err)
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        code, _, err = cli(command, *TINY_FLAGS, "--out-dir", locked)
        assert code == 2 and "Permission denied" in one_error_line(err)


# Signals: train.py in a subprocess, the signal sent when a line appears.


def start(*args, cache: str):
    """train.py in a subprocess, its stdout lines in a queue (None at the end)."""
    env = {
        **os.environ,
        "PYTHONUNBUFFERED": "1",
        "JAX_PLATFORMS": "cpu",
        "JAX_COMPILATION_CACHE_DIR": cache,
        "JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES": "0",
    }
    process = subprocess.Popen(
        [sys.executable, "train.py", *map(str, args)], cwd=ROOT, env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
    )  # fmt: skip
    lines: queue.Queue = queue.Queue()

    def read():
        for line in process.stdout:
            lines.put(line)
        lines.put(None)

    threading.Thread(target=read, daemon=True).start()
    return process, lines


def signal_on(process, lines, prefix: str, signum: int, timeout: float = 300):
    """Send `signum` when a stdout line starts with `prefix`; every stdout line and stderr
    once the process ends."""
    seen = []
    while (line := lines.get(timeout=timeout)) is not None:
        seen.append(line.rstrip("\n"))
        if line.startswith(prefix):
            process.send_signal(signum)
            break
    while (line := lines.get(timeout=timeout)) is not None:
        seen.append(line.rstrip("\n"))
    process.wait(timeout=timeout)
    stderr = process.stderr.read()
    process.stdout.close()
    process.stderr.close()
    return seen, stderr


@pytest.fixture(scope="module")
def cache_dir(finished):  # the fixture compiled the program into the session's cache
    return jax.config.jax_compilation_cache_dir


def test_ctrl_c_while_compiling_stops_cleanly_and_says_how_to_resume(cache_dir, tmp_path):
    process, lines = start("quick", *TINY_FLAGS, "--epochs", 2, "--out-dir", tmp_path,
                           cache=cache_dir)  # fmt: skip
    stdout, stderr = signal_on(process, lines, "compiling", signal.SIGINT)
    assert process.returncode == 130, stderr
    assert stderr.strip().splitlines()[-1] == "interrupted", stderr  # as a stop before the run
    assert "Traceback" not in stderr and not any(line.startswith("epoch") for line in stdout)
    assert "Exception ignored" not in stderr  # a signal inside JAX's gc callback is redelivered
    (run_dir,) = tmp_path.iterdir()  # the default name, with its timestamp
    assert json.loads((run_dir / "summary.json").read_text())["status"] == "interrupted"
    assert stdout[-1] == "resume with: " + shlex.join(
        ["python", "train.py", "quick", *TINY_FLAGS, "--epochs", "2", "--out-dir",
         str(tmp_path), "--run-name", run_dir.name]
    )  # fmt: skip


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
@pytest.mark.parametrize("after_s", [0.3, 1.5, 4.0])
def test_a_stop_in_the_first_seconds_is_one_line_and_its_exit_code(
    cache_dir, tmp_path, signum, after_s
):
    """While Python imports JAX and MJX, before any run began (or, where the imports are
    quick, while it compiles): never a traceback, never swallowed (training to the end),
    nothing half-written; stderr's last line names the stop."""
    process, lines = start("quick", *TINY_FLAGS, "--epochs", 2, "--out-dir", tmp_path,
                           cache=cache_dir)  # fmt: skip
    time.sleep(after_s)
    process.send_signal(signum)
    stdout = []
    while (line := lines.get(timeout=300)) is not None:
        stdout.append(line)
    process.wait(timeout=60)
    stderr = process.stderr.read()
    assert process.returncode == 128 + signum, stderr
    assert stderr.strip().splitlines()[-1] in ("interrupted", "terminated"), stderr
    assert "Traceback" not in stderr and "Exception ignored" not in stderr
    assert not any(line.startswith("epoch") for line in stdout)
    for run_dir in tmp_path.iterdir():  # a run stopped as it began: no epoch, no row
        assert not (run_dir / "metrics.csv").exists() or read_history(run_dir) == []


def test_sigterm_finishes_the_epoch_in_flight_and_the_resume_is_exact(cache_dir, tmp_path):
    """SIGTERM while epoch 2 computes: epoch 2 is kept, the run says so and exits 143;
    the printed command resumes it, to the same numbers as 4 epochs straight."""
    process, lines = start("quick", *TINY_FLAGS, "--epochs", 4, "--out-dir", tmp_path,
                           cache=cache_dir)  # fmt: skip
    stdout, stderr = signal_on(process, lines, "epoch   1/4", signal.SIGTERM)
    assert process.returncode == 143, stderr
    assert "Traceback" not in stderr and stderr.strip().splitlines()[-1] == "terminated"
    (run_dir,) = tmp_path.iterdir()
    summary = json.loads((run_dir / "summary.json").read_text())
    assert summary["status"] == "terminated" and summary["epochs_done"] >= 2
    done = summary["epochs_done"]
    assert f"terminated (SIGTERM): epochs 1-{done} are saved in {run_dir}" in stdout
    assert Checkpointer(run_dir / "checkpoints").latest_step() == done
    assert [row["epoch"] for row in read_history(run_dir)] == list(range(1, done + 1))

    command = shlex.split(stdout[-1].removeprefix("resume with: "))
    assert command[:2] == ["python", "train.py"] and command[-2:] == ["--run-name", run_dir.name]
    code, out, _ = cli(*command[2:])
    assert code == 0 and f"resumed {run_dir} at epoch {done}" in out
    straight = SINGLE.but(epochs=4, out_dir=tmp_path / "straight")
    train(*straight, print_fn=quiet, tensorboard=False)
    (straight_dir,) = (tmp_path / "straight").iterdir()
    assert without_times(read_history(run_dir)) == without_times(read_history(straight_dir))


# One signal, wherever it lands. Before every line of the host loop, of the signals' own
# code and of the `with` blocks between them, a trace function calls the handler: what
# it raises is raised at that line, as a signal's handler does.


class FakeCheckpointer:
    def __init__(self):
        self.saved = []

    def save(self, step, state, wait=False):
        self.saved.append(step)

    def wait(self):
        pass


def one_sigterm_before_line(n: int, epochs: int = 3) -> dict | None:
    """`run_epochs` of `epochs` fake epochs, one SIGTERM handled before the n-th line run in
    epochs.py, signals.py or the contextlib code their `with` blocks call; None when the
    loop runs fewer lines. `status` is "raised" where `Stopped` left the loop (before it
    began or after it ended: the caller's to handle, as a stop while compiling)."""
    import mjxher.host.epochs as epochs_module
    import mjxher.host.signals as signals_module
    from mjxher.host.epochs import DeferredWrite, run_epochs
    from mjxher.host.signals import Stopped, StopSignals

    ours = {epochs_module.__file__, signals_module.__file__}

    def traced(frame) -> bool:
        if frame.f_code.co_filename == contextlib.__file__:
            frame = frame.f_back  # contextlib's frames where our code is their caller
        return frame is not None and frame.f_code.co_filename in ours

    stop, checkpointer = StopSignals(), FakeCheckpointer()
    dispatched, written, lines, came = [], [], [0], []

    def step(state):
        dispatched.append(state + 1)
        return state + 1, {}

    def each_line(frame, event, arg):
        if event == "line":
            lines[0] += 1
            if lines[0] == n:
                came.append(len(dispatched))
                stop._handle(signal.SIGTERM, frame)
        return each_line

    previous = sys.gettrace()
    sys.settrace(lambda frame, event, arg: each_line if traced(frame) else None)
    try:
        _, done, status = run_epochs(step, 0, 0, epochs, checkpointer, stop,
                                     lambda epoch, *_: DeferredWrite(lambda: written.append(epoch)),
                                     quiet)  # fmt: skip
    except Stopped:
        done, status = None, "raised"
    finally:
        sys.settrace(previous)
    if not came:
        return None
    return {"in_flight": came[0], "done": done, "status": status, "saved": checkpointer.saved,
            "written": written}  # fmt: skip


def test_one_sigterm_anywhere_in_the_loop_keeps_the_epoch_in_flight():
    """Wherever one signal lands, every epoch dispatched before it is finished, saved and
    written, and the loop says how it stopped: one signal never stops at once."""
    n, lost = 1, []
    while (run := one_sigterm_before_line(n)) is not None:
        everything = run["written"] == [1, 2, 3]
        kept = run["saved"] == run["written"] == list(range(1, len(run["written"]) + 1))
        said = (
            run["status"] == "terminated" and run["done"] == len(run["written"])
            or run["status"] == "finished" and everything
            or run["status"] == "raised" and (run["in_flight"] == 0 or everything)
        )  # fmt: skip
        if not (kept and said and len(run["written"]) >= run["in_flight"]):
            lost.append((n, run))
        n += 1
    assert n > 100 and not lost


def test_one_signal_delivered_again_counts_once(monkeypatch):
    """A signal that lands in JAX's gc callback (which would swallow `Stopped`) is raised
    again a moment later: that second delivery is the same signal, not a second one."""
    from mjxher.host import signals as signals_module
    from mjxher.host.signals import EPOCH, Stopped, StopSignals

    again = []

    class Timer:  # the delivery again, which the test makes by hand
        def __init__(self, delay, function, args):
            self.args = args

        def start(self):
            again.append(self.args)

    monkeypatch.setattr(signals_module.threading, "Timer", Timer)

    def _xla_gc_callback():
        return sys._getframe()

    stop = StopSignals()  # its mode is NOW: a signal stops at once, but not in there
    stop._handle(signal.SIGINT, _xla_gc_callback())
    assert again == [(signal.SIGINT,)] and stop.count == 1
    with pytest.raises(Stopped):
        stop._handle(signal.SIGINT, None)  # delivered again, outside the callback
    assert stop.count == 1

    stop, again[:] = StopSignals(), []
    with stop.mode(EPOCH):
        stop._handle(signal.SIGTERM, None)  # the first: the epoch in flight is finished
        stop._handle(signal.SIGTERM, _xla_gc_callback())  # a second, in there
        assert stop.count == 2 and again == [(signal.SIGTERM,)]
        with pytest.raises(Stopped):
            stop._handle(signal.SIGTERM, None)  # delivered again: it stops, still two
    assert stop.count == 2


# Damaged checkpoints.


def zero_bytes(step_dir: Path) -> None:
    """Bytes that orbax reads back without an error, as wrong numbers."""
    path = largest_data_file(step_dir)
    with open(path, "r+b") as f:
        f.seek(path.stat().st_size // 2)
        f.write(bytes(64))


def delete_manifest(step_dir: Path) -> None:
    (step_dir / "default" / "manifest.ocdbt").unlink()


def zero_bytes_and_delete_the_fingerprint(step_dir: Path) -> None:
    """Wrong bytes, and nothing left to tell them from the saved ones."""
    zero_bytes(step_dir)
    (step_dir / FINGERPRINT).unlink()


def epoch_1s_arrays_without_the_fingerprint(step_dir: Path) -> None:
    """Arrays that orbax reads whole but are not the epoch's (epoch 1's files), and
    nothing left to tell them from the saved ones."""
    shutil.rmtree(step_dir / "default")
    shutil.copytree(step_dir.parent / "1" / "default", step_dir / "default")
    (step_dir / FINGERPRINT).unlink()


@pytest.mark.parametrize(
    "damage", [truncate, zero_bytes, delete_manifest, epoch_1s_arrays_without_the_fingerprint]
)
def test_a_damaged_checkpoint_falls_back_to_the_one_before(finished, tmp_path, damage):
    config = copy_of(finished, tmp_path)
    run_dir = tmp_path / "copy"
    damage(run_dir / "checkpoints" / "2")
    lines = []
    summary = train(*config, print_fn=lines.append, tensorboard=False)
    skipped = [line for line in lines if line.startswith("skipped the checkpoint of epoch 2 (")]
    assert (
        len(skipped) == 1 and str(tmp_path / "copy" / "checkpoints-set-aside" / "2") in skipped[0]
    )
    assert f"resumed {run_dir} at epoch 1" in lines
    assert summary["status"] == "finished"
    # Epoch 2 is computed again from epoch 1's state: the same numbers as before.
    straight = read_history(finished.dir)
    assert without_times(read_history(run_dir)) == without_times(straight)
    assert Checkpointer(run_dir / "checkpoints").all_steps() == [1, 2]


def test_no_readable_checkpoint_is_one_error_naming_each(finished, tmp_path):
    """Both checkpoints cut short, in a fresh process as a user runs it: orbax gives up on
    reads still in flight, whose coroutines raise as they are discarded; the user reads
    the one error line (a sweep's: test_sweep)."""
    copy_of(finished, tmp_path)
    truncate(tmp_path / "copy" / "checkpoints" / "2")
    truncate(tmp_path / "copy" / "checkpoints" / "1")
    before = snapshot(tmp_path / "copy")
    code, _, err = command("quick", *TINY_FLAGS, "--epochs", 3, "--out-dir", tmp_path,
                           "--run-name", "copy")  # fmt: skip
    line = one_error_line(err)
    assert code == 1 and "no checkpoint of" in line
    assert "epoch 2: " in line and "epoch 1: " in line and "cannot be read" in line
    assert snapshot(tmp_path / "copy") == before


@pytest.mark.parametrize("damage", ["fingerprint", "weights"])
def test_eval_and_export_never_use_an_unchecked_or_non_finite_policy(finished, tmp_path, damage):
    """Epoch 2 without its fingerprint (its bytes zeroed: nothing tells them from the saved
    ones), or saved whole with NaN weights: by default the newest usable epoch is used,
    saying so; chosen with --epoch, it is one error line naming it and what to do."""
    copy_of(finished, tmp_path)
    step = tmp_path / "copy" / "checkpoints" / "2"
    if damage == "fingerprint":
        zero_bytes_and_delete_the_fingerprint(step)
        why = f"{step} has no {FINGERPRINT}"
    else:
        save_with_nan_actor(step)
        why = f"{step} holds a policy whose weights are not finite"
    code, out, err = cli("eval", tmp_path / "copy", "--episodes", 2)
    assert code == 0 and "epoch 1: success" in out
    assert err.startswith(f"note: {why}") and err.strip().endswith("using an older epoch")
    for verb in ("eval", "export"):
        code, out, err = cli(verb, tmp_path / "copy", "--epoch", 2)
        line = one_error_line(err)
        assert code == 2 and line.startswith(f"error: {why}")
        assert line.endswith("; choose another --epoch (1)")
    assert not list((tmp_path / "copy").glob("*.npz"))


def save_with_nan_actor(step_dir: Path) -> None:
    """The epoch saved again, whole and with its fingerprint, its actor's weights NaN."""
    import jax.numpy as jnp
    import orbax.checkpoint as ocp

    with pytest.warns(UserWarning, match="Sharding info not provided"):
        state = ocp.PyTreeCheckpointer().restore(step_dir / "default")
    state = jax.tree.map(jnp.asarray, state)
    actor = state["sac"]["actor_params"]
    state["sac"]["actor_params"] = jax.tree.map(lambda x: jnp.full_like(x, jnp.nan), actor)
    shutil.rmtree(step_dir)
    checkpointer = Checkpointer(step_dir.parent)
    checkpointer.save(int(step_dir.name), state)
    checkpointer.close()


# Damaged tables.


@pytest.mark.parametrize("checkpoints", ["intact", "unreadable"])
def test_a_metrics_csv_of_other_columns_without_metrics_jsonl_is_one_error_line(
    finished, tmp_path, checkpoints
):
    """No row of it can be resumed, whether or not a checkpoint can: refused before
    anything is read or written."""
    copy_of(finished, tmp_path)
    run_dir = tmp_path / "copy"
    (run_dir / "metrics.jsonl").unlink()
    (run_dir / "metrics.csv").write_text("step,loss\n1,0.5\n2,0.25\n")
    if checkpoints == "unreadable":
        for step in ("1", "2"):
            truncate(run_dir / "checkpoints" / step)
    before = snapshot(run_dir)
    code, _, err = cli("quick", *TINY_FLAGS, "--epochs", 3, "--out-dir", tmp_path,
                       "--run-name", "copy")  # fmt: skip
    assert code == 2 and one_error_line(err) == (
        f"error: {run_dir / 'metrics.csv'} is not mjxher's: its rows lack epoch, "
        f"eval_success_rate; restore it, choose another --run-name, or delete {run_dir} to "
        "start over"
    )
    assert snapshot(run_dir) == before


def test_a_metrics_csv_damaged_in_the_middle_is_one_error_line_without_metrics_jsonl(
    finished, tmp_path
):
    """metrics.csv is read by the reader of results.csv: a damaged row before the last is
    refused, naming its line, where metrics.jsonl holds no rows to read instead."""
    copy_of(finished, tmp_path)
    run_dir = tmp_path / "copy"
    before_rows = read_history(run_dir)
    lines = (run_dir / "metrics.csv").read_text().splitlines(keepends=True)
    (run_dir / "metrics.csv").write_text(lines[0] + lines[1][:30] + "\n" + "".join(lines[2:]))
    assert read_history(run_dir) == before_rows  # metrics.jsonl's
    (run_dir / "metrics.jsonl").unlink()
    before = snapshot(run_dir)
    code, _, err = cli("quick", *TINY_FLAGS, "--epochs", 3, "--out-dir", tmp_path,
                       "--run-name", "copy")  # fmt: skip
    assert code == 2 and one_error_line(err) == (
        f"error: {run_dir / 'metrics.csv'}, line 2, is damaged; restore it, or delete its "
        "folder to start over"
    )
    assert snapshot(run_dir) == before


def test_a_sweeps_results_csv_of_other_columns_is_refused_on_resume(tmp_path):
    (tmp_path / "results.csv").write_text("step,loss\n1,0.5\n")
    sweep = SweepConfig(base=TINY)
    with pytest.raises(ConfigError) as error:
        check_resume(tmp_path, SWEEP, sweep, [], [])
    assert str(error.value).startswith(
        f"{tmp_path / 'results.csv'} is not mjxher's: its rows lack run, epoch, eval_success_rate"
    )


def bad_middle_line(path: Path) -> None:
    lines = path.read_text().splitlines(keepends=True)
    path.write_text(lines[0] + "{not json\n" + "".join(lines[1:]))


@pytest.mark.parametrize("damage", [Path.unlink, bad_middle_line], ids=["deleted", "bad line"])
def test_a_damaged_metrics_jsonl_is_rebuilt_from_metrics_csv(finished, tmp_path, damage):
    """Its checkpoints and metrics.csv are intact: the run resumes with its rows whole."""
    config = copy_of(finished, tmp_path)
    run_dir = tmp_path / "copy"
    before = read_history(run_dir)
    damage(run_dir / "metrics.jsonl")
    assert read_history(run_dir) == before  # the same numbers, read back from the CSV
    lines = []
    summary = train(*config.but(epochs=3), print_fn=lines.append, tensorboard=False)
    assert f"resumed {run_dir} at epoch 2" in lines and summary["status"] == "finished"
    rows = [json.loads(line) for line in (run_dir / "metrics.jsonl").read_text().splitlines()]
    assert without_times(rows[:2]) == without_times(before) and len(rows) == 3


# A failed save.


class FillsTheDisk(io.StringIO):
    """stdout that, once epoch 1's line is written, limits the size of any file this
    process writes (writes past it fail with EFBIG, as on a full disk)."""

    def write(self, text):
        if text.startswith("epoch   1/"):
            resource.setrlimit(resource.RLIMIT_FSIZE, (16_384, resource.RLIM_INFINITY))
        return super().write(text)


def test_a_failed_save_is_one_error_and_keeps_the_last_good_checkpoint(finished, tmp_path):
    """The disk fills up after epoch 1: the save of epoch 2 fails."""
    argv = ["quick", *TINY_FLAGS, "--epochs", "3", "--out-dir", tmp_path, "--run-name", "full"]
    run_dir = tmp_path / "full"
    soft, hard = resource.getrlimit(resource.RLIMIT_FSIZE)
    previous = signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # else the kernel kills us
    out, err = FillsTheDisk(), io.StringIO()
    try:
        with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
            code = CLI.main([str(arg) for arg in argv])
    finally:
        resource.setrlimit(resource.RLIMIT_FSIZE, (soft, hard))
        signal.signal(signal.SIGXFSZ, previous)
    assert code == 1
    assert one_error_line(err.getvalue()) == (
        f"error: could not save the checkpoint of epoch 2 to {run_dir / 'checkpoints' / '2'}: "
        "File too large (the checkpoint of epoch 1 is intact)"
    )
    assert [row["epoch"] for row in read_history(run_dir)] == [1]  # no row without its state
    assert Checkpointer(run_dir / "checkpoints").all_steps() == [1]
    assert json.loads((run_dir / "summary.json").read_text())["status"] == "failed"
    code, out, _ = cli(*argv)  # space again: the same command resumes
    assert code == 0 and f"resumed {run_dir} at epoch 1" in out
    assert [row["epoch"] for row in read_history(run_dir)] == [1, 2, 3]


def test_a_full_disk_at_the_first_write_is_one_line_and_leaves_no_temporary(tmp_path, monkeypatch):
    real = Path.write_text

    def full(self, text, *args, **kwargs):
        if self.name == ".config.json.tmp":
            real(self, text[:10])  # a part of it reached the disk
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(self, text, *args, **kwargs)

    monkeypatch.setattr(Path, "write_text", full)
    code, _, err = cli("quick", *TINY_FLAGS, "--out-dir", tmp_path, "--run-name", "full")
    path = tmp_path / "full" / "config.json"
    assert code == 1 and one_error_line(err) == f"error: {path}: No space left on device"
    assert not (tmp_path / "full" / ".config.json.tmp").exists()


# A resume with other settings.


@pytest.mark.parametrize(
    "change, named",
    [({"hidden_sizes": (64, 64)}, "--hidden-sizes (stored [32, 32], now [64, 64])"),
     ({"alpha": 0.1}, "--alpha (stored 0.05, now 0.1)"),
     ({"strategy": "final"}, "--strategy (stored 'future', now 'final')"),
     ({"env": "reacher"}, "--env (stored 'reacher-analytic', now 'reacher')")],
)  # fmt: skip
def test_a_resume_with_other_settings_is_refused_before_anything_changes(finished, change, named):
    run_dir = finished.dir
    before = snapshot(run_dir)
    with pytest.raises(ConfigError) as error:
        train(*finished.but(**change), print_fn=quiet, tensorboard=False)
    assert named in str(error.value) and "--epochs" in str(error.value)  # what may change
    assert snapshot(run_dir) == before


@pytest.mark.parametrize("config_json", [None, "null", "edited"])
def test_the_checkpoint_guards_its_settings_whatever_config_json_says(
    finished, tmp_path, config_json
):
    """config.json deleted, null, or edited to the new value: the checkpoint carries the
    settings it was trained with, and a resume with --alpha 0.1 is still refused."""
    config = copy_of(finished, tmp_path)
    path = tmp_path / "copy" / "config.json"
    if config_json is None:
        path.unlink()
    elif config_json == "null":
        path.write_text("null")
    else:
        path.write_text(path.read_text().replace('"alpha": 0.05', '"alpha": 0.1'))
    before = snapshot(tmp_path / "copy")
    changed = config.but(alpha=0.1)
    with pytest.raises(ConfigError) as error:
        train(*changed, print_fn=quiet, tensorboard=False)
    if config_json != "null":  # (null is refused sooner, as no settings file)
        assert "the checkpoint of epoch 2" in str(error.value)
        assert "--alpha (stored 0.05, now 0.1)" in str(error.value)
    assert snapshot(tmp_path / "copy") == before


def test_the_command_line_refuses_other_settings_in_one_line(finished):
    code, _, err = cli("quick", *TINY_FLAGS, "--hidden-sizes", 64, 64, "--epochs", 3,
                       "--out-dir", finished.options.out_dir, "--run-name",
                       finished.options.run_name)  # fmt: skip
    assert code == 2 and "--hidden-sizes (stored [32, 32], now [64, 64])" in one_error_line(err)


# A second process.

HOLD_LOCK = """
import importlib.util, sys, time
spec = importlib.util.spec_from_file_location("lock", sys.argv[1])
lock = importlib.util.module_from_spec(spec)
spec.loader.exec_module(lock)
held = lock.DirectoryLock(sys.argv[2]).acquire()
print("locked", flush=True)
time.sleep(600)
"""


def test_a_second_process_is_refused_until_the_first_ends_even_by_kill_9(finished, tmp_path):
    config = copy_of(finished, tmp_path)
    run_dir = tmp_path / "copy"
    with DirectoryLock(run_dir), pytest.raises(ConfigError, match=f"pid {os.getpid()}"):
        train(*config, print_fn=quiet, tensorboard=False)
    lock_module = ROOT / "mjxher" / "host" / "lock.py"
    holder = subprocess.Popen([sys.executable, "-c", HOLD_LOCK, lock_module, run_dir],
                              stdout=subprocess.PIPE, text=True)  # fmt: skip
    try:
        assert holder.stdout.readline() == "locked\n"
        before = snapshot(run_dir)
        with pytest.raises(ConfigError) as error:
            train(*config, print_fn=quiet, tensorboard=False)
        assert f"{run_dir} is in use by another process (pid {holder.pid})" in str(error.value)
        assert snapshot(run_dir) == before
    finally:
        holder.kill()  # SIGKILL: no chance to clean up
        holder.wait()
        holder.stdout.close()
    assert train(*config, print_fn=quiet, tensorboard=False)["status"] == "finished"


# Divergence.


def test_a_diverged_run_stops_and_names_the_epoch_and_the_quantities(tmp_path):
    code, out, _ = cli("quick", *TINY_FLAGS, "--epochs", 2, "--learning-rate", "1e3",
                       "--alpha", "1e6", "--out-dir", tmp_path, "--run-name", "nan")  # fmt: skip
    assert code == 1
    (line,) = [line for line in out.splitlines() if line.startswith("diverged in epoch 1: ")]
    assert "parameters" in line and "not finite" in line
    summary = json.loads((tmp_path / "nan" / "summary.json").read_text())
    assert summary["status"] == "diverged" and summary["diverged"]["epoch"] == 1
    assert summary["epochs_done"] == 0 and read_history(tmp_path / "nan") == []
    assert Checkpointer(tmp_path / "nan" / "checkpoints").all_steps() == []


def test_a_run_that_diverges_later_keeps_its_last_good_checkpoint(monkeypatch, tmp_path):
    import mjxher.host.programs

    real, calls = mjxher.host.programs.finite_state_per_run, []

    def finite_until_epoch_2(sac_state):
        calls.append(1)
        return real(sac_state) & (len(calls) < 2)

    monkeypatch.setattr(mjxher.host.programs, "finite_state_per_run", finite_until_epoch_2)
    config = SINGLE.but(epochs=3, out_dir=tmp_path, run_name="late")
    summary = train(*config, print_fn=quiet, tensorboard=False)
    assert summary["status"] == "diverged" and summary["epochs_done"] == 1
    assert summary["diverged"]["epoch"] == 2 and summary["diverged"]["quantities"] == ["parameters"]
    assert Checkpointer(tmp_path / "late" / "checkpoints").all_steps() == [1]
    assert [row["epoch"] for row in read_history(tmp_path / "late")] == [1]
