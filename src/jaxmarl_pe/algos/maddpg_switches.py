"""MADDPG's build-time switches (`jaxmarl_pe.algos.maddpg`): the network, optimizer or function that a field of
`MADDPGConfig` selects, chosen once when the learner is built, so that the traced update only calls them.

The learner's other switches are one-line tests kept in its constructor (`bounded`, `continuous`,
`target_deterministic`, `delayed`, `per_agent_targets`, `sequential`) or `losses.reward_transform`
(`reward_norm`, `reward_scale`).
"""

from __future__ import annotations

from typing import Callable

import jax.numpy as jnp
import optax

from jaxmarl_pe import distributions
from jaxmarl_pe.algos.common import gradient_clip
from jaxmarl_pe.algos.losses import value_h, value_h_inv
from jaxmarl_pe.networks import MLP, Ensemble


def critic(cfg):
    """A group's critic network (`num_critics`): one MLP head (openai), or an `Ensemble` of num_critics (MATD3's
    twins); either returns [B, num_critics]."""
    return MLP(cfg.hidden, 1) if cfg.num_critics == 1 else Ensemble(cfg.hidden, cfg.num_critics)


def optimizers(cfg, total_rounds: int) -> tuple:
    """(critic_tx, actor_tx): `clip_mode`'s gradient clip, then Adam at `lr`, constant or (`lr_decay="linear"`)
    decayed over the critics' total_rounds steps and the actors' total_rounds // policy_delay."""
    clip = gradient_clip(cfg.clip_mode, cfg.grad_clip)

    def lr(steps):
        if cfg.lr_decay == "constant":
            return cfg.lr
        return optax.linear_schedule(cfg.lr, cfg.lr * cfg.lr_end_frac, max(1, steps))

    return optax.chain(clip, optax.adam(lr(total_rounds))), optax.chain(
        clip, optax.adam(lr(total_rounds // cfg.policy_delay))
    )


def message_weight(cfg, total_rounds: int):
    """round_index ([] int) -> the weight of the message penalty (`message_logit_reg`) at that round: constant, or
    (`message_logit_decay="linear"`) from message_logit_reg at round 0 down to 0 at the run's last round."""
    if cfg.message_logit_decay == "constant":
        return lambda round_index: cfg.message_logit_reg
    horizon = max(1, total_rounds - 1)
    return lambda round_index: cfg.message_logit_reg * jnp.clip(1.0 - round_index / horizon, 0.0, 1.0)


def _identity(x):
    return x


def value_transform(cfg) -> tuple[Callable, Callable]:
    """(value_out, value_in) of `value_transform`: under "sqrt" (h^-1, h), the critics holding h(Q) and
    y_h = h(bound(r + gamma h^-1(min_k Q'_h,k))); the identities under "none"."""
    return (value_h_inv, value_h) if cfg.value_transform == "sqrt" else (_identity, _identity)


def fit_target_pick(learner) -> Callable:
    """a' of the policy fits (Sec. 4.2), (key, logits, chunks) -> actions: the one-hot argmax per chunk under
    `target_actions="argmax"`, else the learner's Gumbel-softmax sample."""
    return (
        (lambda key, logits, chunks: distributions.mode(logits, chunks))
        if learner.config.target_actions == "argmax"
        else learner._gumbel
    )


def other_actions(learner) -> Callable:
    """The other agents' actions in the actor loss (`actor_other_actions`), (key, learners, batch, policy_index) ->
    tuple over groups of [B, n_g, act_dim]: the replay's, samples of their current policies, or their argmax."""
    return {
        "replay": lambda key, learners, batch, index: batch["act"],
        "current": lambda key, learners, batch, index: learner.act(key, learners, batch["obs"], context=index),
        "argmax": lambda key, learners, batch, index: learner.act(
            key, learners, batch["obs"], deterministic=True, context=index
        ),
    }[learner.config.actor_other_actions]


def actor_value(cfg) -> Callable:
    """The value a MADDPG actor ascends, from its critic's output q [B] (denormalised under critic_norm=popart):
    the output as it is (`actor_objective="critic"`, openai), or (`"q"`) Q in the learnt reward's units,
    value_out(q) / reward_scale (h^-1(q) / reward_scale under value_transform=sqrt; q / reward_scale otherwise)."""
    if cfg.actor_objective == "critic":
        return _identity
    value_out, _ = value_transform(cfg)
    return lambda q: value_out(q) / cfg.reward_scale
