"""Table 6 and Fig. 3 (right): policy ensembles (Sec. 4.3) against single policies, in both roles, on keep-away,
physical deception and predator-prey.

    python -m experiments.ensembles all [--only ka pd pp]   # train + cross-play evaluate (resumes), then report
    python -m experiments.ensembles all --only pp2017 --kinds E   # beside one with --kinds S: a core each
    python -m experiments.ensembles report                  # tables + figure from the settings recorded

Per setting, two runs of MADDPG against MADDPG, the faithful configuration, training seeds 0..SEEDS-1 vmapped:
* `S`: single policies (the paper protocol);
* `E`: `good_ensemble=K adversary_ensemble=K`, K = 3 (keep-away, deception) or 2 (predator-prey), as the paper.
  Each sub-policy's replay D^(k) holds buffer_size = ceil(1e6 / K) transitions, so a team's replay memory equals
  the single policy's, and each sub-policy keeps the same share of its own transitions as a single policy keeps
  of its (the paper gives no capacity; with 1e6 per sub-policy the memory would grow K times).
Then every pairing is played over 1000 episodes per seed (evaluation seed 12345, stochastic actions), the good team
of one run against the adversaries of the other (`jaxmarl_pe.evaluate.cross_play`, seed k against seed k): S v S,
S v E, E v S, E v E. Each team's ensemble draws one sub-policy per episode, shared by the team, as in training.

Settings (the paper's Table 6 / "Table 7"):
* ka: keep-away, simple_push N = M = 1; metric: frames per episode the adversary is within 0.1 of the goal.
* pd: physical deception, simple_adversary N = 2; metric: frames per episode the adversary is within 0.23 (its
  and the landmark's radii) of the goal. The paper names neither radius.
* pp: predator-prey with N = 4 agents and L = 1 landmark, simple_tag with 3 predators, 1 prey, 1 obstacle; metric:
  predator-prey touches per episode, summed over predators (and the same per step, /25: the paper's 0.1-0.2 is
  closer to a per-step count). Naming: the paper's Table 6 is "evaluations of the adversary agent" and, as in its
  Table 3, predator-prey's adversary is the prey, i.e. MPE's good agent. So in pp the paper's Adv. is our good
  team and its AG. our predators.
* pp2017: the same task in the environment the authors ran, MPE e4d8133's unreleased `ensemble_tag` (our
  scenario of that name: 4 predators, 1 prey twice as agile, 1 obstacle, dense distance rewards; its adversary
  team is the prey, so the paper's Adv. is our adversary team); metric: frames per episode some predator is
  within 0.135 of the prey, the 2017 file's own `measure_success` count (experiments/prerelease_mpe.md).
  The same file's radii for ka and pd are 0.05 and 0.1: the cross-play JSONs hold `adversary_goal_frames@0.05`
  (ka) and `@0.1` (pd) beside the headline radii.
The paper's claims checked: ensembles are stronger in both roles. For the adversary: E.Adv does better than S.Adv
against either agent; for the agent: E.AG does better than S.AG against either adversary. Each comparison is the
mean over seeds of the paired per-seed difference, with a 95% bootstrap interval (seeds resampled): reproduced when
the interval excludes 0 on the paper's side, "same sign" when only the mean agrees.
Output (experiments/ensembles_report.py): experiments/results/ensembles.{json,md,png} at the default budget
(60,000 episodes, 3 seeds), else ensembles_<episodes>x<seeds>.{json,md,png}, built from each finished setting's
durable record (experiments/results/ensembles_runs/<setting>_<episodes>x<seeds>.json: the four cross-play results,
each with its ensembles' sub-policies scored apart, both runs' configs, provenance, logged training time and
team-return curves). A setting with a record is not run again; the run directories are needed only until then.
"""

from __future__ import annotations

import argparse
import fcntl
import json
import math
import pathlib
import subprocess
import sys

from experiments import ensembles_report, runner
from experiments.ensembles_settings import SETTINGS
from experiments.runner import (
    ROOT,
    drop_replay,
    locked_by_other,
    logged_train_s,
    team_curves,
    train_and_evaluate,
)

RESULTS = runner.RESULTS
SEEDS, EPISODES, EVAL_EPISODES, EVAL_SEED, BUFFER = 3, 60000, 1000, 12345, 1_000_000
DEFAULTS = (EPISODES, SEEDS)


def base_args(setting: str) -> list:
    """The training arguments both runs of `setting` share: MADDPG against MADDPG (the default teams) under openai's
    recipe, named (`algo=maddpg`) so that a change of conf/train.yaml's default preset leaves the runs as they are."""
    s = SETTINGS[setting]
    return [
        f"scenario={s['scenario']}",
        *s["env"],
        runner.OPENAI_RECIPE,
        f"num_seeds={SEEDS}",
        "seed=0",
        f"episodes={EPISODES}",
        "progress=false",
        "tensorboard=false",
        f"checkpoint_every={min(5000, EPISODES)}",
        "checkpoint_async=false",
    ]  # no copy of the replay at a checkpoint (benchmarks/results/checkpoint_memory.md)


def run_args(setting: str, kind: str) -> list:
    """The training command of run `kind` ("S" or "E") of `setting`."""
    if kind == "S":
        return base_args(setting)
    k = SETTINGS[setting]["K"]
    return base_args(setting) + [
        f"good_ensemble={k}",
        f"adversary_ensemble={k}",
        f"buffer_size={math.ceil(BUFFER / k)}",
    ]


def cell_file(runs: pathlib.Path, setting: str, good: str, adv: str) -> pathlib.Path:
    """The cross-play result of run `good`'s good team against run `adv`'s adversaries."""
    return runs / f"{setting}_{good}" / f"cross_vs_{setting}_{adv}.json"


def record_path(setting: str) -> pathlib.Path:
    """The durable record of a setting at this budget: RESULTS/ensembles_runs/<setting>_<episodes>x<seeds>.json."""
    return RESULTS / "ensembles_runs" / f"{setting}_{EPISODES}x{SEEDS}.json"


def write_record(runs: pathlib.Path, setting: str) -> dict:
    """Gather a finished setting's four cross-play results, both runs' configs, provenance, logged training time and
    team-return curves into its record (committed, some tens of kB), so the report needs no run directory: runs/
    holds gigabytes and does not outlive the machine. Written atomically; returns it. ValueError when a run
    directory was trained at another budget."""
    configs = {k: json.loads((runs / f"{setting}_{k}" / "config.json").read_text()) for k in ("S", "E")}
    for k, cfg in configs.items():
        if (cfg["episodes"], cfg["num_seeds"]) != (EPISODES, SEEDS):
            raise ValueError(
                f"{runs / f'{setting}_{k}'} was trained for {cfg['episodes']} episodes x "
                f"{cfg['num_seeds']} seeds, not --episodes {EPISODES} --seeds {SEEDS}: use another --runs"
            )
    rec = {
        "setting": setting,
        "episodes": EPISODES,
        "seeds": SEEDS,
        "cross_play": {
            f"{g}_v_{a}": json.loads(cell_file(runs, setting, g, a).read_text()) for g in ("S", "E") for a in ("S", "E")
        },
        "configs": configs,
        "provenance": {k: json.loads((runs / f"{setting}_{k}" / "provenance.json").read_text()) for k in ("S", "E")},
        # every logged iteration once (provenance's wall time holds only the attempts that were not killed)
        "logged_train_s": {k: logged_train_s(runs / f"{setting}_{k}") for k in ("S", "E")},
        "curves": {k: team_curves(runs / f"{setting}_{k}") for k in ("S", "E")},
    }
    return runner.write_record(record_path(setting), rec, indent=2)


def load_record(setting: str) -> dict | None:
    """A setting's durable record at this budget, or None."""
    return runner.read_record(record_path(setting))


def _replay(args: list) -> dict:
    """The replay of the training command `args`: {"streams", "capacity", "bytes_per_seed", "seeds"}, where
    bytes_per_seed is the number of streams (the learner's `replay.streams`) x `buffer.memory_bytes` of one."""
    import jax
    import jax.numpy as jnp

    from jaxmarl_pe import buffer
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.train import make_train

    cfg = compose(args)
    tr = make_train(cfg)
    item = tr.learner.item_spec(jax.dtypes.canonicalize_dtype(jnp.float64))
    streams = max(1, len(tr.learner.replay.streams))
    return {
        "streams": streams,
        "capacity": cfg.buffer_size,
        "bytes_per_seed": streams * buffer.memory_bytes(item, cfg.buffer_size),
        "seeds": cfg.num_seeds,
    }


def replay_gib(setting: str, kind: str) -> float:
    """GiB of replay of run `kind` of `setting`, all its seeds."""
    r = _replay(run_args(setting, kind))
    return r["seeds"] * r["bytes_per_seed"] / 2**30


def fits_disk(runs: pathlib.Path, setting: str, kind: str) -> bool:
    """Whether the free disk under `runs` holds what run `kind` may still need (`runner.disk_need_gib`); if
    not, says so in one line. A trained run needs nothing more."""
    d = runs / f"{setting}_{kind}"
    if (d / "provenance.json").exists():
        return True
    runs.mkdir(parents=True, exist_ok=True)
    need, free = runner.disk_need_gib(replay_gib(setting, kind), d), runner.free_gib(runs)
    if free >= need:
        return True
    print(runner.no_room(f"{setting}_{kind}", need, free, runs), flush=True)
    return False


def run_setting(runs: pathlib.Path, setting: str, kinds=("S", "E")) -> bool:
    """Train the runs `kinds` of `setting` (resuming unfinished ones); once both S and E are trained and no other
    live process holds either, cross-play every missing pairing and write the setting's record. A setting whose
    record exists is skipped. Two processes may split a setting's training: `--kinds S` and `--kinds E`; should
    both finish at once, an exclusive lock (runs/<setting>.crossplay.lock) lets one play the cross-play. A run
    the free disk may not hold (`fits_disk`) is not started, nor are the setting's runs after it: returns False
    then, else True."""
    if load_record(setting) is not None:
        print(f"[{setting}] recorded in {record_path(setting)}", flush=True)
        return True
    for kind in kinds:
        if not fits_disk(runs, setting, kind):
            return False
        train_and_evaluate(runs / f"{setting}_{kind}", run_args(setting, kind), {}, resume=True)
        print(f"[{setting}_{kind}] trained", flush=True)
    pending = [
        k
        for k in ("S", "E")
        if not (runs / f"{setting}_{k}" / "provenance.json").exists() or locked_by_other(runs / f"{setting}_{k}")
    ]
    if pending:
        print(f"[{setting}] cross-play waits for {[f'{setting}_{k}' for k in pending]}", flush=True)
        return True
    with open(runs / f"{setting}.crossplay.lock", "w") as lock:
        try:  # S and E finishing at once in two processes: one plays the cross-play, the other leaves it
            fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            print(f"[{setting}] cross-play is being played by another process", flush=True)
            return True
        if load_record(setting) is not None:  # the other process finished it while this one trained
            print(f"[{setting}] recorded in {record_path(setting)}", flush=True)
            return True
        env = runner.child_env()
        for good in ("S", "E"):
            for adv in ("S", "E"):
                out = cell_file(runs, setting, good, adv)
                if not out.exists():
                    subprocess.run(
                        [
                            sys.executable,
                            "-m",
                            "jaxmarl_pe.evaluate",
                            f"run={runs / f'{setting}_{good}'}",
                            f"adversary_run={runs / f'{setting}_{adv}'}",
                            f"episodes={EVAL_EPISODES}",
                            f"seed={EVAL_SEED}",
                            f"out={out.name}",
                        ],
                        check=True,
                        env=env,
                        cwd=ROOT,
                        stdout=subprocess.DEVNULL,
                    )
        write_record(runs, setting)
        for kind in ("S", "E"):
            drop_replay(runs / f"{setting}_{kind}")  # the policies stay for later cross-play
    print(f"[{setting}] evaluated and recorded in {record_path(setting)}", flush=True)
    return True


def replay_memory(setting: str) -> dict:
    """Replay bytes per seed of the S run, the E run (capacity ceil(1e6 / K) per sub-policy) and of an E run with
    1e6 per sub-policy (`_replay` of each, without its seed count), and K."""
    out = {}
    for name, args in (
        ("S", run_args(setting, "S")),
        ("E", run_args(setting, "E")),
        ("E, 1e6 per sub-policy", run_args(setting, "E")[:-1] + [f"buffer_size={BUFFER}"]),
    ):
        r = _replay(args)
        out[name] = {k: r[k] for k in ("streams", "capacity", "bytes_per_seed")}
    out["K"] = SETTINGS[setting]["K"]
    return out


def report_stem() -> str:
    """The report's file stem: `ensembles` at the default budget, `ensembles_<episodes>x<seeds>` otherwise (a pilot)."""
    return "ensembles" if (EPISODES, SEEDS) == DEFAULTS else f"ensembles_{EPISODES}x{SEEDS}"


def report(command: str) -> int:
    """Write RESULTS/<report_stem()>.{json,md,png} from the records of this budget's finished settings
    (`ensembles_report.report`, given this budget, its records and each setting's `replay_memory`)."""
    return ensembles_report.report(
        command,
        results=RESULTS,
        stem=report_stem(),
        num_seeds=SEEDS,
        episodes=EPISODES,
        eval_episodes=EVAL_EPISODES,
        eval_seed=EVAL_SEED,
        records={setting: load_record(setting) for setting in SETTINGS},
        memory={setting: replay_memory(setting) for setting in SETTINGS},
    )


def main(argv=None) -> int:
    """The command line: all or report."""
    global RESULTS, SEEDS, EPISODES
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("all", "report"))
    parser.add_argument("--only", nargs="+", choices=tuple(SETTINGS), default=tuple(SETTINGS))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "ensembles"))
    parser.add_argument("--results", default=str(RESULTS), help="where the report goes")
    parser.add_argument("--episodes", type=int, default=EPISODES, help="training budget (default: openai's 60,000)")
    parser.add_argument("--seeds", type=int, default=SEEDS, help="training seeds per run (default: 3)")
    parser.add_argument(
        "--kinds",
        nargs="+",
        choices=("S", "E"),
        default=("S", "E"),
        help="which runs of each setting this process trains (two processes may split them)",
    )
    args = parser.parse_args(argv)
    RESULTS, SEEDS, EPISODES = pathlib.Path(args.results), args.seeds, args.episodes
    runs = pathlib.Path(args.runs)
    not_started = []
    if args.command == "all":
        for setting in args.only:
            if not run_setting(runs, setting, args.kinds):
                not_started.append(setting)  # the next settings may be smaller
    command = runner.command_line("ensembles", argv)
    code = report(command)
    if not_started:
        print(f"not started for lack of disk: {not_started}", file=sys.stderr)
        return 1
    return code


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    sys.exit(main())
