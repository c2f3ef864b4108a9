"""Benchmark of the two filters: run time, compile time, gradient cost and a filterpy peer.

:func:`benchmark` times, after compilation and in float64 on the CPU, the attitude filter
and the translation filter over ``samples`` samples, ``jax.grad`` of the attitude
log-likelihood against one forward pass, and, in the same run, the same attitude model run
by filterpy's ``ExtendedKalmanFilter`` on the first ``peer_samples`` of the same inputs
(filterpy is a bench-only dependency: ``pip install jaxins[bench]``).

Inputs: a simulated launch (:func:`jaxins.simulate.simulate_launch`, 60 s at 100 Hz, with
its rest, fall, impact and rest after penetration) repeated end to end up to ``samples``
samples on a uniform time grid.  The filters do the same arithmetic on any input (missing
and gated measurements are masked, not branched on), so the repetition only sets the length.

What the filterpy peer computes (:class:`FilterpyAttitude`): the model of
:class:`jaxins.attitude.AttitudeDynamics` and :class:`jaxins.attitude.GravityMeasurement`
with hand-written NumPy Jacobians (eq. 15 corrected and the negative of eq. 20 corrected,
see ``tests/test_paper_equations.py``).  Its predict is the same discretisation as
:func:`jaxins.ekf.predict`: one RK4 step of ``ẋ = f`` and ``Ṗ = F P + P Fᵀ + G Q Gᵀ``
jointly, the noise term at the midpoint state, in NumPy, assigned to ``ekf.x`` and
``ekf.P``; filterpy's own ``ExtendedKalmanFilter.update(z, HJacobian, Hx, R)`` does the
update (gain through ``inv(S)``, Joseph form), applied where the accelerometer row is finite
and its norm within the gravity gate of ``g``; after it, the same constraint as
:meth:`jaxins.attitude.AttitudeDynamics.constrain` (quaternion renormalised, covariance
carried by ``T P Tᵀ``).  The two agree to rounding; ``max_abs_diff_vs_filterpy`` is the
largest absolute difference of the posterior states over every sample and component.
"""

from __future__ import annotations

import math
import os
import platform
import time
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Float

from jaxins import cascade, ekf
from jaxins import simulate as sim
from jaxins.attitude import attitude_params, level_quaternion
from jaxins.translation import translation_params

__all__ = [
    "TARGETS",
    "BenchInputs",
    "FilterpyAttitude",
    "bench_inputs",
    "benchmark",
    "filterpy_attitude",
]

#: the issue's targets on one CPU core
TARGETS = {
    "attitude_samples_per_s": 300_000.0,  # at least
    "grad_over_forward": 4.0,  # at most
    "speedup_vs_filterpy": 30.0,  # at least
    "max_abs_diff_vs_filterpy": 1e-8,  # below
}


@dataclass(frozen=True)
class BenchInputs:
    """The benchmark's record (NumPy, SI units, body axes)."""

    t: Float[np.ndarray, " n"]  # s, uniform
    gyro: Float[np.ndarray, "n 3"]  # rad/s
    accel: Float[np.ndarray, "n 3"]  # m/s^2
    depth: Float[np.ndarray, " n"]  # m, NaN between gauge samples
    q_true: Float[np.ndarray, "n 4"]  # the simulator's attitude, body to navigation
    rate_hz: float

    @property
    def n(self) -> int:
        return int(self.t.shape[0])

    def head(self, n: int) -> BenchInputs:
        """The first ``n`` samples."""
        return BenchInputs(
            self.t[:n], self.gyro[:n], self.accel[:n], self.depth[:n], self.q_true[:n], self.rate_hz
        )


def bench_inputs(samples: int, *, seed: int = 0) -> BenchInputs:
    """A simulated launch repeated end to end to ``samples`` samples (see the module doc)."""
    if samples < 2:
        raise ValueError("the benchmark needs at least 2 samples")
    record, truth = sim.simulate_launch(seed)
    rate = record.sample_rate
    reps = -(-samples // record.n)

    def tile(a: np.ndarray) -> np.ndarray:
        return np.concatenate([a] * reps, axis=0)[:samples]

    return BenchInputs(
        t=np.arange(samples) / rate,
        gyro=tile(record.gyro),
        accel=tile(record.accel),
        depth=tile(record.depth),
        q_true=tile(truth.q),
        rate_hz=rate,
    )


def _attitude_params(inputs: BenchInputs) -> ekf.EKFParams:
    rest = max(1, min(inputs.n, int(10 * inputs.rate_hz)))  # hanging still for 20 s
    return attitude_params(q0=level_quaternion(np.mean(inputs.accel[:rest], axis=0)))


# --------------------------------------------------------------------------------------------
# filterpy peer


def _xi(q: np.ndarray) -> np.ndarray:
    a, b, c, d = q
    return np.array([[-b, -c, -d], [a, -d, c], [d, a, -b], [-c, b, a]])


def _right_multiplication(p: np.ndarray) -> np.ndarray:
    a, b, c, d = p
    return np.array([[a, -b, -c, -d], [b, a, d, -c], [c, -d, a, b], [d, c, -b, a]])


def _quat_multiply(p: np.ndarray, q: np.ndarray) -> np.ndarray:
    return _right_multiplication(q) @ p


class FilterpyAttitude:
    """The attitude block (gravity aid only) on filterpy's ``ExtendedKalmanFilter``.

    See the module docstring for exactly what it computes.  ``params`` is an
    :class:`jaxins.ekf.EKFParams` from :func:`jaxins.attitude.attitude_params` with a single
    gravity measurement model and no innovation gate.
    """

    def __init__(self, params: ekf.EKFParams):
        from filterpy.kalman import ExtendedKalmanFilter

        if len(params.measurements) != 1 or math.isfinite(float(params.measurements[0].nis_gate)):
            raise ValueError("the filterpy peer runs the gravity update only, without a gate")
        mp = params.measurements[0]
        self.g = float(mp.theta.g)
        self.max_deviation = float(mp.theta.max_deviation)
        self.R = np.array(mp.R, dtype=float)
        self.Q = np.array(params.Q, dtype=float)
        self.kf = ExtendedKalmanFilter(dim_x=7, dim_z=3)
        self.kf.x = np.array(params.x0, dtype=float)
        self.kf.P = np.array(params.P0, dtype=float)
        self.kf.R = self.R

    # the model, by hand (eqs. 12, 15, 19, 20 corrected)
    @staticmethod
    def f(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        return np.concatenate([0.5 * _xi(x[:4]) @ (w - x[4:]), np.zeros(3)])

    @staticmethod
    def F(x: np.ndarray, w: np.ndarray) -> np.ndarray:
        F = np.zeros((7, 7))
        F[:4, :4] = 0.5 * _right_multiplication(np.concatenate([[0.0], w - x[4:]]))
        F[:4, 4:] = -0.5 * _xi(x[:4])
        return F

    @staticmethod
    def G(x: np.ndarray) -> np.ndarray:
        G = np.zeros((7, 6))
        G[:4, :3] = -0.5 * _xi(x[:4])
        G[4:, 3:] = np.eye(3)
        return G

    def h(self, x: np.ndarray) -> np.ndarray:
        a, b, c, d = x[:4]
        return self.g * np.array(
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d]
        )

    def H(self, x: np.ndarray) -> np.ndarray:
        a, b, c, d = x[:4]
        H = np.zeros((3, 7))
        H[:, :4] = (
            2 * self.g * np.array([[-c, d, -a, b], [b, a, d, c], [a, -b, -c, d]])
        )  # -1 x eq. 20
        return H

    def predict(self, w: np.ndarray, dt: float) -> None:
        """RK4 of ``x`` and ``P`` jointly over ``dt``, the noise ``G Q Gᵀ`` at the midpoint
        state (as :func:`jaxins.ekf.predict`)."""
        x, P = self.kf.x, self.kf.P
        half = 0.5 * dt
        G = self.G(x + half * self.f(x, w))  # the noise at the midpoint state, once
        noise = G @ self.Q @ G.T

        def derivative(x, P):
            F = self.F(x, w)
            return self.f(x, w), F @ P + P @ F.T + noise

        k1x, k1P = derivative(x, P)
        k2x, k2P = derivative(x + half * k1x, P + half * k1P)
        k3x, k3P = derivative(x + half * k2x, P + half * k2P)
        k4x, k4P = derivative(x + dt * k3x, P + dt * k3P)
        P = P + dt / 6.0 * (k1P + 2.0 * (k2P + k3P) + k4P)
        self.kf.x = x + dt / 6.0 * (k1x + 2.0 * (k2x + k3x) + k4x)
        self.kf.P = 0.5 * (P + P.T)

    def step(self, w: np.ndarray, dt: float, z: np.ndarray) -> None:
        """Predict over ``dt`` with gyro ``w``, update with accelerometer ``z``, constrain."""
        self.predict(w, dt)
        x_prior = self.kf.x.copy()
        if np.all(np.isfinite(z)) and abs(np.linalg.norm(z) - self.g) <= self.max_deviation:
            self.kf.update(z, self.H, self.h, R=self.R)
        q_prior = x_prior[:4] / np.linalg.norm(x_prior[:4])
        q_post = self.kf.x[:4] / np.linalg.norm(self.kf.x[:4])
        delta = _quat_multiply(q_prior * np.array([1.0, -1.0, -1.0, -1.0]), q_post)
        T = np.eye(7)
        T[:4, :4] = _right_multiplication(delta)
        P = T @ self.kf.P @ T.T
        self.kf.x = np.concatenate([q_post, self.kf.x[4:]])
        self.kf.P = 0.5 * (P + P.T)


def filterpy_attitude(
    params: ekf.EKFParams,
    t: Float[np.ndarray, " n"],
    gyro: Float[np.ndarray, "n 3"],
    accel: Float[np.ndarray, "n 3"],
) -> tuple[Float[np.ndarray, "n 7"], Float[np.ndarray, "n 7"]]:
    """Posterior states and covariance diagonals of :class:`FilterpyAttitude` over a record.

    A Python loop over the samples: this is the slow reference the benchmark compares with.
    """
    peer = FilterpyAttitude(params)
    dt = np.diff(t, prepend=t[:1])
    xs = np.empty((t.shape[0], 7))
    ps = np.empty((t.shape[0], 7))
    for k in range(t.shape[0]):
        peer.step(gyro[k], float(dt[k]), accel[k])
        xs[k] = peer.kf.x
        ps[k] = np.diagonal(peer.kf.P)
    return xs, ps


# --------------------------------------------------------------------------------------------
# timing


class _CacheEvents:
    """Counts JAX persistent-cache hits and misses while active (jax.monitoring events)."""

    def __init__(self):
        self.hits = 0
        self.misses = 0
        self.active = False
        jax.monitoring.register_event_listener(self._event)

    def _event(self, name: str, **kwargs: Any) -> None:
        if self.active and name == "/jax/compilation_cache/cache_hits":
            self.hits += 1
        elif self.active and name == "/jax/compilation_cache/cache_misses":
            self.misses += 1


_CACHE_EVENTS: _CacheEvents | None = None


def _timed(
    fn: Callable, args: tuple, repeat: int, advance: Callable[[float, str], None]
) -> dict[str, float]:
    """Trace, compile (each timed apart), run once, then the best of ``repeat`` runs;
    ``advance`` gets the fraction of those steps done."""
    global _CACHE_EVENTS
    if _CACHE_EVENTS is None:
        _CACHE_EVENTS = _CacheEvents()
    events = _CACHE_EVENTS
    hits, misses = events.hits, events.misses
    events.active = True
    start = time.perf_counter()
    lowered = jax.jit(fn).lower(*args)
    traced = time.perf_counter()
    compiled = lowered.compile()
    done = time.perf_counter()
    events.active = False
    runs = max(1, repeat)
    advance(1 / (runs + 2), "compiled")
    jax.block_until_ready(compiled(*args))
    best = best_cpu = math.inf
    for i in range(runs):
        advance((i + 2) / (runs + 2), f"run {i + 1} of {runs}")
        start_run, start_cpu = time.perf_counter(), time.process_time()
        jax.block_until_ready(compiled(*args))
        best = min(best, time.perf_counter() - start_run)
        best_cpu = min(best_cpu, time.process_time() - start_cpu)
    advance(1.0, f"best of {runs} runs {best:.3g} s")
    return {
        "trace_s": traced - start,
        "compile_s": done - traced,
        "run_s": best,
        "run_cpu_s": best_cpu,
        "cache_hits": events.hits - hits,
        "cache_misses": events.misses - misses,
    }


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo") as cpuinfo:
            for line in cpuinfo:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def benchmark(
    *,
    samples: int = 1_000_000,
    peer_samples: int = 20_000,
    grad_samples: int | None = None,
    repeat: int = 3,
    peer: bool = True,
    seed: int = 0,
    stage: Callable[[str, str], None] | None = None,
    advance: Callable[[float, str], None] | None = None,
) -> dict[str, Any]:
    """Run the benchmark and return its results (a JSON-ready dict).

    Args:
        samples: record length for the attitude and translation timings.
        peer_samples: samples run through the filterpy peer (its speed is per sample, and the
            estimates are compared over these samples); at most ``samples``.
        grad_samples: record length of the gradient timing (default ``samples``).
        repeat: timed runs after the first, the best counts.
        peer: run the filterpy peer (needs filterpy); when False its keys are None.
        seed: sensor-noise seed of the simulated launch.
        stage: called before each stage with its name and one sentence.
        advance: called as a stage advances with the fraction done and a detail.

    Returns:
        ``attitude_samples_per_s``, ``translation_samples_per_s`` (after compilation),
        ``grad_over_forward`` (``jax.grad`` of the attitude log-likelihood with respect to
        ``Q``, ``R``, ``x0`` and ``P0`` over one forward pass of the same length),
        ``filterpy_samples_per_s``, ``speedup_vs_filterpy``, ``max_abs_diff_vs_filterpy``
        (posterior states) and ``max_abs_diff_variance_vs_filterpy``, the same rates and ratio from
        the process's CPU time (``*_per_cpu_s``, ``grad_over_forward_cpu``: what a loaded
        machine leaves of the wall-clock figures), the compile and trace times of each
        program apart (``*_compile_s``, ``*_trace_s``; with a warm persistent
        cache the compile time is the retrieval), run times, the machine and the targets.
    """
    if samples < 2 or peer_samples < 2 or repeat < 1:
        raise ValueError("samples and peer_samples must be at least 2, repeat at least 1")
    peer_samples = min(peer_samples, samples)
    grad_samples = samples if grad_samples is None else grad_samples
    stage = stage or (lambda _name, _what: None)
    advance = advance or (lambda _fraction, _detail: None)
    stage("simulating", f"simulating a launch of {max(samples, grad_samples)} samples")
    build = time.perf_counter()
    inputs = bench_inputs(max(samples, grad_samples), seed=seed)
    build_s = time.perf_counter() - build
    p_att = _attitude_params(inputs)
    dyn_a, meas_a = cascade.attitude_models()
    p_tra = translation_params(position0=(0.0, 0.0, -float(np.nanmin(inputs.depth[:1000]))))
    dyn_t, meas_t = cascade.translation_models(depth=True)

    def attitude(params, t, gyro, accel):
        r = ekf.filter(dyn_a, meas_a, params, t, gyro, (accel,), store="final")
        return r.loglik, r.x_final, r.P_final

    def translation(params, t, u, depth):
        r = ekf.filter(dyn_t, meas_t, params, t, u, (depth[:, None],), store="final")
        return r.loglik, r.x_final, r.P_final

    def loglik(diff, t, gyro, accel):
        Q, R, x0, P0 = diff
        mp = p_att.measurements[0]._replace(R=R)
        params = p_att._replace(Q=Q, x0=x0, P0=P0, measurements=(mp,))
        return ekf.filter(dyn_a, meas_a, params, t, gyro, (accel,), store="final").loglik

    def arrays(n):
        return tuple(jnp.asarray(a[:n]) for a in (inputs.t, inputs.gyro, inputs.accel))

    stage("attitude", f"timing the attitude filter over {samples} samples")
    att = _timed(attitude, (p_att, *arrays(samples)), repeat, advance)
    states = np.concatenate([inputs.q_true, np.zeros((inputs.n, 3))], axis=1)[:samples]
    u = cascade.translation_input(inputs.gyro[:samples], inputs.accel[:samples], states)
    stage("translation", f"timing the translation filter over {samples} samples")
    tra = _timed(translation, (p_tra, arrays(samples)[0], u, jnp.asarray(inputs.depth[:samples])),
                 repeat, advance)  # fmt: skip
    diff = (p_att.Q, p_att.measurements[0].R, p_att.x0, p_att.P0)
    stage("likelihood", f"timing the log-likelihood over {grad_samples} samples")
    fwd = _timed(loglik, (diff, *arrays(grad_samples)), repeat, advance)
    stage("gradient", f"timing its gradient (jax.grad) over {grad_samples} samples")
    grad = _timed(jax.grad(loglik), (diff, *arrays(grad_samples)), repeat, advance)

    result: dict[str, Any] = {
        "samples": samples,
        "attitude_samples_per_s": samples / att["run_s"],
        "translation_samples_per_s": samples / tra["run_s"],
        "grad_over_forward": grad["run_s"] / fwd["run_s"],
        "grad_samples": grad_samples,
        "filterpy_samples_per_s": None,
        "speedup_vs_filterpy": None,
        "max_abs_diff_vs_filterpy": None,
        "max_abs_diff_variance_vs_filterpy": None,
        "filterpy_samples": peer_samples if peer else 0,
        "attitude_samples_per_cpu_s": samples / att["run_cpu_s"],
        "translation_samples_per_cpu_s": samples / tra["run_cpu_s"],
        "grad_over_forward_cpu": grad["run_cpu_s"] / fwd["run_cpu_s"],
        "attitude_run_s": att["run_s"],
        "translation_run_s": tra["run_s"],
        "loglik_run_s": fwd["run_s"],
        "grad_run_s": grad["run_s"],
        "attitude_compile_s": att["compile_s"],
        "translation_compile_s": tra["compile_s"],
        "loglik_compile_s": fwd["compile_s"],
        "grad_compile_s": grad["compile_s"],
        "attitude_trace_s": att["trace_s"],
        "translation_trace_s": tra["trace_s"],
        "grad_trace_s": grad["trace_s"],
        "compilation_cache_hits": sum(r["cache_hits"] for r in (att, tra, fwd, grad)),
        "compilation_cache_misses": sum(r["cache_misses"] for r in (att, tra, fwd, grad)),
        "inputs_build_s": build_s,
        "repeat": repeat,
    }
    if peer:
        stage("filterpy", f"running the filterpy peer over {peer_samples} samples")
        head = inputs.head(peer_samples)
        start = time.perf_counter()
        xs_peer, ps_peer = filterpy_attitude(p_att, head.t, head.gyro, head.accel)
        peer_s = time.perf_counter() - start
        ours = ekf.filter(dyn_a, meas_a, p_att, head.t, head.gyro, (head.accel,), store="marginal")
        result["filterpy_samples_per_s"] = peer_samples / peer_s
        result["speedup_vs_filterpy"] = result["attitude_samples_per_s"] / (peer_samples / peer_s)
        result["max_abs_diff_vs_filterpy"] = float(
            np.max(np.abs(np.asarray(ours.x_post) - xs_peer))
        )
        result["max_abs_diff_variance_vs_filterpy"] = float(
            np.max(np.abs(np.asarray(ours.P_post) - ps_peer))
        )
    result["machine"] = {
        "cpu": _cpu_model(),
        "cores_available": len(os.sched_getaffinity(0))
        if hasattr(os, "sched_getaffinity")
        else None,
        "os_cpu_count": os.cpu_count(),
        "jax": jax.__version__,
        "backend": jax.default_backend(),
        "float64": bool(jax.config.jax_enable_x64),
        "xla_flags": os.environ.get("XLA_FLAGS", ""),
        "compilation_cache_dir": jax.config.jax_compilation_cache_dir,
    }
    result["targets"] = {
        key: {
            "target": value,
            "met": None
            if result[key] is None
            else (result[key] <= value if key == "grad_over_forward" else
                  result[key] < value if key.startswith("max_abs") else result[key] >= value),
        }
        for key, value in TARGETS.items()
    }  # fmt: skip
    return result
