"""Tests of ``jaxins summary``: exit status, JSON output, errors without tracebacks."""

from __future__ import annotations

import gzip
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from conftest import XIO_WALK

from jaxins.cli import build_parser, main, parse_args
from jaxins.cli._options import parse_columns
from jaxins.record import ImuRecord
from jaxins.records import write_record

REPO = Path(__file__).resolve().parents[1]
G = 9.80665


@pytest.fixture(autouse=True)
def _no_compilation_cache(monkeypatch):
    monkeypatch.setenv("JAXINS_CACHE_DIR", "off")


def run_summary(capsys, *args: str) -> tuple[int, str, str]:
    code = main(["summary", *map(str, args)])
    out, err = capsys.readouterr()
    return code, out, err


def test_json_summary_of_a_good_record(tmp_path, make_record, capsys):
    rec = make_record(n=300, rate=100.0, depth_every=3, tilt_deg=4.0)
    path = tmp_path / "rec.csv"
    write_record(path, rec)
    code, out, err = run_summary(capsys, path, "--json")
    assert code == 0 and err == ""
    info = json.loads(out)
    assert info["samples"] == 300
    assert info["duration_s"] == pytest.approx(2.99)
    assert info["sample_rate_hz"] == pytest.approx(100.0)
    assert info["depth"]["samples"] == 100 and info["depth"]["missing"] == 200
    assert info["rest"]["inclination_deg"] == pytest.approx(4.0, abs=0.05)
    assert info["warnings"] == []
    # another long axis: body y is 86° from vertical here
    code, out, _ = run_summary(capsys, path, "--json", "--long-axis", "y")
    assert json.loads(out)["rest"]["inclination_deg"] == pytest.approx(86.0, abs=0.05)


@pytest.mark.parametrize("spelling", [("--long-axis", "-y"), ("--long-axis=-y",)])
def test_a_long_axis_written_with_a_minus_as_its_own_word(tmp_path, make_record, capsys, spelling):
    """argparse reads ``--long-axis -y`` as the option ``-y`` without a value unless the pair
    is joined; both spellings give body -y, 94° from vertical when body z is 4°."""
    rec = make_record(n=300, rate=100.0, depth_every=3, tilt_deg=4.0)
    path = tmp_path / "rec.csv"
    write_record(path, rec)
    code, out, err = run_summary(capsys, path, "--json", *spelling)
    assert code == 0, err
    assert json.loads(out)["rest"]["inclination_deg"] == pytest.approx(94.0, abs=0.05)


@pytest.mark.parametrize(
    "command",
    [
        ["reconstruct", "rec.csv"],
        ["report", "rec.csv"],
        ["track", "rec.csv"],
        ["tune", "rec.csv"],
        ["simulate", "launch", "--out", "x"],
    ],
)
def test_every_long_axis_option_takes_a_minus_as_its_own_word(command):
    for axis in ("-x", "-z", "y"):
        assert parse_args([*command, "--long-axis", axis]).long_axis == axis
    with pytest.raises(SystemExit) as exit_:  # not an axis: argparse's message, exit 2
        parse_args([*command, "--long-axis", "-w"])
    assert exit_.value.code == 2


def test_a_list_of_long_axes_may_start_with_a_minus():
    for axes in ("-x,y", "-z", "z,-y"):
        assert parse_args(["montecarlo", "4", "--long-axes", axes]).long_axes == axes


def test_human_summary(tmp_path, make_record, capsys):
    rec = make_record(n=200, depth_every=None)
    t = rec.t.copy()
    t[5] = t[4]
    path = tmp_path / "rec.npz"
    write_record(path, ImuRecord(t=t, gyro=rec.gyro, accel=rec.accel))
    code, out, _ = run_summary(capsys, path)
    assert code == 0
    assert "samples: 200 over 1.99 s" in out
    assert "1 repeated stamps (dt = 0), 0 gaps" in out
    assert "depth: no depth or pressure column" in out
    assert "inclination 0.0" in out
    assert "1 sample repeat the previous time stamp" in out


def test_column_mapping_units_and_calibration_options(tmp_path, make_record, capsys):
    rec = make_record(n=200)
    names = ["time", "wx", "wy", "wz", "fx", "fy", "fz", "p_bar"]
    p_bar = (101325.0 + 1025.0 * G * np.nan_to_num(rec.depth, nan=-1.0)) / 1e5
    p_bar[np.isnan(rec.depth)] = np.nan
    data = np.column_stack([rec.t, np.degrees(rec.gyro), rec.accel / G, p_bar])
    lines = [",".join(names)] + [
        ",".join("" if np.isnan(v) else repr(float(v)) for v in row) for row in data
    ]
    path = tmp_path / "raw.csv"
    path.write_text("\n".join(lines) + "\n")
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"accel": {"scale": 2.0}}))
    mapping = [
        f"--column={c}={n}"
        for c, n in zip(["t", "gx", "gy", "gz", "ax", "ay", "az"], names, strict=False)
    ]
    args = [path, "--json", *mapping, "--column", "pressure=p_bar", "--pressure-units", "bar"]
    args += ["--gyro-units", "deg/s", "--accel-units", "g"]
    code, out, err = run_summary(capsys, *args)
    assert code == 0, err
    info = json.loads(out)
    assert info["depth"]["samples"] == 50
    assert info["depth"]["first_m"] == pytest.approx(rec.depth[0], abs=1e-9)
    assert info["channels"]["az"]["mean"] == pytest.approx(rec.accel[:, 2].mean(), rel=1e-9)
    assert info["channels"]["gx"]["mean"] == pytest.approx(rec.gyro[:, 0].mean(), rel=1e-9)
    # the calibration halves the accelerometer: 0.5 g at rest is not in g nor in m/s^2
    code, out, _ = run_summary(capsys, *args, "--calibration", cal)
    assert code == 0
    assert json.loads(out)["rest"]["accel_norm_g"] == pytest.approx(0.5, rel=1e-3)


@pytest.mark.parametrize(
    ("content", "extra", "message"),
    [
        ("", [], "is empty."),
        ("t,gx,gy,gz,ax,ay\n0,0,0,0,0,0\n", [], "has no column az; columns found: 't', 'gx'"),
        ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.1,x,0,0,0,0,9.8\n", [], "row 3, column gx"),
        ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,1\n0.1,0,0,0,0,0,1\n", [], "--accel-units g"),
        (
            "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n",
            ["--column", "t"],
            "--column needs NAME=FILECOL",
        ),
        ("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n", ["--column", "q=t"], "'q' is not a canonical"),
        (
            "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n",
            ["--calibration", "nope.json"],
            "cannot read calibration file",
        ),
    ],
)
def test_bad_input_exits_2_with_one_sentence(tmp_path, capsys, content, extra, message):
    path = tmp_path / "bad.csv"
    path.write_text(content)
    code, out, err = run_summary(capsys, path, *extra)
    assert code == 2 and out == ""
    assert err.startswith("jaxins summary: error: ") and message in err
    assert err.count("\n") == 1 and "Traceback" not in err


def test_time_units_option_and_gzip(tmp_path, make_record, capsys):
    rec = make_record(n=300, rate=100.0, depth_every=None)
    path = tmp_path / "ms.csv"
    write_record(path, ImuRecord(t=rec.t * 1e3, gyro=rec.gyro, accel=rec.accel))
    code, out, err = run_summary(capsys, path, "--json")
    assert code == 2 and out == "" and err.count("\n") == 1
    assert "0.1 Hz, a step of 10 s" in err and "--time-units ms" in err
    code, out, err = run_summary(capsys, path, "--json", "--time-units", "ms")
    assert code == 0, err
    info = json.loads(out)
    assert info["sample_rate_hz"] == pytest.approx(100.0)
    assert info["duration_s"] == pytest.approx(2.99)
    packed = tmp_path / "ms.csv.gz"
    packed.write_bytes(gzip.compress(path.read_bytes()))
    code, out, err = run_summary(capsys, packed, "--json", "--time-units", "ms")
    assert code == 0, err
    assert json.loads(out)["samples"] == 300


def test_fifo_exits_2_without_hanging(tmp_path, capsys):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no os.mkfifo")
    os.mkfifo(tmp_path / "pipe.csv")
    code, out, err = run_summary(capsys, tmp_path / "pipe.csv")
    assert code == 2 and out == "" and "is not a regular file (it is a FIFO)" in err


def test_missing_file_exits_2(tmp_path, capsys):
    code, _, err = run_summary(capsys, tmp_path / "nothing.csv")
    assert code == 2 and "not found" in err


def _subprocess(*args: str, cwd: Path) -> subprocess.CompletedProcess[str]:
    env = {**os.environ, "PYTHONPATH": str(REPO), "JAXINS_CACHE_DIR": "off"}
    return subprocess.run(
        [sys.executable, "-m", "jaxins.cli", "summary", *args],
        capture_output=True,
        text=True,
        env=env,
        cwd=cwd,
        timeout=120,
        check=False,
    )


def test_as_a_subprocess(tmp_path, make_record):
    bad = tmp_path / "bad.csv"
    bad.write_text("t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n0.1,0,0,0,0,0,9.8\n0.05,0,0,0,0,0,9.8\n")
    good = tmp_path / "good.csv"
    write_record(good, make_record(n=100))
    result = _subprocess(str(bad), cwd=tmp_path)
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    assert "time goes backwards at row 4" in result.stderr
    result = _subprocess(str(good), "--json", cwd=tmp_path)
    assert result.returncode == 0, result.stderr
    assert json.loads(result.stdout)["samples"] == 100


def test_real_xio_record_through_the_cli(capsys):
    if not XIO_WALK.is_file():
        pytest.skip(f"{XIO_WALK} is absent")
    cols = {
        "t": "Time (s)",
        "gx": "Gyroscope X (deg/s)",
        "gy": "Gyroscope Y (deg/s)",
        "gz": "Gyroscope Z (deg/s)",
        "ax": "Accelerometer X (g)",
        "ay": "Accelerometer Y (g)",
        "az": "Accelerometer Z (g)",
    }
    args = [f"--column={k}={v}" for k, v in cols.items()]
    code, out, err = run_summary(
        capsys, XIO_WALK, "--json", *args, "--gyro-units", "deg/s", "--accel-units", "g"
    )
    assert code == 0, err
    info = json.loads(out)
    assert info["samples"] == 16539 and info["repeated_stamps"] == 205


def test_parse_columns():
    assert parse_columns(["t=Time (s)", "gx = a=b"]) == {"t": "Time (s)", "gx": "a=b"}
    with pytest.raises(ValueError, match="gives t twice"):
        parse_columns(["t=a", "t=b"])


def test_parser_lists_summary():
    assert "summary" in build_parser().format_help()


def test_a_clipped_gyro_is_named(tmp_path, capsys):
    """A spin past the gyro's 250 °/s range: the summary names the channel, its samples at
    the range and the level; a record that clipped nothing lists none."""
    from jaxins import simulate as sim

    rng = np.random.default_rng(1)
    base = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)
    config = sim.sample_launch_config(rng, base=base, spin_rate_deg_s=450.0)
    record, truth = sim.simulate_launch(1, config, sim.sample_sensor_config(rng))
    path = tmp_path / "spin.csv"
    write_record(path, record)
    code, out, _ = run_summary(capsys, path, "--json")
    clipped = json.loads(out)["clipped"]
    assert code == 0 and set(clipped) == {"gz"}
    assert clipped["gz"]["samples"] == truth.saturated_gyro
    assert clipped["gz"]["levels"] == pytest.approx([np.radians(250.0)], rel=1e-6)
    code, out, _ = run_summary(capsys, path)
    assert "gz CLIPPED: " in out and "+250 deg/s" in out
    code, out, _ = run_summary(capsys, REPO / "data" / "launch.csv", "--json")
    assert json.loads(out)["clipped"] == {}
