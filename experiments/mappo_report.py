"""The MAPPO study's report (`python -m experiments.mappo_study report`, and the end of its `all`): from the
cells' durable records (<results>/mappo_runs/), <results>/mappo_study.{json,md} and the figures
mappo_study_curves.png (team return against episodes and against training wall time) and mappo_study_metrics.png,
with the helpers that read a cell's training curve and evaluations and the wall time to a task's common return
(`curve`, `final_return`, `time_to`, `summary`, `record`, `records`, `benchmark_wall_time`). The cells, their
commands and the runs are in experiments/mappo_study.py.
"""

from __future__ import annotations

import dataclasses
import json
import pathlib

import numpy as np

from experiments import mappo_study as ms
from experiments.figures import pyplot
from experiments.runner import ROOT, read_record, stat, write_record
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic, write_text_atomic


def curve(d: pathlib.Path) -> dict:
    """A run's training curve: episodes [R], the good team's return per seed [S, R] and the training seconds by each
    row [R] (all seeds together, from the logged env steps per second: checkpoints left out, the first iteration's
    compile in)."""
    from jaxmarl_pe.logger import read_metrics

    rows = read_metrics(d)
    seeds = sorted(rows)
    episodes = np.asarray([r["episode"] for r in rows[seeds[0]]])
    steps = np.diff(np.concatenate([[0], episodes])) * 25 * len(seeds)
    seconds = np.cumsum(steps / np.asarray([r["sps"] for r in rows[seeds[0]]]))
    good = np.asarray([[r["episode/reward/good"] for r in rows[s]] for s in seeds], float)
    return {"episodes": episodes.tolist(), "seconds": seconds.tolist(), "good": good.tolist()}


def final_return(c: dict, share: float = 0.1) -> float:
    """The mean over seeds of the team return over the last `share` of the logged rows (at least one)."""
    good = np.asarray(c["good"])
    return float(good[:, -max(1, round(share * good.shape[1])) :].mean())


def time_to(c: dict, level: float) -> dict | None:
    """The first logged row whose mean over seeds reaches `level`: {episode, seconds}, or None if none does."""
    mean = np.asarray(c["good"]).mean(0)
    hit = np.flatnonzero(mean >= level)
    return None if not hit.size else {"episode": int(c["episodes"][hit[0]]), "seconds": float(c["seconds"][hit[0]])}


def summary(runs: pathlib.Path, name: str) -> dict:
    """A finished cell: its command, provenance, curve and every evaluation metric per seed with mean and interval."""
    task_name, algo = ms.cells()[name]
    d = runs / name
    out = {
        "task": task_name,
        "algo": algo,
        "config": json.loads((d / "config.json").read_text()),
        "provenance": json.loads((d / "provenance.json").read_text()),
        "curve": curve(d),
    }
    for actions in ms.EVAL_ACTIONS:
        ev = json.loads((d / f"eval_{actions}.json").read_text())
        seeds = sorted(ev["per_seed"], key=int)
        agents = [k for k in ev["per_seed"][seeds[0]] if k.startswith("reward/")]
        block = {"seeds": [int(s) for s in seeds]}
        for k in ms.TASKS[task_name].metrics + ("return",):
            vals = [
                float(np.mean([ev["per_seed"][s][a] for a in agents])) if k == "return" else ev["per_seed"][s][k]
                for s in seeds
            ]
            block[k] = stat(vals)
        out[actions] = block
    out["eval_episodes"] = ev["episodes"]
    return out


def fmt(block: dict, digits: int = 3) -> str:
    """A cell: mean [95% interval]."""
    lo, hi = block["ci95"]
    return f"{block['mean']:.{digits}f} [{lo:.{digits}f}, {hi:.{digits}f}]"


def ablation(summaries: dict) -> list:
    """The ablation's section: each finished <cell>+<variant> beside its cell (on-policy's network, or MADDPG under
    `ms.MADDPG_PRESET`), the stochastic evaluation's first metric and return, and the variant's difference from the
    cell with its 95% bootstrap interval (each cell's seeds resampled within itself)."""
    from jaxmarl_pe.stats import bootstrap_diff_ci

    rows = [n for n in summaries if ms.is_ablation(n) and n.split("+")[0] in summaries]
    if not rows:
        return []
    lines = [
        "## The ablation: on-policy's network against its parts and openai's MLP, and MADDPG's presets",
        "",
        "Each PPO cell above runs on-policy's network (conf/algo/ippo.yaml: orthogonal weights, the policy head at "
        f"gain 0.01, LayerNorm on the input and after each hidden layer), each MADDPG cell `algo={ms.MADDPG_PRESET}`."
        " A PPO variant turns parts of the network off, a MADDPG one names another preset: "
        + "; ".join(f"`{v}`: {' '.join(o)}" for v, o in ms.VARIANTS.items())
        + ". Stochastic evaluation; the difference is the variant's mean minus the cell's [95% bootstrap interval].",
    ]
    older = [
        n for n in rows if not set(ms.VARIANTS[n.split("+")[1]]) <= set(summaries[n]["provenance"]["command"].split())
    ]
    if older:
        lines[-1] += (
            " Trained before the switches existed, so their commands name none (the network they ran is the one "
            f"their variant selects): {', '.join(f'`{n}`' for n in older)}."
        )
    lines += [
        "",
        "| variant | metric | variant | the cell | variant - cell | return: variant / cell |",
        "|---|---|---:|---:|---:|---:|",
    ]
    for n in rows:
        base, t = n.split("+")[0], summaries[n]["task"]
        k = ms.TASKS[t].metrics[0]
        a, b = summaries[n]["stochastic"], summaries[base]["stochastic"]
        lo, hi = bootstrap_diff_ci(a[k]["per_seed"], b[k]["per_seed"])
        digits = 1 if k.endswith("pct") else 3
        lines.append(
            f"| `{n}` | {k} | {fmt(a[k], digits)} | {fmt(b[k], digits)} | {a[k]['mean'] - b[k]['mean']:+.{digits}f} "
            f"[{lo:+.{digits}f}, {hi:+.{digits}f}] | {a['return']['mean']:.1f} / {b['return']['mean']:.1f} |"
        )
    return lines + [""]


def benchmark_wall_time(common: dict, summaries: dict, path: pathlib.Path = ms.BENCHMARK) -> dict | None:
    """Wall time to each task's common return at the training rates `benchmarks/mappo_wall_time.py` measured side
    by side (its results JSON at `path`; None without one): {source, commit, date, load_average, combined:
    {task: {level, cells: {name: {episode, wall_s, compile_s, wall_ratio_to_maddpg, ...}}}}}, the episodes
    reached taken from this report's own `common`."""
    if not path.exists():
        return None
    from benchmarks.mappo_wall_time_report import combine  # it imports experiments.mappo_study

    bench = json.loads(path.read_text())
    return {
        "source": str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path),
        "commit": bench["meta"]["git_commit"],
        "date": bench["meta"]["date"],
        "load_average": [bench.get("load_average_start"), bench.get("load_average_end")],
        "combined": combine({"common_return": common, "cells": summaries}, bench["tasks"]),
    }


def record(runs: pathlib.Path, results: pathlib.Path, name: str) -> None:
    """Write a finished cell's durable record (`summary`) unless it has one: a record is never overwritten."""
    path = ms.record_path(results, name)
    if ms.is_done(runs, name) and not path.exists():
        write_record(path, summary(runs, name))


def records(runs: pathlib.Path, results: pathlib.Path) -> dict:
    """{cell: record} of every recorded cell, in `ms.cells()` order, after recording each finished cell of `runs`
    that has none yet (`record`)."""
    for n in ms.cells():
        record(runs, results, n)
    paths = {n: ms.record_path(results, n) for n in ms.cells()}
    return {n: read_record(path) for n, path in paths.items() if path.exists()}


def report(runs: pathlib.Path, results: pathlib.Path, command_line: str) -> None:
    """mappo_study.{json,md} and its two figures from the cells' records (`records`)."""
    plt = pyplot()
    summaries = records(runs, results)
    finished = list(summaries)
    done = [n for n in finished if not ms.is_ablation(n)]  # the main cells: tables, common return, figures
    if not done:
        print(f"no recorded cell under {results / ms.RECORDS}: the results stay as they are")
        return
    common = {}
    for t in ms.TASKS:  # the common return: the lowest final return of the task's cells, which every cell reaches
        names = [n for n in done if summaries[n]["task"] == t]
        if names:
            level = min(final_return(summaries[n]["curve"]) for n in names)
            common[t] = {"level": level, "cells": {n: time_to(summaries[n]["curve"], level) for n in names}}
    bench = benchmark_wall_time(common, summaries)
    results.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": command_line,
        "protocol": {
            "tasks": {t: dataclasses.asdict(task) for t, task in ms.TASKS.items()},
            "maddpg_preset": ms.MADDPG_PRESET,
            "ppo_envs": ms.PPO_ENVS,
            "ppo_hidden": ms.PPO_HIDDEN,
            "eval_episodes": ms.EVAL_EPISODES,
            "eval_seed": ms.EVAL_SEED,
        },
        "paper_maddpg": ms.PAPER_MADDPG,
        "paper_mappo": ms.PAPER_MAPPO,
        "common_return": common,
        "benchmark_wall_time": bench,
        "cells": summaries,
    }
    write_json_atomic(results / "mappo_study.json", payload)

    lines = [
        "# MAPPO and IPPO against MADDPG on the MAPPO paper's MPE tasks",
        "",
        f"Command: `{command_line}`. Per cell: the seeds in one vmapped program, the MAPPO paper's budget unless "
        "the command caps it (episodes below), the last checkpoint evaluated over "
        f"{sorted({s['eval_episodes'] for s in summaries.values()})} episodes per seed (evaluation seed "
        f"{ms.EVAL_SEED}). Each "
        "value: the mean over seeds [95% bootstrap interval]; every seed's value is in `mappo_study.json`. "
        f"MADDPG: `algo={ms.MADDPG_PRESET}`; MAPPO / IPPO: conf/algo/mappo.yaml / ippo.yaml, {ms.PPO_ENVS} envs, "
        f"2x{ms.PPO_HIDDEN} MLPs. Return: the good team's mean episode return (evaluation).",
        "",
        "Paper values: the MADDPG paper's Tables 1 and 2 beside our MADDPG cells. The MAPPO paper's MPE results "
        "are learning curves of the episode reward (its Fig. 2; no table of values was found), so no MAPPO or "
        "IPPO value stands beside ours.",
        "",
    ]
    for t, task in ms.TASKS.items():
        names = [n for n in done if summaries[n]["task"] == t]
        if not names:
            continue
        cols = task.metrics + ("return",)
        title = " ".join((f"## {t}: {task.scenario}",) + task.overrides)
        lines += [
            title + (f" (the MADDPG paper's {task.table})" if task.table else ""),
            "",
            "| cell | actions | episodes | " + " | ".join(cols) + " | paper | per seed (first metric) |",
            "|---|---|---:|" + "---:|" * len(cols) + "---|---|",
        ]
        for n in names:
            s = summaries[n]
            paper = (ms.PAPER_MADDPG if s["algo"] == "maddpg" else ms.PAPER_MAPPO).get(t, {})
            for actions in ms.EVAL_ACTIONS:
                b = s[actions]
                per_seed = " ".join(f"{v:.3g}" for v in b[cols[0]]["per_seed"])
                paper_text = ", ".join(f"{k} {v}" for k, v in paper.items()) if actions == "stochastic" else ""
                lines.append(
                    f"| `{n}` | {actions} | {s['config']['episodes']:,} | "
                    + " | ".join(fmt(b[k], 1 if k.endswith("pct") or k == "return" else 3) for k in cols)
                    + f" | {paper_text or '-'} | {per_seed} |"
                )
        c = common[t]
        lines += [
            "",
            f"Wall time to the common return {c['level']:.2f} (the lowest final training return of the "
            "task's cells, the mean over seeds of its last 10% of logged iterations). Seconds: the training "
            "iterations of all seeds together, from the logged throughput (the first iteration's includes its "
            "compile, checkpoints are left out), on this shared machine, where the cells ran at different "
            "times beside other jobs, so these seconds do not compare between cells. The benchmark's columns do: "
            "the episode reached times the seconds per episode that `benchmarks/mappo_wall_time.py` measured for "
            "every cell of the task side by side in one run (MADDPG's warm-up at its own rate), compile apart"
            + (f" ({bench['source']}, commit {bench['commit']}, {bench['date']}):" if bench else "; not run yet:"),
            "",
            "| cell | episode reached | logged seconds to it | training seconds in all | final training return "
            "| benchmark seconds to it (+ compile) | ratio to MADDPG |",
            "|---|---:|---:|---:|---:|---:|---:|",
        ]
        for n in names:
            hit, cv = c["cells"][n], summaries[n]["curve"]
            reached = (f"{hit['episode']:,}", f"{hit['seconds']:.0f}") if hit else ("-", "-")
            b = (bench or {}).get("combined", {}).get(t, {}).get("cells", {}).get(n, {})
            stale = (b.get("config_differences") or {}).get("differ")  # benchmarked on another configuration
            wall = f"{b['wall_s']:.0f} (+{b['compile_s']:.0f})" if b.get("wall_s") is not None else "-"
            ratio = f"{b['wall_ratio_to_maddpg']:.1f}" if b.get("wall_ratio_to_maddpg") is not None else "-"
            if stale:
                wall, ratio = f"- (benchmarked with other {', '.join(stale)})", "-"
            lines.append(
                f"| `{n}` | {reached[0]} | {reached[1]} | {cv['seconds'][-1]:.0f} | {final_return(cv):.2f} "
                f"| {wall} | {ratio} |"
            )
        lines.append("")
    lines += ablation(summaries)
    lines += ["Commands:", ""] + [
        f"- `{n}`: `{summaries[n]['provenance']['command']}` (commit {summaries[n]['provenance']['commit'][:7]})"
        for n in finished
    ]
    write_text_atomic(results / "mappo_study.md", "\n".join(lines) + "\n")

    tasks = [t for t in ms.TASKS if t in common]
    fig, axes = plt.subplots(2, len(tasks), figsize=(5 * len(tasks), 8), squeeze=False)
    for j, t in enumerate(tasks):
        for n in [n for n in done if summaries[n]["task"] == t]:
            cv = summaries[n]["curve"]
            good = np.asarray(cv["good"])
            for i, x in enumerate((cv["episodes"], cv["seconds"])):
                (line,) = axes[i, j].plot(x, good.mean(0), label=summaries[n]["algo"])
                axes[i, j].fill_between(x, good.min(0), good.max(0), alpha=0.15, color=line.get_color())
        for i, xlabel in enumerate(("episode", "training seconds (all seeds)")):
            axes[i, j].axhline(common[t]["level"], color="k", lw=0.6, ls=":")
            axes[i, j].set_xlabel(xlabel), axes[i, j].set_ylabel("team return (mean, seed range)")
            axes[i, j].set_title(f"{t}: {ms.TASKS[t].scenario}", fontsize=9), axes[i, j].legend(fontsize=7)
    fig.tight_layout(), savefig_atomic(fig, results / "mappo_study_curves.png", dpi=110)
    plt.close(fig)
    metrics = [(t, k) for t in tasks for k in ms.TASKS[t].metrics[:2] + ("return",)]
    fig, axes = plt.subplots(1, len(metrics), figsize=(2.6 * len(metrics), 3.4), squeeze=False)
    for ax, (t, k) in zip(axes[0], metrics):
        names = [n for n in done if summaries[n]["task"] == t]
        for x, n in enumerate(names):
            b = summaries[n]["stochastic"][k]
            ax.scatter(
                np.full(len(b["per_seed"]), x) + np.linspace(-0.15, 0.15, len(b["per_seed"])),
                b["per_seed"],
                s=8,
                alpha=0.6,
            )
            ax.errorbar(
                [x + 0.3],
                [b["mean"]],
                yerr=[[b["mean"] - b["ci95"][0]], [b["ci95"][1] - b["mean"]]],
                fmt="o",
                color="k",
                capsize=3,
            )
            paper = ms.PAPER_MADDPG.get(t, {}).get(k) if summaries[n]["algo"] == "maddpg" else None
            if paper is not None:
                ax.scatter([x + 0.3], [paper], marker="_", s=200, color="C3", zorder=3)
        ax.set_xticks(range(len(names)), [summaries[n]["algo"] for n in names], fontsize=7)
        ax.set_title(f"{t}: {k}", fontsize=8)
    fig.tight_layout(), savefig_atomic(fig, results / "mappo_study_metrics.png", dpi=110)
    plt.close(fig)
    print(f"wrote {results}/mappo_study.{{json,md}} and mappo_study_{{curves,metrics}}.png ({len(done)} cells)")
