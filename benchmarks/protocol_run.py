"""How benchmarks.protocol runs and times one side: the child's environment and command, the check of which
jaxmarl_pe it imports, the baseline's temporary git worktree, the timed run, and the recorded PyTorch peer.

A child gets the XLA_FLAGS this process was launched with (`launch_xla_flags`), its side's src first on
PYTHONPATH and its own JAX compilation cache directory (`child_env`); `check_import` proves that PYTHONPATH wins
over the venv's editable install; `time_run` times one training CLI run (`train_command`) from process start to
exit. benchmarks/protocol.py holds the cases, the run over them and the report.
"""

from __future__ import annotations

import contextlib
import datetime
import json
import os
import pathlib
import shutil
import subprocess
import tempfile
import time

REPO = pathlib.Path(__file__).resolve().parents[1]
PEER_RESULT = REPO / "experiments" / "results" / "peer_agilerl.json"


def train_command(python: str, overrides: list[str], run_dir) -> list[str]:
    """argv of one timed run: the training CLI with its defaults plus `overrides`, into `run_dir`, no progress bar."""
    return [python, "-m", "jaxmarl_pe.train", *overrides, f"run_dir={run_dir}", "progress=false"]


def launch_xla_flags() -> str | None:
    """XLA_FLAGS as this process was launched with, without what `jaxmarl_pe.runtime.apply_defaults()` (or, in
    older code, `import jaxmarl_pe`) added to os.environ.

    From the snapshot in `benchmarks` (taken before jaxmarl_pe was imported) where there is one, else the
    current value less the exact `name=value` defaults of today's jaxmarl_pe.runtime (if it has one)."""
    import benchmarks

    if benchmarks.LAUNCH_XLA_FLAGS_KNOWN:
        return benchmarks.LAUNCH_XLA_FLAGS
    flags = os.environ.get("XLA_FLAGS")
    try:
        from jaxmarl_pe import runtime
    except ImportError:
        return flags
    added = {f"{k}={v}" for k, v in runtime.default_flags().items()} if hasattr(runtime, "default_flags") else set()
    kept = [f for f in (flags or "").split() if f not in added]
    return " ".join(kept) if kept else None


def child_env(src, cache=None) -> dict:
    """The launch environment (`launch_xla_flags`: no XLA defaults of the jaxmarl_pe imported here, so each
    side's code applies its own) with `src` first on PYTHONPATH (so it wins over the editable install).

    cache: the JAX compilation cache directory the child uses (JAX_COMPILATION_CACHE_DIR; a fresh empty one
    times a cold start, the directory of an earlier run of the same case a warm one). None: no cache at all.
    """
    env = dict(os.environ)
    env.pop("XLA_FLAGS", None)
    env.pop("JAX_COMPILATION_CACHE_DIR", None)
    env.pop("JAX_COMPILATION_CACHE_MAX_SIZE", None)
    env["JAXMARL_PE_CACHE_DIR"] = env["JAX_COMPILATION_CACHE_DIR"] = str(cache) if cache else ""
    flags = launch_xla_flags()
    if flags:
        env["XLA_FLAGS"] = flags
    env["PYTHONPATH"] = os.pathsep.join([str(src)] + [p for p in env.get("PYTHONPATH", "").split(os.pathsep) if p])
    env["PYTHONUNBUFFERED"] = "1"
    return env


def imported_from(python: str, env: dict, cwd) -> str:
    """`jaxmarl_pe.__file__` as the child processes of this environment import it."""
    res = subprocess.run(
        [python, "-c", "import jaxmarl_pe; print(jaxmarl_pe.__file__)"],
        env=env,
        cwd=cwd,
        capture_output=True,
        text=True,
        check=True,
    )
    return res.stdout.strip().splitlines()[-1]


def check_import(python: str, src, cwd) -> str:
    """Print and return the jaxmarl_pe imported with PYTHONPATH=src; raise RuntimeError unless it lies under src."""
    path = imported_from(python, child_env(src), cwd)
    print(f"  PYTHONPATH={src}: jaxmarl_pe imported from {path}", flush=True)
    if not pathlib.Path(path).resolve().is_relative_to(pathlib.Path(src).resolve()):
        raise RuntimeError(f"PYTHONPATH={src} imports jaxmarl_pe from {path}, not from {src}")
    return path


def git(*args, cwd=REPO) -> str:
    """stdout of `git <args>` in the repository; RuntimeError with git's message on failure."""
    res = subprocess.run(["git", *args], cwd=cwd, capture_output=True, text=True)
    if res.returncode != 0:
        raise RuntimeError(f"git {' '.join(args)}: {res.stderr.strip()}")
    return res.stdout.strip()


@contextlib.contextmanager
def baseline_worktree(rev: str):
    """A temporary detached `git worktree` of commit `rev`; yields its path and removes it afterwards."""
    parent = pathlib.Path(tempfile.mkdtemp(prefix="jaxmarl_pe_baseline_"))
    path = parent / "tree"
    git("worktree", "add", "--detach", str(path), rev)
    try:
        yield path
    finally:
        subprocess.run(["git", "worktree", "remove", "--force", str(path)], cwd=REPO, capture_output=True)
        subprocess.run(["git", "worktree", "prune"], cwd=REPO, capture_output=True)
        shutil.rmtree(parent, ignore_errors=True)


def time_run(cmd: list[str], env: dict, cwd, run_dir: pathlib.Path, timeout: float | None = None) -> dict:
    """Run `cmd` once, timed from process start to exit; returns {wall_s, rc, run_dir_bytes, output_tail}.
    The run directory is deleted afterwards (a 10-seed spread checkpoint holds gigabytes of replay)."""
    from jaxmarl_pe.rundir import folder_bytes  # 0 when the run wrote no directory

    tic = time.perf_counter()
    try:
        res = subprocess.run(cmd, env=env, cwd=cwd, capture_output=True, text=True, timeout=timeout)
        rc, output = res.returncode, res.stdout + res.stderr
    except subprocess.TimeoutExpired as err:
        rc, output = "timeout", f"{err.stdout or ''}{err.stderr or ''}"
        output = output.decode() if isinstance(output, bytes) else output
    wall = time.perf_counter() - tic
    size = folder_bytes(run_dir)
    shutil.rmtree(run_dir, ignore_errors=True)
    return {
        "wall_s": wall if rc == 0 else None,
        "elapsed_s": wall,
        "rc": rc,
        "run_dir_bytes": size,
        "output_tail": output[-2000:],
    }


def recorded_peer(path: pathlib.Path = PEER_RESULT) -> dict | None:
    """The AgileRL peer's recorded per-seed wall times (train_s, total_s) and its date, or None if absent.

    The JSON holds no date: the date is the last git commit of the file (else the file's mtime)."""
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    try:
        date, source = git("log", "-1", "--format=%cI", "--", str(path.relative_to(REPO))), "git commit of the file"
    except (RuntimeError, ValueError):
        date = ""
    if not date:
        mtime = datetime.datetime.fromtimestamp(path.stat().st_mtime, datetime.timezone.utc)
        date = mtime.isoformat(timespec="seconds")
        source = "file mtime"
    per_seed = {
        s: {
            "train_s": v["train"]["train_s"],
            "total_s": v.get("total_s"),
            "episodes": v["train"]["episodes"],
            "env_steps_per_s": v["train"]["env_steps_per_s"],
        }
        for s, v in data.get("per_seed", {}).items()
    }
    return {
        "path": str(path.relative_to(REPO)),
        "date": date,
        "date_source": source,
        "command": data.get("command"),
        "versions": data.get("versions", {}),
        "protocol": data.get("protocol", {}),
        "per_seed": per_seed,
    }
