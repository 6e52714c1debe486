"""What the experiment studies share: train-then-evaluate one run in fresh processes, and the bootstrap interval."""
from __future__ import annotations

import json
import os
import pathlib
import shutil
import subprocess
import sys
import time

import numpy as np

ROOT = pathlib.Path(__file__).resolve().parents[1]


def bootstrap_ci(values, n: int = 10000, seed: int = 0) -> tuple[float, float]:
    """95% percentile bootstrap interval of the mean over seeds. values: [S]."""
    values = np.asarray(values, float)
    rng = np.random.default_rng(seed)
    means = values[rng.integers(0, len(values), (n, len(values)))].mean(1)
    return float(np.percentile(means, 2.5)), float(np.percentile(means, 97.5))


def train_and_evaluate(d: pathlib.Path, train_args: list, evals: dict) -> None:
    """Train `python -m jaxmarl_pe.train *train_args run_dir=d` unless `d` is trained, then run the missing evaluations.

    A run is trained when `d/provenance.json` exists (written after training, with the commit, whether src/ was
    dirty, the command and the wall time); an unfinished run directory is deleted and trained again.
    evals: {file name in d: evaluate arguments without run= and out=}; each missing file is evaluated in its own
    process. Every process runs this checkout's code (PYTHONPATH=src).
    """
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    if not (d / "provenance.json").exists():
        if d.exists():
            shutil.rmtree(d)  # an unfinished run of this study: start it again
        commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
        dirty = bool(subprocess.run(["git", "status", "--porcelain", "src"], capture_output=True, text=True,
                                    cwd=ROOT).stdout.strip())
        tic = time.time()
        subprocess.run([sys.executable, "-m", "jaxmarl_pe.train"] + train_args + [f"run_dir={d}"], check=True,
                       env=env, cwd=ROOT)
        (d / "provenance.json").write_text(json.dumps(
            {"commit": commit, "dirty_src": dirty, "command": " ".join(["python -m jaxmarl_pe.train"] + train_args),
             "train_wall_s": time.time() - tic}, indent=2))
    for out, args in evals.items():
        if not (d / out).exists():
            subprocess.run([sys.executable, "-m", "jaxmarl_pe.evaluate", f"run={d}"] + args + [f"out={out}"],
                           check=True, env=env, cwd=ROOT, stdout=subprocess.DEVNULL)
