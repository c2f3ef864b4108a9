"""Samples clipped at a sensor's range.

A sensor driven past its full scale reads its full-scale value, the same code sample after
sample, whatever the true value beyond it.  Noise seldom holds a channel's extreme value for
several samples in a row, so where the range is not given it is found from the data: an
axis clipped where its largest (or smallest) value is held for :data:`MIN_RUN` consecutive
samples and lies more than :data:`MIN_SIGMAS` noise σ (or quantisation steps) from zero (a
coarsely quantised channel at rest can repeat its top code, a few σ from zero; a clipped spin
or impact is thousands), and where the run is one the noise would not make: so long that
noise dithering the codes would hold one for it with a chance below :data:`CHANCE`, or
entered or left by a jump of more than :data:`MIN_JUMP_SIGMAS` σ (a force driven past the
range within a sample).  A slow swing's peak, its rate near zero, holds its top code for a
few samples often enough: a 3-sample run at −5 °/s on a ±250 °/s gyro, its neighbours 1σ
away, had been taken for a clip and its "shortfall" filled with 12,000 °/s.

What a clipped sample costs is for its reader to say: an accelerometer clipped through the
impact voids everything integrated through it (:func:`jaxins.reconstruct.results_from_summary`);
a gyro clipped on one axis leaves the rotation about that axis there unknown
(:class:`jaxins.attitude.AttitudeTheta`'s ``gyro_clip_low``/``gyro_clip_high``).
"""

from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np
from jaxtyping import ArrayLike, Bool, Float

from jaxins import rest as rest_mod

#: consecutive samples at an axis's extreme that make it clipped (range found from the data)
MIN_RUN = 3
#: and the noise σ (:func:`jaxins.rest.robust_noise`) that extreme must lie beyond
MIN_SIGMAS = 50.0
#: the chance below which noise holding one code for a whole run makes the run a clip
CHANCE = 1e-6
#: or the jump, in noise σ, by which the run is entered or left
MIN_JUMP_SIGMAS = 5.0


class ClipLevels(NamedTuple):
    """Per-axis values at which a sensor's channel was clipped.

    Attributes:
        low: the negative full scale per axis (the sensor's unit), ``-inf`` where the axis
            never clipped there.
        high: the positive full scale per axis, ``inf`` where it never clipped there.
    """

    low: Float[np.ndarray, " 3"]
    high: Float[np.ndarray, " 3"]

    @property
    def axes(self) -> tuple[int, ...]:
        """The axes that clipped, either way."""
        return tuple(int(i) for i in np.flatnonzero(np.isfinite(self.low) | np.isfinite(self.high)))

    def mask(self, x: Float[ArrayLike, "n 3"]) -> Bool[np.ndarray, "n 3"]:
        """The samples and axes of ``x`` at or beyond these levels."""
        x = np.asarray(x, dtype=float)
        return (x >= self.high) | (x <= self.low)


def clip_levels(
    x: Float[ArrayLike, "n 3"],
    *,
    full_scale: float | None = None,
    min_run: int = MIN_RUN,
    min_sigmas: float = MIN_SIGMAS,
) -> ClipLevels:
    """The levels at which each axis of ``x`` was clipped (:class:`ClipLevels`).

    With ``full_scale`` given (the sensor's unit), an axis is clipped where
    ``|x_i| >= full_scale`` (to 1e-9 relative).  Without it, each axis's largest and smallest
    finite values are its levels where held for ``min_run`` consecutive samples at more than
    ``min_sigmas`` times the axis's noise σ (:func:`jaxins.rest.robust_noise`) or its
    quantisation step from zero, in a run the noise would not make (the module docstring).
    NaN samples are ignored.
    """
    x = np.asarray(x, dtype=float)
    n_axes = x.shape[1]
    low = np.full(n_axes, -np.inf)
    high = np.full(n_axes, np.inf)
    if full_scale is not None:
        edge = full_scale * (1.0 - 1e-9)
        for axis in range(n_axes):
            col = x[:, axis]
            if np.any(col >= edge):
                high[axis] = edge
            if np.any(col <= -edge):
                low[axis] = -edge
        return ClipLevels(low, high)
    for axis in range(n_axes):
        col = x[:, axis]
        finite = col[np.isfinite(col)]
        if finite.size < min_run:
            continue
        steps = np.abs(np.diff(finite))
        lsb = float(steps[steps > 0].min()) if np.any(steps > 0) else 0.0
        # a channel quantised coarsely enough that most steps are 0 has a robust σ of 0
        sigma = max(rest_mod.robust_noise(finite), lsb)
        # the chance that noise of σ puts two samples of a slowly varying signal on one code
        repeat = min(0.5, lsb / (2.0 * math.sqrt(math.pi) * sigma)) if lsb > 0 else 0.5
        long_run = 1 + math.ceil(math.log(CHANCE) / math.log(repeat))
        for sign, out in ((1.0, high), (-1.0, low)):
            extreme = float(np.max(sign * finite))
            if extreme <= min_sigmas * sigma or extreme <= 0:
                continue
            at = sign * col >= extreme * (1.0 - 1e-9)
            for start, stop in rest_mod.intervals(at):
                if stop - start < min_run:
                    continue
                beside = sign * col[[i for i in (start - 1, stop) if 0 <= i < col.size]]
                jump = np.nanmax(extreme - beside, initial=0.0)
                if stop - start >= long_run or jump > MIN_JUMP_SIGMAS * sigma:
                    out[axis] = sign * extreme * (1.0 - 1e-9)
                    break
    return ClipLevels(low, high)


def clipped_samples(
    x: Float[ArrayLike, "n 3"], *, full_scale: float | None = None, min_run: int = MIN_RUN
) -> Bool[np.ndarray, " n"]:
    """Samples with any axis clipped (:func:`clip_levels`)."""
    levels = clip_levels(x, full_scale=full_scale, min_run=min_run)
    return levels.mask(x).any(axis=1)


def _carry(u: np.ndarray, w: np.ndarray, dt: np.ndarray) -> np.ndarray:
    """Body-frame vectors ``u`` (``(G, 3)``) after the rotations ``w dt`` (``(m, G, 3)``):
    the body turns by ``exp(w dt)`` each step, so a fixed navigation direction turns by
    ``exp(-w dt)`` in body axes (Rodrigues)."""
    for k in range(w.shape[0]):
        phi = -w[k] * dt[k]
        angle = np.linalg.norm(phi, axis=-1, keepdims=True)
        n = phi / np.where(angle > 0, angle, 1.0)
        c, s = np.cos(angle), np.sin(angle)
        u = u * c + np.cross(n, u) * s + n * np.sum(n * u, axis=-1, keepdims=True) * (1.0 - c)
    return u


def fill_shortfall(
    t: Float[ArrayLike, " n"],
    gyro: Float[ArrayLike, "n 3"],
    levels: ClipLevels,
    *,
    start: int,
    stop: int,
    up_start: Float[ArrayLike, " 3"],
    up_stop: Float[ArrayLike, " 3"],
    gyro_bias: Float[ArrayLike, " 3"],
    grid: int = 256,
) -> tuple[Float[np.ndarray, "n 3"], Float[np.ndarray, " 3"]]:
    """The gyro (rad/s) with each clipped axis's shortfall filled in, and that shortfall.

    A clipped reading is short of the true rate by an unknown amount of the clip's sign.
    Between two rests the gyros must carry the gravity direction read at the first
    (``up_start``, body axes, at sample ``start``) to the one read at the second
    (``up_stop``, at sample ``stop``), so the shortfall ``c_i`` (rad/s, the same over an
    axis's clipped samples) is the one that brings the one within the least angle of
    the other, searched over one turn of the rotation it adds (``0 ≤ c_i T_i < 2π``, with
    ``T_i`` the axis's clipped time: more turns end in about the same attitude) and up to the
    clip level itself (the true rate at most twice the range, as the attitude block's noise
    on a clipped axis assumes; a few clipped samples would otherwise take a whole turn in
    their few milliseconds) on a ``grid``, refined twice; several axes in turn, twice.  Only
    where the gravity direction is away from the axis does it tell ``c_i``; near it any value
    leaves the gravity where it is.  This sets where the attitude filter linearises; the
    rotation's σ comes from the clipped axis's noise (:class:`jaxins.attitude.AttitudeTheta`).
    Samples outside ``start``–``stop`` are not changed.
    """
    t = np.asarray(t, dtype=float)
    gyro = np.asarray(gyro, dtype=float)
    mask = levels.mask(gyro)
    mask[: start + 1] = False
    mask[stop + 1 :] = False
    shortfall = np.zeros(3)
    axes = [i for i in levels.axes if mask[:, i].any()]
    if not axes:
        return gyro.copy(), shortfall
    first = int(np.flatnonzero(mask.any(axis=1))[0])
    dt = np.diff(t)[start:stop]  # step k (sample k + 1) spans t[k] to t[k + 1]
    w = gyro[start + 1 : stop + 1] - np.asarray(gyro_bias, dtype=float)
    steps = mask[start + 1 : stop + 1]
    sign = np.sign(gyro[start + 1 : stop + 1])
    u0 = np.asarray(up_start, dtype=float)[None, :] / np.linalg.norm(up_start)
    target = np.asarray(up_stop, dtype=float) / np.linalg.norm(up_stop)
    lead = first - start - 1  # steps before the first clipped one do not depend on c
    u_first = _carry(u0, w[:lead, None, :], dt[:lead])

    def misfit(c: np.ndarray, i: int) -> np.ndarray:
        wc = np.broadcast_to(w[lead:, None, :], (w.shape[0] - lead, c.size, 3)).copy()
        add = (steps[lead:, i] * sign[lead:, i])[:, None] * c[None, :]
        wc[:, :, i] += add
        for j in axes:  # the other axes at their current shortfall
            if j != i:
                wc[:, :, j] += (steps[lead:, j] * sign[lead:, j] * shortfall[j])[:, None]
        u = _carry(np.repeat(u_first, c.size, axis=0), wc, dt[lead:])
        return np.arccos(np.clip(u @ target, -1.0, 1.0))

    for _ in range(2 if len(axes) > 1 else 1):
        for i in axes:
            level = max(abs(v) for v in (levels.low[i], levels.high[i]) if np.isfinite(v))
            span = min(2.0 * np.pi / float(np.sum(dt[steps[:, i]])), level)
            lo, hi = 0.0, span
            for _refine in range(3):
                c = np.linspace(lo, hi, grid if _refine == 0 else 33)
                best = c[int(np.argmin(misfit(c, i)))]
                width = (hi - lo) / (grid if _refine == 0 else 32)
                lo, hi = max(best - width, 0.0), best + width
            shortfall[i] = best
    filled = gyro.copy()
    filled[start + 1 : stop + 1] += steps * sign[:, :] * shortfall[None, :]
    return filled, shortfall
