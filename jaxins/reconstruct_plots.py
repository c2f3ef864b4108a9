"""Figures of a reconstruction (matplotlib, Agg backend; PNG by default).

:func:`save_figures` writes, into a folder:

* ``depth_velocity``: depth with its ±2σ band and the gauge samples; velocity in the
  navigation frame and the speed;
* ``attitude``: the paper's Euler angles φ (precession), θ (inclination), ψ (spin) and the
  inclination with its ±2σ band (as the paper's Figure 14);
* ``biases``: gyro-bias estimates ±2σ (as Figure 13) and, with the 10-state attitude block,
  the accelerometer biases;
* ``innovations``: the residues (eq. 25) of the gravity, depth and zero-velocity updates
  with their ±2σ bands (``±2√S``);
* ``gain``: the norm of the Kalman gain of each update.

Vertical lines mark release, impact and stop.  Times are s from the record's first stamp.
"""

from __future__ import annotations

import math
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jaxins.reconstruct import Reconstruction

__all__ = ["FIGURES", "figures", "mark_events", "save_figures"]

FIGURES = ("depth_velocity", "attitude", "biases", "innovations", "gain")
_DEG = 180.0 / math.pi
_EVENTS = (("release_time_s", "tab:green"), ("impact_time_s", "tab:red"), ("stop_time_s", "k"))


def mark_events(ax, recon: Reconstruction) -> None:
    """Dashed vertical lines at the release (green), impact (red) and stop (black)."""
    for key, colour in _EVENTS:
        value = recon.values[key]
        if value is not None:
            ax.axvline(value, color=colour, lw=0.8, ls="--", alpha=0.7)


def _band(ax, t, y, sigma, colour, label) -> None:
    ax.plot(t, y, color=colour, lw=1.0, label=label)
    ax.fill_between(t, y - 2 * sigma, y + 2 * sigma, color=colour, alpha=0.25, lw=0)


def _only(mask: np.ndarray, y: np.ndarray) -> np.ndarray:
    y = np.array(y, dtype=float)
    y[~mask] = np.nan
    return y


def _depth_velocity(recon: Reconstruction) -> Figure:
    traj = recon.trajectory()
    prep = recon.prepared
    t = traj["t"] - traj["t"][0]
    fig = Figure(figsize=(9, 7), layout="tight")
    ax1, ax2 = fig.subplots(2, 1, sharex=True)
    if prep.has_depth:
        _band(ax1, t, traj["depth"], traj["depth_sigma"], "tab:blue", "depth ±2σ")
        gauge = np.asarray(prep.inputs.depth)
        ax1.plot(t, gauge, ".", ms=2, color="0.5", label="gauge")
        ax1.set_ylabel("depth (m, down)")
        ax1.invert_yaxis()
    else:
        _band(ax1, t, traj["z"], traj["z_sigma"], "tab:blue", "z relative to the start ±2σ")
        ax1.set_ylabel("z (m, up)")
    ax1.legend(loc="best", fontsize=8)
    for name, colour in (("vx", "tab:orange"), ("vy", "tab:green"), ("vz", "tab:blue")):
        _band(ax2, t, traj[name], traj[name + "_sigma"], colour, name)
    speed = np.sqrt(traj["vx"] ** 2 + traj["vy"] ** 2 + traj["vz"] ** 2)
    ax2.plot(t, speed, color="k", lw=0.8, label="speed")
    ax2.set_ylabel("velocity, navigation frame (m/s)")
    ax2.set_xlabel("t (s)")
    ax2.legend(loc="best", fontsize=8)
    for ax in (ax1, ax2):
        mark_events(ax, recon)
        ax.grid(alpha=0.3)
    return fig


def _attitude(recon: Reconstruction) -> Figure:
    traj = recon.trajectory()
    t = traj["t"] - traj["t"][0]
    euler = recon.euler_deg
    fig = Figure(figsize=(9, 8), layout="tight")
    axes = fig.subplots(4, 1, sharex=True)
    for ax, values, label in zip(
        axes[:3], euler.T, ("φ precession (°)", "θ inclination (°)", "ψ spin (°)"), strict=True
    ):
        ax.plot(t, values, lw=0.8)
        ax.set_ylabel(label)
    _band(axes[3], t, traj["inclination_deg"], traj["inclination_deg_sigma"], "tab:red", "±2σ")
    tol = recon.prepared.settings.tolerance_deg
    axes[3].axhline(tol, color="k", lw=0.8, ls=":", label=f"tolerance {tol:g}°")
    axes[3].set_ylabel("inclination (°)")
    axes[3].set_xlabel("t (s)")
    axes[3].legend(loc="best", fontsize=8)
    for ax in axes:
        mark_events(ax, recon)
        ax.grid(alpha=0.3)
    return fig


def _biases(recon: Reconstruction) -> Figure:
    core, prep = recon.core, recon.prepared
    t = np.asarray(prep.inputs.t) - float(prep.inputs.t[0])
    x, P = core.attitude_x, core.attitude_P
    ten = x.shape[1] == 10
    fig = Figure(figsize=(9, 6 if ten else 3.5), layout="tight")
    axes = np.atleast_1d(fig.subplots(2 if ten else 1, 1, sharex=True))
    colours = ("tab:orange", "tab:green", "tab:blue")
    sig = np.sqrt(np.maximum(np.diagonal(P, axis1=1, axis2=2), 0.0))
    for i, axis in enumerate("xyz"):
        _band(axes[0], t, x[:, 4 + i] * _DEG, sig[:, 4 + i] * _DEG, colours[i], f"gyro {axis}")
    axes[0].set_ylabel("gyro bias (°/s)")
    if ten:
        mg = 1e3 / prep.settings.g
        for i, axis in enumerate("xyz"):
            _band(axes[1], t, x[:, 7 + i] * mg, sig[:, 7 + i] * mg, colours[i], f"accel {axis}")
        axes[1].set_ylabel("accelerometer bias (mg)")
    axes[-1].set_xlabel("t (s)")
    for ax in axes:
        mark_events(ax, recon)
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    return fig


def _innovations(recon: Reconstruction) -> Figure:
    core, prep = recon.core, recon.prepared
    t = np.asarray(prep.inputs.t) - float(prep.inputs.t[0])
    fig = Figure(figsize=(9, 9), layout="tight")
    axes = fig.subplots(5, 1, sharex=True)
    used = core.gravity_accepted
    for i, axis in enumerate("xyz"):
        ax = axes[i]
        band = 2 * np.sqrt(core.gravity_S[:, i, i])
        ax.plot(t, _only(used, core.gravity_innovation[:, i]), ".", ms=1.5, color="tab:blue")
        ax.plot(t, _only(used, band), color="tab:red", lw=0.8)
        ax.plot(t, _only(used, -band), color="tab:red", lw=0.8)
        ax.set_ylabel(f"gravity {axis} (m/s²)")
    used = core.depth_accepted
    band = 2 * np.sqrt(core.depth_S[used, 0, 0])  # gauge samples only (sparser than the IMU)
    axes[3].plot(t[used], core.depth_innovation[used, 0], ".", ms=2, color="tab:blue")
    axes[3].plot(t[used], band, color="tab:red", lw=0.8)
    axes[3].plot(t[used], -band, color="tab:red", lw=0.8)
    axes[3].set_ylabel("depth (m)")
    used = core.zupt_accepted
    for i, colour in enumerate(("tab:orange", "tab:green", "tab:blue")):
        axes[4].plot(t, _only(used, core.zupt_innovation[:, i]), ".", ms=1.5, color=colour)
    band = 2 * np.sqrt(np.max(np.diagonal(core.zupt_S, axis1=1, axis2=2), axis=1))
    axes[4].plot(t, _only(used, band), color="tab:red", lw=0.8)
    axes[4].plot(t, _only(used, -band), color="tab:red", lw=0.8)
    axes[4].set_ylabel("ZUPT (m/s)")
    axes[4].set_xlabel("t (s)")
    axes[0].set_title("innovations (residues, eq. 25) of the forward filters with ±2σ bands")
    for ax in axes:
        mark_events(ax, recon)
        ax.grid(alpha=0.3)
    return fig


def _gain(recon: Reconstruction) -> Figure:
    core, prep = recon.core, recon.prepared
    t = np.asarray(prep.inputs.t) - float(prep.inputs.t[0])
    fig = Figure(figsize=(9, 6), layout="tight")
    axes = fig.subplots(3, 1, sharex=True)
    for ax, gain, used, label in (
        (axes[0], core.gravity_gain, core.gravity_accepted, "gravity"),
        (axes[1], core.depth_gain, core.depth_accepted, "depth"),
        (axes[2], core.zupt_gain, core.zupt_accepted, "ZUPT"),
    ):
        ax.semilogy(t, _only(used, gain), ".", ms=1.5)
        ax.set_ylabel(f"|K| {label}")
        mark_events(ax, recon)
        ax.grid(alpha=0.3)
    axes[2].set_xlabel("t (s)")
    return fig


def figures(recon: Reconstruction) -> dict[str, Figure]:
    """The figures of :data:`FIGURES`, by name."""
    return {
        "depth_velocity": _depth_velocity(recon),
        "attitude": _attitude(recon),
        "biases": _biases(recon),
        "innovations": _innovations(recon),
        "gain": _gain(recon),
    }


def save_figures(
    recon: Reconstruction, folder: str | os.PathLike[str], *, fmt: str = "png", dpi: int = 110
) -> list[str]:
    """Write each figure as ``folder/NAME.fmt``; returns the paths written."""
    os.makedirs(folder, exist_ok=True)
    paths = []
    for name, fig in figures(recon).items():
        path = os.path.join(os.fspath(folder), f"{name}.{fmt}")
        FigureCanvasAgg(fig)
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
