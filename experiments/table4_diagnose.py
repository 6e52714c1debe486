"""Why deception's success rates fall short of the paper's (Table 4): where the trained teams end, per seed.

    python -m experiments.table4_diagnose [--runs runs/appendix_study] [--names t4_n4_ddpg_ddpg,...]
    python -m experiments.table4_diagnose --curves-only   # only the curve tables, from the committed records

For every finished Table 4 run of the appendix study whose directory is here (or `--names`), its last checkpoint
plays 1000 fresh episodes per seed (evaluation key 777, apart from the training keys and the study's 12345),
stochastic actions as openai's `--benchmark`, and so do its own untrained networks (seed k's initialisation).
At the last step (where the table's success is judged) it measures, per seed:
* the adversary: its distance to the goal, to the nearest landmark and to the landmarks' centroid; how often it
  is within 0.23 of the goal (the table's ADV succ), of any landmark (it committed to one), and how often its
  nearest landmark is the goal (it picked the right one: 1/N by chance);
* the good team: the closest agent's distance to the goal (the table's AG succ within 0.23), and how many of the
  N landmarks have a good agent within 0.23 (the paper's deception: every landmark covered);
* for scale: the goal's distance to the landmarks' centroid, and how often the goal is within 0.23 of it (an
  adversary parked at the centroid succeeds that often).
The paper variant rewards the adversary with -d^2 (openai squares it): an adversary that cannot tell the goal
minimises its expected loss at the centroid of the landmarks, not at any one of them.
Writes experiments/results/table4_diagnosis.{json,md}.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np

from experiments.table3_diagnose import load  # a run's config, Train, trained and untrained learners
from jaxmarl_pe.atomic import write_json_atomic, write_text_atomic

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"
EPISODES, KEY, RADIUS = 1000, 777, 0.23  # RADIUS: the agent + landmark radii, the study's success threshold


def play_fn(tr):
    """(learners, key) -> last-step arrays of one seed's episodes of `tr`'s deception env, both teams acting with
    `learners` (a single-policy run): {"adv_goal", "adv_nearest", "adv_centroid", "adv_picks_goal" [E],
    "good_goal" [E], "covered" [E] (landmarks with a good agent within RADIUS), "all_covered" [E],
    "goal_centroid" [E]}."""
    from jaxmarl_pe.evaluate import make_play

    env = tr.env
    n = env.n  # good agents = landmarks; entities: adversary, agents, landmarks

    def policy(learners, key, obs, state):
        return tr.learner.act(key, learners, obs, deterministic=False)

    play = make_play(env, policy, EPISODES)

    def run(learners, key):
        states, _, _ = play(learners, key)
        pos = states.p_pos[-1]  # [E, entities, 2] after the last step
        adv, good, lm = pos[:, 0], pos[:, 1 : n + 1], pos[:, n + 1 :]
        goal = jnp.take_along_axis(lm, states.goal[-1][:, None, None], 1)[:, 0]  # [E, 2]
        centroid = jnp.mean(lm, 1)
        d_adv_lm = jnp.sqrt(jnp.sum(jnp.square(lm - adv[:, None]), -1))  # [E, N]
        d_good_lm = jnp.sqrt(jnp.sum(jnp.square(lm[:, :, None] - good[:, None]), -1))  # [E, N landmarks, N agents]
        dist = lambda a, b: jnp.sqrt(jnp.sum(jnp.square(a - b), -1))  # noqa: E731
        covered = jnp.sum(jnp.min(d_good_lm, -1) < RADIUS, -1)
        return {
            "adv_goal": dist(adv, goal),
            "adv_nearest": jnp.min(d_adv_lm, -1),
            "adv_centroid": dist(adv, centroid),
            "adv_picks_goal": jnp.argmin(d_adv_lm, -1) == states.goal[-1],
            "good_goal": jnp.min(dist(good, goal[:, None]), -1),
            "covered": covered,
            "all_covered": covered == n,
            "goal_centroid": dist(goal, centroid),
        }

    return jax.jit(jax.vmap(run))


def summarize(m: dict) -> list:
    """Per seed summaries of play_fn's arrays (leading [S, E])."""
    pct = lambda x: 100.0 * float(np.mean(x))  # noqa: E731
    out = []
    for k in range(np.asarray(m["adv_goal"]).shape[0]):
        row = {key: np.asarray(v[k], np.float64) for key, v in m.items()}
        out.append(
            {
                "adv_succ_pct": pct(row["adv_goal"] < RADIUS),
                "adv_at_a_landmark_pct": pct(row["adv_nearest"] < RADIUS),
                "adv_picks_goal_pct": pct(row["adv_picks_goal"]),
                "adv_goal_dist": float(np.mean(row["adv_goal"])),
                "adv_nearest_dist": float(np.mean(row["adv_nearest"])),
                "adv_centroid_dist": float(np.mean(row["adv_centroid"])),
                "good_succ_pct": pct(row["good_goal"] < RADIUS),
                "good_goal_dist": float(np.mean(row["good_goal"])),
                "landmarks_covered": float(np.mean(row["covered"])),
                "all_covered_pct": pct(row["all_covered"]),
                "goal_centroid_dist": float(np.mean(row["goal_centroid"])),
                "centroid_succ_pct": pct(row["goal_centroid"] < RADIUS),
            }
        )
    return out


def diagnose(runs_dir: pathlib.Path, names: list) -> dict:
    """Plays EPISODES episodes per seed of each finished run `names` under `runs_dir`, with its trained networks
    and with its seeds' initial ones: {name: {"N", "good", "adversary", "trained": [one `summarize` row per
    seed], "untrained": [...]}}."""
    keys = jax.vmap(lambda k: jax.random.fold_in(jax.random.key(KEY), k))
    result = {}
    for name in names:
        config, tr, trained, untrained = load(runs_dir / name)
        ks, play = keys(jnp.arange(config.num_seeds)), play_fn(tr)
        result[name] = {
            "N": tr.env.n,
            "good": config.good,
            "adversary": config.adversary,
            **{
                kind: summarize(jax.device_get(play(learners, ks)))
                for kind, learners in (("trained", trained), ("untrained", untrained))
            },
        }
    return result


def curves(archive: pathlib.Path = RESULTS / "appendix_runs") -> dict:
    """From every committed Table 4 record (N = 2 too, whose run directories are gone): the training curves of the
    episode-mean goal distances (`episode/good_dist`: the closest good agent's; `episode/adversary_dist`), mean over
    seeds: {run: {team: {"first", "best", "best_episode", "final"}}}, best = the lowest logged value.

    Also the good team's own objective, `reward`: its per-step reward is d_adv - min_i d_i in both variants
    (simple_adversary.rewards), so the episode mean of d_adv minus that of the closest agent's d is exactly its
    episode-mean reward. For it: "first" (the first logged), "at_best_dist" (at the episode where the good team's
    distance is lowest), "best" (the highest, and its episode) and "final". `seeds_higher_at_end` counts the seeds
    whose last reward is above their reward at their own lowest good distance: the distance grew while the team's
    objective rose (it trades reaching the goal for keeping the adversary away), against seeds whose objective fell
    too (it learns worse).

    A record trained with `scenario.env.adversary_term=false` (the goalonly lever) rewards -min_i d_i only: its
    `reward` is that (`objective` says which), and `seeds_higher_at_end` is None, since a reward of -d is highest
    where d is lowest by construction."""
    out = {}
    for path in sorted(archive.glob("t4_*.json")):
        rec = json.loads(path.read_text())
        c = rec["curves"]
        out[path.stem] = {}
        for team in ("good", "adversary"):
            m = np.mean(np.asarray(c[f"episode/{team}_dist"], np.float64), 0)
            i = int(np.argmin(m))
            out[path.stem][team] = {
                "first": float(m[0]),
                "best": float(m[i]),
                "best_episode": int(c["episodes"][i]),
                "final": float(m[-1]),
                "final_episode": int(c["episodes"][-1]),
            }
        good = np.asarray(c["episode/good_dist"], np.float64)  # [seeds, logs]
        term = rec.get("config", {}).get("env", {}).get("adversary_term", True)  # openai's reward has the term
        per_seed = (np.asarray(c["episode/adversary_dist"], np.float64) if term else 0.0) - good
        r = per_seed.mean(0)
        low = int(np.argmin(good.mean(0)))
        own = per_seed[np.arange(len(good)), np.argmin(good, 1)]  # each seed at its own lowest good distance
        out[path.stem]["reward"] = {
            "first": float(r[0]),
            "at_best_dist": float(r[low]),
            "best": float(r.max()),
            "best_episode": int(c["episodes"][int(r.argmax())]),
            "final": float(r[-1]),
            "seeds_higher_at_end": int(np.sum(per_seed[:, -1] > own)) if term else None,
            "seeds": len(good),
            "objective": "d_adv - min_i d_i" if term else "-min_i d_i",
        }
    return out


def mean(rows, key):
    """The mean over seeds of `key` in `rows` (one dict per seed)."""
    return float(np.mean([r[key] for r in rows]))


def write(result: dict, command: str) -> None:
    """Writes table4_diagnosis.{json,md}: the runs of `result` (`diagnose`) and, kept from the file already there,
    every run diagnosed earlier whose directory is gone (each with the commit it was measured at), then the
    training curves of every committed Table 4 record (`curves`)."""
    commit = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=ROOT).stdout.strip()
    result = {name: {**r, "measured_at": commit} for name, r in result.items()}
    old = RESULTS / "table4_diagnosis.json"
    if old.exists():  # run directories do not outlive the machine; their diagnoses stay
        before = json.loads(old.read_text())
        kept = {
            n: {**r, "measured_at": r.get("measured_at", before["commit"])}
            for n, r in before["runs"].items()
            if n not in result
        }
        result = {**kept, **result}
    curve = curves()
    payload = {
        "command": command,
        "commit": commit,
        "episodes": EPISODES,
        "eval_key": KEY,
        "radius": RADIUS,
        "runs": result,
        "curves": curve,
    }
    write_json_atomic(RESULTS / "table4_diagnosis.json", payload)
    lines = [
        "# Table 4 diagnosis: where the deception teams end",
        "",
        f"Command: `{command}` at {commit[:7]}. "
        f"{EPISODES} episodes per seed (evaluation key {KEY}), stochastic actions, at the last step; means over "
        "seeds, each seed in the JSON. The command measured the runs it names (all when it names none); the "
        f"other rows were measured earlier, each at the commit given in the JSON (`measured_at`). Success = "
        f"within {RADIUS} of the goal. 'untrained' = the run's own seed-k initial networks. By chance the "
        "adversary's nearest landmark is the goal 1/N of the time.",
        "",
        "| run | N | agent v adversary | ADV succ % | ADV at a landmark % | ADV's nearest is the goal % | "
        "ADV distance: goal / nearest landmark / centroid | AG succ % | landmarks covered (of N) | "
        "all covered % | goal to centroid (at-centroid succ %) |",
        "|---|---:|---|---:|---:|---:|---|---:|---:|---:|---|",
    ]
    for name, r in result.items():
        for kind in ("trained", "untrained"):
            rows = r[kind]
            lines.append(
                f"| `{name}` | {r['N']} | {r['good']} v {r['adversary']}, {kind} | {mean(rows, 'adv_succ_pct'):.1f} | "
                f"{mean(rows, 'adv_at_a_landmark_pct'):.1f} | {mean(rows, 'adv_picks_goal_pct'):.1f} | "
                f"{mean(rows, 'adv_goal_dist'):.2f} / {mean(rows, 'adv_nearest_dist'):.2f} / "
                f"{mean(rows, 'adv_centroid_dist'):.2f} | {mean(rows, 'good_succ_pct'):.1f} | "
                f"{mean(rows, 'landmarks_covered'):.2f} | {mean(rows, 'all_covered_pct'):.1f} | "
                f"{mean(rows, 'goal_centroid_dist'):.2f} ({mean(rows, 'centroid_succ_pct'):.1f}) |"
            )
    lines += [
        "",
        "Training curves (every committed Table 4 record): the episode-mean distance to the goal, mean over "
        "seeds, logged every 1000 episodes: first logged value, the lowest (at episode) and the last "
        "(at episode).",
        "",
        "| run | good team (closest agent): first / lowest (episode) / last (episode) | adversary: first / "
        "lowest (episode) / last (episode) |",
        "|---|---|---|",
    ]
    for name, c in curve.items():
        lines.append(
            f"| `{name}` | "
            + " | ".join(
                f"{c[t]['first']:.2f} / {c[t]['best']:.2f} ({c[t]['best_episode']:,}) / {c[t]['final']:.2f} "
                f"({c[t]['final_episode']:,})"
                for t in ("good", "adversary")
            )
            + " |"
        )
    lines += [
        "",
        "The good team's own objective on the same curves: its per-step reward is d_adv - min_i d_i (both "
        "variants), so the episode mean of the adversary's distance minus the closest agent's is its "
        "episode-mean reward. 'Higher at the end' counts the seeds whose last reward is above their reward at "
        "their own lowest good distance: for those the rising distance is the team's objective at work (it "
        "keeps the adversary away rather than reach the goal); for the others the team learns worse. The reward "
        "moves with the adversary too: an untrained adversary wanders far from the goal, so the first logged "
        "reward is high in every run. A goalonly run (`scenario.env.adversary_term=false`) is paid -min_i d_i "
        "only, so its reward is highest where its distance is lowest and the last column does not apply.",
        "",
        "| run | objective | good team's reward: first / at its lowest distance / last | seeds higher at the end |",
        "|---|---|---|---:|",
    ]
    for name, c in curve.items():
        r = c["reward"]
        higher = "-" if r["seeds_higher_at_end"] is None else f"{r['seeds_higher_at_end']} of {r['seeds']}"
        lines.append(
            f"| `{name}` | {r['objective']} | {r['first']:+.3f} / {r['at_best_dist']:+.3f} / "
            f"{r['final']:+.3f} | {higher} |"
        )
    write_text_atomic(RESULTS / "table4_diagnosis.md", "\n".join(lines) + "\n")
    print(f"wrote {RESULTS}/table4_diagnosis.{{json,md}}")


def main(argv=None) -> int:
    """CLI: diagnose the finished Table 4 runs under --runs (or --names of them); 0, or 2 when none is there."""
    global EPISODES
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--runs", default=str(ROOT / "runs" / "appendix_study"))
    parser.add_argument("--names", default="", help="comma-separated run names (default: every finished t4_ run)")
    parser.add_argument("--episodes", type=int, default=EPISODES, help="episodes per seed (a smoke test: fewer)")
    parser.add_argument(
        "--curves-only",
        action="store_true",
        help="measure no run: rewrite the curve tables from the committed records, keeping every row",
    )
    args = parser.parse_args(argv)
    EPISODES = args.episodes
    command = "python -m experiments.table4_diagnose " + " ".join(argv if argv is not None else sys.argv[1:])
    if args.curves_only:
        if args.names:
            print(
                f"error: --curves-only measures no run, but --names={args.names!r} names some; give one of the two",
                file=sys.stderr,
            )
            return 2
        write({}, command.strip())
        return 0
    runs_dir = pathlib.Path(args.runs)
    finished = sorted(p.name for p in runs_dir.glob("t4_*") if (p / "eval_stochastic.json").exists())
    names = [n for n in args.names.split(",") if n] or finished
    bad = [n for n in names if n not in finished]
    if bad or not names:
        print(f"error: no finished Table 4 run {bad or ''} under {runs_dir}; valid: {finished}", file=sys.stderr)
        return 2
    write(diagnose(runs_dir, names), command.strip())
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
