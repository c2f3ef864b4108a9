"""The attitude block: quaternion plus gyro biases, aided by gravity (paper eqs. 9, 12, 19).

State ``x = [a, b, c, d, bias_gx, bias_gy, bias_gz]`` (eq. 9): the body-to-navigation unit
quaternion (scalar first) and the gyro biases in rad/s, body axes.  Optionally (10 states)
also ``[bias_ax, bias_ay, bias_az]``, the accelerometer biases in m/s², body axes: at rest a
horizontal accelerometer bias is indistinguishable from tilt, but the spin between the rest
before release and the rest after turns the bias against gravity, so a smoother carrying it
through the launch can tell them apart.  Input: the gyro reading, body rate in rad/s.
Process noise ``w = [n_gyro (3), n_gyro_bias (3), n_accel_bias (3)]``: the gyro's white rate
noise (spectral density in (rad/s)²/Hz, i.e. the square of the angle random walk in
rad/s/√Hz) and the bias random walks ((rad/s)²/s, (m/s²)²/s).

Optionally (13 states, with the accelerometer biases) also ``[v_x, v_y, v_z]``, the body's
velocity in the navigation frame, m/s, integrated from the specific force
(``v̇ = R(q) (f - bias_a) - g e_z``; the input is then ``[gyro, accel]``, and ``w`` gains
the velocity's white noise, (m/s²)²/Hz).  It carries the tilt through motion where gravity
cannot be read: a tilt error ``δθ`` turns ``g`` into a horizontal acceleration ``g δθ``, so
the velocity drifts by ``g δθ t``.  A body that stays within reach (a hand, a head, a
motion-capture volume, a ship's heave) has a velocity bounded about zero, and
:class:`VelocityBoundMeasurement` reads that bound; the tilt then follows the mean of the
specific force over many seconds, as a complementary filter's low pass does, but with the
gyro's and the accelerometer's errors weighed.

Measurement models: the accelerometer's reading of gravity (eq. 19 corrected, in this
project's sign convention), a magnetometer heading aid (the paper's further step) and the
velocity bound.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, ArrayLike, Bool, Float

from jaxins import quaternion as quat
from jaxins._linalg import matmul, matvec
from jaxins.ekf import EKFParams, MeasurementParams
from jaxins.noise_levels import NOISE_PROPERTIES

#: the declared noise levels of this block (:mod:`jaxins.noise_levels`), the builder's defaults
_LEVELS = NOISE_PROPERTIES.attitude

__all__ = [
    "ATTITUDE_STATE",
    "AttitudeDynamics",
    "AttitudeLayout",
    "AttitudeTheta",
    "GravityMeasurement",
    "GravityTheta",
    "HeadingMeasurement",
    "MagnetometerMeasurement",
    "MagnetometerTheta",
    "VelocityBoundMeasurement",
    "attitude_params",
    "level_heading",
    "level_quaternion",
]

STANDARD_GRAVITY = 9.80665


class AttitudeLayout(NamedTuple):
    """Where each part of the attitude block's state lies (slices of ``x``, and of each
    axis of ``P``): the quaternion, the gyro biases (rad/s), in the 10-state block the
    accelerometer biases (m/s²) and in the 13-state block the navigation-frame velocity
    (m/s).  Code outside this module indexes states by these names
    (``x[..., ATTITUDE_STATE.gyro_bias]``), never by number."""

    quaternion: slice = slice(0, 4)
    gyro_bias: slice = slice(4, 7)
    accel_bias: slice = slice(7, 10)
    velocity: slice = slice(10, 13)

    def has_accel_bias(self, x: Array) -> bool:
        """Whether the states ``x`` (``(..., d)``) hold the accelerometer biases (10 or 13)."""
        return x.shape[-1] >= self.accel_bias.stop

    def has_velocity(self, x: Array) -> bool:
        """Whether the states ``x`` (``(..., d)``) are the 13-state block's."""
        return x.shape[-1] >= self.velocity.stop


#: the attitude block's state layout
ATTITUDE_STATE = AttitudeLayout()


def _linear_in(matrix: Callable[[np.ndarray], list]) -> np.ndarray:
    """``C`` with ``matrix(q) = Σ_k C[..., k] q_k`` for a matrix linear in ``q``'s 4 entries."""
    return np.stack([np.array(matrix(e), dtype=float) for e in np.eye(4)], axis=-1)


#: ``Ξ(q)`` and ``M(p)`` below as contractions of constant tensors with the quaternion: with
#: the walkers as the innermost axis (``jaxins._lanes``) they are multiply-adds of whole
#: slabs, where a matrix built entry by entry is a loop that picks each entry's source (8 %
#: of the attitude block's batched log-probability)
_XI = _linear_in(
    lambda q: [[-q[1], -q[2], -q[3]], [q[0], -q[3], q[2]], [q[3], q[0], -q[1]], [-q[2], q[1], q[0]]]
)
_RIGHT = _linear_in(
    lambda p: [
        [p[0], -p[1], -p[2], -p[3]],
        [p[1], p[0], p[3], -p[2]],
        [p[2], -p[3], p[0], p[1]],
        [p[3], p[2], -p[1], p[0]],
    ]
)


def _xi(q: Array) -> Array:
    """``Ξ(q)`` with ``q̇ = ½ Ξ(q) ω`` (the 4x3 matrix of eq. 12):
    ``[[-b, -c, -d], [a, -d, c], [d, a, -b], [-c, b, a]]`` for ``q = [a, b, c, d]``."""
    return jnp.einsum("ijk,k->ij", jnp.asarray(_XI, q.dtype), q)


def _right_multiplication(p: Array) -> Array:
    """Matrix ``M(p)`` with ``q ⊗ p = M(p) q``:
    ``[[a, -b, -c, -d], [b, a, d, -c], [c, -d, a, b], [d, c, -b, a]]`` for ``p = [a, b, c, d]``."""
    return jnp.einsum("ijk,k->ij", jnp.asarray(_RIGHT, p.dtype), p)


class AttitudeTheta(NamedTuple):
    """Constants of :class:`AttitudeDynamics` (``EKFParams.dynamics``).

    Attributes:
        heading_sigma_max: cap on the 1σ of the heading (the rotation about the vertical),
            rad; ``inf`` leaves it free (see :meth:`AttitudeDynamics.bound_covariance`).
        gyro_scale_noise: a gyro error proportional to the rate (scale factor,
            misalignment), as white noise of density ``k |ω|`` per axis added to the gyro's
            own, √s: a scale error ``s`` correlated over ``τ`` is about ``k = s √τ``.  0 by
            default.
        g: gravity, m/s² (the 13-state block's velocity).
        accel_scale_noise: the 13-state block's velocity noise density per m/s² of
            specific force (the accelerometer's scale and misalignment errors), √s.
        gyro_clip_low, gyro_clip_high: per axis, the gyro readings (rad/s) at or beyond
            which an axis is clipped at its range (:func:`jaxins.clipping.clip_levels`;
            ``∓inf``: never).  A clipped reading says only that the rate was at least the
            range: the rotation about that axis is then unknown, and its noise density
            grows by ``ω_i² τ`` with ``τ`` = :data:`GYRO_CLIP_TIME`.
    """

    heading_sigma_max: Float[ArrayLike, ""] = math.inf
    gyro_scale_noise: Float[ArrayLike, ""] = 0.0
    g: Float[ArrayLike, ""] = STANDARD_GRAVITY
    accel_scale_noise: Float[ArrayLike, ""] = 0.0
    gyro_clip_low: Float[ArrayLike, " 3"] = -math.inf
    gyro_clip_high: Float[ArrayLike, " 3"] = math.inf


#: the time over which a clipped gyro axis's shortfall is taken as correlated, s: the
#: shortfall's σ is the reading itself (the true rate may be twice the range), and white noise
#: of density ``ω² τ`` turns into a rotation σ of ``ω √(τ T)`` over a clip of ``T`` s: 1.4 rad
#: for ten 100 Hz samples of a 250 °/s gyro, so the rotation about the axis after any clip of
#: more than a few samples is unknown
GYRO_CLIP_TIME = 1.0


@dataclass(frozen=True)
class AttitudeDynamics:
    """Quaternion kinematics with constant gyro biases (eq. 12).

    ``q̇ = ½ Ξ(q) (ω_gyro - bias_g)``, ``ḃias_g = 0`` plus noise.  Its Jacobian is eq. 15 with
    the sign of row 2, column 7 corrected (PAPER-NOTES item 2; ``tests/test_attitude.py``
    checks the corrected matrix against ``jax.jacfwd``).  In the 13-state block (module
    docstring) ``u = [ω_gyro, f]`` and ``v̇ = R(q) (f - bias_a) - g e_z``.
    """

    def f(self, x: Array, u: Array, s: Array, theta: AttitudeTheta | None) -> Array:
        q, bias = x[:4], x[4:7]
        qdot = 0.5 * jnp.sum(_xi(q) * (u[:3] - bias), axis=-1)
        if x.shape[0] < ATTITUDE_STATE.velocity.stop:
            return jnp.concatenate([qdot, jnp.zeros(x.shape[0] - 4, dtype=x.dtype)])
        g = STANDARD_GRAVITY if theta is None else theta.g
        a_n = quat.rotate(q, u[3:6] - x[ATTITUDE_STATE.accel_bias])
        vdot = a_n - jnp.stack([0.0, 0.0, g]).astype(x.dtype)
        return jnp.concatenate([qdot, jnp.zeros(6, dtype=x.dtype), vdot])

    @staticmethod
    def coupled_states(d: int) -> int:
        """Only the quaternion's derivative depends on the state (the biases are random
        walks), and in the 13-state block the velocity's, which comes last."""
        return d if d >= ATTITUDE_STATE.velocity.stop else 4

    @staticmethod
    def coupled_columns(d: int) -> int:
        """The quaternion's derivative depends on the quaternion and the gyro bias only (not
        on the 10-state block's accelerometer bias); the 13-state block's velocity also on
        the accelerometer bias."""
        return d if d >= ATTITUDE_STATE.velocity.stop else ATTITUDE_STATE.gyro_bias.stop

    def noise_input(self, x: Array, u: Array, s: Array, theta: AttitudeTheta | None) -> Array:
        n = x.shape[0]
        G = jnp.zeros((n, n - 1), dtype=x.dtype)
        G = G.at[:4, :3].set(-0.5 * _xi(x[:4]))
        return G.at[4:, 3:].set(jnp.eye(n - 4, dtype=x.dtype))

    def noise_covariance(
        self, x: Array, u: Array, s: Array, theta: AttitudeTheta | None, Q: Array
    ) -> Array:
        """``G Q Gᵀ`` by blocks, with ``G = [[-½Ξ(q), 0], [0, I]]``; the gyro's block grows by
        ``(k |ω|)² I`` with ``k`` = ``theta.gyro_scale_noise`` (and a clipped axis's by
        ``ω_i² τ``, :attr:`AttitudeTheta.gyro_clip_high`; and by the densities that follow
        ``ω`` (and ``f``) in ``u`` where there are three more columns: a point-sampled
        gyro's :func:`jaxins.sampling.step_noise`), and the 13-state block's velocity block
        by ``(k_a |f|)² I`` with ``k_a`` = ``theta.accel_scale_noise``."""
        half_xi = -0.5 * _xi(x[:4])
        Q_gyro, Q_rest = Q[:3, :3], Q[3:, 3:]
        step = 6 if x.shape[0] >= ATTITUDE_STATE.velocity.stop else 3
        if u.shape[0] == step + 3:  # a point-sampled gyro's step noise, last in u
            Q_gyro = Q_gyro + jnp.diag(u[step:])
        if theta is not None:
            w = u[:3]
            rate2 = jnp.sum(w * w)
            Q_gyro = Q_gyro + theta.gyro_scale_noise**2 * rate2 * jnp.eye(3, dtype=Q.dtype)
            clipped = (w >= theta.gyro_clip_high) | (w <= theta.gyro_clip_low)
            Q_gyro = Q_gyro + jnp.diag(jnp.where(clipped, w * w * GYRO_CLIP_TIME, 0.0))
            if x.shape[0] >= ATTITUDE_STATE.velocity.stop:
                # the velocity's white noise, last in w, grows with the specific force
                force2 = jnp.sum(u[3:6] * u[3:6])
                grow = theta.accel_scale_noise**2 * force2
                Q_rest = Q_rest.at[6:, 6:].add(grow * jnp.eye(3, dtype=Q.dtype))
        qq = matmul(matmul(half_xi, Q_gyro), half_xi.T)
        qb = matmul(half_xi, Q[:3, 3:])
        return jnp.block([[qq, qb], [qb.T, Q_rest]])

    def bound_covariance(self, x: Array, P: Array, theta: AttitudeTheta | None) -> Array:
        """Cap the heading's variance at ``theta.heading_sigma_max²`` (rad²).

        Without a heading aid nothing measures the rotation about the vertical, and its
        variance grows without bound (as t³ under the gyro-bias random walk: 33 rad² after
        10⁴ s at rest with ``reconstruct``'s priors).  Far beyond 1 rad² the linearisation
        means nothing: the heading estimate wanders by tens of degrees, the condition number
        of ``P`` grows as t³, and the direction in which the accelerometer cannot tell the
        tilt from its bias (static records) no longer stays unobserved, so the tilt σ
        collapses and the estimate leaves the truth (z = 5 after 10⁶ samples at rest).
        Where the heading variance ``v = hᵀ P h`` exceeds the cap ``c²``, a zero-innovation
        pseudo-measurement of the heading, with ``h = 2 ([0, e_z] ⊗ q)`` (the heading
        component of the rotation error ``δθ = 2 Lᵀ δq``) and noise ``r = v c² / (v - c²)``,
        brings it down to exactly ``c²``.  It is a Kalman update whose gain lies along ``P h``,
        for which the Joseph form is exactly the rank-one ``P - (P h)(P h)ᵀ / (v + r)``: ``P``
        stays symmetric (by construction) and positive semi-definite (the Schur complement
        of a positive ``v + r``) and keeps ``P q = 0``; no variance grows; the
        innovation being zero, the mean does not move.  The heading is a nuisance without a
        heading aid (the navigation x axis is defined by the initial heading): the update
        changes the heading's own σ, the vertical gyro bias's correlated with it, and the
        others only through their (small) correlation with the heading.  ``theta = None``,
        an infinite cap, or a variance at or below the cap leave ``P`` exactly as it is.
        """
        if theta is None:
            return P
        cap2 = jnp.asarray(theta.heading_sigma_max, dtype=P.dtype) ** 2
        finite = jnp.isfinite(cap2) & (cap2 > 0)
        cap2 = jnp.where(finite, cap2, 1.0)
        a, b, c, d = x[0], x[1], x[2], x[3]
        zeros = jnp.zeros(x.shape[0] - 4, dtype=P.dtype)
        h = jnp.concatenate([2.0 * jnp.stack([-d, -c, b, a]), zeros])
        Ph = matvec(P, h)
        v = jnp.sum(h * Ph)
        excess = jnp.where(finite, jnp.maximum(v - cap2, 0.0), 0.0)
        v = jnp.maximum(v, cap2)  # where the cap is not reached the update below is zero
        # gain K = α P h with α = 1 / (v + r) = (v - c²) / v²; the gain being along P h, the
        # Joseph form P - K hᵀP - P h Kᵀ + (v + r) K Kᵀ is the rank-one P + β (P h)(P h)ᵀ
        # with β = -2α + α² (v + r) = -α, exactly symmetric
        alpha = excess / (v * v)
        return P - alpha * (Ph[:, None] * Ph[None, :])

    def null_space(self, x: Array) -> Array:
        rest = jnp.zeros(x.shape[0] - 4, dtype=x.dtype)
        return jnp.concatenate([quat.normalize(x[:4]), rest])[:, None]

    def constrain(self, x_prior: Array, x_post: Array) -> tuple[Array, Array]:
        """Renormalise the quaternion and move its covariance to the new tangent space.

        The update is additive in the 4 quaternion components (the paper's form).  Its
        covariance stays in the tangent space at the *prior* quaternion ``q⁻`` (``P q⁻ = 0``
        is kept by both the prediction and the update).  Left as it is, the directions of
        that space no longer match the rotations about the *new* estimate, so a large
        uncertainty about one axis (heading, which gravity cannot see) leaks into the
        others and the next updates turn the heading.  Right-multiplying by
        ``δ = q⁻* ⊗ q̂⁺`` maps the tangent space at ``q⁻`` onto the one at ``q̂⁺`` and keeps
        each navigation-frame rotation error ``[0, δθ] ⊗ q`` the same, as the reset of a
        multiplicative EKF does.  A projection onto the tangent space at ``q̂⁺`` follows.
        """
        q_prior = quat.normalize(x_prior[:4])
        q_post = quat.normalize(x_post[:4])
        delta = quat.multiply(quat.conjugate(q_prior), q_post)
        # the projection onto the tangent space removes the round-off that would otherwise
        # build up along the norm direction (it matters in float32)
        tangent = jnp.eye(4, dtype=x_post.dtype) - jnp.outer(q_post, q_post)
        # acts on the quaternion only (the biases are left as they are)
        T = matmul(tangent, _right_multiplication(delta))
        return jnp.concatenate([q_post, x_post[4:]]), T


class GravityTheta(NamedTuple):
    """Constants of :class:`GravityMeasurement`.

    Attributes:
        g: gravity, m/s².
        max_deviation: use the reading only where ``| |f| - g | <= max_deviation`` (m/s²):
            the tilt from gravity is valid only while inertial forces are small (the paper
            saw the bias estimates go wrong during release and impact).
    """

    g: Float[ArrayLike, ""] = STANDARD_GRAVITY
    max_deviation: Float[ArrayLike, ""] = 0.5


@dataclass(frozen=True)
class GravityMeasurement:
    """The accelerometer's reading of gravity: ``h(q) = g R(q)ᵀ e_z`` (eq. 19, corrected).

    In this project's convention an IMU at rest reads ``+g`` on its up axis, so ``h`` is the
    negative of the corrected eq. 19:
    ``h = g [2(bd - ac), 2(cd + ab), a² - b² - c² + d²]`` (PAPER-NOTES item 1).  Its
    Jacobian is ``-1`` times eq. 20 with the printed rows replaced by those of the corrected
    eq. 19; ``jax.jacfwd`` provides it.
    """

    def h(self, x: Array, u: Array, theta: GravityTheta) -> Array:
        a, b, c, d = x[0], x[1], x[2], x[3]
        gravity = theta.g * jnp.stack(
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d]
        )
        # with accelerometer-bias states (10-state block) the reading includes the bias
        return gravity + x[ATTITUDE_STATE.accel_bias] if x.shape[0] >= 10 else gravity

    def valid(self, z: Array, u: Array, theta: GravityTheta) -> Bool[Array, ""]:
        return jnp.abs(jnp.linalg.norm(z) - theta.g) <= theta.max_deviation


class MagnetometerTheta(NamedTuple):
    """Constants of :class:`MagnetometerMeasurement`.

    Attributes:
        field_n: the local magnetic field in the navigation frame (any unit, the same as the
            magnetometer's), e.g. ``[B_h, 0, -B_z]`` with x along magnetic north.
        max_deviation: reject a reading whose norm differs from ``|field_n|`` by more than
            this (disturbed by steel nearby); ``inf`` disables the check.
    """

    field_n: Float[ArrayLike, " 3"]
    max_deviation: Float[ArrayLike, ""] = math.inf


@dataclass(frozen=True)
class MagnetometerMeasurement:
    """Magnetometer heading aid: ``h(q) = R(q)ᵀ m_n`` (body-axes reading of the field)."""

    def h(self, x: Array, u: Array, theta: MagnetometerTheta) -> Array:
        return quat.rotate_inverse(x[:4], jnp.asarray(theta.field_n, dtype=x.dtype))

    def valid(self, z: Array, u: Array, theta: MagnetometerTheta) -> Bool[Array, ""]:
        reference = jnp.linalg.norm(jnp.asarray(theta.field_n))
        return jnp.abs(jnp.linalg.norm(z) - reference) <= theta.max_deviation


def level_quaternion(accel: Float[ArrayLike, " 3"], *, heading: float = 0.0) -> Float[Array, " 4"]:
    """Quaternion of an IMU at rest from its mean specific force (body, m/s²).

    Roll and pitch come from gravity; the rotation about the vertical, which gravity cannot
    see, is set by ``heading`` (rad, a rotation about navigation z).  The result is the
    smallest rotation taking the measured up direction onto navigation +z, then the heading.
    """
    # one compiled program, not a dozen operations compiled one by one (0.3 s cold)
    return _level_quaternion(jnp.asarray(accel, dtype=float), jnp.asarray(heading, dtype=float))


def level_heading(accel: Float[ArrayLike, " 3"], long_axis: str = "z") -> float:
    """The ``heading`` (rad) to give :func:`level_quaternion` so that the pile's x axis
    (:func:`jaxins.quaternion.long_axis_matrix`: body x for long axis ±z, body y for ±x, body
    z for ±y), projected on the horizontal, points along navigation +x: the reference of the
    tilt azimuth and the horizontal position, the same for every long axis and every tilt.

    The smallest rotation alone (``heading=0``) turns the pile's x axis out of that plane by
    an amount that grows with the tilt at the start, and for long axes ±x and ±y it is
    another body axis altogether (a launch simulated with long axis y had its azimuth 90°
    off the pile frame's).  Where the pile's x axis is within 0.1° of vertical (a record
    that starts lying on its side) its direction gives no heading and 0 is returned."""
    q = np.asarray(level_quaternion(accel), dtype=float)
    x_pile = np.asarray(quat.rotate(q, quat.long_axis_matrix(long_axis)[:, 0]), dtype=float)
    if math.hypot(x_pile[0], x_pile[1]) < math.sin(math.radians(0.1)):
        return 0.0
    return -math.atan2(x_pile[1], x_pile[0])


@jax.jit
def _level_quaternion(accel: Array, heading: Array) -> Array:
    up_b = accel / jnp.linalg.norm(accel)
    ez = jnp.array([0.0, 0.0, 1.0], dtype=up_b.dtype)
    # the rotation taking body up_b onto nav ez is q = [1 + u·e, u × e], normalised;
    # upside down (u = -e) it is half a turn about body x
    w = 1.0 + up_b @ ez
    upside_down = w < 1e-12
    q_tilt = jnp.where(
        upside_down,
        jnp.array([0.0, 1.0, 0.0, 0.0]),
        jnp.concatenate([jnp.atleast_1d(w), jnp.cross(up_b, ez)]),
    )
    q_tilt = quat.normalize(q_tilt)
    zero = jnp.zeros((), heading.dtype)
    q_heading = jnp.stack([jnp.cos(heading / 2), zero, zero, jnp.sin(heading / 2)])
    return quat.multiply(q_heading, q_tilt)


@dataclass(frozen=True)
class HeadingMeasurement:
    """The magnetometer as a heading aid that leaves the tilt alone.

    The reading ``z`` (body axes) is turned to the navigation frame by the current attitude,
    and the innovation is the angle about the vertical from its horizontal part to the
    reference field's (``MagnetometerTheta.field_n``):
    ``ν = atan2((m × m_ref)_z, m_h · m_ref,h)``, rad.  That angle also depends on the tilt
    (a tilt error ε leaks about ``ε tan(dip)`` into it), so its Jacobian ``H = -∂ν/∂x`` is
    the full one and ``S = H P Hᵀ + R`` counts the tilt's uncertainty; but the gain is
    projected onto the heading (:meth:`project_gain`), so the update moves the rotation about
    the vertical only, never the tilt nor the biases: a field bent by steel nearby cannot
    tilt the attitude (through the gyro biases, in simulated motion, it did).  The Joseph
    form keeps ``P`` exact for that gain.  ``R`` is ``(1, 1)``, rad².  ``h`` (the field the
    attitude predicts) stands in for missing rows.
    """

    def h(self, x: Array, u: Array, theta: MagnetometerTheta) -> Array:
        return quat.rotate_inverse(x[:4], jnp.asarray(theta.field_n, dtype=x.dtype))

    def valid(self, z: Array, u: Array, theta: MagnetometerTheta) -> Bool[Array, ""]:
        return MagnetometerMeasurement().valid(z, u, theta)

    @staticmethod
    def _angle(x: Array, z: Array, theta: MagnetometerTheta) -> Array:
        m = quat.rotate(x[:4] / jnp.linalg.norm(x[:4]), z)
        ref = jnp.asarray(theta.field_n, dtype=x.dtype)
        return jnp.arctan2(m[0] * ref[1] - m[1] * ref[0], m[0] * ref[0] + m[1] * ref[1])[None]

    def innovation(
        self, z: Array, x: Array, u: Array, theta: MagnetometerTheta
    ) -> tuple[Array, Array]:
        return self._angle(x, z, theta), -jax.jacfwd(self._angle)(x, z, theta)

    def project_gain(self, x: Array, K: Array) -> Array:
        """``K`` with its quaternion rows keeping only the rotation about the vertical
        (``δq = ½ L δθ`` with ``L`` the columns ``[0, e_i] ⊗ q``, orthonormal for a unit
        ``q``, so ``δq ← L e_z e_zᵀ Lᵀ δq``) and its bias rows zero."""
        a, b, c, d = x[:4] / jnp.linalg.norm(x[:4])
        vertical = jnp.stack([-d, -c, b, a])
        K = K.at[:4].set(jnp.outer(vertical, vertical @ K[:4]))
        return K.at[4:].set(0.0)


@dataclass(frozen=True)
class VelocityBoundMeasurement:
    """The body stays within reach: its navigation-frame velocity is zero within the
    measurement's σ (13-state block; ``h(x) = v``, observed as 0).

    The body's velocity is correlated over the motion's time scale, so where it is read at
    every sample its σ is scaled by ``√(τ f_s)`` as gravity's in motion is
    (:class:`jaxins.tracking.TrackSettings`); with that the velocity, integrated from the
    specific force, is held to the bound over many seconds, which holds the tilt (module
    docstring).  True only of bounded motion: a walk, a vehicle or a fall has a velocity
    far from zero, and the bound would turn the tilt to explain it.
    """

    def h(self, x: Array, u: Array, theta: None) -> Array:
        return x[ATTITUDE_STATE.velocity]

    def valid(self, z: Array, u: Array, theta: None) -> Bool[Array, ""]:
        return jnp.asarray(True)


def attitude_params(
    *,
    q0: Float[ArrayLike, " 4"],
    gyro_bias0: Float[ArrayLike, " 3"] = (0.0, 0.0, 0.0),
    gyro_noise_density: float = _LEVELS.gyro_noise_density.default,
    gyro_bias_walk: float = _LEVELS.gyro_bias_walk.default,
    accel_sigma: float = _LEVELS.accel_sigma.default,
    tilt_sigma0: float = math.radians(3.0),
    heading_sigma0: float = 0.0,
    gyro_bias_sigma0: float = math.radians(0.5),
    accel_bias: bool = False,
    accel_bias0: Float[ArrayLike, " 3"] = (0.0, 0.0, 0.0),
    accel_bias_sigma0: float = 0.005 * STANDARD_GRAVITY,
    accel_bias_walk: float = _LEVELS.accel_bias_walk.default,
    g: float = STANDARD_GRAVITY,
    gravity_gate: float = 0.5,
    nis_gate: float = math.inf,
    magnetometer: MagnetometerTheta | None = None,
    magnetometer_sigma: float = 1.0,
    heading_only: bool = False,
    heading_nis_gate: float | None = None,
    heading_sigma_max: float | None = None,
    gyro_scale_noise: float = 0.0,
    velocity: bool = False,
    velocity_bound: float = math.inf,
    velocity_noise_density: float = 0.0,
    accel_scale_noise: float = 0.0,
    gyro_clip_low: Float[ArrayLike, " 3"] = -math.inf,
    gyro_clip_high: Float[ArrayLike, " 3"] = math.inf,
) -> EKFParams:
    """Parameters of the attitude block in SI units.

    Args:
        q0: initial attitude (e.g. from :func:`level_quaternion` over the rest before release).
        gyro_bias0: initial gyro-bias estimate, rad/s.
        gyro_noise_density: gyro white noise, rad/s/√Hz (angle random walk; 0.5 °/√h is
            ``radians(0.5) / 60``).
        gyro_bias_walk: gyro-bias random walk, rad/s/√s.
        accel_sigma: per-sample standard deviation of the accelerometer, m/s² (eq. 23); from
            an Allan white-noise coefficient ``N`` at sample rate ``fs``, ``σ = N √fs``.
        tilt_sigma0: prior 1σ of roll and pitch, rad.
        heading_sigma0: prior 1σ of the rotation about the vertical, rad.  Without a
            heading aid the navigation x axis is *defined* by the initial heading, so 0 (the
            default) is exact; give a large value with a magnetometer.
        gyro_bias_sigma0: prior 1σ of each gyro bias, rad/s.
        accel_bias: add the three accelerometer biases to the state (10 states).
        accel_bias0, accel_bias_sigma0, accel_bias_walk: their initial estimate and 1σ
            (m/s²) and random walk (m/s²/√s).
        g: gravity, m/s².
        gravity_gate: the gravity reading is used only where ``| |f| - g |`` is below this,
            m/s².
        nis_gate: innovation gate on the gravity (and magnetometer) updates.
        magnetometer: when given, a second measurement model (magnetometer) is added with
            these constants and per-axis noise ``magnetometer_sigma``.
        heading_only: the magnetometer model is :class:`HeadingMeasurement` (its σ
            ``magnetometer_sigma`` then in rad), not the full field.
        heading_nis_gate: the magnetometer update's own NIS gate (default ``nis_gate``).
        heading_sigma_max: cap on the heading's 1σ, rad, for records without a heading aid
            (:meth:`AttitudeDynamics.bound_covariance`); None or ``inf``: no cap.  Ignored
            with a magnetometer, which observes the heading.
        gyro_scale_noise: :attr:`AttitudeTheta.gyro_scale_noise`, √s.
        velocity: the 13-state block (module docstring; needs ``accel_bias``): the
            navigation-frame velocity, starting at 0 with the σ ``velocity_bound``, and the
            velocity bound (:class:`VelocityBoundMeasurement`) as the last measurement
            model, with σ ``velocity_bound`` (m/s) per reading.
        velocity_noise_density: the velocity's white noise, m/s²/√Hz (the accelerometer's).
        accel_scale_noise: :attr:`AttitudeTheta.accel_scale_noise`, √s.
        gyro_clip_low, gyro_clip_high: :attr:`AttitudeTheta.gyro_clip_high`, rad/s.
    """
    if velocity and not accel_bias:
        raise ValueError("the attitude block's velocity needs its accelerometer-bias states")
    q0 = quat.normalize(jnp.asarray(q0, dtype=float))
    # prior on the rotation error δθ (navigation frame) mapped to the quaternion:
    # δq = ½ [0, δθ] ⊗ q, so Cov(q) = ¼ Ξ̃ Σθ Ξ̃ᵀ with Ξ̃ the left-multiplication matrix
    sigma_theta = jnp.diag(jnp.array([tilt_sigma0, tilt_sigma0, heading_sigma0]) ** 2)
    a, b, c, d = q0
    left = jnp.array([[-b, -c, -d], [a, d, -c], [-d, a, b], [c, -b, a]])
    bias_sigmas = [gyro_bias_sigma0] * 3 + ([accel_bias_sigma0] * 3 if accel_bias else [])
    bias_sigmas += [velocity_bound] * 3 if velocity else []
    n = 4 + len(bias_sigmas)
    P0 = jnp.zeros((n, n))
    P0 = P0.at[:4, :4].set(0.25 * left @ sigma_theta @ left.T)
    P0 = P0.at[4:, 4:].set(jnp.diag(jnp.asarray(bias_sigmas) ** 2))
    walks = [gyro_noise_density] * 3 + [gyro_bias_walk] * 3
    walks += [accel_bias_walk] * 3 if accel_bias else []
    walks += [velocity_noise_density] * 3 if velocity else []
    Q = jnp.diag(jnp.asarray(walks) ** 2)
    measurements = [
        MeasurementParams(
            R=jnp.eye(3) * accel_sigma**2,
            nis_gate=nis_gate,
            theta=GravityTheta(g=g, max_deviation=gravity_gate),
        )
    ]
    if magnetometer is not None:
        m = 1 if heading_only else 3
        gate = nis_gate if heading_nis_gate is None else heading_nis_gate
        measurements.append(
            MeasurementParams(
                R=jnp.eye(m) * magnetometer_sigma**2, nis_gate=gate, theta=magnetometer
            )
        )
    if velocity:
        measurements.append(MeasurementParams(R=jnp.eye(3) * velocity_bound**2))
    parts = [q0, jnp.asarray(gyro_bias0, dtype=float)]
    parts += [jnp.asarray(accel_bias0, dtype=float)] if accel_bias else []
    parts += [jnp.zeros(3)] if velocity else []
    x0 = jnp.concatenate(parts)
    cap = math.inf if heading_sigma_max is None or magnetometer is not None else heading_sigma_max
    dynamics = AttitudeTheta(
        heading_sigma_max=jnp.asarray(cap, dtype=x0.dtype),
        gyro_scale_noise=jnp.asarray(gyro_scale_noise, dtype=x0.dtype),
        g=jnp.asarray(g, dtype=x0.dtype),
        accel_scale_noise=jnp.asarray(accel_scale_noise, dtype=x0.dtype),
        gyro_clip_low=jnp.broadcast_to(jnp.asarray(gyro_clip_low, dtype=x0.dtype), (3,)),
        gyro_clip_high=jnp.broadcast_to(jnp.asarray(gyro_clip_high, dtype=x0.dtype), (3,)),
    )
    return EKFParams(x0=x0, P0=P0, Q=Q, dynamics=dynamics, measurements=tuple(measurements))
