"""Launch events found in the IMU record itself: rest before release, release, seabed impact,
stop, rest after.

Everything here works on the specific force along the pile's long axis, ``f_a = f_b · e_long``
(m/s², body axes; ``e_long`` is the body axis named by ``long_axis``), and on the gyro:

* **rest before release**: the record starts quiet (``f_a`` and the gyro within a few noise σ
  of their medians, ``|f|`` near ``g``);
* **release**: the end of the hanging rest, where ``f_a`` drops from about 1 g to about
  0.14 g (only buoyancy and the small drag hold the falling pile back);
* **impact**: the tip entering the soil; ``f_a`` rises from at most 1 g (falling, drag and
  buoyancy only) to 2 to 4 g, by a jump, a ramp, both or a smooth rise depending on the tip
  and the seabed: :func:`jaxins.impact.impact_onset` locates it without assuming which;
* **stop**: the start of the final rest, where the soil's deceleration ends abruptly;
* **rest after**: from the stop to the end of the record.

Each IMU sample is the mean over the interval that ends at its stamp, so a step (release,
stop) leaves one sample between the two levels; the fraction of that interval spent on each
side locates the step inside the interval.  Times are in s from the record's first stamp.

A record with no release, no impact or no final rest gives NaN for those times and a sentence
in :attr:`LaunchEvents.notes` saying why.  A record at rest throughout (a bench record) is
reported as ``static``.  Saturated accelerometer samples (clipped at the range) are counted.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial

import numpy as np
from jaxtyping import ArrayLike, Bool, Float

from jaxins import clipping, sampling
from jaxins import impact as impact_mod
from jaxins import quaternion as quat
from jaxins import rest as rest_mod
from jaxins.rest import robust_noise
from jaxins.sampling import SampleResponse

__all__ = [
    "LaunchEvents",
    "axial_specific_force",
    "detect_events",
]

STANDARD_GRAVITY = 9.80665


@dataclass(frozen=True)
class LaunchEvents:
    """What :func:`detect_events` found (times in s from the record's first stamp; NaN: not
    found).

    Attributes:
        release_time: end of the hanging rest.
        impact_time: the tip reaching the seabed.
        impact_time_sigma: its 1σ (s), noise and the ignorance of the soil force's shape
            (:func:`jaxins.impact.impact_onset`).
        impact_model: the onset model that located it (:data:`jaxins.impact.ONSET_MODELS`),
            None without an impact.
        stop_time: the start of the final rest.
        rest_before: ``(start, end)`` of the rest before release, or None.
        rest_after: ``(start, end)`` of the rest after the stop, or None.
        moving_hang: ``(start, end)`` of the hang before release where the pile moved (its
            mean ``|f|`` wandered, :func:`jaxins.rest.wandering`: heaving on the wire), from
            the record's start to the rest before release or to the release; or None.
        static: the whole record is at rest (a bench record): no launch in it.
        saturated: number of samples with an accelerometer axis clipped at its range.
        saturated_span: ``(first, last)`` time of those samples, or None.
        peak_specific_force: largest ``f_a`` between impact and stop (m/s²), NaN without an
            impact.
        accel_noise: robust per-sample σ of ``f_a`` (m/s²), from first differences.
        gyro_noise: robust per-sample σ of one gyro axis (rad/s), from first differences.
        notes: one sentence for each thing that could not be found, and why.
    """

    release_time: float
    impact_time: float
    impact_time_sigma: float
    impact_model: str | None
    stop_time: float
    rest_before: tuple[float, float] | None
    rest_after: tuple[float, float] | None
    moving_hang: tuple[float, float] | None
    static: bool
    saturated: int
    saturated_span: tuple[float, float] | None
    peak_specific_force: float
    accel_noise: float
    gyro_noise: float
    notes: tuple[str, ...]

    @property
    def fall_time(self) -> float:
        """``impact_time - release_time``, s (NaN when either is missing)."""
        return self.impact_time - self.release_time

    def rest_mask(self, t: Float[ArrayLike, " n"]) -> Bool[np.ndarray, " n"]:
        """Samples whose whole interval lies inside a rest (for zero-velocity updates).

        ``t`` are the record's stamps (any origin; the first one is the origin of the event
        times).  The sample whose interval contains the release or the stop is excluded.
        """
        before, after = self.rest_masks(t)
        return before | after

    def rest_masks(
        self, t: Float[ArrayLike, " n"]
    ) -> tuple[Bool[np.ndarray, " n"], Bool[np.ndarray, " n"]]:
        """The samples of :meth:`rest_mask` in the rest before release and in the rest after
        the stop, apart (all False where that rest was not found)."""
        t = np.asarray(t, dtype=float)
        rel = t - t[0]
        return _span_rows(rel, self.rest_before), _span_rows(rel, self.rest_after)

    def motion_mask(self, t: Float[ArrayLike, " n"]) -> Bool[np.ndarray, " n"]:
        """Samples whose interval overlaps the launch, from release (or the record's start)
        to the stop (or the record's end); all False for a static record."""
        t = np.asarray(t, dtype=float)
        rel = t - t[0]
        if self.static:
            return np.zeros(t.shape[0], dtype=bool)
        start = np.concatenate([[rel[0]], rel[:-1]])
        begin = self.release_time if math.isfinite(self.release_time) else -math.inf
        if self.rest_before is None and not math.isfinite(self.release_time):
            begin = -math.inf
        end = self.stop_time if math.isfinite(self.stop_time) else math.inf
        return (rel > begin) & (start < end)


def _span_rows(rel: np.ndarray, span: tuple[float, float] | None) -> Bool[np.ndarray, " n"]:
    """The samples whose whole interval ``(rel[k-1], rel[k]]`` lies in ``span`` (s from the
    first stamp); all False for None."""
    if span is None:
        return np.zeros(rel.shape[0], dtype=bool)
    start = np.concatenate([[rel[0]], rel[:-1]])
    return (start >= span[0] - 1e-12) & (rel <= span[1] + 1e-12)


def axial_specific_force(
    accel: Float[ArrayLike, "n 3"], long_axis: str = "z"
) -> Float[np.ndarray, " n"]:
    """Specific force along the pile's long axis, ``f_b · e_long`` (m/s²)."""
    e_long = quat.long_axis_matrix(long_axis)[:, 2]
    return np.asarray(accel, dtype=float) @ e_long


def _step_location(
    t: np.ndarray, f: np.ndarray, j: int, before: np.ndarray, after: np.ndarray
) -> float:
    """Time of a step between the levels ``before`` and ``after`` that lies in interval ``j``
    or ``j + 1`` (interval ``j`` is ``(t[j-1], t[j]]``).

    ``before``/``after`` give each level at samples ``j`` and ``j + 1``.  A sample that is the
    mean over an interval spent a fraction ``φ = (f - after) / (before - after)`` of it on the
    ``before`` level, so the step is at ``t[j-1] + Σ φ dt``.
    """
    idx = np.array([j, j + 1])
    phi = np.clip((f[idx] - after) / (before - after), 0.0, 1.0)
    dt = t[idx] - t[idx - 1]
    return float(t[j - 1] + np.sum(phi * dt))


def _rise_start(f: np.ndarray, k_up: int, first: int, n_base: int, threshold: float) -> int | None:
    """First sample of the rise that leads to ``f[k_up]``.

    Scanning forward from ``first``, each sample ``j`` is compared with the straight line
    fitted to the ``n_base`` samples ending two before it; the rise starts at the first ``j``
    from which every sample up to ``k_up`` exceeds that line by more than ``threshold``, the
    line fitting its window to within half the threshold (a falling pile's specific force
    changes slowly; the soil's resistance builds up within a few samples and keeps the force
    above the fall's trend).  Three samples in a row above it are not enough: a pile still
    accelerating after a long drop sways, its drag and its specific force waver by more than
    the threshold, and a waver seconds before the impact had been taken for its start (a
    penetration 69 m too long on a simulated launch); nor is a line fitted over a waver,
    which extrapolates the fall's trend wrongly.
    """
    j_min = first + n_base + 2
    if k_up - j_min < 1:
        return None
    js = np.arange(j_min, k_up + 1)
    # least-squares lines over the windows [j - 2 - n_base, j - 2), in local sample units
    x = np.arange(f.shape[0], dtype=float)
    c = {
        name: np.concatenate([[0.0], np.cumsum(v)])
        for name, v in (
            ("1", np.ones_like(x)), ("x", x), ("xx", x * x), ("f", f), ("xf", x * f), ("ff", f * f)
        )
    }  # fmt: skip
    hi, lo = js - 2, js - 2 - n_base
    s1, sx, sxx = (c[k][hi] - c[k][lo] for k in ("1", "x", "xx"))
    sf, sxf, sff = (c[k][hi] - c[k][lo] for k in ("f", "xf", "ff"))
    slope = (s1 * sxf - sx * sf) / (s1 * sxx - sx * sx)
    intercept = (sf - slope * sx) / s1
    # the line's RMS misfit: a window holding a waver gives no trend to extrapolate
    misfit = np.sqrt(np.maximum(sff - intercept * sf - slope * sxf, 0.0) / s1)
    ahead = np.arange(3)
    pred = intercept[:, None] + slope[:, None] * (js[:, None] + ahead)
    idx = np.minimum(js[:, None] + ahead, f.shape[0] - 1)
    sustained = np.all(f[idx] - pred > threshold, axis=1) & (misfit < 0.5 * threshold)
    for h in np.flatnonzero(sustained):
        rise = np.arange(js[h], k_up + 1)
        if np.all(f[rise] - (intercept[h] + slope[h] * rise) > threshold):
            return int(js[h])
    return k_up


def _quiet(
    f: np.ndarray,
    gyro: np.ndarray,
    f_ref: float,
    w_ref: np.ndarray,
    f_threshold: float,
    w_threshold: float,
) -> np.ndarray:
    return (np.abs(f - f_ref) <= f_threshold) & (
        np.linalg.norm(gyro - w_ref, axis=1) <= w_threshold
    )


#: the longest the soil's force takes from contact to the impact threshold, s: its onset
#: builds over the tip's length or a few diameters (1 to 4 m) at 20-35 m/s, a tenth of a
#: second; a second is ten times that.  Searched from the release instead, the rise of a
#: pile whose drag still grew at 25 Hz was found 2.7 to 4.9 s early (penetrations 57 to 94 m
#: too long, z 19 to 60)
MAX_RISE_S = 1.0
#: below this IMU rate (Hz) the impact onset's σ is known to be too small, and a note says
#: so: ``jaxins montecarlo 40 --seed 80 --rates 20,25,40`` held the penetration within 2σ
#: in 75 % of the 20-25 Hz launches (z up to 20: a fast ramp's onset, one or two samples
#: long, taken for a jump and ramp a sample later), ``--seed 81 --rates 30,35`` in 95-100 %
ONSET_RATE_HZ = 30.0
#: the smallest wander of the mean ``|f|`` at rest that :func:`detect_events` takes for motion,
#: in g: above a MEMS accelerometer's bias instability (0.22 mg on the ADIS16405 of
#: ``../shared/data/real/static``) and its drift over a minute's hang
WANDER_FLOOR_G = 1e-3


def _still_end(
    rel: np.ndarray, f_size: np.ndarray, hi: int, *, floor: float
) -> tuple[int, rest_mod.Wander | None]:
    """The first sample of the longest end ``[lo, hi)`` of the hang ``[0, hi)`` whose mean
    ``|f|`` holds still (:func:`jaxins.rest.wandering`), and the wander of the whole hang,
    or None where it held still (``lo`` is then 0).

    The end is found by bisection on its length: a span that holds a moving part wanders
    about its own mean, one within the still part does not.  It must last twice the window
    that saw the whole hang wander most, or the test could not have seen that motion in it
    (the last second of a heave passes a test of half-second windows): else nothing is kept
    (``lo = hi``).
    """
    whole = rest_mod.wandering(rel[:hi], f_size[:hi], floor=floor)
    if not whole.flags.any():
        return 0, None
    moving, kept = 0, hi  # [kept, hi) holds still, [moving, hi) does not
    while kept - moving > 1:
        edge = (kept + moving) // 2
        if rest_mod.wandering(rel[edge:hi], f_size[edge:hi], floor=floor).flags.any():
            moving = edge
        else:
            kept = edge
    if hi - kept < 2 or rel[hi - 1] - rel[kept] < 2.0 * whole.window:
        kept = hi
    return kept, whole


def _wander_note(wander: rest_mod.Wander) -> str:
    return (
        f"The size of the specific force before the release, averaged over {wander.window:g} "
        f"s, moved by {wander.deviation:.3f} m/s² from its mean, where the noise allows "
        f"{wander.threshold:.3f} m/s² at rest: the pile was moving (heaving on the wire?), so "
    )


def detect_events(
    t: Float[ArrayLike, " n"],
    gyro: Float[ArrayLike, "n 3"],
    accel: Float[ArrayLike, "n 3"],
    *,
    long_axis: str = "z",
    g: float = STANDARD_GRAVITY,
    min_rest: float = 1.0,
    release_drop: float = 0.4,
    impact_threshold: float = 1.3,
    accel_range: float | None = None,
    response: SampleResponse | None = None,
) -> LaunchEvents:
    """Find the launch's events in a record.

    Args:
        t: time stamps, s.
        gyro: body rate, rad/s.
        accel: specific force, m/s², body axes.
        long_axis: body axis along the pile, tip to head.
        g: gravity, m/s².
        min_rest: shortest rest accepted before release and after the stop, s.
        release_drop: the release is where ``f_a`` first falls this far (in g) below its level
            at rest.
        impact_threshold: the impact is found from the first sample after release with
            ``f_a`` above this many g (a falling pile never exceeds 1 g).
        accel_range: accelerometer range, m/s², for counting clipped samples (default: found
            from the data, see :func:`jaxins.clipping.clip_levels`).
        response: what each sample is (:class:`jaxins.sampling.SampleResponse`; None: the
            mean over its interval); the impact onset is fitted through it, and its time
            given in the filters' clock (:meth:`~jaxins.sampling.SampleResponse.clock_offset`
            later than the signal's).

    Returns:
        A :class:`LaunchEvents`.
    """
    t = np.asarray(t, dtype=float)
    gyro = np.asarray(gyro, dtype=float)
    accel = np.asarray(accel, dtype=float)
    n = t.shape[0]
    if n < 10:
        raise ValueError(f"a record of {n} samples is too short to find launch events")
    rel = t - t[0]
    steps = np.diff(t)
    dt = float(np.median(steps[steps > 0])) if np.any(steps > 0) else 1.0
    f = axial_specific_force(accel, long_axis)
    f_size = np.linalg.norm(accel, axis=1)
    floor = WANDER_FLOOR_G * g
    sigma_f = max(robust_noise(f), 1e-6 * g)
    sigma_w = max(robust_noise(gyro), 1e-9)
    f_thr = max(6.0 * sigma_f, 0.01 * g)
    w_thr = max(6.0 * math.sqrt(3.0) * sigma_w, math.radians(0.5))
    w_rest = max(round(min_rest / dt), 3)
    notes: list[str] = []

    saturated = clipping.clipped_samples(accel, full_scale=accel_range)
    n_sat = int(saturated.sum())
    sat_span = (float(rel[saturated][0]), float(rel[saturated][-1])) if n_sat else None

    def window_at_rest(sl: slice) -> tuple[bool, float, np.ndarray]:
        still, f_ref, w_ref, norm = window_still(sl)
        return still and abs(norm - g) < 0.05 * g, f_ref, w_ref

    def window_still(sl: slice) -> tuple[bool, float, np.ndarray, float]:
        """Whether the window is still (whatever the size of its specific force), its median
        specific force along the long axis and rate, and the size of its median force."""
        f_ref = float(np.median(f[sl]))
        w_ref = np.median(gyro[sl], axis=0)
        quiet = _quiet(f[sl], gyro[sl], f_ref, w_ref, f_thr, w_thr)
        norm = float(np.linalg.norm(np.median(accel[sl], axis=0)))
        return bool(quiet.mean() >= 0.95), f_ref, w_ref, norm

    # ---- rest before release, release
    release = math.nan
    rest_before = moving_hang = None
    k_release = 0  # first sample of the fall (or 0 without a release)
    start_quiet, f_hang, w_hang = window_at_rest(slice(0, min(w_rest, n)))
    # a pile heaving on its wire (or still being lowered) starts hanging but not quiet: the
    # release is found all the same, and its rest, if any, is taken from before the release
    hanging = start_quiet or abs(float(np.median(f_size[:w_rest])) - g) < 0.25 * g
    dropped = np.flatnonzero(f_hang - f > release_drop * g) if hanging else np.zeros(0, int)
    if not hanging or (not start_quiet and (dropped.size == 0 or dropped[0] < 2)):
        still, _, _, norm = window_still(slice(0, min(w_rest, n)))
        scale = (
            f" It starts still, but the accelerometer reads {norm / g:.3g} g there, where a "
            "pile at rest reads 1 g: its scale is wrong by a factor (check the full-scale "
            "range its counts were converted with, and --accel-units)."
            if still and not 0.75 * g <= norm <= 1.35 * g
            else ""
        )
        notes.append(
            "The record does not start with the pile at rest, so there is no rest before "
            "release and the release (the end of that rest) cannot be found." + scale
        )
    elif dropped.size == 0 or dropped[0] < 2 or dropped[0] + 3 >= n:
        notes.append(
            f"The specific force along the long axis never drops {release_drop:g} g below "
            "its level at rest, so no release was found."
        )
    else:
        k = int(dropped[0])
        if not start_quiet:  # the hang's level and rate just before the release
            before = slice(max(k - 1 - w_rest, 0), k - 1)
            f_hang, w_hang = float(np.median(f[before])), np.median(gyro[before], axis=0)
            level = float(np.mean(f[max(k - 6, 0) : k - 1]))
        else:
            level = f_hang
        # the falling level, extrapolated back from the two samples after the step
        slope = f[k + 2] - f[k + 1]
        after = f[k + 1] + slope * np.array([-2.0, -1.0])
        release = _step_location(rel, f, k - 1, np.full(2, level), after)
        k_release = int(np.searchsorted(rel, release))
        # the rest before: the quiet samples up to the release, back to the last disturbance
        quiet = _quiet(f[: k - 1], gyro[: k - 1], f_hang, w_hang, f_thr, w_thr)
        loud = np.flatnonzero(~quiet)
        quiet_from = int(loud[-1]) + 1 if loud.size else 0
        # the whole hang, loud samples and all, for a heave the per-sample test cut short
        still_from, wander = _still_end(rel, f_size, k - 1, floor=floor)
        first = max(quiet_from, still_from)
        if first < k - 1 and release - rel[first] >= min_rest:
            rest_before = (float(rel[first]), release)
        if wander is not None:
            moving_hang = (0.0, rest_before[0] if rest_before else release)
            notes.append(
                _wander_note(wander)
                + (
                    f"the rest before release is taken from t = {rel[first]:.2f} s, where "
                    "the pile holds still."
                    if rest_before is not None
                    else "there is no rest before release to align on and no "
                    "zero-velocity update before it."
                )
                + " Gravity is read there by its direction only (the heave's acceleration "
                "is along it)."
            )
        elif rest_before is None:
            notes.append(
                f"The pile was not at rest for {min_rest:g} s before the release, so there "
                "is no rest before release to align on."
            )

    # ---- impact
    impact = impact_sigma = math.nan
    impact_model = None
    k_impact = -1
    peak = math.nan
    search_from = k_release + 2 if math.isfinite(release) else 0
    above = np.flatnonzero(f[search_from:] > impact_threshold * g) + search_from
    if above.size == 0:
        notes.append(
            f"The specific force along the long axis never exceeds {impact_threshold:g} g"
            + (" after the release" if math.isfinite(release) else "")
            + ", so no seabed impact was found."
        )
    else:
        k_up = int(above[0])
        n_base = max(round(0.2 / dt), 5)
        # the rise starts within MAX_RISE_S of the first sample above the threshold: the
        # scan from the release took a fall whose drag still grew for its start
        # (at least n_base samples: stamps in ms read as s make a second one sample)
        back = max(round(MAX_RISE_S / dt), n_base)
        first = max(search_from + 1, k_up - back - n_base - 2)
        j0 = _rise_start(f, k_up, first, n_base, max(5 * sigma_f, 0.01 * g))
        if j0 is None:
            notes.append("The rise at the impact comes too soon after the release to locate it.")
        else:
            fit = partial(
                impact_mod.impact_onset,
                rel,
                f,
                j0,
                noise_sigma=sigma_f,
                earliest=search_from + 1,
                response=response,
            )
            try:
                onset = fit()
            except ValueError:  # the rise rings: no fit with a growing force is left
                onset = fit(signed=False)
                notes.append(
                    "The rise of the specific force at the impact fits no onset with a "
                    "growing force (it rings: a structure's vibration aliased into the "
                    "samples?); the impact was located with fits of either sign, its σ "
                    "scaled by their misfit."
                )
            offset = 0.0 if response is None else response.clock_offset(dt)
            impact, impact_sigma, impact_model = onset.time + offset, onset.sigma, onset.model
            k_impact = int(np.searchsorted(rel, impact))
            if 1.0 / dt < ONSET_RATE_HZ * (1.0 - 1e-6):
                notes.append(
                    f"At {1.0 / dt:.3g} Hz a sample spans {1e3 * dt:.3g} ms of the impact: "
                    f"below {ONSET_RATE_HZ:g} Hz the impact onset's σ is too small (on "
                    "simulated launches at 20-25 Hz the penetration held the truth within "
                    "its 2σ in 75 % of them, its error up to 20σ; at 30-250 Hz 95-100 %), so "
                    "read the penetration's and the impact speed's σ as lower bounds, or "
                    "give --seabed-depth."
                )

    # a bench record: no release, no impact, at rest throughout
    whole_quiet, _, _ = window_at_rest(slice(0, n))
    if whole_quiet and not math.isfinite(release) and not math.isfinite(impact):
        return LaunchEvents(
            release_time=math.nan,
            impact_time=math.nan,
            impact_time_sigma=math.nan,
            impact_model=None,
            stop_time=math.nan,
            rest_before=None,
            rest_after=(0.0, float(rel[-1])),
            moving_hang=None,
            static=True,
            saturated=n_sat,
            saturated_span=sat_span,
            peak_specific_force=math.nan,
            accel_noise=sigma_f,
            gyro_noise=sigma_w,
            notes=(
                "The record is at rest throughout (no release, impact or stop): there is no "
                "launch in it, only the attitude and depth at rest.",
            ),
        )

    # ---- stop, rest after
    stop = math.nan
    rest_after = None
    end_quiet, f_end, w_end = window_at_rest(slice(max(n - w_rest, 0), n))
    if not end_quiet:
        notes.append(
            "The record does not end with the pile at rest, so there is no rest after the stop "
            "and the final attitude and depth at rest cannot be estimated."
        )
    elif k_impact < 0:
        notes.append("Without an impact there is no stop to find.")
    else:
        moving = ~_quiet(f, gyro, f_end, w_end, f_thr, w_thr)
        moving[:k_impact] = True
        # the end of the last sustained motion: a lone sample over the thresholds in a long
        # rest is noise (over 1e7 samples a 6σ excursion happens), not the pile moving
        moving = rest_mod.drop_short(rel, moving, min_duration=1.5 * dt)
        m = int(np.flatnonzero(moving)[-1])
        if m + 2 >= n:
            notes.append("The pile is still moving at the end of the record: no stop found.")
        else:
            slope = f[m - 1] - f[m - 2]
            before = f[m - 1] + slope * np.array([1.0, 2.0])
            if np.all(np.abs(before - f_end) > 10 * sigma_f):
                stop = _step_location(rel, f, m, before, np.full(2, f_end))
            else:
                stop = float(rel[m])
            # no wander test here: the soil holds the pile and its mooring line lies slack,
            # so nothing heaves it, and a false alarm would cost the final attitude
            if rel[-1] - stop >= min_rest:
                rest_after = (stop, float(rel[-1]))
            else:
                notes.append(f"The rest after the stop is shorter than {min_rest:g} s.")
        if math.isfinite(impact):
            last = n if not math.isfinite(stop) else int(np.searchsorted(rel, stop)) + 1
            peak = float(np.max(f[k_impact:last]))
    quiet = rest_after or rest_before
    if (
        math.isfinite(impact)
        and quiet is not None
        and (response is None or math.isinf(response.lowpass_hz))
    ):
        rho = sampling.noise_correlation(f[_span_rows(rel, quiet)])
        if rho > sampling.CORRELATED_NOISE:
            notes.append(
                f"The accelerometer's noise at rest is correlated from one sample to the "
                f"next (lag-one autocorrelation {rho:.2f}; 0 for white noise): the unit "
                "low-passes its signal well below its rate, which smooths and delays the "
                "rise at the impact, so the penetration may be too long by up to the "
                "impact speed times the filter's delay. Give its bandwidth from the "
                "datasheet with --imu-lowpass HZ."
            )

    return LaunchEvents(
        release_time=release,
        impact_time=impact,
        impact_time_sigma=impact_sigma,
        impact_model=impact_model,
        stop_time=stop,
        rest_before=rest_before,
        rest_after=rest_after,
        moving_hang=moving_hang,
        static=False,
        saturated=n_sat,
        saturated_span=sat_span,
        peak_specific_force=peak,
        accel_noise=sigma_f,
        gyro_noise=sigma_w,
        notes=tuple(notes),
    )
