"""Unit quaternions and frames.

Conventions (used everywhere in jaxins):

* Quaternion ``q = [a, b, c, d]``, scalar first, Hamilton product.
* ``q`` rotates body vectors into the navigation frame: ``v_n = R(q) v_b``.
* Navigation frame: x, y horizontal, z **up**; depth = -z.
* ``R(q)`` is the orthonormal matrix of ``../shared/PAPER-NOTES.md`` (the matrix printed in
  the paper's eq. 16 is symmetric and is not a rotation).
* Euler angles are the paper's proper z-x-z description of the *pile* frame:
  ``R_pile = Rz(phi) Rx(theta) Rz(psi)`` with precession ``phi``, inclination ``theta``
  and spin ``psi``, all in radians.  The pile frame has its z axis along the pile's long
  axis (tip to head); :func:`long_axis_matrix` maps pile axes onto the IMU's body axes.

All functions are pure JAX, broadcast over leading batch dimensions, and are safe under
``jit``, ``vmap`` and ``grad``.  Those with an ``xp`` keyword also run on NumPy
(``xp=np``): on the host, where JAX's eager operations would compile a program each.
"""

from __future__ import annotations

from typing import Any

import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Float

from jaxins.record import LONG_AXES

__all__ = [
    "LONG_AXES",
    "conjugate",
    "euler_from_quaternion",
    "from_dcm",
    "from_rotation_vector",
    "inclination",
    "long_axis_matrix",
    "multiply",
    "normalize",
    "omega_matrix",
    "quaternion_covariance",
    "quaternion_from_euler",
    "rotate",
    "rotate_inverse",
    "rotation_covariance",
    "tilt_azimuth",
    "to_dcm",
    "to_rotation_vector",
]


def multiply(
    p: Float[ArrayLike, "... 4"], q: Float[ArrayLike, "... 4"], *, xp: Any = jnp
) -> Float[Array, "... 4"]:
    """Hamilton product ``p ⊗ q``: ``R(p ⊗ q) = R(p) R(q)``."""
    p = xp.asarray(p)
    q = xp.asarray(q)
    a1, b1, c1, d1 = xp.moveaxis(p, -1, 0)
    a2, b2, c2, d2 = xp.moveaxis(q, -1, 0)
    return xp.stack(
        [
            a1 * a2 - b1 * b2 - c1 * c2 - d1 * d2,
            a1 * b2 + b1 * a2 + c1 * d2 - d1 * c2,
            a1 * c2 - b1 * d2 + c1 * a2 + d1 * b2,
            a1 * d2 + b1 * c2 - c1 * b2 + d1 * a2,
        ],
        axis=-1,
    )


def conjugate(q: Float[ArrayLike, "... 4"]) -> Float[Array, "... 4"]:
    """Conjugate ``[a, -b, -c, -d]``; the inverse of a unit quaternion."""
    q = jnp.asarray(q)
    return q * jnp.array([1.0, -1.0, -1.0, -1.0], dtype=q.dtype)


def normalize(q: Float[ArrayLike, "... 4"]) -> Float[Array, "... 4"]:
    """Scale ``q`` to unit norm."""
    q = jnp.asarray(q)
    return q / jnp.linalg.norm(q, axis=-1, keepdims=True)


def to_dcm(q: Float[ArrayLike, "... 4"], *, xp: Any = jnp) -> Float[Array, "... 3 3"]:
    """Body-to-navigation rotation matrix ``R(q)`` (PAPER-NOTES form, orthonormal for unit q)."""
    q = xp.asarray(q)
    a, b, c, d = xp.moveaxis(q, -1, 0)
    rows = [
        [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
        [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
        [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d],
    ]
    return xp.stack([xp.stack(r, axis=-1) for r in rows], axis=-2)


def from_dcm(dcm: Float[ArrayLike, "... 3 3"]) -> Float[Array, "... 4"]:
    """Unit quaternion (with ``a >= 0``) of a rotation matrix, by Shepperd's method.

    Each of the four candidate formulas is evaluated and the one with the largest pivot is
    kept, so the result is accurate for every rotation.
    """
    m = jnp.asarray(dcm)
    m00, m11, m22 = m[..., 0, 0], m[..., 1, 1], m[..., 2, 2]
    trace = m00 + m11 + m22
    candidates = jnp.stack(
        [
            jnp.stack(
                [
                    1 + trace,
                    m[..., 2, 1] - m[..., 1, 2],
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 1, 0] - m[..., 0, 1],
                ],
                axis=-1,
            ),
            jnp.stack(
                [
                    m[..., 2, 1] - m[..., 1, 2],
                    1 + m00 - m11 - m22,
                    m[..., 0, 1] + m[..., 1, 0],
                    m[..., 0, 2] + m[..., 2, 0],
                ],
                axis=-1,
            ),
            jnp.stack(
                [
                    m[..., 0, 2] - m[..., 2, 0],
                    m[..., 0, 1] + m[..., 1, 0],
                    1 - m00 + m11 - m22,
                    m[..., 1, 2] + m[..., 2, 1],
                ],
                axis=-1,
            ),
            jnp.stack(
                [
                    m[..., 1, 0] - m[..., 0, 1],
                    m[..., 0, 2] + m[..., 2, 0],
                    m[..., 1, 2] + m[..., 2, 1],
                    1 - m00 - m11 + m22,
                ],
                axis=-1,
            ),
        ],
        axis=-2,
    )  # (..., 4, 4): row k is 4 q_k q
    pivots = jnp.stack([trace, m00, m11, m22], axis=-1)
    k = jnp.argmax(pivots, axis=-1)
    best = jnp.take_along_axis(candidates, k[..., None, None], axis=-2)[..., 0, :]
    q = normalize(best)
    return jnp.where(q[..., :1] < 0, -q, q)


def rotate(q: Float[ArrayLike, "... 4"], v: Float[ArrayLike, "... 3"]) -> Float[Array, "... 3"]:
    """Body vector ``v_b`` to navigation frame: ``R(q) v_b``."""
    return jnp.einsum("...ij,...j->...i", to_dcm(q), jnp.asarray(v))


def rotate_inverse(
    q: Float[ArrayLike, "... 4"], v: Float[ArrayLike, "... 3"], *, xp: Any = jnp
) -> Float[Array, "... 3"]:
    """Navigation vector ``v_n`` to body frame: ``R(q)^T v_n``."""
    return xp.einsum("...ji,...j->...i", to_dcm(q, xp=xp), xp.asarray(v))


def _safe_norm(x: Array, axis: int = -1, *, xp: Any = jnp) -> tuple[Array, Array]:
    """Norm and a mask of where it is tiny, with finite gradients at zero (double-where)."""
    sq = xp.sum(x * x, axis=axis)
    tiny = sq < xp.finfo(x.dtype).eps ** 2
    return xp.sqrt(xp.where(tiny, 1.0, sq)), tiny


def from_rotation_vector(phi: Float[ArrayLike, "... 3"], *, xp: Any = jnp) -> Float[Array, "... 4"]:
    """Quaternion of the rotation by angle ``|phi|`` (rad) about ``phi / |phi|``."""
    phi = xp.asarray(phi)
    angle, tiny = _safe_norm(phi, xp=xp)
    half = 0.5 * angle
    # sin(x/2)/x, with its Taylor series where |phi| is tiny
    sq = xp.sum(phi * phi, axis=-1)
    k = xp.where(tiny, 0.5 - sq / 48.0, xp.sin(half) / angle)
    w = xp.where(tiny, 1.0 - sq / 8.0, xp.cos(half))
    return xp.concatenate([w[..., None], k[..., None] * phi], axis=-1)


def to_rotation_vector(q: Float[ArrayLike, "... 4"]) -> Float[Array, "... 3"]:
    """Rotation vector (rad) of a unit quaternion, angle in ``[0, pi]``."""
    q = jnp.asarray(q)
    q = jnp.where(q[..., :1] < 0, -q, q)
    s, tiny = _safe_norm(q[..., 1:])
    angle = 2.0 * jnp.arctan2(s, q[..., 0])
    k = jnp.where(tiny, 2.0 / q[..., 0], angle / s)
    return k[..., None] * q[..., 1:]


def omega_matrix(w: Float[ArrayLike, "... 3"]) -> Float[Array, "... 4 4"]:
    """``Ω(ω)`` with ``q̇ = ½ Ω(ω) q`` for body rate ``ω`` (rad/s); the paper's eq. 13."""
    w = jnp.asarray(w)
    p, q, r = jnp.moveaxis(w, -1, 0)
    z = jnp.zeros_like(p)
    rows = [[z, -p, -q, -r], [p, z, r, -q], [q, -r, z, p], [r, q, -p, z]]
    return jnp.stack([jnp.stack(row, axis=-1) for row in rows], axis=-2)


def long_axis_matrix(long_axis: str = "z") -> np.ndarray:
    """Fixed rotation ``M`` from pile axes to body axes: ``R_pile = R(q) M``.

    The pile's z axis points along its long axis, from the tip towards the head; ``long_axis``
    names the body axis that points that way (``"x"``, ``"y"``, ``"z"``, ``"-x"``, ``"-y"``,
    ``"-z"``).  The columns of ``M`` are the pile's x, y, z axes in body coordinates; the
    choice of the two transverse axes is a right-handed cyclic permutation.
    """
    if long_axis not in LONG_AXES:
        raise ValueError(f"long axis must be one of {', '.join(LONG_AXES)}, got {long_axis!r}")
    sign = -1.0 if long_axis.startswith("-") else 1.0
    k = "xyz".index(long_axis[-1])
    e = np.eye(3)
    # cyclic: long axis z -> (x, y, z); x -> (y, z, x); y -> (z, x, y)
    x_p, y_p, z_p = e[(k + 1) % 3], e[(k + 2) % 3], e[k]
    if sign < 0:  # rotate 180 degrees about the pile x axis
        y_p, z_p = -y_p, -z_p
    return np.stack([x_p, y_p, z_p], axis=1)


def _long_axis_nav(q: Array, long_axis: str) -> Array:
    return rotate(q, jnp.asarray(long_axis_matrix(long_axis)[:, 2], dtype=jnp.asarray(q).dtype))


def inclination(q: Float[ArrayLike, "... 4"], long_axis: str = "z") -> Float[Array, "*batch"]:
    """Angle (rad) between the pile's long axis and the vertical (the paper's θ)."""
    u = _long_axis_nav(jnp.asarray(q), long_axis)
    horizontal, tiny = _safe_norm(u[..., :2])
    return jnp.arctan2(jnp.where(tiny, 0.0, horizontal), u[..., 2])


def tilt_azimuth(q: Float[ArrayLike, "... 4"], long_axis: str = "z") -> Float[Array, "*batch"]:
    """Direction (rad, in ``[0, 2π)``) towards which the head leans.

    Measured in the horizontal plane from navigation +x towards +y, of the horizontal
    projection of the long axis.  Undefined (returned as 0) when the pile is exactly vertical.
    """
    u = _long_axis_nav(jnp.asarray(q), long_axis)
    _, vertical = _safe_norm(u[..., :2])
    # double where: arctan2(0, 0) has a NaN gradient, which would poison grad through callers
    x = jnp.where(vertical, 1.0, u[..., 0])
    y = jnp.where(vertical, 0.0, u[..., 1])
    return jnp.where(vertical, 0.0, jnp.mod(jnp.arctan2(y, x), 2 * jnp.pi))


def euler_from_quaternion(
    q: Float[ArrayLike, "... 4"], long_axis: str = "z"
) -> Float[Array, "... 3"]:
    """The paper's Euler angles ``[phi, theta, psi]`` (rad) of the pile frame, z-x-z.

    ``phi`` (precession) and ``psi`` (spin) lie in ``(-π, π]``, ``theta`` (inclination) in
    ``[0, π]``.  At ``theta = 0`` only ``phi + psi`` is defined; there ``psi = 0`` is returned.
    """
    q = jnp.asarray(q)
    m = to_dcm(q) @ jnp.asarray(long_axis_matrix(long_axis), dtype=q.dtype)
    s13, s23, s31, s32 = m[..., 0, 2], m[..., 1, 2], m[..., 2, 0], m[..., 2, 1]
    sin_theta, vertical = _safe_norm(jnp.stack([s13, s23], axis=-1))
    theta = jnp.arctan2(jnp.where(vertical, 0.0, sin_theta), m[..., 2, 2])
    # double where: feed arctan2 a harmless (0, 1) where the regular branch is unused, so
    # that its NaN gradient at (0, 0) does not leak through jnp.where into grad/jacobian
    phi_regular = jnp.arctan2(jnp.where(vertical, 0.0, s13), jnp.where(vertical, 1.0, -s23))
    psi_regular = jnp.arctan2(jnp.where(vertical, 0.0, s31), jnp.where(vertical, 1.0, s32))
    # gimbal lock at theta = 0: R = Rz(phi + psi); put everything in phi
    phi_locked = jnp.arctan2(m[..., 1, 0], m[..., 0, 0])
    phi = jnp.where(vertical, phi_locked, phi_regular)
    psi = jnp.where(vertical, 0.0, psi_regular)
    return jnp.stack([phi, theta, psi], axis=-1)


def quaternion_from_euler(
    euler: Float[ArrayLike, "... 3"], long_axis: str = "z"
) -> Float[Array, "... 4"]:
    """Body-to-navigation quaternion from the pile's ``[phi, theta, psi]`` (rad, z-x-z)."""
    euler = jnp.asarray(euler)
    phi, theta, psi = jnp.moveaxis(euler, -1, 0)
    zeros = jnp.zeros_like(phi)
    qz1 = jnp.stack([jnp.cos(phi / 2), zeros, zeros, jnp.sin(phi / 2)], axis=-1)
    qx = jnp.stack([jnp.cos(theta / 2), jnp.sin(theta / 2), zeros, zeros], axis=-1)
    qz2 = jnp.stack([jnp.cos(psi / 2), zeros, zeros, jnp.sin(psi / 2)], axis=-1)
    q_pile = multiply(multiply(qz1, qx), qz2)
    # R(q) = R_pile M^T
    q_mount = from_dcm(jnp.asarray(long_axis_matrix(long_axis).T, dtype=euler.dtype))
    q = multiply(q_pile, q_mount)
    return jnp.where(q[..., :1] < 0, -q, q)


def _error_basis(q: Array) -> Array:
    """``(…, 4, 3)`` columns ``[0, e_i] ⊗ q``: ``δq = ½ L δθ`` for a navigation-frame
    rotation error ``δθ`` (orthonormal, and orthogonal to ``q``, for a unit ``q``)."""
    a, b, c, d = (q[..., i] for i in range(4))
    rows = [[-b, -c, -d], [a, d, -c], [-d, a, b], [c, -b, a]]
    return jnp.stack([jnp.stack(row, axis=-1) for row in rows], axis=-2)


def rotation_covariance(
    q: Float[ArrayLike, "... 4"], P_q: Float[ArrayLike, "... 4 4"]
) -> Float[Array, "... 3 3"]:
    """Covariance (rad²) of the navigation-frame rotation error ``δθ`` of a unit quaternion
    whose covariance is ``P_q``: ``δq = ½ [0, δθ] ⊗ q``, so ``δθ = 2 Lᵀ δq``."""
    L = _error_basis(jnp.asarray(q))
    return 4.0 * jnp.swapaxes(L, -1, -2) @ jnp.asarray(P_q) @ L


def quaternion_covariance(
    q: Float[ArrayLike, "... 4"], rotation_P: Float[ArrayLike, "... 3 3"]
) -> Float[Array, "... 4 4"]:
    """The quaternion's covariance ``¼ L Σθ Lᵀ`` from that of its rotation error (the
    inverse of :func:`rotation_covariance` for a covariance in the tangent space at ``q``,
    as the attitude filter keeps it)."""
    L = _error_basis(jnp.asarray(q))
    return 0.25 * L @ jnp.asarray(rotation_P) @ jnp.swapaxes(L, -1, -2)
