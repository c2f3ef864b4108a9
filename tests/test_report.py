"""The posterior report: predictive at the optimum equals the reconstruction, interval
ordering and tolerance probabilities, the mixture's quantiles, the CLI and its bad input, and
the posterior's concentration as the record grows."""

from __future__ import annotations

import dataclasses
import json
import math
from types import SimpleNamespace

import jax.numpy as jnp
import numpy as np
import pytest
import scipy.optimize
import scipy.stats
from _scripts import run_cli

from jaxins import reconstruct as rc
from jaxins import simulate as sim
from jaxins.cli import main
from jaxins.records import write_record
from tuning import (
    TuneSettings,
    likelihood,
    posterior,
    report,
    report_html,
    translation_block,
    tune,
    tune_setup,
)
from tuning.params_file import read_params_file, write_params_file

SMALL = dict(walkers=8, steps=40, min_autocorr_times=5.0, predictive=6, draws_per_sample=50)


@pytest.fixture(scope="module")
def launch():
    sensor = sim.SensorConfig(imu_rate_hz=50.0, depth_noise_m=0.5)
    return sim.simulate_launch(5, sim.LaunchConfig(duration_s=30.0, release_time_s=8.0), sensor)


@pytest.fixture(scope="module")
def launch_csv(launch, tmp_path_factory):
    record, _ = launch
    path = tmp_path_factory.mktemp("record") / "launch.csv"
    write_record(path, record, significant_digits=12)
    return path


@pytest.fixture(scope="module")
def params_file(launch, tmp_path_factory):
    record, _ = launch
    path = tmp_path_factory.mktemp("report") / "params.json"
    result = tune(record, TuneSettings(block="both"))
    write_params_file(path, result)
    return path, result


@pytest.fixture(scope="module")
def small_report(launch, params_file):
    record, _ = launch
    path, _ = params_file
    return report.posterior_report(
        record, report.ReportSettings(**SMALL), params=read_params_file(path)
    )


def _predict_at(blocks, prep, u_a, u_t):
    """The report's predictive (one sample) at ``u_a``, ``u_t`` on the launch problem
    ``prep``."""
    fixed = tuple(
        {k: jnp.asarray(v) for k, v in blocks[b].parameters.fixed_values().items()}
        for b in ("attitude", "translation")
    )
    static = {
        "layouts": tuple(blocks[b].parameters.layout() for b in ("attitude", "translation")),
        "smoothed": True,
        "subtract": True,
        "long_axis": "z",
    }
    return report._predict_one(
        jnp.asarray(u_a),
        jnp.asarray(u_t),
        fixed,
        (prep.attitude, prep.translation),
        prep.inputs,
        prep.summary_args(),
        **static,
    )


def test_predictive_at_the_optimum_equals_the_reconstruction(small_report, launch):
    r = small_report
    recon = r.reconstruction
    blocks = r.blocks
    # on the reconstruction's own launch problem, and on the one the likelihoods sampled
    tuned = tune_setup(launch[0], r.settings.tune).prepared
    for prep in (recon.prepared, tuned):
        out = _predict_at(blocks, prep, blocks["attitude"].center, blocks["translation"].center)
        means, sigmas = np.asarray(out[0]), np.asarray(out[1])
        for j, key in enumerate(report.QUANTITIES):
            assert means[j] == pytest.approx(recon.values[key], abs=1e-9)
            assert sigmas[j] == pytest.approx(recon.sigma[key], rel=1e-9)


def test_the_reconstruction_at_the_optimum_is_jaxins_reconstruct(small_report, launch):
    """The report reconstructs the optimum through the predictive's compiled program: every
    value, σ and note is what :func:`jaxins.reconstruct.reconstruct` gives at those levels."""
    r = small_report
    s = r.settings.reconstruct
    at_optimum = dataclasses.replace(
        s, **{b: {**getattr(s, b), **levels} for b, levels in r.optimum.items()}
    )
    direct = rc.reconstruct(launch[0], at_optimum)
    recon = r.reconstruction
    assert recon.values.keys() == direct.values.keys()
    for key, value in direct.values.items():
        if value is None:
            assert recon.values[key] is None, key
            continue
        assert recon.values[key] == pytest.approx(value, rel=1e-10, abs=1e-10), key
        if direct.sigma.get(key) is not None:
            assert recon.sigma[key] == pytest.approx(direct.sigma[key], rel=1e-8), key
    assert recon.notes == direct.notes and recon.verdict == direct.verdict
    np.testing.assert_allclose(recon.core.translation_x, direct.core.translation_x, atol=1e-9)


def test_intervals_are_ordered_and_near_the_reconstruction(small_report, launch):
    r = small_report
    _, truth = launch
    for key in report.QUANTITIES:
        i = r.intervals[key]
        assert i.lo95 <= i.lo68 <= i.median <= i.hi68 <= i.hi95
        sigma = r.reconstruction.sigma[key]
        # the mixture is at least as wide as the filter's own σ (Q uncertainty adds to it)
        assert i.hi68 - i.lo68 > 1.8 * sigma
        assert abs(i.median - r.reconstruction.values[key]) < 2 * sigma
    incl = r.intervals["final_inclination_deg"]
    assert abs(incl.median - truth.final_inclination_deg) < 0.3
    assert 0.0 <= r.p_inclination_over_tolerance <= 1.0
    # the simulated pile ends about 1.5 degrees off vertical, ~50 sigma inside 3 degrees
    assert r.p_inclination_over_tolerance < 1e-6
    doc = r.to_json()
    for key in report.QUANTITIES:
        assert set(doc[key]) == {"median", "lo68", "hi68", "lo95", "hi95"}
    assert doc["diagnostics"]["attitude"]["walkers"] == 8
    # 40 steps cannot reach the default 50 autocorrelation times, but 5 was asked for
    assert r.trustworthy == all(b.posterior.trustworthy for b in r.blocks.values())


def test_tolerance_probability_follows_the_mixture(small_report):
    p = small_report.predictive
    median = small_report.intervals["final_inclination_deg"].median
    mu, sd = p.means[:, 0], p.sigmas[:, 0]
    for tol, expected in ((median, 0.5), (median - 5 * sd.max() - 1, 1.0)):
        prob = float(np.mean(1 - scipy.stats.norm.cdf((tol - mu) / sd)))
        assert prob == pytest.approx(expected, abs=0.1)


def test_tuning_starts_apart_warn_only_where_the_chain_missed_their_optimum(params_file):
    """The chains start at the best optimum: a start that stopped elsewhere is a warning
    (NOT TRUSTWORTHY) only where its optimum lies outside the sampled posterior with a log
    posterior near the best; inside it (a flat direction) or far below it, a note."""
    _, result = params_file
    fits = {"attitude": result.attitude, "translation": result.translation}
    assert all(f.agree for f in fits.values())
    fit = fits["translation"]
    sd = np.sqrt(np.diag(fit.covariance))
    samples = fit.u + np.random.default_rng(0).standard_normal((4000, fit.u.size)) * sd
    blocks = {"translation": SimpleNamespace(posterior=SimpleNamespace(samples=samples))}
    assert report.starts_check(fits, blocks) == ([], [])
    best = fit.starts[0]._replace(u=fit.u, log_posterior=fit.log_posterior)
    e0 = np.eye(fit.u.size)[0]

    def apart(shift_sd: float, drop: float):
        moved = best._replace(
            u=fit.u + shift_sd * sd[0] * e0, log_posterior=best.log_posterior - drop
        )
        return {**fits, "translation": fit._replace(agree=False, starts=(best, moved, best))}

    warnings, notes = report.starts_check(apart(1.5, 0.6), blocks)  # a flat shoulder
    assert warnings == [] and len(notes) == 1 and "flat direction" in notes[0]
    # within the fit's own agreement tolerance the starts count as one point: nothing to say
    assert report.starts_check(apart(1.5, 0.6), blocks, agree_tol=2.0) == ([], [])
    (warning,), notes = report.starts_check(apart(8.0, 1.0), blocks)  # a second mode
    assert warning.startswith("translation block: a tuning start reached another optimum")
    assert f"{best.log_posterior - 1.0:.1f}" in warning and "8.0 standard deviations" in warning
    warnings, (note,) = report.starts_check(apart(8.0, 20.0), blocks)  # a minor one
    assert warnings == [] and "minor optimum" in note
    # held levels: only the sampled coordinates count
    keep = list(range(1, fit.u.size))
    held = {"translation": SimpleNamespace(posterior=SimpleNamespace(samples=samples[:, keep]))}
    assert report.starts_check(apart(8.0, 1.0), held, {"translation": keep})[0] == []


def test_mixture_quantiles_by_bisection_match_root_finding():
    rng = np.random.default_rng(1)
    means = rng.normal(0.0, 1.0, (7, 3))
    sigmas = rng.uniform(0.2, 1.5, (7, 3))
    probs = np.array(report.BAND_PROBABILITIES)
    q = np.asarray(posterior.mixture_quantiles(jnp.asarray(means), jnp.asarray(sigmas), probs))
    for col in range(3):
        for row, p in enumerate(probs):

            def cdf(x, col=col, p=p):
                return np.mean(scipy.stats.norm.cdf((x - means[:, col]) / sigmas[:, col])) - p

            assert q[row, col] == pytest.approx(scipy.optimize.brentq(cdf, -20, 20), abs=1e-9)


def test_mixture_quantiles_where_the_mixture_has_a_gap():
    # two tight clusters 5 apart: a quantile just above 1/2 lies in the gap, where the
    # density is ~0 and Newton's steps are refused; the bisection fallback still finds it
    rng = np.random.default_rng(2)
    means = np.concatenate([rng.normal(0.0, 0.01, (6, 2)), rng.normal(5.0, 0.01, (6, 2))])
    sigmas = np.full_like(means, 0.05)
    probs = np.array([0.025, 0.3, 0.5 + 1e-9, 0.975])
    q = np.asarray(posterior.mixture_quantiles(jnp.asarray(means), jnp.asarray(sigmas), probs))
    for col in range(2):
        for row, p in enumerate(probs):

            def cdf(x, col=col, p=p):
                return np.mean(scipy.stats.norm.cdf((x - means[:, col]) / sigmas[:, col])) - p

            root = scipy.optimize.brentq(cdf, -2.0, 7.0, xtol=1e-14)
            assert q[row, col] == pytest.approx(root, abs=1e-9)


def test_cli_report_compiles_for_walkers_and_times_walker_by_walker_apart(
    launch_csv, params_file, tmp_path
):
    """In a fresh process the command compiles for the walker axis and times the
    walker-by-walker calls in a worker with the default options; the two processes'
    log-probabilities agree."""
    path, _ = params_file
    argv = ["report", str(launch_csv), "--params", str(path), "--walkers", "8"]
    done = run_cli(
        *argv,
        *("--steps", "30", "--min-tau", "5", "--predictive", "4", "--json"),
        *("--no-progress", "--out", str(tmp_path / "out")),
    )
    assert done.returncode == 0, done.stderr
    doc = json.loads(done.stdout)
    for name in ("attitude", "translation"):
        block = doc["diagnostics"][name]
        assert block["walker_by_walker_process"] == "own", name
        assert block["vectorized_max_abs_difference"] < 1e-6, name
    assert done.stderr.count("in a process with XLA's default options") == 2


def test_cli_report_json_html_and_progress(launch_csv, params_file, tmp_path, capsys):
    csv = launch_csv
    path, result = params_file
    out = tmp_path / "out"
    code = main(
        [
            "report",
            str(csv),
            "--params",
            str(path),
            "--walkers",
            "8",
            "--steps",
            "30",
            "--min-tau",
            "5",
            "--predictive",
            "4",
            "--json",
            "--out",
            str(out),
        ]
    )
    captured = capsys.readouterr()
    assert code == 0, captured.err
    doc = json.loads(captured.out)
    for key in ("final_inclination_deg", "final_depth_m", "penetration_m"):
        assert set(doc[key]) == {"median", "lo68", "hi68", "lo95", "hi95"}
    assert 0 <= doc["p_inclination_over_tolerance"] <= 1
    # one line as each stage starts and ends (stderr is not a terminal here: no live line)
    for stage in ("tuning", "attitude chain", "translation chain", "chains", "predictive"):
        assert f"jaxins report: {stage} done in " in captured.err, stage
    assert "jaxins report: writing done in " in captured.err
    assert "jaxins report: sampling both blocks' noise levels at once" in captured.err
    assert "\r" not in captured.err
    assert "walker by walker" in captured.err
    html = (out / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(report_html.FIGURES)
    assert "Convergence diagnostics" in html and "Settings" in html
    assert json.loads((out / "report.json").read_text())["source"] == str(path)
    # the walkers started at the tuned optimum
    assert doc["optimum"]["attitude"]["accel_sigma"] == pytest.approx(
        result.attitude.file_values()["accel_sigma"], rel=1e-9
    )


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--walkers", "1"], "free levels: give at least"),
        (["--steps", "0"], "--steps must be at least 1"),
        (["--min-tau", "nan"], "--min-tau must be a positive number"),
        (["--tolerance", "-1"], "--tolerance must be a positive angle"),
    ],
)
def test_cli_bad_input_is_one_sentence(launch_csv, params_file, tmp_path, capsys, extra, message):
    csv = launch_csv
    path, _ = params_file
    code = main(["report", str(csv), "--params", str(path), "--out", str(tmp_path), *extra])
    err = capsys.readouterr().err
    assert code == 2
    assert message in err and "Traceback" not in err


def test_cli_bad_params_file(launch_csv, tmp_path, capsys):
    csv = launch_csv
    bad = tmp_path / "bad.json"
    bad.write_text('{"format": "something else"}')
    assert main(["report", str(csv), "--params", str(bad)]) == 2
    assert "is not a jaxins-params/2 file" in capsys.readouterr().err
    assert main(["report", str(tmp_path / "missing.csv")]) == 2


def test_posterior_concentrates_on_the_truth_as_the_record_grows():
    """The attitude block's accelerometer σ and the translation block's gauge σ: the
    posterior standard deviation of their logs shrinks about as 1/√(samples at rest), and
    the truth stays within 3 of them."""
    sensor = sim.SensorConfig(imu_rate_hz=25.0, depth_noise_m=0.8)
    widths, errors = [], []
    for duration in (20.0, 80.0):
        record, truth = sim.simulate_launch(
            11, sim.LaunchConfig(duration_s=duration, release_time_s=5.0), sensor
        )
        setup = tune_setup(
            record, TuneSettings(block="attitude", free={"attitude": ("accel_sigma",)})
        )
        problem = setup.attitude
        result = posterior.sample_posterior(
            lambda u, data, spec=problem.spec: likelihood._log_posterior(u, data, spec),
            problem.parameters.reference,
            np.array([0.05]),
            args=(problem.data,),
            walkers=8,
            steps=300,
            min_autocorr_times=40,
            seed=2,
        )
        samples = result.samples[:, 0]
        widths.append(samples.std())
        errors.append(abs(samples.mean() - math.log(truth.accel_sigma)) / samples.std())
        rest = int(np.asarray(setup.prepared.inputs.rest).sum())
        widths[-1] *= math.sqrt(rest)
    # σ·√n roughly constant (within 40 %), i.e. the width fell as 1/√n
    assert widths[1] == pytest.approx(widths[0], rel=0.4)
    assert max(errors) < 3.0


def test_cli_warns_when_the_chain_is_too_short(launch_csv, params_file, tmp_path, capsys):
    csv = launch_csv
    path, _ = params_file
    out = tmp_path / "out"
    argv = ["report", str(csv), "--params", str(path), "--walkers", "8", "--steps", "20"]
    code = main([*argv, "--predictive", "2", "--out", str(out), "--no-progress"])
    captured = capsys.readouterr()
    assert code == 0
    assert "warning: attitude block: the chain is" in captured.err
    assert "fewer than 50" in captured.err
    assert "class='warn'>Warning: attitude block" in (out / "report.html").read_text()
    assert "P(inclination > 3 deg)" in captured.out


def test_params_file_reproduces_the_tuned_problem(small_report, params_file):
    """From a params file the report rebuilds the same parameters, priors and optimum as the
    tuning run that wrote it."""
    _, result = params_file
    for name, fit in (("attitude", result.attitude), ("translation", result.translation)):
        block = small_report.blocks[name]
        held = small_report.held.get(name, {})
        # the levels the answers do not depend on are held at the optimum, the rest sampled
        keep = [j for j, label in enumerate(fit.labels) if label not in held]
        assert block.labels == tuple(fit.labels[j] for j in keep)
        np.testing.assert_allclose(block.center, fit.u[keep], rtol=1e-12)
        np.testing.assert_allclose(block.parameters.prior_sd, fit.parameters.prior_sd[keep])
        np.testing.assert_allclose(
            block.parameters.reference, fit.parameters.reference[keep], rtol=1e-12
        )
        for label, value in held.items():
            assert value == pytest.approx(fit.values[label], rel=1e-12)


def test_the_chains_run_the_programs_compiled_beside_the_tuning(launch):
    """The chains' programs depend only on the layouts and shapes: compiled ahead on the
    reference levels, they serve the chains at other levels and with levels held (nothing
    more is compiled), and a held level's subspace evaluates the free problem there."""
    from jaxins import _aot

    record, _ = launch
    setup = tune_setup(record, TuneSettings())
    settings = report.ReportSettings(**SMALL, workers=1)
    report._compile_chains_ahead(setup, settings)
    programs = len(_aot._PROGRAMS)
    u_a = setup.attitude.parameters.reference + 0.1
    problem_t, _ = translation_block(setup, u_a)
    u_t = problem_t.parameters.reference - 0.2
    for problem, u in ((setup.attitude, u_a), (problem_t, u_t)):
        keep = list(range(1, u.size))
        evaluate = report.chain_evaluator(problem, settings, subspace=(u, keep))
        theta = u[keep] + 0.01
        full = u.copy()
        full[keep] = theta
        value = evaluate(theta[None])[0]
        assert value == pytest.approx(float(likelihood.log_posterior(problem, full)), rel=1e-12)
        assert evaluate.one(theta) == pytest.approx(value, rel=1e-12)
        evaluate.close()
    assert len(_aot._PROGRAMS) == programs


def test_insensitive_levels_are_held_and_the_answers_do_not_move(launch, params_file):
    """The screen holds a level only where the answers' values and σ move by less than 1 %
    of σ over its optimum ± 2 standard errors; sampling every level instead gives the same
    intervals to within the Monte Carlo error of the quantiles."""
    record, _ = launch
    path, _ = params_file
    params = read_params_file(path)
    settings = report.ReportSettings(**SMALL, hold_insensitive=False)
    full = report.posterior_report(record, settings, params=params)
    assert full.held == {}
    held = report.posterior_report(
        record, dataclasses.replace(settings, hold_insensitive=True), params=params
    )
    assert any(held.held.values())  # on this launch some level is insensitive
    # an independent path (the reconstruction, not the report's batched predictive): each
    # held level at its optimum ± 2 standard errors moves no answer by 1 % of its σ
    optimum = held.optimum
    base_settings = dataclasses.replace(
        held.settings.reconstruct,
        **{b: {**getattr(held.settings.reconstruct, b), **optimum[b]} for b in optimum},
    )
    base = rc.reconstruct(record, base_settings)
    for name, levels in held.held.items():
        block = full.blocks[name]
        se = dict(zip(block.labels, np.sqrt(np.diag(block.covariance)), strict=True))
        for label, value in levels.items():
            for sign in (-1.0, 1.0):
                moved = {**optimum[name], label: value * math.exp(sign * 2.0 * se[label])}
                run = rc.reconstruct(record, dataclasses.replace(base_settings, **{name: moved}))
                for key in report.QUANTITIES:
                    sigma = base.sigma[key]
                    assert abs(run.values[key] - base.values[key]) < 0.01 * sigma, (label, key)
                    assert abs(run.sigma[key] - sigma) < 0.01 * sigma, (label, key)
    for key in report.QUANTITIES:
        a, b = full.intervals[key], held.intervals[key]
        width = a.hi95 - a.lo95
        assert abs(a.median - b.median) < 0.25 * width, key
        assert abs((b.hi95 - b.lo95) / width - 1) < 0.35, key


def test_non_finite_predictive_samples_are_counted_not_hidden(launch, params_file, monkeypatch):
    """A sample whose reconstruction gives NaN is left out of that quantity's interval and
    said so; the other quantities keep all their samples."""
    record, _ = launch
    path, _ = params_file
    original = report._push

    def with_failures(prep, parameters, rows, settings, progress=None):
        out = original(prep, parameters, rows, settings, progress)
        if progress is not None:  # the predictive's push (the screen's has no progress)
            out[0][[0, 8], 2] = np.nan  # two samples' penetration
        return out

    monkeypatch.setattr(report, "_push", with_failures)
    m = 16
    settings = report.ReportSettings(**{**SMALL, "predictive": m})
    r = report.posterior_report(record, settings, params=read_params_file(path))
    assert r.predictive.left_out == [0, 0, 2]
    assert any(
        f"2 of {m} posterior samples gave a non-finite penetration_m" in w for w in r.warnings
    )
    assert not r.trustworthy
    assert r.intervals["penetration_m"] is not None
    assert r.predictive.pooled[2].shape == ((m - 2) * SMALL["draws_per_sample"],)
    assert r.predictive.pooled[0].shape == (m * SMALL["draws_per_sample"],)


def test_probabilities_the_monte_carlo_cannot_resolve_are_bounds():
    from jaxins.launch_summary import format_probability

    assert format_probability(0.0) == "< 1e-6"
    assert format_probability(1.0) == "> 1 - 1e-6"
    assert format_probability(0.0123456) == "0.0123"
    assert format_probability(0.0123456, relation=True) == "= 0.0123"
    assert format_probability(0.0, relation=True) == "< 1e-6"


def test_the_verdict_gives_all_three_answers_with_their_intervals(small_report):
    from jaxins import consistency as cons
    from tuning.report_html import _verdict

    text = _verdict(small_report).lower()
    for what in ("final inclination", "penetration of the imu", "final depth of the imu"):
        assert what in text
    i = small_report.intervals["penetration_m"]
    assert f"{i.lo95:.2f} to {i.hi95:.2f} m" in text
    assert text.startswith(("within", "outside", "marginal", "not trustworthy", "unknown"))
    assert text.startswith("not trustworthy") == (not small_report.trustworthy)
    # a record run with --accept-inconsistent: the reconstruction's problem comes first
    from dataclasses import replace

    prep = small_report.reconstruction.prepared
    failed = cons.Finding(cons.DEPTH, False, 272.0, 20.0, "the depth column has the wrong sign.")
    doubted = small_report._replace(
        reconstruction=replace(
            small_report.reconstruction, prepared=replace(prep, consistency=(failed,))
        )
    )
    assert _verdict(doubted).startswith(
        "NOT TRUSTWORTHY: the record's channels contradict each other (the depth column has "
        "the wrong sign)"
    )


def test_every_report_figure_is_fit_to_send(small_report):
    """Titles, labelled axes with units, the corner plots' names, and the event lines named
    where they are drawn (the rules of ``_figures.py``, as for every command)."""
    from _figures import problems

    from tuning.report_html import FIGURES, figures

    made = figures(small_report)
    assert set(made) == set(FIGURES)
    for name, fig in made.items():
        assert problems(fig, events=name == "bands") == [], name


def test_the_first_screen_holds_the_verdict_and_the_launch(small_report):
    from tuning.report_html import render_html

    page = render_html(small_report, record_name="launch.csv")
    verdict, launch = page.index("id='verdict'"), page.index("id='launch'")
    assert verdict < launch < page.index("<h2>Final tilt and penetration</h2>")
    assert page.count("id='launch'") == 1
    assert "<td>IMU samples read as</td><td>interval means</td>" in page  # the settings


def test_launch_events_print_the_digits_their_sigma_supports(small_report):
    """The events table gives each σ two significant figures and its value as many decimals
    (the impact's σ printed as 0.00282509 before), never more."""
    import re

    from tuning.report_html import render_html

    page = render_html(small_report, record_name="launch.csv")
    table = page[page.index("<h2>Launch events") : page.index("<h2>Posterior of the noise")]
    rows = re.findall(r"<tr><td>([^<]*)</td><td>([^<]*)</td><td>([^<]*)</td></tr>", table)
    assert len(rows) == 9  # the eight events and results, and the depth gauge's lag
    assert rows[-1][0] == "depth gauge&#x27;s lag behind the IMU (s)"  # HTML-escaped
    sigmas = 0
    for _, value, sigma in rows:
        if sigma == "–":
            continue
        sigmas += 1
        decimals = len(value.split(".")[1]) if "." in value else 0
        assert decimals == (len(sigma.split(".")[1]) if "." in sigma else 0)
        digits = sigma.replace(".", "").lstrip("0")
        assert 2 <= len(digits) <= 3, sigma  # two significant figures (a σ above 100: 3 digits)
    assert sigmas >= 3


def test_report_html_in_a_real_browser(small_report, tmp_path):
    """Headless Chromium (skipped where it is absent) loads ``report.html`` with no console
    message, and its DOM holds the verdict and every figure; a screenshot of the first
    screen (1400 x 900) is saved beside it."""
    import shutil
    import subprocess

    from tuning.report_html import FIGURES, write_html

    browser = shutil.which("chromium") or shutil.which("chromium-browser")
    if browser is None:
        pytest.skip("Chromium is not installed")
    path = write_html(small_report, str(tmp_path), record_name="launch.csv")
    flags = ["--headless", "--no-sandbox", "--disable-gpu", "--enable-logging=stderr", "--v=0"]
    url = f"file://{path}"
    dom = subprocess.run(
        [browser, *flags, "--dump-dom", url], capture_output=True, text=True, timeout=120
    )
    assert dom.returncode == 0, dom.stderr[-2000:]
    assert ":CONSOLE" not in dom.stderr, dom.stderr[-2000:]
    assert 'id="verdict"' in dom.stdout and 'id="launch"' in dom.stdout
    assert dom.stdout.count("data:image/png;base64,") == len(FIGURES)
    shot = tmp_path / "first_screen.png"
    subprocess.run(
        [browser, *flags, "--window-size=1400,900", f"--screenshot={shot}", url],
        capture_output=True,
        timeout=120,
        check=True,
    )
    assert shot.stat().st_size > 10_000


def test_live_progress_estimates_the_time_left_from_the_stopping_rule(capsys, monkeypatch):
    """The live line's fraction is the chain's length in τ against ``--min-tau`` (not the
    step budget), and the time left is elapsed × (1 − f) / f."""
    from jaxins.cli import _progress

    assert report.chain_fraction(100, 2000, 4.0, 50.0) == pytest.approx(0.5)
    assert report.chain_fraction(100, 2000, math.nan, 50.0) == 0.0  # no time left promised
    assert report.chain_fraction(300, 2000, 4.0, 50.0) == 1.0
    clock = iter([0.0, 0.0, 10.0, 20.0, 30.0, 30.0, 30.0, 30.0])
    monkeypatch.setattr(_progress.time, "perf_counter", lambda: next(clock))
    stages = _progress.Stages("jaxins report", live=True)
    stages.start("attitude chain", "sampling")
    stages.update(0.25, "100 steps")
    stages.finish()
    stages.start("translation chain", "sampling")
    stages.update(report.chain_fraction(7, 2000, math.nan, 50.0), "7 steps, τ not yet known")
    err = capsys.readouterr().err
    assert "  0 %  0 s  7 steps, τ not yet known" in err  # no estimate of the time left
    assert "jaxins report: sampling\n" in err
    assert "[######..................]  25 %  10 s, about 30 s left  100 steps" in err
    assert "attitude chain done in 20 s" in err
