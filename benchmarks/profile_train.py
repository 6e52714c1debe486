"""Where a training iteration spends its time, with `jax.profiler` traces summarised by XLA op.

    python -m benchmarks.profile_train scenario=simple_speaker_listener [any train override ...] [--out DIR]

One seed, no vmap. Untimed by the tracer: a warm iteration, the same iteration with no update round (the cost of
collecting), and one update round alone. Traced: update rounds alone (their ops are large enough that the
tracer's fixed cost per op matters little) and the collect-only iteration (thousands of tiny ops per env step,
so its traced wall is inflated; its op count per step is the useful number). Ops are grouped by kind: dot
(XLA dots and YNNPACK `ynn_fusion`s), random bits (threefry), scatter/gather, copy, control flow, other
fusions. Overrides of a MADDPG or DDPG run that name no preset get openai's recipe, `algo=maddpg`
(`experiments.runner.explicit_algo`), so that a change of conf/train.yaml's default preset leaves a profile's
command as it was. Results: `benchmarks/results/profile_<scenario>.{json,md}` with the command, the overrides
profiled, XLA_FLAGS and commit.
"""

from __future__ import annotations

import collections
import os
import pathlib
import re
import sys
import tempfile
import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks import machine_info, write_results
from experiments.runner import explicit_algo
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train, update_schedule

KINDS = (
    ("dot", r"^(dot|ynn_fusion|.*gemm|.*matmul)"),
    ("random bits", r"xor|threefry|rng|shift-right|or_bitcast"),
    ("scatter/gather", r"scatter|gather|dynamic-update-slice|dynamic-slice"),
    ("copy", r"^copy|transpose"),
    ("control flow", r"^(while|cond|conditional|call)\b"),
    ("elementwise/reduce fusion", r"fusion|^wrapped_"),
)
# trace events that are not leaf XLA ops: runtime scaffolding, Python, the profiler, and control-flow containers
# (a while/cond/call event spans the ops inside it, which are counted themselves)
SKIP = (
    r"^(ThunkExecutor|ThreadpoolListener|end: |\$|PjitFunction|PjRt|Execute|XlaModule|"
    r"jit_|while|cond|conditional|call)\b"
)


def kind_of(name: str) -> str:
    """The coarse kind of an XLA op from its trace name (e.g. `ynn_fusion.3` -> dot)."""
    for kind, pattern in KINDS:
        if re.search(pattern, name, re.I):
            return kind
    return "other"


def _best(fn, *args, repeats: int = 3) -> float:
    """Best wall seconds of `fn(*args)` (already compiled, not donating)."""
    jax.block_until_ready(fn(*args))
    best = np.inf
    for _ in range(repeats):
        tic = time.perf_counter()
        jax.block_until_ready(fn(*args))
        best = min(best, time.perf_counter() - tic)
    return best


def trace(fn, *args) -> tuple[dict, dict, float]:
    """Trace one call of the compiled `fn(*args)`: ({op: seconds}, {op: event count}, traced wall seconds)."""
    jax.block_until_ready(fn(*args))
    with tempfile.TemporaryDirectory() as tmp:
        jax.profiler.start_trace(tmp)
        tic = time.perf_counter()
        jax.block_until_ready(fn(*args))
        wall = time.perf_counter() - tic
        jax.profiler.stop_trace()
        data = jax.profiler.ProfileData.from_file(str(next(pathlib.Path(tmp).rglob("*.xplane.pb"))))
    totals: dict = collections.defaultdict(float)
    counts: dict = collections.Counter()
    for plane in data.planes:
        if not plane.name.startswith("/host:CPU"):
            continue
        for line in plane.lines:
            if "python" in line.name.lower():
                continue
            for ev in line.events:
                totals[ev.name] += ev.duration_ns * 1e-9
                counts[ev.name] += 1
    return dict(totals), dict(counts), wall


def profile(overrides: list[str], rounds: int = 100) -> dict:
    """Untraced split of one warm iteration (collecting vs updating) and traced op breakdowns of each part.

    * iteration_s: one iteration past the warm-up (its share of update rounds); collect_s: the same with no
      update round (acting, env steps, resets, buffer writes); round_s: one update round alone (best of a
      jitted loop of `rounds`), so iteration ~ collect + rounds_per_iteration * round.
    * update: the traced ops of `rounds` update rounds alone; collect: the traced ops of the collect-only
      iteration, with XLA ops per env step (tracing adds a fixed cost per op, so its wall is inflated).
    """
    cfg = compose(overrides)
    tr = make_train(cfg)
    runner = tr.init(jax.random.key(0))
    steps = cfg.iteration_steps
    t0 = max(cfg.warmup, steps * cfg.num_envs)
    replay = runner.learners.replay.replace(size=jnp.asarray(cfg.warmup, jnp.int32))
    runner = runner.replace(t=jnp.asarray(t0, jnp.int32), learners=runner.learners.replace(replay=replay))
    counts = jnp.asarray(update_schedule(cfg, t0, steps))
    iteration = jax.jit(tr.iteration)
    full_s = _best(iteration, runner, counts)
    collect_s = _best(iteration, runner, jnp.zeros_like(counts))

    def many_rounds(learners, key):  # `rounds` rounds on the learner's own replay, as one env step with them due
        return tr.learner.update(key, learners, 0, rounds)[0]

    update = jax.jit(many_rounds)
    round_s = _best(update, runner.learners, jax.random.key(1)) / rounds
    up_tot, _, up_wall = trace(update, runner.learners, jax.random.key(2))
    col_tot, col_cnt, col_wall = trace(iteration, runner, jnp.zeros_like(counts))
    ops_per_step = sum(n for k, n in col_cnt.items() if not re.search(SKIP, k)) / steps
    return {
        "iteration_s": full_s,
        "collect_s": collect_s,
        "round_s": round_s,
        "rounds_per_iteration": int(np.sum(counts)),
        "iteration_steps": steps,
        "update": summary(up_tot, up_wall),
        "update_rounds_traced": rounds,
        "collect": summary(col_tot, col_wall),
        "collect_ops_per_step": ops_per_step,
    }


def summary(totals: dict, wall: float, top: int = 25) -> dict:
    """Top ops and per-kind sums, as seconds and as fractions of the traced wall time."""
    leaf = {k: v for k, v in totals.items() if not re.search(SKIP, k)}
    by_kind: dict = collections.defaultdict(float)
    for name, sec in leaf.items():
        by_kind[kind_of(name)] += sec
    ops = sorted(leaf.items(), key=lambda kv: -kv[1])[:top]
    return {
        "traced_wall_s": wall,
        "op_seconds_total": sum(leaf.values()),
        "kinds": {k: {"s": v, "fraction_of_wall": v / wall} for k, v in sorted(by_kind.items(), key=lambda kv: -kv[1])},
        "top_ops": [{"op": k, "s": v, "fraction_of_wall": v / wall} for k, v in ops],
    }


def _table(s: dict) -> list:
    lines = ["| kind | op seconds | share of traced wall |", "|---|---|---|"]
    lines += [f"| {k} | {v['s']:.3f} | {v['fraction_of_wall']:.0%} |" for k, v in s["kinds"].items()]
    lines += ["", "| top op | seconds | share |", "|---|---|---|"]
    lines += [f"| `{o['op'][:60]}` | {o['s']:.3f} | {o['fraction_of_wall']:.1%} |" for o in s["top_ops"][:12]]
    return lines


def markdown(result: dict) -> str:
    """The profile as markdown."""
    p = result["profile"]
    per_round = p["round_s"] * p["rounds_per_iteration"]
    lines = (
        [
            f"# Profile of one training iteration: `{' '.join(result['overrides'])}`",
            "",
            f"`{result['command']}`; commit {result['machine']['git_commit']}, {result['machine']['date']}, "
            f"XLA_FLAGS `{result['xla_flags']}`.",
            "",
            f"One warm iteration: {p['iteration_steps']} env steps and {p['rounds_per_iteration']} update rounds, "
            f"**{p['iteration_s']:.2f} s** (untraced). Collecting alone (no round): {p['collect_s']:.2f} s "
            f"({p['collect_s'] / p['iteration_steps'] * 1e6:.1f} us per env step, {p['collect_ops_per_step']:.0f} "
            f"XLA ops per step). One update round alone: {p['round_s'] * 1e3:.2f} ms, x {p['rounds_per_iteration']}"
            f" = {per_round:.2f} s. Updates are {per_round / p['iteration_s']:.0%} of the iteration.",
            "",
            f"## Update rounds ({p['update_rounds_traced']} traced)",
            "",
        ]
        + _table(p["update"])
        + ["", "## Collecting (one iteration with no update round, traced)", ""]
        + _table(p["collect"])
    )
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    """CLI: profile the overrides, print and write benchmarks/results/profile_<scenario>[_<overrides>].{json,md}."""
    argv = list(sys.argv[1:] if argv is None else argv)
    out = pathlib.Path(__file__).parent / "results"
    if "--out" in argv:
        i = argv.index("--out")
        out = pathlib.Path(argv[i + 1])
        del argv[i : i + 2]
    overrides = argv or ["scenario=simple_speaker_listener"]
    profiled = overrides + explicit_algo(overrides)
    cfg = compose(profiled)
    result = {
        "overrides": profiled,
        "machine": machine_info(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "profile": profile(profiled),
        "command": "python -m benchmarks.profile_train " + " ".join(overrides),
    }
    name = (
        "profile_"
        + cfg.scenario
        + ("" if len(overrides) == 1 else "_" + "_".join(re.sub(r"[^A-Za-z0-9]+", "-", o) for o in overrides[1:]))[:80]
    )
    write_results(out, name, result, markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
