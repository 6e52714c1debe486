"""The one runner of every study: train and evaluate a run in fresh processes, its lock, resume and provenance, the
worker pool with its memory and disk budget, the queue, and the durable records the reports read.

A study is a spec (its runs and their trainer arguments, levers, the paper's values, its claims) and a report; what
runs them is here. Every trainer and evaluator is a fresh `python -m jaxmarl_pe.<tool>` process with this
checkout's code (PYTHONPATH=src), and every pool worker a fresh `python -m experiments.<study> run --only NAME`.
"""

from __future__ import annotations

import dataclasses
import json
import os
import pathlib
import shutil
import subprocess
import sys
import time
from typing import Callable

import numpy as np

from jaxmarl_pe.algos.learner import family_of
from jaxmarl_pe.atomic import write_json_atomic
from jaxmarl_pe.cli import parse_pairs
from jaxmarl_pe.envs import MAX_STEPS
from jaxmarl_pe.stats import bootstrap_ci  # the studies' 95% interval over seeds: one definition
from jaxmarl_pe.train import STOPPED  # a trainer stopped by SIGTERM/SIGINT at a checkpoint

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"
DISK_MARGIN_GIB = 2.0  # room left on the disk beside a run's checkpoints
OPENAI_RECIPE = "algo=maddpg"  # conf/algo/maddpg.yaml: openai/maddpg's released hyperparameters

__all__ = ["ROOT", "RESULTS", "STOPPED"]


def command_line(study: str, argv: list | None) -> str:
    """The command a report names: `python -m experiments.<study> <argv>` (argv: sys.argv[1:] when None)."""
    return " ".join([f"python -m experiments.{study}"] + (argv if argv is not None else sys.argv[1:]))


def explicit_algo(args: list) -> list:
    """The preset word to add to the trainer arguments `args`: [OPENAI_RECIPE] where they select no `algo=` and
    their teams (`good=`, `adversary=`; maddpg where unnamed) are MADDPG or DDPG, else []. Such a run would take
    conf/train.yaml's default preset, openai's recipe until issue 30 made it `tuned_matd3_bound`; naming the recipe
    keeps the configuration the study's runs were recorded with. A run of another family takes its family's preset
    from its teams (`config.compose`)."""
    pairs, _ = parse_pairs(list(args), ("algo", "good", "adversary"))
    if any(key == "algo" for key, _ in pairs):
        return []
    return [OPENAI_RECIPE] if family_of([value for _, value in pairs] or ["maddpg"]) == "maddpg" else []


def git_head() -> str:
    """The commit this checkout is at."""
    return subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()


def child_env() -> dict:
    """The environment of a trainer or evaluator process: this checkout's code first (PYTHONPATH=src)."""
    return dict(os.environ, PYTHONPATH=str(ROOT / "src"))


def run_trainer(args: list, env: dict) -> int:
    """`python -m jaxmarl_pe.train *args` in ROOT; returns its exit status. A Ctrl-C here reaches the trainer too
    (one process group), which then stops at its next iteration boundary with a checkpoint: so this keeps waiting
    for it instead of killing it, as `subprocess.run` would."""
    proc = subprocess.Popen([sys.executable, "-m", "jaxmarl_pe.train"] + args, env=env, cwd=ROOT)
    while True:
        try:
            return proc.wait()
        except KeyboardInterrupt:
            print(
                "waiting for the trainer to stop at a checkpoint (Ctrl-C again stops it at once)",
                file=sys.stderr,
                flush=True,
            )


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def locked_by_other(d: pathlib.Path) -> bool:
    """Whether a live process other than this one holds `d/.lock` (a run of the study in progress)."""
    try:
        pid = int((d / ".lock").read_text().strip())
    except (FileNotFoundError, ValueError):
        return False
    return pid != os.getpid() and _alive(pid)


def _has_checkpoint(d: pathlib.Path) -> bool:
    return (d / "config.json").exists() and any((d / "checkpoints").glob("*[0-9]"))


def evaluations(actions, episodes: int, seed: int) -> dict:
    """The evaluations of a run, one per action mode: {"eval_<mode>.json": evaluate arguments}."""
    return {f"eval_{a}.json": [f"episodes={episodes}", f"actions={a}", f"seed={seed}"] for a in actions}


def train_and_evaluate(d: pathlib.Path, train_args: list, evals: dict, resume: bool = False) -> None:
    """Train `python -m jaxmarl_pe.train *train_args run_dir=d` unless `d` is trained, then run the missing evaluations.

    A run is trained when `d/provenance.json` exists (written after training, with the commit, whether src/ was
    dirty, the command and the wall time summed over its attempts). A trainer stopped by SIGTERM or SIGINT (exit
    status STOPPED, at a checkpoint) leaves an attempt marked `stopped` and raises SystemExit(STOPPED); the next
    call resumes it when `resume`, else trains it again. An unfinished run directory is resumed from its last
    checkpoint with `resume=d` when `resume` (the run must save its replay buffer, so that the resume is exact),
    else deleted and trained again: the trainer refuses a fresh `run_dir=` that already holds a run, and this
    deletion (of the study's own unfinished run, with no checkpoint and no live lock) is what lets the relaunch
    into `d` pass, with only the study's lock in it. `d/.lock` holds the pid of the process working on `d`;
    RuntimeError if another live process holds it.
    evals: {file name in d: evaluate arguments without run= and out=}; each missing file is evaluated in its own
    process. Every process runs this checkout's code (PYTHONPATH=src).
    """
    env = child_env()
    if locked_by_other(d):
        raise RuntimeError(f"{d} is in use by process {(d / '.lock').read_text().strip()}")
    if not (d / "provenance.json").exists():
        attempts = d / "attempts.jsonl"
        if resume and _has_checkpoint(d):
            args = [f"resume={d}"] + [a for a in train_args if a == "checkpoint_async=false"]  # changes no result
        else:
            if d.exists():
                shutil.rmtree(d)  # an unfinished run of this study: start it again
            # the study runs its own evaluations (`evals`): the trainer's end-of-run evaluation and GIF are skipped
            # (they change no result; a resume takes them from the run's saved config)
            args = train_args + ["eval_episodes=0", "render=false", f"run_dir={d}"]
        d.mkdir(parents=True, exist_ok=True)
        (d / ".lock").write_text(str(os.getpid()))
        commit = git_head()
        dirty = bool(
            subprocess.run(
                ["git", "status", "--porcelain", "src"], capture_output=True, text=True, cwd=ROOT
            ).stdout.strip()
        )
        tic = time.time()
        code = run_trainer(args, env)
        if code not in (0, STOPPED):
            raise subprocess.CalledProcessError(code, ["python", "-m", "jaxmarl_pe.train"] + args)
        with open(attempts, "a") as f:
            f.write(
                json.dumps(
                    {
                        "commit": commit,
                        "dirty_src": dirty,
                        "args": args,
                        "wall_s": time.time() - tic,
                        **({"stopped": True} if code == STOPPED else {}),
                    }
                )
                + "\n"
            )
        if code == STOPPED:
            (d / ".lock").unlink(missing_ok=True)
            print(
                f"{d} stopped at a checkpoint; the same command "
                + ("resumes it" if resume else "trains it again from episode 0 (this study does not resume runs)"),
                file=sys.stderr,
                flush=True,
            )
            raise SystemExit(STOPPED)  # the study ends too, starting nothing more
        rows = [json.loads(line) for line in attempts.read_text().splitlines()]
        write_json_atomic(
            d / "provenance.json",
            {
                "commit": rows[0]["commit"],
                "dirty_src": any(r["dirty_src"] for r in rows),
                "commits": sorted({r["commit"] for r in rows}),
                "command": " ".join(["python -m jaxmarl_pe.train"] + train_args),
                "train_wall_s": sum(r["wall_s"] for r in rows),
                "attempts": len(rows),
            },
        )
    for out, args in evals.items():
        if not (d / out).exists():
            subprocess.run(
                [sys.executable, "-m", "jaxmarl_pe.evaluate", f"run={d}"] + args + [f"out={out}"],
                check=True,
                env=env,
                cwd=ROOT,
                stdout=subprocess.DEVNULL,
            )
    (d / ".lock").unlink(missing_ok=True)


def stat(values) -> dict:
    """{"per_seed", "mean", "ci95"} of one metric over seeds."""
    values = list(values)
    return {"per_seed": values, "mean": float(np.mean(values)), "ci95": bootstrap_ci(values)}


def seed_block(per_seed: dict, keys=None) -> dict:
    """An evaluation's per-seed results as {"seeds": [...], key: stat} for each of `keys` (a callable picks from the
    first seed's keys; None: every key but the raw episode means `raw/...`), seeds in numeric order."""
    seeds = sorted(per_seed, key=int)
    first = per_seed[seeds[0]]
    if keys is None:
        keys = [k for k in first if not k.startswith("raw/")]
    elif callable(keys):
        keys = [k for k in first if keys(k)]
    return {"seeds": [int(s) for s in seeds], **{k: stat(per_seed[s][k] for s in seeds) for k in keys}}


def disk_need_gib(replay_gib: float, d: pathlib.Path) -> float:
    """The disk a run in `d` may still need, in GiB: its peak, KEEP_CHECKPOINTS + 1 checkpoints of at most its
    replay each (orbax writes a new checkpoint before it deletes the oldest kept one; the rest of a checkpoint is
    small, and on disk a replay that is not yet full compresses), plus DISK_MARGIN_GIB, less what `d` holds already
    (a resume has some), and never below the margin. A finished run is pruned to its policies (`drop_replay`)."""
    from jaxmarl_pe.rundir import folder_bytes
    from jaxmarl_pe.train import KEEP_CHECKPOINTS

    peak = (KEEP_CHECKPOINTS + 1) * replay_gib + DISK_MARGIN_GIB
    return max(peak - folder_bytes(d) / 2**30, DISK_MARGIN_GIB)


def free_gib(runs: pathlib.Path) -> float:
    """The free disk under `runs`, in GiB."""
    return shutil.disk_usage(runs).free / 2**30


def no_room(name: str, need: float, free: float, runs: pathlib.Path) -> str:
    """The line a study prints for a run it does not start for lack of disk."""
    return (
        f"[{name}] not started: its checkpoints may need {need:.1f} GiB of disk and {free:.1f} GiB are free "
        f"under {runs}"
    )


def drop_replay(d: pathlib.Path) -> None:
    """Once a finished run is recorded, its checkpoints keep the policies only (`jaxmarl_pe.prune`): nothing reads
    a finished run's replay, and ten seeds of deception N = 4 keep 7.7 GiB of it in each of two checkpoints. Called
    after the record, so the record keeps the config the run trained with (save_buffer=true)."""
    from jaxmarl_pe.prune import drop_replay as drop

    freed = drop(d)
    if freed:
        print(f"{d}: replay dropped from its checkpoints ({freed / 2**30:.2f} GiB freed)", flush=True)


def logged_train_s(d: pathlib.Path) -> float | None:
    """Seconds of training the run logged: the sum over its iterations of env steps (all seeds) / the logged rate.

    It counts every iteration once, also those of attempts that were interrupted and resumed (whose wall time
    provenance.json does not hold), and leaves out compiles and checkpoint writes."""
    path = d / "metrics" / "seed_0.jsonl"
    rows = [json.loads(line) for line in path.read_text().splitlines() if line.strip()] if path.exists() else []
    if not rows or any("sps" not in r for r in rows):
        return None  # no logged rates: a report falls back to provenance's wall time
    seeds = len(list((d / "metrics").glob("seed_*.jsonl")))  # the seeds' log files: one per vmapped seed
    total, last = 0.0, 0
    for row in sorted(rows, key=lambda r: r["episode"]):
        if row["episode"] > last:
            total += (row["episode"] - last) * MAX_STEPS * seeds / row["sps"]
            last = row["episode"]
    return total


def team_curves(d: pathlib.Path) -> dict:
    """A run's logged team returns per seed, for a durable record: {"episodes": [...], "seeds": [...],
    "good": [[per row] per seed], "adversary": [...]} (`episode/reward/<team>`: the mean over the team's agents)."""
    from jaxmarl_pe.logger import read_metrics

    rows = read_metrics(d)
    seeds = sorted(rows)
    return {
        "episodes": [x["episode"] for x in rows[seeds[0]]],
        "seeds": seeds,
        **{team: [[x.get(f"episode/reward/{team}") for x in rows[s]] for s in seeds] for team in ("good", "adversary")},
    }


def write_record(path: pathlib.Path, rec: dict, indent: int | None = None) -> dict:
    """Write a finished run's durable record (committed under experiments/results/<study>_runs/) atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, rec, indent=indent)
    return rec


def read_record(path: pathlib.Path) -> dict | None:
    """A durable record, or None where there is none."""
    return json.loads(path.read_text()) if path.exists() else None


def worker(study: str, *args) -> list:
    """The command of a pool worker: `python -m experiments.<study> *args`, run in ROOT."""
    return [sys.executable, "-m", f"experiments.{study}", *[str(a) for a in args]]


@dataclasses.dataclass
class Pool:
    """How a study's runs go through `run_pool`: each run's worker command, directory, whether it is finished, and
    what it holds while it runs (memory and disk, GiB; 0 where the study does not count them)."""

    command: Callable[[str], list]
    run_dir: Callable[[str], pathlib.Path]
    is_done: Callable[[str], bool]
    memory_gib: Callable[[str], float] = lambda name: 0.0
    disk_gib: Callable[[str], float] = lambda name: 0.0
    note: Callable[[str], str] = lambda name: ""


def run_pool(pool: Pool, runs: pathlib.Path, names: list, workers: int, mem_gib: float = float("inf")) -> tuple:
    """Run `names` in order, up to `workers` worker processes at a time within `mem_gib` (`pool.memory_gib` each)
    and the free disk (`pool.disk_gib` each: a resumed run holds some already); returns (the failed, the stopped).
    A run that does not fit the disk waits for the active runs; with none active it is not started, and counts as
    failed. Each worker's output goes to runs/logs/<name>.log.

    Runs that another live process holds (their `.lock`; an earlier pool's workers, say) count against the
    workers and the memory until they end, and are then picked up here when unfinished. A run whose trainer was
    stopped by a signal at a checkpoint (exit STOPPED) ends the pool: nothing more starts, the active runs go on.
    """
    todo = [n for n in names if not pool.is_done(n)]
    active, failed, stopped = {}, [], []
    log_dir = runs / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    while todo or active:
        for n, (proc, _) in list(active.items()):
            if proc.poll() is not None:
                del active[n]
                if proc.returncode == STOPPED:
                    print(
                        f"[{n}] stopped at a checkpoint; starting nothing more (the same command resumes)", flush=True
                    )
                    stopped.append(n)
                    todo = []
                elif proc.returncode != 0:
                    print(f"[{n}] FAILED (exit {proc.returncode}); log: {log_dir / (n + '.log')}", flush=True)
                    failed.append(n)
        others = [n for n in todo if locked_by_other(pool.run_dir(n))]
        todo = [n for n in todo if n in others or not pool.is_done(n)]
        used = sum(g for _, g in active.values()) + sum(pool.memory_gib(n) for n in others)
        busy = len(active) + len(others)
        promised = 0.0  # disk of the runs started in this pass, not yet written
        for n in [n for n in todo if n not in others]:
            if busy >= workers:
                break
            need = pool.memory_gib(n)
            if busy and used + need > mem_gib:
                continue  # a smaller run may fit beside the active ones
            free = free_gib(runs) - promised
            disk = pool.disk_gib(n)
            if free < disk:
                if busy:
                    continue  # the active runs end, and are pruned, first
                todo.remove(n)
                print(no_room(n, disk, free, runs), flush=True)
                failed.append(n)
                continue
            promised += disk
            todo.remove(n)
            with open(log_dir / f"{n}.log", "a") as log:  # the worker holds its own copy of the descriptor
                proc = subprocess.Popen(pool.command(n), stdout=log, stderr=subprocess.STDOUT, cwd=ROOT)
            active[n] = (proc, need)
            used, busy = used + need, busy + 1
            print(f"[{n}] started ({pool.note(n)}{len(todo)} waiting)", flush=True)
        if not active and todo and all(n in others for n in todo):
            time.sleep(25)  # only other processes' runs are left: wait for them
        time.sleep(5)
    return failed, stopped


def run_queue(path: pathlib.Path, is_done: Callable[[str], bool], command: Callable[[str], list]) -> int:
    """Run the first unfinished name listed in the file `path` as `command(name)`, re-reading the file after each, so
    that names can be added while it runs; each name is tried once. Returns 0 when none is left."""
    tried = set()
    while True:
        todo = [n for n in path.read_text().split() if n not in tried and not is_done(n)]
        if not todo:
            return 0
        tried.add(todo[0])
        subprocess.run(command(todo[0]), cwd=ROOT)
