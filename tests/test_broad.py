"""Real data: ``jaxins track`` (6-D, default settings and levels tuned on the trial) on the
BROAD benchmark's eight trials (``experiments/broad.py``), against the inclination RMSE and
σ honesty measured when the defaults were set: a regression bound; and with the velocity
bound (``--velocity-bound 1``) the issue's target: below the published best Madgwick and
Mahony on every trial.
Skipped where the data or h5py is absent."""

from __future__ import annotations

import numpy as np
import pytest
from _scripts import load_experiment

#: measured inclination RMSE (deg) with the defaults of jaxins.tracking at the time of writing
MEASURED = {
    "02_undisturbed_slow_rotation_B": 0.64,
    "05_undisturbed_slow_rotation_with_breaks_B": 0.37,
    "07_undisturbed_fast_rotation_B": 1.23,
    "11_undisturbed_slow_translation_B": 0.47,
    "16_undisturbed_fast_translation_B": 2.67,
    "25_disturbed_tapping_B": 0.56,
    "31_disturbed_stationary_magnet_D": 1.82,
    "33_disturbed_attached_magnet_2cm": 0.77,
}
#: measured 9-D (``magnetometer=True``) heading RMSE against magnetic north (deg)
HEADING_9D = {
    "02_undisturbed_slow_rotation_B": 0.46,
    "05_undisturbed_slow_rotation_with_breaks_B": 0.65,
    "07_undisturbed_fast_rotation_B": 2.15,
    "11_undisturbed_slow_translation_B": 0.44,
    "16_undisturbed_fast_translation_B": 0.93,
    "25_disturbed_tapping_B": 1.60,
    "31_disturbed_stationary_magnet_D": 1.17,
    "33_disturbed_attached_magnet_2cm": 1.28,
}

#: the trials the suite runs 9-D: two undisturbed, two disturbed
SAMPLED_9D = (
    "02_undisturbed_slow_rotation_B",
    "16_undisturbed_fast_translation_B",
    "31_disturbed_stationary_magnet_D",
    "33_disturbed_attached_magnet_2cm",
)


def test_broad_inclination_no_worse_than_measured():
    pytest.importorskip("h5py")
    broad = load_experiment("broad")
    if not broad.DATA.is_dir():
        pytest.skip(f"{broad.DATA} is absent")
    from jaxins.attitude import ATTITUDE_STATE
    from jaxins.tracking import TrackSettings, track

    below = 0
    for name, measured in MEASURED.items():
        record, truth, scored = broad.load_trial(broad.DATA / f"{name}.hdf5")
        result = track(record, TrackSettings())
        qs = ATTITUDE_STATE.quaternion
        q = np.asarray(result.core.attitude_x[:, qs])
        inclination, _ = broad.errors(q, truth, scored)
        assert inclination <= measured + 0.05, (name, inclination)
        inside, ratio = broad.tilt_honesty(
            q, np.asarray(result.core.attitude_rotation_P), truth, scored
        )
        # measured: 100 % inside on every trial, RMS error / σ 0.16 to 0.79
        assert inside >= 0.95 and ratio <= 1.0, (name, inside, ratio)
        published = broad.published(name)
        below += inclination < min(published["madgwick"]["best"], published["mahony"]["best"])
    assert below >= 5


#: measured inclination RMSE (deg) with ``--velocity-bound 1`` (experiments/broad.py)
BOUND = {
    "02_undisturbed_slow_rotation_B": 0.33,
    "05_undisturbed_slow_rotation_with_breaks_B": 0.29,
    "07_undisturbed_fast_rotation_B": 0.95,
    "11_undisturbed_slow_translation_B": 0.28,
    "16_undisturbed_fast_translation_B": 0.45,
    "25_disturbed_tapping_B": 0.28,
    "31_disturbed_stationary_magnet_D": 0.79,
    "33_disturbed_attached_magnet_2cm": 0.44,
}


def test_broad_velocity_bound_below_both_published_bests_on_every_trial():
    """The issue's inclination target with the velocity bound (the IMU is held in a hand
    inside the capture volume, ``experiments.broad.VELOCITY_BOUND`` = 1 m/s, decided from
    that, not tuned): below the published best grid-tuned Madgwick and Mahony on all eight
    trials, within 0.05° of the measured RMSE, and the tilt σ holding the error."""
    pytest.importorskip("h5py")
    broad = load_experiment("broad")
    if not broad.DATA.is_dir():
        pytest.skip(f"{broad.DATA} is absent")
    from jaxins.attitude import ATTITUDE_STATE
    from jaxins.tracking import TrackSettings, track

    for name, measured in BOUND.items():
        record, truth, scored = broad.load_trial(broad.DATA / f"{name}.hdf5")
        result = track(record, TrackSettings(velocity_bound=broad.VELOCITY_BOUND))
        q = np.asarray(result.core.attitude_x[:, ATTITUDE_STATE.quaternion])
        inclination, _ = broad.errors(q, truth, scored)
        assert inclination <= measured + 0.05, (name, inclination)
        published = broad.published(name)
        best = min(published["madgwick"]["best"], published["mahony"]["best"])
        assert inclination < best, (name, inclination, best)
        inside, ratio = broad.tilt_honesty(
            q, np.asarray(result.core.attitude_rotation_P), truth, scored
        )
        assert inside >= 0.95 and ratio <= 1.0, (name, inside, ratio)


def test_broad_heading_with_the_magnetometer_no_worse_than_measured():
    """9-D: the heading against magnetic north within 0.1° of the measured RMSE, below both
    published bests on the undisturbed trials (the issue's target), and on the disturbed
    ones within 0.15° of the best (31, the stationary magnet: 1.17° against Madgwick's
    1.05°).  Four of the eight trials (two undisturbed, two disturbed), to keep the suite
    short: ``experiments/broad.py`` runs all eight."""
    pytest.importorskip("h5py")
    broad = load_experiment("broad")
    if not broad.DATA.is_dir():
        pytest.skip(f"{broad.DATA} is absent")
    from jaxins.attitude import ATTITUDE_STATE
    from jaxins.tracking import TrackSettings, track

    qs = ATTITUDE_STATE.quaternion
    for name in SAMPLED_9D:
        measured = HEADING_9D[name]
        record, truth, scored = broad.load_trial(broad.DATA / f"{name}.hdf5")
        result = track(record, TrackSettings(magnetometer=True))
        field_n = np.asarray(result.problem.attitude.measurements[1].theta.field_n)
        q, _ = broad.to_enu(
            np.asarray(result.core.attitude_x[:, qs]),
            np.asarray(result.core.attitude_rotation_P),
            field_n,
        )
        _, heading = broad.errors(q, truth, scored, remove_offset=False)
        assert heading <= measured + 0.1, (name, heading)
        published = broad.published(name)
        best = min(published["madgwick"]["best_heading"], published["mahony"]["best_heading"])
        assert heading < best + (0.0 if "undisturbed" in name else 0.15), (name, heading, best)


#: measured with the levels ``jaxins tune --track --block attitude`` fits on each trial (no
#: truth): 6-D inclination RMSE and 9-D heading RMSE (deg)
TUNED = {
    "02_undisturbed_slow_rotation_B": (0.47, 0.49),
    "31_disturbed_stationary_magnet_D": (1.70, 0.82),
}


def test_broad_with_levels_tuned_on_the_trial():
    """``jaxins tune --track`` on the trial itself, then ``jaxins track`` with its levels:
    the tilt σ still holds the error, and on these two trials the tuned levels help (02:
    inclination 0.64° → 0.47°, below both published bests; 31: heading 1.17° → 0.82°,
    below Madgwick's best 1.05°).  Two of the eight, to keep the suite short:
    ``experiments/broad.py`` runs all eight (tuned worse on 07, 16 and 33's inclination)."""
    pytest.importorskip("h5py")
    broad = load_experiment("broad")
    if not broad.DATA.is_dir():
        pytest.skip(f"{broad.DATA} is absent")
    for name, (inclination, heading) in TUNED.items():
        row = broad.run_trial(broad.DATA / f"{name}.hdf5", peers=False)
        tuned = row["tuned"]
        assert tuned["inclination"] <= inclination + 0.05, (name, tuned)
        assert tuned["heading_9d"] <= heading + 0.1, (name, tuned)
        assert tuned["inside"] >= 0.95 and tuned["ratio"] <= 1.0, (name, tuned)
        published = row["published"]
        best = min(published["madgwick"]["best_heading"], published["mahony"]["best_heading"])
        assert tuned["heading_9d"] < best, (name, tuned["heading_9d"], best)
