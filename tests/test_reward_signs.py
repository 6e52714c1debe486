"""Each scenario's `reward_signs` (the signs its teams' per-step rewards can take) against random rollouts.

A team declared never above 0 (or never below 0) must stay there on every step of 256 random episodes; a team
declared `EITHER_SIGN` must show both signs there, so a declaration wider than the reward fails too. The
sign-changing switches (simple_tag's `shaped`, simple_adversary's `adversary_term`) and both variants are covered.
"""

from __future__ import annotations

import functools

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe
from jaxmarl_pe.envs.base import EITHER_SIGN, NONNEGATIVE, NONPOSITIVE, MPEEnv

CASES = [
    ("simple", {}),
    ("simple_speaker_listener", {}),
    ("simple_speaker_listener", {"shared_reward": False, "distance_reward": "linear"}),
    ("simple_spread", {}),
    ("simple_reference", {}),
    ("simple_adversary", {}),
    ("simple_adversary", {"adversary_term": False}),
    ("simple_crypto", {}),
    ("simple_push", {}),
    ("simple_tag", {}),
    ("simple_tag", {"shaped": True}),
    ("simple_world_comm", {}),
    ("ensemble_tag", {}),
]
EPISODES = 256


@functools.lru_cache(maxsize=None)
def team_rewards(name: str, variant: str, items: tuple) -> dict:
    """{team: every per-step reward of its agents over EPISODES random episodes of 25 steps (numpy, flat)}."""
    env = jaxmarl_pe.make(name, variant=variant, **dict(items))

    def episode(key):
        k_reset, k_act = jax.random.split(key)
        _, state = env.reset_arrays(k_reset)

        def step(state, k):
            keys = jax.random.split(k, len(env.groups))
            acts = tuple(
                jax.random.randint(kg, (g.num,), 0, g.discrete_n) for kg, g in zip(keys, env.groups, strict=True)
            )
            _, state, rewards, _ = env.step_env(state, acts)
            return state, rewards

        _, rewards = jax.lax.scan(step, state, jax.random.split(k_act, env.max_steps))
        return rewards  # tuple over groups of [25, n_g]

    rewards = jax.jit(jax.vmap(episode))(jax.random.split(jax.random.key(7), EPISODES))
    out = {}
    for g, r in zip(env.groups, rewards, strict=True):
        out.setdefault(g.team, []).append(np.asarray(r).ravel())
    return {team: np.concatenate(rs) for team, rs in out.items()}


@pytest.mark.parametrize("variant", ["paper", "mpe2"])
@pytest.mark.parametrize("name,kwargs", CASES, ids=[f"{n}-{'-'.join(k) or 'default'}" for n, k in CASES])
def test_the_declared_signs_hold_on_random_episodes(name, kwargs, variant):
    env = jaxmarl_pe.make(name, variant=variant, **kwargs)
    declared = env.reward_signs()
    observed = team_rewards(name, variant, tuple(sorted(kwargs.items())))
    assert set(declared) == {g.team for g in env.groups} == set(observed)
    for team, r in observed.items():
        assert declared[team] in (NONPOSITIVE, NONNEGATIVE, EITHER_SIGN), (team, declared[team])
        lo, hi = declared[team]
        assert r.min() >= lo and r.max() <= hi, f"{team}: rewards in [{r.min()}, {r.max()}] outside {declared[team]}"
        if declared[team] == EITHER_SIGN:
            assert r.min() < 0 < r.max(), f"{team}: declared either sign, seen only [{r.min()}, {r.max()}]"


def test_the_base_declares_either_sign_for_every_team():
    env = jaxmarl_pe.make("simple_tag")
    assert MPEEnv.reward_signs(env) == {"adversary": EITHER_SIGN, "good": EITHER_SIGN}
    assert jnp.isinf(jnp.asarray(EITHER_SIGN)).all()
