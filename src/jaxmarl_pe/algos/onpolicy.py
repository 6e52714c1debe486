"""The paper's on-policy baselines of Table 1 and Fig. 4: REINFORCE, Actor-Critic and a first-order TRPO, and IPPO and
MAPPO (PPO-clip, Yu et al. 2022), as one learner with switches (`PGConfig`; the presets conf/algo/reinforce.yaml,
actor_critic.yaml, trpo.yaml, ippo.yaml and mappo.yaml; the returns, advantages and losses as pure functions are
`jaxmarl_pe.algos.pg_losses`'s, the PPO pieces `jaxmarl_pe.algos.ppo`'s).

Each agent learns alone from its own observation and reward, as the paper's decentralised baselines do: a policy
MLP on o_i gives logits per action chunk (movement 5, message c), and the agent acts by a categorical sample of
each chunk, executed and stored as its one-hot (the env takes it as MADDPG's argmax). A value MLP V_i(o_i) gives
the learned baseline. The log-probability of a stored action is sum_k a_k log softmax(logits)_k, the categorical
log-probability of its indices (`distributions.soft_log_likelihood` on a one-hot).

On-policy batching: the trainer collects `batch_episodes` whole 25-step episodes with the current policy (in
`num_envs` envs in lockstep, `batch_episodes / num_envs` episodes each) and hands them to `update` time-major,
leaves [T, E, ...] with T = 25 * batch_episodes / num_envs; then it collects the next batch with the new policy.
The paper's appendix: "a batch size of 1024 episodes before making an update, except for TRPO where we found a
batch size of 50 lead to better performance". A batch here is that many episodes (25 transitions each); for the
other reading, about 1024 transitions, experiments/table1_baselines.py takes batch_episodes=40 (1,000 transitions).

Advantages, per agent, over each episode (`last` marks its 25th step, the time limit):
* `advantage="returns"` (REINFORCE): the Monte-Carlo reward-to-go G_t = sum_{k=t}^{25} gamma^{k-t} r_k, cut at the
  episode's end (no bootstrap: the paper's R^t), minus `baseline` ("none" | "value": V(o_t)); V learns G_t.
* `advantage="gae"` (Actor-Critic, TRPO): GAE(lambda) (Schulman et al. 2016), delta_t = r_t + gamma V(o_{t+1})
  - V(o_t), A_t = delta_t + gamma lambda A_{t+1} within the episode. The time limit bootstraps with V of the true
  next observation, as MADDPG's critic does (MPE never terminates). lambda 0 is the one-step TD actor-critic,
  lambda 1 the bootstrapped return minus V. V learns A_t + V(o_t) (all from the values before the update).
* `normalize_advantage`: z-score the batch's advantages (rllab's center_adv).
Objectives, per agent on its whole batch, `epochs` passes per update, each one full-batch Adam step (or
`minibatches` steps on a random split of the batch):
* `objective="vanilla"`: -mean(log pi(a|o) A) - entropy_coef mean(H(pi(o))) (REINFORCE and Actor-Critic, one step);
* `objective="kl_penalty"` (first-order TRPO): -mean(pi(a|o)/pi_old(a|o) A) + beta mean(KL(pi_old(o) || pi(o)))
  - entropy_coef mean(H), with the adaptive penalty of Schulman et al. 2017, Sec. 4: after the update's epochs,
  beta *= 2 when the batch's KL exceeds 1.5 kl_target and beta /= 2 below kl_target / 1.5 (kept in
  [1e-4, 1e4]). Why a penalty, not PPO's clipping: TRPO maximises the surrogate subject to KL <= delta, and the
  adaptive penalty is that problem's Lagrangian form with the multiplier steered towards the constraint (the
  adaptive-KL variant of Schulman et al. 2017). It keeps TRPO's surrogate and aims at its trust region, which it
  holds on average over updates rather than enforcing at each (no conjugate-gradient step, no line search).
  Clipping changes the objective itself. kl_target 0.01 is TRPO's step size in rllab.
* `objective="clipped"` (IPPO, MAPPO): PPO-clip's -mean(min(r A, clip(r, 1 -+ clip_eps) A)) - entropy_coef mean(H),
  the minibatches drawn by `ppo.minibatch_indices`.
Switches of any objective, all picked in Python when the learner is built, so a switch that is off traces none of
its code (all off in the three baselines' presets; that they left the baselines' results bit for bit as before was
checked once, on a 200-episode speaker-listener run, when they were added in commit 0927ee4; no test pins it):
`value_clip` > 0 clips V's loss (`ppo.clipped_value_loss`); `value_norm` fits V to the targets z-scored by running
moments (`ppo.norm_update`; V's outputs denormalised for the advantages); `time_limit="terminal"` cuts the
bootstrap at the 25th step (MAPPO's code); `share_params` gives a group one policy and one V, learned from all its
agents' samples (leaves [1, ...]; a group of one agent is unchanged). V sees o_i, or for `good=mappo` /
`adversary=mappo` every agent's observation (`ppo.central_obs`, MAPPO's MPE choice).
The value loss mean((V(o) - target)^2) is added to the policy loss. The two MLPs share no weights, so each gets its
own gradient; with per-tensor clipping (the default) each tensor is also clipped and scaled by Adam on its own, so
no weight on the value loss is needed (`clip_mode="global"` couples the two through the global norm). V is fitted
in every mode, also when REINFORCE without a baseline does not use it. The MADDPG protocol's shared values otherwise:
lr 1e-2, gamma 0.95, gradient clipping 0.5 per tensor, 2x64 MLPs.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxmarl_pe import distributions
from jaxmarl_pe.algos import pg_losses, ppo
from jaxmarl_pe.algos.common import CLIP_MODES, AgentSpec, gradient_clip, hidden_field, put, take
from jaxmarl_pe.fields import NON_NEGATIVE, POSITIVE, UNIT, Range, count, field, validate
from jaxmarl_pe.networks import MLP


@dataclasses.dataclass(frozen=True)
class PGConfig:
    """The on-policy baselines' hyperparameters (see the module docstring; the presets set each method's)."""

    hidden: tuple[int, ...] = hidden_field()
    lr: float = field(1e-2, help="Adam learning rate of the policy and the value network", range=POSITIVE)
    gamma: float = field(0.95, help="discount", range=UNIT)
    grad_clip: float = field(0.5, help="gradient norm bound (see clip_mode)", range=POSITIVE)
    clip_mode: str = field("per_tensor", help="per_tensor (as openai's MADDPG) | global", choices=CLIP_MODES)
    batch_episodes: int = field(1024, help="whole episodes collected with one policy before each update", range=count())
    advantage: str = field(
        "gae",
        help="returns (the Monte-Carlo reward-to-go G_t) | gae (GAE(lambda) with the learned V, bootstrapped at "
        "the time limit)",
        choices=("returns", "gae"),
    )
    baseline: str = field(
        "value", help="advantage=returns only: none | value (G_t - V(o_t), V fitted to G_t)", choices=("none", "value")
    )
    gae_lambda: float = field(
        0.0, help="GAE's lambda: 0 the one-step TD advantage (actor-critic), 1 the bootstrapped return", range=UNIT
    )
    normalize_advantage: bool = field(False, help="z-score the batch's advantages")
    entropy_coef: float = field(0.0, help="weight of the policy entropy bonus", range=NON_NEGATIVE)
    objective: str = field(
        "vanilla",
        help="vanilla (-mean(log pi(a|o) A)) | kl_penalty (first-order TRPO: -mean(ratio A) + beta KL, beta "
        "adapted to kl_target) | clipped (PPO)",
        choices=("vanilla", "kl_penalty", "clipped"),
    )
    epochs: int = field(1, help="passes over the batch per update", range=count())
    kl_target: float = field(0.01, help="kl_penalty only: the KL the adaptive beta aims at", range=POSITIVE)
    kl_beta: float = field(1.0, help="kl_penalty only: the initial beta", range=Range(float, *pg_losses.BETA_BOUNDS))
    clip_eps: float = field(
        0.2, help="objective=clipped: the ratio's bound eps, clip(r, 1 - eps, 1 + eps)", range=POSITIVE
    )
    value_clip: float = field(
        0.0,
        help="> 0: V's change from its pre-update value clipped in its loss (PPO's clipped value loss); 0: plain "
        "squared error",
        range=NON_NEGATIVE,
    )
    minibatches: int = field(
        1, help="Adam steps per epoch, each on a random 1/minibatches of the batch (1: the whole batch)", range=count()
    )
    share_params: bool = field(False, help="one policy and one V per group, learned from all its agents' samples")
    value_norm: bool = field(False, help="V fits targets z-scored by running moments (MAPPO's ValueNorm)")
    orthogonal: bool = field(
        False,
        help="orthogonal weights (gain sqrt 2 hidden, policy_gain for the policy's head, 1 for V's), as "
        "marlbenchmark/on-policy; false: Glorot-uniform, as openai's MLPs",
    )
    policy_gain: float = field(
        0.01, help="orthogonal only: the policy head's gain (on-policy's --gain)", range=POSITIVE
    )
    layer_norm: bool = field(
        False,
        help="LayerNorm on the input and after each hidden ReLU, as on-policy's MLPBase (use_feature_normalization)",
    )
    time_limit: str = field(
        "bootstrap",
        help="bootstrap: V of the next observation at the 25th step | terminal: no bootstrap (an episode end)",
        choices=("bootstrap", "terminal"),
    )

    def __post_init__(self):
        validate(self)


@struct.dataclass
class PGGroup:
    """One group's policy and value networks, their optimizer state and the KL penalty, leaves [n_g, ...]."""

    params: dict  # {"pi": policy MLP params, "v": value MLP params}
    opt: optax.OptState
    beta: jax.Array  # [n_g] the adaptive KL penalty (kl_penalty)


@struct.dataclass
class NormedPGGroup(PGGroup):
    """A PGGroup with value normalisation (`value_norm`): also the running moments of its value targets."""

    v_norm: jax.Array  # [n_g, 3] (`ppo.norm_update`)


# --- advantages per the config (the returns, advantages and losses: pg_losses) ---------------------------
def advantages(config: PGConfig, reward, value, next_value, last):
    """(advantage, value target) of one agent's batch, per the config. All [T, E] -> ([T, E], [T, E])."""
    if config.advantage == "returns":
        g = pg_losses.discounted_returns(reward, last, config.gamma)
        return (g - value if config.baseline == "value" else g), g
    a = pg_losses.gae(reward, value, next_value, last, config.gamma, config.gae_lambda)
    return a, a + value


class PolicyGradient:
    """REINFORCE, Actor-Critic, first-order TRPO, IPPO and MAPPO (one learner, `PGConfig`'s switches), implementing
    `jaxmarl_pe.algos.learner.Learner` as an on-policy learner (`batch_episodes` > 0)."""

    ALGOS = ("reinforce", "actor_critic", "trpo", "ippo", "mappo")
    CENTRAL = ("mappo",)  # the algorithms whose V sees every agent's observation (`ppo.central_obs`)

    def __init__(self, specs: tuple[AgentSpec, ...], config: PGConfig, total_rounds: int = 1, replay=None):
        del total_rounds, replay  # no replay: each update takes the batch the trainer collected
        for s in specs:
            if s.algo not in self.ALGOS:
                raise ValueError(f"algorithm {s.algo!r} is not one of {self.ALGOS}")
            if s.ensemble != 1:
                raise ValueError("policy ensembles are MADDPG's (Sec. 4.3); on-policy teams take ensemble=1")
        self.specs, self.config = tuple(specs), config
        self.batch_episodes = config.batch_episodes
        self.num_groups = max(s.group for s in specs) + 1
        self.group_specs = tuple(tuple(s for s in specs if s.group == g) for g in range(self.num_groups))
        net = dict(orthogonal=config.orthogonal, layer_norm=config.layer_norm)
        self.pi = tuple(
            MLP(config.hidden, gs[0].act_dim, head_gain=config.policy_gain, **net) for gs in self.group_specs
        )
        self.v = MLP(config.hidden, 1, head_gain=1.0, **net)
        clip = gradient_clip(config.clip_mode, config.grad_clip)
        self.tx = optax.chain(clip, optax.adam(config.lr))
        # --- the switches, picked here: the traced code below calls what they chose
        self.central = tuple(gs[0].algo in self.CENTRAL for gs in self.group_specs)
        central_dim = sum(len(gs) * gs[0].obs_dim for gs in self.group_specs)
        self.v_dim = tuple(central_dim if c else gs[0].obs_dim for c, gs in zip(self.central, self.group_specs))
        self.shared = config.share_params
        # learning units: (group, slots) of the agents that learn one set of parameters together
        self.units = (
            tuple((g, tuple(range(len(gs)))) for g, gs in enumerate(self.group_specs))
            if self.shared
            else tuple((s.group, (s.slot,)) for s in specs)
        )
        self.needs_kl = config.objective == "kl_penalty"
        self.pi_loss = {
            "vanilla": lambda logp, logp_old, adv, kl, beta: pg_losses.pg_loss_fn(logp, adv),
            "kl_penalty": pg_losses.kl_penalty_loss_fn,
            "clipped": lambda logp, logp_old, adv, kl, beta: ppo.clipped_surrogate_loss(
                logp, logp_old, adv, config.clip_eps
            ),
        }[config.objective]
        self.v_loss = (
            (lambda v, v_old, target: ppo.clipped_value_loss(v, v_old, target, config.value_clip))
            if config.value_clip > 0
            else (lambda v, v_old, target: pg_losses.value_loss_fn(v, target))
        )
        self.adapt = (
            (lambda beta, kl: pg_losses.adapt_beta(beta, kl, config.kl_target))
            if self.needs_kl
            else (lambda beta, kl: beta)
        )
        self.scale_adv = pg_losses.normalize if config.normalize_advantage else (lambda a: a)
        self.cut = (
            (lambda next_value, last: jnp.where(last, 0.0, next_value))
            if config.time_limit == "terminal"
            else (lambda next_value, last: next_value)
        )
        self.run_epochs = self.minibatch_epochs if config.minibatches > 1 else self.full_batch_epochs

    def init(self, key) -> tuple[PGGroup, ...]:
        """Fresh policy and value networks per group (Glorot-uniform or, with `orthogonal`, orthogonal weights; zero
        biases): leaves [n_g, ...], or [1, ...] with `share_params`; a NormedPGGroup per group with `value_norm`."""
        groups = []
        for g, gs in enumerate(self.group_specs):
            n = 1 if self.shared else len(gs)
            key, k_pi, k_v = jax.random.split(key, 3)
            x, x_v = jnp.zeros((gs[0].obs_dim,)), jnp.zeros((self.v_dim[g],))
            pi = jax.vmap(lambda k: self.pi[g].init(k, x))(jax.random.split(k_pi, n))
            v = jax.vmap(lambda k: self.v.init(k, x_v))(jax.random.split(k_v, n))
            params = {"pi": pi, "v": v}
            group = dict(params=params, opt=jax.vmap(self.tx.init)(params), beta=jnp.full((n,), self.config.kl_beta))
            groups.append(
                NormedPGGroup(**group, v_norm=ppo.norm_init(n)) if self.config.value_norm else PGGroup(**group)
            )
        return tuple(groups)

    def logits(self, g: int, pi_params, obs_g):
        """Group g's policy logits. pi_params [n_g or 1, ...]; obs_g [..., n_g, obs_dim] -> [..., n_g, act_dim]."""
        if self.shared:
            return self.pi[g].apply(take(pi_params, 0), obs_g)
        return jax.vmap(self.pi[g].apply, in_axes=(0, -2), out_axes=-2)(pi_params, obs_g)

    def act(self, key, state, obs: tuple, deterministic: bool | str = False) -> tuple:
        """One-hot actions of every group: a categorical sample per chunk, or its argmax (`deterministic`), or
        softmax(logits) per chunk ("softmax"). obs: tuple of [..., n_g, obs_dim] -> tuple of [..., n_g, act_dim]."""
        out = []
        for g, gs in enumerate(self.group_specs):
            logits = self.logits(g, state[g].params["pi"], obs[g])
            if deterministic == "softmax":
                out.append(distributions.soft_mode(logits, gs[0].chunks))
            elif deterministic:
                out.append(distributions.mode(logits, gs[0].chunks))
            else:
                out.append(distributions.categorical(jax.random.fold_in(key, g), logits, gs[0].chunks))
        return tuple(out)

    def unit_batch(self, g: int, slots: tuple, batch, central) -> dict:
        """One unit's samples, its agents side by side: obs, v_in, v_next [T, E', ...], act [T, E', act_dim], rew and
        last [T, E'], with E' = E * len(slots). batch: as `update` takes it; central: (all agents' obs, next obs)
        [T, E, D] (`ppo.central_obs`), used by a central V."""

        def pick(x):  # [T, E, n_g, ...] -> [T, E', ...]
            if len(slots) == 1:
                return x[:, :, slots[0]]
            return x[:, :, slots[0] : slots[-1] + 1].reshape(x.shape[0], -1, *x.shape[3:])

        def widen(c):  # [T, E, D] -> [T, E', D], the same vector for each of the unit's agents
            return pick(jnp.broadcast_to(c[:, :, None], c.shape[:2] + (len(self.group_specs[g]),) + c.shape[2:]))

        obs, nxt = pick(batch["obs"][g]), pick(batch["next_obs"][g])
        v_in, v_next = (widen(central[0]), widen(central[1])) if self.central[g] else (obs, nxt)
        rew = pick(batch["rew"][g])
        return {
            "obs": obs,
            "v_in": v_in,
            "v_next": v_next,
            "act": pick(batch["act"][g]),
            "rew": rew,
            "last": jnp.broadcast_to(batch["last"][:, :, None], batch["last"].shape + (len(slots),)).reshape(rew.shape),
        }

    def full_batch_epochs(self, key, step, carry, data):
        """`epochs` Adam steps on the whole batch -> (carry, aux of each step [epochs, ...])."""
        del key
        return jax.lax.scan(lambda c, _: step(c, data), carry, None, length=self.config.epochs)

    def minibatch_epochs(self, key, step, carry, data):
        """`epochs` passes, each `minibatches` Adam steps on a random split of the batch -> (carry, aux of each
        epoch, the mean over its minibatches [epochs, ...])."""
        n = data["adv"].shape[0]

        def epoch(c, k):
            idx = ppo.minibatch_indices(k, n, self.config.minibatches)
            c, aux = jax.lax.scan(step, c, jax.tree.map(lambda x: x[idx], data))
            return c, jax.tree.map(lambda a: jnp.mean(a, 0), aux)

        return jax.lax.scan(epoch, carry, jax.random.split(key, self.config.epochs))

    def update_unit(self, key, g: int, me: PGGroup, data: dict) -> tuple[PGGroup, dict]:
        """One update of a unit (`self.units`: an agent, or a group with `share_params`) from its slice `me` (leaves
        without the [n_g] axis) and its samples `data` (`unit_batch`); returns (new slice, {metric: []})."""
        cfg, chunks = self.config, self.group_specs[g][0].chunks
        obs, act, v_in = data["obs"], data["act"], data["v_in"]
        value_of = lambda p, o: self.v.apply(p, o)[..., 0]  # noqa: E731
        pi_of = self.pi[g].apply
        v_old, v_next = value_of(me.params["v"], v_in), value_of(me.params["v"], data["v_next"])
        if cfg.value_norm:  # V's outputs stand for denormalised values; it fits targets under the moments updated
            stats = me.v_norm
            adv, v_target = advantages(
                cfg,
                data["rew"],
                ppo.denormalize_value(stats, v_old),
                self.cut(ppo.denormalize_value(stats, v_next), data["last"]),
                data["last"],
            )
            stats = ppo.norm_update(stats, v_target)
            v_target = ppo.normalize_value(stats, v_target)
            me = me.replace(v_norm=stats)
        else:
            adv, v_target = advantages(cfg, data["rew"], v_old, self.cut(v_next, data["last"]), data["last"])
        adv, v_target, v_old = adv.reshape(-1), v_target.reshape(-1), v_old.reshape(-1)
        obs, act = obs.reshape(-1, obs.shape[-1]), act.reshape(-1, act.shape[-1])
        v_in = v_in.reshape(-1, v_in.shape[-1])
        adv = self.scale_adv(adv)
        logits_old = pi_of(me.params["pi"], obs)
        logp_old = distributions.soft_log_likelihood(logits_old, act, chunks)
        samples = {
            "obs": obs,
            "act": act,
            "v_in": v_in,
            "adv": adv,
            "v_target": v_target,
            "v_old": v_old,
            "logp_old": logp_old,
            "logits_old": logits_old,
        }

        def loss(params, mb):
            logits = pi_of(params["pi"], mb["obs"])
            logp = distributions.soft_log_likelihood(logits, mb["act"], chunks)
            entropy = jnp.mean(distributions.entropy(logits, chunks))
            kl = distributions.kl(jax.lax.stop_gradient(mb["logits_old"]), logits, chunks) if self.needs_kl else None
            pi_loss = self.pi_loss(logp, mb["logp_old"], mb["adv"], kl, me.beta)
            v_loss = self.v_loss(value_of(params["v"], mb["v_in"]), mb["v_old"], mb["v_target"])
            return pi_loss - cfg.entropy_coef * entropy + v_loss, (pi_loss, v_loss, entropy)

        def step(carry, mb):
            params, opt = carry
            grads, aux = jax.grad(loss, has_aux=True)(params, mb)
            updates, opt = self.tx.update(grads, opt, params)
            return (optax.apply_updates(params, updates), opt), aux

        (params, opt), (pi_loss, v_loss, entropy) = self.run_epochs(key, step, (me.params, me.opt), samples)
        kl = jnp.mean(distributions.kl(logits_old, pi_of(params["pi"], obs), chunks))
        metrics = {"pi_loss": pi_loss[0], "v_loss": v_loss[0], "entropy": entropy[0], "kl": kl, "beta": me.beta}
        return me.replace(params=params, opt=opt, beta=self.adapt(me.beta, kl)), metrics

    def update(self, key, state, batch, round_index=0) -> tuple[tuple[PGGroup, ...], dict]:
        """One update of every unit on the collected batch: the trainer's items (obs, act, rew, next_obs: tuples over
        groups, leaves [T, E, ...]; last [T, E] bool, the step ended its episode). Returns (state, {metric:
        [num_agents]}): pi_loss, v_loss and entropy are the first epoch's, kl is KL(pi_old || pi_new) after the
        update, beta the penalty this update used (before its adaptation); agents that share parameters report
        their unit's values."""
        del round_index
        central = (ppo.central_obs(batch["obs"]), ppo.central_obs(batch["next_obs"])) if any(self.central) else None
        groups, metrics = list(state), []
        for u, (g, slots) in enumerate(self.units):
            index = 0 if self.shared else slots[0]
            new, m = self.update_unit(
                jax.random.fold_in(key, u), g, take(groups[g], index), self.unit_batch(g, slots, batch, central)
            )
            groups[g] = put(groups[g], index, new)
            metrics += [m] * len(slots)
        return tuple(groups), {k: jnp.stack([m[k] for m in metrics]) for k in metrics[0]}
