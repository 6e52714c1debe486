"""Process-level XLA settings: the command lines' defaults, and a library user's one opt-in.

`import jaxmarl_pe` changes nothing in the process: XLA_FLAGS, the compilation cache and `jax.devices()` stay as
they were (tests/test_runtime.py checks it in a fresh process). The command-line entry points (`python -m
jaxmarl_pe.train`, `.evaluate`, `.render`, `.export`, `.prune`, `.demo`, the benchmarks and the experiments) call
`apply_defaults()` first thing under `if __name__ == "__main__":`, before any JAX computation. A library user
opts in with the same one call, before the program's first JAX computation:

    import jaxmarl_pe.runtime
    jaxmarl_pe.runtime.apply_defaults()

JAX reads `XLA_FLAGS` when its first computation starts the backend, so the flags take effect only if nothing
ran on JAX before the call (importing the library's modules runs nothing). Each flag is added only when
`XLA_FLAGS` does not already name it, so a user's own value wins; `JAXMARL_PE_XLA_DEFAULTS=0` turns all of them
off.

* `--xla_cpu_experimental_ynn_fusion_type=` (empty: no YNNPACK fusions). jaxlib 0.10.2 routes the CPU dots
  of the MADDPG update through YNNPACK fusions; on this project's 2-core AMD EPYC (AVX2) XLA's own Eigen dots
  are faster for these shapes: one speaker-listener update round 8.8 -> 6.7 ms, and the [1024,64]x[64,64]
  matmul rate 28 -> 52 GFLOP/s (measured side by side in one process each, in the session of the
  speed issue; `benchmarks/results/profile_*.md` profiles the result). The dots round otherwise than
  YNNPACK's (another summation order), and a training run's updates amplify such per-operation float32
  differences, so a run need not give YNNPACK's bits; it stays bit-identical run to run. No test compares the
  two.
* `--xla_force_host_platform_device_count=<usable cores>`: the CPU appears as one JAX device per core, so
  that `devices=auto` can split the seed axis of a sweep over them (`jaxmarl_pe.train`). A program placed
  on one device is unchanged by it.

Compiled programs are also kept on disk (JAX's persistent compilation cache), so a second run of the same
configuration, a resume, or an evaluation of a finished run skips XLA's compile: the speaker-listener
iteration's 25.9 s compile becomes a 1.2 s load (`benchmarks/compile_cache.py`, measured under load). The
directory is `$JAXMARL_PE_CACHE_DIR`, else `$XDG_CACHE_HOME/jaxmarl_pe/xla`, else `~/.cache/jaxmarl_pe/xla`,
capped at 2 GiB (least recently used entries go first). A user's own `JAX_COMPILATION_CACHE_DIR` wins, and
`JAXMARL_PE_XLA_DEFAULTS=0` turns this off too. The cache key covers the program, the XLA flags and the devices,
and a cached executable computes bit for bit what a fresh compile does (the determinism and resume tests run
with it on).
"""

from __future__ import annotations

import os
import sys


def usable_cores() -> int:
    """CPU cores this process may run on (its affinity mask where the OS has one)."""
    return len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)


def default_flags() -> dict[str, str]:
    """{flag: value} that `apply_defaults` adds to XLA_FLAGS."""
    return {"--xla_cpu_experimental_ynn_fusion_type": "", "--xla_force_host_platform_device_count": str(usable_cores())}


CACHE_MAX_BYTES = 2 * 2**30


def cache_dir(environ=os.environ) -> str:
    """The persistent compilation cache's default directory (see the module docstring)."""
    if environ.get("JAXMARL_PE_CACHE_DIR"):
        return environ["JAXMARL_PE_CACHE_DIR"]
    base = environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return os.path.join(base, "jaxmarl_pe", "xla")


def apply_defaults(environ=os.environ) -> str:
    """The one opt-in to the command lines' settings (module docstring): add the missing `default_flags` to
    environ["XLA_FLAGS"] and the compilation cache settings to environ (unless JAXMARL_PE_XLA_DEFAULTS=0);
    returns XLA_FLAGS. Call it before the process's first JAX computation; a second call changes nothing.

    JAX reads JAX_COMPILATION_CACHE_DIR and JAX_COMPILATION_CACHE_MAX_SIZE when it is first imported; where it
    already is, the same values go to jax.config (they matter only at the first compile).
    """
    flags = environ.get("XLA_FLAGS", "")
    if environ.get("JAXMARL_PE_XLA_DEFAULTS", "1") == "0":
        return flags
    if "JAX_COMPILATION_CACHE_DIR" not in environ:
        environ["JAX_COMPILATION_CACHE_DIR"] = cache_dir(environ)
        environ.setdefault("JAX_COMPILATION_CACHE_MAX_SIZE", str(CACHE_MAX_BYTES))
        jax = sys.modules.get("jax")
        if jax is not None and environ is os.environ:
            jax.config.update("jax_compilation_cache_dir", environ["JAX_COMPILATION_CACHE_DIR"])
            jax.config.update("jax_compilation_cache_max_size", int(environ["JAX_COMPILATION_CACHE_MAX_SIZE"]))
    present = {part.split("=", 1)[0] for part in flags.split()}
    extra = [f"{name}={value}" for name, value in default_flags().items() if name not in present]
    if extra:
        environ["XLA_FLAGS"] = " ".join([flags] + extra).strip() if flags else " ".join(extra)
    return environ.get("XLA_FLAGS", "")
