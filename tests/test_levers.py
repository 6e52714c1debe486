"""The Table 1 study's switches: the small loss functions against hand numbers, and what each switch changes."""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe
from conftest import FUSION_EMITTERS
from jaxmarl_pe import buffer, distributions
from jaxmarl_pe.algos.maddpg import (
    MADDPG,
    AgentSpec,
    MADDPGConfig,
    actor_loss_fn,
    critic_loss_fn,
    normalize_rewards,
    polyak,
    td_target,
    value_h,
    value_h_inv,
)
from jaxmarl_pe.config import compose

SPECS = (AgentSpec(0, 0, 3, (3,), "maddpg"), AgentSpec(1, 0, 11, (5,), "maddpg"))


def batch(b=32, seed=1):
    k = jax.random.split(jax.random.key(seed), 6)
    return {
        "obs": (jax.random.normal(k[0], (b, 1, 3)), jax.random.normal(k[1], (b, 1, 11))),
        "next_obs": (jax.random.normal(k[2], (b, 1, 3)), jax.random.normal(k[3], (b, 1, 11))),
        "act": (jax.nn.softmax(jax.random.normal(k[4], (b, 1, 3))), jax.nn.softmax(jax.random.normal(k[5], (b, 1, 5)))),
        "rew": (-jnp.arange(b, dtype=jnp.float32)[:, None] / b, -jnp.arange(b, dtype=jnp.float32)[:, None] / b),
        "terminated": jnp.zeros((b,), bool),
    }


def leaves_equal(a, b):
    return all(np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


# --- small pure functions, hand numbers ---------------------------------------------------------------------
def test_td_target_hand_numbers():
    y = td_target(jnp.array([1.0, -2.0]), jnp.array([1.0, 0.0]), jnp.array([[10.0], [7.0]]), 0.9)
    np.testing.assert_allclose(y, [1.0 + 9.0, -2.0])  # a terminated row does not bootstrap
    twin = td_target(jnp.array([0.0]), jnp.array([1.0]), jnp.array([[4.0, 3.0]]), 0.5)
    np.testing.assert_allclose(twin, [1.5])  # MATD3: the smaller of the two target critics


def test_critic_loss_hand_numbers():
    q, y = jnp.array([[1.0], [3.0]]), jnp.array([0.0, 1.0])
    np.testing.assert_allclose(critic_loss_fn(q, y), (1 + 4) / 2)
    np.testing.assert_allclose(critic_loss_fn(q, y, q_reg=0.1), 2.5 + 0.1 * (1 + 9) / 2)
    twin = jnp.array([[1.0, 2.0], [3.0, 1.0]])
    np.testing.assert_allclose(critic_loss_fn(twin, y), (1 + 4) / 2 + (4 + 0) / 2)  # each critic regresses y


def test_actor_loss_and_polyak_hand_numbers():
    np.testing.assert_allclose(actor_loss_fn(jnp.array([2.0, 4.0]), jnp.array([[1.0, -3.0]]), 1e-3), -3.0 + 1e-3 * 5.0)
    out = polyak({"w": jnp.array([1.0, 0.0])}, {"w": jnp.array([3.0, 10.0])}, 0.25)
    np.testing.assert_allclose(out["w"], [1.5, 2.5])


def test_the_message_penalty_adds_to_the_message_logits_only():
    q, logits = jnp.array([2.0, 4.0]), jnp.array([[1.0, -3.0, 2.0], [0.0, 1.0, -1.0]])  # the last 2: the message
    base = -3.0 + 1e-3 * (1 + 9 + 4 + 0 + 1 + 1) / 6
    np.testing.assert_allclose(actor_loss_fn(q, logits, 1e-3), base, rtol=1e-6)
    np.testing.assert_allclose(actor_loss_fn(q, logits, 1e-3, 0.1, message=2), base + 0.1 * (9 + 4 + 1 + 1) / 4)
    np.testing.assert_allclose(actor_loss_fn(q, logits, 1e-3, 0.1, message=0), base, rtol=1e-6)  # a silent agent
    np.testing.assert_allclose(actor_loss_fn(q, logits, 1e-3, 0.0, message=2), base, rtol=1e-6)
    grad = jax.grad(lambda x: actor_loss_fn(q, x, 0.0, 0.1, message=2))(logits)  # d/dm of 0.1 mean(m^2): 0.2 m / 4
    np.testing.assert_allclose(grad, [[0.0, -0.15, 0.1], [0.0, 0.05, -0.05]], rtol=1e-6)


def test_agent_specs_name_each_agents_message():
    from jaxmarl_pe.train import agent_specs

    listen = agent_specs(jaxmarl_pe.make("simple_speaker_listener"), compose(["scenario=simple_speaker_listener"]))
    assert [(s.chunks, s.message) for s in listen] == [((3,), 3), ((5,), 0)]
    ref = agent_specs(jaxmarl_pe.make("simple_reference"), compose(["scenario=simple_reference"]))
    assert [(s.chunks, s.message) for s in ref] == [((5, 10), 10), ((5, 10), 10)]
    for silent in ("simple_tag", "simple_adversary", "simple_spread"):  # no speaker: message_logit_reg changes nothing
        assert {s.message for s in agent_specs(jaxmarl_pe.make(silent), compose([f"scenario={silent}"]))} == {0}


def test_reward_normalisation_hand_numbers():
    r = jnp.array([1.0, 3.0])
    np.testing.assert_allclose(normalize_rewards(r, "none", 10.0), [10.0, 30.0])
    np.testing.assert_allclose(normalize_rewards(r, "batch", 1.0), [-1.0, 1.0], atol=1e-6)
    np.testing.assert_allclose(
        normalize_rewards(r, "buffer", 2.0, (jnp.array(2.0), jnp.array(0.5))), [-4.0, 4.0], rtol=1e-6
    )


def test_value_rescaling_hand_numbers_and_inverse():
    np.testing.assert_allclose(value_h(jnp.array([3.0, -8.0, 0.0])), [1.0 + 3e-3, -2.0 - 8e-3, 0.0], rtol=1e-6)
    x = jnp.array([-150.0, -16.0, -0.3, 0.0, 0.01, 42.0])
    np.testing.assert_allclose(value_h_inv(value_h(x)), x, rtol=1e-4, atol=5e-5)  # float32 cancellation near 0


def test_sqrt_value_transform_regresses_h_of_the_target():
    b = batch()
    learners = MADDPG(SPECS, MADDPGConfig()).init_agents(jax.random.key(0))
    out = {}
    for vt in ("none", "sqrt"):
        learner = MADDPG(SPECS, MADDPGConfig(value_transform=vt))
        update = jax.jit(lambda ls, bt, lr=learner: lr.update_agent(jax.random.key(1), SPECS[1], ls, bt)[1])
        out[vt] = update(learners, b)["critic_loss"]  # jitted: one compile is cheaper than op-by-op dispatch
    # an untrained critic is near 0; the raw targets are near r (in [-1, 0]) and h shrinks them toward 0
    assert 0 < float(out["sqrt"]) < float(out["none"])


def test_buffer_moments_use_only_valid_items():
    state = buffer.init({"rew": jnp.zeros((2,)), "x": jnp.zeros(())}, 8)
    state = buffer.add(state, {"rew": jnp.array([[1.0, 0.0], [3.0, 0.0], [5.0, 2.0]]), "x": jnp.zeros((3,))})
    mean, std = buffer.moments(state, lambda data: data["rew"])
    np.testing.assert_allclose(mean, [3.0, 2.0 / 3])  # the 5 zeroed empty slots do not count
    np.testing.assert_allclose(std, [np.std([1.0, 3.0, 5.0]), np.std([0.0, 0.0, 2.0])], rtol=1e-6)


def test_gumbel_temperature_flattens_samples():
    logits = jnp.array([3.0, 0.0, 0.0])
    keys = jax.random.split(jax.random.key(0), 4000)
    cold = jax.vmap(lambda k: distributions.gumbel_softmax(k, logits, (3,), 0.5))(keys)
    warm = jax.vmap(lambda k: distributions.gumbel_softmax(k, logits, (3,), 4.0))(keys)
    assert float(cold.max(-1).mean()) > float(warm.max(-1).mean()) + 0.3


# --- what each learner switch changes -----------------------------------------------------------------------
def test_target_init_independent_or_copied():
    own = MADDPG(SPECS, MADDPGConfig()).init_agents(jax.random.key(0))
    copy = MADDPG(SPECS, MADDPGConfig(target_init="copy")).init_agents(jax.random.key(0))
    assert leaves_equal(own[1].actor, copy[1].actor)  # the online networks do not depend on the switch
    assert leaves_equal(copy[1].target_actor, copy[1].actor) and leaves_equal(copy[0].target_critic, copy[0].critic)
    assert not leaves_equal(own[1].target_actor, own[1].actor)  # openai: the targets' own random init
    assert not leaves_equal(own[0].target_critic, own[0].critic)


def test_hard_gumbel_executes_one_hot_and_argmax_targets_are_the_mode():
    learner = MADDPG(SPECS, MADDPGConfig(hard_gumbel=True, target_actions="argmax"))
    learners = learner.init_agents(jax.random.key(0))
    b = batch()
    acts = learner.act(jax.random.key(2), learners, b["obs"])
    for a in acts:  # what the trainer executes and stores
        np.testing.assert_allclose(np.sort(np.asarray(a), -1)[..., -1], 1.0, atol=1e-6)
        np.testing.assert_allclose(np.asarray(a).sum(-1), 1.0, atol=1e-6)
    target = learner.target_actions(jax.random.key(3), learners, b["next_obs"])
    expect = [
        distributions.mode(learner.logits(g, learners[g].target_actor, b["next_obs"][g]), SPECS[g].chunks)
        for g in range(2)
    ]
    for t, e in zip(target, expect):
        np.testing.assert_array_equal(t, e)
    sampled = MADDPG(SPECS, MADDPGConfig()).target_actions(jax.random.key(3), learners, b["next_obs"])
    assert not np.array_equal(sampled[1], expect[1])  # openai: a soft sample of the target actor


def test_argmax_other_actions_feed_the_current_policies_mode(monkeypatch):
    learner = MADDPG(SPECS, MADDPGConfig(actor_other_actions="argmax"))
    learners = learner.init_agents(jax.random.key(0))
    seen = []
    original = learner.q_value
    monkeypatch.setattr(
        learner,
        "q_value",
        lambda spec, p, obs, act, *moments: seen.append(act) or original(spec, p, obs, act, *moments),
    )
    b = batch()
    learner.update_agent(jax.random.key(1), SPECS[1], learners, b)
    speaker = distributions.mode(learner.logits(0, learners[0].actor, b["obs"][0]), (3,))
    np.testing.assert_array_equal(seen[-1][0], speaker)  # the speaker's slot in the listener's actor loss


def test_after_round_targets_make_sequential_equal_simultaneous():
    b = batch()
    out = {}
    for update in ("per_agent", "after_round"):
        for order in ("sequential", "simultaneous"):
            learner = MADDPG(SPECS, MADDPGConfig(target_update=update, update_order=order))
            out[update, order] = learner.update_round(
                jax.random.key(5), learner.init_agents(jax.random.key(0)), lambda k: b
            )[0]
    # with the replay's other actions, an agent reads only the others' target actors, and after_round keeps them
    assert leaves_equal(out["after_round", "sequential"], out["after_round", "simultaneous"])
    assert not leaves_equal(out["per_agent", "sequential"][1].critic, out["per_agent", "simultaneous"][1].critic)
    for g in range(2):  # an agent's own targets get the same Polyak step either way
        assert leaves_equal(
            out["after_round", "sequential"][g].target_actor, out["per_agent", "simultaneous"][g].target_actor
        )


def test_policy_delay_skips_actor_and_targets_on_odd_rounds():
    learner = MADDPG(SPECS, MADDPGConfig(policy_delay=2, num_critics=2))
    learners = learner.init_agents(jax.random.key(0))
    b = batch()
    even, _ = learner.update_round(jax.random.key(1), learners, lambda k: b, round_index=2)
    odd, _ = learner.update_round(jax.random.key(1), learners, lambda k: b, round_index=3)
    for g in range(2):
        assert not leaves_equal(even[g].actor, learners[g].actor) and not leaves_equal(
            even[g].target_critic, learners[g].target_critic
        )
        assert leaves_equal(odd[g].actor, learners[g].actor) and leaves_equal(odd[g].actor_opt, learners[g].actor_opt)
        assert leaves_equal(odd[g].target_actor, learners[g].target_actor)
        assert leaves_equal(odd[g].target_critic, learners[g].target_critic)
        assert not leaves_equal(odd[g].critic, learners[g].critic)  # the critics learn every round
    q = learner.q_values(SPECS[0], jax.tree.map(lambda x: x[0], learners[0].critic), b["obs"], b["act"])
    assert q.shape == (32, 2) and not np.allclose(q[:, 0], q[:, 1])  # two independent critics


def test_the_message_penalty_steps_only_the_speakers_actor():
    b = batch()
    speaking = (AgentSpec(0, 0, 3, (3,), "maddpg", message=3), SPECS[1])
    out = {}
    for specs in (SPECS, speaking):
        for w in (0.0, 0.1):
            cfg = MADDPGConfig(message_logit_reg=w, target_update="after_round", update_order="simultaneous")
            learner = MADDPG(specs, cfg)
            out[specs[0].message, w] = learner.update_round(
                jax.random.key(5), learner.init_agents(jax.random.key(0)), lambda k: b
            )[0]
    assert leaves_equal(out[0, 0.0], out[0, 0.1])  # no agent speaks: the weight changes nothing
    assert leaves_equal(out[0, 0.0], out[3, 0.0])
    assert not leaves_equal(out[3, 0.0][0].actor, out[3, 0.1][0].actor)  # the speaker's step changes
    assert leaves_equal(out[3, 0.0][0].critic, out[3, 0.1][0].critic)
    assert leaves_equal(out[3, 0.0][1], out[3, 0.1][1])  # the silent listener is untouched


def test_the_message_penalty_decays_to_zero_at_the_last_round():
    from jaxmarl_pe.algos import maddpg_switches

    weight = maddpg_switches.message_weight(MADDPGConfig(message_logit_reg=0.1, message_logit_decay="linear"), 11)
    np.testing.assert_allclose([weight(jnp.asarray(r)) for r in (0, 5, 10, 20)], [0.1, 0.05, 0.0, 0.0], atol=1e-7)
    assert maddpg_switches.message_weight(MADDPGConfig(message_logit_reg=0.1), 11)(jnp.asarray(7)) == 0.1
    b = batch()
    speaking = (AgentSpec(0, 0, 3, (3,), "maddpg", message=3), SPECS[1])
    out = {}
    for decay, w in (("linear", 0.1), ("constant", 0.1), ("constant", 0.0)):
        learner = MADDPG(speaking, MADDPGConfig(message_logit_reg=w, message_logit_decay=decay), total_rounds=11)
        round_at = jax.jit(  # bits of two programs compared: XLA's fusion emitters, as users build (conftest)
            lambda r, ln=learner: ln.update_round(
                jax.random.key(5), ln.init_agents(jax.random.key(0)), lambda k: b, round_index=r
            )[0],
            compiler_options=FUSION_EMITTERS,
        )
        out[decay, w] = {r: round_at(jnp.asarray(r)) for r in (0, 10)}
    assert leaves_equal(out["linear", 0.1][0], out["constant", 0.1][0])  # round 0: the full weight
    assert leaves_equal(out["linear", 0.1][10], out["constant", 0.0][10])  # the last round: none
    assert not leaves_equal(out["constant", 0.1][10], out["constant", 0.0][10])


def test_linear_lr_decay_reaches_the_end_fraction():
    cfg = MADDPGConfig(lr=1e-3, lr_decay="linear", lr_end_frac=0.1)
    learner = MADDPG(SPECS[:1], cfg, total_rounds=4)
    params = {"w": jnp.zeros(())}
    state = learner.critic_txs[0].init(params)
    steps = []
    for _ in range(6):  # Adam's first steps move by about lr whatever the gradient's size
        upd, state = learner.critic_txs[0].update({"w": jnp.array(0.3)}, state, params)
        steps.append(-float(upd["w"]))
    np.testing.assert_allclose(steps[0], 1e-3, rtol=1e-3)
    np.testing.assert_allclose(steps[4:], 1e-4, rtol=1e-3)  # held at lr * lr_end_frac after the last round


def test_reward_scale_and_buffer_norm_change_the_critic_target():
    b = batch()
    stats = (tuple(jnp.full((1,), -0.5) for _ in range(2)), tuple(jnp.full((1,), 0.25) for _ in range(2)))
    b_stats = dict(b, rew_stats=stats)
    losses = {}
    for name, cfg, data in (
        ("plain", MADDPGConfig(), b),
        ("scaled", MADDPGConfig(reward_scale=10.0), b),
        ("buffer", MADDPGConfig(reward_norm="buffer"), b_stats),
    ):
        learner = MADDPG(SPECS, cfg)
        losses[name] = float(
            learner.update_round(jax.random.key(1), learner.init_agents(jax.random.key(0)), lambda k: data)[1][
                "critic_loss"
            ][1]
        )
    assert losses["scaled"] > 10 * losses["plain"]  # targets 10x larger, an untrained critic near 0
    assert losses["buffer"] != losses["plain"]


# --- the environment switch and the config --------------------------------------------------------------------
@pytest.mark.parametrize(
    "variant,shared,expected",
    [("paper", None, -0.5), ("paper", False, -0.25), ("mpe2", None, -0.25), ("mpe2", True, -0.5)],
)
def test_speaker_listener_shared_reward_switch(variant, shared, expected):
    from tests.test_scenarios_cooperative import listener_state

    env = jaxmarl_pe.make("simple_speaker_listener", variant=variant, shared_reward=shared)
    np.testing.assert_allclose(env.rewards(listener_state()), [expected, expected], rtol=1e-6)
    m = env.metrics(listener_state())
    assert set(m) == {"dist", "speed", "goal_nearest"}
    linear = jaxmarl_pe.make("simple_speaker_listener", variant=variant, shared_reward=shared, distance_reward="linear")
    np.testing.assert_allclose(linear.rewards(listener_state()), [2 * expected] * 2, rtol=1e-6)  # -d = -0.5 per agent


@pytest.mark.parametrize(
    "override,needle",
    [
        ("algo.lr=-0.01", "algo.lr=-0.01 must be a number in (0, inf)"),
        ("algo.gamma=1.5", "gamma=1.5"),
        ("algo.num_critics=3", "num_critics=3"),
        ("algo.target_actions=mode", "target_actions='mode'"),
        ("algo.reward_norm=running", "reward_norm='running'"),
        ("algo.policy_delay=0", "policy_delay=0"),
    ],
)
def test_bad_lever_values_rejected(override, needle):
    with pytest.raises(ValueError, match=re.escape(needle)):
        compose([override])


def test_tuned_preset_changes_three_learner_switches_and_not_the_task():
    import dataclasses

    tuned, faithful = compose(["algo=tuned"]), compose(["algo=maddpg"])
    changed = {
        f.name: getattr(tuned.learner, f.name)
        for f in dataclasses.fields(MADDPGConfig)
        if getattr(tuned.learner, f.name) != getattr(faithful.learner, f.name)
    }
    assert changed == {"lr": 0.005, "value_transform": "sqrt", "reward_scale": 10.0}
    # the task and the protocol stay the paper's: env, variant, cadence, batch, buffer, episodes
    assert dataclasses.replace(tuned, learner=faithful.learner) == faithful


def test_action_modes_of_the_evaluation_differ_as_documented():
    learner = MADDPG(SPECS, MADDPGConfig())
    learners = learner.init_agents(jax.random.key(0))
    obs = batch()["obs"]
    logits = learner.logits(1, learners[1].actor, obs[1])
    soft = learner.act(jax.random.key(1), learners, obs, deterministic="softmax")[1]
    np.testing.assert_allclose(soft, jax.nn.softmax(logits), rtol=1e-6)  # openai's mode(): no noise
    hard = learner.act(jax.random.key(1), learners, obs, deterministic=True)[1]
    np.testing.assert_array_equal(hard, jax.nn.one_hot(jnp.argmax(logits, -1), 5))


@pytest.mark.parametrize(
    "override,needle",
    [
        ("scenario.env.distance_reward=cubic", "distance_reward='cubic'"),
        ("scenario.env.shared_reward=maybe", "shared_reward='maybe'"),
    ],
)
def test_bad_env_switch_stops_before_anything_is_written(override, needle, tmp_path, capsys):
    from jaxmarl_pe.train import main

    assert main([override, f"run_dir={tmp_path / 'run'}"]) == 2
    assert needle in capsys.readouterr().err and not (tmp_path / "run").exists()


# --- the target bound of the one-preset study ------------------------------------------------------------------
def test_bound_target_and_widen_range_hand_numbers():
    from jaxmarl_pe.algos.maddpg import bound_target, widen_range

    y = jnp.array([-30.0, -5.0, 0.0, 3.0, 50.0])
    # rewards seen in [-1, 0.1], gamma 0.9: y within [-10, 1]
    np.testing.assert_allclose(bound_target(y, jnp.array([-1.0, 0.1]), 0.9), [-10.0, -5.0, 0.0, 1.0, 1.0], rtol=1e-6)
    # a range that excludes 0 is widened to hold it: only negative rewards seen, y <= 0
    np.testing.assert_allclose(bound_target(y, jnp.array([-2.0, -1.0]), 0.9), [-20.0, -5.0, 0.0, 0.0, 0.0], rtol=1e-6)
    np.testing.assert_array_equal(bound_target(y, jnp.array([-1.0, 0.1]), 1.0), y)  # undiscounted: no bound
    np.testing.assert_allclose(widen_range(jnp.array([-0.5, 0.0]), jnp.array([0.3, -0.2, 0.1])), [-0.5, 0.3])
    np.testing.assert_allclose(widen_range(jnp.array([0.0, 0.0]), jnp.array([-2.0, -1.0])), [-2.0, 0.0])


def _inflate_target_critics(learners, by: float):
    """Every target critic's output bias raised by `by` (a runaway overestimate of Q')."""

    def raise_bias(lg):
        flat, treedef = jax.tree_util.tree_flatten_with_path(lg.target_critic)
        last = max(i for i, (path, _) in enumerate(flat) if "bias" in jax.tree_util.keystr(path))
        leaves = [x + by if i == last else x for i, (_, x) in enumerate(flat)]
        return lg.replace(target_critic=jax.tree_util.tree_unflatten(treedef, leaves))

    return tuple(raise_bias(lg) for lg in learners)


def test_target_bound_cuts_a_runaway_target_and_tracks_the_reward_range():
    b = batch()  # rewards -k/32, k = 0..31: in [-0.97, 0]
    out = {}
    for bound in ("none", "reward_range"):
        learner = MADDPG(SPECS, MADDPGConfig(target_bound=bound))
        learners = _inflate_target_critics(learner.init_agents(jax.random.key(0)), 1000.0)
        out[bound] = learner.update_round(jax.random.key(1), learners, lambda k: b)
    assert out["none"][0][0].reward_range is None  # off by default: no state
    # unbounded, y is about r + 0.95 * 1000; bounded, y <= max(0, r_hi) / (1 - gamma) = 0, so the untrained
    # critic (outputs near 0) has a small loss
    assert float(out["none"][1]["critic_loss"][0]) > 1e5
    assert float(out["reward_range"][1]["critic_loss"][0]) < 1e3
    for g in range(2):
        np.testing.assert_allclose(out["reward_range"][0][g].reward_range, [[-31 / 32, 0.0]], rtol=1e-6)


def test_target_bound_under_h_bounds_the_untransformed_value():
    b = batch()
    learner = MADDPG(SPECS, MADDPGConfig(target_bound="reward_range", value_transform="sqrt"))
    learners = _inflate_target_critics(learner.init_agents(jax.random.key(0)), 50.0)  # h^-1(50) ~ 2.6e3
    plain = MADDPG(SPECS, MADDPGConfig(value_transform="sqrt"))
    bounded = float(learner.update_round(jax.random.key(1), learners, lambda k: b)[1]["critic_loss"][0])
    unbounded = float(plain.update_round(jax.random.key(1), learners, lambda k: b)[1]["critic_loss"][0])
    assert unbounded > 100 * bounded  # y_h = h(clip(...)) stays within h([-19.4, 0]) = [-3.5, 0]


def test_target_bound_override_and_bad_value():
    assert compose(["algo.target_bound=reward_range"]).learner.target_bound == "reward_range"
    with pytest.raises(ValueError, match=re.escape("target_bound='max'")):
        compose(["algo.target_bound=max"])


@pytest.mark.parametrize(
    "preset,switches",
    [
        ("tuned_twin_bound", {"num_critics": 2, "target_bound": "reward_range"}),
        ("tuned_matd3", {"num_critics": 2, "policy_delay": 2}),
        ("tuned_matd3_bound", {"num_critics": 2, "policy_delay": 2, "target_bound": "reward_range"}),
    ],
)
def test_candidate_presets_are_tuned_plus_their_switches(preset, switches):
    import dataclasses

    candidate, tuned = compose([f"algo={preset}"]), compose(["algo=tuned"])
    changed = {
        f.name: getattr(candidate.learner, f.name)
        for f in dataclasses.fields(MADDPGConfig)
        if getattr(candidate.learner, f.name) != getattr(tuned.learner, f.name)
    }
    assert changed == switches
    assert dataclasses.replace(candidate, learner=tuned.learner) == tuned  # the task and protocol stay the paper's
