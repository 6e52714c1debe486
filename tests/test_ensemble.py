"""Sec. 4.3, policy ensembles (`good_ensemble=K`, `adversary_ensemble=K`): each agent of the team holds K
sub-policies and one critic, a sub-policy is drawn per episode and shared by the team, each sub-policy learns from
its own replay D^(k), and y takes the next actions of the sub-policies that acted in the transition's episode."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from jaxmarl_pe import distributions, evaluate, export
from jaxmarl_pe.algos.maddpg import MADDPG, AgentSpec, MADDPGConfig, take
from jaxmarl_pe.config import compose
from jaxmarl_pe.train import make_train, train

# an ensemble group of two agents (obs 4, 5 moves, K = 3) and a single-policy agent (obs 3, 5 moves)
SPECS = (
    AgentSpec(0, 0, 4, (5,), "maddpg", ensemble=3),
    AgentSpec(0, 1, 4, (5,), "maddpg", ensemble=3),
    AgentSpec(1, 0, 3, (5,), "maddpg"),
)


def _moved(a, b) -> bool:
    return any(not np.array_equal(x, y) for x, y in zip(jax.tree.leaves(a), jax.tree.leaves(b)))


def test_each_row_acts_with_its_episodes_sub_policy_and_the_critic_is_one_per_agent():
    learner = MADDPG(SPECS, MADDPGConfig(hidden=(16,)))
    learners = learner.init_agents(jax.random.key(0))
    kernel = learners[0].actor["params"]["Dense_0"]["kernel"]
    assert kernel.shape == (2, 3, 4, 16)  # [n_g, K, in, out]
    assert learners[0].critic["params"]["Dense_0"]["kernel"].shape[0] == 2  # one critic per agent
    assert learners[1].actor["params"]["Dense_0"]["kernel"].shape == (1, 3, 16)
    k0, k1, k2 = (jax.tree.map(lambda x, k=k: x[:, k], learners[0].actor) for k in range(3))
    assert _moved(k0, k1) and _moved(k1, k2)  # sub-policies start apart
    obs = jax.random.normal(jax.random.key(1), (6, 2, 4))
    index = jnp.asarray([0, 1, 2, 2, 1, 0])
    picked = learner.logits(0, learners[0].actor, obs, index)
    apply = jax.vmap(learner.actors[0].apply, in_axes=(0, -2), out_axes=-2)  # one sub-policy's [n_g] actors
    alone = [apply(jax.tree.map(lambda x, k=k: x[:, k], learners[0].actor), obs) for k in range(3)]
    for row, k in enumerate(np.asarray(index)):
        np.testing.assert_array_equal(picked[row], alone[k][row])
    with pytest.raises(ValueError, match="policy index"):
        learner.logits(0, learners[0].actor, obs)
    # acting: the argmax of the row's sub-policy; the single group ignores the index
    obs_all = (obs, jax.random.normal(jax.random.key(2), (6, 1, 3)))
    acts = learner.act(
        jax.random.key(3), learners, obs_all, deterministic=True, context=(index, jnp.zeros((6,), jnp.int32))
    )
    np.testing.assert_array_equal(acts[0], distributions.mode(picked, (5,)))
    # y's next actions come from the target of the stored sub-policy
    cfg = MADDPGConfig(hidden=(16,), target_actions="argmax")
    tgt = MADDPG(SPECS, cfg).target_actions(jax.random.key(4), learners, obs_all, (index, jnp.zeros((6,), jnp.int32)))
    np.testing.assert_array_equal(
        tgt[0], distributions.mode(learner.logits(0, learners[0].target_actor, obs, index), (5,))
    )


def test_a_round_steps_every_sub_policy_on_its_own_replay_and_the_shared_critic_each_time():
    learner = MADDPG(SPECS, MADDPGConfig(hidden=(16,)))
    learners = jax.jit(learner.init_agents)(jax.random.key(0))  # jitted: one compile, not one per op
    asked = []

    def sample_batch(key, policy=None):
        asked.append(policy)
        k = jax.random.split(key, 5)
        b = 8
        return {
            "obs": (jax.random.normal(k[0], (b, 2, 4)), jax.random.normal(k[1], (b, 1, 3))),
            "next_obs": (jax.random.normal(k[2], (b, 2, 4)), jax.random.normal(k[3], (b, 1, 3))),
            "act": (jax.nn.softmax(jax.random.normal(k[4], (b, 2, 5))), jnp.full((b, 1, 5), 0.2)),
            "rew": (jnp.ones((b, 2)), -jnp.ones((b, 1))),
            "terminated": jnp.zeros((b,), bool),
            "policy_index": (jnp.full((b,), 0 if policy is None else policy[1], jnp.int32), jnp.zeros((b,), jnp.int32)),
        }

    new, metrics = jax.jit(lambda k, lg: learner.update_round(k, lg, sample_batch))(jax.random.key(5), learners)
    # agents 0 and 1 (ensemble group 0) ask for D^(0), D^(1), D^(2) in turn; agent 2 for every transition
    assert asked == [(0, 0), (0, 1), (0, 2)] * 2 + [None]
    for k in range(3):
        for slot in range(2):
            assert _moved(
                take(jax.tree.map(lambda x, k=k: x[:, k], new[0].actor), slot),
                take(jax.tree.map(lambda x, k=k: x[:, k], learners[0].actor), slot),
            )
    assert _moved(new[0].critic, learners[0].critic) and _moved(new[1].actor, learners[1].actor)
    assert set(metrics) == {"critic_loss", "actor_loss", "q"} and metrics["q"].shape == (3,)
    assert all(np.isfinite(np.asarray(v)).all() for v in metrics.values())
    assert learner.item_spec(jnp.float32)["policy_index"][0].dtype == jnp.int32
    assert "policy_index" not in MADDPG((AgentSpec(0, 0, 3, (5,), "maddpg"),), MADDPGConfig()).item_spec(jnp.float32)


def test_config_checks_of_ensembles():
    with pytest.raises(ValueError, match="good_ensemble=0 must be an integer"):
        compose(["good_ensemble=0"])
    with pytest.raises(ValueError, match="adversary_ensemble=2 but simple_spread has no adversary team"):
        compose(["scenario=simple_spread", "adversary_ensemble=2"])
    with pytest.raises(ValueError, match="infer_policies=true is not supported with policy ensembles"):
        compose(["good_ensemble=2", "algo.infer_policies=true"])
    with pytest.raises(ValueError, match="reward_norm='buffer' is not supported"):
        compose(["scenario=simple_tag", "adversary_ensemble=2", "algo.reward_norm=buffer"])
    cfg = compose(["scenario=simple_tag", "adversary_ensemble=2"])
    assert cfg.adversary_ensemble == 2 and cfg.good_ensemble == 1


def test_replay_streams_and_a_team_shares_its_draw_across_groups():
    cfg = compose(["scenario=simple_world_comm", "adversary_ensemble=3", "num_envs=4"])
    tr = make_train(cfg)
    assert tr.learner.replay.streams == (None, ("adversary", 0), ("adversary", 1), ("adversary", 2))
    assert make_train(compose(["scenario=simple_world_comm"])).learner.replay.streams == ()
    both = make_train(compose(["scenario=simple_tag", "adversary_ensemble=2", "good_ensemble=2"]))
    assert both.learner.replay.streams == (("good", 0), ("good", 1), ("adversary", 0), ("adversary", 1))
    assert tr.learner.on_reset(jax.random.key(0), None, 4)[0].shape == (4,)  # the hook the trainer calls per reset
    index = tr.learner.replay.draw_policy_index(jax.random.key(0), 400)
    teams = [g.team for g in tr.env.groups]
    adv = [np.asarray(i) for i, t in zip(index, teams) if t == "adversary"]
    assert len(adv) == 2 and all(np.array_equal(adv[0], a) for a in adv)  # leader and adversaries share it
    assert sorted(np.unique(adv[0])) == [0, 1, 2] and abs(np.mean(adv[0] == 0) - 1 / 3) < 0.08
    assert all(not np.asarray(i).any() for i, t in zip(index, teams) if t == "good")


def test_a_short_ensemble_run_routes_each_episode_to_its_replay_and_evaluates(tmp_path):
    cfg = compose(
        [
            "scenario=simple_push",
            "algo=maddpg",
            "adversary_ensemble=3",
            "episodes=40",
            "log_every=20",
            "warmup=200",
            "batch_size=32",
            "buffer_size=2000",
            "update_every=50",
            "num_envs=4",
            "num_seeds=2",
            "scenario.hidden=[16,16]",
            "progress=false",
            "tensorboard=false",
            f"run_dir={tmp_path / 'run'}",
        ]
    )
    run = train(cfg)
    config, tr, runner, meta = evaluate.load_run(run, buffer=True)
    assert evaluate.load_run(run)[2].learners.replay is None  # a policy's load skips the replay
    adv_group = next(g for g, grp in enumerate(tr.env.groups) if grp.team == "adversary")
    whole, *subs = runner.learners.replay
    total = 40 * 25
    assert np.asarray(whole.size).tolist() == [total, total]
    assert (sum(np.asarray(b.size) for b in subs) == total).all()  # D^(0..2) partition every transition
    for k, b in enumerate(subs):
        for s in range(2):
            n = int(b.size[s])
            assert n > 0 and (np.asarray(b.data["policy_index"][adv_group][s, :n]) == k).all()
    # the whole stream in order: step-major over 4 envs; an episode keeps its sub-policy, episodes vary
    idx = np.asarray(whole.data["policy_index"][adv_group][:, :total]).reshape(2, 40 // 4, 25, 4)
    assert (idx == idx[:, :, :1, :]).all()
    assert len(np.unique(idx[:, :, 0, :])) == 3 and not np.array_equal(idx[0], idx[1])  # seeds differ
    actor = runner.learners.agents[adv_group].actor
    assert _moved(jax.tree.map(lambda x: x[:, :, 0], actor), jax.tree.map(lambda x: x[:, :, 1], actor))
    result = evaluate.evaluate(run, episodes=16)
    assert result["adversary_ensemble"] == 3 and np.isfinite(result["mean"]["adversary_goal_frames"])
    with pytest.raises(ValueError, match="holds policy ensembles"):
        export.export(run)
    cross = evaluate.cross_play(run, run, episodes=16)
    assert sorted(cross["per_seed"]) == ["0/0", "1/1"] and np.isfinite(cross["mean"]["adversary_goal_frames"])
    for seed in cross["per_seed"].values():  # each sub-policy's own score: the episodes that drew it
        subs = seed["by_sub_policy/adversary"]
        assert "by_sub_policy/good" not in seed and sum(v["episodes"] for v in subs.values()) == 16
        weighted = sum(v["adversary_goal_frames"] * v["episodes"] for v in subs.values()) / 16
        assert weighted == pytest.approx(seed["adversary_goal_frames"], rel=1e-6)
