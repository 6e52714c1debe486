"""Why a trained listener does not settle on the goal: behaviour near the goal, per seed.

    python -m experiments.table1_diagnose runs/table1_study/lr1e-3 [more run dirs...]

For each run's last checkpoint and each seed, 500 fresh episodes (evaluation key 777, apart from the
training keys) with stochastic and with deterministic actions. It measures:
* the median listener-goal distance at steps 1, 5, 9, ..., 25 (does it plateau, and where);
* near the goal (d < 0.25): the listener policy's probability of the no-op, its largest action
  probability, and its speed;
* at the last step: the offset from the goal, split into the part pointing at the mean of the
  other two landmarks (a hedge between landmarks) and the rest, and the radial and tangential speed
  (orbiting or jittering in place);
* the share of final steps with a deterministic two-action limit cycle (the argmax alternating
  between two moves over the last 6 steps).
* the critic's preference: with the listener placed at distance r from the goal (r = 0 to 0.5, random
  direction, at rest, the speaker's argmax message), the share of states whose highest-Q one-hot
  move is the one pointing most toward the goal, and the same for the actor's most likely move.
Writes experiments/results/table1_diagnosis.{json,md}.
"""

from __future__ import annotations

import pathlib
import sys

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.atomic import write_json_atomic, write_text_atomic

ROOT = pathlib.Path(__file__).resolve().parents[1]
RESULTS = ROOT / "experiments" / "results"
EPISODES, KEY = 500, 777


def load(run_dir):
    from jaxmarl_pe.evaluate import load_run

    config, tr, runner, _ = load_run(run_dir)
    return config, tr, runner.learners


def rollout(tr, deterministic):
    env, learner = tr.env, tr.learner

    def run(learners, key):
        k0, k1 = jax.random.split(key)
        obs, state = jax.vmap(env.reset_arrays)(jax.random.split(k0, EPISODES))

        def body(carry, k):
            obs, state = carry
            acts = learner.act(k, learners, obs, deterministic=deterministic)
            probs = jax.nn.softmax(learner.logits(1, learners.agents[1].actor, obs[1])[:, 0])
            obs, state, _, m = jax.vmap(env.step_env)(state, acts)
            offset = state.p_pos[:, 1] - state.p_pos[jnp.arange(EPISODES), 2 + state.goal]
            return (obs, state), {
                "dist": m["dist"],
                "speed": m["speed"],
                "probs": probs,
                "offset": offset,
                "vel": state.p_vel[:, 1],
                "move": jnp.argmax(acts[1][:, 0], -1),
                "landmarks": state.p_pos[:, 2:],
                "goal": state.goal,
            }

        return jax.lax.scan(body, (obs, state), jax.random.split(k1, 25))[1]

    return jax.jit(jax.vmap(run))


MOVES = np.array([[0, 0], [-1, 0], [1, 0], [0, -1], [0, 1]], np.float32)  # mpe2's Discrete move directions
RADII = (0.05, 0.1, 0.2, 0.3, 0.5)


def critic_probe(tr, learners, radius, n=400):
    """[S] shares of states whose critic argmax / actor argmax move points most toward the goal, at `radius`."""
    env, learner = tr.env, tr.learner
    _, state = jax.vmap(env.reset_arrays)(jax.random.split(jax.random.key(KEY + 1), n))
    theta = jax.random.uniform(jax.random.key(KEY + 2), (n,)) * 2 * np.pi
    unit = jnp.stack([jnp.cos(theta), jnp.sin(theta)], -1)
    goal = state.p_pos[jnp.arange(n), 2 + state.goal]
    state = state.replace(p_pos=state.p_pos.at[:, 1].set(goal + radius * unit), p_vel=jnp.zeros_like(state.p_pos))
    best = jnp.argmax(jnp.asarray(MOVES) @ (-unit).T, 0)  # [n] the move most toward the goal

    def one_seed(lrn):
        obs = jax.vmap(env.observations)(state)
        msg = learner.act(jax.random.key(0), lrn, obs, deterministic=True)[0]
        obs = jax.vmap(env.observations)(state.replace(c=state.c.at[:, 0].set(msg[:, 0])))
        critic = jax.tree.map(lambda x: x[0], lrn.agents[1].critic)
        moments = None if lrn.agents[1].popart is None else lrn.agents[1].popart[0]  # critic_norm=popart's
        q = jnp.stack(
            [
                learner.q_value(
                    learner.specs[1], critic, obs, (msg, jnp.broadcast_to(jax.nn.one_hot(k, 5), (n, 1, 5))), moments
                )
                for k in range(5)
            ],
            -1,
        )
        actor = jnp.argmax(learner.logits(1, lrn.agents[1].actor, obs[1])[:, 0], -1)
        return jnp.mean(jnp.argmax(q, -1) == best), jnp.mean(actor == best)

    return jax.device_get(jax.jit(jax.vmap(one_seed))(learners))


def seed_stats(o) -> dict:
    """o: one seed's per-step arrays [25, E, ...] -> scalar statistics."""
    near = o["dist"] < 0.25
    off, vel = o["offset"][-1], o["vel"][-1]
    r = np.linalg.norm(off, axis=-1)
    lm, goal = o["landmarks"][-1], o["goal"][-1]
    goal_pos = lm[np.arange(len(goal)), goal]
    toward = (lm.sum(1) - goal_pos) / 2 - goal_pos
    toward /= np.linalg.norm(toward, axis=-1, keepdims=True)
    unit = off / np.maximum(r, 1e-9)[:, None]
    last = o["move"][-6:]  # [6, E]
    alternating = (last[0::2] == last[0]).all(0) & (last[1::2] == last[1]).all(0) & (last[0] != last[1])
    return {
        "median_dist_by_step": [float(np.median(o["dist"][t])) for t in range(0, 25, 4)],
        "near_goal_p_noop": float(o["probs"][near][:, 0].mean()) if near.any() else None,
        "near_goal_p_max": float(o["probs"][near].max(-1).mean()) if near.any() else None,
        "near_goal_speed": float(o["speed"][near].mean()) if near.any() else None,
        "final_offset_median": float(np.median(r)),
        "final_offset_toward_other_landmarks_median": float(np.median((off * toward).sum(-1))),
        "final_radial_speed_median": float(np.median((vel * unit).sum(-1))),
        "final_tangential_speed_median": float(np.median(np.abs(unit[:, 0] * vel[:, 1] - unit[:, 1] * vel[:, 0]))),
        "final_two_move_cycle_pct": 100.0 * float(alternating.mean()),
    }


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        print("error: give one or more run directories", file=sys.stderr)
        return 2
    out = {
        "command": "python -m experiments.table1_diagnose " + " ".join(argv),
        "episodes_per_seed": EPISODES,
        "eval_key": KEY,
        "runs": {},
    }
    lines = [
        "# Listener behaviour near the goal",
        "",
        f"Command: `{out['command']}`. {EPISODES} episodes per seed; "
        "medians over episodes, then the mean over seeds (every seed in `table1_diagnosis.json`).",
        "",
        "| run | actions | median d at steps 1,5,..,25 | P(no-op) near goal | max prob near goal | "
        "speed near goal | final offset | of it toward other landmarks | tangential / radial speed | "
        "2-move cycle % |",
        "|---|---|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    probe_lines = [
        "",
        "Share of states (%) whose best one-hot move points toward the goal, critic / actor, with the "
        "listener at rest at distance r from the goal (400 states per seed, mean over seeds; a preference "
        "unrelated to the goal scores 20%, one of the five moves):",
        "",
        "| run | " + " | ".join(f"r = {r:g}" for r in RADII) + " |",
        "|---|" + "---:|" * len(RADII),
    ]
    for arg in argv:
        run_dir = pathlib.Path(arg)
        config, tr, learners = load(run_dir)
        keys = jax.random.split(jax.random.key(KEY), config.num_seeds)
        entry = {}
        for actions in ("stochastic", "deterministic"):
            o = jax.device_get(rollout(tr, actions == "deterministic")(learners, keys))
            per_seed = [seed_stats({k: np.asarray(v[s]) for k, v in o.items()}) for s in range(config.num_seeds)]
            mean = {
                k: (np.mean([p[k] for p in per_seed], 0).tolist() if per_seed[0][k] is not None else None)
                for k in per_seed[0]
            }
            entry[actions] = {"per_seed": per_seed, "mean": mean}
            f = lambda k, d=2: "–" if mean[k] is None else f"{mean[k]:.{d}f}"  # noqa: E731
            lines.append(
                f"| `{run_dir.name}` | {actions} | "
                f"{' '.join(f'{x:.2f}' for x in mean['median_dist_by_step'])} | "
                f"{f('near_goal_p_noop')} | {f('near_goal_p_max')} | {f('near_goal_speed')} | "
                f"{f('final_offset_median', 3)} | {f('final_offset_toward_other_landmarks_median', 3)} | "
                f"{f('final_tangential_speed_median')} / {f('final_radial_speed_median')} | "
                f"{f('final_two_move_cycle_pct', 0)} |"
            )
        probes = {r: critic_probe(tr, learners, r) for r in RADII}
        entry["toward_goal_pct"] = {
            f"{r:g}": {
                "critic_per_seed": (100 * np.asarray(c)).tolist(),
                "actor_per_seed": (100 * np.asarray(a)).tolist(),
            }
            for r, (c, a) in probes.items()
        }
        probe_lines.append(
            f"| `{run_dir.name}` | "
            + " | ".join(f"{100 * np.mean(c):.0f} / {100 * np.mean(a):.0f}" for c, a in probes.values())
            + " |"
        )
        out["runs"][run_dir.name] = entry
    RESULTS.mkdir(parents=True, exist_ok=True)
    write_json_atomic(RESULTS / "table1_diagnosis.json", out)
    lines += probe_lines
    write_text_atomic(RESULTS / "table1_diagnosis.md", "\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    raise SystemExit(main())
