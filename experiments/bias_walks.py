"""Simulated launches whose sensor biases wander: the walks read from the rests, or declared.

    PYTHONPATH=. python experiments/bias_walks.py             # 48 launches a world, 10 min
    PYTHONPATH=. python experiments/bias_walks.py --n 96 --seed 71

A MEMS unit's biases are not constant over a launch's minute: they walk, and a temperature
change drifts them.  The final inclination depends on it, because the spin between the rests
is what tells the accelerometer's horizontal bias from the tilt.  Each world draws the same
launches (all four soil onsets, 50/100/200/250 Hz, the default sensor family) with an
accelerometer-bias walk (mg/√s) and a gyro-bias walk (°/s/√s) of the given sizes, and
reconstructs each twice:

* ``record``: the defaults, which read both walks at the rests
  (:func:`jaxins.rest_noise.rest_bias_walk`) where they are larger than the declared ones;
* ``declared``: the declared walks given (``jaxins.noise_levels``: 0.1 mg/√s, 5.7e-4 °/s/√s),
  which is what every reconstruction ran before the rests were read.

Prints, per world and reconstruction, for the final inclination, the final depth, the
penetration and the impact speed: mean error \\| p95 |error| \\| % within 2σ ± the binomial
standard error at 95 % \\| RMS of error/σ; and the final inclination's median σ and the
median walks used.  See the README's "Biases that wander".
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import jaxins  # noqa: E402
from jaxins import montecarlo as mc  # noqa: E402
from jaxins import noise_levels as nl  # noqa: E402
from jaxins import reconstruct as rc  # noqa: E402

jaxins.enable_float64()

KEYS = ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_speed_m_s")
#: (accelerometer-bias walk, mg/√s; gyro-bias walk, °/s/√s)
WORLDS = (
    (0.0, 0.0),
    (0.1, 0.0),
    (0.2, 0.0),
    (0.5, 0.0),
    (1.0, 0.0),
    (0.0, 0.002),
    (0.0, 0.005),
    (0.0, 0.01),
    (0.5, 0.005),
)
_WALKS = nl.NOISE_PROPERTIES
#: the declared walks, given: the rests then raise neither
DECLARED = {
    "attitude": {
        "gyro_bias_walk": _WALKS.attitude.gyro_bias_walk.default,
        "accel_bias_walk": _WALKS.attitude.accel_bias_walk.default,
    },
    "translation": {"accel_bias_walk": _WALKS.translation.accel_bias_walk.default},
}


def row(label: str, result: mc.MonteCarloResult, prepared: list[rc.Prepared]) -> str:
    cells = [mc.markdown_cell(result.statistics[key]) for key in KEYS]
    sigma = float(np.nanmedian(result.sigma["final_inclination_deg"]))
    accel = np.median([p.noise["accel_bias_walk"] for p in prepared])
    gyro = np.median([np.degrees(p.noise["gyro_bias_walk"]) for p in prepared])
    return (
        f"| {label} | " + " | ".join(cells) + f" | {sigma:.3f} | {accel:.2g} m/s²/√s, "
        f"{gyro:.2g} °/s/√s |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=48, help="launches per world")
    parser.add_argument("--seed", type=int, default=70)
    args = parser.parse_args(argv)
    settings = rc.ReconstructSettings()
    declared = dataclasses.replace(settings, **DECLARED)
    print(f"{args.n} launches a world (seed {args.seed}); cells: mean error \\| p95 |error| \\|")
    print("within 2σ ± binomial standard error at 95 % \\| RMS of error/σ\n")
    print(
        "| walks (mg/√s, °/s/√s), walks used | "
        + " | ".join(KEYS)
        + " | inclination σ, median (°) | walks used, median |"
    )
    print("|---|" + "---|" * (len(KEYS) + 2))
    for accel_walk, gyro_walk in WORLDS:
        draws = mc.draw_launches(
            args.n,
            seed=args.seed,
            sensor_options={
                "imu_rates_hz": (50.0, 100.0, 200.0, 250.0),
                "accel_bias_rw_mg_sqrt_s": accel_walk,
                "gyro_bias_rw_deg_s_sqrt_s": gyro_walk,
            },
        )
        for name, s in (("record", settings), ("declared", declared)):
            result, prepared = mc.reconstruct_draws(draws, s)
            print(row(f"{accel_walk:g}, {gyro_walk:g}; {name}", result, prepared), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
