"""Clipped sensor readings (:mod:`jaxins.clipping`): found where the simulator clipped them,
never in noise, and a clipped gyro's shortfall filled in so that the rotation carries the
gravity direction from one rest to the other."""

from __future__ import annotations

import math

import jax.numpy as jnp
import numpy as np
import pytest

import jaxins  # noqa: F401
from jaxins import attitude as att
from jaxins import clipping, events
from jaxins import quaternion as quat
from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins.strapdown import strapdown

BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)
RANGE = math.radians(250.0)  # the simulator's default gyro range


def spinning_launch(seed: int, *, noiseless: bool = False):
    rng = np.random.default_rng(seed)
    config = sim.sample_launch_config(rng, base=BASE, spin_rate_deg_s=450.0, final_tilt_deg=2.5)
    if noiseless:
        sensor = sim.SensorConfig.ideal(gyro_range_deg_s=250.0)
    else:
        sensor = sim.sample_sensor_config(rng)
    return sim.simulate_launch(seed, config, sensor)


def test_a_clipped_spin_is_found_on_its_axis_only():
    record, truth = spinning_launch(1)
    assert truth.saturated_gyro > 100
    levels = clipping.clip_levels(record.gyro)
    assert levels.axes == (2,)
    assert levels.high[2] == pytest.approx(RANGE, rel=1e-6) and levels.low[2] == -np.inf
    assert levels.mask(record.gyro).any(axis=1).sum() == truth.saturated_gyro
    given = clipping.clip_levels(record.gyro, full_scale=RANGE)
    assert given.mask(record.gyro).any(axis=1).sum() == truth.saturated_gyro
    # the same launch spinning within the range clips nothing
    rng = np.random.default_rng(1)
    config = sim.sample_launch_config(rng, base=BASE, spin_rate_deg_s=90.0)
    calm, _ = sim.simulate_launch(1, config, sim.sample_sensor_config(rng))
    assert clipping.clip_levels(calm.gyro).axes == ()


def test_noise_and_coarse_quantisation_are_not_clipping():
    rng = np.random.default_rng(3)
    assert clipping.clip_levels(rng.normal(size=(20000, 3))).axes == ()
    # a channel at rest quantised so coarsely that it mostly repeats one code, its top code
    # held three samples: 1 step from zero, not 50
    x = np.zeros((5000, 3))
    x[100:103, 0] = 1.0
    x[2000, 1] = -1.0
    assert clipping.clip_levels(x).axes == ()
    x[:, 2] = rng.integers(-2, 3, size=5000)  # a few codes of noise
    x[200:205, 2] = 200.0  # a run far beyond: clipped
    assert clipping.clip_levels(x).axes == (2,)
    # the accelerometer's saturation uses the same rule
    assert not clipping.clipped_samples(rng.normal(size=(5000, 3))).any()


def _up_at_end(record, gyro, start, stop, bias):
    f0 = record.accel[: start + 1].mean(axis=0)
    path = strapdown(
        record.t[start : stop + 1],
        gyro[start : stop + 1],
        record.accel[start : stop + 1],
        q0=att.level_quaternion(f0),
        gyro_bias=bias,
    )
    return np.asarray(quat.rotate_inverse(path.q[-1], jnp.array([0.0, 0.0, 1.0])))


def test_the_filled_shortfall_carries_gravity_from_rest_to_rest():
    record, truth = spinning_launch(4, noiseless=True)
    assert truth.saturated_gyro > 100
    ev = events.detect_events(record.t, record.gyro, record.accel)
    rel = record.t - record.t[0]
    rest = ev.rest_mask(record.t)
    start = int(np.flatnonzero(rest & (rel <= ev.rest_before[1]))[-1])
    stop = int(np.flatnonzero(rest & (rel >= ev.rest_after[0]))[0])
    up_stop = record.accel[stop:].mean(axis=0)
    up_stop /= np.linalg.norm(up_stop)
    levels = clipping.clip_levels(record.gyro)
    filled, shortfall = clipping.fill_shortfall(
        record.t,
        record.gyro,
        levels,
        start=start,
        stop=stop,
        up_start=record.accel[: start + 1].mean(axis=0),
        up_stop=up_stop,
        gyro_bias=np.zeros(3),
    )

    def miss(gyro):
        up = _up_at_end(record, gyro, start, stop, np.zeros(3))
        return math.degrees(math.acos(min(float(up @ up_stop), 1.0)))

    # the clipped gyro loses the pile's tilt direction; one shortfall for the whole clip
    # cannot follow the wobble's turns at the true spin, but brings it back within 0.25°
    assert miss(record.gyro) > 2.0
    assert miss(filled) < 0.25
    assert shortfall[0] == shortfall[1] == 0.0 and shortfall[2] > 0.0
    # only the clipped samples changed, by the shortfall, in the clip's direction
    changed = np.any(filled != record.gyro, axis=1)
    np.testing.assert_array_equal(changed, levels.mask(record.gyro).any(axis=1))
    np.testing.assert_allclose(filled[changed, 2] - record.gyro[changed, 2], shortfall[2])


def test_a_clipped_axis_makes_its_rotation_unknown_in_the_attitude_noise():
    dyn = att.AttitudeDynamics()
    x = jnp.concatenate([quat.normalize(jnp.array([0.9, 0.1, -0.2, 0.3])), jnp.zeros(3)])
    Q = jnp.diag(jnp.full(6, 1e-6))
    theta = att.AttitudeTheta(gyro_clip_low=jnp.full(3, -RANGE), gyro_clip_high=jnp.full(3, RANGE))
    inside = jnp.array([1.0, -2.0, 4.0])
    clipped = jnp.array([1.0, -2.0, RANGE + 0.5])
    free = att.AttitudeTheta()
    np.testing.assert_array_equal(
        dyn.noise_covariance(x, inside, None, theta, Q),
        dyn.noise_covariance(x, inside, None, free, Q),
    )
    grown = dyn.noise_covariance(x, clipped, None, theta, Q)
    base = dyn.noise_covariance(x, clipped, None, free, Q)
    # exactly a rotation noise of density ω_z² τ about body z: G diag(0, 0, ω² τ) Gᵀ
    half_xi = -0.5 * att._xi(x[:4])
    extra = (RANGE + 0.5) ** 2 * att.GYRO_CLIP_TIME
    expected = base.at[:4, :4].add(extra * jnp.outer(half_xi[:, 2], half_xi[:, 2]))
    np.testing.assert_allclose(grown, expected, rtol=1e-12, atol=1e-18)


def swinging_launch():
    """The Monte Carlo launch of ``jaxins montecarlo 64 --seed 50 --onsets ramp --rates
    50,100`` (draw 25) whose x gyro holds its extreme code for three samples."""
    draw = 50 * 1_000_003 + 25
    rng = np.random.default_rng([draw, 0])
    launch = sim.sample_launch_config(rng, soil_onsets=("ramp",))
    sensor = sim.sample_sensor_config(rng, imu_rates_hz=(50.0, 100.0))
    return sim.simulate_launch(draw * 7, launch, sensor)


def test_a_slow_swing_holding_its_top_code_is_not_a_clip():
    """A ±250 °/s gyro whose x axis peaks at -4.95 °/s in the pile's wobble just before the
    impact, three samples on the one code there, their neighbours 1σ away: noise and a rate
    near zero do that (a Monte Carlo launch; it had been taken for a clip, the "shortfall"
    filled with 12,000 °/s and the translation block's covariance broke down).  The same
    three samples driven past a range by a jump are a clip."""
    record, truth = swinging_launch()
    x = np.asarray(record.gyro)[:, 0]
    k = int(np.argmin(x))
    assert np.sum(x == x[k]) == 3 and x[k] == x[k + 2]  # the run at the extreme
    assert truth.saturated_gyro == 0
    assert clipping.clip_levels(record.gyro).axes == ()
    jumped = np.asarray(record.gyro).copy()
    jumped[k : k + 3, 0] = -3.0  # rad/s: entered and left by a jump of thousands of σ
    assert clipping.clip_levels(jumped).axes == (0,)


def test_a_short_clip_is_not_filled_with_a_whole_turn():
    """Three samples clipped at the swing's peak (the rule given the range there): a whole
    turn in 30 ms ends where no shortfall does, and the gravity readings cannot tell them
    apart; the shortfall stays within the clip level, as the attitude block's noise on a
    clipped axis assumes."""
    record, _ = swinging_launch()
    gyro = np.asarray(record.gyro)
    k = int(np.argmin(gyro[:, 0]))
    levels = clipping.ClipLevels(
        np.array([gyro[k, 0] * (1 - 1e-9), -np.inf, -np.inf]), np.full(3, np.inf)
    )
    ev = events.detect_events(record.t, record.gyro, record.accel)
    filled, shortfall = rc._shortfall_filled(record, ev, levels)
    filled = np.asarray(filled.gyro)
    assert 0.0 <= shortfall[0] <= abs(gyro[k, 0])
    assert np.max(np.abs(filled[:, 0])) <= 2.0 * abs(gyro[k, 0])
