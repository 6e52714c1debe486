"""Every committed study, benchmark and reproduction command names the `algo=` preset of its MADDPG and DDPG runs,
and naming it changed no configuration when conf/train.yaml's default preset did.

conf/train.yaml's default preset was openai's recipe (`algo=maddpg`) and is now issue 30's general preset,
`tuned_matd3_bound`; the runs behind the committed results must regenerate unchanged. So each MADDPG / DDPG command
selects exactly one preset (a second `algo=` would silently win over the first: Hydra keeps the last), and composing
it gives the config that composing it without its `algo=maddpg` gave before the change (`conf_before`: conf/ with
train.yaml's default set back to openai's recipe). The runs of other families (DQN, the on-policy learners) take
their family's preset from their teams and name none. Composing is cheap (about 0.05 s, no compile); each study's
commands are all checked for their preset, and one per preset or lever is composed.
"""

from __future__ import annotations

import re
import shlex
import shutil

import pytest

import learner_pin  # tests/ is on sys.path (pytest's rootdir-relative import)
from benchmarks import checkpoint_memory, compile_cache, gpu_scale, init_compile, profile_train, protocol
from benchmarks import mappo_wall_time as mwt
from benchmarks import train_throughput as tt
from experiments import (
    appendix_runs,
    ensembles,
    infer_policies,
    interop_transfer,
    make_gifs,
    mappo_study,
    preset_study,
    runner,
    snapshot_figure,
    table1_study,
)
from jaxmarl_pe import config
from jaxmarl_pe.algos.learner import family_of
from jaxmarl_pe.cli import parse_pairs
from jaxmarl_pe.config import compose
from test_readme import DOCUMENTS, ROOT, readme_commands

RECIPE = "algo=maddpg"
DEFAULT = "tuned_matd3_bound"  # conf/train.yaml's default preset since issue 30 (openai's recipe before)


@pytest.fixture(scope="module")
def conf_before(tmp_path_factory):
    """A copy of conf/ as it was before the default preset changed: train.yaml's `algo` default openai's recipe."""
    conf = tmp_path_factory.mktemp("conf_before") / "conf"
    shutil.copytree(config.CONF_DIR, conf)
    train = conf / "train.yaml"
    text, n = re.subn(rf"(?m)^(\s*- algo:\s*){DEFAULT}\b", r"\g<1>maddpg", train.read_text())
    assert n == 1, "conf/train.yaml's default preset is no longer " + DEFAULT
    train.write_text(text)
    return conf


def compose_before(conf, args: list):
    """`compose(args)` over `conf` (`conf_before`): the config `args` gave while openai's recipe was the default."""
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(config, "CONF_DIR", conf)
        return compose(args)


def family(args: list) -> str:
    """The learner family of a command's teams (maddpg where it names none: conf/train.yaml's teams)."""
    pairs, _ = parse_pairs(args, ("good", "adversary"))
    return family_of([v for _, v in pairs] or ["maddpg"])


def presets(args: list) -> list:
    return [a for a in args if a.startswith("algo=")]


def study_commands() -> dict:
    """{study: {run name: trainer arguments}}, as each study builds them (without run_dir=)."""
    gifs = {n: make_gifs.BASE + o for n, o in make_gifs.EXAMPLES.items()}
    snapshots = {n: make_gifs.BASE + o for row in snapshot_figure.ROWS.values() for n, o in row.values()}
    return {
        "appendix_runs": {n: r.command()[3:] for n, r in appendix_runs.RUNS.items()},
        "preset_study": {n: preset_study.train_args(n) for n in preset_study.run_names()},
        "table1_study": {n: table1_study.train_args(n) for n in table1_study.LEVERS},
        "ensembles": {f"{s}_{k}": ensembles.run_args(s, k) for s in ensembles.SETTINGS for k in ("S", "E")},
        "infer_policies": {n: infer_policies.BASE + o for n, (o, _) in infer_policies.ROWS.items()},
        "interop_transfer": {
            n: [f"scenario={s}"] + extra + interop_transfer.COMMON
            for n, (s, _, extra) in interop_transfer.TASKS.items()
        },
        "make_gifs": gifs,
        "snapshot_figure": snapshots,
        "mappo_study": {n: mappo_study.command(n, 10, None) for n in mappo_study.cells()},
        "benchmarks.protocol": {n: protocol.case_overrides(n) for n in protocol.CASES},
        "benchmarks.checkpoint_memory": {"full": checkpoint_memory.BASE, "tiny": checkpoint_memory.TINY},
        "benchmarks.mappo_wall_time": {n: mwt.cell_args(n, 10, 1000) for n in mappo_study.cells()},
        "docs.reproduction": reproduction_commands(),
    }


def reproduction_commands() -> dict:
    """{page:index: trainer arguments} of the `python -m jaxmarl_pe.train` commands of the ```bash blocks
    (`test_readme`'s convention) of the pages under docs/reproduction/, which regenerate those pages' numbers."""
    out = {}
    for path in DOCUMENTS:
        if path.parent.name == "reproduction":
            for i, command in enumerate(readme_commands(path.read_text())):
                words = shlex.split(command)
                if words[:3] == ["python", "-m", "jaxmarl_pe.train"] and not any(
                    w.startswith("resume=") for w in words
                ):
                    out[f"{path.relative_to(ROOT)}:{i}"] = words[3:]
    return out


class Composed(Exception):
    """Raised by `capture` in place of composing: the arguments a benchmark would compose."""


def capture(monkeypatch, module) -> list:
    """Make `module.compose` record its arguments and raise Composed; returns the record."""
    seen = []

    def record(args):
        seen.append(list(args))
        raise Composed

    monkeypatch.setattr(module, "compose", record)
    return seen


def benchmark_commands(monkeypatch) -> dict:
    """{name: the arguments the in-process benchmarks compose}, each caught at its compose call."""
    calls = {
        "train_throughput.measure": (tt, lambda: tt.measure("simple_spread", 1, 1, 40)),
        "train_throughput.paper_protocol": (tt, lambda: tt.paper_protocol("simple_speaker_listener", "ddpg")),
        "train_throughput.scenario_profile": (tt, lambda: tt.scenario_profile("simple_tag")),
        "gpu_scale.seeds_scale": (gpu_scale, lambda: gpu_scale.seeds_scale(4, 4096, 8)),
        "profile_train.main": (profile_train, lambda: profile_train.main(["--out", "/nonexistent"])),
    }
    out = {}
    for name, (module, call) in calls.items():
        seen = capture(monkeypatch, module)
        with pytest.raises(Composed):
            call()
        out[name] = seen[0]
    return out


def check_presets(commands: dict) -> None:
    for name, args in commands.items():
        if family(args) == "maddpg":
            assert len(presets(args)) == 1, (name, presets(args))
        else:  # the family's own preset, from its teams (`config.compose`)
            assert RECIPE not in args and len(presets(args)) <= 1, (name, args)


def same_config(conf_before, args: list) -> None:
    """Composing `args` gives the config that `args` without its `algo=maddpg` gave while openai's recipe was the
    default preset (`conf_before`), and not the one it gives now."""
    bare = [a for a in args if a != RECIPE]
    assert len(bare) == len(args) - 1, args
    now = compose(args).to_dict()
    assert now == compose_before(conf_before, bare).to_dict(), args
    assert now != compose(bare).to_dict(), args  # naming the recipe is what keeps it


@pytest.mark.parametrize("study", list(study_commands()))
def test_every_maddpg_run_of_a_study_names_one_preset(study):
    commands = study_commands()[study]
    assert commands
    check_presets(commands)


def test_the_benchmarks_name_openais_recipe(monkeypatch, conf_before):
    commands = benchmark_commands(monkeypatch)
    check_presets(commands)
    assert all(RECIPE in args for args in commands.values()), commands
    for args in commands.values():
        same_config(conf_before, args)
    # the child processes' scripts compose a list of their own
    assert f'"{RECIPE}"' in compile_cache.CHILD and f'"{RECIPE}"' in init_compile.CHILD


def sample(commands: dict, key) -> list:
    """One command per `key(name)` among those that name openai's recipe, the first in the study's order."""
    picked = {}
    for name, args in commands.items():
        if RECIPE in args:
            picked.setdefault(key(name), args)
    return list(picked.values())


def test_naming_openais_recipe_changes_no_configuration(conf_before):
    commands = study_commands()
    runs = appendix_runs.RUNS
    picked = sample(commands["appendix_runs"], lambda n: (runs[n].preset, runs[n].table))  # a lever's too
    assert {runs[n].preset for n, a in commands["appendix_runs"].items() if RECIPE in a} == {
        "faithful",
        *appendix_runs.LEVERS,
    }
    picked += sample(commands["preset_study"], lambda n: n.split("+", 1)[1])  # untrained, faithful, matd3
    picked += sample(commands["preset_study"], lambda n: n.split("+", 1)[0])  # every case
    # Table 1: a lever per kind, its learner switches (`algo.<key>=`, on the recipe) alone or beside each other key
    kind = {
        n: tuple(sorted({"algo." if w.startswith("algo.") else w.split("=", 1)[0] for w in o}))
        for n, (o, _) in table1_study.LEVERS.items()
    }
    picked += sample(commands["table1_study"], kind.get)
    picked += sample(commands["docs.reproduction"], lambda n: n.split(":", 1)[0])  # one per page
    for study in set(commands) - {"appendix_runs", "preset_study", "table1_study", "docs.reproduction"}:
        picked += sample(commands[study], lambda n: n)
    assert len(picked) <= 60  # about 0.1 s a pair on a busy machine: the file stays well under 30 s
    for args in picked:
        same_config(conf_before, args)


def test_the_command_builder_names_the_recipe_of_maddpg_and_ddpg_runs_only():
    assert runner.explicit_algo([]) == runner.explicit_algo(["scenario=simple_tag", "good=ddpg"]) == [RECIPE]
    assert runner.explicit_algo(["good=maddpg", "adversary=ddpg", "algo.lr=0.005"]) == [RECIPE]
    assert runner.explicit_algo(["algo=tuned", "good=ddpg"]) == runner.explicit_algo(["algo=maddpg"]) == []
    assert runner.explicit_algo(["good=dqn"]) == runner.explicit_algo(["good=mappo", "num_envs=125"]) == []
    # the levers of Table 1 and the appendix: their switches on top of the recipe; the other learners', none
    assert table1_study.train_args("lr1e-3_hsqrt")[-3:] == ["algo.lr=0.001", "algo.value_transform=sqrt", RECIPE]
    assert presets(table1_study.train_args("actor_critic")) == []
    assert presets(table1_study.train_args("tuned")) == ["algo=tuned"]
    cmd = appendix_runs.RUNS["t4_n2_ddpg_ddpg+lr5e3"].command()
    assert cmd[-2:] == [RECIPE, "algo.lr=0.005"]


def test_the_learner_pin_names_openais_recipe(conf_before):
    assert presets(learner_pin.OVERRIDES) == [RECIPE]
    same_config(conf_before, learner_pin.OVERRIDES)


def test_the_copy_of_conf_before_the_change_differs_only_in_the_default_preset(conf_before):
    changed = [p.relative_to(conf_before) for p in sorted(conf_before.rglob("*.yaml"))]
    changed = [p for p in changed if (conf_before / p).read_text() != (config.CONF_DIR / p).read_text()]
    assert [str(p) for p in changed] == ["train.yaml"]
    assert compose_before(conf_before, []).to_dict() == compose([RECIPE]).to_dict()
    assert compose([]).learner == compose([f"algo={DEFAULT}"]).learner != compose([RECIPE]).learner
