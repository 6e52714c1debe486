"""`python -m jaxmarl_pe.train --help`: every key with its default, meaning and valid values.

A key's meaning and valid values come from its typed field (`jaxmarl_pe.fields`): the run keys from
`config.TrainConfig`, the learner keys from each family's config class, `scenario.hidden` from their `hidden`
field; its default is the composed conf file's value (`conf/train.yaml`, `conf/algo/<preset>.yaml`; the presets
set their own). The scenario arguments `scenario.env.*` are each scenario's `__init__` arguments, not fields:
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
from jaxmarl_pe.config import CONF_DIR, RANGES, TrainConfig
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
    help), what is `valid` ("" when anything of its type is) and the `section` it is listed under."""

    key: str
    default: str
    meaning: str
    section: str
    valid: str = ""


def _text(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value).replace(" ", "")


# (preset, help section): the learner keys of algo/maddpg.yaml, then the keys only DQN's and the on-policy
# baselines' presets have (listed with the default of that preset; the fields of its family's config class)
OTHER_FAMILY_KEYS = (("maddpg", "algo"), ("dqn", "algo-dqn"), ("actor_critic", "algo-pg"), ("ippo", "algo-pg"))


def _field_doc(cls, name: str, key: str, default, section: str) -> KeyDoc:
    f = next(f for f in dataclasses.fields(cls) if f.name == name)
    return KeyDoc(key, _text(default), f.metadata.get("help", ""), section, fields.valid_text(f))


def config_keys() -> list[KeyDoc]:
    """Every key of conf/: the groups, the run keys (TrainConfig's fields, with train.yaml's defaults), the
    learner keys of algo/maddpg.yaml (the presets set a subset), those only the other families have
    (`OTHER_FAMILY_KEYS`) and each scenario file's keys (`scenario.hidden`, `scenario.env.<argument>`, whose
    meaning is its scenario's `spec.help(argument)`)."""
    train = _yaml(CONF_DIR / "train.yaml")
    keys = []
    for group, name in (("scenario", "scenario"), ("algo", "learner")):
        options = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        default = next(d[group] for d in train["defaults"] if isinstance(d, dict) and group in d)
        doc = _field_doc(TrainConfig, name, group, default, "groups")
        keys.append(dataclasses.replace(doc, valid=" | ".join(options)))
    keys += [_field_doc(TrainConfig, key, key, value, "train") for key, value in train.items() if key != "defaults"]
    seen = set()
    for preset, section in OTHER_FAMILY_KEYS:  # MADDPG's keys, then those only the other families' presets have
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
    return _entry(f"{doc.key}={doc.default}", doc.meaning + (f" [{doc.valid}]" if doc.valid else ""))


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
    lines += ["", "Learner keys (conf/algo/maddpg.yaml, the default algo=maddpg; the presets change some):"]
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
