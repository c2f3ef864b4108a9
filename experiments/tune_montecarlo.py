"""Monte Carlo: the tuned filters against hand-set noise levels on simulated launches.

Run from the repository root (about 40 s per launch on the 2-core machine)::

    PYTHONPATH=. python experiments/tune_montecarlo.py [--n 12] [--seed 0]

For each launch (:func:`jaxins.simulate.sample_launch_config`, 60 s at 100 Hz; the sensor from
:func:`jaxins.simulate.sample_sensor_config` with wider noise ranges than its defaults: gyro
0.3 to 3 °/√h, accelerometer 0.0003 to 0.0015 g/√Hz, and a depth gauge of 0.3 to 3 m), the
launch is reconstructed by :func:`jaxins.reconstruct.reconstruct` (10-state attitude block and
translation block, both RTS-smoothed) three times:

* ``builder``: the declared default noise levels (:mod:`jaxins.noise_levels`: gyro
  0.5 °/√h, accelerometer 0.0006 g/√Hz, gauge 1.6 m, ZUPT 0.01 m/s, the bias walks), as the
  paper's filter would be set by hand;
* ``record``: the reconstruction's own defaults (white-noise levels estimated from the
  record's rests, the rest hand-set);
* ``tuned``: the noise levels of :func:`tuning.tune` on the same record (both blocks), passed
  as ``jaxins reconstruct --params`` would pass them.

Errors against the simulator's truth: final inclination (deg) and penetration (m, final depth
minus depth at impact, both of the IMU).  Prints a table per launch and the mean absolute and
RMS errors per setting with the paired change tuned − builder and tuned − record (mean ± its
standard error over the launches); writes ``experiments/out/tune_montecarlo.json`` and
``.md``.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import numpy as np

import jaxins
from jaxins import noise_levels as nl
from jaxins import reconstruct as rec_mod
from jaxins import simulate as sim
from tuning import TuneSettings, tune

jaxins.enable_float64()

ROOT = Path(__file__).resolve().parents[1]
G0 = 9.80665

#: the declared default noise levels (:mod:`jaxins.noise_levels`): the hand-set filter
DEFAULTS = nl.levels_to_mapping(nl.default_levels())


def draw(i: int, seed: int):
    rng = np.random.default_rng([seed, i])
    for attempt in range(5):
        launch = sim.sample_launch_config(rng)
        sensor = sim.sample_sensor_config(
            rng,
            gyro_arw_range_deg_sqrt_h=(0.3, 3.0),
            accel_vrw_range_g_sqrt_hz=(0.0003, 0.0015),
            depth_noise_m=float(rng.uniform(0.3, 3.0)),
        )
        try:
            record, truth = sim.simulate_launch(seed * 1000 + i * 10 + attempt, launch, sensor)
        except ValueError:
            continue
        if math.isfinite(truth.stop_time):
            return record, truth
    raise RuntimeError(f"launch {i} could not be simulated")


def errors(recon, truth) -> dict[str, float]:
    v = recon.values
    incl = v["final_inclination_deg"]
    pen = v["penetration_m"]
    return {
        "inclination_error_deg": math.nan if incl is None else incl - truth.final_inclination_deg,
        "penetration_error_m": math.nan if pen is None else pen - truth.penetration_m,
    }


def _stats(x: np.ndarray) -> dict[str, float]:
    x = x[np.isfinite(x)]
    return {
        "n": int(x.size),
        "mean_abs": float(np.mean(np.abs(x))),
        "rms": float(np.sqrt(np.mean(x * x))),
        "median_abs": float(np.median(np.abs(x))),
    }


def _paired(a: np.ndarray, b: np.ndarray) -> dict[str, float]:
    """Change in absolute error a - b, mean and its standard error."""
    d = np.abs(a) - np.abs(b)
    d = d[np.isfinite(d)]
    return {"mean": float(d.mean()), "stderr": float(d.std(ddof=1) / math.sqrt(d.size))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=12, help="number of launches")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "tune_montecarlo"))
    args = parser.parse_args()
    out = Path(args.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    rows = []
    settings = {
        "builder": rec_mod.ReconstructSettings(
            attitude=DEFAULTS["attitude"], translation=DEFAULTS["translation"]
        ),
        "record": rec_mod.ReconstructSettings(),
    }
    t_start = time.perf_counter()
    for i in range(args.n):
        record, truth = draw(i, args.seed)
        t0 = time.perf_counter()
        result = tune(record, TuneSettings(block="both"))
        tune_s = time.perf_counter() - t0
        tuned = rec_mod.ReconstructSettings(
            attitude=result.attitude.file_values(),
            translation=result.translation.file_values(),
        )
        row = {
            "launch": i,
            "truth": {
                "final_inclination_deg": truth.final_inclination_deg,
                "penetration_m": truth.penetration_m,
                "gyro_arw": truth.gyro_arw,
                "accel_vrw": truth.accel_vrw,
                "depth_sigma": truth.depth_sigma,
                "accel_sigma": truth.accel_sigma,
            },
            "tuned_values": {
                f.block: {"values": f.values, "stderr_log": f.stderr_u, "agree": f.agree}
                for f in result.fits
            },
            "starts_agree": result.attitude.agree and result.translation.agree,
            "tune_seconds": tune_s,
        }
        for name, s in (*settings.items(), ("tuned", tuned)):
            row[name] = errors(rec_mod.reconstruct(record, s), truth)
        rows.append(row)
        print(
            f"launch {i:2d}: tilt {truth.final_inclination_deg:4.2f} deg, pen "
            f"{truth.penetration_m:5.1f} m | incl err builder "
            f"{row['builder']['inclination_error_deg']:+.3f} record "
            f"{row['record']['inclination_error_deg']:+.3f} tuned "
            f"{row['tuned']['inclination_error_deg']:+.3f} deg | pen err builder "
            f"{row['builder']['penetration_error_m']:+.3f} record "
            f"{row['record']['penetration_error_m']:+.3f} tuned "
            f"{row['tuned']['penetration_error_m']:+.3f} m | tune {tune_s:.0f} s",
            flush=True,
        )
        with open(out.with_suffix(".json"), "w", encoding="utf-8") as handle:
            json.dump({"rows": rows}, handle, indent=2)
    summary: dict = {"launches": len(rows), "seconds": time.perf_counter() - t_start}
    lines = [
        f"Monte Carlo of {len(rows)} simulated launches (seed {args.seed}): absolute errors",
        "",
        "| setting | inclination mean abs (deg) | inclination RMS (deg) "
        "| penetration mean abs (m) | penetration RMS (m) |",
        "|---|---|---|---|---|",
    ]
    for name in ("builder", "record", "tuned"):
        inc = np.array([r[name]["inclination_error_deg"] for r in rows])
        pen = np.array([r[name]["penetration_error_m"] for r in rows])
        summary[name] = {"inclination": _stats(inc), "penetration": _stats(pen)}
        s = summary[name]
        lines.append(
            f"| {name} | {s['inclination']['mean_abs']:.4f} | {s['inclination']['rms']:.4f} "
            f"| {s['penetration']['mean_abs']:.3f} | {s['penetration']['rms']:.3f} |"
        )
    lines.append("")
    for other in ("builder", "record"):
        for key, unit in (("inclination_error_deg", "deg"), ("penetration_error_m", "m")):
            a = np.array([r["tuned"][key] for r in rows])
            b = np.array([r[other][key] for r in rows])
            p = _paired(a, b)
            summary[f"tuned_minus_{other}_{key}"] = p
            lines.append(
                f"- |error| tuned − {other}, {key.split('_')[0]}: {p['mean']:+.4f} ± "
                f"{p['stderr']:.4f} {unit} (mean ± standard error over the launches)"
            )
    # the identified white-noise levels against the truth: ratio and Laplace coverage
    lines.append("")
    lines.append(
        "| tuned level | truth | median tuned/truth | max abs ln ratio | truth within 2 se |"
    )
    lines.append("|---|---|---|---|---|")
    for block, label, key in (
        ("attitude", "accel_sigma", "accel_sigma"),
        ("translation", "accel_noise_density", "accel_vrw"),
        ("translation", "depth_sigma", "depth_sigma"),
    ):
        ratio = np.array(
            [r["tuned_values"][block]["values"][label] / r["truth"][key] for r in rows]
        )
        se = np.array([r["tuned_values"][block]["stderr_log"][label] for r in rows])
        z = np.abs(np.log(ratio)) / se
        summary[f"{block}.{label}"] = {
            "median_ratio": float(np.median(ratio)),
            "max_abs_log_ratio": float(np.max(np.abs(np.log(ratio)))),
            "within_2se": float(np.mean(z < 2.0)),
        }
        q = summary[f"{block}.{label}"]
        lines.append(
            f"| {block}.{label} | {key} | {q['median_ratio']:.3f} | "
            f"{q['max_abs_log_ratio']:.3f} | {q['within_2se']:.0%} |"
        )
    lines.append("")
    agree = sum(r["starts_agree"] for r in rows)
    lines.append(f"- tuning: starts agreed on {agree} of {len(rows)} launches; median "
                 f"{np.median([r['tune_seconds'] for r in rows]):.0f} s per launch")  # fmt: skip
    text = "\n".join(lines)
    print("\n" + text)
    with open(out.with_suffix(".json"), "w", encoding="utf-8") as handle:
        json.dump({"rows": rows, "summary": summary}, handle, indent=2)
    out.with_suffix(".md").write_text(text + "\n", encoding="utf-8")


if __name__ == "__main__":
    main()
