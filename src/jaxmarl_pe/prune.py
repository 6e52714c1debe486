"""`python -m jaxmarl_pe.prune run=<dir> [run=<dir> ...]`: a finished run keeps its policies and drops its replay.

A run's checkpoints hold its replay buffer, most of its state (7.7 GiB for ten seeds of deception N = 4, a copy in
each of the two checkpoints kept), only so that an interrupted run resumes exactly. Once a run has trained all its
episodes nothing reads the replay: evaluation, cross-play, export and rendering load the policies only. `drop_replay`
rewrites the newest checkpoint as a `save_buffer=false` run saves it (the same state with `buffer` None, the same
metadata), deletes the older ones, and sets `save_buffer=false` in config.json, so that a later `resume=` (with
nothing left to train) agrees with the checkpoint. It reads the policies back and compares them bit for bit with
those of the old newest checkpoint before it deletes anything; if they differ, the run is left as it was. An
unfinished run is refused: its replay is what its exact resume needs.

The swap survives a crash at any point: the new checkpoint is written beside the old one, the two directories
are swapped by renames, and a later call undoes a swap it finds half done, or finishes one whose renames are done
(with the same comparison, against the old checkpoints it finds).
"""

from __future__ import annotations

import json
import os
import pathlib
import shutil
import sys

import jax
import numpy as np

from jaxmarl_pe.atomic import write_json_atomic
from jaxmarl_pe.cli import ExitStatus, parse_pairs
from jaxmarl_pe.rundir import folder_bytes

NEW, OLD = "checkpoints.prune-new", "checkpoints.prune-old"


def _set_save_buffer(run_dir: pathlib.Path, value: bool) -> None:
    raw = json.loads((run_dir / "config.json").read_text())
    if raw.get("save_buffer") != value:
        write_json_atomic(run_dir / "config.json", dict(raw, save_buffer=value))


def _same(a, b) -> bool:
    """Whether two state pytrees have the same structure and bit-identical leaves (typed PRNG keys by their data)."""
    la, ta = jax.tree.flatten(a)
    lb, tb = jax.tree.flatten(b)
    unwrap = lambda x: jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x  # noqa: E731
    return ta == tb and all(np.array_equal(np.asarray(unwrap(x)), np.asarray(unwrap(y))) for x, y in zip(la, lb))


def _finish(run_dir: pathlib.Path, expected, was: bool) -> None:
    """After the swap: the policies of the new checkpoints read back equal `expected` (the old newest checkpoint's),
    then config.json says save_buffer=false and the old checkpoints go. If they differ, the old checkpoints come
    back, config.json says save_buffer=`was` (its value before the prune), and RuntimeError."""
    from jaxmarl_pe.evaluate import load_run

    _, _, runner, _ = load_run(run_dir)
    if not _same(runner, expected):  # undo: the old checkpoints and the old config come back
        shutil.rmtree(run_dir / "checkpoints")
        os.rename(run_dir / OLD, run_dir / "checkpoints")
        _set_save_buffer(run_dir, was)
        raise RuntimeError(f"{run_dir}: the rewritten checkpoint did not read back bit for bit; left unchanged")
    _set_save_buffer(run_dir, False)
    shutil.rmtree(run_dir / OLD, ignore_errors=True)


def drop_replay(run_dir) -> int:
    """Rewrite finished run `run_dir`'s newest checkpoint without its replay and delete the older checkpoints (see
    the module docstring). Returns the bytes freed (0 for a run that already has no replay). ValueError when
    `run_dir` is not a run, has no checkpoint, or has not trained all its episodes; RuntimeError, the run left as
    it was, when the rewritten policies do not read back bit for bit."""
    from jaxmarl_pe.checkpoint import Checkpointer
    from jaxmarl_pe.evaluate import load_run

    run_dir = pathlib.Path(run_dir)
    ckpt_dir, new, old = run_dir / "checkpoints", run_dir / NEW, run_dir / OLD
    if not (run_dir / "config.json").exists():
        raise ValueError(f"run={str(run_dir)!r} has no config.json (not a run directory)")
    if old.exists():  # a swap that a crash interrupted
        if not ckpt_dir.exists():
            os.rename(old, ckpt_dir)  # between the two renames: the old checkpoints come back, and it starts again
        else:
            freed = folder_bytes(old) - folder_bytes(ckpt_dir)
            # both renames done: what was left is the comparison (with the old newest checkpoint), the config and
            # the deletion
            config, _, expected, meta = load_run(run_dir, checkpoints=OLD)
            _finish(run_dir, expected, meta["config"]["save_buffer"] if "config" in meta else config.save_buffer)
            return freed
    shutil.rmtree(new, ignore_errors=True)
    config, _, runner, meta = load_run(run_dir)  # the policies only: the read skips the replay
    if meta["episode"] < config.episodes:
        raise ValueError(
            f"run={str(run_dir)!r} is unfinished (its newest checkpoint is at episode {meta['episode']} "
            f"of {config.episodes}); its replay is what an exact resume needs"
        )
    ckpt = Checkpointer(ckpt_dir)
    steps = ckpt.all_steps()
    ckpt.close()
    if not config.save_buffer and len(steps) == 1:
        return 0
    before = folder_bytes(ckpt_dir)
    meta = dict(meta, config=dict(meta["config"], save_buffer=False)) if "config" in meta else meta
    with Checkpointer(new, max_to_keep=1) as fresh:
        fresh.save(steps[-1], runner, meta)
    os.rename(ckpt_dir, old)
    os.rename(new, ckpt_dir)
    _finish(run_dir, runner, config.save_buffer)
    return before - folder_bytes(ckpt_dir)


def main(argv=None) -> int:
    """CLI entry point; returns the exit status (`cli.ExitStatus`: BAD_INPUT on a bad argument or a run that
    cannot be pruned, else OK)."""
    argv = sys.argv[1:] if argv is None else argv
    pairs, others = parse_pairs(argv, ("run",))
    bad = [word for word in argv if word in others or word == "run="]  # ... or an empty directory name
    if bad or not pairs:
        print(
            f"error: bad argument {bad[0]!r}; valid: run=<run directory> (one or more)"
            if bad
            else "error: no run given; valid: run=<run directory> (one or more)",
            file=sys.stderr,
        )
        return ExitStatus.BAD_INPUT
    for _, run in pairs:
        try:
            freed = drop_replay(run)
        except ValueError as err:
            print(f"error: {err}", file=sys.stderr)
            return ExitStatus.BAD_INPUT
        print(f"{run}: {'no replay to drop' if freed == 0 else f'dropped its replay, {freed / 2**30:.2f} GiB freed'}")
    return ExitStatus.OK


if __name__ == "__main__":
    raise SystemExit(main())
