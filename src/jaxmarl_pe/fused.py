"""The jitted composition: environment + a learner (`jaxmarl_pe.algos.learner`) + the update schedule, fused into
jitted pure functions. The learner comes from the registry of algorithm families, and the composition uses only its
protocol (init, act, observe, update, the optional on_reset, batch_episodes): no algorithm is special-cased here, and
a replay learner keeps its replay in its own state (`RunnerState.learners`).

`make_train(config)` returns `Train(init, iteration, run)`:
* `init(key) -> RunnerState` (one seed);
* `iteration(runner, update_counts) -> (runner, metrics)`: ONE `lax.scan` over `config.iteration_steps`
  vectorized env steps; each step acts in `num_envs` envs, hands the transitions to the learner's `observe` (with
  the true next observation and terminated=False: the time limit bootstraps), resets the envs where the 25-step
  episode ends (a host-known boundary, so a real `cond`), and calls the learner's `update` with the update rounds
  that fall due (`update_counts[k]` for step k, computed on the host by `update_schedule`): after each env step,
  the rounds openai would have run by its last transition (t % update_every == 0, t >= warmup); they fall exactly
  on openai's transitions when num_envs divides update_every;
  An on-policy learner (`learner.batch_episodes` > 0: REINFORCE, Actor-Critic, TRPO, IPPO, MAPPO) keeps no
  replay: its iteration is a scan over whole batches, each a scan of 25 * batch_episodes / num_envs env steps with
  the current policy, then one `update` on the batch's items, time-major [steps, num_envs, ...];
* `run(key) -> (runner, metrics)`: every iteration in one program (`lax.scan` over iterations).
Seeds are a plain `vmap` axis over all three (no collective), so `jax.jit(jax.vmap(run))` sweeps seeds.
A learner with the `on_reset` hook draws a context for every new episode (at init and at every reset, inside the
scan; `RunnerState.context`), which the composition hands back to its `act` and `observe`: MADDPG's policy ensembles
(`good_ensemble=K`, `adversary_ensemble=K`, Sec. 4.3) draw each team's sub-policy there, and keep one replay per
sub-policy (`jaxmarl_pe.algos.replay`).
The host loop that runs these functions, and the command line, are `jaxmarl_pe.train`, which re-exports every name
here (`from jaxmarl_pe.train import make_train, update_schedule, ...`).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.learner import Learner, make_learner
from jaxmarl_pe.algos.replay import ReplayConfig
from jaxmarl_pe.config import TrainConfig
from jaxmarl_pe.envs import MAX_STEPS, make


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
            AgentSpec(
                group=gi,
                slot=k,
                obs_dim=g.obs_dim,
                chunks=chunks,
                algo=algo,
                ensemble=ensemble,
                team=g.team,
                message=g.msg,
            )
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
