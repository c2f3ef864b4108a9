"""An IMU whose clock runs off its nominal rate, stamped by a logger that writes t = k / rate.

    PYTHONPATH=. python experiments/clock_rate.py                       # 16 launches
    PYTHONPATH=. python experiments/clock_rate.py --n 40 --errors 0,0.002,0.005,0.01,-0.02

A MEMS part's internal oscillator is within 1-2 % of its nominal output rate.  A logger that
writes each stamp as the sample's index over the nominal rate keeps that error: every
interval of the record is ``1 + e`` times the true one.  Draws launches at 100 and 200 Hz
(:func:`jaxins.montecarlo.draw_launches`), stretches each record's stamps by ``1 + e`` for
each error ``e`` of ``--errors``, reconstructs them batched and prints the mean error, p95
|error|, the fraction within 2σ and the z RMS of the final depth, the penetration, the
impact speed and the final inclination.  Nothing in the record tells this error apart: the
depth gauge sees the true depth, the inertial path a fall ``(1 + e)²`` times as long, which
an accelerometer bias of a few mg also gives.  See the README's "An IMU clock off its
nominal rate".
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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=16, help="launches")
    parser.add_argument("--seed", type=int, default=95)
    parser.add_argument(
        "--errors", default="0,0.005,0.01,-0.02", help="clock rate errors e, comma-separated"
    )
    args = parser.parse_args(argv)
    draws = mc.draw_launches(
        args.n, seed=args.seed, sensor_options={"imu_rates_hz": (100.0, 200.0)}
    )
    settings = rc.ReconstructSettings()
    print(f"{args.n} launches, seed {args.seed}, 100 and 200 Hz")
    print("| clock error | " + " | ".join(KEYS) + " |")
    print("|---|" + "---|" * len(KEYS))
    for error in (float(e) for e in args.errors.split(",")):
        stretched = [(d, dataclasses.replace(r, t=r.t * (1.0 + error)), tr) for d, r, tr in draws]
        result, _ = mc.reconstruct_draws(stretched, settings)
        cells = []
        for key in KEYS:
            st = result.statistics[key]
            cells.append(
                f"{st['mean']:+.3f} \\| {st['p95_abs']:.3f} \\| "
                f"{100 * st['within_2sigma']:.0f} % \\| {result.z_rms(key):.2f}"
            )
        print(f"| {100 * error:+.1f} % | " + " | ".join(cells) + " |", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
