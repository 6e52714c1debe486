"""What the replay learners (MADDPG, DDPG, DQN) share: a replay of their own, kept in their state beside their networks.

A replay learner's state is a `ReplayState(agents, replay)`: `agents` its networks and optimizer states, `replay`
its `jaxmarl_pe.buffer` state(s). The learner builds one `Replay` and delegates its protocol's `observe` and
`update` to it (`jaxmarl_pe.algos.learner`):
* `observe(replay, item, policy_index)` stores one env step's items (each leaf [num_envs, ...]), the fields the
  learner's `item_spec` names;
* `update(key, state, round_index, rounds, update_round, zero_metrics)` runs the `rounds` update rounds due at
  one env step; each round is the learner's `update_round(key, agents, sample_batch, round_index)`, where
  `sample_batch(key)` draws a minibatch of `batch_size` items of its own replay (leaves [B, ...]).
Two extras a learner may ask for, both computed once per env step with rounds due, not per round:
`reward_moments` (the replay's reward mean and std per agent, `batch["rew_stats"]`, each a tuple over groups of
[n_g]) and `recent_window` (the newest items, `batch["recent"]`, leaves [recent_window, ...]).

Policy ensembles (Sec. 4.3, `AgentSpec.ensemble` = K > 1 for a team's agents): `draw_policy_index` draws each
team's sub-policy per episode (uniform, shared by the team's groups), and the replay is one buffer per stream
(`streams`): a team with K sub-policies keeps one replay D^(k) per sub-policy, (team, k), the transitions of the
episodes its team played with sub-policy k; a single-policy team in the same run learns from every transition,
stream None. `sample_batch(key, (group, k))` draws from the stream of group's sub-policy k. Memory: (number of
streams) x one buffer of `buffer_size`.
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable

import jax
import jax.numpy as jnp
from flax import struct

from jaxmarl_pe import buffer

TEAMS = ("good", "adversary")  # the trainer's team names (`AgentSpec.team`), in the order their draws fold in


@dataclasses.dataclass(frozen=True)
class ReplayConfig:
    """The replay's sizes (the run's `buffer_size` and `batch_size`; defaults are openai/maddpg's)."""

    buffer_size: int = 1_000_000  # items per stream
    batch_size: int = 1024  # items per minibatch


@struct.dataclass
class ReplayState:
    """A replay learner's whole state: its networks and its replay."""

    agents: Any  # the learner's networks and optimizer states (e.g. MADDPG's tuple of GroupLearner)
    replay: Any  # a BufferState, or a tuple of them (one per stream) with ensembles; None when a load skipped it


def transition_spec(group_specs, float_dtype) -> dict:
    """One transition as jax.ShapeDtypeStructs: obs and next_obs (tuples over groups of [n_g, obs_dim_g]), act
    ([n_g, act_dim_g]) and rew ([n_g]) of `float_dtype`, terminated [] bool. group_specs: AgentSpecs per group."""
    obs = tuple(jax.ShapeDtypeStruct((len(gs), gs[0].obs_dim), float_dtype) for gs in group_specs)
    act = tuple(jax.ShapeDtypeStruct((len(gs), gs[0].act_dim), float_dtype) for gs in group_specs)
    rew = tuple(jax.ShapeDtypeStruct((len(gs),), float_dtype) for gs in group_specs)
    return {"obs": obs, "act": act, "rew": rew, "next_obs": obs, "terminated": jax.ShapeDtypeStruct((), jnp.bool_)}


def agents_of(state):
    """The networks of a replay learner's state: `state.agents` of a ReplayState, else `state` itself (the agents
    alone, as unit tests of one round hold them)."""
    return state.agents if isinstance(state, ReplayState) else state


def streams(specs) -> tuple:
    """The replay streams of agents `specs`: () without ensembles; else None (every transition, when a team holds a
    single policy) and (team, k) for each sub-policy k of each ensemble team, teams in TEAMS order."""
    sizes = {s.team: s.ensemble for s in specs}
    if all(k == 1 for k in sizes.values()):
        return ()
    whole = (None,) if any(k == 1 for k in sizes.values()) else ()
    return whole + tuple((team, k) for team in TEAMS if sizes.get(team, 1) > 1 for k in range(sizes[team]))


class Replay:
    """The replay of one replay learner: its buffers, its streams, and the rounds that draw from them.

    specs: the learner's AgentSpecs (their team and ensemble decide the streams); item_spec(float_dtype) -> one
    env step's item as jax.ShapeDtypeStructs, without the batch axis (fields of the trainer's item, plus
    policy_index with ensembles: a tuple over groups of [] int32); reward_moments, recent_window: see the module
    docstring (neither is supported with ensembles: whose replay?).
    """

    def __init__(
        self,
        specs,
        item_spec: Callable,
        config: ReplayConfig = ReplayConfig(),
        reward_moments: bool = False,
        recent_window: int = 0,
    ):
        self.item_spec, self.config = item_spec, config
        self.reward_moments, self.recent_window = reward_moments, recent_window
        self.streams = streams(specs)
        num_groups = max(s.group for s in specs) + 1
        self.group_teams = tuple(next(s.team for s in specs if s.group == g) for g in range(num_groups))
        self.team_sizes = {team: 1 for team in TEAMS} | {s.team: s.ensemble for s in specs}
        if self.streams and (reward_moments or recent_window):
            raise ValueError(
                "policy ensembles keep one replay per sub-policy: reward moments or a recent window over one "
                "replay are not supported with them"
            )

    def init(self):
        """Empty buffer(s) of `buffer_size` items: one BufferState, or a tuple of them, one per stream."""
        item = self.item_spec(jax.dtypes.canonicalize_dtype(jnp.float64))  # float32 unless jax_enable_x64
        if self.streams:
            return tuple(buffer.init(item, self.config.buffer_size) for _ in self.streams)
        return buffer.init(item, self.config.buffer_size)

    def draw_policy_index(self, key, n: int) -> tuple | None:
        """Each team's sub-policy for n episodes, uniform in [0, K) and shared by its groups: per group [n] int32
        (zeros for single-policy teams); None without ensembles."""
        if not self.streams:
            return None
        draws = {
            team: jax.random.randint(jax.random.fold_in(key, t), (n,), 0, self.team_sizes[team], dtype=jnp.int32)
            for t, team in enumerate(TEAMS)
        }
        return tuple(draws[t] if self.team_sizes[t] > 1 else jnp.zeros((n,), jnp.int32) for t in self.group_teams)

    def stream_of(self, group: int | None, k: int | None) -> int:
        """The stream a group's sub-policy k learns from: its team's D^(k), or every transition."""
        team = self.group_teams[group] if group is not None else None
        if team is not None and self.team_sizes[team] > 1:
            return self.streams.index((team, k))
        return self.streams.index(None)

    def observe(self, replay, item: dict, policy_index: tuple | None = None):
        """`replay` with one env step's items added. item: {field: leaves [num_envs, ...]} (the trainer's fields;
        those `item_spec` names are kept); policy_index: per group [num_envs] int32, the sub-policies that acted
        (ensembles: stored, and each item goes to every stream it belongs to)."""
        fields = self.item_spec(jax.dtypes.canonicalize_dtype(jnp.float64))
        known = dict(item, policy_index=policy_index) if self.streams else item
        if set(fields) - set(known):
            raise ValueError(
                f"the learner's replay item asks for {sorted(set(fields) - set(known))}; "
                f"the trainer gives {sorted(item)}"
            )
        item = {name: known[name] for name in fields}
        if not self.streams:
            return buffer.add(replay, item)
        first = {team: self.group_teams.index(team) for team in TEAMS if team in self.group_teams}
        return tuple(
            buffer.add(b, item) if s is None else buffer.add(b, item, mask=policy_index[first[s[0]]] == s[1])
            for b, s in zip(replay, self.streams)
        )

    def update(self, key, state: ReplayState, round_index, rounds, update_round: Callable, zero_metrics: dict):
        """The `rounds` update rounds of one env step: (state with new agents, metrics summed over the rounds).

        rounds: [] int (0 at most env steps: a real cond on it skips everything then, even the moments);
        round_index: [] int, the rounds done before; round i gets key fold_in(key, i) and index round_index + i.
        update_round(key, agents, sample_batch, round_index) -> (agents, {metric: [num_agents]}); zero_metrics:
        those metrics' zeros.
        """
        replay, extra = state.replay, {}
        if self.reward_moments:
            # The replay's reward statistics, behind a real cond on the (unbatched) round count: inside the
            # loop XLA hoists the loop-invariant pass over the whole buffer and runs it at every env step.
            zeros = jax.tree.map(lambda x: jnp.zeros(x.shape[1:], x.dtype), replay.data["rew"])
            extra["rew_stats"] = jax.lax.cond(
                rounds > 0, lambda: buffer.moments(replay, lambda data: data["rew"]), lambda: (zeros, zeros)
            )

        def run(carry):
            more = dict(extra)
            if self.recent_window:  # the newest transitions, the same for every round of this env step
                more["recent"] = buffer.gather(replay, buffer.latest_indices(replay, self.recent_window))

            def one_round(i, carry):
                agents, loss_sum = carry

                def sample(k, policy=None):  # policy: (group, sub-policy) of an ensemble's own replay
                    source = replay if not self.streams else replay[self.stream_of(*(policy or (None, None)))]
                    return dict(buffer.sample(source, k, self.config.batch_size), **more)

                agents, m = update_round(jax.random.fold_in(key, i), agents, sample, round_index + i)
                return agents, jax.tree.map(jnp.add, loss_sum, m)

            return jax.lax.fori_loop(0, rounds, one_round, carry)

        # Most env steps have no round due: a real cond on the (unbatched) count skips the loop's set-up and
        # the copies of its carry at those steps (env-only iteration 0.51 -> 0.44 s, bit-identical results).
        # The replay is no part of the carry: the cond reads it and never copies it.
        agents, metrics = jax.lax.cond(rounds > 0, run, lambda c: c, (state.agents, zero_metrics))
        return state.replace(agents=agents), metrics


class ReplayLearner:
    """The protocol's `init`, `observe` and `update` of a replay learner (`jaxmarl_pe.algos.learner`), from what the
    learner defines: `self.replay` (a Replay), `init_agents(key)`, `update_round(key, agents, sample_batch,
    round_index) -> (agents, metrics)` and `zero_metrics()`."""

    batch_episodes = 0  # a replay learner: the trainer hands it each env step's items

    def init(self, key) -> ReplayState:
        """The learner's whole state: fresh networks (`init_agents(key)`) and an empty replay."""
        return ReplayState(agents=self.init_agents(key), replay=self.replay.init())

    def observe(self, state: ReplayState, item: dict, context=None) -> ReplayState:
        """`state` with one env step's items (leaves [num_envs, ...]) in its replay; context: the learner's
        `on_reset` context of the episodes that acted (ensembles: their policy index), if it has that hook."""
        return state.replace(replay=self.replay.observe(state.replay, item, context))

    def update(self, key, state: ReplayState, round_index=0, rounds=1) -> tuple[ReplayState, dict]:
        """The `rounds` update rounds ([] int, may be 0) of one env step, each an `update_round` on minibatches of
        its own replay: (state, metrics summed over the rounds, {name: [num_agents]})."""
        return self.replay.update(key, state, round_index, rounds, self.update_round, self.zero_metrics())
