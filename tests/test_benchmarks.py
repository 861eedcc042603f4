"""The benchmarks' own logic: what the kernel count reads from optimized HLO."""

import jax
import jax.numpy as jnp

from benchmarks.step_kernels import WHILE_OPCODE, count_kernels, loop_tree, summarize


def test_kernel_count_finds_loops_and_their_trip_counts():
    def program(x):
        # seven carried arrays: XLA then writes /*index=5*/ inside the loop's tuple shape
        carry = jax.lax.fori_loop(0, 7, lambda i, c: [jnp.sin(y) * y + i for y in c], [x] * 7)
        return jax.lax.while_loop(lambda y: y.sum() < 1e3, lambda y: jnp.exp(y) + 1, sum(carry))

    hlo = jax.jit(program).lower(jnp.ones(8)).compile().as_text()
    counts = count_kernels(hlo)
    tree = loop_tree(counts, counts["entry"])
    summary = summarize(tree)
    assert summary["loops"] == 2 and summary["loops_of_unknown_trips"] == 1
    assert len(WHILE_OPCODE.findall(hlo)) == 2  # the cross-check agrees
    assert all("while" in loop["source"] for loop in tree["loops"])
    assert sorted(str(loop["known_trip_count"]) for loop in tree["loops"]) == ["7", "None"]
    assert all(loop["kernels"] >= 1 for loop in tree["loops"])
    # the fori loop's body counts 7 times, the while loop's once
    fori = next(loop for loop in tree["loops"] if loop["known_trip_count"] == 7)
    assert summary["kernels_per_step"] >= tree["kernels"] + 7 * fori["kernels"] + 1
