"""IPPO and MAPPO (`good=ippo | mappo`, PPO-clip in the on-policy learner): the clipped surrogate, the clipped value
loss, GAE and the value normaliser against hand numbers; parameter sharing against a single agent fed the pooled
samples; MAPPO's centralised V input; the presets and refusals; a fused-loop run of MAPPO on cooperative navigation
and a short learning run on simple."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe.algos import ppo
from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.onpolicy import NormedPGGroup, PGConfig, PolicyGradient
from jaxmarl_pe.algos.pg_losses import gae, pg_loss_fn
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import main, make_train


# --- the losses, GAE and the normaliser: hand numbers -------------------------------------------------
def test_the_clipped_surrogate_hand_numbers_and_its_gradient():
    # ratios (1.5, 0.5, 2.0), advantages (1, 1, -1), eps 0.2: min(1.5, 1.2) = 1.2, min(0.5, 0.8) = 0.5,
    # min(-2.0, -1.2) = -2.0 -> loss -(1.2 + 0.5 - 2.0) / 3 = 0.1
    logp_old, logp = jnp.log(jnp.asarray([0.5, 0.5, 0.25])), jnp.log(jnp.asarray([0.75, 0.25, 0.5]))
    adv = jnp.asarray([1.0, 1.0, -1.0])
    assert float(ppo.clipped_surrogate_loss(logp, logp_old, adv, 0.2)) == pytest.approx(0.1, abs=1e-6)
    # d/dlogp: the first sample is clipped (ratio above 1 + eps, A > 0): no gradient; the others -r A / 3
    grad = jax.grad(ppo.clipped_surrogate_loss)(logp, logp_old, adv, 0.2)
    np.testing.assert_allclose(grad, [0.0, -0.5 / 3, 2.0 / 3], atol=1e-6)
    # a ratio below 1 - eps with A < 0 is clipped too; inside the band the loss is -mean(r A)
    assert (
        float(
            jax.grad(ppo.clipped_surrogate_loss)(
                jnp.log(jnp.asarray([0.1])), jnp.log(jnp.asarray([0.5])), jnp.asarray([-1.0]), 0.2
            )[0]
        )
        == 0.0
    )
    # at the old policy every ratio is 1: the vanilla policy gradient
    np.testing.assert_allclose(
        jax.grad(ppo.clipped_surrogate_loss)(logp_old, logp_old, adv, 0.2),
        jax.grad(pg_loss_fn)(logp_old, adv),
        atol=1e-7,
    )


def test_the_clipped_value_loss_hand_numbers_and_its_gradient():
    # V_old (0, 0, 1), V (0.5, -0.1, 1.5), R (1, 1, 0), eps 0.2:
    # max((0.5-1)^2, (0.2-1)^2) = 0.64; max(1.21, 1.21) = 1.21; max((1.5-0)^2, (1.2-0)^2) = 2.25 -> mean 4.1 / 3
    old, v, target = jnp.asarray([0.0, 0.0, 1.0]), jnp.asarray([0.5, -0.1, 1.5]), jnp.asarray([1.0, 1.0, 0.0])
    assert float(ppo.clipped_value_loss(v, old, target, 0.2)) == pytest.approx(4.1 / 3, abs=1e-6)
    # the first sample's clipped term wins and is flat in V; the others 2 (V - R) / 3
    np.testing.assert_allclose(jax.grad(ppo.clipped_value_loss)(v, old, target, 0.2), [0.0, -2.2 / 3, 1.0], atol=1e-6)


def test_gae_hand_numbers_and_the_cut_at_the_time_limit():
    # one 3-step episode, gamma = lambda = 0.5: delta = r + 0.5 V' - V = (1, -1.5, 3);
    # A_2 = 3, A_1 = -1.5 + 0.25 * 3 = -0.75, A_0 = 1 + 0.25 * -0.75 = 0.8125
    r, v, v_next = jnp.asarray([1.0, 0.0, 2.0]), jnp.asarray([1.0, 2.0, 1.0]), jnp.asarray([2.0, 1.0, 4.0])
    last = jnp.asarray([False, False, True])
    np.testing.assert_allclose(gae(r, v, v_next, last, 0.5, 0.5), [0.8125, -0.75, 3.0], atol=1e-6)
    # time_limit=terminal (MAPPO's code): no bootstrap at the last step, delta_2 = 2 - 1 = 1 ->
    # A = (1 + 0.25 * -1.25, -1.5 + 0.25, 1) = (0.6875, -1.25, 1)
    spec = AgentSpec(0, 0, 4, (5,), "ippo")
    for time_limit, want in (("terminal", [0.6875, -1.25, 1.0]), ("bootstrap", [0.8125, -0.75, 3.0])):
        cut = PolicyGradient((spec,), PGConfig(time_limit=time_limit)).cut
        np.testing.assert_allclose(gae(r, v, cut(v_next, last), last, 0.5, 0.5), want, atol=1e-6)
    # two episodes back to back: the second's advantages do not leak into the first's last step
    two = gae(jnp.tile(r, 2), jnp.tile(v, 2), jnp.tile(v_next, 2), jnp.tile(last, 2), 0.5, 0.5)
    np.testing.assert_allclose(two, [0.8125, -0.75, 3.0] * 2, atol=1e-6)


def test_the_value_normaliser_hand_numbers():
    stats = ppo.norm_update(ppo.norm_init(1)[0], jnp.asarray([1.0, 3.0]))  # mean 2, mean of squares 5: var 1
    mean, std = ppo.norm_moments(stats)
    assert (float(mean), float(std)) == pytest.approx((2.0, 1.0), abs=1e-4)
    assert float(ppo.normalize_value(stats, jnp.asarray(3.0))) == pytest.approx(1.0, abs=1e-4)
    assert float(ppo.denormalize_value(stats, jnp.asarray(-1.0))) == pytest.approx(1.0, abs=1e-4)
    # a second batch (5, 5): debiased, the two batches weigh about equally -> mean 3.5, var (5 + 25) / 2 - 3.5^2 = 2.75
    mean, std = ppo.norm_moments(ppo.norm_update(stats, jnp.asarray([5.0, 5.0])))
    assert (float(mean), float(std) ** 2) == pytest.approx((3.5, 2.75), abs=1e-3)
    # a constant batch: the variance floor 1e-2 (std 0.1); nothing seen yet: mean 0, std 0.1
    assert float(ppo.norm_moments(ppo.norm_update(jnp.zeros(3), jnp.ones(4)))[1]) == pytest.approx(0.1, abs=1e-5)
    assert [float(x) for x in ppo.norm_moments(jnp.zeros(3))] == pytest.approx([0.0, 0.1], abs=1e-6)


def test_minibatches_split_the_batch_at_random():
    a, b = ppo.minibatch_indices(jax.random.key(0), 10, 3), ppo.minibatch_indices(jax.random.key(1), 10, 3)
    assert a.shape == (3, 3) and len(set(np.asarray(a).ravel())) == 9  # disjoint; the remainder (1) left out
    assert not np.array_equal(a, b)
    with pytest.raises(ValueError, match="exceeds"):
        ppo.minibatch_indices(jax.random.key(0), 2, 3)


# --- the learner: sharing, the centralised V, minibatches ------------------------------------------------
def _group_batch(t=25, e=2, n=2, d=4, seed=0):
    k = jax.random.split(jax.random.key(seed), 4)
    return {
        "obs": (jax.random.normal(k[0], (t, e, n, d)),),
        "next_obs": (jax.random.normal(k[1], (t, e, n, d)),),
        "act": (jax.nn.one_hot(jax.random.randint(k[2], (t, e, n), 0, 5), 5),),
        "rew": (jax.random.normal(k[3], (t, e, n)),),
        "last": (jnp.arange(t) == t - 1)[:, None].repeat(e, 1),
    }


PPO = PGConfig(
    hidden=(8,),
    lr=0.01,
    objective="clipped",
    epochs=3,
    value_clip=0.2,
    value_norm=True,
    normalize_advantage=True,
    entropy_coef=0.01,
    gae_lambda=0.95,
    time_limit="terminal",
)


def test_parameter_sharing_learns_one_policy_from_all_agents_samples():
    specs = tuple(AgentSpec(0, k, 4, (5,), "ippo") for k in range(2))
    shared = PolicyGradient(specs, dataclasses.replace(PPO, share_params=True))
    state = shared.init(jax.random.key(0))
    assert isinstance(state[0], NormedPGGroup)
    assert {x.shape[0] for x in jax.tree.leaves(state[0].params)} == {1}  # one set of weights for the group
    batch = _group_batch()
    new, metrics = jax.jit(shared.update)(jax.random.key(1), state, batch)
    assert np.asarray(metrics["pi_loss"][0]) == np.asarray(metrics["pi_loss"][1])
    # the same as one agent's learner fed both agents' samples side by side ([T, E, 2] -> [T, 2E], as pooled)
    single = PolicyGradient(specs[:1], dataclasses.replace(PPO, share_params=False))
    pooled = {
        k: (v[0].reshape(v[0].shape[0], -1, *v[0].shape[3:])[:, :, None],) for k, v in batch.items() if k != "last"
    } | {"last": jnp.repeat(batch["last"], 2, axis=1)}
    want, _ = jax.jit(single.update)(jax.random.key(1), state, pooled)
    for a, b in zip(jax.tree.leaves(new), jax.tree.leaves(want)):
        np.testing.assert_allclose(a, b, rtol=2e-5, atol=1e-6)
    assert not np.allclose(jax.tree.leaves(new[0].params)[0], jax.tree.leaves(state[0].params)[0])  # it learned
    # both agents act from the one policy: swapping their observations swaps their logits
    obs = jax.random.normal(jax.random.key(2), (3, 2, 4))
    lg, swapped = shared.logits(0, new[0].params["pi"], obs), shared.logits(0, new[0].params["pi"], obs[:, ::-1])
    np.testing.assert_allclose(lg[:, ::-1], swapped, rtol=1e-6)
    # without sharing each agent keeps its own weights, and they learn apart
    apart = PolicyGradient(specs, PPO)
    s0 = apart.init(jax.random.key(0))
    s1, _ = jax.jit(apart.update)(jax.random.key(1), s0, batch)
    kernel = jax.tree.leaves(s1[0].params["pi"])[1]  # [2, obs_dim, hidden]
    assert kernel.shape[0] == 2 and not np.allclose(kernel[0], kernel[1])


def test_mappo_values_see_every_agent_and_ippo_only_its_own():
    specs = (AgentSpec(0, 0, 4, (5,), "mappo"), AgentSpec(0, 1, 4, (5,), "mappo"), AgentSpec(1, 0, 3, (5, 2), "mappo"))
    mappo = PolicyGradient(specs, PPO)
    assert mappo.v_dim == (11, 11)  # 4 + 4 + 3: all observations, concatenated in env.agents order
    k = jax.random.split(jax.random.key(0), 2)
    batch = {"obs": (jax.random.normal(k[0], (5, 2, 2, 4)), jax.random.normal(k[1], (5, 2, 1, 3)))}
    central = ppo.central_obs(batch["obs"])
    assert central.shape == (5, 2, 11)
    np.testing.assert_array_equal(central[..., 4:8], batch["obs"][0][:, :, 1])
    np.testing.assert_array_equal(central[..., 8:], batch["obs"][1][:, :, 0])
    batch |= {
        "next_obs": batch["obs"],
        "act": (jnp.zeros((5, 2, 2, 5)), jnp.zeros((5, 2, 1, 7))),
        "rew": (jnp.zeros((5, 2, 2)), jnp.zeros((5, 2, 1))),
        "last": jnp.zeros((5, 2), bool),
    }
    unit = mappo.unit_batch(1, (0,), batch, (central, central))
    np.testing.assert_array_equal(unit["v_in"], central)  # the speaker-like group's V input: the whole vector
    ippo = PolicyGradient(tuple(dataclasses.replace(s, algo="ippo") for s in specs), PPO)
    assert ippo.v_dim == (4, 3)
    np.testing.assert_array_equal(ippo.unit_batch(1, (0,), batch, None)["v_in"], batch["obs"][1][:, :, 0])
    # a shared group's central input: the same vector for each of its agents, side by side
    shared = PolicyGradient(specs, dataclasses.replace(PPO, share_params=True))
    v_in = shared.unit_batch(0, (0, 1), batch, (central, central))["v_in"]
    assert v_in.shape == (5, 4, 11)
    assert np.array_equal(v_in[:, 0::2], central) and np.array_equal(v_in[:, 1::2], central)


def test_minibatch_epochs_step_once_per_minibatch_and_depend_on_the_key():
    spec = AgentSpec(0, 0, 4, (5,), "ippo")
    batch = _group_batch(n=1)
    out = {}
    for m in (1, 4):
        learner = PolicyGradient((spec,), dataclasses.replace(PPO, minibatches=m, epochs=2))
        state = learner.init(jax.random.key(0))
        for key in (1, 2):
            new, metrics = jax.jit(learner.update)(jax.random.key(key), state, batch)
            out[m, key] = new
            assert np.isfinite(np.asarray(metrics["kl"])).all()
        adam_steps = int(jax.tree.leaves(out[m, 1][0].opt)[0][0])  # Adam's step count, this agent's
        assert adam_steps == 2 * m
    same = lambda a, b: all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))  # noqa: E731
    assert same(out[1, 1], out[1, 2])  # the whole batch: the key does not matter
    assert not same(out[4, 1], out[4, 2])  # another split of the batch, another update


# --- config, the fused loop and learning ---------------------------------------------------------------
def test_presets_and_refusals(capsys):
    cfg = compose(["scenario=simple_spread", "good=mappo"])  # without algo=: conf/algo/mappo.yaml
    lc = cfg.learner
    assert (lc.objective, lc.clip_eps, lc.value_clip, lc.epochs, lc.minibatches, lc.entropy_coef) == (
        "clipped",
        0.2,
        0.2,
        15,
        1,
        0.01,
    )
    assert (lc.lr, lc.gamma, lc.gae_lambda, lc.grad_clip, lc.batch_episodes) == (7e-4, 0.99, 0.95, 10.0, 125)
    assert lc.share_params and lc.value_norm and lc.normalize_advantage and lc.time_limit == "terminal"
    assert lc.orthogonal and lc.layer_norm and lc.policy_gain == 0.01  # on-policy's network
    assert compose(["scenario=simple_spread", "good=ippo"]).learner == lc  # the same settings; V's input differs
    for override, needle in (
        ("algo.minibatches=0", "algo.minibatches"),
        ("algo.clip_eps=0", "algo.clip_eps"),
        ("algo.value_clip=-1", "algo.value_clip"),
        ("algo.time_limit=never", "time_limit"),
    ):
        with pytest.raises(ValueError, match=needle):
            compose(["good=ippo", override])
    with pytest.raises(ValueError, match="different families"):
        compose(["scenario=simple_tag", "good=mappo", "adversary=ippo"])
    assert main(["scenario=simple_spread", "good=mappo", "--check"]) == 0
    assert '"good": "mappo"' in capsys.readouterr().out


def test_mappo_trains_in_the_fused_loop(tmp_path):
    # cooperative navigation, the CLI end to end: 2 batches of 25 episodes, 2 epochs of 2 minibatches each
    run = tmp_path / "run"
    args = [
        "scenario=simple_spread",
        "good=mappo",
        "episodes=50",
        "num_envs=25",
        "algo.batch_episodes=25",
        "algo.epochs=2",
        "algo.minibatches=2",
        "scenario.hidden=16",
        "log_every=25",
        "progress=false",
        "tensorboard=false",
        f"run_dir={run}",
    ]
    assert main(args) == 0
    assert (run / "checkpoints").is_dir() and (run / "metrics").is_dir()
    config = compose(args[:-1])
    tr = make_train(config)
    state0 = tr.init(jax.random.key(0))
    assert jax.tree.leaves(state0.learners[0].params["v"])[1].shape == (1, 54, 16)  # one shared V over 3 x 18
    runner, out = jax.jit(tr.iteration)(state0, np.zeros(config.iteration_steps, np.int32))
    assert int(runner.updates) == 1 and not hasattr(runner.learners, "replay")
    assert all(np.isfinite(np.asarray(v)).all() for v in out["loss"].values())
    assert float(out["loss"]["kl"][0]) > 0 and len(set(np.asarray(out["loss"]["v_loss"]).tolist())) == 1
    moved = [
        not np.array_equal(a, b)
        for a, b in zip(jax.tree.leaves(state0.learners[0].params), jax.tree.leaves(runner.learners[0].params))
    ]
    assert all(moved) and float(runner.learners[0].v_norm[0, 2]) > 0  # every tensor, and the value moments


@pytest.mark.parametrize("algo", ["ippo", "mappo"])
def test_ppo_learns_simple_above_its_initial_policy(algo):
    # the preset but 25-episode batches: 40 updates; iteration 0 is the untrained policy's own batch.
    # Measured (2 seeds): IPPO from -42, -46 to -6, -7 (mean of the last 4 iterations), in 7 s.
    config = compose(
        ["scenario=simple", f"good={algo}", "episodes=1000", "num_envs=25", "algo.batch_episodes=25", "log_every=25"]
    )
    tr = make_train(config)
    _, out = jax.jit(jax.vmap(tr.run))(jax.vmap(jax.random.key)(jnp.arange(2)))
    reward = np.asarray(out["reward"])[..., 0]  # [seeds, iterations]
    first, final = reward[:, 0].mean(), reward[:, -4:].mean()
    assert final > 0.4 * first, (algo, first, final)  # rewards are negative distances^2: higher is better
