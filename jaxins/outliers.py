"""Isolated absurd samples: found against their neighbours, excluded, and counted.

A record can hold a corrupt cell (a bit flip, a logger glitch, a truncated last line) that
is a valid number: one accelerometer value of 1e308, one depth of 15 m in a series near
1,520 m.  Left in, it moves the events and the filters (one cell can void the penetration),
and no magnitude check catches a value inside the range.  A sample is an **isolated
outlier** when

* it departs from the mean of its two neighbours by more than :data:`K_NOISE` robust noise
  σ of the channel's second differences, *and*
* by more than :data:`K_STEP` times the difference between those neighbours, so that a step
  (an impact: the neighbours differ by the jump), a kink (the depth at the stop) or a
  fast motion is never taken for one; *and*, for the IMU channels,
* by more than :data:`K_SPREAD` times the channel's 99.9th-percentile departure (leaving
  out a rare candidate, :data:`FEW`, and the neighbours it disturbs), so that the repeated
  sharp peaks of real motion (heel strikes of a walk) are kept.

Depth samples are judged among the gauge's own samples (the gauge may be slower than the
IMU); the first and last sample against the two nearest inside.  :func:`screen` returns what
it found; :func:`exclude` gives the record without them: an IMU outlier is replaced by the
mean of its neighbours for the integration and flagged so that no measurement update reads
it, a depth outlier becomes a missing sample.  Nothing is dropped silently: the caller
reports :attr:`Outliers.note`.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
from jaxtyping import Bool, Float

from jaxins.record import ImuRecord

__all__ = ["K_NOISE", "K_SPREAD", "K_STEP", "Outliers", "exclude", "screen"]

#: departure from the neighbours' mean, in robust σ of the second differences
K_NOISE = 50.0
#: departure as a multiple of the neighbours' own difference
K_STEP = 4.0
#: departure as a multiple of the channel's 99.9th-percentile departure (IMU channels)
K_SPREAD = 20.0
#: up to this fraction of the samples (at least 3), candidates are rare events, not motion
FEW = 1e-3
_CHANNELS = ("gx", "gy", "gz", "ax", "ay", "az")


def _isolated(x: np.ndarray, *, spread: bool) -> np.ndarray:
    """Indices of the isolated outliers of one series (finite values, one per sample)."""
    n = x.size
    if n < 5:
        return np.zeros(0, dtype=int)
    with np.errstate(all="ignore"):
        # neighbours: k-1 and k+1 inside; the two nearest on one side at the ends
        left = np.concatenate([[x[2]], x[:-2], [x[-3]]])
        right = np.concatenate([[x[1]], x[2:], [x[-2]]])
        centre = 0.5 * (left + right)
        centre[0] = 2 * x[1] - x[2]
        centre[-1] = 2 * x[-2] - x[-3]
        departure = np.abs(x - centre)
        step = np.abs(right - left)
        step[0], step[-1] = np.abs(x[1] - x[2]), np.abs(x[-2] - x[-3])
        finite = np.isfinite(departure)
        if finite.sum() < 5:
            return np.zeros(0, dtype=int)
        # robust σ; on a quantised series most departures are 0, so a higher quantile or
        # the quantisation step stands in
        median, p90 = np.percentile(departure[finite], [50, 90])
        positive = departure[finite & (departure > 0)]
        scale = 1.4826 * median if median > 0 else p90 / 1.2816
        if scale == 0 and positive.size:
            scale = float(positive.min())
        bad = (departure > K_NOISE * scale) & (departure > K_STEP * step)
        bad |= ~np.isfinite(departure) & np.isfinite(centre)
        if spread and bad.any():
            # the channel's spread, without the neighbours a candidate disturbs; a few
            # candidates are left out of it too, many (the peaks of a gait) are the motion
            near = np.roll(bad, 1) | np.roll(bad, -1)
            if bad.sum() <= max(3, FEW * n):
                near |= bad
            others = departure[finite & ~near]
            if others.size:
                bad &= ~np.isfinite(departure) | (
                    departure > K_SPREAD * np.percentile(others, 99.9)
                )
    return np.flatnonzero(bad & (scale > 0))


@dataclass(frozen=True)
class Outliers:
    """What :func:`screen` found.

    Attributes:
        imu: per IMU channel (``gx`` … ``az``), the sample indices of its outliers.
        depth: the sample indices of the depth outliers.
        record_t: the record's stamps (s), to name times.
    """

    imu: dict[str, np.ndarray]
    depth: np.ndarray
    record_t: np.ndarray

    @property
    def count(self) -> int:
        """Outlying values found, over all channels."""
        return sum(v.size for v in self.imu.values()) + self.depth.size

    @property
    def imu_samples(self) -> Bool[np.ndarray, " n"]:
        """Samples with at least one outlying IMU channel."""
        mask = np.zeros(self.record_t.size, dtype=bool)
        for rows in self.imu.values():
            mask[rows] = True
        return mask

    @property
    def note(self) -> str | None:
        """One sentence for the result's notes, or None when nothing was found."""
        if not self.count:
            return None
        t0 = float(self.record_t[0])
        parts = []
        for name, rows in (*self.imu.items(), ("depth", self.depth)):
            if rows.size:
                times = ", ".join(f"{self.record_t[k] - t0:.3f}" for k in rows[:3])
                more = f" and {rows.size - 3} more" if rows.size > 3 else ""
                parts.append(f"{rows.size} in {name} (t = {times}{more} s)")
        return (
            f"{self.count} isolated outlying sample value{'s' if self.count != 1 else ''} "
            f"({'; '.join(parts)}) departed from their neighbours far beyond the channel's "
            "noise and motion and were excluded: each IMU value was replaced by the mean of "
            "its neighbours for the integration and is read by no measurement update, each "
            "depth sample is treated as missing."
        )


def screen(record: ImuRecord) -> Outliers:
    """Find the isolated outliers of each IMU channel and of the depth samples."""
    imu = {}
    for j, name in enumerate(_CHANNELS):
        values = (record.gyro if j < 3 else record.accel)[:, j % 3]
        imu[name] = _isolated(np.asarray(values, dtype=float), spread=True)
    depth = np.zeros(0, dtype=int)
    if record.depth is not None:
        have = np.flatnonzero(np.isfinite(record.depth))
        depth = have[_isolated(np.asarray(record.depth, dtype=float)[have], spread=False)]
    return Outliers(imu=imu, depth=depth, record_t=np.asarray(record.t))


def _patched(values: Float[np.ndarray, " n"], rows: np.ndarray) -> np.ndarray:
    """``values`` with ``rows`` replaced by linear interpolation over the other samples."""
    keep = np.ones(values.size, dtype=bool)
    keep[rows] = False
    out = values.copy()
    index = np.arange(values.size)
    out[rows] = np.interp(index[rows], index[keep], values[keep])
    return out


def exclude(record: ImuRecord, outliers: Outliers) -> ImuRecord:
    """The record without its outliers (see the module docstring); unchanged when there are
    none."""
    if not outliers.count:
        return record
    gyro, accel = record.gyro.copy(), record.accel.copy()
    for j, name in enumerate(_CHANNELS):
        rows = outliers.imu[name]
        if rows.size:
            target = gyro if j < 3 else accel
            target[:, j % 3] = _patched(target[:, j % 3], rows)
    depth = record.depth
    if depth is not None and outliers.depth.size:
        depth = depth.copy()
        depth[outliers.depth] = np.nan
    return replace(record, gyro=gyro, accel=accel, depth=depth)
