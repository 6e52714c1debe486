"""The appendix study's report: Tables 2-5 with the paper beside every cell and the claims' verdicts
(appendix_table{2,3,4,5}.{json,md}), the status page (appendix_study.md), Fig. 3 (left) and the training curves
(appendix_figures), all from the runs' durable records (experiments/results/appendix_runs/), else their run
directories. Every preset and lever is reported the same way, its rows beside the faithful ones and the paper's
orderings counted on them; only the faithful rows decide the claims."""

from __future__ import annotations

from experiments import appendix_runs as spec
from experiments.appendix_claims import CLAIMS, covers, tally, tally_text, verdict, verdict_text
from experiments.appendix_figures import algo_name, curves, fig3
from experiments.appendix_paper import DEFINITIONS, FIG3, METRICS, PAPER, PAPER_ALT, TITLES
from experiments.appendix_runs import ABOUT, EVAL_ACTIONS, EVAL_SEED, OVERRIDES, RUNS, is_done, ordered
from experiments.figures import pyplot
from experiments.runner import seed_block, write_record
from jaxmarl_pe.atomic import write_text_atomic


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


def fmt(block, key, digits):
    """A cell: mean [95% interval]."""
    b = block[key]
    lo, hi = b["ci95"]
    return f"{b['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def against(block: dict, metric: str, value: float) -> str:
    """Where `value` lies against the cell's 95% interval of `metric`: below, inside or above."""
    lo, hi = block[metric]["ci95"]
    return "below" if value < lo else "above" if value > hi else "inside"


def faithful_columns(st: dict, faithful: dict | None, metrics, digits: int) -> list:
    """A preset's row's comparison with the faithful row of the same cell: [the faithful means, where each lies
    against the preset's 95% interval], one per metric, or '-' while the faithful cell has not finished."""
    if faithful is None:
        return ["-", "-"]
    shown = [m for m in metrics if m in st and m in faithful]
    return [
        " / ".join(f"{faithful[m]['mean']:.{digits}f}" for m in shown),
        " / ".join(against(st, m, faithful[m]["mean"]) for m in shown),
    ]


def preset_section(t: str, preset: str, rows: list, summaries: dict, digits: int, faithful: dict) -> list:
    """The markdown of one preset's (or lever's) rows of table `t`: every cell beside the paper's and, for a preset
    or lever, beside the faithful row's (faithful: the table's finished faithful cells), then the alternative
    metric definitions."""
    metrics, alt = METRICS[t], PAPER_ALT.get(t)
    beside = preset != "faithful"
    head = (
        ["setting", "agent", "adversary", "seeds"]
        + list(metrics[:3])
        + ["paper", "paper inside our 95% interval"]
        + ([f"paper inside our {alt} interval"] if alt else [])
        + (["faithful (mean)", "faithful mean against this row's 95% interval"] if beside else [])
        + ["per seed (first metric)"]
    )
    about = ABOUT[preset] if preset == "faithful" else f"`{' '.join(OVERRIDES[preset])}`, {ABOUT[preset]}"
    lines = [f"## {preset} ({about})", "", "| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for n in rows:
        r, st = RUNS[n], summaries[n]["stochastic"]
        key = (r.setting, r.agent, r.adversary)
        paper = PAPER[t].get(key, {})
        vals = [fmt(st, m, digits) for m in metrics[:3] if m in st]
        inside = " / ".join("yes" if st[m]["ci95"][0] <= v <= st[m]["ci95"][1] else "no" for m, v in paper.items())
        if alt:
            inside += " | " + " / ".join(
                "yes" if st[alt]["ci95"][0] <= v <= st[alt]["ci95"][1] else "no" for v in paper.values()
            )
        compared = faithful_columns(st, faithful.get(key), metrics[:3], digits) if beside else []
        lines.append(
            f"| {r.setting} | {algo_name(r.agent)} | {algo_name(r.adversary)} | {r.seeds} | "
            + " | ".join(vals)
            + f" | {' / '.join(str(v) for v in paper.values()) or '-'} | "
            + f"{inside or '-'} | "
            + "".join(f"{c} | " for c in compared)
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


def claims_section(t: str, cells: dict, preset_cells: dict) -> tuple[list, list, dict, dict]:
    """(markdown, verdicts, verdicts by preset, counts) of table `t`'s claims: decided on the faithful cells, and
    shown apart on each preset's or lever's cells; counts: {preset: `tally`}, the faithful rows' too."""
    lines = ["## The paper's orderings (faithful runs)", "", "| claim | reproduced |", "|---|---|"]
    verdicts = [{"claim": text, "reproduced": verdict(test, cells)} for table, text, test in CLAIMS if table == t]
    lines += [f"| {c['claim']} | {verdict_text(c['reproduced'])} |" for c in verdicts]
    counts = {"faithful": tally(t, cells, "faithful")}
    lines += ["", count_line("faithful", counts["faithful"])]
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
        counts[preset] = tally(t, pc, preset)
        lines += ["", count_line(preset, counts[preset])]
    return lines, verdicts, by_preset, counts


def count_line(preset: str, count: dict) -> str:
    """One preset's count of a table's claims, as a sentence of the report."""
    if not count["covered"]:
        return f"On the `{preset}` rows: none of this table's {count['all']} orderings is among its runs."
    return (
        f"On the `{preset}` rows: {count['reproduced']} of the {count['decided']} orderings decided so far hold "
        f"({count['covered']} of this table's {count['all']} are among its runs)."
    )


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
    by_preset_rows = {p: rows for p in OVERRIDES if (rows := [n for n in names if RUNS[n].preset == p])}
    cells_of = {  # {preset: {(setting, agent, adversary): stochastic summary}} of its finished runs
        p: {(RUNS[n].setting, RUNS[n].agent, RUNS[n].adversary): summaries[n]["stochastic"] for n in rows}
        for p, rows in by_preset_rows.items()
    }
    cells = cells_of.pop("faithful", {})  # the faithful cells decide the claims; a preset's or lever's are apart
    for preset, rows in by_preset_rows.items():
        lines += preset_section(t, preset, rows, summaries, digits, cells)
    claim_lines, verdicts, by_preset, counts = claims_section(t, cells, cells_of)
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
            "claims_count": counts,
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
    fig3({t: preset_cells(runs, t) for t in sorted({e[0] for e in FIG3})}, plt)
    curves(runs, tables, plt)
    status(runs, command)
    print(f"wrote {spec.RESULTS}/appendix_table{{{','.join(tables)}}}.{{json,md}}, appendix_study.md and figures")
    return all_cells


def preset_cells(runs, table: str, preset: str = "faithful") -> dict:
    """{(setting, agent, adversary): stochastic summary} of the finished runs of `table` under `preset`."""
    return {
        (r.setting, r.agent, r.adversary): run_summary(runs, n)["stochastic"]
        for n, r in RUNS.items()
        if r.table == table and r.preset == preset and is_done(runs, n)
    }


def train_s(rec: dict) -> float:
    """A finished run's training seconds: its logged iterations' sum, else (no rates logged) the final attempt's
    wall."""
    logged = rec.get("logged_train_s")
    return logged if logged is not None else rec["provenance"]["train_wall_s"]


def status(runs, command: str) -> None:
    """appendix_study.md: which runs have finished, their training wall time, and the count of the paper's
    orderings that hold on each preset's (and lever's) rows so far, per table and over Tables 2-5, every table's
    read from its finished runs (so a report of one table keeps the others' counts). Only the faithful counts are
    the claims' verdicts; the others are shown apart."""
    lines = [
        "# Appendix study: status",
        "",
        f"Command: `{command}`.",
        "",
        "| table | preset | runs finished | training time (sum, min) | claims reproduced / decided / among its runs |",
        "|---|---|---:|---:|---|",
    ]
    total, totals = 0.0, {}
    for t in TITLES:
        for preset in OVERRIDES:
            names = [n for n in RUNS if RUNS[n].table == t and RUNS[n].preset == preset]
            if not names:
                continue
            done = [n for n in names if is_done(runs, n)]
            wall = sum(train_s(spec.record(runs, n)) for n in done)
            total += wall
            count = tally(t, preset_cells(runs, t, preset), preset)
            row = totals.setdefault(preset, {"done": 0, "runs": 0, "wall": 0.0, **{k: 0 for k in count}})
            for k, v in {"done": len(done), "runs": len(names), "wall": wall, **count}.items():
                row[k] += v
            lines.append(f"| {t} | {preset} | {len(done)} / {len(names)} | {wall / 60:.0f} | {tally_text(count)} |")
    lines += [
        f"| 2-5 | {p} | {c['done']} / {c['runs']} | {c['wall'] / 60:.0f} | {tally_text(c)} |" for p, c in totals.items()
    ]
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
