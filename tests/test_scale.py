"""Seeds over devices and processes. The same seeds per device give the same bits whatever the device count:
4 seeds over 2 devices against 2 seeds on 1 device, twice, over 1,000 cooperative-navigation episodes with
updates. Forced CPU devices (1, 2, 4) with other numbers of seeds per device agree to float32 rounding; a
two-process jax.distributed run on localhost gives the same per-seed results as one process and resumes exactly
after a SIGKILL of both processes, on another process count.

Each case runs in fresh subprocesses: the CPU device count and jax.distributed must be set before jax starts.
"""

from __future__ import annotations

import json
import os
import pathlib
import signal
import subprocess
import sys
import textwrap
import time

import jax
import numpy as np
import pytest

from conftest import free_port, subprocess_env  # tests/ is on sys.path (pytest's rootdir-relative import)
from jaxmarl_pe.config import compose
from jaxmarl_pe.placement import device_count, place
from jaxmarl_pe.train import make_train

TIMEOUT_S = 240
# Both name openai's recipe, which the tolerances below were measured on, so that a change of conf/train.yaml's default
# preset leaves them as they are.
TINY = [
    "scenario=simple",
    "algo=maddpg",
    "episodes=40",
    "log_every=10",
    "warmup=100",
    "batch_size=32",
    "buffer_size=1000",
    "update_every=25",
    "num_envs=2",
    "progress=false",
    "tensorboard=false",
]


def test_device_count_auto_and_errors():
    cfg = lambda *o: compose(TINY + list(o))  # noqa: E731
    assert device_count(cfg("num_seeds=10"), available=4, processes=1) == 2
    assert device_count(cfg("num_seeds=12"), available=4, processes=1) == 4
    assert device_count(cfg("num_seeds=1"), available=4, processes=1) == 1
    assert device_count(cfg("num_seeds=4"), available=4, processes=2) == 4
    assert device_count(cfg("num_seeds=6", "devices=3"), available=4, processes=1) == 3
    with pytest.raises(
        ValueError, match=r"devices=4 is not valid for num_seeds=6 .* valid: 'auto' or one of \[1, 2, 3\]"
    ):
        device_count(cfg("num_seeds=6", "devices=4"), available=4, processes=1)
    with pytest.raises(ValueError, match="cannot be split evenly over 2 processes"):
        device_count(cfg("num_seeds=3"), available=4, processes=2)
    with pytest.raises(ValueError, match="devices=0"):
        cfg("devices=0")


@pytest.mark.parametrize("count", [1, 2])
def test_a_placements_init_can_be_traced_as_well_as_called(count):
    # conftest's runtime defaults give this process one CPU device per usable core
    if jax.device_count() < count:
        pytest.skip(f"{jax.device_count()} device(s)")
    p = place(make_train(compose(TINY + ["num_seeds=2"])), count)
    runner = p.init(p.seeds)
    shapes = jax.eval_shape(p.init, p.seeds)  # traces the learners' jit that carries compiler_options
    assert jax.tree.structure(shapes) == jax.tree.structure(runner)
    assert [(x.shape, x.dtype) for x in jax.tree.leaves(shapes)] == [
        (x.shape, x.dtype) for x in jax.tree.leaves(runner)
    ]
    inside = jax.jit(p.init)(p.seeds)  # inside an outer jit: one program, the same values
    unkey = lambda x: jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x  # noqa: E731
    for a, b in zip(jax.tree.leaves(jax.device_get(runner)), jax.tree.leaves(jax.device_get(inside))):
        assert np.array_equal(np.asarray(unkey(a)), np.asarray(unkey(b)))


FORCED = textwrap.dedent("""
    import json, sys
    import jax, numpy as np
    import jaxmarl_pe
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.placement import place
    from jaxmarl_pe.train import make_train, update_schedule
    assert len(jax.devices()) == 4, jax.devices()
    cfg = compose(json.loads(sys.argv[1]))
    tr = make_train(cfg)
    out = {}
    for count in (1, 2, 4):
        p = place(tr, count)
        runner = p.init(p.seeds)
        assert len(runner.t.sharding.device_set) == count
        steps = cfg.iteration_steps
        for it in range(cfg.num_iterations):
            runner, _ = p.iteration(runner, update_schedule(cfg, it * steps * cfg.num_envs, steps))
        # the networks; the replay, now in the learner state, holds trajectories where the rounding grows (6e-5 here)
        out[count] = [np.asarray(x).tolist() for x in jax.tree.leaves(jax.device_get(runner.learners.agents))]
    json.dump(out, sys.stdout)
""")


def test_forced_cpu_devices_give_the_same_per_seed_results():
    overrides = TINY + ["num_seeds=4"]
    done = subprocess.run(
        [sys.executable, "-c", FORCED, json.dumps(overrides)],
        capture_output=True,
        text=True,
        env=subprocess_env(4),
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout)
    for count in ("2", "4"):
        for a, b in zip(out["1"], out[count]):
            # each device vmaps fewer seeds: other batched kernels, so equal to float32 rounding
            np.testing.assert_allclose(np.asarray(a), np.asarray(b), rtol=0, atol=1e-5)
    assert any(not np.array_equal(np.asarray(a)[0], np.asarray(a)[1]) for a in out["1"])  # seeds differ


# Several agents (simple_spread, N = 3), 1,000 episodes with 241 update rounds per seed; small nets, batch and
# buffer, 2 envs, so that its three compiles stay cheap.
SPREAD = [
    "scenario=simple_spread",
    "algo=maddpg",
    "episodes=1000",
    "log_every=500",
    "num_envs=2",
    "warmup=1000",
    "batch_size=32",
    "buffer_size=5000",
    "scenario.hidden=[16,16]",
    "progress=false",
    "tensorboard=false",
]
SAME_PER_DEVICE = textwrap.dedent("""
    import dataclasses, json, sys
    import jax, numpy as np
    from jaxmarl_pe import runtime
    runtime.apply_defaults()  # as the training CLI
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.placement import place
    from jaxmarl_pe.train import make_train, update_schedule
    assert len(jax.devices()) == 2, jax.devices()

    def run(cfg, count):
        tr = make_train(cfg)
        p = place(tr, count)
        runner, outs, steps = p.init(p.seeds), [], cfg.iteration_steps
        assert len(runner.t.sharding.device_set) == count
        for it in range(cfg.num_iterations):
            runner, out = p.iteration(runner, update_schedule(cfg, it * steps * cfg.num_envs, steps))
            outs.append(out)
        leaves = jax.tree.leaves(jax.device_get((runner, outs)))
        leaves = [np.asarray(jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x)
                  for x in leaves]
        return [[x[k].tobytes().hex() for x in leaves] for k in range(cfg.num_seeds)], int(runner.updates.min())

    base = json.loads(sys.argv[1])
    two, rounds = run(compose(base + ["num_seeds=4", "seed=0", "devices=2"]), 2)  # 2 seeds on each of 2 devices
    one = [run(compose(base + ["num_seeds=2", f"seed={s}", "devices=1"]), 1)[0] for s in (0, 2)]  # jit(vmap)
    json.dump({"two": two, "one": one[0] + one[1], "rounds": rounds}, sys.stdout)
""")


def test_the_same_seeds_per_device_give_the_same_bits_on_any_device_count():
    done = subprocess.run(
        [sys.executable, "-c", SAME_PER_DEVICE, json.dumps(SPREAD)],
        capture_output=True,
        text=True,
        env=subprocess_env(2),
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 0, done.stderr[-3000:]
    out = json.loads(done.stdout)
    assert out["rounds"] == 241  # the multiples of 100 in [1,000, 25,000]: update rounds per seed
    # every leaf of each seed's final RunnerState (learners, replay, envs, key) and of every iteration's outputs:
    # devices=2 num_seeds=4 against devices=1 num_seeds=2 run twice (seeds 0-1, then 2-3)
    for seed, (a, b) in enumerate(zip(out["two"], out["one"])):
        assert a == b, f"seed {seed}: {sum(x != y for x, y in zip(a, b))} of {len(a)} leaves differ"
    assert out["two"][0] != out["two"][1]  # and the seeds differ from one another


def _cli(args: list[str], devices: int, log: pathlib.Path, distributed: tuple[int, int, int] | None = None):
    extra = []
    if distributed:
        port, num, pid = distributed
        extra = [f"coordinator=localhost:{port}", f"num_processes={num}", f"process_id={pid}"]
    with open(log, "w") as out:  # the child keeps its own copy of the descriptor
        return subprocess.Popen(
            [sys.executable, "-m", "jaxmarl_pe.train", *args, *extra],
            stdout=out,
            stderr=subprocess.STDOUT,
            env=subprocess_env(devices),
        )


def _wait(procs, logs):
    try:
        for p in procs:
            p.wait(timeout=TIMEOUT_S)
    finally:
        for p in procs:
            if p.poll() is None:
                p.kill()
    for p, log in zip(procs, logs):
        assert p.returncode == 0, pathlib.Path(log).read_text()[-3000:]


def _two_processes(args, run_dir: pathlib.Path, tag: str):
    port = free_port()
    logs = [run_dir.parent / f"{tag}_{i}.log" for i in range(2)]
    return [_cli(args, 1, logs[i], (port, 2, i)) for i in range(2)], logs


def _final_leaves(run_dir: pathlib.Path):
    """(episode, every leaf of the newest checkpoint with its replay, as numpy; typed PRNG keys as their data)."""
    from jaxmarl_pe.evaluate import load_run

    *_, runner, meta = load_run(run_dir, buffer=True)
    unkey = lambda x: jax.random.key_data(x) if jax.dtypes.issubdtype(x.dtype, jax.dtypes.prng_key) else x  # noqa: E731
    return meta["episode"], [np.asarray(unkey(x)) for x in jax.tree.leaves(runner)]


def _metrics(run_dir: pathlib.Path):
    """Per seed, every logged row without the timing fields."""
    rows = []
    for seed in (0, 1):
        lines = (run_dir / "metrics" / f"seed_{seed}.jsonl").read_text().splitlines()
        rows.append(
            [{k: v for k, v in json.loads(x).items() if k not in ("sps", "perf/env_steps_per_s")} for x in lines]
        )
    return rows


def test_two_processes_match_one_and_resume_after_sigkill(tmp_path):
    common = TINY + ["num_seeds=2", "episodes=80", "checkpoint_every=20"]
    # reference: one process with 2 CPU devices, one seed per device
    one = tmp_path / "one"
    p = _cli(common + [f"run_dir={one}"], 2, tmp_path / "one.log")
    _wait([p], [tmp_path / "one.log"])
    # two processes with one device each, one seed per process; SIGKILL both once a checkpoint is committed,
    # then resume on ONE process (2 devices)
    killed = tmp_path / "killed"
    procs, logs = _two_processes(common + ["episodes=400", f"run_dir={killed}"], killed, "killed")
    deadline = time.time() + TIMEOUT_S
    try:
        while time.time() < deadline and not any(
            d.name.isdigit() for d in (killed / "checkpoints").glob("*") if d.is_dir()
        ):
            assert all(p.poll() is None for p in procs), [pathlib.Path(x).read_text()[-2000:] for x in logs]
            time.sleep(0.2)
        time.sleep(0.5)
    finally:
        for p in procs:
            if p.poll() is None:
                os.kill(p.pid, signal.SIGKILL)
            p.wait()
    assert any(p.returncode == -signal.SIGKILL for p in procs), "a process ended before it was killed"
    two_process_rows = _metrics(killed)
    assert two_process_rows[0] and two_process_rows[1], "no row logged before the kill"
    resumed = _cli([f"resume={killed}", "episodes=80"], 2, tmp_path / "resume.log")
    _wait([resumed], [tmp_path / "resume.log"])
    # every row bit-identical per seed: those the two processes logged before the checkpoint (the same
    # per-device program as one process's) and those the resumed single process logged after it
    assert _metrics(killed) == _metrics(one)
    assert not list((killed / "metrics").glob("*.tmp*"))  # jaxmarl_pe.atomic's temporary files
    # and every leaf of the final state (learners, replay, envs, keys, counters), resumed from the two processes'
    # checkpoint, is one process's
    (episode, final), (episode_one, final_one) = _final_leaves(killed), _final_leaves(one)
    assert episode == episode_one == 80 and len(final) == len(final_one)
    differ = [i for i, (x, y) in enumerate(zip(final, final_one)) if not np.array_equal(x, y)]
    assert not differ, f"{len(differ)} of {len(final)} leaves differ"


def test_distributed_needs_a_named_run_dir(tmp_path):
    done = subprocess.run(
        [sys.executable, "-m", "jaxmarl_pe.train", *TINY, "coordinator=localhost:1", "num_processes=2", "process_id=0"],
        capture_output=True,
        text=True,
        env=subprocess_env(1),
        cwd=tmp_path,
        timeout=TIMEOUT_S,
    )
    assert done.returncode == 2 and "run_dir" in done.stderr and "Traceback" not in done.stderr
    assert list(tmp_path.iterdir()) == []
