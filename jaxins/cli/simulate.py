"""``jaxins simulate {launch,bench} --out PREFIX``: a synthetic record with its ground truth.

Writes ``PREFIX.csv`` (the canonical record), ``PREFIX.truth.json`` and ``PREFIX.truth.npz``
(:func:`jaxins.simulate.write_truth`).
"""

from __future__ import annotations

import argparse
import dataclasses
import os

from jaxins.record import LONG_AXES

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "simulate",
        help="write a synthetic launch or bench record with its ground truth",
        description=(
            "Simulate a torpedo-pile launch or a static bench record and write PREFIX.csv, "
            "PREFIX.truth.json and PREFIX.truth.npz."
        ),
    )
    parser.add_argument("kind", choices=("launch", "bench"), help="what to simulate")
    parser.add_argument("--out", required=True, metavar="PREFIX", help="output path prefix")
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
    parser.add_argument("--duration", type=float, help="record length, s (60 / 600)")
    parser.add_argument("--rate", type=float, help="IMU rate, Hz (launch 100, bench 50)")
    parser.add_argument("--long-axis", choices=LONG_AXES, help="body axis along the pile / up")
    parser.add_argument("--tilt", type=float, help="final (launch) or bench tilt, degrees")
    parser.add_argument("--azimuth", type=float, help="azimuth of that tilt, degrees")
    parser.add_argument("--release", type=float, help="launch: hanging time before release, s")
    parser.add_argument("--drop-height", type=float, help="launch: tip above the seabed, m")
    parser.add_argument("--water-depth", type=float, help="launch: seabed depth, m")
    parser.add_argument(
        "--mass", type=float, help="launch: pile mass, t (displaced volume scaled with it)"
    )
    parser.add_argument("--spin", type=float, help="launch: spin at terminal velocity, deg/s")
    parser.add_argument(
        "--heave", type=float, metavar="M", help="launch: heave amplitude while hanging, m"
    )
    parser.add_argument(
        "--heave-period", type=float, metavar="S", help="launch: its period, s (default 8)"
    )
    parser.add_argument("--noiseless", action="store_true", help="ideal sensors (no errors)")
    parser.add_argument("--digits", type=int, default=9, help="significant digits in the CSV")
    parser.set_defaults(func=run)


def _set(values: dict, name: str, value) -> None:
    if value is not None:
        values[name] = value


def run(args: argparse.Namespace) -> int:
    from jaxins import simulate as sim
    from jaxins.records import write_record

    if args.digits < 3 or args.digits > 17:
        raise ValueError("--digits must be between 3 and 17")
    rate = args.rate if args.rate is not None else (100.0 if args.kind == "launch" else 50.0)
    sensor = (
        sim.SensorConfig.ideal(imu_rate_hz=rate)
        if args.noiseless
        else sim.SensorConfig(imu_rate_hz=rate)
    )
    values: dict = {}
    _set(values, "duration_s", args.duration)
    _set(values, "long_axis", args.long_axis)
    if args.kind == "launch":
        _set(values, "final_tilt_deg", args.tilt)
        _set(values, "final_azimuth_deg", args.azimuth)
        _set(values, "release_time_s", args.release)
        _set(values, "drop_height_m", args.drop_height)
        _set(values, "water_depth_m", args.water_depth)
        _set(values, "spin_rate_deg_s", args.spin)
        _set(values, "hang_heave_m", args.heave)
        _set(values, "hang_heave_period_s", args.heave_period)
        base = sim.LaunchConfig()
        if args.mass is not None:
            values["mass_kg"] = args.mass * 1e3
            values["volume_m3"] = base.volume_m3 * values["mass_kg"] / base.mass_kg
            values["added_mass_kg"] = base.added_mass_kg * values["mass_kg"] / base.mass_kg
        record, truth = sim.simulate_launch(args.seed, dataclasses.replace(base, **values), sensor)
    else:
        for name in (
            "release",
            "drop_height",
            "water_depth",
            "mass",
            "spin",
            "heave",
            "heave_period",
        ):
            if getattr(args, name) is not None:
                raise ValueError(f"--{name.replace('_', '-')} applies to launches, not benches")
        _set(values, "tilt_deg", args.tilt)
        _set(values, "tilt_azimuth_deg", args.azimuth)
        record, truth = sim.simulate_bench(
            args.seed, dataclasses.replace(sim.BenchConfig(), **values), sensor
        )
    prefix = os.fspath(args.out)
    parent = os.path.dirname(prefix)
    if parent and not os.path.isdir(parent):
        raise ValueError(f"the output folder {parent} does not exist")
    write_record(prefix + ".csv", record, significant_digits=args.digits)
    sim.write_truth(prefix, truth)
    print(f"wrote {prefix}.csv ({record.n} samples, {record.duration:.2f} s at {rate:g} Hz)")
    print(f"wrote {prefix}.truth.json and {prefix}.truth.npz")
    if args.kind == "launch":
        print(
            f"release {truth.release_time:.2f} s, impact {truth.impact_time:.3f} s at "
            f"{truth.impact_speed_m_s:.2f} m/s, stop {truth.stop_time:.3f} s"
        )
        print(
            f"penetration {truth.penetration_m:.2f} m (tip {truth.tip_penetration_m:.2f} m), "
            f"final depth {truth.final_depth_m:.2f} m, peak deceleration "
            f"{truth.peak_deceleration_g:.2f} g"
        )
    print(
        f"final inclination {truth.final_inclination_deg:.3f} deg towards "
        f"{truth.tilt_azimuth_deg:.1f} deg (long axis {truth.long_axis})"
    )
    return 0
