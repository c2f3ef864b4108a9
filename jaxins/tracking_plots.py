"""The figure of ``jaxins track``: attitude with ±2σ bands, the rests, and the path where it is
estimated (matplotlib's object API, no pyplot state)."""

from __future__ import annotations

import os

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from jaxins import rest as rest_mod
from jaxins.tracking import TrackResult

__all__ = ["save_figures", "track_figure"]


def _band(ax, t, y, sigma, colour, label) -> None:
    ax.plot(t, y, color=colour, lw=1.0, label=label)
    ax.fill_between(t, y - 2 * sigma, y + 2 * sigma, color=colour, alpha=0.25, lw=0)


def _shade_rests(ax, t, rest, *, label: bool) -> None:
    for i, (a, b) in enumerate(rest_mod.intervals(rest)):
        ax.axvspan(t[a], t[b - 1], color="0.85", lw=0, label="rest" if label and i == 0 else None)


def track_figure(result: TrackResult) -> Figure:
    """Inclination and roll/pitch/yaw (deg, ±2σ) against time with the rests shaded; the
    horizontal path and the height where the position is estimated."""
    cols = result.trajectory
    t = cols["t"] - cols["t"][0]
    rows = 3 if result.position else 2
    fig = Figure(figsize=(10, 3.0 * rows), layout="constrained")
    axes = fig.subplots(rows, 1 if not result.position else 2, squeeze=False)
    ax = axes[0, 0]
    _shade_rests(ax, t, result.rest, label=True)
    _band(ax, t, cols["inclination_deg"], cols["inclination_deg_sigma"], "tab:blue", "inclination")
    ax.set_ylabel(f"inclination of body {result.settings.long_axis} (deg)")
    ax.set_title("inclination ±2σ")
    ax.legend(loc="best", fontsize=8)
    ax = axes[1, 0]
    _shade_rests(ax, t, result.rest, label=False)
    for name, colour in (("roll", "tab:orange"), ("pitch", "tab:green"), ("yaw", "tab:purple")):
        angle = cols[f"{name}_deg"]
        if name == "roll":  # yaw is unwrapped in the columns already; roll wraps at ±180°
            angle = np.degrees(np.unwrap(np.radians(angle)))
        _band(ax, t, angle, cols[f"{name}_deg_sigma"], colour, name)
    ax.set_ylabel("angle (deg; yaw from the initial heading)")
    ax.set_title("roll, pitch, yaw (z-y-x, unwrapped) ±2σ")
    ax.legend(loc="best", fontsize=8)
    for ax in axes[:, 0]:
        ax.set_xlabel("time from the first sample (s)")
        ax.grid(alpha=0.3)
    bands = "±2σ" if result.position_sigma else "(σ withheld: see the notes)"
    if result.position:
        top = axes[0, 1]
        top.plot(cols["x"], cols["y"], lw=1.0, color="tab:blue", label="path")
        top.plot(cols["x"][:1], cols["y"][:1], "o", color="tab:green", label="start")
        top.plot(cols["x"][-1:], cols["y"][-1:], "s", color="tab:red", label="end")
        top.set_aspect("equal", adjustable="datalim")
        top.set_xlabel("x (m, initial heading)")
        top.set_ylabel("y (m)")
        top.set_title("path seen from above")
        top.legend(loc="best", fontsize=8)
        side = axes[1, 1]
        _shade_rests(side, t, result.rest, label=False)
        _band(side, t, cols["z"], cols["z_sigma"], "tab:blue", "z")
        side.set_xlabel("time from the first sample (s)")
        side.set_ylabel("height z (m, up)")
        side.set_title(f"height {bands}")
        speed = axes[2, 1]
        v = np.sqrt(sum(cols[f"{a}_body"] ** 2 for a in "uvw"))
        speed.plot(t, v, lw=1.0, color="tab:green", label="speed")
        speed.set_xlabel("time from the first sample (s)")
        speed.set_ylabel("speed (m/s)")
        speed.set_title("speed")
        ax = axes[2, 0]
        _shade_rests(ax, t, result.rest, label=False)
        for a, colour in zip("xyz", ("tab:orange", "tab:green", "tab:blue"), strict=True):
            _band(ax, t, cols[a] - cols[a][0], cols[f"{a}_sigma"], colour, a)
        ax.set_xlabel("time from the first sample (s)")
        ax.set_ylabel("position from the start (m)")
        ax.set_title(f"position {bands}")
        ax.legend(loc="best", fontsize=8)
        for ax in axes[:, 1]:
            ax.grid(alpha=0.3)
    source = os.path.basename(result.record.source or "record")
    which = "smoothed" if result.settings.smooth else "forward filter"
    fig.suptitle(f"Track: {source} ({which}; aids: {', '.join(result.aids)})", fontsize=10)
    return fig


def save_figures(
    result: TrackResult, folder: str | os.PathLike[str], *, fmt: str = "png", dpi: int = 110
) -> list[str]:
    """Write ``folder/track.fmt``; returns the paths written."""
    os.makedirs(folder, exist_ok=True)
    fig = track_figure(result)
    path = os.path.join(os.fspath(folder), f"track.{fmt}")
    FigureCanvasAgg(fig)
    fig.savefig(path, dpi=dpi)
    return [path]
