"""Training throughput at the paper's cadence (one update round per 100 transitions, batch 1024).

For each (scenario, num_envs, num_seeds): compile time of one iteration, env-steps/s including the
updates (all seeds counted), update rounds/s, the FLOPs of one update round (XLA cost analysis), the
iteration's device memory (XLA memory analysis: arguments incl. the replay buffer, plus temporaries),
and the fraction of this machine's measured matmul rate that the updates reach.
Also the full paper protocol of simple_speaker_listener (25,000 episodes) timed end to end.
"""
from __future__ import annotations

import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe import buffer
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train, seed_keys, update_schedule

SCENARIOS = ("simple_spread", "simple_speaker_listener", "simple_tag")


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
    runner = tr.init(jax.random.key(0))
    cfg = tr.config

    def one_round(learners, buf, key):
        return tr.learner.update(key, learners, lambda k: buffer.sample(buf, k, cfg.batch_size))[0]

    small = runner.buffer  # sampling cost does not depend on capacity
    cost = jax.jit(one_round).lower(runner.learners, small, jax.random.key(1)).compile().cost_analysis()
    cost = cost[0] if isinstance(cost, (list, tuple)) else cost
    return float(cost.get("flops", float("nan")))


def measure(scenario: str, num_envs: int, num_seeds: int, episodes_per_iter: int, warm_iters: int = 1) -> dict:
    """Throughput of iterations past the warm-up (so every iteration does its share of updates)."""
    cfg = compose([f"scenario={scenario}", f"num_envs={num_envs}", f"num_seeds={num_seeds}",
                   f"log_every={episodes_per_iter}", f"episodes={10 * episodes_per_iter}", f"buffer_size={min(10**6, 10**7 // num_seeds)}"])
    tr = make_train(cfg)
    init = jax.jit(jax.vmap(tr.init))
    it_fn = jax.jit(jax.vmap(tr.iteration, in_axes=(0, None)), donate_argnums=0)
    runner = init(seed_keys(cfg))
    steps = cfg.iteration_steps
    # jump past the warm-up: fill the counters as if warm-up had happened (the buffer fill level only
    # changes which indices are sampled, not the cost)
    t0 = max(cfg.warmup, steps * num_envs)
    runner = runner.replace(t=jnp.full_like(runner.t, t0),
                            buffer=runner.buffer.replace(size=jnp.full_like(runner.buffer.size, cfg.warmup)))
    counts = jnp.asarray(update_schedule(cfg, t0, steps))
    tic = time.perf_counter()
    compiled = it_fn.lower(runner, counts).compile()
    compile_s = time.perf_counter() - tic
    mem = compiled.memory_analysis()
    runner, out = compiled(runner, counts)
    jax.block_until_ready(out)
    times = []
    for _ in range(2):
        tic = time.perf_counter()
        runner, out = compiled(runner, counts)
        jax.block_until_ready(out)
        times.append(time.perf_counter() - tic)
    wall = min(times)
    rounds = int(np.asarray(counts).sum())
    return {"scenario": scenario, "num_envs": num_envs, "num_seeds": num_seeds, "iteration_steps": steps,
            "compile_s": compile_s, "env_steps_per_s": steps * num_envs * num_seeds / wall,
            "updates_per_s": rounds * num_seeds / wall, "update_rounds_per_iteration": rounds,
            "memory_bytes": int(getattr(mem, "argument_size_in_bytes", 0) + getattr(mem, "temp_size_in_bytes", 0)),
            "update_flops": update_flops(tr)}


def paper_protocol(scenario: str = "simple_speaker_listener", algo: str = "maddpg") -> dict:
    """Wall time of the whole paper protocol (25,000 episodes, num_envs 1, one seed), compile included."""
    cfg = compose([f"scenario={scenario}", f"good={algo}", f"adversary={algo}"])
    tic = time.perf_counter()
    tr = make_train(cfg)
    runner, out = jax.jit(tr.run)(jax.random.key(0))
    jax.block_until_ready(out)
    wall = time.perf_counter() - tic
    return {"scenario": scenario, "algo": algo, "episodes": cfg.episodes, "wall_s_including_compile": wall,
            "update_rounds": int(np.asarray(runner.updates)),
            "final_reward": float(np.asarray(out["reward"])[-1].mean())}


def run(quick: bool = False) -> dict:
    """All measurements as a JSON-able dict."""
    rate = matmul_rate()
    grid = [(1, 1), (16, 1), (256, 1), (1024, 1), (1, 4), (1, 16), (64, 16)]
    if quick:
        grid = [(1, 1), (256, 1), (1, 4)]
    rows = []
    for scenario in (SCENARIOS[:2] if quick else SCENARIOS):
        for num_envs, num_seeds in grid:
            # about 2,000 to 20,000 transitions per seed per timed iteration
            per_iter = max(num_envs, 40 if num_envs == 1 else 4 * num_envs)
            row = measure(scenario, num_envs, num_seeds, per_iter)
            row["matmul_fraction"] = row["update_flops"] * row["updates_per_s"] / rate
            rows.append(row)
            print({k: (round(v, 3) if isinstance(v, float) else v) for k, v in row.items()}, flush=True)
    protocol = [paper_protocol("simple_speaker_listener", "maddpg")]
    print(protocol[-1], flush=True)
    from benchmarks import peer_benchmarl

    peer = peer_benchmarl.run(quick=quick)  # {"available": False, "reason": ...} without the peer venv
    return {"matmul_flops_per_s": rate, "rows": rows, "paper_protocol": protocol, "peer": peer}


def markdown(result: dict) -> str:
    """A markdown table of `run`'s result."""
    lines = [f"Measured matmul rate: {result['matmul_flops_per_s'] / 1e9:.1f} GFLOP/s (float32, [1024,64]x[64,64], jitted chain).",
             "", "| scenario | num_envs | num_seeds | compile s | env-steps/s | updates/s | GFLOP/update | "
                 "matmul fraction | memory MB |", "|---|---|---|---|---|---|---|---|---|"]
    for r in result["rows"]:
        lines.append(f"| {r['scenario']} | {r['num_envs']} | {r['num_seeds']} | {r['compile_s']:.1f} | "
                     f"{r['env_steps_per_s']:,.0f} | {r['updates_per_s']:,.1f} | {r['update_flops'] / 1e9:.3f} | "
                     f"{r['matmul_fraction']:.0%} | {r['memory_bytes'] / 2**20:,.0f} |")
    lines += ["", "| paper protocol | algo | episodes | wall s (incl. compile) | update rounds |", "|---|---|---|---|---|"]
    for p in result["paper_protocol"]:
        lines.append(f"| {p['scenario']} | {p['algo']} | {p['episodes']} | {p['wall_s_including_compile']:.1f} | "
                     f"{p['update_rounds']} |")
    if "peer" in result:
        from benchmarks import peer_benchmarl

        lines += ["", "PyTorch peer, measured in the same run:", "", peer_benchmarl.markdown(result["peer"])]
    return "\n".join(lines)


if __name__ == "__main__":
    import json
    import sys

    res = run(quick="--quick" in sys.argv)
    print(markdown(res))
    print(json.dumps(res)[:200])
