"""How often the physical consistency checks refuse a genuine launch, and catch a mistake.

    PYTHONPATH=. python experiments/consistency_checks.py            # 120 launches
    PYTHONPATH=. python experiments/consistency_checks.py --n 40 --accel-vrw 0.001,0.002 \
        --accel-bias-max 10 --gyro-bias-max 1                        # a noisier sensor

Simulates launches over the soil-force onsets and IMU rates of 50 to 250 Hz
(:func:`jaxins.montecarlo.draw_launches`), and runs :func:`jaxins.consistency.check_launch`
on each record as it is and with one mistake a user makes: the gyro in °/s (read as rad/s),
in rad/s read as °/s, or 8 times too small or large (a full-scale range setting mistaken),
the depth negated, in feet, or in km (a pressure in kPa read as Pa), the time stamps in ms,
an IMU mounted with its x axis along the pile read with the default long axis z, and an
accelerometer that reads acceleration instead of specific force (negated).
Prints, per variant and check, how many records fail it (with the binomial standard error),
the largest ratio measured/allowed (below 1: none refused), how many the reader's gyro limit
(40 rad/s) refuses before the checks, how many are refused by one or the other, and how many
pass with the gravity check's note (within its 5° floor, beyond the sensors' errors).
"""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import replace
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import jaxins  # noqa: E402
from jaxins import consistency as cons  # noqa: E402
from jaxins import events as ev_mod  # noqa: E402
from jaxins import montecarlo as mc  # noqa: E402
from jaxins import simulate as sim  # noqa: E402

jaxins.enable_float64()

G = 9.80665
VARIANTS = {
    "genuine": lambda r: r,
    "gyro in deg/s": lambda r: replace(r, gyro=np.degrees(r.gyro)),
    "gyro in rad/s, read as deg/s": lambda r: replace(r, gyro=np.radians(r.gyro)),
    "gyro 8 times too small (full-scale range)": lambda r: replace(r, gyro=r.gyro / 8.0),
    "gyro 8 times too large": lambda r: replace(r, gyro=r.gyro * 8.0),
    "depth negated": lambda r: replace(r, depth=-r.depth),
    "depth in feet": lambda r: replace(r, depth=r.depth / 0.3048),
    "pressure kPa as Pa": lambda r: replace(r, depth=r.depth / 1000.0),
    "stamps in ms": lambda r: replace(r, t=r.t * 1000.0),
    # body x along the pile, read with the default long axis z
    "mounted along x, read along z": lambda r: replace(
        r, gyro=r.gyro[:, [2, 0, 1]], accel=r.accel[:, [2, 0, 1]]
    ),
    "accelerometer negated": lambda r: replace(r, accel=-r.accel),
}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=120, help="launches")
    parser.add_argument("--seed", type=int, default=5)
    parser.add_argument("--accel-vrw", default="0.0004,0.0008", help="g/√Hz range")
    parser.add_argument("--accel-bias-max", type=float, default=5.0, help="mg per axis")
    parser.add_argument("--gyro-bias-max", type=float, default=0.5, help="°/s per axis")
    args = parser.parse_args(argv)
    vrw = tuple(float(v) for v in args.accel_vrw.split(","))
    launches = mc.draw_launches(
        args.n,
        seed=args.seed,
        launch_options={"soil_onsets": sim.SOIL_ONSETS},
        sensor_options={
            "imu_rates_hz": (50.0, 100.0, 200.0, 250.0),
            "accel_vrw_range_g_sqrt_hz": vrw,
            "accel_bias_max_mg": args.accel_bias_max,
            "gyro_bias_max_deg_s": args.gyro_bias_max,
        },
        progress=lambda m: print(m, file=sys.stderr),
    )
    checks = (cons.MOUNTING, cons.GRAVITY, cons.DEPTH, cons.SPEED)
    print(f"{args.n} launches, seed {args.seed}; failures per check (± binomial se)")
    print(
        f"| variant | any check | {' | '.join(checks)} | worst measured/allowed "
        "| reader's gyro limit | refused in all | passed with a gravity note |"
    )
    print("|---|---|" + "---|" * len(checks) + "---|---|---|---|")
    for name, corrupt in VARIANTS.items():
        fails = {c: 0 for c in checks}
        ran = {c: 0 for c in checks}
        any_fail, worst, reader, refused, doubted = 0, 0.0, 0, 0, 0
        for _draw, record, _truth in launches:
            r = corrupt(record)
            # the reader refuses a gyro over 40 rad/s on at least max(3, 0.1 %) samples
            over = int((np.abs(r.gyro) > 40.0).any(axis=1).sum()) >= max(3, 1e-3 * r.n)
            reader += over
            ev = ev_mod.detect_events(r.t, r.gyro, r.accel, long_axis="z", g=G)
            findings = cons.check_launch(r, ev, g=G, long_axis="z")
            for f in findings:
                ran[f.check] += 1
                fails[f.check] += not f.passed
                worst = max(worst, f.measured / f.allowed)
            failed = any(not f.passed for f in findings)
            any_fail += failed
            refused += failed or over
            doubted += not (failed or over) and any(f.doubt for f in findings)
        n = len(launches)

        def cell(k: int, m: int) -> str:
            if m == 0:
                return "-"
            p = k / m
            return f"{k}/{m} ({100 * p:.0f} ± {100 * math.sqrt(max(p * (1 - p), 1 / m) / m):.0f} %)"

        cells = " | ".join(cell(fails[c], ran[c]) for c in checks)
        print(
            f"| {name} | {cell(any_fail, n)} | {cells} | {worst:.3g} | {cell(reader, n)} "
            f"| {cell(refused, n)} | {cell(doubted, n)} |"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
