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
from jaxmarl_pe.atomic import write_text_atomic

RESULTS = runner.RESULTS
EVAL_EPISODES, EVAL_SEED = 1000, 12345
EVAL_ACTIONS = ("stochastic", "deterministic")
BASE = ["devices=1", "progress=false", "tensorboard=false", "checkpoint_async=false"]
TUNED = ["algo=tuned"]
TWIN = ["algo.num_critics=2"]
BOUND = ["algo.target_bound=reward_range"]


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
        ["warmup=1000000000", "buffer_size=25000"],
        "no update round in 1,000 episodes: each seed's own initial networks, the floor of issue 30's no-collapse test",
    ),
    "faithful": ([], "openai/maddpg's released recipe (algo=maddpg)"),
    "tuned": (TUNED, "the Table 1 preset (algo=tuned)"),
    "tuned_twin": (TUNED + TWIN, "tuned + twin critics, y from the smaller target critic (MATD3's clipped minimum)"),
    "tuned_matd3": (
        TUNED + TWIN + ["algo.policy_delay=2"],
        "tuned + MATD3: twin critics and actor/target updates every 2nd round",
    ),
    "tuned_bound": (TUNED + BOUND, "tuned + y clipped to [r_min, r_max] / (1 - gamma), the range seen in the replay"),
    "tuned_twin_bound": (TUNED + TWIN + BOUND, "tuned + twin critics + the reward-range bound on y"),
    "tuned_matd3_bound": (
        TUNED + TWIN + ["algo.policy_delay=2"] + BOUND,
        "tuned + MATD3 (twin critics, actor/target updates every 2nd round) + the reward-range bound on y",
    ),
    "tuned_matd3_bound_lreg": (
        TUNED + TWIN + ["algo.policy_delay=2"] + BOUND + ["algo.logit_reg=0.01"],
        "tuned_matd3_bound with openai's actor penalty mean(logits^2) at 1e-2 instead of 1e-3: keeps the speaker's "
        "messages soft, so that two goals sharing a message (Table 1's stuck seeds, speaker_messages.md) stay apart",
    ),
    "tuned_matd3_bound_msgreg": (
        TUNED + TWIN + ["algo.policy_delay=2"] + BOUND + ["algo.message_logit_reg=0.01"],
        "tuned_matd3_bound with an extra 1e-2 mean(m^2) on the message logits of agents that speak: the speaker's "
        "messages kept as soft as under _lreg, the listener's moves as sharp as without it",
    ),
    "tuned_matd3_bound_msgdecay": (
        TUNED
        + TWIN
        + ["algo.policy_delay=2"]
        + BOUND
        + ["algo.message_logit_reg=0.01", "algo.message_logit_decay=linear"],
        "tuned_matd3_bound_msgreg with the message penalty taken linearly to 0 at the last round: soft messages "
        "while the code forms (the stuck seeds pool by episode 9,000), sharp ones by the end",
    ),
    "tuned_matd3_lr1e-2": (
        TUNED + TWIN + ["algo.policy_delay=2", "algo.lr=0.01"],
        "tuned_matd3 at openai's Adam lr 1e-2: does tuned's lr 5e-3 cost navigation, and does the delay's halved "
        "actor steps want the larger step on Table 1",
    ),
    "matd3": (
        TWIN + ["algo.policy_delay=2"],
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


# ------------------------------------------------------------------------------------------------
# Report
# ------------------------------------------------------------------------------------------------
def cells(evals: dict, metrics: tuple, seeds=None) -> dict:
    """{metric: {"per_seed", "mean", "ci95"}} of a run's stochastic evaluation, on `seeds` (default all)."""
    ev = evals["stochastic"]["per_seed"]
    keep = sorted((s for s in ev if seeds is None or int(s) in seeds), key=int)
    return {m: {"seeds": [int(s) for s in keep], **runner.stat(ev[s][m] for s in keep)} for m in metrics}


def end_drift(drift: dict) -> dict:
    """Per team at the last logged point: realised and implied per-step reward, the gap, and whether the critic is
    honest (implied within a factor 2 of realised, or within 0.5 where the reward is near 0: issue 30's test)."""
    out = {}
    for team, c in drift.items():
        r, i = c["realised"][-1], c["implied"][-1]
        honest = abs(i - r) <= 0.5 if abs(r) < 0.5 else (i / r > 0 and 0.5 <= i / r <= 2.0)
        out[team] = {"episode": c["episodes"][-1], "realised": r, "implied": i, "gap": i - r, "honest": bool(honest)}
    return out


def collapsed(evals: dict, floor: dict, teams: tuple) -> list:
    """The seeds at which every team scores below its own untrained networks (the same seed's initial networks,
    `floor`: the untrained run's evaluations): issue 30's collapse. teams: (team, metric, sign) as `Case.teams`."""
    ev, base = evals["stochastic"]["per_seed"], floor["stochastic"]["per_seed"]
    return sorted(
        int(s)
        for s in ev
        if s in base and all(sign * (ev[s][metric] - base[s][metric]) < 0 for _, metric, sign in teams)
    )


def fmt(c: dict) -> str:
    """A cell: mean [95% interval] (every seed)."""
    lo, hi = c["ci95"]
    return f"{c['mean']:.3g} [{lo:.3g}, {hi:.3g}] ({' '.join(f'{v:.3g}' for v in c['per_seed'])})"


def report(command: str) -> dict:
    """experiments/results/preset_study.{json,md} from the records in preset_runs/ and appendix_runs/."""
    intro = f"Command: `{command}`. " + __doc__.split("\n\n")[2].replace("\n", " ")
    out, lines = {"command": command, "cases": {}}, ["# Issue 30: one preset for every task (screening)", "", intro, ""]
    for cname, case in CASES.items():
        rows = {}
        floor_path = archive_path(f"{cname}+untrained")
        floor = json.loads(floor_path.read_text())["evals"] if floor_path.exists() else None
        for cand in CANDIDATES:
            path = archive_path(f"{cname}+{cand}")
            if path.exists():
                rec = json.loads(path.read_text())
                rows[cand] = {
                    "cells": cells(rec["evals"], case.metrics),
                    "drift": end_drift(rec["drift"]),
                    "collapsed_seeds": None
                    if floor is None or cand == "untrained"
                    else collapsed(rec["evals"], floor, case.teams),
                    "commit": rec["provenance"]["commit"],
                    "train_s": rec["logged_train_s"],
                    "overrides": CANDIDATES[cand][0],
                }
        refs = {}
        for suffix in ("", "+tuned"):
            path = RESULTS / "appendix_runs" / f"{case.reference}{suffix}.json" if case.reference else None
            if path and path.exists():
                rec = json.loads(path.read_text())
                keep = {str(k) for k in range(case.seeds)}
                evals = {
                    "stochastic": {
                        "per_seed": {k: v for k, v in rec["evals"]["stochastic"]["per_seed"].items() if k in keep}
                    }
                }
                refs[f"appendix {suffix or 'faithful'} (seeds 0-{case.seeds - 1})"] = {
                    "cells": cells(evals, case.metrics),
                    "collapsed_seeds": None if floor is None else collapsed(evals, floor, case.teams),
                }
        if not rows and not refs:
            continue
        out["cases"][cname] = {
            "overrides": list(case.overrides),
            "seeds": case.seeds,
            "first_seed": case.seed,
            "episodes": case.episodes,
            "paper": case.paper,
            "rows": rows,
            "references": refs,
        }
        lines += [
            f"## `{cname}`: {' '.join(case.overrides)}; {case.seeds} seeds ({case.seed}-{case.seed + case.seeds - 1}), "
            f"{case.episodes:,} episodes",
            "",
            "| row | " + " | ".join(case.metrics) + " | critic at the end: realised / implied per step "
            "| seeds collapsed |",
            "|---|" + "---|" * (len(case.metrics) + 2),
            "| paper | " + " | ".join(f"{case.paper[m]:g}" for m in case.metrics) + " | | |",
        ]
        for ref, c in refs.items():
            gone = "" if c["collapsed_seeds"] is None else (", ".join(map(str, c["collapsed_seeds"])) or "none")
            lines.append(f"| {ref} | " + " | ".join(fmt(c["cells"][m]) for m in case.metrics) + f" | | {gone} |")
        for cand, row in rows.items():
            critic = "; ".join(
                f"{t} {d['realised']:+.3f} / {d['implied']:+.3f}{'' if d['honest'] else ' (NOT honest)'}"
                for t, d in row["drift"].items()
            )
            gone = row["collapsed_seeds"]
            gone = "" if gone is None else (", ".join(map(str, gone)) or "none")
            lines.append(
                f"| `{cand}` | " + " | ".join(fmt(row["cells"][m]) for m in case.metrics) + f" | {critic} | {gone} |"
            )
        lines.append("")
    lines += [
        "Each cell: the mean over seeds [95% bootstrap interval] (every seed, in order), stochastic evaluation "
        "over 1000 episodes per seed. 'Seeds collapsed': the seeds at which every team scores below the same "
        "seed's untrained networks (the `untrained` row). The critic is honest when its implied per-step value "
        "is within a factor 2 of the realised one, or within 0.5 where the realised value is under 0.5 in size "
        "(issue 30's absolute gap where the reward crosses 0).",
        "",
        "Candidates:",
        "",
    ]
    lines += [f"- `{c}`: {desc}. Overrides: `{' '.join(o) or '(none)'}`." for c, (o, desc) in CANDIDATES.items()]
    runner.write_record(RESULTS / "preset_study.json", out, indent=2)
    write_text_atomic(RESULTS / "preset_study.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS}/preset_study.{{json,md}}")
    return out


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
        report(runner.command_line("preset_study", argv))
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
