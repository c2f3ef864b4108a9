"""The posterior report as one self-contained HTML file (figures embedded as PNG).

:func:`write_html` writes ``report.html``: the verdict and the intervals of the final
inclination, final depth and penetration, the launch's events, the predictive histograms,
the depth and inclination with their credible bands, a corner plot of each block's noise
levels, the chains' traces and diagnostics, and the settings.  Nothing is fetched from
elsewhere: the file can be mailed as it is.
"""

from __future__ import annotations

import base64
import html
import io
import math
import os
import textwrap
from typing import Any

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import MaxNLocator

import jaxins
from jaxins.launch_summary import format_probability, sigma_decimals
from jaxins.reconstruct_plots import mark_events
from tuning.report import HOLD_FRACTION, HOLD_SPREAD, QUANTITIES, PosteriorReport

__all__ = ["FIGURES", "figures", "render_html", "write_html"]

FIGURES = ("predictive", "bands", "corner_attitude", "corner_translation", "traces")

_TITLES = {
    "final_inclination_deg": ("Final inclination", "deg"),
    "final_depth_m": ("Final depth", "m"),
    "penetration_m": ("Penetration", "m"),
}


def _png(fig: Figure) -> str:
    FigureCanvasAgg(fig)
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=110)
    return base64.b64encode(buffer.getvalue()).decode("ascii")


def _predictive(report: PosteriorReport) -> Figure:
    fig = Figure(figsize=(11, 3.4), layout="tight")
    axes = fig.subplots(1, 3)
    for j, (ax, key) in enumerate(zip(axes, QUANTITIES, strict=True)):
        title, unit = _TITLES[key]
        interval = report.intervals[key]
        ax.set_title(title)
        ax.set_xlabel(unit)
        if interval is None:
            ax.text(0.5, 0.5, "not estimated", ha="center", transform=ax.transAxes)
            continue
        draws = report.predictive.pooled[j]
        ax.hist(draws, bins=60, density=True, color="tab:blue", alpha=0.6)
        ax.set_ylabel("density (relative)")
        ax.axvline(interval.median, color="k", lw=1.2)
        for lo, hi, style in (
            (interval.lo68, interval.hi68, "--"),
            (interval.lo95, interval.hi95, ":"),
        ):
            ax.axvline(lo, color="k", lw=0.9, ls=style)
            ax.axvline(hi, color="k", lw=0.9, ls=style)
        if key == "final_inclination_deg" and report.tolerance_deg <= interval.hi95 * 1.5:
            ax.axvline(report.tolerance_deg, color="tab:red", lw=1.5, label="tolerance")
            ax.legend(loc="upper right", fontsize=8)
        ax.set_yticks([])
        ax.ticklabel_format(axis="x", useOffset=False)
        # absolute values of many digits (a depth of 130.38 m): few ticks, or they overlap
        ax.xaxis.set_major_locator(MaxNLocator(4))
    return fig


def _bands(report: PosteriorReport) -> Figure:
    p = report.predictive
    fig = Figure(figsize=(11, 6.5), layout="tight")
    (ax_d, ax_z), (ax_i, ax_j) = fig.subplots(2, 2, gridspec_kw={"width_ratios": (2, 1)})
    values = report.reconstruction.values
    impact, stop = values.get("impact_time_s"), values.get("stop_time_s")
    prep = report.reconstruction.prepared
    depth = np.asarray(prep.inputs.depth)
    t_all = np.asarray(prep.inputs.t) - float(prep.inputs.t[0])
    finite = np.isfinite(depth)
    for ax, band, label in (
        (ax_d, p.depth_band, "depth (m, down)"),
        (ax_z, p.depth_band, "depth (m, down)"),
        (ax_i, p.inclination_band, "inclination (deg)"),
        (ax_j, p.inclination_band, "inclination (deg)"),
    ):
        ax.fill_between(p.t, band[0], band[4], color="tab:blue", alpha=0.2, lw=0, label="95 %")
        ax.fill_between(p.t, band[1], band[3], color="tab:blue", alpha=0.4, lw=0, label="68 %")
        ax.plot(p.t, band[2], color="tab:blue", lw=1.0, label="median")
        ax.set_ylabel(label)
        ax.set_xlabel("time from the first sample (s)")
        mark_events(ax, report.reconstruction, label=ax is ax_d)
    for ax in (ax_i, ax_j):
        ax.axhline(report.tolerance_deg, color="tab:red", lw=1.0, ls=":", label="tolerance")
    ax_i.legend(loc="upper left", fontsize=8)
    ax_d.plot(t_all[finite], depth[finite], ".", color="0.5", ms=2, label="gauge")
    ax_d.invert_yaxis()
    ax_d.legend(loc="lower left", fontsize=8)
    ax_d.set_title("Depth, posterior predictive")
    ax_i.set_title("Inclination, posterior predictive")
    # zooms: the final depth over the rest after the stop, the inclination through the stop
    if impact is not None and stop is not None:
        rows = (p.t >= stop) & np.all(np.isfinite(p.depth_band), axis=0)
        if rows.any():
            ax_z.set_xlim(stop - 0.5, p.t[-1])
            low, high = p.depth_band[0][rows].min(), p.depth_band[4][rows].max()
            pad = 0.2 * (high - low) + 1e-3
            ax_z.set_ylim(high + pad, low - pad)
            ax_z.ticklabel_format(axis="y", useOffset=False)
        window = (p.t >= impact - 0.3) & (p.t <= min(stop + 2.0 * (stop - impact), p.t[-1]))
        window &= np.all(np.isfinite(p.inclination_band), axis=0)
        if window.any():
            ax_j.set_xlim(p.t[window][0], p.t[window][-1])
            band = p.inclination_band[:, window]
            pad = 0.1 * (band.max() - band.min()) + 0.05
            ax_j.set_ylim(band.min() - pad, band.max() + pad)
    else:
        ax_z.invert_yaxis()
    ax_z.set_title("Final depth, rest after the stop (zoom)")
    ax_j.set_title("Inclination through the stop (zoom)")
    return fig


def _readable(label: str) -> str:
    """A tuning label (``gyro_noise_density`` or ``gyro_noise_density_x``) as its name and
    unit from :data:`jaxins.parameter_properties.PROPERTIES`."""
    from jaxins.parameter_properties import PROPERTIES

    name, axis = label, ""
    if name not in PROPERTIES and name[-2:] in ("_x", "_y", "_z"):
        name, axis = name[:-2], f" {name[-1]}"
    p = PROPERTIES.get(name)
    if p is None:
        return label.replace("_", " ")
    return f"{p.help}{axis} ({p.unit or '1'})"


def _corner(report: PosteriorReport, block: str) -> Figure:
    b = report.blocks[block]
    values = np.log10(b.values())
    center = np.log10(np.exp(b.center))
    # wrapped: a level's full name and unit is wider than its column
    labels = [textwrap.fill(f"log10 {_readable(label)}", 28) for label in b.labels]
    k = values.shape[1]
    fig = Figure(figsize=(2.3 * k + 0.5, 2.3 * k + 0.5), layout="tight")
    axes = np.atleast_2d(fig.subplots(k, k, squeeze=False))
    reference = np.log10(np.exp(b.parameters.reference))
    prior_sd = b.parameters.prior_sd / math.log(10.0)
    for i in range(k):
        for j in range(k):
            ax = axes[i, j]
            if j > i:
                ax.axis("off")
                continue
            if i == j:
                ax.hist(values[:, i], bins=40, density=True, color="tab:blue", alpha=0.6)
                ax.axvline(center[i], color="tab:red", lw=1.0)
                grid = np.linspace(*ax.get_xlim(), 200)
                if math.isfinite(prior_sd[i]):
                    prior = np.exp(-0.5 * ((grid - reference[i]) / prior_sd[i]) ** 2)
                    prior /= prior_sd[i] * math.sqrt(2 * math.pi)
                    ax.plot(grid, prior, color="0.4", lw=1.0, ls="--")
                ax.set_yticks([])
                if i == 0:
                    ax.set_ylabel("density (relative)", fontsize=8)
            else:
                ax.hist2d(values[:, j], values[:, i], bins=35, cmap="Blues")
                ax.plot(center[j], center[i], "+", color="tab:red", ms=10)
            if i == k - 1:
                ax.set_xlabel(labels[j], fontsize=8)
            if j == 0 and i > 0:
                ax.set_ylabel(labels[i], fontsize=8)
            ax.tick_params(labelsize=7)
    # wrapped to the figure's width: two levels make a narrow figure
    title = f"{block} block: posterior of the noise levels (red: optimum; dashed: prior)"
    fig.suptitle(textwrap.fill(title, max(30, int(12 * (2.3 * k + 0.5)))), fontsize=10)
    return fig


def _traces(report: PosteriorReport) -> Figure:
    rows = sum(len(b.labels) for b in report.blocks.values())
    fig = Figure(figsize=(11, 1.5 * rows + 0.5), layout="tight")
    axes = np.atleast_1d(fig.subplots(rows, 1))
    i = 0
    for name, b in report.blocks.items():
        chain = b.posterior.chain
        for j, label in enumerate(b.labels):
            ax = axes[i]
            ax.plot(chain[:, :, j] / math.log(10.0), color="k", lw=0.3, alpha=0.3)
            ax.axvline(b.posterior.burn, color="tab:red", lw=0.8, ls="--")
            ax.set_title(f"{name} block: log10 {_readable(label)}", fontsize=8, loc="left")
            ax.set_ylabel("log10 (in the title's unit)", fontsize=7)
            ax.tick_params(labelsize=7)
            i += 1
    axes[-1].set_xlabel("step (red: end of burn-in)")
    return fig


def figures(report: PosteriorReport) -> dict[str, Figure]:
    """The report's figures by name (:data:`FIGURES`)."""
    return {
        "predictive": _predictive(report),
        "bands": _bands(report),
        "corner_attitude": _corner(report, "attitude"),
        "corner_translation": _corner(report, "translation"),
        "traces": _traces(report),
    }


def _fmt(x: Any, digits: int) -> str:
    if x is None:
        return "–"
    if isinstance(x, float):
        return f"{x:.{digits}g}" if math.isfinite(x) else "–"
    return html.escape(str(x))


def _table(rows: list[list[Any]], header: list[str], *, digits: int = 6) -> str:
    """An HTML table; numbers with ``digits`` significant digits, text escaped."""
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join(
        "<tr>"
        + "".join(
            f"<td>{html.escape(c) if isinstance(c, str) else _fmt(c, digits)}</td>" for c in row
        )
        + "</tr>"
        for row in rows
    )
    return f"<table><tr>{head}</tr>{body}</table>"


def _verdict(report: PosteriorReport) -> str:
    """The one-glance verdict: the tolerance verdict and P, then inclination, penetration
    (of the IMU) and final depth with their 95 % intervals; ``NOT TRUSTWORTHY`` first when
    the chains or the reconstruction (a record run with ``--accept-inconsistent``) flag a
    problem."""
    p = report.p_inclination_over_tolerance
    tol = report.tolerance_deg
    parts = []
    for key, what in (
        ("final_inclination_deg", "final inclination"),
        ("penetration_m", "penetration of the IMU from the impact"),
        ("final_depth_m", "final depth of the IMU"),
    ):
        i, unit = report.intervals[key], "°" if key.endswith("deg") else " m"
        parts.append(
            f"{what} not estimated"
            if i is None
            else f"{what} {i.median:.2f}{unit} (95 % {i.lo95:.2f} to {i.hi95:.2f}{unit})"
        )
    text = "; ".join(parts) + "."
    if p is None:
        head = "UNKNOWN: the final inclination could not be estimated (see the notes). "
    else:
        chance = f"P(inclination > {tol:g}°) {format_probability(p, relation=True)}. "
        word = "WITHIN TOLERANCE" if p < 0.01 else "OUTSIDE TOLERANCE" if p > 0.99 else "MARGINAL"
        head = f"{word}: {chance}"
    distrust = report.reconstruction.prepared.distrust
    if distrust:
        head = f"{distrust}, otherwise {head}"
    elif not report.trustworthy:
        head = "NOT TRUSTWORTHY (see the warnings below), otherwise " + head
    return head + text[0].upper() + text[1:]


def render_html(report: PosteriorReport, *, record_name: str = "") -> str:
    """The report as an HTML document (a string)."""
    figs = {name: _png(fig) for name, fig in figures(report).items()}
    recon = report.reconstruction
    parts = [
        "<!DOCTYPE html><html><head><meta charset='utf-8'>",
        f"<title>jaxins report {html.escape(record_name)}</title>",
        "<style>body{font-family:sans-serif;max-width:1150px;margin:2em auto;color:#222}"
        "table{border-collapse:collapse;margin:0.5em 0 1.5em}td,th{border:1px solid #bbb;"
        "padding:3px 8px;text-align:right}th{background:#eee}img{max-width:100%}"
        ".warn{background:#fee;border:1px solid #c00;padding:0.5em}"
        ".verdict{font-size:1.2em;font-weight:bold;padding:0.5em;background:#eef}</style>",
        "</head><body>",
        f"<h1>Launch report: {html.escape(record_name)}</h1>",
        f"<p class='verdict' id='verdict'>{html.escape(_verdict(report))}</p>",
    ]
    for w in report.warnings:
        parts.append(f"<p class='warn'>Warning: {html.escape(w)}</p>")
    for note in report.notes:
        parts.append(f"<p class='warn'>Note: {html.escape(note)}</p>")
    # the first screen: the verdict and the launch (depth and inclination against time,
    # events, tolerance)
    parts.append(f"<img id='launch' src='data:image/png;base64,{figs['bands']}'>")
    rows = []
    for key in QUANTITIES:
        title, unit = _TITLES[key]
        i = report.intervals[key]
        if i is None:
            rows.append([f"{title} ({unit})", "not estimated", "", "", "", ""])
        else:
            rows.append(
                [f"{title} ({unit})"]
                + [f"{v:.3f}" for v in (i.median, i.lo68, i.hi68, i.lo95, i.hi95)]
            )
    parts.append("<h2>Final tilt and penetration</h2>")
    parts.append(
        _table(rows, ["quantity", "median", "68 % low", "68 % high", "95 % low", "95 % high"])
    )
    parts.append(
        "<p>Intervals of the posterior predictive: the spread from the uncertainty of the noise "
        "levels (emcee over the innovation likelihood) and from the sensor noise (the RTS "
        "smoother's covariance) both count.</p>"
    )
    parts.append(f"<img src='data:image/png;base64,{figs['predictive']}'>")
    parts.append("<h2>Launch events and reconstruction at the optimum</h2>")
    event_rows = []
    for key, label, digits in (
        ("release_time_s", "release (s)", 3),
        ("impact_time_s", "impact (s)", 4),
        ("stop_time_s", "stop (s)", 3),
        ("fall_time_s", "fall time (s)", 4),
        ("impact_speed_m_s", "impact speed (m/s)", 2),
        ("impact_depth_m", "depth at impact (m)", 2),
        ("peak_deceleration_g", "peak deceleration (g)", 2),
        ("tilt_azimuth_deg", "tilt azimuth (deg)", 1),
    ):
        # the value and its σ with the decimals the σ supports (two significant figures)
        value, sigma = recon.values.get(key), recon.sigma.get(key)
        d = sigma_decimals(sigma, 0) if sigma else digits
        event_rows.append([label] + ["–" if x is None else f"{x:.{d}f}" for x in (value, sigma)])
    if recon.gauge_lag is not None:
        lag, lag_sigma = recon.gauge_lag
        d = sigma_decimals(lag_sigma, 0)
        event_rows.append(
            ["depth gauge's lag behind the IMU (s)", f"{lag:.{d}f}", f"{lag_sigma:.{d}f}"]
        )
    parts.append(_table(event_rows, ["", "value", "1σ"]))
    parts.append("<h2>Posterior of the noise levels</h2>")
    for block in ("attitude", "translation"):
        b = report.blocks[block]
        values = b.values()
        rows = []
        for j, label in enumerate(b.labels):
            q = np.quantile(values[:, j], [0.5, 0.16, 0.84])
            rows.append([label, float(np.exp(b.center[j])), float(q[0]), float(q[1]), float(q[2])])
        parts.append(f"<h3>{block} block</h3>")
        parts.append(_table(rows, ["level (SI)", "optimum", "median", "16 %", "84 %"], digits=4))
        held = (report.held or {}).get(block)
        if held:
            terms = b.parameters.terms
            listed = ", ".join(
                f"{html.escape(name)} = {_fmt(float(v), 4)} {html.escape(terms[name].unit)}"
                for name, v in held.items()
            )
            parts.append(
                f"<p>Held at the optimum, not sampled: {listed}. Over the optimum ± "
                f"{HOLD_SPREAD:g} standard errors of each, no answer's value or σ moves by "
                f"{100 * HOLD_FRACTION:g} % of its σ (<code>--sample-all-levels</code> samples "
                "them too).</p>"
            )
        parts.append(f"<img src='data:image/png;base64,{figs['corner_' + block]}'>")
    parts.append("<h2>Convergence diagnostics</h2>")
    rows = []
    for name, b in report.blocks.items():
        post = b.posterior
        for j, label in enumerate(b.labels):
            rows.append(
                [
                    name,
                    label,
                    float(post.autocorr_time[j]),
                    float(post.chain.shape[0] / post.autocorr_time[j]),
                ]
            )
    header = ["block", "parameter", "autocorrelation time (steps)", "chain / τ"]
    parts.append(_table(rows, header, digits=3))  # diagnostics: three digits suffice
    rows = [
        [
            name,
            int(b.posterior.chain.shape[1]),
            int(b.posterior.chain.shape[0]),
            f"{b.posterior.proposal}, after {b.posterior.adaptation_steps} steps of adaptation",
            float(b.posterior.acceptance.mean()),
            float(b.posterior.chain_in_tau),
            int(b.posterior.burn),
            int(b.posterior.thin),
            int(b.posterior.samples.shape[0]),
            float(b.posterior.seconds),
            f"{b.speedup['speedup']:.1f}x ({b.speedup['speedup_one_thread']:.1f}x on one thread"
            + (
                "; walker by walker timed in a process with XLA's default options)"
                if b.speedup.get("walker_by_walker_process") == "own"
                else ")"
            ),
            "yes" if b.posterior.trustworthy else "NO",
        ]
        for name, b in report.blocks.items()
    ]
    parts.append(
        _table(
            rows,
            [
                "block",
                "walkers",
                "steps",
                "moves",
                "acceptance",
                "chain / max τ",
                "burn-in",
                "thin",
                "retained",
                "seconds",
                "vectorised speed-up",
                "trustworthy",
            ],
            digits=3,
        )
    )
    parts.append(f"<img src='data:image/png;base64,{figs['traces']}'>")
    s = report.settings
    parts.append("<h2>Settings</h2>")
    settings_rows = [
        ["source of the optimum", report.source],
        ["walkers", s.walkers],
        ["most steps", s.steps],
        ["target chain length (autocorrelation times)", s.min_autocorr_times],
        ["predictive samples (one per cell of equal posterior mass)", s.predictive],
        [
            "levels no answer depends on",
            "held at the optimum" if s.hold_insensitive else "sampled (--sample-all-levels)",
        ],
        ["seed", s.seed],
        ["tolerance (deg)", report.tolerance_deg],
        ["long axis", recon.prepared.settings.long_axis],
        [
            "IMU samples read as",
            recon.prepared.settings.imu_response.describe(recon.prepared.record.sample_rate),
        ],
        ["Allan prior σ (ln)", s.tune.allan_prior_sd],
        ["jaxins version", jaxins.__version__],
    ]
    for block, levels in report.optimum.items():
        for name, value in levels.items():
            settings_rows.append([f"{block}: {name} at the optimum (SI)", value])
    for stage, seconds in report.timing.items():
        settings_rows.append([f"time: {stage} (s)", seconds])
    parts.append(_table(settings_rows, ["setting", "value"]))
    parts.append("</body></html>")
    return "\n".join(parts)


def write_html(
    report: PosteriorReport, out_dir: str | os.PathLike[str], *, record_name: str = ""
) -> str:
    """Write ``report.html`` into ``out_dir`` (created if needed); returns its path."""
    os.makedirs(out_dir, exist_ok=True)
    path = os.path.join(os.fspath(out_dir), "report.html")
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(render_html(report, record_name=record_name))
    return path
