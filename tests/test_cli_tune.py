"""``jaxins tune``: JSON keys and values, the params file (read back by the tuning package and
by ``jaxins reconstruct``'s reader), the text report, bad options refused with one sentence.

Record: the simulated 30 s launch of ``tests/test_tuning.py`` (50 Hz, release at 8 s,
accelerometer 0.0004 g/√Hz, depth gauge 0.5 m at 10 Hz) written as CSV.
"""

from __future__ import annotations

import json
import math

import pytest

import jaxins  # noqa: F401
from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.records import write_record
from tuning import read_params_file


@pytest.fixture(scope="module")
def launch_csv(tmp_path_factory):
    sensor = sim.SensorConfig(
        imu_rate_hz=50.0,
        accel_vrw_g_sqrt_hz=0.0004,
        depth_noise_m=0.5,
        gyro_lsb_deg_s=0.0,
        accel_lsb_mg=0.0,
    )
    record, truth = sim.simulate_launch(
        3, sim.LaunchConfig(duration_s=30.0, release_time_s=8.0), sensor
    )
    path = tmp_path_factory.mktemp("tune") / "launch.csv"
    write_record(path, record, significant_digits=12)
    return path, truth


@pytest.fixture(scope="module")
def tuned(launch_csv, tmp_path_factory):
    path, truth = launch_csv
    out = tmp_path_factory.mktemp("tuned") / "params.json"
    return path, truth, out


def test_json_output_and_params_file(tuned, capsys):
    path, truth, out = tuned
    code = main(["tune", str(path), "--json", "--out", str(out), "--starts", "2"])
    assert code == 0
    doc = json.loads(capsys.readouterr().out)
    for key in ("params", "stderr", "loglik_before", "loglik_after", "iterations", "grad_norm"):
        assert key in doc
    assert set(doc["params"]) == {"attitude", "translation"}
    for block, values in doc["params"].items():
        assert set(values) == set(doc["stderr"][block]) == set(doc["identified"][block])
        assert all(v > 0 for v in values.values())
    t = doc["params"]["translation"]
    assert 1 / 1.5 < t["accel_noise_density"] / truth.accel_vrw < 1.5
    assert 1 / 1.5 < t["depth_sigma"] / truth.depth_sigma < 1.5
    assert 1 / 1.5 < doc["params"]["attitude"]["accel_sigma"] / truth.accel_sigma < 1.5
    assert doc["loglik_after"] > doc["loglik_before"]
    assert doc["iterations"] > 0 and math.isfinite(doc["grad_norm"]) and doc["seconds"] > 0
    assert all(len(b["starts"]) == 2 and b["starts_agree"] for b in doc["blocks"].values())
    assert doc["out"] == str(out)
    # the file: the same numbers, as builder keywords
    back = read_params_file(out)
    assert back.translation["depth_sigma"] == pytest.approx(t["depth_sigma"])
    assert back.attitude["accel_sigma"] == pytest.approx(doc["params"]["attitude"]["accel_sigma"])
    assert back.meta["source"] == str(path)


def test_params_file_is_what_reconstruct_reads(tuned):
    """The shared format: ``jaxins reconstruct --params`` reads the same values with the one
    reader, and the reconstruction runs them."""
    from jaxins import reconstruct
    from jaxins.cli.reconstruct import register, settings_from_args

    _, _, out = tuned
    if not out.exists():
        pytest.skip("needs test_json_output_and_params_file first")
    back = read_params_file(out)
    import argparse

    parser = argparse.ArgumentParser()
    register(parser.add_subparsers())
    args = parser.parse_args(["reconstruct", "record.csv", "--params", str(out)])
    settings = settings_from_args(args)
    assert dict(settings.attitude) == pytest.approx(back.attitude)
    assert dict(settings.translation) == pytest.approx(back.translation)
    # what tuning finds is plausible by the one validator's ranges: no note
    assert isinstance(settings, reconstruct.ReconstructSettings)
    assert settings.parameter_notes() == []


def test_text_report(launch_csv, capsys):
    path, _ = launch_csv
    code = main(["tune", str(path), "--block", "attitude", "--starts", "1", "--nis"])
    assert code == 0
    text = capsys.readouterr().out
    assert "attitude block" in text and "translation block" not in text
    assert "log-likelihood" in text and "accel_sigma" in text and "identified" in text
    assert "gravity" in text and "consistent" in text


@pytest.mark.parametrize(
    ("options", "message"),
    [
        (["--free", "attitude.depth_sigma"], "not a tuning parameter"),
        (["--free", "depth_sigma"], "BLOCK.NAME"),
        (["--starts", "9"], "--starts"),
        (["--set", "translation.depth_sigma=abc"], "not a number"),
        (["--set", "translation.depth_sigma=-1"], "positive"),
    ],
)
def test_bad_options_are_one_sentence(launch_csv, capsys, options, message):
    path, _ = launch_csv
    assert main(["tune", str(path), *options]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("jaxins tune: error:") and message in err
    assert len(err.splitlines()) == 1


def test_missing_record(tmp_path, capsys):
    assert main(["tune", str(tmp_path / "none.csv")]) == 2
    assert "jaxins tune: error:" in capsys.readouterr().err
