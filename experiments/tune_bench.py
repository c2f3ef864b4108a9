"""Benchmark: tuning both filter blocks on the bundled 60 s launch, compilation included.

Run from the repository root::

    PYTHONPATH=. python experiments/tune_bench.py [--record data/launch.csv] [--warm]

Prints (and writes to ``experiments/out/tune_bench.json``):

* the wall time of :func:`tuning.tune` on the record from a cold start (nothing compiled in
  this process, JAX's persistent compilation cache off), with its split per block:
  compilation of the value-and-gradient, evaluations, iterations;
* the time of one likelihood-and-gradient evaluation of each block, measured on its own (one
  thread, 10 evaluations after a warm-up), and of one likelihood value for comparison;
* with ``--warm``, a second :func:`tuning.tune` in the same process (compiled functions
  reused): the optimisation alone;
* the machine's load average before and after, since the 2-core machine may be shared.

The issue's target: both blocks in under 60 s on this 2-core machine, compilation included.
"""

from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path

os.environ.setdefault("JAX_ENABLE_COMPILATION_CACHE", "false")

T_START = time.perf_counter()

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402

import jaxins  # noqa: E402
from jaxins import records  # noqa: E402
from tuning import TuneSettings, tune  # noqa: E402
from tuning.likelihood import _log_posterior  # noqa: E402
from tuning.optimize import Evaluator  # noqa: E402

jaxins.enable_float64()

ROOT = Path(__file__).resolve().parents[1]


def _time_evaluations(problem, u, repeats: int = 10) -> dict[str, float]:
    """Seconds per value-and-gradient (the optimiser's unit of work) and per value alone."""
    ev = Evaluator(problem, workers=1)
    try:
        compiled = ev._compiled
        jax.block_until_ready(compiled(jnp.asarray(u), problem.data))
        t0 = time.perf_counter()
        for i in range(repeats):
            jax.block_until_ready(compiled(jnp.asarray(u + 1e-6 * i), problem.data))
        per_grad = (time.perf_counter() - t0) / repeats
    finally:
        ev.close()
    value = jax.jit(_log_posterior, static_argnums=2)
    jax.block_until_ready(value(jnp.asarray(u), problem.data, problem.spec))
    t0 = time.perf_counter()
    for i in range(repeats):
        jax.block_until_ready(value(jnp.asarray(u + 1e-6 * i), problem.data, problem.spec))
    per_value = (time.perf_counter() - t0) / repeats
    return {"value_and_gradient_s": per_grad, "value_s": per_value}


def _block_summary(fit) -> dict:
    return {
        "seconds": fit.seconds,
        "compile_seconds": fit.compile_seconds,
        "evaluations": fit.evaluations,
        "seconds_per_evaluation_in_fit": fit.seconds_per_evaluation,
        "iterations_best_start": fit.iterations,
        "steps_per_start": [s.steps for s in fit.starts],
        "starts_agree": fit.agree,
        "loglik_before": fit.loglik_before,
        "loglik_after": fit.loglik_after,
        "grad_norm": fit.grad_norm,
        "values": fit.values,
        "stderr_log": fit.stderr_u,
    }


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", default=str(ROOT / "data" / "launch.csv"))
    parser.add_argument("--warm", action="store_true", help="also time a second, warm run")
    parser.add_argument("--out", default=str(ROOT / "experiments" / "out" / "tune_bench.json"))
    args = parser.parse_args()

    load_before = os.getloadavg()
    record = records.read_record(args.record)
    t_imports = time.perf_counter() - T_START
    t0 = time.perf_counter()
    result = tune(record, TuneSettings(block="both"))
    cold = time.perf_counter() - t0
    print(f"record {args.record}: {record.n} samples at {record.sample_rate:.4g} Hz")
    print(f"load average before: {load_before[0]:.2f} (1 min), cores: {os.cpu_count()}")
    print(f"imports and reading: {t_imports:.1f} s")
    print(f"tune, both blocks, cold (compilation included): {cold:.1f} s")
    summary = {
        "record": args.record,
        "samples": record.n,
        "cores": os.cpu_count(),
        "load_average_before": load_before,
        "imports_and_read_s": t_imports,
        "tune_cold_s": cold,
        "blocks": {},
        "per_evaluation": {},
    }
    problems = {}
    for fit in result.fits:
        s = _block_summary(fit)
        summary["blocks"][fit.block] = s
        print(
            f"  {fit.block:<12} {fit.seconds:5.1f} s: compile {fit.compile_seconds:4.1f} s, "
            f"{fit.evaluations} evaluations ({fit.seconds_per_evaluation:.3f} s each with "
            f"{len(fit.starts)} starts in parallel), steps per start {s['steps_per_start']}, "
            f"starts agree: {fit.agree}"
        )
    # per-evaluation times on their own
    from tuning.optimize import translation_block, tune_setup

    setup = tune_setup(record, TuneSettings(block="both"))
    problems["attitude"] = setup.attitude
    problems["translation"], _ = translation_block(setup, result.attitude.u)
    for block, problem in problems.items():
        times = _time_evaluations(problem, problem.parameters.reference)
        summary["per_evaluation"][block] = times
        print(
            f"  {block:<12} one likelihood + gradient: {times['value_and_gradient_s'] * 1e3:.0f} ms"
            f" (likelihood alone {times['value_s'] * 1e3:.0f} ms, {record.n} steps)"
        )
    if args.warm:
        t0 = time.perf_counter()
        warm = tune(record, TuneSettings(block="both"))
        summary["tune_warm_s"] = time.perf_counter() - t0
        print(
            f"tune, both blocks, warm (compiled functions reused): {summary['tune_warm_s']:.1f} s"
        )
        summary["warm_blocks"] = {f.block: _block_summary(f) for f in warm.fits}
    summary["load_average_after"] = os.getloadavg()
    print(f"load average after: {summary['load_average_after'][0]:.2f}")
    target = "met" if cold < 60.0 else "NOT met"
    print(f"target (both blocks under 60 s, compilation included): {target}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    with open(args.out, "w", encoding="utf-8") as handle:
        json.dump(summary, handle, indent=2, default=lambda o: np.asarray(o).tolist())
        handle.write("\n")


if __name__ == "__main__":
    main()
