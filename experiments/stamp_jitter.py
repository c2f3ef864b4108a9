"""Launches whose time stamps scatter about the IMU's regular clock, read as `jaxins` reads them.

    PYTHONPATH=. python experiments/stamp_jitter.py               # 40 launches, every kind
    PYTHONPATH=. python experiments/stamp_jitter.py --n 24 --kinds jitter2,timer --out DIR

Draws launches (the four soil-force onsets, 100, 200, 250 and 400 Hz, accelerometer bias up
to 5 mg: :func:`jaxins.montecarlo.draw_launches`), gives each the stamps of a logger, writes
it as CSV and reads it back with :func:`jaxins.records.read_record`, once with
``stamps="auto"`` (the default) and once with ``stamps="recorded"``, then reconstructs both
batched.  The loggers (``--kinds``):

- ``exact``: the simulator's own stamps;
- ``jitterX``: white stamp noise of X ms (a host stamping each sample when it arrives);
- ``timer``: a system timer ticking every 15.625 ms (a Windows host's default clock);
- ``bursts``: samples delivered four at a time, all four stamped on arrival (a USB link
  polled every four samples), with 0.3 ms of noise;
- ``round1``: stamps rounded to 1 ms.

Prints, per kind and reading, how many records had a note on their stamps and how many were
refused (one sentence on the command line: a burst's stamps taken as recorded leave steps
the filters cannot integrate), the penetration's and the impact time's mean error, p95
|error|, % within 2σ (± binomial standard error) and z RMS, and the final inclination's and
final depth's % within 2σ.  Writes ``stamp_jitter.json`` to ``--out`` (default
``experiments/out/stamp_jitter``).
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import os
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import jaxins  # noqa: E402
from jaxins import montecarlo as mc  # noqa: E402
from jaxins import reconstruct as rc  # noqa: E402
from jaxins import simulate as sim  # noqa: E402
from jaxins._json import json_ready  # noqa: E402
from jaxins.records import read_record, write_record  # noqa: E402

jaxins.enable_float64()

RATES = (100.0, 200.0, 250.0, 400.0)
KINDS = ("exact", "jitter0.5", "jitter1", "jitter2", "timer", "bursts", "round1")
KEYS = ("penetration_m", "impact_time_s", "final_inclination_deg", "final_depth_m")


def logged(kind: str, t: np.ndarray, rng: np.random.Generator) -> np.ndarray:
    """The stamps a logger of ``kind`` gives samples taken at ``t``."""
    dt = float(t[1] - t[0])
    if kind == "exact":
        return t.copy()
    if kind.startswith("jitter"):
        noisy = t + rng.normal(0.0, float(kind[6:]) * 1e-3, t.size)
    elif kind == "timer":
        tick = 15.625e-3
        noisy = np.floor((t + rng.uniform(0.0, tick)) / tick) * tick
    elif kind == "bursts":
        noisy = (np.arange(t.size) // 4 * 4 + 4) * dt + rng.normal(0.0, 3e-4, t.size)
    elif kind == "round1":
        noisy = np.round(t * 1e3) / 1e3
    else:
        raise ValueError(f"unknown kind {kind!r}; use one of {', '.join(KINDS)}")
    return np.maximum.accumulate(noisy)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=40, help="launches")
    parser.add_argument("--seed", type=int, default=90)
    parser.add_argument("--kinds", default=",".join(KINDS), help="comma-separated loggers")
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "stamp_jitter"))
    args = parser.parse_args(argv)
    kinds = args.kinds.split(",")
    clock = time.perf_counter()
    draws = mc.draw_launches(
        args.n,
        seed=args.seed,
        launch_options={"soil_onsets": sim.SOIL_ONSETS},
        sensor_options={"imu_rates_hz": RATES},
        progress=lambda m: print(m, file=sys.stderr, flush=True),
    )
    settings = rc.ReconstructSettings()
    doc: dict = {"n": args.n, "seed": args.seed, "rates_hz": list(RATES), "kinds": {}}
    print(f"{args.n} launches, seed {args.seed}, rates {', '.join(f'{r:g}' for r in RATES)} Hz")
    print("cells: mean | p95 |error| | % within 2σ ± SE | z RMS (m; ms for the impact time)")
    print(
        "| stamps | read | penetration | impact time | final inclination in 2σ "
        "| final depth in 2σ |"
    )
    print("|---|---|---|---|---|---|")
    with tempfile.TemporaryDirectory() as folder:
        for kind in kinds:
            rng = np.random.default_rng([args.seed, KINDS.index(kind)])
            paths = []
            for i, (_, record, _) in enumerate(draws):
                path = os.path.join(folder, f"{kind}-{i}.csv")
                write_record(path, dataclasses.replace(record, t=logged(kind, record.t, rng)))
                paths.append(path)
            for mode in ("auto", "recorded"):
                records = [read_record(p, stamps=mode) for p in paths]
                noted = sum(any("scatter" in w for w in r.warnings) for r in records)
                prepared, kept = [], []
                for r, draw in zip(records, draws, strict=True):
                    try:  # a refusal is one sentence on the command line; counted here
                        prepared.append(
                            rc.prepare(
                                r, dataclasses.replace(settings, long_axis=draw[2].long_axis)
                            )
                        )
                        kept.append(draw)
                    except ValueError:
                        pass
                refused = len(draws) - len(kept)
                if not kept:
                    print(f"| {kind} | {mode} ({noted} noted) | all {refused} refused | | | |")
                    doc["kinds"].setdefault(kind, {})[mode] = {"noted": noted, "refused": refused}
                    continue
                summaries = mc.reconstruct_batch(prepared)
                result = mc.summarise(kept, prepared, summaries, settings)
                stats = {key: result.statistics[key] for key in KEYS}
                doc["kinds"].setdefault(kind, {})[mode] = {
                    "noted": noted,
                    "refused": refused,
                    **stats,
                }
                pen, imp = stats["penetration_m"], stats["impact_time_s"]
                cells = [
                    f"{pen['mean']:+.3f} \\| {pen['p95_abs']:.3f} \\| "
                    f"{100 * pen['within_2sigma']:.0f} ± {100 * pen['within_2sigma_se']:.0f} "
                    f"\\| {pen['z_rms']:.2f}",
                    f"{1e3 * imp['mean']:+.2f} \\| {1e3 * imp['p95_abs']:.2f} \\| "
                    f"{100 * imp['within_2sigma']:.0f} ± {100 * imp['within_2sigma_se']:.0f} "
                    f"\\| {imp['z_rms']:.2f}",
                    f"{100 * stats['final_inclination_deg']['within_2sigma']:.0f} %",
                    f"{100 * stats['final_depth_m']['within_2sigma']:.0f} %",
                ]
                read = f"{mode} ({noted} noted, {refused} refused)"
                print(f"| {kind} | {read} | " + " | ".join(cells) + " |", flush=True)
    doc["seconds"] = time.perf_counter() - clock
    os.makedirs(args.out, exist_ok=True)
    with open(os.path.join(args.out, "stamp_jitter.json"), "w", encoding="utf-8") as fh:
        json.dump(json_ready(doc), fh, indent=2, allow_nan=False)
    print(f"{doc['seconds']:.0f} s")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
