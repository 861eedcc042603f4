"""MJX against C MuJoCo on push, slide and pick-and-place, by checks that chaos does not
grow (tools/object_tasks/fidelity.py): one env step from C's own state, and when MJX
and C part over whole episodes, judged on the median of 32.

CI runs this file under XLA's default and SSE4_2 CPU instruction sets, and AVX2 where the
host's own is AVX-512 (.ci/run):
its bounds must hold for any host's float32 rounding. Each task compiles one program
(the env step vmapped over 32 states).
"""

import numpy as np
import pytest

from tools.object_tasks.fidelity import TASKS, MjxEnvSteps, divergence, teacher_forced

TEACHER_EPISODES = 2  # per policy: 300 env steps a task, contacts of three kinds
DIVERGENCE_EPISODES = 32
# One env step from C's state, |MJX - C| (hand m, fingers m, object m, angle rad): the
# median is float32's rounding (the slide puck's spin about its axis, which friction
# barely holds, 2e-6 rad; pick-and-place's fingers squeezing the cube, 1.7e-6 m, and
# just under 2e-6 under SSE4_2); the 99th percentile is set by contact-rich steps, where MJX's
# contacts are not C's (docs/TASKS.md). Bounds: 3 to 5 times the largest measured; the
# object's is set by push's noisy pusher, 5.7e-3 m (MJX's capsule-box test against C's: the
# fingers as a box, 3.1e-4 m, made the push step 1.4-1.7 times slower).
MEDIAN = {"hand": 2e-6, "fingers": 5e-6, "object": 2e-6, "angle": 1e-4}
P99 = {"hand": 1e-3, "fingers": 1e-3, "object": 2e-2, "angle": 0.3}
# The median env step by which MJX and C (ee or object 5 mm apart) have parted, at least.
PARTED_BY = {"push": 14, "slide": 40, "pick_and_place": 40}

# The long tier (and CI's instruction-set runs): 32 scripted episodes replayed in C per task.
# The default tier keeps each task's one-step check against C (test_panda_*.py).
pytestmark = pytest.mark.long


@pytest.fixture(
    scope="module",
    params=[pytest.param(name, marks=pytest.mark.xdist_group(name)) for name in TASKS],
)
def measured(request):
    """A task's teacher-forced gaps and its divergence statistics."""
    task = TASKS[request.param]
    env = task.env_class()
    steps = MjxEnvSteps(env)
    gaps = teacher_forced(task, env, steps, TEACHER_EPISODES)
    return task, env, gaps, divergence(task, env, steps, DIVERGENCE_EPISODES)


def test_one_env_step_from_c_state_is_c_next_state(measured):
    """Along C episodes of the scripted policy, the scripted policy with noise and random
    actions, MJX retakes each env step from C's state: the gap never compounds."""
    task, _, gaps, _ = measured
    for kind, parts in gaps.items():
        for part, gap in parts.items():
            median, p99 = np.median(gap), np.quantile(gap, 0.99)
            print(f"{task.name} {kind} {part}: median {median:.1e}, p99 {p99:.1e}, "
                  f"max {gap.max():.1e}")  # fmt: skip
            assert median < MEDIAN[part] and p99 < P99[part], (kind, part)


def test_mjx_and_c_part_only_after_the_object_moves(measured):
    """Over 32 scripted episodes, MJX's actions replayed in C: MJX keeps a resting object
    where C has it, and the two part (5 mm) only some steps into the contact, at the
    median step PARTED_BY or later. C's own run from a start perturbed at float32's
    rounding is printed beside it: on push it parts much later (docs/TASKS.md), as MJX's
    contacts are not C's to rounding."""
    task, _, _, d = measured
    for label, key in (("MJX-C", "mjx_c"), ("C-C perturbed", "c_c")):
        print(f"{task.name} parting step {label}: median {np.median(d[key]):.1f}")
    assert np.all(d["mjx_c"] >= d["moved"])  # equal where neither ever happens
    assert np.median(d["mjx_c"]) >= PARTED_BY[task.name]
