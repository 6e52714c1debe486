"""The end-of-run summary of `python -m jaxmarl_pe.train`: the final evaluation's headline metric beside the
paper's value, where the run's files are, and the commands that evaluate, render or train it further.

`finish(run_dir, config)` runs the final evaluation (`jaxmarl_pe.evaluate.evaluate` on the run's last checkpoint,
stochastic actions, `config.eval_episodes` episodes per seed, evaluation seed `EVAL_SEED`, written to
`<run_dir>/eval_stochastic.json` as `python -m jaxmarl_pe.evaluate ... out=eval_stochastic.json` writes it) and
renders `RENDER_EPISODES` episodes of the first seed to a GIF (`jaxmarl_pe.render`), then returns the summary's
lines. Both steps come after the checkpoints are written: a failure in either is one line on stderr and the run
stays complete.

`PAPER` holds the paper's headline values (Lowe et al. 2017, Tables 1-5) per scenario setting and pairing, and
`paper_reference(config)` finds the one for a run. A value is claimed only for the setting the paper used: the
`paper` variant, single policies, and the scenario's arguments equal to the table's (e.g. Table 3's predator-prey
has 3 obstacles, not the scenario's default 2, so a default simple_tag run gets no paper value).
"""

from __future__ import annotations

import dataclasses
import functools
import pathlib
import shlex
import sys

EVAL_SEED = 12345  # jaxmarl_pe.evaluate's default: keys fold_in(key(12345), k), a stream apart from training's
EVAL_OUT = "eval_stochastic.json"
RENDER_EPISODES = 2
M, D = "maddpg", "ddpg"

# The settings of the paper's tables: (scenario, setting) -> (table, the scenario arguments it sets on top of the
# scenario's defaults). A run matches a setting when its variant is `paper` and its arguments equal these.
SETTINGS = {
    ("simple_speaker_listener", ""): ("Table 1", {}),
    ("simple_spread", "N=3"): ("Table 2", {"N": 3}),
    ("simple_spread", "N=6"): ("Table 2", {"N": 6}),
    ("simple_tag", "PP1"): ("Table 3", {"num_obstacles": 3, "good_max_speed": 1.3}),
    ("simple_tag", "PP2"): ("Table 3", {"num_obstacles": 3, "good_max_speed": 2.0}),
    ("simple_adversary", "N=2"): ("Table 4", {"N": 2}),
    ("simple_adversary", "N=4"): ("Table 4", {"N": 4}),
    ("simple_crypto", ""): ("Table 5", {}),
}
# The paper's values: (scenario, setting, good, adversary) -> {metric: value}, with `good` and `adversary` the
# run's `good=` and `adversary=` (None where the scenario has no adversary team). Predator-prey's paper "agents"
# are the predators, MPE's adversary team: its "MADDPG v DDPG" is adversary=maddpg good=ddpg.
_T1 = {"maddpg": 84.0, "ddpg": 32.0, "dqn": 24.8, "actor_critic": 17.2, "trpo": 20.6, "reinforce": 13.6}
_T2 = {("N=3", M): (1.767, 0.209), ("N=3", D): (1.858, 0.375), ("N=6", M): (3.345, 1.366), ("N=6", D): (3.350, 1.585)}
_T3 = {
    ("PP1", M, M): 11.0,
    ("PP1", M, D): 16.1,
    ("PP1", D, M): 10.3,
    ("PP1", D, D): 9.4,  # (setting, agent, adv)
    ("PP2", M, M): 0.202,
    ("PP2", M, D): 0.405,
    ("PP2", D, M): 0.298,
    ("PP2", D, D): 0.321,
}
_T4 = {
    ("N=2", M, M): (94.4, 39.2),
    ("N=2", M, D): (92.2, 16.4),
    ("N=2", D, M): (68.9, 59.0),
    ("N=2", D, D): (74.7, 38.6),
    ("N=4", M, M): (81.5, 28.3),
    ("N=4", M, D): (69.6, 19.8),
    ("N=4", D, M): (35.7, 32.1),
    ("N=4", D, D): (18.4, 35.8),
}
_T5 = {(M, M): (96.5, 52.1), (M, D): (96.8, 44.4), (D, M): (65.3, 64.3), (D, D): (92.7, 67.6)}
PAPER = {
    **{("simple_speaker_listener", "", a, None): {"target_reach_pct": v} for a, v in _T1.items()},
    **{("simple_spread", s, a, None): {"avg_dist": d, "collisions_per_episode": c} for (s, a), (d, c) in _T2.items()},
    **{("simple_tag", s, prey, pred): {"touches_per_episode": v} for (s, pred, prey), v in _T3.items()},
    **{
        ("simple_adversary", s, a, b): {"good_success_pct": g, "adversary_success_pct": x}
        for (s, a, b), (g, x) in _T4.items()
    },
    **{("simple_crypto", "", a, b): {"bob_success_pct": g, "eve_success_pct": x} for (a, b), (g, x) in _T5.items()},
}
COOPERATIVE = ("simple", "simple_speaker_listener", "simple_spread", "simple_reference")  # no adversary team
# The headline metrics per scenario (play.summarize's names), and how each is written: (label, decimals, unit).
HEADLINE = {
    "simple_speaker_listener": ("target_reach_pct",),
    "simple_spread": ("avg_dist", "collisions_per_episode"),
    "simple_tag": ("touches_per_episode",),
    "simple_world_comm": ("touches_per_episode",),
    "simple_adversary": ("good_success_pct", "adversary_success_pct"),
    "simple_crypto": ("bob_success_pct", "eve_success_pct"),
    "simple_push": ("adversary_goal_frames",),
    "simple": ("final_dist",),
    "simple_reference": ("final_dist",),
    "ensemble_tag": ("caught_frames_per_episode",),
}
LABELS = {
    "target_reach_pct": ("target reach", 1, "%"),
    "avg_dist": ("avg distance", 3, ""),
    "collisions_per_episode": ("collisions", 3, ""),
    "touches_per_episode": ("touches", 2, ""),
    "good_success_pct": ("AG success", 1, "%"),
    "adversary_success_pct": ("ADV success", 1, "%"),
    "bob_success_pct": ("Bob", 1, "%"),
    "eve_success_pct": ("Eve", 1, "%"),
    "adversary_goal_frames": ("adversary goal frames", 2, ""),
    "final_dist": ("final distance", 3, ""),
    "caught_frames_per_episode": ("caught frames", 2, ""),
}


@dataclasses.dataclass(frozen=True)
class PaperValue:
    """The paper's headline values for one run's setting and pairing."""

    table: str  # "Table 1", ...
    label: str  # the setting and pairing as the paper names them, e.g. "N=3, MADDPG"
    values: dict  # {metric: value}


@functools.lru_cache(maxsize=None)
def _setting_env(scenario: str, setting: str) -> dict:
    """The scenario arguments of a paper setting: the scenario's defaults with the table's arguments on top."""
    from jaxmarl_pe.config import compose

    _, args = SETTINGS[(scenario, setting)]
    return compose([f"scenario={scenario}", "variant=paper"] + [f"scenario.env.{k}={v}" for k, v in args.items()]).env


def _pairing(scenario: str, good: str, adversary: str | None) -> str:
    name = {
        "maddpg": "MADDPG",
        "ddpg": "DDPG",
        "dqn": "DQN",
        "actor_critic": "Actor-Critic",
        "trpo": "TRPO",
        "reinforce": "REINFORCE",
    }
    if adversary is None:
        return name[good]
    if scenario == "simple_tag":  # the paper's agents are the predators (MPE's adversaries)
        return f"{name[adversary]} predators v {name[good]} prey"
    return f"{name[good]} v {name[adversary]}"


def paper_reference(config) -> PaperValue | None:
    """The paper's headline values for `config`'s setting and pairing, or None where the paper has none (another
    scenario, setting, variant or pairing, or policy ensembles)."""
    if config.variant != "paper" or config.good_ensemble != 1 or config.adversary_ensemble != 1:
        return None
    adversary = None if config.scenario in COOPERATIVE else config.adversary
    for (scenario, setting), (table, _) in SETTINGS.items():
        key = (scenario, setting, config.good, adversary)
        if scenario == config.scenario and key in PAPER and dict(config.env) == _setting_env(scenario, setting):
            label = ", ".join(p for p in (setting, _pairing(scenario, config.good, adversary)) if p)
            return PaperValue(table, label, PAPER[key])
    return None


def _number(metric: str, value: float) -> str:
    _, digits, unit = LABELS.get(metric, (metric, 3, ""))
    return f"{value:.{digits}f}{unit}"


def _paper_number(metric: str, value: float) -> str:
    return f"{value}{LABELS.get(metric, (metric, 3, ''))[2]}"  # as the paper writes it: 84.0%, 1.767, 11.0


def headline(config, result: dict, paper: PaperValue | None) -> str:
    """One line: the final evaluation's headline metrics (the mean over seeds and the per-seed range when there
    are several), its episodes and actions, and the paper's value beside them where it has one.

    result: `jaxmarl_pe.evaluate.evaluate`'s result ({"per_seed": {seed: {metric: value}}, "episodes", ...}).
    """
    from jaxmarl_pe.evaluate import headline_metrics

    per_seed = list(result["per_seed"].values())
    names = [m for m in HEADLINE.get(config.scenario, ()) if m in per_seed[0]] or headline_metrics(per_seed[0])[:1]
    parts = []
    for name in names:
        values = [s[name] for s in per_seed]
        text = f"{LABELS.get(name, (name,))[0]} {_number(name, sum(values) / len(values))}"
        if len(values) > 1:
            low, high = _number(name, min(values)), _number(name, max(values))
            text += f" (mean of {len(values)} seeds, range {low} to {high})"
        parts.append(text)
    per = " per seed" if len(per_seed) > 1 else ""
    line = f"{', '.join(parts)} over {result['episodes']} episodes{per} ({result['actions']} actions)"
    if paper is None:
        return line + "; the paper reports no value for this setting"
    shown = [m for m in names if m in paper.values]
    values = ", ".join(f"{LABELS.get(m, (m,))[0]} {_paper_number(m, paper.values[m])}" for m in shown)
    return f"{line}; the paper ({paper.table}, {paper.label}): {values}"


def _further_episodes(config) -> list[str]:
    """Overrides of a resume that trains as long again with the same iterations (a resume counts its checkpoint
    in iterations, so `episodes=` must keep `iteration_episodes`); [] when none is found."""
    for log_every in (config.log_every, config.iteration_episodes):
        longer = dataclasses.replace(config, episodes=2 * config.episodes, log_every=log_every)
        if longer.iteration_episodes == config.iteration_episodes:
            return [f"episodes={2 * config.episodes}"] + (
                [] if log_every == config.log_every else [f"log_every={log_every}"]
            )
    return []


def summary_lines(
    run_dir, config, result: dict | None = None, gifs=(), checkpoint_episode: int | None = None
) -> list[str]:
    """The summary printed at the end of a run: its directory, the final evaluation beside the paper (when
    `result`, evaluate's result, is given), where its files are and the commands that go further."""
    run_dir = pathlib.Path(run_dir)
    quoted = shlex.quote(str(run_dir))
    seeds = f"{config.num_seeds} seed" + ("s" if config.num_seeds > 1 else "")
    lines = [f"run directory: {run_dir} ({config.scenario}, {config.episodes} episodes, {seeds})"]
    paper = paper_reference(config)
    if result is not None:
        lines.append("  final evaluation: " + headline(config, result, paper))
        lines.append(f"  evaluation:  {run_dir / EVAL_OUT}")
    if paper is not None:  # the table's page: the paper's values beside this project's runs of it
        lines.append(f"  the paper:   docs/reproduction/{paper.table.lower().replace(' ', '')}.md")
    curves = [run_dir / "learning_curve.png", f"{run_dir / 'metrics'}/"] + (
        [f"{run_dir / 'tb'}/ (TensorBoard)"] if config.tensorboard else []
    )
    lines.append("  curves:      " + ", ".join(str(c) for c in curves))
    if gifs:
        lines.append("  episodes:    " + ", ".join(str(g) for g in gifs))
    at = f" (episode {checkpoint_episode})" if checkpoint_episode is not None else ""
    lines.append(f"  checkpoints: {run_dir / 'checkpoints'}/{at}")
    episodes = max(config.eval_episodes, 1000)
    lines.append(f"  evaluate:    python -m jaxmarl_pe.evaluate run={quoted} episodes={episodes} actions=deterministic")
    lines.append(f"  render:      python -m jaxmarl_pe.render run={quoted} episodes=4")
    further = _further_episodes(config)
    if further:
        lines.append(f"  train on:    python -m jaxmarl_pe.train resume={quoted} {' '.join(further)}")
    return lines


def _failed(step: str, err: BaseException, run_dir) -> None:
    reason = (str(err).strip().splitlines() or [type(err).__name__])[0][:200]
    print(
        f"error: the final {step} failed ({type(err).__name__}: {reason}); the run is complete, its checkpoints "
        f"are in {pathlib.Path(run_dir) / 'checkpoints'}",
        file=sys.stderr,
    )


def finish(run_dir, config) -> list[str]:
    """The end of a finished run (its checkpoints written): the final evaluation (unless `eval_episodes=0`) and a
    GIF of `RENDER_EPISODES` episodes of the first seed (unless `render=false`), then the summary's lines.
    A failure (or Ctrl-C) in either step prints one line on stderr; the summary leaves that step out."""
    result = None
    gifs = []
    if config.eval_episodes > 0:
        try:
            from jaxmarl_pe.evaluate import evaluate

            result = evaluate(
                run_dir, episodes=config.eval_episodes, actions="stochastic", seed=EVAL_SEED, out=EVAL_OUT
            )
        except (Exception, KeyboardInterrupt) as err:  # noqa: BLE001  the run is complete whatever happens here
            _failed("evaluation", err, run_dir)
    if config.render:
        try:
            gifs.append(render_first_seed(run_dir, RENDER_EPISODES))
        except (Exception, KeyboardInterrupt) as err:  # noqa: BLE001
            _failed("render", err, run_dir)
    episode = result["checkpoint_episode"] if result is not None else None
    return summary_lines(run_dir, config, result, gifs, episode)


def render_first_seed(run_dir, episodes: int = RENDER_EPISODES) -> pathlib.Path:
    """A GIF of `episodes` episodes of the run's first training seed, played as `python -m jaxmarl_pe.render
    run=<run_dir>` plays them (the evaluation keys, stochastic actions), at `<run_dir>/episodes_seed<s>.gif`."""
    import jax

    from jaxmarl_pe.render.draw import write_gif
    from jaxmarl_pe.render.episodes import episode_frames, play_run

    config, env, states = play_run(run_dir, episodes, EVAL_SEED, "stochastic")
    frames, durations = episode_frames(env, jax.tree.map(lambda x: x[0], states), 400)
    return write_gif(frames, pathlib.Path(run_dir) / f"episodes_seed{config.seed}.gif", durations)
