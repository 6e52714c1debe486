"""Why predator-prey gets a tenth of the paper's touches (Table 3): what the trained teams do, per seed.

    python -m experiments.table3_diagnose [--runs runs/appendix_study] [--names t3_pp1_maddpg_maddpg,...]

For every finished Table 3 run of the appendix study (or `--names`), its last checkpoint plays 1000 fresh
episodes per seed (evaluation key 777, apart from the training keys and from the study's 12345), stochastic
actions as openai's `--benchmark`. It measures, per seed:
* touches per episode (the table's metric: predator-prey touches summed over steps and predators), and the touches
  at each step t = 1..25 (do the predators close in, and when);
* the distance from the prey to its nearest predator at steps 1, 5, 10, 15, 20, 25 (median over episodes);
* the prey's time in the boundary penalty zone (|x| or |y| > 0.9), its speed and its mean distance from the
  centre; the predators' speed;
* the prey's episode return split into its touch penalty and its boundary penalty.
Then, per run, cross-play against an untrained team (the run's own seed-k initialisation): trained predators
against an untrained prey (can the predators catch at all?) and untrained predators against the trained prey
(how much of the count is chance). Then a round robin: every run's prey against every run's predators, among the
runs of one environment (same scenario, variant, sizes and seeds; the algorithms and reward switches such as
`scenario.env.shaped` may differ, since touches do not depend on the rewards), seed k against seed k. Its row
means rank the prey by how hard they are to catch for every predator team, its column means the predators by
how often they catch every prey, apart from the partner each was trained with.
Writes experiments/results/table3_diagnosis.{json,md} (`--out <name>`: <name>.{json,md}).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import re
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.atomic import write_json_atomic, write_text_atomic
from jaxmarl_pe.envs.base import bound_penalty
from jaxmarl_pe.envs.registry import scenario_arguments

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"
EPISODES, KEY = 1000, 777
STEPS_SHOWN = (1, 5, 10, 15, 20, 25)
REWARD_ONLY = ("shaped",)  # env arguments that change rewards only: runs differing in them share a world


def load(run_dir):
    """(config, Train, trained learners [S, ...], untrained learners [S, ...]) of a run."""
    from jaxmarl_pe.evaluate import load_run
    from jaxmarl_pe.train import seed_keys

    config, tr, runner, _ = load_run(run_dir)
    return config, tr, runner.learners, jax.vmap(tr.init_learners)(seed_keys(config))


def play_fn(tr_good, tr_adv):
    """(learners_good, learners_adv, key) -> per-step arrays of one seed's episodes: the prey (good team) of
    `tr_good` against the predators (adversary team) of `tr_adv` (both single-policy runs of one scenario)."""
    from jaxmarl_pe.evaluate import make_play

    env = tr_good.env
    teams = [g.team for g in env.groups]
    a = env.num_adversaries

    def policy(params, key, obs, state):
        k_g, k_a = jax.random.split(key)
        good = tr_good.learner.act(k_g, params[0], obs, deterministic=False)
        adv = tr_adv.learner.act(k_a, params[1], obs, deterministic=False)
        return tuple(good[g] if team == "good" else adv[g] for g, team in enumerate(teams))

    play = make_play(env, policy, EPISODES)

    def run(learners_good, learners_adv, key):
        states, metrics, _ = play((learners_good, learners_adv), key)
        pos, vel = states.p_pos[1:], states.p_vel[1:]  # [25, E, entities, 2] after each step
        prey, predators = pos[:, :, a], pos[:, :, :a]
        d = jnp.sqrt(jnp.sum(jnp.square(predators - prey[:, :, None]), -1))  # [25, E, A]
        touch = jnp.sum(metrics["touches"], -1)  # [25, E]
        return {
            "touches": touch,
            "dist": d,
            "nearest": jnp.min(d, -1),
            "mean_dist": jnp.mean(d, -1),
            "prey_edge": jnp.max(jnp.abs(prey), -1) > 0.9,
            "prey_radius": jnp.sqrt(jnp.sum(prey**2, -1)),
            "prey_speed": jnp.sqrt(jnp.sum(vel[:, :, a] ** 2, -1)),
            "predator_speed": jnp.mean(jnp.sqrt(jnp.sum(vel[:, :, :a] ** 2, -1)), -1),
            "bound": jnp.sum(bound_penalty(jnp.abs(prey)), -1),
        }

    return jax.jit(jax.vmap(run))


def summarize(m: dict) -> dict:
    """Per seed summaries of play_fn's arrays (leading [S, 25, E])."""
    out = []
    for k in range(m["touches"].shape[0]):
        t = np.asarray(m["touches"][k], np.float64)
        out.append(
            {
                "touches_per_episode": float(t.sum(0).mean()),
                "touches_by_step": [float(x) for x in t.mean(1)],
                "nearest_median_at": {str(s): float(np.median(m["nearest"][k][s - 1])) for s in STEPS_SHOWN},
                "mean_predator_dist": float(np.mean(m["mean_dist"][k])),
                "prey_edge_pct": 100.0 * float(np.mean(m["prey_edge"][k])),
                "prey_radius": float(np.mean(m["prey_radius"][k])),
                "prey_speed": float(np.mean(m["prey_speed"][k])),
                "predator_speed": float(np.mean(m["predator_speed"][k])),
                "prey_touch_penalty": float(-10.0 * t.sum(0).mean()),
                "prey_bound_penalty": float(-np.asarray(m["bound"][k], np.float64).sum(0).mean()),
            }
        )
    return out


def world_key(config) -> tuple:
    """What must match for two runs' teams to meet: the world (everything but the algorithms and reward switches).

    The env arguments are completed with the scenario's defaults, so a run whose saved config lists a default
    (e.g. `good_accel: 4.0`, in the yaml since the accel5 lever) meets one whose config left it out."""
    env = {**scenario_arguments(config.scenario), **config.env}
    env = {k: v for k, v in env.items() if k not in REWARD_ONLY}
    return (config.scenario, config.variant, json.dumps(env, sort_keys=True), config.num_seeds)


def diagnose(runs_dir: pathlib.Path, names: list) -> dict:
    loaded = {n: load(runs_dir / n) for n in names}
    keys = jax.vmap(lambda k: jax.random.fold_in(jax.random.key(KEY), k))
    result = {}
    for n, (config, tr, trained, untrained) in loaded.items():
        ks = keys(jnp.arange(config.num_seeds))
        play = play_fn(tr, tr)
        result[n] = {
            "env": config.env,
            "good": config.good,
            "adversary": config.adversary,
            "trained": summarize(jax.device_get(play(trained, trained, ks))),
            "untrained_prey": summarize(jax.device_get(play(untrained, trained, ks))),
            "untrained_predators": summarize(jax.device_get(play(trained, untrained, ks))),
            "untrained_both": summarize(jax.device_get(play(untrained, untrained, ks))),
        }
    robin = {}  # the prey of n against the predators of m
    for n, (cfg_n, tr_n, trained_n, _) in loaded.items():
        for m, (cfg_m, tr_m, trained_m, _) in loaded.items():
            if world_key(cfg_n) != world_key(cfg_m):
                continue
            if n == m:
                robin[(n, m)] = result[n]["trained"]
                continue
            ks = keys(jnp.arange(cfg_n.num_seeds))
            robin[(n, m)] = summarize(jax.device_get(play_fn(tr_n, tr_m)(trained_n, trained_m, ks)))
    return {"runs": result, "round_robin": robin}


def mean(rows, key):
    return float(np.mean([r[key] for r in rows]))


def write(result: dict, command: str, out: str = "table3_diagnosis") -> None:
    """<RESULTS>/<out>.{json,md}: the per-run measures, the round robin and the touches by step."""
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    robin = result["round_robin"]
    payload = {
        "command": command,
        "commit": commit,
        "episodes": EPISODES,
        "eval_key": KEY,
        "runs": result["runs"],
        "round_robin": [{"prey_of": n, "predators_of": m, "seeds": rows} for (n, m), rows in robin.items()],
    }
    write_json_atomic(RESULTS / f"{out}.json", payload)
    lines = [
        "# Table 3 diagnosis: what the predator-prey teams do",
        "",
        f"Command: `{command}` at {commit[:7]}. "
        f"{EPISODES} episodes per seed (evaluation key {KEY}), stochastic actions; means over seeds, each seed "
        "in the JSON. Touches = predator-prey touches summed over steps and predators (Table 3's metric). "
        "'untrained' = the run's own seed-k initial networks.",
        "",
        "| run | prey v predators | touches / episode | per seed | nearest predator, median at t=1 / 5 / 25 | "
        "prey in the edge zone % | prey speed | predator speed | prey return: touches / boundary |",
        "|---|---|---:|---|---|---:|---:|---:|---|",
    ]

    def row(name, label, rows):
        near = " / ".join(f"{np.mean([r['nearest_median_at'][str(s)] for r in rows]):.2f}" for s in (1, 5, 25))
        lines.append(
            f"| `{name}` | {label} | {mean(rows, 'touches_per_episode'):.2f} | "
            + " ".join(f"{r['touches_per_episode']:.2f}" for r in rows)
            + f" | {near} | {mean(rows, 'prey_edge_pct'):.1f} | {mean(rows, 'prey_speed'):.2f} | "
            f"{mean(rows, 'predator_speed'):.2f} | {mean(rows, 'prey_touch_penalty'):.1f} / "
            f"{mean(rows, 'prey_bound_penalty'):.1f} |"
        )

    for n, r in result["runs"].items():
        for kind, label in (
            ("trained", "trained v trained"),
            ("untrained_prey", "untrained v trained"),
            ("untrained_predators", "trained v untrained"),
            ("untrained_both", "untrained v untrained"),
        ):
            row(n, label, r[kind])
    preys = list(dict.fromkeys(n for n, _ in robin))
    lines += [
        "",
        "Round robin: touches per episode, the prey of the row's run against the predators of the column's "
        "run, seed k v seed k (mean over seeds; the diagonal is each run's own pairing):",
        "",
        "| prey (row) v predators (column) | " + " | ".join(f"`{m}`" for m in preys) + " | row mean |",
        "|---|" + "---:|" * (len(preys) + 1),
    ]
    for n in preys:
        vals = [mean(robin[(n, m)], "touches_per_episode") for m in preys if (n, m) in robin]
        lines.append(
            f"| `{n}` | "
            + " | ".join(f"{mean(robin[(n, m)], 'touches_per_episode'):.2f}" if (n, m) in robin else "-" for m in preys)
            + f" | {np.mean(vals):.2f} |"
        )
    cols = [np.mean([mean(robin[(n, m)], "touches_per_episode") for n in preys if (n, m) in robin]) for m in preys]
    lines.append("| column mean | " + " | ".join(f"{c:.2f}" for c in cols) + " | |")
    lines += [
        "",
        "Touches by step (mean over seeds and episodes, trained v trained):",
        "",
        "| run | " + " | ".join(f"t={s}" for s in STEPS_SHOWN) + " |",
        "|---|" + "---:|" * len(STEPS_SHOWN),
    ]
    for n, r in result["runs"].items():
        by = np.mean([x["touches_by_step"] for x in r["trained"]], 0)
        lines.append(f"| `{n}` | " + " | ".join(f"{by[s - 1]:.3f}" for s in STEPS_SHOWN) + " |")
    write_text_atomic(RESULTS / f"{out}.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS}/{out}.{{json,md}}")


def main(argv=None) -> int:
    global EPISODES
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", default=str(ROOT / "runs" / "appendix_study"))
    parser.add_argument("--names", default="", help="comma-separated run names (default: every finished t3_ run)")
    parser.add_argument("--episodes", type=int, default=EPISODES, help="episodes per seed (a smoke test: fewer)")
    parser.add_argument(
        "--out", default="table3_diagnosis", help="results file name, without .json / .md (another set of runs)"
    )
    args = parser.parse_args(argv)
    if not re.fullmatch(r"[A-Za-z0-9_.+-]+", args.out):
        print(f"error: --out {args.out!r} must be a file name (letters, digits, _ . + -)", file=sys.stderr)
        return 2
    EPISODES = args.episodes
    runs_dir = pathlib.Path(args.runs)
    names = [n for n in args.names.split(",") if n] or sorted(
        p.name for p in runs_dir.glob("t3_*") if (p / "eval_stochastic.json").exists()
    )
    missing = [n for n in names if not (runs_dir / n / "config.json").exists()]
    if missing or not names:
        print(
            f"error: no finished run {missing or ''} under {runs_dir}; valid: "
            f"{sorted(p.name for p in runs_dir.glob('t3_*'))}",
            file=sys.stderr,
        )
        return 2
    command = "python -m experiments.table3_diagnose " + " ".join(argv if argv is not None else sys.argv[1:])
    write(diagnose(runs_dir, names), command.strip(), args.out)
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
