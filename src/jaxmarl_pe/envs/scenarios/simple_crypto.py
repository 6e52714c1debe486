"""`simple_crypto` (covert communication): Alice sends Bob the goal colour, encrypted with a shared key,
while Eve eavesdrops.

openai `scenarios/simple_crypto.py` (paper) and mpe2 `simple_crypto` 1.1.1; the two agree exactly, so
both variants are the same scenario (only base.py's integration order and action clipping differ, and
nothing moves here). Agents, in mpe2's order, each its own group: eve_0 (team adversary), bob_0 and
alice_0 (team good); none moves, all send 4-dimensional messages. Entities: the 3 agents, then 2
landmarks whose colours are the one-hot vectors e_0, e_1 of length dim_c = 4 (1.0, not JaxMARL's 255).

`State.goal` [] is the goal landmark index and `State.key` [] the index of the landmark whose colour is
Alice's private key, drawn independently; goal colour = e_goal, key = e_key.
Observations: eve (4) = [alice.c(4)]; bob (8) = [key(4), alice.c(4)]; alice (8) = [goal colour(4), key(4)].

Rewards (both variants), with sq(x) = ||c_x - goal colour||^2 and a term skipped while that agent's own
c is all zeros (per agent, not JaxMARL's test over all agents):
* eve: -sq(eve);
* bob and alice (the same value): -sq(bob) + sq(eve). Alice's own message never enters a reward.
Metrics: `bob_dist` [] and `eve_dist` [] the squared distances sq(bob) and sq(eve) (always, without the
zero-message skip); `bob_correct` [] and `eve_correct` [] bool, whether the argmax of that agent's message
is the goal (the paper's success rate; openai's benchmark_data returns the raw (c, goal colour) pair).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.envs.base import EITHER_SIGN, NONPOSITIVE, Group, MPEEnv, State, uniform
from jaxmarl_pe.envs.spec import LETTERS, Spec, Style, grey

EVE, BOB, ALICE = 0, 1, 2
NUM_LANDMARKS = 2
DIM_C = 4
DEFINITIONS = {
    "bob_success_pct": "% of episodes where the argmax of Bob's message equals the goal at the last step",
    "eve_success_pct": "the same for Eve",
    "delta_pct": "bob_success_pct - eve_success_pct",
}


def summary(m: dict) -> dict:
    """{metric: float} of one seed's episodes (`DEFINITIONS`); m: bob_correct, eve_correct [25, episodes]."""
    out = dict(
        bob_success_pct=100.0 * float(np.mean(m["bob_correct"][-1])),
        eve_success_pct=100.0 * float(np.mean(m["eve_correct"][-1])),
    )
    out["delta_pct"] = out["bob_success_pct"] - out["eve_success_pct"]
    return out


def scripted(env, state):
    """Alice says the goal; Bob and Eve repeat what Alice said (no encryption). -> (targets [3, 2], messages [3])."""
    alice = jnp.argmax(state.c[ALICE]).astype(jnp.int32)
    return state.p_pos[:3], jnp.stack([alice, alice, state.goal.astype(jnp.int32)])


def colours(env, state) -> np.ndarray:
    """[5, 3]: Eve red, Bob the goal's colour, Alice dark grey; landmarks their one-hot colours (openai's are of
    length dim_c = 4, drawn by their first 3 channels)."""
    landmarks = np.eye(3)[: env.num_landmarks]
    bob = landmarks[int(state.goal)]  # Bob wears the goal colour
    return np.concatenate([np.stack([np.array([0.75, 0.25, 0.25]), bob, grey(0.25)]), landmarks])


def notes(env, state) -> list[str]:
    """The goal's and the key's letters, one line."""
    return [f"goal {LETTERS[int(state.goal)]}, key {LETTERS[int(state.key)]}"]


class SimpleCrypto(MPEEnv):
    name = "simple_crypto"
    spec = Spec(summary=summary, definitions=DEFINITIONS, scripted=scripted, style=Style(colours, notes=notes))

    def __init__(self, variant: str = "paper", continuous_actions: bool = False):
        groups = [
            Group("eve", "adversary", ("eve_0",), EVE, obs_dim=DIM_C, move=False, msg=DIM_C),
            Group("bob", "good", ("bob_0",), BOB, obs_dim=2 * DIM_C, move=False, msg=DIM_C),
            Group("alice", "good", ("alice_0",), ALICE, obs_dim=2 * DIM_C, move=False, msg=DIM_C),
        ]
        num_entities = 3 + NUM_LANDMARKS
        self._build(
            variant,
            groups,
            num_landmarks=NUM_LANDMARKS,
            dim_c=DIM_C,
            size=[0.05] * num_entities,
            movable=[False] * num_entities,
            collide=[False] * num_entities,
            max_speed=[None] * num_entities,
            accel=[5.0] * 3,
            continuous_actions=continuous_actions,
        )

    def reset_state(self, key) -> State:
        key_goal, key_private, key_pos = jax.random.split(key, 3)
        goal = jax.random.randint(key_goal, (), 0, NUM_LANDMARKS, dtype=jnp.int32)
        private = jax.random.randint(key_private, (), 0, NUM_LANDMARKS, dtype=jnp.int32)
        # Positions are drawn as the reference does, although nothing moves or observes them.
        p_pos = uniform(key_pos, (self.num_entities, 2), -1.0, 1.0)
        return State(
            p_pos=p_pos,
            p_vel=jnp.zeros_like(p_pos),
            c=jnp.zeros((3, DIM_C), p_pos.dtype),
            step=jnp.zeros((), jnp.int32),
            goal=goal,
            key=private,
        )

    def _colours(self, state: State):
        """(goal colour [dim_c], key colour [dim_c]) as one-hot vectors in the state's float dtype."""
        dtype = state.c.dtype
        return jax.nn.one_hot(state.goal, DIM_C, dtype=dtype), jax.nn.one_hot(state.key, DIM_C, dtype=dtype)

    def observations(self, state: State) -> tuple:
        goal, private = self._colours(state)
        alice_c = state.c[ALICE]
        return (alice_c[None], jnp.concatenate([private, alice_c])[None], jnp.concatenate([goal, private])[None])

    def _squared_errors(self, state: State):
        """[3] squared distance of each agent's message from the goal colour."""
        goal, _ = self._colours(state)
        return jnp.sum(jnp.square(state.c - goal), axis=-1)

    def rewards(self, state: State) -> jax.Array:
        spoke = jnp.any(state.c != 0, axis=-1)
        term = jnp.where(spoke, self._squared_errors(state), 0.0)
        good = term[EVE] - term[BOB]
        return jnp.stack([-term[EVE], good, good])

    def reward_signs(self) -> dict:
        """The per-step reward's signs per team (`MPEEnv.reward_signs`): eve's -sq(eve) is never above 0; bob
        and alice's -sq(bob) + sq(eve) takes either sign."""
        return {"adversary": NONPOSITIVE, "good": EITHER_SIGN}

    def metrics(self, state: State) -> dict:
        sq = self._squared_errors(state)
        guess = jnp.argmax(state.c[np.array([BOB, EVE])], axis=-1)
        return {
            "bob_dist": sq[BOB],
            "eve_dist": sq[EVE],
            "bob_correct": guess[0] == state.goal,
            "eve_correct": guess[1] == state.goal,
        }
