"""Sec. 4.2, inferring other agents' policies (`algo.infer_policies=true`): the fit's loss and distributions
against hand numbers, the fit step, y from the fits' targets, and a short run through the trainer."""

from __future__ import annotations

import math

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe import distributions
from jaxmarl_pe.algos import infer
from jaxmarl_pe.algos.maddpg import MADDPG, AgentSpec, MADDPGConfig, approx_loss_fn, take
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train

# a speaker-like group of one agent (obs 3, 3 actions) and a group of two agents (obs 4, move 5 + say 2)
SPECS = (AgentSpec(0, 0, 3, (3,), "maddpg"), AgentSpec(1, 0, 4, (5, 2), "maddpg"), AgentSpec(1, 1, 4, (5, 2), "maddpg"))
LOG3 = math.log(3.0)


def _batch(b=16, w=24, seed=0):
    k = jax.random.split(jax.random.key(seed), 6)
    obs = (jax.random.normal(k[0], (b, 1, 3)), jax.random.normal(k[1], (b, 2, 4)))
    # the newest transitions: fixed one-hot actions per agent (agent 0: 2; agents 1, 2: move 1 / 3, say 0 / 1)
    act0 = jnp.broadcast_to(jax.nn.one_hot(2, 3), (w, 1, 3))
    act1 = jnp.stack(
        [
            jnp.concatenate([jax.nn.one_hot(1, 5), jax.nn.one_hot(0, 2)]),
            jnp.concatenate([jax.nn.one_hot(3, 5), jax.nn.one_hot(1, 2)]),
        ]
    )
    recent = {
        "obs": (jax.random.normal(k[2], (w, 1, 3)), jax.random.normal(k[3], (w, 2, 4))),
        "act": (act0, jnp.broadcast_to(act1, (w, 2, 7))),
    }
    return {
        "obs": obs,
        "next_obs": (jax.random.normal(k[4], (b, 1, 3)), jax.random.normal(k[5], (b, 2, 4))),
        "recent": recent,
    }


# --- hand numbers ---------------------------------------------------------------------------------------------
def test_soft_likelihood_entropy_and_kl_hand_numbers():
    logits = jnp.asarray([0.0, LOG3, 0.0, 0.0, 0.0])  # chunks (2, 3): softmax [1/4, 3/4] and uniform thirds
    action = jnp.asarray([0.5, 0.5, 1.0, 0.0, 0.0])
    # 0.5 ln(1/4) + 0.5 ln(3/4) + ln(1/3)
    np.testing.assert_allclose(distributions.soft_log_likelihood(logits, action, (2, 3)), -1.935600, atol=1e-5)
    # -(1/4 ln 1/4 + 3/4 ln 3/4) + ln 3
    np.testing.assert_allclose(distributions.entropy(logits, (2, 3)), 1.660947, atol=1e-5)
    # KL([1/4, 3/4] || [1/2, 1/2]) = 1/4 ln(1/2) + 3/4 ln(3/2); the uniform chunks add 0
    np.testing.assert_allclose(distributions.kl(logits, jnp.zeros(5), (2, 3)), 0.130812, atol=1e-5)
    assert float(distributions.kl(logits, logits, (2, 3))) == pytest.approx(0.0, abs=1e-7)


def test_fit_loss_hand_numbers():
    logits = jnp.asarray([[0.0, LOG3, 0.0, 0.0, 0.0]] * 2)
    action = jnp.asarray([[0.5, 0.5, 1.0, 0.0, 0.0], [0.0, 1.0, 0.0, 1.0, 0.0]])
    # rows: -ll = 1.935600 and -(ln 3/4 + ln 1/3) = 1.386294; entropy 1.660947 both
    expected = (1.935600 + 1.386294) / 2 - 0.1 * 1.660947
    np.testing.assert_allclose(approx_loss_fn(logits, action, (2, 3), 0.1), expected, atol=1e-5)


# --- the fit step and the target ------------------------------------------------------------------------------
def test_fit_steps_move_each_fit_to_its_agents_actions_and_never_fit_oneself():
    learner = MADDPG(SPECS, MADDPGConfig(infer_policies=True))
    learners, b = jax.jit(learner.init_agents)(jax.random.key(0)), _batch()  # jitted: one compile, not one per op
    spec = SPECS[1]  # agent 1 fits agents 0 and 2
    me0 = take(learners[1], spec.slot)
    fit = jax.jit(lambda me: infer.fit_policies(learner, spec, me, learners, b))
    me, losses = me0, []
    for _ in range(60):
        me, m = fit(me)
        losses.append(float(m["approx_loss"]))
    assert losses[-1] < 0.25 * losses[0], losses[::10]
    for x, y in zip(jax.tree.leaves(take(me.approx[1], 0)), jax.tree.leaves(take(me0.approx[1], 0))):
        np.testing.assert_array_equal(x, y)  # its fit of itself: untouched
    for x, y in zip(jax.tree.leaves(take(me.target_approx[1], 0)), jax.tree.leaves(take(me0.target_approx[1], 0))):
        np.testing.assert_array_equal(x, y)
    probs = jax.nn.softmax(learner.logits(0, me.approx[0], b["recent"]["obs"][0])[..., :3])
    assert float(probs[..., 2].mean()) > 0.9  # agent 0 always played action 2
    logits2 = learner.logits(1, me.approx[1], b["recent"]["obs"][1])[:, 1]  # the fit of agent 2: move 3, say 1
    assert float(jax.nn.softmax(logits2[:, :5])[:, 3].mean()) > 0.9
    assert float(jax.nn.softmax(logits2[:, 5:])[:, 1].mean()) > 0.9
    assert np.isfinite(float(m["approx_kl"])) and float(m["approx_kl"]) > 0


def test_targets_from_fits_that_copy_the_true_targets_are_the_true_target_actions():
    learner = MADDPG(SPECS, MADDPGConfig(infer_policies=True, target_actions="argmax"))
    learners, b = learner.init_agents(jax.random.key(1)), _batch(seed=3)
    for spec in SPECS:
        me = take(learners[spec.group], spec.slot)
        me = me.replace(target_approx=tuple(lg.target_actor for lg in learners))
        fitted = infer.fitted_target_actions(learner, jax.random.key(2), spec, me, b["next_obs"])
        true = learner.target_actions(jax.random.key(2), learners, b["next_obs"])
        for x, y in zip(fitted, true):
            np.testing.assert_array_equal(x, y)
    # and the fresh fits (their own random init) give other actions
    me = take(learners[0], 0)
    fitted = infer.fitted_target_actions(learner, jax.random.key(2), SPECS[0], me, b["next_obs"])
    assert not np.array_equal(fitted[1], learner.target_actions(jax.random.key(2), learners, b["next_obs"])[1])


# --- through the trainer --------------------------------------------------------------------------------------
def test_a_short_run_with_inferred_policies():
    cfg = compose(
        [
            "scenario=simple_speaker_listener",
            "algo=maddpg",
            "algo.infer_policies=true",
            "algo.infer_window=50",
            "episodes=40",
            "log_every=20",
            "warmup=200",
            "batch_size=32",
            "buffer_size=2000",
            "update_every=50",
            "num_envs=2",
            "scenario.hidden=[16,16]",
            "progress=false",
            "tensorboard=false",
        ]
    )
    tr = make_train(cfg)
    assert tr.learner.recent_window == 50
    start = tr.init_learners(jax.random.key(0))
    runner, out = jax.jit(tr.run)(jax.random.key(0), start)
    loss = jax.device_get(out["loss"])
    assert sorted(loss) == ["actor_loss", "approx_kl", "approx_loss", "critic_loss", "q"]
    assert int(np.asarray(out["num_updates"]).sum()) > 0 and all(np.isfinite(v).all() for v in loss.values())
    assert (loss["approx_loss"] > 0).all() and (loss["approx_kl"] > 0).all()
    # the speaker's fit of the listener moved; the listener's fit of itself did not
    moved = lambda a, b: any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))  # noqa: E731
    final, start = runner.learners.agents, start.agents
    assert moved(take(final[0].approx[1], 0), take(start[0].approx[1], 0))
    assert not moved(take(final[1].approx[1], 0), take(start[1].approx[1], 0))


def test_ddpg_teams_keep_no_fits_and_continuous_actions_are_refused():
    tr = make_train(compose(["scenario=simple_tag", "good=ddpg", "adversary=maddpg", "algo.infer_policies=true"]))
    learners = jax.eval_shape(tr.learner.init_agents, jax.random.key(0))
    assert learners[0].approx is not None and learners[1].approx is None  # predators MADDPG, prey DDPG
    assert [x.shape[:2] for x in jax.tree.leaves(learners[0].approx)][:1] == [(3, 3)]
    with pytest.raises(ValueError, match="action_mode='discrete'"):
        MADDPGConfig(infer_policies=True, action_mode="continuous")
