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
"average distance" is most likely d^2, see `DEFINITIONS` below); `speed` [] = the listener's speed;
`goal_nearest` [] = 1.0 when the goal is the landmark nearest the listener (the message was
understood), else 0.0.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import NONPOSITIVE, Group, MPEEnv, State, uniform
from jaxmarl_pe.envs.spec import Spec, Style, grey

NUM_LANDMARKS = 3
DIM_C = 3
REACH_THRESHOLDS = tuple(round(0.05 * k, 2) for k in range(1, 11)) + (0.115,)  # reach radii of `reach_pct@<r>`
TARGET_RADIUS = 0.115  # listener + landmark radii, 0.075 + 0.04

# The paper does not give its thresholds; ours are the entities' touching radii.
DEFINITIONS = {
    "target_reach_pct": "% of episodes whose listener ends (last step) within listener + landmark radius "
    "0.075 + 0.04 = 0.115 of the goal",
    "reach_pct@<r>": "the same within r (REACH_THRESHOLDS, 0.05 to 0.5)",
    "avg_dist": "mean final distance d of the listener to the goal",
    "avg_dist_sq": "mean final d^2 (most likely the paper's \"average distance\": DDPG's 0.456 is the 4/9 a listener "
    "at the landmarks' centroid gets, and MPE e4d8133's compiled `benchmark_data` returns d^2)",
    "episode_dist": "mean of d over the 25 steps",
    "episode_dist_sq": "mean of d^2 over the 25 steps",
    "final_speed": "the listener's mean speed at the last step",
    "goal_nearest_pct": "% of episodes whose listener ends nearer the goal than the other landmarks (the message "
    "was understood)",
}


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes (`DEFINITIONS`); m: dist, and optionally speed and goal_nearest,
    each [25, episodes]."""
    d = m["dist"][-1]
    out = dict(
        target_reach_pct=100.0 * float(np.mean(d < TARGET_RADIUS)),
        avg_dist=float(np.mean(d)),
        avg_dist_sq=float(np.mean(np.square(d))),
        episode_dist=float(np.mean(m["dist"])),
        episode_dist_sq=float(np.mean(np.square(m["dist"]))),
    )
    out.update({f"reach_pct@{r:g}": 100.0 * float(np.mean(d < r)) for r in REACH_THRESHOLDS})
    if "speed" in m:
        out.update(
            final_speed=float(np.mean(m["speed"][-1])), goal_nearest_pct=100.0 * float(np.mean(m["goal_nearest"][-1]))
        )
    return out


def scripted(env, state):
    """The speaker says the goal; the listener heads for the landmark the message names.
    -> (targets [2, 2], messages [2])."""
    targets = jnp.broadcast_to(state.p_pos[2:][jnp.argmax(state.c[0])], (2, 2))
    return targets, jnp.zeros((2,), jnp.int32).at[0].set(state.goal)


def colours(env, state) -> np.ndarray:
    """[5, 3]: the speaker dark grey, the listener the goal's colour lightened, landmarks 0.15 + 0.5 * one_hot."""
    landmarks = 0.15 + 0.5 * np.eye(3)  # (.65,.15,.15), (.15,.65,.15), (.15,.15,.65)
    listener = landmarks[int(state.goal)] + 0.45  # the goal's colour, lightened (clipped to 1 when drawn)
    return np.concatenate([np.stack([grey(0.25), listener]), landmarks])


class SimpleSpeakerListener(MPEEnv):
    name = "simple_speaker_listener"
    spec = Spec(
        summary=summary,
        definitions=DEFINITIONS,
        scripted=scripted,
        style=Style(colours, swatch=True),
        options={
            "shared_reward": "null: the variant's (paper: both get the shared sum -2d^2; mpe2: -d^2 each); "
            "false: the 2017 reward, -d^2 each; true: the shared sum",
            "distance_reward": "squared (-d^2, every reference's) | linear (-d: another task, a probe only)",
        },
    )

    def __init__(
        self,
        variant: str = "paper",
        continuous_actions: bool = False,
        shared_reward: bool | None = None,
        distance_reward: str = "squared",
    ):
        if shared_reward is not None and not isinstance(shared_reward, bool):
            raise ValueError(f"shared_reward={shared_reward!r} must be true, false or null (the variant's choice)")
        if distance_reward not in ("squared", "linear"):
            raise ValueError(f"distance_reward={distance_reward!r} is not one of ['squared', 'linear']")
        self.distance_reward = distance_reward
        speaker = Group("speaker", "good", ("speaker_0",), 0, obs_dim=3, move=False, msg=DIM_C)
        listener = Group(
            "listener", "good", ("listener_0",), 1, obs_dim=2 + 2 * NUM_LANDMARKS + DIM_C, move=True, msg=0
        )
        e = 2 + NUM_LANDMARKS
        self._build(
            variant,
            [speaker, listener],
            num_landmarks=NUM_LANDMARKS,
            dim_c=DIM_C,
            size=[0.075, 0.075] + [0.04] * NUM_LANDMARKS,
            movable=[False, True] + [False] * NUM_LANDMARKS,
            collide=[False] * e,
            max_speed=[None] * e,
            accel=[5.0, 5.0],
            continuous_actions=continuous_actions,
        )
        self.shared_reward = (variant == "paper") if shared_reward is None else shared_reward

    def reset_state(self, key) -> State:
        key_goal, key_pos = jax.random.split(key)
        goal = jax.random.randint(key_goal, (), 0, NUM_LANDMARKS, jnp.int32)
        p_pos = uniform(key_pos, (self.num_entities, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((2, DIM_C), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
            goal=goal,
        )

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

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): -d^2 (or -d), shared or not, is never
        above 0."""
        return {"good": NONPOSITIVE}

    def metrics(self, state: State) -> dict:
        to_landmarks = jnp.sum(jnp.square(state.p_pos[2:] - state.p_pos[1]), -1)  # [L]
        return {
            "dist": jnp.sqrt(self._dist_sq(state)),
            "speed": jnp.sqrt(jnp.sum(jnp.square(state.p_vel[1]))),
            "goal_nearest": (jnp.argmin(to_landmarks) == state.goal).astype(state.p_pos.dtype),
        }
