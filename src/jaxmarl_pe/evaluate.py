"""Evaluate a trained run: `python -m jaxmarl_pe.evaluate run=<dir> episodes=1000 [actions=stochastic|deterministic]`.

Cross-play: `adversary_run=<dir2>` plays run's good team against dir2's adversaries (same scenario; seed k with
seed k), written to `<dir>/eval_vs_<dir2 name>.json` unless out= names another file (Table 6).

Loads the run's last checkpoint, plays `episodes` fresh episodes per seed (all in parallel, one
jitted scan of 25 steps), and prints and saves `<dir>/eval.json` with the scenario's paper metrics
per seed and their mean over seeds, and `<dir>/eval_seeds.png` (for out=<name>.json: <name>_seeds.png),
one panel per headline metric with a point per seed, the mean and its 95% bootstrap interval. It also
draws `<dir>/learning_curve.png` from the run's metrics if training left none. Actions are stochastic by
default, as openai/maddpg's `--benchmark` evaluates its policies (Gumbel-softmax samples);
`actions=deterministic` executes the one-hot argmax of each chunk instead, and `actions=softmax` softmax(logits)
per chunk (openai's `mode()` of its soft categorical: a smooth, noiseless action).

The headline metrics are each scenario's own: its module (`envs/scenarios/<name>.py`) declares them in
`spec.summary` and defines every one in `spec.definitions` (`envs.spec.Spec`; the paper does not give its
thresholds, the scenarios use the entities' touching radii); `jaxmarl_pe.envs.scenario_spec(name).definitions`
lists one scenario's.
Every raw per-step metric is also saved as its episode mean (`raw/<name>`).
"""

from __future__ import annotations

import json
import pathlib
import sys

import jax
import numpy as np

from jaxmarl_pe import runtime
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic
from jaxmarl_pe.cli import ExitStatus, parse_pairs
from jaxmarl_pe.play import (  # noqa: F401  (re-exported: the rollouts' names, as before the split)
    by_sub_policy,
    draw_index,
    ensemble_policy,
    eval_keys,
    make_cross_rollout,
    make_play,
    make_rollout,
    summarize,
)
from jaxmarl_pe.stats import bootstrap_ci

ACTIONS = {"stochastic": False, "deterministic": True, "softmax": "softmax"}  # name -> MADDPG.act(deterministic=)


def headline_metrics(summary: dict) -> list[str]:
    """The names to plot per seed: every summary metric but the raw episode means (`raw/...`) and the
    per-threshold copies (`...@r`)."""
    return [k for k in summary if not k.startswith("raw/") and "@" not in k]


def plot_seeds(result: dict, path) -> pathlib.Path:
    """One panel per headline metric of an evaluation `result` (evaluate's JSON): a point per training seed,
    the mean over seeds and its 95% bootstrap interval. Writes the PNG atomically; returns its path."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    seeds = list(result["per_seed"])
    names = headline_metrics(result["per_seed"][seeds[0]])
    cols = min(4, len(names))
    rows = -(-len(names) // cols)
    fig = Figure(figsize=(3.2 * cols, 2.6 * rows), layout="constrained")
    FigureCanvasAgg(fig)
    axes = fig.subplots(rows, cols, squeeze=False).ravel()
    for ax in axes[len(names) :]:
        ax.set_axis_off()
    spread = np.linspace(-0.15, 0.15, len(seeds)) if len(seeds) > 1 else np.zeros(1)
    for ax, name in zip(axes, names):
        values = np.array([result["per_seed"][s][name] for s in seeds], float)
        low, high = bootstrap_ci(values)
        mean = float(values.mean())
        ax.scatter(spread, values, s=14, color="C0", alpha=0.7, label="seed")
        ax.errorbar(
            [0.45],
            [mean],
            yerr=[[mean - low], [high - mean]],
            fmt="o",
            color="C3",
            capsize=4,
            label="mean, 95% bootstrap CI",
        )
        ax.set_xlim(-0.5, 0.8)
        ax.set_xticks([])
        ax.set_title(name, fontsize=9)
        ax.grid(alpha=0.3, axis="y")
    axes[0].legend(fontsize="x-small", loc="best")
    fig.suptitle(
        f"{result['scenario']} ({result['variant']}, good={result['good']}, adversary={result['adversary']}):"
        f" {len(seeds)} seeds x {result['episodes']} episodes, actions={result['actions']}",
        fontsize=10,
    )
    return savefig_atomic(fig, path, dpi=90, format="png")


def ensure_learning_curve(run_dir, config) -> pathlib.Path | None:
    """<run_dir>/learning_curve.png, which training writes when it closes its logger; drawn again from the
    run's metrics when it is missing (None when the run logged no metrics). Writes nothing else."""
    from jaxmarl_pe.logger import plot_metrics, read_metrics

    path = pathlib.Path(run_dir) / "learning_curve.png"
    if path.exists():
        return path
    if not (pathlib.Path(run_dir) / "metrics").is_dir() or not any(read_metrics(run_dir).values()):
        return None
    return plot_metrics(run_dir, [config.seed + k for k in range(config.num_seeds)], path)


def load_run(run_dir, buffer: bool = False, checkpoints: str = "checkpoints"):
    """(config, Train, runner state with leading [num_seeds] axis, checkpoint meta) of a run's last checkpoint.

    The replay buffer is read only when `buffer` (and the run saved one); otherwise the learner's replay
    (`runner.learners.replay`) is None and the read skips it, so loading a policy costs no replay memory.
    checkpoints: the folder of run_dir that holds the checkpoints (`jaxmarl_pe.prune` reads the old ones of a swap).
    ValueError when run_dir is not a run.
    """
    from jaxmarl_pe.checkpoint import Checkpointer
    from jaxmarl_pe.config import from_dict
    from jaxmarl_pe.train import REPLAY, checkpoint_state, legacy_path, make_train, seed_keys

    run_dir = pathlib.Path(run_dir)
    cfg_path = run_dir / "config.json"
    if not cfg_path.exists():
        raise ValueError(f"run={str(run_dir)!r} has no config.json (not a run directory)")
    config = from_dict(json.loads(cfg_path.read_text()))
    tr = make_train(config)
    ckpt = Checkpointer(run_dir / checkpoints)
    try:
        if ckpt.latest_step() is None:
            raise ValueError(f"run={str(run_dir)!r} has no checkpoint")
        target = checkpoint_state(jax.eval_shape(jax.vmap(tr.init), seed_keys(config)), config.save_buffer and buffer)
        # none saved: nothing to skip; a run of an earlier layout loads through legacy_path
        runner, meta = ckpt.restore(target, skip=() if buffer else (REPLAY,), legacy=legacy_path)
    finally:
        ckpt.close()
    return config, tr, runner, meta


def require_single_maddpg(tr, config, key: str, run_dir, what: str) -> None:
    """ValueError naming `key=run_dir` unless the run is MADDPG / DDPG with single policies (what `what` reads)."""
    from jaxmarl_pe.algos.maddpg import MADDPG

    if not isinstance(tr.learner, MADDPG):
        raise ValueError(
            f"{key}={str(run_dir)!r} was trained by {type(tr.learner).__name__}; "
            f"{what} takes MADDPG / DDPG runs (their actors) only"
        )
    if tr.learner.ensembles:
        raise ValueError(
            f"{key}={str(run_dir)!r} holds policy ensembles (good_ensemble={config.good_ensemble}, "
            f"adversary_ensemble={config.adversary_ensemble}); {what} takes single-policy runs only"
        )


def score(config, tr, learners, episodes: int = 1000, actions: str = "stochastic", seed: int = 12345) -> dict:
    """{str(training seed): the scenario's summary metrics and each agent's mean episode return `reward/<agent>`}
    of `learners` (any learners of `tr`, with a leading [config.num_seeds] axis: a checkpoint's, or a run's
    untrained networks `jax.vmap(tr.init_learners)(train.seed_keys(config))`), `episodes` fresh episodes per seed
    with evaluation keys `eval_keys(seed, num_seeds)`: what `evaluate` writes per seed."""
    rollout = jax.jit(jax.vmap(make_rollout(tr, episodes, ACTIONS[actions])))
    metrics, rewards = jax.device_get(rollout(learners, eval_keys(seed, config.num_seeds)))
    return {
        str(config.seed + k): seed_summary(config.scenario, tr.env.agents, metrics, rewards, k)
        for k in range(config.num_seeds)
    }


def seed_summary(scenario: str, agents, metrics: dict, rewards, k: int) -> dict:
    """Seed k's summary of a vmapped rollout: the scenario's metrics (`summarize`) and each agent's mean episode
    return `reward/<agent>`. metrics: {name: [S, T, E, ...]}; rewards: [S, T, E, num_agents], host arrays."""
    s = summarize(scenario, {n: np.asarray(v[k]) for n, v in metrics.items()})
    ret = np.asarray(rewards[k]).sum(0).mean(0)  # mean episode return per agent
    s.update({f"reward/{a}": float(ret[i]) for i, a in enumerate(agents)})
    return s


def evaluate(
    run_dir, episodes: int = 1000, actions: str = "stochastic", seed: int = 12345, out: str = "eval.json"
) -> dict:
    """Evaluate the last checkpoint of `run_dir`; writes `<run_dir>/<out>` and returns its contents.

    Evaluation keys are fold_in(key(seed), s) for training seed s: a stream apart from training's key(s).
    """
    if actions not in ACTIONS:
        raise ValueError(f"actions={actions!r} is not one of {list(ACTIONS)}")
    if episodes < 1:
        raise ValueError(f"episodes={episodes} must be >= 1")
    if not out.endswith(".json") or "/" in out:
        raise ValueError(f"out={out!r} must be a file name ending in .json (written inside the run directory)")
    run_dir = pathlib.Path(run_dir)
    config, tr, runner, meta = load_run(run_dir)
    per_seed = score(config, tr, runner.learners, episodes, actions, seed)
    mean = {name: float(np.mean([s[name] for s in per_seed.values()])) for name in next(iter(per_seed.values()))}
    result = {
        "scenario": config.scenario,
        "variant": config.variant,
        "good": config.good,
        "adversary": config.adversary,
        "good_ensemble": config.good_ensemble,
        "adversary_ensemble": config.adversary_ensemble,
        "episodes": episodes,
        "actions": actions,
        "checkpoint_episode": meta["episode"],
        "per_seed": per_seed,
        "mean": mean,
    }
    result["eval_seed"] = seed
    write_json_atomic(run_dir / out, result)
    plot_seeds(result, run_dir / (out[: -len(".json")] + "_seeds.png"))
    ensure_learning_curve(run_dir, config)
    return result


def cross_play(good_run, adversary_run, episodes: int = 1000, actions: str = "stochastic", seed: int = 12345) -> dict:
    """The good team of `good_run` against the adversary team of `adversary_run` (Table 6: single against
    ensemble policies). Seed k of one is paired with seed k of the other, over min(num_seeds) pairs.

    Returns {"per_seed": {"<good seed>/<adversary seed>": summary}, "mean": {...}, ...}; writes nothing. A team
    that holds an ensemble also gets its sub-policies' own scores in each seed's summary:
    `by_sub_policy/<team>` = {"<k>": {metric: float, "episodes": n}} over the episodes that drew sub-policy k.
    ValueError when the runs differ in scenario, variant or env arguments.
    """
    if actions not in ACTIONS:
        raise ValueError(f"actions={actions!r} is not one of {list(ACTIONS)}")
    cfg_g, tr_g, run_g, meta_g = load_run(good_run)
    cfg_a, tr_a, run_a, meta_a = load_run(adversary_run)
    for name in ("scenario", "variant", "env"):
        if getattr(cfg_g, name) != getattr(cfg_a, name):
            raise ValueError(
                f"cross-play needs the same {name}: {getattr(cfg_g, name)!r} in {good_run}, "
                f"{getattr(cfg_a, name)!r} in {adversary_run}"
            )
    n = min(cfg_g.num_seeds, cfg_a.num_seeds)
    first = lambda tree: jax.tree.map(lambda x: x[:n], tree)  # noqa: E731
    rollout = jax.jit(jax.vmap(make_cross_rollout(tr_g, tr_a, episodes, ACTIONS[actions])))
    metrics, rewards, (draws_g, draws_a) = jax.device_get(
        rollout(first(run_g.learners), first(run_a.learners), eval_keys(seed, n))
    )
    per_seed = {}
    for k in range(n):
        m = {name: np.asarray(v[k]) for name, v in metrics.items()}
        out = seed_summary(cfg_g.scenario, tr_g.env.agents, metrics, rewards, k)
        for team, draws, size in (
            ("good", draws_g, cfg_g.good_ensemble),
            ("adversary", draws_a, cfg_a.adversary_ensemble),
        ):
            if draws is not None and size > 1:  # each sub-policy's own score, from the same episodes
                out[f"by_sub_policy/{team}"] = by_sub_policy(
                    cfg_g.scenario, m, [d[k] for d in draws], tr_g.env.groups, team, size
                )
        per_seed[f"{cfg_g.seed + k}/{cfg_a.seed + k}"] = out
    mean = {
        name: float(np.mean([s[name] for s in per_seed.values()]))
        for name in next(iter(per_seed.values()))
        if not name.startswith("by_sub_policy/")
    }
    return {
        "scenario": cfg_g.scenario,
        "good_run": str(good_run),
        "adversary_run": str(adversary_run),
        "good": cfg_g.good,
        "adversary": cfg_a.adversary,
        "good_ensemble": cfg_g.good_ensemble,
        "adversary_ensemble": cfg_a.adversary_ensemble,
        "episodes": episodes,
        "actions": actions,
        "checkpoint_episode": [meta_g["episode"], meta_a["episode"]],
        "eval_seed": seed,
        "per_seed": per_seed,
        "mean": mean,
    }


def parse_options(argv: list[str]) -> dict:
    """CLI words `key=value` -> {run, episodes (int), actions, seed (int), out}, checked as far as can be without
    loading the run (its config.json must exist); ValueError naming the bad value and the valid choices."""
    opts = {
        "run": None,
        "episodes": "1000",
        "actions": "stochastic",
        "seed": "12345",
        "out": None,
        "adversary_run": None,
    }
    pairs, bad = parse_pairs(argv, opts)
    if bad:
        raise ValueError(f"bad argument {bad[0]!r}; valid: {[f'{k}=...' for k in opts]}")
    opts.update(pairs)
    if opts["run"] is None:
        raise ValueError("run=<run directory> is required")
    if opts["out"] is None:  # cross-play (adversary_run=) never overwrites the run's own eval.json
        opts["out"] = (
            "eval.json"
            if opts["adversary_run"] is None
            else f"eval_vs_{pathlib.Path(opts['adversary_run']).resolve().name}.json"
        )
    if opts["adversary_run"] is not None and not (pathlib.Path(opts["adversary_run"]) / "config.json").is_file():
        raise ValueError(f"adversary_run={opts['adversary_run']!r} has no config.json (not a run directory)")
    for key, low in (("episodes", 1), ("seed", 0)):
        try:
            opts[key] = int(opts[key])
        except ValueError:
            raise ValueError(f"{key}={opts[key]!r} is not an integer >= {low}") from None
        if opts[key] < low:
            raise ValueError(f"{key}={opts[key]} must be >= {low}")
    if opts["actions"] not in ACTIONS:
        raise ValueError(f"actions={opts['actions']!r} is not one of {list(ACTIONS)}")
    if not opts["out"].endswith(".json") or "/" in opts["out"]:
        raise ValueError(f"out={opts['out']!r} must be a file name ending in .json (written inside the run directory)")
    if not (pathlib.Path(opts["run"]) / "config.json").is_file():
        raise ValueError(f"run={opts['run']!r} has no config.json (not a run directory)")
    return opts


def check(argv: list[str]) -> dict:
    """A dry run of the CLI words (tests/test_readme.py): `parse_options`, nothing loaded, compiled or written."""
    return parse_options(argv)


def main(argv=None) -> int:
    """CLI entry point; returns the exit status (`cli.ExitStatus`: BAD_INPUT on bad arguments, else OK)."""
    argv = sys.argv[1:] if argv is None else argv
    try:
        opts = parse_options(argv)
        if opts["adversary_run"] is None:
            result = evaluate(opts["run"], opts["episodes"], opts["actions"], opts["seed"], opts["out"])
        else:
            result = cross_play(opts["run"], opts["adversary_run"], opts["episodes"], opts["actions"], opts["seed"])
            write_json_atomic(pathlib.Path(opts["run"]) / opts["out"], result)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    print(json.dumps({"mean": result["mean"], "actions": result["actions"], "episodes": result["episodes"]}, indent=2))
    return ExitStatus.OK


if __name__ == "__main__":
    runtime.apply_defaults()  # the command line's XLA defaults, before any JAX computation (jaxmarl_pe.runtime)
    raise SystemExit(main())
