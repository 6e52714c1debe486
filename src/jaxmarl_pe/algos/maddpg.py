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
  Per team, `good_*` and `adversary_*` (null by default: the shared value): `*_lr`, `*_tau`, `*_critic_hidden`.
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
the goal; the actor ascends h(Q), the same argmax per state since h is increasing, or with
`actor_objective="q"` Q itself, in the reward's units, which keeps logit_reg's weight against the value openai's).
The lever of the one-preset study (experiments/preset_study.py), off by default: `target_bound="reward_range"` clips
y to [min(0, r_lo), max(0, r_hi)] / (1 - gamma), where [r_lo, r_hi] is the range of the rewards the critic has
learnt from so far (each minibatch widens it; `GroupLearner.reward_range`). No policy earns more per step than the
largest reward, and the time limit bootstraps, so the bound never cuts a true value: it cuts only the runaway
bootstrapped overestimates that value_drift.py measures (+89 per step implied against -0.34 realised).
`critic_norm="popart"` (off by default, `algos.popart`): the critic learns (Q - mu) / sigma, mu and sigma running
moments of its targets (`GroupLearner.popart`); every Q read (`q_values` given the moments) is sigma n + mu.
Policy ensembles (Sec. 4.3, `AgentSpec.ensemble` = K > 1, chosen per team by the trainer): each agent of the
team holds K sub-policies (actor leaves [n_g, K, ...]) and one critic. Acting takes `policy_index`, the episode's
sub-policy of every group (drawn per episode by `on_reset`, shared by a team, and handed back by the trainer as
`act`'s and `observe`'s context); replay items carry it, so that y takes every agent's next action from the target
of the sub-policy that acted in that episode. Each round steps every sub-policy on a minibatch of its own replay
D_i^(k) (`sample_batch(key, (group, k))`), the shared critic with it.
One knowing deviation: optax's Adam puts epsilon on the bias-corrected second moment, TF1's on the
uncorrected one (a difference only while the moments are tiny).
The family's other modules: `maddpg_config` (`MADDPGConfig`, `ALGOS`), `maddpg_switches` (what each switch selects
when the learner is built), `maddpg_update` (the update round), `losses` and `infer`; this module re-exports the
names others import from it (`__all__`).
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxmarl_pe import distributions
from jaxmarl_pe.algos import infer, maddpg_switches, maddpg_update, popart
from jaxmarl_pe.algos.common import (
    AgentSpec,
    clip_per_tensor,
    polyak,
    put,
    take,
)
from jaxmarl_pe.algos.losses import (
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
from jaxmarl_pe.algos.maddpg_config import ALGOS, MADDPGConfig
from jaxmarl_pe.algos.replay import Replay, ReplayConfig, ReplayLearner, agents_of, transition_spec
from jaxmarl_pe.networks import MLP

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
    # critic_norm="popart": per agent [n_g, 2], the running (mu, nu) of its critic's targets (starting at 0, 1)
    popart: jax.Array | None = None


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


class MADDPG(ReplayLearner):
    """Learner for a set of agents, implementing `jaxmarl_pe.algos.learner.Learner`: `init(key)`, `on_reset`,
    `act(key, state, obs)`, `observe(state, item)` and `update(key, state, round_index, rounds)`; each round is
    `update_round(key, learners, sample_batch)` on its GroupLearners.

    Every switch of `MADDPGConfig` is resolved here, when the learner is built (`maddpg_switches`), into the
    function it selects (the reward the critic learns, the value transform, the target bound, the target and other
    agents' actions, the action sampler); the traced update (`maddpg_update`) only calls them.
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
        joint = sum(s.obs_dim + s.act_dim for s in specs)
        self.critic_dims = tuple(
            (gs[0].obs_dim + gs[0].act_dim) if gs[0].algo == "ddpg" else joint for gs in self.group_specs
        )
        self.critics, self.critic_txs, self.actor_txs, self.taus = maddpg_switches.per_group(self, total_rounds)
        self.message_weight = maddpg_switches.message_weight(cfg, total_rounds)  # round_index -> []
        # --- the switches, resolved into functions (`maddpg_switches`) -------------------------------------------
        self.learnt_reward = reward_transform(cfg.reward_norm, cfg.reward_scale)  # (r [B], stats) -> [B]
        # value_transform: the critics hold h(Q); y_h = h(bound(r + gamma h^-1(min_k Q'_h,k)))
        self.value_out, self.value_in = maddpg_switches.value_transform(cfg)
        self.actor_value = maddpg_switches.actor_value(cfg)  # critic output [B] -> the value the actor ascends
        self.bounded = cfg.target_bound == "reward_range"
        self.popart = cfg.critic_norm == "popart"
        self.continuous = cfg.action_mode == "continuous"
        self.target_deterministic = self.continuous or cfg.target_actions == "argmax"
        # a' of the policy fits (Sec. 4.2): (key, logits, chunks) -> actions
        self.fit_target_pick = maddpg_switches.fit_target_pick(self)
        self.other_actions = maddpg_switches.other_actions(self)  # (key, learners, batch, index) -> actions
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
            extra = infer.init_fits(self, jax.random.fold_in(k_actor, 2), g) if self._infers(gs[0]) else {}
            if self.bounded:
                extra["reward_range"] = jnp.zeros((n, 2))
            if self.popart:
                extra["popart"] = popart.init_moments(n)
            init_opt = jax.vmap(self.actor_txs[g].init) if K == 1 else jax.vmap(jax.vmap(self.actor_txs[g].init))
            learners.append(
                GroupLearner(
                    actor=actor,
                    critic=critic,
                    target_actor=target_actor,
                    target_critic=target_critic,
                    actor_opt=init_opt(actor),
                    critic_opt=jax.vmap(self.critic_txs[g].init)(critic),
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
    def q_values(self, spec: AgentSpec, critic_params, obs, act, moments=None):
        """Q_i for a batch from each of the num_critics critics: [B, K]. moments: under critic_norm="popart" the
        agent's [2] statistics (its row of `GroupLearner.popart`), for Q = sigma n + mu; None: the networks'
        outputs as they are (Q under critic_norm="none", the normalised n under "popart")."""
        q = self.critics[spec.group].apply(critic_params, critic_input(spec, obs, act))
        return q if moments is None else popart.denormalise(q, moments)

    def q_value(self, spec: AgentSpec, critic_params, obs, act, moments=None):
        """Q_i for a batch (the first critic): [B]; moments as `q_values`'."""
        return self.q_values(spec, critic_params, obs, act, moments)[:, 0]

    def critic_target(self, spec: AgentSpec, me: GroupLearner, batch, next_act):
        """y of agent `spec` for a minibatch, in the critics' units: [B]; and `me` with its reward range widened
        (`maddpg_update.critic_target`)."""
        return maddpg_update.critic_target(self, spec, me, batch, next_act)

    def update_agent(
        self, key, spec: AgentSpec, learners, batch, actor_step=True, sub: int | None = None, message_weight=None
    ):
        """One critic step, one actor step and the target updates of agent `spec` (`maddpg_update.update_agent`).
        Returns (the agent's new GroupLearner slice, metrics dict of scalars)."""
        return maddpg_update.update_agent(self, key, spec, learners, batch, actor_step, sub, message_weight)

    def soft_update(self, learner: GroupLearner, group: int, actor_step=True) -> GroupLearner:
        """Polyak-average the targets of one agent (or a stacked group, sub-policies and all) of `group` towards its
        online networks, at its team's tau (`maddpg_update.soft_update`)."""
        return maddpg_update.soft_update(self, learner, group, actor_step)

    def update_round(self, key, learners, sample_batch: Callable, round_index=0):
        """One update round: every agent once, each on its own minibatch (`maddpg_update.update_round`).
        Returns (learners, metrics) with metrics dict of [num_agents] arrays in env.agents order."""
        return maddpg_update.update_round(self, key, learners, sample_batch, round_index)
