"""Sec. 4.2 of the paper, inferring other agents' policies: each MADDPG agent fits every other agent's policy from
its actions and builds its target y from those fits' target policies (`MADDPGConfig.infer_policies`).

A group's fits are stacked per fitted group h, leaves [n_g, n_h, ...] (agent k's fit of agent j at [k, j]; its fit
of itself is kept but never used or trained). An agent's fits learn at its team's learning rate and Polyak rate, as
its critic (`good_lr` / `adversary_lr`, `good_tau` / `adversary_tau`; null: `lr`, `tau`). These functions take the
`MADDPG` learner that owns the networks.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import optax

from jaxmarl_pe import distributions
from jaxmarl_pe.algos.common import AgentSpec, polyak
from jaxmarl_pe.algos.losses import approx_loss_fn


def init_fits(learner, key, g: int) -> dict:
    """approx, target_approx, approx_opt of group g's n agents: per group h, leaves [n, n_h, ...]."""
    n, approx, target, opt = len(learner.group_specs[g]), [], [], []
    for h, hs in enumerate(learner.group_specs):
        k = jax.random.fold_in(key, h)
        init = jax.vmap(jax.vmap(lambda kk, h=h, hs=hs: learner.actors[h].init(kk, jnp.zeros((hs[0].obs_dim,)))))
        keys = lambda base: jax.random.split(base, n * len(hs)).reshape(n, len(hs))  # noqa: E731
        params = init(keys(k))
        approx.append(params)
        target.append(params if learner.config.target_init == "copy" else init(keys(jax.random.fold_in(k, 1))))
        opt.append(jax.vmap(jax.vmap(learner.critic_txs[g].init))(params))
    return {"approx": tuple(approx), "target_approx": tuple(target), "approx_opt": tuple(opt)}


def fit_policies(learner, spec: AgentSpec, me, learners, batch):
    """Agent `spec`'s fit step (Eq. 7) of every other agent's policy, then the fits' Polyak target updates.

    me: the agent's GroupLearner slice (fits: per group h, leaves [n_h, ...]); batch["recent"]: the newest
    transitions (obs, act: tuples of [W, n_h, dim]). Its fit of itself is left as it is. Returns (me with new
    fits, {approx_loss: the mean fit loss, approx_kl: the mean KL(fit's target || the agent's target policy) on the
    minibatch's observations}), means over the other agents.
    """
    cfg, recent = learner.config, batch["recent"]
    approx, target, opt, losses, kls = [], [], [], [], []
    for h, hs in enumerate(learner.group_specs):
        chunks = hs[0].chunks

        def loss_one(params, obs, act, h=h, chunks=chunks):  # one fitted agent: obs [W, obs_h], act [W, act_h]
            return approx_loss_fn(learner.actors[h].apply(params, obs), act, chunks, cfg.infer_entropy)

        loss, grads = jax.vmap(jax.value_and_grad(loss_one), in_axes=(0, 1, 1))(
            me.approx[h], recent["obs"][h], recent["act"][h]
        )
        updates, new_opt = jax.vmap(learner.critic_txs[spec.group].update)(grads, me.approx_opt[h], me.approx[h])
        new_params = optax.apply_updates(me.approx[h], updates)
        new_target = polyak(me.target_approx[h], new_params, learner.taus[spec.group])
        other = jnp.arange(len(hs)) != spec.slot if h == spec.group else jnp.ones((len(hs),), bool)
        keep = lambda new, old: jax.tree.map(  # noqa: E731
            lambda a, b: jnp.where(other.reshape((-1,) + (1,) * (a.ndim - 1)), a, b), new, old
        )
        approx.append(keep(new_params, me.approx[h]))
        opt.append(keep(new_opt, me.approx_opt[h]))
        target.append(keep(new_target, me.target_approx[h]))
        fit_logits = learner.logits(h, target[-1], batch["obs"][h])  # [B, n_h, act]
        true_logits = learner.logits(h, learners[h].target_actor, batch["obs"][h])
        kl = jnp.mean(distributions.kl(fit_logits, true_logits, chunks), axis=0)  # [n_h]
        losses.append(jnp.where(other, loss, 0.0))
        kls.append(jnp.where(other, kl, 0.0))
    others = max(1, len(learner.specs) - 1)
    me = me.replace(approx=tuple(approx), target_approx=tuple(target), approx_opt=tuple(opt))
    return me, {"approx_loss": sum(x.sum() for x in losses) / others, "approx_kl": sum(x.sum() for x in kls) / others}


def fitted_target_actions(learner, key, spec: AgentSpec, me, next_obs) -> tuple:
    """a' of Eq. 8: the fits' target policies for the other agents, the agent's own target actor for itself.

    A Gumbel-softmax sample of each, or the one-hot argmax under `target_actions="argmax"`.
    next_obs: tuple of [B, n_h, obs_dim] -> tuple of [B, n_h, act_dim].
    """
    keys = jax.random.split(key, learner.num_groups + 1)
    pick = learner.fit_target_pick  # (key, logits, chunks) -> actions, chosen when the learner was built
    out = [
        pick(keys[h], learner.logits(h, me.target_approx[h], next_obs[h]), hs[0].chunks)
        for h, hs in enumerate(learner.group_specs)
    ]
    own_logits = learner.actors[spec.group].apply(me.target_actor, next_obs[spec.group][:, spec.slot])
    out[spec.group] = out[spec.group].at[:, spec.slot].set(pick(keys[-1], own_logits, spec.chunks))
    return tuple(out)
