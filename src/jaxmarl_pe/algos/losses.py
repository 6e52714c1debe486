"""MADDPG's small pure functions: the TD target and its bound, the value rescaling h, the reward the critic learns,
and the critic, actor and policy-fit losses. Each has hand-number tests (tests/test_levers.py, test_maddpg.py)."""

from __future__ import annotations

import jax
import jax.numpy as jnp

from jaxmarl_pe import distributions

VALUE_EPS = 1e-3


def td_target(reward, not_done, q_next, gamma: float, min_weight: float = 1.0):
    """y = r + gamma (1 - done) Q', with Q' = w min_k Q'_k + (1 - w) mean_k Q'_k over the K target critics
    (w = min_weight: 1, MATD3's clipped minimum; in between, WD3's weighted target, He & Hou 2020; 0, their
    mean). reward, not_done: [B]; q_next: [B, K] -> [B] (no gradient). At w = 1 the program is the minimum's alone."""
    if min_weight == 1.0:
        return jax.lax.stop_gradient(reward + gamma * not_done * jnp.min(q_next, axis=-1))
    q = min_weight * jnp.min(q_next, axis=-1) + (1.0 - min_weight) * jnp.mean(q_next, axis=-1)
    return jax.lax.stop_gradient(reward + gamma * not_done * q)


def bound_target(target, reward_range, gamma: float):
    """y clipped to [min(0, lo), max(0, hi)] / (1 - gamma). target: [B]; reward_range: [2] (lo, hi) -> [B].

    With gamma = 1 nothing bounds a return, and y is returned as it is.
    """
    if gamma >= 1.0:
        return target
    lo, hi = jnp.minimum(reward_range[0], 0.0), jnp.maximum(reward_range[1], 0.0)
    return jnp.clip(target, lo / (1.0 - gamma), hi / (1.0 - gamma))


def widen_range(reward_range, reward):
    """The range [lo, hi] ([2]) widened to cover a minibatch's learnt rewards [B] -> [2]."""
    return jnp.stack([jnp.minimum(reward_range[0], reward.min()), jnp.maximum(reward_range[1], reward.max())])


def value_h(x, eps: float = VALUE_EPS):
    """Pohlen et al. (2018)'s invertible value rescaling h(x) = sign(x)(sqrt(|x| + 1) - 1) + eps x (any shape)."""
    return jnp.sign(x) * (jnp.sqrt(jnp.abs(x) + 1.0) - 1.0) + eps * x


def value_h_inv(y, eps: float = VALUE_EPS):
    """The inverse of `value_h`: sign(y)(((sqrt(1 + 4 eps (|y| + 1 + eps)) - 1) / (2 eps))^2 - 1) (any shape)."""
    return jnp.sign(y) * (jnp.square((jnp.sqrt(1.0 + 4.0 * eps * (jnp.abs(y) + 1.0 + eps)) - 1.0) / (2.0 * eps)) - 1.0)


def critic_loss_fn(q, target, q_reg: float = 0.0):
    """sum_k mean((Q_k - y)^2) + q_reg mean(Q^2). q: [B, K]; target: [B] -> []."""
    return jnp.sum(jnp.mean(jnp.square(q - target[:, None]), axis=0)) + q_reg * jnp.mean(jnp.square(q))


def actor_loss_fn(q, logits, logit_reg: float, message_logit_reg: float = 0.0, message: int = 0):
    """-mean(Q) + logit_reg mean(logits^2) (openai's p_reg on the raw logits) + message_logit_reg
    mean(logits[:, -message:]^2), the last term only where the agent speaks (message > 0) and the weight is
    not a Python 0 (it may be a traced [] array: a schedule). q: [B]; logits: [B, act], the `message` message
    logits last -> []."""
    loss = -jnp.mean(q) + logit_reg * jnp.mean(jnp.square(logits))
    if message and not (isinstance(message_logit_reg, (int, float)) and message_logit_reg == 0):
        loss = loss + message_logit_reg * jnp.mean(jnp.square(logits[:, -message:]))
    return loss


def approx_loss_fn(logits, action, chunks: tuple[int, ...], entropy_weight: float):
    """The policy fit's loss (Eq. 7): -mean(log mu_hat(a_j | o_j)) - entropy_weight mean(H(mu_hat)).

    logits: [W, act] of the fit on o_j; action: [W, act], agent j's stored actions; the log-likelihood of a
    stored soft Gumbel-softmax sample is sum_k a_k log softmax(logits)_k (`distributions.soft_log_likelihood`).
    Returns [].
    """
    ll = distributions.soft_log_likelihood(logits, action, chunks)
    return -jnp.mean(ll) - entropy_weight * jnp.mean(distributions.entropy(logits, chunks))


REWARD_NORMS = ("none", "batch", "buffer")


def normalize_rewards(reward, mode: str, scale: float, stats=None):
    """The reward the critic learns. reward: [B]; stats: (mean, std) scalars for mode "buffer" -> [B].

    "none": scale * r; "batch": scale * (r - mean_B) / (std_B + 1e-8); "buffer": the same with the
    replay's statistics (maddpg-pytorch normalises with the whole buffer at sample time).
    """
    return reward_transform(mode, scale)(reward, stats)


def reward_transform(mode: str, scale: float):
    """The `reward_norm` mode's function (reward [B], stats) -> the learnt reward [B], chosen once (no string in
    the traced code); see `normalize_rewards`."""
    if mode not in REWARD_NORMS:
        raise ValueError(f"reward_norm={mode!r} is not one of {REWARD_NORMS}")
    if mode == "batch":
        return lambda r, stats=None: scale * ((r - r.mean()) / (r.std() + 1e-8))
    if mode == "buffer":
        return lambda r, stats: scale * ((r - stats[0]) / (stats[1] + 1e-8))
    return lambda r, stats=None: scale * r
