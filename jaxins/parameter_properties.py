"""The noise levels, priors and gates a user may set, as physical quantities: one validator.

Each keyword of :func:`jaxins.attitude.attitude_params` and
:func:`jaxins.translation.translation_params` that the command line, a params file
(:mod:`jaxins.params_file`) or :class:`jaxins.reconstruct.ReconstructSettings` may set has a
:class:`ParameterProperties` entry in :data:`PROPERTIES`: its unit, whether 0 or ``inf`` has a
meaning, and the range a MEMS IMU, a pressure gauge and a launch make plausible.
:func:`check_parameter` is the one check all of them go through:

* not a number, NaN, negative, 0 or ``inf`` where it has no meaning: ``ValueError``, one
  sentence naming where the value came from;
* more than :data:`ABSURD_FACTOR` times outside the plausible range: ``ValueError`` too (a
  unit slip, not a sensor), except far below it for a random walk whose truth may be 0;
* outside the plausible range: accepted, with a sentence for the result's notes.

The plausible ranges span consumer to tactical MEMS parts (datasheets of the ADXL35x,
BMI160, ADIS1646x, STIM300 families) and the motion allowance a filter needs on moving
platforms; they are documented here and in the README.
"""

from __future__ import annotations

import math
from typing import Any, NamedTuple

__all__ = ["ABSURD_FACTOR", "PROPERTIES", "ParameterProperties", "check_parameter"]


class ParameterProperties(NamedTuple):
    """What a parameter is and which values make sense.

    Attributes:
        unit: its SI unit.
        low: smallest plausible value (same unit).
        high: largest plausible value.
        zero: 0 has a meaning (e.g. an exact prior) and is accepted.
        infinite: ``inf`` has a meaning (no gate) and is accepted.
        may_vanish: a process noise whose truth may be 0 (a bias random walk): values far
            below ``low`` get a note, not a refusal (tuning may drive them there).
        help: one line for ``--help`` and messages.
    """

    unit: str
    low: float
    high: float
    zero: bool = False
    infinite: bool = False
    may_vanish: bool = False
    help: str = ""


#: values beyond this factor outside the plausible range are refused, not warned about
ABSURD_FACTOR = 1e3

PROPERTIES: dict[str, ParameterProperties] = {
    "gyro_noise_density": ParameterProperties(
        "rad/s/√Hz", 1e-6, 2e-2, help="gyro white noise (angle random walk)"
    ),
    "gyro_bias_walk": ParameterProperties(
        "rad/s/√s", 1e-9, 1e-2, may_vanish=True, help="gyro-bias random walk"
    ),
    "accel_sigma": ParameterProperties(
        "m/s²", 1e-4, 5.0, help="accelerometer σ per sample in the gravity update"
    ),
    "tilt_sigma0": ParameterProperties("rad", 1e-5, math.pi, help="prior σ of roll and pitch"),
    "heading_sigma0": ParameterProperties(
        "rad", 1e-5, 2 * math.pi, zero=True, help="prior σ of the heading (0: it defines nav x)"
    ),
    "heading_sigma_max": ParameterProperties(
        "rad", 1e-3, 2 * math.pi, infinite=True, help="cap on the heading σ without a heading aid"
    ),
    "gyro_scale_noise": ParameterProperties(
        "√s", 1e-5, 0.1, zero=True, help="gyro noise density per rad/s of rate (scale errors)"
    ),
    "accel_scale_noise": ParameterProperties(
        "√s", 1e-5, 0.1, zero=True, help="velocity noise density per m/s² of specific force"
    ),
    "accel_scale_sigma": ParameterProperties(
        "",
        1e-5,
        0.05,
        zero=True,
        help="1σ of the accelerometer's long-axis scale factor the results allow for",
    ),
    "gauge_scale_sigma": ParameterProperties(
        "",
        1e-5,
        0.05,
        zero=True,
        help="1σ of the depth gauge's scale factor the depths allow for",
    ),
    "accel_scale_rest": ParameterProperties(
        "m/s²",
        1.0,
        20.0,
        zero=True,
        help="size of the specific force where that noise vanishes (g: a launch; 0: a walk)",
    ),
    "velocity_bound": ParameterProperties(
        "m/s",
        1e-3,
        1e3,
        infinite=True,
        help="σ of one reading of the attitude block's velocity bound (inf: no bound)",
    ),
    "velocity_noise_density": ParameterProperties(
        "m/s²/√Hz", 1e-6, 1.0, zero=True, help="the attitude block's velocity white noise"
    ),
    "gyro_bias_sigma0": ParameterProperties("rad/s", 1e-7, 0.5, help="prior σ of a gyro bias"),
    "accel_bias_sigma0": ParameterProperties(
        "m/s²", 1e-5, 2.0, help="prior σ of an accelerometer bias"
    ),
    "accel_bias_walk": ParameterProperties(
        "m/s²/√s", 1e-8, 0.1, may_vanish=True, help="accelerometer-bias random walk"
    ),
    "gravity_gate": ParameterProperties(
        "m/s²", 1e-3, 10.0, infinite=True, help="use gravity only where | |f| - g | is below this"
    ),
    "nis_gate": ParameterProperties(
        "", 1.0, 1e4, infinite=True, help="innovation (NIS) gate on the updates"
    ),
    "depth_gate": ParameterProperties(
        "", 1.0, 1e4, infinite=True, help="innovation (NIS) gate on the depth updates"
    ),
    "position_noise": ParameterProperties(
        "m/√s", 1e-6, 1.0, may_vanish=True, help="position process noise"
    ),
    "accel_noise_density": ParameterProperties(
        "m/s²/√Hz", 1e-5, 1.0, help="accelerometer white noise (velocity random walk)"
    ),
    "depth_sigma": ParameterProperties("m", 1e-4, 10.0, help="depth-gauge σ per sample"),
    "depth_timing": ParameterProperties(
        "s", 1e-3, 5.0, zero=True, help="σ of the instant a depth sample stands for"
    ),
    "gauge_lag_sigma0": ParameterProperties(
        "s", 1e-3, 5.0, zero=True, help="prior σ of the depth gauge's lag (0: no lag state)"
    ),
    # a pile at rest has no velocity at all: the likelihood bounds the ZUPT's σ only from
    # above, and tuning takes it down to the velocity one accelerometer sample's noise makes
    "zupt_sigma": ParameterProperties(
        "m/s", 1e-6, 1.0, may_vanish=True, help="zero-velocity update σ"
    ),
}


def check_parameter(name: str, value: Any, *, where: str) -> str | None:
    """Check one value of :data:`PROPERTIES`; return a note when it is implausible.

    Args:
        name: the parameter (a key of :data:`PROPERTIES`).
        value: its value, in the unit of :data:`PROPERTIES`.
        where: how to name it in a message, e.g. ``"--accel-sigma"`` or
            ``'"attitude.accel_sigma" in tuned.json'``.

    Returns:
        None, or one sentence saying the value is outside the plausible range.

    Raises:
        ValueError: one sentence, for an unknown name, a value that is not a number, NaN,
            negative, 0 or ``inf`` where they mean nothing, or a value more than
            :data:`ABSURD_FACTOR` times outside the plausible range.
    """
    if name not in PROPERTIES:
        raise ValueError(f"{where}: unknown parameter {name!r}; known: {', '.join(PROPERTIES)}")
    p = PROPERTIES[name]
    unit = f" {p.unit}" if p.unit else ""
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise ValueError(f"{where} must be a number ({p.help},{unit or ' no unit'}), got {value!r}")
    value = float(value)
    allowed = "a positive number" + (" or 0" if p.zero else "") + (" or inf" if p.infinite else "")
    valid = value > 0 or (p.zero and value == 0)
    if math.isnan(value) or not valid or (math.isinf(value) and not p.infinite):
        raise ValueError(f"{where} ({p.help}) must be {allowed}{unit}, got {value:g}")
    if value == 0 or math.isinf(value):
        return None
    if (value < p.low / ABSURD_FACTOR and not p.may_vanish) or value > p.high * ABSURD_FACTOR:
        raise ValueError(
            f"{where} ({p.help}) is {value:g}{unit}, more than {ABSURD_FACTOR:g} times outside "
            f"the plausible {p.low:g} to {p.high:g}{unit}: check its unit"
        )
    if not p.low <= value <= p.high:
        return (
            f"{where} ({p.help}) is {value:g}{unit}, outside the plausible {p.low:g} to "
            f"{p.high:g}{unit}; the results rest on it."
        )
    return None
