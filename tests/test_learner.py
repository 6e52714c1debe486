"""The learner interface (`jaxmarl_pe.algos.learner`): MADDPG and DDPG behind it compute what they did before."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe
import jaxmarl_pe.train as train_mod
import learner_pin
from jaxmarl_pe.algos import learner as learner_mod
from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.dqn import DQN, DQNConfig
from jaxmarl_pe.algos.replay import Replay, ReplayConfig, ReplayState
from jaxmarl_pe.config import compose


def test_short_run_is_pinned_bit_for_bit():
    """Every leaf of the final learners and of the outputs of `learner_pin`'s run, bit for bit against the file
    made before the interface, on the machines and compiles listed in it (elsewhere XLA's kernels may round
    otherwise, and Adam turns rounding into visible steps, so no tolerance would be honest: the test skips)."""
    listed, golden = learner_pin.load()
    if learner_pin.fingerprint() not in listed:
        pytest.skip(f"pinned on {' / '.join(listed)}; this is {learner_pin.fingerprint()}")
    arrays = learner_pin.run_pin()
    assert sorted(arrays) == sorted(golden)
    differ = [name for name, value in arrays.items() if not learner_pin.same_bits(value, golden[name])]
    assert not differ, f"{len(differ)} arrays differ from the pin, e.g. {differ[:3]}"


# --- the protocol: the trainer composes any learner through it -----------------------------------------
@dataclasses.dataclass(frozen=True)
class CountingConfig:
    """A config class of a test-only family."""

    hidden: tuple = (8,)


class CountingLearner:
    """A test-only learner of init, act, observe and update alone: uniform soft actions, a replay of obs and act
    (`algos.replay`), and an update that only counts its rounds per agent. Its metric is not one of MADDPG's."""

    batch_episodes = 0

    def __init__(self, specs, config, total_rounds=1, replay=ReplayConfig()):
        self.specs, self.config, self.total_rounds = specs, config, total_rounds
        self.groups = tuple(tuple(s for s in specs if s.group == g) for g in range(max(s.group for s in specs) + 1))
        self.replay = Replay(specs, self.item_spec, replay)

    def item_spec(self, float_dtype):
        obs = tuple(jax.ShapeDtypeStruct((len(gs), gs[0].obs_dim), float_dtype) for gs in self.groups)
        act = tuple(jax.ShapeDtypeStruct((len(gs), gs[0].act_dim), float_dtype) for gs in self.groups)
        return {"obs": obs, "act": act}

    def init(self, key):
        agents = {"rounds": jnp.zeros((len(self.specs),), jnp.int32), "key_sum": jax.random.uniform(key)}
        return ReplayState(agents=agents, replay=self.replay.init())

    def act(self, key, state, obs, deterministic=False):
        keys = jax.random.split(key, len(self.groups))
        return tuple(jax.random.uniform(k, o.shape[:-1] + (gs[0].act_dim,)) for k, o, gs in zip(keys, obs, self.groups))

    def observe(self, state, item):
        return state.replace(replay=self.replay.observe(state.replay, item))

    def update(self, key, state, round_index, rounds):
        def one_round(k, agents, sample_batch, i):
            assert sorted(sample_batch(k)) == ["act", "obs"]  # only the fields item_spec asked for
            return dict(agents, rounds=agents["rounds"] + 1), {"rounds_done": jnp.ones((len(self.specs),))}

        zeros = {"rounds_done": jnp.zeros((len(self.specs),))}
        return self.replay.update(key, state, round_index, rounds, one_round, zeros)


def test_the_trainer_runs_any_learner_of_the_protocol(monkeypatch):
    monkeypatch.setitem(
        learner_mod.FAMILIES,
        "counting",
        learner_mod.Family(config=CountingConfig, learner=CountingLearner, algos=("counting",)),
    )
    base = compose(
        [
            "scenario=simple_tag",
            "episodes=40",
            "log_every=20",
            "warmup=100",
            "batch_size=8",
            "buffer_size=1000",
            "update_every=50",
            "num_envs=2",
            "progress=false",
            "tensorboard=false",
        ]
    )
    config = dataclasses.replace(base, good="counting", adversary="counting", learner=CountingConfig())
    tr = train_mod.make_train(config)
    assert isinstance(tr.learner, CountingLearner) and tr.learner.total_rounds == train_mod.total_update_rounds(config)
    assert tr.learner.replay.config == ReplayConfig(buffer_size=1000, batch_size=8)  # the run's sizes
    runner, out = jax.jit(tr.run)(jax.random.key(0))
    rounds = train_mod.total_update_rounds(config)
    assert rounds > 0 and np.asarray(runner.learners.agents["rounds"]).tolist() == [rounds] * 4  # 3 predators, 1 prey
    assert np.asarray(out["loss"]["rounds_done"]).sum(0).tolist() == [rounds] * 4
    replay = runner.learners.replay
    assert sorted(replay.data) == ["act", "obs"] and int(replay.size) == 1000  # 40 episodes x 25 steps, full


def test_a_learner_asking_for_an_unknown_replay_field_is_refused(monkeypatch):
    class Greedy(CountingLearner):
        def item_spec(self, float_dtype):
            return dict(super().item_spec(float_dtype), logp=jax.ShapeDtypeStruct((), float_dtype))

    monkeypatch.setitem(
        learner_mod.FAMILIES, "greedy", learner_mod.Family(config=CountingConfig, learner=Greedy, algos=("greedy",))
    )
    config = dataclasses.replace(
        compose(["scenario=simple"]), good="greedy", adversary="greedy", learner=CountingConfig()
    )
    tr = train_mod.make_train(config)
    with pytest.raises(ValueError, match=r"asks for \['logp'\]"):
        jax.eval_shape(tr.run, jax.random.key(0))


def test_a_replay_learner_observes_into_its_own_replay_and_updates_from_it():
    """DQN's observe stores the fields it names, its rounds draw only what it observed, and update runs exactly
    the rounds it is given (none: its networks stay as they are, bit for bit)."""
    specs = (AgentSpec(group=0, slot=0, obs_dim=3, chunks=(5,), algo="dqn"),)
    learner = DQN(specs, DQNConfig(hidden=(8,)), replay=ReplayConfig(buffer_size=16, batch_size=32))
    state = learner.init(jax.random.key(0))
    for step in range(3):  # 3 env steps of 4 envs; obs[..., 0] names the transition: 10 * step + env
        tag = 10.0 * step + jnp.arange(4.0)
        item = {
            "obs": (jnp.broadcast_to(tag[:, None, None], (4, 1, 3)),),
            "act": (jax.nn.one_hot(jnp.arange(4) % 5, 5)[:, None],),
            "rew": (tag[:, None] / 10,),
            "next_obs": (jnp.zeros((4, 1, 3)),),
            "terminated": jnp.zeros((4,), bool),
            "last": jnp.zeros((4,), bool),
        }
        state = jax.jit(learner.observe)(state, item)
    replay = state.replay
    assert int(replay.size) == 12 and sorted(replay.data) == ["act", "next_obs", "obs", "rew", "terminated"]
    observed = jnp.asarray([10.0 * s + e for s in range(3) for e in range(4)])

    def spy_round(key, agents, sample_batch, round_index):  # the share of minibatch rows that were observed
        rows = sample_batch(key)["obs"][0][:, 0, 0]
        return agents, {"observed": jnp.mean(jnp.isin(rows, observed))[None], "index": round_index[None] * 1.0}

    zeros = {"observed": jnp.zeros((1,)), "index": jnp.zeros((1,))}
    _, seen = jax.jit(lambda k, s: learner.replay.update(k, s, jnp.int32(5), jnp.int32(2), spy_round, zeros))(
        jax.random.key(1), state
    )
    assert float(seen["observed"][0]) == 2.0 and float(seen["index"][0]) == 5 + 6  # rounds 5 and 6, all observed
    update = jax.jit(learner.update)
    stepped, metrics = update(jax.random.key(2), state, jnp.int32(0), jnp.int32(3))
    assert int(stepped.agents.rounds) == 3 and float(metrics["q_loss"][0]) > 0
    assert any(not np.array_equal(a, b) for a, b in zip(jax.tree.leaves(stepped.agents), jax.tree.leaves(state.agents)))
    same, none = update(jax.random.key(2), state, jnp.int32(0), jnp.int32(0))
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(same), jax.tree.leaves(state)))
    assert float(none["q_loss"][0]) == 0.0


def test_families_resolve_per_team_names_and_refuse_bad_or_mixed_ones(monkeypatch):
    assert learner_mod.family_of(["maddpg", "ddpg"]) == "maddpg"
    assert learner_mod.algo_names() == ("maddpg", "ddpg", "dqn", "reinforce", "actor_critic", "trpo", "ippo", "mappo")
    with pytest.raises(ValueError, match="'sarsa' is not one of"):
        learner_mod.family_of(["maddpg", "sarsa"])
    monkeypatch.setitem(
        learner_mod.FAMILIES,
        "counting",
        learner_mod.Family(config=CountingConfig, learner=CountingLearner, algos=("counting",)),
    )
    with pytest.raises(ValueError, match="different families"):
        learner_mod.family_of(["maddpg", "counting"])
    with pytest.raises(ValueError, match="different families"):
        compose(["scenario=simple_tag", "good=counting", "adversary=maddpg"])
    with pytest.raises(TypeError, match="MADDPGConfig"):
        learner_mod.make_learner(
            train_mod.agent_specs(jaxmarl_pe.make("simple"), compose(["scenario=simple"])), CountingConfig()
        )


def test_maddpg_replay_item_follows_its_groups():
    tr = train_mod.make_train(compose(["scenario=simple_world_comm"]))
    spec = tr.learner.item_spec(jnp.float32)
    assert sorted(tr.learner.replay.init().data) == sorted(spec)  # its replay holds these fields
    assert [x.shape for x in spec["obs"]] == [(g.num, g.obs_dim) for g in tr.env.groups]
    assert [x.shape for x in spec["act"]] == [(1, 9), (3, 5), (2, 5)]  # leader: move 5 + say 4; adversaries; good
    assert [x.shape for x in spec["rew"]] == [(1,), (3,), (2,)] and spec["terminated"].shape == ()
    assert sorted(tr.learner.zero_metrics()) == ["actor_loss", "critic_loss", "q"]
