"""Environment throughput: env-steps/s of jaxmarl_pe, JaxMARL 0.2's MPE and mpe2 1.1.1, in one run.

One env-step = every agent of one environment acting once. Both JAX envs run the same harness: one
jitted `lax.scan` of `SCAN_STEPS` steps over a batch. Each scan step draws uniform random Discrete
actions for every agent of every env with one `jax.random.randint` [batch, agents] call, splits one
key per env, and calls an auto-resetting batched step the way a user would: ours as
`env.step_batch` (the batched array API: tuples over groups; resets computed only on steps where an
episode ends) and, for comparison, as `jax.vmap(env.step_arrays)`; JaxMARL as `jax.vmap(env.step)`
with dicts keyed by agent. Each step's observations, rewards and dones are carried out of the scan
(as a trainer would store them), so nothing a user receives is dead code, and no extra reduction is
timed. Every env starts at step 0, so all episodes end together every 25 steps (as in a rollout).

Compile time (trace + lower + compile) and the first, warm-up run are timed apart from the `repeats`
timed runs; we report the best (headline) and the median. mpe2 is pure Python/NumPy, one env at a
time: batch 1 only, a Python loop over its parallel API that resets when the episode truncates.

    python -m benchmarks.env_throughput --scenarios simple_spread --batches 16384   # one cell

`run(tiny=True)` (`python -m benchmarks.run --tiny`, tests/test_benchmarks.py): simple at batches 1 and 8, one
repeat, 100 mpe2 steps: the plumbing, not the speed.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import statistics
import time

import jax
import jax.numpy as jnp
import numpy as np

import jaxmarl_pe
from benchmarks import machine_info, package_version
from jaxmarl_pe.atomic import write_text_atomic

SCAN_STEPS = 100
BATCHES = (1, 64, 1024, 4096, 16384)
REPEATS = 3
QUICK_SCENARIOS = ("simple_spread", "simple_tag")
QUICK_BATCHES = (1, 4096)
QUICK_REPEATS = 2
TINY_SCENARIOS, TINY_BATCHES, TINY_MPE2_STEPS = ("simple",), (1, 8), 100
MPE2_STEPS = 2000  # per timed mpe2 repeat (80 episodes)
TARGET_BATCH = 4096  # the "at least 2x JaxMARL at batch >= 4096" target

# Our scenario name -> JaxMARL env id / mpe2 module (default sizes agree across the three).
JAXMARL_IDS = {n: f"MPE_{n}_v4" if n == "simple_speaker_listener" else f"MPE_{n}_v3" for n in jaxmarl_pe.SCENARIOS}
MPE2_MODULES = {n: f"{n}_v4" if n == "simple_speaker_listener" else f"{n}_v3" for n in jaxmarl_pe.SCENARIOS}


# --- the shared JAX harness -------------------------------------------------------------------
def scan_program(reset, step_batch, to_actions, action_n, batch: int, steps: int = SCAN_STEPS):
    """(init, run) for a batch of `batch` envs.

    reset: key -> (obs, state) of one env; step_batch: (keys [batch], state, actions) -> (obs, state,
    rew, done, info) of the batch, with auto-reset; action_n: [A] Discrete sizes; to_actions: int32
    [batch, A] -> the env's batched action structure. init(key) -> batched state; run(key, state) -> (state, (obs, rew,
    done) of the last step) runs `steps` steps of uniform random actions.
    """
    action_n = np.asarray(action_n, np.int32)

    def init(key):
        return jax.vmap(reset)(jax.random.split(key, batch))[1]

    def run(key, state):
        def body(carry, _):
            key, state, _ = carry
            key, k_act, k_env = jax.random.split(key, 3)
            acts = jax.random.randint(k_act, (batch, action_n.size), 0, action_n, dtype=jnp.int32)
            obs, state, rew, done, _ = step_batch(jax.random.split(k_env, batch), state, to_actions(acts))
            return (key, state, (obs, rew, done)), None

        acts = jnp.zeros((batch, action_n.size), jnp.int32)
        shapes = jax.eval_shape(step_batch, jax.random.split(key, batch), state, to_actions(acts))
        last = jax.tree.map(lambda s: jnp.zeros(s.shape, s.dtype), (shapes[0], shapes[2], shapes[3]))
        (_, state, last), _ = jax.lax.scan(body, (key, state, last), None, length=steps)
        return state, last

    return init, run


def time_program(init, run, batch: int, repeats: int, steps: int = SCAN_STEPS) -> dict:
    """Compile `run` ahead of time, warm it up, then time `repeats` runs (block_until_ready).

    Returns seconds for compile (trace + lower + compile), warm-up and each repeat, and env-steps/s
    at the best and the median repeat.
    """
    key = jax.random.key(0)
    state = jax.block_until_ready(jax.jit(init)(key))
    t0 = time.perf_counter()
    compiled = jax.jit(run).lower(key, state).compile()
    compile_s = time.perf_counter() - t0
    t0 = time.perf_counter()
    jax.block_until_ready(compiled(key, state))
    warmup_s = time.perf_counter() - t0
    times = []
    for r in range(repeats):
        k = jax.random.fold_in(key, r + 1)
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(k, state))
        times.append(time.perf_counter() - t0)
    best, median = min(times), statistics.median(times)
    return {
        "compile_s": compile_s,
        "warmup_s": warmup_s,
        "times_s": times,
        "best_s": best,
        "median_s": median,
        "steps_per_s": batch * steps / best,
        "median_steps_per_s": batch * steps / median,
    }


# --- the three implementations ------------------------------------------------------------------
def ours(name: str, api: str = "step_batch"):
    """(reset, step_batch, to_actions, action_n) of jaxmarl_pe's scenario `name` (array API).

    api: "step_batch" (the batched step, resets computed only on steps where an episode ends) or
    "vmap" (`jax.vmap(env.step_arrays)`, a reset computed every step).
    """
    env = jaxmarl_pe.make(name)
    groups = env.groups
    step = {"step_batch": env.step_batch, "vmap": jax.vmap(env.step_arrays)}[api]

    def to_actions(acts):
        return tuple(acts[:, g.start : g.start + g.num] for g in groups)

    return env.reset_arrays, step, to_actions, [g.discrete_n for g in groups for _ in g.agents]


def jaxmarl(name: str):
    """(reset, vmap(step), to_actions, action_n) of JaxMARL's MPE `name` (dict API), or None if absent."""
    import jaxmarl as jm

    env_id = JAXMARL_IDS[name]
    if env_id not in jm.registered_envs:
        return None
    env = jm.make(env_id, action_type="Discrete")
    agents = list(env.agents)

    def to_actions(acts):
        return {a: acts[:, i] for i, a in enumerate(agents)}

    return env.reset, jax.vmap(env.step), to_actions, [env.action_space(a).n for a in agents]


def mpe2_rate(name: str, steps: int, repeats: int) -> dict:
    """mpe2's env-steps/s at batch 1: Python loop of random Discrete actions, reset on truncation."""
    from pettingzoo.utils.env_logger import EnvLogger

    EnvLogger.suppress_output()
    env = importlib.import_module(f"mpe2.{MPE2_MODULES[name]}").parallel_env(max_cycles=25, continuous_actions=False)
    rng = np.random.default_rng(0)
    env.reset(seed=0)
    n = {a: env.action_space(a).n for a in env.possible_agents}

    def loop(count):
        t0 = time.perf_counter()
        for _ in range(count):
            if not env.agents:
                env.reset()
            env.step({a: int(rng.integers(n[a])) for a in env.agents})
        return time.perf_counter() - t0

    loop(50)  # warm-up
    times = [loop(steps) for _ in range(repeats)]
    return {
        "batch": 1,
        "steps": steps,
        "times_s": times,
        "steps_per_s": steps / min(times),
        "median_steps_per_s": steps / statistics.median(times),
    }


def scenario_available(name: str) -> bool:
    """True when jaxmarl_pe's scenario module for `name` exists (others are still being written)."""
    module = jaxmarl_pe.SCENARIOS[name][0]
    return importlib.util.find_spec(f"jaxmarl_pe.envs.scenarios.{module}") is not None


# --- the section ------------------------------------------------------------------------------
SIDES = ("ours", "ours_vmap", "jaxmarl")  # JSON keys: step_batch, vmap(step_arrays), JaxMARL vmap(step)


def run(quick: bool, scenarios=None, batches=None, repeats=None, log=print, tiny: bool = False) -> dict:
    """Measure every available scenario at every batch size; returns a JSON-able dict.

    quick: simple_spread and simple_tag at batches 1 and 4096 with 2 repeats; tiny: TINY_SCENARIOS at
    TINY_BATCHES, 1 repeat, TINY_MPE2_STEPS mpe2 steps. scenarios, batches,
    repeats override the defaults (e.g. for profiling one cell). Per scenario and batch: "ours"
    (`env.step_batch`), "ours_vmap" (`vmap(env.step_arrays)`) and "jaxmarl" (`vmap(env.step)`).
    """
    scenarios = list(scenarios or (TINY_SCENARIOS if tiny else QUICK_SCENARIOS if quick else jaxmarl_pe.SCENARIOS))
    for s in scenarios:
        if s not in jaxmarl_pe.SCENARIOS:
            raise ValueError(f"unknown scenario {s!r}; valid scenarios: {sorted(jaxmarl_pe.SCENARIOS)}")
    batches = [int(b) for b in (batches or (TINY_BATCHES if tiny else QUICK_BATCHES if quick else BATCHES))]
    repeats = int(repeats or (1 if tiny else QUICK_REPEATS if quick else REPEATS))
    meta = dict(
        machine_info(),
        jaxmarl=package_version("jaxmarl"),
        mpe2=package_version("mpe2"),
        jaxmarl_pe=jaxmarl_pe.__version__,
    )
    out = {
        "meta": meta,
        "scan_steps": SCAN_STEPS,
        "repeats": repeats,
        "batches": batches,
        "quick": quick,
        "tiny": tiny,
        "scenarios": {},
    }
    for name in scenarios:
        if not scenario_available(name):
            log(f"{name}: not implemented (module missing), skipped")
            out["scenarios"][name] = {"status": "not implemented"}
            continue
        impls = {"ours": ours(name, "step_batch"), "ours_vmap": ours(name, "vmap"), "jaxmarl": jaxmarl(name)}
        entry = {"status": "ok", "jaxmarl_id": JAXMARL_IDS[name] if impls["jaxmarl"] else None}
        entry.update({side: {} for side in SIDES})
        for batch in batches:
            for side, impl in impls.items():
                if impl is None:
                    continue
                res = time_program(*scan_program(*impl, batch=batch), batch=batch, repeats=repeats)
                entry[side][str(batch)] = res
                log(
                    f"{name:24s} {side:9s} batch {batch:6d}: {res['steps_per_s'] / 1e6:8.3f}M env-steps/s "
                    f"(median {res['median_steps_per_s'] / 1e6:.3f}M, compile {res['compile_s']:.1f}s)"
                )
        entry["mpe2"] = mpe2_rate(name, TINY_MPE2_STEPS if tiny else MPE2_STEPS // (4 if quick else 1), repeats)
        log(f"{name:24s} mpe2      batch      1: {entry['mpe2']['steps_per_s'] / 1e3:8.1f}k env-steps/s")
        out["scenarios"][name] = entry
    out["targets"] = targets(out)
    return out


def targets(result: dict) -> list:
    """The issue's targets checked against `result`: [{target, measured, met}] (cells not run are skipped)."""
    checks = []
    for name in ("simple_spread", "simple_tag"):
        e = result["scenarios"].get(name, {})
        for b in (b for b in result["batches"] if b >= TARGET_BATCH):
            o, j = e.get("ours", {}).get(str(b)), e.get("jaxmarl", {}).get(str(b))
            if o and j:
                ratio = o["steps_per_s"] / j["steps_per_s"]
                checks.append(
                    {"target": f"{name} batch {b}: >= 2x JaxMARL", "measured": f"{ratio:.2f}x", "met": ratio >= 2.0}
                )
    o = result["scenarios"].get("simple_spread", {}).get("ours", {}).get("16384")
    if o:
        checks.append(
            {
                "target": "simple_spread batch 16384: > 2M env-steps/s",
                "measured": _rate(o["steps_per_s"]),
                "met": o["steps_per_s"] > 2e6,
            }
        )
    return checks


def _rate(x) -> str:
    if x is None:
        return "-"
    return f"{x / 1e6:.2f}M" if x >= 1e6 else f"{x / 1e3:.1f}k"


def _cell(res) -> str:
    return f"{_rate(res['steps_per_s'])} ({_rate(res['median_steps_per_s'])})" if res else "-"


def markdown(result: dict) -> str:
    """A markdown report of `run`'s result: the throughput table, the targets and the mpe2 table."""
    m = result["meta"]
    dirty = " (+ local changes)" if m.get("git_dirty") else ""
    lines = [
        "## Environment throughput (env-steps/s)",
        "",
        f"{m['date']}, jax {m['jax']} ({m['backend']}, {m['cpu_affinity']} of {m['cpu_count']} CPUs usable), "
        f"JaxMARL {m['jaxmarl']}, mpe2 {m['mpe2']}, commit {m['git_commit']}{dirty}. One env-step = every agent "
        f"acting once in one env; jitted `lax.scan` of {result['scan_steps']} steps of random Discrete actions with "
        f"auto-reset, best of {result['repeats']} timed runs (median in brackets); compile time apart. "
        "`step_batch` computes resets only on steps where an episode ends; `vmap(step_arrays)` and JaxMARL's "
        "`vmap(step)` compute one every step. Ratio = step_batch / JaxMARL (vmap(step_arrays) / JaxMARL).",
        "",
        "| scenario | batch | jaxmarl_pe step_batch | jaxmarl_pe vmap(step_arrays) | JaxMARL 0.2 vmap(step) "
        "| ratio | compile s (step_batch / JaxMARL) |",
        "|---|---:|---:|---:|---:|---:|---:|",
    ]
    for name, e in result["scenarios"].items():
        if e["status"] != "ok":
            lines.append(f"| {name} | - | not implemented | - | - | - | - |")
            continue
        for b in map(str, result["batches"]):
            o, v, j = e["ours"].get(b), e["ours_vmap"].get(b), e["jaxmarl"].get(b)
            ratio = (
                f"{o['steps_per_s'] / j['steps_per_s']:.2f}x ({v['steps_per_s'] / j['steps_per_s']:.2f}x)"
                if o and v and j
                else "-"
            )
            comp = f"{o['compile_s']:.1f} / {j['compile_s']:.1f}" if o and j else "-"
            lines.append(
                f"| {name} | {b} | {_cell(o)} | {_cell(v)} | {_cell(j) if j else 'no such env'} | {ratio} | {comp} |"
            )
    if result.get("targets"):
        lines += ["", "Targets:", ""]
        lines += [f"- {t['target']}: {t['measured']} ({'met' if t['met'] else 'MISSED'})" for t in result["targets"]]
    lines += [
        "",
        "mpe2 (pure Python/NumPy, one env at a time, so batch 1 only):",
        "",
        "| scenario | mpe2 env-steps/s |",
        "|---|---:|",
    ]
    for name, e in result["scenarios"].items():
        if e["status"] == "ok":
            lines.append(f"| {name} | {_cell(e['mpe2'])} |")
    return "\n".join(lines) + "\n"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="simple_spread and simple_tag at batches 1, 4096")
    parser.add_argument("--scenarios", nargs="+", help="subset of scenarios")
    parser.add_argument("--batches", nargs="+", type=int, help="subset of batch sizes")
    parser.add_argument("--repeats", type=int, help="timed runs per cell")
    parser.add_argument("--json", help="also write the result to this JSON file")
    args = parser.parse_args(argv)
    result = run(args.quick, args.scenarios, args.batches, args.repeats)
    print(markdown(result))
    if args.json:
        write_text_atomic(args.json, json.dumps(result, indent=1))


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
