"""First-call time of a run's initial state: one default-compiled program against `placement.place`'s two programs.

`placement.place` compiles the learners' initialisation with `placement.INIT_COMPILER_OPTIONS` (XLA's unoptimised
backend) and the env reset and replay buffer with the default settings. Before, all of it was one program compiled
with the default settings. For each scenario's paper protocol (`devices=1`, `--seeds` vmapped seeds) two fresh
processes, each with an empty compilation cache, time the first call (trace, lower, compile, run) of one way each
and save the resulting state; the parent checks that the two states are bit-identical.
Results: benchmarks/results/init_compile.{json,md}.

    python -m benchmarks.init_compile [--scenarios simple simple_tag ...] [--seeds 1] [--out DIR]

`run(tiny=True)` (`python -m benchmarks.run --tiny`, tests/test_benchmarks.py) runs both children on `simple`
with TINY's overrides.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import tempfile

import numpy as np

from benchmarks import write_results

REPO = pathlib.Path(__file__).resolve().parents[1]
SCENARIOS = (
    "simple",
    "simple_speaker_listener",
    "simple_spread",
    "simple_push",
    "simple_adversary",
    "simple_tag",
    "simple_crypto",
    "simple_reference",
    "simple_world_comm",
)
TINY = ["scenario.hidden=[8,8]", "buffer_size=1000"]
CHILD = """
import json, sys, time
import jax, jax.numpy as jnp, numpy as np
import jaxmarl_pe
jaxmarl_pe.runtime.apply_defaults()  # as the command lines (the cache directory is the parent's)
from jaxmarl_pe.config import compose
from jaxmarl_pe.placement import place
from jaxmarl_pe.train import make_train
scenario, seeds, way, out, extra = sys.argv[1], int(sys.argv[2]), sys.argv[3], sys.argv[4], json.loads(sys.argv[5])
tr = make_train(compose([f"scenario={scenario}", "algo=maddpg", "devices=1", f"num_seeds={seeds}"] + extra))
p = place(tr, 1)
init = p.init if way == "place" else jax.jit(jax.vmap(lambda s: tr.init(jax.random.key(s))))
tic = time.perf_counter()
state = jax.block_until_ready(init(p.seeds))
wall = time.perf_counter() - tic
leaves = [np.asarray(jax.random.key_data(x) if jnp.issubdtype(x.dtype, jax.dtypes.prng_key) else x)
          for x in jax.tree.leaves(state)]
np.savez(out, *leaves)
print(wall)
"""


def measure(scenario: str, seeds: int, overrides=()) -> dict:
    """{one_program_s, place_s, identical} for one scenario (its paper protocol, plus `overrides`): first-call
    seconds of each way, fresh processes."""
    out = {}
    with tempfile.TemporaryDirectory(prefix="jaxmarl_pe_init_") as tmp:
        for way in ("one_program", "place"):
            cache = os.path.join(tmp, f"cache_{way}")
            env = dict(os.environ, PYTHONPATH=str(REPO / "src"), JAX_COMPILATION_CACHE_DIR=cache)
            done = subprocess.run(
                [
                    sys.executable,
                    "-c",
                    CHILD,
                    scenario,
                    str(seeds),
                    way,
                    os.path.join(tmp, way),
                    json.dumps(list(overrides)),
                ],
                env=env,
                capture_output=True,
                text=True,
            )
            if done.returncode != 0:
                raise RuntimeError(f"init_compile child ({scenario}, {way}) failed: {done.stderr[-2000:]}")
            out[f"{way}_s"] = float(done.stdout.strip().splitlines()[-1])
        a, b = np.load(os.path.join(tmp, "one_program.npz")), np.load(os.path.join(tmp, "place.npz"))
        out["identical"] = a.files == b.files and all(np.array_equal(a[k], b[k]) for k in a.files)
    return out


def run(quick: bool = False, scenarios=SCENARIOS, seeds: int = 1, tiny: bool = False) -> dict:
    """Both ways for each scenario (quick: simple and speaker-listener; tiny: simple with TINY's overrides); a
    JSON-able dict with the machine and commit."""
    from benchmarks import machine_info

    scenarios = ("simple",) if tiny else tuple(scenarios)[:2] if quick else tuple(scenarios)
    command = f"python -m benchmarks.init_compile --scenarios {' '.join(scenarios)} --seeds {seeds}"
    result = {"meta": machine_info(), "command": command, "seeds": seeds, "tiny": tiny, "cases": {}}
    for s in scenarios:
        result["cases"][s] = measure(s, seeds, TINY if tiny else ())
        print(s, result["cases"][s], flush=True)
    return result


def markdown(result: dict) -> str:
    """The report of `run`'s result."""
    lines = [
        "## First call of a run's initial state: one default-compiled program against `placement.place`",
        "",
        f"{result['meta']['date']}, jax {result['meta']['jax']}, commit {result['meta']['git_commit']}"
        f"{' (with uncommitted changes)' if result['meta']['git_dirty'] else ''}. "
        f"Paper protocol, {result['seeds']} seed(s), `devices=1`, an empty compilation cache per process "
        f"(`{result['command']}`). Seconds of the first call: trace, lower, compile and run.",
        "",
        "| scenario | one program s | place s | ratio | bit-identical |",
        "|---|---:|---:|---:|---|",
    ]
    for s, c in result["cases"].items():
        lines.append(
            f"| {s} | {c['one_program_s']:.1f} | {c['place_s']:.1f} | "
            f"{c['one_program_s'] / c['place_s']:.1f}x | {'yes' if c['identical'] else 'NO'} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    """CLI: run, print the report, write init_compile.{json,md} under --out."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--scenarios", nargs="+", default=list(SCENARIOS), choices=SCENARIOS)
    parser.add_argument("--seeds", type=int, default=1)
    parser.add_argument("--out", type=pathlib.Path, default=REPO / "benchmarks" / "results")
    args = parser.parse_args(argv)
    result = run(False, tuple(args.scenarios), args.seeds)
    report = markdown(result)
    print(report)
    write_results(args.out, "init_compile", result, report)
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
