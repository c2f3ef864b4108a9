"""The launch and bench simulator: self-consistency, physics, events, sensor model, I/O."""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _scripts import load_experiment
from scipy import stats

import jaxins  # noqa: F401  (float64)
from jaxins import quaternion as quat
from jaxins import simulate as sim
from jaxins.strapdown import strapdown

G = 9.80665
RATE = 100.0  # all launch tests share one compiled shape: 60 s at 100 Hz, 10 substeps


def _angle_deg(q1, q2):
    dq = quat.multiply(quat.conjugate(jnp.asarray(q1)), jnp.asarray(q2))
    return np.degrees(np.linalg.norm(np.asarray(quat.to_rotation_vector(dq)), axis=-1))


@pytest.fixture(scope="module")
def ideal_launch():
    return sim.simulate_launch(0, sim.LaunchConfig(), sim.SensorConfig.ideal(imu_rate_hz=RATE))


@pytest.fixture(scope="module")
def noisy_launch():
    return sim.simulate_launch(7, sim.LaunchConfig(), sim.SensorConfig(imu_rate_hz=RATE))


# --------------------------------------------------------------------------------------------
# self-consistency: the truth's own noiseless IMU integrates back to the truth


def test_noiseless_imu_integrates_to_the_true_trajectory(ideal_launch):
    record, truth = ideal_launch
    np.testing.assert_array_equal(record.gyro, truth.angular_rate_b)
    np.testing.assert_array_equal(record.accel, truth.specific_force_b)
    result = strapdown(
        record.t,
        record.gyro,
        record.accel,
        q0=truth.q[0],
        p0=truth.position_n[0],
        v0=truth.velocity_n[0],
        g=truth.g,
    )
    # single-sample strapdown at 100 Hz leaves only the coning/sculling residual of the
    # wobble and spin: measured 1.4e-4 deg and 0.2 mm of depth over the 60 s launch
    assert np.max(_angle_deg(result.q, truth.q)) < 1e-3
    assert np.max(np.abs(-np.asarray(result.position[:, 2]) - truth.depth)) < 0.01
    assert np.max(np.abs(np.asarray(result.position) - truth.position_n)) < 0.02
    assert np.max(np.abs(np.asarray(result.velocity_n) - truth.velocity_n)) < 1e-3


def test_truth_is_internally_consistent(ideal_launch):
    _, truth = ideal_launch
    dt = 1.0 / RATE
    # velocity is the derivative of position (up to the trapezoid's T^3 da/dt / 12 per step
    # at the stamps' rate, largest at impact) and acceleration that of velocity
    dp = np.diff(truth.position_n, axis=0)
    trapezoid = 0.5 * dt * (truth.velocity_n[1:] + truth.velocity_n[:-1])
    np.testing.assert_allclose(dp, trapezoid, atol=2e-4)
    assert np.median(np.abs(dp - trapezoid)) < 1e-9
    np.testing.assert_allclose(np.diff(truth.velocity_n, axis=0), dt * truth.acceleration_n[1:],
                               atol=1e-10)  # fmt: skip
    # velocity_b = R^T v_n, and the unit quaternions
    np.testing.assert_allclose(
        truth.velocity_b, np.asarray(quat.rotate_inverse(truth.q, truth.velocity_n)), atol=1e-10
    )
    np.testing.assert_allclose(np.linalg.norm(truth.q, axis=1), 1.0, atol=1e-12)
    # the mean specific force is R^T (a - g_n) up to the rotation within one interval
    f_approx = np.asarray(
        quat.rotate_inverse(truth.q, truth.acceleration_n + np.array([0.0, 0.0, G]))
    )
    assert np.max(np.abs(f_approx - truth.specific_force_b)) < 0.05


def test_mean_rotation_factor_matches_quadrature():
    phi = np.array([0.3, -0.2, 0.5])
    taus = np.linspace(0.0, 1.0, 2001)
    mats = np.asarray(quat.to_dcm(quat.from_rotation_vector(-taus[:, None] * phi)))
    weights = np.full(taus.size, 1.0)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0  # Simpson
    quadrature = np.einsum("k,kij->ij", weights, mats) / (3.0 * (taus.size - 1))
    np.testing.assert_allclose(sim._mean_rotation_factor(jnp.asarray(phi)), quadrature, atol=1e-12)
    small = np.array([1e-5, 2e-5, -1e-5])
    mats = np.asarray(quat.to_dcm(quat.from_rotation_vector(-taus[:, None] * small)))
    quadrature = np.einsum("k,kij->ij", weights, mats) / (3.0 * (taus.size - 1))
    np.testing.assert_allclose(
        sim._mean_rotation_factor(jnp.asarray(small)), quadrature, atol=1e-14
    )


# --------------------------------------------------------------------------------------------
# physics


def test_terminal_velocity_of_a_long_fall():
    launch = sim.LaunchConfig(
        release_time_s=1.0,
        water_depth_m=2200.0,
        drop_height_m=1500.0,
        hang_tilt_deg=0.0,
        wobble_amplitude_deg=0.0,
    )
    _, truth = sim.simulate_launch(0, launch, sim.SensorConfig.ideal(imu_rate_hz=RATE))
    v_t = math.sqrt(
        2 * (launch.mass_kg - launch.water_density * launch.volume_m3) * G
        / (launch.water_density * launch.drag_area_m2)
    )  # fmt: skip
    assert truth.terminal_velocity_m_s == pytest.approx(v_t, rel=1e-12)
    before = truth.t < truth.impact_time - 1.0
    speed = np.linalg.norm(truth.velocity_n[before], axis=1)
    assert truth.fall_time > 40.0  # more than ten time constants of the approach
    assert speed[-1] == pytest.approx(v_t, rel=1e-6)
    assert np.all(speed <= v_t * (1 + 1e-9))
    # at terminal velocity the axial specific force is 1 g (drag carries the weight)
    f_axial = truth.specific_force_b[before][-1, 2]
    assert f_axial == pytest.approx(G, rel=1e-5)


def test_launch_numbers_are_those_of_the_literature(ideal_launch):
    _, truth = ideal_launch
    launch = sim.LaunchConfig()
    assert 20.0 <= truth.impact_speed_m_s <= 30.0
    assert 1.5 * launch.length_m <= truth.tip_penetration_m <= 3.0 * launch.length_m
    assert 20.0 <= truth.tip_penetration_m <= 40.0
    assert 1.4 <= truth.peak_deceleration_g <= 3.0
    assert 1.0 <= truth.penetration_time <= 3.0
    assert 2.0 <= truth.peak_specific_force_g <= 4.0
    # axial specific force just after release: buoyancy and added mass only (about 0.14 g)
    after = np.searchsorted(truth.t, truth.release_time + 0.011)
    assert truth.specific_force_b[after, 2] / G == pytest.approx(0.14, abs=0.01)
    assert 0.7 < truth.specific_force_b[truth.t < truth.impact_time][-1, 2] / G < 1.0
    assert truth.final_inclination_deg == pytest.approx(launch.final_tilt_deg, abs=1e-3)
    assert truth.tilt_azimuth_deg == pytest.approx(launch.final_azimuth_deg, abs=0.1)
    assert truth.saturated_gyro == 0 and truth.saturated_accel == 0


def test_rest_phases_read_gravity_rotated(ideal_launch):
    record, truth = ideal_launch
    for phase in (truth.t < truth.release_time, truth.t > truth.stop_time + 0.02):
        assert phase.sum() > 1000
        np.testing.assert_allclose(record.gyro[phase], 0.0, atol=1e-12)
        expected = np.asarray(quat.rotate_inverse(truth.q[phase], np.array([0.0, 0.0, G])))
        np.testing.assert_allclose(record.accel[phase], expected, atol=1e-10)
        np.testing.assert_allclose(truth.velocity_n[phase], 0.0, atol=1e-12)
        np.testing.assert_allclose(
            truth.q[phase], np.broadcast_to(truth.q[phase][0], (phase.sum(), 4)), atol=1e-12
        )
    # the hanging attitude is the configured small tilt
    hang = np.degrees(quat.inclination(truth.q[0], truth.long_axis))
    assert hang == pytest.approx(sim.LaunchConfig().hang_tilt_deg, abs=1e-9)
    # and the pile spins and wobbles while it falls
    falling = (truth.t > truth.release_time + 2) & (truth.t < truth.impact_time)
    spin = record.gyro[falling, 2]
    assert np.all(spin > 0) and np.max(spin) > np.radians(20)
    assert np.ptp(np.degrees(quat.inclination(truth.q[falling], "z"))) > 0.3


def test_events_and_scalars_match_the_trajectory(ideal_launch):
    _, truth = ideal_launch
    launch = sim.LaunchConfig()
    t, depth = truth.t, truth.depth
    speed = np.linalg.norm(truth.velocity_n, axis=1)
    assert truth.release_time == pytest.approx(launch.release_time_s, abs=1e-12)
    moving = (t > truth.release_time) & (t < truth.stop_time)
    assert np.all(speed[~moving] == 0) and np.all(speed[moving] > 0)
    # impact: the tip (L below the head along the axis) crosses the seabed
    u = np.asarray(quat.rotate(truth.q, np.array([0.0, 0.0, 1.0])))
    tip_depth = depth + launch.length_m * u[:, 2]
    k = np.searchsorted(t, truth.impact_time)
    assert tip_depth[k - 1] <= launch.water_depth_m < tip_depth[k]
    assert truth.impact_depth_m == pytest.approx(np.interp(truth.impact_time, t, depth), abs=1e-3)
    assert truth.impact_speed_m_s == pytest.approx(np.interp(truth.impact_time, t, speed), abs=0.01)
    # stop: still after stop_time, moving just before
    assert np.all(speed[t >= truth.stop_time] == 0) and speed[t < truth.stop_time][-1] > 0
    assert truth.final_depth_m == pytest.approx(depth[-1], abs=1e-12)
    np.testing.assert_allclose(depth[t >= truth.stop_time], truth.final_depth_m, atol=1e-9)
    assert truth.penetration_m == pytest.approx(truth.final_depth_m - truth.impact_depth_m)
    assert truth.tip_penetration_m == pytest.approx(tip_depth[-1] - launch.water_depth_m, abs=1e-9)
    assert truth.fall_time == pytest.approx(truth.impact_time - truth.release_time)
    assert truth.penetration_time == pytest.approx(truth.stop_time - truth.impact_time)
    decel = -np.diff(speed) * RATE / G
    assert decel.max() <= truth.peak_deceleration_g <= decel.max() + 0.1
    assert truth.final_inclination_deg == pytest.approx(
        np.degrees(quat.inclination(truth.q[-1], "z")), abs=1e-12
    )
    assert truth.events == {
        "release_time": truth.release_time,
        "impact_time": truth.impact_time,
        "stop_time": truth.stop_time,
    }
    # the start: the tip hangs drop_height above the seabed
    assert tip_depth[0] == pytest.approx(launch.water_depth_m - launch.drop_height_m, abs=1e-9)


@pytest.mark.parametrize("phase_deg", [0.0, 180.0])
def test_a_heaving_hang_integrates_and_is_released_with_its_velocity(phase_deg):
    """The vessel's heave carried down the wire: the hang moves as the configured sinusoid,
    the noiseless IMU integrates to it, and the fall starts with the heave's velocity (up or
    down at the release), continuing smoothly into the fall."""
    amp, period = 0.8, 8.0
    launch = sim.LaunchConfig(
        hang_heave_m=amp, hang_heave_period_s=period, hang_heave_phase_deg=phase_deg
    )
    record, truth = sim.simulate_launch(0, launch, sim.SensorConfig.ideal(imu_rate_hz=RATE))
    t, w = truth.t, 2.0 * math.pi / period
    hang = t <= launch.release_time_s
    u0 = np.asarray(quat.rotate(truth.q[0], np.array([0.0, 0.0, 1.0])))
    heave = amp * np.sin(w * t[hang] + math.radians(phase_deg))
    mean_depth = launch.water_depth_m - launch.drop_height_m - launch.length_m * u0[2]
    # trapezoid on the sinusoid, 1 ms steps: the drift is (w h)^2 / 12 of the path, < 1 µm
    np.testing.assert_allclose(truth.depth[hang], mean_depth - heave * u0[2], atol=1e-5)
    release_speed = -amp * w * math.cos(w * launch.release_time_s + math.radians(phase_deg))
    k = np.searchsorted(t, launch.release_time_s)
    assert truth.velocity_n[k, 2] == pytest.approx(-release_speed * u0[2], abs=1e-9)
    assert truth.release_time == pytest.approx(launch.release_time_s, abs=1e-12)
    # the fall continues from it: gravity less buoyancy acts from the release on
    assert truth.velocity_n[k + 1, 2] < truth.velocity_n[k, 2]
    result = strapdown(
        record.t, record.gyro, record.accel,
        q0=truth.q[0], p0=truth.position_n[0], v0=truth.velocity_n[0], g=truth.g,
    )  # fmt: skip
    assert np.max(np.abs(-np.asarray(result.position[:, 2]) - truth.depth)) < 0.01
    assert np.max(np.abs(np.asarray(result.velocity_n) - truth.velocity_n)) < 1e-3
    # the rest of the launch is the still hang's launch moved by the heave at the release
    still = sim.simulate_launch(0, sim.LaunchConfig(), sim.SensorConfig.ideal(imu_rate_hz=RATE))[1]
    assert truth.impact_speed_m_s == pytest.approx(still.impact_speed_m_s, abs=0.05)
    assert truth.penetration_m == pytest.approx(still.penetration_m, rel=0.01)


def test_other_long_axis_gives_the_same_motion(ideal_launch):
    _, truth_z = ideal_launch
    record, truth = sim.simulate_launch(
        0, sim.LaunchConfig(long_axis="x"), sim.SensorConfig.ideal(imu_rate_hz=RATE)
    )
    np.testing.assert_allclose(truth.position_n, truth_z.position_n, atol=1e-9)
    assert truth.final_inclination_deg == pytest.approx(truth_z.final_inclination_deg, abs=1e-9)
    # at rest the x axis is up: it reads about +g
    assert record.accel[0, 0] == pytest.approx(G, rel=1e-4)
    # the body-z channel of the z-mounted unit is the body-x channel of this one
    np.testing.assert_allclose(record.accel[:, 0], truth_z.specific_force_b[:, 2], atol=1e-9)


# --------------------------------------------------------------------------------------------
# sensor model


def test_bench_noise_sigma_matches_config_within_chi_square():
    sensor = sim.SensorConfig(imu_rate_hz=50.0, gyro_lsb_deg_s=0.0, accel_lsb_mg=0.0)
    record, truth = sim.simulate_bench(3, sim.BenchConfig(), sensor)
    n = record.n
    assert n == 30001 and record.duration == pytest.approx(600.0)
    assert truth.gyro_sigma == pytest.approx(0.5 * math.pi / 180 / 60 * math.sqrt(50.0))
    assert truth.accel_sigma == pytest.approx(0.0006 * G * math.sqrt(50.0))
    assert truth.gyro_arw * math.sqrt(50.0) == pytest.approx(truth.gyro_sigma)
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], n) / n
    for measured, clean, bias, sigma in (
        (record.gyro, truth.angular_rate_b, truth.gyro_bias, truth.gyro_sigma),
        (record.accel, truth.specific_force_b, truth.accel_bias, truth.accel_sigma),
    ):
        residual = measured - clean - bias
        ratio = np.mean(residual**2, axis=0) / sigma**2  # known mean: chi2 with n dof
        assert np.all((lo < ratio) & (ratio < hi)), ratio
    finite = np.isfinite(record.depth)
    gauge = record.depth[finite] - truth.depth[finite]
    m = gauge.size
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], m) / m
    assert lo < np.mean(gauge**2) / truth.depth_sigma**2 < hi
    # body x vertical (the paper's bench): x reads about +g
    up = np.mean(record.accel[:, 0]) - truth.accel_bias[0]
    assert up == pytest.approx(G * math.cos(math.radians(0.2)), abs=4 * truth.accel_sigma / n**0.5)
    assert truth.final_inclination_deg == pytest.approx(0.2, abs=1e-9)
    assert truth.tilt_azimuth_deg == pytest.approx(45.0, abs=1e-6)


def test_depth_is_nan_between_gauge_samples(noisy_launch):
    record, truth = noisy_launch
    finite = np.isfinite(record.depth)
    assert finite.sum() == 601  # 10 Hz over 60 s, both ends included
    np.testing.assert_array_equal(np.nonzero(finite)[0], np.arange(0, record.n, 10))
    assert np.abs(record.depth[finite] - truth.depth[finite]).max() < 6 * 1.6


def test_bias_scale_and_misalignment_are_applied(ideal_launch):
    _, clean = ideal_launch
    mis = np.array([[0.0, 0.002, -0.001], [0.001, 0.0, 0.003], [-0.002, 0.001, 0.0]])
    sensor = sim.SensorConfig.ideal(
        imu_rate_hz=RATE,
        gyro_bias_deg_s=(0.3, -0.2, 0.1),
        accel_bias_mg=(5.0, -3.0, 1.0),
        gyro_scale_error=(0.01, -0.02, 0.005),
        accel_misalignment_rad=mis,
    )
    record, truth = sim.simulate_launch(0, sim.LaunchConfig(), sensor)
    np.testing.assert_allclose(truth.gyro_bias, np.radians([0.3, -0.2, 0.1]))
    np.testing.assert_allclose(truth.accel_bias, np.array([5.0, -3.0, 1.0]) * 1e-3 * G)
    expected_gyro = clean.angular_rate_b * [1.01, 0.98, 1.005] + truth.gyro_bias
    np.testing.assert_allclose(record.gyro, expected_gyro, atol=1e-12)
    expected_accel = clean.specific_force_b @ (np.eye(3) + mis).T + truth.accel_bias
    np.testing.assert_allclose(record.accel, expected_accel, atol=1e-12)


def test_a_clock_off_its_rate_and_a_gauge_off_its_scale(ideal_launch):
    """A clock 1 % slow under stamps written from the nominal rate: the same samples, every
    stamp 1.01 times the true time, the truth's event times on those stamps and its physical
    quantities unchanged; a gauge 2 % off reads 1.02 times the true depth."""
    clean_record, clean = ideal_launch
    sensor = sim.SensorConfig.ideal(imu_rate_hz=RATE, clock_rate_error=0.01, gauge_scale_error=0.02)
    record, truth = sim.simulate_launch(0, sim.LaunchConfig(), sensor)
    np.testing.assert_allclose(record.t, 1.01 * clean_record.t)
    np.testing.assert_array_equal(record.accel, clean_record.accel)
    np.testing.assert_array_equal(record.gyro, clean_record.gyro)
    gauge = np.isfinite(record.depth)
    np.testing.assert_allclose(record.depth[gauge], 1.02 * clean.depth[gauge], rtol=1e-12)
    for name in ("release_time", "impact_time", "stop_time", "fall_time", "penetration_time"):
        assert getattr(truth, name) == pytest.approx(1.01 * getattr(clean, name), rel=1e-12)
    for name in ("impact_speed_m_s", "penetration_m", "final_depth_m", "impact_depth_m"):
        assert getattr(truth, name) == getattr(clean, name)
    with pytest.raises(ValueError, match="clock_rate_error must be within"):
        sim.SensorConfig(clock_rate_error=0.5)
    drawn = sim.sample_sensor_config(3, clock_error_max=0.01, gauge_scale_max=0.02)
    assert abs(drawn.clock_rate_error) <= 0.01 and abs(drawn.gauge_scale_error) <= 0.02
    assert drawn.clock_rate_error != 0.0
    plain = sim.sample_sensor_config(3)
    assert dataclasses.replace(drawn, clock_rate_error=0.0, gauge_scale_error=0.0) == plain


def test_quantisation_saturation_and_bias_walk(noisy_launch):
    record, truth = noisy_launch
    sensor = sim.SensorConfig()
    lsb = np.radians(sensor.gyro_lsb_deg_s)
    np.testing.assert_allclose(record.gyro / lsb, np.round(record.gyro / lsb), atol=1e-6)
    # a +-2 g accelerometer saturates in the soil (2.9 g along the axis)
    narrow = sim.SensorConfig(accel_range_g=2.0, accel_bias_rw_mg_sqrt_s=0.5)
    rec2, truth2 = sim.simulate_launch(7, sim.LaunchConfig(), narrow)
    clipped = np.any(np.abs(rec2.accel) >= 2.0 * G - 1e-9, axis=1)
    assert truth2.saturated_accel == clipped.sum() > 10
    assert np.max(np.abs(rec2.accel)) <= 2.0 * G + 1e-12
    # bias random walk: increments of sigma K sqrt(dt), starting at the configured bias
    steps = np.diff(truth2.accel_bias_t, axis=0)
    k = 0.5e-3 * G * math.sqrt(1.0 / RATE)
    m = steps.size
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], m) / m
    assert lo < np.mean(steps**2) / k**2 < hi
    np.testing.assert_allclose(truth2.accel_bias_t[0], truth2.accel_bias)
    assert np.all(truth.accel_bias_t == truth.accel_bias)  # no walk by default


def test_determinism_given_a_seed(noisy_launch):
    record, truth = noisy_launch
    again, truth_again = sim.simulate_launch(7, sim.LaunchConfig(), sim.SensorConfig())
    for name in ("gyro", "accel", "depth"):
        np.testing.assert_array_equal(getattr(record, name), getattr(again, name))
    np.testing.assert_array_equal(truth.q, truth_again.q)
    other, _ = sim.simulate_launch(8, sim.LaunchConfig(), sim.SensorConfig())
    assert not np.allclose(other.gyro, record.gyro)
    keyed, _ = sim.simulate_launch(jax.random.key(7), sim.LaunchConfig(), sim.SensorConfig())
    np.testing.assert_array_equal(keyed.gyro, record.gyro)


# --------------------------------------------------------------------------------------------
# Monte Carlo sampling


def test_sampled_launches_are_plausible():
    rng = np.random.default_rng(11)
    for i in range(3):
        launch = sim.sample_launch_config(rng)
        sensor = sim.sample_sensor_config(rng)
        assert 43e3 <= launch.mass_kg <= 98e3 and 11.5 <= launch.length_m <= 17.5
        assert np.all(np.abs(sensor.gyro_bias_deg_s) <= 0.5)
        assert np.all(np.abs(sensor.accel_bias_mg) <= 5.0)
        assert 0.3 <= sensor.gyro_arw_deg_sqrt_h <= 0.7
        _, truth = sim.simulate_launch(i, launch, sensor)
        assert 18.0 <= truth.impact_speed_m_s <= 35.0
        assert 1.5 <= truth.tip_penetration_m / launch.length_m <= 3.5
        assert 1.0 <= truth.peak_deceleration_g <= 3.5
        assert truth.final_inclination_deg == pytest.approx(launch.final_tilt_deg, abs=0.01)
    again = sim.sample_launch_config(np.random.default_rng(11))
    assert again == sim.sample_launch_config(np.random.default_rng(11))


def test_bad_configs_are_refused():
    with pytest.raises(ValueError, match="sink"):
        sim.LaunchConfig(volume_m3=100.0)
    with pytest.raises(ValueError, match="long_axis"):
        sim.LaunchConfig(long_axis="w")
    with pytest.raises(ValueError, match="3 finite numbers"):
        sim.SensorConfig(gyro_bias_deg_s=(1.0, 2.0))
    with pytest.raises(ValueError, match="still moving"):
        sim.simulate_launch(0, sim.LaunchConfig(duration_s=26.0), sim.SensorConfig())


# --------------------------------------------------------------------------------------------
# I/O and the command line


def test_truth_round_trip(tmp_path, noisy_launch):
    _, truth = noisy_launch
    sim.write_truth(tmp_path / "launch", truth)
    back = sim.read_truth(tmp_path / "launch")
    assert isinstance(back, sim.LaunchTruth)
    for f in dataclasses.fields(truth):
        a, b = getattr(truth, f.name), getattr(back, f.name)
        if isinstance(a, np.ndarray):
            np.testing.assert_array_equal(a, b)
        elif isinstance(a, float) and math.isnan(a):
            assert math.isnan(b)
        elif isinstance(a, dict):
            assert a.keys() == b.keys()
        else:
            assert a == b, f.name
    meta = json.loads((tmp_path / "launch.truth.json").read_text())
    assert meta["events"]["impact_time"] == truth.impact_time
    assert meta["kind"] == "launch"


def test_cli_writes_record_and_truth(tmp_path, capsys):
    from jaxins.cli import simulate as cli
    from jaxins.records import write_record  # noqa: F401  (the writer the CLI uses)

    parser = argparse.ArgumentParser()
    cli.register(parser.add_subparsers(dest="command"))
    args = parser.parse_args(["simulate", "bench", "--out", str(tmp_path / "b"), "--seed", "4",
                              "--duration", "20", "--rate", "50"])  # fmt: skip
    assert args.func(args) == 0
    lines = (tmp_path / "b.csv").read_text().splitlines()
    assert lines[0] == "t,gx,gy,gz,ax,ay,az,depth"
    assert len(lines) == 1 + 1001
    truth = sim.read_truth(tmp_path / "b")
    assert truth.kind == "bench" and truth.seed == 4
    args = parser.parse_args(["simulate", "launch", "--out", str(tmp_path / "l"),
                              "--tilt", "2.5", "--rate", "100"])  # fmt: skip
    assert args.func(args) == 0
    truth = sim.read_truth(tmp_path / "l")
    assert truth.final_inclination_deg == pytest.approx(2.5, abs=1e-3)
    out = capsys.readouterr().out
    assert "impact" in out and "inclination" in out
    args = parser.parse_args(["simulate", "launch", "--out", str(tmp_path / "h"),
                              "--heave", "0.5", "--heave-period", "10"])  # fmt: skip
    assert args.func(args) == 0
    config = sim.read_truth(tmp_path / "h").config
    assert config["hang_heave_m"] == 0.5 and config["hang_heave_period_s"] == 10.0
    args = parser.parse_args(["simulate", "launch", "--out", str(tmp_path / "x"),
                              "--duration", "22"])  # fmt: skip
    with pytest.raises(ValueError, match=r"still moving|seabed"):
        args.func(args)


# --------------------------------------------------------------------------------------------
# the bundled data


ROOT = Path(__file__).resolve().parents[1]


def _same_numbers(a, b, *, rtol):
    """Equal, or (on another CPU or with other XLA options, where the last bits of float64
    maths may differ) equal to within ``rtol``, and within 1e-12 absolute for values near
    zero (last-bit differences of quantities that cancel to zero), NaN where the other is
    NaN."""
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    assert a.shape == b.shape
    np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
    np.testing.assert_allclose(a, b, rtol=rtol, atol=1e-12, equal_nan=True)


def test_bundled_data_is_what_make_data_writes(tmp_path):
    data = ROOT / "data"
    written = load_experiment("make_data").make_data(tmp_path)
    names = sorted(p.name for p in written)
    assert names == sorted(p.name for p in data.iterdir() if p.is_file())
    assert sum((data / n).stat().st_size for n in names) < 5e6
    for name in names:
        fresh, bundled = (tmp_path / name).read_bytes(), (data / name).read_bytes()
        if fresh == bundled:
            continue
        if name.endswith(".csv"):  # 7 significant digits: one unit in the last place
            assert fresh.splitlines()[0] == bundled.splitlines()[0]
            _same_numbers(
                np.genfromtxt(tmp_path / name, delimiter=",", skip_header=1),
                np.genfromtxt(data / name, delimiter=",", skip_header=1),
                rtol=2e-6,
            )
        elif name.endswith(".npz"):
            with np.load(tmp_path / name) as x, np.load(data / name) as y:
                assert sorted(x.files) == sorted(y.files)
                for key in x.files:
                    _same_numbers(x[key], y[key], rtol=1e-8)
        else:
            x, y = json.loads(fresh), json.loads(bundled)
            assert x.keys() == y.keys()
            for key in x:
                if isinstance(x[key], float):
                    assert x[key] == pytest.approx(y[key], rel=1e-8), key
                elif not isinstance(x[key], (list, dict)):
                    assert x[key] == y[key], key


def test_bundled_launch_reads_back_consistently():
    truth = sim.read_truth(ROOT / "data" / "launch")
    assert truth.kind == "launch" and truth.long_axis == "z"
    assert 55.0 <= truth.t[-1] <= 65.0 and truth.imu_rate_hz == 100.0
    lines = (ROOT / "data" / "launch.csv").read_text().splitlines()
    assert lines[0] == "t,gx,gy,gz,ax,ay,az,depth" and len(lines) == truth.t.size + 1
    bench = sim.read_truth(ROOT / "data" / "bench")
    assert bench.kind == "bench" and bench.long_axis == "x"
    assert bench.t[-1] == pytest.approx(600.0)


# --------------------------------------------------------------------------------------------
# a land vehicle


def test_a_drive_is_a_vehicle_on_a_level_road():
    """Noise-free, :func:`jaxins.simulate.simulate_drive`'s record integrates back to its
    truth (:func:`jaxins.strapdown.strapdown`: attitude and path), starts and ends at rest,
    keeps to the road's plane, turns with a centripetal acceleration of the speed times the
    yaw rate, and holds the accelerations that the gates of ``|f|`` let through: sustained,
    with ``|f|`` within 0.5 m/s² of g while the force is turned up to several degrees."""
    from jaxins import quaternion as quat
    from jaxins.strapdown import strapdown

    exact = sim.SensorConfig.ideal(gyro_range_deg_s=2000.0, accel_range_g=16.0)
    record, truth = sim.simulate_drive(1, sim.DriveConfig(), exact)
    v = truth.velocity_n
    rest = (truth.t < truth.motion_start) | (truth.t > truth.motion_end + 0.5)
    assert np.abs(v[rest]).max() < 1e-9 and np.abs(truth.position_n[:, 2]).max() < 1e-9
    speed = np.linalg.norm(v, axis=1)
    assert 8.0 <= speed.max() <= 20.0 + 1e-9
    dead = strapdown(record.t, record.gyro, record.accel, q0=truth.q[0], v0=v[0])
    turned = quat.multiply(quat.conjugate(jnp.asarray(truth.q)), dead.q)
    assert np.degrees(np.abs(np.asarray(quat.to_rotation_vector(turned))).max()) < 0.05
    assert np.abs(np.asarray(dead.position) - truth.position_n).max() < 0.5  # of about a km
    # in the turns the acceleration is the centripetal speed x yaw rate
    yaw_rate = truth.angular_rate_b[:, 2]
    turning = np.abs(yaw_rate) > 0.08
    centripetal = np.linalg.norm(truth.acceleration_n[turning, :2], axis=1)
    np.testing.assert_allclose(centripetal, np.abs(speed * yaw_rate)[turning], rtol=0.03, atol=0.05)
    tilt_of_f = np.degrees(
        np.arccos(truth.specific_force_b[:, 2] / np.linalg.norm(truth.specific_force_b, axis=1))
    )
    near_g = np.abs(np.linalg.norm(truth.specific_force_b, axis=1) - G) < 0.5
    inclination = np.degrees(np.asarray(quat.inclination(jnp.asarray(truth.q), "z")))
    assert (tilt_of_f[near_g] - inclination[near_g]).max() > 10.0
    assert inclination.max() < 3.0  # a car's roll and pitch on its suspension
    assert np.abs(record.accel - truth.specific_force_b).max() < 1e-9
