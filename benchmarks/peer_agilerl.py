"""A PyTorch peer for Table 1 (cooperative communication): AgileRL's MADDPG on mpe2 `simple_speaker_listener_v4`.

AgileRL (`agilerl` on PyPI, PyTorch) is trained with its own MADDPG class, replay buffer and training-loop
recipe on PettingZoo/mpe2's speaker-listener (Discrete actions, max_cycles=25), then its final policy is
scored with our Table 1 metric: "target reach" = % of evaluation episodes whose listener ends, after the
25th step, within 0.115 (listener size 0.075 + landmark size 0.04) of the goal landmark; plus the mean
final listener-goal distance d and mean d^2. Positions are read from the env's world: in mpe2 1.1.1
(`mpe2/simple_speaker_listener/simple_speaker_listener.py`) the listener is `world.agents[1]` (size 0.075),
the goal is `world.agents[0].goal_b` (landmark size 0.04), and the reward is -d^2 for both agents.

Hyperparameters (`HP`, `NET_CONFIG`) are AgileRL's own for MADDPG on this env, from its repository config
(benchmarks/peer_agilerl_report.py defines them and gives the config's source and revision). The training loop is
the one in AgileRL's MADDPG example (docs.agilerl.com/en/latest/api/algorithms/maddpg.html) and
`agilerl/training/train_multi_agent_off_policy.py`: per vector step, `get_action` (OU noise in training
mode), store `MultiAgentTransition(obs, raw_action, reward, next_obs, done=termination)`, and since
LEARN_STEP == NUM_ENVS, one `learn` on a batch of 64 per vector step (one update per 16 env steps);
OU noise of a sub-env is reset when its episode ends.

Choices that differ from AgileRL's default path, and why:
- No evolutionary HPO: one agent (population of 1, which one revision of the config uses), no tournament
  or mutation, so the numbers are those of the documented hyperparameters, not of an evolved population.
- No torch.compile (CPU, and the newer config revision leaves it off).
- Vectorization: AgileRL's `AsyncPettingZooVecEnv` runs each of the 16 sub-envs in its own process; this
  machine has 2 loaded cores, so by default (`--vec sync`) the 16 envs are stepped in-process by
  `SyncPZVecEnv`, which returns the same per-agent stacked arrays and autoresets the same way (a sub-env
  whose agents are all terminated/truncated is reset at once and its reset observation is returned as
  next_obs, done=termination=False, exactly what AgileRL's loop then stores). `--vec async` uses AgileRL's
  own class instead.
- Episodes: training runs whole vector rounds of 16 episodes (25 steps each), ceil(episodes / 16) rounds:
  25,000 requested -> 1,563 rounds = 25,008 episodes = 625,200 env steps (recorded exactly).

Evaluation (1000 episodes per seed, 16 envs at a time, fresh seeds disjoint from training; the last
partial batch is cut to 1000), three action modes:
- `stochastic`: exploration as in training (training mode: OU noise on top of the Gumbel-softmax sample,
  argmax), the noise reset at each episode start.
- `agilerl_eval`: AgileRL's own evaluation mode (`set_training_mode(False)`, what `MADDPG.test` uses): no
  OU noise, but the actor's GumbelSoftmax output layer still adds Gumbel noise, so it is still stochastic.
- `greedy`: deterministic; argmax of the actor logits (the GumbelSoftmax layer is temporarily swapped for
  a plain softmax). AgileRL exposes no greedy mode for Discrete MADDPG, so this one is ours.

CPU discipline: torch uses 1 intra-op and 1 inter-op thread, OMP/MKL 1 thread; run it under `nice -n 15`.

    make peer-venv-agilerl     # .venv-agilerl: torch 2.13.0 (CPU), agilerl 2.58.0, mpe2 1.1.1
    nice -n 15 .venv-agilerl/bin/python benchmarks/peer_agilerl.py --seeds 0 --episodes 200 \\
        --eval-episodes 1000 --out /work/runs/peer_agilerl_smoke  # smoke test
    nice -n 15 .venv-agilerl/bin/python benchmarks/peer_agilerl.py --seeds 0,1,2 --episodes 25000 \\
        --eval-episodes 1000                                      # full: experiments/results/peer_agilerl.{json,md}

Results are rewritten (atomically) after every seed, so a stopped run keeps the seeds it finished.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import contextlib  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import pathlib  # noqa: E402
import random  # noqa: E402
import shlex  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402
import torch  # noqa: E402

torch.set_num_threads(1)
with contextlib.suppress(RuntimeError):  # only settable before any inter-op work
    torch.set_num_interop_threads(1)

import torch.nn.functional as F  # noqa: E402
from agilerl.algorithms import MADDPG  # noqa: E402
from agilerl.components.data import MultiAgentTransition, transition_to_tensordict  # noqa: E402
from agilerl.components.replay_buffer import ReplayBuffer  # noqa: E402
from agilerl.modules.custom_components import GumbelSoftmax  # noqa: E402
from mpe2 import simple_speaker_listener_v4  # noqa: E402

REPO = pathlib.Path(__file__).resolve().parent.parent
if str(REPO) not in sys.path:  # run as a script (benchmarks/ first on sys.path), from its own venv
    sys.path.insert(0, str(REPO))

from benchmarks.peer_agilerl_report import (  # noqa: E402
    HP,
    HP_SOURCE,
    MAX_CYCLES,
    NET_CONFIG,
    REACH_RADIUS,
    versions,
    write_results,
)

DEFAULT_OUT = REPO / "experiments" / "results" / "peer_agilerl"
EVAL_SEED_BASE = 1_000_000  # eval episode e of seed s resets with EVAL_SEED_BASE * (s + 1) + e
TRAIN_SEED_BASE = 10_000  # training sub-env i of seed s is first reset with TRAIN_SEED_BASE * s + i


def make_env():
    """One mpe2 simple_speaker_listener_v4 parallel env: Discrete actions, MAX_CYCLES steps an episode."""
    return simple_speaker_listener_v4.parallel_env(max_cycles=MAX_CYCLES, continuous_actions=False)


def final_distance(env) -> float:
    """Listener-to-goal distance in the env's world now (call after the last step, before any reset)."""
    world = env.unwrapped.world
    listener, goal = world.agents[1], world.agents[0].goal_b
    return float(np.linalg.norm(listener.state.p_pos - goal.state.p_pos))


class SyncPZVecEnv:
    """In-process stand-in for `agilerl.vector.pz_async_vec_env.AsyncPettingZooVecEnv` (see docstring)."""

    def __init__(self, n: int):
        self.envs = [make_env() for _ in range(n)]
        self.num_envs = n
        self.agents = list(self.envs[0].possible_agents)
        self.last_final_dist = [math.nan] * n  # at the end of each sub-env's last finished episode
        self.finished = [False] * n

    def single_observation_space(self, agent):
        """`agent`'s observation space in one sub-env (a gymnasium Box)."""
        return self.envs[0].observation_space(agent)

    def single_action_space(self, agent):
        """`agent`'s action space in one sub-env (a gymnasium Discrete)."""
        return self.envs[0].action_space(agent)

    def _stack(self, per_env):
        return {a: np.stack([np.asarray(o[a], dtype=np.float32) for o in per_env]) for a in self.agents}

    def reset(self, seed: int | None = None):
        """Reset every sub-env (sub-env i with seed + i, or unseeded): ({agent: float32 [n, obs_dim]}, {agent: {}})."""
        obs = [e.reset(seed=None if seed is None else seed + i)[0] for i, e in enumerate(self.envs)]
        return self._stack(obs), {a: {} for a in self.agents}

    def step(self, actions):
        """Step sub-env i with int(actions[agent][i]), resetting one whose episode ended: (obs {agent: float32
        [n, obs_dim]}, rewards {agent: [n]}, terminations, truncations {agent: bool [n]}, infos {agent: {}})."""
        obs, rew, term, trunc = [], [], [], []
        for i, e in enumerate(self.envs):
            o, r, te, tr, _ = e.step({a: int(np.asarray(actions[a])[i]) for a in self.agents})
            self.finished[i] = all(te[a] or tr[a] for a in self.agents)
            if self.finished[i]:
                self.last_final_dist[i] = final_distance(e)
                o, _ = e.reset()
            obs.append(o), rew.append(r), term.append(te), trunc.append(tr)
        return (
            self._stack(obs),
            {a: np.array([r[a] for r in rew]) for a in self.agents},
            {a: np.array([t[a] for t in term]) for a in self.agents},
            {a: np.array([t[a] for t in trunc]) for a in self.agents},
            {a: {} for a in self.agents},
        )

    def close(self):
        """Close every sub-env."""
        for e in self.envs:
            e.close()


def make_vec_env(kind: str, n: int):
    """`n` envs stepped together: kind "sync", a SyncPZVecEnv; "async", AgileRL's AsyncPettingZooVecEnv."""
    if kind == "sync":
        return SyncPZVecEnv(n)
    from agilerl.utils.utils import make_multi_agent_vect_envs

    return make_multi_agent_vect_envs(env=make_env, num_envs=n)


def build_agent(vec_env) -> MADDPG:
    """AgileRL's MADDPG for `vec_env`'s agents with HP and NET_CONFIG, on the CPU."""
    agents = list(vec_env.agents)
    return MADDPG(
        observation_spaces=[vec_env.single_observation_space(a) for a in agents],
        action_spaces=[vec_env.single_action_space(a) for a in agents],
        agent_ids=agents,
        O_U_noise=HP["O_U_NOISE"],
        expl_noise=HP["EXPL_NOISE"],
        vect_noise_dim=HP["NUM_ENVS"],
        mean_noise=HP["MEAN_NOISE"],
        theta=HP["THETA"],
        dt=HP["DT"],
        net_config=NET_CONFIG,
        batch_size=HP["BATCH_SIZE"],
        lr_actor=HP["LR_ACTOR"],
        lr_critic=HP["LR_CRITIC"],
        learn_step=HP["LEARN_STEP"],
        gamma=HP["GAMMA"],
        tau=HP["TAU"],
        device="cpu",
        torch_compiler=HP["TORCH_COMPILE"],
    )


def train(agent: MADDPG, vec_env, rounds: int, seed: int, log) -> dict:
    """AgileRL's off-policy multi-agent loop (no HPO) for `rounds` x 25 vector steps; `log` takes one str. Returns
    {episodes, env_steps, updates, train_s, env_steps_per_s, last1000_train_return_sum_agents,
    last1000_train_final_d} (None when no distance was recorded: the async vec env records none)."""
    n = vec_env.num_envs
    memory = ReplayBuffer(max_size=HP["MEMORY_SIZE"], device="cpu")
    agent.set_training_mode(True)
    obs, info = vec_env.reset(seed=TRAIN_SEED_BASE * seed)
    scores = np.zeros(n)
    recent_scores, recent_dists = [], []
    episodes = steps = updates = 0
    total_vec_steps = rounds * MAX_CYCLES
    log_every = max(1, total_vec_steps // 25)
    t0 = time.perf_counter()
    for idx_step in range(total_vec_steps):
        action, raw_action = agent.get_action(obs=obs, infos=info)
        next_obs, reward, termination, truncation, info = vec_env.step(action)
        scores += np.sum(np.array(list(reward.values())).transpose(), axis=-1)
        steps += n
        transition = transition_to_tensordict(
            MultiAgentTransition(obs=obs, action=raw_action, reward=reward, next_obs=next_obs, done=termination)
        )
        transition.batch_size = torch.Size([n])
        memory.add(transition)
        if agent.learn_step > n:
            if (
                idx_step % (agent.learn_step // n) == 0
                and len(memory) >= agent.batch_size
                and memory.counter > HP["LEARNING_DELAY"]
            ):
                agent.learn(memory.sample(agent.batch_size))
                updates += 1
        elif len(memory) >= agent.batch_size and memory.counter > HP["LEARNING_DELAY"]:
            for _ in range(n // agent.learn_step):
                agent.learn(memory.sample(agent.batch_size))
                updates += 1
        obs = next_obs
        done_idx = [
            i for i in range(n) if all(bool(termination[a][i]) or bool(truncation[a][i]) for a in vec_env.agents)
        ]
        for i in done_idx:
            recent_scores.append(scores[i])
            if isinstance(vec_env, SyncPZVecEnv):
                recent_dists.append(vec_env.last_final_dist[i])
            scores[i] = 0.0
        episodes += len(done_idx)
        agent.reset_action_noise(done_idx)
        if (idx_step + 1) % log_every == 0 or idx_step + 1 == total_vec_steps:
            el = time.perf_counter() - t0
            rate = steps / el
            eta = (total_vec_steps * n - steps) / rate
            d = np.array(recent_dists[-1000:])
            log(
                f"seed {seed} ep {episodes}/{rounds * n} steps {steps} updates {updates} "
                f"{rate:.0f} steps/s elapsed {el / 60:.1f} min eta {eta / 60:.1f} min | last-1000-ep "
                f"return(sum over agents) {np.mean(recent_scores[-1000:]):.2f}"
                + (f" final d {d.mean():.3f} reach {100 * np.mean(d < REACH_RADIUS):.1f}%" if d.size else "")
            )
    train_s = time.perf_counter() - t0
    return {
        "episodes": episodes,
        "env_steps": steps,
        "updates": updates,
        "train_s": train_s,
        "env_steps_per_s": steps / train_s,
        "last1000_train_return_sum_agents": float(np.mean(recent_scores[-1000:])),
        "last1000_train_final_d": float(np.mean(recent_dists[-1000:])) if recent_dists else None,
    }


@contextlib.contextmanager
def greedy_actors(agent: MADDPG):
    """Swap the actors' GumbelSoftmax output for a noiseless softmax (argmax = argmax of the logits)."""
    n_layers = sum(isinstance(m, GumbelSoftmax) for actor in agent.actors.values() for m in actor.modules())
    assert n_layers == len(agent.actors), f"expected one GumbelSoftmax per actor, found {n_layers}"
    orig = GumbelSoftmax.forward
    GumbelSoftmax.forward = lambda self, x: F.softmax(x, dim=-1)
    try:
        yield
    finally:
        GumbelSoftmax.forward = orig


def evaluate(agent: MADDPG, mode: str, episodes: int, seed: int) -> dict:
    """`episodes` evaluation episodes in `mode` (stochastic, agilerl_eval or greedy; the module docstring says each):
    {episodes, reach_pct, d_mean, d2_mean, d_median, listener_return_mean, eval_s}: episodes an int, the rest floats."""
    n = HP["NUM_ENVS"]
    envs = [make_env() for _ in range(n)]
    agent_ids = list(envs[0].possible_agents)
    dists, returns = [], []
    agent.set_training_mode(mode == "stochastic")
    t0 = time.perf_counter()
    with greedy_actors(agent) if mode == "greedy" else contextlib.nullcontext():
        for b in range(math.ceil(episodes / n)):
            obs_l = [e.reset(seed=EVAL_SEED_BASE * (seed + 1) + b * n + i)[0] for i, e in enumerate(envs)]
            agent.reset_action_noise(list(range(n)))
            ret = np.zeros(n)
            for t in range(MAX_CYCLES):
                obs = {a: np.stack([np.asarray(o[a], dtype=np.float32) for o in obs_l]) for a in agent_ids}
                action, _ = agent.get_action(obs=obs, infos=None)
                obs_l = []
                for i, e in enumerate(envs):
                    o, r, te, tr, _ = e.step({a: int(np.asarray(action[a])[i]) for a in agent_ids})
                    ret[i] += r[agent_ids[1]]
                    if t == MAX_CYCLES - 1:
                        assert all(te[a] or tr[a] for a in agent_ids), "episode did not end at step 25"
                    obs_l.append(o)
            dists.extend(final_distance(e) for e in envs)
            returns.extend(ret.tolist())
    agent.set_training_mode(True)
    d = np.array(dists[:episodes])
    return {
        "episodes": int(d.size),
        "reach_pct": float(100 * np.mean(d < REACH_RADIUS)),
        "d_mean": float(d.mean()),
        "d2_mean": float(np.mean(d**2)),
        "d_median": float(np.median(d)),
        "listener_return_mean": float(np.mean(returns[:episodes])),
        "eval_s": time.perf_counter() - t0,
    }


def main(argv=None) -> None:
    """The command line (argv: a list of str, default sys.argv[1:]): train and score each seed in turn."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--seeds", default="0", help="comma-separated, run one after another")
    ap.add_argument("--episodes", type=int, default=25_000, help="training episodes per seed")
    ap.add_argument("--eval-episodes", type=int, default=1000)
    ap.add_argument("--vec", choices=("sync", "async"), default="sync")
    ap.add_argument("--out", default=str(DEFAULT_OUT), help="path stem; writes STEM.json and STEM.md")
    args = ap.parse_args(argv)
    seeds = [int(s) for s in args.seeds.split(",") if s.strip()]
    out = pathlib.Path(args.out)
    n = HP["NUM_ENVS"]
    rounds = math.ceil(args.episodes / n)

    def log(msg):
        print(time.strftime("%H:%M:%S"), msg, flush=True)

    result = {
        "command": " ".join(shlex.quote(a) for a in [sys.executable, *sys.argv]),
        "versions": versions(),
        "hyperparameters": HP,
        "net_config": NET_CONFIG,
        "hp_source": HP_SOURCE,
        "protocol": {
            "env": "mpe2 simple_speaker_listener_v4, Discrete actions, max_cycles=25",
            "episodes_requested": args.episodes,
            "episodes_trained": rounds * n,
            "rounds": rounds,
            "env_steps": rounds * n * MAX_CYCLES,
            "eval_episodes": args.eval_episodes,
            "reach_radius": REACH_RADIUS,
            "vec": args.vec,
            "torch_threads": torch.get_num_threads(),
            "nice": os.nice(0),
        },
        "seeds": seeds,
        "per_seed": {},
    }
    prev_path = out.with_suffix(".json")
    if prev_path.exists():  # keep the seeds an earlier invocation of the same protocol finished
        prev = json.loads(prev_path.read_text())
        if (
            prev.get("protocol", {}).get("episodes_trained") == rounds * n
            and prev.get("protocol", {}).get("eval_episodes") == args.eval_episodes
        ):
            result["per_seed"].update(prev["per_seed"])
            result["seeds"] = sorted({*map(int, prev["per_seed"]), *seeds})
            seeds = [s for s in seeds if str(s) not in prev["per_seed"]]
    log(f"AgileRL MADDPG peer: seeds {seeds}, {rounds * n} episodes each, out {out}.json; {result['versions']}")
    for seed in seeds:
        t_seed = time.perf_counter()
        random.seed(seed), np.random.seed(seed), torch.manual_seed(seed)
        vec_env = make_vec_env(args.vec, n)
        agent = build_agent(vec_env)
        tr = train(agent, vec_env, rounds, seed, log)
        vec_env.close()
        row = {"train": tr, "eval": {}}
        result["per_seed"][str(seed)] = row
        for mode in ("stochastic", "agilerl_eval", "greedy"):
            ev = evaluate(agent, mode, args.eval_episodes, seed)
            row["eval"][mode] = ev
            log(
                f"seed {seed} eval {mode}: reach {ev['reach_pct']:.1f}% d {ev['d_mean']:.3f} "
                f"d^2 {ev['d2_mean']:.4f} ({ev['eval_s']:.0f} s)"
            )
        row["total_s"] = time.perf_counter() - t_seed
        write_results(out, result)
        log(
            f"seed {seed} done: train {tr['train_s']:.0f} s ({tr['env_steps_per_s']:.0f} env steps/s), "
            f"total {row['total_s']:.0f} s; wrote {out}.json/.md"
        )


if __name__ == "__main__":
    main()
