"""Rest and stance detection: time dilation against brute force, detectors on synthetic motion."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np
import pytest

import jaxins  # noqa: F401  (float64)
from jaxins import quaternion as quat
from jaxins import rest

G = 9.80665


def _jittered_stamps(n, rng, dt=0.0025):
    steps = dt * rng.uniform(0.5, 1.5, n - 1)
    steps[rng.choice(n - 1, n // 20, replace=False)] = 0.0  # repeated stamps
    return np.concatenate([[0.0], np.cumsum(steps)])


def _dilate_brute(t, mask, before, after):
    out = np.zeros_like(mask)
    for j in np.flatnonzero(mask):
        out |= (t >= t[j] - before) & (t <= t[j] + after)
    return out


@pytest.mark.parametrize("seed", range(5))
def test_dilate_matches_brute_force_on_jittered_repeated_stamps(seed):
    rng = np.random.default_rng(seed)
    n = 600
    t = _jittered_stamps(n, rng)
    mask = rng.random(n) < 0.02
    before, after = rng.uniform(0.0, 0.05, 2)
    got = rest.dilate(t, mask, before=before, after=after)
    np.testing.assert_array_equal(got, _dilate_brute(t, mask, before, after))
    # spreading only ever adds samples, and nothing spreads from an empty mask
    assert np.all(got[mask])
    assert not np.any(rest.dilate(t, np.zeros(n, bool), before=1.0, after=1.0))


def test_dilate_is_asymmetric_in_time():
    t = np.arange(11) * 0.1
    mask = np.zeros(11, bool)
    mask[5] = True
    got = rest.dilate(t, mask, before=0.25, after=0.05)
    np.testing.assert_array_equal(np.flatnonzero(got), [3, 4, 5])


def test_dilate_rejects_decreasing_stamps_and_negative_spread():
    with pytest.raises(ValueError, match="non-decreasing"):
        rest.dilate([0.0, 0.2, 0.1], [True, False, False])
    with pytest.raises(ValueError, match="non-negative"):
        rest.dilate([0.0, 0.1], [True, False], before=-0.1)


@pytest.mark.parametrize("seed", range(3))
def test_drop_short_keeps_exactly_the_long_runs(seed):
    rng = np.random.default_rng(seed)
    t = _jittered_stamps(800, rng)
    mask = rng.random(800) < 0.7
    got = rest.drop_short(t, mask, min_duration=0.01)
    expected = np.zeros_like(mask)
    for a, b in rest.intervals(mask):
        if t[b - 1] - t[a] >= 0.01:
            expected[a:b] = True
    np.testing.assert_array_equal(got, expected)
    assert np.any(got) and np.any(mask & ~got)


def test_intervals_and_moving_periods():
    mask = np.array([1, 1, 0, 0, 1, 0, 1, 1, 0], bool)
    assert rest.intervals(mask) == [(0, 2), (4, 5), (6, 8)]
    # the trailing motion (index 8) has no rest after it: not a period between rests
    np.testing.assert_array_equal(rest.moving_periods(mask), [[2, 4], [5, 6]])
    assert rest.moving_periods(np.ones(4, bool)).shape == (0, 2)


def _random_quaternions(n, rng):
    return np.asarray(quat.normalize(jnp.asarray(rng.normal(size=(n, 4)))))


def test_navigation_acceleration_inverts_the_sensor_model():
    rng = np.random.default_rng(1)
    q = _random_quaternions(50, rng)
    a_n = rng.normal(scale=5.0, size=(50, 3))
    g_n = np.array([0.0, 0.0, -G])
    f_b = np.asarray(quat.rotate_inverse(jnp.asarray(q), jnp.asarray(a_n - g_n)))
    np.testing.assert_allclose(rest.navigation_acceleration(q, f_b), a_n, atol=1e-10)
    # at rest the specific force is gravity seen from the body: a_n = 0
    f_rest = np.asarray(quat.rotate_inverse(jnp.asarray(q), jnp.asarray(-g_n)))
    np.testing.assert_allclose(rest.navigation_acceleration(q, f_rest), 0.0, atol=1e-10)


def _gait(rng, n_strides=6, rate=400.0):
    """Navigation-frame acceleration of a synthetic gait: stances (small vibration) and
    swings (|a_n| well above 3 m/s²), with jittered and repeated stamps."""
    stance_s, swing_s = 0.4, 0.7
    period = stance_s + swing_s
    total = 1.0 + n_strides * period + 1.0
    t = _jittered_stamps(round(total * rate), rng, dt=1.0 / rate)
    phase = (t - 1.0) % period
    swinging = (t > 1.0) & (t < 1.0 + n_strides * period) & (phase >= stance_s)
    a = rng.normal(scale=0.3, size=(t.size, 3))
    shape = np.sin(np.pi * (phase - stance_s) / swing_s)
    a[swinging] += 20.0 * np.column_stack([shape, 0.3 * shape, 0.5 * shape])[swinging]
    return t, a, swinging


def test_detect_stance_finds_each_stride_and_trims_the_padding():
    rng = np.random.default_rng(2)
    t, a_n, swinging = _gait(rng)
    stance = rest.detect_stance(t, a_n, threshold=3.0, padding=0.1)
    assert len(rest.moving_periods(stance)) == 6
    # no stance sample within 0.1 s of a sample above the threshold
    over = np.linalg.norm(a_n, axis=1) > 3.0
    np.testing.assert_array_equal(stance, ~_dilate_brute(t, over, 0.1, 0.1))
    assert not np.any(stance & swinging)
    # every sample far from the swings is a stance sample
    far = ~_dilate_brute(t, swinging, 0.15, 0.15)
    assert np.all(stance[far])
    # a longer padding only shortens the stances
    longer = rest.detect_stance(t, a_n, threshold=3.0, padding=(0.2, 0.05))
    np.testing.assert_array_equal(longer, ~_dilate_brute(t, over, 0.2, 0.05))


def test_detect_stance_treats_non_finite_acceleration_as_motion():
    t = np.arange(100) * 0.01
    a_n = np.zeros((100, 3))
    a_n[50] = np.nan
    stance = rest.detect_stance(t, a_n, padding=0.05)
    assert not np.any(stance[45:56]) and np.all(stance[:45]) and np.all(stance[56:])


def test_detect_stance_min_duration_drops_brief_stances():
    t = np.arange(400) * 0.01
    a_n = np.zeros((400, 3))
    a_n[100:180, 0] = 10.0
    a_n[200:300, 0] = 10.0  # a 0.2 s lull between two motions
    stance = rest.detect_stance(t, a_n, padding=0.05)
    assert len(rest.intervals(stance)) == 3
    kept = rest.detect_stance(t, a_n, padding=0.05, min_duration=0.5)
    assert len(rest.intervals(kept)) == 2 and not np.any(kept[180:200])


def test_detect_rest_on_a_still_then_rotating_imu():
    rng = np.random.default_rng(3)
    rate = 100.0
    t = np.arange(600) / rate
    gyro = 1e-3 * rng.normal(size=(600, 3))
    gyro[200:400, 2] += 1.0  # 1 rad/s for 2 s
    accel = np.array([0.0, 0.0, G]) + 0.02 * rng.normal(size=(600, 3))
    still = rest.detect_rest(t, gyro, accel, gyro_threshold=0.2, window=0.2)
    # rest up to a half window (0.1 s = 10 samples) before and after the rotation
    np.testing.assert_array_equal(np.flatnonzero(~still), np.arange(190, 410))
    # a large specific-force error is motion too
    accel[500] += [0.0, 0.0, 2.0]
    still = rest.detect_rest(t, gyro, accel, gyro_threshold=0.2, window=0.2)
    assert not np.any(still[490:511]) and np.all(still[420:490])
    short = rest.detect_rest(t, gyro, accel, gyro_threshold=0.2, window=0.2, min_duration=1.0)
    assert len(rest.intervals(short)) == 1 and short[0]


# --------------------------------------------------------------------------------------------
# the mean's wander: a heave that every sample hides


def _size_at_rest(rng, n, rate, density=0.0006 * G):
    """|f| of a still IMU: gravity plus white noise of that density (m/s²/√Hz)."""
    return G + density * np.sqrt(rate) * rng.standard_normal(n)


def test_wandering_does_not_flag_white_or_filtered_noise_at_rest():
    # 200 rests of 20 s: white noise at 50-400 Hz, and half of them through a 4-sample boxcar
    # as an IMU's decimation filter correlates neighbours (their first differences understate
    # the noise of their means four-fold)
    rng = np.random.default_rng(0)
    flagged = 0
    for i in range(200):
        rate = (50.0, 100.0, 200.0, 400.0)[i % 4]
        n = int(20 * rate)
        x = _size_at_rest(rng, n + 3, rate)
        if i % 2:
            x = G + np.convolve(x - G, np.ones(4) / 2.0, mode="valid")
        t = np.arange(x.size) / rate
        flagged += rest.wandering(t, x[: t.size]).flags.any()
    assert flagged == 0


@pytest.mark.parametrize(("amplitude", "period"), [(0.1, 8.0), (0.3, 15.0), (0.5, 5.0)])
def test_wandering_flags_a_heave_hidden_in_the_per_sample_noise(amplitude, period):
    rate = 100.0
    rng = np.random.default_rng(1)
    t = np.arange(int(20 * rate)) / rate
    w = 2 * np.pi / period
    heave = amplitude * w**2 * np.sin(w * t)
    x = _size_at_rest(rng, t.size, rate) + heave
    sigma = 0.0006 * G * np.sqrt(rate)
    assert np.max(np.abs(heave)) < 6 * sigma or amplitude == 0.5  # hidden sample by sample
    found = rest.wandering(t, x)
    assert found.flags.mean() > 0.5
    assert found.deviation > found.threshold > 0
    # the same record still: nothing
    assert not rest.wandering(t, x - heave).flags.any()


def test_wandering_keeps_a_bias_drift_below_its_floor():
    # a quiet accelerometer (50 µg/√Hz) whose bias drifts by 0.8 mg over the 20 s
    rate = 100.0
    t = np.arange(int(20 * rate)) / rate
    x = _size_at_rest(np.random.default_rng(2), t.size, rate, 5e-5 * G) + 0.008 * t / t[-1]
    assert rest.wandering(t, x, floor=1e-3 * G).flags.sum() == 0
    assert rest.wandering(t, x).flags.any()  # seen without the floor


def test_wandering_leaves_a_real_mems_accelerometer_at_rest_alone(shared_dir):
    """The ADIS16405's 10,000 s at rest (``../shared``; skipped where absent), cut into 500
    spans of 20 s: its noise is not white (its Allan deviation at 1 s is 1.35 times the
    white extrapolation from 0.1 s) and wanders by 2-3 mg over a second now and then; at
    the launch's settings (1 mg floor) at most 1 % of the spans are taken for motion."""
    path = shared_dir / "data" / "real" / "static" / "adis16405_imu1" / "adis_16405_imu1.npz"
    if not path.exists():
        pytest.skip(f"{path} is absent")
    data = np.load(path)
    size = np.linalg.norm(data["accel_g"], axis=1) * G
    n = 2000
    t = np.arange(n) / float(data["fs_hz"])
    spans = range(0, size.size - n + 1, n)
    flagged = sum(rest.wandering(t, size[i : i + n], floor=1e-3 * G).flags.any() for i in spans)
    assert len(spans) == 500 and flagged <= 5
