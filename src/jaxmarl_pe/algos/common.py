"""What the learner families share: the agent description, group-stacked slicing, Polyak averaging and gradient
clipping. No family imports another; each imports these from here (tests/test_layering.py)."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import optax

from jaxmarl_pe.fields import count, field


@dataclasses.dataclass(frozen=True)
class AgentSpec:
    """Static description of one agent."""

    group: int  # index of its group
    slot: int  # index inside the group
    obs_dim: int
    chunks: tuple[int, ...]  # categorical chunk sizes of the action vector, e.g. (5,) or (5, 10)
    algo: str  # the per-team algorithm name, e.g. "maddpg" or "ddpg"
    ensemble: int = 1  # K sub-policies (Sec. 4.3), the same K for every agent of its team; 1: a single policy
    team: str = "good"  # its team, "good" or "adversary" (a team's ensemble draws one sub-policy per episode)
    message: int = 0  # length of its message, the action vector's last entries (0: a silent agent)

    @property
    def act_dim(self) -> int:
        """Length of the action vector."""
        return sum(self.chunks)


CLIP_MODES = ("per_tensor", "global")


def hidden_field():
    """Every family's `hidden` field, the command line's `scenario.hidden`: the MLP widths of each of its
    networks (default two layers of 64), each an integer >= 1."""
    return field((64, 64), help="MLP widths of every network: a width (2 layers) or a list of widths", range=count())


def clip_per_tensor(max_norm: float) -> optax.GradientTransformation:
    """TF's `clip_by_norm` on every tensor separately: g * max_norm / max(|g|, max_norm)."""

    def update(updates, state, params=None):
        del params
        scale = lambda g: g * (max_norm / jnp.maximum(jnp.sqrt(jnp.sum(jnp.square(g))), max_norm))  # noqa: E731
        return jax.tree.map(scale, updates), state

    return optax.GradientTransformation(lambda params: optax.EmptyState(), update)


def gradient_clip(mode: str, max_norm: float) -> optax.GradientTransformation:
    """The gradient bound of a `clip_mode`: "per_tensor" (openai's TF clip_by_norm per variable) or "global"."""
    if mode not in CLIP_MODES:
        raise ValueError(f"clip_mode={mode!r} is not one of {CLIP_MODES}")
    return clip_per_tensor(max_norm) if mode == "per_tensor" else optax.clip_by_global_norm(max_norm)


def take(tree, k: int):
    """Agent k's slice of a group-stacked pytree (leaves [n_g, ...] -> [...])."""
    return jax.tree.map(lambda x: x[k], tree)


def put(tree, k: int, sub):
    """Write agent k's slice `sub` (leaves [...]) back into a group-stacked pytree (leaves [n_g, ...])."""
    return jax.tree.map(lambda x, y: x.at[k].set(y), tree, sub)


def polyak(target, online, tau: float):
    """Soft target update: (1 - tau) * target + tau * online, leaf by leaf (any matching shapes)."""
    return jax.tree.map(lambda t, p: (1.0 - tau) * t + tau * p, target, online)


def select(pred, new, old):
    """Leaf by leaf `new` where the [] bool `pred` holds, else `old` (e.g. policy_delay's skipped rounds)."""
    return jax.tree.map(lambda a, b: jnp.where(pred, a, b), new, old)
