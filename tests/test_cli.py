"""The rough edges of the command line: value ranges, one-line errors, --help from the conf files, run
directories that are never reused, resuming without the replay buffer, and Discrete index checks of the
array API. Nothing here compiles a training program: every check runs before that."""

from __future__ import annotations

import copy
import dataclasses
import functools
import json
import math
import pathlib

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe.cli as cli_mod
import jaxmarl_pe.rundir as rundir_mod
import jaxmarl_pe.train as train_mod
from conftest import TINY_RUN
from jaxmarl_pe import make
from jaxmarl_pe.algos import learner as learner_mod
from jaxmarl_pe.algos.dqn import DQNConfig
from jaxmarl_pe.algos.maddpg import MADDPGConfig
from jaxmarl_pe.config import RANGES, TrainConfig, compose, from_dict
from jaxmarl_pe.envs import SCENARIOS
from jaxmarl_pe.envs.registry import scenario_arguments, scenario_spec
from jaxmarl_pe.usage import config_keys, help_text

TINY = TINY_RUN


def _fails_cleanly(argv, capsys, needle=""):
    """main(argv) exits 2 with exactly one line on stderr (containing `needle`) and no traceback."""
    assert train_mod.main(argv) == cli_mod.ExitStatus.BAD_INPUT == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("error:") and "Traceback" not in err, err
    assert needle in err, err
    return err


# --- ranges ---------------------------------------------------------------------------------------------
def _outside(valid) -> list:
    """Values just outside a Range, a non-finite one and one of the wrong kind."""
    values = [
        valid.low if valid.low_open else valid.low - 1,
        math.nan,
        True,
        valid.low + 0.5 if valid.kind is int else math.inf,
    ]
    if not math.isinf(valid.high):
        values.append(valid.high if valid.high_open else valid.high + 1)
    return values


@functools.lru_cache(maxsize=None)
def _composed(overrides: tuple) -> dict:
    return compose(list(overrides)).to_dict()


def _raw_with(key: str, value) -> dict:
    """A composed raw config (as config.json holds it) with the command-line `key` set to `value`."""
    scenario = []
    if key.startswith("scenario.env."):
        arg = key.removeprefix("scenario.env.")
        scenario = [f"scenario={next(n for n in sorted(SCENARIOS) if arg in scenario_arguments(n))}"]
    name = key.removeprefix("algo.")
    if key.startswith("algo.") and name not in {f.name for f in dataclasses.fields(MADDPGConfig)}:
        # a key of the DQN family's config, or of the on-policy baselines' (speaker-listener: both agents are good)
        scenario += ["good=dqn" if name in {f.name for f in dataclasses.fields(DQNConfig)} else "good=trpo"]
    raw = copy.deepcopy(_composed(tuple(scenario)))
    if key.startswith("algo."):
        raw["learner"][key.removeprefix("algo.")] = value
    elif key == "scenario.hidden":
        raw["learner"]["hidden"] = value
    elif key.startswith("scenario.env."):
        raw["env"][key.removeprefix("scenario.env.")] = value
    else:
        raw[key] = value
    return raw


@pytest.mark.parametrize("key", sorted(RANGES))
def test_every_range_is_checked_with_its_valid_range(key):
    for value in _outside(RANGES[key]):
        with pytest.raises(ValueError) as err:
            from_dict(_raw_with(key, value))
        assert key in str(err.value) and str(RANGES[key]) in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize(
    "override",
    [
        "algo.lr=-0.01",
        "algo.gamma=1.5",
        "algo.grad_clip=0",
        "algo.explore_std=-1",
        "algo.gumbel_temp=0",
        "scenario.hidden=0",
        "seed=-1",
        "episodes=0",
        "scenario=simple_spread scenario.env.N=0",
        "scenario=simple_spread scenario.env.N=true",
        "scenario=simple_tag scenario.env.num_obstacles=-1",
    ],
)
def test_bad_values_end_as_one_line_and_nothing_written(override, tmp_path, capsys):
    run = tmp_path / "run"
    key = override.split()[-1].split("=")[0]
    err = _fails_cleanly(override.split() + [f"run_dir={run}"], capsys, key)
    assert str(RANGES[key]) in err and not run.exists()


@pytest.mark.parametrize(
    "override,needle",
    [
        ("scenario.hidden=[]", "scenario.hidden"),
        ("scenario.hidden=abc", "scenario.hidden"),
        ("scenario.hidden=[64,abc]", "scenario.hidden"),
        ("scenario.env=5", "scenario.env"),
        ("algo=bogus", "maddpg | mappo | modern | reinforce | trpo | tuned"),
        ("scenario=simple_spread +scenario.env.local_ratio=abc", "local_ratio"),
        ("seed=2147483647 num_seeds=2", "int32"),
        ("num_envs=64", "episodes=24960 or 25024"),
    ],
)
def test_structural_errors_are_one_line(override, needle, tmp_path, capsys):
    _fails_cleanly(override.split() + [f"run_dir={tmp_path / 'run'}"], capsys, needle)
    assert not (tmp_path / "run").exists()


def test_ranges_accept_the_defaults_and_the_edges():
    cfg = compose(
        [
            "algo.gamma=1",
            "algo.tau=1",
            "algo.explore_std=0",
            "algo.q_reg=0",
            "algo.lr_end_frac=1",
            "scenario.hidden=[32,16,8]",
            "seed=0",
        ]
    )
    assert cfg.learner.hidden == (32, 16, 8) and cfg.learner.gamma == 1.0
    tag = compose(["scenario=simple_tag", "scenario.env.num_obstacles=0"])
    assert tag.env["num_obstacles"] == 0


# --- --help ---------------------------------------------------------------------------------------------
def test_help_lists_every_key_with_its_default_and_meaning(capsys):
    assert train_mod.main(["--help"]) == 0
    text = capsys.readouterr().out
    assert text == help_text(cli_mod.RUNTIME_HELP) + "\n"
    keys = config_keys()
    for doc in keys:
        assert doc.meaning, f"{doc.key} has no help (its meaning in --help)"
        assert f"{doc.key}={doc.default}" in text
    listed = {d.key for d in keys}
    # the help covers the whole config: every field of TrainConfig and MADDPGConfig is a key of conf/
    for field in dataclasses.fields(TrainConfig):
        if field.name not in ("scenario", "env", "learner"):
            assert field.name in listed, field.name
    for family in learner_mod.FAMILIES.values():  # MADDPG's, DQN's and the on-policy baselines' config fields
        for field in dataclasses.fields(family.config):
            assert (f"algo.{field.name}" if field.name != "hidden" else "scenario.hidden") in listed, field.name
    assert {"scenario", "algo", "scenario.env.N", "scenario.env.num_forests"} <= listed
    # a scenario argument's meaning is its ArgRange's help (or its spec's options entry), not a conf comment
    forests = scenario_spec("simple_world_comm").ranges["num_forests"].help
    assert forests and forests in text
    assert scenario_spec("simple_tag").options["shaped"] in text
    for runtime in cli_mod.RUNTIME_KEYS:
        assert runtime in text


def test_check_prints_the_resolved_config_and_compiles_nothing(tmp_path, capsys, monkeypatch):
    monkeypatch.setattr(train_mod, "make_train", lambda config: pytest.fail("--check must not build the trainer"))
    assert train_mod.main(["--check", *TINY, f"run_dir={tmp_path / 'run'}"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["config"]["episodes"] == 40 and out["run_dir"] == str(tmp_path / "run")
    assert not (tmp_path / "run").exists()


# --- run directories ------------------------------------------------------------------------------------
def _fake_run(path, overrides=()):
    path.mkdir(parents=True)
    (path / "config.json").write_text(json.dumps(compose(TINY + list(overrides)).to_dict()))
    return path


@pytest.mark.parametrize("dry", [True, False])
def test_a_fresh_run_refuses_a_directory_that_holds_a_run(dry, tmp_path, capsys):
    run = _fake_run(tmp_path / "run")
    before = sorted(p.name for p in run.iterdir())
    _fails_cleanly((["--check"] if dry else []) + TINY + [f"run_dir={run}"], capsys, f"resume={run}")
    assert sorted(p.name for p in run.iterdir()) == before


def test_an_empty_or_foreign_directory_is_used(tmp_path):
    (tmp_path / "empty").mkdir()
    (tmp_path / "locked").mkdir()
    (tmp_path / "locked" / ".lock").write_text("123")
    for name in ("empty", "locked"):
        config = cli_mod.check(TINY + [f"run_dir={tmp_path / name}"])
        assert rundir_mod.run_directory(config) == tmp_path / name


def test_default_names_take_a_suffix_when_taken(tmp_path, monkeypatch):
    import datetime

    class Frozen(datetime.datetime):
        @classmethod
        def now(cls, tz=None):
            return cls(2026, 1, 2, 3, 4, 5)

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(rundir_mod.datetime, "datetime", Frozen)
    config = compose(TINY)
    first = rundir_mod.run_directory(config)
    assert first.name.endswith("-20260102-030405")
    _fake_run(first)
    assert rundir_mod.run_directory(config) == first.with_name(first.name + "-2")


def test_study_relaunch_of_an_unfinished_run_is_accepted(tmp_path, monkeypatch):
    """experiments.runner.train_and_evaluate clears its own run directory when it has no checkpoint, so the
    relaunched `run_dir=` passes the fresh-run rule."""
    from experiments import runner

    crashed = _fake_run(tmp_path / "crashed")
    (crashed / "metrics").mkdir()
    launched = []

    def fake_trainer(args, env):
        rundir_mod.run_directory(cli_mod.check(args))  # raises if the directory still held a run
        launched.append(args)
        return 0

    monkeypatch.setattr(runner, "run_trainer", fake_trainer)
    runner.train_and_evaluate(crashed, TINY, evals={}, resume=True)
    assert launched == [TINY + ["eval_episodes=0", "render=false", f"run_dir={crashed}"]]  # the study evaluates itself
    assert (crashed / "provenance.json").exists() and not (crashed / ".lock").exists()


def test_study_stops_with_its_trainer_and_records_the_attempt(tmp_path, monkeypatch, capsys):
    """A trainer stopped by a signal (exit STOPPED, at a checkpoint) ends the study with that status: the
    attempt is kept (marked stopped, its wall time counted once the run finishes), no provenance is written, the
    lock is released, and the next call resumes the run."""
    import subprocess

    from experiments import runner

    d = tmp_path / "run"
    codes, launched = [train_mod.STOPPED, 0], []

    def fake_trainer(args, env):
        launched.append(args)
        (d / "config.json").write_text(json.dumps(compose(TINY).to_dict()))  # what a stopped trainer leaves:
        (d / "checkpoints" / "1").mkdir(parents=True, exist_ok=True)  # a config and a checkpoint
        return codes.pop(0)

    monkeypatch.setattr(runner, "run_trainer", fake_trainer)
    with pytest.raises(SystemExit) as stopped:
        runner.train_and_evaluate(d, TINY, evals={}, resume=True)
    assert stopped.value.code == train_mod.STOPPED == 4
    assert f"{d} stopped at a checkpoint; the same command resumes it" in capsys.readouterr().err
    assert not (d / "provenance.json").exists() and not (d / ".lock").exists()
    rows = [json.loads(line) for line in (d / "attempts.jsonl").read_text().splitlines()]
    assert [r.get("stopped") for r in rows] == [True]
    runner.train_and_evaluate(d, TINY, evals={}, resume=True)
    assert launched[1] == [f"resume={d}"]
    prov = json.loads((d / "provenance.json").read_text())
    assert prov["attempts"] == 2 and prov["train_wall_s"] >= rows[0]["wall_s"]
    # any other failure of the trainer still raises
    codes.append(1)
    with pytest.raises(subprocess.CalledProcessError):
        runner.train_and_evaluate(tmp_path / "other", TINY, evals={}, resume=True)


def test_a_ctrl_c_in_a_study_waits_for_its_trainer_to_checkpoint(monkeypatch, capsys):
    """The Ctrl-C reaches the trainer too, which stops at its next iteration boundary: the study waits for it
    (subprocess.run would kill it, losing the checkpoint) and returns its status."""
    from experiments import runner

    class Trainer:
        def __init__(self, cmd, **kwargs):
            self.cmd, self.waits, self.killed = cmd, 0, False

        def wait(self):
            self.waits += 1
            if self.waits == 1:
                raise KeyboardInterrupt
            return train_mod.STOPPED

        def kill(self):
            self.killed = True

    made = []
    monkeypatch.setattr(runner.subprocess, "Popen", lambda cmd, **kw: made.append(Trainer(cmd, **kw)) or made[-1])
    assert runner.run_trainer(["episodes=40"], {}) == train_mod.STOPPED
    assert made[0].cmd[1:] == ["-m", "jaxmarl_pe.train", "episodes=40"] and made[0].waits == 2 and not made[0].killed
    assert "waiting for the trainer to stop at a checkpoint" in capsys.readouterr().err


# --- directory and file names are strings, whatever they look like ----------------------------------------
NAMES = ["123", "inf", "true", "1e3", "null_run", "a,b", "x=y"]  # Hydra would read the first four as numbers or a bool


@pytest.mark.parametrize("name", NAMES)
def test_run_dir_takes_any_name_as_written(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert train_mod.main(["--check", *TINY, f"run_dir={name}"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert out["run_dir"] == out["config"]["run_dir"] == name and list(tmp_path.iterdir()) == []
    _fake_run(tmp_path / name)  # now it holds a run: a fresh run is refused with the name as written
    _fails_cleanly(TINY + [f"run_dir={name}"], capsys, f"run_dir={name!r} already holds a run")


@pytest.mark.parametrize("name", ["123", "inf", "true"])
def test_resume_takes_any_name_as_written(name, tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    _fails_cleanly([f"resume={name}"], capsys, f"resume={name!r}: no {name}/config.json")  # not a run yet
    _fake_run(tmp_path / name)
    config = cli_mod.check([f"resume={name}", "episodes=80"])
    assert config.resume == name and config.episodes == 80 and config.run_dir is None


def test_null_is_the_default_and_an_empty_name_is_refused(tmp_path, capsys, monkeypatch):
    monkeypatch.chdir(tmp_path)
    assert cli_mod.config_from_argv(TINY + ["run_dir=null"]).run_dir is None  # the default --help shows
    for key in ("run_dir", "resume"):
        _fails_cleanly(TINY + [f"{key}="], capsys, f"{key}= needs a directory name")
    assert list(tmp_path.iterdir()) == []


def _one_line_exit_2(main, argv, capsys, needle):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.splitlines()) == 1 and err.startswith("error:") and "Traceback" not in err and needle in err, err


@pytest.mark.parametrize("name", ["123", "inf", "true"])
def test_out_and_run_of_every_cli_take_any_name(name, tmp_path, capsys, monkeypatch):
    """evaluate, render and export: run=<name> is a directory and out=<name> a file name as written. A bare name
    lacks the file type each writes, so it ends as their one line naming it and the valid suffix, with nothing
    written; with the suffix it is taken."""
    from jaxmarl_pe import evaluate, export
    from jaxmarl_pe.render import cli as render_cli

    monkeypatch.chdir(tmp_path)
    _fake_run(tmp_path / name)
    before = sorted(p.name for p in tmp_path.rglob("*"))
    _one_line_exit_2(
        evaluate.main, [f"run={name}", f"out={name}"], capsys, f"out={name!r} must be a file name ending in .json"
    )
    _one_line_exit_2(render_cli.main, [f"run={name}", f"out={name}"], capsys, f"out={name!r} must end in .gif")
    _one_line_exit_2(export.main, [f"run={name}", f"out={name}"], capsys, f"out={name!r} must end in .npz")
    assert sorted(p.name for p in tmp_path.rglob("*")) == before
    assert evaluate.check([f"run={name}", f"out={name}.json"])["out"] == f"{name}.json"
    assert render_cli.check([f"run={name}", f"out={name}.gif"])["out"] == pathlib.Path(f"{name}.gif")
    assert export.check([f"run={name}", f"out={name}.npz"]) == (pathlib.Path(name), "npz", pathlib.Path(f"{name}.npz"))
    assert render_cli.check(["scenario=simple", f"out={name}.gif"])["out"] == pathlib.Path(f"{name}.gif")


# --- resuming without the replay buffer ------------------------------------------------------------------
def test_resume_without_buffer_refills_before_updating():
    config = compose(TINY)  # warmup 200, update_every 25, 2 envs: 2 transitions per step
    fresh = train_mod.update_schedule(config, 1000, 150)  # transitions 1000 -> 1300
    refill = train_mod.update_schedule(config, 1000, 150, warmup=1000 + config.warmup)
    assert fresh.sum() == 12  # the multiples of 25 in (1000, 1300]
    assert refill.sum() == 5 and np.flatnonzero(refill)[0] == 99  # 1200..1300: none before transition 1200


def test_resume_cannot_change_save_buffer(tmp_path, capsys):
    run = _fake_run(tmp_path / "run", ["save_buffer=false"])
    _fails_cleanly([f"resume={run}", "save_buffer=true"], capsys, "save_buffer")
    assert cli_mod.check([f"resume={run}", "episodes=80"]).episodes == 80


# --- the array API checks concrete Discrete indices -------------------------------------------------------
@pytest.mark.parametrize("name,bad", [("simple", 5), ("simple", -1), ("simple_speaker_listener", 3)])
def test_array_api_refuses_concrete_out_of_range_indices(name, bad):
    env = make(name)
    state = jax.eval_shape(env.reset_state, jax.random.key(0))  # the check comes before the state is read
    actions = [jnp.zeros((g.num,), jnp.int32) for g in env.groups]
    actions[0] = jnp.full((env.groups[0].num,), bad, jnp.int32)
    with pytest.raises(ValueError, match=f"discrete action {bad} .* outside Discrete"):
        env.step_arrays(jax.random.key(1), state, tuple(actions))
    with pytest.raises(ValueError, match="outside Discrete"):
        env.decode_actions(tuple(np.asarray(a) for a in actions))


def test_array_api_traced_indices_are_unchecked_as_documented():
    env = make("simple")  # movement only, Discrete(5)
    move, _ = jax.jit(env.decode_actions)((jnp.array([7], jnp.int32),))
    np.testing.assert_array_equal(move, [[1.0, 0.0]])  # 7 % 5 = 2: +x
    move, _ = jax.jit(env.decode_actions)((jnp.array([-1], jnp.int32),))
    np.testing.assert_array_equal(move, [[0.0, 1.0]])  # -1 % 5 = 4: +y
    sl = make("simple_speaker_listener")  # the speaker only speaks: Discrete(3), message one_hot(a)
    _, message = jax.jit(sl.decode_actions)((jnp.array([3], jnp.int32), jnp.array([0], jnp.int32)))
    np.testing.assert_array_equal(message[0], np.zeros(3))  # out of range: silence
