"""Command-line options shared by every sub-command that reads an IMU record.

``add_record_options(parser)`` adds the record path and the options of
:func:`jaxins.records.read_record`; ``record_from_args(args)`` reads the record with them.
"""

from __future__ import annotations

import argparse

from jaxins._errors import RecordError
from jaxins.record import LONG_AXES, ImuRecord
from jaxins.records import (
    ACCEL_UNITS,
    CANONICAL_COLUMNS,
    GYRO_UNITS,
    MAG_UNITS,
    PRESSURE_UNITS,
    TIME_UNITS,
    read_record,
)
from jaxins.stamps import STAMP_MODES

__all__ = [
    "add_long_axis_option",
    "add_record_options",
    "parse_columns",
    "parse_interval",
    "record_from_args",
]


def add_record_options(parser: argparse.ArgumentParser, *, positional: bool = True) -> None:
    """Add ``RECORD`` (when ``positional``) and the reader's unit, column and calibration
    options to ``parser``."""
    if positional:
        parser.add_argument(
            "record",
            metavar="RECORD",
            help="IMU record: CSV with a header row (gzip-compressed if it ends in .gz), or .npz",
        )
    group = parser.add_argument_group("reading the record")
    group.add_argument(
        "--time-units",
        choices=tuple(TIME_UNITS),
        default="s",
        help="unit of the time column t (default s)",
    )
    group.add_argument(
        "--gyro-units", choices=tuple(GYRO_UNITS), default="rad/s", help="raw gyro unit"
    )
    group.add_argument(
        "--accel-units",
        choices=ACCEL_UNITS,
        default="m/s^2",
        help="raw accelerometer unit (g: standard gravity, 9.80665 m/s^2, whatever --g is)",
    )
    group.add_argument(
        "--pressure-units",
        choices=tuple(PRESSURE_UNITS),
        default="Pa",
        help="unit of an absolute 'pressure' column",
    )
    group.add_argument(
        "--mag-units",
        choices=tuple(MAG_UNITS),
        default="uT",
        help="unit of the magnetometer columns mx, my, mz",
    )
    group.add_argument(
        "--column",
        action="append",
        default=[],
        metavar="NAME=FILECOL",
        help=f"read canonical column NAME ({', '.join(CANONICAL_COLUMNS)}) from the file's "
        "column FILECOL; repeat for each column",
    )
    group.add_argument(
        "--calibration",
        metavar="FILE",
        help='JSON with per-axis "scale" and "offset" for "gyro" and "accel" '
        "(corrected = (raw - offset) / scale, offsets in rad/s and m/s^2)",
    )
    group.add_argument(
        "--rho", type=float, default=1025.0, help="water density for pressure to depth, kg/m^3"
    )
    group.add_argument(
        "--p-atm", type=float, default=101325.0, help="atmospheric pressure at the surface, Pa"
    )
    group.add_argument(
        "--g", type=float, default=9.80665, help="the site's gravity, m/s^2 (pressure to depth)"
    )
    group.add_argument(
        "--gap-factor",
        type=float,
        default=5.0,
        help="warn about steps longer than this many nominal steps",
    )
    group.add_argument(
        "--stamps",
        choices=STAMP_MODES,
        default="auto",
        help="time stamps that scatter about a regular clock (taken when each sample "
        "arrived, or rounded to a coarse tick) are read on that clock (auto, the default), "
        "as recorded, or every record on its regular clock (regular)",
    )
    group.add_argument(
        "--interval",
        metavar="T0:T1",
        help="use only the samples from T0 to T1 s after the record's first stamp (a launch "
        "inside a long log)",
    )


def add_long_axis_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--long-axis``: the body axis along the pile, pointing from tip to head."""
    parser.add_argument(
        "--long-axis",
        choices=LONG_AXES,
        default="z",
        help="body axis along the pile, pointing up from tip to head (default z)",
    )


def add_aid_options(group, *, only: str = "", stances: str | None = None) -> None:
    """``--zupt/--no-zupt``, ``--stances`` and ``--depth/--no-depth``: the aids of ``jaxins
    track``'s model (``jaxins track`` and ``jaxins tune --track``); ``only`` prefixes each
    help (``"with --track: "``), ``stances`` replaces the help of ``--stances``."""
    group.add_argument(
        "--zupt",
        action=argparse.BooleanOptionalAction,
        default=None,
        help=only + "zero-velocity updates at the rests (default: where the record has rests)",
    )
    group.add_argument(
        "--stances",
        action="store_true",
        help=stances
        or only
        + "also zero-velocity updates at a foot's stances (x-io's detector on the "
        "navigation-frame acceleration, after a first forward pass)",
    )
    group.add_argument(
        "--depth",
        action=argparse.BooleanOptionalAction,
        default=None,
        help=only + "depth updates from the depth channel (default: where it has samples)",
    )


def parse_columns(pairs: list[str]) -> dict[str, str]:
    """``["t=Time (s)", ...]`` -> ``{"t": "Time (s)", ...}`` (split at the first ``=``)."""
    mapping: dict[str, str] = {}
    for pair in pairs:
        name, sep, filecol = pair.partition("=")
        name, filecol = name.strip(), filecol.strip()
        if not sep or not name or not filecol:
            raise RecordError(f"--column needs NAME=FILECOL, got {pair!r}.")
        if name not in CANONICAL_COLUMNS:
            raise RecordError(
                f"--column {pair!r}: {name!r} is not a canonical column; use one of "
                f"{', '.join(CANONICAL_COLUMNS)}."
            )
        if name in mapping:
            raise RecordError(f"--column gives {name} twice.")
        mapping[name] = filecol
    return mapping


def parse_interval(text: str) -> tuple[float, float]:
    """``"T0:T1"`` (s) as ``(T0, T1)``; only the form is checked here."""
    start, sep, end = text.partition(":")
    try:
        if not sep:
            raise ValueError
        return float(start), float(end)
    except ValueError:
        raise RecordError(
            f"--interval needs T0:T1 in s from the record's first stamp, like 120:300, got "
            f"{text!r}."
        ) from None


def record_from_args(args: argparse.Namespace) -> ImuRecord:
    """Read ``args.record`` with the options added by :func:`add_record_options` (and cut it
    to ``--interval``)."""
    interval = parse_interval(args.interval) if args.interval else None
    record = read_record(
        args.record,
        time_units=args.time_units,
        gyro_units=args.gyro_units,
        accel_units=args.accel_units,
        pressure_units=args.pressure_units,
        mag_units=args.mag_units,
        columns=parse_columns(args.column),
        calibration=args.calibration,
        rho=args.rho,
        p_atm=args.p_atm,
        g=args.g,
        gap_factor=args.gap_factor,
        stamps=args.stamps,
    )
    if interval is None:
        return record
    try:
        return record.window(*interval)
    except ValueError as error:
        raise RecordError(f"--interval: {error}.") from None
