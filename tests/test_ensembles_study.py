"""experiments.ensembles: every setting's S and E runs compose into valid training configs, and the paper's
Adv. maps onto the right MPE team (the prey: simple_tag's good agent, ensemble_tag's adversary)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from experiments import ensembles as study
from experiments import ensembles_settings as settings
from experiments import runner


def test_every_setting_composes():
    from jaxmarl_pe.config import compose

    for setting, s in study.SETTINGS.items():
        single, ensemble = compose(study.run_args(setting, "S")), compose(study.run_args(setting, "E"))
        assert single.scenario == ensemble.scenario == s["scenario"]
        assert (single.good_ensemble, single.adversary_ensemble) == (1, 1)
        assert (ensemble.good_ensemble, ensemble.adversary_ensemble) == (s["K"], s["K"])
        assert ensemble.buffer_size * s["K"] >= study.BUFFER > (ensemble.buffer_size - 1) * s["K"]


def test_the_papers_adversary_is_the_prey():
    # cells are keyed (Adv. kind, AG. kind); team_runs returns (run for MPE's good team, run for MPE's adversaries)
    assert settings.team_runs("pp", "E", "S") == ("E", "S")  # simple_tag: the prey is MPE's good agent
    assert settings.team_runs("pp2017", "E", "S") == ("S", "E")  # ensemble_tag: the prey is MPE's adversary
    assert settings.team_runs("ka", "E", "S") == ("S", "E")
    assert study.SETTINGS["pp2017"]["metric"] == "caught_frames_per_episode"


def test_a_finished_setting_is_recorded_and_reported_without_its_run_directories(tmp_path, monkeypatch):
    import shutil

    runs, results = tmp_path / "runs", tmp_path / "results"
    monkeypatch.setattr(study, "RESULTS", results)
    metric = study.SETTINGS["pp"]["metric"]
    for kind in ("S", "E"):
        d = runs / f"pp_{kind}"
        d.mkdir(parents=True)
        (d / "config.json").write_text(json.dumps({"episodes": study.EPISODES, "num_seeds": study.SEEDS}))
        (d / "provenance.json").write_text(json.dumps({"train_wall_s": 60.0, "command": f"train {kind}"}))
        (d / "metrics").mkdir()
        for i in range(study.SEEDS):  # two logged iterations of 1000 episodes at 25 * 3 / 0.5 s per episode
            (d / "metrics" / f"seed_{i}.jsonl").write_text(
                "".join(
                    json.dumps(
                        {
                            "episode": e,
                            "sps": 150.0,
                            "episode/reward/good": -e / 1000,
                            "episode/reward/adversary": e / 1000,
                        }
                    )
                    + "\n"
                    for e in (1000, 2000)
                )
            )
        for adv in ("S", "E"):  # pp: the run named first supplies the prey (the paper's Adv.)
            value = {"SS": 1.0, "SE": 2.0, "ES": 3.0, "EE": 4.0}[kind + adv]
            per_seed = {f"{i}/{i}": {metric: value + i / 10} for i in range(study.SEEDS)}  # the evaluator's keys
            (d / f"cross_vs_pp_{adv}.json").write_text(json.dumps({"per_seed": per_seed}))
    monkeypatch.setattr(study, "EPISODES", 15000)
    with pytest.raises(ValueError, match="was trained for 60000 episodes x 3 seeds, not --episodes 15000"):
        study.write_record(runs, "pp")  # a pilot's report cannot take the full budget's runs for its own
    monkeypatch.setattr(study, "EPISODES", 60000)
    rec = study.write_record(runs, "pp")
    assert rec["logged_train_s"] == {"S": 1000.0, "E": 1000.0}  # 2000 episodes x 25 steps x 3 seeds / 150 per s
    assert rec["curves"]["E"] == {
        "episodes": [1000, 2000],
        "seeds": [0, 1, 2],
        "good": [[-1.0, -2.0]] * 3,
        "adversary": [[1.0, 2.0]] * 3,
    }
    assert study.record_path("pp") == results / "ensembles_runs" / f"pp_{study.EPISODES}x{study.SEEDS}.json"
    shutil.rmtree(runs)  # the report and a rerun need only the record
    assert study.run_setting(runs, "pp") is True  # skipped: recorded
    assert not runs.exists() and study.load_record("pp") == rec
    cells = settings._cells(rec)
    assert cells[("E", "S")] == [3.0, 3.1, 3.2]  # E prey (good run E) v S predators (adversary run S)
    mem = {"streams": 1, "capacity": 1, "bytes_per_seed": 1}  # the replay sizes are not what this test checks
    monkeypatch.setattr(
        study, "replay_memory", lambda setting: {"S": mem, "E": mem, "E, 1e6 per sub-policy": mem, "K": 2}
    )
    assert study.report("cmd") == 0
    out = json.loads((results / "ensembles.json").read_text())
    assert list(out["settings"]) == ["pp"]
    assert out["settings"]["pp"]["cells"]["E.Adv v S.AG"]["per_seed"] == [3.0, 3.1, 3.2]
    bars = out["fig3_right"]["pp"]  # Fig. 3 (right): touches are the predators' score (the paper's AG.)
    cells_mean = {k: v["mean"] for k, v in out["settings"]["pp"]["cells"].items()}
    assert bars["ours"] == [cells_mean[f"{a}.Adv v {g}.AG"] for a, g in settings.FIG3_ORDER]
    lo, hi = min(bars["ours"]), max(bars["ours"])
    assert np.allclose(bars["ours_norm"], [(v - lo) / (hi - lo) for v in bars["ours"]])
    assert np.allclose(bars["paper_norm"], [0.076 / 0.086, 0.0, 1.0, 0.045 / 0.086])  # 0.201, 0.125, 0.211, 0.17
    assert (results / "ensembles.png").exists()
    md = (results / "ensembles.md").read_text()
    assert "not finished yet" in md and "Logged training time: S 17 min, E 17 min" in md  # the logged time, not 1 min
    assert (results / "ensembles_curves.png").exists()
    monkeypatch.setattr(study, "EPISODES", 15000)
    assert study.report_stem() == "ensembles_15000x3" and study.load_record("pp") is None


def test_a_process_that_trained_one_run_leaves_the_cross_play_to_the_other(tmp_path, monkeypatch, capsys):
    runs = tmp_path / "runs"
    monkeypatch.setattr(study, "RESULTS", tmp_path / "results")
    d = runs / "pp_S"
    d.mkdir(parents=True)
    (d / "provenance.json").write_text("{}")  # trained: train_and_evaluate starts nothing
    assert study.run_setting(runs, "pp", ("S",)) is True  # not a lack of disk
    assert "cross-play waits for ['pp_E']" in capsys.readouterr().out
    assert study.load_record("pp") is None and not (d / ".lock").exists()


def test_when_both_runs_finish_at_once_one_process_plays_the_cross_play(tmp_path, monkeypatch, capsys):
    import fcntl

    runs = tmp_path / "runs"
    monkeypatch.setattr(study, "RESULTS", tmp_path / "results")
    for kind in ("S", "E"):
        (runs / f"pp_{kind}").mkdir(parents=True)
        (runs / f"pp_{kind}" / "provenance.json").write_text("{}")  # both trained
    played = []
    monkeypatch.setattr(study.subprocess, "run", lambda *a, **k: played.append(a))
    monkeypatch.setattr(study, "write_record", lambda runs, setting: played.append("record"))
    monkeypatch.setattr(study, "drop_replay", lambda d: played.append(f"drop {d.name}"))
    with open(runs / "pp.crossplay.lock", "w") as other:  # the other process holds the cross-play
        fcntl.flock(other, fcntl.LOCK_EX | fcntl.LOCK_NB)
        assert study.run_setting(runs, "pp", ("E",)) is True
    assert "cross-play is being played by another process" in capsys.readouterr().out and played == []
    assert study.run_setting(runs, "pp", ("E",)) is True  # the lock is free: this process plays all four pairings
    # four pairings, then the record, then (the record keeping the configs as trained) both replays are dropped
    assert len(played) == 7 and played[4:] == ["record", "drop pp_S", "drop pp_E"]


def test_a_run_the_disk_may_not_hold_is_not_started_nor_the_settings_runs_after_it(tmp_path, monkeypatch, capsys):
    """pp's S run keeps 1.48 GiB of replay over its 3 seeds, so at a save's peak it may need 3 x 1.48 + the 2 GiB
    margin of disk; its E run, whose two ensemble teams store every transition once each, twice that replay."""
    import collections

    runs = tmp_path / "runs"
    monkeypatch.setattr(study, "RESULTS", tmp_path / "results")
    assert 1.47 < study.replay_gib("pp", "S") < 1.49 and 2.99 < study.replay_gib("pp", "E") < 3.01
    trained = []
    monkeypatch.setattr(
        study,
        "train_and_evaluate",  # as the real one, it trains only what has no provenance
        lambda d, *a, **k: None if (d / "provenance.json").exists() else trained.append(d.name),
    )
    usage = collections.namedtuple("usage", "total used free")
    monkeypatch.setattr(runner.shutil, "disk_usage", lambda path: usage(0, 0, 4 * 2**30))
    assert study.run_setting(runs, "pp") is False and trained == []
    out = capsys.readouterr().out
    assert out.count("\n") == 1 and "[pp_S] not started: its checkpoints may need 6.4 GiB of disk and 4.0 GiB" in out
    (runs / "pp_S").mkdir()
    (runs / "pp_S" / "provenance.json").write_text("{}")  # trained: it needs no more disk; E does
    assert study.run_setting(runs, "pp") is False and trained == []
    assert "[pp_E] not started" in capsys.readouterr().out
    assert study.run_setting(runs, "pp", ("E",)) is False  # 11.0 GiB may be needed, 4 are free
    monkeypatch.setattr(runner.shutil, "disk_usage", lambda path: usage(0, 0, 12 * 2**30))
    study.run_setting(runs, "pp")  # E fits now (trained here by the stub; the cross-play waits for its provenance)
    assert trained == ["pp_E"]


def test_sub_policies_are_scored_apart_against_the_single_opponent():
    """pp2017: the paper's Adv. is MPE's adversary (the prey), fewer caught frames are better for it. A seed
    whose best prey sub-policy is caught less than the single prey counts, though the mixture is caught more."""
    metric = "caught_frames_per_episode"

    def seed(value, team=None, subs=()):
        out = {metric: value}
        if team:
            out[f"by_sub_policy/{team}"] = {str(k): {metric: v, "episodes": 500} for k, v in enumerate(subs)}
        return out

    rec = {
        "setting": "pp2017",
        "cross_play": {
            "S_v_S": {"per_seed": {"0/0": seed(5.0), "1/1": seed(5.0)}},
            "S_v_E": {
                "per_seed": {"0/0": seed(5.5, "adversary", (4.0, 7.0)), "1/1": seed(6.0, "adversary", (6.0, 6.0))}
            },
            "E_v_S": {"per_seed": {"0/0": seed(4.0, "good", (3.0, 5.0)), "1/1": seed(4.5, "good", (4.0, 5.0))}},
            "E_v_E": {"per_seed": {"0/0": seed(1.0), "1/1": seed(1.0)}},
        },
    }
    adv, ag = settings.sub_policies(rec)
    assert (adv["role"], adv["team"], ag["role"], ag["team"]) == ("Adv.", "adversary", "AG.", "good")
    assert adv["per_seed"][0] == {"sub_policies": [4.0, 7.0], "ensemble": 5.5, "single": 5.0}
    assert adv["seeds_best_sub_policy_beats_single"] == 1  # seed 0's sub-policy 0: 4.0 < 5.0
    assert ag["seeds_best_sub_policy_beats_single"] == 0  # the predators want more catches: 5.0 is not > 5.0
    del rec["cross_play"]["S_v_E"]["per_seed"]["1/1"]["by_sub_policy/adversary"]
    assert settings.sub_policies(rec) == []  # a cross-play without the split (the pilot's records)


def test_fig3_right_scores_the_papers_agent_and_normalises_ours_and_the_papers_apart():
    # keep-away: the adversary wants frames at the goal higher, so the agent's score is their negation
    cells = {
        f"{a}.Adv v {g}.AG": {"mean": v}
        for (a, g), v in ((("S", "S"), 10.0), (("E", "S"), 6.0), (("S", "E"), 12.0), (("E", "E"), 8.0))
    }
    bars = settings.fig3_scores({"ka": {"cells": cells}})["ka"]
    assert bars["order"] == [["S", "S"], ["E", "S"], ["S", "E"], ["E", "E"]]
    assert bars["ours"] == [10.0, 6.0, 12.0, 8.0] and np.allclose(bars["ours_norm"], [1 / 3, 1.0, 0.0, 2 / 3])
    # the paper's 7.94, 8.35, 7.74, 8.11 (S.Adv v S.AG, E v S, S v E, E v E): max 8.35 scores 0, min 7.74 scores 1
    assert np.allclose(bars["paper_norm"], [0.41 / 0.61, 0.0, 1.0, 0.24 / 0.61])


def test_the_claim_is_tallied_over_every_setting_by_role_with_significance_both_ways():
    def row(role, mean, lo, hi):
        return {"role": role, "advantage_mean": mean, "advantage_ci95": [lo, hi]}

    rows = {
        "a": [
            row("Adv.", 0.6, 0.01, 1.7),
            row("Adv.", -0.2, -0.9, 0.6),
            row("AG.", -0.4, -0.5, -0.2),
            row("AG.", 0.5, 0.1, 0.7),
        ],
        "b": [row("Adv.", 0.1, -0.1, 0.3), row("AG.", 0.1, 0.05, 0.2)],
    }
    t = settings.tally(rows)
    assert t["all"] == {"comparisons": 6, "ensemble_sign": 4, "significant_for": 3, "significant_against": 1}
    assert t["Adv."] == {"comparisons": 3, "ensemble_sign": 2, "significant_for": 1, "significant_against": 0}
    assert t["AG."] == {"comparisons": 3, "ensemble_sign": 2, "significant_for": 2, "significant_against": 1}
    assert t["verdict"] == "mixed"  # three significant for the ensemble, one against it
    assert settings.tally({"b": rows["b"]})["verdict"] == "in direction"
    assert settings.tally({"c": [row("AG.", 0.1, 0.05, 0.2)] * 2})["verdict"] == "reproduced"
    assert settings.tally({"d": [row("AG.", 0.1, -0.05, 0.2)]})["verdict"] == "not reproduced"  # none significant


def test_the_report_creates_a_missing_results_directory(tmp_path, monkeypatch):
    results = tmp_path / "not" / "there"
    monkeypatch.setattr(study, "RESULTS", results)
    mem = {"streams": 1, "capacity": 1, "bytes_per_seed": 1}
    monkeypatch.setattr(
        study, "replay_memory", lambda setting: {"S": mem, "E": mem, "E, 1e6 per sub-policy": mem, "K": 2}
    )
    assert study.report("cmd") == 0  # no setting has finished: every one is listed as not finished
    assert "not finished yet" in (results / "ensembles.md").read_text()
