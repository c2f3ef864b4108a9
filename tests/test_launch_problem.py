"""One launch problem: ``jaxins tune``, ``jaxins reconstruct --params`` and the report's
predictive run the same model on the bundled launch, and every noise level is declared once
(:mod:`jaxins.noise_levels`) and generated into the command line, the params file and the
tuning layout."""

from __future__ import annotations

import json
from pathlib import Path

import jax.numpy as jnp
import numpy as np
import pytest

from jaxins import noise_levels as nl
from jaxins import params_file as pf
from jaxins import reconstruct as rc
from jaxins.cli import build_parser, main
from jaxins.parameter_properties import PROPERTIES, ParameterProperties
from jaxins.records import read_record
from tuning import TuneSettings, attitude_parameters, translation_parameters, tune_setup
from tuning.parameters import block_terms
from tuning.report import _center_from_params, _predict_one, _settings_from_params

LAUNCH = Path(__file__).resolve().parents[1] / "data" / "launch.csv"


@pytest.fixture(scope="module")
def tuned(tmp_path_factory):
    """``jaxins tune --nis --out`` then ``jaxins reconstruct --params`` on the bundled
    launch."""
    out = tmp_path_factory.mktemp("launch_problem")
    params = out / "tuned.json"
    assert main(["tune", str(LAUNCH), "--nis", "--out", str(params)]) == 0
    argv = ["reconstruct", str(LAUNCH), "--params", str(params), "--no-figures"]
    assert main([*argv, "--out", str(out / "r")]) == 0
    details = json.loads((out / "r" / "result.json").read_text())
    return pf.read_params_file(params), details


def test_tuned_loglik_is_the_reconstruction_forward_pass(tuned):
    """The log-likelihood ``jaxins tune`` maximised, at the tuned levels, is the one the
    forward filters of ``jaxins reconstruct --params`` accumulate (to 1e-10 relative): the
    reconstruction's gates reject nothing there, so the open gates of the likelihood do not
    matter."""
    params, details = tuned
    assert params.meta["gated_at_optimum"] == {
        "attitude": {"gravity": 0},
        "translation": {"depth": 0, "zupt": 0},
    }
    for block in ("attitude", "translation"):
        tuned_ll = params.meta["loglik_after"][block]
        assert details["loglik"][block] == pytest.approx(tuned_ll, rel=1e-10), block
    # the reconstruction ran the file's levels
    for block, values in params.levels.items():
        for name, value in values.items():
            assert details["levels"][block][name] == pytest.approx(value, rel=1e-12)
            assert details["level_sources"][f"{block}.{name}"] == "given"


def test_report_predictive_at_the_optimum_is_reconstruct_params(tuned):
    """The report's predictive, pushed through the launch problem its likelihoods sampled
    at the params file's levels, gives what ``jaxins reconstruct --params`` gives (to
    1e-9)."""
    params, details = tuned
    record = read_record(LAUNCH)
    setup = tune_setup(record, _settings_from_params(params, TuneSettings()))
    prep = setup.prepared
    sets = {"attitude": setup.attitude.parameters, "translation": setup.translation}
    u = {b: _center_from_params(sets[b], params, b) for b in sets}
    fixed = tuple({k: jnp.asarray(v) for k, v in sets[b].fixed_values().items()} for b in sets)
    out = _predict_one(
        jnp.asarray(u["attitude"]),
        jnp.asarray(u["translation"]),
        fixed,
        (prep.attitude, prep.translation),
        prep.inputs,
        prep.summary_args(),
        layouts=(sets["attitude"].layout(), sets["translation"].layout()),
        smoothed=True,
        subtract=True,
        long_axis="z",
    )
    from tuning.report import QUANTITIES

    for j, key in enumerate(QUANTITIES):
        assert float(out[0][j]) == pytest.approx(details["values"][key], rel=1e-9, abs=1e-9)
        assert float(out[1][j]) == pytest.approx(details["sigma"][key], rel=1e-9)


# ------------------------------------------------------------------------------------------
# one declaration


def _reconstruct_options() -> set[str]:
    parser = build_parser()
    sub = next(a for a in parser._actions if a.dest == "command")
    return {o for a in sub.choices["reconstruct"]._actions for o in a.option_strings}


def test_every_level_is_declared_once_and_generated_everywhere():
    """Each noise level appears once per block in the declaration, and the command line's
    options, the params file's names and the tuning layout are exactly the declaration's."""
    declared = [(e.block, e.name) for e in nl.entries()]
    assert len(declared) == len(set(declared)) == 9
    flags = {"--" + name.replace("_", "-") for _, name in declared}
    assert flags <= _reconstruct_options()
    for block in nl.BLOCKS:
        names = [n for b, n in declared if b == block]
        assert list(block_terms(block)) == names
        assert list(getattr(nl.default_levels(), block)._fields) == names
    assert [p.name for p in attitude_parameters().parameters] == [
        n for b, n in declared if b == "attitude"
    ]
    assert [p.name for p in translation_parameters().parameters] == [
        n for b, n in declared if b == "translation"
    ]
    # every name is a physical quantity with a unit, range and help
    assert all(name in PROPERTIES for _, name in declared)


def test_a_level_added_to_the_declaration_appears_in_all_three(monkeypatch, tmp_path):
    """Adding a level to :data:`jaxins.noise_levels.NOISE_PROPERTIES` (and its physical
    properties) is all it takes: the options, the params file and the tuning layout follow."""
    from collections import namedtuple

    fields = (*nl.TranslationNoise._fields, "sway_sigma")
    Extended = namedtuple("TranslationNoise", fields)
    tree = Extended(*nl.NOISE_PROPERTIES.translation, nl.NoiseProperties(0.05))
    monkeypatch.setattr(nl, "NOISE_PROPERTIES", nl.NoiseLevels(nl.NOISE_PROPERTIES.attitude, tree))
    monkeypatch.setitem(PROPERTIES, "sway_sigma", ParameterProperties("m", 1e-3, 1.0, help="sway"))
    assert "--sway-sigma" in {o.flag for o in nl.noise_options()}
    assert "sway_sigma" in block_terms("translation")
    assert "sway_sigma" in {p.name for p in translation_parameters().parameters}
    path = tmp_path / "p.json"
    pf.write_params_file(path, pf.params_document({"translation": {"sway_sigma": 0.1}}))
    assert pf.read_params_file(path).translation == {"sway_sigma": 0.1}
    assert (
        list(nl.levels_from_mapping({"translation": {"sway_sigma": 0.2}}).translation[-1])
        == [0.2] * 3
    )


def test_levels_round_trip_and_refuse_unknown_names():
    levels = nl.levels_from_mapping(
        {"attitude": {"accel_sigma": [0.01, 0.02, 0.03]}, "translation": {"depth_sigma": 0.4}}
    )
    back = nl.levels_to_mapping(levels)
    assert back["attitude"]["accel_sigma"] == [0.01, 0.02, 0.03]
    assert back["translation"]["depth_sigma"] == 0.4
    assert back["attitude"]["gyro_bias_walk"] == nl.NOISE_PROPERTIES.attitude.gyro_bias_walk.default
    with pytest.raises(ValueError, match="not a noise level of the attitude block"):
        nl.levels_from_mapping({"attitude": {"depth_sigma": 1.0}})
    with pytest.raises(ValueError, match="needs one value or 3"):
        nl.levels_from_mapping({"attitude": {"accel_sigma": [1.0, 2.0]}})


def test_prepare_priors_do_not_depend_on_the_levels():
    """The priors come from the record's rests, computed once: other noise levels change
    ``Q`` and ``R`` and nothing else, and :meth:`Prepared.with_levels` gives what
    :func:`jaxins.reconstruct.prepare` builds from the same levels given."""
    record = read_record(LAUNCH)
    base = rc.prepare(record)
    given = {"gyro_noise_density": 3e-4, "accel_sigma": [0.05, 0.06, 0.07]}
    other = rc.prepare(record, rc.ReconstructSettings(attitude=given))
    pa, pt = base.with_levels(other.levels)
    for a, b in ((pa, other.attitude), (pt, other.translation)):
        for x, y in zip(
            np.asarray(jnp.concatenate([v.ravel() for v in _leaves(a)])),
            np.asarray(jnp.concatenate([v.ravel() for v in _leaves(b)])),
            strict=True,
        ):
            assert x == pytest.approx(y, rel=1e-14, abs=1e-300)
    np.testing.assert_allclose(
        np.diag(other.attitude.measurements[0].R), [0.05**2, 0.06**2, 0.07**2]
    )


def _leaves(params):
    import jax

    return [jnp.asarray(v, dtype=float) for v in jax.tree.leaves(params)]
