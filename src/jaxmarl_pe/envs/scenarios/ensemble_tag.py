"""`ensemble_tag`: the 2017 predator-prey of the paper's policy-ensemble experiments (Table 6, "PP, N = 4, L = 1").

openai MPE e4d8133 `scenarios/ensemble_tag.py`, which the release dropped (see experiments/prerelease_mpe.md).
It differs from `simple_tag` in roles, speeds, starts and rewards; the pool of ensemble members it draws from
(`EnsembleBaseScenario.select_agents`) is the trainer's business here (`good_ensemble`, `adversary_ensemble`).
mpe2 has no such scenario: `variant="mpe2"` only switches the base class's integration order and action clipping.

Roles follow the 2017 file: the **prey** is the adversary team and the **predators** are the good team (the
reverse of `simple_tag`), which is also the paper's naming (Table 6: "the adversary" is the prey).
Agents, in order: adversary_0..Y-1 (prey: size 0.05, accel 6, no speed cap), then agent_0..P-1 (predators:
size 0.075, accel 3, no speed cap); all collide and are silent (dim_c 2). Landmarks: L obstacles (size 0.2,
collide, immovable).

Reset: obstacles U(-1, 1)^2; then each agent in order, prey U(-0.5, 0.5)^2 and predators in the corner bands
(|x|, |y| ~ U(0.5, 1), each sign drawn), redrawn while it overlaps an earlier agent or an obstacle (distance below
the two radii + 0.01). openai redraws without limit; we draw 32 candidates per agent and keep the first that fits
(the last if none does; how often that happens has not been measured). Velocities and messages zero.

Observation of every agent: [vel(2), pos - 1(2), pos + 1(2), rel(obstacles)(2L), then for each other agent in
`env.agents` order its rel position(2) and velocity(2)]: 6 + 2L + 4(N - 1), 24 at the defaults.

Rewards, with d(b, a) the distance from prey b to predator a and C = 0.05 + 0.075 + 0.01 = 0.135:
* every predator (one team reward): -sum over b, a of d(b, a) + 5 * #{b : min_a d(b, a) <= C};
* prey b: min_a d(b, a) - 5 * [min_a d(b, a) <= C] - sum over x, y of bound(|p_b|) (see `base.bound_penalty`).
Metrics (the 2017 `measure_success` signals and simple_tag's touches):
* `catches` [P] int32: per predator, the prey within C (openai's per-step success of a predator);
* `caught` [Y] int32: per prey, 1 when some predator is within C (minus openai's per-step success of the prey);
* `touches` [P] int32: per predator, the prey it touches (d < 0.125, the radii: simple_tag's count).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import EITHER_SIGN, Group, MPEEnv, State, bound_penalty, others_index, uniform
from jaxmarl_pe.envs.spec import Spec, Style, count, grey, shared_ranges

PREY_SIZE, PREDATOR_SIZE, OBSTACLE_SIZE = 0.05, 0.075, 0.2
PREY_ACCEL, PREDATOR_ACCEL = 6.0, 3.0
CATCH_DIST = PREY_SIZE + PREDATOR_SIZE + 0.01
CATCH_REWARD = 5.0
CANDIDATES = 32  # reset draws per agent (openai: unlimited)


def _check_count(name, value, minimum):
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise ValueError(f"ensemble_tag: {name}={value!r} must be an integer >= {minimum}")


# the prey is the adversary team here
DEFINITIONS = {
    "caught_frames_per_episode": "steps per episode some predator is within 0.135 of a prey (openai's "
    "`measure_success` count of the prey), summed over prey",
    "catch_frames_per_episode": "the same summed over predators",
    "touches_per_episode": "contacts (d < the radii) summed over steps and predators",
}


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes (`DEFINITIONS`); m: caught [25, episodes, Y], catches and touches
    [25, episodes, P]."""
    caught, catches, touches = m["caught"], m["catches"], m["touches"]
    return dict(
        caught_frames_per_episode=float(np.mean(caught.sum(-1).sum(0))),
        catch_frames_per_episode=float(np.mean(catches.sum(-1).sum(0))),
        touches_per_episode=float(np.mean(touches.sum(-1).sum(0))),
    )


def scripted(env, state):
    """The prey (first) flee the nearest predator; the predators head for the nearest prey.
    -> (targets [Y + P, 2], messages [Y + P] zeros)."""
    n, y = env.num_agents, env.num_prey
    pos = state.p_pos[:n]
    d = jnp.sum(jnp.square(pos[:y, None] - pos[None, y:]), -1)  # [Y, P]
    threat = pos[y:][jnp.argmin(d, axis=1)]
    return jnp.concatenate([2 * pos[:y] - threat, pos[:y][jnp.argmin(d, axis=0)]]), jnp.zeros((n,), jnp.int32)


def colours(env, state) -> np.ndarray:
    """[Y + P + L, 3]: predators red and prey green, as simple_tag draws them; obstacles dark grey."""
    return np.concatenate(
        [
            np.tile([0.35, 0.85, 0.35], (env.num_prey, 1)),
            np.tile([0.85, 0.35, 0.35], (env.num_predators, 1)),
            np.tile(grey(0.25), (env.num_landmarks, 1)),
        ]
    )


class EnsembleTag(MPEEnv):
    name = "ensemble_tag"
    spec = Spec(
        summary=summary,
        definitions=DEFINITIONS,
        scripted=scripted,
        style=Style(colours),
        ranges=shared_ranges("num_obstacles")
        | {
            "num_prey": count("prey: the adversary team (2017 naming, and the paper's Table 6), accel 6, no speed cap"),
            "num_predators": count("predators: the good team, accel 3, no speed cap"),
        },
    )

    def __init__(
        self,
        variant: str = "paper",
        num_prey: int = 1,
        num_predators: int = 4,
        num_obstacles: int = 1,
        continuous_actions: bool = False,
    ):
        _check_count("num_prey", num_prey, 1)
        _check_count("num_predators", num_predators, 1)
        _check_count("num_obstacles", num_obstacles, 0)
        y, p, n_obs = num_prey, num_predators, num_obstacles
        n = y + p
        self.num_prey, self.num_predators, self.num_obstacles = y, p, n_obs
        self.others = others_index(n)  # [N, N-1]
        obs_dim = 6 + 2 * n_obs + 4 * (n - 1)
        groups = [
            Group(
                "adversary",
                "adversary",
                tuple(f"adversary_{i}" for i in range(y)),
                0,
                obs_dim=obs_dim,
                move=True,
                msg=0,
            ),
            Group("agent", "good", tuple(f"agent_{i}" for i in range(p)), y, obs_dim=obs_dim, move=True, msg=0),
        ]
        self._build(
            variant,
            groups,
            num_landmarks=n_obs,
            dim_c=2,
            size=[PREY_SIZE] * y + [PREDATOR_SIZE] * p + [OBSTACLE_SIZE] * n_obs,
            movable=[True] * n + [False] * n_obs,
            collide=[True] * (n + n_obs),
            max_speed=[None] * (n + n_obs),
            accel=[PREY_ACCEL] * y + [PREDATOR_ACCEL] * p,
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        y, n = self.num_prey, self.num_agents
        k_obstacles, k_agents = jax.random.split(key)
        obstacles = uniform(k_obstacles, (self.num_obstacles, 2), -1.0, 1.0)
        placed = []
        for i, k in enumerate(jax.random.split(k_agents, n)):
            k_pos, k_sign = jax.random.split(k)
            if i < y:
                cand = uniform(k_pos, (CANDIDATES, 2), -0.5, 0.5)
            else:
                sign = jnp.where(jax.random.bernoulli(k_sign, 0.5, (CANDIDATES, 2)), -1.0, 1.0)
                cand = sign * uniform(k_pos, (CANDIDATES, 2), 0.5, 1.0)
            fits = jnp.ones((CANDIDATES,), bool)
            for j, q in enumerate(placed):
                gap = self.size[i] + self.size[j] + 0.01
                fits &= jnp.sqrt(jnp.sum(jnp.square(cand - q), -1)) >= gap
            if self.num_obstacles:
                d = jnp.sqrt(jnp.sum(jnp.square(cand[:, None] - obstacles[None]), -1))  # [C, L]
                fits &= jnp.all(d >= self.size[i] + OBSTACLE_SIZE + 0.01, -1)
            first = jnp.where(jnp.any(fits), jnp.argmax(fits), CANDIDATES - 1)
            placed.append(cand[first])
        p_pos = jnp.concatenate([jnp.stack(placed), obstacles])
        return State(
            p_pos=p_pos, p_vel=jnp.zeros_like(p_pos), c=jnp.zeros((n, 2), p_pos.dtype), step=jnp.zeros((), jnp.int32)
        )

    def observations(self, state: State) -> tuple:
        n = self.num_agents
        pos, vel = state.p_pos[:n], state.p_vel[:n]
        rel_obstacles = (state.p_pos[None, n:] - pos[:, None]).reshape(n, -1)  # [N, 2L]
        rel_others = pos[self.others] - pos[:, None]  # [N, N-1, 2]
        others = jnp.concatenate([rel_others, vel[self.others]], -1).reshape(n, -1)  # [N, 4(N-1)]: pos, vel each
        obs = jnp.concatenate([vel, pos - 1.0, pos + 1.0, rel_obstacles, others], -1)
        return self.split_agents(obs)

    def _distances(self, state: State):
        """[Y, P]: distance from prey b to predator a."""
        y, n = self.num_prey, self.num_agents
        return jnp.sqrt(jnp.sum(jnp.square(state.p_pos[:y, None] - state.p_pos[None, y:n]), axis=-1))

    def rewards(self, state: State) -> jax.Array:
        y = self.num_prey
        d = self._distances(state)
        nearest = jnp.min(d, axis=1)  # [Y]
        caught = nearest <= CATCH_DIST
        dtype = state.p_pos.dtype
        predator = -jnp.sum(d) + CATCH_REWARD * jnp.sum(caught).astype(dtype)
        prey = nearest - CATCH_REWARD * caught.astype(dtype) - jnp.sum(bound_penalty(jnp.abs(state.p_pos[:y])), axis=-1)
        return jnp.concatenate([prey, jnp.full((self.num_predators,), predator, dtype)])

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): the predators' -sum d + 5 per catch and
        the prey's min d - 5 per catch both take either sign."""
        return {"adversary": EITHER_SIGN, "good": EITHER_SIGN}

    def metrics(self, state: State) -> dict:
        d = self._distances(state)
        return {
            "catches": jnp.sum(d <= CATCH_DIST, axis=0, dtype=jnp.int32),
            "caught": jnp.any(d <= CATCH_DIST, axis=1).astype(jnp.int32),
            "touches": jnp.sum(d < PREY_SIZE + PREDATOR_SIZE, axis=0, dtype=jnp.int32),
        }
