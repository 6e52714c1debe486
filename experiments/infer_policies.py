"""The paper's inferred-policy figure (fig:approx, Sec. 4.2 and 5): cooperative communication with the true
policies of the other agent against policies each agent infers online, 10 seeds each, the Table 1 preset.

    python -m experiments.infer_policies all       # train + evaluate both rows (resumes), then report
    python -m experiments.infer_policies report    # tables + figure from what has finished

Rows: `true` = `algo=tuned` (the Table 1 preset, y from the other agent's true target policy); `inferred` =
`algo=tuned algo.infer_policies=true` (each agent fits the other's policy, Eq. 7 with lambda = 1e-3, and y uses
the fit's target, Eq. 8). Both: simple_speaker_listener, the paper protocol (25,000 episodes), training seeds
0..9 vmapped in one program, evaluated over 1000 episodes per seed with evaluation seed 12345 (stochastic and
deterministic actions).

The paper's claim checked: "learning with approximated policies is able to achieve the same success rate as using
the true policy, without a significant slowdown in convergence". Success = target reach % (the listener ends within
0.115 of the goal, stochastic actions, as Table 1 here). Same success: the 95% bootstrap interval of the difference
in mean reach (inferred - true, seeds resampled within each row) contains 0. Convergence: the episode at which a
seed's logged episode-mean listener distance (over all 25 steps) first falls below 0.35 (it plateaus near 0.29);
no significant slowdown: the interval of the difference in mean episodes contains 0 or lies below it. Training
wall times are reported but not compared: the two rows ran under different machine loads. Output:
experiments/results/infer_policies.{json,md,png}.
A row whose run directory is gone (runs/ is not kept) is read from the committed infer_policies.json; the figure needs
the logs and is redrawn only when both rows have their run directories.
"""

from __future__ import annotations

import argparse
import json
import pathlib

import numpy as np

from experiments import runner
from experiments.figures import pyplot
from experiments.runner import ROOT, train_and_evaluate
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic, write_text_atomic
from jaxmarl_pe.stats import bootstrap_ci, bootstrap_diff_ci

RESULTS = runner.RESULTS
SEEDS, EPISODES, EVAL_EPISODES, EVAL_SEED = 10, 25000, 1000, 12345
CONVERGED_DIST = 0.35  # the episode-mean distance (all 25 steps) plateaus near 0.29 once the task is learnt
BASE = [
    "scenario=simple_speaker_listener",
    f"num_seeds={SEEDS}",
    "seed=0",
    f"episodes={EPISODES}",
    "progress=false",
    "tensorboard=false",
    "save_buffer=false",
    f"checkpoint_every={EPISODES}",
    "algo=tuned",
]
ROWS = {
    "true": ([], "the other agent's true target policy in y (algo=tuned)"),
    "inferred": (["algo.infer_policies=true"], "each agent's fit of the other's policy in y (Eq. 7-8)"),
}
EVAL_ACTIONS = ("stochastic", "deterministic")
AGENTS = {"speaker_0": "speaker's fit of the listener", "listener_0": "listener's fit of the speaker"}


def run_row(runs: pathlib.Path, name: str) -> None:
    """Train (unless trained) and evaluate one row in fresh processes, with this checkout's code."""
    train_and_evaluate(runs / name, BASE + ROWS[name][0], runner.evaluations(EVAL_ACTIONS, EVAL_EPISODES, EVAL_SEED))
    print(f"[{name}] finished", flush=True)


def committed() -> dict:
    """{row: summary} of the committed RESULTS/infer_policies.json ({} without one): the rows whose run directories
    are gone."""
    path = RESULTS / "infer_policies.json"
    return json.loads(path.read_text())["rows"] if path.exists() else {}


def _done(runs, name) -> bool:
    return all((runs / name / f"eval_{a}.json").exists() for a in EVAL_ACTIONS)


def curves(run: pathlib.Path) -> dict:
    """The training logs of a run: episodes [T] and per seed [S, T] the listener reward, distance and fit KLs."""
    from jaxmarl_pe.logger import read_metrics

    rows = read_metrics(run)
    seeds = sorted(rows)
    get = lambda key: np.asarray([[r.get(key, np.nan) for r in rows[s]] for s in seeds], float)  # noqa: E731
    out = {
        "episodes": np.asarray([r["episode"] for r in rows[seeds[0]]]),
        "reward": get("episode/reward/listener_0"),
        "dist": get("episode/dist"),
    }
    for agent in AGENTS:
        out[f"kl/{agent}"] = get(f"train/approx_kl/{agent}")
    return out


def converged_episode(episodes, dist) -> np.ndarray:
    """Per seed, the first logged episode whose mean listener distance is below CONVERGED_DIST (nan if never)."""
    first = []
    for row in dist:
        below = np.nonzero(row < CONVERGED_DIST)[0]
        first.append(float(episodes[below[0]]) if len(below) else np.nan)
    return np.asarray(first)


def summary(runs: pathlib.Path, name: str) -> dict:
    """A finished row's config, provenance, reach and distance per seed with mean and interval per action mode, its
    convergence episode and final KLs; from the committed infer_policies.json where its run directory is gone."""
    d = runs / name
    if not _done(runs, name):
        return committed()[name]
    out = {
        "overrides": ROWS[name][0],
        "description": ROWS[name][1],
        "config": json.loads((d / "config.json").read_text()),
        "provenance": json.loads((d / "provenance.json").read_text()),
    }
    for actions in EVAL_ACTIONS:
        ev = json.loads((d / f"eval_{actions}.json").read_text())
        out[actions] = runner.seed_block(ev["per_seed"], ("target_reach_pct", "avg_dist"))
    c = curves(d)
    conv = converged_episode(c["episodes"], c["dist"])
    out["converged_episode"] = {
        "per_seed": [None if np.isnan(x) else x for x in conv],
        "mean": float(np.nanmean(conv)) if np.isfinite(conv).any() else None,
    }
    out["final_kl"] = {a: [float(x) for x in c[f"kl/{a}"][:, -1]] for a in AGENTS if np.isfinite(c[f"kl/{a}"]).any()}
    return out


def report(runs: pathlib.Path, command: str) -> int:
    """infer_policies.{json,md,png} from the finished rows (their run directories, else their committed summaries)."""
    old = committed()
    done = [n for n in ROWS if _done(runs, n) or n in old]
    if not done:
        print(f"no finished row under {runs}: the results stay as they are")
        return 0
    rows = {n: summary(runs, n) for n in done}
    claims = {}
    if len(done) == 2:
        t, i = rows["true"], rows["inferred"]
        lo, hi = bootstrap_diff_ci(
            i["stochastic"]["target_reach_pct"]["per_seed"], t["stochastic"]["target_reach_pct"]["per_seed"]
        )
        claims["same success rate"] = {"difference_ci95": [lo, hi], "reproduced": bool(lo <= 0.0 <= hi)}
        ct = [x for x in t["converged_episode"]["per_seed"] if x is not None]
        ci = [x for x in i["converged_episode"]["per_seed"] if x is not None]
        if len(ct) == len(ci) == SEEDS:
            lo, hi = bootstrap_diff_ci(ci, ct)
            claims["no significant slowdown"] = {"difference_ci95": [lo, hi], "reproduced": bool(lo <= 0.0)}
        else:
            claims["no significant slowdown"] = {
                "reproduced": False,
                "note": f"seeds that never reached d < {CONVERGED_DIST}: "
                f"true {SEEDS - len(ct)}, inferred {SEEDS - len(ci)}",
            }
    RESULTS.mkdir(parents=True, exist_ok=True)
    payload = {
        "command": command,
        "protocol": {
            "episodes": EPISODES,
            "training_seeds": list(range(SEEDS)),
            "eval_episodes": EVAL_EPISODES,
            "eval_seed": EVAL_SEED,
            "converged_dist": CONVERGED_DIST,
        },
        "paper": "the same success rate as with the true policies, without a significant slowdown",
        "rows": rows,
        "claims": claims,
    }
    write_json_atomic(RESULTS / "infer_policies.json", payload)

    lines = [
        f"# Inferring other agents' policies (fig:approx): cooperative communication, {SEEDS} seeds",
        "",
        f"Command: `{command}`. {__doc__.split('Rows: ')[1].split('Output:')[0].strip()}",
        "",
        "| row | reach % (stoch.) | reach % (det.) | final d | converged at episode (mean) | train wall s | "
        "reach per seed (stoch.) |",
        "|---|---:|---:|---:|---:|---:|---|",
    ]
    for n, s in rows.items():
        st, de = s["stochastic"], s["deterministic"]
        ci = st["target_reach_pct"]["ci95"]
        conv = s["converged_episode"]["mean"]
        lines.append(
            f"| `{n}` | {st['target_reach_pct']['mean']:.1f} [{ci[0]:.1f}, {ci[1]:.1f}] | "
            f"{de['target_reach_pct']['mean']:.1f} | {st['avg_dist']['mean']:.3f} | "
            f"{'never' if conv is None else f'{conv:.0f}'} | {s['provenance']['train_wall_s']:.0f} | "
            + " ".join(f"{v:.0f}" for v in st["target_reach_pct"]["per_seed"])
            + " |"
        )
    if claims:
        lines += ["", "## The paper's claims", "", "| claim | ours | reproduced |", "|---|---|---|"]
        for k, v in claims.items():
            if isinstance(v, float):
                lines.append(f"| {k} | {v:.2f} | (reported) |")
            else:
                ours = (
                    f"difference [{v['difference_ci95'][0]:.1f}, {v['difference_ci95'][1]:.1f}]"
                    if "difference_ci95" in v
                    else v["note"]
                )
                lines.append(f"| {k} | {ours} | {'yes' if v['reproduced'] else 'no'} |")
    if "inferred" in rows and rows["inferred"]["final_kl"]:
        lines += [
            "",
            "Final KL(fit's target || the agent's target policy), per seed: "
            + "; ".join(
                f"{AGENTS[a]}: " + " ".join(f"{x:.2f}" for x in v) for a, v in rows["inferred"]["final_kl"].items()
            ),
        ]
    write_text_atomic(RESULTS / "infer_policies.md", "\n".join(lines) + "\n")
    if all(_done(runs, n) for n in rows):  # the figure needs the logs
        figure(runs, rows)
    print(f"wrote {RESULTS}/infer_policies.{{json,md,png}}")
    return 0


def figure(runs: pathlib.Path, rows: dict) -> None:
    """infer_policies.png: the listener's training reward of both rows and the inferred policies' KL, from the logs."""
    plt = pyplot()
    fig, (left, right) = plt.subplots(1, 2, figsize=(10, 3.8))
    for n, colour in (("true", "tab:blue"), ("inferred", "tab:orange")):
        if n not in rows:
            continue
        c = curves(runs / n)
        mean = c["reward"].mean(0)
        band = np.asarray([bootstrap_ci(c["reward"][:, t]) for t in range(c["reward"].shape[1])])
        left.plot(c["episodes"], mean, color=colour, label=f"{n} policies")
        left.fill_between(c["episodes"], band[:, 0], band[:, 1], color=colour, alpha=0.2)
        if n == "inferred":
            for agent, style in zip(AGENTS, ("-", "--")):
                kl = c[f"kl/{agent}"]
                right.plot(c["episodes"], np.nanmean(kl, 0), style, color="tab:green", label=AGENTS[agent])
                right.fill_between(c["episodes"], np.nanmin(kl, 0), np.nanmax(kl, 0), color="tab:green", alpha=0.15)
    left.set(xlabel="episode", ylabel="listener episode reward (mean of 10 seeds)", title="reward")
    right.set(xlabel="episode", ylabel="KL (mean; band: min-max of seeds)", title="KL(fit || true policy)")
    left.legend(fontsize=8)
    right.legend(fontsize=8)
    fig.tight_layout()
    savefig_atomic(fig, RESULTS / "infer_policies.png", dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """The command line: all or report."""
    global RESULTS, SEEDS, EPISODES, BASE
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("command", choices=("all", "report"))
    parser.add_argument("--runs", default=str(ROOT / "runs" / "infer_policies"))
    parser.add_argument("--results", default=str(RESULTS), help="where the report goes")
    parser.add_argument("--episodes", type=int, default=EPISODES, help="a smoke test's budget (default: the paper's)")
    parser.add_argument("--seeds", type=int, default=SEEDS, help="a smoke test's seeds (default: 10)")
    args = parser.parse_args(argv)
    RESULTS, SEEDS, EPISODES = pathlib.Path(args.results), args.seeds, args.episodes
    BASE = [a for a in BASE if not a.startswith(("num_seeds=", "episodes=", "checkpoint_every="))] + [
        f"num_seeds={SEEDS}",
        f"episodes={EPISODES}",
        f"checkpoint_every={EPISODES}",
    ]
    runs = pathlib.Path(args.runs)
    if args.command == "all":
        for name in ROWS:
            run_row(runs, name)
    command = runner.command_line("infer_policies", argv)
    return report(runs, command)


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
