"""One source of validation: typed fields state each key's meaning and valid values once (`jaxmarl_pe.fields`);
the learners' configs, `TrainConfig`, `RANGES` and `--help` read them. The command lines share one `key=value`
parser and one enum of exit statuses (`jaxmarl_pe.cli`). Nothing here compiles."""

from __future__ import annotations

import dataclasses
import pathlib
import re

import pytest

from jaxmarl_pe import fields
from jaxmarl_pe.algos.dqn import DQNConfig
from jaxmarl_pe.algos.maddpg import MADDPGConfig
from jaxmarl_pe.algos.onpolicy import PGConfig
from jaxmarl_pe.cli import EXIT_MEANINGS, ExitStatus, parse_pairs
from jaxmarl_pe.config import RANGES, TrainConfig
from jaxmarl_pe.usage import config_keys, help_text

LEARNER_CONFIGS = (MADDPGConfig, DQNConfig, PGConfig)
DOCS = pathlib.Path(__file__).resolve().parents[1] / "docs" / "training.md"


@pytest.mark.parametrize("cls", (TrainConfig, *LEARNER_CONFIGS))
def test_every_field_has_a_help_string(cls):
    assert [f.name for f in dataclasses.fields(cls) if not f.metadata.get("help")] == []


def test_a_name_two_learner_families_share_has_one_range_and_one_choice_set():
    seen = {}
    for cls in LEARNER_CONFIGS:
        for f in dataclasses.fields(cls):
            valid = (f.metadata.get("range"), fields.choices_of(f))
            assert seen.setdefault(f.name, valid) == valid, f"{cls.__name__}.{f.name}"
    assert RANGES["algo.lr"] == fields.POSITIVE and RANGES["scenario.hidden"] == fields.count()
    assert RANGES["episodes"] == fields.ranges(TrainConfig)["episodes"]


@pytest.mark.parametrize(
    "cls,kwargs,needle",
    [
        (MADDPGConfig, {"lr": 0.0}, "lr=0.0 must be a number in (0, inf)"),
        (MADDPGConfig, {"num_critics": 3}, "num_critics=3 must be an integer in [1, 2]"),
        (MADDPGConfig, {"grad_clip": -1.0}, "grad_clip=-1.0 must be a number in (0, inf)"),
        (MADDPGConfig, {"update_order": "bogus"}, "update_order='bogus' is not one of ('sequential', 'simultaneous')"),
        (MADDPGConfig, {"hard_gumbel": 1}, "hard_gumbel=1 must be of type bool"),
        (MADDPGConfig, {"hidden": (64, 0)}, "hidden=(64, 0) must be a non-empty tuple, each item an integer in [1"),
        (MADDPGConfig, {"infer_policies": True, "action_mode": "continuous"}, "needs action_mode='discrete'"),
        (DQNConfig, {"eps_decay": 0.0}, "eps_decay=0.0 must be a number in (0, 1]"),
        (DQNConfig, {"eps_start": 0.1, "eps_end": 0.2}, "eps_end=0.2 must be at most eps_start=0.1"),
        (PGConfig, {"kl_beta": 1e5}, "kl_beta=100000.0 must be a number in [0.0001, 10000]"),
        (PGConfig, {"objective": "clip"}, "objective='clip' is not one of ('vanilla', 'kl_penalty', 'clipped')"),
        (PGConfig, {"minibatches": 0}, "minibatches=0 must be an integer in [1, inf)"),
    ],
)
def test_a_learner_config_checks_each_field_by_its_metadata(cls, kwargs, needle):
    with pytest.raises(ValueError) as err:
        cls(**kwargs)
    assert needle in str(err.value) and "\n" not in str(err.value)


def test_the_defaults_are_valid_and_a_choice_or_a_range_is_accepted():
    for cls in LEARNER_CONFIGS:
        fields.validate(cls())
    fields.check(TrainConfig, {"devices": "auto"})
    fields.check(TrainConfig, {"devices": 3})
    with pytest.raises(ValueError, match=r"^config devices=0 must be 'auto' or an integer in \[1, inf\)$"):
        fields.check(TrainConfig, {"devices": 0}, "config ")


def test_help_shows_every_fields_meaning_and_valid_values():
    text = help_text()
    docs = config_keys()
    assert all(doc.meaning for doc in docs)
    for doc in docs:
        if doc.key in RANGES:  # every numeric key's range, as the errors write it
            assert str(RANGES[doc.key]) in doc.valid and f"{RANGES[doc.key]}]" in text, doc.key
    by_key = {doc.key: doc for doc in docs}
    assert by_key["algo.clip_mode"].valid == "per_tensor | global"
    assert (
        by_key["algo.lr"].meaning
        == next(f for f in dataclasses.fields(MADDPGConfig) if f.name == "lr").metadata["help"]
    )
    assert by_key["devices"].valid == "auto or an integer in [1, inf)"
    assert by_key["eval_episodes"].valid == "an integer in [0, inf)"


def test_help_names_the_default_preset_and_lists_its_learner_values_beside_openais():
    text = help_text()
    assert (
        "algo=tuned_matd3_bound" in text.splitlines()[text.splitlines().index("Groups (a file of conf/<group>/):") + 2]
    )
    assert (
        "Learner keys (defaults of algo=tuned_matd3_bound, the default preset: conf/algo/tuned_matd3_bound.yaml over "
        "tuned_matd3, tuned, maddpg;\nin parentheses openai's released recipe, algo=maddpg, where it differs"
    ) in text
    lines = {line.split()[0]: line for line in text.splitlines() if line.startswith("  algo.")}
    for key, value, openai in (
        ("lr", "0.005", "0.01"),
        ("reward_scale", "10.0", "1.0"),
        ("value_transform", "sqrt", "none"),
        ("num_critics", "2", "1"),
        ("policy_delay", "2", "1"),
        ("target_bound", "reward_range", "none"),
    ):
        assert lines[f"algo.{key}={value}"].endswith(f"(algo=maddpg: {openai})"), key
    assert "algo=maddpg" not in lines["algo.gamma=0.95"] and "algo=maddpg" not in lines["algo.tau=0.01"]
    by_key = {doc.key: doc for doc in config_keys()}
    assert by_key["algo"].default == "tuned_matd3_bound" and by_key["algo.num_critics"].note == "algo=maddpg: 1"


def test_the_exit_statuses_are_one_enum_listed_by_help_and_the_docs():
    assert {s.name: int(s) for s in ExitStatus} == dict(OK=0, BAD_INPUT=2, DIVERGED=3, STOPPED=4, WRITE_FAILED=5)
    assert set(EXIT_MEANINGS) == set(ExitStatus)
    text, docs = help_text(), DOCS.read_text()
    for status in ExitStatus:
        assert f"{int(status)} {status.name}" in text
        assert f"| {int(status)} | `{status.name}` |" in docs


def test_the_train_module_docstring_lists_every_exit_status():
    import jaxmarl_pe.train as train_mod

    listed = train_mod.__doc__.split("Exit statuses (`cli.ExitStatus`):")[1].split(".")[0]
    assert re.findall(r"\b(\d) ", listed) == [str(int(status)) for status in ExitStatus]
    assert train_mod.STOPPED is ExitStatus.STOPPED and train_mod.WRITE_FAILED is ExitStatus.WRITE_FAILED


def test_parse_pairs_keeps_values_as_written_and_the_other_words_in_order():
    pairs, rest = parse_pairs(["run=123", "x", "out=a=b", "run=", "seed=1", "run=inf"], ("run", "out"))
    assert pairs == [("run", "123"), ("out", "a=b"), ("run", ""), ("run", "inf")]
    assert rest == ["x", "seed=1"]
    assert parse_pairs([], ("run",)) == ([], [])
