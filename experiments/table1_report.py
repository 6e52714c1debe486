"""The Table 1 study's report (`python -m experiments.table1_study report`, and the end of its `all`):
table1_study.{json,md} and the figures table1_{curves,reach_threshold,success}.png under `table1_study.RESULTS`
(experiments/results/, read at each call), from every finished lever's run directory, else its summary in the
committed table1_study.json. The levers, the protocol and the reading of one lever's records (`lever_summary`,
`learning_curve`) are in experiments/table1_study.py.
"""

from __future__ import annotations

import json
import pathlib

import numpy as np

from experiments import table1_study as t1
from experiments.figures import pyplot
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic, write_text_atomic

TABLE1_ROWS = ("faithful", "ddpg_faithful", "tuned", "ddpg_tuned")


def style(name, names) -> dict:
    """Line style of a lever in the figures: the four Table 1 rows bold, the others thin, 20 colours."""
    import matplotlib

    colour = matplotlib.colormaps["tab20"](names.index(name) % 20)
    if name in TABLE1_ROWS:
        return {"color": colour, "lw": 2.5, "ls": "--" if name.startswith("ddpg") else "-"}
    return {"color": colour, "lw": 0.9, "ls": ":" if names.index(name) >= 20 else "-"}


def fmt(block, key, scale=1.0, digits=1):
    """A cell: mean [95% interval], scaled."""
    b = block[key]
    lo, hi = b["ci95"]
    return f"{b['mean'] * scale:.{digits}f} [{lo * scale:.{digits}f}, {hi * scale:.{digits}f}]"


def report(runs: pathlib.Path, command: str) -> None:
    """table1_study.{json,md} and the figures from every finished lever (its run directory, else its committed
    summary)."""
    plt = pyplot()
    old = t1.committed()
    done = [n for n in t1.LEVERS if t1.is_done(runs, n) or n in old]
    if not done:
        print(f"no finished lever under {runs}: the results stay as they are")
        return
    summaries = {n: t1.lever_summary(runs, n) for n in done}
    t1.RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": command,
        "protocol": {
            "scenario": "simple_speaker_listener",
            "episodes": t1.EPISODES,
            "training_seeds": list(range(t1.SEEDS)),
            "eval_episodes": t1.EVAL_EPISODES,
            "eval_seed": t1.EVAL_SEED,
            "reach_radius": 0.115,
        },
        "paper": t1.PAPER,
        "levers": summaries,
    }
    write_json_atomic(t1.RESULTS / "table1_study.json", payload)

    lines = [
        "# Table 1 study: cooperative communication (simple_speaker_listener)",
        "",
        f"Command: `{command}`. 10 training seeds (0..9) per row, vmapped in one program, 25,000 episodes; "
        f"{t1.EVAL_EPISODES} evaluation episodes per seed (evaluation seed {t1.EVAL_SEED}). Values are the mean over "
        "seeds with a 95% bootstrap interval; every seed's value is in `table1_study.json`. Reach = the listener "
        "ends within 0.115 (the touching radius) of the goal; d = final listener-goal distance; success = the "
        "share of seeds whose deterministic listener reaches the goal in more than half of the episodes.",
        "",
        "Paper (Table 1): MADDPG 84.0% reach, average distance 0.133; DDPG 32.0%, 0.456.",
        "",
        "Columns: reach with stochastic (Gumbel-softmax, the headline), deterministic (argmax) and softmax "
        "(openai's `mode()`) actions; the rest from stochastic evaluation.",
        "",
        "| lever | reach % (stoch.) | reach % (det.) | reach % (softmax) | reach@0.3 % | final d^2 | final d | "
        "ep. mean d^2 | final speed | goal nearest % | success % | reach per seed (stoch.) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|",
    ]
    for n, s in summaries.items():
        st, de = s["stochastic"], s["deterministic"]
        per_seed = " ".join(f"{v:.0f}" for v in st["target_reach_pct"]["per_seed"])
        lines.append(
            f"| `{n}` | {fmt(st, 'target_reach_pct')} | {fmt(de, 'target_reach_pct')} | "
            f"{s['softmax']['target_reach_pct']['mean']:.1f} | {st['reach_pct@0.3']['mean']:.1f} | "
            f"{fmt(st, 'avg_dist_sq', digits=3)} | "
            f"{st['avg_dist']['mean']:.3f} | {st['episode_dist_sq']['mean']:.3f} | "
            f"{st['final_speed']['mean']:.2f} | {st['goal_nearest_pct']['mean']:.1f} | "
            f"{s['success_rate_pct']:.0f} | {per_seed} |"
        )
    table1 = [
        (n, a)
        for n, a in (
            ("faithful", "MADDPG"),
            ("ddpg_faithful", "DDPG"),
            ("tuned", "MADDPG"),
            ("ddpg_tuned", "DDPG"),
            ("dqn", "DQN"),
        )
        if n in summaries
    ]
    if table1:
        lines += [
            "",
            "## Table 1 beside the paper",
            "",
            "| row | algorithm | target reach % (stoch.) | reach % (det.) | final d^2 | final d | "
            "paper reach % | paper avg. distance |",
            "|---|---|---:|---:|---:|---:|---:|---:|",
        ]
        for n, algo in table1:
            st, de = summaries[n]["stochastic"], summaries[n]["deterministic"]
            paper = t1.PAPER[algo.lower()]
            lines.append(
                f"| `{n}` | {algo} | {fmt(st, 'target_reach_pct')} | {fmt(de, 'target_reach_pct')} | "
                f"{fmt(st, 'avg_dist_sq', digits=3)} | {fmt(st, 'avg_dist', digits=3)} | "
                f"{paper['target_reach_pct']} | {paper['avg_dist']} |"
            )
    peer_path = t1.RESULTS / "peer_agilerl.json"
    if peer_path.exists():
        peer = json.loads(peer_path.read_text())
        ours = [n for n in ("faithful", "tuned") if n in summaries]
        lines += [
            "",
            "## Peer: AgileRL MADDPG (PyTorch) on mpe2 simple_speaker_listener_v4, side by side",
            "",
            f"`{peer['command'].split('/')[-1]}` (AgileRL's documented MADDPG config; details in "
            "`peer_agilerl.md`). Same metric: final-step listener-goal distance under 0.115, 1000 episodes "
            "per seed. Wall time: the peer trains one seed at a time; ours trains 10 seeds in one program "
            "(training-iteration time, from the logged throughput), both on this 2-core machine while other "
            "jobs ran.",
            "",
            "| trainer | seeds | reach % (stoch.) per seed | mean | training wall time |",
            "|---|---:|---|---:|---|",
        ]
        ps = peer["per_seed"]
        reach = [ps[k]["eval"]["stochastic"]["reach_pct"] for k in sorted(ps, key=int)]
        walls = [ps[k]["train"]["train_s"] for k in sorted(ps, key=int)]
        lines.append(
            f"| AgileRL 2.58 MADDPG | {len(reach)} | {' '.join(f'{v:.1f}' for v in reach)} | "
            f"{np.mean(reach):.1f} | {np.mean(walls):.0f} s per seed |"
        )
        for n in ours:
            st = summaries[n]["stochastic"]["target_reach_pct"]
            lines.append(
                f"| jaxmarl_pe `{n}` | {t1.SEEDS} | {' '.join(f'{v:.1f}' for v in st['per_seed'])} | "
                f"{st['mean']:.1f} | {summaries[n]['train_loop_s']:.0f} s for all {t1.SEEDS} seeds |"
            )
    lines += ["", "Levers:", ""] + [
        f"- `{n}`: {t1.LEVERS[n][1]}. Overrides: `{' '.join(t1.LEVERS[n][0]) or '(none)'}`." for n in summaries
    ]
    write_text_atomic(t1.RESULTS / "table1_study.md", "\n".join(lines) + "\n")

    if all(t1.is_done(runs, n) for n in summaries):  # the learning curves need every lever's logs
        curves_figure(runs, summaries, plt)
    fig, ax = plt.subplots(figsize=(7, 4.5))
    for n, s in summaries.items():
        keys = sorted((k for k in s["stochastic"] if k.startswith("reach_pct@")), key=lambda k: float(k.split("@")[1]))
        ax.plot(
            [float(k.split("@")[1]) for k in keys],
            [s["stochastic"][k]["mean"] for k in keys],
            label=n,
            **style(n, list(summaries)),
        )
    ax.axvline(0.115, color="k", lw=0.5, ls=":")
    ax.set_xlabel("reach threshold r"), ax.set_ylabel("% episodes ending within r of the goal (stochastic)")
    (
        ax.legend(fontsize=6, ncol=2),
        fig.tight_layout(),
        savefig_atomic(fig, t1.RESULTS / "table1_reach_threshold.png", dpi=120),
    )
    plt.close(fig)
    fig, ax = plt.subplots(figsize=(7, 4))
    names = list(summaries)
    ax.bar(range(len(names)), [summaries[n]["success_rate_pct"] for n in names])
    ax.set_xticks(range(len(names)), names, rotation=70, fontsize=6)
    ax.set_ylabel("policy learning success rate % (of 10 seeds)"), fig.tight_layout()
    savefig_atomic(fig, t1.RESULTS / "table1_success.png", dpi=120)
    plt.close(fig)
    print(f"wrote {t1.RESULTS}/table1_study.{{json,md}} and figures ({len(summaries)} levers)")


def curves_figure(runs: pathlib.Path, summaries: dict, plt) -> None:
    """table1_curves.png (Fig. 4's kind): each lever's listener distance and return over training, from its logs."""
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.5))
    for n in summaries:
        ep, dist, reward = t1.learning_curve(runs, n)
        cfg_env = summaries[n]["config"]["env"]
        shared = cfg_env.get("shared_reward") is not False and summaries[n]["config"]["variant"] == "paper"
        linear = cfg_env.get("distance_reward") == "linear"
        for ax, y in ((axes[0], dist), (axes[1], None if linear else reward / (2 if shared else 1))):
            if y is None:
                continue
            (line,) = ax.plot(ep, y.mean(0), label=n, **style(n, list(summaries)))
            ax.fill_between(ep, y.mean(0) - y.std(0), y.mean(0) + y.std(0), alpha=0.08, color=line.get_color())
    axes[0].set_ylabel("listener-goal distance, mean over training steps")
    axes[1].set_ylabel("episode return, unshared units (-sum d^2)")
    for ax in axes:
        ax.set_xlabel("episode")
    axes[1].axhline(-25 * 4 / 9, color="k", lw=0.5, ls=":")  # a listener parked at the landmarks' centroid
    axes[0].legend(fontsize=6, ncol=2), fig.tight_layout()
    savefig_atomic(fig, t1.RESULTS / "table1_curves.png", dpi=120)
    plt.close(fig)
