"""The report of issue 30's screening (`python -m experiments.preset_study report`): every case's rows beside the
faithful and `tuned` appendix records and the paper, each seed's collapse against its untrained networks, the
critics' end-of-run drift, and Table 1 pooled over the two seed sets (`t1`, `t1_s10`). Reads the records under
experiments/results/preset_runs/ (and appendix_runs/); writes experiments/results/preset_study.{json,md}.
"""

from __future__ import annotations

import json
import pathlib

from experiments import preset_study as ps
from experiments import runner
from experiments.critic_honesty import crosses_zero, honest
from jaxmarl_pe.atomic import write_text_atomic


def cells(evals: dict, metrics: tuple, seeds=None) -> dict:
    """{metric: {"per_seed", "mean", "ci95"}} of a run's stochastic evaluation, on `seeds` (default all)."""
    ev = evals["stochastic"]["per_seed"]
    keep = sorted((s for s in ev if seeds is None or int(s) in seeds), key=int)
    return {m: {"seeds": [int(s) for s in keep], **runner.stat(ev[s][m] for s in keep)} for m in metrics}


def end_drift(drift: dict, crosses: dict) -> dict:
    """Per team at the last logged point: realised and implied per-step reward, the gap, and whether the critic is
    honest (`critic_honesty.honest`, issue 30's test: implied within a factor 2 of realised, or within 0.5 where
    the team's reward crosses 0). crosses: {team: bool}, `critic_honesty.crosses_zero` of the run's config."""
    out = {}
    for team, c in drift.items():
        r, i = c["realised"][-1], c["implied"][-1]
        out[team] = {"episode": c["episodes"][-1], "realised": r, "implied": i, "gap": i - r}
        out[team]["honest"] = honest(i, r, crosses[team])
    return out


def collapsed(evals: dict, floor: dict, teams: tuple) -> list:
    """The seeds at which every team scores below its own untrained networks (the same seed's initial networks,
    `floor`: the untrained run's evaluations): issue 30's collapse. teams: (team, metric, sign) as `Case.teams`."""
    ev, base = evals["stochastic"]["per_seed"], floor["stochastic"]["per_seed"]
    return sorted(
        int(s)
        for s in ev
        if s in base and all(sign * (ev[s][metric] - base[s][metric]) < 0 for _, metric, sign in teams)
    )


def fmt(c: dict) -> str:
    """A cell: mean [95% interval] (every seed)."""
    lo, hi = c["ci95"]
    return f"{c['mean']:.3g} [{lo:.3g}, {hi:.3g}] ({' '.join(f'{v:.3g}' for v in c['per_seed'])})"


STUCK_BELOW = 50.0  # Table 1's plateau: a pooled message leaves a seed at 33-37% reach, the others end above 70%


def table1_pooled(cases: dict) -> dict:
    """{candidate: target_reach_pct over seeds 0-19, stuck seeds} for each candidate with both a `t1` and a
    `t1_s10` row in `cases` (the report's "cases" block)."""
    if "t1" not in cases or "t1_s10" not in cases:
        return {}
    out = {}
    for cand, row in cases["t1"]["rows"].items():
        other = cases["t1_s10"]["rows"].get(cand)
        if other is None:
            continue
        a, b = row["cells"]["target_reach_pct"], other["cells"]["target_reach_pct"]
        seeds, values = a["seeds"] + b["seeds"], a["per_seed"] + b["per_seed"]
        stuck = [s for s, v in zip(seeds, values) if v < STUCK_BELOW]
        out[cand] = {"seeds": seeds, **runner.stat(values), "stuck_seeds": stuck}
    return out


def report(command: str, results: pathlib.Path = ps.RESULTS) -> dict:
    """<results>/preset_study.{json,md} from the records in <results>/preset_runs/ and appendix_runs/ (`results`:
    passed in, as the study's `--results`, since `python -m experiments.preset_study` runs as `__main__`)."""
    intro = f"Command: `{command}`. " + ps.__doc__.split("\n\n")[2].replace("\n", " ")
    out, lines = {"command": command, "cases": {}}, ["# Issue 30: one preset for every task (screening)", "", intro, ""]
    for cname, case in ps.CASES.items():
        rows = {}
        floor_path = results / "preset_runs" / f"{cname}+untrained.json"
        floor = json.loads(floor_path.read_text())["evals"] if floor_path.exists() else None
        for cand in ps.CANDIDATES:
            path = results / "preset_runs" / f"{cname}+{cand}.json"
            if path.exists():
                rec = json.loads(path.read_text())
                rows[cand] = {
                    "cells": cells(rec["evals"], case.metrics),
                    "drift": end_drift(rec["drift"], crosses_zero(rec["config"])),
                    "collapsed_seeds": None
                    if floor is None or cand == "untrained"
                    else collapsed(rec["evals"], floor, case.teams),
                    "commit": rec["provenance"]["commit"],
                    "train_s": rec["logged_train_s"],
                    "overrides": ps.CANDIDATES[cand][0],
                }
        refs = {}
        for suffix in ("", "+tuned"):
            path = results / "appendix_runs" / f"{case.reference}{suffix}.json" if case.reference else None
            if path and path.exists():
                rec = json.loads(path.read_text())
                keep = {str(k) for k in range(case.seeds)}
                evals = {
                    "stochastic": {
                        "per_seed": {k: v for k, v in rec["evals"]["stochastic"]["per_seed"].items() if k in keep}
                    }
                }
                refs[f"appendix {suffix or 'faithful'} (seeds 0-{case.seeds - 1})"] = {
                    "cells": cells(evals, case.metrics),
                    "collapsed_seeds": None if floor is None else collapsed(evals, floor, case.teams),
                }
        if not rows and not refs:
            continue
        out["cases"][cname] = {
            "overrides": list(case.overrides),
            "seeds": case.seeds,
            "first_seed": case.seed,
            "episodes": case.episodes,
            "paper": case.paper,
            "rows": rows,
            "references": refs,
        }
        lines += [
            f"## `{cname}`: {' '.join(case.overrides)}; {case.seeds} seeds ({case.seed}-{case.seed + case.seeds - 1}), "
            f"{case.episodes:,} episodes",
            "",
            "| row | " + " | ".join(case.metrics) + " | critic at the end: realised / implied per step "
            "| seeds collapsed |",
            "|---|" + "---|" * (len(case.metrics) + 2),
            "| paper | " + " | ".join(f"{case.paper[m]:g}" for m in case.metrics) + " | | |",
        ]
        for ref, c in refs.items():
            gone = "" if c["collapsed_seeds"] is None else (", ".join(map(str, c["collapsed_seeds"])) or "none")
            lines.append(f"| {ref} | " + " | ".join(fmt(c["cells"][m]) for m in case.metrics) + f" | | {gone} |")
        for cand, row in rows.items():
            critic = "; ".join(
                f"{t} {d['realised']:+.3f} / {d['implied']:+.3f}{'' if d['honest'] else ' (NOT honest)'}"
                for t, d in row["drift"].items()
            )
            gone = row["collapsed_seeds"]
            gone = "" if gone is None else (", ".join(map(str, gone)) or "none")
            lines.append(
                f"| `{cand}` | " + " | ".join(fmt(row["cells"][m]) for m in case.metrics) + f" | {critic} | {gone} |"
            )
        lines.append("")
    pooled = table1_pooled(out["cases"])
    if pooled:
        out["table1_seeds_0_19"] = pooled
        lines += [
            "## Table 1 over seeds 0-19 (`t1` and `t1_s10`)",
            "",
            f"| row | target_reach_pct | seeds under {STUCK_BELOW:g}% (the pooled-message plateau) |",
            "|---|---|---|",
            f"| paper | {ps.CASES['t1'].paper['target_reach_pct']:g} | |",
        ]
        lines += [
            f"| `{cand}` | {fmt(c)} | {', '.join(map(str, c['stuck_seeds'])) or 'none'} |" for cand, c in pooled.items()
        ]
        lines.append("")
    lines += [
        "Each cell: the mean over seeds [95% bootstrap interval] (every seed, in order), stochastic evaluation "
        "over 1000 episodes per seed. 'Seeds collapsed': the seeds at which every team scores below the same "
        "seed's untrained networks (the `untrained` row). The critic is honest when its implied per-step value "
        "is within a factor 2 of the realised one, or within 0.5 where the team's reward crosses 0 (issue 30's "
        "rule; the scenario's `reward_signs` say whether it does).",
        "",
        "Candidates:",
        "",
    ]
    lines += [f"- `{c}`: {desc}. Overrides: `{' '.join(o) or '(none)'}`." for c, (o, desc) in ps.CANDIDATES.items()]
    runner.write_record(results / "preset_study.json", out, indent=2)
    write_text_atomic(results / "preset_study.md", "\n".join(lines) + "\n")
    print(f"wrote {results}/preset_study.{{json,md}}")
    return out
