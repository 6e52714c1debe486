"""Training configuration: Hydra-style `key=value` overrides composed from `conf/`, checked into a typed,
frozen `TrainConfig` before anything is built or compiled.

Two things here are shared by every CLI that loads a config (train, evaluate, ...):
* `RANGES`, the one table of valid ranges of every numeric key, checked by `from_dict` (`check_range` for
  a single value); a scenario's `scenario.env.*` ranges are declared in its module (`scenario_ranges`);
* `config_keys()` / `help_text()`, every key with its default and meaning, read from the comments of the
  yaml files in `conf/`, so `--help` cannot drift from the files.
"""

from __future__ import annotations

import dataclasses
import math
import pathlib
import re

from jaxmarl_pe.algos.learner import FAMILIES, algo_names, family_of
from jaxmarl_pe.envs import MAX_STEPS, SCENARIOS, VARIANTS, make
from jaxmarl_pe.envs.registry import scenario_arguments, scenario_spec

CONF_DIR = pathlib.Path(__file__).parent / "conf"
INT32_MAX = 2**31 - 1


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run (or `num_seeds` vmapped runs). See conf/train.yaml for each field's meaning."""

    scenario: str
    env: dict
    variant: str
    good: str
    adversary: str
    good_ensemble: int
    adversary_ensemble: int
    episodes: int
    num_envs: int
    num_seeds: int
    seed: int
    devices: int | str
    batch_size: int
    buffer_size: int
    update_every: int
    warmup: int
    log_every: int
    checkpoint_every: int
    save_buffer: bool
    checkpoint_async: bool
    run_dir: str | None
    resume: str | None
    tensorboard: bool
    progress: bool
    render: bool
    eval_episodes: int
    learner: object  # the config class of the teams' algorithm family (algos.learner.FAMILIES), e.g. MADDPGConfig

    # --- derived values (one place) -----------------------------------------------------------
    @property
    def batch_episodes(self) -> int:
        """Episodes of one on-policy batch (the on-policy families' `algo.batch_episodes`); 0 for replay learners."""
        return getattr(self.learner, "batch_episodes", 0)

    @property
    def iteration_episodes(self) -> int:
        """Episodes per training iteration (per seed): the multiple of num_envs (of batch_episodes for an
        on-policy learner) nearest to log_every that divides `episodes`, so every iteration has the same length
        (one compiled program) and holds whole on-policy batches."""
        unit = self.batch_episodes or self.num_envs
        per_unit = self.episodes // unit
        target = max(1, round(self.log_every / unit))
        best = min((d for d in range(1, per_unit + 1) if per_unit % d == 0), key=lambda d: (abs(d - target), d))
        return best * unit

    @property
    def iteration_steps(self) -> int:
        """Vectorized env steps in one iteration (each step adds num_envs transitions)."""
        return self.iteration_episodes // self.num_envs * MAX_STEPS

    @property
    def num_iterations(self) -> int:
        """Iterations of a whole run."""
        return self.episodes // self.iteration_episodes

    def to_dict(self) -> dict:
        """The config as a plain nested dict (what config.json holds)."""
        return dataclasses.asdict(self)


# --- ranges: one table for every numeric key ------------------------------------------------------
@dataclasses.dataclass(frozen=True)
class Range:
    """Valid values of one numeric key: `kind` int or float, finite, within [low, high] (`low_open` /
    `high_open` exclude an end; an infinite end is always excluded). Bools are not numbers here."""

    kind: type
    low: float
    high: float = math.inf
    low_open: bool = False
    high_open: bool = False

    def contains(self, value) -> bool:
        """Whether `value` has the kind and lies in the interval."""
        accepted = (int, float) if self.kind is float else int  # an int literal is a valid float
        if isinstance(value, bool) or not isinstance(value, accepted) or not math.isfinite(value):
            return False
        above = value > self.low if self.low_open else value >= self.low
        below = value < self.high if self.high_open else value <= self.high
        return above and below

    def __str__(self) -> str:
        def end(x):
            return "inf" if math.isinf(x) else (str(int(x)) if self.kind is int else f"{x:g}")

        left = "(" if self.low_open or math.isinf(self.low) else "["
        right = ")" if self.high_open or math.isinf(self.high) else "]"
        noun = "an integer" if self.kind is int else "a number"
        return f"{noun} in {left}{end(self.low)}, {end(self.high)}{right}"


def _count(low: int = 1, high: float = math.inf) -> Range:
    return Range(int, low, high)


def _positive() -> Range:
    return Range(float, 0.0, low_open=True)


# Keys as written on the command line. Scenario arguments share a range by name (scenario.env.N is the
# team size of simple_spread and of simple_adversary). Seeds and the transition counter are int32, so
# seed <= 2^31 - 1 and episodes * 25 transitions < 2^31.
RANGES: dict[str, Range] = {
    "episodes": _count(1, INT32_MAX // MAX_STEPS),
    "num_envs": _count(),
    "num_seeds": _count(),
    "seed": _count(0, INT32_MAX),
    "batch_size": _count(),
    "buffer_size": _count(),
    "update_every": _count(),
    "warmup": _count(),
    "log_every": _count(),
    "checkpoint_every": _count(),
    "good_ensemble": _count(),
    "adversary_ensemble": _count(),
    "algo.lr": _positive(),
    "algo.gamma": Range(float, 0.0, 1.0),
    "algo.tau": Range(float, 0.0, 1.0, low_open=True),
    "algo.grad_clip": _positive(),
    "algo.logit_reg": Range(float, 0.0),
    "algo.explore_std": Range(float, 0.0),
    "algo.reward_scale": _positive(),
    "algo.q_reg": Range(float, 0.0),
    "algo.gumbel_temp": _positive(),
    "algo.lr_end_frac": Range(float, 0.0, 1.0, low_open=True),
    "algo.num_critics": _count(1, 2),
    "algo.policy_delay": _count(),
    "algo.infer_entropy": Range(float, 0.0),
    "algo.infer_window": _count(),
    "algo.eps_start": Range(float, 0.0, 1.0),
    "algo.eps_end": Range(float, 0.0, 1.0),
    "algo.eps_decay": Range(float, 0.0, 1.0, low_open=True),
    "algo.batch_episodes": _count(),
    "algo.gae_lambda": Range(float, 0.0, 1.0),
    "algo.entropy_coef": Range(float, 0.0),
    "algo.epochs": _count(),
    "algo.kl_target": _positive(),
    "algo.kl_beta": Range(float, 1e-4, 1e4),
    "algo.clip_eps": _positive(),
    "algo.value_clip": Range(float, 0.0),
    "algo.minibatches": _count(),
    "scenario.hidden": _count(),  # every layer's width
}


def scenario_ranges(name: str) -> dict[str, Range]:
    """{"scenario.env.<argument>": Range} of scenario `name`'s numeric arguments, converted from what its module
    declares (`spec.ranges`, plain `envs.spec.ArgRange`s). ValueError for an unknown scenario."""
    return {
        f"scenario.env.{arg}": Range(r.kind, r.low, r.high, r.low_open, r.high_open)
        for arg, r in scenario_spec(name).ranges.items()
    }


# ... and the registered scenarios' arguments (`from_dict` checks a run's by its own scenario's table). A name two
# scenarios share has one range (tests/test_config.py): scenario.env.N is the team size of simple_spread and of
# simple_adversary.
RANGES.update({key: valid for name in SCENARIOS for key, valid in scenario_ranges(name).items()})


def check_range(key: str, value, valid: Range | None = None) -> None:
    """ValueError naming `key`, `value` and the valid range when `value` is outside `valid` (default
    `RANGES[key]`)."""
    valid = RANGES[key] if valid is None else valid
    if not valid.contains(value):
        raise ValueError(f"config {key}={value!r} must be {valid}")


def _cli_values(raw: dict, learner_raw: dict, env_ranges: dict) -> dict:
    """The numeric values of a raw config under their command-line keys (hidden: one entry per layer);
    env_ranges: its scenario's `scenario_ranges`."""
    values = {name: raw[name] for name in RANGES if name in raw}
    values.update({f"algo.{k}": v for k, v in learner_raw.items() if f"algo.{k}" in RANGES})
    values.update({f"scenario.env.{k}": v for k, v in raw["env"].items() if f"scenario.env.{k}" in env_ranges})
    return values


def _hidden(value) -> tuple:
    """scenario.hidden: an int (two layers of that width) or a non-empty list of widths -> tuple."""
    widths = (value, value) if isinstance(value, int) and not isinstance(value, bool) else value
    if not isinstance(widths, (list, tuple)) or not widths:
        raise ValueError(
            f"config scenario.hidden={value!r} must be a width or a non-empty list of widths, "
            f"each {RANGES['scenario.hidden']}"
        )
    for width in widths:
        if not RANGES["scenario.hidden"].contains(width):
            raise ValueError(f"config scenario.hidden={value!r}: every width must be {RANGES['scenario.hidden']}")
    return tuple(widths)


_BOOL = ("save_buffer", "checkpoint_async", "tensorboard", "progress", "render")


def _check_type(name, value, kind):
    accepted = (int, float) if kind is float else kind  # an int literal is a valid float
    if isinstance(value, bool) and kind is not bool or not isinstance(value, accepted):
        raise ValueError(f"config {name}={value!r} must be of type {kind.__name__}")


def _nearest_multiples(value: int, step: int) -> str:
    low, high = value // step * step, -(-value // step) * step
    return " or ".join(str(v) for v in dict.fromkeys(v for v in (low, high) if v >= step))


def _divisors_near(value: int, near: int) -> list[int]:
    """The divisors of `value` just below and above `near` (one when they coincide)."""
    divisors = [d for d in range(1, value + 1) if value % d == 0]
    below = max((d for d in divisors if d <= near), default=1)
    above = min((d for d in divisors if d >= near), default=value)
    return list(dict.fromkeys((below, above)))


def run_family(raw: dict, env) -> str:
    """The algorithm family of a run: the one that implements the algorithms of the teams `env` has (a scenario
    without adversaries ignores `adversary=`). ValueError for two families."""
    teams = [team for team in ("good", "adversary") if team in {g.team for g in env.groups}]
    return family_of(raw[team] for team in teams)


def from_dict(raw: dict) -> TrainConfig:
    """Validate a plain dict (as composed from conf/, or saved beside a run) into a TrainConfig.

    Every check runs on plain Python values before anything is built or compiled; errors are one-line
    ValueErrors naming the key, the value and what is valid.
    """
    raw = dict(raw)
    learner_raw = dict(raw.pop("learner"))
    for key in PATH_KEYS:  # directory names (a dict from code may hold anything)
        if raw.get(key) is not None and not isinstance(raw[key], str):
            raise ValueError(f"config {key}={raw[key]!r} must be a directory name (a string) or null")
    raw.setdefault("checkpoint_async", True)  # config.json of runs made before the key existed
    raw.setdefault("render", True)  # config.json of runs made before the end-of-run summary (also eval_episodes)
    raw.setdefault("eval_episodes", 1000)
    for name in _BOOL:
        _check_type(name, raw[name], bool)
    raw.setdefault("devices", "auto")  # config.json of runs made before the key existed
    raw.setdefault("good_ensemble", 1)
    raw.setdefault("adversary_ensemble", 1)
    devices = raw["devices"]
    if devices != "auto" and (isinstance(devices, bool) or not isinstance(devices, int) or devices < 1):
        raise ValueError(f"config devices={devices!r} must be 'auto' or an int >= 1")
    if raw["scenario"] not in SCENARIOS:
        raise ValueError(f"unknown scenario {raw['scenario']!r}; valid scenarios: {sorted(SCENARIOS)}")
    if raw["variant"] not in VARIANTS:
        raise ValueError(f"variant={raw['variant']!r} is not one of {list(VARIANTS)}")
    for team in ("good", "adversary"):
        if raw[team] not in algo_names():
            raise ValueError(f"{team}={raw[team]!r} is not one of {list(algo_names())}")
    if not isinstance(raw["env"], dict):
        raise ValueError(f"config scenario.env={raw['env']!r} must be a mapping of scenario arguments")
    valid_env = scenario_arguments(raw["scenario"])
    unknown = sorted(set(raw["env"]) - set(valid_env))
    if unknown:
        raise ValueError(f"unknown env argument(s) {unknown} for {raw['scenario']}; valid: {sorted(valid_env)}")
    # the teams a scenario has do not depend on its arguments (every team size is >= 1): its defaults tell them
    family = run_family(raw, make(raw["scenario"], variant=raw["variant"]))
    learner_cls = FAMILIES[family].config  # algo= fills this family's config
    fields = {f.name: f for f in dataclasses.fields(learner_cls)}
    unknown = sorted(set(learner_raw) - set(fields))
    if unknown:
        raise ValueError(f"unknown algo key(s) {unknown}; valid: {sorted(fields)}")
    env_ranges = scenario_ranges(raw["scenario"])
    ranges = RANGES | env_ranges  # the scenario's own argument ranges
    for key, value in _cli_values(raw, learner_raw, env_ranges).items():
        check_range(key, value, ranges[key])
    if max(raw["good_ensemble"], raw["adversary_ensemble"]) > 1 and family != "maddpg":
        raise ValueError(
            f"policy ensembles (Sec. 4.3) are MADDPG's: {family} teams take good_ensemble=1 and adversary_ensemble=1"
        )
    learner_raw["hidden"] = _hidden(learner_raw.get("hidden"))
    if raw["seed"] + raw["num_seeds"] - 1 > INT32_MAX:
        raise ValueError(
            f"config seed={raw['seed']} + num_seeds={raw['num_seeds']} - 1 exceeds {INT32_MAX} (seeds are int32)"
        )
    # on-policy families collect whole batches of episodes
    batch = learner_raw.get("batch_episodes", fields["batch_episodes"].default) if "batch_episodes" in fields else 0
    if batch and batch % raw["num_envs"]:
        raise ValueError(
            f"num_envs={raw['num_envs']} must divide algo.batch_episodes={batch} (each env plays whole "
            f"episodes of every on-policy batch): for example num_envs="
            f"{' or '.join(str(d) for d in _divisors_near(batch, raw['num_envs']))}"
        )
    if batch and raw["episodes"] % batch:
        raise ValueError(
            f"episodes={raw['episodes']} must be a multiple of algo.batch_episodes={batch} (every "
            "on-policy batch is whole): for example "
            f"episodes={_nearest_multiples(raw['episodes'], batch)}"
        )
    if raw["episodes"] % raw["num_envs"]:
        raise ValueError(
            f"episodes={raw['episodes']} must be a multiple of num_envs={raw['num_envs']} "
            f"(every env runs the same number of 25-step episodes): for example "
            f"episodes={_nearest_multiples(raw['episodes'], raw['num_envs'])}"
        )
    if not batch and raw["num_envs"] > raw["buffer_size"]:
        raise ValueError(f"num_envs={raw['num_envs']} exceeds buffer_size={raw['buffer_size']}")
    env = make(raw["scenario"], variant=raw["variant"], **raw["env"])  # the scenario's own checks (no tracing)
    for team in ("good", "adversary"):
        if raw[f"{team}_ensemble"] > 1 and team not in {g.team for g in env.groups}:
            raise ValueError(
                f"{team}_ensemble={raw[f'{team}_ensemble']} but {raw['scenario']} has no {team} team; valid: 1"
            )
    for name, field in fields.items():  # by the config class's annotations (strings, postponed evaluation)
        if name in learner_raw and field.type == "float":
            learner_raw[name] = float(learner_raw[name])  # a number: range-checked above
        elif name in learner_raw and field.type == "bool":
            _check_type(f"algo.{name}", learner_raw[name], bool)
    try:
        learner = learner_cls(**learner_raw)
    except ValueError as err:
        raise ValueError(f"algo.{err}") from None
    if max(raw["good_ensemble"], raw["adversary_ensemble"]) > 1:  # one replay per sub-policy (algos.replay.streams)
        if getattr(learner, "infer_policies", False):
            raise ValueError(
                "algo.infer_policies=true is not supported with policy ensembles (good_ensemble / "
                "adversary_ensemble > 1); valid: infer_policies=false"
            )
        if getattr(learner, "reward_norm", "none") == "buffer":
            raise ValueError(
                "algo.reward_norm='buffer' is not supported with policy ensembles (one replay per "
                "sub-policy); valid: none | batch"
            )
    return TrainConfig(**raw, learner=learner)


def _one_line(err) -> str:
    """A Hydra/OmegaConf error as one line: its first line, plus the options it lists."""
    lines = [line.strip() for line in str(err).splitlines() if line.strip()]
    if "Available options" in str(err):
        start = next(i for i, line in enumerate(lines) if line.startswith("Available options"))
        options = [line for line in lines[start + 1 :] if not line.startswith(("Config search path", "provider="))]
        options = options[: next((i for i, o in enumerate(options) if ":" in o), len(options))]
        return f"{lines[0]}; valid: {' | '.join(options)}"
    return f"{lines[0].rstrip('.')}; {lines[1]}" if len(lines) > 1 and lines[1].startswith("To append") else lines[0]


def _default_family_preset(overrides: list[str]) -> str | None:
    """Without an `algo=` override, the preset conf/algo/<family>.yaml of the one non-MADDPG family that the
    `good=` / `adversary=` overrides name (e.g. good=dqn -> "dqn"); None otherwise. Mixed families and unknown
    names are left for `from_dict` to report."""
    pairs = [o.lstrip("+~").split("=", 1) for o in overrides if "=" in o]
    if any(k == "algo" for k, _ in pairs):
        return None
    families = set()
    for key, value in pairs:
        if key in ("good", "adversary"):
            try:
                families.add(family_of([value]))
            except ValueError:
                return None
    families.discard("maddpg")
    family = families.pop() if len(families) == 1 else None
    return family if family and (CONF_DIR / "algo" / f"{family}.yaml").exists() else None


PATH_KEYS = ("run_dir", "resume")  # directory names, taken as written (module docstring)


def split_paths(argv: list[str]) -> tuple[list[str], dict[str, str | None]]:
    """Separate the directory keys (PATH_KEYS) from the other overrides: (overrides, {key: name}).

    A name is the text after `=` exactly as written (`run_dir=123` is the directory "123"; the last of repeated
    keys wins); `null` gives None (no directory, the default). ValueError for an empty name.
    """
    rest, paths = [], {}
    for arg in argv:
        key, _, value = arg.partition("=")
        if key not in PATH_KEYS:
            rest.append(arg)
        elif not value:
            raise ValueError(f"{key}= needs a directory name; valid: {key}=<dir> (any name, e.g. {key}=runs/mine)")
        else:
            paths[key] = None if value == "null" else value
    return rest, paths


def compose(overrides: list[str]) -> TrainConfig:
    """Compose conf/train.yaml with Hydra `key=value` overrides and validate. Errors are one-line ValueErrors.

    Without `algo=`, a run of another family than MADDPG's (e.g. good=dqn) starts from that family's preset.
    `run_dir=` and `resume=` are directory names exactly as written (`split_paths`), never numbers or booleans."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    overrides, paths = split_paths(list(overrides))
    preset = _default_family_preset(list(overrides))
    if preset is not None:
        overrides = [f"algo={preset}"] + list(overrides)
    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = hydra_compose("train", overrides=list(overrides))
    except (HydraException, OmegaConfBaseException) as err:
        raise ValueError(f"bad override: {_one_line(err)}") from None
    raw = OmegaConf.to_container(cfg, resolve=True)
    scen, algo = raw.pop("scenario"), raw.pop("algo")
    raw["scenario"] = scen["name"]
    raw["env"] = scen.get("env") or {}
    raw["learner"] = dict(algo, hidden=scen["hidden"])
    raw.update(paths)
    return from_dict(raw)


# --- every key with its default and meaning, from the comments of conf/ ---------------------------
_LINE = re.compile(r"^(?P<indent>\s*)(?P<item>-\s+)?(?P<key>[A-Za-z_]\w*)\s*:(?P<value>[^#]*?)\s*(?:#\s*(?P<doc>.*))?$")


def yaml_comments(path: pathlib.Path) -> dict[str, str]:
    """{dotted key: comment} of one conf file, from lines `key: value  # comment`.

    Nested mappings give dotted keys (`env.N`); an entry of the defaults list, `- scenario: name  # comment`,
    gives the group's key (`scenario`). Keys without a comment map to "". Whole-line comments are skipped.
    """
    out, stack = {}, []  # stack: (indent, key) of the open mappings
    for line in path.read_text().splitlines():
        match = _LINE.match(line)
        if not match:
            continue
        indent = len(match["indent"])
        while stack and stack[-1][0] >= indent:
            stack.pop()
        if match["item"]:
            out[match["key"]] = (match["doc"] or "").strip()
            continue
        dotted = ".".join([k for _, k in stack] + [match["key"]])
        if dotted != "defaults":
            out[dotted] = (match["doc"] or "").strip()
        if not match["value"].strip():
            stack.append((indent, match["key"]))
    return out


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
    """One command-line key: `key` as written (`algo.lr`), its `default` as text, its `meaning` from the
    conf file's comment, and the `section` it is listed under."""

    key: str
    default: str
    meaning: str
    section: str


def _text(value) -> str:
    if value is None:
        return "null"
    if isinstance(value, bool):
        return str(value).lower()
    return str(value).replace(" ", "")


# (preset, help section): the learner keys of algo/maddpg.yaml, then the keys only DQN's and the on-policy
# baselines' presets have (listed with the default of that preset)
OTHER_FAMILY_KEYS = (("maddpg", "algo"), ("dqn", "algo-dqn"), ("actor_critic", "algo-pg"), ("ippo", "algo-pg"))


def config_keys() -> list[KeyDoc]:
    """Every key of conf/: the groups, train.yaml's keys, the learner keys of algo/maddpg.yaml (the presets
    set a subset), those only the other families have (`OTHER_FAMILY_KEYS`) and each scenario file's keys
    (`scenario.hidden`, `scenario.env.<argument>`)."""
    train_file = CONF_DIR / "train.yaml"
    docs = yaml_comments(train_file)
    keys = []
    for group in ("scenario", "algo"):
        options = sorted(p.stem for p in (CONF_DIR / group).glob("*.yaml"))
        default = next(d[group] for d in _yaml(train_file)["defaults"] if isinstance(d, dict) and group in d)
        keys.append(KeyDoc(group, default, f"{docs.get(group, '')}: {' | '.join(options)}".lstrip(": "), "groups"))
    for key, value in _yaml(train_file).items():
        if key != "defaults":
            keys.append(KeyDoc(key, _text(value), docs.get(key, ""), "train"))
    seen = set()
    for preset, section in OTHER_FAMILY_KEYS:  # MADDPG's keys, then those only the other families' presets have
        algo_docs = yaml_comments(CONF_DIR / "algo" / f"{preset}.yaml")
        for key, value in _yaml(CONF_DIR / "algo" / f"{preset}.yaml").items():
            if key != "defaults" and key not in seen:
                seen.add(key)
                keys.append(KeyDoc(f"algo.{key}", _text(value), algo_docs.get(key, ""), section))
    for path in sorted((CONF_DIR / "scenario").glob("*.yaml")):
        scen_docs = yaml_comments(path)
        for key, value in _flatten(_yaml(path)).items():
            if key != "name" and not (key == "env" and value == {}):
                keys.append(KeyDoc(f"scenario.{key}", _text(value), scen_docs.get(key, ""), path.stem))
    return keys


def _entry(key: str, meaning: str) -> str:
    return f"  {key:<36} {meaning}" if len(key) < 37 else f"  {key}\n  {'':<36} {meaning}"


def _key_entry(doc: KeyDoc) -> str:
    return _entry(f"{doc.key}={doc.default}", doc.meaning + (f" [{RANGES[doc.key]}]" if doc.key in RANGES else ""))


def help_text(extra: dict[str, str] | None = None) -> str:
    """The usage text of `python -m jaxmarl_pe.train`: every key of conf/ with its default, meaning and valid
    range. extra: {key: meaning} of keys that are not part of the config (e.g. jax.distributed's)."""
    keys = config_keys()
    lines = [
        "usage: python -m jaxmarl_pe.train [--help] [--check] [key=value ...]",
        "",
        "Trains MADDPG/DDPG, or another learner (good=dqn | reinforce | actor_critic | trpo | ippo | mappo, with",
        "its preset conf/algo/<name>.yaml); key=value pairs are Hydra overrides of src/jaxmarl_pe/conf/. --check",
        "validates the overrides and the run directory, prints the resolved config and exits (nothing is compiled",
        "or written). Exit status: 0 done, 2 bad config or run directory, 3 training diverged, 4 stopped by",
        "SIGTERM or SIGINT at a checkpoint (resume=<dir> continues), 5 a checkpoint could not be written.",
        "",
        "Groups (a file of conf/<group>/):",
    ]
    lines += [_key_entry(k) for k in keys if k.section == "groups"]
    lines += [_entry(f"  algo={p.stem}", _header(p)) for p in sorted((CONF_DIR / "algo").glob("*.yaml"))]
    lines += ["", "Run keys (conf/train.yaml):"]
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
