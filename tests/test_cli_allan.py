"""``jaxins allan RECORD``: Table 1, --json, plots and the refusals (exit status 2)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from jaxins.cli import main
from jaxins.record import ImuRecord
from jaxins.records import write_record

G = 9.80665
ROOT = Path(__file__).resolve().parents[1]
FS = 50.0
ARW = 2e-4  # rad/s/√Hz (0.69 °/√h)
VRW = 0.0006 * G  # m/s²/√Hz, the paper's Table 1 figure read as an Allan coefficient
DEPTH_SIGMA, DEPTH_EVERY = 1.6, 5  # m per sample, one depth sample every 5 IMU samples


def _record(n: int = 20_000, *, seed: int = 0) -> ImuRecord:
    rng = np.random.default_rng(seed)
    t = np.arange(n) / FS
    gyro = 0.01 + ARW * math.sqrt(FS) * rng.standard_normal((n, 3))
    accel = np.array([0.0, 0.0, G]) + VRW * math.sqrt(FS) * rng.standard_normal((n, 3))
    depth = np.full(n, np.nan)
    depth[::DEPTH_EVERY] = 20.0 + DEPTH_SIGMA * rng.standard_normal(depth[::DEPTH_EVERY].size)
    return ImuRecord(t=t, gyro=gyro, accel=accel, depth=depth, source="synthetic")


@pytest.fixture(scope="module")
def record_path(tmp_path_factory: pytest.TempPathFactory) -> Path:
    path = tmp_path_factory.mktemp("allan") / "static.npz"
    write_record(path, _record())
    return path


def _run(capsys: pytest.CaptureFixture[str], *argv: str) -> tuple[int, str, str]:
    code = main(["allan", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def _refused(capsys: pytest.CaptureFixture[str], *argv: str) -> str:
    code, out, err = _run(capsys, *argv)
    assert code == 2 and out == ""
    assert err.count("\n") == 1 and err.startswith("jaxins allan: error: ")
    return err


def test_json_curves_noise_terms_and_r(capsys, record_path: Path) -> None:
    code, out, _ = _run(capsys, str(record_path), "--json", "--confidence", "0.95")
    assert code == 0
    obj = json.loads(out)
    assert list(obj["channels"]) == ["gx", "gy", "gz", "ax", "ay", "az", "depth"]
    for name, ch in obj["channels"].items():
        k = len(ch["taus"])
        assert k >= 8 and len(ch["adev"]) == len(ch["adev_lo"]) == len(ch["adev_hi"]) == k
        assert all(lo <= a <= hi for lo, a, hi in zip(ch["adev_lo"], ch["adev"], ch["adev_hi"],
                                                         strict=True))  # fmt: skip
        white = ch["noise"]["terms"]["white"]
        truth = {"g": ARW, "a": VRW, "d": DEPTH_SIGMA / math.sqrt(FS / DEPTH_EVERY)}[name[0]]
        assert white["identified"] and white["lo"] <= truth <= white["hi"], name
    assert obj["channels"]["depth"]["fs_hz"] == pytest.approx(FS / DEPTH_EVERY)
    assert obj["channels"]["gx"]["noise"]["terms"]["white"]["datasheet"]["unit"] == "°/√h"
    # eq. 23 / 24: σ = N √fs of the fitted coefficients
    r_a = np.array(obj["R_a"]["matrix"])
    n_acc = [obj["channels"][c]["noise"]["terms"]["white"]["value"] for c in ("ax", "ay", "az")]
    np.testing.assert_allclose(np.diag(r_a), np.array(n_acc) ** 2 * FS, rtol=1e-12)
    assert np.sqrt(r_a[0, 0]) == pytest.approx(VRW * math.sqrt(FS), rel=0.05)
    assert np.sqrt(obj["R_t"]["matrix"][0][0]) == pytest.approx(DEPTH_SIGMA, rel=0.08)
    assert np.array(obj["Q_gyro_bias"]["matrix"]).shape == (3, 3)
    assert obj["channels"]["gx"]["dropped_nan"] == 0 and not obj["channels"]["gx"]["resampled"]


def test_text_table_and_plots(capsys, record_path: Path, tmp_path: Path) -> None:
    code, out, _ = _run(capsys, str(record_path), "--channels", "gz", "ax", "depth",
                        "--out", str(tmp_path / "plots"), "--per-decade", "5")  # fmt: skip
    assert code == 0
    assert "Table 1 - Noise amplitudes" in out
    for line_start in ("gz ", "ax ", "depth "):
        assert any(line.startswith(line_start) for line in out.splitlines())
    assert "°/√h" in out and "m/s/√h" in out and "R_t (eq. 24)" in out
    assert "R_a (eq. 23)" not in out  # needs all three accelerometers
    pngs = sorted(p.name for p in (tmp_path / "plots").iterdir())
    assert pngs == ["allan_ax.png", "allan_depth.png", "allan_gz.png"]
    for p in pngs:
        assert (tmp_path / "plots" / p).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_refuses_too_long_tau(capsys, record_path: Path) -> None:
    err = _refused(capsys, str(record_path), "--taus", "1", "1000")
    assert "too short for τ = 1000 s" in err and "needs at least" in err


def test_non_uniform_sampling(capsys, tmp_path: Path) -> None:
    rec = _record(6000, seed=1)
    t = rec.t.copy()
    t[3000:] += 0.1  # a 0.12 s gap: five samples lost
    path = tmp_path / "gap.npz"
    write_record(path, ImuRecord(t=t, gyro=rec.gyro, accel=rec.accel, source="gap"))
    err = _refused(capsys, str(path))
    assert "not uniformly sampled" in err and "--resample" in err
    code, out, _ = _run(capsys, str(path), "--resample", "--json", "--channels", "gx")
    assert code == 0
    ch = json.loads(out)["channels"]["gx"]
    assert ch["resampled"] and ch["fs_hz"] == pytest.approx(FS)
    assert ch["n_samples"] == 6005


def test_missing_depth_samples(capsys, tmp_path: Path) -> None:
    rec = _record(6000, seed=2)
    depth = rec.depth.copy()
    due = np.flatnonzero(np.isfinite(depth))
    depth[due[[100, 101, 700]]] = np.nan  # three gauge samples lost
    path = tmp_path / "dropouts.npz"
    write_record(path, ImuRecord(t=rec.t, gyro=rec.gyro, accel=rec.accel, depth=depth))
    err = _refused(capsys, str(path), "--channels", "depth")
    assert "misses 3 of its 10 Hz samples" in err and "--drop-nan" in err
    code, out, _ = _run(capsys, str(path), "--channels", "depth", "--drop-nan", "--json")
    assert code == 0
    ch = json.loads(out)["channels"]["depth"]
    assert ch["dropped_nan"] == 3 and ch["n_samples"] == due.size - 3
    code, out, _ = _run(capsys, str(path), "--channels", "depth", "--drop-nan")
    assert "dropped 3 missing samples" in out


def test_nan_in_imu_column_names_the_row(capsys, tmp_path: Path) -> None:
    path = tmp_path / "nan.csv"
    write_record(path, _record(500, seed=3))
    lines = path.read_text().splitlines()
    cells = lines[42].split(",")
    cells[1] = ""  # gx of file row 43
    lines[42] = ",".join(cells)
    path.write_text("\n".join(lines) + "\n")
    err = _refused(capsys, str(path))
    assert "row 43" in err and "gx" in err


def test_refuses_bad_confidence(capsys, record_path: Path) -> None:
    assert "between 0 and 1" in _refused(capsys, str(record_path), "--confidence", "1.5")


def test_bundled_bench_record_recovers_its_sensor(capsys) -> None:
    """data/bench.csv (simulated static bench test): ARW 0.5 °/√h, 0.0006 g/√Hz accelerometer
    noise and a 1.6 m gauge at 10 Hz, as its truth sidecar states, within 95 % intervals."""
    bench, truth_path = ROOT / "data" / "bench.csv", ROOT / "data" / "bench.truth.json"
    if not bench.exists() or not truth_path.exists():
        pytest.skip("data/bench.csv is not there")
    sensor = json.loads(truth_path.read_text())["sensor"]
    code, out, _ = _run(capsys, str(bench), "--json", "--confidence", "0.95")
    assert code == 0
    obj = json.loads(out)
    for name in ("gx", "gy", "gz"):
        d = obj["channels"][name]["noise"]["terms"]["white"]["datasheet"]
        assert d["lo"] <= sensor["gyro_arw_deg_sqrt_h"] <= d["hi"], name
    vrw = sensor["accel_vrw_g_sqrt_hz"] * sensor["g"]
    for name in ("ax", "ay", "az"):
        w = obj["channels"][name]["noise"]["terms"]["white"]
        assert w["lo"] <= vrw <= w["hi"], name
    dep = obj["channels"]["depth"]["noise"]["sigma_per_sample"]
    assert dep["fs_hz"] == pytest.approx(sensor["depth_rate_hz"])
    assert dep["lo"] <= sensor["depth_noise_m"] <= dep["hi"]


def test_a_moving_record_is_refused_unless_an_interval_is_given(capsys, tmp_path: Path) -> None:
    from jaxins import simulate as sim

    record, _truth = sim.simulate_launch(
        3, sim.LaunchConfig(duration_s=20.0, release_time_s=8.0), sim.SensorConfig()
    )
    path = tmp_path / "launch.csv"
    write_record(path, record)
    err = _refused(capsys, str(path))
    assert "not static" in err and "--interval 0:" in err
    code, out, _ = _run(capsys, str(path), "--interval", "0:7.5", "--json")
    assert code == 0
    assert json.loads(out)["channels"]["gx"]["n_samples"] == 751
