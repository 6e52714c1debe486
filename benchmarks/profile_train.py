"""Where a training iteration spends its time: a `jax.profiler` trace of one warm iteration, summarised by op.

    python -m benchmarks.profile_train scenario=simple_speaker_listener [any train override ...] [--out DIR]

Runs one iteration past the warm-up (so it holds its share of update rounds), traces a second one, and
sums the trace's events by XLA op name on the CPU threads. The summary (top ops, their share of the traced
wall time, grouped by kind: dot, random bits, fusion, copy, scatter/gather, control flow) goes to
`benchmarks/results/profile_<scenario>.{json,md}` with the command and the commit.
"""
from __future__ import annotations

import collections
import json
import pathlib
import re
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks import machine_info
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train, seed_keys, update_schedule

KINDS = (("dot", r"dot|matmul|gemm"), ("random bits", r"threefry|rng|random|philox"),
         ("scatter/gather", r"scatter|gather|dynamic-slice|dynamic-update-slice|dynamic_slice"),
         ("copy/transpose", r"copy|transpose|bitcast|broadcast|concatenate|slice"),
         ("control flow", r"while|conditional|call|tuple|parameter|constant"),
         ("fusion", r"fusion|reduce|add|multiply|select|exp|log|max"))


def kind_of(name: str) -> str:
    """The coarse kind of an XLA op from its name."""
    for kind, pattern in KINDS:
        if re.search(pattern, name, re.I):
            return kind
    return "other"


def trace_iteration(overrides: list[str]) -> tuple[dict, float, object]:
    """Trace one warm iteration of `overrides`; returns ({op name: total seconds}, traced wall s, config)."""
    cfg = compose(overrides)
    tr = make_train(cfg)
    runner = jax.jit(jax.vmap(tr.init))(seed_keys(cfg))
    steps = cfg.iteration_steps
    t0 = max(cfg.warmup, steps * cfg.num_envs)
    runner = runner.replace(t=jnp.full_like(runner.t, t0),
                            buffer=runner.buffer.replace(size=jnp.full_like(runner.buffer.size, cfg.warmup)))
    counts = jnp.asarray(update_schedule(cfg, t0, steps))
    it = jax.jit(jax.vmap(tr.iteration, in_axes=(0, None)), donate_argnums=0)
    runner, out = it(runner, counts)
    jax.block_until_ready(out)
    with tempfile.TemporaryDirectory() as tmp:
        jax.profiler.start_trace(tmp)
        tic = time.perf_counter()
        runner, out = it(runner, counts)
        jax.block_until_ready(out)
        wall = time.perf_counter() - tic
        jax.profiler.stop_trace()
        path = next(pathlib.Path(tmp).rglob("*.xplane.pb"))
        data = jax.profiler.ProfileData.from_file(str(path))
    totals: dict = collections.defaultdict(float)
    for plane in data.planes:
        if not plane.name.startswith("/host:CPU"):
            continue
        for line in plane.lines:
            if "python" in line.name.lower():
                continue
            for ev in line.events:
                totals[ev.name] += ev.duration_ns * 1e-9
    return dict(totals), wall, cfg


def summary(totals: dict, wall: float, top: int = 25) -> dict:
    """Top ops and per-kind sums, as seconds and as fractions of the traced wall time."""
    leaf = {k: v for k, v in totals.items() if not re.search(r"^(while|conditional|call|PjRt|Thunk|Execute)", k, re.I)
            and "XlaModule" not in k and "jit_" not in k}
    by_kind: dict = collections.defaultdict(float)
    for name, sec in leaf.items():
        by_kind[kind_of(name)] += sec
    ops = sorted(leaf.items(), key=lambda kv: -kv[1])[:top]
    return {"traced_wall_s": wall, "op_seconds_total": sum(leaf.values()),
            "kinds": {k: {"s": v, "fraction_of_wall": v / wall} for k, v in sorted(by_kind.items(), key=lambda kv: -kv[1])},
            "top_ops": [{"op": k, "s": v, "fraction_of_wall": v / wall} for k, v in ops]}


def markdown(result: dict) -> str:
    """The summary as markdown."""
    s = result["summary"]
    lines = [f"# Profile of one training iteration: `{' '.join(result['overrides'])}`", "",
             f"Commit {result['machine']['git_commit']}, {result['machine']['date']}. One warm iteration of "
             f"{result['iteration_steps']} env steps and {result['update_rounds']} update rounds, traced wall "
             f"{s['traced_wall_s']:.2f} s; op time summed over the CPU threads {s['op_seconds_total']:.2f} s "
             "(more than the wall when XLA runs ops on both cores).", "",
             "| kind | op seconds | share of wall |", "|---|---|---|"]
    lines += [f"| {k} | {v['s']:.3f} | {v['fraction_of_wall']:.0%} |" for k, v in s["kinds"].items()]
    lines += ["", "| op | seconds | share of wall |", "|---|---|---|"]
    lines += [f"| `{o['op'][:70]}` | {o['s']:.3f} | {o['fraction_of_wall']:.1%} |" for o in s["top_ops"]]
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    argv = list(sys.argv[1:] if argv is None else argv)
    out = pathlib.Path(__file__).parent / "results"
    if "--out" in argv:
        i = argv.index("--out")
        out = pathlib.Path(argv[i + 1])
        del argv[i:i + 2]
    overrides = argv or ["scenario=simple_speaker_listener"]
    totals, wall, cfg = trace_iteration(overrides)
    counts = update_schedule(cfg, max(cfg.warmup, cfg.iteration_steps * cfg.num_envs), cfg.iteration_steps)
    result = {"overrides": overrides, "machine": machine_info(), "iteration_steps": cfg.iteration_steps,
              "update_rounds": int(np.sum(counts)), "summary": summary(totals, wall),
              "command": "python -m benchmarks.profile_train " + " ".join(overrides)}
    out.mkdir(parents=True, exist_ok=True)
    name = "profile_" + cfg.scenario + ("" if len(overrides) == 1 else "_" + "_".join(
        re.sub(r"[^A-Za-z0-9]+", "-", o) for o in overrides[1:]))[:80]
    (out / f"{name}.json").write_text(json.dumps(result, indent=1) + "\n")
    (out / f"{name}.md").write_text(markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    main()
