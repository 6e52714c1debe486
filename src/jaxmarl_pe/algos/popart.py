"""PopArt (van Hasselt et al. 2016, "Learning values across many orders of magnitude"; Hessel et al. 2019): the
critic learns a normalised value n(s, a) with Q = sigma n + mu, mu and sigma running statistics of its targets y.

MADDPG's `critic_norm="popart"` (`maddpg_update`): each critic step first moves the agent's moments (mu, nu) towards
the minibatch's y (`update_moments`), then rescales the last dense layer of the critic and of its target so that
both still output the same Q under the new statistics (`preserve_outputs`), then regresses n on the normalised
target (y - mu') / sigma' (`normalise`). Every Q read elsewhere is the unnormalised sigma n + mu (`denormalise`).
The statistics are those of y in the critic's own space: h(Q) under `value_transform="sqrt"`.
An agent's statistics are one [2] array (mu, nu), nu the running second moment; they start at (0, 1), sigma = 1.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

SIGMA_MIN = 1e-4  # the smallest sigma (rlax's popart floors its scale at 1e-4 too)


def init_moments(n: int):
    """(mu, nu) = (0, 1) of n agents: [n, 2]."""
    return jnp.tile(jnp.array([0.0, 1.0]), (n, 1))


def sigma_of(moments):
    """sigma = sqrt(max(nu - mu^2, SIGMA_MIN^2)). moments: [..., 2] (mu, nu) -> [...]."""
    mu, nu = moments[..., 0], moments[..., 1]
    return jnp.sqrt(jnp.maximum(nu - jnp.square(mu), SIGMA_MIN**2))


def update_moments(moments, target, beta: float):
    """mu' = (1 - beta) mu + beta mean(y), nu' = (1 - beta) nu + beta mean(y^2). moments: [2]; target: [B] -> [2]
    (no gradient)."""
    target = jax.lax.stop_gradient(target)
    batch = jnp.stack([jnp.mean(target), jnp.mean(jnp.square(target))])
    return (1.0 - beta) * moments + beta * batch


def normalise(target, moments):
    """(y - mu) / sigma. target: [B]; moments: [2] -> [B]."""
    return (target - moments[0]) / sigma_of(moments)


def denormalise(q, moments):
    """sigma n + mu. q: the critic's normalised outputs, any shape (e.g. [B, K]); moments: [2] -> q's shape."""
    return sigma_of(moments) * q + moments[0]


def preserve_outputs(params, old, new, last: str):
    """The critic `params` with its last dense layer rescaled so that sigma n + mu is unchanged when the statistics
    go from `old` to `new` ([2] each): W' = W sigma / sigma', b' = (sigma b + mu - mu') / sigma'.

    last: the name of the last dense layer of every head (e.g. "Dense_2" of a 2-hidden-layer MLP; an `Ensemble`'s
    heads q0, q1 each hold one of that name); every kernel [H, 1] and bias [1] under it is rescaled, the other
    leaves are returned as they are; a tree without a layer of that name is an error.
    """
    paths = [[getattr(p, "key", None) for p in path] for path, _ in jax.tree_util.tree_flatten_with_path(params)[0]]
    if not any(last in keys for keys in paths):
        raise ValueError(f"the critic has no layer {last!r} to rescale")
    sigma, sigma_new = sigma_of(old), sigma_of(new)

    def rescale(path, x):
        keys = [getattr(p, "key", None) for p in path]
        if last not in keys:
            return x
        if keys[-1] == "kernel":
            return x * (sigma / sigma_new)
        return (sigma * x + old[0] - new[0]) / sigma_new

    return jax.tree_util.tree_map_with_path(rescale, params)
