"""What the experiment studies share: train-then-evaluate one run in fresh processes, and the bootstrap interval."""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

ROOT = pathlib.Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))  # this checkout's jaxmarl_pe, as the runs' PYTHONPATH=src

from jaxmarl_pe.evaluate import bootstrap_ci  # noqa: E402,F401  (the studies' 95% interval over seeds: one definition)
from jaxmarl_pe.envs import MAX_STEPS  # noqa: E402
from jaxmarl_pe.train import STOPPED  # noqa: E402  (a trainer stopped by SIGTERM/SIGINT at a checkpoint)


def run_trainer(args: list, env: dict) -> int:
    """`python -m jaxmarl_pe.train *args` in ROOT; returns its exit status. A Ctrl-C here reaches the trainer too
    (one process group), which then stops at its next iteration boundary with a checkpoint: so this keeps waiting
    for it instead of killing it, as `subprocess.run` would."""
    proc = subprocess.Popen([sys.executable, "-m", "jaxmarl_pe.train"] + args, env=env, cwd=ROOT)
    while True:
        try:
            return proc.wait()
        except KeyboardInterrupt:
            print("waiting for the trainer to stop at a checkpoint (Ctrl-C again stops it at once)", file=sys.stderr,
                  flush=True)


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
    lock = d / ".lock"
    try:
        pid = int(lock.read_text().strip())
    except (FileNotFoundError, ValueError):
        return False
    return pid != os.getpid() and _alive(pid)


def _has_checkpoint(d: pathlib.Path) -> bool:
    return (d / "config.json").exists() and any((d / "checkpoints").glob("*[0-9]"))


def train_and_evaluate(d: pathlib.Path, train_args: list, evals: dict, resume: bool = False) -> None:
    """Train `python -m jaxmarl_pe.train *train_args run_dir=d` unless `d` is trained, then run the missing evaluations.

    A run is trained when `d/provenance.json` exists (written after training, with the commit, whether src/ was
    dirty, the command and the wall time summed over its attempts). A trainer stopped by SIGTERM or SIGINT (exit
    status STOPPED, at a checkpoint) leaves an attempt marked `stopped` and raises SystemExit(STOPPED); the next
    call resumes it when `resume`, else trains it again. An unfinished run directory is resumed from
    its last checkpoint with `resume=d` when `resume` (the run must save its replay buffer, so that the resume is
    exact), else deleted and trained again: the trainer refuses a fresh `run_dir=` that already holds a run, and
    this deletion (of the study's own unfinished run, with no checkpoint and no live lock) is what lets the
    relaunch into `d` pass, with only the study's lock in it. `d/.lock` holds the pid of the process working on `d`; RuntimeError
    if another live process holds it.
    evals: {file name in d: evaluate arguments without run= and out=}; each missing file is evaluated in its own
    process. Every process runs this checkout's code (PYTHONPATH=src).
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    if locked_by_other(d):
        raise RuntimeError(f"{d} is in use by process {(d / '.lock').read_text().strip()}")
    if not (d / "provenance.json").exists():
        attempts = d / "attempts.jsonl"
        if resume and _has_checkpoint(d):
            args = [f"resume={d}"] + [a for a in train_args if a == "checkpoint_async=false"]  # changes no result
        else:
            if d.exists():
                shutil.rmtree(d)  # an unfinished run of this study: start it again
            args = train_args + [f"run_dir={d}"]
        d.mkdir(parents=True, exist_ok=True)
        (d / ".lock").write_text(str(os.getpid()))
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "src"], capture_output=True, text=True,
                                    cwd=ROOT).stdout.strip())
        tic = time.time()
        code = run_trainer(args, env)
        if code not in (0, STOPPED):
            raise subprocess.CalledProcessError(code, ["python", "-m", "jaxmarl_pe.train"] + args)
        with open(attempts, "a") as f:
            f.write(json.dumps({"commit": commit, "dirty_src": dirty, "args": args, "wall_s": time.time() - tic,
                                **({"stopped": True} if code == STOPPED else {})}) + "\n")
        if code == STOPPED:
            (d / ".lock").unlink(missing_ok=True)
            print(f"{d} stopped at a checkpoint; the same command " + (
                "resumes it" if resume else "trains it again from episode 0 (this study does not resume runs)"),
                file=sys.stderr, flush=True)
            raise SystemExit(STOPPED)  # the study ends too, starting nothing more
        rows = [json.loads(line) for line in attempts.read_text().splitlines()]
        (d / "provenance.json").write_text(json.dumps(
            {"commit": rows[0]["commit"], "dirty_src": any(r["dirty_src"] for r in rows),
             "commits": sorted({r["commit"] for r in rows}),
             "command": " ".join(["python -m jaxmarl_pe.train"] + train_args),
             "train_wall_s": sum(r["wall_s"] for r in rows), "attempts": len(rows)}, indent=2))
    for out, args in evals.items():
        if not (d / out).exists():
            subprocess.run([sys.executable, "-m", "jaxmarl_pe.evaluate", f"run={d}"] + args + [f"out={out}"],
                           check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
    (d / ".lock").unlink(missing_ok=True)


DISK_MARGIN_GIB = 2.0  # room left on the disk beside a run's checkpoints


def disk_need_gib(replay_gib: float, d: pathlib.Path) -> float:
    """The disk a run in `d` may still need, in GiB: its peak, KEEP_CHECKPOINTS + 1 checkpoints of at most its
    replay each (orbax writes a new checkpoint before it deletes the oldest kept one; the rest of a checkpoint is
    small, and on disk a replay that is not yet full compresses), plus DISK_MARGIN_GIB, less what `d` holds already
    (a resume has some), and never below the margin. A finished run is pruned to its policies (`drop_replay`)."""
    from jaxmarl_pe.rundir import folder_bytes
    from jaxmarl_pe.train import KEEP_CHECKPOINTS

    peak = (KEEP_CHECKPOINTS + 1) * replay_gib + DISK_MARGIN_GIB
    return max(peak - folder_bytes(d) / 2**30, DISK_MARGIN_GIB)


def drop_replay(d: pathlib.Path) -> None:
    """Once a finished run is recorded, its checkpoints keep the policies only (`jaxmarl_pe.prune`): nothing reads
    a finished run's replay, and ten seeds of deception N = 4 keep 7.7 GiB of it in each of two checkpoints. Called
    after the record, so the record keeps the config the run trained with (save_buffer=true)."""
    from jaxmarl_pe.prune import drop_replay as drop

    freed = drop(d)
    if freed:
        print(f"{d}: replay dropped from its checkpoints ({freed / 2**30:.2f} GiB freed)", flush=True)


def minmax(values) -> list:
    """Fig. 3's 0-1 normalisation of one environment's four pairing scores: (v - min) / (max - min), all 0 when
    they are equal."""
    import numpy as np

    v = np.asarray(values, dtype=float)
    return ((v - v.min()) / max(v.max() - v.min(), 1e-9)).tolist()


def normalised_bars(ax, groups: list, xticks: list) -> None:
    """Fig. 3's bars on `ax`: groups [(label, ours_norm [4], paper_norm [4])], one bar per pairing and group
    side by side, and a black mark at the paper's normalised value on each."""
    import numpy as np

    width = 0.8 / len(groups)
    for i, (label, ours, paper) in enumerate(groups):
        x = np.arange(len(xticks)) + (i - (len(groups) - 1) / 2) * width
        ax.bar(x, ours, width, label=label)
        ax.scatter(x, paper, marker="_", s=160, color="black", zorder=3,
                   label="paper (same normalisation)" if i == 0 else None)
    ax.set_xticks(range(len(xticks)), xticks)
    ax.set_ylabel("0-1 normalised score (agent v adversary)")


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
    return {"episodes": [x["episode"] for x in rows[seeds[0]]], "seeds": seeds,
            **{team: [[x.get(f"episode/reward/{team}") for x in rows[s]] for s in seeds] for team in ("good", "adversary")}}
