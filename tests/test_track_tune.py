"""``jaxins tune --track``: the noise levels of ``jaxins track``'s model tuned on any record
by the innovation likelihood, without the truth, and used by ``jaxins track --params``.

The likelihood runs the track's own problem (:func:`jaxins.tracking.track_problem`) in the
form whose innovations are nearly independent: gravity readings that the track counts as
correlated are read once per correlation time with one reading's σ.  The truth of simulated
motion records checks that the tuned levels keep the attitude's σ honest.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.records import write_record
from jaxins.tracking import TrackSettings, thinned_rows, track, track_problem
from tuning import TuneSettings, tune

MOTION = sim.MotionConfig(duration_s=40.0, rest_s=6.0)
SENSOR = sim.SensorConfig(
    imu_rate_hz=100.0,
    gyro_range_deg_s=2000.0,
    accel_range_g=16.0,
    gyro_scale_error=(0.003, -0.002, 0.004),
)


def test_thinned_rows_keep_the_first_reading_of_each_interval():
    t = np.arange(0.0, 10.0, 0.01)
    rows = (np.arange(t.size) % 7 != 0) & ((t < 3.2) | (t > 5.0))
    kept = thinned_rows(t, rows, 1.0)
    assert not np.any(kept & ~rows)
    windows = np.floor(t / 1.0).astype(int)
    # one per interval that has a row, and that one its first
    assert kept.sum() == np.unique(windows[rows]).size
    for w in np.unique(windows[rows]):
        assert np.flatnonzero(kept & (windows == w))[0] == np.flatnonzero(rows & (windows == w))[0]


@pytest.fixture(scope="module")
def motion():
    record, truth = sim.simulate_motion(3, MOTION, SENSOR)
    return record, truth


def test_likelihood_form_is_the_track_model_with_independent_readings(motion):
    """Same rests, zero-velocity updates and priors; the gravity readings in motion thinned
    to one per correlation time (1 s), each with one reading's σ: √(τ f_s) = 10 times
    smaller at 100 Hz."""
    record, _ = motion
    full, thin = track_problem(record), track_problem(record, independent=True)
    np.testing.assert_array_equal(full.zupt_rows, thin.zupt_rows)
    rows_full = np.asarray(full.problem.inputs.gravity_rows)
    rows_thin = np.asarray(thin.problem.inputs.gravity_rows)
    np.testing.assert_array_equal(rows_thin, thinned_rows(record.t, rows_full, 1.0))
    assert rows_thin.sum() <= math.ceil(record.t[-1] - record.t[0]) + 1
    ratio = full.problem.levels.attitude.accel_sigma / thin.problem.levels.attitude.accel_sigma
    assert ratio == pytest.approx(math.sqrt(record.sample_rate), rel=1e-9)
    np.testing.assert_allclose(full.problem.attitude.x0, thin.problem.attitude.x0)


@pytest.fixture(scope="module")
def tuned(motion):
    record, _ = motion
    return tune(record, TuneSettings(block="both"), track=TrackSettings())


def test_tuning_converges_and_improves_the_likelihood(tuned):
    assert tuned.track == TrackSettings()
    fit = tuned.attitude
    assert fit.agree and fit.hessian_pd
    assert fit.loglik_after > fit.loglik_before
    assert not any(fit.at_bound.values())
    # 28 s of free motion between the two rests: the track reports no position, and the
    # open-loop translation block's likelihood would take the attitude's error for
    # accelerometer noise (its fit ran to a bound and its starts disagreed), so it is left out
    assert tuned.translation is None


def test_translation_alone_is_refused_where_the_track_gives_no_position(motion):
    record, _ = motion
    with pytest.raises(ValueError, match="more than 3 s, the track's limit for a position"):
        tune(record, TuneSettings(block="translation"), track=TrackSettings())


def test_tuned_levels_keep_the_attitude_sigma_honest(motion, tuned):
    """Tracked with the levels tuned on the record itself, the smoothed inclination stays
    within 3σ of the truth at every sample and its σ is not inflated past 10 times its
    RMS error (it has to be believed, not only large)."""
    record, truth = motion
    from jaxins import quaternion as quat

    result = track(record, TrackSettings(attitude=tuned.attitude.values))
    cols = result.trajectory
    error = cols["inclination_deg"] - np.degrees(np.asarray(quat.inclination(truth.q, "z")))
    sigma = cols["inclination_deg_sigma"]
    assert np.all(np.abs(error) < 3 * sigma)
    assert np.sqrt(np.mean(sigma**2)) < 10 * np.sqrt(np.mean(error**2))
    # the tuned σ of one reading is scaled back for the track's full-rate readings
    used = result.problem.levels.attitude.accel_sigma
    assert used == pytest.approx(tuned.attitude.values["accel_sigma"] * 10.0, rel=1e-9)


@pytest.fixture(scope="module")
def motion_csv(motion, tmp_path_factory):
    record, _ = motion
    path = tmp_path_factory.mktemp("track-tune") / "motion.csv"
    write_record(path, record)
    return path


def test_cli_tune_track_then_track_params(motion_csv, tmp_path, capsys):
    params = tmp_path / "params.json"
    code = main(["tune", str(motion_csv), "--track", "--block", "attitude", "--out", str(params)])
    out = capsys.readouterr()
    assert code == 0, out.err
    doc = json.loads(params.read_text())
    assert doc["meta"]["settings"]["track"]["gravity_correlation"] == 1.0
    assert main(["track", str(motion_csv), "--params", str(params), "--json", "--no-figures",
                 "--out", str(tmp_path / "t")]) == 0  # fmt: skip
    out = capsys.readouterr()
    assert "tuned with other track settings" not in out.err
    levels = json.loads(out.out)["levels"]["attitude"]
    assert levels["accel_sigma"] == pytest.approx(10 * doc["attitude"]["accel_sigma"], rel=1e-9)
    # another model than the one tuned: said in one note
    assert main(["track", str(motion_csv), "--params", str(params), "--no-zupt", "--json",
                 "--no-figures", "--out", str(tmp_path / "u")]) == 0  # fmt: skip
    assert "tuned with other track settings (zupt None)" in capsys.readouterr().err
    # a launch command refuses the track's levels
    assert main(["reconstruct", str(motion_csv), "--params", str(params)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert "tuned on jaxins track's model" in err[-1] and "Traceback" not in "\n".join(err)


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--stances"], "--stances is an option of --track"),
        (["--no-zupt"], "--zupt/--no-zupt is an option of --track"),
        (["--track", "--gravity-in-motion"], "--gravity-in-motion is for launches"),
        (["--track", "--imu-lowpass", "20"], "--imu-lowpass is for launches"),
        (["--track", "--gyro-range", "500"], "--gyro-range is for launches"),
        (["--track", "--start", "defaults"], "--start defaults is for launches"),
        (["--track", "--stances"], "the stance model cannot be tuned"),
    ],
)
def test_cli_tune_track_bad_options_are_one_sentence(motion_csv, capsys, extra, message):
    code = main(["tune", str(motion_csv), *extra])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and message in err[-1] and "Traceback" not in "\n".join(err)


def test_a_record_without_rests_tunes_the_attitude_block_only(motion):
    """``block="both"`` (the default) on a record in motion throughout: no rests, no depth,
    so the translation block is left out, not refused; the gravity readings are thinned
    all the same."""
    record, _ = motion
    moving = record.window(8.0, 30.0)
    result = tune(moving, TuneSettings(block="both"), track=TrackSettings())
    assert result.translation is None and result.attitude is not None
    assert result.rest_samples == 0
    rows = np.asarray(result.prepared.inputs.gravity_rows)
    assert 0 < rows.sum() <= 23
