"""`twin_min_weight`: the twin critics' target from a weighted minimum (WD3, He & Hou 2020), on hand numbers and
in the learner's critic target; at its default 1 the program is MATD3's minimum alone."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe.algos.maddpg import MADDPG, AgentSpec, MADDPGConfig, td_target
from jaxmarl_pe.config import compose

SPECS = (AgentSpec(0, 0, 3, (3,), "maddpg"), AgentSpec(1, 0, 11, (5,), "maddpg"))


def test_the_weighted_target_hand_numbers():
    r, live, q = jnp.array([1.0, 2.0]), jnp.array([1.0, 0.0]), jnp.array([[4.0, 2.0], [9.0, 1.0]])
    np.testing.assert_allclose(td_target(r, live, q, 0.5), [1.0 + 0.5 * 2.0, 2.0])  # the minimum (MATD3)
    np.testing.assert_allclose(td_target(r, live, q, 0.5, 0.5), [1.0 + 0.5 * (0.5 * 2.0 + 0.5 * 3.0), 2.0])  # WD3
    np.testing.assert_allclose(td_target(r, live, q, 0.5, 0.0), [1.0 + 0.5 * 3.0, 2.0])  # the mean
    one = jnp.array([[5.0]])  # one critic: every weight gives its value
    np.testing.assert_allclose(td_target(r[:1], live[:1], one, 0.5, 0.3), [3.5])


def test_weight_one_traces_the_minimum_alone():
    args = (jnp.zeros(4), jnp.ones(4), jnp.ones((4, 2)), 0.95)
    minimum = jax.make_jaxpr(lambda r, d, q: jax.lax.stop_gradient(r + 0.95 * d * jnp.min(q, axis=-1)))
    assert str(jax.make_jaxpr(lambda r, d, q: td_target(r, d, q, 0.95, 1.0))(*args[:3])) == str(minimum(*args[:3]))
    assert "reduce_sum" in str(jax.make_jaxpr(lambda r, d, q: td_target(r, d, q, 0.95, 0.5))(*args[:3]))


def _target(cfg: MADDPGConfig, spread: float):
    """y of agent 1 on a fixed minibatch, with its second target critic's output raised by `spread`."""
    learner = MADDPG(SPECS, cfg)
    learners = learner.init_agents(jax.random.key(0))
    k = jax.random.split(jax.random.key(3), 4)
    b = 8
    batch = {
        "next_obs": (jax.random.normal(k[0], (b, 1, 3)), jax.random.normal(k[1], (b, 1, 11))),
        "rew": (jnp.zeros((b, 1)), -jnp.arange(b, dtype=jnp.float32)[:, None] / b),
        "terminated": jnp.zeros((b,), bool),
    }
    spec = SPECS[1]
    me = jax.tree.map(lambda x: x[spec.slot], learners[spec.group])
    params = me.target_critic["params"]
    head = params["q1"]  # the Ensemble's second head: its output bias raised
    raised = {**head, "Dense_2": {**head["Dense_2"], "bias": head["Dense_2"]["bias"] + spread}}
    me = me.replace(target_critic={"params": {**params, "q1": raised}})
    next_act = learner.target_actions(jax.random.key(4), learners, batch["next_obs"], None)
    y, _ = learner.critic_target(spec, me, batch, next_act)
    q = learner.q_values(spec, me.target_critic, batch["next_obs"], next_act)
    return np.asarray(y), np.asarray(q)


def test_the_learner_takes_its_target_from_the_weighted_twins():
    y = {w: _target(MADDPGConfig(num_critics=2, twin_min_weight=w), 3.0) for w in (1.0, 0.5, 0.0)}
    q = y[1.0][1]  # [B, 2], head 1 raised by 3
    assert np.all(q[:, 1] > q[:, 0])
    r = -np.arange(8, dtype=np.float32) / 8
    np.testing.assert_allclose(y[1.0][0], r + 0.95 * q.min(-1), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(y[0.0][0], r + 0.95 * q.mean(-1), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(y[0.5][0], (y[1.0][0] + y[0.0][0]) / 2, rtol=1e-6, atol=1e-6)


def test_a_weight_without_twins_or_out_of_range_is_refused():
    assert compose(["algo=tuned_matd3_bound", "algo.twin_min_weight=0.5"]).learner.twin_min_weight == 0.5
    assert compose(["algo=maddpg"]).learner.twin_min_weight == 1.0
    with pytest.raises(ValueError, match="needs num_critics=2"):
        compose(["algo=maddpg", "algo.twin_min_weight=0.5"])
    with pytest.raises(ValueError, match=r"twin_min_weight=1.5 must be a number in \[0, 1\]"):
        compose(["algo=tuned_matd3_bound", "algo.twin_min_weight=1.5"])
