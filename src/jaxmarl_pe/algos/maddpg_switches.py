"""MADDPG's build-time switches (`jaxmarl_pe.algos.maddpg`): the network, optimizer or function that a field of
`MADDPGConfig` selects, chosen once when the learner is built, so that the traced update only calls them. The per-team
switches (`good_lr`, `adversary_tau`, `good_critic_hidden`, ...) resolve here into one critic, optimizer pair and
Polyak rate per group (`per_group`).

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


def team_value(cfg, team: str, name: str, shared):
    """Switch `<team>_<name>` of a group of `team` (`TEAM_SWITCHES`: the good team's `good_<name>`, any other team's
    `adversary_<name>`, as the trainer picks `good=` and `adversary=`), or `shared` where it is null."""
    value = getattr(cfg, f"{'good' if team == 'good' else 'adversary'}_{name}")
    return shared if value is None else value


def per_group(learner, total_rounds: int) -> tuple[tuple, tuple, tuple, tuple]:
    """(critics, critic_txs, actor_txs, taus), each a tuple over the learner's groups, by the group's team: its
    critic network of `<team>_critic_hidden` widths, its optimizers at `<team>_lr` and its Polyak rate `<team>_tau`
    (each null: the shared `hidden`, `lr`, `tau`)."""
    cfg, teams = learner.config, [gs[0].team for gs in learner.group_specs]
    critics = tuple(critic(cfg, team_value(cfg, team, "critic_hidden", cfg.hidden)) for team in teams)
    txs = [optimizers(cfg, total_rounds, team_value(cfg, team, "lr", cfg.lr)) for team in teams]
    taus = tuple(team_value(cfg, team, "tau", cfg.tau) for team in teams)
    return critics, tuple(c for c, _ in txs), tuple(a for _, a in txs), taus


def critic(cfg, hidden=None):
    """A group's critic network (`num_critics`) of `hidden` widths (None: `cfg.hidden`): one MLP head (openai), or an
    `Ensemble` of num_critics (MATD3's twins); either returns [B, num_critics]."""
    hidden = cfg.hidden if hidden is None else hidden
    return MLP(hidden, 1) if cfg.num_critics == 1 else Ensemble(hidden, cfg.num_critics)


def optimizers(cfg, total_rounds: int, rate: float | None = None) -> tuple:
    """(critic_tx, actor_tx): `clip_mode`'s gradient clip, then Adam at `rate` (None: `lr`), constant or
    (`lr_decay="linear"`) decayed to rate * lr_end_frac over the critics' total_rounds steps and the actors'
    total_rounds // policy_delay."""
    clip = gradient_clip(cfg.clip_mode, cfg.grad_clip)
    rate = cfg.lr if rate is None else rate

    def lr(steps):
        if cfg.lr_decay == "constant":
            return rate
        return optax.linear_schedule(rate, rate * cfg.lr_end_frac, max(1, steps))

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
