"""The leaf table of `jaxmarl_pe.checkpoint`: how a state pytree becomes the stored arrays and comes back.

Saving: `_describe_state` lists every leaf (path, shape, dtype, container, PRNG impl) and the arrays to write for it
(key data for typed keys, none for zero-size leaves), `_copy_arrays` copies them for an asynchronous save and
`_save_args` chunks the large ones. Restoring: `_describe_target`, `_unskipped`, `_matches` and `_check_target`
compare the saved table with the caller's target (less the skipped fields), `_target_sharding` picks the sharding
to read each jax leaf with, and `_read_plans`, `_read_items`, `_batches` and `_rebuilt` turn the target into
orbax's read requests and the arrays read into the target's leaves. The layout and its fidelity choices are
described in `jaxmarl_pe.checkpoint`'s docstring; only `jaxmarl_pe.checkpoint` imports this module.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import orbax.checkpoint as ocp


def _leaf_name(index: int) -> str:
    return f"leaf_{index:05d}"


def _under(path: str, field: str) -> bool:
    """Whether the leaf at `path` (a `jax.tree_util.keystr`) lies in `field`: a top-level field or dict key, or a
    dotted path of them ("learners.replay": field or key `replay` of top-level field or key `learners`)."""
    parts = field.split(".")
    attrs, keys = "".join(f".{p}" for p in parts), "".join(f"[{p!r}]" for p in parts)
    return any(path == head or path.startswith((head + ".", head + "[")) for head in (attrs, keys))


def _is_key(leaf) -> bool:
    return jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key)


def _describe_state(state) -> tuple[list[dict], dict]:
    """The leaf table of `state` and the arrays to write for it.

    Returns (leaves, stored): `leaves[i]` = {path, shape, dtype, container, prng_impl} for the i-th leaf in
    `jax.tree` order (shape: the global shape); `stored` maps `leaf_{i:05d}` to the array written for it
    (key data, shape + [key words], for typed keys; a 0-d array for numpy scalars); zero-size leaves are
    absent from `stored`.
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
            raise ValueError(
                f"state leaf {name} is a {type(leaf).__name__}; leaves must be one of "
                "jax.Array, numpy.ndarray, numpy scalar"
            )
        is_key = _is_key(leaf)
        leaves.append(
            {
                "path": name,
                "shape": list(leaf.shape),
                "dtype": str(leaf.dtype),
                "container": container,
                "prng_impl": str(jax.random.key_impl(leaf)) if is_key else None,
            }
        )
        if is_key:
            leaf = jax.random.key_data(leaf)
        if leaf.size > 0:
            stored[_leaf_name(index)] = np.asarray(leaf) if container == "numpy_scalar" else leaf
    return leaves, stored


def _copy_arrays(stored: dict) -> dict:
    """Copies of the arrays in `stored` that the caller cannot reach: `jnp.copy` for jax arrays (same devices
    and sharding, dispatched before any later computation that donates the originals), a host copy for numpy."""
    return {
        name: jnp.copy(value) if isinstance(value, jax.Array) else np.array(value, copy=True)
        for name, value in stored.items()
    }


def _save_args(stored: dict, chunk_bytes: int | None) -> dict:
    """`ocp.SaveArgs` per stored array: chunks of at most `chunk_bytes` for the larger arrays, split along
    the leading axis first when its slices are big (see `jaxmarl_pe.checkpoint`'s docstring)."""
    args = {}
    for name, value in stored.items():
        if chunk_bytes is None or value.nbytes <= chunk_bytes:
            args[name] = ocp.SaveArgs()
            continue
        per_slice = value.nbytes // value.shape[0]
        leading = value.ndim >= 2 and value.shape[0] > 1 and per_slice >= chunk_bytes // 4
        args[name] = ocp.SaveArgs(chunk_byte_size=chunk_bytes, shard_axes=(0,) if leading else ())
    return args


def _describe_target(target) -> list[tuple[str, tuple[int, ...], str]]:
    """(path, shape, dtype) of every leaf of `target` (arrays or `jax.ShapeDtypeStruct`s), in `jax.tree` order."""
    return [
        (jax.tree_util.keystr(path), tuple(np.shape(leaf)), str(getattr(leaf, "dtype", type(leaf).__name__)))
        for path, leaf in jax.tree_util.tree_flatten_with_path(target)[0]
    ]


def _unskipped(leaves: list[dict], skip: tuple[str, ...]) -> list[int]:
    """Indices of the saved leaf descriptions that lie under none of the `skip` fields."""
    return [i for i, desc in enumerate(leaves) if not any(_under(desc["path"], f) for f in skip)]


def _as_described(saved: list[dict]) -> list[tuple]:
    """Saved leaf descriptions as `_describe_target`'s (path, shape, dtype) tuples."""
    return [(leaf["path"], tuple(leaf["shape"]), leaf["dtype"]) for leaf in saved]


def _matches(leaves: list[dict], target_leaves: list[tuple], skip: tuple[str, ...]) -> bool:
    """Whether the saved leaf descriptions, less those under `skip`, are the target's (path, shape, dtype)."""
    return _as_described([leaves[i] for i in _unskipped(leaves, skip)]) == target_leaves


def _check_target(saved: list[dict], target_leaves: list[tuple], where: str) -> None:
    """Raise ValueError listing the leaves where the target and the checkpoint differ."""
    saved_leaves = _as_described(saved)
    if saved_leaves == target_leaves:
        return
    saved_set, target_set = set(saved_leaves), set(target_leaves)
    only_saved = [f"{p} {d}{list(s)}" for p, s, d in saved_leaves if (p, s, d) not in target_set]
    only_target = [f"{p} {d}{list(s)}" for p, s, d in target_leaves if (p, s, d) not in saved_set]
    raise ValueError(
        f"restore target does not match the checkpoint at {where}: "
        f"in the checkpoint only: {only_saved[:8] or 'none'}; "
        f"in the target only: {only_target[:8] or 'none'}"
        + ("" if only_saved or only_target else "; same leaves in a different order")
    )


def _target_sharding(leaf, desc: dict, path: str):
    """The sharding to restore the stored array of a jax leaf with (key data for typed keys), or None.

    None means: no sharding on the target leaf (a `ShapeDtypeStruct` without one), read whole to host.
    """
    sharding = getattr(leaf, "sharding", None)
    if sharding is None or desc["prng_impl"] is None:
        return sharding
    if isinstance(sharding, (jax.sharding.NamedSharding, jax.sharding.SingleDeviceSharding)):
        return sharding  # valid for the key data too: the extra trailing axis is replicated
    if isinstance(leaf, jax.Array):
        return jax.random.key_data(leaf).sharding
    raise ValueError(
        f"target key leaf {path} has a {type(sharding).__name__}; an abstract key target needs "
        "a NamedSharding or SingleDeviceSharding (or pass the concrete key array)"
    )


def _zeros(shape: tuple[int, ...], dtype, sharding):
    """An all-zero (here: empty) array of `shape`, numpy when `sharding` is None, else a jax array with it."""
    if sharding is None:
        return np.zeros(shape, dtype)
    return jax.make_array_from_callback(shape, sharding, lambda index: np.zeros(shape, dtype)[index])


def _read_plans(target_leaves: list, saved: list[dict]) -> list[tuple]:
    """What was written for each leaf (key data for typed keys, the array itself otherwise) and the sharding to
    read it with (None: whole, to host): (shape, dtype, sharding) per saved leaf description `saved[i]`, whose
    target leaf (an array or `jax.ShapeDtypeStruct`) is `target_leaves[i]`; shape: key shape + [key words] for
    typed keys (uint32), the leaf's global shape otherwise."""
    plans = []
    for leaf, desc in zip(target_leaves, saved):
        if desc["prng_impl"] is None:
            shape, dtype = tuple(desc["shape"]), np.dtype(leaf.dtype)
        else:  # key data: the key shape plus the impl's trailing axis, uint32
            data = jax.eval_shape(jax.random.key_data, jax.ShapeDtypeStruct(tuple(desc["shape"]), leaf.dtype))
            shape, dtype = data.shape, data.dtype
        sharding = _target_sharding(leaf, desc, desc["path"]) if desc["container"] == "jax" else None
        plans.append((shape, dtype, sharding))
    return plans


def _read_items(kept: list[int], plans: list[tuple]) -> tuple[dict, dict]:
    """(item, restore_args) for orbax's `PyTreeRestore`: per non-empty leaf, named `leaf_{i:05d}` by its index
    `kept[j]` in the saved table and read as `plans[j]` = (shape, dtype, sharding) says, its
    `jax.ShapeDtypeStruct` and its `ocp.RestoreArgs` (read whole, as numpy) or `ocp.ArrayRestoreArgs` (sharded)."""
    item, restore_args = {}, {}
    for index, (shape, dtype, sharding) in zip(kept, plans):
        if int(np.prod(shape)) == 0:
            continue
        name = _leaf_name(index)
        item[name] = jax.ShapeDtypeStruct(shape, dtype, sharding=sharding)
        restore_args[name] = (
            ocp.RestoreArgs(restore_type=np.ndarray)
            if sharding is None
            else ocp.ArrayRestoreArgs(sharding=sharding, global_shape=shape, dtype=dtype)
        )
    return item, restore_args


def _batches(item: dict, limit: int) -> list[list[str]]:
    """The names of `item` (name -> `jax.ShapeDtypeStruct`) in order, in batches of at most `limit` bytes each (a
    larger array alone); [[]] when `item` is empty."""
    batches, size = [[]], 0
    for name, struct in item.items():
        nbytes = int(np.prod(struct.shape)) * np.dtype(struct.dtype).itemsize
        if batches[-1] and size + nbytes > limit:
            batches.append([])
            size = 0
        batches[-1].append(name)
        size += nbytes
    return batches


def _rebuilt(arrays: dict, kept: list[int], saved: list[dict], plans: list[tuple]) -> list:
    """The restored leaves, in order: per kept leaf, the array read for it (`arrays[leaf_{i:05d}]`; an empty one
    of its plan's shape and dtype when nothing was stored), on its plan's sharding, as its saved container (jax
    array, numpy array or numpy scalar) or as typed keys of its saved PRNG impl."""
    restored = []
    for index, desc, (shape, dtype, sharding) in zip(kept, saved, plans):
        value = arrays.get(_leaf_name(index))
        if value is None:
            value = _zeros(shape, dtype, sharding)
        if sharding is not None and value.sharding != sharding:
            value = jax.device_put(value, sharding)
        if desc["prng_impl"] is not None:
            value = jax.random.wrap_key_data(
                value if sharding is not None else jnp.asarray(value), impl=desc["prng_impl"]
            )
        elif desc["container"] == "jax":
            value = value if isinstance(value, jax.Array) else jnp.asarray(value)
        elif desc["container"] == "numpy":
            value = np.asarray(value)
        else:
            value = np.asarray(value)[()]
        restored.append(value)
    return restored
