"""Composition root: environment + a learner (`jaxmarl_pe.algos.learner`) + the update schedule, fused into jitted
pure functions. The learner comes from the registry of algorithm families, and the trainer uses only its protocol
(init, act, observe, update, the optional on_reset, batch_episodes): no algorithm is special-cased here, and a
replay learner keeps its replay in its own state (`RunnerState.learners`).

`make_train(config)` returns `Train(init, iteration, run)`:
* `init(key) -> RunnerState` (one seed);
* `iteration(runner, update_counts) -> (runner, metrics)`: ONE `lax.scan` over `config.iteration_steps`
  vectorized env steps; each step acts in `num_envs` envs, hands the transitions to the learner's `observe` (with
  the true next observation and terminated=False: the time limit bootstraps), resets the envs where the 25-step
  episode ends (a host-known boundary, so a real `cond`), and calls the learner's `update` with the update rounds
  that fall due (`update_counts[k]` for step k, computed on the host by `update_schedule` so that updates happen
  exactly at openai's transitions t % update_every == 0, t >= warmup, for any num_envs);
  An on-policy learner (`learner.batch_episodes` > 0: REINFORCE, Actor-Critic, TRPO, IPPO, MAPPO) keeps no
  replay: its iteration is a scan over whole batches, each a scan of 25 * batch_episodes / num_envs env steps with
  the current policy, then one `update` on the batch's items, time-major [steps, num_envs, ...];
* `run(key) -> (runner, metrics)`: every iteration in one program (`lax.scan` over iterations).
Seeds are a plain `vmap` axis over all three (no collective), so `jax.jit(jax.vmap(run))` sweeps seeds.
A learner with the `on_reset` hook draws a context for every new episode (at init and at every reset, inside the
scan; `RunnerState.context`), which the trainer hands back to its `act` and `observe`: MADDPG's policy ensembles
(`good_ensemble=K`, `adversary_ensemble=K`, Sec. 4.3) draw each team's sub-policy there, and keep one replay per
sub-policy (`jaxmarl_pe.algos.replay`).
The host loop (`main`) runs only between iterations: logging, progress, checkpoints, NaN checks, and stop
requests: SIGTERM or SIGINT ends the run after the iteration in flight, at a checkpoint, with exit status 4
(`jaxmarl_pe.stopping`), so `resume=<dir>` loses nothing.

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

import dataclasses
import json
import pathlib
import sys
import time
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxmarl_pe import runtime, summary
from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.learner import Learner, make_learner
from jaxmarl_pe.algos.replay import ReplayConfig, ReplayState
from jaxmarl_pe.cli import RUNTIME_HELP, ExitStatus, check, claim_run_dir, split_runtime
from jaxmarl_pe.config import TrainConfig
from jaxmarl_pe.envs import MAX_STEPS, make
from jaxmarl_pe.placement import device_count, place
from jaxmarl_pe.rundir import run_directory, write_json_atomic
from jaxmarl_pe.stopping import StopRequest, TrainingStopped
from jaxmarl_pe.usage import help_text


@struct.dataclass
class RunnerState:
    """Everything one seed's run carries between env steps."""

    learners: object  # the learner's whole state (`learner.init`): a replay learner's holds its replay
    env_state: object  # envs.State with leading [num_envs] axis
    obs: tuple  # per group [num_envs, n_g, obs_dim]
    key: jax.Array  # PRNG key
    t: jax.Array  # [] int32 transitions collected so far
    updates: jax.Array  # [] int32 update rounds done so far
    context: object = None  # the learner's `on_reset` context of the episodes in flight (None without the hook)


@dataclasses.dataclass(frozen=True)
class Train:
    init: Callable
    init_learners: Callable
    iteration: Callable
    run: Callable
    env: object
    learner: Learner
    config: TrainConfig


def agent_specs(env, config: TrainConfig) -> tuple[AgentSpec, ...]:
    """One AgentSpec per agent in env.agents order; the algorithm is chosen per team."""
    specs = []
    for gi, g in enumerate(env.groups):
        chunks = ((5,) if g.move else ()) + ((g.msg,) if g.msg else ())
        algo = config.good if g.team == "good" else config.adversary
        ensemble = config.good_ensemble if g.team == "good" else config.adversary_ensemble
        specs += [
            AgentSpec(group=gi, slot=k, obs_dim=g.obs_dim, chunks=chunks, algo=algo, ensemble=ensemble, team=g.team)
            for k in range(g.num)
        ]
    return tuple(specs)


def update_schedule(config: TrainConfig, t0: int, steps: int, warmup: int | None = None) -> np.ndarray:
    """Update rounds due after each of `steps` env steps starting at transition t0: int32 [steps].

    openai updates after transition t when t % update_every == 0 and t >= warmup; with num_envs
    transitions per env step, every round that falls in (t_before, t_after] runs after that step.
    warmup: the first transition that may update (default config.warmup; a resume without the saved
    buffer passes its start + config.warmup, so the buffer refills first).
    """
    u, e = config.update_every, config.num_envs
    first = -(-(config.warmup if warmup is None else warmup) // u)  # index of the first due multiple of update_every
    t = t0 + e * np.arange(steps + 1, dtype=np.int64)
    due = np.maximum(t // u - first + 1, 0)
    return np.diff(due).astype(np.int32)


def total_update_rounds(config: TrainConfig) -> int:
    """Update rounds of a whole run: the multiples of update_every in [warmup, episodes * 25]."""
    return int(update_schedule(config, 0, config.num_iterations * config.iteration_steps).sum())


def with_context(learner, context) -> dict:
    """The context keyword of `act` and `observe`: {"context": context} for a learner with `on_reset`, else {}."""
    return {"context": context} if hasattr(learner, "on_reset") else {}


def episode_context(learner, key, learners, n: int):
    """The learner's `on_reset` context of n new episodes, from fold_in(key, 1) (a key of its own); None without."""
    return learner.on_reset(jax.random.fold_in(key, 1), learners, n) if hasattr(learner, "on_reset") else None


def make_act_step(env, learner, num_envs: int) -> Callable:
    """One vectorized env step of `learner` in `num_envs` envs of `env`: act_step(runner, episode_end) below."""
    float_dtype = jax.dtypes.canonicalize_dtype(jnp.float64)  # float32 unless jax_enable_x64
    reset_batch, step_batch = jax.vmap(env.reset_arrays), jax.vmap(env.step_env)

    def act_step(runner: RunnerState, episode_end):
        """Act in every env, step them, reset where the episode ends. -> (runner, item, stats, learn key)."""
        key, k_act, k_env, k_learn = jax.random.split(runner.key, 4)
        actions = learner.act(k_act, runner.learners, runner.obs, **with_context(learner, runner.context))
        next_obs, env_state, rewards, metrics = step_batch(runner.env_state, actions)

        # All envs run in lockstep and MPE has only the 25-step time limit, so the host knows when episodes
        # end: a real `cond` on that (unbatched) flag resets only then, even under the seed vmap, where a
        # per-env done would turn the reset into a select evaluated at every step. The next episodes'
        # context (the learner's `on_reset`) is drawn there too.
        def reset(s):
            return reset_batch(jax.random.split(k_env, num_envs)) + (
                episode_context(learner, k_env, runner.learners, num_envs),
            )

        obs, env_state, context = jax.lax.cond(episode_end, reset, lambda s: (next_obs, s, runner.context), env_state)
        item = {
            "obs": runner.obs,
            "act": actions,
            "rew": rewards,
            "next_obs": next_obs,
            "terminated": jnp.zeros((num_envs,), bool),  # MPE never terminates: truncation bootstraps
            "last": jnp.full((num_envs,), episode_end),  # the step ended its episode (the time limit)
        }
        stats = {
            "reward": jnp.concatenate([r.sum(0) for r in rewards]),
            "metrics": jax.tree.map(lambda x: x.astype(float_dtype).mean(0), metrics),
        }
        runner = runner.replace(env_state=env_state, obs=obs, key=key, t=runner.t + num_envs, context=context)
        return runner, item, stats, k_learn

    return act_step


def make_train(config: TrainConfig) -> Train:
    """Build the env and learner for `config` and return its jittable pure functions."""
    env = make(config.scenario, variant=config.variant, **config.env)
    replay = ReplayConfig(buffer_size=config.buffer_size, batch_size=config.batch_size)
    specs = agent_specs(env, config)
    learner = make_learner(specs, config.learner, total_rounds=total_update_rounds(config), replay=replay)
    num_envs, steps = config.num_envs, config.iteration_steps
    reset_batch, act_step = jax.vmap(env.reset_arrays), make_act_step(env, learner, num_envs)
    on_policy = learner.batch_episodes > 0  # no replay: whole batches of episodes, one update each
    batch_steps = learner.batch_episodes // num_envs * MAX_STEPS if on_policy else 0

    def init_learners(key):
        """The learners of `init(key)` alone (their own program: see `place`)."""
        return learner.init(jax.random.split(key, 3)[0])

    def init(key, learners=None) -> RunnerState:
        """A fresh RunnerState from `key`; `learners` may be passed in, precomputed by `init_learners(key)`."""
        _, k_env, k_run = jax.random.split(key, 3)
        obs, env_state = reset_batch(jax.random.split(k_env, num_envs))
        learners = init_learners(key) if learners is None else learners
        zero = jnp.zeros((), jnp.int32)
        context = episode_context(learner, k_env, learners, num_envs)
        return RunnerState(learners, env_state, obs, k_run, zero, zero, context=context)

    def env_step(runner: RunnerState, xs):
        """A replay learner's env step: act, hand the transitions to the learner, run the rounds that fall due."""
        n_updates, episode_end = xs
        acted = runner.context  # the context of the episodes that acted in this step
        runner, item, stats, k_learn = act_step(runner, episode_end)
        learners = learner.observe(runner.learners, item, **with_context(learner, acted))
        learners, loss_sum = learner.update(k_learn, learners, runner.updates, n_updates)
        runner = runner.replace(learners=learners, updates=runner.updates + n_updates)
        return runner, dict(stats, loss=loss_sum, num_updates=n_updates)

    def batch_step(runner: RunnerState, _):
        """An on-policy learner's batch: collect `batch_episodes` whole episodes with the current policy (one
        scan), then one update on them, time-major [batch_steps, num_envs, ...]."""

        def collect(r, episode_end):
            r, item, stats, _ = act_step(r, episode_end)
            return r, (item, stats)

        ends = jnp.asarray((np.arange(batch_steps) + 1) % MAX_STEPS == 0)
        runner, (items, stats) = jax.lax.scan(collect, runner, ends)
        key, k_learn = jax.random.split(runner.key)
        learners, m = learner.update(k_learn, runner.learners, items, runner.updates)
        runner = runner.replace(learners=learners, key=key, updates=runner.updates + 1)
        return runner, {
            "reward": stats["reward"].sum(0),
            "metrics": jax.tree.map(lambda x: x.mean(0), stats["metrics"]),
            "loss": m,
            "num_updates": jnp.ones((), jnp.int32),
        }

    episode_ends = jnp.asarray((np.arange(steps) + 1) % MAX_STEPS == 0)  # iterations hold whole episodes

    def iteration(runner: RunnerState, update_counts):
        """update_counts: int32 [iteration_steps] -> (runner, per-iteration metrics). An on-policy learner's
        iteration is a scan over its whole batches (update_counts unused)."""
        if on_policy:
            runner, stats = jax.lax.scan(batch_step, runner, None, length=steps // batch_steps)
        else:
            runner, stats = jax.lax.scan(env_step, runner, (update_counts, episode_ends))
        episodes = steps * num_envs / MAX_STEPS
        out = {
            "reward": stats["reward"].sum(0) / episodes,  # mean episode return per agent [A]
            "metrics": jax.tree.map(lambda x: x.mean(0), stats["metrics"]),  # per-step mean
            "loss": jax.tree.map(lambda x: x.sum(0), stats["loss"]),
            "num_updates": stats["num_updates"].sum(),
        }
        return runner, out

    def run(key, learners=None):
        """The whole run in one scan of iterations: (final RunnerState, metrics [num_iterations, ...]).

        learners: optional, `init_learners(key)` computed beforehand (as its own program it compiles faster
        with INIT_COMPILER_OPTIONS; see `place`); the result is the same either way.
        """
        counts = np.stack([update_schedule(config, i * steps * num_envs, steps) for i in range(config.num_iterations)])
        return jax.lax.scan(iteration, init(key, learners), jnp.asarray(counts))

    return Train(init, init_learners, iteration, run, env, learner, config)


# ---------------------------------------------------------------------------------------------------
# Host side: run directory, logging, checkpoints.
# ---------------------------------------------------------------------------------------------------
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
            restored, meta = ckpt.restore(target)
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
