"""Isolated outliers (:mod:`jaxins.outliers`): one absurd cell in any channel is found at its
sample and excluded, steps, kinks and repeated sharp peaks of real motion are not, and a
reconstruction with one corrupt cell matches the clean one within a small part of its σ."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from jaxins import outliers as out
from jaxins import simulate as sim
from jaxins.reconstruct import ReconstructSettings, reconstruct

BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)


@pytest.fixture(scope="module")
def record():
    rng = np.random.default_rng(11)
    config = sim.sample_launch_config(rng, base=BASE, soil_onsets=("step",))
    return sim.simulate_launch(11, config, sim.sample_sensor_config(rng))[0]


@pytest.mark.parametrize("channel", ["gx", "gz", "ax", "az"])
@pytest.mark.parametrize("value", [1e308, -5e3, 400.0])
def test_one_imu_cell_is_found_and_replaced(record, channel, value):
    j = "gx gy gz ax ay az".split().index(channel)
    k = 1200
    array = (record.gyro if j < 3 else record.accel).copy()
    array[k, j % 3] = value
    bad = replace(record, **{"gyro" if j < 3 else "accel": array})
    found = out.screen(bad)
    assert found.count == 1
    assert found.imu[channel].tolist() == [k]
    assert found.imu_samples.sum() == 1 and found.imu_samples[k]
    clean = out.exclude(bad, found)
    fixed = (clean.gyro if j < 3 else clean.accel)[:, j % 3]
    assert fixed[k] == pytest.approx(0.5 * (array[k - 1, j % 3] + array[k + 1, j % 3]))
    assert "1 in " + channel in found.note


@pytest.mark.parametrize("where", ["middle", "last", "first"])
def test_one_depth_cell_is_found_and_dropped(record, where):
    have = np.flatnonzero(np.isfinite(record.depth))
    k = {"middle": have[have.size // 2], "last": have[-1], "first": have[0]}[where]
    depth = record.depth.copy()
    depth[k] = 15.0 if where == "last" else 1e308  # a truncated last line, a corrupt cell
    found = out.screen(replace(record, depth=depth))
    assert found.depth.tolist() == [k] and found.count == 1
    cleaned = out.exclude(replace(record, depth=depth), found)
    assert np.isnan(cleaned.depth[k])
    assert np.isfinite(cleaned.depth).sum() == have.size - 1


def test_launches_steps_kinks_and_peaks_are_not_outliers(record):
    for rate, onset in [(50.0, "step"), (250.0, "cone"), (100.0, "step_ramp")]:
        rng = np.random.default_rng(int(rate))
        config = sim.sample_launch_config(rng, base=BASE, soil_onsets=(onset,))
        sensor = sim.sample_sensor_config(rng, imu_rates_hz=(rate,))
        assert out.screen(sim.simulate_launch(int(rate), config, sensor)[0]).count == 0
    rng = np.random.default_rng(0)
    n = 5000
    x = 0.01 * rng.normal(size=n)
    x[2500:] += 30.0  # a step
    x[::50] += 40.0  # heel strikes: sharp one-sample peaks, a hundred of them
    ramp = np.concatenate([np.linspace(0, 100, 2500), np.full(2500, 100.0)])  # a kink
    assert out._isolated(x, spread=True).size == 0
    assert out._isolated(ramp + 0.01 * rng.normal(size=n), spread=False).size == 0
    quantised = np.round(100.0 + 0.002 * rng.normal(size=n), 2)
    assert out._isolated(quantised, spread=False).size == 0


def test_reconstruction_with_one_corrupt_cell_matches_the_clean_one(record):
    accel = record.accel.copy()
    accel[1500, 2] = 1e308
    depth = record.depth.copy()
    depth[np.flatnonzero(np.isfinite(depth))[-1]] = 15.0
    clean = reconstruct(record)
    dirty = reconstruct(replace(record, accel=accel, depth=depth))
    assert any("2 isolated outlying" in note for note in dirty.notes)
    for key in ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_speed_m_s"):
        assert dirty.values[key] is not None
        assert abs(dirty.values[key] - clean.values[key]) < 0.2 * clean.sigma[key], key
    assert dirty.details()["outliers"] == {
        "az": [1500],
        "depth": [int(np.flatnonzero(np.isfinite(depth))[-1])],
    }


def test_a_real_walk_has_no_outliers(shared_dir):
    # heel strikes of a foot-mounted IMU are sharp repeated peaks, not outliers
    from jaxins.records import read_record

    path = shared_dir / "data" / "real" / "motion" / "xio_gait_short_walk" / "short_walk.csv"
    columns = {"t": "Time (s)"}
    for axis in "XYZ":
        columns[f"g{axis.lower()}"] = f"Gyroscope {axis} (deg/s)"
        columns[f"a{axis.lower()}"] = f"Accelerometer {axis} (g)"
    walk = read_record(path, columns=columns, gyro_units="deg/s", accel_units="g")
    assert walk.n > 10_000
    assert out.screen(walk).count == 0


def test_the_depth_gate_rejects_a_cell_the_screen_lets_through(record):
    depth = record.depth.copy()
    have = np.flatnonzero(np.isfinite(depth))
    k = have[-20]  # at rest on the seabed
    gauge_sigma = np.std(np.diff(depth[have[-50:]])) / np.sqrt(2)
    depth[k] += 15 * gauge_sigma  # far outside the gate's 5σ, inside the screen's 50
    dirty = replace(record, depth=depth)
    assert out.screen(dirty).count == 0  # within the gauge's range of motion
    # the gate skips the cell: the result is the record's without that gauge sample (at the
    # same gauge σ: the one measured from the rests counts the corrupt cell)
    without = depth.copy()
    without[k] = np.nan
    fixed = ReconstructSettings(translation={"depth_sigma": 1.6})
    removed = reconstruct(replace(record, depth=without), fixed)
    gated = reconstruct(dirty, fixed)
    assert any("rejected by the depth update's innovation gate" in n for n in gated.notes)
    assert not gated.core.depth_accepted[k]
    for key in ("final_depth_m", "penetration_m"):
        assert abs(gated.values[key] - removed.values[key]) < 1e-3 * removed.sigma[key], key
