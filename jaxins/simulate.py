"""A physically plausible torpedo-pile launch (and static bench) simulator with ground truth.

Conventions (those of the whole package, :mod:`jaxins.quaternion`): navigation frame x, y
horizontal, z up, depth = -z (m, positive down); quaternion ``q = [a, b, c, d]`` rotates body
vectors into the navigation frame; gyro = body rate (rad/s), accelerometer = specific force
``f_b = R^T (a_n - g_n)`` (m/s^2), ``g_n = [0, 0, -g]``; each IMU sample is the mean over the
interval that ends at its stamp.

**The launch.** The IMU sits on the pile's long axis at the head (where the mooring line is
attached); every position, velocity and depth in the truth is that of the IMU.  Phases:

1. hanging on the wire until ``release_time_s``: at rest, or heaving with the vessel's motion
   (``hang_heave_m``, ``hang_heave_period_s``: the heave of an uncompensated vessel carried down
   the wire, a sinusoid of that amplitude and period along the pile's axis; the pile is
   released with the heave's velocity at that instant, up or down);
2. free fall in water along the pile axis, ``(m + m_a) ds/dt = (m - ρ_w V) g cosθ -
   ½ ρ_w C_D A s|s|`` (s: speed along the axis, tip first), which approaches the terminal
   velocity ``sqrt(2 (m - ρ_w V) g / (ρ_w C_D A))``;
3. impact when the tip reaches the seabed, then penetration in normally consolidated clay:
   undrained strength ``s_u(z) = s_u0 + k z`` (z below the mudline), resistance
   ``R_f (N_c s_u(z_tip) A_tip + α P ∫ s_u dz) + ½ ρ_s C_ds A_tip s²`` with the strain-rate
   factor ``R_f = 1 + β log10(1 + s / (D γ̇_ref))`` (a simplified True's method), and the
   buoyancy of the embedded volume in soil.  The tip's bearing and soil drag build up at
   contact by one of four documented **onsets** (``LaunchConfig.soil_onset``, a fraction
   ``n(z)`` of the full tip area engaged at tip embedment ``z``):

   * ``"step"``: ``n = 1`` from the first instant of contact, a blunt tip or a stiff mudline
     crust (the whole bearing area and the inertial soil drag act at once, as in True's
     method, True 1976, applied to a flat-ended body);
   * ``"ramp"`` (the default): ``n = min(z / L, 1)``, the area engaged growing linearly over
     ``L`` (by default the pile diameter), as when the strength grows from nearly nothing at
     a soft mudline;
   * ``"step_ramp"``: ``n = J + (1 - J) min(z / L, 1)``, a crust or blunt shoulder taking
     ``J`` of it at contact and the rest over ``L``;
   * ``"cone"``: ``n = min(z / L, 1)²``, the projected area of a conical tip of length ``L``
     embedding (the force rises smoothly over the tip's length at the impact speed).

   The contact instant falls anywhere inside an internal step: over the step that crosses
   the mudline (and every other) ``n`` is averaged exactly along the step's straight path,
   so the interval means see the onset at its true instant;
4. rest at the final attitude once the resistance exceeds the submerged weight at zero speed.

The attitude is kinematic: the long axis's horizontal projection ("tilt vector", whose norm is
the inclination) starts at the hanging tilt, wobbles while falling (a damped elliptical coning
whose phase advances with the distance travelled, as a fin-stabilised body's weathercock
oscillation does), and is pulled towards the final tilt as the pile penetrates; the spin about
the long axis advances with the distance travelled (fins act like a screw), at
``spin_rate_deg_s`` at terminal velocity.

**Integration.** The truth is integrated with :func:`jax.lax.scan` at ``substeps`` internal
steps per IMU interval, with the body rate and the navigation acceleration constant over each
internal step; the IMU interval means are then exact means of that piecewise motion (the
specific force uses the closed-form integral of ``R(t)^T`` over a step of constant rate).

**Sensor model** (:class:`SensorConfig`, datasheet units): ``(I + S + M) x + b + n`` with scale
factor errors ``S``, misalignment ``M``, bias ``b`` (constant, plus an optional random walk)
and white noise of per-sample σ = ``N sqrt(fs)`` for an Allan white-noise coefficient ``N``;
then quantisation and saturation at the range.  The paper's accelerometer "0.0006 g"
(Table 1) is read as that coefficient (g/√Hz, the Allan deviation at τ = 1 s), so that the
per-sample σ depends on the IMU rate.  Depth = -z + noise of σ = 1.6 m per gauge sample at
``depth_rate_hz``; NaN between gauge samples.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
from dataclasses import dataclass
from functools import partial
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxins import quaternion as quat
from jaxins.record import ImuRecord
from jaxins.sampling import SampleResponse

__all__ = [
    "SOIL_ONSETS",
    "BenchConfig",
    "BenchTruth",
    "DriveConfig",
    "LaunchConfig",
    "LaunchTruth",
    "MotionConfig",
    "MotionTruth",
    "SensorConfig",
    "read_truth",
    "sample_launch_config",
    "sample_sensor_config",
    "sensed",
    "simulate_bench",
    "simulate_drive",
    "simulate_launch",
    "simulate_motion",
    "terminal_velocity",
    "write_truth",
]

G0 = 9.80665
#: the soil-force onsets at contact (see the module docstring)
SOIL_ONSETS = ("step", "ramp", "step_ramp", "cone")
_DEG = math.pi / 180.0


def _check(condition: bool, message: str) -> None:
    if not condition:
        raise ValueError(message)


def _vec3(value: Any, name: str) -> tuple[float, float, float]:
    arr = np.asarray(value, dtype=float)
    _check(arr.shape == (3,) and bool(np.all(np.isfinite(arr))), f"{name} must be 3 finite numbers")
    return tuple(float(x) for x in arr)


def _mat3(value: Any, name: str) -> tuple[tuple[float, ...], ...]:
    arr = np.asarray(value, dtype=float)
    _check(
        arr.shape == (3, 3) and bool(np.all(np.isfinite(arr))),
        f"{name} must be a finite 3x3 matrix",
    )
    return tuple(tuple(float(x) for x in row) for row in arr)


# --------------------------------------------------------------------------------------------
# configurations


@dataclass(frozen=True)
class LaunchConfig:
    """A launch: pile, water, soil, attitude and timing (SI units unless the name says).

    Defaults are a 75 t, 15 m pile released 100 m above the seabed in 1,500 m of water, which
    hits at about 28 m/s and penetrates about 2 pile lengths (the numbers collected in the
    project's notes from Petrobras T-43/T-98 and deep-penetrating-anchor field tests).
    """

    duration_s: float = 60.0
    release_time_s: float = 20.0
    substeps: int = 10
    # pile
    mass_kg: float = 75.0e3
    length_m: float = 15.0
    diameter_m: float = 1.07
    volume_m3: float = 9.4  # displaced volume (steel shell + ballast + fins)
    added_mass_kg: float = 1.0e3  # axial added mass, about 0.1 rho_w V for a slender body
    drag_area_m2: float = 1.2  # C_D * A in water
    # water and geometry
    water_density: float = 1025.0
    water_depth_m: float = 1500.0  # depth of the seabed
    drop_height_m: float = 100.0  # tip above the seabed at release
    # soil (normally consolidated clay)
    su_mudline_kpa: float = 2.0
    su_gradient_kpa_per_m: float = 1.5
    bearing_factor: float = 12.0  # N_c at the tip
    friction_factor: float = 0.3  # adhesion alpha (includes 1 / sensitivity)
    tip_area_m2: float | None = None  # default: pi D^2 / 4
    friction_perimeter_m: float | None = None  # default: pi D (fins add to it)
    soil_density: float = 1600.0
    soil_drag_coefficient: float = 0.5
    soil_onset: str = "ramp"  # "step", "ramp", "step_ramp" or "cone" (module docstring)
    soil_onset_length_m: float | None = None  # L of the onset; default: the pile diameter
    soil_onset_jump: float = 0.5  # J of "step_ramp"
    strain_rate_factor: float = 0.1  # beta, per decade of strain rate
    reference_strain_rate: float = 1.0e-5  # 1/s, that of the laboratory strength
    # attitude
    long_axis: str = "z"
    hang_tilt_deg: float = 0.3
    hang_azimuth_deg: float = 200.0
    final_tilt_deg: float = 1.5
    final_azimuth_deg: float = 60.0
    soil_tilt_length_m: float = 3.0  # e-folding penetration over which the final tilt sets in
    spin_rate_deg_s: float = 40.0  # about the long axis, at terminal velocity
    initial_spin_deg: float = 0.0
    wobble_amplitude_deg: float = 0.5
    wobble_wavelength_m: float = 40.0  # distance travelled per wobble cycle
    wobble_ellipticity: float = 0.5  # 0: planar, 1: circular coning
    wobble_azimuth_deg: float = 30.0
    wobble_phase_deg: float = 0.0
    wobble_growth_m: float = 10.0
    hang_tilt_decay_m: float = 20.0
    # the vessel's heave carried down the wire while the pile hangs (0: hanging at rest)
    hang_heave_m: float = 0.0  # amplitude, m
    hang_heave_period_s: float = 8.0
    hang_heave_phase_deg: float = 0.0  # phase of the displacement's sine at t = 0
    g: float = G0

    def __post_init__(self) -> None:
        positive = (
            "duration_s", "mass_kg", "length_m", "diameter_m", "volume_m3", "drag_area_m2",
            "water_density", "water_depth_m", "drop_height_m", "bearing_factor", "soil_density",
            "reference_strain_rate", "soil_tilt_length_m", "wobble_wavelength_m",
            "wobble_growth_m", "hang_tilt_decay_m", "hang_heave_period_s", "g",
        )  # fmt: skip
        for name in positive:
            value = getattr(self, name)
            _check(math.isfinite(value) and value > 0, f"{name} must be positive, got {value}")
        for name in (
            "release_time_s", "added_mass_kg", "su_mudline_kpa", "su_gradient_kpa_per_m",
            "friction_factor", "soil_drag_coefficient", "strain_rate_factor", "hang_tilt_deg",
            "final_tilt_deg", "wobble_amplitude_deg", "hang_heave_m",
        ):  # fmt: skip
            value = getattr(self, name)
            _check(math.isfinite(value) and value >= 0, f"{name} must be >= 0, got {value}")
        _check(int(self.substeps) == self.substeps and self.substeps >= 1, "substeps must be >= 1")
        _check(self.long_axis in quat.LONG_AXES, f"long_axis must be one of {quat.LONG_AXES}")
        _check(self.mass_kg > self.water_density * self.volume_m3, "the pile must sink in water")
        _check(0.0 <= self.wobble_ellipticity <= 1.0, "wobble_ellipticity must be in [0, 1]")
        _check(
            self.soil_onset in SOIL_ONSETS,
            f"soil_onset must be one of {SOIL_ONSETS}, got {self.soil_onset!r}",
        )
        length = self.soil_onset_length_m
        _check(
            length is None or (math.isfinite(length) and length > 0),
            f"soil_onset_length_m must be positive, got {length}",
        )
        _check(0.0 <= self.soil_onset_jump <= 1.0, "soil_onset_jump must be in [0, 1]")
        _check(self.release_time_s < self.duration_s, "release_time_s must be before the end")
        depth_head = self.water_depth_m - self.drop_height_m - self.length_m
        _check(depth_head > 0, "the pile must start under water (drop height too large)")

    @property
    def tip_area(self) -> float:
        """Tip bearing area, m^2."""
        return (
            self.tip_area_m2 if self.tip_area_m2 is not None else math.pi * self.diameter_m**2 / 4
        )

    @property
    def onset_shape(self) -> tuple[float, float, float]:
        """``(J, L, p)`` of the onset ``n(z) = J + (1 - J) min(z / L, 1)^p`` (module docstring)."""
        length = self.soil_onset_length_m or self.diameter_m
        jump, power = {
            "step": (1.0, 1.0),
            "ramp": (0.0, 1.0),
            "step_ramp": (self.soil_onset_jump, 1.0),
            "cone": (0.0, 2.0),
        }[self.soil_onset]
        return jump, length, power

    @property
    def friction_perimeter(self) -> float:
        """Perimeter in contact with the soil per metre of embedment, m."""
        p = self.friction_perimeter_m
        return p if p is not None else math.pi * self.diameter_m

    @property
    def terminal_velocity(self) -> float:
        """Analytic terminal velocity of the vertical fall in water, m/s."""
        return terminal_velocity(
            mass_kg=self.mass_kg,
            volume_m3=self.volume_m3,
            drag_area_m2=self.drag_area_m2,
            water_density=self.water_density,
            g=self.g,
        )


@dataclass(frozen=True)
class SensorConfig:
    """The IMU and pressure gauge, in datasheet units.

    Defaults: a lab-calibrated cheap MEMS unit (scale factors corrected, as the paper does
    before its filter): gyro bias up to 0.5 °/s, angle random walk 0.5 °/√h, accelerometer bias
    up to 5 mg and the paper's 0.0006 g/√Hz white noise, ±250 °/s and ±8 g ranges with 16-bit
    quantisation, a 1.6 m (1σ) pressure gauge at 10 Hz.
    """

    imu_rate_hz: float = 100.0
    # gyro
    gyro_bias_deg_s: tuple[float, float, float] = (0.25, -0.35, 0.15)
    gyro_arw_deg_sqrt_h: float = 0.5  # white noise, Allan N
    gyro_bias_rw_deg_s_sqrt_s: float = 0.0  # bias random walk rate
    gyro_scale_error: tuple[float, float, float] = (0.0, 0.0, 0.0)  # fraction
    gyro_misalignment_rad: tuple[tuple[float, ...], ...] = ((0.0,) * 3,) * 3  # off-diagonal used
    gyro_range_deg_s: float = 250.0
    gyro_lsb_deg_s: float = 250.0 / 32768.0
    # accelerometer
    accel_bias_mg: tuple[float, float, float] = (3.0, -4.0, 2.0)
    accel_vrw_g_sqrt_hz: float = 0.0006  # white noise, Allan N (paper Table 1)
    accel_bias_rw_mg_sqrt_s: float = 0.0
    accel_scale_error: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_misalignment_rad: tuple[tuple[float, ...], ...] = ((0.0,) * 3,) * 3
    accel_range_g: float = 8.0
    accel_lsb_mg: float = 8000.0 / 32768.0
    # pressure gauge (reported as depth)
    depth_noise_m: float = 1.6  # per-sample 1 sigma
    depth_rate_hz: float = 10.0
    # the gauge reads 1 + this times the true depth (the water density or gravity it was
    # converted with off: seawater over 1.5 km is 0.3 % denser than at the surface, fresh
    # water 2.5 % lighter); simulate_launch only
    gauge_scale_error: float = 0.0
    # the logger writes each stamp from the nominal rate while the IMU's clock runs off it:
    # every interval of the record (IMU and gauge) is 1 + this times the true one; the
    # truth's times are on those stamps too; simulate_launch only
    clock_rate_error: float = 0.0
    g: float = G0
    # what each IMU sample is: the mean over its interval, or the value at its stamp, of the
    # signal or of a low-pass of it (jaxins.sampling); the noise is added after it.  A bench
    # record's constant signal reads the same through any response
    imu_response: SampleResponse = dataclasses.field(default_factory=SampleResponse)

    def __post_init__(self) -> None:
        for name in ("gyro_bias_deg_s", "gyro_scale_error", "accel_bias_mg", "accel_scale_error"):
            object.__setattr__(self, name, _vec3(getattr(self, name), name))
        for name in ("gyro_misalignment_rad", "accel_misalignment_rad"):
            object.__setattr__(self, name, _mat3(getattr(self, name), name))
        for name in ("imu_rate_hz", "gyro_range_deg_s", "accel_range_g", "depth_rate_hz", "g"):
            value = getattr(self, name)
            _check(math.isfinite(value) and value > 0, f"{name} must be positive, got {value}")
        for name in (
            "gyro_arw_deg_sqrt_h", "gyro_bias_rw_deg_s_sqrt_s", "gyro_lsb_deg_s",
            "accel_vrw_g_sqrt_hz", "accel_bias_rw_mg_sqrt_s", "accel_lsb_mg", "depth_noise_m",
        ):  # fmt: skip
            value = getattr(self, name)
            _check(math.isfinite(value) and value >= 0, f"{name} must be >= 0, got {value}")
        _check(self.depth_rate_hz <= self.imu_rate_hz, "depth_rate_hz must not exceed imu_rate_hz")
        for name in ("gauge_scale_error", "clock_rate_error"):
            value = getattr(self, name)
            _check(
                math.isfinite(value) and abs(value) < 0.5,
                f"{name} must be within ±0.5, got {value}",
            )
        object.__setattr__(self, "imu_response", SampleResponse(*self.imu_response).check())

    @classmethod
    def ideal(cls, **overrides: Any) -> SensorConfig:
        """A perfect sensor: no bias, noise, scale error, quantisation or saturation."""
        values = dict(
            gyro_bias_deg_s=(0.0, 0.0, 0.0),
            gyro_arw_deg_sqrt_h=0.0,
            gyro_lsb_deg_s=0.0,
            gyro_range_deg_s=1e9,
            accel_bias_mg=(0.0, 0.0, 0.0),
            accel_vrw_g_sqrt_hz=0.0,
            accel_lsb_mg=0.0,
            accel_range_g=1e9,
            depth_noise_m=0.0,
        )
        values.update(overrides)
        return cls(**values)

    # derived quantities in SI units
    @property
    def gyro_arw(self) -> float:
        """Gyro white-noise Allan coefficient N, rad/s/√Hz (= rad/√s)."""
        return self.gyro_arw_deg_sqrt_h * _DEG / 60.0

    @property
    def gyro_sigma(self) -> float:
        """Gyro white noise per-sample σ at the IMU rate, rad/s."""
        return self.gyro_arw * math.sqrt(self.imu_rate_hz)

    @property
    def accel_vrw(self) -> float:
        """Accelerometer white-noise Allan coefficient N, m/s^2/√Hz (= m/s/√s)."""
        return self.accel_vrw_g_sqrt_hz * self.g

    @property
    def accel_sigma(self) -> float:
        """Accelerometer white noise per-sample σ at the IMU rate, m/s^2."""
        return self.accel_vrw * math.sqrt(self.imu_rate_hz)

    @property
    def depth_noise_density(self) -> float:
        """Depth white-noise Allan coefficient, m/√Hz (= per-sample σ / √(gauge rate))."""
        return self.depth_noise_m / math.sqrt(self.depth_rate_hz)


@dataclass(frozen=True)
class BenchConfig:
    """A static bench record: the IMU never moves.

    ``long_axis`` names the body axis that points up (the paper's bench test has body x
    vertical); ``tilt_deg``/``tilt_azimuth_deg`` tilt that axis off the vertical and
    ``heading_deg`` turns the unit about it (the paper's spin ψ).
    """

    duration_s: float = 600.0
    long_axis: str = "x"
    tilt_deg: float = 0.2
    tilt_azimuth_deg: float = 45.0
    heading_deg: float = 30.0
    depth_m: float = 0.0
    g: float = G0

    def __post_init__(self) -> None:
        _check(self.duration_s > 0, "duration_s must be positive")
        _check(self.long_axis in quat.LONG_AXES, f"long_axis must be one of {quat.LONG_AXES}")
        _check(0 <= self.tilt_deg <= 180, "tilt_deg must be in [0, 180]")
        _check(self.g > 0, "g must be positive")


def terminal_velocity(
    *,
    mass_kg: float,
    volume_m3: float,
    drag_area_m2: float,
    water_density: float = 1025.0,
    g: float = G0,
) -> float:
    """``sqrt(2 (m - ρ_w V) g / (ρ_w C_D A))``, m/s, of a vertical fall in still water."""
    return math.sqrt(
        2.0 * (mass_kg - water_density * volume_m3) * g / (water_density * drag_area_m2)
    )


# --------------------------------------------------------------------------------------------
# truth records


@dataclass(frozen=True)
class _Truth:
    """Fields shared by launch and bench truths (arrays at the IMU stamps, SI units)."""

    t: np.ndarray  # (n,) s
    q: np.ndarray  # (n, 4) body-to-navigation
    position_n: np.ndarray  # (n, 3) m, z up, of the IMU
    velocity_n: np.ndarray  # (n, 3) m/s
    velocity_b: np.ndarray  # (n, 3) m/s, body axes
    acceleration_n: np.ndarray  # (n, 3) m/s^2, interval mean
    angular_rate_b: np.ndarray  # (n, 3) rad/s, interval mean (noiseless gyro)
    specific_force_b: np.ndarray  # (n, 3) m/s^2, interval mean (noiseless accelerometer)
    gyro_bias_t: np.ndarray  # (n, 3) rad/s, bias at each sample
    accel_bias_t: np.ndarray  # (n, 3) m/s^2
    gyro_bias: np.ndarray  # (3,) rad/s, at the first sample
    accel_bias: np.ndarray  # (3,) m/s^2
    gyro_sigma: float  # per-sample white-noise sigma, rad/s
    accel_sigma: float  # m/s^2
    depth_sigma: float  # m, per gauge sample
    gyro_arw: float  # Allan coefficient, rad/s/sqrt(Hz)
    accel_vrw: float  # m/s^2/sqrt(Hz)
    depth_noise_density: float  # m/sqrt(Hz)
    gyro_bias_rw: float  # rad/s/sqrt(s)
    accel_bias_rw: float  # m/s^2/sqrt(s)
    imu_rate_hz: float
    depth_rate_hz: float
    saturated_gyro: int  # samples with at least one gyro axis clipped
    saturated_accel: int
    final_inclination_deg: float
    tilt_azimuth_deg: float
    final_depth_m: float  # of the IMU
    long_axis: str
    g: float
    seed: int | None
    config: dict
    sensor: dict

    @property
    def depth(self) -> np.ndarray:
        """True depth of the IMU, m, positive down."""
        return -self.position_n[:, 2]


@dataclass(frozen=True)
class LaunchTruth(_Truth):
    """Ground truth of :func:`simulate_launch`; depths and positions are of the IMU (pile head).

    Events are in s on the record's clock: ``release_time`` (motion starts), ``impact_time``
    (tip reaches the seabed), ``stop_time`` (speed returns to zero in the soil).
    ``penetration_m`` = final depth - depth at impact, of the IMU; ``tip_penetration_m`` is the
    final tip depth below the mudline.  ``peak_deceleration_g`` is the largest deceleration
    along the path (kinematic, in g); ``peak_specific_force_g`` the largest interval-mean
    specific force along the long axis.
    """

    release_time: float = math.nan
    impact_time: float = math.nan
    stop_time: float = math.nan
    fall_time: float = math.nan
    impact_depth_m: float = math.nan
    impact_speed_m_s: float = math.nan
    penetration_m: float = math.nan
    tip_penetration_m: float = math.nan
    penetration_time: float = math.nan
    peak_deceleration_g: float = math.nan
    peak_specific_force_g: float = math.nan
    terminal_velocity_m_s: float = math.nan
    water_depth_m: float = math.nan
    kind: str = "launch"

    @property
    def events(self) -> dict[str, float]:
        """Event times, s."""
        return {
            "release_time": self.release_time,
            "impact_time": self.impact_time,
            "stop_time": self.stop_time,
        }


@dataclass(frozen=True)
class BenchTruth(_Truth):
    """Ground truth of :func:`simulate_bench` (constant attitude, zero motion)."""

    kind: str = "bench"


@dataclass(frozen=True)
class MotionTruth(_Truth):
    """Ground truth of :func:`simulate_motion` (arrays at the IMU stamps); the motion runs
    from ``motion_start`` to ``motion_end`` (s), at rest before and after."""

    motion_start: float = math.nan
    motion_end: float = math.nan
    peak_rate_deg_s: float = math.nan
    peak_acceleration_g: float = math.nan
    kind: str = "motion"


_TRUTH_ARRAYS = (
    "t", "q", "position_n", "velocity_n", "velocity_b", "acceleration_n", "angular_rate_b",
    "specific_force_b", "gyro_bias_t", "accel_bias_t",
)  # fmt: skip


def _truth_fields(cls: type) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(cls))


def write_truth(path_prefix: str | os.PathLike[str], truth: LaunchTruth | BenchTruth) -> None:
    """Write ``PREFIX.truth.json`` (scalars, events, biases, configs) and ``PREFIX.truth.npz``
    (the true trajectory at the IMU stamps, compressed)."""
    prefix = os.fspath(path_prefix)
    meta: dict[str, Any] = {}
    for name in _truth_fields(type(truth)):
        if name in _TRUTH_ARRAYS:
            continue
        value = getattr(truth, name)
        if isinstance(value, np.ndarray):
            value = value.tolist()
        elif isinstance(value, float) and not math.isfinite(value):
            value = None
        meta[name] = value
    meta["conventions"] = (
        "navigation frame x,y horizontal, z up; depth = -z (m); q = [a,b,c,d] scalar first, "
        "body to navigation; position/velocity/depth of the IMU; SI units (rad, s, m)"
    )
    if isinstance(truth, LaunchTruth):
        meta["events"] = truth.events
    with open(prefix + ".truth.json", "w", encoding="utf-8") as handle:
        json.dump(meta, handle, indent=2, sort_keys=True)
        handle.write("\n")
    np.savez_compressed(
        prefix + ".truth.npz", **{name: getattr(truth, name) for name in _TRUTH_ARRAYS}
    )


def read_truth(path_prefix: str | os.PathLike[str]) -> LaunchTruth | BenchTruth:
    """Read what :func:`write_truth` wrote."""
    prefix = os.fspath(path_prefix)
    with open(prefix + ".truth.json", encoding="utf-8") as handle:
        meta = json.load(handle)
    cls = {"launch": LaunchTruth, "bench": BenchTruth}.get(meta.get("kind"))
    if cls is None:
        raise ValueError(f"{prefix}.truth.json is not a jaxins truth sidecar")
    with np.load(prefix + ".truth.npz") as arrays:
        values: dict[str, Any] = {name: np.asarray(arrays[name]) for name in _TRUTH_ARRAYS}
    for name in _truth_fields(cls):
        if name in values:
            continue
        value = meta.get(name)
        if name in ("gyro_bias", "accel_bias"):
            value = np.asarray(value, dtype=float)
        elif value is None and name not in ("seed",):
            value = math.nan
        values[name] = value
    return cls(**values)


# --------------------------------------------------------------------------------------------
# the launch dynamics


def _launch_params(launch: LaunchConfig) -> dict[str, float]:
    """The traced (floating) parameters of a launch, in SI units."""
    c = launch
    v_t = c.terminal_velocity
    hang = c.hang_tilt_deg * _DEG
    final = c.final_tilt_deg * _DEG
    head_depth0 = c.water_depth_m - c.drop_height_m - c.length_m * math.cos(hang)
    return {
        "release": c.release_time_s,
        "m_eff": c.mass_kg + c.added_mass_kg,
        "mass": c.mass_kg,
        "volume": c.volume_m3,
        "length": c.length_m,
        "diameter": c.diameter_m,
        "k_water": 0.5 * c.water_density * c.drag_area_m2,
        "rho_w": c.water_density,
        "water_depth": c.water_depth_m,
        "su0": c.su_mudline_kpa * 1e3,
        "su_k": c.su_gradient_kpa_per_m * 1e3,
        "n_c": c.bearing_factor,
        "alpha": c.friction_factor,
        "tip_area": c.tip_area,
        "perimeter": c.friction_perimeter,
        "rho_s": c.soil_density,
        "cd_soil": c.soil_drag_coefficient,
        "onset_jump": c.onset_shape[0],
        "onset_length": c.onset_shape[1],
        "onset_power": c.onset_shape[2],
        "beta": c.strain_rate_factor,
        "rate_ref": c.reference_strain_rate,
        "w_hang_x": hang * math.cos(c.hang_azimuth_deg * _DEG),
        "w_hang_y": hang * math.sin(c.hang_azimuth_deg * _DEG),
        "w_final_x": final * math.cos(c.final_azimuth_deg * _DEG),
        "w_final_y": final * math.sin(c.final_azimuth_deg * _DEG),
        "soil_tilt_length": c.soil_tilt_length_m,
        "spin_per_m": c.spin_rate_deg_s * _DEG / v_t,
        "spin0": c.initial_spin_deg * _DEG,
        "wob_amp": c.wobble_amplitude_deg * _DEG,
        "wob_k": 2.0 * math.pi / c.wobble_wavelength_m,
        "wob_ell": c.wobble_ellipticity,
        "wob_az": c.wobble_azimuth_deg * _DEG,
        "wob_phase": c.wobble_phase_deg * _DEG,
        "wob_growth": c.wobble_growth_m,
        "hang_decay": c.hang_tilt_decay_m,
        "heave_amp": c.hang_heave_m,
        "heave_w": 2.0 * math.pi / c.hang_heave_period_s,
        "heave_phase": c.hang_heave_phase_deg * _DEG,
        "head_depth0": head_depth0,
        "g": c.g,
    }


def _attitude(prm: dict[str, Array], sigma: Array, zeta: Array, q_mount: Array) -> Array:
    """Body-to-navigation quaternion after travelling ``sigma`` m, ``zeta`` m of it in soil."""
    w_hang = jnp.stack([prm["w_hang_x"], prm["w_hang_y"]])
    w_final = jnp.stack([prm["w_final_x"], prm["w_final_y"]])
    phase = prm["wob_k"] * sigma + prm["wob_phase"]
    ellipse = jnp.stack([jnp.cos(phase), prm["wob_ell"] * jnp.sin(phase)])
    ca, sa = jnp.cos(prm["wob_az"]), jnp.sin(prm["wob_az"])
    wobble = jnp.stack([ca * ellipse[0] - sa * ellipse[1], sa * ellipse[0] + ca * ellipse[1]])
    w_free = (
        w_hang * jnp.exp(-sigma / prm["hang_decay"])
        + prm["wob_amp"] * (1.0 - jnp.exp(-sigma / prm["wob_growth"])) * wobble
    )
    w = w_final + (w_free - w_final) * jnp.exp(-zeta / prm["soil_tilt_length"])
    # tilt: rotation about the horizontal axis e_z x (w, 0), by the angle |w|
    q_tilt = quat.from_rotation_vector(jnp.stack([-w[1], w[0], jnp.zeros_like(w[0])]))
    spin = prm["spin0"] + prm["spin_per_m"] * sigma
    z = jnp.zeros_like(spin)
    q_spin = jnp.stack([jnp.cos(0.5 * spin), z, z, jnp.sin(0.5 * spin)])
    return quat.multiply(quat.multiply(q_tilt, q_spin), q_mount)


def _mean_rotation_factor(phi: Array) -> Array:
    """``(1/h) ∫_0^h exp(-[ω]× τ) dτ`` for the rotation vector ``φ = ω h`` (3x3).

    ``= I - (1 - cos θ)/θ² Φ + (θ - sin θ)/θ³ Φ²`` with ``Φ = [φ]×``, ``θ = |φ|``: the mean
    of ``R(τ)^T R(0)`` over a step of constant body rate.
    """
    sq = jnp.sum(phi * phi)
    small = sq < 1e-6
    theta = jnp.sqrt(jnp.where(small, 1.0, sq))
    c1 = jnp.where(small, 0.5 - sq / 24.0 + sq * sq / 720.0, (1.0 - jnp.cos(theta)) / sq)
    c2 = jnp.where(
        small, 1.0 / 6.0 - sq / 120.0 + sq * sq / 5040.0, (theta - jnp.sin(theta)) / (sq * theta)
    )
    x, y, z = phi
    o = jnp.zeros_like(x)
    skew = jnp.array([[o, -z, y], [z, o, -x], [-y, x, o]])
    return jnp.eye(3, dtype=phi.dtype) - c1 * skew + c2 * (skew @ skew)


@partial(jax.jit, static_argnames=("n", "substeps", "rate", "long_axis"))
def _launch_truth(prm: dict[str, Array], *, n: int, substeps: int, rate: float, long_axis: str):
    """Integrate a launch: ``n`` IMU samples at ``rate`` Hz, ``substeps`` internal steps each.

    Internal node ``j`` is at time ``(j - substeps) h``; IMU stamp ``i`` (time ``i / rate``)
    is node ``(i + 1) substeps``, so the first sample's interval is before ``t = 0``.
    """
    h = 1.0 / (rate * substeps)
    mount = quat.long_axis_matrix(long_axis)
    q_mount = quat.from_dcm(jnp.asarray(mount.T))
    e_long = jnp.asarray(mount[:, 2])
    g = prm["g"]
    g_n = jnp.stack([0.0 * g, 0.0 * g, -g])
    length = prm["length"]

    def engaged_integral(z):
        """``∫_0^z n(z') dz'`` of the onset (0 for ``z <= 0``)."""
        z = jnp.maximum(z, 0.0)
        big_l, p = prm["onset_length"], prm["onset_power"]
        x = jnp.minimum(z / big_l, 1.0)
        inside = big_l * x ** (p + 1.0) / (p + 1.0)
        shaped = inside + jnp.maximum(z - big_l, 0.0)
        return prm["onset_jump"] * z + (1.0 - prm["onset_jump"]) * shaped

    def soil_and_weight(s, z_tip, u_z):
        z = jnp.maximum(z_tip, 0.0)
        embedded = jnp.minimum(z, length)
        # the onset averaged over this step's path z_tip -> z_tip + h s u_z (exact at contact)
        dz = h * s * u_z
        moving = dz > 1e-12
        z_end = z_tip + jnp.where(moving, dz, 0.0)
        mean_n = (engaged_integral(z_end) - engaged_integral(z_tip)) / jnp.where(moving, dz, 1.0)
        x0 = jnp.minimum(z / prm["onset_length"], 1.0)
        n_here = jnp.where(
            z_tip > 0,
            prm["onset_jump"] + (1.0 - prm["onset_jump"]) * x0 ** prm["onset_power"],
            0.0,
        )
        nose = jnp.where(moving, mean_n, n_here)
        su_tip = prm["su0"] + prm["su_k"] * z
        top = z - embedded
        su_integral = prm["su0"] * embedded + 0.5 * prm["su_k"] * (z * z - top * top)
        rate_factor = 1.0 + prm["beta"] * jnp.log10(
            1.0 + jnp.abs(s) / (prm["diameter"] * prm["rate_ref"])
        )
        bearing = prm["n_c"] * su_tip * prm["tip_area"] * nose
        friction = prm["alpha"] * prm["perimeter"] * su_integral
        drag_soil = 0.5 * prm["rho_s"] * prm["cd_soil"] * prm["tip_area"] * nose * s * s
        resistance = rate_factor * (bearing + friction) + drag_soil
        buoyancy = (
            prm["rho_w"] * prm["volume"]
            + (prm["rho_s"] - prm["rho_w"]) * prm["volume"] * embedded / length
        )
        weight = (prm["mass"] - buoyancy) * g * u_z
        return weight - prm["k_water"] * s * jnp.abs(s) - resistance

    def heave_speed(tau):
        """Speed along the axis, tip first, of the heave ``A sin(w tau + phase)`` (up)."""
        w = prm["heave_w"]
        return -prm["heave_amp"] * w * jnp.cos(w * tau + prm["heave_phase"])

    def step(carry, j):
        s, sigma, zeta, p, v, q = carry
        tau = (j - substeps) * h
        released = tau >= prm["release"] - 0.5 * h
        u = quat.rotate(q, e_long)
        z_tip = -p[2] + length * u[2] - prm["water_depth"]
        sdot = soil_and_weight(s, z_tip, u[2]) / prm["m_eff"]
        # released with the heave's speed, which may be upward (s < 0) for a moment
        s_fall = s + h * sdot
        s_fall = jnp.where(z_tip > 0, jnp.maximum(s_fall, 0.0), s_fall)
        s_new = jnp.where(released, s_fall, heave_speed(tau + h))
        sigma_new = sigma + jnp.where(released, 0.5 * h * (s + s_new), 0.0)
        zeta_new = zeta + jnp.where(z_tip > 0, sigma_new - sigma, 0.0)
        q_new = _attitude(prm, sigma_new, zeta_new, q_mount)
        v_new = -s_new * quat.rotate(q_new, e_long)
        p_new = p + 0.5 * h * (v + v_new)
        a = (v_new - v) / h
        omega = quat.to_rotation_vector(quat.multiply(quat.conjugate(q), q_new)) / h
        f_mean = _mean_rotation_factor(omega * h) @ quat.rotate_inverse(q, a - g_n)
        z_tip_new = -p_new[2] + length * quat.rotate(q_new, e_long)[2] - prm["water_depth"]
        out = {
            "s": s_new,
            "z_tip": z_tip_new,
            "p": p_new,
            "v": v_new,
            "q": q_new,
            "a": a,
            "omega": omega,
            "f": f_mean,
        }
        return (s_new, sigma_new, zeta_new, p_new, v_new, q_new), out

    zero = jnp.zeros((), dtype=jnp.float64)
    q0 = _attitude(prm, zero, zero, q_mount)
    u0 = quat.rotate(q0, e_long)
    tau0 = -substeps * h
    heave0 = prm["heave_amp"] * jnp.sin(prm["heave_w"] * tau0 + prm["heave_phase"])
    s0 = heave_speed(tau0)
    p0 = jnp.stack([zero, zero, -prm["head_depth0"]]) + heave0 * u0
    init = (s0, zero, zero, p0, -s0 * u0, q0)
    _, out = jax.lax.scan(step, init, jnp.arange(n * substeps))

    def per_sample(x):
        return x.reshape((n, substeps, *x.shape[1:]))

    stamp = {k: per_sample(out[k])[:, -1] for k in ("p", "v", "q")}
    means = {k: per_sample(out[k]).mean(axis=1) for k in ("a", "omega", "f")}
    means["fine"] = {k: out[k] for k in ("omega", "f")}  # per substep, for a sensor's response

    # events, on the internal nodes (node j + 1 is output j), interpolated where it matters
    node_t = (jnp.arange(n * substeps) + 1 - substeps) * h
    z_tip = jnp.concatenate(
        [(-p0[2] + length * quat.rotate(q0, e_long)[2] - prm["water_depth"])[None], out["z_tip"]]
    )
    s_all = jnp.concatenate([s0[None], out["s"]])
    depth_all = jnp.concatenate([-p0[2][None], -out["p"][:, 2]])
    t_all = jnp.concatenate([(-substeps * h) * jnp.ones(1), node_t])
    hit = z_tip > 0
    has_impact = jnp.any(hit)
    j1 = jnp.maximum(jnp.argmax(hit), 1)
    frac = -z_tip[j1 - 1] / (z_tip[j1] - z_tip[j1 - 1])

    def interp(x):
        return x[j1 - 1] + frac * (x[j1] - x[j1 - 1])

    idx = jnp.arange(t_all.shape[0])
    stopped = (s_all == 0.0) & (idx > j1) & has_impact
    has_stop = jnp.any(stopped)
    j_stop = jnp.argmax(stopped)
    decel = (s_all[:-1] - s_all[1:]) / h / g
    f_axial = out["f"] @ e_long / g
    events = {
        "has_impact": has_impact,
        "has_stop": has_stop,
        "release_time": t_all[jnp.argmax(t_all >= prm["release"] - 0.5 * h)],
        "impact_time": interp(t_all),
        "impact_depth": interp(depth_all),
        "impact_speed": interp(s_all),
        "stop_time": t_all[j_stop],
        "stop_depth": depth_all[j_stop],
        "peak_deceleration_g": jnp.max(decel),
        "peak_specific_force_g": jnp.max(f_axial),
        "final_tip_penetration": z_tip[-1],
        "moving_at_end": s_all[-1] > 0,
    }
    return stamp, means, events


# --------------------------------------------------------------------------------------------
# the sensor model


def _sensor_params(sensor: SensorConfig) -> dict[str, Array]:
    g = sensor.g
    dt = 1.0 / sensor.imu_rate_hz
    return {
        "g_bias": jnp.asarray(sensor.gyro_bias_deg_s) * _DEG,
        "g_sigma": jnp.asarray(sensor.gyro_sigma),
        "g_rw_step": jnp.asarray(sensor.gyro_bias_rw_deg_s_sqrt_s * _DEG * math.sqrt(dt)),
        "g_matrix": jnp.eye(3)
        + jnp.diag(jnp.asarray(sensor.gyro_scale_error))
        + jnp.asarray(sensor.gyro_misalignment_rad) * (1.0 - jnp.eye(3)),
        "g_range": jnp.asarray(sensor.gyro_range_deg_s * _DEG),
        "g_lsb": jnp.asarray(sensor.gyro_lsb_deg_s * _DEG),
        "a_bias": jnp.asarray(sensor.accel_bias_mg) * 1e-3 * g,
        "a_sigma": jnp.asarray(sensor.accel_sigma),
        "a_rw_step": jnp.asarray(sensor.accel_bias_rw_mg_sqrt_s * 1e-3 * g * math.sqrt(dt)),
        "a_matrix": jnp.eye(3)
        + jnp.diag(jnp.asarray(sensor.accel_scale_error))
        + jnp.asarray(sensor.accel_misalignment_rad) * (1.0 - jnp.eye(3)),
        "a_range": jnp.asarray(sensor.accel_range_g * g),
        "a_lsb": jnp.asarray(sensor.accel_lsb_mg * 1e-3 * g),
        "d_sigma": jnp.asarray(sensor.depth_noise_m),
    }


def _quantise(x: Array, lsb: Array) -> Array:
    safe = jnp.where(lsb > 0, lsb, 1.0)
    return jnp.where(lsb > 0, jnp.round(x / safe) * safe, x)


def sensed(
    fine: Float[np.ndarray, "k 3"], substeps: int, sensor: SensorConfig
) -> Float[np.ndarray, "n 3"]:
    """What the IMU reads, before its noise, from the true signal's means over ``substeps``
    equal steps per sample (``k = n * substeps``), through ``sensor.imu_response``: the mean
    over each sample's steps, or the last step's (a point value within ``1 / substeps`` of a
    sample), of the signal or of its low-pass (the Butterworth discretised exactly for a
    signal constant over each step, started at rest on the first step's value)."""
    response = sensor.imu_response
    x = np.asarray(fine, dtype=float)
    if math.isfinite(response.lowpass_hz):
        import scipy.signal as signal

        h = 1.0 / (sensor.imu_rate_hz * substeps)
        b, a = signal.butter(
            int(response.lowpass_order), 2 * math.pi * response.lowpass_hz, analog=True
        )
        num, den, _ = signal.cont2discrete((b, a), h, method="zoh")
        num = np.ravel(num)[1:]  # its lead is 0: without it the output is at each step's end
        start = signal.lfilter_zi(num, den)[:, None] * x[0][None, :]
        x = signal.lfilter(num, den, x, axis=0, zi=start)[0]
        if response.sampling == "mean":  # the trapezoid over each step
            x = 0.5 * (x + np.concatenate([x[:1], x[:-1]]))
    steps = x.reshape(-1, substeps, x.shape[-1])
    return steps.mean(axis=1) if response.sampling == "mean" else steps[:, -1]


@jax.jit
def _apply_sensor(key, sp, omega, f, depth, gauge):
    """Sensor outputs from the true interval means (rad/s, m/s^2) and true depth (m)."""
    n = omega.shape[0]
    keys = jax.random.split(key, 5)

    def bias_walk(k, b0, step):
        steps = step * jax.random.normal(k, (n, 3))
        walk = jnp.cumsum(steps, axis=0) - steps[0]
        return b0 + walk

    g_bias = bias_walk(keys[0], sp["g_bias"], sp["g_rw_step"])
    a_bias = bias_walk(keys[1], sp["a_bias"], sp["a_rw_step"])
    gyro = omega @ sp["g_matrix"].T + g_bias + sp["g_sigma"] * jax.random.normal(keys[2], (n, 3))
    accel = f @ sp["a_matrix"].T + a_bias + sp["a_sigma"] * jax.random.normal(keys[3], (n, 3))
    gyro_sat = jnp.sum(jnp.any(jnp.abs(gyro) > sp["g_range"], axis=1))
    accel_sat = jnp.sum(jnp.any(jnp.abs(accel) > sp["a_range"], axis=1))
    gyro = jnp.clip(_quantise(gyro, sp["g_lsb"]), -sp["g_range"], sp["g_range"])
    accel = jnp.clip(_quantise(accel, sp["a_lsb"]), -sp["a_range"], sp["a_range"])
    noisy_depth = depth + sp["d_sigma"] * jax.random.normal(keys[4], (n,))
    return gyro, accel, jnp.where(gauge, noisy_depth, jnp.nan), g_bias, a_bias, gyro_sat, accel_sat


def _gauge_mask(t: np.ndarray, rate: float, imu_rate: float) -> np.ndarray:
    """IMU stamps at which the pressure gauge delivers a sample (nearest to its own clock)."""
    period = 1.0 / rate
    n_gauge = math.floor(t[-1] / period + 1e-9) + 1
    idx = np.unique(np.rint(np.arange(n_gauge) * period * imu_rate).astype(int))
    mask = np.zeros(t.shape[0], dtype=bool)
    mask[idx[idx < t.shape[0]]] = True
    return mask


def _key(seed_or_key: int | Array) -> tuple[Array, int | None]:
    """A typed JAX PRNG key (and the seed, when given one) from an int seed or a key."""
    if isinstance(seed_or_key, (int, np.integer)):
        return jax.random.key(int(seed_or_key)), int(seed_or_key)
    key = jnp.asarray(seed_or_key)
    if not jnp.issubdtype(key.dtype, jax.dtypes.prng_key):
        key = jax.random.wrap_key_data(key.astype(jnp.uint32))
    return key, None


def _n_samples(duration: float, rate: float) -> int:
    return math.floor(duration * rate + 1e-9) + 1


def _common_truth(
    *, t, q, p, v, a, omega, f, sensor, outputs, long_axis, g, seed, config
) -> dict[str, Any]:
    _, _, _, g_bias, a_bias, gyro_sat, accel_sat = outputs
    q_last = q[-1]
    return {
        "t": t,
        "q": q,
        "position_n": p,
        "velocity_n": v,
        "velocity_b": np.einsum("nji,nj->ni", np.asarray(quat.to_dcm(q)), v),
        "acceleration_n": a,
        "angular_rate_b": omega,
        "specific_force_b": f,
        "gyro_bias_t": np.asarray(g_bias),
        "accel_bias_t": np.asarray(a_bias),
        "gyro_bias": np.asarray(g_bias[0]),
        "accel_bias": np.asarray(a_bias[0]),
        "gyro_sigma": sensor.gyro_sigma,
        "accel_sigma": sensor.accel_sigma,
        "depth_sigma": sensor.depth_noise_m,
        "gyro_arw": sensor.gyro_arw,
        "accel_vrw": sensor.accel_vrw,
        "depth_noise_density": sensor.depth_noise_density,
        "gyro_bias_rw": sensor.gyro_bias_rw_deg_s_sqrt_s * _DEG,
        "accel_bias_rw": sensor.accel_bias_rw_mg_sqrt_s * 1e-3 * sensor.g,
        "imu_rate_hz": sensor.imu_rate_hz,
        "depth_rate_hz": sensor.depth_rate_hz,
        "saturated_gyro": int(gyro_sat),
        "saturated_accel": int(accel_sat),
        "final_inclination_deg": float(np.degrees(quat.inclination(q_last, long_axis))),
        "tilt_azimuth_deg": float(np.degrees(quat.tilt_azimuth(q_last, long_axis))),
        "final_depth_m": float(-p[-1, 2]),
        "long_axis": long_axis,
        "g": g,
        "seed": seed,
        "config": dataclasses.asdict(config),
        "sensor": {**dataclasses.asdict(sensor), "imu_response": sensor.imu_response.to_json()},
    }


def simulate_launch(
    seed_or_key: int | Array,
    launch: LaunchConfig | None = None,
    sensor: SensorConfig | None = None,
) -> tuple[ImuRecord, LaunchTruth]:
    """Simulate a torpedo-pile launch: the IMU record and its ground truth.

    Args:
        seed_or_key: an ``int`` seed or a JAX PRNG key (the sensor noise; the motion itself is
            deterministic given ``launch``).
        launch: the launch (default :class:`LaunchConfig`).
        sensor: the sensors (default :class:`SensorConfig`); the IMU rate is ``sensor``'s.

    Returns:
        ``(record, truth)``: the record has ``t`` from 0 at the IMU rate, gyro (rad/s), accel
        (m/s^2) and depth (m, NaN between gauge samples); ``truth`` is a :class:`LaunchTruth`.

    Raises:
        ValueError: when the pile does not reach the seabed or is still moving at the end.
    """
    launch = LaunchConfig() if launch is None else launch
    sensor = SensorConfig() if sensor is None else sensor
    _check(abs(launch.g - sensor.g) < 1e-12, "launch.g and sensor.g must agree (both set g)")
    key, seed = _key(seed_or_key)
    rate = float(sensor.imu_rate_hz)
    n = _n_samples(launch.duration_s, rate)
    prm = {k: jnp.asarray(v, dtype=jnp.float64) for k, v in _launch_params(launch).items()}
    stamp, means, ev = _launch_truth(
        prm, n=n, substeps=int(launch.substeps), rate=rate, long_axis=launch.long_axis
    )
    ev = {k: np.asarray(v).item() for k, v in ev.items()}
    _check(bool(ev["has_impact"]), "the pile did not reach the seabed within the duration")
    _check(
        bool(ev["has_stop"]) and not bool(ev["moving_at_end"]),
        "the pile was still moving at the end of the record; lengthen duration_s",
    )
    t = np.arange(n) / rate
    gauge = _gauge_mask(t, sensor.depth_rate_hz, rate)
    p = np.asarray(stamp["p"])
    fine = means.pop("fine")
    read = [means["omega"], means["f"]]  # interval means, as computed with the truth
    if sensor.imu_response != SampleResponse():
        read = [sensed(np.asarray(fine[k]), int(launch.substeps), sensor) for k in ("omega", "f")]
    depth = (1.0 + sensor.gauge_scale_error) * -stamp["p"][:, 2]
    outputs = _apply_sensor(key, _sensor_params(sensor), read[0], read[1], depth, gauge)
    stretch = 1.0 + sensor.clock_rate_error
    t = t * stretch
    ev = {k: v * stretch if k.endswith("_time") else v for k, v in ev.items()}
    record = ImuRecord(
        t=t,
        gyro=np.asarray(outputs[0]),
        accel=np.asarray(outputs[1]),
        depth=np.asarray(outputs[2]),
        source=f"jaxins.simulate.simulate_launch(seed={seed})",
    )
    common = _common_truth(
        t=t,
        q=np.asarray(stamp["q"]),
        p=p,
        v=np.asarray(stamp["v"]),
        a=np.asarray(means["a"]),
        omega=np.asarray(means["omega"]),
        f=np.asarray(means["f"]),
        sensor=sensor,
        outputs=outputs,
        long_axis=launch.long_axis,
        g=launch.g,
        seed=seed,
        config=launch,
    )
    truth = LaunchTruth(
        **common,
        release_time=ev["release_time"],
        impact_time=ev["impact_time"],
        stop_time=ev["stop_time"],
        fall_time=ev["impact_time"] - ev["release_time"],
        impact_depth_m=ev["impact_depth"],
        impact_speed_m_s=ev["impact_speed"],
        penetration_m=common["final_depth_m"] - ev["impact_depth"],
        tip_penetration_m=ev["final_tip_penetration"],
        penetration_time=ev["stop_time"] - ev["impact_time"],
        peak_deceleration_g=ev["peak_deceleration_g"],
        peak_specific_force_g=ev["peak_specific_force_g"],
        terminal_velocity_m_s=launch.terminal_velocity,
        water_depth_m=launch.water_depth_m,
    )
    return record, truth


def simulate_bench(
    seed_or_key: int | Array,
    bench: BenchConfig | None = None,
    sensor: SensorConfig | None = None,
) -> tuple[ImuRecord, BenchTruth]:
    """Simulate a static bench record: the IMU at rest at a fixed attitude for the duration.

    The true gyro is zero and the true specific force ``R^T [0, 0, g]``; the depth channel
    reads ``bench.depth_m`` plus gauge noise.  Returns ``(record, truth)``.
    """
    bench = BenchConfig() if bench is None else bench
    sensor = SensorConfig() if sensor is None else sensor
    _check(abs(bench.g - sensor.g) < 1e-12, "bench.g and sensor.g must agree (both set g)")
    key, seed = _key(seed_or_key)
    rate = float(sensor.imu_rate_hz)
    n = _n_samples(bench.duration_s, rate)
    t = np.arange(n) / rate
    euler = np.radians([bench.tilt_azimuth_deg + 90.0, bench.tilt_deg, bench.heading_deg])
    # z-x-z with precession phi: the long axis leans towards azimuth phi - 90 degrees
    q0 = np.asarray(quat.quaternion_from_euler(euler, bench.long_axis))
    q = np.broadcast_to(q0, (n, 4)).copy()
    f0 = np.asarray(quat.rotate_inverse(q0, np.array([0.0, 0.0, bench.g])))
    f = np.broadcast_to(f0, (n, 3)).copy()
    zeros = np.zeros((n, 3))
    p = zeros.copy()
    p[:, 2] = -bench.depth_m
    gauge = _gauge_mask(t, sensor.depth_rate_hz, rate)
    outputs = _apply_sensor(key, _sensor_params(sensor), zeros, f, -p[:, 2], gauge)
    record = ImuRecord(
        t=t,
        gyro=np.asarray(outputs[0]),
        accel=np.asarray(outputs[1]),
        depth=np.asarray(outputs[2]),
        source=f"jaxins.simulate.simulate_bench(seed={seed})",
    )
    common = _common_truth(
        t=t, q=q, p=p, v=zeros, a=zeros, omega=zeros, f=f, sensor=sensor, outputs=outputs,
        long_axis=bench.long_axis, g=bench.g, seed=seed, config=bench,
    )  # fmt: skip
    return record, BenchTruth(**common)


@dataclass(frozen=True)
class MotionConfig:
    """Free motion of a hand-held, worn or vehicle-mounted IMU between two rests.

    The body turns with a smooth random rate (a sum of sinusoids of 0.2 to 2 Hz per axis,
    peaking near ``peak_rate_deg_s``) and moves along a smooth random path (sinusoids of 0.3 to
    1.5 Hz per axis, the acceleration peaking near ``peak_acceleration_g``) that starts and
    ends at the same point; both fade in and out over ``ramp_s`` at the rests.  ``heading_deg``
    and ``tilt_deg`` give the attitude at the start.
    """

    duration_s: float = 60.0
    rest_s: float = 8.0
    ramp_s: float = 1.0
    peak_rate_deg_s: float = 300.0
    peak_acceleration_g: float = 1.0
    tilt_deg: float = 5.0
    heading_deg: float = 30.0
    substeps: int = 20
    g: float = G0
    field_ut: tuple[float, float, float] | None = (20.0, 0.0, -43.0)
    mag_noise_ut: float = 0.3
    mag_disturbance_ut: float = 0.0

    def __post_init__(self) -> None:
        _check(self.duration_s > 2 * self.rest_s + 2 * self.ramp_s, "the motion needs time")
        _check(self.rest_s > 0 and self.ramp_s > 0, "rest_s and ramp_s must be positive")
        _check(self.peak_rate_deg_s >= 0 and self.peak_acceleration_g >= 0, "peaks must be >= 0")
        _check(self.substeps >= 2, "substeps must be at least 2")


def _envelope(t: np.ndarray, start: float, end: float, ramp: float) -> np.ndarray:
    """0 at rest, 1 in the motion, a sin² ramp between (smooth to its second derivative)."""
    up = np.clip((t - start) / ramp, 0.0, 1.0)
    down = np.clip((end - t) / ramp, 0.0, 1.0)
    return np.sin(0.5 * np.pi * up) ** 2 * np.sin(0.5 * np.pi * down) ** 2


def _random_sines(
    rng: np.random.Generator, t: np.ndarray, band: tuple[float, float], terms: int = 4
) -> np.ndarray:
    """``(len(t), 3)``: per axis a sum of ``terms`` sinusoids with random frequencies in
    ``band`` (Hz), phases and weights, scaled to a peak of 1."""
    out = np.zeros((t.shape[0], 3))
    for axis in range(3):
        freq = rng.uniform(*band, terms)
        phase = rng.uniform(0.0, 2 * np.pi, terms)
        weight = rng.uniform(0.3, 1.0, terms)
        out[:, axis] = np.sin(2 * np.pi * freq[None] * t[:, None] + phase[None]) @ weight
    return out / max(float(np.max(np.abs(out))), 1e-12)


@partial(jax.jit, static_argnames=())
def _integrate_rotation(q0: Array, omega: Array, dt: Array) -> Array:
    """The attitude at every fine step from a rate held constant over each (exact for it)."""

    def step(q, w):
        q = quat.normalize(quat.multiply(q, quat.from_rotation_vector(w * dt)))
        return q, q

    _, qs = jax.lax.scan(step, q0, omega)
    return jnp.concatenate([q0[None], qs])


def simulate_motion(
    seed: int,
    motion: MotionConfig | None = None,
    sensor: SensorConfig | None = None,
) -> tuple[ImuRecord, MotionTruth]:
    """Simulate an IMU in free motion between two rests: the record and its ground truth.

    The truth is integrated on a grid ``motion.substeps`` times finer than the IMU's, and
    each IMU sample is the mean of the true rate and specific force over its interval (what
    an integrating sensor delivers), so the coning of fast rotations is in the data as it is
    in a real record.  ``seed`` draws the motion and the sensor noise.  The record has no
    depth channel.
    """
    motion = MotionConfig() if motion is None else motion
    sensor = SensorConfig() if sensor is None else sensor
    _check(abs(motion.g - sensor.g) < 1e-12, "motion.g and sensor.g must agree (both set g)")
    rng = np.random.default_rng(seed)
    rate = float(sensor.imu_rate_hz)
    n = _n_samples(motion.duration_s, rate)
    m = motion.substeps
    dt = 1.0 / (rate * m)
    fine = np.arange((n - 1) * m + 1) * dt
    start, end = motion.rest_s, motion.duration_s - motion.rest_s
    env = _envelope(fine, start, end, motion.ramp_s)
    mid = fine[:-1] + 0.5 * dt
    omega = (
        _envelope(mid, start, end, motion.ramp_s)[:, None]
        * motion.peak_rate_deg_s
        * _DEG
        * _random_sines(rng, mid, (0.2, 2.0))
    )
    path = env[:, None] * _random_sines(rng, fine, (0.3, 1.5))
    accel_shape = np.gradient(np.gradient(path, dt, axis=0), dt, axis=0)
    scale = motion.peak_acceleration_g * motion.g / max(float(np.max(np.abs(accel_shape))), 1e-12)
    p_fine = scale * path
    euler = np.radians([motion.heading_deg + 90.0, motion.tilt_deg, 0.0])
    q0 = jnp.asarray(quat.quaternion_from_euler(euler, "z"))
    q_fine = np.asarray(_integrate_rotation(q0, jnp.asarray(omega), jnp.asarray(dt)))
    field = None
    if motion.field_ut is not None:
        third = (end - start) / 3.0
        bump = _envelope(np.arange(n) / rate, start + third, end - third, motion.ramp_s)
        field = np.asarray(motion.field_ut, dtype=float)[None, :] + np.outer(
            bump, [0.0, motion.mag_disturbance_ut, 0.0]
        )
    return _free_body(
        seed, rng, motion, sensor, omega, q_fine, p_fine, (start, end), field, motion.mag_noise_ut
    )


def _free_body(
    seed: int,
    rng: np.random.Generator,
    config: MotionConfig | DriveConfig,
    sensor: SensorConfig,
    omega: np.ndarray,
    q_fine: np.ndarray,
    p_fine: np.ndarray,
    span: tuple[float, float],
    field: np.ndarray | None,
    mag_noise_ut: float,
    vibration: np.ndarray | None = None,
) -> tuple[ImuRecord, MotionTruth]:
    """The record and truth of a body whose body rate ``omega`` (per fine step), attitude
    ``q_fine`` and position ``p_fine`` (m, per fine stamp) are given on a grid ``substeps``
    times finer than the IMU's: each sample the interval mean of the rate and the specific
    force, ``vibration`` (m/s², per sample, or None) added to the force, the magnetometer
    reading ``field`` (µT, navigation frame, per sample) where given."""
    rate = float(sensor.imu_rate_hz)
    m = config.substeps
    dt = 1.0 / (rate * m)
    n = omega.shape[0] // m + 1
    v_fine = np.gradient(p_fine, dt, axis=0)
    a_fine = np.gradient(v_fine, dt, axis=0)
    f_nav = a_fine + np.array([0.0, 0.0, config.g])
    f_fine = np.asarray(quat.rotate_inverse(jnp.asarray(q_fine), jnp.asarray(f_nav)))
    # interval means over (t[k-1], t[k]]: the rate is per fine step, the force per fine stamp
    # (the trapezoid over each step)
    w_mean = np.zeros((n, 3))
    w_mean[1:] = omega.reshape(n - 1, m, 3).mean(axis=1)
    f_steps = 0.5 * (f_fine[:-1] + f_fine[1:])
    f_mean = np.empty((n, 3))
    f_mean[0] = f_fine[0]
    f_mean[1:] = f_steps.reshape(n - 1, m, 3).mean(axis=1)
    a_steps = 0.5 * (a_fine[:-1] + a_fine[1:])
    a_mean = np.zeros((n, 3))
    a_mean[1:] = a_steps.reshape(n - 1, m, 3).mean(axis=1)
    t = np.arange(n) / rate
    stamps = np.arange(n) * m
    q, p, v = q_fine[stamps], p_fine[stamps], v_fine[stamps]
    key = jax.random.key(seed)
    no_gauge = np.zeros(n, dtype=bool)
    w_read, f_read = w_mean, f_mean
    if sensor.imu_response != SampleResponse():
        w_read, f_read = w_mean.copy(), f_mean.copy()
        w_read[1:] = sensed(omega, m, sensor)
        f_read[1:] = sensed(f_steps, m, sensor)
    if vibration is not None:
        f_read = f_read + vibration
    outputs = _apply_sensor(
        key, _sensor_params(sensor), jnp.asarray(w_read), jnp.asarray(f_read), -p[:, 2], no_gauge
    )
    mag = None
    if field is not None:
        mag = np.asarray(quat.rotate_inverse(jnp.asarray(q), jnp.asarray(field)))
        mag = mag + mag_noise_ut * rng.standard_normal((n, 3))
    name = "simulate_drive" if isinstance(config, DriveConfig) else "simulate_motion"
    record = ImuRecord(
        t=t,
        gyro=np.asarray(outputs[0]),
        accel=np.asarray(outputs[1]),
        mag=mag,
        source=f"jaxins.simulate.{name}(seed={seed})",
    )
    common = _common_truth(
        t=t, q=q, p=p, v=v, a=a_mean, omega=w_mean, f=f_mean, sensor=sensor, outputs=outputs,
        long_axis="z", g=config.g, seed=seed, config=config,
    )  # fmt: skip
    truth = MotionTruth(
        **common,
        motion_start=span[0],
        motion_end=span[1],
        peak_rate_deg_s=float(np.degrees(np.max(np.linalg.norm(omega, axis=1)))),
        peak_acceleration_g=float(np.max(np.linalg.norm(a_fine, axis=1)) / config.g),
    )
    return record, truth


@dataclass(frozen=True)
class DriveConfig:
    """A land vehicle on a level road between two stops, the IMU fixed to its body (x
    forward, y left, z up).

    The drive: at rest for ``rest_s``; speeding up at a rate drawn from ``accel_m_s2`` to a
    cruise speed drawn from ``speed_m_s``; ``turns`` legs, each a straight of ``straight_s``
    then a turn of ``turn_deg`` (left or right) at a yaw rate of ``yaw_rate_rad_s`` (its
    centripetal acceleration the speed times the yaw rate: 0.8 to 6 m/s² by default); a last
    straight; braking at ``brake_m_s2`` to rest; at rest for ``rest_s``, or to ``duration_s``
    where that is longer (a record of a given length).  Each change of
    acceleration or yaw rate is spread over ``smoothing_s`` (a moving mean).  The body rolls
    out of the turn and pitches against the acceleration on its suspension,
    ``roll_deg_per_m_s2`` and ``pitch_deg_per_m_s2`` degrees per m/s² (a car's 3–6°/g of roll
    and 1–3°/g of pitch).  ``vibration_m_s2``: the RMS of white vibration added to the
    specific force while the vehicle moves (the engine and the road).  A sustained
    acceleration at a low rate is what sets a vehicle apart from a hand-held body: a 0.3 g
    turn changes ``|f|`` by only 0.43 m/s² while turning it 17° from the vertical.
    """

    rest_s: float = 10.0
    speed_m_s: tuple[float, float] = (8.0, 20.0)
    accel_m_s2: tuple[float, float] = (1.5, 3.0)
    brake_m_s2: tuple[float, float] = (2.0, 4.0)
    turns: int = 3
    straight_s: tuple[float, float] = (3.0, 8.0)
    turn_deg: tuple[float, float] = (60.0, 180.0)
    yaw_rate_rad_s: tuple[float, float] = (0.1, 0.3)
    smoothing_s: float = 1.0
    roll_deg_per_m_s2: float = 0.5
    pitch_deg_per_m_s2: float = 0.3
    vibration_m_s2: float = 0.0
    duration_s: float | None = None
    substeps: int = 10
    g: float = G0

    def __post_init__(self) -> None:
        _check(self.rest_s > self.smoothing_s > 0, "rest_s must exceed smoothing_s > 0")
        _check(
            self.duration_s is None or self.duration_s > 0, "duration_s must be positive or None"
        )
        for name in (
            "speed_m_s",
            "accel_m_s2",
            "brake_m_s2",
            "straight_s",
            "turn_deg",
            "yaw_rate_rad_s",
        ):
            lo, hi = getattr(self, name)
            _check(0 < lo <= hi, f"{name} must be a range 0 < low <= high, got {(lo, hi)}")
        _check(self.turns >= 0, "turns must be >= 0")
        _check(self.vibration_m_s2 >= 0, "vibration_m_s2 must be >= 0")
        _check(self.substeps >= 2, "substeps must be at least 2")


def simulate_drive(
    seed: int, drive: DriveConfig | None = None, sensor: SensorConfig | None = None
) -> tuple[ImuRecord, MotionTruth]:
    """Simulate an IMU in a land vehicle (:class:`DriveConfig`): the record and its ground
    truth, as :func:`simulate_motion` (interval means of the rate and specific force on a
    finer grid; no depth).  ``seed`` draws the drive and the sensor noise."""
    drive = DriveConfig() if drive is None else drive
    sensor = SensorConfig() if sensor is None else sensor
    _check(abs(drive.g - sensor.g) < 1e-12, "drive.g and sensor.g must agree (both set g)")
    rng = np.random.default_rng(seed)
    rate = float(sensor.imu_rate_hz)
    dt = 1.0 / (rate * drive.substeps)
    speed = rng.uniform(*drive.speed_m_s)
    accel, brake = rng.uniform(*drive.accel_m_s2), rng.uniform(*drive.brake_m_s2)
    # (duration s, acceleration m/s², yaw rate rad/s)
    legs = [(drive.rest_s, 0.0, 0.0), (speed / accel, accel, 0.0)]
    for _ in range(drive.turns):
        legs.append((rng.uniform(*drive.straight_s), 0.0, 0.0))
        turn = math.radians(rng.uniform(*drive.turn_deg)) * rng.choice([-1.0, 1.0])
        yaw_rate = math.copysign(rng.uniform(*drive.yaw_rate_rad_s), turn)
        legs.append((turn / yaw_rate, 0.0, yaw_rate))
    legs += [(rng.uniform(*drive.straight_s), 0.0, 0.0), (speed / brake, -brake, 0.0)]
    moved = sum(leg[0] for leg in legs)
    legs.append((max(drive.rest_s, (drive.duration_s or 0.0) - moved), 0.0, 0.0))
    # on whole fine steps, the braking's rate set so that it ends the drive at rest exactly
    steps = [max(round(duration / dt), 1) for duration, _, _ in legs]
    if drive.duration_s is not None:
        steps[-1] = max(steps[-1], round(drive.duration_s / dt) - sum(steps[:-1]))
    legs[-2] = (legs[-2][0], -accel * steps[1] / steps[-2], 0.0)
    m = drive.substeps
    n = -(-sum(steps) // m) + 1
    fine = np.arange((n - 1) * m + 1) * dt
    along, yaw_rate = np.zeros(fine.shape[0] - 1), np.zeros(fine.shape[0] - 1)
    start = 0
    for count, (_, a, w) in zip(steps, legs, strict=True):
        along[start : start + count], yaw_rate[start : start + count] = a, w
        start += count
    width = max(round(drive.smoothing_s / dt), 1)
    kernel = np.ones(width) / width
    along, yaw_rate = np.convolve(along, kernel, "same"), np.convolve(yaw_rate, kernel, "same")
    # per fine step: the speed and heading at the stamps
    v = np.maximum(np.concatenate([[0.0], np.cumsum(along) * dt]), 0.0)  # never backwards
    heading = rng.uniform(0.0, 2.0 * math.pi) + np.concatenate([[0.0], np.cumsum(yaw_rate) * dt])
    yaw_rate = np.gradient(heading, dt)
    along = np.gradient(v, dt)
    velocity = np.stack([v * np.cos(heading), v * np.sin(heading), np.zeros_like(v)], axis=-1)
    p_fine = np.concatenate(
        [np.zeros((1, 3)), np.cumsum(0.5 * (velocity[1:] + velocity[:-1]), axis=0) * dt]
    )
    lateral = v * yaw_rate
    roll = math.radians(drive.roll_deg_per_m_s2) * lateral  # outwards: left side up in a left turn
    pitch = -math.radians(drive.pitch_deg_per_m_s2) * along  # nose up when speeding up

    def about(axis: int, angle: np.ndarray) -> Array:
        phi = np.zeros((angle.shape[0], 3))
        phi[:, axis] = angle
        return quat.from_rotation_vector(jnp.asarray(phi))

    q_fine = np.asarray(
        quat.multiply(quat.multiply(about(2, heading), about(1, pitch)), about(0, roll))
    )
    turned = quat.multiply(quat.conjugate(jnp.asarray(q_fine[:-1])), jnp.asarray(q_fine[1:]))
    omega = np.asarray(quat.to_rotation_vector(turned)) / dt
    moving = v[::m] > 1e-6  # m/s: the braking ends at rest to round-off
    vibration = None
    if drive.vibration_m_s2 > 0:
        vibration = drive.vibration_m_s2 * rng.standard_normal((n, 3)) * moving[:, None]
    half = 0.5 * drive.smoothing_s
    span = (drive.rest_s - half, sum(steps[:-1]) * dt + half)
    return _free_body(seed, rng, drive, sensor, omega, q_fine, p_fine, span, None, 0.0, vibration)


# --------------------------------------------------------------------------------------------
# Monte Carlo sampling


def _rng(rng: np.random.Generator | int) -> np.random.Generator:
    return rng if isinstance(rng, np.random.Generator) else np.random.default_rng(rng)


def sample_launch_config(
    rng: np.random.Generator | int,
    *,
    base: LaunchConfig | None = None,
    max_final_tilt_deg: float = 4.0,
    soil_onsets: tuple[str, ...] | None = None,
    long_axes: tuple[str, ...] | None = None,
    heave_max_m: float = 0.0,
    spin_max_deg_s: float = 90.0,
    **overrides: Any,
) -> LaunchConfig:
    """Draw a plausible launch for Monte Carlo over the literature's ranges.

    Pile mass uniform in 43 to 98 t with length (12 to 17 m) and diameter (0.76 to 1.07 m)
    growing with it and a mean density of 7,200 to 8,400 kg/m^3; ``C_D A`` 1.0 to 1.3 m^2;
    drop height 70 to 110 m; water depth 1,000 to 2,200 m; clay strength 1 to 4 kPa at the
    mudline rising 1 to 2 kPa/m, adhesion 0.3 to 0.45; final tilt uniform in
    ``[0, max_final_tilt_deg]`` at a uniform azimuth; spin uniform in ±``spin_max_deg_s``
    (90 °/s; past the gyro's 250 °/s range it clips); wobble 0.1 to 1°.
    These give impacts of about 23 to 33 m/s, tip penetrations of 2 to 3.3 pile lengths and
    peak decelerations of 1.2 to 2.5 g.
    With ``soil_onsets`` the onset of the soil's force (module docstring) is drawn uniformly
    from those names: a ramp or a jump and ramp over 1 to 3 diameters (the depth over which
    the tip's bearing factor reaches its deep value, Skempton 1951), the jump of a
    ``step_ramp`` 0.2 to 0.8 of it, a cone 1 to 2.5 diameters long; without it the onset is
    ``base``'s.
    With ``long_axes`` the IMU's mounting (the body axis along the pile, tip to head) is
    drawn uniformly from those names; without it it is ``base``'s.
    With ``heave_max_m`` > 0 the pile heaves while it hangs (the vessel's motion carried down
    the wire, uncompensated): amplitude uniform in ``[0, heave_max_m]``, period in 5 to 15 s
    (wind sea to swell), any phase, so that the release comes at any point of the heave.
    Timing (duration, release time, substeps) comes from ``base``; ``overrides`` are applied
    last.
    """
    _check(math.isfinite(spin_max_deg_s) and spin_max_deg_s >= 0, "spin_max_deg_s must be >= 0")
    r = _rng(rng)
    base = LaunchConfig() if base is None else base
    frac = r.uniform()
    mass = 43e3 + frac * (98e3 - 43e3)
    length = 12.0 + frac * 5.0 + r.uniform(-0.5, 0.5)
    diameter = 0.76 + frac * (1.07 - 0.76)
    volume = mass / r.uniform(7200.0, 8400.0)
    values = dict(
        mass_kg=mass,
        length_m=length,
        diameter_m=diameter,
        volume_m3=volume,
        added_mass_kg=0.1 * base.water_density * volume,
        drag_area_m2=r.uniform(1.0, 1.3),
        drop_height_m=r.uniform(70.0, 110.0),
        water_depth_m=r.uniform(1000.0, 2200.0),
        su_mudline_kpa=r.uniform(1.0, 4.0),
        su_gradient_kpa_per_m=r.uniform(1.0, 2.0),
        friction_factor=r.uniform(0.3, 0.45),
        hang_tilt_deg=r.uniform(0.0, 0.5),
        hang_azimuth_deg=r.uniform(0.0, 360.0),
        final_tilt_deg=r.uniform(0.0, max_final_tilt_deg),
        final_azimuth_deg=r.uniform(0.0, 360.0),
        spin_rate_deg_s=r.uniform(-spin_max_deg_s, spin_max_deg_s),
        initial_spin_deg=r.uniform(-180.0, 180.0),
        wobble_amplitude_deg=r.uniform(0.1, 1.0),
        wobble_wavelength_m=r.uniform(25.0, 60.0),
        wobble_ellipticity=r.uniform(0.0, 1.0),
        wobble_azimuth_deg=r.uniform(0.0, 360.0),
        wobble_phase_deg=r.uniform(0.0, 360.0),
        soil_tilt_length_m=r.uniform(2.0, 5.0),
    )
    if soil_onsets is not None:  # drawn last: the draws above do not depend on it
        unknown = [name for name in soil_onsets if name not in SOIL_ONSETS]
        _check(not unknown, f"soil_onsets must be among {SOIL_ONSETS}, got {unknown!r}")
        onset = str(r.choice(list(soil_onsets)))
        span = (1.0, 2.5) if onset == "cone" else (1.0, 3.0)
        values.update(
            soil_onset=onset,
            soil_onset_length_m=diameter * r.uniform(*span),
            soil_onset_jump=r.uniform(0.2, 0.8),
        )
    if long_axes is not None:  # drawn after the onset: the draws above do not depend on it
        unknown = [name for name in long_axes if name not in quat.LONG_AXES]
        _check(bool(long_axes) and not unknown, f"long_axes must be among {quat.LONG_AXES}")
        values["long_axis"] = str(r.choice(list(long_axes)))
    _check(math.isfinite(heave_max_m) and heave_max_m >= 0, "heave_max_m must be >= 0")
    if heave_max_m > 0:  # drawn last: the draws above do not depend on it
        values.update(
            hang_heave_m=r.uniform(0.0, heave_max_m),
            hang_heave_period_s=r.uniform(5.0, 15.0),
            hang_heave_phase_deg=r.uniform(0.0, 360.0),
        )
    values.update(overrides)
    return dataclasses.replace(base, **values)


def sample_sensor_config(
    rng: np.random.Generator | int,
    *,
    base: SensorConfig | None = None,
    gyro_bias_max_deg_s: float = 0.5,
    gyro_arw_range_deg_sqrt_h: tuple[float, float] = (0.3, 0.7),
    accel_bias_max_mg: float = 5.0,
    accel_vrw_range_g_sqrt_hz: tuple[float, float] = (0.0004, 0.0008),
    scale_error_max: float = 0.0,
    misalignment_max_rad: float = 0.0,
    imu_rates_hz: tuple[float, ...] | None = None,
    accel_bias_walk_max_mg_sqrt_s: float = 0.0,
    gyro_bias_walk_max_deg_s_sqrt_s: float = 0.0,
    clock_error_max: float = 0.0,
    gauge_scale_max: float = 0.0,
    **overrides: Any,
) -> SensorConfig:
    """Draw a sensor for Monte Carlo: biases uniform in ``±max`` per axis, white-noise
    coefficients uniform in their ranges, and (off by default, since the filters take scale
    factors as calibrated) scale-factor errors and misalignments uniform in ``±max``.  The rate
    is drawn uniformly from ``imu_rates_hz`` when given; it, the ranges, quantisation and
    pressure gauge otherwise come from ``base``.  With a positive ``*_walk_max``, the
    accelerometer's (mg/√s) or gyro's (°/s/√s) bias random walk is drawn uniformly in 0 to
    it (after every other draw, so the rest of a seed's sensor is unchanged); and after them,
    with a positive ``clock_error_max`` or ``gauge_scale_max``, the IMU clock's rate error and
    the gauge's scale error (fractions, :class:`SensorConfig`) uniformly in ``±max``."""
    r = _rng(rng)
    base = SensorConfig() if base is None else base
    off = 1.0 - np.eye(3)
    values = dict(
        gyro_bias_deg_s=tuple(r.uniform(-gyro_bias_max_deg_s, gyro_bias_max_deg_s, 3)),
        gyro_arw_deg_sqrt_h=r.uniform(*gyro_arw_range_deg_sqrt_h),
        accel_bias_mg=tuple(r.uniform(-accel_bias_max_mg, accel_bias_max_mg, 3)),
        accel_vrw_g_sqrt_hz=r.uniform(*accel_vrw_range_g_sqrt_hz),
        gyro_scale_error=tuple(r.uniform(-scale_error_max, scale_error_max, 3)),
        accel_scale_error=tuple(r.uniform(-scale_error_max, scale_error_max, 3)),
        gyro_misalignment_rad=r.uniform(-misalignment_max_rad, misalignment_max_rad, (3, 3)) * off,
        accel_misalignment_rad=r.uniform(-misalignment_max_rad, misalignment_max_rad, (3, 3)) * off,
    )
    if imu_rates_hz is not None:  # drawn last: the draws above do not depend on it
        values["imu_rate_hz"] = float(r.choice(list(imu_rates_hz)))
    if accel_bias_walk_max_mg_sqrt_s > 0:
        values["accel_bias_rw_mg_sqrt_s"] = r.uniform(0.0, accel_bias_walk_max_mg_sqrt_s)
    if gyro_bias_walk_max_deg_s_sqrt_s > 0:
        values["gyro_bias_rw_deg_s_sqrt_s"] = r.uniform(0.0, gyro_bias_walk_max_deg_s_sqrt_s)
    if clock_error_max > 0:
        values["clock_rate_error"] = r.uniform(-clock_error_max, clock_error_max)
    if gauge_scale_max > 0:
        values["gauge_scale_error"] = r.uniform(-gauge_scale_max, gauge_scale_max)
    values.update(overrides)
    return dataclasses.replace(base, **values)
