"""One validator for every noise level, prior and gate (:mod:`jaxins.parameter_properties`):
the same values are refused from Python settings, the command line and params files, each
with one sentence; implausible but possible values become notes."""

from __future__ import annotations

import inspect
import math

import pytest

from jaxins import attitude as att
from jaxins import noise_levels as nl
from jaxins import translation as tr
from jaxins.cli import main
from jaxins.parameter_properties import PROPERTIES, check_parameter
from jaxins.params_file import read_params_file
from jaxins.reconstruct import (
    ATTITUDE_OPTIONS,
    ATTITUDE_TUNABLE,
    TRANSLATION_OPTIONS,
    TRANSLATION_TUNABLE,
    ReconstructSettings,
)


def test_every_tunable_name_is_declared_and_its_defaults_are_plausible():
    assert set(ATTITUDE_TUNABLE) | set(TRANSLATION_TUNABLE) == set(PROPERTIES)
    builders = {
        k: v for k, v in {**TRANSLATION_OPTIONS, **ATTITUDE_OPTIONS}.items() if v is not None
    }
    builders.update({e.name: e.properties.default for e in nl.entries()})
    for builder in (att.attitude_params, tr.translation_params):
        for name, p in inspect.signature(builder).parameters.items():
            if name in PROPERTIES and isinstance(p.default, float):
                builders.setdefault(name, p.default)
    for name, value in builders.items():
        assert check_parameter(name, value, where=name) is None, name
    for p in PROPERTIES.values():
        assert 0 < p.low < p.high and p.unit is not None and p.help


@pytest.mark.parametrize(
    ("name", "value", "words"),
    [
        ("accel_sigma", 0.0, "must be a positive number"),
        ("accel_sigma", -1.0, "must be a positive number"),
        ("accel_sigma", math.nan, "must be a positive number"),
        ("accel_sigma", math.inf, "must be a positive number"),
        ("depth_sigma", 0.0, "must be a positive number"),
        ("depth_sigma", 1e300, "more than 1000 times outside"),
        ("gyro_noise_density", 1e-12, "more than 1000 times outside"),
        ("zupt_sigma", True, "must be a number"),
        ("zupt_sigma", "0.01", "must be a number"),
        ("nis_gate", 0.0, "or inf"),
        ("nonsense", 1.0, "unknown parameter"),
    ],
)
def test_values_that_cannot_be_right_are_refused(name, value, words):
    with pytest.raises(ValueError, match=words):
        check_parameter(name, value, where="here")
    if name in ATTITUDE_TUNABLE:
        with pytest.raises(ValueError, match=words):
            ReconstructSettings(attitude={name: value})


def test_meaningful_zero_and_infinity_and_notes():
    assert check_parameter("heading_sigma0", 0.0, where="x") is None
    assert check_parameter("nis_gate", math.inf, where="x") is None
    assert check_parameter("gravity_gate", math.inf, where="x") is None
    # a random walk may vanish (tuning drives a zero truth there): a note, not a refusal
    assert "outside the plausible" in check_parameter("gyro_bias_walk", 1e-14, where="x")
    note = check_parameter("accel_sigma", 20.0, where="--accel-sigma")
    assert note.startswith("--accel-sigma") and "outside the plausible 0.0001 to 5 m/s²" in note
    assert ReconstructSettings(attitude={"accel_sigma": 20.0}).parameter_notes() == [
        "attitude parameter accel_sigma in the settings (accelerometer σ per sample in the "
        "gravity update) is 20 m/s², outside the plausible 0.0001 to 5 m/s²; the results "
        "rest on it."
    ]


@pytest.mark.parametrize(
    "args",
    [
        ["--accel-sigma", "0"],
        ["--depth-sigma", "0"],
        ["--gyro-noise-density", "-1"],
        ["--zupt-sigma", "nan"],
        ["--position-noise", "inf"],
    ],
)
def test_command_line_refuses_with_one_sentence(tmp_path, capsys, args):
    code = main(["reconstruct", str(tmp_path / "absent.csv"), *args])
    err = capsys.readouterr().err
    assert code == 2
    assert err.count("\n") == 1 and err.startswith("jaxins reconstruct: error: " + args[0])


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ('{"accel_sigma": 0}', "must be a positive number"),
        ('{"accel_sigma": Infinity}', "must be a positive number"),
        ('{"accel_sigma": 1e300}', "more than 1000 times outside"),
        ('{"accel_sigma": true}', "must be a number"),
    ],
)
def test_params_files_refuse_the_same_values(tmp_path, capsys, text, words):
    path = tmp_path / "tuned.json"
    path.write_text('{"format": "jaxins-params/1", "attitude": ' + text + "}")
    with pytest.raises(ValueError, match=words):
        read_params_file(path)
    code = main(["reconstruct", str(tmp_path / "absent.csv"), "--params", str(path)])
    err = capsys.readouterr().err
    assert code == 2 and words in err and err.count("\n") == 1
