"""The appendix study's figures: Fig. 3 (left), the 0-1 normalised MADDPG v DDPG bars of the faithful runs, and
the training curves of every finished run, preset and lever rows beside the faithful ones."""

from __future__ import annotations

import numpy as np

from experiments import appendix_runs as spec
from experiments.appendix_claims import fig3_scores
from experiments.appendix_runs import CURVES, RUNS, is_done, ordered
from experiments.figures import normalised_bars
from experiments.runner import write_record
from jaxmarl_pe.atomic import savefig_atomic, write_text_atomic


def algo_name(a):
    """MADDPG, DDPG, or - for no adversary."""
    return {"maddpg": "MADDPG", "ddpg": "DDPG", None: "-"}[a]


def curve(runs, name, key, scale):
    """(episodes [T], per-seed training curve [S, T]) of one logged metric, from the run's record.

    The logs hold per-step means over each 1000-episode iteration of the stochastic training policies.
    """
    c = spec.record(runs, name)["curves"]
    return np.asarray(c["episodes"]), scale * np.asarray(c[key])


def fig3(faithful: dict, plt) -> None:
    """appendix_fig3_left.{png,json,md}: the 0-1 normalised agent-vs-adversary score bars of every finished
    environment (`fig3_scores`; faithful: {table: the finished faithful cells}, every table's whatever the report's
    tables), with the paper's normalised value as a black mark on each bar."""
    envs = fig3_scores(faithful)
    if not envs:
        return
    fig, ax = plt.subplots(figsize=(8, 4))
    normalised_bars(
        ax,
        [(e["label"], e["ours_norm"], e["paper_norm"]) for e in envs],
        [f"{algo_name(a)} vs {algo_name(b)}" for a, b in envs[0]["pairs"]],
    )
    ax.legend(fontsize=7)
    fig.tight_layout(), savefig_atomic(fig, spec.RESULTS / "appendix_fig3_left.png", dpi=120)
    plt.close(fig)
    note = (
        "min-max over the four pairings of each environment, higher better for the paper's agent; ours from "
        "the faithful runs' stochastic evaluation means, the paper's from its tables"
    )
    claim = "MADDPG outperforms DDPG when directly pitted against it (MADDPG v DDPG above DDPG v MADDPG)"
    write_record(
        spec.RESULTS / "appendix_fig3_left.json",
        {"normalisation": note, "claim": claim, "environments": envs},
        indent=2,
    )
    lines = [
        "# Fig. 3 (left): MADDPG against DDPG, 0-1 normalised scores",
        "",
        f"Normalisation: {note}. The caption's claim, per environment: {claim}.",
        "",
        "| environment | metric | ours: M v M / M v D / D v M / D v D | paper | normalised, ours | normalised, "
        "paper | claim reproduced |",
        "|---|---|---|---|---|---|---|",
    ]
    for e in envs:
        lines.append(
            f"| {e['label']} | `{e['metric']}` | "
            + " / ".join(f"{v:.3g}" for v in e["ours"])
            + " | "
            + " / ".join(f"{v:g}" for v in e["paper"])
            + " | "
            + " / ".join(f"{v:.2f}" for v in e["ours_norm"])
            + " | "
            + " / ".join(f"{v:.2f}" for v in e["paper_norm"])
            + " | "
            + ("yes" if e["maddpg_beats_ddpg"] else "no")
            + " |"
        )
    write_text_atomic(spec.RESULTS / "appendix_fig3_left.md", "\n".join(lines) + "\n")


def curves(runs, tables, plt) -> None:
    """Training curves of every finished run, one panel per table setting: mean over seeds (± sd shaded for the
    first metric), the other side's metric dotted where CURVES gives one."""
    panels = sorted({(RUNS[n].table, RUNS[n].setting) for n in RUNS if RUNS[n].table in tables and is_done(runs, n)})
    if not panels:
        return
    fig, axes = plt.subplots(1, len(panels), figsize=(4 * len(panels), 3.6), squeeze=False)
    for ax, (t, s) in zip(axes[0], panels):
        for n in ordered(RUNS):
            r = RUNS[n]
            if (r.table, r.setting) != (t, s) or not is_done(runs, n):
                continue
            label = (
                algo_name(r.agent)
                + (f" v {algo_name(r.adversary)}" if r.adversary else "")
                + ("" if r.preset == "faithful" else f" ({r.preset})")
            )
            colour = None
            for i, (key, scale, _) in enumerate(CURVES[t]):
                ep, y = curve(runs, n, key, scale)
                (line,) = ax.plot(
                    ep,
                    y.mean(0),
                    label=label if i == 0 else None,
                    color=colour,
                    ls=(":" if i else "-") if r.preset == "faithful" else ("-." if i else "--"),
                )
                colour = line.get_color()
                if i == 0:
                    ax.fill_between(ep, y.mean(0) - y.std(0), y.mean(0) + y.std(0), alpha=0.1, color=colour)
        ax.set_title(f"Table {t} {s}", fontsize=9), ax.set_xlabel("episode")
        ax.set_ylabel("; ".join(c[2] for c in CURVES[t]), fontsize=7)
        ax.legend(fontsize=6)
    fig.tight_layout(), savefig_atomic(fig, spec.RESULTS / "appendix_curves.png", dpi=110)
    plt.close(fig)
