"""The MLPs of openai/maddpg: 2 hidden ReLU layers (64 units by default), linear output.

`tf.contrib.layers.fully_connected` initialises weights Xavier-uniform (Glorot) and biases zero;
flax's Dense default (LeCun normal) is replaced to match.

Two options give the MLP of marlbenchmark/on-policy (MAPPO's reference code, `onpolicy/algorithms/utils/mlp.py`
and its policy head), for the on-policy learner's `orthogonal` and `layer_norm` switches:
* `orthogonal`: orthogonal weights (Saxe et al. 2014), scaled by ReLU's gain sqrt(2) in the hidden layers and by
  `head_gain` in the output layer (on-policy's MPE scripts: `--gain 0.01` for the policy, so that its first logits
  are near 0 and its first policy near uniform); biases zero, as in both codes;
* `layer_norm`: a LayerNorm over the input (on-policy's `use_feature_normalization`) and one after each hidden
  layer's ReLU (its `MLPLayer`), each with a learned scale and offset, epsilon 1e-5 (PyTorch's default).
Both off (the default) is the openai MLP exactly, with the same parameters.
"""

from __future__ import annotations

from typing import Sequence

import flax.linen as nn
import jax

LAYER_NORM_EPS = 1e-5  # PyTorch's nn.LayerNorm default, on-policy's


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
            init = nn.initializers.orthogonal(2.0**0.5)
            head = nn.initializers.orthogonal(self.head_gain)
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
        return jax.numpy.concatenate([MLP(self.hidden, 1, name=f"q{k}")(x) for k in range(self.num)], -1)


def init_mlp(key, hidden: Sequence[int], in_dim: int, out_dim: int):
    """Parameters of an MLP for inputs of size in_dim. Returns (module, params)."""
    module = MLP(tuple(hidden), out_dim)
    return module, module.init(key, jax.numpy.zeros((in_dim,)))
