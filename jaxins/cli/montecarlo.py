"""``jaxins montecarlo N``: accuracy of ``jaxins reconstruct`` over N simulated launches.

Simulates N randomised launches (:func:`jaxins.montecarlo.run_montecarlo`), reconstructs them
batched with ``jax.vmap`` (sharded over all JAX devices when there are several), and prints
the error statistics: median and 95th percentile of ``|error|`` of the final inclination,
final depth and penetration (and more), and the fraction of launches within the reported 1σ
and 2σ.  Writes ``montecarlo.json``, ``launches.csv`` and ``errors.png`` to ``--out``.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from jaxins._json import json_ready
from jaxins.cli._sensor import add_response_options, response_from_args
from jaxins.sampling import SampleResponse

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "montecarlo",
        help="accuracy of the reconstruction over N simulated launches",
        description="Simulate N randomised launches (a lab-calibrated unit: accelerometer bias "
        "up to 5 mg, gyro bias up to 0.5 °/s, scale factors within ±0.3 %, per axis), "
        "reconstruct them batched, and report the error statistics and the calibration of the "
        "reported 1σ.",
    )
    parser.add_argument("n", type=int, metavar="N", help="number of launches")
    parser.add_argument("--seed", type=int, default=0, help="seed of the draws")
    parser.add_argument(
        "--out", default=os.path.join("jaxins-out", "montecarlo"), metavar="DIR", help="folder"
    )
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--batch-size", type=int, default=8, help="launches per vmapped batch")
    parser.add_argument("--no-figures", action="store_true", help="do not draw errors.png")
    model = parser.add_argument_group("reconstruction")
    model.add_argument(
        "--seven-state", action="store_true", help="the paper's 7-state attitude block"
    )
    model.add_argument("--filtered", action="store_true", help="forward filter, not smoother")
    model.add_argument(
        "--assume-interval-means",
        action="store_true",
        help="reconstruct as if each sample were the mean over its interval, whatever the "
        "simulated IMU's response (how a reconstruction not told it fares)",
    )
    draws = parser.add_argument_group("draws")
    draws.add_argument("--duration", type=float, default=60.0, help="record length, s")
    draws.add_argument("--release", type=float, default=20.0, help="release time, s")
    draws.add_argument(
        "--accel-bias-max", type=float, default=5.0, metavar="MG", help="per axis, mg"
    )
    draws.add_argument(
        "--gyro-bias-max", type=float, default=0.5, metavar="DEG_S", help="per axis, °/s"
    )
    draws.add_argument(
        "--scale-error-max",
        type=float,
        default=0.003,
        metavar="FRACTION",
        help="gyro and accelerometer scale-factor errors uniform in ±this per axis (default "
        "0.003, what a lab calibration leaves and the reconstruction allows for; 0: exact)",
    )
    draws.add_argument(
        "--misalignment-max",
        type=float,
        default=0.0,
        metavar="MRAD",
        help="axis misalignments of both triads uniform in ±this, mrad (default 0)",
    )
    draws.add_argument(
        "--accel-walk-max",
        type=float,
        default=0.0,
        metavar="MG_SQRT_S",
        help="accelerometer-bias random walk uniform in 0 to this, mg/√s, e.g. 0.5 (default "
        "0: constant biases)",
    )
    draws.add_argument(
        "--gyro-walk-max",
        type=float,
        default=0.0,
        metavar="DEG_S_SQRT_S",
        help="gyro-bias random walk uniform in 0 to this, °/s/√s, e.g. 0.005 (default 0)",
    )
    draws.add_argument(
        "--clock-error-max",
        type=float,
        default=0.0,
        metavar="FRACTION",
        help="the IMU clock's rate error uniform in ±this, its stamps written from the "
        "nominal rate, e.g. 0.01 (default 0: an exact clock)",
    )
    draws.add_argument(
        "--gauge-scale-max",
        type=float,
        default=0.0,
        metavar="FRACTION",
        help="the depth gauge's scale error (its conversion's water density or gravity) "
        "uniform in ±this, e.g. 0.02 (default 0: exact)",
    )
    draws.add_argument(
        "--max-final-tilt", type=float, default=4.0, metavar="DEG", help="final tilt range"
    )
    draws.add_argument(
        "--onsets",
        default=",".join(("step", "ramp", "step_ramp", "cone")),
        metavar="LIST",
        help="soil-force onsets to draw from, comma-separated, of step, ramp, step_ramp, cone "
        "(default: all four)",
    )
    draws.add_argument(
        "--rates",
        default="100",
        metavar="HZ[,HZ...]",
        help="IMU rates to draw from, Hz, comma-separated (default 100)",
    )
    draws.add_argument(
        "--long-axes",
        default="z",
        metavar="LIST",
        help="IMU mountings to draw from, comma-separated body axes along the pile, tip to "
        "head, of x, y, z, -x, -y, -z (default z)",
    )
    draws.add_argument(
        "--heave-max",
        type=float,
        default=0.0,
        metavar="M",
        help="the pile heaves while it hangs, amplitude uniform in 0 to this, m, period 5 to "
        "15 s, released at any phase (default 0: hanging still)",
    )
    draws.add_argument(
        "--spin-max",
        type=float,
        default=90.0,
        metavar="DEG_S",
        help="spin about the long axis at terminal speed uniform in ±this, °/s (default 90; "
        "the gyro's range is 250 °/s, beyond which it clips)",
    )
    add_response_options(draws)
    parser.set_defaults(func=run)


def _onsets_and_rates(args: argparse.Namespace) -> tuple[tuple[str, ...], tuple[float, ...]]:
    from jaxins.simulate import SOIL_ONSETS

    onsets = tuple(name.strip() for name in args.onsets.split(",") if name.strip())
    unknown = [name for name in onsets if name not in SOIL_ONSETS]
    if not onsets or unknown:
        raise ValueError(
            f"--onsets must name some of {', '.join(SOIL_ONSETS)}, got {args.onsets!r}"
        )
    try:
        rates = tuple(float(r) for r in args.rates.split(","))
    except ValueError:
        raise ValueError(f"--rates must be rates in Hz, like 50,100, got {args.rates!r}") from None
    if not all(math.isfinite(r) and 10 <= r <= 10_000 for r in rates):
        raise ValueError(f"--rates must be rates from 10 to 10000 Hz, got {args.rates!r}")
    return onsets, rates


def _long_axes(text: str) -> tuple[str, ...]:
    from jaxins.record import LONG_AXES

    axes = tuple(name.strip() for name in text.split(",") if name.strip())
    if not axes or any(axis not in LONG_AXES for axis in axes):
        raise ValueError(f"--long-axes must name some of {', '.join(LONG_AXES)}, got {text!r}")
    return axes


def run(args: argparse.Namespace) -> int:
    from jaxins import montecarlo as mc
    from jaxins import reconstruct as rc
    from jaxins import simulate as sim

    if args.n < 1:
        raise ValueError(f"N must be at least 1, got {args.n}")
    if args.batch_size < 1:
        raise ValueError(f"--batch-size must be at least 1, got {args.batch_size}")
    for name in (
        "accel_bias_max", "gyro_bias_max", "max_final_tilt", "scale_error_max",
        "misalignment_max", "heave_max", "spin_max", "accel_walk_max", "gyro_walk_max",
        "clock_error_max", "gauge_scale_max",
    ):  # fmt: skip
        value = getattr(args, name)
        if not (math.isfinite(value) and value >= 0):
            raise ValueError(f"--{name.replace('_', '-')} must be >= 0, got {value}")
    for name in ("scale_error_max", "clock_error_max", "gauge_scale_max"):
        value = getattr(args, name)
        if value >= 0.1:
            flag = f"--{name.replace('_', '-')}"
            raise ValueError(f"{flag} is a fraction (0.003 is 0.3 %), got {value}")

    onsets, rates = _onsets_and_rates(args)
    long_axes = _long_axes(args.long_axes)

    def say(message: str) -> None:
        print(f"jaxins montecarlo: {message}", file=sys.stderr, flush=True)

    base = sim.LaunchConfig(duration_s=args.duration, release_time_s=args.release)
    response = response_from_args(args)
    settings = rc.ReconstructSettings(
        smoothed=not args.filtered,
        accel_bias_states=not args.seven_state,
        subtract_accel_bias=not args.seven_state,
        imu_response=SampleResponse() if args.assume_interval_means else response,
    )
    result = mc.run_montecarlo(
        args.n,
        seed=args.seed,
        settings=settings,
        batch_size=args.batch_size,
        launch_options={
            "base": base,
            "max_final_tilt_deg": args.max_final_tilt,
            "soil_onsets": onsets,
            "long_axes": long_axes,
            "heave_max_m": args.heave_max,
            "spin_max_deg_s": args.spin_max,
        },
        sensor_options={
            "accel_bias_max_mg": args.accel_bias_max,
            "gyro_bias_max_deg_s": args.gyro_bias_max,
            "scale_error_max": args.scale_error_max,
            "misalignment_max_rad": args.misalignment_max * 1e-3,
            "accel_bias_walk_max_mg_sqrt_s": args.accel_walk_max,
            "gyro_bias_walk_max_deg_s_sqrt_s": args.gyro_walk_max,
            "clock_error_max": args.clock_error_max,
            "gauge_scale_max": args.gauge_scale_max,
            "imu_rates_hz": rates,
            "imu_response": response,
        },
        progress=say,
    )
    os.makedirs(args.out, exist_ok=True)
    report = mc.report(result)
    with open(os.path.join(args.out, "montecarlo.json"), "w", encoding="utf-8") as handle:
        json.dump(json_ready(report), handle, indent=2, allow_nan=False)
        handle.write("\n")
    mc.write_launches(os.path.join(args.out, "launches.csv"), result)
    if not args.no_figures:
        mc.save_error_figure(result, os.path.join(args.out, "errors.png"))
    say(f"wrote montecarlo.json, launches.csv to {args.out}")
    if args.json:
        print(json.dumps(json_ready(report), allow_nan=False))
    else:
        print(mc.format_table(result), end="")
    return 0
