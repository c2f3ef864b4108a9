"""An impact that rings: a structure's vibration from the impact on, in the IMU's interval
means, against the reported σ of the penetration, the impact speed and the impact time.

Run from the repository root (6 launches: about a minute on the 2-core machine)::

    python experiments/impact_ringing.py --amplitude 0.5 --frequency 150   # aliased at 100 Hz
    python experiments/impact_ringing.py --amplitude 0.3 --frequency 12    # resolved

Each launch is ``sample_launch_config(default_rng(seed), soil_onsets=SOIL_ONSETS)`` with
``sample_sensor_config`` (seeds 0 to n - 1, 60 s at 100 Hz).  From the true impact on, the
specific force gets a ring ``A exp(-u / 0.3 s) sin(2π f u + φ)`` (u the time since the
impact), ``A`` along the long axis and 0.3 ``A`` across it, random phases, averaged over each
sample's interval as the IMU's samples are.  Printed per launch: the soil onset and the z of
the final inclination, final depth, penetration, impact speed and impact time; then their z
RMS and mean.  See the README's "An impact that rings".
"""

from __future__ import annotations

import argparse
import dataclasses

import numpy as np

import jaxins
from jaxins import reconstruct as rc
from jaxins import simulate as sim

jaxins.enable_float64()

KEYS = (
    ("final_inclination_deg", "final_inclination_deg"),
    ("final_depth_m", "final_depth_m"),
    ("penetration_m", "penetration_m"),
    ("impact_speed_m_s", "impact_speed_m_s"),
    ("impact_time_s", "impact_time"),
)
DECAY_S = 0.3


def ringing(record, truth, amplitude_g: float, frequency: float, rng) -> np.ndarray:
    """The record's specific force with the ring added, as interval means (m/s², n x 3)."""
    t = record.t
    dt = t[1] - t[0]
    fine = np.linspace(-dt, t[-1], t.size * 40 + 1)
    u = np.clip(fine - truth.impact_time, 0.0, None)
    axes = np.zeros(3)
    axes[:] = 0.3
    axes["xyz".index(truth.long_axis.lstrip("-"))] = 1.0
    phase = rng.uniform(0.0, 2.0 * np.pi, 3)
    envelope = np.where(fine > truth.impact_time, np.exp(-u / DECAY_S), 0.0)
    ring = envelope[:, None] * np.sin(2 * np.pi * frequency * u[:, None] + phase)
    ring = ring * axes * amplitude_g * sim.G0
    sums = np.concatenate([np.zeros((1, 3)), np.cumsum(ring, axis=0)])
    hi = np.searchsorted(fine, t, side="right")
    lo = np.searchsorted(fine, t - dt, side="right")
    return record.accel + (sums[hi] - sums[lo]) / np.maximum(hi - lo, 1)[:, None]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--amplitude", type=float, default=0.5, help="along the axis, g")
    parser.add_argument("--frequency", type=float, default=150.0, help="Hz")
    parser.add_argument("--n", type=int, default=6, help="launches")
    args = parser.parse_args()
    z = []
    for seed in range(args.n):
        rng = np.random.default_rng(seed)
        config = sim.sample_launch_config(rng, soil_onsets=sim.SOIL_ONSETS)
        record, truth = sim.simulate_launch(seed, config, sim.sample_sensor_config(rng))
        accel = ringing(record, truth, args.amplitude, args.frequency, rng)
        r = rc.reconstruct(dataclasses.replace(record, accel=accel))
        row = [(r.values[k] - getattr(truth, a)) / r.sigma[k] for k, a in KEYS]
        z.append(row)
        print(seed, config.soil_onset, " ".join(f"{x:+.2f}" for x in row), flush=True)
        for note in r.notes:
            print("   note:", note)
    z = np.asarray(z)
    names = ", ".join(k for k, _ in KEYS)
    print(f"z RMS ({names}):", np.sqrt(np.mean(z * z, axis=0)).round(2))
    print("z mean:", z.mean(axis=0).round(2))


if __name__ == "__main__":
    main()
