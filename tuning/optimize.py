"""Maximum a-posteriori tuning of a block's noise levels with optimistix, and Laplace
standard errors.

**Optimiser: BFGS with a trust region** (:class:`TrustBFGS`: optimistix's BFGS Hessian
approximation, :class:`optimistix.ClassicalTrustRegion`, :class:`optimistix.DoglegDescent`).
The unknowns are few (3 to 8 log standard deviations), one objective evaluation is a whole
filter pass, and its gradient by autodiff through the ``lax.scan`` costs a few passes more
(forward mode up to :data:`FORWARD_MODE_MAX` unknowns, below).  A quasi-Newton method needs
one value-and-gradient per iteration; an exact-Hessian Newton method would need ``k`` more
gradient passes per iteration (by finite differences) or a forward-over-reverse Hessian
whose compilation alone takes longer than the whole fit.  The trust region instead of
optimistix's default backtracking line search: far from the optimum the log-likelihood in
``log σ`` of a measurement noise is nowhere near quadratic (an exponential wall below the
optimum, nearly linear above it), and on the bundled launch plain :class:`optimistix.BFGS`
from the start at one third of the reference levels stalled (100 steps, log posterior 17327
against 21888, gradient norm 1e4), while the trust region converges from every start.  The
problem is also badly scaled as posed (the curvature in ``log accel_sigma`` is about
``2·3·n``, that of a prior-dominated bias walk ``1/ln(10)²``), so the optimiser works in
*whitened* coordinates ``u = u₀ + A y`` with ``A`` from the finite-difference Hessian at
``u₀`` (eigenvalues in absolute value, floored at the prior's curvature), and restarts every
:attr:`FitOptions.cycle_steps` steps with a new ``A`` at the point reached: far from the
optimum the quasi-Newton model learnt on the way can be poor enough to stall the trust
region (observed on a noisy-gyro bench record with the initial biases free, from the
builders' defaults).  A start stops when the gradient in its whitened coordinates falls
below :attr:`FitOptions.gtol` (about that many standard errors from the optimum); within a
cycle optimistix's Cauchy criterion may also end it early, the next cycle then goes on.
Near the optimum the trust region's ratio of actual to predicted decrease is round-off, so
the gradient test is the one that ends a fit.

**Several starts** (:attr:`FitOptions.start_factors`: the reference noise levels times 1, 3
and 1/3 by default) run as one ``jax.vmap`` of :func:`optimistix.minimise`.  Their results
are compared in standard errors at the best optimum (:attr:`BlockFit.agree`).

**Standard errors** (Laplace approximation): the inverse of the negative Hessian of the log
posterior at the optimum, in the unconstrained coordinates (natural logs of the standard
deviations), by central differences of the autodiff gradient along the whitened axes
(``2k`` gradient passes, no extra compilation; the tests compare it with second differences
of the values alone).  ``hessian="autodiff"`` uses :func:`jax.hessian` instead, whose
forward-over-reverse compilation takes 30 to 50 s.  A parameter is reported as identified
by the record when the likelihood alone (the Hessian less the prior's curvature) gives it a
standard error below :data:`IDENTIFIED_RATIO` times one decade (``ln 10``; for an initial
bias, times its prior σ); otherwise its value says more about the prior than the record.
Standard errors in SI units follow by the delta method, ``se(σ) = σ·se(log σ)``.

**The gradient in forward mode.** With at most :data:`FORWARD_MODE_MAX` unknowns the
gradient is ``k`` directional derivatives (:func:`jax.jvp`) carried through one filter pass,
the directions as the innermost, vectorised axis (:func:`jaxins._lanes.vmap_innermost`, as
the sampler's walkers): the primal filter runs once, the ``k`` tangents ride in the vector
lanes beside it, and nothing is stored for a backward pass.  On the bundled launch (2-core
AMD EPYC, float64, two runs) it compiles in 7.3-8.6 s of CPU against reverse mode's
11.1-13.1 s (attitude) and 4.1-4.4 s against 7.0-8.0 s (translation), and evaluates as fast
(109-116 against 96-138 ms, 71-77 against 69-111 ms); the gradients agree to 3e-14
relative.  More unknowns (per-axis levels) use reverse mode, whose cost does not grow with
``k``.

**Compiling once.** The value-and-gradient of the log posterior is compiled once per block
(:class:`Evaluator`) and reached from inside optimistix's loop through
:func:`jax.pure_callback` under a :func:`jax.custom_jvp` whose tangent is the gradient's dot
product.  The same compiled function serves the Hessians and every start; the optimiser's own
compilation then holds no filter.  Evaluations of a batch (the starts, the Hessian's
columns) run on a thread pool, one per core.
"""

from __future__ import annotations

import dataclasses
import functools
import itertools
import math
import os
import threading
import time
import weakref
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

import equinox as eqx
import jax
import jax.numpy as jnp
import lineax as lx
import numpy as np
import optimistix as optx
from jaxtyping import Array, Float

from jaxins import ekf
from jaxins import noise_levels as nl
from jaxins import reconstruct as rc
from jaxins._aot import compiled
from jaxins._lanes import vmap_innermost
from jaxins._xla import walker_axis_compiled
from jaxins.precision import float64_enabled
from jaxins.reconstruct import ReconstructSettings
from jaxins.record import ImuRecord
from jaxins.tracking import TrackSettings
from tuning.likelihood import (
    BlockProblem,
    NisSummary,
    _log_posterior,
    attitude_problem,
    gated_updates,
    nis_summary,
    smoothed_attitude,
    translation_problem,
)
from tuning.parameters import ParameterSet, attitude_parameters, translation_parameters

__all__ = [
    "FORWARD_MODE_MAX",
    "IDENTIFIED_RATIO",
    "VALUE_AND_GRAD",
    "BlockFit",
    "Evaluator",
    "FitOptions",
    "StartResult",
    "TrustBFGS",
    "TuneResult",
    "TuneSettings",
    "TuneSetup",
    "autodiff_hessian",
    "finite_difference_gradient",
    "fit_block",
    "gradient_mode",
    "translation_block",
    "tune",
    "tune_setup",
]

#: a parameter counts as identified when its standard error from the likelihood alone is
#: below this fraction of a decade (ln 10), i.e. the
#: record pins a noise level to within a factor of about 1.8
IDENTIFIED_RATIO = 0.25


@dataclass(frozen=True)
class FitOptions:
    """Options of :func:`fit_block`.

    Attributes:
        start_factors: the starts: the reference noise levels (``kind="log"``) times each
            factor (initial biases start at their reference).
        max_steps: BFGS steps per start (each one value-and-gradient evaluation).
        cycle_steps: BFGS restarts after this many steps with coordinates whitened by the
            finite-difference Hessian at its current point (``k`` evaluations).
        rtol, atol: optimistix's Cauchy termination in the whitened coordinates (where one
            unit is about one standard error) and in the log posterior.
        gtol: also stop when the largest gradient component in the whitened coordinates
            is below this.
        fd_step: central-difference step of the Hessian, whitened units.
        hessian: ``"fd"`` (central differences of the gradient) or ``"autodiff"``
            (:func:`jax.hessian`, compiled separately).
        agree_tol: starts agree when their optima lie within this many standard errors of
            the best one in every coordinate and within ``agree_logpost`` of its log
            posterior (a flat direction, such as a ZUPT σ below what the record resolves,
            leaves the starts a fraction of a standard error apart; two modes are several
            standard errors and more than a unit of log posterior apart).
        bound_sd: hard bounds: the optimiser never evaluates the filter outside the box
            ``reference ± bound_sd·prior_sd`` (three decades either way for a one-decade
            prior), widened to twice the farthest start; a point outside scores ``-inf``
            and the trust region steps back.  An optimum on the
            box's edge is reported (:attr:`BlockFit.at_bound`).
        workers: threads for batched evaluations (default: the number of cores, at least
            the number of starts).
    """

    start_factors: tuple[float, ...] = (1.0, 3.0, 1.0 / 3.0)
    max_steps: int = 80
    cycle_steps: int = 12
    rtol: float = 1e-8
    atol: float = 1e-4
    gtol: float = 1e-2
    fd_step: float = 1e-3
    hessian: Literal["fd", "autodiff"] = "fd"
    agree_tol: float = 0.3
    agree_logpost: float = 0.05
    bound_sd: float = 3.0
    workers: int | None = None

    def __post_init__(self) -> None:
        if not self.start_factors or any(not (f > 0) for f in self.start_factors):
            raise ValueError("start_factors must be positive numbers")
        if self.hessian not in ("fd", "autodiff"):
            raise ValueError(f"hessian must be 'fd' or 'autodiff', got {self.hessian!r}")
        if self.max_steps < 1 or self.cycle_steps < 1:
            raise ValueError("max_steps and cycle_steps must be at least 1")
        if not (self.bound_sd > 0):
            raise ValueError("bound_sd must be positive")


#: blocks with at most this many unknowns get their gradient in forward mode (two 256-bit
#: or one 512-bit vector of float64 directions; the module docstring)
FORWARD_MODE_MAX = 8


def _directions(k: int) -> int:
    """The forward-mode directions computed for ``k`` unknowns: ``k``, or, in a process
    compiled for the walker axis (:func:`jaxins._xla.compile_for_walker_axis`), ``k`` rounded
    up to whole 256-bit vectors of float64, since its loops over the lanes are not unrolled
    and a remainder runs scalar (the attitude block's 3 directions and a zero one: 93 -> 57
    ms an evaluation on the bundled launch; unrolled, the padding costs 8 %)."""
    return -(-k // 4) * 4 if walker_axis_compiled() else k


def _forward_value_and_grad(
    u: Array, data, spec: tuple, directions: int | None = None
) -> tuple[Array, Array]:
    """``(log posterior, gradient)`` at ``u`` by forward mode, the ``k`` directions in the
    vector lanes, padded with zero ones to ``directions`` (:func:`_directions`; default
    none)."""

    def along(direction, u):
        return jax.jvp(lambda u: _log_posterior(u, data, spec), (u,), (direction,))

    k = u.shape[0]
    eye = jnp.eye(max(k, directions or k), k, dtype=u.dtype)
    values, grad = vmap_innermost(along, in_axes=(0, None))(eye, u)
    return values[0], grad[:k]


#: the log posterior's value and gradient, by mode (:func:`_compiled_value_and_grad`)
VALUE_AND_GRAD = {
    "forward": jax.jit(_forward_value_and_grad, static_argnames=("spec", "directions")),
    "reverse": jax.jit(jax.value_and_grad(_log_posterior), static_argnames="spec"),
}


def gradient_mode(k: int) -> Literal["forward", "reverse"]:
    """How the gradient of ``k`` unknowns is computed (the module docstring)."""
    return "forward" if k <= FORWARD_MODE_MAX else "reverse"


def _compiled_value_and_grad(problem: BlockProblem, mode: str | None = None):
    """The value-and-gradient of the log posterior compiled for this problem's static part and
    array shapes (kept for the process, so that problems of the same layout share it);
    ``mode`` forces ``"forward"`` or ``"reverse"`` (default :func:`gradient_mode`)."""
    k = problem.parameters.size
    mode = mode or gradient_mode(k)
    static = {"spec": problem.spec}
    if mode == "forward":  # part of the program's key: it depends on this process's options
        static["directions"] = _directions(k)
    return compiled(VALUE_AND_GRAD[mode], (jnp.zeros(k), problem.data), static)


class TrustBFGS(optx.AbstractBFGS):
    """BFGS with a classical trust region and dogleg steps, stopping also on a small
    gradient (see the module docstring)."""

    rtol: float
    atol: float
    gtol: float
    norm: Callable = optx.max_norm
    use_inverse: bool = False
    search: optx.AbstractSearch = optx.ClassicalTrustRegion()
    descent: optx.AbstractDescent = optx.DoglegDescent(
        linear_solver=lx.AutoLinearSolver(well_posed=False)
    )
    verbose: Callable = eqx.field(default=lambda **kwargs: None, static=True)

    def terminate(self, fn, y, args, options, state, tags):
        done, result = super().terminate(fn, y, args, options, state, tags)
        small = (self.norm(state.f_info.grad) < self.gtol) & jnp.invert(state.first_step)
        return done | small, result


class Evaluator:
    """The block's log posterior and its gradient (autodiff through the filter's scan),
    compiled once, with a count of evaluations and their times.

    Calls return ``(log_posterior, gradient)`` as a float and a NumPy array; a non-finite
    value (the filter failed at extreme parameters) comes back as ``-inf`` with a zero
    gradient, which the line search rejects.
    """

    def __init__(self, problem: BlockProblem, *, workers: int | None = None):
        self.problem = problem
        t0 = time.perf_counter()
        self._compiled = _compiled_value_and_grad(problem)
        self.compile_seconds = time.perf_counter() - t0
        self.evaluations = 0
        self.evaluation_seconds = 0.0
        self._lock = threading.Lock()
        self._cache: dict[bytes, tuple[float, np.ndarray]] = {}
        self._pool = ThreadPoolExecutor(max(1, workers or os.cpu_count() or 1))

    def close(self) -> None:
        self._pool.shutdown(wait=True)

    @property
    def seconds_per_evaluation(self) -> float:
        """Mean wall time of one value-and-gradient evaluation, s."""
        return self.evaluation_seconds / self.evaluations if self.evaluations else math.nan

    def __call__(self, u: Float[np.ndarray, " k"]) -> tuple[float, np.ndarray]:
        u = np.ascontiguousarray(u, dtype=np.float64)
        key = u.tobytes()
        with self._lock:
            hit = self._cache.get(key)
        if hit is not None:
            return hit[0], hit[1].copy()
        t0 = time.perf_counter()
        value, grad = self._compiled(jnp.asarray(u), self.problem.data)
        value, grad = float(value), np.asarray(grad, dtype=np.float64)
        seconds = time.perf_counter() - t0
        if not (math.isfinite(value) and np.all(np.isfinite(grad))):
            value, grad = -math.inf, np.zeros_like(u)
        with self._lock:
            self.evaluations += 1
            self.evaluation_seconds += seconds
            self._cache[key] = (value, grad)
        return value, grad.copy()

    def many(self, us: Float[np.ndarray, "b k"]) -> list[tuple[float, np.ndarray]]:
        """Evaluate each row of ``us``, spread over the thread pool (repeated rows once)."""
        us = np.asarray(us, dtype=np.float64)
        first: dict[bytes, int] = {}
        for i, u in enumerate(us):
            first.setdefault(u.tobytes(), i)
        rows = [us[i] for i in first.values()]
        results = [self(rows[0])] if len(rows) == 1 else list(self._pool.map(self, rows))
        found = dict(zip(first, results, strict=True))
        return [(value, grad.copy()) for value, grad in (found[u.tobytes()] for u in us)]


class _Objective:
    """A fit's objective for the compiled solve (:func:`_solve`): registered under
    ``token`` in :data:`_OBJECTIVES` for as long as the fit holds it.  The solve receives the
    token as an argument and its callback looks the objective up, so that one program serves
    every fit of the same shape."""

    __slots__ = ("__weakref__", "evaluator", "lower", "shift", "token", "upper")

    def __init__(self, evaluator: Evaluator, shift: float, lower, upper) -> None:
        self.evaluator, self.shift, self.lower, self.upper = evaluator, shift, lower, upper
        self.token = next(_TOKENS)
        _OBJECTIVES[self.token] = self


_OBJECTIVES: weakref.WeakValueDictionary[int, _Objective] = weakref.WeakValueDictionary()
_TOKENS = itertools.count()


def _host(y, u0, A, token):
    """``F`` and its gradient in ``y`` on the host (:func:`_objective`), rows of a batch at
    once (the starts of :func:`jax.vmap`)."""
    o = _OBJECTIVES[int(np.asarray(token).flat[0])]
    evaluator, shift, lower, upper = o.evaluator, o.shift, o.lower, o.upper
    k = lower.shape[0]
    y = np.asarray(y, dtype=np.float64)
    Y = y.reshape(-1, k)
    U0 = np.broadcast_to(np.asarray(u0, dtype=np.float64), y.shape).reshape(-1, k)
    As = np.broadcast_to(np.asarray(A, dtype=np.float64), (*y.shape, k)).reshape(-1, k, k)
    us = U0 + np.einsum("bij,bj->bi", As, Y)
    inside = np.all((us >= lower) & (us <= upper), axis=1)
    results = [(-math.inf, np.zeros(k))] * us.shape[0]
    if inside.any():
        for j, r in zip(np.flatnonzero(inside), evaluator.many(us[inside]), strict=True):
            results[j] = r
    f = np.array([shift - v for v, _ in results]).reshape(y.shape[:-1])
    g = np.stack([-(As[j].T @ r[1]) for j, r in enumerate(results)]).reshape(y.shape)
    return f, g


def _call(y, args):
    u0, A, token = args
    shapes = (jax.ShapeDtypeStruct((), y.dtype), jax.ShapeDtypeStruct(y.shape, y.dtype))
    return jax.pure_callback(_host, shapes, y, u0, A, token, vmap_method="broadcast_all")


@jax.custom_jvp
def _objective(y, args):
    """``F(y, (u0, A, token)) = -(log posterior(u0 + A y) - shift)`` for optimistix, through
    a callback to the objective registered under ``token`` (:data:`_OBJECTIVES`); ``+inf``
    outside the box ``[lower, upper]`` (no filter run there).

    ``u0`` (where the cycle starts) and ``A`` (its whitening) are constants of the
    optimisation: their tangents are ignored.
    """
    return _call(y, args)[0]


@_objective.defjvp
def _objective_jvp(primals, tangents):
    y, args = primals
    ty, _ = tangents
    f, g = _call(y, args)
    return f, jnp.sum(g * ty)


@functools.cache
def _solve(steps: int, rtol: float, atol: float, gtol: float) -> Callable:
    """One cycle of :class:`TrustBFGS` from each row of ``u0s`` in the coordinates whitened
    by ``As``, on the objective of ``token``: compiled once a process for each shape and
    these options, not once a fit (its tracing and compilation took about 0.8 s a block)."""
    solver = TrustBFGS(rtol=rtol, atol=atol, gtol=gtol)

    @jax.jit
    def run(u0s, As, token):
        def one(u0, A):
            y0 = jnp.zeros(u0s.shape[-1], u0s.dtype)
            sol = optx.minimise(
                _objective, solver, y0, args=(u0, A, token), max_steps=steps, throw=False
            )
            return sol.value, sol.stats["num_steps"]

        return jax.vmap(one)(u0s, As)

    return run


def _fd_hessians(
    evaluator: Evaluator,
    us: Float[np.ndarray, "b k"],
    As: Float[np.ndarray, "b k k"],
    step: float,
    *,
    central: bool,
) -> Float[np.ndarray, "b k k"]:
    """Hessians of the *negative* log posterior at each row of ``us``, from differences of
    its gradient along the columns of ``As[j]`` (``2k`` evaluations each, or ``k`` one-sided
    plus the point itself), all evaluated as one batch."""
    b, k = us.shape
    points = []
    for u, A in zip(us, As, strict=True):
        points += [u + step * A[:, i] for i in range(k)]
        points += [u - step * A[:, i] for i in range(k)] if central else [u]
    results = evaluator.many(np.stack(points))
    grads = np.stack([g for _, g in results]).reshape(b, -1, k)
    out = np.empty((b, k, k))
    for j, A in enumerate(As):
        lower = grads[j, k:] if central else np.broadcast_to(grads[j, k], (k, k))
        width = 2.0 * step if central else step
        # row i: -(∂grad/∂y_i) = H A e_i for the negative log posterior; in y it is Aᵀ H A
        dgrad = -(grads[j, :k] - lower) / width
        H_y = A.T @ dgrad.T
        H_y = 0.5 * (H_y + H_y.T)
        Ainv = np.linalg.inv(A)
        out[j] = Ainv.T @ H_y @ Ainv
    return out


_LOG_POSTERIOR = jax.jit(_log_posterior, static_argnums=2)


def autodiff_hessian(problem: BlockProblem, u: Float[Array, " k"]) -> Float[np.ndarray, "k k"]:
    """Hessian of the log posterior by :func:`jax.hessian` (forward over reverse through the
    filter's scan; compiled on each call, slow to compile)."""
    fn = jax.jit(jax.hessian(_log_posterior), static_argnums=2)
    return np.asarray(fn(jnp.asarray(u, dtype=float), problem.data, problem.spec))


def finite_difference_gradient(
    problem: BlockProblem, u: Float[Array, " k"], *, step: float = 1e-5
) -> Float[np.ndarray, " k"]:
    """Central-difference gradient of the log posterior (``2k`` filter passes), to check the
    autodiff gradient the optimiser uses."""
    u = np.asarray(u, dtype=float)
    eye = np.eye(u.shape[0])
    points = np.concatenate([u + step * eye, u - step * eye])
    values = np.array(
        [float(_LOG_POSTERIOR(jnp.asarray(x), problem.data, problem.spec)) for x in points]
    )
    k = u.shape[0]
    return (values[:k] - values[k:]) / (2.0 * step)


def _whitening(H: np.ndarray, floor: float) -> np.ndarray:
    """``A`` with ``Aᵀ |H| A = I``: eigenvalues in absolute value, floored."""
    w, V = np.linalg.eigh(0.5 * (H + H.T))
    w = np.maximum(np.abs(w), floor)
    return V / np.sqrt(w)


class StartResult(NamedTuple):
    """One start of the fit: where it began and ended (unconstrained ``u``)."""

    u_start: np.ndarray
    u: np.ndarray
    log_posterior: float
    steps: int
    successful: bool


class BlockFit(NamedTuple):
    """The tuned parameters of one block.

    Attributes:
        block: ``"attitude"`` or ``"translation"``.
        parameters: the :class:`tuning.parameters.ParameterSet` fitted (references, priors).
        labels: one name per coordinate of ``u`` (``accel_sigma`` or ``accel_sigma[x]``).
        u: the optimum (natural logs of standard deviations, or linear values).
        values: SI value per label at the optimum.
        stderr_u: Laplace standard error per coordinate of ``u`` (of the natural log for
            noise levels).
        stderr: standard error in SI units (delta method for noise levels).
        covariance: the Laplace covariance of ``u``.
        identified: per label, whether the record constrains it (see
            :data:`IDENTIFIED_RATIO`).
        loglik_before, loglik_after: innovation log-likelihood at the reference values and
            at the optimum.
        log_posterior: at the optimum (log-likelihood plus log-prior).
        iterations: BFGS steps of the best start (one evaluation each).
        evaluations: value-and-gradient evaluations in all (starts, Hessians).
        grad_norm: Euclidean norm of the log posterior's gradient in ``u`` at the optimum.
        hessian_pd: whether the negative Hessian at the optimum is positive definite.
        at_bound: per label, whether the optimum lies on the edge of the box
            (:attr:`FitOptions.bound_sd`); its standard error then means little.
        starts: every start's result.
        agree: whether all starts reached the same optimum (see :class:`FitOptions`).
        seconds: wall time of the fit, compilation included, s.
        compile_seconds: of which compiling the value-and-gradient, s.
        seconds_per_evaluation: mean time of one likelihood-and-gradient evaluation, s.
        info: the problem's gating information.
    """

    block: str
    parameters: ParameterSet
    labels: tuple[str, ...]
    u: np.ndarray
    values: dict[str, float]
    stderr_u: dict[str, float]
    stderr: dict[str, float]
    covariance: np.ndarray
    identified: dict[str, bool]
    loglik_before: float
    loglik_after: float
    log_posterior: float
    iterations: int
    evaluations: int
    grad_norm: float
    hessian_pd: bool
    at_bound: dict[str, bool]
    starts: tuple[StartResult, ...]
    agree: bool
    seconds: float
    compile_seconds: float
    seconds_per_evaluation: float
    info: dict

    def file_values(self) -> dict[str, float | list[float]]:
        """Every level of the block at the optimum, for the params file (one number, or one
        per axis for a level tuned per axis; SI units)."""
        return self.parameters.file_values(self.u)

    def file_stderr(self) -> dict[str, float | list[float]]:
        """The free levels' standard errors in SI units (delta method), nested like
        :meth:`file_values`."""
        out: dict[str, list[float]] = {}
        for label in self.labels:
            out.setdefault(label.partition("[")[0], []).append(self.stderr[label])
        return {n: v[0] if len(v) == 1 else v for n, v in out.items()}


def _starts(parameters: ParameterSet, factors: Sequence[float]) -> np.ndarray:
    return np.stack([parameters.reference + math.log(f) for f in factors])


def fit_block(
    problem: BlockProblem,
    options: FitOptions | None = None,
    *,
    evaluator: Evaluator | None = None,
) -> BlockFit:
    """Maximise the block's log posterior over its free parameters (see the module
    docstring) and return the optimum with its Laplace standard errors."""
    opts = FitOptions() if options is None else options
    t0 = time.perf_counter()
    parameters = problem.parameters
    own = evaluator is None
    workers = opts.workers or max(os.cpu_count() or 1, len(opts.start_factors))
    ev = Evaluator(problem, workers=workers) if own else evaluator
    try:
        return _fit(problem, parameters, ev, opts, t0)
    finally:
        if own:
            ev.close()


def _fit(problem, parameters, ev, opts, t0) -> BlockFit:
    labels = parameters.labels
    k = parameters.size
    ref = parameters.reference
    prior_sd = parameters.prior_sd
    prior_lp = lambda u: float(parameters.log_prior(jnp.asarray(u)))  # noqa: E731
    if k == 0:
        lp, _ = ev(ref)
        return BlockFit(
            parameters.block, parameters, (), ref, {}, {}, {}, np.zeros((0, 0)), {},
            lp, lp, lp, 0, ev.evaluations, 0.0, True, {}, (), True,
            time.perf_counter() - t0, ev.compile_seconds, ev.seconds_per_evaluation,
            dict(problem.info),
        )  # fmt: skip
    lp_ref, _ = ev(ref)
    if not math.isfinite(lp_ref):
        raise ValueError(
            f"the {parameters.block} filter fails at the reference values; check the record"
        )
    starts = _starts(parameters, opts.start_factors)
    n = starts.shape[0]
    half = opts.bound_sd * np.where(np.isfinite(prior_sd), prior_sd, np.inf)
    # the box holds every start with room to spare, however narrow the prior
    half = np.maximum(half, 2.0 * np.max(np.abs(starts - ref), axis=0))
    lower, upper = ref - half, ref + half
    run = _solve(opts.cycle_steps, opts.rtol, opts.atol, opts.gtol)
    objective = _Objective(ev, lp_ref, lower, upper)  # registered while this fit runs
    token = jnp.asarray(objective.token)
    scale0 = np.diag(np.where(np.isfinite(prior_sd), prior_sd, 1.0))
    floor_prior = float(np.min(1.0 / np.square(prior_sd)))

    # cycles of BFGS, each in coordinates whitened by the Hessian where it starts
    us = starts.copy()
    steps = np.zeros(n, dtype=int)
    converged = np.zeros(n, dtype=bool)
    A_last = np.broadcast_to(scale0, (n, k, k)).copy()
    for _ in range(math.ceil(opts.max_steps / opts.cycle_steps)):
        todo = np.flatnonzero(~converged)
        # the unconverged starts repeated to all n rows: one compilation of `run` serves
        # every cycle (a repeated row costs no evaluation, Evaluator.many)
        rows = np.resize(todo, n)
        H = _fd_hessians(ev, us[rows], np.broadcast_to(scale0, (n, k, k)), 1e-4, central=False)
        As = np.stack(
            [_whitening(h, max(floor_prior, 1e-10 * float(np.max(np.abs(h))), 1e-12)) for h in H]
        )
        ys, taken = run(jnp.asarray(us[rows]), jnp.asarray(As), token)
        m = len(todo)
        A_last[todo] = As[:m]
        us[todo] = us[todo] + np.einsum("bij,bj->bi", As[:m], np.asarray(ys)[:m])
        steps[todo] += np.asarray(taken)[:m]
        for j, (_, grad), A in zip(todo, ev.many(us[todo]), As[:m], strict=True):
            converged[j] = bool(np.max(np.abs(A.T @ grad)) < opts.gtol)
        if converged.all():
            break
    finals = ev.many(us)
    lps = np.array([v for v, _ in finals])
    best = int(np.argmax(lps))
    u_best = us[best]
    lp_best, grad_best = finals[best]
    A = A_last[best]

    # Laplace covariance at the optimum
    if opts.hessian == "autodiff":
        Hneg = -autodiff_hessian(problem, u_best)
        Hneg = 0.5 * (Hneg + Hneg.T)
    else:
        Hneg = _fd_hessians(ev, u_best[None], A[None], opts.fd_step, central=True)[0]
    eig = np.linalg.eigvalsh(Hneg)
    pd = bool(np.all(eig > 0))
    covariance = np.linalg.inv(Hneg) if pd else np.linalg.pinv(np.abs(Hneg))
    se_u = np.sqrt(np.maximum(np.diag(covariance), 0.0))
    # what the likelihood alone says: its Hessian is the posterior's less the prior's
    # curvature; directions where it is not positive are not identified at all
    w, V = np.linalg.eigh(Hneg - np.diag(np.where(np.isfinite(prior_sd), prior_sd**-2.0, 0.0)))
    positive = w > 1e-12 * max(float(np.max(np.abs(w))), 1e-300)
    se_lik = np.sqrt((V[:, positive] ** 2) @ (1.0 / w[positive]))
    se_lik[np.any(np.abs(V[:, ~positive]) > 1e-6, axis=1)] = np.inf
    scale = math.log(10.0)

    distance = np.max(np.abs(us - u_best) / np.maximum(se_u, 1e-300), axis=1)
    agree = bool(np.all(distance < opts.agree_tol) and np.all(lp_best - lps < opts.agree_logpost))

    values_u = parameters.values(jnp.asarray(u_best))
    values, stderr, stderr_u, identified, at_bound = {}, {}, {}, {}, {}
    edge = (u_best <= lower + 1e-3 * half) | (u_best >= upper - 1e-3 * half)
    i = 0
    for p in parameters.free:
        v = np.asarray(values_u[p.name])
        for j in range(1 if not p.per_axis else v.size):
            label = labels[i]
            value = float(v[j])
            values[label] = value
            stderr_u[label] = float(se_u[i])
            stderr[label] = float(value * se_u[i])
            identified[label] = bool(se_lik[i] < IDENTIFIED_RATIO * scale)
            at_bound[label] = bool(edge[i])
            i += 1
    fit_starts = tuple(
        StartResult(starts[j], us[j], float(lps[j]), int(steps[j]), bool(converged[j]))
        for j in range(len(starts))
    )
    return BlockFit(
        block=parameters.block,
        parameters=parameters,
        labels=labels,
        u=u_best,
        values=values,
        stderr_u=stderr_u,
        stderr=stderr,
        covariance=covariance,
        identified=identified,
        loglik_before=lp_ref - prior_lp(ref),
        loglik_after=lp_best - prior_lp(u_best),
        log_posterior=lp_best,
        iterations=int(steps[best]),
        evaluations=ev.evaluations,
        grad_norm=float(np.linalg.norm(grad_best)),
        hessian_pd=pd,
        at_bound=at_bound,
        starts=fit_starts,
        agree=agree,
        seconds=time.perf_counter() - t0,
        compile_seconds=ev.compile_seconds,
        seconds_per_evaluation=ev.seconds_per_evaluation,
        info=dict(problem.info),
    )


# ------------------------------------------------------------------------------------------
# both blocks of a record


@dataclass(frozen=True)
class TuneSettings:
    """What :func:`tune` fits and how (SI units).

    Attributes:
        block: ``"attitude"``, ``"translation"`` or ``"both"`` (attitude first; the
            translation block's inputs then come from the tuned attitude).
        start: reference values of the levels the record measures (the white noises,
            :class:`jaxins.noise_levels.NoiseProperties.measured`): ``"allan"`` (their white
            noise at the rests, as the reconstruction measures them) or ``"defaults"`` (the
            declared defaults).
        model: the launch problem: events, priors, gates, states, the levels given
            (:class:`jaxins.reconstruct.ReconstructSettings`; the reconstruction with the
            same settings runs the model tuned here).
        free: per block, the names to estimate (None: :data:`tuning.parameters.DEFAULT_FREE`).
        per_axis: per block, names tuned per axis instead of tied.
        values: per block, reference values overriding ``start``'s (and ``model``'s).
        prior_sd: per block, prior standard deviations.
        allan_prior_sd: prior standard deviation (of the natural log) of the white-noise
            levels measured on the record, instead of one decade: the Allan variance at the
            shortest τ over thousands of samples at rest pins them to about 1 %, and 0.25
            leaves room for what it does not see.  Without it the gyro white noise, which a
            launch's likelihood does not identify (standard error of its log about 1.1),
            wanders off the measured value (on ``data/launch.csv`` to a third of it).
        nis: also compute the NIS consistency of each measurement at the optimum.
        fit: optimiser options.
    """

    block: Literal["attitude", "translation", "both"] = "both"
    start: Literal["allan", "defaults"] = "allan"
    model: ReconstructSettings = field(default_factory=ReconstructSettings)
    free: Mapping[str, Sequence[str] | None] = field(default_factory=dict)
    per_axis: Mapping[str, Sequence[str]] = field(default_factory=dict)
    values: Mapping[str, Mapping[str, float | Sequence[float]]] = field(default_factory=dict)
    prior_sd: Mapping[str, Mapping[str, float]] = field(default_factory=dict)
    allan_prior_sd: float = 0.25
    nis: bool = False
    fit: FitOptions = field(default_factory=FitOptions)

    def __post_init__(self) -> None:
        if self.block not in ("attitude", "translation", "both"):
            raise ValueError(f"block must be attitude, translation or both, got {self.block!r}")
        if self.start not in ("allan", "defaults"):
            raise ValueError(f"start must be 'allan' or 'defaults', got {self.start!r}")
        for what in ("free", "per_axis", "values", "prior_sd"):
            for key in getattr(self, what):
                if key not in ("attitude", "translation"):
                    raise ValueError(f"{what}: unknown block {key!r}")

    def reconstruct_settings(self) -> ReconstructSettings:
        """The model with the reference values in it: :attr:`values` over the model's given
        levels, and with ``start="defaults"`` the declared default of every level the record
        would measure and nobody gave."""
        given = {b: dict(getattr(self.model, b)) for b in nl.BLOCKS}
        for block, values in self.values.items():
            given[block].update(values)
        if self.start == "defaults":
            for e in nl.entries():
                if e.properties.measured and e.name not in given[e.block]:
                    given[e.block][e.name] = e.properties.default
        return dataclasses.replace(
            self.model, attitude=given["attitude"], translation=given["translation"]
        )


class TuneResult(NamedTuple):
    """Output of :func:`tune`.

    Attributes:
        attitude, translation: the blocks' fits (None for a block not tuned).
        nis: per block, the NIS summaries at the optimum (only with ``settings.nis``).
        rest_samples: samples at rest (gravity and zero-velocity updates).
        seconds: wall time, compilation included, s.
        settings: the settings used.
        problems: the blocks' likelihoods (``"attitude"`` always; ``"translation"`` when it
            was tuned, its inputs from the smoothed attitude at the attitude optimum), for
            sampling their posteriors (:mod:`tuning.posterior`).
        prepared: the problem they were built on (:func:`jaxins.reconstruct.prepare`; for
            a tracked record, :func:`jaxins.tracking.track_problem`'s, with no events).
        gated: with ``settings.nis``, per block and measurement, the updates the
            reconstruction's innovation gates would reject at the optimum
            (:func:`tuning.likelihood.gated_updates`; all 0: its log-likelihood is the
            tuned one).
        track: the track settings of a tracked record's model (None: the launch problem).
    """

    attitude: BlockFit | None
    translation: BlockFit | None
    nis: dict[str, list[NisSummary]] | None
    rest_samples: int
    seconds: float
    settings: TuneSettings
    problems: dict[str, BlockProblem]
    prepared: rc.Prepared
    gated: dict[str, dict[str, int]] | None = None
    track: TrackSettings | None = None

    @property
    def fits(self) -> tuple[BlockFit, ...]:
        return tuple(f for f in (self.attitude, self.translation) if f is not None)


class TuneSetup(NamedTuple):
    """What a record gives the fit before any filter runs (:func:`tune_setup`).

    Attributes:
        prepared: the launch problem (:func:`jaxins.reconstruct.prepare` of the record with
            :meth:`TuneSettings.reconstruct_settings`).
        attitude: the attitude block's likelihood.
        translation: the translation block's parameters (None when it is not tuned); its
            likelihood needs the attitude at the attitude block's values
            (:func:`translation_block`).
    """

    prepared: rc.Prepared
    attitude: BlockProblem
    translation: ParameterSet | None

    @property
    def rest(self) -> np.ndarray:
        """The samples at rest (zero-velocity updates)."""
        return np.asarray(self.prepared.inputs.rest)


def _references(prep: rc.Prepared, s: TuneSettings) -> tuple[dict, dict]:
    """Per block, the reference values (the levels the problem runs) and the prior
    standard deviations (:attr:`TuneSettings.allan_prior_sd` for levels measured on the
    record, the user's where given)."""
    levels = nl.levels_to_mapping(prep.levels)
    priors: dict[str, dict[str, float]] = {b: {} for b in nl.BLOCKS}
    for e in nl.entries():
        # a walk the rests raised keeps its wide prior: it is read at one averaging time
        if e.properties.measured and prep.level_sources[f"{e.block}.{e.name}"] == "record":
            priors[e.block][e.name] = s.allan_prior_sd
    for block in nl.BLOCKS:
        priors[block].update(s.prior_sd.get(block, {}))
    return levels, priors


def _require_noise(prep: rc.Prepared) -> None:
    """Refuse a reference measured on a channel that has no noise at the rests (every axis
    must change between consecutive samples there): its level would be the quantisation
    floor, not a measurement."""
    rest = np.asarray(prep.inputs.rest)
    pairs = rest[1:] & rest[:-1]
    if pairs.sum() < 20:
        return
    for what, x, option in (
        ("gyro", prep.inputs.gyro, "attitude.gyro_noise_density"),
        ("accelerometer", prep.inputs.accel, "attitude.accel_sigma"),
    ):
        if prep.level_sources[option] != "record":
            continue
        moves = np.any(np.diff(np.asarray(x), axis=0)[pairs] != 0, axis=0)
        if not moves.all():
            raise ValueError(
                f"the {what} reads the same value on consecutive samples throughout the rests "
                "(no noise at all), so its white-noise level cannot be measured from the "
                f"record: give one with --set {option}=VALUE, or use --start defaults"
            )


def _require_float64(record: ImuRecord) -> None:
    if not float64_enabled():
        # a launch's log-likelihood is of order 1e4 to 1e5: float32 resolves it to 0.01 or
        # worse, coarser than the optimiser's steps and the Hessian's differences
        raise ValueError(
            "tuning needs float64, and JAX runs in float32 here: call "
            "jaxins.enable_float64() before building any array"
        )
    if record.n < 20:
        raise ValueError("the record is too short to tune on (fewer than 20 samples)")


def _setup(prep: rc.Prepared, s: TuneSettings, *, unaided: str | None = None) -> TuneSetup:
    """The parameter sets and the attitude block's likelihood of a built problem.  A
    translation block asked for with neither depth nor rests is refused; ``unaided``: why
    the translation block is not aided enough to tune (then ``block="both"`` leaves it out
    and ``block="translation"`` is refused with it)."""
    _require_noise(prep)
    refs, priors = _references(prep, s)
    rest = bool(np.asarray(prep.inputs.rest).any())
    want_translation = s.block in ("translation", "both")
    if want_translation and unaided is not None:
        if s.block == "translation":
            raise ValueError(f"the translation block is not tuned here: {unaided}")
        want_translation = False
    if want_translation and not prep.has_depth and not rest:
        raise ValueError(
            "the translation block has nothing to fit: the record has no depth and no rest"
        )
    pa = attitude_parameters(
        accel_bias=prep.settings.accel_bias_states,
        free=s.free.get("attitude") if s.block != "translation" else (),
        per_axis=s.per_axis.get("attitude", ()),
        values=refs["attitude"],
        prior_sd=priors["attitude"],
    )
    # both parameter sets first, so that a bad name or value is refused before any fit
    pt = None
    if want_translation:
        pt = translation_parameters(
            depth=prep.has_depth,
            zupt=rest,
            free=s.free.get("translation"),
            per_axis=s.per_axis.get("translation", ()),
            values=refs["translation"],
            prior_sd=priors["translation"],
        )
    return TuneSetup(prep, attitude_problem(prep, pa), pt)


def tune_setup(record: ImuRecord, settings: TuneSettings | None = None) -> TuneSetup:
    """The launch problem, reference values, priors and the attitude block's likelihood of
    ``record``."""
    s = TuneSettings() if settings is None else settings
    _require_float64(record)
    return _setup(rc.prepare(record, s.reconstruct_settings()), s)


def track_setup(
    record: ImuRecord, track: TrackSettings | None = None, settings: TuneSettings | None = None
) -> TuneSetup:
    """:func:`tune_setup` for :func:`jaxins.tracking.track`'s model of any record: the problem
    of :func:`jaxins.tracking.track_problem` in its likelihood form (``independent=True``:
    gravity readings that the track counts as correlated taken once per correlation time,
    each with one reading's σ), the track's levels (its motion allowance) as the references
    and prior centres, a decade wide (the gyro's white noise, measured at the rests:
    ``settings.allan_prior_sd``).  ``settings.values`` replace them; ``settings.model``
    and ``settings.start`` (the launch problem's) do not apply.  ``block="both"`` tunes the
    translation block where the track reports a position (zero-velocity updates at most
    ``max_unaided_s`` apart) or depth updates aid it: elsewhere the open-loop block's
    likelihood would take the attitude's error for accelerometer noise.
    """
    from jaxins import outliers as outliers_mod
    from jaxins.tracking import track_problem

    s = TuneSettings() if settings is None else settings
    if s.start != "allan":
        raise ValueError(
            "--start defaults is for launches: a tracked record's references are its own "
            "levels and the track's motion allowance"
        )
    _require_float64(record)
    t = TrackSettings() if track is None else track
    if t.stances:
        # measured on x-io's walk: the gyro noise went to 0.10 rad/s/√Hz (460 times the
        # track's), the starts disagreed and the Hessian was not negative definite
        raise ValueError(
            "the stance model cannot be tuned: it reads every stance sample as gravity plus "
            "white noise, while the foot rolls through each stance, and the likelihood then "
            "follows those readings with a gyro noise hundreds of times too large; tune "
            "without --stances or give the levels with --set"
        )
    if t.velocity_bound is not None:
        raise ValueError(
            "the velocity bound cannot be tuned: it reads the velocity at every sample, "
            "correlated over the motion's time scale, and the likelihood would count each "
            "reading as independent; tune without it, and track with --velocity-bound and "
            "the levels tuned"
        )
    t = dataclasses.replace(
        t,
        attitude={**t.attitude, **s.values.get("attitude", {})},
        translation={**t.translation, **s.values.get("translation", {})},
    )
    built = track_problem(record, t, independent=True)
    if built.rest.any():
        # the gyro's white noise is measured at the rests (the track's value is a multiple
        # of it): its prior is as narrow as a launch's measured levels.  With a decade, the
        # likelihood of BROAD's fast translation trial took it to 80 times the track's value
        # to follow gravity readings disturbed by the motion
        narrow = {"gyro_noise_density": s.allan_prior_sd, **s.prior_sd.get("attitude", {})}
        s = dataclasses.replace(s, prior_sd={**s.prior_sd, "attitude": narrow})
    unaided = None
    # where the track reports no position, the open-loop translation block would fit its
    # levels to the attitude's error
    if not built.use_depth and not built.zupt:
        unaided = "the track uses no zero-velocity updates and no depth"
    elif not built.use_depth and built.unaided_s > t.max_unaided_s:
        unaided = (
            f"{built.unaided_s:.3g} s pass between zero-velocity updates (more than "
            f"{t.max_unaided_s:g} s, the track's limit for a position) and there is no depth"
        )
    none = outliers_mod.Outliers(imu={}, depth=np.zeros(0, int), record_t=built.record.t)
    prep = rc.Prepared(
        record=built.record,
        settings=built.model,
        events=None,
        problem=built.problem,
        has_depth=built.use_depth,
        outliers=none,
        consistency=(),
    )
    return _setup(prep, s, unaided=unaided)


def translation_block(
    setup: TuneSetup, u_attitude: Float[np.ndarray, " k"]
) -> tuple[BlockProblem, ekf.FilterResult]:
    """The translation block's likelihood, its inputs from the RTS-smoothed attitude at
    ``u_attitude``, and that attitude run (for its NIS)."""
    if setup.translation is None:
        raise ValueError("the setup has no translation block")
    states, P0, forward = smoothed_attitude(setup.attitude, u_attitude)
    problem = translation_problem(setup.prepared, setup.translation, states, P0)
    return problem, forward


def _compile_translation_ahead(setup: TuneSetup) -> None:
    """Compile the programs the translation block's fit runs (the attitude smoother and the
    translation likelihood's value and gradient), for their shapes, on the attitude's
    reference levels: they do not depend on the levels, and compiling them beside the
    attitude's fit, which leaves a core idle while it compiles and once its starts have
    converged but one, takes them off the critical path."""
    problem, _ = translation_block(setup, setup.attitude.parameters.reference)
    _compiled_value_and_grad(problem)


def tune(
    record: ImuRecord,
    settings: TuneSettings | None = None,
    *,
    track: TrackSettings | None = None,
    setup: TuneSetup | None = None,
) -> TuneResult:
    """Tune the noise levels of one or both filter blocks on ``record``.

    The attitude block is fitted first (or, for ``block="translation"``, run at its
    reference values); its RTS-smoothed states drive the translation block, which is then
    fitted.  See :mod:`tuning.likelihood` for what enters each likelihood.  The model is the
    launch problem (:func:`tune_setup`), or with ``track`` the model
    :func:`jaxins.tracking.track` runs with those settings (:func:`track_setup`): its result
    feeds ``jaxins track --params``.  ``setup``: that model already built (by
    :func:`tune_setup` or :func:`track_setup` with these settings).
    """
    s = TuneSettings() if settings is None else settings
    t0 = time.perf_counter()
    if setup is None:
        setup = tune_setup(record, s) if track is None else track_setup(record, track, s)
    problem_a, pt = setup.attitude, setup.translation
    fitted = s.block in ("attitude", "both")
    with ThreadPoolExecutor(1) as side:
        ahead = None
        if pt is not None and fitted:
            ahead = side.submit(_compile_translation_ahead, setup)
        fit_a = fit_block(problem_a, s.fit) if fitted else None
        if ahead is not None:
            ahead.result()
    u_a = fit_a.u if fit_a is not None else problem_a.parameters.reference
    fit_t, forward = None, None
    problems = {"attitude": problem_a}
    optimum = {"attitude": u_a}
    if pt is not None:
        problem_t, forward = translation_block(setup, u_a)
        fit_t = fit_block(problem_t, s.fit)
        problems["translation"] = problem_t
        optimum["translation"] = fit_t.u
    nis: dict[str, list[NisSummary]] | None = None
    gated: dict[str, dict[str, int]] | None = None
    if s.nis:
        nis, gated = {}, {}
        for name, problem in problems.items():
            run = forward if name == "attitude" else None
            nis[name] = nis_summary(problem, optimum[name], filtered=run)
            gated[name] = gated_updates(problem, optimum[name], filtered=run)
    return TuneResult(
        attitude=fit_a,
        translation=fit_t,
        nis=nis,
        rest_samples=int(setup.rest.sum()),
        seconds=time.perf_counter() - t0,
        settings=s,
        problems=problems,
        prepared=setup.prepared,
        gated=gated,
        track=track,
    )
