"""`python -m jaxmarl_pe.train --help`: every key with its default, meaning and valid values.

A key's meaning and valid values come from its typed field (`jaxmarl_pe.fields`): the run keys from
`config.TrainConfig`, the learner keys from each family's config class, `scenario.hidden` from their `hidden`
field; its default is the composed conf file's value (`conf/train.yaml`; for the learner keys, train.yaml's default
preset as `config.compose` resolves it, `preset_values`, and openai's recipe's value, `algo=maddpg`, beside a
key where it differs). The scenario arguments `scenario.env.*` are each scenario's `__init__` arguments, not fields:
their meanings and ranges are what its module's `spec` declares (`envs.spec.Spec.help`, the `ArgRange`s that
`config.scenario_ranges` converts), their defaults `conf/scenario/<name>.yaml`'s. The exit statuses are
`cli.ExitStatus`.
"""

from __future__ import annotations

import dataclasses
import pathlib

from jaxmarl_pe import fields
from jaxmarl_pe.algos.learner import FAMILIES
from jaxmarl_pe.cli import EXIT_MEANINGS
from jaxmarl_pe.config import CONF_DIR, RANGES, TrainConfig, compose
from jaxmarl_pe.envs.registry import scenario_spec


def _header(path: pathlib.Path) -> str:
    """The first whole-line comment of a conf file (a preset's one-line description)."""
    for line in path.read_text().splitlines():
        if line.startswith("#"):
            return line.lstrip("# ").strip()
    return ""


def _yaml(path: pathlib.Path) -> dict:
    import yaml

    return yaml.safe_load(path.read_text()) or {}


def _flatten(tree: dict, prefix: str = "") -> dict:
    out = {}
    for key, value in tree.items():
        if isinstance(value, dict) and value:
            out.update(_flatten(value, f"{prefix}{key}."))
        else:
            out[f"{prefix}{key}"] = value
    return out


@dataclasses.dataclass(frozen=True)
class KeyDoc:
    """One command-line key: `key` as written (`algo.lr`), its `default` as text, its `meaning` (its field's
    help), what is `valid` ("" when anything of its type is), the `section` it is listed under and a `note` after it
    ("" or, for a learner key, openai's value where the default preset sets another)."""

    key: str
    default: str
    meaning: str
    section: str
    valid: str = ""
    note: str = ""


def _text(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value).replace(" ", "")


# (preset, help section): the keys only DQN's and the on-policy baselines' presets have, after MADDPG's (listed with
# the default of that preset; the fields of its family's config class)
OTHER_FAMILY_KEYS = (("dqn", "algo-dqn"), ("actor_critic", "algo-pg"), ("ippo", "algo-pg"))
RECIPE = "maddpg"  # openai's released recipe, conf/algo/maddpg.yaml: every MADDPG switch at openai's value
RECIPE_FILE = CONF_DIR / "algo" / f"{RECIPE}.yaml"


def default_preset() -> str:
    """The learner preset of `python -m jaxmarl_pe.train` without `algo=`: conf/train.yaml's `defaults` entry."""
    train = _yaml(CONF_DIR / "train.yaml")
    return next(d["algo"] for d in train["defaults"] if isinstance(d, dict) and "algo" in d)


def preset_bases(name: str) -> list[str]:
    """The presets `name` builds on, nearest first (tuned_matd3_bound -> [tuned_matd3, tuned, maddpg])."""
    bases = [d for d in _yaml(CONF_DIR / "algo" / f"{name}.yaml").get("defaults", []) if d != "_self_"]
    return [b for base in bases for b in (base, *preset_bases(base))]


def preset_values(name: str) -> dict:
    """A preset's learner keys as `config.compose` resolves its `defaults:` chain ({key: value}, every learner key
    of conf/algo/<RECIPE>.yaml, tuples as lists like the yaml's), so --help lists what a run gets."""
    learner = dataclasses.asdict(compose([f"algo={name}"]).learner)
    return {k: list(learner[k]) if isinstance(learner[k], tuple) else learner[k] for k in _yaml(RECIPE_FILE)}


def _field_doc(cls, name: str, key: str, default, section: str) -> KeyDoc:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return KeyDoc(key, _text(default), f.metadata.get("help", ""), section, fields.valid_text(f))


def config_keys() -> list[KeyDoc]:
    """Every key of conf/: the groups, the run keys (TrainConfig's fields, with train.yaml's defaults), the
    MADDPG learner keys at the default preset's values (`preset_values`; `note` gives openai's recipe's where it
    differs), those only the other families have (`OTHER_FAMILY_KEYS`) and each scenario file's keys
    (`scenario.hidden`, `scenario.env.<argument>`, whose meaning is its scenario's `spec.help(argument)`)."""
    train = _yaml(CONF_DIR / "train.yaml")
    keys = []
    for group, name in (("scenario", "scenario"), ("algo", "learner")):
        options = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        default = next(d[group] for d in train["defaults"] if isinstance(d, dict) and group in d)
        doc = _field_doc(TrainConfig, name, group, default, "groups")
        keys.append(dataclasses.replace(doc, valid=" | ".join(options)))
    keys += [_field_doc(TrainConfig, key, key, value, "train") for key, value in train.items() if key != "defaults"]
    recipe = preset_values(RECIPE)
    for key, value in preset_values(default_preset()).items():  # MADDPG's keys, at the default preset's values
        doc = _field_doc(FAMILIES["maddpg"].config, key, f"algo.{key}", value, "algo")
        note = f"algo={RECIPE}: {_text(recipe[key])}" if recipe[key] != value else ""
        keys.append(dataclasses.replace(doc, note=note))
    seen = set(recipe)
    for preset, section in OTHER_FAMILY_KEYS:  # then the keys only the other families' presets have
        for key, value in _yaml(CONF_DIR / "algo" / f"{preset}.yaml").items():
            if key != "defaults" and key not in seen:
                seen.add(key)
                keys.append(_field_doc(FAMILIES[preset].config, key, f"algo.{key}", value, section))
    for path in sorted((CONF_DIR / "scenario").glob("*.yaml")):
        spec = scenario_spec(path.stem)
        for key, value in _flatten(_yaml(path)).items():
            if key == "hidden":
                keys.append(_field_doc(FAMILIES["maddpg"].config, "hidden", "scenario.hidden", value, path.stem))
            elif key != "name" and not (key == "env" and value == {}):
                valid = str(RANGES.get(f"scenario.{key}", ""))
                meaning = spec.help(key.removeprefix("env."))
                keys.append(KeyDoc(f"scenario.{key}", _text(value), meaning, path.stem, valid))
    return keys


def _entry(key: str, meaning: str) -> str:
    return f"  {key:<36} {meaning}" if len(key) < 37 else f"  {key}\n  {'':<36} {meaning}"


def _key_entry(doc: KeyDoc) -> str:
    text = doc.meaning + (f" [{doc.valid}]" if doc.valid else "") + (f" ({doc.note})" if doc.note else "")
    return _entry(f"{doc.key}={doc.default}", text)


def help_text(extra: dict[str, str] | None = None) -> str:
    """The usage text of `python -m jaxmarl_pe.train`: every key of conf/ with its default, meaning and valid
    values, and the exit statuses. extra: {key: meaning} of keys that are not part of the config (e.g.
    jax.distributed's)."""
    keys = config_keys()
    lines = [
        "usage: python -m jaxmarl_pe.train [--help] [--check] [key=value ...]",
        "",
        "Trains MADDPG/DDPG, or another learner (good=dqn | reinforce | actor_critic | trpo | ippo | mappo, with",
        "its preset conf/algo/<name>.yaml); key=value pairs are Hydra overrides of src/jaxmarl_pe/conf/. --check",
        "validates the overrides and the run directory, prints the resolved config and exits (nothing is compiled",
        "or written).",
        "",
        "Exit statuses (jaxmarl_pe.cli.ExitStatus):",
        *(_entry(f"{int(status)} {status.name}", meaning) for status, meaning in EXIT_MEANINGS.items()),
        "",
        "Groups (a file of conf/<group>/):",
    ]
    lines += [_key_entry(k) for k in keys if k.section == "groups"]
    lines += [_entry(f"  algo={p.stem}", _header(p)) for p in sorted((CONF_DIR / "algo").glob("*.yaml"))]
    lines += ["", "Run keys (defaults of conf/train.yaml):"]
    lines += [_key_entry(k) for k in keys if k.section == "train"]
    preset = default_preset()
    lines += [
        "",
        f"Learner keys (defaults of algo={preset}, the default preset: conf/algo/{preset}.yaml over "
        f"{', '.join(preset_bases(preset))};",
        f"in parentheses openai's released recipe, algo={RECIPE}, where it differs; the other presets change some):",
    ]
    lines += [_key_entry(k) for k in keys if k.section == "algo"]
    lines += ["", "Learner keys of good=dqn only (conf/algo/dqn.yaml):"]
    lines += [_key_entry(k) for k in keys if k.section == "algo-dqn"]
    lines += [
        "",
        "Learner keys of good=reinforce | actor_critic | trpo | ippo | mappo only (defaults of "
        "conf/algo/actor_critic.yaml, then the PPO keys with conf/algo/ippo.yaml's; each preset sets its own):",
    ]
    lines += [_key_entry(k) for k in keys if k.section == "algo-pg"]
    by_entries: dict[tuple, list[str]] = {}  # scenarios with the same keys and defaults share a section
    for name in sorted({k.section for k in keys} - {"groups", "train", "algo", "algo-dqn", "algo-pg"}):
        by_entries.setdefault(tuple(_key_entry(k) for k in keys if k.section == name), []).append(name)
    for entries, names in by_entries.items():
        lines += ["", f"Scenario keys with scenario={' | '.join(names)} (conf/scenario/<name>.yaml):", *entries]
    if extra:
        lines += ["", "Process keys (jax.distributed; not saved in the config):"]
        lines += [_entry(key, meaning) for key, meaning in extra.items()]
    return "\n".join(lines)
