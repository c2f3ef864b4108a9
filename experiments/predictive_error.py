"""Monte Carlo error of the report's predictive intervals against the number of samples pushed.

Run from the repository root (about 4 minutes on the 2-core machine)::

    PYTHONPATH=. python experiments/predictive_error.py [--pool 768] [--reps 400]

``jaxins report`` pushes ``--predictive`` posterior samples (48 by default) through the
reconstruction and takes the quantiles of the Gaussian mixture they give.  Its only Monte
Carlo error is the choice of those samples.  This script runs the report's pipeline on the
bundled launch once with a large pool of pushed samples, then draws ``m`` of the pool, many
times, in two ways:

- **random**: ``m`` at random (with replacement, as from an unlimited posterior);
- **stratified**: :func:`tuning.posterior.stratified_choice` on one block's levels, one
  sample per cell of equal count.  The report stratifies both blocks' samples and pairs them
  at random; the pool's rows pair the blocks at random, so stratifying them on the attitude
  levels is exactly the report's scheme for the final inclination (a function of the
  attitude levels alone).  Depth and penetration depend on both blocks: each one-block
  stratification takes only that block's share of their spread away, so the report's error
  for them is at most the smaller of the two (for effects that add).

For each quantity and each of the five quantiles (2.5, 16, 50, 84, 97.5 %) it prints the RMS
difference from the whole pool's quantile, in % of the pool's 95 % half-width, the largest of
the five per quantity; writes ``experiments/out/predictive_error.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", default=str(ROOT / "data" / "launch.csv"))
    parser.add_argument("--pool", type=int, default=768, help="samples pushed once")
    parser.add_argument("--reps", type=int, default=400, help="draws of m per setting")
    parser.add_argument("--m", default="16,32,48,64,128", help="predictive sizes compared")
    parser.add_argument("--seed", type=int, default=0)
    args = parser.parse_args()

    import jax.numpy as jnp
    import numpy as np

    import jaxins
    from jaxins.records import read_record
    from tuning.posterior import mixture_quantiles, stratified_choice
    from tuning.report import QUANTITIES, ReportSettings, posterior_report

    jaxins.enable_float64()
    record = read_record(args.record)
    report = posterior_report(record, ReportSettings(predictive=args.pool, seed=args.seed))
    p = report.predictive
    ok = np.all(np.isfinite(p.means) & np.isfinite(p.sigmas), axis=1)
    means, sigmas = p.means[ok], p.sigmas[ok]
    levels = {"attitude": p.draws[0][ok], "translation": p.draws[1][ok]}
    probabilities = jnp.asarray([0.025, 0.16, 0.5, 0.84, 0.975])

    def quantiles(idx: np.ndarray) -> np.ndarray:
        return np.asarray(
            mixture_quantiles(jnp.asarray(means[idx]), jnp.asarray(sigmas[idx]), probabilities)
        )

    reference = quantiles(np.arange(means.shape[0]))
    half = 0.5 * (reference[4] - reference[0])
    rng = np.random.default_rng(args.seed + 1)
    rows = []
    for m in (int(v) for v in args.m.split(",")):
        for method in ("random", "stratified attitude", "stratified translation"):
            errors = []
            for _ in range(args.reps):
                if method == "random":
                    idx = rng.choice(means.shape[0], m, replace=True)
                else:
                    idx = stratified_choice(levels[method.split()[1]], m, rng)
                errors.append((quantiles(idx) - reference) / half)
            rms = 100.0 * np.sqrt(np.mean(np.square(errors), axis=0))  # (5 quantiles, 3)
            rows.append(
                {
                    "m": m,
                    "method": method,
                    "rms_percent_of_half_width": {
                        q: [float(v) for v in rms[:, j]] for j, q in enumerate(QUANTITIES)
                    },
                    "worst_percent": {q: float(rms[:, j].max()) for j, q in enumerate(QUANTITIES)},
                }
            )
            worst = "  ".join(f"{q} {rows[-1]['worst_percent'][q]:5.2f} %" for q in QUANTITIES)
            print(f"m = {m:4d} {method:22s} {worst}", flush=True)
    result = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "record": args.record,
        "pool": int(means.shape[0]),
        "reps": args.reps,
        "seed": args.seed,
        "pool_95_half_width": {q: float(half[j]) for j, q in enumerate(QUANTITIES)},
        "rows": rows,
    }
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "predictive_error.json").write_text(json.dumps(result, indent=2))


if __name__ == "__main__":
    main()
