"""Hostile inputs through ``summary``, ``reconstruct``, ``allan`` and ``tune``.

Every row of :data:`REFUSED` must end in exit 2 with one sentence on stderr (no traceback,
no NumPy or matplotlib warning); every row of :data:`ACCEPTED` in exit 0 with each finite
answer within 3σ of the simulator's truth and a ``note:`` naming what was excluded or
doubted.  The rows cover the issue's table (unit and sign mistakes, zero or infinite noise
levels, corrupt cells, truncated lines) and the malformed files the reader refuses.
"""

from __future__ import annotations

import gzip
import json
import os
import warnings
from dataclasses import replace

import numpy as np
import pytest

from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.records import write_record

BASE = sim.LaunchConfig(duration_s=20.0, release_time_s=4.0)
COMMANDS = ("summary", "reconstruct", "allan", "tune")
#: a launch is not static: ``allan`` refuses it too; ``summary`` only describes it
LAUNCH_COMMANDS = ("reconstruct", "allan", "tune")


@pytest.fixture(autouse=True)
def _no_compilation_cache(monkeypatch):
    monkeypatch.setenv("JAXINS_CACHE_DIR", "off")


@pytest.fixture(scope="module")
def launch():
    rng = np.random.default_rng(21)
    config = sim.sample_launch_config(rng, base=BASE, spin_rate_deg_s=30.0)
    return sim.simulate_launch(21, config, sim.sample_sensor_config(rng))


def _csv(record, path):
    write_record(path, record)
    return path


def _text(path, text):
    path.write_text(text)
    return path


def _edit_line(record, path, row, old_to_new):
    """Write ``record`` and rewrite file row ``row`` (1-based, header = 1)."""
    write_record(path, record)
    lines = path.read_text().splitlines()
    lines[row - 1] = old_to_new(lines[row - 1])
    path.write_text("\n".join(lines) + "\n")
    return path


def _cell(col: int, value: str):
    def edit(line: str) -> str:
        cells = line.split(",")
        cells[col] = value
        return ",".join(cells)

    return edit


def _genuine(record, folder):
    """The launch as it is, for the rows whose mistake is in an option."""
    return _csv(record, folder / "launch.csv")


def _npz(record, path, **changes):
    arrays = {"t": record.t, "ax": record.accel[:, 0], "ay": record.accel[:, 1]}
    arrays |= {"az": record.accel[:, 2], "gx": record.gyro[:, 0], "gy": record.gyro[:, 1]}
    arrays |= {"gz": record.gyro[:, 2], **changes}
    np.savez(path, **arrays)
    return path


def _params(path, attitude):
    path.write_text('{"format": "jaxins-params/1", "attitude": ' + attitude + "}")
    return path


def _fifo(path):
    os.mkfifo(path)
    return path


# name -> (make(record, tmp) -> path or str, extra options, commands that must refuse)
REFUSED = {
    "missing file": (lambda r, d: d / "absent.csv", [], COMMANDS),
    "empty file": (lambda r, d: _text(d / "e.csv", ""), [], COMMANDS),
    "header only": (lambda r, d: _text(d / "h.csv", "t,gx,gy,gz,ax,ay,az\n"), [], COMMANDS),
    "no header": (
        lambda r, d: _text(d / "n.csv", "0,0,0,0,0,0,9.8\n1,0,0,0,0,0,9.8\n"),
        [],
        COMMANDS,
    ),
    "missing column": (
        lambda r, d: _text(d / "m.csv", "t,gx,gy,gz,ax,ay\n0,0,0,0,0,0\n"),
        [],
        COMMANDS,
    ),
    "duplicated column": (
        lambda r, d: _text(d / "dup.csv", "t,gx,gx,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n"),
        [],
        COMMANDS,
    ),
    "word in gx": (lambda r, d: _edit_line(r, d / "w.csv", 202, _cell(1, "abc")), [], COMMANDS),
    "empty ax cell": (lambda r, d: _edit_line(r, d / "ea.csv", 50, _cell(4, "")), [], COMMANDS),
    "NaN time": (lambda r, d: _edit_line(r, d / "nt.csv", 9, _cell(0, "nan")), [], COMMANDS),
    "inf gyro": (lambda r, d: _edit_line(r, d / "ig.csv", 9, _cell(2, "inf")), [], COMMANDS),
    "inf depth": (lambda r, d: _edit_line(r, d / "id.csv", 2, _cell(7, "inf")), [], COMMANDS),
    "time backwards": (
        lambda r, d: _edit_line(r, d / "tb.csv", 30, _cell(0, "0.001")),
        [],
        COMMANDS,
    ),
    "ragged row": (lambda r, d: _edit_line(r, d / "rr.csv", 40, lambda s: s + ",1"), [], COMMANDS),
    "blank row": (lambda r, d: _edit_line(r, d / "br.csv", 40, lambda s: ""), [], COMMANDS),
    "quoted comma": (
        lambda r, d: _edit_line(r, d / "qc.csv", 40, _cell(1, '"0,01"')),
        [],
        COMMANDS,
    ),
    "binary file": (
        lambda r, d: (d / "b.csv").write_bytes(b"\xff\xfe\x00\x01" * 64) and d / "b.csv",
        [],
        COMMANDS,
    ),
    "corrupt gzip": (
        lambda r, d: (d / "c.csv.gz").write_bytes(b"\x1f\x8b" + b"x" * 50) and d / "c.csv.gz",
        [],
        COMMANDS,
    ),
    "a folder": (lambda r, d: d, [], COMMANDS),
    "a FIFO": (lambda r, d: _fifo(d / "fifo.csv"), [], COMMANDS),
    "one sample": (
        lambda r, d: _text(d / "one.csv", "t,gx,gy,gz,ax,ay,az\n0,0,0,0,0,0,9.8\n"),
        [],
        COMMANDS,
    ),
    "accel in g read as m/s^2": (
        lambda r, d: _csv(replace(r, accel=r.accel / 9.80665), d / "g.csv"),
        [],
        COMMANDS,
    ),
    "accel in m/s^2 read as g": (_genuine, ["--accel-units", "g"], COMMANDS),
    "time in ms": (lambda r, d: _csv(replace(r, t=r.t * 1000), d / "tms.csv"), [], COMMANDS),
    "whole gyro in deg/s, fast spin": (
        lambda r, d: _csv(replace(r, gyro=np.degrees(r.gyro) * 3), d / "deg3.csv"),
        [],
        COMMANDS,
    ),
    "boolean npz column": (lambda r, d: _npz(r, d / "b.npz", gx=r.gyro[:, 0] > 0), [], COMMANDS),
    "npz lengths differ": (lambda r, d: _npz(r, d / "l.npz", gx=r.gyro[:-1, 0]), [], COMMANDS),
    "calibration scale true": (
        _genuine,
        ["--calibration", 'CAL:{"gyro": {"scale": true}}'],
        COMMANDS,
    ),
    "calibration scale 0": (_genuine, ["--calibration", 'CAL:{"accel": {"scale": 0}}'], COMMANDS),
    "--interval without a colon": (_genuine, ["--interval", "5"], COMMANDS),
    "--interval outside the record": (_genuine, ["--interval", "100:200"], COMMANDS),
    "a gap of 9 steps in the fall": (
        lambda r, d: _csv(replace(r, t=r.t + 0.08 * (np.arange(r.n) >= 600)), d / "gf.csv"),
        [],
        ("reconstruct", "tune"),
    ),
    "a gap of 5 s at rest": (
        lambda r, d: _csv(replace(r, t=r.t + 5.0 * (np.arange(r.n) >= 100)), d / "g5s.csv"),
        [],
        ("reconstruct", "tune"),
    ),
    "a gap of 1e6 s at rest": (
        lambda r, d: _csv(replace(r, t=r.t + 1e6 * (np.arange(r.n) >= r.n - 100)), d / "gr.csv"),
        [],
        ("reconstruct",),
    ),
    "gyro without noise at rest (nothing to tune on)": (
        lambda r, d: _csv(replace(r, gyro=np.round(r.gyro, 1)), d / "coarse.csv"),
        [],
        ("tune",),
    ),
    "dead accelerometer (zeros)": (
        lambda r, d: _csv(replace(r, accel=0 * r.accel), d / "zeros.csv"),
        [],
        COMMANDS,
    ),
    "rho 0": (_genuine, ["--rho", "0"], COMMANDS),
    "negative g": (_genuine, ["--g", "-9.8"], COMMANDS),
    # the channels contradict each other: each one plausible alone
    "depth negated": (
        lambda r, d: _csv(replace(r, depth=-r.depth), d / "neg.csv"),
        [],
        LAUNCH_COMMANDS,
    ),
    "depth in feet": (
        lambda r, d: _csv(replace(r, depth=r.depth / 0.3048), d / "ft.csv"),
        [],
        LAUNCH_COMMANDS,
    ),
    "pressure in kPa read as Pa": (
        lambda r, d: _csv(replace(r, depth=r.depth / 1000), d / "kpa.csv"),
        [],
        LAUNCH_COMMANDS,
    ),
    "pressure in dbar read as Pa": (
        lambda r, d: _csv(replace(r, depth=r.depth / 1e4), d / "dbar.csv"),
        [],
        LAUNCH_COMMANDS,
    ),
    "gyro in deg/s under the rad/s limit": (
        lambda r, d: _csv(replace(r, gyro=np.degrees(r.gyro)), d / "deg.csv"),
        [],
        LAUNCH_COMMANDS,
    ),
    # options that cannot be right
    "--accel-sigma 0": (_genuine, ["--accel-sigma", "0"], ("reconstruct",)),
    "--depth-sigma 0": (_genuine, ["--depth-sigma", "0"], ("reconstruct",)),
    "--zupt-sigma inf": (_genuine, ["--zupt-sigma", "inf"], ("reconstruct",)),
    "params accel_sigma 0": (_genuine, ["--params", 'PARAMS:{"accel_sigma": 0}'], ("reconstruct",)),
    "params Infinity": (
        _genuine,
        ["--params", 'PARAMS:{"gyro_noise_density": Infinity}'],
        ("reconstruct",),
    ),
    "params 1e300": (_genuine, ["--params", 'PARAMS:{"accel_sigma": 1e300}'], ("reconstruct",)),
    "--tip-offset -1": (_genuine, ["--tip-offset", "-1"], ("reconstruct",)),
    "--set accel_sigma 0": (_genuine, ["--set", "attitude.accel_sigma=0"], ("tune",)),
}


def _options(extra, tmp_path):
    out = []
    for item in extra:
        if item.startswith("CAL:"):
            item = str(_text(tmp_path / "cal.json", item[4:]))
        elif item.startswith("PARAMS:"):
            item = str(_params(tmp_path / "params.json", item[7:]))
        out.append(item)
    return out


def _run(capsys, command, path, extra, tmp_path):
    options = ["--out", str(tmp_path / "out")] if command in ("reconstruct",) else []
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)
        code = main([command, str(path), *_options(extra, tmp_path), *options])
    out, err = capsys.readouterr()
    return code, out, err


def test_the_table_is_large_enough():
    assert len(REFUSED) + len(ACCEPTED) >= 40


@pytest.mark.parametrize("name", list(REFUSED))
def test_refused_with_one_sentence(launch, tmp_path, capsys, name):
    make, extra, commands = REFUSED[name]
    path = make(launch[0], tmp_path)
    for command in commands:
        code, out, err = _run(capsys, command, path, extra, tmp_path)
        assert code == 2, (command, out, err)
        assert out == "", command
        lines = [line for line in err.splitlines() if "error:" in line]
        assert len(lines) == 1, (command, err)
        assert "Traceback" not in err and "Warning" not in err, err
        assert lines[0].endswith("."), lines[0]


def _gz(record, path):
    plain = _csv(record, path.with_suffix(""))
    path.write_bytes(gzip.compress(plain.read_bytes()))
    return path


def _quoted(record, path):
    write_record(path, record)
    lines = path.read_text().splitlines()
    lines = [",".join(f'"{c}"' if c else c for c in line.split(",")) for line in lines]
    path.write_text("\n".join(lines) + "\n")
    return path


def _one(record, path, what, value):
    if what == "depth":
        depth = record.depth.copy()
        have = np.flatnonzero(np.isfinite(depth))
        depth[have[value[0]]] = value[1]
        return _csv(replace(record, depth=depth), path)
    array = getattr(record, what).copy()
    array[1000, 2] = value
    return _csv(replace(record, **{what: array}), path)


# name -> (make, extra options, words a note must hold)
ACCEPTED = {
    "one accelerometer cell 1e308": (
        lambda r, d: _one(r, d / "a.csv", "accel", 1e308),
        [],
        "isolated outlying",
    ),
    "one gyro cell -1e308": (
        lambda r, d: _one(r, d / "gy.csv", "gyro", -1e308),
        [],
        "isolated outlying",
    ),
    "one depth cell 1e308": (
        lambda r, d: _one(r, d / "d.csv", "depth", (100, 1e308)),
        [],
        "isolated outlying",
    ),
    "last depth cell truncated": (
        lambda r, d: _one(r, d / "t.csv", "depth", (-1, 15.0)),
        [],
        "isolated outlying",
    ),
    "a 0.2 s gap at rest": (
        lambda r, d: _csv(replace(r, t=r.t + 0.2 * (np.arange(r.n) >= 100)), d / "g5.csv"),
        [],
        "gap",
    ),
    # two distinct samples on each stamp: read on the regular clock the stamps scatter about
    "every other stamp repeated": (
        lambda r, d: _csv(replace(r, t=r.t[np.arange(r.n) // 2 * 2]), d / "rep.csv"),
        [],
        "the samples are read on that clock",
    ),
    "every other stamp repeated, as recorded": (
        lambda r, d: _csv(replace(r, t=r.t[np.arange(r.n) // 2 * 2]), d / "rep.csv"),
        ["--stamps", "recorded"],
        "repeat the previous time stamp",
    ),
    "gzip'd record": (lambda r, d: _gz(r, d / "r.csv.gz"), [], None),
    "quoted cells": (lambda r, d: _quoted(r, d / "q.csv"), [], None),
    "negated depth, accepted": (
        lambda r, d: _csv(replace(r, depth=-r.depth), d / "neg.csv"),
        ["--accept-inconsistent"],
        "NOT TRUSTWORTHY",
    ),
}


@pytest.mark.parametrize("name", list(ACCEPTED))
def test_accepted_answers_agree_with_the_truth(launch, tmp_path, capsys, name):
    record, truth = launch
    make, extra, words = ACCEPTED[name]
    path = make(record, tmp_path)
    code, out, err = _run(capsys, "reconstruct", path, [*extra, "--json", "--no-figures"], tmp_path)
    assert code == 0, err
    assert "Traceback" not in err and "Warning" not in err
    result = json.loads(out)
    if words is not None:
        assert any(words in line for line in err.splitlines() if "note:" in line), err
    trusted = "NOT TRUSTWORTHY" not in err
    for key, true in (
        ("final_inclination_deg", truth.final_inclination_deg),
        ("final_depth_m", truth.final_depth_m),
        ("penetration_m", truth.penetration_m),
    ):
        value, sigma = result[key], result["sigma"][key]
        if value is None or not trusted:
            continue
        assert abs(value - true) < 3 * sigma + 1e-9, (key, value, sigma, true)
    if not trusted:
        details = json.loads((tmp_path / "out" / "result.json").read_text())
        assert details["verdict"] == "untrustworthy" and details["trustworthy"] is False


@pytest.mark.parametrize("factor", [2.0, 0.5])
def test_an_accelerometer_off_by_a_factor_is_named(launch, factor):
    """An accelerometer whose scale is off by a factor (counts of a ±2 g setting converted as
    ±4 g, or the reverse) finds no rest, so nothing at rest is estimated: the note says why,
    naming the size it reads where the record starts still."""
    from jaxins.reconstruct import reconstruct

    record, _ = launch
    recon = reconstruct(replace(record, accel=np.asarray(record.accel) * factor))
    assert recon.verdict == "unknown"
    words = f"the accelerometer reads {factor:.3g}"
    assert any(words in n and "full-scale range" in n for n in recon.notes), recon.notes


def test_a_fall_faster_than_anything_in_water_is_not_reported():
    """At half its scale this launch's accelerometer integrates the fall to 125 m/s: the
    impact speed and what depends on it are not reported (before: 124.9 m/s and a depth at
    impact of 2,898 m were printed), and a note says why."""
    from jaxins import montecarlo as mc
    from jaxins.reconstruct import ReconstructSettings, reconstruct

    _, record, truth = mc.draw_launches(1, seed=94, sensor_options={"imu_rates_hz": (100.0,)})[0]
    half = replace(record, accel=np.asarray(record.accel) * 0.5)
    recon = reconstruct(half, ReconstructSettings(long_axis=truth.long_axis))
    for key in ("impact_speed_m_s", "impact_depth_m", "penetration_m"):
        assert recon.values[key] is None, key
    assert any("faster than anything falls through water" in n for n in recon.notes)
