"""What a user waits for: the training CLI timed from process start to exit, today's code against a baseline.

Each case runs `python -m jaxmarl_pe.train <overrides> run_dir=<tmp> progress=false` in a fresh process, with
its default checkpoints, logs and plot, and is timed by the wall clock around the whole process (imports,
config, compile, training, checkpoint writes, plot). Cases:

* `sl_protocol`: simple_speaker_listener, the paper protocol (25,000 episodes, 1 seed, 1 env);
* `spread_protocol`: simple_spread, the paper protocol (its scenario default width 2x128);
* `sl_seeds1` / `sl_seeds10`: simple_speaker_listener at episodes=10000 with num_seeds=1 and num_seeds=10;
* `spread_seeds1` / `spread_seeds10`: simple_spread at episodes=2000 with num_seeds=1 and 10.

Every case runs twice, one run after the other (never in parallel), each with its own empty JAX
compilation cache (a cold start): with TODAY's code (this checkout's
working tree: a copy of <repo>/src taken when the section starts, imported through PYTHONPATH) and with
the BASELINE commit (default 0346ce8, the commit before the speed work; `--baseline REV` or the
environment variable JAXMARL_PE_BASELINE changes it), checked out in a temporary `git worktree add
--detach` and imported through `PYTHONPATH=<worktree>/src` with the same interpreter. Before timing, each
side prints `jaxmarl_pe.__file__` to prove which code is imported (the venv's editable install points at
this checkout, so PYTHONPATH must come first: it is checked). The worktree is removed afterwards. Both
sides get the XLA_FLAGS this process was launched with (not the defaults that this entry point's
`jaxmarl_pe.runtime.apply_defaults()` adds here), so each side's code applies its own. Reported: wall seconds per
side, baseline / today, and the targets (SL protocol <= 20 s, spread protocol <= 60 s, 10 seeds <= 4x one seed) for
today's code. The cases of WARM_CASES run a third time, today's code with the cache its cold run filled
(`today_warm`). Beside the SL protocol, the recorded AgileRL (PyTorch) peer's per-seed wall time from
experiments/results/peer_agilerl.json (not rerun). How a side's child is set up, checked and timed:
benchmarks/protocol_run.py.

`--quick` runs every case at episodes=2000, buffer_size=100000 (targets do not apply). `--tiny` (and `run(tiny=True)`,
what `python -m benchmarks.run --tiny` and tests/test_benchmarks.py run) times today's code only, the sl_protocol
case at 40 episodes with TINY_EXTRA, cold and warm: the plumbing, not the speed.

    python -m benchmarks.protocol --quick                       # both sides, every case, small
    python -m benchmarks.protocol --cases sl_protocol --episodes 200 --no-baseline
    python -m benchmarks.run --only protocol                    # as a `make bench` section
"""

from __future__ import annotations

import argparse
import contextlib
import os
import pathlib
import shutil
import sys
import tempfile

from benchmarks import write_results
from benchmarks.protocol_run import (
    REPO,
    baseline_worktree,
    check_import,
    child_env,
    git,
    launch_xla_flags,
    recorded_peer,
    time_run,
    train_command,
)

DEFAULT_BASELINE = "0346ce8"
BASELINE_ENV = "JAXMARL_PE_BASELINE"
SPREAD_SEED_EPISODES = 2000  # 395 update rounds per seed: the 10-seed run holds 5 GB of replay, so keep it short
QUICK_OVERRIDES = ("episodes=2000", "buffer_size=100000")
WARM_CASES = ("sl_protocol",)  # also timed a second time with the compilation cache of the first
TINY_EXTRA = (
    "scenario.hidden=[8,8]",
    "batch_size=32",
    "buffer_size=1000",
    "warmup=100",
    "log_every=20",
    "tensorboard=false",
)

# name -> (overrides, target): a target is ("wall", seconds) or ("ratio", seeds10 case, seeds1 case, factor). Every
# case names openai's recipe (`algo=maddpg`, the baseline's default too): a change of conf/train.yaml's default preset
# leaves the cases as they are.
SL, SPREAD = ["scenario=simple_speaker_listener", "algo=maddpg"], ["scenario=simple_spread", "algo=maddpg"]
CASES = {
    "sl_protocol": (SL, ("wall", 20.0)),
    "spread_protocol": (SPREAD, ("wall", 60.0)),
    "sl_seeds1": (SL + ["episodes=10000", "num_seeds=1"], None),
    "sl_seeds10": (SL + ["episodes=10000", "num_seeds=10"], None),
    "spread_seeds1": (SPREAD + [f"episodes={SPREAD_SEED_EPISODES}", "num_seeds=1"], None),
    "spread_seeds10": (SPREAD + [f"episodes={SPREAD_SEED_EPISODES}", "num_seeds=10"], None),
}
RATIOS = {
    "sl_seeds10_over_1": ("sl_seeds10", "sl_seeds1", 4.0),
    "spread_seeds10_over_1": ("spread_seeds10", "spread_seeds1", 4.0),
}


def case_overrides(name: str, quick: bool = False, episodes: int | None = None, extra=()) -> list[str]:
    """The CLI overrides of case `name`: quick replaces the episode count and buffer size (QUICK_OVERRIDES),
    `episodes` forces an episode count, `extra` is appended (later overrides win; a preset `algo=` of `extra`
    replaces the case's)."""
    overrides = list(CASES[name][0])
    if any(o.startswith("algo=") for o in extra):
        overrides = [o for o in overrides if not o.startswith("algo=")]
    if quick:
        overrides = [o for o in overrides if not o.startswith("episodes=")] + list(QUICK_OVERRIDES)
    if episodes is not None:
        overrides = [o for o in overrides if not o.startswith("episodes=")] + [f"episodes={episodes}"]
    return overrides + list(extra)


def evaluate_targets(result: dict) -> list[dict]:
    """Targets against today's numbers: [{target, measured, met}] (none in quick or shortened runs)."""
    if result["quick"] or result["episodes"] is not None or result["extra"]:
        return []
    checks = []
    for name, case in result["cases"].items():
        target = CASES[name][1]
        wall = case["today"]["wall_s"]
        if target and target[0] == "wall" and wall is not None:
            checks.append(
                {"target": f"{name}: <= {target[1]:.0f} s", "measured": f"{wall:.1f} s", "met": wall <= target[1]}
            )
    for name, r in result["ratios"].items():
        if r.get("today") is not None:
            checks.append(
                {
                    "target": f"{name}: <= {r['target']:.0f}x",
                    "measured": f"{r['today']:.2f}x",
                    "met": r["today"] <= r["target"],
                }
            )
    return checks


def _ratio(a, b):
    return a / b if a is not None and b is not None and b > 0 else None


def run(
    quick: bool = False,
    baseline: str | None = None,
    cases=None,
    episodes: int | None = None,
    extra=(),
    with_baseline: bool = True,
    timeout: float | None = None,
    warm=WARM_CASES,
    tiny: bool = False,
) -> dict:
    """Time every case with today's code and the baseline commit, one run after the other; JSON-able dict.

    baseline: a commit (default $JAXMARL_PE_BASELINE or 0346ce8); cases: subset of CASES; episodes: force an
    episode count (short development runs); extra: overrides appended to every case; with_baseline=False
    times today's code only; timeout: seconds per run (None: no limit). Every run starts with an empty
    compilation cache (cold); the cases in `warm` run once more with today's code and the cache its cold run
    filled (`today_warm`: what a second run, a resume or an evaluation of the same configuration waits for).
    tiny: the sl_protocol case at 40 episodes with TINY_EXTRA, today's code only (the other arguments ignored).
    """
    from benchmarks import machine_info

    if tiny:
        quick, cases, episodes, extra, with_baseline = False, ["sl_protocol"], 40, TINY_EXTRA, False

    rev = baseline or os.environ.get(BASELINE_ENV) or DEFAULT_BASELINE
    names = list(cases or CASES)
    for n in names:
        if n not in CASES:
            raise ValueError(f"unknown case {n!r}; valid: {sorted(CASES)}")
    python = sys.executable
    result = {
        "meta": machine_info(),
        "python": python,
        "quick": quick,
        "tiny": tiny,
        "episodes": episodes,
        "extra": list(extra),
        "child_xla_flags": launch_xla_flags(),
        "today": {
            "src": str(REPO / "src"),
            "snapshot": True,
            "commit": git("rev-parse", "HEAD"),
            "dirty": bool(git("status", "--porcelain", "--untracked-files=no")),
        },
        "baseline": None,
        "cases": {},
        "ratios": {},
    }
    with contextlib.ExitStack() as stack:
        work = pathlib.Path(stack.enter_context(tempfile.TemporaryDirectory(prefix="jaxmarl_pe_protocol_")))
        # today = a snapshot of the working tree's src taken now, so edits made during a long run change nothing
        today_src = work / "today" / "src"
        shutil.copytree(REPO / "src", today_src, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info"))
        sides = {"today": today_src}
        if with_baseline:
            tree = stack.enter_context(baseline_worktree(rev))
            sides["baseline"] = tree / "src"
            result["baseline"] = {"rev": rev, "commit": git("rev-parse", f"{rev}^{{commit}}"), "src": str(tree / "src")}
        imports = {side: check_import(python, src, work) for side, src in sides.items()}
        for side, path in imports.items():
            result[side]["imported"] = path
        for name in names:
            overrides = case_overrides(name, quick, episodes, extra)
            entry = {"overrides": overrides}
            for side, src in sides.items():
                run_dir = work / f"{name}-{side}"
                cmd = train_command(python, overrides, run_dir)
                print(f"  [{name}] {side}: PYTHONPATH={src} {' '.join(cmd[1:])}", flush=True)
                cache = work / f"cache-{name}-{side}"
                for label in [side] + (["today_warm"] if side == "today" and name in warm else []):
                    res = time_run(cmd, child_env(src, cache), work, run_dir, timeout)
                    entry[label] = res
                    shown = f"{res['wall_s']:.1f} s" if res["wall_s"] is not None else f"FAILED rc={res['rc']}"
                    print(f"  [{name}] {label}: {shown} (run dir {res['run_dir_bytes'] / 2**20:,.0f} MB)", flush=True)
                    if res["rc"] != 0:
                        print(res["output_tail"], flush=True)
            entry.setdefault("baseline", None)
            entry["baseline_over_today"] = _ratio((entry["baseline"] or {}).get("wall_s"), entry["today"]["wall_s"])
            if entry["baseline_over_today"] is not None:
                print(f"  [{name}] baseline / today = {entry['baseline_over_today']:.2f}x", flush=True)
            result["cases"][name] = entry
    for rname, (many, one, factor) in RATIOS.items():
        if many in result["cases"] and one in result["cases"]:
            r = {"cases": [many, one], "target": factor}
            for side in ("today", "baseline"):
                a, b = (result["cases"][c].get(side) for c in (many, one))
                r[side] = _ratio((a or {}).get("wall_s"), (b or {}).get("wall_s"))
            result["ratios"][rname] = r
            print(f"  [{rname}] today {r['today']}, baseline {r['baseline']}", flush=True)
    result["peer"] = recorded_peer()
    result["targets"] = evaluate_targets(result)
    return result


def _s(x) -> str:
    return f"{x:.1f}" if x is not None else "-"


def _x(x) -> str:
    return f"{x:.2f}x" if x is not None else "-"


def markdown(result: dict) -> str:
    """A markdown report of `run`'s result: the wall times side by side, the seed ratios, targets, the peer."""
    m, today, base = result["meta"], result["today"], result["baseline"]
    full = not result["quick"] and result["episodes"] is None and not result["extra"]
    size = (
        ("quick: " + ", ".join(QUICK_OVERRIDES) if result["quick"] else "full size" if full else "shortened")
        + (f", episodes={result['episodes']}" if result["episodes"] is not None else "")
        + (f", extra {' '.join(result['extra'])}" if result["extra"] else "")
    )
    lines = [
        "## Protocol: the training CLI from process start to exit",
        "",
        f"{m['date']}, jax {m['jax']} ({m['backend']}, {m['cpu_affinity']} of {m['cpu_count']} CPUs usable), "
        f"{size}. "
        "Each run: `python -m jaxmarl_pe.train <overrides> run_dir=<tmp> progress=false` in a fresh process "
        "(default checkpoints, logs, plot), runs one after another, each given the launch XLA_FLAGS "
        f"(`{result.get('child_xla_flags') or 'unset'}`; each side's code adds its own defaults). "
        f"Today = working tree of {today['commit'][:10]}{' (+ local changes)' if today['dirty'] else ''}, "
        f"copied at the start (imported from {today.get('imported')})"
        + (
            f"; baseline = {base['rev']} ({base['commit'][:10]}, imported from {base.get('imported')})."
            if base
            else "; baseline not run."
        ),
        "",
        "| case | overrides | baseline s | today s | baseline / today | target (today) |",
        "|---|---|---:|---:|---:|---|",
    ]
    for name, e in result["cases"].items():
        target = CASES[name][1]
        t = f"<= {target[1]:.0f} s" if target and target[0] == "wall" else ""
        b = e.get("baseline")
        bs = _s(b["wall_s"]) if b and b["wall_s"] is not None else ("FAILED" if b else "-")
        ts = _s(e["today"]["wall_s"]) if e["today"]["wall_s"] is not None else "FAILED"
        lines.append(f"| {name} | `{' '.join(e['overrides'])}` | {bs} | {ts} | {_x(e['baseline_over_today'])} | {t} |")
    warm = {n: e for n, e in result["cases"].items() if e.get("today_warm")}
    if warm:
        lines += [
            "",
            "Every run above starts with an empty compilation cache. Run again with the cache its first run "
            "filled (a second run, a resume or an evaluation of the same configuration):",
            "",
            "| case | today cold s | today warm s | cold / warm |",
            "|---|---:|---:|---:|",
        ]
        for name, e in warm.items():
            cold, hot = e["today"]["wall_s"], e["today_warm"]["wall_s"]
            lines.append(f"| {name} | {_s(cold)} | {_s(hot)} | {_x(_ratio(cold, hot))} |")
    if result["ratios"]:
        lines += ["", "| wall-time ratio | baseline | today | target (today) |", "|---|---:|---:|---|"]
        for name, r in result["ratios"].items():
            lines.append(
                f"| {r['cases'][0]} / {r['cases'][1]} | {_x(r['baseline'])} | {_x(r['today'])} | "
                f"<= {r['target']:.0f}x |"
            )
    if result["targets"]:
        lines += ["", "Targets (today's code):", ""]
        lines += [f"- {t['target']}: {t['measured']} ({'met' if t['met'] else 'MISSED'})" for t in result["targets"]]
    elif result["cases"]:
        lines += ["", "Targets apply to the full-size run only."]
    peer = result.get("peer")
    if peer:
        p = peer["protocol"]
        v = peer["versions"]
        lines += [
            "",
            f"Recorded PyTorch peer (not rerun): AgileRL {v.get('agilerl')} MADDPG, torch {v.get('torch')}, "
            f"on {p.get('env')}, {p.get('episodes_trained')} episodes per seed ({p.get('vec')} vectorization, "
            f"{p.get('torch_threads')} torch thread), from {peer['path']}, recorded {peer['date']} "
            f"({peer['date_source']}). Its own hyperparameters and loop, so a wall-time comparison only.",
            "",
            "| peer seed | train s | total s (incl. eval) | env-steps/s |",
            "|---|---:|---:|---:|",
        ]
        for s, r in peer["per_seed"].items():
            lines.append(f"| {s} | {r['train_s']:.0f} | {_s(r['total_s'])} | {r['env_steps_per_s']:.0f} |")
        sl = result["cases"].get("sl_protocol")
        if sl and sl["today"]["wall_s"] and not result["quick"] and result["episodes"] is None:
            mean = sum(r["train_s"] for r in peer["per_seed"].values()) / max(len(peer["per_seed"]), 1)
            lines += [
                "",
                f"SL protocol, one seed: ours today {sl['today']['wall_s']:.1f} s vs the recorded peer's "
                f"mean train time {mean:.0f} s per seed ({mean / sl['today']['wall_s']:.0f}x).",
            ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> dict:
    """CLI: run the chosen cases, print the report, write JSON + markdown to --out."""
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help=f"every case at {' '.join(QUICK_OVERRIDES)}")
    parser.add_argument("--tiny", action="store_true", help="today's sl_protocol at 40 episodes, tiny nets")
    parser.add_argument("--baseline", help=f"baseline commit (default ${BASELINE_ENV} or {DEFAULT_BASELINE})")
    parser.add_argument("--no-baseline", action="store_true", help="time today's code only")
    parser.add_argument("--cases", nargs="+", choices=sorted(CASES), help="subset of cases")
    parser.add_argument("--episodes", type=int, help="force this episode count (short development runs)")
    parser.add_argument("--extra", nargs="*", default=[], help="overrides appended to every case")
    parser.add_argument("--timeout", type=float, help="seconds per run")
    parser.add_argument("--out", type=pathlib.Path, default=REPO / "benchmarks" / "results")
    args = parser.parse_args(argv)
    result = run(
        args.quick,
        args.baseline,
        args.cases,
        args.episodes,
        args.extra,
        not args.no_baseline,
        args.timeout,
        tiny=args.tiny,
    )
    report = markdown(result)
    print(report)
    partial = args.cases or args.episodes is not None or args.extra or args.no_baseline
    suffix = "_tiny" if args.tiny else ("_quick" if args.quick else "") + ("_partial" if partial else "")
    write_results(args.out, f"protocol{suffix}", result, report)
    return result


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
