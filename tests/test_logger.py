"""RunLogger: per-seed JSONL, vector splitting, non-finite -> null, TensorBoard events, the PNG, resume, headless."""

from __future__ import annotations

import ast
import json
import logging
import math
import pathlib
import struct

import numpy as np
import pytest

from jaxmarl_pe import logger as logger_mod
from jaxmarl_pe.logger import RunLogger, learning_curves, read_metrics

SEEDS = [3, 11]


def _metrics(episode: int) -> dict[str, np.ndarray]:
    """Distinct, episode-dependent values per seed, so a wrong seed/row mapping cannot pass."""
    rng = np.random.default_rng(episode)
    return {
        "episode/reward/good": rng.normal(size=2),
        "episode/reward/adversary": rng.normal(size=2),
        "episode/reward/agent": rng.normal(size=(2, 3)),  # per-agent vector -> agent/0..2
        "train/critic_loss/good": rng.uniform(size=2).astype(np.float32),
        "perf/updates": np.array([episode * 4, episode * 4 + 1], dtype=np.int32),
    }


def _run(tmp_path, episodes=(10, 20, 30), **kwargs) -> dict[int, dict]:
    """Log `episodes` into a fresh run; returns {episode: metrics logged}."""
    logged = {}
    kwargs.setdefault("progress", False)
    with RunLogger(tmp_path, num_seeds=2, seeds=SEEDS, total_episodes=30, **kwargs) as run:
        for e in episodes:
            logged[e] = _metrics(e)
            run.log(e, logged[e], sps=100.0 * e)
    return logged


def _read_events(path: pathlib.Path) -> list:
    """Parse a TFRecord event file: [u64 length][u32 crc][data][u32 crc] repeated."""
    from tensorboardX.proto.event_pb2 import Event

    data = path.read_bytes()
    events, pos = [], 0
    while pos < len(data):
        (length,) = struct.unpack("<Q", data[pos : pos + 8])
        events.append(Event.FromString(data[pos + 12 : pos + 12 + length]))
        pos += 12 + length + 4
    return events


def _scalars(tb_dir: pathlib.Path) -> dict[str, dict[int, float]]:
    out: dict[str, dict[int, float]] = {}
    for path in sorted(tb_dir.glob("events.out.tfevents.*")):
        for event in _read_events(path):
            for value in event.summary.value:
                out.setdefault(value.tag, {})[event.step] = value.simple_value
    return out


def test_jsonl_rows_per_seed_and_vector_split(tmp_path):
    logged = _run(tmp_path, tensorboard=False)
    assert sorted(p.name for p in (tmp_path / "metrics").iterdir()) == ["seed_11.jsonl", "seed_3.jsonl"]
    metrics = read_metrics(tmp_path)
    assert list(metrics) == SEEDS
    for s, seed in enumerate(SEEDS):
        rows = metrics[seed]
        assert [row["episode"] for row in rows] == list(logged)
        for row in rows:
            m = logged[row["episode"]]
            assert row["sps"] == 100.0 * row["episode"]
            assert row["episode/reward/good"] == m["episode/reward/good"][s]
            assert row["episode/reward/adversary"] == m["episode/reward/adversary"][s]
            assert row["train/critic_loss/good"] == float(m["train/critic_loss/good"][s])
            assert row["perf/updates"] == int(m["perf/updates"][s]) and isinstance(row["perf/updates"], int)
            assert "episode/reward/agent" not in row
            assert [row[f"episode/reward/agent/{j}"] for j in range(3)] == m["episode/reward/agent"][s].tolist()
    # One JSON object per line, nothing else.
    lines = (tmp_path / "metrics" / "seed_3.jsonl").read_text().splitlines()
    assert len(lines) == 3 and all(isinstance(json.loads(line), dict) for line in lines)


def test_nonfinite_written_as_null_and_reported_once(tmp_path, caplog):
    def reject(token):
        raise AssertionError(f"non-strict JSON token {token}")

    caplog.set_level(logging.WARNING, logger="jaxmarl_pe.logger")
    with RunLogger(tmp_path, num_seeds=2, seeds=SEEDS, total_episodes=5, tensorboard=True, progress=False) as run:
        run.log(
            1,
            {"train/actor_loss/good": np.array([np.nan, 1.5]), "x": np.array([[np.inf, 2.0], [-np.inf, 3.0]])},
            sps=float("inf"),
        )
        run.log(2, {"train/actor_loss/good": np.array([0.5, np.nan]), "x": np.ones((2, 2))}, sps=7.0)
        assert run.nonfinite == {"train/actor_loss/good": 2, "x/0": 2, "sps": 2}
    for path in (tmp_path / "metrics").iterdir():
        for line in path.read_text().splitlines():
            json.loads(line, parse_constant=reject)
    rows = read_metrics(tmp_path)
    assert rows[3][0] == {"episode": 1, "sps": None, "train/actor_loss/good": None, "x/0": None, "x/1": 2.0}
    assert rows[11][0] == {"episode": 1, "sps": None, "train/actor_loss/good": 1.5, "x/0": None, "x/1": 3.0}
    assert rows[3][1]["train/actor_loss/good"] == 0.5 and rows[11][1]["train/actor_loss/good"] is None
    first_reports = [r.getMessage() for r in caplog.records if "is non-finite" in r.getMessage()]
    # Once per name, at its first occurrence, even though actor_loss is NaN again at episode 2.
    assert len(first_reports) == 3 and all(m.startswith("episode 1:") for m in first_reports)
    assert any("written as null" in r.getMessage() and "run" in r.getMessage() for r in caplog.records)
    # TensorBoard keeps the raw non-finite value (it plots NaN as a gap), finite ones exactly.
    tb = _scalars(tmp_path / "tb" / "seed_11")
    assert math.isinf(tb["x/0"][1]) and tb["x/1"][1] == 3.0 and tb["sps"][2] == 7.0


def test_tensorboard_event_files_hold_the_scalars(tmp_path):
    logged = _run(tmp_path)
    for s, seed in enumerate(SEEDS):
        tb_dir = tmp_path / "tb" / f"seed_{seed}"
        files = list(tb_dir.glob("events.out.tfevents.*"))
        assert len(files) == 1 and files[0].stat().st_size > 0
        tb = _scalars(tb_dir)
        assert set(tb["episode/reward/good"]) == set(logged)
        for e, m in logged.items():
            assert tb["episode/reward/good"][e] == pytest.approx(m["episode/reward/good"][s], rel=1e-6)
            assert tb["episode/reward/agent/2"][e] == pytest.approx(m["episode/reward/agent"][s, 2], rel=1e-6)
            assert tb["perf/updates"][e] == m["perf/updates"][s]
            assert tb["sps"][e] == 100.0 * e


def test_close_writes_a_valid_png(tmp_path):
    run = RunLogger(tmp_path, num_seeds=2, seeds=SEEDS, total_episodes=30, tensorboard=False, progress=False)
    for e in (10, 20, 30):
        run.log(e, _metrics(e), sps=1.0)
    run.close()
    data = (tmp_path / "learning_curve.png").read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])  # IHDR follows the 8-byte signature and chunk header
    # Five panels (good, adversary, agent/0..2) in a 3-wide grid at 4.5 x 3.2 inches, 100 dpi.
    assert (width, height) == (1350, 640)
    # After close, plot still reads the files back; one panel (train/critic_loss/good) at 4.5 x 3.2 inches.
    other = run.plot(tmp_path / "train.png", key_prefix="train/")
    assert struct.unpack(">II", other.read_bytes()[16:24]) == (450, 320)


def test_learning_curves_mean_and_band_over_misaligned_seeds():
    metrics = {
        0: [
            {"episode": 1, "episode/reward/good": 1.0},
            {"episode": 2, "episode/reward/good": None},
            {"episode": 3, "episode/reward/good": 5.0, "episode/reward/agent_10": 1.0},
        ],
        1: [
            {"episode": 1, "episode/reward/good": 3.0},
            {"episode": 3, "episode/reward/good": -1.0, "episode/reward/agent_2": 0.0},
        ],
        2: [{"episode": 1, "episode/reward/good": 8.0, "train/loss": 9.0}],
    }
    curves = learning_curves(metrics, "episode/reward/")
    assert list(curves) == ["episode/reward/good", "episode/reward/agent_2", "episode/reward/agent_10"]
    good = curves["episode/reward/good"]
    np.testing.assert_array_equal(good["episode"], [1, 2, 3])
    np.testing.assert_array_equal(good["count"], [3, 0, 2])
    np.testing.assert_allclose(good["mean"], [np.mean([1, 3, 8]), np.nan, np.mean([5, -1])])
    np.testing.assert_allclose(good["low"], [1, np.nan, -1])
    np.testing.assert_allclose(good["high"], [8, np.nan, 5])


def test_resume_truncates_without_duplicates(tmp_path):
    first = _run(tmp_path)
    torn = tmp_path / "metrics" / "seed_3.jsonl"
    with open(torn, "a") as f:
        f.write('{"episode": 40, "sps"')  # a crash mid-append
    with pytest.raises(ValueError, match="resume_from_episode"):
        RunLogger(tmp_path, num_seeds=2, seeds=SEEDS, total_episodes=30, tensorboard=False, progress=False)
    with RunLogger(
        tmp_path, num_seeds=2, seeds=SEEDS, total_episodes=30, progress=False, resume_from_episode=20
    ) as run:
        assert [r["episode"] for r in read_metrics(tmp_path)[3]] == [10, 20]
        with pytest.raises(ValueError, match="episode=20"):
            run.log(20, _metrics(20), sps=1.0)
        second = {"episode/reward/good": np.array([-4.0, -5.0])}
        run.log(30, second, sps=1.0)
    assert not list((tmp_path / "metrics").glob("*.tmp*"))  # jaxmarl_pe.atomic's temporary files
    metrics = read_metrics(tmp_path)
    for s, seed in enumerate(SEEDS):
        rows = metrics[seed]
        assert [r["episode"] for r in rows] == [10, 20, 30]
        assert rows[1]["episode/reward/good"] == first[20]["episode/reward/good"][s]
        assert rows[2] == {"episode": 30, "sps": 1.0, "episode/reward/good": second["episode/reward/good"][s]}
    # TensorBoard is told to discard the old run's events from step 21 on.
    events = [e for p in (tmp_path / "tb" / "seed_3").glob("events.out.tfevents.*") for e in _read_events(p)]
    assert any(e.HasField("session_log") and e.step == 21 for e in events)


def test_torn_line_in_the_middle_is_an_error(tmp_path):
    (tmp_path / "metrics").mkdir()
    (tmp_path / "metrics" / "seed_0.jsonl").write_text('{"episode": 1}\n{"epis\n{"episode": 3}\n')
    with pytest.raises(ValueError, match="line 2"):
        read_metrics(tmp_path)
    with pytest.raises(ValueError, match="no metrics"):
        read_metrics(tmp_path / "missing")


def test_headless_and_progress_bar(tmp_path, capsys):
    _run(tmp_path / "quiet", tensorboard=False, progress=False)
    assert capsys.readouterr().err == ""
    assert not (tmp_path / "quiet" / "tb").exists()
    _run(tmp_path / "bar", tensorboard=False, progress=True)
    err = capsys.readouterr().err
    assert "30/30" in err and "good=" in err and "adversary=" in err and "sps=3.00k" in err
    assert "agent" not in err  # per-agent entries stay off the bar


@pytest.mark.parametrize(
    "bad, match",
    [
        ({"episode/reward/good": np.zeros(3)}, r"shape \(3,\)"),
        ({"episode/reward/good": np.zeros((2, 2, 2))}, "shape"),
        ({"sps": np.zeros(2)}, "'sps'"),
        ({"a": np.zeros((2, 2)), "a/1": np.zeros(2)}, "a/1"),
        ({"a": np.array(["x", "y"])}, "dtype"),
    ],
)
def test_bad_metrics_are_rejected(tmp_path, bad, match):
    with RunLogger(tmp_path, num_seeds=2, seeds=SEEDS, total_episodes=5, tensorboard=False, progress=False) as run:
        with pytest.raises(ValueError, match=match):
            run.log(1, bad, sps=1.0)
    assert read_metrics(tmp_path) == {3: [], 11: []}


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"num_seeds": 2, "seeds": [1]}, "seeds"),
        ({"num_seeds": 2, "seeds": [1, 1]}, "seeds"),
        ({"num_seeds": 0, "seeds": []}, "num_seeds"),
        ({"num_seeds": 1, "seeds": [1], "total_episodes": 0}, "total_episodes"),
        ({"num_seeds": 1, "seeds": [1], "resume_from_episode": -1}, "resume_from_episode"),
    ],
)
def test_bad_constructor_arguments(tmp_path, kwargs, match):
    kwargs = {"total_episodes": 5, "tensorboard": False, "progress": False, **kwargs}
    with pytest.raises(ValueError, match=match):
        RunLogger(tmp_path, **kwargs)


def test_heavy_imports_are_lazy_and_no_other_package_module():
    """The logger imports tensorboardX, matplotlib and tqdm lazily, and of the package only jaxmarl_pe.atomic
    (the standard library's writes), never jax or flax."""
    tree = ast.parse(pathlib.Path(logger_mod.__file__).read_text())
    top = {alias.name.split(".")[0] for node in tree.body if isinstance(node, ast.Import) for alias in node.names}
    top |= {node.module.split(".")[0] for node in tree.body if isinstance(node, ast.ImportFrom)}
    assert not top & {"tensorboardX", "matplotlib", "tqdm"}
    anywhere = {
        alias.name.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.Import) for alias in node.names
    }
    anywhere |= {node.module.split(".")[0] for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert not anywhere & {"jax", "flax"}
    names = {a.name for node in ast.walk(tree) if isinstance(node, ast.Import) for a in node.names}
    names |= {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert {name for name in names if name.split(".")[0] == "jaxmarl_pe"} == {"jaxmarl_pe.atomic"}
