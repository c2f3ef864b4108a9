"""Figures of a reconstruction (matplotlib, Agg backend; PNG by default).

:func:`save_figures` writes, into a folder:

* ``depth_velocity``: depth with its ±2σ band and the gauge samples, the gauge's residuals
  against it (where the band is visible), and the velocity with depth's sign convention
  (horizontal x, y and down, positive down) and the speed;
* ``attitude``: the paper's Euler angles φ (precession) and ψ (spin), unwrapped so that a
  turn through ±180° draws no jump, and the inclination θ with its ±2σ band and the
  tolerance (as the paper's Figure 14);
* ``biases``: gyro-bias estimates ±2σ (as Figure 13) and, with the 10-state attitude block,
  the accelerometer biases;
* ``innovations``: the residues (eq. 25) of the gravity, depth and zero-velocity updates
  with their ±2σ bands (``±2√S``);
* ``gain``: the norm of the Kalman gain of each update.

Every figure has a title naming the record; dashed vertical lines mark release (green),
impact (red) and stop (black), named in the legend of its first panel.  Times are s from
the record's first stamp.  A record of more than :data:`PLOT_SAMPLES` samples is drawn at
every sample of the launch and at a regular subset elsewhere (:func:`plot_rows`), which
the title says.
"""

from __future__ import annotations

import math
import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jaxins import quaternion as quat
from jaxins.attitude import ATTITUDE_STATE
from jaxins.reconstruct import Reconstruction

__all__ = ["FIGURES", "PLOT_SAMPLES", "figures", "mark_events", "plot_rows", "save_figures"]

FIGURES = ("depth_velocity", "attitude", "biases", "innovations", "gain")
_DEG = 180.0 / math.pi
_EVENTS = (("release_time_s", "tab:green"), ("impact_time_s", "tab:red"), ("stop_time_s", "k"))
#: a record of more samples than this is drawn at every sample from 10 s before the release
#: to 10 s after the stop, and at a regular subset elsewhere (this many in all)
PLOT_SAMPLES = 100_000
_LAUNCH_MARGIN_S = 10.0


def plot_rows(recon: Reconstruction) -> tuple[slice | np.ndarray, int]:
    """The samples the figures draw and the stride outside the launch (1: every sample)."""
    t = np.asarray(recon.prepared.inputs.t)
    n = t.size
    if n <= PLOT_SAMPLES:
        return slice(None), 1
    rel = t - t[0]
    start, stop = recon.values["release_time_s"], recon.values["stop_time_s"]
    launch = np.zeros(n, dtype=bool)
    if start is not None and stop is not None:
        launch = (rel >= start - _LAUNCH_MARGIN_S) & (rel <= stop + _LAUNCH_MARGIN_S)
    stride = max(1, -(-(n - int(launch.sum())) // max(PLOT_SAMPLES - int(launch.sum()), 1)))
    every = np.zeros(n, dtype=bool)
    every[::stride] = True
    every[-1] = True
    return np.flatnonzero(launch | every), stride


class _Drawn:
    """What the figures draw: the trajectory and the filters' per-sample values at
    :func:`plot_rows`, times in s from the record's first stamp."""

    def __init__(self, recon: Reconstruction) -> None:
        self.recon = recon
        self.rows, self.stride = plot_rows(recon)
        self.traj = recon.trajectory(self.rows)
        self.t = self.traj["t"] - float(recon.prepared.inputs.t[0])

    def __getattr__(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self.recon.core, name))[self.rows]

    def gauge(self) -> np.ndarray:
        return np.asarray(self.recon.prepared.inputs.depth)[self.rows]

    def euler_deg(self) -> np.ndarray:
        q = self.recon.core.attitude_x[self.rows][:, ATTITUDE_STATE.quaternion]
        long_axis = self.recon.prepared.settings.long_axis
        return np.degrees(np.asarray(quat.euler_from_quaternion(q, long_axis)))


def mark_events(ax, recon: Reconstruction, *, label: bool = False) -> None:
    """Dashed vertical lines at the release (green), impact (red) and stop (black); with
    ``label`` they are named for the legend."""
    for key, colour in _EVENTS:
        value = recon.values[key]
        if value is not None:
            name = key.removesuffix("_time_s") if label else None
            ax.axvline(value, color=colour, lw=0.8, ls="--", alpha=0.7, label=name)


def _title(fig: Figure, drawn: _Drawn, what: str, *, mode: bool = True) -> None:
    """``what: record (smoothed | forward filter)``; ``mode=False`` for the forward filters'
    own quantities (innovations, gains).  A long record's says which samples are drawn."""
    recon = drawn.recon
    source = os.path.basename(recon.prepared.record.source or "record")
    which = "smoothed" if recon.prepared.settings.smoothed else "forward filter"
    title = f"{what}: {source}" + (f" ({which})" if mode else "")
    if drawn.stride > 1:
        title += (
            f"\nevery sample from {_LAUNCH_MARGIN_S:g} s before the release to "
            f"{_LAUNCH_MARGIN_S:g} s after the stop, one in {drawn.stride} elsewhere"
        )
    fig.suptitle(title, fontsize=10)


def _band(ax, t, y, sigma, colour, label) -> None:
    ax.plot(t, y, color=colour, lw=1.0, label=label)
    ax.fill_between(t, y - 2 * sigma, y + 2 * sigma, color=colour, alpha=0.25, lw=0)


def _only(mask: np.ndarray, y: np.ndarray) -> np.ndarray:
    y = np.array(y, dtype=float)
    y[~mask] = np.nan
    return y


def _depth_velocity(drawn: _Drawn) -> Figure:
    recon, traj, t = drawn.recon, drawn.traj, drawn.t
    prep = recon.prepared
    fig = Figure(figsize=(9, 9), layout="tight")
    ax1, ax_res, ax2 = fig.subplots(3, 1, sharex=True, height_ratios=(2, 1, 2))
    mark_events(ax1, recon, label=True)
    if prep.has_depth:
        _band(ax1, t, traj["depth"], traj["depth_sigma"], "tab:blue", "depth ±2σ")
        gauge = drawn.gauge()
        ax1.plot(t, gauge, ".", ms=2, color="0.5", label="gauge")
        ax1.set_ylabel("depth (m, positive down)")
        ax1.invert_yaxis()
        # at full scale a band of centimetres over a fall of 100 m is invisible
        ax_res.fill_between(
            t, -2 * traj["depth_sigma"], 2 * traj["depth_sigma"], color="tab:blue", alpha=0.25
        )
        ax_res.plot(t, gauge - traj["depth"], ".", ms=2, color="0.5")
        ax_res.axhline(0.0, color="tab:blue", lw=0.8)
        ax_res.set_ylabel("gauge − estimate (m)")
    else:
        _band(ax1, t, -traj["z"], traj["z_sigma"], "tab:blue", "depth below the start ±2σ")
        ax1.set_ylabel("depth below the start (m, positive down)")
        ax1.invert_yaxis()
        ax_res.set_ylabel("gauge − estimate (m)")
        ax_res.text(
            0.5, 0.5, "no depth gauge", ha="center", va="center", transform=ax_res.transAxes
        )
    ax1.legend(loc="best", fontsize=8)
    down = {"vx": traj["vx"], "vy": traj["vy"], "v down": -traj["vz"]}
    for (name, v), key, colour in zip(
        down.items(), ("vx", "vy", "vz"), ("tab:orange", "tab:green", "tab:blue"), strict=True
    ):
        _band(ax2, t, v, traj[key + "_sigma"], colour, name)
    speed = np.sqrt(traj["vx"] ** 2 + traj["vy"] ** 2 + traj["vz"] ** 2)
    ax2.plot(t, speed, color="k", lw=0.8, label="speed")
    ax2.set_ylabel("velocity (m/s; x, y horizontal, down positive)")
    ax2.set_xlabel("t (s)")
    ax2.legend(loc="best", fontsize=8)
    for ax in (ax1, ax_res, ax2):
        if ax is not ax1:
            mark_events(ax, recon)
        ax.grid(alpha=0.3)
    _title(fig, drawn, "Depth and velocity")
    return fig


def _attitude(drawn: _Drawn) -> Figure:
    recon, traj, t = drawn.recon, drawn.traj, drawn.t
    euler = drawn.euler_deg()
    fig = Figure(figsize=(9, 7), layout="tight")
    axes = fig.subplots(3, 1, sharex=True)
    mark_events(axes[0], recon, label=True)
    for ax, values, label in zip(
        axes[:2],
        euler.T[[0, 2]],
        ("φ precession (°, unwrapped)", "ψ spin (°, unwrapped)"),
        strict=True,
    ):
        ax.plot(t, np.degrees(np.unwrap(np.radians(values))), lw=0.8, label=label.split(" (")[0])
        ax.set_ylabel(label)
    axes[0].legend(loc="best", fontsize=8)
    _band(axes[2], t, traj["inclination_deg"], traj["inclination_deg_sigma"], "tab:red", "θ ±2σ")
    tol = recon.prepared.settings.tolerance_deg
    axes[2].axhline(tol, color="k", lw=0.8, ls=":", label=f"tolerance {tol:g}°")
    axes[2].set_ylabel("θ inclination (°)")
    axes[2].set_xlabel("t (s)")
    axes[2].legend(loc="best", fontsize=8)
    for ax in axes:
        if ax is not axes[0]:
            mark_events(ax, recon)
        ax.grid(alpha=0.3)
    _title(fig, drawn, "Attitude (the paper's z-x-z angles of the pile)")
    return fig


def _biases(drawn: _Drawn) -> Figure:
    recon, core, t = drawn.recon, drawn, drawn.t
    prep = recon.prepared
    x = core.attitude_x
    layout = ATTITUDE_STATE
    ten = layout.has_accel_bias(x)
    fig = Figure(figsize=(9, 6 if ten else 3.5), layout="tight")
    axes = np.atleast_1d(fig.subplots(2 if ten else 1, 1, sharex=True))
    colours = ("tab:orange", "tab:green", "tab:blue")
    sig = np.sqrt(np.maximum(core.attitude_bias_variance, 0.0))
    first = layout.quaternion.stop  # the variances kept start after the quaternion

    def sigma(part: slice) -> np.ndarray:
        return sig[:, part.start - first : part.stop - first]

    gyro, gyro_s = x[:, layout.gyro_bias] * _DEG, sigma(layout.gyro_bias) * _DEG
    for i, axis in enumerate("xyz"):
        _band(axes[0], t, gyro[:, i], gyro_s[:, i], colours[i], f"gyro {axis}")
    axes[0].set_ylabel("gyro bias (°/s)")
    if ten:
        mg = 1e3 / prep.settings.g
        accel, accel_s = x[:, layout.accel_bias] * mg, sigma(layout.accel_bias) * mg
        for i, axis in enumerate("xyz"):
            _band(axes[1], t, accel[:, i], accel_s[:, i], colours[i], f"accel {axis}")
        axes[1].set_ylabel("accelerometer bias (mg)")
    axes[-1].set_xlabel("t (s)")
    for i, ax in enumerate(axes):
        mark_events(ax, recon, label=i == 0)
        ax.legend(loc="best", fontsize=8)
        ax.grid(alpha=0.3)
    _title(fig, drawn, "Bias estimates ±2σ")
    return fig


def _innovations(drawn: _Drawn) -> Figure:
    recon, core, t = drawn.recon, drawn, drawn.t
    fig = Figure(figsize=(9, 9), layout="tight")
    axes = fig.subplots(5, 1, sharex=True)
    used = core.gravity_accepted
    for i, axis in enumerate("xyz"):
        ax = axes[i]
        band = 2 * np.sqrt(core.gravity_variance[:, i])
        ax.plot(t, _only(used, core.gravity_innovation[:, i]), ".", ms=1.5, color="tab:blue")
        ax.plot(t, _only(used, band), color="tab:red", lw=0.8)
        ax.plot(t, _only(used, -band), color="tab:red", lw=0.8)
        ax.set_ylabel(f"gravity {axis} (m/s²)")
    used = core.depth_accepted
    band = 2 * np.sqrt(core.depth_variance[used, 0])  # gauge samples only (sparser than the IMU)
    axes[3].plot(t[used], core.depth_innovation[used, 0], ".", ms=2, color="tab:blue")
    axes[3].plot(t[used], band, color="tab:red", lw=0.8)
    axes[3].plot(t[used], -band, color="tab:red", lw=0.8)
    axes[3].set_ylabel("depth (m)")
    used = core.zupt_accepted
    for i, colour in enumerate(("tab:orange", "tab:green", "tab:blue")):
        axes[4].plot(t, _only(used, core.zupt_innovation[:, i]), ".", ms=1.5, color=colour)
    band = 2 * np.sqrt(np.max(core.zupt_variance, axis=1))
    axes[4].plot(t, _only(used, band), color="tab:red", lw=0.8)
    axes[4].plot(t, _only(used, -band), color="tab:red", lw=0.8)
    axes[4].set_ylabel("ZUPT (m/s)")
    axes[4].set_xlabel("t (s)")
    for i, ax in enumerate(axes):
        mark_events(ax, recon, label=i == 0)
        ax.grid(alpha=0.3)
    _legend(axes[0], loc="upper right")
    _title(
        fig, drawn, "Innovations (residues, eq. 25) of the forward filters, ±2σ bands", mode=False
    )
    return fig


def _legend(ax, *, loc: str) -> None:
    """A legend where something is labelled (a record without events marks nothing)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc=loc, fontsize=8)


def _gain(drawn: _Drawn) -> Figure:
    recon, core, t = drawn.recon, drawn, drawn.t
    fig = Figure(figsize=(9, 6), layout="tight")
    axes = fig.subplots(3, 1, sharex=True)
    for ax, gain, used, label in (
        (axes[0], core.gravity_gain, core.gravity_accepted, "gravity"),
        (axes[1], core.depth_gain, core.depth_accepted, "depth"),
        (axes[2], core.zupt_gain, core.zupt_accepted, "ZUPT"),
    ):
        ax.semilogy(t, _only(used, gain), ".", ms=1.5)
        ax.set_ylabel(f"|K| {label} (SI)")
        mark_events(ax, recon, label=ax is axes[0])
        ax.grid(alpha=0.3)
    _legend(axes[0], loc="upper right")
    axes[2].set_xlabel("t (s)")
    _title(fig, drawn, "Norm of the Kalman gain of each forward update", mode=False)
    return fig


def figures(recon: Reconstruction) -> dict[str, Figure]:
    """The figures of :data:`FIGURES`, by name."""
    drawn = _Drawn(recon)
    return {
        "depth_velocity": _depth_velocity(drawn),
        "attitude": _attitude(drawn),
        "biases": _biases(drawn),
        "innovations": _innovations(drawn),
        "gain": _gain(drawn),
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
