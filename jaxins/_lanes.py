"""``jax.vmap`` with the batch as the innermost (SIMD) axis, for filter loops on CPU.

Under :func:`jax.vmap` the batch axis of a filter becomes the *outermost* axis of every
array in its loop, and XLA:CPU then vectorises inside one member's small matrices (7 to 10
rows: half a vector register, with remainder loops), so a vmapped filter costs about as much
per member as a single call.  :func:`vmap_innermost` evaluates the function's jaxpr with the
batch as the *last* axis of every batched value instead: ``P`` is ``(d, d, W)``, a product
``F P`` is ``d`` multiply-adds of whole ``(d, d, W)`` slabs, and each instruction works on
``W`` members at once.  The arithmetic is the same operation by operation (results agree
with :func:`jax.vmap` to the last bits or a few ulps, ``tests/test_lanes.py``).

The interpreter keeps, for every value, whether it carries the batch axis (a record's arrays
shared by all members do not, and are never copied ``W`` times).  Hot primitives have rules
written for the trailing axis: elementwise arithmetic, broadcasts, reshapes, slices,
concatenation, transposes, reductions and ``dot_general`` (as unrolled multiply-adds over
the contracted axis), and the structural ones (``scan``, ``jit``, ``checkpoint``,
``custom_jvp``, ``cond`` on an unbatched index).  Any other primitive falls back to
:func:`jax.vmap` of that primitive alone (``in_axes=-1, out_axes=-1``), which is correct
for every primitive and only slower.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jax.extend import core

__all__ = ["vmap_innermost"]

#: contracted or reduced axes up to this size are unrolled into multiply-adds of slabs (an
#: XLA:CPU reduction over a non-minor axis is several times slower than the adds)
_UNROLL = 32
#: sums with at most this many elements per member are computed once and stored (see
#: :func:`_materialised`); larger ones (a covariance) are left for XLA to fuse
_SMALL = 40

_ELEMENTWISE = {
    "add", "add_any", "sub", "mul", "div", "max", "min", "pow", "atan2", "rem", "and", "or",
    "xor", "eq", "ne", "lt", "le", "gt", "ge", "nextafter", "select_n", "clamp",
}  # fmt: skip
_UNARY = {
    "exp", "exp2", "log", "log1p", "expm1", "sin", "cos", "tan", "asin", "acos", "atan",
    "sinh", "cosh", "tanh", "asinh", "acosh", "atanh", "sqrt", "rsqrt", "cbrt", "neg", "abs",
    "sign", "floor", "ceil", "round", "is_finite", "not", "integer_pow", "square", "logistic",
    "erf", "erfc", "erf_inv", "lgamma", "digamma", "convert_element_type", "reduce_precision",
    "copy", "copy_p", "real", "imag", "squeeze", "split", "reduce_max", "reduce_min",
    "reduce_and", "reduce_or", "reduce_prod", "argmax", "argmin", "cumsum", "cumprod",
    "cummax", "cummin",
}  # fmt: skip
# (squeeze, split, the reductions and cumulative ops name leading axes only, so they apply
# unchanged to a value with a trailing batch axis)


def _widen(x: Any, width: int) -> jax.Array:
    """An unbatched value given the batch axis (a broadcast XLA fuses into its consumer)."""
    x = jnp.asarray(x)
    return jnp.broadcast_to(x[..., None], (*x.shape, width))


def _ensure(x: Any, batched: bool, want: bool, width: int) -> Any:
    return _widen(x, width) if want and not batched else x


def _bind(eqn: core.JaxprEqn, values: Sequence[Any]) -> list[Any]:
    params = eqn.primitive.get_bind_params(eqn.params)
    out = eqn.primitive.bind(*values, **params)
    return list(out) if eqn.primitive.multiple_results else [out]


def _fallback(eqn: core.JaxprEqn, values, flags, width) -> list[Any]:
    params = eqn.primitive.get_bind_params(eqn.params)

    def one(*args):
        return eqn.primitive.bind(*args, **params)

    axes = [-1 if f else None for f in flags]
    out = jax.vmap(one, in_axes=axes, out_axes=-1, axis_size=width)(*values)
    return list(out) if eqn.primitive.multiple_results else [out]


def _sum_axis(x: jax.Array, axis: int) -> jax.Array:
    n = x.shape[axis]
    if n > _UNROLL or n == 0:
        return jnp.sum(x, axis=axis)
    total = lax.index_in_dim(x, 0, axis, keepdims=False)
    for i in range(1, n):
        total = total + lax.index_in_dim(x, i, axis, keepdims=False)
    return total


def _dot_general(eqn, values, flags, width):
    (lc, rc), (lb, rb) = eqn.params["dimension_numbers"]
    lhs, rhs = (jnp.asarray(v) for v in values)
    l_nd = lhs.ndim - flags[0]
    r_nd = rhs.ndim - flags[1]
    lf = [i for i in range(l_nd) if i not in lc and i not in lb]
    rf = [i for i in range(r_nd) if i not in rc and i not in rb]
    # lhs as (batch, free, contracted, W|1), rhs as (batch, contracted, free, W|1)
    lhs = lhs if flags[0] else lhs[..., None]
    rhs = rhs if flags[1] else rhs[..., None]
    lhs = jnp.transpose(lhs, (*lb, *lf, *lc, l_nd))
    rhs = jnp.transpose(rhs, (*rb, *rc, *rf, r_nd))
    shape_b = lhs.shape[: len(lb)]
    shape_lf = lhs.shape[len(lb) : len(lb) + len(lf)]
    shape_rf = rhs.shape[len(rb) + len(rc) : len(rb) + len(rc) + len(rf)]
    nb, nl, nr = (math.prod(s) for s in (shape_b, shape_lf, shape_rf))
    nc = math.prod(values[0].shape[i] for i in lc)
    lhs = lhs.reshape(nb, nl, nc, lhs.shape[-1])
    rhs = rhs.reshape(nb, nc, nr, rhs.shape[-1])
    if nc > _UNROLL or nc == 0:
        out = jnp.sum(lhs[:, :, :, None, :] * rhs[:, None, :, :, :], axis=2)
    else:  # one slab product per contracted index, so that XLA fuses the sum into one loop
        out = lhs[:, :, 0, None, :] * rhs[:, None, 0, :, :]
        for c in range(1, nc):
            out = out + lhs[:, :, c, None, :] * rhs[:, None, c, :, :]
    out = _materialised(jnp.broadcast_to(out, (nb, nl, nr, width)))
    dtype = eqn.params.get("preferred_element_type") or out.dtype
    return [out.reshape(*shape_b, *shape_lf, *shape_rf, width).astype(dtype)]


def _materialised(x: jax.Array) -> jax.Array:
    """``x`` computed once and stored, where it is small.

    Written as multiply-adds, a sum of products is cheap elementwise arithmetic to XLA,
    which then fuses it into each consumer and redoes it for every element the consumer
    reads: a 3x3 innovation covariance broadcast into a 10x10 Joseph update is recomputed
    100 times.  (XLA:CPU's own reductions are never duplicated so, but they do not vectorise
    across a minor batch axis.)  A while loop whose trip count XLA cannot know (1, or 2
    where ``x`` starts with a NaN; either way ``x`` comes out unchanged) stores ``x`` in its
    own buffer: nothing fuses across a loop.  Small values (a few rows per member: gains,
    innovation covariances, Jacobians) are the ones read many times; a covariance is
    consumed elementwise and stays fusible.  The only effect on the values: ``-0.0``
    comes out as ``+0.0``.
    """
    if x.size > _SMALL * x.shape[-1]:
        return x
    once = 1 + jnp.isnan(x.reshape(-1)[0]).astype(jnp.int32)

    def body(carry):
        i, v = carry
        return i + 1, v + jnp.zeros((), v.dtype) * i.astype(v.dtype)  # 0.0 * i: not folded

    return lax.while_loop(lambda c: c[0] < once, body, (jnp.int32(0), x))[1]


def _contractible(eqn: core.JaxprEqn, products: dict) -> bool:
    (operand,) = eqn.invars
    axes = eqn.params["axes"]
    return (
        not isinstance(operand, core.Literal)
        and operand in products
        and len(axes) == 1
        and operand.aval.shape[axes[0]] <= _UNROLL
    )


def _contract(factors, axis: int, width: int) -> jax.Array:
    """``reduce_sum(a * b, axis)`` as ``Σᵢ aᵢ bᵢ`` over slices of the factors: written so,
    XLA fuses the products and the sum into one loop instead of storing ``a * b`` (the
    matrix products of :mod:`jaxins._linalg` and of ``jax.jacfwd`` are of this form)."""
    (a, fa), (b, fb) = factors
    bases = [jnp.shape(v)[: jnp.ndim(v) - f] for v, f in factors]
    n = np.broadcast_shapes(*bases)[axis]
    a = a if fa else jnp.asarray(a)[..., None]
    b = b if fb else jnp.asarray(b)[..., None]

    def term(i):
        ai = lax.index_in_dim(a, i if a.shape[axis] > 1 else 0, axis, keepdims=False)
        bi = lax.index_in_dim(b, i if b.shape[axis] > 1 else 0, axis, keepdims=False)
        return ai * bi

    total = term(0)
    for i in range(1, n):
        total = total + term(i)
    shape = np.broadcast_shapes(*(jnp.shape(v)[: jnp.ndim(v) - f] for v, f in factors))
    shape = (*shape[:axis], *shape[axis + 1 :], width)
    return _materialised(jnp.broadcast_to(total, shape))


def _reduce_sum(eqn, values, flags, width):
    (x,) = values
    for axis in sorted(eqn.params["axes"], reverse=True):
        x = _sum_axis(x, axis)
    return [_materialised(x)]


def _broadcast_in_dim(eqn, values, flags, width):
    x, *dyn = values
    if dyn:
        return _fallback(eqn, values, flags, width)
    p = eqn.params
    shape = (*p["shape"], width)
    dims = (*p["broadcast_dimensions"], len(p["shape"]))
    return [lax.broadcast_in_dim(x, shape, dims)]


def _reshape(eqn, values, flags, width):
    (x,) = values
    if eqn.params.get("dimensions") is not None:
        return _fallback(eqn, values, flags, width)
    return [jnp.reshape(x, (*eqn.params["new_sizes"], width))]


def _transpose(eqn, values, flags, width):
    (x,) = values
    perm = eqn.params["permutation"]
    return [jnp.transpose(x, (*perm, len(perm)))]


def _slice(eqn, values, flags, width):
    (x,) = values
    p = eqn.params
    strides = None if p["strides"] is None else (*p["strides"], 1)
    return [lax.slice(x, (*p["start_indices"], 0), (*p["limit_indices"], width), strides)]


def _concatenate(eqn, values, flags, width):
    parts = [_ensure(v, f, True, width) for v, f in zip(values, flags, strict=True)]
    return [lax.concatenate(parts, eqn.params["dimension"])]


def _stack(eqn, values, flags, width):
    parts = [_ensure(v, f, True, width) for v, f in zip(values, flags, strict=True)]
    return [jnp.stack(parts, axis=eqn.params["axis"])]


def _pad(eqn, values, flags, width):
    x, value = values
    if flags[1]:
        return _fallback(eqn, values, flags, width)
    return [lax.pad(x, value, (*eqn.params["padding_config"], (0, 0, 0)))]


def _elementwise(eqn, values, flags, width):
    # lax broadcasts size-1 axes of equal-rank operands (and select_n a scalar predicate):
    # every operand is broadcast to the result's shape with the batch axis appended
    bases = [jnp.shape(v)[: jnp.ndim(v) - f] for v, f in zip(values, flags, strict=True)]
    shape = (*np.broadcast_shapes(*bases), width)
    full = [
        jnp.broadcast_to(v if f else jnp.asarray(v)[..., None], shape)
        for v, f in zip(values, flags, strict=True)
    ]
    return _bind(eqn, full)


def _call(jaxpr_of: Callable[[dict], core.ClosedJaxpr | core.Jaxpr]):
    def rule(eqn, values, flags, width):
        inner = jaxpr_of(eqn.params)
        consts = inner.consts if isinstance(inner, core.ClosedJaxpr) else ()
        body = inner.jaxpr if isinstance(inner, core.ClosedJaxpr) else inner
        return _evaluate(body, consts, values, flags, width)[0]

    return rule


def _flags(jaxpr: core.Jaxpr, flags: Sequence[bool]) -> list[bool]:
    """Which outputs of ``jaxpr`` carry the batch axis, given which inputs do."""
    env = dict(zip(jaxpr.invars, flags, strict=True))

    def read(v):
        return False if isinstance(v, core.Literal) else env.get(v, False)

    for eqn in jaxpr.eqns:
        for v, f in zip(eqn.outvars, _eqn_flags(eqn, [read(v) for v in eqn.invars]), strict=True):
            env[v] = f
    return [read(v) for v in jaxpr.outvars]


def _eqn_flags(eqn: core.JaxprEqn, flags: Sequence[bool]) -> list[bool]:
    """Which outputs of one equation carry the batch axis: those of its body for a scan or
    a call, otherwise all of them where any input does."""
    if eqn.primitive.name == "scan":
        return _scan_flags(eqn.params, flags)
    if eqn.primitive.name in _CALLS:
        inner = _CALL_JAXPR[eqn.primitive.name](eqn.params)
        body = inner.jaxpr if isinstance(inner, core.ClosedJaxpr) else inner
        return _flags(body, flags)
    return [any(flags)] * len(eqn.outvars)


def _scan_flags(params: dict, flags: Sequence[bool]) -> list[bool]:
    """Output flags of a scan: its carry's flags to a fixed point, then the stacked outputs."""
    nc, nk = params["num_consts"], params["num_carry"]
    body = params["jaxpr"].jaxpr
    carry = list(flags[nc : nc + nk])
    while True:
        out = _flags(body, [*flags[:nc], *carry, *flags[nc + nk :]])
        merged = [a or b for a, b in zip(carry, out[:nk], strict=True)]
        if merged == carry:
            return [*carry, *out[nk:]]
        carry = merged


def _scan(eqn, values, flags, width):
    p = eqn.params
    nc, nk = p["num_consts"], p["num_carry"]
    out_flags = _scan_flags(p, flags)
    carry_flags = out_flags[:nk]
    consts, init, xs = values[:nc], values[nc : nc + nk], values[nc + nk :]
    init = [
        _ensure(v, f, want, width)
        for v, f, want in zip(init, flags[nc : nc + nk], carry_flags, strict=True)
    ]
    in_flags = [*flags[:nc], *carry_flags, *flags[nc + nk :]]
    closed = p["jaxpr"]

    def body(carry, x):
        outs, flags_out = _evaluate(
            closed.jaxpr, closed.consts, [*consts, *carry, *x], in_flags, width
        )
        new_carry = [
            _ensure(v, f, want, width)
            for v, f, want in zip(outs[:nk], flags_out[:nk], carry_flags, strict=True)
        ]
        ys = [
            _ensure(v, f, want, width)
            for v, f, want in zip(outs[nk:], flags_out[nk:], out_flags[nk:], strict=True)
        ]
        return new_carry, ys

    carry, ys = lax.scan(
        body,
        init,
        list(xs),
        length=p["length"],
        reverse=p["reverse"],
        unroll=p["unroll"],
    )
    return [*carry, *ys]


def _cond(eqn, values, flags, width):
    if flags[0]:  # a batched branch index: both branches and a select, as vmap does
        return _fallback(eqn, values, flags, width)
    index, operands = values[0], values[1:]
    branches = eqn.params["branches"]

    def branch(closed):
        def run(*ops):
            outs, fl = _evaluate(closed.jaxpr, closed.consts, ops, flags[1:], width)
            return [_ensure(v, f, True, width) for v, f in zip(outs, fl, strict=True)]

        return run

    return list(lax.switch(index, [branch(b) for b in branches], *operands))


_CALL_JAXPR = {
    "jit": lambda p: p["jaxpr"],
    "pjit": lambda p: p["jaxpr"],
    "closed_call": lambda p: p["call_jaxpr"],
    "remat2": lambda p: p["jaxpr"],
    "checkpoint": lambda p: p["jaxpr"],
    "custom_jvp_call": lambda p: p["call_jaxpr"],
    "custom_vjp_call": lambda p: p["call_jaxpr"],
}
_CALLS = frozenset(_CALL_JAXPR)

_RULES: dict[str, Callable] = {
    **{name: _elementwise for name in _ELEMENTWISE},
    **{name: lambda eqn, values, flags, width: _bind(eqn, values) for name in _UNARY},
    **{name: _call(get) for name, get in _CALL_JAXPR.items()},
    "dot_general": _dot_general,
    "reduce_sum": _reduce_sum,
    "broadcast_in_dim": _broadcast_in_dim,
    "reshape": _reshape,
    "transpose": _transpose,
    "slice": _slice,
    "concatenate": _concatenate,
    "pad": _pad,
    "stack": _stack,
    "scan": _scan,
    "cond": _cond,
}


def _evaluate(
    jaxpr: core.Jaxpr,
    consts: Sequence[Any],
    args: Sequence[Any],
    flags: Sequence[bool],
    width: int,
) -> tuple[list[Any], list[bool]]:
    """Evaluate ``jaxpr`` with batched values holding the batch as their last axis."""
    env: dict[core.Var, tuple[Any, bool]] = {}
    for v, c in zip(jaxpr.constvars, consts, strict=True):
        env[v] = (c, False)
    for v, a, f in zip(jaxpr.invars, args, flags, strict=True):
        env[v] = (a, f)

    products: dict[core.Var, tuple] = {}  # the factors of each product, for reduce_sum

    def read(v):
        return (v.val, False) if isinstance(v, core.Literal) else env[v]

    for eqn in jaxpr.eqns:
        pairs = [read(v) for v in eqn.invars]
        values, inflags = [p[0] for p in pairs], [p[1] for p in pairs]
        name = eqn.primitive.name
        if name == "mul":
            products[eqn.outvars[0]] = tuple(read(v) for v in eqn.invars)
        if name == "reduce_sum" and any(inflags) and _contractible(eqn, products):
            factors = products[eqn.invars[0]]
            env[eqn.outvars[0]] = (_contract(factors, eqn.params["axes"][0], width), True)
            continue
        if not any(inflags):
            outs = _bind(eqn, values)
            outflags = [False] * len(outs)
        else:
            outs = _RULES.get(name, _fallback)(eqn, values, inflags, width)
            outflags = _eqn_flags(eqn, inflags)
        for v, out, f in zip(eqn.outvars, outs, outflags, strict=True):
            if not isinstance(v, core.DropVar):
                env[v] = (out, f)
    results = [read(v) for v in jaxpr.outvars]
    return [r[0] for r in results], [r[1] for r in results]


def vmap_innermost(fn: Callable, in_axes: int | Sequence[int | None] | None = 0) -> Callable:
    """``jax.vmap(fn, in_axes)``, evaluated with the batch as every batched value's last axis.

    Args:
        fn: a JAX function of arrays (pytrees allowed).
        in_axes: per positional argument, ``0`` (batched along its leading axis) or ``None``
            (shared); a single value applies to all.  Outputs are batched along axis 0.

    The same numbers as :func:`jax.vmap`; faster on CPU for loops over small matrices (a
    Kalman filter's), where each vector instruction then serves several members.  Use it
    under :func:`jax.jit`.
    """

    def batched(*args):
        axes = in_axes if isinstance(in_axes, Sequence) else (in_axes,) * len(args)
        if len(axes) != len(args):
            raise ValueError("give one in_axes entry per positional argument")
        leaves, flags, examples = [], [], []
        width = None
        for arg, axis in zip(args, axes, strict=True):
            if axis not in (0, None):
                raise ValueError("vmap_innermost batches along axis 0 (in_axes 0 or None)")
            for leaf in jax.tree_util.tree_leaves(arg):
                leaf = jnp.asarray(leaf)
                if axis == 0:
                    if width is not None and leaf.shape[0] != width:
                        raise ValueError("batched arguments differ in their leading size")
                    width = leaf.shape[0]
                    leaves.append(jnp.moveaxis(leaf, 0, -1))
                    examples.append(jax.ShapeDtypeStruct(leaf.shape[1:], leaf.dtype))
                else:
                    leaves.append(leaf)
                    examples.append(jax.ShapeDtypeStruct(leaf.shape, leaf.dtype))
                flags.append(axis == 0)
        if width is None:
            raise ValueError("vmap_innermost needs at least one batched argument")
        trees = [jax.tree_util.tree_structure(arg) for arg in args]

        def flat(*xs):
            it = iter(xs)
            rebuilt = [
                jax.tree_util.tree_unflatten(t, [next(it) for _ in range(t.num_leaves)])
                for t in trees
            ]
            return fn(*rebuilt)

        closed, shape = jax.make_jaxpr(flat, return_shape=True)(*examples)
        outs, out_flags = _evaluate(closed.jaxpr, closed.consts, leaves, flags, width)
        outs = [
            jnp.moveaxis(o, -1, 0) if f else jnp.broadcast_to(o, (width, *jnp.shape(o)))
            for o, f in zip(outs, out_flags, strict=True)
        ]
        return jax.tree_util.tree_unflatten(jax.tree_util.tree_structure(shape), outs)

    return batched
