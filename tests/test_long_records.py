"""Long records: the attitude block's tilt stays within 3σ over 1e5 to 1e6 samples.

Without a heading aid the heading's variance grows without bound (as t³ under the gyro-bias
random walk: 33 rad² after 1e6 samples at rest), the filter's heading estimate then wanders
by tens of degrees, and each turn of it turns the direction in which the accelerometer cannot
tell tilt from its bias: the filter gains spurious information on that split and the tilt σ
collapses (0.200° true, 0.314° visible to gravity: 0.566 ± 0.073° after 1e6 samples, z = 5).
The heading cap of :meth:`jaxins.attitude.AttitudeDynamics.bound_covariance` keeps the
heading's σ at ``heading_sigma_max`` (0.1 rad here, ``reconstruct``'s default) and with it
the tilt block's conditioning.

At rest the accelerometer bias and the tilt cannot be separated, so the σ must cover the
*true* tilt with the uncertainty of the bias prior (5 mg: 0.286°): the tests check the z-score
against the truth and against the gravity-visible tilt, and that σ does not collapse below
that level.  The 1e7-sample runs are in ``experiments/long_records.py`` (35 s each); here the
conditioning test covers the same 1e5 s span with 1e6 samples at 10 Hz.
"""

from __future__ import annotations

import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _scripts import load_experiment

import jaxins  # noqa: F401
from jaxins import attitude as att
from jaxins import cascade, ekf, records
from jaxins import quaternion as quat
from jaxins import reconstruct as rc
from jaxins.record import ImuRecord

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
G = 9.80665
CAP = 0.1  # rad, heading_sigma_max
TILT_DEG, VISIBLE_DEG = 0.2, 0.314
#: the σ of the tilt when only the 5 mg bias prior separates bias from tilt, degrees
SPLIT_SIGMA_DEG = math.degrees(math.atan(0.005))
#: bound on the condition number of the 9x9 covariance of (rotation error, gyro biases,
#: accelerometer biases), rad and SI units (measured: 6.7e6 with the cap, 2.2e10 without)
COND_MAX = 1e8


def _static(n: int, seed: int, rate: float = 100.0) -> ImuRecord:
    """At rest, body z 0.200° off the vertical towards azimuth 45°, an accelerometer bias
    that makes the gravity-visible tilt 0.314° (plus 2 mg along the axis), gyro bias
    (0.25, -0.35, 0.15) °/s, ARW 0.5 °/√h, accelerometer white noise 0.0006 g/√Hz
    (:func:`experiments.long_records.static_record`)."""
    return load_experiment("long_records").static_record(n, seed, rate)[0]


def _capped(params: ekf.EKFParams, cap: float | None = CAP) -> ekf.EKFParams:
    value = math.inf if cap is None else cap
    return params._replace(dynamics=att.AttitudeTheta(jnp.asarray(value, params.x0.dtype)))


@jax.jit
def _forward_final(params, t, gyro, gravity):
    dynamics, measurements = cascade.attitude_models()
    r = ekf.filter(dynamics, measurements, params, t, gyro, (gravity,), store="final")
    return r.x_final, r.P_final


def _forward(record: ImuRecord, cap: float | None = CAP, *, accel_bias_walk: float | None = None):
    """The attitude block of ``reconstruct.prepare``, forward, with the heading cap (and the
    accelerometer-bias walk, m/s²/√s, where given)."""
    given = {} if accel_bias_walk is None else {"accel_bias_walk": accel_bias_walk}
    prep = rc.prepare(record, rc.ReconstructSettings(attitude=given))
    x, P = _forward_final(_capped(prep.attitude, cap), *_inputs(prep))
    return np.asarray(x), np.asarray(P)


def _inputs(prep):
    return prep.inputs.t, prep.inputs.gyro, prep.inputs.gravity_observations()


def _tangent_covariance(x: np.ndarray, P: np.ndarray) -> np.ndarray:
    """Covariance of (rotation error δθ = 2 Lᵀ δq, gyro biases, accelerometer biases)."""
    a, b, c, d = x[:4] / np.linalg.norm(x[:4])
    left = np.array([[-b, -c, -d], [a, d, -c], [-d, a, b], [c, -b, a]])
    J = np.zeros((x.shape[0] - 1, x.shape[0]))
    J[:3, :4] = 2.0 * left.T
    J[3:, 4:] = np.eye(x.shape[0] - 4)
    return J @ P @ J.T


def _tilt(x: np.ndarray, P: np.ndarray) -> tuple[float, float]:
    """Inclination of body z and its 1σ (delta method), degrees."""
    value, grad = jax.value_and_grad(lambda q: quat.inclination(quat.normalize(q)))(
        jnp.asarray(x[:4])
    )
    grad = np.asarray(grad)
    return math.degrees(float(value)), math.degrees(math.sqrt(grad @ P[:4, :4] @ grad))


def _check_healthy(
    x: np.ndarray, P: np.ndarray, *, conditioning: bool = True, filtered: bool = True
) -> None:
    assert np.all(np.isfinite(x)) and np.all(np.isfinite(P))
    np.testing.assert_allclose(P, P.T, rtol=0, atol=1e-15 * np.max(np.abs(P)))
    assert abs(np.linalg.norm(x[:4]) - 1.0) < 1e-6
    C = _tangent_covariance(x, P)
    ev = np.linalg.eigvalsh(C)
    assert ev[0] > -1e-15 * ev[-1], "the covariance lost positive semi-definiteness"
    if conditioning:
        assert ev[-1] / ev[0] < COND_MAX
    assert C[2, 2] <= CAP**2 * (1 + 1e-6), "heading variance above the cap"
    if filtered:  # the filter keeps the quaternion's norm direction empty (the smoother not)
        q = x[:4] / np.linalg.norm(x[:4])
        assert np.linalg.norm(P[:4, :4] @ q) < 1e-8 * np.linalg.norm(P[:4, :4])


def _check_tilt(x: np.ndarray, P: np.ndarray, *, min_sigma: float) -> tuple[float, float]:
    tilt, sigma = _tilt(x, P)
    assert abs(tilt - TILT_DEG) < 3 * sigma, (tilt, sigma)
    assert abs(tilt - VISIBLE_DEG) < 3 * sigma, (tilt, sigma)
    assert sigma > min_sigma * SPLIT_SIGMA_DEG, f"tilt σ collapsed to {sigma:.3f}°"
    return tilt, sigma


# --------------------------------------------------------------------------------------------
# the pseudo-measurement itself


def _random_state(rng, heading_var: float):
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    a, b, c, d = q
    left = np.array([[-b, -c, -d], [a, d, -c], [-d, a, b], [c, -b, a]])
    A = rng.normal(size=(9, 9)) * 1e-3
    C = A @ A.T + np.diag([1e-6, 1e-6, heading_var] + [1e-8] * 6)
    J = np.zeros((10, 9))
    J[:4, :3] = 0.5 * left  # δq = ½ L δθ
    J[4:, 3:] = np.eye(6)
    x = np.concatenate([q, rng.normal(size=6) * 1e-3])
    P = J @ C @ J.T
    return x, 0.5 * (P + P.T)  # exactly symmetric, as the filter keeps it


def test_heading_cap_is_a_zero_innovation_joseph_update():
    """Above the cap the heading's variance becomes exactly the cap; P stays symmetric PSD
    with P q = 0, no variance grows, and the update is that of a scalar heading measurement
    with noise r = v c² / (v - c²); at or below the cap, or without one, P is unchanged."""
    rng = np.random.default_rng(0)
    dyn = att.AttitudeDynamics()
    theta = att.AttitudeTheta(jnp.asarray(CAP))
    for heading_var in (0.02, 1.0, 50.0):
        x, P = _random_state(rng, heading_var)
        P_new = np.asarray(dyn.bound_covariance(jnp.asarray(x), jnp.asarray(P), theta))
        C_old, C_new = _tangent_covariance(x, P), _tangent_covariance(x, P_new)
        assert C_new[2, 2] == pytest.approx(CAP**2, rel=1e-10)
        np.testing.assert_array_equal(P_new, P_new.T)
        assert np.linalg.eigvalsh(C_new)[0] > 0
        assert np.all(np.diag(C_new) <= np.diag(C_old) * (1 + 1e-12))
        assert np.linalg.norm(P_new[:4, :4] @ x[:4]) < 1e-14
        # the textbook update with the heading row h = 2 ([0, e_z] ⊗ q)
        a, b, c, d = x[:4]
        h = np.concatenate([2 * np.array([-d, -c, b, a]), np.zeros(6)])
        v = h @ P @ h
        r = v * CAP**2 / (v - CAP**2)
        K = P @ h / (v + r)
        np.testing.assert_allclose(P_new, P - np.outer(K, h @ P), atol=1e-12 * heading_var)
        # below the cap, and without a cap: untouched
        same = np.asarray(dyn.bound_covariance(jnp.asarray(x), jnp.asarray(P_new), theta))
        np.testing.assert_allclose(same, P_new, rtol=0, atol=1e-12 * np.max(np.abs(P_new)))
        for off in (None, att.AttitudeTheta(jnp.asarray(math.inf))):
            np.testing.assert_array_equal(dyn.bound_covariance(jnp.asarray(x), P, off), P)


def test_heading_cap_option_and_its_gradient():
    """``attitude_params(heading_sigma_max=...)`` sets the cap, a magnetometer disables it, the
    filter runs jit-compiled with it and its gradient is right: once the cap binds, the final
    heading variance is c², so d(variance)/dc = 2c."""
    q0 = att.level_quaternion(np.array([0.0, 0.01, 1.0]))

    def cap_of(**kw):
        return float(att.attitude_params(q0=q0, **kw).dynamics.heading_sigma_max)

    assert cap_of() == math.inf and cap_of(heading_sigma_max=0.2) == 0.2
    magnetometer = att.MagnetometerTheta(field_n=jnp.array([0.2, 0.0, -0.45]))
    assert cap_of(heading_sigma_max=0.2, magnetometer=magnetometer) == math.inf

    record = _static(300, 3)
    params = att.attitude_params(q0=q0, heading_sigma0=0.5, accel_bias=True)

    def heading_var(cap):
        p = params._replace(dynamics=att.AttitudeTheta(cap))
        r = cascade.run_attitude(p, record.t, record.gyro, record.accel, store="final")
        return _rotation_variance(r.x_final, r.P_final)

    value, grad = jax.jit(jax.value_and_grad(heading_var))(jnp.asarray(CAP))
    assert float(value) == pytest.approx(CAP**2, rel=1e-9)
    assert float(grad) == pytest.approx(2 * CAP, rel=1e-6)


def _rotation_variance(x, P):
    a, b, c, d = x[0], x[1], x[2], x[3]
    h = 2.0 * jnp.stack([-d, -c, b, a])
    return h @ P[:4, :4] @ h


# --------------------------------------------------------------------------------------------
# long static records


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_static_record_tilt_within_3_sigma(seed):
    """Forward attitude block of ``reconstruct.prepare`` with the cap over 1e5 samples at
    rest: the final tilt is within 3σ of the truth and of the gravity-visible tilt, its σ
    stays above 0.85 of the bias prior's (measured 0.99), the heading σ at the cap, the
    covariance PSD with condition number below 1e8 (measured 6.7e6)."""
    x, P = _forward(_static(100_000, seed))
    _check_healthy(x, P)
    _check_tilt(x, P, min_sigma=0.85)


def test_static_record_of_1e6_samples_with_and_without_the_cap():
    """1e6 samples at rest.  With the cap: as above (σ measured 0.94 of the bias prior's).
    Without it, for an accelerometer bias held nearly constant (a walk of 1e-5 m/s²/√s, the
    default before stop 38), the failure the cap fixes: the heading σ reaches 330°, the
    condition number 2e10, the tilt σ collapses below 0.3 of the bias prior's (0.073°) and
    the estimate leaves the visible tilt by more than 3σ (0.566°, z = 5 against the truth).
    (With the declared walk, 1e-3, the bias's own wander keeps the uncapped tilt σ at 0.136°.)"""
    record = _static(1_000_000, 0)
    x, P = _forward(record)
    _check_healthy(x, P)
    _check_tilt(x, P, min_sigma=0.85)
    x, P = _forward(record, cap=None, accel_bias_walk=1e-5)
    tilt, sigma = _tilt(x, P)
    assert math.sqrt(_tangent_covariance(x, P)[2, 2]) > 3.0
    assert sigma < 0.3 * SPLIT_SIGMA_DEG
    assert abs(tilt - VISIBLE_DEG) > 3 * sigma


def test_static_record_smoothed():
    """The RTS smoother over 1e5 samples at rest with the cap: the smoothed tilt at the
    start, middle and end stays within 3σ of the truth and of the visible tilt without the
    σ collapsing, and the heading σ stays at or below the cap throughout."""
    prep = rc.prepare(_static(100_000, 4))
    params = _capped(prep.attitude)
    dynamics, measurements = cascade.attitude_models()
    t, gyro, gravity = _inputs(prep)
    run = ekf.filter(dynamics, measurements, params, t, gyro, (gravity,))
    smoothed = ekf.smooth(dynamics, run)
    heading = jax.vmap(_rotation_variance)(smoothed.x, smoothed.P)
    assert float(jnp.max(heading)) <= CAP**2 * (1 + 1e-6)
    for k in (0, 50_000, 99_999):
        x, P = np.asarray(smoothed.x[k]), np.asarray(smoothed.P[k])
        # at the first sample the heading is known exactly (it defines navigation x)
        _check_healthy(x, P, conditioning=k > 0, filtered=False)
        _check_tilt(x, P, min_sigma=0.85)


def test_conditioning_over_the_span_of_1e7_samples():
    """1e6 samples at 10 Hz: the 1e5 s of 1e7 samples at 100 Hz.  Without the cap the heading
    σ would reach 7,000°, the condition number 1e13 and the tilt 0.410 ± 0.019° (z = 11).
    With it P stays finite, PSD and symmetric with condition number below 1e8 (measured
    6.7e6), the tilt within 3σ and its σ above half the bias prior's (measured 0.68: the
    slow loss of the EKF linearised at a noisy estimate, see experiments/long_records.py)."""
    prep = rc.prepare(_static(1_000_000, 5, rate=10.0))
    x, P = _forward_final(_capped(prep.attitude), *_inputs(prep))
    x, P = np.asarray(x), np.asarray(P)
    _check_healthy(x, P)
    _check_tilt(x, P, min_sigma=0.5)


# --------------------------------------------------------------------------------------------
# launches, float32


def test_cap_leaves_a_launch_alone():
    """On the bundled launch the heading σ stays under 0.4° (the cap is 5.7°): with and
    without the cap the attitude block gives bit-identical states and covariances."""
    record = records.read_record(DATA / "launch.csv")
    prep = rc.prepare(record)
    dynamics, measurements = cascade.attitude_models()
    runs = [
        ekf.filter(dynamics, measurements, _capped(prep.attitude, cap), *_inputs(prep)[:2],
                   (prep.inputs.gravity_observations(),), store="full")
        for cap in (CAP, None)
    ]  # fmt: skip
    np.testing.assert_array_equal(runs[0].x_post, runs[1].x_post)
    np.testing.assert_array_equal(runs[0].P_post, runs[1].P_post)
    heading = jax.vmap(_rotation_variance)(runs[0].x_post, runs[0].P_post)
    assert math.degrees(math.sqrt(float(jnp.max(heading)))) < 0.4


def test_launch_followed_by_a_long_rest():
    """The default simulated launch followed by the same sensor at rest up to 1e5 samples:
    the final tilt is within 3σ of the truth.  The spin separated bias and tilt, and the
    accelerometer bias's declared walk (1e-3 m/s²/√s) mixes them again over the 940 s of rest:
    3 mg, so a σ of 0.18° at the end, between the 0.03° at the stop and the 0.29° of the
    bias prior (0.027° with the nearly constant bias before stop 38)."""
    from jaxins import simulate as sim

    sensor = sim.SensorConfig()
    launch, truth = sim.simulate_launch(7, sim.LaunchConfig(), sensor)
    m = 100_000 - launch.n
    rng = np.random.default_rng(7)
    up = np.asarray(quat.rotate_inverse(truth.q[-1], np.array([0.0, 0.0, G])))
    gyro = truth.gyro_bias_t[-1] + sensor.gyro_sigma * rng.normal(size=(m, 3))
    accel = up + truth.accel_bias_t[-1] + sensor.accel_sigma * rng.normal(size=(m, 3))
    record = ImuRecord(
        t=np.arange(100_000) / sensor.imu_rate_hz,
        gyro=np.concatenate([launch.gyro, gyro]),
        accel=np.concatenate([launch.accel, accel]),
        source="launch + rest",
    )
    x, P = _forward(record)
    _check_healthy(x, P)
    tilt, sigma = _tilt(x, P)
    assert abs(tilt - truth.final_inclination_deg) < 3 * sigma
    assert sigma < 0.8 * SPLIT_SIGMA_DEG  # the launch's separation is not all lost (0.18°)


def test_float32_static_record_is_healthy_with_the_cap():
    """600 s at rest in float32 with the default priors of ``attitude_params`` (gyro-bias
    σ 0.5 °/s on every axis, the README's worst case): with the cap the covariance stays
    PSD and the tilt within 0.005° of float64 (measured 3e-4°).  Without it the heading σ
    reaches 250°, the tilt σ collapses to 0.033° and float32 loses positive definiteness."""
    record = _static(60_000, 6)
    q0 = att.level_quaternion(record.accel[:1000].mean(axis=0))
    params = att.attitude_params(
        q0=q0, gyro_bias0=record.gyro[:1000].mean(axis=0), accel_bias=True, heading_sigma_max=CAP
    )
    to32 = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), tree)  # noqa: E731
    gravity = jnp.asarray(record.accel)
    x64, P64 = _forward_final(params, record.t, jnp.asarray(record.gyro), gravity)
    x32, P32 = _forward_final(to32(params), record.t, *to32((record.gyro, record.accel)))
    assert x32.dtype == jnp.float32
    x32, P32 = np.asarray(x32, dtype=float), np.asarray(P32, dtype=float)
    assert np.all(np.isfinite(x32)) and np.all(np.isfinite(P32))
    C = _tangent_covariance(x32, P32)
    assert np.linalg.eigvalsh(C)[0] > 0
    tilt32, sigma32 = _tilt(x32, P32)
    tilt64, sigma64 = _tilt(np.asarray(x64), np.asarray(P64))
    assert abs(tilt32 - tilt64) < 0.005
    assert sigma32 == pytest.approx(sigma64, rel=1e-3)
    assert abs(tilt32 - TILT_DEG) < 3 * sigma32
