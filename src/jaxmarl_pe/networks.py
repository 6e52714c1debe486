"""The MLPs of openai/maddpg: 2 hidden ReLU layers (64 units by default), linear output.

`tf.contrib.layers.fully_connected` initialises weights Xavier-uniform (Glorot) and biases zero;
flax's Dense default (LeCun normal) is replaced to match.

Two options give the MLP of marlbenchmark/on-policy (MAPPO's reference code, `onpolicy/algorithms/utils/mlp.py`
and its policy head), for the on-policy learner's `orthogonal` and `layer_norm` switches:
* `orthogonal`: orthogonal weights (Saxe et al. 2014), scaled by ReLU's gain sqrt(2) in the hidden layers and by
  `head_gain` in the output layer (on-policy's MPE scripts: `--gain 0.01` for the policy, so that its first logits
  are near 0 and its first policy near uniform); biases zero, as in both codes. The weights are the orthogonal
  polar factor of a Gaussian matrix (`orthogonal_init`), Haar-distributed as PyTorch's QR-based draw is, computed
  with matrix products alone: jaxlib 0.10.2's batched CPU QR (`lapack_sorgqr_ffi`) splits its batch over the
  intra-op thread pool and waits on it, and several of them at once deadlock that pool (a vmapped init of 3 seeds
  of speaker-listener's four MLPs on 2 cores never returns), so flax's `orthogonal` initializer is not used;
* `layer_norm`: a LayerNorm over the input (on-policy's `use_feature_normalization`) and one after each hidden
  layer's ReLU (its `MLPLayer`), each with a learned scale and offset, epsilon 1e-5 (PyTorch's default).
Both off (the default) is the openai MLP exactly, with the same parameters.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax
import jax.numpy as jnp
import numpy as np

LAYER_NORM_EPS = 1e-5  # PyTorch's nn.LayerNorm default, on-policy's


# Newton-Schulz steps: 1.5**40 > 1e7, so a singular value 1e-7 of |A|_F nears 1 by step 40, then converges quadratically
POLAR_STEPS = 60


def orthogonal_init(gain: float = 1.0):
    """A flax initializer of orthogonal weights times `gain`: for shape [..., in, out], the rows (in <= out) or the
    columns (in > out) of the [prod(...) * in, out] matrix orthonormal. The polar factor U of a standard Gaussian
    matrix A = U P, which is Haar-distributed (A's law is invariant under orthogonal maps, and polar(Q A) = Q
    polar(A)), by the Newton-Schulz iteration X <- 1.5 X - 0.5 X X^T X from X = A / |A|_F: every singular value
    starts in (0, 1], grows by up to 1.5x per step and converges to 1, with the singular vectors kept."""

    def init(key, shape, dtype=jnp.float32):
        rows, cols = int(np.prod(shape[:-1])), shape[-1]
        a = jax.random.normal(key, (max(rows, cols), min(rows, cols)), jnp.float32)  # tall: X^T X is the small one
        x = a / jnp.linalg.norm(a)
        x = jax.lax.fori_loop(0, POLAR_STEPS, lambda _, x: 1.5 * x - 0.5 * x @ (x.T @ x), x)
        x = x if rows >= cols else x.T
        return (gain * x).reshape(shape).astype(dtype)

    return init


class MLP(nn.Module):
    """x: [..., in] -> [..., out]. Glorot-uniform weights and no normalisation unless `orthogonal` / `layer_norm`
    (see the module docstring)."""

    hidden: Sequence[int]
    out: int
    orthogonal: bool = False
    head_gain: float = 1.0  # orthogonal only: the output layer's gain
    layer_norm: bool = False

    @nn.compact
    def __call__(self, x):
        if self.orthogonal:
            init, head = orthogonal_init(2.0**0.5), orthogonal_init(self.head_gain)
        else:
            init = head = nn.initializers.glorot_uniform()
        if self.layer_norm:
            x = nn.LayerNorm(epsilon=LAYER_NORM_EPS)(x)
        for width in self.hidden:
            x = nn.relu(nn.Dense(width, kernel_init=init)(x))
            if self.layer_norm:
                x = nn.LayerNorm(epsilon=LAYER_NORM_EPS)(x)
        return nn.Dense(self.out, kernel_init=head)(x)


class Ensemble(nn.Module):
    """`num` independent MLPs with one output each (MATD3's twin critics). x: [..., in] -> [..., num]."""

    hidden: Sequence[int]
    num: int

    @nn.compact
    def __call__(self, x):
        return jnp.concatenate([MLP(self.hidden, 1, name=f"q{k}")(x) for k in range(self.num)], -1)


def init_mlp(key, hidden: Sequence[int], in_dim: int, out_dim: int):
    """Parameters of an MLP for inputs of size in_dim. Returns (module, params)."""
    module = MLP(tuple(hidden), out_dim)
    return module, module.init(key, jax.numpy.zeros((in_dim,)))
