"""``jaxins allan RECORD``: Allan deviation of a static record, the paper's Table 1 and R.

For every channel (gyro gx gy gz in rad/s, accelerometer ax ay az in m/s², depth in m at the
gauge's own rate) it computes the overlapping (or, with ``--estimator non-overlapping``, the
paper's eq. 22) Allan deviation with confidence intervals, fits the noise terms (white noise
read at τ = 1 s, bias instability, rate random walk, quantisation, ramp), and prints Table 1.
It also prints R_a and R_t (eqs. 23, 24) at the record's rates, and a starting Q for the
bias random walks.  ``--out DIR`` writes one Figure 4-7 style plot per channel; ``--json``
prints one JSON object instead of the text.

Bad input is refused with one sentence (exit status 2): a τ longer than the record allows,
non-uniform sampling (``--resample`` puts the channel on a uniform grid), missing depth
samples (``--drop-nan`` drops them and reports the count; the reader itself refuses NaN in
the IMU columns and names the row).
"""

from __future__ import annotations

import argparse
import json
import math
import os
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from jaxins._errors import RecordError
from jaxins._json import json_ready
from jaxins.cli._options import add_record_options, record_from_args
from jaxins.record import ImuRecord

if TYPE_CHECKING:  # the analysis modules load in run(), so that --help starts fast
    from jaxins import allan, noise_model

__all__ = ["CHANNELS", "analyse_record", "register", "run"]

CHANNELS = ("gx", "gy", "gz", "ax", "ay", "az", "depth")
_KIND = {"g": "gyro", "a": "accel", "d": "depth"}
_SI = {"gyro": "rad/s", "accel": "m/s^2", "depth": "m"}
_PLOT = {"gyro": (180.0 / math.pi, "°/s"), "accel": (1.0, "m/s²"), "depth": (1.0, "m")}


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "allan",
        help="Allan deviation, noise terms (Table 1) and R of a static record",
        description=__doc__.splitlines()[0],
    )
    add_record_options(parser)
    group = parser.add_argument_group("Allan analysis")
    group.add_argument(
        "--channels",
        nargs="+",
        choices=CHANNELS,
        metavar="CH",
        help=f"channels to analyse ({' '.join(CHANNELS)}); default: all in the record",
    )
    group.add_argument(
        "--estimator",
        choices=("overlapping", "non-overlapping"),
        default="overlapping",
        help="overlapping (IEEE 1554, default) or non-overlapping (the paper's eq. 22)",
    )
    grid = group.add_mutually_exclusive_group()
    grid.add_argument(
        "--per-decade",
        type=int,
        metavar="K",
        help="K averaging times per decade (default: octaves)",
    )
    grid.add_argument(
        "--taus", type=float, nargs="+", metavar="S", help="explicit averaging times, s"
    )
    group.add_argument(
        "--confidence", type=float, default=0.683, help="two-sided confidence (default 0.683, 1σ)"
    )
    group.add_argument(
        "--resample",
        action="store_true",
        help="resample non-uniformly sampled channels onto a uniform grid at the nominal rate",
    )
    group.add_argument(
        "--drop-nan",
        action="store_true",
        help="drop missing depth samples (NaN) and close the gaps, reporting the count",
    )
    parser.add_argument("--out", metavar="DIR", help="write one ADEV plot (PNG) per channel here")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.set_defaults(func=run)


@dataclass(frozen=True)
class ChannelAnalysis:
    """One channel's series, curve and fit."""

    name: str
    kind: str
    fs: float
    result: allan.AllanResult
    fit: noise_model.NoiseFit
    dropped_nan: int
    resampled: bool


def _series(
    record: ImuRecord, name: str, *, resample: bool, drop_nan: bool
) -> tuple[np.ndarray, float, int, bool]:
    """The uniformly sampled samples of channel ``name``: (y, fs, NaN dropped, resampled)."""
    from jaxins import allan

    t = record.t
    if name == "depth":
        if record.depth is None:
            raise RecordError(f"{record.source or 'the record'} has no depth channel.")
        have = np.flatnonzero(np.isfinite(record.depth))
        if have.size < 3:
            raise RecordError(f"the depth channel has {have.size} measurements; at least 3 needed.")
        td, y = t[have], record.depth[have]
        steps = np.diff(td)
        nominal = float(np.median(steps))
        missing = np.rint(steps / nominal).astype(np.int64) - 1
        dropouts = (missing >= 1) & (np.abs(steps - (missing + 1) * nominal) <= 0.01 * nominal)
        if dropouts.any() and not resample:
            k = int(np.flatnonzero(dropouts)[0])
            count = int(missing[dropouts].sum())
            if not drop_nan:
                raise RecordError(
                    f"the depth channel misses {count} of its {1.0 / nominal:.4g} Hz samples "
                    f"(NaN where one was due), the first after record sample {int(have[k])} "
                    f"(t = {td[k]:.9g} s); pass --drop-nan to drop them or --resample to "
                    "interpolate."
                )
            return y, 1.0 / nominal, count, False
        try:
            return y, allan.uniform_rate(td, what="depth channel"), 0, False
        except RecordError:
            if not resample:
                raise
        _, yu = allan.resample_uniform(td, y, fs=1.0 / nominal, interval_means=False)
        return yu, 1.0 / nominal, 0, True
    col = "xyz".index(name[1])
    y = (record.gyro if name[0] == "g" else record.accel)[:, col]
    try:
        return y, allan.uniform_rate(t, what="record"), 0, False
    except RecordError:
        if not resample:
            raise
    fs = record.sample_rate
    _, yu = allan.resample_uniform(t, y, fs=fs, interval_means=True)
    return yu, fs, 0, True


def analyse_record(
    record: ImuRecord,
    *,
    channels: tuple[str, ...] | None = None,
    estimator: str = "overlapping",
    per_decade: int | None = None,
    taus: list[float] | None = None,
    confidence: float = 0.683,
    resample: bool = False,
    drop_nan: bool = False,
) -> dict[str, ChannelAnalysis]:
    """Allan curve and noise fit of each channel of ``record`` (SI units)."""
    from jaxins import allan, noise_model

    if channels is None:
        channels = tuple(c for c in CHANNELS if c != "depth")
        if record.depth is not None and record.depth_samples >= 3:
            channels += ("depth",)
    if not 0.0 < confidence < 1.0:
        raise RecordError(f"--confidence must lie between 0 and 1, got {confidence:g}.")
    out: dict[str, ChannelAnalysis] = {}
    for name in channels:
        y, fs, dropped, resampled = _series(record, name, resample=resample, drop_nan=drop_nan)
        kind = _KIND[name[0]]
        res = allan.allan_variance(
            y,
            fs,
            taus=None if taus is None else np.asarray(taus, dtype=np.float64),
            per_decade=per_decade,
            estimator=estimator,  # type: ignore[arg-type]
            confidence=confidence,
        )
        fit = noise_model.fit_noise_model(res, kind=kind, units=_SI[kind])  # type: ignore[arg-type]
        out[name] = ChannelAnalysis(name, kind, fs, res, fit, dropped, resampled)
    return out


def _covariances(analyses: dict[str, ChannelAnalysis]) -> dict[str, Any]:
    """R_a, R_t (eqs. 23, 24) and the bias random-walk Q from the fitted terms."""
    from jaxins import noise_model

    out: dict[str, Any] = {"R_a": None, "R_t": None, "Q_gyro_bias": None, "Q_accel_bias": None}
    acc = [analyses.get(c) for c in ("ax", "ay", "az")]
    dep = analyses.get("depth")
    if all(a is not None for a in acc):
        na = np.array([a.fit.white.value for a in acc])  # type: ignore[union-attr]
        fs_a = acc[0].fs  # type: ignore[union-attr]
        r_a = np.diag(noise_model.white_to_sigma(na, fs_a) ** 2)
        out["R_a"] = {"fs_hz": fs_a, "matrix": r_a.tolist(), "unit": "(m/s^2)^2"}
    if dep is not None:
        sd = noise_model.white_to_sigma(dep.fit.white.value, dep.fs)
        out["R_t"] = {"fs_hz": dep.fs, "matrix": [[sd**2]], "unit": "m^2"}
    for key, axes in (("Q_gyro_bias", ("gx", "gy", "gz")), ("Q_accel_bias", ("ax", "ay", "az"))):
        found = [analyses.get(c) for c in axes]
        if not all(f is not None for f in found):
            continue
        fits = [f.fit for f in found]  # type: ignore[union-attr]
        dt = 1.0 / found[0].fs  # type: ignore[union-attr]

        # a term the record does not resolve enters with its upper limit (the widest Q the
        # curve allows), so the starting point errs towards a filter that can follow drift
        def level(fit: noise_model.NoiseFit, term: str) -> float:
            t = fit.terms[term]
            return t.value if t.identified else t.hi

        q = noise_model.bias_random_walk_q(
            np.array([level(f, "rate_random_walk") for f in fits]),
            dt=dt,
            bias_instability=np.array([level(f, "bias_instability") for f in fits]),
            tau_bi=np.array([f.adev_min[0] for f in fits]),
        )
        unit = "(rad/s)^2" if key == "Q_gyro_bias" else "(m/s^2)^2"
        out[key] = {"dt_s": dt, "matrix": q.tolist(), "unit": unit}
    return out


def _require_static(record, g: float) -> None:
    """Refuse a record that moves: its Allan variance would measure the motion."""
    from jaxins.events import detect_events

    ev = detect_events(record.t, record.gyro, record.accel, long_axis="z", g=g)
    if ev.static:
        return
    rests = [r for r in (ev.rest_before, ev.rest_after) if r is not None]
    where = " and ".join(f"{a:.6g} to {b:.6g} s" for a, b in rests)
    hint = f", e.g. --interval {rests[0][0]:.6g}:{rests[0][1]:.6g}" if rests else ""
    raise RecordError(
        "the record is not static"
        + (f" (it is at rest only from {where})" if rests else "")
        + ", and the Allan variance of a moving record measures its motion, not the sensor's "
        f"noise: give a static part with --interval T0:T1 (s from the first stamp){hint}."
    )


def run(args: argparse.Namespace) -> int:
    from jaxins import noise_model

    record = record_from_args(args)
    if not args.interval:
        _require_static(record, args.g)
    analyses = analyse_record(
        record,
        channels=tuple(args.channels) if args.channels else None,
        estimator=args.estimator,
        per_decade=args.per_decade,
        taus=args.taus,
        confidence=args.confidence,
        resample=args.resample,
        drop_nan=args.drop_nan,
    )
    plots: dict[str, str] = {}
    if args.out:
        from jaxins.allan_plot import save_allan_plot

        os.makedirs(args.out, exist_ok=True)
        for name, a in analyses.items():
            scale, unit = _PLOT[a.kind]
            plots[name] = save_allan_plot(
                os.path.join(args.out, f"allan_{name}.png"),
                a.result,
                a.fit,
                title=f"Allan deviation, {name} ({record.source or args.record})",
                units=unit,
                scale=scale,
            )
    cov = _covariances(analyses)
    if args.json:
        obj = {
            "record": record.source or args.record,
            "estimator": args.estimator,
            "confidence": args.confidence,
            "channels": {},
            **cov,
            "plots": plots,
            "warnings": list(record.warnings),
        }
        for name, a in analyses.items():
            r = a.result
            obj["channels"][name] = {
                "kind": a.kind,
                "units": _SI[a.kind],
                "fs_hz": a.fs,
                "n_samples": r.n_samples,
                "dropped_nan": a.dropped_nan,
                "resampled": a.resampled,
                "taus": r.taus.tolist(),
                "adev": r.adev.tolist(),
                "adev_lo": r.adev_lo.tolist(),
                "adev_hi": r.adev_hi.tolist(),
                "edf": r.edf.tolist(),
                "alpha": r.alpha.tolist(),
                "n_terms": r.n_terms.tolist(),
                "noise": a.fit.as_dict(),
            }
        print(json.dumps(json_ready(obj), indent=1, ensure_ascii=False))
        return 0

    print(
        f"record: {record.source or args.record}: {record.n} samples, {record.duration:.6g} s; "
        f"{args.estimator} Allan deviation, {100 * args.confidence:.1f} % intervals"
    )
    for w in record.warnings:
        print(f"warning: {w}")
    for name, a in analyses.items():
        if a.dropped_nan:
            print(f"{name}: dropped {a.dropped_nan} missing samples (NaN) and closed the gaps")
        if a.resampled:
            print(f"{name}: resampled onto a uniform {a.fs:.6g} Hz grid")
        for note in a.fit.notes:
            print(f"{name}: note: {note}")
    print()
    print(
        noise_model.table1(
            {n: a.fit for n, a in analyses.items()}, title="Table 1 - Noise amplitudes"
        )
    )
    print()
    if cov["R_a"] is not None:
        d = np.sqrt(np.diag(np.array(cov["R_a"]["matrix"])))
        print(
            f"R_a (eq. 23) at {cov['R_a']['fs_hz']:g} Hz: diag(σ²), σ = N·√fs = "
            + ", ".join(f"{s:.4g}" for s in d)
            + " m/s² ("
            + ", ".join(f"{s / 9.80665:.3g}" for s in d)
            + " g)"
        )
    if cov["R_t"] is not None:
        s = math.sqrt(cov["R_t"]["matrix"][0][0])
        print(f"R_t (eq. 24) at {cov['R_t']['fs_hz']:g} Hz: σ_wd² with σ_wd = N·√fs = {s:.4g} m")
    for key, label in (("Q_gyro_bias", "gyro"), ("Q_accel_bias", "accelerometer")):
        if cov[key] is not None:
            q = np.diag(np.array(cov[key]["matrix"]))
            print(
                f"Q of the {label} bias random walk per {cov[key]['dt_s']:.4g} s step "
                f"(K² + 3·0.441·B²/τ_min)·dt, upper limits where not resolved: "
                + ", ".join(f"{v:.3g}" for v in q)
                + f" {cov[key]['unit']} (a starting point for tuning)"
            )
    if plots:
        print(f"plots: {', '.join(plots.values())}")
    return 0
