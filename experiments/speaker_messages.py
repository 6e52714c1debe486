"""Does the speaker's message name the goal? The signalling game inside Table 1, per seed of trained runs.

    python -m experiments.speaker_messages --names t1+tuned_matd3_bound,t1+tuned_twin --runs runs/preset_study \\
        [--episodes 3000] [--eval-seed 12345] [--results experiments/results]

Cooperative communication is a signalling game: the speaker sees the goal's colour, the listener sees the message.
A seed can stop in a pooling equilibrium, where the speaker sends one message for two goals and the listener, unable
to tell them apart, picks one of the two landmarks. Neither agent gains by changing alone (a new message for one of
the pooled goals already means something else to the listener), so the plateau lasts. Per seed of a run's last
checkpoint (`evaluate.load_run`), over N fresh episodes (keys `evaluate.eval_keys(--eval-seed)`, apart from
training's):
* P(message | goal): the speaker policy's softmax at t = 0 (its observation is the goal's colour, the same at every
  step), averaged over the episodes of each goal;
* I(goal; message) in bits (log2 3 = 1.585 when each goal has its own message), from the mixture of those
  distributions under the uniform goal prior;
* the pooled goals: pairs of goals that both send one message with probability over 1/2;
* P(listener ends nearest landmark k | goal), stochastic actions, after the 25 steps;
* the target reach % of those episodes (listener within 0.115 of the goal at the end).
Writes <results>/speaker_messages.{json,md}, merged by run name with what is there.
"""

from __future__ import annotations

import argparse
import json
import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from experiments import runner

GOALS = 3
REACH = 0.115  # Table 1's target radius


def rollout(tr, episodes: int):
    """(learners [ReplayState of one seed], key) -> (P(message) [E, M], goal [E], nearest landmark [E], final
    listener-goal distance [E]) of `episodes` stochastic episodes of speaker-listener."""
    env, learner = tr.env, tr.learner

    def run(learners, key):
        k0, k1 = jax.random.split(key)
        obs, state = jax.vmap(env.reset_arrays)(jax.random.split(k0, episodes))
        message = jax.nn.softmax(learner.logits(0, learners.agents[0].actor, obs[0])[:, 0])

        def body(carry, k):
            obs, state = carry
            acts = learner.act(k, learners, obs, deterministic=False)
            obs, state, _, _ = jax.vmap(env.step_env)(state, acts)
            return (obs, state), None

        (_, state), _ = jax.lax.scan(body, (obs, state), jax.random.split(k1, env.max_steps))
        d = jnp.linalg.norm(state.p_pos[:, 1:2] - state.p_pos[:, 2:], axis=-1)  # [E, landmarks]
        return message, state.goal, jnp.argmin(d, -1), d[jnp.arange(episodes), state.goal]

    return jax.jit(jax.vmap(run))


def mutual_information_bits(p_msg_given_goal: np.ndarray) -> float:
    """I(goal; message) in bits of P(message | goal) [G, M] under a uniform goal prior."""
    p = np.asarray(p_msg_given_goal, float)
    marginal = p.mean(0)
    with np.errstate(divide="ignore", invalid="ignore"):
        terms = np.where(p > 0, p * np.log2(p / marginal), 0.0)
    return float(terms.sum() / p.shape[0])


def pooled_goals(p_msg_given_goal: np.ndarray) -> list:
    """[(g, h)] pairs of goals g < h that send the same message with probability over 1/2 each (an untrained
    speaker, near 1/3 everywhere, pools none)."""
    p = np.asarray(p_msg_given_goal)
    top = np.argmax(p, -1)
    sure = p[np.arange(len(top)), top] > 0.5
    return [(g, h) for g in range(len(top)) for h in range(g + 1, len(top)) if top[g] == top[h] and sure[g] and sure[h]]


def seed_summary(message, goal, nearest, dist) -> dict:
    """One seed's arrays [E, ...] -> its table entry."""
    p = np.stack([message[goal == g].mean(0) for g in range(GOALS)])
    choice = np.stack(
        [np.bincount(nearest[goal == g], minlength=GOALS) / max(1, (goal == g).sum()) for g in range(GOALS)]
    )
    return {
        "p_message_given_goal": np.round(p, 4).tolist(),
        "mutual_information_bits": mutual_information_bits(p),
        "pooled_goals": pooled_goals(p),
        "p_nearest_given_goal": np.round(choice, 4).tolist(),
        "target_reach_pct": 100.0 * float((dist < REACH).mean()),
    }


def measure(run_dir: pathlib.Path, episodes: int, eval_seed: int) -> dict:
    """{"seeds": {seed: summary}} of one run's last checkpoint."""
    from jaxmarl_pe.evaluate import eval_keys, load_run

    config, tr, state, _ = load_run(run_dir)
    if config.scenario != "simple_speaker_listener":
        raise ValueError(f"run {run_dir} is scenario={config.scenario!r}; valid: simple_speaker_listener")
    out = jax.device_get(rollout(tr, episodes)(state.learners, eval_keys(eval_seed, config.num_seeds)))
    arrays = [np.asarray(x) for x in out]
    return {"seeds": {str(config.seed + s): seed_summary(*(x[s] for x in arrays)) for s in range(config.num_seeds)}}


def markdown(results: dict) -> str:
    """The report: a row per run and seed."""
    lines = [
        "# Does the speaker's message name the goal? (Table 1's signalling game)",
        "",
        "Written by `python -m experiments.speaker_messages` (each run's command and commit in "
        "`speaker_messages.json`). Per seed of each run's last checkpoint: I(goal; message) in bits (1.585 when each "
        "of the 3 goals has its own message), the goals that both send one message with probability over 1/2 "
        "(pooled), the "
        "speaker's P(message | goal) and the listener's P(ends nearest landmark k | goal), one row per goal, and "
        "the target reach % of the same episodes (stochastic actions).",
        "",
        "| run | seed | reach % | I(goal; msg) bits | pooled goals | P(msg \\| goal) | P(nearest \\| goal) |",
        "|---|---:|---:|---:|---|---|---|",
    ]
    fmt = lambda m: " / ".join(" ".join(f"{v:.2f}" for v in row) for row in m)  # noqa: E731
    for name, entry in results.items():
        if "error" in entry:
            lines.append(f"| `{name}` | | | | {entry['error']} | | |")
            continue
        for seed, s in entry["seeds"].items():
            pooled = ", ".join(f"{g}+{h}" for g, h in s["pooled_goals"]) or "none"
            lines.append(
                f"| `{name}` | {seed} | {s['target_reach_pct']:.1f} | {s['mutual_information_bits']:.3f} | {pooled} "
                f"| {fmt(s['p_message_given_goal'])} | {fmt(s['p_nearest_given_goal'])} |"
            )
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    """The command line: measure --names' runs into <results>/speaker_messages.{json,md}."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--names", required=True, help="comma-separated run directories under --runs")
    p.add_argument("--runs", default=str(runner.ROOT / "runs" / "preset_study"))
    p.add_argument("--episodes", type=int, default=3000)
    p.add_argument("--eval-seed", type=int, default=12345)
    p.add_argument("--results", default=str(runner.RESULTS))
    args = p.parse_args(argv)
    if args.episodes < 1:
        print(f"error: --episodes {args.episodes}; valid: a count of 1 or more", file=sys.stderr)
        return 2
    from jaxmarl_pe.atomic import write_json_atomic, write_text_atomic

    out_dir = pathlib.Path(args.results)
    path = out_dir / "speaker_messages.json"
    results = json.loads(path.read_text()) if path.is_file() else {}
    commit, command = runner.git_head(), runner.command_line("speaker_messages", argv)
    for n in [n for n in args.names.split(",") if n]:
        entry = {"command": command, "commit": commit, "eval_seed": args.eval_seed, "episodes": args.episodes}
        try:
            entry.update(measure(pathlib.Path(args.runs) / n, args.episodes, args.eval_seed))
        except Exception as err:  # a run that cannot be loaded is reported, and the others go on
            entry["error"] = f"{type(err).__name__}: {err}"
            print(f"{n}: {entry['error']}", file=sys.stderr, flush=True)
        results[n] = entry
        for seed, s in entry.get("seeds", {}).items():
            print(
                f"{n} seed {seed}: reach {s['target_reach_pct']:.1f}% I {s['mutual_information_bits']:.3f} bits "
                f"pooled {s['pooled_goals']}",
                flush=True,
            )
    out_dir.mkdir(parents=True, exist_ok=True)
    write_json_atomic(path, results)
    write_text_atomic(out_dir / "speaker_messages.md", markdown(results))
    print(f"wrote {out_dir}/speaker_messages.{{json,md}}")
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    sys.exit(main())
