"""The summary an engineer reads after a launch (``summary.md`` of ``jaxins reconstruct``):
the answers at a glance with their 95 % intervals, the verdict, values ± 1σ, the events, the
noise levels used and the notes; and the number formats the reports share (a value with
the decimals its σ needs, a probability written as a bound where no Gaussian tail tells it
from 0 or 1).
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from typing import Any

import numpy as np

from jaxins import quaternion as quat
from jaxins import reconstruct as rc
from jaxins.sampling import SampleResponse

__all__ = ["format_probability", "format_value", "sigma_decimals", "summary_markdown"]


def format_probability(p: float, *, relation: bool = False) -> str:
    """A probability as the reports print it: below 1e-6 (or above 1 - 1e-6) neither a
    Gaussian tail nor a Monte Carlo tells it from 0 (or 1), so it is written as a bound;
    ``relation`` puts ``= `` before a value (``P(...) = 0.012``, ``P(...) < 1e-6``)."""
    text = "< 1e-6" if p < 1e-6 else ("> 1 - 1e-6" if p > 1 - 1e-6 else f"{p:.3g}")
    return f"= {text}" if relation and text[0] not in "<>" else text


def sigma_decimals(sigma: float | None, digits: int) -> int:
    """At least ``digits`` decimals, more where ``sigma`` needs them for two significant
    figures (the decimals a value and its σ are printed with)."""
    return max(digits, 1 - math.floor(math.log10(abs(sigma)))) if sigma else digits


def format_value(value: Any, sigma: Any, unit: str, digits: int = 3) -> str:
    """``value ± sigma unit`` with at least ``digits`` decimals, more where the σ needs them
    to show two significant figures (a σ never prints as ``0.00``)."""
    if value is None:
        return "not estimated"
    sigmas = [] if sigma is None else sigma if isinstance(sigma, list) else [sigma]
    positive = [abs(e) for e in sigmas if e]
    if positive:
        digits = sigma_decimals(min(positive), digits)
    if isinstance(value, list):
        inner = ", ".join(f"{v:.{digits}f}" for v in value)
        err = "" if sigma is None else " ± (" + ", ".join(f"{e:.{digits}f}" for e in sigma) + ")"
        return f"({inner}){err} {unit}"
    err = "" if sigma is None else f" ± {sigma:.{digits}f}"
    return f"{value:.{digits}f}{err} {unit}"


def _glance(recon: rc.Reconstruction) -> list[str]:
    """The answer in one glance: inclination, penetration (saying of which point) and final
    depth with 95 % intervals (±1.96σ; the inclination's from
    :func:`jaxins.reconstruct.inclination_interval`), and P(inclination > tolerance)."""
    v, e, s = recon.values, recon.sigma, recon.prepared.settings
    tip = "tip_penetration_m" in v
    rows = (
        ("final inclination", "final_inclination_deg", "°", 3),
        (
            "penetration of the " + ("tip" if tip else "IMU") + ", from the impact",
            "tip_penetration_m" if tip else "penetration_m",
            "m",
            2,
        ),
        ("final depth of the IMU", "final_depth_m", "m", 2),
    )
    out = ["| answer | estimate | 95 % interval |", "|---|---|---|"]
    for name, key, unit, digits in rows:
        value, sigma = v[key], e[key]
        if value is None:
            out.append(f"| {name} | not estimated | |")
            continue
        d = digits if sigma is None else sigma_decimals(sigma, digits)
        text = format_value(value, None, unit, d)
        interval = ""
        if sigma is not None and sigma > 0:
            low, high = value - 1.96 * sigma, value + 1.96 * sigma
            if key == "final_inclination_deg":
                low, high = rc.inclination_interval(value, sigma)
            interval = f"{low:.{d}f} to {high:.{d}f} {unit}"
        out.append(f"| {name} | {text} | {interval} |")
    p = rc.probability_over(v["final_inclination_deg"], e["final_inclination_deg"], s.tolerance_deg)
    if p is not None:
        relation = format_probability(p, relation=True)
        out += ["", f"P(inclination > {s.tolerance_deg:g}°) {relation} (Gaussian)."]
    return out


def _heading_axis(long_axis: str) -> str:
    """The body axis whose direction at the start is navigation x (the pile's x axis)."""
    return "xyz"[int(np.argmax(np.abs(quat.long_axis_matrix(long_axis)[:, 0])))]


def _levels_used(noise: Mapping[str, Any], title: str, *levels: tuple[str, str, str]) -> str:
    """``title: name value unit (source), …`` for the (name, key, unit) ``levels`` of a
    :attr:`jaxins.reconstruct.Problem.noise`."""
    used = ", ".join(
        f"{name} {noise[key]:.3g} {unit} ({noise[key + '_source']})" for name, key, unit in levels
    )
    return f"{title}: {used}"


def _scale_allowed(noise: Mapping[str, Any]) -> str:
    """The summary's line on the scale error the σ allow for
    (:class:`jaxins.reconstruct.ScaleConsider`)."""
    sigma, source = noise["accel_scale_sigma"], noise["accel_scale_sigma_source"]
    if sigma == 0:
        return f"accelerometer scale error allowed for: none ({source})"
    return f"accelerometer scale error allowed for: {100 * sigma:.2g} % (1σ, long axis; {source})"


def _gauge_scale_line(recon: rc.Reconstruction) -> list[str]:
    """The summary's line on the depths' scale: the gauge's, and how well the IMU confirms
    it (:func:`jaxins.reconstruct.gauge_against_imu`)."""
    depth = recon.values["final_depth_m"]
    if recon.gauge_check is None or depth is None:
        return []
    gauge, imu, sd = recon.gauge_check
    declared = recon.prepared.noise["gauge_scale_sigma"]
    if rc.gauge_disagrees(gauge, imu, sd):
        conversion = "the final depth's σ allows for the gauge's scale being off by that much"
    elif declared > 0:
        conversion = (
            f"the final depth's σ allows for {100 * declared:.2g} % (1σ) of it "
            f"({declared * depth:.2g} m here, --gauge-scale-sigma)"
        )
    else:
        conversion = (
            "the water density and gravity it was converted with are not in the final depth's "
            f"σ (0.3 % of them is {0.003 * depth:.2g} m here)"
        )
    return [
        f"depths on the gauge's scale: {100 * (gauge / imu - 1):+.2g} ± {100 * sd / abs(imu):.2g} "
        f"% from the IMU's between the rests; {conversion}"
    ]


def summary_markdown(recon: rc.Reconstruction) -> str:
    """A short markdown summary of a reconstruction (values ± 1σ, events, notes)."""
    v, e, s = recon.values, recon.sigma, recon.prepared.settings
    ev = recon.events
    mode = "RTS-smoothed" if s.smoothed else "forward-filtered"
    verdict = {
        "within": f"WITHIN the {s.tolerance_deg:g}° verticality tolerance (estimate + 2σ)",
        "outside": f"OUTSIDE the {s.tolerance_deg:g}° verticality tolerance (estimate − 2σ)",
        "marginal": f"MARGINAL: the {s.tolerance_deg:g}° tolerance lies within ±2σ",
        "unknown": "UNKNOWN: the final inclination could not be estimated",
        "untrustworthy": recon.prepared.distrust,
    }[recon.verdict]
    rows = [
        (
            "final inclination",
            format_value(v["final_inclination_deg"], e["final_inclination_deg"], "°"),
        ),
        (
            f"tilt azimuth (from body {_heading_axis(s.long_axis)} at the start)",
            format_value(v["tilt_azimuth_deg"], e["tilt_azimuth_deg"], "°", 1),
        ),
        ("final depth", format_value(v["final_depth_m"], e["final_depth_m"], "m", 2)),
        ("depth at impact", format_value(v["impact_depth_m"], e["impact_depth_m"], "m", 2)),
        (
            "penetration of the IMU, from the impact",
            format_value(v["penetration_m"], e["penetration_m"], "m", 2),
        ),
        *[
            (name, format_value(v[key], e[key], "m", 2))
            for key, name in (
                ("tip_penetration_m", "penetration of the tip, from the impact"),
                ("seabed_penetration_m", "penetration of the tip below the seabed depth"),
            )
            if key in v
        ],
        ("impact speed", format_value(v["impact_speed_m_s"], e["impact_speed_m_s"], "m/s", 2)),
        (
            "peak deceleration",
            format_value(v["peak_deceleration_g"], e["peak_deceleration_g"], "g", 2),
        ),
        ("fall time", format_value(v["fall_time_s"], None, "s")),
        (
            "end point − start (x, y, z)",
            format_value(v["final_position_m"], e["final_position_m"], "m", 2),
        ),
        ("release", format_value(v["release_time_s"], None, "s")),
        ("impact", format_value(v["impact_time_s"], e["impact_time_s"], "s", 4)),
        ("stop", format_value(v["stop_time_s"], None, "s")),
    ]
    lines = [
        f"# jaxins reconstruct: {recon.prepared.record.source or 'record'}",
        "",
        f"**Verticality: {verdict}.**",
        "",
        *_glance(recon),
        "",
        f"{mode} results, long axis {s.long_axis}, 1σ from the filters; times from the "
        "record's first stamp.",
        "",
        "| quantity | estimate |",
        "|---|---|",
        *[f"| {name} | {text} |" for name, text in rows],
        "",
        "rest before release: "
        + (f"{ev.rest_before[0]:.2f} to {ev.rest_before[1]:.3f} s" if ev.rest_before else "none")
        + "; rest after: "
        + (f"{ev.rest_after[0]:.3f} to {ev.rest_after[1]:.2f} s" if ev.rest_after else "none"),
        "",
        _levels_used(
            recon.prepared.noise,
            "noise used (per sample)",
            ("accelerometer", "accel_sigma", "m/s²"),
            ("gyro", "gyro_sigma", "rad/s"),
            ("depth gauge", "depth_sigma", "m"),
        ),
        _levels_used(
            recon.prepared.noise,
            "bias random walks used",
            ("accelerometer", "accel_bias_walk", "m/s²/√s"),
            ("gyro", "gyro_bias_walk", "rad/s/√s"),
        ),
        _scale_allowed(recon.prepared.noise),
        *_gauge_scale_line(recon),
    ]
    response = recon.prepared.settings.imu_response
    if response != SampleResponse():
        lines.append(
            f"IMU samples read as {response.describe(recon.prepared.record.sample_rate)}: the "
            "impact onset fitted through that response, the times those of the signal"
        )
    if recon.gauge_lag is not None:
        lag, lag_sigma = recon.gauge_lag
        lines.append(
            f"the depth gauge's lag behind the IMU, estimated: {format_value(lag, lag_sigma, 's')}"
        )
    if recon.notes:
        lines += ["", "## What could not be estimated", ""]
        lines += [f"- {note}" for note in recon.notes]
    return "\n".join(lines) + "\n"
