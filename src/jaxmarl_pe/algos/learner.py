"""The learner interface that `jaxmarl_pe.fused` composes, and the registry of algorithm families.

A learner owns the agents of a run, and a replay learner its replay too; it knows nothing of environments. The
trainer hands it `AgentSpec`s (one per agent, in env.agents order; the per-team algorithm is `spec.algo`, the team
`spec.team`) and composes it through the `Learner` protocol only, so a new algorithm plugs in without a special
case in `fused.py` (the anchor is Stoix's OffPolicyLearnerState: the learner's state holds its buffer):

* `init(key) -> state`, the learner's whole state (a pytree; a replay learner's is an `algos.replay.ReplayState`
  of its networks, e.g. MADDPG's tuple of `GroupLearner`, and its replay buffer(s));
* `act(key, state, obs, deterministic=False[, context=...]) -> actions`: obs a tuple over groups of
  [..., n_g, obs_dim_g], actions a tuple of [..., n_g, act_dim_g] (what the env executes);
* `observe(state, item[, context]) -> state`: a replay learner adds one env step's items to its own replay.
  item: {obs, act, rew, next_obs: tuples over groups of [num_envs, n_g, obs_dim_g], [num_envs, n_g, act_dim_g],
  [num_envs, n_g]; terminated: [num_envs] bool (always False: MPE's time limit bootstraps); last: [num_envs] bool,
  the step ended its episode}; the learner keeps the fields it needs;
* `update(key, state, round_index, rounds) -> (state, metrics)`: the `rounds` update rounds ([] int32, 0 at most
  env steps) due after one env step, round_index ([] int32) the rounds done before; the learner draws its own
  minibatches (and anything else it learns from, such as its replay's reward moments or newest items) from its
  replay. metrics: {name: [num_agents]}, summed over the rounds (zeros when none ran);
* `on_reset(key, state, n) -> context`, OPTIONAL: what the learner draws when n episodes start (at init and at
  every reset, one per env; e.g. an ensemble team's sub-policy per episode, Sec. 4.3). When a learner has it, the
  trainer keeps the context of the episodes in flight and hands it back to `act(..., context=...)` and
  `observe(state, item, context)`, and to nothing else;
* `batch_episodes: int`: 0 for a replay learner (all of the above). An on-policy learner sets it > 0 and needs no
  `observe`: the trainer collects that many whole episodes with the current policy and calls
  `update(key, state, batch, round_index)` once per batch, with the batch in place of the round count: the items
  of every step, time-major, leaves [T, num_envs, ...] with T = 25 * batch_episodes / num_envs.

Families: `FAMILIES[name]` gives the config class that `algo=` fills, the learner class, and the per-team
algorithm names (`good=`, `adversary=`) it implements. MADDPG's family implements "maddpg" and "ddpg", the
independent-DQN family "dqn", and the on-policy families "reinforce", "actor_critic", "trpo", "ippo" and "mappo"
one learner (`onpolicy.PolicyGradient`) with a preset each. A run takes one family (for the teams its scenario has);
without an `algo=` override, a family's default preset is conf/algo/<family>.yaml, except MADDPG's, whose default is
conf/train.yaml's (`tuned_matd3_bound`; openai's released recipe is `algo=maddpg`).
"""

from __future__ import annotations

import dataclasses
from typing import Any, Callable, Protocol

from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.dqn import DQN, DQNConfig
from jaxmarl_pe.algos.maddpg import MADDPG, MADDPGConfig
from jaxmarl_pe.algos.onpolicy import PGConfig, PolicyGradient
from jaxmarl_pe.algos.replay import ReplayConfig


class Learner(Protocol):
    """What the trainer composes (see the module docstring for shapes; `on_reset` is optional)."""

    specs: tuple[AgentSpec, ...]
    batch_episodes: int

    def init(self, key) -> Any:
        """The learner's whole state for one seed (with its replay, for a replay learner)."""

    def act(self, key, state, obs: tuple, deterministic: bool | str = False) -> tuple:
        """Actions of every group from their observations (and `context=`, when the learner has `on_reset`)."""

    def observe(self, state, item: dict) -> Any:
        """A replay learner's state with one env step's items in its replay (and `context`, with `on_reset`)."""

    def update(self, key, state, round_index, rounds) -> tuple[Any, dict]:
        """The update rounds of one env step (an on-policy learner: one update on a batch): (state, metrics)."""


@dataclasses.dataclass(frozen=True)
class Family:
    """An algorithm family: its config class (filled by `algo=`), its learner class and its per-team names."""

    config: type
    learner: Callable[..., Learner]  # (specs, config, total_rounds=, replay=ReplayConfig) -> Learner
    algos: tuple[str, ...]


FAMILIES = {
    "maddpg": Family(config=MADDPGConfig, learner=MADDPG, algos=("maddpg", "ddpg")),
    "dqn": Family(config=DQNConfig, learner=DQN, algos=("dqn",)),
    **{name: Family(config=PGConfig, learner=PolicyGradient, algos=(name,)) for name in PolicyGradient.ALGOS},
}


def algo_names() -> tuple[str, ...]:
    """Every valid good= / adversary= value, family by family."""
    return tuple(a for f in FAMILIES.values() for a in f.algos)


def family_of(algos) -> str:
    """The one family that implements every name in `algos` (e.g. the good and adversary teams' algorithms).

    Raises ValueError naming a name no family implements, or two families in one run.
    """
    algos, names = tuple(algos), []
    for algo in algos:
        found = [name for name, f in FAMILIES.items() if algo in f.algos]
        if not found:
            raise ValueError(f"algorithm {algo!r} is not one of {algo_names()}")
        names.append(found[0])
    if len(set(names)) > 1:
        raise ValueError(
            f"algorithms {tuple(algos)} come from different families {sorted(set(names))}; one run takes one family"
        )
    return names[0]


def make_learner(
    specs: tuple[AgentSpec, ...], config, total_rounds: int = 1, replay: ReplayConfig = ReplayConfig()
) -> Learner:
    """The learner of the family that implements the specs' algorithms, built from its config `config`; replay:
    the sizes of a replay learner's replay (an on-policy learner ignores them)."""
    family = FAMILIES[family_of(s.algo for s in specs)]
    if not isinstance(config, family.config):
        raise TypeError(f"a {type(config).__name__} was given to the {family.config.__name__} family")
    return family.learner(specs, config, total_rounds=total_rounds, replay=replay)
