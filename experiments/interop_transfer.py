"""Policy transfer: trained actors scored inside a real mpe2 env against our evaluator (issue 11, section 2).

    python -m experiments.interop_transfer [--runs /tmp/interop_runs] [--episodes 1000]

Trains (or reuses, when `<runs>/<name>/provenance.json` exists) one `variant=mpe2` run per task with the
README's CLI (`runner.train_and_evaluate`): speaker-listener and simple_spread, the paper protocol (25,000 episodes,
1 seed), and speaker-listener again with `algo=tuned` (a policy that reaches its target, so that success rates are
compared away from 0). Then, for each run and two action modes, plays `episodes` episodes
* in our evaluator: `jaxmarl_pe.evaluate.make_rollout` with evaluate's keys (`fold_in(key(12345), seed)`),
  i.e. the episodes `python -m jaxmarl_pe.evaluate run=<dir> episodes=1000 [actions=...]` scores, and
* inside mpe2 1.1.1 (`mpe2.<scenario>.parallel_env(max_cycles=25)`), acting through
  `jaxmarl_pe.interop.mpe2_policy`, one `reset(seed=i)` per episode:
  - "stochastic / Box": Gumbel-softmax samples (as trained) as Box actions (`continuous_actions=True`);
  - "argmax / Discrete": the one-hot argmax as mpe2 Discrete indices, against `actions=deterministic`.
Metrics per episode: the mean over agents of the episode return (both variants' rewards are mpe2's), and
the task metric read from the world (ours: `info["metrics"]`; mpe2: its `world` entities):
speaker-listener success (listener within 0.115 of the goal at the last step) and final distance; spread
`avg_dist` (per step, sum over landmarks of the nearest agent's distance, averaged over the 25 steps).
Each mean gets a 95% percentile bootstrap interval over episodes (`jaxmarl_pe.stats.bootstrap_ci`), and the
mpe2 - ours difference one from resampling both sides; the two agree when that interval contains 0.
Writes experiments/results/interop_transfer.{json,md}.
"""

from __future__ import annotations

import argparse
import importlib
import json
import pathlib
import subprocess
import sys
import time

import numpy as np

from experiments.runner import OPENAI_RECIPE, ROOT, train_and_evaluate
from jaxmarl_pe.atomic import write_text_atomic
from jaxmarl_pe.stats import bootstrap_ci, bootstrap_diff_ci

# run name -> (scenario, mpe2 module, extra training overrides); each names its preset (`algo=`), so that a change of
# conf/train.yaml's default preset leaves the runs as they are
TASKS = {
    "sl": ("simple_speaker_listener", "simple_speaker_listener_v4", [OPENAI_RECIPE]),
    "sl_tuned": ("simple_speaker_listener", "simple_speaker_listener_v4", ["algo=tuned"]),
    "spread": ("simple_spread", "simple_spread_v3", [OPENAI_RECIPE]),
}
COMMON = ["variant=mpe2", "num_seeds=1", "seed=0", "progress=false", "tensorboard=false"]
MODES = {"stochastic / Box": (False, True, "stochastic"), "argmax / Discrete": (True, False, "deterministic")}
EVAL_SEED = 12345  # jaxmarl_pe.evaluate's default
SL_RADIUS = 0.115  # evaluate's target_reach_pct radius


def task_metrics(scenario: str, rewards, metrics) -> dict:
    """Per-episode values. rewards [25, E, A]; metrics {name: [25, E, ...]} -> {name: [E]}."""
    out = {"reward_per_agent": np.asarray(rewards).sum(0).mean(-1)}
    if scenario == "simple_speaker_listener":
        final = np.asarray(metrics["dist"])[-1]
        out.update(success_pct=100.0 * (final < SL_RADIUS), final_dist=final)
    else:
        out.update(avg_dist=np.asarray(metrics["min_dist"]).sum(-1).mean(0))
    return out


def ours(run_dir, episodes: int, deterministic) -> dict:
    """Our evaluator's episodes of training seed 0: (per-episode metrics, evaluate's summary, checkpoint episode)."""
    import jax

    from jaxmarl_pe.evaluate import eval_keys, load_run, make_rollout, summarize

    config, tr, runner, meta = load_run(run_dir)
    rollout = jax.jit(jax.vmap(make_rollout(tr, episodes, deterministic)))
    keys = eval_keys(EVAL_SEED, config.num_seeds)
    metrics, rewards = jax.device_get(rollout(runner.learners, keys))
    m0 = {k: np.asarray(v[0]) for k, v in metrics.items()}
    summary = summarize(config.scenario, m0)  # what `python -m jaxmarl_pe.evaluate` reports for this seed
    return task_metrics(config.scenario, rewards[0], m0), summary, meta["episode"]


def world_metrics(scenario: str, world) -> dict:
    """This step's task quantities read from an mpe2 world."""
    if scenario == "simple_speaker_listener":
        listener, goal = world.agents[1], world.agents[0].goal_b
        return {"dist": np.linalg.norm(listener.state.p_pos - goal.state.p_pos)}
    pos = np.stack([a.state.p_pos for a in world.agents])
    land = np.stack([lm.state.p_pos for lm in world.landmarks])
    return {"min_dist": np.linalg.norm(pos[None] - land[:, None], axis=-1).min(1)}


def in_mpe2(run_dir, scenario: str, module: str, episodes: int, deterministic, continuous: bool) -> dict:
    """Episodes of the run's seed-0 actors inside mpe2 through mpe2_policy: per-episode metrics."""
    from pettingzoo.utils.env_logger import EnvLogger

    from jaxmarl_pe.interop import mpe2_policy

    EnvLogger.suppress_output()
    zoo = importlib.import_module(f"mpe2.{module}").parallel_env(max_cycles=25, continuous_actions=continuous)
    policy = mpe2_policy(run_dir, deterministic=deterministic, continuous_actions=continuous, seed=1)
    rewards, metrics = [], []
    for ep in range(episodes):
        obs, _ = zoo.reset(seed=ep)
        ep_rewards, ep_metrics = [], []
        while zoo.agents:
            obs, r, _, _, _ = zoo.step(policy(obs))
            ep_rewards.append([r[a] for a in zoo.possible_agents])
            ep_metrics.append(world_metrics(scenario, zoo.unwrapped.world))
        rewards.append(ep_rewards)
        metrics.append({k: np.stack([m[k] for m in ep_metrics]) for k in ep_metrics[0]})
    rewards = np.transpose(np.asarray(rewards), (1, 0, 2))  # [25, E, A]
    stacked = {k: np.stack([m[k] for m in metrics], 1) for k in metrics[0]}  # [25, E, ...]
    return task_metrics(scenario, rewards, stacked)


def compare(a: dict, b: dict) -> dict:
    """{metric: mean and 95% CI of mpe2 (a), ours (b), their difference, and whether they agree}."""
    out = {}
    for name in a:
        lo, hi = bootstrap_diff_ci(a[name], b[name])
        ci_a, ci_b = bootstrap_ci(a[name]), bootstrap_ci(b[name])
        out[name] = {
            "mpe2": {"mean": float(np.mean(a[name])), "ci95": ci_a},
            "ours": {"mean": float(np.mean(b[name])), "ci95": ci_b},
            "diff": {"mean": float(np.mean(a[name]) - np.mean(b[name])), "ci95": [lo, hi]},
            "agree": bool(lo <= 0.0 <= hi),
            "each_mean_in_other_ci": bool(
                ci_b[0] <= np.mean(a[name]) <= ci_b[1] and ci_a[0] <= np.mean(b[name]) <= ci_a[1]
            ),
        }
    return out


def markdown(result: dict) -> str:
    """The results table."""
    lines = [
        "# Policy transfer: our actors inside mpe2 vs our evaluator",
        "",
        f"Command: `{result['command']}`  ",
        f"Commit: `{result['commit']}` (src dirty: {result['dirty_src']})  ",
        f"Episodes per side: {result['episodes']}; intervals: 95% percentile bootstrap over episodes "
        "(10,000 resamples); agree = the interval of the difference (mpe2 - ours) contains 0.",
        "",
        "| run | actions (ours / mpe2) | metric | ours | mpe2 | mpe2 - ours [95% CI] | agree |",
        "|---|---|---|---:|---:|---:|---|",
    ]
    for task, block in result["tasks"].items():
        for mode, metrics in block["modes"].items():
            for name, c in metrics.items():
                f = (lambda x: f"{x:.2f}") if "pct" in name else (lambda x: f"{x:.3f}")
                lines.append(
                    f"| {task} | {mode} | {name} | {f(c['ours']['mean'])} "
                    f"[{f(c['ours']['ci95'][0])}, {f(c['ours']['ci95'][1])}] | {f(c['mpe2']['mean'])} "
                    f"[{f(c['mpe2']['ci95'][0])}, {f(c['mpe2']['ci95'][1])}] | {f(c['diff']['mean'])} "
                    f"[{f(c['diff']['ci95'][0])}, {f(c['diff']['ci95'][1])}] | "
                    f"{'yes' if c['agree'] else 'no'} |"
                )
    lines += [
        "",
        "Runs (trained with `variant=mpe2`, 25,000 episodes, 1 seed; `sl` and `spread` the paper protocol, "
        "`sl_tuned` the README's `algo=tuned` preset):",
        "",
    ]
    for task, block in result["tasks"].items():
        p = block["provenance"]
        lines.append(
            f"- {task} ({block['scenario']}): `{p['command']}` ({p['train_wall_s']:.0f} s, commit "
            f"`{p['commit'][:7]}`, src dirty: {p['dirty_src']}); "
            f"checkpoint episode {block['checkpoint_episode']}"
        )
    lines += [
        "",
        "The mpe2 side acts through `jaxmarl_pe.interop.mpe2_policy(run, deterministic=..., "
        "continuous_actions=...)` in `mpe2.<scenario>.parallel_env(max_cycles=25, continuous_actions=...)`, "
        "one `reset(seed=i)` per episode; ours is `jaxmarl_pe.evaluate.make_rollout` with evaluate's keys. "
        f"Wall time: {result['wall_s']:.0f} s.",
        "",
    ]
    return "\n".join(lines)


def main(argv=None) -> int:
    """Train or reuse the runs, evaluate both ways, write the JSON and markdown."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", default="/tmp/interop_runs")
    parser.add_argument("--episodes", type=int, default=1000)
    parser.add_argument("--out", default=str(ROOT / "experiments" / "results" / "interop_transfer"))
    args = parser.parse_args(argv)
    tic = time.time()
    runs = pathlib.Path(args.runs)
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    dirty = bool(
        subprocess.run(["git", "status", "--porcelain", "src"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    )
    result = {
        "command": " ".join(["python -m experiments.interop_transfer"] + (argv if argv is not None else sys.argv[1:])),
        "commit": commit,
        "dirty_src": dirty,
        "episodes": args.episodes,
        "eval_seed": EVAL_SEED,
        "tasks": {},
    }
    for task, (scenario, module, extra) in TASKS.items():
        d = runs / task
        train_and_evaluate(d, [f"scenario={scenario}"] + extra + COMMON, {})
        config = json.loads((d / "config.json").read_text())
        block = {
            "scenario": scenario,
            "run_dir": str(d),
            "config": config,
            "provenance": json.loads((d / "provenance.json").read_text()),
            "modes": {},
            "evaluator": {},
        }
        for mode, (deterministic, continuous, actions) in MODES.items():
            t = time.time()
            ours_values, summary, block["checkpoint_episode"] = ours(d, args.episodes, deterministic)
            zoo_values = in_mpe2(d, scenario, module, args.episodes, deterministic, continuous)
            block["modes"][mode] = compare(zoo_values, ours_values)
            block["evaluator"][actions] = summary
            print(f"{scenario} {mode}: {time.time() - t:.0f} s", flush=True)
            for name, c in block["modes"][mode].items():
                print(
                    f"  {name}: ours {c['ours']['mean']:.4f} {c['ours']['ci95']}, mpe2 {c['mpe2']['mean']:.4f} "
                    f"{c['mpe2']['ci95']}, diff CI {c['diff']['ci95']}, agree {c['agree']}",
                    flush=True,
                )
        result["tasks"][task] = block
    result["wall_s"] = time.time() - tic
    out = pathlib.Path(args.out)
    for suffix, text in ((".json", json.dumps(result, indent=2, default=list)), (".md", markdown(result))):
        write_text_atomic(out.with_suffix(suffix), text)
    print(markdown(result))
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
