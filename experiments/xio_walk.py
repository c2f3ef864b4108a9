"""Real-data check: x-io's foot-mounted walk through ``jaxins track --stances``.

The record (``../shared/data/real/motion/xio_gait_short_walk/short_walk.csv``, see its
PROVENANCE) is an NGIMU strapped to a shoe, at about 400 Hz: 15 s at rest, 16 strides of the
instrumented foot around a loop of about 25 m, then rest again, the foot ending where it
started.  There is no depth channel and no truth but the known end state, so the check is
the closure error ``|p_end - p_start|``.  x-io's own simple pipeline reaches 0.082 m.

The walk runs through :func:`jaxins.tracking.track` with ``stances=True``, which is what
``jaxins track RECORD --stances`` runs (:func:`run_walk`): the rests found by the rest
detector, a first forward pass for the attitude, then x-io's stance detector on the
navigation-frame acceleration (:func:`jaxins.rest.detect_stance`: moving where
``|a_n| > 3 m/s²``, padded by 0.1 s), zero-velocity updates and gravity readings at the
stances, and the track defaults everywhere else (the noise levels measured at the rests,
the motion allowances, the RTS smoothers).  The table moves each of track's options one at
a time to a smaller and a larger value (the neighbourhood) and reports the closure, its
horizontal and vertical parts and the strides found.

What it shows (at the time of writing): the closure is 0.234 m with the defaults (RTS
smoothed) and 0.189 m with the forward filters (``smooth=False``), 16 strides either way, each
within 15 ms of x-io's (x-io counts 17 moving periods: its 16 strides and its AHRS's start-up
transient, :data:`XIO_PERIODS`).  The issue's target, 0.2 m, is met with the forward filters,
not with the defaults.  The vertical is the larger part and always positive.

:func:`attitude_check` runs x-io's own translation (its steps 2 to 4) on track's attitude,
which separates the two blocks: on the forward attitude it closes to 0.116 m, on the
smoothed one to 0.170 m (x-io's attitude: 0.082 m).  The closure moves by about 4 cm for
every half sample (1.25 ms) the accelerometer is paired later with the attitude: 0.082 m
half a sample earlier, 0.162 m half a sample later.  Track's translation block pairs each
accelerometer sample with the attitude at the middle of its interval (right for interval
means, and to first order for simultaneous instantaneous samples, whose rate-driven
attitude runs half a sample ahead), which is the "half a sample later" row; x-io pairs it
with the attitude at the interval's end.  So most of the gap to x-io is how the
accelerometer is aligned with the gyro, and the record cannot say which is right: the
velocity left at the stance entries is smallest with the accelerometer read 3.75 ms later,
where the closure is worse (0.25 m).  The foot's own placement at the end is not known to
better than a few centimetres either.  What was learnt before, with a pipeline of this
script's own: the closure moves by +0.09 m from trusting the stance gravity less (0.1 ->
0.5 m/s²), not by the accelerometer scale, g or the ZUPT noise.

``--out`` (default ``experiments/out/xio_walk``) receives ``path.png`` (the walked path seen
from above and its height against time, stances marked), ``neighbourhood.png`` and
``table.md`` / ``table.csv``.  Run: ``python experiments/xio_walk.py [--data CSV] [--out DIR]
[--no-sweep]``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
import time
from pathlib import Path
from typing import NamedTuple

import matplotlib
import numpy as np
from jaxtyping import Bool, Float, Int

matplotlib.use("Agg")
import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import jaxins  # noqa: E402
from jaxins import quaternion as quat  # noqa: E402
from jaxins import records  # noqa: E402
from jaxins import rest as rest_mod  # noqa: E402
from jaxins.record import ImuRecord  # noqa: E402
from jaxins.tracking import STANDARD_GRAVITY, TrackResult, TrackSettings, track  # noqa: E402

jaxins.enable_float64()

DEFAULT_DATA = (
    ROOT.parent / "shared" / "data" / "real" / "motion" / "xio_gait_short_walk" / "short_walk.csv"
)
DEFAULT_OUT = ROOT / "experiments" / "out" / "xio_walk"
XIO_COLUMNS = {
    "t": "Time (s)",
    "gx": "Gyroscope X (deg/s)",
    "gy": "Gyroscope Y (deg/s)",
    "gz": "Gyroscope Z (deg/s)",
    "ax": "Accelerometer X (g)",
    "ay": "Accelerometer Y (g)",
    "az": "Accelerometer Z (g)",
}
#: x-io's published closure for this record (their README; reproduced in PROVENANCE), m
XIO_CLOSURE = 0.082
#: moving periods x-io's detector finds (PROVENANCE)
XIO_MOVING_PERIODS = 17
#: x-io's moving periods (first and last moving sample, s), from its ``gait_tracking.py``
#: (commit ac0dbf6, imufusion 1.2.2, NumPy 1.26) with its moving mask printed.  The first,
#: 60 ms at the very start while the foot rests, is the AHRS's start-up transient: it starts
#: from the identity attitude, so for the first samples its Earth-frame acceleration holds
#: the tilt's share of gravity (the foot is tilted 34°).  The other 16 are the strides.
XIO_PERIODS = (
    (0.103, 0.163),
    (15.490, 16.432), (16.653, 17.559), (17.765, 18.679), (18.854, 19.753),
    (19.984, 20.886), (21.169, 22.126), (22.359, 23.276), (23.567, 24.526),
    (24.865, 25.824), (26.060, 27.006), (27.185, 28.136), (28.319, 29.218),
    (29.419, 30.363), (30.599, 31.578), (31.847, 32.736), (32.992, 33.823),
)  # fmt: skip
#: x-io's strides: its moving periods after the start-up transient
XIO_STRIDES = XIO_PERIODS[1:]
#: what ``jaxins track --stances`` runs
WALK = TrackSettings(stances=True)


class WalkResult(NamedTuple):
    """One run of :func:`run_walk`.

    Attributes:
        track: what :func:`jaxins.tracking.track` found.
        position: the navigation-frame position (x along the initial heading, z up), m.
        stance: the samples at rest or in stance (zero-velocity updates).
        closure: ``p_end - p_start``, m.
        periods: ``[start, stop)`` sample indices of the moving periods between the
            stances (the strides).
        distance: the length of the estimated path, m.
    """

    track: TrackResult
    position: Float[np.ndarray, "n 3"]
    stance: Bool[np.ndarray, " n"]
    closure: Float[np.ndarray, " 3"]
    periods: Int[np.ndarray, "m 2"]
    distance: float

    @property
    def strides(self) -> int:
        """The number of moving periods between the stances."""
        return len(self.periods)


def load_walk(path: str | Path = DEFAULT_DATA) -> ImuRecord:
    """The x-io CSV in SI units (°/s and g converted; 205 repeated stamps kept)."""
    return records.read_record(path, columns=XIO_COLUMNS, gyro_units="deg/s", accel_units="g")


def run_walk(record: ImuRecord, settings: TrackSettings = WALK) -> WalkResult:
    """``jaxins track --stances`` on the walk (``settings``: its options)."""
    result = track(record, settings)
    if not result.position:
        raise ValueError("track reports no position for this walk: " + "; ".join(result.notes))
    cols = result.trajectory
    position = np.stack([cols[a] for a in "xyz"], axis=1)
    return WalkResult(
        track=result,
        position=position,
        stance=np.asarray(result.rest),
        closure=position[-1] - position[0],
        periods=rest_mod.moving_periods(result.rest),
        distance=float(np.linalg.norm(np.diff(position, axis=0), axis=1).sum()),
    )


def stride_offset(record: ImuRecord, result: WalkResult) -> float | None:
    """The largest difference (s) between the first and last moving samples of the walk's
    strides and those of :data:`XIO_STRIDES`; None where the counts differ."""
    if result.strides != len(XIO_STRIDES):
        return None
    t = np.asarray(record.t)
    ours = np.stack([t[result.periods[:, 0]], t[result.periods[:, 1] - 1]], axis=1)
    return float(np.abs(ours - np.asarray(XIO_STRIDES)).max())


def xio_integration(
    record: ImuRecord,
    q: Float[np.ndarray, "n 4"],
    stance: Bool[np.ndarray, " n"],
    *,
    g: float = STANDARD_GRAVITY,
    accel_delay: float = 0.0,
) -> Float[np.ndarray, " 3"]:
    """The closure of x-io's translation (steps 2 to 4 of PROVENANCE) on the attitude ``q``
    (body to navigation, one per sample): the navigation-frame acceleration ``R(q) f - g``,
    the velocity integrated only while moving and zero in stance, its linear drift removed
    over each moving period, the position integrated.  ``accel_delay`` reads the
    accelerometer that many seconds later than its stamps (interpolated), as if it lagged
    the gyro.  Separates what the attitude does to the closure from what the translation
    block does."""
    t = np.asarray(record.t, dtype=float)
    unique, first = np.unique(t, return_index=True)
    accel = np.asarray(record.accel, dtype=float)
    f = np.stack([np.interp(t + accel_delay, unique, accel[first, j]) for j in range(3)], axis=1)
    a = np.einsum("nij,nj->ni", np.asarray(quat.to_dcm(q)), f) - np.array([0.0, 0.0, g])
    dt = np.diff(t, prepend=t[0])
    v = np.zeros_like(a)
    for k in range(1, t.size):
        v[k] = 0.0 if stance[k] else v[k - 1] + a[k] * dt[k]
    for start, end in rest_mod.moving_periods(stance):
        n = end - start
        v[start:end] -= v[end - 1] / n * np.arange(1, n + 1)[:, None]
    p = np.cumsum(v * dt[:, None], axis=0)
    return p[-1] - p[0]


def attitude_check(record: ImuRecord, base: WalkResult) -> list[tuple[str, np.ndarray]]:
    """``(label, closure)`` of :func:`xio_integration` on the track's forward and smoothed
    attitudes, the accelerometer as stamped and read half a sample later or earlier."""
    forward = run_walk(record, dataclasses.replace(WALK, smooth=False))
    half = 0.5 * float(np.median(np.diff(np.asarray(record.t))))
    rows = []
    for name, result in (("forward", forward), ("smoothed", base)):
        cols = result.track.trajectory
        q = np.stack([cols[f"q{i}"] for i in range(4)], axis=1)
        for delay, when in ((0.0, "as stamped"), (half, "half a sample later"),
                            (-half, "half a sample earlier")):  # fmt: skip
            closure = xio_integration(record, q, result.stance, accel_delay=delay)
            rows.append((f"{name} attitude, accelerometer {when}", closure))
    return rows


def neighbourhood(base: TrackSettings = WALK) -> list[tuple[str, str, str, TrackSettings]]:
    """``(group, setting, value, settings)`` rows: the base (track's defaults with stances),
    then each option moved one at a time to a smaller and a larger value."""
    moves = [
        ("RTS smoothers", "smooth", [(False, "off")]),
        ("gravity motion allowance (m/s²)", "accel_motion_sigma", [(0.25, "0.25"), (2.0, "2")]),
        ("gyro noise factor over rest", "gyro_motion_factor", [(1.5, "1.5"), (6.0, "6")]),
        ("gyro scale noise (√s)", "gyro_scale_noise", [(0.0, "0"), (0.01, "0.01")]),
        ("accelerometer scale noise (√s)", "accel_scale_noise", [(0.0, "0"), (0.03, "0.03")]),
        ("gravity correlation time (s)", "gravity_correlation", [(0.25, "0.25"), (4.0, "4")]),
        ("gravity gate on ‖f‖ − g (m/s²)", "gravity_gate", [(0.25, "0.25"), (1.0, "1")]),
        ("quasi-static ‖ω‖ (rad/s)", "quasi_static_rate", [(0.5, "0.5"), (2.0, "2")]),
        ("stance ‖a_n‖ threshold (m/s²)", "stance_threshold", [(2.0, "2"), (4.0, "4")]),
        ("stance padding (s)", "stance_padding", [(0.05, "0.05"), (0.15, "0.15")]),
    ]
    rows = [("base", "track defaults, --stances", "", base)]
    for label, name, values in moves:
        for value, text in values:
            rows.append(("neighbourhood", label, text, dataclasses.replace(base, **{name: value})))
    for value, text in ((0.003, "0.003"), (0.03, "0.03")):
        settings = dataclasses.replace(base, translation={"zupt_sigma": value})
        rows.append(("neighbourhood", "ZUPT σ (m/s)", text, settings))
    return rows


def _plot_path(result: WalkResult, t: np.ndarray, path: Path) -> None:
    p = result.position
    fig, (top, side) = plt.subplots(1, 2, figsize=(12, 5), gridspec_kw={"width_ratios": [1, 1.4]})
    top.plot(p[:, 0], p[:, 1], lw=1.0, label="estimated path")
    mid = [(a + b) // 2 for a, b in rest_mod.intervals(result.stance)]
    top.plot(p[mid, 0], p[mid, 1], "o", ms=3, color="C2", label="stances")
    top.plot(*p[0, :2], "k^", ms=8, label="start")
    top.plot(*p[-1, :2], "rv", ms=8, label="end")
    top.set_aspect("equal")
    top.set_xlabel("x, initial heading (m)")
    top.set_ylabel("y (m)")
    top.grid(True, alpha=0.4)
    top.legend(loc="best", fontsize=8)
    closure = np.linalg.norm(result.closure)
    top.set_title(
        f"x-io short walk, jaxins track --stances: closure {closure:.3f} m over "
        f"{result.distance:.1f} m"
    )
    side.plot(t, p[:, 2], lw=1.0, label="z (height)")
    ymin, ymax = p[:, 2].min() - 0.02, p[:, 2].max() + 0.02
    side.fill_between(t, ymin, ymax, where=result.stance, color="C2", alpha=0.2, lw=0, label="ZUPT")
    side.set_ylim(ymin, ymax)
    side.set_xlabel("time (s)")
    side.set_ylabel("z (m)")
    side.grid(True, alpha=0.4)
    side.legend(loc="upper left", fontsize=8)
    side.set_title(f"height; end - start = {result.closure[2]:+.3f} m")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _plot_neighbourhood(rows: list[dict], path: Path) -> None:
    labels = [f"{r['setting']} = {r['value']}" if r["value"] else r["setting"] for r in rows]
    total = [r["closure_m"] for r in rows]
    vertical = [abs(r["vertical_m"]) for r in rows]
    colours = {"base": "C0", "neighbourhood": "C1"}
    fig, ax = plt.subplots(figsize=(10, 0.28 * len(rows) + 1.5))
    y = np.arange(len(rows))[::-1]
    ax.barh(y, total, color=[colours[r["group"]] for r in rows], label="|closure|")
    ax.plot(vertical, y, "k|", ms=8, label="|vertical|")
    ax.axvline(0.2, color="r", ls="--", lw=1, label="issue target 0.2 m")
    ax.axvline(XIO_CLOSURE, color="g", ls=":", lw=1, label="x-io 0.082 m")
    ax.set_yticks(y, labels, fontsize=7)
    ax.set_xlim(0, min(1.2, max(total) * 1.05))
    ax.set_xlabel("closure error (m)")
    ax.legend(fontsize=7, loc="center right")
    ax.set_title("x-io walk: closure of jaxins track --stances, each option moved in turn")
    ax.grid(True, axis="x", alpha=0.4)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _row(group: str, setting: str, value: str, result: WalkResult) -> dict:
    c = result.closure
    return {
        "group": group,
        "setting": setting,
        "value": value,
        "closure_m": float(np.linalg.norm(c)),
        "horizontal_m": float(np.linalg.norm(c[:2])),
        "vertical_m": float(c[2]),
        "strides": result.strides,
        "distance_m": result.distance,
    }


def _write_table(rows: list[dict], out: Path) -> None:
    keys = list(rows[0])
    with (out / "table.csv").open("w", newline="", encoding="utf-8") as handle:
        writer = csv.DictWriter(handle, fieldnames=keys)
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "| group | setting | value | closure (m) | horizontal (m) | vertical (m) | strides |",
        "| --- | --- | --- | ---: | ---: | ---: | ---: |",
    ]
    for r in rows:
        lines.append(
            f"| {r['group']} | {r['setting']} | {r['value']} | {r['closure_m']:.3f} | "
            f"{r['horizontal_m']:.3f} | {r['vertical_m']:+.3f} | {r['strides']} |"
        )
    near = [r["closure_m"] for r in rows if r["group"] in ("base", "neighbourhood")]
    lines += [
        "",
        f"Neighbourhood ({len(near)} runs, base included): closure min {min(near):.3f}, "
        f"median {float(np.median(near)):.3f}, max {max(near):.3f} m; x-io's pipeline "
        f"{XIO_CLOSURE} m; x-io finds {XIO_MOVING_PERIODS} moving periods, of which "
        f"{len(XIO_STRIDES)} strides after its AHRS's start-up transient.",
    ]
    (out / "table.md").write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", default=str(DEFAULT_DATA), help="the x-io short_walk.csv")
    parser.add_argument("--out", default=str(DEFAULT_OUT), help="output folder")
    parser.add_argument("--no-sweep", action="store_true", help="only the base configuration")
    args = parser.parse_args(argv)
    if not Path(args.data).is_file():
        print(
            f"xio_walk: the x-io walk record {args.data} is absent (it lives in ../shared, "
            "beside the repository); give its path with --data.",
            file=sys.stderr,
        )
        return 2
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    record = load_walk(args.data)
    started = time.perf_counter()
    base = run_walk(record)
    c = base.closure
    summary = base.track.summary()
    print(
        f"{record.n} samples over {record.duration:.1f} s; {summary['rest_intervals']} rest or "
        f"stance intervals; aids {', '.join(summary['aids'])}"
    )
    print(
        f"strides (moving periods between stances): {base.strides} (x-io: "
        f"{XIO_MOVING_PERIODS} moving periods, {len(XIO_STRIDES)} after its AHRS's start-up "
        f"transient); path length {base.distance:.1f} m"
    )
    offset = stride_offset(record, base)
    if offset is not None:
        print(f"  each stride starts and ends within {1e3 * offset:.0f} ms of x-io's")
    print(
        f"closure |p_end - p_start| = {np.linalg.norm(c):.3f} m (horizontal "
        f"{np.linalg.norm(c[:2]):.3f} m, vertical {c[2]:+.3f} m); x-io: {XIO_CLOSURE} m "
        f"[{time.perf_counter() - started:.1f} s]"
    )
    for note in base.track.notes:
        print(f"note: {note}", file=sys.stderr)
    _plot_path(base, record.t, out / "path.png")
    print("x-io's translation (its steps 2 to 4) on track's attitude:")
    for label, closure in attitude_check(record, base):
        print(f"  {label}: closure {np.linalg.norm(closure):.3f} m (vertical {closure[2]:+.3f} m)")
    if not args.no_sweep:
        rows = []
        for group, setting, value, settings in neighbourhood():
            result = base if group == "base" else run_walk(record, settings)
            rows.append(_row(group, setting, value, result))
        _write_table(rows, out)
        _plot_neighbourhood(rows, out / "neighbourhood.png")
        print((out / "table.md").read_text(encoding="utf-8"))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
