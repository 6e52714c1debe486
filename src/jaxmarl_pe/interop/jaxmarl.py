"""Our env as a JaxMARL `MultiAgentEnv`, for JaxMARL code that needs its class and spaces.

Our `MPEEnv` already keeps JaxMARL's edge contract: `reset(key) -> (obs, state)`, `step(key, state, actions)
-> (obs, state, reward, done, info)` with dicts keyed by agent and `done["__all__"]`, `agents`,
`num_agents`, `observation_space(a)` / `action_space(a)` with `.shape`, `.n`, `.low`, `.high` and
`.sample(key)`. So JaxMARL's `LogWrapper` and `MPELogWrapper` take it as it is:

    from jaxmarl.wrappers.baselines import LogWrapper
    env = LogWrapper(jaxmarl_pe.make("simple_spread", variant="mpe2"))

Code that checks `isinstance(space, jaxmarl.environments.spaces.Discrete)` or reads the
`observation_spaces` / `action_spaces` dicts (JaxMARL's `CTRolloutManager`) needs `to_jaxmarl(env)`:
a `jaxmarl.environments.MultiAgentEnv` subclass with JaxMARL's spaces, whose `step_env` is our step
without reset and whose `step` is JaxMARL's own (auto-reset by `lax.select`, optional `reset_state`).
Episodes still last `env.max_steps` (25) transitions, not JaxMARL's 26; `info["real_next_obs"]` holds
the true last observation and `info["metrics"]` our per-step metrics. jaxmarl is imported on first use.
"""
from __future__ import annotations

import functools

import numpy as np


class JaxMARLAdapter:
    """The logic of `to_jaxmarl`'s class; mixed with `jaxmarl.environments.MultiAgentEnv` there."""

    def __init__(self, env):
        from jaxmarl.environments import spaces

        super().__init__(num_agents=env.num_agents)
        self.env = env
        self.agents = list(env.agents)
        self.observation_spaces = {a: spaces.Box(-np.inf, np.inf, env.observation_space(a).shape)
                                   for a in self.agents}
        if env.continuous_actions:
            self.action_spaces = {a: spaces.Box(0.0, 1.0, env.action_space(a).shape) for a in self.agents}
        else:
            self.action_spaces = {a: spaces.Discrete(env.action_space(a).n) for a in self.agents}

    def reset(self, key):
        """key -> ({agent: obs [obs_dim]}, State)."""
        return self.env.reset(key)

    def step_env(self, key, state, actions: dict):
        """One step without reset -> (obs, state, reward, done, info), dicts keyed by agent; done after max_steps."""
        del key  # MPE steps are deterministic
        obs, state, rewards, metrics = self.env.step_env(state, self.env.from_dict(actions))
        done = state.step >= self.env.max_steps
        dones = {a: done for a in self.agents}
        dones["__all__"] = done
        obs = self.env.to_dict(obs)
        return obs, state, self.env.to_dict(rewards), dones, {"real_next_obs": obs, "metrics": metrics}

    def get_obs(self, state) -> dict:
        """{agent: obs [obs_dim]} of a State."""
        return self.env.to_dict(self.env.observations(state))

    @property
    def name(self) -> str:
        """The scenario name, e.g. "simple_spread"."""
        return self.env.name

    @property
    def agent_classes(self) -> dict:
        """{group name: [agents]}, e.g. simple_tag {"adversary": [...], "agent": [...]}."""
        return {g.name: list(g.agents) for g in self.env.groups}


@functools.lru_cache(maxsize=None)
def _jaxmarl_class():
    from jaxmarl.environments import MultiAgentEnv

    class JaxMARLEnv(JaxMARLAdapter, MultiAgentEnv):
        """A jaxmarl_pe env as a JaxMARL MultiAgentEnv (see the module docstring)."""

    return JaxMARLEnv


def to_jaxmarl(env):
    """A JaxMARL `MultiAgentEnv` over our env (`jaxmarl_pe.make(...)`), with JaxMARL's spaces."""
    return _jaxmarl_class()(env)
