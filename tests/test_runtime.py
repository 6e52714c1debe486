"""jaxmarl_pe.runtime: the XLA flags and compilation cache applied at import, and who wins over them."""
from __future__ import annotations

import pathlib

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe import runtime


def test_defaults_fill_what_the_user_left_unset():
    env = {"HOME": "/home/u"}
    flags = runtime.apply_defaults(env)
    assert "--xla_cpu_experimental_ynn_fusion_type=" in flags.split()
    assert f"--xla_force_host_platform_device_count={runtime.usable_cores()}" in flags.split()
    assert env["JAX_COMPILATION_CACHE_DIR"].endswith("/jaxmarl_pe/xla")
    assert env["JAX_COMPILATION_CACHE_MAX_SIZE"] == str(2 * 2 ** 30)
    assert runtime.cache_dir({"XDG_CACHE_HOME": "/x"}) == "/x/jaxmarl_pe/xla"
    assert runtime.cache_dir({"JAXMARL_PE_CACHE_DIR": "/mine", "XDG_CACHE_HOME": "/x"}) == "/mine"


def test_the_users_own_settings_win():
    env = {"XLA_FLAGS": "--xla_force_host_platform_device_count=7", "JAX_COMPILATION_CACHE_DIR": "/theirs"}
    flags = runtime.apply_defaults(env)
    assert "--xla_force_host_platform_device_count=7" in flags.split() and flags.count("device_count") == 1
    assert env["JAX_COMPILATION_CACHE_DIR"] == "/theirs" and "JAX_COMPILATION_CACHE_MAX_SIZE" not in env
    off = {"JAXMARL_PE_XLA_DEFAULTS": "0"}
    assert runtime.apply_defaults(off) == "" and "JAX_COMPILATION_CACHE_DIR" not in off


def test_a_cached_executable_computes_what_a_fresh_compile_does():
    # The session's cache (conftest) is on. A program compiled twice, a new function object each time as a
    # second run of the CLI builds it, is written by the first compile and loaded by the second, with
    # identical results.
    cache = pathlib.Path(jax.config.jax_compilation_cache_dir)
    events = []
    jax.monitoring.register_event_listener(lambda name, **kw: events.append(name))
    x = jnp.linspace(0.0, 1.0, 4096).reshape(64, 64)

    def make():
        def f(x):
            for _ in range(3):
                x = jnp.tanh(x @ x.T) + jnp.sin(x)
            return x
        return jax.jit(f)

    old = jax.config.jax_persistent_cache_min_compile_time_secs
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)  # cache even this small program
    try:
        a = np.asarray(make()(x))
        written = [p.name for p in cache.glob("jit_f-*")]
        hits = events.count("/jax/compilation_cache/cache_hits")
        b = np.asarray(make()(x))
    finally:
        jax.config.update("jax_persistent_cache_min_compile_time_secs", old)
    assert written
    assert events.count("/jax/compilation_cache/cache_hits") == hits + 1
    assert np.array_equal(a, b)
