"""The training command line: overrides, the jax.distributed keys, and every check made before a run starts.

`python -m jaxmarl_pe.train key=value ...` (see `jaxmarl_pe.train.main`): `config_from_argv` turns the overrides
into a TrainConfig (`resume=<dir>` reloads that run's saved config first), `split_runtime` takes out the
jax.distributed keys, and `check` validates everything with nothing compiled, initialised or written.
"""
from __future__ import annotations

import json
import pathlib

from jaxmarl_pe.config import TrainConfig, compose, from_dict
from jaxmarl_pe.placement import device_count
from jaxmarl_pe.rundir import run_directory


def parse_value(text: str):
    """A command-line value: JSON (numbers, true/false, null, lists) or else the plain string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def config_from_argv(argv: list[str]) -> TrainConfig:
    """Overrides -> TrainConfig; `resume=<dir>` reloads that run's saved config (other overrides on top)."""
    resume = [a.split("=", 1)[1] for a in argv if a.startswith("resume=")]
    if resume:
        path = pathlib.Path(resume[0]) / "config.json"
        if not path.exists():
            raise ValueError(f"resume={resume[0]!r}: no {path} (not a run directory)")
        raw = json.loads(path.read_text())
        raw.setdefault("devices", "auto")  # runs saved before the key existed
        raw.setdefault("checkpoint_async", True)
        saved_buffer = raw["save_buffer"]
        for arg in argv:
            key, _, value = arg.partition("=")
            if key not in raw:
                raise ValueError(f"unknown override {key!r} with resume; valid: {sorted(raw)}")
            raw[key] = value if key in ("resume", "run_dir") else parse_value(value)
        if raw["save_buffer"] != saved_buffer:
            raise ValueError(f"save_buffer={raw['save_buffer']!r} with resume: the run's checkpoints were saved with "
                             f"save_buffer={saved_buffer!r}, which a resume cannot change")
        return from_dict(raw)
    return compose(argv)


RUNTIME_KEYS = ("coordinator", "num_processes", "process_id")  # jax.distributed; not part of the config
RUNTIME_HELP = {"coordinator=host:port": "jax.distributed coordinator (process 0's address); needs run_dir=",
                "num_processes=N": "processes of the run; num_seeds must be a multiple of N",
                "process_id=i": "this process, in [0, N); process 0 writes the config, metrics and plots"}


def split_runtime(argv: list[str]) -> tuple[list[str], dict]:
    """Separate the jax.distributed keys (`coordinator=host:port num_processes=N process_id=i`) from the
    config overrides. Returns (overrides, {key: value}); raises ValueError for a bad or missing value."""
    rest, runtime = [], {}
    for arg in argv:
        key, _, value = arg.partition("=")
        if key in RUNTIME_KEYS:
            runtime[key] = value
        else:
            rest.append(arg)
    if runtime:
        missing = [k for k in RUNTIME_KEYS if k not in runtime]
        if missing:
            raise ValueError(f"jax.distributed needs all of {list(RUNTIME_KEYS)}; missing {missing}")
        for key in ("num_processes", "process_id"):
            if not runtime[key].isdigit():
                raise ValueError(f"{key}={runtime[key]!r} must be a non-negative int")
            runtime[key] = int(runtime[key])
        if runtime["num_processes"] < 1 or runtime["process_id"] >= runtime["num_processes"]:
            raise ValueError(f"process_id={runtime['process_id']} must be in [0, num_processes="
                             f"{runtime['num_processes']})")
        if ":" not in runtime["coordinator"]:
            raise ValueError(f"coordinator={runtime['coordinator']!r} must be host:port")
    return rest, runtime


def check(argv: list[str]) -> TrainConfig:
    """Everything `main` checks before it starts, with nothing compiled, initialized or written: the overrides,
    the value ranges, the jax.distributed keys, the device count and the run directory. ValueError otherwise."""
    argv, runtime = split_runtime(argv)
    config = config_from_argv(argv)  # builds the env, but runs nothing on JAX's backend
    if runtime and not (config.run_dir or config.resume):
        raise ValueError("under jax.distributed every process must name the same run: give "
                         "run_dir=<dir> (or resume=<dir>)")
    if not runtime:
        device_count(config)  # under jax.distributed the devices are known only after initialize
    claim_run_dir(config, runtime)
    return config


def claim_run_dir(config: TrainConfig, runtime: dict) -> pathlib.Path:
    """`run_directory(config)`, decided by the process that writes the run's files: under jax.distributed
    process 0 alone checks (before initialize), so that no other process sees its first files and refuses."""
    if runtime and runtime["process_id"] != 0:
        return pathlib.Path(config.resume or config.run_dir)
    return run_directory(config)
