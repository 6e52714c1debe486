"""Independent DQN, the paper's first baseline of Table 1 and Fig. 4 ("DQN ... fail[s]").

Each agent learns alone from its own observation and reward, as the paper's decentralised baselines do. Its Q
network (an MLP on o_i) gives one value per joint discrete action: the movement x message product of its action
chunks, one index as mpe2's Discrete spaces have it (e.g. the speaker's 3, the listener's 5, world_comm's leader
5 x 4 = 20). Mixed radix, first chunk most significant: index = sum_k a_k * prod(chunks[k+1:]).

* Acting: epsilon-greedy. epsilon falls linearly from `eps_start` to `eps_end` over the first `eps_decay` of the
  run's update rounds (the state counts rounds, so acting needs no step argument), then stays. The executed and
  stored action is the one-hot of each chunk's part of the index, which the env takes as MADDPG's argmax.
  `deterministic` acting is greedy; stochastic acting at evaluation is epsilon-greedy at the current epsilon.
* Learning, per agent and round, on its own minibatch (as MADDPG samples per agent): y = r + gamma (1 - done)
  max_a' Q'(o', a') (`double_q`: Q' at the online argmax), loss mean((Q(o, a) - y)^2), Adam with the MADDPG
  protocol's values (lr 1e-2, gradients clipped to 0.5, batch 1024, a round every 100 transitions after 25,600),
  and a Polyak target update (tau 0.01) after each step, as MADDPG's targets.
The paper gives no DQN-specific values; these are the shared protocol's, with epsilon-greedy exploration.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import jax
import jax.numpy as jnp
import optax
from flax import struct

from jaxmarl_pe.algos.common import CLIP_MODES, AgentSpec, gradient_clip, hidden_field, polyak, put, take
from jaxmarl_pe.algos.replay import Replay, ReplayConfig, ReplayLearner, agents_of, transition_spec
from jaxmarl_pe.fields import POSITIVE, RATE, UNIT, field, validate
from jaxmarl_pe.networks import MLP


@dataclasses.dataclass(frozen=True)
class DQNConfig:
    """Independent DQN's hyperparameters (see the module docstring)."""

    hidden: tuple[int, ...] = hidden_field()
    lr: float = field(1e-2, help="Adam learning rate of the Q networks", range=POSITIVE)
    gamma: float = field(0.95, help="discount", range=UNIT)
    tau: float = field(0.01, help="Polyak rate of the target networks (after each step)", range=RATE)
    grad_clip: float = field(0.5, help="gradient norm bound (see clip_mode)", range=POSITIVE)
    clip_mode: str = field("per_tensor", help="per_tensor (as openai's MADDPG) | global", choices=CLIP_MODES)
    eps_start: float = field(1.0, help="epsilon-greedy: epsilon before the first update round", range=UNIT)
    eps_end: float = field(0.05, help="epsilon after the decay (at most eps_start)", range=UNIT)
    eps_decay: float = field(
        0.5, help="fraction of the run's update rounds over which epsilon falls linearly", range=RATE
    )
    double_q: bool = field(
        False, help="y from the target network at the online network's argmax (double DQN, van Hasselt et al. 2016)"
    )

    def __post_init__(self):
        validate(self)
        if self.eps_end > self.eps_start:
            raise ValueError(f"eps_end={self.eps_end!r} must be at most eps_start={self.eps_start!r}")


@struct.dataclass
class DQNGroup:
    """One group's Q networks, targets and optimizer states, leaves [n_g, ...]."""

    q: dict
    target_q: dict
    opt: optax.OptState


@struct.dataclass
class DQNState:
    """Every group's networks and the update rounds done (epsilon's clock)."""

    groups: tuple
    rounds: jax.Array  # [] int32


def encode(index, chunks: tuple[int, ...]):
    """Joint discrete index -> the action vector of one-hot chunks. index: [...] int -> [..., sum(chunks)] float."""
    parts, stride = [], math.prod(chunks)
    for c in chunks:
        stride //= c
        parts.append(jax.nn.one_hot((index // stride) % c, c))
    return jnp.concatenate(parts, axis=-1)


def decode(action, chunks: tuple[int, ...]):
    """The action vector's joint index (argmax of each chunk, mixed radix).

    action: [..., sum(chunks)] -> [...] int32."""
    index, start = jnp.zeros(action.shape[:-1], jnp.int32), 0
    for c in chunks:
        index = index * c + jnp.argmax(action[..., start : start + c], axis=-1).astype(jnp.int32)
        start += c
    return index


def epsilon(rounds, start: float, end: float, decay_rounds: int):
    """Linear epsilon: start at round 0, end from round decay_rounds on. rounds: [] int -> [] float."""
    frac = jnp.clip(rounds / max(1, decay_rounds), 0.0, 1.0)
    return start + (end - start) * frac


def dqn_target(reward, not_done, q_next, gamma: float):
    """y = r + gamma (1 - done) q_next. reward, not_done, q_next: [B] -> [B] (no gradient)."""
    return jax.lax.stop_gradient(reward + gamma * not_done * q_next)


def dqn_loss_fn(q_taken, target):
    """mean((Q(o, a) - y)^2). q_taken, target: [B] -> []."""
    return jnp.mean(jnp.square(q_taken - target))


class DQN(ReplayLearner):
    """Independent DQN for a set of agents, implementing `jaxmarl_pe.algos.learner.Learner` as a replay learner:
    its state is a ReplayState of a DQNState and its replay (`jaxmarl_pe.algos.replay`)."""

    def __init__(
        self,
        specs: tuple[AgentSpec, ...],
        config: DQNConfig,
        total_rounds: int = 1,
        replay: ReplayConfig = ReplayConfig(),
    ):
        for s in specs:
            if s.algo != "dqn":
                raise ValueError(f"algorithm {s.algo!r} is not 'dqn'")
            if s.ensemble != 1:
                raise ValueError("policy ensembles are MADDPG's (Sec. 4.3); DQN teams take ensemble=1")
        self.specs, self.config = tuple(specs), config
        self.num_groups = max(s.group for s in specs) + 1
        self.group_specs = tuple(tuple(s for s in specs if s.group == g) for g in range(self.num_groups))
        self.num_actions = tuple(math.prod(gs[0].chunks) for gs in self.group_specs)
        self.nets = tuple(MLP(config.hidden, n) for n in self.num_actions)
        self.tx = optax.chain(gradient_clip(config.clip_mode, config.grad_clip), optax.adam(config.lr))
        self.decay_rounds = max(1, round(config.eps_decay * total_rounds))
        self.replay = Replay(specs, self.item_spec, replay)

    def item_spec(self, float_dtype) -> dict:
        """obs, act, rew, next_obs (tuples over groups of [n_g, obs_dim], [n_g, act_dim], [n_g]) and terminated."""
        return transition_spec(self.group_specs, float_dtype)

    def zero_metrics(self) -> dict:
        """{q_loss, q, epsilon}: zeros [num_agents]."""
        return {k: jnp.zeros((len(self.specs),)) for k in ("q_loss", "q", "epsilon")}

    def init_agents(self, key) -> DQNState:
        """Fresh Q networks per group; targets start as copies."""
        groups = []
        for g, gs in enumerate(self.group_specs):
            key, k = jax.random.split(key)
            init = jax.vmap(lambda kk: self.nets[g].init(kk, jnp.zeros((gs[0].obs_dim,))))
            q = init(jax.random.split(k, len(gs)))
            groups.append(DQNGroup(q=q, target_q=q, opt=jax.vmap(self.tx.init)(q)))
        return DQNState(groups=tuple(groups), rounds=jnp.zeros((), jnp.int32))

    def q_values(self, g: int, params, obs_g):
        """Group g's Q values. params [n_g, ...]; obs_g [..., n_g, obs_dim] -> [..., n_g, num_actions_g]."""
        return jax.vmap(self.nets[g].apply, in_axes=(0, -2), out_axes=-2)(params, obs_g)

    def epsilon(self, state: DQNState):
        """The current epsilon: [] float. state: the learner's state or its DQNState alone."""
        c = self.config
        return epsilon(agents_of(state).rounds, c.eps_start, c.eps_end, self.decay_rounds)

    def act(self, key, state: DQNState, obs: tuple, deterministic: bool | str = False) -> tuple:
        """Epsilon-greedy (greedy when `deterministic`) one-hot actions. obs: tuple of [..., n_g, obs_dim] ->
        tuple of [..., n_g, act_dim]. state: the learner's state (`init`) or its DQNState alone."""
        state, out = agents_of(state), []
        for g, gs in enumerate(self.group_specs):
            k_explore, k_random = jax.random.split(jax.random.fold_in(key, g))
            greedy = jnp.argmax(self.q_values(g, state.groups[g].q, obs[g]), axis=-1)
            if not deterministic:
                shape = greedy.shape
                explore = jax.random.uniform(k_explore, shape) < self.epsilon(state)
                greedy = jnp.where(explore, jax.random.randint(k_random, shape, 0, self.num_actions[g]), greedy)
            out.append(encode(greedy, gs[0].chunks).astype(obs[g].dtype))
        return tuple(out)

    def update_agent(self, spec: AgentSpec, group: DQNGroup, batch) -> tuple[DQNGroup, dict]:
        """One Q step and target update of agent `spec` on `batch`; returns (its new slice, scalar metrics)."""
        g, cfg = spec.group, self.config
        me = take(group, spec.slot)
        apply = self.nets[g].apply
        obs, nxt = batch["obs"][g][:, spec.slot], batch["next_obs"][g][:, spec.slot]
        action = decode(batch["act"][g][:, spec.slot], spec.chunks)
        q_next_all = apply(me.target_q, nxt)
        if cfg.double_q:
            best = jnp.argmax(apply(me.q, nxt), axis=-1)
            q_next = jnp.take_along_axis(q_next_all, best[:, None], axis=-1)[:, 0]
        else:
            q_next = jnp.max(q_next_all, axis=-1)
        reward = batch["rew"][g][:, spec.slot]
        target = dqn_target(reward, 1.0 - batch["terminated"].astype(reward.dtype), q_next, cfg.gamma)

        def loss(params):
            q = jnp.take_along_axis(apply(params, obs), action[:, None], axis=-1)[:, 0]
            return dqn_loss_fn(q, target), q

        (value, q), grads = jax.value_and_grad(loss, has_aux=True)(me.q)
        updates, opt = self.tx.update(grads, me.opt, me.q)
        params = optax.apply_updates(me.q, updates)
        new = DQNGroup(q=params, target_q=polyak(me.target_q, params, cfg.tau), opt=opt)
        return new, {"q_loss": value, "q": jnp.mean(q)}

    def update_round(self, key, state: DQNState, sample_batch: Callable, round_index=0) -> tuple[DQNState, dict]:
        """One round: every agent one step on its own minibatch (`sample_batch(key)`, leaves [B, ...]). Returns
        (state, {metric: [num_agents]})."""
        del round_index
        groups, metrics = list(state.groups), []
        eps = self.epsilon(state)
        for i, spec in enumerate(self.specs):
            new, m = self.update_agent(spec, groups[spec.group], sample_batch(jax.random.fold_in(key, i)))
            groups[spec.group] = put(groups[spec.group], spec.slot, new)
            metrics.append(dict(m, epsilon=eps))
        new_state = DQNState(groups=tuple(groups), rounds=state.rounds + 1)
        return new_state, {k: jnp.stack([m[k] for m in metrics]) for k in metrics[0]}
