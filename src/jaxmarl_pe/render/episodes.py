"""Played episodes as pictures: trained runs (the evaluator's rollout and keys) and random or scripted
policies, turned into frames and GIFs. The rollouts are jitted; the drawing and writing run on the host."""

from __future__ import annotations

import pathlib

import jax
import numpy as np

from jaxmarl_pe.envs import make
from jaxmarl_pe.evaluate import ACTIONS, draw_index, ensemble_policy, eval_keys, load_run, make_play
from jaxmarl_pe.render.draw import FRAME_MS, HOLD_MS, frame, write_gif
from jaxmarl_pe.render.policies import make_policy


def play_run(run_dir, episodes: int = 4, seed: int = 12345, actions: str = "stochastic"):
    """Play a trained run's last checkpoint -> (config, env, states): states a numpy State with leading
    [num_seeds, MAX_STEPS + 1, episodes], seed k's episodes drawn with the evaluator's key
    `eval_keys(seed, num_seeds)[k]` and its `actions` mode."""
    config, tr, runner, _ = load_run(run_dir)
    inner = make_play(tr.env, ensemble_policy(tr, ACTIONS[actions]), episodes)  # ensembles: drawn as evaluate does
    play = jax.jit(jax.vmap(lambda lg, key: inner((lg, draw_index(tr, key, episodes, lg)), key)))
    states, _, _ = jax.device_get(play(runner.learners, eval_keys(seed, config.num_seeds)))
    return config, tr.env, states


def play_scenario(env, policy: str = "random", episodes: int = 4, seed: int = 0):
    """Play a random or scripted policy in `env` -> numpy State with leading [MAX_STEPS + 1, episodes]."""
    play = jax.jit(make_play(env, make_policy(env, policy), episodes))
    states, _, _ = jax.device_get(play(None, jax.random.key(seed)))
    return states


def episode_frames(env, states, size: int):
    """Pictures of played episodes. states: State with leading [MAX_STEPS + 1, episodes] (numpy) ->
    (frames uint8 [episodes * (MAX_STEPS + 1), size, size, 3], durations_ms [episodes * (MAX_STEPS + 1)])."""
    steps, episodes = np.asarray(states.step).shape
    frames, durations = [], []
    for e in range(episodes):
        for t in range(steps):
            frames.append(frame(env, jax.tree.map(lambda x: x[t, e], states), size=size))  # noqa: B023
            durations.append(HOLD_MS if t == steps - 1 else FRAME_MS)
    return np.stack(frames), durations


def render_run(
    run_dir, episodes: int = 4, seed: int = 12345, out=None, actions: str = "stochastic", size: int = 400
) -> list[pathlib.Path]:
    """GIFs of a trained run's last checkpoint, one per training seed; returns their paths.

    out: path ending in .gif (default <run_dir>/episodes.gif); seed s's GIF is <out stem>_seed<s>.gif.
    """
    config, env, states = play_run(run_dir, episodes, seed, actions)
    out = pathlib.Path(run_dir) / "episodes.gif" if out is None else pathlib.Path(out)
    paths = []
    for k in range(config.num_seeds):
        frames, durations = episode_frames(env, jax.tree.map(lambda x: x[k], states), size)  # noqa: B023
        paths.append(write_gif(frames, out.with_name(f"{out.stem}_seed{config.seed + k}.gif"), durations))
    return paths


def render_scenario(
    scenario: str,
    policy: str = "random",
    variant: str = "paper",
    episodes: int = 4,
    seed: int = 0,
    out=None,
    size: int = 400,
) -> pathlib.Path:
    """One GIF of `episodes` episodes of a random or scripted policy in `scenario` (paper sizes); returns its path."""
    env = make(scenario, variant=variant)
    states = play_scenario(env, policy, episodes, seed)
    frames, durations = episode_frames(env, states, size)
    return write_gif(frames, f"{scenario}_{policy}.gif" if out is None else out, durations)
