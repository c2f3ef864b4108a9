"""``jaxins track`` on simulated land vehicles: the inclination's error against its σ, with
the gate on sustained accelerations (the default) and without it (``--sustained-gate inf``).

Run from the repository root (about 2 minutes on the 2-core machine)::

    PYTHONPATH=. python experiments/drives.py [--seeds 6] [--vibration 0,0.3] [--tuned] [--out DIR]

Each drive is :func:`jaxins.simulate.simulate_drive` with its defaults (10 s at rest, speeding
up at 1.5–3 m/s² to 8–20 m/s, three turns of 60–180° at 0.1–0.3 rad/s, braking at 2–4 m/s²,
10 s at rest; 70–95 s at 100 Hz), a MEMS unit with gyro scale errors of 0.2–0.4 %, and the
vibration while moving given by ``--vibration`` (m/s² RMS).  For each drive and setting,
forward and smoothed: the RMS inclination error, the median σ, the largest ``|error| / σ``
and the fraction of samples beyond 2σ and 3σ.  ``--tuned`` adds a setting: the attitude
levels ``jaxins tune --track --block attitude`` fits on each drive itself (about 40 s more
a drive).  Writes ``drives.json`` to ``--out`` (default
``experiments/out/drives``).
"""

from __future__ import annotations

import argparse
import json
import math
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxins  # noqa: E402
from jaxins import quaternion as quat  # noqa: E402
from jaxins import simulate as sim  # noqa: E402

jaxins.enable_float64()

SENSOR = sim.SensorConfig(
    imu_rate_hz=100.0,
    gyro_range_deg_s=2000.0,
    accel_range_g=16.0,
    gyro_scale_error=(0.003, -0.002, 0.004),
)
SETTINGS = {"default": {}, "no sustained gate": {"sustained_gate": math.inf}}


def scores(result: jaxins.TrackResult, truth: sim.MotionTruth) -> dict[str, float]:
    """The inclination's error against its σ over every sample."""
    incl = np.degrees(np.asarray(quat.inclination(jnp.asarray(truth.q), "z")))
    error = result.trajectory["inclination_deg"] - incl
    sigma = result.trajectory["inclination_deg_sigma"]
    z = np.abs(error / sigma)
    return {
        "rms_deg": float(np.sqrt(np.mean(error**2))),
        "median_sigma_deg": float(np.median(sigma)),
        "max_z": float(z.max()),
        "beyond_2sigma": float(np.mean(z > 2.0)),
        "beyond_3sigma": float(np.mean(z > 3.0)),
    }


def tuned_levels(record) -> dict[str, float]:
    """The attitude levels ``jaxins tune --track --block attitude`` fits on the record (no
    truth)."""
    from tuning import TuneSettings, tune

    return tune(
        record, TuneSettings(block="attitude"), track=jaxins.TrackSettings()
    ).attitude.values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seeds", type=int, default=6)
    parser.add_argument("--vibration", default="0,0.3", metavar="A,B", help="m/s² RMS")
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "drives"))
    parser.add_argument(
        "--tuned",
        action="store_true",
        help="also track each drive with the attitude levels jaxins tune --track fits on it",
    )
    args = parser.parse_args(argv)
    settings = dict(SETTINGS)
    vibrations = [float(v) for v in args.vibration.split(",")]
    start = time.time()
    rows = []
    print("| seed | vibration (m/s²) | setting | pass | RMS error (°) | median σ (°) | max z "
          "| beyond 2σ | beyond 3σ |")  # fmt: skip
    print("|---|---|---|---|---|---|---|---|---|")
    for vibration in vibrations:
        for seed in range(args.seeds):
            drive = sim.DriveConfig(vibration_m_s2=vibration)
            record, truth = sim.simulate_drive(seed, drive, SENSOR)
            if args.tuned:
                settings["tuned"] = {"attitude": tuned_levels(record)}
            for name, options in settings.items():
                for smooth in (False, True):
                    result = jaxins.track(record, smooth=smooth, **options)
                    row = {
                        "seed": seed,
                        "vibration": vibration,
                        "setting": name,
                        "smoothed": smooth,
                        "duration_s": float(record.t[-1] - record.t[0]),
                        **scores(result, truth),
                    }
                    rows.append(row)
                    print(
                        f"| {seed} | {vibration:g} | {name} | "
                        f"{'smoothed' if smooth else 'forward'} | {row['rms_deg']:.2f} | "
                        f"{row['median_sigma_deg']:.2f} | {row['max_z']:.1f} | "
                        f"{100 * row['beyond_2sigma']:.0f} % | "
                        f"{100 * row['beyond_3sigma']:.0f} % |",
                        flush=True,
                    )
    for name in settings:
        for smooth in (False, True):
            sel = [r for r in rows if r["setting"] == name and r["smoothed"] == smooth]
            print(
                f"{name}, {'smoothed' if smooth else 'forward'}: RMS error "
                f"{min(r['rms_deg'] for r in sel):.2f}–{max(r['rms_deg'] for r in sel):.2f}°, "
                f"max z {max(r['max_z'] for r in sel):.1f}, beyond 2σ "
                f"{100 * min(r['beyond_2sigma'] for r in sel):.0f}–"
                f"{100 * max(r['beyond_2sigma'] for r in sel):.0f} % of the samples"
            )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "drives.json").write_text(json.dumps(rows, indent=1))
    print(f"{len(rows)} runs in {time.time() - start:.0f} s; {out / 'drives.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
