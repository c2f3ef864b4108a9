"""XLA:CPU options that make each filter loop one compiled kernel (a speed option only).

:func:`compile_loops_as_kernels` runs when ``jaxins`` is imported, before JAX is (it imports
no JAX itself).  ``JAXINS_XLA_LOOPS=0`` in the environment turns it off; the results are the
same either way to the last bits (``tests/test_precision.py``).  A program that starts JAX's
backend before importing jaxins keeps the speed by exporting the options itself, e.g.
``XLA_FLAGS="--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=1000000000000000
--xla_cpu_experimental_ynn_fusion_type=-individual_dot,-reduce --xla_cpu_prefer_vector_width=512"``.
"""

from __future__ import annotations

import os
import sys
import warnings

__all__ = ["XLA_OPTIONS", "compile_loops_as_kernels"]

# XLA:CPU runs a while loop (what lax.scan becomes) either as one compiled kernel or, when
# one iteration touches more than this many bytes (1 kB by default), by dispatching every
# fused operation of its body separately, at about 100 ns each.  A filter step has 60 to 80
# such operations on 7x7 matrices, so dispatch costs more than the arithmetic: compiled as
# one kernel the attitude filter runs about twice as fast.  A small matrix product written
# with `@` in a model (the translation block's R(q) v) is handed to the YNNPACK library,
# which a single kernel cannot call, and so is a multiply-and-sum over a batch of them once
# it holds about 8,000 elements (a product of 10x10 matrices under `jax.vmap` over 8 or more
# parameter sets, which made the vmapped filter 10x slower per member); leaving dots and
# reductions to XLA's own code keeps the loop whole.  With the walkers of a sampler as the
# innermost axis (:mod:`jaxins._lanes`), 8 float64 members fill one 512-bit vector where the
# machine has them; LLVM's default of 256-bit vectors made those loops up to 4x slower (it
# changes no result: without fast-math LLVM does not reorder sums).  These options can only be given
# through XLA_FLAGS before JAX starts its CPU backend, hence at import.
XLA_OPTIONS = (
    ("--xla_backend_extra_options=", "xla_cpu_small_while_loop_byte_threshold", f"={10**15}"),
    ("--xla_cpu_experimental_ynn_fusion_type=", "", "-individual_dot,-reduce"),
    ("--xla_cpu_prefer_vector_width=", "", "512"),
)


def compile_loops_as_kernels() -> None:
    """Set the XLA:CPU options above in ``XLA_FLAGS``, where they are not set already.

    ``JAXINS_XLA_LOOPS=0`` leaves ``XLA_FLAGS`` alone.  Warns when JAX's backend is
    already running, because the options then have no effect.
    """
    if os.environ.get("JAXINS_XLA_LOOPS", "1") == "0":
        return
    flags = os.environ.get("XLA_FLAGS", "").split()
    missing = [
        option
        for option in XLA_OPTIONS
        if not any(flag.startswith(option[0]) and option[1] in flag for flag in flags)
    ]
    if not missing:
        return
    started = False
    if "jax" in sys.modules:  # JAX may have started its backend already
        try:
            from jax._src.xla_bridge import backends_are_initialized

            started = backends_are_initialized()
        except (ImportError, AttributeError):  # pragma: no cover - private JAX API moved
            pass
    if started:
        warnings.warn(
            "jaxins was imported after JAX started its backend, so XLA cannot compile the "
            "filter loops as single kernels (about 2x slower on CPU); import jaxins first or "
            "set XLA_FLAGS to " + " ".join("".join(option) for option in missing),
            RuntimeWarning,
            stacklevel=3,
        )
        return
    for prefix, key, value in missing:
        for i, flag in enumerate(flags):
            if key and flag.startswith(prefix):  # a map option: comma-separated key=value
                flags[i] = f"{flag},{key}{value}" if flag != prefix else prefix + key + value
                break
        else:
            flags.append(prefix + key + value)
    os.environ["XLA_FLAGS"] = " ".join(flags)
