"""The PPO pieces of the on-policy learner (`onpolicy.PolicyGradient`, presets conf/algo/ippo.yaml and mappo.yaml),
as small pure functions: the clipped surrogate, the clipped value loss, the minibatch draw, the running value
normalisation and MAPPO's centralised value input.

PPO-clip (Schulman et al. 2017, Eq. 7) maximises E[min(r A, clip(r, 1 - eps, 1 + eps) A)], r = pi(a|o) / pi_old(a|o):
the ratio earns nothing beyond 1 +- eps in the direction its advantage favours, so the epochs on one batch cannot
pull the policy far from the one that collected it. IPPO and MAPPO (Yu et al. 2022, "The Surprising Effectiveness
of PPO in Cooperative Multi-Agent Games") are that learner per agent, IPPO with V(o_i) and MAPPO with a centralised
V. Their reference code is marlbenchmark/on-policy (`onpolicy/algorithms/r_mappo/r_mappo.py`): the same surrogate,
the value loss max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2) (`use_clipped_value_loss`), and the
value targets normalised by running moments (`onpolicy/utils/valuenorm.py`, its Suggestion 1).

MAPPO's centralised V: for the MPE the MAPPO paper's global state is the concatenation of all agents' local
observations (its MPE runner builds `share_obs = obs.reshape(n_envs, -1)`, the same vector for every agent). Chosen
here for the same reason it is the only choice there: the MPE has no other global state than its agents'
observations put together: the trainer's batch carries observations, not the env's `State` (whose fields differ
from scenario to scenario and are no one vector), so it needs no new replay field, and together the observations
hold all that any agent sees. `central_obs` builds it, in env.agents order.

What the presets (conf/algo/ippo.yaml, mappo.yaml) leave out of on-policy's MPE recipe:
* its recurrent policy and V (the scripts' `rmappo`, a GRU): these are feed-forward;
* its Huber value loss (delta 10, `use_huber_loss`): the squared error here; on values normalised by the running
  moments the two differ only where |V - R| > 10 standard deviations.
Its network is built (`networks.MLP`'s `orthogonal` and `layer_norm`, both on in the presets): orthogonal weights
with the policy head at gain 0.01 and LayerNorm on the input and after each hidden layer.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

VALUE_NORM_BETA = 0.99999  # the running moments' decay (on-policy's ValueNorm: beta 0.99999, epsilon 1e-5, var >= 1e-2)
VALUE_NORM_EPS = 1e-5
VALUE_NORM_MIN_VAR = 1e-2


def clipped_surrogate_loss(logp, logp_old, advantage, clip_eps: float):
    """PPO-clip's policy loss -mean(min(r A, clip(r, 1 - eps, 1 + eps) A)), r = exp(logp - logp_old).
    logp, logp_old, advantage: [N] -> []."""
    ratio = jnp.exp(logp - jax.lax.stop_gradient(logp_old))
    advantage = jax.lax.stop_gradient(advantage)
    clipped = jnp.clip(ratio, 1.0 - clip_eps, 1.0 + clip_eps)
    return -jnp.mean(jnp.minimum(ratio * advantage, clipped * advantage))


def clipped_value_loss(value, value_old, target, clip_eps: float):
    """The clipped value loss mean(max((V - R)^2, (V_old + clip(V - V_old, -eps, eps) - R)^2)): V earns nothing
    from moving more than eps from its pre-update V_old. value, value_old, target: [N] -> []."""
    value_old, target = jax.lax.stop_gradient(value_old), jax.lax.stop_gradient(target)
    clipped = value_old + jnp.clip(value - value_old, -clip_eps, clip_eps)
    return jnp.mean(jnp.maximum(jnp.square(value - target), jnp.square(clipped - target)))


def minibatch_indices(key, n: int, minibatches: int):
    """A random split of range(n) into `minibatches` disjoint minibatches of n // minibatches (the remainder of
    the permutation is left out of this epoch, as on-policy's sampler does) -> int32 [minibatches, n // minibatches]."""
    size = n // minibatches
    if size < 1:
        raise ValueError(f"minibatches={minibatches} exceeds the batch's {n} samples")
    return jax.random.permutation(key, n)[: minibatches * size].reshape(minibatches, size)


def norm_init(n: int):
    """Running moments of n value normalisers, all zero (no batch seen): [n, 3] (see `norm_update`)."""
    return jnp.zeros((n, 3))


def norm_update(stats, x, beta: float = VALUE_NORM_BETA):
    """One batch into a value normaliser's running moments. stats: [3] = (beta-weighted mean, mean of squares,
    debiasing weight), x: [...] the batch's value targets -> [3]: stats * beta + (mean(x), mean(x^2), 1) (1 - beta)."""
    batch = jnp.stack([jnp.mean(x), jnp.mean(jnp.square(x)), jnp.ones((), x.dtype)])
    return beta * stats + (1.0 - beta) * batch


def norm_moments(stats):
    """(mean, std) of a value normaliser: the debiased moments, the variance at least VALUE_NORM_MIN_VAR.
    stats: [3] -> ([], [])."""
    weight = jnp.maximum(stats[2], VALUE_NORM_EPS)
    mean = stats[0] / weight
    return mean, jnp.sqrt(jnp.maximum(stats[1] / weight - jnp.square(mean), VALUE_NORM_MIN_VAR))


def normalize_value(stats, x):
    """(x - mean) / std under a value normaliser. stats: [3]; x: [...] -> [...]."""
    mean, std = norm_moments(stats)
    return (x - mean) / std


def denormalize_value(stats, y):
    """y * std + mean: the value a normalised output stands for. stats: [3]; y: [...] -> [...]."""
    mean, std = norm_moments(stats)
    return y * std + mean


def central_obs(obs: tuple):
    """MAPPO's centralised value input: every agent's observation, concatenated in env.agents order.
    obs: tuple over groups of [..., n_g, obs_dim_g] -> [..., sum_g n_g obs_dim_g]."""
    return jnp.concatenate([o.reshape(*o.shape[:-2], -1) for o in obs], axis=-1)
