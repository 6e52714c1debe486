"""Checkpoints that lose nothing: a training-state pytree plus a JSON metadata dict, saved with orbax.

Built on orbax-checkpoint 0.12's `ocp.CheckpointManager` and `ocp.args` (one `Composite` per step with two
items: `state`, a `StandardSave` of the arrays, and `info`, a `JsonSave` of the format version, a table of
every leaf and the caller's metadata).

Fidelity choices:
- The state is stored as a flat dict of its leaves (`leaf_00000`, ...) and the `info` table records each
  leaf's tree path, shape, dtype, container (jax array, numpy array or numpy scalar) and PRNG impl. Restore
  rebuilds the caller's tree from the target's treedef, so any pytree (flax dataclasses, optax NamedTuples,
  numpy scalars) comes back with the same structure, the same dtypes and the same container types, and a
  target that differs from the checkpoint is refused with a list of the differences instead of being cast.
- Typed PRNG keys are stored as `jax.random.key_data` (uint32) and restored with `jax.random.wrap_key_data`
  with the impl recorded at save time, so the restored keys are bit-identical keys of the same impl.
- Zero-size leaves are not written (orbax refuses them; they hold no data) and come back as empty arrays of
  the recorded shape and dtype.
- jax's weak-type flag is not kept: a weakly typed scalar comes back strongly typed with the same dtype.

Atomicity: orbax writes step `N` into `<directory>/N.orbax-checkpoint-tmp` (each item first into its own
`<item>.orbax-checkpoint-tmp` inside it) and, once every file is written, adds `commit_success.txt` and
renames the folder to `<directory>/N` (`AtomicRenameTemporaryPath`, orbax's default for local paths). Step
listing skips names with the tmp suffix, so a process killed mid-save leaves only that tmp folder behind and
`latest_step`/`restore` still see the previous complete step. Opening a `Checkpointer` deletes nothing, so
a reader may open a directory that a trainer is writing; `save` deletes leftover tmp folders before it
writes (orbax would only replace the one of the step being saved), which assumes one writer per directory.
After orbax's `wait_until_finished`, `save` also fsyncs every file and folder of the new step and the
directory itself: tensorstore fsyncs the array files, but orbax writes its small JSON files and does the
commit rename without fsync. A power cut between orbax's rename and that fsync could still leave a
committed step with unsynced JSON files; a killed process cannot.
"""
from __future__ import annotations

import json
import os
import pathlib
import shutil

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp

FORMAT_VERSION = 1

_STATE_ITEM = "state"
_INFO_ITEM = "info"


def _leaf_name(index: int) -> str:
    return f"leaf_{index:05d}"


def _is_key(leaf) -> bool:
    return jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key)


def _describe_state(state) -> tuple[list[dict], dict]:
    """The leaf table of `state` and the arrays to write for it.

    Returns (leaves, stored): `leaves[i]` = {path, shape, dtype, container, prng_impl} for the i-th leaf in
    `jax.tree` order; `stored` maps `leaf_{i:05d}` to the array written for it (key data for typed keys,
    a 0-d array for numpy scalars); zero-size leaves are absent from `stored`.
    """
    leaves, stored = [], {}
    for index, (path, leaf) in enumerate(jax.tree_util.tree_flatten_with_path(state)[0]):
        name = jax.tree_util.keystr(path)
        if isinstance(leaf, jax.Array):
            container = "jax"
        elif isinstance(leaf, np.ndarray):
            container = "numpy"
        elif isinstance(leaf, np.generic):
            container = "numpy_scalar"
        else:
            raise ValueError(f"state leaf {name} is a {type(leaf).__name__}; leaves must be one of "
                             "jax.Array, numpy.ndarray, numpy scalar")
        is_key = _is_key(leaf)
        leaves.append({"path": name, "shape": list(np.shape(leaf)), "dtype": str(leaf.dtype),
                       "container": container, "prng_impl": str(jax.random.key_impl(leaf)) if is_key else None})
        if is_key:
            leaf = jax.random.key_data(leaf)
        if np.size(leaf) > 0:
            stored[_leaf_name(index)] = np.asarray(leaf) if container == "numpy_scalar" else leaf
    return leaves, stored


def _describe_target(target) -> list[tuple[str, tuple[int, ...], str]]:
    """(path, shape, dtype) of every leaf of `target` (arrays or `jax.ShapeDtypeStruct`s), in `jax.tree` order."""
    return [(jax.tree_util.keystr(path), tuple(np.shape(leaf)), str(getattr(leaf, "dtype", type(leaf).__name__)))
            for path, leaf in jax.tree_util.tree_flatten_with_path(target)[0]]


def _check_target(saved: list[dict], target_leaves: list[tuple], where: str) -> None:
    """Raise ValueError listing the leaves where the target and the checkpoint differ."""
    saved_leaves = [(leaf["path"], tuple(leaf["shape"]), leaf["dtype"]) for leaf in saved]
    if saved_leaves == target_leaves:
        return
    saved_set, target_set = set(saved_leaves), set(target_leaves)
    only_saved = [f"{p} {d}{list(s)}" for p, s, d in saved_leaves if (p, s, d) not in target_set]
    only_target = [f"{p} {d}{list(s)}" for p, s, d in target_leaves if (p, s, d) not in saved_set]
    raise ValueError(f"restore target does not match the checkpoint at {where}: "
                     f"in the checkpoint only: {only_saved[:8] or 'none'}; "
                     f"in the target only: {only_target[:8] or 'none'}"
                     + ("" if only_saved or only_target else "; same leaves in a different order"))


def _fsync_tree(root: pathlib.Path) -> None:
    """fsync every file and folder under `root`, then `root`'s parent (which holds the commit rename)."""
    for folder, _, files in os.walk(root):
        for path in [os.path.join(folder, f) for f in files] + [folder]:
            fd = os.open(path, os.O_RDONLY)
            try:
                os.fsync(fd)
            finally:
                os.close(fd)
    fd = os.open(root.parent, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _check_step(step) -> int:
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
        raise ValueError(f"step must be a non-negative int, got {step!r}")
    return int(step)


class Checkpointer:
    """Saves and restores (state pytree, metadata dict) per training step in one local directory.

    Keeps the `max_to_keep` most recent complete steps. One process writes a directory at a time.
    """

    def __init__(self, directory: str | os.PathLike, max_to_keep: int = 2):
        if isinstance(max_to_keep, bool) or not isinstance(max_to_keep, int) or max_to_keep < 1:
            raise ValueError(f"max_to_keep must be an int >= 1, got {max_to_keep!r}")
        self.directory = pathlib.Path(directory).absolute()
        options = ocp.CheckpointManagerOptions(
            preservation_policy=ocp.checkpoint_managers.LatestN(n=max_to_keep), create=True)
        self._manager = ocp.CheckpointManager(self.directory, options=options)

    def save(self, step: int, state, metadata: dict) -> None:
        """Write `state` and `metadata` as step `step`; returns once the step is committed and fsynced.

        state: any pytree of jax arrays (typed PRNG keys included), numpy arrays and numpy scalars.
        metadata: a dict that survives strict JSON unchanged (str keys; lists, not tuples; finite floats).
        `step` must exceed `latest_step()`.
        """
        step = _check_step(step)
        latest = self.latest_step()
        if latest is not None and step <= latest:
            raise ValueError(f"step {step} must be greater than the latest saved step {latest}")
        if not isinstance(metadata, dict):
            raise ValueError(f"metadata must be a dict, got {type(metadata).__name__}")
        try:
            unchanged = json.loads(json.dumps(metadata, allow_nan=False)) == metadata
        except (TypeError, ValueError) as err:
            raise ValueError(f"metadata is not strict JSON: {err}") from err
        if not unchanged:
            raise ValueError("metadata changes in a JSON round trip (tuples become lists, non-str keys become "
                             f"str): {metadata!r}")
        leaves, stored = _describe_state(state)
        for partial in ocp.path.step.all_temporary_paths(self.directory):
            shutil.rmtree(partial.get())
        info = {"format_version": FORMAT_VERSION, "leaves": leaves, "metadata": metadata}
        items = {_INFO_ITEM: ocp.args.JsonSave(info)}
        if stored:
            items[_STATE_ITEM] = ocp.args.StandardSave(stored)
        if not self._manager.save(step, args=ocp.args.Composite(**items)):
            raise RuntimeError(f"orbax declined to save step {step} in {self.directory}")
        self._manager.wait_until_finished()
        step_dir = self.directory / str(step)
        if not step_dir.is_dir():
            raise RuntimeError(f"orbax reported step {step} saved but {step_dir} does not exist")
        _fsync_tree(step_dir)

    def latest_step(self) -> int | None:
        """The newest complete step in the directory, or None if there is none."""
        steps = self.all_steps()
        return steps[-1] if steps else None

    def all_steps(self) -> list[int]:
        """Every complete step kept in the directory, ascending (read from disk, so a reader sees new saves)."""
        self._manager.reload()
        return sorted(self._manager.all_steps())

    def restore(self, target, step: int | None = None) -> tuple[object, dict]:
        """Read step `step` (None: the latest) back as (state, metadata).

        target: a pytree with the saved structure, shapes and dtypes (the freshly initialised state or its
        `jax.eval_shape`); its treedef is used for the result and the sharding of its jax leaves, where it
        has one, for the restored arrays. Raises FileNotFoundError when the directory holds no checkpoint,
        ValueError for a step that is not kept, another format version or a target that differs.
        """
        steps = self.all_steps()
        if not steps:
            raise FileNotFoundError(f"no complete checkpoint in {self.directory}")
        step = steps[-1] if step is None else _check_step(step)
        if step not in steps:
            raise ValueError(f"no checkpoint for step {step} in {self.directory}; kept steps: {steps}")
        where = self.directory / str(step)
        if not (where / _INFO_ITEM).is_dir():
            raise ValueError(f"{where} has no '{_INFO_ITEM}' item: not written by jaxmarl_pe.checkpoint")
        info = self._manager.restore(step, args=ocp.args.Composite(
            **{_INFO_ITEM: ocp.args.JsonRestore()}))[_INFO_ITEM]
        version = info.get("format_version") if isinstance(info, dict) else None
        if version != FORMAT_VERSION:
            raise ValueError(f"checkpoint {where} has format version {version!r}; this code reads version "
                             f"{FORMAT_VERSION}")
        saved = info["leaves"]
        target_leaves, treedef = jax.tree.flatten(target)
        _check_target(saved, _describe_target(target), str(where))

        # What was written for each leaf: key data for typed keys, the array itself otherwise.
        abstract = [jax.eval_shape(jax.random.key_data, leaf) if desc["prng_impl"] is not None
                    else jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, sharding=getattr(leaf, "sharding", None))
                    for leaf, desc in zip(target_leaves, saved)]
        to_read = {_leaf_name(i): a for i, a in enumerate(abstract) if int(np.prod(a.shape)) > 0}
        arrays = {}
        if to_read:
            arrays = self._manager.restore(step, args=ocp.args.Composite(
                **{_STATE_ITEM: ocp.args.StandardRestore(to_read)}))[_STATE_ITEM]

        restored = []
        for index, (desc, shape) in enumerate(zip(saved, abstract)):
            value = arrays.get(_leaf_name(index))
            if value is None:
                value = np.zeros(shape.shape, shape.dtype)
            if desc["prng_impl"] is not None:
                value = jax.random.wrap_key_data(jnp.asarray(value), impl=desc["prng_impl"])
            elif desc["container"] == "jax":
                value = jnp.asarray(value)
            elif desc["container"] == "numpy":
                value = np.asarray(value)
            else:
                value = np.asarray(value)[()]
            restored.append(value)
        return jax.tree.unflatten(treedef, restored), info["metadata"]

    def close(self) -> None:
        """Wait for pending work and release orbax's threads; the object is unusable afterwards."""
        self._manager.close()

    def __enter__(self) -> Checkpointer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
