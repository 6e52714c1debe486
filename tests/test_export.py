"""`python -m jaxmarl_pe.export`: actors as npz / safetensors that NumPy alone reproduces, and its bad-input errors."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import jax
import numpy as np
import pytest

from jaxmarl_pe import export
from jaxmarl_pe.cli import ExitStatus

SRC = pathlib.Path(__file__).resolve().parents[1] / "src"


def _random_leaf(rng, leaf):
    """A concrete array for one `jax.eval_shape` leaf: random floats, zero integers, keys from zero data."""
    if jax.dtypes.issubdtype(leaf.dtype, jax.dtypes.prng_key):
        return jax.random.wrap_key_data(np.zeros(leaf.shape + (2,), np.uint32))
    if np.issubdtype(leaf.dtype, np.floating):
        return rng.normal(0.0, 0.5, leaf.shape).astype(leaf.dtype)
    return np.zeros(leaf.shape, leaf.dtype)


def write_untrained_run(path: pathlib.Path, overrides: list[str]) -> pathlib.Path:
    """A run directory (config.json + one checkpoint) as `train` writes it, holding random parameters in the
    runner state's exact structure (from `jax.eval_shape`, so nothing is compiled): what `load_run` and every
    reader of runs needs, in seconds."""
    from jaxmarl_pe.atomic import write_json_atomic
    from jaxmarl_pe.checkpoint import Checkpointer
    from jaxmarl_pe.cli import config_from_argv
    from jaxmarl_pe.train import checkpoint_state, make_train, seed_keys

    config = config_from_argv(
        overrides + ["save_buffer=false", "buffer_size=64", "progress=false", "tensorboard=false", f"run_dir={path}"]
    )
    tr = make_train(config)
    shapes = checkpoint_state(jax.eval_shape(jax.vmap(tr.init), seed_keys(config)), keep_replay=False)
    rng = np.random.default_rng(0)
    runner = jax.tree.map(lambda leaf: _random_leaf(rng, leaf), shapes)
    path.mkdir(parents=True)
    write_json_atomic(path / "config.json", config.to_dict())
    with Checkpointer(path / "checkpoints") as ckpt:
        ckpt.save(
            1, runner, {"iteration": 1, "episode": 0, "config": json.loads(json.dumps(config.to_dict(), default=list))}
        )
    return path


# openai's recipe, named: the random parameters follow the runner state's leaves, so another preset's (twin critics)
# would give the actors other values than the tolerances below were measured on
SL_RUN = ["scenario=simple_speaker_listener", "variant=mpe2", "num_seeds=2", "seed=4", "algo=maddpg"]


def untrained_run(tmp_path_factory, overrides: list[str]) -> pathlib.Path:
    """`write_untrained_run` once per test session and overrides (test_interop reuses this module's run)."""
    path = tmp_path_factory.getbasetemp() / ("untrained-" + "-".join(o.replace("=", "_") for o in overrides))
    return path if (path / "config.json").exists() else write_untrained_run(path, overrides)


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    return untrained_run(tmp_path_factory, SL_RUN)


@pytest.fixture(scope="module")
def reference(run_dir):
    """(groups, obs, (logits, argmax actions, softmax actions)) of our actors, each [seeds, 7, n_g, ...], in one jit."""
    from jaxmarl_pe.evaluate import load_run

    _, tr, runner, _ = load_run(run_dir)
    rng = np.random.default_rng(1)
    obs = tuple(rng.normal(size=(7, g.num, g.obs_dim)).astype(np.float32) for g in tr.env.groups)

    def one_seed(learners):
        logits = tuple(tr.learner.logits(g, learners[g].actor, obs[g]) for g in range(len(obs)))
        key = jax.random.key(0)
        return logits, tr.learner.act(key, learners, obs, True), tr.learner.act(key, learners, obs, "softmax")

    return tr.env.groups, obs, jax.device_get(jax.jit(jax.vmap(one_seed))(runner.learners.agents))


@pytest.mark.parametrize("fmt", ["npz", "safetensors"])
def test_exported_actors_reproduce_our_actions(run_dir, reference, fmt, tmp_path, capsys):
    if fmt == "safetensors":
        pytest.importorskip("safetensors")
    out = tmp_path / f"sl.{fmt}"
    assert export.main([f"run={run_dir}", f"format={fmt}", f"out={out}"]) == 0
    assert "wrote" in capsys.readouterr().out
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted([out.name, "sl.json"])  # no temporary files left
    meta = json.loads((tmp_path / "sl.json").read_text())
    assert meta["scenario"] == "simple_speaker_listener" and meta["variant"] == "mpe2" and meta["seeds"] == [4, 5]
    assert [g["name"] for g in meta["groups"]] == ["speaker", "listener"]
    assert [g["chunks"] for g in meta["groups"]] == [[3], [5]]
    assert [layer["activation"] for layer in meta["groups"][0]["layers"]] == ["relu", "relu", "linear"]
    assert meta["groups"][1]["layers"][0]["kernel"] == [11, 64]

    groups, obs, (logits, argmax, soft) = reference
    for s, seed in enumerate(meta["seeds"]):
        for g, grp in enumerate(groups):
            ours = export.numpy_actor(out, grp.name, seed)(obs[g])
            np.testing.assert_allclose(ours, logits[g][s], rtol=1e-5, atol=1e-5)
            chunks = meta["groups"][g]["chunks"]
            np.testing.assert_array_equal(export.numpy_action(ours, chunks), argmax[g][s])
            np.testing.assert_allclose(export.numpy_action(ours, chunks, "softmax"), soft[g][s], atol=1e-6)
            sample = export.numpy_action(ours, chunks, "sample", rng=np.random.default_rng(0))
            np.testing.assert_allclose(sample.sum(-1), len(chunks), atol=1e-5)


def test_default_out_is_inside_the_run(run_dir):
    path = export.export(run_dir)
    assert path == run_dir / "actors.npz" and (run_dir / "actors.json").exists()
    arrays, meta = export.load_arrays(path)
    assert arrays["listener/seed_5/layer_2/kernel"].shape == (1, 64, 5)
    assert arrays["speaker/seed_4/layer_0/bias"].dtype == np.float32
    assert meta["file"] == "actors.npz"
    for p in (path, run_dir / "actors.json"):
        p.unlink()


@pytest.mark.parametrize(
    "args,needle",
    [
        ([], "run=<run directory> is required"),
        (["run=/nonexistent"], "run='/nonexistent' has no config.json"),
        (["run=RUN", "format=onnx"], "format='onnx' is not one of ['npz', 'safetensors']"),
        (["run=RUN", "out=OUT/a.safetensors"], "must end in .npz"),
        (["run=RUN", "out=/nonexistent/a.npz"], "does not exist"),
        (["run=RUN", "fromat=npz"], "bad argument 'fromat=npz'; valid: ['run=...', 'format=...', 'out=...']"),
    ],
)
def test_bad_arguments_are_one_line_and_write_nothing(args, needle, run_dir, tmp_path, capsys):
    before = sorted(run_dir.rglob("*"))
    argv = [a.replace("RUN", str(run_dir)).replace("OUT", str(tmp_path)) for a in args]
    assert export.main(argv) == ExitStatus.BAD_INPUT == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1 and err.startswith("error: ")
    assert sorted(run_dir.rglob("*")) == before and list(tmp_path.iterdir()) == []


@pytest.mark.slow  # a fresh interpreter importing jax: ~15 s here; main() is tested in-process above
def test_cli_exits_2_without_traceback(tmp_path):
    (tmp_path / "config.json").write_text("{}")
    env = dict(os.environ, PYTHONPATH=str(SRC), JAX_PLATFORMS="cpu")
    proc = subprocess.run(
        [sys.executable, "-m", "jaxmarl_pe.export", f"run={tmp_path}"],
        capture_output=True,
        text=True,
        env=env,
        timeout=120,
    )
    assert proc.returncode == 2 and proc.stderr.strip() == f"error: run={str(tmp_path)!r} has no checkpoint"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json"]


def test_check_is_a_dry_run(tmp_path, capsys):
    (tmp_path / "config.json").write_text("{}")
    assert export.check([f"run={tmp_path}", "format=npz"]) == (tmp_path, "npz", tmp_path / "actors.npz")
    assert export.main([f"run={tmp_path}"]) == 2 and "has no checkpoint" in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["config.json"]
