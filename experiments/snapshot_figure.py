"""The paper's Fig. `fig:disp`: MADDPG (left) beside DDPG (right) at t = 0, 5 and 25, on cooperative
communication (simple_speaker_listener, top: the faithful learner, then the Table 1 preset `algo=tuned`, with
which MADDPG learns the task within the paper's budget) and physical deception (simple_adversary, bottom).

    python -m experiments.snapshot_figure [--runs /tmp/render_runs] [--episode 0] [--seed 12345]

Trains what is missing (one seed each, training seed 0, the paper's protocol of 25,000 episodes, faithful
learner but for the preset row; in deception both teams use the same algorithm), then plays each run's last
checkpoint with the evaluator's keys (`evaluate.eval_keys(seed, 1)`, seed 12345 as `jaxmarl_pe.evaluate`, not a training
seed) and stochastic actions. A column pair shares one evaluation key, so MADDPG and DDPG start from the
same state. Writes experiments/results/snapshot_fig_disp.png and snapshot_fig_disp.json (command, configs,
training provenance, commit).
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

from experiments.make_gifs import BASE, git_commit
from experiments.runner import OPENAI_RECIPE, ROOT, train_and_evaluate
from jaxmarl_pe.atomic import savefig_atomic, write_json_atomic

OUT = ROOT / "experiments" / "results"
TIMES = (0, 5, 25)
# row label -> {algorithm: (run name, jaxmarl_pe.train overrides)}; each names its preset (`algo=`), so that a change
# of conf/train.yaml's default preset leaves the runs as they are
ROWS = {
    "cooperative communication\nfaithful": {
        "MADDPG": ("speaker_listener_faithful", ["scenario=simple_speaker_listener", OPENAI_RECIPE]),
        "DDPG": ("speaker_listener_ddpg", ["scenario=simple_speaker_listener", OPENAI_RECIPE, "good=ddpg"]),
    },
    "cooperative communication\nTable 1 preset (algo=tuned)": {
        "MADDPG": ("speaker_listener_tuned", ["scenario=simple_speaker_listener", "algo=tuned"]),
        "DDPG": ("speaker_listener_tuned_ddpg", ["scenario=simple_speaker_listener", "algo=tuned", "good=ddpg"]),
    },
    "physical deception": {
        "MADDPG": ("adversary_maddpg", ["scenario=simple_adversary", OPENAI_RECIPE]),
        "DDPG": ("adversary_ddpg", ["scenario=simple_adversary", OPENAI_RECIPE, "good=ddpg", "adversary=ddpg"]),
    },
}


def figure(snapshots: dict, path: pathlib.Path) -> None:
    """snapshots: {row label: {algorithm: [len(TIMES)] frames uint8 [H, W, 3]}} -> a PNG grid at `path`."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    algos = list(next(iter(snapshots.values())))
    fig, axes = plt.subplots(
        len(snapshots),
        len(algos) * len(TIMES),
        figsize=(2.2 * len(algos) * len(TIMES), 2.4 * len(snapshots)),
        squeeze=False,
    )
    for r, (row, by_algo) in enumerate(snapshots.items()):
        for a, algo in enumerate(algos):
            for j, t in enumerate(TIMES):
                ax = axes[r, a * len(TIMES) + j]
                ax.imshow(by_algo[algo][j])
                ax.set_xticks([]), ax.set_yticks([])
                ax.set_title(f"{algo}, t = {t}", fontsize=9)
        axes[r, 0].set_ylabel(row, fontsize=10)
    fig.tight_layout()
    savefig_atomic(fig, path, dpi=110)
    plt.close(fig)


def main(argv=None) -> int:
    """Train what is missing, draw the snapshots, write the PNG and its provenance JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="/tmp/render_runs", help="where the training runs live")
    parser.add_argument("--episode", type=int, default=0, help="which evaluation episode to show")
    parser.add_argument("--seed", type=int, default=12345, help="evaluation seed (the evaluator's default)")
    parser.add_argument("--size", type=int, default=300, help="frame side in pixels")
    parser.add_argument("--train-only", action="store_true")
    opts = parser.parse_args(argv)
    runs = pathlib.Path(opts.runs)
    for by_algo in ROWS.values():
        for name, overrides in by_algo.values():
            train_and_evaluate(runs / name, BASE + overrides, evals={})
    if opts.train_only:
        return 0
    import jax

    from jaxmarl_pe.render import frame
    from jaxmarl_pe.render.episodes import play_run

    snapshots, record = {}, {"runs": {}}
    for row, by_algo in ROWS.items():
        snapshots[row] = {}
        for algo, (name, overrides) in by_algo.items():
            d = runs / name
            _, env, states = play_run(d, episodes=opts.episode + 1, seed=opts.seed, actions="stochastic")
            pick = lambda t: jax.tree.map(lambda x: x[0, t, opts.episode], states)  # noqa: E731,B023
            snapshots[row][algo] = [frame(env, pick(t), size=opts.size) for t in TIMES]
            record["runs"][f"{row.replace(chr(10), ', ')} / {algo}"] = {
                "train_command": " ".join(["python -m jaxmarl_pe.train"] + BASE + overrides),
                "config": json.loads((d / "config.json").read_text()),
                "provenance": json.loads((d / "provenance.json").read_text()),
            }
    png = OUT / "snapshot_fig_disp.png"
    figure(snapshots, png)
    record.update(
        command="python -m experiments.snapshot_figure " + " ".join(argv if argv is not None else sys.argv[1:]),
        png=png.name,
        times=list(TIMES),
        eval_seed=opts.seed,
        episode=opts.episode,
        actions="stochastic",
        **git_commit(),
    )
    write_json_atomic(OUT / "snapshot_fig_disp.json", record)
    print(f"wrote {png}")
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
