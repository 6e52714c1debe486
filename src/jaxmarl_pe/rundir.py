"""Run directories: where a training run writes, and the rule that no run writes into another's.

A fresh run never writes into a directory that already holds a run (any of `RUN_FILES`): `run_dir=<such a dir>`
is refused, and `resume=<dir>` is the only way to continue one. A default name (no run_dir=) that is already
taken gets a suffix -2, -3, ... An empty directory, or one holding only other files (a study's lock), is used
as it is. JSON files are written atomically (`write_json_atomic`, from `jaxmarl_pe.atomic`).
"""

from __future__ import annotations

import datetime
import pathlib

from jaxmarl_pe.atomic import write_json_atomic
from jaxmarl_pe.config import TrainConfig

__all__ = [
    "RUN_FILES",
    "default_run_dir",
    "folder_bytes",
    "run_directory",
    "run_files",
    "write_json_atomic",  # re-exported: train.py writes config.json with it
]


def default_run_dir(config: TrainConfig) -> pathlib.Path:
    """runs/<scenario>-<variant>-<good>-<adversary>-s<seed>x<num_seeds>-<time>, with -2, -3, ... appended
    when that name already holds a run (two runs started in the same second)."""
    stamp = datetime.datetime.now().strftime("%Y%m%d-%H%M%S")
    base = pathlib.Path("runs") / (
        f"{config.scenario}-{config.variant}-{config.good}-{config.adversary}-s{config.seed}x{config.num_seeds}-{stamp}"
    )
    path, suffix = base, 1
    while run_files(path):
        suffix += 1
        path = base.with_name(f"{base.name}-{suffix}")
    return path


RUN_FILES = ("config.json", "checkpoints", "metrics", "tb", "learning_curve.png")  # what a run writes


def run_files(path: pathlib.Path) -> list[str]:
    """The entries of RUN_FILES that `path` holds (empty when it is no run directory or does not exist)."""
    return [name for name in RUN_FILES if (path / name).exists()]


def run_directory(config: TrainConfig) -> pathlib.Path:
    """The directory this run writes: `resume`, else `run_dir`, else a new default name.

    A fresh run never writes into a run directory: ValueError when `run_dir` already holds a run's files
    (continue that run with resume=<dir>, or choose another run_dir).
    """
    if config.resume:
        return pathlib.Path(config.resume)
    if config.run_dir is None:
        return default_run_dir(config)
    path = pathlib.Path(config.run_dir)
    found = run_files(path)
    if found:
        raise ValueError(
            f"run_dir={config.run_dir!r} already holds a run ({', '.join(found)}); continue it with "
            f"resume={config.run_dir}, or choose another run_dir"
        )
    return path


def folder_bytes(path: pathlib.Path) -> int:
    """Total size of the files under `path` (0 when it does not exist)."""
    path = pathlib.Path(path)
    return sum(f.stat().st_size for f in path.rglob("*") if f.is_file()) if path.exists() else 0
