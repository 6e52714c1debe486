"""`simple`: one agent, one landmark; the debugging task (openai `scenarios/simple.py`, mpe2 `simple`).

Reward `-d(agent, landmark)^2` in both variants. Observation (4): [vel(2), rel(landmark)(2)].
Metrics: `dist` [] the agent-landmark distance.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import NONPOSITIVE, Group, MPEEnv, State, uniform
from jaxmarl_pe.envs.spec import Spec, Style, grey


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes; m["dist"] [25, episodes]."""
    return dict(final_dist=float(np.mean(m["dist"][-1])))


def scripted(env, state):
    """The agent heads for the landmark. -> (targets [1, 2], messages [1])."""
    return state.p_pos[1:2], jnp.zeros((1,), jnp.int32)


def colours(env, state) -> np.ndarray:
    """[2, 3]: the agent dark grey, the landmark red."""
    return np.stack([grey(0.25), np.array([0.75, 0.25, 0.25])])


class Simple(MPEEnv):
    name = "simple"
    spec = Spec(
        summary=summary,
        definitions={"final_dist": "mean distance of the agent to the landmark at the episode's last step"},
        scripted=scripted,
        style=Style(colours),
    )

    def __init__(self, variant: str = "paper", continuous_actions: bool = False):
        group = Group("agent", "good", ("agent_0",), 0, obs_dim=4, move=True, msg=0)
        self._build(
            variant,
            [group],
            num_landmarks=1,
            dim_c=0,
            size=[0.05, 0.05],
            movable=[True, False],
            collide=[False, False],
            max_speed=[None, None],
            accel=[5.0],
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        p_pos = uniform(key, (2, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos, p_vel=jnp.zeros_like(p_pos), c=jnp.zeros((1, 0), p_pos.dtype), step=jnp.zeros((), jnp.int32)
        )

    def observations(self, state: State) -> tuple:
        rel = state.p_pos[1] - state.p_pos[0]
        return (jnp.concatenate([state.p_vel[0], rel])[None],)

    def rewards(self, state: State) -> jax.Array:
        return -jnp.sum(jnp.square(state.p_pos[:1] - state.p_pos[1]), axis=-1)

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): -d^2 is never above 0."""
        return {"good": NONPOSITIVE}

    def metrics(self, state: State) -> dict:
        return {"dist": jnp.sqrt(jnp.sum(jnp.square(state.p_pos[0] - state.p_pos[1])))}
