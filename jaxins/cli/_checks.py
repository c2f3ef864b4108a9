"""The option of the consistency checks every command that estimates from a launch runs.

``add_consistency_option(parser)`` adds ``--accept-inconsistent``.  The checks themselves
(outliers excluded, gaps the filters cannot integrate refused, channels that contradict each
other refused) run in :func:`jaxins.reconstruct.prepare`, which ``reconstruct``, ``tune``
and ``report`` all build their launch problem with before any filter runs, so a bad record
stops in seconds.
"""

from __future__ import annotations

import argparse

__all__ = ["add_consistency_option"]


def add_consistency_option(parser: argparse.ArgumentParser) -> None:
    """Add ``--accept-inconsistent``."""
    parser.add_argument(
        "--accept-inconsistent",
        action="store_true",
        help="run a record whose gyro, accelerometer and depth contradict each other (a unit "
        "or sign mistake, refused by default); the result is marked not trustworthy",
    )
