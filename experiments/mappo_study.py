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

The ablation (`ABLATION`): the comm and reference PPO cells with openai's MLP in place of on-policy's network,
comm's MAPPO with each half of it alone, and comm's MADDPG under `tuned`, the Table 1 preset.

Each cell trains `python -m jaxmarl_pe.train ... num_seeds=10` (seeds 0..9, in one program) and evaluates its last
checkpoint over 1000 episodes per seed with stochastic and with deterministic actions (evaluation seed 12345). Its
durable record (command, config, provenance, training curve, every seed's evaluation) then goes to
<results>/mappo_runs/<cell>.json, to be committed; `run` skips a cell with a record, so it resumes where it stopped,
and to run a cell again remove its record and its run directory. Within a cell, a spread cell (hours) also
checkpoints every tenth of its budget, a reference cell every sixth, a MADDPG one with its replay, and resumes exactly
from its last checkpoint; a communication cell stopped mid-training starts again. `report`
(experiments/mappo_report.py) writes <results>/mappo_study.{json,md} and the figures mappo_study_curves.png (team
return against episodes and against training wall time) and mappo_study_metrics.png from the records (recording
first any finished cell of --runs that has none): per cell every seed's value, the mean and a 95% bootstrap
interval, the metrics of Tables 1 and 2 (`jaxmarl_pe.evaluate`), the paper values where there are any, and the wall
time to a common return.
"""

from __future__ import annotations

import argparse
import dataclasses
import pathlib
import subprocess
import sys

from experiments import runner
from experiments.runner import ROOT, train_and_evaluate

RESULTS = runner.RESULTS
BENCHMARK = ROOT / "benchmarks" / "results" / "mappo_wall_time.json"  # the cells' training rates side by side
SEEDS, EVAL_EPISODES, EVAL_SEED = 10, 1000, 12345
MADDPG_PRESET = "tuned_matd3_bound"  # the MADDPG side: the trainer's default preset (issue 30)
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
# The ablation, named <cell>+<variant>: PPO cells with parts of on-policy's network turned off (conf/algo/ippo.yaml:
# orthogonal weights with the policy head at gain 0.01, and LayerNorm on the input and after each hidden layer), and
# MADDPG cells under another preset. They stand in their own section of the report, outside the main tables, the
# common return and the figures. openai_mlp is the network the PPO cells had before the switches existed (commit
# e229f7b and earlier); tuned is the Table 1 preset, the MADDPG side of the study until 2026-12-25.
VARIANTS = {
    "openai_mlp": ("algo.orthogonal=false", "algo.layer_norm=false"),
    "orthogonal_only": ("algo.layer_norm=false",),
    "layer_norm_only": ("algo.orthogonal=false",),
    "tuned": ("algo=tuned",),  # a MADDPG cell's preset in place of MADDPG_PRESET
}
ABLATION = {
    "comm_mappo": ("openai_mlp", "orthogonal_only", "layer_norm_only"),
    "comm_ippo": ("openai_mlp",),
    "comm_maddpg": ("tuned",),
    "reference_mappo": ("openai_mlp",),
    "reference_ippo": ("openai_mlp",),
}
RECORDS = "mappo_runs"  # <results>/mappo_runs/<cell>.json: each finished cell's durable record, which `report` reads


def cells() -> dict:
    """{name: (task, algo)} of every cell, task by task, then the ablation's (`ABLATION`)."""
    main = {f"{t}_{a}": (t, a) for t in TASKS for a in ALGOS}
    return main | {f"{n}+{v}": main[n] for n, vs in ABLATION.items() for v in vs}


def is_ablation(name: str) -> bool:
    """Whether a cell is one of the ablation's (<cell>+<variant>)."""
    return "+" in name


def command(name: str, seeds: int, episodes: int | None, maddpg_episodes: int | None = None) -> list:
    """The trainer's arguments of a cell (no run_dir=). episodes: a cap on the task's budget (smoke tests);
    maddpg_episodes: a cap on the MADDPG cells' alone. A task of one checkpoint saves it at the end, without the
    replay; one of `checkpoints` > 1 saves every budget / checkpoints episodes (whole PPO batches), a MADDPG cell
    with its replay, so that `run_cell` resumes it exactly."""
    task_name, algo = cells()[name]
    variant = VARIANTS[name.split("+")[1]] if is_ablation(name) else ()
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
    if algo == "maddpg":  # a variant names its own preset
        return args + (list(variant) or [f"algo={MADDPG_PRESET}"])
    return args + [
        f"good={algo}",
        f"num_envs={PPO_ENVS}",
        f"algo.epochs={task.ppo_epochs}",
        f"scenario.hidden={PPO_HIDDEN}",
        *variant,
    ]


def record_path(results: pathlib.Path, name: str) -> pathlib.Path:
    """Where a finished cell's durable record lies: <results>/mappo_runs/<name>.json."""
    return results / RECORDS / f"{name}.json"


def is_done(runs: pathlib.Path, name: str) -> bool:
    """Whether the cell's run directory holds every evaluation."""
    return all((runs / name / f"eval_{a}.json").exists() for a in EVAL_ACTIONS)


def run_cell(runs: pathlib.Path, name: str, args: list, eval_episodes: int) -> None:
    """Train (unless trained) and evaluate (what is missing) one cell in fresh processes; args: `command`'s. A cell
    of a task with `checkpoints` > 1 resumes from its last checkpoint; the others start again."""
    resume = TASKS[cells()[name][0]].checkpoints > 1
    train_and_evaluate(runs / name, args, runner.evaluations(EVAL_ACTIONS, eval_episodes, EVAL_SEED), resume=resume)
    print(f"[{name}] finished", flush=True)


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
        from experiments.mappo_report import record  # it imports this module

        for n in names:
            if record_path(results, n).exists():
                print(f"[{n}] recorded in {record_path(results, n)}: skipped", flush=True)
                continue
            try:
                run_cell(runs, n, command(n, args.seeds, args.episodes, args.maddpg_episodes), args.eval_episodes)
            except subprocess.CalledProcessError as err:  # keep going; the cell stays unfinished
                print(f"[{n}] FAILED: {err}", flush=True)
                failed.append(n)
                continue
            record(runs, results, n)
    if args.action in ("report", "all"):
        from experiments.mappo_report import report  # it imports this module

        report(runs, results, command_line)
    if failed:
        print(f"failed cells: {failed}", file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
