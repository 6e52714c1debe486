"""The MAPPO study (issue 33): MAPPO and IPPO against MADDPG on the MAPPO paper's MPE tasks, 10 vmapped seeds each.

    python -m experiments.mappo_study all                                         # train, evaluate, report
    python -m experiments.mappo_study run [--only a,b] [--runs runs/mappo_study]  # train + evaluate
    python -m experiments.mappo_study report [--runs ...] [--results DIR]         # tables + figures
    python -m experiments.mappo_study list                                        # the cells and their commands
    smoke test: ... all --seeds 2 --episodes 1250 --eval-episodes 100 --runs /tmp/r --results /tmp/out
    (1250 episodes: MADDPG passes its warm-up of 25,600 transitions)

Cells: cooperative communication (simple_speaker_listener), cooperative navigation (simple_spread, N = 3) and
simple_reference, the MAPPO paper's MPE tasks, each with good=mappo, good=ippo (conf/algo/mappo.yaml, ippo.yaml) and
MADDPG under MADDPG_PRESET. Budgets: the MAPPO paper's environment steps per task (on-policy's train_mpe_comm.sh,
train_mpe_spread.sh and train_mpe_reference.sh: 2M, 20M and 3M steps of 25-step episodes), the same for all three
algorithms unless `--maddpg-episodes` caps MADDPG's. Estimated on this 2-core machine beside other jobs, 10 seeds:
MAPPO and IPPO about 0.3 h (comm), 3.5 h (spread) and 0.5 h (reference) each, from the smoke run's throughput;
MADDPG about 0.3 h, 25 h and 0.5 h, scaled from the Table 1 and appendix runs (spread: 2,040 s for 3 seeds x
60,000 episodes). PPO cells run 125 envs (one batch per vectorized collection), 2x64 MLPs (on-policy's hidden_size
64) and the scripts' epochs (10 on spread, 15 on the others); MADDPG keeps its protocol (1 env, the scenario's width).

Each cell trains `python -m jaxmarl_pe.train ... num_seeds=10` (seeds 0..9, in one program) and evaluates its last
checkpoint over 1000 episodes per seed with stochastic and with deterministic actions (evaluation seed 12345). A
cell whose evaluations exist is skipped, so `run` resumes where it stopped. A spread cell (hours) also checkpoints
every tenth of its budget, a reference cell every sixth, a MADDPG one with its replay, and resumes exactly from its
last checkpoint; a communication cell stopped mid-training starts again. `report` writes
<results>/mappo_study.{json,md} and the figures mappo_study_curves.png (team return against episodes and against
training wall time) and mappo_study_metrics.png: per cell every seed's value, the mean and a 95% bootstrap interval,
the metrics of Tables 1 and 2 (`jaxmarl_pe.evaluate`), the paper values where there are any, and the wall time to
a common return.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import subprocess
import sys

import numpy as np

from experiments import runner
from experiments.figures import pyplot
from experiments.runner import ROOT, stat, train_and_evaluate
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic, write_text_atomic

RESULTS = runner.RESULTS
BENCHMARK = ROOT / "benchmarks" / "results" / "mappo_wall_time.json"  # the cells' training rates side by side
SEEDS, EVAL_EPISODES, EVAL_SEED = 10, 1000, 12345
MADDPG_PRESET = "tuned"  # the MADDPG side: the current best preset (conf/algo/tuned.yaml)
PPO_ENVS, PPO_HIDDEN = 125, 64  # a PPO cell's envs (= its preset's batch_episodes) and MLP width
EVAL_ACTIONS = ("stochastic", "deterministic")
ALGOS = ("mappo", "ippo", "maddpg")


@dataclasses.dataclass(frozen=True)
class Task:
    """One MPE task of the MAPPO paper: its scenario, budget, PPO epochs and the metrics reported."""

    scenario: str
    overrides: tuple
    episodes: int  # the MAPPO paper's budget: environment steps / 25
    ppo_epochs: int  # on-policy's --ppo_epoch for the task
    metrics: tuple  # the evaluation metrics reported (Table 1 / Table 2 / the scenario's)
    table: str  # the MADDPG paper's table that reports the task, or ""
    checkpoints: int = 1  # checkpoints over the budget; > 1: the cell resumes from its last one (see `command`)


TASKS = {
    "comm": Task(
        "simple_speaker_listener",
        (),
        80_000,
        15,
        ("target_reach_pct", "avg_dist_sq", "avg_dist", "goal_nearest_pct"),
        "Table 1",
    ),
    "spread": Task(
        "simple_spread",
        ("scenario.env.N=3",),
        800_000,
        10,
        ("avg_dist", "collisions_per_episode", "final_avg_dist", "occupied_landmarks"),
        "Table 2",
        10,  # hours per cell: a stopped study resumes it from its last tenth
    ),
    # MADDPG's 10 seeds take 30-40 min on 2 quiet cores, and a stopped cell of one checkpoint starts again: a
    # study stopped mid-cell resumes it from its last sixth (the PPO cells, finished, keep their records' commands)
    "reference": Task("simple_reference", (), 120_000, 15, ("final_dist",), "", 6),
}
# The MADDPG paper's values (Lowe et al. 2017, Tables 1 and 2), beside our MADDPG cells. Table 1's "average distance"
# is most likely the mean final d^2 (see jaxmarl_pe.evaluate), so it stands beside avg_dist_sq.
PAPER_MADDPG = {
    "comm": {"target_reach_pct": 84.0, "avg_dist_sq": 0.133},
    "spread": {"avg_dist": 1.767, "collisions_per_episode": 0.209},
}
# The MAPPO paper (Yu et al. 2022) gives its MPE results as learning curves of the episode reward (its Fig. 2); no
# table of values was found, so nothing is transcribed. A value from it goes in as {task: {metric: value}}.
PAPER_MAPPO: dict = {}
BASE = ["progress=false", "tensorboard=false", "seed=0"]


def cells() -> dict:
    """{name: (task, algo)} of every cell, task by task."""
    return {f"{t}_{a}": (t, a) for t in TASKS for a in ALGOS}


def command(name: str, seeds: int, episodes: int | None, maddpg_episodes: int | None = None) -> list:
    """The trainer's arguments of a cell (no run_dir=). episodes: a cap on the task's budget (smoke tests);
    maddpg_episodes: a cap on the MADDPG cells' alone. A task of one checkpoint saves it at the end, without the
    replay; one of `checkpoints` > 1 saves every budget / checkpoints episodes (whole PPO batches), a MADDPG cell
    with its replay, so that `run_cell` resumes it exactly."""
    task_name, algo = cells()[name]
    task = TASKS[task_name]
    cap = min(c for c in (episodes, maddpg_episodes if algo == "maddpg" else None, task.episodes) if c)
    budget = min(task.episodes, cap)
    log_every = max(PPO_ENVS, budget // 100 // PPO_ENVS * PPO_ENVS)  # about 100 logged iterations
    every = budget if task.checkpoints == 1 else max(PPO_ENVS, budget // task.checkpoints // PPO_ENVS * PPO_ENVS)
    args = BASE[:2] + [f"save_buffer={str(task.checkpoints > 1).lower()}"] + BASE[2:]
    args += [
        f"scenario={task.scenario}",
        *task.overrides,
        f"num_seeds={seeds}",
        f"episodes={budget}",
        f"checkpoint_every={every}",
        f"log_every={log_every}",
    ]
    if algo == "maddpg":
        return args + [f"algo={MADDPG_PRESET}"]
    return args + [
        f"good={algo}",
        f"num_envs={PPO_ENVS}",
        f"algo.epochs={task.ppo_epochs}",
        f"scenario.hidden={PPO_HIDDEN}",
    ]


def is_done(runs: pathlib.Path, name: str) -> bool:
    """Whether the cell's run directory holds every evaluation."""
    return all((runs / name / f"eval_{a}.json").exists() for a in EVAL_ACTIONS)


def run_cell(runs: pathlib.Path, name: str, args: list, eval_episodes: int) -> None:
    """Train (unless trained) and evaluate (what is missing) one cell in fresh processes; args: `command`'s. A cell
    of a task with `checkpoints` > 1 resumes from its last checkpoint; the others start again."""
    resume = TASKS[cells()[name][0]].checkpoints > 1
    train_and_evaluate(runs / name, args, runner.evaluations(EVAL_ACTIONS, eval_episodes, EVAL_SEED), resume=resume)
    print(f"[{name}] finished", flush=True)


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------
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
    task_name, algo = cells()[name]
    d = runs / name
    out = {
        "task": task_name,
        "algo": algo,
        "config": json.loads((d / "config.json").read_text()),
        "provenance": json.loads((d / "provenance.json").read_text()),
        "curve": curve(d),
    }
    for actions in EVAL_ACTIONS:
        ev = json.loads((d / f"eval_{actions}.json").read_text())
        seeds = sorted(ev["per_seed"], key=int)
        agents = [k for k in ev["per_seed"][seeds[0]] if k.startswith("reward/")]
        block = {"seeds": [int(s) for s in seeds]}
        for k in TASKS[task_name].metrics + ("return",):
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


def benchmark_wall_time(common: dict, summaries: dict, path: pathlib.Path = BENCHMARK) -> dict | None:
    """Wall time to each task's common return at the training rates `benchmarks/mappo_wall_time.py` measured side
    by side (its results JSON at `path`; None without one): {source, commit, date, load_average, combined:
    {task: {level, cells: {name: {episode, wall_s, compile_s, wall_ratio_to_maddpg, ...}}}}}, the episodes
    reached taken from this report's own `common`."""
    if not path.exists():
        return None
    from benchmarks.mappo_wall_time import combine  # it imports this module

    bench = json.loads(path.read_text())
    return {
        "source": str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path),
        "commit": bench["meta"]["git_commit"],
        "date": bench["meta"]["date"],
        "load_average": [bench.get("load_average_start"), bench.get("load_average_end")],
        "combined": combine({"common_return": common, "cells": summaries}, bench["tasks"]),
    }


def report(runs: pathlib.Path, results: pathlib.Path, command_line: str) -> None:
    """mappo_study.{json,md} and its two figures from the finished cells' run directories."""
    plt = pyplot()
    done = [n for n in cells() if is_done(runs, n)]
    if not done:
        print(f"no finished cell under {runs}: the results stay as they are")
        return
    summaries = {n: summary(runs, n) for n in done}
    common = {}
    for t in TASKS:  # the common return: the lowest final return of the task's cells, which every cell reaches
        names = [n for n in done if summaries[n]["task"] == t]
        if names:
            level = min(final_return(summaries[n]["curve"]) for n in names)
            common[t] = {"level": level, "cells": {n: time_to(summaries[n]["curve"], level) for n in names}}
    bench = benchmark_wall_time(common, summaries)
    results.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": command_line,
        "protocol": {
            "tasks": {t: dataclasses.asdict(task) for t, task in TASKS.items()},
            "maddpg_preset": MADDPG_PRESET,
            "ppo_envs": PPO_ENVS,
            "ppo_hidden": PPO_HIDDEN,
            "eval_episodes": EVAL_EPISODES,
            "eval_seed": EVAL_SEED,
        },
        "paper_maddpg": PAPER_MADDPG,
        "paper_mappo": PAPER_MAPPO,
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
        f"{EVAL_SEED}). Each "
        "value: the mean over seeds [95% bootstrap interval]; every seed's value is in `mappo_study.json`. "
        f"MADDPG: `algo={MADDPG_PRESET}`; MAPPO / IPPO: conf/algo/mappo.yaml / ippo.yaml, {PPO_ENVS} envs, "
        f"2x{PPO_HIDDEN} MLPs. Return: the good team's mean episode return (evaluation).",
        "",
        "Paper values: the MADDPG paper's Tables 1 and 2 beside our MADDPG cells. The MAPPO paper's MPE results "
        "are learning curves of the episode reward (its Fig. 2; no table of values was found), so no MAPPO or "
        "IPPO value stands beside ours.",
        "",
    ]
    for t, task in TASKS.items():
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
            paper = (PAPER_MADDPG if s["algo"] == "maddpg" else PAPER_MAPPO).get(t, {})
            for actions in EVAL_ACTIONS:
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
            wall = f"{b['wall_s']:.0f} (+{b['compile_s']:.0f})" if b.get("wall_s") is not None else "-"
            ratio = f"{b['wall_ratio_to_maddpg']:.1f}" if b.get("wall_ratio_to_maddpg") is not None else "-"
            lines.append(
                f"| `{n}` | {reached[0]} | {reached[1]} | {cv['seconds'][-1]:.0f} | {final_return(cv):.2f} "
                f"| {wall} | {ratio} |"
            )
        lines.append("")
    lines += ["Commands:", ""] + [
        f"- `{n}`: `{summaries[n]['provenance']['command']}` (commit {summaries[n]['provenance']['commit'][:7]})"
        for n in done
    ]
    write_text_atomic(results / "mappo_study.md", "\n".join(lines) + "\n")

    tasks = [t for t in TASKS if t in common]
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
            axes[i, j].set_title(f"{t}: {TASKS[t].scenario}", fontsize=9), axes[i, j].legend(fontsize=7)
    fig.tight_layout(), savefig_atomic(fig, results / "mappo_study_curves.png", dpi=110)
    plt.close(fig)
    metrics = [(t, k) for t in tasks for k in TASKS[t].metrics[:2] + ("return",)]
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
            paper = PAPER_MADDPG.get(t, {}).get(k) if summaries[n]["algo"] == "maddpg" else None
            if paper is not None:
                ax.scatter([x + 0.3], [paper], marker="_", s=200, color="C3", zorder=3)
        ax.set_xticks(range(len(names)), [summaries[n]["algo"] for n in names], fontsize=7)
        ax.set_title(f"{t}: {k}", fontsize=8)
    fig.tight_layout(), savefig_atomic(fig, results / "mappo_study_metrics.png", dpi=110)
    plt.close(fig)
    print(f"wrote {results}/mappo_study.{{json,md}} and mappo_study_{{curves,metrics}}.png ({len(done)} cells)")


def main(argv=None) -> int:
    """The command line: all, run, report or list."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=["all", "run", "report", "list"])
    parser.add_argument("--only", default="", help="comma-separated cell names (default: all)")
    parser.add_argument("--runs", default=str(ROOT / "runs" / "mappo_study"))
    parser.add_argument("--results", default=str(RESULTS), help="where the report goes")
    parser.add_argument("--seeds", type=int, default=SEEDS, help="training seeds per cell (vmapped)")
    parser.add_argument("--episodes", type=int, default=None, help="cap every budget (a smoke test: fewer)")
    parser.add_argument(
        "--maddpg-episodes",
        type=int,
        default=None,
        help="cap the MADDPG cells' budgets alone (spread's 800,000 episodes take about a day)",
    )
    parser.add_argument("--eval-episodes", type=int, default=EVAL_EPISODES)
    args = parser.parse_args(argv)
    names = [n for n in args.only.split(",") if n] or list(cells())
    bad = [n for n in names if n not in cells()]
    if bad:
        print(f"error: unknown cell(s) {bad}; valid: {list(cells())}", file=sys.stderr)
        return 2
    if args.episodes is not None and (args.episodes < 1 or args.episodes % PPO_ENVS):
        print(
            f"error: --episodes {args.episodes} must be a positive multiple of {PPO_ENVS} (whole PPO batches)",
            file=sys.stderr,
        )
        return 2
    runs, results = pathlib.Path(args.runs), pathlib.Path(args.results)
    command_line = runner.command_line("mappo_study", argv)
    if args.action == "list":
        for n in names:
            words = command(n, args.seeds, args.episodes, args.maddpg_episodes)
            print(f"{n}: python -m jaxmarl_pe.train {' '.join(words)}")
        return 0
    failed = []
    if args.action in ("run", "all"):
        for n in names:
            try:
                run_cell(runs, n, command(n, args.seeds, args.episodes, args.maddpg_episodes), args.eval_episodes)
            except subprocess.CalledProcessError as err:  # keep going; the cell stays unfinished
                print(f"[{n}] FAILED: {err}", flush=True)
                failed.append(n)
    if args.action in ("report", "all"):
        report(runs, results, command_line)
    if failed:
        print(f"failed cells: {failed}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
