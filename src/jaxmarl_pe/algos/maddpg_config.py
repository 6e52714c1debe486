"""The hyperparameters of MADDPG and DDPG (`jaxmarl_pe.algos.maddpg`): `MADDPGConfig`, whose fields are the
faithful defaults and the documented switches that the learner's module docstring lists, and `ALGOS`, the per-team
algorithm names the learner implements. Each field states its meaning and valid values (`jaxmarl_pe.fields`).
"""

from __future__ import annotations

import dataclasses

from jaxmarl_pe.algos.common import CLIP_MODES, hidden_field
from jaxmarl_pe.algos.losses import REWARD_NORMS
from jaxmarl_pe.fields import NON_NEGATIVE, NULLABLE, POSITIVE, RATE, UNIT, count, field, validate

ALGOS = ("maddpg", "ddpg")
# The per-team switches, `good_<name>` and `adversary_<name>` (null, the default: the value every team shares, `lr`,
# `tau` or `hidden`): {name: (help, with {team} for the team, valid range)}.
TEAM_SWITCHES = {
    "lr": ("Adam learning rate of the {team} team's actors and critics (and its policy fits); null: lr", POSITIVE),
    "tau": ("Polyak rate of the {team} team's target actors and critics (and its fits' targets); null: tau", RATE),
    "critic_hidden": (
        "MLP widths of the {team} team's critics: a width (at the actors' depth) or a list of widths; null: "
        "scenario.hidden",
        count(),
    ),
}


def _team_field(team: str, name: str):
    """Field `<team>_<name>` of `TEAM_SWITCHES`: null or a value in its range."""
    text, valid = TEAM_SWITCHES[name]
    return field(None, help=text.format(team=team), range=valid, choices=NULLABLE)


@dataclasses.dataclass(frozen=True)
class MADDPGConfig:
    """Learner hyperparameters; defaults are openai/maddpg's (`experiments/train.py`, `trainer/maddpg.py`), as
    conf/algo/maddpg.yaml (the command line's default preset, conf/train.yaml's, sets some switches otherwise)."""

    hidden: tuple[int, ...] = hidden_field()
    lr: float = field(1e-2, help="Adam learning rate of actors and critics", range=POSITIVE)
    gamma: float = field(0.95, help="discount", range=UNIT)
    tau: float = field(0.01, help="Polyak rate of the target networks", range=RATE)
    grad_clip: float = field(0.5, help="gradient norm bound (see clip_mode)", range=POSITIVE)
    clip_mode: str = field(
        "per_tensor", help="per_tensor (openai: TF clip_by_norm per variable) | global", choices=CLIP_MODES
    )
    logit_reg: float = field(1e-3, help="weight of mean(logits^2) in the actor loss", range=NON_NEGATIVE)
    message_logit_reg: float = field(
        0.0,
        help="extra weight of mean(message logits^2) in a speaking agent's actor loss, on top of logit_reg "
        "(0: none, openai): keeps messages soft",
        range=NON_NEGATIVE,
    )
    message_logit_decay: str = field(
        "constant",
        help="constant | linear (message_logit_reg down to 0 at the last round)",
        choices=("constant", "linear"),
    )
    actor_other_actions: str = field(
        "replay",
        help="the other agents' actions in the actor loss: replay (openai) | current (sampled: EPyMARL, "
        "maddpg-pytorch) | argmax",
        choices=("replay", "current", "argmax"),
    )
    update_order: str = field(
        "sequential", help="sequential (openai) | simultaneous", choices=("sequential", "simultaneous")
    )
    hard_gumbel: bool = field(
        False, help="straight-through Gumbel-softmax: one-hot executed, stored and in the actor loss"
    )
    action_mode: str = field(
        "discrete",
        help="discrete (Gumbel-softmax) | continuous (sigmoid + Gaussian noise)",
        choices=("discrete", "continuous"),
    )
    explore_std: float = field(0.1, help="Gaussian exploration std of action_mode=continuous", range=NON_NEGATIVE)
    target_init: str = field(
        "independent",
        help="independent (openai: the targets' own random init) | copy (of the online networks)",
        choices=("independent", "copy"),
    )
    target_actions: str = field(
        "sample",
        help="a'_j in y: sample (openai: a Gumbel sample of target actor j) | argmax",
        choices=("sample", "argmax"),
    )
    target_update: str = field(
        "per_agent",
        help="Polyak update per_agent (openai: right after each agent's step) | after_round",
        choices=("per_agent", "after_round"),
    )
    reward_scale: float = field(
        1.0, help="the critic learns reward_scale * r (after any normalisation)", range=POSITIVE
    )
    reward_norm: str = field(
        "none", help="none | batch (minibatch z-score) | buffer (z-score over the replay)", choices=REWARD_NORMS
    )
    q_reg: float = field(
        0.0,
        help="critic loss + q_reg * mean(Q^2) (openai: commented out; pre-release trainer: 1e-3)",
        range=NON_NEGATIVE,
    )
    num_critics: int = field(1, help="2: MATD3's twin critics, y from the smaller target critic", range=count(1, 2))
    twin_min_weight: float = field(
        1.0,
        help="num_critics=2: y from w min_k Q'_k + (1 - w) mean_k Q'_k (1: MATD3's minimum; 0.5: WD3, He & Hou 2020)",
        range=UNIT,
    )
    policy_delay: int = field(1, help="actor and target updates every policy_delay rounds (MATD3: 2)", range=count())
    gumbel_temp: float = field(1.0, help="Gumbel-softmax temperature (openai: 1)", range=POSITIVE)
    lr_decay: str = field(
        "constant",
        help="constant (openai) | linear (from lr to lr * lr_end_frac at the last round)",
        choices=("constant", "linear"),
    )
    lr_end_frac: float = field(0.1, help="final lr of lr_decay=linear, as a fraction of lr", range=RATE)
    value_transform: str = field(
        "none",
        help="none | sqrt: the critic learns h(Q), h(x) = sign(x)(sqrt(|x|+1)-1)+1e-3 x (Pohlen et al. 2018)",
        choices=("none", "sqrt"),
    )
    actor_objective: str = field(
        "critic",
        help="critic (openai) | q: the actor ascends the critic's output as it is (h(reward_scale Q) under "
        "value_transform=sqrt), or Q in the learnt reward's own units, h^-1(output) / reward_scale, so that "
        "logit_reg weighs against the same value whatever the critic's transform and scale",
        choices=("critic", "q"),
    )
    infer_policies: bool = field(
        False, help="Sec. 4.2: each MADDPG agent fits the others' policies and its target y uses the fits"
    )
    infer_entropy: float = field(
        1e-3, help="lambda, the weight of the fits' entropy bonus (paper: 1e-3)", range=NON_NEGATIVE
    )
    infer_window: int = field(
        100, help="each fit step uses this many newest transitions (the pre-release code: 100)", range=count()
    )
    target_bound: str = field(
        "none",
        help="none | reward_range: y clipped to [min(0, r_lo), max(0, r_hi)] / (1 - gamma), the learnt rewards' "
        "range so far",
        choices=("none", "reward_range"),
    )
    critic_norm: str = field(
        "none",
        help="none | popart: the critic learns (Q - mu) / sigma, mu and sigma running moments of its targets, its "
        "last layer rescaled to keep Q (van Hasselt et al. 2016)",
        choices=("none", "popart"),
    )
    popart_beta: float = field(3e-4, help="step size of critic_norm=popart's running moments", range=RATE)
    good_lr: float | None = _team_field("good", "lr")
    adversary_lr: float | None = _team_field("adversary", "lr")
    good_tau: float | None = _team_field("good", "tau")
    adversary_tau: float | None = _team_field("adversary", "tau")
    good_critic_hidden: tuple[int, ...] | None = _team_field("good", "critic_hidden")
    adversary_critic_hidden: tuple[int, ...] | None = _team_field("adversary", "critic_hidden")

    def __post_init__(self):
        validate(self)
        if self.infer_policies and self.action_mode == "continuous":
            raise ValueError("infer_policies=True fits categorical policies; it needs action_mode='discrete'")
        if self.twin_min_weight != 1.0 and self.num_critics == 1:
            raise ValueError(
                f"twin_min_weight={self.twin_min_weight} weighs the twin critics' minimum; it needs num_critics=2"
            )
