"""MADDPG's update round (`jaxmarl_pe.algos.maddpg`): every agent's critic step, actor step and target updates, in
openai's order, on minibatches of the learner's replay.

These functions take the `MADDPG` learner that owns the networks, optimizers and the functions its switches
selected when it was built (`learner.learnt_reward`, `value_out` / `value_in`, `other_actions`, ...); the learner's
methods of the same names call them. `me` is one agent's `GroupLearner` slice (leaves [...] of one agent, or
[K, ...] of an ensemble agent's sub-policies), `learners` the tuple over groups of stacked GroupLearners.
"""

from __future__ import annotations

from typing import Callable

import jax
import jax.numpy as jnp
import optax

from jaxmarl_pe import distributions
from jaxmarl_pe.algos import infer, popart
from jaxmarl_pe.algos.common import AgentSpec, polyak, put, select, take
from jaxmarl_pe.algos.losses import actor_loss_fn, bound_target, critic_loss_fn, td_target, widen_range


def critic_target(learner, spec: AgentSpec, me, batch, next_act):
    """y of agent `spec` for a minibatch, in the critics' units: [B]; and `me` with its reward range widened
    (`target_bound`). next_act: tuple of [B, n_g, act_dim], the next actions y is taken at."""
    q_next = learner.q_values(spec, me.target_critic, batch["next_obs"], next_act, me.popart)
    stats = tuple(x[spec.group][spec.slot] for x in batch["rew_stats"]) if learner.reward_moments else None
    reward = learner.learnt_reward(batch["rew"][spec.group][:, spec.slot], stats)
    not_done = 1.0 - batch["terminated"].astype(reward.dtype)
    y = td_target(reward, not_done, learner.value_out(q_next), learner.config.gamma, learner.config.twin_min_weight)
    if learner.bounded:  # the range first takes in this minibatch's rewards
        me = me.replace(reward_range=widen_range(me.reward_range, reward))
        y = bound_target(y, me.reward_range, learner.config.gamma)
    return learner.value_in(y), me


def popart_step(learner, me, target, group: int):
    """critic_norm="popart": the agent's moments moved towards this minibatch's y ([B], the critics' units), the last
    layer of its critic and target critic rescaled so that both keep their Q = sigma n + mu under the new moments
    (`popart.preserve_outputs`). Returns (`me` with them, the normalised target (y - mu') / sigma' [B])."""
    moments = popart.update_moments(me.popart, target, learner.config.popart_beta)
    last = f"Dense_{len(learner.critics[group].hidden)}"  # every critic head's output layer (`networks.MLP`)
    keep = lambda params: popart.preserve_outputs(params, me.popart, moments, last)  # noqa: E731
    me = me.replace(critic=keep(me.critic), target_critic=keep(me.target_critic), popart=moments)
    return me, popart.normalise(target, moments)


def update_agent(
    learner, key, spec: AgentSpec, learners, batch, actor_step=True, sub: int | None = None, message_weight=None
):
    """One critic step, one actor step and the target updates of agent `spec` (openai order).

    actor_step: [] bool, False skips the actor and target updates (policy_delay).
    message_weight: the message penalty's weight this round ([] or a float; None: `message_logit_reg`).
    sub: for an ensemble agent, the sub-policy k stepped (on a minibatch of its own replay D_i^(k)); the
    agent's one critic takes this step too. batch["policy_index"] (tuple over groups of [B]) then names
    every group's sub-policy of each transition's episode, for the next actions of y.
    Returns (the agent's new GroupLearner slice, metrics dict of scalars).
    """
    cfg = learner.config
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
    if learner._infers(spec):  # Sec. 4.2: one fit step on the newest transitions, then y from the fits' targets
        me, fit_metrics = infer.fit_policies(learner, spec, me, learners, batch)
        next_act = infer.fitted_target_actions(learner, jax.random.fold_in(key, 7), spec, me, batch["next_obs"])
    else:
        fit_metrics = {"approx_loss": jnp.zeros(()), "approx_kl": jnp.zeros(())} if learner._any_infers() else {}
        next_act = learner.target_actions(k_next, learners, batch["next_obs"], policy_index)
    target, me = learner.critic_target(spec, me, batch, next_act)
    if learner.popart:  # the critics now regress their normalised outputs on the normalised y
        me, target = popart_step(learner, me, target, spec.group)

    def critic_loss(params):
        q = learner.q_values(spec, params, batch["obs"], batch["act"])
        return critic_loss_fn(q, target, cfg.q_reg), q

    (c_loss, q), c_grad = jax.value_and_grad(critic_loss, has_aux=True)(me.critic)
    c_upd, critic_opt = learner.critic_txs[spec.group].update(c_grad, me.critic_opt, me.critic)
    critic = optax.apply_updates(me.critic, c_upd)
    others = learner.other_actions(k_other, learners, batch, policy_index)

    def actor_loss(params):
        obs_g = batch["obs"][spec.group][:, spec.slot]
        logits = learner.actors[spec.group].apply(params, obs_g)
        mine = distributions.squashed(logits) if learner.continuous else learner._gumbel(k_act, logits, spec.chunks)
        acts = list(others)
        acts[spec.group] = acts[spec.group].at[:, spec.slot].set(mine)
        q = learner.actor_value(learner.q_value(spec, critic, batch["obs"], tuple(acts), me.popart))
        weight = cfg.message_logit_reg if message_weight is None else message_weight
        return actor_loss_fn(q, logits, cfg.logit_reg, weight, spec.message)

    a_loss, a_grad = jax.value_and_grad(actor_loss)(me.actor)
    a_upd, actor_opt = learner.actor_txs[spec.group].update(a_grad, me.actor_opt, me.actor)
    actor = optax.apply_updates(me.actor, a_upd)
    if learner.delayed:
        actor, actor_opt = select(actor_step, (actor, actor_opt), (me.actor, me.actor_opt))
    new = me.replace(actor=actor, critic=critic, actor_opt=actor_opt, critic_opt=critic_opt)
    if learner.per_agent_targets:
        new = learner.soft_update(new, spec.group, actor_step)
    if sub is not None:  # the stepped sub-policy back into the agent's ensemble
        new = new.replace(
            actor=put(whole.actor, sub, new.actor),
            target_actor=put(whole.target_actor, sub, new.target_actor),
            actor_opt=put(whole.actor_opt, sub, new.actor_opt),
        )
    q = q if me.popart is None else popart.denormalise(q, me.popart)  # the logged q: Q, not n
    return new, {"critic_loss": c_loss, "actor_loss": a_loss, "q": jnp.mean(q[:, 0]), **fit_metrics}


def soft_update(learner, group_learner, group: int, actor_step=True):
    """Polyak-average the targets of one agent (or a stacked group, sub-policies and all) of `group` towards its
    online networks, at its team's tau (`learner.taus[group]`: `good_tau` / `adversary_tau`, null: `tau`)."""
    tau = learner.taus[group]
    new = group_learner.replace(
        target_actor=polyak(group_learner.target_actor, group_learner.actor, tau),
        target_critic=polyak(group_learner.target_critic, group_learner.critic, tau),
    )
    return select(actor_step, new, group_learner) if learner.delayed else new


def update_round(learner, key, learners, sample_batch: Callable, round_index=0):
    """One update round: every agent once, each on its own minibatch (openai samples per agent).

    sample_batch(key) -> batch (see `jaxmarl_pe.algos.maddpg`'s module docstring); an ensemble agent's sub-policy
    k draws its own minibatches from its replay, sample_batch(key, (group, k)). round_index: [] int, the rounds done
    before this one (for policy_delay). Returns (learners, metrics) with metrics dict of
    [num_agents] arrays in env.agents order (an ensemble agent's: the mean over its sub-policies' steps).
    Sec. 4.3: each round steps every sub-policy k of an ensemble agent once, in order k = 0..K-1, each step
    a critic step of the agent's shared critic and an actor step of sub-policy k, on a minibatch of D_i^(k).
    """
    snapshot = learners
    actor_step = (round_index % learner.config.policy_delay) == 0
    message_weight = learner.message_weight(round_index)
    metrics = []
    for i, spec in enumerate(learner.specs):
        k_batch, k_upd = jax.random.split(jax.random.fold_in(key, i))
        subs = [None] if spec.ensemble == 1 else list(range(spec.ensemble))
        steps = []
        for sub in subs:
            if sub is None:
                batch = sample_batch(k_batch)
            else:
                batch = sample_batch(jax.random.fold_in(k_batch, sub), (spec.group, sub))
            source = learners if learner.sequential else snapshot
            k = k_upd if sub is None else jax.random.fold_in(k_upd, sub)
            if sub is not None and not learner.sequential:
                # the agent's own earlier sub-policy steps still carry over (its critic is shared)
                source = tuple(
                    put(lg, spec.slot, take(learners[spec.group], spec.slot)) if g == spec.group else lg
                    for g, lg in enumerate(snapshot)
                )
            new, m = learner.update_agent(k, spec, source, batch, actor_step, sub=sub, message_weight=message_weight)
            learners = tuple(put(lg, spec.slot, new) if g == spec.group else lg for g, lg in enumerate(learners))
            steps.append(m)
        metrics.append({name: sum(m[name] for m in steps) / len(steps) for name in steps[0]})
    if not learner.per_agent_targets:
        learners = tuple(learner.soft_update(lg, g, actor_step) for g, lg in enumerate(learners))
    return learners, {k: jnp.stack([m[k] for m in metrics]) for k in metrics[0]}
