"""The IMU's response (jaxins.sampling): the Butterworth's closed forms against SciPy, the
simulator's discretised low-pass against them, and the impact onset fitted through point
values and low-passes on exact and noisy records of each onset shape."""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal as signal

from jaxins import simulate as sim
from jaxins.impact import impact_onset
from jaxins.sampling import SampleResponse, _poles, _residues, _step_response

RATE = 100.0


@pytest.mark.parametrize("order", [1, 2, 3, 4])
def test_the_step_response_and_group_delay_are_scipys(order):
    response = SampleResponse("point", 15.0, order)
    b, a = signal.butter(order, 2 * math.pi * 15.0, analog=True)
    t = np.linspace(0.0, 0.5, 2001)
    _, want = signal.step((b, a), T=t)
    poles = _poles(response)
    got = _step_response(t, poles, _residues(poles))
    np.testing.assert_allclose(got, want, atol=1e-9)
    _, impulse = signal.impulse((b, a), T=np.linspace(0.0, 2.0, 200001))
    tt = np.linspace(0.0, 2.0, 200001)
    centroid = np.trapezoid(tt * impulse, tt) / np.trapezoid(impulse, tt)
    assert response.lowpass_delay() == pytest.approx(centroid, rel=1e-4)


@pytest.mark.parametrize("sampling", ["mean", "point"])
def test_the_simulators_low_pass_reads_the_closed_form_step_response(sampling):
    """A unit step at a stamp, through the simulator's discretised filter, against the
    closed-form response the onset fit uses (its point value or its mean over each
    interval): two independent routes to the same readings."""
    response = SampleResponse(sampling, 20.0, 2)
    sensor = sim.SensorConfig(imu_rate_hz=RATE, imu_response=response)
    substeps, n = 10, 40
    fine = np.zeros((n * substeps, 3))
    fine[10 * substeps :] = 1.0  # from the stamp of sample 9 on
    read = sim.sensed(fine, substeps, sensor)[:, 0]
    t = np.arange(n) / RATE - 9 / RATE
    poles = _poles(response)
    res = _residues(poles)
    if sampling == "point":
        want = _step_response(t, poles, res)
    else:
        u = np.linspace(-1.0, 0.0, 401)[None, :] / RATE + t[:, None]
        want = np.trapezoid(_step_response(u, poles, res), axis=1) / 400
    np.testing.assert_allclose(read, want, atol=2e-3)


def test_point_values_without_a_low_pass_are_the_last_steps():
    sensor = sim.SensorConfig(imu_response=SampleResponse("point"))
    fine = np.arange(60.0).reshape(20, 3)
    np.testing.assert_array_equal(sim.sensed(fine, 4, sensor), fine[3::4])


def test_bad_responses_are_refused_with_one_sentence():
    for bad, text in (
        (SampleResponse("instant"), "sampling must be one of"),
        (SampleResponse("point", 0.0), "positive frequency"),
        (SampleResponse("point", float("nan")), "positive frequency"),
        (SampleResponse("point", 20.0, 5), "order must be 1, 2, 3 or 4"),
    ):
        with pytest.raises(ValueError, match=text):
            bad.check()
    with pytest.raises(ValueError, match="order"):
        sim.SensorConfig(imu_response=SampleResponse("mean", 10.0, 0))


def _record(shape: str, frac: float, response: SampleResponse, *, fine: int = 100):
    """The axial specific force around a contact ``frac`` of an interval after a stamp, read
    through ``response``: a fall's trend plus a step, a ramp over 3 samples or a cone's
    quadratic rise over 3 samples, all to 5 m/s²."""
    dt = 1.0 / RATE
    t_contact = 1.0 + frac * dt
    h = dt / fine
    mid = np.arange(0.0, 1.6, h) + 0.5 * h
    u = mid - t_contact
    rise = 3 * dt
    e = {
        "step": np.where(u > 0, 5.0, 0.0),
        "ramp": 5.0 * np.clip(u / rise, 0, 1),
        "cone": 5.0 * np.clip(u / rise, 0, 1) ** 2,
    }[shape] + (0.3 * (mid - 1.0) - 2.0)
    sensor = sim.SensorConfig(imu_rate_hz=RATE, imu_response=response)
    f = sim.sensed(np.repeat(e[:, None], 3, axis=1), fine, sensor)[:, 0]
    t = (np.arange(f.shape[0]) + 1) * dt
    return t, f, t_contact


RESPONSES = {
    "point, 20 Hz low-pass": SampleResponse("point", 20.0, 2),
    "mean, 25 Hz low-pass": SampleResponse("mean", 25.0, 2),
    "point, 30 Hz 4th-order low-pass": SampleResponse("point", 30.0, 4),
}


@pytest.mark.parametrize("name", list(RESPONSES))
@pytest.mark.parametrize("shape", ["step", "ramp", "cone"])
def test_the_onset_through_a_low_pass_is_found_on_an_exact_record(name, shape):
    response = RESPONSES[name]
    for frac in (0.0, 0.25, 0.5, 0.75):
        t, f, t_contact = _record(shape, frac, response)
        first = int(np.argmax(f > f[0] + 1.0))
        onset = impact_onset(t, f, first, noise_sigma=1e-3, response=response)
        assert abs(onset.time - t_contact) * RATE <= 0.1, (frac, onset)


def test_a_step_read_as_point_values_has_the_whole_interval_as_its_sigma():
    """Read as values at the stamps, a jump anywhere inside an interval reads the same: the
    onset is then the interval's middle and its σ about 1/√12 of it, not the noise's."""
    response = SampleResponse("point")
    for frac in (0.0, 0.25, 0.5, 0.75):
        t, f, t_contact = _record("step", frac, response)
        first = int(np.argmax(f > f[0] + 1.0))
        onset = impact_onset(t, f, first, noise_sigma=1e-3, response=response)
        assert 0.25 < onset.sigma * RATE < 0.7
        assert abs(onset.time - t_contact) * RATE <= 0.55
        assert abs(onset.time - t_contact) < 2.0 * onset.sigma


@pytest.mark.parametrize(
    "response",
    [SampleResponse("point"), SampleResponse("point", 20.0), SampleResponse("mean", 25.0)],
    ids=["point", "point-20Hz", "mean-25Hz"],
)
def test_the_onset_through_a_response_is_within_3_sigma_on_noisy_records(response):
    rng = np.random.default_rng(3)
    noise = 0.06  # m/s² per sample, the paper's accelerometer at 100 Hz
    z = []
    for shape in ("step", "ramp", "cone"):
        for frac in (0.1, 0.35, 0.6, 0.85):
            t, f, t_contact = _record(shape, frac, response)
            f = f + noise * rng.standard_normal(f.shape)
            first = int(np.argmax(f > f[0] + 1.0))
            onset = impact_onset(t, f, first, noise_sigma=noise, response=response)
            z.append((onset.time - t_contact) / onset.sigma)
    z = np.array(z)
    assert np.max(np.abs(z)) < 3.0
    assert np.sqrt(np.mean(z**2)) < 1.5


BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)


def _launch(seed: int, response: SampleResponse):
    rng = np.random.default_rng(seed)
    config = sim.sample_launch_config(rng, base=BASE, soil_onsets=("step", "step_ramp"))
    sensor = sim.sample_sensor_config(rng, imu_response=response)
    return sim.simulate_launch(seed, config, sensor)


def test_noise_low_passed_below_the_rate_is_noted_and_white_noise_is_not():
    from jaxins import events

    record, _ = _launch(5, SampleResponse())
    b, a = signal.butter(2, 0.4)  # a digital low-pass at 0.2 of the rate, noise and all
    start = signal.lfilter_zi(b, a)[:, None] * record.accel[0][None, :]
    smoothed = signal.lfilter(b, a, record.accel, axis=0, zi=start)[0]
    for accel, noted in ((record.accel, False), (smoothed, True)):
        found = events.detect_events(record.t, record.gyro, accel)
        assert any("--imu-lowpass" in note for note in found.notes) == noted
        told = events.detect_events(
            record.t, record.gyro, accel, response=SampleResponse("point", 20.0)
        )
        assert not any("--imu-lowpass" in note for note in told.notes)


def test_a_launch_read_through_a_low_pass_is_reconstructed_within_its_sigma():
    """Launches whose accelerometer and gyro pass a 20 Hz low-pass before the 100 Hz point
    reads, jumping at contact: told the response, the penetration, the impact speed and the
    impact time (the signal's) hold the truth within 3σ; read as interval means, the
    penetration reads longer by the filter's delay."""
    from jaxins import reconstruct as rc

    response = SampleResponse("point", 20.0, 2)
    told, naive = [], []
    for seed in (2, 7, 13):
        record, truth = _launch(seed, response)
        for settings, out in (
            (rc.ReconstructSettings(imu_response=response), told),
            (rc.ReconstructSettings(), naive),
        ):
            recon = rc.reconstruct(record, settings)
            out.append(
                {
                    key: (recon.values[key] - getattr(truth, attr)) / recon.sigma[key]
                    for key, attr in (
                        ("penetration_m", "penetration_m"),
                        ("impact_speed_m_s", "impact_speed_m_s"),
                        ("impact_time_s", "impact_time"),
                    )
                }
            )
    for z in told:
        assert max(abs(v) for v in z.values()) < 3.0, z
    # not told, the filter's delay reads as penetration (1.2σ longer on average here)
    gap = np.mean([z["penetration_m"] for z in naive]) - np.mean([z["penetration_m"] for z in told])
    assert gap > 0.7


def test_a_rate_jump_inside_an_interval_is_its_steps_rotation_noise():
    """:func:`jaxins.sampling.step_noise` against the rotation error of a jump at a uniform
    point of the interval, drawn: the variance of ``Δω (u - 1/2) dt`` is ``Δω² dt² / 12``,
    the density times ``dt``; the reads' own noise is taken out, a still rate gives 0."""
    from jaxins.sampling import step_noise

    dt, jump, sigma = 0.02, 0.7, 1e-3
    t = np.arange(5) * dt
    rate = np.zeros((5, 3))
    rate[3:, 1] = jump
    density = step_noise(t, rate, sigma)
    u = np.random.default_rng(0).uniform(size=200_000)
    drawn = np.var(jump * (u - 0.5) * dt)
    assert density[3, 1] * dt == pytest.approx(drawn, rel=0.01)
    assert density[3, 1] == pytest.approx((jump**2 - 2 * sigma**2) * dt / 12)
    assert np.count_nonzero(density) == 1


def test_a_point_sampled_gyro_leaves_an_honest_inclination():
    """50 Hz point reads of launches whose rates jump at contact and at the stop: read as
    interval means, one final inclination is 3.8σ off (seed 10); told the sampling, the
    step noise holds it (1.2σ), and no launch is beyond 2σ."""
    from jaxins import reconstruct as rc

    response = SampleResponse("point")
    base = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)
    z = {}
    for seed in (0, 2, 10):
        rng = np.random.default_rng(seed)
        config = sim.sample_launch_config(rng, base=base)
        sensor = sim.sample_sensor_config(rng, imu_response=response, imu_rate_hz=50.0)
        record, truth = sim.simulate_launch(seed, config, sensor)
        for told in (True, False):
            settings = rc.ReconstructSettings(imu_response=response if told else SampleResponse())
            recon = rc.reconstruct(record, settings)
            error = recon.values["final_inclination_deg"] - truth.final_inclination_deg
            z[seed, told] = error / recon.sigma["final_inclination_deg"]
    assert max(abs(z[seed, True]) for seed in (0, 2, 10)) < 2.0
    assert abs(z[10, False]) > 3.0
