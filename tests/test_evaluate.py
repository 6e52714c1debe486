"""`python -m jaxmarl_pe.evaluate`: paper metrics from a run's checkpoint, per seed and mean."""

from __future__ import annotations

import json
import pathlib
import shutil

import numpy as np
import pytest

from jaxmarl_pe import evaluate
from jaxmarl_pe.cli import ExitStatus


@pytest.fixture(scope="module")
def run_dir(tiny_sl_run, tmp_path_factory):
    """A copy of conftest's tiny speaker-listener run (seeds 3 and 4, 40 episodes), which these tests write into."""
    return pathlib.Path(shutil.copytree(tiny_sl_run, tmp_path_factory.mktemp("eval") / "run"))


def test_summaries_follow_their_definitions():
    # 3 steps x 4 episodes; the listener ends within 0.115 of the goal in 2 of 4 episodes
    dist = np.array([[1.0, 1.0, 1.0, 1.0], [0.5, 0.5, 0.5, 0.5], [0.1, 0.2, 0.05, 0.3]])
    s = evaluate.summarize("simple_speaker_listener", {"dist": dist})
    assert s["target_reach_pct"] == 50.0 and s["avg_dist"] == pytest.approx(0.1625)
    assert s["avg_dist_sq"] == pytest.approx((0.01 + 0.04 + 0.0025 + 0.09) / 4)
    assert s["episode_dist_sq"] == pytest.approx((4 * 1.0 + 4 * 0.25 + 0.1425) / 12)
    assert s["reach_pct@0.05"] == 0.0 and s["reach_pct@0.25"] == 75.0 and s["reach_pct@0.5"] == 100.0
    speed = np.array([[0.0] * 4, [0.0] * 4, [0.2, 0.4, 0.0, 0.2]])
    nearest = np.array([[False] * 4, [False] * 4, [True, True, False, True]])
    s = evaluate.summarize("simple_speaker_listener", {"dist": dist, "speed": speed, "goal_nearest": nearest})
    assert s["final_speed"] == pytest.approx(0.2) and s["goal_nearest_pct"] == 75.0
    touches = np.zeros((25, 2, 3), int)
    touches[3, 0] = [1, 1, 0]
    touches[7, 1] = [0, 0, 1]
    s = evaluate.summarize("simple_tag", {"touches": touches})
    assert s["touches_per_episode"] == 1.5 and s["touches_per_predator"] == 0.5 and s["touch_steps_per_episode"] == 1.0


def test_spread_and_deception_summaries_follow_their_definitions():
    # spread, 2 steps x 2 episodes x 3 agents: episode 0 has agents 0 and 1 colliding at both steps
    coll = np.zeros((2, 2, 3), int)
    coll[:, 0, 0] = coll[:, 0, 1] = 1
    min_dist = np.array([[[0.1, 0.2, 0.3], [1.0, 1.0, 1.0]], [[0.0, 0.0, 0.3], [0.5, 0.5, 0.5]]])
    s = evaluate.summarize("simple_spread", {"collisions": coll, "min_dist": min_dist, "occupied": np.zeros((2, 2))})
    assert s["collisions_per_episode"] == 1.0 and s["agent_collisions_per_episode"] == 2.0
    assert s["avg_dist"] == pytest.approx((0.6 + 3.0 + 0.3 + 1.5) / 4)
    assert s["final_avg_dist"] == pytest.approx((0.3 + 1.5) / 2)
    # deception, 2 steps x 4 episodes: only the last step counts
    good = np.array([[0.0] * 4, [0.05, 0.2, 0.25, 0.6]])
    adv = np.array([[0.0] * 4, [0.45, 0.12, 0.9, 0.35]])
    s = evaluate.summarize("simple_adversary", {"good_dist": good, "adversary_dist": adv})
    assert s["good_success_pct"] == 50.0 and s["adversary_success_pct"] == 25.0 and s["delta_pct"] == 25.0
    assert s["good_success_pct@0.1"] == 25.0 and s["adversary_success_pct@0.1"] == 0.0
    assert s["good_success_pct@0.5"] == 75.0 and s["adversary_success_pct@0.5"] == 75.0 and s["delta_pct@0.5"] == 0.0


@pytest.mark.parametrize("actions", ["stochastic", "deterministic", "softmax"])
def test_evaluate_writes_per_seed_and_mean(run_dir, actions, capsys):
    assert evaluate.main([f"run={run_dir}", "episodes=64", f"actions={actions}", f"out=eval_{actions}.json"]) == 0
    printed = json.loads(capsys.readouterr().out)
    saved = json.loads((run_dir / f"eval_{actions}.json").read_text())
    assert saved["actions"] == actions and saved["episodes"] == 64 and saved["checkpoint_episode"] == 40
    assert sorted(saved["per_seed"]) == ["3", "4"]
    for seed in saved["per_seed"].values():
        assert 0.0 <= seed["target_reach_pct"] <= 100.0 and seed["avg_dist"] > 0
    mean = np.mean([s["avg_dist"] for s in saved["per_seed"].values()])
    assert saved["mean"]["avg_dist"] == pytest.approx(mean) == printed["mean"]["avg_dist"]


@pytest.mark.parametrize(
    "args,needle",
    [
        (["episodes=5"], "run=<run directory>"),
        (["run=/nonexistent"], "not a run directory"),
        (["run=RUN", "actions=greedy"], "actions='greedy'"),
        (["run=RUN", "episodes=0"], "episodes=0"),
        (["run=RUN", "episodes=ten"], "episodes='ten' is not an integer"),
        (["run=RUN", "out=../x.json"], "out='../x.json'"),
        (["runs=RUN"], "bad argument"),
    ],
)
def test_evaluate_errors(args, needle, capsys, run_dir):
    assert evaluate.main([a.replace("RUN", str(run_dir)) for a in args]) == ExitStatus.BAD_INPUT == 2
    assert needle in capsys.readouterr().err


def test_bootstrap_interval_brackets_the_mean_and_collapses_for_one_value():
    values = np.array([1.0, 2.0, 3.0, 10.0])
    low, high = evaluate.bootstrap_ci(values)
    assert low < values.mean() < high and values.min() <= low and high <= values.max()
    assert evaluate.bootstrap_ci([0.5]) == (0.5, 0.5)
    assert evaluate.bootstrap_ci(values) == (low, high)  # seeded


def test_plot_seeds_draws_a_panel_per_headline_metric(tmp_path):
    per_seed = {
        str(s): {"target_reach_pct": 10.0 * s, "reach_pct@0.1": 1.0, "raw/dist": 0.5, "reward/speaker_0": -s}
        for s in range(3)
    }
    result = {
        "scenario": "simple_speaker_listener",
        "variant": "paper",
        "good": "maddpg",
        "adversary": "maddpg",
        "episodes": 10,
        "actions": "stochastic",
        "per_seed": per_seed,
    }
    assert evaluate.headline_metrics(per_seed["0"]) == ["target_reach_pct", "reward/speaker_0"]
    path = evaluate.plot_seeds(result, tmp_path / "eval_seeds.png")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["eval_seeds.png"]
    assert path.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_evaluate_writes_the_seed_plot_and_redraws_a_missing_learning_curve(run_dir):
    (run_dir / "learning_curve.png").unlink(missing_ok=True)
    rows = (run_dir / "metrics" / "seed_3.jsonl").read_text()
    assert evaluate.main([f"run={run_dir}", "episodes=64", "out=eval_plot.json"]) == 0
    assert (run_dir / "eval_plot_seeds.png").stat().st_size > 0
    assert (run_dir / "learning_curve.png").stat().st_size > 0
    assert (run_dir / "metrics" / "seed_3.jsonl").read_text() == rows  # the metrics are kept as they were
