"""`simple_spread` (cooperative navigation): N agents cover N landmarks without colliding.

openai `scenarios/simple_spread.py` (paper) and mpe2 `simple_spread` 1.1.1.
Observation (4 + 2N + 4(N-1)): [vel(2), pos(2), rel(landmarks)(2N), rel(others)(2(N-1)),
others' c (2(N-1), always zero: agents are silent)].
With g = -sum_l min_a d(a, l) and coll(i, a) = d(i, a) < 0.3 (strict):
* paper: r_i = g - sum_a coll(i, a) (the sum includes a = i, a constant -1, as openai does),
  then every agent gets the collaborative sum over agents.
* mpe2: r_i = (1 - local_ratio) g + local_ratio * (-#{a != i : coll(i, a)}).
Metrics: `min_dist` [N] each landmark's nearest-agent distance; `occupied` [] landmarks with
a nearest agent within 0.1; `collisions` [N] other agents each agent collides with (self excluded,
unlike openai's benchmark_data, so that the paper's per-episode counts can be formed).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs import physics
from jaxmarl_pe.envs.base import NONPOSITIVE, Group, MPEEnv, State, others_index, uniform, unrolled
from jaxmarl_pe.envs.spec import Spec, Style, grey, shared_ranges

DEFINITIONS = {
    "avg_dist": "per-step sum over landmarks of the nearest agent's distance, averaged over the episode",
    "final_avg_dist": "the same at the episode's last step",
    "collisions_per_episode": "colliding agent pairs summed over the episode's steps (self-collision excluded)",
    "agent_collisions_per_episode": "the same counted once per agent involved (2x pairs: openai's per-agent "
    "`benchmark_data` count less its constant self-collision)",
    "occupied_landmarks": "landmarks with a nearest agent within 0.1, mean per step",
}


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes (`DEFINITIONS`); m: min_dist and collisions [25, episodes, N],
    occupied [25, episodes]."""
    pairs = m["collisions"].sum(-1).sum(0) / 2  # [episodes]
    return dict(
        avg_dist=float(np.mean(m["min_dist"].sum(-1))),
        final_avg_dist=float(np.mean(m["min_dist"][-1].sum(-1))),
        collisions_per_episode=float(np.mean(pairs)),
        agent_collisions_per_episode=float(np.mean(2 * pairs)),
        occupied_landmarks=float(np.mean(m["occupied"])),
    )


def scripted(env, state):
    """Agent i heads for landmark i. -> (targets [N, 2], messages [N] zeros)."""
    n = env.num_agents
    return state.p_pos[n:][jnp.arange(n) % env.num_landmarks], jnp.zeros((n,), jnp.int32)


def colours(env, state) -> np.ndarray:
    """[2N, 3]: agents blue, landmarks dark grey."""
    n = env.num_agents
    return np.concatenate([np.tile([0.35, 0.35, 0.85], (n, 1)), np.tile(grey(0.25), (env.num_landmarks, 1))])


class SimpleSpread(MPEEnv):
    name = "simple_spread"
    spec = Spec(
        summary=summary,
        definitions=DEFINITIONS,
        scripted=scripted,
        style=Style(colours),
        ranges=shared_ranges("N", "local_ratio"),
    )

    def __init__(self, variant: str = "paper", N: int = 3, local_ratio: float = 0.5, continuous_actions: bool = False):
        if not isinstance(N, int) or N < 1:
            raise ValueError(f"simple_spread: N={N!r} must be an integer >= 1")
        if not 0.0 <= local_ratio <= 1.0:
            raise ValueError(f"simple_spread: local_ratio={local_ratio!r} must lie in [0, 1]")
        self.n = N
        self.local_ratio = float(local_ratio)
        self.others = others_index(N)
        group = Group(
            "agent", "good", tuple(f"agent_{i}" for i in range(N)), 0, obs_dim=4 + 2 * N + 4 * (N - 1), move=True, msg=0
        )
        self._build(
            variant,
            [group],
            num_landmarks=N,
            dim_c=2,
            size=[0.15] * N + [0.05] * N,
            movable=[True] * N + [False] * N,
            collide=[True] * N + [False] * N,
            max_speed=[None] * (2 * N),
            accel=[5.0] * N,
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        p_pos = uniform(key, (2 * self.n, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((self.n, 2), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
        )

    def observations(self, state: State) -> tuple:
        n = self.n
        pos, vel = state.p_pos[:n], state.p_vel[:n]
        rel_lm = state.p_pos[None, n:] - pos[:, None]  # [N, N, 2]
        rel_other = pos[self.others] - pos[:, None]  # [N, N-1, 2]
        comm = state.c[self.others]  # [N, N-1, 2]
        return (
            jnp.concatenate([vel, pos, rel_lm.reshape(n, -1), rel_other.reshape(n, -1), comm.reshape(n, -1)], axis=-1),
        )

    def _distances(self, state: State):
        """-> (min_dist [landmark] nearest-agent distances, coll [N, N] bool, diagonal always True)."""
        n = self.n
        pos = state.p_pos[:n]
        lm_sq = physics.sq_norm(pos[:, None] - state.p_pos[None, n:])  # [agent, landmark]
        # sqrt is monotonic and correctly rounded, so sqrt(min) == min(sqrt) exactly.
        min_dist = jnp.sqrt(unrolled(jnp.minimum, lm_sq, 0))
        agent_dist = jnp.sqrt(physics.sq_norm(pos[:, None] - pos[None]))  # [N, N]
        return min_dist, agent_dist < 0.3  # sizes 0.15 + 0.15

    def rewards(self, state: State) -> jax.Array:
        min_dist, coll = self._distances(state)
        g = -unrolled(jnp.add, min_dist)
        if self.variant == "paper":
            r = g - unrolled(jnp.add, coll.astype(g.dtype), 1)
            return jnp.full((self.n,), unrolled(jnp.add, r))
        local = -unrolled(jnp.add, (coll & ~np.eye(self.n, dtype=bool)).astype(g.dtype), 1)
        return g * (1 - self.local_ratio) + local * self.local_ratio

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): minus distances and collisions is never
        above 0."""
        return {"good": NONPOSITIVE}

    def metrics(self, state: State) -> dict:
        min_dist, coll = self._distances(state)
        return {
            "min_dist": min_dist,
            "occupied": unrolled(jnp.add, (min_dist < 0.1).astype(int)),
            "collisions": unrolled(jnp.add, (coll & ~np.eye(self.n, dtype=bool)).astype(int), 1),
        }
