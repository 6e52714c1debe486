"""experiments.table3_diagnose: its rollout's predator and prey indexing, on untrained policies."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from experiments import table3_diagnose as diag


def test_touches_are_the_predator_prey_contacts_of_the_positions(monkeypatch):
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.envs.scenarios.simple_tag import ADVERSARY_SIZE, GOOD_SIZE
    from jaxmarl_pe.train import make_train, seed_keys

    monkeypatch.setattr(diag, "EPISODES", 64)
    config = compose(
        ["scenario=simple_tag", "algo=maddpg", "num_seeds=2", "scenario.env.num_obstacles=0", "progress=false"]
    )
    tr = make_train(config)
    learners = jax.vmap(tr.init_learners)(seed_keys(config))
    keys = jax.vmap(lambda k: jax.random.fold_in(jax.random.key(0), k))(jnp.arange(2))
    m = jax.device_get(diag.play_fn(tr, tr)(learners, learners, keys))
    contacts = np.sum(np.asarray(m["dist"]) < ADVERSARY_SIZE + GOOD_SIZE, -1)
    np.testing.assert_array_equal(np.asarray(m["touches"]), contacts)
    assert contacts.sum() > 0  # random policies in an obstacle-free world do touch
    rows = diag.summarize(m)
    assert len(rows) == 2 and np.isclose(sum(rows[0]["touches_by_step"]), rows[0]["touches_per_episode"])
    assert np.isclose(rows[0]["prey_touch_penalty"], -10 * rows[0]["touches_per_episode"])
    np.testing.assert_allclose(rows[0]["nearest_median_at"]["25"], np.median(np.asarray(m["dist"])[0, 24].min(-1)))


def test_runs_meet_when_their_worlds_differ_only_by_listed_defaults_or_reward_switches():
    import dataclasses

    from jaxmarl_pe.config import compose

    new = compose(["scenario=simple_tag", "num_seeds=3", "scenario.env.num_obstacles=3"])  # lists good_accel: 4.0
    old = dataclasses.replace(new, env={k: v for k, v in new.env.items() if k != "good_accel"})  # saved before it
    assert "good_accel" in new.env and diag.world_key(old) == diag.world_key(new)
    shaped = compose(["scenario=simple_tag", "num_seeds=3", "scenario.env.num_obstacles=3", "scenario.env.shaped=true"])
    assert diag.world_key(shaped) == diag.world_key(new)
    fast = compose(["scenario=simple_tag", "num_seeds=3", "scenario.env.num_obstacles=3", "scenario.env.good_accel=5"])
    assert diag.world_key(fast) != diag.world_key(new)


def test_a_bad_out_name_is_one_line_and_status_2(tmp_path, capsys):
    assert diag.main(["--runs", str(tmp_path), "--out", "../elsewhere"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'../elsewhere'" in err[0]
    assert not any(tmp_path.iterdir())
