"""The two filters on simulated records: recovery of the observable states, chi-square
consistency (NEES, NIS) over a Monte Carlo with the true noise settings, float32."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import jaxins  # noqa: F401
from jaxins import attitude as att
from jaxins import cascade, ekf, records
from jaxins import quaternion as quat
from jaxins import rest as rest_mod
from jaxins import simulate as sim
from jaxins import translation as tr

DATA = Path(__file__).resolve().parents[1] / "data"
G = 9.80665


def _left(q):
    """Columns ``[0, e_i] ⊗ q``: the tangent directions of navigation-frame rotations."""
    a, b, c, d = q[..., 0], q[..., 1], q[..., 2], q[..., 3]
    return jnp.stack(
        [
            jnp.stack([-b, -c, -d], -1),
            jnp.stack([a, d, -c], -1),
            jnp.stack([-d, a, b], -1),
            jnp.stack([c, -b, a], -1),
        ],
        -2,
    )


def attitude_error(x, P, q_true, bias_true):
    """Navigation-frame rotation error (rad) and bias error with their 6x6 covariance."""
    q = x[..., :4]
    dq = quat.multiply(q, quat.conjugate(q_true))
    dq = jnp.where(dq[..., :1] < 0, -dq, dq)
    error = jnp.concatenate([2 * dq[..., 1:], x[..., 4:] - bias_true], -1)
    # δq = ½ [0, δθ] ⊗ q  =>  δθ = 2 Lᵀ δq (L has orthonormal columns)
    J = jnp.zeros((*x.shape[:-1], 6, 7))
    J = J.at[..., :3, :4].set(2 * jnp.swapaxes(_left(q), -1, -2))
    J = J.at[..., 3:, 4:].set(jnp.eye(3))
    cov = J @ P @ jnp.swapaxes(J, -1, -2)
    return error, cov


@pytest.fixture(scope="module")
def bench():
    record = records.read_record(DATA / "bench.csv")
    truth = sim.read_truth(DATA / "bench")
    return record, truth


@pytest.fixture(scope="module")
def bench_run(bench):
    record, truth = bench
    q0 = att.level_quaternion(record.accel[:500].mean(0))
    params = att.attitude_params(
        q0=q0,
        gyro_noise_density=truth.gyro_arw,
        accel_sigma=truth.accel_sigma,
        gyro_bias_sigma0=math.radians(0.5),
        heading_sigma0=math.radians(1.0),
        gyro_bias_walk=1e-7,
    )
    return cascade.run_attitude(params, record.t, record.gyro, record.accel), params


def test_bench_recovers_horizontal_gyro_biases_not_the_vertical_one(bench, bench_run):
    """The paper's bench test (Figures 9 and 10): body x vertical. Gravity sees the tilt
    drift the horizontal gyro biases cause, not the heading drift of the vertical one."""
    _, truth = bench
    result, params = bench_run
    bias = np.asarray(result.x_post[-1, 4:])
    sigma = np.sqrt(np.diag(np.asarray(result.P_post[-1]))[4:])
    prior_sigma = math.sqrt(float(params.P0[4, 4]))
    true = np.asarray(truth.gyro_bias)
    # y and z (horizontal): within 4 sigma, and sigma far below the prior (0.5 deg/s)
    assert np.all(np.abs(bias[1:] - true[1:]) < 4 * sigma[1:])
    assert np.all(sigma[1:] < math.radians(0.01))
    # x (vertical): not observable, its uncertainty stays near the prior
    assert sigma[0] > 0.9 * prior_sigma


def test_bench_attitude_is_consistent(bench, bench_run):
    record, truth = bench
    result, _ = bench_run
    q_true = jnp.asarray(truth.q)
    incl = quat.inclination(result.x_post[:, :4], "x")
    incl_true = quat.inclination(q_true, "x")
    # the accelerometer bias looks like tilt at rest: the bound allows for the 5 mg budget
    accel_bias_tilt = np.linalg.norm(truth.accel_bias[1:]) / G
    error = np.abs(np.asarray(incl - incl_true))[-1]
    assert error < accel_bias_tilt + math.radians(0.02)
    # the gravity residues (Figure 11): the horizontal ones are zero mean (their bias went into
    # the tilt), the vertical one carries the accelerometer bias along x, which no tilt explains
    innovations = np.asarray(result.measurements[0].innovation[1000:])
    tolerance = 4 * truth.accel_sigma / math.sqrt(len(innovations))
    assert np.all(np.abs(innovations.mean(0)[1:]) < tolerance)
    assert abs(innovations.mean(0)[0] - truth.accel_bias[0]) < tolerance
    np.testing.assert_allclose(innovations.std(0), truth.accel_sigma, rtol=0.05)
    assert record.n == result.x_post.shape[0]


def test_bench_translation_only_depth_is_held(bench, bench_run):
    """Figure 12: with only the pressure gauge, z stays put and x, y drift."""
    record, truth = bench
    result, _ = bench_run
    inputs = cascade.translation_input(record.gyro, record.accel, result.x_post)
    first = np.flatnonzero(np.isfinite(record.depth))[0]
    params = tr.translation_params(
        position0=(0.0, 0.0, -record.depth[first]),
        position_sigma0=truth.depth_sigma,
        depth_sigma=truth.depth_sigma,
        accel_noise_density=truth.accel_vrw,
    )
    out = cascade.run_translation(params, record.t, inputs, depth=record.depth)
    position = np.asarray(out.x_post[:, :3])
    sigma = np.sqrt(np.asarray(jnp.diagonal(out.P_post, axis1=1, axis2=2))[:, :3])
    assert abs(position[-1, 2] - truth.position_n[-1, 2]) < 3 * sigma[-1, 2]
    assert sigma[-1, 2] < 0.5
    assert np.all(sigma[-1, :2] > 50 * sigma[-1, 2])
    # NaN depth samples (between gauge samples) are skipped, not zeroed
    info = out.measurements[0]
    missing = ~np.isfinite(record.depth)
    assert missing.sum() > 0.5 * record.n
    assert not np.any(np.asarray(info.accepted)[missing])
    assert np.all(np.asarray(info.accepted)[~missing])


@pytest.fixture(scope="module")
def launch():
    record = records.read_record(DATA / "launch.csv")
    truth = sim.read_truth(DATA / "launch")
    rest = rest_mod.detect_rest(
        record.t,
        record.gyro,
        record.accel,
        gyro_threshold=0.02,
        accel_threshold=0.3,
        window=0.5,
        min_duration=2.0,
    )
    first = rest_mod.intervals(rest)[0]
    q0 = att.level_quaternion(record.accel[first[0] : first[1]].mean(0))
    pa = att.attitude_params(
        q0=q0,
        gyro_noise_density=truth.gyro_arw,
        accel_sigma=truth.accel_sigma,
        heading_sigma0=0.0,
        gravity_gate=0.3,
    )
    k = np.flatnonzero(np.isfinite(record.depth))[0]
    pt = tr.translation_params(
        position0=(0.0, 0.0, -record.depth[k]),
        position_sigma0=truth.depth_sigma,
        depth_sigma=truth.depth_sigma,
        accel_noise_density=truth.accel_vrw,
        zupt=True,
    )
    result = cascade.run_cascade(
        pa, pt, record.t, record.gyro, record.accel, depth=record.depth, rest=rest
    )
    return record, truth, result, (pa, pt, rest)


def test_launch_recovers_biases_and_depth(launch):
    """Figure 13: the gyro biases of the axes that are horizontal at rest; the depth."""
    record, truth, result, _ = launch
    x = np.asarray(result.attitude.x_post[-1])
    sigma = np.sqrt(np.diag(np.asarray(result.attitude.P_post[-1])))
    true = np.asarray(truth.gyro_bias)
    # the attitude block does not model the accelerometer bias; it rotates with the spin
    # between the two rests and is read as gyro bias, so the error exceeds the filter's own
    # sigma (about 0.003 deg/s) while staying small in absolute terms
    assert np.all(np.abs(x[4:6] - true[:2]) < math.radians(0.03))
    assert np.all(sigma[4:6] < math.radians(0.01))
    inclination = math.degrees(float(quat.inclination(x[:4])))
    # the horizontal accelerometer bias (5 mg budget) looks like tilt: ~0.06 deg per mg
    assert abs(inclination - truth.final_inclination_deg) < 0.3
    depth = -np.asarray(result.translation.x_post[:, 2])
    depth_sigma = np.sqrt(np.asarray(result.translation.P_post[:, 2, 2]))
    assert abs(depth[-1] - truth.final_depth_m) < 0.3
    assert abs(depth[-1] - truth.final_depth_m) < 4 * depth_sigma[-1]
    impact = np.searchsorted(record.t, truth.impact_time)
    penetration = depth[-1] - depth[impact]
    assert abs(penetration - truth.penetration_m) < 0.5
    # the depth follows the truth through the whole launch
    true_depth = -truth.position_n[:, 2]
    assert np.max(np.abs(depth - true_depth)) < 1.5


def test_accelerometer_bias_states_separate_bias_from_tilt(launch):
    """At rest a horizontal accelerometer bias reads as tilt (about 0.06 deg per mg).  The spin
    between the two rests turns the bias against gravity; the 10-state attitude block with
    accelerometer biases, smoothed over the whole launch, tells them apart."""
    record, truth, result7, (pa7, _, rest) = launch
    pa = att.attitude_params(
        q0=pa7.x0[:4],
        gyro_noise_density=truth.gyro_arw,
        accel_sigma=truth.accel_sigma,
        gravity_gate=0.3,
        accel_bias=True,
        accel_bias_walk=1e-6,
    )
    filtered = cascade.run_attitude(pa, record.t, record.gyro, record.accel)
    smoothed = ekf.smooth(cascade.attitude_models()[0], filtered)
    error_bias = np.abs(np.asarray(smoothed.x[0, 7:]) - truth.accel_bias)
    assert np.all(error_bias < 0.01)  # 1 mg; measured 0.1 to 0.5 mg
    final10 = math.degrees(float(quat.inclination(smoothed.x[-1, :4])))
    final7 = math.degrees(float(quat.inclination(result7.attitude.x_post[-1, :4])))
    assert abs(final10 - truth.final_inclination_deg) < 0.08  # measured 0.03
    assert abs(final7 - truth.final_inclination_deg) > 0.1  # measured 0.13
    # the smoother also fixes the attitude before release, which the filter only learns later
    initial_true = math.degrees(float(quat.inclination(truth.q[0])))
    initial10 = math.degrees(float(quat.inclination(smoothed.x[0, :4])))
    assert abs(initial10 - initial_true) < 0.05
    assert rest.sum() > 0


def test_launch_paper_form_is_worse(launch):
    """Without the rotating-frame term and with eq. 16's gravity column the velocity in body
    axes is wrong once the pile tilts and spins: its depth error grows."""
    record, truth, result, _ = launch
    pt = tr.translation_params(
        position0=np.asarray(result.translation.x_post[0, :3]),
        position_sigma0=truth.depth_sigma,
        depth_sigma=truth.depth_sigma,
        accel_noise_density=truth.accel_vrw,
        zupt=False,
        depth=False,
    )
    err = {}
    for paper in (False, True):
        out = cascade.run_translation(
            pt, record.t, result.translation_input, depth=None, paper_form=paper
        )
        err[paper] = np.abs(-np.asarray(out.x_post[-1, 2]) - truth.final_depth_m)
    assert err[True] > err[False]


N_RUNS = 24


@pytest.fixture(scope="module")
def monte_carlo():
    """Short bench records with the true noise settings; the initial state is drawn from the
    filter's prior so that the errors are those the covariance claims."""
    rng = np.random.default_rng(11)
    bias_sigma = math.radians(0.2)
    tilt_sigma = math.radians(2.0)
    runs = []
    for i in range(N_RUNS):
        bias = rng.normal(0, bias_sigma, 3)
        sensor = sim.SensorConfig(
            imu_rate_hz=50.0,
            gyro_bias_deg_s=tuple(np.degrees(bias)),
            accel_bias_mg=(0.0, 0.0, 0.0),
            gyro_lsb_deg_s=0.0,
            accel_lsb_mg=0.0,
        )
        bench = sim.BenchConfig(
            duration_s=60.0,
            long_axis="z",
            tilt_deg=float(rng.uniform(0, 10)),
            tilt_azimuth_deg=float(rng.uniform(0, 360)),
            heading_deg=float(rng.uniform(0, 360)),
        )
        record, truth = sim.simulate_bench(100 + i, bench, sensor)
        # initial estimate: truth perturbed by a rotation and bias drawn from the prior
        rotation = rng.normal(0, tilt_sigma, 3)
        q0 = quat.multiply(quat.from_rotation_vector(rotation), truth.q[0])
        bias0 = bias + rng.normal(0, bias_sigma, 3)
        runs.append((record, truth, q0, bias0))
    sensor = sim.SensorConfig(imu_rate_hz=50.0)
    params = [
        att.attitude_params(
            q0=q0,
            gyro_bias0=bias0,
            gyro_noise_density=sensor.gyro_arw,
            accel_sigma=sensor.accel_sigma,
            tilt_sigma0=tilt_sigma,
            heading_sigma0=tilt_sigma,
            gyro_bias_sigma0=bias_sigma,
            gyro_bias_walk=0.0,
        )
        for _, _, q0, bias0 in runs
    ]
    stacked = jax.tree.map(lambda *a: jnp.stack(a), *params)
    t = jnp.asarray(runs[0][0].t)
    gyro = jnp.stack([r[0].gyro for r in runs])
    accel = jnp.stack([r[0].accel for r in runs])
    results = jax.jit(
        jax.vmap(lambda p, g, a: cascade.run_attitude(p, t, g, a), in_axes=(0, 0, 0))
    )(stacked, gyro, accel)
    q_true = jnp.stack([jnp.asarray(r[1].q) for r in runs])
    bias_true = jnp.stack([jnp.asarray(r[1].gyro_bias) for r in runs])
    return results, q_true, bias_true


def test_nees_inside_chi_square_bounds(monte_carlo):
    results, q_true, bias_true = monte_carlo
    checkpoints = np.array([50, 250, 750, 1500, 2999])
    error, cov = attitude_error(
        results.x_post[:, checkpoints],
        results.P_post[:, checkpoints],
        q_true[:, checkpoints],
        bias_true[:, None, :],
    )
    # heading and the vertical gyro bias are unobservable, but their prior is honest, so the
    # full 6-dimensional NEES must still be chi-square with 6 degrees of freedom
    nees = jnp.einsum("...i,...ij,...j->...", error, jnp.linalg.inv(cov), error)
    mean_nees = np.asarray(nees.mean(0))
    dof = 6 * N_RUNS
    alpha = 0.01 / len(checkpoints)
    lo, hi = scipy.stats.chi2.ppf([alpha / 2, 1 - alpha / 2], dof) / N_RUNS
    assert np.all((mean_nees > lo) & (mean_nees < hi)), (mean_nees, lo, hi)


def test_nis_inside_chi_square_bounds(monte_carlo):
    results, _, _ = monte_carlo
    nis = np.asarray(results.measurements[0].nis)
    n = nis.shape[1]
    dof = 3 * N_RUNS * n
    lo, hi = scipy.stats.chi2.ppf([0.005, 0.995], dof) / (N_RUNS * n)
    assert lo < nis.mean() < hi, (nis.mean(), lo, hi)
    # and over time: windows of 500 samples stay inside their own bounds
    windows = nis[:, : n - n % 500].reshape(N_RUNS, -1, 500).mean(axis=(0, 2))
    lo_w, hi_w = scipy.stats.chi2.ppf([0.0005, 0.9995], 3 * N_RUNS * 500) / (N_RUNS * 500)
    assert np.all((windows > lo_w) & (windows < hi_w)), windows


def test_float32_runs_and_matches_float64(launch):
    """float32 runs the whole cascade; on the 60 s launch its inclination stays within
    1e-4 deg of float64 (measured: 5e-6 deg) and its depth within 1 cm (measured: 3 mm).

    Long records in float32 need the heading cap (``tests/test_long_records.py``): without it
    the heading variance grows without bound and its ratio to the tilt variance exceeds
    float32's precision (see the README)."""
    record, _, result64, (pa, pt, rest) = launch
    to32 = lambda tree: jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), tree)  # noqa: E731
    result32 = cascade.run_cascade(
        to32(pa),
        to32(pt),
        record.t,
        *to32((record.gyro, record.accel)),
        depth=record.depth.astype(np.float32),
        rest=rest,
    )
    assert result32.attitude.x_post.dtype == jnp.float32
    assert result32.translation.x_post.dtype == jnp.float32
    incl64 = np.degrees(np.asarray(quat.inclination(result64.attitude.x_post[:, :4])))
    incl32 = np.degrees(np.asarray(quat.inclination(result32.attitude.x_post[:, :4])))
    assert np.max(np.abs(incl32 - incl64)) < 1e-4
    depth_diff = np.abs(
        np.asarray(result32.translation.x_post[:, 2])
        - np.asarray(result64.translation.x_post[:, 2])
    )
    assert np.max(depth_diff) < 0.01
    np.testing.assert_array_equal(
        result32.attitude.measurements[0].accepted, result64.attitude.measurements[0].accepted
    )


def test_magnetometer_makes_heading_and_vertical_gyro_bias_observable(bench):
    """The paper's further step: a magnetometer heading aid. On the bench record (body x
    vertical) the vertical gyro bias, invisible to gravity, becomes observable."""
    record, truth = bench
    field_n = np.array([0.2, 0.0, -0.45])  # gauss: horizontal north, vertical down
    sigma = 0.005
    rng = np.random.default_rng(5)
    magnetic = np.asarray(quat.rotate_inverse(truth.q, field_n)) + rng.normal(
        0, sigma, (record.n, 3)
    )
    q0 = att.level_quaternion(record.accel[:500].mean(0))
    params = att.attitude_params(
        q0=q0,
        gyro_noise_density=truth.gyro_arw,
        accel_sigma=truth.accel_sigma,
        gyro_bias_sigma0=math.radians(0.5),
        heading_sigma0=math.radians(60.0),
        gyro_bias_walk=1e-7,
        magnetometer=att.MagnetometerTheta(field_n=field_n),
        magnetometer_sigma=sigma,
    )
    result = cascade.run_attitude(params, record.t, record.gyro, record.accel, magnetic=magnetic)
    x = np.asarray(result.x_post[-1])
    sigma_x = np.sqrt(np.diag(np.asarray(result.P_post[-1])))
    error = np.abs(x[4:7] - truth.gyro_bias)
    assert np.all(error < 4 * sigma_x[4:7])
    assert sigma_x[4] < math.radians(0.01)  # the vertical (x) gyro bias, now observed
    # the full attitude, heading included, matches the truth
    dq = np.asarray(quat.multiply(result.x_post[-1, :4], quat.conjugate(truth.q[-1])))
    angle = math.degrees(2 * math.acos(min(1.0, abs(dq[0]))))
    assert angle < 0.5


def test_attitude_loglik_gradient_matches_finite_differences(launch):
    """The likelihood the tuning differentiates: d loglik / d log(noise levels) and
    d loglik / d initial gyro bias, through the nonlinear attitude block and its gates."""
    record, truth, _, (pa, _, _) = launch
    sl = slice(1500, 2300)  # rest, release and fall: the gravity gate switches on and off
    t, gyro, accel = record.t[sl], record.gyro[sl], record.accel[sl]

    def loglik(log_levels, bias0):
        params = att.attitude_params(
            q0=pa.x0[:4],
            gyro_bias0=bias0,
            gyro_noise_density=jnp.exp(log_levels[0]),
            gyro_bias_walk=jnp.exp(log_levels[1]),
            accel_sigma=jnp.exp(log_levels[2]),
            gravity_gate=0.3,
        )
        return cascade.run_attitude(params, t, gyro, accel, store="final").loglik

    args = (
        jnp.log(jnp.array([truth.gyro_arw, 1e-5, truth.accel_sigma])),
        jnp.asarray(truth.gyro_bias) * 0.5,
    )
    grads = jax.jit(jax.grad(loglik, argnums=(0, 1)))(*args)
    f = jax.jit(loglik)
    h = 1e-5
    for i, arg in enumerate(args):
        for j in range(arg.shape[0]):
            step = jnp.zeros_like(arg).at[j].set(h * max(1.0, abs(float(arg[j]))))
            plus, minus = list(args), list(args)
            plus[i], minus[i] = arg + step, arg - step
            fd = (f(*plus) - f(*minus)) / (2 * step[j])
            assert float(grads[i][j]) == pytest.approx(float(fd), rel=1e-4, abs=1e-3)


def test_translation_nis_inside_chi_square_bounds(monte_carlo_translation):
    nis, accepted = monte_carlo_translation
    values = nis[accepted]
    dof = values.size
    lo, hi = scipy.stats.chi2.ppf([0.005, 0.995], dof) / dof
    assert lo < values.mean() < hi, (values.mean(), lo, hi)


@pytest.fixture(scope="module")
def monte_carlo_translation():
    """Depth innovations of the translation block on 12 short simulated bench records with
    the true gauge noise: NIS with one degree of freedom."""
    sensor = sim.SensorConfig(imu_rate_hz=50.0)
    nis, accepted = [], []
    run = jax.jit(
        lambda pt, t, g, a, d: cascade.run_translation(
            pt,
            t,
            cascade.translation_input(g, a, jnp.zeros((t.shape[0], 7)).at[:, 0].set(1.0)),
            depth=d,
            store="marginal",
        ).measurements[0]
    )
    for i in range(12):
        record, truth = sim.simulate_bench(
            200 + i, sim.BenchConfig(duration_s=60.0, long_axis="z", tilt_deg=0.0), sensor
        )
        pt = tr.translation_params(
            position0=(0.0, 0.0, -truth.position_n[0, 2]),
            position_sigma0=truth.depth_sigma,
            depth_sigma=truth.depth_sigma,
            accel_noise_density=truth.accel_vrw,
            accel_bias0=truth.accel_bias,
            accel_bias_sigma0=1e-4,
        )
        info = run(pt, record.t, record.gyro, record.accel, record.depth)
        nis.append(np.asarray(info.nis))
        accepted.append(np.asarray(info.accepted))
    return np.concatenate(nis), np.concatenate(accepted)


@dataclass(frozen=True)
class _Generic:
    """A model with the structural shortcuts hidden: full ``F``, ``G Q Gᵀ`` from ``G``, a
    full-size constraint matrix."""

    model: object

    def f(self, x, u, s, theta):
        return self.model.f(x, u, s, theta)

    def noise_input(self, x, u, s, theta):
        return self.model.noise_input(x, u, s, theta)

    def null_space(self, x):
        return self.model.null_space(x)

    def constrain(self, x_prior, x_post):
        x, T = self.model.constrain(x_prior, x_post)
        full = jnp.eye(x.shape[0], dtype=x.dtype)
        return x, full.at[: T.shape[0], : T.shape[0]].set(T)


def test_structural_shortcuts_equal_the_generic_filter(launch):
    """``coupled_states``, ``coupled_columns``, ``noise_covariance`` and a leading-block
    constraint only skip zeros: both blocks give the same states, covariances, transition
    matrices and likelihood through the release, the fall and the impact as the generic
    formulas."""
    record, _, result, (pa, pt, rest) = launch
    sl = slice(1500, 3500)
    t = jnp.asarray(record.t[sl])
    attitude_dynamics, attitude_measurements = cascade.attitude_models()
    attitude_obs = (jnp.asarray(record.accel[sl]),)
    attitude_in = jnp.asarray(record.gyro[sl])
    inputs = cascade.translation_input(
        record.gyro[sl], record.accel[sl], result.attitude.x_post[sl]
    )
    translation_dynamics, translation_measurements = cascade.translation_models(
        depth=True, zupt=True
    )
    translation_obs = (
        jnp.asarray(record.depth[sl])[:, None],
        cascade.zero_velocity_observations(rest[sl]),
    )
    cases = [
        (attitude_dynamics, attitude_measurements, pa, attitude_in, attitude_obs),
        (translation_dynamics, translation_measurements, pt, inputs, translation_obs),
    ]
    # the attitude block's quaternion rows skip the accelerometer bias's columns
    d = pa.x0.shape[0]
    assert attitude_dynamics.coupled_states(d) == 4 and attitude_dynamics.coupled_columns(d) == 7
    for dynamics, measurements, params, u, z in cases:
        assert hasattr(dynamics, "coupled_states") and hasattr(dynamics, "noise_covariance")
        fast = ekf.filter(dynamics, measurements, params, t, u, z)
        slow = ekf.filter(_Generic(dynamics), measurements, params, t, u, z)
        np.testing.assert_allclose(fast.x_post, slow.x_post, rtol=0, atol=1e-10)
        scale = np.max(np.abs(np.asarray(slow.P_post)), axis=0)
        np.testing.assert_allclose(fast.P_post / scale, slow.P_post / scale, atol=1e-9)
        np.testing.assert_allclose(fast.transition, slow.transition, atol=1e-12)
        assert float(fast.loglik) == pytest.approx(float(slow.loglik), rel=1e-10)


def test_accel_scale_noise_grows_the_velocity_variance_with_the_specific_force():
    """Level and still (ω = 0, so ``-ω × v`` vanishes; f = g up): over T seconds without aids
    the body velocity's variance grows by ``(σ_a² + (k |f|)²) T`` per axis, and by ``σ_a² T``
    alone with ``k = 0`` (the paper's white accelerometer noise), plus the bias random
    walk's ``q_b T³ / 3``."""
    n, rate, sigma_a, k = 201, 100.0, 0.003, 0.01
    t = jnp.arange(n) / rate
    gyro = jnp.zeros((n, 3))
    accel = jnp.tile(jnp.array([0.0, 0.0, tr.STANDARD_GRAVITY]), (n, 1))
    states = jnp.zeros((n, 7)).at[:, 0].set(1.0)
    duration = float(t[-1])
    for scale in (0.0, k):
        pt = tr.translation_params(
            accel_noise_density=sigma_a,
            accel_bias_sigma0=1e-9,
            accel_scale_noise=scale,
            depth=False,
        )
        result = cascade.run_translation(
            pt, t, cascade.translation_input(gyro, accel, states), store="marginal"
        )
        grown = np.asarray(result.P_post[-1])[3:6] - np.asarray(pt.P0)[3:6, 3:6].diagonal()
        walk = float(pt.Q[6, 6]) * duration**3 / 3
        expected = (sigma_a**2 + (scale * tr.STANDARD_GRAVITY) ** 2) * duration + walk
        np.testing.assert_allclose(grown, expected, rtol=1e-9)
