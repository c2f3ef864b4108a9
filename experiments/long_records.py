"""Long records: the attitude block's final tilt against its σ, from 1e5 to 1e7 samples.

Run from the repository root (1e5 to 1e7 samples, 3 seeds: about 6 minutes on the 2-core
machine, 2 GB of memory at 1e7)::

    python experiments/long_records.py --samples 1e5,1e6,1e7 --seeds 3
    python experiments/long_records.py --samples 1e6 --heading-sigma-max none   # no cap
    python experiments/long_records.py --samples 6e4 --float32                   # 600 s
    python experiments/long_records.py --samples 1e5,1e6 --full   # all of reconstruct

Records (100 Hz by default, ``--rate``):

* ``static``: the IMU at rest for the whole record, the long axis (body z) 0.200° off the
  vertical; an accelerometer bias (2.0 mg along the lean, 2 mg along the axis) makes the
  tilt that gravity shows 0.314°.  At rest the bias and the tilt cannot be told apart, so
  the filter's σ must cover the true tilt with the bias prior's uncertainty (0.286° for the
  5 mg σ of ``reconstruct``): it must not shrink below that, and the estimate must stay at
  the gravity-visible tilt.  Gyro bias (0.25, -0.35, 0.15) °/s, ARW 0.5 °/√h, accelerometer
  white noise 0.0006 g/√Hz.
* ``launch``: the default simulated launch (60 s, :func:`jaxins.simulate.simulate_launch`)
  followed by the same sensor at rest in its final attitude up to the record's length; the
  spin during the fall lets the block separate bias and tilt.

The attitude block's parameters are those of :func:`jaxins.reconstruct.prepare` (events,
noise levels, priors, gravity masked inside the launch), with the heading cap of
:meth:`jaxins.attitude.AttitudeDynamics.bound_covariance` set by ``--heading-sigma-max``
(rad, ``none`` for no cap).  The forward filter runs with ``store="final"``, in a child
process per record, so that the peak memory (``ru_maxrss``) is that record's.  Columns:
tilt estimate and σ (°), z = (estimate − truth)/σ, for static records also z against the
gravity-visible tilt, the heading σ (°), the condition number of the 9x9 covariance of
(rotation error, gyro biases, accelerometer biases) in rad and SI units, seconds and peak
memory (MB).  ``--float32`` runs the child without float64 (everything in float32,
time stamps included).

Measured (float64, static, 3 seeds; the bias prior's σ is 0.286°):

* no cap: 1e6 samples 0.566/0.135/0.160 ± 0.07° (heading σ 330°, condition 2e10); 1e7
  samples 0.658 ± 0.019° (z = 24, heading σ 7,300°, condition 1e13);
* cap 0.1 rad: σ 0.284° at 1e5, 0.268° at 1e6, 0.195° at 1e7, |z| ≤ 1.1 against the truth
  and ≤ 0.6 against the visible tilt, condition 6.7e6 at every length; 5 s per 1e6 samples,
  2 GB at 1e7.

What remains with the cap is the EKF's own second-order loss: its Jacobians are evaluated
at an estimate that the sensor noise jitters by about 1e-4 rad, which turns the tilt/bias
direction a little from step to step and so lets it gain a little spurious information
(with noise-free data the σ stays at 0.2859° over 1e6 samples; gyro noise alone gives
0.277°, accelerometer noise alone 0.278°).  It grows with the record's duration, not with
the cap (0.196° at 1e7 samples for caps from 0.03 to 0.3 rad).
"""

from __future__ import annotations

import argparse
import json
import math
import resource
import subprocess
import sys
import time

import numpy as np

G = 9.80665
TILT_DEG = 0.2
VISIBLE_DEG = 0.314
AZIMUTH_DEG = 45.0


def static_record(n: int, seed: int, rate: float = 100.0):
    """A static record (see the module docstring): ``(ImuRecord, truth tilt °, visible °)``."""
    from jaxins.record import ImuRecord

    rng = np.random.default_rng(seed)
    az = math.radians(AZIMUTH_DEG)
    lean = np.array([math.cos(az), math.sin(az), 0.0])

    def up_body(tilt_deg):  # body-frame up vector of a pile leaning towards `lean`
        th = math.radians(tilt_deg)
        return np.array([-math.sin(th) * lean[0], -math.sin(th) * lean[1], math.cos(th)])

    up = up_body(TILT_DEG)
    bias = G * (up_body(VISIBLE_DEG) - up) + np.array([0.0, 0.0, 2e-3 * G])
    t = np.arange(n) / rate
    gyro = np.radians([0.25, -0.35, 0.15]) + (math.radians(0.5) / 60.0) * math.sqrt(
        rate
    ) * rng.standard_normal((n, 3))
    accel = G * up + bias + 0.0006 * G * math.sqrt(rate) * rng.standard_normal((n, 3))
    seen = up + bias / G
    visible = math.degrees(math.acos(seen[2] / np.linalg.norm(seen)))
    record = ImuRecord(t=t, gyro=gyro, accel=accel, source=f"static(seed={seed})")
    return record, TILT_DEG, visible


def launch_record(n: int, seed: int, rate: float = 100.0):
    """The default launch, then the same sensor at rest up to ``n`` samples."""
    from jaxins import quaternion as quat
    from jaxins import simulate as sim
    from jaxins.record import ImuRecord

    sensor = sim.SensorConfig(imu_rate_hz=rate)
    record, truth = sim.simulate_launch(seed, sim.LaunchConfig(), sensor)
    m = n - record.n
    if m <= 0:
        raise ValueError(f"a launch record has at least {record.n} samples")
    rng = np.random.default_rng(seed + 1000)
    up = np.asarray(quat.rotate_inverse(truth.q[-1], np.array([0.0, 0.0, G])))

    def quantise(x, lsb):
        return np.round(x / lsb) * lsb

    gyro = truth.gyro_bias_t[-1] + sensor.gyro_sigma * rng.standard_normal((m, 3))
    accel = up + truth.accel_bias_t[-1] + sensor.accel_sigma * rng.standard_normal((m, 3))
    t = np.arange(n) / rate
    record = ImuRecord(
        t=t,
        gyro=np.concatenate([record.gyro, quantise(gyro, math.radians(sensor.gyro_lsb_deg_s))]),
        accel=np.concatenate([record.accel, quantise(accel, sensor.accel_lsb_mg * 1e-3 * G)]),
        source=f"launch(seed={seed}) + rest",
    )
    return record, truth.final_inclination_deg, math.nan


def forward(record, heading_sigma_max: float | None, *, float32: bool = False) -> dict:
    """The attitude block of :func:`jaxins.reconstruct.prepare` forward over the record."""
    import jax
    import jax.numpy as jnp

    from jaxins import cascade, ekf
    from jaxins import quaternion as quat
    from jaxins import reconstruct as rc
    from jaxins.attitude import AttitudeTheta

    prep = rc.prepare(record)
    pa = prep.attitude
    cap = math.inf if heading_sigma_max is None else heading_sigma_max
    pa = pa._replace(dynamics=AttitudeTheta(jnp.asarray(cap, dtype=pa.x0.dtype)))
    t, gyro, gravity = prep.inputs.t, prep.inputs.gyro, prep.inputs.gravity_observations()
    if float32:
        pa = jax.tree.map(lambda a: jnp.asarray(a, jnp.float32), pa)
        gyro, gravity = gyro.astype(jnp.float32), gravity.astype(jnp.float32)
    dynamics, measurements = cascade.attitude_models()

    @jax.jit
    def run(pa, t, gyro, gravity):
        r = ekf.filter(dynamics, measurements, pa, t, gyro, (gravity,), store="final")
        return r.x_final, r.P_final

    clock = time.perf_counter()
    x, P = jax.block_until_ready(run(pa, t, gyro, gravity))
    seconds = time.perf_counter() - clock
    x, P = np.asarray(x, dtype=float), np.asarray(P, dtype=float)
    return {"seconds": seconds, **tilt_and_conditioning(x, P, quat)}


def full(record) -> dict:
    """The whole of :func:`jaxins.reconstruct.reconstruct` (both blocks, smoothed)."""
    from jaxins import reconstruct as rc

    clock = time.perf_counter()
    recon = rc.reconstruct(record)
    seconds = time.perf_counter() - clock
    v, e = recon.values, recon.sigma
    return {
        "seconds": seconds,
        "tilt_deg": v["final_inclination_deg"],
        "sigma_deg": e["final_inclination_deg"],
        "heading_sigma_deg": math.nan,
        "cond": math.nan,
        "finite": True,
    }


def tilt_and_conditioning(x: np.ndarray, P: np.ndarray, quat) -> dict:
    """Tilt (°) and its σ, heading σ (°), condition of the tangent-space covariance."""
    import jax
    import jax.numpy as jnp

    q = jnp.asarray(x[:4])
    tilt, grad = jax.value_and_grad(lambda q: quat.inclination(quat.normalize(q)))(q)
    grad = np.asarray(grad)
    sigma = math.sqrt(max(float(grad @ P[:4, :4] @ grad), 0.0))
    a, b, c, d = x[:4] / np.linalg.norm(x[:4])
    left = np.array([[-b, -c, -d], [a, d, -c], [-d, a, b], [c, -b, a]])
    J = np.zeros((x.shape[0] - 1, x.shape[0]))
    J[:3, :4] = 2.0 * left.T  # rotation error δθ = 2 Lᵀ δq
    J[3:, 4:] = np.eye(x.shape[0] - 4)
    C = J @ P @ J.T
    ev = np.linalg.eigvalsh(0.5 * (C + C.T))
    finite = bool(np.all(np.isfinite(P)) and np.all(np.isfinite(x)))
    return {
        "tilt_deg": math.degrees(float(tilt)),
        "sigma_deg": math.degrees(sigma),
        "heading_sigma_deg": math.degrees(math.sqrt(max(C[2, 2], 0.0))),
        "cond": float(ev[-1] / ev[0]) if ev[0] > 0 else math.inf,
        "min_eig_rel": float(ev[0] / ev[-1]),
        "asym": float(np.max(np.abs(P - P.T)) / np.max(np.abs(P))),
        "finite": finite,
    }


def child(args: argparse.Namespace) -> None:
    from jaxins.precision import enable_float64

    enable_float64(not args.float32)
    make = static_record if args.kind == "static" else launch_record
    record, truth, visible = make(args.child_samples, args.child_seed, args.rate)
    row = full(record) if args.full else forward(record, args.cap, float32=args.float32)
    row.update(
        samples=args.child_samples,
        seed=args.child_seed,
        truth_deg=truth,
        visible_deg=visible,
        z_truth=(row["tilt_deg"] - truth) / row["sigma_deg"],
        z_visible=(row["tilt_deg"] - visible) / row["sigma_deg"],
        peak_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
    )
    print(json.dumps(row))


def parse_cap(text: str) -> float | None:
    return None if text.lower() in ("none", "inf", "off") else float(text)


def main(argv: list[str] | None = None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--samples", default="1e5,1e6,1e7", help="comma-separated lengths")
    parser.add_argument("--seeds", type=int, default=3, help="records per length")
    parser.add_argument("--kind", choices=("static", "launch"), default="static")
    parser.add_argument("--rate", type=float, default=100.0, help="IMU rate, Hz")
    parser.add_argument(
        "--heading-sigma-max", dest="cap", type=parse_cap, default=0.1,
        help="cap on the heading's σ, rad ('none': no cap; default 0.1)",
    )  # fmt: skip
    parser.add_argument("--float32", action="store_true", help="run the filter in float32")
    parser.add_argument(
        "--full",
        action="store_true",
        help="run the whole jaxins.reconstruct.reconstruct (smoothed cascade, its default "
        "heading cap) instead of the forward attitude block",
    )
    parser.add_argument("--json", action="store_true", help="one JSON object per row")
    parser.add_argument("--child-samples", type=int, help=argparse.SUPPRESS)
    parser.add_argument("--child-seed", type=int, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child_samples is not None:
        child(args)
        return
    sizes = [int(float(s)) for s in args.samples.split(",")]
    cap = "none" if args.cap is None else repr(args.cap)
    mode = "float32" if args.float32 else "float64"
    what = "jaxins.reconstruct (smoothed)" if args.full else "forward attitude block"
    print(f"{args.kind} records at {args.rate:g} Hz, {what}, {mode}, heading_sigma_max={cap}")
    if not args.json:
        print(
            f"{'samples':>9} {'seed':>4} {'tilt°':>7} {'σ°':>6} {'z_true':>7} {'z_vis':>6} "
            f"{'head σ°':>8} {'cond':>8} {'s':>6} {'MB':>6}"
        )
    for n in sizes:
        for seed in range(args.seeds):
            cmd = [sys.executable, __file__, "--child-samples", str(n), "--child-seed", str(seed)]
            cmd += ["--kind", args.kind, "--rate", str(args.rate), "--heading-sigma-max", cap]
            cmd += ["--float32"] if args.float32 else []
            cmd += ["--full"] if args.full else []
            out = subprocess.run(cmd, capture_output=True, text=True, check=False)
            if out.returncode != 0:
                print(f"{n:>9} {seed:>4} failed: {out.stderr.strip().splitlines()[-1:]}")
                continue
            row = json.loads(out.stdout.strip().splitlines()[-1])
            if args.json:
                print(json.dumps(row))
                continue
            print(
                f"{n:>9.0e} {seed:>4} {row['tilt_deg']:7.3f} {row['sigma_deg']:6.3f} "
                f"{row['z_truth']:7.2f} {row['z_visible']:6.2f} {row['heading_sigma_deg']:8.3g} "
                f"{row['cond']:8.2g} {row['seconds']:6.1f} {row['peak_mb']:6.0f}",
                flush=True,
            )


if __name__ == "__main__":
    main()
