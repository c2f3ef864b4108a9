"""``jaxins bench``: speed of the filters, compile time, gradient cost, and the filterpy peer.

Prints a table, or with ``--json`` one JSON object (:func:`jaxins.bench.benchmark` documents
the keys).  By default the process is pinned to one CPU core before JAX starts its CPU
backend, as the targets are stated per core; ``--all-cores`` leaves the affinity alone.
"""

from __future__ import annotations

import argparse
import json
import math
import os

__all__ = ["register", "run"]


def register(subparsers: argparse._SubParsersAction) -> None:
    parser = subparsers.add_parser(
        "bench",
        help="time the attitude and translation filters, their gradient and a filterpy peer",
        description=(
            "Time the attitude and translation filters over a simulated record (after "
            "compilation, float64, CPU), jax.grad of the log-likelihood against one forward "
            "pass, and filterpy's ExtendedKalmanFilter on the same attitude model; compile "
            "times are reported apart."
        ),
    )
    parser.add_argument(
        "--samples", type=int, default=1_000_000, help="record length (default 1,000,000)"
    )
    parser.add_argument(
        "--peer-samples",
        type=int,
        default=20_000,
        help="samples run through filterpy (default 20,000; its speed is per sample)",
    )
    parser.add_argument(
        "--grad-samples", type=int, help="record length of the gradient timing (default --samples)"
    )
    parser.add_argument(
        "--repeat", type=int, default=3, help="timed runs after the first; the best counts (3)"
    )
    parser.add_argument("--no-peer", action="store_true", help="skip the filterpy peer")
    parser.add_argument(
        "--all-cores", action="store_true", help="do not pin the process to one CPU core"
    )
    parser.add_argument("--seed", type=int, default=0, help="sensor-noise seed (default 0)")
    parser.add_argument("--json", action="store_true", help="print one JSON object")
    parser.add_argument(
        "--no-progress",
        action="store_true",
        help="no live progress line (one line per stage is always written to stderr)",
    )
    parser.set_defaults(func=run)


def _pin_one_core() -> int | None:
    """Restrict this process to its first allowed CPU; returns that CPU (None if unsupported).

    Threads started later (JAX's thread pools) inherit the affinity.
    """
    if not hasattr(os, "sched_setaffinity"):
        return None
    cpu = min(os.sched_getaffinity(0))
    os.sched_setaffinity(0, {cpu})
    return cpu


def _fmt(value, unit: str = "", digits: int = 0) -> str:
    if value is None:
        return "n/a"
    if isinstance(value, float) and (math.isinf(value) or math.isnan(value)):
        return str(value)
    return f"{value:,.{digits}f}{unit}"


def _sci(value) -> str:
    return "n/a" if value is None else f"{value:.2e}"


def _table(r: dict) -> str:
    def met(key: str) -> str:
        state = r["targets"][key]["met"]
        return "" if state is None else ("  target met" if state else "  TARGET MISSED")

    m = r["machine"]
    rows = [
        f"jaxins bench: {r['samples']:,} samples, float64, {m['backend']} "
        f"({m['cpu']}, {m['cores_available']} core(s)), jax {m['jax']}",
        "",
        f"  attitude filter      {_fmt(r['attitude_samples_per_s'], ' samples/s'):>22}"
        f"   (>= 300,000){met('attitude_samples_per_s')}",
        f"  translation filter   {_fmt(r['translation_samples_per_s'], ' samples/s'):>22}",
        f"  per CPU second       attitude {_fmt(r['attitude_samples_per_cpu_s'])}, translation "
        f"{_fmt(r['translation_samples_per_cpu_s'])}, grad / forward "
        f"{_fmt(r['grad_over_forward_cpu'], 'x', 2)}",
        f"  grad / forward       {_fmt(r['grad_over_forward'], 'x', 2):>22}"
        f"   (<= 4){met('grad_over_forward')}   over {r['grad_samples']:,} samples",
        f"  filterpy EKF         {_fmt(r['filterpy_samples_per_s'], ' samples/s'):>22}"
        f"   over {r['filterpy_samples']:,} samples",
        f"  speed-up vs filterpy {_fmt(r['speedup_vs_filterpy'], 'x', 1):>22}"
        f"   (>= 30){met('speedup_vs_filterpy')}",
        f"  max |x - x_filterpy| {_sci(r['max_abs_diff_vs_filterpy']):>22}"
        f"   (< 1e-8){met('max_abs_diff_vs_filterpy')}",
        f"  max |var - filterpy| {_sci(r['max_abs_diff_variance_vs_filterpy']):>22}",
        "",
        "  compile (s)          attitude {:.2f}  translation {:.2f}  log-likelihood {:.2f}  "
        "gradient {:.2f}".format(
            r["attitude_compile_s"],
            r["translation_compile_s"],
            r["loglik_compile_s"],
            r["grad_compile_s"],
        ),
        "  trace (s)            attitude {:.2f}  translation {:.2f}  gradient {:.2f}".format(
            r["attitude_trace_s"], r["translation_trace_s"], r["grad_trace_s"]
        ),
        f"  persistent cache     {r['compilation_cache_hits']} hit(s), "
        f"{r['compilation_cache_misses']} miss(es)"
        + (f" in {m['compilation_cache_dir']}" if m["compilation_cache_dir"] else " (off)"),
        "  run (s)              attitude {:.3f}  translation {:.3f}  log-likelihood {:.3f}  "
        "gradient {:.3f}   best of {}".format(
            r["attitude_run_s"],
            r["translation_run_s"],
            r["loglik_run_s"],
            r["grad_run_s"],
            r["repeat"],
        ),
    ]
    return "\n".join(rows)


def run(args: argparse.Namespace) -> int:
    if args.samples < 2 or args.peer_samples < 2:
        raise ValueError("--samples and --peer-samples must be at least 2")
    if args.grad_samples is not None and args.grad_samples < 2:
        raise ValueError("--grad-samples must be at least 2")
    if args.repeat < 1:
        raise ValueError("--repeat must be at least 1")
    if not args.no_peer:
        try:
            import filterpy  # noqa: F401
        except ModuleNotFoundError:
            raise ValueError(
                "the filterpy peer needs filterpy (pip install 'jaxins[bench]'), or pass --no-peer"
            ) from None
    if not args.all_cores:
        _pin_one_core()
    from jaxins.bench import benchmark
    from jaxins.cli._progress import Stages, live_progress

    stages = Stages("jaxins bench", live=live_progress(args.no_progress))
    result = benchmark(
        samples=args.samples,
        peer_samples=args.peer_samples,
        grad_samples=args.grad_samples,
        repeat=args.repeat,
        peer=not args.no_peer,
        seed=args.seed,
        stage=stages.start,
        advance=stages.update,
    )
    stages.finish()
    print(json.dumps(result) if args.json else _table(result))
    return 0
