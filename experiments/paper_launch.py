"""The paper's launch results (its Figures 13 and 14) on the bundled synthetic launch.

Runs, over ``data/launch.csv``:

* the paper's cascade (7-state attitude block, forward filter);
* the same with accelerometer-bias states and the RTS smoother (10-state, this project's
  default for offline reconstruction);
* the strapdown baseline of the paper's reference [1]: plain integration of the gyro (with the
  bias measured over the rest before release) and of the accelerometer.

Writes to ``--out``: ``fig13_gyro_bias.png`` (gyro-bias estimates against the truth),
``fig14_attitude.png`` (inclination and spin through the launch, EKF against strapdown, with
the truth), ``fig14_depth.png`` and ``table.md`` (final inclination, depth and penetration
errors of each method).  Run: ``python experiments/paper_launch.py [--out DIR]``.
"""

from __future__ import annotations

import argparse
import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

import jaxins
from jaxins import attitude as att
from jaxins import cascade, ekf, records, strapdown
from jaxins import quaternion as quat
from jaxins import rest as rest_mod
from jaxins import simulate as sim
from jaxins import translation as tr

jaxins.enable_float64()
A, T = att.ATTITUDE_STATE, tr.TRANSLATION_STATE  # the state layouts

ROOT = Path(__file__).resolve().parents[1]


def run(out: Path) -> list[dict]:
    record = records.read_record(ROOT / "data" / "launch.csv")
    truth = sim.read_truth(ROOT / "data" / "launch")
    t, gyro, accel, depth = record.t, record.gyro, record.accel, record.depth
    rest = rest_mod.detect_rest(
        t, gyro, accel, gyro_threshold=0.02, accel_threshold=0.3, window=0.5, min_duration=2.0
    )
    first = rest_mod.intervals(rest)[0]
    still = slice(first[0], first[1])
    q0 = att.level_quaternion(accel[still].mean(0))
    k = int(np.flatnonzero(np.isfinite(depth))[0])
    pt = tr.translation_params(
        position0=(0.0, 0.0, -depth[k]),
        position_sigma0=truth.depth_sigma,
        depth_sigma=truth.depth_sigma,
        accel_noise_density=truth.accel_vrw,
        zupt=True,
    )
    common = dict(
        q0=q0, gyro_noise_density=truth.gyro_arw, accel_sigma=truth.accel_sigma, gravity_gate=0.3
    )
    dyn_t = cascade.translation_models(zupt=True)[0]
    impact = int(np.searchsorted(t, truth.impact_time))
    true_depth = -truth.position_n[:, 2]

    methods = {}
    # the paper's cascade, forward filter
    paper = cascade.run_cascade(
        att.attitude_params(**common), pt, t, gyro, accel, depth=depth, rest=rest
    )
    methods["EKF cascade (paper, 7-state, filtered)"] = (
        np.asarray(paper.attitude.x_post),
        np.asarray(paper.translation.x_post),
    )
    # 10-state attitude with accelerometer biases, both blocks smoothed
    pa10 = att.attitude_params(**common, accel_bias=True, accel_bias_walk=1e-6)
    filtered10 = cascade.run_attitude(pa10, t, gyro, accel)
    smoothed10 = ekf.smooth(cascade.attitude_models()[0], filtered10)
    corrected = accel - np.asarray(smoothed10.x[:, A.accel_bias])
    inputs = cascade.translation_input(gyro, corrected, smoothed10.x)
    pt_small = pt._replace(P0=pt.P0.at[6:, 6:].set(np.eye(3) * 0.001**2))
    translation10 = cascade.run_translation(pt_small, t, inputs, depth=depth, rest=rest)
    smoothed_t = ekf.smooth(dyn_t, translation10)
    methods["EKF, accel-bias states, RTS smoothed"] = (
        np.asarray(smoothed10.x),
        np.asarray(smoothed_t.x),
    )
    # strapdown: gyro bias from the rest before release, no aiding
    bias_rest = gyro[still].mean(0)
    sd = strapdown.strapdown(t, gyro, accel, q0=q0, p0=(0.0, 0.0, -depth[k]), gyro_bias=bias_rest)
    methods["strapdown (reference [1])"] = (
        np.concatenate([np.asarray(sd.q), np.broadcast_to(bias_rest, (len(t), 3))], 1),
        np.asarray(sd.position),
    )

    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for name, (xa, xt) in methods.items():
        incl = math.degrees(float(quat.inclination(xa[-1, A.quaternion])))
        d = -xt[:, T.depth]
        rows.append(
            {
                "method": name,
                "final_inclination_error_deg": incl - truth.final_inclination_deg,
                "final_depth_error_m": float(d[-1] - truth.final_depth_m),
                "penetration_error_m": float(d[-1] - d[impact] - truth.penetration_m),
                "max_depth_error_m": float(np.max(np.abs(d - true_depth))),
            }
        )

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for i, ax in enumerate(axes):
        for name, (xa, _) in list(methods.items())[:2]:
            ax.plot(t, np.degrees(xa[:, 4 + i]), label=name)
        ax.axhline(math.degrees(truth.gyro_bias[i]), color="k", ls="--", label="truth")
        for event in (truth.release_time, truth.impact_time, truth.stop_time):
            ax.axvline(event, color="0.7", lw=0.8)
        ax.set_ylabel(f"bias g{'xyz'[i]} [°/s]")
        ax.set_ylim(math.degrees(truth.gyro_bias[i]) - 0.5, math.degrees(truth.gyro_bias[i]) + 0.5)
    axes[0].legend(fontsize=7, loc="upper left")
    axes[-1].set_xlabel("t [s] (grey: release, impact, stop)")
    fig.suptitle("Figure 13: gyro-bias estimates through the launch")
    fig.savefig(out / "fig13_gyro_bias.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(2, 1, sharex=True, figsize=(7, 5), constrained_layout=True)
    true_euler = np.degrees(np.unwrap(np.asarray(quat.euler_from_quaternion(truth.q)), axis=0))
    for name, (xa, _) in methods.items():
        euler = np.degrees(
            np.unwrap(np.asarray(quat.euler_from_quaternion(xa[:, A.quaternion])), axis=0)
        )
        axes[0].plot(t, euler[:, 1], label=name, lw=0.9)
        axes[1].plot(t, euler[:, 0] + euler[:, 2], label=name, lw=0.9)
    axes[0].plot(t, true_euler[:, 1], "k--", lw=0.8, label="truth")
    axes[1].plot(t, true_euler[:, 0] + true_euler[:, 2], "k--", lw=0.8, label="truth")
    axes[0].set_ylabel("inclination θ [°]")
    axes[0].set_ylim(0, 4)
    axes[1].set_ylabel("φ + ψ (spin) [°]")
    axes[0].legend(fontsize=7)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Figure 14: attitude through the launch, EKF against strapdown")
    fig.savefig(out / "fig14_attitude.png", dpi=110)
    plt.close(fig)

    fig, ax = plt.subplots(figsize=(7, 4), constrained_layout=True)
    for name, (_, xt) in methods.items():
        ax.plot(t, -xt[:, T.depth] - true_depth, label=name, lw=0.9)
    ax.set_ylabel("depth error [m]")
    ax.set_xlabel("t [s]")
    ax.set_ylim(-5, 5)
    ax.legend(fontsize=7)
    fig.suptitle("Depth error through the launch")
    fig.savefig(out / "fig14_depth.png", dpi=110)
    plt.close(fig)

    lines = [
        "# Launch (paper Figures 13 and 14), data/launch.csv",
        "",
        f"truth: final inclination {truth.final_inclination_deg:.3f}°, final depth "
        f"{truth.final_depth_m:.2f} m, penetration {truth.penetration_m:.2f} m",
        "",
        "| method | final inclination error [°] | final depth error [m] | penetration error [m] "
        "| max depth error [m] |",
        "| --- | --- | --- | --- | --- |",
    ]
    for row in rows:
        lines.append(
            f"| {row['method']} | {row['final_inclination_error_deg']:+.3f} | "
            f"{row['final_depth_error_m']:+.3f} | {row['penetration_error_m']:+.3f} | "
            f"{row['max_depth_error_m']:.2f} |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "out" / "paper_launch")
    args = parser.parse_args()
    run(args.out)
    print((args.out / "table.md").read_text(encoding="utf-8"))
    print(f"figures written to {args.out}")


if __name__ == "__main__":
    main()
