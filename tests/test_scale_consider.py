"""The accelerometer scale error the translation results' σ allow for
(``jaxins.reconstruct.ScaleConsider``): its part of each σ against a full rerun of the record
read with that scale error, and launches whose scale is off against their σ."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from jaxins import ekf, launch_summary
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


def _summary_sigma(recon: rc.Reconstruction) -> dict[str, float]:
    """The σ of :func:`jaxins.reconstruct.summarize_core` without the gauge check's widening
    (the change per unit of gauge scale times the disagreement, and the penetration's for the
    IMU's own scale, taken out again)."""
    prep = recon.prepared
    core_fn, summary_fn = rc.compiled_reconstruction(prep)
    summary = summary_fn(core_fn(prep.attitude, prep.translation, prep.inputs), prep.inputs,
                         *prep.summary_args())  # fmt: skip
    assert not bool(summary["gauge_scale_off"])
    off = float(summary["gauge_depth_change_m"] / summary["imu_depth_change_m"]) - 1.0
    out = {}
    for key in CONSIDERED:
        variance = float(summary[f"{key}_sigma"]) ** 2
        if key in rc.GAUGELESS:
            variance -= float(summary[f"gauge_scale_{key}"] * off) ** 2
        if key == "penetration_m":
            variance -= float(off * summary[key]) ** 2
        out[key] = np.sqrt(variance)
    return out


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
    sigma_with, sigma_without = _summary_sigma(with_scale), _summary_sigma(without)
    for key in CONSIDERED:
        added = np.sqrt(sigma_with[key] ** 2 - sigma_without[key] ** 2)
        change = abs(rerun.values[key] - without.values[key])
        assert added == pytest.approx(change, rel=0.1, abs=1e-3 * without.sigma[key]), key
    # the values themselves do not move, nor what the attitude block gives
    for key in (*CONSIDERED, "final_inclination_deg"):
        assert with_scale.values[key] == without.values[key]
    assert with_scale.sigma["final_inclination_deg"] == without.sigma["final_inclination_deg"]
    # the peak deceleration is read from the specific force: it moves by the scale error
    peak = without.values["peak_deceleration_g"]
    key = "peak_deceleration_g"
    assert np.sqrt(with_scale.sigma[key] ** 2 - without.sigma[key] ** 2) == pytest.approx(
        SIGMA * peak, rel=0.05
    )
    assert with_scale.prepared.noise["accel_scale_sigma"] == SIGMA


def test_a_scale_error_is_within_the_sigma_only_with_the_allowance():
    """A launch whose accelerometer reads 0.4 % high along the pile (2.3 times the declared
    1σ): the peak deceleration is off by that much of it, more than 2σ without the
    allowance and within 2σ with it; the impact speed is within 2.5σ."""
    for seed in (11,):
        record, truth = _launch(seed, scale=0.004)
        without = rc.reconstruct(record, _without_consider())
        with_scale = rc.reconstruct(record)
        error = without.values["peak_deceleration_g"] - truth.peak_deceleration_g
        assert error == pytest.approx(0.004 * truth.peak_deceleration_g, rel=0.3)
        assert error / without.sigma["peak_deceleration_g"] > 2.0
        assert abs(error) / with_scale.sigma["peak_deceleration_g"] < 2.0
        speed = abs(with_scale.values["impact_speed_m_s"] - truth.impact_speed_m_s)
        assert speed / with_scale.sigma["impact_speed_m_s"] < 2.5


def test_no_allowance_no_scale_part(launch):
    """With ``accel_scale_sigma`` 0 the run with the scale error is the run as read (the gauge
    is still checked against the IMU)."""
    *_, without = launch
    assert np.asarray(without.prepared.inputs.accel_scale.sigma) == pytest.approx(0.0)
    core = without.core
    scaled = np.asarray(core.translation_variants["translation_x"][0])
    assert scaled == pytest.approx(np.asarray(core.translation_x))
    assert without.prepared.noise["accel_scale_sigma"] == 0.0
    assert without.gauge_check is not None


def _gauge_scaled(record, factor: float):
    return dataclasses.replace(record, depth=record.depth * factor)


@pytest.mark.parametrize("factor", [0.975])
def test_a_gauge_off_its_scale_is_seen_and_left_out(launch, factor):
    """A gauge 2.5 % low (fresh water's density for seawater; 2 % high, a water density or g
    off in its conversion, is in the README's table): its change of depth between the rests
    disagrees with the IMU's alone beyond 3σ, so the penetration, impact speed and end point
    are the IMU's alone and hold the truth; the final depth's σ allows for the gauge's
    scale."""
    record, truth, *_ = launch
    recon = rc.reconstruct(_gauge_scaled(record, factor))
    gauge, imu, sd = recon.gauge_check
    assert abs(gauge - imu) > rc.GAUGE_SCALE_SIGMAS * sd
    assert gauge / imu == pytest.approx(factor, abs=0.003)
    assert any("The depth gauge changes by" in note for note in recon.notes)
    for key in ("penetration_m", "impact_speed_m_s"):
        error = recon.values[key] - getattr(truth, key)
        assert abs(error) < 2 * recon.sigma[key], key
    depth_error = recon.values["final_depth_m"] - truth.final_depth_m
    assert abs(depth_error) < 2 * recon.sigma["final_depth_m"]


def test_a_gauge_slightly_off_widens_the_sigma(launch):
    """A gauge 0.5 % high is within what the IMU can tell (no note), but a scale error of
    the disagreement's size moves the impact speed and the penetration: their σ allow for
    it, and the truth is within 2σ (the impact speed was 2.4σ off before)."""
    record, truth, *_ = launch
    recon = rc.reconstruct(_gauge_scaled(record, 1.005))
    assert not any("The depth gauge changes by" in note for note in recon.notes)
    for key in ("penetration_m", "impact_speed_m_s"):
        error = recon.values[key] - getattr(truth, key)
        assert abs(error) < 2 * recon.sigma[key], key


def test_an_exact_gauge_agrees_with_the_imu(launch):
    """The gauge and the IMU alone agree on the change of depth within 3σ, and both with the
    simulated pile's travel from rest to rest."""
    _record, truth, with_scale, _ = launch
    gauge, imu, sd = with_scale.gauge_check
    assert abs(gauge - imu) < 3 * sd
    travel = truth.final_depth_m - truth.depth[0]
    assert imu == pytest.approx(travel, abs=3 * sd)
    assert not any("The depth gauge changes by" in note for note in with_scale.notes)
    assert "are not in the final depth's σ" in launch_summary.summary_markdown(with_scale)


def test_an_accelerometer_off_its_scale_at_rest_raises_the_allowance(launch):
    """An accelerometer 2 % high (10 m/s² per g): the rests read |f| 1.02 g, the scale error
    the σ allow for becomes that, so the peak deceleration (2 % off, 10σ before) is within
    2σ, and the gauge is not blamed for the IMU's longer path."""
    record, truth, *_ = launch
    recon = rc.reconstruct(dataclasses.replace(record, accel=record.accel * 1.02))
    noise = recon.prepared.noise
    assert noise["accel_scale_sigma_source"] == "record"
    assert noise["accel_scale_sigma"] == pytest.approx(0.02, abs=0.003)
    assert not any("The depth gauge changes by" in note for note in recon.notes)
    for key in ("peak_deceleration_g", "impact_speed_m_s", "penetration_m"):
        error = recon.values[key] - getattr(truth, key)
        assert abs(error) < 2 * recon.sigma[key], key


def test_an_imu_clock_off_its_rate_is_not_blamed_on_the_gauge_alone(launch):
    """Stamps written from the nominal rate of a clock 1 % slow (every interval 1.01 times
    the true one): the IMU's path is 2 % longer than the gauge's change of depth, as with a
    gauge 2 % low.  The note names both causes, and the penetration and the impact speed,
    the IMU's alone then, hold the truth within 2σ (0 of 24 launches did before, z RMS 6 and
    4.6: ``experiments/scale_errors.py``)."""
    record, truth, *_ = launch
    recon = rc.reconstruct(dataclasses.replace(record, t=record.t * 1.01))
    gauge, imu, _sd = recon.gauge_check
    assert gauge / imu == pytest.approx(1 / 1.01**2, abs=0.003)
    assert any("its clock away from the rate" in note for note in recon.notes)
    text = launch_summary.summary_markdown(recon)
    assert "the final depth's σ allows for the gauge's scale" in text
    for key in ("penetration_m", "impact_speed_m_s"):
        error = recon.values[key] - getattr(truth, key)
        assert abs(error) < 2 * recon.sigma[key], key


def test_a_record_too_long_for_the_runs_says_so(launch, monkeypatch):
    """Beyond ``SCALE_RUNS_UP_TO`` samples the scale-error and gauge runs are skipped, with a
    note that names an interval, and the memory needed counts them only up to it."""
    record, *_ = launch
    monkeypatch.setattr(rc, "SCALE_RUNS_UP_TO", record.n - 1)
    prep = rc.prepare(record, rc.ReconstructSettings())
    assert prep.inputs.accel_scale is None
    assert prep.noise["accel_scale_sigma_source"] == "record too long"
    found, _ = prep.screening_notes
    assert any("reconstruct an --interval around the launch" in note for note in found)
    assert not any("--gauge-scale-sigma" in note for note in found)
    declared = rc.ReconstructSettings(translation={"gauge_scale_sigma": 0.003})
    found, _ = rc.prepare(record, declared).screening_notes
    assert any("or the gauge's given (--gauge-scale-sigma)" in note for note in found)
    n = ekf.SEGMENTED_FROM + 1
    assert rc.memory_needed(n, variants=True) > rc.memory_needed(n, variants=False)
    monkeypatch.undo()
    assert rc.memory_needed(n) == rc.memory_needed(n, variants=True)
    assert rc.memory_needed(rc.SCALE_RUNS_UP_TO + 1) == rc.memory_needed(
        rc.SCALE_RUNS_UP_TO + 1, variants=False
    )


def test_a_gauge_scale_declared_widens_the_depths(launch):
    """A gauge 0.5 % high, which the IMU cannot tell (no note): its final depth is 0.5 % off
    and out of its σ on the gauge's scale; with ``--gauge-scale-sigma 0.003`` the absolute
    depths' σ include 0.3 % of them, and the final depth is within 2σ.  On the exact gauge
    the penetration's σ grows by what a gauge 0.3 % off moves it (rerun with its depths
    1.003 times)."""
    record, truth, with_scale, _ = launch
    declared = rc.ReconstructSettings(translation={"gauge_scale_sigma": 0.003})
    off = _gauge_scaled(record, 1.005)
    plain, widened = rc.reconstruct(off), rc.reconstruct(off, declared)
    error = plain.values["final_depth_m"] - truth.final_depth_m
    assert error > 2 * plain.sigma["final_depth_m"]
    assert abs(error) < 2 * widened.sigma["final_depth_m"]
    expected = np.hypot(plain.sigma["final_depth_m"], 0.003 * plain.values["final_depth_m"])
    assert widened.sigma["final_depth_m"] == pytest.approx(expected, rel=1e-6)
    assert "allows for 0.3 % (1σ) of it" in launch_summary.summary_markdown(widened)
    exact = rc.reconstruct(record, declared)
    pen = "penetration_m"
    added = np.sqrt(exact.sigma[pen] ** 2 - with_scale.sigma[pen] ** 2)
    moved = rc.reconstruct(_gauge_scaled(record, 1.003)).values[pen] - with_scale.values[pen]
    assert added == pytest.approx(abs(moved), rel=0.2)
    assert abs(exact.values[pen] - truth.penetration_m) < 2 * exact.sigma[pen]
