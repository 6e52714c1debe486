"""`simple_world_comm`: predator-prey with food, forests and a leader that can talk (the paper's video).

openai `scenarios/simple_world_comm.py` (paper) and mpe2 `simple_world_comm` 1.1.1.

Agents, in order: leadadversary_0 (the only speaker, message length 4), adversary_0..A-2, then
agent_0..G-1. Adversaries: size 0.075, accel 3, max speed 1.0; good agents: size 0.045, accel 4,
max speed 1.3; all collide. Landmarks, in order: O obstacles (size 0.2, collide), F food (0.03) and
T forests (0.3), all immovable, food and forests without collisions. dim_c = 4.

Reset: agents U(-1, 1)^2; every landmark U(-0.9, 0.9)^2 (openai and mpe2 draw food and forests twice
and keep the second draw, which is the same distribution as one draw).

Forests: in(x, t) = d(x, forest t) < size_x + 0.3 (strict). Another agent o is visible to observer s
when s is the leader, or s and o share a forest, or neither is in any forest; an invisible agent's
relative position (and, for a good agent, its velocity) reads (0, 0).

Observations ("rel(x)" = x's position minus the observer's; others in `env.agents` order without
the observer; flags(s) = +1/-1 per forest for in(s, t)):
* leader and adversaries (4 + 2(O+F+T) + 2(A+G-1) + 2G + T + 4, 34 at the defaults):
  [vel, pos, rel(landmarks), rel(others), vel(good agents), flags, leader's c(4)];
* good agents (4 + 2(O+F+T) + 2(A+G-1) + T + 2(G-1), 28 at the defaults):
  [vel, pos, rel(landmarks), rel(others), flags, vel(other good agents)]; the flags come *before*
  the velocities here and after them for adversaries, as in both references.

Rewards, with touch(a, g) = d(a, g) < size_a + size_g and eat(g, f) = d(g, f) < size_g + size_f:
* good g: -5 #{a : touch(a, g)} - 2 sum_{x,y} bound(|p_g|) + 2 #{f : eat(g, f)} + shaping, where the
  shaping is +0.05 min_f d(g, f) in "paper" (openai's sign, which rewards staying away from food)
  and -0.05 min_f d(g, f) in "mpe2";
* every adversary (leader included) a: -0.1 min_g d(g, a) + 5 #{(a', g) : touch(a', g)}.
Not summed over agents.

Metrics: `touches` [A] int32, the number of good agents each adversary touches this step (openai's
benchmark_data; the paper's touches per episode are its sum over steps and adversaries), and
`food` [G] int32, 1 where good agent g is on some food (eat(g, f) for some f), else 0.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import EITHER_SIGN, Group, MPEEnv, State, bound_penalty, others_index, uniform
from jaxmarl_pe.envs.spec import TOUCH_DEFINITIONS, Spec, Style, count, grey, pursue_flee, shared_ranges, touch_summary

ADVERSARY_SIZE = 0.075
GOOD_SIZE = 0.045
OBSTACLE_SIZE = 0.2
FOOD_SIZE = 0.03
FOREST_SIZE = 0.3
DIM_C = 4
TOUCH_REWARD = 5.0
FOOD_REWARD = 2.0
BOUND_WEIGHT = 2.0
FOOD_SHAPING = 0.05
CHASE_SHAPING = 0.1


def _check_count(name, value, minimum, why=""):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"simple_world_comm: {name}={value!r} must be an integer >= {minimum}{why}")


def _dist(x, y):
    """x: [m, 2], y: [k, 2] -> [m, k] Euclidean distances."""
    return jnp.sqrt(jnp.sum(jnp.square(x[:, None] - y[None]), axis=-1))


def colours(env, state) -> np.ndarray:
    """[A + G + L, 3]: adversaries light red (the leader darker), good agents light green; obstacles dark grey,
    food blue, forests pale green."""
    a, g = env.num_adversaries, env.num_good
    adversaries = np.tile([0.95, 0.45, 0.45], (a, 1))
    adversaries[0] -= 0.3  # the leader
    landmarks = np.concatenate(
        [
            np.tile(grey(0.25), (env.num_obstacles, 1)),
            np.tile([0.15, 0.15, 0.65], (env.num_food, 1)),
            np.tile([0.6, 0.9, 0.6], (env.num_forests, 1)),
        ]
    )
    return np.concatenate([adversaries, np.tile([0.45, 0.95, 0.45], (g, 1)), landmarks])


class SimpleWorldComm(MPEEnv):
    name = "simple_world_comm"
    spec = Spec(
        summary=touch_summary,
        definitions=TOUCH_DEFINITIONS,
        scripted=pursue_flee,
        style=Style(colours),
        ranges=shared_ranges("num_good", "num_adversaries", "num_obstacles")
        | {
            "num_food": count("food landmarks (a good agent on one is rewarded)"),
            "num_forests": count(
                "forests: landmarks that hide the agents in them from those outside (the leader sees all)", 0
            ),
        },
    )

    def __init__(
        self,
        variant: str = "paper",
        num_good: int = 2,
        num_adversaries: int = 4,
        num_obstacles: int = 1,
        num_food: int = 2,
        num_forests: int = 2,
        continuous_actions: bool = False,
    ):
        _check_count("num_good", num_good, 1, " (adversaries are shaped by the nearest good agent)")
        _check_count("num_adversaries", num_adversaries, 1, " (the leader is an adversary)")
        _check_count("num_obstacles", num_obstacles, 0)
        _check_count("num_food", num_food, 1, " (good agents are shaped by the nearest food)")
        _check_count("num_forests", num_forests, 0)
        a, g = num_adversaries, num_good
        n = a + g
        self.num_adversaries, self.num_good = a, g
        self.num_obstacles, self.num_food, self.num_forests = num_obstacles, num_food, num_forests
        self.others = others_index(n)  # [N, N-1]
        self.good_others = others_index(g) + a  # [G, G-1] entity indices of the other good agents
        agent_size = [ADVERSARY_SIZE] * a + [GOOD_SIZE] * g
        self.is_leader = np.arange(n) == 0
        num_landmarks = num_obstacles + num_food + num_forests
        common = 4 + 2 * num_landmarks + 2 * (n - 1) + num_forests
        adv_obs, good_obs = common + 2 * g + DIM_C, common + 2 * (g - 1)
        groups = [Group("leadadversary", "adversary", ("leadadversary_0",), 0, obs_dim=adv_obs, move=True, msg=DIM_C)]
        if a > 1:
            groups.append(
                Group(
                    "adversary",
                    "adversary",
                    tuple(f"adversary_{i}" for i in range(a - 1)),
                    1,
                    obs_dim=adv_obs,
                    move=True,
                    msg=0,
                )
            )
        groups.append(
            Group("agent", "good", tuple(f"agent_{i}" for i in range(g)), a, obs_dim=good_obs, move=True, msg=0)
        )
        self._build(
            variant,
            groups,
            num_landmarks=num_landmarks,
            dim_c=DIM_C,
            size=agent_size + [OBSTACLE_SIZE] * num_obstacles + [FOOD_SIZE] * num_food + [FOREST_SIZE] * num_forests,
            movable=[True] * n + [False] * num_landmarks,
            collide=[True] * (n + num_obstacles) + [False] * (num_food + num_forests),
            max_speed=[1.0] * a + [1.3] * g + [None] * num_landmarks,
            accel=[3.0] * a + [4.0] * g,
            continuous_actions=continuous_actions,
        )
        self.food_slice = slice(n + num_obstacles, n + num_obstacles + num_food)
        self.forest_slice = slice(n + num_obstacles + num_food, self.num_entities)

    def reset_state(self, key) -> State:
        k_agents, k_landmarks = jax.random.split(key)
        agents = uniform(k_agents, (self.num_agents, 2), -1.0, 1.0)
        landmarks = uniform(k_landmarks, (self.num_landmarks, 2), -0.9, 0.9)
        p_pos = jnp.concatenate([agents, landmarks])
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((self.num_agents, DIM_C), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
        )

    def _visible(self, in_forest):
        """in_forest: [N, T] bool -> [N, N] bool, visible[s, o] (the diagonal is unused)."""
        share = jnp.any(in_forest[:, None] & in_forest[None], axis=-1)
        outside = ~jnp.any(in_forest, axis=-1)
        return self.is_leader[:, None] | share | (outside[:, None] & outside[None])

    def observations(self, state: State) -> tuple:
        a, g, n = self.num_adversaries, self.num_good, self.num_agents
        pos, vel = state.p_pos[:n], state.p_vel[:n]
        # Radii as a fresh host array per trace: jax 0.10.2 can reuse a cached device copy of a
        # long-lived numpy constant across jax_enable_x64 modes (float32 buffer in a float64 program).
        radius = np.array([ADVERSARY_SIZE] * a + [GOOD_SIZE] * g)[:, None] + FOREST_SIZE  # [N, 1]
        in_forest = _dist(pos, state.p_pos[self.forest_slice]) < radius  # [N, T]
        visible = self._visible(in_forest)
        rows = np.arange(n)[:, None]
        rel_landmarks = (state.p_pos[None, n:] - pos[:, None]).reshape(n, -1)  # [N, 2(O+F+T)]
        rel_others = jnp.where(visible[rows, self.others][..., None], pos[self.others] - pos[:, None], 0.0)
        flags = jnp.where(in_forest, 1.0, -1.0).astype(pos.dtype)  # [N, T]
        own = jnp.concatenate([vel, pos, rel_landmarks, rel_others.reshape(n, -1)], axis=-1)
        goods = np.arange(a, n)
        adv_good_vel = jnp.where(visible[:a, goods][..., None], vel[None, goods], 0.0).reshape(a, 2 * g)
        good_good_vel = jnp.where(visible[rows[a:], self.good_others][..., None], vel[self.good_others], 0.0).reshape(
            g, 2 * (g - 1)
        )
        leader_c = jnp.broadcast_to(state.c[0], (a, DIM_C))
        adversary = jnp.concatenate([own[:a], adv_good_vel, flags[:a], leader_c], axis=-1)
        good = jnp.concatenate([own[a:], flags[a:], good_good_vel], axis=-1)
        return (adversary[:1],) + ((adversary[1:],) if a > 1 else ()) + (good,)

    def _touches(self, state: State):
        """[A, G] bool: adversary a touches good agent g."""
        a, n = self.num_adversaries, self.num_agents
        return _dist(state.p_pos[:a], state.p_pos[a:n]) < ADVERSARY_SIZE + GOOD_SIZE

    def _food_dist(self, state: State):
        """[G, F] distances from each good agent to each food."""
        return _dist(state.p_pos[self.num_adversaries : self.num_agents], state.p_pos[self.food_slice])

    def rewards(self, state: State) -> jax.Array:
        a, n = self.num_adversaries, self.num_agents
        dtype = state.p_pos.dtype
        touch = self._touches(state)
        food_dist = self._food_dist(state)
        shaping_sign = 1.0 if self.variant == "paper" else -1.0
        good = (
            -TOUCH_REWARD * jnp.sum(touch, axis=0).astype(dtype)
            - BOUND_WEIGHT * jnp.sum(bound_penalty(jnp.abs(state.p_pos[a:n])), axis=-1)
            + FOOD_REWARD * jnp.sum(food_dist < GOOD_SIZE + FOOD_SIZE, axis=-1).astype(dtype)
            + shaping_sign * FOOD_SHAPING * jnp.min(food_dist, axis=-1)
        )
        nearest_good = jnp.min(_dist(state.p_pos[:a], state.p_pos[a:n]), axis=-1)  # [A]
        adversary = -CHASE_SHAPING * nearest_good + TOUCH_REWARD * jnp.sum(touch).astype(dtype)
        return jnp.concatenate([adversary, good])

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): the adversaries' -0.1 min d + 5 per
        touch and the good agents' food bonus against touches and the boundary both take either sign."""
        return {"adversary": EITHER_SIGN, "good": EITHER_SIGN}

    def metrics(self, state: State) -> dict:
        on_food = jnp.any(self._food_dist(state) < GOOD_SIZE + FOOD_SIZE, axis=-1)
        return {"touches": jnp.sum(self._touches(state), axis=1, dtype=jnp.int32), "food": on_food.astype(jnp.int32)}
