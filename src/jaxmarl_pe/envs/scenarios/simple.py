"""`simple`: one agent, one landmark; the debugging task (openai `scenarios/simple.py`, mpe2 `simple`).

Reward `-d(agent, landmark)^2` in both variants. Observation (4): [vel(2), rel(landmark)(2)].
Metrics: `dist` [] the agent-landmark distance.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxmarl_pe.envs.base import Group, MPEEnv, State, uniform


class Simple(MPEEnv):
    name = "simple"

    def __init__(self, variant: str = "paper", continuous_actions: bool = False):
        group = Group("agent", "good", ("agent_0",), 0, obs_dim=4, move=True, msg=0)
        self._build(variant, [group], num_landmarks=1, dim_c=0, size=[0.05, 0.05], movable=[True, False],
                    collide=[False, False], max_speed=[None, None], accel=[5.0],
                    continuous_actions=continuous_actions)

    def reset_state(self, key) -> State:
        p_pos = uniform(key, (2, 2), -1.0, 1.0)
        return State(p_pos=p_pos, p_vel=jnp.zeros_like(p_pos), c=jnp.zeros((1, 0), p_pos.dtype),
                     step=jnp.zeros((), jnp.int32))

    def observations(self, state: State) -> tuple:
        rel = state.p_pos[1] - state.p_pos[0]
        return (jnp.concatenate([state.p_vel[0], rel])[None],)

    def rewards(self, state: State) -> jax.Array:
        return -jnp.sum(jnp.square(state.p_pos[:1] - state.p_pos[1]), axis=-1)

    def metrics(self, state: State) -> dict:
        return {"dist": jnp.sqrt(jnp.sum(jnp.square(state.p_pos[0] - state.p_pos[1])))}
