"""Walker-by-walker calls of a log-probability, timed in a process of their own.

``jaxins report`` compiles its programs for the walker axis (LLVM's loop unrolling off,
:data:`jaxins._xla.WALKER_AXIS_OPTIONS`), which makes the batched log-probability about 30 %
faster per walker but a one-walker program about twice as slow.  The speed-up it prints
compares the batched call with calling the log-probability walker by walker, as emcee does
with a function that is not vectorised; timed in the same process, the walker-by-walker
side would run under options that do not suit it and the speed-up would be overstated.
:class:`WalkerByWalker` compiles and times those calls in a worker process started with
this package's default options (``XLA_FLAGS`` without the walker-axis ones), on the same
machine and data.  The worker is spawned at once (its imports overlap the caller's), the
programs compile there while the caller samples, and the timing runs when the caller waits
for it (both chains done), so that nothing else runs beside it.
"""

from __future__ import annotations

import multiprocessing
import os
import signal
import time
from concurrent.futures import Future, ProcessPoolExecutor
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from tuning.posterior import VectorizedLogProb

__all__ = ["WalkerByWalker"]

#: in the worker: each prepared log-probability's executable and arguments, by name
_PROGRAMS: dict[str, tuple[Any, tuple]] = {}


def _start(x64: bool, cache_dir: str | None) -> None:
    import jaxins
    from jaxins._aot import use_persistent_cache

    # Ctrl-C is the caller's to handle; the worker leaves when the caller shuts it down
    signal.signal(signal.SIGINT, signal.SIG_IGN)

    if x64:
        jaxins.enable_float64()
    if cache_dir:
        use_persistent_cache(cache_dir)


def _options() -> str:
    return os.environ.get("XLA_FLAGS", "")


def _prepare(name: str, log_prob, args: tuple, theta: np.ndarray) -> None:
    import jax
    import jax.numpy as jnp

    from jaxins._aot import compiled

    x = jnp.asarray(theta)
    program = compiled(jax.jit(log_prob), (x, *args))
    program(x, *args).block_until_ready()
    _PROGRAMS[name] = (program, args)


def _time(name: str, thetas: np.ndarray) -> list[tuple[float, float]]:
    import jax.numpy as jnp

    program, args = _PROGRAMS[name]
    calls = []
    for theta in thetas:
        x = jnp.asarray(theta)
        start = time.perf_counter()
        value = float(program(x, *args))
        calls.append((time.perf_counter() - start, value))
    return calls


def _host(tree: Any) -> Any:
    import jax

    return jax.tree.map(lambda a: np.asarray(a) if isinstance(a, jax.Array) else a, tree)


class WalkerByWalker:
    """A worker process that compiles log-probabilities walker by walker and times their
    calls (see the module docstring).

    :meth:`prepare` sends one (by name) to be compiled, at once and without waiting;
    :meth:`calls` times it at each row of ``thetas`` and returns ``(seconds, value)`` per
    row, the same as :meth:`VectorizedLogProb.one` in the caller's process would, or raises
    :class:`RuntimeError` where the worker failed (the caller then times them itself).
    """

    def __init__(self) -> None:
        import jax

        from jaxins._xla import without_walker_axis

        x64 = bool(jax.config.jax_enable_x64)
        cache_dir = getattr(jax.config, "jax_compilation_cache_dir", None)
        saved = os.environ.get("XLA_FLAGS")
        # a spawned process starts with the environment of the moment: the worker's
        # options are the caller's less the walker-axis ones
        os.environ["XLA_FLAGS"] = without_walker_axis(saved or "")
        try:
            self._pool = ProcessPoolExecutor(
                1,
                mp_context=multiprocessing.get_context("spawn"),
                initializer=_start,
                initargs=(x64, cache_dir),
            )
            self._options = self._pool.submit(_options)  # starts the worker now
        finally:
            if saved is None:
                del os.environ["XLA_FLAGS"]
            else:
                os.environ["XLA_FLAGS"] = saved
        self._prepared: dict[str, tuple[Future, VectorizedLogProb]] = {}

    @property
    def options(self) -> str:
        """The worker's ``XLA_FLAGS``."""
        return self._options.result()

    def prepare(self, name: str, evaluate: VectorizedLogProb, theta: np.ndarray) -> None:
        """Compile ``evaluate``'s log-probability walker by walker in the worker, for
        parameter vectors like ``theta`` (``evaluate``'s coordinates)."""
        full = evaluate.full(np.atleast_2d(np.asarray(theta, dtype=float)))[0]
        try:
            job = self._pool.submit(_prepare, name, evaluate.log_prob, _host(evaluate.args), full)
        except RuntimeError as error:  # the worker is gone (BrokenProcessPool): see calls
            job = Future()
            job.set_exception(error)
        self._prepared[name] = (job, evaluate)

    def calls(self, name: str, thetas: np.ndarray) -> list[tuple[float, float]]:
        """``(seconds, value)`` of one call at each row of ``thetas`` (the coordinates of
        the evaluator given to :meth:`prepare`), one after the other."""
        job, evaluate = self._prepared[name]
        full = evaluate.full(np.atleast_2d(np.asarray(thetas, dtype=float)))
        try:
            job.result()
            return self._pool.submit(_time, name, full).result()
        except Exception as error:  # whatever stopped the worker, for the caller to handle
            raise RuntimeError(f"{type(error).__name__}: {error}") from error

    def close(self) -> None:
        """Stop the worker at once, whatever it is doing (importing, where the caller failed
        before any timing: the caller's exit then does not wait for it)."""
        # no public way to stop a pool's processes before Python 3.14 (terminate_workers)
        workers = list((getattr(self._pool, "_processes", None) or {}).values())
        self._pool.shutdown(wait=False, cancel_futures=True)
        for process in workers:
            if process.is_alive():
                process.terminate()
