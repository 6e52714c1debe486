"""Does a team's critic track the return its policy gets? Its logged value against its realised reward, over training.

    python -m experiments.value_drift --names t4_n4_maddpg_maddpg+tuned,t5_maddpg_maddpg+tuned \\
        [--runs runs/appendix_study]

For each run directory (its `config.json` and `metrics/seed_<k>.jsonl`) and each team (the good agents, the
adversaries), at every logged point:
* realised: the team's agents' mean reward per step over the last logged episodes (`episode/reward/<agent>` over
  the episode length);
* implied: the per-step reward that the critic's logged value stands for. `train/q/<agent>` is the critic's mean
  output over a replay minibatch, in the critic's own units: h(reward_scale x Q) under `value_transform=sqrt`,
  reward_scale x Q otherwise. Undone, Q is a discounted return; the episodes end by the time limit only, which
  the critics bootstrap through, so a policy that earns r per step has Q = r / (1 - gamma), and the implied
  reward is (1 - gamma) x Q. Means over the team's agents, then over seeds.
* gap: implied - realised, per step.
A critic that tracks its policy keeps the gap near 0 (the replay's actions, the varying reward within an episode
and the lag of the logged means keep it from being exact). A gap that grows while the realised reward falls is a
value overestimate that the actors follow. (A ratio implied / realised would blow up where the reward crosses 0,
as the deception good team's does.)
Writes experiments/results/value_drift.{json,md} (merged by run name with what is there); without --names,
`python -m experiments.value_drift` rewrites value_drift.md from the committed JSON alone.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import numpy as np

from experiments import runner

ROOT = runner.ROOT
RESULTS = runner.RESULTS
TEAMS = ("good", "adversary")


def h_inv(y: np.ndarray) -> np.ndarray:
    """`maddpg.value_h_inv` in float64 numpy (the learner's runs in jax's float32), with its eps; any shape."""
    from jaxmarl_pe.algos.maddpg import VALUE_EPS as eps

    return np.sign(y) * (np.square((np.sqrt(1.0 + 4.0 * eps * (np.abs(y) + 1.0 + eps)) - 1.0) / (2.0 * eps)) - 1.0)


def implied_reward(q: np.ndarray, learner: dict) -> np.ndarray:
    """The per-step reward (1 - gamma) Q that a logged critic value `q` (the critic's units, any shape) stands for."""
    raw = h_inv(q) if learner["value_transform"] == "sqrt" else q
    return (1.0 - learner["gamma"]) * raw / learner["reward_scale"]


def team_agents(config: dict) -> tuple[dict, int]:
    """{team: agent names} of a run's scenario ("good", "adversary"; teams without agents left out), and its
    episode length in steps, from the run's resolved config."""
    from jaxmarl_pe.envs import make

    env = make(config["scenario"], **config["env"])
    teams = {t: [a for g in env.groups if g.team == t for a in g.agents] for t in TEAMS}
    return {t: a for t, a in teams.items() if a}, env.max_steps


def drift(run_dir: pathlib.Path) -> dict:
    """One run's curves: {team: {"episodes": [E], "realised": [E], "implied": [E], "gap": [E]}}, means over
    the team's agents and then the seeds, at the logged points where the critics have trained (E of them); per
    seed in "per_seed"."""
    from jaxmarl_pe.logger import read_metrics

    config = json.loads((run_dir / "config.json").read_text())
    teams, steps = team_agents(config)
    metrics = read_metrics(run_dir).values()
    out = {}
    for team, agents in teams.items():
        seeds = []
        for rows in metrics:
            rows = [r for r in rows if all(r.get(f"train/q/{a}") is not None for a in agents)]
            if not rows:
                continue
            q = np.array([[r[f"train/q/{a}"] for a in agents] for r in rows])
            seeds.append(
                {
                    "episodes": [r["episode"] for r in rows],
                    "realised": [float(np.mean([r[f"episode/reward/{a}"] for a in agents])) / steps for r in rows],
                    "implied": implied_reward(q, config["learner"]).mean(axis=1).tolist(),
                }
            )
        if not seeds:
            continue
        n = min(len(s["episodes"]) for s in seeds)
        realised = np.mean([s["realised"][:n] for s in seeds], axis=0)
        implied = np.mean([s["implied"][:n] for s in seeds], axis=0)
        out[team] = {
            "episodes": seeds[0]["episodes"][:n],
            "realised": realised.tolist(),
            "implied": implied.tolist(),
            "gap": (implied - realised).tolist(),
            "per_seed": seeds,
        }
    return out


def markdown(results: dict, points=(5000, 10000, 20000, 40000, 60000)) -> str:
    """The report: per run and team, realised / implied per-step reward at a few episodes."""
    lines = [
        "# Value drift: does each team's critic track the return its policy gets?",
        "",
        "Command: `python -m experiments.value_drift --names ...`. Per-step reward, means over seeds: realised "
        "(the logged episode reward over the episode length) / implied by the critic's logged mean value "
        "((1 - gamma) Q, undoing h and the reward scale). See the module docstring for what the gap between "
        "them means.",
        "",
        "| run | team | " + " | ".join(f"{p:,}" for p in points) + " |",
        "|---|---|" + "---|" * len(points),
    ]
    for name, entry in sorted(results.items()):
        for team, c in entry["teams"].items():
            cells = []
            for p in points:
                if p in c["episodes"]:
                    i = c["episodes"].index(p)
                    cells.append(f"{c['realised'][i]:+.3f} / {c['implied'][i]:+.3f}")
                else:
                    cells.append("")
            lines.append(f"| `{name}` | {team} | " + " | ".join(cells) + " |")
    lines += ["", "Each run's command, the commit that measured it and the run's resolved config are in the JSON."]
    return "\n".join(lines) + "\n"


def load(path: pathlib.Path) -> dict | str:
    """The results already at `path` ({} if none), or an error line for an entry this script cannot read."""
    results = json.loads(path.read_text()) if path.is_file() else {}
    for name, entry in results.items():
        teams = entry.get("teams") if isinstance(entry, dict) else None
        if not isinstance(teams, dict) or not all(
            isinstance(c, dict) and {"realised", "implied", "gap"} <= c.keys() for c in teams.values()
        ):
            return (
                f"error: {path}: entry {name!r} is not in this script's format (a 'teams' map of curves with "
                f"'realised', 'implied' and 'gap'); measure it again or remove it"
            )
    return results


def main(argv=None) -> int:
    """The command line: measure --names' runs into value_drift.{json,md}; without --names, rewrite the markdown
    from the committed JSON alone."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--names",
        default="",
        help="comma-separated run names (directories under --runs); none: only value_drift.md, from value_drift.json",
    )
    parser.add_argument("--runs", default=str(ROOT / "runs" / "appendix_study"))
    parser.add_argument("--results", default=str(RESULTS))
    args = parser.parse_args(argv)
    from jaxmarl_pe.atomic import write_json_atomic, write_text_atomic

    names = [n for n in args.names.split(",") if n]
    missing = [n for n in names if not (pathlib.Path(args.runs) / n / "config.json").is_file()]
    if missing:
        print(f"error: no run directory with a config.json for {', '.join(missing)} under {args.runs}", file=sys.stderr)
        return 2
    out_dir = pathlib.Path(args.results)
    path = out_dir / "value_drift.json"
    results = load(path)
    if isinstance(results, str):
        print(results, file=sys.stderr)
        return 2
    commit, command = runner.git_head(), runner.command_line("value_drift", argv)
    for n in names:
        d = pathlib.Path(args.runs) / n
        results[n] = {
            "command": command,
            "commit": commit,
            "config": json.loads((d / "config.json").read_text()),
            "teams": drift(d),
        }
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, results)
    write_text_atomic(out_dir / "value_drift.md", markdown(results))
    print(f"wrote {out_dir}/value_drift.{{json,md}}")
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    sys.exit(main())
