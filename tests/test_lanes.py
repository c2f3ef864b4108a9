"""``vmap_innermost`` against ``jax.vmap``: the same numbers, function by function.

The reference is JAX's own batching of the same function; the functions cover every rule
of :mod:`jaxins._lanes` (elementwise with size-1 broadcasting, dot_general with batch and
several contracted axes, reductions, slices, concatenation, pads, transposes, reshapes, a
scan whose carry becomes batched only through its body, a cond on a shared index, a custom
JVP, the fallback), and the two filters' log-posteriors that the sampler evaluates.
"""

from __future__ import annotations

from functools import partial

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from jax import lax

from jaxins._lanes import vmap_innermost

RNG = np.random.default_rng(3)


def _both(fn, *args, in_axes=0):
    expected = jax.jit(jax.vmap(fn, in_axes=in_axes))(*args)
    got = jax.jit(vmap_innermost(fn, in_axes=in_axes))(*args)
    return expected, got


def _close(expected, got, rtol=1e-13, atol=1e-13):
    leaves = jax.tree_util.tree_leaves
    for e, g in zip(leaves(expected), leaves(got), strict=True):
        assert e.shape == g.shape and e.dtype == g.dtype
        np.testing.assert_allclose(np.asarray(g), np.asarray(e), rtol=rtol, atol=atol)


def test_elementwise_broadcasting_reductions_and_shapes():
    def fn(a, b):
        c = a[:, None] * b[None, :] + jnp.sin(a).sum()  # (3, 4), size-1 broadcasts
        d = jnp.concatenate([c, jnp.ones((1, 4))], axis=0)  # (4, 4) with a shared part
        e = jnp.pad(d, ((1, 0), (0, 2)), constant_values=0.5).T.reshape(-1)
        f = jnp.where(e > 0.7, e, -e) ** 2 + jnp.maximum(e, 0.2)
        return f.max(), jnp.stack([f[:3], e[2:5]]), jnp.cumsum(f)[-1], jnp.clip(a, 0.1, 0.5)

    a = jnp.asarray(RNG.standard_normal((5, 3)))
    b = jnp.asarray(RNG.standard_normal(4))
    _close(*_both(fn, a, b, in_axes=(0, None)))


@pytest.mark.parametrize("batched", [(True, True), (True, False), (False, True)])
def test_dot_general_with_batch_and_several_contracted_axes(batched):
    def fn(x, y, w):  # x (2, 3, 4), y (2, 4, 2), w (2, 3, 4, 5) per member
        plain = x[0] @ y[0]
        # batch axis 0, contracting axes (1, 2) of x with (1, 2) of w
        general = lax.dot_general(x, w, (((1, 2), (1, 2)), ((0,), (0,))))
        return plain, general, jnp.einsum("bij,bjk->bik", x, y)

    x = jnp.asarray(RNG.standard_normal((6, 2, 3, 4)))
    y = jnp.asarray(RNG.standard_normal((6, 2, 4, 2)))
    w = jnp.asarray(RNG.standard_normal((6, 2, 3, 4, 5)))
    first, second = batched
    axes = (0 if first else None, 0 if second else None, 0 if second else None)
    args = (x if first else x[0], y if second else y[0], w if second else w[0])
    _close(*_both(fn, *args, in_axes=axes))


def test_scan_whose_carry_is_batched_only_by_its_body_and_a_cond():
    xs = jnp.asarray(RNG.standard_normal((50, 3)))  # shared by all members

    def fn(theta):
        def step(carry, x):
            shared, own = carry  # `shared` starts unbatched and becomes batched at step 1
            branch = jnp.where(x[0] > 0, 1, 0)
            bump = lax.switch(branch, [lambda v: v * 0.5, lambda v: v + 1.0], own)
            new = shared * 0.9 + theta * x + 0.01 * jnp.sum(own * own)
            return (new, own * 0.99 + x[:2].sum()), (new.sum(), bump)

        (shared, own), ys = lax.scan(step, (jnp.zeros(3), jnp.ones(2) * theta[0]), xs)
        return shared, own, ys

    theta = jnp.asarray(RNG.standard_normal((7, 3)))
    _close(*_both(fn, theta))


def test_custom_jvp_and_the_fallback_rule():
    def fn(x):
        m = x.reshape(3, 3)
        spd = m @ m.T + 3 * jnp.eye(3)
        chol = jnp.linalg.cholesky(spd)  # no trailing-axis rule: vmap of the primitive
        return jax.nn.softplus(x).sum(), chol, jnp.sort(x)

    x = jnp.asarray(RNG.standard_normal((4, 9)))
    _close(*_both(fn, x), rtol=1e-12, atol=1e-12)


def test_unbatched_outputs_are_broadcast_and_bad_axes_refused():
    got = jax.jit(vmap_innermost(lambda a, b: (a * 2, b + 1), in_axes=(0, None)))(
        jnp.ones((3, 2)), jnp.zeros(4)
    )
    assert got[0].shape == (3, 2) and got[1].shape == (3, 4)
    with pytest.raises(ValueError, match="axis 0"):
        vmap_innermost(lambda a: a, in_axes=1)(jnp.ones((3, 2)))
    with pytest.raises(ValueError, match="at least one batched"):
        vmap_innermost(lambda a: a, in_axes=None)(jnp.ones(3))


@pytest.fixture(scope="module")
def problems():
    import jaxins
    from jaxins.records import read_record
    from tuning.optimize import translation_block, tune_setup

    jaxins.enable_float64()
    from pathlib import Path

    record = read_record(Path(__file__).parent.parent / "data" / "launch.csv")
    setup = tune_setup(record)
    u_a = np.asarray(setup.attitude.parameters.reference, float)
    translation, _ = translation_block(setup, u_a)
    u_t = np.asarray(translation.parameters.reference, float)
    return ((setup.attitude, u_a), (translation, u_t))


@pytest.mark.parametrize("block", [0, 1], ids=["attitude", "translation"])
def test_filter_log_posteriors_equal_vmap(problems, block):
    """The sampler's log-probability (a 6,000-sample filter under lax.scan, store='final')
    batched with the walkers innermost gives jax.vmap's values to round-off."""
    from tuning import likelihood as lk

    problem, u = problems[block]
    fn = partial(lk._log_posterior, spec=problem.spec)
    thetas = jnp.asarray(u + 0.2 * RNG.standard_normal((8, u.size)))
    expected, got = _both(fn, thetas, problem.data, in_axes=(0, None))
    assert np.all(np.isfinite(np.asarray(expected)))
    # log-likelihoods of about 5e4 summed over 6,000 steps: a few ulps of each term
    np.testing.assert_allclose(np.asarray(got), np.asarray(expected), rtol=1e-13, atol=1e-9)
