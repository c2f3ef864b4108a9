"""``jaxins reconstruct RECORD``: final tilt, penetration and trajectory of a launch.

Finds the launch's events in the record, runs the attitude and translation filters with
their RTS smoothers (:mod:`jaxins.reconstruct`), prints a summary (``--json``: one JSON
object with the keys of :data:`jaxins.reconstruct.RESULT_KEYS` and their ``sigma``), and
writes ``trajectory.csv``, ``summary.md``, ``result.json`` and the figures to ``--out``.
Progress goes to stderr.  What cannot be estimated is null in the JSON, with a sentence on
stderr (and in the summary) saying why; the exit status is still 0.
"""

from __future__ import annotations

import argparse
import json
import os
import sys

from jaxins._json import json_ready
from jaxins.cli._checks import add_consistency_option
from jaxins.cli._options import add_long_axis_option, add_record_options, record_from_args
from jaxins.cli._sensor import add_sensor_options, sensor_settings

__all__ = ["parse_seabed_depth", "register", "run", "settings_from_args"]

# the model options that are not noise levels: (option, blocks, parameter name, help)
_MODEL_OPTIONS = (
    (
        "--gravity-gate",
        ("attitude",),
        "gravity_gate",
        "use gravity only where | |f| - g | is below this, m/s² (default: 0.3 or 5 times "
        "the accelerometer's noise at rest, whichever is larger)",
    ),
    (
        "--nis-gate",
        ("attitude", "translation"),
        "nis_gate",
        "innovation (NIS) gate on every update (both blocks)",
    ),
    (
        "--depth-gate",
        ("translation",),
        "depth_gate",
        "innovation (NIS) gate on the depth updates (default 25, 5σ; inf: none)",
    ),
    (
        "--accel-scale-sigma",
        ("translation",),
        "accel_scale_sigma",
        "1σ of the accelerometer's scale factor along the pile that the σ of depths, "
        "penetration, speed and deceleration allow for, a fraction (default 0.0017: within "
        "±0.3 %%, as a lab calibration leaves; 0: none)",
    ),
    (
        "--gauge-scale-sigma",
        ("translation",),
        "gauge_scale_sigma",
        "1σ of the depth gauge's scale (the water density and gravity its pressure was "
        "converted with, its calibration) that the σ of the depths allow for, a fraction, "
        "e.g. 0.003 (default 0: the depths on the gauge's scale)",
    ),
)


def _level_options() -> tuple[tuple[str, tuple[str, ...], str, str], ...]:
    """The noise-level options, generated from the declaration
    (:func:`jaxins.noise_levels.noise_options`), then the model options."""
    from jaxins.noise_levels import noise_options

    levels = tuple((o.flag, o.blocks, o.name, o.help) for o in noise_options())
    return levels + _MODEL_OPTIONS


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "reconstruct",
        help="reconstruct a launch: final tilt, penetration, trajectory (smoothed)",
        description="Find the launch events in an IMU record, run the two filters with their "
        "RTS smoothers, report final inclination, depths, penetration and impact speed with 1σ, "
        "and write trajectory.csv, figures and a summary to --out.",
    )
    add_record_options(parser)
    add_consistency_option(parser)
    add_long_axis_option(parser)
    add_sensor_options(parser)
    out = parser.add_argument_group("output")
    out.add_argument("--out", default="jaxins-out", metavar="DIR", help="output folder")
    out.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    out.add_argument(
        "--figure-format", default="png", choices=("png", "pdf", "svg"), help="figure format"
    )
    out.add_argument("--no-figures", action="store_true", help="do not draw the figures")
    model = parser.add_argument_group("model")
    model.add_argument(
        "--params",
        metavar="FILE",
        help="tuned noise levels (a jaxins-params file, from jaxins tune)",
    )
    model.add_argument(
        "--filtered", action="store_true", help="report the forward filter, not the smoother"
    )
    model.add_argument(
        "--tolerance", type=float, default=3.0, metavar="DEG", help="verticality tolerance, deg"
    )
    model.add_argument(
        "--seven-state",
        action="store_true",
        help="the paper's 7-state attitude block (no accelerometer-bias states)",
    )
    model.add_argument(
        "--gravity-in-motion",
        action="store_true",
        help="also read gravity during the launch where the gravity gate allows",
    )
    for option, _blocks, name, text in _level_options():
        model.add_argument(option, type=float, dest=name, default=None, help=text)
    site = parser.add_argument_group("site and pile")
    site.add_argument(
        "--tip-offset",
        type=float,
        metavar="M",
        help="distance from the IMU to the pile's tip along the long axis, m: the tip's "
        "penetration is then reported too",
    )
    site.add_argument(
        "--seabed-depth",
        metavar="D[±S]",
        help="water depth at the site (survey, ROV), m, with an optional 1σ (1500±2 or "
        "1500+-2): the tip's penetration is then also the final tip depth minus D, "
        "independent of the impact detection (needs --tip-offset)",
    )
    parser.set_defaults(func=run)


def parse_seabed_depth(text: str) -> tuple[float, float]:
    """``"D"``, ``"D±S"`` or ``"D+-S"`` (m) as ``(D, S)``; ``S`` is 0 when not given.  Only
    the form is checked here; :class:`jaxins.reconstruct.ReconstructSettings` checks the
    values."""
    parts = text.replace("+-", "±").split("±")
    try:
        if len(parts) > 2:
            raise ValueError
        return float(parts[0]), float(parts[1]) if len(parts) == 2 else 0.0
    except ValueError:
        raise ValueError(
            f"--seabed-depth must be a depth in m with an optional 1σ, like 1500 or 1500±2, "
            f"got {text!r}"
        ) from None


def settings_from_args(args: argparse.Namespace):
    """:class:`jaxins.reconstruct.ReconstructSettings` from the parsed options (the tuned
    file first, then the options given on the command line)."""
    from jaxins.parameter_properties import check_parameter
    from jaxins.params_file import read_params_file
    from jaxins.reconstruct import ReconstructSettings

    given: dict[str, dict] = {"attitude": {}, "translation": {}}
    if args.params:
        params = read_params_file(args.params)
        params.require_launch(args.params)
        given = params.levels
    for option, blocks, name, _text in _level_options():
        value = getattr(args, name)
        if value is None:
            continue
        check_parameter(name, value, where=option)
        for block in blocks:
            given[block][name] = value
    attitude, translation = given["attitude"], given["translation"]
    seabed, seabed_sd = None, 0.0
    if args.seabed_depth is not None:
        seabed, seabed_sd = parse_seabed_depth(args.seabed_depth)
    return ReconstructSettings(
        accept_inconsistent=args.accept_inconsistent,
        tip_offset_m=args.tip_offset,
        seabed_depth_m=seabed,
        seabed_depth_sigma_m=seabed_sd,
        long_axis=args.long_axis,
        g=args.g,
        smoothed=not args.filtered,
        accel_bias_states=not args.seven_state,
        subtract_accel_bias=not args.seven_state,
        gravity_in_motion=args.gravity_in_motion,
        tolerance_deg=args.tolerance,
        **sensor_settings(args),
        attitude=attitude,
        translation=translation,
    )


def run(args: argparse.Namespace) -> int:
    from jaxins import launch_summary
    from jaxins import reconstruct as rc

    def say(message: str) -> None:
        print(f"jaxins reconstruct: {message}", file=sys.stderr, flush=True)

    settings = settings_from_args(args)
    say(f"reading {args.record}")
    record = record_from_args(args)
    recon = rc.reconstruct(record, settings, progress=say)
    tm = recon.timing
    say(
        f"filters done: events {tm['events']:.2f} s, compilation {tm['compile']:.2f} s, "
        f"run {tm['run']:.2f} s"
    )
    os.makedirs(args.out, exist_ok=True)
    say(f"writing the trajectory, summary and figures to {args.out}")
    rc.write_trajectory(os.path.join(args.out, "trajectory.csv"), recon)
    text = launch_summary.summary_markdown(recon)
    with open(os.path.join(args.out, "summary.md"), "w", encoding="utf-8") as handle:
        handle.write(text)
    with open(os.path.join(args.out, "result.json"), "w", encoding="utf-8") as handle:
        json.dump(json_ready(recon.details()), handle, indent=2, allow_nan=False)
        handle.write("\n")
    if not args.no_figures:
        from jaxins.reconstruct_plots import save_figures

        save_figures(recon, args.out, fmt=args.figure_format)
    for note in recon.notes:
        say(f"note: {note}")
    if args.json:
        print(json.dumps(json_ready(recon.to_json()), allow_nan=False))
    else:
        print(text, end="")
    return 0
