"""Wall time of ``jaxins report`` on the bundled launch, cold and from the compilation cache.

Run from the repository root (about 10 minutes on the 2-core machine)::

    PYTHONPATH=. python experiments/report_bench.py [--record data/launch.csv]

Runs the command twice in fresh processes with a new, empty persistent compilation cache
(``JAXINS_CACHE_DIR``): the first run compiles everything, the second finds it in the cache.
Prints, for each, the wall time of the whole command, the time per stage, each block's chain
(steps, walkers, length in autocorrelation times) and the speed-up of the batched, threaded
log-probability over walker-by-walker calls; writes ``experiments/out/report_bench.json``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", default=str(ROOT / "data" / "launch.csv"))
    args = parser.parse_args()
    cache = tempfile.mkdtemp(prefix="jaxins-cache-")
    env = dict(os.environ, JAXINS_CACHE_DIR=cache, PYTHONPATH=str(ROOT))
    runs = []
    for label in ("cold cache", "warm cache"):
        out = tempfile.mkdtemp(prefix="jaxins-report-")
        began = time.perf_counter()
        done = subprocess.run(
            [sys.executable, "-m", "jaxins.cli", "report", args.record, "--json", "--out", out],
            env=env,
            capture_output=True,
            text=True,
            check=False,
        )
        wall = time.perf_counter() - began
        if done.returncode != 0:
            sys.exit(f"jaxins report failed: {done.stderr[-2000:]}")
        doc = json.loads(done.stdout)
        run = {"run": label, "wall_s": wall, "timing_s": doc["timing_s"]}
        for block, d in doc["diagnostics"].items():
            run[block] = {
                k: d[k]
                for k in (
                    "walkers",
                    "steps",
                    "chain_in_autocorr_times",
                    "acceptance_fraction",
                    "seconds",
                    "vectorized_speedup",
                    "vectorized_speedup_one_thread",
                )
            }
        run["intervals"] = {k: doc[k] for k in ("final_inclination_deg", "penetration_m")}
        runs.append(run)
        print(json.dumps(run, indent=1), flush=True)
    result = {
        "machine": f"{platform.processor() or platform.machine()}, {os.cpu_count()} cores",
        "runs": runs,
    }
    (ROOT / "experiments" / "out").mkdir(parents=True, exist_ok=True)
    (ROOT / "experiments" / "out" / "report_bench.json").write_text(json.dumps(result, indent=2))
    for run in runs:
        print(f"{run['run']}: {run['wall_s']:.0f} s")


if __name__ == "__main__":
    main()
