"""``jaxins report RECORD``: how sure we are of the final tilt and the penetration.

Samples the posterior of both filter blocks' noise levels with emcee, pushes the samples
through the smoothers (:mod:`tuning.report`) and writes a self-contained ``report.html``
(figures embedded) and ``report.json`` to ``--out``.  ``--json`` prints the intervals
(``final_inclination_deg``, ``final_depth_m``, ``penetration_m``, each with ``median``,
``lo68``, ``hi68``, ``lo95``, ``hi95``), ``p_inclination_over_tolerance`` and the
diagnostics.  Progress (a bar while sampling) goes to stderr.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time

from jaxins._json import json_ready
from jaxins.cli._checks import add_consistency_option, screened_record
from jaxins.cli._options import add_long_axis_option, add_record_options, record_from_args

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "report",
        help="posterior report: final tilt and penetration with credible intervals (emcee)",
        description="Sample the posterior of the filters' noise levels with emcee, mix the "
        "smoothed final inclination, final depth and penetration over it, and write a "
        "self-contained HTML report and report.json to --out.",
    )
    add_record_options(parser)
    add_consistency_option(parser)
    add_long_axis_option(parser)
    parser.add_argument(
        "--params",
        metavar="FILE",
        help="tuned noise levels (a jaxins-params file, from jaxins tune) as the start",
    )
    parser.add_argument("--walkers", type=int, default=32, help="emcee walkers (default 32)")
    parser.add_argument(
        "--steps",
        type=int,
        default=2000,
        help="most steps per block; sampling stops once the chain is --min-tau "
        "autocorrelation times long (default 2000)",
    )
    parser.add_argument(
        "--min-tau",
        type=float,
        default=50.0,
        help="chain length in autocorrelation times to reach (default 50)",
    )
    parser.add_argument(
        "--predictive", type=int, default=128, help="posterior samples run through the smoother"
    )
    parser.add_argument(
        "--tolerance", type=float, default=3.0, metavar="DEG", help="verticality tolerance, deg"
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--out", default="jaxins-out", metavar="DIR", help="output folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument("--no-progress", action="store_true", help="no progress bar")
    parser.set_defaults(func=run)


class _Bar:
    """A one-line progress bar on stderr (redrawn at most 10 times a second); a new block
    starts a new line, :meth:`end` closes the line when one is open."""

    def __init__(self):
        self.last = 0.0
        self.began = time.perf_counter()
        self.block: str | None = None

    def __call__(self, block: str, done: int, steps: int, tau: float) -> None:
        now = time.perf_counter()
        if block != self.block:
            self.end()
            self.block, self.began = block, now
        if now - self.last < 0.1 and done < steps:
            return
        self.last = now
        width = 30
        filled = int(width * done / steps)
        lengths = "" if not math.isfinite(tau) else f"  τ≈{tau:.1f}, {done / tau:.0f} τ"
        # sys.stderr looked up on each write: it may have been replaced since (pytest)
        sys.stderr.write(
            f"\r  {block:<11} [{'#' * filled}{'.' * (width - filled)}] {done}/{steps} steps"
            f"{lengths}  {now - self.began:.0f} s   "
        )
        sys.stderr.flush()

    def end(self) -> None:
        if self.block is not None:
            sys.stderr.write("\n")
            sys.stderr.flush()
            self.block = None


def run(args: argparse.Namespace) -> int:
    from jaxins.params_file import read_params_file
    from jaxins.reconstruct import ReconstructSettings
    from tuning.optimize import TuneSettings
    from tuning.report import ReportSettings, posterior_report
    from tuning.report_html import write_html

    def say(message: str) -> None:
        print(f"jaxins report: {message}", file=sys.stderr, flush=True)

    for name in ("walkers", "steps", "predictive"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be at least 1, got {getattr(args, name)}")
    if not (math.isfinite(args.min_tau) and args.min_tau > 0):
        raise ValueError(f"--min-tau must be a positive number, got {args.min_tau}")
    if not (math.isfinite(args.tolerance) and args.tolerance > 0):
        raise ValueError(f"--tolerance must be a positive angle, got {args.tolerance}")
    params = read_params_file(args.params) if args.params else None
    settings = ReportSettings(
        walkers=args.walkers,
        steps=args.steps,
        min_autocorr_times=args.min_tau,
        predictive=args.predictive,
        seed=args.seed,
        tune=TuneSettings(
            model=ReconstructSettings(
                long_axis=args.long_axis,
                g=args.g,
                tolerance_deg=args.tolerance,
                accept_inconsistent=args.accept_inconsistent,
            )
        ),
    )
    say(f"reading {args.record}")
    record = screened_record(record_from_args(args), args, say)
    bar = None if args.no_progress else _Bar()

    def tell(message: str) -> None:
        if bar is not None:
            bar.end()
        say(message)

    began = time.perf_counter()
    report = posterior_report(
        record, settings, params=params, params_source=args.params, say=tell, progress=bar
    )
    if bar is not None:
        bar.end()
    for warning in report.warnings:
        say(f"warning: {warning}")
    for note in report.notes:
        say(f"note: {note}")
    os.makedirs(args.out, exist_ok=True)
    doc = json_ready(report.to_json())
    with open(os.path.join(args.out, "report.json"), "w", encoding="utf-8") as handle:
        json.dump(doc, handle, indent=2, allow_nan=False)
        handle.write("\n")
    path = write_html(report, args.out, record_name=os.path.basename(args.record))
    for name, b in report.blocks.items():
        sp = b.speedup
        say(
            f"{name}: {b.posterior.chain.shape[0]} steps x {b.posterior.chain.shape[1]} walkers "
            f"= {b.posterior.chain_in_tau:.0f} autocorrelation times, acceptance "
            f"{b.posterior.acceptance.mean():.2f}, {b.posterior.seconds:.0f} s; vectorised "
            f"log-probability {sp['vectorized_s'] * 1e3:.0f} ms per {sp['walkers']} walkers "
            f"against {sp['walker_by_walker_s'] * 1e3:.0f} ms walker by walker "
            f"({sp['speedup']:.2f}x, {sp['workers']} threads)"
        )
    say(f"wrote {path} and report.json in {time.perf_counter() - began:.0f} s")
    if args.json:
        print(json.dumps(doc, allow_nan=False))
    else:
        for key, label, unit in (
            ("final_inclination_deg", "final inclination", "deg"),
            ("final_depth_m", "final depth", "m"),
            ("penetration_m", "penetration", "m"),
        ):
            i = report.intervals[key]
            if i is None:
                print(f"{label:>18}: not estimated")
            else:
                print(
                    f"{label:>18}: {i.median:.3f} {unit}  68 % [{i.lo68:.3f}, {i.hi68:.3f}]  "
                    f"95 % [{i.lo95:.3f}, {i.hi95:.3f}]"
                )
        p = report.p_inclination_over_tolerance
        if p is not None:
            from jaxins.reconstruct import format_probability

            relation = format_probability(p, relation=True)
            print(f"P(inclination > {report.tolerance_deg:g} deg) {relation}")
    return 0
