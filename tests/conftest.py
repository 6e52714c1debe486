"""Shared test helpers: fixture loading, state injection, tolerance per precision."""
from __future__ import annotations

import functools
import os
import pathlib
import socket
import tempfile

# One JAX compilation cache per test session, shared by the xdist workers and the subprocesses they start
# (they inherit os.environ), empty at the start: a program compiled by one test loads from disk in the next.
# The bit-identity tests (resume, seeds, processes) therefore also check that a cached executable computes
# what a fresh compile does. Set before jax is imported, which reads it then.
_RUN = os.environ.get("PYTEST_XDIST_TESTRUNUID") or f"pid{os.getpid()}"
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), f"jaxmarl_pe_test_xla_{_RUN}"))

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import jaxmarl_pe  # noqa: E402

FIXTURES = pathlib.Path(__file__).parent / "fixtures"
SCENARIO_NAMES = ["simple", "simple_speaker_listener", "simple_spread", "simple_push", "simple_adversary",
                  "simple_tag", "simple_crypto", "simple_reference", "simple_world_comm"]
# Absolute tolerances demanded by the parity spec: float32 and float64 (x64).
ATOL = {False: 1e-5, True: 1e-9}


@pytest.fixture(params=[False, True], ids=["f32", "x64"])
def x64(request):
    """Run the test body in float32 and again with jax_enable_x64 (caches: see `pytest_runtest_setup`)."""
    with jax.enable_x64(request.param):
        yield request.param


# jax 0.10.2 can mis-lower a function traced in float32 when it is traced again under x64 in the same process,
# so every test that takes the `x64` fixture starts and ends with cleared caches, except between two
# consecutive tests of the same precision: a run of those shares its compiled programs (its eager primitives
# and the jitted steps of `jitted_step`). `_LEFT` is the precision whose caches were kept, or None.
_LEFT = [None]


def _precision(item):
    """The `x64` fixture's parameter of a collected test, or None when the test does not take it."""
    callspec = getattr(item, "callspec", None)
    return callspec.params.get("x64") if callspec is not None and "x64" in item.fixturenames else None


def pytest_runtest_setup(item):
    """Clear the caches before a test unless the previous test left them in this test's precision."""
    precision = _precision(item)
    if _LEFT[0] != precision:  # None == None: neither this test nor the last left x64-fixture caches
        jax.clear_caches()
    _LEFT[0] = None


def pytest_runtest_teardown(item, nextitem):
    """Clear the caches after an `x64` test unless the next test runs in the same precision."""
    precision = _precision(item)
    if precision is None:
        return
    if nextitem is not None and _precision(nextitem) == precision:
        _LEFT[0] = precision
    else:
        jax.clear_caches()


@functools.lru_cache(maxsize=None)
def _cached_step(name, variant, x64, sizes):
    env = jaxmarl_pe.make(name, variant=variant, **dict(sizes))
    return env, jax.jit(env.step)


def jitted_step(name, variant, **sizes):
    """(env, jax.jit(env.step)) for a scenario in the current precision, shared by the tests of that precision.

    One env object per precision: the same method is never traced under both (see `_LEFT`).
    """
    return _cached_step(name, variant, bool(jax.config.jax_enable_x64), tuple(sorted(sizes.items())))


def inject(env, fields: dict):
    """A State of `env` with p_pos, p_vel, c, step, goal, key taken from numpy `fields`."""
    state = env.reset_state(jax.random.key(0))
    fdt = state.p_pos.dtype
    new = {"p_pos": jnp.asarray(fields["p_pos"], fdt), "p_vel": jnp.asarray(fields["p_vel"], fdt),
           "c": jnp.asarray(np.asarray(fields["c"]).reshape(state.c.shape), fdt),
           "step": jnp.asarray(fields.get("step", 0), jnp.int32)}
    for name in ("goal", "key"):
        if fields.get(name) is not None:
            new[name] = jnp.asarray(fields[name], jnp.int32)
    return state.replace(**new)


def to_action(a):
    """A fixture or oracle action as a JAX array: integers as int32, float vectors unchanged in dtype."""
    a = np.asarray(a)
    return jnp.asarray(a, jnp.int32) if np.issubdtype(a.dtype, np.integer) else jnp.asarray(a)


# The subprocess tests check plumbing (placement, processes, checkpoints) on tiny configs, so their time is
# XLA's compile: its cheapest backend settings cut it by 30-40% (measured under load in the speed issue's session),
# and each comparison runs under the same flags.
CHEAP_COMPILE = "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true"


def subprocess_env(devices: int) -> dict:
    """Environment for a fresh python subprocess on the CPU with `devices` forced host devices (and CHEAP_COMPILE)."""
    env = dict(os.environ, JAX_PLATFORMS="cpu",
               XLA_FLAGS=f"--xla_force_host_platform_device_count={devices} {CHEAP_COMPILE}")
    env.pop("JAX_NUM_CPU_DEVICES", None)
    return env


def free_port() -> int:
    """A TCP port on localhost that is free now (for a jax.distributed coordinator)."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]
