"""Export a run's actors for NumPy or PyTorch:
`python -m jaxmarl_pe.export run=<dir> [format=npz|safetensors] [out=...]`.

Writes the actor parameters of the run's last checkpoint, per agent group and training seed, to
`out` (default `<run>/actors.npz` or `<run>/actors.safetensors`) and a JSON description beside it
(`actors.json`: scenario, variant, groups with their agents, observation and action sizes, action
chunks, layer shapes and activations, the array names and the forward pass). Both files are written
through temporary files and renamed, so a reader never sees half a file. Arrays are float32:

    <group>/seed_<seed>/layer_<i>/kernel   [n_g, in_i, out_i]   (row k: the group's k-th agent)
    <group>/seed_<seed>/layer_<i>/bias     [n_g, out_i]

Forward pass of agent k of a group (`numpy_actor` below; a PyTorch `nn.Linear` takes `kernel[k].T`):
`h = obs; h = relu(h @ kernel_i[k] + bias_i[k])` for every layer but the last, `logits = h @ kernel[k] + bias[k]`.
Actions from logits (`numpy_action`): per chunk (`chunks`, e.g. [5] movement or [5, 3] movement and
message) a Gumbel-softmax sample (what the trainer executes), its one-hot argmax (evaluate's
`actions=deterministic`) or softmax (`actions=softmax`); `sigmoid(logits)` for runs trained with
`algo.action_mode=continuous`. The vector is the action in mpe2's Box convention (see
`jaxmarl_pe.interop.policy` for the Discrete index).

Bad arguments end as one line on stderr naming the bad value and the valid choices, exit status 2,
before anything is loaded or written.
"""

from __future__ import annotations

import json
import pathlib
import sys

import numpy as np

from jaxmarl_pe import runtime
from jaxmarl_pe.atomic import atomic_path
from jaxmarl_pe.cli import ExitStatus, parse_pairs

FORMATS = {"npz": ".npz", "safetensors": ".safetensors"}
FORMAT_VERSION = 1


def actor_arrays(tr, learners, seeds) -> tuple[dict, list]:
    """({name: float32 array}, group descriptions) of every group's actors.

    tr: `jaxmarl_pe.train.Train` (env and learner); learners: tuple of GroupLearner with leaves
    [num_seeds, n_g, ...]; seeds: the training seed of each row of the seed axis.
    """
    arrays, groups = {}, []
    for gi, g in enumerate(tr.env.groups):
        params = learners[gi].actor["params"]
        names = sorted(params, key=lambda n: int(n.rsplit("_", 1)[1]))  # Dense_0, Dense_1, ... in call order
        layers = []
        for i, name in enumerate(names):
            kernel, bias = np.asarray(params[name]["kernel"], np.float32), np.asarray(params[name]["bias"], np.float32)
            layers.append(
                {
                    "kernel": list(kernel.shape[2:]),
                    "bias": list(bias.shape[2:]),
                    "activation": "linear" if i == len(names) - 1 else "relu",
                }
            )
            for s, seed in enumerate(seeds):
                arrays[f"{g.name}/seed_{seed}/layer_{i}/kernel"] = kernel[s]
                arrays[f"{g.name}/seed_{seed}/layer_{i}/bias"] = bias[s]
        spec = tr.learner.group_specs[gi][0]
        groups.append(
            {
                "name": g.name,
                "team": g.team,
                "agents": list(g.agents),
                "obs_dim": g.obs_dim,
                "act_dim": spec.act_dim,
                "chunks": list(spec.chunks),
                "mpe2_discrete_n": g.discrete_n,
                "layers": layers,
            }
        )
    return arrays, groups


def description(config, groups, seeds, checkpoint_episode, fmt: str, file_name: str) -> dict:
    """The JSON written beside the arrays."""
    return {
        "format_version": FORMAT_VERSION,
        "format": fmt,
        "file": file_name,
        "scenario": config.scenario,
        "variant": config.variant,
        "env": dict(config.env),
        "action_mode": config.learner.action_mode,
        "gumbel_temp": config.learner.gumbel_temp,
        "seeds": list(seeds),
        "checkpoint_episode": checkpoint_episode,
        "array_names": "<group>/seed_<seed>/layer_<i>/{kernel [n_g, in, out], bias [n_g, out]}",
        "forward": "h = obs; h = relu(h @ kernel_i[k] + bias_i[k]) for each layer but the last; "
        "logits = h @ kernel_last[k] + bias_last[k]; k = the agent's index in its group",
        "actions": "per chunk of `chunks`: Gumbel-softmax sample (training), one-hot argmax (deterministic) or "
        "softmax; sigmoid(logits) when action_mode is continuous. The vector is mpe2's Box action "
        "[movement(5), message]; mpe2's Discrete index is argmax(move) + 5 * argmax(message)",
        "groups": groups,
    }


def write_export(path: pathlib.Path, fmt: str, arrays: dict, meta: dict) -> pathlib.Path:
    """Write `arrays` to `path` (npz or safetensors) and `meta` to `path` with suffix .json, atomically.

    Returns the JSON path. Both are written to temporary files first; the data file is renamed into place first,
    then the JSON. An error before the renames leaves both files as they were and no temporary file.
    """
    path = pathlib.Path(path)
    json_path = path.with_suffix(".json")
    # the inner block's file is renamed first, when it ends; an error unwinds both, removing both temporary files
    with atomic_path(json_path) as tmp_json, atomic_path(path) as tmp_data:
        if fmt == "npz":
            with open(tmp_data, "wb") as f:
                np.savez(f, **arrays)
        else:
            from safetensors.numpy import save_file

            save_file(arrays, str(tmp_data), metadata={"jaxmarl_pe": json.dumps(meta)})
        with open(tmp_json, "w", encoding="utf-8") as f:
            f.write(json.dumps(meta, indent=2))
    return json_path


def load_arrays(path) -> tuple[dict, dict]:
    """({name: float32 array}, description) of an export (`.npz` or `.safetensors`; the JSON read beside it)."""
    path = pathlib.Path(path)
    meta = json.loads(path.with_suffix(".json").read_text())
    if path.suffix == ".npz":
        with np.load(path) as data:
            arrays = {k: data[k] for k in data.files}
    else:
        from safetensors.numpy import load_file

        arrays = load_file(str(path))
    return arrays, meta


def numpy_actor(path, group: str, seed: int | None = None):
    """Pure-NumPy actor of `group` from an export: returns logits(obs), obs [..., n_g, obs_dim] -> [..., n_g, act_dim].

    path: the `.npz` or `.safetensors` file; seed: a training seed of the run (default: the first).
    Row k of the group axis is the group's k-th agent (`meta["groups"][i]["agents"]`).
    """
    arrays, meta = load_arrays(path)
    spec = next((g for g in meta["groups"] if g["name"] == group), None)
    if spec is None:
        raise ValueError(f"unknown group {group!r}; valid groups: {[g['name'] for g in meta['groups']]}")
    seed = meta["seeds"][0] if seed is None else seed
    if seed not in meta["seeds"]:
        raise ValueError(f"seed={seed!r} is not one of the exported seeds {meta['seeds']}")
    layers = [
        (
            arrays[f"{group}/seed_{seed}/layer_{i}/kernel"],
            arrays[f"{group}/seed_{seed}/layer_{i}/bias"],
            layer["activation"],
        )
        for i, layer in enumerate(spec["layers"])
    ]

    def logits(obs):
        h = np.asarray(obs, np.float32)
        for kernel, bias, activation in layers:
            h = np.einsum("...ki,kio->...ko", h, kernel) + bias
            if activation == "relu":
                h = np.maximum(h, 0.0)
        return h

    return logits


def numpy_action(logits, chunks, mode: str = "deterministic", rng=None, temperature: float = 1.0):
    """Action vectors from logits [..., sum(chunks)]: per chunk "deterministic" (one-hot argmax), "softmax",
    "sample" (Gumbel-softmax with numpy Generator `rng`, as the trainer acts) or "sigmoid" (continuous mode)."""
    logits = np.asarray(logits, np.float32)
    if mode == "sigmoid":
        return 1.0 / (1.0 + np.exp(-logits))
    parts = np.split(logits, np.cumsum(chunks)[:-1], axis=-1)
    out = []
    for part in parts:
        if mode == "deterministic":
            out.append(np.eye(part.shape[-1], dtype=np.float32)[np.argmax(part, -1)])
            continue
        if mode == "sample":
            part = (part - np.log(-np.log(rng.uniform(size=part.shape)))) / temperature
        elif mode != "softmax":
            raise ValueError(f"mode={mode!r} is not one of ['deterministic', 'softmax', 'sample', 'sigmoid']")
        z = np.exp(part - part.max(-1, keepdims=True))
        out.append(z / z.sum(-1, keepdims=True))
    return np.concatenate(out, -1)


def check_options(opts: dict) -> tuple[pathlib.Path, str, pathlib.Path]:
    """(run_dir, format, out path) of the CLI options, the run's checkpoint aside; ValueError naming the bad value
    and the valid choices."""
    if opts["run"] is None:
        raise ValueError("run=<run directory> is required")
    run_dir = pathlib.Path(opts["run"])
    if not (run_dir / "config.json").is_file():
        raise ValueError(f"run={opts['run']!r} has no config.json (not a run directory)")
    fmt = opts["format"]
    if fmt not in FORMATS:
        raise ValueError(f"format={fmt!r} is not one of {list(FORMATS)}")
    if fmt == "safetensors":
        try:
            import safetensors.numpy  # noqa: F401
        except ImportError:
            raise ValueError(
                "format='safetensors' needs the safetensors package (pip install safetensors); "
                "valid formats without it: ['npz']"
            ) from None
    out = pathlib.Path(opts["out"]) if opts["out"] is not None else run_dir / f"actors{FORMATS[fmt]}"
    if out.suffix != FORMATS[fmt]:
        raise ValueError(f"out={str(out)!r} must end in {FORMATS[fmt]} for format={fmt!r}")
    if not out.parent.is_dir():
        raise ValueError(f"out={str(out)!r}: the directory {str(out.parent)!r} does not exist")
    return run_dir, fmt, out


def check_arguments(opts: dict) -> tuple[pathlib.Path, str, pathlib.Path]:
    """`check_options`, and the run has a checkpoint: everything `main` checks before it loads anything."""
    run_dir, fmt, out = check_options(opts)
    if not (run_dir / "checkpoints").is_dir() or not any((run_dir / "checkpoints").iterdir()):
        raise ValueError(f"run={opts['run']!r} has no checkpoint")
    return run_dir, fmt, out


def check(argv: list[str]) -> tuple[pathlib.Path, str, pathlib.Path]:
    """A dry run of the CLI words (tests/test_readme.py): the options and the run's config.json, with nothing
    loaded, compiled or written (the checkpoint is looked for by `main`). ValueError otherwise."""
    return check_options(parse_options(argv))


def export(run_dir, fmt: str = "npz", out=None) -> pathlib.Path:
    """Export the actors of run `run_dir`'s last checkpoint; returns the data file's path (see the module docstring)."""
    from jaxmarl_pe.evaluate import load_run, require_single_maddpg

    run_dir, fmt, out = check_arguments({"run": str(run_dir), "format": fmt, "out": None if out is None else str(out)})
    config, tr, runner, meta = load_run(run_dir)
    require_single_maddpg(tr, config, "run", run_dir, "export")
    seeds = list(range(config.seed, config.seed + config.num_seeds))
    arrays, groups = actor_arrays(tr, runner.learners.agents, seeds)
    write_export(out, fmt, arrays, description(config, groups, seeds, meta.get("episode"), fmt, out.name))
    return out


def parse_options(argv: list[str]) -> dict:
    """CLI `key=value` words -> {"run", "format", "out"} (defaults filled in); ValueError on any other word."""
    opts = {"run": None, "format": "npz", "out": None}
    pairs, bad = parse_pairs(argv, opts)
    if bad:
        raise ValueError(f"bad argument {bad[0]!r}; valid: {[f'{k}=...' for k in opts]}")
    return dict(opts, **dict(pairs))


def main(argv=None) -> int:
    """CLI entry point; returns the exit status (`cli.ExitStatus`: BAD_INPUT on bad arguments, else OK)."""
    try:
        run_dir, fmt, out = check_arguments(parse_options(sys.argv[1:] if argv is None else argv))
        path = export(run_dir, fmt, out)
    except ValueError as err:
        print(f"error: {err}", file=sys.stderr)
        return ExitStatus.BAD_INPUT
    print(f"wrote {path} and {path.with_suffix('.json')}")
    return ExitStatus.OK


if __name__ == "__main__":
    runtime.apply_defaults()  # the command line's XLA defaults, before any JAX computation (jaxmarl_pe.runtime)
    raise SystemExit(main())
