"""Training throughput of the MAPPO study's cells (issue 33), side by side in one run: its "wall time to a common
return" in comparable seconds.

    python -m benchmarks.mappo_wall_time                       # every task, 10 seeds, 3 repeats
    python -m benchmarks.mappo_wall_time --tasks comm          # one task
    python -m benchmarks.mappo_wall_time --tiny --out /tmp/b   # the plumbing (tests/test_mappo_wall_time.py)

experiments/mappo_study.py reports, per task, the training seconds each cell took to reach a common return, from
the throughput its runs logged. Those runs trained at different times beside other jobs (one was even paused), so
their seconds do not compare. Here each cell of a task runs in this one process with its exact trainer arguments
(`mappo_study.command(name, seeds, episodes)`, a short budget `--episodes`, BUDGET: iterations of 125 episodes),
built as `jaxmarl_pe.train` builds it (`config_from_argv`, `make_train`, `placement.place` over the devices that
`devices=auto` picks) and stepped as its host loop steps it (`update_schedule`, one placed iteration and the
gather of its outputs timed together, as the logged `sps` times them; no logs or checkpoints). Per task:

1. each cell's initial state (`init_s`) and first iteration (compile included); MADDPG then runs its warm-up
   (the first `warmup` = 25,600 transitions per seed, 1,024 episodes: collection only, no update round) up to its
   first iteration that is all updating; `compile_s` = the first iteration less the median of the later
   iterations of the same kind (warm-up ones for MADDPG, steady ones for the PPO cells), with no persistent
   compilation cache (a cold compile; `--compile-cache` keeps the cache);
2. `--repeats` rounds of the cells in turn (mappo, ippo, maddpg, mappo, ...), each running `--measure-episodes`
   (rounded up to whole iterations) from where it stood, so that the machine's load hits every cell alike.
   A repeat's number: its iterations' wall seconds / their episodes = training seconds per episode, every seed
   together (the study's curves count episodes per seed and seconds for all seeds). Reported per cell: the median
   over repeats, the range, and the ratio to MADDPG's (median of the per-repeat ratios, each against the MADDPG
   repeat run beside it).

Then, for every task of the study's results (experiments/results/mappo_study.json, `report()`'s `common_return`:
its level and per cell the first logged episode whose mean over seeds reaches it, or None), the wall time to the
common return = that episode x the benchmark's seconds per episode (`wall_to_level`; MADDPG's warm-up episodes at
its measured warm-up rate), with the compile time apart, beside the seconds the study logged. Results:
benchmarks/results/mappo_wall_time.{json,md} (`_tiny` with --tiny) with the command, commit, machine and every
repeat's numbers. This machine is shared and noisy: compare ratios within one report, not absolute seconds across
reports.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import sys
import time

import numpy as np

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # experiments/ is a top-level folder of the repo, like benchmarks/
    sys.path.insert(0, str(REPO))

from benchmarks import machine_info, write_results  # noqa: E402
from experiments import mappo_study as ms  # noqa: E402

DEFAULT_OUT = pathlib.Path(__file__).parent / "results"
STUDY = REPO / "experiments" / "results" / "mappo_study.json"
# The cap given to mappo_study.command: under 25,000 episodes its log_every is 125, one PPO batch, so every cell
# iterates over 125 episodes (the study's full budgets log every 625-8,000). 100 iterations: room for the warm-up
# and the repeats; the benchmark stops once it has measured.
BUDGET = 12_500
MEASURE_EPISODES = 1000  # per cell and repeat (8 iterations of 125 episodes)
REPEATS = 3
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
# --tiny: the scenario `simple` (the fastest compiles) in place of the task's, 1 seed, 1 repeat, 8x8 networks,
# 25-episode MADDPG iterations whose first two are its warm-up
TINY = {
    "seeds": 1,
    "repeats": 1,
    "episodes": 250,
    "measure_episodes": 1,
    "extra": [
        "scenario=simple",
        "scenario.hidden=[8,8]",
        "batch_size=32",
        "buffer_size=2000",
        "warmup=1250",
        "log_every=25",
    ],
}


def with_overrides(args: list, extra) -> list:
    """`args` (key=value words) with `extra`'s keys replaced in place and new ones appended."""
    new = dict(w.split("=", 1) for w in extra)
    out = [f"{k}={new.pop(k)}" if k in new else w for w in args for k in [w.split("=", 1)[0]]]
    return out + [f"{k}={v}" for k, v in new.items()]


def median(values) -> float:
    return float(np.median(np.asarray(values, float)))


class Cell:
    """One cell's trainer, built and stepped as `jaxmarl_pe.train.train` does, with every iteration timed."""

    def __init__(self, name: str, args: list):
        import jax

        from jaxmarl_pe.cli import config_from_argv
        from jaxmarl_pe.placement import device_count, place
        from jaxmarl_pe.train import make_train

        self.name, self.args = name, list(args)
        self.config = c = config_from_argv(self.args)
        self.on_policy = c.batch_episodes > 0
        tic = time.perf_counter()
        self.placed = place(make_train(c), device_count(c))
        self.runner = jax.block_until_ready(self.placed.init(self.placed.seeds))
        self.init_s = time.perf_counter() - tic
        self.it = 0
        self.log: list = []  # {"kind", "wall_s", "rounds"} of every iteration run

    @property
    def warmup_episodes(self) -> float:
        """Episodes per seed before the first update round (`warmup` transitions of 25-step episodes, over all the
        seed's envs): 0 for an on-policy cell."""
        return 0.0 if self.on_policy else self.config.warmup / 25

    @property
    def steady(self) -> bool:
        """Whether the next iteration runs all its update rounds (a replay learner's starts past the warm-up)."""
        c = self.config
        return self.on_policy or self.it * c.iteration_steps * c.num_envs >= c.warmup

    def step(self) -> dict:
        """Run the next iteration (the host loop's schedule), timed like the logged sps; returns its record."""
        from jaxmarl_pe.train import check_finite, update_schedule

        c = self.config
        if self.it >= c.num_iterations:
            raise ValueError(f"{self.name}: its budget of {c.episodes} episodes is spent; raise --episodes")
        counts = update_schedule(c, self.it * c.iteration_steps * c.num_envs, c.iteration_steps)
        kind = "first" if self.it == 0 else "steady" if self.steady else "warmup" if not counts.sum() else "partial"
        tic = time.perf_counter()
        self.runner, out = self.placed.iteration(self.runner, counts)
        out = self.placed.gather(out)
        wall = time.perf_counter() - tic
        check_finite(out)
        self.it += 1
        rec = {"kind": kind, "wall_s": wall, "rounds": None if self.on_policy else int(counts.sum())}
        self.log.append(rec)
        return rec

    def walls(self, kind: str) -> list:
        return [r["wall_s"] for r in self.log if r["kind"] == kind]


def warm_up(cell: Cell) -> None:
    """The first iteration (compile included), then a replay cell's warm-up up to its first steady iteration."""
    cell.step()
    while not cell.steady:
        cell.step()


def compile_seconds(cell: Cell) -> dict:
    """The first iteration less the median of the later ones of its kind: {compile_s, reference}. MADDPG's first
    iteration is a warm-up one (no update round), a PPO cell's a steady one; with no later iteration of that kind
    compile_s is the first iteration whole (an upper bound, reference None)."""
    first = cell.log[0]
    kind = "steady" if cell.on_policy or first["rounds"] else "warmup"
    later = cell.walls(kind)
    if not later:
        return {"compile_s": first["wall_s"], "reference": None}
    return {"compile_s": max(first["wall_s"] - median(later), 0.0), "reference": kind}


def cell_args(name: str, seeds: int, episodes: int, extra=()) -> list:
    """The trainer's arguments of study cell `name` at the short budget, `extra` overrides replacing its own."""
    return with_overrides(ms.command(name, seeds, episodes), extra)


def run_task(task: str, seeds: int, repeats: int, measure_episodes: int, episodes: int, extra=()) -> dict:
    """Every cell of `task`: built and warmed up in turn, then `repeats` interleaved measurements."""
    cells = {algo: Cell(f"{task}_{algo}", cell_args(f"{task}_{algo}", seeds, episodes, extra)) for algo in ms.ALGOS}
    for algo, cell in cells.items():
        warm_up(cell)
        print(f"[{cell.name}] init {cell.init_s:.1f} s, first iteration {cell.log[0]['wall_s']:.1f} s", flush=True)
    repeats_out = []
    for r in range(repeats):
        row = {"load_average": list(os.getloadavg())}
        for algo, cell in cells.items():
            n = max(1, -(-measure_episodes // cell.config.iteration_episodes))
            walls = [cell.step()["wall_s"] for _ in range(n)]
            episodes_run = n * cell.config.iteration_episodes
            row[algo] = {"seconds_per_episode": sum(walls) / episodes_run, "episodes": episodes_run, "walls_s": walls}
            print(f"[{cell.name}] repeat {r}: {row[algo]['seconds_per_episode'] * 1e3:.2f} ms/episode", flush=True)
        repeats_out.append(row)
    out = {"cells": {}, "repeats": repeats_out}
    for algo, cell in cells.items():
        per = [row[algo]["seconds_per_episode"] for row in repeats_out]
        ratios = [row[algo]["seconds_per_episode"] / row["maddpg"]["seconds_per_episode"] for row in repeats_out]
        c = cell.config
        warm = cell.walls("warmup")
        out["cells"][algo] = {
            "name": cell.name,
            "args": cell.args,
            "config": json.loads(json.dumps(c.to_dict())),
            "num_seeds": c.num_seeds,
            "iteration_episodes": c.iteration_episodes,
            "init_s": cell.init_s,
            "first_iteration_s": cell.log[0]["wall_s"],
            **compile_seconds(cell),
            "warmup_episodes": cell.warmup_episodes,
            "warmup_seconds_per_episode": median(warm) / c.iteration_episodes if warm else None,
            "seconds_per_episode": {"median": median(per), "min": min(per), "max": max(per), "per_repeat": per},
            "env_steps_per_s": 25 * c.num_seeds / median(per),
            "ratio_to_maddpg": {"median": median(ratios), "min": min(ratios), "max": max(ratios), "per_repeat": ratios},
            "iterations": cell.log,
        }
    del cells  # the replay cells' buffers go before the next task's are made
    return out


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
    """The study's own logged seconds per episode: the median over its rows past the first and past the warm-up."""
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


# ------------------------------------------------------------------------------------------------
# Run and report
# ------------------------------------------------------------------------------------------------
def run(
    tasks=tuple(ms.TASKS),
    seeds: int = ms.SEEDS,
    repeats: int = REPEATS,
    measure_episodes: int = MEASURE_EPISODES,
    episodes: int = BUDGET,
    extra=(),
    study_path=STUDY,
    command: str = "",
    tiny: bool = False,
) -> dict:
    """Every task's measurements and their combination with the study's curves, as a JSON-able dict."""
    import jax

    result = {
        "command": command,
        "meta": machine_info(),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compile_cache": bool(jax.config.jax_enable_compilation_cache and jax.config.jax_compilation_cache_dir),
        "tiny": tiny,
        "settings": {
            "tasks": list(tasks),
            "seeds": seeds,
            "repeats": repeats,
            "measure_episodes": measure_episodes,
            "episodes": episodes,
            "extra": list(extra),
        },
        "study": str(pathlib.Path(study_path).resolve().relative_to(REPO))
        if pathlib.Path(study_path).resolve().is_relative_to(REPO)
        else str(study_path),
        "load_average_start": list(os.getloadavg()),
        "tasks": {},
    }
    for task in tasks:
        result["tasks"][task] = run_task(task, seeds, repeats, measure_episodes, episodes, extra)
    result["load_average_end"] = list(os.getloadavg())
    study = json.loads(pathlib.Path(study_path).read_text()) if pathlib.Path(study_path).exists() else {}
    result["combined"] = combine(study, result["tasks"])
    return result


def _ms(v) -> str:
    return "-" if v is None else f"{v * 1e3:.2f}"


def _s(v, digits: int = 0) -> str:
    return "-" if v is None else f"{v:,.{digits}f}"


def markdown(result: dict) -> str:
    """The report: per task the throughput table, every repeat, then the wall time to the study's common return."""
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


def main(argv=None) -> dict:
    """The command line: run, print the report, write <out>/mappo_wall_time{_tiny}.{json,md}."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--tasks", default=",".join(ms.TASKS), help=f"comma-separated, of {list(ms.TASKS)}")
    parser.add_argument("--seeds", type=int, default=None, help=f"vmapped seeds per cell (default {ms.SEEDS})")
    parser.add_argument("--repeats", type=int, default=None, help=f"interleaved rounds (default {REPEATS})")
    parser.add_argument("--measure-episodes", type=int, default=None, help=f"per cell and round ({MEASURE_EPISODES})")
    parser.add_argument("--episodes", type=int, default=None, help=f"the budget cap of the cells' commands ({BUDGET})")
    parser.add_argument("--study", type=pathlib.Path, default=STUDY, help="the study's results JSON")
    parser.add_argument("--compile-cache", action="store_true", help="keep the persistent compilation cache")
    parser.add_argument("--tiny", action="store_true", help="toy sizes: the plumbing, not the speed")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT)
    argv = sys.argv[1:] if argv is None else list(argv)
    args = parser.parse_args(argv)
    tasks = [t for t in args.tasks.split(",") if t]
    bad = [t for t in tasks if t not in ms.TASKS]
    if bad or not tasks:
        parser.error(f"unknown task(s) {bad}; valid: {list(ms.TASKS)}")
    base = TINY if args.tiny else {"seeds": ms.SEEDS, "repeats": REPEATS, "episodes": BUDGET, "extra": []}
    base = {"measure_episodes": MEASURE_EPISODES, **base}
    given = {"seeds": args.seeds, "repeats": args.repeats, "measure_episodes": args.measure_episodes}
    settings = {**base, **{k: v for k, v in given.items() if v is not None}}
    settings["episodes"] = args.episodes or settings["episodes"]
    if settings["episodes"] % ms.PPO_ENVS:
        parser.error(f"--episodes {settings['episodes']} must be a multiple of {ms.PPO_ENVS} (whole PPO batches)")
    if not args.compile_cache:
        import jax

        jax.config.update("jax_enable_compilation_cache", False)  # cold compiles, what a fresh cell waits for
    result = run(
        tasks,
        settings["seeds"],
        settings["repeats"],
        settings["measure_episodes"],
        settings["episodes"],
        settings["extra"],
        args.study,
        " ".join(["python -m benchmarks.mappo_wall_time", *argv]),
        args.tiny,
    )
    report = markdown(result)
    print(report)
    write_results(args.out, "mappo_wall_time" + ("_tiny" if args.tiny else ""), result, report)
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
