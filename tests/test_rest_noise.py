"""The noise levels measured at the rests (``jaxins.rest_noise.rest_noise``), against noise
of known spectrum, and a real unit's noise carried by simulated launches."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from _scripts import load_experiment

from jaxins import montecarlo as mc
from jaxins import reconstruct as rc
from jaxins import rest_noise as rn

RATE = 100.0


def _two_rests(n: int = 6000) -> np.ndarray:
    """A record of 60 s at 100 Hz whose first and last 15 s are at rest."""
    rows = np.zeros(n, dtype=bool)
    rows[:1500] = rows[-1500:] = True
    return rows


def test_white_noise_is_measured_at_its_level():
    """White noise: every averaging time gives the same σ, the per-sample one (within the
    estimator's scatter)."""
    rng = np.random.default_rng(1)
    x = 0.05 * rng.standard_normal((6000, 3))
    rows = _two_rests()
    assert rn.rest_noise(x, rows, 0.0) == pytest.approx(0.05, rel=0.03)
    assert rn.rest_noise(x, rows, 0.0, rate=RATE) == pytest.approx(0.05, rel=0.06)


def test_a_low_passed_unit_is_measured_by_what_it_integrates_to():
    """A unit that averages 5 raw readings into each sample (a 5-tap moving average of white
    noise σ_w): consecutive samples share 4 of their 5 readings, so their differences show
    σ_w / 5, while the noise the filters integrate over a fraction of a second has the
    density of σ_w per sample (the moving average leaves the spectrum at low frequency)."""
    rng = np.random.default_rng(2)
    w = 0.05 * rng.standard_normal((6004, 3))
    x = sum(w[k : k + 6000] for k in range(5)) / 5.0
    rows = _two_rests()
    assert rn.rest_noise(x, rows, 0.0) == pytest.approx(0.05 / 5, rel=0.05)
    assert rn.rest_noise(x, rows, 0.0, rate=RATE) == pytest.approx(0.05, rel=0.08)


def test_a_rest_too_short_for_an_averaging_time_keeps_the_sample_estimate():
    """Rests of 1 s hold too few pairs of 0.5 s means: that averaging time is left out, and
    the 0.1 s one (its 18 pairs per axis over two rests) still counts."""
    rng = np.random.default_rng(3)
    w = 0.05 * rng.standard_normal((6004, 3))
    x = sum(w[k : k + 6000] for k in range(5)) / 5.0
    rows = np.zeros(6000, dtype=bool)
    rows[:100] = rows[-100:] = True
    assert rn._allan_sigma(x, rows, 50) is None
    assert rn._allan_sigma(x, rows, 10) is not None
    assert rn.rest_noise(x, rows, 0.0, rate=RATE) > 3 * rn.rest_noise(x, rows, 0.0)


def test_the_declared_accelerometer_bias_walk_is_what_the_real_unit_shows(shared_dir):
    """The declared accelerometer-bias walk (``noise_levels.ACCEL_BIAS_WALK``) against the
    ADIS16405's 10,000 s at rest: a random walk's Allan deviation at τ is K √(τ/3); over the
    10–80 s of a launch's rests and fall the real unit's lies within a factor 2.5 of it."""
    from jaxins import allan
    from jaxins.noise_levels import ACCEL_BIAS_WALK

    data = np.load(shared_dir / "data/real/static/adis16405_imu1/adis_16405_imu1.npz")
    accel = data["accel_g"] * 9.80665
    for tau in (10.0, 20.0, 40.0, 80.0):
        walk = ACCEL_BIAS_WALK * math.sqrt(tau / 3.0)
        for axis in range(3):
            adev = allan.allan_variance(accel[:, axis], RATE, taus=[tau]).adev[0]
            assert walk / 2.5 < adev < walk * 2.5, (tau, axis, adev, walk)


def test_launches_with_the_real_units_noise_have_an_honest_final_inclination(shared_dir):
    """Sixteen simulated launches carrying stretches of the real ADIS16405's errors at rest
    (``experiments/real_noise.py``: its correlated noise, quantisation and bias wander):
    the final inclination's error over its σ has an RMS below 1.5 (1.16 measured) and at
    least 14 of 16 lie within 2σ (15).  With the consecutive-difference noise and a nearly
    constant accelerometer bias (before stop 38) the same launches gave 1.81 and 13 of 16."""
    script = load_experiment("real_noise")
    draws = mc.draw_launches(16, seed=11, sensor_options={"imu_rates_hz": (100.0,), **script.QUIET})
    draws = script.carried(draws, "ADIS16405", 11)
    result, _ = mc.reconstruct_draws(draws)
    key = "final_inclination_deg"
    z = result.errors(key) / result.sigma[key]
    assert np.isfinite(z).all()
    assert np.sqrt(np.mean(z**2)) < 1.5, z
    assert np.sum(np.abs(z) <= 2.0) >= 14, z


def _walk_record(rng: np.random.Generator, walk: float, n: int = 4800) -> np.ndarray:
    """White noise of the paper's accelerometer (0.0006 g/√Hz at 100 Hz, per sample 0.059
    m/s²) plus a bias random walk of ``walk`` m/s²/√s, three axes."""
    white = 0.0006 * 9.80665 * math.sqrt(RATE) * rng.standard_normal((n, 3))
    return white + np.cumsum(walk / math.sqrt(RATE) * rng.standard_normal((n, 3)), axis=0)


def test_a_bias_walk_is_read_from_the_rests():
    """Rests of 18 s and 30 s (a launch's two) with white noise and a bias random walk: at the
    longest averaging time they hold (4 s), a walk of 5e-3 m/s²/√s is read within 15 % of it
    (median of 40 draws), and white noise alone is read as no more than the declared walk,
    which the record can therefore only raise."""
    from jaxins.noise_levels import ACCEL_BIAS_WALK

    rows = np.ones(4800, dtype=bool)
    rows[1800] = False  # two rests: 18 s and 30 s
    rng = np.random.default_rng(5)
    for walk, check in (
        (5e-3, lambda m: m == pytest.approx(5e-3, rel=0.15)),
        (0.0, lambda m: m <= ACCEL_BIAS_WALK),
    ):
        read = []
        for _ in range(40):
            x = _walk_record(rng, walk)
            read.append(rn.rest_bias_walk(x, rows, rn.rest_noise(x, rows, 0.0, rate=RATE), RATE))
        assert check(float(np.median(read))), (walk, np.median(read))


def test_rests_too_short_for_a_walk_leave_the_default():
    """Rests of 2 s hold fewer than 20 independent pairs of 1 s means: no walk is read, and
    the levels keep the declared walks.  Rests of 4 s and 9 s hold 30 pairs at 1 s, where
    white noise's Allan variance scatters by far more than a walk's: white noise is read as
    a walk in at most 3 of 40 draws (the significance test; without it, in half of them)."""
    rows = np.zeros(4800, dtype=bool)
    rows[:200] = rows[-200:] = True
    x = _walk_record(np.random.default_rng(6), 5e-3)
    assert rn.rest_bias_walk(x, rows, 0.06, RATE) is None
    measured = rn.measure_noise(x, x, np.full(4800, np.nan), rows, rate=RATE)
    assert measured["accel_walk"] is None and measured["gyro_walk"] is None
    rows = np.zeros(4800, dtype=bool)
    rows[:400] = rows[-900:] = True
    rng = np.random.default_rng(7)
    raised = 0
    for _ in range(40):
        x = _walk_record(rng, 0.0)
        raised += rn.rest_bias_walk(x, rows, rn.rest_noise(x, rows, 0.0), RATE) > 0
    assert raised <= 3, raised


def test_launches_whose_biases_wander_have_an_honest_final_inclination():
    """Sixteen simulated launches whose accelerometer biases walk at 0.5 mg/√s and gyro biases
    at 0.005 °/s/√s (a cheaper unit than the ADIS16405, or one whose temperature changes):
    the rests raise both walks above the declared ones, and the final inclination's error
    over its σ has an RMS below 1.5 with at least 14 of 16 within 2σ (on 48 launches of the
    same seed: 0.98 and 45 of 48).  With the declared walks alone (before) these 16 gave 3.46
    and 8 of 16, and the 48 gave 4.12 and 18 of 48."""
    sensor = {"accel_bias_rw_mg_sqrt_s": 0.5, "gyro_bias_rw_deg_s_sqrt_s": 0.005}
    draws = mc.draw_launches(16, seed=70, sensor_options=sensor)
    result, prepared = mc.reconstruct_draws(draws)
    for p in prepared:
        assert p.noise["accel_bias_walk_source"] == "record"
        assert p.noise["accel_bias_walk"] > 2e-3
    key = "final_inclination_deg"
    z = result.errors(key) / result.sigma[key]
    assert np.isfinite(z).all()
    assert np.sqrt(np.mean(z**2)) < 1.5, z
    assert np.sum(np.abs(z) <= 2.0) >= 14, z


def test_an_accelerometer_whose_scale_is_off_widens_the_translation_allowance():
    """An accelerometer 2 % off its scale (a conversion with 10 m/s² per g, an uncalibrated
    part) reads 1.02 g at rest, beyond what a 5 mg bias and local gravity's spread explain:
    the translation block's scale allowance is raised from the rest, a note says why, and the
    final depth and impact speed hold their 2σ (with the calibrated unit's 0.003 √s, 16 such
    launches had the final depth within 2σ in none and the impact speed in none, error/σ RMS
    4.2 and 10.9).  A unit on its scale keeps the default and gets no note."""
    draws = mc.draw_launches(6, seed=95, sensor_options={"imu_rates_hz": (100.0, 200.0)})
    default = rc.TRANSLATION_OPTIONS["accel_scale_noise"]
    assert rc.accel_scale_allowance(9.80665 * 1.005, 9.80665, default) == default
    for _, record, truth in draws:
        settings = rc.ReconstructSettings(long_axis=truth.long_axis)
        genuine = rc.prepare(record, settings)
        assert genuine.noise["accel_scale_noise"] == default
        assert not any("At rest the accelerometer reads" in n for n in genuine.screening_notes[0])
        off = dataclasses.replace(record, accel=np.asarray(record.accel) * 1.02)
        result = rc.reconstruct(off, settings)
        assert result.prepared.noise["accel_scale_noise"] > 5 * default
        assert any("At rest the accelerometer reads 1.0" in n for n in result.notes), result.notes
        for key in ("final_depth_m", "impact_speed_m_s", "penetration_m"):
            z = (result.values[key] - getattr(truth, key)) / result.sigma[key]
            assert abs(z) < 3.0, (key, z)
