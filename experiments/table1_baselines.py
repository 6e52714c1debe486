"""Table 1's other rows (issue 10): the paper's decentralised baselines on cooperative communication, beside MADDPG
and DDPG, in the Table 1 study's protocol (10 vmapped seeds, 25,000 episodes, 1000 evaluation episodes per seed,
evaluation seed 12345).

    python experiments/table1_baselines.py all       # train + evaluate the missing baseline rows, then report
    python experiments/table1_baselines.py report    # the table from what has finished

Rows trained here are levers of `experiments/table1_study.py` (same runs directory, same protocol and metrics):
`dqn` (independent DQN, `good=dqn`). The actor-critic, TRPO and REINFORCE rows are not built yet. The MADDPG and
DDPG rows (faithful and the Table 1 preset) are read from the committed experiments/results/table1_study.json,
which names the commit and command that produced them. Target reach: the listener ends within 0.115 of the goal
(stochastic actions: DQN's epsilon-greedy at its final epsilon 0.05; deterministic: greedy). The paper's claim
checked: the baselines fail where MADDPG succeeds, i.e. each baseline's reach interval lies below MADDPG's.
Output: experiments/results/table1_baselines.{json,md}.
"""
from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

import table1_study as t1
from study_common import ROOT

RESULTS = ROOT / "experiments" / "results"
BASELINES = ("dqn", "trpo", "actor_critic", "reinforce")  # each method's row, as the paper's appendix reads
CURVES = ("tuned", "faithful", "ddpg_faithful")  # MADDPG / DDPG retrained here for Fig. 4's curves (their rows: the JSON)
READINGS = ("actor_critic_b40", "reinforce_b40", "trpo_b2")  # the other reading of "batch": transitions
PAPER_ROWS = {"maddpg": ("MADDPG", 84.0, 0.133), "ddpg": ("DDPG", 32.0, 0.456), "dqn": ("DQN", 24.8, 0.754),
              "actor_critic": ("Actor-Critic", 17.2, 2.071), "trpo": ("TRPO", 20.6, 1.573),
              "reinforce": ("REINFORCE", 13.6, 3.333)}
STUDY_ROWS = (("faithful", "maddpg", "faithful"), ("tuned", "maddpg", "`algo=tuned`"),
              ("ddpg_faithful", "ddpg", "faithful"), ("ddpg_tuned", "ddpg", "`algo=tuned`"))


def _cell(block, key, digits=1):
    b = block[key]
    return f"{b['mean']:.{digits}f} [{b['ci95'][0]:.{digits}f}, {b['ci95'][1]:.{digits}f}]"


def report(runs: pathlib.Path, command: str) -> int:
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    study = json.loads((ROOT / "experiments" / "results" / "table1_study.json").read_text())
    rows = []
    for lever, algo, config in STUDY_ROWS:
        rows.append({"row": lever, "algo": algo, "config": config, "source": "table1_study.json",
                     "summary": study["levers"][lever]})
    for name in BASELINES:
        if t1.is_done(runs, name):
            rows.append({"row": name, "algo": name, "config": "faithful protocol", "source": str(runs / name),
                         "summary": t1.lever_summary(runs, name)})
    lines = ["# Table 1: cooperative communication, every method", "",
             f"`{command}` at {commit[:7]}. 10 training seeds per row, 25,000 episodes, 1000 evaluation episodes per "
             "seed. Reach: the listener ends within 0.115 of the goal. Cells: mean [95% bootstrap interval] over "
             "seeds; every seed in the JSON. MADDPG and DDPG rows come from `table1_study.json` (their own commits).", "",
             "| method | configuration | reach % (stoch.) | reach % (det.) | final d | final d^2 | paper reach % | "
             "paper avg. distance | reach per seed (stoch.) |", "|---|---|---:|---:|---:|---:|---:|---:|---|"]
    for r in rows:
        st, de = r["summary"]["stochastic"], r["summary"]["deterministic"]
        label, reach, dist = PAPER_ROWS[r["algo"]]
        seeds = " ".join(f"{v:.0f}" for v in st["target_reach_pct"]["per_seed"])
        lines.append(f"| {label} | {r['config']} | {_cell(st, 'target_reach_pct')} | {_cell(de, 'target_reach_pct')} | "
                     f"{_cell(st, 'avg_dist', 3)} | {_cell(st, 'avg_dist_sq', 3)} | {reach} | {dist} | {seeds} |")
    maddpg = {r["config"]: r["summary"]["stochastic"]["target_reach_pct"] for r in rows if r["algo"] == "maddpg"}
    verdicts = []
    lines += ["", "## The baselines fail where MADDPG succeeds", "",
              "| baseline | its reach interval | below faithful MADDPG's? | below the preset's? |", "|---|---|---|---|"]
    for r in rows:
        if r["algo"] in ("maddpg",):
            continue
        ci = r["summary"]["stochastic"]["target_reach_pct"]["ci95"]
        below = {k: ci[1] < v["ci95"][0] for k, v in maddpg.items()}
        verdicts.append({"row": r["row"], "ci95": ci, "below_maddpg": below})
        lines.append(f"| {PAPER_ROWS[r['algo']][0]} ({r['config']}) | [{ci[0]:.1f}, {ci[1]:.1f}] | "
                     f"{'yes' if below['faithful'] else 'no'} | {'yes' if below['`algo=tuned`'] else 'no'} |")
    lines += ["", "Faithful MADDPG does not learn the task here (Table 1 study), so against it the comparison says "
              "nothing; against the Table 1 preset it is the paper's claim. Not built yet: Actor-Critic, TRPO, "
              "REINFORCE.", ""]
    out = {"command": command, "commit": commit, "rows": rows, "verdicts": verdicts,
           "paper": {k: {"target_reach_pct": v[1], "avg_dist": v[2]} for k, v in PAPER_ROWS.items()}}
    (RESULTS / "table1_baselines.json").write_text(json.dumps(out, indent=2))
    (RESULTS / "table1_baselines.md").write_text("\n".join(lines) + "\n")
    print(f"wrote {RESULTS}/table1_baselines.{{json,md}}")
    return 0


def main(argv=None) -> int:
    global RESULTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("all", "report"))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "table1_study"))
    parser.add_argument("--results", default=str(RESULTS))
    args = parser.parse_args(argv)
    RESULTS = pathlib.Path(args.results)
    runs = pathlib.Path(args.runs)
    if args.command == "all":
        for name in BASELINES + CURVES + READINGS:
            t1.run_lever(runs, name)
    command = "python experiments/table1_baselines.py " + " ".join(argv if argv is not None else sys.argv[1:])
    return report(runs, command)


if __name__ == "__main__":
    sys.exit(main())
