"""The checks every command that estimates from a launch record runs before its work.

``add_consistency_option(parser)`` adds ``--accept-inconsistent``; ``screened_record(record,
args, say)`` excludes the record's isolated outliers (:mod:`jaxins.outliers`, reported with
``say``), refuses gaps the filters cannot integrate (:func:`jaxins.reconstruct.check_gaps`)
and a record whose channels contradict each other
(:func:`jaxins.consistency.require_consistent`) unless ``--accept-inconsistent`` was given,
so that ``tune`` and ``report`` stop in seconds, not after minutes of tuning.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable

from jaxins.record import ImuRecord

__all__ = ["add_consistency_option", "screened_record"]


def add_consistency_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--accept-inconsistent``."""
    parser.add_argument(
        "--accept-inconsistent",
        action="store_true",
        help="run a record whose gyro, accelerometer and depth contradict each other (a unit "
        "or sign mistake, refused by default); the result is marked not trustworthy",
    )


def screened_record(
    record: ImuRecord, args: argparse.Namespace, say: Callable[[str], None]
) -> ImuRecord:
    """``record`` without its isolated outliers, after the consistency checks of a launch."""
    from jaxins import consistency, outliers
    from jaxins.events import detect_events
    from jaxins.reconstruct import check_gaps

    found = outliers.screen(record)
    if found.note:
        say(f"note: {found.note}")
    record = outliers.exclude(record, found)
    long_axis = getattr(args, "long_axis", "z")
    events = detect_events(record.t, record.gyro, record.accel, long_axis=long_axis, g=args.g)
    check_gaps(record.t, events)
    for finding in consistency.require_consistent(
        record, events, g=args.g, accept=args.accept_inconsistent
    ):
        if not finding.passed:
            say(f"note: NOT TRUSTWORTHY: {finding.message}")
    return record
