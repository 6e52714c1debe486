"""Composition root and training command line: the host loop (`train`, `main`) around the jitted pure functions
of `jaxmarl_pe.fused` (env + learner + update schedule: `make_train`, `update_schedule`, `RunnerState`, `Train`, ...,
re-exported here, so `from jaxmarl_pe.train import make_train` works as before).
The host loop runs only between iterations: logging, progress, checkpoints, NaN checks, and stop requests: SIGTERM
or SIGINT ends the run after the iteration in flight, at a checkpoint, with exit status 4 (`jaxmarl_pe.stopping`),
so `resume=<dir>` loses nothing.

CLI: `python -m jaxmarl_pe.train scenario=simple_tag num_seeds=3 good=maddpg adversary=ddpg ...`;
`--help` lists every key with its default (from conf/), meaning and valid values (from its typed field,
`jaxmarl_pe.usage`), `--check` validates the overrides and the run directory and exits without compiling or
writing anything (`jaxmarl_pe.cli`). Exit statuses (`cli.ExitStatus`): 0 done, 2 bad input (a bad key, value or run
directory), 3 diverged, 4 stopped by a signal at a checkpoint, 5 a checkpoint could not be written.
A finished run ends with `jaxmarl_pe.summary`: the final evaluation beside the paper's value, a GIF, where the files
are and the commands that go further (`eval_episodes=0` and `render=false` skip its evaluation and GIF).
The seed axis goes over devices by `jaxmarl_pe.placement`. Run directories follow `jaxmarl_pe.rundir`: a fresh
run never writes into a directory that holds a run (exit status 2), and `resume=<dir>` continues one.

Resuming a run saved with `save_buffer=false` refills the replay buffer: no update round runs until
`warmup` new transitions are in it again (a note on stderr says so), so such a resume is not exact. On-policy runs
keep no replay, so their resume is exact either way.
"""

from __future__ import annotations

import json
import pathlib
import sys
import time

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe import runtime, summary
from jaxmarl_pe.algos.replay import ReplayState
from jaxmarl_pe.cli import RUNTIME_HELP, ExitStatus, check, claim_run_dir, split_runtime
from jaxmarl_pe.config import TrainConfig
from jaxmarl_pe.fused import (  # noqa: F401  (re-exported: the jitted composition's names, as before the split)
    RunnerState,
    Train,
    agent_specs,
    episode_context,
    make_act_step,
    make_train,
    total_update_rounds,
    update_schedule,
    with_context,
)
from jaxmarl_pe.placement import device_count, place
from jaxmarl_pe.rundir import run_directory, write_json_atomic
from jaxmarl_pe.stopping import StopRequest, TrainingStopped
from jaxmarl_pe.usage import help_text

STOPPED = ExitStatus.STOPPED  # a run stopped by a signal at a checkpoint (jaxmarl_pe.stopping)


class TrainingDiverged(RuntimeError):
    """A loss became NaN or inf; the last good checkpoint is kept."""


KEEP_CHECKPOINTS = 2  # the newest complete checkpoints a run keeps (a save writes one more before it drops one)
WRITE_FAILED = ExitStatus.WRITE_FAILED  # a run whose checkpoint could not be written (a full disk, say)


class CheckpointWriteFailed(RuntimeError):
    """A checkpoint could not be written; the newest complete one is kept, and `resume=` continues from it."""


def seed_keys(config: TrainConfig):
    """[num_seeds] PRNG keys: run k uses jax.random.key(seed + k), the key it would have in any other sweep.

    What that gives, on one machine and compile: a seed's run is bit for bit the same whatever other seeds share
    its device (tests/test_train.py), and the same seeds per device give the same bits on any number of devices
    or processes (devices=2 num_seeds=4 is devices=1 num_seeds=2 run for seeds 0-1, then 2-3: tests/test_scale.py).
    With another number of seeds per device (one alone among them), XLA batches the matmuls otherwise: the runs
    agree only to float32 rounding (tests/test_train.py), and the updates then amplify the difference until the
    runs part.
    """
    return jax.vmap(jax.random.key)(jnp.arange(config.seed, config.seed + config.num_seeds))


def iteration_log(train: Train, out, num_updates_before) -> dict:
    """Host-side flat metrics dict {name: [S] or [S, k]} from one iteration's outputs."""
    env = train.env
    reward = np.asarray(out["reward"])  # [S, A]
    logs = {f"episode/reward/{a}": reward[:, i] for i, a in enumerate(env.agents)}
    for team in ("good", "adversary"):
        idx = [i for g in env.groups if g.team == team for i in range(g.start, g.start + g.num)]
        if idx:
            logs[f"episode/reward/{team}"] = reward[:, idx].mean(1)
    logs["episode/reward/total"] = reward.sum(1)  # openai train.py's logged quantity (sum over agents)
    for name, value in out["metrics"].items():
        logs[f"episode/{name}"] = np.asarray(value)
    n = np.asarray(out["num_updates"])
    if n.max() > 0:
        for name, value in out["loss"].items():
            per_agent = np.asarray(value) / n[:, None]
            for i, a in enumerate(env.agents):
                logs[f"train/{name}/{a}"] = per_agent[:, i]
    logs["train/update_rounds"] = np.asarray(num_updates_before) + n
    return logs


def check_finite(out) -> None:
    """Raise TrainingDiverged when any loss of this iteration is not finite."""
    bad = [k for k, v in out["loss"].items() if not np.all(np.isfinite(np.asarray(v)))]
    if bad:
        raise TrainingDiverged(f"non-finite {bad} in this iteration; stopping. The last complete checkpoint is kept.")


REPLAY = "learners.replay"  # where a replay learner's replay lies in a RunnerState (`Checkpointer.restore(skip=)`)


def legacy_path(path: str) -> str:
    """A leaf path of a RunnerState saved before the learners held their replay (101c333) in today's layout:
    `.learners<rest>` -> `.learners.agents<rest>`, `.buffer<rest>` -> `.learners.replay<rest>`, `.policy_index`
    -> `.context`; other paths as they are. `Checkpointer.restore(legacy=)` uses it when the saved paths do not
    match, so the runs of earlier versions still evaluate and resume."""
    for old, new in ((".learners", ".learners.agents"), (".buffer", ".learners.replay"), (".policy_index", ".context")):
        if path == old or path.startswith((old + ".", old + "[")):
            return new + path[len(old) :]
    return path


def with_replay(runner, replay):
    """`runner` with a replay learner's replay set to `replay` (None: left out); a learner without one as it is."""
    if not isinstance(runner.learners, ReplayState):
        return runner
    return runner.replace(learners=runner.learners.replace(replay=replay))


def checkpoint_state(runner, keep_replay: bool):
    """What a checkpoint of `runner` holds: all of it, or without the learner's replay (`REPLAY` set to None)
    unless `keep_replay` (a run's `save_buffer`). Also the restore target of such a checkpoint."""
    return runner if keep_replay else with_replay(runner, None)


def _abstract(leaf):
    """A jax array's shape, dtype and sharding (a restore target that holds no memory); other leaves as they are."""
    return jax.ShapeDtypeStruct(leaf.shape, leaf.dtype, sharding=leaf.sharding) if isinstance(leaf, jax.Array) else leaf


def train(config: TrainConfig, run_dir: pathlib.Path | None = None) -> pathlib.Path:
    """Run the host loop for `config`; returns the run directory.

    run_dir: where to write, as `run_directory(config)` gave it (default: computed here, which refuses a
    fresh run into a directory that holds one). Under jax.distributed every process runs this, after `main`
    had process 0 check the directory before `jax.distributed.initialize`; process 0 alone writes the config,
    logs and plots, all of them take part in the checkpoints (each saves and restores its own shard of the seeds).
    """
    from jaxmarl_pe.checkpoint import Checkpointer
    from jaxmarl_pe.logger import RunLogger

    count = device_count(config)  # bad device counts stop here, before anything is written or compiled
    lead = jax.process_index() == 0
    run_dir = run_directory(config) if run_dir is None else pathlib.Path(run_dir)
    # SIGTERM/SIGINT from here on: a checkpoint at the next iteration boundary, then TrainingStopped
    stop = StopRequest(enabled=jax.process_count() == 1).install()
    pending = None  # the iteration of an asynchronous save not yet known to be written

    def write_failed(it: int, err: Exception) -> CheckpointWriteFailed:
        """The one-line error of checkpoint `it`, whose write raised `err`."""
        newest = ckpt.latest_step()
        reason = (str(err).strip().splitlines() or [type(err).__name__])[0][:240]
        return CheckpointWriteFailed(
            f"the checkpoint at episode {it * config.iteration_episodes} could not be written in "
            f"{run_dir / 'checkpoints'} ({type(err).__name__}: {reason}); "
            + (
                f"the newest complete checkpoint is episode {newest * config.iteration_episodes}: free "
                f"space (a full disk, say), then resume={run_dir}"
                if newest is not None
                else "no checkpoint of this run is complete"
            )
        )

    def finish_pending() -> None:
        """Wait for an asynchronous save; its error (raised by orbax in the background) as CheckpointWriteFailed."""
        nonlocal pending
        try:
            ckpt.wait_until_finished()
        except Exception as err:  # noqa: BLE001  (orbax reports a full disk as ValueError RESOURCE_EXHAUSTED)
            raise write_failed(pending, err) from err
        finally:
            pending = None

    ckpt = log = in_flight = None
    try:
        if lead:
            run_dir.mkdir(parents=True, exist_ok=True)
            write_json_atomic(run_dir / "config.json", config.to_dict())
        tr = make_train(config)
        placed = place(tr, count)
        runner = placed.init(placed.seeds)
        ckpt = Checkpointer(run_dir / "checkpoints", max_to_keep=KEEP_CHECKPOINTS)
        start, warmup, saved = 0, config.warmup, None  # saved: the iteration of the newest checkpoint
        steps = config.iteration_steps
        if config.resume and ckpt.latest_step() is not None:
            # An abstract target (shapes, dtypes, shardings) and the fresh state dropped before the read, so the
            # restore holds one replay buffer, not the fresh one beside the restored one for the rest of the run.
            target = jax.tree.map(_abstract, checkpoint_state(runner, config.save_buffer))
            kept = None if config.save_buffer else getattr(runner.learners, "replay", None)
            del runner
            restored, meta = ckpt.restore(target, legacy=legacy_path)
            runner = restored if config.save_buffer else with_replay(restored, kept)
            start = saved = int(meta["iteration"])
            if not config.save_buffer and not config.batch_episodes:  # on-policy learners keep no replay
                warmup = start * steps * config.num_envs + config.warmup  # refill the empty buffer first
                if lead:
                    print(
                        f"note: {run_dir} was saved without its replay buffer (save_buffer=false): updates pause "
                        f"until the buffer holds warmup={config.warmup} new transitions again (not an exact resume)",
                        file=sys.stderr,
                    )
        seeds = list(range(config.seed, config.seed + config.num_seeds))
        # resume= of a run with no checkpoint yet starts it again in place (episode 0: earlier rows are dropped)
        resumed_at = start * config.iteration_episodes if config.resume else None
        log = (
            RunLogger(
                run_dir,
                config.num_seeds,
                seeds,
                config.episodes,
                tensorboard=config.tensorboard,
                progress=config.progress,
                resume_from_episode=resumed_at,
            )
            if lead
            else None
        )
        every = max(1, round(config.checkpoint_every / config.iteration_episodes))

        def save(it: int, wait: bool) -> None:
            nonlocal pending
            meta = {
                "iteration": it,
                "episode": it * config.iteration_episodes,
                "config": json.loads(json.dumps(config.to_dict())),
            }
            finish_pending()  # a failed background write is named as its own checkpoint, not this one
            # checkpoint_async: the arrays are copied, then written in the background while training goes on;
            # otherwise training waits for the write, and no second copy of the state (its replay) is made
            try:
                ckpt.save(it, checkpoint_state(runner, config.save_buffer), meta, wait=wait)
            except Exception as err:  # noqa: BLE001
                raise write_failed(it, err) from err
            pending = None if wait else it

        def stopped(it: int) -> TrainingStopped:
            """The stop at iteration boundary `it`, after a checkpoint there (none when nothing was trained)."""
            if it == 0:
                return TrainingStopped(
                    f"stopped by {stop.signal} before the first iteration: nothing was trained or saved in {run_dir}"
                )
            finish_pending()  # a background write of `saved` that failed is the error, not a clean stop
            if saved != it:
                save(it, wait=True)
            return TrainingStopped(
                f"stopped by {stop.signal} after episode {it * config.iteration_episodes} of "
                f"{config.episodes}, at a checkpoint; continue with resume={run_dir}"
            )

        for it in range(start, config.num_iterations):
            if stop.signal:  # requested before this iteration began (during the set-up or a save)
                raise stopped(it)
            counts = update_schedule(config, it * steps * config.num_envs, steps, warmup)
            before = placed.gather(runner.updates)
            tic = time.perf_counter()
            runner, out = placed.iteration(runner, counts)
            out = placed.gather(out)
            sps = steps * config.num_envs * config.num_seeds / (time.perf_counter() - tic)
            check_finite(out)
            episode = (it + 1) * config.iteration_episodes
            if lead:
                logs = iteration_log(tr, out, before)
                logs["perf/env_steps_per_s"] = np.full((config.num_seeds,), sps)
                log.log(episode, logs, sps)
            requested = stop.signal  # read once: the save below and the stop agree
            if (it + 1) % every == 0 or it + 1 == config.num_iterations or requested:
                save(it + 1, wait=not config.checkpoint_async or bool(requested))
                saved = it + 1
            if requested:
                raise stopped(it + 1)
        if stop.signal:  # during the last iteration: the run is complete, but its caller asked to stop
            raise stopped(config.num_iterations)
    except BaseException as err:  # kept for the finally below: a write failure found there goes beside it
        in_flight = err
        raise
    finally:
        if log is not None:
            log.close()
        if ckpt is not None:
            failed = None
            try:
                finish_pending()  # the handlers stay until a background save is written
            except CheckpointWriteFailed as err:
                failed = err
            ckpt.close()
            if failed is not None:
                if in_flight is None:
                    raise failed
                print("error: " + " ".join(str(failed).split()), file=sys.stderr)  # beside the error in flight
        stop.restore()
    return run_dir


def main(argv: list[str] | None = None) -> int:
    """CLI entry point; returns the exit status, a `cli.ExitStatus`: OK done, BAD_INPUT a bad config or run
    directory, DIVERGED, STOPPED (SIGTERM or SIGINT ended the run at a checkpoint, after the iteration in
    flight; `resume=<dir>` continues it), WRITE_FAILED (a checkpoint could not be written; `resume=<dir>`
    continues from the newest complete one).

    `--help` prints every key (OK); `--check` runs `check` and prints the resolved config and directory (OK or
    BAD_INPUT).
    """
    argv = sys.argv[1:] if argv is None else argv
    if "--help" in argv or "-h" in argv:
        print(help_text(RUNTIME_HELP))
        return ExitStatus.OK
    dry = "--check" in argv
    argv = [a for a in argv if a != "--check"]
    try:
        config = check(argv)
        _, runtime = split_runtime(argv)
        run_dir = claim_run_dir(config, runtime)
        if dry:
            print(json.dumps({"config": config.to_dict(), "run_dir": str(run_dir)}, indent=2, default=list))
            return ExitStatus.OK
        if runtime:
            jax.distributed.initialize(
                coordinator_address=runtime["coordinator"],
                num_processes=runtime["num_processes"],
                process_id=runtime["process_id"],
            )
        device_count(config)
    except ValueError as err:
        print("error: " + " ".join(str(err).split()), file=sys.stderr)
        return ExitStatus.BAD_INPUT
    try:
        run_dir = train(config, run_dir)
    except TrainingDiverged as err:
        print("error: " + " ".join(str(err).split()), file=sys.stderr)
        return ExitStatus.DIVERGED
    except TrainingStopped as err:
        print(str(err), file=sys.stderr)
        return ExitStatus.STOPPED
    except CheckpointWriteFailed as err:
        print("error: " + " ".join(str(err).split()), file=sys.stderr)
        return ExitStatus.WRITE_FAILED
    if jax.process_count() > 1:  # each process holds its shard of the seeds: evaluate the run afterwards
        if jax.process_index() == 0:
            print(f"run directory: {run_dir}\n  evaluate:    python -m jaxmarl_pe.evaluate run={run_dir}")
        return ExitStatus.OK
    # The end-of-run summary, after the checkpoints are written: a failure in it is one line, and the run exits 0.
    print("\n".join(summary.finish(run_dir, config)), flush=True)
    return ExitStatus.OK


if __name__ == "__main__":
    runtime.apply_defaults()  # the command line's XLA defaults, before any JAX computation (jaxmarl_pe.runtime)
    raise SystemExit(main())
