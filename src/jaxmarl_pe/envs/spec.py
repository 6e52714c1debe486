"""What a scenario declares besides its dynamics, as plain data and functions: `Spec`.

A scenario class sets `spec = Spec(...)`; the drivers read it through `envs.registry.scenario_spec(name)`:
* `play.summarize` calls `summary(m)`, the scenario's headline metrics of one seed's episodes, and
  `definitions` documents each of them (a metric with a threshold, `name@<r>`, is defined once);
* `render.policies` calls `scripted(env, state)`, the targets and messages of its scripted policy;
* `render.draw` reads `style`: the entities' colours and two flags, no drawing calls (envs import no matplotlib
  or pillow; the entities' sizes are the env's own `env.size`);
* `config` turns `ranges`, the valid values of its numeric arguments (`ArgRange`), into its `Range`s, and
  `usage` (`--help`) lists each argument's meaning, `Spec.help(arg)`: the `ArgRange`'s `help`, or for a
  non-numeric argument (a switch or a choice) its entry of `options`.
The empty `Spec()` (the base class's) declares nothing: evaluation then reports the raw episode means only,
and rendering refuses the scenario. The last section holds the pieces two scenarios share (scenarios do not
import each other).
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping

import jax.numpy as jnp
import numpy as np

LETTERS = "ABCDEFGHIJ"  # message index -> the letter a picture writes (dim_c <= 10 in every scenario)


@dataclasses.dataclass(frozen=True)
class ArgRange:
    """One numeric scenario argument: its valid values, `kind` int or float, finite, within [low, high]
    (`low_open` / `high_open` exclude an end), and `help`, its meaning (what `--help` shows). Plain data:
    `fields.Range` is built from the range fields. A name two scenarios share has one range and one help
    (tests/test_config.py)."""

    kind: type
    low: float
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False
    help: str = ""


def count(help: str, low: int = 1) -> ArgRange:
    """An integer argument >= low (a team or landmark count) meaning `help`."""
    return ArgRange(int, low, help=help)


def positive(help: str) -> ArgRange:
    """A float argument > 0 (a speed or an acceleration) meaning `help`."""
    return ArgRange(float, 0.0, low_open=True, help=help)


def fraction(help: str) -> ArgRange:
    """A float argument in [0, 1] (a mixing weight) meaning `help`."""
    return ArgRange(float, 0.0, 1.0, help=help)


@dataclasses.dataclass(frozen=True)
class Style:
    """How `render.draw.frame` draws a scenario.

    colours(env, state) -> [num_entities, 3] RGB in [0, 1] (agents, then landmarks; values above 1 are clipped
    when drawn), for one env's concrete State. swatch: draw, beside the first message line, a square in the
    colour agent 0's message points to (its soft mix of the landmarks' colours). notes(env, state) -> extra
    text lines written under the messages, or None.
    """

    colours: Callable
    swatch: bool = False
    notes: Callable | None = None


@dataclasses.dataclass(frozen=True)
class Spec:
    """A scenario's declarations (see the module docstring); every field is optional.

    summary(m) -> {metric: float}: m holds one seed's per-step metrics {name: [25, episodes, ...]} (numpy), the
    result its headline metrics (evaluate adds the raw episode means `raw/<name>` before them).
    definitions: {metric: its definition}, one per headline metric (`name@<r>` for a family of thresholds).
    scripted(env, state) -> (targets [num_agents, 2] positions to head for, messages [num_agents] int32), for
    one env's State, traced (jnp); ignored for agents that do not move or do not speak.
    style: a `Style`. ranges: {argument: ArgRange} of the scenario's numeric `__init__` arguments (their valid
    values and meanings). options: {argument: its meaning} of its other configurable `__init__` arguments
    (switches and choices; the constructor checks their values).
    """

    summary: Callable | None = None
    definitions: Mapping[str, str] = dataclasses.field(default_factory=dict)
    scripted: Callable | None = None
    style: Style | None = None
    ranges: Mapping[str, ArgRange] = dataclasses.field(default_factory=dict)
    options: Mapping[str, str] = dataclasses.field(default_factory=dict)

    def help(self, arg: str) -> str:
        """The meaning of argument `arg`: its `ArgRange`'s help, else its `options` entry ("" when neither)."""
        return self.ranges[arg].help if arg in self.ranges else self.options.get(arg, "")


# --- pieces shared by two scenarios -------------------------------------------------------------
# the arguments two scenarios share, each with one range and one meaning (tests/test_config.py)
SHARED_RANGES = {
    "N": count("good agents, and as many landmarks"),
    "local_ratio": fraction(
        "mpe2 variant only (paper ignores it): r_i = (1 - local_ratio) x shared term + local_ratio x own term"
    ),
    "num_good": count("good agents (the prey the adversaries chase)"),
    "num_adversaries": count("adversaries (the predators; simple_world_comm's leader is one of them)"),
    "num_obstacles": count("obstacles: immovable landmarks of size 0.2 that the agents collide with", 0),
}


def shared_ranges(*names: str) -> dict[str, ArgRange]:
    """{name: ArgRange} of the shared arguments `names` (`SHARED_RANGES`)."""
    return {name: SHARED_RANGES[name] for name in names}


def grey(v: float) -> np.ndarray:
    """The RGB grey [3] of level v."""
    return np.array([v, v, v])


TOUCH_DEFINITIONS = {
    "touches_per_episode": "predator-prey touches summed over steps and predators (openai's per-predator "
    "`benchmark_data` summed)",
    "touches_per_predator": "the same, averaged over the predators",
    "touch_steps_per_episode": "steps with at least one touch",
}


def touch_summary(m: dict) -> dict:
    """simple_tag and simple_world_comm: m["touches"] [25, episodes, predators] -> the `TOUCH_DEFINITIONS`."""
    touches = m["touches"]
    return dict(
        touches_per_episode=float(np.mean(touches.sum(-1).sum(0))),
        touches_per_predator=float(np.mean(touches.sum(0))),
        touch_steps_per_episode=float(np.mean((touches.sum(-1) > 0).sum(0))),
    )


def pursue_flee(env, state):
    """simple_tag and simple_world_comm's scripted policy: predators (the first `env.num_adversaries` agents) head
    for the nearest prey, prey away from the nearest predator. -> (targets [A, 2], messages [A] zeros)."""
    n, a = env.num_agents, env.num_adversaries
    pos = state.p_pos[:n]
    d = jnp.sum(jnp.square(pos[:a, None] - pos[None, a:]), -1)  # [A_adv, G]
    prey = pos[a:][jnp.argmin(d, axis=1)]
    threat = pos[:a][jnp.argmin(d, axis=0)]
    return jnp.concatenate([prey, 2 * pos[a:] - threat]), jnp.zeros((n,), jnp.int32)
