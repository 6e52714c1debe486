"""The report of benchmarks/mappo_wall_time.py: the MAPPO study's curves at the benchmark's rates, and the markdown.

`combine` puts the study's results (experiments/results/mappo_study.json: `common_return`, the cells' curves and
configs) beside the benchmark's per-task measurements: per cell, the wall time to the common return
(`wall_to_level`: the episode reached x the benchmark's seconds per episode, MADDPG's warm-up episodes at its
warm-up rate), the study's own logged rate (`study_seconds_per_episode`) and what differs between the two configs
(`config_differences`). `markdown` writes the whole result of `mappo_wall_time.run` as the report.
experiments/mappo_report.py combines the study's curves with a committed benchmark result through `combine` too.
"""

from __future__ import annotations

import numpy as np

from experiments import mappo_study as ms

BUDGET_KEYS = ("episodes", "log_every", "checkpoint_every")  # what the short budget changes in a cell's config
# keys of a run that the training iterations never read (the study's runner sets its own run directory and skips the
# end-of-run evaluation and GIF, evaluating apart)
RUN_KEYS = (
    "run_dir",
    "resume",
    "render",
    "eval_episodes",
    "progress",
    "tensorboard",
    "checkpoint_async",
    "save_buffer",
)


def median(values) -> float:
    """The median of `values` (a sequence of numbers) as a float."""
    return float(np.median(np.asarray(values, float)))


# ------------------------------------------------------------------------------------------------
# The study's curves at the benchmark's rate
# ------------------------------------------------------------------------------------------------
def wall_to_level(episode, seconds_per_episode: float, warmup_episodes: float = 0.0, warmup_seconds=None):
    """Training seconds (all seeds) to `episode` (per seed; None: the level is never reached, so None): the
    warm-up's episodes at `warmup_seconds` per episode (default: the steady rate), the rest at the steady rate."""
    if episode is None:
        return None
    warm = min(float(episode), warmup_episodes)
    rate = seconds_per_episode if warmup_seconds is None else warmup_seconds
    return warm * rate + (episode - warm) * seconds_per_episode


def study_seconds_per_episode(curve: dict, warmup_episodes: float = 0.0):
    """The study's own logged seconds per episode (a float; None with no row to take it from): the median over its
    rows past the first and past the warm-up. curve: {"episodes": [n], "seconds": [n]}, the logged rows."""
    ep, sec = np.asarray(curve["episodes"], float), np.asarray(curve["seconds"], float)
    rates = [(sec[i] - sec[i - 1]) / (ep[i] - ep[i - 1]) for i in range(1, len(ep)) if ep[i - 1] >= warmup_episodes]
    return median(rates) if rates else None


def config_differences(study_config: dict, bench_config: dict) -> dict:
    """{"differ": dotted keys whose values differ between the study's cell config and the benchmark's, "added":
    keys the study's lacks (switches added since it ran, at the benchmark's values)}, less BUDGET_KEYS and
    RUN_KEYS."""

    def flat(d, prefix=""):
        out = {}
        for k, v in d.items():
            out.update(flat(v, f"{prefix}{k}.") if isinstance(v, dict) else {f"{prefix}{k}": v})
        return out

    a, b = flat(study_config), flat(bench_config)
    keys = sorted(k for k in a.keys() | b.keys() if k not in BUDGET_KEYS + RUN_KEYS)
    return {
        "differ": [k for k in keys if k in a and a[k] != b.get(k, "<absent>")],
        "added": [f"{k}={b[k]}" for k in keys if k not in a],
    }


def combine(study: dict, tasks: dict) -> dict:
    """{task: {level, cells: {name: {...}}}} for every benchmarked task with cells in the study's results."""
    out = {}
    for task, bench in tasks.items():
        common = study.get("common_return", {}).get(task)
        if not common:
            continue
        rows, maddpg = {}, None
        for name, hit in common["cells"].items():
            algo = ms.cells()[name][1]
            b = bench["cells"].get(algo)
            if b is None:
                continue
            episode = hit["episode"] if hit else None
            s_cell = study["cells"].get(name, {})
            study_cfg = s_cell.get("config", {})
            rows[name] = {
                "algo": algo,
                "episode": episode,
                "wall_s": wall_to_level(
                    episode, b["seconds_per_episode"]["median"], b["warmup_episodes"], b["warmup_seconds_per_episode"]
                ),
                "compile_s": b["compile_s"],
                "study_seconds": hit["seconds"] if hit else None,
                "study_seconds_per_episode": study_seconds_per_episode(s_cell["curve"], b["warmup_episodes"])
                if "curve" in s_cell
                else None,
                "seconds_per_episode": b["seconds_per_episode"]["median"],
                "study_num_seeds": study_cfg.get("num_seeds"),
                "num_seeds": b["num_seeds"],
                "config_differences": config_differences(study_cfg, b["config"]) if study_cfg else None,
            }
            if algo == "maddpg":
                maddpg = rows[name]["wall_s"]
        for r in rows.values():
            r["wall_ratio_to_maddpg"] = r["wall_s"] / maddpg if r["wall_s"] is not None and maddpg else None
        out[task] = {"level": common["level"], "cells": rows}
    return out


def _ms(v) -> str:
    return "-" if v is None else f"{v * 1e3:.2f}"


def _s(v, digits: int = 0) -> str:
    return "-" if v is None else f"{v:,.{digits}f}"


def markdown(result: dict) -> str:
    """The report of `mappo_wall_time.run`'s result (a dict) as one markdown str: per task the throughput table,
    every repeat, then the wall time to the study's common return."""
    m, s = result["meta"], result["settings"]
    la0, la1 = result["load_average_start"], result["load_average_end"]
    lines = [
        f"# Training throughput of the MAPPO study's cells{' (tiny)' if result['tiny'] else ''}",
        "",
        f"Command: `{result['command']}`; commit {m['git_commit']}{' (+ local changes)' if m['git_dirty'] else ''},"
        f" {m['date']}; {m['cpu_count']} CPUs, jax {m['jax']} ({m['backend']}, devices {', '.join(m['devices'])}); "
        f"load average {la0[0]:.1f} at the start, {la1[0]:.1f} at the end; "
        f"{'persistent compilation cache on' if result['compile_cache'] else 'no persistent compilation cache'}.",
        "",
        f"Each cell: `mappo_study.command(name, {s['seeds']}, {s['episodes']})`"
        + (f" with `{' '.join(s['extra'])}`" if s["extra"] else "")
        + f", {s['repeats']} repeat(s) of {s['measure_episodes']} episodes (whole iterations) per cell, the cells in "
        "turn. Seconds per episode: training wall seconds per episode of every seed together (the vmapped seeds "
        "advance one episode each), past the compile and MADDPG's warm-up; the median over repeats [range]. "
        "Ratio: the median of the per-repeat ratios to the MADDPG repeat beside it [range]. This machine is shared "
        "and noisy: the ratios are what compare.",
        "",
    ]
    for task, t in result["tasks"].items():
        lines += [
            f"## {task}: {ms.TASKS[task].scenario}",
            "",
            "| cell | seeds | ms/episode | env-steps/s | ratio to MADDPG | init s | compile s | warm-up ms/episode |",
            "|---|---:|---:|---:|---:|---:|---:|---:|",
        ]
        for algo, c in t["cells"].items():
            sp, r = c["seconds_per_episode"], c["ratio_to_maddpg"]
            lines.append(
                f"| `{c['name']}` | {c['num_seeds']} | {_ms(sp['median'])} [{_ms(sp['min'])}, {_ms(sp['max'])}] | "
                f"{c['env_steps_per_s']:,.0f} | {r['median']:.2f} [{r['min']:.2f}, {r['max']:.2f}] | "
                f"{c['init_s']:.1f} | {c['compile_s']:.1f}{'' if c['reference'] else ' (upper bound)'} | "
                f"{_ms(c['warmup_seconds_per_episode'])} |"
            )
        algos = list(t["cells"])
        lines += [
            "",
            "Every repeat (ms/episode; load average at its start):",
            "",
            "| repeat | load | " + " | ".join(algos) + " |",
            "|---:|---:|" + "---:|" * len(algos),
        ]
        for i, row in enumerate(t["repeats"]):
            lines.append(
                f"| {i} | {row['load_average'][0]:.1f} | "
                + " | ".join(_ms(row[a]["seconds_per_episode"]) for a in algos)
                + " |"
            )
        lines.append("")
    if result["combined"]:
        lines += [
            "## Wall time to the study's common return",
            "",
            f"From `{result['study']}` (`common_return`: the level, and per cell the first logged episode whose mean "
            "over seeds reaches it). Wall time = that episode x this benchmark's seconds per episode (MADDPG's "
            "warm-up episodes at its warm-up rate), compile apart; beside it the seconds the study logged and its "
            "own logged ms/episode (median over its rows past the warm-up), measured at other times beside other "
            "jobs.",
            "",
        ]
        for task, c in result["combined"].items():
            lines += [
                f"### {task}: level {c['level']:.2f}",
                "",
                "| cell | episode reached | wall s to it | + compile s | ratio to MADDPG | ms/episode | "
                "study's logged s | study's ms/episode | note |",
                "|---|---:|---:|---:|---:|---:|---:|---:|---|",
            ]
            for name, r in c["cells"].items():
                notes = []
                if r["study_num_seeds"] not in (None, r["num_seeds"]):
                    notes.append(f"study ran {r['study_num_seeds']} seeds, benchmark {r['num_seeds']}")
                diff = r["config_differences"] or {}
                if diff.get("differ"):
                    notes.append("config differs: " + ", ".join(diff["differ"]))
                if diff.get("added"):
                    notes.append("switches added since the study: " + ", ".join(diff["added"]))
                ratio = "-" if r["wall_ratio_to_maddpg"] is None else f"{r['wall_ratio_to_maddpg']:.2f}"
                lines.append(
                    f"| `{name}` | {_s(r['episode'])} | {_s(r['wall_s'])} | {r['compile_s']:.0f} | {ratio} | "
                    f"{_ms(r['seconds_per_episode'])} | {_s(r['study_seconds'])} | "
                    f"{_ms(r['study_seconds_per_episode'])} | {'; '.join(notes) or '-'} |"
                )
            lines.append("")
    else:
        lines += ["No benchmarked task has cells in the study's results: nothing combined.", ""]
    return "\n".join(lines)
