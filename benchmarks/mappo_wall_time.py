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
its measured warm-up rate), with the compile time apart, beside the seconds the study logged (that combination and
the markdown report: benchmarks/mappo_wall_time_report.py). Results:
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

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # experiments/ is a top-level folder of the repo, like benchmarks/
    sys.path.insert(0, str(REPO))

from benchmarks import machine_info, write_results  # noqa: E402
from benchmarks.mappo_wall_time_report import combine, markdown, median  # noqa: E402
from experiments import mappo_study as ms  # noqa: E402

DEFAULT_OUT = pathlib.Path(__file__).parent / "results"
STUDY = REPO / "experiments" / "results" / "mappo_study.json"
# The cap given to mappo_study.command: under 25,000 episodes its log_every is 125, one PPO batch, so every cell
# iterates over 125 episodes (the study's full budgets log every 625-8,000). 100 iterations: room for the warm-up
# and the repeats; the benchmark stops once it has measured.
BUDGET = 12_500
MEASURE_EPISODES = 1000  # per cell and repeat (8 iterations of 125 episodes)
REPEATS = 3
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
        """The wall seconds (floats) of the iterations run so far whose kind is `kind`."""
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
# Run (the report: benchmarks/mappo_wall_time_report.py)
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
