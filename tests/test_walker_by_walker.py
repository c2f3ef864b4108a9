"""The walker-axis compile options and the speed-up's walker-by-walker calls timed in a
process of their own (:mod:`jaxins._xla`, :mod:`tuning.walker_by_walker`)."""

from __future__ import annotations

import os

import jax.numpy as jnp
import numpy as np
import pytest

from jaxins import _xla
from tuning import posterior
from tuning.walker_by_walker import WalkerByWalker

OPTION = "xla_cpu_disable_loop_unrolling=true"


def test_without_walker_axis_removes_only_that_option():
    flags = (
        "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=9,"
        f"{OPTION} --xla_cpu_prefer_vector_width=512"
    )
    assert _xla.without_walker_axis(flags) == (
        "--xla_backend_extra_options=xla_cpu_small_while_loop_byte_threshold=9 "
        "--xla_cpu_prefer_vector_width=512"
    )
    assert _xla.without_walker_axis(f"--xla_backend_extra_options={OPTION}") == ""
    assert _xla.without_walker_axis("--xla_cpu_prefer_vector_width=256") == (
        "--xla_cpu_prefer_vector_width=256"
    )


def test_walker_axis_is_not_set_once_the_backend_runs(monkeypatch):
    jnp.zeros(1).block_until_ready()  # the backend is running in this process
    monkeypatch.setenv("XLA_FLAGS", "--xla_cpu_prefer_vector_width=512")
    assert _xla.compile_for_walker_axis() is False
    assert os.environ["XLA_FLAGS"] == "--xla_cpu_prefer_vector_width=512"


def test_walker_axis_option_joins_the_map_option(monkeypatch):
    monkeypatch.setattr(_xla, "_backend_started", lambda: False)
    monkeypatch.setenv("XLA_FLAGS", "--xla_backend_extra_options=a=1 --xla_cpu_x=2")
    assert _xla.compile_for_walker_axis() is True
    assert os.environ["XLA_FLAGS"] == f"--xla_backend_extra_options=a=1,{OPTION} --xla_cpu_x=2"
    assert _xla.walker_axis_compiled()
    _xla.compile_for_walker_axis()  # a second call adds nothing
    assert os.environ["XLA_FLAGS"].count(OPTION) == 1


def test_worker_runs_without_the_walker_axis_and_gives_the_same_values(monkeypatch):
    # the caller's options name the walker axis; the worker's must not
    monkeypatch.setenv("XLA_FLAGS", f"--xla_backend_extra_options={OPTION}")
    worker = WalkerByWalker()
    assert os.environ["XLA_FLAGS"] == f"--xla_backend_extra_options={OPTION}"
    try:
        assert OPTION not in worker.options
        base = np.array([0.5, -1.0, 2.0])
        evaluate = posterior.VectorizedLogProb(jnp.sum, workers=1, subspace=(base, [0, 2]))
        thetas = np.random.default_rng(3).normal(size=(5, 2))
        worker.prepare("sum", evaluate, thetas[0])
        calls = worker.calls("sum", thetas)
        expected = thetas.sum(axis=1) - 1.0  # the held coordinate stays at -1
        np.testing.assert_allclose([v for _, v in calls], expected, rtol=1e-13)
        assert all(seconds > 0 for seconds, _ in calls)

        timing = posterior.walker_speedup(
            evaluate, thetas, repeat=1, walker_by_walker=lambda th: worker.calls("sum", th)
        )
        assert timing["walker_by_walker_process"] == "own"
        assert timing["max_abs_difference"] < 1e-12
        evaluate.close()
    finally:
        worker.close()


def test_speedup_falls_back_to_this_process_when_the_worker_fails():
    evaluate = posterior.VectorizedLogProb(jnp.sum, workers=1)
    thetas = np.random.default_rng(4).normal(size=(4, 3))

    def broken(_thetas):
        raise RuntimeError("worker gone")

    timing = posterior.walker_speedup(evaluate, thetas, repeat=1, walker_by_walker=broken)
    evaluate.close()
    assert timing["walker_by_walker_process"] == "this (the worker process failed: worker gone)"
    assert timing["max_abs_difference"] < 1e-12 and timing["walker_by_walker_s"] > 0


def test_a_worker_that_died_before_prepare_is_timed_here():
    # a spawned worker can die at its start (its main module does not import); prepare must
    # not raise, and the timing falls back to this process with the reason
    worker = WalkerByWalker()
    evaluate = posterior.VectorizedLogProb(jnp.sum, workers=1)
    thetas = np.random.default_rng(6).normal(size=(4, 3))
    try:
        assert worker.options is not None  # the worker is up
        for process in worker._pool._processes.values():
            process.kill()
            process.join()
        worker.prepare("sum", evaluate, thetas[0])
        timing = posterior.walker_speedup(
            evaluate, thetas, repeat=1, walker_by_walker=lambda th: worker.calls("sum", th)
        )
    finally:
        worker.close()
        evaluate.close()
    assert timing["walker_by_walker_process"].startswith(
        "this (the worker process failed: BrokenProcessPool"
    )
    assert timing["max_abs_difference"] < 1e-12


def test_worker_refuses_a_name_it_was_not_given():
    worker = WalkerByWalker()
    try:
        with pytest.raises(KeyError):
            worker.calls("nothing", np.zeros((1, 2)))
    finally:
        worker.close()


def test_a_log_probability_the_worker_cannot_take_is_timed_here():
    worker = WalkerByWalker()
    evaluate = posterior.VectorizedLogProb(lambda th: jnp.sum(th * th), workers=1)
    thetas = np.random.default_rng(5).normal(size=(4, 2))
    try:
        worker.prepare("lambda", evaluate, thetas[0])  # a lambda does not pickle
        timing = posterior.walker_speedup(
            evaluate, thetas, repeat=1, walker_by_walker=lambda th: worker.calls("lambda", th)
        )
    finally:
        worker.close()
        evaluate.close()
    assert timing["walker_by_walker_process"].startswith("this (the worker process failed: ")
    assert timing["max_abs_difference"] < 1e-12
