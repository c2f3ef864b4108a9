"""The noise a record shows at its rests: the white noise per sample of each channel and the
bias random walks, which set a reconstruction's noise levels and priors where none are given
(:func:`measure_noise`, used by :func:`jaxins.reconstruct.build_problem`).

All arrays are numpy (this runs once per record, before the filters): ``x`` is ``(n,)`` or
``(n, k)`` in the channel's own unit (rad/s, m/s², m), ``rows`` the samples at rest (bool,
``(n,)``), rates in Hz and averaging times in s.
"""

from __future__ import annotations

import math

import numpy as np
from jaxtyping import Bool, Float

from jaxins import rest as rest_mod

__all__ = [
    "NOISE_TAUS_S",
    "WALK_SIGNIFICANCE",
    "WALK_TAUS_S",
    "measure_noise",
    "rest_bias_walk",
    "rest_noise",
]


#: the averaging times (s) over which :func:`rest_noise` also measures the noise: a sensor's
#: own filter correlates neighbouring samples, and its noise over the fractions of a second
#: the filters integrate is then larger than consecutive samples show
NOISE_TAUS_S = (0.1, 0.5)


def _rest_avar(x: np.ndarray, rows: np.ndarray, m: int, *, detrend: bool) -> tuple[float, int]:
    """The Allan variance of ``x`` at ``m`` samples (overlapping estimator within each run of
    ``rows``, pooled over runs and columns; with ``detrend`` each run's mean slope removed),
    and how many independent pairs of ``m``-sample means the runs hold (NaN where none)."""
    total, count, independent = 0.0, 0, 0
    for a, b in rest_mod.intervals(rows):
        if b - a < 2 * m:
            continue
        c = np.concatenate([np.zeros((1, x.shape[1])), np.cumsum(x[a:b], axis=0)])
        means = (c[m:] - c[:-m]) / m
        d = means[m:] - means[:-m]
        total += float(np.sum(np.square(d - d.mean(axis=0) if detrend else d)))
        count += d.size
        independent += ((b - a) // m - 1) * x.shape[1]
    return (0.5 * total / count if count else math.nan), independent


def _allan_sigma(x: np.ndarray, rows: np.ndarray, m: int) -> float | None:
    """The per-sample σ of white noise with ``x``'s Allan variance at ``m`` samples (each
    rest's mean slope removed), or None where the rests hold fewer than 20 independent pairs
    of ``m``-sample means."""
    avar, independent = _rest_avar(x, rows, m, detrend=True)
    return math.sqrt(avar * m) if independent >= 20 else None


#: the averaging times (s) at which :func:`rest_bias_walk` may read a bias random walk: it
#: reads it at the longest the rests hold, where a walk stands out most from white noise
WALK_TAUS_S = (1.0, 2.0, 4.0, 8.0, 16.0, 32.0, 64.0)
#: how many standard errors of white noise's Allan variance the rests' must exceed it by
#: before :func:`rest_bias_walk` reads a walk (about one record of constant biases in 40 has
#: its walks raised)
WALK_SIGNIFICANCE = 2.0


def rest_bias_walk(
    x: Float[np.ndarray, "n k"],
    rows: Bool[np.ndarray, " n"],
    sigma: float,
    rate: float,
    *,
    taus: tuple[float, ...] = WALK_TAUS_S,
) -> float | None:
    """The bias random walk of ``x`` (its unit per √s) that the rests (``rows``) show above
    white noise of per-sample σ ``sigma``: 0 where they show none, None where they hold no
    averaging time of ``taus`` (s, at the sample ``rate``, Hz) with 20 independent pairs of
    means (pooled over the columns).

    At the longest such τ (m samples), a walk K adds ``K² τ / 3`` to white noise's Allan
    variance ``σ² / m`` (IEEE Std 952, the model of :mod:`jaxins.allan`), so
    ``K² = 3 (AVAR(τ) − σ² / m) / τ``.  It is read only where that excess is more than
    :data:`WALK_SIGNIFICANCE` standard errors of white noise's estimate (``σ² / m · √(2/ν)``
    over ν independent pairs): at short τ the estimate's spread is far larger than the
    walks that matter (a launch's rests of 4 s and 9 s, τ = 1 s: 1.3e-4 rad/s/√s for the
    paper's gyro, 13 times the declared walk).  The rests' slopes are kept: a bias that drifts
    (with temperature, say) is read as the walk it is over the rests.  On rests of 18 s and
    30 s at 100 Hz with the paper's accelerometer (0.0006 g/√Hz; τ = 4 s), white noise alone
    is read as a walk in 2.7 % of 300 draws, a walk of 2e-3 m/s²/√s in 47 % and one of 5e-3
    in all (median 4.95e-3); with rests of 60 s and 120 s (τ = 16 s) 0 %, 100 % and 100 %.
    """
    x = np.asarray(x, dtype=float).reshape(x.shape[0], -1)
    rows = np.asarray(rows, dtype=bool)
    for tau in sorted(taus, reverse=True):
        m = round(tau * rate)
        if m < 2:
            continue
        avar, independent = _rest_avar(x, rows, m, detrend=False)
        if independent < 20:
            continue
        excess = avar - sigma**2 / m
        if excess <= WALK_SIGNIFICANCE * sigma**2 / m * math.sqrt(2.0 / independent):
            return 0.0
        return math.sqrt(3.0 * excess / tau)
    return None


def rest_noise(
    x: np.ndarray,
    rows: np.ndarray,
    floor: float,
    *,
    rate: float | None = None,
    taus: tuple[float, ...] = NOISE_TAUS_S,
) -> float:
    """Per-sample white-noise σ of ``x`` (one or more columns), at least ``floor``.

    Over the rests (``rows``, when at least 20 pairs of consecutive samples are there) it is
    the standard deviation of the differences of consecutive samples over √2, which ignores
    a constant level and is efficient; with the sample ``rate`` (Hz) it is at least the σ
    whose white noise has the Allan variance measured over each averaging time of ``taus``
    (s, :data:`NOISE_TAUS_S`) that the rests hold (a unit that low-passes its signal, or has a
    hump in its spectrum, is noisier at the time scales the filters integrate over than
    from one sample to the next: the real ADIS16405 by up to 1.3 times for its gyros and 1.5
    to 1.8 times for its accelerometers at 0.5 s).  Otherwise the robust estimate of
    :func:`jaxins.rest.robust_noise` over the whole series.  Never below the quantisation
    step's σ (``lsb / √12``).
    """
    x = np.asarray(x, dtype=float).reshape(x.shape[0], -1)
    rows = np.asarray(rows, dtype=bool)
    pairs = rows[1:] & rows[:-1]
    d = np.diff(x, axis=0)
    if pairs.sum() >= 20:
        sigma = float(np.sqrt(np.mean(np.square(d[pairs] - d[pairs].mean(axis=0)))) / math.sqrt(2))
        for tau in taus if rate else ():
            m = round(tau * rate)
            s_m = _allan_sigma(x, rows, m) if m >= 2 else None
            sigma = sigma if s_m is None else max(sigma, s_m)
    else:
        sigma = rest_mod.robust_noise(x)
    steps = np.abs(d).ravel()
    steps = steps[steps > 0]
    lsb = float(steps.min()) if steps.size else 0.0
    return max(sigma, lsb / math.sqrt(12.0), floor)


def measure_noise(
    gyro: np.ndarray,
    accel: np.ndarray,
    depth: np.ndarray,
    rest: np.ndarray,
    *,
    rate: float | None = None,
    taus: tuple[float, ...] = NOISE_TAUS_S,
    walk_taus: tuple[float, ...] = WALK_TAUS_S,
) -> dict[str, float | None]:
    """The record's own noise at the rests, per channel: the white noise per sample,
    ``"gyro"`` (rad/s), ``"accel"`` (m/s²), ``"depth"`` (m; None with fewer than 10 gauge
    samples), which sets the levels and the priors (:func:`rest_noise`; with the IMU's sample
    ``rate``, Hz, its gyro and accelerometer also over the averaging times ``taus``, s); and
    with the ``rate`` the bias random walks ``"gyro_walk"`` (rad/s/√s) and ``"accel_walk"``
    (m/s²/√s) over the averaging times ``walk_taus`` (:func:`rest_bias_walk`; None where the
    rests are too short, or ``walk_taus`` is empty)."""
    finite = np.isfinite(depth)
    measured: dict[str, float | None] = {
        "gyro": rest_noise(gyro, rest, 1e-7, rate=rate, taus=taus),
        "accel": rest_noise(accel, rest, 1e-4, rate=rate, taus=taus),
        "depth": None,
    }
    for channel, x in (("gyro", gyro), ("accel", accel)):
        walk = None
        if rate and walk_taus:
            walk = rest_bias_walk(x, rest, measured[channel], rate, taus=walk_taus)
        measured[f"{channel}_walk"] = walk
    if np.count_nonzero(finite) >= 10:  # consecutive gauge samples, both at rest
        measured["depth"] = rest_noise(depth[finite], rest[finite], 1e-3)
    return measured
