"""``jaxins reconstruct``: JSON keys and values, files written, bad input (exit 0 with nulls
and a sentence), unreadable input (exit 2)."""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest

import jaxins  # noqa: F401
from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.reconstruct import RESULT_KEYS
from jaxins.reconstruct_plots import FIGURES
from jaxins.record import ImuRecord
from jaxins.records import write_record

G = 9.80665
BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)  # 2001 samples, as elsewhere


@pytest.fixture(autouse=True)
def _no_compilation_cache(monkeypatch):
    monkeypatch.setenv("JAXINS_CACHE_DIR", "off")


def launch(seed: int, **sensor) -> tuple[ImuRecord, sim.LaunchTruth]:
    rng = np.random.default_rng(seed)
    config = sim.sample_launch_config(rng, base=BASE)
    return sim.simulate_launch(seed, config, sim.sample_sensor_config(rng, **sensor))


def run(capsys, *args) -> tuple[int, str, str]:
    code = main(["reconstruct", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_values_and_files(tmp_path, capsys):
    record, truth = launch(5)
    path = tmp_path / "launch.csv"
    write_record(path, record)
    out_dir = tmp_path / "out"
    code, out, err = run(capsys, path, "--json", "--out", out_dir)
    assert code == 0
    result = json.loads(out)
    assert set(result) == set(RESULT_KEYS) | {"sigma"}
    assert set(result["sigma"]) == set(RESULT_KEYS)
    assert abs(result["final_inclination_deg"] - truth.final_inclination_deg) < 0.25
    assert abs(result["final_depth_m"] - truth.final_depth_m) < 0.3
    assert abs(result["penetration_m"] - truth.penetration_m) < 0.2
    assert abs(result["impact_time_s"] - truth.impact_time) < 0.005
    assert result["sigma"]["penetration_m"] > 0
    # progress on stderr, nothing else on stdout
    assert "compilation" in err and "note:" not in err
    assert len(out.strip().splitlines()) == 1
    with open(out_dir / "trajectory.csv", newline="") as handle:
        rows = list(csv.reader(handle))
    estimated = ["x", "y", "z", "depth", "vx", "vy", "vz", "q0", "q1", "q2", "q3"]
    estimated.append("inclination_deg")
    expected = ["t"] + [c for name in estimated for c in (name, name + "_sigma")]
    assert rows[0] == expected
    assert len(rows) == record.n + 1
    data = np.array(rows[1:], dtype=float)
    assert np.max(np.abs(data[:, expected.index("depth")] - truth.depth)) < 0.5
    assert np.all(data[:, expected.index("inclination_deg_sigma")] > 0)
    for name in FIGURES:
        assert (out_dir / f"{name}.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "WITHIN" in (out_dir / "summary.md").read_text()
    details = json.loads((out_dir / "result.json").read_text())
    assert details["verdict"] == "within" and details["mode"] == "smoothed"
    assert details["rest_before_s"][1] == pytest.approx(truth.release_time, abs=0.002)


def test_text_output_filtered_and_tolerance(tmp_path, capsys):
    record, truth = launch(23)
    path = tmp_path / "launch.npz"
    write_record(path, record)
    out_dir = tmp_path / "out"
    code, out, _ = run(
        capsys, path, "--out", out_dir, "--no-figures", "--filtered", "--tolerance", "0.05"
    )
    assert code == 0
    assert "OUTSIDE the 0.05° verticality tolerance" in out
    assert "forward-filtered" in out
    details = json.loads((out_dir / "result.json").read_text())
    assert details["mode"] == "filtered" and details["verdict"] == "outside"
    assert truth.final_inclination_deg > 0.3


def _bench(tmp_path):
    record, _ = sim.simulate_bench(
        8, sim.BenchConfig(duration_s=20.0, long_axis="z", tilt_deg=1.2, depth_m=30.0)
    )
    return record


def _no_depth(tmp_path):
    record, _ = launch(5)
    return ImuRecord(t=record.t, gyro=record.gyro, accel=record.accel)


def _saturated(tmp_path):
    return launch(37, accel_range_g=2.0)[0]


def _no_rest(tmp_path):
    record, truth = launch(23)
    keep = (record.t > truth.release_time + 1.0) & (record.t < truth.stop_time - 0.5)
    return ImuRecord(
        t=record.t[keep] - record.t[keep][0],
        gyro=record.gyro[keep],
        accel=record.accel[keep],
        depth=record.depth[keep],
    )


@pytest.mark.parametrize(
    ("make", "nulls", "present", "sentence"),
    [
        (
            _bench,
            ("impact_time_s", "penetration_m", "impact_depth_m", "release_time_s"),
            ("final_inclination_deg", "final_depth_m"),
            "at rest throughout",
        ),
        (
            _no_depth,
            ("final_depth_m", "impact_depth_m"),
            ("penetration_m", "final_inclination_deg", "impact_time_s"),
            "no depth channel",
        ),
        (
            _saturated,
            ("penetration_m", "impact_depth_m", "impact_speed_m_s", "final_position_m"),
            ("final_inclination_deg", "final_depth_m", "impact_time_s"),
            "saturated",
        ),
        (
            _no_rest,
            ("final_inclination_deg", "final_depth_m", "penetration_m", "release_time_s"),
            ("impact_time_s", "impact_depth_m"),
            "does not start with the pile at rest",
        ),
    ],
)
def test_bad_input_exits_zero_with_nulls_and_a_sentence(
    tmp_path, capsys, make, nulls, present, sentence
):
    path = tmp_path / "record.csv"
    write_record(path, make(tmp_path))
    code, out, err = run(capsys, path, "--json", "--no-figures", "--out", tmp_path / "out")
    assert code == 0
    result = json.loads(out)
    assert set(result) == set(RESULT_KEYS) | {"sigma"}
    for key in nulls:
        assert result[key] is None and result["sigma"][key] is None, key
    for key in present:
        assert result[key] is not None, key
    notes = [line for line in err.splitlines() if "note:" in line]
    assert any(sentence in line for line in notes), err
    assert all(line.rstrip().endswith(".") for line in notes)
    summary = (tmp_path / "out" / "summary.md").read_text()
    assert "What could not be estimated" in summary


def test_unreadable_record_exits_two(tmp_path, capsys):
    code, out, err = run(capsys, tmp_path / "missing.csv", "--json")
    assert code == 2 and out == ""
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and lines[0].startswith("jaxins reconstruct: error: ")
    assert "missing.csv" in lines[0] and "Traceback" not in err
    garbage = tmp_path / "garbage.csv"
    garbage.write_text("t,gx,gy\n0,1,2\nx,y,z\n")
    code, out, err = run(capsys, garbage, "--json")
    assert code == 2 and out == ""
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and lines[0].endswith(".")


def test_bad_params_file_exits_two(tmp_path, capsys):
    record, _ = launch(5)
    path = tmp_path / "launch.csv"
    write_record(path, record)
    params = tmp_path / "params.json"
    params.write_text(json.dumps({"format": "jaxins-params/1", "attitude": {"bogus": 1.0}}))
    code, out, err = run(capsys, path, "--params", params)
    assert code == 2 and out == ""
    assert "unknown parameter 'bogus'" in err
    code, _, err = run(capsys, path, "--depth-sigma", "-1")
    assert code == 2 and "--depth-sigma (depth-gauge σ per sample) must be a positive number" in err


def test_seabed_depth_agrees_with_the_impact_based_penetration(tmp_path, capsys):
    """``--seabed-depth`` with ``--tip-offset`` (the IMU is at the head, one pile length
    above the tip): the tip's penetration below the seabed and from the impact agree within
    their σ, each holds the truth, and no disagreement note is written."""
    for seed in (5, 6):
        record, truth = launch(seed)
        path = tmp_path / f"launch{seed}.csv"
        write_record(path, record)
        length, water = truth.config["length_m"], truth.water_depth_m
        code, out, err = run(
            capsys, path, "--json", "--no-figures", "--out", tmp_path / "o",
            "--tip-offset", length, "--seabed-depth", f"{water}±0.5",
        )  # fmt: skip
        assert code == 0, err
        result = json.loads(out)
        event, seabed = result["tip_penetration_m"], result["seabed_penetration_m"]
        s_event, s_seabed = (
            result["sigma"]["tip_penetration_m"],
            result["sigma"]["seabed_penetration_m"],
        )
        assert abs(event - seabed) < 3 * np.hypot(s_event, s_seabed), (seed, event, seabed)
        assert abs(event - truth.tip_penetration_m) < 3 * s_event
        assert abs(seabed - truth.tip_penetration_m) < 3 * s_seabed
        assert "disagree" not in err
    # a seabed depth 5 m off (σ 0.5 m) is flagged
    code, out, err = run(
        capsys, path, "--json", "--no-figures", "--out", tmp_path / "o",
        "--tip-offset", length, "--seabed-depth", f"{water - 5}+-0.5",
    )  # fmt: skip
    assert code == 0 and "note:" in err and "disagree" in err


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--seabed-depth", "1500"], "needs --tip-offset"),
        (["--seabed-depth", "deep", "--tip-offset", "15"], "like 1500 or 1500±2"),
        (["--seabed-depth", "-3", "--tip-offset", "15"], "positive depth"),
        (["--seabed-depth", "1500±-1", "--tip-offset", "15"], "1σ of --seabed-depth"),
        (["--seabed-depth", "1500±nan", "--tip-offset", "15"], "1σ of --seabed-depth"),
        (["--seabed-depth", "1500±1±2", "--tip-offset", "15"], "like 1500 or 1500±2"),
        (["--tip-offset", "-2"], "--tip-offset must be a distance"),
        (["--tip-offset", "inf"], "--tip-offset must be a distance"),
        (["--gyro-range", "0"], "--gyro-range must be a positive number"),
        (["--gyro-range", "nan"], "--gyro-range must be a positive number"),
        (["--accel-range", "-2"], "--accel-range must be a positive number"),
        (["--imu-lowpass", "0"], "--imu-lowpass must be a positive frequency"),
        (["--imu-lowpass", "inf"], "--imu-lowpass must be a positive frequency"),
        (["--imu-lowpass", "20", "--imu-lowpass-order", "5"], "--imu-lowpass-order must be"),
        (["--gauge-scale-sigma", "2"], "--gauge-scale-sigma is one fraction from 0 to 1"),
        (["--gauge-scale-sigma", "-0.01"], "must be"),
    ],
)
def test_bad_seabed_and_tip_options_exit_two(tmp_path, capsys, extra, message):
    record, _ = launch(5)
    path = tmp_path / "launch.csv"
    write_record(path, record)
    code, out, err = run(capsys, path, "--json", *extra)
    assert code == 2 and out == ""
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and message in lines[0] and "Traceback" not in err


def test_float32_on_the_600_s_bench_record_matches_float64(tmp_path, capsys):
    """``JAXINS_X64=0`` (float32 everywhere, time stamps included) on the bundled 600 s bench
    record: healthy since the heading cap, and within 1 % of the inclination's σ and 1 mm of
    float64 (measured: 1.1e-3°, 0.35 % of its 0.32°; 2.4e-4° before the accelerometer-bias
    walk of stop 38 widened the tilt's ambiguity with the bias over the 600 s)."""
    from pathlib import Path

    from _scripts import run_cli

    bench = Path(__file__).resolve().parents[1] / "data" / "bench.csv"
    args = ["reconstruct", str(bench), "--json", "--no-figures", "--out"]
    done = run_cli(*args, str(tmp_path / "f32"), JAXINS_X64="0")
    assert done.returncode == 0, done.stderr
    f32 = json.loads(done.stdout)
    code, out, _ = run(capsys, *args[1:], tmp_path / "f64")
    f64 = json.loads(out)
    assert code == 0
    sigma = f64["sigma"]["final_inclination_deg"]
    assert abs(f32["final_inclination_deg"] - f64["final_inclination_deg"]) < 0.01 * sigma
    assert abs(f32["sigma"]["final_inclination_deg"] - f64["sigma"]["final_inclination_deg"]) < 1e-4
    assert abs(f32["final_depth_m"] - f64["final_depth_m"]) < 1e-3


@pytest.mark.parametrize(
    ("command", "shown"),
    [
        ("reconstruct", ["(default: jaxins-out)", "(default: 3.0)", "(default: png)"]),
        ("report", ["(default: 48)", "(default: 3.0)"]),
        ("allan", ["jaxins allan RECORD: Allan deviation"]),
    ],
)
def test_help_shows_the_defaults_without_markup(capsys, command, shown):
    with pytest.raises(SystemExit) as info:
        main([command, "--help"])
    assert info.value.code == 0
    text = capsys.readouterr().out
    for words in shown:
        assert words in " ".join(text.split()), words
    assert "``" not in text and "(default: None)" not in text
