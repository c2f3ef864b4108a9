"""Penetration and impact speed over the family of soil-force onsets and IMU rates.

    PYTHONPATH=. python experiments/penetration_onsets.py            # 208 launches
    PYTHONPATH=. python experiments/penetration_onsets.py --n 40 --out DIR
    PYTHONPATH=. python experiments/penetration_onsets.py --accel-vrw 0.001,0.002 \
        --accel-bias-max 10                                          # a noisier sensor

Draws launches with the onset of the soil's force uniform over
:data:`jaxins.simulate.SOIL_ONSETS` (step, ramp, step_ramp, cone) and the IMU rate uniform
over 50, 100, 200 and 250 Hz, accelerometer bias up to 5 mg per axis
(:func:`jaxins.montecarlo.run_montecarlo`), and prints per onset and per rate the mean and
95th percentile of the penetration error and the fraction within the reported 2σ with its
binomial standard error, the same for the impact speed, final inclination and final depth,
and the RMS of the z-scores ``error / σ`` of the penetration and the impact speed (1 when
the σ is honest).  ``--accel-vrw``, ``--accel-bias-max``, ``--scale-error-max`` and
``--misalignment-max`` choose the sensor family (residual calibration errors: off by
default); ``--accel-scale-noise`` the translation block's allowance for them.
Writes ``penetration_onsets.json`` and ``launches.csv`` to ``--out``
(default ``experiments/out/penetration_onsets``).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


import jaxins  # noqa: E402
from jaxins import montecarlo as mc  # noqa: E402
from jaxins import reconstruct as rc  # noqa: E402
from jaxins import simulate as sim  # noqa: E402
from jaxins._json import json_ready  # noqa: E402

jaxins.enable_float64()

RATES = (50.0, 100.0, 200.0, 250.0)


def _cell(st: dict) -> str:
    if st["mean"] is None:
        return "-"
    w2, se = st.get("within_2sigma"), st.get("within_2sigma_se")
    cover = "-" if w2 is None else f"{100 * w2:.0f} ± {100 * se:.0f}"
    return f"{st['mean']:+.3f} | {st['p95_abs']:.3f} | {cover}"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=208, help="launches")
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "penetration_onsets"))
    parser.add_argument(
        "--accel-vrw", default="0.0004,0.0008", metavar="LO,HI", help="accelerometer noise, g/√Hz"
    )
    parser.add_argument("--accel-bias-max", type=float, default=5.0, metavar="MG")
    parser.add_argument(
        "--scale-error-max", type=float, default=0.0, metavar="FRACTION",
        help="scale-factor errors of both triads, uniform in ±this (default 0)",
    )  # fmt: skip
    parser.add_argument(
        "--misalignment-max", type=float, default=0.0, metavar="MRAD",
        help="axis misalignments of both triads, uniform in ±this (default 0)",
    )  # fmt: skip
    parser.add_argument(
        "--accel-scale-noise", type=float, default=None, metavar="SQRT_S",
        help="the translation block's allowance k (default: jaxins reconstruct's)",
    )  # fmt: skip
    args = parser.parse_args(argv)
    vrw = tuple(float(v) for v in args.accel_vrw.split(","))
    translation = (
        {} if args.accel_scale_noise is None else {"accel_scale_noise": args.accel_scale_noise}
    )
    clock = time.perf_counter()
    result = mc.run_montecarlo(
        args.n,
        seed=args.seed,
        settings=rc.ReconstructSettings(translation=translation),
        launch_options={"soil_onsets": sim.SOIL_ONSETS},
        sensor_options={
            "imu_rates_hz": RATES,
            "accel_bias_max_mg": args.accel_bias_max,
            "accel_vrw_range_g_sqrt_hz": vrw,
            "scale_error_max": args.scale_error_max,
            "misalignment_max_rad": args.misalignment_max * 1e-3,
        },
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    seconds = time.perf_counter() - clock
    os.makedirs(args.out, exist_ok=True)
    mc.write_launches(os.path.join(args.out, "launches.csv"), result)
    doc = {
        "n": args.n,
        "seed": args.seed,
        "seconds": seconds,
        "accel_vrw_g_sqrt_hz": list(vrw),
        "accel_bias_max_mg": args.accel_bias_max,
        "scale_error_max": args.scale_error_max,
        "misalignment_max_mrad": args.misalignment_max,
        "accel_scale_noise": args.accel_scale_noise,
        "statistics": result.statistics,
        "by_onset": result.grouped("onset"),
        "by_rate_hz": result.grouped("rate_hz"),
    }
    with open(os.path.join(args.out, "penetration_onsets.json"), "w", encoding="utf-8") as fh:
        json.dump(json_ready(doc), fh, indent=2, allow_nan=False)
    keys = ("penetration_m", "impact_speed_m_s", "final_inclination_deg", "final_depth_m")
    print(f"{args.n} launches, seed {args.seed}, {seconds:.0f} s")
    print("cells: mean error | p95 |error| | % within 2σ ± binomial SE (units: m, m/s, deg, m)")
    print("| group | n | " + " | ".join(keys) + " |")
    for by in ("onset", "rate_hz"):
        for label, group in result.grouped(by).items():
            n = group["penetration_m"]["n"]
            print(f"| {label} | {n} | " + " | ".join(_cell(group[k]) for k in keys) + " |")
    print("z RMS (error / σ) of penetration | impact speed:")
    for labels in (result.onset, result.rate_hz):
        for label in sorted(set(labels.tolist()), key=str):
            mask = labels == label
            zs = [result.z_rms(k, mask) for k in ("penetration_m", "impact_speed_m_s")]
            print(f"  {label}: {zs[0]:.2f} | {zs[1]:.2f}")
    zs = [result.z_rms(k) for k in ("penetration_m", "impact_speed_m_s")]
    print(f"  all: {zs[0]:.2f} | {zs[1]:.2f}")
    print(f"| all | {args.n} | " + " | ".join(_cell(result.statistics[k]) for k in keys) + " |")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
