"""The impact-onset estimator on exact synthetic records of each soil-force shape, and the
simulator's onsets: the contact inside a sample interval, with and without noise."""

from __future__ import annotations

import math

import numpy as np
import pytest

from jaxins import events
from jaxins import simulate as sim
from jaxins.impact import ONSET_MODELS, impact_onset, onset_profile

G = 9.80665


def _excess(u: np.ndarray, shape: str, rise: float) -> np.ndarray:
    """The soil's excess specific force (m/s²) at ``u`` s after contact, and its slow growth
    once the tip is engaged (after the rise ``rise`` s; from contact for a step)."""
    x = np.clip(u / rise, 0.0, None)
    on = (u > 0).astype(float)
    v = np.maximum(u - (0.0 if shape == "step" else rise), 0.0)
    tail = 0.8 * v + 0.5 * v**2
    e = {
        "step": 8.0 * on,
        "ramp": 10.0 * np.minimum(x, 1.0),
        "step_ramp": 4.0 * on + 6.0 * np.minimum(x, 1.0),
        "cone": 9.0 * np.minimum(x, 1.0) ** 2,
        # outside every single-term model: an area engaged linearly while the strength
        # grows with depth
        "ramp_strength": 4.0 * np.minimum(x, 1.0) + 6.0 * np.minimum(x, 1.0) ** 2,
    }[shape]
    return e + tail


def synthetic(rate: float, frac: float, shape: str, noise: float, rng=None, rise=0.04):
    """Interval means (4,000 points each) of a falling trend plus the excess; the contact at
    ``frac`` of the interval that ends at sample ``n // 2 + 1``."""
    dt = 1.0 / rate
    n = int(rate)
    t = np.arange(n) * dt
    tau = t[n // 2] + frac * dt
    sub = (np.arange(4000) + 0.5) / 4000.0
    mids = t[:-1, None] + dt * sub[None, :]
    y = np.empty(n)
    y[1:] = np.mean(_excess(mids - tau, shape, rise) + 8.2 + 0.3 * mids, axis=1)
    y[0] = y[1]
    if noise:
        y = y + noise * rng.standard_normal(n)
    return t, y, tau, n // 2


def _first_rise(y: np.ndarray, k: int, noise: float) -> int:
    base = y[k - 10 : k].mean()
    return k + 1 + int(np.argmax(y[k + 1 :] - base > max(5 * noise, 0.05)))


SHAPES = ("step", "ramp", "step_ramp", "cone")


CASES = [(shape, rate) for shape in SHAPES for rate in (50.0, 100.0, 250.0)]


@pytest.mark.parametrize(("shape", "rate"), CASES)
def test_noise_free_onset_within_five_hundredths_of_a_sample(shape, rate):
    """Exact records: a jump or a ramp is located within 0.05 sample.  A cone's first
    samples after contact hold almost nothing (its force rises as u²), and a later start
    with a linear term (``ramp_quadratic``) fits them as well: it is located within 0.35
    sample and within 2.5 σ (measured: 0.30 sample, 2.05 σ at 250 Hz)."""
    for frac in (0.0, 0.25, 0.5, 0.75):
        t, y, tau, k = synthetic(rate, frac, shape, 0.0)
        # the sensor's quantisation-level σ: the records are exact, the estimator is told 5 mm/s²
        onset = impact_onset(t, y, _first_rise(y, k, 0.0), noise_sigma=0.005)
        err = abs(onset.time - tau)
        if shape == "cone":
            assert err * rate <= 0.35 and err <= 2.5 * onset.sigma, (rate, frac, onset)
        else:
            assert err * rate <= 0.05, (shape, rate, frac, onset)
        assert onset.model in ONSET_MODELS


@pytest.mark.parametrize("rate", [50.0, 250.0])
@pytest.mark.parametrize("shape", SHAPES)
def test_noisy_onset_errors_within_three_sigma(shape, rate):
    rng = np.random.default_rng(7)
    noise = 0.0006 * G * math.sqrt(rate)  # the paper's accelerometer per-sample σ
    z = []
    for frac in (0.0, 0.25, 0.5, 0.75):
        for _ in range(2):
            t, y, tau, k = synthetic(rate, frac, shape, noise, rng)
            onset = impact_onset(t, y, _first_rise(y, k, noise), noise_sigma=noise)
            assert onset.sigma > 0
            z.append((onset.time - tau) / onset.sigma)
    z = np.abs(np.array(z))
    assert np.all(z < 3.5), (shape, rate, np.round(z, 2))
    assert np.mean(z < 2) >= 0.75, (shape, rate, np.round(z, 2))


@pytest.mark.parametrize(("shape", "rise"), [("ramp_strength", 0.4), ("cone", 0.15)])
def test_slow_rises_are_found_within_their_sigma(shape, rise):
    """A slow rise (a long cone, or a ramp whose strength grows with depth) starts
    well before it shows above the noise: the search range widens until the posterior has
    died out, and the errors stay within 3σ (most within 2σ)."""
    rng = np.random.default_rng(11)
    rate = 100.0
    noise = 0.0015 * G * math.sqrt(rate)  # a noisy accelerometer
    z = []
    for frac in (0.0, 0.25, 0.5, 0.75):
        for _ in range(2):
            t, y, tau, k = synthetic(rate, frac, shape, noise, rng, rise=rise)
            first = _first_rise(y, k, noise)
            assert t[first] - tau > 0.04  # beyond the first search range
            onset = impact_onset(t, y, first, noise_sigma=noise)
            z.append((onset.time - tau) / onset.sigma)
    z = np.abs(np.array(z))
    assert np.all(z < 3.0), (shape, np.round(z, 2))
    assert np.mean(z < 2) >= 0.75, (shape, np.round(z, 2))


def test_the_search_range_is_not_widened_for_a_sharp_onset():
    """A step's posterior dies out within the first range: widening would change nothing."""
    t, y, _, k = synthetic(100.0, 0.5, "step", 0.0)
    first = _first_rise(y, k, 0.0)
    wide = impact_onset(t, y, first, noise_sigma=0.005)
    narrow = impact_onset(t, y, first, noise_sigma=0.005, max_search_back=0.04)
    assert wide.time == narrow.time and wide.sigma == narrow.sigma


def test_a_ramp_is_not_read_as_a_step_nor_a_step_as_a_ramp():
    t, y, _, k = synthetic(100.0, 0.5, "step", 0.0)
    assert impact_onset(t, y, _first_rise(y, k, 0.0), noise_sigma=0.005).model == "step"
    t, y, _, k = synthetic(100.0, 0.5, "ramp", 0.0)
    assert impact_onset(t, y, _first_rise(y, k, 0.0), noise_sigma=0.005).model != "step"


@pytest.mark.parametrize("onset", sim.SOIL_ONSETS)
def test_simulated_onsets_are_found_within_their_sigma(onset):
    """The simulator's four onsets (contact averaged exactly over the crossing step) at
    100 Hz: the detected impact within 3σ of the truth, σ below two samples."""
    launch = sim.LaunchConfig(soil_onset=onset, duration_s=16.0, release_time_s=4.0)
    for seed in (1, 2):
        record, truth = sim.simulate_launch(seed, launch, sim.SensorConfig())
        ev = events.detect_events(record.t, record.gyro, record.accel)
        err = ev.impact_time - truth.impact_time
        assert 0 < ev.impact_time_sigma < 0.02
        assert abs(err) < 3 * ev.impact_time_sigma, (onset, seed, err, ev.impact_time_sigma)


def test_simulator_onset_shapes_differ_as_documented():
    """At 1 kHz the step shows its whole jump in the first full sample after contact, the
    ramp and the cone only a fraction of it, the cone less than the ramp."""
    rise = {}
    for onset in sim.SOIL_ONSETS:
        launch = sim.LaunchConfig(soil_onset=onset, duration_s=16.0, release_time_s=4.0)
        record, truth = sim.simulate_launch(0, launch, sim.SensorConfig.ideal(imu_rate_hz=1000))
        f = record.accel[:, 2]
        k = int(np.searchsorted(record.t, truth.impact_time))
        rise[onset] = (f[k + 2] - f[k - 2]) / (f[k + 80] - f[k - 2])
    assert rise["step"] > rise["step_ramp"] > rise["ramp"] > rise["cone"] >= 0


def test_bad_onset_options_are_refused():
    with pytest.raises(ValueError, match="soil_onset must be one of"):
        sim.LaunchConfig(soil_onset="spike")
    with pytest.raises(ValueError, match="soil_onset_length_m must be positive"):
        sim.LaunchConfig(soil_onset_length_m=0.0)


def test_the_onset_profile_is_the_least_squares_fit_of_each_onset():
    """``onset_profile``'s step model against a least-squares fit written out here from
    sub-sampled intervals (a straight trend, the jump and the tail ``(u)_+``, the jump >= 0),
    at every tenth onset of its grid: the same residual sums of squares."""
    rng = np.random.default_rng(3)
    rate, noise = 100.0, 0.05
    t, y, _, k = synthetic(rate, 0.3, "step", noise, rng)
    first = _first_rise(y, k, noise)
    # windows that end between stamps, so which samples they hold is not a matter of rounding
    back, pre, post = 0.0405, 0.1005, 0.0605
    prof = onset_profile(
        t, y, first, search_back=back, pre_window=pre, post_window=post, signed=True
    )
    # from the first stamp at or after the trend window's start to the first at or after the
    # post window's end
    j = np.arange(
        np.searchsorted(t, t[first] - back - pre), np.searchsorted(t, t[first] + post) + 1
    )
    assert prof.n == j.size
    sub = (np.arange(4000) + 0.5) / 4000.0
    for tau in prof.times[::10]:
        u = t[j - 1, None] + (t[j] - t[j - 1])[:, None] * sub[None, :] - tau
        X = np.stack(
            [np.ones(j.size), t[j], np.mean(u > 0, axis=1), np.mean(np.maximum(u, 0), axis=1)],
            axis=1,
        )
        beta, *_ = np.linalg.lstsq(X, y[j], rcond=None)
        rss = float(np.sum((y[j] - X @ beta) ** 2))
        expect = rss if beta[2] >= 0 else math.inf
        got = float(prof.rss["step"][np.flatnonzero(prof.times == tau)[0]])
        assert got == pytest.approx(expect, rel=2e-3), tau


@pytest.mark.parametrize("shape", ("step", "ramp", "step_ramp"))
def test_the_onset_profile_is_least_at_the_contact_of_a_shape_the_models_hold(shape):
    """Noise-free records of a jump, a ramp and both, the contact anywhere in an interval:
    the profile over all models is least within 0.05 sample of the contact, where the model
    of that shape is within a fifth of the paper's accelerometer noise σ of the samples (the
    records' tail grows as a parabola, the models' as a line)."""
    for frac in (0.0, 0.25, 0.5, 0.75):
        t, y, tau, k = synthetic(100.0, frac, shape, 0.0)
        prof = onset_profile(t, y, _first_rise(y, k, 0.0))
        least = np.min(np.stack(list(prof.rss.values())), axis=0)
        assert abs(prof.times[np.argmin(least)] - tau) * 100.0 <= 0.05, (shape, frac)
        at = np.argmin(np.abs(prof.times - tau))
        assert math.sqrt(prof.rss[shape][at]) <= 0.2 * 0.0006 * G * 10.0, (shape, frac)
