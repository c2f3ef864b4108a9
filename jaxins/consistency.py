"""Physical consistency of a launch record: do its channels describe one and the same motion?

A unit or sign mistake (a gyro in °/s read as rad/s, a depth column negated or in feet, a
pressure in kPa read as Pa, time stamps in ms) leaves every channel plausible on its own, and
the filters then give a confident wrong answer.  Magnitudes alone cannot catch these (a calm
launch in °/s peaks under any rad/s limit), but the channels measure one motion twice, and
the two must agree:

* **gyro against gravity** (:data:`GRAVITY`): the attitude propagated by the gyros alone
  from the rest before release to the rest after the stop, started from the accelerometer's
  gravity direction there, must predict the gravity direction the accelerometer reads at
  the end.  The budget is the gyro bias (the rests' mean, whose two values differ by the
  bias drift), the gyro noise, and the tilt an unknown accelerometer bias shows at each
  rest; where a gyro axis clipped at its range, also the largest turn of the gravity
  direction that an unknown rotation about that axis can make (twice its angle from it).
* **accelerometer against the depth gauge** (:data:`DEPTH`): the vertical displacement
  integrated from the specific force (with that attitude) over the same interval must
  match the gauge's change of depth.  The budget is an accelerometer bias over the
  interval, the attitude error, and the gauge's noise.  The ratio of the two names the
  likely cause: −1 a negated column, 3.28 feet, 1e-3 … 1e-5 a pressure in kPa/dbar/bar
  read as Pa.
* **a possible fall** (:data:`SPEED`): the speed integrated through the fall must stay below
  what any body reaches in water (:data:`MAX_FALL_SPEED_M_S`); time stamps in ms give
  thousands of m/s.
* **the long axis against gravity** (:data:`MOUNTING`): a pile hangs from its head on the
  wire before release, near vertical, so the long axis the record is read with must be
  within :data:`MAX_HANGING_TILT_DEG` of the up direction the accelerometer reads there (at
  the rest before release, the second before the release, or, where no release was found,
  the record's longest rest).  A wrong ``--long-axis`` (the IMU mounted with another axis
  along the pile) or a reversed accelerometer fails it by 90° or 180°, and then no release
  is found at all; the sentence names the body axis nearest to up.  A static record (a bench
  test) is not checked.

:func:`check_launch` returns one :class:`Finding` per check that could run; a failed one
carries a sentence naming the likely cause and the option that fixes it.
:func:`jaxins.reconstruct.reconstruct` refuses a record with a failed check
(:class:`InconsistentRecordError`, exit 2 from the command line) unless told to accept it,
and then marks its result untrustworthy.
"""

from __future__ import annotations

import math
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array

from jaxins import attitude as att
from jaxins import clipping
from jaxins import quaternion as quat
from jaxins import rest as rest_mod
from jaxins._errors import RecordError
from jaxins.events import LaunchEvents
from jaxins.record import ImuRecord
from jaxins.strapdown import strapdown

__all__ = [
    "DEPTH",
    "GRAVITY",
    "MAX_FALL_SPEED_M_S",
    "MAX_HANGING_TILT_DEG",
    "MOUNTING",
    "SPEED",
    "Finding",
    "InconsistentRecordError",
    "check_launch",
    "check_rests",
    "require_consistent",
]

GRAVITY = "gyro against gravity"
DEPTH = "accelerometer against depth gauge"
SPEED = "fall speed"
MOUNTING = "long axis against gravity"

#: a pile hanging on its wire before release is within this of the vertical (its tilt there
#: is a few degrees; a wrong long axis reads 90° or 180°)
MAX_HANGING_TILT_DEG = 45.0

#: no pile falls through water faster than this (terminal speeds are 20–35 m/s); with
#: time stamps in ms the integrated speed is a thousand times the real one
MAX_FALL_SPEED_M_S = 100.0
#: an accelerometer bias the check must allow for (m/s², 1σ): 5 mg, the MEMS datasheet
#: range that the attitude block's prior also uses
ACCEL_BIAS_SIGMA = 0.005 * 9.80665
#: the gyro scale-factor error :func:`check_rests` allows for, of the angle turned through
#: between the rests (a MEMS unit's is 0.1 to 0.5 %)
GYRO_SCALE_ALLOWANCE = 0.01
#: :func:`check_rests`'s floor: a vehicle's cruise reads as a rest, its force off gravity by
#: the road's grade (a simulated drive's first and last "rests" read 5.4° apart)
MIN_REST_ANGLE_DEG = 15.0
#: a check fails beyond this many σ of its budget ...
K_SIGMA = 5.0
#: ... and never below these floors: a 5° gravity direction, 15 % of the fall's depth change
MIN_ANGLE_DEG = 5.0
MIN_DEPTH_FRACTION = 0.15

# ratios gauge/inertial that name a cause, with the sentence and the fix
_DEPTH_CAUSES = (
    (-1.0, "the depth column has the wrong sign (it must be positive down)", "negate it"),
    (1 / 0.3048, "the depth column looks to be in feet", "convert it to m"),
    (0.3048, "the depth column looks to be in m while the rest says feet", "check its unit"),
    (1e-3, "a pressure column looks to be in kPa", "read it with --pressure-units kPa"),
    (1e-4, "a pressure column looks to be in dbar", "read it with --pressure-units dbar"),
    (1e-5, "a pressure column looks to be in bar", "read it with --pressure-units bar"),
    (1e3, "the depth looks to be in mm, or a pressure in Pa read as kPa", "check its unit"),
    (1e2, "the depth looks to be in cm", "convert it to m"),
)


class InconsistentRecordError(RecordError):
    """The record's channels contradict each other (see :func:`check_launch`)."""


class Finding(NamedTuple):
    """The outcome of one check.

    Attributes:
        check: :data:`GRAVITY`, :data:`DEPTH`, :data:`SPEED` or :data:`MOUNTING`.
        passed: the channels agree within the budget.
        measured: the disagreement (deg, m, or m/s for the speed).
        allowed: the largest disagreement the budget allows, same unit.
        message: one sentence; for a failed check, the likely cause and the fix.
        doubt: for a check passed only within its floor, one sentence saying what the
            disagreement may mean for the answers (a ``note:``); else "".
    """

    check: str
    passed: bool
    measured: float
    allowed: float
    message: str
    doubt: str = ""


def check_launch(
    record: ImuRecord,
    events: LaunchEvents,
    *,
    g: float,
    gyro_clip: clipping.ClipLevels | None = None,
    long_axis: str | None = None,
) -> tuple[Finding, ...]:
    """Check that the gyro, the accelerometer and the depth gauge describe one launch.

    Args:
        record: the record (SI units, body axes).
        events: its events; the checks but :data:`MOUNTING` need both rests.
        g: gravity, m/s².
        gyro_clip: where the gyro clipped at its range (:func:`jaxins.clipping.clip_levels`),
            or None: nowhere.
        long_axis: the body axis the record is read with along the pile, tip to head; None
            leaves out :data:`MOUNTING`.

    Returns:
        One :class:`Finding` per check that could run: :data:`MOUNTING` unless the record is
        static, :data:`GRAVITY` and :data:`SPEED` with both rests, :data:`DEPTH` also needs
        gauge samples in both rests.
    """
    mounting = () if long_axis is None else _mounting(record, events, long_axis, g)
    if events.rest_before is None or events.rest_after is None:
        return mounting
    t = np.asarray(record.t, dtype=float)
    before, after = events.rest_masks(t)
    if before.sum() < 2 or after.sum() < 2:
        return ()
    k0, k1 = int(np.flatnonzero(before)[-1]), int(np.flatnonzero(after)[0])
    gyro, accel = np.asarray(record.gyro), np.asarray(record.accel)
    f0 = accel[before].mean(axis=0)
    bias0, bias1 = gyro[before].mean(axis=0), gyro[after].mean(axis=0)
    span = slice(k0, k1 + 1)
    with np.errstate(all="ignore"):
        path = strapdown(
            t[span],
            gyro[span],
            accel[span],
            q0=att.level_quaternion(f0),
            # the rest's |f| as gravity removes a vertical accelerometer bias
            g=float(np.linalg.norm(f0)),
            gyro_bias=0.5 * (bias0 + bias1),
        )
    duration = float(t[k1] - t[k0])
    n_rest = int(min(before.sum(), after.sum()))
    clipped = () if gyro_clip is None else gyro_clip.axes
    findings = [
        _gravity(
            np.asarray(_up_in_body(path.q[-1])),
            accel[after].mean(axis=0),
            bias0,
            bias1,
            events.gyro_noise,
            duration,
            path.q.shape[0] - 1,
            n_rest,
            clipped,
        )
    ]
    findings.append(_speed(path, duration))
    if record.depth is not None:
        depth = np.asarray(record.depth, dtype=float)
        have = np.isfinite(depth)
        if (before & have).any() and (after & have).any():
            gauge = float(depth[after & have].mean() - depth[before & have].mean())
            findings.append(_depth(path, gauge, duration, g))
    return (*mounting, *findings)


def check_rests(
    record: ImuRecord,
    rest: np.ndarray,
    gyro_noise: float,
    *,
    gyro_clip: clipping.ClipLevels | None = None,
) -> Finding | None:
    """:data:`GRAVITY` for any record (:func:`jaxins.track`): the gyros alone must carry the
    gravity direction from the end of the first rest to the start of the last, as for a
    launch, with a scale-factor error of :data:`GYRO_SCALE_ALLOWANCE` of the angle turned
    through allowed for, and never below :data:`MIN_REST_ANGLE_DEG`.  None where the record
    has fewer than two rests.  A gyro in rad/s read as °/s turns 57 times too little: on a
    hand-held record the predicted gravity direction stays put while the accelerometer's
    turns by tens of degrees.  NumPy only (no compilation per record length)."""
    runs = rest_mod.intervals(rest)
    if len(runs) < 2:
        return None
    (a0, b0), (a1, b1) = runs[0], runs[-1]
    t = np.asarray(record.t, dtype=float)
    gyro, accel = np.asarray(record.gyro, dtype=float), np.asarray(record.accel, dtype=float)
    bias0, bias1 = gyro[a0:b0].mean(axis=0), gyro[a1:b1].mean(axis=0)
    bias = 0.5 * (bias0 + bias1)
    rates = gyro[b0 : a1 + 1] - bias  # the samples from the first rest's last to the last's first
    steps = np.diff(t[b0 - 1 : a1 + 1])
    turned = float(np.sum(np.linalg.norm(rates, axis=1) * steps))
    # the body's turn from the first rest to the last: the product of each interval's
    # rotation (constant rate over it), multiplied pairwise
    q = quat.from_rotation_vector(rates * steps[:, None], xp=np)
    while q.shape[0] > 1:
        if q.shape[0] % 2:
            q = np.concatenate([q, [[1.0, 0.0, 0.0, 0.0]]])
        q = quat.multiply(q[0::2], q[1::2], xp=np)
    up0 = accel[a0:b0].mean(axis=0)
    # a direction fixed in the navigation frame, seen from the body after the turn
    up_pred = quat.rotate_inverse(q[0] / np.linalg.norm(q[0]), up0 / np.linalg.norm(up0), xp=np)
    return _gravity(
        up_pred,
        accel[a1:b1].mean(axis=0),
        bias0,
        bias1,
        gyro_noise,
        float(t[a1] - t[b0 - 1]),
        steps.size,
        int(min(b0 - a0, b1 - a1)),
        () if gyro_clip is None else gyro_clip.axes,
        turned=turned,
        start=f"the first rest (t = {t[b0 - 1]:.3g} s)",
        end=f"the last (t = {t[a1]:.3g} s)",
        min_angle=MIN_REST_ANGLE_DEG,
    )


def require_consistent(
    record: ImuRecord,
    events: LaunchEvents,
    *,
    g: float,
    accept: bool = False,
    gyro_clip: clipping.ClipLevels | None = None,
    long_axis: str | None = None,
) -> tuple[Finding, ...]:
    """:func:`check_launch`, raising :class:`InconsistentRecordError` (one sentence naming
    each failed check's likely cause and fix) unless ``accept``."""
    findings = check_launch(record, events, g=g, gyro_clip=gyro_clip, long_axis=long_axis)
    failed = [f.message.rstrip(".") for f in findings if not f.passed]
    if failed and not accept:
        raise InconsistentRecordError(
            "The record's channels contradict each other: "
            + "; and ".join(failed)
            + " (--accept-inconsistent runs it anyway, with the result marked not trustworthy)."
        )
    return findings


def _mounting(
    record: ImuRecord, events: LaunchEvents, long_axis: str, g: float
) -> tuple[Finding, ...]:
    if events.static:
        return ()
    t = np.asarray(record.t, dtype=float)
    accel = np.asarray(record.accel, dtype=float)
    before, _ = events.rest_masks(t)
    if before.any():
        rows, where = before, "at the rest before release"
    elif math.isfinite(events.release_time):
        rel = t - t[0]
        rows = (rel >= events.release_time - 1.0) & (rel < events.release_time)
        where = "over the second before release"
    else:
        quiet = rest_mod.detect_rest(t, record.gyro, accel, g=g)
        runs = rest_mod.intervals(quiet)
        if not runs:
            return ()
        a, b = max(runs, key=lambda r: r[1] - r[0])
        rows = np.zeros(t.size, dtype=bool)
        rows[a:b] = True
        where = (
            f"over the record's longest rest ({t[a] - t[0]:.4g} to {t[b - 1] - t[0]:.4g} s; no "
            "release was found)"
        )
    if rows.sum() < 2:
        return ()
    f = accel[rows].mean(axis=0)
    up = f / np.linalg.norm(f)
    e_long = quat.long_axis_matrix(long_axis)[:, 2]
    angle = math.degrees(math.acos(float(np.clip(up @ e_long, -1.0, 1.0))))
    passed = bool(angle <= MAX_HANGING_TILT_DEG)
    k = int(np.argmax(np.abs(up)))
    nearest = ("-" if up[k] < 0 else "") + "xyz"[k]
    if passed:
        message = (
            f"the long axis {long_axis} is {angle:.3g}° from the vertical {where}, as a pile "
            "hanging before release is."
        )
    else:
        flipped = nearest == ("-" + long_axis).replace("--", "")
        message = (
            f"the accelerometer reads gravity {angle:.3g}° from the long axis {long_axis} "
            f"{where}, where a pile hangs within {MAX_HANGING_TILT_DEG:g}° of the vertical, "
            f"and body {nearest} is the axis nearest to up: if the IMU is mounted with "
            f"{nearest} along the pile, tip to head, read it with --long-axis={nearest}"
            + (
                f"; if {long_axis} is, the accelerometer's signs are reversed (it must read "
                "+g up at rest)"
                if flipped
                else ""
            )
            + "."
        )
    return (Finding(MOUNTING, passed, angle, MAX_HANGING_TILT_DEG, message),)


@jax.jit
def _up_in_body(q: Array) -> Array:
    """``R(q)ᵀ e_z``, one compiled program (not a dozen operations compiled one by one)."""
    return quat.rotate_inverse(q, jnp.array([0.0, 0.0, 1.0], dtype=q.dtype))


def _gravity(
    up_pred: np.ndarray,
    f1,
    bias0,
    bias1,
    gyro_noise: float,
    duration: float,
    steps: int,
    n_rest: int,
    clipped: tuple[int, ...] = (),
    *,
    turned: float = 0.0,
    start: str = "the rest before release",
    end: str = "the rest after the stop",
    min_angle: float = MIN_ANGLE_DEG,
) -> Finding:
    """:data:`GRAVITY` from the up direction ``up_pred`` (body axes) that the gyros alone
    carry to the second of two rests over ``steps`` samples (``f1``: the mean specific force
    there); ``turned``: the angle the gyros turned through between them, rad, of which a
    scale-factor error of :data:`GYRO_SCALE_ALLOWANCE` is allowed for."""
    up_meas = f1 / np.linalg.norm(f1)
    angle = math.degrees(math.acos(float(np.clip(up_pred @ up_meas, -1.0, 1.0))))
    # a rotation about body axis e_i, unknown where that gyro clipped, turns a direction at
    # the angle β from ±e_i by up to 2β
    unknown = sum(2.0 * math.degrees(math.acos(min(abs(float(up_meas[i])), 1.0))) for i in clipped)
    # the bias used is the rests' mean: half their difference is its error (at least the
    # noise of a mean), times the time between; the gyro noise as an angle random walk;
    # an accelerometer bias tilts the gravity direction at each rest
    bias_error = max(0.5 * float(np.linalg.norm(bias1 - bias0)), gyro_noise / math.sqrt(n_rest))
    dt = duration / max(steps, 1)
    walk = gyro_noise * math.sqrt(duration * dt)
    sigma = math.degrees(
        math.hypot(bias_error * duration, walk, math.sqrt(2.0) * ACCEL_BIAS_SIGMA / 9.80665)
    )
    budget = K_SIGMA * sigma + unknown + math.degrees(GYRO_SCALE_ALLOWANCE * turned)
    allowed = max(min_angle + unknown, budget)
    passed = bool(angle <= allowed)
    doubt = ""
    if passed:
        message = (
            f"the gyros carry the gravity direction from {start} to {end} within {angle:.2g}° "
            f"of the accelerometer's (allowed {allowed:.2g}°)."
        )
        if angle > budget:
            doubt = (
                f"the gyros carry the gravity direction from {start} to {end} only within "
                f"{angle:.2g}° of the accelerometer's, more "
                f"than the sensors' errors explain ({budget:.2g}°; refused beyond "
                f"{allowed:.2g}°): a gyro scale error (its unit or full-scale range: rad/s "
                "read as °/s is 57 times too small) or an accelerometer bias above 5 mg would "
                "do it, and the final inclination, which the spin between the rests tells "
                "from the accelerometer's bias, may then be off by more than its σ"
            )
    else:
        message = (
            f"the gyros, integrated from {start} to {end}, "
            f"predict a gravity direction {angle:.3g}° from the one the accelerometer reads "
            f"there (the sensors' errors allow {allowed:.2g}°), so the gyro record is not in "
            "the unit it was read in, or not in the accelerometer's body axes: a gyro in "
            "degrees per second needs --gyro-units deg/s, one in rad/s must not have it (read "
            "as °/s it turns 57 times too little); check also that the gyro and accelerometer "
            "columns name the same axes."
        )
    return Finding(GRAVITY, passed, angle, allowed, message, doubt)


def _speed(path, duration: float) -> Finding:
    speed = float(np.max(np.linalg.norm(np.asarray(path.velocity_n), axis=1)))
    passed = bool(speed <= MAX_FALL_SPEED_M_S)
    if passed:
        message = f"the integrated fall speed peaks at {speed:.3g} m/s, a possible speed."
    else:
        message = (
            f"the specific force integrated over the {duration:.4g} s between the rests gives a "
            f"speed of {speed:.3g} m/s, faster than anything falls through water "
            f"({MAX_FALL_SPEED_M_S:g} m/s), so the time stamps cannot be seconds: if they are "
            "milliseconds read them with --time-units ms."
        )
    return Finding(SPEED, passed, speed, MAX_FALL_SPEED_M_S, message)


def _depth(path, gauge: float, duration: float, g: float) -> Finding:
    inertial = float(path.position[0, 2] - path.position[-1, 2])  # depth change, m
    # a residual accelerometer bias over the interval, and the vertical part of the gravity
    # direction's error, which the fall's time also integrates twice
    sigma = 0.5 * ACCEL_BIAS_SIGMA * duration**2
    allowed = max(K_SIGMA * sigma, MIN_DEPTH_FRACTION * abs(inertial), 1.0)
    difference = gauge - inertial
    passed = bool(abs(difference) <= allowed)
    if passed:
        message = (
            f"the depth gauge's change between the rests ({gauge:.4g} m) matches the "
            f"accelerometer's ({inertial:.4g} m) within {abs(difference):.2g} m."
        )
        return Finding(DEPTH, True, abs(difference), allowed, message)
    ratio = gauge / inertial if inertial else math.inf
    cause = next(
        (
            f"{text}: {fix}"
            for value, text, fix in _DEPTH_CAUSES
            if np.sign(ratio) == np.sign(value) and abs(math.log(abs(ratio / value))) < 0.15
        ),
        "check the depth column's unit and sign (m, positive down), or the pressure's unit, "
        "--rho and --p-atm",
    )
    message = (
        f"the depth gauge changes by {gauge:.4g} m between the rest before release and the "
        f"rest after the stop while the accelerometer integrates {inertial:.4g} m down (a "
        f"ratio of {ratio:.3g}; the sensors' errors allow {allowed:.2g} m): {cause}."
    )
    return Finding(DEPTH, False, abs(difference), allowed, message)
