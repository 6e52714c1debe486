"""Shared test helpers: fixture loading, state injection, tolerance per precision."""

from __future__ import annotations

import functools
import os
import pathlib
import shutil
import socket
import tempfile

# One JAX compilation cache per test session, shared by the xdist workers and the subprocesses they start
# (they inherit os.environ), empty at the start: a program compiled by one test loads from disk in the next.
# The bit-identity tests (resume, seeds, processes) therefore also check that a cached executable computes
# what a fresh compile does. Set before jax is imported, which reads it then.
# The process that made the directory (the controller, not an xdist worker, which inherits the variable) deletes it
# when the session ends (`pytest_sessionfinish`); a JAX_COMPILATION_CACHE_DIR set by the user is left alone.
_RUN = os.environ.get("PYTEST_XDIST_TESTRUNUID") or f"pid{os.getpid()}"
_OWN_CACHE = "JAX_COMPILATION_CACHE_DIR" not in os.environ
os.environ.setdefault("JAX_COMPILATION_CACHE_DIR", os.path.join(tempfile.gettempdir(), f"jaxmarl_pe_test_xla_{_RUN}"))
# The session's cache keeps every program, not only those that took JAX's default 1 s to compile: with the cheap build
# below most of the suite's programs compile in less, and many are compiled again, by the other worker, a subprocess,
# or the same worker after the `x64` fixture has cleared its caches (`pytest_runtest_setup`). A 419-test subset of
# env, physics, scenario, reset and buffer tests (-n 2) took 99 s of CPU instead of 116 s with it (mean of two runs
# each, back to back); without CHEAP_COMPILE's fusion-emitter flag it made no difference there (182 s both ways).
# Only for the session's own cache: a user's cache directory keeps the user's threshold.
if _OWN_CACHE:
    os.environ.setdefault("JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS", "0")

# The suite's programs are small and run for milliseconds, so its time is XLA's compile. It therefore compiles with
# XLA's cheapest CPU backend settings (LLVM at -O0, no expensive passes): the same HLO programs, built 2.5-3x faster
# (a 30-step simple_tag rollout: 10.1 s -> 4.0 s), whose operations may round float32 otherwise than the default
# build's (which a training run's updates amplify: see FUSION_EMITTERS below). `make test` took 988 s at XLA's
# defaults and 500 s with these (819 passed, 1 xfailed), within the same hour on this machine. The users' build keeps
# its coverage: the float32 golden-trajectory parity cases and the learners' init identity compile with
# DEFAULT_COMPILE explicitly, and JAXMARL_PE_TEST_COMPILE=default runs the whole suite at XLA's defaults. Set before
# jax is imported (XLA reads XLA_FLAGS when the backend starts); the xdist workers and the subprocesses inherit it.
# The cheap build also turns XLA's MLIR fusion emitters off (`--xla_cpu_use_fusion_emitters=false`): XLA's classic
# CPU path fuses and emits the same HLO programs (into fewer fusions: 589 instead of 793 in one MADDPG update round).
# A simple_spread training iteration (8x8 networks) compiled in 4.2 s of CPU instead of 11.4 s, and
# tests/test_onpolicy.py, test_maddpg.py and test_physics.py took 62 s of CPU instead of 103 s (68 passed both ways),
# back to back on this machine. Its results too differ from the default build's only by rounding (a tanh/exp/log1p
# kernel gives the same bits; a training run's Adam steps do not), so DEFAULT_COMPILE names XLA's default emitters as
# well, and the programs whose exact bits a test compares with another build's or another program's compile with
# FUSION_EMITTERS: tests/learner_pin.py (bits pinned with the default emitters) and test_levers' two message-penalty
# rounds (the two programs round a target network's update alike with the fusion emitters; with the classic ones 38
# target weights are 1 ulp apart).
CHEAP_COMPILE = (
    "--xla_backend_optimization_level=0 --xla_llvm_disable_expensive_passes=true --xla_cpu_use_fusion_emitters=false"
)
FUSION_EMITTERS = {"xla_cpu_use_fusion_emitters": True}  # XLA's default, over CHEAP_COMPILE's
DEFAULT_COMPILE = {"xla_backend_optimization_level": 3, "xla_llvm_disable_expensive_passes": False, **FUSION_EMITTERS}
TEST_COMPILE = os.environ.get("JAXMARL_PE_TEST_COMPILE", "cheap")
SESSION_XLA_FLAGS = CHEAP_COMPILE if TEST_COMPILE == "cheap" else ""
if SESSION_XLA_FLAGS and SESSION_XLA_FLAGS not in os.environ.get("XLA_FLAGS", ""):  # xdist workers inherit it
    os.environ["XLA_FLAGS"] = " ".join([os.environ.get("XLA_FLAGS", ""), SESSION_XLA_FLAGS]).strip()

# `import jaxmarl_pe` changes nothing in the process; the suite opts in to the command lines' XLA defaults (one CPU
# device per usable core, for the in-process multi-device tests, and no YNNPACK fusions, as the CLIs compile) with
# the one documented call, after the session's flags (so XLA_FLAGS reads as the learner pin's fingerprint lists it)
# and before jax starts its backend. The xdist workers inherit the result (`subprocess_env` sets a child's own
# XLA_FLAGS; a command-line child applies the defaults itself).
from jaxmarl_pe import runtime  # noqa: E402

runtime.apply_defaults()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
import pytest  # noqa: E402

import jaxmarl_pe  # noqa: E402

# openai's released recipe: the tests whose MADDPG / DDPG configs were written against its values name it, so that
# a change of conf/train.yaml's default preset leaves them as they are. TINY_RUN names no preset, so that a test can
# give it another family's teams (good=dqn), which then take that family's own.
RECIPE = "algo=maddpg"
# the overrides of a tiny training run (a few seconds): 40 episodes of `simple` with a few update rounds
TINY_RUN = [
    "scenario=simple",
    "episodes=40",
    "log_every=20",
    "warmup=200",
    "batch_size=32",
    "buffer_size=2000",
    "update_every=25",
    "num_envs=2",
    "progress=false",
    "tensorboard=false",
]
# a tiny speaker-listener run (2 seeds, checkpoints at episodes 20 and 40) under openai's recipe: `tiny_sl_run`
TINY_SL_RUN = [
    "scenario=simple_speaker_listener",
    RECIPE,
    "episodes=40",
    "log_every=20",
    "checkpoint_every=20",
    "warmup=200",
    "batch_size=32",
    "buffer_size=2000",
    "num_envs=2",
    "num_seeds=2",
    "seed=3",
    "devices=1",
    "progress=false",
    "tensorboard=false",
]
FIXTURES = pathlib.Path(__file__).parent / "fixtures"
SCENARIO_NAMES = [
    "simple",
    "simple_speaker_listener",
    "simple_spread",
    "simple_push",
    "simple_adversary",
    "simple_tag",
    "simple_crypto",
    "simple_reference",
    "simple_world_comm",
]
# Absolute tolerances demanded by the parity spec: float32 and float64 (x64).
ATOL = {False: 1e-5, True: 1e-9}


@pytest.fixture(params=[False, True], ids=["f32", "x64"])
def x64(request):
    """Run the test body in float32 and again with jax_enable_x64 (caches: see `pytest_runtest_setup`)."""
    with jax.enable_x64(request.param):
        yield request.param


def pytest_sessionfinish(session, exitstatus):
    """Delete this session's compilation cache (only in the process that created its name; see the top)."""
    if _OWN_CACHE and not hasattr(session.config, "workerinput"):
        shutil.rmtree(os.environ["JAX_COMPILATION_CACHE_DIR"], ignore_errors=True)


def pytest_configure(config):
    """Refuse an unknown JAXMARL_PE_TEST_COMPILE before any test runs (exit status 2)."""
    if TEST_COMPILE not in ("cheap", "default"):
        pytest.exit(
            f"JAXMARL_PE_TEST_COMPILE={TEST_COMPILE!r} is not a valid choice; choose cheap or default", returncode=2
        )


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
def _cached_step(name, variant, x64, sizes, default_compile):
    env = jaxmarl_pe.make(name, variant=variant, **dict(sizes))
    return env, jax.jit(env.step, compiler_options=DEFAULT_COMPILE if default_compile else None)


def jitted_step(name, variant, default_compile=False, **sizes):
    """(env, jax.jit(env.step)) for a scenario in the current precision, shared by the tests of that precision.

    One env object per precision: the same method is never traced under both (see `_LEFT`). default_compile:
    build the step with XLA's default backend settings (DEFAULT_COMPILE), not the session's.
    """
    return _cached_step(
        name, variant, bool(jax.config.jax_enable_x64), tuple(sorted(sizes.items())), bool(default_compile)
    )


def inject(env, fields: dict):
    """A State of `env` with p_pos, p_vel, c, step, goal, key taken from numpy `fields`."""
    state = env.reset_state(jax.random.key(0))
    fdt = state.p_pos.dtype
    new = {
        "p_pos": jnp.asarray(fields["p_pos"], fdt),
        "p_vel": jnp.asarray(fields["p_vel"], fdt),
        "c": jnp.asarray(np.asarray(fields["c"]).reshape(state.c.shape), fdt),
        "step": jnp.asarray(fields.get("step", 0), jnp.int32),
    }
    for name in ("goal", "key"):
        if fields.get(name) is not None:
            new[name] = jnp.asarray(fields[name], jnp.int32)
    return state.replace(**new)


def to_action(a):
    """A fixture or oracle action as a JAX array: integers as int32, float vectors unchanged in dtype."""
    a = np.asarray(a)
    return jnp.asarray(a, jnp.int32) if np.issubdtype(a.dtype, np.integer) else jnp.asarray(a)


def subprocess_env(devices: int) -> dict:
    """Environment for a fresh python subprocess on the CPU with `devices` forced host devices (and the session's
    compile settings, SESSION_XLA_FLAGS)."""
    env = dict(
        os.environ,
        JAX_PLATFORMS="cpu",
        XLA_FLAGS=f"--xla_force_host_platform_device_count={devices} {SESSION_XLA_FLAGS}".strip(),
    )
    env.pop("JAX_NUM_CPU_DEVICES", None)
    return env


@pytest.fixture(scope="session")
def tiny_sl_run(tmp_path_factory):
    """A finished TINY_SL_RUN (`python -m jaxmarl_pe.train`'s main) for the tests of evaluate and prune, which read
    it or a copy of it (where each module trained its own before). Trained once per session: the first xdist worker
    to ask trains it, under a file lock, in the session's temporary directory that the workers share; the other
    waits for it and reads the same run."""
    import fcntl

    from jaxmarl_pe.train import main as train_main

    root = tmp_path_factory.getbasetemp()
    root = root.parent if "PYTEST_XDIST_WORKER" in os.environ else root  # the session's, above popen-gw<n>
    path, done = root / "tiny_sl_run", root / "tiny_sl_run.done"
    with open(root / "tiny_sl_run.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file closes, or when its process dies
        if not done.exists():
            shutil.rmtree(path, ignore_errors=True)  # what a worker that died while training it left
            assert train_main(TINY_SL_RUN + [f"run_dir={path}"]) == 0
            done.touch()
    return path


def free_port() -> int:
    """A TCP port on localhost that is free now (for a jax.distributed coordinator)."""
    with socket.socket() as s:
        s.bind(("localhost", 0))
        return s.getsockname()[1]
