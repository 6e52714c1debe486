"""`python -m jaxmarl_pe.render`: animated GIFs of whole episodes, headless.

    python -m jaxmarl_pe.render run=<run dir> [episodes=4] [seed=12345] [out=<run dir>/episodes.gif]
                                [actions=stochastic|deterministic|softmax] [size=400]
    python -m jaxmarl_pe.render scenario=<name> [policy=random|scripted] [variant=paper|mpe2] [episodes=4]
                                [seed=0] [out=<name>_<policy>.gif] [size=400]

With `run=`, the run's last checkpoint plays `episodes` episodes per training seed, one GIF per seed,
`<out stem>_seed<s>.gif` for training seed s. The evaluation keys are the evaluator's
(`play.eval_keys(seed, num_seeds)`, default seed 12345 as `jaxmarl_pe.evaluate`), a stream apart
from training's, and actions are chosen as the evaluator chooses them (`actions=`, default stochastic:
Gumbel-softmax samples). With `scenario=`, the scenario's paper defaults play a random or scripted
policy (`jaxmarl_pe.render.policies`) and one GIF is written to `out`.
Each episode is its 26 states (the reset, then 25 steps) at 10 frames per second, the last one held.
Bad arguments stop with one line on stderr and exit status 2 before anything is built or written; GIFs
are written to a temporary file and renamed.
"""

from __future__ import annotations

import pathlib
import sys

from jaxmarl_pe.cli import ExitStatus, parse_pairs
from jaxmarl_pe.envs import MAX_STEPS, SCENARIOS, VARIANTS
from jaxmarl_pe.evaluate import ACTIONS
from jaxmarl_pe.render.episodes import render_run, render_scenario
from jaxmarl_pe.render.policies import POLICIES

RUN_KEYS = ("run", "episodes", "seed", "out", "actions", "size")
SCENARIO_KEYS = ("scenario", "policy", "variant", "episodes", "seed", "out", "size")
MAX_EPISODES = 100
SIZES = (32, 2048)


class UsageError(ValueError):
    """A bad command-line argument (one line, exit status 2)."""


def _int(opts, key, low, high):
    text = opts[key]
    try:
        value = int(text)
    except ValueError:
        raise UsageError(f"{key}={text!r} is not an integer; valid: {low}..{high}") from None
    if not low <= value <= high:
        raise UsageError(f"{key}={value} is out of range; valid: {low}..{high}")
    return value


def _choice(opts, key, choices):
    if opts[key] not in choices:
        raise UsageError(f"{key}={opts[key]!r} is not valid; valid: {list(choices)}")
    return opts[key]


def _out_path(text):
    path = pathlib.Path(text)
    if path.suffix != ".gif":
        raise UsageError(f"out={text!r} must end in .gif")
    if not path.parent.is_dir():
        raise UsageError(f"out={text!r}: directory {str(path.parent)!r} does not exist")
    return path


def parse_args(argv) -> dict:
    """key=value arguments -> checked options {run | scenario, episodes, seed, out (Path), size, ...};
    UsageError (one line naming the bad value and the valid choices) for anything wrong. Reads no run."""
    pairs, bad = parse_pairs(argv, set(RUN_KEYS) | set(SCENARIO_KEYS))
    if bad:
        raise UsageError(
            f"bad argument {bad[0]!r}; valid keys: run=<dir> {list(RUN_KEYS[1:])} or scenario=<name> "
            f"{list(SCENARIO_KEYS[1:])}"
        )
    pairs = dict(pairs)
    if ("run" in pairs) == ("scenario" in pairs):
        raise UsageError(
            f"give exactly one of run=<run directory> and scenario=<name>; valid scenarios: {sorted(SCENARIOS)}"
        )
    mode_keys = RUN_KEYS if "run" in pairs else SCENARIO_KEYS
    stray = [k for k in pairs if k not in mode_keys]
    if stray:
        raise UsageError(f"{stray[0]}= does not apply with {mode_keys[0]}=; valid keys: {list(mode_keys)}")
    if "run" in pairs:
        run = pathlib.Path(pairs["run"])
        if not (run / "config.json").is_file():
            raise UsageError(f"run={pairs['run']!r} is not a run directory (no config.json)")
        opts = dict(
            {
                "episodes": "4",
                "seed": "12345",
                "out": str(run / "episodes.gif"),
                "actions": "stochastic",
                "size": "400",
            },
            **pairs,
        )
        opts["run"], opts["actions"] = run, _choice(opts, "actions", ACTIONS)
    else:
        opts = dict({"policy": "random", "variant": "paper", "episodes": "4", "seed": "0", "size": "400"}, **pairs)
        _choice(opts, "scenario", sorted(SCENARIOS))
        _choice(opts, "policy", POLICIES)
        _choice(opts, "variant", VARIANTS)
        opts.setdefault("out", f"{opts['scenario']}_{opts['policy']}.gif")
    opts["episodes"] = _int(opts, "episodes", 1, MAX_EPISODES)
    opts["seed"] = _int(opts, "seed", 0, 2**31 - 1)
    opts["size"] = _int(opts, "size", *SIZES)
    opts["out"] = _out_path(opts["out"])
    return opts


def check(argv) -> dict:
    """A dry run of the CLI words (tests/test_readme.py): `parse_args`, nothing built or written."""
    return parse_args(argv)


def main(argv=None) -> int:
    """CLI entry point; returns the exit status (`cli.ExitStatus`: BAD_INPUT on bad arguments, before anything is
    built, else OK)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        opts = parse_args(argv)
        if "run" in opts:
            paths = render_run(opts["run"], opts["episodes"], opts["seed"], opts["out"], opts["actions"], opts["size"])
        else:
            paths = [
                render_scenario(
                    opts["scenario"],
                    opts["policy"],
                    opts["variant"],
                    opts["episodes"],
                    opts["seed"],
                    opts["out"],
                    opts["size"],
                )
            ]
    except ValueError as err:  # UsageError, or load_run's "not a run" / "no checkpoint"
        print(f"error: {err}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    frames = opts["episodes"] * (MAX_STEPS + 1)
    for path in paths:
        print(f"wrote {path} ({frames} frames, {opts['size']}x{opts['size']}, {path.stat().st_size} bytes)")
    return ExitStatus.OK
