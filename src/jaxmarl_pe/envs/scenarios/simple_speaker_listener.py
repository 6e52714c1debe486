"""`simple_speaker_listener` (cooperative communication): a speaker sees the goal colour and talks; a
listener hears and moves.

openai `scenarios/simple_speaker_listener.py` (paper) and mpe2 `simple_speaker_listener_v4` 1.1.1.
Entities: speaker_0 (immovable, says a 3-vector), listener_0 (moves, silent), then landmarks 0..2 with
colours 0.15 + 0.5 * one_hot(l); `State.goal` [] is the goal landmark (the speaker's goal_b).
Observations: speaker (3) = [goal landmark colour]; listener (11) = [vel(2), rel(landmarks)(6),
speaker's c(3)].
With d = d(listener, goal), the scenario reward of both agents is -d^2:
* paper: openai's world is collaborative, so each agent gets the sum over the two agents, -2 d^2
  (openai MPE since 6ed7cac, July 2018, which 83ba4d1 follows).
* mpe2: each agent gets -d^2.
`shared_reward` overrides the variant's choice: `shared_reward=False` under `variant="paper"` is the
2017 environment the paper ran (the compiled scenario of MPE e4d8133 has no `collaborative` flag, so
each agent got its own -d^2); `True` under mpe2 gives the shared sum.
`distance_reward="linear"` replaces d^2 by d (-d, or -2d shared): NOT the paper's task, a probe of
how much the flat slope of d^2 near the goal costs (the default "squared" is every reference's).
Metrics: `dist` [] = d (target reach, d under a threshold, is formed at evaluation time; the paper's
"average distance" is most likely d^2, see `jaxmarl_pe.evaluate`); `speed` [] = the listener's speed;
`goal_nearest` [] = 1.0 when the goal is the landmark nearest the listener (the message was
understood), else 0.0.
"""
from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxmarl_pe.envs.base import Group, MPEEnv, State, uniform

NUM_LANDMARKS = 3
DIM_C = 3


class SimpleSpeakerListener(MPEEnv):
    name = "simple_speaker_listener"

    def __init__(self, variant: str = "paper", continuous_actions: bool = False, shared_reward: bool | None = None,
                 distance_reward: str = "squared"):
        if shared_reward is not None and not isinstance(shared_reward, bool):
            raise ValueError(f"shared_reward={shared_reward!r} must be true, false or null (the variant's choice)")
        if distance_reward not in ("squared", "linear"):
            raise ValueError(f"distance_reward={distance_reward!r} is not one of ['squared', 'linear']")
        self.distance_reward = distance_reward
        speaker = Group("speaker", "good", ("speaker_0",), 0, obs_dim=3, move=False, msg=DIM_C)
        listener = Group("listener", "good", ("listener_0",), 1, obs_dim=2 + 2 * NUM_LANDMARKS + DIM_C,
                         move=True, msg=0)
        e = 2 + NUM_LANDMARKS
        self._build(variant, [speaker, listener], num_landmarks=NUM_LANDMARKS, dim_c=DIM_C,
                    size=[0.075, 0.075] + [0.04] * NUM_LANDMARKS, movable=[False, True] + [False] * NUM_LANDMARKS,
                    collide=[False] * e, max_speed=[None] * e, accel=[5.0, 5.0],
                    continuous_actions=continuous_actions)
        self.shared_reward = (variant == "paper") if shared_reward is None else shared_reward

    def reset_state(self, key) -> State:
        key_goal, key_pos = jax.random.split(key)
        goal = jax.random.randint(key_goal, (), 0, NUM_LANDMARKS, jnp.int32)
        p_pos = uniform(key_pos, (self.num_entities, 2), -1.0, 1.0)
        return State(p_pos=p_pos, p_vel=jnp.zeros_like(p_pos), c=jnp.zeros((2, DIM_C), p_pos.dtype),
                     step=jnp.zeros((), jnp.int32), goal=goal)

    def observations(self, state: State) -> tuple:
        dtype = state.p_pos.dtype
        goal_colour = 0.15 + 0.5 * jax.nn.one_hot(state.goal, NUM_LANDMARKS, dtype=dtype)
        rel_lm = state.p_pos[2:] - state.p_pos[1]  # [L, 2]
        listener = jnp.concatenate([state.p_vel[1], rel_lm.reshape(-1), state.c[0]])
        return goal_colour[None], listener[None]

    def _dist_sq(self, state: State):
        return jnp.sum(jnp.square(state.p_pos[1] - state.p_pos[2 + state.goal]))

    def rewards(self, state: State) -> jax.Array:
        r = -self._dist_sq(state) if self.distance_reward == "squared" else -jnp.sqrt(self._dist_sq(state))
        if self.shared_reward:
            r = r + r  # the collaborative sum of the two agents' identical rewards
        return jnp.full((2,), r)

    def metrics(self, state: State) -> dict:
        to_landmarks = jnp.sum(jnp.square(state.p_pos[2:] - state.p_pos[1]), -1)  # [L]
        return {"dist": jnp.sqrt(self._dist_sq(state)), "speed": jnp.sqrt(jnp.sum(jnp.square(state.p_vel[1]))),
                "goal_nearest": (jnp.argmin(to_landmarks) == state.goal).astype(state.p_pos.dtype)}
