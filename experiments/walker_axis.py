"""The report's programs with XLA's default options and with the walker-axis ones.

Run from the repository root (about 2 minutes on the 2-core machine)::

    PYTHONPATH=. python experiments/walker_axis.py [--record data/launch.csv] [--repeat 5]

For each of the two option sets (``XLA_FLAGS`` of :mod:`jaxins._xla` alone, and with
:data:`jaxins._xla.WALKER_AXIS_OPTIONS`) a fresh process, pinned to one core where
``os.sched_setaffinity`` allows, builds the launch problem of the record and times, after
compiling each (compile CPU time reported apart): both blocks' batched log-probabilities
(a chunk of 16 walkers), their walker-by-walker programs, the tuning's value and
gradient (forward mode), and the predictive's program (one sample of levels).  Prints a table
of milliseconds per walker (per evaluation for the gradient, per sample for the predictive)
and writes ``experiments/out/walker_axis.json``.  Each time is the best of ``--repeat``
calls; the machine is shared, so compare the two columns of one run.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def measure(record: str, repeat: int, walker_axis: bool) -> dict:
    """The timings in this process, with the walker-axis options or without."""
    import jaxins
    from jaxins._xla import compile_for_walker_axis

    if walker_axis and not compile_for_walker_axis():
        sys.exit("the walker-axis options could not be set in this process")

    jaxins.enable_float64()
    import jax
    import numpy as np

    from jaxins.records import read_record
    from tuning import optimize, report

    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    rec = read_record(record)
    setup = optimize.tune_setup(rec, optimize.TuneSettings())
    blocks = {
        "attitude": setup.attitude,
        "translation": optimize.translation_block(setup, setup.attitude.parameters.reference)[0],
    }

    def best(fn) -> float:
        fn()
        times = []
        for _ in range(repeat):
            start = time.perf_counter()
            fn()
            times.append(time.perf_counter() - start)
        return min(times)

    def cpu(fn) -> float:
        start = time.process_time()
        fn()
        return time.process_time() - start

    out: dict = {"xla_flags": os.environ.get("XLA_FLAGS", "")}
    for name, problem in blocks.items():
        evaluate = report.chain_evaluator(problem, report.ReportSettings(workers=1))
        ref = np.asarray(problem.parameters.reference)
        chunk = np.repeat(ref[None], evaluate.lanes, axis=0)
        batched_compile = cpu(lambda e=evaluate, r=ref: e.compile(r))
        single_compile = cpu(lambda e=evaluate, r=ref: e.compile(r, single=True))
        gradient_compile = cpu(lambda p=problem: optimize._compiled_value_and_grad(p))
        program = optimize._compiled_value_and_grad(problem)
        u = jax.numpy.asarray(ref)
        out[name] = {
            "batched_ms_per_walker": 1e3
            * best(lambda e=evaluate, c=chunk: e(c, threaded=False))
            / evaluate.lanes,
            "single_ms": 1e3 * best(lambda e=evaluate, r=ref: e.one(r)),
            "gradient_ms": 1e3
            * best(lambda p=program, x=u, d=problem.data: jax.block_until_ready(p(x, d))),
            "batched_compile_cpu_s": batched_compile,
            "single_compile_cpu_s": single_compile,
            "gradient_compile_cpu_s": gradient_compile,
        }
        evaluate.close()
    # the predictive's program (one sample of levels: filters, smoothers, summary)
    sets = (setup.attitude.parameters, setup.translation)
    start = time.process_time()
    args, program = report._push_program(setup.prepared, sets)
    compile_s = time.process_time() - start
    row = [np.asarray(p.reference) for p in sets]
    seconds = best(lambda: jax.block_until_ready(program(*row, *args)[:6]))
    out["predictive"] = {"ms_per_sample": 1e3 * seconds, "compile_cpu_s": compile_s}
    return out


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", default=str(ROOT / "data" / "launch.csv"))
    parser.add_argument("--repeat", type=int, default=5)
    parser.add_argument("--child", choices=("default", "walker"), help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.record, args.repeat, args.child == "walker")))
        return

    results = {}
    for label, child in (("default", "default"), ("walker axis", "walker")):
        # jaxins sets its own options at import (and the walker axis where asked)
        env = dict(os.environ, XLA_FLAGS="", JAXINS_CACHE_DIR="off", PYTHONPATH=str(ROOT))
        argv = [sys.executable, __file__, "--child", child, "--record", args.record]
        done = subprocess.run(
            [*argv, "--repeat", str(args.repeat)], env=env, capture_output=True, text=True
        )
        if done.returncode != 0:
            sys.exit(f"the {label} run failed: {done.stderr[-2000:]}")
        results[label] = json.loads(done.stdout.strip().splitlines()[-1])

    rows = [
        ("batched log-probability, ms a walker (16 walkers)", "batched_ms_per_walker"),
        ("walker by walker, ms", "single_ms"),
        ("value and gradient, ms", "gradient_ms"),
        ("batched program's compile, CPU s", "batched_compile_cpu_s"),
        ("walker-by-walker program's compile, CPU s", "single_compile_cpu_s"),
        ("value and gradient's compile, CPU s", "gradient_compile_cpu_s"),
    ]
    print(f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores, one used")
    print(
        "| | attitude: default | attitude: walker axis | translation: default | "
        "translation: walker axis |"
    )
    print("|---|---|---|---|---|")
    for label, key in rows:
        cells = [
            f"{results[o][b][key]:.2f}"
            for b in ("attitude", "translation")
            for o in ("default", "walker axis")
        ]
        print(f"| {label} | " + " | ".join(cells) + " |")
    for key, label in (("ms_per_sample", "ms a sample"), ("compile_cpu_s", "compile, CPU s")):
        both = ("default", "walker axis")
        cells = " | ".join(f"{results[o]['predictive'][key]:.2f}" for o in both)
        print(f"| predictive, {label} (default, walker axis) | {cells} | | |")
    out = ROOT / "experiments" / "out"
    out.mkdir(parents=True, exist_ok=True)
    (out / "walker_axis.json").write_text(json.dumps(results, indent=2) + "\n")


if __name__ == "__main__":
    main()
