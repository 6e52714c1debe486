"""What a scenario declares besides its dynamics, as plain data and functions: `Spec`.

A scenario class sets `spec = Spec(...)`; the drivers read it through `envs.registry.scenario_spec(name)`:
* `evaluate.summarize` calls `summary(m)`, the scenario's headline metrics of one seed's episodes, and
  `definitions` documents each of them (a metric with a threshold, `name@<r>`, is defined once);
* `render.policies` calls `scripted(env, state)`, the targets and messages of its scripted policy;
* `render.draw` reads `style`: the entities' colours and two flags, no drawing calls (envs import no matplotlib
  or pillow; the entities' sizes are the env's own `env.size`);
* `config` turns `ranges`, the valid values of its numeric arguments (`ArgRange`), into its `Range`s.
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
    """Valid values of one numeric scenario argument: `kind` int or float, finite, within [low, high]
    (`low_open` / `high_open` exclude an end). Plain data: `fields.Range` is built from these fields."""

    kind: type
    low: float
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False


def count(low: int = 1) -> ArgRange:
    """An integer argument >= low (a team or landmark count)."""
    return ArgRange(int, low)


def positive() -> ArgRange:
    """A float argument > 0 (a speed or an acceleration)."""
    return ArgRange(float, 0.0, low_open=True)


def fraction() -> ArgRange:
    """A float argument in [0, 1] (a mixing weight)."""
    return ArgRange(float, 0.0, 1.0)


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
    style: a `Style`. ranges: {argument: ArgRange} of the scenario's numeric `__init__` arguments.
    """

    summary: Callable | None = None
    definitions: Mapping[str, str] = dataclasses.field(default_factory=dict)
    scripted: Callable | None = None
    style: Style | None = None
    ranges: Mapping[str, ArgRange] = dataclasses.field(default_factory=dict)


# --- pieces shared by two scenarios -------------------------------------------------------------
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
