"""Compile time of one training iteration from an empty and from a filled persistent compilation cache.

For each scenario's paper protocol (1 seed, `devices=1`) two fresh processes, one after the other, share one
new cache directory. Each builds `make_train(config)` and times `jax.jit(place.iteration).lower(...).compile()`:
tracing and lowering are timed apart from XLA's compile. The first compiles and writes the cache (cold), the
second loads it (warm, what a second run, a resume or an
evaluation of the same configuration pays). Results: benchmarks/results/compile_cache.{json,md}.

    python -m benchmarks.compile_cache [--scenarios simple_speaker_listener simple_spread] [--out DIR]

`run(tiny=True)` (`python -m benchmarks.run --tiny`, tests/test_benchmarks.py) runs the same two children on
`simple` with TINY's overrides: the plumbing, not the paper sizes.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

from benchmarks import write_results

REPO = pathlib.Path(__file__).resolve().parents[1]
TINY = ["scenario.hidden=[8,8]", "batch_size=32", "buffer_size=1000", "warmup=100", "episodes=40", "log_every=20"]
CHILD = """
import json, sys, time
import jax, jax.numpy as jnp
import jaxmarl_pe
jaxmarl_pe.runtime.apply_defaults()  # as the command lines (the cache directory is the parent's)
from jaxmarl_pe.config import compose
from jaxmarl_pe.placement import place
from jaxmarl_pe.train import make_train, seed_keys, update_schedule
cfg = compose([f"scenario={sys.argv[1]}", "algo=maddpg", "devices=1"] + json.loads(sys.argv[2]))
tr = make_train(cfg)
p = place(tr, 1)
runner = jax.eval_shape(p.init, p.seeds)
counts = update_schedule(cfg, 0, cfg.iteration_steps)
tic = time.perf_counter()
lowered = p.iteration.lower(runner, counts)
mid = time.perf_counter()
lowered.compile()
print(json.dumps({"trace_s": mid - tic, "compile_s": time.perf_counter() - mid,
                  "cache": jax.config.jax_compilation_cache_dir}))
"""


def measure(scenario: str, overrides=()) -> dict:
    """{cold_s, warm_s, cold_trace_s, warm_trace_s, entries} (XLA compile or cache load; Python tracing and
    lowering; files in the cache) for one scenario (its paper protocol, plus `overrides`), each in a fresh
    process sharing one new cache directory."""
    with tempfile.TemporaryDirectory(prefix="jaxmarl_pe_cache_") as cache:
        env = dict(os.environ, PYTHONPATH=str(REPO / "src"), JAX_COMPILATION_CACHE_DIR=cache)
        out = {}
        for label in ("cold", "warm"):
            res = subprocess.run(
                [sys.executable, "-c", CHILD, scenario, json.dumps(list(overrides))],
                env=env,
                capture_output=True,
                text=True,
            )
            if res.returncode != 0:
                raise RuntimeError(f"compile_cache child ({scenario}, {label}) failed: {res.stderr[-2000:]}")
            row = json.loads(res.stdout.strip().splitlines()[-1])
            assert row["cache"] == cache, row
            out[f"{label}_s"], out[f"{label}_trace_s"] = row["compile_s"], row["trace_s"]
        out["entries"] = len(os.listdir(cache))
    return out


def run(quick: bool = False, scenarios=("simple_speaker_listener", "simple_spread"), tiny: bool = False) -> dict:
    """Cold and warm compile of each scenario's iteration (quick: speaker-listener only; tiny: `simple` with
    TINY's overrides); a JSON-able dict."""
    from benchmarks import machine_info

    result = {"meta": machine_info(), "tiny": tiny, "cases": {}}
    for s in ("simple",) if tiny else scenarios[:1] if quick else scenarios:
        result["cases"][s] = measure(s, TINY if tiny else ())
        print(s, result["cases"][s], flush=True)
    return result


def markdown(result: dict) -> str:
    """The report of `run`'s result."""
    lines = [
        "## Compile time of one training iteration: empty against filled compilation cache",
        "",
        f"{result['meta']['date']}, jax {result['meta']['jax']}. Paper protocol, 1 seed, `devices=1`; two fresh "
        "processes one after the other share a new cache directory (`python -m benchmarks.compile_cache`). "
        "Tracing and lowering (Python, JAX) come before the cache and are paid either way.",
        "",
        "| scenario | trace + lower s (cold / warm) | XLA compile s, empty cache | load s, filled cache | "
        "compile / load |",
        "|---|---:|---:|---:|---:|",
    ]
    for s, c in result["cases"].items():
        lines.append(
            f"| {s} | {c['cold_trace_s']:.2f} / {c['warm_trace_s']:.2f} | {c['cold_s']:.2f} | "
            f"{c['warm_s']:.2f} | {c['cold_s'] / c['warm_s']:.0f}x |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    """CLI: run, print the report, write compile_cache.{json,md} under --out."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=["simple_speaker_listener", "simple_spread"])
    parser.add_argument("--out", type=pathlib.Path, default=REPO / "benchmarks" / "results")
    args = parser.parse_args(argv)
    result = run(False, tuple(args.scenarios))
    report = markdown(result)
    print(report)
    write_results(args.out, "compile_cache", result, report)
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
