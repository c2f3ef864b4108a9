"""Posterior sampling of tuning parameters with emcee, and posterior-predictive mixtures.

**The log-probability** is a JAX function ``log_prob(theta, *args)`` of one unconstrained
parameter vector (log-likelihood from the filters plus a log-prior); ``args`` (the record's
arrays) travel as arguments, not as constants baked into the compiled program.
:class:`VectorizedLogProb` jit-compiles ``jax.vmap`` of it over the walkers, so that emcee's
``vectorize=True`` evaluates a whole half-ensemble in one call.  With several JAX devices the
walker axis is sharded over them; on a single CPU device the walkers are cut into equal
chunks evaluated concurrently by a thread pool, one per core (XLA runs one filter's
``lax.scan`` on one core, and JAX releases the GIL while it runs).

**Moves.**  emcee's default stretch move needs about 10 times the dimension in steps per
autocorrelation time (τ ≈ 35 to 45 steps for 3 to 4 parameters, measured on Gaussian
targets), which makes 50 τ with 32 walkers some 70,000 filter runs.  The posterior of a few
log noise levels from thousands of innovations is close to Gaussian, so the default here is
mostly :class:`EnsembleGaussianMove`: an independence proposal from a Gaussian fitted to
the complementary half of the ensemble (a one-kernel version of emcee's ``KDEMove``, exact
under emcee's red-blue scheme because the proposal for one half depends only on the other),
mixed with emcee's ``DEMove`` so that a non-Gaussian posterior is still explored.  On a
correlated Gaussian in 3 (4) dimensions with 32 walkers τ is 3 (4) steps.

**Chain length** adapts: the sampler runs in rounds of ``check_every`` steps and stops when
the chain is :data:`MIN_AUTOCORR_TIMES` integrated autocorrelation times long with τ stable
to 10 % between rounds, or at ``steps``.  Burn-in is two τ, thinning half of one.
"""

from __future__ import annotations

import logging
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import emcee
import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

__all__ = [
    "MIN_AUTOCORR_TIMES",
    "EnsembleGaussianMove",
    "Interval",
    "PosteriorSamples",
    "VectorizedLogProb",
    "default_moves",
    "mixture_intervals",
    "sample_posterior",
    "walker_speedup",
]

#: a chain shorter than this many integrated autocorrelation times is flagged as untrustworthy
MIN_AUTOCORR_TIMES = 50


class VectorizedLogProb:
    """``(walkers, k)`` NumPy array -> ``(walkers,)`` log-probabilities, jitted and vmapped.

    Args:
        log_prob: ``log_prob(theta, *args)`` -> scalar, a JAX function.
        args: its further arguments (pytrees of arrays, shared by all walkers).
        workers: threads over which the walkers are split on a single device (default: the
            number of CPU cores; 1 evaluates the batch in one call).

    Non-finite values (a filter that failed for extreme parameters) become ``-inf`` so that
    emcee rejects the proposal instead of stopping.  ``calls`` and ``seconds`` count the
    evaluations of the ensemble and their wall time.
    """

    def __init__(
        self,
        log_prob: Callable[..., Float[Array, ""]],
        args: Sequence[Any] = (),
        *,
        workers: int | None = None,
    ):
        self.args = tuple(args)
        self._batched = jax.jit(jax.vmap(log_prob, in_axes=(0,) + (None,) * len(self.args)))
        self._single = jax.jit(log_prob)
        devices = jax.devices()
        self._sharding = None
        if len(devices) > 1:
            mesh = jax.sharding.Mesh(np.array(devices), ("walkers",))
            self._sharding = jax.sharding.NamedSharding(mesh, jax.sharding.PartitionSpec("walkers"))
            workers = 1
        self.workers = max(1, workers or os.cpu_count() or 1)
        self._pool = ThreadPoolExecutor(self.workers) if self.workers > 1 else None
        self.calls = 0
        self.seconds = 0.0

    def close(self) -> None:
        if self._pool is not None:
            self._pool.shutdown(wait=True)

    def _batch(self, x: np.ndarray) -> np.ndarray:
        arr = jnp.asarray(x)
        if self._sharding is not None and x.shape[0] % len(jax.devices()) == 0:
            arr = jax.device_put(arr, self._sharding)
        return np.asarray(self._batched(arr, *self.args), dtype=float)

    def __call__(self, thetas: np.ndarray) -> np.ndarray:
        began = time.perf_counter()
        thetas = np.atleast_2d(np.asarray(thetas, dtype=float))
        n = thetas.shape[0]
        chunks = min(self.workers, n)
        if chunks > 1:
            # equal chunks (the last padded with copies) so that one compilation serves all
            size = -(-n // chunks)
            padded = np.concatenate([thetas, np.repeat(thetas[-1:], size * chunks - n, 0)])
            parts = list(self._pool.map(self._batch, np.split(padded, chunks)))
            values = np.concatenate(parts)[:n]
        else:
            values = self._batch(thetas)
        self.calls += 1
        self.seconds += time.perf_counter() - began
        return np.where(np.isfinite(values), values, -np.inf)

    def one(self, theta: np.ndarray) -> float:
        """One walker's log-probability through the unbatched jitted function."""
        return float(self._single(jnp.asarray(theta, dtype=float), *self.args))


def walker_speedup(
    evaluate: VectorizedLogProb, thetas: np.ndarray, *, repeat: int = 3
) -> dict[str, float]:
    """Time the vmapped, vectorised log-probability against calling it walker by walker.

    Both are compiled first; the best of ``repeat`` runs is kept.  Returns seconds per
    ensemble evaluation for each, their ratio and the largest difference of the values.
    """
    thetas = np.asarray(thetas, dtype=float)
    batched = evaluate(thetas)
    looped = np.array([evaluate.one(theta) for theta in thetas])

    def best(fn: Callable[[], object]) -> float:
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return min(times)

    vectorised = best(lambda: evaluate(thetas))
    one_by_one = best(lambda: [evaluate.one(theta) for theta in thetas])
    finite = np.isfinite(batched) & np.isfinite(looped)
    return {
        "walkers": int(thetas.shape[0]),
        "workers": evaluate.workers,
        "vectorized_s": vectorised,
        "walker_by_walker_s": one_by_one,
        "speedup": one_by_one / vectorised,
        "max_abs_difference": float(np.max(np.abs(batched[finite] - looped[finite])))
        if finite.any()
        else math.nan,
    }


class EnsembleGaussianMove(emcee.moves.RedBlueMove):
    """Independence proposal from a Gaussian fitted to the complementary half-ensemble.

    The proposal for each walker of one half is drawn from ``N(m, s² C)``, with ``m`` and
    ``C`` the mean and covariance of the other half and ``s`` the ``widen`` factor; the
    Metropolis-Hastings factor is ``log N(x) - log N(x')``.  Because the proposal depends only
    on the half that is held fixed, the red-blue update leaves the posterior invariant, as
    emcee's ``KDEMove`` does (this is its one-kernel form, without SciPy).  Efficient when the
    posterior is close to Gaussian; mix it with another move otherwise.
    """

    def __init__(self, widen: float = 1.3, **kwargs: Any):
        if not widen > 0:
            raise ValueError(f"widen must be positive, got {widen}")
        self.widen = float(widen)
        super().__init__(**kwargs)

    def get_proposal(self, s, c, random):
        c = np.concatenate(c, axis=0)
        k = c.shape[1]
        mean = c.mean(axis=0)
        cov = np.atleast_2d(np.cov(c, rowvar=False)) * self.widen**2
        # a tiny ridge keeps a collapsed complement (all walkers equal) factorisable
        cov = cov + 1e-12 * max(float(np.trace(cov)) / k, 1e-300) * np.eye(k)
        L = np.linalg.cholesky(cov)
        q = mean + random.standard_normal((s.shape[0], k)) @ L.T

        def log_density(x: np.ndarray) -> np.ndarray:
            z = np.linalg.solve(L, (x - mean).T)
            return -0.5 * np.sum(z * z, axis=0)

        return q, log_density(s) - log_density(q)


def default_moves(walkers: int, dim: int) -> list[tuple[emcee.moves.Move, float]]:
    """The moves :func:`sample_posterior` uses by default (see the module docstring).

    The Gaussian fitted to a half-ensemble needs more members than dimensions to be of full
    rank; with fewer than ``2 dim + 1`` walkers per half, emcee's stretch and differential
    evolution moves are used instead.
    """
    if walkers // 2 >= 2 * dim + 1:
        return [(EnsembleGaussianMove(), 0.8), (emcee.moves.DEMove(), 0.2)]
    return [(emcee.moves.StretchMove(), 0.7), (emcee.moves.DEMove(), 0.3)]


class PosteriorSamples(NamedTuple):
    """An emcee run, converged or flagged.

    Attributes:
        samples: retained draws ``(m, k)`` after burn-in and thinning.
        log_prob: their log-probabilities ``(m,)``.
        chain: the whole chain ``(steps, walkers, k)``.
        chain_log_prob: the log-probabilities of the chain ``(steps, walkers)``.
        acceptance: acceptance fraction of each walker.
        autocorr_time: integrated autocorrelation time of each parameter, in steps.
        chain_in_tau: chain length divided by the largest autocorrelation time.
        burn: steps discarded as burn-in; ``thin``: thinning interval.
        trustworthy: the chain is at least :data:`MIN_AUTOCORR_TIMES` autocorrelation times
            long and the mean acceptance is between 0.1 and 0.9.
        warnings: sentences explaining why a chain is not trustworthy.
        seconds: wall time of the sampling; ``evaluations``: log-probability calls (walkers).
    """

    samples: np.ndarray
    log_prob: np.ndarray
    chain: np.ndarray
    chain_log_prob: np.ndarray
    acceptance: np.ndarray
    autocorr_time: np.ndarray
    chain_in_tau: float
    burn: int
    thin: int
    trustworthy: bool
    warnings: tuple[str, ...]
    seconds: float
    evaluations: int


def _autocorr(chain: np.ndarray) -> np.ndarray:
    """emcee's integrated autocorrelation time per parameter, without its warnings (a short
    chain is reported by :func:`sample_posterior` itself)."""
    log = logging.getLogger("emcee.autocorr")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            return np.asarray(emcee.autocorr.integrated_time(chain, quiet=True), dtype=float)
    finally:
        log.setLevel(level)


def sample_posterior(
    log_prob: Callable[..., Float[Array, ""]] | VectorizedLogProb,
    center: Float[np.ndarray, " k"],
    covariance: Float[np.ndarray, "k k"] | Float[np.ndarray, " k"],
    *,
    args: Sequence[Any] = (),
    walkers: int = 32,
    steps: int = 2000,
    check_every: int = 25,
    min_autocorr_times: float = MIN_AUTOCORR_TIMES,
    moves: Any = None,
    seed: int = 0,
    progress: Callable[[int, int, float], None] | None = None,
) -> PosteriorSamples:
    """Sample ``log_prob`` with emcee's ensemble sampler, all walkers vectorised.

    Args:
        log_prob: ``log_prob(theta, *args)`` (JAX), or a :class:`VectorizedLogProb`.
        center: where the walkers start (e.g. the likelihood optimum).
        covariance: spread of the start, a ``(k, k)`` covariance (e.g. the Laplace one) or
            ``(k,)`` standard deviations; the walkers start as draws from that Gaussian.
        walkers: ensemble size (at least twice the dimension).
        steps: the most steps; the run stops earlier once the chain is
            ``min_autocorr_times`` autocorrelation times long, τ checked every
            ``check_every`` steps and stable to 10 %.
        moves: emcee moves (default :func:`default_moves`).
        seed: seeds the start and emcee's random state.
        progress: called after every step with the steps done, ``steps`` and the latest
            estimate of the largest autocorrelation time (NaN before the first check).
    """
    center = np.asarray(center, dtype=float)
    k = center.shape[0]
    if walkers < 2 * k:
        raise ValueError(f"emcee needs at least {2 * k} walkers for {k} parameters")
    if steps < 1 or check_every < 1:
        raise ValueError("steps and check_every must be positive")
    cov = np.asarray(covariance, dtype=float)
    L = np.linalg.cholesky(cov) if cov.ndim == 2 else np.diag(cov)
    rng = np.random.default_rng(seed)
    start = center + rng.standard_normal((walkers, k)) @ L.T
    own = not isinstance(log_prob, VectorizedLogProb)
    evaluate = VectorizedLogProb(log_prob, args) if own else log_prob
    sampler = emcee.EnsembleSampler(
        walkers,
        k,
        evaluate,
        vectorize=True,
        moves=default_moves(walkers, k) if moves is None else moves,
    )
    sampler.random_state = np.random.RandomState(seed).get_state()
    began = time.perf_counter()
    try:
        current, previous, tau, done = start, math.inf, math.nan, 0
        while done < steps:
            n = min(check_every, steps - done)
            for last in sampler.sample(current, iterations=n):
                current = last
                done += 1
                if progress is not None:
                    progress(done, steps, tau)
            tau_each = _autocorr(sampler.get_chain())  # of the whole chain so far
            tau = float(np.max(tau_each))
            if done >= min_autocorr_times * tau and abs(previous - tau) <= 0.1 * tau:
                break
            previous = tau
    finally:
        if own:
            evaluate.close()
    seconds = time.perf_counter() - began
    chain = sampler.get_chain()
    tau_max = tau  # the last check ran on the final chain
    chain_in_tau = chain.shape[0] / tau_max
    acceptance = np.asarray(sampler.acceptance_fraction)
    notes = []
    if not math.isfinite(tau_max):
        notes.append(
            "the autocorrelation time could not be estimated (a parameter never moved): the "
            "chain has not mixed"
        )
        tau_max, chain_in_tau = chain.shape[0] / 2.0, 0.0
    elif chain_in_tau < min_autocorr_times:
        notes.append(
            f"the chain is {chain_in_tau:.0f} autocorrelation times long, fewer than "
            f"{min_autocorr_times:g}: run more steps before trusting the intervals"
        )
    mean_acceptance = float(acceptance.mean())
    if not 0.1 <= mean_acceptance <= 0.9:
        notes.append(f"the mean acceptance fraction {mean_acceptance:.2f} is outside 0.1 to 0.9")
    burn = min(int(np.ceil(2 * tau_max)), chain.shape[0] // 2)
    thin = max(1, int(tau_max // 2))
    return PosteriorSamples(
        samples=sampler.get_chain(discard=burn, thin=thin, flat=True),
        log_prob=sampler.get_log_prob(discard=burn, thin=thin, flat=True),
        chain=chain,
        chain_log_prob=sampler.get_log_prob(),
        acceptance=acceptance,
        autocorr_time=tau_each,
        chain_in_tau=chain_in_tau,
        burn=burn,
        thin=thin,
        trustworthy=not notes,
        warnings=tuple(notes),
        seconds=seconds,
        evaluations=chain.shape[0] * walkers,
    )


class Interval(NamedTuple):
    """Median and central 68 % and 95 % intervals of a scalar."""

    median: float
    lo68: float
    hi68: float
    lo95: float
    hi95: float


def mixture_intervals(
    means: Float[np.ndarray, "m q"],
    sigmas: Float[np.ndarray, "m q"],
    *,
    draws_per_sample: int = 200,
    seed: int = 0,
) -> tuple[list[Interval], np.ndarray]:
    """Quantiles of an equal-weight mixture of Gaussians, one per posterior sample.

    Each posterior sample of the tuning parameters gives, through the smoother, a mean and a
    standard deviation of each quantity of interest; the predictive distribution mixes them,
    so the spread from the uncertainty of Q and the spread from sensor noise both count.
    Returns one :class:`Interval` per quantity and the pooled draws ``(m * draws, q)``.
    """
    means = np.asarray(means, dtype=float)
    sigmas = np.asarray(sigmas, dtype=float)
    rng = np.random.default_rng(seed)
    draws = means[:, None, :] + sigmas[:, None, :] * rng.standard_normal(
        (means.shape[0], draws_per_sample, means.shape[1])
    )
    pooled = draws.reshape(-1, means.shape[1])
    quantiles = np.quantile(pooled, [0.5, 0.16, 0.84, 0.025, 0.975], axis=0)
    intervals = [Interval(*map(float, quantiles[:, j])) for j in range(means.shape[1])]
    return intervals, pooled
