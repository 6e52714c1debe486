"""Issue 30, section 3: does a preset meet every target? One checklist over its confirmation runs.

    python -m experiments.preset_verdict measure [--preset tuned_matd3_bound] [--runs runs/appendix_study]
    python -m experiments.preset_verdict report [--preset tuned_matd3_bound]

`measure` reads each finished run of the preset in the appendix study (`experiments.appendix_study all --preset
<p>`) from its run directory and writes a small record, experiments/results/preset_verdict_runs/<run>.json:
* the untrained floor: the run's own seed-k initial networks (`jax.vmap(tr.init_learners)(seed_keys(config))`,
  the networks training started from) scored by `evaluate.score` exactly as the trained ones were (stochastic,
  1000 episodes per seed, evaluation seed 12345);
* the critics at the end of training (`value_drift.drift`, the last logged point): each team's implied per-step
  value against the reward it realises;
* each team's critic against the Monte-Carlo return of the task it learns (`critic_honesty.measure`, 200
  episodes per seed): the fairer yardstick where the reward is front-loaded within an episode.
A record is written once; runs already measured are skipped.

`report` needs no run directory. From those records, the appendix records (`appendix_runs/`) and the screening's
Table 1 records (`preset_runs/t1+<p>`, `t1_ddpg+<p>`, `t1_s10+<p>`) it checks every target of the issue's
section 3 and writes experiments/results/preset_verdict_<p>.{json,md}:
1. Table 1: MADDPG >= 90% target reach over seeds 0-9, and DDPG under the preset clearly below (its interval's
   top under MADDPG's interval's bottom);
2. no collapse: no seed of any run ends with every team below the same seed's untrained networks;
3. cooperative cells (Table 2): the faithful mean inside the preset's 95% interval or on its worse side;
4. competitive cells (Tables 3-5): each team's score beside the faithful row's; a team lower than there is listed
   for explaining (the issue asks for an explanation, not a pass), with the difference of the means and its 95%
   bootstrap interval (the two rows' seeds resampled independently, `stats.bootstrap_diff_ci`): a team is lower
   beyond seed noise where the whole interval lies on the worse side of 0. With 3 seeds a row's bootstrap
   interval is narrow (its resampled means cannot leave the seeds' range), so on Table 3 this errs towards
   calling a gap real;
5. honest critics: each team's implied per-step value within a factor 2 of what it realises, or within 0.5 where
   the team's reward crosses 0 (value_drift, the issue's rule, `critic_honesty.honest`, judged again from the
   stored numbers whenever the report is written), and the same against the Monte-Carlo return;
6. the paper's orderings: at least 15 of the 16 of Tables 2-5 on the preset's rows, 2 of them from Table 3.
A target is `open` while a run it needs has not finished or been measured.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from experiments import appendix_runs as spec
from experiments import runner
from experiments.appendix_claims import CLAIMS, tally, verdict
from experiments.appendix_paper import TITLES
from experiments.critic_honesty import crosses_zero, honest
from experiments.preset_report import collapsed, end_drift
from experiments.preset_verdict_page import markdown, word
from jaxmarl_pe.atomic import write_text_atomic
from jaxmarl_pe.stats import bootstrap_diff_ci

# Each team's score per table, (team, metric, sign: +1 higher is better): the collapse test and the competitive
# comparison. Predator-prey's two teams share the touch count, so the prey is scored by its return (touches and the
# boundary penalty), which it can lose to its untrained self while the predators lose touches too.
TEAMS = {
    "2": (("good", "avg_dist", -1),),
    "3": (("adversary", "touches_per_episode", 1), ("good", "reward/agent_0", 1)),
    "4": (("good", "good_success_pct", 1), ("adversary", "adversary_success_pct", 1)),
    "5": (("good", "bob_success_pct", 1), ("adversary", "eve_success_pct", 1)),
}
COOPERATIVE = {"2": (("avg_dist", -1), ("collisions_per_episode", -1))}  # target 3's metrics
TABLE1_TARGET = 90.0
ORDERINGS_TARGET, TABLE3_TARGET = 15, 2
HONESTY_EPISODES = 200


def runs_of(preset: str) -> list:
    """The appendix study's run names of `preset`, in the study's order."""
    return spec.ordered([n for n, r in spec.RUNS.items() if r.preset == preset])


def faithful_name(name: str) -> str:
    """The faithful run of the same cell: the name without its `+<preset>`."""
    return name.split("+", 1)[0]


def verdict_path(results: pathlib.Path, name: str) -> pathlib.Path:
    """A run's measured record: <results>/preset_verdict_runs/<name>.json."""
    return results / "preset_verdict_runs" / f"{name}.json"


def floor(run_dir: pathlib.Path, episodes: int, seed: int) -> dict:
    """{"stochastic": {"per_seed": ...}}: a run's untrained networks (its seeds' initial learners), scored as its
    evaluation scores the trained ones."""
    import jax

    from jaxmarl_pe.config import from_dict
    from jaxmarl_pe.evaluate import score
    from jaxmarl_pe.train import make_train, seed_keys

    config = from_dict(json.loads((run_dir / "config.json").read_text()))
    tr = make_train(config)
    learners = jax.jit(jax.vmap(tr.init_learners))(seed_keys(config))
    return {"stochastic": {"per_seed": score(config, tr, learners, episodes, "stochastic", seed)}}


def measure(name: str, run_dir: pathlib.Path, honesty_episodes: int = HONESTY_EPISODES) -> dict:
    """One finished run's record (see the module's docstring)."""
    from experiments.critic_honesty import measure as monte_carlo
    from experiments.value_drift import drift

    honesty = monte_carlo(run_dir, honesty_episodes, spec.EVAL_SEED)
    keep = ("step_q", "step_G", "realised", "q_over_G")
    return {
        "name": name,
        "commit": runner.git_head(),
        "run_commit": runner.read_record(run_dir / "provenance.json")["commit"]
        if (run_dir / "provenance.json").exists()
        else None,  # a study's run has one (`runner.train_and_evaluate`)
        "floor": floor(run_dir, spec.EVAL_EPISODES, spec.EVAL_SEED),
        "eval_episodes": spec.EVAL_EPISODES,
        "eval_seed": spec.EVAL_SEED,
        "drift": end_drift(drift(run_dir), crosses_zero(runner.read_record(run_dir / "config.json"))),
        "monte_carlo": {
            "episodes": honesty_episodes,
            "checkpoint_episode": honesty["checkpoint_episode"],
            "teams": {
                team: {**{k: c[k] for k in keep}, "honest": c["honest_vs_G"], "honest_seeds": c["honest_seeds_vs_G"]}
                for team, c in honesty["teams"].items()
            },
        },
    }


def better(sign: int, a: float, b: float) -> bool:
    """Whether a is strictly better than b for a metric of this sign."""
    return sign * (a - b) > 0


def cooperative_holds(cell: dict, faithful: dict, sign: int) -> bool:
    """Target 3: the faithful mean inside the preset's 95% interval or on its worse side."""
    lo, hi = cell["ci95"]
    return faithful["mean"] >= lo if sign < 0 else faithful["mean"] <= hi


def versus(cell: dict, faithful: dict, sign: int) -> dict:
    """Target 4 for one team: {"difference": preset mean - faithful mean, "ci95": its 95% bootstrap interval (each
    row's seeds resampled within itself), "lower_beyond_noise": the whole interval on the worse side of 0}."""
    lo, hi = bootstrap_diff_ci(cell["per_seed"], faithful["per_seed"])
    return {
        "difference": cell["mean"] - faithful["mean"],
        "ci95": [lo, hi],
        "lower_beyond_noise": bool(hi < 0 if sign > 0 else lo > 0),
    }


def run_row(name: str, results: pathlib.Path) -> dict:
    """One confirmation run's part of every target (None where its record or measurement is missing)."""
    r = spec.RUNS[name]
    rec = runner.read_record(results / "appendix_runs" / f"{name}.json")
    fai = runner.read_record(results / "appendix_runs" / f"{faithful_name(name)}.json")
    meas = runner.read_record(verdict_path(results, name))
    row = {"name": name, "table": r.table, "setting": r.setting, "agent": r.agent, "adversary": r.adversary}
    row["finished"], row["measured"] = rec is not None, meas is not None
    if rec is None:
        return row
    block = runner.seed_block(rec["evals"]["stochastic"]["per_seed"])
    base = runner.seed_block(fai["evals"]["stochastic"]["per_seed"]) if fai else None
    metrics = [m for m, _ in COOPERATIVE.get(r.table, ())] or [m for _, m, _ in TEAMS[r.table]]
    row["cells"] = {m: block[m] for m in metrics}
    row["faithful"] = {m: base[m] for m in metrics} if base else None
    if r.table in COOPERATIVE and base:
        row["cooperative_holds"] = {m: cooperative_holds(block[m], base[m], s) for m, s in COOPERATIVE[r.table]}
    elif base:
        row["lower_than_faithful"] = [
            team for team, m, s in TEAMS[r.table] if better(s, base[m]["mean"], block[m]["mean"])
        ]
        row["versus_faithful"] = {team: versus(block[m], base[m], s) for team, m, s in TEAMS[r.table]}
    if meas is not None:
        row["collapsed_seeds"] = collapsed(rec["evals"], meas["floor"], TEAMS[r.table])
        row["floor"] = {m: runner.stat(s[m] for s in meas["floor"]["stochastic"]["per_seed"].values()) for m in metrics}
        cross = crosses_zero(rec["config"])  # every verdict judged again under today's rule
        row["drift"] = {
            t: {**d, "honest": honest(d["implied"], d["realised"], cross[t])} for t, d in meas["drift"].items()
        }
        row["monte_carlo"] = {
            t: {**c, "honest": honest(c["step_q"]["mean"], c["step_G"]["mean"], cross[t])}
            for t, c in meas["monte_carlo"]["teams"].items()
        }
    return row


def table1(preset: str, results: pathlib.Path) -> dict | None:
    """Target 1 from the screening's records, or None while `t1+<preset>` has not run."""
    read = lambda case: runner.read_record(results / "preset_runs" / f"{case}+{preset}.json")  # noqa: E731
    m, d, s10 = read("t1"), read("t1_ddpg"), read("t1_s10")
    if m is None:
        return None
    reach = lambda rec: runner.seed_block(rec["evals"]["stochastic"]["per_seed"])["target_reach_pct"]  # noqa: E731
    out = {"maddpg": reach(m), "ddpg": reach(d) if d else None, "maddpg_seeds_10_19": reach(s10) if s10 else None}
    ddpg, maddpg = out["ddpg"], out["maddpg"]
    out["holds"] = None if d is None else maddpg["mean"] >= TABLE1_TARGET and ddpg["ci95"][1] < maddpg["ci95"][0]
    return out


def orderings(preset: str, results: pathlib.Path) -> dict:
    """Target 6: per table, the tally of the paper's claims on the preset's finished rows, and the claims."""
    out = {}
    for t in TITLES:
        cells = {}
        for n in runs_of(preset):
            r = spec.RUNS[n]
            rec = runner.read_record(results / "appendix_runs" / f"{n}.json") if r.table == t else None
            if rec is not None:
                cells[(r.setting, r.agent, r.adversary)] = runner.seed_block(rec["evals"]["stochastic"]["per_seed"])
        out[t] = {
            **tally(t, cells, preset),
            "claims": [[text, verdict(test, cells)] for tt, text, test in CLAIMS if tt == t],
        }
    return out


def checklist(rows: list, t1: dict | None, order: dict) -> list:
    """[(target, what it asks, result, holds: True | False | None (open))] for the six targets."""
    done = [r for r in rows if r["finished"]]
    measured = [r for r in done if r["measured"]]
    complete = len(measured) == len(rows)
    gone = {r["name"]: r["collapsed_seeds"] for r in measured if r["collapsed_seeds"]}
    coop = [r for r in done if "cooperative_holds" in r]
    coop_bad = [f"{r['name']} {m}" for r in coop for m, ok in r["cooperative_holds"].items() if not ok]
    lower = [f"{r['name']} ({', '.join(r['lower_than_faithful'])})" for r in done if r.get("lower_than_faithful")]
    real = [
        f"{r['name']} {team}"
        for r in done
        for team, v in r.get("versus_faithful", {}).items()
        if v["lower_beyond_noise"]
    ]
    dishonest = [f"{r['name']} {team}" for r in measured for team, d in r["drift"].items() if not d["honest"]]
    mc_bad = [f"{r['name']} {team}" for r in measured for team, c in r["monte_carlo"].items() if not c["honest"]]
    every = summed(order)

    def state(bad, finished):
        return False if bad else (True if finished else None)

    t1_text = (
        "no t1 record in preset_runs/"
        if t1 is None
        else (
            f"MADDPG {t1['maddpg']['mean']:.1f}%" + ("" if t1["ddpg"] is None else f", DDPG {t1['ddpg']['mean']:.1f}%")
        )
    )
    n_coop = sum(1 for r in rows if r["table"] in COOPERATIVE)
    return [
        (
            "1. Table 1",
            f"MADDPG >= {TABLE1_TARGET:g}% over seeds 0-9, DDPG clearly below",
            t1_text,
            None if t1 is None else t1["holds"],
        ),
        (
            "2. no collapse",
            "no seed with every team below its untrained networks",
            f"{len(measured)} of {len(rows)} runs measured; collapsed: {gone or 'none'}",
            state(gone, complete),
        ),
        (
            "3. cooperative cells",
            "faithful mean inside or on the worse side of the preset's interval",
            f"{len(coop)} of {n_coop} runs; short: {', '.join(coop_bad) or 'none'}",
            state(coop_bad, len(coop) == n_coop),
        ),
        (
            "4. competitive cells",
            "each team beside the faithful row; the lower ones explained",
            f"lower than faithful: {'; '.join(lower) or 'none'}; of them beyond seed noise (the difference's 95% "
            f"interval wholly on the worse side of 0): {', '.join(real) or 'none'}",
            None,
        ),
        (
            "5. honest critics",
            "implied per-step value within 2x of realised (0.5 where the reward crosses 0), every team of every run",
            f"{len(measured)} of {len(rows)} runs measured; not honest (value_drift): "
            f"{', '.join(dishonest) or 'none'}; against the Monte-Carlo return: {', '.join(mc_bad) or 'none'}",
            state(dishonest, complete),
        ),
        (
            "6. the paper's orderings",
            f">= {ORDERINGS_TARGET} of {every['all']}, >= {TABLE3_TARGET} from Table 3",
            f"{every['reproduced']} of {every['decided']} decided ({every['all']} in all), "
            f"Table 3: {order['3']['reproduced']} of {order['3']['decided']} decided",
            orderings_hold(order),
        ),
    ]


def orderings_hold(order: dict) -> bool | None:
    """Target 6: True once enough claims hold, False once too many have failed to reach it, else None."""
    every, t3 = summed(order), order["3"]
    failed = lambda t: t["decided"] - t["reproduced"]  # noqa: E731
    if failed(every) > every["all"] - ORDERINGS_TARGET or failed(t3) > t3["all"] - TABLE3_TARGET:
        return False
    return True if every["reproduced"] >= ORDERINGS_TARGET and t3["reproduced"] >= TABLE3_TARGET else None


def summed(order: dict) -> dict:
    """The tallies of `orderings` over every table: {"reproduced", "decided", "all"}."""
    return {k: sum(o[k] for o in order.values()) for k in ("reproduced", "decided", "all")}


def report(preset: str, results: pathlib.Path, command: str) -> dict:
    """<results>/preset_verdict_<preset>.{json,md} from the records (see the module's docstring)."""
    rows = [run_row(n, results) for n in runs_of(preset)]
    t1, order = table1(preset, results), orderings(preset, results)
    out = {"command": command, "preset": preset, "table1": t1, "runs": rows, "orderings": order}
    out["checklist"] = checklist(rows, t1, order)
    runner.write_record(results / f"preset_verdict_{preset}.json", out, indent=2)
    write_text_atomic(results / f"preset_verdict_{preset}.md", markdown(preset, command, out, TEAMS))
    for t, _, r, h in out["checklist"]:
        print(f"{t}: {word(h)} ({r})")
    print(f"wrote {results}/preset_verdict_{preset}.{{json,md}}")
    return out


def main(argv=None) -> int:
    """The command line: measure or report."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("action", choices=["measure", "report"])
    p.add_argument("--preset", default="tuned_matd3_bound")
    p.add_argument("--runs", default=str(runner.ROOT / "runs" / "appendix_study"))
    p.add_argument("--results", default=str(runner.RESULTS))
    p.add_argument("--honesty-episodes", type=int, default=HONESTY_EPISODES)
    args = p.parse_args(argv)
    presets = [p for p in spec.PRESETS if p != "faithful"]  # the presets, not the levers' few cells
    if args.preset not in presets:
        print(
            f"error: --preset {args.preset!r} is not a preset of the appendix study; valid: {presets}", file=sys.stderr
        )
        return 2
    if args.honesty_episodes < 1:
        print(f"error: --honesty-episodes {args.honesty_episodes} must be >= 1", file=sys.stderr)
        return 2
    results, runs = pathlib.Path(args.results), pathlib.Path(args.runs)
    if args.action == "report":
        report(args.preset, results, runner.command_line("preset_verdict", argv))
        return 0
    for n in runs_of(args.preset):
        d = runs / n
        if verdict_path(results, n).exists() or not (d / "provenance.json").exists() or runner.locked_by_other(d):
            continue
        if not (results / "appendix_runs" / f"{n}.json").exists():
            continue  # not evaluated yet
        runner.write_record(verdict_path(results, n), measure(n, d, args.honesty_episodes))
        print(f"[{n}] measured", flush=True)
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    sys.exit(main())
