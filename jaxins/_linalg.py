"""Small dense linear algebra written out element by element.

Inside the filter's scan the matrices are tiny (at most a few rows), and LAPACK calls or
``dot`` operations each cost a separate kernel launch per step on CPU.  Written as scalar
arithmetic over a static size, XLA fuses them into a handful of kernels.  Above
``limit`` rows (default :data:`UNROLL_LIMIT`) the ``jax.numpy`` routines are used instead.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
from jaxtyping import Array, Float

#: the filter's innovation covariances (at most a few rows)
UNROLL_LIMIT = 6
#: the smoother's state covariances: its Cholesky solve of the prior covariance, 7 to 16
#: rows, written out runs the attitude block's smoother 2.5x and the translation block's 3x
#: faster than LAPACK's calls per step (bundled launch, one thread); float64 only, see
#: :func:`state_unroll_limit`
STATE_UNROLL_LIMIT = 16


def state_unroll_limit(dtype) -> int:
    """The ``limit`` for a state covariance of ``dtype``: :data:`STATE_UNROLL_LIMIT` in
    float64, :data:`UNROLL_LIMIT` otherwise.  In float32, with a filter loop compiled as one
    kernel and 512-bit vectors (:mod:`jaxins._xla`), LLVM's vectoriser took over 24 GB to
    compile the written-out 10-row solve of the reconstruction (16 lanes a vector; 0.6 GB
    with LAPACK's calls, 0.5 GB in float64)."""
    return STATE_UNROLL_LIMIT if jnp.dtype(dtype) == jnp.float64 else UNROLL_LIMIT


def matmul(A: Float[Array, "... i j"], B: Float[Array, "... j k"]) -> Float[Array, "... i k"]:
    """``A @ B`` as a broadcast multiply-and-sum (fused by XLA)."""
    return jnp.sum(A[..., :, :, None] * B[..., None, :, :], axis=-2)


def matvec(A: Float[Array, "... i j"], v: Float[Array, "... j"]) -> Float[Array, "... i"]:
    """``A @ v`` as a broadcast multiply-and-sum (fused by XLA)."""
    return jnp.sum(A * v[..., None, :], axis=-1)


def cholesky(S: Float[Array, "m m"], *, limit: int = UNROLL_LIMIT) -> Float[Array, "m m"]:
    """Lower Cholesky factor ``L`` of a symmetric positive definite ``S = L Lᵀ``.

    Not positive definite gives NaN, as ``jnp.linalg.cholesky`` does.
    """
    m = S.shape[-1]
    if m > limit:
        return jnp.linalg.cholesky(S)
    L = [[None] * m for _ in range(m)]
    for j in range(m):
        diag = S[j, j] - sum((L[j][k] * L[j][k] for k in range(j)), start=jnp.zeros_like(S[0, 0]))
        L[j][j] = jnp.sqrt(diag)
        for i in range(j + 1, m):
            off = S[i, j] - sum(
                (L[i][k] * L[j][k] for k in range(j)), start=jnp.zeros_like(S[0, 0])
            )
            L[i][j] = off / L[j][j]
    zero = jnp.zeros_like(S[0, 0])
    return jnp.stack([jnp.stack([L[i][j] if j <= i else zero for j in range(m)]) for i in range(m)])


def solve_lower(
    L: Float[Array, "m m"], B: Float[Array, "m ..."], *, limit: int = UNROLL_LIMIT
) -> Float[Array, "m ..."]:
    """``L⁻¹ B`` for lower-triangular ``L``, by forward substitution."""
    m = L.shape[-1]
    if m > limit:
        return jax.scipy.linalg.solve_triangular(L, B, lower=True)
    rows = []
    for i in range(m):
        acc = B[i]
        for k in range(i):
            acc = acc - L[i, k] * rows[k]
        rows.append(acc * (1.0 / L[i, i]))  # one division per row, not per column of B
    return jnp.stack(rows)


def solve_upper(
    U: Float[Array, "m m"], B: Float[Array, "m ..."], *, limit: int = UNROLL_LIMIT
) -> Float[Array, "m ..."]:
    """``U⁻¹ B`` for upper-triangular ``U``, by back substitution."""
    m = U.shape[-1]
    if m > limit:
        return jax.scipy.linalg.solve_triangular(U, B, lower=False)
    rows: list = [None] * m
    for i in reversed(range(m)):
        acc = B[i]
        for k in range(i + 1, m):
            acc = acc - U[i, k] * rows[k]
        rows[i] = acc * (1.0 / U[i, i])
    return jnp.stack(rows)


def cho_solve(
    L: Float[Array, "m m"], B: Float[Array, "m ..."], *, limit: int = UNROLL_LIMIT
) -> Float[Array, "m ..."]:
    """``S⁻¹ B`` with ``S = L Lᵀ``: two triangular solves, no inverse."""
    return solve_upper(L.T, solve_lower(L, B, limit=limit), limit=limit)
