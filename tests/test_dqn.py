"""Independent DQN (`good=dqn`, the paper's Table 1 baseline): the joint-index encoding, epsilon schedule, target
and loss against hand numbers, the target update, acting, the config plumbing and a short learning run on simple."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe import evaluate
from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.dqn import DQN, DQNConfig, decode, dqn_loss_fn, dqn_target, encode, epsilon
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train

SPECS = (AgentSpec(0, 0, 3, (3,), "dqn"), AgentSpec(1, 0, 4, (5, 4), "dqn"), AgentSpec(1, 1, 4, (5, 4), "dqn"))


def test_joint_index_encoding_hand_numbers_and_round_trip():
    # chunks (5, 4): index 13 = move 3 (13 // 4), message 1 (13 % 4)
    np.testing.assert_array_equal(encode(jnp.asarray(13), (5, 4)), [0, 0, 0, 1, 0, 0, 1, 0, 0])
    assert int(decode(jnp.asarray([0, 0, 0, 1, 0, 0, 1, 0, 0.0]), (5, 4))) == 13
    for chunks in ((3,), (5,), (5, 4), (5, 10)):
        every = jnp.arange(int(np.prod(chunks)))
        np.testing.assert_array_equal(decode(encode(every, chunks), chunks), every)


def test_epsilon_schedule_target_and_loss_hand_numbers():
    eps = [float(epsilon(jnp.asarray(r), 1.0, 0.05, 10)) for r in (0, 5, 10, 20)]
    np.testing.assert_allclose(eps, [1.0, 0.525, 0.05, 0.05], atol=1e-6)
    y = dqn_target(jnp.asarray([1.0, -1.0]), jnp.asarray([1.0, 0.0]), jnp.asarray([2.0, 5.0]), 0.5)
    np.testing.assert_allclose(y, [2.0, -1.0])  # 1 + 0.5 * 2; the terminal row keeps r
    assert float(dqn_loss_fn(jnp.asarray([1.0, 1.0]), y)) == pytest.approx(2.5)  # ((1 - 2)^2 + (1 + 1)^2) / 2
    assert DQN(SPECS, DQNConfig(eps_decay=0.5), total_rounds=100).decay_rounds == 50


def _batch(b=32, seed=0):
    k = jax.random.split(jax.random.key(seed), 6)
    act1 = encode(jax.random.randint(k[4], (b, 2), 0, 20), (5, 4))
    return {
        "obs": (jax.random.normal(k[0], (b, 1, 3)), jax.random.normal(k[1], (b, 2, 4))),
        "next_obs": (jax.random.normal(k[2], (b, 1, 3)), jax.random.normal(k[3], (b, 2, 4))),
        "act": (encode(jax.random.randint(k[5], (b, 1), 0, 3), (3,)), act1),
        "rew": (jnp.ones((b, 1)), -jnp.ones((b, 2))),
        "terminated": jnp.zeros((b,), bool),
    }


def test_a_round_steps_every_agent_moves_targets_by_tau_and_counts_rounds():
    learner = DQN(SPECS, DQNConfig(hidden=(16,), tau=0.25))
    state = learner.init_agents(jax.random.key(0))
    batch = _batch()
    new, metrics = jax.jit(lambda key, st: learner.update_round(key, st, lambda k: batch))(jax.random.key(1), state)
    assert int(new.rounds) == 1 and sorted(metrics) == ["epsilon", "q", "q_loss"] and metrics["q"].shape == (3,)
    for g in range(2):
        for old_t, online, new_t in zip(
            jax.tree.leaves(state.groups[g].target_q),
            jax.tree.leaves(new.groups[g].q),
            jax.tree.leaves(new.groups[g].target_q),
        ):
            np.testing.assert_allclose(new_t, 0.75 * old_t + 0.25 * online, rtol=1e-6, atol=1e-7)
        assert any(
            not np.array_equal(a, b)
            for a, b in zip(jax.tree.leaves(state.groups[g].q), jax.tree.leaves(new.groups[g].q))
        )


def test_acting_is_uniform_at_epsilon_one_and_greedy_when_deterministic():
    learner = DQN(SPECS, DQNConfig(hidden=(16,)), total_rounds=10)
    state = learner.init_agents(jax.random.key(0))  # rounds 0: epsilon = eps_start = 1
    obs = (jax.random.normal(jax.random.key(1), (4000, 1, 3)), jax.random.normal(jax.random.key(2), (4000, 2, 4)))
    explore = learner.act(jax.random.key(3), state, obs)
    counts = np.bincount(np.asarray(decode(explore[1], (5, 4))).ravel(), minlength=20) / 8000
    assert np.all(np.abs(counts - 1 / 20) < 0.015)
    greedy = learner.act(jax.random.key(3), state, obs, deterministic=True)
    q = learner.q_values(1, state.groups[1].q, obs[1])
    np.testing.assert_array_equal(decode(greedy[1], (5, 4)), jnp.argmax(q, -1))
    late = state.replace(rounds=jnp.asarray(10, jnp.int32))  # past the decay: epsilon = eps_end = 0.05
    share = np.mean(
        np.asarray(decode(learner.act(jax.random.key(4), late, obs)[1], (5, 4))) == np.asarray(jnp.argmax(q, -1))
    )
    assert 0.93 < share < 0.97  # greedy, or a random pick that hits the greedy index (0.95 + 0.05 / 20)


def test_config_picks_the_dqn_preset_and_refuses_mixed_families():
    cfg = compose(["good=dqn"])  # speaker-listener: both agents are the good team; adversary= is not used
    assert isinstance(cfg.learner, DQNConfig) and cfg.learner.hidden == (64, 64)
    assert compose(["scenario=simple_tag", "good=dqn", "adversary=dqn", "algo.eps_end=0.1"]).learner.eps_end == 0.1
    with pytest.raises(ValueError, match="different families"):
        compose(["scenario=simple_tag", "good=dqn"])
    with pytest.raises(ValueError, match=r"algo.eps_end=2 must be a number in \[0, 1\]"):
        compose(["good=dqn", "algo.eps_end=2"])
    with pytest.raises(ValueError, match="dqn teams take good_ensemble=1"):
        compose(["scenario=simple_tag", "good=dqn", "adversary=dqn", "good_ensemble=2"])


def test_dqn_learns_simple_within_a_small_budget():
    cfg = compose(
        [
            "scenario=simple",
            "good=dqn",
            "episodes=1000",
            "num_envs=10",
            "warmup=1000",
            "batch_size=128",
            "update_every=25",
            "log_every=500",
            "buffer_size=20000",
            "scenario.hidden=[32,32]",
            "progress=false",
            "tensorboard=false",
        ]
    )
    tr = make_train(cfg)
    start = tr.init_learners(jax.random.key(0))
    runner, _ = jax.jit(tr.run)(jax.random.key(0), start)
    greedy = jax.jit(evaluate.make_rollout(tr, 200, True))
    trained = float(np.mean(greedy(runner.learners, jax.random.key(5))[0]["dist"][-1]))
    random = float(np.mean(jax.jit(evaluate.make_rollout(tr, 200, False))(start, jax.random.key(5))[0]["dist"][-1]))
    assert trained < 0.5 * random, (trained, random)  # measured: 0.14 against 1.25
