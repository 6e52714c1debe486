"""The on-policy learner's pure functions (`onpolicy.PolicyGradient`, presets conf/algo/reinforce.yaml,
actor_critic.yaml and trpo.yaml): the Monte-Carlo returns and GAE(lambda) advantages over time-major batches cut
at each episode's end, the advantages' z-score, the vanilla policy-gradient loss, first-order TRPO's KL-penalised
surrogate with its adaptive beta (Schulman et al. 2017, Sec. 4), and the value loss. PPO-clip's losses are
`jaxmarl_pe.algos.ppo`'s. The learner picks among these per its config (the returns or GAE in
`onpolicy.advantages`, the losses when it is built).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

BETA_BOUNDS = (1e-4, 1e4)  # the adaptive KL penalty's range (keeps it finite over long runs)


def discounted_returns(reward, last, gamma: float):
    """Monte-Carlo reward-to-go, cut at each episode's end. reward, last: [T, ...] (last: the step ended its
    episode) -> G [T, ...], G_t = r_t + gamma (1 - last_t) G_{t+1}."""

    def body(g_next, x):
        r, end = x
        g = r + gamma * jnp.where(end, 0.0, g_next)
        return g, g

    _, g = jax.lax.scan(body, jnp.zeros_like(reward[0]), (reward, last), reverse=True)
    return g


def gae(reward, value, next_value, last, gamma: float, lam: float):
    """GAE(lambda) advantages. reward, value (V(o_t)), next_value (V(o_{t+1}), the true next observation also at
    the time limit), last: [T, ...] -> A [T, ...]: delta_t = r_t + gamma next_value_t - value_t,
    A_t = delta_t + gamma lam (1 - last_t) A_{t+1}."""
    delta = reward + gamma * next_value - value

    def body(a_next, x):
        d, end = x
        a = d + gamma * lam * jnp.where(end, 0.0, a_next)
        return a, a

    _, a = jax.lax.scan(body, jnp.zeros_like(reward[0]), (delta, last), reverse=True)
    return a


def normalize(x, eps: float = 1e-8):
    """z-score over every element: (x - mean) / (std + eps)."""
    return (x - jnp.mean(x)) / (jnp.std(x) + eps)


def pg_loss_fn(logp, advantage):
    """The vanilla policy-gradient loss -mean(log pi(a|o) A). logp, advantage: [N] -> []."""
    return -jnp.mean(logp * jax.lax.stop_gradient(advantage))


def kl_penalty_loss_fn(logp, logp_old, advantage, kl, beta):
    """First-order TRPO's loss -mean(exp(logp - logp_old) A) + beta mean(KL(pi_old || pi)).
    logp, logp_old, advantage, kl: [N]; beta: [] -> []."""
    ratio = jnp.exp(logp - jax.lax.stop_gradient(logp_old))
    return -jnp.mean(ratio * jax.lax.stop_gradient(advantage)) + jax.lax.stop_gradient(beta) * jnp.mean(kl)


def adapt_beta(beta, kl, target: float):
    """The adaptive KL penalty: beta * 2 when kl > 1.5 target, beta / 2 when kl < target / 1.5, else beta,
    within BETA_BOUNDS. beta, kl: [] -> []."""
    beta = jnp.where(kl > 1.5 * target, beta * 2.0, jnp.where(kl < target / 1.5, beta / 2.0, beta))
    return jnp.clip(beta, *BETA_BOUNDS)


def value_loss_fn(value, target):
    """mean((V(o) - target)^2). value, target: [N] -> []."""
    return jnp.mean(jnp.square(value - jax.lax.stop_gradient(target)))
