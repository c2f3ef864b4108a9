"""Time stamps that scatter about a regular clock, and that clock.

A MEMS IMU samples on its own oscillator, so its samples are regular.  A logger that stamps
each sample when it arrives (a host's clock, a USB or serial link, a system timer that ticks
every 15.6 ms) scatters the stamps about that regular clock.  Read as they are, the stamps
move each sample's interval: the integration hardly notices (the steps telescope), but the
impact onset, fitted to the intervals the stamps bound, moves by the stamps' error, which no
σ holds (2 ms of jitter at 100–250 Hz: the impact time's z RMS 7.7; a 15.6 ms timer at 100
Hz: the penetration within its 2σ in 69 % of launches).

Two facts tell stamp noise from samples that really are irregular:

- stamps with an error about a regular clock stay within reach of it: their scatter about
  the clock is about the steps' own spread (white stamp noise: 1/√2 of it; stamps rounded to
  a coarse tick: a fraction of it), where samples taken at irregular instants wander from any
  regular clock as a random walk, by many times one step's spread over seconds;
- a logger that loses or repeats packets on an exact clock has every step a whole number of
  its nominal step (the x-io NGIMU walk: 0 to 5 steps of 2.5106 ms), and no more distinct
  samples than its clock has ticks.  Those stamps are right, and are kept.

:func:`stamp_clock` measures both and, where the stamps scatter, the regular clock of each
stretch between gaps: the sample index times the stretch's mean step plus a running mean
(over :data:`CLOCK_WINDOW_S`) of the stamps' departure from it, which keeps a clock's slow
drift and averages the scatter away.
"""

from __future__ import annotations

from itertools import pairwise
from typing import NamedTuple

import numpy as np
from jaxtyping import Bool, Float

__all__ = [
    "CLOCK_WINDOW_S",
    "JITTER_FRACTION",
    "STAMP_MODES",
    "StampClock",
    "stamp_clock",
]

#: how the reader takes the time stamps: ``auto`` reads them on their regular clock where
#: they scatter about one (:attr:`StampClock.jittered`), ``recorded`` as they are,
#: ``regular`` on the regular clock always
STAMP_MODES = ("auto", "recorded", "regular")

#: the scatter, as a fraction of the nominal step, below which stamps are taken as they are
JITTER_FRACTION = 0.02

#: the span of the running mean that gives the regular clock, s (at least 51 samples)
CLOCK_WINDOW_S = 10.0

#: steps within this fraction of a whole number of nominal steps are on the clock's grid
_GRID_TOLERANCE = 0.01


class StampClock(NamedTuple):
    """What :func:`stamp_clock` found in a record's stamps.

    Attributes:
        clock: the regular clock's stamps, s, one per sample.
        rate_hz: the regular clock's rate (the mean over the stretches between gaps), Hz.
        scatter_rms, scatter_max: RMS and largest |stamp − clock|, s.
        step_rms: RMS of the steps about their mean within the stretches, s.
        on_grid: fraction of the steps within 1 % of a whole number of the median positive
            step (1 for an exact clock that loses or repeats packets).
        crowded: True where there are more distinct samples than an exact clock of the
            median positive step has ticks over the record (stamps that bunch).
    """

    clock: Float[np.ndarray, " n"]
    rate_hz: float
    scatter_rms: float
    scatter_max: float
    step_rms: float
    on_grid: float
    crowded: bool

    @property
    def jittered(self) -> bool:
        """The stamps scatter about a regular clock: not an exact grid, a scatter above
        :data:`JITTER_FRACTION` of a step, and within √2 of the steps' spread (bounded, not
        the random walk of irregular sampling)."""
        off_grid = self.on_grid < 0.9 or self.crowded
        above = self.scatter_rms > JITTER_FRACTION / self.rate_hz
        return bool(off_grid and above and self.scatter_rms < np.sqrt(2.0) * self.step_rms)

    def describe(self) -> str:
        """One clause for a note: the scatter and the clock."""
        return (
            f"the time stamps scatter by {1e3 * self.scatter_rms:.3g} ms RMS (largest "
            f"{1e3 * self.scatter_max:.3g} ms) about a regular {self.rate_hz:.6g} Hz clock "
            "and stay within reach of it, as stamps taken when each sample arrives, or "
            "rounded to a coarse tick, do"
        )


def _stretches(t: np.ndarray, gap: float) -> list[slice]:
    breaks = np.flatnonzero(np.diff(t) > gap) + 1
    edges = [0, *breaks.tolist(), t.size]
    return [slice(a, b) for a, b in pairwise(edges) if b > a]


def _regular(t: np.ndarray, window: int) -> np.ndarray:
    """The regular clock of one stretch without gaps: index times the mean step plus a
    running mean of the stamps' departure from it (a straight line fitted at the ends)."""
    n = t.size
    if n < 3:
        return t.copy()
    k = np.arange(n, dtype=float)
    step = (t[-1] - t[0]) / (n - 1)
    d = t - t[0] - k * step
    if n <= window:
        return t[0] + k * step + np.polyval(np.polyfit(k, d, 1), k)
    half = window // 2
    c = np.cumsum(np.concatenate(([0.0], d)))
    mean = np.empty(n)
    mean[half : n - half] = (c[window:] - c[:-window]) / window
    head, tail = slice(0, window), slice(n - window, n)
    mean[:half] = np.polyval(np.polyfit(k[head], d[head], 1), k[:half])
    mean[n - half :] = np.polyval(np.polyfit(k[tail], d[tail], 1), k[n - half :])
    clock = t[0] + k * step + mean
    if np.all(np.diff(clock) > 0):
        return clock
    return t[0] + k * step + np.polyval(np.polyfit(k, d, 1), k)  # a wild stretch: one line


def stamp_clock(
    t: Float[np.ndarray, " n"],
    *,
    repeats: Bool[np.ndarray, " n"] | None = None,
    gap_factor: float = 5.0,
) -> StampClock:
    """Measure how a record's stamps scatter about a regular clock, and that clock.

    Args:
        t: time stamps, s, non-decreasing.
        repeats: True for a row that repeats the row before it exactly (the same stamp and
            values: a packet delivered twice), left out of the count of distinct samples.
        gap_factor: a step longer than this many typical steps (the median step over 16
            samples, or the median positive step where that is longer) ends a stretch; each
            stretch has its own clock (samples may be lost in a gap).

    Returns:
        A :class:`StampClock` (its ``clock`` is the regular clock whether or not the stamps
        are :attr:`~StampClock.jittered`).
    """
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    positive = steps[steps > 0]
    if t.size < 3 or positive.size == 0:
        return StampClock(t.copy(), float("nan"), 0.0, 0.0, 0.0, 1.0, False)
    nominal = float(np.median(positive))
    ticks = steps / nominal
    on_grid = float(np.mean(np.abs(ticks - np.round(ticks)) < _GRID_TOLERANCE))
    distinct = t.size - (0 if repeats is None else int(np.count_nonzero(repeats)))
    crowded = distinct > 1.02 * ((t[-1] - t[0]) / nominal + 1)

    # the step of stretches of 16 samples: steps within a burst, or a repeated stamp, are not
    # the clock's step
    m = min(16, t.size - 1)
    typical = float(np.median((t[m:] - t[:-m]) / m))
    clock = np.empty_like(t)
    rates, spread = [], []
    for part in _stretches(t, gap_factor * max(typical, nominal)):
        span = t[part]
        rate = (span.size - 1) / (span[-1] - span[0]) if span[-1] > span[0] else 0.0
        if rate > 0:
            rates.append(rate)
        clock[part] = _regular(span, max(51, 2 * round(0.5 * CLOCK_WINDOW_S * rate) + 1))
        s = np.diff(span)
        spread.append(np.sum((s - s.mean()) ** 2) if s.size else 0.0)
    scatter = t - clock
    return StampClock(
        clock=clock,
        rate_hz=float(np.mean(rates)) if rates else 1.0 / nominal,
        scatter_rms=float(np.sqrt(np.mean(scatter**2))),
        scatter_max=float(np.max(np.abs(scatter))),
        step_rms=float(np.sqrt(sum(spread) / steps.size)),
        on_grid=on_grid,
        crowded=bool(crowded),
    )
