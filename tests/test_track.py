"""``jaxins track`` on records in free motion (simulated with truth): the attitude's σ holds
the error over seeds and motions (not only small), the smoother is no worse than the filter,
the position is withheld where it is not observable, and the command line's outputs and bad
input."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import subprocess
import sys
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _scripts import run_cli

import jaxins
from jaxins import quaternion as quat
from jaxins import rest_noise as rn
from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.records import write_record
from jaxins.tracking import TrackSettings, _rpy_with_sigma, track

ROOT = Path(__file__).resolve().parents[1]
MOTIONS = {
    "300 deg/s, 1 g": sim.MotionConfig(duration_s=40.0, rest_s=6.0),
    "500 deg/s, 2 g": sim.MotionConfig(
        duration_s=40.0, rest_s=6.0, peak_rate_deg_s=500.0, peak_acceleration_g=2.0
    ),
    "100 deg/s, 0.5 g": sim.MotionConfig(
        duration_s=40.0, rest_s=6.0, peak_rate_deg_s=100.0, peak_acceleration_g=0.5
    ),
}
#: a MEMS unit with gyro scale-factor errors of 0.2-0.4 % (what the track's gyro allowance
#: is for)
SENSOR = sim.SensorConfig(
    imu_rate_hz=100.0,
    gyro_range_deg_s=2000.0,
    accel_range_g=16.0,
    gyro_scale_error=(0.003, -0.002, 0.004),
)


def _errors(result, truth):
    cols = result.trajectory
    incl = np.degrees(np.asarray(quat.inclination(truth.q, "z")))
    yaw_true = np.unwrap(
        np.asarray(_rpy_with_sigma()(truth.q, np.zeros((truth.q.shape[0], 3, 3)))[0])[:, 2]
    )
    yaw_true = np.degrees(yaw_true - yaw_true[0])
    yaw = cols["yaw_deg"] - cols["yaw_deg"][0]
    # unwrapped separately, the two yaws may part by a turn where the tilt passes 90°
    yaw_error = (yaw - yaw_true + 180.0) % 360.0 - 180.0
    return (
        (cols["inclination_deg"] - incl, cols["inclination_deg_sigma"]),
        (yaw_error, np.maximum(cols["yaw_deg_sigma"], 1e-12)),
    )


def tracked_motions(seeds: int, *settings: TrackSettings) -> dict:
    """Each of :data:`MOTIONS` simulated with ``range(seeds)``: ``{(motion, seed): (truth,
    track with settings[0], track with settings[1], ...)}``."""
    out = {}
    for name, motion in MOTIONS.items():
        for seed in range(seeds):
            record, truth = sim.simulate_motion(seed, motion, SENSOR)
            out[name, seed] = (truth, *(track(record, s) for s in settings))
    return out


@pytest.fixture(scope="module")
def runs():
    return tracked_motions(3, TrackSettings(smooth=False), TrackSettings())


def test_a_track_compiles_nothing_for_a_record_of_a_length_tracked_before(runs, compilations):
    """Tracked after the 3 × 3 motions of :func:`runs` (every pass compiled for their
    length), a new motion of that length compiles nothing, smoothed or forward: the passes
    that judge the gravity readings ran their filter's scan outside any compiled program,
    compiling it anew on every call (2.2 s of a warm 40 s track's 2.3)."""
    record, _ = sim.simulate_motion(11, MOTIONS["300 deg/s, 1 g"], SENSOR)
    for settings in (TrackSettings(smooth=False), TrackSettings()):
        with compilations() as compiled:
            track(record, settings)
        assert compiled == [], settings


def test_attitude_sigma_holds_the_error_over_seeds_and_motions(runs):
    """Over 3 motions × 3 seeds (rotations to 500 °/s, accelerations to 2 g, 100 Hz, gyro
    scale errors of 0.2-0.4 %), the smoothed attitude against the truth.  Measured: the
    inclination within 2σ at every sample of every run (max |z| 0.75), its σ 2.6 to 14 times
    its RMS error (median 5.6); the heading within 2σ at every sample (max |z| 0.9), its σ
    3.9 to 13 times its RMS error (median 7.2).  Conservative: the gyro allowance (3 times
    the rest noise, and a 0.3 % scale noise correlated over 1 s) is sized for real units; on
    the BROAD trials the same defaults leave the tilt's RMS error at 0.16 to 0.79 of its σ."""
    for quantity, largest, ratio_bound in ((0, 2.5, 10.0), (1, 3.5, 10.0)):
        z_all, ratio = [], []
        for truth, _, smoothed in runs.values():
            e, sd = _errors(smoothed, truth)[quantity]
            z_all.append(e / sd)
            ratio.append(np.sqrt(np.mean(sd**2)) / np.sqrt(np.mean(e**2)))
        z = np.concatenate(z_all)
        assert np.mean(np.abs(z) < 2) >= 0.99, quantity
        assert np.abs(z).max() < largest, quantity
        assert np.median(ratio) < ratio_bound, (quantity, ratio)  # honest, not merely large


def test_smoother_no_worse_than_the_filter_on_average(runs):
    filt, smooth = [], []
    for truth, forward, smoothed in runs.values():
        filt.append(np.sqrt(np.mean(_errors(forward, truth)[0][0] ** 2)))
        smooth.append(np.sqrt(np.mean(_errors(smoothed, truth)[0][0] ** 2)))
    assert np.mean(smooth) <= np.mean(filt)


def test_the_top_level_track_takes_the_settings_as_keywords(runs):
    """``jaxins.track(record, smooth=False)`` is ``track(record, TrackSettings(smooth=False))``
    (the same numbers); keywords replace the fields of given settings; a name that is not a
    field is refused before anything runs."""
    record, _ = sim.simulate_motion(0, MOTIONS["300 deg/s, 1 g"], SENSOR)
    by_keyword = jaxins.track(record, smooth=False)
    assert by_keyword.settings == TrackSettings(smooth=False)
    forward = runs["300 deg/s, 1 g", 0][1]
    for name in ("inclination_deg", "inclination_deg_sigma", "yaw_deg"):
        np.testing.assert_array_equal(by_keyword.trajectory[name], forward.trajectory[name])
    assert jaxins.TrackSettings is TrackSettings and jaxins.track is track
    with pytest.raises(TypeError, match=r"unknown option.*smoothed.*fields of TrackSettings"):
        jaxins.track(record, smoothed=False)
    with pytest.raises(TypeError, match="must be a TrackSettings"):
        jaxins.track(record, {"smooth": False})
    with pytest.raises(ValueError, match="gravity gate must be positive"):
        jaxins.track(record, TrackSettings(smooth=False), gravity_gate=0.0)


#: drives as long as :data:`MOTIONS` (so that the filters compiled for those serve): one turn
DRIVE = sim.DriveConfig(
    rest_s=6.0,
    turns=1,
    speed_m_s=(10.0, 15.0),
    straight_s=(2.0, 3.0),
    turn_deg=(90.0, 120.0),
    yaw_rate_rad_s=(0.2, 0.3),
    duration_s=40.0,
)


@pytest.fixture(scope="module")
def drives():
    """Two simulated drives (:data:`DRIVE`; the second with 0.3 m/s² of vibration while
    moving), each tracked with the defaults, smoothed and forward, and smoothed without the
    gate on sustained accelerations."""
    out = {}
    for seed in (0, 2):
        drive = dataclasses.replace(DRIVE, vibration_m_s2=0.15 * seed)
        record, truth = sim.simulate_drive(seed, drive, SENSOR)
        assert record.n == 4001 and truth.motion_end < 37.0  # ends at rest
        out[seed] = (
            truth,
            track(record),
            track(record, smooth=False),
            track(record, sustained_gate=math.inf),
        )
    return out


def _inclination_z(result, truth):
    incl = np.degrees(np.asarray(quat.inclination(truth.q, "z")))
    cols = result.trajectory
    return (cols["inclination_deg"] - incl) / cols["inclination_deg_sigma"]


def test_a_vehicle_s_steady_acceleration_is_not_read_as_gravity(drives):
    """A car speeding up, turning at 0.2–0.3 rad/s and braking: its accelerations last
    seconds at a low rate, and the gates of ``|f|`` and ``|ω|`` let them through.  Read as
    gravity (smoothed), 88 % and 41 % of the samples were beyond 2σ of the inclination (max
    |z| 5.8 and 4.1); without them it is within 3σ at every sample (measured: max |z| 0.2),
    forward and smoothed, and a note says how many readings were left out."""
    for truth, smoothed, forward, ungated in drives.values():
        for result in (smoothed, forward):
            assert np.abs(_inclination_z(result, truth)).max() < 3.0
        assert any("accelerated steadily" in note for note in smoothed.notes)
        assert np.mean(np.abs(_inclination_z(ungated, truth)) > 2.0) > 0.25
        assert not any("accelerated steadily" in note for note in ungated.notes)


def test_levels_tuned_on_a_drive_do_not_drag_the_passes_that_judge_its_readings(drives):
    """Levels as ``jaxins tune --track`` fits them on a drive (one gravity reading's σ about
    0.09 m/s², from the readings the gate kept: the accelerometer's noise and the cruise; a
    gyro-bias walk of 0.003-0.009 rad/s/√s): the passes that judge the readings run the
    defaults' motion allowance, the final pass the given levels.  When the judging passes ran
    the given levels, drives tracked with their own tuned levels came out 2.3-15° off, at up
    to 25σ (``experiments/drives.py``'s drives); here within 3σ at every sample, but a note
    says that a σ below the gate is a risk."""
    levels = {"accel_sigma": 0.09, "gyro_bias_walk": 0.005}
    for truth, smoothed, *_ in drives.values():
        tuned = track(smoothed.record, attitude=levels)
        given, default = (
            np.asarray(r.problem.levels.attitude.accel_sigma) for r in (tuned, smoothed)
        )
        assert np.all(given < 0.1 * default)  # the final pass ran the given levels
        assert np.abs(_inclination_z(tuned, truth)).max() < 3.0
        assert any("accelerated steadily" in note for note in tuned.notes)
        # the gate cannot refuse a steady acceleration below itself: a σ given below it
        # is said to be a risk (one of twelve drives with its own tuned levels: 7.6σ)
        assert any("below the gate on steady accelerations" in note for note in tuned.notes)
    assert not any("below the gate" in note for note in smoothed.notes)


def test_a_rest_is_cut_where_its_force_turns_and_a_steady_acceleration_is_no_rest():
    """10 s still, then 8 s speeding up at 2 m/s² along body x with no rotation: the rest
    detector's ``| |f| - g |`` test (0.2 m/s² here) takes all 18 s for one rest.  The force
    turns by 11.5° at the start of the acceleration, where :func:`steady_pieces` cuts it;
    turned by the attitude before it, the second piece is 2 m/s² from gravity
    (:func:`accelerating_pieces`) and the first is not."""
    from jaxins.record import ImuRecord
    from jaxins.rest import noise_scaled_rest
    from jaxins.tracking import accelerating_pieces, steady_pieces

    rate, g = 100.0, 9.80665
    t = np.arange(0.0, 18.0, 1.0 / rate)
    ramp = np.clip(t - 10.0, 0.0, 0.3) / 0.3  # the acceleration sets in over 0.3 s
    rng = np.random.default_rng(0)
    accel = np.stack([2.0 * ramp, np.zeros_like(t), np.full_like(t, g)], -1)
    accel += 0.02 * rng.standard_normal(accel.shape)
    gyro = 0.002 * rng.standard_normal(accel.shape)
    record = ImuRecord(t=t, gyro=gyro, accel=accel)
    rest = noise_scaled_rest(t, gyro, accel, g=g)
    assert rest.all()
    pieces = steady_pieces(record, (0, record.n), 0.5)
    assert len(pieces) >= 2 and pieces[0][0] == 0
    assert 9.5 <= t[pieces[0][1]] <= 10.3
    level = np.tile([1.0, 0.0, 0.0, 0.0], (record.n, 1))
    flagged = accelerating_pieces(record, pieces[1:], level, 0.5, g=g)
    assert not flagged[: pieces[0][1]].any() and flagged[t > 10.5].all()


def test_sustained_rows_flag_a_steady_acceleration_not_an_oscillation():
    """The navigation-frame acceleration averaged over 4 s before or after each sample: a
    block of 2 m/s² for 6 s is flagged throughout, and from 3 s before it to 3 s after (where
    a side's average passes 0.5 m/s²); a 1 Hz swing of 3 m/s² (a hand's) is not, nor the
    block where the body turns faster than the rate limit."""
    from jaxins.tracking import sustained_rows

    t = np.arange(0.0, 30.0, 0.01)
    block = ((t >= 10.0) & (t < 16.0)).astype(float)
    a_n = np.stack([2.0 * block, np.zeros_like(t), np.zeros_like(t)], -1)
    flagged = sustained_rows(t, a_n, 4.0, 0.5)
    assert flagged[(t >= 7.1) & (t < 18.9)].all()
    assert not flagged[t < 6.9].any() and not flagged[t > 19.1].any()
    swing = np.stack([3.0 * np.sin(2 * np.pi * t), np.zeros_like(t), np.zeros_like(t)], -1)
    assert not sustained_rows(t, swing, 4.0, 0.5).any()
    # the same block while the body turns at 1 rad/s: not a vehicle's (and where a first
    # pass's own tilt error grows), left to the other gates
    fast = np.ones_like(t)
    assert not sustained_rows(t, a_n, 4.0, 0.5, rate=fast, max_rate=0.5).any()
    assert sustained_rows(t, a_n, 4.0, 0.5, rate=0.3 * fast, max_rate=0.5).sum() == flagged.sum()


def test_position_withheld_without_aids_and_noted(runs):
    """A free motion of 28 s between two rests: the horizontal position drifts with the
    attitude's error, which the open-loop translation block holds only as an allowance
    (``accel_scale_noise``), so it is not reported and a note says why."""
    _, _, result = runs["300 deg/s, 1 g", 0]
    assert result.aids == ("gravity", "zupt") and not result.position
    summary = result.summary()
    assert "final_position_m" not in summary and "x" not in result.trajectory
    assert any("horizontal position is not reported" in n for n in result.notes)
    # what the translation block would have claimed: 8.4 m off after 28 s, with a σ of
    # 5.3–5.8 m per axis from the allowance (0.34 m without it, for an error of 1.27 m then)
    x = result.core.translation_x
    claimed = np.sqrt(result.core.translation_variance[-1, :3])
    error = np.linalg.norm(x[-1, :3] - x[0, :3])
    assert error < 3.37 * np.sqrt(np.mean(claimed**2))  # the 99 % radius in 3-D
    assert error > 1.0  # a real drift, which the note withholds


def test_gravity_is_read_only_where_the_body_is_still(runs):
    """Gravity is read at every rest sample and, in the motion, only where |ω| stays below
    the quasi-static rate; each reading's σ is scaled by √(τ f_s), so that τ seconds of
    readings count as one."""
    truth, _, result = runs["100 deg/s, 0.5 g", 0]
    s = result.settings
    rows = np.asarray(result.problem.inputs.gravity_rows)
    moving = (truth.t > truth.motion_start) & (truth.t < truth.motion_end)
    assert rows[result.rest].all()
    fast = np.linalg.norm(result.record.gyro, axis=1) > s.quasi_static_rate
    assert not (rows & fast & ~result.rest).any() and (rows & ~result.rest).any()
    assert result.rest[~moving].mean() > 0.9 and not result.rest[moving][50:-50].any()
    measured = rn.measure_noise(
        result.record.gyro, result.record.accel, np.full(result.record.n, np.nan), result.rest
    )
    R = np.asarray(result.problem.attitude.measurements[0].R)
    expected = (measured["accel"] ** 2 + s.accel_motion_sigma**2) * s.gravity_correlation * 100.0
    assert np.allclose(np.diag(R), expected, rtol=1e-9)


# ------------------------------------------------------------------------------------------
# the command line


@pytest.fixture(scope="module")
def motion_csv(tmp_path_factory):
    record, truth = sim.simulate_motion(7, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    path = tmp_path_factory.mktemp("track") / "motion.csv"
    write_record(path, record)
    return path, truth


def test_cli_writes_track_csv_result_json_and_figure(motion_csv, tmp_path, capsys):
    path, truth = motion_csv
    code = main(["track", str(path), "--out", str(tmp_path), "--json"])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(captured.out)
    assert doc == json.loads((tmp_path / "result.json").read_text())
    assert doc["aids"] == ["gravity", "zupt"] and doc["rest_intervals"] == 2
    # gravity readings in motion are counted as correlated: no χ² verdict on their NIS
    assert doc["nis"]["gravity"]["consistent"] is None
    assert doc["nis"]["zupt"]["consistent"] in (True, False)
    final = doc["final"]["inclination_deg"]
    assert abs(final - truth.final_inclination_deg) < 3 * doc["final_sigma"]["inclination_deg"]
    header = (tmp_path / "track.csv").read_text().splitlines()[0].split(",")
    for column in ("t", "q0", "q3", "inclination_deg", "roll_deg_sigma", "yaw_deg"):
        assert column in header
    assert (tmp_path / "track.png").stat().st_size > 10_000
    assert "note: the horizontal position is not reported" in captured.err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--depth"], "--depth needs a depth channel"),
        (["--rest-window", "-1"], "rest window must be positive"),
        (["--gravity-gate", "0"], "gravity gate must be positive"),
        (["--gyro-motion-factor", "nan"], "--gyro-motion-factor must be a number"),
        (["--accel-scale-noise", "-1"], "accelerometer's scale noise must be a number >= 0"),
        (["--sustained-window", "0"], "sustained window must be positive"),
        (["--mag", "--mag-gate", "0"], "mag gate must be positive"),
    ],
)
def test_cli_bad_input_is_one_sentence(motion_csv, tmp_path, capsys, extra, message):
    path, _ = motion_csv
    code = main(["track", str(path), "--out", str(tmp_path), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1] and "Traceback" not in "\n".join(err)


def test_cli_no_rest_with_zupt_is_refused(tmp_path, capsys):
    record, _ = sim.simulate_motion(2, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    moving = record.window(8.0, 30.0)
    path = tmp_path / "moving.csv"
    write_record(path, moving)
    assert main(["track", str(path), "--zupt", "--out", str(tmp_path)]) == 2
    assert "--zupt needs rests" in capsys.readouterr().err
    assert main(["track", str(path), "--out", str(tmp_path), "--no-figures"]) == 0
    assert "the record has no rest" in capsys.readouterr().err


def test_cli_magnetometer_refusals(tmp_path, capsys):
    """``--mag`` on a record without magnetometer columns, and on one whose magnetometer
    reads nothing: one sentence and exit 2 each."""
    record, _ = sim.simulate_motion(3, MOTIONS["100 deg/s, 0.5 g"], SENSOR)
    bare = tmp_path / "bare.csv"
    write_record(bare, dataclasses.replace(record, mag=None))
    assert main(["track", str(bare), "--mag", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--mag needs magnetometer columns" in err[-1] and "Traceback" not in "\n".join(err)
    dead = tmp_path / "dead.csv"
    write_record(dead, dataclasses.replace(record, mag=np.zeros_like(record.mag)))
    assert main(["track", str(dead), "--mag", "--out", str(tmp_path)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "magnetometer" in err[-1] and "Traceback" not in "\n".join(err)


def test_heading_update_moves_the_heading_never_the_tilt():
    """One :class:`~jaxins.attitude.HeadingMeasurement` update from an exact reading, with
    the estimate 5° off in heading and 2° off in tilt: the heading moves towards the truth,
    the inclination and the biases stay; ``H`` is the innovation's derivative (finite
    differences along a turn about the vertical)."""
    from jaxins import attitude as att
    from jaxins import ekf

    def turn(axis, deg):
        half = math.radians(deg) / 2
        return jnp.concatenate([jnp.array([math.cos(half)]), math.sin(half) * jnp.array(axis)])

    q_true = quat.multiply(turn([0, 0, 1], 30.0), att.level_quaternion(jnp.array([2.0, -1.0, 9.5])))
    q_est = quat.multiply(turn([1, 0, 0], 2.0), quat.multiply(turn([0, 0, 1], 5.0), q_true))
    theta = att.MagnetometerTheta(field_n=jnp.array([20.0, 0.0, -43.0]), max_deviation=5.0)
    z = quat.rotate_inverse(q_true, theta.field_n)
    model = att.HeadingMeasurement()
    x = jnp.concatenate([q_est, jnp.full(6, 1e-3)])
    _, H = model.innovation(z, x, None, theta)

    def along(eps):
        return model.innovation(
            z, x.at[:4].set(quat.multiply(turn([0, 0, 1], eps), q_est)), None, theta
        )[0][0]

    dnu = (along(1e-4) - along(-1e-4)) / math.radians(2e-4)
    dq = quat.multiply(turn([0, 0, 1], 1e-4), q_est) - quat.multiply(turn([0, 0, 1], -1e-4), q_est)
    assert float(-(H[0, :4] @ dq) / math.radians(2e-4)) == pytest.approx(float(dnu), rel=1e-5)
    P = jnp.eye(10) * 1e-3
    mp = ekf.MeasurementParams(R=jnp.eye(1) * 1e-4, theta=theta)
    x_new, P_new, info = ekf.update(model, x, P, z, None, mp)
    assert bool(info.accepted)
    q_new = x_new[:4] / jnp.linalg.norm(x_new[:4])
    assert float(quat.inclination(q_new, "z")) == pytest.approx(
        float(quat.inclination(q_est, "z")), abs=1e-12
    )
    assert np.allclose(x_new[4:], x[4:])
    before = quat.multiply(q_est, quat.conjugate(q_true))
    after = quat.multiply(q_new, quat.conjugate(q_true))
    assert abs(2 * math.atan2(after[3], after[0])) < abs(2 * math.atan2(before[3], before[0]))
    assert np.all(np.linalg.eigvalsh(np.asarray(P_new)) > -1e-15)


@pytest.fixture(scope="module")
def disturbed():
    """Each motion, two seeds, with a 15 µT disturbance of the field over the middle third
    of the motion; tracked without and with ``--mag``."""
    out = {}
    for name, motion in MOTIONS.items():
        bent = dataclasses.replace(motion, mag_disturbance_ut=15.0)
        for seed in range(2):
            record, truth = sim.simulate_motion(seed, bent, SENSOR)
            out[name, seed] = (
                truth,
                track(record),
                track(record, TrackSettings(magnetometer=True)),
            )
    return out


def test_magnetometer_heading_within_three_sigma_through_a_disturbance(disturbed):
    """With the magnetometer as a heading aid and a 15 µT disturbance: the heading within
    3σ at every sample (measured: max |z| 2.7), the inclination too, the disturbed readings
    left out and noted,
    and the inclination's RMS error within 1.35 times its value without the magnetometer
    (measured 0.92 to 1.30: the update never moves the tilt, but a heading dragged by the
    disturbance's first, ungated moments changes what the smoother makes of the rest)."""
    for (name, seed), (truth, plain, mag) in disturbed.items():
        assert mag.aids[:2] == ("gravity", "heading")
        (e6, _), _ = _errors(plain, truth)
        (e9, s9), (h9, hs9) = _errors(mag, truth)
        assert np.abs(h9 / hs9).max() < 3.0, (name, seed)
        assert np.abs(e9 / s9).max() < 3.0, (name, seed)
        rms6, rms9 = np.sqrt(np.mean(e6**2)), np.sqrt(np.mean(e9**2))
        assert rms9 <= 1.35 * rms6 + 0.02, (name, seed, rms6, rms9)
        assert any("magnetometer was not used" in n for n in mag.notes), (name, seed)


def test_help_imports_no_jax():
    """``jaxins --help`` and ``jaxins track --help`` build every parser without importing
    JAX (so they answer in about 0.2 s instead of 2 s)."""
    code = (
        "import sys, jaxins.cli as c; p = c.build_parser(); "
        "print('jax' in sys.modules, 'scipy.stats' in sys.modules)"
    )
    done = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, env=os.environ
    )
    assert done.stdout.strip() == "False False", done.stderr


def test_rpy_sigma_matches_finite_differences():
    """The roll/pitch/yaw σ of the delta method (from the rotation error's covariance)
    against central differences on the quaternion's covariance."""
    q = np.asarray(quat.normalize(np.array([0.9, 0.2, -0.3, 0.25])))
    rotation_P = np.array([[4e-5, 1e-5, 0.0], [1e-5, 8e-5, -2e-5], [0.0, -2e-5, 1.2e-4]])
    angles, sigma = (np.asarray(a) for a in _rpy_with_sigma()(q[None], rotation_P[None]))
    P = np.asarray(quat.quaternion_covariance(q, rotation_P))
    h = 1e-7
    J = np.zeros((3, 4))
    for i in range(4):
        d = np.zeros(4)
        d[i] = h
        f = _rpy_with_sigma()
        J[:, i] = (
            np.asarray(f((q + d)[None], rotation_P[None])[0])[0]
            - np.asarray(f((q - d)[None], rotation_P[None])[0])[0]
        ) / (2 * h)
    np.testing.assert_allclose(sigma[0], np.sqrt(np.diagonal(J @ P @ J.T)), rtol=1e-6)
    assert jax.numpy.isfinite(angles).all()


def _check_figure(fig):
    assert fig.get_suptitle().startswith("Track: ")
    for ax in fig.get_axes():
        assert ax.get_title() and ax.get_xlabel() and ax.get_ylabel(), ax
        assert "(" in ax.get_ylabel(), ax.get_ylabel()  # a unit


def test_figures_have_titles_labelled_axes_and_a_rest_legend(runs):
    """The track figure, with the position withheld (2 panels) and reported (6 panels: a
    2 s motion between rests, where zero-velocity updates bound the drift)."""
    from jaxins.tracking_plots import track_figure

    _, _, withheld = runs["100 deg/s, 0.5 g", 0]
    fig = track_figure(withheld)
    assert len(fig.get_axes()) == 2
    _check_figure(fig)
    names = {t.get_text() for t in fig.get_axes()[0].get_legend().get_texts()}
    assert {"rest", "inclination"} <= names
    short = sim.MotionConfig(duration_s=14.0, rest_s=6.0, ramp_s=0.5, peak_rate_deg_s=100.0)
    record, _ = sim.simulate_motion(1, short, SENSOR)
    result = track(record)
    assert result.position
    fig = track_figure(result)
    assert len(fig.get_axes()) == 6
    _check_figure(fig)
    # where it is reported, the end point holds the truth (back at the start) within 3σ
    summary = result.summary()
    for value, sd in zip(
        summary["final_position_m"], summary["final_position_sigma_m"], strict=True
    ):
        assert abs(value) < 3 * sd + 1e-3


def test_float32_track_matches_float64_or_refuses(motion_csv, tmp_path, capsys):
    """``JAXINS_X64=0 jaxins track --mag`` (float32 throughout) on a simulated motion:
    healthy and within 0.05° of float64 in the final inclination and yaw (measured 5e-7° and
    3e-5°), or one sentence."""
    path, _ = motion_csv
    argv = ["track", str(path), "--mag", "--json", "--no-figures", "--out"]
    done = run_cli(*argv, str(tmp_path / "f32"), JAXINS_X64="0")
    # float64 in this process (its programs compiled for the other motions of this length)
    assert main([*argv, str(tmp_path / "f64")]) == 0
    f64 = json.loads(capsys.readouterr().out)
    if done.returncode == 0:
        f32 = json.loads(done.stdout)
        for key in ("inclination_deg", "yaw_deg"):
            a, b = f32["final"][key], f64["final"][key]
            assert abs(a - b) < 0.05, (key, a, b)
    else:
        err = done.stderr.strip().splitlines()
        assert done.returncode == 2 and "float64" in err[-1]


def test_a_magnetometer_sampled_on_every_other_row_aids_the_heading():
    """A magnetometer slower than the IMU leaves its cells empty between readings: the
    reference field is the mean of the readings at the levelling rows, not of the empty
    cells (which made it NaN, so that every heading update was refused, silently). With
    every other row empty the heading update takes the other half, and the heading stays
    within 3σ at every sample."""
    record, truth = sim.simulate_motion(0, MOTIONS["300 deg/s, 1 g"], SENSOR)
    mag = np.array(record.mag, dtype=float)
    mag[1::2] = np.nan
    sparse = track(dataclasses.replace(record, mag=mag), magnetometer=True, smooth=False)
    assert sparse.aids[:2] == ("gravity", "heading")
    offered = int(np.isfinite(np.asarray(sparse.problem.inputs.mag)).all(axis=1).sum())
    assert record.n // 2 - offered < 0.05 * record.n
    assert sparse.nis["heading"].count > 0.95 * offered
    _, (h, hs) = _errors(sparse, truth)
    assert np.abs(h / hs).max() < 3.0


def test_a_gyro_bias_that_wanders_is_read_from_long_rests():
    """Two rests of 140 s around a 20 s motion, the gyro's biases wandering at
    0.01 °/s/√s: the walk is read from the rests (their Allan variance at 8 to 64 s, where a
    body's sway has averaged out), within 25 % of the truth, and the inclination stays within
    3σ at every sample. With the declared walk alone the tilt drifted at the first rest, that
    rest's gravity was taken for a steady acceleration, and the inclination ended 34° off
    with a σ of 3.6° (seed 0)."""
    sensor = dataclasses.replace(SENSOR, gyro_bias_rw_deg_s_sqrt_s=0.01)
    motion = sim.MotionConfig(duration_s=300.0, rest_s=140.0)
    for seed in range(2):
        record, truth = sim.simulate_motion(seed, motion, sensor)
        result = track(record)
        walk = np.asarray(result.problem.levels.attitude.gyro_bias_walk)
        assert np.allclose(walk, math.radians(0.01), rtol=0.25), (seed, walk)
        (e, s), _ = _errors(result, truth)
        assert np.abs(e / s).max() < 3.0, (seed, np.abs(e / s).max())


def test_a_gyro_read_in_the_wrong_unit_is_refused(tmp_path, capsys):
    """A motion's gyro, in rad/s, read with ``--gyro-units deg/s`` turns 57 times too
    little: the gyros no longer carry the gravity direction from the first rest to the last
    (:func:`jaxins.consistency.check_rests`; 129° against 15° allowed here), and the record
    is refused with one sentence naming the option (an independent hand-held record tracked
    so came out 35° RMS off in inclination, up to 45σ); ``--accept-inconsistent`` tracks it
    with a note. Read right, the check passes: the other tests track these motions."""
    record, _ = sim.simulate_motion(0, MOTIONS["300 deg/s, 1 g"], SENSOR)
    path = tmp_path / "motion.csv"
    write_record(path, record)
    argv = ["track", str(path), "--gyro-units", "deg/s", "--no-figures", "--out", str(tmp_path)]
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "--gyro-units deg/s" in err[-1] and "57 times" in err[-1]
    assert "Traceback" not in "\n".join(err)
    assert main([*argv, "--accept-inconsistent"]) == 0
    assert "channels contradict each other" in capsys.readouterr().err
