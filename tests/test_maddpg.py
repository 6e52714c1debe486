"""MADDPG/DDPG pieces: Gumbel-softmax, critic inputs, the per-tensor clip, the update schedule."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe import distributions
from jaxmarl_pe.algos.maddpg import AgentSpec, MADDPGConfig, clip_per_tensor, critic_input
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import update_schedule


def test_gumbel_softmax_distribution_matches_softmax():
    logits = jnp.array([1.0, 0.0, -1.0, 0.5, 2.0])
    samples = jax.vmap(lambda k: distributions.gumbel_softmax(k, logits, (5,)))(
        jax.random.split(jax.random.key(0), 40000)
    )
    assert samples.shape == (40000, 5)
    np.testing.assert_allclose(samples.sum(-1), 1.0, atol=1e-5)
    assert float(samples.min()) >= 0.0
    freq = np.bincount(np.asarray(samples.argmax(-1)), minlength=5) / 40000
    np.testing.assert_allclose(freq, jax.nn.softmax(logits), atol=0.01)  # argmax of a Gumbel sample ~ softmax


def test_gumbel_softmax_chunks_and_gradient():
    logits = jnp.arange(15.0) / 10
    key = jax.random.key(1)
    s = distributions.gumbel_softmax(key, logits, (5, 10))
    np.testing.assert_allclose([s[:5].sum(), s[5:].sum()], [1.0, 1.0], atol=1e-6)
    grad = jax.grad(lambda lg: distributions.gumbel_softmax(key, lg, (5, 10))[2])(logits)
    assert np.all(np.isfinite(grad)) and np.abs(grad[:5]).sum() > 0
    np.testing.assert_array_equal(grad[5:], 0.0)  # chunks are independent
    hard = distributions.gumbel_softmax(key, logits, (5, 10), hard=True)
    # forward value is the one-hot of each chunk (up to the rounding of onehot + soft - soft)
    np.testing.assert_allclose(hard, distributions.mode(s, (5, 10)), atol=1e-6)
    hard_grad = jax.grad(lambda lg: distributions.gumbel_softmax(key, lg, (5, 10), hard=True)[2])(logits)
    np.testing.assert_allclose(hard_grad, grad, atol=1e-6)  # straight-through: the soft gradient


def test_critic_inputs_maddpg_and_ddpg():
    b = 4
    obs = (jnp.arange(b * 3 * 16.0).reshape(b, 3, 16), 1000 + jnp.arange(b * 14.0).reshape(b, 1, 14))
    act = (-jnp.arange(b * 3 * 5.0).reshape(b, 3, 5), -1000 - jnp.arange(b * 5.0).reshape(b, 1, 5))
    central = critic_input(AgentSpec(0, 1, 16, (5,), "maddpg"), obs, act)
    assert central.shape == (b, 3 * 16 + 14 + 4 * 5)
    expect = np.concatenate(
        [
            obs[0][:, 0],
            obs[0][:, 1],
            obs[0][:, 2],
            obs[1][:, 0],
            act[0][:, 0],
            act[0][:, 1],
            act[0][:, 2],
            act[1][:, 0],
        ],
        -1,
    )
    np.testing.assert_array_equal(central, expect)
    local = critic_input(AgentSpec(0, 1, 16, (5,), "ddpg"), obs, act)
    np.testing.assert_array_equal(local, np.concatenate([obs[0][:, 1], act[0][:, 1]], -1))
    good_local = critic_input(AgentSpec(1, 0, 14, (5,), "ddpg"), obs, act)
    np.testing.assert_array_equal(good_local, np.concatenate([obs[1][:, 0], act[1][:, 0]], -1))


def test_clip_per_tensor_is_tf_clip_by_norm():
    grads = {"a": jnp.array([3.0, 4.0]), "b": jnp.array([0.1, 0.0]), "c": jnp.zeros(3)}
    out, _ = clip_per_tensor(0.5).update(grads, None)
    np.testing.assert_allclose(out["a"], [0.3, 0.4], rtol=1e-6)  # norm 5 -> 0.5
    np.testing.assert_allclose(out["b"], [0.1, 0.0])  # below the bound: unchanged
    np.testing.assert_array_equal(out["c"], 0.0)


def test_bad_learner_switch_rejected():
    with pytest.raises(ValueError, match="update_order='bogus'"):
        MADDPGConfig(update_order="bogus")


def _openai_updates(warmup, every, total):
    """openai/maddpg: after transition t (1-based), update iff t >= warmup and t % every == 0."""
    return [t for t in range(1, total + 1) if t >= warmup and t % every == 0]


@pytest.mark.parametrize("num_envs", [1, 3, 4, 64, 100, 256, 1024])
def test_update_schedule_matches_openai_cadence(num_envs):
    """Each env step is followed by the rounds openai runs after the transitions it holds, (t_before, t_after]: on
    openai's transitions themselves when num_envs divides update_every (1, 4, 100 here), up to num_envs - 1
    transitions later otherwise; and over a split into two calls as over one."""
    cfg = compose([f"num_envs={num_envs}", f"episodes={100 * num_envs}", "warmup=25600", "update_every=100"])
    steps = 30000 // num_envs + 7
    total = steps * num_envs
    counts = np.concatenate(
        [update_schedule(cfg, 0, steps // 2), update_schedule(cfg, (steps // 2) * num_envs, steps - steps // 2)]
    )
    expected = np.zeros(steps, np.int64)
    due = _openai_updates(25600, 100, total)
    for t in due:
        expected[(t - 1) // num_envs] += 1  # rounds due within an env step run after it
    np.testing.assert_array_equal(counts, expected)
    last = num_envs * (np.flatnonzero(counts) + 1)  # the last transition of each env step that rounds follow
    assert (set(due) <= set(last.tolist())) == (100 % num_envs == 0)  # each round right after openai's transition


@pytest.mark.parametrize(
    "overrides",
    [
        {"action_mode": "continuous"},
        {"actor_other_actions": "current", "update_order": "simultaneous", "clip_mode": "global", "hard_gumbel": True},
    ],
)
def test_switches_run_one_update(overrides):
    from jaxmarl_pe.algos.maddpg import MADDPG

    specs = (AgentSpec(0, 0, 3, (3,), "maddpg"), AgentSpec(1, 0, 11, (5,), "ddpg"))
    learner = MADDPG(specs, MADDPGConfig(**overrides))
    learners = jax.jit(learner.init_agents)(jax.random.key(0))  # jitted: one compile, not one per op
    b = 64
    k = jax.random.split(jax.random.key(1), 4)
    batch = {
        "obs": (jax.random.normal(k[0], (b, 1, 3)), jax.random.normal(k[1], (b, 1, 11))),
        "next_obs": (jax.random.normal(k[2], (b, 1, 3)), jax.random.normal(k[3], (b, 1, 11))),
        "act": (jnp.full((b, 1, 3), 1 / 3), jnp.full((b, 1, 5), 0.2)),
        "rew": (jnp.ones((b, 1)), jnp.ones((b, 1))),
        "terminated": jnp.zeros((b,), bool),
    }
    acts = jax.jit(learner.act)(jax.random.key(2), learners, batch["obs"])
    assert [a.shape for a in acts] == [(b, 1, 3), (b, 1, 5)]
    assert all(float(a.min()) >= 0.0 and float(a.max()) <= 1.0 for a in acts)
    new, metrics = jax.jit(lambda ls, key: learner.update_round(key, ls, lambda _: batch))(learners, jax.random.key(3))
    assert all(np.all(np.isfinite(v)) for v in metrics.values())
    changed = [
        not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(new[0].actor), jax.tree.leaves(learners[0].actor))
    ]
    assert any(changed)
