"""Tests of the record reader: round trips, conversions, every bad input, warnings."""

from __future__ import annotations

import csv
import gzip
import json
import math
import os
import socket
import warnings

import numpy as np
import pytest
from conftest import XIO_WALK

from jaxins import quaternion as Q
from jaxins import records
from jaxins._errors import RecordError
from jaxins.record import ImuRecord
from jaxins.records import Calibration, describe, read_record, write_record

G = 9.80665
HEADER = "t,gx,gy,gz,ax,ay,az"
XIO_COLUMNS = {
    "t": "Time (s)",
    "gx": "Gyroscope X (deg/s)",
    "gy": "Gyroscope Y (deg/s)",
    "gz": "Gyroscope Z (deg/s)",
    "ax": "Accelerometer X (g)",
    "ay": "Accelerometer Y (g)",
    "az": "Accelerometer Z (g)",
}


def rest_rows(n: int, *, rate: float = 100.0, extra: str = "") -> list[str]:
    """CSV data rows of a level IMU at rest (SI units), optionally with extra cells."""
    return [f"{k / rate:.6f},0.01,-0.02,0.005,0.01,-0.02,{G}{extra}" for k in range(n)]


def write_csv(path, header: str, rows: list[str]) -> str:
    path.write_text("\n".join([header, *rows]) + "\n", encoding="utf-8")
    return str(path)


def raises(match: str, path, **kwargs) -> str:
    with pytest.raises(RecordError) as info:
        read_record(path, **kwargs)
    message = str(info.value)
    assert match in message, message
    assert message.endswith("."), message
    assert "\n" not in message
    return message


# ---------------------------------------------------------------- round trips


@pytest.mark.parametrize("suffix", [".csv", ".npz"])
def test_round_trip(tmp_path, make_record, suffix):
    rec = make_record(n=257, depth_every=3, temp=True)
    path = tmp_path / f"rec{suffix}"
    write_record(path, rec)
    back = read_record(path)
    tol = {"rtol": 1e-8, "atol": 1e-12} if suffix == ".csv" else {"rtol": 0, "atol": 0}
    np.testing.assert_allclose(back.t, rec.t, **tol)
    np.testing.assert_allclose(back.gyro, rec.gyro, **tol)
    np.testing.assert_allclose(back.accel, rec.accel, **tol)
    np.testing.assert_allclose(back.temp, rec.temp, **tol)
    # missing depth samples survive as NaN, never as 0
    np.testing.assert_array_equal(np.isnan(back.depth), np.isnan(rec.depth))
    assert np.isnan(back.depth).sum() == 257 - 86
    have = np.isfinite(rec.depth)
    np.testing.assert_allclose(back.depth[have], rec.depth[have], **tol)
    assert back.n == rec.n and back.warnings == ()
    assert back.source == str(path)
    # the column mapping works for .npz archives and CSV files alike
    renamed = tmp_path / f"renamed{suffix}"
    write_record(renamed, rec)
    if suffix == ".npz":
        arrays = dict(np.load(renamed))
        np.savez(renamed, time=arrays.pop("t"), **arrays)
    else:
        renamed.write_text(renamed.read_text().replace("t,", "time,", 1))
    mapped = read_record(renamed, columns={"t": "time"})
    np.testing.assert_array_equal(mapped.t, back.t)


def test_csv_keeps_the_steps_of_epoch_time_stamps(tmp_path, make_record):
    rec = make_record(n=50, depth_every=None)
    t = 1.7e9 + 0.001 * np.arange(50)  # a 1 kHz record stamped in Unix time
    path = tmp_path / "epoch.csv"
    write_record(path, ImuRecord(t=t, gyro=rec.gyro, accel=rec.accel))
    back = read_record(path)
    np.testing.assert_array_equal(back.t, t)  # 17 digits: the float64 stamps exactly
    assert back.warnings == ()


def test_csv_writes_missing_depth_as_empty_cells(tmp_path, make_record):
    rec = make_record(n=6, depth_every=2)
    path = tmp_path / "rec.csv"
    write_record(path, rec)
    rows = path.read_text().splitlines()
    assert rows[0] == HEADER + ",depth"
    assert [r.split(",")[-1] == "" for r in rows[1:]] == [False, True] * 3


def test_empty_and_nan_depth_cells_are_missing_not_zero(tmp_path):
    rows = rest_rows(5)
    depth_cells = ["1.5", "", "nan", " ", "NaN"]
    rows = [f"{r},{d}" for r, d in zip(rows, depth_cells, strict=True)]
    rec = read_record(write_csv(tmp_path / "d.csv", HEADER + ",depth", rows))
    assert rec.depth[0] == 1.5
    assert np.isnan(rec.depth[1:]).all()
    assert rec.depth_samples == 1
    # a missing cell in the middle column (depth before temp), and at the line start
    rows = [f"{r},,21.5" for r in rest_rows(3)]
    rec = read_record(write_csv(tmp_path / "m.csv", HEADER + ",depth,temp", rows))
    assert np.isnan(rec.depth).all() and np.all(rec.temp == 21.5)
    rows = [",".join([*r.split(",")[1:], r.split(",")[0]]) for r in rest_rows(3)]
    rows = ["," + r for r in rows]
    rec = read_record(write_csv(tmp_path / "s.csv", "depth,gx,gy,gz,ax,ay,az,t", rows))
    assert np.isnan(rec.depth).all() and rec.t[-1] == pytest.approx(0.02)
    assert any("no measurements" in w for w in rec.warnings)


def test_crlf_bom_spaces_and_extra_columns(tmp_path):
    rows = [r.replace(",", ", ") + ", ok" for r in rest_rows(4)]
    text = "\ufeff" + "\r\n".join([HEADER + ",status", *rows]) + "\r\n"
    path = tmp_path / "w.csv"
    path.write_text(text, encoding="utf-8")
    rec = read_record(path)  # the non-numeric 'status' column is not needed, so not parsed
    assert rec.n == 4 and rec.depth is None and rec.temp is None
    np.testing.assert_allclose(rec.gyro[0], [0.01, -0.02, 0.005])


# ---------------------------------------------------------------- conversions


def test_units_conversions(tmp_path):
    rows = [f"{k * 0.01},90,-180,45,0.1,-0.2,1.0" for k in range(5)]
    path = write_csv(tmp_path / "u.csv", HEADER, rows)
    # the accelerometer's g is standard gravity whatever the site's g (here 9.81) is: read
    # with the local value, a unit in g was 0.1-0.3 % off its scale
    rec = read_record(path, gyro_units="deg/s", accel_units="g", g=9.81)
    np.testing.assert_allclose(rec.gyro, np.tile([np.pi / 2, -np.pi, np.pi / 4], (5, 1)))
    np.testing.assert_allclose(rec.accel, np.tile([0.1, -0.2, 1.0], (5, 1)) * 9.80665)


@pytest.mark.parametrize(("unit", "factor"), [("Pa", 1), ("kPa", 1e3), ("dbar", 1e4), ("bar", 1e5)])
def test_pressure_to_depth(tmp_path, unit, factor):
    rho, p_atm, g = 1030.0, 100_000.0, 9.81
    depth = np.array([0.0, 2.0, np.nan, 150.0, 1500.0])
    pressure = (p_atm + rho * g * depth) / factor
    cells = ["" if np.isnan(p) else repr(float(p)) for p in pressure]
    rows = [f"{r},{p}" for r, p in zip(rest_rows(5), cells, strict=True)]
    path = write_csv(tmp_path / "p.csv", HEADER + ",pressure", rows)
    rec = read_record(path, pressure_units=unit, rho=rho, p_atm=p_atm, g=g)
    np.testing.assert_allclose(rec.depth, depth, rtol=1e-12, atol=1e-9)
    # defaults: rho 1025, p_atm 101325, g 9.80665
    rows = [f"{r},{101325 + 1025 * G * 10.0}" for r in rest_rows(3)]
    rec = read_record(write_csv(tmp_path / "q.csv", HEADER + ",pressure", rows))
    np.testing.assert_allclose(rec.depth, 10.0)


def test_depth_wins_over_pressure_with_a_warning(tmp_path):
    rows = [f"{r},3.0,500000" for r in rest_rows(3)]
    rec = read_record(write_csv(tmp_path / "dp.csv", HEADER + ",depth,pressure", rows))
    np.testing.assert_allclose(rec.depth, 3.0)
    assert any("depth is used and pressure is ignored" in w for w in rec.warnings)


def test_calibration_dict_dataclass_and_json(tmp_path):
    rows = [f"{k * 0.01},10,20,-30,0.5,-0.25,1.1" for k in range(4)]
    path = write_csv(tmp_path / "c.csv", HEADER, rows)
    spec = {
        "gyro": {"scale": [1.0, 2.0, 0.5], "offset": 0.1},
        "accel": {"scale": 1.1, "offset": [0.0, 0.5, -1.0]},
    }
    raw_gyro = np.radians([10.0, 20.0, -30.0])
    raw_accel = G * np.array([0.5, -0.25, 1.1])
    expect_gyro = (raw_gyro - 0.1) / np.array([1.0, 2.0, 0.5])
    expect_accel = (raw_accel - np.array([0.0, 0.5, -1.0])) / 1.1
    json_path = tmp_path / "cal.json"
    json_path.write_text(json.dumps(spec))
    flat = Calibration(
        gyro_scale=(1.0, 2.0, 0.5),
        gyro_offset=(0.1, 0.1, 0.1),
        accel_scale=(1.1, 1.1, 1.1),
        accel_offset=(0.0, 0.5, -1.0),
    )
    for cal in (spec, flat, json_path, str(json_path)):
        rec = read_record(path, gyro_units="deg/s", accel_units="g", calibration=cal)
        np.testing.assert_allclose(rec.gyro, np.tile(expect_gyro, (4, 1)), rtol=1e-14)
        np.testing.assert_allclose(rec.accel, np.tile(expect_accel, (4, 1)), rtol=1e-14)
    assert Calibration.from_any({"gyro_scale": 2}).gyro_scale == (2.0, 2.0, 2.0)


@pytest.mark.parametrize(
    ("spec", "match"),
    [
        ({"gyro": {"scale": [1, 0, 1]}}, "non-zero"),
        ({"gyro": {"scale": [1, 1]}}, "three numbers"),
        ({"accel": {"bias": 1}}, "'scale' and/or 'offset'"),
        ({"mag": {}}, "unknown key 'mag'"),
        ({"accel": {"offset": ["x", 0, 0]}}, "three numbers"),
        ([1, 2], "JSON object"),
        ({"gyro": {"scale": True}}, "got True; true and false are not numbers"),
        ({"accel": {"scale": [1, True, 1]}}, "got [1, True, 1]; true and false are not numbers"),
        ({"gyro_offset": [0, 0, False]}, "true and false are not numbers"),
        ({"gyro": {"offset": "Infinity"}}, "gyro_offset must be finite, got [inf, inf, inf]"),
        ({"accel": {"scale": ["NaN", 1, 1]}}, "accel_scale must be finite"),
    ],
)
def test_bad_calibration(tmp_path, spec, match):
    path = write_csv(tmp_path / "c.csv", HEADER, rest_rows(3))
    raises(match, path, calibration=spec)


def test_bad_calibration_files(tmp_path):
    path = write_csv(tmp_path / "c.csv", HEADER, rest_rows(3))
    raises("cannot read calibration file", path, calibration=tmp_path / "missing.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    raises("is not valid JSON", path, calibration=bad)
    bad.write_text('{"gyro": {"scale": [1, true, 1]}}')
    raises("gyro_scale must be a number or three numbers, got [1, True, 1]", path, calibration=bad)
    with pytest.raises(RecordError, match="true and false are not numbers"):
        Calibration(accel_scale=(1.0, True, 1.0))


# ---------------------------------------------------------------- bad input


def test_file_not_found_folder_and_unreadable(tmp_path):
    raises("not found", tmp_path / "nope.csv")
    raises("is a folder", tmp_path)
    binary = tmp_path / "bin.csv"
    binary.write_bytes(b"\xff\xfe\x00\x01garbage\n1,2\n")
    raises("not a text CSV file", binary)
    fake = tmp_path / "fake.npz"
    fake.write_text("t,gx\n")
    raises("not a readable .npz file", fake)


def test_empty_files(tmp_path):
    for name, content in (("e.csv", ""), ("w.csv", "  \n\n"), ("e.npz", "")):
        (tmp_path / name).write_text(content)
        raises("is empty", tmp_path / name)
    np.savez(tmp_path / "none.npz")
    raises("is empty", tmp_path / "none.npz")


def test_too_few_samples(tmp_path):
    raises("no data rows", write_csv(tmp_path / "h.csv", HEADER, []))
    raises(
        "has 1 sample; at least 2 are needed", write_csv(tmp_path / "1.csv", HEADER, rest_rows(1))
    )
    np.savez(tmp_path / "1.npz", **{c: np.zeros(1) for c in HEADER.split(",")})
    raises("has 1 sample;", tmp_path / "1.npz")


def test_missing_column_lists_found_columns(tmp_path):
    rows = [",".join(r.split(",")[:6]) + ",1.5" for r in rest_rows(3)]
    path = write_csv(tmp_path / "m.csv", "t,gx,gy,gz,ax,ay,depth", rows)
    msg = raises("has no column az", path)
    assert "columns found: 't', 'gx', 'gy', 'gz', 'ax', 'ay', 'depth'" in msg
    assert "--column az=NAME" in msg
    msg = raises("no column 'Time (s)' (mapped to t)", path, columns={"t": "Time (s)"})
    assert "columns found: 't'" in msg
    raises("cannot map unknown column name(s) time", path, columns={"time": "t"})


def test_no_header_and_duplicate_header(tmp_path):
    raises("has no header row", write_csv(tmp_path / "n.csv", rest_rows(1)[0], rest_rows(3)))
    raises("more than once", write_csv(tmp_path / "d.csv", HEADER + ",t", rest_rows(3, extra=",0")))


def test_non_numeric_cell_names_row_and_column(tmp_path):
    rows = rest_rows(6)
    cells = rows[3].split(",")
    cells[2] = "abc"
    rows[3] = ",".join(cells)
    path = tmp_path / "x.csv"
    raises("row 5, column gy holds 'abc', which is not a number", write_csv(path, HEADER, rows))
    # rows count the file as it is, blank rows above the header included
    path.write_text("\n\n" + path.read_text())
    raises("row 7, column gy holds 'abc'", path)
    # a mapped column is named by its file name and its canonical name
    rows = rest_rows(4)
    rows[1] = rows[1].replace("0.01,-0.02,0.005", "0.01,-0.02,1e-3x", 1)
    path = write_csv(tmp_path / "y.csv", HEADER.replace("gz", "Gyro Z"), rows)
    raises("row 3, column 'Gyro Z' (gz) holds '1e-3x'", path, columns={"gz": "Gyro Z"})


def test_ragged_and_blank_rows(tmp_path):
    rows = rest_rows(5)
    rows[2] = rows[2] + ",7"
    raises(
        "row 4 has 8 cells but the header names 7 columns",
        write_csv(tmp_path / "r.csv", HEADER, rows),
    )
    rows = rest_rows(5)
    rows[1] = ""
    raises("row 3 is blank", write_csv(tmp_path / "b.csv", HEADER, rows))


@pytest.mark.parametrize(
    ("cell", "shown"),
    [("", "empty"), ("  ", "empty"), ("nan", "empty or NaN"), ("inf", "inf"), ("-inf", "-inf")],
)
@pytest.mark.parametrize("column", ["t", "gx", "az"])
def test_nan_or_inf_in_imu_columns(tmp_path, cell, shown, column):
    rows = rest_rows(6)
    cells = rows[2].split(",")
    cells[HEADER.split(",").index(column)] = cell
    rows[2] = ",".join(cells)
    path = write_csv(tmp_path / "n.csv", HEADER, rows)
    raises(f"row 4, column {column} is {shown}", path)


def test_inf_depth_is_an_error(tmp_path):
    rows = [f"{r},{d}" for r, d in zip(rest_rows(3), ["1", "inf", ""], strict=True)]
    raises("row 3, column depth is inf", write_csv(tmp_path / "i.csv", HEADER + ",depth", rows))


def test_time_going_backwards(tmp_path):
    rows = rest_rows(8)
    rows[5] = "0.001" + rows[5][rows[5].index(",") :]
    msg = raises("time goes backwards at row 7", write_csv(tmp_path / "b.csv", HEADER, rows))
    assert "t = 0.001 s after 0.04 s" in msg
    rows = [f"1.0{r[r.index(',') :]}" for r in rest_rows(3)]
    raises("all 3 samples have the same time stamp", write_csv(tmp_path / "s.csv", HEADER, rows))


def test_accelerometer_in_g_read_as_m_s2(tmp_path, make_record):
    rec = make_record(n=300, tilt_deg=20.0)
    in_g = ImuRecord(t=rec.t, gyro=rec.gyro, accel=rec.accel / G)
    path = tmp_path / "g.csv"
    write_record(path, in_g)
    msg = raises("accelerometer magnitude at rest is 1.000 m/s^2", path)
    assert "--accel-units g" in msg and "accel_units='g'" in msg
    back = read_record(path, accel_units="g")
    np.testing.assert_allclose(back.accel, rec.accel, rtol=1e-8)
    # and the reverse slip: m/s^2 read as g
    write_record(path, rec)
    raises("near 9.81 rather than 1, so the file looks to be in m/s^2", path, accel_units="g")


def test_accelerometer_check_uses_the_quietest_window(tmp_path, make_record):
    # a launch-like record: a long stretch of violent motion, then 1 s at rest, in g
    rec = make_record(n=600)
    accel = rec.accel.copy()
    rng = np.random.default_rng(3)
    accel[:500] = rng.normal(scale=3 * G, size=(500, 3))
    path = tmp_path / "l.csv"
    write_record(path, ImuRecord(t=rec.t, gyro=rec.gyro, accel=accel / G))
    raises("--accel-units g", path)
    assert read_record(path, accel_units="g").n == 600


def test_gyro_in_deg_s_read_as_rad_s(tmp_path, make_record):
    rec = make_record(n=300)
    gyro = rec.gyro.copy()
    gyro[123:143, 1] = np.radians(45.0)  # a 0.2 s turn at 45 °/s, written in deg/s: 45
    path = tmp_path / "d.csv"
    write_record(path, ImuRecord(t=rec.t, gyro=np.degrees(gyro), accel=rec.accel))
    msg = raises("20 samples of the gyro read above 40 rad/s, beyond the range", path)
    assert "(the first at row 125, column gy: 45 rad/s)" in msg
    assert "--gyro-units deg/s" in msg and "gyro_units='deg/s'" in msg
    back = read_record(path, gyro_units="deg/s")
    np.testing.assert_allclose(back.gyro, gyro, rtol=1e-8)
    # a whole column in deg/s: a pile spinning at 300 °/s about its long axis
    gyro = rec.gyro.copy()
    gyro[:, 2] = np.radians(300.0)
    write_record(path, ImuRecord(t=rec.t, gyro=np.degrees(gyro), accel=rec.accel))
    raises("300 samples of the gyro read above 40 rad/s", path)
    np.testing.assert_allclose(read_record(path, gyro_units="deg/s").gyro, gyro, rtol=1e-8)


@pytest.mark.parametrize(
    ("n", "over", "refused"), [(300, 2, False), (300, 3, True), (5000, 4, False), (5000, 5, True)]
)
def test_gyro_unit_check_needs_3_samples_and_0_1_percent_over_the_limit(
    tmp_path, make_record, n, over, refused
):
    rec = make_record(n=n, depth_every=None)
    gyro = rec.gyro.copy()
    gyro[np.linspace(10, n - 10, over).astype(int), 0] = 45.0  # isolated samples
    path = tmp_path / "o.csv"
    write_record(path, ImuRecord(t=rec.t, gyro=gyro, accel=rec.accel))
    if refused:
        raises(f"{over} samples of the gyro read above 40 rad/s", path)
    else:
        back = read_record(path)
        assert (back.gyro[:, 0] == 45.0).sum() == over and back.warnings == ()


def test_an_absurd_cell_is_kept_not_blamed_on_units_and_warns_nothing(tmp_path, make_record):
    rec = make_record(n=400, depth_every=None)
    gyro, accel = rec.gyro.copy(), rec.accel.copy()
    gyro[150, 1] = 1e308  # one corrupt cell, left to the outlier screen downstream
    accel[250, 0] = -1e308
    path = tmp_path / "a.csv"
    write_record(path, ImuRecord(t=rec.t, gyro=gyro, accel=accel))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no overflow RuntimeWarning from norms or squares
        back = read_record(path)
        info = describe(back)
    assert back.gyro[150, 1] == 1e308 and back.accel[250, 0] == -1e308
    np.testing.assert_allclose(back.gyro[:150], rec.gyro[:150], rtol=1e-8)
    assert back.warnings == () and info["channels"]["gy"]["max"] == 1e308
    # a conversion that overflows is an error, not an inf in the record
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        raises(
            "row 252, column ax reads -1e+308, which overflows when converted to m/s^2",
            path,
            accel_units="g",
        )
        raises(
            "row 152, column gy reads 1e+308, which overflows when converted to rad/s and "
            "calibrated",
            path,
            calibration={"gyro": {"scale": 0.5}},
        )


def test_static_record_with_deg_s_bias(tmp_path, make_record):
    # an IMU at rest whose gyro reads a 5 °/s bias: as rad/s that is 5 rad/s at rest
    rec = make_record(n=300)
    biased = np.degrees(rec.gyro) + np.array([5.0, -3.0, 2.0])
    path = tmp_path / "s.csv"
    write_record(path, ImuRecord(t=rec.t, gyro=biased, accel=rec.accel))
    raises("the median gyro magnitude is 6.", path)
    assert read_record(path, gyro_units="deg/s").n == 300


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"gyro_units": "rpm"}, "gyro units must be one of rad/s, deg/s"),
        ({"accel_units": "mg"}, "accelerometer units must be one of"),
        ({"pressure_units": "psi"}, "pressure units must be one of Pa, kPa, dbar, bar"),
        ({"rho": -1.0}, "rho must be a positive number"),
        ({"g": 0.0}, "g must be a positive number"),
        ({"p_atm": math.nan}, "p_atm must be a finite number"),
        ({"gap_factor": 1.0}, "gap_factor must be a number above 1"),
        ({"time_units": "min"}, "time units must be one of s, ms, us, ns"),
    ],
)
def test_bad_options(tmp_path, kwargs, match):
    raises(match, write_csv(tmp_path / "o.csv", HEADER, rest_rows(3)), **kwargs)


def test_bad_npz_arrays(tmp_path):
    base = {
        c: np.arange(4, dtype=float) * (c == "t") + (G if c == "az" else 0.0)
        for c in HEADER.split(",")
    }
    np.savez(tmp_path / "m.npz", **{k: v for k, v in base.items() if k != "gz"})
    msg = raises(
        "has no column gz; columns found: 't', 'gx', 'gy', 'ax', 'ay', 'az'", tmp_path / "m.npz"
    )
    np.savez(tmp_path / "l.npz", **{**base, "gz": np.zeros(5)})
    raises("different lengths", tmp_path / "l.npz")
    np.savez(tmp_path / "s.npz", **{**base, "gz": np.zeros((4, 2))})
    raises("shape (4, 2)", tmp_path / "s.npz")
    np.savez(tmp_path / "u.npz", **{**base, "gz": np.array(["a", "b", "c", "d"])})
    raises("not numbers", tmp_path / "u.npz")
    # booleans are not numeric channels (NumPy would read them as 0 and 1)
    flags = np.array([True, False, True, False])
    np.savez(tmp_path / "b.npz", **{**base, "gx": flags})
    raises("array gx holds booleans (True/False), not numbers", tmp_path / "b.npz")
    np.savez(tmp_path / "bd.npz", **base, depth=flags)
    raises("array depth holds booleans", tmp_path / "bd.npz")
    ints = {**base, "t": base["t"] / 100, "gx": np.array([0, 1, 0, 1], dtype=np.int16)}
    np.savez(tmp_path / "i.npz", **ints)
    assert read_record(tmp_path / "i.npz").gyro[:, 0].tolist() == [0.0, 1.0, 0.0, 1.0]
    bad_t = {**base, "t": np.array([0.0, 0.01, np.nan, 0.03])}
    np.savez(tmp_path / "n.npz", **bad_t)
    raises("sample 2 (counting from 0), column t is empty or NaN", tmp_path / "n.npz")
    assert msg


# ---------------------------------------------------------------- formats: gzip, quotes


def test_gzip_csv_is_read_like_the_plain_file(tmp_path, make_record):
    rec = make_record(n=120, depth_every=3, temp=True)
    plain = tmp_path / "rec.csv"
    write_record(plain, rec)
    packed = tmp_path / "rec.csv.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    back, ref = read_record(packed), read_record(plain)
    for name in ("t", "gyro", "accel", "depth", "temp"):
        np.testing.assert_array_equal(getattr(back, name), getattr(ref, name))
    assert back.source == str(packed) and back.warnings == ()
    assert read_record(tmp_path / "rec.csv.gz").n == 120
    # rows are counted in the decompressed text, blank rows above the header included
    lines = plain.read_text().splitlines()
    lines[49] = lines[49].replace(lines[49].split(",")[3], "oops", 1)  # row 50, column gz
    packed.write_bytes(gzip.compress(("\n" + "\n".join(lines) + "\n").encode()))
    raises("row 51, column gz holds 'oops', which is not a number", packed)
    # any .gz name is gzip'd CSV
    other = tmp_path / "rec.gz"
    other.write_bytes(gzip.compress(plain.read_bytes()))
    assert read_record(other).n == 120


def test_corrupt_gzip_files(tmp_path, make_record):
    plain = tmp_path / "rec.csv"
    write_record(plain, make_record(n=2000))
    data = gzip.compress(plain.read_bytes())
    cut = tmp_path / "cut.csv.gz"
    cut.write_bytes(data[: len(data) // 2])
    raises("is a truncated or corrupt gzip file, so it cannot be decompressed", cut)
    flipped = bytearray(data)
    flipped[len(data) // 2] ^= 0xFF
    bad = tmp_path / "bad.csv.gz"
    bad.write_bytes(bytes(flipped))
    raises("truncated or corrupt gzip file", bad)
    named = tmp_path / "named.csv.gz"
    named.write_bytes(plain.read_bytes())
    raises("is not gzip-compressed, though its name ends in .gz", named)
    for content in (b"", gzip.compress(b""), gzip.compress(b"\n \n")):
        empty = tmp_path / "empty.csv.gz"
        empty.write_bytes(content)
        raises("is empty", empty)


def _quote_all(text: str, pad: str = "") -> str:
    """Every cell of ``text`` (header included) in double quotes, with ``pad`` around."""
    rows = csv.reader(text.splitlines())
    return "\n".join(",".join(f'{pad}"{c}"{pad}' for c in row) for row in rows) + "\n"


def test_quoted_numbers_and_header_names(tmp_path, make_record, monkeypatch):
    rec = make_record(n=60, depth_every=2)
    plain = tmp_path / "p.csv"
    write_record(plain, rec)
    ref = read_record(plain)
    quoted = tmp_path / "q.csv"
    for pad in ("", " "):
        quoted.write_text(_quote_all(plain.read_text(), pad))
        assert quoted.read_text().startswith(f'{pad}"t"{pad},{pad}"gx"{pad},')
        back = read_record(quoted)
        for name in ("t", "gyro", "accel", "depth"):
            np.testing.assert_array_equal(getattr(back, name), getattr(ref, name))
        assert np.isnan(back.depth[1::2]).all()  # "" in depth is no measurement
    # a quoted text column may hold commas and escaped quotes (the csv module reads those)
    lines = plain.read_text().splitlines()
    notes = ['"a, b"', '"say ""hi"", then go"']
    for note in notes:
        text = [lines[0] + ",note"] + [f"{line},{note}" for line in lines[1:]]
        quoted.write_text("\n".join(text) + "\n")
        back = read_record(quoted)
        np.testing.assert_array_equal(back.gyro, ref.gyro)
        np.testing.assert_array_equal(back.depth, ref.depth)
    # well-formed quoting stays on the vectorised path (no row-by-row csv module)
    monkeypatch.setattr(records, "_read_rows", lambda *a, **k: pytest.fail("slow path"))
    quoted.write_text(_quote_all(plain.read_text(), " "))
    assert read_record(quoted).n == 60
    text = [lines[0] + ",note"] + [f"{line},{notes[0]}" for line in lines[1:]]
    quoted.write_text("\n".join(text) + "\n")
    assert read_record(quoted).n == 60


@pytest.mark.parametrize("note", ["", ',"x ""y"""'], ids=["vectorised", "csv module"])
def test_quoted_cell_with_a_comma_names_row_and_column(tmp_path, note):
    rows = [r + note for r in rest_rows(6)]
    header = HEADER + (",note" if note else "")
    rows[3] = rows[3].replace(",-0.02,", ',"-0,02",', 1)  # file row 5, column gy
    msg = raises(
        'row 5, column gy holds the quoted cell "-0,02", which has a comma',
        write_csv(tmp_path / "c.csv", header, rows),
    )
    assert 'not "1,5"' in msg
    # a quote that does not wrap a whole cell: the cell is not a number
    rows = [r + note for r in rest_rows(6)]
    rows[2] = rows[2].replace(",-0.02,", ',"-0"02",', 1)
    raises("row 4, column gy holds", write_csv(tmp_path / "i.csv", header, rows))
    rows = [r + note for r in rest_rows(6)]
    rows[2] = rows[2].replace(",-0.02,", ',"-0.02,', 1)  # never closed
    raises("row 4 has", write_csv(tmp_path / "o.csv", header, rows))


def test_numpy_messages_never_reach_the_user(tmp_path):
    # cells Python's float() takes and NumPy refuses: the old fallback showed NumPy's
    # 0-based "row 200, column 2"
    rows = rest_rows(300)
    cells = rows[200].split(",")
    cells[1] = "1_0"
    rows[200] = ",".join(cells)  # file row 202 (the header is row 1), column gx
    msg = raises(
        "row 202, column gx holds '1_0', which is not a number",
        write_csv(tmp_path / "u.csv", HEADER, rows),
    )
    for numpy_text in ("row 200", "column 2", "float64", "could not convert"):
        assert numpy_text not in msg
    rows = [f"{r},1.5" for r in rest_rows(3000)]
    rows[2500] = rows[2500][:-3] + "\u0661"  # an Arabic-Indic digit one, in the depth column
    raises(
        "row 2502, column depth holds '\u0661'",
        write_csv(tmp_path / "a.csv", HEADER + ",depth", rows),
    )
    rows = rest_rows(50)
    rows[40] += "\u00a0"  # a no-break space after az
    raises("row 42, column az holds '9.80665\\xa0'", write_csv(tmp_path / "s.csv", HEADER, rows))


# ---------------------------------------------------------------- paths that are not files


def test_fifo_and_socket_are_refused_up_front(tmp_path, monkeypatch):
    if not hasattr(os, "mkfifo"):
        pytest.skip("no os.mkfifo")
    for name in ("pipe.csv", "pipe.npz", "pipe.csv.gz"):
        os.mkfifo(tmp_path / name)
        raises("is not a regular file (it is a FIFO), so it cannot be read", tmp_path / name)
    good = write_csv(tmp_path / "good.csv", HEADER, rest_rows(3))
    raises("calibration file", good, calibration=tmp_path / "pipe.csv")
    if not hasattr(socket, "AF_UNIX"):
        return
    monkeypatch.chdir(tmp_path)  # a short socket path
    with socket.socket(socket.AF_UNIX) as sock:
        sock.bind("s.csv")
        raises("is not a regular file (it is a socket)", tmp_path / "s.csv")


@pytest.mark.parametrize("device", ["/dev/zero", "/dev/null"])
def test_character_devices_are_refused(device):
    if not os.path.exists(device):
        pytest.skip(f"{device} is absent")
    raises(f"record {device} is not a regular file (it is a character device)", device)


# ---------------------------------------------------------------- time units


@pytest.mark.parametrize(
    ("unit", "factor", "rate", "name"),
    [
        ("ms", 1e3, 100.0, "milliseconds (100 Hz)"),
        ("us", 1e6, 200.0, "microseconds (200 Hz)"),
        ("ns", 1e9, 1000.0, "nanoseconds (1 kHz)"),
    ],
)
def test_time_units(tmp_path, make_record, unit, factor, rate, name):
    rec = make_record(n=200, rate=rate, depth_every=None)
    path = tmp_path / "u.csv"
    write_record(path, ImuRecord(t=rec.t * factor, gyro=rec.gyro, accel=rec.accel))
    back = read_record(path, time_units=unit)
    np.testing.assert_allclose(back.t, rec.t, rtol=1e-12, atol=1e-15)
    assert back.sample_rate == pytest.approx(rate) and back.warnings == ()
    msg = raises(f"at or below 1 Hz, which no IMU has; they look to be in {name}", path)
    assert f"time_units='{unit}' (command line: --time-units {unit})" in msg


def test_time_stamps_that_cannot_be_seconds(tmp_path, make_record):
    rec = make_record(n=100, depth_every=None)
    path = tmp_path / "t.csv"
    write_record(path, ImuRecord(t=rec.t * 1e3, gyro=rec.gyro, accel=rec.accel))
    raises("nominal sample rate of 0.1 Hz, a step of 10 s, at or below 1 Hz", path)
    # integer milliseconds of a 1 kHz IMU: a step of exactly 1 "s"
    write_record(path, ImuRecord(t=np.arange(100.0), gyro=rec.gyro, accel=rec.accel))
    msg = raises("1 Hz, a step of 1 s", path)
    assert "milliseconds (1 kHz)" in msg and "--time-units ms" in msg
    assert read_record(path, time_units="ms").sample_rate == pytest.approx(1000.0)
    # seconds read as us: far above any IMU rate
    write_record(path, rec)
    msg = raises("100 MHz, a step of 1e-08 s, above 100 kHz", path, time_units="us")
    assert "they look to be in seconds (100 Hz)" in msg and "--time-units s" in msg
    # 1 MHz stamps in seconds: no unit makes that an IMU rate
    write_record(path, ImuRecord(t=rec.t * 1e-4, gyro=rec.gyro, accel=rec.accel))
    msg = raises("nominal sample rate of 1 MHz, a step of 1e-06 s, above 100 kHz", path)
    assert "--time-units" in msg and "time_units" in msg and "look to be" not in msg


# ---------------------------------------------------------------- warnings


def test_repeated_stamps_are_kept_and_counted(tmp_path, make_record):
    rec = make_record(n=100)
    t = rec.t.copy()
    for k in (10, 11, 50):  # three samples repeat the stamp before them (10 twice)
        t[k] = t[k - 1]
    t[11] = t[9]
    path = tmp_path / "r.csv"
    write_record(path, ImuRecord(t=t, gyro=rec.gyro, accel=rec.accel, depth=rec.depth))
    back = read_record(path)
    assert back.n == 100  # no row dropped
    (warning,) = back.warnings
    assert warning.startswith("3 samples repeat the previous time stamp (dt = 0, first at row 12)")
    assert "kept" in warning and "measurement updates" in warning
    assert (back.dt == 0).sum() == 3
    assert describe(back)["repeated_stamps"] == 3


def test_gaps_are_counted_and_irregular_sampling_is_fine(tmp_path, make_record):
    rec = make_record(n=200)
    rng = np.random.default_rng(1)
    steps = 0.01 * (1 + 0.3 * rng.uniform(-1, 1, size=199))  # jittered, no gap
    t = np.concatenate([[0.0], np.cumsum(steps)])
    path = tmp_path / "j.csv"
    write_record(path, ImuRecord(t=t, gyro=rec.gyro, accel=rec.accel))
    back = read_record(path)
    assert back.warnings == ()
    np.testing.assert_allclose(back.dt[1:], steps, rtol=1e-7)  # steps keep 9 digits
    steps[[40, 120]] = [0.1, 0.31]  # two gaps, the largest 0.31 s
    t = np.concatenate([[0.0], np.cumsum(steps)])
    write_record(path, ImuRecord(t=t, gyro=rec.gyro, accel=rec.accel))
    (warning,) = read_record(path).warnings
    assert warning.startswith("2 gaps longer than 5 nominal steps")
    assert "the largest is 0.31 s" in warning and "(row 123)" in warning
    assert read_record(path, gap_factor=20.0).warnings[0].startswith("1 gap longer than 20")
    assert describe(read_record(path))["gaps"] == 2


# ---------------------------------------------------------------- describe


@pytest.mark.parametrize("long_axis", Q.LONG_AXES)
def test_describe_rest_tilt_from_gravity(long_axis, make_record):
    euler = np.array([1.1, np.radians(7.0), -0.6])
    q = Q.quaternion_from_euler(euler, long_axis)
    f_b = np.asarray(Q.rotate_inverse(q, np.array([0.0, 0.0, G])))
    base = make_record(n=300)
    rec = ImuRecord(t=base.t, gyro=base.gyro, accel=np.tile(f_b, (300, 1)))
    info = describe(rec, long_axis=long_axis)
    rest = info["rest"]
    # the precession φ (heading) is not observable from gravity, inclination and spin are
    assert rest["inclination_deg"] == pytest.approx(7.0, abs=1e-9)
    assert rest["spin_deg"] == pytest.approx(np.degrees(euler[2]), abs=1e-9)
    axis = Q.long_axis_matrix(long_axis)[:, 2]
    independent = np.degrees(np.arccos(f_b @ axis / G))
    assert rest["inclination_deg"] == pytest.approx(independent, abs=1e-6)
    assert rest["looks_static"] and rest["accel_norm_g"] == pytest.approx(1.0)


def test_describe_facts(make_record):
    rec = make_record(n=500, rate=200.0, depth_every=5, temp=True, tilt_deg=3.0)
    info = describe(rec)
    assert info["samples"] == 500
    assert info["duration_s"] == pytest.approx(499 / 200)
    assert info["sample_rate_hz"] == pytest.approx(200.0)
    assert info["dt_s"]["median"] == pytest.approx(0.005)
    assert info["depth"] == {
        "present": True,
        "samples": 100,
        "missing": 400,
        "rate_hz": pytest.approx(99 / (499 / 200)),
        "first_m": pytest.approx(1.0),
        "last_m": pytest.approx(1.0 + 0.5 * 495 / 200),
        "min_m": pytest.approx(1.0),
        "max_m": pytest.approx(1.0 + 0.5 * 495 / 200),
    }
    for i, name in enumerate(["ax", "ay", "az"]):
        assert info["channels"][name]["mean"] == pytest.approx(rec.accel[:, i].mean())
        assert info["channels"][name]["std"] == pytest.approx(rec.accel[:, i].std())
    assert info["rest"]["samples"] == 201  # t <= 1 s at 200 Hz
    assert info["rest"]["inclination_deg"] == pytest.approx(3.0, abs=0.05)
    assert info["temp"]["mean_c"] == pytest.approx(rec.temp.mean())
    json.dumps(info, allow_nan=False)
    with pytest.raises(RecordError, match="long axis must be one of"):
        describe(rec, long_axis="w")


# ---------------------------------------------------------------- real record


def test_real_xio_foot_record():
    if not XIO_WALK.is_file():
        pytest.skip(f"{XIO_WALK} is absent")
    data_rows = XIO_WALK.read_text().count("\n") - 1
    assert data_rows == 16539
    # as the file is: its own column names, °/s and g
    raises("has no column t; columns found: 'Time (s)'", XIO_WALK)
    raises("--accel-units g", XIO_WALK, columns=XIO_COLUMNS)
    raises("--gyro-units deg/s", XIO_WALK, columns=XIO_COLUMNS, accel_units="g")
    rec = read_record(XIO_WALK, columns=XIO_COLUMNS, gyro_units="deg/s", accel_units="g")
    assert rec.n == data_rows
    assert (np.diff(rec.t) == 0).sum() == 205
    assert rec.warnings[0].startswith("205 samples repeat the previous time stamp")
    info = describe(rec)
    assert info["repeated_stamps"] == 205 and info["samples"] == data_rows
    assert info["duration_s"] == pytest.approx(41.618, abs=1e-3)
    assert info["sample_rate_hz"] == pytest.approx(398.3, abs=0.1)
    assert info["rest"]["accel_norm_g"] == pytest.approx(0.9997, abs=1e-3)  # PROVENANCE
    np.testing.assert_allclose(info["rest"]["gyro_mean_deg_s"], [-0.07, -0.39, -0.17], atol=0.01)
    assert np.abs(rec.gyro).max() == pytest.approx(np.radians(629), rel=0.01)


def test_an_accelerometer_that_never_reads_gravity_is_refused(tmp_path, make_record):
    rec = make_record(n=400, depth_every=None)
    path = tmp_path / "dead.csv"
    accel = 1e-3 * rec.accel  # a dead channel, or a unit far from m/s² and g
    accel[200, 2] = 50.0  # one cell cannot make it look alive
    write_record(path, ImuRecord(t=rec.t, gyro=rec.gyro, accel=accel))
    raises("never reads gravity", path)
    # a free-falling stretch between rests is no reason to refuse
    falls = rec.accel.copy()
    falls[100:300] *= 0.0
    write_record(path, ImuRecord(t=rec.t, gyro=rec.gyro, accel=falls))
    assert read_record(path).n == 400


# ------------------------------------------------------------------------------------------
# the magnetometer channel


def _with_mag(tmp_path, mag, name="mag.csv"):
    n = mag.shape[0]
    t = np.arange(n) / 100.0
    gyro = np.zeros((n, 3)) + 1e-3 * np.random.default_rng(0).normal(size=(n, 3))
    accel = np.tile([0.0, 0.0, 9.80665], (n, 1))
    path = tmp_path / name
    write_record(path, ImuRecord(t=t, gyro=gyro, accel=accel, mag=mag))
    return path


def test_magnetometer_columns_read_in_their_units_with_gaps(tmp_path):
    """``mx, my, mz`` in µT (or nT / gauss with ``mag_units``), NaN where a slower
    magnetometer has no sample; written and read back, CSV and .npz; cut by ``window``."""
    n = 200
    field = np.tile([20.0, -5.0, 42.0], (n, 1))
    field[1::2] = np.nan  # a magnetometer at half the IMU rate
    path = _with_mag(tmp_path, field)
    r = read_record(path)
    np.testing.assert_allclose(r.mag, field)
    assert "mx" in path.read_text().splitlines()[0]
    nano = _with_mag(tmp_path, field * 1e3, "nano.csv")
    np.testing.assert_allclose(read_record(nano, mag_units="nT").mag, field)
    npz = _with_mag(tmp_path, field, "mag.npz")
    np.testing.assert_allclose(read_record(npz).mag, field)
    assert r.window(0.5, 1.0).mag.shape == (51, 3)
    assert describe(r)["channels"]["mz"]["mean"] == pytest.approx(42.0)


@pytest.mark.parametrize(
    ("mag", "units", "message"),
    [
        (np.zeros((100, 3)), "uT", "reads zero on every axis"),
        (np.tile([20e3, -5e3, 42e3], (100, 1)), "uT", "pass --mag-units nT"),
        (np.tile([0.2, -0.05, 0.42], (100, 1)), "uT", "pass --mag-units gauss"),
        (np.full((100, 3), np.nan), "uT", "have no sample"),
    ],
)
def test_magnetometer_that_cannot_be_right_is_refused(tmp_path, mag, units, message):
    path = _with_mag(tmp_path, mag)
    with pytest.raises(RecordError, match=message):
        read_record(path, mag_units=units)


def test_magnetometer_needs_all_three_columns(tmp_path):
    path = _with_mag(tmp_path, np.tile([20.0, -5.0, 42.0], (100, 1)))
    lines = path.read_text().splitlines()
    header = lines[0].split(",")
    keep = [i for i, h in enumerate(header) if h != "mz"]
    path.write_text("\n".join(",".join(line.split(",")[i] for i in keep) for line in lines))
    with pytest.raises(RecordError, match="give all three"):
        read_record(path)


def test_a_relative_pressure_read_as_absolute_is_noted(tmp_path):
    """On deck a gauge (relative) pressure read as absolute puts the depth one atmosphere
    (10.1 m) above the surface: a warning names --p-atm 0.  A gauge's noise at the surface
    and a record that never reaches it are not taken for it."""
    rng = np.random.default_rng(3)
    n = 600
    deck = np.arange(n) < 200
    true_depth = np.where(deck, 0.0, 50.0)
    rel = 1025 * G * (true_depth + 1.6 * rng.normal(size=n))  # relative, 1.6 m of noise
    header = HEADER + ",pressure"
    rows = [f"{r},{p:.1f}" for r, p in zip(rest_rows(n), rel, strict=True)]
    path = write_csv(tmp_path / "rel.csv", header, rows)
    (warning,) = read_record(path).warnings
    assert "above the surface (median -10" in warning and "--p-atm 0" in warning
    back = read_record(path, p_atm=0.0)
    assert back.warnings == ()
    assert np.nanmedian(back.depth[~deck]) == pytest.approx(50.0, abs=0.5)
    offset = [f"{r},{d:.2f}" for r, d in zip(rest_rows(n), true_depth - 20.0, strict=True)]
    (warning,) = read_record(write_csv(tmp_path / "off.csv", HEADER + ",depth", offset)).warnings
    assert "check the depth column's offset" in warning
    surface = [f"{r},{d:.2f}" for r, d in zip(rest_rows(n), 1.6 * rng.normal(size=n), strict=True)]
    assert read_record(write_csv(tmp_path / "s.csv", HEADER + ",depth", surface)).warnings == ()
