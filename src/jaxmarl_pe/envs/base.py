"""The MPE environment contract: state, agent groups, action decoding, one step, auto-reset.

Two APIs over the same pure functions:

* Array API (for trainers): agents are stacked per *group* (agents of one role with the same
  observation and action shapes, e.g. simple_tag's adversaries [3, 16] and good agents [1, 14]).
  Observations, actions and rewards are tuples with one array per group, in `env.groups` order.
  `reset_arrays(key)` and `step_arrays(key, state, actions)`; no dicts or per-agent loops.
* Edge API (JaxMARL `MultiAgentEnv`-compatible): dicts keyed by mpe2's agent names,
  `reset(key)` and `step(key, state, actions)` returning `done["__all__"]`.

Both auto-reset so an episode is exactly `max_steps` (25) transitions, and both return the true
next observation in `info["real_next_obs"]` (equal to `obs` except on the last step, where `obs` is
already the next episode's first observation). MPE never terminates: `info["terminated"]` is
always False and the time limit is `info["truncated"]`.

Actions follow mpe2's convention for both variants: an integer is mpe2's Discrete index (movement
1=-x, 2=+x, 3=-y, 4=+y; movement+message agents `move = a % 5`, `message = a // 5`); a float
vector is `[movement(5), message(dim_c)]` with `u = (a[2]-a[1], a[4]-a[3]) * accel` and the
message copied (soft Gumbel-softmax vectors act linearly, as in openai's MPE).
"""

from __future__ import annotations

import dataclasses
import functools
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from flax import struct

from jaxmarl_pe.envs import physics
from jaxmarl_pe.envs.spaces import Box, Discrete
from jaxmarl_pe.envs.spec import Spec

VARIANTS = ("paper", "mpe2")
MAX_STEPS = 25

# A team's per-step reward signs (`MPEEnv.reward_signs`): never above 0, never below 0, or either sign.
NONPOSITIVE = (-np.inf, 0.0)
NONNEGATIVE = (0.0, np.inf)
EITHER_SIGN = (-np.inf, np.inf)


@struct.dataclass
class State:
    """World state of one environment (struct of arrays, entities = agents then landmarks)."""

    p_pos: jax.Array  # [num_entities, 2] positions
    p_vel: jax.Array  # [num_entities, 2] velocities (landmarks: 0)
    c: jax.Array  # [num_agents, dim_c] communication state
    step: jax.Array  # [] int32, transitions taken in the current episode
    goal: Any = None  # [] or [2] int32 landmark index, in scenarios that have goals
    key: Any = None  # [] int32, simple_crypto: index of the landmark that is Alice's private key


@dataclasses.dataclass(frozen=True)
class Group:
    """Agents of one role that share observation and action shapes (a block of `env.agents`)."""

    name: str  # e.g. "adversary"
    team: str  # "adversary" or "good": the unit an algorithm is chosen for
    agents: tuple[str, ...]  # mpe2 names, consecutive in env.agents
    start: int  # index of the first agent in env.agents
    obs_dim: int
    move: bool  # True when the agent moves (5 movement entries)
    msg: int  # message length (0 for silent agents)

    @property
    def num(self) -> int:
        """Number of agents in the group."""
        return len(self.agents)

    @property
    def discrete_n(self) -> int:
        """Size of mpe2's Discrete action space."""
        if self.move and self.msg:
            return 5 * self.msg
        return 5 if self.move else self.msg

    @property
    def box_dim(self) -> int:
        """Length of the float action vector (mpe2's Box)."""
        return 5 * self.move + self.msg


def others_index(n: int) -> np.ndarray:
    """Static [n, n-1] indices: row i lists 0..n-1 without i, in order (mpe2's "other agents")."""
    return np.array([[j for j in range(n) if j != i] for i in range(n)], dtype=np.int32).reshape(n, n - 1)


def uniform(key, shape, low, high):
    """U(low, high) draws in the default float dtype (float32, or float64 under x64)."""
    return jax.random.uniform(key, shape, minval=low, maxval=high)


def unrolled(op, x, axis: int = 0):
    """Reduce a short static `axis` of x with a binary elementwise `op` (jnp.add, jnp.minimum, ...),
    first element to last, e.g. `unrolled(jnp.add, x, 1)` is `x.sum(1)` for numeric x (cast bools first:
    jnp.add of bools is a logical or). Under vmap, XLA:CPU runs this chain several times faster than
    a reduction over a tiny axis. x: [..., k, ...] with k >= 1 -> x without `axis`.
    """
    return functools.reduce(op, [jax.lax.index_in_dim(x, i, axis, keepdims=False) for i in range(x.shape[axis])])


def bound_penalty(x):
    """simple_tag / world_comm boundary penalty of one |coordinate|: 0 below 0.9, linear to 1, exp above."""
    return jnp.where(x < 0.9, 0.0, jnp.where(x < 1.0, (x - 0.9) * 10.0, jnp.minimum(jnp.exp(2 * x - 2), 10.0)))


def _check_indices(name: str, group: Group, indices: np.ndarray) -> None:
    """ValueError when a concrete Discrete index of `group` ([group.num] ints) is outside [0, discrete_n)."""
    bad = indices[(indices < 0) | (indices >= group.discrete_n)]
    if bad.size:
        raise ValueError(
            f"{name}: discrete action {int(bad[0])} of group {group.name!r} is outside Discrete({group.discrete_n})"
        )


class MPEEnv:
    """Base class. A scenario sets the entity constants in `__init__`, calls `_build`, and implements
    `reset_state`, `observations`, `rewards` and `metrics`, and declares its summary, scripted policy, drawing
    style and argument ranges in `spec` (`envs.spec.Spec`; the base declares none)."""

    name = "base"
    spec = Spec()

    # --- construction ---------------------------------------------------------------------
    def _build(
        self, variant, groups, num_landmarks, dim_c, size, movable, collide, max_speed, accel, continuous_actions=False
    ):
        """Freeze the static description. size, movable, collide, max_speed: [E]; accel: [A]."""
        if variant not in VARIANTS:
            raise ValueError(f"variant {variant!r} is not one of {VARIANTS}")
        self.variant = variant
        self.integration_order = "velocity_first" if variant == "paper" else "position_first"
        self.clip_actions = variant == "mpe2"  # mpe2 wraps Box actions in ClipOutOfBoundsWrapper
        self.groups = tuple(groups)
        self.agents = tuple(a for g in self.groups for a in g.agents)
        self.num_agents = len(self.agents)
        self.num_landmarks = int(num_landmarks)
        self.num_entities = self.num_agents + self.num_landmarks
        self.dim_c = int(dim_c)
        self.max_steps = MAX_STEPS
        self.continuous_actions = bool(continuous_actions)
        self.size = np.asarray(size, np.float64)
        self.movable = np.asarray(movable, bool)
        self.collide = np.asarray(collide, bool)
        self.max_speed = np.asarray([np.inf if m is None else m for m in max_speed], np.float64)
        self.accel = np.asarray(accel, np.float64)
        self.silent = np.array([g.msg == 0 for g in self.groups for _ in g.agents])
        for name, arr, n in (
            ("size", self.size, self.num_entities),
            ("movable", self.movable, self.num_entities),
            ("collide", self.collide, self.num_entities),
            ("max_speed", self.max_speed, self.num_entities),
            ("accel", self.accel, self.num_agents),
        ):
            assert arr.shape == (n,), f"{self.name}: {name} has shape {arr.shape}, expected ({n},)"
        self.pair_a, self.pair_b = physics.collision_pairs(self.collide, self.movable)
        self.agent_index = {a: i for i, a in enumerate(self.agents)}
        self._group_of = {a: g for g in self.groups for a in g.agents}

    # --- scenario hooks ----------------------------------------------------------------------
    def reset_state(self, key) -> State:
        """A fresh episode's state (step 0). key: PRNG key."""
        raise NotImplementedError

    def observations(self, state: State) -> tuple:
        """Per-group observations: tuple of [group.num, group.obs_dim]."""
        raise NotImplementedError

    def rewards(self, state: State) -> jax.Array:
        """Per-agent rewards [num_agents] after the variant's aggregation, in env.agents order."""
        raise NotImplementedError

    def metrics(self, state: State) -> dict:
        """The paper's per-step evaluation quantities (see each scenario's docstring)."""
        return {}

    def reward_signs(self) -> dict[str, tuple[float, float]]:
        """{team: (lo, hi)}: the signs each per-step reward of the team's agents can take, as a range: lo is 0 where
        the reward is never below 0, else -inf; hi is 0 where it is never above 0, else inf (`NONPOSITIVE`,
        `NONNEGATIVE`, `EITHER_SIGN`). The base declares nothing, so every team gets `EITHER_SIGN`; each scenario
        states its own (tests/test_reward_signs.py checks them on rollouts)."""
        return {g.team: EITHER_SIGN for g in self.groups}

    # --- spaces -------------------------------------------------------------------------------
    def observation_space(self, agent: str) -> Box:
        """Unbounded Box of shape [obs_dim] of `agent`'s group; ValueError for an unknown agent."""
        return Box(-np.inf, np.inf, (self._group(agent).obs_dim,))

    def action_space(self, agent: str):
        """mpe2's space of `agent`: Box(0, 1, [box_dim]) if continuous_actions, else Discrete(discrete_n)."""
        g = self._group(agent)
        return Box(0.0, 1.0, (g.box_dim,)) if self.continuous_actions else Discrete(g.discrete_n)

    def _group(self, agent: str) -> Group:
        if agent not in self._group_of:
            raise ValueError(f"unknown agent {agent!r} for {self.name}; valid agents: {list(self.agents)}")
        return self._group_of[agent]

    # --- actions ------------------------------------------------------------------------------
    def decode_actions(self, actions: tuple):
        """Group actions -> (move [A, 2] unit-accel forces before accel, message [A, dim_c]).

        actions: tuple over groups of [group.num] integers (Discrete indices) or
        [group.num, group.box_dim] floats. Shapes and dtypes are checked at trace time, and concrete
        (non-traced) Discrete indices outside [0, discrete_n) raise a ValueError, as in the dict API.
        Traced indices (under jit or vmap) are not checked, at no cost to the jitted step: an out-of-range
        index then moves by `a % 5` (floor modulo, so -1 moves +y) and sends the message one_hot(a // 5)
        (message-only agents: one_hot(a)), which is all zeros, i.e. silence, outside [0, msg).
        """
        if not isinstance(actions, (tuple, list)) or len(actions) != len(self.groups):
            raise ValueError(
                f"{self.name}: actions must be a tuple of {len(self.groups)} arrays, one per group "
                f"{[g.name for g in self.groups]}; got {type(actions).__name__}"
            )
        moves, messages = [], []
        for g, a in zip(self.groups, actions):
            a = jnp.asarray(a)
            if jnp.issubdtype(a.dtype, jnp.integer):
                if a.shape != (g.num,):
                    raise ValueError(
                        f"{self.name}: discrete actions of group {g.name!r} have shape {a.shape}, "
                        f"expected ({g.num},) indices in [0, {g.discrete_n})"
                    )
                if not isinstance(a, jax.core.Tracer):
                    _check_indices(self.name, g, np.asarray(a))
                mv = a % 5 if g.move else jnp.zeros_like(a)
                ms = a // 5 if g.move else a
                move = jnp.stack([(mv == 2).astype(float) - (mv == 1), (mv == 4).astype(float) - (mv == 3)], -1)
                message = jax.nn.one_hot(ms, g.msg) if g.msg else jnp.zeros((g.num, 0))
            elif jnp.issubdtype(a.dtype, jnp.floating):
                if a.shape != (g.num, g.box_dim):
                    raise ValueError(
                        f"{self.name}: continuous actions of group {g.name!r} have shape {a.shape}, "
                        f"expected ({g.num}, {g.box_dim})"
                    )
                if self.clip_actions:
                    a = jnp.clip(a, 0.0, 1.0)
                move = (
                    jnp.stack([a[:, 2] - a[:, 1], a[:, 4] - a[:, 3]], -1) if g.move else jnp.zeros((g.num, 2), a.dtype)
                )
                message = a[:, 5 * g.move :]
            else:
                raise ValueError(
                    f"{self.name}: actions of group {g.name!r} have dtype {a.dtype}; "
                    "expected integers (Discrete) or floats (Box)"
                )
            if not g.msg:
                message = jnp.zeros((g.num, self.dim_c), move.dtype)
            moves.append(move)
            messages.append(message.astype(move.dtype))
        return jnp.concatenate(moves), jnp.concatenate(messages)

    # --- one world step -------------------------------------------------------------------------
    def world_step(self, state: State, actions: tuple) -> State:
        """Physics and communication for one step; `step` += 1. No rewards, no reset."""
        move, message = self.decode_actions(actions)
        dtype = state.p_pos.dtype
        u = physics.action_forces(move.astype(dtype), self.accel, self.movable[: self.num_agents])
        force = jnp.zeros_like(state.p_pos).at[: self.num_agents].set(u)
        force = force + physics.contact_forces(state.p_pos, self.size, self.movable, self.pair_a, self.pair_b)
        p_pos, p_vel = physics.integrate(
            state.p_pos, state.p_vel, force, self.movable, self.max_speed, self.integration_order
        )
        c = physics.communicate(message.astype(state.c.dtype), self.silent)
        return state.replace(p_pos=p_pos, p_vel=p_vel, c=c, step=state.step + 1)

    def split_agents(self, x):
        """[num_agents, ...] -> tuple over groups of [group.num, ...]."""
        return tuple(x[g.start : g.start + g.num] for g in self.groups)

    # --- array API ------------------------------------------------------------------------------
    def reset_arrays(self, key):
        """key -> (obs tuple over groups of [n_g, obs_dim_g], State)."""
        state = self.reset_state(key)
        return self.observations(state), state

    def step_env(self, state: State, actions: tuple):
        """One step without auto-reset -> (obs tuple, State, rewards tuple of [n_g], metrics dict)."""
        state = self.world_step(state, actions)
        return self.observations(state), state, self.split_agents(self.rewards(state)), self.metrics(state)

    def step_arrays(self, key, state: State, actions: tuple):
        """One step with auto-reset after `max_steps` transitions.

        key: PRNG key (used for the next episode's reset); actions: tuple over groups.
        Returns (obs, state, rewards, done, info): obs tuple of [n_g, obs_dim_g] (the next episode's
        first observation when done), rewards tuple of [n_g], done [] bool, and info with
        `real_next_obs` (tuple, the true next observation), `terminated` and `truncated` ([] bool)
        and `metrics` (dict of per-step paper metrics).
        """
        obs, state, rewards, metrics = self.step_env(state, actions)
        done = state.step >= self.max_steps
        obs_reset, state_reset = self.reset_arrays(key)
        pick = lambda r, n: jnp.where(done, r, n)  # noqa: E731
        new_state = jax.tree.map(pick, state_reset, state)
        new_obs = jax.tree.map(pick, obs_reset, obs)
        info = {"real_next_obs": obs, "terminated": jnp.zeros((), bool), "truncated": done, "metrics": metrics}
        return new_obs, new_state, rewards, done, info

    def step_batch(self, keys, state: State, actions: tuple):
        """`jax.vmap(step_arrays)` over a leading batch axis B, with the same outputs (states bit for
        bit; observations and rewards up to last-bit float rounding, as XLA fuses the two programs
        differently), but computing the resets only on steps where some env of the batch is done.

        keys: [B] PRNG keys; state: State with leading axis B; actions: tuple over groups of [B, n_g]
        ints or [B, n_g, box_dim] floats. Returns step_arrays' (obs, state, rewards, done [B], info)
        with a leading B axis everywhere. Why: under `vmap` a per-env `lax.cond` becomes a select
        that evaluates both branches, so `vmap(step_arrays)` draws a whole batch of fresh episodes
        every step; here one batch-level `lax.cond` skips them on the 24 of 25 steps where no
        episode ends (when episodes run in lockstep, as in a vectorized rollout). Under a further
        `vmap` this cond turns into a select again and costs what `vmap(step_arrays)` costs.
        """
        obs, state, rewards, metrics = jax.vmap(self.step_env)(state, actions)
        done = state.step >= self.max_steps

        def with_resets(obs, state):
            obs_reset, state_reset = jax.vmap(self.reset_arrays)(keys)
            pick = lambda r, n: jnp.where(done.reshape(done.shape + (1,) * (n.ndim - 1)), r, n)  # noqa: E731
            return jax.tree.map(pick, obs_reset, obs), jax.tree.map(pick, state_reset, state)

        new_obs, new_state = jax.lax.cond(jnp.any(done), with_resets, lambda o, s: (o, s), obs, state)
        info = {"real_next_obs": obs, "terminated": jnp.zeros_like(done), "truncated": done, "metrics": metrics}
        return new_obs, new_state, rewards, done, info

    # --- edge API (dicts keyed by agent name) -----------------------------------------------
    def to_dict(self, per_group: tuple) -> dict:
        """Tuple over groups of [n_g, ...] -> {agent: [...]}."""
        return {a: x[i] for g, x in zip(self.groups, per_group) for i, a in enumerate(g.agents)}

    def from_dict(self, actions: dict) -> tuple:
        """{agent: action} -> tuple over groups of stacked actions; checks names and shapes."""
        if not isinstance(actions, dict):
            raise ValueError(
                f"{self.name}: actions must be a dict keyed by {list(self.agents)}, got {type(actions).__name__}"
            )
        missing = [a for a in self.agents if a not in actions]
        extra = [a for a in actions if a not in self.agent_index]
        if missing or extra:
            raise ValueError(
                f"{self.name}: action dict has missing agents {missing} and unknown agents {extra}; "
                f"expected exactly {list(self.agents)}"
            )
        out = []
        for g in self.groups:
            acts = [jnp.asarray(actions[a]) for a in g.agents]
            kinds = {bool(jnp.issubdtype(x.dtype, jnp.integer)) for x in acts}
            if len(kinds) > 1:
                raise ValueError(f"{self.name}: agents of group {g.name!r} mix integer and float actions")
            for a, x in zip(g.agents, acts):
                want = () if kinds == {True} else (g.box_dim,)
                if x.shape != want:
                    raise ValueError(
                        f"{self.name}: action of {a!r} has shape {x.shape}, expected {want} "
                        f"(a Discrete({g.discrete_n}) index or a Box vector of {g.box_dim})"
                    )
                if kinds == {True} and not isinstance(x, jax.core.Tracer) and not 0 <= int(x) < g.discrete_n:
                    raise ValueError(f"{self.name}: action {int(x)} of {a!r} is outside Discrete({g.discrete_n})")
            out.append(jnp.stack(acts))
        return tuple(out)

    def reset(self, key):
        """key -> ({agent: obs [obs_dim]}, State)."""
        obs, state = self.reset_arrays(key)
        return self.to_dict(obs), state

    def step(self, key, state: State, actions: dict):
        """JaxMARL-style step with auto-reset -> (obs, state, reward, done, info), dicts keyed by agent;
        done also has "__all__"; info["real_next_obs"] is a dict of true next observations."""
        obs, state, rewards, done, info = self.step_arrays(key, state, self.from_dict(actions))
        dones = {a: done for a in self.agents}
        dones["__all__"] = done
        info = dict(info, real_next_obs=self.to_dict(info["real_next_obs"]))
        return self.to_dict(obs), state, self.to_dict(rewards), dones, info
