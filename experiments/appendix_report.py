"""The appendix study's report: Tables 2-5 with the paper beside every cell and the claims' verdicts
(appendix_table{2,3,4,5}.{json,md}), the status page (appendix_study.md), Fig. 3 (left) and the training curves,
all from the runs' durable records (experiments/results/appendix_runs/), else their run directories."""

from __future__ import annotations

import numpy as np

from experiments import appendix_runs as spec
from experiments.appendix_claims import CLAIMS, covers, fig3_scores, verdict, verdict_text
from experiments.appendix_paper import DEFINITIONS, FIG3, METRICS, PAPER, PAPER_ALT, TITLES
from experiments.appendix_runs import CURVES, EVAL_ACTIONS, EVAL_SEED, LEVERS, OVERRIDES, RUNS, is_done, ordered
from experiments.figures import normalised_bars, pyplot
from experiments.runner import seed_block, write_record
from jaxmarl_pe.atomic import savefig_atomic, write_text_atomic


def run_summary(runs, name) -> dict:
    """Every seed's value, mean and 95% interval of the table's metrics, per action mode, and the provenance."""
    r, rec = RUNS[name], spec.record(runs, name)
    out = {
        "name": name,
        "table": r.table,
        "setting": r.setting,
        "agent": r.agent,
        "adversary": r.adversary,
        "preset": r.preset,
        "seeds": r.seeds,
        "config": rec["config"],
        "provenance": rec["provenance"],
        "logged_train_s": rec["logged_train_s"],
    }
    for actions in EVAL_ACTIONS:
        block = seed_block(rec["evals"][actions]["per_seed"])
        if r.table == "3":  # every predator gets the team's touch reward, so any predator's return will do
            block["predator_return"] = block["reward/adversary_0"]
        out[actions] = block
    return out


def curve(runs, name, key, scale):
    """(episodes [T], per-seed training curve [S, T]) of one logged metric, from the run's record.

    The logs hold per-step means over each 1000-episode iteration of the stochastic training policies.
    """
    c = spec.record(runs, name)["curves"]
    return np.asarray(c["episodes"]), scale * np.asarray(c[key])


def fmt(block, key, digits):
    """A cell: mean [95% interval]."""
    b = block[key]
    lo, hi = b["ci95"]
    return f"{b['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def algo_name(a):
    """MADDPG, DDPG, or - for no adversary."""
    return {"maddpg": "MADDPG", "ddpg": "DDPG", None: "-"}[a]


def preset_section(t: str, preset: str, rows: list, summaries: dict, digits: int) -> list:
    """The markdown of one preset's (or lever's) rows of table `t`: every cell beside the paper's, then the
    alternative metric definitions."""
    metrics, alt = METRICS[t], PAPER_ALT.get(t)
    head = (
        ["setting", "agent", "adversary", "seeds"]
        + list(metrics[:3])
        + ["paper", "paper inside our 95% interval"]
        + ([f"paper inside our {alt} interval"] if alt else [])
        + ["per seed (first metric)"]
    )
    about = (
        "openai's released defaults"
        if preset == "faithful"
        else f"`{' '.join(OVERRIDES[preset])}`, " + (LEVERS[preset][1] if preset in LEVERS else "the Table 1 preset")
    )
    lines = [f"## {preset} ({about})", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in rows:
        r, st = RUNS[n], summaries[n]["stochastic"]
        paper = PAPER[t].get((r.setting, r.agent, r.adversary), {})
        vals = [fmt(st, m, digits) for m in metrics[:3] if m in st]
        inside = " / ".join("yes" if st[m]["ci95"][0] <= v <= st[m]["ci95"][1] else "no" for m, v in paper.items())
        if alt:
            inside += " | " + " / ".join(
                "yes" if st[alt]["ci95"][0] <= v <= st[alt]["ci95"][1] else "no" for v in paper.values()
            )
        lines.append(
            f"| {r.setting} | {algo_name(r.agent)} | {algo_name(r.adversary)} | {r.seeds} | "
            + " | ".join(vals)
            + f" | {' / '.join(str(v) for v in paper.values()) or '-'} | "
            + f"{inside or '-'} | "
            + " ".join(f"{v:.{digits}f}" for v in st[metrics[0]]["per_seed"])
            + " |"
        )
    extra = [m for m in metrics[3:] if m in summaries[rows[0]]["stochastic"]]
    if extra:
        lines += [
            "",
            "Alternative definitions (stochastic):",
            "",
            "| setting | agent | adversary | " + " | ".join(extra) + " |",
            "|" + "---|" * (3 + len(extra)),
        ]
        for n in rows:
            r, st = RUNS[n], summaries[n]["stochastic"]
            lines.append(
                f"| {r.setting} | {algo_name(r.agent)} | {algo_name(r.adversary)} | "
                + " | ".join(fmt(st, m, digits) for m in extra)
                + " |"
            )
    return lines + [""]


def claims_section(t: str, cells: dict, preset_cells: dict) -> tuple[list, list, dict]:
    """(markdown, verdicts, verdicts by preset) of table `t`'s claims: decided on the faithful cells, and shown
    apart on each preset's or lever's cells."""
    lines = ["## The paper's orderings (faithful runs)", "", "| claim | reproduced |", "|---|---|"]
    verdicts = [{"claim": text, "reproduced": verdict(test, cells)} for table, text, test in CLAIMS if table == t]
    lines += [f"| {c['claim']} | {verdict_text(c['reproduced'])} |" for c in verdicts]
    by_preset = {}
    for preset, pc in preset_cells.items():
        by_preset[preset] = [
            {"claim": text, "reproduced": verdict(test, pc), "in_preset": covers(test, preset)}
            for table, text, test in CLAIMS
            if table == t
        ]
        lines += [
            "",
            f"The same orderings on the `{preset}` rows (shown apart: the faithful verdicts above stand):",
            "",
            "| claim | holds |",
            "|---|---|",
        ]
        lines += [f"| {c['claim']} | {verdict_text(c['reproduced'], c['in_preset'])} |" for c in by_preset[preset]]
    return lines, verdicts, by_preset


def table_report(runs, t: str, command: str) -> tuple[dict, dict] | None:
    """Write appendix_table<t>.{md,json} from its finished runs; returns (faithful cells, summaries), or None (and
    leaves the files as they are) when none of the table has finished."""
    names = [n for n in ordered(RUNS) if RUNS[n].table == t and is_done(runs, n)]
    if not names:
        return None
    summaries = {n: run_summary(runs, n) for n in names}
    digits = 3 if t in ("2",) else (2 if t == "3" else 1)
    budgets = sorted({(RUNS[n].preset, RUNS[n].episodes) for n in names if RUNS[n].episodes != spec.EPISODES})
    own = "".join(f" ({p}'s rows: {e:,})" for p, e in budgets)
    lines = [
        f"# {TITLES[t]}",
        "",
        f"Command: `{command}`. {spec.EPISODES:,} training episodes per run{own}, "
        f"{spec.EVAL_EPISODES} evaluation episodes per seed (evaluation seed {EVAL_SEED}, stochastic actions "
        "as openai's `--benchmark`; deterministic in the JSON). Each cell: mean over seeds "
        "[95% bootstrap interval]; every seed's value is in the JSON.",
        "",
        f"Metrics: {DEFINITIONS[t]}",
        "",
    ]
    if t == "3":
        lines += [
            "Naming: the paper's caption calls the prey 'the adversaries', so its agent column is the predators "
            "(MPE's adversary team, `adversary=`) and its adversary column the prey (MPE's good agent, "
            "`good=`). Pairings below are written the paper's way.",
            "",
        ]
    cells, preset_cells = {}, {}  # the faithful cells decide the claims; a preset's or lever's are shown apart
    for preset in OVERRIDES:
        rows = [n for n in names if RUNS[n].preset == preset]
        if rows:
            lines += preset_section(t, preset, rows, summaries, digits)
            for n in rows:
                r = RUNS[n]
                (cells if preset == "faithful" else preset_cells.setdefault(preset, {}))[
                    (r.setting, r.agent, r.adversary)
                ] = summaries[n]["stochastic"]
    claim_lines, verdicts, by_preset = claims_section(t, cells, preset_cells)
    walls = [
        f"`{n}` {summaries[n]['logged_train_s'] / 60:.0f} min"
        if summaries[n]["logged_train_s"] is not None
        else f"`{n}` {summaries[n]['provenance']['train_wall_s'] / 60:.0f} min (final attempt's wall time)"
        for n in names
    ]
    lines += claim_lines + [
        "",
        "Training time per run, summed over its logged iterations (all seeds in one program, "
        "two runs side by side on 2 cores; compiles and checkpoint writes not included; runs "
        "resumed after an interruption count every iteration once): " + ", ".join(walls) + ".",
    ]
    write_text_atomic(spec.RESULTS / f"appendix_table{t}.md", "\n".join(lines) + "\n")
    write_record(
        spec.RESULTS / f"appendix_table{t}.json",
        {
            "command": command,
            "table": t,
            "title": TITLES[t],
            "definitions": DEFINITIONS[t],
            "protocol": {
                "episodes": spec.EPISODES,
                "eval_episodes": spec.EVAL_EPISODES,
                "eval_seed": EVAL_SEED,
                "episodes_by_preset": {p: e for p, e in budgets},
            },
            "paper": {" / ".join(str(x) for x in k): v for k, v in PAPER[t].items()},
            "runs": summaries,
            "claims": verdicts,
            "claims_by_preset": by_preset,
        },
        indent=2,
    )
    return cells, summaries


def report(runs, command: str, tables=("2", "3", "4", "5")) -> dict:
    """Every table of `tables` with a finished run, Fig. 3 (left), the training curves and the status page; returns
    {table: (faithful cells, summaries)}."""
    spec.RESULTS.mkdir(parents=True, exist_ok=True)
    all_cells = {t: out for t in tables if (out := table_report(runs, t, command)) is not None}
    plt = pyplot()
    fig3(runs, plt)
    curves(runs, tables, plt)
    status(runs, command)
    print(f"wrote {spec.RESULTS}/appendix_table{{{','.join(tables)}}}.{{json,md}}, appendix_study.md and figures")
    return all_cells


def faithful_cells(runs, table: str) -> dict:
    """{(setting, agent, adversary): stochastic summary} of the finished faithful runs of `table`."""
    return {
        (r.setting, r.agent, r.adversary): run_summary(runs, n)["stochastic"]
        for n, r in RUNS.items()
        if r.table == table and r.preset == "faithful" and is_done(runs, n)
    }


def train_s(rec: dict) -> float:
    """A finished run's training seconds: its logged iterations' sum, else (no rates logged) the final attempt's
    wall."""
    logged = rec.get("logged_train_s")
    return logged if logged is not None else rec["provenance"]["train_wall_s"]


def status(runs, command: str) -> None:
    """appendix_study.md: which runs have finished, their training wall time, and every claim's verdict so far,
    every table's read from its finished runs (so a report of one table keeps the others' verdicts)."""
    lines = [
        "# Appendix study: status",
        "",
        f"Command: `{command}`.",
        "",
        "| table | preset | runs finished | training time (sum, min) | claims reproduced / decided / all |",
        "|---|---|---:|---:|---|",
    ]
    total = 0.0
    for t in TITLES:
        for preset in OVERRIDES:
            names = [n for n in RUNS if RUNS[n].table == t and RUNS[n].preset == preset]
            if not names:
                continue
            done = [n for n in names if is_done(runs, n)]
            wall = sum(train_s(spec.record(runs, n)) for n in done)
            total += wall
            claims = ""
            if preset == "faithful":
                cells = faithful_cells(runs, t)
                v = [verdict(test, cells) for table, _, test in CLAIMS if table == t]
                claims = f"{sum(x is True for x in v)} / {sum(x is not None for x in v)} / {len(v)}"
            lines.append(f"| {t} | {preset} | {len(done)} / {len(names)} | {wall / 60:.0f} | {claims} |")
    lines += [
        "",
        f"Total training time of the finished runs: {total / 3600:.1f} h, "
        "two runs side by side on 2 cores (so about half of it in elapsed time), plus about a minute of "
        "evaluation per run. A run's time is the sum "
        "over its logged iterations (`logged_train_s`: interrupted and resumed attempts count every iteration "
        "once; compiles and checkpoint writes are left out), or its final attempt's wall time where it logged "
        "no rates.",
    ]
    write_text_atomic(spec.RESULTS / "appendix_study.md", "\n".join(lines) + "\n")


def fig3(runs, plt) -> None:
    """appendix_fig3_left.{png,json,md}: the 0-1 normalised agent-vs-adversary score bars of every finished
    environment (`fig3_scores`, read from the finished faithful runs of every table, whatever the report's
    tables), with the paper's normalised value as a black mark on each bar."""
    envs = fig3_scores({t: faithful_cells(runs, t) for t in sorted({e[0] for e in FIG3})})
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
