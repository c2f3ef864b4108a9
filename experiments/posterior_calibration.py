"""Calibration of the posterior report's intervals over simulated launches.

Run from the repository root (about a minute per launch on the 2-core machine)::

    PYTHONPATH=. python experiments/posterior_calibration.py [--n 30] [--seed 0] [--rate 50]

Each launch is drawn by :func:`jaxins.montecarlo.draw_launches` (random pile, soil, final tilt,
spin and sensor errors, the soil force's onset uniform over ``--onsets``, default all four of
:data:`jaxins.simulate.SOIL_ONSETS`; 30 s records at 50 Hz (``--rate``) with the release at
8 s, to keep the run short)
and goes through :func:`tuning.report.posterior_report` with 32 walkers, chains of 30
autocorrelation times (``--tau``) and 64 predictive samples.  For the final inclination, the
final depth and the penetration it counts how often the truth lies inside the 68 % and 95 %
intervals, and reports those rates with their binomial standard errors
``√(p (1 - p) / n)`` at the nominal ``p``.  Each launch's result is appended to
``experiments/out/posterior_calibration.jsonl`` as it finishes (a rerun resumes); the summary
goes to ``experiments/out/posterior_calibration.json`` and ``.md``.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

import jaxins
from jaxins import montecarlo as mc
from jaxins import simulate as sim
from tuning.report import QUANTITIES, ReportSettings, posterior_report

jaxins.enable_float64()

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "out"


def run_one(record, truth, settings: ReportSettings) -> dict:
    began = time.perf_counter()
    report = posterior_report(record, settings)
    row: dict = {
        "seconds": time.perf_counter() - began,
        "trustworthy": report.trustworthy,
        "warnings": list(report.warnings),
    }
    for key in QUANTITIES:
        interval = report.intervals[key]
        true = float(getattr(truth, key))  # the truth has the same names
        row[key] = {
            "truth": true,
            "interval": None if interval is None else interval._asdict(),
            "in68": None if interval is None else bool(interval.lo68 <= true <= interval.hi68),
            "in95": None if interval is None else bool(interval.lo95 <= true <= interval.hi95),
        }
    row["chain_in_tau"] = {k: float(b.posterior.chain_in_tau) for k, b in report.blocks.items()}
    return row


def summarise(rows: list[dict]) -> dict:
    out = {"launches": len(rows)}
    for key in QUANTITIES:
        entry = {}
        for level, p in (("in68", 0.68), ("in95", 0.95)):
            hits = [r[key][level] for r in rows if r[key][level] is not None]
            n = len(hits)
            rate = float(np.mean(hits)) if n else None
            entry[level] = {
                "n": n,
                "rate": rate,
                "binomial_se_at_nominal": mc.coverage_se(n, p),
            }
        out[key] = entry
    out["mean_seconds_per_launch"] = float(np.mean([r["seconds"] for r in rows]))
    out["untrustworthy_reports"] = int(sum(not r["trustworthy"] for r in rows))
    out["warnings"] = sorted({w for r in rows for w in r.get("warnings", [])})
    return out


def markdown(summary: dict) -> str:
    lines = [
        f"Posterior interval calibration over {summary['launches']} simulated launches",
        "",
        "| quantity | 68 % interval holds the truth | 95 % interval holds the truth |",
        "|---|---|---|",
    ]
    for key in QUANTITIES:
        cells = []
        for level in ("in68", "in95"):
            e = summary[key][level]
            cells.append(
                f"{e['rate']:.0%} of {e['n']} (± {e['binomial_se_at_nominal']:.0%})"
                if e["rate"] is not None
                else "n/a"
            )
        lines.append(f"| {key} | {cells[0]} | {cells[1]} |")
    lines += [
        "",
        "± is the binomial standard error of the rate at its nominal value, √(p(1−p)/n).",
        f"Mean time per launch: {summary['mean_seconds_per_launch']:.0f} s; reports flagged "
        f"NOT TRUSTWORTHY: {summary['untrustworthy_reports']}.",
        *(f"- {w}" for w in summary["warnings"]),
    ]
    return "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30, help="launches (default 30)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--tau", type=float, default=30.0, help="chain length in τ (default 30)")
    parser.add_argument("--predictive", type=int, default=64)
    parser.add_argument(
        "--onsets", default=",".join(sim.SOIL_ONSETS), help="soil-force onsets to draw from"
    )
    parser.add_argument("--rate", type=float, default=50.0, help="IMU rate, Hz (default 50)")
    args = parser.parse_args()
    onsets = tuple(args.onsets.split(","))
    OUT.mkdir(parents=True, exist_ok=True)
    rows_path = OUT / "posterior_calibration.jsonl"
    done = {}
    if rows_path.exists():
        for line in rows_path.read_text().splitlines():
            row = json.loads(line)
            same = row.get("seed") == args.seed and row.get("onsets") == list(onsets)
            if same and row.get("rate_hz", 50.0) == args.rate:
                done[row["draw"]] = row
    launches = mc.draw_launches(
        args.n,
        seed=args.seed,
        launch_options={
            "base": sim.LaunchConfig(duration_s=30.0, release_time_s=8.0),
            "soil_onsets": onsets,
        },
        sensor_options={"imu_rate_hz": args.rate},
    )
    settings = ReportSettings(
        min_autocorr_times=args.tau, predictive=args.predictive, seed=args.seed
    )
    rows = []
    for i, (draw, record, truth) in enumerate(launches):
        if draw in done:
            rows.append(done[draw])
            continue
        row = {
            "draw": draw,
            "seed": args.seed,
            "onsets": list(onsets),
            "rate_hz": args.rate,
            "onset": truth.config["soil_onset"],
            **run_one(record, truth, settings),
        }
        with rows_path.open("a") as handle:
            handle.write(json.dumps(row) + "\n")
        rows.append(row)
        hits = " ".join(
            f"{k.split('_')[1]}:{int(bool(row[k]['in68']))}{int(bool(row[k]['in95']))}"
            for k in QUANTITIES
        )
        print(f"launch {i + 1}/{len(launches)} ({row['seconds']:.0f} s) {hits}", flush=True)
    summary = summarise(rows)
    (OUT / "posterior_calibration.json").write_text(json.dumps(summary, indent=2) + "\n")
    text = markdown(summary)
    (OUT / "posterior_calibration.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
