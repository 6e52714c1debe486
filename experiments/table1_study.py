"""The Table 1 study (cooperative communication): every lever of issue 6, 10 vmapped seeds each.

    python -m experiments.table1_study all                                           # everything, from scratch
    python -m experiments.table1_study run [--only a,b] [--runs runs/table1_study]   # train + evaluate
    python -m experiments.table1_study report [--runs runs/table1_study]             # tables + figures
    python -m experiments.table1_study list                                          # the levers
    python -m experiments.table1_study queue --only FILE   # run the levers named in FILE, re-read after each

`run` trains each lever with `python -m jaxmarl_pe.train scenario=simple_speaker_listener num_seeds=10`
(training seeds 0..9, the paper protocol of 25,000 episodes) and evaluates its last checkpoint over
1000 episodes per seed with stochastic and with deterministic actions (evaluation seed 12345, whose
keys fold_in(key(12345), s) are a different stream from training's key(s)). A lever whose two
evaluations exist is skipped, so the study resumes where it stopped; an unfinished run directory is
deleted and retrained. Each lever is a separate process, so nothing leaks between them.

`report` (experiments/table1_report.py) writes experiments/results/table1_study.{json,md} (every lever: every
seed's value, the mean and a 95% bootstrap interval over seeds, beside the paper) and the figures
experiments/results/table1_{curves,reach_threshold,success}.png, with the command, the resolved
configs and the commit of the code that trained each lever. A lever whose run directory is not there (runs/ is
not kept) is read from the committed table1_study.json: its per-seed values, config and provenance; the learning
curves need the logs, so table1_curves.png is redrawn only when every lever reported has its run directory.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

import numpy as np

from experiments import runner
from experiments.runner import ROOT, train_and_evaluate

RESULTS = runner.RESULTS
SEEDS, EPISODES, EVAL_EPISODES, EVAL_SEED = 10, 25000, 1000, 12345
PAPER = {
    "maddpg": {"target_reach_pct": 84.0, "avg_dist": 0.133},
    "ddpg": {"target_reach_pct": 32.0, "avg_dist": 0.456},
    "dqn": {"target_reach_pct": 24.8, "avg_dist": 0.754},
    "actor_critic": {"target_reach_pct": 17.2, "avg_dist": 2.071},
    "trpo": {"target_reach_pct": 20.6, "avg_dist": 1.573},
    "reinforce": {"target_reach_pct": 13.6, "avg_dist": 3.333},
}
BASE = [
    "scenario=simple_speaker_listener",
    f"num_seeds={SEEDS}",
    "seed=0",
    f"episodes={EPISODES}",
    "progress=false",
    "tensorboard=false",
    "save_buffer=false",
    f"checkpoint_every={EPISODES}",
]
LR3 = ["algo.lr=0.001"]
HARD = ["algo.hard_gumbel=true", "algo.target_actions=argmax"]
H10 = ["algo.value_transform=sqrt", "algo.reward_scale=10.0"]

# name -> (overrides, what it tests). Every lever is on MADDPG unless it says DDPG. A MADDPG or DDPG lever without a
# preset of its own trains on top of openai's recipe, which `train_args` names (`algo=maddpg`).
LEVERS = {
    "faithful": ([], "openai/maddpg's released defaults (lr 1e-2)"),
    "ddpg_faithful": (["good=ddpg"], "DDPG, openai defaults"),
    "original": (
        ["algo.q_reg=0.001", "algo.target_init=copy", "scenario.hidden=128"],
        "the pre-release trainer at lr 1e-2: 1e-3 mean(Q^2), hard-synced targets, 128 units",
    ),
    "lr3e-3": (["algo.lr=0.003"], "Adam lr 3e-3"),
    "lr1e-3": (LR3, "Adam lr 1e-3"),
    "lr5e-4": (["algo.lr=0.0005"], "Adam lr 5e-4"),
    "lr1e-3_updates2x": (LR3 + ["update_every=50"], "lr 1e-3, a round every 50 transitions"),
    "lr1e-3_hard": (LR3 + HARD, "lr 1e-3, straight-through one-hot executed and stored, argmax target actions"),
    "lr1e-3_argmax_targets": (LR3 + ["algo.target_actions=argmax"], "lr 1e-3, argmax (one-hot) target actions in y"),
    "lr1e-3_unshared": (LR3 + ["scenario.env.shared_reward=false"], "lr 1e-3, the 2017 reward: -d^2 each, unshared"),
    "lr1e-3_znorm_buffer": (LR3 + ["algo.reward_norm=buffer"], "lr 1e-3, rewards z-scored over the replay"),
    "lr1e-3_znorm_batch": (LR3 + ["algo.reward_norm=batch"], "lr 1e-3, rewards z-scored over the minibatch"),
    "lr1e-3_rscale10": (LR3 + ["algo.reward_scale=10.0"], "lr 1e-3, rewards x10"),
    "lr1e-3_original": (
        LR3 + ["algo.q_reg=0.001", "algo.target_init=copy", "scenario.hidden=128"],
        "lr 1e-3, the pre-release trainer: 1e-3 mean(Q^2), hard-synced targets, 128 units",
    ),
    "lr1e-3_qreg": (LR3 + ["algo.q_reg=0.001"], "lr 1e-3, critic regulariser 1e-3 mean(Q^2)"),
    "lr1e-3_h128": (LR3 + ["scenario.hidden=128"], "lr 1e-3, 2x128 MLPs"),
    "lr1e-3_h256": (LR3 + ["scenario.hidden=256"], "lr 1e-3, 2x256 MLPs"),
    "lr1e-3_pytorch": (
        LR3
        + HARD
        + [
            "algo.actor_other_actions=argmax",
            "warmup=1024",
            "algo.target_update=after_round",
            "algo.target_init=copy",
            "algo.clip_mode=global",
        ],
        "lr 1e-3, maddpg-pytorch's choices (no BatchNorm): hard Gumbel, argmax targets and other "
        "actions, start at 1,024, targets after the round, copied at init, global clip",
    ),
    "lr1e-3_matd3": (
        LR3 + ["algo.num_critics=2", "algo.policy_delay=2"],
        "lr 1e-3, MATD3: twin critics (min target), actor and targets every 2nd round",
    ),
    "lr1e-3_decay": (LR3 + ["algo.lr_decay=linear", "algo.lr_end_frac=0.1"], "lr 1e-3 decayed linearly to 1e-4"),
    "lr1e-3_gamma0.9": (LR3 + ["algo.gamma=0.9"], "lr 1e-3, discount 0.9"),
    "lr1e-3_gamma0.99": (LR3 + ["algo.gamma=0.99"], "lr 1e-3, discount 0.99"),
    "lr1e-3_tau0.05": (LR3 + ["algo.tau=0.05"], "lr 1e-3, Polyak rate 0.05"),
    "lr1e-3_batch4096": (LR3 + ["batch_size=4096"], "lr 1e-3, minibatch 4096"),
    "lr1e-3_temp2": (LR3 + ["algo.gumbel_temp=2.0"], "lr 1e-3, Gumbel temperature 2"),
    "TASK_lr1e-3_reward_-d": (
        LR3 + ["scenario.env.distance_reward=linear"],
        "NOT the paper's task: lr 1e-3 with the reward -d instead of -d^2 (a labelled probe)",
    ),
    "lr1e-3_hsqrt": (LR3 + ["algo.value_transform=sqrt"], "lr 1e-3, the critic learns h(Q) (Pohlen et al. 2018)"),
    "lr1e-3_hsqrt_rscale10": (
        LR3 + ["algo.value_transform=sqrt", "algo.reward_scale=10.0"],
        "lr 1e-3, h(Q) on rewards x10 (a stronger spread near the goal)",
    ),
    "lr3e-3_hsqrt": (["algo.lr=0.003", "algo.value_transform=sqrt"], "lr 3e-3, h(Q)"),
    "lr1e-3_hsqrt_h128": (LR3 + ["algo.value_transform=sqrt", "scenario.hidden=128"], "lr 1e-3, h(Q), 2x128 MLPs"),
    "lr1e-3_hsqrt_unshared": (
        LR3 + ["algo.value_transform=sqrt", "scenario.env.shared_reward=false"],
        "lr 1e-3, h(Q), the 2017 unshared reward",
    ),
    "lr1e-3_hsqrt_rscale100": (
        LR3 + ["algo.value_transform=sqrt", "algo.reward_scale=100.0"],
        "lr 1e-3, h(Q) on rewards x100",
    ),
    "lr1e-3_hsqrt_tau0.05": (LR3 + ["algo.value_transform=sqrt", "algo.tau=0.05"], "lr 1e-3, h(Q), tau 0.05"),
    "lr1e-3_hsqrt_znorm": (
        LR3 + ["algo.value_transform=sqrt", "algo.reward_norm=buffer"],
        "lr 1e-3, h(Q) of replay-z-scored rewards",
    ),
    "hsqrt10_lr2e-3": (H10 + ["algo.lr=0.002"], "h(Q) on rewards x10, lr 2e-3"),
    "hsqrt10_lr3e-3": (H10 + ["algo.lr=0.003"], "h(Q) on rewards x10, lr 3e-3"),
    "hsqrt10_lr5e-3": (H10 + ["algo.lr=0.005"], "h(Q) on rewards x10, lr 5e-3"),
    "hsqrt10_lr1e-2": (H10, "h(Q) on rewards x10 at openai's lr 1e-2"),
    "hsqrt10_unshared": (
        LR3 + H10 + ["scenario.env.shared_reward=false"],
        "lr 1e-3, h(Q) on rewards x10, the 2017 unshared reward (-d^2 each)",
    ),
    "hsqrt10_h128": (LR3 + H10 + ["scenario.hidden=128"], "lr 1e-3, h(Q) on rewards x10, 2x128 MLPs"),
    "hsqrt10_updates2x": (
        LR3 + H10 + ["update_every=50"],
        "lr 1e-3, h(Q) on rewards x10, a round every 50 transitions",
    ),
    "hsqrt10_tau0.03": (LR3 + H10 + ["algo.tau=0.03"], "lr 1e-3, h(Q) on rewards x10, tau 0.03"),
    "hsqrt10_rscale3": (LR3 + ["algo.value_transform=sqrt", "algo.reward_scale=3.0"], "lr 1e-3, h(Q) on rewards x3"),
    "tuned": (["algo=tuned"], "the preset `algo=tuned` (conf/algo/tuned.yaml)"),
    "ddpg_tuned": (["algo=tuned", "good=ddpg"], "DDPG under the preset `algo=tuned`"),
    "lr1e-3_noreg": (LR3 + ["algo.logit_reg=0.0"], "lr 1e-3, no logit regulariser"),
    "dqn": (["good=dqn"], "independent DQN, the paper's first baseline (conf/algo/dqn.yaml: epsilon-greedy 1 -> 0.05)"),
    # the on-policy baselines (conf/algo/<name>.yaml); num_envs = the batch, which does not change what is learned
    "actor_critic": (
        ["good=actor_critic", "episodes=24576", "num_envs=1024"],
        "Actor-Critic, one-step TD advantage, a batch of 1024 episodes per update (24 updates in the "
        "24,576 episodes that hold whole batches)",
    ),
    "trpo": (
        ["good=trpo", "num_envs=50"],
        "first-order TRPO (adaptive KL penalty, 10 epochs), a batch of 50 episodes (500 updates)",
    ),
    "reinforce": (
        ["good=reinforce", "episodes=24576", "num_envs=1024"],
        "REINFORCE, Monte-Carlo returns without baseline, a batch of 1024 episodes (24 updates)",
    ),
    "actor_critic_b40": (
        ["good=actor_critic", "algo.batch_episodes=40", "num_envs=40"],
        "Actor-Critic, the other reading of the appendix's batch: about 1024 transitions (40 "
        "episodes = 1,000; 625 updates)",
    ),
    "reinforce_b40": (
        ["good=reinforce", "algo.batch_episodes=40", "num_envs=40"],
        "REINFORCE, a batch of 40 episodes (about 1024 transitions; 625 updates)",
    ),
    "trpo_b2": (
        ["good=trpo", "algo.batch_episodes=2", "num_envs=2"],
        "first-order TRPO, the other reading of its batch: 50 transitions (2 episodes; 12,500 updates)",
    ),
    # why Actor-Critic fails (table1_baselines.py's ablation): its step size and its entropy
    "actor_critic_lr1e-3": (
        ["good=actor_critic", "episodes=24576", "num_envs=1024", "algo.lr=0.001"],
        "Actor-Critic, batch 1024 episodes, lr 1e-3",
    ),
    "actor_critic_norm_ent": (
        [
            "good=actor_critic",
            "episodes=24576",
            "num_envs=1024",
            "algo.normalize_advantage=true",
            "algo.entropy_coef=0.01",
        ],
        "Actor-Critic, batch 1024 episodes, normalised advantages and an entropy bonus 0.01",
    ),
    "actor_critic_b40_lr1e-3": (
        ["good=actor_critic", "algo.batch_episodes=40", "num_envs=40", "algo.lr=0.001"],
        "Actor-Critic, batch 40 episodes, lr 1e-3",
    ),
}


DIAGNOSED = ("faithful", "lr1e-3", "lr1e-3_hsqrt", "lr1e-3_hsqrt_rscale10", "tuned")  # rows table1_diagnose.py explains


def lever_dir(runs: pathlib.Path, name: str) -> pathlib.Path:
    """A lever's run directory under `runs`."""
    return runs / name


EVAL_ACTIONS = ("stochastic", "deterministic", "softmax")


def is_done(runs, name) -> bool:
    """Whether the lever's run directory holds every evaluation."""
    return all((lever_dir(runs, name) / f"eval_{a}.json").exists() for a in EVAL_ACTIONS)


def committed() -> dict:
    """{lever: summary} of the committed RESULTS/table1_study.json ({} without one): the levers whose run
    directories are gone."""
    path = RESULTS / "table1_study.json"
    return json.loads(path.read_text())["levers"] if path.exists() else {}


def train_args(name: str) -> list:
    """The trainer's arguments of lever `name` (without run_dir=): BASE, the lever's overrides and, for a MADDPG or
    DDPG lever that selects no preset, `algo=maddpg` (`runner.explicit_algo`: it keeps its configuration when
    conf/train.yaml's default preset changes). The other learners' levers take their family's preset."""
    args = BASE + LEVERS[name][0]
    return args + runner.explicit_algo(args)


def run_lever(runs: pathlib.Path, name: str) -> None:
    """Train (unless trained) and evaluate (what is missing) one lever in fresh processes, with this checkout's code."""
    train_and_evaluate(
        lever_dir(runs, name), train_args(name), runner.evaluations(EVAL_ACTIONS, EVAL_EPISODES, EVAL_SEED)
    )
    print(f"[{name}] finished", flush=True)


# ------------------------------------------------------------------------------------------------
# Report: one lever's summary and learning curve (the tables and figures: table1_report.py)
# ------------------------------------------------------------------------------------------------
METRICS = ("target_reach_pct", "avg_dist", "avg_dist_sq", "episode_dist_sq", "final_speed", "goal_nearest_pct")


def lever_summary(runs, name) -> dict:
    """A finished lever's config, provenance, every seed's metrics with mean and interval per action mode, its
    training time and success rate; from the committed table1_study.json where its run directory is gone."""
    d = lever_dir(runs, name)
    if not is_done(runs, name):
        return committed()[name]
    out = {
        "name": name,
        "overrides": LEVERS[name][0],
        "description": LEVERS[name][1],
        "config": json.loads((d / "config.json").read_text()),
        "provenance": json.loads((d / "provenance.json").read_text()) if (d / "provenance.json").exists() else None,
    }
    for actions in EVAL_ACTIONS:
        ev = json.loads((d / f"eval_{actions}.json").read_text())
        out[actions] = runner.seed_block(ev["per_seed"], lambda k: k in METRICS or k.startswith("reach_pct@"))
    out["train_loop_s"] = loop_seconds(runs, name)
    det = out["deterministic"]["target_reach_pct"]["per_seed"]
    out["success_rate_pct"] = 100.0 * float(np.mean(np.asarray(det) > 50.0))  # seeds reaching in most episodes
    return out


def loop_seconds(runs, name) -> float:
    """Seconds the training iterations took (all seeds together), from the logged env-steps/s."""
    from jaxmarl_pe.logger import read_metrics

    rows = next(iter(read_metrics(lever_dir(runs, name)).values()))
    episodes = np.diff([0] + [r["episode"] for r in rows])  # each iteration's episodes (on-policy: whole batches)
    return float(sum(SEEDS * 25 * n / r["sps"] for n, r in zip(episodes, rows)))


def learning_curve(runs, name):
    """(episodes [T], the logged episode distance `episode/dist` per seed [S, T], the listener's episode return per
    seed [S, T]) from the training logs."""
    from jaxmarl_pe.logger import read_metrics

    rows = read_metrics(lever_dir(runs, name))
    seeds = sorted(rows)
    episodes = np.asarray([r["episode"] for r in rows[seeds[0]]])
    dist = np.asarray([[r["episode/dist"] for r in rows[s]] for s in seeds])
    reward = np.asarray([[r["episode/reward/listener_0"] for r in rows[s]] for s in seeds])
    return episodes, dist, reward


def main(argv=None) -> int:
    """The command line: all, run, queue, report or list."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("action", choices=["all", "run", "queue", "report", "list"])
    parser.add_argument("--only", default="", help="comma-separated lever names (default: all)")
    parser.add_argument("--runs", default=str(ROOT / "runs" / "table1_study"))
    args = parser.parse_args(argv)
    from experiments.table1_report import report  # it imports this module

    names = [] if args.action == "queue" else [n for n in args.only.split(",") if n] or list(LEVERS)
    bad = [n for n in names if n not in LEVERS]
    if bad:
        print(f"error: unknown lever(s) {bad}; valid: {list(LEVERS)}", file=sys.stderr)
        return 2
    runs = pathlib.Path(args.runs)
    if args.action == "list":
        for n in names:
            print(f"{n}: {LEVERS[n][1]} :: {' '.join(train_args(n)[len(BASE) :])}")
    elif args.action == "queue":  # run the first unfinished lever named in a file, re-read after each lever
        return runner.run_queue(
            pathlib.Path(args.only),
            lambda n: is_done(runs, n),
            lambda n: runner.worker("table1_study", "run", "--only", n, "--runs", runs),
        )
    elif args.action == "all":  # every lever, the report, and the near-goal diagnosis of the key rows
        for n in names:
            run_lever(runs, n)
        report(runs, runner.command_line("table1_study", argv))
        subprocess.run(
            runner.worker("table1_diagnose", *[lever_dir(runs, n) for n in DIAGNOSED if is_done(runs, n)]),
            check=True,
            cwd=ROOT,
            env=runner.child_env(),
        )
    elif args.action == "run":
        failed = []
        for n in names:
            try:
                run_lever(runs, n)
            except subprocess.CalledProcessError as err:  # keep going; the lever stays unfinished
                print(f"[{n}] FAILED: {err}", flush=True)
                failed.append(n)
        if failed:
            print(f"failed levers: {failed}", file=sys.stderr)
            return 1
    else:
        report(runs, runner.command_line("table1_study", argv))
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
