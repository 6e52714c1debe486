"""The report of Table 6 and Fig. 3 (right), policy ensembles against single policies (`python -m
experiments.ensembles report`, and the end of its `all`): <results>/<stem>.{json,md,png} and <stem>_curves.png from
the durable records of the settings that have finished. experiments/ensembles.py gives it the budget, the records
and the replay sizes; the settings, the paper's cells and the claims are in experiments/ensembles_settings.py.
"""

from __future__ import annotations

import pathlib

import numpy as np

from experiments import runner
from experiments.ensembles_settings import FIG3_ORDER, SETTINGS, _cells, claims, fig3_scores, sub_policies, tally
from experiments.figures import normalised_bars, pyplot
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic, write_text_atomic


def report(
    command: str,
    *,
    results: pathlib.Path,
    stem: str,
    num_seeds: int,
    episodes: int,
    eval_episodes: int,
    eval_seed: int,
    records: dict,
    memory: dict,
) -> int:
    """Write results/<stem>.{json,md,png} (and <stem>_curves.png) at a budget of `episodes` x `num_seeds` (each pairing
    over `eval_episodes` episodes per seed, evaluation seed `eval_seed`) from `records`: {setting: its durable
    record, or None where it has not finished}, every setting of SETTINGS; `memory`: {setting: replay bytes per
    seed, `ensembles.replay_memory`'s}. Creates `results` where it is missing. Returns 0."""
    results.mkdir(parents=True, exist_ok=True)
    plt = pyplot()
    commit = runner.git_head()
    out = {
        "command": command,
        "commit": commit,
        "seeds": num_seeds,
        "episodes": episodes,
        "eval_episodes": eval_episodes,
        "eval_seed": eval_seed,
        "settings": {},
    }
    lines = [
        "# Table 6 and Fig. 3 (right): policy ensembles against single policies",
        "",
        f"`{command}` at {commit[:7]}. MADDPG v MADDPG, faithful configuration, {num_seeds} training seeds per run, "
        f"{episodes:,} episodes, each pairing over {eval_episodes} episodes per seed (stochastic actions). "
        "S = single policy, E = ensemble (K sub-policies, one drawn per episode and shared by the team). Cells: "
        "mean [95% bootstrap interval] over seeds, every seed after it, the paper beside. See "
        "experiments/ensembles.py for the settings, metrics and naming.",
        "",
    ]
    for setting, s in SETTINGS.items():
        rec = records[setting]
        cells = _cells(rec)
        if cells is None:
            lines += [f"## {s['label']}", "", "not finished yet", ""]
            continue
        prov = rec["provenance"]
        logged = rec.get("logged_train_s") or {}
        minutes = {k: (logged.get(k) or prov[k]["train_wall_s"]) / 60 for k in ("S", "E")}
        block = {
            "cells": {
                f"{a}.Adv v {g}.AG": {**runner.stat(v), "paper": s["paper"][(a, g)]} for (a, g), v in cells.items()
            },
            "claims": claims(setting, cells),
            "K": s["K"],
            "metric": s["metric"],
            "train_wall_s": {k: p["train_wall_s"] for k, p in prov.items()},
            "logged_train_s": rec.get("logged_train_s"),
            "commands": {k: p["command"] for k, p in prov.items()},
        }
        out["settings"][setting] = block
        lines += [f"## {s['label']} (K = {s['K']}, `{s['metric']}`)", "", "| | S. AG. | E. AG. |", "|---|---|---|"]
        for a in ("S", "E"):
            row = [f"**{a}. Adv.**"]
            for g in ("S", "E"):
                c = block["cells"][f"{a}.Adv v {g}.AG"]
                row.append(
                    f"{c['mean']:.3f} [{c['ci95'][0]:.3f}, {c['ci95'][1]:.3f}] (paper {c['paper']}); seeds "
                    + " ".join(f"{x:.3f}" for x in c["per_seed"])
                )
            lines.append("| " + " | ".join(row) + " |")
        lines += [
            "",
            "| the ensemble as | against | ensemble's advantage (ours) | 95% interval | paper | verdict |",
            "|---|---|---|---|---|---|",
        ]
        for c in block["claims"]:
            lines.append(
                f"| {c['role']} | {c['against']} | {c['advantage_mean']:+.3f} | "
                f"[{c['advantage_ci95'][0]:+.3f}, {c['advantage_ci95'][1]:+.3f}] | "
                f"{c['paper_advantage']:+.3f} | {c['verdict']} |"
            )
        block["sub_policies"] = sub_policies(rec)
        if block["sub_policies"]:
            lines += [
                "",
                "Each sub-policy of the ensemble on its own, against the single-policy opponent (the same "
                "episodes, split by the sub-policy drawn), beside the ensemble and the single policy in its "
                "role:",
                "",
                "| ensemble as | per seed: sub-policies; ensemble; single | seeds whose best sub-policy "
                "beats the single |",
                "|---|---|---|",
            ]
            for r in block["sub_policies"]:
                seeds = "<br>".join(
                    " ".join(f"{x:.3f}" for x in v["sub_policies"]) + f"; {v['ensemble']:.3f}; {v['single']:.3f}"
                    for v in r["per_seed"]
                )
                lines.append(
                    f"| {r['role']} | {seeds} | {r['seeds_best_sub_policy_beats_single']} / {len(r['per_seed'])} |"
                )
        timing = "logged training time" if all(logged.get(k) for k in ("S", "E")) else "training wall time"
        lines += [
            "",
            f"{timing.capitalize()}: S {minutes['S']:.0f} min, E {minutes['E']:.0f} "
            f"min. Commands: `{prov['S']['command']}`; `{prov['E']['command']}`.",
            "",
        ]
        if rec.get("curves"):
            lines += [
                f"Training curves (each team's return, S solid, E dashed, min-max over seeds shaded): "
                f"[{stem}_curves.png]({stem}_curves.png).",
                "",
            ]
        if rec.get("reconstructed_from"):
            lines += [f"Record reconstructed from {rec['reconstructed_from']}.", ""]
    if out["settings"]:
        t = out["claims_tally"] = tally({k: b["claims"] for k, b in out["settings"].items()})
        lines += [
            "## The paper's claim over every finished setting",
            "",
            f'"Ensembles are stronger in both roles": **{t["verdict"]}** over {", ".join(out["settings"])}. '
            + (
                "With 3 seeds the paired interval's bounds are the smallest and largest seed differences (a "
                "resample of one seed three times is 1 in 27, above 2.5%), so 'significant' means that all three "
                "seeds agree."
                if num_seeds == 3
                else ""
            ),
            "",
            "| the ensemble as | comparisons | ensemble's sign | significant for it | significantly against it |",
            "|---|---:|---:|---:|---:|",
        ]
        for role in ("Adv.", "AG.", "all"):
            c = t[role]
            lines.append(
                f"| {role} | {c['comparisons']} | {c['ensemble_sign']} | {c['significant_for']} | "
                f"{c['significant_against']} |"
            )
        lines.append("")
    lines += [
        "## Replay memory per seed",
        "",
        "Each sub-policy keeps its own replay D^(k) (the paper's Sec. 4.3), rather than one replay whose items "
        "are tagged with the sub-policy: a tagged replay would need a per-tag index to sample one sub-policy's "
        "transitions uniformly, while K rings are plain buffers (`buffer.add` with a mask). The E runs here give "
        "each ring ceil(1e6 / K) transitions, so a team's replay is the single policy's size. Both teams hold "
        "ensembles, so every transition is stored once per team, and the E run's replay is about twice the S "
        "run's; with 1e6 per ring it is about 2K times.",
        "",
        "| setting | S: streams x capacity, MiB | E (used here) | E with 1e6 per sub-policy |",
        "|---|---|---|---|",
    ]
    out["replay_memory"] = {}
    for setting in SETTINGS:
        mem = memory[setting]
        out["replay_memory"][setting] = mem
        cell = lambda m: f"{m['streams']} x {m['capacity']:,}: {m['bytes_per_seed'] / 2**20:,.0f}"  # noqa: E731
        lines.append(
            f"| {setting} (K = {mem['K']}) | {cell(mem['S'])} | {cell(mem['E'])} | "
            f"{cell(mem['E, 1e6 per sub-policy'])} |"
        )
    lines.append("")
    write_text_atomic(results / f"{stem}.md", "\n".join(lines) + "\n")
    done = [k for k in SETTINGS if k in out["settings"]]
    if done:  # Fig. 3 (right): 0-1 normalised score of the paper's agent, over the four pairings of each setting
        bars = fig3_scores({k: out["settings"][k] for k in done})
        fig, ax = plt.subplots(figsize=(9.5, 4))
        normalised_bars(
            ax,
            [(k, bars[k]["ours_norm"], bars[k]["paper_norm"]) for k in done],
            [f"{g}. AG v {a}. Adv" for a, g in FIG3_ORDER],
        )
        ax.legend(fontsize=8, bbox_to_anchor=(1.01, 1.0), loc="upper left")
        ax.set_title(f"ensemble (E) v single (S), {episodes:,} episodes, {num_seeds} seeds")
        fig.tight_layout(), savefig_atomic(fig, results / f"{stem}.png", dpi=120)
        plt.close(fig)
        out["fig3_right"] = bars
    write_json_atomic(results / f"{stem}.json", out)
    with_curves = [k for k in done if records[k].get("curves")]
    if with_curves:  # the training curves that say whether the budget converged: S solid, E dashed
        fig, axes = plt.subplots(len(with_curves), 2, figsize=(9, 2.8 * len(with_curves)), squeeze=False)
        for row, setting in zip(axes, with_curves):
            rec = records[setting]
            for ax, team in zip(row, ("good", "adversary")):
                for kind, ls in (("S", "-"), ("E", "--")):
                    c = rec["curves"][kind]
                    y = np.asarray(c[team], float)
                    ax.plot(c["episodes"], y.mean(0), ls=ls, label=f"{kind} (mean of {len(c['seeds'])} seeds)")
                    ax.fill_between(c["episodes"], y.min(0), y.max(0), alpha=0.15)
                ax.set_title(f"{setting}: MPE's {team} team", fontsize=9), ax.set_xlabel("episode", fontsize=8)
                ax.set_ylabel("episode return (team mean)", fontsize=8), ax.legend(fontsize=7)
        fig.tight_layout(), savefig_atomic(fig, results / f"{stem}_curves.png", dpi=110)
        plt.close(fig)
    print(
        f"wrote {results}/{stem}.{{json,md}}"
        + (f" and {stem}.png" if done else "")
        + (f" and {stem}_curves.png" if with_curves else "")
    )
    return 0
