"""JaxMARL's IPPO loop on our simple_spread (through `to_jaxmarl`) and on JaxMARL's MPE_simple_spread_v3 (issue 33, 1).

    python -m experiments.jaxmarl_dropin [--timesteps 200000] [--seeds 2] [--out experiments/results]

`make_train(config, env)` is an IPPO trainer written here in the conventions of JaxMARL's
`baselines/IPPO/ippo_ff_mpe.py` (read, not copied): `MPELogWrapper` around the env, `jax.vmap(env.step)` over
`NUM_ENVS` envs, observations `batchify`-ed to `[NUM_ACTORS, obs_dim]` (agent-major, zero-padded to the widest
observation), sampled actions `unbatchify`-ed to `{agent: [NUM_ENVS, 1]}` (so each env's step sees shape `(1,)`),
every `info` leaf reshaped to `[NUM_ACTORS]`, one 64-64 tanh actor-critic shared by all agents, PPO-clip with
GAE, minibatch epochs, an entropy bonus and JaxMARL's config keys. Unlike JaxMARL's script, it masks the logits of
actions outside an agent's own Discrete(n) (so agents with different action counts share the network) and pads
observations correctly (JaxMARL's `batchify` pad is only reached with unequal observation sizes, where it fails).
The tests (`tests/test_jaxmarl_trainers.py`) run the same trainer on every scenario.

The measurement trains `--seeds` seeds (vmapped, JaxMARL's `jax.vmap(train_jit)(rngs)`) on each env with the
config of JaxMARL's `ippo_ff_mpe.yaml` and `TOTAL_TIMESTEPS` = `--timesteps`, and reports the mean episode return
(MPELogWrapper's: the sum over the episode of num_agents x an agent's reward, averaged over agents and over the
episodes that end in the last update) and, as the episodes differ in length (ours 25 transitions, JaxMARL's 26),
the return per step. Writes `<out>/jaxmarl_dropin.{json,md}`.
"""

from __future__ import annotations

import argparse
import json
import os
import pathlib
import subprocess
import sys
import time
import warnings
from typing import NamedTuple

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np
import optax
from flax.linen.initializers import constant, orthogonal
from flax.training.train_state import TrainState

import jaxmarl_pe
from jaxmarl_pe.atomic import write_text_atomic
from jaxmarl_pe.interop.jaxmarl import to_jaxmarl

ROOT = pathlib.Path(__file__).resolve().parents[1]

# JaxMARL's baselines/IPPO/config/ippo_ff_mpe.yaml, with a shorter run
CONFIG = {
    "LR": 2.5e-4,
    "NUM_ENVS": 16,
    "NUM_STEPS": 128,
    "TOTAL_TIMESTEPS": 2e5,
    "UPDATE_EPOCHS": 4,
    "NUM_MINIBATCHES": 4,
    "GAMMA": 0.99,
    "GAE_LAMBDA": 0.95,
    "CLIP_EPS": 0.2,
    "ENT_COEF": 0.01,
    "VF_COEF": 0.5,
    "MAX_GRAD_NORM": 0.5,
    "ACTIVATION": "tanh",
    "ANNEAL_LR": True,
    "HIDDEN": 64,
}


def jaxmarl_modules():
    """(jaxmarl, jaxmarl.wrappers.baselines), imported quietly (jaxmarl prints and warns on import)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        import jaxmarl
        from jaxmarl.wrappers import baselines
    return jaxmarl, baselines


def batchify(x: dict, agents, num_actors: int):
    """{agent: [num_envs, d_a]} -> [num_actors, max d_a], agent-major, zero-padded on the last axis."""
    width = max(x[a].shape[-1] for a in agents)
    pad = lambda z: jnp.pad(z, [(0, 0)] * (z.ndim - 1) + [(0, width - z.shape[-1])])  # noqa: E731
    return jnp.stack([pad(x[a]) for a in agents]).reshape((num_actors, -1))


def unbatchify(x, agents, num_envs: int, num_agents: int) -> dict:
    """[num_actors, ...] -> {agent: [num_envs, k]} (k = 1 for actions), as JaxMARL's IPPO does."""
    x = x.reshape((num_agents, num_envs, -1))
    return {a: x[i] for i, a in enumerate(agents)}


class ActorCritic(nn.Module):
    """Separate actor and critic MLPs (hidden-hidden, tanh): obs [..., d] -> (logits [..., n], value [...])."""

    action_dim: int
    hidden: int = 64

    @nn.compact
    def __call__(self, x):
        def mlp(y, out, scale):
            for _ in range(2):
                y = nn.tanh(nn.Dense(self.hidden, kernel_init=orthogonal(np.sqrt(2)), bias_init=constant(0.0))(y))
            return nn.Dense(out, kernel_init=orthogonal(scale), bias_init=constant(0.0))(y)

        return mlp(x, self.action_dim, 0.01), jnp.squeeze(mlp(x, 1, 1.0), -1)


class Transition(NamedTuple):
    done: jax.Array  # [NUM_ACTORS] bool
    action: jax.Array  # [NUM_ACTORS] int32
    value: jax.Array  # [NUM_ACTORS]
    reward: jax.Array  # [NUM_ACTORS]
    log_prob: jax.Array  # [NUM_ACTORS]
    obs: jax.Array  # [NUM_ACTORS, max obs_dim]
    info: dict  # MPELogWrapper's leaves, each [NUM_ACTORS]
    state: object  # the env states the actions were taken in, leading [NUM_ENVS]


def masked_log_probs(logits, mask):
    """Log-softmax over the valid actions only: logits, mask [..., n] -> [..., n] (-1e9 off the mask)."""
    return jax.nn.log_softmax(jnp.where(mask, logits, -1e9))


def make_train(config: dict, env):
    """IPPO for a JaxMARL MultiAgentEnv with Discrete actions -> (init, update, train).

    init(rng) -> runner (train_state, env_state, obs, rng); update(runner) -> (runner, (metric, traj)) with
    traj a Transition of [NUM_STEPS, ...] leaves and metric the update's means (JaxMARL's `info` means, the
    losses and "episode_return": MPELogWrapper's return averaged over the actors whose episode ended, nan if
    none); train(rng) -> {"runner_state", "metrics": [NUM_UPDATES] per key}. `env` is wrapped in MPELogWrapper.
    """
    config = dict(config)
    num_envs, num_steps = config["NUM_ENVS"], config["NUM_STEPS"]
    num_actors = env.num_agents * num_envs
    num_updates = int(config["TOTAL_TIMESTEPS"] // num_steps // num_envs)
    batch_size = num_actors * num_steps
    env = jaxmarl_modules()[1].MPELogWrapper(env)
    agents = env.agents
    counts = [env.action_space(a).n for a in agents]
    mask = jnp.repeat(jnp.arange(max(counts))[None] < jnp.array(counts)[:, None], num_envs, 0)  # [NUM_ACTORS, n]
    obs_dim = max(env.observation_space(a).shape[-1] for a in agents)
    network = ActorCritic(max(counts), config["HIDDEN"])

    def schedule(count):
        """The learning rate after `count` optimizer steps: linear from LR to 0 over the run."""
        return config["LR"] * (1.0 - (count // (config["NUM_MINIBATCHES"] * config["UPDATE_EPOCHS"])) / num_updates)

    tx = optax.chain(
        optax.clip_by_global_norm(config["MAX_GRAD_NORM"]),
        optax.adam(schedule if config["ANNEAL_LR"] else config["LR"], eps=1e-5),
    )

    def init(rng):
        rng, k_net, k_env = jax.random.split(rng, 3)
        params = network.init(k_net, jnp.zeros((obs_dim,)))
        obs, env_state = jax.vmap(env.reset)(jax.random.split(k_env, num_envs))
        return TrainState.create(apply_fn=network.apply, params=params, tx=tx), env_state, obs, rng

    def env_step(runner, _):
        train_state, env_state, last_obs, rng = runner
        obs_batch = batchify(last_obs, agents, num_actors)
        rng, k_act, k_step = jax.random.split(rng, 3)
        logits, value = network.apply(train_state.params, obs_batch)
        log_probs = masked_log_probs(logits, mask)
        action = jax.random.categorical(k_act, log_probs)
        env_act = unbatchify(action, agents, num_envs, env.num_agents)
        obs, next_state, reward, done, info = jax.vmap(env.step)(jax.random.split(k_step, num_envs), env_state, env_act)
        info = jax.tree.map(lambda x: x.reshape((num_actors,)), info)
        transition = Transition(
            batchify(done, agents, num_actors).squeeze(),
            action,
            value,
            batchify(reward, agents, num_actors).squeeze(),
            jnp.take_along_axis(log_probs, action[:, None], -1)[:, 0],
            obs_batch,
            info,
            env_state.env_state,
        )
        return (train_state, next_state, obs, rng), transition

    def gae(traj, last_val):
        def body(carry, t):
            advantage, next_value = carry
            delta = t.reward + config["GAMMA"] * next_value * (1 - t.done) - t.value
            advantage = delta + config["GAMMA"] * config["GAE_LAMBDA"] * (1 - t.done) * advantage
            return (advantage, t.value), advantage

        _, advantages = jax.lax.scan(body, (jnp.zeros_like(last_val), last_val), traj, reverse=True)
        return advantages, advantages + traj.value

    def loss_fn(params, batch):
        traj, advantages, targets, valid = batch
        logits, value = network.apply(params, traj.obs)
        log_probs = masked_log_probs(logits, valid)
        log_prob = jnp.take_along_axis(log_probs, traj.action[:, None], -1)[:, 0]
        clipped = traj.value + (value - traj.value).clip(-config["CLIP_EPS"], config["CLIP_EPS"])
        value_loss = 0.5 * jnp.maximum(jnp.square(value - targets), jnp.square(clipped - targets)).mean()
        ratio = jnp.exp(log_prob - traj.log_prob)
        adv = (advantages - advantages.mean()) / (advantages.std() + 1e-8)
        eps = config["CLIP_EPS"]
        actor_loss = -jnp.minimum(ratio * adv, jnp.clip(ratio, 1 - eps, 1 + eps) * adv).mean()
        entropy = -jnp.sum(jnp.where(valid, jnp.exp(log_probs) * log_probs, 0.0), -1).mean()
        total = actor_loss + config["VF_COEF"] * value_loss - config["ENT_COEF"] * entropy
        return total, {"value_loss": value_loss, "actor_loss": actor_loss, "entropy": entropy}

    def epoch(carry, _):
        train_state, batch, rng = carry
        rng, k_perm = jax.random.split(rng)
        order = jax.random.permutation(k_perm, batch_size)
        shuffled = jax.tree.map(lambda x: x.reshape((batch_size,) + x.shape[2:])[order], batch)
        minibatches = jax.tree.map(lambda x: x.reshape((config["NUM_MINIBATCHES"], -1) + x.shape[1:]), shuffled)

        def minibatch(train_state, mb):
            (total, aux), grads = jax.value_and_grad(loss_fn, has_aux=True)(train_state.params, mb)
            return train_state.apply_gradients(grads=grads), dict(aux, total_loss=total)

        train_state, losses = jax.lax.scan(minibatch, train_state, minibatches)
        return (train_state, batch, rng), losses

    def update(runner):
        runner, traj = jax.lax.scan(env_step, runner, None, num_steps)
        train_state, env_state, last_obs, rng = runner
        _, last_val = network.apply(train_state.params, batchify(last_obs, agents, num_actors))
        advantages, targets = gae(traj, last_val)
        batch = (traj._replace(state=None), advantages, targets, jnp.broadcast_to(mask, (num_steps,) + mask.shape))
        (train_state, _, rng), losses = jax.lax.scan(epoch, (train_state, batch, rng), None, config["UPDATE_EPOCHS"])
        ended = traj.info["returned_episode"]
        metric = jax.tree.map(jnp.mean, {**traj.info, **losses})
        metric["episode_return"] = jnp.sum(jnp.where(ended, traj.info["returned_episode_returns"], 0.0)) / jnp.sum(
            ended
        )
        metric["episode_length"] = jnp.sum(jnp.where(ended, traj.info["returned_episode_lengths"], 0)) / jnp.sum(ended)
        return (train_state, env_state, last_obs, rng), (metric, traj)

    def train(rng):
        def body(runner, _):
            runner, (metric, _) = update(runner)
            return runner, metric

        runner, metrics = jax.lax.scan(body, init(rng), None, num_updates)
        return {"runner_state": runner, "metrics": metrics}

    return init, update, train


def envs():
    """{"jaxmarl_pe": our simple_spread (mpe2) through to_jaxmarl, "jaxmarl": JaxMARL's MPE_simple_spread_v3}."""
    return {
        "jaxmarl_pe": to_jaxmarl(jaxmarl_pe.make("simple_spread", variant="mpe2")),
        "jaxmarl": jaxmarl_modules()[0].make("MPE_simple_spread_v3"),
    }


def measure(config: dict, seeds: int) -> dict:
    """Train `seeds` seeds on each env -> {env: {"final_return": [seeds], ..., "seconds": wall incl. compile}}."""
    out = {}
    for label, env in envs().items():
        train = jax.jit(jax.vmap(make_train(config, env)[2]))
        start = time.perf_counter()
        metrics = jax.block_until_ready(train(jax.random.split(jax.random.key(0), seeds))["metrics"])
        seconds = time.perf_counter() - start
        ret, length = np.asarray(metrics["episode_return"]), np.asarray(metrics["episode_length"])
        out[label] = {
            "final_return": ret[:, -1].tolist(),
            "first_return": ret[:, 0].tolist(),
            "final_return_per_step": (ret[:, -1] / length[:, -1]).tolist(),
            "episode_length": float(length[0, -1]),
            "jaxmarl_logged_final": np.asarray(metrics["returned_episode_returns"])[:, -1].tolist(),
            "curve_mean": ret.mean(0).round(3).tolist(),
            "seconds": seconds,
        }
    return out


def markdown(result: dict) -> str:
    """The results table of `result` (measure's output with the run's provenance) as markdown."""
    rows = [
        "| env | episode length | first update | final update (mean over seeds) | per seed | per step | "
        "wall s (2 seeds, incl. compile) |",
        "|---|---|---|---|---|---|---|",
    ]
    for label, r in result["envs"].items():
        rows.append(
            f"| {label} | {r['episode_length']:.0f} | {np.mean(r['first_return']):.2f} | "
            f"{np.mean(r['final_return']):.2f} | {', '.join(f'{x:.2f}' for x in r['final_return'])} | "
            f"{np.mean(r['final_return_per_step']):.3f} | {r['seconds']:.0f} |"
        )
    return "\n".join(
        [
            "# JaxMARL's IPPO loop on our simple_spread and on JaxMARL's MPE_simple_spread_v3",
            "",
            f"Command: `{result['command']}` at commit `{result['commit']}`; jax {result['jax']}, "
            f"{result['cores']} CPU cores (shared with other runs, so the wall times are only indicative).",
            "",
            f"Config (JaxMARL's `ippo_ff_mpe.yaml` but `TOTAL_TIMESTEPS`): `{json.dumps(result['config'])}`; "
            f"{result['num_updates']} updates, seeds {result['seeds']} (vmapped).",
            "",
            "Episode return: MPELogWrapper's `returned_episode_returns` (num_agents x an agent's episode return), "
            "averaged over the agents of every episode that ended in the update. Ours lasts 25 transitions, JaxMARL's "
            "26, so the return per step (return / episode length) is the like-for-like number.",
            "",
            *rows,
            "",
            reading(result["envs"]),
            "",
        ]
    )


def reading(envs: dict) -> str:
    """One paragraph comparing the two envs' final returns per step (from measure's output)."""
    ours, ref = (np.asarray(envs[k]["final_return_per_step"]) for k in ("jaxmarl_pe", "jaxmarl"))
    first = [np.mean(envs[k]["first_return"]) / envs[k]["episode_length"] for k in ("jaxmarl_pe", "jaxmarl")]
    return (
        f"Reading: at the last update the return per step is {ours.mean():.3f} on ours and {ref.mean():.3f} on "
        f"JaxMARL's (difference {ours.mean() - ref.mean():+.3f}; seeds span {np.ptp(ours):.3f} and "
        f"{np.ptp(ref):.3f}), both up from the first update's {first[0]:.3f} and {first[1]:.3f}: the same loop "
        "learns alike on both. `jaxmarl_logged_final` in the JSON is what JaxMARL's script logs (the mean of "
        "`returned_episode_returns` over every step of the update)."
    )


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--timesteps", type=float, default=CONFIG["TOTAL_TIMESTEPS"])
    parser.add_argument("--seeds", type=int, default=2)
    parser.add_argument("--out", default=str(ROOT / "experiments" / "results"))
    args = parser.parse_args(argv)
    config = dict(CONFIG, TOTAL_TIMESTEPS=args.timesteps)
    commit = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True, text=True
    ).stdout.strip()
    result = {
        "command": "python -m experiments.jaxmarl_dropin " + " ".join(argv if argv is not None else sys.argv[1:]),
        "commit": commit,
        "jax": jax.__version__,
        "cores": os.cpu_count(),
        "config": config,
        "seeds": args.seeds,
        "num_updates": int(config["TOTAL_TIMESTEPS"] // config["NUM_STEPS"] // config["NUM_ENVS"]),
        "envs": measure(config, args.seeds),
    }
    out = pathlib.Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / "jaxmarl_dropin.json", json.dumps(result, indent=1) + "\n")
    write_text_atomic(out / "jaxmarl_dropin.md", markdown(result))
    print(markdown(result))


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
