"""Are the critics honest? Each agent's Q(s_t, a_t) against the Monte-Carlo return of the task it learns.

    python -m experiments.critic_honesty --names t1+tuned_twin,t4n2_mm+tuned_matd3 --runs runs/preset_study \\
        [--episodes 200] [--results experiments/results]

value_drift.py compares (1 - gamma) h^-1(mean logged critic output) / reward_scale with the episode's mean reward
per step. That is fair only when the reward is flat within an episode: the critics bootstrap through the 25-step
time limit (terminated is always False), so they learn the CONTINUING task, which goes on from wherever the
episode's 25th state is. Here, per seed of a run's last checkpoint (`evaluate.load_run`):
1. N episodes of the trained policy (stochastic actions, as in training; keys `evaluate.eval_keys(--eval-seed)`,
   apart from training's), with every step's joint obs and actions at t = 0..24;
2. the same policy rolled on past step 25 without a reset (`env.step_env`, the step counter held at 0; no
   scenario's observation or reward reads it) for H more steps, gamma^H < 1e-3 (gamma 0.95: H = 135), giving each
   agent's continuing return G_t = reward_scale x sum_{k<H} gamma^k r_{t+k}, and the truncated G_t^25 (to the
   episode's end only);
3. each agent's online critic Q(s_t, a_t), h^-1 undone per sample, the min and the mean of the twin heads;
4. per team (means over its agents, the 25 steps and the episodes): Q, G, G^25, Q / G, the per-step forms
   (1 - gamma) x . / reward_scale beside the realised reward per step, Q and G at t = 0, 5, 10, 24, and the
   Jensen check h^-1(mean h(Q)) (what value_drift reads, head 0) against mean Q. Means over seeds, 95% bootstrap.
Honest (issue 30's rule, `honest`): within a factor 2 of the reference, or, for a team whose reward crosses 0
(its scenario's `reward_signs`: both signs possible), within 0.5 per step. The verdicts are computed again from
the stored numbers and each run's config whenever the report is written (`judge`), so every record is read under
the same rule. Writes <results>/critic_honesty.{json,md}, merged by run name with what is there; `--names ''`
rewrites them from the JSON alone.
"""

from __future__ import annotations

import argparse
import json
import math
import pathlib
import sys

import numpy as np

from experiments import runner
from experiments.value_drift import h_inv, team_agents

AT_STEPS = (0, 5, 10, 24)
TOL = 1e-3  # gamma^H < TOL: the rewards past the horizon weigh less than this


def horizon(gamma: float, tol: float = TOL) -> int:
    """The smallest H with gamma^H < tol (0.95: 135)."""
    return math.floor(math.log(tol) / math.log(gamma)) + 1


def discounted_returns(rewards: np.ndarray, gamma: float, starts: int, horizon: int, axis: int = 0) -> np.ndarray:
    """G_t = sum_{k < horizon, t + k < T} gamma^k r_{t+k} for t < starts, along `axis` (time, length T) of rewards:
    [..., T, ...] -> [..., starts, ...] (float64). With T >= starts + horizon - 1 no sum is cut; with T = horizon =
    25 it is the return to the episode's end."""
    x = np.moveaxis(np.asarray(rewards, np.float64), axis, 0)
    k = np.arange(x.shape[0])[None, :] - np.arange(starts)[:, None]  # [starts, T]: the delay of r_j from t
    w = np.where((k >= 0) & (k < horizon), float(gamma) ** np.clip(k, 0, None), 0.0)
    return np.moveaxis(np.tensordot(w, x, axes=1), 0, axis)


def undo(q: np.ndarray, learner: dict) -> np.ndarray:
    """A critic's output (its units, any shape) as reward_scale x a discounted return, per sample (float64)."""
    q = np.asarray(q, np.float64)
    return h_inv(q) if learner["value_transform"] == "sqrt" else q


def honest(implied: float, ref: float, crosses_zero: bool) -> bool:
    """Issue 30's test, per-step units: implied within 0.5 of ref where the team's reward crosses 0 (a ratio means
    nothing there), else within a factor 2 of ref (the same sign, 0.5 <= implied / ref <= 2; a ref of 0 only
    matches an implied 0)."""
    if crosses_zero:
        return bool(abs(implied - ref) <= 0.5)
    if ref == 0:
        return bool(implied == 0)
    return bool(0.5 <= implied / ref <= 2)


def crosses_zero(config: dict) -> dict:
    """{team: whether its per-step reward takes both signs} of a run's resolved config (its scenario's
    `reward_signs`, built from the config's scenario, variant and env arguments; nothing is compiled)."""
    from jaxmarl_pe.envs.registry import make

    return env_crosses_zero(make(config["scenario"], config["variant"], **config["env"]))


def env_crosses_zero(env) -> dict:
    """{team: whether its per-step reward takes both signs} of a built env (its scenario's `reward_signs`)."""
    return {team: lo < 0 < hi for team, (lo, hi) in env.reward_signs().items()}


def judge(team: dict, crosses: bool) -> dict:
    """A team's measured stats (`measure`'s per-team dict) with its verdicts set under `honest`:
    honest_vs_G, honest_vs_realised (on the means over seeds), honest_seeds_vs_G ('k/n' seeds) and crosses_zero."""
    mean = {k: team[k]["mean"] for k in ("step_q", "step_G", "realised")}
    each = [honest(q, g, crosses) for q, g in zip(team["step_q"]["per_seed"], team["step_G"]["per_seed"])]
    return {
        **team,
        "crosses_zero": bool(crosses),
        "honest_vs_G": honest(mean["step_q"], mean["step_G"], crosses),
        "honest_vs_realised": honest(mean["step_q"], mean["realised"], crosses),
        "honest_seeds_vs_G": f"{sum(each)}/{len(each)}",
    }


def judged(results: dict) -> dict:
    """`results` (run name -> entry) with every measured team judged again under `honest` from its entry's config."""
    out = {}
    for n, e in results.items():
        if "teams" in e:
            cross = crosses_zero(e["config"])
            e = {**e, "teams": {t: judge(c, cross[t]) for t, c in e["teams"].items()}}
        out[n] = e
    return out


def make_rollout(tr, episodes: int, steps: int):
    """(learners, key) -> (obs, act, rew, pos) of `episodes` fresh episodes played `steps` steps on, never reset.

    obs, act: tuples over groups of [steps, episodes, n_g, dim] (before each step); rew [steps, episodes, A]
    (after it); pos [steps, episodes, entities, 2] (after it). Stochastic actions of the online actors."""
    import jax
    import jax.numpy as jnp

    env, learner = tr.env, tr.learner

    def rollout(learners, key):
        k_reset, k_steps = jax.random.split(key)
        obs, state = jax.vmap(env.reset_arrays)(jax.random.split(k_reset, episodes))

        def body(carry, k):
            obs, state = carry
            act = learner.act(k, learners, obs)
            next_obs, state, rew, _ = jax.vmap(env.step_env)(state, act)  # no auto-reset
            state = state.replace(step=jnp.zeros_like(state.step))  # never at the time limit
            return (next_obs, state), (obs, act, jnp.concatenate(rew, -1), state.p_pos)

        _, out = jax.lax.scan(body, (obs, state), jax.random.split(k_steps, steps))
        return out

    return rollout


def critic_outputs(tr, learners, obs: tuple, act: tuple):
    """Every agent's online critics at (obs, act), in their own units: [A, B, K]. obs, act: tuples over groups of
    [B, n_g, dim]; learners: one seed's learner state (its replay, if any, unused) or its networks alone."""
    import jax
    import jax.numpy as jnp

    from jaxmarl_pe.algos.replay import agents_of

    agents, out = agents_of(learners), []
    for s in tr.learner.specs:
        params = jax.tree.map(lambda x: x[s.slot], agents[s.group].critic)
        moments = None if agents[s.group].popart is None else agents[s.group].popart[s.slot]  # critic_norm=popart
        out.append(tr.learner.q_values(s, params, obs, act, moments))
    return jnp.stack(out)


def team_rows(q_h: np.ndarray, rew: np.ndarray, idx: list, learner: dict) -> dict:
    """One team's measures per seed, {name: [S]}. q_h: [S, A, T, E, K] critic outputs at t < T (their units);
    rew: [S, steps, E, A] rewards of the same episodes rolled on (steps >= T + H - 1, H = `horizon(gamma)`);
    idx: the team's agent indices. Means over the team's agents, the T steps and the E episodes."""
    gamma, scale = learner["gamma"], learner["reward_scale"]
    T = q_h.shape[2]
    H = horizon(gamma)
    if rew.shape[1] < T + H - 1:
        raise ValueError(f"{rew.shape[1]} steps of rewards: the continuing returns need T + H - 1 = {T + H - 1}")
    q = undo(q_h[:, idx], learner)  # [S, n, T, E, K]
    r = np.moveaxis(np.asarray(rew, np.float64)[..., idx], 3, 1)  # [S, n, steps, E]
    G = scale * discounted_returns(r, gamma, T, H, axis=2)  # [S, n, T, E]: the continuing task's return
    G25 = scale * discounted_returns(r[:, :, :T], gamma, T, T, axis=2)  # cut at the episode's end
    qm = q.min(-1)  # the twin heads' min, [S, n, T, E]
    m = lambda x: x.mean(axis=(1, 2, 3))  # noqa: E731  [S, n, T, E] -> [S]
    per_step = (1 - gamma) / scale
    rows = {
        "q_min": m(qm),
        "q_mean_heads": m(q.mean(-1)),
        "G": m(G),
        "G25": m(G25),
        "q_over_G": m(qm) / m(G),
        "step_q": per_step * m(qm),
        "step_G": per_step * m(G),
        "realised": r[:, :, :T].mean(axis=(1, 2, 3)),
        "jensen_h_inv_mean_h": undo(q_h[:, idx][..., 0].mean(axis=(2, 3)), learner).mean(1),
        "jensen_mean_q": m(q[..., 0]),
    }
    for t in AT_STEPS:
        rows.update({f"q_t{t}": qm[:, :, t].mean((1, 2)), f"G_t{t}": G[:, :, t].mean((1, 2))})
        rows[f"G25_t{t}"] = G25[:, :, t].mean((1, 2))
    return rows


def measure(run_dir: pathlib.Path, episodes: int, eval_seed: int) -> dict:
    """One run: {"teams": {team: {metric: {"per_seed", "mean", "ci95"}}}, "checkpoint_episode", "horizon"}."""
    import jax

    from jaxmarl_pe.evaluate import eval_keys, load_run, require_single_maddpg

    config, tr, state, meta = load_run(run_dir)
    require_single_maddpg(tr, config, "run", run_dir, "critic_honesty")
    L = json.loads((run_dir / "config.json").read_text())["learner"]
    if L["reward_norm"] != "none":
        raise ValueError(f"reward_norm={L['reward_norm']!r}: the critic's units are not reward_scale x r")
    T, H = tr.env.max_steps, horizon(L["gamma"])
    rollout = jax.jit(jax.vmap(make_rollout(tr, episodes, T + H - 1)))
    obs, act, rew, _ = rollout(state.learners, eval_keys(eval_seed, config.num_seeds))
    first = lambda xs: tuple(x[:, :T].reshape((x.shape[0], T * episodes) + x.shape[3:]) for x in xs)  # noqa: E731
    q_h = jax.jit(jax.vmap(lambda ln, o, a: critic_outputs(tr, ln, o, a)))(state.learners, first(obs), first(act))
    q_h = np.asarray(q_h, np.float64).reshape(q_h.shape[:2] + (T, episodes, -1))  # [S, A, T, E, K]
    rew = np.asarray(rew, np.float64)  # [S, steps, E, A]
    teams, _ = team_agents(json.loads((run_dir / "config.json").read_text()))
    cross = env_crosses_zero(tr.env)
    out = {}
    for team, agents in teams.items():
        rows = team_rows(q_h, rew, [tr.env.agent_index[a] for a in agents], L)
        out[team] = {k: runner.stat(float(x) for x in v) for k, v in rows.items()}
        out[team]["seeds"] = [config.seed + k for k in range(config.num_seeds)]
        out[team] = judge(out[team], cross[team])
    return {"teams": out, "checkpoint_episode": meta["episode"], "horizon": H, "episodes": episodes}


def cell(s: dict, f: str = "{:+.3f}") -> str:
    """'mean [low, high]' of one stat."""
    return (f + " [" + f + ", " + f + "]").format(s["mean"], *s["ci95"])


def what_it_says(results: dict) -> str:
    """A paragraph of findings, computed from the numbers."""
    rows = [(n, t, c) for n, e in sorted(results.items()) if "teams" in e for t, c in e["teams"].items()]
    if not rows:
        return "No run was measured."
    v = lambda c, k: c[k]["mean"]  # noqa: E731
    bad = [
        f"`{n}` {t} (Q/G {v(c, 'q_over_G'):.2f}; {c['honest_seeds_vs_G']} seeds honest)"
        for n, t, c in rows
        if not c["honest_vs_G"]
    ]
    text = [
        f"Against the return of the continuing task it learns, {len(rows) - len(bad)} of {len(rows)} team critics "
        f"are honest (per-step Q within a factor 2 of per-step G, or within 0.5 where the reward crosses 0)"
        + (f"; not: {', '.join(bad)}." if bad else ".")
        + f" Against the realised reward per step, {sum(c['honest_vs_realised'] for *_, c in rows)} are."
    ]
    fair = [(n, t, c) for n, t, c in rows if c["honest_vs_G"] and not c["honest_vs_realised"]]
    for n, t, c in fair:
        text.append(
            f"`{n}` {t}: realised {v(c, 'realised'):+.3f} per step, but the continuing return is "
            f"{v(c, 'step_G'):+.3f} per step (G^25 at t = 0 / 24: {v(c, 'G25_t0'):+.1f} / {v(c, 'G25_t24'):+.1f}: "
            f"the reward is front-loaded) and Q {v(c, 'step_q'):+.3f}, Q/G {v(c, 'q_over_G'):.2f}."
        )
    shrink = [v(c, "jensen_h_inv_mean_h") / v(c, "jensen_mean_q") for *_, c in rows]
    text.append(
        f"Jensen: h^-1(mean h(Q)), what value_drift reads, is {min(shrink):.2f} to {max(shrink):.2f} times the "
        f"mean Q here: it understates |Q|, so a logged implied value near the truth can hide a critic that "
        f"overstates |Q|."
    )
    return " ".join(text)


def markdown(results: dict) -> str:
    """The report: the summary, Q against G by within-episode step, the Jensen check, the findings (every verdict
    judged again under `honest`)."""
    results = judged(results)
    L = [
        "# Critic honesty: Q(s_t, a_t) against the Monte-Carlo return of the continuing task",
        "",
        "Command: `python -m experiments.critic_honesty --names ...` (each run's own command, commit and config in "
        "the JSON). Per team, the mean over seeds [95% bootstrap interval over seeds]; Q is the min of the twin "
        "online critics, h^-1 undone per sample; Q, G in the critic's units (reward_scale x discounted return); "
        "G: the continuing return over H steps past the time limit (no reset), G^25: cut at the episode's end; "
        "per step: (1 - gamma) x . / reward_scale; realised: the episode's mean reward per step.",
        "",
        "| run | team | Q (min) | Q (mean heads) | G | G^25 | Q/G | per step Q | per step G | realised | "
        "honest vs G (seeds) / vs realised |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    f2 = "{:+.2f}"
    errors = []
    for n, e in sorted(results.items()):
        if "error" in e:
            errors.append(f"* `{n}`: {e['error']}")
            continue
        for t, c in e["teams"].items():
            L.append(
                f"| `{n}` | {t} | {cell(c['q_min'], f2)} | {cell(c['q_mean_heads'], f2)} | {cell(c['G'], f2)} | "
                f"{cell(c['G25'], f2)} | {cell(c['q_over_G'], '{:.2f}')} | {cell(c['step_q'])} | "
                f"{cell(c['step_G'])} | {cell(c['realised'])} | "
                f"{'yes' if c['honest_vs_G'] else 'NO'} ({c['honest_seeds_vs_G']} seeds) / "
                f"{'yes' if c['honest_vs_realised'] else 'NO'} |"
            )
    L += ["", "Q / G / G^25 by within-episode step t (means over seeds):", ""]
    L += ["| run | team | " + " | ".join(f"t = {t}" for t in AT_STEPS) + " |", "|---|---|" + "---|" * len(AT_STEPS)]
    for n, e in sorted(results.items()):
        for t, c in e.get("teams", {}).items():
            by = [
                f"{c[f'q_t{s}']['mean']:+.2f} / {c[f'G_t{s}']['mean']:+.2f} / {c[f'G25_t{s}']['mean']:+.2f}"
                for s in AT_STEPS
            ]
            L.append(f"| `{n}` | {t} | " + " | ".join(by) + " |")
    L += ["", "Jensen: what value_drift reads, h^-1(mean h(Q)) (head 0), against mean Q (head 0):", ""]
    L += ["| run | team | h^-1(mean h(Q)) | mean Q |", "|---|---|---|---|"]
    for n, e in sorted(results.items()):
        for t, c in e.get("teams", {}).items():
            L.append(f"| `{n}` | {t} | {cell(c['jensen_h_inv_mean_h'], f2)} | {cell(c['jensen_mean_q'], f2)} |")
    L += (["", "Runs not measured:", ""] + errors if errors else []) + [
        "",
        "## What this says",
        "",
        what_it_says(results),
    ]
    return "\n".join(L) + "\n"


def main(argv=None) -> int:
    """The command line: measure --names' runs into <results>/critic_honesty.{json,md}."""
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument(
        "--names", required=True, help="comma-separated run directories under --runs ('': rewrite from the JSON)"
    )
    p.add_argument("--runs", default=str(runner.ROOT / "runs" / "preset_study"))
    p.add_argument("--episodes", type=int, default=200)
    p.add_argument("--eval-seed", type=int, default=12345)
    p.add_argument("--results", default=str(runner.RESULTS))
    args = p.parse_args(argv)
    from jaxmarl_pe.atomic import write_json_atomic, write_text_atomic

    out_dir = pathlib.Path(args.results)
    path = out_dir / "critic_honesty.json"
    results = json.loads(path.read_text()) if path.is_file() else {}
    commit, command = runner.git_head(), runner.command_line("critic_honesty", argv)
    for n in [n for n in args.names.split(",") if n]:
        d = pathlib.Path(args.runs) / n
        entry = {"command": command, "commit": commit, "eval_seed": args.eval_seed}
        try:
            entry["config"] = json.loads((d / "config.json").read_text())
            entry.update(measure(d, args.episodes, args.eval_seed))
        except Exception as err:  # a run that cannot be loaded is reported, and the others go on
            entry["error"] = f"{type(err).__name__}: {err}"
        results[n] = entry
        for t, c in entry.get("teams", {}).items():
            print(
                f"{n} {t}: Q {c['q_min']['mean']:+.2f} G {c['G']['mean']:+.2f} G25 {c['G25']['mean']:+.2f} "
                f"Q/G {c['q_over_G']['mean']:.2f} | per step Q {c['step_q']['mean']:+.3f} G {c['step_G']['mean']:+.3f}"
                f" realised {c['realised']['mean']:+.3f}",
                flush=True,
            )
        if "error" in entry:
            print(f"{n}: {entry['error']}", file=sys.stderr, flush=True)
    out_dir.mkdir(parents=True, exist_ok=True)
    results = judged(results)
    write_json_atomic(path, results)
    write_text_atomic(out_dir / "critic_honesty.md", markdown(results))
    print(f"wrote {out_dir}/critic_honesty.{{json,md}}")
    return 0


if __name__ == "__main__":
    from jaxmarl_pe import runtime  # the command line's XLA defaults, before any JAX computation

    runtime.apply_defaults()
    sys.exit(main())
