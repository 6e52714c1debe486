"""The on-policy baselines (`good=reinforce | actor_critic | trpo`, Table 1): returns and advantages against a
plain-Python reference across the 25-step cut, the losses and the adaptive KL penalty against hand numbers, the
config plumbing and refusals, the trainer's on-policy batching, and a short learning run of each on simple."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.onpolicy import PGConfig, PolicyGradient
from jaxmarl_pe.algos.pg_losses import (
    adapt_beta,
    discounted_returns,
    gae,
    kl_penalty_loss_fn,
    normalize,
    pg_loss_fn,
    value_loss_fn,
)
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import main, make_train


def _episodes(t=50, e=3, seed=0):
    rng = np.random.default_rng(seed)
    last = (np.arange(t) + 1) % 25 == 0  # two 25-step episodes per env, time-major
    return (
        rng.normal(size=(t, e)),
        rng.normal(size=(t, e)),
        rng.normal(size=(t, e)),
        np.broadcast_to(last[:, None], (t, e)),
    )


def test_returns_and_gae_match_a_plain_python_reference_and_stop_at_the_episode_end():
    reward, value, next_value, last = _episodes()
    gamma, lam = 0.95, 0.9
    want_g, want_a = np.zeros_like(reward), np.zeros_like(reward)
    for env in range(reward.shape[1]):
        for start in (0, 25):  # each episode on its own: nothing crosses the cut at step 25
            g = a = 0.0
            for t in reversed(range(start, start + 25)):
                g = reward[t, env] + gamma * g
                a = reward[t, env] + gamma * next_value[t, env] - value[t, env] + gamma * lam * a
                want_g[t, env], want_a[t, env] = g, a
    np.testing.assert_allclose(discounted_returns(jnp.asarray(reward), jnp.asarray(last), gamma), want_g, rtol=1e-5)
    np.testing.assert_allclose(
        gae(*map(jnp.asarray, (reward, value, next_value, last)), gamma, lam), want_a, rtol=1e-5, atol=1e-5
    )
    # lambda 0: the one-step TD error; the last step of an episode bootstraps from V of the true next observation
    a0 = gae(*map(jnp.asarray, (reward, value, next_value, last)), gamma, 0.0)
    np.testing.assert_allclose(a0, reward + gamma * next_value - value, rtol=1e-5, atol=1e-6)
    # hand numbers: r = (1, 2) in one 2-step episode, gamma 0.5 -> G = (1 + 0.5 * 2, 2)
    g = discounted_returns(jnp.asarray([1.0, 2.0]), jnp.asarray([False, True]), 0.5)
    np.testing.assert_allclose(g, [2.0, 2.0])


def test_losses_and_the_adaptive_penalty_hand_numbers():
    logp, adv = jnp.log(jnp.asarray([0.5, 0.25])), jnp.asarray([2.0, -1.0])
    assert float(pg_loss_fn(logp, adv)) == pytest.approx(-(np.log(0.5) * 2 - np.log(0.25)) / 2)
    # ratios (1, 2): -(1 * 2 + 2 * -1) / 2 + 0.5 * mean(0.1, 0.3) = 0 + 0.1
    loss = kl_penalty_loss_fn(logp, jnp.log(jnp.asarray([0.5, 0.125])), adv, jnp.asarray([0.1, 0.3]), 0.5)
    assert float(loss) == pytest.approx(0.1, abs=1e-6)
    assert float(value_loss_fn(jnp.asarray([1.0, 3.0]), jnp.asarray([0.0, 1.0]))) == pytest.approx(2.5)
    assert [float(adapt_beta(jnp.asarray(1.0), jnp.asarray(kl), 0.01)) for kl in (0.02, 0.01, 0.005)] == [2.0, 1.0, 0.5]
    assert float(adapt_beta(jnp.asarray(1e4), jnp.asarray(1.0), 0.01)) == 1e4  # bounded
    z = normalize(jnp.asarray([1.0, 2.0, 3.0]))
    np.testing.assert_allclose([float(z.mean()), float(z.std())], [0.0, 1.0], atol=1e-6)


def test_the_surrogate_has_the_vanilla_gradient_at_the_old_policy():
    # at the old policy the ratio is 1 and the KL's gradient is 0: the surrogate's gradient is the vanilla one
    from jaxmarl_pe import distributions

    logits_old = jax.random.normal(jax.random.key(0), (6, 8))
    act = jax.nn.one_hot(jnp.asarray([0, 1, 4, 2, 3, 4]), 5)
    act = jnp.concatenate([act, jax.nn.one_hot(jnp.asarray([2, 0, 1, 1, 2, 0]), 3)], -1)
    adv, chunks = jnp.asarray([1.0, -2.0, 0.5, 3.0, -1.0, 0.2]), (5, 3)
    logp = lambda lg: distributions.soft_log_likelihood(lg, act, chunks)  # noqa: E731
    vanilla = jax.grad(lambda lg: pg_loss_fn(logp(lg), adv))(logits_old)
    surrogate = jax.grad(
        lambda lg: kl_penalty_loss_fn(logp(lg), logp(logits_old), adv, distributions.kl(logits_old, lg, chunks), 3.0)
    )(logits_old)
    np.testing.assert_allclose(surrogate, vanilla, rtol=1e-5, atol=1e-7)
    assert float(jnp.abs(vanilla).max()) > 0.01  # a real gradient, not two zeros


def _batch(t=25, e=2, seed=0):
    k = jax.random.split(jax.random.key(seed), 3)
    return {
        "obs": (jax.random.normal(k[0], (t, e, 1, 4)),),
        "next_obs": (jax.random.normal(k[1], (t, e, 1, 4)),),
        "act": (jax.nn.one_hot(jax.random.randint(k[2], (t, e, 1), 0, 5), 5),),
        "rew": (jnp.linspace(-1, 1, t * e).reshape(t, e, 1),),
        "last": (jnp.arange(t) == t - 1)[:, None].repeat(e, 1),
    }


def test_the_learner_adapts_beta_with_the_kl_penalty_only_and_fits_v_to_its_targets():
    spec, batch = AgentSpec(0, 0, 4, (5,), "trpo"), _batch()
    moved = {}
    for objective in ("vanilla", "kl_penalty"):  # a large step: the KL overshoots 1.5 kl_target
        cfg = PGConfig(hidden=(8,), objective=objective, lr=0.1, epochs=5, kl_target=1e-4, kl_beta=1.0)
        learner = PolicyGradient((spec,), cfg)
        state = learner.init(jax.random.key(0))
        new, metrics = jax.jit(learner.update)(jax.random.key(1), state, batch)
        assert float(metrics["kl"][0]) > 1.5e-4 and float(metrics["beta"][0]) == 1.0
        moved[objective] = float(new[0].beta[0])
    assert moved == {"vanilla": 1.0, "kl_penalty": 2.0}
    # value targets: G_t for Monte-Carlo returns, A_t + V(o_t) (the lambda-return) for GAE
    from jaxmarl_pe.algos.onpolicy import advantages

    reward, value, next_value, last = map(jnp.asarray, _episodes(t=25, e=2))
    mc = PGConfig(advantage="returns", baseline="value")
    adv, target = advantages(mc, reward, value, next_value, last)
    np.testing.assert_allclose(target, discounted_returns(reward, last, 0.95), rtol=1e-6)
    np.testing.assert_allclose(adv, target - value, rtol=1e-6)
    adv, target = advantages(PGConfig(advantage="returns", baseline="none"), reward, value, next_value, last)
    np.testing.assert_allclose(adv, target, rtol=1e-6)
    next_value = next_value.at[:-1].set(value[1:])  # one episode: V(o_{t+1}) is the next step's V(o)
    adv, target = advantages(PGConfig(advantage="gae", gae_lambda=1.0), reward, value, next_value, last)
    # lambda 1: the return bootstrapped with V of the step after the episode's last
    boot = discounted_returns(reward.at[-1].add(0.95 * next_value[-1]), last, 0.95)
    np.testing.assert_allclose(target, boot, rtol=1e-5, atol=1e-5)
    np.testing.assert_allclose(adv, boot - value, rtol=1e-5, atol=1e-5)


def test_config_presets_iterations_of_whole_batches_and_refusals(capsys):
    trpo = compose(["good=trpo", "episodes=25000", "num_envs=50"])
    assert isinstance(trpo.learner, PGConfig) and trpo.learner.batch_episodes == 50
    assert trpo.learner.objective == "kl_penalty" and trpo.iteration_episodes == 1000 and trpo.num_iterations == 25
    ac = compose(["good=actor_critic", "episodes=24576", "num_envs=1024"])
    assert ac.learner.batch_episodes == 1024 and ac.learner.gae_lambda == 0.0 and ac.iteration_episodes == 1024
    assert compose(["good=reinforce", "episodes=24576"]).learner.advantage == "returns"
    with pytest.raises(
        ValueError, match=r"episodes=25000 must be a multiple of algo.batch_episodes=1024.*24576 or 25600"
    ):
        compose(["good=reinforce"])
    with pytest.raises(ValueError, match=r"num_envs=3 must divide algo.batch_episodes=50.*num_envs=2 or 5"):
        compose(["good=trpo", "num_envs=3"])
    with pytest.raises(ValueError, match=r"objective='clip' is not one of"):
        compose(["good=trpo", "algo.objective=clip"])
    with pytest.raises(ValueError, match="ensembles"):
        compose(["scenario=simple_push", "good=trpo", "adversary=trpo", "good_ensemble=2", "episodes=1000"])
    assert main(["good=reinforce", "--check"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error: episodes=25000") and err.count("\n") == 1 and "Traceback" not in err


def test_the_trainer_collects_whole_batches_and_updates_once_per_batch():
    config = compose(
        [
            "scenario=simple_speaker_listener",
            "good=reinforce",
            "episodes=64",
            "num_envs=8",
            "algo.batch_episodes=16",
            "log_every=32",
            "scenario.hidden=8",
        ]
    )
    tr = make_train(config)
    seen = []
    update = tr.learner.update

    def spy(key, state, b, round_index=0):
        """The update, plus checks of the batch's contents in the program: `last` marks every 25th step, and within
        an episode the next observation is the following step's (a misaligned cut or layout breaks one of them)."""
        seen.append(b)
        state, m = update(key, state, b, round_index)
        want = (jnp.arange(50) % 25 == 24)[:, None]
        same = jnp.all(b["next_obs"][1][:-1] == b["obs"][1][1:], axis=(-2, -1))  # listener, [49, E]
        m["last_ok"] = jnp.full((2,), jnp.all(b["last"] == want))
        m["next_ok"] = jnp.full((2,), jnp.all(same == ~want[:-1]))
        return state, m

    tr.learner.update = spy
    state0, iteration = tr.init(jax.random.key(0)), jax.jit(tr.iteration)
    runner, out = iteration(state0, np.zeros(config.iteration_steps, np.int32))
    assert (
        not hasattr(runner.learners, "replay") and int(runner.updates) == 2 and int(out["num_updates"]) == 2
    )  # 32 episodes / 16
    assert out["loss"]["last_ok"].tolist() == [2, 2] and out["loss"]["next_ok"].tolist() == [2, 2]  # both batches
    batch = seen[0]  # traced once: the shapes of every batch
    assert batch["obs"][0].shape == (50, 8, 1, 3) and batch["act"][1].shape == (50, 8, 1, 5)  # 2 episodes per env
    assert batch["last"].shape == (50, 8) and len(seen) == 1
    runner, _ = iteration(runner, np.zeros(config.iteration_steps, np.int32))
    assert int(runner.updates) == 4 and int(runner.t) == 64 * 25
    moved = [
        not np.array_equal(a, b)
        for a, b in zip(
            jax.tree.leaves(state0.learners[0].params["pi"]), jax.tree.leaves(runner.learners[0].params["pi"])
        )
    ]
    assert all(moved)  # every policy tensor of the speaker changed
    acts = tr.learner.act(jax.random.key(1), runner.learners, runner.obs)
    assert all(np.allclose(np.asarray(a).sum(-1), 1.0) and set(np.unique(np.asarray(a))) <= {0.0, 1.0} for a in acts)


# Actor-Critic at its preset lr 1e-2 is unstable with 32-episode batches on simple (seeds measured: from -46, -42,
# -41 to -44, -24, -77); lr 3e-3 learns. Its Table 1 run at lr 1e-2 drifts away late as well (table1_baselines.md).
@pytest.mark.parametrize("algo, extra", [("reinforce", []), ("actor_critic", ["algo.lr=0.003"]), ("trpo", [])])
def test_each_baseline_learns_simple_above_its_initial_policy(algo, extra):
    # one iteration per batch, so iteration 0 is the initial (untrained) policy's own batch
    config = compose(
        ["scenario=simple", f"good={algo}", "episodes=1024", "num_envs=32", "algo.batch_episodes=32", "log_every=32"]
        + extra
    )
    tr = make_train(config)
    _, out = jax.jit(jax.vmap(tr.run))(jax.vmap(jax.random.key)(jnp.arange(2)))
    reward = np.asarray(out["reward"])[..., 0]  # [seeds, iterations]
    first, final = reward[:, 0].mean(), reward[:, -4:].mean()
    assert final > 0.75 * first, (algo, first, final)  # rewards are negative distances^2: higher is better
