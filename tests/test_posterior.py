"""emcee sampling with a vmapped log-probability, its moves and diagnostics, and the
predictive mixture."""

from __future__ import annotations

import emcee
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.stats

import jaxins  # noqa: F401
from jaxins import _aot
from tuning import posterior

MEAN = np.array([0.5, -1.0, 2.0])
SD = np.array([0.1, 0.3, 1.0])
CORRELATED = np.array([[1.0, 0.8, 0.0], [0.8, 1.0, -0.3], [0.0, -0.3, 1.0]]) * np.outer(SD, SD)


def gaussian_log_prob(theta):
    return -0.5 * jnp.sum(((theta - MEAN) / SD) ** 2)


def correlated_log_prob(theta, mean, precision):
    d = theta - mean
    return -0.5 * d @ precision @ d


def test_sampler_recovers_a_correlated_gaussian_and_stops_at_50_tau():
    calls = []
    result = posterior.sample_posterior(
        correlated_log_prob,
        MEAN + SD,
        CORRELATED,
        args=(jnp.asarray(MEAN), jnp.asarray(np.linalg.inv(CORRELATED))),
        walkers=16,
        steps=4000,
        seed=1,
        progress=lambda done, steps, tau: calls.append((done, steps)),
    )
    assert result.trustworthy, result.warnings
    steps = result.chain.shape[0]
    assert steps < 4000 and steps >= 50 * result.autocorr_time.max()
    assert result.chain.shape == (steps, 16, 3)
    assert result.chain_log_prob.shape == (steps, 16)
    # the ensemble rounds come before the chain, and the frozen t's trial of 10 steps is
    # the chain's start (progress counts on from it)
    assert result.proposal == "frozen Student-t" and result.adaptation_steps >= 10
    assert [done for done, _ in calls] == list(range(11, steps + 1))
    assert calls[-1] == (steps, 4000)
    assert result.evaluations == (steps + result.adaptation_steps) * 16
    # the frozen Student-t proposal mixes in about 1.5 steps, the stretch move needs ~35
    assert result.autocorr_time.max() < 3
    n_eff = steps * 16 / result.autocorr_time.max()
    np.testing.assert_array_less(np.abs(result.samples.mean(0) - MEAN), 5 * SD / np.sqrt(n_eff))
    correlation = CORRELATED / np.outer(SD, SD)
    np.testing.assert_allclose(np.corrcoef(result.samples, rowvar=False), correlation, atol=0.05)
    np.testing.assert_allclose(result.samples.std(0), SD, rtol=0.1)


def test_default_moves_sample_a_skewed_target():
    """Not Gaussian: a log-normal in x (shape 0.8) and a Student-t (3 dof) in y."""

    def log_prob(theta):
        x, y = theta
        lognormal = jnp.where(
            x > 0, -jnp.log(x) - 0.5 * (jnp.log(jnp.abs(x) + 1e-300) / 0.8) ** 2, -jnp.inf
        )
        return lognormal - 2.0 * jnp.log1p(y * y / 3.0)

    result = posterior.sample_posterior(
        log_prob,
        np.array([1.0, 0.0]),
        np.array([0.3, 0.3]),
        walkers=32,
        steps=20000,
        min_autocorr_times=200,
        seed=3,
    )
    assert result.trustworthy, result.warnings
    probs = [0.05, 0.25, 0.5, 0.75, 0.95]
    np.testing.assert_allclose(
        np.quantile(result.samples[:, 0], probs),
        scipy.stats.lognorm(0.8).ppf(probs),
        rtol=0.1,
    )
    np.testing.assert_allclose(
        np.quantile(result.samples[:, 1], probs), scipy.stats.t(3).ppf(probs), atol=0.15
    )


def test_gaussian_move_is_exact_for_its_own_proposal():
    """The Gaussian move alone (widened 2x, so that it is not the target itself) leaves a
    1-D standard normal invariant: 400 walkers started from it keep its variance."""
    rng = np.random.default_rng(5)
    sampler = emcee.EnsembleSampler(
        400,
        1,
        lambda x: -0.5 * np.sum(x * x, axis=1),
        vectorize=True,
        moves=posterior.EnsembleGaussianMove(widen=2.0),
    )
    sampler.run_mcmc(rng.standard_normal((400, 1)), 300)
    draws = sampler.get_chain(discard=20, flat=True)[:, 0]
    assert draws.var() == pytest.approx(1.0, rel=0.05)
    assert 0.2 < sampler.acceptance_fraction.mean() < 0.9


@pytest.mark.parametrize("mean, scale", [(0.0, 1.0), (0.7, 0.5), (-0.3, 4.0)])
def test_independence_move_is_exact_for_any_fixed_proposal(mean, scale):
    """The Student-t independence move alone leaves a 1-D standard normal invariant whatever
    its centre and scale (too narrow, too wide): 400 walkers started from it keep its mean
    and variance, and its acceptance falls as the proposal departs from the target."""
    rng = np.random.default_rng(6)
    move = posterior.IndependenceMove([1.0], [[mean]], [[[scale]]], [5.0])
    sampler = emcee.EnsembleSampler(
        400, 1, lambda x: -0.5 * np.sum(x * x, axis=1), vectorize=True, moves=move
    )
    sampler.run_mcmc(rng.standard_normal((400, 1)), 200)
    draws = sampler.get_chain(discard=20, flat=True)[:, 0]
    assert draws.mean() == pytest.approx(0.0, abs=0.03)
    assert draws.var() == pytest.approx(1.0, rel=0.05)
    acceptance = sampler.acceptance_fraction.mean()
    assert (acceptance > 0.75) if (mean, scale) == (0.0, 1.0) else (0.2 < acceptance < 0.75)


def test_independence_move_density_is_the_student_t_mixture():
    """Its log density is scipy's mixture of multivariate t's, normalisation included."""
    scale = CORRELATED * 2.0
    move = posterior.IndependenceMove([0.7, 0.3], [MEAN, MEAN + SD], [scale, 3 * scale], [7, 3])
    x = MEAN + np.random.default_rng(7).standard_normal((20, 3)) @ np.linalg.cholesky(scale).T
    reference = np.log(
        0.7 * scipy.stats.multivariate_t(MEAN, scale, df=7).pdf(x)
        + 0.3 * scipy.stats.multivariate_t(MEAN + SD, 3 * scale, df=3).pdf(x)
    )
    np.testing.assert_allclose(move.log_density(x), reference, rtol=1e-12)


def test_short_chain_is_flagged():
    result = posterior.sample_posterior(
        gaussian_log_prob, MEAN, SD, walkers=8, steps=30, seed=2, moves=emcee.moves.StretchMove()
    )
    assert not result.trustworthy
    assert any("autocorrelation times" in w for w in result.warnings)


def test_too_few_walkers_is_refused():
    with pytest.raises(ValueError, match="at least 6 walkers"):
        posterior.sample_posterior(gaussian_log_prob, MEAN, SD, walkers=4, steps=10)


def test_non_finite_log_prob_becomes_minus_inf():
    evaluate = posterior.VectorizedLogProb(lambda th: jnp.log(th[0]), workers=1)
    values = evaluate(np.array([[1.0], [-1.0]]))
    assert values[0] == 0.0 and values[1] == -np.inf


@pytest.mark.parametrize(("workers", "lanes"), [(1, 16), (2, 4), (3, 5), (2, 13)])
def test_vectorized_equals_walker_by_walker_and_is_timed(workers, lanes):
    thetas = np.random.default_rng(0).normal(size=(13, 3))  # not a multiple of the lanes
    evaluate = posterior.VectorizedLogProb(gaussian_log_prob, workers=workers, lanes=lanes)
    looped = np.array([float(gaussian_log_prob(jnp.asarray(th))) for th in thetas])
    np.testing.assert_allclose(evaluate(thetas), looped, rtol=1e-12)
    timing = posterior.walker_speedup(evaluate, thetas, repeat=1)
    # a loop over a few walkers, the median call's time scaled to the ensemble
    part = posterior.walker_speedup(evaluate, thetas, repeat=1, looped=4)
    evaluate.close()
    assert timing["speedup"] == pytest.approx(timing["walker_by_walker_s"] / timing["vectorized_s"])
    assert timing["speedup_one_thread"] == pytest.approx(
        timing["walker_by_walker_s"] / timing["vectorized_one_thread_s"]
    )
    assert timing["max_abs_difference"] < 1e-9
    assert timing["walkers"] == 13 and timing["workers"] == workers
    assert timing["walkers_looped"] == 13
    assert part["walkers_looped"] == 4 and part["max_abs_difference"] < 1e-9
    assert part["walker_by_walker_s"] > 0


def test_one_compilation_serves_every_batch_size():
    def own(theta):  # a function of this test's own: instances of one function share programs
        return gaussian_log_prob(theta)

    evaluate = posterior.VectorizedLogProb(own, workers=2, lanes=8)
    rng = np.random.default_rng(1)
    for n in (1, 5, 8, 13, 32):
        thetas = rng.normal(size=(n, 3))
        looped = np.array([float(gaussian_log_prob(jnp.asarray(th))) for th in thetas])
        np.testing.assert_allclose(evaluate(thetas), looped, rtol=1e-12)
    evaluate.close()
    # one executable of the batched program (jaxins._aot keys them by function and shapes)
    assert sum(key[0] is evaluate._batched for key in _aot._PROGRAMS) == 1
    assert evaluate._batched._cache_size() == 0  # nothing compiled beside it by jax.jit
    twin = posterior.VectorizedLogProb(own, workers=1, lanes=8)
    assert twin._batched is evaluate._batched and twin._single is evaluate._single


def test_a_subspace_holds_the_other_coordinates():
    base = np.array([0.3, -1.2, 0.7])
    evaluate = posterior.VectorizedLogProb(gaussian_log_prob, workers=1, subspace=(base, [0, 2]))
    thetas = np.random.default_rng(2).normal(size=(5, 2))
    full = np.repeat(base[None], 5, axis=0)
    full[:, [0, 2]] = thetas
    looped = np.array([float(gaussian_log_prob(jnp.asarray(th))) for th in full])
    np.testing.assert_allclose(evaluate(thetas), looped, rtol=1e-12)
    assert evaluate.one(thetas[3]) == pytest.approx(looped[3], rel=1e-12)


@pytest.mark.parametrize("lanes", [0, -3, 2.5, True])
def test_lanes_must_be_a_positive_whole_number(lanes):
    with pytest.raises(ValueError, match="lanes must be a positive whole number"):
        posterior.VectorizedLogProb(gaussian_log_prob, lanes=lanes)


def test_stratified_choice_takes_one_sample_per_cell_of_equal_count():
    """Each pick comes from its own cell of n/m samples: the mean of a smooth function over
    the picks is unbiased and has a far smaller spread over seeds than over random choices
    of as many samples, and two picks lie on either side of the one median cut."""
    rng = np.random.default_rng(2)
    samples = rng.normal(size=(2048, 2)) * [1.0, 30.0]
    f = lambda x: x[:, 0] + 0.02 * x[:, 1]  # noqa: E731
    strat, rand = [], []
    for seed in range(200):
        r = np.random.default_rng(seed)
        idx = posterior.stratified_choice(samples, 32, r)
        assert idx.shape == (32,) and np.unique(idx).size == 32
        strat.append(f(samples[idx]).mean())
        rand.append(f(samples[r.choice(2048, 32)]).mean())
    truth = f(samples).mean()
    assert abs(np.mean(strat) - truth) < 3 * np.std(strat) / np.sqrt(200)  # unbiased
    assert np.std(strat) < 0.5 * np.std(rand)  # 0.31 here (5.7 x 5.7 equal cells: 0.18)
    # two cells: one median cut, the picks on either side of it
    for seed in range(20):
        idx = posterior.stratified_choice(samples, 2, np.random.default_rng(seed))
        ranks = np.argsort(np.argsort(samples, axis=0), axis=0)[idx]
        assert any(sorted(ranks[:, j] // 1024) == [0, 1] for j in range(2))
    # fewer samples than picks: drawn with replacement
    assert posterior.stratified_choice(samples[:5], 8, rng).shape == (8,)


def test_mixture_of_one_gaussian_has_its_quantiles():
    """The intervals are the mixture's exact quantiles (no draw noise); the pooled draws for
    the histograms follow the same distribution."""
    intervals, pooled = posterior.mixture_intervals(
        np.array([[3.0, -1.0]]), np.array([[0.5, 2.0]]), draws_per_sample=200_000, seed=3
    )
    assert pooled.shape == (200_000, 2)
    for j, (interval, (mu, sd)) in enumerate(
        zip(intervals, [(3.0, 0.5), (-1.0, 2.0)], strict=True)
    ):
        expected = mu + sd * scipy.stats.norm.ppf([0.5, 0.16, 0.84, 0.025, 0.975])
        np.testing.assert_allclose(interval, expected, rtol=0, atol=1e-9 * sd)
        drawn = np.quantile(pooled[:, j], [0.5, 0.16, 0.84, 0.025, 0.975])
        np.testing.assert_allclose(drawn, expected, atol=0.02 * sd)


def test_mixture_counts_both_spreads():
    """Means spread by the parameter uncertainty plus the filter's own sigma: the mixture's
    variance is the sum of the two (law of total variance)."""
    rng = np.random.default_rng(4)
    means = rng.normal(0.0, 0.3, (400, 1))
    sigmas = np.full((400, 1), 0.4)
    _, pooled = posterior.mixture_intervals(means, sigmas, draws_per_sample=500, seed=5)
    assert pooled.std() == pytest.approx(np.sqrt(means.var() + 0.4**2), rel=0.02)


def test_walkers_are_sharded_over_several_devices():
    """With two (forced) CPU devices the walker axis is split over them and the values are
    those of the single-device evaluation."""
    import os
    import subprocess
    import sys

    code = """
import numpy as np, jax, jax.numpy as jnp
import jaxins
jaxins.enable_float64()
from tuning import posterior
assert len(jax.devices()) == 2, jax.devices()
ev = posterior.VectorizedLogProb(lambda t: -0.5 * jnp.sum(t * t), workers=4)
assert ev.workers == 1 and ev._sharding is not None
x = np.random.default_rng(0).normal(size=(8, 3))
np.testing.assert_allclose(ev(x), -0.5 * np.sum(x * x, axis=1), rtol=1e-12)
print("ok")
"""
    env = dict(os.environ, XLA_FLAGS="--xla_force_host_platform_device_count=2")
    env.pop("JAX_PLATFORMS", None)
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, timeout=300
    )
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().endswith("ok")
