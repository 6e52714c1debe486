"""The fsyncs of a checkpoint commit: `jaxmarl_pe.checkpoint` fsyncs every file and folder of a step before
orbax's commit rename (`_fsync_tree`, from orbax's `post_finalization_callback`) and, after it, what the commit
wrote (`_fsync_commit`). Orbax itself writes and renames without fsync (see `jaxmarl_pe.checkpoint`'s docstring,
Atomicity). Standard library only; only `jaxmarl_pe.checkpoint` imports this module.
"""

from __future__ import annotations

import os
import pathlib


def _fsync(path) -> None:
    """fsync one file or folder."""
    fd = os.open(path, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _fsync_tree(root: pathlib.Path) -> None:
    """fsync every file and folder under `root`, then `root`'s parent."""
    for folder, _, files in os.walk(root):
        for path in [os.path.join(folder, f) for f in files] + [folder]:
            _fsync(path)
    _fsync(root.parent)


def _fsync_commit(step_dir: pathlib.Path) -> None:
    """fsync what orbax wrote after the callback's `_fsync_tree`: the step folder's own files
    (`commit_success.txt`, `_CHECKPOINT_METADATA`), the step folder, and its parent (which holds the rename)."""
    for path in step_dir.iterdir():
        if path.is_file():
            _fsync(path)
    _fsync(step_dir)
    _fsync(step_dir.parent)
