"""Issue 30's checklist (experiments/preset_verdict.py): the untrained floor is the networks a run started from, a
run's measurement, and each target's verdict on hand-made records."""

from __future__ import annotations

import json

import pytest

from conftest import TINY_RUN
from experiments import preset_verdict as pv
from experiments import runner
from jaxmarl_pe import evaluate
from jaxmarl_pe.train import main as train_main

PRESET = "tuned_matd3_bound"


def evals(per_seed: dict) -> dict:
    return {"stochastic": {"per_seed": {str(k): v for k, v in per_seed.items()}}}


def write(results, folder, name, rec):
    path = results / folder / f"{name}.json"
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(rec))


def test_the_floor_is_what_a_run_that_never_updated_evaluates_to(tmp_path):
    """A run whose warm-up outlasts it never updates, so its checkpoint holds the networks it started from: its
    evaluation equals the floor, seed for seed."""
    run = tmp_path / "idle"
    assert train_main(TINY_RUN + ["warmup=1000000", "num_seeds=2", "seed=7", f"run_dir={run}"]) == 0
    ev = evaluate.evaluate(run, episodes=50, seed=99)
    fl = pv.floor(run, 50, 99)["stochastic"]["per_seed"]
    assert sorted(fl) == ["7", "8"] == sorted(ev["per_seed"])
    for s in fl:
        assert fl[s] == pytest.approx(ev["per_seed"][s], rel=1e-6)
    assert fl["7"] != fl["8"]  # each seed its own networks and episodes


def test_a_measurement_holds_the_floor_the_end_drift_and_the_monte_carlo_check(tiny_sl_run):
    rec = pv.measure("t", tiny_sl_run, honesty_episodes=2)
    assert sorted(rec["floor"]["stochastic"]["per_seed"]) == ["3", "4"]
    first = rec["floor"]["stochastic"]["per_seed"]["3"]
    assert "target_reach_pct" in first and any(k.startswith("reward/") for k in first)
    assert set(rec["drift"]) == set(rec["monte_carlo"]["teams"]) == {"good"}
    assert rec["drift"]["good"]["episode"] == 40 and isinstance(rec["drift"]["good"]["honest"], bool)
    mc = rec["monte_carlo"]["teams"]["good"]
    assert mc["q_over_G"]["mean"] == pytest.approx(mc["step_q"]["mean"] / mc["step_G"]["mean"], rel=0.5)
    assert mc["honest_seeds"].endswith("/2") and rec["monte_carlo"]["episodes"] == 2


def test_the_cooperative_rule_takes_the_faithful_mean_inside_or_on_the_worse_side():
    cell = {"mean": 0.70, "ci95": [0.69, 0.73]}  # avg_dist: lower is better
    assert pv.cooperative_holds(cell, {"mean": 0.71}, -1)  # inside
    assert pv.cooperative_holds(cell, {"mean": 0.80}, -1)  # the faithful row is worse
    assert not pv.cooperative_holds(cell, {"mean": 0.665}, -1)  # better than the whole interval
    assert not pv.cooperative_holds({"mean": 50.0, "ci95": [40.0, 60.0]}, {"mean": 61.0}, 1)


def test_the_orderings_target_is_decided_early_either_way():
    def order(ok2, dec2, ok3, dec3):
        return {
            "2": {"reproduced": ok2, "decided": dec2, "all": 13},
            "3": {"reproduced": ok3, "decided": dec3, "all": 3},
        }

    assert pv.orderings_hold(order(13, 13, 2, 2)) is True  # 15 of 16, 2 from Table 3: the third cannot undo it
    assert pv.orderings_hold(order(11, 13, 0, 0)) is False  # two failed: at most 14
    assert pv.orderings_hold(order(12, 12, 1, 3)) is False  # Table 3 ends at 1
    assert pv.orderings_hold(order(12, 12, 2, 2)) is None  # 14 so far, 2 open


def test_the_report_names_the_collapsed_seed_the_short_cell_and_the_dishonest_critic(tmp_path):
    results = tmp_path / "results"
    name, coop = "t4_n2_ddpg_ddpg+" + PRESET, "t2_n3_maddpg+" + PRESET
    trained = {
        0: {"good_success_pct": 1.0, "adversary_success_pct": 0.5},
        1: {"good_success_pct": 90.0, "adversary_success_pct": 20.0},
    }
    deception = {"scenario": "simple_adversary", "variant": "paper", "env": {"N": 2}}  # good crosses 0, adversary not
    write(results, "appendix_runs", name, {"evals": evals(trained), "config": deception})
    faithful = {
        0: {"good_success_pct": 30.0, "adversary_success_pct": 10.0},
        1: {"good_success_pct": 30.0, "adversary_success_pct": 10.0},
    }
    write(results, "appendix_runs", "t4_n2_ddpg_ddpg", {"evals": evals(faithful)})
    floor = {s: {"good_success_pct": 6.0, "adversary_success_pct": 2.0} for s in (0, 1)}
    drift = {  # the stored verdicts are stale on purpose: the report judges the numbers again
        "good": {"realised": 0.3, "implied": -0.1, "honest": False},  # crosses 0: a gap of 0.4, honest
        "adversary": {"realised": -0.6, "implied": -1.5, "honest": True},  # a factor 2.5: not
    }
    mc = {
        "good": {"q_over_G": {"mean": 1.1}, "step_q": {"mean": 0.3}, "step_G": {"mean": 0.25}, "honest": False},
        # a small one-signed reward: a factor 3 is out, though within 0.5 (the old rule's absolute arm)
        "adversary": {"q_over_G": {"mean": 3.0}, "step_q": {"mean": -0.3}, "step_G": {"mean": -0.1}, "honest": True},
    }
    write(results, "preset_verdict_runs", name, {"floor": evals(floor), "drift": drift, "monte_carlo": {"teams": mc}})
    dist = {s: {"avg_dist": v, "collisions_per_episode": 1.0} for s, v in enumerate((0.70, 0.71, 0.72))}
    write(results, "appendix_runs", coop, {"evals": evals(dist)})
    fdist = {s: {"avg_dist": 0.60, "collisions_per_episode": 1.5} for s in range(3)}
    write(results, "appendix_runs", "t2_n3_maddpg", {"evals": evals(fdist)})
    out = pv.report(PRESET, results, "test")
    rows = {r["name"]: r for r in out["runs"]}
    assert rows[name]["collapsed_seeds"] == [0] and rows[name]["lower_than_faithful"] == []  # means 45.5 v 30
    assert rows[coop]["cooperative_holds"] == {"avg_dist": False, "collisions_per_episode": True}
    assert "collapsed_seeds" not in rows[coop]  # finished, not measured: open, not passed
    check = {t.split(".")[0]: (r, h) for t, _, r, h in out["checklist"]}
    assert check["2"][1] is False and f"'{name}': [0]" in check["2"][0]
    assert check["3"][1] is False and f"{coop} avg_dist" in check["3"][0]
    assert check["5"][1] is False
    value_drift, monte_carlo = check["5"][0].split("against the Monte-Carlo return")
    assert f"{name} adversary" in value_drift and f"{name} good" not in value_drift
    assert f"{name} adversary" in monte_carlo and f"{name} good" not in monte_carlo
    assert check["1"][1] is None and check["6"][1] is None  # no Table 1 record; one claim decided at most
    md = (results / f"preset_verdict_{PRESET}.md").read_text()
    assert "| 2. no collapse |" in md and "not finished" in md
    assert "good 1.20; adversary 3.00 NOT" in md  # Q / G: the ratio of the means that the rule judges
    assert json.loads((results / f"preset_verdict_{PRESET}.json").read_text())["preset"] == PRESET


def test_table1_needs_both_rows_and_ddpg_clearly_below(tmp_path):
    results = tmp_path / "results"
    write(
        results,
        "preset_runs",
        "t1+" + PRESET,
        {"evals": evals({s: {"target_reach_pct": v} for s, v in enumerate((91.0, 92.0, 93.0))})},
    )
    assert pv.table1(PRESET, results)["holds"] is None  # no DDPG row yet
    write(
        results, "preset_runs", "t1_ddpg+" + PRESET, {"evals": evals({s: {"target_reach_pct": 3.0} for s in range(3)})}
    )
    t1 = pv.table1(PRESET, results)
    assert t1["holds"] is True and t1["maddpg"]["mean"] == pytest.approx(92.0)
    write(
        results,
        "preset_runs",
        "t1+" + PRESET,
        {"evals": evals({s: {"target_reach_pct": v} for s, v in enumerate((85.0, 88.0, 89.0))})},
    )
    assert pv.table1(PRESET, results)["holds"] is False  # 87.3% over the seeds: under 90


def test_bad_arguments_are_one_line_and_status_2(tmp_path, capsys):
    assert pv.main(["report", "--preset", "accel5", "--results", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "'accel5'" in err[0] and "tuned_matd3_bound" in err[0]
    assert pv.main(["measure", "--honesty-episodes", "0", "--results", str(tmp_path)]) == 2
    assert "--honesty-episodes 0" in capsys.readouterr().err
    assert not any(tmp_path.iterdir())  # nothing written


def test_measure_skips_runs_that_are_not_finished(tmp_path):
    runs, results = tmp_path / "runs", tmp_path / "results"
    (runs / ("t5_ddpg_ddpg+" + PRESET)).mkdir(parents=True)  # no provenance: still training
    assert pv.main(["measure", "--runs", str(runs), "--results", str(results)]) == 0
    assert not (results / "preset_verdict_runs").exists()
    assert runner.read_record(pv.verdict_path(results, "t5_ddpg_ddpg+" + PRESET)) is None


def test_a_competitive_cell_is_lower_beyond_noise_only_when_its_whole_interval_is_worse():
    faithful = {"per_seed": [50.0, 52.0, 48.0, 50.0], "mean": 50.0}
    tight = pv.versus({"per_seed": [40.0, 41.0, 39.0, 40.0], "mean": 40.0}, faithful, 1)
    assert tight["difference"] == pytest.approx(-10.0) and tight["ci95"][1] < 0 and tight["lower_beyond_noise"]
    # one stuck seed drags the mean under the faithful one, but the interval reaches past 0
    noisy = pv.versus({"per_seed": [60.0, 61.0, 59.0, 10.0], "mean": 47.5}, faithful, 1)
    assert noisy["ci95"][0] < 0 < noisy["ci95"][1] and not noisy["lower_beyond_noise"]
    # lower is better (a distance): a larger preset mean is the worse side
    dist = pv.versus({"per_seed": [0.9, 0.91, 0.89], "mean": 0.9}, {"per_seed": [0.7, 0.71, 0.69], "mean": 0.7}, -1)
    assert dist["ci95"][0] > 0 and dist["lower_beyond_noise"]
    assert not pv.versus(faithful, {"per_seed": [40.0, 41.0, 39.0, 40.0], "mean": 40.0}, 1)["lower_beyond_noise"]


def test_the_report_lists_the_gaps_beyond_seed_noise(tmp_path):
    results = tmp_path / "results"
    name = "t5_maddpg_maddpg+" + PRESET
    bob = (99.0, 98.0, 99.5, 98.5)
    write(
        results,
        "appendix_runs",
        name,
        {
            "evals": evals(
                {
                    s: {"bob_success_pct": b, "eve_success_pct": e, "delta_pct": b - e}
                    for s, (b, e) in enumerate(zip(bob, (40, 60, 30, 50)))
                }
            )
        },
    )
    write(
        results,
        "appendix_runs",
        "t5_maddpg_maddpg",
        {"evals": evals({s: {"bob_success_pct": 99.9, "eve_success_pct": 46.0, "delta_pct": 53.9} for s in range(4)})},
    )
    out = pv.report(PRESET, results, "test")
    row = next(r for r in out["runs"] if r["name"] == name)
    assert row["lower_than_faithful"] == ["good", "adversary"]  # Bob 98.75 < 99.9 (seeds 98-99.5), Eve 45 < 46 (30-60)
    assert row["versus_faithful"]["good"]["lower_beyond_noise"]
    assert not row["versus_faithful"]["adversary"]["lower_beyond_noise"]
    check = {t.split(".")[0]: r for t, _, r, _ in out["checklist"]}
    assert f"beyond seed noise (the difference's 95% interval wholly on the worse side of 0): {name} good" in check["4"]
    md = (results / f"preset_verdict_{PRESET}.md").read_text()
    assert f"| `{name}` | good | bob_success_pct | -1.15 [" in md and "| beyond seed noise |" in md
