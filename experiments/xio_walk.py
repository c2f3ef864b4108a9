"""Real-data check: x-io's foot-mounted walk, a closed loop of about 25 m at about 400 Hz.

The record (``../shared/data/real/motion/xio_gait_short_walk/short_walk.csv``, see its
PROVENANCE) is an NGIMU strapped to a shoe: 15 s at rest, 16 strides of the instrumented
foot around a loop, then rest again, the foot ending where it started.  There is no depth
channel and no truth but the known end state, so the check is the closure error
``|p_end - p_start|`` of the cascade aided by zero-velocity updates (ZUPT) at the stances.
x-io's own simple pipeline reaches 0.082 m.

The pipeline (:func:`run_walk`, configuration :class:`WalkConfig`):

1. **Initial rest** (strict body-frame rest: ``|ω| < 0.05 rad/s``, ``| |f| - g | < 0.2 m/s²``
   over 1 s, at least 1 s long): the attitude ``q0`` from its mean specific force and the
   gyro bias from its mean rate.  The bias settles during the first ~2 s (the y axis reads
   -0.39 °/s over the first second, -0.13 °/s over 2-12 s), so a bias taken from the first
   second alone turns the heading.
2. **Attitude block**, gravity updates only at the quasi-static samples of the body-frame
   test (``|ω| < 0.5 rad/s``, ``| |f| - g | < 1 m/s²`` over 0.1 s), NaN elsewhere.  Their
   noise ``accel_sigma = 0.25 m/s²`` is the measured scatter of the reading about gravity at
   the walk's stances (tangential innovation 0.3 m/s² per axis; the sensor itself gives
   0.03 m/s² at the initial rest): with it the gravity updates' NIS averages about 3, as it
   should.  The gyro bias is held near the rest value (prior 0.01 °/s): a looser prior lets
   the stance updates re-estimate it, but their errors are correlated over each stance (the
   foot rolls and pivots), so they move the estimate by many of its σ and turn the heading
   (prior 0.1 °/s: 0.5 m of closure).  Gyro noise 1.5 °/√h: three to five times the
   0.3-0.45 °/√h white noise measured at rest, an allowance for the unmodelled errors of the
   swings (up to 630 °/s).  The heading prior is zero: the navigation x axis is the initial
   heading.
3. **Stances** from the navigation-frame acceleration ``a_n = R(q) f + g_n`` of that
   attitude: moving where ``|a_n| > 3 m/s²``, padded by 0.1 s on both sides (x-io's
   detector, :func:`jaxins.rest.detect_stance`).  The body-frame test with its thresholds
   tuned for a still IMU splits the stances of the turn, where the foot pivots at 30-40 °/s.
4. **Translation block** with a ZUPT (0.01 m/s) at every stance sample and no depth.

What the table shows (at the time of writing): the closure is 0.175 m (horizontal 0.08 m,
vertical +0.155 m) with 16 strides (x-io counts 17 moving periods; at a 1.5 m/s² threshold
a 17th appears, the small foot movement at 40.5 s, which is likely x-io's extra one), and it
stays between 0.13 and 0.23 m over the neighbourhood.  The first attempt's settings give
0.265 m; the bias window and prior explain most of the difference.  What limits the closure
is the vertical, always positive (+0.10 to +0.21 m), gathered mostly in the strides of the
first turn (21-25 s: +85 mm of the 155).  Its sensitivities:

* the relative timing of gyro and accelerometer, about -3.5 cm per ms of gyro advance
  (+5 ms would zero it).  This filter pairs each accelerometer sample with the attitude
  interpolated across its interval, which is centred on the sample whether the samples are
  interval means or instantaneous readings; x-io's pipeline pairs it with the attitude at
  the end of the interval, i.e. reads the gyro 1.25 ms early (0.137 m here).  No
  independent estimate of a latency could be made from the data;
* how far the stance gravity is trusted against the gyro (``accel_sigma`` 0.1 → 0.5 m/s²:
  vertical +0.12 → +0.21 m), and the stance padding (0.05 / 0.15 s: +0.18 / +0.13 m);
* not the accelerometer scale or g (``g = |f|`` at rest: +0.157 m), not the ZUPT noise
  (0.003-0.03 m/s: within 1 cm), not the accelerometer-bias model.  The RTS-smoothed
  attitude makes it worse (+0.22 m) although it lowers the velocity drift at the ZUPTs.

``--out`` (default ``experiments/out/xio_walk``) receives ``path.png`` (the walked path seen
from above and its height against time, stances marked), ``neighbourhood.png`` and
``table.md`` / ``table.csv``: the closure over a neighbourhood of the configuration (each
setting moved one at a time to a smaller and a larger value) and a few diagnostics (the
configuration of the first attempt, the RTS-smoothed attitude, the gyro shifted in time
against the accelerometer).  Run: ``python experiments/xio_walk.py [--data CSV] [--out DIR]
[--no-sweep]``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import NamedTuple

import jax
import jax.numpy as jnp
import matplotlib
import numpy as np
from jaxtyping import Array, Bool, Float

matplotlib.use("Agg")
import matplotlib.pyplot as plt

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import jaxins  # noqa: E402
from jaxins import attitude as att  # noqa: E402
from jaxins import cascade, ekf, records  # noqa: E402
from jaxins import rest as rest_mod  # noqa: E402
from jaxins import translation as tr  # noqa: E402
from jaxins.record import ImuRecord  # noqa: E402

jaxins.enable_float64()

G = 9.80665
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


@dataclass(frozen=True)
class WalkConfig:
    """Settings of :func:`run_walk` (SI units unless the name says otherwise).

    The defaults are the configuration the module docstring explains.  The last group are
    diagnostics, not settings one would tune: ``gyro_shift`` resamples the gyro at
    ``t + gyro_shift`` (a relative gyro/accelerometer latency, s); ``smooth_attitude`` feeds
    the translation block the RTS-smoothed attitude; ``zupt_body`` replaces the stance
    detector by the body-frame test ``(gyro_threshold, accel_threshold, window)``;
    ``bias_seconds`` takes the initial gyro bias and attitude from the first
    ``bias_seconds`` of the record instead of the detected rest.
    """

    rest_gyro: float = 0.05
    rest_accel: float = 0.2
    rest_window: float = 1.0
    rest_min_duration: float = 1.0
    gravity_gyro: float = 0.5
    gravity_accel: float = 1.0
    gravity_window: float = 0.1
    accel_sigma: float = 0.25
    gyro_noise_density: float = math.radians(1.5) / 60.0
    gyro_bias_sigma0: float = math.radians(0.01)
    gyro_bias_walk: float = 1e-5
    stance_threshold: float = 3.0
    stance_padding: float = 0.1
    zupt_sigma: float = 0.01
    accel_noise_density: float = 0.05
    accel_bias_sigma0: float = 0.01
    accel_bias_walk: float = 1e-4
    g: float = G
    gyro_shift: float = 0.0
    smooth_attitude: bool = False
    zupt_body: tuple[float, float, float] | None = None
    bias_seconds: float | None = None


class WalkResult(NamedTuple):
    """What :func:`run_walk` found (arrays over the record's samples).

    Attributes:
        position: navigation-frame position, m (z up, x along the initial heading).
        attitude: the attitude block's states fed to the translation block ``(n, 7)``.
        stance: the ZUPT samples.
        gravity: the samples whose accelerometer reading updated the attitude.
        rest: the initial rest interval ``(start, stop)`` (indices).
        gyro_bias0: initial gyro bias, rad/s.
        closure: ``p_end - p_start``, m.
        strides: number of moving periods between stances.
        distance: length of the estimated path, m.
    """

    position: Float[np.ndarray, "n 3"]
    attitude: Float[np.ndarray, "n 7"]
    stance: Bool[np.ndarray, " n"]
    gravity: Bool[np.ndarray, " n"]
    rest: tuple[int, int]
    gyro_bias0: Float[np.ndarray, " 3"]
    closure: Float[np.ndarray, " 3"]
    strides: int
    distance: float


def load_walk(path: str | Path = DEFAULT_DATA) -> ImuRecord:
    """The x-io CSV in SI units (°/s and g converted; 205 repeated stamps kept)."""
    return records.read_record(path, columns=XIO_COLUMNS, gyro_units="deg/s", accel_units="g")


@jax.jit
def _attitude(params: ekf.EKFParams, t: Array, gyro: Array, gravity: Array) -> Float[Array, "n 7"]:
    return cascade.run_attitude(params, t, gyro, gravity, store="marginal").x_post


@jax.jit
def _attitude_smoothed(
    params: ekf.EKFParams, t: Array, gyro: Array, gravity: Array
) -> Float[Array, "n 7"]:
    result = cascade.run_attitude(params, t, gyro, gravity, store="full")
    dynamics, _ = cascade.attitude_models()
    return ekf.smooth(dynamics, result).x


@jax.jit
def _translation(
    params: ekf.EKFParams, t: Array, gyro: Array, accel: Array, states: Array, rest: Array
) -> Float[Array, "n 9"]:
    inputs = cascade.translation_input(gyro, accel, states)
    return cascade.run_translation(params, t, inputs, rest=rest, store="marginal").x_post


def _shifted(t: np.ndarray, x: np.ndarray, shift: float) -> np.ndarray:
    """``x`` read at ``t + shift`` by linear interpolation over the distinct stamps."""
    stamps, first = np.unique(t, return_index=True)
    return np.stack([np.interp(t + shift, stamps, x[first, j]) for j in range(3)], axis=1)


def initial_rest(record: ImuRecord, config: WalkConfig) -> tuple[int, int]:
    """``[start, stop)`` of the first strict rest interval (or the first ``bias_seconds``)."""
    if config.bias_seconds is not None:
        return 0, int(np.searchsorted(record.t, record.t[0] + config.bias_seconds))
    still = rest_mod.detect_rest(
        record.t,
        record.gyro,
        record.accel,
        g=config.g,
        gyro_threshold=config.rest_gyro,
        accel_threshold=config.rest_accel,
        window=config.rest_window,
        min_duration=config.rest_min_duration,
    )
    spans = rest_mod.intervals(still)
    if not spans:
        raise ValueError("no rest interval found to initialise the attitude and gyro bias")
    return spans[0]


def run_walk(record: ImuRecord, config: WalkConfig = WalkConfig()) -> WalkResult:
    """The cascade with ZUPTs at the stances over a walk that starts at rest."""
    t, accel = record.t, record.accel
    gyro = _shifted(t, record.gyro, config.gyro_shift) if config.gyro_shift else record.gyro
    start, stop = initial_rest(record, config)
    q0 = att.level_quaternion(accel[start:stop].mean(0))
    bias0 = gyro[start:stop].mean(0)
    gravity = rest_mod.detect_rest(
        t,
        gyro,
        accel,
        g=config.g,
        gyro_threshold=config.gravity_gyro,
        accel_threshold=config.gravity_accel,
        window=config.gravity_window,
    )
    pa = att.attitude_params(
        q0=q0,
        gyro_bias0=bias0,
        gyro_noise_density=config.gyro_noise_density,
        gyro_bias_walk=config.gyro_bias_walk,
        accel_sigma=config.accel_sigma,
        heading_sigma0=0.0,
        gyro_bias_sigma0=config.gyro_bias_sigma0,
        g=config.g,
        gravity_gate=config.gravity_accel,
    )
    observed = jnp.where(jnp.asarray(gravity)[:, None], jnp.asarray(accel), jnp.nan)
    run = _attitude_smoothed if config.smooth_attitude else _attitude
    states = np.asarray(run(pa, jnp.asarray(t), jnp.asarray(gyro), observed))
    if config.zupt_body is None:
        a_n = rest_mod.navigation_acceleration(
            states[:, att.ATTITUDE_STATE.quaternion], accel, g=config.g
        )
        stance = rest_mod.detect_stance(
            t, a_n, threshold=config.stance_threshold, padding=config.stance_padding
        )
    else:
        gyro_threshold, accel_threshold, window = config.zupt_body
        stance = rest_mod.detect_rest(
            t,
            gyro,
            accel,
            g=config.g,
            gyro_threshold=gyro_threshold,
            accel_threshold=accel_threshold,
            window=window,
        )
    pt = tr.translation_params(
        depth=False,
        zupt=True,
        zupt_sigma=config.zupt_sigma,
        accel_noise_density=config.accel_noise_density,
        accel_bias_sigma0=config.accel_bias_sigma0,
        accel_bias_walk=config.accel_bias_walk,
        g=config.g,
    )
    x = np.asarray(
        _translation(
            pt,
            jnp.asarray(t),
            jnp.asarray(gyro),
            jnp.asarray(accel),
            jnp.asarray(states),
            jnp.asarray(stance),
        )
    )
    position = x[:, tr.TRANSLATION_STATE.position]
    return WalkResult(
        position=position,
        attitude=states,
        stance=stance,
        gravity=gravity,
        rest=(start, stop),
        gyro_bias0=bias0,
        closure=position[-1] - position[0],
        strides=len(rest_mod.moving_periods(stance)),
        distance=float(np.linalg.norm(np.diff(position, axis=0), axis=1).sum()),
    )


def neighbourhood(
    base: WalkConfig = WalkConfig(), *, g_rest: float | None = None
) -> list[tuple[str, str, str, WalkConfig]]:
    """``(group, setting, value, config)`` rows: the base, each setting moved one at a time
    to a smaller and a larger value (group ``"neighbourhood"``), then the diagnostics
    (``g_rest``, the mean ``|f|`` at rest in m/s², adds a row with that gravity)."""
    deg = math.radians
    arw = math.radians(1.0) / 60.0  # 1 °/√h in rad/s/√Hz
    moves = [
        ("accel_sigma (m/s²)", "accel_sigma", [(0.1, "0.1"), (0.5, "0.5")]),
        ("gyro noise (°/√h)", "gyro_noise_density", [(0.5 * arw, "0.5"), (5.0 * arw, "5")]),
        ("gyro bias prior (°/s)", "gyro_bias_sigma0", [(deg(0.003), "0.003"), (deg(0.03), "0.03")]),
        ("gravity |ω| gate (rad/s)", "gravity_gyro", [(0.35, "0.35"), (0.8, "0.8")]),
        ("gravity ||f|-g| gate (m/s²)", "gravity_accel", [(0.5, "0.5"), (2.0, "2.0")]),
        ("gravity window (s)", "gravity_window", [(0.05, "0.05"), (0.2, "0.2")]),
        ("stance |a_n| threshold (m/s²)", "stance_threshold", [(2.0, "2"), (4.0, "4")]),
        ("stance padding (s)", "stance_padding", [(0.05, "0.05"), (0.15, "0.15")]),
        ("ZUPT sigma (m/s)", "zupt_sigma", [(0.003, "0.003"), (0.03, "0.03")]),
        ("accel noise (m/s²/√Hz)", "accel_noise_density", [(0.02, "0.02"), (0.1, "0.1")]),
        ("initial rest |ω| (rad/s)", "rest_gyro", [(0.03, "0.03"), (0.1, "0.1")]),
    ]
    rows = [("base", "configuration", "as documented", base)]
    for label, name, values in moves:
        for value, text in values:
            rows.append(("neighbourhood", label, text, dataclasses.replace(base, **{name: value})))
    first_attempt = dataclasses.replace(
        base,
        bias_seconds=1.0,
        gyro_bias_sigma0=deg(0.1),
        accel_sigma=0.5,
        zupt_body=(0.6, 1.0, 0.1),
    )
    rows += [
        (
            "diagnostic",
            "first attempt",
            "bias 0-1 s, prior 0.1°/s, σ 0.5, body ZUPT",
            first_attempt,
        ),
        ("diagnostic", "bias from", "first 1 s", dataclasses.replace(base, bias_seconds=1.0)),
        (
            "diagnostic",
            "gyro bias prior (°/s)",
            "0.1",
            dataclasses.replace(base, gyro_bias_sigma0=deg(0.1)),
        ),
        (
            "diagnostic",
            "ZUPT detector",
            "body (0.6 rad/s, 1 m/s², 0.1 s)",
            dataclasses.replace(base, zupt_body=(0.6, 1.0, 0.1)),
        ),
        ("diagnostic", "attitude", "RTS-smoothed", dataclasses.replace(base, smooth_attitude=True)),
    ]
    if g_rest is not None:
        rows.append(
            (
                "diagnostic",
                "g = mean |f| at rest",
                f"{g_rest:.4f}",
                dataclasses.replace(base, g=g_rest),
            )
        )
    for shift_ms in (-2.5, -1.25, 1.25, 2.5, 5.0):
        rows.append(
            (
                "diagnostic",
                "gyro read at t + (ms)",
                f"{shift_ms:+g}",
                dataclasses.replace(base, gyro_shift=shift_ms * 1e-3),
            )
        )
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
    top.set_title(f"x-io short walk: closure {closure:.3f} m over {result.distance:.1f} m")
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
    labels = [f"{r['setting']} = {r['value']}" for r in rows]
    total = [r["closure_m"] for r in rows]
    vertical = [abs(r["vertical_m"]) for r in rows]
    colours = {"base": "C0", "neighbourhood": "C1", "diagnostic": "C7"}
    fig, ax = plt.subplots(figsize=(10, 0.28 * len(rows) + 1.5))
    y = np.arange(len(rows))[::-1]
    ax.barh(y, total, color=[colours[r["group"]] for r in rows], label="|closure|")
    ax.plot(vertical, y, "k|", ms=8, label="|vertical|")
    ax.axvline(0.25, color="r", ls="--", lw=1, label="test bound 0.25 m")
    ax.axvline(XIO_CLOSURE, color="g", ls=":", lw=1, label="x-io 0.082 m")
    ax.set_yticks(y, labels, fontsize=7)
    ax.set_xlim(0, min(1.2, max(total) * 1.05))
    ax.set_xlabel("closure error (m)")
    ax.legend(fontsize=7, loc="lower right")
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
        f"{XIO_CLOSURE} m; x-io finds {XIO_MOVING_PERIODS} moving periods.",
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
    a, b = base.rest
    print(
        f"{record.n} samples over {record.duration:.1f} s; initial rest {record.t[a]:.2f}-"
        f"{record.t[b - 1]:.2f} s, gyro bias {np.round(np.degrees(base.gyro_bias0), 3)} °/s"
    )
    print(
        f"strides (moving periods between stances): {base.strides} (x-io: "
        f"{XIO_MOVING_PERIODS}); path length {base.distance:.1f} m"
    )
    print(
        f"closure |p_end - p_start| = {np.linalg.norm(c):.3f} m (horizontal "
        f"{np.linalg.norm(c[:2]):.3f} m, vertical {c[2]:+.3f} m); x-io: {XIO_CLOSURE} m "
        f"[{time.perf_counter() - started:.1f} s]"
    )
    _plot_path(base, record.t, out / "path.png")
    if not args.no_sweep:
        rows = []
        g_rest = float(np.linalg.norm(record.accel[a:b], axis=1).mean())
        for group, setting, value, config in neighbourhood(g_rest=g_rest):
            result = base if group == "base" else run_walk(record, config)
            rows.append(_row(group, setting, value, result))
        _write_table(rows, out)
        _plot_neighbourhood(rows, out / "neighbourhood.png")
        print((out / "table.md").read_text(encoding="utf-8"))
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
