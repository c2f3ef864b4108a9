"""Real data: ``jaxins track`` (6-D, default settings) on the BROAD benchmark's eight trials.

BROAD (Laidig et al., *Data* 6(7):72, 2021; ``../shared/data/real/motion/broad/``, see its
PROVENANCE) records an IMU at 285.7 Hz with an optical truth of its orientation.  The
benchmark's inclination error of each scored sample (``movement`` true, truth present) is
``2 acos √(w² + z²)`` of ``q_est ⊗ q_ref⁻¹``, which a constant heading offset does not
change, so a 6-D filter is scored as it is; the heading error is scored after removing one
constant offset (the circular mean), as the PROVENANCE prescribes for 6-D filters.  The
published Madgwick and Mahony figures beside ours are 9-D: "shared" is the authors' one
setting for all trials, "best" the minimum over their grid for that trial, chosen with the
truth.  The defaults were not tuned on these trials with the truth (build for the physics,
not for these eight; other BROAD trials are kept apart for independent checks).

With ``--mag`` semantics (``TrackSettings(magnetometer=True)``) the same trials are run 9-D:
the magnetometer as a heading-only aid, its heading scored against the truth's magnetic
north after turning the navigation frame so that the aid's reference field points north
(no truth used for it).

Beside them: the same trials with the attitude levels that ``jaxins tune --track`` fits on
each trial itself (the innovation likelihood, no truth), and the ``ahrs`` package's
Madgwick and Mahony at the published shared settings, run in the same script.

Run: ``python experiments/broad.py [--out DIR] [--no-tune] [--no-ahrs]`` (needs ``h5py``
and ``ahrs``: ``pip install 'jaxins[broad]'``; about 100 s a trial).  Writes ``broad.md``
and ``broad.json`` to ``--out`` (default ``experiments/out/broad``).
"""

from __future__ import annotations

import argparse
import ast
import dataclasses
import json
import math
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import jaxins  # noqa: E402
from jaxins import quaternion as quat  # noqa: E402
from jaxins.attitude import ATTITUDE_STATE  # noqa: E402
from jaxins.record import ImuRecord  # noqa: E402
from jaxins.tracking import TrackSettings, track  # noqa: E402

jaxins.enable_float64()

DATA = ROOT.parent / "shared" / "data" / "real" / "motion" / "broad"


def load_trial(path: Path) -> tuple[ImuRecord, np.ndarray, np.ndarray]:
    """The trial's IMU record (t = k / fs), its truth quaternions (scalar first, IMU to ENU;
    NaN where occluded) and its scored samples."""
    import h5py

    with h5py.File(path, "r") as f:
        fs = float(f.attrs["sampling_rate"])
        gyro, accel = np.asarray(f["imu_gyr"]), np.asarray(f["imu_acc"])
        mag = np.asarray(f["imu_mag"])
        truth, scored = np.asarray(f["opt_quat"]), np.asarray(f["movement"]).astype(bool)
    t = np.arange(gyro.shape[0]) / fs
    record = ImuRecord(t=t, gyro=gyro, accel=accel, mag=mag, source=path.name)
    return record, truth, scored


def errors(
    q: np.ndarray, truth: np.ndarray, scored: np.ndarray, *, remove_offset: bool = True
) -> tuple[float, float]:
    """The benchmark's inclination RMSE and heading RMSE (degrees), the heading after one
    constant offset where ``remove_offset`` (6-D), as it is otherwise (9-D, ``q`` in the
    truth's ENU frame)."""
    ok = scored & np.isfinite(truth).all(axis=1)
    e = np.asarray(quat.multiply(q[ok], quat.conjugate(truth[ok])))
    w, z = e[:, 0], e[:, 3]
    inclination = np.degrees(2 * np.arccos(np.clip(np.sqrt(w**2 + z**2), 0.0, 1.0)))
    heading = 2 * np.arctan2(z, w)
    offset = math.atan2(np.mean(np.sin(heading)), np.mean(np.cos(heading))) * remove_offset
    heading = np.degrees(np.angle(np.exp(1j * (heading - offset))))
    return float(np.sqrt(np.mean(inclination**2))), float(np.sqrt(np.mean(heading**2)))


def tilt_honesty(
    q: np.ndarray, rotation_P: np.ndarray, truth: np.ndarray, scored: np.ndarray
) -> tuple[float, float]:
    """How well the reported σ holds the tilt error over the scored samples: the fraction
    within the 95 % radius of a 2-D Gaussian (``2.45 σ`` per horizontal axis, σ² the mean
    of the navigation-frame rotation covariance's two horizontal variances), and the RMS
    error over ``√2`` times the RMS σ (1 when honest, above 1 when the σ is too small).
    ``rotation_P``: the rotation error's covariance at each sample (rad², navigation)."""
    ok = scored & np.isfinite(truth).all(axis=1)
    C = rotation_P[ok]
    sigma = np.sqrt(0.5 * (C[:, 0, 0] + C[:, 1, 1]))
    e = np.asarray(quat.multiply(q[ok], quat.conjugate(truth[ok])))
    tilt = 2 * np.arccos(np.clip(np.sqrt(e[:, 0] ** 2 + e[:, 3] ** 2), 0.0, 1.0))
    inside = float(np.mean(tilt <= 2.45 * sigma))
    return inside, float(np.sqrt(np.mean(tilt**2) / np.mean(2 * sigma**2)))


def to_enu(
    q: np.ndarray, rotation_P: np.ndarray, field_n: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """The attitude and its covariance in an east-north-up frame whose north is the
    magnetic north of ``field_n`` (the heading aid's reference field in the navigation
    frame): a rotation about the vertical that turns the field's horizontal part onto +y.
    No truth is used."""
    alpha = math.pi / 2 - math.atan2(float(field_n[1]), float(field_n[0]))
    c, s = math.cos(alpha / 2), math.sin(alpha / 2)
    # left multiplication by [c, 0, 0, s] as a matrix on [a, b, c, d]
    T = np.array([[c, 0, 0, -s], [0, c, -s, 0], [0, s, c, 0], [s, 0, 0, c]])
    # the rotation error turns with the frame: δθ' = R δθ, R the same rotation's matrix
    R = np.asarray(quat.to_dcm(np.array([c, 0.0, 0.0, s])))
    return q @ T.T, R @ rotation_P @ R.T


def heading_honesty(
    q: np.ndarray, rotation_P: np.ndarray, truth: np.ndarray, scored: np.ndarray
) -> float:
    """The fraction of scored samples whose heading error, after one constant offset (the
    reported heading is relative to the initial one, and its σ too), lies within twice its
    reported σ."""
    ok = scored & np.isfinite(truth).all(axis=1)
    C = rotation_P[ok]
    e = np.asarray(quat.multiply(q[ok], quat.conjugate(truth[ok])))
    heading = 2 * np.arctan2(e[:, 3], e[:, 0])
    offset = math.atan2(np.mean(np.sin(heading)), np.mean(np.cos(heading)))
    heading = np.angle(np.exp(1j * (heading - offset)))
    return float(np.mean(np.abs(heading) <= 2 * np.sqrt(C[:, 2, 2])))


def published(name: str) -> dict[str, dict[str, float]]:
    """The published inclination and heading RMSE of Madgwick and Mahony, shared and best
    settings (``shared``, ``best``, ``shared_heading``, ``best_heading``)."""
    out = {}
    for filt in ("madgwick", "mahony"):
        trials = json.loads((DATA / f"results_{filt}_average_rmse.json").read_text())["trials"]
        entry = trials[name]
        shared, best = _value(entry["tagp_parameters"]), _value(entry["minimum_value"])
        out[filt] = {
            "shared": shared["inclination_rmse_deg"],
            "best": best["inclination_rmse_deg"],
            "shared_heading": shared["heading_rmse_deg"],
            "best_heading": best["heading_rmse_deg"],
        }
    return out


def _value(entry: dict | str) -> dict:
    """The files hold each figure as a dict, or as the text of one."""
    return entry if isinstance(entry, dict) else ast.literal_eval(entry)


#: the published "shared" settings (PROVENANCE), for the ``ahrs`` package's filters
MADGWICK_BETA = 0.12
MAHONY_KP, MAHONY_KI = 0.74, 0.0012
#: ahrs's Madgwick starts from ``ecompass(frame="NED")``: its navigation x axis is magnetic
#: north (z up in its gravity reference), which this turn (+90° about the vertical) takes
#: to the truth's ENU north; its Mahony starts from ``am2q`` and is scored as it is (checked
#: on trial 02: heading 1.41° and 2.78° against the authors' 1.26° and 2.89°)
_NWU_TO_ENU = np.array([math.cos(math.pi / 4), 0.0, 0.0, math.sin(math.pi / 4)])


def ahrs_filters(record: ImuRecord) -> dict[str, np.ndarray]:
    """Madgwick and Mahony of the ``ahrs`` package at the published shared settings, 6-D
    and 9-D: their quaternions (scalar first, IMU to ENU)."""
    from ahrs.filters import Madgwick, Mahony

    fs = record.sample_rate
    gyr, acc, mag = record.gyro, record.accel, record.mag
    madgwick9 = Madgwick(gyr=gyr, acc=acc, mag=mag, frequency=fs, gain=MADGWICK_BETA).Q
    turn = np.broadcast_to(_NWU_TO_ENU, madgwick9.shape)
    return {
        "madgwick6": Madgwick(gyr=gyr, acc=acc, frequency=fs, gain=MADGWICK_BETA).Q,
        "madgwick9": np.asarray(quat.multiply(turn, madgwick9)),
        "mahony6": Mahony(gyr=gyr, acc=acc, frequency=fs, k_P=MAHONY_KP, k_I=MAHONY_KI).Q,
        "mahony9": Mahony(gyr=gyr, acc=acc, mag=mag, frequency=fs, k_P=MAHONY_KP, k_I=MAHONY_KI).Q,
    }


#: ``--velocity-bound`` of the *bound* runs, m/s: the IMU is held in a hand inside a
#: motion-capture volume, so its velocity stays within about a metre per second of zero
#: (decided from that, not tuned: 0.5 and 2 m/s gave 0.97 and 1.13° on trial 31's forward
#: filter against 1.03° with 1 m/s)
VELOCITY_BOUND = 1.0


def tuned_levels(record: ImuRecord) -> dict[str, float]:
    """The attitude levels ``jaxins tune --track --block attitude`` fits on the record (no
    truth): the innovation likelihood of the track's model."""
    from tuning import TuneSettings, tune

    return tune(record, TuneSettings(block="attitude"), track=TrackSettings()).attitude.values


def run_trial(path: Path, *, tuned: bool = True, peers: bool = True) -> dict:
    """Everything the tables show of one trial (see :func:`main`)."""
    record, truth, scored = load_trial(path)
    qs = ATTITUDE_STATE.quaternion
    row: dict = {"trial": path.stem, "published": published(path.stem)}
    began = time.perf_counter()
    settings = {"default": TrackSettings(), "bound": TrackSettings(velocity_bound=VELOCITY_BOUND)}
    if tuned:
        row["levels"] = tuned_levels(record)
        settings["tuned"] = TrackSettings(attitude=row["levels"])
    for label, setting in settings.items():
        six = track(record, setting)
        q = np.asarray(six.core.attitude_x[:, qs])
        incl, heading = errors(q, truth, scored)
        inside, ratio = tilt_honesty(q, np.asarray(six.core.attitude_rotation_P), truth, scored)
        nine = track(record, dataclasses.replace(setting, magnetometer=True))
        field_n = np.asarray(nine.problem.attitude.measurements[1].theta.field_n)
        q9, P9 = to_enu(
            np.asarray(nine.core.attitude_x[:, qs]),
            np.asarray(nine.core.attitude_rotation_P),
            field_n,
        )
        incl9, heading9 = errors(q9, truth, scored, remove_offset=False)
        _, ratio9 = tilt_honesty(q9, P9, truth, scored)
        row[label] = {
            "inclination": incl,
            "heading": heading,
            "inside": inside,
            "ratio": ratio,
            "inclination_9d": incl9,
            "ratio_9d": ratio9,
            "heading_9d": heading9,
            "heading_inside_9d": heading_honesty(q9, P9, truth, scored),
            "notes": list(six.notes),
        }
        if setting.velocity_bound is not None:
            v = np.asarray(six.core.attitude_x[:, ATTITUDE_STATE.velocity])
            row[label]["velocity_rms"] = np.sqrt(np.mean(v**2, axis=0)).tolist()
    if peers:
        for name, q in ahrs_filters(record).items():
            incl, heading = errors(q, truth, scored, remove_offset=name.endswith("6"))
            row[name] = {"inclination": incl, "heading": heading}
    row["seconds"] = time.perf_counter() - began
    return row


def _tables(rows: list[dict]) -> list[str]:
    labels = tuple(x for x in ("default", "bound", "tuned") if x in rows[0])
    peers = "madgwick6" in rows[0]
    names = " | ".join(labels)
    lines = [
        "# jaxins track (6-D) on BROAD",
        "",
        "Inclination RMSE (deg). *default*: `jaxins track`'s defaults; *bound*: with "
        f"`--velocity-bound {VELOCITY_BOUND:g}` (the IMU stays within reach: its velocity, "
        "integrated by the attitude block, is held near zero); *tuned*: with the attitude "
        "levels `jaxins tune --track --block attitude` fits on the trial itself (no truth). "
        "Honesty: the tilt's share within its 95 % radius and its RMS error / σ (at most 1 "
        "when the σ holds), in the same order. *ahrs*: the `ahrs` package's Madgwick and "
        "Mahony 6-D at the published shared settings, run here. *published*: the benchmark's "
        "9-D figures, shared / best (the best chosen with the truth).",
        "",
        f"| trial | {names} | within 95 % | error / σ | "
        + ("ahrs Madgwick / Mahony | " if peers else "")
        + "published Madgwick | published Mahony | below both bests |",
        "|---|" + "---|" * len(labels) + "---|---|" + ("---|" if peers else "") + "---|---|---|",
    ]
    below = dict.fromkeys(labels, 0)
    for row in rows:
        pub = row["published"]
        m, h = pub["madgwick"], pub["mahony"]
        best = min(m["best"], h["best"])
        yes = []
        for label in labels:
            ok = row[label]["inclination"] < best
            below[label] += ok
            yes.append("yes" if ok else "no")
        cells = [row["trial"], *(f"{row[label]['inclination']:.2f}" for label in labels)]
        cells.append(" / ".join(f"{100 * row[label]['inside']:.0f} %" for label in labels))
        cells.append(" / ".join(f"{row[label]['ratio']:.2f}" for label in labels))
        if peers:
            cells.append(
                f"{row['madgwick6']['inclination']:.2f} / {row['mahony6']['inclination']:.2f}"
            )
        cells += [
            f"{m['shared']:.2f} / {m['best']:.2f}",
            f"{h['shared']:.2f} / {h['best']:.2f}",
            " / ".join(yes),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    lines += [""] + [
        f"{label}: below both published bests on {n} of {len(rows)} trials."
        for label, n in below.items()
    ]
    lines += [
        "",
        "# jaxins track --mag (9-D: the magnetometer as a heading aid) on BROAD",
        "",
        "Heading RMSE against magnetic north (deg, no offset removed), as the published "
        "9-D figures, and the 9-D inclination; the relative heading's share within 2σ.",
        "",
        f"| trial | inclination ({' / '.join(labels)}) | heading ({' / '.join(labels)}) | "
        "within 2σ | " + ("ahrs Madgwick / Mahony | " if peers else "")
        + "published Madgwick | published Mahony | below both bests |",
        "|---|---|---|---|" + ("---|" if peers else "") + "---|---|---|",
    ]  # fmt: skip
    for row in rows:
        pub = row["published"]
        m, h = pub["madgwick"], pub["mahony"]
        best = min(m["best_heading"], h["best_heading"])
        cells = [
            row["trial"],
            " / ".join(f"{row[x]['inclination_9d']:.2f}" for x in labels),
            " / ".join(f"{row[x]['heading_9d']:.2f}" for x in labels),
            " / ".join(f"{100 * row[x]['heading_inside_9d']:.0f} %" for x in labels),
        ]
        if peers:
            cells.append(f"{row['madgwick9']['heading']:.2f} / {row['mahony9']['heading']:.2f}")
        cells += [
            f"{m['shared_heading']:.2f} / {m['best_heading']:.2f}",
            f"{h['shared_heading']:.2f} / {h['best_heading']:.2f}",
            " / ".join("yes" if row[x]["heading_9d"] < best else "no" for x in labels),
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "broad"))
    parser.add_argument("--no-tune", action="store_true", help="the defaults only")
    parser.add_argument("--no-ahrs", action="store_true", help="without the ahrs filters")
    args = parser.parse_args(argv)
    if not DATA.is_dir():
        print(f"experiments/broad.py: {DATA} is absent; nothing to run.")
        return 0
    for module in ("h5py",) + (() if args.no_ahrs else ("ahrs",)):
        try:
            __import__(module)
        except ModuleNotFoundError:
            print(f"experiments/broad.py: needs {module} (pip install 'jaxins[broad]').")
            return 0
    rows = []
    for path in sorted(DATA.glob("*.hdf5")):
        row = run_trial(path, tuned=not args.no_tune, peers=not args.no_ahrs)
        rows.append(row)
        done = ", ".join(
            f"{label} {row[label]['inclination']:.2f}° / heading {row[label]['heading_9d']:.2f}°"
            for label in ("default", "bound", "tuned")
            if label in row
        )
        print(f"{path.stem:<44} {done} ({row['seconds']:.0f} s)", flush=True)
    lines = _tables(rows)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "broad.md").write_text("\n".join(lines) + "\n")
    (out / "broad.json").write_text(json.dumps(rows, indent=1))
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
