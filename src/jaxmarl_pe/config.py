"""Training configuration: Hydra-style `key=value` overrides composed from `conf/`, checked into a typed,
frozen `TrainConfig` before anything is built or compiled."""
from __future__ import annotations

import dataclasses
import pathlib

from jaxmarl_pe.algos.maddpg import ALGOS, MADDPGConfig
from jaxmarl_pe.envs import MAX_STEPS, SCENARIOS, VARIANTS, make
from jaxmarl_pe.envs.registry import scenario_arguments

CONF_DIR = pathlib.Path(__file__).parent / "conf"


@dataclasses.dataclass(frozen=True)
class TrainConfig:
    """One training run (or `num_seeds` vmapped runs). See conf/train.yaml for each field's meaning."""

    scenario: str
    env: dict
    variant: str
    good: str
    adversary: str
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
    run_dir: str | None
    resume: str | None
    tensorboard: bool
    progress: bool
    learner: MADDPGConfig

    # --- derived values (one place) -----------------------------------------------------------
    @property
    def iteration_episodes(self) -> int:
        """Episodes per training iteration (per seed): the multiple of num_envs nearest to log_every that
        divides `episodes`, so every iteration has the same length (one compiled program)."""
        per_env = self.episodes // self.num_envs
        target = max(1, round(self.log_every / self.num_envs))
        best = min((d for d in range(1, per_env + 1) if per_env % d == 0), key=lambda d: (abs(d - target), d))
        return best * self.num_envs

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


_INT = ("episodes", "num_envs", "num_seeds", "seed", "batch_size", "buffer_size", "update_every", "warmup",
        "log_every", "checkpoint_every")
_BOOL = ("save_buffer", "tensorboard", "progress")


def _check_type(name, value, kind):
    accepted = (int, float) if kind is float else kind  # an int literal is a valid float
    if isinstance(value, bool) and kind is not bool or not isinstance(value, accepted):
        raise ValueError(f"config {name}={value!r} must be of type {kind.__name__}")


def from_dict(raw: dict) -> TrainConfig:
    """Validate a plain dict (as composed from conf/, or saved beside a run) into a TrainConfig."""
    raw = dict(raw)
    learner_raw = dict(raw.pop("learner"))
    for name in _INT:
        _check_type(name, raw[name], int)
    for name in _BOOL:
        _check_type(name, raw[name], bool)
    raw.setdefault("devices", "auto")  # config.json of runs made before the key existed
    devices = raw["devices"]
    if devices != "auto" and (isinstance(devices, bool) or not isinstance(devices, int) or devices < 1):
        raise ValueError(f"config devices={devices!r} must be 'auto' or an int >= 1")
    if raw["scenario"] not in SCENARIOS:
        raise ValueError(f"unknown scenario {raw['scenario']!r}; valid scenarios: {sorted(SCENARIOS)}")
    if raw["variant"] not in VARIANTS:
        raise ValueError(f"variant={raw['variant']!r} is not one of {list(VARIANTS)}")
    for team in ("good", "adversary"):
        if raw[team] not in ALGOS:
            raise ValueError(f"{team}={raw[team]!r} is not one of {list(ALGOS)}")
    valid_env = scenario_arguments(raw["scenario"])
    unknown = sorted(set(raw["env"]) - set(valid_env))
    if unknown:
        raise ValueError(f"unknown env argument(s) {unknown} for {raw['scenario']}; valid: {sorted(valid_env)}")
    make(raw["scenario"], variant=raw["variant"], **raw["env"])  # bad values raise here, before anything is written
    for name in ("episodes", "num_envs", "num_seeds", "batch_size", "buffer_size", "update_every", "log_every",
                 "checkpoint_every"):
        if raw[name] < 1:
            raise ValueError(f"config {name}={raw[name]} must be >= 1")
    if raw["warmup"] < 1:
        raise ValueError(f"config warmup={raw['warmup']} must be >= 1 (the buffer must hold data before sampling)")
    if raw["episodes"] % raw["num_envs"]:
        raise ValueError(f"episodes={raw['episodes']} must be a multiple of num_envs={raw['num_envs']} "
                         "(every env runs the same number of 25-step episodes)")
    if raw["num_envs"] > raw["buffer_size"]:
        raise ValueError(f"num_envs={raw['num_envs']} exceeds buffer_size={raw['buffer_size']}")
    hidden = learner_raw.get("hidden")
    if isinstance(hidden, int):
        learner_raw["hidden"] = (hidden, hidden)
    learner_raw["hidden"] = tuple(learner_raw["hidden"])
    fields = {f.name: f for f in dataclasses.fields(MADDPGConfig)}
    unknown = sorted(set(learner_raw) - set(fields))
    if unknown:
        raise ValueError(f"unknown algo key(s) {unknown}; valid: {sorted(fields)}")
    for name in ("lr", "gamma", "tau", "grad_clip", "logit_reg", "explore_std", "reward_scale", "q_reg",
                 "gumbel_temp", "lr_end_frac"):
        if name in learner_raw:
            _check_type(f"algo.{name}", learner_raw[name], float)
            learner_raw[name] = float(learner_raw[name])
    for name in ("num_critics", "policy_delay"):
        if name in learner_raw:
            _check_type(f"algo.{name}", learner_raw[name], int)
    if "hard_gumbel" in learner_raw:
        _check_type("algo.hard_gumbel", learner_raw["hard_gumbel"], bool)
    try:
        learner = MADDPGConfig(**learner_raw)
    except ValueError as err:
        raise ValueError(f"algo.{err}") from None
    return TrainConfig(**raw, learner=learner)


def compose(overrides: list[str]) -> TrainConfig:
    """Compose conf/train.yaml with Hydra `key=value` overrides and validate. Errors are ValueErrors."""
    from hydra import compose as hydra_compose
    from hydra import initialize_config_dir
    from hydra.errors import HydraException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
            cfg = hydra_compose("train", overrides=list(overrides))
    except (HydraException, OmegaConfBaseException) as err:
        raise ValueError(f"bad override: {err}") from None
    raw = OmegaConf.to_container(cfg, resolve=True)
    scen, algo = raw.pop("scenario"), raw.pop("algo")
    raw["scenario"] = scen["name"]
    raw["env"] = dict(scen.get("env") or {})
    raw["learner"] = dict(algo, hidden=scen["hidden"])
    return from_dict(raw)
