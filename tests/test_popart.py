"""PopArt (`critic_norm="popart"`, `algos.popart`): the moments and the output-preserving rescale against hand
numbers, the critic's loss on normalised targets, the default left as it was, a few rounds without NaN, and the
statistics' checkpoint round trip."""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe.algos import popart
from jaxmarl_pe.algos.maddpg import MADDPG, MADDPGConfig
from jaxmarl_pe.config import compose
from jaxmarl_pe.networks import MLP, Ensemble
from test_levers import SPECS, _inflate_target_critics, batch, leaves_equal


def test_moments_hand_numbers():
    moments = popart.update_moments(jnp.array([0.0, 1.0]), jnp.array([1.0, 3.0]), 0.5)  # mean 2, mean y^2 5
    np.testing.assert_allclose(moments, [1.0, 3.0])
    np.testing.assert_allclose(popart.sigma_of(moments), np.sqrt(2.0), rtol=1e-6)  # sqrt(3 - 1)
    np.testing.assert_allclose(popart.sigma_of(jnp.array([2.0, 4.0])), popart.SIGMA_MIN, rtol=1e-6)  # var 0: floor
    np.testing.assert_allclose(popart.normalise(jnp.array([1.0, 3.0]), moments), [0.0, np.sqrt(2.0)], rtol=1e-6)
    np.testing.assert_allclose(popart.denormalise(jnp.array([0.0, np.sqrt(2.0)]), moments), [1.0, 3.0], rtol=1e-6)
    np.testing.assert_array_equal(popart.init_moments(3), [[0.0, 1.0]] * 3)


def _tiny_critic():
    """MLP((2,), 1): relu(x I) [2, -1] + 0.5, so at x = [1, 2] it outputs 2 - 2 + 0.5 = 0.5."""
    params = {
        "params": {
            "Dense_0": {"kernel": jnp.eye(2), "bias": jnp.zeros(2)},
            "Dense_1": {"kernel": jnp.array([[2.0], [-1.0]]), "bias": jnp.array([0.5])},
        }
    }
    return MLP((2,), 1), params


def test_rescale_preserves_q_and_changes_n_by_hand():
    net, params = _tiny_critic()
    x = jnp.array([[1.0, 2.0], [3.0, 0.0]])  # n = 0.5 and 6.5
    old, new = jnp.array([0.5, 2.0]), jnp.array([1.0, 3.0])  # sigma sqrt(1.75) -> sqrt(2)
    s, s2 = np.sqrt(1.75), np.sqrt(2.0)
    moved = popart.preserve_outputs(params, old, new, "Dense_1")
    np.testing.assert_allclose(moved["params"]["Dense_1"]["kernel"], np.array([[2.0], [-1.0]]) * s / s2, rtol=1e-6)
    np.testing.assert_allclose(moved["params"]["Dense_1"]["bias"], [(s * 0.5 + 0.5 - 1.0) / s2], rtol=1e-6)
    assert leaves_equal(moved["params"]["Dense_0"], params["params"]["Dense_0"])  # only the last layer moves
    n_old, n_new = net.apply(params, x), net.apply(moved, x)
    np.testing.assert_allclose(n_new[:, 0], (s * np.array([0.5, 6.5]) + 0.5 - 1.0) / s2, rtol=1e-6)
    q_old, q_new = popart.denormalise(n_old, old), popart.denormalise(n_new, new)
    np.testing.assert_allclose(q_old[:, 0], s * np.array([0.5, 6.5]) + 0.5, rtol=1e-6)
    np.testing.assert_allclose(q_new, q_old, atol=1e-6)
    with pytest.raises(ValueError, match="no layer 'Dense_2'"):
        popart.preserve_outputs(params, old, new, "Dense_2")


def test_rescale_preserves_every_head_of_twin_critics():
    net = Ensemble((4, 4), 2)
    x = jax.random.normal(jax.random.key(0), (5, 3))
    params = net.init(jax.random.key(1), x)
    old, new = jnp.array([-0.3, 0.5]), jnp.array([-2.0, 9.0])
    moved = popart.preserve_outputs(params, old, new, "Dense_2")
    q_old = popart.denormalise(net.apply(params, x), old)
    np.testing.assert_allclose(popart.denormalise(net.apply(moved, x), new), q_old, atol=1e-6)
    np.testing.assert_allclose(net.apply(moved, x), (q_old - new[0]) / popart.sigma_of(new), atol=1e-6)


def test_the_critic_regresses_normalised_outputs_on_normalised_targets():
    b = batch()
    out, learners = {}, None
    for norm in ("none", "popart"):
        learner = MADDPG(SPECS, MADDPGConfig(critic_norm=norm, popart_beta=0.5, target_actions="argmax"))
        learners = _inflate_target_critics(learner.init_agents(jax.random.key(0)), 100.0)  # y near 95
        round_ = jax.jit(lambda k, lg, ln=learner: ln.update_round(k, lg, lambda _: b))  # one compile, not one per op
        out[norm] = round_(jax.random.key(1), learners)
    assert out["none"][0][0].popart is None  # off by default: no state
    # agent 0 steps first, from the same networks: y is the same under both (moments (0, 1) read Q = n)
    none = MADDPG(SPECS, MADDPGConfig(target_actions="argmax"))
    me = jax.tree.map(lambda x: x[0], learners[0])
    y, _ = none.critic_target(SPECS[0], me, b, none.target_actions(jax.random.key(2), learners, b["next_obs"]))
    moments = out["popart"][0][0].popart[0]
    np.testing.assert_allclose(moments, [0.5 * jnp.mean(y), 0.5 + 0.5 * jnp.mean(y**2)], rtol=1e-5)
    sigma = popart.sigma_of(moments)
    assert float(sigma) > 10.0  # the statistics moved a long way in one step
    # the loss is mean(((Q - mu') / sigma' - (y - mu') / sigma')^2) = mean((Q - y)^2) / sigma'^2
    loss_none, loss_popart = out["none"][1]["critic_loss"][0], out["popart"][1]["critic_loss"][0]
    np.testing.assert_allclose(loss_popart, loss_none / sigma**2, rtol=1e-4)
    np.testing.assert_allclose(out["popart"][1]["q"][0], out["none"][1]["q"][0], rtol=1e-5, atol=1e-6)  # logged Q


def test_critic_norm_none_changes_nothing():
    b = batch()
    learner = MADDPG(SPECS, MADDPGConfig())
    learners = learner.init_agents(jax.random.key(0))
    base = learner.update_round(jax.random.key(1), learners, lambda k: b)
    off = MADDPG(SPECS, MADDPGConfig(critic_norm="none", popart_beta=0.5))
    assert leaves_equal(off.update_round(jax.random.key(1), learners, lambda k: b), base)
    assert jax.tree.structure(off.init_agents(jax.random.key(0))) == jax.tree.structure(learners)  # same layout


def test_popart_trains_without_nan_on_twin_critics_under_h():
    cfg = MADDPGConfig(critic_norm="popart", num_critics=2, value_transform="sqrt", reward_scale=10.0)
    learner = MADDPG(SPECS, cfg)
    learners = learner.init_agents(jax.random.key(0))
    step = jax.jit(lambda k, lg, bt: learner.update_round(k, lg, lambda _: bt))
    for r in range(5):
        learners, metrics = step(jax.random.key(r), learners, batch(seed=r + 2))
        assert all(np.isfinite(np.asarray(v)).all() for v in metrics.values())
    assert all(np.isfinite(np.asarray(x)).all() for x in jax.tree.leaves(learners))
    for lg in learners:
        assert lg.popart.shape == (1, 2)
        assert float(lg.popart[0, 0]) < 0.0  # the rewards are <= 0: mu moved below 0


def test_popart_statistics_save_and_restore(tmp_path):
    from jaxmarl_pe.checkpoint import Checkpointer

    learner = MADDPG(SPECS, MADDPGConfig(critic_norm="popart"))
    learners = learner.init_agents(jax.random.key(0))
    learners = (learners[0].replace(popart=jnp.array([[-1.5, 4.0]])), learners[1])
    with Checkpointer(tmp_path / "ckpt") as ckpt:
        ckpt.save(1, learners, {})
        restored, _ = ckpt.restore(learner.init_agents(jax.random.key(3)), 1)
    np.testing.assert_array_equal(restored[0].popart, [[-1.5, 4.0]])
    assert leaves_equal(restored, learners)


def test_critic_norm_override_and_bad_value():
    assert compose(["algo.critic_norm=popart"]).learner.critic_norm == "popart"
    assert compose([]).learner.critic_norm == "none"
    with pytest.raises(ValueError, match=re.escape("critic_norm='bad' is not one of ('none', 'popart')")):
        MADDPGConfig(critic_norm="bad")
    with pytest.raises(ValueError, match=re.escape("critic_norm='bad'")):
        compose(["algo.critic_norm=bad"])
    with pytest.raises(ValueError, match="popart_beta"):
        MADDPGConfig(popart_beta=0.0)
