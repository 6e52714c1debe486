"""Shared test helpers: fixture loading, state injection, tolerance per precision."""
from __future__ import annotations

import os
import pathlib
import socket

import jax
import jax.numpy as jnp
import numpy as np
import pytest

FIXTURES = pathlib.Path(__file__).parent / "fixtures"
SCENARIO_NAMES = ["simple", "simple_speaker_listener", "simple_spread", "simple_push", "simple_adversary",
                  "simple_tag", "simple_crypto", "simple_reference", "simple_world_comm"]
# Absolute tolerances demanded by the parity spec: float32 and float64 (x64).
ATOL = {False: 1e-5, True: 1e-9}


@pytest.fixture(params=[False, True], ids=["f32", "x64"])
def x64(request):
    """Run the test body in float32 and again with jax_enable_x64."""
    # jax 0.10.2 can mis-lower a function traced in float32 when it is traced again under x64 in the same
    # process; clearing the caches around each precision switch avoids it.
    jax.clear_caches()
    with jax.enable_x64(request.param):
        yield request.param
    jax.clear_caches()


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


def subprocess_env(devices: int) -> dict:
    """Environment for a fresh python subprocess on the CPU with `devices` forced host devices."""
    env = dict(os.environ, JAX_PLATFORMS="cpu", XLA_FLAGS=f"--xla_force_host_platform_device_count={devices}")
    env.pop("JAX_NUM_CPU_DEVICES", None)
    return env


def free_port() -> int:
    """A TCP port on localhost that is free now (for a jax.distributed coordinator)."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]
