"""MADDPG and DDPG (Lowe et al. 2017), faithful to openai/maddpg `maddpg/trainer/maddpg.py` by default.

Agents come in groups (consecutive agents with the same shapes, see `jaxmarl_pe.envs.Group`);
every per-agent pytree is stored stacked over its group's agents ([n_g, ...] leaves). This module
knows nothing of environments: the trainer hands it `AgentSpec`s and one env step's items at a time, which it keeps
in its own replay (`jaxmarl_pe.algos.replay`: its state is a ReplayState of its GroupLearners and its replay), and
each update round draws its minibatches from there. A batch is a dict of tuples over groups:
    obs, next_obs: [B, n_g, obs_dim_g]; act: [B, n_g, act_dim_g]; rew: [B, n_g]; terminated: [B].

Faithful defaults and the documented switches (`MADDPGConfig`):
* critic Q_i(x, a_1..a_N) on all observations then all actions (algo "maddpg"), or the local
  Q_i(o_i, a_i) (algo "ddpg", openai `local_q_func=True`); chosen per agent (per team by the trainer).
* y = r_i + gamma (1 - terminated) Q'_i(x', a'), a'_j a Gumbel-softmax sample of target actor j.
* critic loss mean((Q - y)^2); actor loss -mean(Q_i(x, a_1..mu_i(o_i)..a_N)) + 1e-3 mean(logits^2),
  the other agents' actions taken from the replay (`actor_other_actions="replay"`) or sampled from
  their current policies ("current", as EPyMARL / maddpg-pytorch).
* Adam(1e-2), gradients clipped to norm 0.5 per tensor (`clip_mode="per_tensor"`, TF's
  clip_by_norm) or by global norm ("global"); Polyak tau 0.01 right after each agent's step.
* agents updated one after another within a round (`update_order="sequential"`, so later agents
  see earlier agents' new target actors, as openai) or all from the same snapshot ("simultaneous").
* soft Gumbel-softmax at temperature 1 (`hard_gumbel=False`) or straight-through one-hot (True).
* `action_mode="continuous"`: deterministic sigmoid actions in the Box plus Gaussian exploration.
* targets initialised separately from the online networks, as openai's TF variables
  (`target_init="independent"`), or copied from them ("copy": the pre-release trainer, maddpg-pytorch).
The levers of the Table 1 study, each off by default (see `MADDPGConfig` and the README):
`target_actions="argmax"`, `actor_other_actions="argmax"`, `target_update="after_round"` (maddpg-pytorch),
`reward_scale`, `reward_norm` ("batch" | "buffer" z-score), `q_reg` (the pre-release 1e-3 mean(Q^2)),
`num_critics=2` + `policy_delay=2` (MATD3), `gumbel_temp`, `lr_decay="linear"` to `lr_end_frac`,
`value_transform="sqrt"` (the critic learns h(Q) of Pohlen et al. 2018, which spreads the values near 0, i.e. near
the goal, and the actor ascends h(Q), the same argmax since h is increasing).
The lever of the one-preset study (experiments/preset_study.py), off by default: `target_bound="reward_range"` clips
y to [min(0, r_lo), max(0, r_hi)] / (1 - gamma), where [r_lo, r_hi] is the range of the rewards the critic has
learnt from so far (each minibatch widens it; `GroupLearner.reward_range`). No policy earns more per step than the
largest reward, and the time limit bootstraps, so the bound never cuts a true value: it cuts only the runaway
bootstrapped overestimates that value_drift.py measures (+89 per step implied against -0.34 realised).
Policy ensembles (Sec. 4.3, `AgentSpec.ensemble` = K > 1, chosen per team by the trainer): each agent of the
team holds K sub-policies (actor leaves [n_g, K, ...]) and one critic. Acting takes `policy_index`, the episode's
sub-policy of every group (drawn per episode by `on_reset`, shared by a team, and handed back by the trainer as
`act`'s and `observe`'s context); replay items carry it, so that y takes every agent's next action from the target
of the sub-policy that acted in that episode. Each round steps every sub-policy on a minibatch of its own replay
D_i^(k) (`sample_batch(key, (group, k))`), the shared critic with it.
One knowing deviation: optax's Adam puts epsilon on the bias-corrected second moment, TF1's on the
uncorrected one (a difference only while the moments are tiny).
"""

from __future__ import annotations

import dataclasses
from typing import Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxmarl_pe import distributions
from jaxmarl_pe.algos import infer
from jaxmarl_pe.algos.common import (
    CLIP_MODES,
    AgentSpec,
    clip_per_tensor,
    gradient_clip,
    hidden_field,
    polyak,
    put,
    select,
    take,
)
from jaxmarl_pe.algos.losses import (
    REWARD_NORMS,
    VALUE_EPS,
    actor_loss_fn,
    approx_loss_fn,
    bound_target,
    critic_loss_fn,
    normalize_rewards,
    reward_transform,
    td_target,
    value_h,
    value_h_inv,
    widen_range,
)
from jaxmarl_pe.algos.replay import Replay, ReplayConfig, ReplayLearner, agents_of, transition_spec
from jaxmarl_pe.fields import NON_NEGATIVE, POSITIVE, RATE, UNIT, count, field, validate
from jaxmarl_pe.networks import MLP, Ensemble

# the names other modules and tests import from here (the shared pieces live in common and losses)
__all__ = [
    "ALGOS",
    "MADDPG",
    "MADDPGConfig",
    "GroupLearner",
    "AgentSpec",
    "critic_input",
    "clip_per_tensor",
    "polyak",
    "take",
    "put",
    "td_target",
    "bound_target",
    "widen_range",
    "value_h",
    "value_h_inv",
    "VALUE_EPS",
    "critic_loss_fn",
    "actor_loss_fn",
    "approx_loss_fn",
    "normalize_rewards",
]

ALGOS = ("maddpg", "ddpg")


@dataclasses.dataclass(frozen=True)
class MADDPGConfig:
    """Learner hyperparameters; defaults are openai/maddpg's (`experiments/train.py`, `trainer/maddpg.py`)."""

    hidden: tuple[int, ...] = hidden_field()
    lr: float = field(1e-2, help="Adam learning rate of actors and critics", range=POSITIVE)
    gamma: float = field(0.95, help="discount", range=UNIT)
    tau: float = field(0.01, help="Polyak rate of the target networks", range=RATE)
    grad_clip: float = field(0.5, help="gradient norm bound (see clip_mode)", range=POSITIVE)
    clip_mode: str = field(
        "per_tensor", help="per_tensor (openai: TF clip_by_norm per variable) | global", choices=CLIP_MODES
    )
    logit_reg: float = field(1e-3, help="weight of mean(logits^2) in the actor loss", range=NON_NEGATIVE)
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

    def __post_init__(self):
        validate(self)
        if self.infer_policies and self.action_mode == "continuous":
            raise ValueError("infer_policies=True fits categorical policies; it needs action_mode='discrete'")


@struct.dataclass
class GroupLearner:
    """Parameters and optimizer states of one group, every leaf stacked [n_g, ...].

    A group of an ensemble team (K = spec.ensemble > 1) stacks its sub-policies next: actor, target_actor and
    actor_opt leaves are [n_g, K, ...], while each agent keeps ONE critic (and target critic) for all of its
    sub-policies, the Q^{pi_i} of Eq. 9.
    """

    actor: dict
    critic: dict
    target_actor: dict
    target_critic: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState
    # infer_policies (MADDPG groups only): per group h, this group's fits of group h's policies, leaves
    # [n_g, n_h, ...] (agent k's fit of agent j at [k, j]; its fit of itself is kept but never used or trained)
    approx: tuple | None = None
    target_approx: tuple | None = None
    approx_opt: tuple | None = None
    # target_bound="reward_range": per agent [n_g, 2], the lowest and highest learnt reward seen (starting at 0, 0)
    reward_range: jax.Array | None = None


def critic_input(spec: AgentSpec, obs: tuple, act: tuple):
    """The critic's input for agent `spec`, batched over the leading axis B.

    obs: tuple over groups of [B, n_g, obs_dim_g]; act: tuple of [B, n_g, act_dim_g].
    MADDPG: all agents' observations, then all agents' actions, in env.agents order
    (openai `tf.concat(obs_ph_n + act_ph_n, 1)`). DDPG: [o_i, a_i].
    Example, simple_tag (3 adversaries [B, 3, 16], 1 good agent [B, 1, 14], actions of 5):
    MADDPG input = [o_adv0, o_adv1, o_adv2, o_good0, a_adv0, a_adv1, a_adv2, a_good0], size 62 + 20 = 82;
    DDPG input for adversary 1 = [o_adv1, a_adv1], size 21.
    """
    if spec.algo == "ddpg":
        return jnp.concatenate([obs[spec.group][:, spec.slot], act[spec.group][:, spec.slot]], -1)
    flat = lambda xs: [x.reshape(x.shape[0], -1) for x in xs]  # noqa: E731
    return jnp.concatenate(flat(obs) + flat(act), -1)


def _identity(x):
    return x


class MADDPG(ReplayLearner):
    """Learner for a set of agents, implementing `jaxmarl_pe.algos.learner.Learner`: `init(key)`, `on_reset`,
    `act(key, state, obs)`, `observe(state, item)` and `update(key, state, round_index, rounds)`; each round is
    `update_round(key, learners, sample_batch)` on its GroupLearners.

    Every switch of `MADDPGConfig` is resolved here, when the learner is built, into the function it selects (the
    reward the critic learns, the value transform, the target bound, the target and other agents' actions, the
    action sampler); the traced update only calls them.
    """

    def __init__(
        self,
        specs: tuple[AgentSpec, ...],
        config: MADDPGConfig,
        total_rounds: int = 1,
        replay: ReplayConfig = ReplayConfig(),
    ):
        """total_rounds: update rounds of the whole run (the horizon of `lr_decay="linear"`); replay: its sizes."""
        for s in specs:
            if s.algo not in ALGOS:
                raise ValueError(f"algorithm {s.algo!r} is not one of {ALGOS}")
        self.specs = tuple(specs)
        self.config = cfg = config
        self.num_groups = max(s.group for s in specs) + 1
        self.group_specs = tuple(tuple(s for s in specs if s.group == g) for g in range(self.num_groups))
        self.ensembles = any(s.ensemble > 1 for s in specs)  # Sec. 4.3: some team holds K sub-policies per agent
        if self.ensembles and cfg.infer_policies:
            raise ValueError("infer_policies=True with policy ensembles is not supported (fit which sub-policy?)")
        if self.ensembles and cfg.reward_norm == "buffer":
            raise ValueError("reward_norm='buffer' with policy ensembles is not supported (whose replay's moments?)")
        self.actors = tuple(MLP(cfg.hidden, gs[0].act_dim) for gs in self.group_specs)
        self.critics = tuple(
            (MLP(cfg.hidden, 1) if cfg.num_critics == 1 else Ensemble(cfg.hidden, cfg.num_critics))
            for _ in self.group_specs
        )
        joint = sum(s.obs_dim + s.act_dim for s in specs)
        self.critic_dims = tuple(
            (gs[0].obs_dim + gs[0].act_dim) if gs[0].algo == "ddpg" else joint for gs in self.group_specs
        )
        clip = gradient_clip(cfg.clip_mode, cfg.grad_clip)

        def lr(steps):
            if cfg.lr_decay == "constant":
                return cfg.lr
            return optax.linear_schedule(cfg.lr, cfg.lr * cfg.lr_end_frac, max(1, steps))

        self.critic_tx = optax.chain(clip, optax.adam(lr(total_rounds)))
        self.actor_tx = optax.chain(clip, optax.adam(lr(total_rounds // cfg.policy_delay)))
        # --- the switches, resolved into functions -------------------------------------------------------------
        self.learnt_reward = reward_transform(cfg.reward_norm, cfg.reward_scale)  # (r [B], stats) -> [B]
        # value_transform: the critics hold h(Q); y_h = h(bound(r + gamma h^-1(min_k Q'_h,k)))
        self.value_out, self.value_in = (
            (value_h_inv, value_h) if cfg.value_transform == "sqrt" else (_identity, _identity)
        )
        self.bounded = cfg.target_bound == "reward_range"
        self.continuous = cfg.action_mode == "continuous"
        self.target_deterministic = self.continuous or cfg.target_actions == "argmax"
        # a' of the policy fits (Sec. 4.2): (key, logits, chunks) -> actions
        self.fit_target_pick = (
            (lambda key, logits, chunks: distributions.mode(logits, chunks))
            if cfg.target_actions == "argmax"
            else self._gumbel
        )
        self.other_actions = {
            "replay": lambda key, learners, batch, index: batch["act"],
            "current": lambda key, learners, batch, index: self.act(key, learners, batch["obs"], context=index),
            "argmax": lambda key, learners, batch, index: self.act(
                key, learners, batch["obs"], deterministic=True, context=index
            ),
        }[cfg.actor_other_actions]
        self.delayed = cfg.policy_delay > 1
        self.per_agent_targets = cfg.target_update == "per_agent"
        self.sequential = cfg.update_order == "sequential"
        self.replay = Replay(specs, self.item_spec, replay, self.reward_moments, self.recent_window)

    # --- what its replay hands each round (`jaxmarl_pe.algos.replay`) -----------------------------------
    @property
    def reward_moments(self) -> bool:
        """True when minibatches must carry the replay's reward statistics (`reward_norm="buffer"`)."""
        return self.config.reward_norm == "buffer"

    @property
    def recent_window(self) -> int:
        """Transitions of `batch["recent"]` (the newest, for the policy fits), or 0 when no agent fits others."""
        return self.config.infer_window if self.config.infer_policies and self._any_infers() else 0

    def _infers(self, spec: AgentSpec) -> bool:
        """Whether agent `spec` fits the others' policies (MADDPG critics only: DDPG's never sees their actions)."""
        return self.config.infer_policies and spec.algo == "maddpg"

    def _any_infers(self) -> bool:
        return any(self._infers(s) for s in self.specs)

    def item_spec(self, float_dtype) -> dict:
        """One env step's replay item: obs and next_obs, tuples over groups of [n_g, obs_dim_g]; act [n_g, act_dim_g];
        rew [n_g]; terminated [] bool. Leaves are jax.ShapeDtypeStructs of `float_dtype` (terminated: bool)."""
        item = transition_spec(self.group_specs, float_dtype)
        if self.ensembles:  # every group's sub-policy index of the transition's episode (0 for single policies)
            item["policy_index"] = tuple(jax.ShapeDtypeStruct((), jnp.int32) for _ in self.group_specs)
        return item

    def zero_metrics(self) -> dict:
        """{critic_loss, actor_loss, q}: float32 zeros [num_agents], the metrics of a round that did not run."""
        names = ("critic_loss", "actor_loss", "q") + (("approx_loss", "approx_kl") if self._any_infers() else ())
        return {k: jnp.zeros((len(self.specs),)) for k in names}

    def on_reset(self, key, state, n: int) -> tuple | None:
        """The context of n new episodes: with ensembles each group's sub-policy (per group [n] int32, a team's
        draw shared by its groups); None without."""
        del state
        return self.replay.draw_policy_index(key, n)

    # --- construction --------------------------------------------------------------------------
    def init_agents(self, key) -> tuple[GroupLearner, ...]:
        """Fresh learners, one per group; targets initialised by `target_init`."""
        learners = []
        for g, gs in enumerate(self.group_specs):
            key, k_actor, k_critic = jax.random.split(key, 3)
            n = len(gs)
            init_one = lambda k: self.actors[g].init(k, jnp.zeros((gs[0].obs_dim,)))  # noqa: E731
            K = gs[0].ensemble
            if K == 1:
                init_actor = jax.vmap(init_one)
            else:  # [n, K] sub-policies, each its own init
                init_actor = jax.vmap(lambda k: jax.vmap(init_one)(jax.random.split(k, K)))
            init_critic = jax.vmap(lambda k: self.critics[g].init(k, jnp.zeros((self.critic_dims[g],))))
            actor, critic = init_actor(jax.random.split(k_actor, n)), init_critic(jax.random.split(k_critic, n))
            if self.config.target_init == "copy":
                target_actor, target_critic = actor, critic
            else:
                target_actor = init_actor(jax.random.split(jax.random.fold_in(k_actor, 1), n))
                target_critic = init_critic(jax.random.split(jax.random.fold_in(k_critic, 1), n))
            extra = infer.init_fits(self, jax.random.fold_in(k_actor, 2), n) if self._infers(gs[0]) else {}
            if self.bounded:
                extra["reward_range"] = jnp.zeros((n, 2))
            init_opt = jax.vmap(self.actor_tx.init) if K == 1 else jax.vmap(jax.vmap(self.actor_tx.init))
            learners.append(
                GroupLearner(
                    actor=actor,
                    critic=critic,
                    target_actor=target_actor,
                    target_critic=target_critic,
                    actor_opt=init_opt(actor),
                    critic_opt=jax.vmap(self.critic_tx.init)(critic),
                    **extra,
                )
            )
        return tuple(learners)

    # --- acting -----------------------------------------------------------------------------------
    def logits(self, g: int, params, obs_g, index=None):
        """Group g's actor logits. params stacked [n_g, ...]; obs_g [..., n_g, obs_dim] -> [..., n_g, act_dim].

        An ensemble group's params are [n_g, K, ...]: index [...] (obs_g's leading axes, e.g. [num_envs] or
        [B]) picks each row's sub-policy; every sub-policy is evaluated and the row's one is taken.
        """
        one = lambda p: jax.vmap(self.actors[g].apply, in_axes=(0, -2), out_axes=-2)(p, obs_g)  # noqa: E731
        if self.group_specs[g][0].ensemble == 1:
            return one(params)
        if index is None:
            raise ValueError(f"group {g} holds an ensemble of sub-policies: logits need its policy index")
        every = jax.vmap(one, in_axes=1, out_axes=-3)(params)  # [..., K, n_g, act_dim]
        pick = jnp.reshape(index, jnp.shape(index) + (1, 1, 1)).astype(jnp.int32)
        return jnp.take_along_axis(every, pick, axis=-3)[..., 0, :, :]

    def _gumbel(self, key, logits, chunks):
        return distributions.gumbel_softmax(key, logits, chunks, self.config.gumbel_temp, hard=self.config.hard_gumbel)

    def sample(self, key, g: int, params, obs_g, explore: bool = True, index=None):
        """Executed/stored actions of group g: Gumbel-softmax samples (discrete) or sigmoid (+ noise).

        obs_g: [..., n_g, obs_dim] -> (actions [..., n_g, act_dim], logits [..., n_g, act_dim]);
        index: an ensemble group's sub-policy per row (see `logits`).
        """
        logits = self.logits(g, params, obs_g, index)
        if self.continuous:
            action = distributions.squashed(logits)
            if explore:
                action = distributions.gaussian_explore(key, action, self.config.explore_std)
            return action, logits
        return self._gumbel(key, logits, self.group_specs[g][0].chunks), logits

    def _mode(self, deterministic, logits, chunks):
        """The noiseless action of `act(deterministic=...)`: True/"argmax" one-hot per chunk, "softmax" openai's
        soft mode (discrete); the sigmoid in the continuous mode."""
        if self.continuous:
            return distributions.squashed(logits)
        return (distributions.soft_mode if deterministic == "softmax" else distributions.mode)(logits, chunks)

    def act(
        self,
        key,
        learners,
        obs: tuple,
        deterministic: bool = False,
        which: str = "actor",
        context: tuple | None = None,
    ) -> tuple:
        """Actions of every group. obs: tuple of [..., n_g, obs_dim] -> tuple of [..., n_g, act_dim].

        deterministic: True (or "argmax") for the one-hot argmax per chunk (discrete) or the noiseless
        sigmoid (continuous); "softmax" for softmax(logits) per chunk, openai's `mode()` of its soft
        categorical (discrete only).
        which: "actor" or "target_actor", the networks that act.
        learners: the learner's state (`init`) or its GroupLearners alone (`init_agents`).
        context: `on_reset`'s, the policy index: a tuple over groups of [...] int (obs' leading axes), the
        sub-policy of each row for the groups of ensemble teams (ignored for the others); required when an
        ensemble acts.
        """
        learners, policy_index = agents_of(learners), context
        keys = jax.random.split(key, self.num_groups)
        out = []
        for g in range(self.num_groups):
            params = getattr(learners[g], which)
            index = None if policy_index is None else policy_index[g]
            if deterministic:
                logits = self.logits(g, params, obs[g], index)
                out.append(self._mode(deterministic, logits, self.group_specs[g][0].chunks))
            else:
                out.append(self.sample(keys[g], g, params, obs[g], index=index)[0])
        return tuple(out)

    def target_actions(self, key, learners, next_obs: tuple, policy_index: tuple | None = None) -> tuple:
        """a' of y: every group's target actor at next_obs (tuple of [B, n_g, obs_dim] -> [B, n_g, act_dim]), a
        Gumbel-softmax sample (openai), or the argmax / sigmoid under `target_actions="argmax"` / continuous."""
        return self.act(
            key,
            learners,
            next_obs,
            deterministic=self.target_deterministic,
            which="target_actor",
            context=policy_index,
        )

    # --- learning ---------------------------------------------------------------------------------
    def q_values(self, spec: AgentSpec, critic_params, obs, act):
        """Q_i for a batch from each of the num_critics critics: [B, K]."""
        return self.critics[spec.group].apply(critic_params, critic_input(spec, obs, act))

    def q_value(self, spec: AgentSpec, critic_params, obs, act):
        """Q_i for a batch (the first critic): [B]."""
        return self.q_values(spec, critic_params, obs, act)[:, 0]

    def critic_target(self, spec: AgentSpec, me: GroupLearner, batch, next_act):
        """y of agent `spec` for a minibatch, in the critics' units: [B]; and `me` with its reward range widened
        (`target_bound`). next_act: tuple of [B, n_g, act_dim], the next actions y is taken at."""
        q_next = self.q_values(spec, me.target_critic, batch["next_obs"], next_act)
        stats = tuple(x[spec.group][spec.slot] for x in batch["rew_stats"]) if self.reward_moments else None
        reward = self.learnt_reward(batch["rew"][spec.group][:, spec.slot], stats)
        not_done = 1.0 - batch["terminated"].astype(reward.dtype)
        y = td_target(reward, not_done, self.value_out(q_next), self.config.gamma)
        if self.bounded:  # the range first takes in this minibatch's rewards
            me = me.replace(reward_range=widen_range(me.reward_range, reward))
            y = bound_target(y, me.reward_range, self.config.gamma)
        return self.value_in(y), me

    def update_agent(self, key, spec: AgentSpec, learners, batch, actor_step=True, sub: int | None = None):
        """One critic step, one actor step and the target updates of agent `spec` (openai order).

        actor_step: [] bool, False skips the actor and target updates (policy_delay).
        sub: for an ensemble agent, the sub-policy k stepped (on a minibatch of its own replay D_i^(k)); the
        agent's one critic takes this step too. batch["policy_index"] (tuple over groups of [B]) then names
        every group's sub-policy of each transition's episode, for the next actions of y.
        Returns (the agent's new GroupLearner slice, metrics dict of scalars).
        """
        cfg = self.config
        k_next, k_act, k_other = jax.random.split(key, 3)
        whole = take(learners[spec.group], spec.slot)
        me = (
            whole
            if sub is None
            else whole.replace(
                actor=take(whole.actor, sub),
                target_actor=take(whole.target_actor, sub),
                actor_opt=take(whole.actor_opt, sub),
            )
        )
        policy_index = batch.get("policy_index")
        if self._infers(spec):  # Sec. 4.2: one fit step on the newest transitions, then y from the fits' targets
            me, fit_metrics = infer.fit_policies(self, spec, me, learners, batch)
            next_act = infer.fitted_target_actions(self, jax.random.fold_in(key, 7), spec, me, batch["next_obs"])
        else:
            fit_metrics = {"approx_loss": jnp.zeros(()), "approx_kl": jnp.zeros(())} if self._any_infers() else {}
            next_act = self.target_actions(k_next, learners, batch["next_obs"], policy_index)
        target, me = self.critic_target(spec, me, batch, next_act)

        def critic_loss(params):
            q = self.q_values(spec, params, batch["obs"], batch["act"])
            return critic_loss_fn(q, target, cfg.q_reg), q

        (c_loss, q), c_grad = jax.value_and_grad(critic_loss, has_aux=True)(me.critic)
        c_upd, critic_opt = self.critic_tx.update(c_grad, me.critic_opt, me.critic)
        critic = optax.apply_updates(me.critic, c_upd)
        others = self.other_actions(k_other, learners, batch, policy_index)

        def actor_loss(params):
            obs_g = batch["obs"][spec.group][:, spec.slot]
            logits = self.actors[spec.group].apply(params, obs_g)
            mine = distributions.squashed(logits) if self.continuous else self._gumbel(k_act, logits, spec.chunks)
            acts = list(others)
            acts[spec.group] = acts[spec.group].at[:, spec.slot].set(mine)
            return actor_loss_fn(self.q_value(spec, critic, batch["obs"], tuple(acts)), logits, cfg.logit_reg)

        a_loss, a_grad = jax.value_and_grad(actor_loss)(me.actor)
        a_upd, actor_opt = self.actor_tx.update(a_grad, me.actor_opt, me.actor)
        actor = optax.apply_updates(me.actor, a_upd)
        if self.delayed:
            actor, actor_opt = select(actor_step, (actor, actor_opt), (me.actor, me.actor_opt))
        new = me.replace(actor=actor, critic=critic, actor_opt=actor_opt, critic_opt=critic_opt)
        if self.per_agent_targets:
            new = self.soft_update(new, actor_step)
        if sub is not None:  # the stepped sub-policy back into the agent's ensemble
            new = new.replace(
                actor=put(whole.actor, sub, new.actor),
                target_actor=put(whole.target_actor, sub, new.target_actor),
                actor_opt=put(whole.actor_opt, sub, new.actor_opt),
            )
        return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q": jnp.mean(q[:, 0]), **fit_metrics}

    def soft_update(self, learner: GroupLearner, actor_step=True) -> GroupLearner:
        """Polyak-average the targets of one agent (or a stacked group, sub-policies and all) towards its online
        networks."""
        new = learner.replace(
            target_actor=polyak(learner.target_actor, learner.actor, self.config.tau),
            target_critic=polyak(learner.target_critic, learner.critic, self.config.tau),
        )
        return select(actor_step, new, learner) if self.delayed else new

    def update_round(self, key, learners, sample_batch: Callable, round_index=0):
        """One update round: every agent once, each on its own minibatch (openai samples per agent).

        sample_batch(key) -> batch (see module docstring); an ensemble agent's sub-policy k draws its own
        minibatches from its replay, sample_batch(key, (group, k)). round_index: [] int, the rounds done
        before this one (for policy_delay). Returns (learners, metrics) with metrics dict of
        [num_agents] arrays in env.agents order (an ensemble agent's: the mean over its sub-policies' steps).
        Sec. 4.3: each round steps every sub-policy k of an ensemble agent once, in order k = 0..K-1, each step
        a critic step of the agent's shared critic and an actor step of sub-policy k, on a minibatch of D_i^(k).
        """
        snapshot = learners
        actor_step = (round_index % self.config.policy_delay) == 0
        metrics = []
        for i, spec in enumerate(self.specs):
            k_batch, k_upd = jax.random.split(jax.random.fold_in(key, i))
            subs = [None] if spec.ensemble == 1 else list(range(spec.ensemble))
            steps = []
            for sub in subs:
                if sub is None:
                    batch = sample_batch(k_batch)
                else:
                    batch = sample_batch(jax.random.fold_in(k_batch, sub), (spec.group, sub))
                source = learners if self.sequential else snapshot
                k = k_upd if sub is None else jax.random.fold_in(k_upd, sub)
                if sub is not None and not self.sequential:
                    # the agent's own earlier sub-policy steps still carry over (its critic is shared)
                    source = tuple(
                        put(lg, spec.slot, take(learners[spec.group], spec.slot)) if g == spec.group else lg
                        for g, lg in enumerate(snapshot)
                    )
                new, m = self.update_agent(k, spec, source, batch, actor_step, sub=sub)
                learners = tuple(put(lg, spec.slot, new) if g == spec.group else lg for g, lg in enumerate(learners))
                steps.append(m)
            metrics.append({name: sum(m[name] for m in steps) / len(steps) for name in steps[0]})
        if not self.per_agent_targets:
            learners = tuple(self.soft_update(lg, actor_step) for lg in learners)
        return learners, {k: jnp.stack([m[k] for m in metrics]) for k in metrics[0]}
