"""Monte Carlo accuracy of ``jaxins reconstruct`` against the issue's targets.

Draws N randomised launches with the default ranges (a lab-calibrated unit: accelerometer
bias up to 5 mg and gyro bias up to 0.5 °/s per axis, white noise 0.3-0.7 °/√h and
0.0004-0.0008 g/√Hz, 60 s records released at 20 s), reconstructs every launch batched
(``jax.vmap``) with

* ``10-state``: the default (attitude block with accelerometer biases, RTS on both blocks),
* ``7-state``: the paper's attitude block (no accelerometer-bias states), smoothed,
* ``filtered``: the default model, forward filters only,
* ``gravity-in-motion``: the default, but gravity also read during the launch where the gate
  ``| |f| - g | < 0.3 m/s²`` allows,

and writes to ``--out`` (default ``experiments/out/montecarlo``): ``table.md`` (statistics of
each variant, the targets, the tilt floor), ``results.json``, ``launches_<variant>.csv``,
``errors.png`` (normalised errors and |error| distributions of the default) and
``tilt_floor.png``.

The tilt floor: at rest a horizontal accelerometer bias ``b_h`` reads as a tilt of
``|b_h| / g`` rad (about 0.057° per mg).  For each launch the floor the 7-state block cannot
see through is the component of the body-frame horizontal bias, rotated to the navigation
frame at the final attitude, along the tilt direction; the table compares the 7-state and
10-state errors with it.

Run: ``PYTHONPATH=. python experiments/montecarlo_accuracy.py --n 100`` (about 5 minutes on
two CPU cores).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from pathlib import Path

import numpy as np

import jaxins
from jaxins import montecarlo as mc
from jaxins import quaternion as quat
from jaxins import reconstruct as rc

jaxins.enable_float64()

REPO = Path(__file__).resolve().parents[1]
G = 9.80665
VARIANTS = {
    "10-state": rc.ReconstructSettings(),
    "7-state": rc.ReconstructSettings(accel_bias_states=False, subtract_accel_bias=False),
    "filtered": rc.ReconstructSettings(smoothed=False),
    "gravity-in-motion": rc.ReconstructSettings(gravity_in_motion=True),
}


def tilt_floor_deg(truth) -> float:
    """Signed apparent extra inclination (deg) that the accelerometer bias makes at the final
    rest: minus the bias in the navigation frame along the horizontal direction of the
    tilt, over g."""
    q = truth.q[-1]
    b_n = np.asarray(quat.rotate(q, truth.accel_bias))
    u = np.asarray(quat.rotate(q, quat.long_axis_matrix(truth.long_axis)[:, 2]))
    horizontal = u[:2] / max(np.linalg.norm(u[:2]), 1e-12)
    # f = g R^T e_z + b: the measured "up" leans towards +b_h, so the long axis seems to
    # lean away from it (small angles)
    return -math.degrees(float(b_n[:2] @ horizontal) / truth.g)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--n", type=int, default=100, help="launches (>= 50 for the targets)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--batch-size", type=int, default=10)
    parser.add_argument("--out", default=str(REPO / "experiments" / "out" / "montecarlo"))
    parser.add_argument("--variants", nargs="*", default=list(VARIANTS), choices=list(VARIANTS))
    args = parser.parse_args(argv)
    os.makedirs(args.out, exist_ok=True)

    def say(message: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)

    clock = time.perf_counter()
    draws = mc.draw_launches(args.n, seed=args.seed, progress=say)
    t_sim = time.perf_counter() - clock
    results = {}
    for name in args.variants:
        settings = VARIANTS[name]
        say(f"variant {name}")
        clock = time.perf_counter()
        prepared = [rc.prepare(record, settings) for _, record, _ in draws]
        summaries = mc.reconstruct_batch(prepared, batch_size=args.batch_size, progress=say)
        elapsed = time.perf_counter() - clock
        results[name] = mc.summarise(
            draws, prepared, summaries, settings, {"simulate": t_sim, "reconstruct": elapsed}
        )
        mc.write_launches(os.path.join(args.out, f"launches_{name}.csv"), results[name])

    floor = np.array([tilt_floor_deg(truth) for _, _, truth in draws])
    lines = [
        f"# Monte Carlo accuracy of jaxins reconstruct ({args.n} launches, seed {args.seed})",
        "",
        "Default ranges of `jaxins.simulate.sample_launch_config` / `sample_sensor_config` "
        "(accelerometer bias ≤ 5 mg, gyro bias ≤ 0.5 °/s per axis), 60 s records at 100 Hz, "
        "depth gauge 1.6 m at 10 Hz.  |e|: absolute error; in kσ: fraction of launches "
        "with |e| ≤ k × the reported σ.",
        "",
        "| variant | quantity | median abs(e) | p95 abs(e) | mean e | in 1σ | in 2σ |",
        "|---|---|---|---|---|---|---|",
    ]
    keys = (
        "final_inclination_deg",
        "final_depth_m",
        "penetration_m",
        "impact_depth_m",
        "impact_speed_m_s",
        "peak_deceleration_g",
        "tilt_azimuth_deg",
        "impact_time_s",
    )

    def f(x, digits=3):
        return "-" if x is None else f"{x:.{digits}g}"

    for name, result in results.items():
        for key in keys:
            st = result.statistics[key]
            lines.append(
                f"| {name} | {key} | {f(st['median_abs'])} | {f(st['p95_abs'])} | "
                f"{f(st['mean'])} | {f(st.get('within_1sigma'), 2)} | "
                f"{f(st.get('within_2sigma'), 2)} |"
            )
    lines += ["", "## Targets (default variant)", ""]
    rep = mc.report(results.get("10-state", next(iter(results.values()))))
    for key, t in rep["targets"].items():
        lines.append(
            f"- {key}: p95 |e| = {f(t['p95_abs'])} (target ≤ {t['p95_target']:g}: "
            f"{'met' if t['p95_met'] else 'NOT met'}); 2σ coverage "
            f"{100 * (t['within_2sigma'] or 0):.1f} % (target 90-98 %: "
            f"{'met' if t['within_2sigma_met'] else 'NOT met'})"
        )
    floor_stats = {}
    if "7-state" in results and "10-state" in results:
        e7 = results["7-state"].errors("final_inclination_deg")
        e10 = results["10-state"].errors("final_inclination_deg")
        rms = {k: float(np.sqrt(np.nanmean(v**2))) for k, v in
               (("floor", floor), ("7-state", e7), ("10-state", e10))}  # fmt: skip
        corr7 = float(np.corrcoef(floor, e7)[0, 1])
        corr10 = float(np.corrcoef(floor, e10)[0, 1])
        # the part of the 7-state error explained by the floor, and what is left of it
        slope7 = float(np.sum(floor * e7) / np.sum(floor * floor))
        slope10 = float(np.sum(floor * e10) / np.sum(floor * floor))
        floor_stats = dict(
            rms_deg=rms, corr_7=corr7, corr_10=corr10, slope_7=slope7, slope_10=slope10
        )
        lines += [
            "",
            "## Tilt floor from the horizontal accelerometer bias",
            "",
            f"- predicted floor (bias along the tilt direction at the final rest / g): RMS "
            f"{rms['floor']:.3f}°",
            f"- 7-state error: RMS {rms['7-state']:.3f}°, correlation with the floor "
            f"{corr7:.2f}, regression slope on it {slope7:.2f}",
            f"- 10-state error: RMS {rms['10-state']:.3f}°, correlation {corr10:.2f}, slope "
            f"{slope10:.2f}: the smoother removes {100 * (1 - slope10 / slope7):.0f} % of the "
            f"floor's share of the error (RMS {rms['7-state']:.3f}° → {rms['10-state']:.3f}°)",
        ]
        from matplotlib.backends.backend_agg import FigureCanvasAgg
        from matplotlib.figure import Figure

        fig = Figure(figsize=(6, 4.5), layout="tight")
        ax = fig.subplots()
        ax.plot(floor, e7, "o", ms=4, label="7-state (paper) smoothed")
        ax.plot(floor, e10, "s", ms=4, label="10-state smoothed (default)")
        lim = max(np.nanmax(np.abs(floor)), 0.05) * 1.1
        ax.plot([-lim, lim], [-lim, lim], "k:", lw=1, label="error = floor")
        ax.set_xlabel("tilt floor from horizontal accelerometer bias (°)")
        ax.set_ylabel("final inclination error (°)")
        ax.legend(fontsize=8)
        ax.grid(alpha=0.3)
        FigureCanvasAgg(fig)
        fig.savefig(os.path.join(args.out, "tilt_floor.png"), dpi=110)
    timing_stats = {}
    if "10-state" in results:
        r10 = results["10-state"]
        mc.save_error_figure(r10, os.path.join(args.out, "errors.png"))
        # the penetration error against the part the impact time explains: -v (τ̂ - τ)
        e_pen = r10.errors("penetration_m")
        e_tau = r10.errors("impact_time_s")
        from_timing = -r10.truth["impact_speed_m_s"] * e_tau
        rest = e_pen - from_timing
        z = e_pen / r10.sigma["penetration_m"]
        zc = (e_pen - np.nanmean(e_pen)) / r10.sigma["penetration_m"]
        timing_stats = dict(
            impact_time_error_mean_s=float(np.nanmean(e_tau)),
            impact_time_error_std_s=float(np.nanstd(e_tau)),
            corr_penetration_timing=float(np.corrcoef(e_pen, from_timing)[0, 1]),
            penetration_error_mean_m=float(np.nanmean(e_pen)),
            penetration_rest_mean_m=float(np.nanmean(rest)),
            penetration_rest_std_m=float(np.nanstd(rest)),
            std_z=float(np.nanstd(z)),
            centred_within_2sigma=float(np.nanmean(np.abs(zc) <= 2)),
        )
        t = timing_stats
        lines += [
            "",
            "## What limits the penetration (10-state)",
            "",
            f"- impact-time error: mean {1e3 * t['impact_time_error_mean_s']:+.2f} ms, std "
            f"{1e3 * t['impact_time_error_std_s']:.2f} ms; the penetration error correlates "
            f"{t['corr_penetration_timing']:.2f} with -v_impact × (impact-time error)",
            f"- penetration error: mean {t['penetration_error_mean_m']:+.4f} m; with the "
            f"impact-time part removed: mean {t['penetration_rest_mean_m']:+.4f} m, std "
            f"{t['penetration_rest_std_m']:.4f} m",
            f"- e/σ: std {t['std_z']:.2f}; around the mean error the 2σ intervals hold "
            f"{100 * t['centred_within_2sigma']:.1f} % of the launches",
        ]
    timing = {name: r.timing for name, r in results.items()}
    lines += ["", "## Timing (s, this machine)", ""]
    for name, tm in timing.items():
        lines.append(
            f"- {name}: reconstruct {tm['reconstruct']:.1f} s for {args.n} launches "
            f"(batched, compilation included); simulation {tm['simulate']:.1f} s"
        )
    text = "\n".join(lines) + "\n"
    Path(args.out, "table.md").write_text(text, encoding="utf-8")
    payload = {
        "n": args.n,
        "seed": args.seed,
        "variants": {name: mc.report(r) for name, r in results.items()},
        "tilt_floor": floor_stats,
        "penetration_timing": timing_stats,
    }
    Path(args.out, "results.json").write_text(
        json.dumps(payload, indent=2, default=lambda x: None) + "\n", encoding="utf-8"
    )
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
