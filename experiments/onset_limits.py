"""What the accelerometer can tell about the impact onset, whatever the estimator: a two-point
(Le Cam) lower bound on the penetration's error over the family of soil-force onsets.

    PYTHONPATH=. python experiments/onset_limits.py                   # 208 launches, seed 12
    PYTHONPATH=. python experiments/onset_limits.py --launches \\
        experiments/out/penetration_onsets/launches.csv               # beside the measured errors

For each launch of ``experiments/penetration_onsets.py``'s draws (the same seeds give the same
launches) the axial specific force is simulated without noise, and
:func:`jaxins.impact.onset_profile` finds, for every onset time ``τ`` near the impact, the
rise of each onset model starting at ``τ`` nearest to those samples, at a distance ``d(τ)``
in units of the drawn sensor's per-sample noise σ.  Such a look-alike is a soil force of
another shape (a steeper rise that starts later, a slower one that starts earlier), with the
same fall before it and the same path after it to within the noise, and a penetration that
differs by ``Δp ≈ v |τ - τ₀|`` (``v`` the impact speed, ``τ₀`` the true contact).

Two records whose noise-free samples are ``d`` σ apart cannot be told apart better than a
test of two Gaussians: for any estimator, on one of the two the error exceeds ``Δp / 2`` with
probability at least ``Φ(-d / 2)`` (Le Cam's two-point bound, with the total variation
distance ``2Φ(d / 2) - 1`` of two Gaussians).  The script prints per onset shape and rate:

* ``b10``: the median over launches of ``max Δp / 2`` over the look-alikes with
  ``Φ(-d / 2) >= 10 %`` (``d <= 2.56``): an error any estimator exceeds, with probability at
  least 10 %, on the launch or on its look-alike;
* ``P(>target)``: the mean over launches of ``Φ(-d_T / 2) / 2``, ``d_T`` the nearest
  look-alike whose penetration is ``2 × target`` away (issue 12's target: 0.1 m at 100 Hz and
  above, 0.2 m at 50 Hz): a lower bound, for any estimator, on the fraction of errors beyond
  the target over the launches and their look-alikes, weighted equally.  Above 5 %, the p95
  target cannot be met on that population;

both against every onset model of :func:`jaxins.impact.impact_onset` with a rise of at least
one sample interval (``all``: the shapes a shape-agnostic estimator must allow for) and
against the simulator's own world only (``sim``: a jump, or a rise whose force is a line
and a parabola in the embedment, over at least the pile's diameter, the shortest onset the
Monte Carlo draws).  ``d(τ₀)``, the truth's own distance to the models, is printed as a
check (a bound uses only look-alikes, so a model family that misses the truth weakens it but
cannot make it wrong).
"""

from __future__ import annotations

import argparse
import csv
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import jaxins  # noqa: E402
from jaxins import events as ev  # noqa: E402
from jaxins import impact  # noqa: E402
from jaxins import simulate as sim  # noqa: E402

jaxins.enable_float64()

RATES = (50.0, 100.0, 200.0, 250.0)


def target(rate: float) -> float:
    """Issue 12's p95 target for the penetration, m: 0.1 m at 100 Hz and above, else 0.2 m."""
    return 0.1 if rate >= 100.0 else 0.2


#: d with Φ(-d/2) = 10 %
D10 = 2.0 * 1.2815515655446004
#: the simulator's world: a jump, or a rise whose force is a line and a parabola in the
#: embedment (an area engaged linearly or as a cone's, times a strength growing with depth),
#: over at least one pile diameter (the shortest onset length the Monte Carlo draws)
SIMULATOR_WORLD = ("step", "ramp", "step_ramp", "ramp_quadratic")


def _phi(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.vectorize(math.erf)(np.asarray(x) / math.sqrt(2.0)))


def draws(n, seed, vrw, bias_mg, onsets=sim.SOIL_ONSETS, rates=RATES):
    """The launches and sensors of :func:`jaxins.montecarlo.draw_launches` for
    ``penetration_onsets.py``'s options (or ``jaxins montecarlo --onsets --rates``'), simulated
    on a noise-free sensor of the same rate: ``[(draw, launch, sensor, record, truth), ...]``."""
    out = []
    for i in range(n):
        draw = seed * 1_000_003 + i
        for attempt in range(3):
            rng = np.random.default_rng([draw, attempt])
            launch = sim.sample_launch_config(rng, soil_onsets=onsets)
            sensor = sim.sample_sensor_config(
                rng,
                imu_rates_hz=rates,
                accel_bias_max_mg=bias_mg,
                accel_vrw_range_g_sqrt_hz=vrw,
            )
            ideal = sim.SensorConfig.ideal(imu_rate_hz=sensor.imu_rate_hz)
            try:
                record, truth = sim.simulate_launch(0, launch, ideal)
            except ValueError:
                continue
            out.append((draw, launch, sensor, record, truth))
            break
    return out


def look_alikes(launch, sensor, record, truth) -> dict[str, float]:
    """The bound's ingredients for one launch (module docstring)."""
    t = np.asarray(record.t, dtype=float)
    f = ev.axial_specific_force(record.accel, launch.long_axis)
    sigma = sensor.accel_sigma
    k0 = int(np.searchsorted(t, truth.impact_time))  # the interval holding the contact
    rise = np.flatnonzero(f[k0:] - f[k0 - 1] > max(5.0 * sigma, 0.01 * sensor.g)) + k0
    first_rise = int(rise[0])
    dt = float(np.median(np.diff(t)))
    v = truth.impact_speed_m_s
    goal = target(sensor.imu_rate_hz)
    row = {}
    families = {
        "all": (impact.ONSET_MODELS, 0.0),
        "sim": (SIMULATOR_WORLD, launch.diameter_m / v),
    }
    back = max(4 * dt, 0.04)
    for name, (models, min_rise) in families.items():
        while True:  # widened as impact_onset widens its search (for "all"; "sim" reuses it)
            prof = impact.onset_profile(
                t,
                f,
                first_rise,
                search_back=back,
                earliest=max(1, k0 - round(2.0 / dt)),
                min_rise=min_rise,
            )
            d = np.sqrt(np.min(np.stack([prof.rss[m] for m in models]), axis=0)) / sigma
            if name != "all" or d[0] > D10 or back >= 0.64 or prof.times[0] <= t[0]:
                break
            back = min(2 * back, 0.64)
        if name == "all":
            row["d_truth"] = float(np.interp(truth.impact_time, prof.times, d))
        shift = v * np.abs(prof.times - truth.impact_time)
        near = d <= D10
        row[f"b10_{name}"] = float(np.max(shift[near]) / 2) if near.any() else 0.0
        far = shift >= 2 * goal
        d_t = float(np.min(d[far])) if far.any() else math.inf
        row[f"p_{name}"] = float(_phi(-d_t / 2) / 2)
    return row


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=208, help="launches")
    parser.add_argument("--seed", type=int, default=12)
    parser.add_argument("--accel-vrw", default="0.0004,0.0008", metavar="LO,HI")
    parser.add_argument("--accel-bias-max", type=float, default=5.0, metavar="MG")
    parser.add_argument("--onsets", default=",".join(sim.SOIL_ONSETS), metavar="LIST")
    parser.add_argument("--rates", default="50,100,200,250", metavar="HZ[,HZ...]")
    parser.add_argument(
        "--launches", default=None, metavar="CSV",
        help="penetration_onsets.py's launches.csv of the same draws: the measured errors beside",
    )  # fmt: skip
    args = parser.parse_args(argv)
    vrw = tuple(float(v) for v in args.accel_vrw.split(","))
    clock = time.perf_counter()
    rows = []
    onsets = tuple(args.onsets.split(","))
    rates = tuple(float(r) for r in args.rates.split(","))
    drawn = draws(args.n, args.seed, vrw, args.accel_bias_max, onsets, rates)
    for draw, launch, sensor, record, truth in drawn:
        row = look_alikes(launch, sensor, record, truth)
        row.update(draw=draw, onset=launch.soil_onset, rate=sensor.imu_rate_hz)
        rows.append(row)
    measured = {}
    if args.launches:
        with open(args.launches, encoding="utf-8") as fh:
            for r in csv.DictReader(fh):
                if r["penetration_m_est"]:  # blank: not estimated (counted below as missing)
                    err = float(r["penetration_m_est"]) - float(r["penetration_m_true"])
                    measured[int(r["draw"])] = abs(err)
    print(f"{len(rows)} launches, seed {args.seed}, {time.perf_counter() - clock:.0f} s")
    print(
        "| onset | rate (Hz) | n | target (m) | d(τ₀) median | b10 all \\| sim (m) "
        "| P(>target) all \\| sim | measured: p95 \\| beyond target |"
    )
    print("|---|---|---|---|---|---|---|---|")
    for onset in onsets:
        for rate in rates:
            group = [r for r in rows if r["onset"] == onset and r["rate"] == rate]
            if not group:
                continue

            def col(key, group=group):
                return np.array([r[key] for r in group])

            cell = "-"
            errs = np.array([measured[r["draw"]] for r in group if r["draw"] in measured])
            if errs.size:
                beyond = float(np.mean(errs > target(rate)))
                cell = f"{np.percentile(errs, 95):.3f} \\| {100 * beyond:.0f} %"
                if errs.size < len(group):
                    cell += f" ({len(group) - errs.size} not estimated)"
            print(
                f"| {onset} | {rate:g} | {len(group)} | {target(rate):g} "
                f"| {np.median(col('d_truth')):.2f} "
                f"| {np.median(col('b10_all')):.3f} \\| {np.median(col('b10_sim')):.3f} "
                f"| {100 * col('p_all').mean():.1f} \\| {100 * col('p_sim').mean():.1f} % "
                f"| {cell} |"
            )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
