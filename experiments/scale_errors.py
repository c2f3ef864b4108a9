"""The scale errors a launch record cannot tell apart: an IMU clock off its nominal rate, a
depth gauge off its scale, an accelerometer off its scale.

    PYTHONPATH=. python experiments/scale_errors.py                     # 24 launches, all three
    PYTHONPATH=. python experiments/scale_errors.py --n 40 --errors 0,0.005,0.01 --gauge-errors "" \
        --accel-errors ""
    PYTHONPATH=. python experiments/scale_errors.py --errors 0 --accel-errors "" \
        --gauge-errors 0.003,-0.003,0.005 --gauge-scale-sigma 0.003   # the scale declared

A MEMS part's internal oscillator is within 1-2 % of its nominal output rate.  A logger that
writes each stamp as the sample's index over the nominal rate keeps that error: every
interval of the record is ``1 + e`` times the true one (``--errors``), and the inertial path
is ``(1 + e)²`` times the true one while the gauge sees the true depth.  A gauge converted
with the wrong water density or gravity reads ``1 + κ`` times the true depth
(``--gauge-errors``), and the inertial path is right.  An accelerometer whose scale is off by
``s`` on every axis (``--accel-errors``; a 1 % error is inside what a bias and local gravity
give at rest) stretches the path by ``1 + s``.  All three give a disagreement between the
gauge's change of depth and the IMU's (the README's "A depth gauge off its scale").  Draws
launches at 50-250 Hz over the four soil onsets (:func:`jaxins.montecarlo.draw_launches`),
applies each error to every record, reconstructs them batched and prints, per error: how
many launches were noted as off their scale, and for the final depth, the penetration, the
impact speed and the final inclination the mean error, p95 |error|, the fraction within 2σ
± its binomial standard error and the z RMS.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))


import jaxins  # noqa: E402
from jaxins import montecarlo as mc  # noqa: E402
from jaxins import reconstruct as rc  # noqa: E402

jaxins.enable_float64()

KEYS = ("final_depth_m", "penetration_m", "impact_speed_m_s", "final_inclination_deg")
RATES_HZ = (50.0, 100.0, 200.0, 250.0)


def _errors(text: str) -> list[float]:
    return [float(e) for e in text.split(",") if e.strip()]


def _row(label: str, draws: list, settings: rc.ReconstructSettings) -> str:
    result, _ = mc.reconstruct_draws(draws, settings)
    noted = sum(any("record cannot tell which" in n for n in notes) for notes in result.notes)
    cells = " | ".join(mc.markdown_cell(result.statistics[key]) for key in KEYS)
    return f"| {label} | {noted} of {len(draws)} | {cells} |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=24, help="launches")
    parser.add_argument("--seed", type=int, default=95)
    parser.add_argument(
        "--errors", default="0,0.005,0.01,-0.02", help="clock rate errors e, comma-separated"
    )
    parser.add_argument(
        "--gauge-errors", default="0.005,0.02,-0.025", help="gauge scale errors κ, comma-separated"
    )
    parser.add_argument(
        "--accel-errors", default="0.01", help="accelerometer scale errors s, comma-separated"
    )
    parser.add_argument(
        "--gauge-scale-sigma",
        type=float,
        default=0.0,
        help="reconstruct with this gauge scale 1σ declared (jaxins reconstruct's option)",
    )
    args = parser.parse_args(argv)
    draws = mc.draw_launches(args.n, seed=args.seed, sensor_options={"imu_rates_hz": RATES_HZ})
    settings = rc.ReconstructSettings(translation={"gauge_scale_sigma": args.gauge_scale_sigma})
    print(
        f"{args.n} launches, seed {args.seed}, 50-250 Hz, the four onsets, "
        f"--gauge-scale-sigma {args.gauge_scale_sigma:g}"
    )
    print(
        "| error | noted | " + " | ".join(KEYS) + " |\n|---|---|" + "---|" * len(KEYS), flush=True
    )
    for e in _errors(args.errors):
        stretched = [(d, dataclasses.replace(r, t=r.t * (1.0 + e)), tr) for d, r, tr in draws]
        print(_row(f"clock {100 * e:+.2g} %", stretched, settings), flush=True)
    for kappa in _errors(args.gauge_errors):
        scaled = [
            (d, dataclasses.replace(r, depth=r.depth * (1.0 + kappa)), tr) for d, r, tr in draws
        ]
        print(_row(f"gauge {100 * kappa:+.2g} %", scaled, settings), flush=True)
    for scale in _errors(args.accel_errors):
        scaled = [
            (d, dataclasses.replace(r, accel=r.accel * (1.0 + scale)), tr) for d, r, tr in draws
        ]
        print(_row(f"accelerometer {100 * scale:+.2g} %", scaled, settings), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
