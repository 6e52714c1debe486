"""Checkpoints that lose nothing: a training-state pytree plus a JSON metadata dict, saved with orbax.

Built on orbax-checkpoint 0.12's `ocp.CheckpointManager` and `ocp.args` (one `Composite` per step with two
items: `state`, a `PyTreeSave` of the arrays through a `PyTreeCheckpointHandler`, and `info`, a `JsonSave`
of the format version, a table of every leaf and the caller's metadata). Steps written by the earlier
`StandardSave` layout of format version 1 read back unchanged.
The leaf table and the restore's read requests are `jaxmarl_pe.checkpoint_leaves`; the fsyncs of a commit,
`jaxmarl_pe.checkpoint_fsync`.

Fidelity choices:
- The state is stored as a flat dict of its leaves (`leaf_00000`, ...) and the `info` table records each
  leaf's tree path, shape, dtype, container (jax array, numpy array or numpy scalar) and PRNG impl. Restore
  rebuilds the caller's tree from the target's treedef, so any pytree (flax dataclasses, optax NamedTuples,
  numpy scalars) comes back with the same structure, the same dtypes and the same container types, and a
  target that differs from the checkpoint is refused with a list of the differences instead of being cast.
- Typed PRNG keys are stored as `jax.random.key_data` (uint32, the key shape plus one trailing axis, e.g.
  [S] threefry keys -> [S, 2]) and restored with `jax.random.wrap_key_data` with the impl recorded at save
  time, so the restored keys are bit-identical keys of the same impl.
- Zero-size leaves are not written (orbax refuses them; they hold no data) and come back as empty arrays of
  the recorded shape and dtype.
- jax's weak-type flag is not kept: a weakly typed scalar comes back strongly typed with the same dtype.

Storage and speed: arrays go to tensorstore (zarr v2 in one OCDBT database per item, zstd level 1:
orbax's defaults; lossless, and the unfilled zero rows of a replay buffer cost almost nothing on disk). A
stored array of more than `chunk_bytes` bytes (default 16 MiB) is split into chunks of at most that size
(per written shard), so that tensorstore compresses and writes chunks in parallel and a sharded restore
reads only the chunks its shards overlap; when each slice of the leading axis holds at least
`chunk_bytes // 4` bytes, a chunk never spans two leading-axis entries (a [S, 1_000_000, 38] float32 replay
leaf is chunked per seed, [1, rows, 38]). Chunking changes the file layout only, never the values; steps
written without it (earlier versions) read back the same.

Asynchronous saves run on orbax's own async `CheckpointManager`: this module starts no thread. `save(...,
wait=False)` returns once every stored array has been copied, jax leaves with `jnp.copy` (same devices and
shardings; orbax moves those copies to host memory before its `save` returns), numpy leaves with a host copy,
so the caller may at once donate the state to a jitted step or overwrite it. The copy is needed: on CPU,
orbax's host transfer (`np.asarray`) aliases the device buffer, and without the copy jax skips the donation
(test_async_save_lets_the_caller_donate_at_once fails with `_copy_arrays` removed). Until the save is
waited for it holds that one extra copy (on accelerators also in host memory). Writes, compression and the
commit rename run in orbax's threads; its `AsyncOptions.post_finalization_callback` fsyncs the step's files
there, on process 0, before the rename. The next `save`, `restore`, `all_steps`, `latest_step`,
`wait_until_finished` or `close` waits for orbax (`wait_until_finished`), fsyncs what it wrote after the
callback and re-raises the first error met. Moving the wait off an own commit thread onto orbax's changed no
save's memory: peak RSS of `benchmarks/checkpoint_memory.py` (simple_spread, 3 seeds, a 1.41 GiB replay, CPU,
two runs each) is 3.52 and 3.57 GiB with background saves and 2.08-2.09 with synchronous ones, against
3.52-3.95 and 2.07-2.10 before.

A save still pending when the interpreter exits is lost, and the previous step stays the newest complete one:
Python's shutdown stops `concurrent.futures` before it joins orbax's threads, and orbax's commit needs new work
(`asyncio.to_thread`), so it fails with `RuntimeError: cannot schedule new futures after shutdown`. Only
CPython's private `threading._register_atexit` runs earlier; this module does not use it, and its `atexit`
hook names the lost step on stderr. Call `close` (or `wait_until_finished`) before exiting, as
`jaxmarl_pe.train` does in a `finally`.

Sharding and several processes: jax leaves may be global arrays sharded over a `jax.sharding.Mesh`, also
spanning the devices of several processes under `jax.distributed`. Every process then builds a
`Checkpointer` on the same directory, on a filesystem all processes share, and makes the same calls in the
same order with the same step, metadata and global state: orbax writes each process's shards (its own
`ocdbt.process_<i>` database) and merges them when it commits; only process 0 deletes stale tmp folders,
checks the committed folder and fsyncs it; barriers make every process's `save` (with `wait=True`) or
`wait_until_finished` end only after process 0 has done so. An error met on process 0 alone (a failed fsync)
is raised on process 0 only, after the step was committed (the other processes wait at orbax's commit
barrier, so the callback records the error instead of stopping the commit). `restore` gives each jax leaf the
sharding of the target leaf (a `jax.Array`, or a `jax.ShapeDtypeStruct` with `sharding`; for typed keys the
key array's `NamedSharding` or `SingleDeviceSharding` serves for the key data, its trailing axis replicated)
and reads the chunks that the addressable shards need, whatever the device and process count at save time
(saved on 1 device, restored over 4, or saved by 2 processes, restored by 1, and so on). A jax leaf of the
target without a sharding (a `ShapeDtypeStruct` from `jax.eval_shape`) is read whole and placed on the
default device; numpy leaves are read whole on every process.

Atomicity: orbax writes step `N` into `<directory>/N.orbax-checkpoint-tmp` (each item first into its own
`<item>.orbax-checkpoint-tmp` inside it) and, once every file is written, adds `commit_success.txt` and
renames the folder to `<directory>/N` (`AtomicRenameTemporaryPath`, orbax's default for local paths). Step
listing skips names with the tmp suffix, so a process killed mid-save (synchronous or asynchronous) leaves
only that tmp folder behind and `latest_step`/`restore` still see the previous complete step. Opening a
`Checkpointer` deletes nothing, so a reader may open a directory that a trainer is writing; `save` deletes
leftover tmp folders before it writes (orbax would only replace the one of the step being saved), which
assumes one writer (one group of processes) per directory. Orbax writes its JSON files and renames without
fsync; process 0 fsyncs every file and folder of the step before the rename (the callback) and, after it,
the two files orbax writes just before it, the step folder and the directory: before `save(wait=True)` returns, else at
the next call. A power cut before that could undo the rename (the previous step is then the newest); a killed
process cannot.
"""

from __future__ import annotations

import atexit
import hashlib
import itertools
import json
import os
import pathlib
import shutil
import sys
import weakref
from collections.abc import Callable

import jax
import numpy as np
import orbax.checkpoint as ocp

from jaxmarl_pe.checkpoint_fsync import _fsync_commit, _fsync_tree
from jaxmarl_pe.checkpoint_leaves import (  # noqa: F401  (_under re-exported: tests call it as checkpoint._under)
    _batches,
    _check_target,
    _copy_arrays,
    _describe_state,
    _describe_target,
    _matches,
    _read_items,
    _read_plans,
    _rebuilt,
    _save_args,
    _under,
    _unskipped,
)

FORMAT_VERSION = 1
CHUNK_BYTES = 16 * 2**20

_STATE_ITEM = "state"
_INFO_ITEM = "info"

# Barrier names must never repeat; every process makes the same sequence of `save` calls, so a process-wide
# counter gives the same names on every process.
_BARRIER_COUNT = itertools.count()

# Checkpointers that may have an asynchronous save pending, reported by an `atexit` hook.
_LIVE: weakref.WeakSet = weakref.WeakSet()
_EXIT_HOOK_REGISTERED = False


def _report_pending_saves_at_exit() -> None:
    """Wait for every asynchronous save still pending at exit and name on stderr each one that failed (an
    `atexit` hook; prints, never raises). Python has joined orbax's threads by then."""
    for ckpt in list(_LIVE):
        if ckpt._pending is None:
            continue
        step = ckpt._pending[0]
        try:
            ckpt.wait_until_finished()
        except BaseException as err:  # noqa: BLE001 - nobody is left to raise to
            print(
                f"jaxmarl_pe.checkpoint: the asynchronous save of step {step} in {ckpt.directory} was not "
                f"committed ({type(err).__name__}: {err}); the interpreter exited before it finished: call "
                "close() or wait_until_finished() before exiting. Earlier complete steps are kept.",
                file=sys.stderr,
            )


RESTORE_BATCH_BYTES = 256 * 2**20  # restore reads at most this much per orbax call (a larger leaf alone)


def _check_step(step) -> int:
    if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or step < 0:
        raise ValueError(f"step must be a non-negative int, got {step!r}")
    return int(step)


class Checkpointer:
    """Saves and restores (state pytree, metadata dict) per training step in one directory.

    Keeps the `max_to_keep` most recent complete steps. One writer per directory: one process, or the group
    of `jax.distributed` processes that all build a `Checkpointer` on it and make the same calls.
    chunk_bytes: the largest chunk (bytes) a big array is split into on disk; None: one chunk per shard.
    """

    def __init__(self, directory: str | os.PathLike, max_to_keep: int = 2, *, chunk_bytes: int | None = CHUNK_BYTES):
        if isinstance(max_to_keep, bool) or not isinstance(max_to_keep, int) or max_to_keep < 1:
            raise ValueError(f"max_to_keep must be an int >= 1, got {max_to_keep!r}")
        if chunk_bytes is not None and (
            isinstance(chunk_bytes, bool) or not isinstance(chunk_bytes, int) or chunk_bytes < 2**20
        ):
            raise ValueError(f"chunk_bytes must be None or an int >= 2**20, got {chunk_bytes!r}")
        self.directory = pathlib.Path(directory).absolute()
        self._chunk_bytes = chunk_bytes
        self._primary = jax.process_index() == 0
        self._barrier_tag = hashlib.sha1(str(self.directory).encode()).hexdigest()[:12]
        self._pending: tuple[int, str] | None = None  # (step, barrier name) of a save not yet waited for
        self._writing: int | None = None  # the step orbax is writing, read by `_fsync_written` in its thread
        self._synced_error: BaseException | None = None  # met by `_fsync_written`
        options = ocp.CheckpointManagerOptions(
            preservation_policy=ocp.checkpoint_managers.LatestN(n=max_to_keep),
            create=True,
            enable_async_checkpointing=True,
            async_options=ocp.AsyncOptions(post_finalization_callback=self._fsync_written),
        )
        self._manager = ocp.CheckpointManager(
            self.directory,
            options=options,
            item_handlers={_STATE_ITEM: ocp.PyTreeCheckpointHandler(), _INFO_ITEM: ocp.JsonCheckpointHandler()},
        )

    def _barrier_name(self, what: str) -> str:
        return f"jaxmarl_pe_checkpoint_{self._barrier_tag}_{next(_BARRIER_COUNT)}_{what}"

    def save(self, step: int, state, metadata: dict, *, wait: bool = True) -> None:
        """Write `state` and `metadata` as step `step`.

        state: any pytree of jax arrays (typed PRNG keys included; single-device or sharded global arrays of
        any global shape [d0, ...]), numpy arrays and numpy scalars.
        metadata: a dict that survives strict JSON unchanged (str keys; lists, not tuples; finite floats).
        `step` must exceed `latest_step()`.
        wait: True returns once the step is committed and fsynced. False returns once the arrays are copied
        (the caller may then donate or overwrite `state`); orbax writes and commits in the background, and the
        next call on this object (or `wait_until_finished`, `close`) waits for it and raises its error, if any.
        """
        self.wait_until_finished()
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
            raise ValueError(
                f"metadata changes in a JSON round trip (tuples become lists, non-str keys become str): {metadata!r}"
            )
        leaves, stored = _describe_state(state)
        if not wait:
            stored = _copy_arrays(stored)
        if self._primary:
            for partial in ocp.path.step.all_temporary_paths(self.directory):
                shutil.rmtree(partial.get())
        ocp.multihost.sync_global_processes(self._barrier_name(f"cleaned_{step}"))
        info = {"format_version": FORMAT_VERSION, "leaves": leaves, "metadata": metadata}
        items = {_INFO_ITEM: ocp.args.JsonSave(info)}
        if stored:
            items[_STATE_ITEM] = ocp.args.PyTreeSave(stored, save_args=_save_args(stored, self._chunk_bytes))
        self._synced_error, self._writing = None, step
        self._pending = (step, self._barrier_name(f"committed_{step}"))  # before orbax's thread reads it
        try:
            if not self._manager.save(step, args=ocp.args.Composite(**items)):
                raise RuntimeError(f"orbax declined to save step {step} in {self.directory}")
        except BaseException:
            self._pending = None
            raise
        if wait:
            self.wait_until_finished()
            return
        global _EXIT_HOOK_REGISTERED
        if not _EXIT_HOOK_REGISTERED:
            atexit.register(_report_pending_saves_at_exit)
            _EXIT_HOOK_REGISTERED = True
        _LIVE.add(self)

    def _fsync_written(self) -> None:
        """orbax's `post_finalization_callback` (process 0, orbax's background thread, before the commit
        rename): fsync every file of the step's tmp folder. An error is kept for `_commit` to raise, not raised
        here: the other processes wait for this one at orbax's commit barrier."""
        try:
            step = self._writing
            tmp = [
                p.get() for p in ocp.path.step.all_temporary_paths(self.directory) if p.get_final().name == str(step)
            ]
            if len(tmp) != 1:
                raise RuntimeError(
                    f"orbax is committing step {step} but {self.directory} holds {len(tmp)} tmp folders of it"
                )
            _fsync_tree(pathlib.Path(tmp[0]))
        except BaseException as err:  # noqa: BLE001 - raised by _commit in the caller's thread
            self._synced_error = err

    def _commit(self, step: int, barrier_name: str) -> None:
        """Wait for orbax to commit `step` (re-raising its error); process 0 re-raises the callback's error,
        checks the step folder and fsyncs what the commit wrote; then every process meets."""
        error = None
        try:
            self._manager.wait_until_finished()
            if self._primary:
                synced, self._synced_error = self._synced_error, None
                if synced is not None:
                    raise synced
                step_dir = self.directory / str(step)
                if not step_dir.is_dir():
                    raise RuntimeError(f"orbax reported step {step} saved but {step_dir} does not exist")
                _fsync_commit(step_dir)
        except BaseException as err:  # noqa: BLE001 - re-raised below, after the other processes are released
            error = err
        ocp.multihost.sync_global_processes(barrier_name)
        if error is not None:
            raise error

    def wait_until_finished(self) -> None:
        """Block until a pending `save` has committed and fsynced its step; re-raise its error, if any (once).

        Returns at once when no save is pending.
        """
        if self._pending is None:
            return
        step, barrier_name = self._pending
        self._pending = None
        self._commit(step, barrier_name)

    def latest_step(self) -> int | None:
        """The newest complete step in the directory, or None if there is none (waits for a pending save)."""
        steps = self.all_steps()
        return steps[-1] if steps else None

    def all_steps(self) -> list[int]:
        """Every complete step kept in the directory, ascending (read from disk, so a reader sees new saves;
        waits for a pending save of this object first)."""
        self.wait_until_finished()
        self._manager.reload()
        return sorted(self._manager.all_steps())

    def restore(
        self, target, step: int | None = None, *, skip: tuple[str, ...] = (), legacy: Callable | None = None
    ) -> tuple[object, dict]:
        """Read step `step` (None: the latest) back as (state, metadata).

        The arrays are read a batch at a time (at most RESTORE_BATCH_BYTES per orbax call, a larger leaf alone):
        orbax holds a transient host copy of what it reads, so the peak is the state plus its largest batch.
        skip: fields or dict keys of the saved state, top-level or dotted paths (`"learners.replay"`, say), not to
        read: their leaves are neither read nor allocated, and `target` holds none of them (the field set to None).
        A partial read, so a policy can be loaded without the replay that fills most of a checkpoint.
        legacy: optional `path -> path` for a checkpoint of an earlier layout of the same state: when the saved
        leaves do not match `target` as written, their paths are mapped by it (before `skip`) and compared again;
        the leaves keep their order, so only a renaming of the same leaves in the same order can load this way.

        target: a pytree with the saved structure, global shapes and dtypes (the freshly initialised state
        or its `jax.eval_shape`). Its treedef is used for the result; each jax leaf comes back with the
        sharding of the target leaf (`jax.Array.sharding` or `ShapeDtypeStruct.sharding`; any mesh, device
        or process count), or on the default device when the target leaf has none. Under `jax.distributed`
        every process calls `restore` with its own view of the same global target.
        Raises FileNotFoundError when the directory holds no checkpoint, ValueError for a step that is not
        kept, another format version or a target that differs.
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
        info = self._manager.restore(step, args=ocp.args.Composite(**{_INFO_ITEM: ocp.args.JsonRestore()}))[_INFO_ITEM]
        version = info.get("format_version") if isinstance(info, dict) else None
        if version != FORMAT_VERSION:
            raise ValueError(
                f"checkpoint {where} has format version {version!r}; this code reads version {FORMAT_VERSION}"
            )
        leaves = info["leaves"]
        described = _describe_target(target)
        if legacy is not None and not _matches(leaves, described, skip):
            mapped = [dict(desc, path=legacy(desc["path"])) for desc in leaves]
            leaves = mapped if _matches(mapped, described, skip) else leaves  # else the error names the saved paths
        kept = _unskipped(leaves, skip)
        saved = [leaves[i] for i in kept]
        target_leaves, treedef = jax.tree.flatten(target)
        _check_target(saved, described, str(where))

        plans = _read_plans(target_leaves, saved)
        item, restore_args = _read_items(kept, plans)
        # Read in batches of at most RESTORE_BATCH_BYTES (a larger leaf alone): orbax holds a transient host copy
        # of what one call reads, so the peak is the state plus one batch, not twice the state.
        batches = _batches(item, RESTORE_BATCH_BYTES)
        arrays = {}
        partial = len(batches) > 1 or len(kept) < len(info["leaves"])
        for names in batches if item else []:
            arrays.update(
                self._manager.restore(
                    step,
                    args=ocp.args.Composite(
                        **{
                            _STATE_ITEM: ocp.args.PyTreeRestore(
                                {n: item[n] for n in names},
                                restore_args={n: restore_args[n] for n in names},
                                partial_restore=partial,
                            )
                        }
                    ),
                )[_STATE_ITEM]
            )

        restored = _rebuilt(arrays, kept, saved, plans)
        return jax.tree.unflatten(treedef, restored), info["metadata"]

    def close(self) -> None:
        """Wait for a pending save (re-raising its error) and release orbax's threads; unusable afterwards."""
        try:
            self.wait_until_finished()
        finally:
            self._manager.close()

    def __enter__(self) -> Checkpointer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
