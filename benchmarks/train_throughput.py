"""Training throughput at the paper's cadence (one update round per 100 transitions, batch 1024).

For each (scenario, num_envs, num_seeds): compile time of one iteration, env-steps/s including the
updates (all seeds counted), update rounds/s, the FLOPs of one update round (XLA cost analysis), the
iteration's device memory (XLA memory analysis: arguments incl. the replay buffer, plus temporaries),
and two matmul fractions:

* "matmul fraction" (the first measure): the update's XLA-counted FLOP rate against one matmul rate,
  that of [1024, 64] x [64, 64] (`matmul_rate`), whatever the update's layer shapes are;
* "shape fraction": the time the update round's own dots take alone against the measured round time.
  `scenario_profile` gives per scenario the ideal dot time of one round: every distinct dot of its optimized
  HLO timed standalone, shape time x count summed (benchmarks/update_dots.py says how). Row
  fraction = ideal time x update rounds/s of the training iteration (the env steps count against it, as in the
  first measure); the per-scenario table also gives ideal time / the time of one round alone (a jitted loop of
  update rounds, nothing else). The profile is of one seed's round: rows with num_seeds > 1 run the dots
  batched over seeds, which can beat the unbatched shapes (> 100%).

Also the full paper protocol of simple_speaker_listener (25,000 episodes) timed end to end.

`run(tiny=True)` (`python -m benchmarks.run --tiny`, tests/test_benchmarks.py) runs every measurement on
simple_spread with TINY's overrides (8x8 networks, batch 32, a 4,096-transition replay), two grid rows, and a
40-episode "protocol": the plumbing, not the speed. The PyTorch peer is not run then. The replay is the profile's
size, so the rows' update round is the profile's program (one compile; the compilation cache serves the rows), and
no row allocates the 1e6-transition replay of the full rows.
"""

from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from benchmarks.update_dots import compile_update_round, flops_of, profile_markdown, update_dot_profile
from experiments.runner import OPENAI_RECIPE  # the rows' learner, named: a new default preset leaves them as they are
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train, seed_keys, update_schedule

SCENARIOS = ("simple_spread", "simple_speaker_listener", "simple_tag")
TINY = ["scenario.hidden=[8,8]", "batch_size=32", "warmup=100", "buffer_size=4096"]


def matmul_rate(repeats: int = 10, width: int = 64, batch: int = 1024, chain: int = 200) -> float:
    """Measured FLOP/s of float32 matmuls shaped like the update's hidden layers ([1024, 64] x [64, 64]),
    as a jitted chain so dispatch does not count."""
    x = jax.random.normal(jax.random.key(0), (batch, width))
    w = jax.random.normal(jax.random.key(1), (width, width)) / width

    def run(x, w):
        return jax.lax.fori_loop(0, chain, lambda i, a: a + (x * (1.0 + i * 1e-6)) @ w, jnp.zeros_like(x))

    f = jax.jit(run)
    f(x, w).block_until_ready()
    best = np.inf
    for _ in range(repeats):
        tic = time.perf_counter()
        f(x, w).block_until_ready()
        best = min(best, time.perf_counter() - tic)
    return 2 * batch * width * width * chain / best


def update_flops(tr) -> float:
    """XLA-counted FLOPs of one update round (every agent's critic and actor step) on a filled buffer."""
    return flops_of(compile_update_round(tr)[1])


def iteration_times(compiled, runner, counts, repeats: int = 2):
    """Run the compiled (donating) iteration `repeats` times; returns (runner, out, [wall seconds])."""
    times = []
    for _ in range(repeats):
        tic = time.perf_counter()
        runner, out = compiled(runner, counts)
        jax.block_until_ready(out)
        times.append(time.perf_counter() - tic)
    return runner, out, times


def measure(
    scenario: str, num_envs: int, num_seeds: int, episodes_per_iter: int, warm_iters: int = 1, extra=()
) -> dict:
    """Throughput of iterations past the warm-up (so every iteration does its share of updates); `extra`:
    overrides appended to the row's."""
    cfg = compose(
        [
            f"scenario={scenario}",
            OPENAI_RECIPE,
            f"num_envs={num_envs}",
            f"num_seeds={num_seeds}",
            f"log_every={episodes_per_iter}",
            f"episodes={10 * episodes_per_iter}",
            f"buffer_size={min(10**6, 10**7 // num_seeds)}",
            *extra,
        ]
    )
    tr = make_train(cfg)
    init = jax.jit(jax.vmap(tr.init))
    it_fn = jax.jit(jax.vmap(tr.iteration, in_axes=(0, None)), donate_argnums=0)
    runner = init(seed_keys(cfg))
    steps = cfg.iteration_steps
    # jump past the warm-up: fill the counters as if warm-up had happened (the buffer fill level only
    # changes which indices are sampled, not the cost)
    t0 = max(cfg.warmup, steps * num_envs)
    replay = runner.learners.replay
    runner = runner.replace(
        t=jnp.full_like(runner.t, t0),
        learners=runner.learners.replace(replay=replay.replace(size=jnp.full_like(replay.size, cfg.warmup))),
    )
    counts = jnp.asarray(update_schedule(cfg, t0, steps))
    tic = time.perf_counter()
    compiled = it_fn.lower(runner, counts).compile()
    compile_s = time.perf_counter() - tic
    mem = compiled.memory_analysis()
    runner, out = compiled(runner, counts)
    jax.block_until_ready(out)
    runner, out, times = iteration_times(compiled, runner, counts, repeats=2)
    wall = min(times)
    rounds = int(np.asarray(counts).sum())
    return {
        "scenario": scenario,
        "num_envs": num_envs,
        "num_seeds": num_seeds,
        "iteration_steps": steps,
        "compile_s": compile_s,
        "env_steps_per_s": steps * num_envs * num_seeds / wall,
        "updates_per_s": rounds * num_seeds / wall,
        "update_rounds_per_iteration": rounds,
        "memory_bytes": int(getattr(mem, "argument_size_in_bytes", 0) + getattr(mem, "temp_size_in_bytes", 0)),
        "update_flops": update_flops(tr),
    }


def paper_protocol(scenario: str = "simple_speaker_listener", algo: str = "maddpg", extra=()) -> dict:
    """Wall time of the whole paper protocol (25,000 episodes, num_envs 1, one seed; algo: maddpg or ddpg, under
    openai's recipe; `extra` overrides on top), compile included."""
    cfg = compose([f"scenario={scenario}", OPENAI_RECIPE, f"good={algo}", f"adversary={algo}", *extra])
    tic = time.perf_counter()
    tr = make_train(cfg)
    runner, out = jax.jit(tr.run)(jax.random.key(0))
    jax.block_until_ready(out)
    wall = time.perf_counter() - tic
    return {
        "scenario": scenario,
        "algo": algo,
        "episodes": cfg.episodes,
        "wall_s_including_compile": wall,
        "update_rounds": int(np.asarray(runner.updates)),
        "final_reward": float(np.asarray(out["reward"])[-1].mean()),
    }


def scenario_profile(scenario: str, quick: bool = False, extra=()) -> dict:
    """`update_dot_profile` of `scenario`'s default learner (batch 1024, its scenario width; `extra` overrides on
    top); the update's shapes do not depend on num_envs, num_seeds or the buffer capacity, so one profile serves
    every row."""
    cfg = compose([f"scenario={scenario}", OPENAI_RECIPE, "buffer_size=4096", "episodes=1000", *extra])
    prof = update_dot_profile(make_train(cfg), repeats=3 if quick else 5, standalone_rounds=5 if quick else 10)
    prof["hidden"] = list(getattr(cfg.learner, "hidden", ()))
    return prof


def run(quick: bool = False, tiny: bool = False) -> dict:
    """All measurements as a JSON-able dict (quick: fewer rows and scenarios; tiny: see the module docstring)."""
    rate = matmul_rate(repeats=2, chain=20) if tiny else matmul_rate()
    grid = [(1, 1), (16, 1), (256, 1), (1024, 1), (1, 4), (1, 16), (64, 16)]
    if quick or tiny:
        grid = [(1, 1), (2, 2)] if tiny else [(1, 1), (256, 1), (1, 4)]
    extra = TINY if tiny else ()
    rows, profiles = [], {}
    for scenario in SCENARIOS[:1] if tiny else SCENARIOS[:2] if quick else SCENARIOS:
        profiles[scenario] = prof = scenario_profile(scenario, quick or tiny, extra)
        print({k: v for k, v in prof.items() if k != "dots"}, flush=True)
        for num_envs, num_seeds in grid:
            # about 2,000 to 20,000 transitions per seed per timed iteration
            per_iter = max(num_envs, 40 if num_envs == 1 else 4 * num_envs)
            row = measure(scenario, num_envs, num_seeds, 4 * num_envs if tiny else per_iter, extra=extra)
            row["matmul_fraction"] = row["update_flops"] * row["updates_per_s"] / rate
            row["shape_fraction"] = prof["ideal_s"] * row["updates_per_s"]
            rows.append(row)
            print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
    protocol = [paper_protocol("simple_speaker_listener", "maddpg", [*extra, "episodes=40"] if tiny else ())]
    print(protocol[-1], flush=True)
    from benchmarks import peer_benchmarl

    # {"available": False, "reason": ...} without the peer venv
    peer = {"available": False, "reason": "not run in tiny mode"} if tiny else peer_benchmarl.run(quick=quick)
    return {
        "matmul_flops_per_s": rate,
        "rows": rows,
        "dot_profiles": profiles,
        "paper_protocol": protocol,
        "peer": peer,
    }


def markdown(result: dict) -> str:
    """The report of `run`'s result (a dict): markdown tables as one str, no trailing newline."""
    lines = [
        f"Measured matmul rate: {result['matmul_flops_per_s'] / 1e9:.1f} GFLOP/s "
        "(float32, [1024,64]x[64,64], jitted chain).",
        "matmul fraction = XLA FLOPs per round x rounds/s / that rate; shape fraction = ideal time of the "
        "round's own dots (each shape timed alone) x rounds/s.",
        "",
        "| scenario | num_envs | num_seeds | compile s | env-steps/s | updates/s | GFLOP/update | "
        "matmul fraction | shape fraction | memory MB |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in result["rows"]:
        shape = f"{r['shape_fraction']:.0%}" if r.get("shape_fraction") is not None else "-"
        lines.append(
            f"| {r['scenario']} | {r['num_envs']} | {r['num_seeds']} | {r['compile_s']:.1f} | "
            f"{r['env_steps_per_s']:,.0f} | {r['updates_per_s']:,.1f} | {r['update_flops'] / 1e9:.3f} | "
            f"{r['matmul_fraction']:.0%} | {shape} | {r['memory_bytes'] / 2**20:,.0f} |"
        )
    if result.get("dot_profiles"):
        lines += profile_markdown(result["dot_profiles"])
    lines += [
        "",
        "| paper protocol | algo | episodes | wall s (incl. compile) | update rounds |",
        "|---|---|---|---|---|",
    ]
    for p in result["paper_protocol"]:
        lines.append(
            f"| {p['scenario']} | {p['algo']} | {p['episodes']} | {p['wall_s_including_compile']:.1f} | "
            f"{p['update_rounds']} |"
        )
    if "peer" in result:
        from benchmarks import peer_benchmarl

        lines += ["", "PyTorch peer, measured in the same run:", "", peer_benchmarl.markdown(result["peer"])]
    return "\n".join(lines)


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    import json
    import sys

    res = run(quick="--quick" in sys.argv)
    print(markdown(res))
    print(json.dumps(res)[:200])
