"""Simulated launches carrying a real MEMS unit's noise: the ADIS16405's static record.

    PYTHONPATH=. python experiments/real_noise.py                 # 96 launches, about 4 min
    PYTHONPATH=. python experiments/real_noise.py --n 48 --seed 12

Our simulator's noise is white, and its biases are constant.  A real unit's is neither: its
own filter correlates neighbouring samples, its spectrum has humps, and its biases wander.
Each launch here is simulated at 100 Hz (the ADIS16405's rate) with a noiseless, unquantised
IMU (its turn-on biases drawn as usual), and then carries a stretch of the real ADIS16405's
10,000 s at rest (``../shared/data/real/static/adis16405_imu1``) as its IMU error: that
stretch less the whole record's mean, so its noise, quantisation, correlation and bias wander,
but not its turn-on bias.  Three worlds over the same launches:

* ``simulated``: the simulator's own white noise and quantisation (the reference);
* ``ADIS16405``: the real unit's errors;
* ``white, ADIS size``: white noise with the real stretch's per-sample σ, per axis.

Prints, for the final inclination, the final depth, the penetration and the impact speed, the
mean error, p95 |error|, the fraction within 2σ with its binomial standard error, and the RMS
of error/σ.  See the README's "A real unit's noise".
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
from jaxins import reconstruct as rc  # noqa: E402

jaxins.enable_float64()

ADIS = (
    ROOT.parent / "shared" / "data" / "real" / "static" / "adis16405_imu1" / "adis_16405_imu1.npz"
)
KEYS = ("final_inclination_deg", "final_depth_m", "penetration_m", "impact_speed_m_s")
WORLDS = ("simulated", "ADIS16405", "white, ADIS size")
#: a noiseless, unquantised IMU: the real record brings the noise and the quantisation
QUIET = {
    "gyro_arw_range_deg_sqrt_h": (0.0, 0.0),
    "accel_vrw_range_g_sqrt_hz": (0.0, 0.0),
    "gyro_lsb_deg_s": 0.0,
    "accel_lsb_mg": 0.0,
}


def adis_errors() -> tuple[np.ndarray, np.ndarray]:
    """The ADIS16405's gyro (rad/s) and accelerometer (m/s²) at rest, less their means."""
    data = np.load(ADIS)
    gyro = np.radians(data["gyro_deg_s"])
    accel = data["accel_g"] * 9.80665
    return gyro - gyro.mean(axis=0), accel - accel.mean(axis=0)


def carried(draws, world: str, seed: int):
    """The launches of ``draws`` (noiseless IMU) with ``world``'s IMU errors added."""
    gyro_err, accel_err = adis_errors()
    rng = np.random.default_rng(seed)
    out = []
    for draw, record, truth in draws:
        n = record.t.shape[0]
        start = int(rng.integers(0, gyro_err.shape[0] - n))
        g, a = gyro_err[start : start + n], accel_err[start : start + n]
        if world == "white, ADIS size":
            g = rng.standard_normal(g.shape) * g.std(axis=0)
            a = rng.standard_normal(a.shape) * a.std(axis=0)
        record = dataclasses.replace(record, gyro=record.gyro + g, accel=record.accel + a)
        out.append((draw, record, truth))
    return out


def row(world: str, result: mc.MonteCarloResult) -> str:
    cells = [mc.markdown_cell(result.statistics[key]) for key in KEYS]
    return f"| {world} | " + " | ".join(cells) + " |"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=96, help="launches")
    parser.add_argument("--seed", type=int, default=11)
    args = parser.parse_args(argv)
    if not ADIS.is_file():
        print(
            f"the ADIS16405 record is not here ({ADIS}); it comes with ../shared", file=sys.stderr
        )
        return 2
    settings = rc.ReconstructSettings()
    print(f"{args.n} launches (seed {args.seed}), 100 Hz; cells: mean error \\| p95 |error| \\|")
    print("within 2σ ± binomial standard error at 95 % \\| RMS of error/σ\n")
    print("| IMU errors | " + " | ".join(KEYS) + " |")
    print("|---|" + "---|" * len(KEYS))
    for world in WORLDS:
        quiet = {} if world == "simulated" else QUIET
        draws = mc.draw_launches(
            args.n, seed=args.seed, sensor_options={"imu_rates_hz": (100.0,), **quiet}
        )
        if world != "simulated":
            draws = carried(draws, world, args.seed)
        result, _ = mc.reconstruct_draws(draws, settings)
        print(row(world, result), flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
