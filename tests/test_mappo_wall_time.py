"""benchmarks/mappo_wall_time.py: its tiny mode end to end in a child process (the JSON's structure, positive and
finite numbers, the combination with a hand-made study), and the combining functions of its report module
(benchmarks/mappo_wall_time_report.py) against hand numbers."""

from __future__ import annotations

import json
import math
import pathlib
import subprocess
import sys

import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # `benchmarks` is a top-level folder of the repo, not an installed package
    sys.path.insert(0, str(REPO))

from benchmarks import mappo_wall_time as mwt  # noqa: E402
from benchmarks import mappo_wall_time_report as mwt_report  # noqa: E402
from test_benchmarks import _bench_env  # noqa: E402  (tests/ is on sys.path: the tiny sections' child environment)


def positive(x) -> bool:
    return isinstance(x, (int, float)) and math.isfinite(x) and x > 0


# A study's results as `mappo_report.report` writes them, by hand: MAPPO reaches the level at episode 250, IPPO never,
# MADDPG at 100 (past its tiny warm-up of 50 episodes).
STUDY = {
    "common_return": {
        "comm": {
            "level": -20.0,
            "cells": {
                "comm_mappo": {"episode": 250, "seconds": 12.0},
                "comm_ippo": None,
                "comm_maddpg": {"episode": 100, "seconds": 3.0},
            },
        }
    },
    "cells": {
        "comm_maddpg": {
            "config": {"num_seeds": 10, "episodes": 80000, "batch_size": 1024},
            "curve": {"episodes": [25, 50, 75, 100], "seconds": [1.0, 1.5, 2.5, 3.5], "good": [[0, 0, 0, 0]]},
        }
    },
}


def test_tiny_run_writes_sane_results(tmp_path):
    study = tmp_path / "study.json"
    study.write_text(json.dumps(STUDY))
    cmd = [sys.executable, "-m", "benchmarks.mappo_wall_time", "--tiny", "--tasks", "comm"]
    res = subprocess.run(
        cmd + ["--study", str(study), "--out", str(tmp_path / "out")],
        cwd=REPO,
        env=_bench_env(),
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    result = json.loads((tmp_path / "out" / "mappo_wall_time_tiny.json").read_text())
    report = (tmp_path / "out" / "mappo_wall_time_tiny.md").read_text()
    assert result["tiny"] and "--tiny" in result["command"] and result["compile_cache"] is False
    assert result["meta"]["cpu_count"] > 0 and result["meta"]["jax"] and result["meta"]["devices"]
    assert result["meta"]["git_commit"] and result["settings"]["seeds"] == 1 and result["settings"]["repeats"] == 1
    task = result["tasks"]["comm"]
    assert list(task["cells"]) == ["mappo", "ippo", "maddpg"] and len(task["repeats"]) == 1
    for algo, c in task["cells"].items():
        sp = c["seconds_per_episode"]
        assert len(sp["per_repeat"]) == 1 and all(positive(sp[k]) for k in ("median", "min", "max")), algo
        assert positive(c["init_s"]) and positive(c["first_iteration_s"]) and positive(c["env_steps_per_s"])
        assert math.isfinite(c["compile_s"]) and c["compile_s"] >= 0 and c["reference"] is not None
        assert positive(c["ratio_to_maddpg"]["median"]) and c["num_seeds"] == 1
        assert "num_seeds=1" in c["args"] and "scenario=simple" in c["args"]
        assert all(positive(w) for w in task["repeats"][0][algo]["walls_s"])
    maddpg = task["cells"]["maddpg"]
    assert maddpg["ratio_to_maddpg"]["median"] == 1.0 and maddpg["warmup_episodes"] == 50
    assert [r["kind"] for r in maddpg["iterations"]] == ["first", "warmup", "steady"]  # warm-up: 1250 transitions
    assert positive(maddpg["warmup_seconds_per_episode"]) and task["cells"]["mappo"]["warmup_episodes"] == 0
    comm = result["combined"]["comm"]
    assert comm["level"] == -20.0 and comm["cells"]["comm_ippo"]["wall_s"] is None
    mappo = comm["cells"]["comm_mappo"]
    assert mappo["wall_s"] == pytest.approx(250 * task["cells"]["mappo"]["seconds_per_episode"]["median"])
    m = comm["cells"]["comm_maddpg"]
    want = 50 * maddpg["warmup_seconds_per_episode"] + 50 * maddpg["seconds_per_episode"]["median"]
    assert m["wall_s"] == pytest.approx(want) and m["wall_ratio_to_maddpg"] == 1.0
    assert mappo["wall_ratio_to_maddpg"] == pytest.approx(mappo["wall_s"] / m["wall_s"])
    assert m["study_seconds_per_episode"] == pytest.approx(0.04)  # the rows past the 50 warm-up episodes
    assert m["study_num_seeds"] == 10 and "batch_size" in m["config_differences"]["differ"]
    assert "## comm: simple_speaker_listener" in report and "### comm: level -20.00" in report
    assert "study ran 10 seeds, benchmark 1" in report


def test_wall_to_level_hand_numbers():
    assert mwt_report.wall_to_level(37_500, 0.02) == pytest.approx(750.0)  # episodes x seconds per episode
    assert mwt_report.wall_to_level(None, 0.02) is None  # never reaches the level
    # 1,024 warm-up episodes at 2 ms, the other 2,976 at 10 ms
    assert mwt_report.wall_to_level(4000, 0.01, 1024, 0.002) == pytest.approx(1024 * 0.002 + 2976 * 0.01)
    assert mwt_report.wall_to_level(4000, 0.01, 1024) == pytest.approx(40.0)  # no warm-up rate: all at the steady one
    assert mwt_report.wall_to_level(500, 0.01, 1024, 0.002) == pytest.approx(1.0)  # reached inside the warm-up


def _bench(seconds: float, warmup_episodes: float = 0.0, warmup_seconds=None) -> dict:
    return {
        "seconds_per_episode": {"median": seconds},
        "warmup_episodes": warmup_episodes,
        "warmup_seconds_per_episode": warmup_seconds,
        "compile_s": 30.0,
        "num_seeds": 10,
        "config": {"num_seeds": 10, "episodes": 12500},
    }


@pytest.mark.parametrize("ippo_reaches", [True, False])
def test_combine_hand_numbers(ippo_reaches):
    study = {
        "common_return": {
            "comm": {
                "level": -25.0,
                "cells": {
                    "comm_mappo": {"episode": 37_500, "seconds": 815.6},
                    "comm_ippo": {"episode": 71_250, "seconds": 435.2} if ippo_reaches else None,
                    "comm_maddpg": {"episode": 4000, "seconds": 50.4},
                },
            },
            "reference": {"level": -29.0, "cells": {"reference_mappo": {"episode": 80_000, "seconds": 746.4}}},
        },
        "cells": {"comm_mappo": {"config": {"num_seeds": 10, "episodes": 80000, "new": 1}}},
    }
    bench = {"comm": {"cells": {"mappo": _bench(0.02), "ippo": _bench(0.006), "maddpg": _bench(0.01, 1024, 0.002)}}}
    out = mwt_report.combine(study, bench)
    assert list(out) == ["comm"]  # reference was not benchmarked
    cells = out["comm"]["cells"]
    maddpg = 1024 * 0.002 + 2976 * 0.01
    assert cells["comm_mappo"]["wall_s"] == pytest.approx(750.0)
    assert cells["comm_maddpg"]["wall_s"] == pytest.approx(maddpg)
    assert cells["comm_mappo"]["wall_ratio_to_maddpg"] == pytest.approx(750.0 / maddpg)
    if ippo_reaches:
        assert cells["comm_ippo"]["wall_s"] == pytest.approx(427.5)
        assert cells["comm_ippo"]["wall_ratio_to_maddpg"] == pytest.approx(427.5 / maddpg)
    else:
        assert cells["comm_ippo"]["episode"] is None and cells["comm_ippo"]["wall_s"] is None
        assert cells["comm_ippo"]["wall_ratio_to_maddpg"] is None and cells["comm_ippo"]["study_seconds"] is None
    assert cells["comm_mappo"]["study_seconds"] == 815.6 and cells["comm_mappo"]["compile_s"] == 30.0
    # episodes (a budget key) aside, only "new" differs: the study's config has it, the benchmark's has it no more
    assert cells["comm_mappo"]["config_differences"] == {"differ": ["new"], "added": []}
    assert cells["comm_ippo"]["config_differences"] is None  # no config of it in the study


def test_study_seconds_per_episode_and_overrides():
    curve = {"episodes": [800, 1600, 2400, 3200], "seconds": [20.0, 28.0, 36.0, 46.0]}
    assert mwt_report.study_seconds_per_episode(curve) == pytest.approx(0.01)  # median of 8/800, 8/800, 10/800
    assert mwt_report.study_seconds_per_episode(curve, 1024) == pytest.approx(0.01125)  # rows from 1,600 on: 8 and 10
    assert mwt_report.study_seconds_per_episode({"episodes": [800], "seconds": [20.0]}) is None
    args = ["seed=0", "scenario=simple_spread", "scenario.hidden=64", "log_every=125"]
    assert mwt.with_overrides(args, ["scenario.hidden=[8,8]", "warmup=100"]) == [
        "seed=0",
        "scenario=simple_spread",
        "scenario.hidden=[8,8]",
        "log_every=125",
        "warmup=100",
    ]


def test_bad_task_is_refused():
    with pytest.raises(SystemExit) as err:
        mwt.main(["--tasks", "comm,nope"])
    assert err.value.code == 2
