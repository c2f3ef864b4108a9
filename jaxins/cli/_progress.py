"""Progress of a command's long stages, on stderr.

Every stage gets one line when it starts and one when it ends, with its elapsed time, in
every mode (they are the command's log).  Between them, where stderr is a terminal and
``--no-progress`` was not given, a live line shows how far the stage is, the elapsed time
and an estimate of the time left: elapsed × (1 − f) / f for the fraction ``f`` done, where
``f`` comes from the stage's own stopping rule (for a Markov chain: its length in
autocorrelation times against the length that ends it), not from an upper bound on its
steps.
"""

from __future__ import annotations

import math
import sys
import time

__all__ = ["Stages", "live_progress"]


def live_progress(no_progress: bool) -> bool:
    """Whether to draw the live line: stderr is a terminal and progress was not turned off."""
    return not no_progress and sys.stderr.isatty()


def _seconds(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


class Stages:
    """The stages of one command (see the module docstring).

    ``command`` prefixes every line (``jaxins report``); ``live``: draw the live line.
    """

    def __init__(self, command: str, *, live: bool) -> None:
        self.command = command
        self.live = live
        self.name: str | None = None
        self.began = 0.0
        self.drawn = 0.0
        self.open_line = False
        self.total = time.perf_counter()

    def say(self, message: str) -> None:
        """One line on stderr (closing the live line first)."""
        self._close()
        # sys.stderr looked up on each write: it may have been replaced since (pytest)
        print(f"{self.command}: {message}", file=sys.stderr, flush=True)

    def start(self, name: str, what: str) -> None:
        """Begin stage ``name`` (a short noun) doing ``what`` (a sentence)."""
        if self.name is not None:
            self.finish()
        self.name, self.began, self.drawn = name, time.perf_counter(), 0.0
        self.say(what)

    def update(self, fraction: float, detail: str = "") -> None:
        """How far the current stage is (0 to 1); redrawn at most 10 times a second."""
        if not self.live or self.name is None:
            return
        now = time.perf_counter()
        if now - self.drawn < 0.1 and fraction < 1.0:
            return
        self.drawn = now
        f = min(max(fraction, 0.0), 1.0)
        elapsed = now - self.began
        left = elapsed * (1.0 - f) / f if f > 0 else math.nan
        eta = f", about {_seconds(left)} left" if math.isfinite(left) and f < 1 else ""
        width = 24
        bar = "#" * int(width * f) + "." * (width - int(width * f))
        sys.stderr.write(
            f"\r  {self.name:<12} [{bar}] {100 * f:3.0f} %  {_seconds(elapsed)}{eta}"
            f"{'  ' + detail if detail else ''}   "
        )
        sys.stderr.flush()
        self.open_line = True

    def finish(self, summary: str = "") -> float:
        """End the current stage with one line (``summary`` appended); its seconds."""
        if self.name is None:
            return 0.0
        seconds = time.perf_counter() - self.began
        name, self.name = self.name, None
        self.say(f"{name} done in {_seconds(seconds)}{': ' + summary if summary else ''}")
        return seconds

    def _close(self) -> None:
        if self.open_line:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.open_line = False
