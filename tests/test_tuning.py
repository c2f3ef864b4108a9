"""Q tuning by maximum innovation likelihood: recovery of known noise levels on simulated
records (within a factor 1.5, truth inside about 2 standard errors), NIS consistency after
tuning, priors on unobservable directions, several starts, gradients and Hessians against
finite differences, the parameter layout and the shared params file.

Records (all simulated with :mod:`jaxins.simulate`, quantisation off):

* **bench**: 30 s static at 50 Hz, body x up, tilted 2°; gyro angle random walk 3 °/√h
  (a noisy MEMS gyro, so that its white noise is visible in the tilt the accelerometer sees)
  and accelerometer 0.0002 g/√Hz; attitude block tuned from the declared defaults (gyro
  6 times too small, accelerometer 4 times too large); and once more from the levels
  measured at rest with the gyro-bias walk free per axis.
* **launch**: 30 s at 50 Hz, release at 8 s (defaults of :class:`LaunchConfig` otherwise),
  accelerometer 0.0004 g/√Hz, depth gauge 0.5 m at 10 Hz; both blocks tuned from the
  defaults (accelerometer density 1.5 times, gauge 3.2 times too large), from two starts
  (the reference and a third of it).
"""

from __future__ import annotations

import json
import math

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

from jaxins import attitude as att
from jaxins import noise_levels as nl
from jaxins import simulate as sim
from jaxins import translation as tr
from tuning import (
    FitOptions,
    TuneSettings,
    attitude_parameters,
    chi2_interval,
    finite_difference_gradient,
    fit_block,
    nis_summary,
    params_document,
    read_params_file,
    smoothed_attitude,
    translation_block,
    translation_parameters,
    tune,
    tune_setup,
    write_params_file,
)
from tuning.optimize import (
    FORWARD_MODE_MAX,
    VALUE_AND_GRAD,
    Evaluator,
    _compiled_value_and_grad,
    _fd_hessians,
    gradient_mode,
)

FACTOR = 1.5  # tuned σ within this factor of the truth
Z_MAX = 2.5  # |ln σ̂ - ln σ| / se: "truth inside about 2 standard errors" (fixed seeds)


def _sensor(**overrides):
    return sim.SensorConfig(gyro_lsb_deg_s=0.0, accel_lsb_mg=0.0, **overrides)


@pytest.fixture(scope="module")
def bench():
    sensor = _sensor(imu_rate_hz=50.0, gyro_arw_deg_sqrt_h=3.0, accel_vrw_g_sqrt_hz=0.0002)
    config = sim.BenchConfig(duration_s=30.0, long_axis="x", tilt_deg=2.0, heading_deg=30.0)
    return sim.simulate_bench(1, config, sensor)


@pytest.fixture(scope="module")
def bench_fit(bench):
    record, _ = bench
    return tune(record, TuneSettings(block="attitude", start="defaults", nis=True))


@pytest.fixture(scope="module")
def bench_bias_fit(bench):
    record, _ = bench
    settings = TuneSettings(
        block="attitude",
        start="allan",
        per_axis={"attitude": ("gyro_bias_walk",)},
        fit=FitOptions(start_factors=(1.0, 3.0)),
    )
    return tune(record, settings)


@pytest.fixture(scope="module")
def launch():
    sensor = _sensor(imu_rate_hz=50.0, accel_vrw_g_sqrt_hz=0.0004, depth_noise_m=0.5)
    config = sim.LaunchConfig(duration_s=30.0, release_time_s=8.0)
    return sim.simulate_launch(3, config, sensor)


@pytest.fixture(scope="module")
def launch_fit(launch):
    record, _ = launch
    fit = FitOptions(start_factors=(1.0, 1.0 / 3.0))
    return tune(record, TuneSettings(block="both", start="defaults", nis=True, fit=fit))


def _check_recovered(fit, label, truth):
    value, se = fit.values[label], fit.stderr_u[label]
    assert 1 / FACTOR < value / truth < FACTOR, (label, value, truth)
    assert abs(math.log(value / truth)) < Z_MAX * se, (label, value, truth, se)
    assert fit.identified[label], label
    assert not fit.at_bound[label], label


# ------------------------------------------------------------------------------------------
# recovery of known noise levels


def test_bench_attitude_recovers_gyro_and_accel_noise(bench, bench_fit):
    _, truth = bench
    fit = bench_fit.attitude
    # the reference (builder defaults) is far off: the fit has to move
    assert fit.parameters.reference[0] < math.log(truth.gyro_arw) - 1.5
    assert fit.parameters.reference[2] > math.log(truth.accel_sigma) + 1.2
    _check_recovered(fit, "gyro_noise_density", truth.gyro_arw)
    _check_recovered(fit, "accel_sigma", truth.accel_sigma)
    # the standard errors are those of an identified level: a few percent
    assert fit.stderr_u["accel_sigma"] < 0.02
    assert fit.stderr_u["gyro_noise_density"] < 0.15
    assert fit.loglik_after > fit.loglik_before + 100
    assert fit.hessian_pd
    # the optimiser ended at a stationary point of the log posterior
    assert fit.grad_norm < 0.1


def test_unobservable_directions_stay_at_their_prior(bench, bench_fit, bench_bias_fit):
    """Body x is vertical: its gyro bias never shows in the tilt, so the likelihood is flat in
    the random walk of that bias and the posterior is the prior (value and width, one
    decade).  The tied gyro-bias walk (zero in the truth) is not identified either and stays
    inside the bounds."""
    fit = bench_bias_fit.attitude
    assert fit.agree
    label = "gyro_bias_walk[x]"
    assert fit.stderr_u[label] == pytest.approx(nl.DECADE, rel=0.05)
    assert not fit.identified[label]
    i = fit.labels.index(label)
    assert abs(fit.u[i] - fit.parameters.reference[i]) < 0.2 * nl.DECADE
    fit = bench_fit.attitude
    assert not fit.identified["gyro_bias_walk"]
    assert not fit.at_bound["gyro_bias_walk"]
    ref = fit.parameters.reference[1]
    assert abs(fit.u[1] - ref) < 3 * math.log(10.0)


def test_launch_translation_recovers_accel_and_depth_noise(launch, launch_fit):
    _, truth = launch
    fit = launch_fit.translation
    assert fit.info["zupt_updates"] > 500 and fit.info["depth_updates"] > 200
    _check_recovered(fit, "accel_noise_density", truth.accel_vrw)
    _check_recovered(fit, "depth_sigma", truth.depth_sigma)
    # the attitude block on the launch: its accelerometer noise, from outside the launch
    _check_recovered(launch_fit.attitude, "accel_sigma", truth.accel_sigma)
    assert launch_fit.attitude.info["gravity_updates"] < 0.9 * len(truth.t)


def test_nis_is_chi_square_consistent_after_tuning(bench_fit, launch_fit):
    summaries = bench_fit.nis["attitude"] + launch_fit.nis["attitude"]
    summaries += launch_fit.nis["translation"]
    assert {s.measurement for s in summaries} == {"gravity", "depth", "zupt"}
    for s in summaries:
        lo, hi = scipy.stats.chi2.ppf([0.005, 0.995], s.dof) / s.dof
        assert s.lower == pytest.approx(lo, rel=1e-3) and s.upper == pytest.approx(hi, rel=1e-3)
        assert s.consistent, s


def test_nis_flags_the_hand_set_defaults(launch, launch_fit):
    """The check can fail: with the builders' default accelerometer σ (about twice the truth
    here) the gravity NIS is far below its χ² interval."""
    record, truth = launch
    problem = tune_setup(record, TuneSettings(block="attitude", start="defaults")).attitude
    pa = problem.parameters
    _, _, forward = smoothed_attitude(problem, pa.reference)
    (gravity,) = nis_summary(problem, pa.reference, filtered=forward)
    assert pa.fixed_values()["accel_sigma"][0] > 1.8 * truth.accel_sigma
    assert gravity.mean < gravity.lower and not gravity.consistent


def test_starts_agree_and_disagreement_is_reported(bench_fit, launch_fit, launch, compilations):
    for fit in (bench_fit.attitude, launch_fit.attitude, launch_fit.translation):
        assert len(fit.starts) >= 2 and fit.agree
        assert all(s.successful for s in fit.starts)
        spread = np.ptp([s.log_posterior for s in fit.starts])
        assert spread < 0.05
    # two steps from starts a factor 3 apart do not reach one optimum
    record, _ = launch
    problem = tune_setup(record, TuneSettings(block="attitude", start="defaults")).attitude
    short = fit_block(problem, FitOptions(max_steps=2, cycle_steps=2))
    assert not short.agree
    assert not all(s.successful for s in short.starts)
    # the same fit again: its BFGS cycles run the program compiled for the first (one a
    # shape and options, not one a fit) and reach the same points
    with compilations() as compiled:
        again = fit_block(problem, FitOptions(max_steps=2, cycle_steps=2))
    assert compiled == []
    np.testing.assert_array_equal(again.u, short.u)


# ------------------------------------------------------------------------------------------
# derivatives


@pytest.fixture(scope="module")
def problems(launch, launch_fit):
    record, _ = launch
    setup = tune_setup(record, TuneSettings(start="defaults"))
    pt_problem, _ = translation_block(setup, setup.attitude.parameters.reference)
    return setup.attitude, pt_problem


def test_gradient_matches_finite_differences(problems):
    """The gradient the optimiser gets (forward-mode autodiff through the filter's scan, the
    directions as vector lanes) against central differences of the log posterior, at the
    reference and off it."""
    for problem in problems:
        ev = Evaluator(problem)
        try:
            ref = problem.parameters.reference
            for u in (ref, ref + np.linspace(-0.4, 0.3, ref.size)):
                _, grad = ev(u)
                fd = finite_difference_gradient(problem, u, step=1e-5)
                np.testing.assert_allclose(grad, fd, rtol=2e-5, atol=1e-3 + 1e-6 * np.abs(fd).max())
        finally:
            ev.close()


def test_forward_and_reverse_gradients_agree(launch):
    """Blocks of up to FORWARD_MODE_MAX unknowns take the gradient in forward mode, larger
    ones (here every attitude level per axis: 9) in reverse mode: the same derivative."""
    record, _ = launch
    per_axis = ("gyro_noise_density", "gyro_bias_walk", "accel_sigma")
    settings = TuneSettings(start="defaults", per_axis={"attitude": per_axis})
    problem = tune_setup(record, settings).attitude
    k = problem.parameters.size
    assert k > FORWARD_MODE_MAX and gradient_mode(k) == "reverse"
    assert gradient_mode(FORWARD_MODE_MAX) == "forward"
    u = jnp.asarray(problem.parameters.reference + np.linspace(-0.3, 0.2, k))
    forward = _compiled_value_and_grad(problem, "forward")(u, problem.data)
    reverse = _compiled_value_and_grad(problem, "reverse")(u, problem.data)
    assert float(forward[0]) == pytest.approx(float(reverse[0]), rel=1e-13)
    scale = float(np.abs(reverse[1]).max())
    np.testing.assert_allclose(forward[1], reverse[1], rtol=1e-9, atol=1e-11 * scale)
    # zero directions padding the lanes (a process compiled for the walker axis) change nothing
    padded = VALUE_AND_GRAD["forward"](u, problem.data, spec=problem.spec, directions=12)
    assert float(padded[0]) == pytest.approx(float(forward[0]), rel=1e-14)
    np.testing.assert_allclose(padded[1], forward[1], rtol=1e-12, atol=1e-14 * scale)


def test_laplace_hessian_matches_second_differences(problems):
    """The Hessian behind the standard errors (central differences of the autodiff gradient)
    against second differences of the log posterior's values alone."""
    from tuning.optimize import _LOG_POSTERIOR

    problem = problems[0]
    ev = Evaluator(problem)
    try:
        u = problem.parameters.reference
        k = u.size
        H = -_fd_hessians(ev, u[None], np.eye(k)[None], 1e-3, central=True)[0]

        def f(x):
            return float(_LOG_POSTERIOR(jnp.asarray(x), problem.data, problem.spec))

        h = 2e-3
        f0 = f(u)
        for i in range(k):
            for j in range(i, k):
                ei, ej = h * np.eye(k)[i], h * np.eye(k)[j]
                if i == j:
                    second = (f(u + ei) - 2 * f0 + f(u - ei)) / h**2
                else:
                    second = f(u + ei + ej) - f(u + ei - ej) - f(u - ei + ej) + f(u - ei - ej)
                    second /= 4 * h**2
                assert H[i, j] == pytest.approx(second, rel=2e-3, abs=0.05), (i, j)
    finally:
        ev.close()


# ------------------------------------------------------------------------------------------
# the parameter layout


def test_tied_parameters_reproduce_the_builders():
    """The tuning layout writes the declared levels where the builders put the same scalars:
    ``Q = diag(σ²)``, ``R = σ² I``."""
    q0 = att.level_quaternion(jnp.array([0.1, -0.2, 9.8]))
    kw = dict(gyro_noise_density=2e-4, gyro_bias_walk=3e-6, accel_sigma=0.05, accel_bias_walk=2e-6)
    target = att.attitude_params(q0=q0, accel_bias=True, **kw)
    base = att.attitude_params(q0=q0, accel_bias=True)
    pa = attitude_parameters(values=kw, free=("gyro_noise_density", "accel_sigma"))
    applied = nl.apply_attitude_levels(base, pa.levels(pa.reference))
    np.testing.assert_allclose(applied.Q, target.Q, rtol=1e-12)
    np.testing.assert_allclose(applied.measurements[0].R, target.measurements[0].R, rtol=1e-12)
    assert {k: pa.file_values(pa.reference)[k] for k in kw} == pytest.approx(kw)
    kwt = dict(
        position_noise=2e-3,
        accel_noise_density=4e-3,
        accel_bias_walk=5e-5,
        depth_sigma=0.7,
        zupt_sigma=1e-3,
    )
    target = tr.translation_params(zupt=True, **kwt)
    pt = translation_parameters(values=kwt)
    applied = nl.apply_translation_levels(tr.translation_params(zupt=True), pt.levels(pt.reference))
    np.testing.assert_allclose(applied.Q, target.Q, rtol=1e-12)
    for a, b in zip(applied.measurements, target.measurements, strict=True):
        np.testing.assert_allclose(a.R, b.R, rtol=1e-12)


def test_per_axis_layout_labels_prior_and_file_values():
    pa = attitude_parameters(
        per_axis=("accel_sigma",),
        values={"accel_sigma": (0.01, 0.02, 0.04)},
        prior_sd={"accel_sigma": 0.5},
    )
    assert pa.labels == (
        "gyro_noise_density",
        "gyro_bias_walk",
        "accel_sigma[x]",
        "accel_sigma[y]",
        "accel_sigma[z]",
    )
    u = pa.reference
    np.testing.assert_allclose(np.exp(u[2:]), [0.01, 0.02, 0.04])
    assert float(pa.log_prior(u)) == 0.0
    shifted = u.copy()
    shifted[3] += 1.0
    assert float(pa.log_prior(shifted)) == pytest.approx(-0.5 / 0.25)
    base = att.attitude_params(q0=jnp.array([1.0, 0, 0, 0]), accel_bias=True)
    R = nl.apply_attitude_levels(base, pa.levels(u)).measurements[0].R
    np.testing.assert_allclose(np.diag(R), [1e-4, 4e-4, 16e-4])
    # the params file holds the per-axis values themselves
    assert pa.file_values(u)["accel_sigma"] == pytest.approx([0.01, 0.02, 0.04])
    # the layout (what is compiled) does not depend on the values
    other = attitude_parameters(per_axis=("accel_sigma",), prior_sd={"accel_sigma": 2.0})
    assert other.layout() == pa.layout() and other != pa


def test_parameter_errors_are_one_sentence():
    with pytest.raises(ValueError, match="not a tuning parameter"):
        attitude_parameters(free=("depth_sigma",))
    with pytest.raises(ValueError, match="accelerometer-bias states"):
        attitude_parameters(accel_bias=False, free=("accel_bias_walk",))
    with pytest.raises(ValueError, match="needs depth samples"):
        translation_parameters(depth=False, free=("depth_sigma",))
    with pytest.raises(ValueError, match="positive"):
        translation_parameters(values={"depth_sigma": -1.0})
    with pytest.raises(ValueError, match="tied"):
        attitude_parameters(values={"accel_sigma": (0.01, 0.02, 0.03)})
    with pytest.raises(ValueError, match="single axis"):
        translation_parameters(per_axis=("depth_sigma",))


def test_references_are_the_levels_measured_at_rest(bench):
    """``start="allan"``: the white noises the reconstruction measures at the rests (here
    the whole static record), with the narrower prior; ``start="defaults"``: the declared
    defaults."""
    record, truth = bench
    setup = tune_setup(record, TuneSettings(block="attitude"))
    prep = setup.prepared
    assert np.asarray(prep.inputs.rest).mean() > 0.95
    levels = prep.levels
    assert levels.attitude.accel_sigma[0] == pytest.approx(truth.accel_sigma, rel=0.05)
    assert levels.attitude.gyro_noise_density[0] == pytest.approx(truth.gyro_arw, rel=0.05)
    assert levels.translation.accel_noise_density[0] == pytest.approx(truth.accel_vrw, rel=0.05)
    assert prep.level_sources["attitude.accel_sigma"] == "record"
    p = {q.name: q for q in setup.attitude.parameters.parameters}
    assert p["accel_sigma"].prior_sd == 0.25 and p["gyro_bias_walk"].prior_sd == nl.DECADE
    defaults = tune_setup(record, TuneSettings(block="attitude", start="defaults")).prepared
    declared = nl.NOISE_PROPERTIES.attitude.accel_sigma.default
    assert defaults.levels.attitude.accel_sigma[0] == declared
    assert defaults.level_sources["attitude.accel_sigma"] == "given"


def test_chi2_interval_matches_scipy():
    for dof in (150, 1000, 30000):
        for p in (0.95, 0.99):
            lo, hi = chi2_interval(dof, p)
            ref = scipy.stats.chi2.ppf([0.5 - p / 2, 0.5 + p / 2], dof) / dof
            assert lo == pytest.approx(ref[0], rel=1e-3) and hi == pytest.approx(ref[1], rel=1e-3)


# ------------------------------------------------------------------------------------------
# the params file


def test_params_file_round_trip(tmp_path, launch_fit):
    path = tmp_path / "tuned.json"
    doc = write_params_file(path, launch_fit, source="launch.csv")
    assert json.loads(path.read_text()) == doc
    back = read_params_file(path)
    assert back.attitude == pytest.approx(launch_fit.attitude.file_values())
    assert back.translation == pytest.approx(launch_fit.translation.file_values())
    t = launch_fit.translation
    assert back.translation["depth_sigma"] == pytest.approx(t.values["depth_sigma"])
    assert back.stderr["translation"]["depth_sigma"] == pytest.approx(t.stderr["depth_sigma"])
    assert back.meta["stderr_log"]["translation"]["depth_sigma"] == pytest.approx(
        t.stderr_u["depth_sigma"]
    )
    assert back.meta["starts_agree"] == {"attitude": True, "translation": True}
    # every entry is a keyword the builders accept
    att.attitude_params(q0=jnp.array([1.0, 0, 0, 0]), accel_bias=True, **back.attitude)
    tr.translation_params(zupt=True, **back.translation)
    assert params_document(launch_fit)["format"] == "jaxins-params/2"


@pytest.mark.parametrize(
    ("content", "message"),
    [
        ("not json", "not valid JSON"),
        ('{"format": "other"}', "not a jaxins-params/2 file"),
        ('{"format": "jaxins-params/2", "attitude": {"q0": 1}}', "unknown parameter"),
        ('{"format": "jaxins-params/1", "translation": {"depth_sigma": -1}}', "positive"),
        ('{"format": "jaxins-params/2", "attitude": {"accel_sigma": "x"}}', "a number"),
        ('{"format": "jaxins-params/2", "attitude": {"accel_sigma": [1, 2]}}', "one value or 3"),
        ('{"format": "jaxins-params/2", "extra": {}}', "unknown entries"),
    ],
)
def test_params_file_rejects_bad_files(tmp_path, content, message):
    path = tmp_path / "bad.json"
    path.write_text(content)
    with pytest.raises(ValueError, match=message):
        read_params_file(path)


def test_params_file_of_the_first_format_still_reads(tmp_path):
    """``jaxins-params/1`` files (one number per level, per-axis values in
    ``meta.per_axis``) read with their per-axis values restored."""
    path = tmp_path / "old.json"
    doc = {
        "format": "jaxins-params/1",
        "attitude": {"accel_sigma": 0.0216, "gyro_noise_density": 1e-4},
        "translation": {"depth_sigma": 0.5},
        "meta": {"per_axis": {"attitude": {"accel_sigma": [0.01, 0.02, 0.03]}}},
    }
    path.write_text(json.dumps(doc))
    back = read_params_file(path)
    assert back.attitude == {"accel_sigma": [0.01, 0.02, 0.03], "gyro_noise_density": 1e-4}
    assert back.translation == {"depth_sigma": 0.5}
