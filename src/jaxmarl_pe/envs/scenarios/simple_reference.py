"""`simple_reference`: two agents each see a landmark colour that the *other* agent must reach, and
talk to tell it (Mordatch & Abbeel; openai `scenarios/simple_reference.py`, mpe2 `simple_reference` 1.1.1).

Agents agent_0, agent_1 (one group "agent", team good): movable, 10-dimensional messages, size 0.05,
no collisions. Entities: the 2 agents, then 3 landmarks coloured (.75,.25,.25), (.25,.75,.25), (.25,.25,.75).
`State.goal` [2] = goal_b of agent 0 and of agent 1: agent i sees goal_b(i)'s colour and agent 1-i must
reach goal_b(i).
Observation (21): [vel(2), rel(landmarks)(6), colour of goal_b(i)(3), other agent's c(10)].
With d_i = d(agent 1-i, goal_b(i)):
* paper: scenario reward -d_i^2, then every agent gets the collaborative sum -(d_0^2 + d_1^2).
* mpe2: r_i = (1 - local_ratio) * mean(-d_0, -d_1) + local_ratio * (-d_i) (plain distances).
`local_ratio` is used by the mpe2 variant only.
Metrics: `dist` [2], d_i for i = 0, 1 (openai and mpe2 define no benchmark_data for this scenario).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import NONPOSITIVE, Group, MPEEnv, State, uniform
from jaxmarl_pe.envs.spec import Spec, Style, shared_ranges

NUM_AGENTS = 2
NUM_LANDMARKS = 3
DIM_C = 10
LANDMARK_COLOURS = np.array([[0.75, 0.25, 0.25], [0.25, 0.75, 0.25], [0.25, 0.25, 0.75]])
OTHER = np.array([1, 0])  # the other agent of each agent


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes; m["dist"] [25, episodes, 2]."""
    return dict(final_dist=float(np.mean(m["dist"][-1])))


def scripted(env, state):
    """Agent i says goal_b(i) and heads for the landmark the other agent's message names.
    -> (targets [2, 2], messages [2])."""
    heard = jnp.argmax(state.c[::-1], axis=-1)  # what the other agent says
    return state.p_pos[NUM_AGENTS:][heard], state.goal.astype(jnp.int32)


def colours(env, state) -> np.ndarray:
    """[5, 3]: agent 1-i wears the colour of goal_b(i); landmarks red, green, blue."""
    agents = LANDMARK_COLOURS[np.asarray(state.goal)[::-1]]
    return np.concatenate([agents, LANDMARK_COLOURS])


class SimpleReference(MPEEnv):
    name = "simple_reference"
    spec = Spec(
        summary=summary,
        definitions={"final_dist": "mean over both agents of d(agent 1-i, goal_b(i)) at the episode's last step"},
        scripted=scripted,
        style=Style(colours),
        ranges=shared_ranges("local_ratio"),
    )

    def __init__(self, variant: str = "paper", local_ratio: float = 0.5, continuous_actions: bool = False):
        if not 0.0 <= local_ratio <= 1.0:
            raise ValueError(f"simple_reference: local_ratio={local_ratio!r} must lie in [0, 1]")
        self.local_ratio = float(local_ratio)
        group = Group(
            "agent",
            "good",
            ("agent_0", "agent_1"),
            0,
            obs_dim=2 + 2 * NUM_LANDMARKS + 3 + DIM_C * (NUM_AGENTS - 1),
            move=True,
            msg=DIM_C,
        )
        num_entities = NUM_AGENTS + NUM_LANDMARKS
        self._build(
            variant,
            [group],
            num_landmarks=NUM_LANDMARKS,
            dim_c=DIM_C,
            size=[0.05] * num_entities,
            movable=[True] * NUM_AGENTS + [False] * NUM_LANDMARKS,
            collide=[False] * num_entities,
            max_speed=[None] * num_entities,
            accel=[5.0] * NUM_AGENTS,
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        key_goal, key_pos = jax.random.split(key)
        goal = jax.random.randint(key_goal, (NUM_AGENTS,), 0, NUM_LANDMARKS, dtype=jnp.int32)
        p_pos = uniform(key_pos, (self.num_entities, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((NUM_AGENTS, DIM_C), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
            goal=goal,
        )

    def observations(self, state: State) -> tuple:
        pos, vel = state.p_pos[:NUM_AGENTS], state.p_vel[:NUM_AGENTS]
        rel_lm = state.p_pos[None, NUM_AGENTS:] - pos[:, None]  # [2, 3, 2]
        colour = jnp.asarray(LANDMARK_COLOURS, pos.dtype)[state.goal]  # [2, 3]
        return (jnp.concatenate([vel, rel_lm.reshape(NUM_AGENTS, -1), colour, state.c[OTHER]], axis=-1),)

    def _squared_distances(self, state: State):
        """[2] squared distance d_i^2 of agent 1-i to landmark goal_b(i)."""
        target = state.p_pos[NUM_AGENTS + state.goal]  # [2, 2]
        return jnp.sum(jnp.square(state.p_pos[OTHER] - target), axis=-1)

    def _distances(self, state: State):
        """[2] d_i; an agent exactly on its landmark gives 0 with a zero (not NaN) gradient."""
        sq = self._squared_distances(state)
        nonzero = sq > 0
        return jnp.sqrt(jnp.where(nonzero, sq, 1.0)) * nonzero

    def rewards(self, state: State) -> jax.Array:
        if self.variant == "paper":
            return jnp.full((NUM_AGENTS,), -jnp.sum(self._squared_distances(state)))
        local = -self._distances(state)
        return jnp.mean(local) * (1 - self.local_ratio) + local * self.local_ratio

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): minus (squared) distances is never
        above 0."""
        return {"good": NONPOSITIVE}

    def metrics(self, state: State) -> dict:
        return {"dist": self._distances(state)}
