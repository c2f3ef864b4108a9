"""Time stamps that scatter about a regular clock (jaxins.stamps and the reader's ``stamps``)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from _scripts import load_experiment
from conftest import XIO_WALK

from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins._errors import RecordError
from jaxins.record import ImuRecord
from jaxins.records import read_record, write_record
from jaxins.stamps import JITTER_FRACTION, stamp_clock

RATE = 100.0
N = 6000
TRUE = np.arange(N) / RATE


def jittered(sigma: float, seed: int = 0, t: np.ndarray = TRUE) -> np.ndarray:
    """Stamps of regular samples with white noise of ``sigma`` s, kept non-decreasing."""
    return np.maximum.accumulate(t + np.random.default_rng(seed).normal(0.0, sigma, t.size))


def clock_error(found, truth: np.ndarray) -> float:
    """RMS of the found clock's error about its mean (a constant offset is invisible)."""
    e = found.clock - truth
    return float(np.sqrt(np.mean((e - e.mean()) ** 2)))


# ---------------------------------------------------------------- what is stamp noise


def test_exact_stamps_are_their_own_clock():
    found = stamp_clock(TRUE)
    assert not found.jittered
    assert found.scatter_rms < 1e-12
    np.testing.assert_allclose(found.clock, TRUE, atol=1e-12)
    assert found.rate_hz == pytest.approx(RATE, rel=1e-12)


@pytest.mark.parametrize("sigma_steps", [0.1, 0.3])
def test_white_stamp_noise_is_found_and_averaged_away(sigma_steps):
    sigma = sigma_steps / RATE
    found = stamp_clock(jittered(sigma, seed=1))
    assert found.jittered
    assert found.scatter_rms == pytest.approx(sigma, rel=0.1)
    # the running mean over 10 s (1001 samples) leaves sigma / sqrt(1001) of it
    assert clock_error(found, TRUE) < 0.1 * sigma
    assert np.all(np.diff(found.clock) > 0)


def test_stamp_noise_below_the_threshold_is_left_alone():
    found = stamp_clock(jittered(0.5 * JITTER_FRACTION / RATE, seed=2))
    assert not found.jittered


def test_a_coarse_system_timer_is_found():
    """A 100 Hz stream stamped by a 15.625 ms timer: steps of 0 and 15.625 ms only."""
    tick = 15.625e-3
    found = stamp_clock(np.floor((TRUE + 0.003) / tick) * tick)
    assert found.crowded and found.jittered
    assert found.rate_hz == pytest.approx(RATE, rel=1e-3)
    assert clock_error(found, TRUE) < 1e-4


def test_samples_delivered_in_bursts_are_found():
    """A link polled every four samples: four samples stamped together on arrival."""
    rng = np.random.default_rng(10)
    t = np.maximum.accumulate((np.arange(N) // 4 * 4 + 4) / RATE + rng.normal(0, 3e-4, N))
    found = stamp_clock(t)
    assert found.jittered
    assert clock_error(found, TRUE) < 5e-5
    assert np.all(np.diff(found.clock) > 0)


def test_stamps_rounded_to_the_millisecond_at_400_hz_are_found():
    truth = np.arange(N) / 400.0
    found = stamp_clock(np.round(truth * 1e3) / 1e3)  # steps of 2 and 3 ms
    assert found.jittered
    assert clock_error(found, truth) < 2e-5


@pytest.mark.parametrize("spread", [0.1, 0.5])
def test_samples_taken_at_irregular_instants_keep_their_stamps(spread):
    """Independent steps wander from any regular clock: not stamp noise."""
    steps = np.random.default_rng(3).uniform(1 - spread, 1 + spread, N) / RATE
    found = stamp_clock(np.cumsum(steps))
    assert not found.jittered
    assert found.scatter_rms > 2 * found.step_rms


def test_an_exact_clock_that_loses_and_repeats_packets_keeps_its_stamps():
    """As the x-io NGIMU walk: every step a whole number (0 to 5) of the clock's step."""
    rng = np.random.default_rng(4)
    ticks = np.cumsum(rng.choice([0, 1, 2, 3], size=N, p=[0.02, 0.95, 0.02, 0.01]))
    t = ticks / RATE
    repeats = np.concatenate(([False], np.diff(ticks) == 0))
    found = stamp_clock(t, repeats=repeats)
    assert found.on_grid == 1.0 and not found.crowded
    assert not found.jittered


def test_each_stretch_between_gaps_has_its_own_drifting_clock():
    truth = TRUE * (1 + 1e-4)  # a clock 100 ppm fast
    truth[N // 2 :] += 0.5  # a half-second gap: samples lost in it
    found = stamp_clock(jittered(1e-3, seed=5, t=truth))
    assert found.jittered
    for part in (slice(0, N // 2), slice(N // 2, N)):
        e = found.clock[part] - truth[part]
        assert np.sqrt(np.mean((e - e.mean()) ** 2)) < 2e-4
    assert found.clock[N // 2] - found.clock[N // 2 - 1] == pytest.approx(0.51, abs=2e-3)


@pytest.mark.skipif(not XIO_WALK.is_file(), reason=f"{XIO_WALK} is absent")
def test_the_real_xio_walk_keeps_its_stamps():
    from test_records import XIO_COLUMNS

    rec = read_record(XIO_WALK, columns=XIO_COLUMNS, gyro_units="deg/s", accel_units="g")
    raw = np.loadtxt(XIO_WALK, delimiter=",", skiprows=1, usecols=0)
    np.testing.assert_array_equal(rec.t, raw)
    assert not any("scatter" in w for w in rec.warnings)


# ---------------------------------------------------------------- the reader


def _written(tmp_path, t: np.ndarray) -> str:
    rng = np.random.default_rng(6)
    n = t.size
    gyro = 0.01 + 1e-3 * rng.normal(size=(n, 3))
    accel = np.array([0.0, 0.0, 9.80665]) + 0.01 * rng.normal(size=(n, 3))
    path = tmp_path / "r.csv"
    write_record(path, ImuRecord(t=t, gyro=gyro, accel=accel))
    return str(path)


def test_the_reader_reads_scattered_stamps_on_their_clock(tmp_path):
    path = _written(tmp_path, jittered(2e-3, seed=7, t=TRUE[:2000]))
    rec = read_record(path)
    (warning,) = rec.warnings
    assert warning.startswith("the time stamps scatter by 1.9")
    assert "read on that clock" in warning and "--stamps recorded" in warning
    assert clock_error(stamp_clock(rec.t), TRUE[:2000]) < 4e-4
    assert np.ptp(np.diff(rec.t)) < 1e-4  # regular up to the clock's slow wander

    kept = read_record(path, stamps="recorded")
    assert kept.t.tolist() == read_record(path, stamps="recorded").t.tolist()
    assert np.ptp(np.diff(kept.t)) > 5e-3
    assert any("taken as recorded" in w for w in kept.warnings)


def test_the_reader_keeps_exact_stamps_unless_told(tmp_path):
    t = TRUE[:500].copy()
    t[200:] += 0.1  # a gap of 10 steps
    path = _written(tmp_path, t)
    rec = read_record(path)
    np.testing.assert_allclose(rec.t, t, atol=1e-9)
    assert not any("scatter" in w or "regular clock" in w for w in rec.warnings)
    forced = read_record(path, stamps="regular")
    np.testing.assert_allclose(forced.t, t, atol=1e-9)
    assert any("read on the regular clock of each stretch" in w for w in forced.warnings)


def test_a_bad_stamps_mode_is_one_sentence(tmp_path):
    path = _written(tmp_path, TRUE[:100])
    with pytest.raises(RecordError, match=r"^stamps must be one of auto, recorded, regular"):
        read_record(path, stamps="fixed")


def test_the_command_line_takes_and_checks_stamps(tmp_path, capsys):
    from jaxins.cli import main

    path = _written(tmp_path, jittered(2e-3, seed=8, t=TRUE[:1000]))
    assert main(["summary", path, "--stamps", "recorded"]) == 0
    assert "taken as recorded" in capsys.readouterr().out
    with pytest.raises(SystemExit) as info:
        main(["summary", path, "--stamps", "fixed"])
    assert info.value.code == 2
    assert "invalid choice: 'fixed'" in capsys.readouterr().err


# ---------------------------------------------------------------- a launch


def test_a_launch_stamped_on_arrival_is_located_on_its_clock(tmp_path):
    """2 ms of stamp noise at 200 Hz: read as recorded the impact is several σ off."""
    record, truth = sim.simulate_launch(
        11, sim.LaunchConfig(soil_onset="step"), sim.SensorConfig(imu_rate_hz=200.0)
    )
    noisy = dataclasses.replace(record, t=jittered(2e-3, seed=9, t=record.t))
    path = tmp_path / "launch.csv"
    write_record(path, noisy)
    z = {}
    for mode in ("auto", "recorded"):
        prepared = rc.prepare(read_record(path, stamps=mode), rc.ReconstructSettings())
        events = prepared.events
        z[mode] = (events.impact_time - truth.impact_time) / events.impact_time_sigma
    assert abs(z["auto"]) < 3.0, z
    assert abs(z["recorded"]) > 3.0, z


@pytest.mark.parametrize("rate", [100.0, 400.0])
def test_every_logger_of_the_experiment_is_found_where_it_matters(rate):
    """experiments/stamp_jitter.py's loggers: each one's stamps are read on their clock,
    except the exact ones and 1 ms rounding of a rate whose step is a whole number of ms."""
    experiment = load_experiment("stamp_jitter")
    truth = np.arange(N) / rate
    for kind in experiment.KINDS:
        found = stamp_clock(experiment.logged(kind, truth, np.random.default_rng(12)))
        exact = kind == "exact" or (kind == "round1" and rate == 100.0)
        assert found.jittered is not exact, (kind, rate, found)
        if not exact:
            assert clock_error(found, truth) < 0.1 * found.scatter_rms, (kind, rate)
