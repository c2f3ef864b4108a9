"""Regenerate the bundled synthetic records in ``data/`` (deterministic: same seeds, same files).

    python experiments/make_data.py            # writes data/
    python experiments/make_data.py --out DIR  # writes DIR/ instead

* ``bench.csv`` (+ ``bench.truth.json``, ``bench.truth.npz``): the paper's static bench test,
  10 minutes at 50 Hz with body x vertical, tilted 0.2° and never moving.
* ``launch.csv`` (+ truth): a full 60 s launch at 100 Hz, long axis body +z: 20 s hanging,
  free fall from 100 m above the seabed in 1,500 m of water, impact at about 29 m/s,
  penetration in clay, rest at 1.5° of tilt.

Both use the default lab-calibrated MEMS sensor of :class:`jaxins.simulate.SensorConfig`
(gyro bias up to 0.35 °/s, ARW 0.5 °/√h, accelerometer bias up to 4 mg, 0.0006 g/√Hz white
noise, 16-bit quantisation, a 1.6 m pressure gauge at 10 Hz).  Values are written with 7
significant digits to keep the folder a few MB.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import jaxins  # noqa: E402
from jaxins import simulate as sim  # noqa: E402
from jaxins.records import write_record  # noqa: E402

jaxins.enable_float64()

BENCH_SEED = 2011
LAUNCH_SEED = 49080
DIGITS = 7


def make_data(out_dir: str | Path) -> list[Path]:
    """Write the bundled records and their truth sidecars into ``out_dir``; return the paths."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    bench_record, bench_truth = sim.simulate_bench(
        BENCH_SEED, sim.BenchConfig(), sim.SensorConfig(imu_rate_hz=50.0)
    )
    launch_record, launch_truth = sim.simulate_launch(
        LAUNCH_SEED, sim.LaunchConfig(), sim.SensorConfig(imu_rate_hz=100.0)
    )
    for name, record, truth in (
        ("bench", bench_record, bench_truth),
        ("launch", launch_record, launch_truth),
    ):
        write_record(out / f"{name}.csv", record, significant_digits=DIGITS)
        sim.write_truth(out / name, truth)
        written += [out / f"{name}.csv", out / f"{name}.truth.json", out / f"{name}.truth.npz"]
    return written


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "data"), help="output folder (data/)")
    args = parser.parse_args(argv)
    for path in make_data(args.out):
        print(f"wrote {path} ({path.stat().st_size / 1e6:.2f} MB)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
