"""`python -m jaxmarl_pe.prune`: a finished run drops its replay and keeps its policies bit for bit."""

from __future__ import annotations

import json
import os
import pathlib
import shutil

import pytest

from jaxmarl_pe import evaluate, prune
from jaxmarl_pe.cli import ExitStatus
from jaxmarl_pe.train import main as train_main


@pytest.fixture(scope="module")
def trained(tiny_sl_run):
    return tiny_sl_run  # conftest.TINY_SL_RUN: only read here, and copied where a test changes it


def _copy(src, dst):
    shutil.copytree(src, dst)
    return dst


def test_a_finished_run_drops_its_replay_and_keeps_its_policies(trained, tmp_path, capsys):
    run = _copy(trained, tmp_path / "run")
    before = evaluate.evaluate(run, episodes=16, out="before.json")
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["1", "2"]
    assert prune.main([f"run={run}"]) == 0
    assert "dropped its replay" in capsys.readouterr().out
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["2"] and not (run / prune.OLD).exists()
    assert json.loads((run / "config.json").read_text())["save_buffer"] is False
    assert evaluate.evaluate(run, episodes=16, out="after.json")["per_seed"] == before["per_seed"]
    _, _, runner, meta = evaluate.load_run(trained)  # the untouched copy: the same policies, bit for bit
    assert prune._same(evaluate.load_run(run)[2], runner) and meta["config"]["save_buffer"] is True
    assert evaluate.load_run(run)[3]["config"]["save_buffer"] is False
    assert prune.drop_replay(run) == 0  # nothing left to drop
    assert train_main([f"resume={run}"]) == 0  # a resume of the finished run agrees with its checkpoint


def test_an_unfinished_run_keeps_its_replay(trained, tmp_path, capsys):
    run = _copy(trained, tmp_path / "run")
    shutil.rmtree(run / "checkpoints" / "2")  # its newest checkpoint is now episode 20 of 40
    assert prune.main([f"run={run}"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "is unfinished (its newest checkpoint is at episode 20 of 40)" in err
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["1"]
    assert json.loads((run / "config.json").read_text())["save_buffer"] is True


@pytest.mark.parametrize(
    "argv, needle",
    [
        ([], "no run given"),
        (["run="], "bad argument 'run='"),
        (["episodes=3"], "bad argument 'episodes=3'"),
        (["run=/nonexistent"], "has no config.json"),
    ],
)
def test_bad_arguments_are_one_line_and_exit_2(argv, needle, capsys):
    assert prune.main(argv) == ExitStatus.BAD_INPUT == 2
    err = capsys.readouterr().err
    assert needle in err and err.count("\n") == 1


def _crash_after_rename(run, monkeypatch, crash_at):
    """Prune `run` and kill the call after its `crash_at`-th rename of the swap (1: checkpoints -> old; 2: new ->
    checkpoints, before the comparison, the config and the deletion), or "write": after the first rename of orbax's
    write of the new checkpoint (os.rename is also orbax's: only renames into `run` itself are the swap's)."""
    real, calls = os.rename, []

    def rename(a, b):
        real(a, b)
        if crash_at == "write" or pathlib.Path(b).parent == run:
            calls.append(b)
        if len(calls) == (1 if crash_at == "write" else crash_at):
            raise KeyboardInterrupt  # the process dies here

    monkeypatch.setattr(prune.os, "rename", rename)
    with pytest.raises(KeyboardInterrupt):
        prune.drop_replay(run)
    monkeypatch.setattr(prune.os, "rename", real)


def _files(run):
    """{path relative to run: bytes} of every file under run."""
    return {str(p.relative_to(run)): p.read_bytes() for p in sorted(run.rglob("*")) if p.is_file()}


@pytest.mark.parametrize("crash_at", ["write", 1, 2])
def test_a_swap_interrupted_by_a_crash_is_finished_by_the_next_call(trained, tmp_path, monkeypatch, crash_at):
    run = _copy(trained, tmp_path / "run")
    _, _, runner, _ = evaluate.load_run(trained)
    _crash_after_rename(run, monkeypatch, crash_at)
    assert (run / prune.OLD).exists() == (crash_at != "write") and (run / "checkpoints").exists() == (crash_at != 1)
    real_same, compared = prune._same, []
    monkeypatch.setattr(prune, "_same", lambda a, b: compared.append(real_same(a, b)) or compared[-1])
    assert prune.drop_replay(run) > 0
    assert compared == [True]  # the next call compared the policies before it deleted the old checkpoints
    assert sorted(p.name for p in (run / "checkpoints").iterdir()) == ["2"]
    assert not (run / prune.OLD).exists() and not (run / prune.NEW).exists()
    assert json.loads((run / "config.json").read_text())["save_buffer"] is False
    assert prune._same(evaluate.load_run(run)[2], runner)


@pytest.mark.parametrize("crash_at", [None, 2], ids=["prune", "finishing_call"])
def test_policies_that_do_not_read_back_leave_the_run_unchanged(trained, tmp_path, monkeypatch, crash_at):
    """The comparison fails (`_same` patched): in the prune itself, or in the call that finishes a swap a crash cut
    short after both renames. Either way nothing is deleted: every file is as before the prune."""
    run = _copy(trained, tmp_path / "run")
    before = _files(run)
    if crash_at:
        _crash_after_rename(run, monkeypatch, crash_at)
        assert (run / prune.OLD).exists()  # the swap is half done: the next call finishes it
    compared = []
    monkeypatch.setattr(prune, "_same", lambda a, b: compared.append(False))
    with pytest.raises(RuntimeError, match="did not read back bit for bit; left unchanged"):
        prune.drop_replay(run)
    assert len(compared) == 1
    assert _files(run) == before
