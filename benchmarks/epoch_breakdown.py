"""Where an epoch's time goes: rollout, store, relabelling, updates, evaluation.

python -m benchmarks.epoch_breakdown --out runs/benchmarks/epoch_breakdown

Each stage of one report epoch is compiled and timed on its own, for one run, from
the state after a real warm-up epoch (so the buffer holds data). Their sum is set
beside the fused epoch. Sampling with its hindsight relabelling is also timed alone, as
the part of "sample+update" that is not the SAC update (not added to the sum). The
update's FLOPs and bytes accessed come from XLA's cost analysis of the compiled update,
so achieved FLOP/s = 40 × FLOPs / seconds of a 40-update scan.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import jax
import jax.numpy as jnp
import tyro

from benchmarks.common import time_compiled, write_results
from mjxher.core.config import TrainConfig
from mjxher.core.rollout import rollout
from mjxher.core.trainer import Trainer, distinct_buffers
from mjxher.host.options import CLI_HELP
from mjxher.host.provenance import provenance


@dataclasses.dataclass(frozen=True)
class Args:
    config: TrainConfig = TrainConfig()
    """The run whose epoch is taken apart (the report's protocol by default)."""
    out: Path = Path("runs/benchmarks/epoch_breakdown")
    """Output path stem (.json and .md are written)."""


SAMPLE_ALONE = "sample alone (with relabelling; part of sample+update)"


def stage_functions(trainer: Trainer, hp):
    """Each stage repeated as often as one epoch runs it, as a pure function of the state;
    then the parts of a stage timed alone, and the updates on a fixed batch."""
    cfg, env = trainer.config, trainer.env
    keys = lambda key, n: jax.random.split(key, n)  # noqa: E731

    def rollouts(state):
        def one(total, key):
            policy = lambda obs, k: trainer.sac.act(state.sac, obs, k)  # noqa: E731
            obs, actions = rollout(env, policy, key, cfg.episodes, cfg.steps)
            return total + obs.sum() + actions.sum(), None

        return jax.lax.scan(one, jnp.zeros(()), keys(state.key, cfg.cycles))[0]

    episodes = rollout(
        env, lambda obs, k: jnp.zeros((obs.shape[0], env.action_size)), jax.random.PRNGKey(1),
        cfg.episodes, cfg.steps,
    )  # fmt: skip

    def stores(state):
        def one(buffer, key):
            return trainer.store(buffer, *episodes, key, hp), None

        return jax.lax.scan(one, state.buffer, keys(state.key, cfg.cycles))[0]

    def updates(state):
        def one(sac_state, key):
            sample_key, step_key = jax.random.split(key)
            batch = trainer.sample(state.buffer, sample_key, hp)
            return trainer.sac.update(sac_state, batch, step_key, hp)[0], None

        return jax.lax.scan(one, state.sac, keys(state.key, cfg.cycles * cfg.updates))[0]

    def samples(state):
        def one(total, key):
            batch = trainer.sample(state.buffer, key, hp)
            # a sum of every field, so that XLA keeps the whole sample
            return total + sum(x.astype(jnp.float32).sum() for x in jax.tree.leaves(batch)), None

        return jax.lax.scan(one, jnp.zeros(()), keys(state.key, cfg.cycles * cfg.updates))[0]

    def sac_updates_only(state, batch):
        def one(sac_state, key):
            return trainer.sac.update(sac_state, batch, key, hp)[0], None

        return jax.lax.scan(one, state.sac, keys(state.key, cfg.updates))[0]

    def evaluation(state):
        return trainer.evaluate(state.sac, state.key, hp)

    stages = {"rollout": rollouts, "store": stores, "sample+update": updates,
              "evaluation": evaluation}  # fmt: skip
    return stages, {SAMPLE_ALONE: samples}, sac_updates_only


def main(args: Args) -> None:
    cfg = args.config
    trainer, hp = Trainer(cfg), cfg.hparams()
    state = distinct_buffers(jax.jit(trainer.init)(jax.random.PRNGKey(cfg.seed), hp))
    start = time.perf_counter()
    epoch = jax.jit(trainer.epoch).lower(state, hp).compile()
    rows = [{"stage": "fused epoch", "compile_s": time.perf_counter() - start}]
    state, _ = epoch(state, hp)  # warm-up: the buffer now holds one epoch of episodes
    rows[0]["seconds"] = time_compiled(epoch, state, hp, repeats=3)

    stages, parts, sac_updates_only = stage_functions(trainer, hp)
    for name, fn in {**stages, **parts}.items():
        start = time.perf_counter()
        compiled = jax.jit(fn).lower(state).compile()
        rows.append({"stage": name, "compile_s": time.perf_counter() - start,
                     "seconds": time_compiled(compiled, state, repeats=3)})  # fmt: skip
        print(rows[-1], flush=True)
    total = sum(row["seconds"] for row in rows if row["stage"] in stages)
    for row in rows:
        row["share_of_stage_sum"] = row["seconds"] / total

    batch = trainer.sample(state.buffer, state.key, hp)
    compiled = jax.jit(sac_updates_only).lower(state, batch).compile()
    seconds = time_compiled(compiled, state, batch)
    # XLA's cost analysis counts a loop body once, so take one update's cost apart.
    single = jax.jit(lambda s, b, k: trainer.sac.update(s, b, k, hp)[0])
    cost = _cost(single.lower(state.sac, batch, state.key).compile())
    flops, moved = (cost.get(name) for name in ("flops", "bytes accessed"))
    flops = flops * cfg.updates if flops else None
    tflop_per_s = flops / seconds / 1e12 if flops else None
    rows.append({"stage": f"{cfg.updates} SAC updates (fixed batch)", "seconds": seconds,
                 "flops": flops, "tflop_per_s": tflop_per_s,
                 "bytes_accessed": moved * cfg.updates if moved else None})  # fmt: skip
    columns = ["stage", "seconds", "share_of_stage_sum", "compile_s", "flops", "tflop_per_s",
               "bytes_accessed"]  # fmt: skip
    write_results(args.out, rows, columns, {**provenance(), "config": str(cfg)})


def _cost(compiled) -> dict:
    """XLA's cost analysis of a compiled function: flops, bytes accessed, ..."""
    analysis = compiled.cost_analysis()
    if isinstance(analysis, list):  # older jax: one dict per computation
        analysis = analysis[0] if analysis else {}
    return analysis or {}


if __name__ == "__main__":
    main(tyro.cli(Args, registry=CLI_HELP))
