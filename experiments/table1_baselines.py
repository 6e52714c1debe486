"""Table 1 complete and Fig. 4 (issue 10): the paper's decentralised baselines on cooperative communication, beside
MADDPG and DDPG, in the Table 1 study's protocol (10 vmapped seeds, 25,000 episodes, 1000 evaluation episodes per
seed, evaluation seed 12345).

    python -m experiments.table1_baselines all       # train + evaluate what is missing, then report
    python -m experiments.table1_baselines report    # the table and Fig. 4 from what has finished

Rows trained here are levers of `experiments.table1_study` (same runs directory, protocol and metrics):
* `dqn` (independent DQN), `actor_critic`, `trpo` (first-order, adaptive KL penalty) and `reinforce`, each with its
  preset conf/algo/<name>.yaml. The appendix's batch is read as whole episodes: 1024 per update for Actor-Critic and
  REINFORCE (their runs take 24,576 episodes, the whole batches within 25,000: 24 updates), 50 for TRPO (500).
* The other reading of "batch", transitions (the MADDPG code's 1024-transition minibatch): `actor_critic_b40` and
  `reinforce_b40` (40 episodes = 1,000 transitions, 625 updates) and `trpo_b2` (2 episodes = 50 transitions).
* Why Actor-Critic fails, an ablation (AC_ABLATION, trained by `all` too): lr 1e-3 at batch 1024 and at batch 40,
  and normalised advantages with an entropy bonus 0.01 at batch 1024, beside the two batch readings, with the
  listener's entropy and KL per update from the logs (each logged row averages its iteration's updates).
* MADDPG and DDPG rows (faithful and the Table 1 preset) are read from the committed
  experiments/results/table1_study.json, which names the commit and command that produced them; `faithful`, `tuned`
  and `ddpg_faithful` are retrained here for Fig. 4's curves, and the report says whether the retrained runs give
  the committed numbers.
Target reach: the listener ends within 0.115 of the goal. Stochastic actions: each method's exploration policy
(DQN epsilon-greedy at its final 0.05, the on-policy methods a categorical sample); deterministic: the argmax.
The paper's claim checked: the baselines fail where MADDPG succeeds, i.e. each baseline's reach interval lies below
MADDPG's. The Table 1 preset (`algo=tuned`) is MADDPG's and does not apply to the other learners.
Output: experiments/results/table1_baselines.{json,md} and table1_fig4.png. A row, retrained lever or ablation run
whose run directory is gone (runs/ is not kept) is read from the committed table1_baselines.json; Fig. 4 needs the
logs, so it is redrawn only when every run it plots has its run directory.
"""

from __future__ import annotations

import argparse
import json
import pathlib

from experiments import runner
from experiments import table1_study as t1
from experiments.figures import pyplot
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic, write_text_atomic
from jaxmarl_pe.stats import bootstrap_ci

RESULTS = runner.RESULTS
BASELINES = ("dqn", "trpo", "actor_critic", "reinforce")  # each method's row, as the paper's appendix reads
# MADDPG / DDPG retrained here for Fig. 4's curves (their rows: the JSON)
CURVES = ("tuned", "faithful", "ddpg_faithful")
READINGS = ("actor_critic_b40", "reinforce_b40", "trpo_b2")  # the other reading of "batch": transitions
AC_ABLATION = (
    "actor_critic",
    "actor_critic_lr1e-3",
    "actor_critic_norm_ent",
    "actor_critic_b40",
    "actor_critic_b40_lr1e-3",
)  # why Actor-Critic fails: its step size and its entropy
PAPER_ROWS = {
    "maddpg": ("MADDPG", 84.0, 0.133),
    "ddpg": ("DDPG", 32.0, 0.456),
    "dqn": ("DQN", 24.8, 0.754),
    "actor_critic": ("Actor-Critic", 17.2, 2.071),
    "trpo": ("TRPO", 20.6, 1.573),
    "reinforce": ("REINFORCE", 13.6, 3.333),
}
STUDY_ROWS = (
    ("faithful", "maddpg", "faithful"),
    ("tuned", "maddpg", "`algo=tuned`"),
    ("ddpg_faithful", "ddpg", "faithful"),
    ("ddpg_tuned", "ddpg", "`algo=tuned`"),
)


def committed() -> dict:
    """The committed RESULTS/table1_baselines.json ({} without one): what the report keeps of the runs whose run
    directories are gone."""
    path = RESULTS / "table1_baselines.json"
    return json.loads(path.read_text()) if path.exists() else {}


def _cell(block, key, digits=1):
    b = block[key]
    return f"{b['mean']:.{digits}f} [{b['ci95'][0]:.{digits}f}, {b['ci95'][1]:.{digits}f}]"


READING_LABELS = {
    "actor_critic_b40": "batch 40 episodes (~1024 transitions)",
    "reinforce_b40": "batch 40 episodes (~1024 transitions)",
    "trpo_b2": "batch 2 episodes (50 transitions)",
}


def _rows(runs: pathlib.Path, study: dict) -> list[dict]:
    rows = [
        {"row": lever, "algo": algo, "config": config, "source": "table1_study.json", "summary": study["levers"][lever]}
        for lever, algo, config in STUDY_ROWS
    ]
    old = {r["row"]: r for r in committed().get("rows", [])}
    for name in BASELINES + READINGS:
        if not t1.is_done(runs, name) and name in old:
            rows.append(old[name])
        elif t1.is_done(runs, name):
            algo = name.split("_b")[0] if name in READINGS else name
            config = READING_LABELS.get(name, "faithful protocol")
            rows.append(
                {
                    "row": name,
                    "algo": algo,
                    "config": config,
                    "source": str(runs / name),
                    "summary": t1.lever_summary(runs, name),
                }
            )
    return rows


def _retrained(runs: pathlib.Path, study: dict) -> list[dict]:
    """The MADDPG / DDPG rows retrained here for the curves, against the committed ones (per-seed reach)."""
    out, old = [], {r["row"]: r for r in committed().get("retrained", [])}
    for name in CURVES:
        if not t1.is_done(runs, name) and name in old:
            out.append(old[name])
        elif t1.is_done(runs, name):
            now = t1.lever_summary(runs, name)["stochastic"]["target_reach_pct"]
            then = study["levers"][name]["stochastic"]["target_reach_pct"]
            out.append(
                {
                    "row": name,
                    "now": now["per_seed"],
                    "committed": then["per_seed"],
                    "identical": now["per_seed"] == then["per_seed"],
                    "now_mean": now["mean"],
                    "now_ci95": now["ci95"],
                    "committed_mean": then["mean"],
                    "committed_ci95": then["ci95"],
                    "committed_commit": study["levers"][name]["provenance"]["commit"],
                }
            )
    return out


def _ac_ablation(runs: pathlib.Path) -> list[dict]:
    """Per finished AC_ABLATION run: reach and final d^2 (per seed), the listener's entropy and KL from its logs.

    A logged row is one iteration of 1000 episodes (1024 at batch 1024): one update at batch 1024, 25 at batch 40,
    whose metrics the log averages. Runaway seeds: evaluated final d^2 above 4/3, a listener standing still's.
    """
    import numpy as np

    from jaxmarl_pe.logger import read_metrics

    out, old = [], {r["row"]: r for r in committed().get("actor_critic_ablation", [])}
    for name in AC_ABLATION:
        if not t1.is_done(runs, name):
            out += [old[name]] if name in old else []
            continue
        summary, logs = t1.lever_summary(runs, name), read_metrics(t1.lever_dir(runs, name))
        series = {
            k: np.asarray([[r[f"{k}/listener_0"] for r in logs[s]] for s in sorted(logs)])
            for k in ("train/entropy", "train/kl", "episode/reward")
        }
        late = slice(3 * series["train/kl"].shape[1] // 4, None)
        d2 = summary["stochastic"]["avg_dist_sq"]
        out.append(
            {
                "row": name,
                "description": t1.LEVERS[name][1],
                "target_reach_pct": summary["stochastic"]["target_reach_pct"],
                "avg_dist_sq": d2,
                "reach": _cell(summary["stochastic"], "target_reach_pct"),
                "d2": _cell(summary["stochastic"], "avg_dist_sq", 3),
                "entropy_first_row": float(series["train/entropy"][:, 0].mean()),
                "entropy_late": float(series["train/entropy"][:, late].mean()),
                "kl_late": float(series["train/kl"][:, late].mean()),
                "kl_max": float(series["train/kl"].max()),
                "kl_max_per_seed": series["train/kl"].max(axis=1).tolist(),
                "final_return_per_seed": series["episode/reward"][:, -1].tolist(),
                "runaway_seeds": int(sum(v > 4 / 3 for v in d2["per_seed"])),
            }
        )
    return out


def fig4(runs: pathlib.Path, path: pathlib.Path, shown: list) -> list[str]:
    """Fig. 4: every method's training curves (mean over seeds, 95% bootstrap band), from the runs' logs; drawn only
    when every run of `shown` (the runs with a result) has its logs, else the figure stays. Returns the runs plotted."""
    import matplotlib
    import numpy as np

    plt = pyplot()
    names = [n for n in CURVES + BASELINES + READINGS if (runs / n / "metrics").is_dir()]
    if [n for n in CURVES + BASELINES + READINGS if n in shown] != names:
        return [n for n in CURVES + BASELINES + READINGS if n in shown]
    labels = {
        "tuned": "MADDPG (algo=tuned)",
        "faithful": "MADDPG (faithful)",
        "ddpg_faithful": "DDPG (faithful)",
        "dqn": "DQN",
        "actor_critic": "Actor-Critic",
        "trpo": "TRPO",
        "reinforce": "REINFORCE",
    }
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for i, n in enumerate(names):
        episodes, dist, reward = t1.learning_curve(runs, n)
        style = {"color": matplotlib.colormaps["tab10"](i % 10), "ls": ":" if n in READINGS else "-"}
        label = labels[n] if n in labels else f"{labels[n.split('_b')[0]]}, {READING_LABELS[n]}"
        for ax, values in zip(axes, (reward, dist)):
            band = np.asarray([bootstrap_ci(values[:, t]) for t in range(values.shape[1])])
            ax.plot(episodes, values.mean(0), label=label, **style)
            ax.fill_between(episodes, band[:, 0], band[:, 1], color=style["color"], alpha=0.15)
    axes[0].set_ylabel("listener's episode return (training, mean of 10 seeds)")
    axes[1].set_ylabel("listener-goal distance, mean over training steps")
    for ax in axes:
        ax.set_xlabel("episode")
    axes[0].legend(fontsize=7), fig.tight_layout(), savefig_atomic(fig, path, dpi=120)
    plt.close(fig)
    return names


def report(runs: pathlib.Path, command: str) -> int:
    """table1_baselines.{json,md} and Fig. 4 from the finished runs and the committed table1_study.json."""
    commit = runner.git_head()
    study = json.loads((RESULTS / "table1_study.json").read_text())
    rows = _rows(runs, study)
    lines = [
        "# Table 1: cooperative communication, every method",
        "",
        f"`{command}` at {commit[:7]}. 10 training seeds per row, 25,000 episodes (24,576 for a batch of 1024 "
        "episodes), 1000 evaluation episodes per seed. Reach: the listener ends within 0.115 of the goal. Cells: "
        "mean [95% bootstrap interval] over seeds; every seed in the JSON. MADDPG and DDPG rows come from "
        "`table1_study.json` (their own commits). Success: the share of seeds whose argmax listener reaches the "
        "goal in more than half of the episodes (the study's definition). Updates: per agent, over the run.",
        "",
        "| method | configuration | reach % (stoch.) | reach % (det.) | final d | final d^2 | paper reach % | "
        "paper avg. distance | success (seeds) | updates | train s | reach per seed (stoch.) |",
        "|---|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for r in rows:
        st, de = r["summary"]["stochastic"], r["summary"]["deterministic"]
        label, reach, dist = PAPER_ROWS[r["algo"]]
        seeds = " ".join(f"{v:.0f}" for v in st["target_reach_pct"]["per_seed"])
        cfg = r["summary"]["config"]
        batch = cfg["learner"].get("batch_episodes")
        updates = cfg["episodes"] // batch if batch else "every 100 transitions"
        lines.append(
            f"| {label} | {r['config']} | {_cell(st, 'target_reach_pct')} | {_cell(de, 'target_reach_pct')} | "
            f"{_cell(st, 'avg_dist', 3)} | {_cell(st, 'avg_dist_sq', 3)} | {reach} | {dist} | "
            f"{r['summary']['success_rate_pct']:.0f}% | {updates} | "
            f"{r['summary'].get('train_loop_s', 0):.0f} | {seeds} |"
        )
    maddpg = {r["config"]: r["summary"]["stochastic"]["target_reach_pct"] for r in rows if r["algo"] == "maddpg"}
    verdicts = []
    lines += [
        "",
        "## The baselines fail where MADDPG succeeds",
        "",
        "| baseline | its reach interval | below faithful MADDPG's? | below the preset's? |",
        "|---|---|---|---|",
    ]
    for r in rows:
        if r["algo"] == "maddpg":
            continue
        ci = r["summary"]["stochastic"]["target_reach_pct"]["ci95"]
        below = {k: ci[1] < v["ci95"][0] for k, v in maddpg.items()}
        verdicts.append({"row": r["row"], "ci95": ci, "below_maddpg": below})
        lines.append(
            f"| {PAPER_ROWS[r['algo']][0]} ({r['config']}) | [{ci[0]:.1f}, {ci[1]:.1f}] | "
            f"{'yes' if below['faithful'] else 'no'} | {'yes' if below['`algo=tuned`'] else 'no'} |"
        )
    built = {r["algo"] for r in rows}
    missing = [PAPER_ROWS[a][0] for a in ("dqn", "actor_critic", "trpo", "reinforce") if a not in built]
    lines += [
        "",
        "Faithful MADDPG does not learn the task here (Table 1 study), so against it the comparison says "
        "nothing; against the Table 1 preset it is the paper's claim."
        + (f" Not run yet: {', '.join(missing)}." if missing else ""),
        "",
    ]
    retrained = _retrained(runs, study)
    old = committed()
    at = (
        commit if any(t1.is_done(runs, x["row"]) for x in retrained) else old.get("retrained_commit", old.get("commit"))
    )
    if retrained:
        lines += [
            "## MADDPG / DDPG retrained for the curves",
            "",
            f"The rows above are the committed study's; these are the same levers retrained at {at[:7]} for "
            "Fig. 4. Same config and seeds; per-seed values are bit-identical only when nothing in between "
            "changed the arithmetic.",
            "",
            "| row | retrained reach % (stoch.) | committed reach % | committed at | per-seed values identical? |",
            "|---|---:|---:|---|---|",
        ]
        lines += [
            f"| `{x['row']}` | {x['now_mean']:.1f} [{x['now_ci95'][0]:.1f}, {x['now_ci95'][1]:.1f}] | "
            f"{x['committed_mean']:.1f} [{x['committed_ci95'][0]:.1f}, {x['committed_ci95'][1]:.1f}] | "
            f"{x['committed_commit'][:7]} | {'yes' if x['identical'] else 'no'} |"
            for x in retrained
        ] + [""]
    ablation = _ac_ablation(runs)
    if ablation:
        lines += [
            "## Why Actor-Critic fails",
            "",
            "The listener's policy entropy (nats; uniform over 5 moves is 1.61) and the KL from the old to the "
            "new policy of an update, from the training logs, mean over the 10 seeds, beside the reach. A logged "
            "row is one iteration: one update at batch 1024, the mean of 25 updates at batch 40. `first row`: "
            "the first logged iteration (at batch 40, already 25 updates in); `late`: the mean over the last "
            "quarter of the rows; KL max: the largest row of any seed (per seed in the JSON); runaway: seeds "
            "whose evaluated final d^2 exceeds 4/3, a listener standing still's (parked at the landmarks' "
            "centroid it is 4/9).",
            "",
            "| run | reach % (stoch.) | final d^2 | entropy, first row | entropy, late | KL, late | KL max | "
            "runaway seeds |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        lines += [
            f"| `{a['row']}`: {a['description']} | {a['reach']} | {a['d2']} | {a['entropy_first_row']:.2f} | "
            f"{a['entropy_late']:.2f} | {a['kl_late']:.3f} | {a['kl_max']:.3f} | {a['runaway_seeds']} |"
            for a in ablation
        ] + [""]
    shown = [r["row"] for r in rows] + [x["row"] for x in retrained]
    curves = fig4(runs, RESULTS / "table1_fig4.png", shown)
    lines += [
        "## Fig. 4",
        "",
        "![Fig. 4](table1_fig4.png)",
        "",
        f"Training curves of {', '.join(f'`{n}`' for n in curves)} (mean of 10 seeds, 95% bootstrap band), from "
        "the runs' logs: the listener's return per episode and its mean distance to the goal. On-policy curves "
        "have one point per iteration (1024 episodes for a batch of 1024).",
        "",
    ]
    out = {
        "command": command,
        "commit": commit,
        "rows": rows,
        "verdicts": verdicts,
        "retrained": retrained,
        "retrained_commit": at,
        "actor_critic_ablation": ablation,
        "paper": {k: {"target_reach_pct": v[1], "avg_dist": v[2]} for k, v in PAPER_ROWS.items()},
    }
    write_json_atomic(RESULTS / "table1_baselines.json", out)
    write_text_atomic(RESULTS / "table1_baselines.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS}/table1_baselines.{{json,md}} and table1_fig4.png")
    return 0


def main(argv=None) -> int:
    """The command line: all or report."""
    global RESULTS
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("all", "report"))
    parser.add_argument("--runs", default=str(runner.ROOT / "runs" / "table1_study"))
    parser.add_argument("--results", default=str(RESULTS))
    args = parser.parse_args(argv)
    RESULTS = t1.RESULTS = pathlib.Path(args.results)
    runs = pathlib.Path(args.runs)
    if args.command == "all":
        for name in dict.fromkeys(BASELINES + CURVES + READINGS + AC_ABLATION):
            t1.run_lever(runs, name)
    command = runner.command_line("table1_baselines", argv)
    return report(runs, command)


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
