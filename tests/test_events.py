"""Launch events found in the data, against simulator truth and an exact synthetic record."""

from __future__ import annotations

import math

import numpy as np
import pytest
from _scripts import load_experiment

import jaxins  # noqa: F401
from jaxins import clipping, events
from jaxins import quaternion as quat
from jaxins import rest as rest_mod
from jaxins import simulate as sim
from jaxins.record import ImuRecord

G = 9.80665
# short launches (2001 samples) keep the tests fast; every test module uses this length
BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)
SEEDS = (3, 11, 17, 29, 41)


def launch(seed: int, **sensor: float) -> tuple[ImuRecord, sim.LaunchTruth]:
    rng = np.random.default_rng(seed)
    config = sim.sample_launch_config(rng, base=BASE)
    sensor_config = sim.sample_sensor_config(rng, **sensor)
    return sim.simulate_launch(seed, config, sensor_config)


@pytest.fixture(scope="module")
def launches():
    return {seed: launch(seed) for seed in SEEDS}


def test_events_match_the_truth_on_several_seeds(launches):
    for seed, (record, truth) in launches.items():
        ev = events.detect_events(record.t, record.gyro, record.accel)
        assert ev.notes == (), seed
        assert not ev.static and ev.saturated == 0
        # release: a step inside one sample interval, located by the fraction of it spent
        # hanging; stop likewise; impact: the onset of the soil's force
        assert abs(ev.release_time - truth.release_time) < 0.002, seed
        assert abs(ev.impact_time - truth.impact_time) < 0.005, seed
        assert abs(ev.stop_time - truth.stop_time) < 0.003, seed
        assert abs(ev.fall_time - truth.fall_time) < 0.006
        # the onset's σ (noise and shape) covers its error, and is below two samples
        assert 0 < ev.impact_time_sigma < 2 * (truth.t[1] - truth.t[0])
        assert abs(ev.impact_time - truth.impact_time) < 3 * ev.impact_time_sigma, seed
        assert ev.rest_before == (0.0, ev.release_time)
        assert ev.rest_after == (ev.stop_time, pytest.approx(truth.t[-1]))
        assert abs(ev.peak_specific_force / G - truth.peak_specific_force_g) < 0.05
        # the noise estimates from first differences match the sensor's
        assert ev.accel_noise == pytest.approx(truth.accel_sigma, rel=0.1)
        assert ev.gyro_noise == pytest.approx(truth.gyro_sigma, rel=0.15)


def test_rest_and_motion_masks(launches):
    record, truth = launches[SEEDS[0]]
    ev = events.detect_events(record.t, record.gyro, record.accel)
    rest = ev.rest_mask(record.t)
    motion = ev.motion_mask(record.t)
    t = record.t
    start = np.concatenate([[t[0]], t[:-1]])
    # only samples whose whole interval is before release or after the stop
    assert np.all((t[rest] <= ev.release_time) | (start[rest] >= ev.stop_time))
    assert not np.any(rest & motion)
    # the truth is at rest there: speed zero
    assert np.all(np.linalg.norm(truth.velocity_n[rest], axis=1) < 1e-9)
    # and moving on every sample whose interval lies strictly inside the launch
    inside = (start > truth.release_time + 0.01) & (t < truth.stop_time - 0.01)
    assert np.all(motion[inside])
    assert np.all(np.linalg.norm(truth.velocity_n[inside], axis=1) > 0)


def _interval_means(fun, t: np.ndarray, substeps: int = 2000) -> np.ndarray:
    """Mean of ``fun`` over each interval ``(t[k-1], t[k]]`` by the midpoint rule."""
    dt = t[1] - t[0]
    u = (np.arange(substeps) + 0.5) / substeps
    grid = (t[:, None] - dt) + dt * u[None, :]
    return fun(grid).mean(axis=1)


def test_sub_sample_locations_on_an_exact_piecewise_record():
    """An idealised launch built independently: hanging at 1 g, release to 0.14 g with a
    linear trend, a linear ramp from the impact, a plateau, and a step back to 1 g at the
    stop, each inside a sample interval; interval means by quadrature."""
    rate = 100.0
    t = np.arange(1201) / rate
    t_release, t_impact, t_stop = 2.00371, 6.45623, 8.50718

    def f(x):
        fall = G * (0.14 + 0.05 * (x - t_release))
        ramp = np.minimum(12.0 * G * np.maximum(x - t_impact, 0.0), 1.8 * G)
        return np.where(x <= t_release, G, np.where(x <= t_stop, fall + ramp, G))

    rng = np.random.default_rng(0)
    accel = 1e-4 * rng.normal(size=(t.size, 3))
    accel[:, 2] += _interval_means(f, t)
    gyro = 1e-5 * rng.normal(size=(t.size, 3))
    ev = events.detect_events(t, gyro, accel)
    assert ev.notes == ()
    assert ev.release_time == pytest.approx(t_release, abs=1e-4)
    assert ev.impact_time == pytest.approx(t_impact, abs=2e-4)
    assert ev.stop_time == pytest.approx(t_stop, abs=1e-4)
    # the same record shifted in time by less than a sample moves every event with it
    shift = 0.0037
    accel2 = 1e-4 * rng.normal(size=(t.size, 3))
    accel2[:, 2] += _interval_means(lambda x: f(x - shift), t)
    ev2 = events.detect_events(t, gyro, accel2)
    assert ev2.release_time - ev.release_time == pytest.approx(shift, abs=2e-4)
    assert ev2.impact_time - ev.impact_time == pytest.approx(shift, abs=3e-4)
    assert ev2.stop_time - ev.stop_time == pytest.approx(shift, abs=2e-4)


def test_bench_record_is_static():
    record, truth = sim.simulate_bench(
        5, sim.BenchConfig(duration_s=20.0, long_axis="z", tilt_deg=1.0)
    )
    ev = events.detect_events(record.t, record.gyro, record.accel)
    assert ev.static
    assert math.isnan(ev.release_time) and math.isnan(ev.impact_time)
    assert math.isnan(ev.stop_time)
    assert ev.rest_after == (0.0, pytest.approx(record.t[-1]))
    assert "at rest throughout" in ev.notes[0]
    assert ev.rest_mask(record.t)[1:].all()
    assert truth.saturated_accel == 0 and ev.saturated == 0


def test_record_starting_in_free_fall_and_ending_in_the_soil(launches):
    record, truth = launches[SEEDS[1]]
    keep = (record.t > truth.release_time + 1.0) & (record.t < truth.stop_time - 0.5)
    ev = events.detect_events(record.t[keep], record.gyro[keep], record.accel[keep])
    assert ev.rest_before is None and ev.rest_after is None
    assert math.isnan(ev.release_time) and math.isnan(ev.stop_time)
    t0 = record.t[keep][0]
    assert abs(ev.impact_time - (truth.impact_time - t0)) < 0.005
    text = " ".join(ev.notes)
    assert "does not start with the pile at rest" in text
    assert "does not end with the pile at rest" in text


def test_saturated_accelerometer_is_found():
    record, truth = launch(SEEDS[2], accel_range_g=2.0)
    assert truth.saturated_accel > 0
    ev = events.detect_events(record.t, record.gyro, record.accel)
    assert ev.saturated == truth.saturated_accel
    assert truth.impact_time < ev.saturated_span[0] < ev.saturated_span[1] < truth.stop_time + 0.011
    # with the range given the same samples are counted
    mask = clipping.clipped_samples(record.accel, full_scale=2.0 * G)
    assert mask.sum() == truth.saturated_accel
    # noise alone never repeats its extreme value three times
    assert not clipping.clipped_samples(np.random.default_rng(1).normal(size=(5000, 3))).any()


def test_robust_noise_ignores_trends_and_steps():
    rng = np.random.default_rng(2)
    n = 20000
    x = 0.3 * rng.normal(size=n) + np.linspace(0.0, 50.0, n)
    x[n // 2 :] += 40.0  # a step
    x[n // 3 : n // 3 + 50] += 100.0  # a burst
    assert rest_mod.robust_noise(x) == pytest.approx(0.3, rel=0.03)


def test_a_lone_noise_excursion_in_the_rest_after_does_not_move_the_stop(launches):
    # over a long rest a 6σ excursion of one sample happens; it is noise, not motion
    record, truth = next(iter(launches.values()))
    ev = events.detect_events(record.t, record.gyro, record.accel, long_axis="z", g=G)
    accel = record.accel.copy()
    k = record.n - 50
    accel[k, 2] += 12 * ev.accel_noise
    blip = events.detect_events(record.t, record.gyro, accel, long_axis="z", g=G)
    assert abs(blip.stop_time - ev.stop_time) < 1e-3  # not at the excursion, 9 s later
    assert abs(blip.stop_time - truth.stop_time) < 0.05


def test_a_waver_of_the_fall_seconds_before_the_impact_is_not_its_start():
    # a pile still accelerating after a long drop: its drag, hence its specific force, rises
    # through the fall and wavers by more than the rise test's threshold (three samples in a
    # row above the trend), seconds before the soil's force rises to the impact threshold
    dt, threshold = 0.02, 0.2
    t = np.arange(0.0, 6.0, dt)
    f = 2.0 + 1.3 * t  # the fall's trend, m/s²
    waver = (t >= 1.60) & (t < 1.70)
    f[waver] += 0.5
    impact = 4.5
    f += np.where(t > impact, 40.0 * (t - impact), 0.0)  # the soil's ramp
    k_up = int(np.flatnonzero(f > 1.3 * G)[0])
    j0 = events._rise_start(f, k_up, 1, 10, threshold)
    assert t[j0] == pytest.approx(impact + dt, abs=2 * dt)


def test_the_impact_of_a_long_drop_is_found_at_the_soil_not_in_the_fall():
    # a simulated launch (80 m drop, ramp onset, 50 Hz) whose fall's specific force wavers
    # 3.2 s before the impact: the impact was put there, the penetration 69 m too long
    from jaxins import montecarlo as mc

    draws = mc.draw_launches(
        4,
        seed=600,
        launch_options={"soil_onsets": sim.SOIL_ONSETS},
        sensor_options={"imu_rates_hz": (50.0, 100.0, 200.0, 250.0)},
    )
    _, record, truth = draws[3]
    assert truth.impact_time - truth.release_time > 4.0  # a long fall
    ev = events.detect_events(record.t, record.gyro, record.accel)
    assert abs(ev.impact_time - truth.impact_time) < 3 * ev.impact_time_sigma
    assert ev.impact_time_sigma < 0.02


def test_a_fall_whose_drag_still_grows_is_not_the_rise_at_a_low_rate():
    # at 25 Hz the specific force of a pile still accelerating at the impact (0.14 to 0.76 g
    # over 5 s) grows by 2.7σ a sample; scanned from the release, the rise was taken to start
    # 0.6 s after it and the impact put 4.5 s early (a penetration 88 m too long); the rise
    # is now searched within a second of the first sample above 1.3 g
    draw = 80 * 1_000_003 + 6  # montecarlo --seed 80 --rates 20,25,40, launch 7
    rng = np.random.default_rng([draw, 0])
    config = sim.sample_launch_config(rng, max_final_tilt_deg=4.0, soil_onsets=sim.SOIL_ONSETS)
    sensor = sim.sample_sensor_config(rng, imu_rates_hz=(20.0, 25.0, 40.0))
    record, truth = sim.simulate_launch(draw * 7, config, sensor)
    assert record.sample_rate == pytest.approx(25.0)
    ev = events.detect_events(record.t, record.gyro, record.accel)
    assert abs(ev.impact_time - truth.impact_time) < 0.02, (ev.impact_time, truth.impact_time)
    # below 30 Hz the onset's σ is known to be too small, and a note says so
    assert any("below 30 Hz the impact onset's σ is too small" in n for n in ev.notes)


def test_a_heave_that_dies_out_leaves_the_still_end_of_the_hang_as_its_rest():
    """A pile that heaves on its wire for its first 8 s, then hangs still for 12 s before the
    release: the rest before release is the still part (not the whole hang, nor nothing),
    the moving part is reported, and a note says so."""
    base = sim.LaunchConfig(duration_s=40.0, release_time_s=20.0)
    record, truth = sim.simulate_launch(3, base, sim.SensorConfig())
    t = record.t
    w = 2 * math.pi / 8.0
    taper = np.clip((8.0 - t) / 2.0, 0.0, 1.0) ** 2  # fades out over 6-8 s
    heave = 0.3 * w**2 * np.sin(w * t) * taper  # m/s² up, of a 0.3 m heave
    up = np.stack(
        [quat.rotate_inverse(truth.q[i], np.array([0.0, 0.0, 1.0])) for i in range(t.size)]
    )
    accel = record.accel + heave[:, None] * up
    ev = events.detect_events(t, record.gyro, accel)
    assert ev.rest_before is not None and 6.0 < ev.rest_before[0] < 12.0, ev.rest_before
    assert ev.rest_before[1] == pytest.approx(truth.release_time, abs=0.002)
    assert ev.moving_hang == (0.0, ev.rest_before[0])
    assert any("taken from t =" in note for note in ev.notes)
    # untouched, the same launch has its whole hang as the rest and no note
    still = events.detect_events(t, record.gyro, record.accel)
    assert still.rest_before == (0.0, still.release_time) and still.moving_hang is None


def test_an_impact_that_rings_is_located_not_refused():
    """The pile rings at 150 Hz from the impact (0.5 g along the axis, 0.15 g across it,
    decaying over 0.3 s), aliased into the 100 Hz interval means: on this cone launch every
    onset fit with a growing force failed and the whole reconstruction was refused ("no
    onset model fits the rise at the impact").  Now the onset is fitted with amplitudes of
    either sign, a note says so, and the impact time is within 3σ of the truth."""
    ringing = load_experiment("impact_ringing").ringing
    rng = np.random.default_rng(5)
    config = sim.sample_launch_config(rng, soil_onsets=sim.SOIL_ONSETS)
    record, truth = sim.simulate_launch(5, config, sim.sample_sensor_config(rng))
    assert config.soil_onset == "cone" and record.sample_rate == pytest.approx(100.0)
    accel = ringing(record, truth, 0.5, 150.0, rng)
    ev = events.detect_events(record.t, record.gyro, accel)
    assert any("fits no onset with a growing force" in note for note in ev.notes)
    assert abs(ev.impact_time - truth.impact_time) < 3 * ev.impact_time_sigma
    assert ev.rest_after is not None and math.isfinite(ev.stop_time)
