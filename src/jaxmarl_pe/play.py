"""Playing and scoring fresh evaluation episodes: the jittable pieces of `jaxmarl_pe.evaluate`.

`make_play(env, policy, episodes)` plays `episodes` episodes of an env in parallel (one scan of 25 steps) with any
policy; `ensemble_policy` and `draw_index` make a trained run's actors (one drawn sub-policy per episode for a policy
ensemble) such a policy; `make_rollout` (one run) and `make_cross_rollout` (one run's good team against another's
adversaries) build the per-seed rollouts that `evaluate` vmaps over seeds with `eval_keys`' keys; `summarize` and
`by_sub_policy` turn one seed's per-step metrics into its paper metrics. Nothing here reads or writes a file:
`jaxmarl_pe.evaluate` loads the runs and writes the results, and re-exports every name here.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs import MAX_STEPS, scenario_spec


def summarize(scenario: str, m: dict) -> dict:
    """Paper metrics of one seed. m: {name: [25, episodes, ...]} per-step metrics -> {metric: float}: the raw
    episode means `raw/<name>`, then the scenario's headline metrics (its `spec.summary`, none without one)."""
    out = {f"raw/{k}": float(np.mean(v)) for k, v in m.items()}
    summary = scenario_spec(scenario).summary
    if summary is not None:
        out.update(summary(m))
    return out


def make_play(env, policy, episodes: int):
    """(params, key) -> (states, metrics, rewards) of `episodes` fresh episodes of `env` played in parallel.

    policy(params, key, obs, state) -> actions: obs a tuple over groups of [episodes, n_g, obs_dim_g],
    state the State batched over [episodes]; returns a tuple over groups of [episodes, n_g] Discrete
    indices or [episodes, n_g, box_dim] floats. Returns states: State with leading [MAX_STEPS + 1, episodes]
    (the reset, then every step), metrics {name: [MAX_STEPS, episodes, ...]}, rewards [MAX_STEPS, episodes, A].
    """

    def play(params, key):
        k_reset, k_steps = jax.random.split(key)
        obs, state = jax.vmap(env.reset_arrays)(jax.random.split(k_reset, episodes))

        def body(carry, k):
            obs, state = carry
            actions = policy(params, k, obs, state)
            obs, next_state, rew, metrics = jax.vmap(env.step_env)(state, actions)  # one episode: no reset needed
            return (obs, next_state), (next_state, metrics, jnp.concatenate(rew, -1))

        _, (states, metrics, rewards) = jax.lax.scan(body, (obs, state), jax.random.split(k_steps, MAX_STEPS))
        states = jax.tree.map(lambda first, rest: jnp.concatenate([first[None], rest]), state, states)
        return states, metrics, rewards

    return play


def ensemble_policy(tr, deterministic):
    """The trained actors of `tr` (a Train) as a `make_play` policy: ((learners, context), key, obs, state) ->
    actions. context: the learner's `on_reset` context of the episodes (MADDPG's: per group [episodes] int32, each
    episode's sub-policy, or None without ensembles), or None for a learner without that hook.
    deterministic: False (Gumbel-softmax samples), True (argmax) or "softmax" (see MADDPG.act)."""

    def policy(params, key, obs, state):
        learners, context = params
        if context is None:
            return tr.learner.act(key, learners, obs, deterministic=deterministic)
        return tr.learner.act(key, learners, obs, deterministic=deterministic, context=context)

    return policy


def draw_index(tr, key, episodes: int, learners=None):
    """The learner's `on_reset` context of `episodes` episodes (ensembles: each episode's sub-policies, uniform and
    shared by a team, as in training), or None (no ensembles, or a learner without that hook)."""
    on_reset = getattr(tr.learner, "on_reset", None)
    return None if on_reset is None else on_reset(jax.random.fold_in(key, 3), learners, episodes)


def make_rollout(tr, episodes: int, deterministic):
    """(learners, key) -> ({metric: [25, episodes, ...]}, rewards [25, episodes, A]) for one seed.

    deterministic: False (Gumbel-softmax samples), True (argmax) or "softmax" (see MADDPG.act). A team with a
    policy ensemble plays one uniformly drawn sub-policy per episode, the same for all of its agents.
    """
    play = make_play(tr.env, ensemble_policy(tr, deterministic), episodes)

    def rollout(learners, key):
        _, metrics, rewards = play((learners, draw_index(tr, key, episodes, learners)), key)
        return metrics, rewards

    return rollout


def make_cross_rollout(tr_good, tr_adv, episodes: int, deterministic):
    """Cross-play: the good team of one run against the adversaries of another, on the same scenario.

    Returns (learners_good, learners_adv, key) -> ({metric: [25, episodes, ...]}, rewards [25, episodes, A],
    (good run's draws, adversary run's draws)) for one pair of seeds; draws: per group [episodes] int32
    sub-policy indices, or None for a run without ensembles. Each run acts for every group and only its team's
    actions are executed; each run's ensemble draws its own sub-policy per episode.
    """
    teams = [g.team for g in tr_good.env.groups]
    pol_g, pol_a = ensemble_policy(tr_good, deterministic), ensemble_policy(tr_adv, deterministic)

    def policy(params, key, obs, state):
        k_g, k_a = jax.random.split(key)
        good, adv = pol_g(params[0], k_g, obs, state), pol_a(params[1], k_a, obs, state)
        return tuple(good[g] if team == "good" else adv[g] for g, team in enumerate(teams))

    play = make_play(tr_good.env, policy, episodes)

    def rollout(learners_good, learners_adv, key):
        params = (
            (learners_good, draw_index(tr_good, jax.random.fold_in(key, 1), episodes, learners_good)),
            (learners_adv, draw_index(tr_adv, jax.random.fold_in(key, 2), episodes, learners_adv)),
        )
        _, metrics, rewards = play(params, key)
        return metrics, rewards, (params[0][1], params[1][1])

    return rollout


def by_sub_policy(scenario: str, metrics: dict, draws, groups, team: str, k: int) -> dict:
    """One seed's summary per sub-policy of `team`'s ensemble: {"0": {metric: float, "episodes": n}, ...} over
    the episodes that drew each of its `k` sub-policies (the team's agents share the draw). metrics: {name:
    [25, episodes, ...]}; draws: per group [episodes] indices; groups: the env's groups (their `.team`)."""
    index = np.asarray(draws[next(g for g, grp in enumerate(groups) if grp.team == team)])
    out = {}
    for sub in range(k):
        mask = index == sub
        if mask.any():
            summary = summarize(scenario, {name: v[:, mask] for name, v in metrics.items()})
            out[str(sub)] = {m: v for m, v in summary.items() if not m.startswith("raw/")} | {
                "episodes": int(mask.sum())
            }
    return out


def eval_keys(seed: int, num_seeds: int):
    """[num_seeds] evaluation keys fold_in(key(seed), k) for the run's k-th training seed: a stream apart
    from training's key(config.seed + k)."""
    return jax.vmap(lambda k: jax.random.fold_in(jax.random.key(seed), k))(jnp.arange(num_seeds))
