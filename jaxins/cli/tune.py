"""``jaxins tune RECORD``: tune the filters' noise levels by maximising the innovation
likelihood (BFGS, several starts, Laplace standard errors).

Prints, per block, each free level's reference, tuned value, standard error (SI and of the
natural log) and whether the record identifies it, the log-likelihood before and after,
iterations, evaluations, the gradient norm at the end and whether the starts agreed.
``--out FILE`` writes the params file (``jaxins-params/2``) that ``jaxins reconstruct
--params FILE`` reads (with ``--track``: of the model ``jaxins track`` runs, for ``jaxins
track --params FILE``); ``--json`` prints one JSON object instead of the text, with the keys
``params`` and ``stderr`` (``{block: {name: value}}``, SI units: rad/s/√Hz, rad/s/√s,
m/s², m/s²/√Hz, m/s²/√s, m, m/s, m/√s), ``stderr_log``, ``identified``, ``loglik_before``,
``loglik_after`` and ``iterations`` (summed over the blocks), ``grad_norm`` (largest),
``seconds``, ``blocks`` (the details per block), ``gated_at_optimum`` (with ``--nis``) and
``out``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from typing import Any

from jaxins._json import json_ready
from jaxins.cli._checks import add_consistency_option
from jaxins.cli._options import (
    add_aid_options,
    add_long_axis_option,
    add_record_options,
    record_from_args,
)
from jaxins.cli._sensor import add_sensor_options, sensor_settings
from jaxins.parameter_properties import PROPERTIES, check_parameter

__all__ = ["register", "run"]

_FACTORS = (1.0, 3.0, 1.0 / 3.0, 9.0, 1.0 / 9.0)


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "tune",
        help="tune the filters' noise levels (maximum innovation likelihood)",
        description=__doc__.splitlines()[0] + " " + __doc__.splitlines()[1],
    )
    add_record_options(parser)
    add_consistency_option(parser)
    add_long_axis_option(parser)
    add_sensor_options(parser)
    group = parser.add_argument_group("tuning")
    group.add_argument(
        "--block",
        choices=("attitude", "translation", "both"),
        default="both",
        help="which filter block to tune (default both: attitude, then translation)",
    )
    group.add_argument("--out", metavar="FILE", help="write the tuned parameters (JSON) here")
    group.add_argument("--json", action="store_true", help="print one JSON object")
    group.add_argument(
        "--start",
        choices=("allan", "defaults"),
        default="allan",
        help="reference values: white noise from the record's rests (allan, default) or "
        "the filters' defaults",
    )
    group.add_argument(
        "--free",
        action="append",
        default=[],
        metavar="BLOCK.NAME",
        help="estimate this level (repeat; replaces that block's default free set)",
    )
    group.add_argument(
        "--fix",
        action="append",
        default=[],
        metavar="BLOCK.NAME",
        help="hold this level at its reference value (repeat)",
    )
    group.add_argument(
        "--per-axis",
        action="append",
        default=[],
        metavar="BLOCK.NAME",
        help="tune this level per axis instead of tied (repeat)",
    )
    group.add_argument(
        "--set",
        action="append",
        default=[],
        metavar="BLOCK.NAME=VALUE",
        help="reference value of a level, SI units (repeat)",
    )
    group.add_argument(
        "--prior-sd",
        action="append",
        default=[],
        metavar="BLOCK.NAME=SD",
        help="prior standard deviation of ln(level) (default ln 10, one decade)",
    )
    group.add_argument("--starts", type=int, default=3, help="number of starts, 1 to 5 (default 3)")
    group.add_argument("--max-steps", type=int, default=80, help="BFGS steps per start")
    group.add_argument(
        "--gravity-gate",
        type=float,
        metavar="M_S2",
        help="the launch problem's gravity gate, as for jaxins reconstruct: use gravity only "
        "where | |f| - g | is below this, m/s^2 (default: 0.3 or 5 times the accelerometer's "
        "noise at rest, whichever is larger)",
    )
    group.add_argument(
        "--gravity-in-motion",
        action="store_true",
        help="also read gravity during the launch where the gravity gate allows",
    )
    group.add_argument(
        "--seven-state",
        action="store_true",
        help="attitude block without accelerometer-bias states (the paper's 7 states)",
    )
    group.add_argument(
        "--nis", action="store_true", help="also check NIS consistency at the optimum"
    )
    group.add_argument(
        "--hessian",
        choices=("fd", "autodiff"),
        default="fd",
        help="Hessian for the standard errors: differences of the gradient (fd, default) or "
        "jax.hessian (slow to compile)",
    )
    track = parser.add_argument_group(
        "any record (the model jaxins track runs)",
        "With --track the levels are tuned on the model jaxins track runs with the same aid "
        "options (walks, vehicles, motion capture), not on the launch problem; --out writes "
        "the params file for jaxins track --params.",
    )
    track.add_argument(
        "--track",
        action="store_true",
        help="tune jaxins track's model of the record (any record) instead of a launch's",
    )
    add_aid_options(
        track,
        only="with --track: ",
        stances="refused with --track, with the reason: the stance model cannot be tuned",
    )
    parser.set_defaults(func=run)


def _track_settings(args: argparse.Namespace):
    """The jaxins track settings of ``--track`` (None without it)."""
    if not args.track:
        for option, given in (
            ("--stances", args.stances),
            ("--zupt/--no-zupt", args.zupt is not None),
            ("--depth/--no-depth", args.depth is not None),
        ):
            if given:
                raise ValueError(f"{option} is an option of --track: add --track")
        return None
    from jaxins.tracking import TrackSettings

    if args.gravity_in_motion:
        raise ValueError(
            "--gravity-in-motion is for launches: jaxins track reads gravity in motion anyway"
        )
    for option, given in (
        ("--accel-range", args.accel_range is not None),
        ("--gyro-range", args.gyro_range is not None),
        ("--imu-sampling", args.imu_sampling != "mean"),
        ("--imu-lowpass", args.imu_lowpass is not None),
    ):
        if given:
            raise ValueError(
                f"{option} is for launches (the saturation and the impact onset they model): "
                "jaxins track's model does not take it"
            )
    options = {} if args.gravity_gate is None else {"gravity_gate": args.gravity_gate}
    return TrackSettings(
        long_axis=args.long_axis,
        g=args.g,
        zupt=args.zupt,
        depth=args.depth,
        stances=args.stances,
        accel_bias_states=not args.seven_state,
        **options,
    )


def _split(item: str, option: str) -> tuple[str, str]:
    block, dot, name = item.partition(".")
    if not dot or block not in ("attitude", "translation") or not name:
        raise ValueError(
            f"{option} needs BLOCK.NAME with BLOCK attitude or translation, got {item!r}"
        )
    return block, name


def _assignments(items: list[str], option: str) -> dict[str, dict[str, float]]:
    out: dict[str, dict[str, float]] = {}
    for item in items:
        key, eq, value = item.partition("=")
        if not eq:
            raise ValueError(f"{option} needs BLOCK.NAME=VALUE, got {item!r}")
        block, name = _split(key.strip(), option)
        try:
            number = float(value)
        except ValueError:
            raise ValueError(f"{option} {item!r}: {value!r} is not a number") from None
        if option == "--set" and name in PROPERTIES:
            check_parameter(name, number, where=f"--set {key.strip()}")
        out.setdefault(block, {})[name] = number
    return out


def _settings(args: argparse.Namespace):
    from jaxins.reconstruct import ReconstructSettings
    from tuning.optimize import FitOptions, TuneSettings
    from tuning.parameters import DEFAULT_FREE

    if not 1 <= args.starts <= len(_FACTORS):
        raise ValueError(f"--starts must be between 1 and {len(_FACTORS)}")
    free: dict[str, list[str] | None] = {}
    for item in args.free:
        block, name = _split(item, "--free")
        free.setdefault(block, []).append(name)
    for item in args.fix:
        block, name = _split(item, "--fix")
        names = list(free.get(block) or DEFAULT_FREE[block])
        if name in names:
            names.remove(name)
        free[block] = names
    per_axis: dict[str, list[str]] = {}
    for item in args.per_axis:
        block, name = _split(item, "--per-axis")
        per_axis.setdefault(block, []).append(name)
    options = {}
    if args.gravity_gate is not None:
        check_parameter("gravity_gate", args.gravity_gate, where="--gravity-gate")
        options["gravity_gate"] = args.gravity_gate
    model = ReconstructSettings(
        long_axis=args.long_axis,
        g=args.g,
        accel_bias_states=not args.seven_state,
        subtract_accel_bias=not args.seven_state,
        gravity_in_motion=args.gravity_in_motion,
        accept_inconsistent=args.accept_inconsistent,
        attitude=options,
        **sensor_settings(args),
    )
    return TuneSettings(
        block=args.block,
        start=args.start,
        model=model,
        free=free,
        per_axis=per_axis,
        values=_assignments(args.set, "--set"),
        prior_sd=_assignments(args.prior_sd, "--prior-sd"),
        nis=args.nis,
        fit=FitOptions(
            start_factors=_FACTORS[: args.starts],
            max_steps=args.max_steps,
            hessian=args.hessian,
        ),
    )


def _block_json(fit) -> dict[str, Any]:
    def named(u):
        return dict(zip(fit.labels, (float(x) for x in u), strict=True))

    return {
        "loglik_before": fit.loglik_before,
        "loglik_after": fit.loglik_after,
        "log_posterior": fit.log_posterior,
        "iterations": fit.iterations,
        "evaluations": fit.evaluations,
        "grad_norm": fit.grad_norm,
        "hessian_pd": fit.hessian_pd,
        "at_bound": fit.at_bound,
        "starts_agree": fit.agree,
        "starts": [
            {
                "start_log": named(s.u_start),
                "end_log": named(s.u),
                "log_posterior": s.log_posterior,
                "steps": s.steps,
                "successful": s.successful,
            }
            for s in fit.starts
        ],
        "seconds": fit.seconds,
        "compile_seconds": fit.compile_seconds,
        "seconds_per_evaluation": fit.seconds_per_evaluation,
        "file_values": fit.file_values(),
        "updates": {k: v for k, v in fit.info.items() if k != "gates"},
    }


def _reference(fit, label: str) -> float:
    name, _, axis = label.partition("[")
    value = next(p.value for p in fit.parameters.parameters if p.name == name)
    values = value if isinstance(value, tuple) else (value,)
    index = "xyz".index(axis[0]) if axis and len(values) == 3 else 0
    return float(values[index])


def _print_text(record, result, out: str | None) -> None:
    rate = record.sample_rate
    print(
        f"jaxins tune: {record.source or 'record'}: {record.n} samples at {rate:.4g} Hz, "
        f"{result.rest_samples / rate:.1f} s at rest"
    )
    for fit in result.fits:
        info = fit.info
        if fit.block == "attitude":
            how = f"{info['states']} states, gravity {info['gravity_updates']} updates"
        else:
            how = f"depth {info['depth_updates']} updates, ZUPT {info['zupt_updates']} updates"
        print(f"\n{fit.block} block ({how})")
        print(
            f"  {'parameter':<24} {'reference':>11} {'tuned':>11} {'stderr':>10} "
            f"{'se(ln)':>7}  identified"
        )
        for label in fit.labels:
            unit = fit.parameters.terms[label.partition("[")[0]].unit
            ident = "yes" if fit.identified[label] else "no (prior)"
            if fit.at_bound[label]:
                ident += ", at bound"
            print(
                f"  {label:<24} {_reference(fit, label):>11.4g} {fit.values[label]:>11.4g} "
                f"{fit.stderr[label]:>10.2g} {fit.stderr_u[label]:>7.3f}  {ident}  [{unit}]"
            )
        agree = "agree" if fit.agree else "DISAGREE"
        print(
            f"  log-likelihood {fit.loglik_before:.3f} -> {fit.loglik_after:.3f}; "
            f"{fit.iterations} iterations, {fit.evaluations} evaluations "
            f"({fit.seconds_per_evaluation:.3f} s each), |grad| {fit.grad_norm:.2g}; "
            f"{len(fit.starts)} starts {agree}; {fit.seconds:.1f} s"
        )
        if not fit.hessian_pd:
            print("  warning: the Hessian at the optimum is not negative definite")
    if result.nis:
        print("\nNIS at the optimum (mean per degree of freedom, 99 % chi-square interval)")
        for block, summaries in result.nis.items():
            for s in summaries:
                flag = "consistent" if s.consistent else "NOT consistent"
                print(
                    f"  {block:<12} {s.measurement:<8} {s.mean:.4f} in [{s.lower:.4f}, "
                    f"{s.upper:.4f}] over {s.count} updates: {flag}"
                )
    for block, counts in (result.gated or {}).items():
        for measurement, count in counts.items():
            if count:
                print(
                    f"note: at the tuned levels the reconstruction's innovation gate would "
                    f"reject {count} {block} {measurement} updates, so its log-likelihood is "
                    "not the tuned one",
                    file=sys.stderr,
                )
    if out:
        print(f"\nwrote {out}")
    print(f"total {result.seconds:.1f} s")


def run(args: argparse.Namespace) -> int:
    settings = _settings(args)
    track = _track_settings(args)
    record = record_from_args(args)
    from tuning.optimize import tune
    from tuning.params_file import write_params_file

    # the launch problem screens the record (outliers, gaps, consistency) before any fit
    result = tune(record, settings, track=track)
    outliers, distrust = result.prepared.screening_notes
    for note in outliers + distrust:
        print(f"jaxins tune: note: {note}", file=sys.stderr)
    if args.out:
        write_params_file(args.out, result, source=args.record)
    if args.json:
        doc: dict[str, Any] = {
            "params": {f.block: f.values for f in result.fits},
            "stderr": {f.block: f.stderr for f in result.fits},
            "stderr_log": {f.block: f.stderr_u for f in result.fits},
            "identified": {f.block: f.identified for f in result.fits},
            "loglik_before": sum(f.loglik_before for f in result.fits),
            "loglik_after": sum(f.loglik_after for f in result.fits),
            "iterations": sum(f.iterations for f in result.fits),
            "grad_norm": max((f.grad_norm for f in result.fits), default=0.0),
            "seconds": result.seconds,
            "blocks": {f.block: _block_json(f) for f in result.fits},
            "out": args.out,
        }
        if result.gated is not None:
            doc["gated_at_optimum"] = result.gated
        if result.nis is not None:
            doc["nis"] = {
                block: [s._asdict() | {"consistent": s.consistent} for s in summaries]
                for block, summaries in result.nis.items()
            }
        json.dump(json_ready(doc), sys.stdout, indent=2, allow_nan=False)
        sys.stdout.write("\n")
    else:
        _print_text(record, result, args.out)
    return 0 if all(math.isfinite(f.log_posterior) for f in result.fits) else 1
