"""Precision: importing jaxins changes no numerics, float64 is an explicit call, float32
either runs healthy or stops with one sentence, and the XLA loop options change no result."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from _scripts import run_cli

from jaxins import precision
from jaxins import reconstruct as rc

ROOT = Path(__file__).resolve().parents[1]


def _python(code: str, **env: str) -> str:
    done = subprocess.run(
        [sys.executable, "-c", code],
        env={**os.environ, **env},
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout.strip()


def test_importing_jaxins_leaves_float64_alone():
    """``import jaxins`` (and its modules, and tuning) neither imports JAX for itself nor
    turns float64 on; :func:`jaxins.enable_float64` does."""
    out = _python(
        "import sys, jaxins; a = 'jax' in sys.modules; import jax; "
        "import jaxins.reconstruct, jaxins.ekf, tuning; "
        "b = jax.config.read('jax_enable_x64'); jaxins.enable_float64(); "
        "import jax.numpy as jnp; print(a, b, jnp.zeros(1).dtype, jaxins.float64_enabled())"
    )
    assert out == "False False float64 True"


def test_the_command_line_runs_in_float64():
    out = _python(
        "import jaxins.cli.bench as b, jax, jaxins.cli as c; "
        "c.main(['summary', 'data/launch.csv', '--json']); "
        "print(jax.config.read('jax_enable_x64'))"
    )
    assert out.splitlines()[-1] == "True"


def test_tuning_refuses_float32(make_record):
    import jax

    from tuning.optimize import tune_setup

    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(ValueError, match=r"tuning needs float64.*enable_float64\(\)"):
            tune_setup(make_record())
    finally:
        jax.config.update("jax_enable_x64", True)


# ------------------------------------------------------------------------------------------
# the covariance health check


def _spd(d: int, seed: int) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(d, d))
    return a @ a.T + 1e-3 * np.eye(d)


def test_covariance_health_accepts_spd_and_names_each_fault():
    P = np.stack([_spd(9, k) for k in range(5)])
    assert precision.covariance_health(P) is None
    assert precision.covariance_health(P.astype(np.float32)) is None
    # a rank-deficient covariance (the quaternion's normal direction) is healthy
    v = np.ones(4) / 2.0
    singular = np.eye(4) - np.outer(v, v)
    assert precision.covariance_health(singular[None]) is None
    # ... also where round-off takes its zero eigenvalue a little below 0 (-3.1e-13 of the
    # largest variance: the smoothed heading at the first sample of a simulated launch)
    rounded = np.diag([2.2e-7, 2.2e-7, -3.1e-13 * 2.2e-7])
    assert precision.covariance_health(rounded[None]) is None

    bad = P.copy()
    bad[3, 0, 0] = np.nan
    assert precision.covariance_health(bad) == (3, "non-finite entries")
    bad = P.copy()
    bad[2, 0, 1] += 1e-3 * bad[2, 0, 0]
    k, why = precision.covariance_health(bad)
    assert k == 2 and why.startswith("asymmetric")
    bad = P.copy()
    w, V = np.linalg.eigh(bad[4])
    w[0] = -1e-6 * w[-1]  # float64 sees it; float32's tolerance (1.2e-4) does not
    bad[4] = (V * w) @ V.T
    k, why = precision.covariance_health(bad)
    assert k == 4 and "negative eigenvalue" in why
    assert precision.covariance_health(bad.astype(np.float32)) is None


def _core(n: int, dtype) -> SimpleNamespace:
    return SimpleNamespace(
        attitude_x=np.zeros((n, 10), dtype),
        attitude_bias_variance=np.ones((n, 6), dtype),
        attitude_rotation_P=np.broadcast_to(np.eye(3, dtype=dtype), (n, 3, 3)).copy(),
        attitude_P_final=np.eye(10, dtype=dtype),
        translation_x=np.zeros((n, 9), dtype),
        translation_variance=np.ones((n, 9), dtype),
        translation_P_first=np.eye(9, dtype=dtype),
        translation_P_final=np.eye(9, dtype=dtype),
    )


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_reconstruct_refuses_a_broken_covariance_in_one_sentence(dtype):
    """The check :func:`jaxins.reconstruct.reconstruct` runs on the filters' output: a
    covariance with eigenvalue -1e28 (what a float32 smoother reached on a 54,000-sample
    motion record) ends in one sentence naming the sample, its time and the fix."""
    n = 1000
    t = np.arange(n) / 100.0
    rc.check_health(_core(n, dtype), t)  # healthy: no error
    core = _core(n, dtype)
    core.translation_variance[700, 0] = -1e28
    with pytest.raises(ValueError) as info:
        rc.check_health(core, t)
    message = str(info.value)
    assert "covariances broke down" in message and "sample 701 of 1000" in message
    assert "t = 7 s" in message
    assert ("run in float64" in message) == (dtype == np.float32)


def test_health_check_subsamples_long_records():
    """Beyond :data:`jaxins.reconstruct.HEALTH_SAMPLES` the check looks at a regular subset
    that always holds the last sample."""
    n = rc.HEALTH_SAMPLES * 3
    core = _core(n, np.float64)
    core.attitude_rotation_P[-1, 2, 2] = -1.0
    with pytest.raises(ValueError, match=f"sample {n} of {n}"):
        rc.check_health(core, np.arange(n) / 100.0)


# ------------------------------------------------------------------------------------------
# the XLA loop options


def test_xla_loop_options_change_no_result(tmp_path):
    """``jaxins reconstruct`` on the bundled launch with the loop options
    (:mod:`jaxins._xla`) and without them (``JAXINS_XLA_LOOPS=0``): every number agrees to
    1e-9 relative (they reorder no arithmetic that matters, only how the loop is run)."""
    results = []
    for loops in ("1", "0"):
        argv = ["reconstruct", "data/launch.csv", "--json", "--no-figures"]
        done = run_cli(*argv, "--out", str(tmp_path / loops), JAXINS_XLA_LOOPS=loops, XLA_FLAGS="")
        assert done.returncode == 0, done.stderr
        results.append(json.loads(done.stdout))
    with_loops, without = results

    def numbers(tree, prefix=""):
        if isinstance(tree, dict):
            for k, v in tree.items():
                yield from numbers(v, f"{prefix}.{k}")
        elif isinstance(tree, list):
            for i, v in enumerate(tree):
                yield from numbers(v, f"{prefix}[{i}]")
        elif isinstance(tree, float):
            yield prefix, tree

    a, b = dict(numbers(with_loops)), dict(numbers(without))
    assert a.keys() == b.keys() and len(a) > 10
    for key, value in a.items():
        assert b[key] == pytest.approx(value, rel=1e-9, abs=1e-12), key


def test_float32_smoother_on_a_long_record_is_healthy_or_refused(tmp_path):
    """``JAXINS_X64=0 jaxins reconstruct`` (float32 throughout) of a 2e5-sample static record
    (33 minutes at 100 Hz, the smoother over all of it): either every covariance is healthy
    and the tilt lies within 3σ of the truth, or the command stops with one sentence that
    says to run in float64; never exit 0 with a wrong answer."""
    from _scripts import load_experiment

    from jaxins.records import write_record

    record, truth_deg, visible_deg = load_experiment("long_records").static_record(200_000, 3)
    path = tmp_path / "long.npz"
    write_record(path, record)
    argv = ["reconstruct", str(path), "--json", "--no-figures", "--out", str(tmp_path / "out")]
    done = run_cli(*argv, JAXINS_X64="0")
    if done.returncode == 0:
        out = json.loads(done.stdout)
        tilt, sigma = out["final_inclination_deg"], out["sigma"]["final_inclination_deg"]
        # the accelerometer bias makes a tilt of visible_deg indistinguishable at rest: the
        # estimate lies between it and the truth, within 3σ of either
        assert min(abs(tilt - truth_deg), abs(tilt - visible_deg)) < 3 * sigma, (tilt, sigma)
    else:
        lines = done.stderr.strip().splitlines()
        assert done.returncode == 2 and "float64" in lines[-1], done.stderr
        assert "Traceback" not in done.stderr


def test_monte_carlo_refuses_float32():
    """The batched reconstruction keeps no covariances to check, so float32 is refused."""
    import jax

    from jaxins import montecarlo

    jax.config.update("jax_enable_x64", False)
    try:
        with pytest.raises(ValueError, match=r"float64 only.*enable_float64\(\)"):
            montecarlo.reconstruct_batch([None])
    finally:
        jax.config.update("jax_enable_x64", True)
