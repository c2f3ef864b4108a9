"""Reproduce the paper's Table 1 (noise amplitudes) on the bundled bench record and on a real
static record, with Figure 4-7 style plots.

    python experiments/allan_table.py [--out experiments/out/allan]

* ``data/bench.csv``: the simulated static bench test (10 min at 50 Hz, gauge at 10 Hz).  Its
  truth sidecar states the simulated sensor; the script prints truth beside the recovered
  terms.
* ``../shared/data/real/static/adis16405_imu1`` (when present): a real ADIS16405, static,
  100 Hz for 10 000 s (no depth channel).  Compared with the R package avar's published
  Allan variance of the same file, and with the readings quoted in its PROVENANCE.md.  The
  data are CC BY-NC-SA: nothing of them is written, only derived numbers and plots.

Writes ``<out>/<name>/table1.txt``, ``results.json`` and ``allan_<channel>.png``.
"""

from __future__ import annotations

import argparse
import json
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
if str(ROOT) not in sys.path:
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402

import jaxins  # noqa: E402
from jaxins import allan, noise_model  # noqa: E402
from jaxins._json import json_ready  # noqa: E402
from jaxins.allan_plot import save_allan_plot  # noqa: E402
from jaxins.cli.allan import analyse_record  # noqa: E402
from jaxins.records import read_record  # noqa: E402

jaxins.enable_float64()

G = 9.80665
ADIS = ROOT.parent / "shared" / "data" / "real" / "static" / "adis16405_imu1"
_PLOT = {"gyro": (180.0 / math.pi, "°/s"), "accel": (1.0, "m/s²"), "depth": (1.0, "m")}


def _write(out: Path, title: str, curves: dict, fits: dict, extra: dict, lines: list[str]):
    out.mkdir(parents=True, exist_ok=True)
    table = noise_model.table1(fits, title=title)
    text = table + ("\n\n" + "\n".join(lines) if lines else "") + "\n"
    (out / "table1.txt").write_text(text, encoding="utf-8")
    for name, res in curves.items():
        scale, unit = _PLOT[fits[name].kind]
        save_allan_plot(out / f"allan_{name}.png", res, fits[name], title=f"{title}: {name}",
                        units=unit, scale=scale)  # fmt: skip
    obj = {
        "channels": {n: {**curves[n].as_dict(), "noise": fits[n].as_dict()} for n in curves},
        **extra,
    }
    (out / "results.json").write_text(json.dumps(json_ready(obj), indent=1, ensure_ascii=False))
    print(text)


def bench(out: Path) -> None:
    path = ROOT / "data" / "bench.csv"
    if not path.exists():
        print(f"{path} is not there yet; skipped.\n")
        return
    record = read_record(path)
    analyses = analyse_record(record, confidence=0.683)
    fits = {n: a.fit for n, a in analyses.items()}
    curves = {n: a.result for n, a in analyses.items()}
    lines, extra = [], {}
    truth_path = ROOT / "data" / "bench.truth.json"
    if truth_path.exists():
        sensor = json.loads(truth_path.read_text())["sensor"]
        lines.append("Simulated sensor (bench.truth.json) vs recovered (68.3 % intervals):")
        for name in ("gx", "gy", "gz"):
            d = fits[name].as_dict()["terms"]["white"]["datasheet"]
            got = f"{d['value']:.4g} [{d['lo']:.4g}, {d['hi']:.4g}] °/√h"
            lines.append(
                f"  {name}: ARW truth {sensor['gyro_arw_deg_sqrt_h']} °/√h, recovered {got}"
            )
        for name in ("ax", "ay", "az"):
            w = fits[name].terms["white"]
            got = f"{w.value / G:.4g} [{w.lo / G:.4g}, {w.hi / G:.4g}] g/√Hz"
            truth = sensor["accel_vrw_g_sqrt_hz"]
            lines.append(f"  {name}: white truth {truth} g/√Hz, recovered {got}")
        if "depth" in fits:
            s = fits["depth"].sigma()
            lines.append(f"  depth: truth {sensor['depth_noise_m']} m per sample at "
                         f"{sensor['depth_rate_hz']} Hz, recovered {s[0]:.4g} "
                         f"[{s[1]:.4g}, {s[2]:.4g}] m at {fits['depth'].fs:g} Hz")  # fmt: skip
        extra["truth"] = sensor
    _write(out / "bench", "Table 1 - bench.csv (simulated)", curves, fits, extra, lines)


def adis(out: Path) -> None:
    path = ADIS / "adis_16405_imu1.npz"
    if not path.exists():
        print(f"{path} is absent; skipped.\n")
        return
    data = np.load(path)
    fs = float(data["fs_hz"])
    gyro, accel = data["gyro_deg_s"] * (math.pi / 180), data["accel_g"] * G
    channels = {f"g{a}": gyro[:, i] for i, a in enumerate("xyz")}
    channels |= {f"a{a}": accel[:, i] for i, a in enumerate("xyz")}
    pub_path = ADIS / "adis_av.npz"
    pub = np.load(pub_path) if pub_path.exists() else None
    pub_names = dict(zip(channels, ["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y",
                                    "accel_z"], strict=True))  # fmt: skip
    curves, fits, lines, extra = {}, {}, [], {"published_comparison": {}}
    lines.append("Against avar's published maximum-overlap AVAR of this file (adis_av):")
    for name, y in channels.items():
        kind = "gyro" if name[0] == "g" else "accel"
        res = allan.allan_variance(y, fs)
        curves[name] = res
        fits[name] = noise_model.fit_noise_model(res, kind=kind)
        if pub is None:
            continue
        unit = (180 / math.pi) if kind == "gyro" else 1 / G
        taus = pub[f"{pub_names[name]}_tau_s"]
        at_pub = allan.allan_variance(y, fs, taus=taus)
        rel = float(np.max(np.abs(at_pub.avar * unit**2 / pub[f"{pub_names[name]}_avar"] - 1)))
        j = int(np.argmin(at_pub.adev))
        extra["published_comparison"][name] = {"max_rel_avar": rel, "min_tau_s": at_pub.taus[j],
                                               "min_adev": at_pub.adev[j] * unit}  # fmt: skip
        lines.append(f"  {name}: max |AVAR/published - 1| = {rel:.1e} over {taus.size} τ "
                     f"(standard OAVAR vs avar's T-2m+1 divisor); minimum "
                     f"{at_pub.adev[j] * unit:.3g} {'°/s' if kind == 'gyro' else 'g'} at "
                     f"{at_pub.taus[j]:.6g} s")  # fmt: skip
    gx = noise_model.fit_noise_model(curves["gx"], kind="gyro", tau_range=(0.1, 5.0),
                                     terms=("white",))  # fmt: skip
    arw_band = math.degrees(gx.terms["white"].value) * 60
    arw_fit = fits["gx"].as_dict()["terms"]["white"]["datasheet"]
    b = math.degrees(fits["gx"].bias_instability_min[0])
    lines += [
        "PROVENANCE.md readings for gyro X:",
        f"  ARW from a -1/2 fit over 0.1-5 s: {arw_band:.3g} °/√h (PROVENANCE: about 2.4 °/√h);"
        f" full fit {arw_fit['value']:.3g} [{arw_fit['lo']:.3g}, {arw_fit['hi']:.3g}] °/√h;"
        " datasheet 3 °/√h (0.05 °/s/√Hz, unverified)",
        f"  bias instability, flat minimum / 0.664: {b:.3g} °/s = {b * 3600:.3g} °/h at "
        f"{fits['gx'].adev_min[0]:.6g} s (published curve's minimum 0.00521 °/s at 1310.7 s);"
        " datasheet in-run stability 0.007 °/s",
    ]
    for name in ("ax", "ay", "az"):
        w = fits[name].terms["white"]
        lines.append(f"  {name}: white {w.value / G:.3g} [{w.lo / G:.3g}, {w.hi / G:.3g}] g/√Hz "
                     "(PROVENANCE: about 5-7e-4 g/√Hz)")  # fmt: skip
    extra["arw_gx_0p1_5s_deg_sqrt_h"] = arw_band
    _write(out / "adis16405", "Table 1 - ADIS16405 static, 100 Hz, 10 000 s", curves, fits,
           extra, lines)  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "allan"))
    args = parser.parse_args(argv)
    out = Path(args.out)
    bench(out)
    adis(out)
    print(f"written under {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
