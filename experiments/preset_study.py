"""Issue 30's study: one MADDPG preset for every task. A screening suite of the cases that split the presets today,
the candidate presets (each a set of documented learner switches), and a report beside the faithful and `tuned` rows.

    python -m experiments.preset_study list                                   # cases, candidates, their commands
    python -m experiments.preset_study run --only t4n2_dd+tuned_twin,...      # train + evaluate (2 side by side)
    python -m experiments.preset_study report                                 # experiments/results/preset_study.*

A run is `<case>+<candidate>`. Each is one `python -m jaxmarl_pe.train` process that trains its seeds vmapped in one
program (training seeds 0..S-1; `t1_s10`: 10..19), then `python -m jaxmarl_pe.evaluate` with stochastic and with
deterministic actions over 1000 episodes per seed (evaluation seed 12345, a different key stream from training's).
The screening cases use the paper's protocol (60,000 episodes; Table 1: 25,000) on fewer seeds than the confirmation
(5 for deception, where the committed 10-seed records give seeds 0-4 of the faithful and `tuned` rows to compare like
for like).
Why not a shorter budget: `tuned` still holds on deception N = 2 DDPG v DDPG at 20,000 episodes (67.6% against the
faithful 68.8%, maddpg_reference.md Sec. 9) and collapses by 60,000, so a 20,000-episode screen cannot show the
collapse a preset must avoid; the value drift (experiments/value_drift.py) shows it from 40,000 on.

Each finished run's durable record (config, provenance, evaluations, its value-drift curves, the logged training
time) goes to experiments/results/preset_runs/<run>.json, so the report needs no run directory.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import pathlib
import sys

from experiments import runner
from experiments.runner import ROOT, drop_replay, logged_train_s, train_and_evaluate

RESULTS = runner.RESULTS
EVAL_EPISODES, EVAL_SEED = 1000, 12345
EVAL_ACTIONS = ("stochastic", "deterministic")
BASE = ["devices=1", "progress=false", "tensorboard=false", "checkpoint_async=false"]
# Every candidate names its `algo=` preset: conf/train.yaml's default changed (issue 30: openai's recipe, then
# tuned_matd3_bound), and a run keeps its configuration.
FAITHFUL = [runner.OPENAI_RECIPE]  # openai/maddpg's released recipe, conf/algo/maddpg.yaml
TUNED = ["algo=tuned"]
TWIN = ["algo.num_critics=2"]
BOUND = ["algo.target_bound=reward_range"]
DELAY = ["algo.policy_delay=2"]
MATD3_BOUND = TUNED + TWIN + DELAY + BOUND  # the candidate tuned_matd3_bound, the base of its ablations


@dataclasses.dataclass(frozen=True)
class Case:
    """One screening cell: a scenario setting and a pairing, its budget and what decides it."""

    overrides: tuple  # the scenario and the teams (CLI overrides of jaxmarl_pe.train)
    seeds: int
    episodes: int
    metrics: tuple  # the headline evaluation metrics, the first one decides
    paper: dict  # the paper's values of those metrics
    reference: str | None  # the appendix record (experiments/results/appendix_runs/<name>.json) of the same cell
    teams: tuple = ()  # (team, metric, +1 if higher is better else -1): each team's own score, for collapse
    seed: int = 0  # the first training seed: the case trains seeds seed..seed+seeds-1


CASES = {
    "t1": Case(
        ("scenario=simple_speaker_listener",),
        10,
        25000,
        ("target_reach_pct", "avg_dist_sq"),
        {"target_reach_pct": 84.0, "avg_dist_sq": 0.133},
        None,
        (("good", "target_reach_pct", 1),),
    ),
    # Table 1's DDPG row under the same learner switches: "clearly below" MADDPG (paper: 32.0% reach)
    "t1_ddpg": Case(
        ("scenario=simple_speaker_listener", "good=ddpg"),
        10,
        25000,
        ("target_reach_pct", "avg_dist_sq"),
        {"target_reach_pct": 32.0, "avg_dist_sq": 0.456},
        None,
        (("good", "target_reach_pct", 1),),
    ),
    "t4n2_dd": Case(
        ("scenario=simple_adversary", "scenario.env.N=2", "good=ddpg", "adversary=ddpg"),
        5,
        60000,
        ("good_success_pct", "adversary_success_pct", "delta_pct"),
        {"good_success_pct": 74.7, "adversary_success_pct": 38.6, "delta_pct": 36.1},
        "t4_n2_ddpg_ddpg",
        (("good", "good_success_pct", 1), ("adversary", "adversary_success_pct", 1)),
    ),
    "t4n2_mm": Case(
        ("scenario=simple_adversary", "scenario.env.N=2", "good=maddpg", "adversary=maddpg"),
        5,
        60000,
        ("good_success_pct", "adversary_success_pct", "delta_pct"),
        {"good_success_pct": 94.4, "adversary_success_pct": 39.2, "delta_pct": 55.2},
        "t4_n2_maddpg_maddpg",
        (("good", "good_success_pct", 1), ("adversary", "adversary_success_pct", 1)),
    ),
    "t4n4_mm": Case(
        ("scenario=simple_adversary", "scenario.env.N=4", "good=maddpg", "adversary=maddpg"),
        5,
        60000,
        ("good_success_pct", "adversary_success_pct", "delta_pct"),
        {"good_success_pct": 81.5, "adversary_success_pct": 28.3, "delta_pct": 53.2},
        "t4_n4_maddpg_maddpg",
        (("good", "good_success_pct", 1), ("adversary", "adversary_success_pct", 1)),
    ),
    # predator-prey PP1: MADDPG predators (MPE's adversaries) v a DDPG prey (MPE's good agent)
    "t3pp1_md": Case(
        (
            "scenario=simple_tag",
            "scenario.env.num_obstacles=3",
            "scenario.env.good_max_speed=1.3",
            "adversary=maddpg",
            "good=ddpg",
        ),
        3,
        60000,
        ("touches_per_episode",),
        {"touches_per_episode": 16.1},
        "t3_pp1_maddpg_ddpg",
        (("adversary", "touches_per_episode", 1), ("good", "touches_per_episode", -1)),
    ),
    # PP1 DDPG v DDPG: strong predators, whose twin critics understate their return under tuned_matd3_bound
    # (Q/G 0.27 against the Monte-Carlo return): the cell that tells the twins' minimum from the rest of the preset
    "t3pp1_dd": Case(
        (
            "scenario=simple_tag",
            "scenario.env.num_obstacles=3",
            "scenario.env.good_max_speed=1.3",
            "adversary=ddpg",
            "good=ddpg",
        ),
        3,
        60000,
        ("touches_per_episode",),
        {"touches_per_episode": 9.4},
        "t3_pp1_ddpg_ddpg",
        (("adversary", "touches_per_episode", 1), ("good", "touches_per_episode", -1)),
    ),
    "t2n3_m": Case(
        ("scenario=simple_spread", "scenario.env.N=3", "good=maddpg"),
        3,
        60000,
        ("avg_dist", "collisions_per_episode"),
        {"avg_dist": 1.767, "collisions_per_episode": 0.209},
        "t2_n3_maddpg",
        (("good", "avg_dist", -1),),
    ),
}
# Table 1 again on ten fresh training seeds (10-19): how often a candidate's seed stops on the plateau
CASES["t1_s10"] = dataclasses.replace(CASES["t1"], seed=10)
# name -> (overrides, what it is). Every candidate but the ablation `matd3` starts from `tuned` (the Table 1 preset:
# lr 5e-3, h(Q), reward x10), the only configuration that reaches the paper's Table 1, and adds levers against its
# value overestimate.
CANDIDATES = {
    "untrained": (
        FAITHFUL + ["warmup=1000000000", "buffer_size=25000"],
        "no update round in 1,000 episodes: each seed's own initial networks, the floor of issue 30's no-collapse test",
    ),
    "faithful": (FAITHFUL, "openai/maddpg's released recipe (algo=maddpg)"),
    "tuned": (TUNED, "the Table 1 preset (algo=tuned)"),
    "tuned_twin": (TUNED + TWIN, "tuned + twin critics, y from the smaller target critic (MATD3's clipped minimum)"),
    "tuned_matd3": (
        TUNED + TWIN + DELAY,
        "tuned + MATD3: twin critics and actor/target updates every 2nd round",
    ),
    "tuned_bound": (TUNED + BOUND, "tuned + y clipped to [r_min, r_max] / (1 - gamma), the range seen in the replay"),
    "tuned_twin_bound": (TUNED + TWIN + BOUND, "tuned + twin critics + the reward-range bound on y"),
    "tuned_matd3_bound": (
        MATD3_BOUND,
        "tuned + MATD3 (twin critics, actor/target updates every 2nd round) + the reward-range bound on y",
    ),
    "tuned_matd3_bound_lreg": (
        MATD3_BOUND + ["algo.logit_reg=0.01"],
        "tuned_matd3_bound with openai's actor penalty mean(logits^2) at 1e-2 instead of 1e-3: keeps the speaker's "
        "messages soft, so that two goals sharing a message (Table 1's stuck seeds, speaker_messages.md) stay apart",
    ),
    "tuned_matd3_bound_msgreg": (
        MATD3_BOUND + ["algo.message_logit_reg=0.01"],
        "tuned_matd3_bound with an extra 1e-2 mean(m^2) on the message logits of agents that speak: the speaker's "
        "messages kept as soft as under _lreg, the listener's moves as sharp as without it",
    ),
    "tuned_matd3_bound_msgdecay": (
        MATD3_BOUND + ["algo.message_logit_reg=0.01", "algo.message_logit_decay=linear"],
        "tuned_matd3_bound_msgreg with the message penalty taken linearly to 0 at the last round: soft messages "
        "while the code forms (the stuck seeds pool by episode 9,000), sharp ones by the end",
    ),
    "tuned_matd3_bound_msgdecay3e-3": (
        MATD3_BOUND + ["algo.message_logit_reg=0.003", "algo.message_logit_decay=linear"],
        "tuned_matd3_bound_msgdecay at a third of the weight (3e-3): enough to keep a pool soft, less cost to the "
        "listeners that never pool?",
    ),
    "tuned_matd3_bound_lreg2e-4": (
        MATD3_BOUND + ["algo.logit_reg=0.0002"],
        "tuned_matd3_bound with openai's actor penalty mean(logits^2) at 2e-4 instead of 1e-3: the actor ascends h(Q) "
        "of 10 r, whose slope h' = 1 / (2 sqrt(|10 Q| + 1)) is about 1/60 on navigation's Q of -100 per agent, so the "
        "penalty weighs about 6x more against the value there than under openai's recipe; is that navigation's gap",
    ),
    "tuned_matd3_bound_actorq": (
        MATD3_BOUND + ["algo.actor_objective=q"],
        "tuned_matd3_bound with each actor ascending Q in the reward's units, h^-1(critic) / 10, instead of h(10 Q): "
        "logit_reg then weighs against the value as in openai's code on every task, and no state's gradient is "
        "scaled by h'(Q)",
    ),
    "tuned_matd3_bound_rnorm": (
        MATD3_BOUND + ["algo.reward_norm=buffer"],
        "tuned_matd3_bound with each agent's rewards z-scored by its whole replay's running moments before the x10 "
        "and h(Q) (issue 30's running reward normalisation per team, h(Q) on top)",
    ),
    "tuned_matd3_bound_popart": (
        MATD3_BOUND + ["algo.critic_norm=popart"],
        "tuned_matd3_bound with PopArt: each critic regresses its targets z-scored by running moments (beta 3e-4), "
        "its last layer rescaled so Q is preserved (van Hasselt et al. 2016; issue 30's scale-free target)",
    ),
    "tuned_matd3_bound_wd3": (
        MATD3_BOUND + ["algo.twin_min_weight=0.5"],
        "tuned_matd3_bound with WD3's weighted twin target (He & Hou 2020), y from the mean of the twins' minimum "
        "and their mean: the minimum understates strong predators' return (PP1 DDPG v DDPG Q/G 0.27) where one "
        "critic overstates it (tuned_delay_bound)",
    ),
    "tuned_matd3_bound_wd3_75": (
        MATD3_BOUND + ["algo.twin_min_weight=0.75"],
        "tuned_matd3_bound_wd3 nearer MATD3's minimum (weight 0.75): at 0.5 both PP1 teams' critics are honest but "
        "Table 1 falls to 81.1% on seeds 0-9 (two stuck), so does a weight between keep Table 1 and the predators' "
        "critics",
    ),
    "tuned_delay_bound": (
        TUNED + DELAY + BOUND,
        "tuned + delayed actor and target updates + the reward-range bound, one critic: the delay fixed deception "
        "and the twin critics cost navigation, so does the delay without the twins keep the first and not the second",
    ),
    "tuned_matd3_lr1e-2": (
        TUNED + TWIN + ["algo.policy_delay=2", "algo.lr=0.01"],
        "tuned_matd3 at openai's Adam lr 1e-2: does tuned's lr 5e-3 cost navigation, and does the delay's halved "
        "actor steps want the larger step on Table 1",
    ),
    "matd3": (
        FAITHFUL + TWIN + DELAY,
        "openai's recipe + MATD3 (twin critics, actor/target updates every 2nd round), without tuned's lr 5e-3, "
        "h(Q) and reward x10: does tuned's value transform cost navigation",
    ),
    "tuned_twin_bound_decay": (
        TUNED + TWIN + BOUND + ["algo.lr_decay=linear"],
        "tuned + twin critics + the reward-range bound + Adam's lr decayed linearly to 0.1x at the last round",
    ),
    "tuned_twin_qreg": (
        TUNED + TWIN + ["algo.q_reg=0.001"],
        "tuned + twin critics + the pre-release trainer's 1e-3 mean(Q^2) on the critic",
    ),
}


def run_names() -> list:
    """Every run of the study: <case>+<candidate>."""
    return [f"{c}+{k}" for c in CASES for k in CANDIDATES]


def split(name: str) -> tuple[Case, str]:
    """(the case, the candidate's name) of run `name`."""
    case, cand = name.split("+", 1)
    return CASES[case], cand


def train_args(name: str) -> list:
    """The trainer's overrides of run `name` (without run_dir=)."""
    case, cand = split(name)
    episodes = 1000 if cand == "untrained" else case.episodes
    every = min(10000, episodes // 2)
    return (
        [f"num_seeds={case.seeds}", f"episodes={episodes}", f"seed={case.seed}"]
        + BASE
        + [f"checkpoint_every={every}", f"log_every={min(1000, every)}"]
        + list(case.overrides)
        + CANDIDATES[cand][0]
    )


def archive_path(name: str) -> pathlib.Path:
    """A run's durable record: RESULTS/preset_runs/<name>.json."""
    return RESULTS / "preset_runs" / f"{name}.json"


def run_one(runs: pathlib.Path, name: str) -> None:
    """Train (resuming an unfinished run exactly), evaluate, and write the durable record of one run."""
    from experiments.value_drift import drift

    d = runs / name
    train_and_evaluate(d, train_args(name), runner.evaluations(EVAL_ACTIONS, EVAL_EPISODES, EVAL_SEED), resume=True)
    rec = {
        "name": name,
        "config": json.loads((d / "config.json").read_text()),
        "provenance": json.loads((d / "provenance.json").read_text()),
        "evals": {a: json.loads((d / f"eval_{a}.json").read_text()) for a in EVAL_ACTIONS},
        "drift": drift(d),
        "logged_train_s": logged_train_s(d),
    }
    for team in rec["drift"].values():
        team.pop("per_seed", None)  # the means over seeds are kept; the per-seed curves are in the run directory
    runner.write_record(archive_path(name), rec)
    drop_replay(d)
    print(f"[{name}] finished", flush=True)


def pool(runs: pathlib.Path) -> runner.Pool:
    """The study's runs on the runner's pool: a worker per run (no memory or disk budget: the screening runs are
    small beside the appendix's)."""
    return runner.Pool(
        command=lambda n: runner.worker("preset_study", "run", "--only", n, "--runs", runs, "--results", RESULTS),
        run_dir=lambda n: runs / n,
        is_done=lambda n: archive_path(n).exists(),
    )


def main(argv=None) -> int:
    """The command line: run, report or list."""
    global RESULTS
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=["run", "report", "list"])
    parser.add_argument("--only", default="", help="comma-separated runs <case>+<candidate>")
    parser.add_argument("--workers", type=int, default=2, help="runs side by side (one per core)")
    parser.add_argument("--runs", default=str(ROOT / "runs" / "preset_study"))
    parser.add_argument("--results", default=str(RESULTS))
    args = parser.parse_args(argv)
    RESULTS = pathlib.Path(args.results)
    names = [n for n in args.only.split(",") if n]
    unknown = [n for n in names if n not in run_names()]
    if unknown:
        print(
            f"error: unknown run(s) {unknown}; a run is <case>+<candidate> with case in {list(CASES)} and "
            f"candidate in {list(CANDIDATES)}",
            file=sys.stderr,
        )
        return 2
    if args.workers < 1:
        print(f"error: --workers {args.workers} must be >= 1", file=sys.stderr)
        return 2
    if args.action == "list":
        for n in names or run_names():
            print(f"{n}: python -m jaxmarl_pe.train {' '.join(train_args(n))}")
    elif args.action == "run":
        if not names:
            print("error: run needs --only <case>+<candidate>,...", file=sys.stderr)
            return 2
        runs = pathlib.Path(args.runs)
        if len(names) == 1:
            run_one(runs, names[0])
        else:
            failed, stopped = runner.run_pool(pool(runs), runs, names, args.workers)
            if failed:
                return 1
            if stopped:
                return runner.STOPPED
    else:
        from experiments.preset_report import report

        report(runner.command_line("preset_study", argv), RESULTS)
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
