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
        truth, scored = np.asarray(f["opt_quat"]), np.asarray(f["movement"]).astype(bool)
    t = np.arange(gyro.shape[0]) / fs
    return ImuRecord(t=t, gyro=gyro, accel=accel, source=path.name), truth, scored


def errors(q: np.ndarray, truth: np.ndarray, scored: np.ndarray) -> tuple[float, float]:
    """The benchmark's inclination RMSE and the heading RMSE after one constant offset
    (degrees)."""
    ok = scored & np.isfinite(truth).all(axis=1)
    e = np.asarray(quat.multiply(q[ok], quat.conjugate(truth[ok])))
    w, z = e[:, 0], e[:, 3]
    inclination = np.degrees(2 * np.arccos(np.clip(np.sqrt(w**2 + z**2), 0.0, 1.0)))
    heading = 2 * np.arctan2(z, w)
    offset = math.atan2(np.mean(np.sin(heading)), np.mean(np.cos(heading)))
    heading = np.degrees(np.angle(np.exp(1j * (heading - offset))))
    return float(np.sqrt(np.mean(inclination**2))), float(np.sqrt(np.mean(heading**2)))


def tilt_honesty(
    q: np.ndarray, P_q: np.ndarray, truth: np.ndarray, scored: np.ndarray
) -> tuple[float, float]:
    """How well the reported σ holds the tilt error over the scored samples: the fraction
    within the 95 % radius of a 2-D Gaussian (``2.45 σ`` per horizontal axis, σ² the mean
    of the navigation-frame rotation covariance's two horizontal variances), and the RMS
    error over ``√2`` times the RMS σ (1 when honest, above 1 when the σ is too small)."""
    import jax

    from jaxins.reconstruct import _rotation_covariance

    ok = scored & np.isfinite(truth).all(axis=1)
    C = np.asarray(jax.vmap(_rotation_covariance)(q[ok], P_q[ok]))
    sigma = np.sqrt(0.5 * (C[:, 0, 0] + C[:, 1, 1]))
    e = np.asarray(quat.multiply(q[ok], quat.conjugate(truth[ok])))
    tilt = 2 * np.arccos(np.clip(np.sqrt(e[:, 0] ** 2 + e[:, 3] ** 2), 0.0, 1.0))
    inside = float(np.mean(tilt <= 2.45 * sigma))
    return inside, float(np.sqrt(np.mean(tilt**2) / np.mean(2 * sigma**2)))


def published(name: str) -> dict[str, dict[str, float]]:
    """The published inclination RMSE of Madgwick and Mahony, shared and best settings."""
    out = {}
    for filt in ("madgwick", "mahony"):
        trials = json.loads((DATA / f"results_{filt}_average_rmse.json").read_text())["trials"]
        entry = trials[name]
        out[filt] = {
            "shared": _value(entry["tagp_parameters"])["inclination_rmse_deg"],
            "best": _value(entry["minimum_value"])["inclination_rmse_deg"],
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
    rows = []
    for path in sorted(DATA.glob("*.hdf5")):
        record, truth, scored = load_trial(path)
        began = time.perf_counter()
        result = track(record, TrackSettings())
        seconds = time.perf_counter() - began
        qs = ATTITUDE_STATE.quaternion
        q = np.asarray(result.core.attitude_x[:, qs])
        incl, heading = errors(q, truth, scored)
        inside, ratio = tilt_honesty(
            q, np.asarray(result.core.attitude_P[:, qs, qs]), truth, scored
        )
        pub = published(path.stem)
        best = min(pub["madgwick"]["best"], pub["mahony"]["best"])
        rows.append((path.stem, incl, heading, inside, ratio, pub, best, seconds))
        print(
            f"{path.stem:<44} inclination {incl:.2f}° (best published {best:.2f}°), "
            f"{100 * inside:.0f} % within the 95 % radius, error/σ {ratio:.2f}, {seconds:.1f} s"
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
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "broad.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
