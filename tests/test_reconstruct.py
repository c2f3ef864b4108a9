"""The offline reconstruction against simulator truth, its smoother cross-covariance against
a batch least-squares solution, and what it reports for records it cannot fully use."""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, replace

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from _scripts import load_experiment

import jaxins  # noqa: F401
from jaxins import ekf, launch_summary
from jaxins import quaternion as quat
from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins.ekf import EKFParams, MeasurementParams
from jaxins.params_file import read_params_file
from jaxins.record import ImuRecord

G = 9.80665
BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)  # 2001 samples, as elsewhere


def launch(seed: int, launch_kw=None, **sensor) -> tuple[ImuRecord, sim.LaunchTruth]:
    rng = np.random.default_rng(seed)
    config = sim.sample_launch_config(rng, base=BASE, **(launch_kw or {}))
    return sim.simulate_launch(seed, config, sim.sample_sensor_config(rng, **sensor))


def heading_offset(q_true, q_est) -> float:
    d = np.asarray(quat.multiply(q_true, quat.conjugate(q_est)))
    return 2.0 * math.atan2(d[3], d[0])


@pytest.fixture(scope="module")
def runs():
    out = {}
    for seed in (5, 23, 37):
        record, truth = launch(seed)
        out[seed] = (record, truth, rc.reconstruct(record))
    return out


def test_results_match_the_truth_within_their_sigma(runs):
    for seed, (_, truth, r) in runs.items():
        v, s = r.values, r.sigma
        assert r.notes == (), seed
        checks = {
            # key: (truth, absolute bound); Monte Carlo p95 (N=100, 60 s records) is about
            # 0.12 deg, 0.13 m, 0.07 m, 0.15 m, 0.014 m/s, 0.004 g
            "final_inclination_deg": (truth.final_inclination_deg, 0.25),
            "final_depth_m": (truth.final_depth_m, 0.3),
            "penetration_m": (truth.penetration_m, 0.2),
            "impact_depth_m": (truth.impact_depth_m, 0.35),
            "impact_speed_m_s": (truth.impact_speed_m_s, 0.05),
            "peak_deceleration_g": (truth.peak_deceleration_g, 0.02),
        }
        for key, (true, bound) in checks.items():
            error = v[key] - true
            assert abs(error) < bound, (seed, key, error)
            assert abs(error) < 4 * s[key], (seed, key, error, s[key])
        assert abs(v["fall_time_s"] - truth.fall_time) < 0.006
        for key, attr in (("release_time_s", "release_time"), ("stop_time_s", "stop_time")):
            assert abs(v[key] - getattr(truth, attr)) < 0.003
        # the end point relative to the start, in the frame of the initial heading
        psi = heading_offset(truth.q[0], r.core.attitude_x[0, :4])
        d = truth.position_n[-1] - truth.position_n[0]
        c, s_ = math.cos(-psi), math.sin(-psi)
        d = np.array([c * d[0] - s_ * d[1], s_ * d[0] + c * d[1], d[2]])
        error = np.asarray(v["final_position_m"]) - d
        assert np.all(np.abs(error) < 4 * np.asarray(s["final_position_m"]) + 0.02), (seed, error)
        az_error = (v["tilt_azimuth_deg"] - (truth.tilt_azimuth_deg - math.degrees(psi))) % 360
        az_error = min(az_error, 360 - az_error)
        assert az_error < 4 * s["tilt_azimuth_deg"] + 0.5, (seed, az_error)
        assert r.verdict == "within"


@pytest.mark.parametrize("long_axis", ["y", "-x", "-z"])
def test_every_long_axis_gives_the_launch_in_the_pile_frame(long_axis):
    """A launch with the IMU mounted another way round: not refused (long axis y was, on
    a round-off negative eigenvalue), the answers within 4σ of the truth, and the tilt
    azimuth and the end point measured from the pile's x axis at the start, as documented,
    whatever the mounting (long axes y and -x had them 90° off)."""
    rng = np.random.default_rng(11)
    base = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0, long_axis=long_axis)
    config = sim.sample_launch_config(rng, base=base)
    record, truth = sim.simulate_launch(11, config, sim.sample_sensor_config(rng))
    r = rc.reconstruct(record, rc.ReconstructSettings(long_axis=long_axis))
    v, s = r.values, r.sigma
    for key in ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_speed_m_s"):
        error = v[key] - getattr(truth, key)
        assert abs(error) < 4 * s[key], (key, error, s[key])
    # the truth's pile x axis at the start, in the simulator's world frame
    x_pile = np.asarray(quat.rotate(truth.q[0], quat.long_axis_matrix(long_axis)[:, 0]))
    psi = math.atan2(x_pile[1], x_pile[0])
    az_error = (v["tilt_azimuth_deg"] - (truth.tilt_azimuth_deg - math.degrees(psi))) % 360
    az_error = min(az_error, 360 - az_error)
    assert az_error < 4 * s["tilt_azimuth_deg"] + 0.5, az_error
    d = truth.position_n[-1] - truth.position_n[0]
    c, s_ = math.cos(-psi), math.sin(-psi)
    d = np.array([c * d[0] - s_ * d[1], s_ * d[0] + c * d[1], d[2]])
    error = np.asarray(v["final_position_m"]) - d
    assert np.all(np.abs(error) < 4 * np.asarray(s["final_position_m"]) + 0.02), error
    axis = {"y": "z", "-x": "y", "-z": "x"}[long_axis]  # the summary names the reference
    assert f"tilt azimuth (from body {axis} at the start)" in launch_summary.summary_markdown(r)


@pytest.mark.parametrize(
    ("seed", "amplitude", "period", "phase"),
    [(0, 0.6, 10.0, 90.0), (0, 0.3, 8.0, 0.0), (2, 0.3, 8.0, 180.0)],
)
def test_a_pile_heaving_on_its_wire_before_release(seed, amplitude, period, phase):
    """The vessel's heave carried down the wire: every sample of the hang is within the
    noise, but its velocity swings by 0.2 to 0.4 m/s.  Read as a rest, the zero-velocity
    updates of the hang put these launches' final depth 4.0 to 7.4σ off and their impact
    speed 2.8 to 4.6σ, with no note.  Now the hang is not taken for a rest (a note says why),
    gravity is read there by its direction only, and every answer is within 3σ of the truth
    with its σ no more than doubled."""
    base = sim.LaunchConfig(
        duration_s=20.0,
        release_time_s=8.0,
        hang_heave_m=amplitude,
        hang_heave_period_s=period,
        hang_heave_phase_deg=phase,
    )
    record, truth = sim.simulate_launch(seed, base, sim.SensorConfig())
    still = rc.reconstruct(sim.simulate_launch(seed, replace(base, hang_heave_m=0.0))[0])
    r = rc.reconstruct(record)
    assert r.events.moving_hang is not None
    assert any("heaving on the wire" in note for note in r.notes)
    # nothing to check the gauge's scale and the IMU's clock against: said, not hidden
    unchecked = "There is no rest before release to compare the depth gauge's change"
    assert any(note.startswith(unchecked) for note in r.notes)
    assert not any(note.startswith(unchecked) for note in still.notes)
    rest = r.events.rest_mask(record.t)
    assert np.all(np.abs(truth.velocity_n[rest, 2]) < 0.02)  # no zero-velocity update moves
    for key in ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_speed_m_s"):
        error = r.values[key] - getattr(truth, key)
        assert abs(error) < 3 * r.sigma[key], (key, error, r.sigma[key])
        assert r.sigma[key] < 2 * still.sigma[key], (key, r.sigma[key], still.sigma[key])


@pytest.mark.parametrize(
    ("kind", "lag"),
    [("interval mean", 0.05), ("lag 0.2 s", 0.2), ("lag 0.5 s", 0.5), ("lag 1.0 s", 1.0)],
)
def test_a_gauge_read_at_another_instant_than_its_stamp(kind, lag):
    """A pressure gauge that averages over its interval, or lags 0.2, 0.5 or 1 s behind a
    first-order filter: in the fall (25-33 m/s) its samples read 1.5 to 30 m shallow.  Read at
    their stamps as exact (no timing allowance, no lag state) the lagging gauges put the
    final depth and the depth at impact 5 to 9.5σ off, the averaging one up to 2.2σ; with the
    lag and its transient states of the translation block all are within 3σ, the lag is
    found (the interval mean's stands for half its 0.1 s), and the σ grows by a few per cent
    (up to 14 % behind the 1 s lag).
    (With the lag alone, a 1 s lag left the final depth up to 4.5σ shallow: the gauge still
    catching up after the stop.)"""
    gauge_reading = load_experiment("gauge_timing").gauge_reading
    exact_model = rc.ReconstructSettings(translation={"depth_timing": 0.0, "gauge_lag_sigma0": 0.0})
    for seed in (5, 23):
        record, truth = launch(seed)
        other = replace(record, depth=gauge_reading(record, truth, kind))
        r = rc.reconstruct(other)
        exact = rc.reconstruct(other, exact_model)
        still = rc.reconstruct(record)
        worst = 0.0
        for key in ("final_depth_m", "impact_depth_m", "penetration_m"):
            error = r.values[key] - getattr(truth, key)
            assert abs(error) < 3 * r.sigma[key], (seed, key, error, r.sigma[key])
            # a 1 s lag blurs the fall's gauge samples: the depth at impact's σ grows 14 %; the
            # penetration's also allows for the IMU's scale off by the gauge's disagreement
            # with it, which the lag's residual raises (+19 % behind the 0.5 s lag)
            wider = 1.25 if lag >= 1.0 or key == "penetration_m" else 1.1
            assert r.sigma[key] < wider * still.sigma[key]
            worst = max(worst, abs(exact.values[key] - getattr(truth, key)) / exact.sigma[key])
        if kind != "interval mean":  # the lag is what the model must hold
            # (or the gauge's catching up after the stop makes it disagree with the IMU's
            # change of depth, and the gauge check leaves it out: the 1 s lag)
            noted = any("The depth gauge changes by" in note for note in exact.notes)
            assert worst > 4.0 or noted, worst
            assert not any("The depth gauge changes by" in note for note in r.notes)
        found, sigma = r.gauge_lag
        assert abs(found - lag) < 3 * sigma, (seed, found, sigma)
        at_stamp, sigma0 = still.gauge_lag
        assert abs(at_stamp) < 3 * sigma0, (seed, at_stamp, sigma0)


def test_json_has_exactly_the_listed_keys(runs):
    _, _, r = runs[5]
    out = json.loads(json.dumps(r.to_json(), allow_nan=False))
    listed = {
        "final_inclination_deg",
        "tilt_azimuth_deg",
        "final_depth_m",
        "impact_depth_m",
        "penetration_m",
        "impact_time_s",
        "release_time_s",
        "stop_time_s",
        "impact_speed_m_s",
        "final_position_m",
    }
    assert set(out) == listed | {"sigma"}
    assert set(out["sigma"]) == listed
    assert len(out["final_position_m"]) == 3 and len(out["sigma"]["final_position_m"]) == 3
    # the impact time's σ is the onset estimator's; the other event times have none
    assert 0 < out["sigma"]["impact_time_s"] < 0.02
    assert out["sigma"]["release_time_s"] is None and out["sigma"]["stop_time_s"] is None
    details = json.loads(json.dumps(r.details(), allow_nan=False))
    assert details["values"]["peak_deceleration_g"] == pytest.approx(
        r.values["peak_deceleration_g"]
    )
    assert details["mode"] == "smoothed"


def test_smoothing_tightens_the_depth_at_impact_and_the_penetration(runs):
    """The final depth at rest and the inertial penetration tie the depth at impact down:
    the smoothed σ are well below the forward filter's, and the errors stay within them."""
    record, truth, smoothed = runs[23]
    filtered = rc.reconstruct(record, rc.ReconstructSettings(smoothed=False))
    for key in ("impact_depth_m", "penetration_m", "impact_speed_m_s"):
        assert smoothed.sigma[key] < 0.8 * filtered.sigma[key], key
    # the forward filter's penetration ignores the correlation of its two depths (upper bound)
    assert (
        abs(filtered.values["penetration_m"] - truth.penetration_m)
        < 4 * filtered.sigma["penetration_m"]
    )
    # the final sample is the same in both
    assert smoothed.values["final_inclination_deg"] == pytest.approx(
        filtered.values["final_inclination_deg"], abs=1e-9
    )
    traj = smoothed.trajectory()
    assert np.all(traj["depth_sigma"] <= filtered.trajectory()["depth_sigma"] + 1e-9)
    # the trajectory follows the truth
    assert np.max(np.abs(traj["depth"] - truth.depth)) < 0.5
    assert np.all(
        np.abs(traj["inclination_deg"] - np.degrees(np.asarray(quat.inclination(truth.q))))
        < 4 * traj["inclination_deg_sigma"] + 0.05
    )


def test_accelerometer_bias_states_remove_the_tilt_floor():
    """A 5 mg horizontal accelerometer bias reads as about 0.4 deg of tilt at rest; the
    10-state smoother separates it (the spin turns it against gravity), the 7-state
    cascade cannot."""
    record, truth = launch(
        61,
        launch_kw={"spin_rate_deg_s": 60.0},
        accel_bias_max_mg=0.0,
        accel_bias_mg=(5.0, -5.0, 2.0),
    )
    ten = rc.reconstruct(record)
    seven = rc.reconstruct(
        record, rc.ReconstructSettings(accel_bias_states=False, subtract_accel_bias=False)
    )
    e10 = abs(ten.values["final_inclination_deg"] - truth.final_inclination_deg)
    e7 = abs(seven.values["final_inclination_deg"] - truth.final_inclination_deg)
    assert e7 > 0.1
    assert e10 < 0.3 * e7
    assert e10 < 3 * ten.sigma["final_inclination_deg"] + 0.01
    bias = ten.core.attitude_x[0, 7:10]
    assert np.all(np.abs(bias - truth.accel_bias) < 1.5e-3 * G)


@dataclass(frozen=True)
class _ConstantVelocity:
    """x = [position, velocity], input: acceleration (a linear model)."""

    def f(self, x, u, s, theta):
        return jnp.stack([x[1], u])

    def noise_input(self, x, u, s, theta):
        return jnp.eye(2, dtype=x.dtype)

    def null_space(self, x):
        return jnp.zeros((2, 0), dtype=x.dtype)

    def constrain(self, x_prior, x_post):
        return x_post, jnp.eye(2, dtype=x_post.dtype)


@dataclass(frozen=True)
class _Position:
    def h(self, x, u, theta):
        return x[:1]

    def valid(self, z, u, theta):
        return jnp.asarray(True)


@pytest.mark.parametrize("segment", [None, 7])
def test_cross_covariance_matches_the_batch_solution(segment):
    """``Cov(x_k, x_N | all)`` and the smoothed covariances of
    :func:`jaxins.ekf.filter_smooth` (in one pass, and by segments of 7 samples that do not
    divide the 30) against the inverse of the joint information matrix of all states
    (linear-Gaussian model with the filter's own transitions and process covariances)."""
    rng = np.random.default_rng(4)
    n = 30
    t = np.cumsum(np.concatenate([[0.0], rng.uniform(0.05, 0.2, n - 1)]))
    z = rng.normal(size=(n, 1))
    z[rng.uniform(size=n) < 0.4] = np.nan
    params = EKFParams(
        x0=jnp.array([0.0, 1.0]),
        P0=jnp.diag(jnp.array([0.5, 2.0])),
        Q=jnp.diag(jnp.array([0.01, 0.3])),
        measurements=(MeasurementParams(R=jnp.eye(1) * 0.2),),
    )
    dyn = _ConstantVelocity()
    u = jnp.asarray(rng.normal(size=n))
    result = ekf.filter(dyn, (_Position(),), params, t, u, (z,))
    run = ekf.filter_smooth(
        dyn,
        (_Position(),),
        params,
        t,
        u,
        (z,),
        keep=lambda x, P, M, u: (P, M),
        cross=True,
        segment=segment,
    )
    smoothed_P, M = (np.asarray(a) for a in run.kept)
    Phi = np.asarray(result.transition)
    P_post, P_prior = np.asarray(result.P_post), np.asarray(result.P_prior)
    info = np.zeros((2 * n, 2 * n))
    info[:2, :2] += np.linalg.inv(np.asarray(params.P0))
    for k in range(1, n):
        Qk = P_prior[k] - Phi[k] @ P_post[k - 1] @ Phi[k].T
        A = np.zeros((2, 2 * n))
        A[:, 2 * (k - 1) : 2 * k] = -Phi[k]
        A[:, 2 * k : 2 * k + 2] = np.eye(2)
        info += A.T @ np.linalg.inv(Qk) @ A
    H = np.array([[1.0, 0.0]])
    for k in range(n):
        if np.isfinite(z[k, 0]):
            info[2 * k : 2 * k + 2, 2 * k : 2 * k + 2] += H.T @ H / 0.2
    joint = np.linalg.inv(info)
    for k in range(n):
        block = joint[2 * k : 2 * k + 2, 2 * (n - 1) :]
        np.testing.assert_allclose(M[k], block, rtol=1e-6, atol=1e-10)
        np.testing.assert_allclose(
            smoothed_P[k], joint[2 * k : 2 * k + 2, 2 * k : 2 * k + 2], rtol=1e-6
        )


def test_no_depth_channel():
    record, truth = launch(5)
    blind = ImuRecord(t=record.t, gyro=record.gyro, accel=record.accel, depth=None)
    r = rc.reconstruct(blind)
    assert r.values["final_depth_m"] is None and r.values["impact_depth_m"] is None
    assert r.sigma["final_depth_m"] is None
    assert "no depth channel" in " ".join(r.notes)
    # the penetration and the vertical path come from the IMU (two ZUPTs) alone
    assert abs(r.values["penetration_m"] - truth.penetration_m) < 0.3
    dz = truth.position_n[-1, 2] - truth.position_n[0, 2]
    assert abs(r.values["final_position_m"][2] - dz) < 4 * r.sigma["final_position_m"][2] + 0.1
    assert abs(r.values["final_inclination_deg"] - truth.final_inclination_deg) < 0.25
    assert np.all(np.isnan(r.trajectory()["depth"]))


def test_saturated_accelerometer():
    record, truth = launch(37, accel_range_g=2.0)
    r = rc.reconstruct(record)
    for key in ("penetration_m", "impact_depth_m", "impact_speed_m_s", "final_position_m"):
        assert r.values[key] is None and r.sigma[key] is None, key
    assert r.values["peak_deceleration_g"] is None
    assert "saturated" in " ".join(r.notes)
    # what does not integrate through the clipped samples is still there
    assert abs(r.values["final_inclination_deg"] - truth.final_inclination_deg) < 0.25
    assert abs(r.values["final_depth_m"] - truth.final_depth_m) < 4 * r.sigma["final_depth_m"]
    assert abs(r.values["impact_time_s"] - truth.impact_time) < 0.005


def test_record_without_rests():
    record, truth = launch(23)
    keep = (record.t > truth.release_time + 1.0) & (record.t < truth.stop_time - 0.5)
    part = ImuRecord(
        t=record.t[keep], gyro=record.gyro[keep], accel=record.accel[keep], depth=record.depth[keep]
    )
    r = rc.reconstruct(part)
    for key in (
        "final_inclination_deg", "tilt_azimuth_deg", "final_depth_m", "penetration_m",
        "release_time_s", "stop_time_s", "final_position_m",
    ):  # fmt: skip
        assert r.values[key] is None, key
    assert r.verdict == "unknown"
    text = " ".join(r.notes)
    assert "does not start with the pile at rest" in text
    assert "does not end with the pile at rest" in text
    t0 = record.t[keep][0]
    assert abs(r.values["impact_time_s"] - (truth.impact_time - t0)) < 0.005
    # the gauge alone (noisy at 1.6 m) still places the impact
    assert abs(r.values["impact_depth_m"] - truth.impact_depth_m) < 4 * r.sigma["impact_depth_m"]


def test_bench_record():
    record, truth = sim.simulate_bench(
        8, sim.BenchConfig(duration_s=20.0, long_axis="z", tilt_deg=1.2, depth_m=30.0)
    )
    r = rc.reconstruct(record)
    assert r.events.static
    assert abs(r.values["final_inclination_deg"] - truth.final_inclination_deg) < 0.45
    assert abs(r.values["final_depth_m"] - 30.0) < 4 * r.sigma["final_depth_m"]
    for key in ("impact_time_s", "penetration_m", "impact_depth_m", "impact_speed_m_s"):
        assert r.values[key] is None
    assert "at rest throughout" in " ".join(r.notes)


def test_params_file(tmp_path):
    good = tmp_path / "good.json"
    good.write_text(
        json.dumps(
            {
                "format": "jaxins-params/1",
                "attitude": {"accel_sigma": 0.07, "gyro_bias_walk": 2e-5},
                "translation": {"depth_sigma": 1.2},
                "stderr": {"attitude": {"accel_sigma": 0.001}},
                "meta": {"source": "test"},
            }
        )
    )
    params = read_params_file(good)
    attitude, translation = params.attitude, params.translation
    assert attitude == {"accel_sigma": 0.07, "gyro_bias_walk": 2e-5}
    assert translation == {"depth_sigma": 1.2}
    record, _ = launch(5)
    prep = rc.prepare(record, rc.ReconstructSettings(attitude=attitude, translation=translation))
    assert prep.noise["accel_sigma"] == 0.07 and prep.noise["accel_sigma_source"] == "given"
    np.testing.assert_allclose(np.asarray(prep.attitude.measurements[0].R), 0.07**2 * np.eye(3))
    np.testing.assert_allclose(np.asarray(prep.translation.measurements[0].R), [[1.44]])
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "jaxins-params/1", "attitude": {"q0": [1, 0, 0, 0]}}))
    with pytest.raises(ValueError, match="unknown parameter 'q0'"):
        read_params_file(bad)
    wrong = tmp_path / "wrong.json"
    wrong.write_text(json.dumps({"attitude": {}}))
    with pytest.raises(ValueError, match="not a jaxins-params/2 file"):
        read_params_file(wrong)


def test_memory_is_checked_up_front_with_an_interval_that_fits(runs):
    record, _truth, recon = runs[5]
    prep = recon.prepared
    rc.check_memory(prep, available=rc.memory_needed(record.n) + 1.0)  # fits: nothing
    with pytest.raises(ValueError, match=r"needs about .* GB .*--interval \d+:\d+") as info:
        rc.check_memory(prep, available=rc.memory_needed(record.n) - 1e6)
    start, end = map(float, str(info.value).split("--interval ")[-1].split(" ")[0].split(":"))
    ev = recon.events
    assert start <= ev.release_time - 1.0 and end >= ev.stop_time + 1.0
    # beyond ekf.SEGMENTED_FROM samples only what CoreResult keeps grows with the record
    longest_stored = ekf.SEGMENTED_FROM

    def grows(n):
        return rc.memory_needed(n) - rc.BASE_BYTES

    assert grows(longest_stored + 1) < grows(longest_stored) / 4  # the scale-error runs kept
    alone = rc.memory_needed(longest_stored + 1, variants=False) - rc.BASE_BYTES
    assert alone < grows(longest_stored) / 10
    assert rc.memory_needed(10_000_000) == rc.memory_needed(10_000_000, smoothed=False)


def test_an_interval_of_the_record_reconstructs_the_same_launch(runs):
    record, truth, recon = runs[23]
    ev = recon.events
    part = record.window(ev.release_time - 2.0, record.duration)
    assert part.n < record.n and part.t[0] >= record.t[0]
    assert "samples before it" in part.warnings[-1]
    cut = rc.reconstruct(part)
    assert any(note.startswith("Only the interval") for note in cut.notes)
    for key in ("final_inclination_deg", "penetration_m"):
        assert abs(cut.values[key] - truth.__getattribute__(key)) < 3 * cut.sigma[key]
    with pytest.raises(ValueError, match="holds 0 samples"):
        record.window(1e6, 2e6)
    with pytest.raises(ValueError, match="T0 < T1"):
        record.window(5.0, 1.0)


def test_summary_numbers_keep_two_significant_figures_of_their_sigma():
    assert launch_summary.format_value(1.8974, 0.002, "g", 2) == "1.8974 ± 0.0020 g"
    assert launch_summary.format_value(36.1, 0.5, "m", 2) == "36.10 ± 0.50 m"
    assert launch_summary.format_value(5.546, None, "s") == "5.546 s"
    listed = launch_summary.format_value([1.0, 2.0], [0.004, 0.2], "m", 2)
    assert listed == "(1.0000, 2.0000) ± (0.0040, 0.2000) m"
    assert launch_summary.format_value(None, 1.0, "m") == "not estimated"


def test_the_summary_opens_with_the_answer_and_its_95_percent_intervals(runs):
    _record, _truth, recon = runs[37]
    text = launch_summary.summary_markdown(recon)
    head = text.split("RTS-smoothed")[0]
    for name in ("final inclination", "penetration of the IMU", "final depth of the IMU"):
        assert name in head
    v, e = recon.values["final_inclination_deg"], recon.sigma["final_inclination_deg"]
    low, high = rc.inclination_interval(v, e)
    assert f"{low:.3f} to {high:.3f} °" in head
    assert low == pytest.approx(v - 1.96 * e, abs=0.02 * e)  # far from the vertical
    assert high == pytest.approx(v + 1.96 * e, abs=0.02 * e)
    p = rc.probability_over(v, e, recon.prepared.settings.tolerance_deg)
    assert p == pytest.approx(0.5 * math.erfc((3.0 - v) / (e * math.sqrt(2))))
    assert f"P(inclination > 3°) {launch_summary.format_probability(p, relation=True)}" in head
    assert rc.probability_over(None, 1.0, 3.0) is None
    assert rc.probability_over(4.0, 0.0, 3.0) == 1.0


def test_the_inclination_interval_holds_the_truth_near_the_vertical():
    """The Neyman interval of :func:`jaxins.reconstruct.inclination_interval`, over tilt
    vectors drawn with an isotropic Gaussian error about true inclinations from 0 to 5σ:
    never below 0, and holding the truth in at least 95 % of the draws, within three binomial
    standard errors, at every one (measured over 3,000 draws each: 97–98 % up to 2.5σ, where
    the top is kept from shrinking, 95 % beyond; ``value ± 1.96σ`` held a true 0 in 85 %:
    the estimate's size is Rayleigh there)."""
    rng = np.random.default_rng(5)
    sigma, n = 0.04, 400
    for true in (0.0, 0.04, 0.08, 0.2):
        e = sigma * rng.standard_normal((n, 2))
        value = np.hypot(true + e[:, 0], e[:, 1])
        bounds = np.array([rc.inclination_interval(float(x), sigma) for x in value])
        assert (bounds[:, 0] >= 0).all() and (bounds[:, 0] < bounds[:, 1]).all()
        held = np.mean((bounds[:, 0] <= true) & (true <= bounds[:, 1]))
        assert 0.95 - 3 * math.sqrt(0.95 * 0.05 / n) <= held <= 0.995, (true, held)
    # a vertical pile: from 0, and below an estimate of σ the same top (2.64σ)
    assert rc.inclination_interval(0.023, 0.042)[0] == 0.0
    assert rc.inclination_interval(0.0, 0.042)[1] == pytest.approx(
        rc.inclination_interval(0.042, 0.042)[1]
    )
    assert 2.5 * 0.042 < rc.inclination_interval(0.0, 0.042)[1] < 3.0 * 0.042
    # far out, ±1.96σ (and no loss of precision at 1e5 σ)
    assert rc.inclination_interval(1.5, 1e-5) == pytest.approx((1.5 - 1.96e-5, 1.5 + 1.96e-5))


def test_segmented_smoother_gives_the_same_numbers_in_memory_that_grows_only_by_what_is_kept(
    runs,
):
    """:func:`jaxins.reconstruct.reconstruct_core` by segments of 64 samples (which do not
    divide the record) against one segment: the same steps in the same order, so the same
    numbers to round-off; and the same scratch memory (XLA's temporaries) for the record and
    for its first half: only what :class:`jaxins.reconstruct.CoreResult` keeps grows with the
    length, at most 580 bytes a sample (float64), not the ~8 kB of every step's covariances.
    Without the scale-error and gauge runs, which a record of more than ``SCALE_RUNS_UP_TO``
    samples skips (with them: 1,227 bytes a sample kept and about 860 of scratch; the peak
    grows by about 1.3 kB, ``BYTES_PER_SAMPLE``; they are batched with the translation block
    and segmented alike).  Without smoothing, :func:`jaxins.ekf.filter_smooth` by segments of
    577 samples against :func:`jaxins.ekf.filter`.  (One test: the segmented program
    compiled for its memory is the one whose numbers are compared.)"""
    _record, _truth, recon = runs[5]
    prep = recon.prepared
    n = prep.inputs.t.shape[0]
    assert n % 64 and (n // 2) % 64  # a last, shorter segment in both
    single = prep.inputs._replace(accel_scale=None)

    def compiled(m):
        inputs = jax.tree.map(lambda a: a[:m] if a.ndim and a.shape[0] == n else a, single)
        return rc.reconstruct_core.lower(
            prep.attitude, prep.translation, inputs, segment=64
        ).compile()

    segmented, half = compiled(n), compiled(n // 2)
    whole_memory, half_memory = segmented.memory_analysis(), half.memory_analysis()
    assert whole_memory.temp_size_in_bytes <= 1.1 * half_memory.temp_size_in_bytes + 1e5
    kept = whole_memory.output_size_in_bytes - half_memory.output_size_in_bytes
    assert kept / (n - n // 2) <= 580, kept / (n - n // 2)

    # the reconstruction's own run (compiled for it): its first translation run is the
    # record as read, without the scale-error and gauge runs beside it
    whole = rc.reconstruct_core(prep.attitude, prep.translation, prep.inputs)
    assert whole.translation_variants is not None
    whole = whole._replace(translation_variants=None)
    parts = segmented(prep.attitude, prep.translation, single)
    for (path, a), b in zip(
        jax.tree_util.tree_leaves_with_path(whole), jax.tree.leaves(parts), strict=True
    ):
        np.testing.assert_allclose(
            np.asarray(b), np.asarray(a), rtol=1e-12, atol=1e-15, err_msg=jax.tree_util.keystr(path)
        )
    dyn, meas, params, t, gyro, obs = rc._attitude_problem(prep.attitude, prep.inputs)
    forward = ekf.filter(dyn, meas, params, t, gyro, obs, store="marginal")
    run = ekf.filter_smooth(
        dyn, meas, params, t, gyro, obs, keep=lambda x, P, M, u: x, smooth=False, segment=577
    )
    np.testing.assert_allclose(np.asarray(run.kept), np.asarray(forward.x_post), rtol=1e-12)
    np.testing.assert_allclose(np.asarray(run.P_final), np.asarray(forward.P_final), rtol=1e-12)
    first = np.diagonal(np.asarray(run.P_first))
    np.testing.assert_allclose(first, np.asarray(forward.P_post[0]), rtol=1e-12)


def test_a_gyro_clipped_by_a_fast_spin_leaves_an_honest_inclination():
    """A spin of 450 °/s past the gyro's 250 °/s range loses the rotation about the long axis
    through the fall.  Read as it was, the gyro's link between the rests put the final
    inclination 14 to 52σ off (or the record was refused as a gyro in °/s); with the clipped
    axis's rotation unknown and its shortfall filled in, the inclination is within 3σ and
    the tilt azimuth and end point, which need that rotation, are not given."""
    for seed in (1, 3, 4):
        record, truth = launch(seed, {"spin_rate_deg_s": 450.0, "final_tilt_deg": 2.5})
        assert truth.saturated_gyro > 300
        r = rc.reconstruct(record)
        z = (r.values["final_inclination_deg"] - truth.final_inclination_deg) / r.sigma[
            "final_inclination_deg"
        ]
        assert abs(z) < 3.0, (seed, z)
        assert r.values["tilt_azimuth_deg"] is None and r.values["final_position_m"] is None
        assert any("gyro clipped at its range" in note for note in r.notes)
        for key in ("final_depth_m", "penetration_m", "impact_speed_m_s"):
            assert abs(r.values[key] - getattr(truth, key)) < 3.0 * r.sigma[key], (seed, key)
        # the same record with the clipping ignored (a range beyond any reading)
        blind = rc.reconstruct(
            record, rc.ReconstructSettings(gyro_range=1e9, accept_inconsistent=True)
        )
        z = (blind.values["final_inclination_deg"] - truth.final_inclination_deg) / blind.sigma[
            "final_inclination_deg"
        ]
        assert abs(z) > 10.0, (seed, z)


def test_a_launch_hanging_in_heave_at_30_hz_is_not_refused():
    """A Monte Carlo launch (30 Hz, heave 0.76 m, spin, no rest before release) whose
    translation block started from a 30 m/s velocity prior: its variances spanned 10¹¹, the
    predicted covariance lost its positive definiteness through the impact and the record
    was refused.  From the hang's prior it reconstructs within its σ."""
    draw = 62 * 1_000_003 + 38  # jaxins montecarlo 60 --seed 62 (README, heave)
    rng = np.random.default_rng([draw, 0])
    launch = sim.sample_launch_config(
        rng,
        max_final_tilt_deg=15.0,
        soil_onsets=sim.SOIL_ONSETS,
        long_axes=("x", "-y"),
        heave_max_m=2.0,
        spin_max_deg_s=200.0,
    )
    sensor = sim.sample_sensor_config(
        rng,
        scale_error_max=0.003,
        misalignment_max_rad=1e-3,
        accel_bias_walk_max_mg_sqrt_s=0.5,
        gyro_bias_walk_max_deg_s_sqrt_s=0.005,
        imu_rates_hz=(30.0, 100.0, 250.0),
    )
    record, truth = sim.simulate_launch(draw * 7, launch, sensor)
    assert sensor.imu_rate_hz == 30.0 and launch.hang_heave_m > 0.7
    r = rc.reconstruct(record, rc.ReconstructSettings(long_axis=truth.long_axis))
    assert r.events.moving_hang is not None
    for key in ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_speed_m_s"):
        error = r.values[key] - getattr(truth, key)
        assert abs(error) < 3 * r.sigma[key], (key, error, r.sigma[key])
