"""The paper's bench test (its Figures 9 to 12) on the bundled static record.

Runs the attitude block and the translation block (open-loop cascade) over
``data/bench.csv`` (10 minutes at rest, body x vertical) and writes to ``--out``:

* ``fig09_attitude.png``: Euler angles (precession, inclination, spin) of the estimate;
* ``fig10_gyro_bias.png``: gyro-bias estimates with their ±2σ bands against the truth;
* ``fig11_residues.png``: gravity residues (eq. 25) with their ±2σ bands;
* ``fig12_position.png``: position estimates with ±2σ bands;
* ``table.md``: what is observable and what is not, with numbers.

Only z (aided by the pressure gauge) stays put; heading and the bias of the vertical gyro are
not observable.  Run: ``python experiments/paper_bench.py [--out DIR]``.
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
from jaxins import cascade, records
from jaxins import quaternion as quat
from jaxins import simulate as sim
from jaxins import translation as tr

jaxins.enable_float64()
A, T = att.ATTITUDE_STATE, tr.TRANSLATION_STATE  # the state layouts

ROOT = Path(__file__).resolve().parents[1]


def run(out: Path) -> dict:
    record = records.read_record(ROOT / "data" / "bench.csv")
    truth = sim.read_truth(ROOT / "data" / "bench")
    long_axis = truth.long_axis
    q0 = att.level_quaternion(record.accel[:500].mean(0))
    pa = att.attitude_params(
        q0=q0,
        gyro_noise_density=truth.gyro_arw,
        accel_sigma=truth.accel_sigma,
        gyro_bias_sigma0=math.radians(0.5),
        heading_sigma0=math.radians(1.0),
        gyro_bias_walk=1e-7,
    )
    attitude = cascade.run_attitude(pa, record.t, record.gyro, record.accel)
    first = int(np.flatnonzero(np.isfinite(record.depth))[0])
    pt = tr.translation_params(
        position0=(0.0, 0.0, -record.depth[first]),
        position_sigma0=truth.depth_sigma,
        depth_sigma=truth.depth_sigma,
        accel_noise_density=truth.accel_vrw,
    )
    inputs = cascade.translation_input(record.gyro, record.accel, attitude.x_post)
    translation = cascade.run_translation(pt, record.t, inputs, depth=record.depth)

    t = record.t
    x = np.asarray(attitude.x_post)
    P = np.asarray(attitude.P_post)
    euler = np.degrees(
        np.unwrap(np.asarray(quat.euler_from_quaternion(x[:, A.quaternion], long_axis)), axis=0)
    )
    bias = np.degrees(x[:, A.gyro_bias])
    bias_sigma = np.degrees(np.sqrt(np.diagonal(P, axis1=1, axis2=2)[:, A.gyro_bias]))
    info = attitude.measurements[0]
    residue = np.asarray(info.innovation)
    residue_sigma = np.sqrt(np.diagonal(np.asarray(info.S), axis1=1, axis2=2))
    pos = np.asarray(translation.x_post[:, T.position])
    pos_sigma = np.sqrt(
        np.diagonal(np.asarray(translation.P_post), axis1=1, axis2=2)[:, T.position]
    )

    out.mkdir(parents=True, exist_ok=True)
    names = ("x", "y", "z")
    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for ax, series, label in zip(
        axes, euler.T, ("precession φ", "inclination θ", "spin ψ"), strict=True
    ):
        ax.plot(t, series)
        ax.set_ylabel(f"{label} [°]")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Figure 9: attitude estimate, bench test")
    fig.savefig(out / "fig09_attitude.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for i, ax in enumerate(axes):
        ax.plot(t, bias[:, i], label="estimate")
        ax.fill_between(
            t,
            bias[:, i] - 2 * bias_sigma[:, i],
            bias[:, i] + 2 * bias_sigma[:, i],
            alpha=0.3,
            label="±2σ",
        )
        ax.axhline(math.degrees(truth.gyro_bias[i]), color="k", ls="--", label="truth")
        ax.set_ylabel(f"bias g{names[i]} [°/s]")
        ax.set_ylim(math.degrees(truth.gyro_bias[i]) - 0.6, math.degrees(truth.gyro_bias[i]) + 0.6)
    axes[0].legend(loc="upper right", fontsize=8)
    axes[-1].set_xlabel("t [s]")
    fig.suptitle(f"Figure 10: gyro-bias estimates (body {long_axis} vertical)")
    fig.savefig(out / "fig10_gyro_bias.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for i, ax in enumerate(axes):
        ax.plot(t, residue[:, i], lw=0.4)
        ax.plot(t, 2 * residue_sigma[:, i], "k", lw=0.8)
        ax.plot(t, -2 * residue_sigma[:, i], "k", lw=0.8)
        ax.set_ylabel(f"a{names[i]} residue [m/s²]")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Figure 11: gravity residues (eq. 25) with ±2σ")
    fig.savefig(out / "fig11_residues.png", dpi=110)
    plt.close(fig)

    fig, axes = plt.subplots(3, 1, sharex=True, figsize=(7, 6), constrained_layout=True)
    for i, ax in enumerate(axes):
        ax.plot(t, pos[:, i])
        ax.fill_between(
            t, pos[:, i] - 2 * pos_sigma[:, i], pos[:, i] + 2 * pos_sigma[:, i], alpha=0.3
        )
        ax.set_ylabel(f"{names[i]} [m]")
    axes[-1].set_xlabel("t [s]")
    fig.suptitle("Figure 12: position estimate; only z has an aid (the pressure gauge)")
    fig.savefig(out / "fig12_position.png", dpi=110)
    plt.close(fig)

    vertical = "xyz".index(long_axis[-1])
    rows = {
        "duration_s": record.duration,
        "gyro_bias_error_deg_s": (np.degrees(x[-1, A.gyro_bias] - truth.gyro_bias)).tolist(),
        "gyro_bias_sigma_deg_s": bias_sigma[-1].tolist(),
        "vertical_axis": long_axis,
        "heading_drift_deg": float(euler[-1, 0] + euler[-1, 2] - euler[0, 0] - euler[0, 2]),
        "position_final_m": pos[-1].tolist(),
        "position_sigma_final_m": pos_sigma[-1].tolist(),
    }
    lines = [
        "# Bench test (paper Figures 9 to 12), data/bench.csv",
        "",
        f"{record.duration:.0f} s at rest, body {long_axis} vertical, true noise settings.",
        "",
        "| state | final error | final 1σ | observable |",
        "| --- | --- | --- | --- |",
    ]
    for i in range(3):
        observable = "no (vertical axis)" if i == vertical else "yes"
        lines.append(
            f"| gyro bias {names[i]} [°/s] | {rows['gyro_bias_error_deg_s'][i]:+.4f} | "
            f"{rows['gyro_bias_sigma_deg_s'][i]:.4f} | {observable} |"
        )
    for i in range(3):
        observable = "yes (pressure gauge)" if i == 2 else "no (drifts)"
        lines.append(
            f"| position {names[i]} [m] | {pos[-1, i] - truth.position_n[-1, i]:+.2f} | "
            f"{pos_sigma[-1, i]:.2f} | {observable} |"
        )
    (out / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "experiments" / "out" / "paper_bench")
    args = parser.parse_args()
    run(args.out)
    print((args.out / "table.md").read_text(encoding="utf-8"))
    print(f"figures written to {args.out}")


if __name__ == "__main__":
    main()
