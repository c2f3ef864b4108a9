"""The IMU's datasheet options of every command that estimates a launch.

``add_sensor_options(parser)`` adds ``--accel-range``, ``--gyro-range``, ``--imu-sampling``,
``--imu-lowpass`` and ``--imu-lowpass-order``; ``sensor_settings(args)`` turns them into the
keywords of :class:`jaxins.reconstruct.ReconstructSettings`, so that ``reconstruct``,
``tune`` and ``report`` build the same launch problem from the same record.
"""

from __future__ import annotations

import argparse
import math
from typing import Any

from jaxins.sampling import SAMPLINGS, SampleResponse

__all__ = ["add_response_options", "add_sensor_options", "response_from_args", "sensor_settings"]


def add_sensor_options(parser: argparse.ArgumentParser) -> None:
    """Add the ``sensor`` option group."""
    group = parser.add_argument_group("sensor (from the IMU's datasheet)")
    group.add_argument(
        "--accel-range", type=float, metavar="G", help="accelerometer range in g (saturation)"
    )
    group.add_argument(
        "--gyro-range",
        type=float,
        metavar="DEG_S",
        help="gyro range in °/s (saturation; default: found from the data)",
    )
    add_response_options(group)


def add_response_options(group) -> None:
    """Add ``--imu-sampling``, ``--imu-lowpass`` and ``--imu-lowpass-order`` to ``group``
    (:func:`response_from_args` reads them)."""
    group.add_argument(
        "--imu-sampling",
        choices=SAMPLINGS,
        default="mean",
        help="what each IMU sample is: the mean over the interval ending at its stamp "
        "(default: an integrating or averaging unit) or the value at its stamp (point)",
    )
    group.add_argument(
        "--imu-lowpass",
        type=float,
        metavar="HZ",
        help="the IMU's digital low-pass (DLPF) bandwidth, Hz: the impact onset is fitted "
        "through a Butterworth of that cutoff (default: none)",
    )
    group.add_argument(
        "--imu-lowpass-order",
        type=int,
        default=2,
        metavar="N",
        help="that low-pass's order, 1 to 4 (default 2)",
    )


def sensor_settings(args: argparse.Namespace) -> dict[str, Any]:
    """``accel_range`` (m/s²), ``gyro_range`` (rad/s) and ``imu_response`` from the options,
    or ValueError with one sentence naming the option that cannot be right."""
    for option, value in (("--accel-range", args.accel_range), ("--gyro-range", args.gyro_range)):
        if value is not None and not (math.isfinite(value) and value > 0):
            raise ValueError(f"{option} must be a positive number, got {value}")
    return {
        "accel_range": None if args.accel_range is None else args.accel_range * args.g,
        "gyro_range": None if args.gyro_range is None else math.radians(args.gyro_range),
        "imu_response": response_from_args(args),
    }


def response_from_args(args: argparse.Namespace) -> SampleResponse:
    """The :class:`jaxins.sampling.SampleResponse` of the options of
    :func:`add_response_options`, or ValueError with one sentence."""
    cutoff = args.imu_lowpass
    if cutoff is not None and not (math.isfinite(cutoff) and cutoff > 0):
        raise ValueError(f"--imu-lowpass must be a positive frequency in Hz, got {cutoff}")
    if not 1 <= args.imu_lowpass_order <= 4:
        raise ValueError(f"--imu-lowpass-order must be 1, 2, 3 or 4, got {args.imu_lowpass_order}")
    return SampleResponse(
        args.imu_sampling, math.inf if cutoff is None else cutoff, args.imu_lowpass_order
    )
