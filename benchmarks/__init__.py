"""Throughput benchmarks (`make bench` = `python -m benchmarks.run`); results go to benchmarks/results/."""

from __future__ import annotations

import datetime
import importlib.metadata
import os
import platform
import subprocess
import sys

# The environment as this process got it, before the benchmark entry points' `jaxmarl_pe.runtime.apply_defaults()`
# adds the XLA defaults to os.environ (`python -m benchmarks.<x>` imports this package first; `import jaxmarl_pe`
# itself adds nothing): benchmarks that start other code (benchmarks.protocol's baseline runs, whose older code
# may apply defaults of its own) pass this on, so each child applies its own code's defaults. Not known (None)
# when jaxmarl_pe was imported before this package, as a caller may have applied the defaults by then.
LAUNCH_XLA_FLAGS = None if "jaxmarl_pe" in sys.modules else os.environ.get("XLA_FLAGS")
LAUNCH_XLA_FLAGS_KNOWN = "jaxmarl_pe" not in sys.modules


def package_version(name: str) -> str | None:
    """Installed version of distribution `name`, or None when it is not installed."""
    try:
        return importlib.metadata.version(name)
    except importlib.metadata.PackageNotFoundError:
        return None


def machine_info() -> dict:
    """Versions, CPU count, device and date, recorded beside every benchmark result."""
    import jax

    def git(*args):
        try:
            return subprocess.run(["git", *args], capture_output=True, text=True, check=False).stdout.strip()
        except OSError:
            return ""

    commit = git("rev-parse", "--short", "HEAD") or None
    return {
        "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
        "jax": jax.__version__,
        "jaxlib": package_version("jaxlib"),
        "backend": jax.default_backend(),
        "devices": [str(d) for d in jax.devices()],
        "cpu_count": os.cpu_count(),
        "cpu_affinity": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
        "python": platform.python_version(),
        "platform": platform.platform(),
        "git_commit": commit,
        "git_dirty": bool(git("status", "--porcelain", "--untracked-files=no")) if commit else None,
    }


def write_results(out, stem: str, result: dict, report: str) -> None:
    """Write a benchmark's `<out>/<stem>.json` (`json.dumps(result, indent=1)` and a newline) and `<stem>.md`
    (`report`), each atomically (`jaxmarl_pe.atomic`), creating `out` when it is missing."""
    import json
    import pathlib

    from jaxmarl_pe.atomic import write_text_atomic  # here: importing this package imports no jaxmarl_pe

    out = pathlib.Path(out)
    out.mkdir(parents=True, exist_ok=True)
    write_text_atomic(out / f"{stem}.json", json.dumps(result, indent=1) + "\n")
    write_text_atomic(out / f"{stem}.md", report)
