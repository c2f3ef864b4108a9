"""Posterior sampling of tuning parameters with emcee, and posterior-predictive mixtures.

**The log-probability** is a JAX function ``log_prob(theta, *args)`` of one unconstrained
parameter vector (log-likelihood from the filters plus a log-prior); ``args`` (the record's
arrays) travel as arguments, not as constants baked into the compiled program.
:class:`VectorizedLogProb` jit-compiles it batched over the walkers, so that emcee's
``vectorize=True`` evaluates an ensemble in one call.  The batch is every array's innermost
axis (:func:`jaxins._lanes.vmap_innermost`, the same numbers as :func:`jax.vmap`), so that
XLA:CPU's vector instructions work across walkers instead of inside one walker's 10 x 10
matrices.  With several JAX devices the
walker axis is sharded over them; on a single CPU device the walkers are cut into chunks of
16 (one compiled shape) evaluated concurrently by a thread pool, one per core (XLA runs one
filter's ``lax.scan`` on one core, and JAX releases the GIL while it runs).

**Moves.**  emcee's default stretch move needs about 10 times the dimension in steps per
autocorrelation time (τ ≈ 35 to 45 steps for 3 to 4 parameters, measured on Gaussian
targets), which makes 50 τ with 32 walkers some 70,000 filter runs.  The posterior of a few
log noise levels from thousands of innovations is close to Gaussian, so the default here is
an *adapted, then frozen* independence sampler:

1. **adaptation**: rounds of ``adapt_steps`` (10 by default) of the ensemble moves
   (:func:`tuning.moves.default_moves`: mostly :class:`~tuning.moves.EnsembleGaussianMove`,
   an independence proposal from a Gaussian fitted to the complementary half-ensemble, mixed
   with emcee's ``DEMove``) carry the walkers from their start to the posterior, until a
   Student-t (10 degrees of freedom, 1.2 times the spread, with a 5 % defensive t of twice
   the spread) fitted to a round's walkers passes an importance-weight test at no extra cost
   (:func:`_adapt`);
2. that t is **frozen** and tried for ``adapt_steps``: every walker proposes independently
   from it (:class:`~tuning.moves.IndependenceMove`, Metropolis-Hastings with the proposal's density
   ratio), all walkers in one vectorised call;
3. **the chain** goes on with the frozen t where the trial accepted at least 65 % of its
   proposals (the trial's steps are its first: one fixed kernel from the trial's first
   step), and runs with the ensemble moves otherwise.  A fixed proposal leaves the
   posterior invariant whatever its quality, and the t's heavy tails keep the sampler
   uniformly ergodic where the posterior's tails are heavier than a Gaussian's.  On the
   bundled launch both blocks' chains then have τ ≈ 1.1 to 1.7 steps (the ensemble moves:
   2.4 to 2.8).  With every level sampled (``jaxins report --sample-all-levels``) the
   translation block's ZUPT σ has a long-tailed posterior, its trials accept about half,
   and its chain keeps the ensemble moves (τ ≈ 6).

   Tried and not kept: skipping the ensemble rounds where a t around the Laplace
   approximation accepts at least 65 % (a t fitted to its draws then runs the chain).  It
   saved 10 of some 90 steps per block on the bundled launch, but on a simulated launch
   whose gyro bias walk has a long tail the Laplace t's draws did not reach the tail, the t
   fitted to them passed its 10-step trial, and the chain ran 1,540 steps at τ 51, where
   the ensemble rounds lead to a t that fails its trials and to the ensemble moves (107
   steps at τ 3.1).

The ensemble rounds (and a trial that failed) are burn-in and are not part of the
returned chain (their length and evaluations are reported).  Given ``moves``, the chain
runs with them from the start.
**Chain length** adapts: the sampler runs in rounds of ``check_every`` steps and stops when
the chain is :data:`MIN_AUTOCORR_TIMES` integrated autocorrelation times long with τ stable
to 10 % between rounds, or at ``steps``.  Burn-in is two τ, thinning half of one.
"""

from __future__ import annotations

import functools
import logging
import math
import os
import time
import warnings
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr
from jaxtyping import Array, Float, Int

from jaxins._aot import compiled
from jaxins._lanes import vmap_innermost

__all__ = [
    "MIN_AUTOCORR_TIMES",
    "Interval",
    "PosteriorSamples",
    "VectorizedLogProb",
    "mixture_intervals",
    "mixture_quantiles",
    "ridged_covariance",
    "sample_posterior",
    "stratified_choice",
    "walker_speedup",
]


def ridged_covariance(cov: np.ndarray) -> np.ndarray:
    """``cov`` (``(k, k)``, or a scalar for ``k = 1``) plus a ridge of 1e-12 of its mean
    variance, so that the covariance of a collapsed set (all points equal) stays
    factorisable."""
    cov = np.atleast_2d(cov)
    k = cov.shape[0]
    return cov + 1e-12 * max(float(np.trace(cov)) / k, 1e-300) * np.eye(k)


_MOVES = ("EnsembleGaussianMove", "IndependenceMove", "default_moves")


def __getattr__(name: str) -> Any:
    """The moves of :mod:`tuning.moves`, where they live (emcee loads with them)."""
    if name in _MOVES:
        from tuning import moves

        return getattr(moves, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


#: a chain shorter than this many integrated autocorrelation times is flagged as untrustworthy
MIN_AUTOCORR_TIMES = 50


class VectorizedLogProb:
    """``(walkers, k)`` NumPy array -> ``(walkers,)`` log-probabilities, jitted and batched.

    Args:
        log_prob: ``log_prob(theta, *args)`` -> scalar, a JAX function.
        args: its further arguments (pytrees of arrays, shared by all walkers).
        workers: threads over which the chunks are spread on a single device (default: the
            number of CPU cores).
        lanes: walkers per compiled call: a batch is cut into chunks of this many (the last
            padded with copies), so that one compilation serves every batch size.  Sixteen
            float64 lanes are two 512-bit vectors: on the bundled launch one thread
            evaluates 16 walkers in 1.3 (translation) to 1.6 (attitude) times the time it
            takes for 8, 22 to 36 % less per walker (the filter's steps are chains of
            dependent operations, which two independent vectors fill better), and 32 in
            about twice the time of 16.

        subspace: ``(base, keep)``: the walkers move the coordinates ``keep`` of ``base``
            only (``theta`` is ``base`` with ``base[keep]`` replaced), the others held, so
            that a block sampled with some levels held at their optimum runs the same
            program as the block with all of them free (compiled before it is known which
            are held).

    Non-finite values (a filter that failed for extreme parameters) become ``-inf`` so that
    emcee rejects the proposal instead of stopping.  ``calls`` and ``seconds`` count the
    evaluations of the ensemble and their wall time.  Instances of one ``log_prob`` (the
    same object) share their jitted functions, hence their compilations.
    """

    def __init__(
        self,
        log_prob: Callable[..., Float[Array, ""]],
        args: Sequence[Any] = (),
        *,
        workers: int | None = None,
        lanes: int = 16,
        subspace: tuple[np.ndarray, Sequence[int]] | None = None,
    ):
        if isinstance(lanes, bool) or not isinstance(lanes, int) or lanes < 1:
            raise ValueError(f"lanes must be a positive whole number, got {lanes!r}")
        self.log_prob = log_prob
        self.args = tuple(args)
        self.lanes = lanes
        self._batched, self._single = _jitted(log_prob, len(self.args))
        self._base, self._keep = None, None
        if subspace is not None:
            self._base = np.array(subspace[0], dtype=float)
            self._keep = np.asarray(subspace[1], dtype=int)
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

    def full(self, thetas: np.ndarray) -> np.ndarray:
        """``(n, m)`` walkers -> ``(n, k)`` vectors of ``log_prob`` (``subspace``)."""
        if self._keep is None:
            return thetas
        full = np.repeat(self._base[None], thetas.shape[0], axis=0)
        full[:, self._keep] = thetas
        return full

    def compile(self, theta: Float[np.ndarray, " m"], *, single: bool = False) -> None:
        """Compile the batched program for parameter vectors like ``theta`` now (the first
        call would otherwise; on a single device, once per process: :mod:`jaxins._aot`),
        and with ``single`` the walker-by-walker one (:meth:`one`)."""
        theta = self.full(np.atleast_2d(np.asarray(theta, dtype=float)))[0]
        if self._sharding is None:
            chunk = jax.ShapeDtypeStruct((self.lanes, theta.size), theta.dtype)
            compiled(self._batched, (chunk, *self.args))
        if single:
            compiled(self._single, (jax.ShapeDtypeStruct(theta.shape, theta.dtype), *self.args))

    def _batch(self, x: np.ndarray) -> np.ndarray:
        arr = jnp.asarray(x)
        if self._sharding is None:
            program = compiled(self._batched, (arr, *self.args))
            return np.asarray(program(arr, *self.args), dtype=float)
        if x.shape[0] % len(jax.devices()) == 0:
            arr = jax.device_put(arr, self._sharding)
        return np.asarray(self._batched(arr, *self.args), dtype=float)

    def __call__(self, thetas: np.ndarray, *, threaded: bool = True) -> np.ndarray:
        """The log-probability of each row of ``thetas``; ``threaded=False`` evaluates the
        chunks one after the other on the calling thread."""
        began = time.perf_counter()
        thetas = self.full(np.atleast_2d(np.asarray(thetas, dtype=float)))
        n = thetas.shape[0]
        if self._sharding is not None:  # one call, sharded over the devices
            values = self._batch(thetas)
        else:
            chunks = -(-n // self.lanes)
            padded = np.concatenate([thetas, np.repeat(thetas[-1:], chunks * self.lanes - n, 0)])
            parts = np.split(padded, chunks)
            if threaded and self._pool is not None and chunks > 1:
                parts = list(self._pool.map(self._batch, parts))
            else:
                parts = [self._batch(part) for part in parts]
            values = np.concatenate(parts)[:n]
        self.calls += 1
        self.seconds += time.perf_counter() - began
        return np.where(np.isfinite(values), values, -np.inf)

    def one(self, theta: np.ndarray) -> float:
        """One walker's log-probability through the unbatched jitted function."""
        theta = jnp.asarray(self.full(np.atleast_2d(np.asarray(theta, dtype=float)))[0])
        return float(compiled(self._single, (theta, *self.args))(theta, *self.args))


@functools.cache
def _jitted(log_prob: Callable, args: int) -> tuple[Callable, Callable]:
    """The batched (walkers innermost) and the single jitted ``log_prob`` of
    :class:`VectorizedLogProb`, once per function."""
    return jax.jit(vmap_innermost(log_prob, in_axes=(0,) + (None,) * args)), jax.jit(log_prob)


def walker_speedup(
    evaluate: VectorizedLogProb,
    thetas: np.ndarray,
    *,
    repeat: int = 3,
    looped: int | None = None,
    walker_by_walker: Callable[[np.ndarray], list[tuple[float, float]]] | None = None,
) -> dict[str, float]:
    """Time the vmapped, vectorised log-probability against calling it walker by walker.

    Both are compiled first (one walker each, untimed); the best of ``repeat`` runs of the
    vectorised call is kept, and the walker-by-walker loop runs once over the first
    ``looped`` walkers (default all): the median of its calls times the ensemble's size (each
    walker's call is the same program on data of the same shapes; the median, so that one
    call slowed by the machine does not count for the ensemble).  The first run of each
    also gives the values compared.  The loop runs on one thread, as emcee calls a
    log-probability that is not vectorised; the vectorised call spreads its chunks over
    ``evaluate.workers`` threads, and is also timed on one thread (its chunks one after the
    other), which is the gain of the batch axis alone.  ``walker_by_walker``: the loop's
    ``(seconds, value)`` per row of the walkers given, run elsewhere
    (:meth:`tuning.walker_by_walker.WalkerByWalker.calls`, where this process is compiled
    for the walker axis); by default, or where it fails, :meth:`VectorizedLogProb.one` here
    (``walker_by_walker_process`` says which).  Returns seconds per ensemble evaluation for
    each, their ratios and the largest difference of the values.
    """
    thetas = np.asarray(thetas, dtype=float)
    n = thetas.shape[0]
    looped = n if looped is None else max(1, min(int(looped), n))
    evaluate(thetas[:1])

    def timed(fn: Callable[[], np.ndarray]) -> tuple[float, np.ndarray]:
        start = time.perf_counter()
        out = fn()
        return time.perf_counter() - start, out

    first, batched = timed(lambda: evaluate(thetas))
    vectorised = min([first] + [timed(lambda: evaluate(thetas))[0] for _ in range(repeat - 1)])
    one_thread = min(timed(lambda: evaluate(thetas, threaded=False))[0] for _ in range(repeat))
    calls, where = None, "this"
    if walker_by_walker is not None:
        try:
            calls, where = walker_by_walker(thetas[:looped]), "own"
        except (OSError, RuntimeError) as error:  # a worker that died: time them here
            where = f"this (the worker process failed: {error})"
    if calls is None:
        evaluate.one(thetas[0])
        calls = [timed(lambda theta=theta: evaluate.one(theta)) for theta in thetas[:looped]]
    values = np.array([value for _, value in calls])
    one_by_one = float(np.median([seconds for seconds, _ in calls])) * n
    batched = batched[:looped]
    finite = np.isfinite(batched) & np.isfinite(values)
    return {
        "walkers": int(n),
        "walkers_looped": int(looped),
        "workers": evaluate.workers,
        "walker_by_walker_process": where,
        "vectorized_s": vectorised,
        "vectorized_one_thread_s": one_thread,
        "walker_by_walker_s": one_by_one,
        "speedup": one_by_one / vectorised,
        "speedup_one_thread": one_by_one / one_thread,
        "max_abs_difference": float(np.max(np.abs(batched[finite] - values[finite])))
        if finite.any()
        else math.nan,
    }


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
            long and the mean acceptance is between 0.1 and 0.9 (0.1 and 1 for an
            :class:`IndependenceMove`).
        warnings: sentences explaining why a chain is not trustworthy.
        seconds: wall time of the sampling; ``evaluations``: log-probability calls (walkers),
            the adaptation's included.
        adaptation_steps: steps of the adaptation before the chain (not in ``chain``).
        proposal: the chain's moves: ``"frozen Student-t"`` (:class:`IndependenceMove`),
            ``"ensemble"`` (:func:`default_moves`) or ``"given moves"``.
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
    adaptation_steps: int = 0
    proposal: str = "given moves"


def _autocorr(chain: np.ndarray) -> np.ndarray:
    """emcee's integrated autocorrelation time per parameter, without its warnings (a short
    chain is reported by :func:`sample_posterior` itself)."""
    log = logging.getLogger("emcee.autocorr")
    level = log.level
    log.setLevel(logging.ERROR)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            import emcee

            return np.asarray(emcee.autocorr.integrated_time(chain, quiet=True), dtype=float)
    finally:
        log.setLevel(level)


#: the frozen proposal is kept for the chain where a trial of it accepts at least this
#: fraction.  An independence sampler's autocorrelation time is about (2 - a) / a steps at
#: an acceptance a where the proposal fits; a lower acceptance on the bundled launch's
#: translation block (0.5 to 0.6) came with a long-tailed ZUPT σ whose τ was 6 to 36 steps
#: (the ensemble moves: 6)
INDEPENDENCE_ACCEPTANCE = 0.65

#: trials of a frozen proposal before the chain falls back to the ensemble moves
MAX_TRIALS = 2

#: the adaptation ends once the fitted proposal's importance weights ``p / q`` at the
#: walkers have an effective sample size of at least this fraction of the walkers
ADAPTED_ESS = 0.5


def _adapt(evaluate, start, state, walkers: int, steps: int, rounds: int):
    """Rounds of ``steps`` ensemble moves (:func:`default_moves`) from ``start``, until a
    Student-t fitted to the second half of a round's walkers would be a good independence
    proposal, judged at no extra cost: the walkers of the round's last step are (nearly)
    draws from the posterior ``p`` once they have converged, and the importance weights
    ``w = p / q`` at them are then nearly equal; their effective sample size
    ``(Σ w)² / (m Σ w²)`` must reach :data:`ADAPTED_ESS`.  Walkers still moving towards the
    posterior have ``p`` varying far more than ``q`` across them and fail it.  A trial of
    ``steps`` with the frozen proposal follows; where its acceptance reaches
    :data:`INDEPENDENCE_ACCEPTANCE` the proposal and the trial's steps are kept: they are the
    chain's first steps (the kernel is fixed from the trial's first step on, so the chain
    is one run of it).  Otherwise the next round's fit also uses the
    trial's draws (they are posterior draws: the kernel is exact), as a small ensemble's
    half-round is too few points for a good fit; a posterior with a skewed or heavy direction
    fails both trials (:data:`MAX_TRIALS`), and the chain then runs with the ensemble moves.

    Returns the last state, the random state, the move for the chain and the trial's
    sampler holding its first steps (both None: the ensemble moves), and the number of
    adaptation steps run before the chain (a failed trial's included, a kept one's not).
    """
    import emcee

    from tuning.moves import IndependenceMove, default_moves

    k = start.shape[1]
    current, run, trials = start, 0, 0
    trial_draws = np.zeros((0, k))
    for _ in range(rounds):
        ensemble = emcee.EnsembleSampler(
            walkers, k, evaluate, vectorize=True, moves=default_moves(walkers, k)
        )
        ensemble.random_state = state
        current = ensemble.run_mcmc(current, steps)  # a State: its values are reused
        state, run = ensemble.random_state, run + steps
        recent = ensemble.get_chain(discard=steps // 2, flat=True)
        move = IndependenceMove.fitted(np.concatenate([recent, trial_draws]))
        log_w = current.log_prob - move.log_density(current.coords)
        if not np.all(np.isfinite(log_w)):
            continue
        w = np.exp(log_w - log_w.max())
        if w.sum() ** 2 / (w.size * np.sum(w * w)) < ADAPTED_ESS:
            continue
        trial = emcee.EnsembleSampler(walkers, k, evaluate, vectorize=True, moves=move)
        trial.random_state = state
        current = trial.run_mcmc(current, steps)
        state = trial.random_state
        if float(np.mean(trial.acceptance_fraction)) >= INDEPENDENCE_ACCEPTANCE:
            return current, state, move, trial, run
        run += steps
        trials += 1
        if trials == MAX_TRIALS:
            break
        trial_draws = trial.get_chain(flat=True)  # posterior draws: the next fit uses them
    return current, state, None, None, run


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
    adapt_steps: int = 10,
    max_adapt_rounds: int = 10,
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
        moves: emcee moves for the chain; by default the adaptation of :func:`_adapt`
            chooses between a frozen :class:`IndependenceMove` and :func:`default_moves`
            (see the module docstring).
        adapt_steps: steps per round of the adaptation (with ``moves`` given: none).
        max_adapt_rounds: the most rounds; where no round's proposal passes (see
            :func:`_adapt`), the chain runs with :func:`default_moves`.
        seed: seeds the start and emcee's random state.
        progress: called after every step with the steps done, ``steps`` and the latest
            estimate of the largest autocorrelation time (NaN before the first check).
    """
    import emcee

    from tuning.moves import IndependenceMove, default_moves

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
    state = np.random.RandomState(seed).get_state()
    adapted = 0 if moves is not None else max(0, int(adapt_steps))
    proposal = "given moves" if moves is not None else "ensemble"
    began = time.perf_counter()
    try:
        sampler = None
        if adapted:
            start, state, moves, sampler, adapted = _adapt(
                evaluate, start, state, walkers, adapted, max_adapt_rounds
            )
            proposal = "ensemble" if moves is None else "frozen Student-t"
        if sampler is None:
            sampler = emcee.EnsembleSampler(
                walkers,
                k,
                evaluate,
                vectorize=True,
                moves=default_moves(walkers, k) if moves is None else moves,
            )
            sampler.random_state = state
        done = sampler.iteration
        current, previous, tau = start, math.inf, math.nan
        while done < steps:
            n = min(check_every, steps - done)
            if math.isfinite(tau):  # a short τ is checked more often: the chain stops sooner
                n = min(n, max(5, math.ceil(5 * tau)))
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
    # an independence proposal close to the posterior rightly accepts nearly everything
    high = 1.0 if isinstance(moves, IndependenceMove) else 0.9
    if not 0.1 <= mean_acceptance <= high:
        notes.append(
            f"the mean acceptance fraction {mean_acceptance:.2f} is outside 0.1 to {high:g}"
        )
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
        evaluations=(chain.shape[0] + adapted) * walkers,
        adaptation_steps=adapted,
        proposal=proposal,
    )


class Interval(NamedTuple):
    """Median and central 68 % and 95 % intervals of a scalar."""

    median: float
    lo68: float
    hi68: float
    lo95: float
    hi95: float


def stratified_choice(
    samples: Float[np.ndarray, "n k"], m: int, rng: np.random.Generator
) -> Int[np.ndarray, " m"]:
    """Indices of ``m`` of ``samples`` (posterior draws), one drawn at random from each of
    ``m`` cells of equal count: a k-d tree of median cuts, each cell cut across the
    coordinate where it is widest, in units of the whole set's standard deviations.

    An average over the picks is unbiased for the average over all the samples (each cell
    holds ``n / m`` of them, to one sample), as that of a random choice of ``m`` is, but its
    variance counts only the spread within the cells: for a smooth function of a few levels,
    such as the reconstruction's answers, the Monte Carlo error of the predictive's quantiles
    falls far faster than ``1 / sqrt(m)`` (``experiments/predictive_error.py``).  With fewer
    samples than ``m``, they are drawn at random with replacement.
    """
    samples = np.asarray(samples, dtype=float)
    n = samples.shape[0]
    if n < m:
        return rng.choice(n, m, replace=True)
    scale = samples.std(axis=0)
    z = samples / np.where(scale > 0, scale, 1.0)
    picks: list[int] = []

    def cut(cell: np.ndarray, count: int) -> None:
        if count == 1:
            picks.append(int(rng.choice(cell)))
            return
        left = count // 2
        j = int(np.argmax(np.std(z[cell], axis=0)))
        order = cell[np.argsort(z[cell, j], kind="stable")]
        at = round(order.size * left / count)
        cut(order[:at], left)
        cut(order[at:], count - left)

    cut(np.arange(n), m)
    return np.asarray(picks)


@jax.jit
def mixture_quantiles(
    means: Float[Array, "m n"], sigmas: Float[Array, "m n"], probabilities: Float[Array, " p"]
) -> Float[Array, "p n"]:
    """Quantiles of the equal-weight Gaussian mixture of each column, exactly: its CDF's root
    bracketed in ±8σ around the component means, narrowed by :data:`_HALVINGS` bisections
    (to 2⁻¹² of that range, where the CDF is all but straight), then Newton steps on the
    mixture's density, each kept only inside the bracket (else a bisection), until every
    column's step stops moving or its bracket is a few units of round-off wide (at most
    :data:`_MAX_STEPS`).  On the report's bands (48 samples × 2,000 instants) that is 3 or 4
    Newton steps, 4x faster than 60 bisections; a column where the mixture has a gap at the
    quantile falls back to bisection, to the same precision."""
    lo = jnp.min(means - 8.0 * sigmas, axis=0)
    hi = jnp.max(means + 8.0 * sigmas, axis=0)
    norm = 1.0 / (math.sqrt(2.0 * math.pi) * sigmas)
    eps = jnp.finfo(means.dtype).eps

    def quantile(p):
        def halve(_, bounds):
            a, b = bounds
            mid = 0.5 * (a + b)
            below = jnp.mean(ndtr((mid - means) / sigmas), axis=0) < p
            return jnp.where(below, mid, a), jnp.where(below, b, mid)

        def moving(state):
            i, _, _, _, done = state
            return (i < _MAX_STEPS) & ~jnp.all(done)

        def newton(state):
            i, a, b, x, done = state
            u = (x - means) / sigmas
            excess = jnp.mean(ndtr(u), axis=0) - p
            density = jnp.mean(norm * jnp.exp(-0.5 * u * u), axis=0)
            a, b = jnp.where(excess < 0, x, a), jnp.where(excess < 0, b, x)
            step = x - excess / jnp.where(density > 0, density, 1.0)
            # inclusive: at the root the step is x itself, which is one end of the bracket
            inside = (step >= a) & (step <= b) & (density > 0)
            new = jnp.where(done, x, jnp.where(inside, step, 0.5 * (a + b)))
            tiny = b - a <= 4.0 * eps * jnp.maximum(jnp.abs(a), jnp.abs(b))
            return i + 1, a, b, new, done | (new == x) | tiny

        a, b = jax.lax.fori_loop(0, _HALVINGS, halve, (lo, hi))
        start = (0, a, b, 0.5 * (a + b), jnp.zeros(a.shape, bool))
        return jax.lax.while_loop(moving, newton, start)[3]

    return jax.vmap(quantile)(probabilities)


#: bisections before the Newton steps of :func:`mixture_quantiles`, and its most steps
_HALVINGS = 12
_MAX_STEPS = 64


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
    Returns one :class:`Interval` per quantity, the mixture's exact quantiles
    (:func:`mixture_quantiles`, so that their only Monte Carlo error is that of the posterior
    samples), and ``draws_per_sample`` draws from each component pooled, ``(m * draws, q)``
    (for histograms).
    """
    means = np.asarray(means, dtype=float)
    sigmas = np.asarray(sigmas, dtype=float)
    rng = np.random.default_rng(seed)
    draws = means[:, None, :] + sigmas[:, None, :] * rng.standard_normal(
        (means.shape[0], draws_per_sample, means.shape[1])
    )
    pooled = draws.reshape(-1, means.shape[1])
    probabilities = jnp.asarray([0.5, 0.16, 0.84, 0.025, 0.975])
    widths = jnp.asarray(np.maximum(sigmas, 1e-300))  # a zero σ: a step in the CDF
    quantiles = np.asarray(mixture_quantiles(jnp.asarray(means), widths, probabilities))
    intervals = [Interval(*map(float, quantiles[:, j])) for j in range(means.shape[1])]
    return intervals, pooled
