"""The command line: overrides, per-scenario defaults, and clear errors before anything compiles."""

from __future__ import annotations

import pytest
import yaml

from jaxmarl_pe.config import compose
from jaxmarl_pe.train import main


def test_defaults_are_the_paper_protocol():
    cfg = compose([])
    assert cfg.scenario == "simple_speaker_listener" and cfg.variant == "paper"
    assert (cfg.episodes, cfg.batch_size, cfg.buffer_size, cfg.update_every, cfg.warmup) == (
        25000,
        1024,
        10**6,
        100,
        25600,
    )
    assert compose(["algo=maddpg"]).to_dict() | {"learner": None} == cfg.to_dict() | {"learner": None}


def test_algo_maddpg_is_openais_recipe():
    lc = compose(["algo=maddpg"]).learner
    assert (lc.lr, lc.gamma, lc.tau, lc.grad_clip, lc.logit_reg, lc.hidden) == (0.01, 0.95, 0.01, 0.5, 0.001, (64, 64))
    assert (lc.clip_mode, lc.actor_other_actions, lc.update_order, lc.hard_gumbel) == (
        "per_tensor",
        "replay",
        "sequential",
        False,
    )
    assert (lc.num_critics, lc.policy_delay, lc.twin_min_weight) == (1, 1, 1.0)
    assert (lc.reward_scale, lc.value_transform, lc.target_bound, lc.actor_objective) == (1.0, "none", "none", "critic")
    assert (lc.target_init, lc.target_actions, lc.target_update, lc.gumbel_temp) == (
        "independent",
        "sample",
        "per_agent",
        1.0,
    )
    assert (lc.reward_norm, lc.q_reg, lc.critic_norm, lc.lr_decay, lc.infer_policies) == (
        "none",
        0.0,
        "none",
        "constant",
        False,
    )
    # every key at MADDPGConfig's defaults, which are openai's (the scenario sets `hidden`)
    from jaxmarl_pe.algos.maddpg import MADDPGConfig

    assert lc == MADDPGConfig(hidden=(64, 64))


def test_without_algo_a_maddpg_run_takes_the_general_preset_tuned_matd3_bound():
    """conf/train.yaml's default preset (issue 30): openai's recipe with six learner keys set otherwise, for MADDPG
    and DDPG teams alike; `algo=maddpg` is openai's recipe, and another family's run still takes its own preset."""
    import dataclasses

    for teams in ([], ["good=ddpg"], ["scenario=simple_tag", "good=maddpg", "adversary=ddpg"]):
        lc, recipe = compose(teams).learner, compose(teams + ["algo=maddpg"]).learner
        assert lc == compose(teams + ["algo=tuned_matd3_bound"]).learner
        assert (lc.num_critics, lc.policy_delay, lc.target_bound, lc.value_transform) == (2, 2, "reward_range", "sqrt")
        assert (lc.lr, lc.reward_scale) == (0.005, 10.0)
        assert lc == dataclasses.replace(
            recipe,
            lr=0.005,
            reward_scale=10.0,
            value_transform="sqrt",
            num_critics=2,
            policy_delay=2,
            target_bound="reward_range",
        )  # every other key at openai's value
    assert compose(["good=dqn"]).learner == compose(["good=dqn", "algo=dqn"]).learner  # the family's own preset


def test_the_presets_resolved_values_are_what_compose_gives():
    """`usage.preset_values` (the learner defaults --help lists) resolves a preset's `defaults:` chain as Hydra
    composes it, every learner key but the scenario's `hidden`."""
    import dataclasses

    from jaxmarl_pe.usage import default_preset, preset_bases, preset_values

    assert default_preset() == "tuned_matd3_bound"
    assert preset_bases("tuned_matd3_bound") == ["tuned_matd3", "tuned", "maddpg"] and preset_bases("maddpg") == []
    for preset in ("maddpg", "tuned", "tuned_matd3", "tuned_matd3_bound", "tuned_twin_bound", "modern"):
        composed = dataclasses.asdict(compose([f"algo={preset}"]).learner)
        composed = {k: list(v) if isinstance(v, tuple) else v for k, v in composed.items() if k != "hidden"}
        assert preset_values(preset) == composed, preset


def test_scenario_group_sets_paper_widths_and_sizes():
    tag = compose(["scenario=simple_tag", "good=ddpg", "num_seeds=3", "episodes=100"])
    assert tag.scenario == "simple_tag" and tag.learner.hidden == (128, 128)
    assert tag.env == {
        "num_good": 1,
        "num_adversaries": 3,
        "num_obstacles": 2,
        "good_max_speed": 1.3,
        "good_accel": 4.0,
        "shaped": False,
    }
    assert (tag.good, tag.adversary, tag.num_seeds, tag.episodes) == ("ddpg", "maddpg", 3, 100)
    spread = compose(["scenario=simple_spread", "scenario.env.N=6", "algo=modern"])
    assert spread.env == {"N": 6} and spread.learner.update_order == "simultaneous"


@pytest.mark.parametrize(
    "override,needle",
    [
        ("bogus=1", "bogus"),
        ("num_seeds=abc", "num_seeds"),
        ("num_envs=0", "num_envs=0"),
        ("good=ppo", "good='ppo'"),
        ("variant=gym", "variant='gym'"),
        ("scenario=simple_nope", "simple_nope"),
        ("algo.lr=fast", "lr"),
        ("scenario.env.M=3", "M"),
        ("num_envs=64", "multiple of num_envs=64"),
    ],
)
def test_bad_overrides_fail_clearly(override, needle, capsys):
    assert main([override]) == 2
    err = capsys.readouterr().err
    assert err.startswith("error:") and needle in err


def test_iterations_tile_the_run_exactly():
    for overrides in ([], ["num_envs=64", "episodes=25600"], ["episodes=100", "log_every=40"], ["num_envs=8"]):
        cfg = compose(overrides)
        assert cfg.iteration_episodes % cfg.num_envs == 0
        assert cfg.iteration_episodes * cfg.num_iterations == cfg.episodes
        assert cfg.iteration_steps % 25 == 0


def test_resume_overrides_parse_strings_and_numbers(tmp_path):
    import json

    from jaxmarl_pe.cli import config_from_argv

    (tmp_path / "config.json").write_text(json.dumps(compose(["episodes=100"]).to_dict()))
    cfg = config_from_argv([f"resume={tmp_path}", "episodes=200", "good=ddpg", "progress=false"])
    assert (cfg.episodes, cfg.good, cfg.progress, cfg.resume) == (200, "ddpg", False, str(tmp_path))
    with pytest.raises(ValueError, match="good='ppo'"):
        config_from_argv([f"resume={tmp_path}", "good=ppo"])
    with pytest.raises(ValueError, match="unknown override 'bogus'"):
        config_from_argv([f"resume={tmp_path}", "bogus=1"])


def test_a_saved_config_without_checkpoint_async_loads_with_the_default():
    from jaxmarl_pe.config import from_dict

    raw = compose([]).to_dict()
    del raw["checkpoint_async"]
    assert from_dict(raw).checkpoint_async is True
    raw["checkpoint_async"] = "no"
    with pytest.raises(ValueError, match="checkpoint_async='no' must be of type bool"):
        from_dict(raw)


def test_scenario_ranges_come_from_the_scenarios_and_agree_by_name():
    from jaxmarl_pe.config import RANGES, scenario_ranges
    from jaxmarl_pe.envs import SCENARIOS, scenario_arguments

    seen = {}
    for name in SCENARIOS:
        own = scenario_ranges(name)
        assert {k.removeprefix("scenario.env.") for k in own} <= set(scenario_arguments(name)), name
        for key, valid in own.items():
            assert seen.setdefault(key, valid) == valid, f"{name} declares {key} as {valid}, another as {seen[key]}"
            assert RANGES[key] == valid  # the table --help reads
    assert {k for k in RANGES if k.startswith("scenario.env.")} == set(seen)
    assert str(RANGES["scenario.env.local_ratio"]) == "a number in [0, 1]"
    assert str(RANGES["scenario.env.num_obstacles"]) == "an integer in [0, inf)"


def test_every_scenario_argument_has_one_meaning_from_its_spec():
    """The meanings --help shows: every argument in a scenario's `ranges` or `options`, and every key of its conf
    file's `env`, has a non-empty help; a name two scenarios share has one meaning."""
    from jaxmarl_pe.config import CONF_DIR
    from jaxmarl_pe.envs import SCENARIOS, scenario_arguments, scenario_spec

    seen = {}
    for name in SCENARIOS:
        spec = scenario_spec(name)
        assert not set(spec.ranges) & set(spec.options), name  # one declaration per argument
        assert set(spec.options) <= set(scenario_arguments(name)), name
        for arg in [*spec.ranges, *spec.options]:
            meaning = spec.help(arg)
            assert meaning.strip(), f"{name}: {arg} has no help"
            assert seen.setdefault(arg, meaning) == meaning, f"{name} means {arg} as {meaning!r}, another {seen[arg]!r}"
        conf = yaml.safe_load((CONF_DIR / "scenario" / f"{name}.yaml").read_text())
        assert all(spec.help(arg) for arg in conf["env"]), name


@pytest.mark.parametrize("name", ["123", "inf", "true", "1e3", "x=y"])
def test_compose_takes_path_keys_as_written(name):
    """A library caller's `compose` keeps run_dir= and resume= as directory names, as the command line does."""
    from jaxmarl_pe.config import compose

    assert compose([f"run_dir={name}"]).run_dir == name
    assert compose(["run_dir=null"]).run_dir is None


def test_from_dict_refuses_a_non_string_directory():
    import dataclasses

    from jaxmarl_pe.config import compose, from_dict

    raw = dataclasses.asdict(compose([]))
    raw["learner"] = dict(raw["learner"], hidden=list(raw["learner"]["hidden"]))
    raw["run_dir"] = 123
    with pytest.raises(ValueError, match=r"run_dir=123 must be a directory name"):
        from_dict(raw)
