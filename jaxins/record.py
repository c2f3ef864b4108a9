"""The in-memory IMU record shared by the reader, the simulator and the filters.

Units and frames:

* ``t``: time stamps, s, non-decreasing (repeated stamps allowed, see ``records.read_record``).
* ``gyro``: body angular rate in body axes, rad/s.
* ``accel``: specific force in body axes, m/s^2; an IMU at rest and level reads ``[0, 0, +g]``.
* ``depth``: m, positive down (``depth = -z``); NaN where the gauge gave no sample.
* ``temp``: °C, or ``None``.

Each IMU sample is the mean rate / specific force over the interval that *ends* at its time
stamp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

#: the body axes a pile's long axis (tip to head) can lie along
LONG_AXES = ("x", "y", "z", "-x", "-y", "-z")

__all__ = ["ALIGNMENT", "ImuRecord", "aligned"]


#: bytes to which :func:`aligned` aligns an array (what XLA on the CPU needs to read a NumPy
#: array in place rather than copy it)
ALIGNMENT = 64


def aligned(a: np.ndarray) -> np.ndarray:
    """``a`` itself where it is C-contiguous and starts on an :data:`ALIGNMENT`-byte
    boundary, else a copy that does: ``jax.device_put`` then shares its memory on the CPU
    instead of copying it, so that a long record is held once, not twice."""
    a = np.asarray(a)
    if a.flags.c_contiguous and a.ctypes.data % ALIGNMENT == 0:
        return a
    raw = np.empty(a.nbytes + ALIGNMENT, dtype=np.uint8)
    offset = -raw.ctypes.data % ALIGNMENT
    out = raw[offset : offset + a.nbytes].view(a.dtype).reshape(a.shape)
    out[...] = a
    return out


@dataclass(frozen=True)
class ImuRecord:
    """A validated IMU record (NumPy float64 arrays).

    ``t`` (s), ``gyro`` (rad/s) and ``accel`` (m/s², body axes) are required; ``depth`` (m,
    positive down), ``temp`` (°C) and ``mag`` (the magnetometer, µT, body axes, ``(n, 3)``)
    are optional, NaN where a slower channel has no sample.  ``warnings`` lists what the
    reader noticed but accepted (repeated stamps, gaps, ...), one sentence each.
    """

    t: np.ndarray
    gyro: np.ndarray
    accel: np.ndarray
    depth: np.ndarray | None = None
    temp: np.ndarray | None = None
    mag: np.ndarray | None = None
    source: str = ""
    warnings: tuple[str, ...] = field(default=())

    def __post_init__(self) -> None:
        for name in ("t", "gyro", "accel", "depth", "temp", "mag"):
            value = getattr(self, name)
            if value is not None:
                object.__setattr__(self, name, aligned(value))
        n = self.t.shape[0]
        if self.gyro.shape != (n, 3) or self.accel.shape != (n, 3):
            raise ValueError("gyro and accel must have shape (n, 3) matching t")
        for name in ("depth", "temp"):
            value = getattr(self, name)
            if value is not None and value.shape != (n,):
                raise ValueError(f"{name} must have shape (n,) matching t")
        if self.mag is not None and self.mag.shape != (n, 3):
            raise ValueError("mag must have shape (n, 3) matching t")

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.shape[0])

    @property
    def duration(self) -> float:
        """Time from the first to the last stamp, s."""
        return float(self.t[-1] - self.t[0]) if self.n else 0.0

    @property
    def dt(self) -> np.ndarray:
        """Per-step interval, s: ``dt[k] = t[k] - t[k-1]``, with ``dt[0]`` the median step."""
        steps = np.diff(self.t)
        first = np.median(steps[steps > 0]) if np.any(steps > 0) else 0.0
        return np.concatenate([[first], steps])

    @property
    def sample_rate(self) -> float:
        """Nominal sample rate, Hz (from the median positive step)."""
        steps = np.diff(self.t)
        positive = steps[steps > 0]
        return float(1.0 / np.median(positive)) if positive.size else float("nan")

    @property
    def depth_samples(self) -> int:
        """Number of finite depth samples (0 when there is no depth channel)."""
        return 0 if self.depth is None else int(np.isfinite(self.depth).sum())

    def window(self, start: float, end: float) -> ImuRecord:
        """The samples with ``start <= t - t[0] <= end`` (s from the first stamp), with a
        warning saying how many were left out on each side.

        Raises:
            ValueError: (one sentence) ``start >= end``, or fewer than 2 samples inside.
        """
        if not (math.isfinite(start) and math.isfinite(end) and start < end):
            raise ValueError(
                f"the interval must be T0:T1 with T0 < T1 (s from the record's first stamp), "
                f"got {start:g}:{end:g}"
            )
        rel = self.t - self.t[0]
        rows = (rel >= start) & (rel <= end)
        kept = int(rows.sum())
        if kept < 2:
            raise ValueError(
                f"the interval {start:g}:{end:g} s holds {kept} sample{'s' if kept != 1 else ''} "
                f"of the record, which spans 0 to {self.duration:.6g} s"
            )
        first, last = int(np.argmax(rows)), int(self.n - 1 - np.argmax(rows[::-1]))
        note = (
            f"only the interval {start:g} to {end:g} s of the record is used: {first} samples "
            f"before it and {self.n - 1 - last} after it are left out."
        )

        def cut(x: np.ndarray | None) -> np.ndarray | None:
            return None if x is None else x[first : last + 1].copy()

        return replace(
            self,
            t=cut(self.t),
            gyro=cut(self.gyro),
            accel=cut(self.accel),
            depth=cut(self.depth),
            mag=cut(self.mag),
            temp=cut(self.temp),
            warnings=(*self.warnings, note),
        )
