"""Checkpointer: bit-identical round trips (typed keys included), metadata, retention, errors, SIGKILL mid-save,
asynchronous saves (donation, errors, fsync, exit), chunking, the earlier StandardSave layout.

Sharded and multi-process saves and restores: tests/test_checkpoint_multiprocess.py.
"""

from __future__ import annotations

import inspect
import json
import os
import shutil
import signal
import subprocess
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe import checkpoint, checkpoint_fsync
from jaxmarl_pe.checkpoint import Checkpointer

# orbax names the folder of an uncommitted step `<step>.orbax-checkpoint-tmp` (older releases add a timestamp).
TMP_SUFFIX = ".orbax-checkpoint-tmp"


def _small_state():
    """A nested state with exactly representable values, so any backend builds the same bits.

    Imports its own modules because the SIGKILL child runs this function's source.
    """
    import jax
    import jax.numpy as jnp
    import numpy as np

    key = jax.random.key(11)
    return {
        "params": {
            "w": jnp.arange(12, dtype=jnp.float32).reshape(3, 4) * 0.5 - 1.25,
            "special": jnp.array([np.nan, -0.0, np.inf, -np.inf], jnp.float32),
        },
        "counters": (jnp.array(7, jnp.int32), jnp.array([-3, 0, 2**31 - 1], jnp.int32)),
        "done": jnp.array([True, False, True]),
        "key": key,
        "keys": jax.random.split(jax.random.key(5), 4),
        "rbg_key": jax.random.key(3, impl="rbg"),
        "host": {"buffer": np.arange(6, dtype=np.int16).reshape(2, 3), "scalar": np.float32(0.1)},
        "empty": jnp.zeros((0, 2), jnp.float32),
        "nothing": None,
    }


def _assert_identical(restored, expected):
    """Same treedef, and every leaf of the same type, dtype, shape and bits (keys: same impl and key data)."""
    assert jax.tree.structure(restored) == jax.tree.structure(expected)
    pairs = zip(jax.tree_util.tree_flatten_with_path(expected)[0], jax.tree.leaves(restored))
    for (path, want), got in pairs:
        where = jax.tree_util.keystr(path)
        assert type(got) is type(want), where
        assert got.dtype == want.dtype and got.shape == want.shape, where
        if jax.dtypes.issubdtype(want.dtype, jax.dtypes.prng_key):
            assert jax.random.key_impl(got) == jax.random.key_impl(want), where
            got, want = jax.random.key_data(got), jax.random.key_data(want)
        assert np.asarray(got).tobytes() == np.asarray(want).tobytes(), where


METADATA = {
    "config": {"env": "simple_spread", "lr": 0.01, "layers": [64, 64], "tau": None, "x64": False},
    "counters": {"env_steps": 123456, "updates": 7},
}


@pytest.mark.parametrize("abstract_target", [False, True], ids=["concrete_target", "eval_shape_target"])
def test_round_trip_is_bit_identical(tmp_path, abstract_target):
    state = _small_state()
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        ckpt.save(10, state, METADATA)
    fresh = jax.tree.map(lambda x: x, _small_state())
    target = jax.eval_shape(lambda: fresh) if abstract_target else fresh
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        restored, metadata = ckpt.restore(target)
    _assert_identical(restored, state)
    # json text tells 1, 1.0 and True apart, which == does not.
    assert json.dumps(metadata, sort_keys=True) == json.dumps(METADATA, sort_keys=True)


def test_a_restore_in_many_batches_is_bit_identical(tmp_path, monkeypatch):
    """RESTORE_BATCH_BYTES bounds what one orbax call reads; at 1 byte every leaf is read alone."""
    state = _small_state()
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        ckpt.save(1, state, METADATA)
    calls = []
    monkeypatch.setattr(checkpoint, "RESTORE_BATCH_BYTES", 1)
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        real = ckpt._manager.restore
        monkeypatch.setattr(ckpt._manager, "restore", lambda *a, **k: calls.append(1) or real(*a, **k))
        restored, _ = ckpt.restore(jax.eval_shape(lambda: _small_state()))
    _assert_identical(restored, state)
    stored = len(checkpoint._describe_state(state)[1])
    assert len(calls) == 1 + stored  # the info item, then one call per stored leaf


def test_a_partial_restore_skips_whole_fields(tmp_path):
    """skip= reads every other leaf bit for bit into a target that holds None where the skipped fields were;
    without skip= that target is refused."""
    state = _small_state()
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        ckpt.save(3, state, METADATA)
    target = jax.eval_shape(lambda: dict(_small_state(), params=None, host=None))
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        restored, metadata = ckpt.restore(target, skip=("params", "host"))
        with pytest.raises(ValueError, match="in the checkpoint only"):
            ckpt.restore(target)
    _assert_identical(restored, dict(state, params=None, host=None))
    assert metadata == METADATA
    assert checkpoint._under(".buffer.data['obs'][0]", "buffer") and checkpoint._under("['host']['x']", "host")
    assert not checkpoint._under(".buffers", "buffer") and not checkpoint._under(".learners[0]", "buffer")
    # a dotted field: the replay inside the learner's state (train.REPLAY), not the networks beside it
    assert checkpoint._under(".learners.replay[1].data['obs'][0]", "learners.replay")
    assert checkpoint._under("['learners']['replay']", "learners.replay")
    assert not checkpoint._under(".learners.agents[0]", "learners.replay") and not checkpoint._under(
        ".replay", "learners.replay"
    )


def test_restored_keys_are_usable_keys(tmp_path):
    state = {"key": jax.random.key(0), "keys": jax.random.split(jax.random.key(1), 4)}
    with Checkpointer(tmp_path) as ckpt:
        ckpt.save(0, state, {})
        restored, _ = ckpt.restore(state)
    np.testing.assert_array_equal(jax.random.uniform(restored["key"], (3,)), jax.random.uniform(state["key"], (3,)))
    draws = jax.vmap(lambda k: jax.random.bits(k, (2,)))
    np.testing.assert_array_equal(draws(restored["keys"]), draws(state["keys"]))


def test_latest_step_and_specific_step(tmp_path):
    ckpt = Checkpointer(tmp_path, max_to_keep=3)
    assert ckpt.latest_step() is None
    for step in (5, 9):
        ckpt.save(step, {"x": jnp.full((2,), step, jnp.int32)}, {"step": step})
    assert ckpt.latest_step() == 9
    latest, meta_latest = ckpt.restore({"x": jnp.zeros(2, jnp.int32)})
    older, meta_older = ckpt.restore({"x": jnp.zeros(2, jnp.int32)}, step=5)
    ckpt.close()
    np.testing.assert_array_equal(latest["x"], [9, 9])
    np.testing.assert_array_equal(older["x"], [5, 5])
    assert (meta_latest, meta_older) == ({"step": 9}, {"step": 5})


def test_max_to_keep_keeps_the_newest(tmp_path):
    with Checkpointer(tmp_path, max_to_keep=2) as ckpt:
        for step in range(1, 5):
            ckpt.save(step, {"x": jnp.array(step)}, {})
        assert ckpt.all_steps() == [3, 4]
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.isdigit()) == ["3", "4"]
    with Checkpointer(tmp_path, max_to_keep=2) as ckpt:
        assert ckpt.all_steps() == [3, 4]
        with pytest.raises(ValueError, match=r"step 1 .*kept steps: \[3, 4\]"):
            ckpt.restore({"x": jnp.array(0)}, step=1)


def test_errors(tmp_path, monkeypatch):
    with pytest.raises(ValueError, match="max_to_keep"):
        Checkpointer(tmp_path, max_to_keep=0)
    ckpt = Checkpointer(tmp_path / "ckpt")
    with pytest.raises(FileNotFoundError, match="no complete checkpoint"):
        ckpt.restore({"x": jnp.zeros(2)})
    with pytest.raises(ValueError, match="metadata changes in a JSON round trip"):
        ckpt.save(1, {"x": jnp.zeros(2)}, {"shape": (2, 3)})
    with pytest.raises(ValueError, match="not strict JSON"):
        ckpt.save(1, {"x": jnp.zeros(2)}, {"loss": float("nan")})
    with pytest.raises(ValueError, match=r"\['x'\] is a float"):
        ckpt.save(1, {"x": 1.0}, {})
    ckpt.save(1, {"x": jnp.zeros(2)}, {})
    with pytest.raises(ValueError, match="greater than the latest saved step 1"):
        ckpt.save(1, {"x": jnp.zeros(2)}, {})
    with pytest.raises(ValueError, match=r"in the checkpoint only: \[\"\['x'\] float32\[2\]\"\]"):
        ckpt.restore({"x": jnp.zeros(3)})
    with pytest.raises(ValueError, match=r"in the target only: \[\"\['y'\] float32\[2\]\"\]"):
        ckpt.restore({"x": jnp.zeros(2), "y": jnp.zeros(2)})
    with pytest.raises(ValueError, match="step must be a non-negative int"):
        ckpt.restore({"x": jnp.zeros(2)}, step=-1)
    monkeypatch.setattr(checkpoint, "FORMAT_VERSION", 99)
    ckpt.save(2, {"x": jnp.zeros(2)}, {})
    monkeypatch.undo()
    with pytest.raises(ValueError, match="format version 99; this code reads version 1"):
        ckpt.restore({"x": jnp.zeros(2)})
    ckpt.close()


_CHILD = (
    inspect.getsource(_small_state)
    + """
import sys
import jax.numpy as jnp
from jaxmarl_pe.checkpoint import Checkpointer

directory, megabytes, wait = sys.argv[1], int(sys.argv[2]), sys.argv[3] == "sync"
ckpt = Checkpointer(directory)
ckpt.save(1, _small_state(), {"step": 1})
# 2**18 float32 zeros per MiB: big enough that the save takes a while, so the parent can kill it mid-write.
ckpt.save(2, {"big": jnp.zeros(megabytes * 2**18, jnp.float32)}, {"step": 2}, wait=wait)
ckpt.wait_until_finished()
print("step 2 saved")
"""
)


# When to kill, as a glob under the checkpoint directory: as soon as step 2's tmp folder exists, or once the
# `state` item (itself in a tmp folder inside it) has started writing its array data (orbax 0.12 layout).
KILL_POINTS = {"tmp_folder_created": f"2{TMP_SUFFIX}*", "writing_arrays": f"2{TMP_SUFFIX}*/state*/ocdbt.process_*/d/*"}


def _kill_during_save_of_step_2(directory, megabytes, kill_glob, log, mode="sync"):
    """Run the child (step 2 saved with wait=True for mode "sync", wait=False then `wait_until_finished`
    for "async"), SIGKILL it once `kill_glob` matches; True if it died before committing step 2."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")  # keep the child off any accelerator the parent holds
    proc = subprocess.Popen(
        [sys.executable, "-c", _CHILD, str(directory), str(megabytes), mode],
        stdout=log,
        stderr=subprocess.STDOUT,
        env=env,
    )
    deadline = time.monotonic() + 60
    try:
        while not list(directory.glob(kill_glob)) and proc.poll() is None:
            assert time.monotonic() < deadline, "child never started saving step 2"
            time.sleep(0.001)
        proc.send_signal(signal.SIGKILL)
        returncode = proc.wait(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert returncode in (0, -signal.SIGKILL), f"child failed (rc {returncode}); log in {log.name}"
    committed = (directory / "2").exists()
    assert committed or returncode == -signal.SIGKILL
    return not committed


def _sigkill_mid_save_keeps_the_previous_checkpoint(tmp_path, kill_point, mode):
    directory = tmp_path / "ckpt"
    with open(tmp_path / "child.log", "w") as log:
        for megabytes in (256, 512, 1024):
            shutil.rmtree(directory, ignore_errors=True)  # a retry starts from an empty directory
            if _kill_during_save_of_step_2(directory, megabytes, KILL_POINTS[kill_point], log, mode):
                break
        else:
            pytest.fail("every save of step 2 finished before SIGKILL arrived, even at 1 GiB")

    partial = list(directory.glob(f"*{TMP_SUFFIX}*"))
    assert [p.name.split(".")[0] for p in partial] == ["2"], "the kill should leave step 2's tmp folder behind"
    assert (directory / "1").is_dir() and not (directory / "2").exists()

    ckpt = Checkpointer(directory)
    assert ckpt.latest_step() == 1
    assert ckpt.all_steps() == [1]
    restored, metadata = ckpt.restore(_small_state())
    _assert_identical(restored, _small_state())
    assert metadata == {"step": 1}
    assert list(directory.glob(f"*{TMP_SUFFIX}*")) == partial, "opening or restoring deletes nothing"

    new_state = {"x": jnp.arange(4, dtype=jnp.float32)}
    ckpt.save(2, new_state, {"step": 2})
    assert ckpt.all_steps() == [1, 2]
    restored, metadata = ckpt.restore(new_state)
    ckpt.close()
    _assert_identical(restored, new_state)
    assert metadata == {"step": 2}
    assert not list(directory.glob(f"*{TMP_SUFFIX}*")), "the stale tmp folder should be gone"


@pytest.mark.parametrize("kill_point", sorted(KILL_POINTS))
def test_sigkill_mid_save_keeps_the_previous_checkpoint(tmp_path, kill_point):
    _sigkill_mid_save_keeps_the_previous_checkpoint(tmp_path, kill_point, "sync")


def test_sigkill_mid_async_save_keeps_the_previous_checkpoint(tmp_path):
    """The same with step 2 saved by `save(..., wait=False)`: killed while its arrays are written in the
    background, the previous step is kept."""
    _sigkill_mid_save_keeps_the_previous_checkpoint(tmp_path, "writing_arrays", "async")


def test_save_removes_tmp_folders_of_other_steps(tmp_path):
    with Checkpointer(tmp_path) as ckpt:
        ckpt.save(1, {"x": jnp.ones(3)}, {})
    # What a save of step 7 killed before its commit rename leaves behind (see the SIGKILL test).
    stale = tmp_path / f"7{TMP_SUFFIX}"
    (stale / f"state{TMP_SUFFIX}").mkdir(parents=True)
    (stale / "_CHECKPOINT_METADATA").write_text("{}")
    with Checkpointer(tmp_path) as ckpt:
        assert ckpt.all_steps() == [1] and stale.is_dir()
        ckpt.save(2, {"x": jnp.ones(3)}, {})
        assert ckpt.all_steps() == [1, 2]
    assert not stale.exists()


def test_async_save_lets_the_caller_donate_at_once(tmp_path):
    """`save(wait=False)` returns with the arrays copied: a jitted step that donates the state right away
    really reuses its buffers (jax would silently skip a donation of buffers still referenced), and the
    checkpoint holds the values from before the step, bit for bit."""

    def make():
        return dict(_small_state(), big=jnp.arange(2**24, dtype=jnp.float32) * 0.5 - 3.0)  # 64 MiB

    state, expected = make(), make()  # separate buffers: `state`'s are donated
    step = jax.jit(
        lambda s: {**s, "big": s["big"] * 0 - 1, "params": jax.tree.map(lambda x: x + 1, s["params"])}, donate_argnums=0
    )
    with Checkpointer(tmp_path, max_to_keep=3) as ckpt:
        ckpt.save(1, state, METADATA, wait=False)
        big = state["big"]
        state = step(state)
        assert big.is_deleted(), "the donation was skipped: something still references the saved buffer"
        ckpt.save(2, state, {"step": 2}, wait=False)  # waits for step 1 first
        assert ckpt.latest_step() == 2  # waits for step 2
        restored, metadata = ckpt.restore(expected, step=1)
        _assert_identical(restored, expected)
        assert metadata == METADATA
        restored, _ = ckpt.restore(state, step=2)
        _assert_identical(restored, state)
        ckpt.save(3, state, {}, wait=False)
    with Checkpointer(tmp_path) as ckpt:  # close() finished step 3
        assert ckpt.all_steps() == [1, 2, 3]


def test_async_save_error_is_raised_by_the_next_call(tmp_path, monkeypatch):
    """An fsync that fails in orbax's thread is raised once, by the next call; orbax still commits that step
    (the callback records the error instead of holding the other processes at orbax's commit barrier)."""

    def broken(root):
        raise OSError(f"disk gone while syncing {root}")

    ckpt = Checkpointer(tmp_path)
    monkeypatch.setattr(checkpoint, "_fsync_tree", broken)
    ckpt.save(1, {"x": jnp.ones(3)}, {}, wait=False)
    with pytest.raises(OSError, match="disk gone"):
        ckpt.wait_until_finished()
    ckpt.wait_until_finished()  # reported once; nothing pending now
    assert ckpt.all_steps() == [1]
    ckpt.save(2, {"x": jnp.ones(3)}, {}, wait=False)
    with pytest.raises(OSError, match="disk gone"):
        ckpt.save(3, {"x": jnp.ones(3)}, {})
    monkeypatch.undo()
    ckpt.save(3, {"x": jnp.full(3, 3.0)}, {"step": 3})
    restored, metadata = ckpt.restore({"x": jnp.zeros(3)})
    np.testing.assert_array_equal(restored["x"], [3.0, 3.0, 3.0])
    assert metadata == {"step": 3}
    monkeypatch.setattr(checkpoint, "_fsync_tree", broken)
    ckpt.save(4, {"x": jnp.ones(3)}, {}, wait=False)
    with pytest.raises(OSError, match="disk gone"):
        ckpt.close()


def test_big_leaves_are_chunked(tmp_path):
    """Leaves over `chunk_bytes` are split into chunks of at most that size, never mixing two entries of the
    leading axis when its slices are big (per seed); small leaves are one chunk. Values are unchanged."""
    state = {
        "replay": jnp.arange(4 * 100_000 * 3, dtype=jnp.float32).reshape(4, 100_000, 3),
        "long": jnp.arange(300_000 * 2, dtype=jnp.int32).reshape(300_000, 2),
        "small": jnp.ones(3),
    }
    with Checkpointer(tmp_path, chunk_bytes=2**20) as ckpt:
        ckpt.save(1, state, {})
        restored, _ = ckpt.restore(state)
    _assert_identical(restored, state)
    # orbax 0.12 records each array's chunk shape in state/array_metadatas/process_<i>.
    (table,) = (tmp_path / "1" / "state" / "array_metadatas").iterdir()
    chunks = {
        m["array_metadata"]["param_name"]: m["array_metadata"]["chunk_shape"]
        for m in json.loads(table.read_text())["array_metadatas"]
    }
    shapes = {"leaf_00000": [300_000, 2], "leaf_00001": [4, 100_000, 3], "leaf_00002": [3]}  # long, replay, small
    assert chunks.keys() == shapes.keys(), chunks
    for name, shape in shapes.items():
        assert all(n % c == 0 for n, c in zip(shape, chunks[name])), chunks  # chunks tile the array
    assert chunks["leaf_00002"] == [3], chunks
    assert 4 * np.prod(chunks["leaf_00000"]) <= 2**20 and chunks["leaf_00000"] != shapes["leaf_00000"], chunks
    assert chunks["leaf_00001"][0] == 1 and 4 * np.prod(chunks["leaf_00001"]) <= 2**20, chunks
    with pytest.raises(ValueError, match="chunk_bytes"):
        Checkpointer(tmp_path, chunk_bytes=1000)


def test_reads_steps_of_the_standard_save_layout(tmp_path):
    """Format-version-1 steps written by the earlier layout (`StandardSave` of the `state` item, no
    chunking) restore unchanged."""
    import orbax.checkpoint as ocp

    state = _small_state()
    leaves, stored = checkpoint._describe_state(state)
    info = {"format_version": 1, "leaves": leaves, "metadata": METADATA}
    with ocp.CheckpointManager(tmp_path) as manager:
        manager.save(4, args=ocp.args.Composite(state=ocp.args.StandardSave(stored), info=ocp.args.JsonSave(info)))
        manager.wait_until_finished()
    with Checkpointer(tmp_path) as ckpt:
        restored, metadata = ckpt.restore(jax.eval_shape(lambda: _small_state()))
    _assert_identical(restored, state)
    assert metadata == METADATA


_EXIT_CHILD = """
import sys, time
import jax.numpy as jnp
from jaxmarl_pe import checkpoint

real = checkpoint._fsync_tree
def slow(root):  # keeps step 2's commit running while the interpreter exits
    time.sleep(2)
    real(root)

ckpt = checkpoint.Checkpointer(sys.argv[1])
ckpt.save(1, {'x': jnp.arange(2**22, dtype=jnp.float32)}, {'step': 1})
checkpoint._fsync_tree = slow
ckpt.save(2, {'x': jnp.zeros(2**22, jnp.float32)}, {'step': 2}, wait=False)
if sys.argv[2] == 'close':
    ckpt.close()
"""


@pytest.mark.parametrize("ending", ["close", "exit"])
def test_an_async_save_pending_at_exit(tmp_path, ending):
    """A process that closes its Checkpointer commits its pending asynchronous save. One that exits without
    `close` loses it (Python stops `concurrent.futures` before it joins orbax's threads, and this module uses
    no private hook to run first): the `atexit` hook names the step and the error on stderr, the step's tmp
    folder is left, and the previous step is the newest complete one, restored bit for bit."""
    env = dict(os.environ, JAX_PLATFORMS="cpu")
    done = subprocess.run(
        [sys.executable, "-c", _EXIT_CHILD, str(tmp_path), ending], env=env, capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr[-4000:]
    lost = f"the asynchronous save of step 2 in {tmp_path} was not committed"
    with Checkpointer(tmp_path) as ckpt:
        if ending == "close":
            assert lost not in done.stderr and ckpt.all_steps() == [1, 2]
            restored, metadata = ckpt.restore({"x": jnp.zeros(2**22, jnp.float32)})
            np.testing.assert_array_equal(restored["x"], np.zeros(2**22, np.float32))
            assert metadata == {"step": 2}
            return
        assert lost in done.stderr, done.stderr[-4000:]
        assert "RuntimeError: cannot schedule new futures after" in done.stderr  # ... (interpreter) shutdown
        assert ckpt.all_steps() == [1] and [p.name for p in tmp_path.glob(f"*{TMP_SUFFIX}*")] == [f"2{TMP_SUFFIX}"]
        restored, metadata = ckpt.restore({"x": jnp.zeros(2**22, jnp.float32)})
        np.testing.assert_array_equal(restored["x"], np.arange(2**22, dtype=np.float32))
        assert metadata == {"step": 1}
        ckpt.save(2, {"x": jnp.ones(3)}, {})
        assert ckpt.all_steps() == [1, 2] and not list(tmp_path.glob(f"*{TMP_SUFFIX}*"))


@pytest.mark.parametrize("wait", [True, False], ids=["sync", "async"])
def test_every_file_of_a_step_is_fsynced(tmp_path, monkeypatch, wait):
    """Process 0 fsyncs every file and folder of the step (in orbax's thread, before the rename, from
    `post_finalization_callback`), and after the rename the files orbax wrote at the commit, the step folder and
    the directory: by the time `save(wait=True)` or `wait_until_finished` returns."""
    synced = []
    real = checkpoint_fsync._fsync
    monkeypatch.setattr(checkpoint_fsync, "_fsync", lambda path: synced.append(os.path.abspath(path)) or real(path))
    with Checkpointer(tmp_path) as ckpt:
        ckpt.save(1, _small_state(), METADATA, wait=wait)
        ckpt.wait_until_finished()
        # a path fsynced in the tmp folder counts for the same path in the committed one
        done = {p.replace(f"{os.sep}1{TMP_SUFFIX}", f"{os.sep}1") for p in synced}
        step_dir = tmp_path / "1"
        every = {str(step_dir)} | {
            os.path.join(folder, name) for folder, dirs, files in os.walk(step_dir) for name in dirs + files
        }
        assert every - done == set(), sorted(every - done)
        assert str(tmp_path) in done
        assert {str(step_dir), str(tmp_path), str(step_dir / "commit_success.txt")} <= set(synced[-3:] + synced)
        assert synced[-1] == str(tmp_path) and synced[-2] == str(step_dir)  # the rename, after it happened


def test_a_checkpoint_of_the_earlier_runner_layout_restores_through_legacy_path(tmp_path):
    """Before 101c333 a RunnerState held `learners` (the networks) and `buffer` side by side; today the learner's
    state holds both (`ReplayState(agents, replay)`). `train.legacy_path` maps the old paths, so old runs load."""
    from flax import struct

    from jaxmarl_pe.algos.replay import ReplayState
    from jaxmarl_pe.fused import RunnerState
    from jaxmarl_pe.train import REPLAY, legacy_path

    @struct.dataclass
    class Old:  # the earlier RunnerState's fields, in their order
        learners: tuple
        buffer: dict
        env_state: jax.Array
        obs: tuple
        key: jax.Array
        t: jax.Array
        updates: jax.Array
        policy_index: tuple = ()

    nets = (jnp.arange(6.0).reshape(2, 3), jnp.ones((2,), jnp.int32))
    replay = {"data": jnp.arange(8.0), "size": jnp.asarray(3, jnp.int32)}
    rest = dict(env_state=jnp.zeros((4,)), obs=(jnp.full((2, 2), 0.5),), key=jax.random.key(3))
    counts = dict(t=jnp.asarray(7, jnp.int32), updates=jnp.asarray(2, jnp.int32))
    with Checkpointer(tmp_path / "ck") as ck:
        ck.save(1, Old(learners=nets, buffer=replay, **rest, **counts), {"iteration": 1})
    new = RunnerState(learners=ReplayState(agents=nets, replay=replay), **rest, **counts, context=())
    target = jax.tree.map(lambda x: jax.ShapeDtypeStruct(x.shape, x.dtype), new)
    with Checkpointer(tmp_path / "ck") as ck:
        with pytest.raises(ValueError, match="in the checkpoint only"):  # without the mapping: a clear mismatch
            ck.restore(target)
        got, meta = ck.restore(target, legacy=legacy_path)
        policy, _ = ck.restore(
            target.replace(learners=target.learners.replace(replay=None)), skip=(REPLAY,), legacy=legacy_path
        )
    assert meta["iteration"] == 1
    unkey = lambda x: jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x  # noqa: E731
    for a, b in zip(jax.tree.leaves(got), jax.tree.leaves(new)):
        assert np.array_equal(np.asarray(unkey(a)), np.asarray(unkey(b)))
    assert policy.learners.replay is None and np.array_equal(policy.learners.agents[0], nets[0])
    assert legacy_path(".learners.agents[0]") == ".learners.agents.agents[0]"  # the mapping is only tried on a mismatch
    assert legacy_path(".env_state") == ".env_state" and legacy_path(".buffer.data") == ".learners.replay.data"
