"""Placement: a run's seed axis over devices and processes.

A run vmaps its `num_seeds` seeds. `device_count` decides how many devices share them, `seed_mesh` lays those
devices out as a 1-D ("seed",) mesh, and `place` jits a `train.Train`'s init and iteration for it. Every device
runs the same one-device program, `jax.jit(jax.vmap(...))` over its own num_seeds / count seeds, with no
collective; on a mesh of several devices `place` dispatches that program to each device (each starts as soon as
it is dispatched, so the devices run side by side) and joins the per-device results into global arrays sharded
over the mesh (what the checkpoints and `Placement.gather` read).

Why not one `shard_map` program over the mesh: XLA compiles a program of several partitions through its SPMD
pipeline, which runs passes of its own (spmd-partitioning, call-inliner, algsimp, simplification) before the
usual ones, and these fuse the per-device computation otherwise. Measured on simple_spread (400 episodes, 4 envs,
batch 256, warmup 4000): 4 seeds over 2 devices by shard_map parted from 2 seeds on one device at the second
iteration for all 4 seeds, while the one-device program dispatched per device gives their bits exactly. So the
bits of a seed's run depend on the number of seeds each device holds, not on how many devices or processes
there are (tests/test_scale.py). Its price: each device compiles the program once for itself (the persistent
compilation cache keeps one entry per device); a device's compile overlaps the execution of the devices before it.
Nothing here knows the algorithm or the environment.
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from jax.sharding import Mesh, NamedSharding, PartitionSpec

from jaxmarl_pe.config import TrainConfig


def device_count(config: TrainConfig, available: int | None = None, processes: int | None = None) -> int:
    """Devices the seed axis is split over: `config.devices`, or for "auto" the most that divide num_seeds.

    available: devices in the run (default: jax.device_count(), all processes); processes: jax.process_count().
    Each device gets num_seeds / count seeds, and under jax.distributed every process the same number of
    devices. Raises ValueError naming the bad value and the valid counts.
    """
    available = jax.device_count() if available is None else available
    processes = jax.process_count() if processes is None else processes
    seeds = config.num_seeds
    valid = [d for d in range(1, available + 1) if seeds % d == 0 and d % processes == 0]
    if config.devices == "auto":
        if not valid:
            raise ValueError(
                f"num_seeds={seeds} cannot be split evenly over {processes} processes; use a multiple of {processes}"
            )
        return valid[-1]
    if config.devices not in valid:
        raise ValueError(
            f"devices={config.devices} is not valid for num_seeds={seeds} on {available} devices "
            f"and {processes} process(es); valid: 'auto' or one of {valid}"
        )
    return config.devices


def seed_mesh(count: int) -> Mesh:
    """A 1-D Mesh ("seed",) of `count` devices, the same number from every process (in process order)."""
    per_process = count // jax.process_count()
    devices = [
        d
        for p in range(jax.process_count())
        for d in sorted((d for d in jax.devices() if d.process_index == p), key=lambda d: d.id)[:per_process]
    ]
    return Mesh(np.array(devices), ("seed",))


@dataclasses.dataclass(frozen=True)
class Placement:
    """How a run's `num_seeds` runs sit on devices: the init and iteration, and the host gathers.

    init(seeds [S] int32) -> RunnerState [S, ...] (per device two programs: the learners, compiled with
    INIT_COMPILER_OPTIONS, then the rest); iteration(runner, update_counts [steps] numpy) -> (runner, metrics).
    Both run the one-device `jax.jit(jax.vmap(...))` program on every device of `mesh` over its own seeds (module
    docstring), so a seed's results are bit for bit the same whatever the device count, for the same seeds per
    device. On several devices both take and give global arrays sharded over `mesh` ("seed"). Under a trace
    (`jax.eval_shape(init, seeds)`, an outer `jax.jit`) init is one traced program of the same shapes and values
    (compiler options apply to a top-level jit only, and the learners' are exact: INIT_COMPILER_OPTIONS).
    """

    mesh: Mesh
    init: Callable
    iteration: Callable
    seeds: jax.Array  # [S] int32 global array of the run's seeds, sharded over the mesh

    def gather(self, tree):
        """Every seed's values as host numpy arrays, on every process."""
        if jax.process_count() == 1:
            return jax.device_get(tree)
        from jax.experimental import multihost_utils

        return multihost_utils.process_allgather(tree, tiled=True)


# The learners' initial parameters are random integer bits turned into floats by exact operations and scaled by
# constants, so XLA's unoptimised backend computes them bit for bit as the default one does (tests/test_train.py
# compares them for MADDPG, DQN and the on-policy learner on simple) and compiles them faster: the learner init is
# chains of random-number fusions, run once. The initial state's first call takes 1.5-2.5x less time than as one
# default-compiled program (benchmarks/init_compile.py). A replay learner's empty replay comes with them (zeros:
# exact either way); the env reset keeps the default compile: its float arithmetic may round differently without it.
INIT_COMPILER_OPTIONS = {"xla_backend_optimization_level": 0}


def place(tr, count: int | None = None) -> Placement:
    """The Placement of `tr`, a `jaxmarl_pe.train.Train`, over `count` devices (default: `device_count(tr.config)`).

    On one device (one process) init and iteration are the jitted programs themselves (`iteration.lower(...)`
    works); on several they dispatch them per device and take and give arrays [S, ...] sharded over the mesh.
    """
    config = tr.config
    count = device_count(config) if count is None else count
    mesh = seed_mesh(count)
    learners = jax.vmap(lambda s: tr.init_learners(jax.random.key(s)))
    compiled_learners = jax.jit(learners, compiler_options=INIT_COMPILER_OPTIONS)
    # the learners (a replay learner's hold its replay) are donated: the state takes them over, with no copy
    rest = jax.jit(jax.vmap(lambda s, lg: tr.init(jax.random.key(s), lg)), donate_argnums=1)
    iteration = jax.jit(jax.vmap(tr.iteration, in_axes=(0, None)), donate_argnums=0)
    seeds = np.arange(config.seed, config.seed + config.num_seeds, dtype=np.int32)

    def init(s):
        """seeds [n] int32 on one device -> RunnerState [n, ...] there (traced: one program, see Placement)."""
        return rest(s, learners(s) if isinstance(s, jax.core.Tracer) else compiled_learners(s))

    if mesh.size == 1 and jax.process_count() == 1:
        return Placement(mesh, init, iteration, jnp.asarray(seeds))
    sharding = NamedSharding(mesh, PartitionSpec("seed"))
    local = [d for d in mesh.devices.flat if d.process_index == jax.process_index()]

    def split(tree) -> list:
        """A tree of global arrays [S, ...] -> per local device (mesh order) its own [S / count, ...] part."""
        leaves, treedef = jax.tree.flatten(tree)
        on = [{shard.device: shard.data for shard in leaf.addressable_shards} for leaf in leaves]
        return [jax.tree.unflatten(treedef, [o[device] for o in on]) for device in local]

    def join(parts: list):
        """Per local device trees [S / count, ...] -> one tree of global arrays [S, ...] sharded over the mesh."""
        return jax.tree.map(
            lambda *xs: jax.make_array_from_single_device_arrays(
                (xs[0].shape[0] * count,) + xs[0].shape[1:], sharding, list(xs)
            ),
            *parts,
        )

    def init_placed(s):
        """seeds [S] sharded over the mesh -> RunnerState [S, ...] sharded over it (traced: global shapes)."""
        return init(s) if isinstance(s, jax.core.Tracer) else join([init(part) for part in split(s)])

    def iteration_placed(runner, update_counts):
        """(RunnerState [S, ...], update_counts [steps]) -> (runner, metrics), each device on its own seeds."""
        outs = [iteration(part, update_counts) for part in split(runner)]  # dispatched: the devices run side by side
        return join([o[0] for o in outs]), join([o[1] for o in outs])

    seeds = jax.make_array_from_callback(seeds.shape, sharding, lambda index: seeds[index])
    return Placement(mesh, init_placed, iteration_placed, seeds)
