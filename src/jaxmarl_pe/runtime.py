"""Process-level XLA settings, applied once when `jaxmarl_pe` is imported, before JAX starts its backend.

JAX reads `XLA_FLAGS` when its first computation starts the backend, so these defaults take effect only if
nothing ran on JAX before `import jaxmarl_pe` (the CLI entry points always satisfy this). Each flag is added
only when `XLA_FLAGS` does not already name it, so a user's own value wins; `JAXMARL_PE_XLA_DEFAULTS=0`
turns all of them off.

* `--xla_cpu_experimental_ynn_fusion_type=` (empty: no YNNPACK fusions). jaxlib 0.10.2 routes the CPU dots
  of the MADDPG update through YNNPACK fusions; on this project's 2-core AMD EPYC (AVX2) XLA's own Eigen dots
  are faster for these shapes: one speaker-listener update round 8.8 -> 6.7 ms, and the [1024,64]x[64,64]
  matmul rate 28 -> 52 GFLOP/s (measured side by side in one process each, in the session of the
  speed issue; `benchmarks/results/profile_*.md` profiles the result). The results differ from YNNPACK's
  only by float32 rounding (another summation order), and stay bit-identical run to run.
* `--xla_force_host_platform_device_count=<usable cores>`: the CPU appears as one JAX device per core, so
  that `devices=auto` can split the seed axis of a sweep over them (`jaxmarl_pe.train`). A program placed
  on one device is unchanged by it.
"""
from __future__ import annotations

import os


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def default_flags() -> dict[str, str]:
    """{flag: value} that `apply_defaults` adds to XLA_FLAGS."""
    return {"--xla_cpu_experimental_ynn_fusion_type": "",
            "--xla_force_host_platform_device_count": str(usable_cores())}


def apply_defaults(environ=os.environ) -> str:
    """Add the missing `default_flags` to environ["XLA_FLAGS"] (unless JAXMARL_PE_XLA_DEFAULTS=0); returns it."""
    flags = environ.get("XLA_FLAGS", "")
    if environ.get("JAXMARL_PE_XLA_DEFAULTS", "1") == "0":
        return flags
    present = {part.split("=", 1)[0] for part in flags.split()}
    extra = [f"{name}={value}" for name, value in default_flags().items() if name not in present]
    if extra:
        environ["XLA_FLAGS"] = " ".join([flags] + extra).strip() if flags else " ".join(extra)
    return environ.get("XLA_FLAGS", "")
