"""The one-preset study's pure pieces, on hand numbers: the collapse test, the critic-honesty test, the commands."""

from __future__ import annotations

from experiments import preset_report as pr
from experiments import preset_study as ps


def evals(per_seed: dict) -> dict:
    return {"stochastic": {"per_seed": {str(k): v for k, v in per_seed.items()}}}


def test_a_seed_collapses_only_when_every_team_is_below_its_floor():
    teams = (("good", "good_success_pct", 1), ("adversary", "adversary_success_pct", 1))
    floor = evals(
        {
            0: {"good_success_pct": 6.0, "adversary_success_pct": 2.0},
            1: {"good_success_pct": 6.0, "adversary_success_pct": 2.0},
        }
    )
    run = evals(
        {
            0: {"good_success_pct": 1.0, "adversary_success_pct": 0.5},  # both below: collapsed
            1: {"good_success_pct": 1.0, "adversary_success_pct": 9.0},
        }
    )  # one team's loss is the other's gain
    assert pr.collapsed(run, floor, teams) == [0]
    # a lower-is-better score (the prey's touches) counts the other way
    prey = (("good", "touches_per_episode", -1),)
    assert pr.collapsed(evals({0: {"touches_per_episode": 3.0}}), evals({0: {"touches_per_episode": 1.0}}), prey) == [0]
    assert pr.collapsed(evals({0: {"touches_per_episode": 0.5}}), evals({0: {"touches_per_episode": 1.0}}), prey) == []


def test_a_critic_is_honest_within_a_factor_2_or_an_absolute_half_where_the_reward_crosses_0():
    def one(realised, implied, crosses=False):
        drift = {"good": {"episodes": [60000], "realised": [realised], "implied": [implied]}}
        return pr.end_drift(drift, {"good": crosses})["good"]

    assert one(-0.6, -1.2)["honest"] and not one(-0.6, -1.3)["honest"]  # a factor 2
    assert not one(0.6, -0.6)["honest"] and not one(0.6, -0.6, True)["honest"]  # the wrong sign; a gap of 1.2
    assert one(0.3, 0.7, True)["honest"] and not one(-0.34, 0.2, True)["honest"]  # crossing 0: a gap of 0.5
    assert not one(0.12, 0.37)["honest"]  # one-signed and small: still a factor 2 (3.1 here)
    np_gap = one(0.333, 0.237)["gap"]
    assert abs(np_gap - (0.237 - 0.333)) < 1e-12


def test_every_run_has_a_command_and_the_floor_trains_nothing():
    assert len(ps.run_names()) == len(ps.CASES) * len(ps.CANDIDATES)
    args = ps.train_args("t4n2_dd+untrained")
    assert "episodes=1000" in args and "warmup=1000000000" in args and "num_seeds=5" in args
    bound = ps.train_args("t1+tuned_twin_bound")
    assert bound[-3:] == ["algo=tuned", "algo.num_critics=2", "algo.target_bound=reward_range"]
    assert "episodes=25000" in bound and "num_seeds=10" in bound


def test_a_case_trains_its_own_seeds_once():
    fresh, base = ps.train_args("t1_s10+tuned_matd3_bound"), ps.train_args("t1+tuned_matd3_bound")
    assert [a for a in fresh if a.startswith("seed=")] == ["seed=10"]
    assert [a for a in base if a.startswith("seed=")] == ["seed=0"]
    assert [a for a in fresh if not a.startswith("seed=")] == [a for a in base if not a.startswith("seed=")]


def test_table1_pools_its_two_seed_sets_and_names_the_stuck_seeds():
    def row(seeds, values):
        return {"cells": {"target_reach_pct": {"seeds": seeds, "per_seed": values}}}

    cases = {
        "t1": {"rows": {"a": row([0, 1], [36.5, 95.0]), "b": row([0, 1], [90.0, 91.0])}},
        "t1_s10": {"rows": {"a": row([10, 11], [93.0, 80.0])}},
    }
    pooled = pr.table1_pooled(cases)
    assert list(pooled) == ["a"]  # b has no second seed set
    assert pooled["a"]["seeds"] == [0, 1, 10, 11] and pooled["a"]["stuck_seeds"] == [0]
    assert abs(pooled["a"]["mean"] - (36.5 + 95 + 93 + 80) / 4) < 1e-9
    assert pr.table1_pooled({"t1": cases["t1"]}) == {}
