"""`make bench` entry point: run the benchmark sections and write JSON + markdown to benchmarks/results/.

    python -m benchmarks.run                  # every section, full size
    python -m benchmarks.run --quick          # a fast subset of each section
    python -m benchmarks.run --tiny --out /tmp/bench   # every section at toy sizes: the plumbing (the tests)
    python -m benchmarks.run --only env --out /tmp/bench

A section is a module `benchmarks.<module>` exposing `run(quick: bool, tiny: bool = False) -> dict` (JSON-able)
and `markdown(result) -> str`; a section whose module does not exist yet is skipped with a note. Each
section writes `<name>.json` and `<name>.md` (`<name>_quick.*` with --quick, `<name>_tiny.*` with --tiny) under
--out, and all section's markdown is also printed, and `README.md` (`README_quick.md`, `README_tiny.md`) there
gathers the latest report of every section. tests/test_benchmarks.py runs every section with --tiny.
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import pathlib

from benchmarks import machine_info, write_results
from jaxmarl_pe.atomic import write_text_atomic

# section name -> module under benchmarks/. Add a section with one line.
SECTIONS = {
    "env": "env_throughput",
    "train": "train_throughput",
    "protocol": "protocol",  # the training CLI end to end, today's code against a baseline commit
    "compile_cache": "compile_cache",  # one iteration's compile from an empty and from a filled cache
    "init_compile": "init_compile",  # the initial state's first call: one default program against placement.place
    "checkpoint_memory": "checkpoint_memory",  # peak memory: background against synchronous saves, and a resume
}
DEFAULT_OUT = pathlib.Path(__file__).parent / "results"


def available(module: str) -> bool:
    """True when benchmarks.<module> exists (sections may be written later)."""
    return importlib.util.find_spec(f"benchmarks.{module}") is not None


def main(argv=None) -> dict:
    """Parse the CLI, run the chosen sections, write their results; returns {section: result}."""
    parser = argparse.ArgumentParser(description="jaxmarl_pe throughput benchmarks")
    parser.add_argument("--quick", action="store_true", help="a fast subset of every section")
    parser.add_argument("--tiny", action="store_true", help="every section at toy sizes (the plumbing, not the speed)")
    parser.add_argument("--only", choices=sorted(SECTIONS), action="append", help="run only this section (repeatable)")
    parser.add_argument("--out", type=pathlib.Path, default=DEFAULT_OUT, help=f"output folder (default {DEFAULT_OUT})")
    args = parser.parse_args(argv)
    if args.quick and args.tiny:
        parser.error("give at most one of --quick and --tiny")  # exit status 2, nothing written
    args.out.mkdir(parents=True, exist_ok=True)
    suffix = "_tiny" if args.tiny else "_quick" if args.quick else ""
    size = "tiny" if args.tiny else "quick" if args.quick else "full"
    results, reports = {}, []
    for name in args.only or list(SECTIONS):
        module = SECTIONS[name]
        if not available(module):
            print(f"[{name}] benchmarks/{module}.py does not exist yet: skipped")
            continue
        section = importlib.import_module(f"benchmarks.{module}")
        print(f"[{name}] running benchmarks.{module} ({size})", flush=True)
        result = section.run(args.quick, tiny=True) if args.tiny else section.run(args.quick)
        report = section.markdown(result)
        write_results(args.out, f"{name}{suffix}", result, report)
        results[name], reports = result, reports + [report]
        print(report, flush=True)
    if reports:
        # The summary gathers every section's latest report in the folder, so `--only` keeps the others.
        reports_here = [args.out / f"{n}{suffix}.md" for n in SECTIONS]
        parts = [p.read_text() for p in reports_here if p.exists()]
        info = machine_info()
        flag = "" if size == "full" else f" --{size}"
        header = (
            f"# jaxmarl_pe benchmarks{f' ({size})' if flag else ''}\n\nWritten by `python -m benchmarks.run"
            f"{flag}` (last run {info['date']}, commit {info['git_commit']}).\n\n"
        )
        write_text_atomic(args.out / f"README{suffix}.md", header + "\n".join(parts))
    return results


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    main()
