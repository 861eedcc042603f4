"""A wide object-task program finishes on the CPU, every time.

With jaxlib 0.10 a program stepping more than about 270 push envs could hang for good:
its batched Cholesky (MJX's factorizations of M and of the solver's Hessian) split the
batch over XLA's CPU thread pool and waited for the parts on a worker of that same pool.
The pinned jaxlib factorizes a batch on the calling thread. These are the push k study's
widths (8 and 51 runs x 128 episodes), one tiny epoch each, five fresh processes in a
row (-m slow; the long tier runs the wider once); the persistent compile cache makes the
four after the first cheap.
"""

import subprocess

import pytest
from protocols import train_process

TINY_EPOCH = ("--epochs", "1", "--cycles", "1", "--steps", "2", "--updates", "1",
              "--batch-size", "8", "--eval-episodes", "1", "--buffer-capacity", "2048")  # fmt: skip


def finishes(runs: int, attempts: int, tmp_path) -> None:
    """A push sweep of `runs` x 128 envs, one tiny epoch, in `attempts` fresh processes."""
    for attempt in range(attempts):
        name = f"wide-{runs}-{attempt}"
        try:
            out = train_process(
                "sweep", "--env", "panda-push", "--episodes", "128", "--seeds", runs,
                *TINY_EPOCH, "--out-dir", tmp_path, "--name", name, "--no-checkpoint",
            )  # fmt: skip
        except subprocess.TimeoutExpired:
            pytest.fail(f"{runs * 128} envs: attempt {attempt + 1} of {attempts} did not end")
        assert out.returncode == 0, out.stderr[-2000:]
        assert "done (finished)" in out.stdout


@pytest.mark.long
def test_the_push_studys_width_finishes_on_the_cpu(tmp_path):
    finishes(51, 1, tmp_path)


@pytest.mark.slow
@pytest.mark.parametrize("runs", [8, 51])
def test_a_push_program_of_128_envs_a_run_finishes_five_times_in_a_row(runs, tmp_path):
    finishes(runs, 5, tmp_path)
