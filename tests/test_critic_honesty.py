"""experiments.critic_honesty: discounted returns by hand, a rollout that runs on past the time limit without a
reset, and the critics' outputs undone per sample."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from experiments import critic_honesty as ch

SQRT = {"value_transform": "sqrt", "gamma": 0.95, "reward_scale": 10.0}


def test_horizon_is_the_first_power_under_the_tolerance():
    assert ch.horizon(0.95) == 135  # 0.95^134 = 1.04e-3, 0.95^135 = 0.98e-3
    assert 0.95**135 < 1e-3 <= 0.95**134


def test_discounted_returns_by_hand():
    # a constant reward r for T = starts + H - 1 steps: every G_t = r (1 - gamma^H) / (1 - gamma), none cut
    g, H = 0.95, 135
    G = ch.discounted_returns(np.full((25 + H - 1, 3), -2.0), g, 25, H)
    assert G.shape == (25, 3)
    np.testing.assert_allclose(G, -2.0 * (1 - g**H) / (1 - g), rtol=1e-12)
    # a short sequence, gamma 0.5, horizon 2: G_t = r_t + 0.5 r_{t+1}
    r = np.array([1.0, 2.0, 4.0, 8.0])
    np.testing.assert_allclose(ch.discounted_returns(r, 0.5, 3, 2), [2.0, 4.0, 8.0])
    # cut at the end (T = horizon = 4): 1 + 1 + 1 + 1, 2 + 2 + 2, 4 + 4, 8
    np.testing.assert_allclose(ch.discounted_returns(r, 0.5, 4, 4), [4.0, 6.0, 8.0, 8.0])
    # along another axis: [2, T] rows, each its own sequence
    two = ch.discounted_returns(np.stack([r, 2 * r]), 0.5, 4, 4, axis=1)
    np.testing.assert_allclose(two, [[4.0, 6.0, 8.0, 8.0], [8.0, 12.0, 16.0, 16.0]])


def test_undo_inverts_h_per_sample_and_jensen_differs():
    # h(-10) = -(sqrt(11) - 1) - 0.01 = -2.326625
    assert ch.undo(np.array(-2.3266248), SQRT) == pytest.approx(-10.0, abs=1e-5)
    assert ch.undo(np.array(-2.3266248), dict(SQRT, value_transform="none")) == pytest.approx(-2.3266248)
    # Jensen: Q in {0, 24}: h = 0 and sqrt(25) - 1 + 0.024 = 4.024; h^-1(mean h) = h^-1(2.012) = 8.03, mean Q = 12
    q_h = np.array([0.0, 4.024])
    assert ch.undo(q_h, SQRT).mean() == pytest.approx(12.0, abs=1e-4)
    assert ch.undo(q_h.mean(), SQRT) == pytest.approx(8.03, abs=0.01)


def test_team_rows_by_hand():
    # 1 seed, 2 agents, T = 25, 2 episodes, twin heads: the critic says h(-20) and h(-40), the reward is -0.1 a step
    T, E, H = 25, 2, 135
    h = lambda x: np.sign(x) * (np.sqrt(np.abs(x) + 1) - 1) + 1e-3 * x  # noqa: E731
    q_h = np.empty((1, 2, T, E, 2))
    q_h[..., 0], q_h[..., 1] = h(-20.0), h(-40.0)
    rew = np.full((1, T + H - 1, E, 2), -0.1)
    rows = ch.team_rows(q_h, rew, [0, 1], SQRT)
    G = 10 * -0.1 * (1 - 0.95**H) / 0.05  # -19.98: the continuing return, reward_scale 10
    assert rows["G"][0] == pytest.approx(G) and rows["q_min"][0] == pytest.approx(-40.0, abs=1e-3)
    assert rows["q_mean_heads"][0] == pytest.approx(-30.0, abs=1e-3)
    assert rows["q_over_G"][0] == pytest.approx(-40.0 / G, rel=1e-4)
    assert rows["step_q"][0] == pytest.approx(-0.2, abs=1e-5) and rows["realised"][0] == pytest.approx(-0.1)
    assert rows["G25_t24"][0] == pytest.approx(-1.0) and rows["G_t24"][0] == pytest.approx(G)
    assert rows["jensen_mean_q"][0] == pytest.approx(-20.0, abs=1e-3)  # head 0, one value: no Jensen gap
    with pytest.raises(ValueError, match="T \\+ H - 1"):
        ch.team_rows(q_h, rew[:, :T], [0, 1], SQRT)
    assert ch.honest(-0.2, -0.1, False) and not ch.honest(-0.12, -0.51, False)  # a factor 2: 2.0 in, 0.24 out
    assert ch.honest(0.3, -0.1, True) and not ch.honest(0.3, -0.1, False)  # the absolute arm only where r crosses 0
    # a small one-signed reward keeps the factor 2 (predators: implied 0.37 per step against a realised 0.12)
    assert not ch.honest(0.37, 0.12, False) and ch.honest(0.37, 0.12, True) and not ch.honest(-0.61, 0.0, True)
    assert ch.honest(0.0, 0.0, False) and not ch.honest(0.1, 0.0, False)


def test_the_rule_follows_the_scenario_and_is_judged_again_from_the_numbers():
    tag = {"scenario": "simple_tag", "variant": "paper", "env": {"num_obstacles": 3}}
    assert ch.crosses_zero(tag) == {"adversary": False, "good": False}
    assert ch.crosses_zero({**tag, "env": {"shaped": True}}) == {"adversary": True, "good": True}
    deception = {"scenario": "simple_adversary", "variant": "mpe2", "env": {"N": 2}}
    assert ch.crosses_zero(deception) == {"adversary": False, "good": True}
    stat = lambda *v: {"per_seed": list(v), "mean": sum(v) / len(v)}  # noqa: E731
    team = {"step_q": stat(0.3, 0.15), "step_G": stat(0.1, 0.1), "realised": stat(0.12, 0.12)}  # Q/G 2.25
    team["honest_vs_G"] = True  # a stale verdict is replaced
    entry = {"config": tag, "teams": {"adversary": team, "good": team}}
    judged = ch.judged({"run": entry})["run"]["teams"]["adversary"]
    assert judged["honest_vs_G"] is False and judged["honest_seeds_vs_G"] == "1/2" and not judged["crosses_zero"]
    assert judged["honest_vs_realised"] is True  # 0.225 / 0.12
    again = ch.judged({"run": {**entry, "config": {**tag, "env": {"shaped": True}}}})["run"]["teams"]["adversary"]
    assert again["honest_vs_G"] is True and again["honest_seeds_vs_G"] == "2/2"


def test_rollout_runs_on_past_the_time_limit_without_a_reset():
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.train import make_train

    tr = make_train(compose(["scenario=simple_spread", "scenario.env.N=2", "progress=false"]))
    learners = jax.jit(tr.init_learners)(jax.random.key(0))  # jitted: one compile, not one per op
    steps, episodes = 40, 3
    obs, act, rew, pos = jax.jit(ch.make_rollout(tr, episodes, steps))(learners, jax.random.key(1))
    assert rew.shape == (steps, episodes, 2) and pos.shape[:2] == (steps, episodes)
    # the same episodes replayed by hand with env.step_env from the same reset: every step, past 25, matches
    _, state = jax.vmap(tr.env.reset_arrays)(jax.random.split(jax.random.split(jax.random.key(1))[0], episodes))
    mine, step_env = [], jax.jit(jax.vmap(tr.env.step_env))  # one step at a time, compiled once
    for t in range(steps):
        _, state, r, _ = step_env(state, tuple(a[t] for a in act))
        mine.append(state.p_pos)
    np.testing.assert_allclose(np.stack(mine), pos, atol=1e-5)
    landmarks = np.asarray(pos[:, :, 2:])  # simple_spread's landmarks never move: a reset would draw new ones
    np.testing.assert_array_equal(landmarks, np.broadcast_to(landmarks[:1], landmarks.shape))
    jump = np.abs(np.diff(np.asarray(pos[:, :, :2]), axis=0)).max()  # agents move a little per step, no re-draw
    assert jump < 0.2
    # the auto-resetting step would have re-drawn the world at step 25: this test can tell the two apart
    _, s25 = jax.vmap(tr.env.reset_arrays)(jax.random.split(jax.random.key(2), episodes))
    s25 = s25.replace(step=jnp.full((episodes,), 24))
    keys = jax.random.split(jax.random.key(3), episodes)
    _, reset, *_ = jax.vmap(tr.env.step_arrays)(keys, s25, tuple(a[0] for a in act))
    assert not np.allclose(reset.p_pos[:, 2:], s25.p_pos[:, 2:])
    # the critics: every agent's heads at the rollout's first steps, [A, B, K]
    flat = (
        tuple(x[:2].reshape((2 * episodes,) + x.shape[2:]) for x in obs),
        tuple(a[:2].reshape((2 * episodes,) + a.shape[2:]) for a in act),
    )
    q = ch.critic_outputs(tr, learners, *flat)
    assert q.shape == (2, 2 * episodes, tr.learner.config.num_critics)
    spec = tr.learner.specs[1]
    params = jax.tree.map(lambda x: x[spec.slot], learners.agents[spec.group].critic)
    np.testing.assert_allclose(q[1], tr.learner.q_values(spec, params, *flat), rtol=1e-6)
