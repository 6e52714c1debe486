"""Policies to watch without a trained run: uniform random Discrete actions, and simple scripted ones.

Both are `jaxmarl_pe.evaluate.make_play` policies, (params, key, obs, state) -> actions batched over
episodes, with Discrete indices (mpe2's convention: move 1=-x, 2=+x, 3=-y, 4=+y; movement+message agents
`move + 5 * message`). The scripted policy reads the true state; per scenario (see `scripted_targets`):
* simple / spread: agent i heads for landmark i; adversary (deception): good agent i heads for landmark i,
  the adversary for the landmarks' centroid; push: both agents head for the goal;
* speaker_listener: the speaker says the goal, the listener heads for the landmark the message names;
* reference: agent i says goal_b(i) and heads for the landmark the other agent's message names;
* crypto: Alice says the goal, Bob and Eve repeat what Alice said (no encryption);
* tag / world_comm: predators head for the nearest prey, prey flee the nearest predator.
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


def _pursue_flee(env, pos):
    """tag / world_comm targets [A, 2]: predators (the first num_adversaries) to the nearest prey, prey away
    from the nearest predator."""
    a = env.num_adversaries
    d = jnp.sum(jnp.square(pos[:a, None] - pos[None, a:]), -1)  # [A_adv, G]
    prey = pos[a:][jnp.argmin(d, axis=1)]
    threat = pos[:a][jnp.argmin(d, axis=0)]
    return jnp.concatenate([prey, 2 * pos[a:] - threat])


def scripted_targets(env, state):
    """One env's State -> (targets [num_agents, 2] world positions to head for, messages [num_agents] int
    message indices; ignored for agents that do not move or do not speak)."""
    n = env.num_agents
    pos, lm = state.p_pos[:n], state.p_pos[n:]
    msg = jnp.zeros((n,), jnp.int32)
    name = env.name
    if name in ("simple", "simple_spread"):
        targets = lm[jnp.arange(n) % env.num_landmarks]
    elif name == "simple_adversary":
        targets = jnp.concatenate([jnp.mean(lm, axis=0, keepdims=True), lm])
    elif name == "simple_push":
        targets = jnp.broadcast_to(lm[state.goal], (n, 2))
    elif name == "simple_speaker_listener":
        targets = jnp.broadcast_to(lm[jnp.argmax(state.c[0])], (n, 2))
        msg = msg.at[0].set(state.goal)
    elif name == "simple_reference":
        heard = jnp.argmax(state.c[::-1], axis=-1)  # what the other agent says
        targets, msg = lm[heard], state.goal.astype(jnp.int32)
    elif name == "simple_crypto":
        alice = jnp.argmax(state.c[2]).astype(jnp.int32)
        targets, msg = pos, jnp.stack([alice, alice, state.goal.astype(jnp.int32)])
    elif name in ("simple_tag", "simple_world_comm"):
        targets = _pursue_flee(env, pos)
    elif name == "ensemble_tag":  # the prey comes first here: flee, then the predators pursue
        y = env.num_prey
        d = jnp.sum(jnp.square(pos[:y, None] - pos[None, y:]), -1)  # [Y, P]
        threat = pos[y:][jnp.argmin(d, axis=1)]
        targets = jnp.concatenate([2 * pos[:y] - threat, pos[:y][jnp.argmin(d, axis=0)]])
    else:
        raise ValueError(f"no scripted policy for scenario {name!r}")
    return targets, msg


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
    -> tuple over groups of [episodes, n_g] indices; params is unused. ValueError for another name or an
    env with continuous actions."""
    if name not in POLICIES:
        raise ValueError(f"policy={name!r} is not one of {list(POLICIES)}")
    if env.continuous_actions:
        raise ValueError("random and scripted policies act with Discrete indices; build the env without "
                         "continuous_actions")

    def policy(params, key, obs, state):
        episodes = state.step.shape[0]
        if name == "random":
            return jax.vmap(lambda k: _random_one(env, k))(jax.random.split(key, episodes))
        return jax.vmap(lambda s: _scripted_one(env, s))(state)

    return policy

