"""Offline reconstruction of a launch: events, smoothed cascade, final tilt and penetration.

The pipeline (:func:`reconstruct`):

1. **Events** from the data (:func:`jaxins.events.detect_events`): rest before release,
   release, impact, stop, rest after.
2. **Noise levels** from the record itself unless given (tuned-parameters file or options):
   the per-sample σ of the gyro and accelerometer from robust first differences, that of
   the depth gauge from its samples at rest.
3. **Attitude block** (paper eqs. 9, 12, 19) with the three accelerometer biases as states
   (10 states, :func:`jaxins.attitude.attitude_params` with ``accel_bias=True``).  Gravity is
   used only at rest by default: inside the launch (release to stop) the pile's own
   acceleration dominates, and near terminal velocity ``| |f| - g |`` is small although the
   reading is not gravity.  With ``gravity_in_motion`` the gate ``| |f| - g | < gravity_gate``
   alone decides.  The gyro-bias prior is centred on the gyro's mean at rest; the component
   along the vertical (which gravity never sees) gets the σ of that mean plus the Earth's
   rate, the horizontal ones the datasheet σ (gravity estimates those).
4. **RTS smoothing** (``lax.scan(..., reverse=True)``, :func:`jaxins.ekf.filter_smooth`) of the
   attitude block.  At rest a horizontal accelerometer bias reads as tilt (about 0.06° per
   mg); the spin during the fall turns the bias against gravity between the two rests, so
   the smoother, carrying the biases through the whole launch, separates them.
5. **Translation block** (eqs. 10, 16 corrected, 21) fed by the smoothed attitude, with the
   attitude block's smoothed accelerometer-bias estimate subtracted from the specific force
   first: its own bias states then hold only the residual, with a prior σ equal to the
   attitude block's posterior σ (floored).  Depth updates from the gauge, zero-velocity
   updates (ZUPTs) over the rests.  Then RTS smoothing of this block too.
6. **Results** with 1σ from the smoothed covariances: final inclination and tilt azimuth,
   final depth, depth at impact, penetration (final depth minus depth at impact; its σ uses
   the smoothed cross-covariance between the two times, carried by the smoother),
   impact speed, peak deceleration, fall time, end point relative to the start.

Offline results are smoothed by default; ``smoothed=False`` gives the forward (causal)
cascade instead.  The numerical core (:func:`reconstruct_core`, :func:`summarize_core`) is
pure JAX, jit-compiled and vmap-able over records of one length (Monte Carlo,
:mod:`jaxins.montecarlo`).

Frames and units: navigation x, y horizontal, z up (m), depth = -z; x is the horizontal
direction of the pile's x axis at the start (no heading aid; :func:`jaxins.attitude.level_heading`:
body x for long axis ±z, y for ±x, z for ±y), so ``tilt_azimuth`` and the horizontal end
point are relative to it.  Positions are of the IMU.  Angles in the results are degrees,
event times s from the record's first stamp.
"""

from __future__ import annotations

import dataclasses
import math
import os
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from functools import cached_property, partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax import lax
from jaxtyping import Array, Bool, Float, Int

from jaxins import attitude as att
from jaxins import cascade, clipping, consistency, ekf, noise_levels
from jaxins import events as events_mod
from jaxins import outliers as outliers_mod
from jaxins import quaternion as quat
from jaxins import translation as tr
from jaxins._aot import compiled
from jaxins.noise_levels import AttitudeNoise, NoiseLevels, TranslationNoise
from jaxins.parameter_properties import check_parameter
from jaxins.precision import covariance_health, health_rtol
from jaxins.record import ImuRecord, aligned
from jaxins.rest_noise import NOISE_TAUS_S, WALK_TAUS_S, measure_noise
from jaxins.sampling import SampleResponse, step_noise

__all__ = [
    "ATTITUDE_TUNABLE",
    "REST_FORCE_ALLOWANCE",
    "REST_FORCE_TOLERANCE",
    "RESULT_KEYS",
    "TIP_KEYS",
    "TRANSLATION_TUNABLE",
    "CoreInputs",
    "CoreResult",
    "HeadingAid",
    "Prepared",
    "Problem",
    "ReconstructSettings",
    "Reconstruction",
    "accel_scale_allowance",
    "attitude_track",
    "available_memory",
    "build_problem",
    "check_gaps",
    "check_health",
    "check_memory",
    "forward_attitude",
    "gauge_disagrees",
    "inclination_interval",
    "memory_needed",
    "prepare",
    "probability_over",
    "reconstruct",
    "reconstruct_core",
    "reconstruction_from",
    "results_from_summary",
    "subtracted_accel_bias",
    "summarize_core",
    "tip_and_seabed",
    "write_columns",
    "write_trajectory",
]

STANDARD_GRAVITY = 9.80665
EARTH_RATE = 7.2921159e-5  # rad/s
_DEG = 180.0 / math.pi
_T = tr.TRANSLATION_STATE

#: the keys of the JSON result, in order (each with a 1σ under "sigma")
RESULT_KEYS = (
    "final_inclination_deg",
    "tilt_azimuth_deg",
    "final_depth_m",
    "impact_depth_m",
    "penetration_m",
    "impact_time_s",
    "release_time_s",
    "stop_time_s",
    "impact_speed_m_s",
    "final_position_m",
)

#: model options of the attitude block (keywords of :func:`jaxins.attitude.attitude_params`
#: that are not noise levels) a user may set, with their defaults; ``gravity_gate`` None:
#: ``max(0.3, 5 σ_f)`` m/s² with ``σ_f`` the accelerometer's noise at the rests
ATTITUDE_OPTIONS: dict[str, float | None] = {
    "tilt_sigma0": math.radians(3.0),
    "heading_sigma0": 0.0,
    "gyro_bias_sigma0": math.radians(0.5),
    "accel_bias_sigma0": 0.005 * STANDARD_GRAVITY,
    "gravity_gate": None,
    "nis_gate": math.inf,
    # without a heading aid the heading's variance would grow as t³ over long records, its
    # estimate wander and the tilt σ collapse (tests/test_long_records.py); a launch never
    # reaches 0.1 rad
    "heading_sigma_max": 0.1,
    "gyro_scale_noise": 0.0,
    # the 13-state block's velocity bound (jaxins.attitude.VelocityBoundMeasurement), m/s per
    # reading: inf leaves the velocity out (a launch falls, its velocity is not bounded)
    "velocity_bound": math.inf,
    "velocity_noise_density": 0.0,
    "accel_scale_noise": 0.0,
}
#: model options of the translation block (:func:`jaxins.translation.translation_params`)
TRANSLATION_OPTIONS: dict[str, float | None] = {
    "accel_bias_sigma0": 0.005 * STANDARD_GRAVITY,
    "nis_gate": math.inf,
    # a depth sample more than 5σ from the prediction (χ²₁ > 25, a chance of 6e-7) is
    # rejected and counted: one corrupt gauge cell must not move the result
    "depth_gate": 25.0,
    # a launch's tilt error is hundredths of a degree, but the accelerometer's scale factors
    # and axes are known only to what its calibration leaves (0.1-0.3 % for a MEMS unit
    # calibrated in the lab, as the paper's): an error δ held over a second of the fall or
    # the penetration reads as k = δ √τ; 0.3 % over 1 s.  With 0 (the paper's white noise
    # alone) residual scale errors of 0.3 % and misalignments of 1 mrad left the impact
    # speed within its 2σ in 38 % of launches (experiments/penetration_onsets.py
    # --scale-error-max 0.003 --misalignment-max 1).  At rest the error is δ g, constant,
    # which the bias states absorb: the allowance grows with | |f| - accel_scale_rest |,
    # None: g
    "accel_scale_noise": 0.003,
    "accel_scale_rest": None,
    # that allowance is white, one draw per step, but a scale error is one number for the
    # whole launch: the fall's velocity and the penetration read (1 + δ) times theirs, which
    # both ZUPTs accept and the gauge only partly corrects.  Its 1σ along the long axis
    # (a residual within ±0.3 %, uniform, as a lab calibration leaves): the results the
    # translation block gives are recomputed with it (ScaleConsider) and the change is
    # added to their variances.  With the allowance alone, scale errors within ±0.3 % left
    # the impact speed within its 2σ in 86 % of launches and the peak deceleration in 74 %
    # (jaxins montecarlo 96 --seed 102 --scale-error-max 0.003).  0: none
    "accel_scale_sigma": 0.003 / math.sqrt(3.0),
    # the depth gauge's scale 1σ the depths' σ allow for (the water density and gravity its
    # pressure was converted with: seawater's mean density over a 1.5 km column is 0.3 %
    # above its surface value); 0: the depths on the gauge's scale, as given
    "gauge_scale_sigma": 0.0,
    # the instant a gauge sample stands for, σ in s (DepthMeasurement): its stamp, the middle
    # of its interval where it averages as the IMU does, or a lag of a few tenths of a second
    # behind an oil-filled port or a digital filter; it is one offset for the whole record,
    # so the fall's samples are not independent checks of it.  With 0 a gauge averaging over
    # its 0.1 s put the final depth's z RMS at 1.6, a 0.2 s lag at 5.2 (both 1.0-1.3 with it;
    # the σ grew 3 %).  None: the larger of DEPTH_TIMING and half the gauge's interval
    "depth_timing": None,
    # the gauge's lag behind the IMU as a state (DepthMeasurement), prior σ in s, 0: none.
    # The allowance above is white, one draw per sample; a lag is one offset for the whole
    # record, which the fall's 40-60 samples measure to a few ms: with the allowance alone a
    # first-order lag of 0.5 s left the final depth's z RMS at 2.8
    "gauge_lag_sigma0": 0.5,
}
#: the smallest σ of the instant a depth sample stands for, s (TRANSLATION_OPTIONS)
DEPTH_TIMING = 0.25
#: what a user may set per block: the noise levels (:mod:`jaxins.noise_levels`), then the
#: model options
ATTITUDE_TUNABLE = (*AttitudeNoise._fields, *ATTITUDE_OPTIONS)
TRANSLATION_TUNABLE = (*TranslationNoise._fields, *TRANSLATION_OPTIONS)
#: the gravity gate's floor and its multiple of the accelerometer's noise (see
#: :data:`ATTITUDE_OPTIONS`): a fixed 0.3 m/s² gate cuts the tails of a noisy
#: accelerometer's readings at rest and makes the gravity update overconfident
GRAVITY_GATE_FLOOR = 0.3
GRAVITY_GATE_SIGMAS = 5.0


# --------------------------------------------------------------------------------------------
# settings and the tuned-parameters file


@dataclass(frozen=True)
class ReconstructSettings:
    """Options of :func:`reconstruct`.

    Attributes:
        long_axis: body axis along the pile, tip to head.
        g: gravity, m/s².
        smoothed: report RTS-smoothed results (default) or the forward filter's.
        accel_bias_states: carry the accelerometer biases in the attitude block (10 states);
            False gives the paper's 7-state block.
        subtract_accel_bias: subtract the attitude block's accelerometer-bias estimate from
            the specific force before the translation block (needs ``accel_bias_states``).
        gravity_in_motion: also use gravity inside the launch where the gate allows.
        tolerance_deg: verticality tolerance, deg.
        residual_bias_floor: smallest prior σ of the translation block's residual
            accelerometer bias, m/s².
        accel_range: accelerometer range (m/s²) for finding clipped samples; None: from the
            data.
        gyro_range: gyro range (rad/s) for finding clipped samples; None: from the data.
        imu_response: what each IMU sample is (:class:`jaxins.sampling.SampleResponse`:
            the mean over its interval by default, or the value at its stamp, of the signal
            or of a low-pass of it); the impact onset is fitted through it, and the times
            reported are the signal's.
        attitude: the attitude block's noise levels and model options (names in
            :data:`ATTITUDE_TUNABLE`, SI units; a noise level is one number or one per
            axis); what is not given comes from the record or the defaults.
        translation: the same for the translation block (:data:`TRANSLATION_TUNABLE`).
        tip_offset_m: distance from the IMU to the pile's tip along the long axis, m; with
            it the tip's penetration is reported too (see :func:`tip_and_seabed`).
        seabed_depth_m: the water depth at the site (survey, ROV), m; with it (and the tip
            offset) the tip's penetration is also the final tip depth minus the seabed's,
            independent of the impact detection.
        seabed_depth_sigma_m: its 1σ, m.
        accept_inconsistent: run a record whose channels contradict each other
            (:func:`jaxins.consistency.check_launch`) instead of refusing it; the failed
            checks become notes and the result is marked not trustworthy.
    """

    long_axis: str = "z"
    g: float = STANDARD_GRAVITY
    smoothed: bool = True
    accel_bias_states: bool = True
    subtract_accel_bias: bool = True
    gravity_in_motion: bool = False
    tolerance_deg: float = 3.0
    residual_bias_floor: float = 2e-4 * STANDARD_GRAVITY
    accel_range: float | None = None
    gyro_range: float | None = None
    imu_response: SampleResponse = field(default_factory=SampleResponse)
    attitude: Mapping[str, Any] = field(default_factory=dict)
    translation: Mapping[str, Any] = field(default_factory=dict)
    tip_offset_m: float | None = None
    seabed_depth_m: float | None = None
    seabed_depth_sigma_m: float = 0.0
    accept_inconsistent: bool = False

    def __post_init__(self) -> None:
        if self.long_axis not in quat.LONG_AXES:
            raise ValueError(f"long_axis must be one of {', '.join(quat.LONG_AXES)}")
        tip, bed, bed_s = self.tip_offset_m, self.seabed_depth_m, self.seabed_depth_sigma_m
        # named as the command line names them, where these values come from
        if tip is not None and not (math.isfinite(tip) and 0 <= tip <= 100):
            raise ValueError(
                f"--tip-offset must be a distance from 0 to 100 m along the long axis, got {tip}"
            )
        if bed is not None and not (math.isfinite(bed) and bed > 0):
            raise ValueError(f"--seabed-depth must be a positive depth in m, got {bed}")
        if not (math.isfinite(bed_s) and bed_s >= 0):
            raise ValueError(f"the 1σ of --seabed-depth must be a number >= 0 m, got {bed_s}")
        if bed is not None and tip is None:
            raise ValueError(
                "--seabed-depth needs --tip-offset (m from the IMU to the tip along the long "
                "axis): the penetration below the seabed is the tip's"
            )
        if not (math.isfinite(self.tolerance_deg) and self.tolerance_deg > 0):
            raise ValueError(f"the tolerance must be a positive angle, got {self.tolerance_deg}")
        self.imu_response.check()
        for name, example in (
            ("accel_scale_sigma", "0.0017 is 0.17 %"),
            ("gauge_scale_sigma", "0.003 is 0.3 %"),
        ):
            scale = self.translation.get(name, 0.0)
            if np.ndim(scale) != 0 or not (math.isfinite(scale) and 0 <= scale < 1):
                flag = "--" + name.replace("_", "-")
                raise ValueError(f"{flag} is one fraction from 0 to 1 ({example}), got {scale}")
        self.parameter_notes()  # raises for a value that cannot be right

    def parameter_notes(self) -> list[str]:
        """One sentence per override outside its plausible range
        (:data:`jaxins.parameter_properties.PROPERTIES`)."""
        notes = _check_overrides(self.attitude, ATTITUDE_TUNABLE, "attitude", "the settings")
        notes += _check_overrides(
            self.translation, TRANSLATION_TUNABLE, "translation", "the settings"
        )
        return notes


def _check_overrides(
    values: Mapping[str, Any], known: tuple[str, ...], block: str, where: str
) -> list[str]:
    """Check overrides with :func:`jaxins.parameter_properties.check_parameter` (a noise
    level may have one value per axis); the notes on implausible values."""
    notes = []
    axes = noise_levels.level_axes(block)
    for name, value in values.items():
        if name not in known:
            raise ValueError(
                f"unknown {block} parameter {name!r} in {where}; known: {', '.join(known)}"
            )
        what = f"{block} parameter {name} in {where}"
        items = noise_levels.axis_items(value, axes[name], what=what) if name in axes else [value]
        for item in items:
            note = check_parameter(name, item, where=f"{block} parameter {name} in {where}")
            if note and note not in notes:
                notes.append(note)
    return notes


# --------------------------------------------------------------------------------------------
# the numerical core (pure JAX)


class ScaleConsider(NamedTuple):
    """An accelerometer scale-factor error the translation results' σ allow for without
    estimating it (a consider parameter: the rests cannot tell it from a bias, and the gauge
    only partly sees it in the fall).

    The translation block and the results are recomputed with the specific force read as
    ``f + sigma (f - rest_force)``, the error a scale factor ``1 + sigma`` per body axis
    leaves once the bias states have absorbed its part at rest, and each result's change is
    added to its variance as a 1σ (:func:`summarize_core`).  The attitude is held as
    estimated: a scale error of 0.1 % moves the inclination by about 1e-5°.

    The depth gauge's scale error declared (``gauge_sigma``, the translation option
    ``gauge_scale_sigma``) is a consider parameter too: the depths read ``1 + κ`` times the
    true ones, so ``(σ_κ d)²`` is added to the variance of each absolute depth ``d`` and the
    change per unit of gauge scale (``gauge_scale_<name>``) times ``σ_κ`` to the results the
    gauge aids (:func:`summarize_core`).

    Attributes:
        sigma: the scale factor's 1σ per body axis (the long axis's; the others 0).
        rest_force: the specific force's mean at the rests, body axes, m/s².
        gauge_sigma: the depth gauge's scale factor's 1σ (0: the depths on its scale).
    """

    sigma: Float[Array, " 3"]
    rest_force: Float[Array, " 3"]
    gauge_sigma: Float[Array, ""] | float = 0.0

    def applied(self, accel: Float[Array, "... 3"]) -> Float[Array, "... 3"]:
        """``accel`` read with the scale factor off by :attr:`sigma`."""
        return accel + self.sigma * (accel - self.rest_force)


class CoreInputs(NamedTuple):
    """Per-record arrays of :func:`reconstruct_core` (leading axis: samples).

    Attributes:
        t: stamps, s.
        gyro: body rate, rad/s.
        accel: specific force, m/s², body axes.
        gravity_rows: the samples whose specific force the attitude block may read as
            gravity (:meth:`gravity_observations`).
        depth: gauge depth, m, NaN where there is no sample.
        rest: zero-velocity samples.
        bias_floor: smallest prior σ of the translation block's residual accelerometer
            bias, m/s² (scalar).
        gravity_scale: the factor the specific force is multiplied by where it is read as
            gravity (1, but where a hanging pile heaves: its size at rest over its size
            averaged over 0.5 s, so that the heave's acceleration, along gravity, is taken
            out and the reading keeps its direction).
        mag: the magnetometer rows the attitude block reads its heading from (body axes,
            NaN elsewhere), or None: no heading aid.
        gyro_step_noise: for a gyro read as point values (no low-pass), per sample and
            axis, the rotation-noise density (rad²/s) of a rate that changed inside the
            interval (:func:`jaxins.sampling.step_noise`); None: the samples are interval
            means, or band-limited.
        accel_scale: the accelerometer scale error the results' σ allow for
            (:class:`ScaleConsider`; its σ may be 0), with which the translation block also
            runs without the gauge and with the gauge off its scale (:func:`summarize_core`);
            or None: the translation block runs once, and the results have no scale part.
    """

    t: Float[Array, " n"]
    gyro: Float[Array, "n 3"]
    accel: Float[Array, "n 3"]
    gravity_rows: Bool[Array, " n"]
    depth: Float[Array, " n"]
    rest: Bool[Array, " n"]
    bias_floor: Float[Array, ""]
    gravity_scale: Float[Array, " n"]
    mag: Float[Array, "n 3"] | None = None
    gyro_step_noise: Float[Array, "n 3"] | None = None
    accel_scale: ScaleConsider | None = None

    def gravity_at(self, k: Int[Array, ""] | slice) -> Float[Array, "... 3"]:
        """The attitude block's gravity observation(s) at ``k``: the specific force, times
        :attr:`gravity_scale`, at :attr:`gravity_rows`; NaN (no update) elsewhere."""
        f = self.accel[k] * self.gravity_scale[k, None]
        return jnp.where(self.gravity_rows[k, None], f, jnp.nan)

    def gravity_observations(self) -> Float[Array, "n 3"]:
        """:meth:`gravity_at` every sample."""
        return self.gravity_at(slice(None))


class CoreResult(NamedTuple):
    """Output of :func:`reconstruct_core` (leading axis: samples), smoothed (or filtered).

    Only what the results, the trajectory and the figures read is kept of each sample, so
    that the memory grows by about 0.6 kB a sample, not by the ~8 kB of every covariance
    (:func:`jaxins.ekf.filter_smooth`).

    Attitude block: ``attitude_x`` (q, gyro bias rad/s [, accel bias m/s² [, velocity m/s]]),
    ``attitude_bias_variance`` (the diagonal of its covariance after the quaternion's: the
    biases' variances), ``attitude_rotation_P`` (rad²,
    the covariance of the rotation error ``δθ`` in the navigation frame,
    :func:`jaxins.quaternion.rotation_covariance`; the quaternion's own is
    :func:`jaxins.quaternion.quaternion_covariance` of it).

    Translation block: ``translation_x`` (position nav m, body velocity m/s, residual
    accelerometer bias m/s² [, the depth gauge's lag s and its transient m]),
    ``translation_variance`` (its covariance's diagonal), ``velocity_variance`` (m²/s², the
    navigation-frame velocity's, with the attitude taken as exact), ``speed_variance`` (of
    ``|v|``),
    ``depth_cross_final[k] = Cov(z_k, z_N)`` (m²; zero for the forward filter) and at the two
    ends the full covariances
    ``translation_P_first``, ``translation_P_final`` and ``cross_first = Cov(x_0, x_N)``.
    ``translation_variants``: with :attr:`CoreInputs.accel_scale`, the translation fields
    above (``translation_x`` to ``cross_first``) of the block run again three times
    (:data:`VARIANTS`, stacked on a leading axis); None without it.
    ``accel_bias_subtracted``: whether the attitude block's accelerometer-bias estimate was
    removed from the specific force first (:func:`subtracted_accel_bias`).

    The ``*_innovation``, ``*_variance`` (the diagonal of ``S``), ``*_nis``, ``*_accepted``
    and ``*_gain`` fields are the forward filters' (the paper's residues, eq. 25): gravity
    (attitude), depth and ZUPT (translation), and with a magnetometer the heading
    (attitude; None without), and with the 13-state block its velocity bound (``bound_*``,
    :class:`jaxins.attitude.VelocityBoundMeasurement`; None without).  ``attitude_loglik``
    and ``translation_loglik``: the forward filters' innovation log-likelihoods (what
    ``jaxins tune`` maximises, there with the innovation gates open).
    """

    attitude_x: Float[Array, "n da"]
    attitude_bias_variance: Float[Array, "n db"]
    attitude_rotation_P: Float[Array, "n 3 3"]
    attitude_P_final: Float[Array, "da da"]
    translation_x: Float[Array, "n dt"]
    translation_variance: Float[Array, "n dt"]
    velocity_variance: Float[Array, "n 3"]
    speed_variance: Float[Array, " n"]
    depth_cross_final: Float[Array, " n"]
    translation_P_first: Float[Array, "dt dt"]
    translation_P_final: Float[Array, "dt dt"]
    cross_first: Float[Array, "dt dt"]
    accel_bias_subtracted: Bool[Array, ""]
    gravity_innovation: Float[Array, "n 3"]
    gravity_variance: Float[Array, "n 3"]
    gravity_nis: Float[Array, " n"]
    gravity_accepted: Bool[Array, " n"]
    gravity_gain: Float[Array, " n"]
    depth_innovation: Float[Array, "n 1"]
    depth_variance: Float[Array, "n 1"]
    depth_nis: Float[Array, " n"]
    depth_accepted: Bool[Array, " n"]
    depth_gain: Float[Array, " n"]
    zupt_innovation: Float[Array, "n 3"]
    zupt_variance: Float[Array, "n 3"]
    zupt_nis: Float[Array, " n"]
    zupt_accepted: Bool[Array, " n"]
    zupt_gain: Float[Array, " n"]
    attitude_loglik: Float[Array, ""]
    translation_loglik: Float[Array, ""]
    heading_innovation: Float[Array, "n 1"] | None = None
    heading_variance: Float[Array, "n 1"] | None = None
    heading_nis: Float[Array, " n"] | None = None
    heading_accepted: Bool[Array, " n"] | None = None
    heading_gain: Float[Array, " n"] | None = None
    bound_innovation: Float[Array, "n 3"] | None = None
    bound_variance: Float[Array, "n 3"] | None = None
    bound_nis: Float[Array, " n"] | None = None
    bound_accepted: Bool[Array, " n"] | None = None
    bound_gain: Float[Array, " n"] | None = None
    translation_variants: dict[str, Array] | None = None


def subtracted_accel_bias(core: CoreResult) -> Float[Array, "n 3"]:
    """The accelerometer bias removed from the specific force before the translation block
    (m/s², body axes, at every sample; zeros where none was)."""
    x = core.attitude_x
    a = att.ATTITUDE_STATE
    if not a.has_accel_bias(x):
        return jnp.zeros((*x.shape[:-1], 3), dtype=x.dtype)
    return jnp.where(core.accel_bias_subtracted[..., None, None], x[..., a.accel_bias], 0.0)


def _info_kept(info: ekf.MeasurementInfo) -> tuple:
    """What :class:`CoreResult` keeps of one update: innovation, the diagonal of ``S``,
    NIS, whether it was used, the gain's norm."""
    return info.innovation, ekf.diagonal(info.S), info.nis, info.accepted, info.gain_norm


def _attitude_kept(x: Array, P: Array, M: None, u: Array) -> tuple:
    q = att.ATTITUDE_STATE.quaternion
    biases = slice(q.stop, None)
    return x, ekf.diagonal(P[biases, biases]), quat.rotation_covariance(x[q], P[q, q])


def _translation_kept(x: Array, P: Array, M: Array | None, u: tr.TranslationInput) -> tuple:
    vel, z = _T.velocity, _T.depth
    R = quat.to_dcm(u.q_end)
    P_v = P[vel, vel]
    v = x[vel]
    speed = jnp.sqrt(v @ v)
    unit = v / jnp.where(speed > 0, speed, 1.0)
    cross = jnp.zeros((), x.dtype) if M is None else M[z, z]
    return x, ekf.diagonal(P), ekf.diagonal(R @ P_v @ R.T), unit @ P_v @ unit, cross


def attitude_filter(
    attitude: ekf.EKFParams, inputs: CoreInputs, *, store: str = "full"
) -> ekf.FilterResult:
    """The attitude block's forward filter over the record: gyro in, gravity at
    ``inputs.gravity_rows``, and the heading where ``inputs.mag`` has one
    (:class:`jaxins.attitude.HeadingMeasurement`).  ``result.loglik`` is its innovation
    log-likelihood, the one :mod:`tuning` maximises."""
    return ekf.filter(*_attitude_problem(attitude, inputs), store=store)


def _tilt_kept(x: Array, P: Array, M: None, u: Array) -> tuple:
    q = att.ATTITUDE_STATE.quaternion
    rotation = quat.rotation_covariance(x[q], P[q, q])
    return x[q], rotation[0, 0] + rotation[1, 1]


def _nothing_kept(info: ekf.MeasurementInfo) -> tuple:
    return ()


@jax.jit
def forward_attitude(
    attitude: ekf.EKFParams, inputs: CoreInputs
) -> tuple[Float[Array, "n 4"], Float[Array, " n"]]:
    """The attitude block's forward filter (:func:`attitude_filter`), keeping only each
    sample's quaternion and the variance of its tilt (the navigation-frame rotation error's
    about x and y, rad², summed): a few numbers a sample, whatever the record's length."""
    run = ekf.filter_smooth(
        *_attitude_problem(attitude, inputs, lazy=True),
        keep=_tilt_kept,
        keep_info=_nothing_kept,
        smooth=False,
    )
    return run.kept


def _attitude_problem(attitude: ekf.EKFParams, inputs: CoreInputs, *, lazy: bool = False) -> tuple:
    """The arguments of :func:`jaxins.ekf.filter` for the attitude block; with ``lazy`` the
    gravity observations are a function of the sample index (for
    :func:`jaxins.ekf.filter_smooth`: nothing of the record's length is built)."""
    mag = inputs.mag is not None
    velocity = att.ATTITUDE_STATE.has_velocity(attitude.x0)
    dynamics, measurements = cascade.attitude_models(
        magnetometer=mag, heading_only=True, velocity=velocity
    )
    dtype = inputs.accel.dtype
    gravity = inputs.gravity_at if lazy else inputs.gravity_observations()
    observations = (gravity, inputs.mag) if mag else (gravity,)
    # u = [ω, f (the 13-state block integrates the specific force), the point-sampled
    # gyro's step noise (att.AttitudeDynamics.noise_covariance)]
    columns = [inputs.gyro]
    if velocity:  # its bound reads 0
        columns.append(inputs.accel)
        zero = (lambda k: jnp.zeros(3, dtype)) if lazy else jnp.zeros_like(inputs.accel)
        observations = (*observations, zero)
    if inputs.gyro_step_noise is not None:
        columns.append(inputs.gyro_step_noise)
    if len(columns) == 1:
        u = inputs.gyro
    elif lazy:

        def u(k):
            return jnp.concatenate([c[k] for c in columns])

    else:
        u = jnp.concatenate(columns, axis=-1)
    return dynamics, measurements, attitude, inputs.t, u, observations


def translation_filter(
    translation: ekf.EKFParams,
    inputs: CoreInputs,
    attitude_x: Float[Array, "n da"],
    attitude_P0: Float[Array, "da da"],
    *,
    subtract_bias: bool = True,
    store: str = "full",
) -> tuple[ekf.FilterResult, Float[Array, "n 3"]]:
    """The translation block's forward filter, driven by the attitude states ``attitude_x``
    (smoothed, or the forward filter's), and the accelerometer bias it subtracted.

    With ``subtract_bias`` (10-state attitude only) the attitude block's accelerometer-bias
    estimate is removed from the specific force and the translation block's bias prior
    becomes ``N(0, σ_att² + floor²)`` per axis, with ``σ_att`` the attitude block's σ of
    that bias at the first sample (``attitude_P0``).  Depth updates then ZUPTs.
    """
    args, bias = _translation_problem(
        translation, inputs, attitude_x, attitude_P0, subtract_bias=subtract_bias
    )
    return ekf.filter(*args, store=store), bias


def _translation_problem(
    translation: ekf.EKFParams,
    inputs: CoreInputs,
    attitude_x: Array,
    attitude_P0: Array,
    *,
    subtract_bias: bool,
    lazy: bool = False,
    accel_scale: ScaleConsider | None = None,
    gauge: bool | Bool[Array, ""] = True,
    depth_scale: float | Float[Array, ""] = 1.0,
) -> tuple[tuple, Array | None]:
    """The arguments of :func:`jaxins.ekf.filter` for the translation block (see
    :func:`translation_filter`), and the accelerometer bias subtracted.  With ``lazy`` the
    inputs and observations are functions of the sample index for
    :func:`jaxins.ekf.filter_smooth` (nothing of the record's length is built), and the
    bias returned is None.  ``accel_scale``: read the specific force through it
    (:meth:`ScaleConsider.applied`); ``gauge`` False: leave the depth samples out (the
    path from the IMU and the ZUPTs alone); ``depth_scale``: read the depths (samples and
    prior) times it (lazy only, both)."""
    a = att.ATTITUDE_STATE
    subtract = subtract_bias and a.has_accel_bias(attitude_x)
    if subtract:
        sigma_b = jnp.sqrt(jnp.diagonal(attitude_P0)[a.accel_bias] + inputs.bias_floor**2)
        b = tr.TRANSLATION_STATE.accel_bias
        translation = translation._replace(
            x0=translation.x0.at[b].set(0.0),
            P0=translation.P0.at[b, b].set(jnp.diag(sigma_b**2)),
        )
    dynamics, measurements = cascade.translation_models(depth=True, zupt=True)
    if lazy:
        z = tr.TRANSLATION_STATE.depth
        translation = translation._replace(x0=translation.x0.at[z].multiply(depth_scale))

        def t_in(k):
            state, previous = attitude_x[k], attitude_x[jnp.maximum(k - 1, 0)]
            accel = inputs.accel[k] if accel_scale is None else accel_scale.applied(inputs.accel[k])
            accel = accel - state[a.accel_bias] if subtract else accel
            return cascade.translation_input_at(inputs.gyro[k], accel, previous, state)

        dtype = inputs.accel.dtype
        observations = (
            lambda k: jnp.where(gauge, depth_scale * inputs.depth[k], jnp.nan)[None],
            lambda k: cascade.zero_velocity_observations(inputs.rest[k], dtype=dtype),
        )
        return (dynamics, measurements, translation, inputs.t, t_in, observations), None
    bias = attitude_x[:, a.accel_bias] if subtract else jnp.zeros_like(inputs.accel)
    accel = inputs.accel if accel_scale is None else accel_scale.applied(inputs.accel)
    t_in = cascade.translation_input(inputs.gyro, accel - bias, attitude_x)
    zupt = cascade.zero_velocity_observations(inputs.rest, dtype=inputs.accel.dtype)
    observations = (inputs.depth[:, None], zupt)
    return (dynamics, measurements, translation, inputs.t, t_in, observations), bias


@partial(jax.jit, static_argnames=("smoothed", "subtract_bias", "segment"))
def reconstruct_core(
    attitude: ekf.EKFParams,
    translation: ekf.EKFParams,
    inputs: CoreInputs,
    *,
    smoothed: bool = True,
    subtract_bias: bool = True,
    segment: int | None = None,
) -> CoreResult:
    """The cascade of one record: attitude block (+ RTS), translation block (+ RTS).

    ``attitude`` has one measurement model (gravity); ``translation`` two (depth, then ZUPT),
    as built by :func:`prepare`; the blocks run as :func:`attitude_filter` and
    :func:`translation_filter`, through :func:`jaxins.ekf.filter_smooth` (``segment``: its
    segment length; None: its default).  With :attr:`CoreInputs.accel_scale` the translation
    block runs as a batch of four, the record as read and its :data:`VARIANTS`
    (:attr:`CoreResult.translation_variants`; one compilation).
    Pure JAX: ``jax.vmap`` over all three arguments batches records of one length.
    """
    run = partial(ekf.filter_smooth, keep_info=_info_kept, smooth=smoothed, segment=segment)
    a = run(*_attitude_problem(attitude, inputs, lazy=True), keep=_attitude_kept)
    a_x, a_var, a_rot = a.kept
    subtract = subtract_bias and att.ATTITUDE_STATE.has_accel_bias(a_x)

    def translation_run(
        accel_scale: ScaleConsider | None, gauge: bool | Array = True, depth_scale=1.0
    ) -> ekf.SmoothedRun:
        args, _ = _translation_problem(
            translation,
            inputs,
            a_x,
            a.P_first,
            subtract_bias=subtract,
            lazy=True,
            accel_scale=accel_scale,
            gauge=gauge,
            depth_scale=depth_scale,
        )
        return run(*args, keep=_translation_kept, cross=True)

    variants = None
    if inputs.accel_scale is None:
        tr_run = translation_run(None)
    else:  # as read, then the VARIANTS: one batch
        scale = inputs.accel_scale
        zero = jnp.zeros_like(scale.sigma)
        runs = jax.vmap(translation_run)(
            ScaleConsider(
                sigma=jnp.stack([zero, scale.sigma, zero, zero]),
                rest_force=jnp.stack([scale.rest_force] * 4),
                gauge_sigma=jnp.zeros(4, dtype=a_x.dtype),
            ),
            jnp.asarray([True, True, False, True]),
            jnp.asarray([1.0, 1.0, 1.0, 1.0 + GAUGE_SCALE_STEP], dtype=a_x.dtype),
        )
        tr_run = jax.tree.map(lambda leaf: leaf[0], runs)
        variants = _translation_fields(jax.tree.map(lambda leaf: leaf[1:], runs))
    g_info = a.measurements[0]
    h_info = a.measurements[1] if inputs.mag is not None else None
    v_info = a.measurements[-1] if att.ATTITUDE_STATE.has_velocity(a_x) else None
    d_info, z_info = tr_run.measurements
    return CoreResult(
        attitude_x=a_x,
        attitude_bias_variance=a_var,
        attitude_rotation_P=a_rot,
        attitude_P_final=a.P_final,
        **_translation_fields(tr_run),
        accel_bias_subtracted=jnp.asarray(subtract),
        **_infos("gravity", g_info),
        **_infos("depth", d_info),
        **_infos("zupt", z_info),
        **(_infos("heading", h_info) if h_info is not None else {}),
        **(_infos("bound", v_info) if v_info is not None else {}),
        attitude_loglik=a.loglik,
        translation_loglik=tr_run.loglik,
        translation_variants=variants,
    )


def _translation_fields(tr_run: ekf.SmoothedRun) -> dict[str, Array]:
    """The :class:`CoreResult` fields of a translation block's run."""
    x, variance, v_var, s_var, cross = tr_run.kept
    return {
        "translation_x": x,
        "translation_variance": variance,
        "velocity_variance": v_var,
        "speed_variance": s_var,
        "depth_cross_final": cross,
        "translation_P_first": tr_run.P_first,
        "translation_P_final": tr_run.P_final,
        "cross_first": jnp.zeros_like(tr_run.P_first)
        if tr_run.cross_first is None
        else tr_run.cross_first,
    }


def _infos(name: str, info: tuple) -> dict[str, Array]:
    fields = ("innovation", "variance", "nis", "accepted", "gain")
    return {f"{name}_{f}": v for f, v in zip(fields, info, strict=True)}


def _angle_sigma(fun: Callable, q: Array, P_q: Array) -> tuple[Array, Array]:
    """Value of a scalar angle ``fun(q)`` and its 1σ, ``√(∇ᵀ P_q ∇)`` (delta method)."""
    value, grad = jax.value_and_grad(fun)(q)
    return value, jnp.sqrt(jnp.maximum(grad @ P_q @ grad, 0.0))


def _interp(t: Array, tau: Array) -> tuple[Array, Array]:
    """Index ``k`` and weight ``w`` with ``tau = (1 - w) t[k-1] + w t[k]`` (NaN stays NaN)."""
    k = jnp.clip(jnp.searchsorted(t, tau), 1, t.shape[0] - 1)
    span = t[k] - t[k - 1]
    w = jnp.clip((tau - t[k - 1]) / jnp.where(span > 0, span, 1.0), 0.0, 1.0)
    return k, jnp.where(jnp.isfinite(tau), w, jnp.nan)


_PEAK_HALF = 10  # samples each side of the peak in its quadratic fit
#: samples from just before the impact in which :func:`summarize_core` looks for the peak
#: deceleration (the whole record when shorter): 65 s at 1 kHz, far beyond any penetration
_PEAK_WINDOW = 65_536


def _peak(
    rel: Float[Array, " n"], y: Float[Array, " n"], impact: Float[Array, ""], stop: Float[Array, ""]
) -> tuple[Float[Array, ""], Float[Array, ""], Array]:
    """Peak of ``y`` between impact and stop from a local quadratic fit.

    The largest sample of a noisy series overshoots the true peak by about two noise σ, so
    the peak is the vertex of a least-squares parabola through the ``2 × 10 + 1`` samples
    around the largest 5-sample mean (only samples wholly between impact and stop).  Returns
    the peak, its variance per unit noise variance (``x*ᵀ (XᵀX)⁻¹ x*``) and the index of the
    sample nearest the vertex; NaN without an impact.
    """
    n = rel.shape[0]
    dt = jnp.median(jnp.diff(rel))
    end = jnp.where(jnp.isfinite(stop), stop, jnp.inf)
    inside = (rel - dt >= impact) & (rel <= end)
    w = inside.astype(y.dtype)
    kernel = jnp.ones(5, dtype=y.dtype)
    mean5 = jnp.convolve(y * w, kernel, mode="same") / jnp.maximum(
        jnp.convolve(w, kernel, mode="same"), 1.0
    )
    j = jnp.argmax(jnp.where(inside, mean5, -jnp.inf))
    idx = j + jnp.arange(-_PEAK_HALF, _PEAK_HALF + 1)
    ok = (idx >= 0) & (idx < n)
    idx = jnp.clip(idx, 0, n - 1)
    wk = (ok & inside[idx]).astype(y.dtype)
    tau = (rel[idx] - rel[j]) / dt
    X = jnp.stack([jnp.ones_like(tau), tau, tau * tau], axis=1)
    A = (X * wk[:, None]).T @ X + 1e-9 * jnp.eye(3, dtype=y.dtype)
    coef = jnp.linalg.solve(A, (X * wk[:, None]).T @ y[idx])
    vertex = jnp.where(coef[2] < 0, -coef[1] / (2 * jnp.where(coef[2] < 0, coef[2], -1.0)), 0.0)
    vertex = jnp.clip(vertex, -_PEAK_HALF, _PEAK_HALF)
    xv = jnp.stack([jnp.ones_like(vertex), vertex, vertex * vertex])
    peak = xv @ coef
    var = xv @ jnp.linalg.solve(A, xv)
    has = jnp.isfinite(impact) & (jnp.sum(wk) >= 5)
    nearest = jnp.clip(j + jnp.round(vertex).astype(j.dtype), 0, n - 1)
    return jnp.where(has, peak, jnp.nan), jnp.where(has, var, jnp.nan), nearest


#: the results a scale error of the accelerometer moves (:class:`ScaleConsider`)
SCALE_CONSIDERED = (
    "final_depth_m",
    "impact_depth_m",
    "penetration_m",
    "impact_speed_m_s",
    "peak_deceleration_g",
    "final_position_m",
)


#: the translation block's runs besides the record as read (:attr:`CoreResult.translation_variants`)
VARIANTS = ("accelerometer scale error", "without the gauge", "gauge off its scale")
#: the results also given from the IMU alone, ``gaugeless_<name>`` (:func:`summarize_core`)
GAUGELESS = ("penetration_m", "impact_speed_m_s", "final_position_m")
#: the depth gauge's scale error the translation block is also run with, to read the
#: results' change per unit of it (``gauge_scale_<name>``, for :data:`GAUGELESS`)
GAUGE_SCALE_STEP = 0.01
#: a depth gauge whose change of depth between the rests differs from the IMU's alone by
#: more than this many σ of the difference is read as off its scale, or drifting (on 48
#: simulated launches with the gauge exact the largest was 1.6σ)
GAUGE_SCALE_SIGMAS = 3.0
#: a gauge lagging by τ (its lag state's estimate) reads the rest after the stop only once its
#: first-order catching up has settled, after this many τ (e^-5: 0.7 % of the step)
GAUGE_SETTLING = 5.0


@partial(jax.jit, static_argnames=("long_axis",))
def summarize_core(
    core: CoreResult,
    inputs: CoreInputs,
    release: Float[Array, ""],
    impact: Float[Array, ""],
    impact_sigma: Float[Array, ""],
    stop: Float[Array, ""],
    accel_sigma: Float[Array, ""],
    g: Float[Array, ""],
    *,
    long_axis: str = "z",
) -> dict[str, Array]:
    """The scalar results and their 1σ from a :class:`CoreResult` (vmap-able).

    ``inputs``: those :func:`reconstruct_core` ran on.  ``release``, ``impact``, ``stop``:
    event times, s from ``t[0]`` (NaN when unknown; what depends on them is then NaN);
    ``impact_sigma`` the 1σ of the impact time (:func:`jaxins.impact.impact_onset`); it adds
    ``(ḋ σ_τ)²`` (``ḋ``: the sink rate at impact) to the variances of the depth at impact
    and of the penetration, and the change of the speed over ``τ ± σ_τ`` to the impact
    speed's.  With :attr:`CoreInputs.accel_scale` the results in :data:`SCALE_CONSIDERED`
    are computed again from the first of :attr:`CoreResult.translation_variants` and the
    scaled specific force, and the square of each change is added to the variance; and
    those in :data:`GAUGELESS` are also given from the second (without the gauge) as
    ``gaugeless_<name>`` (with ``_sigma``, the scale error's part ``δ`` times the value), for
    :func:`gauge_against_imu`.
    ``accel_sigma``: the accelerometer's per-sample σ (m/s²), for the σ of the peak
    deceleration.  Returns values in degrees, m, m/s, g and s, each
    with a ``<name>_sigma`` entry (NaN where there is none); ``final_position_m`` is the end
    point minus the start (navigation frame, 3 values).  ``start_quaternion`` (no σ) is the
    attitude at the first sample, which fixes the heading of the navigation frame.
    """
    events = (release, impact, impact_sigma, stop, accel_sigma, g)
    out = _summary(core, inputs, events, long_axis=long_axis)
    scale = inputs.accel_scale
    if core.translation_variants is not None and scale is not None:
        accel = jnp.stack([scale.applied(inputs.accel), inputs.accel, inputs.accel])

        def variant(fields: dict[str, Array], accel: Array) -> dict[str, Array]:
            case = core._replace(**fields, translation_variants=None)
            return _summary(case, inputs._replace(accel=accel), events, long_axis=long_axis)

        runs = jax.vmap(variant)(core.translation_variants, accel)
        moved, alone, gauge_scaled = (
            jax.tree.map(lambda leaf, i=i: leaf[i], runs) for i in range(3)
        )
        for key in SCALE_CONSIDERED:
            out[f"{key}_sigma"] = jnp.hypot(out[f"{key}_sigma"], moved[key] - out[key])
        # unaided, the path reads 1 + δ times the true one: the scale error's part is δ times it
        sigma_scale = jnp.max(scale.sigma)
        for key in GAUGELESS:
            out[f"gaugeless_{key}"] = alone[key]
            out[f"gaugeless_{key}_sigma"] = jnp.hypot(
                alone[f"{key}_sigma"], sigma_scale * alone[key]
            )
            out[f"gauge_scale_{key}"] = (gauge_scaled[key] - out[key]) / GAUGE_SCALE_STEP
        gaugeless_x = core.translation_variants["translation_x"][1]
        lag = core.translation_x[-1, _T.gauge_lag] if _T.has_gauge_lag(core.translation_x) else 0
        settled = stop + GAUGE_SETTLING * jnp.abs(lag)
        out.update(_depth_changes(inputs, gaugeless_x, release, settled))
        out["imu_depth_change_m_sigma"] = out["gaugeless_final_position_m_sigma"][2]
        _gauge_scale_checked(out, jnp.asarray(scale.gauge_sigma, dtype=out["final_depth_m"].dtype))
    return out


def _gauge_scale_checked(out: dict[str, Array], declared: Float[Array, ""]) -> None:
    """The gauge's scale against the IMU's (``gauge_depth_change_m`` against
    ``imu_depth_change_m``), as a relative disagreement ``m``, in place.  Within
    :data:`GAUGE_SCALE_SIGMAS` σ of their difference, the results of :data:`GAUGELESS` allow
    for a gauge off its scale by ``|m|``: their change per unit of it (``gauge_scale_<name>``)
    times ``|m|`` is added to their variance (a disagreement the noise may explain, but a
    scale error of that size would move them as much).  Beyond (``gauge_scale_off`` True),
    the penetration, impact speed and end point are the IMU's alone, the final depth's σ
    allows for the gauge's scale off by ``m`` and the depth at impact is the final depth
    minus the penetration.

    The record cannot tell which of the two is off: an IMU whose own scale is off (its clock
    away from the nominal rate the stamps were written from, which stretches the path by
    ``(1 + e)²``, or its accelerometer's scale beyond :class:`ScaleConsider`'s allowance)
    gives the same disagreement, and then each length is ``1 + m`` times the IMU's reading
    of it.  So ``(m x)²`` is added to the variance of each result ``x`` the
    IMU alone gives (beyond), and of the penetration within (the half second in the soil,
    which the gauge hardly sees; the impact speed and the end point follow the gauge through
    the fall).  ``declared``: the gauge's scale 1σ declared (:class:`ScaleConsider`), added
    to the absolute depths' σ and to the gauge-aided results' (within).  Also gives
    ``gauge_against_imu_sigma_m``, the σ of the difference (:func:`gauge_against_imu`)."""
    gauge, imu = out["gauge_depth_change_m"], out["imu_depth_change_m"]
    sd = jnp.hypot(out["gauge_depth_change_m_sigma"], out["imu_depth_change_m_sigma"])
    out["gauge_against_imu_sigma_m"] = sd
    off = gauge / imu - 1.0
    known = jnp.isfinite(off) & jnp.isfinite(sd)
    off = jnp.where(known, off, 0.0)
    flagged = known & gauge_disagrees(gauge, imu, sd)
    for key in GAUGELESS:
        per_scale = out[f"gauge_scale_{key}"]
        widened = jnp.hypot(out[f"{key}_sigma"], jnp.hypot(per_scale * off, per_scale * declared))
        if key == "penetration_m":
            # the soil's half second is the IMU's alone: its own scale off moves it fully
            widened = jnp.hypot(widened, off * out[key])
        alone = out[f"gaugeless_{key}"]
        out[key] = jnp.where(flagged, alone, out[key])
        out[f"{key}_sigma"] = jnp.where(
            flagged, jnp.hypot(out[f"gaugeless_{key}_sigma"], off * alone), widened
        )
    depth, depth_s = out["final_depth_m"], out["final_depth_m_sigma"]
    depth_s = jnp.hypot(
        jnp.where(flagged, jnp.hypot(depth_s, off * depth), depth_s), declared * depth
    )
    out["final_depth_m_sigma"] = depth_s
    pen, pen_s = out["penetration_m"], out["penetration_m_sigma"]
    impact_s = jnp.hypot(out["impact_depth_m_sigma"], declared * out["impact_depth_m"])
    out["impact_depth_m"] = jnp.where(flagged, depth - pen, out["impact_depth_m"])
    out["impact_depth_m_sigma"] = jnp.where(flagged, jnp.hypot(depth_s, pen_s), impact_s)
    out["gauge_scale_off"] = flagged


def gauge_disagrees(gauge, imu, sd):
    """The gauge's change of depth and the IMU's differ beyond :data:`GAUGE_SCALE_SIGMAS` σ
    of their difference (arrays or floats)."""
    return abs(gauge - imu) > GAUGE_SCALE_SIGMAS * sd


def _depth_changes(
    inputs: CoreInputs, x: Float[Array, "n dt"], release: Array, settled: Array
) -> dict[str, Array]:
    """The change of depth from the rest before release to the rest after the stop (the
    means over their ZUPT samples with a depth sample, after ``settled`` s in the rest after),
    m: the gauge's (with the σ of its two means from their scatter) and that of the path
    ``x`` (``imu_depth_change_m``)."""
    rel = inputs.t - inputs.t[0]
    have = inputs.rest & jnp.isfinite(inputs.depth)
    before = (have & (rel < release)).astype(x.dtype)
    after = (have & (rel > settled)).astype(x.dtype)
    gauge = jnp.where(have, inputs.depth, 0.0)
    path = -x[:, _T.depth]

    def mean(y, rows):
        return jnp.sum(y * rows) / jnp.sum(rows)

    def var_of_mean(y, rows):
        n = jnp.sum(rows)
        return jnp.sum((y - mean(y, rows)) ** 2 * rows) / ((n - 1) * n)

    return {
        "gauge_depth_change_m": mean(gauge, after) - mean(gauge, before),
        "gauge_depth_change_m_sigma": jnp.sqrt(
            var_of_mean(gauge, after) + var_of_mean(gauge, before)
        ),
        "imu_depth_change_m": mean(path, after) - mean(path, before),
    }


def _summary(
    core: CoreResult, inputs: CoreInputs, events: tuple[Array, ...], *, long_axis: str
) -> dict[str, Array]:
    """:func:`summarize_core` of one run of the translation block, without its variants
    (``events``: the arguments from ``release`` to ``g``)."""
    release, impact, impact_sigma, stop, accel_sigma, g = events
    t = inputs.t
    rel = t - t[0]
    qs = att.ATTITUDE_STATE.quaternion
    z, vel, pos, bias = _T.depth, _T.velocity, _T.position, _T.accel_bias
    q = core.attitude_x[:, qs]
    P_q_final = core.attitude_P_final[qs, qs]
    x, var = core.translation_x, core.translation_variance
    out: dict[str, Array] = {}

    incl, incl_s = _angle_sigma(lambda qq: quat.inclination(qq, long_axis), q[-1], P_q_final)
    out["final_inclination_deg"] = incl * _DEG
    out["final_inclination_deg_sigma"] = incl_s * _DEG
    az, az_s = _angle_sigma(lambda qq: quat.tilt_azimuth(qq, long_axis), q[-1], P_q_final)
    out["tilt_azimuth_deg"] = az * _DEG
    out["tilt_azimuth_deg_sigma"] = az_s * _DEG

    out["final_depth_m"] = -x[-1, z]
    out["final_depth_m_sigma"] = jnp.sqrt(var[-1, z])

    k, w = _interp(rel, impact)
    sd = jnp.sqrt(var[:, z])
    depth_imp = -((1 - w) * x[k - 1, z] + w * x[k, z])
    # adjacent samples' errors are almost fully correlated: interpolate the σ
    var_imp = ((1 - w) * sd[k - 1] + w * sd[k]) ** 2
    cov_imp_final = (1 - w) * core.depth_cross_final[k - 1] + w * core.depth_cross_final[k]
    var_pen = var[-1, z] + var_imp - 2.0 * cov_imp_final

    def velocity_before(tau):
        """Body velocity at ``tau`` extrapolated from the two samples before it: a sample
        interval that holds the contact already carries part of the soil's deceleration,
        which interpolating across it would read as a lower speed at the impact."""
        kk = jnp.clip(jnp.searchsorted(rel, tau), 2, rel.shape[0] - 1)
        span = rel[kk - 1] - rel[kk - 2]
        rate = (x[kk - 1, vel] - x[kk - 2, vel]) / jnp.where(span > 0, span, 1.0)
        return x[kk - 1, vel] + rate * (tau - rel[kk - 1])

    v = velocity_before(impact)
    sink = -(quat.rotate(q[k], v)[2])
    sigma_tau2 = jnp.where(jnp.isfinite(impact_sigma), impact_sigma**2, 0.0)
    var_timing = (sink**2) * sigma_tau2
    var_imp = var_imp + var_timing
    var_pen = var_pen + var_timing
    out["impact_depth_m"] = depth_imp
    out["impact_depth_m_sigma"] = jnp.sqrt(var_imp)
    out["penetration_m"] = out["final_depth_m"] - depth_imp
    out["penetration_m_sigma"] = jnp.sqrt(jnp.maximum(var_pen, 0.0))

    var_speed = (1 - w) * core.speed_variance[k - 1] + w * core.speed_variance[k]
    speed = jnp.linalg.norm(v)

    def speed_after(tau):
        kk, ww = _interp(rel, tau)
        return jnp.linalg.norm((1 - ww) * x[kk - 1, vel] + ww * x[kk, vel])

    # the impact-time σ moves the speed by its rate across the impact (the soil decelerates
    # the pile after it, the fall hardly changes the speed before it)
    sigma_tau = jnp.sqrt(sigma_tau2)
    speed_step = 0.5 * (
        speed_after(impact + sigma_tau) - jnp.linalg.norm(velocity_before(impact - sigma_tau))
    )
    out["impact_speed_m_s"] = speed
    out["impact_speed_m_s_sigma"] = jnp.sqrt(jnp.maximum(var_speed, 0.0) + speed_step**2)

    M_0 = core.cross_first[pos, pos]
    cov_end = core.translation_P_final[pos, pos] + core.translation_P_first[pos, pos] - M_0 - M_0.T
    displacement = x[-1, pos] - x[0, pos]
    # the translation block takes the attitude as exact (open loop): add the horizontal
    # error a tilt error δθ (navigation frame, at impact) makes of the vertical path,
    # δp = δθ × d, so δp_x = δθ_y d_z and δp_y = -δθ_x d_z
    theta = core.attitude_rotation_P[k]
    cov_end = cov_end.at[0, 0].add(displacement[2] ** 2 * theta[1, 1])
    cov_end = cov_end.at[1, 1].add(displacement[2] ** 2 * theta[0, 0])
    out["final_position_m"] = displacement
    out["final_position_m_sigma"] = jnp.sqrt(jnp.maximum(jnp.diagonal(cov_end), 0.0))

    # deceleration along the path, a·u = (f - b)·e_long - g u_z (u: long axis, navigation)
    # only a window from just before the impact is read: the peak lies between impact and
    # stop, and a whole long record's deceleration would cost ~150 B a sample
    size = min(rel.shape[0], _PEAK_WINDOW)
    start = jnp.clip(
        jnp.searchsorted(rel, jnp.where(jnp.isfinite(impact), impact, 0.0)) - 2 * _PEAK_HALF,
        0,
        rel.shape[0] - size,
    )

    def window(a):
        return lax.dynamic_slice_in_dim(a, start, size)

    e_long = jnp.asarray(quat.long_axis_matrix(long_axis)[:, 2], dtype=x.dtype)
    u_z = quat.rotate(window(q), e_long)[:, 2]
    residual = window(x)[:, bias]
    subtracted = subtracted_accel_bias(core._replace(attitude_x=window(core.attitude_x)))
    decel = ((window(inputs.accel) - subtracted - residual) @ e_long - g * u_z) / g
    peak, peak_var, j = _peak(window(rel), decel, impact, stop)
    j = start + j
    var_b = (e_long * e_long) @ var[j, bias]  # e_long is a body axis: a diagonal element
    out["peak_deceleration_g"] = peak
    out["peak_deceleration_g_sigma"] = jnp.sqrt(peak_var * accel_sigma**2 + var_b) / g
    out["fall_time_s"] = impact - release
    out["fall_time_s_sigma"] = jnp.asarray(jnp.nan, dtype=x.dtype)
    out["impact_time_s"] = impact
    out["impact_time_s_sigma"] = jnp.where(jnp.isfinite(impact), sigma_tau, jnp.nan)
    out["release_time_s"] = release
    out["release_time_s_sigma"] = jnp.asarray(jnp.nan, dtype=x.dtype)
    P_q_impact = quat.quaternion_covariance(q[k], core.attitude_rotation_P[k])
    incl_imp, incl_imp_s = _angle_sigma(
        lambda qq: quat.inclination(qq, long_axis), q[k], P_q_impact
    )
    out["impact_inclination_deg"] = incl_imp * _DEG
    out["impact_inclination_deg_sigma"] = incl_imp_s * _DEG
    out["stop_time_s"] = stop
    out["stop_time_s_sigma"] = jnp.asarray(jnp.nan, dtype=x.dtype)
    # not a result: the attitude at the start, which defines the navigation x axis
    out["start_quaternion"] = q[0]
    return out


# --------------------------------------------------------------------------------------------
# preparing a record


@dataclass(frozen=True)
class Prepared:
    """A record made ready for :func:`reconstruct_core`.

    Attributes:
        record: the record.
        settings: the settings used.
        events: what :func:`jaxins.events.detect_events` found (None for the problem of a
            record tuned as ``jaxins track`` runs it, :func:`tuning.track_setup`).
        problem: the cascade's parameters and inputs (:class:`Problem`; its fields are
            also properties of this object: ``attitude``, ``translation``, ``levels``,
            ``level_sources``, ``inputs``, ``noise``).
        has_depth: the record has depth samples.
        outliers: the isolated outliers excluded (:mod:`jaxins.outliers`).
        consistency: the physical consistency checks that ran
            (:func:`jaxins.consistency.check_launch`).
    """

    record: ImuRecord
    settings: ReconstructSettings
    events: events_mod.LaunchEvents | None
    problem: Problem
    has_depth: bool
    outliers: outliers_mod.Outliers
    consistency: tuple[consistency.Finding, ...]

    @property
    def attitude(self) -> ekf.EKFParams:
        return self.problem.attitude

    @property
    def translation(self) -> ekf.EKFParams:
        return self.problem.translation

    @property
    def levels(self) -> NoiseLevels:
        return self.problem.levels

    @property
    def level_sources(self) -> dict[str, str]:
        return self.problem.level_sources

    @property
    def inputs(self) -> CoreInputs:
        return self.problem.inputs

    @property
    def noise(self) -> dict[str, Any]:
        return self.problem.noise

    @property
    def clock_offset(self) -> float:
        """How much later the filters' clock runs than the signal's, s
        (:meth:`jaxins.sampling.SampleResponse.clock_offset` of the settings' response at
        the record's rate; 0 for interval means)."""
        return self.settings.imu_response.clock_offset(1.0 / self.record.sample_rate)

    @property
    def problems(self) -> tuple[str, ...]:
        """Why the result cannot be trusted: the consistency checks that failed (run with
        ``accept_inconsistent``)."""
        return tuple(f.message for f in self.consistency if not f.passed)

    @property
    def screening_notes(self) -> tuple[list[str], list[str]]:
        """What screening the record found, as notes: the isolated outliers excluded and the
        consistency checks passed only within their floors (:attr:`Finding.doubt`), and one
        ``NOT TRUSTWORTHY: …`` per failed consistency check."""
        found = [self.outliers.note] if self.outliers.note else []
        found += [f.doubt[0].upper() + f.doubt[1:] + "." for f in self.consistency if f.doubt]
        if self.noise["accel_scale_noise_source"] == "record":
            ratio, g = self.noise["rest_force"] / self.settings.g, self.settings.g
            found.append(
                f"At rest the accelerometer reads {ratio:.4g} g, where gravity is {g:.6g} m/s² "
                f"(--g): a scale error of {100 * (ratio - 1):+.2g} % (or a bias along the "
                "vertical far beyond 5 mg), so the allowance for it in the depth, penetration "
                f"and impact speed is raised to {self.noise['accel_scale_noise']:.2g} √s and "
                f"the scale error their σ allow for to {100 * self.noise['accel_scale_sigma']:.2g}"
                " %; check "
                "the accelerometer's unit conversion (1 g is 9.80665 m/s², not 10) or give the "
                "local gravity with --g."
            )
        if self.noise["accel_scale_sigma_source"] == "record too long":
            found.append(
                f"The record has {self.record.n} samples, more than {SCALE_RUNS_UP_TO:,}, so the "
                "σ of the depths, the penetration and the impact speed do not allow for the "
                "accelerometer's scale error"
                + (
                    " or the gauge's given (--gauge-scale-sigma)"
                    if self.settings.translation.get("gauge_scale_sigma", 0.0) > 0
                    else ""
                )
                + ", nor is the depth gauge's scale checked against "
                "the IMU: reconstruct an --interval around the launch for them."
            )
        return found, [f"NOT TRUSTWORTHY: {problem}" for problem in self.problems]

    @property
    def distrust(self) -> str | None:
        """The verdict's ``NOT TRUSTWORTHY: …`` sentence for :attr:`problems` (no full
        stop), or None where every check passed; the summary and the report both use it."""
        if not self.problems:
            return None
        failed = "; ".join(p.rstrip(".") for p in self.problems)
        return f"NOT TRUSTWORTHY: the record's channels contradict each other ({failed})"

    def with_levels(self, levels: NoiseLevels) -> tuple[ekf.EKFParams, ekf.EKFParams]:
        """Both blocks' parameters with other noise levels (pure JAX, differentiable in
        ``levels``; the priors and options stay): what tuning and the report's predictive
        run."""
        return noise_levels.apply_noise_levels(self.attitude, self.translation, levels)

    def summary_args(self) -> tuple:
        """The event and noise arguments of :func:`summarize_core` for this record."""
        ev = self.events
        return (
            jnp.asarray(ev.release_time),
            jnp.asarray(ev.impact_time),
            jnp.asarray(ev.impact_time_sigma),
            jnp.asarray(ev.stop_time),
            jnp.asarray(self.noise["accel_noise"]),
            jnp.asarray(self.settings.g),
        )


_DEPTH_DEFAULT = noise_levels.NOISE_PROPERTIES.translation.depth_sigma.default
#: the level each ``Prepared.noise`` source names
_SOURCES = {
    "gyro_sigma_source": "attitude.gyro_noise_density",
    "accel_sigma_source": "attitude.accel_sigma",
    "depth_sigma_source": "translation.depth_sigma",
    "gyro_bias_walk_source": "attitude.gyro_bias_walk",
    "accel_bias_walk_source": "translation.accel_bias_walk",
}


def _rms(v: Any) -> float:
    return float(np.sqrt(np.mean(np.square(np.asarray(v, dtype=float)))))


def _levels(
    s: ReconstructSettings, measured: Mapping[str, float | None], rate: float
) -> tuple[NoiseLevels, dict[str, str]]:
    """The noise levels: given in the settings, else measured on the record (the white
    noise per sample at the rests of :attr:`NoiseProperties.measured`'s channel, per √Hz
    for a density; a bias walk where the rests of its :attr:`NoiseProperties.raised_by`
    channel show one larger than the default), else the declared default; and where each
    came from (``"given"``, ``"record"``, ``"default"``), keyed ``"block.name"``."""
    values: dict[str, dict[str, Any]] = {"attitude": {}, "translation": {}}
    sources: dict[str, str] = {}
    for e in noise_levels.entries():
        given = getattr(s, e.block)
        sigma = measured.get(e.properties.measured) if e.properties.measured else None
        walk = measured.get(f"{e.properties.raised_by}_walk") if e.properties.raised_by else None
        key = f"{e.block}.{e.name}"
        if e.name in given:
            values[e.block][e.name], sources[key] = given[e.name], "given"
        elif sigma is not None:
            density = e.unit.endswith("√Hz")
            values[e.block][e.name] = sigma / math.sqrt(rate) if density else sigma
            sources[key] = "record"
        elif walk is not None and walk > e.properties.default:
            values[e.block][e.name], sources[key] = walk, "record"
        else:
            sources[key] = "default"
    return noise_levels.levels_from_mapping(values), sources


class HeadingAid(NamedTuple):
    """The magnetometer's heading aid for :func:`build_problem`
    (:class:`jaxins.attitude.HeadingMeasurement`).

    Attributes:
        rows: the samples whose magnetometer reading updates the heading (bool, ``(n,)``).
        sigma: the σ of one reading's heading, rad.
        max_deviation: reject a reading whose ``|m|`` differs from the reference field's by
            more than this (the magnetometer's unit): steel nearby.
        nis_gate: the heading update's NIS gate (χ²₁).
        reference: the reference field, body axes (the magnetometer's unit): the mean of the
            readings over the levelling rows.  :func:`build_problem` turns it to the
            navigation frame by the initial attitude, so the heading stays relative to the
            initial one (the navigation x axis), as without the aid.
    """

    rows: np.ndarray
    sigma: float
    max_deviation: float
    nis_gate: float
    reference: np.ndarray


@partial(jax.jit, static_argnames=("accel_bias", "velocity", "gauge_lag"))
def _build_params(
    level_accel: Float[Array, " 3"],
    heading0: Float[Array, ""],
    gyro_bias0: Float[Array, " 3"],
    bias_block: Float[Array, "3 3"],
    a_kw: dict[str, Float[Array, ""]],
    t_kw: dict[str, Float[Array, ""]],
    d0: Float[Array, ""],
    sigma_z0: Float[Array, ""],
    velocity_sigma0: Float[Array, ""],
    g: Float[Array, ""],
    levels: NoiseLevels,
    heading: tuple[Float[Array, " 3"], Float[Array, ""], Float[Array, ""], Float[Array, ""]] | None,
    *,
    accel_bias: bool,
    velocity: bool = False,
    gauge_lag: bool = False,
) -> tuple[ekf.EKFParams, ekf.EKFParams]:
    """Both blocks' parameters, under one jit (built eagerly they cost a compilation per
    small operation): the priors and model options from the builders, ``Q`` and ``R`` from
    ``levels`` (:func:`jaxins.noise_levels.apply_noise_levels`).  ``heading0``: the start's
    heading (rad, :func:`jaxins.attitude.level_heading`).  ``bias_block``: the
    gyro-bias prior covariance, (rad/s)².  ``heading``: the mean magnetometer reading over
    the levelling rows (body axes), and the :class:`HeadingAid`'s σ, norm gate and NIS
    gate; or None."""
    q0 = att.level_quaternion(level_accel, heading=heading0)
    if heading is not None:
        mag_level, sigma, deviation, gate = heading
        a_kw = {
            **a_kw,
            "magnetometer": att.MagnetometerTheta(
                field_n=quat.rotate(q0, mag_level), max_deviation=deviation
            ),
            "magnetometer_sigma": sigma,
            "heading_only": True,
            "heading_nis_gate": gate,
        }
    pa = att.attitude_params(
        q0=q0, gyro_bias0=gyro_bias0, accel_bias=accel_bias, velocity=velocity, g=g, **a_kw
    )
    b = att.ATTITUDE_STATE.gyro_bias
    pa = pa._replace(P0=pa.P0.at[b, b].set(bias_block))
    zero = jnp.zeros_like(d0)
    t_kw = dict(t_kw)
    lag_sigma0 = t_kw.pop("gauge_lag_sigma0")
    pt = tr.translation_params(
        position0=jnp.stack([zero, zero, -d0]),
        position_sigma0=0.01,
        velocity_sigma0=velocity_sigma0,
        g=g,
        zupt=True,
        depth=True,
        **t_kw,
    )
    if gauge_lag:
        pt = tr.with_gauge_lag(pt, lag_sigma0)
    z = tr.TRANSLATION_STATE.depth
    pt = pt._replace(P0=pt.P0.at[z, z].set(sigma_z0**2))
    return noise_levels.apply_noise_levels(pa, pt, levels)


#: a step longer than :data:`MAX_GAP_IN_MOTION` nominal steps during the launch cannot be
#: integrated as one step; nor one anywhere over which one gyro sample's noise, applied to
#: the whole step while the filter expects the noise of its mean, turns the attitude by
#: more than :data:`MAX_GAP_ROTATION` rad (a 5 s gap at rest moved a final inclination by
#: 5σ, tests/test_hostile_inputs.py)
MAX_GAP_IN_MOTION = 5
MAX_GAP_ROTATION = 1e-3


def check_gaps(t: np.ndarray, ev: events_mod.LaunchEvents) -> None:
    """Refuse gaps the filters cannot integrate across (one sentence, with the fix)."""
    steps = np.diff(t)
    positive = steps[steps > 0]
    if positive.size == 0:
        return
    nominal = float(np.median(positive))
    rel = t[1:] - t[0]  # the end of each step
    in_motion = np.zeros(steps.size, dtype=bool)
    if math.isfinite(ev.release_time):
        end = ev.stop_time if math.isfinite(ev.stop_time) else math.inf
        in_motion = (rel > ev.release_time) & (rel - steps < end)
    unmodelled = ev.gyro_noise * np.maximum(steps - nominal, 0.0)
    bad = (unmodelled > MAX_GAP_ROTATION) | (in_motion & (steps > MAX_GAP_IN_MOTION * nominal))
    if not bad.any():
        return
    k = int(np.argmax(bad))
    fix = (
        "the launch cannot be reconstructed across it"
        if in_motion[k]
        else "keep the part with the launch with --interval T0:T1"
    )
    raise ValueError(
        f"the record has a gap of {steps[k]:.4g} s{' during the launch' if in_motion[k] else ''}"
        f" (from t = {rel[k] - steps[k]:.6g} to {rel[k]:.6g} s, {steps[k] / nominal:.3g} "
        f"nominal steps), which the filters cannot integrate as one step: {fix}"
    )


#: how far the specific force's size at rest may be from ``g`` (a fraction of it) before
#: :func:`accel_scale_allowance` reads the rest as a scale error: a 5 mg accelerometer bias
#: along the vertical (0.5 %) and local gravity's spread about 9.80665 m/s² (9.78 to 9.83,
#: 0.3 %)
REST_FORCE_TOLERANCE = 0.008
#: the scale allowance per unit of scale error beyond that, √s: a constant error over the fall
#: and the penetration integrates to more than a white one of the same density over 1 s
REST_FORCE_ALLOWANCE = 3.0


def accel_scale_allowance(rest_force: float, g: float, k: float) -> float:
    """The translation block's allowance for an accelerometer scale error
    (:attr:`jaxins.translation.TranslationTheta.accel_scale_noise`, √s) on a record whose
    specific force at rest has the size ``rest_force`` (m/s²) where gravity is ``g``: ``k``,
    or :data:`REST_FORCE_ALLOWANCE` times the scale error the rest shows beyond
    :data:`REST_FORCE_TOLERANCE` (a constant error over the fall and the penetration, read as
    a density over 1 s), whichever is the larger."""
    excess = abs(rest_force / g - 1.0) - REST_FORCE_TOLERANCE
    return max(k, REST_FORCE_ALLOWANCE * excess)


def _model_options(
    s: ReconstructSettings, measured: Mapping[str, float | None]
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The blocks' model options (:data:`ATTITUDE_OPTIONS`, :data:`TRANSLATION_OPTIONS`):
    given, else the defaults; the gravity gate from the accelerometer's noise."""
    a_kw = {k: s.attitude.get(k, v) for k, v in ATTITUDE_OPTIONS.items()}
    t_kw = {k: s.translation.get(k, v) for k, v in TRANSLATION_OPTIONS.items()}
    if "nis_gate" in s.translation and "depth_gate" not in s.translation:
        t_kw["depth_gate"] = s.translation["nis_gate"]  # a gate on every update
    if t_kw["accel_scale_rest"] is None:
        t_kw["accel_scale_rest"] = s.g
    if a_kw["gravity_gate"] is None:
        a_kw["gravity_gate"] = max(GRAVITY_GATE_FLOOR, GRAVITY_GATE_SIGMAS * measured["accel"])
    return a_kw, t_kw


def _gyro_bias_prior(
    gyro: np.ndarray,
    accel: np.ndarray,
    rest: np.ndarray,
    measured: Mapping[str, float | None],
    a_kw: Mapping[str, Any],
) -> tuple[np.ndarray, np.ndarray]:
    """The gyro biases' prior from the rests: their mean rate there and its covariance,
    (rad/s)²; without a rest, zero with the datasheet σ."""
    sigma_h = a_kw["gyro_bias_sigma0"]
    if not rest.any():
        return np.zeros(3), sigma_h**2 * np.eye(3)
    up = accel[rest].mean(axis=0)
    up = up / np.linalg.norm(up)
    # the rest mean fixes the bias along the vertical, which gravity never sees: its σ is
    # that of the mean of the record's gyro noise, whatever level the filter then uses
    sigma_v = math.sqrt(measured["gyro"] ** 2 / rest.sum() + EARTH_RATE**2)
    bias_block = sigma_h**2 * np.eye(3) + (sigma_v**2 - sigma_h**2) * np.outer(up, up)
    return gyro[rest].mean(axis=0), bias_block


def gauge_interval(t: Float[np.ndarray, " n"], depth: Float[np.ndarray, " n"]) -> float:
    """The gauge's sample interval, s: the median step between its samples (0 with fewer
    than two)."""
    stamps = np.asarray(t, dtype=float)[np.isfinite(depth)]
    steps = np.diff(stamps)
    steps = steps[steps > 0]
    return float(np.median(steps)) if steps.size else 0.0


def _depth_prior(depth: np.ndarray, measured: Mapping[str, float | None]) -> tuple[float, float]:
    """The initial depth (m) and its σ: the first gauge sample, loose (10 gauge σ, at least
    1 m; the gauge samples then decide); 0 ± 0.01 m without a gauge."""
    finite = np.isfinite(depth)
    if not finite.any():
        return 0.0, 0.01
    gauge = measured["depth"] if measured["depth"] is not None else _DEPTH_DEFAULT
    return float(depth[finite][0]), max(10.0 * gauge, 1.0)


class Problem(NamedTuple):
    """The cascade's parameters and inputs for one record (:func:`build_problem`).

    Attributes:
        attitude, translation: the blocks' parameters (gravity; depth then ZUPT).
        levels: the noise levels in them (:mod:`jaxins.noise_levels`; other levels give
            other parameters through :meth:`Prepared.with_levels`).
        level_sources: where each level came from, keyed ``"block.name"``: ``"given"``,
            ``"record"`` (measured at the rests) or ``"default"``.
        inputs: the core's inputs.
        noise: the noise levels used (SI units): ``accel_sigma`` (per sample),
            ``accel_noise`` (the accelerometer's own per-sample noise at the rests, for the
            σ of the peak deceleration), ``gyro_sigma`` (per sample), ``depth_sigma``,
            ``gyro_bias_walk`` (rad/s/√s), ``accel_bias_walk`` (m/s²/√s, the translation
            block's), ``rest_force`` (the specific force's mean size at the rests, m/s², or
            None), ``accel_scale_noise`` (the translation block's scale allowance, √s:
            :func:`accel_scale_allowance`; ``"record"`` where the rests raised it),
            ``accel_scale_sigma`` (the long axis's scale-factor 1σ the results allow for,
            :class:`ScaleConsider`),
            ``rate_hz`` and where each came from
            (``*_source``: ``"record"``, ``"given"`` or ``"default"``).
        gyro_clip: where the gyro clipped at its range (:func:`gyro_clip_levels`).
        gyro_shortfall: the rate filled in on its clipped samples, rad/s per axis
            (:func:`jaxins.clipping.fill_shortfall`), or None: nothing filled in.
    """

    attitude: ekf.EKFParams
    translation: ekf.EKFParams
    levels: NoiseLevels
    level_sources: dict[str, str]
    inputs: CoreInputs
    noise: dict[str, Any]
    gyro_clip: clipping.ClipLevels
    gyro_shortfall: Float[np.ndarray, " 3"] | None = None


#: the longest record whose translation block also runs with the scale errors and without
#: the gauge (:class:`ScaleConsider`, :func:`gauge_against_imu`): three more runs kept in
#: full (:data:`BYTES_PER_SAMPLE`), 1.4 GB more at this length; beyond, a note says their σ
#: do not allow for them.  A launch logged from the deck (an hour at 100-250 Hz) is 0.4 to
#: 0.9 million samples.
SCALE_RUNS_UP_TO = 1_000_000


#: the velocity prior's 1σ, m/s, of a record that starts with the pile heaving on its wire:
#: a heave of 2 m at a 5 s period peaks at 2.5 m/s (a wide 30 m/s, as for a record that
#: starts in the fall, made the translation block's variances span 10¹¹, and a 30 Hz launch's
#: predicted covariance lost its positive definiteness through the impact)
HANG_SPEED_SIGMA = 3.0


def build_problem(
    record: ImuRecord,
    settings: ReconstructSettings,
    *,
    rest: Bool[np.ndarray, " n"],
    gravity_rows: Bool[np.ndarray, " n"],
    level_rows: Bool[np.ndarray, " n"] | None,
    at_rest_start: bool,
    hanging_start: bool = False,
    zupt_rows: Bool[np.ndarray, " n"] | None = None,
    heading: HeadingAid | None = None,
    gravity_scale: Float[np.ndarray, " n"] | None = None,
    gyro_clip: clipping.ClipLevels | None = None,
    gyro_shortfall: Float[np.ndarray, " 3"] | None = None,
    noise_taus: tuple[float, ...] = NOISE_TAUS_S,
    walk_taus: tuple[float, ...] = WALK_TAUS_S,
    consider_runs: bool = True,
) -> Problem:
    """The one builder of the cascade for any record, given where it is at rest.

    ``rest``: the samples at rest (zero-velocity updates; the noise levels and the gyro-bias
    prior are measured there); ``gravity_rows``: the samples whose specific force the
    attitude block may read as gravity (the gravity gate and any NIS gate apply on top);
    ``level_rows``: the samples to level the initial attitude on, or None for the first 10
    with a wide (20°) tilt prior; ``at_rest_start``: the record starts at rest (velocity
    prior 0.01 m/s, else 30 m/s, or :data:`HANG_SPEED_SIGMA` where ``hanging_start``: it
    starts with the pile heaving on its wire); ``zupt_rows``: the zero-velocity updates (default
    ``rest``); ``heading``: the magnetometer's heading aid (:class:`HeadingAid`), or None;
    ``gravity_scale``: :attr:`CoreInputs.gravity_scale` (default 1); ``gyro_clip``: where the
    gyro clipped (default: :func:`gyro_clip_levels` of the record), and ``gyro_shortfall``
    what was filled in there (rad/s per axis, or None: nothing); ``noise_taus``: the
    averaging times over which the rests' noise is also measured
    (:func:`jaxins.rest_noise.measure_noise`; ``()``: consecutive samples only), and
    ``walk_taus`` those at which their bias walks may raise the walks' levels (``()``: the
    defaults stand); ``consider_runs``: also run the translation block with the
    accelerometer's scale error, without the gauge and with the gauge off its scale
    (:attr:`CoreInputs.accel_scale`; not beyond :data:`SCALE_RUNS_UP_TO` samples).
    :func:`prepare` (launches) and :func:`jaxins.tracking.track` (any record) call it.
    """
    s = settings
    t = np.asarray(record.t, dtype=float)
    gyro = np.asarray(record.gyro, dtype=float)
    accel = np.asarray(record.accel, dtype=float)
    n = t.shape[0]
    depth = np.full(n, np.nan) if record.depth is None else np.asarray(record.depth, dtype=float)
    rate = record.sample_rate
    measured = measure_noise(
        gyro, accel, depth, rest, rate=rate, taus=noise_taus, walk_taus=walk_taus
    )
    levels, level_sources = _levels(s, measured, rate)
    a_kw, t_kw = _model_options(s, measured)
    still = rest & np.isfinite(accel).all(axis=1)
    rest_force = float(np.mean(np.linalg.norm(accel[still], axis=1))) if still.any() else None
    scale_source = "given" if "accel_scale_noise" in s.translation else "default"
    if rest_force is not None and scale_source == "default":
        k = accel_scale_allowance(rest_force, s.g, t_kw["accel_scale_noise"])
        scale_source = "record" if k > t_kw["accel_scale_noise"] else scale_source
        t_kw["accel_scale_noise"] = k
    clip = gyro_clip_levels(record, s) if gyro_clip is None else gyro_clip
    a_kw["gyro_clip_low"], a_kw["gyro_clip_high"] = clip.low, clip.high
    if clip.axes:  # the rotation about a clipped axis is unknown, so is the heading
        a_kw["heading_sigma_max"] = max(a_kw["heading_sigma_max"], math.pi)
    if t_kw["depth_timing"] is None:
        t_kw["depth_timing"] = max(DEPTH_TIMING, 0.5 * gauge_interval(t, depth))
    scale_sigma = float(t_kw.pop("accel_scale_sigma"))
    gauge_sigma = float(t_kw.pop("gauge_scale_sigma"))
    accel_scale = None
    consider_source = "given" if "accel_scale_sigma" in s.translation else "default"
    if scale_source == "record" and consider_source == "default":
        # the rests show the scale error itself: what the peak deceleration reads off by
        scale_sigma = max(scale_sigma, abs(rest_force / s.g - 1.0))
        consider_source = "record"
    if consider_runs and n > SCALE_RUNS_UP_TO:
        scale_sigma, consider_source, consider_runs = 0.0, "record too long", False
    if consider_runs:
        long_axis = quat.long_axis_matrix(s.long_axis)[:, 2]
        accel_scale = ScaleConsider(
            sigma=jnp.asarray(scale_sigma * np.abs(long_axis)),
            rest_force=jnp.asarray(accel[still].mean(axis=0) if still.any() else np.zeros(3)),
            gauge_sigma=jnp.asarray(gauge_sigma),
        )
    noise: dict[str, Any] = {
        "rate_hz": rate,
        "accel_sigma": _rms(levels.attitude.accel_sigma),
        "accel_noise": measured["accel"],
        "gyro_sigma": _rms(levels.attitude.gyro_noise_density) * math.sqrt(rate),
        "depth_sigma": _rms(levels.translation.depth_sigma),
        "gyro_bias_walk": _rms(levels.attitude.gyro_bias_walk),
        "accel_bias_walk": _rms(levels.translation.accel_bias_walk),
        "rest_force": rest_force,
        "accel_scale_noise": float(t_kw["accel_scale_noise"]),
        "accel_scale_noise_source": scale_source,
        "accel_scale_sigma": scale_sigma,
        "gauge_scale_sigma": gauge_sigma if consider_runs else 0.0,
        "accel_scale_sigma_source": consider_source,
        **{key: level_sources[level] for key, level in _SOURCES.items()},
    }
    if level_rows is None:
        level_rows = np.zeros(n, dtype=bool)
        level_rows[: min(10, n)] = True
        a_kw["tilt_sigma0"] = max(a_kw["tilt_sigma0"], math.radians(20.0))
    gyro_bias0, bias_block = _gyro_bias_prior(gyro, accel, rest, measured, a_kw)
    d0, sigma_z0 = _depth_prior(depth, measured)
    mag_rows = None
    heading_args = None
    if heading is not None:
        mag = np.asarray(record.mag, dtype=float)
        mag_rows = np.asarray(heading.rows, dtype=bool) & np.isfinite(mag).all(axis=1)
        heading_args = (
            np.asarray(heading.reference, dtype=float),
            heading.sigma,
            heading.max_deviation,
            heading.nis_gate,
        )
    level_accel = accel[level_rows].mean(axis=0)
    pa, pt = _build_params(
        level_accel,
        att.level_heading(level_accel, s.long_axis),
        gyro_bias0,
        bias_block,
        a_kw,
        t_kw,
        d0,
        sigma_z0,
        0.01 if at_rest_start else HANG_SPEED_SIGMA if hanging_start else 30.0,
        s.g,
        levels,
        heading_args,
        accel_bias=s.accel_bias_states,
        velocity=math.isfinite(a_kw["velocity_bound"]),
        gauge_lag=bool(np.isfinite(depth).any()) and t_kw["gauge_lag_sigma0"] > 0,
    )
    # device_put of an aligned float64 array shares the record's memory (no second copy)
    inputs = CoreInputs(
        t=jax.device_put(aligned(t)),
        gyro=jax.device_put(aligned(gyro)),
        accel=jax.device_put(aligned(accel)),
        gravity_rows=jnp.asarray(gravity_rows & np.isfinite(accel).all(axis=1)),
        depth=jax.device_put(aligned(depth)),
        rest=jnp.asarray(rest if zupt_rows is None else zupt_rows),
        bias_floor=jnp.asarray(s.residual_bias_floor),
        gravity_scale=jax.device_put(
            aligned(np.ones(n) if gravity_scale is None else np.asarray(gravity_scale, float))
        ),
        mag=None if mag_rows is None else jnp.asarray(np.where(mag_rows[:, None], mag, np.nan)),
        gyro_step_noise=None
        if not s.imu_response.unresolved_steps
        else jax.device_put(aligned(step_noise(t, gyro, measured["gyro"]))),
        accel_scale=accel_scale,
    )
    return Problem(pa, pt, levels, level_sources, inputs, noise, clip, gyro_shortfall)


def gyro_clip_levels(record: ImuRecord, settings: ReconstructSettings) -> clipping.ClipLevels:
    """Where the record's gyro clipped at its range (``settings.gyro_range``, else found from
    the data: :func:`jaxins.clipping.clip_levels`)."""
    return clipping.clip_levels(record.gyro, full_scale=settings.gyro_range)


def gyro_clip_note(
    t: Float[np.ndarray, " n"], gyro: Float[np.ndarray, "n 3"], clip: clipping.ClipLevels
) -> str:
    """What clipped, where: "the gyro clipped at its range on N samples (t = a to b s; axis x
    at ±250 °/s)"; "" where nothing clipped."""
    if not clip.axes:
        return ""
    mask = clip.mask(gyro)
    rows = np.flatnonzero(mask.any(axis=1))
    rel = np.asarray(t, dtype=float) - float(t[0])
    axes = []
    for i in clip.axes:
        levels = [v for v in (clip.low[i], clip.high[i]) if math.isfinite(v)]
        scale = " or ".join(f"{math.degrees(v):+.4g}" for v in levels)
        count = f" on {int(mask[:, i].sum())} samples" if len(clip.axes) > 1 else ""
        axes.append(f"body {'xyz'[i]} at {scale} °/s{count}")
    return (
        f"the gyro clipped at its range on {rows.size} samples (t = {rel[rows[0]]:.3f} to "
        f"{rel[rows[-1]]:.3f} s; {', '.join(axes)}), so the rotation about "
        f"{'that axis' if len(clip.axes) == 1 else 'those axes'} there is unknown"
    )


def heave_removed(
    t: Float[np.ndarray, " n"], accel: Float[np.ndarray, "n 3"], ev: events_mod.LaunchEvents
) -> Float[np.ndarray, " n"] | None:
    """:attr:`CoreInputs.gravity_scale` of a launch whose pile moved while hanging
    (:attr:`jaxins.events.LaunchEvents.moving_hang`; None where it did not).

    A pile heaving on its wire is accelerated along gravity, so its specific force keeps
    gravity's direction while its size swings with the heave.  Over the moving hang each
    reading is scaled to the size of the specific force at rest (the still rest after the
    stop, else the hang's own mean), divided by its size averaged over a centred 0.5 s: the
    attitude block reads the direction, and its accelerometer bias is not dragged by the
    heave.  The specific force the translation block integrates is not changed.
    """
    if ev.moving_hang is None:
        return None
    rel = t - t[0]
    size = np.linalg.norm(accel, axis=1)
    finite = np.isfinite(size)
    rows = (rel >= ev.moving_hang[0]) & (rel <= ev.moving_hang[1]) & finite
    after = ev.rest_masks(t)[1] & finite if ev.rest_after else rows
    level = float(np.mean(size[after]))
    steps = np.diff(rel)
    half = max(round(0.25 / float(np.median(steps[steps > 0]))), 1)
    kernel = np.ones(2 * half + 1)
    sums = np.convolve(np.where(rows, size, 0.0), kernel, mode="same")
    counts = np.convolve(rows.astype(float), kernel, mode="same")
    scale = np.ones(t.shape[0])
    scale[rows] = level * counts[rows] / sums[rows]
    return scale


def _shortfall_filled(
    record: ImuRecord, ev: events_mod.LaunchEvents, clip: clipping.ClipLevels
) -> tuple[ImuRecord, Float[np.ndarray, " 3"] | None]:
    """The record with the clipped gyro's shortfall filled in between the rests
    (:func:`jaxins.clipping.fill_shortfall`), and that shortfall (rad/s per axis); the
    record as it is and None where nothing clipped or a rest is missing."""
    if not clip.axes:
        return record, None
    before, after = ev.rest_masks(record.t)
    if not (before.any() and after.any()):
        return record, None
    gyro, accel = np.asarray(record.gyro), np.asarray(record.accel)
    filled, shortfall = clipping.fill_shortfall(
        record.t,
        gyro,
        clip,
        start=int(np.flatnonzero(before)[-1]),
        stop=int(np.flatnonzero(after)[0]),
        up_start=accel[before].mean(axis=0),
        up_stop=accel[after].mean(axis=0),
        gyro_bias=0.5 * (gyro[before].mean(axis=0) + gyro[after].mean(axis=0)),
    )
    return dataclasses.replace(record, gyro=filled), shortfall


def prepare(record: ImuRecord, settings: ReconstructSettings | None = None) -> Prepared:
    """Events, noise levels, priors and masks of a launch record for
    :func:`reconstruct_core`.

    See the module docstring for the choices; the priors come from the rests: the attitude
    from the mean specific force over the rest before release (or the whole record if it is
    static), the gyro biases from the gyro's mean over the rests, the depth from the first
    gauge sample with a loose σ (10 gauge σ, the gauge samples then decide).
    """
    s = ReconstructSettings() if settings is None else settings
    if record.n < 10:
        raise ValueError(f"the record has {record.n} samples, too few to reconstruct")
    if math.isfinite(s.attitude.get("velocity_bound", math.inf)):
        raise ValueError(
            "the velocity bound is for a body that stays within reach (jaxins track "
            "--velocity-bound): a launch falls, and its velocity is not near zero"
        )
    outliers = outliers_mod.screen(record)
    record = outliers_mod.exclude(record, outliers)
    t = np.asarray(record.t, dtype=float)
    ev = events_mod.detect_events(
        t,
        record.gyro,
        record.accel,
        long_axis=s.long_axis,
        g=s.g,
        accel_range=s.accel_range,
        response=s.imu_response,
    )
    check_gaps(t, ev)
    clip = gyro_clip_levels(record, s)
    findings = consistency.require_consistent(
        record, ev, g=s.g, accept=s.accept_inconsistent, gyro_clip=clip, long_axis=s.long_axis
    )
    before, after = ev.rest_masks(t)
    rest = before | after
    record, shortfall = _shortfall_filled(record, ev, clip)
    level_rows = before if ev.rest_before is not None else (rest if ev.static else None)
    gravity_rows = np.ones(t.shape[0], dtype=bool) if s.gravity_in_motion else ~ev.motion_mask(t)
    problem = build_problem(
        record,
        s,
        rest=rest,
        gravity_rows=gravity_rows & ~outliers.imu_samples,
        level_rows=level_rows,
        at_rest_start=ev.rest_before is not None or ev.static,
        hanging_start=ev.moving_hang is not None and ev.moving_hang[0] <= 0.0,
        gravity_scale=heave_removed(t, record.accel, ev),
        gyro_clip=clip,
        gyro_shortfall=shortfall,
    )
    return Prepared(
        record=record,
        settings=s,
        events=ev,
        problem=problem,
        has_depth=record.depth is not None and bool(np.isfinite(record.depth).any()),
        outliers=outliers,
        consistency=findings,
    )


# --------------------------------------------------------------------------------------------
# results


@dataclass(frozen=True)
class Reconstruction:
    """What :func:`reconstruct` found.

    Attributes:
        values: each of :data:`RESULT_KEYS` plus ``fall_time_s`` and ``peak_deceleration_g``
            (None where it could not be estimated; ``final_position_m`` is a list of 3).
        sigma: their 1σ (None where unknown).
        notes: one sentence for each thing that could not be estimated, and why.
        verdict: the final inclination against the tolerance: ``"within"`` (estimate plus
            2σ inside it), ``"outside"`` (estimate minus 2σ beyond it), ``"marginal"``,
            ``"unknown"``, or ``"untrustworthy"`` when a consistency check failed and the
            record was run anyway (:attr:`Prepared.problems`).
        prepared: the inputs (events, parameters, noise levels).
        core: the arrays of :func:`reconstruct_core` (NumPy).
        timing: seconds spent: ``events``, ``compile``, ``run``.
        gauge_check: the depth gauge's change of depth between the rests, the IMU's alone and
            the σ of their difference, m (:func:`gauge_against_imu`), or None.
    """

    values: dict[str, Any]
    sigma: dict[str, Any]
    notes: tuple[str, ...]
    verdict: str
    prepared: Prepared
    core: CoreResult
    timing: dict[str, float]
    gauge_check: tuple[float, float, float] | None = None

    @property
    def events(self) -> events_mod.LaunchEvents:
        return self.prepared.events

    @property
    def gauge_lag(self) -> tuple[float, float] | None:
        """The depth gauge's lag behind the IMU's signal and its 1σ, s, where it is a state
        of the translation block (:class:`jaxins.translation.DepthMeasurement`, whose lag is
        behind the filters' clock, :attr:`Prepared.clock_offset` later); else None."""
        x, var = self.core.translation_x, self.core.translation_variance
        if not _T.has_gauge_lag(x):
            return None
        k = _T.gauge_lag
        lag = float(x[-1, k]) + self.prepared.clock_offset
        return lag, float(math.sqrt(max(float(var[-1, k]), 0.0)))

    def to_json(self) -> dict[str, Any]:
        """The JSON result: :data:`RESULT_KEYS` (and :data:`TIP_KEYS` with a tip offset) and
        ``sigma`` (same keys)."""
        keys = RESULT_KEYS + tuple(k for k in TIP_KEYS if k in self.values)
        out: dict[str, Any] = {key: self.values[key] for key in keys}
        out["sigma"] = {key: self.sigma[key] for key in keys}
        return out

    def details(self) -> dict[str, Any]:
        """Everything reported, for ``result.json``: values, sigma, the extra results, the
        events and rests, the verdict, noise levels, notes and timings."""
        ev = self.events
        return {
            "values": self.values,
            "sigma": self.sigma,
            "mode": "smoothed" if self.prepared.settings.smoothed else "filtered",
            "verdict": self.verdict,
            "trustworthy": not self.prepared.problems,
            "consistency": [f._asdict() for f in self.prepared.consistency],
            "outliers": {
                name: rows.tolist()
                for name, rows in (
                    *self.prepared.outliers.imu.items(),
                    ("depth", self.prepared.outliers.depth),
                )
                if rows.size
            },
            "tolerance_deg": self.prepared.settings.tolerance_deg,
            "long_axis": self.prepared.settings.long_axis,
            "imu_response": self.prepared.settings.imu_response.to_json(),
            "rest_before_s": list(ev.rest_before) if ev.rest_before else None,
            "rest_after_s": list(ev.rest_after) if ev.rest_after else None,
            "static": ev.static,
            "saturated_samples": ev.saturated,
            "gauge_against_imu_m": None
            if self.gauge_check is None
            else dict(zip(("gauge", "imu", "sigma"), self.gauge_check, strict=True)),
            "gauge_lag_s": None
            if self.gauge_lag is None
            else dict(zip(("value", "sigma"), self.gauge_lag, strict=True)),
            "peak_specific_force_g": _finite(ev.peak_specific_force / self.prepared.settings.g),
            "noise": self.prepared.noise,
            "levels": noise_levels.levels_to_mapping(self.prepared.levels),
            "level_sources": self.prepared.level_sources,
            "loglik": {
                "attitude": float(self.core.attitude_loglik),
                "translation": float(self.core.translation_loglik),
            },
            "notes": list(self.notes),
            "timing_s": self.timing,
        }

    @cached_property
    def _columns(self) -> dict[str, np.ndarray]:
        return _trajectory(self, slice(None))

    def trajectory(self, rows: slice | np.ndarray | None = None) -> dict[str, np.ndarray]:
        """The reconstructed trajectory as columns (see :func:`write_trajectory`), of every
        sample or of the samples ``rows`` (a slice or indices: computed for those alone)."""
        return dict(self._columns) if rows is None else _trajectory(self, rows)


#: peak memory of :func:`reconstruct` per sample, bytes: with every step's covariances
#: stored (smoothed records of up to :data:`jaxins.ekf.SEGMENTED_FROM` samples), with only
#: what :class:`CoreResult` keeps (longer records, and the forward filter alone), and what
#: the translation block's :data:`VARIANTS` add to the latter (up to
#: :data:`SCALE_RUNS_UP_TO` samples); measured, README
BYTES_PER_SAMPLE = {"stored": 9.5e3, "kept": 0.65e3, "variants": 1.4e3}
#: and what it needs whatever the record's length (JAX, XLA, compiled programs), bytes
BASE_BYTES = 0.9e9


def memory_needed(n: int, *, smoothed: bool = True, variants: bool | None = None) -> float:
    """Peak memory of :func:`reconstruct` on ``n`` samples, bytes (:data:`BYTES_PER_SAMPLE`);
    ``variants``: the translation block's :data:`VARIANTS` run (default: up to
    :data:`SCALE_RUNS_UP_TO` samples)."""
    if smoothed and n <= ekf.SEGMENTED_FROM:
        return BASE_BYTES + BYTES_PER_SAMPLE["stored"] * n
    variants = n <= SCALE_RUNS_UP_TO if variants is None else variants
    per_sample = BYTES_PER_SAMPLE["kept"] + variants * BYTES_PER_SAMPLE["variants"]
    return BASE_BYTES + per_sample * n


def available_memory() -> float | None:
    """Memory the system can give this process now (``MemAvailable``), bytes; None where
    unknown."""
    try:
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024.0
    except OSError:
        pass
    return None


def check_memory(prep: Prepared, available: float | None = None) -> None:
    """Refuse up front (one sentence) a record too long for the memory available, naming an
    ``--interval`` around the launch that would fit."""
    available = available_memory() if available is None else available
    s, n = prep.settings, prep.record.n
    variants = prep.inputs.accel_scale is not None
    need = memory_needed(n, smoothed=s.smoothed, variants=variants)
    if available is None or need <= available:
        return
    ev = prep.events
    hint = "cut it to the launch with --interval T0:T1 (s from its first stamp)"
    if math.isfinite(ev.release_time) and math.isfinite(ev.stop_time):
        hint += (
            f", e.g. --interval {max(ev.release_time - 60.0, 0.0):.0f}:{ev.stop_time + 60.0:.0f}"
            " (a minute of rest on each side of the release and the stop)"
        )
    room, per = available - BASE_BYTES, BYTES_PER_SAMPLE
    # the longest record that fits, over the three regimes of memory_needed
    candidates = (
        min(room / per["stored"], ekf.SEGMENTED_FROM),
        min(room / (per["kept"] + per["variants"]), SCALE_RUNS_UP_TO),
        room / per["kept"],
    )
    fits = max(
        (int(m) for m in candidates if memory_needed(int(m), smoothed=s.smoothed) <= available),
        default=0,
    )
    raise ValueError(
        f"the record has {n} samples; reconstructing it needs about {need / 1e9:.3g} GB of "
        f"memory, more than the {available / 1e9:.3g} GB available (about {max(fits, 0)} "
        f"samples fit): {hint}"
    )


#: :func:`check_health` checks the covariances of every sample up to this many, and of a
#: regular subset of this many (the last sample included) beyond
HEALTH_SAMPLES = 100_000


def unhealthy_samples(
    core: CoreResult, *, xp: Any = jnp
) -> tuple[Bool[Array, " n"], Bool[Array, " n"]]:
    """Per sample of ``core``: a state or kept variance not finite; a kept variance below
    zero beyond round-off (:func:`jaxins.precision.health_rtol` of the largest).  ``xp``:
    the array library, JAX (traceable, so that a batch under ``jax.vmap`` is judged by the
    rule :func:`check_health` applies) or NumPy (``check_health``'s, on the host, where JAX's
    eager operations would first compile a program each: 1.3 s on a 60 s launch)."""
    per_sample = ("attitude_x", "attitude_bias_variance", "attitude_rotation_P")
    per_sample += ("translation_x", "translation_variance")
    n = core.attitude_x.shape[0]
    nonfinite = xp.zeros(n, dtype=bool)
    for field_ in per_sample:
        values = xp.asarray(getattr(core, field_))
        nonfinite |= ~xp.isfinite(values.reshape(n, -1)).all(axis=1)
    rtol = health_rtol(core.attitude_x.dtype)
    negative = xp.zeros(n, dtype=bool)
    for field_ in ("attitude_bias_variance", "translation_variance"):
        var = xp.asarray(getattr(core, field_))
        lowest = var.min(axis=1)
        scale = xp.maximum(xp.maximum(var.max(axis=1), -lowest), xp.finfo(var.dtype).tiny)
        negative |= lowest / scale < -rtol
    return nonfinite, negative


def check_health(core: CoreResult, t: np.ndarray) -> None:
    """Refuse a filter output whose states are not finite or whose covariances are not
    symmetric positive semi-definite (:func:`jaxins.precision.covariance_health`: the
    rotation error's at every sample up to :data:`HEALTH_SAMPLES` and a regular subset
    beyond, the full ones at the ends; and no variance below zero), with one sentence; in
    float32 that is how a long record fails."""
    nonfinite, negative = unhealthy_samples(core, xp=np)
    problem = None
    if nonfinite.any():
        k = int(np.argmax(nonfinite))
        problem = "the filters' states became non-finite"
    elif negative.any():
        k = int(np.argmax(negative))
        problem = "the filters' covariances broke down (a negative variance)"
    if problem is None:
        rows = np.unique(np.linspace(0, t.size - 1, min(t.size, HEALTH_SAMPLES)).astype(int))
        checks = (
            (np.asarray(core.attitude_rotation_P)[rows], rows),
            (np.asarray(core.attitude_P_final)[None], [t.size - 1]),
            (np.asarray(core.translation_P_first)[None], [0]),
            (np.asarray(core.translation_P_final)[None], [t.size - 1]),
        )
        for P, where in checks:
            unhealthy = covariance_health(P)
            if unhealthy is not None:
                k = int(where[unhealthy[0]])
                problem = f"the filters' covariances broke down ({unhealthy[1]})"
                break
    if problem is None:
        return
    hint = (
        "report the record to the jaxins developers"
        if np.asarray(core.attitude_x).dtype == np.float64
        else "the filters ran in float32 (JAXINS_X64=0, or a program that did not call "
        "jaxins.enable_float64()): run in float64"
    )
    raise ValueError(
        f"{problem} at t = {t[k] - t[0]:.4g} s (sample {k + 1} of {t.size}), so no result "
        f"can be given; {hint}"
    )


def _finite(x: float) -> float | None:
    return float(x) if x is not None and math.isfinite(x) else None


def probability_over(value: float | None, sigma: float | None, limit: float) -> float | None:
    """P(x > limit) for x ~ N(value, sigma²); None where either is unknown."""
    if value is None or sigma is None:
        return None
    if sigma <= 0:
        return float(value > limit)
    return 0.5 * math.erfc((limit - value) / (sigma * math.sqrt(2.0)))


def inclination_interval(
    value: float, sigma: float, *, probability: float = 0.95
) -> tuple[float, float]:
    """The final inclination's confidence interval, degrees (or any angle unit of ``value``).

    The inclination is the size of the long axis's tilt, a 2-D vector estimated with an
    isotropic Gaussian error of ``sigma`` per axis, so the estimate's size follows a Rice
    distribution about the true inclination.  Near the vertical ``value ± 1.96σ`` runs below
    zero and holds the truth in only 85 % of records at a true 0; this is the Neyman
    interval of that family: the true inclinations under which ``value`` lies in the central
    ``probability`` of the Rice distribution (from 0 where even a vertical pile would give a
    size this large; below a size of σ, with the upper end it has at σ).  Far from the
    vertical it is ``value ± 1.96σ``, and from 30σ on it is taken as that (the Rice family's
    shift there is below σ/60, and its distribution function loses precision further out).
    """
    from scipy.optimize import brentq
    from scipy.stats import norm, rice

    tail = 0.5 * (1.0 - probability)
    if value >= 30.0 * sigma:
        half = float(norm.isf(tail)) * sigma
        return value - half, value + half

    def cdf(x: float, true: float) -> float:
        return float(rice.cdf(x, true / sigma, scale=sigma))

    low = 0.0
    if cdf(value, 0.0) > 1.0 - tail:
        low = brentq(lambda true: cdf(value, true) - (1.0 - tail), 0.0, value)
    # an estimate smaller than σ is unlikely under every inclination (the size of a 2-D
    # vector seldom comes out near 0), so the central construction's top would shrink to 0
    # there: from σ down it keeps the top it has at σ (2.64σ)
    size = max(value, sigma)
    high = brentq(lambda true: cdf(size, true) - tail, 0.0, size + 10.0 * sigma)
    return float(low), float(high)


def _verdict(incl: float | None, sigma: float | None, tolerance: float) -> str:
    if incl is None:
        return "unknown"
    s = 0.0 if sigma is None else sigma
    if incl + 2 * s <= tolerance:
        return "within"
    if incl - 2 * s > tolerance:
        return "outside"
    return "marginal"


def results_from_summary(
    prep: Prepared, summary: Mapping[str, np.ndarray]
) -> tuple[dict[str, Any], dict[str, Any], list[str]]:
    """Values and σ of a record's :func:`summarize_core` output, with None where a quantity
    cannot be estimated, and one sentence for each reason (see :class:`Reconstruction`).

    What needs what: the final inclination, azimuth, depth and end point need the rest after
    the stop; the depths need a depth channel; the depth and speed at impact, the peak
    deceleration and the penetration need the impact (the penetration also the stop); the
    end point needs the rest before release; a saturated accelerometer voids everything
    integrated through the clipped samples (the final depth then comes from the gauge alone);
    the tilt azimuth of a pile vertical within 2σ is undefined."""
    ev, s = prep.events, prep.settings
    g = s.g
    values: dict[str, Any] = {}
    sigma: dict[str, Any] = {}
    for key in (*RESULT_KEYS, "fall_time_s", "peak_deceleration_g"):
        v = np.asarray(summary[key], dtype=float)
        e = np.asarray(summary[key + "_sigma"], dtype=float)
        if v.ndim:
            values[key] = [float(x) for x in v] if np.all(np.isfinite(v)) else None
            sigma[key] = [float(x) for x in e] if np.all(np.isfinite(e)) else None
        else:
            values[key], sigma[key] = _finite(float(v)), _finite(float(e))
    for key in ("release_time_s", "impact_time_s", "stop_time_s"):  # the signal's clock
        if values[key] is not None:
            values[key] -= prep.clock_offset
    notes = [w[0].upper() + w[1:] for w in prep.record.warnings] + list(ev.notes)
    outliers, distrust = prep.screening_notes
    notes += outliers + s.parameter_notes() + distrust
    rest_after = ev.rest_after is not None
    rest_before = ev.rest_before is not None or ev.static
    impact = math.isfinite(ev.impact_time)
    stop = math.isfinite(ev.stop_time)
    saturated = ev.saturated > 0

    def drop(*keys: str) -> None:
        for key in keys:
            values[key] = None
            sigma[key] = None

    if not rest_after:
        drop("final_inclination_deg", "tilt_azimuth_deg", "final_depth_m", "final_position_m")
    if not impact:
        drop("impact_depth_m", "impact_speed_m_s", "peak_deceleration_g")
    if not (impact and stop):
        drop("penetration_m")
    speed = values["impact_speed_m_s"]
    if speed is not None and speed > consistency.MAX_FALL_SPEED_M_S:
        drop("impact_speed_m_s", "impact_depth_m", "penetration_m", "peak_deceleration_g")
        notes.append(
            f"The impact speed integrates to {speed:.4g} m/s, faster than anything falls "
            f"through water ({consistency.MAX_FALL_SPEED_M_S:g} m/s), so it is not reported, "
            "nor the depth at impact, the peak deceleration and the penetration: the "
            "accelerometer's scale or the time stamps' unit is wrong."
        )
    if not prep.has_depth:
        drop("final_depth_m", "impact_depth_m")
        notes.append(
            "The record has no depth channel, so the final depth and the depth at impact "
            "cannot be estimated; the penetration and the path relative to the start come "
            "from the IMU alone."
        )
    if not rest_before:
        drop("final_position_m")
        if not prep.has_depth:
            drop("impact_speed_m_s")
    if saturated:
        span = ev.saturated_span
        drop("impact_depth_m", "penetration_m", "impact_speed_m_s", "peak_deceleration_g")
        drop("final_position_m")
        text = (
            f"The accelerometer saturated on {ev.saturated} samples (t = {span[0]:.3f} to "
            f"{span[1]:.3f} s), so the penetration, the depth and speed at impact, the peak "
            "deceleration and the end point, which integrate the specific force through them, "
            "are not estimated"
        )
        if rest_after and prep.has_depth:
            # the inertial path is wrong after the clipped samples: the gauge alone at rest
            depth = np.asarray(prep.inputs.depth)
            rows = np.isfinite(depth) & ev.rest_masks(prep.inputs.t)[1]
            if rows.sum() >= 2:
                values["final_depth_m"] = float(depth[rows].mean())
                sigma["final_depth_m"] = prep.noise["depth_sigma"] / math.sqrt(rows.sum())
                text += "; the final depth is the gauge's mean over the rest after"
            else:
                drop("final_depth_m")
        notes.append(text + ".")
    clip_text = gyro_clip_note(prep.record.t, prep.record.gyro, prep.problem.gyro_clip)
    if clip_text:
        drop("tilt_azimuth_deg", "final_position_m")
        filled = prep.problem.gyro_shortfall
        if filled is not None:
            rates = ", ".join(
                f"{math.degrees(filled[i]):.4g} °/s on {'xyz'[i]}"
                for i in prep.problem.gyro_clip.axes
            )
            clip_text += (
                f"; the attitude filter starts from the shortfall ({rates}) that carries the "
                "gravity direction from the rest before release to the rest after the stop"
            )
        notes.append(
            clip_text[0].upper() + clip_text[1:] + ": the tilt azimuth and the end point, which"
            " need that rotation, are not estimated, and the final inclination's σ allows for"
            " it."
        )
    incl, incl_s = values["final_inclination_deg"], sigma["final_inclination_deg"]
    if incl is not None and incl_s is not None and incl < 2 * incl_s:
        drop("tilt_azimuth_deg")
        notes.append(
            f"The pile is vertical within twice the inclination's σ ({incl_s:.2g}°), so its "
            "tilt azimuth is undefined."
        )
    del g
    if prep.has_depth and not saturated:
        notes += _gauge_scale_note(summary)
        if "gauge_depth_change_m" in summary and gauge_against_imu(summary) is None:
            declared = (s.translation or {}).get("gauge_scale_sigma") or 0.0
            if ev is None or ev.rest_before is None:
                why = "There is no rest before release"
            elif ev.rest_after is None:
                why = "There is no rest after the stop"
            else:
                why = "The rests hold no depth samples"
            notes.append(
                f"{why} to compare the depth gauge's change of depth with the IMU's, so "
                "neither the gauge's scale (the water density or gravity it was converted "
                "with, or its calibration) nor the IMU clock's rate could be checked: the "
                "impact speed and the final depth follow the gauge as read, the penetration "
                "the IMU's clock, and their σ allow for neither being off"
                + (
                    f", but for the gauge's scale's {100 * declared:.2g} % (1σ) declared."
                    if declared > 0
                    else "; declare the gauge's scale 1σ with --gauge-scale-sigma where it is "
                    "known only so well (a seawater column's density alone varies by 0.3 %)."
                )
            )
    notes += tip_and_seabed(values, sigma, s, summary)
    return values, sigma, notes


def gauge_against_imu(summary: Mapping[str, Any]) -> tuple[float, float, float] | None:
    """The depth gauge's change of depth from the rest before release to the rest after the
    stop, the IMU's alone (:data:`GAUGELESS`, with the ZUPTs), and the σ of their
    difference, m; None where the summary has no such run or a rest has no depth samples.

    The IMU integrates ``(1 + δ)`` times the path with a scale error δ, and the gauge reads
    ``(1 + κ)`` times it with κ the error of the water density and gravity it was converted
    with (seawater's density over a 1.5 km column is 0.3 % above its surface value; fresh
    water is 2.5 % below).  :func:`jaxins.consistency.check_launch` refuses the gross
    mistakes before the filters (feet, kPa: 15 % and more); this sees a few per cent."""
    keys = ("gauge_depth_change_m", "imu_depth_change_m")
    if keys[0] not in summary:
        return None
    gauge, imu = (float(summary[k]) for k in keys)
    sd = float(summary["gauge_against_imu_sigma_m"])
    if not (math.isfinite(gauge) and math.isfinite(imu) and math.isfinite(sd)):
        return None
    return gauge, imu, sd


def _gauge_scale_note(summary: Mapping[str, Any]) -> list[str]:
    """The note where :func:`summarize_core` found the gauge off its scale."""
    check = gauge_against_imu(summary)
    if check is None or not bool(summary["gauge_scale_off"]):
        return []
    gauge, imu, sd = check
    return [
        f"The depth gauge changes by {gauge:.5g} m between the rests and the IMU alone by "
        f"{imu:.5g} m ({100 * (gauge / imu - 1):+.2g} %, {abs(gauge - imu) / sd:.1f} times the σ "
        "of the difference): either the gauge's scale is off (the water density or gravity it "
        "was converted with, --rho and --g, or its calibration) or it drifted, or the IMU's "
        "is (its clock away from the rate its stamps were written from, or its "
        "accelerometer's scale), and the record cannot tell which. The penetration, the "
        "impact speed and the end point are the IMU's alone (with the ZUPTs), their σ allow "
        "for the IMU's scale being off by that much, and the final depth's σ for the gauge's."
    ]


#: the keys :func:`tip_and_seabed` adds (with ``--tip-offset`` / ``--seabed-depth``)
TIP_KEYS = ("tip_penetration_m", "seabed_penetration_m")


def tip_and_seabed(
    values: dict[str, Any],
    sigma: dict[str, Any],
    settings: ReconstructSettings,
    summary: Mapping[str, np.ndarray],
) -> list[str]:
    """Add the tip's penetration to ``values``/``sigma`` (in place); returns notes.

    The IMU is ``L`` = ``tip_offset_m`` above the tip along the long axis ``u`` (navigation
    frame, up), so the tip's depth is the IMU's plus ``L u_z = L cos θ`` (θ: inclination).

    * ``tip_penetration_m``, from the impact: the tip is at the seabed at the impact, so it
      went down ``penetration_m + L (cos θ_end - cos θ_impact)``; σ that of ``penetration_m``.
    * ``seabed_penetration_m``, from the seabed depth ``D``: final IMU depth + ``L cos θ_end``
      − ``D``; σ from the final depth's, ``D``'s and the inclination's.  It does not use the
      impact detection.  The two differ by ``D`` − (depth at impact + ``L cos θ_impact``);
      where that is more than 3 times its σ (depth at impact and ``D``), a note says so.
    """
    tip, bed = settings.tip_offset_m, settings.seabed_depth_m
    if tip is None:
        return []
    for key in TIP_KEYS:
        values[key] = sigma[key] = None
    notes = []
    rad = math.pi / 180.0
    incl_end, incl_end_s = values["final_inclination_deg"], sigma["final_inclination_deg"]
    incl_imp = _finite(float(np.asarray(summary["impact_inclination_deg"])))
    pen, pen_s = values["penetration_m"], sigma["penetration_m"]
    if pen is not None and incl_end is not None and incl_imp is not None:
        values["tip_penetration_m"] = pen + tip * (
            math.cos(incl_end * rad) - math.cos(incl_imp * rad)
        )
        sigma["tip_penetration_m"] = pen_s
    final, final_s = values["final_depth_m"], sigma["final_depth_m"]
    if bed is None:
        return notes
    if final is None or incl_end is None:
        notes.append(
            "The penetration below the given seabed depth needs the final depth and "
            "inclination, which could not be estimated."
        )
        return notes
    bed_s = settings.seabed_depth_sigma_m
    values["seabed_penetration_m"] = final + tip * math.cos(incl_end * rad) - bed
    tilt_term = tip * math.sin(incl_end * rad) * (incl_end_s or 0.0) * rad
    sigma["seabed_penetration_m"] = math.sqrt((final_s or 0.0) ** 2 + bed_s**2 + tilt_term**2)
    imp, imp_s = values["impact_depth_m"], sigma["impact_depth_m"]
    if imp is not None and incl_imp is not None:
        gap = bed - (imp + tip * math.cos(incl_imp * rad))
        gap_s = math.sqrt((imp_s or 0.0) ** 2 + bed_s**2)
        if abs(gap) > 3 * gap_s:
            notes.append(
                f"The tip's penetration from the impact ({values['tip_penetration_m']:.2f} m) "
                f"and below the given seabed depth ({values['seabed_penetration_m']:.2f} m) "
                f"disagree by {gap:+.2f} m, more than 3 times their combined σ ({gap_s:.2f} m): "
                "the seabed depth, the tip offset or the impact time is wrong."
            )
    return notes


def compiled_reconstruction(prep: Prepared) -> tuple[jax.stages.Compiled, jax.stages.Compiled]:
    """:func:`reconstruct_core` and :func:`summarize_core` compiled for the static options and
    shapes of ``prep`` (once per process: a problem of the same record at other noise levels
    shares them)."""
    s = prep.settings
    subtract = s.subtract_accel_bias and s.accel_bias_states
    static = {"smoothed": s.smoothed, "subtract_bias": subtract}
    args = (prep.attitude, prep.translation, prep.inputs)
    core = jax.eval_shape(partial(reconstruct_core, **static), *args)
    return (
        compiled(reconstruct_core, args, static),
        compiled(
            summarize_core, (core, prep.inputs, *prep.summary_args()), {"long_axis": s.long_axis}
        ),
    )


def reconstruct(
    record: ImuRecord,
    settings: ReconstructSettings | None = None,
    *,
    progress: Callable[[str], None] | None = None,
) -> Reconstruction:
    """Reconstruct a launch record offline (see the module docstring).

    Args:
        record: the IMU record (canonical units).
        settings: the options (default :class:`ReconstructSettings`).
        progress: called with a short sentence before each stage (e.g. print to stderr).

    Returns:
        A :class:`Reconstruction`.
    """
    import time

    say = progress or (lambda _message: None)
    clock = time.perf_counter()
    say(f"finding the launch events in {record.n} samples")
    prep = prepare(record, settings)
    check_memory(prep)
    s = prep.settings
    timing = {"events": time.perf_counter() - clock}
    say("compiling the filters (cached after the first run)")
    clock = time.perf_counter()
    core_fn, summary_fn = compiled_reconstruction(prep)
    timing["compile"] = time.perf_counter() - clock
    say(
        "running the attitude and translation filters"
        + (" and their RTS smoothers" if s.smoothed else "")
    )
    clock = time.perf_counter()
    core = core_fn(prep.attitude, prep.translation, prep.inputs)
    summary = summary_fn(core, prep.inputs, *prep.summary_args())
    core = jax.tree.map(np.asarray, jax.block_until_ready(core))
    summary = {k: np.asarray(v) for k, v in summary.items()}
    timing["run"] = time.perf_counter() - clock
    return reconstruction_from(prep, core, summary, timing)


def reconstruction_from(
    prep: Prepared,
    core: CoreResult,
    summary: Mapping[str, np.ndarray],
    timing: Mapping[str, float] | None = None,
) -> Reconstruction:
    """The :class:`Reconstruction` of ``prep`` from its :func:`reconstruct_core` output and
    that output's :func:`summarize_core` summary (NumPy), however they were computed (one
    record, or one row of a batch): the health check, the values with their σ and notes,
    the verdict."""
    s = prep.settings
    check_health(core, np.asarray(prep.inputs.t))
    values, sigma, notes = results_from_summary(prep, summary)
    rejected = np.isfinite(np.asarray(prep.inputs.depth)) & ~np.asarray(core.depth_accepted)
    if prep.has_depth and rejected.any():
        times = np.asarray(prep.inputs.t)[rejected] - float(prep.inputs.t[0])
        gate = prep.translation.measurements[0].nis_gate
        notes.append(
            f"{int(rejected.sum())} depth sample{'s were' if rejected.sum() > 1 else ' was'} "
            f"rejected by the depth update's innovation gate (normalised innovation squared "
            f"above {float(gate):g}; first at t = {times[0]:.3f} s)."
        )
    verdict = _verdict(
        values["final_inclination_deg"], sigma["final_inclination_deg"], s.tolerance_deg
    )
    if prep.problems:
        verdict = "untrustworthy"
    return Reconstruction(
        values=values,
        sigma=sigma,
        notes=tuple(notes),
        verdict=verdict,
        prepared=prep,
        core=core,
        timing=dict(timing or {}),
        gauge_check=gauge_against_imu(summary) if prep.has_depth else None,
    )


# --------------------------------------------------------------------------------------------
# the trajectory and the text summary


@partial(jax.jit, static_argnames=("long_axis",))
def attitude_track(
    q: Float[Array, "n 4"],
    rotation_P: Float[Array, "n 3 3"],
    velocity: Float[Array, "n 3"] | None = None,
    *,
    long_axis: str,
) -> tuple[Float[Array, "n 3"] | None, Float[Array, " n"], Float[Array, " n"], Float[Array, "n 4"]]:
    """At every sample: the body ``velocity`` turned to the navigation frame (None without
    one), the inclination (rad) and its 1σ, and the quaternion's 1σ, from the rotation
    error's covariance (:attr:`CoreResult.attitude_rotation_P`)."""

    def one(qq, rot):
        P_q = quat.quaternion_covariance(qq, rot)
        incl, sigma = _angle_sigma(lambda a: quat.inclination(a, long_axis), qq, P_q)
        return incl, sigma, jnp.sqrt(jnp.maximum(ekf.diagonal(P_q), 0.0))

    incl, incl_s, q_s = jax.vmap(one)(q, rotation_P)
    v_n = None if velocity is None else quat.rotate(q, velocity)
    return v_n, incl, incl_s, q_s


def _trajectory(recon: Reconstruction, rows: slice | np.ndarray) -> dict[str, np.ndarray]:
    core, prep = recon.core, recon.prepared
    long_axis = prep.settings.long_axis
    t = np.asarray(prep.inputs.t)[rows]
    x = core.translation_x[rows]
    qs, vel, pos, z = att.ATTITUDE_STATE.quaternion, _T.velocity, _T.position, _T.depth
    q = core.attitude_x[rows][:, qs]
    v_n, incl, incl_s, q_s = (
        np.asarray(a)
        for a in attitude_track(
            jnp.asarray(q),
            jnp.asarray(core.attitude_rotation_P[rows]),
            jnp.asarray(x[:, vel]),
            long_axis=long_axis,
        )
    )
    cols: dict[str, np.ndarray] = {"t": t}
    pos_s = np.sqrt(np.maximum(core.translation_variance[rows][:, pos], 0.0))
    for i, name in enumerate("xyz"):
        cols[name] = x[:, pos][:, i]
        cols[name + "_sigma"] = pos_s[:, i]
    if prep.has_depth:
        cols["depth"], cols["depth_sigma"] = -x[:, z], pos_s[:, z - pos.start]
    else:
        cols["depth"] = cols["depth_sigma"] = np.full(t.shape, np.nan)
    vel_s = np.sqrt(np.maximum(core.velocity_variance[rows], 0.0))
    for i, name in enumerate(("vx", "vy", "vz")):
        cols[name] = v_n[:, i]
        cols[name + "_sigma"] = vel_s[:, i]
    for i in range(4):
        cols[f"q{i}"] = q[:, i]
        cols[f"q{i}_sigma"] = q_s[:, i]
    cols["inclination_deg"] = incl * _DEG
    cols["inclination_deg_sigma"] = incl_s * _DEG
    return cols


#: rows of a CSV formatted at a time (:func:`write_columns`; bounds a long record's memory)
WRITE_ROWS = 65_536


def write_trajectory(path: str | os.PathLike[str], recon: Reconstruction) -> None:
    """Write ``trajectory.csv``: ``t`` (the record's stamps, s), ``x, y, z`` (m, navigation
    frame, z up), ``depth`` (m, positive down; empty without a depth channel), ``vx, vy, vz``
    (m/s, navigation frame), ``q0..q3`` (body to navigation), ``inclination_deg``, each
    estimated column followed by its ``_sigma`` (1σ, same unit).  Computed and written
    :data:`WRITE_ROWS` samples at a time."""
    n = recon.prepared.inputs.t.shape[0]
    blocks = (recon.trajectory(slice(k, k + WRITE_ROWS)) for k in range(0, n, WRITE_ROWS))
    write_columns(path, blocks)


def write_columns(
    path: str | os.PathLike[str],
    cols: Mapping[str, np.ndarray] | Iterable[Mapping[str, np.ndarray]],
) -> None:
    """Write equal-length columns as CSV with a header row (10 significant digits; an
    empty cell where a value is not finite).  ``cols`` may also be consecutive blocks of
    rows with the same columns (written as they come)."""
    blocks = [cols] if isinstance(cols, Mapping) else cols
    with open(path, "w", encoding="utf-8", newline="\n") as handle:
        names = None
        for block in blocks:
            if names is None:
                names = list(block)
                handle.write(",".join(names) + "\n")
                row = ",".join(["%.10g"] * len(names))
            n = len(block[names[0]]) if names else 0
            for start in range(0, n, WRITE_ROWS):
                values = np.column_stack(
                    [np.asarray(block[k][start : start + WRITE_ROWS], dtype=float) for k in names]
                )
                text = "\n".join(row % tuple(v) for v in values.tolist())
                # "%g" writes a non-finite value as nan, inf or -inf, which no number holds
                text = text.replace("-inf", "").replace("inf", "").replace("nan", "")
                handle.write(text + "\n")
