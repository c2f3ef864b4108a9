"""A depth gauge that reads at another instant than its stamp: the final depth and the depth
at impact against their σ, with the gauge's lag as a state (the default), with the depth
update's timing allowance alone, and with neither.

Run from the repository root (8 launches, 5 gauges, 3 models: about 8 minutes on the 2-core
machine)::

    python experiments/gauge_timing.py [--n 8] [--seed 0]

Each launch is ``sample_launch_config(default_rng(seed + i), soil_onsets=SOIL_ONSETS)`` with
``sample_sensor_config`` (60 s at 100 Hz).  Its gauge samples keep their noise, but read the
truth as one of four gauges would: at its stamp (the simulator's), the mean over its 0.1 s
interval (as the IMU's samples are), or behind a first-order lag of 0.2 or 0.5 s.  Each is
reconstructed with the default ``depth_timing`` (the larger of 0.25 s and half the gauge's
interval, :class:`jaxins.translation.DepthMeasurement`) and the gauge's lag as a state (prior
σ ``gauge_lag_sigma0`` = 0.5 s) and its transient: the defaults; with the allowance alone (no
lag state, as before stop 35); and with neither (each sample exact at its stamp).  Printed: z RMS of
(estimate - truth) / σ for the final depth and the depth at impact, the mean σ, and the lag
estimated.  See the README's "A depth gauge that reads at another instant".
"""

from __future__ import annotations

import argparse
import dataclasses
import math

import numpy as np

import jaxins
from jaxins import reconstruct as rc
from jaxins import simulate as sim

jaxins.enable_float64()

GAUGES = ("stamp", "interval mean", "lag 0.2 s", "lag 0.5 s", "lag 1.0 s")
KEYS = ("final_depth_m", "impact_depth_m")


def gauge_reading(record, truth, gauge: str) -> np.ndarray:
    """The record's depth column as ``gauge`` would read the truth, with the same noise."""
    depth = np.asarray(record.depth, dtype=float).copy()
    ok = np.isfinite(depth)
    noise = depth[ok] - truth.depth[ok]
    if gauge == "stamp":
        seen = truth.depth
    elif gauge == "interval mean":
        k = round(record.sample_rate / 10.0)
        padded = np.pad(truth.depth, (k - 1, 0), mode="edge")
        seen = np.convolve(padded, np.ones(k) / k, mode="valid")
    else:
        tau = float(gauge.split()[1])
        a = math.exp(-1.0 / (record.sample_rate * tau))
        seen = np.empty_like(truth.depth)
        seen[0] = truth.depth[0]
        for i in range(1, seen.size):
            seen[i] = a * seen[i - 1] + (1.0 - a) * truth.depth[i]
    depth[ok] = seen[ok] + noise
    return depth


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=8, help="launches")
    parser.add_argument("--seed", type=int, default=0, help="first seed")
    args = parser.parse_args()
    models = {
        "exact": rc.ReconstructSettings(translation={"depth_timing": 0.0, "gauge_lag_sigma0": 0.0}),
        "allowance": rc.ReconstructSettings(translation={"gauge_lag_sigma0": 0.0}),
        "lag state": None,
    }
    z = {(g, m): [] for g in GAUGES for m in models}
    sigma = {(g, m): [] for g in GAUGES for m in models}
    lag = {g: [] for g in GAUGES}
    for i in range(args.n):
        seed = args.seed + i
        rng = np.random.default_rng(seed)
        config = sim.sample_launch_config(rng, soil_onsets=sim.SOIL_ONSETS)
        record, truth = sim.simulate_launch(seed, config, sim.sample_sensor_config(rng))
        for gauge in GAUGES:
            other = dataclasses.replace(record, depth=gauge_reading(record, truth, gauge))
            for model, settings in models.items():
                r = rc.reconstruct(other, settings)
                z[gauge, model].append(
                    [(r.values[k] - getattr(truth, k)) / r.sigma[k] for k in KEYS]
                )
                sigma[gauge, model].append([r.sigma[k] for k in KEYS])
                if model == "lag state":
                    lag[gauge].append(r.gauge_lag)
        print(f"launch {i + 1} of {args.n} done", flush=True)
    print("\n| the gauge | exact at its stamp | with the allowance | with the lag as a state |")
    print("|---|---|---|---|")
    for gauge in GAUGES:
        cells = []
        for model in models:
            rms = np.sqrt(np.mean(np.square(z[gauge, model]), axis=0))
            cells.append(f"{rms[0]:.2f} \\| {rms[1]:.2f}")
        print(f"| {gauge} | {' | '.join(cells)} |")
    for gauge in GAUGES:
        est = np.array(lag[gauge])
        print(
            f"lag estimated, {gauge}: {est[:, 0].min():.3f} to {est[:, 0].max():.3f} s "
            f"(σ {est[:, 1].mean():.3f} s)"
        )
    for model in models:
        mean = np.mean(sigma["stamp", model], axis=0)
        print(
            f"mean σ ({model}, gauge at its stamp): final depth {mean[0]:.4f} m, "
            f"depth at impact {mean[1]:.4f} m"
        )


if __name__ == "__main__":
    main()
