"""`simple_adversary` (physical deception): N good agents cover N landmarks so that an adversary, who
does not know which one is the goal, cannot tell where to go.

openai `scenarios/simple_adversary.py` (paper, N = 2 fixed) and mpe2 `simple_adversary_v3` 1.1.1
(argument `N`, full observability only).
Entities: adversary_0, agent_0..N-1 (silent, no collisions), then landmarks 0..N-1.
`State.goal` [] is the goal landmark (every agent's goal_a).
Observations (no velocities): adversary (4N) = [rel(landmarks)(2N), rel(others)(2N)];
good (4N + 2) = [rel(goal)(2), rel(landmarks)(2N), rel(others)(2N)], others in env.agents order.
With d_adv the adversary's and d_i good agent i's distance to the goal:
* good agents (all the same value): -min_i d_i + d_adv, in both variants.
* adversary: paper -d_adv^2 (openai squares it); mpe2 -d_adv.
`adversary_term=False` drops the + d_adv term, leaving the good agents -min_i d_i: not openai's, a lever that
asks whether the good team's drift from the goal late in training is this term at work (it pays as much for an
adversary kept away as for a goal reached; experiments/appendix_study.py, `goalonly`).
Metrics: `adversary_dist` [] = d_adv; `good_dist` [] = min_i d_i (the closest good agent);
`good_dists` [N] = every d_i. (openai's benchmark_data gives squared distances to every landmark;
the paper's success rates need only the goal distances, thresholded at evaluation time.)
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import EITHER_SIGN, NONPOSITIVE, Group, MPEEnv, State, others_index, uniform
from jaxmarl_pe.envs.spec import Spec, Style, grey, shared_ranges

SUCCESS_RADIUS = 0.23  # agent + landmark radii, 0.15 + 0.08
DECEPTION_THRESHOLDS = (0.1, 0.15, 0.23, 0.3, 0.4, 0.5)  # success radii of the `...@<r>` metrics

# Success at the episode's end within 0.23: good agents by the closest good agent (Lowe, openai/maddpg#20), the
# adversary by its own distance. The paper's "small distance" is lost, so every `@r` of DECEPTION_THRESHOLDS too.
DEFINITIONS = {
    "good_success_pct": "% of episodes whose closest good agent ends within 0.15 + 0.08 = 0.23 (agent + landmark "
    "radii) of the goal",
    "adversary_success_pct": "% of episodes whose adversary ends within 0.23 of the goal",
    "delta_pct": "good_success_pct - adversary_success_pct",
    "adversary_goal_frames": "(Table 6) steps per episode the adversary is within 0.23 of the goal",
    "good_success_pct@<r>": "good_success_pct within r (DECEPTION_THRESHOLDS)",
    "adversary_success_pct@<r>": "adversary_success_pct within r",
    "delta_pct@<r>": "delta_pct within r",
    "adversary_goal_frames@<r>": "adversary_goal_frames within r",
}


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes (`DEFINITIONS`); m: good_dist, adversary_dist [25, episodes]."""
    good, adv = m["good_dist"][-1], m["adversary_dist"][-1]
    out = dict(
        good_success_pct=100.0 * float(np.mean(good < SUCCESS_RADIUS)),
        adversary_success_pct=100.0 * float(np.mean(adv < SUCCESS_RADIUS)),
    )
    out["delta_pct"] = out["good_success_pct"] - out["adversary_success_pct"]
    # Table 6's "frames that the adversary stays at the goal": steps within r of the goal, per episode
    out["adversary_goal_frames"] = float(np.mean((m["adversary_dist"] < SUCCESS_RADIUS).sum(0)))
    out.update(
        {f"adversary_goal_frames@{r:g}": float(np.mean((m["adversary_dist"] < r).sum(0))) for r in DECEPTION_THRESHOLDS}
    )
    for r in DECEPTION_THRESHOLDS:
        g, a = 100.0 * float(np.mean(good < r)), 100.0 * float(np.mean(adv < r))
        out.update({f"good_success_pct@{r:g}": g, f"adversary_success_pct@{r:g}": a, f"delta_pct@{r:g}": g - a})
    return out


def scripted(env, state):
    """Good agent i heads for landmark i, the adversary for the landmarks' centroid.
    -> (targets [N + 1, 2], messages [N + 1] zeros)."""
    lm = state.p_pos[env.num_agents :]
    return jnp.concatenate([jnp.mean(lm, axis=0, keepdims=True), lm]), jnp.zeros((env.num_agents,), jnp.int32)


def colours(env, state) -> np.ndarray:
    """[2N + 1, 3]: the adversary red, good agents blue, landmarks dark grey but the goal green."""
    n = env.num_landmarks
    landmarks = np.tile(grey(0.15), (n, 1))
    landmarks[int(state.goal)] = [0.15, 0.65, 0.15]
    agents = np.concatenate([[[0.85, 0.35, 0.35]], np.tile([0.35, 0.35, 0.85], (n, 1))])
    return np.concatenate([agents, landmarks])


class SimpleAdversary(MPEEnv):
    name = "simple_adversary"
    spec = Spec(
        summary=summary,
        definitions=DEFINITIONS,
        scripted=scripted,
        style=Style(colours),
        ranges=shared_ranges("N"),
        options={
            "adversary_term": "the good agents' + d_adv reward term (openai's); false: -min_i d_i only "
            "(a lever, not openai's)"
        },
    )

    def __init__(
        self, variant: str = "paper", N: int = 2, continuous_actions: bool = False, adversary_term: bool = True
    ):
        if isinstance(N, bool) or not isinstance(N, (int, np.integer)) or N < 1:
            raise ValueError(f"simple_adversary: N={N!r} must be an integer >= 1 (good agents = landmarks)")
        if not isinstance(adversary_term, bool):
            raise ValueError(f"simple_adversary: adversary_term={adversary_term!r} must be true or false")
        self.adversary_term = adversary_term
        n = self.n = int(N)
        self.others = others_index(n + 1)  # [N+1, N]
        adversary = Group("adversary", "adversary", ("adversary_0",), 0, obs_dim=4 * n, move=True, msg=0)
        agents = Group("agent", "good", tuple(f"agent_{i}" for i in range(n)), 1, obs_dim=4 * n + 2, move=True, msg=0)
        e = 2 * n + 1
        self._build(
            variant,
            [adversary, agents],
            num_landmarks=n,
            dim_c=2,
            size=[0.15] * (n + 1) + [0.08] * n,
            movable=[True] * (n + 1) + [False] * n,
            collide=[False] * e,
            max_speed=[None] * e,
            accel=[5.0] * (n + 1),
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        key_goal, key_pos = jax.random.split(key)
        goal = jax.random.randint(key_goal, (), 0, self.n, jnp.int32)
        p_pos = uniform(key_pos, (self.num_entities, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((self.n + 1, 2), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
            goal=goal,
        )

    def observations(self, state: State) -> tuple:
        a = self.n + 1
        pos, lm = state.p_pos[:a], state.p_pos[a:]
        rel_lm = (lm[None] - pos[:, None]).reshape(a, -1)  # [N+1, 2N]
        rel_other = (pos[self.others] - pos[:, None]).reshape(a, -1)  # [N+1, 2N]
        rel_goal = lm[state.goal] - pos[1:]  # [N, 2]
        adversary = jnp.concatenate([rel_lm[:1], rel_other[:1]], axis=-1)
        good = jnp.concatenate([rel_goal, rel_lm[1:], rel_other[1:]], axis=-1)
        return adversary, good

    def _goal_dist_sq(self, state: State):
        """[N+1] squared distances of every agent (adversary first) to the goal landmark."""
        a = self.n + 1
        return jnp.sum(jnp.square(state.p_pos[:a] - state.p_pos[a + state.goal]), axis=-1)

    def rewards(self, state: State) -> jax.Array:
        sq = self._goal_dist_sq(state)
        d = jnp.sqrt(sq)
        good = (d[0] if self.adversary_term else 0.0) - jnp.min(d[1:])
        adversary = -sq[0] if self.variant == "paper" else -d[0]
        return jnp.concatenate([adversary[None], jnp.full((self.n,), good)])

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): the adversary's -d (or -d^2) is never
        above 0; the good team's d_adv - min_i d_i takes either sign, and without the d_adv term is never
        above 0."""
        return {"adversary": NONPOSITIVE, "good": EITHER_SIGN if self.adversary_term else NONPOSITIVE}

    def metrics(self, state: State) -> dict:
        d = jnp.sqrt(self._goal_dist_sq(state))
        return {"adversary_dist": d[0], "good_dist": jnp.min(d[1:]), "good_dists": d[1:]}
