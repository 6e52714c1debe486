"""Placement: a run's seed axis over devices and processes.

A run vmaps its `num_seeds` seeds. `device_count` decides how many devices share them, `seed_mesh` lays those
devices out as a 1-D ("seed",) mesh, and `place` jits a `train.Train`'s init and iteration over it (with
`shard_map` when the mesh has more than one device: each device runs the one-seed program vmapped over its own
seeds, with no collective). Nothing here knows the algorithm or the environment.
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
            raise ValueError(f"num_seeds={seeds} cannot be split evenly over {processes} processes; "
                             f"use a multiple of {processes}")
        return valid[-1]
    if config.devices not in valid:
        raise ValueError(f"devices={config.devices} is not valid for num_seeds={seeds} on {available} devices "
                         f"and {processes} process(es); valid: 'auto' or one of {valid}")
    return config.devices


def seed_mesh(count: int) -> Mesh:
    """A 1-D Mesh ("seed",) of `count` devices, the same number from every process (in process order)."""
    per_process = count // jax.process_count()
    devices = [d for p in range(jax.process_count())
               for d in sorted((d for d in jax.devices() if d.process_index == p), key=lambda d: d.id)[:per_process]]
    return Mesh(np.array(devices), ("seed",))


@dataclasses.dataclass(frozen=True)
class Placement:
    """How a run's `num_seeds` runs sit on devices: the jitted init and iteration, and the host gathers.

    init(seeds [S] int32) -> RunnerState [S, ...] (two programs: the learners, compiled with
    INIT_COMPILER_OPTIONS, then the rest); iteration(runner, update_counts [steps] numpy) ->
    (runner, metrics); both vmap the seed axis, split over `mesh` by `shard_map` (every device runs the
    one-seed program vmapped over its own seeds, with no collective) when the mesh has more than one device.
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
# compares them) and compiles them faster: the learner init is chains of random-number fusions, run once. The
# initial state's first call takes 1.5-2.5x less time than as one default-compiled program
# (benchmarks/init_compile.py). The env reset and the buffer keep the default compile: their float arithmetic
# may round differently without it.
INIT_COMPILER_OPTIONS = {"xla_backend_optimization_level": 0}


def place(tr, count: int | None = None) -> Placement:
    """The Placement of `tr`, a `jaxmarl_pe.train.Train`, over `count` devices (default: `device_count(tr.config)`)."""
    config = tr.config
    count = device_count(config) if count is None else count
    mesh = seed_mesh(count)
    learners = jax.vmap(lambda s: tr.init_learners(jax.random.key(s)))
    rest = jax.vmap(lambda s, lg: tr.init(jax.random.key(s), lg))
    iteration = jax.vmap(tr.iteration, in_axes=(0, None))
    seeds = np.arange(config.seed, config.seed + config.num_seeds, dtype=np.int32)
    if mesh.size > 1 or jax.process_count() > 1:
        spec = PartitionSpec("seed")
        # check_vma=False: the per-device program has no collective, so nothing needs the varying-axis types
        learners = jax.shard_map(learners, mesh=mesh, in_specs=spec, out_specs=spec, check_vma=False)
        rest = jax.shard_map(rest, mesh=mesh, in_specs=(spec, spec), out_specs=spec, check_vma=False)
        iteration = jax.shard_map(iteration, mesh=mesh, in_specs=(spec, PartitionSpec()), out_specs=spec,
                                  check_vma=False)
        seeds = jax.make_array_from_callback(seeds.shape, NamedSharding(mesh, spec), lambda index: seeds[index])
    else:
        seeds = jnp.asarray(seeds)
    learners, rest = jax.jit(learners, compiler_options=INIT_COMPILER_OPTIONS), jax.jit(rest)
    return Placement(mesh, lambda s: rest(s, learners(s)), jax.jit(iteration, donate_argnums=0), seeds)
