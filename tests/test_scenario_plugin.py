"""A scenario owns its metrics: a test-only scenario, registered by one registry entry, trains, evaluates with its
own summary, renders with its own style and scripted policy and has its argument ranges checked, with nothing in
evaluate, render or config edited. Also: every real scenario defines each headline metric it reports."""

from __future__ import annotations

import re

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxmarl_pe
from jaxmarl_pe import evaluate
from jaxmarl_pe.config import RANGES, compose, from_dict, scenario_ranges
from jaxmarl_pe.envs import SCENARIOS, ArgRange, Group, MPEEnv, Spec, State, Style, scenario_spec
from jaxmarl_pe.envs.base import uniform
from jaxmarl_pe.render import frame, message_lines
from jaxmarl_pe.render.episodes import play_run, play_scenario
from jaxmarl_pe.render.policies import make_policy

NAME = "plugin_beacon"
AGENT_RGB = (1.0, 0.5, 0.0)
BEACON_RGB = (0.5, 0.0, 0.5)
REACH = 0.1


def _summary(m: dict) -> dict:
    """m["dist"] [25, episodes, n] -> the beacon's two headline metrics."""
    nearest = m["dist"][-1].min(-1)  # [episodes]
    return {"reached_pct": 100.0 * float(np.mean(nearest < REACH)), "final_nearest": float(np.mean(nearest))}


def _scripted(env, state):
    """Every agent heads for the beacon; nobody speaks."""
    n = env.num_agents
    return jnp.broadcast_to(state.p_pos[n], (n, 2)), jnp.zeros((n,), jnp.int32)


def _colours(env, state):
    return np.array([AGENT_RGB] * env.num_agents + [BEACON_RGB])


class Beacon(MPEEnv):
    """n_agents silent agents reach for one beacon; reward -(distance of the nearest agent)."""

    name = NAME
    spec = Spec(
        summary=_summary,
        scripted=_scripted,
        definitions={
            "reached_pct": "% of episodes whose nearest agent ends within 0.1 of the beacon",
            "final_nearest": "mean final distance of the nearest agent",
        },
        style=Style(_colours, notes=lambda env, state: ["beacon"]),
        ranges={
            "n_agents": ArgRange(int, 1, 4, help="agents"),
            "speed": ArgRange(float, 0.0, low_open=True, help="the agents' acceleration"),
        },
    )

    def __init__(self, variant: str = "paper", n_agents: int = 2, speed: float = 5.0, continuous_actions: bool = False):
        n = self.n = n_agents
        group = Group("agent", "good", tuple(f"agent_{i}" for i in range(n)), 0, obs_dim=4, move=True, msg=0)
        self._build(
            variant,
            [group],
            num_landmarks=1,
            dim_c=0,
            size=[0.05] * (n + 1),
            movable=[True] * n + [False],
            collide=[False] * (n + 1),
            max_speed=[None] * (n + 1),
            accel=[speed] * n,
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        """Agents and beacon U(-1, 1)^2, at rest."""
        p_pos = uniform(key, (self.n + 1, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((self.n, 0), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
        )

    def observations(self, state: State) -> tuple:
        """[n, 4]: own velocity, the beacon relative to the agent."""
        return (jnp.concatenate([state.p_vel[: self.n], state.p_pos[self.n] - state.p_pos[: self.n]], -1),)

    def _dist(self, state):
        return jnp.sqrt(jnp.sum(jnp.square(state.p_pos[: self.n] - state.p_pos[self.n]), -1))

    def rewards(self, state: State) -> jax.Array:
        """Every agent: -(the nearest agent's distance to the beacon)."""
        return jnp.full((self.n,), -jnp.min(self._dist(state)))

    def metrics(self, state: State) -> dict:
        """dist [n]: each agent's distance to the beacon."""
        return {"dist": self._dist(state)}


@pytest.fixture
def registered(monkeypatch):
    monkeypatch.setitem(SCENARIOS, NAME, Beacon)  # the one registry line a scenario adds
    return NAME


def _raw(**env) -> dict:
    raw = compose(["scenario=simple"]).to_dict()  # a composed config, pointed at the plugin
    raw.update(
        scenario=NAME,
        env=env,
        episodes=8,
        num_envs=2,
        num_seeds=2,
        seed=5,
        warmup=50,
        batch_size=16,
        buffer_size=400,
        log_every=4,
        checkpoint_every=8,
        progress=False,
        tensorboard=False,
    )
    return raw


def test_a_test_scenario_trains_evaluates_and_renders_from_its_own_spec(registered, tmp_path):
    from jaxmarl_pe.train import train

    config = from_dict(_raw(n_agents=3))
    run = train(config, tmp_path / "run")
    result = evaluate.evaluate(run, episodes=16)
    for seed in result["per_seed"].values():
        assert [k for k in seed if not k.startswith(("raw/", "reward/"))] == ["reached_pct", "final_nearest"]
        assert 0.0 <= seed["reached_pct"] <= 100.0 and seed["final_nearest"] >= 0.0
        assert sorted(k for k in seed if k.startswith("reward/")) == [
            "reward/agent_0",
            "reward/agent_1",
            "reward/agent_2",
        ]
    plotted = evaluate.headline_metrics(result["mean"])  # the panels of eval_seeds.png: its metrics, then rewards
    assert [k for k in plotted if not k.startswith("reward/")] == list(scenario_spec(NAME).definitions)
    assert (run / "eval_seeds.png").exists()

    _, env, states = play_run(run, episodes=2)  # the trained policy, drawn in the scenario's style
    state = jax.tree.map(lambda x: x[0, 0, 0], states)  # seed 0, the reset of episode 0
    img = frame(env, state.replace(p_pos=np.array([[5.0, 5.0]] * 3 + [[0.5, 0.0]])), size=400, messages=(), step=0)
    np.testing.assert_array_equal(img[200, 300], np.rint(255 * np.array(BEACON_RGB)))
    assert message_lines(env, state) == ["beacon"]


def test_its_scripted_policy_plays(registered):
    env = jaxmarl_pe.make(NAME, n_agents=2)
    states = play_scenario(env, "scripted", episodes=3, seed=1)
    start = np.linalg.norm(states.p_pos[0, :, :2] - states.p_pos[0, :, 2:], axis=-1)
    end = np.linalg.norm(states.p_pos[-1, :, :2] - states.p_pos[-1, :, 2:], axis=-1)
    assert (end < np.maximum(start, 0.1)).all()  # every agent closed in on the beacon (or was there)
    assert callable(make_policy(env, "random"))


@pytest.mark.parametrize(
    "env,key,valid",
    [
        ({"n_agents": 5}, "scenario.env.n_agents", "an integer in [1, 4]"),
        ({"n_agents": 0}, "scenario.env.n_agents", "an integer in [1, 4]"),
        ({"speed": 0.0}, "scenario.env.speed", "a number in (0, inf)"),
    ],
)
def test_its_argument_ranges_are_checked(registered, env, key, valid):
    with pytest.raises(ValueError, match=re.escape(f"config {key}=") + ".*" + re.escape(f"must be {valid}")):
        from_dict(_raw(**env))
    assert key in scenario_ranges(NAME) and key not in RANGES  # its own table, not config's


def test_a_scenario_without_declarations_reports_raw_metrics_only_and_is_not_drawn(monkeypatch):
    class Bare(Beacon):
        name = "plugin_bare"
        spec = Spec()

    monkeypatch.setitem(SCENARIOS, Bare.name, Bare)
    assert evaluate.summarize(Bare.name, {"dist": np.ones((25, 2, 2))}) == {"raw/dist": 1.0}
    env = jaxmarl_pe.make(Bare.name)
    with pytest.raises(ValueError, match="no colours for scenario 'plugin_bare'"):
        frame(env, env.reset_state(jax.random.key(0)))
    with pytest.raises(ValueError, match="no scripted policy for scenario 'plugin_bare'"):
        make_policy(env, "scripted")


@pytest.mark.parametrize("name", sorted(SCENARIOS))
def test_every_scenario_defines_the_headline_metrics_it_reports(name):
    env = jaxmarl_pe.make(name)
    one = env.metrics(env.reset_state(jax.random.key(0)))
    m = {k: np.broadcast_to(np.asarray(v), (25, 3) + np.shape(v)) for k, v in one.items()}  # [25, episodes, ...]
    headline = [k for k in evaluate.summarize(name, m) if not k.startswith("raw/")]
    definitions = scenario_spec(name).definitions
    assert headline, f"{name} reports no headline metric"
    assert {re.sub(r"@.*", "@<r>", k) for k in headline} == set(definitions)
