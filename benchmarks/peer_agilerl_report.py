"""What benchmarks/peer_agilerl.py (AgileRL's MADDPG, the PyTorch peer for Table 1) ran with, and the files it writes.

The protocol's constants (`MAX_CYCLES`, `REACH_RADIUS`, `HP`, `NET_CONFIG`, `HP_SOURCE`), the versions recorded
(`versions`), the summary over seeds (`summarize`) and the results files (`write_results`: STEM.json and STEM.md,
each written atomically). Standard library and numpy only, no torch: the peer's own venv and the project's both
import it.

Hyperparameters (`HP`) are AgileRL's own for MADDPG on this env: the repository config
`configs/training/multi_agent/maddpg.yaml` (AgileRL/AgileRL on GitHub; its ENV_NAME is
`pettingzoo.mpe.simple_speaker_listener_v4`; it is the config AgileRL's multi-agent benchmarking script
and `agilerl.train` read): NUM_ENVS 16, Ornstein-Uhlenbeck action noise (EXPL_NOISE 0.1, MEAN_NOISE 0,
THETA 0.15, DT 0.01), BATCH_SIZE 64, LR_ACTOR 1e-4, LR_CRITIC 1e-3, GAMMA 0.95, MEMORY_SIZE 100_000,
LEARN_STEP 16, TAU 1e-3, LEARNING_DELAY 0. Two stored revisions of that file agree on all of these and
differ only in POP_SIZE (1 / 4), TORCH_COMPILE (default / off) and NET_CONFIG; we use the revision whose
NET_CONFIG leaves the output activation to AgileRL (GumbelSoftmax for Discrete spaces, as the MADDPG API
page docs.agilerl.com/en/latest/api/algorithms/maddpg.html says it selects automatically): latent_dim 64,
encoder MLP [64], head MLP [64, 64] ReLU (the other revision forces a Sigmoid output, meant for Box
actions).

The writes go through jaxmarl_pe/atomic.py loaded from its file: the peer's venv has no jax, and importing
`jaxmarl_pe.atomic` as a package module would run jaxmarl_pe/__init__.py, which imports jax; atomic.py itself is
standard library only.
"""

from __future__ import annotations

import importlib.util
import json
import pathlib
import platform
from importlib import metadata

import numpy as np

REPO = pathlib.Path(__file__).resolve().parent.parent
MAX_CYCLES = 25
REACH_RADIUS = 0.075 + 0.04  # listener size + landmark size (mpe2 scenario)

HP = {  # configs/training/multi_agent/maddpg.yaml (AgileRL/AgileRL), see the module docstring
    "NUM_ENVS": 16,
    "O_U_NOISE": True,
    "EXPL_NOISE": 0.1,
    "MEAN_NOISE": 0.0,
    "THETA": 0.15,
    "DT": 0.01,
    "BATCH_SIZE": 64,
    "LR_ACTOR": 1e-4,
    "LR_CRITIC": 1e-3,
    "GAMMA": 0.95,
    "MEMORY_SIZE": 100_000,
    "LEARN_STEP": 16,
    "TAU": 1e-3,
    "LEARNING_DELAY": 0,
    "POP_SIZE": 1,
    "TORCH_COMPILE": None,
}
NET_CONFIG = {
    "latent_dim": 64,
    "encoder_config": {"hidden_size": [64], "min_mlp_nodes": 64, "max_mlp_nodes": 500},
    "head_config": {
        "hidden_size": [64, 64],
        "activation": "ReLU",
        "min_hidden_layers": 1,
        "max_hidden_layers": 2,
        "min_mlp_nodes": 64,
        "max_mlp_nodes": 500,
    },
}
HP_SOURCE = (
    "AgileRL/AgileRL configs/training/multi_agent/maddpg.yaml (ENV_NAME "
    "pettingzoo.mpe.simple_speaker_listener_v4), revision with head [64, 64] and default output "
    "activation; loop as in docs.agilerl.com/en/latest/api/algorithms/maddpg.html and "
    "agilerl/training/train_multi_agent_off_policy.py"
)


def _load_atomic():
    """jaxmarl_pe/atomic.py as a module, loaded from its file (see the module docstring)."""
    spec = importlib.util.spec_from_file_location("jaxmarl_pe.atomic", REPO / "src" / "jaxmarl_pe" / "atomic.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


_atomic = _load_atomic()


def versions() -> dict:
    """{package: its installed version str, None when missing} of the peer's stack, with python and platform."""
    out = {"python": platform.python_version(), "platform": platform.platform()}
    for pkg in ("agilerl", "torch", "mpe2", "pettingzoo", "tensordict", "numpy", "gymnasium"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def summarize(per_seed: dict) -> dict:
    """{mode: {reach_pct | d_mean | d2_mean: {mean, std, n_seeds}}} over the seeds of `per_seed` ({seed str: {"eval":
    {mode: evaluate's dict}, ...}}) that evaluated the mode; std is the population one (numpy's default)."""
    out = {}
    for mode in ("stochastic", "agilerl_eval", "greedy"):
        rows = [r["eval"][mode] for r in per_seed.values() if mode in r.get("eval", {})]
        if rows:
            out[mode] = {
                k: {
                    "mean": float(np.mean([r[k] for r in rows])),
                    "std": float(np.std([r[k] for r in rows])),
                    "n_seeds": len(rows),
                }
                for k in ("reach_pct", "d_mean", "d2_mean")
            }
    return out


def write_results(out: pathlib.Path, result: dict) -> None:
    """Write `result` (peer_agilerl.main's dict) to out.json (`json.dumps(indent=2)` and a newline) and its report
    to out.md, each atomically, after setting result["summary"] to `summarize(result["per_seed"])`. out: the path
    stem; its folder is created when missing."""
    out.parent.mkdir(parents=True, exist_ok=True)
    result["summary"] = summarize(result["per_seed"])
    _atomic.write_text_atomic(out.with_suffix(".json"), json.dumps(result, indent=2) + "\n")
    v, p = result["versions"], result["protocol"]
    lines = [
        "# AgileRL MADDPG on mpe2 simple_speaker_listener_v4 (peer for Table 1)",
        "",
        f"Command: `{result['command']}`",
        "",
        f"Versions: agilerl {v['agilerl']}, torch {v['torch']}, mpe2 {v['mpe2']}, pettingzoo {v['pettingzoo']}, "
        f"python {v['python']}. CPU only, 1 torch thread, nice 15, shared 2-core machine (timings are "
        "under load from other jobs).",
        "",
        f"Protocol: {p['episodes_trained']} training episodes of {MAX_CYCLES} steps requested "
        f"({p['rounds']} rounds x {HP['NUM_ENVS']} envs), eval {p['eval_episodes']} episodes per mode; "
        f"reach = final listener-goal distance < {REACH_RADIUS:.3f}. Vectorization: {p['vec']}.",
        "",
        f"Hyperparameters ({HP_SOURCE}): "
        + ", ".join(f"{k}={v_}" for k, v_ in HP.items())
        + f"; NET_CONFIG={json.dumps(NET_CONFIG)}.",
        "",
        "Eval modes: stochastic = training-mode exploration (OU noise + Gumbel sample); agilerl_eval = "
        "AgileRL's eval mode (no OU noise, Gumbel sample still on); greedy = argmax of actor logits.",
        "",
        "| seed | mode | reach % | d | d^2 | train episodes | env steps | train s | env steps/s | total s |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for s, r in result["per_seed"].items():
        tr = r["train"]
        for mode, e in r.get("eval", {}).items():
            lines.append(
                f"| {s} | {mode} | {e['reach_pct']:.1f} | {e['d_mean']:.3f} | {e['d2_mean']:.4f} | "
                f"{tr['episodes']} | {tr['env_steps']} | {tr['train_s']:.0f} | "
                f"{tr['env_steps_per_s']:.0f} | {r['total_s']:.0f} |"
            )
    if result["summary"]:
        lines += ["", "| mode | reach % (mean ± std over seeds) | d | d^2 | seeds |", "|---|---|---|---|---|"]
        for mode, m in result["summary"].items():
            lines.append(
                f"| {mode} | {m['reach_pct']['mean']:.1f} ± {m['reach_pct']['std']:.1f} | "
                f"{m['d_mean']['mean']:.3f} ± {m['d_mean']['std']:.3f} | "
                f"{m['d2_mean']['mean']:.4f} ± {m['d2_mean']['std']:.4f} | {m['reach_pct']['n_seeds']} |"
            )
    _atomic.write_text_atomic(out.with_suffix(".md"), "\n".join(lines) + "\n")
