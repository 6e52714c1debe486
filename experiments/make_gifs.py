"""The committed example GIFs of trained policies (experiments/results/gifs/), from one command.

    python -m experiments.make_gifs [--runs /tmp/render_runs] [--only sl_faithful,spread] [--train-only]

Each example trains one seed (training seed 0) with `python -m jaxmarl_pe.train` (the paper's protocol,
25,000 episodes; `runner.train_and_evaluate` skips a run that is already trained), then renders two
evaluation episodes with `python -m jaxmarl_pe.render run=<dir> episodes=2 size=300` (evaluation keys come
from `seed=12345`, the evaluator's stream, apart from training's). Writes `<name>_seed0.gif` (one training seed)
and, beside them, `make_gifs.json` with the command, each run's resolved config, its training provenance and the commit.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys

from experiments.runner import OPENAI_RECIPE, ROOT, child_env, train_and_evaluate
from jaxmarl_pe.atomic import write_json_atomic

OUT = ROOT / "experiments" / "results" / "gifs"
BASE = ["seed=0", "num_seeds=1", "devices=1", "progress=false", "tensorboard=false", "save_buffer=false"]
# name -> jaxmarl_pe.train overrides; each names its preset (`algo=`), so that a change of conf/train.yaml's default
# preset leaves the runs as they are
EXAMPLES = {
    "speaker_listener_faithful": ["scenario=simple_speaker_listener", OPENAI_RECIPE],
    "speaker_listener_tuned": ["scenario=simple_speaker_listener", "algo=tuned"],
    "spread": ["scenario=simple_spread", OPENAI_RECIPE],
    "tag": ["scenario=simple_tag", OPENAI_RECIPE],
}
RENDER = ["episodes=2", "size=300", "seed=12345", "actions=stochastic"]


def git_commit() -> dict:
    """{"commit": HEAD, "dirty_code": whether src/ or experiments/*.py differ from it} of this checkout."""
    run = lambda *a: subprocess.run(["git", *a], capture_output=True, text=True, cwd=ROOT).stdout.strip()  # noqa: E731
    return {
        "commit": run("rev-parse", "HEAD"),
        "dirty_code": bool(run("status", "--porcelain", "--", "src", "experiments/*.py")),
    }


def render_run(run_dir: pathlib.Path, out: pathlib.Path) -> list[str]:
    """Render a trained run into `out` (one GIF per training seed); returns the render command's arguments."""
    args = [f"run={run_dir}", f"out={out}"] + RENDER
    env = child_env()
    subprocess.run([sys.executable, "-m", "jaxmarl_pe.render"] + args, check=True, env=env, cwd=ROOT)
    return args


def main(argv=None) -> int:
    """Train what is missing, render every example, write the provenance JSON."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", default="/tmp/render_runs", help="where the training runs live")
    parser.add_argument("--only", default=",".join(EXAMPLES), help="comma-separated example names")
    parser.add_argument("--train-only", action="store_true", help="train, do not render")
    opts = parser.parse_args(argv)
    names = opts.only.split(",")
    unknown = [n for n in names if n not in EXAMPLES]
    if unknown:
        print(f"error: unknown examples {unknown}; valid: {list(EXAMPLES)}", file=sys.stderr)
        return 2
    runs = pathlib.Path(opts.runs)
    for name in names:
        train_and_evaluate(runs / name, BASE + EXAMPLES[name], evals={})
    if opts.train_only:
        return 0
    OUT.mkdir(parents=True, exist_ok=True)
    record_path = OUT / "make_gifs.json"
    earlier = json.loads(record_path.read_text())["examples"] if record_path.exists() else {}
    record = {"examples": earlier}  # examples not rendered now keep their entries
    for name in names:
        d = runs / name
        args = render_run(d, OUT / f"{name}.gif")
        record["examples"][name] = {
            "gif": f"{name}_seed0.gif",
            "train_command": " ".join(["python -m jaxmarl_pe.train"] + BASE + EXAMPLES[name]),
            "render_command": " ".join(["python -m jaxmarl_pe.render"] + args).replace(str(d), "<run dir>"),
            "config": json.loads((d / "config.json").read_text()),
            "provenance": json.loads((d / "provenance.json").read_text()),
        }
    record.update(
        command="python -m experiments.make_gifs " + " ".join(argv if argv is not None else sys.argv[1:]),
        **git_commit(),
    )
    write_json_atomic(record_path, record)
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
