"""Attitude (and position) of any IMU record: the cascade's filters and smoothers on walks,
vehicles, benches and motion-capture trials (``jaxins track``).

:func:`track` runs the same cascade as a launch reconstruction, built by the same builder
(:func:`jaxins.reconstruct.build_problem`, noise levels from :mod:`jaxins.noise_levels`),
with what a record in free motion needs instead of a launch's events:

* **rests** from the body-frame signals with thresholds scaled to the sensor's own noise
  (:func:`jaxins.rest.noise_scaled_rest`); the noise levels and the gyro-bias prior are
  measured there, and the attitude is levelled on the first one;
* **gravity in motion**: every sample may update the tilt, but only where
  ``| |f| - g |`` is below the gravity gate and ``|ω|`` below the quasi-static rate over a
  short window (a rotation's centripetal acceleration grows as ``ω² r``), and the update's
  normalised innovation passes a χ² gate (:attr:`TrackSettings.gravity_nis_gate`);
* **correlated readings**: the acceleration the gates let through is correlated over a
  motion's time scale, so each reading's σ is scaled by ``√(τ f_s)``
  (:attr:`TrackSettings.gravity_correlation` ``τ``, sample rate ``f_s``): ``τ`` seconds of
  readings carry the information of one, whatever the rate.  On the eight BROAD trials
  (README), with the gyro allowance below, the tilt's RMS error is 0.16–0.79 times its σ
  on all eight, where it had been 4 to 7 times on five with one quasi-static reading per
  0.25 s each taken as independent;
* **no gravity where the body accelerates steadily**: a vehicle's acceleration along its road
  or in a turn lasts seconds at a low rate, and the gates above let it through (a 0.3 g turn
  changes ``|f|`` by 0.43 m/s² and turns it 17° from the vertical).  A forward pass gives the
  navigation-frame acceleration; where it averages more than
  :attr:`TrackSettings.sustained_gate` over the :attr:`TrackSettings.sustained_window`
  before or after a sample while the body turns slowly, that sample is not read as gravity,
  and a rest whose force, turned by the attitude just before it, is that far from gravity
  is no rest (a vehicle speeding up steadily reads as still).  Twice, the second time on the
  attitude the first left undragged.  On simulated drives
  (:func:`jaxins.simulate.simulate_drive`, ``experiments/drives.py``) the inclination had
  been 3.1–5.1° off with a σ of 0.9–2.6° (27–92 % of the samples beyond 2σ); it is now
  within 2σ at every sample.  The rests are cut where their force turns
  (:func:`steady_pieces`), so that the attitude is levelled on the still part of the first;
* **a motion allowance decided in advance** (:class:`TrackSettings`): the gravity reading's
  σ (before the scaling) is the accelerometer's noise at rest and ``accel_motion_sigma``
  in quadrature (the acceleration the gates let through: a horizontal 3 m/s² changes
  ``|f|`` by only 0.45 m/s²), and the gyro's white noise is ``gyro_motion_factor`` times
  its value at rest, plus ``gyro_scale_noise`` times the rate (scale-factor and
  misalignment errors at high rates).  With the noise levels measured at rest and no gate,
  a motion-capture record had gravity NIS of 86 to 265 and a heading drifting to 8–12° RMS.
  The translation block's velocity noise grows likewise by ``accel_scale_noise`` times the
  specific force: the attitude's tilt error turns ``f``, and the open-loop block takes the
  attitude as known.  With the accelerometer's noise at rest alone, x-io's walk had
  zero-velocity NIS 4.6 times its expectation and an end position σ 14 times below its
  closure error;
* **heading from the magnetometer** (``magnetometer``, ``--mag``): a heading-only update
  (:class:`jaxins.attitude.HeadingMeasurement`, its gain projected onto the rotation about
  the vertical), the reference field the mean reading at the first rest, readings whose
  field differs from it in size or dip left out, each reading's σ scaled like gravity's and
  gated against its own unscaled σ;
* **a velocity bound** (``velocity_bound``, ``--velocity-bound``), for a body that stays
  within reach (a hand, a head, a motion-capture volume, a ship's heave): the attitude block
  then carries the navigation-frame velocity, integrated from the specific force, and reads
  it as zero within the bound's σ (scaled like gravity's by ``√(τ f_s)``).  A tilt error
  ``δθ`` makes that velocity drift by ``g δθ t``, so the bound holds the tilt through
  motion where gravity cannot be read, as a complementary filter's low pass does, with the
  gyro's and the accelerometer's errors weighed.  Off by default: a walk or a vehicle has a
  velocity far from zero, and a `note:` says so where the estimated velocity's RMS exceeds
  twice the bound;
* **position** only where it is observable: the horizontal position where zero-velocity
  updates (the rests; a foot's stances) come at most ``max_unaided_s`` apart, the height
  also where depth samples aid it (:class:`TrackSettings`).

The attitude's heading is relative to the initial one (the navigation x axis), as in a
launch: without a heading aid it is a nuisance, bounded by the heading cap.
"""

from __future__ import annotations

import dataclasses
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np
from jaxtyping import Bool, Float

from jaxins import noise_levels
from jaxins import rest as rest_mod
from jaxins.nis import NisSummary, summarize_nis
from jaxins.record import LONG_AXES, ImuRecord

if TYPE_CHECKING:  # JAX loads on the first track(), so that ``jaxins track --help`` is fast
    from jaxins import reconstruct as rc

__all__ = [
    "TrackProblem",
    "TrackResult",
    "TrackSettings",
    "accelerating_pieces",
    "gravity_rows",
    "steady_pieces",
    "sustained_rows",
    "thinned_rows",
    "track",
    "track_problem",
    "unaided_gap",
]

STANDARD_GRAVITY = 9.80665
_DEG = 180.0 / math.pi
#: χ²₃ at 1 − 1e-3: a gravity reading further than this from the prediction is refused
GRAVITY_NIS_GATE = 16.27
#: :attr:`TrackSettings.sustained_gate` is not applied where 2σ of the first pass's tilt, as
#: an acceleration ``g δθ``, exceeds this many gates (2 m/s² at the default 0.5): chosen
#: between 3, at which a simulated drive with vibration kept a steady-acceleration "rest"
#: (15 % of its samples beyond 2σ), and 6, at which BROAD's trial 31 lost the readings that
#: held its tilt through fast motion (1.82 to 3.25°)
UNKNOWN_TILT_GATES = 4.0
#: the averaging times over which the rests' noise is measured beyond consecutive samples
#: (:func:`jaxins.rest_noise.rest_noise`): none.  A launch's rests are a hanging pile's and
#: an embedded one's; a body's rests are not that still: at the first 10 s of x-io's walk,
#: the gyro's Allan variance at 0.1 to 0.25 s is that of white noise 8 to 10 times what
#: consecutive samples show, a standing person's sway, not the sensor.  The motion
#: allowances (gyro noise ×3, 1 m/s² on each gravity reading) cover what the sensor adds
REST_NOISE_TAUS: tuple[float, ...] = ()
#: the averaging times at which the rests' bias random walks may raise the walks' levels
#: (:func:`jaxins.rest_noise.rest_bias_walk`): 8 s and longer, where a body's sway (at 0.1 to
#: a few seconds, and of zero mean rate) has averaged out; only records with minutes of rest
#: hold the 20 pairs of means that takes.  Without it a gyro bias wandering at 0.01 °/s/√s
#: (a cheap unit warming up) drifted the tilt at two 140 s rests whose motion-allowed
#: gravity could not hold it, the drifted rest was then taken for a steady acceleration, and
#: the inclination ended 34° off with a σ of 3.6°
REST_WALK_TAUS: tuple[float, ...] = (8.0, 16.0, 32.0, 64.0)


@dataclass(frozen=True)
class TrackSettings:
    """Options of :func:`track` (SI units).

    Attributes:
        long_axis: the body axis whose inclination is reported (as for a pile).
        g: gravity, m/s².
        smooth: RTS-smooth both blocks (else the forward filters).
        zupt: zero-velocity updates at the rests; None: where the record has rests.
        depth: use the depth channel; None: where the record has depth samples.
        rest: the rest detector's thresholds.
        accel_motion_sigma: added in quadrature to the accelerometer's noise at rest to
            give the gravity update's σ, m/s².
        gyro_motion_factor: the gyro white noise used, in multiples of its value at rest.
        gyro_scale_noise: a gyro error proportional to the rate (scale factor,
            misalignment: a MEMS gyro's 0.1–1 %), as white noise of density ``k |ω|``, √s
            (:attr:`jaxins.attitude.AttitudeTheta.gyro_scale_noise`; 0.003: a 0.3 % error
            correlated over 1 s).
        accel_scale_noise: the translation block's velocity noise density per m/s² of
            specific force, √s (:attr:`jaxins.translation.TranslationTheta.
            accel_scale_noise`; 0.01: a 0.5° tilt error held for about 1 s, which turns the
            specific force by 0.9 % of its size, and a 0.3 % scale error).
        gravity_gate: use gravity only where ``| |f| - g |`` is below this, m/s².
        gravity_nis_gate: the gravity update's NIS gate (χ²₃; inf: none).
        quasi_static_rate: outside the rests, gravity is read only where ``|ω|`` stays
            below this (rad/s) and ``| |f| - g |`` below the gravity gate over
            ``quasi_static_window`` (s).
        gravity_correlation: the time over which the acceleration the gates let through
            stays correlated, s: each gravity reading's σ is scaled by ``√(τ f_s)``, so that
            this many seconds of readings count as one (counting every sample as
            independent evidence would make the tilt overconfident).
        heading_sigma_max: the heading cap (:meth:`jaxins.attitude.AttitudeDynamics.
            bound_covariance`), rad: π by default, so that the reported heading σ is not
            capped below the error it may have.
        max_unaided_s: the horizontal position is reported only where no stretch between
            zero-velocity updates is longer than this, s.  The cascade is open loop: the
            translation block takes the attitude as known, so its σ leaves out what the
            attitude's error does to the position, which grows with the time between aids
            (a 44 s stretch of free motion ended 8.7 m from its start with a σ of 0.6 m).
        stances: zero-velocity updates (and gravity readings) also at the stances of a
            foot-mounted IMU, found by x-io's detector
            (:func:`jaxins.rest.detect_stance`): a first forward pass gives the attitude,
            the body is moving where the navigation-frame acceleration ``|a_n|`` exceeds
            ``stance_threshold`` (m/s²), padded by ``stance_padding`` (s) on both sides.
        magnetometer: the magnetometer (``mx, my, mz``) as a heading aid
            (:class:`jaxins.attitude.HeadingMeasurement`: it moves the heading, never the
            tilt).  The reference field is the mean reading at the first rest, so the
            heading stays relative to the initial one.
        mag_motion_sigma: the heading error of one reading the field's disturbances and
            the unmodelled soft iron may give, rad, in quadrature with the magnetometer's
            noise at rest over the horizontal field; scaled, as gravity, by
            ``√(mag_correlation f_s)``.
        mag_correlation: the time over which the field's disturbances stay correlated, s.
        mag_gate: reject a reading whose ``|m|`` differs from the reference field's by more
            than this fraction of it (steel or a magnet nearby).
        mag_dip_gate: reject a reading whose dip differs from the reference's by more than
            this, rad.
        heading_nis_gate: the heading update's NIS gate (χ²₁; 10.83 is its 99.9 %), on the
            innovation against one reading's own σ (before the correlation scaling): a
            reading whose heading is off by more than about 3.3 of those is left out.
        velocity_bound: the body stays within reach (a hand, a head, a motion-capture
            volume, a ship's heave; not a walk, a vehicle or a fall): its velocity is zero
            within this σ, m/s, correlated over ``velocity_correlation`` (s).  The attitude
            block then carries the navigation-frame velocity, integrated from the specific
            force (:class:`jaxins.attitude.VelocityBoundMeasurement`), which holds the tilt
            through motion where gravity cannot be read; its noise is the accelerometer's
            at rest and ``accel_scale_noise`` times the specific force.  None: no bound.
        sustained_gate, sustained_window, sustained_rate: gravity is not read where the body
            accelerates steadily: outside the rests, where a forward pass's navigation-frame
            acceleration averages more than ``sustained_gate`` (m/s²) over the
            ``sustained_window`` (s) before or after the sample while ``|ω|`` averages at
            most ``sustained_rate`` (rad/s) over it (:func:`sustained_rows`: a vehicle turns
            at 0.1–0.5 rad/s; a hand turning faster gives the pass a tilt error of its own,
            which the gate would take for an acceleration); at a rest, where its mean force,
            turned by the attitude just before it, is that far from gravity
            (:func:`accelerating_pieces`; then it is not taken for a rest either).  A
            vehicle's acceleration along its road or in a turn lasts seconds, and the gates
            of ``|f|`` and ``|ω|`` let it through (a 0.3 g turn changes ``|f|`` by 0.43 m/s²),
            but the accelerometer cannot tell it from a tilt.  Not applied where 2σ of the
            pass's tilt, as an acceleration ``g δθ``, exceeds :data:`UNKNOWN_TILT_GATES`
            gates (a record with no rest to level on, at its start; long fast motion), nor
            with a velocity bound (a body within reach does not accelerate steadily).
            The passes that judge run the defaults' levels, whatever ``attitude`` gives
            (smaller ones are dragged by the readings they judge).  ``inf``: no such gate.
        accel_bias_states: carry the accelerometer biases in the attitude block.
        accept_inconsistent: track a record whose gyros do not carry the gravity direction
            from its first rest to its last (:func:`jaxins.consistency.check_rests`: a gyro
            unit mistake), refused by default, with a ``note:`` that says so.
        attitude, translation: noise levels and model options given (names as
            :data:`jaxins.reconstruct.ATTITUDE_TUNABLE`, SI units): they replace the
            allowance and the record's own levels.  A given ``accel_sigma`` is one
            gravity reading's σ (what ``jaxins tune --track`` fits): where the readings
            are counted as correlated it is scaled by ``√(gravity_correlation f_s)``.
    """

    long_axis: str = "z"
    g: float = STANDARD_GRAVITY
    smooth: bool = True
    zupt: bool | None = None
    depth: bool | None = None
    rest: rest_mod.RestSettings = field(default_factory=rest_mod.RestSettings)
    accel_motion_sigma: float = 1.0
    gyro_motion_factor: float = 3.0
    gyro_scale_noise: float = 0.003
    accel_scale_noise: float = 0.01
    gravity_gate: float = 0.5
    gravity_nis_gate: float = GRAVITY_NIS_GATE
    quasi_static_rate: float = 1.0
    quasi_static_window: float = 0.02
    gravity_correlation: float = 1.0
    heading_sigma_max: float = math.pi
    max_unaided_s: float = 3.0
    stances: bool = False
    stance_threshold: float = 3.0
    stance_padding: float = 0.1
    magnetometer: bool = False
    mag_motion_sigma: float = math.radians(2.0)
    mag_correlation: float = 1.0
    mag_gate: float = 0.05
    mag_dip_gate: float = math.radians(3.0)
    heading_nis_gate: float = 10.83
    velocity_bound: float | None = None
    velocity_correlation: float = 1.0
    sustained_gate: float = 0.5
    sustained_window: float = 4.0
    sustained_rate: float = 0.5
    accel_bias_states: bool = True
    accept_inconsistent: bool = False
    attitude: Mapping[str, Any] = field(default_factory=dict)
    translation: Mapping[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.long_axis not in LONG_AXES:
            raise ValueError(f"--long-axis must be one of {', '.join(LONG_AXES)}")
        if not (math.isfinite(self.accel_motion_sigma) and self.accel_motion_sigma >= 0):
            raise ValueError("the accelerometer's motion allowance must be a number >= 0 m/s²")
        if not (math.isfinite(self.gyro_motion_factor) and self.gyro_motion_factor >= 1):
            raise ValueError("the gyro's motion factor must be a number >= 1")
        if not (math.isfinite(self.gyro_scale_noise) and self.gyro_scale_noise >= 0):
            raise ValueError("the gyro's scale noise must be a number >= 0 √s")
        if not (math.isfinite(self.accel_scale_noise) and self.accel_scale_noise >= 0):
            raise ValueError("the accelerometer's scale noise must be a number >= 0 √s")
        if not self.gravity_gate > 0:
            raise ValueError(f"the gravity gate must be positive, got {self.gravity_gate}")
        if not self.gravity_nis_gate > 0:
            raise ValueError(f"the gravity NIS gate must be positive, got {self.gravity_nis_gate}")
        for name in (
            "quasi_static_rate",
            "quasi_static_window",
            "gravity_correlation",
            "mag_motion_sigma",
            "mag_correlation",
            "mag_gate",
            "mag_dip_gate",
            "heading_nis_gate",
            "max_unaided_s",
            "stance_threshold",
            "stance_padding",
            "velocity_correlation",
            "sustained_gate",
            "sustained_window",
            "sustained_rate",
        ):
            value = getattr(self, name)
            if not (value > 0):
                raise ValueError(f"{name.replace('_', ' ')} must be positive, got {value}")
        bound = self.velocity_bound
        if bound is not None and not (math.isfinite(bound) and bound > 0):
            raise ValueError(f"the velocity bound must be a positive number of m/s, got {bound}")
        if bound is not None and not self.accel_bias_states:
            raise ValueError("the velocity bound needs the accelerometer-bias states")


@dataclass(frozen=True)
class TrackResult:
    """What :func:`track` found.

    Attributes:
        record: the record tracked; settings: the options.
        problem: the cascade's parameters and inputs
            (:class:`jaxins.reconstruct.Problem`).
        core: the filters' and smoothers' output (:class:`jaxins.reconstruct.CoreResult`).
        rest: the samples at rest, and with ``stances`` those in stance too.
        position: whether the horizontal position is reported (zero-velocity updates
            no more than :attr:`TrackSettings.max_unaided_s` apart).
        height: whether the vertical position is reported (that, or depth updates).
        position_sigma: whether the position's σ is given: not where the zero-velocity
            updates' NIS lies above its 99 % interval, which says the translation block is
            surer than its innovations allow (the open-loop cascade leaves out the
            attitude's error), so its σ would be too small.
        aids: the aids used, in ``("gravity", "heading", "bound", "zupt", "depth")`` (``bound``:
            the velocity bound).
        nis: per aid used, its NIS consistency (:class:`jaxins.nis.NisSummary`).
        correlated: the aids whose readings are counted as correlated (their σ scaled by
            ``√(τ f_s)``): their NIS has no χ² interval to be tested against, since the
            readings are not taken as independent.
        notes: what could not be estimated, and why.
    """

    record: ImuRecord
    settings: TrackSettings
    problem: rc.Problem
    core: rc.CoreResult
    rest: np.ndarray
    position: bool
    height: bool
    position_sigma: bool
    aids: tuple[str, ...]
    nis: dict[str, NisSummary]
    notes: tuple[str, ...]
    correlated: tuple[str, ...] = ()

    def nis_consistent(self, aid: str) -> bool | None:
        """Whether ``aid``'s NIS lies in its χ² interval; None where it is not tested."""
        return None if aid in self.correlated else self.nis[aid].consistent

    @cached_property
    def trajectory(self) -> dict[str, np.ndarray]:
        """Per-sample columns for ``track.csv`` (deg, m, m/s; each estimate with its 1σ)."""
        return _columns(self)

    def summary(self) -> dict[str, Any]:
        """The JSON summary: duration, rests, final attitude and position with σ, NIS."""
        cols = self.trajectory
        t = cols["t"]
        out: dict[str, Any] = {
            "source": self.record.source,
            "samples": self.record.n,
            "duration_s": float(t[-1] - t[0]),
            "rate_hz": self.record.sample_rate,
            "rest_intervals": len(rest_mod.intervals(self.rest)),
            "rest_s": float(self.rest.mean() * (t[-1] - t[0])),
            "moving_periods": len(rest_mod.moving_periods(self.rest)),
            "aids": list(self.aids),
            "smoothed": self.settings.smooth,
            "final": {
                k: float(cols[k][-1])
                for k in ("inclination_deg", "roll_deg", "pitch_deg", "yaw_deg")
            },
            "final_sigma": {
                k: float(cols[k + "_sigma"][-1])
                for k in ("inclination_deg", "roll_deg", "pitch_deg", "yaw_deg")
            },
            "nis": {
                k: v._asdict() | {"consistent": self.nis_consistent(k)} for k, v in self.nis.items()
            },
            "levels": noise_levels.levels_to_mapping(self.problem.levels),
            "notes": list(self.notes),
        }
        if self.height and not self.position:
            out["final_height_m"] = float(cols["z"][-1] - cols["z"][0])
            out["final_height_sigma_m"] = _finite(cols["z_sigma"][-1])
        if self.position:
            xyz = np.array([cols[a][-1] - cols[a][0] for a in "xyz"])
            out["final_position_m"] = xyz.tolist()
            out["final_position_sigma_m"] = [_finite(cols[a + "_sigma"][-1]) for a in "xyz"]
            out["closure_m"] = float(np.linalg.norm(xyz))
        return out


def gravity_rows(record: ImuRecord, rest: np.ndarray, settings: TrackSettings) -> np.ndarray:
    """The samples whose specific force the attitude block reads as gravity: every rest
    sample, and outside the rests the quasi-static ones (:class:`TrackSettings`)."""
    s = settings
    still = rest_mod.detect_rest(
        record.t,
        record.gyro,
        record.accel,
        g=s.g,
        gyro_threshold=s.quasi_static_rate,
        accel_threshold=s.gravity_gate,
        window=s.quasi_static_window,
    )
    return np.asarray(rest, dtype=bool) | still


def _readings(correlation: float, rate: float) -> float:
    """Readings per correlation time (at least one): a correlated aid's σ is scaled by its
    square root, so that this many readings count as one; above one the aid's readings are
    counted as correlated."""
    return max(correlation * rate, 1.0)


def _motion_levels(
    record: ImuRecord, rest: np.ndarray, s: TrackSettings, *, in_motion: bool = True
) -> tuple[dict[str, Any], dict[str, Any]]:
    """The given levels with the motion allowance applied to the record's own (where the
    user gave none).  ``in_motion=False``: for gravity read at rests and stances only, whose
    specific force is gravity plus white noise (no correlation scaling)."""
    from jaxins.rest_noise import measure_noise

    depth = np.full(record.n, np.nan) if record.depth is None else record.depth
    measured = measure_noise(record.gyro, record.accel, depth, rest, taus=REST_NOISE_TAUS)
    # a correlation time of readings counts as one (the NIS gate stays on the scaled
    # innovation: testing each reading against its own σ, as the heading's gate does, changed
    # the BROAD trials by at most 0.16° and not for the better)
    readings = _readings(s.gravity_correlation, record.sample_rate) if in_motion else 1.0
    attitude = {
        "accel_sigma": math.hypot(measured["accel"], s.accel_motion_sigma) * math.sqrt(readings),
        "gyro_noise_density": s.gyro_motion_factor
        * measured["gyro"]
        / math.sqrt(record.sample_rate),
        "gravity_gate": s.gravity_gate,
        "nis_gate": s.gravity_nis_gate,
        "gyro_scale_noise": s.gyro_scale_noise,
        "heading_sigma_max": s.heading_sigma_max,
    }
    if s.velocity_bound is not None:
        velocity_readings = _readings(s.velocity_correlation, record.sample_rate)
        attitude["velocity_bound"] = s.velocity_bound * math.sqrt(velocity_readings)
        attitude["velocity_noise_density"] = measured["accel"] / math.sqrt(record.sample_rate)
        attitude["accel_scale_noise"] = s.accel_scale_noise
    attitude.update(s.attitude)
    if "accel_sigma" in s.attitude:
        # a given σ is one reading's (as ``jaxins tune --track`` fits it): scaled the same way
        given = np.asarray(s.attitude["accel_sigma"], dtype=float) * math.sqrt(readings)
        attitude["accel_sigma"] = given.tolist() if given.ndim else float(given)
    # a tilt error turns the whole specific force (jaxins.translation.TranslationTheta)
    translation = {"accel_scale_noise": s.accel_scale_noise, "accel_scale_rest": 0.0}
    return attitude, {**translation, **s.translation}


def heading_aid(
    record: ImuRecord,
    rest: np.ndarray,
    level_rows: np.ndarray | None,
    q: np.ndarray,
    s: TrackSettings,
) -> tuple[rc.HeadingAid, int]:
    """The magnetometer's heading aid (:class:`jaxins.reconstruct.HeadingAid`) of a record,
    and how many readings it leaves out.

    The reference is the mean reading over ``level_rows`` (or the first 10 samples).  A
    reading is used where its field's size is within ``mag_gate`` of the reference's and
    its dip (the angle below the horizontal, read with the attitude ``q`` of a first,
    gravity-only pass) within ``mag_dip_gate``: steel or a magnet nearby changes one or the
    other.  Its σ is the noise at the rests over the horizontal field and the allowance of
    :class:`TrackSettings`.  One sentence (ValueError) where the record has no usable
    magnetometer."""
    from jaxins import quaternion as quat
    from jaxins.reconstruct import HeadingAid
    from jaxins.rest_noise import rest_noise

    if record.mag is None:
        raise ValueError("--mag needs magnetometer columns (mx, my, mz), and the record has none")
    mag = np.asarray(record.mag, dtype=float)
    finite = np.isfinite(mag).all(axis=1)
    first = np.zeros(record.n, dtype=bool)
    first[: min(10, record.n)] = True
    at = (level_rows if level_rows is not None else first) & finite
    if not at.any():
        raise ValueError("the magnetometer has no reading where the attitude is levelled")
    reference = mag[at].mean(axis=0)
    up = np.asarray(record.accel, dtype=float)[at].mean(axis=0)
    up = up / np.linalg.norm(up)
    total = float(np.linalg.norm(reference))
    horizontal = float(np.linalg.norm(reference - (reference @ up) * up))
    if not total > 0:
        raise ValueError(
            "the magnetometer reads no field where the attitude is levelled (|m| = 0), so it "
            "cannot give a heading: check the mx, my, mz columns or leave out --mag"
        )
    if horizontal < 0.05 * total:
        raise ValueError(
            f"the field's horizontal part is {100 * horizontal / total:.1g} % of it, too "
            "small to give a heading (near a magnetic pole, or a disturbed field at the rest)"
        )
    safe = np.where(finite[:, None], mag, reference)
    noise = rest_noise(safe, rest & finite, 0.0)
    # the readings' σ counts a correlation time of them as one; the gate tests each reading
    # against its own σ (a heading off by more than a few single-reading σ is steel nearby)
    readings = _readings(s.mag_correlation, record.sample_rate)
    sigma = math.hypot(noise / horizontal, s.mag_motion_sigma) * math.sqrt(readings)
    field_n = np.asarray(quat.rotate(np.asarray(q, dtype=float), safe))
    size = np.linalg.norm(field_n, axis=1)
    dip = np.arcsin(np.clip(-field_n[:, 2] / np.maximum(size, 1e-300), -1.0, 1.0))
    dip_reference = float(np.median(dip[at]))
    rows = (
        finite
        & (np.abs(size - total) <= s.mag_gate * total)
        & (np.abs(dip - dip_reference) <= s.mag_dip_gate)
    )
    aid = HeadingAid(
        rows=rows,
        sigma=sigma,
        max_deviation=s.mag_gate * total,
        nis_gate=s.heading_nis_gate / readings,
        reference=reference,
    )
    return aid, int(finite.sum() - rows.sum())


class TrackProblem(NamedTuple):
    """The cascade :func:`track` runs on a record (:func:`track_problem`).

    Attributes:
        record: the record (its depth left out where depth updates are not used).
        problem: the cascade's parameters and inputs (:class:`jaxins.reconstruct.Problem`).
        model: the reconstruction settings it was built with (levels, states, gates).
        rest: the samples at rest.
        zupt_rows: the zero-velocity updates (the rests, and with ``stances`` the stances).
        zupt, use_depth: whether zero-velocity and depth updates are used.
        notes: what the building found (no rest, magnetometer readings left out).
        correlated: the aids whose readings are counted as correlated (their σ scaled by
            ``√(τ f_s)``; none in the ``independent`` form).
    """

    record: ImuRecord
    problem: rc.Problem
    model: rc.ReconstructSettings
    rest: np.ndarray
    zupt_rows: np.ndarray
    zupt: bool
    use_depth: bool
    notes: tuple[str, ...]
    correlated: tuple[str, ...] = ()

    @property
    def unaided_s(self) -> float:
        """The longest stretch without a zero-velocity update, s (inf without them): the
        horizontal position is reported only where it is at most ``max_unaided_s``."""
        if not self.zupt:
            return math.inf
        return unaided_gap(self.record.t, self.zupt_rows)


def thinned_rows(t: np.ndarray, rows: np.ndarray, every: float) -> np.ndarray:
    """The first of ``rows`` in each interval of ``every`` seconds from ``t[0]``: readings
    correlated over ``every`` taken once each (:func:`track_problem`'s likelihood form)."""
    rows = np.asarray(rows, dtype=bool)
    window = np.floor((np.asarray(t, dtype=float) - float(t[0])) / every).astype(np.int64)
    at = np.flatnonzero(rows)
    keep = np.zeros_like(rows)
    if at.size:
        first = np.concatenate([[True], window[at][1:] != window[at][:-1]])
        keep[at[first]] = True
    return keep


def steady_pieces(record: ImuRecord, run: tuple[int, int], window: float) -> list[tuple[int, int]]:
    """A rest ``run`` (``[a, b)`` samples) cut where its specific force turns: at rest the
    force is constant in body axes, so each piece keeps the mean force of its first
    ``window`` seconds to within the noise of such a mean (and 0.05 m/s²).  A run whose force
    turns without the gyro turning (a vehicle setting off, which the rest detector's
    ``| |f| - g |`` test lets through) is cut there."""
    a, b = run
    f = np.asarray(record.accel[a:b], dtype=float)
    w = max(round(window * record.sample_rate), 1)
    if b - a < 2 * w:
        return [run]
    c = np.concatenate([np.zeros((1, 3)), np.cumsum(f, axis=0)])
    means = (c[w:] - c[:-w]) / w  # means[i]: samples i .. i + w - 1
    sigma = max(rest_mod.robust_noise(f[:, i]) for i in range(3))
    tolerance = max(0.05, 6.0 * sigma / math.sqrt(w))
    pieces, start = [], 0
    while start < means.shape[0]:
        off = np.flatnonzero(np.linalg.norm(means[start:] - means[start], axis=1) > tolerance)
        end = b - a if off.size == 0 else start + max(int(off[0]), w)
        pieces.append((a + start, a + end))
        start = end
    return pieces


def accelerating_pieces(
    record: ImuRecord,
    pieces: list[tuple[int, int]],
    q: Float[np.ndarray, "n 4"],
    gate: float | Float[np.ndarray, " n"],
    *,
    g: float,
) -> Bool[np.ndarray, " n"]:
    """The rest pieces (:func:`steady_pieces`) whose mean specific force, turned into the
    navigation frame by the attitude ``q`` just before the piece (a forward pass, which has not
    read the piece), is more than ``gate`` (m/s²) from gravity: a body accelerating steadily,
    not at rest."""
    gate = np.broadcast_to(np.asarray(gate, dtype=float), (record.n,))
    out = np.zeros(record.n, dtype=bool)
    for a, b in pieces:
        if a == 0:
            continue
        a_n = rest_mod.navigation_acceleration(
            q[a - 1 : a], np.mean(record.accel[a:b], axis=0)[None], g=g
        )
        out[a:b] = np.linalg.norm(a_n) > gate[a - 1]
    return out


def sustained_rows(
    t: Float[np.ndarray, " n"],
    accel_n: Float[np.ndarray, "n 3"],
    window: float,
    gate: float | Float[np.ndarray, " n"],
    *,
    rate: Float[np.ndarray, " n"] | None = None,
    max_rate: float = math.inf,
) -> Bool[np.ndarray, " n"]:
    """The samples next to which the navigation-frame acceleration ``accel_n`` (m/s², as
    :func:`jaxins.rest.navigation_acceleration` gives it), averaged over the ``window``
    seconds before them or the ``window`` seconds after them (the velocity change over it
    divided by its length), exceeds ``gate`` (m/s²) in size: both sides, so that a sample at
    the start or the end of a sustained acceleration is not averaged with the still body
    beside it.  With the body's ``rate`` (``|ω|``, rad/s), only a side over which it
    averages at most ``max_rate`` counts."""
    t = np.asarray(t, dtype=float)
    steps = np.diff(t)
    rate = np.zeros(t.shape[0]) if rate is None else np.asarray(rate, dtype=float)
    turned = np.concatenate([[0.0], np.cumsum(rate[1:] * steps)])
    change = np.concatenate([np.zeros((1, 3)), np.cumsum(accel_n[1:] * steps[:, None], axis=0)])
    k = np.arange(t.shape[0])
    before = np.searchsorted(t, t - window, side="left")
    after = np.searchsorted(t, t + window, side="right") - 1
    out = np.zeros(t.shape[0], dtype=bool)
    for lo, hi in ((before, k), (k, after)):
        span = t[hi] - t[lo]
        full = span >= 0.5 * window  # a side the record cuts short to under half is not used
        with np.errstate(invalid="ignore", divide="ignore"):
            mean = np.linalg.norm(change[hi] - change[lo], axis=1) / span
            slow = (turned[hi] - turned[lo]) / span <= max_rate
        out |= full & slow & (mean > gate)
    return out


def track_problem(
    record: ImuRecord, settings: TrackSettings | None = None, *, independent: bool = False
) -> TrackProblem:
    """The one builder of :func:`track`'s cascade (rests, gravity rows, stances, heading),
    over :func:`jaxins.reconstruct.build_problem`.

    ``independent=True`` gives the form whose innovations the likelihood may sum as
    independent (``jaxins tune --track``, :func:`tuning.track_setup`): the gravity readings
    that :func:`track` counts as correlated over ``gravity_correlation`` (their σ scaled by
    ``√(τ f_s)``) are read once per ``gravity_correlation`` seconds, each with one reading's
    σ, and the magnetometer is left out.  The levels fitted on it are those :func:`track`
    runs: one reading's σ, scaled there.  One sentence (ValueError) for a record the
    settings cannot track.
    """
    from jaxins import reconstruct as rc

    s = TrackSettings() if settings is None else settings
    if record.n < 10:
        raise ValueError(f"the record has {record.n} samples, too few to track")
    notes: list[str] = []
    rest = rest_mod.noise_scaled_rest(record.t, record.gyro, record.accel, g=s.g, settings=s.rest)
    runs = rest_mod.intervals(rest)
    has_depth = record.depth is not None and bool(np.isfinite(record.depth).any())
    zupt = bool(runs) if s.zupt is None else s.zupt
    use_depth = has_depth if s.depth is None else s.depth
    if use_depth and not has_depth:
        raise ValueError("--depth needs a depth channel with samples, and the record has none")
    if zupt and not runs and not s.stances:
        raise ValueError("--zupt needs rests, and the rest detector found none in the record")
    if not runs:
        notes.append(
            "the record has no rest: the noise levels are estimated over the whole record, the "
            "attitude is levelled on its first samples (20° prior) and the gyro biases start "
            "at zero."
        )
    if not use_depth:
        record = dataclasses.replace(record, depth=None)
    gravity_correlated = _readings(s.gravity_correlation, record.sample_rate) > 1
    attitude, translation = _motion_levels(record, rest, s, in_motion=not independent)
    model = rc.ReconstructSettings(
        long_axis=s.long_axis,
        g=s.g,
        smoothed=s.smooth,
        accel_bias_states=s.accel_bias_states,
        subtract_accel_bias=s.accel_bias_states,
        attitude=attitude,
        translation=translation,
    )
    level_rows = None
    pieces = [piece for run in runs for piece in steady_pieces(record, run, s.rest.window)]
    if runs:
        level_rows = np.zeros(record.n, dtype=bool)
        level_rows[slice(*pieces[0])] = True
    build = functools.partial(
        rc.build_problem,
        record,
        consider_runs=False,
        rest=rest,
        level_rows=level_rows,
        at_rest_start=bool(runs) and runs[0][0] == 0,
        noise_taus=REST_NOISE_TAUS,
        walk_taus=REST_WALK_TAUS,
    )
    gravity, zupt_rows = gravity_rows(record, rest, s), rest if zupt else np.zeros(record.n, bool)

    def first_pass() -> np.ndarray:
        """The attitude (quaternions) of a forward gravity-only pass on the problem so far."""
        return forward_tilt()[0]

    def forward_tilt(levels: rc.ReconstructSettings = model) -> tuple[np.ndarray, np.ndarray]:
        """The attitude (quaternions) of a forward gravity-only pass on the problem so far,
        and the σ of its tilt (the horizontal rotation error's, rad, both axes together)."""
        first = build(settings=levels, gravity_rows=gravity, zupt_rows=zupt_rows)
        q, tilt_variance = rc.forward_attitude(first.attitude, first.inputs)
        return np.asarray(q), np.sqrt(np.asarray(tilt_variance))

    if s.stances:
        a_n = rest_mod.navigation_acceleration(first_pass(), record.accel, g=s.g)
        stance = rest_mod.detect_stance(
            record.t, a_n, threshold=s.stance_threshold, padding=s.stance_padding
        )
        # the stances come every step: gravity is read there and at the rests only, as
        # gravity plus white noise
        gravity, zupt_rows = rest | stance, zupt_rows | stance
        zupt = True
        static, _ = _motion_levels(record, rest, s, in_motion=False)
        model = dataclasses.replace(model, attitude=static)
        gravity_correlated = False
    else:
        # a body held within reach (the velocity bound) does not accelerate steadily
        if math.isfinite(s.sustained_gate) and s.velocity_bound is None:
            gate, candidates, zupt_candidates = None, gravity, zupt_rows
            # the passes that judge the readings run the defaults' levels (the motion
            # allowance, decided in advance): given smaller ones (levels tuned on the
            # readings this gate kept), they were dragged by the readings they judge, and a
            # drive tracked with its own tuned levels came out 2-15° off at up to 25σ
            judge = model
            if s.attitude:
                defaults = dataclasses.replace(s, attitude={})
                allowance, _ = _motion_levels(record, rest, defaults, in_motion=not independent)
                judge = dataclasses.replace(model, attitude=allowance)
            # twice: the second pass does not read what the first refused, so that its
            # attitude is not dragged by those readings, and it judges every candidate anew
            # (a rest refused on the first pass's dragged attitude is read again)
            for _ in range(2):
                q, tilt_sigma = forward_tilt(judge)
                a_n = rest_mod.navigation_acceleration(q, record.accel, g=s.g)
                if gate is None:
                    # a tilt error δθ shows as an acceleration g δθ: where 2σ of the first
                    # pass's tilt (which read every candidate, so that its σ does not grow
                    # with the readings refused) is more than four gates, the pass cannot
                    # tell a vehicle's 1-4 m/s² from its own error, and nothing is refused
                    # there (a record without a rest, at its start; long fast motion)
                    unknown = 2.0 * s.g * tilt_sigma > UNKNOWN_TILT_GATES * s.sustained_gate
                    gate = np.where(unknown, np.inf, s.sustained_gate)
                moving = sustained_rows(
                    record.t,
                    a_n,
                    s.sustained_window,
                    gate,
                    rate=np.linalg.norm(record.gyro, axis=1),
                    max_rate=s.sustained_rate,
                )
                steady = accelerating_pieces(record, pieces[1:], q, gate, g=s.g)
                gravity = candidates & ~(steady | (moving & ~rest))
                zupt_rows = zupt_candidates & ~steady
            refused = int(np.count_nonzero(candidates & ~gravity))
            if refused:
                not_rest = int(np.count_nonzero(steady))
                notes.append(
                    f"{refused} gravity readings ({refused / record.sample_rate:.3g} s) were "
                    "left out where the body accelerated steadily (its velocity changing by "
                    f"more than {s.sustained_gate:g} m/s² over {s.sustained_window:g} s, as a "
                    "vehicle's does): the accelerometer cannot tell that from a tilt"
                    + (
                        f"; {not_rest} samples that looked at rest were among them, and are "
                        "not taken for rests."
                        if not_rest
                        else "."
                    )
                )
                given = s.attitude.get("accel_sigma")
                if given is not None and np.min(given) < s.sustained_gate:
                    notes.append(
                        f"the gravity readings' σ given ({np.min(given):.3g} m/s² a reading) "
                        f"is below the gate on steady accelerations ({s.sustained_gate:g} "
                        "m/s²), which cannot refuse a steady acceleration smaller than itself: "
                        "where the body moved, the inclination's σ may be too small (levels "
                        "tuned on simulated drives left one of twelve up to 7.6σ off)."
                    )
            rest = rest & ~steady
        if independent and gravity_correlated:
            gravity = thinned_rows(record.t, gravity, s.gravity_correlation)
    heading = None
    if s.magnetometer and not independent:
        heading, left_out = heading_aid(record, rest, level_rows, first_pass(), s)
        if left_out:
            notes.append(
                f"the magnetometer was not used at {left_out} samples "
                f"({100 * left_out / record.n:.2g} %): the field there differed from the "
                f"first rest's by more than {100 * s.mag_gate:g} % in size or "
                f"{math.degrees(s.mag_dip_gate):g}° in dip (steel or a magnet nearby)."
            )
    problem = build(settings=model, gravity_rows=gravity, zupt_rows=zupt_rows, heading=heading)
    clipped = rc.gyro_clip_note(record.t, record.gyro, problem.gyro_clip)
    if clipped:
        notes.append(clipped + ", and the attitude's σ allows for it.")
    correlated = tuple(
        aid
        for aid, scaled in (
            ("gravity", gravity_correlated),
            (
                "heading",
                heading is not None and _readings(s.mag_correlation, record.sample_rate) > 1,
            ),
            (
                "bound",
                s.velocity_bound is not None
                and _readings(s.velocity_correlation, record.sample_rate) > 1,
            ),
        )
        if scaled and not independent
    )
    return TrackProblem(
        record, problem, model, rest, zupt_rows, zupt, use_depth, tuple(notes), correlated
    )


def track(record: ImuRecord, settings: TrackSettings | None = None, **options: Any) -> TrackResult:
    """Filter and smooth the attitude (and, where aided, the position) of any IMU record.

    ``jaxins.track(record, zupt=True, smooth=False)`` is
    ``jaxins.track(record, TrackSettings(zupt=True, smooth=False))``.

    Args:
        record: the record (canonical units: rad/s, m/s², depth m).
        settings: the options (default :class:`TrackSettings`).
        **options: fields of :class:`TrackSettings`, replacing those of ``settings``.

    Returns:
        A :class:`TrackResult`.

    Raises:
        TypeError: an option that is not a field of :class:`TrackSettings`.
        ValueError: (one sentence) a record too short to track, a bad option value, or
            non-finite output.
    """
    import jax

    from jaxins import consistency
    from jaxins import reconstruct as rc

    s = _settings(settings, options)
    built = track_problem(record, s)
    consistent = consistency.check_rests(
        record, built.rest, built.problem.noise["gyro_sigma"], gyro_clip=built.problem.gyro_clip
    )
    notes = list(built.notes)
    if consistent is not None and not consistent.passed:
        if not s.accept_inconsistent:
            raise consistency.InconsistentRecordError(
                consistent.message[0].upper()
                + consistent.message[1:]
                + " Track it anyway with --accept-inconsistent."
            )
        notes.append(f"the record's channels contradict each other: {consistent.message}")
    record, problem, rest, zupt_rows = built.record, built.problem, built.rest, built.zupt_rows
    zupt, use_depth = built.zupt, built.use_depth
    core = rc.reconstruct_core(
        problem.attitude,
        problem.translation,
        problem.inputs,
        smoothed=s.smooth,
        subtract_bias=s.accel_bias_states,
    )
    core = jax.tree.map(np.asarray, core)
    rc.check_health(core, np.asarray(problem.inputs.t))
    aids = ("gravity",) + (("heading",) if s.magnetometer else ())
    aids += ("bound",) if s.velocity_bound is not None else ()
    aids += (("zupt",) if zupt else ()) + (("depth",) if use_depth else ())
    nis = {}
    for aid in aids:
        nu = getattr(core, f"{aid}_innovation")
        used = getattr(core, f"{aid}_accepted")
        values = np.where(used, getattr(core, f"{aid}_nis"), 0.0)
        nis[aid] = summarize_nis(aid, values, used, nu.shape[1])
    gap = built.unaided_s
    position = gap <= s.max_unaided_s
    if not position:
        why = (
            "no zero-velocity updates"
            if not zupt
            else f"{gap:.3g} s between zero-velocity updates (more than {s.max_unaided_s:g} s)"
        )
        notes.append(
            f"the horizontal position is not reported: {why}; without aids it drifts with the "
            "attitude's error, which the translation block's σ does not include."
            + (" The depth updates give the vertical." if use_depth else "")
        )
    zupt_nis = nis.get("zupt")
    trusted = zupt_nis is None or not zupt_nis.mean > zupt_nis.upper
    if position and not trusted:
        notes.append(
            f"the position's σ is not given: the zero-velocity updates' NIS is "
            f"{zupt_nis.mean:.3g} per degree of freedom, above its 99 % interval (up to "
            f"{zupt_nis.upper:.3g}), so the translation block is surer than its innovations "
            "allow (it takes the attitude as known) and its σ would be too small."
        )
    if s.velocity_bound is not None:
        from jaxins.attitude import ATTITUDE_STATE

        speed = np.sqrt(np.mean(np.asarray(core.attitude_x[:, ATTITUDE_STATE.velocity]) ** 2, 0))
        # a velocity spread about zero with σ has an RMS of about σ: twice it is not that
        # (BROAD's fast translation trial, which the bound helps most, has 1.2 σ vertically)
        if speed.max() > 2.0 * s.velocity_bound:
            notes.append(
                f"the velocity bound may not hold: the estimated velocity's RMS is "
                f"{speed.max():.3g} m/s on the navigation {'xyz'[int(np.argmax(speed))]} axis, "
                f"more than twice the bound's σ of {s.velocity_bound:g} m/s; a body that does "
                "not stay within reach (a walk, a vehicle) turns the tilt to meet the bound: run "
                "without --velocity-bound, or with a larger one."
            )
    rejected = int(np.asarray(problem.inputs.gravity_rows).sum())
    rejected -= nis["gravity"].count
    if rejected:
        notes.append(
            f"{rejected} gravity readings were refused by the | |f| - g | gate or the NIS gate "
            "(the body was accelerating)."
        )
    if "heading" in nis:
        offered = int(np.isfinite(np.asarray(problem.inputs.mag)).all(axis=1).sum())
        refused = offered - nis["heading"].count
        if refused:
            notes.append(
                f"{refused} of the {offered} magnetometer readings the field's gates kept were "
                "refused by the heading update's NIS gate"
                + (
                    ": none was used, so the heading is the gyro's alone."
                    if refused == offered
                    else " (the heading is the gyro's alone there)."
                )
            )
    return TrackResult(
        record=record,
        settings=s,
        problem=problem,
        core=core,
        rest=np.asarray(zupt_rows) | rest,
        position=position,
        height=position or use_depth,
        position_sigma=trusted,
        aids=aids,
        nis=nis,
        notes=tuple(notes),
        correlated=built.correlated,
    )


def _settings(settings: TrackSettings | None, options: Mapping[str, Any]) -> TrackSettings:
    s = TrackSettings() if settings is None else settings
    if not isinstance(s, TrackSettings):
        raise TypeError(f"settings must be a TrackSettings, not {type(s).__name__}")
    fields = {f.name for f in dataclasses.fields(TrackSettings)}
    unknown = sorted(set(options) - fields)
    if unknown:
        raise TypeError(
            f"track() got unknown option(s) {', '.join(unknown)}; "
            f"the options are the fields of TrackSettings: {', '.join(sorted(fields))}"
        )
    return dataclasses.replace(s, **options) if options else s


def _finite(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def unaided_gap(t: np.ndarray, rest: np.ndarray) -> float:
    """The longest stretch of the record without a rest sample, s."""
    t = np.asarray(t, dtype=float)
    stamps = t[np.asarray(rest, dtype=bool)]
    if stamps.size == 0:
        return float(t[-1] - t[0])
    edges = np.concatenate([[t[0]], stamps, [t[-1]]])
    return float(np.max(np.diff(edges)))


@functools.cache
def _rpy_with_sigma():
    """Roll, pitch, yaw (rad; z-y-x, body to navigation) of unit quaternions ``(n, 4)`` and
    their 1σ by the delta method, from the rotation error's covariance ``(n, 3, 3)``
    (jitted on first use)."""
    import jax
    import jax.numpy as jnp

    from jaxins import quaternion as quat

    def rpy(q):
        a, b, c, d = q
        roll = jnp.arctan2(2 * (a * b + c * d), 1 - 2 * (b * b + c * c))
        pitch = jnp.arcsin(jnp.clip(2 * (a * c - d * b), -1.0, 1.0))
        yaw = jnp.arctan2(2 * (a * d + b * c), 1 - 2 * (c * c + d * d))
        return jnp.stack([roll, pitch, yaw])

    def one(qq, rot):
        pp = quat.quaternion_covariance(qq, rot)
        J = jax.jacfwd(rpy)(qq)
        return rpy(qq), jnp.sqrt(jnp.maximum(jnp.diagonal(J @ pp @ J.T), 0.0))

    return jax.jit(jax.vmap(one))


def _columns(result: TrackResult) -> dict[str, np.ndarray]:
    import jax.numpy as jnp

    from jaxins import reconstruct as rc
    from jaxins.attitude import ATTITUDE_STATE
    from jaxins.translation import TRANSLATION_STATE

    core = result.core
    qs = ATTITUDE_STATE.quaternion
    q, rot = jnp.asarray(core.attitude_x[:, qs]), jnp.asarray(core.attitude_rotation_P)
    _, incl, incl_s, _ = rc.attitude_track(q, rot, long_axis=result.settings.long_axis)
    rpy, rpy_s = (np.asarray(a) for a in _rpy_with_sigma()(q, rot))
    q = np.asarray(q)
    t = np.asarray(result.problem.inputs.t)
    cols: dict[str, np.ndarray] = {"t": t}
    for i in range(4):
        cols[f"q{i}"] = q[:, i]
    cols["inclination_deg"], cols["inclination_deg_sigma"] = (
        np.asarray(incl) * _DEG,
        np.asarray(incl_s) * _DEG,
    )
    for i, name in enumerate(("roll_deg", "pitch_deg", "yaw_deg")):
        angle = np.unwrap(rpy[:, i]) if name == "yaw_deg" else rpy[:, i]
        cols[name], cols[name + "_sigma"] = angle * _DEG, rpy_s[:, i] * _DEG
    if ATTITUDE_STATE.has_velocity(core.attitude_x):
        # the velocity bound's states: the attitude block's navigation-frame velocity; its
        # variances follow the quaternion's in attitude_bias_variance
        v = core.attitude_x[:, ATTITUDE_STATE.velocity]
        start = ATTITUDE_STATE.velocity.start - ATTITUDE_STATE.quaternion.stop
        v_sd = np.sqrt(np.maximum(core.attitude_bias_variance[:, start : start + 3], 0.0))
        for i, axis in enumerate("xyz"):
            cols[f"v{axis}_nav"], cols[f"v{axis}_nav_sigma"] = v[:, i], v_sd[:, i]
    x = core.translation_x
    pos, vel = TRANSLATION_STATE.position, TRANSLATION_STATE.velocity
    sd = np.sqrt(np.maximum(core.translation_variance, 0.0))
    if not result.position_sigma:
        sd = np.full_like(sd, np.nan)
    axes = "xyz" if result.position else "z" if result.height else ""
    for axis in axes:
        i = "xyz".index(axis)
        cols[axis], cols[axis + "_sigma"] = x[:, pos][:, i], sd[:, pos][:, i]
    if result.position:
        for i, axis in enumerate("uvw"):
            cols[f"{axis}_body"], cols[f"{axis}_body_sigma"] = x[:, vel][:, i], sd[:, vel][:, i]
    return cols
