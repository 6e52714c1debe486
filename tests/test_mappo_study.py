"""experiments/mappo_study.py (issue 33) without training: each cell's command, which cells resume, the curve
helpers of experiments/mappo_report.py against hand numbers, and bad input."""

from __future__ import annotations

import json

import pytest

from experiments import mappo_report as mr
from experiments import mappo_study as ms


def words(cmd: list) -> dict:
    return dict(w.split("=", 1) for w in cmd)


def test_cells_are_every_task_and_algorithm_then_the_network_ablation():
    main = [f"{t}_{a}" for t in ("comm", "spread", "reference") for a in ("mappo", "ippo", "maddpg")]
    ablation = [
        "comm_mappo+openai_mlp",
        "comm_mappo+orthogonal_only",
        "comm_mappo+layer_norm_only",
        "comm_ippo+openai_mlp",
        "comm_maddpg+tuned",
        "reference_mappo+openai_mlp",
        "reference_ippo+openai_mlp",
    ]
    assert list(ms.cells()) == main + ablation
    assert [n for n in ms.cells() if ms.is_ablation(n)] == ablation


def test_a_variant_is_its_cell_with_parts_of_the_network_off():
    from jaxmarl_pe.config import compose

    base = ms.command("comm_mappo", 10, None)
    learner = compose(base).learner
    assert learner.orthogonal and learner.layer_norm and learner.policy_gain == 0.01  # on-policy's network
    for variant, want in (
        ("openai_mlp", (False, False)),
        ("orthogonal_only", (True, False)),
        ("layer_norm_only", (False, True)),
    ):
        cmd = ms.command(f"comm_mappo+{variant}", 10, None)
        assert cmd[: len(base)] == base  # the cell's command, then the variant's overrides
        lc = compose(cmd).learner
        assert (lc.orthogonal, lc.layer_norm) == want
        assert lc == learner.__class__(**{**vars(learner), "orthogonal": want[0], "layer_norm": want[1]})


def test_a_maddpg_variant_names_its_preset_in_place_of_the_studys():
    base, variant = ms.command("comm_maddpg", 10, None), ms.command("comm_maddpg+tuned", 10, None)
    assert base[-1] == f"algo={ms.MADDPG_PRESET}" == "algo=tuned_matd3_bound"
    assert variant == base[:-1] + ["algo=tuned"]  # one algo= only


def test_run_records_each_finished_cell_and_skips_a_recorded_one(monkeypatch, tmp_path):
    ran = []
    monkeypatch.setattr(ms, "run_cell", lambda runs, name, args, eval_episodes: ran.append(name))
    monkeypatch.setattr(ms, "is_done", lambda runs, name: name in ran)  # a cell that ran has its evaluations
    monkeypatch.setattr(mr, "summary", lambda runs, name: {"cell": name})
    results = tmp_path / "results"
    assert ms.main(["run", "--only", "comm_ippo", "--runs", str(tmp_path / "runs"), "--results", str(results)]) == 0
    assert ran == ["comm_ippo"] and json.loads(ms.record_path(results, "comm_ippo").read_text()) == {
        "cell": "comm_ippo"
    }
    assert ms.main(["run", "--only", "comm_ippo,comm_mappo", "--runs", str(tmp_path), "--results", str(results)]) == 0
    assert ran == ["comm_ippo", "comm_mappo"]  # the recorded cell is not trained again


def test_records_keep_what_is_written_and_add_finished_run_directories(monkeypatch, tmp_path):
    from experiments.runner import write_record

    write_record(ms.record_path(tmp_path, "comm_mappo"), {"cell": "old"})  # its run directory is gone
    monkeypatch.setattr(ms, "is_done", lambda runs, name: name in ("comm_mappo", "comm_ippo"))
    monkeypatch.setattr(mr, "summary", lambda runs, name: {"cell": f"from {name}'s run"})
    out = mr.records(tmp_path / "runs", tmp_path)
    assert out == {"comm_mappo": {"cell": "old"}, "comm_ippo": {"cell": "from comm_ippo's run"}}  # never overwritten
    assert ms.record_path(tmp_path, "comm_ippo").exists()


@pytest.mark.parametrize("name", ["comm_mappo", "comm_ippo", "comm_maddpg"])
def test_short_tasks_checkpoint_once_without_the_replay(name):
    w = words(ms.command(name, 10, None))
    budget = ms.TASKS[ms.cells()[name][0]].episodes
    assert w["episodes"] == w["checkpoint_every"] == str(budget)
    assert w["save_buffer"] == "false"


def test_spread_cells_checkpoint_every_tenth_in_whole_batches_and_keep_the_replay():
    for algo in ms.ALGOS:
        w = words(ms.command(f"spread_{algo}", 10, None))
        assert (w["episodes"], w["checkpoint_every"], w["save_buffer"]) == ("800000", "80000", "true")
    capped = words(ms.command("spread_maddpg", 10, None, maddpg_episodes=60_000))
    assert (capped["episodes"], capped["checkpoint_every"]) == ("60000", "6000")  # 48 PPO batches of 125
    assert words(ms.command("spread_mappo", 10, None, maddpg_episodes=60_000))["episodes"] == "800000"
    smoke = words(ms.command("spread_ippo", 2, 1250))
    assert (smoke["episodes"], smoke["checkpoint_every"]) == ("1250", "125")  # at least one batch


def test_reference_cells_checkpoint_every_sixth_in_whole_batches_and_keep_the_replay():
    for algo in ms.ALGOS:
        w = words(ms.command(f"reference_{algo}", 10, None))
        assert (w["episodes"], w["checkpoint_every"], w["save_buffer"]) == ("120000", "20000", "true")
    assert 20000 % ms.PPO_ENVS == 0


@pytest.mark.parametrize(
    "name,resume",
    [("spread_mappo", True), ("spread_maddpg", True), ("reference_maddpg", True), ("comm_ippo", False)],
)
def test_only_the_long_task_resumes(name, resume, monkeypatch, tmp_path):
    seen = {}
    monkeypatch.setattr(ms, "train_and_evaluate", lambda d, args, evals, resume=False: seen.update(resume=resume))
    ms.run_cell(tmp_path, name, ms.command(name, 2, 1250), 10)
    assert seen == {"resume": resume}


def test_final_return_and_time_to_hand_numbers():
    c = {"episodes": [10, 20, 30, 40], "seconds": [1.0, 2.5, 4.0, 6.0], "good": [[-9, -6, -3, -1], [-7, -4, -1, -1]]}
    assert mr.final_return(c) == pytest.approx(-1.0)  # the last row (10% of 4 rounds to 0, at least one)
    assert mr.final_return(c, share=0.5) == pytest.approx((-3 - 1 - 1 - 1) / 4)
    assert mr.time_to(c, -5.0) == {"episode": 20, "seconds": 2.5}  # means -8, -5, -2, -1
    assert mr.time_to(c, 0.0) is None


def test_bad_input_is_one_line_and_status_2(capsys):
    assert ms.main(["list", "--only", "spread_qmix"]) == 2
    assert "spread_qmix" in capsys.readouterr().err
    assert ms.main(["list", "--episodes", "1001"]) == 2
    assert "--episodes 1001" in capsys.readouterr().err


def test_benchmark_wall_time_uses_the_reports_own_episodes(tmp_path):
    assert mr.benchmark_wall_time({}, {}, tmp_path / "absent.json") is None
    cell = {
        "compile_s": 40.0,
        "num_seeds": 10,
        "config": {},
        "warmup_episodes": 0.0,
        "warmup_seconds_per_episode": None,
    }
    bench = {
        "meta": {"git_commit": "abc1234", "date": "2026-12-24"},
        "tasks": {
            "comm": {
                "cells": {
                    "mappo": dict(cell, seconds_per_episode={"median": 0.01}),
                    "maddpg": dict(
                        cell,
                        seconds_per_episode={"median": 0.02},
                        warmup_episodes=1000.0,
                        warmup_seconds_per_episode=0.002,
                    ),
                }
            }
        },
    }
    path = tmp_path / "bench.json"
    path.write_text(__import__("json").dumps(bench))
    common = {
        "comm": {
            "level": -25.0,
            "cells": {
                "comm_mappo": {"episode": 30000, "seconds": 1.0},
                "comm_maddpg": {"episode": 4000, "seconds": 1.0},
                "comm_ippo": None,
            },
        }
    }
    out = mr.benchmark_wall_time(common, {}, path)
    rows = out["combined"]["comm"]["cells"]
    assert (out["commit"], rows["comm_mappo"]["wall_s"]) == ("abc1234", pytest.approx(300.0))  # 30,000 x 10 ms
    assert rows["comm_maddpg"]["wall_s"] == pytest.approx(1000 * 0.002 + 3000 * 0.02)  # warm-up at its own rate
    assert rows["comm_mappo"]["wall_ratio_to_maddpg"] == pytest.approx(300.0 / 62.0)
    assert "comm_ippo" not in rows  # no benchmark of the cell's algorithm


def test_the_ablation_section_gives_each_variant_beside_its_cell():
    def cell(task, reach, command):
        per = {"per_seed": reach, "mean": sum(reach) / len(reach), "ci95": [min(reach), max(reach)]}
        ret = {"per_seed": [-12.0] * len(reach), "mean": -12.0, "ci95": [-12.0, -12.0]}
        return {
            "task": task,
            "stochastic": {"target_reach_pct": per, "return": ret},
            "provenance": {"command": command},
        }

    summaries = {
        "comm_mappo": cell("comm", [97.0, 98.0, 99.0], "python -m jaxmarl_pe.train good=mappo"),
        "comm_mappo+openai_mlp": cell("comm", [30.0, 35.0, 40.0], "python -m jaxmarl_pe.train good=mappo"),
        "comm_mappo+layer_norm_only": cell(
            "comm", [90.0, 91.0, 92.0], "python -m jaxmarl_pe.train good=mappo algo.orthogonal=false"
        ),
        "comm_ippo+openai_mlp": cell("comm", [10.0, 12.0, 14.0], "x"),  # its cell has not run: no row
    }
    text = "\n".join(mr.ablation(summaries))
    assert "| `comm_mappo+openai_mlp` | target_reach_pct | 35.0 [30.0, 40.0] | 98.0 [97.0, 99.0] | -63.0 [" in text
    assert "| `comm_mappo+layer_norm_only` | target_reach_pct |" in text and "comm_ippo+openai_mlp` |" not in text
    assert "their variant selects): `comm_mappo+openai_mlp`." in text  # its command names no variant override
    assert mr.ablation({"comm_mappo": summaries["comm_mappo"]}) == []
