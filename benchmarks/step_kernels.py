"""What one batched env step compiles to: kernels and while loops in XLA's optimized HLO.

On a GPU, each kernel is a launch and each iteration of a loop of unknown trip count
a host round trip for its condition, so these counts are what the step's latency at small batches is
made of. Counted per computation: instructions that launch work (fusions, library
calls, copies, ...), not those that only name buffers (parameters, tuples, bitcasts);
a loop's trip counts its body and its condition.

python -m benchmarks.step_kernels --env reacher --batch 16 --out runs/benchmarks/step_kernels
"""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import envs  # noqa: F401  (first: it keeps MJX's "Failed to import warp" line quiet)

# isort: split
import jax
import mujoco
import tyro
from mujoco import mjx

from envs import make_env
from mjxher.host.provenance import provenance

NO_LAUNCH = {"parameter", "get-tuple-element", "tuple", "constant", "bitcast", "while",
             "conditional", "call", "after-all", "partition-id", "replica-id"}  # fmt: skip
INSTRUCTION = re.compile(r"^\s*(?:ROOT\s+)?%?[\w.\-]+ = [^=]*?\s([a-z][\w\-]*)\(")
COMPUTATION = re.compile(r"^(ENTRY\s+)?%?([\w.\-]+) .*\{\s*$")
WHILE_BODY = re.compile(r"body=%?([\w.\-]+)")
WHILE_CONDITION = re.compile(r"condition=%?([\w.\-]+)")
COMMENT = re.compile(r"/\*.*?\*/")
WHILE_OPCODE = re.compile(r"\swhile\(")
CALLED = re.compile(r"to_apply=%?([\w.\-]+)")
TRIP_COUNT = re.compile(r'"known_trip_count":\{"n":"(\d+)"')
OP_NAME = re.compile(r'op_name="([^"]*)"')


@dataclasses.dataclass(frozen=True)
class Args:
    env: str = "reacher"
    """Env name."""
    batch: int = 16
    """Envs stepped in lockstep."""
    out: Path = Path("runs/benchmarks/step_kernels")
    """Output path stem (.json and the optimized HLO as .hlo.txt are written)."""
    without_constraints: bool = False
    """Count the step with MuJoCo's constraint stage disabled (wrong physics where a limit
    is hit): what the step would cost if the solver were free."""


def count_kernels(hlo_text: str) -> dict:
    """Kernel-launching instructions per computation, its while loops and its calls."""
    computations, current, entry = {}, None, None
    for line in COMMENT.sub("", hlo_text).splitlines():  # /*index=5*/ in long tuples
        header = COMPUTATION.match(line)
        if header:
            current = header.group(2)
            computations[current] = {"kernels": 0, "loops": [], "calls": []}
            entry = current if header.group(1) else entry
            continue
        op = INSTRUCTION.match(line)
        if current is None or not op:
            continue
        if op.group(1) == "while":
            trips = TRIP_COUNT.search(line)
            computations[current]["loops"].append({
                "body": WHILE_BODY.search(line).group(1),
                "condition": WHILE_CONDITION.search(line).group(1),
                "known_trip_count": int(trips.group(1)) if trips else None,
                "source": source.group(1) if (source := OP_NAME.search(line)) else None,
            })  # fmt: skip
        elif op.group(1) == "call":  # XLA:CPU wraps loops in calls; they run inline
            computations[current]["calls"].append(CALLED.search(line).group(1))
        elif op.group(1) not in NO_LAUNCH:
            computations[current]["kernels"] += 1
    return {"entry": entry, "computations": computations}


def loop_tree(counts: dict, name: str) -> dict:
    """The computation's kernels and, nested, its loops (each trip: body and condition)."""
    node = counts["computations"][name]
    tree = {"kernels": node["kernels"], "loops": []}
    for called in node["calls"]:
        inline = loop_tree(counts, called)
        tree["kernels"] += inline["kernels"]
        tree["loops"] += inline["loops"]
    for loop in node["loops"]:
        body = loop_tree(counts, loop["body"])
        condition = loop_tree(counts, loop["condition"])
        tree["loops"].append({
            "known_trip_count": loop["known_trip_count"],
            "source": loop["source"],
            "kernels": body["kernels"] + condition["kernels"],
            "loops": body["loops"] + condition["loops"],
        })  # fmt: skip
    return tree


def summarize(tree: dict) -> dict:
    """Loops, and kernels per step with each loop's trips (a loop of unknown trips once)."""
    loops = unknown = 0
    kernels = tree["kernels"]
    for loop in tree["loops"]:
        inner = summarize(loop)
        trips = loop["known_trip_count"] or 1
        loops += 1 + inner["loops"]
        unknown += (loop["known_trip_count"] is None) + inner["loops_of_unknown_trips"]
        kernels += trips * inner["kernels_per_step"]
    return {"loops": loops, "loops_of_unknown_trips": unknown, "kernels_per_step": kernels}


def main(args: Args) -> None:
    env = make_env(args.env)
    if args.without_constraints:
        env.mj_model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONSTRAINT
        env.model = mjx.put_model(env.mj_model)
    states = jax.jit(jax.vmap(env.reset))(jax.random.split(jax.random.PRNGKey(0), args.batch))
    actions = jax.numpy.zeros((args.batch, env.action_size))
    compiled = jax.jit(jax.vmap(env.step)).lower(states, actions).compile()
    hlo = compiled.as_text()
    counts = count_kernels(hlo)
    tree = loop_tree(counts, counts["entry"])
    summary = summarize(tree)
    # A loop on a line the instruction pattern misreads, or reached through a construct
    # the counter does not follow, would be missed silently; a plain count shows it.
    summary["while_instructions_in_hlo"] = len(WHILE_OPCODE.findall(hlo))
    found, reached = summary["while_instructions_in_hlo"], summary["loops"]
    if found != reached:
        print(f"warning: {found} while loops in the HLO, {reached} reached from the entry: "
              "the kernel count is incomplete")  # fmt: skip
    meta = {**provenance(), "env": args.env, "batch": args.batch,
            "without_constraints": args.without_constraints}  # fmt: skip
    result = {"meta": meta, "summary": summary, "step": tree}
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.with_suffix(".json").write_text(json.dumps(result, indent=1) + "\n")
    args.out.with_suffix(".hlo.txt").write_text(hlo)
    print(json.dumps({"meta": meta, "summary": result["summary"]}, indent=1))


if __name__ == "__main__":
    main(tyro.cli(Args))
