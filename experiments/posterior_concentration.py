"""The posterior of the noise levels concentrates around the truth as the record grows.

Run from the repository root (about 20 minutes on the 2-core machine)::

    PYTHONPATH=. python experiments/posterior_concentration.py

One simulated sensor (:class:`jaxins.simulate.SensorConfig` at 50 Hz, gauge σ 0.8 m) records
the same launch (release at 8 s) in records of 30, 60, 120 and 240 s: the rest after the
stop grows.  For each, both blocks are tuned (:func:`tuning.tune`) and their posteriors
sampled with emcee (:func:`tuning.report.sample_block`, 32 walkers, 50 autocorrelation
times).  For the white-noise levels the simulator knows (gyro noise density, accelerometer
σ per sample, accelerometer noise density, gauge σ) it prints the posterior median over the
truth and the posterior standard deviation of the natural log, which should shrink about as
``1/√(samples at rest)`` while the truth stays inside the intervals.  Writes
``experiments/out/posterior_concentration.json`` and ``.md``.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

import jaxins
from jaxins import simulate as sim
from tuning import TuneSettings, tune
from tuning.report import ReportSettings, sample_block

jaxins.enable_float64()

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "experiments" / "out"
# tuning label -> truth attribute (SI)
KNOWN = {
    ("attitude", "gyro_noise_density"): "gyro_arw",
    ("attitude", "accel_sigma"): "accel_sigma",
    ("translation", "accel_noise_density"): "accel_vrw",
    ("translation", "depth_sigma"): "depth_sigma",
}


def main() -> None:
    sensor = sim.SensorConfig(imu_rate_hz=50.0, depth_noise_m=0.8)
    settings = ReportSettings()
    rows = []
    for duration in (30.0, 60.0, 120.0, 240.0):
        record, truth = sim.simulate_launch(
            21, sim.LaunchConfig(duration_s=duration, release_time_s=8.0), sensor
        )
        result = tune(record, TuneSettings(block="both"))
        row = {"duration_s": duration, "rest_samples": result.rest_samples, "levels": {}}
        for name, fit in (("attitude", result.attitude), ("translation", result.translation)):
            block = sample_block(name, result.problems[name], fit.u, fit.covariance, settings, None)
            samples = block.posterior.samples
            for j, label in enumerate(block.labels):
                key = (name, label)
                if key not in KNOWN:
                    continue
                true = float(getattr(truth, KNOWN[key]))
                s = samples[:, j]
                lo95, lo68, median, hi68, hi95 = np.quantile(s, [0.025, 0.16, 0.5, 0.84, 0.975])
                row["levels"][f"{name}.{label}"] = {
                    "truth": true,
                    "median_over_truth": math.exp(median) / true,
                    "sd_ln": float(s.std()),
                    "in68": bool(lo68 <= math.log(true) <= hi68),
                    "in95": bool(lo95 <= math.log(true) <= hi95),
                    "chain_in_tau": float(block.posterior.chain_in_tau),
                }
        rows.append(row)
        print(json.dumps(row), flush=True)
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "posterior_concentration.json").write_text(json.dumps(rows, indent=2) + "\n")
    labels = list(rows[0]["levels"])
    lines = [
        "| record (s) | rest samples | "
        + " | ".join(f"{label}: median/truth, sd(ln)" for label in labels)
        + " |",
        "|---" * (2 + len(labels)) + "|",
    ]
    for row in rows:
        cells = []
        for label in labels:
            e = row["levels"][label]
            mark = "" if e["in95"] else " (truth outside 95 %)"
            cells.append(f"{e['median_over_truth']:.3f}, {e['sd_ln']:.4f}{mark}")
        lines.append(
            f"| {row['duration_s']:.0f} | {row['rest_samples']} | " + " | ".join(cells) + " |"
        )
    text = "\n".join(lines) + "\n"
    (OUT / "posterior_concentration.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
