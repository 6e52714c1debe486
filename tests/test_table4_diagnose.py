"""experiments.table4_diagnose: the last-step measures agree with each other on random policies, and the
curve summary finds the lowest point of a record's curves."""

from __future__ import annotations

import json

import jax
import jax.numpy as jnp
import numpy as np

from experiments import table4_diagnose as diag


def test_last_step_measures_are_consistent(monkeypatch):
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.train import make_train, seed_keys

    monkeypatch.setattr(diag, "EPISODES", 256)
    config = compose(["scenario=simple_adversary", "algo=maddpg", "scenario.env.N=2", "num_seeds=2", "progress=false"])
    tr = make_train(config)
    learners = jax.vmap(tr.init_learners)(seed_keys(config))
    keys = jax.vmap(lambda k: jax.random.fold_in(jax.random.key(0), k))(jnp.arange(2))
    m = jax.device_get(diag.play_fn(tr)(learners, keys))
    assert np.asarray(m["adv_goal"]).shape == (2, 256)
    picks = np.asarray(m["adv_picks_goal"])
    np.testing.assert_array_equal(np.isclose(m["adv_goal"], m["adv_nearest"]), picks)  # nearest is the goal
    assert np.all(m["adv_nearest"] <= m["adv_goal"] + 1e-6) and np.all((m["covered"] >= 0) & (m["covered"] <= 2))
    np.testing.assert_array_equal(m["all_covered"], m["covered"] == 2)
    assert np.all(m["good_goal"] >= np.where(m["covered"] == 0, diag.RADIUS, 0) - 1e-6)  # no landmark covered
    assert 0.2 < picks.mean() < 0.8  # an untrained adversary picks one of the two landmarks about by chance
    rows = diag.summarize(m)
    assert len(rows) == 2 and rows[0]["adv_succ_pct"] <= rows[0]["adv_at_a_landmark_pct"]
    assert np.isclose(rows[1]["adv_picks_goal_pct"], 100 * picks[1].mean())
    assert np.isclose(rows[0]["centroid_succ_pct"], 100 * np.mean(np.asarray(m["goal_centroid"][0]) < diag.RADIUS))


def test_curves_give_each_teams_first_lowest_and_last(tmp_path):
    rec = {
        "curves": {
            "episodes": [1000, 2000, 3000],
            "seeds": [0, 1],
            "episode/good_dist": [[0.8, 0.2, 0.5], [0.6, 0.4, 0.7]],
            "episode/adversary_dist": [[1.0, 0.9, 0.5], [1.2, 0.7, 0.5]],
        }
    }
    (tmp_path / "t4_n2_x.json").write_text(json.dumps(rec))
    (tmp_path / "t5_other.json").write_text("{}")  # not Table 4: not read
    out = diag.curves(tmp_path)
    assert list(out) == ["t4_n2_x"]
    good, adv = out["t4_n2_x"]["good"], out["t4_n2_x"]["adversary"]
    assert np.isclose(good["first"], 0.7) and np.isclose(good["best"], 0.3) and good["best_episode"] == 2000
    assert np.isclose(good["final"], 0.6) and adv["best_episode"] == 3000 and np.isclose(adv["best"], 0.5)
    assert good["final_episode"] == adv["final_episode"] == 3000


def test_the_good_teams_reward_curve_is_the_adversarys_distance_less_the_closest_agents(tmp_path):
    """Per seed the reward is d_adv - d_good: [[0.2, 0.7, 0.0], [0.6, 0.3, -0.2]], mean [0.4, 0.5, -0.1]. Both
    seeds' distances are lowest at 2,000, where they earned 0.7 and 0.3, and both end lower (0.0, -0.2). A second
    record's one seed ends higher (0.3 at its lowest distance, 0.5 at the end)."""
    rec = {
        "curves": {
            "episodes": [1000, 2000, 3000],
            "seeds": [0, 1],
            "episode/good_dist": [[0.8, 0.2, 0.5], [0.6, 0.4, 0.7]],
            "episode/adversary_dist": [[1.0, 0.9, 0.5], [1.2, 0.7, 0.5]],
        }
    }
    (tmp_path / "t4_n2_x.json").write_text(json.dumps(rec))
    (tmp_path / "t4_n2_y.json").write_text(
        json.dumps(
            {
                "curves": {
                    "episodes": [1000, 2000],
                    "seeds": [0],
                    "episode/good_dist": [[0.2, 0.4]],
                    "episode/adversary_dist": [[0.5, 0.9]],
                }
            }
        )
    )
    out = diag.curves(tmp_path)
    r = out["t4_n2_x"]["reward"]
    assert np.isclose(r["first"], 0.4) and np.isclose(r["at_best_dist"], 0.5) and np.isclose(r["best"], 0.5)
    assert r["best_episode"] == 2000
    assert np.isclose(r["final"], -0.1) and (r["seeds_higher_at_end"], r["seeds"]) == (0, 2)
    y = out["t4_n2_y"]["reward"]
    assert np.isclose(y["at_best_dist"], 0.3) and np.isclose(y["final"], 0.5) and y["seeds_higher_at_end"] == 1


def test_a_goalonly_record_is_paid_only_its_closest_agents_distance(tmp_path):
    """adversary_term=false: the reward is -d_good, per seed [[-0.8, -0.2, -0.5], [-0.6, -0.4, -0.7]], mean
    [-0.7, -0.3, -0.6]; the adversary's distance does not enter, and no seed can end above its own best."""
    curves = {
        "episodes": [1000, 2000, 3000],
        "seeds": [0, 1],
        "episode/good_dist": [[0.8, 0.2, 0.5], [0.6, 0.4, 0.7]],
        "episode/adversary_dist": [[1.0, 0.9, 0.5], [1.2, 0.7, 0.5]],
    }
    (tmp_path / "t4_n2_x+goalonly.json").write_text(
        json.dumps({"config": {"env": {"N": 2, "adversary_term": False}}, "curves": curves})
    )
    (tmp_path / "t4_n2_x.json").write_text(json.dumps({"config": {"env": {"N": 2}}, "curves": curves}))
    out = diag.curves(tmp_path)
    r = out["t4_n2_x+goalonly"]["reward"]
    assert np.isclose(r["first"], -0.7) and np.isclose(r["at_best_dist"], -0.3) and np.isclose(r["final"], -0.6)
    assert r["best_episode"] == 2000 and r["seeds_higher_at_end"] is None and r["objective"] == "-min_i d_i"
    faithful = out["t4_n2_x"]["reward"]
    assert np.isclose(faithful["first"], 0.4) and faithful["seeds_higher_at_end"] == 0
    assert faithful["objective"] == "d_adv - min_i d_i"


def test_curves_only_keeps_every_measured_row_and_refuses_names(tmp_path, monkeypatch, capsys):
    monkeypatch.setattr(diag, "RESULTS", tmp_path)
    monkeypatch.setattr(diag, "curves", lambda: {})
    (tmp_path / "table4_diagnosis.json").write_text(json.dumps({"commit": "old", "runs": {}}))
    assert diag.main(["--curves-only", "--names", "t4_n2_x"]) == 2
    assert "--curves-only" in capsys.readouterr().err and not (tmp_path / "table4_diagnosis.md").exists()
    assert diag.main(["--curves-only", "--runs", str(tmp_path / "nothing_here")]) == 0
    assert (tmp_path / "table4_diagnosis.md").exists()


def test_a_new_diagnosis_keeps_the_earlier_runs_whose_directories_are_gone(tmp_path, monkeypatch):
    """Run directories do not outlive the machine: writing the diagnosis of a new run keeps every run the file
    already had (each with the commit it was measured at) and replaces a run diagnosed again."""
    monkeypatch.setattr(diag, "RESULTS", tmp_path)
    monkeypatch.setattr(diag, "curves", lambda: {})
    row = {
        k: 1.0
        for k in (
            "adv_succ_pct",
            "adv_at_a_landmark_pct",
            "adv_picks_goal_pct",
            "adv_goal_dist",
            "adv_nearest_dist",
            "adv_centroid_dist",
            "good_succ_pct",
            "landmarks_covered",
            "all_covered_pct",
            "goal_centroid_dist",
            "centroid_succ_pct",
        )
    }
    entry = {"N": 2, "good": "maddpg", "adversary": "ddpg", "trained": [row], "untrained": [row]}
    (tmp_path / "table4_diagnosis.json").write_text(
        json.dumps({"commit": "old", "runs": {"gone": entry, "again": {**entry, "good": "ddpg"}}})
    )
    diag.write({"again": entry, "new": entry}, "cmd")
    runs = json.loads((tmp_path / "table4_diagnosis.json").read_text())["runs"]
    assert sorted(runs) == ["again", "gone", "new"] and runs["gone"]["measured_at"] == "old"
    assert runs["again"]["good"] == "maddpg" and runs["again"]["measured_at"] != "old"
    md = (tmp_path / "table4_diagnosis.md").read_text()
    assert all(f"`{n}`" in md for n in runs)
