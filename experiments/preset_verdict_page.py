"""The page of `experiments.preset_verdict report`: the checklist, Table 1, every run and the orderings."""

from __future__ import annotations

from experiments import appendix_runs as spec


def fmt(c: dict | None, digits: int = 3) -> str:
    """mean [95% interval] (every seed), or '-'."""
    if c is None:
        return "-"
    lo, hi = c["ci95"]
    seeds = " ".join(f"{v:.{digits}g}" for v in c["per_seed"])
    return f"{c['mean']:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}] ({seeds})"


def word(v: bool | None) -> str:
    """A target's state."""
    return "open" if v is None else "yes" if v else "no"


def markdown(preset: str, command: str, out: dict, teams: dict) -> str:
    """The report's page: `out` as `preset_verdict.report` builds it, `teams` its table -> ((team, metric, sign),)."""
    lines = [
        f"# Issue 30, section 3: `{preset}` against every target",
        "",
        f"Command: `{command}` (the runs' own: `python -m experiments.appendix_study all --preset {preset}`, then "
        f"`python -m experiments.preset_verdict measure --preset {preset}`). Stochastic evaluation, 1000 episodes "
        "per seed (evaluation seed 12345). A cell: the mean over seeds [95% bootstrap interval] (every seed).",
        "",
        "| target | asks | result | holds |",
        "|---|---|---|---|",
    ]
    lines += [f"| {t} | {a} | {r} | {word(h)} |" for t, a, r, h in out["checklist"]]
    t1 = out["table1"]
    if t1 is not None:
        lines += ["", "## Table 1 (the screening's records)", "", "| row | target_reach_pct |", "|---|---|"]
        lines += [f"| MADDPG, seeds 0-9 | {fmt(t1['maddpg'])} |", f"| DDPG, seeds 0-9 | {fmt(t1['ddpg'])} |"]
        lines.append(f"| MADDPG, seeds 10-19 | {fmt(t1['maddpg_seeds_10_19'])} |")
    lines += [
        "",
        "## Every confirmation run",
        "",
        "Team scores: "
        + "; ".join(
            f"Table {t}: " + ", ".join(f"{team} `{m}` ({'higher' if s > 0 else 'lower'} is better)" for team, m, s in v)
            for t, v in teams.items()
        )
        + ". Collapsed: the seeds at which every team scores below the same seed's untrained networks. "
        "Critics: each team's realised / implied reward per step at the end of training (value_drift), and Q / G "
        "against the Monte-Carlo return (critic_honesty; the ratio of the means over seeds, which the rule judges; "
        "every seed's ratio is in the JSON); `NOT` marks a critic outside the rule.",
        "",
        "| run | metric | preset | faithful | untrained | collapsed | critics (value_drift) | Q / G |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in out["runs"]:
        if not r["finished"]:
            lines.append(f"| `{r['name']}` | not finished | | | | | | |")
            continue
        gone = "-" if "collapsed_seeds" not in r else (", ".join(map(str, r["collapsed_seeds"])) or "none")
        drift = critics(r, "drift", lambda d: f"{d['realised']:+.3f} / {d['implied']:+.3f}")
        mc = critics(r, "monte_carlo", lambda c: f"{c['step_q']['mean'] / c['step_G']['mean']:.2f}")
        for i, (m, cell) in enumerate(r["cells"].items()):
            fai = "-" if r["faithful"] is None else f"{r['faithful'][m]['mean']:.3g}"
            flo = "-" if "floor" not in r else f"{r['floor'][m]['mean']:.3g}"
            first = (gone, drift, mc) if i == 0 else ("", "", "")
            lines.append(f"| `{r['name']}` | {m} | {fmt(cell)} | {fai} | {flo} | " + " | ".join(first) + " |")
    lines += competitive(out["runs"], teams)
    lines += ["", "## The paper's orderings on the preset's rows", "", "| table | claim | holds |", "|---|---|---|"]
    for t, o in out["orderings"].items():
        lines += [f"| {t} | {text} | {'not yet run' if v is None else word(v)} |" for text, v in o["claims"]]
    return "\n".join(lines) + "\n"


def critics(row: dict, key: str, text) -> str:
    """One run's critics column: each team's `text(check)` of row[key], `NOT` after a dishonest one; '-' if
    unmeasured."""
    if key not in row:
        return "-"
    return "; ".join(f"{t} {text(c)}{'' if c['honest'] else ' NOT'}" for t, c in row[key].items())


def competitive(rows: list, teams: dict) -> list:
    """Target 4's section: every competitive team's preset - faithful difference with its 95% interval."""
    lines = [
        "",
        "## Competitive cells against the faithful row (target 4)",
        "",
        "Preset mean - faithful mean [95% bootstrap interval, each row's seeds resampled within itself]. `lower` where "
        "the preset's mean is worse; `beyond seed noise` where the whole interval is on the worse side of 0. With "
        "3 seeds a row's interval cannot leave its seeds' range, so Table 3's intervals are narrow.",
        "",
        "| run | team | metric | preset - faithful | lower |",
        "|---|---|---|---|---|",
    ]
    for r in rows:
        for team, v in r.get("versus_faithful", {}).items():
            metric, sign = next((m, s) for t, m, s in teams[spec.RUNS[r["name"]].table] if t == team)
            lo, hi = v["ci95"]
            worse = sign * v["difference"] < 0
            label = "beyond seed noise" if v["lower_beyond_noise"] else ("within seed noise" if worse else "")
            lines.append(
                f"| `{r['name']}` | {team} | {metric} | {v['difference']:+.3g} [{lo:+.3g}, {hi:+.3g}] | {label} |"
            )
    return lines
