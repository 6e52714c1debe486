"""The fused trainer: one iteration = one scan, determinism, seeds as a vmap axis, exact resume, NaN stop,
truncation handling, and learning on tiny budgets."""

from __future__ import annotations

import dataclasses
import json

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe.train as train_mod
from conftest import DEFAULT_COMPILE, RECIPE, TINY_RUN
from jaxmarl_pe import placement
from jaxmarl_pe.checkpoint import Checkpointer
from jaxmarl_pe.cli import ExitStatus
from jaxmarl_pe.config import compose, from_dict
from jaxmarl_pe.logger import read_metrics
from jaxmarl_pe.train import make_train, update_schedule

SMALL = TINY_RUN + [RECIPE]  # a tiny MADDPG run under openai's recipe; TINY_RUN is the base of another family's
ON_POLICY = ["algo.batch_episodes=10", "scenario.hidden=16"]  # an on-policy learner's tiny run


def _raw(x):
    """A leaf as a numpy array; typed PRNG keys as their key data."""
    if jnp.issubdtype(getattr(x, "dtype", np.float32), jax.dtypes.prng_key):
        x = jax.random.key_data(x)
    return np.asarray(x)


def _leaves_equal(a, b) -> bool:
    la, lb = jax.tree.leaves(a), jax.tree.leaves(b)
    assert len(la) == len(lb)
    return all(np.array_equal(_raw(x), _raw(y)) for x, y in zip(la, lb))


def _learners(tr, keys):
    """tr.init_learners over `keys` ([S], vmapped, or one key), compiled apart as placement.place does."""
    fn = jax.vmap(tr.init_learners) if keys.ndim else tr.init_learners
    return jax.jit(fn, compiler_options=placement.INIT_COMPILER_OPTIONS)(keys)


def _sweep(tr, keys):
    """jit(vmap(tr.run)) over `keys` [S], with the learners' init compiled apart as placement.place does."""
    return jax.jit(jax.vmap(tr.run))(keys, _learners(tr, keys))


def _run(overrides, seeds):
    tr = make_train(compose(SMALL + overrides))
    runner, out = _sweep(tr, jax.vmap(jax.random.key)(jnp.asarray(seeds)))
    return jax.device_get(runner.learners.agents), jax.device_get(out)  # the networks


def test_iteration_is_one_scan_and_never_retraces():
    cfg = compose(SMALL)
    tr = make_train(cfg)
    traces = []

    def counted(runner, counts):
        traces.append(1)
        return tr.iteration(runner, counts)

    it = jax.jit(jax.vmap(counted, in_axes=(0, None)))
    keys = jax.vmap(jax.random.key)(jnp.arange(2))
    runner = jax.jit(jax.vmap(tr.init))(keys, _learners(tr, keys))
    steps = cfg.iteration_steps
    for i in range(3):
        runner, out = it(runner, jnp.asarray(update_schedule(cfg, i * steps * cfg.num_envs, steps)))
    assert len(traces) == 1
    assert np.asarray(runner.t).tolist() == [3 * steps * cfg.num_envs] * 2
    jaxpr = jax.make_jaxpr(tr.iteration)(tr.init(jax.random.key(0)), jnp.zeros(steps, jnp.int32))
    assert [e.primitive.name for e in jaxpr.jaxpr.eqns].count("scan") == 1


def test_seeds_are_deterministic_independent_and_equal_alone():
    # One test, so that the three checks share two compiles (3 seeds vmapped, and 1 seed alone).
    pick = lambda tree, i: jax.tree.map(lambda x: x[i], tree)  # noqa: E731
    together, out_a = _run([], [5, 6, 7])
    again, out_b = _run([], [5, 6, 7])
    # the same config and seeds give bit-identical results; different seeds differ
    assert _leaves_equal(together, again) and _leaves_equal(out_a, out_b)
    assert not _leaves_equal(pick(together, 0), pick(together, 1))
    assert int(np.asarray(out_a["num_updates"]).sum()) > 0
    other_mates, _ = _run([], [9, 6, 5])
    first, _ = _run([], [6, 5, 7])
    # no interaction along the seed axis: seed 6 is bit-identical whatever runs beside it, at any index
    assert _leaves_equal(pick(together, 1), pick(other_mates, 1))
    assert _leaves_equal(pick(together, 1), pick(first, 0))
    # alone (no vmap at all): XLA picks other matmul kernels for unbatched shapes, so values agree to
    # float32 rounding (measured max 1.1e-6 on this config) rather than bit for bit
    tr = make_train(compose(SMALL))
    key = jax.random.key(6)
    runner, _ = jax.jit(tr.run)(key, _learners(tr, key))
    alone = jax.device_get(runner.learners.agents)
    for x, y in zip(jax.tree.leaves(pick(together, 1)), jax.tree.leaves(alone)):
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-5)


@pytest.mark.parametrize(
    "learner", [[RECIPE], ["good=dqn"], ["good=trpo", *ON_POLICY]], ids=["maddpg", "dqn", "on_policy"]
)
def test_placed_init_learners_are_the_default_compile_bit_for_bit(learner):
    # place() compiles the learners' init with INIT_COMPILER_OPTIONS (XLA's unoptimised backend), apart from the
    # env reset and buffer; its parameters must be those of the default compile. Here simple, the cheapest to
    # compile, for each learner family; the whole initial state against one default-compiled program, all nine
    # scenarios at the paper protocol (MADDPG): benchmarks/init_compile.py
    cfg = compose(TINY_RUN + ["num_seeds=2"] + learner)
    tr = make_train(cfg)
    placed = placement.place(tr, 1)
    default = jax.jit(jax.vmap(lambda s: tr.init_learners(jax.random.key(s))), compiler_options=DEFAULT_COMPILE)(
        placed.seeds
    )  # XLA's defaults, whatever the session's
    assert _leaves_equal(jax.device_get(placed.init(placed.seeds).learners), jax.device_get(default))


def test_truncation_bootstraps_and_stores_the_real_next_obs():
    cfg = compose(SMALL + ["warmup=100000"])  # collect only
    tr = make_train(cfg)
    runner = tr.init(jax.random.key(0))
    runner, _ = jax.jit(tr.iteration)(runner, jnp.zeros(cfg.iteration_steps, jnp.int32))
    data = jax.device_get(runner.learners.replay.data)
    assert not data["terminated"].any()  # the 25-step limit is truncation, never termination
    obs, nxt = data["obs"][0], data["next_obs"][0]  # [T, 1, 4] for simple; env e at rows t*2+e
    for t in range(cfg.iteration_steps - 1):
        for e in range(2):
            row, following = t * 2 + e, (t + 1) * 2 + e
            same = np.array_equal(nxt[row], obs[following])
            assert same == ((t + 1) % 25 != 0), (t, e)  # differs exactly where the env auto-reset


def test_ddpg_and_maddpg_per_team_critic_sizes():
    cfg = compose(["scenario=simple_tag", "good=ddpg", "adversary=maddpg", RECIPE])
    tr = make_train(cfg)
    assert tr.learner.critic_dims == (3 * 16 + 14 + 4 * 5, 14 + 5)
    learners = jax.eval_shape(tr.learner.init, jax.random.key(0)).agents
    kernel = lambda lg: jax.tree.leaves(lg.critic)[1]  # noqa: E731  first Dense kernel, [n_g, in, hidden]
    assert kernel(learners[0]).shape == (3, 82, 128) and kernel(learners[1]).shape == (1, 19, 128)


def _final_learners(run_dir):
    ckpt = Checkpointer(run_dir / "checkpoints")
    step = ckpt.latest_step()
    cfg = from_dict(json.loads((run_dir / "config.json").read_text()))
    tr = make_train(cfg)
    target = jax.eval_shape(jax.vmap(tr.init), train_mod.seed_keys(cfg))
    state, meta = ckpt.restore(target)
    ckpt.close()
    return step, state, meta


# The uninterrupted MADDPG run that test_resume_is_bit_identical[maddpg] and the SIGTERM test compare their stopped
# and resumed runs with: 80 episodes, 2 seeds, a checkpoint every 20 episodes. Trained once per xdist worker (the
# tests only read it), where each test trained its own copy before.
STRAIGHT = SMALL + ["num_seeds=2", "checkpoint_every=20", "episodes=80"]


@pytest.fixture(scope="module")
def straight_run(tmp_path_factory):
    run = tmp_path_factory.mktemp("straight") / "run"
    assert train_mod.main(STRAIGHT + [f"run_dir={run}"]) == 0
    return run


def _differing(a, b) -> list[str]:
    """The paths of the leaves of two pytrees of the same structure that are not bit for bit equal."""
    la, lb = jax.tree_util.tree_flatten_with_path(a)[0], jax.tree.leaves(b)
    assert len(la) == len(lb)
    return [jax.tree_util.keystr(path) for (path, x), y in zip(la, lb) if not np.array_equal(_raw(x), _raw(y))]


def _stop_after(monkeypatch, episode: int) -> None:
    """SIGTERM while the run logs `episode`: it stops there, at a checkpoint (`jaxmarl_pe.stopping`)."""
    import os
    import signal

    from jaxmarl_pe.logger import RunLogger

    real_log = RunLogger.log

    def log(self, at, logs, sps):
        if at == episode:
            os.kill(os.getpid(), signal.SIGTERM)
        return real_log(self, at, logs, sps)

    monkeypatch.setattr(RunLogger, "log", log)


QUIET = ["eval_episodes=0", "render=false"]  # no end summary (its evaluation and GIF): not what these cases test
SLOW = pytest.mark.slow
DQN = ["good=dqn", *QUIET]


@pytest.fixture(scope="module")
def dqn_straight_run(tmp_path_factory):
    """The uninterrupted 80-episode DQN run that test_resume_is_bit_identical[dqn] and the schedule-stretch test
    compare with (STRAIGHT's shape with good=dqn); trained once per xdist worker, only read."""
    run = tmp_path_factory.mktemp("dqn_straight") / "run"
    assert train_mod.main(TINY_RUN + ["num_seeds=2", "checkpoint_every=20", *DQN, "episodes=80", f"run_dir={run}"]) == 0
    return run


# stop "extend": the stopped run is a 40-episode run, resumed with episodes=80; "sigterm": the 80-episode run
# stopped after episode 40, for a learner whose schedule depends on the run's length (DQN's epsilon falls over
# eps_decay of the run's rounds, so a 40-episode run is not the first half of an 80-episode one). The fast tier
# runs the first three and the two cheapest of the others (15 s of CPU for the two here, the on-policy program
# cached by the case before them); the others are slow.
@pytest.mark.parametrize(
    "learner, stop",
    [
        pytest.param([RECIPE], "extend", id="maddpg"),
        pytest.param([RECIPE, "algo.critic_norm=popart"], "extend", id="maddpg_popart"),
        pytest.param(["good=trpo", *ON_POLICY], "extend", id="on_policy"),
        pytest.param(["good=trpo", *ON_POLICY, *QUIET, "save_buffer=false"], "extend", id="on_policy_no_buffer"),
        pytest.param(DQN, "sigterm", id="dqn"),
        pytest.param(["good=actor_critic", *ON_POLICY, *QUIET], "extend", id="actor_critic", marks=SLOW),
        pytest.param(["good=mappo", *ON_POLICY, *QUIET], "extend", id="mappo", marks=SLOW),
        pytest.param([RECIPE, "scenario=simple_push", "adversary=ddpg", *QUIET], "extend", id="ddpg_team", marks=SLOW),
        pytest.param([RECIPE, "good_ensemble=2", *QUIET], "extend", id="ensemble", marks=SLOW),
        pytest.param(["algo=tuned_matd3_bound", *QUIET], "extend", id="tuned_matd3_bound", marks=SLOW),
    ],
)
def test_resume_is_bit_identical(tmp_path, learner, stop, monkeypatch, request):
    straight, stopped = tmp_path / "straight", tmp_path / "stopped"
    common = TINY_RUN + ["num_seeds=2", "checkpoint_every=20"] + learner
    shared = {(RECIPE,): "straight_run", tuple(DQN): "dqn_straight_run"}.get(tuple(learner))  # common + episodes=80
    if shared:
        straight = request.getfixturevalue(shared)
    else:
        assert train_mod.main(common + ["episodes=80", f"run_dir={straight}"]) == 0
    if stop == "extend":
        assert train_mod.main(common + ["episodes=40", f"run_dir={stopped}"]) == 0
    else:
        with monkeypatch.context() as patch:
            _stop_after(patch, 40)
            assert train_mod.main(common + ["episodes=80", f"run_dir={stopped}"]) == train_mod.STOPPED
    real, targets = Checkpointer.restore, []
    real_save, waits = Checkpointer.save, []

    def restore(self, target, step=None, **kwargs):
        if not kwargs.get("skip"):  # the resume's read (the end summary's policy loads skip the replay)
            targets.append(jax.tree.leaves(target))
        return real(self, target, step, **kwargs)

    def save(self, step, state, metadata, *, wait=True):
        waits.append(wait)
        return real_save(self, step, state, metadata, wait=wait)

    monkeypatch.setattr(Checkpointer, "restore", restore)
    monkeypatch.setattr(Checkpointer, "save", save)
    # the resumed half saves synchronously (no copy of the state): the same checkpoints as the background saves
    assert train_mod.main([f"resume={stopped}", "episodes=80", "checkpoint_async=false"]) == 0
    assert waits == [True, True]
    # the resume reads into an abstract target: no fresh buffer stays alive beside the restored one
    assert len(targets) == 1 and targets[0] and not any(isinstance(x, jax.Array) for x in targets[0])
    assert all(x.sharding is not None for x in targets[0] if isinstance(x, jax.ShapeDtypeStruct))
    step_a, a, _ = _final_learners(straight)
    step_b, b, meta = _final_learners(stopped)
    assert step_a == step_b == 4 and meta["episode"] == 80
    assert not _differing(a, b)  # parameters, targets, optimizer states, buffer, keys, counters
    rows = read_metrics(stopped)
    assert [r["episode"] for r in rows[0]] == [20, 40, 60, 80]
    ref = read_metrics(straight)
    assert [r["episode/reward/agent_0"] for r in rows[1]] == [r["episode/reward/agent_0"] for r in ref[1]]


def test_a_signal_stops_at_a_checkpoint_and_the_resume_is_exact(tmp_path, monkeypatch, capsys, straight_run):
    """SIGTERM during training: the run ends after the iteration in flight (episode 20 of 80, between the
    40-episode checkpoints) with a checkpoint there and exit status 4; resume= continues it bit for bit, equal to
    the straight run (STRAIGHT: the same run with a checkpoint every 20 episodes; when checkpoints are written
    changes no value of a run)."""
    import os
    import signal

    from jaxmarl_pe.logger import RunLogger

    straight, stopped = straight_run, tmp_path / "stopped"
    common = SMALL + ["num_seeds=2", "checkpoint_every=40", "episodes=80"]
    real_log, calls = RunLogger.log, []

    def log(self, episode, logs, sps):
        calls.append(episode)
        if len(calls) == 1:
            os.kill(os.getpid(), signal.SIGTERM)  # arrives while the first iteration is being logged
        return real_log(self, episode, logs, sps)

    monkeypatch.setattr(RunLogger, "log", log)
    handler = signal.getsignal(signal.SIGTERM)
    assert train_mod.main(common + [f"run_dir={stopped}"]) == train_mod.STOPPED == 4
    assert signal.getsignal(signal.SIGTERM) is handler  # put back
    err = capsys.readouterr().err
    assert f"stopped by SIGTERM after episode 20 of 80, at a checkpoint; continue with resume={stopped}" in err
    ckpt = Checkpointer(stopped / "checkpoints")
    assert calls == [20] and ckpt.latest_step() == 1
    ckpt.close()
    assert [r["episode"] for r in read_metrics(stopped)[0]] == [20]
    assert train_mod.main([f"resume={stopped}"]) == 0
    step_a, a, _ = _final_learners(straight)
    step_b, b, meta = _final_learners(stopped)
    assert step_a == step_b == 4 and meta["episode"] == 80
    assert _leaves_equal(a, b)
    assert [r["episode/reward/agent_0"] for r in read_metrics(stopped)[1]] == [
        r["episode/reward/agent_0"] for r in read_metrics(straight)[1]
    ]


def test_extending_a_run_stretches_its_schedules_to_the_new_length(tmp_path, monkeypatch, dqn_straight_run):
    """docs/training.md: `resume=<dir> episodes=<more>` stretches a schedule over the run's update rounds to the new
    length. DQN's epsilon (logged): the 40-episode run ends near eps_end; extended to 80, its epsilon after the
    resume is the 80-episode run's at the same episode, not eps_end; so the two runs' first halves differ and the
    extension is not the first part of the longer run. lr_decay=linear and message_logit_decay=linear take the
    same horizon: the resumed learner is built for the new length's update rounds."""
    from jaxmarl_pe.algos import maddpg_switches
    from jaxmarl_pe.fused import total_update_rounds

    short = tmp_path / "short"
    assert (
        train_mod.main(TINY_RUN + ["num_seeds=2", "checkpoint_every=20", *DQN, "episodes=40", f"run_dir={short}"]) == 0
    )
    assert train_mod.main([f"resume={short}", "episodes=80"]) == 0
    eps = "train/epsilon/agent_0"
    extended = {r["episode"]: r[eps] for r in read_metrics(short)[0]}
    straight = {r["episode"]: r[eps] for r in read_metrics(dqn_straight_run)[0]}
    assert sorted(extended) == sorted(straight) == [20, 40, 60, 80]
    assert extended[40] < straight[40]  # the short run's epsilon fell over its own, shorter horizon
    assert extended[60] == straight[60] > 0.05  # after the resume: the new length's schedule, not eps_end
    assert extended[80] == straight[80]

    horizons = []
    real_optimizers, real_weight = maddpg_switches.optimizers, maddpg_switches.message_weight

    def optimizers(cfg, total_rounds, rate=None):
        horizons.append(total_rounds)
        return real_optimizers(cfg, total_rounds, rate)

    def message_weight(cfg, total_rounds):
        horizons.append(total_rounds)
        return real_weight(cfg, total_rounds)

    linear = SMALL + ["num_seeds=1", "checkpoint_every=20", "algo.lr_decay=linear", *QUIET]
    assert train_mod.main(linear + ["episodes=40", f"run_dir={tmp_path / 'lr'}"]) == 0
    monkeypatch.setattr(maddpg_switches, "optimizers", optimizers)
    monkeypatch.setattr(maddpg_switches, "message_weight", message_weight)
    assert train_mod.main([f"resume={tmp_path / 'lr'}", "episodes=80"]) == 0
    new_length = total_update_rounds(compose(linear + ["episodes=80"]))
    assert len(horizons) > 1 and set(horizons) == {new_length} and new_length > total_update_rounds(compose(linear))


def test_a_signal_in_the_last_iteration_or_the_set_up_still_stops(tmp_path, monkeypatch, capsys):
    """A stop requested during the last iteration still exits 4 (the caller asked to stop; the run is complete
    and its resume trains nothing); one during the set-up stops before the first iteration, with nothing saved."""
    import os
    import signal

    common = SMALL + ["num_seeds=2", "checkpoint_every=40", "episodes=80"]
    done = tmp_path / "done"
    with monkeypatch.context() as patch:
        _stop_after(patch, 80)
        assert train_mod.main(common + [f"run_dir={done}"]) == train_mod.STOPPED
    assert "stopped by SIGTERM after episode 80 of 80" in capsys.readouterr().err
    assert train_mod.main([f"resume={done}"]) == 0
    assert [r["episode"] for r in read_metrics(done)[0]] == [20, 40, 60, 80]
    real_place = train_mod.place

    def place(tr, count):
        os.kill(os.getpid(), signal.SIGTERM)  # while the run is being set up
        return real_place(tr, count)

    monkeypatch.setattr(train_mod, "place", place)
    early = tmp_path / "early"
    assert train_mod.main(common + [f"run_dir={early}"]) == train_mod.STOPPED
    assert "stopped by SIGTERM before the first iteration: nothing was trained" in capsys.readouterr().err
    ckpt = Checkpointer(early / "checkpoints")
    assert ckpt.latest_step() is None
    ckpt.close()


@pytest.mark.slow  # about 20 s with a warm compile cache, 60 s cold; the schedule itself: tests/test_cli.py
def test_resume_without_buffer_refills_to_the_warmup(tmp_path, capsys):
    """save_buffer=false: the resumed run collects `warmup` transitions into its empty buffer before the next
    update round (same shapes as test_resume_is_bit_identical, so the compile cache serves both)."""
    run = tmp_path / "nobuf"
    common = SMALL + ["num_seeds=2", "checkpoint_every=20", "save_buffer=false"]
    assert train_mod.main(common + ["episodes=40", f"run_dir={run}"]) == 0
    assert train_mod.main([f"resume={run}", "episodes=80"]) == 0
    assert "updates pause until the buffer holds warmup=200" in capsys.readouterr().err
    rounds = [r["train/update_rounds"] for r in read_metrics(run)[0]]
    # 500 transitions per iteration, a round every 25 from transition 200: 13 + 20, then the refill
    # (none before transition 1000 + 200) gives 13 again, then 20
    assert np.diff([0] + rounds).tolist() == [13, 20, 13, 20]


def test_nan_loss_stops_and_keeps_last_good_checkpoint(tmp_path, monkeypatch, capsys):
    real = train_mod.make_train

    def poisoned(config):
        tr = real(config)

        def iteration(runner, counts):
            runner, out = tr.iteration(runner, counts)
            bad = runner.t > 2 * config.iteration_steps * config.num_envs  # from the third iteration on
            out["loss"] = jax.tree.map(lambda x: jnp.where(bad, jnp.nan, x), out["loss"])
            return runner, out

        return dataclasses.replace(tr, iteration=iteration)

    monkeypatch.setattr(train_mod, "make_train", poisoned)
    run_dir = tmp_path / "nan"
    code = train_mod.main(SMALL + ["episodes=100", "checkpoint_every=20", f"run_dir={run_dir}"])
    assert code == ExitStatus.DIVERGED == 3
    assert "non-finite" in capsys.readouterr().err
    assert Checkpointer(run_dir / "checkpoints").latest_step() == 2
    assert json.loads((run_dir / "config.json").read_text())["episodes"] == 100


def test_a_checkpoint_that_cannot_be_written_is_one_line_and_the_run_resumes(tmp_path, monkeypatch, capsys):
    """A full disk (orbax's ValueError RESOURCE_EXHAUSTED) at the second checkpoint: exit status 5, one error line
    naming the episode and the resume; the first checkpoint is kept and resume= finishes the run."""
    real, calls = Checkpointer.save, []

    def save(self, step, state, metadata, **kwargs):
        calls.append(step)
        if len(calls) == 2:
            raise ValueError('RESOURCE_EXHAUSTED: Error writing "leaf_00007/0.0.0.0" in OCDBT database\nmore')
        return real(self, step, state, metadata, **kwargs)

    monkeypatch.setattr(Checkpointer, "save", save)
    run_dir = tmp_path / "full"
    common = SMALL + ["episodes=80", "checkpoint_every=20", "checkpoint_async=false"]
    assert train_mod.main(common + [f"run_dir={run_dir}"]) == train_mod.WRITE_FAILED == 5
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and "the checkpoint at episode 40 could not be written" in err
    assert "(ValueError: RESOURCE_EXHAUSTED: Error writing" in err and "more" not in err
    assert f"the newest complete checkpoint is episode 20: free space (a full disk, say), then resume={run_dir}" in err
    monkeypatch.setattr(Checkpointer, "save", real)
    assert train_mod.main([f"resume={run_dir}"]) == 0
    assert [r["episode"] for r in read_metrics(run_dir)[0]] == [20, 40, 60, 80]


def _fail_commit_at(monkeypatch, fail_at):
    """Checkpointer._commit as if the write of checkpoint `fail_at` failed: no complete step of it is left, and
    orbax's error (a full disk) is raised; returns the real _commit."""
    import shutil

    real = Checkpointer._commit

    def commit(self, step, barrier_name):
        real(self, step, barrier_name)
        if step == fail_at:
            shutil.rmtree(self.directory / str(step))
            raise ValueError("RESOURCE_EXHAUSTED: Error writing leaf_00003\nmore")

    monkeypatch.setattr(Checkpointer, "_commit", commit)
    return real


@pytest.mark.parametrize("fail_at", [2, 4])
def test_a_background_checkpoint_that_cannot_be_written_is_one_line_naming_it(tmp_path, monkeypatch, capsys, fail_at):
    """checkpoint_async=true: the write of checkpoint `fail_at` (of 4) fails in the background. Its error surfaces
    at the next save (fail_at 2) or when the run closes (4, the last): one line naming that checkpoint's episode,
    exit status 5, and resume= finishes the run."""
    real = _fail_commit_at(monkeypatch, fail_at)
    run_dir = tmp_path / "full"
    common = SMALL + ["episodes=80", "checkpoint_every=20", "checkpoint_async=true"]
    assert train_mod.main(common + [f"run_dir={run_dir}"]) == train_mod.WRITE_FAILED
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and f"the checkpoint at episode {20 * fail_at} could not be written" in err, err
    assert f"the newest complete checkpoint is episode {20 * fail_at - 20}" in err and "more" not in err
    monkeypatch.setattr(Checkpointer, "_commit", real)
    assert train_mod.main([f"resume={run_dir}"]) == 0
    assert [r["episode"] for r in read_metrics(run_dir)[0]] == [20, 40, 60, 80]


@pytest.mark.parametrize("fail_at", [2, 4])
def test_a_stop_after_a_background_checkpoint_that_failed_is_the_write_failure(tmp_path, monkeypatch, capsys, fail_at):
    """SIGTERM arrives right after the asynchronous save of checkpoint `fail_at` (of 4) is handed off, and that
    write fails in the background. The stop finds no new iteration to save, yet the run does not end as a clean
    stop "at a checkpoint" (exit 4): its last checkpoint is the one that failed, so it is the write failure (exit
    5, one error line naming that checkpoint), and resume= finishes from the one before."""
    import os
    import signal

    real_save = Checkpointer.save

    def save(self, step, state, metadata, **kwargs):
        real_save(self, step, state, metadata, **kwargs)
        if step == fail_at:
            os.kill(os.getpid(), signal.SIGTERM)  # handled in this (the main) thread before the next bytecode

    monkeypatch.setattr(Checkpointer, "save", save)
    real_commit = _fail_commit_at(monkeypatch, fail_at)
    run_dir = tmp_path / "full"
    common = SMALL + ["episodes=80", "checkpoint_every=20", "checkpoint_async=true"]
    assert train_mod.main(common + [f"run_dir={run_dir}"]) == train_mod.WRITE_FAILED
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and f"the checkpoint at episode {20 * fail_at} could not be written" in err, err
    assert "at a checkpoint; continue" not in err and "more" not in err
    monkeypatch.setattr(Checkpointer, "save", real_save)
    monkeypatch.setattr(Checkpointer, "_commit", real_commit)
    assert train_mod.main([f"resume={run_dir}"]) == 0
    assert [r["episode"] for r in read_metrics(run_dir)[0]] == [20, 40, 60, 80]


@pytest.mark.parametrize(
    "scenario,overrides,random_return,threshold",
    [
        # random soft-action return per agent: simple about -35; speaker_listener (paper: -2 d^2 summed) about -67
        (
            "simple",
            ["episodes=1000", "warmup=2500", "batch_size=256", "num_envs=4", "buffer_size=100000", "log_every=100"],
            -35.0,
            -15.0,
        ),
        (
            "simple_speaker_listener",
            ["episodes=2400", "warmup=2500", "batch_size=256", "num_envs=4", "buffer_size=100000", "log_every=400"],
            -67.0,
            -45.0,
        ),
    ],
)
def test_learning_beats_a_random_policy(scenario, overrides, random_return, threshold):
    cfg = compose([f"scenario={scenario}", RECIPE] + overrides)
    tr = make_train(cfg)
    _, out = _sweep(tr, jax.vmap(jax.random.key)(jnp.arange(2)))
    reward = np.asarray(out["reward"]).mean(-1)  # [seed, iteration], mean over agents
    first, last = reward[:, 0], reward[:, -1]
    assert np.all(first < threshold), first  # the untrained policy does not already pass
    assert np.all(last > threshold), (reward, random_return)
