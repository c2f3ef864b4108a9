"""Monte Carlo: batched (vmapped) results equal one-by-one reconstructions, the statistics
equal a direct computation, and the command runs."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import jaxins  # noqa: F401
from jaxins import montecarlo as mc
from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins.cli import main

BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)  # 2001 samples, as elsewhere


@pytest.fixture(autouse=True)
def _no_compilation_cache(monkeypatch):
    monkeypatch.setenv("JAXINS_CACHE_DIR", "off")


def test_error_statistics_by_hand():
    e = np.array([0.1, -0.3, 0.2, np.nan, -0.05])
    s = np.array([0.2, 0.1, 0.25, 0.1, np.nan])
    st = mc.error_statistics(e, s)
    assert st["n"] == 4
    assert st["median_abs"] == pytest.approx(0.15)
    # |e| sorted 0.05, 0.1, 0.2, 0.3: the 95th percentile sits 0.85 of the way from 0.2 to 0.3
    assert st["p95_abs"] == pytest.approx(0.285)
    assert st["mean"] == pytest.approx(-0.0125)
    assert st["rms"] == pytest.approx(math.sqrt((0.01 + 0.09 + 0.04 + 0.0025) / 4))
    # where both are finite: 0.1 <= 0.2 yes, 0.3 <= 0.1 no, 0.2 <= 0.25 yes (2σ: 0.3 > 0.2)
    assert st["within_1sigma"] == pytest.approx(2 / 3)
    assert st["within_2sigma"] == pytest.approx(2 / 3)
    assert mc.error_statistics(np.full(3, np.nan))["median_abs"] is None


@pytest.fixture(scope="module")
def batch():
    draws = mc.draw_launches(3, seed=7, launch_options={"base": BASE})
    settings = rc.ReconstructSettings()
    prepared = [rc.prepare(record, settings) for _, record, _ in draws]
    # batches of 2: the second one is padded with a copy of the last record
    summaries = mc.reconstruct_batch(prepared, batch_size=2)
    return draws, prepared, summaries, mc.summarise(draws, prepared, summaries, settings)


def test_batched_results_equal_single_reconstructions(batch):
    draws, _, _, result = batch
    assert len(set(result.draws)) == 3
    for i, (_, record, truth) in enumerate(draws):
        single = rc.reconstruct(record)
        for key in ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_depth_m"):
            assert result.estimate[key][i] == pytest.approx(single.values[key], rel=1e-9)
            assert result.sigma[key][i] == pytest.approx(single.sigma[key], rel=1e-7)
            assert result.truth[key][i] == getattr(truth, mc.COMPARED[key])


def test_statistics_equal_a_direct_computation(batch):
    _, _, _, result = batch
    for key in ("final_inclination_deg", "final_depth_m", "penetration_m"):
        e = result.estimate[key] - result.truth[key]
        s = result.sigma[key]
        assert np.all(np.isfinite(e))
        st = result.statistics[key]
        assert st["n"] == 3
        assert st["median_abs"] == pytest.approx(np.sort(np.abs(e))[1])
        a = np.sort(np.abs(e))
        assert st["p95_abs"] == pytest.approx(a[1] + 0.9 * (a[2] - a[1]))
        assert st["within_1sigma"] == pytest.approx(np.mean(np.abs(e) <= s))
        assert st["within_2sigma"] == pytest.approx(np.mean(np.abs(e) <= 2 * s))
    # the azimuth error is wrapped
    e = result.errors("tilt_azimuth_deg")
    assert np.all(np.abs(e[np.isfinite(e)]) <= 180.0)
    rep = mc.report(result)
    assert not rep["enough_launches_for_targets"]
    assert set(rep["targets"]) == set(mc.TARGETS)


def test_montecarlo_command(tmp_path, capsys):
    out_dir = tmp_path / "mc"
    code = main(
        [
            "montecarlo", "2", "--seed", "7", "--batch-size", "2", "--duration", "20",
            "--release", "4", "--out", str(out_dir), "--json",
        ]
    )  # fmt: skip
    out, err = capsys.readouterr()
    assert code == 0
    report = json.loads(out)
    assert report["n"] == 2
    assert report["statistics"]["penetration_m"]["n"] == 2
    assert "reconstructed 2 of 2 launches" in err
    rows = (out_dir / "launches.csv").read_text().splitlines()
    assert len(rows) == 3
    assert rows[0].startswith("draw,onset,rate_hz,long_axis,final_inclination_deg_true")
    for row in rows[1:]:
        onset, rate, axis = row.split(",")[1:4]
        assert onset in sim.SOIL_ONSETS and rate == "100" and axis == "z"
    assert (out_dir / "errors.png").read_bytes()[:4] == b"\x89PNG"
    assert main(["montecarlo", "0"]) == 2


def test_montecarlo_by_onset_and_rate(tmp_path, capsys):
    """Four launches over two onsets and two rates: the groups partition the draws, each
    carries the binomial standard error of its size, and bad --onsets/--rates exit 2."""
    out_dir = tmp_path / "mc"
    code = main(
        [
            "montecarlo", "4", "--seed", "3", "--batch-size", "2", "--duration", "20",
            "--release", "4", "--out", str(out_dir), "--json", "--no-figures",
            "--onsets", "step,cone", "--rates", "50,200",
        ]
    )  # fmt: skip
    out, _ = capsys.readouterr()
    assert code == 0
    report = json.loads(out)
    by_onset, by_rate = report["by_onset"], report["by_rate_hz"]
    assert set(by_onset) <= {"step", "cone"} and set(by_rate) <= {"50", "200"}
    assert sum(g["penetration_m"]["n"] for g in by_onset.values()) == 4
    assert sum(g["penetration_m"]["n"] for g in by_rate.values()) == 4
    for group in by_onset.values():
        n = group["penetration_m"]["n"]
        assert group["penetration_m"]["within_2sigma_se"] == pytest.approx((0.95 * 0.05 / n) ** 0.5)
    for bad in (
        ["--onsets", "spike"], ["--rates", "fast"], ["--rates", "0"],
        ["--scale-error-max", "-0.001"], ["--scale-error-max", "3"],
        ["--misalignment-max", "nan"], ["--accel-walk-max", "-0.1"], ["--gyro-walk-max", "inf"],
        ["--clock-error-max", "1"], ["--gauge-scale-max", "-0.01"],
    ):  # fmt: skip
        assert main(["montecarlo", "2", *bad]) == 2
        assert "error:" in capsys.readouterr().err


def test_montecarlo_over_mountings(capsys):
    """Launches drawn over IMU mountings: each reconstructed with its own long axis (with the
    settings' one, a launch mounted along -x would read about 90° of inclination), grouped
    by it, within the accuracy of a z-mounted launch; a bad --long-axes exits 2."""
    code = main(
        [
            "montecarlo", "4", "--seed", "5", "--batch-size", "2", "--duration", "20",
            "--release", "4", "--json", "--no-figures", "--long-axes", "-x,y",
        ]
    )  # fmt: skip
    out, _ = capsys.readouterr()
    assert code == 0
    report = json.loads(out)
    groups = report["by_long_axis"]
    assert set(groups) <= {"-x", "y"}
    assert sum(g["penetration_m"]["n"] for g in groups.values()) == 4
    st = report["statistics"]
    # the bounds of test_reconstruct's launches mounted along z
    assert st["final_inclination_deg"]["p95_abs"] < 0.25
    assert st["final_depth_m"]["p95_abs"] < 0.3
    assert st["penetration_m"]["p95_abs"] < 0.2
    assert st["tilt_azimuth_deg"]["n"] == 4
    for bad in ("w", "x,,q", ""):
        assert main(["montecarlo", "2", "--long-axes", bad]) == 2
        assert "--long-axes must name" in capsys.readouterr().err


def test_montecarlo_draws_calibration_errors(monkeypatch):
    """--scale-error-max, --misalignment-max, the walks, --clock-error-max and
    --gauge-scale-max reach the sensor sampler in its units."""
    from jaxins import montecarlo as mc

    seen = {}

    def fake(n, **kwargs):
        seen.update(kwargs["sensor_options"])
        raise ValueError("stop here")

    monkeypatch.setattr(mc, "run_montecarlo", fake)
    code = main(["montecarlo", "2", "--scale-error-max", "0.003", "--misalignment-max", "1"])
    assert code == 2
    assert seen["scale_error_max"] == 0.003 and seen["misalignment_max_rad"] == pytest.approx(1e-3)
    code = main(["montecarlo", "2", "--accel-walk-max", "0.5", "--gyro-walk-max", "0.005"])
    assert code == 2
    assert seen["accel_bias_walk_max_mg_sqrt_s"] == 0.5
    assert seen["gyro_bias_walk_max_deg_s_sqrt_s"] == 0.005
    code = main(["montecarlo", "2", "--clock-error-max", "0.01", "--gauge-scale-max", "0.02"])
    assert code == 2
    assert seen["clock_error_max"] == 0.01 and seen["gauge_scale_max"] == 0.02


def test_sensor_draws_bias_walks_last():
    """Bias walks are drawn uniformly in 0 to their maxima, after every other draw: the rest
    of a seed's sensor is the one drawn without them."""
    plain = sim.sample_sensor_config(7)
    walked = [
        sim.sample_sensor_config(
            seed, accel_bias_walk_max_mg_sqrt_s=0.5, gyro_bias_walk_max_deg_s_sqrt_s=0.005
        )
        for seed in range(7, 40)
    ]
    assert (
        dataclasses.replace(
            walked[0],
            accel_bias_rw_mg_sqrt_s=plain.accel_bias_rw_mg_sqrt_s,
            gyro_bias_rw_deg_s_sqrt_s=plain.gyro_bias_rw_deg_s_sqrt_s,
        )
        == plain
    )
    accel = np.array([w.accel_bias_rw_mg_sqrt_s for w in walked])
    gyro = np.array([w.gyro_bias_rw_deg_s_sqrt_s for w in walked])
    assert (accel > 0).all() and (accel < 0.5).all() and np.ptp(accel) > 0.25
    assert (gyro > 0).all() and (gyro < 0.005).all() and np.ptp(gyro) > 0.0025


def test_montecarlo_draws_a_heaving_hang(monkeypatch, capsys):
    """--heave-max reaches the launch sampler in metres, which draws the heave last (the
    other draws are those without it); a negative value exits 2."""
    seen = {}

    def fake(n, **kwargs):
        seen.update(kwargs["launch_options"])
        raise ValueError("stop here")

    monkeypatch.setattr(mc, "run_montecarlo", fake)
    assert main(["montecarlo", "2", "--heave-max", "0.8"]) == 2
    assert seen["heave_max_m"] == 0.8
    assert main(["montecarlo", "2", "--heave-max", "-1"]) == 2
    assert "--heave-max must be >= 0" in capsys.readouterr().err
    still = sim.sample_launch_config(9)
    heaving = sim.sample_launch_config(9, heave_max_m=0.8)
    assert still.hang_heave_m == 0.0 and 0.0 < heaving.hang_heave_m <= 0.8
    assert 5.0 <= heaving.hang_heave_period_s <= 15.0
    heave = ("hang_heave_m", "hang_heave_period_s", "hang_heave_phase_deg")
    assert dataclasses.replace(heaving, **{k: getattr(still, k) for k in heave}) == still


def test_a_launch_whose_filters_break_down_is_refused_not_counted(batch):
    """A gyro reading of 200 rad/s for three samples (what a clip's "shortfall" was once
    filled with) turns the translation block's covariance indefinite: ``jaxins reconstruct``
    refuses the record, and the batch leaves it out of the statistics with a note and counts
    it, by the same rule (:func:`jaxins.reconstruct.unhealthy_samples`)."""
    draws, prepared, summaries, _ = batch
    good = prepared[0]
    gyro = np.asarray(good.inputs.gyro).copy()
    k = int(np.searchsorted(np.asarray(good.inputs.t), draws[0][2].impact_time)) - 10
    gyro[k : k + 3, 0] = -200.0
    bad = dataclasses.replace(
        good, problem=good.problem._replace(inputs=good.inputs._replace(gyro=gyro))
    )
    core_fn, _ = rc.compiled_reconstruction(bad)
    core = core_fn(bad.attitude, bad.translation, bad.inputs)
    with pytest.raises(ValueError, match=r"non-finite|broke down"):
        rc.check_health(core, np.asarray(bad.inputs.t))
    both = mc.reconstruct_batch([bad, good], batch_size=2)
    result = mc.summarise(draws[:2], [bad, good], both, rc.ReconstructSettings())
    assert result.refused == 1 and mc.REFUSED_NOTE in result.notes[0]
    assert np.isnan(result.estimate["final_depth_m"][0])
    alone, _, _ = rc.results_from_summary(good, summaries[0])
    assert result.estimate["final_depth_m"][1] == alone["final_depth_m"]
    assert result.statistics["final_depth_m"]["n"] == 1
    assert mc.report(result)["refused"] == 1
    assert "1 of 2 launches refused" in mc.format_table(result)
