"""The translation block: position, body velocity and accelerometer biases (eqs. 10, 16, 21).

State ``x = [x, y, z, u, v, w, bias_ax, bias_ay, bias_az]`` (eq. 10; the paper labels the last
three gyro biases by mistake, PAPER-NOTES item 3): position in the navigation frame (m, z
up), velocity in body axes (m/s), accelerometer biases in body axes (m/s²).  With a depth
gauge whose lag is not known, two more: the gauge's lag behind the IMU (s, constant) and the
gauge's transient (m), its departure from the steady lag while the pile's vertical
acceleration changes, which the depth update reads (:class:`DepthMeasurement`).

Inputs per interval (:class:`TranslationInput`): the accelerometer reading, the bias-corrected
body rate and the attitude at both ends of the interval, all from the attitude block (open
loop, as in the paper: nothing feeds back).  Process noise ``w`` has one component per state
(``G = I``): position noise (m²/s), the accelerometer's white noise (velocity random walk,
(m/s²)²/Hz) and the accelerometer-bias random walk ((m/s²)²/s); the velocity's part may grow
with the specific force (:attr:`TranslationTheta.accel_scale_noise`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax.numpy as jnp
from jaxtyping import Array, ArrayLike, Bool, Float

from jaxins import quaternion as quat
from jaxins.ekf import EKFParams, MeasurementParams
from jaxins.noise_levels import NOISE_PROPERTIES

#: the declared noise levels of this block (:mod:`jaxins.noise_levels`), the builder's defaults
_LEVELS = NOISE_PROPERTIES.translation

__all__ = [
    "TRANSLATION_STATE",
    "DepthMeasurement",
    "TranslationDynamics",
    "TranslationInput",
    "TranslationLayout",
    "TranslationTheta",
    "ZeroVelocityMeasurement",
    "translation_params",
    "with_gauge_lag",
]

STANDARD_GRAVITY = 9.80665

#: the gauge's transient relaxes at least this slowly, s: it keeps RK4 stable at every IMU
#: rate above 10 Hz, and below it the transient is second order in the lag (< 3 cm)
GAUGE_LAG_FLOOR_S = 0.05


class TranslationLayout(NamedTuple):
    """Where each part of the translation block's state lies: position (navigation frame,
    m, z up), velocity (body axes, m/s) and residual accelerometer biases (body axes, m/s²);
    ``depth`` is the index of the vertical position (depth = ``-x[depth]``)."""

    position: slice = slice(0, 3)
    velocity: slice = slice(3, 6)
    accel_bias: slice = slice(6, 9)
    depth: int = 2
    #: the depth gauge's lag behind the IMU, s, and its transient, m (the 11-state block)
    gauge_lag: int = 9
    gauge_transient: int = 10

    def has_gauge_lag(self, x: Array) -> bool:
        """Whether the state ``x`` (or a batch of them) carries the gauge's lag."""
        return x.shape[-1] > self.gauge_lag


#: the translation block's state layout
TRANSLATION_STATE = TranslationLayout()


class TranslationInput(NamedTuple):
    """Per-interval inputs of the translation block (leading axis: samples).

    Attributes:
        accel: accelerometer reading, specific force in body axes, m/s².
        omega: body rate with the estimated gyro bias removed, rad/s.
        q_start: attitude at the start of the interval (body to navigation).
        q_end: attitude at the end of the interval.
    """

    accel: Float[Array, "n 3"]
    omega: Float[Array, "n 3"]
    q_start: Float[Array, "n 4"]
    q_end: Float[Array, "n 4"]


class TranslationTheta(NamedTuple):
    """The translation block's model constants (a pytree).

    Attributes:
        g: gravity, m/s².
        accel_scale_noise: an error of the body-frame specific force proportional to it,
            as white noise of density ``k |f|`` on the velocity (√s): the accelerometer's
            scale factor and misalignment (0.1–1 % for a MEMS part) and, above all in
            motion, the attitude's tilt error, which turns ``f`` by ``δθ`` and which this
            open-loop block takes as known (a tilt error ``δθ`` held for ``τ`` seconds reads
            as ``k = δθ √τ``).  0: none, as in the paper.
        accel_scale_rest: the size of the specific force at which that error vanishes,
            m/s²: the density is ``k | |f| - accel_scale_rest |``.  0 for a tilt error, which
            turns the whole specific force; ``g`` for a scale error alone, whose part at rest
            (``δ g``, constant) the bias states absorb, so that only the specific force's
            departure from its size at rest carries it.
    """

    g: Float[ArrayLike, ""]
    accel_scale_noise: Float[ArrayLike, ""] = 0.0
    accel_scale_rest: Float[ArrayLike, ""] = 0.0


@dataclass(frozen=True)
class TranslationDynamics:
    """Strapdown translation kinematics in body-axes velocity (eq. 16, corrected).

    ``ṗ = R(q) v_b``; ``v̇_b = f_b - bias_a + R(q)ᵀ g_n - ω × v_b``; ``ḃias_a = 0``; with
    ``g_n = [0, 0, -g]`` and ``q`` interpolated (normalised linear) across the interval.

    Args:
        paper_form: reproduce the paper's printed eq. 16 instead: no rotating-frame term
            ``-ω × v_b``, and gravity projected with the third *column* of ``R`` rather than
            its third row (PAPER-NOTES item 3).  Only for reproducing the paper.
    """

    paper_form: bool = False

    def f(self, x: Array, u: TranslationInput, s: Array, theta: TranslationTheta) -> Array:
        g = theta.g
        q = quat.normalize((1.0 - s) * u.q_start + s * u.q_end)
        R = quat.to_dcm(q)
        v = x[3:6]
        position_dot = R @ v
        if self.paper_form:
            # eq. 16 as printed, in this project's sensor sign (at rest f_b = +g R^T e_z)
            velocity_dot = u.accel - x[6:9] - g * R[:, 2]
        else:
            velocity_dot = u.accel - x[6:9] - g * R[2, :] - jnp.cross(u.omega, v)
        rest = jnp.zeros(x.shape[0] - 6, dtype=x.dtype)
        if x.shape[0] > TRANSLATION_STATE.gauge_transient:
            # a first-order lag τ reads r = d - τ ḋ + ε with ε̇ = -ε/τ - τ z̈ (exactly:
            # e = r - d obeys ė = ż - e/τ and ε = e - τ ż), z̈ the vertical acceleration
            lag = x[TRANSLATION_STATE.gauge_lag]
            eps = x[TRANSLATION_STATE.gauge_transient]
            z_acc = R[2, :] @ (u.accel - x[6:9]) - g
            relax = jnp.sqrt(lag * lag + GAUGE_LAG_FLOOR_S**2)
            rest = rest.at[-1].set(-eps / relax - lag * z_acc)
        return jnp.concatenate([position_dot, velocity_dot, rest])

    @staticmethod
    def coupled_states(d: int) -> int:
        """The rows of ``F`` that are not zero: position and velocity, and the gauge's
        transient where it is a state (the biases are random walks, the lag a constant)."""
        return d if d > TRANSLATION_STATE.gauge_transient else 6

    def noise_input(
        self, x: Array, u: TranslationInput, s: Array, theta: TranslationTheta
    ) -> Array:
        return jnp.eye(x.shape[0], dtype=x.dtype)

    def noise_covariance(
        self, x: Array, u: TranslationInput, s: Array, theta: TranslationTheta, Q: Array
    ) -> Array:
        """``Q`` (``G = I``), the velocity's block grown by ``(k (|f| - f_0))² I`` with
        ``k`` = ``theta.accel_scale_noise`` and ``f_0`` = ``theta.accel_scale_rest``."""
        # |f| kept off 0, where the square root's gradient is infinite
        force = jnp.sqrt(jnp.maximum(jnp.sum(u.accel * u.accel), jnp.finfo(Q.dtype).tiny))
        excess = force - theta.accel_scale_rest
        grow = jnp.zeros(x.shape[0], dtype=Q.dtype)
        grow = grow.at[3:6].set((theta.accel_scale_noise * excess) ** 2)
        return Q + jnp.diag(grow)

    def null_space(self, x: Array) -> Array:
        return jnp.zeros((x.shape[0], 0), dtype=x.dtype)

    def constrain(self, x_prior: Array, x_post: Array) -> tuple[Array, Array]:
        return x_post, jnp.zeros((0, 0), dtype=x_post.dtype)  # unconstrained


@dataclass(frozen=True)
class DepthMeasurement:
    """Depth from the pressure gauge: ``h(x) = -z`` (eq. 21), m, positive down.

    A gauge may read at its stamp, or average over its interval as the IMU does (its depth
    then stands for the interval's middle), or lag behind an oil-filled port or its own
    filter.  In the 11-state block the lag ``δ`` (s) is a state, one constant for the
    record, and the gauge reads the depth ``δ`` earlier, ``h(x) = -z + v_z δ + ε``, with
    ``v_z`` the navigation-frame vertical velocity (30 m/s in a fall: a lag of 0.2 s is 6 m)
    and ``ε`` the transient state, a first-order lag's memory of a change of the vertical
    acceleration (its catching up over a few ``δ`` after the stop: 12 m for a lag of 1 s
    behind a deceleration of 12 m/s², which the first-order term alone left in the final
    depth).  ``theta``: the σ of the instant each sample stands for beyond that, s (0, or
    None: none); the sample's noise grows by ``(v_z σ_t)²``.
    """

    @staticmethod
    def _vertical_velocity(x: Array, u: TranslationInput) -> Array:
        """``v_z``, m/s: the body velocity turned to the navigation frame at the sample."""
        return quat.rotate(u.q_end, x[3:6])[2]

    def h(self, x: Array, u: TranslationInput, theta: Array | None) -> Array:
        if not TRANSLATION_STATE.has_gauge_lag(x):
            return -x[2:3]
        lag, eps = x[TRANSLATION_STATE.gauge_lag], x[TRANSLATION_STATE.gauge_transient]
        return -x[2:3] + self._vertical_velocity(x, u) * lag + eps

    def valid(self, z: Array, u: TranslationInput, theta: Array | None) -> Bool[Array, ""]:
        return jnp.asarray(True)

    def noise(self, x: Array, u: TranslationInput, theta: Array | None) -> Array:
        if theta is None:
            return jnp.zeros((1, 1), dtype=x.dtype)
        return ((theta * self._vertical_velocity(x, u)) ** 2)[None, None]


@dataclass(frozen=True)
class ZeroVelocityMeasurement:
    """Zero-velocity update (ZUPT): ``h(x) = v_b``, observed as ``[0, 0, 0]`` while at rest.

    Give the observation ``0`` at the samples known to be at rest (hanging before release,
    resting after penetration, a foot in stance) and NaN elsewhere.
    """

    def h(self, x: Array, u: TranslationInput, theta: None) -> Array:
        return x[3:6]

    def valid(self, z: Array, u: TranslationInput, theta: None) -> Bool[Array, ""]:
        return jnp.asarray(True)


def translation_params(
    *,
    position0: Float[ArrayLike, " 3"] = (0.0, 0.0, 0.0),
    velocity0: Float[ArrayLike, " 3"] = (0.0, 0.0, 0.0),
    accel_bias0: Float[ArrayLike, " 3"] = (0.0, 0.0, 0.0),
    position_sigma0: float = 0.01,
    velocity_sigma0: float = 0.01,
    accel_bias_sigma0: float = 0.005 * STANDARD_GRAVITY,
    position_noise: float = _LEVELS.position_noise.default,
    accel_noise_density: float = _LEVELS.accel_noise_density.default,
    accel_bias_walk: float = _LEVELS.accel_bias_walk.default,
    depth_sigma: float = _LEVELS.depth_sigma.default,
    zupt_sigma: float = _LEVELS.zupt_sigma.default,
    g: float = STANDARD_GRAVITY,
    accel_scale_noise: float = 0.0,
    accel_scale_rest: float = 0.0,
    nis_gate: float = math.inf,
    depth_gate: float | None = None,
    depth_timing: float = 0.0,
    gauge_lag_sigma0: float = 0.0,
    zupt: bool = False,
    depth: bool = True,
) -> EKFParams:
    """Parameters of the translation block in SI units.

    Args:
        position0, velocity0, accel_bias0: initial estimates (m, m/s body, m/s² body).
        position_sigma0, velocity_sigma0, accel_bias_sigma0: their prior 1σ.
        position_noise: position process noise, m/√s (unmodelled motion; small).
        accel_noise_density: accelerometer white noise (velocity random walk), m/s²/√Hz;
            the paper's Table 1 quotes 0.0006 g, read as an Allan coefficient at τ = 1 s.
        accel_bias_walk: accelerometer-bias random walk, m/s²/√s.
        depth_sigma: pressure-gauge depth noise, m (eq. 24; the paper's 1.6 m).
        zupt_sigma: zero-velocity pseudo-measurement noise, m/s.
        g: gravity, m/s².
        accel_scale_noise: :attr:`TranslationTheta.accel_scale_noise`, √s.
        accel_scale_rest: :attr:`TranslationTheta.accel_scale_rest`, m/s².
        nis_gate: innovation gate on every update.
        depth_gate: innovation gate on the depth updates alone (None: ``nis_gate``): a
            gauge sample whose normalised innovation squared exceeds it is not used.
        depth_timing: σ of the instant a gauge sample stands for, s
            (:class:`DepthMeasurement`).
        gauge_lag_sigma0: prior 1σ of the gauge's lag behind the IMU, s (its prior mean 0);
            above 0 the lag and its transient are a tenth and an eleventh state
            (:class:`DepthMeasurement`), 0 leaves them out.
        zupt, depth: which measurement models the parameters are for, in the order depth
            then ZUPT (see :func:`jaxins.cascade.translation_models`).
    """
    x0 = jnp.concatenate([jnp.asarray(v, dtype=float) for v in (position0, velocity0, accel_bias0)])
    P0 = jnp.diag(
        jnp.array([position_sigma0] * 3 + [velocity_sigma0] * 3 + [accel_bias_sigma0] * 3) ** 2
    )
    Q = jnp.diag(
        jnp.array([position_noise] * 3 + [accel_noise_density] * 3 + [accel_bias_walk] * 3) ** 2
    )
    measurements = []
    if depth:
        gate = nis_gate if depth_gate is None else depth_gate
        measurements.append(
            MeasurementParams(
                R=jnp.eye(1) * depth_sigma**2,
                nis_gate=gate,
                theta=jnp.asarray(depth_timing, dtype=x0.dtype),
            )
        )
    if zupt:
        measurements.append(MeasurementParams(R=jnp.eye(3) * zupt_sigma**2, nis_gate=nis_gate))
    theta = TranslationTheta(
        g=jnp.asarray(g, dtype=x0.dtype),
        accel_scale_noise=jnp.asarray(accel_scale_noise, dtype=x0.dtype),
        accel_scale_rest=jnp.asarray(accel_scale_rest, dtype=x0.dtype),
    )
    params = EKFParams(x0=x0, P0=P0, Q=Q, dynamics=theta, measurements=tuple(measurements))
    return with_gauge_lag(params, gauge_lag_sigma0) if gauge_lag_sigma0 > 0 else params


#: the gauge transient's prior 1σ, m, and its process noise, m/√s: small, the gauge's own
#: unmodelled dynamics; without it the transient's variance decays to 0 at a rest (its
#: relaxation is exact), and the smoother's predicted covariance became singular
GAUGE_TRANSIENT_SIGMA0 = 0.1
GAUGE_TRANSIENT_NOISE = 0.05


def with_gauge_lag(params: EKFParams, sigma0: Float[ArrayLike, ""]) -> EKFParams:
    """The 9-state block's ``params`` with the gauge's lag (prior mean 0 and 1σ ``sigma0``,
    s, constant) and its transient (prior 0 ± :data:`GAUGE_TRANSIENT_SIGMA0` m, driven by
    the vertical acceleration, :data:`GAUGE_TRANSIENT_NOISE`) as a tenth and an eleventh
    state.  ``sigma0`` may be traced."""
    x0, P0, Q = params.x0, params.P0, params.Q
    n = x0.shape[0]
    P = jnp.zeros((n + 2, n + 2), dtype=P0.dtype).at[:n, :n].set(P0)
    P = P.at[n, n].set(jnp.asarray(sigma0, dtype=P0.dtype) ** 2)
    P = P.at[n + 1, n + 1].set(GAUGE_TRANSIENT_SIGMA0**2)
    Q1 = jnp.zeros((n + 2, n + 2), dtype=Q.dtype).at[:n, :n].set(Q)
    Q1 = Q1.at[n + 1, n + 1].set(GAUGE_TRANSIENT_NOISE**2)
    x = jnp.concatenate([x0, jnp.zeros(2, dtype=x0.dtype)])
    return params._replace(x0=x, P0=P, Q=Q1)
