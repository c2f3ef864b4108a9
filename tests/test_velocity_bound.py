"""The attitude block's velocity and its bound (``jaxins track --velocity-bound``): the
13-state dynamics against their definition, the velocity's noise, the filter and smoother on
simulated motion with truth (σ honest, the tilt's error smaller than without the bound), the
note where the bound does not hold, and the refusals."""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest
from _scripts import run_cli
from test_track import MOTIONS, SENSOR, _errors, tracked_motions

from jaxins import attitude as att
from jaxins import quaternion as quat
from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.records import write_record
from jaxins.tracking import TrackSettings, track

A = att.ATTITUDE_STATE
G = att.STANDARD_GRAVITY


def _state(q, gyro_bias=(0.0, 0.0, 0.0), accel_bias=(0.0, 0.0, 0.0), v=(0.0, 0.0, 0.0)):
    return jnp.concatenate(
        [jnp.asarray(q, float), *(jnp.asarray(b, float) for b in (gyro_bias, accel_bias, v))]
    )


def test_velocity_derivative_is_the_navigation_acceleration():
    """``v̇ = R(q) (f - b_a) - g e_z``: zero for a tilted body at rest (its accelerometer
    reads gravity plus its bias), and the navigation-frame acceleration otherwise; the
    quaternion's derivative is the 10-state block's."""
    dyn = att.AttitudeDynamics()
    theta = att.AttitudeTheta(g=G)
    q = att.level_quaternion(jnp.array([1.5, -2.0, 9.4]), heading=0.7)
    bias = jnp.array([0.05, -0.02, 0.03])
    still = quat.rotate_inverse(q, jnp.array([0.0, 0.0, G])) + bias
    gyro = jnp.array([0.3, -0.1, 0.2])
    x = _state(q, (0.01, 0.0, -0.01), bias, (0.4, -0.2, 0.1))
    xdot = dyn.f(x, jnp.concatenate([gyro, still]), 0.0, theta)
    assert np.allclose(xdot[A.velocity], 0.0, atol=1e-12)
    ten = dyn.f(x[:10], gyro, 0.0, theta)
    assert np.allclose(xdot[:10], ten, atol=0)
    a_n = jnp.array([2.0, -1.0, 0.5])
    moving = quat.rotate_inverse(q, a_n + jnp.array([0.0, 0.0, G])) + bias
    xdot = dyn.f(x, jnp.concatenate([gyro, moving]), 0.0, theta)
    assert np.allclose(xdot[A.velocity], a_n, atol=1e-12)
    assert dyn.coupled_states(13) == 13 and dyn.coupled_states(10) == 4
    # the velocity reads the accelerometer bias; the 10-state quaternion rows do not
    assert dyn.coupled_columns(13) == 13 and dyn.coupled_columns(10) == 7
    eps = 1e-3 * jnp.zeros(13).at[A.accel_bias].set(1.0)
    assert np.allclose(dyn.f(x[:10] + eps[:10], gyro, 0.0, theta), dyn.f(x[:10], gyro, 0.0, theta))


def test_velocity_noise_grows_with_the_specific_force():
    """The velocity's block of ``G Q Gᵀ`` is its white noise plus ``(k_a |f|)²``, per axis;
    the quaternion's and the biases' blocks are the 10-state block's."""
    dyn = att.AttitudeDynamics()
    q = att.level_quaternion(jnp.array([0.5, 0.2, 9.7]))
    x = _state(q)
    Q = jnp.diag(jnp.array([1e-6] * 3 + [1e-10] * 3 + [1e-9] * 3 + [4e-4] * 3))
    f = jnp.array([3.0, -4.0, 12.0])  # |f| = 13
    theta = att.AttitudeTheta(gyro_scale_noise=0.003, accel_scale_noise=0.01)
    u = jnp.concatenate([jnp.array([1.0, 0.0, 0.0]), f])
    GQG = dyn.noise_covariance(x, u, 0.0, theta, Q)
    assert np.allclose(np.diag(GQG)[A.velocity], 4e-4 + (0.01 * 13.0) ** 2, rtol=1e-12)
    ten = dyn.noise_covariance(x[:10], u[:3], 0.0, theta, Q[:9, :9])
    assert np.allclose(GQG[:10, :10], ten, atol=1e-18)
    G_full = dyn.noise_input(x, u, 0.0, theta)
    Q_grown = Q.at[9:, 9:].add((0.01 * 13.0) ** 2 * jnp.eye(3))
    Q_grown = Q_grown.at[:3, :3].add((0.003 * 1.0) ** 2 * jnp.eye(3))
    assert np.allclose(GQG, G_full @ Q_grown @ G_full.T, atol=1e-18)


def test_velocity_needs_the_accelerometer_biases():
    q = att.level_quaternion(jnp.array([0.0, 0.0, G]))
    with pytest.raises(ValueError, match="needs its accelerometer-bias states"):
        att.attitude_params(q0=q, velocity=True, velocity_bound=1.0)
    with pytest.raises(ValueError, match="needs the accelerometer-bias states"):
        TrackSettings(velocity_bound=1.0, accel_bias_states=False)
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="velocity bound must be a positive number"):
            TrackSettings(velocity_bound=bad)


@pytest.fixture(scope="module")
def bounded():
    return tracked_motions(2, TrackSettings(), TrackSettings(velocity_bound=1.0))


def test_velocity_bound_holds_the_tilt_through_motion(bounded):
    """3 motions × 2 seeds (to 500 °/s and 2 g, velocities to 2.9 m/s), smoothed, with a
    bound of 1 m/s: the inclination within 2σ at every sample (measured max |z| 0.87), its
    σ 2.1 to 6.1 times its RMS error (honest, not merely large), and the RMS error 0.12 to
    0.21°, on average 0.38 times the error without the bound (0.12 to 0.72°)."""
    with_bound, without = [], []
    for truth, free, bound in bounded.values():
        e, sd = _errors(bound, truth)[0]
        assert np.abs(e / sd).max() < 2.0
        ratio = np.sqrt(np.mean(sd**2)) / np.sqrt(np.mean(e**2))
        assert 1.0 < ratio < 10.0, ratio
        with_bound.append(np.sqrt(np.mean(e**2)))
        without.append(np.sqrt(np.mean(_errors(free, truth)[0][0] ** 2)))
        assert bound.aids == ("gravity", "bound", "zupt")
        assert "bound" in bound.correlated and bound.nis_consistent("bound") is None
        assert not any("velocity bound may not hold" in n for n in bound.notes)
    assert np.mean(with_bound) < 0.6 * np.mean(without), (with_bound, without)


def test_forward_filter_and_smoother_agree_at_the_end(bounded):
    """The 13-state block runs through the same filter and smoother as the others: the
    smoothed state at the last sample is the forward filter's."""
    bound = bounded["300 deg/s, 1 g", 0][2]
    record = bound.record
    forward = track(record, TrackSettings(velocity_bound=1.0, smooth=False))
    assert np.allclose(forward.core.attitude_x[-1], bound.core.attitude_x[-1], atol=1e-9)
    assert forward.core.attitude_x.shape[1] == 13
    cols = bound.trajectory  # the bound's velocity in track.csv, with its σ
    assert np.allclose(cols["vy_nav"], bound.core.attitude_x[:, 11])
    assert (
        np.all(cols["vz_nav_sigma"] > 0)
        and "vx_nav" not in bounded["300 deg/s, 1 g", 0][1].trajectory
    )


def test_a_bound_the_motion_exceeds_is_noted():
    """With a bound of 0.1 m/s on a motion whose velocity is 0.6 m/s RMS (the estimate's
    0.41 m/s on its largest axis, more than twice the bound) the result says that the bound
    may not hold."""
    record, _ = sim.simulate_motion(0, MOTIONS["300 deg/s, 1 g"], SENSOR)
    result = track(record, TrackSettings(velocity_bound=0.1))
    assert any("velocity bound may not hold" in n for n in result.notes)


def test_float32_bound_matches_float64(tmp_path, capsys):
    """``JAXINS_X64=0 jaxins track --velocity-bound 1`` (float32 throughout): within 0.05° of
    float64 in the final inclination, or one sentence."""
    record, _ = sim.simulate_motion(1, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    path = tmp_path / "motion.csv"
    write_record(path, record)
    argv = ["track", str(path), "--velocity-bound", "1", "--json", "--no-figures", "--out"]
    done = run_cli(*argv, str(tmp_path / "f32"), JAXINS_X64="0")
    # float64 in this process (its programs compiled for the other motions of this length)
    assert main([*argv, str(tmp_path / "f64")]) == 0
    f64 = json.loads(capsys.readouterr().out)["final"]["inclination_deg"]
    if done.returncode == 0:
        f32 = json.loads(done.stdout)["final"]["inclination_deg"]
        assert abs(f32 - f64) < 0.05, (f32, f64)
    else:
        err = done.stderr.strip().splitlines()
        assert done.returncode == 2 and "float64" in err[-1]


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("-1", "velocity bound must be a positive number"),
        ("nan", "--velocity-bound must be a number"),
    ],
)
def test_cli_bad_velocity_bound_is_one_sentence(tmp_path, capsys, value, message):
    record, _ = sim.simulate_motion(3, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    path = tmp_path / "motion.csv"
    write_record(path, record)
    code = main(["track", str(path), "--out", str(tmp_path / "out"), "--velocity-bound", value])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1] and "Traceback" not in "\n".join(err)


def test_the_bound_is_not_tuned():
    from tuning import TuneSettings, tune

    record, _ = sim.simulate_motion(3, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    with pytest.raises(ValueError, match="velocity bound cannot be tuned"):
        tune(record, TuneSettings(block="attitude"), track=TrackSettings(velocity_bound=1.0))


def test_a_launch_refuses_the_bound():
    """A launch falls: ``jaxins reconstruct`` (and so ``tune`` and ``report``) refuse an
    attitude ``velocity_bound`` with one sentence."""
    from jaxins import reconstruct as rc

    record, _ = sim.simulate_motion(3, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    settings = rc.ReconstructSettings(attitude={"velocity_bound": 1.0})
    with pytest.raises(ValueError, match="a launch falls"):
        rc.prepare(record, settings)
