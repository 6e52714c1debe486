"""A short training run whose every output is pinned: `tests/fixtures/learner_pin.npz`.

The learner interface of issue 9 moves MADDPG and DDPG behind a protocol without changing them; this run pins
what they computed before the move. simple_tag with DDPG predators against a MADDPG prey covers both critics, two
groups and the sequential order; 2 seeds vmapped, 4 iterations of 20 episodes, 10 update rounds each after the
warm-up. The file holds every leaf of the final learners, the per-iteration outputs, and `__fingerprint__`: the
fingerprints (`fingerprint()`) of the machines and compiles on which the pre-interface code gave exactly these bits.
Where this machine's fingerprint is listed, the test demands every bit; elsewhere it skips, saying why.

Regenerate (only when a change of results is intended, and say so in the commit):
    .venv/bin/python tests/learner_pin.py --write
List one more machine: run the pre-interface code (commit 9668c50) there, with this file, and add its fingerprint
only if its bits equal the file's (CHECKOUT: this checkout's absolute path):
    git worktree add --detach /tmp/pin 9668c50 && cp tests/learner_pin.py /tmp/pin/tests/
    cd /tmp/pin && PYTHONPATH=src CHECKOUT/.venv/bin/python tests/learner_pin.py --add-machine CHECKOUT
    cd CHECKOUT && git worktree remove --force /tmp/pin
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import platform
import subprocess
import sys

sys.path.insert(0, str(pathlib.Path(__file__).parent))
import conftest  # noqa: E402,F401  (the session's compile settings, before jax starts its backend)

# conftest stays first: it sets JAX_COMPILATION_CACHE_DIR, which jax reads when imported
# isort: split
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

from jaxmarl_pe.config import compose  # noqa: E402
from jaxmarl_pe.placement import INIT_COMPILER_OPTIONS  # noqa: E402
from jaxmarl_pe.train import make_train  # noqa: E402

PATH = pathlib.Path(__file__).parent / "fixtures" / "learner_pin.npz"
PINNED_AT = "9668c50"  # the commit whose code made the file: the last before the learner interface
# algo=maddpg: the preset the pin was made with (openai's recipe, conf/train.yaml's default then; tuned_matd3_bound is
# now), named so that the change of that default left the pinned configuration. 9668c50, where `--add-machine` runs
# this file, has the preset too.
OVERRIDES = [
    "scenario=simple_tag",
    "algo=maddpg",
    "good=maddpg",
    "adversary=ddpg",
    "episodes=80",
    "log_every=20",
    "warmup=200",
    "batch_size=32",
    "buffer_size=2000",
    "update_every=50",
    "num_envs=2",
    "scenario.hidden=[16,16]",
    "progress=false",
    "tensorboard=false",
]
SEEDS = (3, 4)
# The pin was made with XLA's fusion emitters; the suite's cheap build turns them off (conftest.CHEAP_COMPILE). The
# pinned run compiles with them on again (compiler options override XLA_FLAGS), so its build is the one listed, and
# the fingerprint leaves that flag out of XLA_FLAGS. With the flag in XLA_FLAGS and these options, run_pin gives
# the bits of a process without the flag (all 106 arrays, checked when the flag was added); without the options,
# 100 of them differ. (conftest.FUSION_EMITTERS, written out: `--add-machine` runs this file beside an older conftest.)
PIN_COMPILE = {"xla_cpu_use_fusion_emitters": True}
EMITTERS_OFF = "--xla_cpu_use_fusion_emitters=false"


def fingerprint() -> str:
    """What decides the bits: the CPU (model and instruction-set flags), jax and jaxlib, and the XLA flags."""
    cpu, flags = platform.processor() or platform.machine(), ""
    try:
        info = pathlib.Path("/proc/cpuinfo").read_text().splitlines()
        cpu = next((line.split(":", 1)[1].strip() for line in info if line.startswith("model name")), cpu)
        flags = next((line.split(":", 1)[1].strip() for line in info if line.startswith("flags")), "")
    except OSError:
        pass
    import jaxlib

    isa = hashlib.sha256(" ".join(sorted(flags.split())).encode()).hexdigest()[:12]
    return (
        f"{cpu} (isa {isa}) | jax {jax.__version__} jaxlib {jaxlib.__version__} | "
        f"XLA_FLAGS={' '.join(f for f in os.environ.get('XLA_FLAGS', '').split() if f != EMITTERS_OFF)}"
    )


def run_pin() -> dict[str, np.ndarray]:
    """{name: array}: every leaf of the final learners' networks ([2 seeds, ...]) and of the per-iteration outputs."""
    tr = make_train(compose(OVERRIDES))
    keys = jax.vmap(jax.random.key)(jnp.asarray(SEEDS))
    learners = jax.jit(jax.vmap(tr.init_learners), compiler_options={**INIT_COMPILER_OPTIONS, **PIN_COMPILE})(keys)
    runner, out = jax.jit(jax.vmap(tr.run), compiler_options=PIN_COMPILE)(keys, learners)
    arrays = {}
    for prefix, tree in (("learners", runner.learners.agents), ("out", out)):  # the networks, not the replay
        for path, leaf in jax.tree_util.tree_leaves_with_path(jax.device_get(tree)):
            arrays[prefix + jax.tree_util.keystr(path)] = np.asarray(leaf)
    return arrays


def same_bits(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal dtype, shape and bytes (so -0.0 differs from 0.0, and a NaN equals only the same NaN)."""
    a, b = np.asarray(a), np.asarray(b)
    return a.dtype == b.dtype and a.shape == b.shape and a.tobytes() == b.tobytes()


def load(path=PATH) -> tuple[list[str], dict[str, np.ndarray]]:
    """(the listed fingerprints, {name: array}) of a pin file."""
    with np.load(path) as npz:
        arrays = {name: npz[name] for name in npz.files}
    return [str(f) for f in np.atleast_1d(arrays.pop("__fingerprint__"))], arrays


def _add_machine(checkout: pathlib.Path) -> str:
    """Run this (pre-interface) code, and list this machine in `checkout`'s pin file if every bit agrees."""
    head = subprocess.run(["git", "rev-parse", "HEAD"], capture_output=True, text=True, cwd=PATH.parent).stdout
    pinned = subprocess.run(["git", "rev-parse", PINNED_AT], capture_output=True, text=True, cwd=PATH.parent).stdout
    if not head.strip() or head != pinned:
        sys.exit(f"run this in a worktree of {PINNED_AT} (the pre-interface code), not at {head.strip()[:7]!r}")
    path = checkout.resolve() / "tests" / "fixtures" / PATH.name
    listed, golden = load(path)
    arrays = run_pin()
    differ = sorted(set(arrays) ^ set(golden)) or [k for k in arrays if not same_bits(arrays[k], golden[k])]
    if differ:
        sys.exit(f"not listed: {len(differ)} arrays differ on this machine, e.g. {differ[:3]}")
    if fingerprint() not in listed:
        listed.append(fingerprint())
        np.savez_compressed(path, __fingerprint__=np.asarray(listed), **golden)
    return f"{path}: {len(arrays)} arrays agree; listed {len(listed)} fingerprints"


if __name__ == "__main__":
    if sys.argv[1:] == ["--write"]:
        arrays = run_pin()
        np.savez_compressed(PATH, __fingerprint__=np.asarray([fingerprint()]), **arrays)
        print(f"wrote {PATH} ({len(arrays)} arrays): {fingerprint()}")
    elif len(sys.argv) == 3 and sys.argv[1] == "--add-machine":
        print(_add_machine(pathlib.Path(sys.argv[2])))
    else:
        sys.exit("usage: python tests/learner_pin.py --write | --add-machine CHECKOUT")
