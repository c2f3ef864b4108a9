"""The instant of seabed impact from interval-mean accelerometer samples, without assuming the
shape of the soil's force.

At contact the soil's resistance adds an excess ``e(t)`` to the specific force along the
pile's long axis (m/s²).  How ``e`` builds up depends on the tip and the seabed: a jump at
contact (a blunt tip, a stiff mudline), a ramp (strength growing from a soft mudline), a jump
and a ramp, or a smooth rise while a conical tip embeds.  Each IMU sample is the mean of
``e`` over the interval that ends at its stamp, so the contact shows first as a partial
value, and one interval's mean cannot tell a jump from a fast ramp that started earlier:
what locates the onset inside that interval is the shape of ``e`` read from the samples
after it.

:func:`impact_onset` therefore fits, by least squares on the interval means over a window
around the rise, six onset models, all on a free straight-line trend of the fall and a free
tail ``k (u - T)_+`` once the rise is over (``u = t - τ``: the resistance keeps growing with
the embedment, the water drag falls with the speed):

* ``step``: ``J H(u)``;
* ``ramp``: ``A min(u / T, 1)``;
* ``step_ramp``: ``J H(u) + A min(u / T, 1)``;
* ``smooth``: ``A min(u / T, 1)^p``, ``p`` = 1.5, 2 or 3 (a cone's area rises as ``p = 2``);
* ``s_curve``: ``A`` times the smoothstep ``3x² - 2x³`` of ``x = min(u / T, 1)``;
* ``ramp_quadratic``: ``A x + B x²``, ``x = min(u / T, 1)``: the first two terms of any
  smooth rise from zero, e.g. an engaged area growing linearly while the strength grows with
  depth, or a cone's bearing plus the shaft friction that starts at contact.

``J, A, B >= 0``.  The onset ``τ`` (a grid of 1/100 sample, 400 points at most) and the rise
time ``T`` (a grid, refined twice) are nonlinear; the rest is linear.  ``T`` has a
log-uniform prior from one sample interval up: a rise faster than one interval leaves the
same means as a jump half its length later, and is reported as that jump.  The models have
equal prior odds and an Occam factor ``n^(-1/2)`` per amplitude.  The onset is the mode of
the posterior over ``τ`` (the likelihood integrated over ``T`` and ``p``, summed over the
models), its 1σ the spread of that posterior around the mode: what the data cannot tell
apart about the shape as well as the noise.  The search range is widened while that
posterior has not died out at its early end.  The likelihood uses the noise σ scaled up by
the best model's misfit (``ĉ = χ² / dof`` when above 1), so that a force of a shape none of
the models holds widens the σ instead of hiding behind it.

A unit whose samples are not interval means (values at the stamps, or a low-pass of the
signal: :class:`jaxins.sampling.SampleResponse`) has the models read through its response
instead, so that the onset is the signal's, not where the response's rise starts."""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from jaxtyping import ArrayLike, Float

from jaxins.sampling import SampleResponse

__all__ = ["ONSET_MODELS", "ImpactOnset", "OnsetProfile", "impact_onset", "onset_profile"]

#: the onset models of :func:`impact_onset`, simplest first
ONSET_MODELS = ("step", "ramp", "step_ramp", "smooth", "s_curve", "ramp_quadratic")


class ImpactOnset(NamedTuple):
    """What :func:`impact_onset` found (times in the clock of the ``t`` it was given, s).

    Attributes:
        time: the onset ``τ`` (the tip reaching the seabed).
        sigma: its 1σ, s: the spread of the posterior over the models and rise times.
        model: the onset model of largest posterior weight (one of :data:`ONSET_MODELS`).
        rise_time: its best ``T`` at the onset, s (0 for ``step``).
        misfit: ``ĉ``, the best model's χ² per degree of freedom (at least 1).
        model_times: the posterior mode of the onset under each model (NaN where it could
            not be fitted).
        model_weights: posterior weight of each model.
    """

    time: float
    sigma: float
    model: str
    rise_time: float
    misfit: float
    model_times: dict[str, float]
    model_weights: dict[str, float]


def _shape_integral(u: np.ndarray, rise: float, model: str, power: float) -> np.ndarray:
    """``∫_0^u s(v / T) dv`` of the shape ``s`` of ``model`` (``T`` = ``rise``; 0 for
    ``u <= 0``; ``s`` is 1 past ``T``): ``x^power`` (ramps and smooth rises) or the
    smoothstep ``3x² - 2x³`` (``s_curve``)."""
    x = np.clip(u / rise, 0.0, 1.0)
    after = np.maximum(u - rise, 0.0)
    if model == "s_curve":
        inside = x**3 - x**4 / 2.0
    else:
        inside = x ** (power + 1.0) / (power + 1.0)
    return rise * inside + after


class _Intervals(NamedTuple):
    """The window's intervals ``(a, b]`` seen from each onset of a chunk of the ``τ`` grid:
    ``ua = a - τ``, ``ub = b - τ`` (``(n_tau, n)``), their widths, and the means of the jump
    column ``H(u)``, which no rise time changes."""

    ua: np.ndarray
    ub: np.ndarray
    width: np.ndarray
    jump: np.ndarray


def _intervals(a: np.ndarray, b: np.ndarray, tau: np.ndarray) -> _Intervals:
    width = (b - a)[None, :]
    ua, ub = a[None, :] - tau[:, None], b[None, :] - tau[:, None]
    jump = (np.maximum(ub, 0.0) - np.maximum(ua, 0.0)) / width
    return _Intervals(ua, ub, width, jump)


def _means(iv: _Intervals, rise: float, model: str, power: float) -> np.ndarray:
    """Interval means of the tail, jump and shape columns for each ``τ`` of ``iv``.

    Returns ``(n_tau, n, 4)``: the tail ``(u - T)_+``, the jump ``H(u)``, the shape
    (``u = t - τ``, ``T`` = ``rise``; zeros for the shape of ``step``) and, for
    ``ramp_quadratic``, its second term ``min(u / T, 1)²`` (zeros otherwise).
    """

    def mean(g):
        return (g(iv.ub) - g(iv.ua)) / iv.width

    cols = [
        mean(lambda u: np.maximum(u - rise, 0.0) ** 2 / 2.0),
        iv.jump,
        np.zeros_like(iv.ua)
        if model == "step"
        else mean(lambda u: _shape_integral(u, rise, model, power)),
        mean(lambda u: _shape_integral(u, rise, "smooth", 2.0))
        if model == "ramp_quadratic"
        else np.zeros_like(iv.ua),
    ]
    return np.stack(cols, axis=-1)


def _fit(y: np.ndarray, trend: np.ndarray, cols: np.ndarray, use: list[int], signed: list[int]):
    """Least squares of ``y`` on ``[trend, cols[..., use]]`` for each ``τ`` (batched).

    ``signed``: positions in ``use`` whose coefficient must be >= 0 (else the RSS is inf).
    Returns the RSS per ``τ``.
    """
    n_tau = cols.shape[0]
    X = np.concatenate(
        [np.broadcast_to(trend, (n_tau, *trend.shape)), cols[..., use]], axis=-1
    )  # (n_tau, n, p)
    Xt = np.swapaxes(X, 1, 2)
    xtx = Xt @ X  # batched products: several times faster than the equivalent einsums
    xty = Xt @ y
    scale = np.sqrt(np.maximum(np.diagonal(xtx, axis1=1, axis2=2), 1e-300))
    a = xtx / scale[:, :, None] / scale[:, None, :]
    a = a + 1e-12 * np.eye(a.shape[-1])
    beta = np.linalg.solve(a, (xty / scale)[..., None])[..., 0] / scale
    resid = y[None, :] - (X @ beta[..., None])[..., 0]
    rss = np.sum(resid * resid, axis=1)
    if signed:
        ok = np.all(beta[:, [2 + s for s in signed]] >= 0.0, axis=1)
        rss = np.where(ok, rss, np.inf)
    return rss


_MODEL_COLUMNS = {
    # (columns of _means beyond the trend, positions among them that must be >= 0)
    "step": ([0, 1], [1]),
    "ramp": ([0, 2], [1]),
    "step_ramp": ([0, 1, 2], [1, 2]),
    "smooth": ([0, 2], [1]),
    "s_curve": ([0, 2], [1]),
    "ramp_quadratic": ([0, 2, 3], [1, 2]),
}
#: shape powers tried (equal prior weight): a ramp is linear, a smooth rise starts as a power
_POWERS = {
    "step": (1.0,),
    "ramp": (1.0,),
    "step_ramp": (1.0,),
    "smooth": (1.5, 2.0, 3.0),
    "s_curve": (1.0,),
    "ramp_quadratic": (1.0,),
}


def _n_params(model: str) -> int:
    """Fitted parameters of ``model``: trend (2), tail (1), onset time, its amplitudes and,
    but for ``step``, the rise time."""
    return 2 + 1 + 1 + len(_MODEL_COLUMNS[model][1]) + (model != "step")


def impact_onset(
    t: Float[ArrayLike, " n"],
    f: Float[ArrayLike, " n"],
    first_rise: int,
    *,
    noise_sigma: float,
    search_back: float | None = None,
    pre_window: float | None = None,
    post_window: float | None = None,
    earliest: int = 1,
    max_search_back: float = 0.64,
    signed: bool = True,
    response: SampleResponse | None = None,
) -> ImpactOnset:
    """Locate the impact onset before sample ``first_rise`` (see the module docstring).

    Args:
        t: sample stamps, s; sample ``i`` is the mean over ``(t[i-1], t[i]]``.
        f: specific force along the long axis, m/s² (any constant offset).
        first_rise: a sample whose interval lies after the onset began (the first of the
            sustained rise); the onset is searched in ``(t[first_rise] - search_back,
            t[first_rise]]``.
        noise_sigma: per-sample white-noise σ of ``f``, m/s².
        search_back: how far back of ``t[first_rise]`` the onset is first searched, s
            (default ``max(4 dt, 0.04 s)``; ``dt`` the median sample interval).  The range is
            doubled, up to ``max_search_back``, while the onset's posterior at its early end
            is above 1/1000 of its peak: a slow rise (a long cone, a soft mudline) starts
            well before it shows above the noise, and a range that cut its posterior short
            would report the onset late with too small a σ.
        pre_window: length of the trend window before the search range, s (default
            ``max(8 dt, 0.1 s)``).
        post_window: length of the window after ``t[first_rise]``, s (default
            ``max(8 dt, 0.06 s)``).
        earliest: the first sample the windows may use (e.g. a few after the release).
        max_search_back: the widest search range, s.
        signed: the rise's amplitudes must be positive (the soil's force grows); False lets
            them take any sign, for a rise that rings (a structure's vibration aliased into
            the samples) so much that no rising fit is left.
        response: what each sample is (:class:`jaxins.sampling.SampleResponse`; None: the
            interval mean): the onset models are fitted as the sensor would have read them.

    Returns:
        An :class:`ImpactOnset`, its time in the signal's clock (for a response other than
        the interval mean the filters' clock is :meth:`~jaxins.sampling.SampleResponse.
        clock_offset` later).

    Raises:
        ValueError: when no onset model fits at all.
    """
    t, f, dt, search_back, pre_window, post_window = _windows(
        t, f, search_back, pre_window, post_window
    )
    response = SampleResponse() if response is None else response
    t_first = t[max(earliest, 1) - 1]
    while True:
        fits = _tables(
            t,
            f,
            first_rise,
            dt,
            max(t[first_rise] - search_back, t_first),
            pre_window=pre_window,
            post_window=post_window,
            earliest=earliest,
            signed=signed,
            response=response,
        )
        onset, edge = _locate(fits, noise_sigma, response)
        if (
            edge <= _EDGE
            or search_back >= max_search_back
            or t[first_rise] - search_back <= t_first
        ):
            return onset
        search_back = min(2.0 * search_back, max_search_back)


#: the posterior density, relative to its peak, above which the early end of the search
#: range is taken to have cut the posterior short
_EDGE = 1e-3


def _windows(t, f, search_back, pre_window, post_window):
    """The arrays as floats, the median sample interval and the windows' defaults
    (:func:`impact_onset`)."""
    t = np.asarray(t, dtype=float)
    f = np.asarray(f, dtype=float)
    steps = np.diff(t)
    dt = float(np.median(steps[steps > 0]))
    search_back = max(4 * dt, 0.04) if search_back is None else search_back
    pre_window = max(8 * dt, 0.1) if pre_window is None else pre_window
    post_window = max(8 * dt, 0.06) if post_window is None else post_window
    return t, f, dt, search_back, pre_window, post_window


class OnsetProfile(NamedTuple):
    """What the samples say about each onset time, model by model (:func:`onset_profile`).

    Attributes:
        times: the onset grid ``τ``, s (1/100 sample, 400 points at most).
        rss: per model of :data:`ONSET_MODELS`, its least residual sum of squares over the
            rise times and shape powers at each ``τ``, (m/s²)²; inf where no fit with the
            model's positive amplitudes exists.
        n: the samples fitted.
    """

    times: np.ndarray
    rss: dict[str, np.ndarray]
    n: int


def onset_profile(
    t: Float[ArrayLike, " n"],
    f: Float[ArrayLike, " n"],
    first_rise: int,
    *,
    search_back: float | None = None,
    pre_window: float | None = None,
    post_window: float | None = None,
    earliest: int = 1,
    signed: bool = True,
    response: SampleResponse | None = None,
    min_rise: float = 0.0,
) -> OnsetProfile:
    """The onset models' profile over the onset time: the fits :func:`impact_onset` weighs,
    before any noise level or prior enters.

    Divided by the noise variance, ``rss[model]`` at ``τ`` is the squared distance, in noise
    σ, from the samples to the nearest rise of that model starting at ``τ``.  On samples
    without noise (a simulation) it says which onset times another shape of rise would read
    the same as the truth within the noise: what no estimator can tell apart.

    Args:
        t, f, first_rise, search_back, pre_window, post_window, earliest, signed, response:
            as :func:`impact_onset` (the range is not widened here).
        min_rise: the shortest rise time fitted, s (at least one sample interval, as in
            :func:`impact_onset`): a longer one restricts the models to rises that last at
            least that long (over an embedment of ``min_rise`` times the impact speed).

    Returns:
        An :class:`OnsetProfile`.
    """
    t, f, dt, search_back, pre_window, post_window = _windows(
        t, f, search_back, pre_window, post_window
    )
    t_lo = max(t[first_rise] - search_back, t[max(earliest, 1) - 1])
    taus, _, tables, n = _tables(
        t,
        f,
        first_rise,
        dt,
        t_lo,
        pre_window=pre_window,
        post_window=post_window,
        earliest=earliest,
        signed=signed,
        response=SampleResponse() if response is None else response,
        min_rise=min_rise,
    )
    rss = {
        model: np.min(
            np.stack([r for by_rise in by_power.values() for r in by_rise.values()]), axis=0
        )
        for model, by_power in tables.items()
    }
    return OnsetProfile(taus, rss, n)


class _Tables(NamedTuple):
    """The least-squares fits of every onset model over the search range's ``τ`` grid:
    ``rss[model][power][rise]`` is the RSS per ``τ`` (m²/s⁴; inf where an amplitude that must
    be positive is not), over ``n`` samples, with ``rises`` the coarse grid of rise times."""

    taus: np.ndarray
    rises: np.ndarray
    rss: dict[str, dict[float, dict[float, np.ndarray]]]
    n: int


def _tables(
    t: np.ndarray,
    f: np.ndarray,
    first_rise: int,
    dt: float,
    t_lo: float,
    *,
    pre_window: float,
    post_window: float,
    earliest: int,
    signed: bool,
    response: SampleResponse,
    min_rise: float = 0.0,
) -> _Tables:
    """Fit every onset model at every ``τ`` of ``(t_lo, t[first_rise]]`` and rise time (from
    one sample interval or ``min_rise``, whichever is longer)."""
    t_hi = t[first_rise]
    j_lo = max(int(np.searchsorted(t, t_lo - pre_window)), max(earliest, 1))
    j_hi = min(int(np.searchsorted(t, t_hi + post_window)), t.shape[0] - 1)
    idx = np.arange(j_lo, j_hi + 1)
    idx = idx[t[idx] > t[idx - 1]]  # a repeated stamp averages over no time
    a, b, y = t[idx - 1], t[idx], f[idx]
    mid = 0.5 * (a + b) - t_hi
    trend = np.stack([np.ones_like(mid), mid / max(pre_window, dt)], axis=-1)
    n = idx.shape[0]

    # the onset grid: 1/100 of a sample (at most 400 points) over the search range; rise
    # times log-spaced
    taus = np.arange(t_lo, t_hi + 1e-12, max(dt / 100.0, (t_hi - t_lo) / 400.0))
    shortest = max(dt, min_rise)
    rises = np.geomspace(shortest, max(0.3, 8 * dt, 2 * shortest), 20)
    # the models' means over these cells, weighted by K, are what the sensor read
    lo, hi, kernel = response.onset_weights(a, b, t_lo)
    chunks = [_intervals(lo, hi, c) for c in np.array_split(taus, max(1, taus.size // 200))]

    def read(cols: np.ndarray) -> np.ndarray:
        return cols if kernel is None else np.matmul(kernel, cols)

    # per model and shape power: the RSS over the τ grid for each rise time tried
    tables: dict[str, dict[float, dict[float, np.ndarray]]] = {}
    for model in ONSET_MODELS:
        use, positive = _MODEL_COLUMNS[model]
        positive = positive if signed else []
        tables[model] = {}
        for power in _POWERS[model]:
            table: dict[float, np.ndarray] = {}
            tables[model][power] = table

            def scan(grid, table=table, use=use, positive=positive, model=model, power=power):
                for rise in grid:
                    table[float(rise)] = np.concatenate(
                        [
                            _fit(y, trend, read(_means(iv, rise, model, power)), use, positive)
                            for iv in chunks
                        ]
                    )

            if model == "step":
                scan([0.0])
                continue
            # a coarse grid of rise times, then two finer ones around the best
            grid, ratio = rises, rises[1] / rises[0]
            for _ in range(3):
                scan(grid)
                best = min(table, key=lambda r, table=table: float(np.min(table[r])))
                if not np.isfinite(table[best]).any():
                    break
                grid = np.geomspace(max(best / ratio, shortest), best * ratio, 9)
                ratio = ratio ** (1.0 / 4.0)
    return _Tables(taus, rises, tables, n)


def _locate(
    fits: _Tables, noise_sigma: float, response: SampleResponse
) -> tuple[ImpactOnset, float]:
    """:func:`impact_onset` from the fits over its search range, and the posterior's
    density at the range's early end relative to its peak."""
    taus, rises, tables, n = fits
    sigma2 = max(noise_sigma, 1e-12) ** 2

    # the misfit of the best model scales the noise (quasi-likelihood)
    least = {
        m: min(float(np.min(rss)) for by_rise in tables[m].values() for rss in by_rise.values())
        for m in ONSET_MODELS
    }
    best_model = min(ONSET_MODELS, key=lambda m: least[m])
    if not math.isfinite(least[best_model]):
        raise ValueError("no onset model fits the rise at the impact")
    dof = max(n - _n_params(best_model), 1)
    misfit = max(1.0, least[best_model] / (sigma2 * dof))
    s2 = sigma2 * misfit

    # posterior of τ under each model: the likelihood integrated over log T (log-uniform
    # prior between dt and the grid's top), an Occam factor n^(-1/2) per amplitude
    log_range = math.log(rises[-1] / rises[0])
    log_post: dict[str, np.ndarray] = {}
    for model, by_power in tables.items():
        density = np.zeros_like(taus)
        for table in by_power.values():  # equal prior weight per power
            rise_grid = np.array(sorted(table))
            loglik = -0.5 * (np.stack([table[r] for r in rise_grid]) - least[best_model]) / s2
            if model == "step":
                density += np.exp(loglik[0])
            else:
                x = np.log(rise_grid)
                density += np.trapezoid(np.exp(loglik), x, axis=0) / log_range
        density /= len(by_power)
        amplitudes = len(_MODEL_COLUMNS[model][1])
        with np.errstate(divide="ignore"):
            log_post[model] = np.log(density) - 0.5 * amplitudes * math.log(n)
    peak = max(float(np.max(lp)) for lp in log_post.values())
    post = {m: np.exp(lp - peak) for m, lp in log_post.items()}
    evidence = {m: float(np.sum(p)) for m, p in post.items()}
    total = sum(evidence.values())
    weights = {m: e / total for m, e in evidence.items()}
    mixture = sum(post.values())
    k = int(np.argmax(mixture))
    if response.unresolved_steps:
        # read as values at the stamps, a jump anywhere before the first sample that shows it
        # reads the same, and so does a jump and a slope for any ramp: the mode sits at an
        # end of that spread, its mean does not
        k = int(np.argmin(np.abs(taus - np.sum(mixture * taus) / np.sum(mixture))))
    tau = float(taus[k])
    sigma = float(np.sqrt(np.sum(mixture * (taus - tau) ** 2) / np.sum(mixture)))
    chosen = max(ONSET_MODELS, key=lambda m: weights[m])
    times = {
        m: float(taus[int(np.argmax(p))]) if evidence[m] > 0 else math.nan for m, p in post.items()
    }
    rise, _ = min(
        ((r, float(rss[k])) for by_rise in tables[chosen].values() for r, rss in by_rise.items()),
        key=lambda item: item[1],
    )
    onset = ImpactOnset(
        time=tau,
        sigma=sigma,
        model=chosen,
        rise_time=rise,
        misfit=misfit,
        model_times=times,
        model_weights=weights,
    )
    return onset, float(mixture[0] / mixture[k])
