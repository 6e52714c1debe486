"""Training configuration: Hydra-style `key=value` overrides composed from `conf/`, checked into a typed,
frozen `TrainConfig` before anything is built or compiled.

Each key is a typed field (`jaxmarl_pe.fields.field`) that states its meaning and valid values once: the run keys
here, the learner keys (`algo.*`) on each family's config class, every width of `scenario.hidden` on their
`hidden` field; `from_dict` checks them all and `--help` (`jaxmarl_pe.usage`) prints them. A scenario's
`scenario.env.*` ranges are declared in its module (`scenario_ranges`). `RANGES` gathers every numeric key's
range under its command-line name (`check_range` checks a single value). The conf files hold the defaults.
"""

from __future__ import annotations

import dataclasses
import pathlib

from jaxmarl_pe import fields
from jaxmarl_pe.algos.learner import FAMILIES, algo_names, family_of
from jaxmarl_pe.algos.maddpg_config import TEAM_SWITCHES
from jaxmarl_pe.envs import MAX_STEPS, SCENARIOS, VARIANTS, make
from jaxmarl_pe.envs.registry import scenario_arguments, scenario_spec
from jaxmarl_pe.fields import Range, count, field

CONF_DIR = pathlib.Path(__file__).parent / "conf"
INT32_MAX = 2**31 - 1
_REPLAY = " (replay learners; on-policy ones ignore it)"
TEAMS = ("good", "adversary")
_TEAM_WIDTHS = tuple(f"{team}_critic_hidden" for team in TEAMS)  # MADDPG's per-team critic widths, as hidden


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run (or `num_seeds` vmapped runs); each field's help is its meaning in `--help`. Seeds and
    the transition counter are int32, so seed <= 2^31 - 1 and episodes * 25 transitions < 2^31."""

    scenario: str = field(
        help="the scenario and its paper defaults (team sizes, MLP width)", choices=lambda: sorted(SCENARIOS)
    )
    env: dict = field(help="the scenario's arguments (scenario.env.<argument>)")
    variant: str = field(help="paper (openai MPE 83ba4d1) | mpe2 (mpe2 1.1.1)", choices=VARIANTS)
    good: str = field(help="algorithm of the good team", choices=algo_names)
    adversary: str = field(
        help="algorithm of the adversary team, the same choices (one family per run: maddpg with ddpg, or one other)",
        choices=algo_names,
    )
    good_ensemble: int = field(
        help="sub-policies per good agent (paper Sec. 4.3; one drawn per episode, shared by the team); 1: a single "
        "policy",
        range=count(),
    )
    adversary_ensemble: int = field(
        help="sub-policies per adversary (Sec. 4.3: K=3 keep-away and navigation, K=2 predator-prey)", range=count()
    )
    episodes: int = field(
        help="training episodes of 25 steps, over all envs of one seed", range=count(1, INT32_MAX // MAX_STEPS)
    )
    num_envs: int = field(help="parallel environments per seed", range=count())
    num_seeds: int = field(help="independent runs vmapped in one program", range=count())
    seed: int = field(help="seed of the first run; run k uses seed + k", range=count(0, INT32_MAX))
    devices: int | str = field(
        help="devices the seed axis is split over: auto (the most that divide num_seeds) | a count",
        range=count(),
        choices=("auto",),
    )
    batch_size: int = field(help="minibatch transitions per agent update" + _REPLAY, range=count())
    buffer_size: int = field(help="replay capacity in transitions" + _REPLAY, range=count())
    update_every: int = field(help="transitions between update rounds (openai: t % 100 == 0)" + _REPLAY, range=count())
    warmup: int = field(
        help="transitions before the first update (openai: batch_size * max_episode_len)" + _REPLAY, range=count()
    )
    log_every: int = field(
        help="episodes per training iteration (one jitted lax.scan), rounded to num_envs", range=count()
    )
    checkpoint_every: int = field(
        help="episodes between checkpoints (rounded up to whole iterations; the end is always saved)", range=count()
    )
    save_buffer: bool = field(
        help="include the replay buffer in checkpoints (exact resume); false: a resume refills it to warmup "
        "before updating"
    )
    checkpoint_async: bool = field(
        help="write checkpoints in the background from a copy of the state (peak memory 2x the state); false: "
        "training waits for the write, no copy"
    )
    run_dir: str | None = field(
        help="default: runs/<scenario>-<variant>-<good>-<adversary>-s<seed>x<num_seeds>-<time>; one holding a run "
        "is refused"
    )
    resume: str | None = field(
        help="a run directory to continue from its last checkpoint (the only way to continue a run)"
    )
    tensorboard: bool = field(help="also write TensorBoard event files under <run_dir>/tb/")
    progress: bool = field(help="a progress bar on stderr")
    render: bool = field(
        help="at the end, a GIF of two episodes of the first seed (<run_dir>/episodes_seed<s>.gif); false: none"
    )
    eval_episodes: int = field(
        help="at the end, evaluate the final policies over this many episodes per seed (eval_stochastic.json); 0: none",
        range=count(0),
    )
    learner: object = field(
        help="the learner's preset, the config of the teams' algorithm family (algos.learner.FAMILIES)"
    )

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


# --- ranges: every numeric key's, from the fields that declare them ---------------------------------
# The learner keys of every family (a name two families share has one range: tests/test_config.py), and
# scenario.hidden, each layer's width (the `hidden` field).
_LEARNER_RANGES = {
    key: valid for family in FAMILIES.values() for key, valid in fields.ranges(family.config, "algo.").items()
}
RANGES: dict[str, Range] = fields.ranges(TrainConfig) | {
    "scenario.hidden" if key == "algo.hidden" else key: valid for key, valid in _LEARNER_RANGES.items()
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


def _hidden(value, key: str = "scenario.hidden", depth: int = 2) -> tuple:
    """scenario.hidden: an int (two layers of that width) or a non-empty list of widths -> tuple. A team's critic
    widths (`key` algo.good_critic_hidden / algo.adversary_critic_hidden, not null) the same, an int giving `depth`
    layers (the actors')."""
    widths = (value,) * depth if isinstance(value, int) and not isinstance(value, bool) else value
    if not isinstance(widths, (list, tuple)) or not widths:
        null = "" if key == "scenario.hidden" else "null, "
        raise ValueError(
            f"config {key}={value!r} must be {null}a width or a non-empty list of widths, each {RANGES[key]}"
        )
    for width in widths:
        if not RANGES[key].contains(width):
            raise ValueError(f"config {key}={value!r}: every width must be {RANGES[key]}")
    return tuple(widths)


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
    teams = [team for team in TEAMS if team in {g.team for g in env.groups}]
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
    raw.setdefault("devices", "auto")  # config.json of runs made before the key existed
    raw.setdefault("good_ensemble", 1)
    raw.setdefault("adversary_ensemble", 1)
    fields.check(TrainConfig, raw, "config ")  # every run key's type, choices and range
    if not isinstance(raw["env"], dict):
        raise ValueError(f"config scenario.env={raw['env']!r} must be a mapping of scenario arguments")
    valid_env = scenario_arguments(raw["scenario"])
    unknown = sorted(set(raw["env"]) - set(valid_env))
    if unknown:
        raise ValueError(f"unknown env argument(s) {unknown} for {raw['scenario']}; valid: {sorted(valid_env)}")
    # the teams a scenario has do not depend on its arguments (every team size is >= 1): its defaults tell them
    default_env = make(raw["scenario"], variant=raw["variant"])
    family = run_family(raw, default_env)
    learner_cls = FAMILIES[family].config  # algo= fills this family's config
    fields_of = {f.name: f for f in dataclasses.fields(learner_cls)}
    unknown = sorted(set(learner_raw) - set(fields_of))
    if unknown:
        raise ValueError(f"unknown algo key(s) {unknown}; valid: {sorted(fields_of)}")
    written = dict(learner_raw)
    widths = ("hidden",) + _TEAM_WIDTHS  # checked as they are converted (an int: that width at the actors' depth)
    fields.check(learner_cls, {k: v for k, v in learner_raw.items() if k not in widths}, "config algo.")
    learner_raw["hidden"] = _hidden(learner_raw.get("hidden"))
    for key in _TEAM_WIDTHS:
        if learner_raw.get(key) is not None:
            learner_raw[key] = _hidden(learner_raw[key], f"algo.{key}", len(learner_raw["hidden"]))
    for team in TEAMS:  # a team switch (MADDPG's good_lr, adversary_tau, ...) for a team the scenario lacks
        for key in (f"{team}_{name}" for name in TEAM_SWITCHES):
            if written.get(key) is not None and team not in {g.team for g in default_env.groups}:
                raise ValueError(f"algo.{key}={written[key]!r} but {raw['scenario']} has no {team} team; valid: null")
    for key, valid in scenario_ranges(raw["scenario"]).items():  # the scenario's own argument ranges
        if key.removeprefix("scenario.env.") in raw["env"]:
            check_range(key, raw["env"][key.removeprefix("scenario.env.")], valid)
    if max(raw["good_ensemble"], raw["adversary_ensemble"]) > 1 and family != "maddpg":
        raise ValueError(
            f"policy ensembles (Sec. 4.3) are MADDPG's: {family} teams take good_ensemble=1 and adversary_ensemble=1"
        )
    if raw["seed"] + raw["num_seeds"] - 1 > INT32_MAX:
        raise ValueError(
            f"config seed={raw['seed']} + num_seeds={raw['num_seeds']} - 1 exceeds {INT32_MAX} (seeds are int32)"
        )
    # on-policy families collect whole batches of episodes
    batch = (
        learner_raw.get("batch_episodes", fields_of["batch_episodes"].default) if "batch_episodes" in fields_of else 0
    )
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
    for team in TEAMS:
        if raw[f"{team}_ensemble"] > 1 and team not in {g.team for g in env.groups}:
            raise ValueError(
                f"{team}_ensemble={raw[f'{team}_ensemble']} but {raw['scenario']} has no {team} team; valid: 1"
            )
    for name, f in fields_of.items():  # by the config class's annotations (strings, postponed evaluation)
        if name in learner_raw and f.type in ("float", "float | None") and learner_raw[name] is not None:
            learner_raw[name] = float(learner_raw[name])  # a number: range-checked above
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


def _default_family_preset(pairs: list[tuple[str, str]]) -> str | None:
    """Without an `algo=` override, the preset conf/algo/<family>.yaml of the one non-MADDPG family that the
    `good=` / `adversary=` overrides name (e.g. good=dqn -> "dqn"); None otherwise. pairs: the (key, value) of
    the overrides' `algo=`, `good=` and `adversary=` words. Mixed families and unknown names are left for
    `from_dict` to report."""
    if any(k == "algo" for k, _ in pairs):
        return None
    families = set()
    for _, value in pairs:
        try:
            families.add(family_of([value]))
        except ValueError:
            return None
    families.discard("maddpg")
    family = families.pop() if len(families) == 1 else None
    return family if family and (CONF_DIR / "algo" / f"{family}.yaml").exists() else None


PATH_KEYS = ("run_dir", "resume")  # directory names, taken as written (`cli.split_paths`)


def compose(overrides: list[str]) -> TrainConfig:
    """Compose conf/train.yaml with Hydra `key=value` overrides and validate. Errors are one-line ValueErrors.

    Without `algo=`, a MADDPG / DDPG run takes conf/train.yaml's default preset (`tuned_matd3_bound`; openai's
    released recipe is `algo=maddpg`), and a run of another family (e.g. good=dqn) starts from that family's preset.
    `run_dir=` and `resume=` are directory names exactly as written (`cli.split_paths`), never numbers or
    booleans."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    from jaxmarl_pe.cli import parse_pairs, split_paths  # the command line's word parsing (cli imports this module)

    overrides, paths = split_paths(list(overrides))
    preset = _default_family_preset(parse_pairs([o.lstrip("+~") for o in overrides], ("algo", "good", "adversary"))[0])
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
