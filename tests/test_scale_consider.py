"""The accelerometer scale error the translation results' σ allow for
(``jaxins.reconstruct.ScaleConsider``): its part of each σ against a full rerun of the record
read with that scale error, and launches whose scale is off against their σ."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxins import reconstruct as rc
from jaxins import simulate as sim

CONSIDERED = ("impact_speed_m_s", "penetration_m", "peak_deceleration_g", "final_depth_m")
SIGMA = rc.TRANSLATION_OPTIONS["accel_scale_sigma"]


def _launch(seed: int, scale: float = 0.0):
    """A default launch at 100 Hz whose accelerometer's long axis (z) reads ``1 + scale``
    times the specific force."""
    sensor = sim.SensorConfig(imu_rate_hz=100.0, accel_scale_error=(0.0, 0.0, scale))
    return sim.simulate_launch(seed, sim.LaunchConfig(), sensor)


def _without_consider() -> rc.ReconstructSettings:
    return rc.ReconstructSettings(translation={"accel_scale_sigma": 0.0})


@pytest.fixture(scope="module")
def launch():
    record, truth = _launch(4)
    return record, truth, rc.reconstruct(record), rc.reconstruct(record, _without_consider())


def test_the_allowance_is_the_change_a_full_rerun_shows(launch):
    """The σ's added part, √(σ² − σ₀²), is the change of the result when the whole record,
    both blocks and the events, is reconstructed again from the specific force read through
    the scale error (the consider run holds the attitude and the events as estimated)."""
    record, _truth, with_scale, without = launch
    scale = with_scale.prepared.inputs.accel_scale
    assert np.asarray(scale.sigma) == pytest.approx([0.0, 0.0, SIGMA])
    moved = dataclasses.replace(record, accel=np.asarray(scale.applied(record.accel)))
    rerun = rc.reconstruct(moved, _without_consider())
    for key in CONSIDERED:
        added = np.sqrt(with_scale.sigma[key] ** 2 - without.sigma[key] ** 2)
        change = abs(rerun.values[key] - without.values[key])
        assert added == pytest.approx(change, rel=0.1, abs=1e-3 * without.sigma[key]), key
    # the values themselves do not move, nor what the attitude block gives
    for key in (*CONSIDERED, "final_inclination_deg"):
        assert with_scale.values[key] == without.values[key]
    assert with_scale.sigma["final_inclination_deg"] == without.sigma["final_inclination_deg"]
    # the peak deceleration is read from the specific force: it moves by the scale error
    peak = without.values["peak_deceleration_g"]
    assert np.sqrt(
        with_scale.sigma["peak_deceleration_g"] ** 2 - without.sigma["peak_deceleration_g"] ** 2
    ) == pytest.approx(SIGMA * peak, rel=0.05)
    assert with_scale.prepared.noise["accel_scale_sigma"] == SIGMA


def test_a_scale_error_is_within_the_sigma_only_with_the_allowance():
    """Launches whose accelerometer reads 0.4 % high along the pile (2.3 times the declared
    1σ): the peak deceleration is off by that much of it, more than 2σ without the
    allowance and within 2σ with it; the impact speed is within 2.5σ."""
    for seed in (11, 12):
        record, truth = _launch(seed, scale=0.004)
        without = rc.reconstruct(record, _without_consider())
        with_scale = rc.reconstruct(record)
        error = without.values["peak_deceleration_g"] - truth.peak_deceleration_g
        assert error == pytest.approx(0.004 * truth.peak_deceleration_g, rel=0.3)
        assert error / without.sigma["peak_deceleration_g"] > 2.0
        assert abs(error) / with_scale.sigma["peak_deceleration_g"] < 2.0
        speed = abs(with_scale.values["impact_speed_m_s"] - truth.impact_speed_m_s)
        assert speed / with_scale.sigma["impact_speed_m_s"] < 2.5


def test_no_allowance_no_second_run(launch):
    """With ``accel_scale_sigma`` 0 the translation block runs once."""
    *_, without = launch
    assert without.prepared.inputs.accel_scale is None
    assert without.core.translation_x_scaled is None
    assert without.prepared.noise["accel_scale_sigma"] == 0.0
