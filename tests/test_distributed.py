"""`train.py sweep --distributed`: two processes on this machine's CPU (a localhost
coordinator, JAX's gloo CPU collectives) train one sweep sharded over both, with the
results of the same sweep in one process (this one)."""

import dataclasses
import os
import socket
import subprocess
import sys

import numpy as np
import pytest
from fresh_process import ROOT
from protocols import NO_CHECKPOINTS, THREE_STRATEGIES, TINY, TINY_FLAGS

from mjxher.host.grid import SweepConfig
from mjxher.host.sweep import run_sweep
from mjxher.host.tables import read_table

# The suite's tiny closed-form protocol; three runs over two processes of one CPU device
# each: one padding run, so that each process holds two runs. In one process this is
# test_sweep's one-device sweep.
SWEEP = ["sweep", *TINY_FLAGS, "--epochs", "1", "--no-checkpoint", "--grid", *THREE_STRATEGIES]
COMPARED = ["eval_success_rate", "eval_return", "eval_final_distance", "critic_loss",
            "actor_loss", "q_mean", "entropy", "train_success_rate"]  # fmt: skip
TIMEOUT_S = 900  # a loaded 2-core machine; a healthy run takes about a minute


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]


def start(args):
    # One CPU device per process, whatever the caller's XLA_FLAGS force.
    flags = " ".join(
        flag for flag in os.environ.get("XLA_FLAGS", "").split()
        if "xla_force_host_platform_device_count" not in flag
    )  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT), "JAX_PLATFORMS": "cpu", "XLA_FLAGS": flags}
    return subprocess.Popen(
        [sys.executable, "train.py", *args], cwd=ROOT, env=env, text=True,
        stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
    )  # fmt: skip


def finish(processes) -> list[str]:
    """Each process's output once all have exited; kills them all if one hangs."""
    outputs = []
    try:
        for process in processes:
            outputs.append(process.communicate(timeout=TIMEOUT_S)[0])
    finally:
        for process in processes:
            if process.poll() is None:
                process.kill()
                process.wait()
    for process, output in zip(processes, outputs, strict=True):
        assert process.returncode == 0, output
    return outputs


@pytest.mark.long  # two processes compile the same sweep
def test_a_sweep_over_two_processes_equals_the_same_sweep_in_one(tmp_path):
    coordinator = f"localhost:{free_port()}"
    processes = [
        start([*SWEEP, "--out-dir", str(tmp_path), "--name", "two", "--distributed",
               "--coordinator-address", coordinator, "--num-processes", "2",
               "--process-id", str(process)])
        for process in range(2)
    ]  # fmt: skip
    try:  # the one-process sweep trains here meanwhile
        base = dataclasses.replace(TINY, epochs=1)
        options = dataclasses.replace(NO_CHECKPOINTS, out_dir=tmp_path)
        single = run_sweep(
            SweepConfig(base=base, options=options, grid=THREE_STRATEGIES, name="one"),
            lambda *_: None,
        )
    except BaseException:
        for process in processes:
            process.kill()
        raise
    outputs = finish(processes)

    # Both processes trained the one program over both devices and print the same summary.
    for output in outputs:
        assert "3 runs in 1 compiled program(s) on 2 device(s)" in output, output
    summary = lambda out: [line for line in out.splitlines() if "strategy=" in line]  # noqa: E731
    assert len(summary(outputs[0])) == 3 and summary(outputs[0]) == summary(outputs[1])

    sharded = read_table(tmp_path / "two" / "results.csv")  # written by process 0
    assert [row["run"] for row in sharded] == [row["run"] for row in single["rows"]] == [0, 1, 2]
    for a, b in zip(sharded, single["rows"], strict=True):
        assert a["strategy"] == b["strategy"]
        for name in COMPARED:
            # Runs sharded over devices and vmapped on one device round differently; the
            # difference stays at float32 rounding over these few updates.
            np.testing.assert_allclose(a[name], b[name], rtol=1e-5, atol=1e-6, err_msg=name)
