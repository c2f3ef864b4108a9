"""``jaxins report RECORD``: how sure we are of the final tilt and the penetration.

Samples the posterior of both filter blocks' noise levels with emcee, pushes the samples
through the smoothers (:mod:`tuning.report`) and writes a self-contained ``report.html``
(figures embedded) and ``report.json`` to ``--out``.  ``--json`` prints the intervals
(``final_inclination_deg``, ``final_depth_m``, ``penetration_m``, each with ``median``,
``lo68``, ``hi68``, ``lo95``, ``hi95``), ``p_inclination_over_tolerance`` and the
diagnostics.  Progress goes to stderr: one line as each stage (tuning, each block's chain,
the predictive, writing) starts and ends, and, on a terminal, a live line with the elapsed
and the estimated remaining time (from the chain's length in autocorrelation times against
``--min-tau``).
"""

from __future__ import annotations

import argparse
import importlib
import json
import math
import os
import threading
import time

from jaxins._json import json_ready
from jaxins.cli._checks import add_consistency_option
from jaxins.cli._options import add_long_axis_option, add_record_options, record_from_args
from jaxins.cli._progress import Stages, live_progress
from jaxins.cli._sensor import add_sensor_options, sensor_settings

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
    add_sensor_options(parser)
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
        "--predictive",
        type=int,
        default=48,
        help="posterior samples run through the smoother, one per cell of equal posterior mass",
    )
    parser.add_argument(
        "--tolerance", type=float, default=3.0, metavar="DEG", help="verticality tolerance, deg"
    )
    parser.add_argument(
        "--sample-all-levels",
        action="store_true",
        help="sample every free level, also those no answer depends on (by default held at "
        "the optimum: their ±2 standard errors move no answer by 1 %% of its σ)",
    )
    parser.add_argument("--seed", type=int, default=0, help="random seed")
    parser.add_argument("--out", default="jaxins-out", metavar="DIR", help="output folder")
    parser.add_argument("--json", action="store_true", help="print one JSON object on stdout")
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no live progress line (one line per stage is always written to stderr)",
    )
    parser.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from jaxins._xla import compile_for_walker_axis

    # this process spends its time on the walker axis; the speed-up's walker-by-walker
    # calls run in a process of their own, started now so that its imports overlap these
    walker_by_walker = None
    walker_axis = compile_for_walker_axis()
    if walker_axis:
        from tuning.walker_by_walker import WalkerByWalker

        try:
            walker_by_walker = WalkerByWalker()
        except (OSError, NotImplementedError):  # no worker process here (no sem_open, ...):
            pass  # timed in this process, and the speed-up's line says so
    try:
        return _run(args, walker_by_walker, walker_axis)
    finally:
        if walker_by_walker is not None:
            walker_by_walker.close()


def _where(process: str, walker_axis: bool) -> str:
    """Where the walker-by-walker calls ran, for the speed-up line."""
    if process == "own":
        return ", in a process with XLA's default options"
    if walker_axis:  # timed here after all, under options that slow one walker
        why = process.removeprefix("this").strip()
        return (
            f", in this process{' ' + why if why else ''}, compiled for the walker axis: "
            "slower than it need be"
        )
    return ""


def _run(args: argparse.Namespace, walker_by_walker, walker_axis: bool) -> int:
    from jaxins.params_file import read_params_file
    from jaxins.reconstruct import ReconstructSettings
    from tuning.optimize import TuneSettings
    from tuning.report import ReportSettings, posterior_report

    stages = Stages("jaxins report", live=live_progress(args.no_progress))
    say = stages.say
    for name in ("walkers", "steps", "predictive"):
        if getattr(args, name) < 1:
            raise ValueError(f"--{name} must be at least 1, got {getattr(args, name)}")
    if not (math.isfinite(args.min_tau) and args.min_tau > 0):
        raise ValueError(f"--min-tau must be a positive number, got {args.min_tau}")
    if not (math.isfinite(args.tolerance) and args.tolerance > 0):
        raise ValueError(f"--tolerance must be a positive angle, got {args.tolerance}")
    params = read_params_file(args.params) if args.params else None
    if params is not None:
        params.require_launch(args.params)
    settings = ReportSettings(
        walkers=args.walkers,
        steps=args.steps,
        min_autocorr_times=args.min_tau,
        predictive=args.predictive,
        seed=args.seed,
        hold_insensitive=not args.sample_all_levels,
        tune=TuneSettings(
            model=ReconstructSettings(
                long_axis=args.long_axis,
                g=args.g,
                tolerance_deg=args.tolerance,
                accept_inconsistent=args.accept_inconsistent,
                **sensor_settings(args),
            )
        ),
    )
    stages.start("reading", f"reading {args.record}")
    record = record_from_args(args)  # the launch problem screens it before any fit

    def start(stage: str, message: str) -> None:
        stages.start(stage, message)
        # imports beside stages whose threads spend their time in compiled code, rather
        # than on the way: the sampler's (emcee and the SciPy it loads, 1.3 s) beside the
        # tuning, the figures' (matplotlib: half a second) beside the chains
        later = {"tuning": "tuning.moves", "chains": "tuning.report_html"}.get(stage)
        if later is not None:
            threading.Thread(target=importlib.import_module, args=(later,)).start()

    report = posterior_report(
        record,
        settings,
        params=params,
        params_source=args.params,
        say=start,
        progress=stages.update,
        log=stages.say,
        walker_by_walker=walker_by_walker,
    )
    from tuning.report_html import write_html

    stages.finish()
    for warning in report.warnings:
        say(f"warning: {warning}")
    for note in report.notes:
        say(f"note: {note}")
    stages.start("writing", f"writing report.html and report.json to {args.out}")
    os.makedirs(args.out, exist_ok=True)
    doc = json_ready(report.to_json())
    with open(os.path.join(args.out, "report.json"), "w", encoding="utf-8") as handle:
        json.dump(doc, handle, indent=2, allow_nan=False)
        handle.write("\n")
    path = write_html(report, args.out, record_name=os.path.basename(args.record))
    stages.finish()
    for name, b in report.blocks.items():
        sp = b.speedup
        held = ", ".join((report.held or {}).get(name, {}))
        say(
            f"{name}: {', '.join(b.labels)} sampled"
            + (f" (held at the optimum, as no answer depends on it: {held})" if held else "")
            + f"; {b.posterior.chain.shape[0]} steps x {b.posterior.chain.shape[1]} walkers "
            f"({b.posterior.proposal}, after {b.posterior.adaptation_steps} of adaptation) "
            f"= {b.posterior.chain_in_tau:.0f} autocorrelation times, acceptance "
            f"{b.posterior.acceptance.mean():.2f}, {b.posterior.seconds:.0f} s; vectorised "
            f"log-probability {sp['vectorized_s'] * 1e3:.0f} ms per {sp['walkers']} walkers "
            f"on {sp['workers']} threads against {sp['walker_by_walker_s'] * 1e3:.0f} ms "
            f"walker by walker on one (timed on {sp['walkers_looped']}"
            + _where(sp["walker_by_walker_process"], walker_axis)
            + f"; {sp['speedup']:.2f}x; "
            "the batch axis alone, both on "
            f"one thread: {sp['speedup_one_thread']:.2f}x)"
        )
    say(f"wrote {path} and report.json in {time.perf_counter() - stages.total:.0f} s")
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
            from jaxins.launch_summary import format_probability

            relation = format_probability(p, relation=True)
            print(f"P(inclination > {report.tolerance_deg:g} deg) {relation}")
    return 0
