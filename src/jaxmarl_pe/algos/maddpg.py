"""MADDPG and DDPG (Lowe et al. 2017), faithful to openai/maddpg `maddpg/trainer/maddpg.py` by default.

Agents come in groups (consecutive agents with the same shapes, see `jaxmarl_pe.envs.Group`);
every per-agent pytree is stored stacked over its group's agents ([n_g, ...] leaves). This module
knows nothing of environments or buffers: the trainer hands it `AgentSpec`s and a `sample_batch`
function. A batch is a dict of tuples over groups:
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
from jaxmarl_pe.networks import MLP

ALGOS = ("maddpg", "ddpg")


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """Static description of one agent."""

    group: int  # index of its group
    slot: int  # index inside the group
    obs_dim: int
    chunks: tuple[int, ...]  # categorical chunk sizes of the action vector, e.g. (5,) or (5, 10)
    algo: str  # "maddpg" or "ddpg"

    @property
    def act_dim(self) -> int:
        """Length of the action vector."""
        return sum(self.chunks)


@dataclasses.dataclass(frozen=True)
class MADDPGConfig:
    """Learner hyperparameters; defaults are openai/maddpg's (`experiments/train.py`, `trainer/maddpg.py`)."""

    hidden: tuple[int, ...] = (64, 64)  # MLP widths of actor and critic
    lr: float = 1e-2  # Adam learning rate, actor and critic
    gamma: float = 0.95  # discount
    tau: float = 0.01  # Polyak rate of the target networks
    grad_clip: float = 0.5  # gradient norm bound
    clip_mode: str = "per_tensor"  # "per_tensor" (openai) | "global"
    logit_reg: float = 1e-3  # weight of mean(logits^2) in the actor loss
    actor_other_actions: str = "replay"  # "replay" (openai) | "current"
    update_order: str = "sequential"  # "sequential" (openai) | "simultaneous"
    hard_gumbel: bool = False  # straight-through Gumbel-softmax
    action_mode: str = "discrete"  # "discrete" (Gumbel-softmax) | "continuous" (sigmoid + Gaussian noise)
    explore_std: float = 0.1  # Gaussian exploration std of the continuous mode

    CHOICES = {"clip_mode": ("per_tensor", "global"), "actor_other_actions": ("replay", "current"),
               "update_order": ("sequential", "simultaneous"), "action_mode": ("discrete", "continuous")}

    def __post_init__(self):
        for name, valid in self.CHOICES.items():
            if getattr(self, name) not in valid:
                raise ValueError(f"{name}={getattr(self, name)!r} is not one of {valid}")


@struct.dataclass
class GroupLearner:
    """Parameters and optimizer states of one group, every leaf stacked [n_g, ...]."""

    actor: dict
    critic: dict
    target_actor: dict
    target_critic: dict
    actor_opt: optax.OptState
    critic_opt: optax.OptState


def clip_per_tensor(max_norm: float) -> optax.GradientTransformation:
    """TF's `clip_by_norm` on every tensor separately: g * max_norm / max(|g|, max_norm)."""

    def update(updates, state, params=None):
        del params
        scale = lambda g: g * (max_norm / jnp.maximum(jnp.sqrt(jnp.sum(jnp.square(g))), max_norm))  # noqa: E731
        return jax.tree.map(scale, updates), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


def take(tree, k: int):
    """Agent k's slice of a group-stacked pytree."""
    return jax.tree.map(lambda x: x[k], tree)


def put(tree, k: int, sub):
    """Write agent k's slice back into a group-stacked pytree."""
    return jax.tree.map(lambda x, y: x.at[k].set(y), tree, sub)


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


class MADDPG:
    """Learner for a set of agents. `init(key)`, `act(key, learners, obs)`, `update(key, learners, sample_batch)`."""

    def __init__(self, specs: tuple[AgentSpec, ...], config: MADDPGConfig):
        for s in specs:
            if s.algo not in ALGOS:
                raise ValueError(f"algorithm {s.algo!r} is not one of {ALGOS}")
        self.specs = tuple(specs)
        self.config = config
        self.num_groups = max(s.group for s in specs) + 1
        self.group_specs = tuple(tuple(s for s in specs if s.group == g) for g in range(self.num_groups))
        self.actors = tuple(MLP(config.hidden, gs[0].act_dim) for gs in self.group_specs)
        self.critics = tuple(MLP(config.hidden, 1) for _ in self.group_specs)
        joint = sum(s.obs_dim + s.act_dim for s in specs)
        self.critic_dims = tuple((gs[0].obs_dim + gs[0].act_dim) if gs[0].algo == "ddpg" else joint
                                 for gs in self.group_specs)
        clip = clip_per_tensor(config.grad_clip) if config.clip_mode == "per_tensor" \
            else optax.clip_by_global_norm(config.grad_clip)
        self.tx = optax.chain(clip, optax.adam(config.lr))

    # --- construction --------------------------------------------------------------------------
    def init(self, key) -> tuple[GroupLearner, ...]:
        """Fresh learners, one per group, with targets equal to the online networks."""
        learners = []
        for g, gs in enumerate(self.group_specs):
            key, k_actor, k_critic = jax.random.split(key, 3)
            n = len(gs)
            actor = jax.vmap(lambda k: self.actors[g].init(k, jnp.zeros((gs[0].obs_dim,))))(
                jax.random.split(k_actor, n))
            critic = jax.vmap(lambda k: self.critics[g].init(k, jnp.zeros((self.critic_dims[g],))))(
                jax.random.split(k_critic, n))
            learners.append(GroupLearner(actor=actor, critic=critic, target_actor=actor, target_critic=critic,
                                         actor_opt=jax.vmap(self.tx.init)(actor),
                                         critic_opt=jax.vmap(self.tx.init)(critic)))
        return tuple(learners)

    # --- acting -----------------------------------------------------------------------------------
    def logits(self, g: int, params, obs_g):
        """Group g's actor logits. params stacked [n_g, ...]; obs_g [..., n_g, obs_dim] -> [..., n_g, act_dim]."""
        return jax.vmap(self.actors[g].apply, in_axes=(0, -2), out_axes=-2)(params, obs_g)

    def sample(self, key, g: int, params, obs_g, explore: bool = True):
        """Executed/stored actions of group g: Gumbel-softmax samples (discrete) or sigmoid (+ noise).

        obs_g: [..., n_g, obs_dim] -> (actions [..., n_g, act_dim], logits [..., n_g, act_dim]).
        """
        logits = self.logits(g, params, obs_g)
        chunks = self.group_specs[g][0].chunks
        if self.config.action_mode == "continuous":
            action = distributions.squashed(logits)
            if explore:
                action = distributions.gaussian_explore(key, action, self.config.explore_std)
            return action, logits
        return distributions.gumbel_softmax(key, logits, chunks, hard=self.config.hard_gumbel), logits

    def act(self, key, learners, obs: tuple, deterministic: bool = False) -> tuple:
        """Actions of every group. obs: tuple of [..., n_g, obs_dim] -> tuple of [..., n_g, act_dim].

        deterministic: one-hot argmax per chunk (discrete) or the noiseless sigmoid (continuous).
        """
        keys = jax.random.split(key, self.num_groups)
        out = []
        for g in range(self.num_groups):
            if deterministic:
                logits = self.logits(g, learners[g].actor, obs[g])
                out.append(distributions.squashed(logits) if self.config.action_mode == "continuous"
                           else distributions.mode(logits, self.group_specs[g][0].chunks))
            else:
                out.append(self.sample(keys[g], g, learners[g].actor, obs[g])[0])
        return tuple(out)

    def _target_actions(self, key, learners, next_obs):
        keys = jax.random.split(key, self.num_groups)
        deterministic = self.config.action_mode == "continuous"
        return tuple(self.sample(keys[g], g, learners[g].target_actor, next_obs[g], explore=not deterministic)[0]
                     for g in range(self.num_groups))

    # --- learning ---------------------------------------------------------------------------------
    def q_value(self, spec: AgentSpec, critic_params, obs, act):
        """Q_i for a batch: [B]."""
        return self.critics[spec.group].apply(critic_params, critic_input(spec, obs, act))[:, 0]

    def update_agent(self, key, spec: AgentSpec, learners, batch):
        """One critic step, one actor step and the target updates of agent `spec` (openai order).

        Returns (the agent's new GroupLearner slice, metrics dict of scalars).
        """
        cfg = self.config
        k_next, k_act, k_other = jax.random.split(key, 3)
        me = take(learners[spec.group], spec.slot)
        next_act = self._target_actions(k_next, learners, batch["next_obs"])
        q_next = self.q_value(spec, me.target_critic, batch["next_obs"], next_act)
        reward = batch["rew"][spec.group][:, spec.slot]
        not_done = 1.0 - batch["terminated"].astype(reward.dtype)
        target = jax.lax.stop_gradient(reward + cfg.gamma * not_done * q_next)

        def critic_loss(params):
            q = self.q_value(spec, params, batch["obs"], batch["act"])
            return jnp.mean(jnp.square(q - target)), q

        (c_loss, q), c_grad = jax.value_and_grad(critic_loss, has_aux=True)(me.critic)
        c_upd, critic_opt = self.tx.update(c_grad, me.critic_opt, me.critic)
        critic = optax.apply_updates(me.critic, c_upd)

        if cfg.actor_other_actions == "current":
            others = self.act(k_other, learners, batch["obs"])
        else:
            others = batch["act"]

        def actor_loss(params):
            obs_g = batch["obs"][spec.group][:, spec.slot]
            logits = self.actors[spec.group].apply(params, obs_g)
            if cfg.action_mode == "continuous":
                mine = distributions.squashed(logits)
            else:
                mine = distributions.gumbel_softmax(k_act, logits, spec.chunks, hard=cfg.hard_gumbel)
            acts = list(others)
            acts[spec.group] = acts[spec.group].at[:, spec.slot].set(mine)
            pg = -jnp.mean(self.q_value(spec, critic, batch["obs"], tuple(acts)))
            return pg + cfg.logit_reg * jnp.mean(jnp.square(logits))

        a_loss, a_grad = jax.value_and_grad(actor_loss)(me.actor)
        a_upd, actor_opt = self.tx.update(a_grad, me.actor_opt, me.actor)
        actor = optax.apply_updates(me.actor, a_upd)
        polyak = lambda t, p: (1.0 - cfg.tau) * t + cfg.tau * p  # noqa: E731
        new = GroupLearner(actor=actor, critic=critic,
                           target_actor=jax.tree.map(polyak, me.target_actor, actor),
                           target_critic=jax.tree.map(polyak, me.target_critic, critic),
                           actor_opt=actor_opt, critic_opt=critic_opt)
        return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q": jnp.mean(q)}

    def update(self, key, learners, sample_batch: Callable):
        """One update round: every agent once, each on its own minibatch (openai samples per agent).

        sample_batch(key) -> batch (see module docstring). Returns (learners, metrics) with metrics
        dict of [num_agents] arrays in env.agents order.
        """
        snapshot = learners
        metrics = []
        for i, spec in enumerate(self.specs):
            k_batch, k_upd = jax.random.split(jax.random.fold_in(key, i))
            batch = sample_batch(k_batch)
            source = learners if self.config.update_order == "sequential" else snapshot
            new, m = self.update_agent(k_upd, spec, source, batch)
            learners = tuple(put(lg, spec.slot, new) if g == spec.group else lg for g, lg in enumerate(learners))
            metrics.append(m)
        return learners, {k: jnp.stack([m[k] for m in metrics]) for k in metrics[0]}
