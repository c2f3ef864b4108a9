"""Real data: ``jaxins track`` (6-D, default settings) on the BROAD benchmark's eight trials
(``experiments/broad.py``), against the inclination RMSE and σ honesty measured when the
defaults were set: a regression bound, not the issue's target (below the published best
Madgwick and Mahony on every trial, met on 5 of 8).  Skipped where the data or h5py is
absent."""

from __future__ import annotations

import numpy as np
import pytest
from _scripts import load_experiment

#: measured inclination RMSE (deg) with the defaults of jaxins.track at the time of writing
MEASURED = {
    "02_undisturbed_slow_rotation_B": 0.75,
    "05_undisturbed_slow_rotation_with_breaks_B": 0.42,
    "07_undisturbed_fast_rotation_B": 1.09,
    "11_undisturbed_slow_translation_B": 0.48,
    "16_undisturbed_fast_translation_B": 3.16,
    "25_disturbed_tapping_B": 0.55,
    "31_disturbed_stationary_magnet_D": 2.82,
    "33_disturbed_attached_magnet_2cm": 0.69,
}
#: the trials whose tilt σ was found honest (RMS error / σ 0.44 to 0.95); on 16 and 31 it
#: is 2.7 to 2.9 times too small (fast translations and rotations the allowance does not cover)
HONEST = {name for name in MEASURED if name[:2] not in ("16", "31")}
#: measured 9-D (``magnetometer=True``) heading RMSE against magnetic north (deg)
HEADING_9D = {
    "02_undisturbed_slow_rotation_B": 0.96,
    "05_undisturbed_slow_rotation_with_breaks_B": 0.83,
    "07_undisturbed_fast_rotation_B": 1.30,
    "11_undisturbed_slow_translation_B": 0.48,
    "16_undisturbed_fast_translation_B": 1.04,
    "25_disturbed_tapping_B": 1.74,
    "31_disturbed_stationary_magnet_D": 8.68,
    "33_disturbed_attached_magnet_2cm": 1.41,
}


def test_broad_inclination_no_worse_than_measured():
    pytest.importorskip("h5py")
    broad = load_experiment("broad")
    if not broad.DATA.is_dir():
        pytest.skip(f"{broad.DATA} is absent")
    from jaxins.attitude import ATTITUDE_STATE
    from jaxins.track import TrackSettings, track

    below = 0
    for name, measured in MEASURED.items():
        record, truth, scored = broad.load_trial(broad.DATA / f"{name}.hdf5")
        result = track(record, TrackSettings())
        qs = ATTITUDE_STATE.quaternion
        q = np.asarray(result.core.attitude_x[:, qs])
        inclination, _ = broad.errors(q, truth, scored)
        assert inclination <= measured + 0.05, (name, inclination)
        inside, ratio = broad.tilt_honesty(
            q, np.asarray(result.core.attitude_P[:, qs, qs]), truth, scored
        )
        if name in HONEST:
            assert inside >= 0.85 and ratio <= 1.1, (name, inside, ratio)
        published = broad.published(name)
        below += inclination < min(published["madgwick"]["best"], published["mahony"]["best"])
    assert below >= 5


def test_broad_heading_with_the_magnetometer_no_worse_than_measured():
    """9-D: the heading against magnetic north within 0.1° of the measured RMSE on every
    trial, and below both published bests on every undisturbed one (the issue's target;
    the stationary-magnet trial 31 misses it by far: 8.7° against 1.05°)."""
    pytest.importorskip("h5py")
    broad = load_experiment("broad")
    if not broad.DATA.is_dir():
        pytest.skip(f"{broad.DATA} is absent")
    from jaxins.attitude import ATTITUDE_STATE
    from jaxins.track import TrackSettings, track

    qs = ATTITUDE_STATE.quaternion
    for name, measured in HEADING_9D.items():
        record, truth, scored = broad.load_trial(broad.DATA / f"{name}.hdf5")
        result = track(record, TrackSettings(magnetometer=True))
        field_n = np.asarray(result.problem.attitude.measurements[1].theta.field_n)
        q, _ = broad.to_enu(
            np.asarray(result.core.attitude_x[:, qs]),
            np.asarray(result.core.attitude_P[:, qs, qs]),
            field_n,
        )
        _, heading = broad.errors(q, truth, scored, remove_offset=False)
        assert heading <= measured + 0.1, (name, heading)
        published = broad.published(name)
        if "undisturbed" in name:
            best = min(published["madgwick"]["best_heading"], published["mahony"]["best_heading"])
            assert heading < best, (name, heading, best)
