"""The benchmark tooling itself, at tiny sizes: every section of `make bench` end to end in its tiny mode
(`python -m benchmarks.run --tiny`, the compile-cache and other child processes included), gpu_scale's tiny mode,
the protocol section's commands and baseline import, and the HLO dot parser behind train_throughput's shape
fraction (benchmarks/update_dots.py)."""

from __future__ import annotations

import json
import os
import pathlib
import subprocess
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

REPO = pathlib.Path(__file__).resolve().parents[1]
if str(REPO) not in sys.path:  # `benchmarks` is a top-level folder of the repo, not an installed package
    sys.path.insert(0, str(REPO))

import benchmarks  # noqa: E402  (it notes XLA_FLAGS as launched; here conftest has applied the defaults already)
from benchmarks import protocol, protocol_run, update_dots  # noqa: E402
from benchmarks import run as bench_run  # noqa: E402
from conftest import CHEAP_COMPILE  # noqa: E402  (tests/ is on sys.path)


# --- every section of `make bench`, tiny -------------------------------------------------------------
def _bench_env() -> dict:
    """A child's environment: the repo and src on the path, the session's XLA_FLAGS plus CHEAP_COMPILE."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(REPO / "src")]), PYTHONUNBUFFERED="1")
    env["XLA_FLAGS"] = " ".join([env.get("XLA_FLAGS", ""), CHEAP_COMPILE]).strip()
    return env


def _section_checks(name: str, result: dict) -> None:
    """What each section's tiny result must hold: its measurements ran and their children succeeded."""
    if name == "env":
        cell = result["scenarios"]["simple"]
        assert result["tiny"] and cell["status"] == "ok" and cell["mpe2"]["steps_per_s"] > 0
        assert set(cell["ours"]) == {"1", "8"} and all(c["steps_per_s"] > 0 for c in cell["ours"].values())
    elif name == "train":
        assert [(r["num_envs"], r["num_seeds"]) for r in result["rows"]] == [(1, 1), (2, 2)]
        assert all(r["env_steps_per_s"] > 0 and r["update_rounds_per_iteration"] > 0 for r in result["rows"])
        assert result["paper_protocol"][0]["episodes"] == 40 and result["dot_profiles"]["simple_spread"]["dots"]
    elif name == "protocol":
        case = result["cases"]["sl_protocol"]
        assert result["tiny"] and result["baseline"] is None and case["overrides"][2] == "episodes=40"
        assert case["today"]["rc"] == 0 and case["today_warm"]["rc"] == 0, case["today"]["output_tail"]
    elif name == "compile_cache":  # the two children: eval_shape of the placed init, then the iteration's compile
        case = result["cases"]["simple"]
        assert case["cold_s"] > 0 and case["warm_s"] > 0 and case["entries"] > 0
    elif name == "init_compile":
        assert result["cases"]["simple"]["identical"]  # place's two programs give the one program's state
    elif name == "checkpoint_memory":
        assert result["episodes"] == [40, 60] and len(result["rows"]) == 5
        assert all(r["code"] == 0 and r["peak_rss_gib"] > 0 for r in result["rows"].values())
    else:
        raise AssertionError(f"section {name!r} has no tiny checks here: add them")


@pytest.mark.parametrize("name", list(bench_run.SECTIONS))
def test_every_section_runs_to_the_end_in_its_tiny_mode(name, tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "benchmarks.run", "--tiny", "--only", name, "--out", str(tmp_path)],
        cwd=REPO,
        env=_bench_env(),
        capture_output=True,
        text=True,
        timeout=420,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    result = json.loads((tmp_path / f"{name}_tiny.json").read_text())
    _section_checks(name, result)
    assert (tmp_path / f"{name}_tiny.md").read_text() in (tmp_path / "README_tiny.md").read_text()
    assert "(tiny)" in (tmp_path / "README_tiny.md").read_text()


def test_checkpoint_memory_children_report_their_own_peak():
    # A child started while this process holds 512 MiB more reports its own small peak, not this one's
    # (ru_maxrss would: a vforked child starts from its parent's high-water mark).
    from benchmarks import checkpoint_memory

    held = np.ones(2**26)  # 512 MiB, resident
    res = subprocess.run(
        [sys.executable, "-c", checkpoint_memory.PEAK + "print(peak_gib())"], capture_output=True, text=True, timeout=60
    )
    assert held.sum() == 2**26 and res.returncode == 0, res.stderr
    assert 0 < float(res.stdout) < 0.25


def test_quick_and_tiny_together_are_refused(tmp_path):
    res = subprocess.run(
        [sys.executable, "-m", "benchmarks.run", "--tiny", "--quick", "--out", str(tmp_path / "o")],
        cwd=REPO,
        env=_bench_env(),
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert res.returncode == 2 and "at most one of --quick and --tiny" in res.stderr and not (tmp_path / "o").exists()


# --- gpu_scale --tiny ----------------------------------------------------------------------------
def test_gpu_scale_tiny_writes_sane_results(tmp_path):
    # A fresh process at XLA's lowest backend optimisation: this checks the plumbing, not the speed.
    env = dict(os.environ, PYTHONPATH=os.pathsep.join([str(REPO), str(REPO / "src")]), PYTHONUNBUFFERED="1")
    env["XLA_FLAGS"] = " ".join([env.get("XLA_FLAGS", ""), CHEAP_COMPILE]).strip()
    scenarios = ["simple", "simple_push"]  # two small ones: (b)'s loop over scenarios, not every compile
    res = subprocess.run(
        [sys.executable, "-m", "benchmarks.gpu_scale", "--tiny", "--out", str(tmp_path), "--scenarios", *scenarios],
        cwd=REPO,
        env=env,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert res.returncode == 0, res.stdout[-3000:] + res.stderr[-3000:]
    assert "devices: [" in res.stdout and f"default backend: {jax.default_backend()}" in res.stdout
    result = json.loads((tmp_path / "gpu_scale_tiny.json").read_text())
    report = (tmp_path / "gpu_scale_tiny.md").read_text()
    assert result["tiny"] and result["meta"]["backend"] == jax.default_backend()
    assert "default backend" in result["device_line"] and result["meta"]["devices"]
    seeds = result["seeds"]
    assert seeds["num_seeds"] == 4 and seeds["losses_finite"]
    assert seeds["update_rounds_per_iteration"] > 0  # the counters were moved past the warm-up
    for key in ("compile_s", "iteration_s", "env_steps_per_s", "update_rounds_per_s", "memory_bytes"):
        assert seeds[key] > 0, key
    assert seeds["env_steps_per_s"] == pytest.approx(seeds["iteration_steps"] * 4 / seeds["iteration_s"])
    assert list(result["envs"]) == scenarios
    for name, e in result["envs"].items():
        assert e["status"] == "ok" and e["steps_per_s"] > 0 and e["batch"] == 256, name
        assert f"| {name} |" in report
    assert "Accelerator scale (tiny)" in report


# --- protocol: commands, import of the baseline, report ------------------------------------------
def test_protocol_commands():
    cmd = protocol_run.train_command("/py", protocol.case_overrides("sl_protocol"), "/tmp/r")
    assert cmd == [
        "/py",
        "-m",
        "jaxmarl_pe.train",
        "scenario=simple_speaker_listener",
        "algo=maddpg",
        "run_dir=/tmp/r",
        "progress=false",
    ]
    # the scenario's own 2x128, openai's recipe
    assert protocol.case_overrides("spread_protocol") == ["scenario=simple_spread", "algo=maddpg"]
    assert protocol.case_overrides("sl_seeds10") == [
        "scenario=simple_speaker_listener",
        "algo=maddpg",
        "episodes=10000",
        "num_seeds=10",
    ]
    assert protocol.case_overrides("spread_seeds1")[2:] == [f"episodes={protocol.SPREAD_SEED_EPISODES}", "num_seeds=1"]
    quick = protocol.case_overrides("sl_seeds10", quick=True)
    assert quick == [
        "scenario=simple_speaker_listener",
        "algo=maddpg",
        "num_seeds=10",
        "episodes=2000",
        "buffer_size=100000",
    ]
    short = protocol.case_overrides("sl_protocol", episodes=100, extra=["buffer_size=10"])
    assert short == ["scenario=simple_speaker_listener", "algo=maddpg", "episodes=100", "buffer_size=10"]
    # a preset among the extra overrides replaces the case's: one `algo=` each
    assert protocol.case_overrides("sl_protocol", extra=["algo=tuned"]) == [
        "scenario=simple_speaker_listener",
        "algo=tuned",
    ]
    from jaxmarl_pe.config import compose

    for name in protocol.CASES:  # every case composes into a valid config (what the child process will run)
        assert compose(protocol.case_overrides(name)).scenario in ("simple_speaker_listener", "simple_spread")
    for many, one, factor in protocol.RATIOS.values():
        assert many in protocol.CASES and one in protocol.CASES and factor == 4.0
    env = protocol_run.child_env("/some/src")
    assert env["PYTHONPATH"].split(os.pathsep)[0] == "/some/src"
    assert env["JAX_COMPILATION_CACHE_DIR"] == ""  # no cache: JAX compiles everything
    env = protocol_run.child_env("/some/src", "/tmp/c")
    assert env["JAX_COMPILATION_CACHE_DIR"] == env["JAXMARL_PE_CACHE_DIR"] == "/tmp/c"
    assert protocol.DEFAULT_BASELINE == "0346ce8"


def test_protocol_pythonpath_wins_over_the_editable_install(tmp_path, monkeypatch):
    # The baseline side imports a worktree's src through PYTHONPATH; a shadow package proves it comes first.
    for side in ("tree", "other"):
        (tmp_path / side / "src" / "jaxmarl_pe").mkdir(parents=True)
        (tmp_path / side / "src" / "jaxmarl_pe" / "__init__.py").write_text("")
    shadow = tmp_path / "tree" / "src" / "jaxmarl_pe" / "__init__.py"
    assert protocol_run.check_import(sys.executable, tmp_path / "tree" / "src", tmp_path) == str(shadow)
    # a src without the package falls through to whatever comes next on the path: refused
    monkeypatch.setenv("PYTHONPATH", str(tmp_path / "other" / "src"))
    with pytest.raises(RuntimeError, match="not from"):
        protocol_run.check_import(sys.executable, tmp_path / "empty", tmp_path)


def test_protocol_children_get_the_launch_xla_flags(monkeypatch):
    # The parent's `runtime.apply_defaults()` may have added today's XLA defaults to os.environ; the baseline's
    # child must not inherit them (each side's code applies its own).
    from jaxmarl_pe import runtime

    defaults = " ".join(f"{k}={v}" for k, v in runtime.default_flags().items())
    monkeypatch.setenv("XLA_FLAGS", f"--xla_user_flag=1 {defaults}")
    monkeypatch.setattr(benchmarks, "LAUNCH_XLA_FLAGS_KNOWN", False)
    assert protocol_run.child_env("/s")["XLA_FLAGS"] == "--xla_user_flag=1"
    monkeypatch.setattr(benchmarks, "LAUNCH_XLA_FLAGS_KNOWN", True)
    monkeypatch.setattr(benchmarks, "LAUNCH_XLA_FLAGS", None)
    assert "XLA_FLAGS" not in protocol_run.child_env("/s")


def _fake_result(quick=False):
    def side(wall):
        return {"wall_s": wall, "elapsed_s": wall, "rc": 0, "run_dir_bytes": 10, "output_tail": ""}

    cases = {}
    for name, (b, t) in {
        "sl_protocol": (60.0, 15.0),
        "spread_protocol": (200.0, 70.0),
        "sl_seeds1": (30.0, 10.0),
        "sl_seeds10": (300.0, 30.0),
    }.items():
        cases[name] = {
            "overrides": protocol.case_overrides(name, quick),
            "today": side(t),
            "baseline": side(b),
            "baseline_over_today": b / t,
        }
    result = {
        "meta": {"date": "d", "jax": "j", "backend": "cpu", "cpu_affinity": 2, "cpu_count": 2},
        "quick": quick,
        "episodes": None,
        "extra": [],
        "today": {"commit": "a" * 40, "dirty": False, "imported": "x"},
        "baseline": {"rev": "0346ce8", "commit": "b" * 40, "imported": "y"},
        "cases": cases,
        "ratios": {
            "sl_seeds10_over_1": {"cases": ["sl_seeds10", "sl_seeds1"], "target": 4.0, "today": 3.0, "baseline": 10.0}
        },
        "peer": protocol_run.recorded_peer(),
    }
    result["targets"] = protocol.evaluate_targets(result)
    return result


def test_protocol_targets_and_report():
    result = _fake_result()
    result["cases"]["sl_protocol"]["today_warm"] = {"wall_s": 7.5}
    met = {t["target"]: t["met"] for t in result["targets"]}
    assert met == {"sl_protocol: <= 20 s": True, "spread_protocol: <= 60 s": False, "sl_seeds10_over_1: <= 4x": True}
    report = protocol.markdown(result)
    assert "| sl_protocol |" in report and "4.00x" in report and "MISSED" in report
    assert "| sl_protocol | 15.0 | 7.5 | 2.00x |" in report  # cold against warm compilation cache
    if protocol_run.PEER_RESULT.exists():  # the recorded peer, with its date, beside ours
        assert result["peer"]["date"] and result["peer"]["per_seed"]
        assert "Recorded PyTorch peer (not rerun)" in report and result["peer"]["date"] in report
    assert protocol.evaluate_targets(_fake_result(quick=True)) == []  # targets are for the full size only


# --- the HLO dot parser (shape fraction) ---------------------------------------------------------
SYNTHETIC_HLO = """HloModule m

%fused_dot (p0: f32[8,4], p1: f32[4,3]) -> f32[8,3] {
  %p0 = f32[8,4]{1,0} parameter(0)
  %p1 = f32[4,3]{1,0} parameter(1)
  ROOT %d1 = f32[8,3]{1,0} dot(%p0, %p1), lhs_contracting_dims={1}, rhs_contracting_dims={0}
}

%body (t: (s32[], f32[8,4], f32[4,3])) -> (s32[], f32[8,4], f32[4,3]) {
  %t = (s32[], f32[8,4]{1,0}, f32[4,3]{1,0}) parameter(0)
  %a = f32[8,4]{1,0} get-tuple-element(%t), index=1
  %b = f32[4,3]{1,0} get-tuple-element(%t), index=2
  %f = f32[8,3]{1,0} fusion(%a, %b), kind=kOutput, calls=%fused_dot
  %i = s32[] get-tuple-element(%t), index=0
  ROOT %r = (s32[], f32[8,4]{1,0}, f32[4,3]{1,0}) tuple(%i, %a, %b)
}

%cond (t.1: (s32[], f32[8,4], f32[4,3])) -> pred[] {
  %t.1 = (s32[], f32[8,4]{1,0}, f32[4,3]{1,0}) parameter(0)
  %i.1 = s32[] get-tuple-element(%t.1), index=0
  %c = s32[] constant(5)
  ROOT %lt = pred[] compare(%i.1, %c), direction=LT
}

ENTRY %main (x: f32[8,4], w: f32[4,3], bx: f32[2,8,4], bw: f32[2,4,3]) -> f32[2,8,3] {
  %x = f32[8,4]{1,0} parameter(0)
  %w = f32[4,3]{1,0} parameter(1)
  %bx = f32[2,8,4]{2,1,0} parameter(2)
  %bw = f32[2,4,3]{2,1,0} parameter(3)
  %z = s32[] constant(0)
  %init = (s32[], f32[8,4]{1,0}, f32[4,3]{1,0}) tuple(%z, %x, %w)
  %loop = (s32[], f32[8,4]{1,0}, f32[4,3]{1,0}) while(%init), condition=%cond, body=%body, \
backend_config={"known_trip_count":{"n":"5"}}
  %once = f32[8,3]{1,0} fusion(%x, %w), kind=kOutput, calls=%fused_dot
  ROOT %bd = f32[2,8,3]{2,1,0} dot(f32[2,8,4]{2,1,0} %bx, f32[2,4,3]{2,1,0} %bw), lhs_batch_dims={0}, \
lhs_contracting_dims={2}, rhs_batch_dims={0}, rhs_contracting_dims={1}
}
"""


def test_parse_hlo_dots_synthetic():
    parsed = update_dots.parse_hlo_dots(SYNTHETIC_HLO)
    assert parsed["unresolved"] == 0 and parsed["unknown_trip_counts"] == 0 and parsed["conditional_branches"] == 0
    by_lhs = {d["lhs"]: d for d in parsed["dots"]}
    plain, batched = by_lhs[(8, 4)], by_lhs[(2, 8, 4)]
    assert plain["count"] == 5 + 1  # the fusion runs 5 times in the loop body and once in the entry
    assert plain["rhs"] == (4, 3) and plain["out"] == (8, 3) and plain["flops"] == 2 * 8 * 3 * 4
    assert batched["count"] == 1 and batched["lhs_batch"] == (0,) and batched["rhs_contracting"] == (1,)
    assert batched["flops"] == 2 * 2 * 8 * 3 * 4  # operand shapes given inline


def test_parse_hlo_dots_real_programs():
    x, w = jnp.ones((32, 16)), jnp.ones((16, 8))
    loop = jax.jit(lambda x, w: jax.lax.fori_loop(0, 7, lambda i, a: a.at[0, 0].set((a @ w)[0, 0]), x))
    (d,) = update_dots.parse_hlo_dots(loop.lower(x, w).compile().as_text())["dots"]
    assert d["count"] == 7 and d["lhs"] == (32, 16) and d["rhs"] == (16, 8)
    pre = update_dots.parse_hlo_dots(loop.lower(x, w).as_text(dialect="hlo"))  # pre-optimisation: no trip count
    assert pre["dots"][0]["count"] == 1 and pre["unknown_trip_counts"] == 1
    branches = jax.jit(lambda x, w, p: jax.lax.cond(p, lambda: x @ w, lambda: (x @ w) * 2))
    assert update_dots.parse_hlo_dots(branches.lower(x, w, True).compile().as_text())["conditional_branches"] >= 1


def test_update_round_dots_on_a_tiny_config():
    from jaxmarl_pe.config import compose
    from jaxmarl_pe.train import make_train

    cfg = compose(
        [
            "scenario=simple_speaker_listener",
            "algo=maddpg",  # the learner of train_throughput's rows, whose update round update_dots profiles
            "batch_size=32",
            "buffer_size=256",
            "scenario.hidden=8",
            "episodes=40",
            "log_every=40",
        ]
    )
    tr = make_train(cfg)
    # XLA's lowest backend optimisation compiles twice as fast; the dots are the same (checked by hand)
    _, compiled = update_dots.compile_update_round(
        tr, {"xla_backend_optimization_level": 0, "xla_llvm_disable_expensive_passes": True}
    )
    parsed = update_dots.parse_hlo_dots(compiled.as_text())
    assert parsed["unresolved"] == 0 and parsed["dots"]
    for d in parsed["dots"]:
        lhs_k = [d["lhs"][i] for i in d["lhs_contracting"]]
        assert lhs_k == [d["rhs"][i] for i in d["rhs_contracting"]]
        assert 32 in d["lhs"] or 32 in d["rhs"]  # every dot of the update touches the minibatch
    dot_flops = sum(d["flops"] * d["count"] for d in parsed["dots"])
    assert 0 < dot_flops <= update_dots.flops_of(compiled)  # XLA's count adds the elementwise work
    # Two agents, each a critic and an actor step: forward + backward of 3-layer MLPs, dozens of dots.
    assert sum(d["count"] for d in parsed["dots"]) >= 2 * 2 * 3
    biggest = parsed["dots"][0]
    timing = update_dots.dot_time(biggest, repeats=2, target_s=0.002)
    assert timing["verified"] and timing["seconds"] > 0 and timing["chain"] >= 8
    profile = {
        "simple_speaker_listener": {
            "hidden": [8, 8],
            "num_dots": 3,
            "dots": [biggest],
            "dot_flops": 1e9,
            "xla_flops": 2e9,
            "ideal_s": 1e-3,
            "round_s": 2e-3,
            "shape_fraction_update_only": 0.5,
            "unverified": 0,
        }
    }
    line = update_dots.profile_markdown(profile)[-1]
    assert "| simple_speaker_listener | 8x8 | 3 | 1 | 1.000 (2.000) | 1.00 | 2.00 | 50% |" == line


def test_compile_cache_report():
    from benchmarks import compile_cache

    fake = {
        "meta": {"date": "d", "jax": "j"},
        "cases": {"simple_spread": {"cold_s": 20.0, "warm_s": 0.5, "cold_trace_s": 3.0, "warm_trace_s": 3.1}},
    }
    report = compile_cache.markdown(fake)
    assert "| simple_spread | 3.00 / 3.10 | 20.00 | 0.50 | 40x |" in report
    from benchmarks.run import SECTIONS

    assert SECTIONS["compile_cache"] == "compile_cache"


def test_init_compile_report():
    from benchmarks import init_compile
    from benchmarks.run import SECTIONS

    fake = {
        "meta": {"date": "d", "jax": "j", "git_commit": "abc", "git_dirty": False},
        "command": "c",
        "seeds": 1,
        "cases": {
            "simple_tag": {"one_program_s": 44.0, "place_s": 22.0, "identical": True},
            "simple": {"one_program_s": 10.0, "place_s": 5.0, "identical": False},
        },
    }
    report = init_compile.markdown(fake)
    assert "| simple_tag | 44.0 | 22.0 | 2.0x | yes |" in report and "| simple | 10.0 | 5.0 | 2.0x | NO |" in report
    assert SECTIONS["init_compile"] == "init_compile"


def test_checkpoint_memory_report():
    from benchmarks import checkpoint_memory
    from benchmarks.run import SECTIONS

    fake = {
        "meta": {"date": "d", "jax": "j"},
        "config": ["scenario=simple_spread"],
        "rows": {"synchronous saves": {"code": 0, "peak_rss_gib": 2.163, "replay_gib": 1.52, "largest_leaf_gib": 0.6}},
    }
    assert "| synchronous saves | 2.16 | 1.52 |" in checkpoint_memory.markdown(fake)
    assert "the largest replay leaf here is 0.60 GiB" in checkpoint_memory.markdown(fake)
    assert SECTIONS["checkpoint_memory"] == "checkpoint_memory"
