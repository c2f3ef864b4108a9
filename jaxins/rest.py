"""Detection of rest (stationary) intervals and stances from the IMU itself.

Two detectors, for two uses:

* :func:`detect_rest` works on the raw body-frame signals: a sample is at rest when, over a
  centred window, the gyro rate stays small and the specific force stays close to gravity in
  magnitude.  It needs no attitude, so it can pick the samples where the accelerometer reads
  gravity (the attitude block's updates) and the rest before release or before a walk.
* :func:`detect_stance` works on the navigation-frame acceleration (gravity removed, so it
  needs an attitude): the body is moving where ``|a_n|`` exceeds a threshold, and the
  moving flags are spread in time by a padding on each side; the stances are the rest.  This
  is the detector of x-io Technologies' foot-mounted gait tracker (``|a_n| > 3 m/s²``, 0.1 s
  of padding); it counts a foot's strides where the body-frame test, tuned for a still IMU,
  splits a stance in which the foot rolls or pivots.

A third test, :func:`wandering`, asks of a span whether its *mean* stayed put (used on the
hang before a launch's release, :func:`jaxins.events.detect_events`): a pile heaving on its
wire with the vessel (0.1 to 1 m at 5 to 15 s) keeps every sample of ``|f|`` within the
noise of one sample while its velocity swings by ``A 2π / T``, up to 0.8 m/s, which a
zero-velocity update would take for zero.

Used for zero-velocity updates (a pile hanging before release or resting after penetration,
a foot in stance).  Time windows are in seconds of time stamps, so jittered and repeated
stamps (``dt = 0``) are handled exactly.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from jaxtyping import Bool, Float, Int
from numpy.typing import ArrayLike

__all__ = [
    "RestSettings",
    "detect_rest",
    "detect_stance",
    "dilate",
    "drop_short",
    "intervals",
    "moving_periods",
    "navigation_acceleration",
    "noise_scaled_rest",
    "robust_noise",
    "wandering",
]

STANDARD_GRAVITY = 9.80665


def robust_noise(x: Float[ArrayLike, "n ..."], *, lag: int = 1) -> float:
    """Per-sample white-noise σ of ``x`` from its differences ``lag`` samples apart (first
    differences by default), ``1.4826 MAD / √2`` (the rest-noise estimator).

    The differences cancel slow motion and the median ignores the few steps at events, so
    over a record with motion in a minority of its samples this is the sensor's noise.  For
    an array with several columns the median over all of them is used.
    """
    x = np.asarray(x, dtype=float)
    d = (x[lag:] - x[:-lag]).ravel()
    if d.size == 0:
        return 0.0
    return float(1.4826 * np.median(np.abs(d - np.median(d))) / math.sqrt(2.0))


#: window lengths (s) over which :func:`wandering` compares the mean with the span's
WANDER_SCALES = (0.5, 1.0, 2.0, 4.0, 8.0)


class Wander(NamedTuple):
    """What :func:`wandering` found over a span.

    Attributes:
        flags: the samples inside a window whose mean departed (n,).
        deviation: the largest departure of a window's mean from the span's, in the units of
            ``x`` (0 where none was tested).
        window: the length of that window, s.
        threshold: the departure allowed for that window, in the units of ``x``.
    """

    flags: Bool[np.ndarray, " n"]
    deviation: float
    window: float
    threshold: float


def wandering(
    t: Float[ArrayLike, " n"],
    x: Float[ArrayLike, " n"],
    *,
    scales: tuple[float, ...] = WANDER_SCALES,
    k: float = 10.0,
    floor: float = 0.0,
    tau0: float = 0.1,
) -> Wander:
    """The samples of a span at rest per sample whose means over windows of ``scales``
    seconds depart from the span's mean by more than white noise allows.

    A body at rest has a constant signal; one moving slowly (a heave, a sway) keeps every
    sample within the noise while the means over seconds follow the motion.  For each window
    length ``W`` (up to half the span's length ``L``) the moving mean is compared
    with the span's mean; their difference has σ ``σ_W √(1 - W/L)`` for white noise, with
    ``σ_W = σ_0 √(τ0 / W)`` and ``σ_0`` the robust σ of the means over ``tau0`` (s, from the
    differences of such means ``tau0`` apart, at every offset), so that a sensor whose
    internal filter correlates neighbouring samples is not taken for moving.
    A window departing by more than ``max(k σ_W √(1 - W/L), floor)`` flags all its samples.

    Args:
        t: time stamps of the span, s (non-decreasing).
        x: the signal (for a rest, ``|f|`` in m/s², which no rotation changes).
        scales: window lengths, s.
        k: the departure allowed, in σ of white noise.  The largest departure of a still
            span's many overlapping windows is itself large: 3.1 to 5.6σ (median 3.3σ) over
            432 simulated rests of 20 to 40 s at 50-250 Hz, and up to 12σ on a real
            ADIS16405 at rest (its noise is above the white extrapolation: 1.35 times at
            1 s, 1.5 times at 8 s, and it wanders by 2-3 mg over a second now and then).
            With 10σ and a 1 mg floor one of its 500 spans of 20 s is flagged, and a heave
            of 0.07 m at 8 s or 0.16 m at 15 s is (a velocity of 0.05-0.07 m/s).
        floor: the smallest departure flagged, in ``x``'s units (a bias's drift).
        tau0: the averaging time of the noise estimate, s.
    """
    x = np.asarray(x, dtype=float)
    n = x.shape[0]
    t = _stamps(t, n)
    flags = np.zeros(n, dtype=bool)
    steps = np.diff(t)
    positive = steps[steps > 0]
    dt = float(np.median(positive)) if positive.size else 1.0
    m0 = max(round(tau0 / dt), 1)
    if n < max(4 * m0, 4):
        return Wander(flags, 0.0, 0.0, 0.0)
    level = x.mean()
    sums = np.concatenate([[0.0], np.cumsum(x - level)])
    # the σ of one tau0 mean: from the differences of means tau0 apart, at every offset
    sigma0 = robust_noise((sums[m0:] - sums[:-m0]) / m0, lag=m0)
    ratio, worst = 0.0, (0.0, 0.0, 0.0)  # the departure, window and threshold most over
    for w in scales:
        m = round(w / dt)
        if m < 2 or 2 * m > n:
            continue
        means = (sums[m:] - sums[:-m]) / m  # window [i, i + m)
        sigma = sigma0 * math.sqrt(m0 / m) * math.sqrt(max(1.0 - m / n, 0.0))
        allowed = max(k * sigma, floor)
        # every sample of a departing window [i, i + m)
        starts = np.zeros(n + 1, dtype=np.int64)
        over = np.flatnonzero(np.abs(means) > allowed)
        np.add.at(starts, over, 1)
        np.add.at(starts, over + m, -1)
        flags |= np.cumsum(starts[:-1]) > 0
        largest = float(np.max(np.abs(means)))
        if largest / allowed > ratio:
            ratio, worst = largest / allowed, (largest, m * dt, allowed)
    return Wander(flags, *worst)


@dataclass(frozen=True)
class RestSettings:
    """Thresholds of :func:`noise_scaled_rest` (documented defaults for any record).

    Attributes:
        gyro_threshold: largest ``|ω|`` at rest, rad/s; None: ``0.02 + 6 σ_ω`` with ``σ_ω``
            the gyro's per-sample noise (:func:`robust_noise`), so that a noisy gyro at rest
            is not taken for motion.
        accel_threshold: largest ``| |f| - g |`` at rest, m/s²; None: ``0.3 + 6 σ_f``.
        window: the thresholds must hold over this centred window, s.
        min_duration: shorter rests are ignored, s.
    """

    gyro_threshold: float | None = None
    accel_threshold: float | None = None
    window: float = 0.5
    min_duration: float = 2.0

    def __post_init__(self) -> None:
        for name in ("gyro_threshold", "accel_threshold"):
            value = getattr(self, name)
            if value is not None and not (math.isfinite(value) and value > 0):
                raise ValueError(f"the rest {name.replace('_', ' ')} must be positive, got {value}")
        if not (self.window > 0 and self.min_duration >= 0):
            raise ValueError("the rest window must be positive and the minimum duration >= 0")


def noise_scaled_rest(
    t: Float[ArrayLike, " n"],
    gyro: Float[ArrayLike, "n 3"],
    accel: Float[ArrayLike, "n 3"],
    *,
    g: float = STANDARD_GRAVITY,
    settings: RestSettings | None = None,
) -> Bool[np.ndarray, " n"]:
    """The samples at rest by :func:`detect_rest` with thresholds scaled to the sensor's own
    noise (:class:`RestSettings`): strict enough that only samples that are really still
    enter the zero-velocity updates, whatever the sensor."""
    s = RestSettings() if settings is None else settings
    gyro_threshold = s.gyro_threshold
    if gyro_threshold is None:
        gyro_threshold = 0.02 + 6.0 * max(robust_noise(np.asarray(gyro)[:, i]) for i in range(3))
    accel_threshold = s.accel_threshold
    if accel_threshold is None:
        accel_threshold = 0.3 + 6.0 * max(robust_noise(np.asarray(accel)[:, i]) for i in range(3))
    return detect_rest(
        t,
        gyro,
        accel,
        g=g,
        gyro_threshold=gyro_threshold,
        accel_threshold=accel_threshold,
        window=s.window,
        min_duration=s.min_duration,
    )


def _moving_max(x: np.ndarray, half_width: int) -> np.ndarray:
    """Maximum of ``x`` over a centred window of ``2 half_width + 1`` samples (edges clipped)."""
    if half_width <= 0:
        return x
    padded = np.pad(x, half_width, mode="edge")
    windows = np.lib.stride_tricks.sliding_window_view(padded, 2 * half_width + 1)
    return windows.max(axis=-1)


def _stamps(t: ArrayLike, n: int) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.shape != (n,):
        raise ValueError(f"t must have shape ({n},), got {t.shape}")
    if n > 1 and np.any(np.diff(t) < 0):
        raise ValueError("time stamps must be non-decreasing")
    return t


def dilate(
    t: Float[ArrayLike, " n"],
    mask: Bool[ArrayLike, " n"],
    *,
    before: float = 0.0,
    after: float = 0.0,
) -> Bool[np.ndarray, " n"]:
    """Spread the true samples of ``mask`` in time.

    Every true sample ``j`` also marks the samples up to ``before`` seconds earlier and
    ``after`` seconds later: sample ``i`` of the result is true when some true ``j`` has
    ``t[i] - after <= t[j] <= t[i] + before``.

    Args:
        t: time stamps, s, non-decreasing (repeated stamps allowed).
        mask: the flags to spread.
        before, after: how far to spread them, s (non-negative).
    """
    mask = np.asarray(mask, dtype=bool)
    t = _stamps(t, mask.shape[0])
    if before < 0 or after < 0:
        raise ValueError("before and after must be non-negative")
    counts = np.concatenate([[0], np.cumsum(mask)])
    # true samples j with t[i] - after <= t[j] <= t[i] + before
    lo = np.searchsorted(t, t - after, side="left")
    hi = np.searchsorted(t, t + before, side="right")
    return counts[hi] > counts[lo]


def drop_short(
    t: Float[ArrayLike, " n"], mask: Bool[ArrayLike, " n"], *, min_duration: float
) -> Bool[np.ndarray, " n"]:
    """``mask`` without its runs of true samples that last less than ``min_duration`` s
    (from the first to the last stamp of the run)."""
    mask = np.asarray(mask, dtype=bool).copy()
    t = _stamps(t, mask.shape[0])
    runs = np.asarray(intervals(mask), dtype=int).reshape(-1, 2)
    if min_duration <= 0 or runs.shape[0] == 0:
        return mask
    short = t[runs[:, 1] - 1] - t[runs[:, 0]] < min_duration
    run_id = np.cumsum(np.diff(np.concatenate([[0], mask.astype(np.int8)])) == 1) - 1
    return mask & ~short[np.clip(run_id, 0, None)]


def detect_rest(
    t: Float[ArrayLike, " n"],
    gyro: Float[ArrayLike, "n 3"],
    accel: Float[ArrayLike, "n 3"],
    *,
    g: float = STANDARD_GRAVITY,
    gyro_threshold: float = 0.2,
    accel_threshold: float = 0.5,
    window: float = 0.1,
    min_duration: float = 0.0,
) -> Bool[np.ndarray, " n"]:
    """Boolean mask of the samples at rest, from the body-frame signals alone.

    Args:
        t: time stamps, s.
        gyro: body rate, rad/s.
        accel: specific force, m/s².
        g: gravity, m/s².
        gyro_threshold: largest ``|ω|`` at rest, rad/s.
        accel_threshold: largest ``| |f| - g |`` at rest, m/s².
        window: the thresholds must hold over this centred window, s (its half-width in
            samples is ``window / 2`` over the median positive time step).
        min_duration: rest intervals shorter than this are discarded, s.
    """
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    positive = steps[steps > 0]
    nominal = float(np.median(positive)) if positive.size else 1.0
    half = round(0.5 * window / nominal)
    moving = (np.linalg.norm(np.asarray(gyro), axis=1) > gyro_threshold) | (
        np.abs(np.linalg.norm(np.asarray(accel), axis=1) - g) > accel_threshold
    )
    rest = ~(_moving_max(moving.astype(np.int8), half).astype(bool))
    return drop_short(t, rest, min_duration=min_duration)


def navigation_acceleration(
    q: Float[ArrayLike, "n 4"], accel: Float[ArrayLike, "n 3"], *, g: float = STANDARD_GRAVITY
) -> Float[np.ndarray, "n 3"]:
    """Kinematic acceleration in the navigation frame, ``a_n = R(q) f_b + g_n`` (m/s², z up).

    ``q`` is the body-to-navigation attitude at each sample (e.g. the attitude block's
    ``x_post[:, ATTITUDE_STATE.quaternion]``), ``accel`` the specific force in body axes
    (m/s²), ``g_n = [0, 0, -g]``.
    A body at rest reads ``f_b = R(q)ᵀ [0, 0, g]``, so ``a_n = 0``.
    """
    from jaxins import quaternion as quat  # JAX only here: rest detection needs none

    f_n = np.asarray(quat.rotate(np.asarray(q, dtype=float), np.asarray(accel, dtype=float)))
    return f_n - np.array([0.0, 0.0, g])


def detect_stance(
    t: Float[ArrayLike, " n"],
    accel_n: Float[ArrayLike, "n 3"],
    *,
    threshold: float = 3.0,
    padding: float | tuple[float, float] = 0.1,
    min_duration: float = 0.0,
) -> Bool[np.ndarray, " n"]:
    """Stance (zero-velocity) mask from the navigation-frame acceleration.

    A sample is *moving* where ``|a_n| > threshold`` (or ``a_n`` is not finite); each moving
    sample also marks the samples within ``padding`` of it, before and after; the stances are
    the samples left.  The padding trims the ends of each stance, where the foot is landing
    or already lifting while ``|a_n|`` is still small.  x-io's gait tracker uses 3 m/s² and
    0.1 s on both sides.

    Args:
        t: time stamps, s, non-decreasing (repeated stamps allowed).
        accel_n: kinematic acceleration in the navigation frame, m/s² (see
            :func:`navigation_acceleration`).
        threshold: largest ``|a_n|`` of a stance, m/s².
        padding: seconds of motion added before and after each moving sample; a pair
            ``(before, after)`` sets them apart (``before`` trims the end of the stance that
            precedes the motion, ``after`` the start of the stance that follows it).
        min_duration: stances shorter than this are discarded, s.
    """
    accel_n = np.asarray(accel_n, dtype=float)
    norm = np.linalg.norm(accel_n, axis=1)
    moving = ~(np.isfinite(norm) & (norm <= threshold))
    before, after = (padding, padding) if np.isscalar(padding) else padding
    stance = ~dilate(t, moving, before=float(before), after=float(after))
    return drop_short(t, stance, min_duration=min_duration)


def intervals(mask: Bool[ArrayLike, " n"]) -> list[tuple[int, int]]:
    """``[start, stop)`` index pairs of the runs of ``True`` in ``mask``."""
    mask = np.asarray(mask, dtype=bool)
    edges = np.diff(np.concatenate([[0], mask.astype(np.int8), [0]]))
    return list(
        zip(np.flatnonzero(edges == 1).tolist(), np.flatnonzero(edges == -1).tolist(), strict=True)
    )


def moving_periods(rest: Bool[ArrayLike, " n"]) -> Int[np.ndarray, "m 2"]:
    """``[start, stop)`` index pairs of the motions *between* rest intervals.

    The runs of ``~rest`` that have rest on both sides: for a walk that starts and ends at
    rest, one per stride of the instrumented foot.  Shape ``(m, 2)``.
    """
    rest = np.asarray(rest, dtype=bool)
    runs = np.asarray(intervals(~rest), dtype=int).reshape(-1, 2)
    inside = (runs[:, 0] > 0) & (runs[:, 1] < rest.shape[0])
    return runs[inside]
