"""`actor_objective`: the value a MADDPG actor ascends, against hand numbers, and what the switch changes in an
update (the actor's loss in the reward's units; the critic's update untouched)."""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe.algos import maddpg_switches
from jaxmarl_pe.algos.maddpg import MADDPG, MADDPGConfig, value_h
from jaxmarl_pe.config import compose
from test_levers import SPECS, batch, leaves_equal


def test_actor_value_hand_numbers():
    q = jnp.array([-100.0, -2.5, 0.0, 4.0])
    critic = maddpg_switches.actor_value(MADDPGConfig(value_transform="sqrt", reward_scale=10.0))
    np.testing.assert_array_equal(critic(q), q)  # openai: the critic's output as it is
    plain = maddpg_switches.actor_value(MADDPGConfig(actor_objective="q", reward_scale=4.0))
    np.testing.assert_allclose(plain(q), [-25.0, -0.625, 0.0, 1.0])  # no transform: output / reward_scale
    sqrt = maddpg_switches.actor_value(MADDPGConfig(actor_objective="q", value_transform="sqrt", reward_scale=10.0))
    # the critic holds h(10 Q): Q = -100 is h(-1000) = -(sqrt(1001) - 1) - 1 = -31.638584
    np.testing.assert_allclose(sqrt(value_h(10.0 * q)), q, rtol=1e-4, atol=1e-5)
    np.testing.assert_allclose(sqrt(jnp.array([-(np.sqrt(1001.0) - 1.0) - 1.0])), [-100.0], rtol=1e-5)


def _round(cfg, learners, b):
    return MADDPG(SPECS, cfg).update_round(jax.random.key(1), learners, lambda k: b)


def test_actor_objective_q_rescales_the_actor_loss_and_leaves_the_critic():
    b = batch()
    learners = MADDPG(SPECS, MADDPGConfig()).init_agents(jax.random.key(0))
    base = dict(logit_reg=0.0, reward_scale=10.0)
    _, out_critic = _round(MADDPGConfig(**base), learners, b)
    new_q, out_q = _round(MADDPGConfig(actor_objective="q", **base), learners, b)
    # no transform: the actor ascends output / 10, so with no penalty its loss is a tenth
    np.testing.assert_allclose(out_q["actor_loss"], out_critic["actor_loss"] / 10.0, rtol=1e-5)
    np.testing.assert_array_equal(out_q["critic_loss"][0], out_critic["critic_loss"][0])  # the first critic step
    # under h the actor's loss is -mean(Q) in the reward's units, not -mean(h(10 Q))
    _, h_critic = _round(MADDPGConfig(value_transform="sqrt", **base), learners, b)
    _, h_q = _round(MADDPGConfig(value_transform="sqrt", actor_objective="q", **base), learners, b)
    assert not np.allclose(h_q["actor_loss"], h_critic["actor_loss"])
    np.testing.assert_array_equal(h_q["critic_loss"][0], h_critic["critic_loss"][0])
    assert all(np.isfinite(x).all() for x in jax.tree.leaves(new_q))


def test_actor_objective_default_changes_nothing():
    b = batch()
    learners = MADDPG(SPECS, MADDPGConfig()).init_agents(jax.random.key(0))
    default = _round(MADDPGConfig(value_transform="sqrt", reward_scale=10.0), learners, b)
    named = _round(MADDPGConfig(value_transform="sqrt", reward_scale=10.0, actor_objective="critic"), learners, b)
    assert leaves_equal(default, named)


def test_actor_objective_override_and_bad_value():
    assert compose([]).learner.actor_objective == "critic"
    assert compose(["algo.actor_objective=q"]).learner.actor_objective == "q"
    with pytest.raises(ValueError, match=re.escape("actor_objective='Q' is not one of ('critic', 'q')")):
        MADDPGConfig(actor_objective="Q")
