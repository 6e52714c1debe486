"""`simple_push` (keep-away): a good agent goes to the goal landmark, an adversary that does not know
which landmark it is keeps it away.

openai `scenarios/simple_push.py` (paper) and mpe2 `simple_push_v3` 1.1.1; both are fixed at one
adversary, one good agent and two landmarks, and their rewards and observations are the same (the
variants differ only in the integration order, handled by the base class).
Entities: adversary_0, agent_0 (both collide), landmarks 0, 1 with colours 0.1 + 0.8 at channel l+1.
`State.goal` [] is the goal landmark (shared by both agents, openai's goal_a); the good agent's colour
0.25 + 0.5 at channel goal+1 is part of its observation.
Observations: adversary (8) = [vel(2), rel(landmarks)(4), rel(agent)(2)];
good (19) = [vel(2), rel(goal)(2), own colour(3), rel(landmarks)(4), landmark colours(6), rel(adversary)(2)].
With d_adv, d_agent the two agents' distances to the goal:
good reward -d_agent; adversary reward d_agent - d_adv (not shared, both variants).
Metrics: `adversary_dist` [] = d_adv and `agent_dist` [] = d_agent.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import EITHER_SIGN, NONPOSITIVE, Group, MPEEnv, State, uniform
from jaxmarl_pe.envs.spec import Spec, Style

NUM_LANDMARKS = 2
# Landmark l is grey 0.1 with 0.8 added to colour channel l + 1.
LANDMARK_COLOURS = 0.1 + 0.8 * np.eye(3)[1 : NUM_LANDMARKS + 1]  # [L, 3]

DEFINITIONS = {
    "adversary_goal_frames": "steps per episode the adversary is within 0.1 of the goal",
    "adversary_goal_frames@<r>": "the same within 0.05 (`@0.05`, the agent's own radius: MPE e4d8133's unreleased "
    "ensemble_push counts its success so)",
    "agent_final_dist": "mean distance of the good agent to the goal at the episode's last step",
}


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes (`DEFINITIONS`); m: adversary_dist, agent_dist [25, episodes]."""
    out = dict(
        adversary_goal_frames=float(np.mean((m["adversary_dist"] < 0.1).sum(0))),
        agent_final_dist=float(np.mean(m["agent_dist"][-1])),
    )
    # MPE e4d8133's ensemble_push counts success within the agent's own radius, 0.05
    out["adversary_goal_frames@0.05"] = float(np.mean((m["adversary_dist"] <= 0.05).sum(0)))
    return out


def scripted(env, state):
    """Both agents head for the goal. -> (targets [2, 2], messages [2] zeros)."""
    return jnp.broadcast_to(state.p_pos[2:][state.goal], (2, 2)), jnp.zeros((2,), jnp.int32)


def colours(env, state) -> np.ndarray:
    """[4, 3]: the adversary red, the good agent 0.25 + 0.5 at the goal's channel, the landmarks'."""
    good = 0.25 + 0.5 * np.eye(3)[int(state.goal) + 1]
    return np.concatenate([np.stack([np.array([0.75, 0.25, 0.25]), good]), LANDMARK_COLOURS])


class SimplePush(MPEEnv):
    name = "simple_push"
    spec = Spec(summary=summary, definitions=DEFINITIONS, scripted=scripted, style=Style(colours))

    def __init__(self, variant: str = "paper", continuous_actions: bool = False):
        adversary = Group(
            "adversary", "adversary", ("adversary_0",), 0, obs_dim=2 + 2 * NUM_LANDMARKS + 2, move=True, msg=0
        )
        agent = Group(
            "agent",
            "good",
            ("agent_0",),
            1,
            obs_dim=2 + 2 + 3 + 2 * NUM_LANDMARKS + 3 * NUM_LANDMARKS + 2,
            move=True,
            msg=0,
        )
        e = 2 + NUM_LANDMARKS
        self._build(
            variant,
            [adversary, agent],
            num_landmarks=NUM_LANDMARKS,
            dim_c=2,
            size=[0.05] * e,
            movable=[True, True] + [False] * NUM_LANDMARKS,
            collide=[True, True] + [False] * NUM_LANDMARKS,
            max_speed=[None] * e,
            accel=[5.0, 5.0],
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        key_goal, key_pos = jax.random.split(key)
        goal = jax.random.randint(key_goal, (), 0, NUM_LANDMARKS, jnp.int32)
        p_pos = uniform(key_pos, (self.num_entities, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((2, 2), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
            goal=goal,
        )

    def observations(self, state: State) -> tuple:
        dtype = state.p_pos.dtype
        pos, vel, lm = state.p_pos[:2], state.p_vel[:2], state.p_pos[2:]
        rel_lm = lm[None] - pos[:, None]  # [2, L, 2]
        own_colour = 0.25 + 0.5 * jax.nn.one_hot(state.goal + 1, 3, dtype=dtype)
        adversary = jnp.concatenate([vel[0], rel_lm[0].reshape(-1), pos[1] - pos[0]])
        agent = jnp.concatenate(
            [
                vel[1],
                lm[state.goal] - pos[1],
                own_colour,
                rel_lm[1].reshape(-1),
                jnp.asarray(LANDMARK_COLOURS, dtype).reshape(-1),
                pos[0] - pos[1],
            ]
        )
        return adversary[None], agent[None]

    def _goal_dists(self, state: State):
        """[2] distances of adversary_0 and agent_0 to the goal landmark."""
        return jnp.sqrt(jnp.sum(jnp.square(state.p_pos[:2] - state.p_pos[2 + state.goal]), axis=-1))

    def rewards(self, state: State) -> jax.Array:
        d = self._goal_dists(state)
        return jnp.stack([d[1] - d[0], -d[1]])

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): the adversary's d_agent - d_adv takes
        either sign; the good agent's -d_agent is never above 0."""
        return {"adversary": EITHER_SIGN, "good": NONPOSITIVE}

    def metrics(self, state: State) -> dict:
        d = self._goal_dists(state)
        return {"adversary_dist": d[0], "agent_dist": d[1]}
