"""The MLP's on-policy options (`networks.MLP`): off, the openai MLP exactly; `orthogonal`, weights whose columns are
orthogonal at the stated gains (the policy's first logits near 0); `layer_norm`, an output blind to the input's
scale and offset. And the on-policy learner builds its networks from its switches."""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np

from jaxmarl_pe.algos.common import AgentSpec
from jaxmarl_pe.algos.onpolicy import PGConfig, PolicyGradient
from jaxmarl_pe.networks import MLP, orthogonal_init


def kernels(params) -> list:
    return [params["params"][k]["kernel"] for k in sorted(params["params"]) if k.startswith("Dense")]


def test_the_default_mlp_is_glorot_with_no_normalisation():
    x = jnp.ones((7,))
    plain = MLP((64, 64), 5).init(jax.random.key(0), x)
    assert sorted(plain["params"]) == ["Dense_0", "Dense_1", "Dense_2"]
    # Glorot-uniform: |w| <= sqrt(6 / (fan_in + fan_out)) for every weight, and the same draw as an explicit build
    bound = np.sqrt(6.0 / (64 + 5))
    assert float(jnp.abs(kernels(plain)[2]).max()) <= bound
    again = MLP((64, 64), 5, orthogonal=False, head_gain=0.01, layer_norm=False).init(jax.random.key(0), x)
    assert all(np.array_equal(a, b) for a, b in zip(jax.tree.leaves(plain), jax.tree.leaves(again)))


def test_orthogonal_weights_carry_their_gains():
    x = jnp.ones((7,))
    params = MLP((64, 64), 5, orthogonal=True, head_gain=0.01).init(jax.random.key(1), x)
    w0, w1, head = kernels(params)
    # [in, out] with in < out (7 -> 64): orthonormal rows times sqrt 2, so W W^T = 2 I
    np.testing.assert_allclose(w0 @ w0.T, 2.0 * np.eye(7), atol=1e-5)
    np.testing.assert_allclose(w1 @ w1.T, 2.0 * np.eye(64), atol=1e-4)
    # 64 -> 5: orthonormal columns times 0.01, so W^T W = 1e-4 I
    np.testing.assert_allclose(head.T @ head, 1e-4 * np.eye(5), atol=1e-9)
    assert all(not np.any(params["params"][k]["bias"]) for k in params["params"])  # zero biases
    logits = MLP((64, 64), 5, orthogonal=True, head_gain=0.01).apply(params, jax.random.normal(jax.random.key(2), (7,)))
    plain = MLP((64, 64), 5)
    glorot = plain.apply(plain.init(jax.random.key(1), x), jax.random.normal(jax.random.key(2), (7,)))
    assert float(jnp.abs(logits).max()) < 0.05 < float(jnp.abs(glorot).max())  # a near-uniform first policy


def test_layer_norm_makes_the_output_blind_to_the_inputs_scale_and_offset():
    net = MLP((16, 16), 3, layer_norm=True)
    x = jax.random.normal(jax.random.key(3), (4, 6))
    params = net.init(jax.random.key(4), x[0])
    assert sorted(params["params"]) == ["Dense_0", "Dense_1", "Dense_2", "LayerNorm_0", "LayerNorm_1", "LayerNorm_2"]
    np.testing.assert_allclose(net.apply(params, 3.0 * x + 5.0), net.apply(params, x), rtol=1e-4, atol=1e-4)
    plain = MLP((16, 16), 3)
    pp = plain.init(jax.random.key(4), x[0])
    assert not np.allclose(plain.apply(pp, 3.0 * x + 5.0), plain.apply(pp, x), atol=1e-2)


def test_the_on_policy_learner_builds_its_networks_from_its_switches():
    spec = AgentSpec(0, 0, 4, (5,), "ippo")
    base = PGConfig(hidden=(8, 8))
    plain = PolicyGradient((spec,), base).init(jax.random.key(0))[0].params
    assert "LayerNorm_0" not in plain["pi"]["params"]
    on = PolicyGradient((spec,), dataclasses.replace(base, orthogonal=True, policy_gain=0.5, layer_norm=True))
    params = on.init(jax.random.key(0))[0].params
    assert "LayerNorm_0" in params["pi"]["params"] and "LayerNorm_0" in params["v"]["params"]
    pi_head, v_head = params["pi"]["params"]["Dense_2"]["kernel"][0], params["v"]["params"]["Dense_2"]["kernel"][0]
    np.testing.assert_allclose(pi_head.T @ pi_head, 0.25 * np.eye(5), atol=1e-6)  # the policy's gain, 0.5
    np.testing.assert_allclose(v_head.T @ v_head, np.eye(1), atol=1e-6)  # V's head: gain 1


def test_orthogonal_init_is_the_polar_factor_of_its_gaussian_draw():
    # the polar factor U V^T of the Gaussian the initializer draws, computed here by numpy's SVD (on the host)
    key = jax.random.key(7)
    for shape in ((64, 64), (64, 5), (3, 64)):
        rows, cols = shape
        a = np.asarray(jax.random.normal(key, (max(rows, cols), min(rows, cols))), np.float64)
        u, _, vt = np.linalg.svd(a, full_matrices=False)
        want = u @ vt if rows >= cols else (u @ vt).T
        got = np.asarray(jax.jit(lambda k, s=shape: orthogonal_init(0.5)(k, s))(key))
        np.testing.assert_allclose(got, 0.5 * want, atol=2e-5)


def test_a_vmapped_orthogonal_init_calls_no_lapack_kernel():
    """jaxlib 0.10.2's batched CPU QR deadlocks its thread pool when several run at once (networks' docstring): a
    vmapped, jitted init of speaker-listener's on-policy networks over 3 seeds never returned with flax's
    initializer. Ours is matrix products alone."""
    specs = (AgentSpec(0, 0, 3, (3,), "mappo"), AgentSpec(1, 0, 11, (5,), "mappo"))
    learner = PolicyGradient(specs, PGConfig(hidden=(64, 64), orthogonal=True, value_norm=True))
    keys = jax.random.split(jax.random.key(0), 3)
    assert "custom_call" not in jax.jit(jax.vmap(learner.init)).lower(keys).as_text()
    params = jax.jit(jax.vmap(learner.init))(keys)
    head = params[0].params["pi"]["params"]["Dense_2"]["kernel"]  # [3 seeds, 1 agent, 64, 3]
    np.testing.assert_allclose(
        np.einsum("saik,sail->sakl", head, head)[:, 0], np.broadcast_to(1e-4 * np.eye(3), (3, 3, 3)), atol=1e-9
    )
    assert not np.allclose(head[0], head[1])  # every seed its own draw
