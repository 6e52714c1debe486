"""The per-team learner switches (issue 30): `algo.good_lr` / `adversary_lr`, `good_tau` / `adversary_tau` and
`good_critic_hidden` / `adversary_critic_hidden`. At null they change nothing; set, each team's Adam steps, Polyak
updates and critic widths are its own; a short run with all six resumes exactly; bad values are one line, exit 2."""

from __future__ import annotations

import copy
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe.train as train_mod
from conftest import RECIPE, TINY_RUN
from jaxmarl_pe.algos import maddpg_update
from jaxmarl_pe.algos.maddpg import MADDPG, AgentSpec, GroupLearner, MADDPGConfig
from jaxmarl_pe.config import compose, from_dict
from test_cli import _fails_cleanly
from test_levers import batch, leaves_equal
from test_train import _final_learners, _leaves_equal

# group 0: one adversary with a MADDPG critic; group 1: one good agent with a DDPG critic (test_levers' batch shapes)
SPECS = (AgentSpec(0, 0, 3, (3,), "maddpg", team="adversary"), AgentSpec(1, 0, 11, (5,), "ddpg", team="good"))
ADV, GOOD = 0, 1
SWITCHES = ("good_lr", "adversary_lr", "good_tau", "adversary_tau", "good_critic_hidden", "adversary_critic_hidden")
# the six set to the values every team shares by default: lr 1e-2, tau 1e-2, 2 x 64
SHARED = dict(
    good_lr=0.01,
    adversary_lr=0.01,
    good_tau=0.01,
    adversary_tau=0.01,
    good_critic_hidden=(64, 64),
    adversary_critic_hidden=(64, 64),
)


def _round(learner, b=None, key=1):
    """(the fresh GroupLearners of key 0, those after one update round on minibatch `b`)."""
    b = batch() if b is None else b
    learners = learner.init_agents(jax.random.key(0))
    after = jax.jit(lambda ln: learner.update_round(jax.random.key(key), ln, lambda k: b)[0])(learners)
    return learners, after


def _max_step(old, new) -> float:
    """The largest |change| of any parameter between two pytrees."""
    return max(float(jnp.max(jnp.abs(b - a))) for a, b in zip(jax.tree.leaves(old), jax.tree.leaves(new)))


# --- null: nothing changes ------------------------------------------------------------------------------
def test_null_switches_are_the_config_without_the_keys():
    composed = compose(["scenario=simple_adversary", RECIPE])
    raw = copy.deepcopy(composed.to_dict())
    assert all(raw["learner"][name] is None for name in SWITCHES)  # maddpg.yaml lists them, null
    for name in SWITCHES:
        del raw["learner"][name]
    assert from_dict(raw) == composed  # a config.json of a run made before the keys existed reads the same
    assert composed.learner == MADDPGConfig()  # the defaults


def test_null_switches_trace_and_compute_the_default_bit_for_bit():
    default, shared = MADDPG(SPECS, MADDPGConfig()), MADDPG(SPECS, MADDPGConfig(**SHARED))
    assert default.taus == (0.01, 0.01) and [c.hidden for c in default.critics] == [(64, 64), (64, 64)]
    b = batch()
    program = lambda ln: jax.make_jaxpr(  # noqa: E731
        lambda key: ln.update_round(key, ln.init_agents(jax.random.key(0)), lambda k: b)
    )(jax.random.key(1))
    assert str(program(default)) == str(program(shared))  # the same traced program
    init_a, round_a = _round(default)
    init_b, round_b = _round(shared)
    assert leaves_equal(init_a, init_b) and leaves_equal(round_a, round_b)
    assert not leaves_equal(round_a, _round(MADDPG(SPECS, MADDPGConfig(good_lr=0.011)))[1])  # able to differ


# --- learning rates ---------------------------------------------------------------------------------------
def test_each_teams_first_adam_step_is_its_own_lr():
    """Adam's first step moves every parameter by lr * g / (|g| + eps): at most lr, and about lr wherever the
    gradient is large against eps, so the largest step of each network is its team's rate."""
    learner = MADDPG(SPECS, MADDPGConfig(good_lr=1e-3, adversary_lr=4e-3))
    before, after = _round(learner)
    for g, lr in ((ADV, 4e-3), (GOOD, 1e-3)):
        np.testing.assert_allclose(_max_step(before[g].critic, after[g].critic), lr, rtol=1e-3)
        np.testing.assert_allclose(_max_step(before[g].actor, after[g].actor), lr, rtol=1e-3)
    # the shared lr (1e-2) is the one a team without its own rate keeps
    before, after = _round(MADDPG(SPECS, MADDPGConfig(adversary_lr=4e-3)))
    np.testing.assert_allclose(_max_step(before[GOOD].critic, after[GOOD].critic), 1e-2, rtol=1e-3)
    np.testing.assert_allclose(_max_step(before[ADV].critic, after[ADV].critic), 4e-3, rtol=1e-3)


def test_a_teams_linear_decay_runs_from_its_own_lr():
    cfg = MADDPGConfig(lr=1e-2, good_lr=2e-3, adversary_lr=5e-3, lr_decay="linear", lr_end_frac=0.1)
    learner = MADDPG(SPECS, cfg, total_rounds=4)
    params = {"w": jnp.zeros(())}
    for g, lr in ((ADV, 5e-3), (GOOD, 2e-3)):
        for tx in (learner.critic_txs[g], learner.actor_txs[g]):
            state, steps = tx.init(params), []
            for _ in range(6):
                upd, state = tx.update({"w": jnp.array(0.3)}, state, params)
                steps.append(-float(upd["w"]))
            np.testing.assert_allclose(steps[0], lr, rtol=1e-3)
            np.testing.assert_allclose(steps[4:], lr * 0.1, rtol=1e-3)  # held at lr * lr_end_frac


# --- Polyak rates -----------------------------------------------------------------------------------------
def test_soft_update_uses_each_groups_tau_by_hand():
    learner = MADDPG(SPECS, MADDPGConfig(good_tau=0.5, adversary_tau=0.25))
    assert learner.taus == (0.25, 0.5)
    one = GroupLearner(
        actor={"w": jnp.array(1.0)},
        critic={"w": jnp.array(3.0)},
        target_actor={"w": jnp.array(0.0)},
        target_critic={"w": jnp.array(1.0)},
        actor_opt=None,
        critic_opt=None,
    )
    adv, good = learner.soft_update(one, ADV), learner.soft_update(one, GOOD)
    assert float(adv.target_actor["w"]) == 0.25 and float(adv.target_critic["w"]) == 1.5  # 0.75 * 1 + 0.25 * 3
    assert float(good.target_actor["w"]) == 0.5 and float(good.target_critic["w"]) == 2.0  # 0.5 * 1 + 0.5 * 3
    assert float(maddpg_update.soft_update(learner, one, GOOD, actor_step=True).target_critic["w"]) == 2.0


@pytest.mark.parametrize("target_update", ["per_agent", "after_round"])
def test_each_teams_targets_move_by_its_tau_in_a_round(target_update):
    learner = MADDPG(SPECS, MADDPGConfig(good_tau=0.5, adversary_tau=0.125, target_update=target_update))
    before, after = _round(learner)
    for g, tau in ((ADV, 0.125), (GOOD, 0.5)):
        for target, online in (("target_actor", "actor"), ("target_critic", "critic")):
            want = jax.tree.map(
                lambda t, p, tau=tau: (1 - tau) * t + tau * p, getattr(before[g], target), getattr(after[g], online)
            )
            for x, y in zip(jax.tree.leaves(getattr(after[g], target)), jax.tree.leaves(want)):
                np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)


def test_policy_fits_learn_at_their_agents_team_rates():
    """infer_policies: the adversary (MADDPG critic) fits the good agent's policy with the adversary's lr and tau;
    its fit of itself is kept as it was."""
    learner = MADDPG(SPECS, MADDPGConfig(infer_policies=True, adversary_lr=4e-3, adversary_tau=0.25, good_lr=1e-3))
    b = batch()
    b["recent"] = {"obs": b["obs"], "act": b["act"]}
    before, after = _round(learner, b)
    fit, old = after[ADV].approx[GOOD], before[ADV].approx[GOOD]
    np.testing.assert_allclose(_max_step(old, fit), 4e-3, rtol=1e-3)
    want = jax.tree.map(lambda t, p: 0.75 * t + 0.25 * p, before[ADV].target_approx[GOOD], fit)
    for x, y in zip(jax.tree.leaves(after[ADV].target_approx[GOOD]), jax.tree.leaves(want)):
        np.testing.assert_allclose(x, y, rtol=1e-6, atol=1e-7)
    assert leaves_equal(after[ADV].approx[ADV], before[ADV].approx[ADV])
    assert after[GOOD].approx is None  # a DDPG critic never sees the others' actions: no fits


# --- critic widths ----------------------------------------------------------------------------------------
def _kernels(tree) -> list[tuple]:
    leaves = jax.tree_util.tree_flatten_with_path(tree)[0]
    return [x.shape for path, x in leaves if getattr(path[-1], "key", None) == "kernel"]


def test_each_teams_critic_has_its_widths_and_the_actors_are_unchanged():
    cfg = MADDPGConfig(good_critic_hidden=(32, 32), adversary_critic_hidden=(16, 8, 4))
    shapes = jax.eval_shape(MADDPG(SPECS, cfg).init_agents, jax.random.key(0))
    # the adversary's MADDPG critic sees 3 + 11 observations and 3 + 5 actions; the good DDPG critic 11 + 5
    adv_critic = [(1, 22, 16), (1, 16, 8), (1, 8, 4), (1, 4, 1)]
    assert _kernels(shapes[ADV].critic) == _kernels(shapes[ADV].target_critic) == adv_critic
    assert (
        _kernels(shapes[GOOD].critic) == _kernels(shapes[GOOD].target_critic) == [(1, 16, 32), (1, 32, 32), (1, 32, 1)]
    )
    assert _kernels(shapes[ADV].critic_opt) == adv_critic * 2  # Adam's two moments
    assert _kernels(shapes[ADV].actor) == [(1, 3, 64), (1, 64, 64), (1, 64, 3)]
    assert _kernels(shapes[GOOD].actor) == [(1, 11, 64), (1, 64, 64), (1, 64, 5)]
    wide = MADDPG(SPECS, cfg).init_agents(jax.random.key(0))
    default = MADDPG(SPECS, MADDPGConfig()).init_agents(jax.random.key(0))
    for g in (ADV, GOOD):  # the actors' parameters are the default's, bit for bit
        assert leaves_equal(wide[g].actor, default[g].actor) and leaves_equal(
            wide[g].target_actor, default[g].target_actor
        )
    twins = jax.eval_shape(
        MADDPG(SPECS, MADDPGConfig(num_critics=2, good_critic_hidden=(32,))).init_agents, jax.random.key(0)
    )
    assert _kernels(twins[GOOD].critic) == [(1, 16, 32), (1, 32, 1)] * 2  # each of the twin heads


def test_popart_rescales_the_last_layer_of_a_deeper_critic():
    """critic_norm=popart with a 3-layer adversary critic (the actors have 2): the rescale finds its output layer
    Dense_3, so the target critic's Q is unchanged by the moments' move (targets otherwise untouched here)."""
    cfg = MADDPGConfig(critic_norm="popart", adversary_critic_hidden=(16, 8, 4), target_update="after_round")
    learner, b = MADDPG(SPECS, cfg), batch()
    learners = learner.init_agents(jax.random.key(0))
    new, _ = jax.jit(lambda ln: learner.update_agent(jax.random.key(2), SPECS[ADV], ln, b))(learners)
    me = jax.tree.map(lambda x: x[0], learners[ADV])
    assert not np.allclose(new.popart, me.popart)  # the moments moved
    q = lambda critic, moments: learner.q_values(SPECS[ADV], critic, b["obs"], b["act"], moments)  # noqa: E731
    np.testing.assert_allclose(q(new.target_critic, new.popart), q(me.target_critic, me.popart), rtol=1e-5, atol=1e-5)
    assert not leaves_equal(new.target_critic["params"]["Dense_3"], me.target_critic["params"]["Dense_3"])
    assert leaves_equal(new.target_critic["params"]["Dense_2"], me.target_critic["params"]["Dense_2"])


# --- a short run and its resume -----------------------------------------------------------------------------
ALL_SIX = [
    "scenario=simple_adversary",
    "algo.good_lr=0.002",
    "algo.adversary_lr=0.005",
    "algo.good_tau=0.02",
    "algo.adversary_tau=0.05",
    "algo.good_critic_hidden=32",
    "algo.adversary_critic_hidden=[48,24]",
]


def test_a_short_run_with_all_six_resumes_bit_for_bit(tmp_path):
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    common = TINY_RUN + [RECIPE] + ALL_SIX + ["num_seeds=1", "checkpoint_every=20", "render=false", "eval_episodes=0"]
    assert train_mod.main(common + ["episodes=80", f"run_dir={straight}"]) == 0
    assert train_mod.main(common + ["episodes=40", f"run_dir={stopped}"]) == 0
    assert train_mod.main([f"resume={stopped}", "episodes=80"]) == 0
    saved = from_dict(json.loads((stopped / "config.json").read_text())).learner  # config.json round trip
    assert saved.good_critic_hidden == (32, 32) and saved.adversary_critic_hidden == (48, 24)
    assert (saved.good_lr, saved.adversary_lr, saved.good_tau, saved.adversary_tau) == (0.002, 0.005, 0.02, 0.05)
    step_a, a, _ = _final_learners(straight)
    step_b, b, meta = _final_learners(stopped)
    assert step_a == step_b and meta["episode"] == 80
    assert _leaves_equal(a, b)  # parameters, targets, optimizer states, buffer, keys, counters
    kernel = jax.tree.leaves(a.learners.agents[1].critic)[1]  # the good agents' first critic kernel [S, n, in, 32]
    assert kernel.shape[-1] == 32


# --- bad values --------------------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "override,needle",
    [
        ("algo.good_lr=-0.01", "config algo.good_lr=-0.01 must be null or a number in (0, inf)"),
        ("algo.adversary_lr=0", "config algo.adversary_lr=0 must be null or a number in (0, inf)"),
        ("algo.good_tau=0", "config algo.good_tau=0 must be null or a number in (0, 1]"),
        ("algo.adversary_tau=1.5", "config algo.adversary_tau=1.5 must be null or a number in (0, 1]"),
        ("algo.good_lr=abc", "config algo.good_lr='abc' must be null or a number in (0, inf)"),
        ("algo.good_critic_hidden=0", "config algo.good_critic_hidden=0: every width must be an integer in [1, inf)"),
        ("algo.adversary_critic_hidden=[64,0]", "adversary_critic_hidden=[64, 0]: every width must be an integer in"),
        ("algo.good_critic_hidden=[]", "good_critic_hidden=[] must be null, a width or a non-empty list of widths"),
    ],
)
def test_bad_team_values_are_one_line_naming_the_valid_ones(override, needle, tmp_path, capsys):
    _fails_cleanly(["scenario=simple_adversary", override, f"run_dir={tmp_path / 'run'}"], capsys, needle)
    assert not (tmp_path / "run").exists()


@pytest.mark.parametrize(
    "override", ["algo.adversary_lr=0.001", "algo.adversary_tau=0.1", "algo.adversary_critic_hidden=32"]
)
def test_a_switch_for_a_team_the_scenario_lacks_is_refused(override, tmp_path, capsys):
    needle = f"{override} but simple_spread has no adversary team; valid: null"  # the value as written
    _fails_cleanly(["scenario=simple_spread", override, f"run_dir={tmp_path / 'run'}"], capsys, needle)
    assert not (tmp_path / "run").exists()
    assert compose(["scenario=simple_spread", "algo.good_lr=0.001"]).learner.good_lr == 0.001  # its good team: fine


def test_the_learner_config_checks_the_switches_itself():
    for kwargs, needle in (
        ({"good_lr": -1.0}, "good_lr=-1.0 must be null or a number in (0, inf)"),
        ({"adversary_tau": 0.0}, "adversary_tau=0.0 must be null or a number in (0, 1]"),
        ({"good_critic_hidden": (64, 0)}, "good_critic_hidden=(64, 0) must be a non-empty tuple"),
        ({"adversary_critic_hidden": 64}, "adversary_critic_hidden=64 must be a non-empty tuple"),
    ):
        with pytest.raises(ValueError) as err:
            MADDPGConfig(**kwargs)
        assert needle in str(err.value), str(err.value)
    assert MADDPGConfig(good_critic_hidden=None, adversary_lr=None).good_critic_hidden is None
