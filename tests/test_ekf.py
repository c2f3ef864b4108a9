"""The generic EKF engine against an independent linear Kalman filter, finite differences,
and its numerical guarantees."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
import pytest
import scipy.linalg

import jaxins  # noqa: F401  (enables float64)
from jaxins import ekf


class LinearTheta(NamedTuple):
    A: jax.Array
    B: jax.Array


@dataclass(frozen=True)
class LinearDynamics:
    """ẋ = A x + B u, noise entering every state."""

    def f(self, x, u, s, theta):
        return theta.A @ x + theta.B @ u

    def noise_input(self, x, u, s, theta):
        return jnp.eye(x.shape[0], dtype=x.dtype)

    def null_space(self, x):
        return jnp.zeros((x.shape[0], 0), dtype=x.dtype)

    def constrain(self, x_prior, x_post):
        return x_post, jnp.eye(x_post.shape[0], dtype=x_post.dtype)


@dataclass(frozen=True)
class LinearMeasurement:
    def h(self, x, u, theta):
        return theta @ x

    def valid(self, z, u, theta):
        return jnp.asarray(True)


def reference_kalman(A, B, C, Q, R, x0, P0, t, u, z, *, smooth=False):
    """A plain discrete Kalman filter in NumPy: exact discretisation by Van Loan's method,
    explicit textbook formulas (independent of jaxins); with ``smooth=True`` the
    Rauch-Tung-Striebel smoothed means and covariances instead."""
    d = A.shape[0]
    x, P = x0.copy(), P0.copy()
    xs, Ps, lls = [], [], []
    priors, prior_covs, transitions = [], [], []
    for k in range(len(t)):
        dt = t[k] - t[k - 1] if k else 0.0
        if dt > 0:
            # Van Loan: expm([[-A, Q], [0, A^T]] dt) gives Phi and Qd
            M = np.block([[-A, Q], [np.zeros((d, d)), A.T]]) * dt
            E = scipy.linalg.expm(M)
            Phi = E[d:, d:].T
            Qd = Phi @ E[:d, d:]
            # input held constant over the interval
            Gam = np.linalg.solve(A, (Phi - np.eye(d))) @ B
            x = Phi @ x + Gam @ u[k]
            P = Phi @ P @ Phi.T + Qd
        else:
            Phi = np.eye(d)
        priors.append(x)
        prior_covs.append(P)
        transitions.append(Phi)
        ll = 0.0
        if np.all(np.isfinite(z[k])):
            S = C @ P @ C.T + R
            K = P @ C.T @ np.linalg.inv(S)
            nu = z[k] - C @ x
            x = x + K @ nu
            P = (np.eye(d) - K @ C) @ P
            ll = -0.5 * (
                nu @ np.linalg.solve(S, nu) + np.log(np.linalg.det(S)) + len(nu) * np.log(2 * np.pi)
            )
        xs.append(x)
        Ps.append(P)
        lls.append(ll)
    if smooth:
        xs_s, Ps_s = [xs[-1]], [Ps[-1]]
        for k in range(len(t) - 2, -1, -1):
            C = Ps[k] @ transitions[k + 1].T @ np.linalg.inv(prior_covs[k + 1])
            xs_s.insert(0, xs[k] + C @ (xs_s[0] - priors[k + 1]))
            Ps_s.insert(0, Ps[k] + C @ (Ps_s[0] - prior_covs[k + 1]) @ C.T)
        return np.array(xs_s), np.array(Ps_s)
    return np.array(xs), np.array(Ps), np.array(lls)


@pytest.fixture(scope="module")
def linear_problem():
    rng = np.random.default_rng(1)
    A = np.array([[0.0, 1.0, 0.0], [-2.0, -0.3, 0.5], [0.0, 0.0, -0.1]])
    B = np.array([[0.0], [1.0], [0.0]])
    C = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])
    Q = np.diag([1e-4, 4e-2, 1e-3])
    R = np.diag([0.05, 0.02]) ** 2
    x0 = np.array([0.5, 0.0, 0.2])
    P0 = np.diag([0.1, 0.2, 0.05])
    # irregular sampling with repeated stamps and missing measurements
    dt = rng.uniform(0.002, 0.005, 400)
    dt[::37] = 0.0
    t = np.concatenate([[0.0], np.cumsum(dt)])
    n = t.size
    u = np.sin(3 * t)[:, None]
    z = rng.normal(size=(n, 2)) * 0.1 + np.array([0.3, 0.1])
    z[5::7, 0] = np.nan  # a NaN anywhere in the row means no update at that step
    return dict(A=A, B=B, C=C, Q=Q, R=R, x0=x0, P0=P0, t=t, u=u, z=z)


def _run(prob, *, dtype=jnp.float64, store="full"):
    cast = lambda a: jnp.asarray(a, dtype=dtype)  # noqa: E731
    params = ekf.EKFParams(
        x0=cast(prob["x0"]),
        P0=cast(prob["P0"]),
        Q=cast(prob["Q"]),
        dynamics=LinearTheta(cast(prob["A"]), cast(prob["B"])),
        measurements=(ekf.MeasurementParams(R=cast(prob["R"]), theta=cast(prob["C"])),),
    )
    return ekf.filter(
        LinearDynamics(),
        (LinearMeasurement(),),
        params,
        cast(prob["t"]),
        cast(prob["u"]),
        (cast(prob["z"]),),
        store=store,
    )


def test_linear_gaussian_equals_plain_kalman_filter(linear_problem):
    p = linear_problem
    xs, Ps, lls = reference_kalman(
        p["A"], p["B"], p["C"], p["Q"], p["R"], p["x0"], p["P0"], p["t"], p["u"], p["z"]
    )
    result = _run(p)
    np.testing.assert_allclose(result.x_post, xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(result.P_post, Ps, rtol=0, atol=1e-10)
    np.testing.assert_allclose(result.measurements[0].loglik, lls, rtol=0, atol=1e-8)
    assert float(result.loglik) == pytest.approx(lls.sum(), abs=1e-7)
    # rows with a NaN are skipped, not zeroed
    missing = ~np.all(np.isfinite(p["z"]), axis=1)
    info = result.measurements[0]
    assert not np.any(np.asarray(info.accepted)[missing])
    assert np.all(np.asarray(info.accepted)[~missing])
    np.testing.assert_array_equal(result.x_post[missing], result.x_prior[missing])


def test_rts_smoother_equals_plain_rts(linear_problem):
    p = linear_problem
    xs, Ps = reference_kalman(
        p["A"],
        p["B"],
        p["C"],
        p["Q"],
        p["R"],
        p["x0"],
        p["P0"],
        p["t"],
        p["u"],
        p["z"],
        smooth=True,
    )
    smoothed = ekf.smooth(LinearDynamics(), _run(p))
    np.testing.assert_allclose(smoothed.x, xs, rtol=0, atol=1e-9)
    np.testing.assert_allclose(smoothed.P, Ps, rtol=0, atol=1e-10)
    # smoothing uses the future: it must tighten every marginal variance
    filtered = _run(p)
    assert np.all(
        np.diagonal(Ps, axis1=1, axis2=2) <= np.diagonal(filtered.P_post, axis1=1, axis2=2) + 1e-15
    )


def test_store_modes_agree(linear_problem):
    full = _run(linear_problem)
    marginal = _run(linear_problem, store="marginal")
    final = _run(linear_problem, store="final")
    np.testing.assert_allclose(marginal.P_post, jnp.diagonal(full.P_post, axis1=1, axis2=2))
    np.testing.assert_allclose(final.x_final, full.x_post[-1])
    np.testing.assert_allclose(final.loglik, full.loglik)


def test_loglik_gradient_matches_finite_differences(linear_problem):
    p = linear_problem

    def loglik(log_q, log_r, x0):
        params = ekf.EKFParams(
            x0=x0,
            P0=jnp.asarray(p["P0"]),
            Q=jnp.diag(jnp.exp(log_q)),
            dynamics=LinearTheta(jnp.asarray(p["A"]), jnp.asarray(p["B"])),
            measurements=(
                ekf.MeasurementParams(R=jnp.diag(jnp.exp(log_r)), theta=jnp.asarray(p["C"])),
            ),
        )
        return ekf.filter(
            LinearDynamics(),
            (LinearMeasurement(),),
            params,
            p["t"],
            p["u"],
            (p["z"],),
            store="final",
        ).loglik

    args = (jnp.log(jnp.diag(p["Q"])), jnp.log(jnp.diag(p["R"])), jnp.asarray(p["x0"]))
    grads = jax.jit(jax.grad(loglik, argnums=(0, 1, 2)))(*args)
    loglik = jax.jit(loglik)
    h = 1e-6
    for i, (arg, grad) in enumerate(zip(args, grads, strict=True)):
        for j in range(arg.shape[0]):
            step = jnp.zeros_like(arg).at[j].set(h)
            plus = list(args)
            minus = list(args)
            plus[i] = arg + step
            minus[i] = arg - step
            fd = (loglik(*plus) - loglik(*minus)) / (2 * h)
            assert float(grad[j]) == pytest.approx(float(fd), rel=1e-5, abs=1e-6)


def test_float32_runs_and_stays_close_to_float64(linear_problem):
    r64 = _run(linear_problem)
    r32 = _run(linear_problem, dtype=jnp.float32)
    assert r32.x_post.dtype == jnp.float32
    assert np.all(np.isfinite(r32.x_post))
    # measured: about 1e-6 absolute on states of order 0.5
    assert float(jnp.max(jnp.abs(r32.x_post - r64.x_post))) < 1e-4
    assert float(jnp.abs(r32.loglik - r64.loglik)) < 1e-3 * abs(float(r64.loglik))


def test_covariances_stay_symmetric_positive_definite():
    """A nearly perfect measurement of one state (R tiny against P) is where the simple
    update ``P - K H P`` loses positive definiteness; the Joseph form must not."""
    params = ekf.EKFParams(
        x0=jnp.zeros(2),
        P0=jnp.diag(jnp.array([1e6, 1e6])),
        Q=jnp.diag(jnp.array([1e-12, 1e-12])),
        dynamics=LinearTheta(jnp.array([[0.0, 1.0], [0.0, 0.0]]), jnp.zeros((2, 1))),
        measurements=(
            ekf.MeasurementParams(R=jnp.array([[1e-12]]), theta=jnp.array([[1.0, 1e-4]])),
        ),
    )
    t = jnp.arange(500) * 0.01
    z = jnp.sin(t)[:, None]
    result = ekf.filter(
        LinearDynamics(), (LinearMeasurement(),), params, t, jnp.zeros((500, 1)), (z,)
    )
    P = np.asarray(result.P_post)
    np.testing.assert_array_equal(P, np.swapaxes(P, 1, 2))
    assert np.all(np.linalg.eigvalsh(P) > 0)


def test_innovation_gate_rejects_outliers(linear_problem):
    p = dict(linear_problem)
    z = p["z"].copy()
    z[100] = [50.0, 50.0]
    p["z"] = z
    prob = _run(p)
    gated_params = ekf.EKFParams(
        x0=jnp.asarray(p["x0"]),
        P0=jnp.asarray(p["P0"]),
        Q=jnp.asarray(p["Q"]),
        dynamics=LinearTheta(jnp.asarray(p["A"]), jnp.asarray(p["B"])),
        measurements=(
            ekf.MeasurementParams(
                R=jnp.asarray(p["R"]), nis_gate=chi2_quantile(0.999, 2), theta=jnp.asarray(p["C"])
            ),
        ),
    )
    gated = ekf.filter(LinearDynamics(), (LinearMeasurement(),), gated_params, p["t"], p["u"], (z,))
    assert bool(prob.measurements[0].accepted[100])
    assert not bool(gated.measurements[0].accepted[100])
    assert float(gated.measurements[0].nis[100]) > 1000


def chi2_quantile(prob: float, dof: int) -> float:
    import scipy.stats

    return float(scipy.stats.chi2.ppf(prob, dof))


def test_vmap_over_parameters(linear_problem):
    p = linear_problem
    scales = jnp.array([0.5, 1.0, 2.0])

    def loglik(scale):
        params = ekf.EKFParams(
            x0=jnp.asarray(p["x0"]),
            P0=jnp.asarray(p["P0"]),
            Q=jnp.asarray(p["Q"]) * scale,
            dynamics=LinearTheta(jnp.asarray(p["A"]), jnp.asarray(p["B"])),
            measurements=(ekf.MeasurementParams(R=jnp.asarray(p["R"]), theta=jnp.asarray(p["C"])),),
        )
        return ekf.filter(
            LinearDynamics(),
            (LinearMeasurement(),),
            params,
            p["t"],
            p["u"],
            (p["z"],),
            store="final",
        ).loglik

    loglik = jax.jit(loglik)
    batched = jax.vmap(loglik)(scales)
    looped = jnp.array([loglik(s) for s in scales])
    np.testing.assert_allclose(batched, looped, rtol=1e-12)
    assert math.isfinite(float(batched[0]))


def test_a_state_dependent_noise_is_added_to_r_at_the_prior():
    """``noise(x, u, theta)`` of a measurement model adds to ``R`` at the prior state: the
    update equals a plain one with ``R + noise(x⁻)``, and the translation block's depth
    reads ``(σ_t v_z)²`` with the navigation frame's vertical velocity."""
    from jaxins import quaternion as quat
    from jaxins import translation as tr

    @dataclass(frozen=True)
    class Plain:
        def h(self, x, u, theta):
            return x[:1]

        def valid(self, z, u, theta):
            return jnp.asarray(True)

    @dataclass(frozen=True)
    class Growing(Plain):
        def noise(self, x, u, theta):
            return (theta * x[1]) ** 2 * jnp.eye(1)

    x = jnp.array([1.0, 3.0])
    P = jnp.array([[0.5, 0.1], [0.1, 0.4]])
    z = jnp.array([1.7])
    grown = ekf.update(Growing(), x, P, z, None, ekf.MeasurementParams(R=jnp.eye(1), theta=0.2))
    plain = ekf.update(Plain(), x, P, z, None, ekf.MeasurementParams(R=jnp.eye(1) * 1.36))
    for a, b in zip(grown[:2], plain[:2], strict=True):
        np.testing.assert_allclose(a, b, rtol=1e-14)
    np.testing.assert_allclose(grown[2].S, [[0.5 + 1.36]], rtol=1e-14)

    q = jnp.asarray(quat.from_rotation_vector(jnp.array([0.3, -0.2, 0.1])))
    v_b = jnp.array([0.5, -1.0, 20.0])
    x9 = jnp.concatenate([jnp.zeros(3), v_b, jnp.zeros(3)])
    u = tr.TranslationInput(accel=jnp.zeros(3), omega=jnp.zeros(3), q_start=q, q_end=q)
    v_z = float(quat.rotate(q, v_b)[2])
    noise = tr.DepthMeasurement().noise(x9, u, jnp.asarray(0.25))
    np.testing.assert_allclose(noise, [[(0.25 * v_z) ** 2]], rtol=1e-14)
    assert float(tr.DepthMeasurement().noise(x9, u, jnp.asarray(0.0))[0, 0]) == 0.0
