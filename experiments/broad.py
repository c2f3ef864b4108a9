"""Real data: ``jaxins track`` (6-D, default settings) on the BROAD benchmark's eight trials.

BROAD (Laidig et al., *Data* 6(7):72, 2021; ``../shared/data/real/motion/broad/``, see its
PROVENANCE) records an IMU at 285.7 Hz with an optical truth of its orientation.  The
benchmark's inclination error of each scored sample (``movement`` true, truth present) is
``2 acos √(w² + z²)`` of ``q_est ⊗ q_ref⁻¹``, which a constant heading offset does not
change, so a 6-D filter is scored as it is; the heading error is scored after removing one
constant offset (the circular mean), as the PROVENANCE prescribes for 6-D filters.  The
published Madgwick and Mahony figures beside ours are 9-D: "shared" is the authors' one
setting for all trials, "best" the minimum over their grid for that trial, chosen with the
truth.  Nothing here is tuned on these trials: ``jaxins track``'s defaults are used as they
are (build for the physics, not for these eight; other BROAD trials are kept apart for
independent checks).

With ``--mag`` semantics (``TrackSettings(magnetometer=True)``) the same trials are run 9-D:
the magnetometer as a heading-only aid, its heading scored against the truth's magnetic
north after turning the navigation frame so that the aid's reference field points north
(no truth used for it).

Run: ``python experiments/broad.py [--out DIR]`` (needs ``h5py``: ``pip install
'jaxins[broad]'``).  Writes ``broad.md`` to ``--out`` (default ``experiments/out/broad``).
"""

from __future__ import annotations

import argparse
import ast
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
from jaxins.track import TrackSettings, track  # noqa: E402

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


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "broad"))
    args = parser.parse_args(argv)
    if not DATA.is_dir():
        print(f"experiments/broad.py: {DATA} is absent; nothing to run.")
        return 0
    try:
        import h5py  # noqa: F401
    except ModuleNotFoundError:
        print("experiments/broad.py: needs h5py (pip install 'jaxins[broad]').")
        return 0
    rows, rows9 = [], []
    qs = ATTITUDE_STATE.quaternion
    for path in sorted(DATA.glob("*.hdf5")):
        record, truth, scored = load_trial(path)
        began = time.perf_counter()
        result = track(record, TrackSettings())
        seconds = time.perf_counter() - began
        q = np.asarray(result.core.attitude_x[:, qs])
        incl, heading = errors(q, truth, scored)
        inside, ratio = tilt_honesty(q, result.core.attitude_rotation_P, truth, scored)
        pub = published(path.stem)
        best = min(pub["madgwick"]["best"], pub["mahony"]["best"])
        rows.append((path.stem, incl, heading, inside, ratio, pub, best, seconds))
        print(
            f"{path.stem:<44} 6-D inclination {incl:.2f}° (best published {best:.2f}°), "
            f"{100 * inside:.0f} % within the 95 % radius, error/σ {ratio:.2f}, {seconds:.1f} s"
        )
        nine = track(record, TrackSettings(magnetometer=True))
        field_n = np.asarray(nine.problem.attitude.measurements[1].theta.field_n)
        q9, P9 = to_enu(
            np.asarray(nine.core.attitude_x[:, qs]),
            np.asarray(nine.core.attitude_rotation_P),
            field_n,
        )
        incl9, heading9 = errors(q9, truth, scored, remove_offset=False)
        _, ratio9 = tilt_honesty(q9, P9, truth, scored)
        h_inside = heading_honesty(q9, P9, truth, scored)
        best_h = min(pub["madgwick"]["best_heading"], pub["mahony"]["best_heading"])
        rows9.append((path.stem, incl9, ratio9, heading9, h_inside, best_h, pub))
        print(
            f"{'':<44} 9-D inclination {incl9:.2f}°, heading {heading9:.2f}° (best published "
            f"{best_h:.2f}°), heading within 2σ {100 * h_inside:.0f} %"
        )
    lines = [
        "# jaxins track (6-D, defaults) on BROAD",
        "",
        "| trial | inclination RMSE | tilt within its 95 % radius | RMS error / σ | "
        "heading RMSE (offset removed) | Madgwick shared / best | Mahony shared / best | "
        "below both bests |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, incl, heading, inside, ratio, pub, best, _ in rows:
        m, h = pub["madgwick"], pub["mahony"]
        lines.append(
            f"| {name} | {incl:.2f}° | {100 * inside:.0f} % | {ratio:.2f} | {heading:.2f}° | "
            f"{m['shared']:.2f} / {m['best']:.2f} | {h['shared']:.2f} / {h['best']:.2f} | "
            f"{'yes' if incl < best else 'no'} |"
        )
    below = sum(row[1] < row[6] for row in rows)
    lines += ["", f"Below both published bests on {below} of {len(rows)} trials."]
    lines += [
        "",
        "# jaxins track --mag (9-D: the magnetometer as a heading aid) on BROAD",
        "",
        "Heading against magnetic north (no offset removed), as the published 9-D figures.",
        "",
        "| trial | inclination RMSE | RMS error / σ | heading RMSE | relative heading within 2σ | "
        "Madgwick heading shared / best | Mahony heading shared / best | heading below both |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, incl9, ratio9, heading9, h_inside, best_h, pub in rows9:
        m, h = pub["madgwick"], pub["mahony"]
        lines.append(
            f"| {name} | {incl9:.2f}° | {ratio9:.2f} | {heading9:.2f}° | {100 * h_inside:.0f} % | "
            f"{m['shared_heading']:.2f} / {m['best_heading']:.2f} | "
            f"{h['shared_heading']:.2f} / {h['best_heading']:.2f} | "
            f"{'yes' if heading9 < best_h else 'no'} |"
        )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "broad.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
