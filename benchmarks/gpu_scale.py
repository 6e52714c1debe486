"""Scale on an accelerator: 1,000 vmapped training seeds, and every scenario at batch 65,536.

Runs unchanged on whatever JAX's default backend is (GPU when present, else CPU) and prints it first.

(a) seeds: `num_seeds` (1,000) vmapped simple_speaker_listener seeds of the training iteration, built the
    way train.py builds it (`make_train`, `jax.jit(jax.vmap(tr.iteration, in_axes=(0, None)),
    donate_argnums=0)`) with a per-seed replay of `buffer_size` (100,000) transitions. The counters are
    moved past the warm-up first, so every timed iteration does its share of update rounds (one per 100
    transitions, batch 1024). Reported: compile time, env-steps/s and update rounds/s over all seeds, the
    iteration's memory (XLA: arguments incl. the replay + temporaries) and the device's peak memory where
    the backend reports it.
(b) envs: env-steps/s of every scenario (`jaxmarl_pe.SCENARIOS`) at batch 65,536 in one jitted
    `lax.scan` of `scan_steps` (100) auto-resetting steps of random Discrete actions: the harness of
    benchmarks/env_throughput.py (`env.step_batch`; `--api vmap` for `jax.vmap(env.step_arrays)`).

`--tiny` makes both tiny (4 seeds, buffer 4,096, batch 256, 20 steps) to run on a CPU in well under a
minute. Results: benchmarks/results/gpu_scale{_tiny}.{json,md} (`--out` to change), with machine_info().

    python -m benchmarks.gpu_scale            # on the accelerator
    python -m benchmarks.gpu_scale --tiny     # a smoke run anywhere
"""

from __future__ import annotations

import argparse
import pathlib
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxmarl_pe
from benchmarks import env_throughput, machine_info, write_results
from benchmarks.train_throughput import iteration_times
from jaxmarl_pe.config import compose
from jaxmarl_pe.placement import place
from jaxmarl_pe.train import make_train, update_schedule

DEFAULT_OUT = pathlib.Path(__file__).parent / "results"
FULL = {
    "num_seeds": 1000,
    "buffer_size": 100_000,
    "episodes_per_iter": 40,
    "batch_size": 1024,
    "repeats": 3,
    "env_batch": 65_536,
    "scan_steps": 100,
    "env_repeats": 3,
}
TINY = {
    "num_seeds": 4,
    "buffer_size": 4096,
    "episodes_per_iter": 8,
    "batch_size": 256,
    "repeats": 2,
    "env_batch": 256,
    "scan_steps": 20,
    "env_repeats": 2,
}


def device_line() -> str:
    """One line naming JAX's devices and default backend."""
    return f"devices: {jax.devices()}; default backend: {jax.default_backend()}"


def peak_memory_bytes() -> int | None:
    """Peak bytes in use on the first device since start, where the backend reports it (GPUs do; CPU: None)."""
    try:
        stats = jax.devices()[0].memory_stats() or {}
    except Exception:  # noqa: BLE001 - a backend without memory stats
        return None
    return stats.get("peak_bytes_in_use")


def seeds_scale(
    num_seeds: int,
    buffer_size: int,
    episodes_per_iter: int,
    batch_size: int = 1024,
    repeats: int = 3,
    scenario: str = "simple_speaker_listener",
) -> dict:
    """Throughput of `num_seeds` vmapped seeds of one training iteration past the warm-up (see module doc)."""
    cfg = compose(
        [
            f"scenario={scenario}",
            "algo=maddpg",  # openai's recipe, named: a change of conf/train.yaml's default preset leaves the rows
            f"num_seeds={num_seeds}",
            f"buffer_size={buffer_size}",
            f"batch_size={batch_size}",
            f"log_every={episodes_per_iter}",
            f"episodes={10 * episodes_per_iter}",
        ]
    )
    tr = make_train(cfg)
    tic = time.perf_counter()
    placed = place(tr, 1)  # the trainer's own init: the learners' program compiled apart (placement.place)
    runner = jax.block_until_ready(placed.init(placed.seeds))
    init_s = time.perf_counter() - tic
    steps = cfg.iteration_steps
    t0 = max(cfg.warmup, steps * cfg.num_envs)
    # past the warm-up: the fill level only changes which indices are sampled, not the cost
    replay = runner.learners.replay
    runner = runner.replace(
        t=jnp.full_like(runner.t, t0),
        learners=runner.learners.replace(
            replay=replay.replace(size=jnp.full_like(replay.size, min(cfg.warmup, buffer_size)))
        ),
    )
    counts = jnp.asarray(update_schedule(cfg, t0, steps))
    it_fn = jax.jit(jax.vmap(tr.iteration, in_axes=(0, None)), donate_argnums=0)
    tic = time.perf_counter()
    compiled = it_fn.lower(runner, counts).compile()
    compile_s = time.perf_counter() - tic
    mem = compiled.memory_analysis()
    tic = time.perf_counter()
    runner, out = compiled(runner, counts)
    jax.block_until_ready(out)
    first_s = time.perf_counter() - tic
    runner, out, times = iteration_times(compiled, runner, counts, repeats)
    wall = min(times)
    rounds = int(np.asarray(counts).sum())
    finite = bool(np.all([np.all(np.isfinite(np.asarray(v))) for v in jax.tree.leaves(out["loss"])]))
    return {
        "scenario": scenario,
        "num_seeds": num_seeds,
        "buffer_size": buffer_size,
        "batch_size": batch_size,
        "num_envs": cfg.num_envs,
        "hidden": list(cfg.learner.hidden),
        "iteration_steps": steps,
        "update_rounds_per_iteration": rounds,
        "init_s": init_s,
        "compile_s": compile_s,
        "first_run_s": first_s,
        "times_s": times,
        "iteration_s": wall,
        "env_steps_per_s": steps * cfg.num_envs * num_seeds / wall,
        "update_rounds_per_s": rounds * num_seeds / wall,
        "memory_bytes": int(getattr(mem, "argument_size_in_bytes", 0) + getattr(mem, "temp_size_in_bytes", 0)),
        "argument_bytes": int(getattr(mem, "argument_size_in_bytes", 0)),
        "temp_bytes": int(getattr(mem, "temp_size_in_bytes", 0)),
        "peak_device_bytes": peak_memory_bytes(),
        "losses_finite": finite,
    }


def env_scale(batch: int, scan_steps: int, repeats: int, scenarios=None, api: str = "step_batch", log=print) -> dict:
    """{scenario: env_throughput.time_program result} at `batch` envs, `scan_steps` steps per jitted scan."""
    out = {}
    for name in scenarios or jaxmarl_pe.SCENARIOS:
        if not env_throughput.scenario_available(name):
            out[name] = {"status": "not implemented"}
            continue
        init, run_fn = env_throughput.scan_program(*env_throughput.ours(name, api), batch=batch, steps=scan_steps)
        res = env_throughput.time_program(init, run_fn, batch=batch, repeats=repeats, steps=scan_steps)
        out[name] = dict(res, status="ok", batch=batch, scan_steps=scan_steps, api=api)
        log(
            f"  {name:24s} batch {batch}: {res['steps_per_s'] / 1e6:9.3f}M env-steps/s "
            f"(median {res['median_steps_per_s'] / 1e6:.3f}M, compile {res['compile_s']:.1f} s)"
        )
    return out


def run(tiny: bool = False, api: str = "step_batch", log=print, scenarios=None) -> dict:
    """Both measurements at the full (or tiny) sizes, (b) over `scenarios` (default: all); a JSON-able dict."""
    sizes = TINY if tiny else FULL
    log(device_line())
    result = {"meta": machine_info(), "tiny": tiny, "sizes": sizes, "device_line": device_line()}
    log(f"(a) {sizes['num_seeds']} vmapped simple_speaker_listener seeds, buffer {sizes['buffer_size']:,} per seed")
    seeds = seeds_scale(
        sizes["num_seeds"], sizes["buffer_size"], sizes["episodes_per_iter"], sizes["batch_size"], sizes["repeats"]
    )
    log(
        f"  compile {seeds['compile_s']:.1f} s, {seeds['env_steps_per_s']:,.0f} env-steps/s, "
        f"{seeds['update_rounds_per_s']:,.1f} update rounds/s (all seeds), "
        f"memory {seeds['memory_bytes'] / 2**30:.2f} GiB"
    )
    result["seeds"] = seeds
    log(
        f"(b) {'every scenario' if not scenarios else ', '.join(scenarios)} at batch {sizes['env_batch']:,}, "
        f"{sizes['scan_steps']} steps per scan ({api})"
    )
    result["envs"] = env_scale(
        sizes["env_batch"], sizes["scan_steps"], sizes["env_repeats"], scenarios, api=api, log=log
    )
    result["peak_device_bytes"] = peak_memory_bytes()
    return result


def _gib(x) -> str:
    return f"{x / 2**30:.2f}" if x is not None else "-"


def markdown(result: dict) -> str:
    """A markdown report of `run`'s result."""
    m, s = result["meta"], result["seeds"]
    lines = [
        f"## Accelerator scale{' (tiny)' if result['tiny'] else ''}",
        "",
        f"{m['date']}, jax {m['jax']}, {result['device_line']}, commit {m['git_commit']}"
        f"{' (+ local changes)' if m.get('git_dirty') else ''}.",
        "",
        f"(a) {s['num_seeds']:,} vmapped {s['scenario']} seeds of the training iteration (train.py's "
        f"jit(vmap(iteration)), donated), {s['iteration_steps']} env steps and {s['update_rounds_per_iteration']} "
        f"update rounds per seed per iteration (batch {s['batch_size']}, "
        f"width {'x'.join(map(str, s['hidden']))}), "
        f"replay {s['buffer_size']:,} per seed, best of {len(s['times_s'])}.",
        "",
        "| seeds | compile s | iteration s | env-steps/s (all seeds) | update rounds/s (all seeds) | "
        "XLA memory GiB | device peak GiB |",
        "|---:|---:|---:|---:|---:|---:|---:|",
        f"| {s['num_seeds']:,} | {s['compile_s']:.1f} | {s['iteration_s']:.3f} | {s['env_steps_per_s']:,.0f} | "
        f"{s['update_rounds_per_s']:,.1f} | {_gib(s['memory_bytes'])} | {_gib(s['peak_device_bytes'])} |",
        "",
        f"(b) env-steps/s at batch {result['sizes']['env_batch']:,}, jitted lax.scan of "
        f"{result['sizes']['scan_steps']} steps, best (median) of {result['sizes']['env_repeats']}.",
        "",
        "| scenario | env-steps/s | median | compile s |",
        "|---|---:|---:|---:|",
    ]
    for name, e in result["envs"].items():
        if e.get("status") != "ok":
            lines.append(f"| {name} | not implemented | - | - |")
            continue
        lines.append(f"| {name} | {e['steps_per_s']:,.0f} | {e['median_steps_per_s']:,.0f} | {e['compile_s']:.1f} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    """CLI: run, print the report, write gpu_scale{_tiny}.{json,md} under --out."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tiny", action="store_true", help="tiny sizes (a CPU smoke run)")
    parser.add_argument(
        "--api",
        choices=("step_batch", "vmap"),
        default="step_batch",
        help="env API of (b): env.step_batch or jax.vmap(env.step_arrays)",
    )
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    parser.add_argument(
        "--scenarios",
        nargs="+",
        choices=jaxmarl_pe.SCENARIOS,
        default=None,
        metavar="NAME",
        help="the scenarios of (b) (default: all); e.g. a quicker smoke run",
    )
    args = parser.parse_args(argv)
    result = run(args.tiny, args.api, scenarios=args.scenarios)
    report = markdown(result)
    print(report, flush=True)
    write_results(args.out, "gpu_scale" + ("_tiny" if args.tiny else ""), result, report)
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
