"""`simple_tag` (predator-prey): slower adversaries (predators) chase faster good agents (prey).

openai `scenarios/simple_tag.py` (paper) and mpe2 `simple_tag` 1.1.1; the scenario is the same in
both variants (only base.py's integration order and action clipping differ).

Agents, in order: adversary_0..A-1 (size 0.075, accel `adversary_accel`, max speed
`adversary_max_speed`), then agent_0..G-1 (size 0.05, accel `good_accel`, max speed
`good_max_speed`); all collide and are silent (dim_c 2, c always zero). Landmarks: L obstacles
(size 0.2, collide, immovable). The defaults are the paper's PP1 setting ("prey 30% faster":
1.3 vs 1.0); the paper's PP2 ("prey 100% faster") is taken as `good_max_speed=2.0`. Mind that the cap binds only
above the speed the push reaches, accel * dt / damping = 0.4 * accel: 1.6 for the prey at accel 4 (1.2 for the
predators, so their cap of 1.0 binds). So `good_max_speed=2.0` alone makes the prey 60% faster, not 100%; a top
speed of 2.0 needs `good_accel >= 5`.

Reset: agents U(-1, 1)^2, obstacles U(-0.9, 0.9)^2, velocities and messages zero.

Observation of agent i: [vel(2), pos(2), rel(obstacles)(2L), rel(other agents)(2(A+G-1)),
vel(other good agents)], i.e. adversary 4 + 2L + 2(A+G-1) + 2G and good 4 + 2L + 2(A+G-1) + 2(G-1)
(16 and 14 at the defaults). "rel(x)" is x's position minus the observer's; others are in
`env.agents` order without the observer.

Rewards, with touch(a, g) = d(adversary a, good g) < size_a + size_g (strict):
* good g: -10 * #{a : touch(a, g)} - sum over x, y of bound(|p_g|) (see `base.bound_penalty`);
* every adversary: +10 * #{(a, g) : touch(a, g)} (one team reward). Not summed over agents.

`shaped=True` turns on openai's `shape` flag (hard-coded False in both of its reward functions, and in
mpe2's): good g also gets +0.1 * sum over adversaries a of d(g, a), and every adversary also gets
-0.1 * sum over adversaries a of min over good g of d(a, g) (again one team reward). Off by default, as
released; the appendix study uses it as a lever on Table 3's touch counts.

Metrics: `touches` [A] int32, the number of good agents each adversary touches this step
(openai's benchmark_data); the paper's "# touches per episode" is its sum over steps and adversaries.
"""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import (
    EITHER_SIGN,
    NONNEGATIVE,
    NONPOSITIVE,
    Group,
    MPEEnv,
    State,
    bound_penalty,
    others_index,
    uniform,
)
from jaxmarl_pe.envs.spec import (
    TOUCH_DEFINITIONS,
    Spec,
    Style,
    grey,
    positive,
    pursue_flee,
    shared_ranges,
    touch_summary,
)

ADVERSARY_SIZE = 0.075
GOOD_SIZE = 0.05
OBSTACLE_SIZE = 0.2
TOUCH_REWARD = 10.0
SHAPE_WEIGHT = 0.1  # openai's `shape` branch


def _check_count(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"simple_tag: {name}={value!r} must be an integer >= {minimum}")


def _check_positive(name, value):
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not (math.isfinite(value) and value > 0):
        raise ValueError(f"simple_tag: {name}={value!r} must be a finite number > 0")


def colours(env, state) -> np.ndarray:
    """[A + G + L, 3]: predators red, prey green, obstacles dark grey."""
    a, g = env.num_adversaries, env.num_good
    return np.concatenate(
        [
            np.tile([0.85, 0.35, 0.35], (a, 1)),
            np.tile([0.35, 0.85, 0.35], (g, 1)),
            np.tile(grey(0.25), (env.num_landmarks, 1)),
        ]
    )


class SimpleTag(MPEEnv):
    name = "simple_tag"
    spec = Spec(
        summary=touch_summary,
        definitions=TOUCH_DEFINITIONS,
        scripted=pursue_flee,
        style=Style(colours),
        ranges=shared_ranges("num_good", "num_adversaries", "num_obstacles")
        | {
            "good_max_speed": positive(
                "the prey's speed cap (1.3: the paper's PP1; 2.0, its PP2, is reached only with good_accel >= 5: the "
                "push tops out at 0.4 x accel)"
            ),
            "good_accel": positive("the prey's acceleration (openai's; the study's accel5 lever sets 5)"),
            "adversary_max_speed": positive("the predators' speed cap (openai's)"),
            "adversary_accel": positive("the predators' acceleration (openai's)"),
        },
        options={
            "shaped": "openai's `shape` flag (off as released): each prey also gets +0.1 x its distances to the "
            "predators summed, the predators -0.1 x the sum of each one's distance to its nearest prey"
        },
    )

    def __init__(
        self,
        variant: str = "paper",
        num_good: int = 1,
        num_adversaries: int = 3,
        num_obstacles: int = 2,
        good_max_speed: float = 1.3,
        good_accel: float = 4.0,
        adversary_max_speed: float = 1.0,
        adversary_accel: float = 3.0,
        continuous_actions: bool = False,
        shaped: bool = False,
    ):
        if not isinstance(shaped, bool):
            raise ValueError(f"simple_tag: shaped={shaped!r} must be true or false")
        self.shaped = shaped
        _check_count("num_good", num_good, 1)
        _check_count("num_adversaries", num_adversaries, 1)
        _check_count("num_obstacles", num_obstacles, 0)
        for arg, value in (
            ("good_max_speed", good_max_speed),
            ("good_accel", good_accel),
            ("adversary_max_speed", adversary_max_speed),
            ("adversary_accel", adversary_accel),
        ):
            _check_positive(arg, value)
        a, g, n_obs = num_adversaries, num_good, num_obstacles
        n = a + g
        self.num_adversaries, self.num_good, self.num_obstacles = a, g, n_obs
        self.others = others_index(n)  # [N, N-1]
        self.good_others = others_index(g) + a  # [G, G-1] entity indices of the other good agents
        common = 4 + 2 * n_obs + 2 * (n - 1)
        groups = [
            Group(
                "adversary",
                "adversary",
                tuple(f"adversary_{i}" for i in range(a)),
                0,
                obs_dim=common + 2 * g,
                move=True,
                msg=0,
            ),
            Group(
                "agent",
                "good",
                tuple(f"agent_{i}" for i in range(g)),
                a,
                obs_dim=common + 2 * (g - 1),
                move=True,
                msg=0,
            ),
        ]
        self._build(
            variant,
            groups,
            num_landmarks=n_obs,
            dim_c=2,
            size=[ADVERSARY_SIZE] * a + [GOOD_SIZE] * g + [OBSTACLE_SIZE] * n_obs,
            movable=[True] * n + [False] * n_obs,
            collide=[True] * (n + n_obs),
            max_speed=[adversary_max_speed] * a + [good_max_speed] * g + [None] * n_obs,
            accel=[adversary_accel] * a + [good_accel] * g,
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        k_agents, k_obstacles = jax.random.split(key)
        agents = uniform(k_agents, (self.num_agents, 2), -1.0, 1.0)
        obstacles = uniform(k_obstacles, (self.num_obstacles, 2), -0.9, 0.9)
        p_pos = jnp.concatenate([agents, obstacles])
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((self.num_agents, 2), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
        )

    def observations(self, state: State) -> tuple:
        a, n = self.num_adversaries, self.num_agents
        pos, vel = state.p_pos[:n], state.p_vel[:n]
        rel_obstacles = (state.p_pos[None, n:] - pos[:, None]).reshape(n, -1)  # [N, 2L]
        rel_others = (pos[self.others] - pos[:, None]).reshape(n, -1)  # [N, 2(N-1)]
        own = jnp.concatenate([vel, pos, rel_obstacles, rel_others], axis=-1)
        good_vel = jnp.broadcast_to(vel[a:].reshape(1, -1), (a, 2 * self.num_good))  # [A, 2G]
        other_good_vel = vel[self.good_others].reshape(self.num_good, -1)  # [G, 2(G-1)]
        return (jnp.concatenate([own[:a], good_vel], axis=-1), jnp.concatenate([own[a:], other_good_vel], axis=-1))

    def _distances(self, state: State):
        """[A, G]: distance from adversary a to good agent g."""
        a, n = self.num_adversaries, self.num_agents
        return jnp.sqrt(jnp.sum(jnp.square(state.p_pos[:a, None] - state.p_pos[None, a:n]), axis=-1))

    def _touches(self, state: State):
        """[A, G] bool: adversary a touches good agent g."""
        return self._distances(state) < ADVERSARY_SIZE + GOOD_SIZE

    def rewards(self, state: State) -> jax.Array:
        a, n = self.num_adversaries, self.num_agents
        dist = self._distances(state)
        touch = dist < ADVERSARY_SIZE + GOOD_SIZE
        dtype = state.p_pos.dtype
        adversary = jnp.full((a,), TOUCH_REWARD * jnp.sum(touch), dtype)
        good = -TOUCH_REWARD * jnp.sum(touch, axis=0).astype(dtype) - jnp.sum(
            bound_penalty(jnp.abs(state.p_pos[a:n])), axis=-1
        )
        if self.shaped:
            adversary = adversary - SHAPE_WEIGHT * jnp.sum(jnp.min(dist, axis=1))
            good = good + SHAPE_WEIGHT * jnp.sum(dist, axis=0)
        return jnp.concatenate([adversary, good])

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): released (unshaped): the predators' +10
        per touch is never below 0 and the prey's touches and boundary penalty never above 0; `shaped=True`
        adds distance terms of the other sign to both."""
        return (
            {"adversary": EITHER_SIGN, "good": EITHER_SIGN}
            if self.shaped
            else {"adversary": NONNEGATIVE, "good": NONPOSITIVE}
        )

    def metrics(self, state: State) -> dict:
        return {"touches": jnp.sum(self._touches(state), axis=1, dtype=jnp.int32)}
