"""Peak memory of a training process around its checkpoints: background (`checkpoint_async=true`, the default) against
synchronous saves, and a resume.

Each case is a fresh process that runs `jaxmarl_pe.train.main` on the paper protocol of cooperative navigation with
3 seeds (buffer 1e6 each) for 2000 episodes, a checkpoint every 1000, and prints its own peak resident memory
(`VmHWM`: `ru_maxrss` would report the parent's peak instead where that is higher, as a child forked from
`python -m benchmarks.run` inherits it). Then the synchronous run is resumed to 3000 episodes, in a fresh process,
and its last checkpoint is loaded as an evaluation loads it (the policies only: the read skips the replay), and with
the replay. The replay is the largest part of the state, so a background save, which first copies the state, shows
about one more replay in the peak; a synchronous one does not. A resume reads into an abstract target, so it never
holds a fresh state beside the restored one, and it reads a batch of leaves at a time
(`checkpoint.RESTORE_BATCH_BYTES`): while orbax reads a leaf, that leaf is briefly in host memory too, so the resume
peaks at the state plus its largest leaf.
A section of `make bench` (`python -m benchmarks.run --only checkpoint_memory`).
Results: benchmarks/results/checkpoint_memory.{json,md}.

    python -m benchmarks.checkpoint_memory [--out DIR]

`run(tiny=True)` (`python -m benchmarks.run --tiny`, tests/test_benchmarks.py) runs the same five processes on
`simple` with TINY: 40 episodes (two checkpoints), resumed to 60.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import subprocess
import sys
import tempfile

from jaxmarl_pe.atomic import write_text_atomic

REPO = pathlib.Path(__file__).resolve().parents[1]
PEAK = """
def peak_gib():
    # this process's own peak resident memory in GiB (VmHWM; ru_maxrss also counts the parent's at the fork)
    try:
        for line in open("/proc/self/status"):
            if line.startswith("VmHWM:"):
                return int(line.split()[1]) / 2 ** 20
    except OSError:
        pass
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 2 ** 20
"""
CHILD = (
    PEAK
    + """
import json, sys
import jax
from jaxmarl_pe import runtime
runtime.apply_defaults()  # as `python -m jaxmarl_pe.train`
from jaxmarl_pe.cli import config_from_argv
from jaxmarl_pe.train import main, make_train, seed_keys
code = main(sys.argv[1:])
peak = peak_gib()
config = config_from_argv(sys.argv[1:])
state = jax.eval_shape(jax.vmap(make_train(config).init), seed_keys(config))
leaves = [x.size * x.dtype.itemsize / 2 ** 30 for x in jax.tree.leaves(state.learners.replay)]
print(json.dumps({"code": code, "peak_rss_gib": peak, "replay_gib": sum(leaves), "largest_leaf_gib": max(leaves)}))
"""
)
LOAD = (
    PEAK
    + """
import json, sys
import jax
from jaxmarl_pe import runtime
runtime.apply_defaults()  # as `python -m jaxmarl_pe.evaluate`
from jaxmarl_pe.evaluate import load_run
_, _, runner, _ = load_run(sys.argv[1], buffer=sys.argv[2] == "buffer")
peak = peak_gib()
replay = sum(x.size * x.dtype.itemsize for x in jax.tree.leaves(runner.learners.replay)) / 2 ** 30
print(json.dumps({"code": 0, "peak_rss_gib": peak, "replay_gib": replay}))
"""
)
# Both name openai's recipe (`algo=maddpg`): a change of conf/train.yaml's default preset leaves the cases as they are.
BASE = [
    "scenario=simple_spread",
    "algo=maddpg",
    "num_seeds=3",
    "devices=1",
    "log_every=1000",
    "checkpoint_every=1000",
    "progress=false",
    "tensorboard=false",
]
EPISODES = (2000, 3000)  # trained, then resumed to
TINY = [
    "scenario=simple",
    "algo=maddpg",
    "num_seeds=2",
    "devices=1",
    "log_every=20",
    "checkpoint_every=20",
    "progress=false",
    "tensorboard=false",
    "scenario.hidden=[8,8]",
    "batch_size=32",
    "buffer_size=1000",
    "warmup=100",
]
TINY_EPISODES = (40, 60)


def child(args: list, script: str = CHILD) -> dict:
    """Run one training (or `LOAD`) process; returns its printed record (RuntimeError with its stderr if it fails)."""
    done = subprocess.run([sys.executable, "-c", script, *args], capture_output=True, text=True, cwd=REPO)
    if done.returncode != 0:
        raise RuntimeError(f"checkpoint_memory child {args} failed: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def run(quick: bool = False, tiny: bool = False) -> dict:
    """The five cases (quick: 1 seed instead of 3; tiny: TINY, TINY_EPISODES); a JSON-able dict."""
    from benchmarks import machine_info

    base = TINY if tiny else [a if not (quick and a.startswith("num_seeds=")) else "num_seeds=1" for a in BASE]
    first, resumed = TINY_EPISODES if tiny else EPISODES
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        tmp = pathlib.Path(tmp)
        rows["background saves (default)"] = child(base + [f"episodes={first}", f"run_dir={tmp / 'async'}"])
        rows["synchronous saves"] = child(
            base + [f"episodes={first}", "checkpoint_async=false", f"run_dir={tmp / 'sync'}"]
        )
        rows["resume of the synchronous run"] = child([f"resume={tmp / 'sync'}", f"episodes={resumed}"])
        rows["evaluation load (`evaluate.load_run`: the policies, the replay skipped)"] = child(
            [str(tmp / "sync"), "policies"], LOAD
        )
        rows["the same load with the replay (`load_run(buffer=True)`)"] = child([str(tmp / "sync"), "buffer"], LOAD)
    return {"meta": machine_info(), "config": base, "episodes": [first, resumed], "tiny": tiny, "rows": rows}


def markdown(result: dict) -> str:
    """The report of `run`'s result."""
    leaf = max(r.get("largest_leaf_gib", 0.0) for r in result["rows"].values())
    first, resumed = result.get("episodes", EPISODES)
    lines = [
        "## Peak memory around checkpoints",
        "",
        f"{result['meta']['date']}, jax {result['meta']['jax']} (`python -m benchmarks.checkpoint_memory`). "
        f"`python -m jaxmarl_pe.train {' '.join(result['config'])}`, {first} episodes (two checkpoints), each "
        f"case a fresh process; then the synchronous run resumed to {resumed} episodes. The resume's extra is "
        "transient: "
        "orbax reads each leaf into host memory before it is placed, a batch at a time (the largest replay leaf "
        f"here is {leaf:.2f} GiB). The two loads read the resumed run's last checkpoint, as an "
        "evaluation or a cross-play does, with and without its replay.",
        "",
        "| case | peak RSS GiB | replay GiB |",
        "|---|---:|---:|",
    ]
    lines += [f"| {name} | {r['peak_rss_gib']:.2f} | {r['replay_gib']:.2f} |" for name, r in result["rows"].items()]
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    """CLI: run, print the report, write checkpoint_memory.{json,md} under --out."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=pathlib.Path, default=REPO / "benchmarks" / "results")
    args = parser.parse_args(argv)
    result = run(False)
    args.out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(args.out / "checkpoint_memory.json", json.dumps(result, indent=1))
    write_text_atomic(args.out / "checkpoint_memory.md", markdown(result))
    print(markdown(result))
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
