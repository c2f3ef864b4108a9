"""``jaxins track RECORD``: attitude (and position, where aided) of any IMU record.

Runs the cascade's attitude filter and RTS smoother on the record, and the translation block
where zero-velocity updates at the rests or depth samples make the position observable
(:mod:`jaxins.tracking`).  Writes ``track.csv`` (t, q0..q3, inclination, roll, pitch, yaw and,
where estimated, position and body velocity, each with its 1σ), ``result.json`` and
``track.png`` to ``--out``, and prints a summary (``--json``: the same as ``result.json``).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys

from jaxins._json import json_ready
from jaxins.cli._checks import add_consistency_option
from jaxins.cli._options import (
    add_aid_options,
    add_long_axis_option,
    add_record_options,
    record_from_args,
)

__all__ = ["register", "run"]

# (option, TrackSettings field, metavar, help); defaults from TrackSettings, shown by --help
_MOTION = (
    ("--accel-motion-sigma", "accel_motion_sigma", "M_S2",
     "added in quadrature to the accelerometer's noise at rest for the gravity update, m/s^2"),
    ("--gyro-motion-factor", "gyro_motion_factor", "K",
     "gyro white noise used, in multiples of its value at rest"),
    ("--gyro-scale-noise", "gyro_scale_noise", "SQRT_S",
     "gyro noise density per rad/s of rate (scale-factor and misalignment errors)"),
    ("--accel-scale-noise", "accel_scale_noise", "SQRT_S",
     "translation velocity noise density per m/s² of specific force (the attitude's tilt "
     "error, accelerometer scale errors)"),
    ("--gravity-gate", "gravity_gate", "M_S2", "read gravity only where | |f| - g | is below this"),
    ("--gravity-nis-gate", "gravity_nis_gate", "CHI2",
     "NIS gate of the gravity update (inf: none)"),
    ("--quasi-static-rate", "quasi_static_rate", "RAD_S",
     "outside the rests, read gravity only where |omega| stays below this"),
    ("--gravity-correlation", "gravity_correlation", "S",
     "the acceleration the gates let through is correlated over this time: each gravity "
     "reading's sigma is scaled by sqrt(time x rate)"),
    ("--sustained-gate", "sustained_gate", "M_S2",
     "no gravity where the navigation-frame acceleration averages more than this over the "
     "sustained window before or after (a vehicle's; inf: none)"),
    ("--sustained-window", "sustained_window", "S", "the window of --sustained-gate"),
    ("--sustained-rate", "sustained_rate", "RAD_S",
     "--sustained-gate only where |omega| averages at most this over the window"),
    ("--mag-motion-sigma", "mag_motion_sigma", "RAD",
     "with --mag: the heading error one reading may carry (disturbances, soft iron), rad"),
    ("--mag-correlation", "mag_correlation", "S",
     "with --mag: the field's disturbances are correlated over this time"),
    ("--mag-gate", "mag_gate", "FRACTION",
     "with --mag: skip readings whose |m| differs from the first rest's by this fraction"),
    ("--mag-dip-gate", "mag_dip_gate", "RAD",
     "with --mag: skip readings whose dip differs from the first rest's by this"),
    ("--heading-nis-gate", "heading_nis_gate", "CHI2", "with --mag: NIS gate of the heading"),
    ("--velocity-correlation", "velocity_correlation", "S",
     "with --velocity-bound: the body's velocity is correlated over this time"),
    ("--max-unaided", "max_unaided_s", "S",
     "report the horizontal position only where zero-velocity updates come this close"),
    ("--stance-threshold", "stance_threshold", "M_S2",
     "with --stances: moving where the navigation-frame |a_n| exceeds this"),
    ("--stance-padding", "stance_padding", "S", "with --stances: padding of each motion"),
)  # fmt: skip
_REST = (
    ("--rest-gyro", "gyro_threshold", "RAD_S", "largest |omega| at rest (default 0.02 + 6 sigma)"),
    ("--rest-accel", "accel_threshold", "M_S2",
     "largest | |f| - g | at rest (default 0.3 + 6 sigma)"),
    ("--rest-window", "window", "S", "the rest thresholds must hold over this window"),
    ("--rest-min-duration", "min_duration", "S", "shorter rests are ignored"),
)  # fmt: skip


def register(subparsers: argparse._SubParsersAction) -> None:
    from jaxins.rest import RestSettings  # numpy only: --help stays fast
    from jaxins.tracking import TrackSettings

    defaults = TrackSettings()
    parser = subparsers.add_parser(
        "track",
        help="attitude (and position, where aided) of any IMU record: filter and smoother",
        description=__doc__.splitlines()[0].split(": ", 1)[1]
        + " "
        + " ".join(__doc__.split("\n\n")[1].split()),
        epilog="example: jaxins track walk.csv --zupt --out walk-track",
    )
    add_record_options(parser)
    add_long_axis_option(parser)
    add_consistency_option(parser)
    aids = parser.add_argument_group("aids")
    add_aid_options(aids)
    aids.add_argument(
        "--mag",
        action="store_true",
        help="the magnetometer (columns mx, my, mz) as a heading aid that never moves the tilt",
    )
    aids.add_argument(
        "--velocity-bound",
        type=float,
        metavar="M_S",
        help="the body stays within reach (hand, head, motion-capture volume, ship's heave; "
        "not a walk, a vehicle or a fall): its velocity is zero within this sigma, m/s, and "
        "the attitude block integrates it, which holds the tilt through motion "
        "(default: no bound)",
    )
    model = parser.add_argument_group("model")
    model.add_argument("--no-smooth", action="store_true", help="the forward filters only")
    model.add_argument(
        "--params", metavar="FILE", help="noise levels from a jaxins-params file (jaxins tune)"
    )
    for option, name, metavar, text in _MOTION:
        model.add_argument(
            option,
            type=float,
            metavar=metavar,
            dest=name,
            default=getattr(defaults, name),
            help=text,
        )
    rest = parser.add_argument_group("rest detection")
    rests = RestSettings()
    for option, name, metavar, text in _REST:
        rest.add_argument(
            option,
            type=float,
            metavar=metavar,
            dest=f"rest_{name}",
            default=getattr(rests, name),
            help=text,
        )
    out = parser.add_argument_group("output")
    out.add_argument("--out", default="jaxins-track", metavar="DIR", help="output folder")
    out.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    out.add_argument("--no-figures", action="store_true", help="do not draw the figure")
    out.add_argument(
        "--figure-format", default="png", choices=("png", "pdf", "svg"), help="figure format"
    )
    parser.set_defaults(func=run)


def _settings(args: argparse.Namespace):
    from jaxins.params_file import read_params_file
    from jaxins.rest import RestSettings
    from jaxins.tracking import TrackSettings

    for option, name, _, _ in _MOTION:
        if math.isnan(getattr(args, name)):
            raise ValueError(f"{option} must be a number, got nan")
    if args.velocity_bound is not None and math.isnan(args.velocity_bound):
        raise ValueError("--velocity-bound must be a number, got nan")
    for option, name, _, _ in _REST:
        value = getattr(args, f"rest_{name}")
        if value is not None and math.isnan(value):
            raise ValueError(f"{option} must be a number, got nan")
    params = read_params_file(args.params) if args.params else None
    levels = params.levels if params is not None else {}
    rest = RestSettings(**{name: getattr(args, f"rest_{name}") for _, name, _, _ in _REST})
    settings = TrackSettings(
        long_axis=args.long_axis,
        g=args.g,
        smooth=not args.no_smooth,
        zupt=args.zupt,
        depth=args.depth,
        stances=args.stances,
        magnetometer=args.mag,
        velocity_bound=args.velocity_bound,
        accept_inconsistent=args.accept_inconsistent,
        rest=rest,
        attitude=levels.get("attitude", {}),
        translation=levels.get("translation", {}),
        **{name: getattr(args, name) for _, name, _, _ in _MOTION},
    )
    tuned = (params.meta.get("settings") or {}).get("track") if params is not None else None
    if tuned:
        differ = [k for k, v in tuned.items() if hasattr(settings, k) and getattr(settings, k) != v]
        if differ:
            print(
                f"jaxins track: note: {args.params} was tuned with other track settings "
                f"({', '.join(f'{k} {tuned[k]}' for k in differ)}): its levels belong to that "
                "model, so repeat the options of jaxins tune --track here.",
                file=sys.stderr,
            )
    return settings


def _text(result, summary: dict) -> str:
    from jaxins.launch_summary import format_value

    lines = [
        f"jaxins track: {summary['source'] or 'record'}: {summary['samples']} samples, "
        f"{summary['duration_s']:.1f} s at {summary['rate_hz']:.4g} Hz; "
        f"{summary['rest_intervals']} rests ({summary['rest_s']:.1f} s), "
        f"{summary['moving_periods']} moving periods; "
        f"aids: {', '.join(summary['aids'])}; "
        + ("smoothed" if summary["smoothed"] else "forward filter"),
    ]
    final, sd = summary["final"], summary["final_sigma"]
    lines.append(
        "final attitude: inclination "
        + format_value(final["inclination_deg"], sd["inclination_deg"], "°")
        + ", roll "
        + format_value(final["roll_deg"], sd["roll_deg"], "°")
        + ", pitch "
        + format_value(final["pitch_deg"], sd["pitch_deg"], "°")
        + ", yaw from the initial heading "
        + format_value(final["yaw_deg"], sd["yaw_deg"], "°")
    )
    if "final_position_m" in summary:
        xyz, s = summary["final_position_m"], summary["final_position_sigma_m"]
        parts = ", ".join(
            f"{a} {format_value(v, e, 'm')}" for a, v, e in zip("xyz", xyz, s, strict=True)
        )
        lines.append(f"end point from the start: {parts}; distance {summary['closure_m']:.3f} m")
    lines.append("NIS per aid (mean per degree of freedom, 99 % chi-square interval):")
    for name, n in result.nis.items():
        verdict = result.nis_consistent(name)
        flag = {True: "consistent", False: "NOT consistent"}.get(
            verdict, "not tested (readings counted as correlated)"
        )
        lines.append(
            f"  {name:<8} {n.mean:.3f} in [{n.lower:.3f}, {n.upper:.3f}] over {n.count} "
            f"updates: {flag}"
        )
    return "\n".join(lines) + "\n"


def run(args: argparse.Namespace) -> int:
    from jaxins.reconstruct import write_columns
    from jaxins.tracking import track

    def say(message: str) -> None:
        print(f"jaxins track: {message}", file=sys.stderr, flush=True)

    settings = _settings(args)
    say(f"reading {args.record}")
    record = record_from_args(args)
    say(f"filtering and smoothing {record.n} samples")
    result = track(record, settings)
    summary = result.summary()
    os.makedirs(args.out, exist_ok=True)
    say(f"writing track.csv, result.json and the figure to {args.out}")
    write_columns(os.path.join(args.out, "track.csv"), result.trajectory)
    doc = json_ready(summary)
    with open(os.path.join(args.out, "result.json"), "w", encoding="utf-8") as handle:
        json.dump(doc, handle, indent=2, allow_nan=False)
        handle.write("\n")
    if not args.no_figures:
        from jaxins.tracking_plots import save_figures

        save_figures(result, args.out, fmt=args.figure_format)
    for note in result.notes:
        say(f"note: {note}")
    for name, n in result.nis.items():
        if result.nis_consistent(name) is False:
            say(
                f"note: the {name} updates' NIS ({n.mean:.3g} per degree of freedom) is outside "
                f"its 99 % interval [{n.lower:.3g}, {n.upper:.3g}]: the σ of what they aid is "
                + ("conservative" if n.mean < n.lower else "too small")
                + "."
            )
    if args.json:
        print(json.dumps(doc, allow_nan=False))
    else:
        print(_text(result, summary), end="")
    return 0
