"""The command lines' shared pieces: their exit statuses (`ExitStatus`), their `key=value` word parsing
(`parse_pairs`), and the training command line: overrides, the jax.distributed keys, and every check made before
a run starts.

`python -m jaxmarl_pe.train key=value ...` (see `jaxmarl_pe.train.main`): `config_from_argv` turns the overrides
into a TrainConfig (`resume=<dir>` reloads that run's saved config first), `split_runtime` takes out the
jax.distributed keys, and `check` validates everything with nothing compiled, initialised or written.

The directory keys `run_dir=` and `resume=` (PATH_KEYS) never go through Hydra's value grammar, which would read
`123`, `inf` or `true` as a number or a bool, `1e3` as 1000.0, and refuse `a,b` or `x=y`: their value is the
directory's name exactly as written (`split_paths`). `null`, the default that `--help` shows, keeps its meaning
(no directory given); an empty value is refused.
"""

from __future__ import annotations

import dataclasses
import enum
import json
import pathlib
from collections.abc import Collection

from jaxmarl_pe.config import PATH_KEYS, TrainConfig, compose, from_dict
from jaxmarl_pe.placement import device_count
from jaxmarl_pe.rundir import run_directory


class ExitStatus(enum.IntEnum):
    """The exit status of every command line (`python -m jaxmarl_pe.train`, `.evaluate`, `.export`, `.prune`,
    `.render`); `EXIT_MEANINGS` says what each means. Only training diverges, stops or writes checkpoints, so
    the other commands end with OK or BAD_INPUT. A status of 1 is Python's own: an unexpected error (a traceback)."""

    OK = 0
    BAD_INPUT = 2
    DIVERGED = 3
    STOPPED = 4
    WRITE_FAILED = 5


EXIT_MEANINGS = {
    ExitStatus.OK: "done (`--help`, and `--check` of a valid command, print and exit 0)",
    ExitStatus.BAD_INPUT: "bad input: one line naming the bad value and what is valid, before anything is "
    "compiled or written (a bad key, value or run directory)",
    ExitStatus.DIVERGED: "training diverged (a NaN or inf loss); the last good checkpoint is kept",
    ExitStatus.STOPPED: "stopped by SIGTERM or SIGINT at a checkpoint, after the iteration in flight; "
    "resume=<dir> continues it",
    ExitStatus.WRITE_FAILED: "a checkpoint could not be written (a full disk, say); resume=<dir> continues "
    "from the newest complete one",
}


def parse_pairs(argv: list[str], keys: Collection[str]) -> tuple[list[tuple[str, str]], list[str]]:
    """Split command-line words into ([(key, value)] of the `key=value` words whose key is one of `keys`, in
    order), [every other word, in order]). The value is the text after the first `=`, exactly as written (it may
    be empty, or hold `=`); repeated keys are all kept (`dict(pairs)`: the last wins). The one `key=value` parser
    of every command line: each caller reports its own leftover words and values."""
    pairs, rest = [], []
    for word in argv:
        key, sep, value = word.partition("=")
        if sep and key in keys:
            pairs.append((key, value))
        else:
            rest.append(word)
    return pairs, rest


def split_paths(argv: list[str]) -> tuple[list[str], dict[str, str | None]]:
    """Separate the directory keys (PATH_KEYS) from the other overrides: (overrides, {key: name}).

    A name is the text after `=` exactly as written (`run_dir=123` is the directory "123"; the last of repeated
    keys wins); `null` gives None (no directory, the default). ValueError for an empty name.
    """
    pairs, rest = parse_pairs(argv, PATH_KEYS)
    for key, value in pairs:
        if not value:
            raise ValueError(f"{key}= needs a directory name; valid: {key}=<dir> (any name, e.g. {key}=runs/mine)")
    return rest, {key: None if value == "null" else value for key, value in pairs}


def parse_value(text: str):
    """A command-line value: JSON (numbers, true/false, null, lists) or else the plain string."""
    try:
        return json.loads(text)
    except json.JSONDecodeError:
        return text


def config_from_argv(argv: list[str]) -> TrainConfig:
    """Overrides -> TrainConfig; `resume=<dir>` reloads that run's saved config (other overrides on top).
    `run_dir=` and `resume=` are directory names as written (`split_paths`)."""
    argv, paths = split_paths(argv)
    if paths.get("resume"):
        path = pathlib.Path(paths["resume"]) / "config.json"
        if not path.exists():
            raise ValueError(f"resume={paths['resume']!r}: no {path} (not a run directory)")
        raw = json.loads(path.read_text())
        raw.setdefault("devices", "auto")  # runs saved before the key existed
        raw.setdefault("checkpoint_async", True)
        raw.setdefault("render", True)  # runs saved before the end-of-run evaluation and GIF existed
        raw.setdefault("eval_episodes", 1000)
        saved_buffer = raw["save_buffer"]
        pairs, unknown = parse_pairs(argv, raw)
        if unknown:
            raise ValueError(f"unknown override {unknown[0].partition('=')[0]!r} with resume; valid: {sorted(raw)}")
        raw.update({key: parse_value(value) for key, value in pairs})
        raw.update(paths)
        if raw["save_buffer"] != saved_buffer:
            raise ValueError(
                f"save_buffer={raw['save_buffer']!r} with resume: the run's checkpoints were saved with "
                f"save_buffer={saved_buffer!r}, which a resume cannot change"
            )
        return from_dict(raw)
    return dataclasses.replace(compose(argv), **paths)


RUNTIME_KEYS = ("coordinator", "num_processes", "process_id")  # jax.distributed; not part of the config
RUNTIME_HELP = {
    "coordinator=host:port": "jax.distributed coordinator (process 0's address); needs run_dir=",
    "num_processes=N": "processes of the run; num_seeds must be a multiple of N",
    "process_id=i": "this process, in [0, N); process 0 writes the config, metrics and plots",
}


def split_runtime(argv: list[str]) -> tuple[list[str], dict]:
    """Separate the jax.distributed keys (`coordinator=host:port num_processes=N process_id=i`) from the
    config overrides. Returns (overrides, {key: value}); raises ValueError for a bad or missing value."""
    pairs, rest = parse_pairs(argv, RUNTIME_KEYS)
    runtime = dict(pairs)
    if runtime:
        missing = [k for k in RUNTIME_KEYS if k not in runtime]
        if missing:
            raise ValueError(f"jax.distributed needs all of {list(RUNTIME_KEYS)}; missing {missing}")
        for key in ("num_processes", "process_id"):
            if not runtime[key].isdigit():
                raise ValueError(f"{key}={runtime[key]!r} must be a non-negative int")
            runtime[key] = int(runtime[key])
        if runtime["num_processes"] < 1 or runtime["process_id"] >= runtime["num_processes"]:
            raise ValueError(
                f"process_id={runtime['process_id']} must be in [0, num_processes={runtime['num_processes']})"
            )
        if ":" not in runtime["coordinator"]:
            raise ValueError(f"coordinator={runtime['coordinator']!r} must be host:port")
    return rest, runtime


def check(argv: list[str]) -> TrainConfig:
    """Everything `main` checks before it starts, with nothing compiled, initialized or written: the overrides,
    the value ranges, the jax.distributed keys, the device count and the run directory. ValueError otherwise."""
    argv, runtime = split_runtime(argv)
    config = config_from_argv(argv)  # builds the env, but runs nothing on JAX's backend
    if runtime and not (config.run_dir or config.resume):
        raise ValueError(
            "under jax.distributed every process must name the same run: give run_dir=<dir> (or resume=<dir>)"
        )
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
