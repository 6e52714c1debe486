"""Policies to watch without a trained run: uniform random Discrete actions, and simple scripted ones.

Both are `jaxmarl_pe.play.make_play` policies, (params, key, obs, state) -> actions batched over
episodes, with Discrete indices (mpe2's convention: move 1=-x, 2=+x, 3=-y, 4=+y; movement+message agents
`move + 5 * message`). The scripted policy reads the true state: each scenario declares its own targets and
messages (`spec.scripted` in `envs/scenarios/<name>.py`, read by `scripted_targets`), e.g. simple_spread's agent
i heads for landmark i and simple_tag's predators head for the nearest prey.
A Discrete agent moves along the axis where its target is farther (or stays within 0.02 of it).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

POLICIES = ("random", "scripted")
STAY_RADIUS = 0.02


def _discrete_move(delta):
    """delta [A, 2] (target - position) -> [A] mpe2 movement indices toward the target."""
    horizontal = jnp.abs(delta[:, 0]) >= jnp.abs(delta[:, 1])
    move = jnp.where(horizontal, jnp.where(delta[:, 0] > 0, 2, 1), jnp.where(delta[:, 1] > 0, 4, 3))
    return jnp.where(jnp.max(jnp.abs(delta), axis=-1) < STAY_RADIUS, 0, move).astype(jnp.int32)


def scripted_targets(env, state):
    """One env's State -> (targets [num_agents, 2] world positions to head for, messages [num_agents] int
    message indices; ignored for agents that do not move or do not speak), from the scenario's `spec.scripted`.
    ValueError for a scenario that declares none."""
    scripted = env.spec.scripted
    if scripted is None:
        raise ValueError(f"no scripted policy for scenario {env.name!r}")
    return scripted(env, state)


def _encode(env, move, msg):
    """Per-agent movement [A] and message [A] indices -> tuple over groups of [n_g] Discrete indices."""
    out = []
    for g, mv, ms in zip(env.groups, env.split_agents(move), env.split_agents(msg)):
        out.append(mv + 5 * ms if g.move and g.msg else (mv if g.move else ms))
    return tuple(out)


def _random_one(env, key):
    keys = jax.random.split(key, len(env.groups))
    return tuple(jax.random.randint(k, (g.num,), 0, g.discrete_n, jnp.int32) for k, g in zip(keys, env.groups))


def _scripted_one(env, state):
    targets, msg = scripted_targets(env, state)
    return _encode(env, _discrete_move(targets - state.p_pos[: env.num_agents]), msg)


def make_policy(env, name: str):
    """`make_play` policy `name` ("random" | "scripted") for `env` (Discrete actions): (params, key, obs, state)
    -> tuple over groups of [episodes, n_g] indices; params is unused. ValueError for another name, an
    env with continuous actions or, for "scripted", a scenario that declares no scripted policy."""
    if name not in POLICIES:
        raise ValueError(f"policy={name!r} is not one of {list(POLICIES)}")
    if env.continuous_actions:
        raise ValueError(
            "random and scripted policies act with Discrete indices; build the env without continuous_actions"
        )
    if name == "scripted" and env.spec.scripted is None:
        raise ValueError(f"no scripted policy for scenario {env.name!r}; policy=random plays any scenario")

    def policy(params, key, obs, state):
        episodes = state.step.shape[0]
        if name == "random":
            return jax.vmap(lambda k: _random_one(env, k))(jax.random.split(key, episodes))
        return jax.vmap(lambda s: _scripted_one(env, s))(state)

    return policy
