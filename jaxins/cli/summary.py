"""``jaxins summary RECORD``: read and validate a record, print what it holds.

Prints the samples read, the duration, the nominal rate and step statistics, the depth
coverage, the reader's warnings and the tilt at rest from gravity; ``--json`` prints
:func:`jaxins.records.describe` as one JSON object instead.
"""

from __future__ import annotations

import argparse
import json
import math
from typing import Any

from jaxins._json import json_ready
from jaxins.cli._options import add_long_axis_option, add_record_options, record_from_args
from jaxins.records import describe

__all__ = ["format_summary", "register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "summary",
        help="read, validate and summarise an IMU record",
        description="Read and validate an IMU record and print what it holds (--json: one JSON "
        "object).",
    )
    add_record_options(parser)
    add_long_axis_option(parser)
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


def _num(x: float | None, fmt: str = ".4g") -> str:
    return "n/a" if x is None else format(x, fmt)


def format_summary(info: dict[str, Any]) -> str:
    """The human-readable summary of a :func:`jaxins.records.describe` dict."""
    dt, depth, rest = info["dt_s"], info["depth"], info["rest"]
    lines = [
        f"record: {info['source']}",
        f"samples: {info['samples']} over {info['duration_s']:.6g} s "
        f"(t = {info['t_start_s']:.6g} to {info['t_end_s']:.6g} s), "
        f"nominal rate {_num(info['sample_rate_hz'])} Hz",
        f"steps: median {_num(dt['median'] * 1e3 if dt['median'] else None)} ms, "
        f"min {dt['min'] * 1e3:.4g} ms, max {dt['max'] * 1e3:.4g} ms; "
        f"{info['repeated_stamps']} repeated stamps (dt = 0), {info['gaps']} gaps",
    ]
    if not depth["present"]:
        lines.append("depth: no depth or pressure column")
    elif depth["samples"] == 0:
        lines.append(f"depth: column present but empty ({depth['missing']} rows without a value)")
    else:
        lines.append(
            f"depth: {depth['samples']} measurements, {depth['missing']} rows without one "
            f"(about {_num(depth['rate_hz'], '.3g')} Hz); {depth['min_m']:.4g} to "
            f"{depth['max_m']:.4g} m, first {depth['first_m']:.4g} m, last {depth['last_m']:.4g} m"
        )
    temp = info["temp"]
    if temp["present"] and temp["mean_c"] is not None:
        lines.append(
            f"temperature: {temp['mean_c']:.3g} °C mean ({temp['min_c']:.3g} to "
            f"{temp['max_c']:.3g} °C)"
        )
    spin = "undefined (vertical)" if rest["spin_deg"] is None else f"{rest['spin_deg']:.3f}°"
    gyro = ", ".join(f"{v:+.3g}" for v in rest["gyro_mean_deg_s"])
    lines += [
        f"start (first {rest['window_s']:.3g} s, {rest['samples']} samples): "
        f"|f| = {rest['accel_norm_g']:.4f} g (std {rest['accel_norm_std_g']:.2g} g), "
        f"mean gyro [{gyro}] deg/s, {'looks static' if rest['looks_static'] else 'MOVING'}",
        f"tilt from gravity at the start (long axis {rest['long_axis']}): inclination "
        f"{rest['inclination_deg']:.3f}°, spin {spin} (the accelerometer's bias is not "
        "removed: about 0.06° per mg; jaxins reconstruct separates it)",
        "channels (mean ± std):",
    ]
    for name, ch in info["channels"].items():
        lines.append(f"  {name}: {ch['mean']:+.5g} ± {ch['std']:.4g} {ch['unit']}")
    for name, clip in info["clipped"].items():
        unit = info["channels"][name]["unit"]
        scale, shown = (180.0 / math.pi, "deg/s") if unit == "rad/s" else (1.0, unit)
        levels = " and ".join(f"{v * scale:+.5g}" for v in clip["levels"])
        lines.append(
            f"  {name} CLIPPED: {clip['samples']} samples at {levels} {shown}, the sensor's "
            "range (jaxins reconstruct allows for it)"
        )
    if info["warnings"]:
        lines.append("warnings:")
        lines += [f"  - {w}" for w in info["warnings"]]
    else:
        lines.append("warnings: none")
    return "\n".join(lines)


def run(args: argparse.Namespace) -> int:
    record = record_from_args(args)
    info = describe(record, long_axis=args.long_axis, g=args.g, gap_factor=args.gap_factor)
    if args.json:
        print(json.dumps(json_ready(info), allow_nan=False))
    else:
        print(format_summary(info))
    return 0
