"""Property tests of jaxins.quaternion against independent formulas (PAPER-NOTES, SciPy)."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy.spatial.transform import Rotation

from jaxins import quaternion as Q

G = 9.80665
AXES = Q.LONG_AXES
SETTINGS = settings(max_examples=40, deadline=None)
TOL = 1e-12

finite = st.floats(-1.0, 1.0, allow_nan=False, allow_infinity=False)
angle = st.floats(-np.pi + 1e-6, np.pi - 1e-6, allow_nan=False)
#: inclinations away from gimbal lock (θ = 0 and θ = π)
theta_ok = st.floats(1e-3, np.pi - 1e-3, allow_nan=False)


@st.composite
def unit_quaternions(draw: st.DrawFn, batch: int = 8) -> np.ndarray:
    raw = draw(arrays(np.float64, (batch, 4), elements=finite))
    raw[np.linalg.norm(raw, axis=-1) < 0.1] = [0.5, -0.5, 0.5, 0.5]  # no near-zero rows
    return raw / np.linalg.norm(raw, axis=-1, keepdims=True)


vectors = arrays(np.float64, (8, 3), elements=st.floats(-10.0, 10.0, allow_nan=False))


def paper_notes_r(q: np.ndarray) -> np.ndarray:
    """R(q) exactly as written out in ../shared/PAPER-NOTES.md (NumPy, one quaternion)."""
    a, b, c, d = q
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c + a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
            [2 * (b * d - a * c), 2 * (c * d + a * b), a * a - b * b - c * c + d * d],
        ]
    )


def paper_eq16_matrix(q: np.ndarray) -> np.ndarray:
    """The rotation block as printed in the paper's eq. 16 (position rows)."""
    a, b, c, d = q
    return np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c - a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
            [2 * (b * d + a * c), 2 * (c * d - a * b), a * a - b * b - c * c + d * d],
        ]
    )


def scipy_r(q: np.ndarray) -> np.ndarray:
    """SciPy's rotation matrix (SciPy stores quaternions scalar last)."""
    return Rotation.from_quat(np.asarray(q)[..., [1, 2, 3, 0]]).as_matrix()


def signed_axis(long_axis: str) -> np.ndarray:
    e = np.eye(3)["xyz".index(long_axis[-1])]
    return -e if long_axis.startswith("-") else e


def wrap(x: np.ndarray) -> np.ndarray:
    """Angle difference wrapped into (-π, π]."""
    return np.angle(np.exp(1j * np.asarray(x)))


@SETTINGS
@given(unit_quaternions(), unit_quaternions())
def test_multiply_keeps_unit_norm_and_composes_rotations(q1, q2):
    prod = Q.multiply(q1, q2)
    np.testing.assert_allclose(np.linalg.norm(prod, axis=-1), 1.0, atol=TOL)
    # R(q1 ⊗ q2) = R(q1) R(q2)
    np.testing.assert_allclose(Q.to_dcm(prod), Q.to_dcm(q1) @ Q.to_dcm(q2), atol=TOL)


@SETTINGS
@given(unit_quaternions())
def test_dcm_is_orthonormal_with_det_plus_one(q):
    r = np.asarray(Q.to_dcm(q))
    np.testing.assert_allclose(
        r @ np.swapaxes(r, -1, -2), np.broadcast_to(np.eye(3), r.shape), atol=TOL
    )
    np.testing.assert_allclose(np.linalg.det(r), 1.0, atol=TOL)


@SETTINGS
@given(unit_quaternions())
def test_dcm_matches_paper_notes_and_scipy(q):
    r = np.asarray(Q.to_dcm(q))
    for k in range(q.shape[0]):
        np.testing.assert_allclose(r[k], paper_notes_r(q[k]), atol=TOL)
    np.testing.assert_allclose(r, scipy_r(q), atol=1e-12)


@SETTINGS
@given(unit_quaternions())
def test_dcm_round_trip_up_to_sign(q):
    back = np.asarray(Q.from_dcm(Q.to_dcm(q)))
    assert np.all(back[:, 0] >= 0)
    sign = np.sign(np.sum(back * q, axis=-1, keepdims=True))
    np.testing.assert_allclose(back, sign * q, atol=1e-12)


def test_from_dcm_near_half_turns_uses_a_good_pivot():
    # rotations by π (trace = -1) are where a trace-only formula fails
    for axis in np.eye(3):
        for eps in (0.0, 1e-9, 1e-6):
            q = np.concatenate([[np.sin(eps / 2)], np.cos(eps / 2) * axis])
            back = np.asarray(Q.from_dcm(paper_notes_r(q)))
            np.testing.assert_allclose(np.abs(back @ q), 1.0, atol=1e-12)


@SETTINGS
@given(arrays(np.float64, (8, 3), elements=st.floats(-1.8, 1.8, allow_nan=False)))
def test_rotation_vector_round_trip(phi):
    # |phi| <= 1.8 sqrt(3) < π, so the rotation vector is unique
    q = Q.from_rotation_vector(phi)
    np.testing.assert_allclose(np.linalg.norm(q, axis=-1), 1.0, atol=TOL)
    np.testing.assert_allclose(Q.to_rotation_vector(q), phi, atol=1e-10)
    np.testing.assert_allclose(Q.to_dcm(q), Rotation.from_rotvec(phi).as_matrix(), atol=1e-12)


def test_rotation_vector_tiny_angles_and_their_gradient():
    phi = np.array([[1e-20, -2e-20, 0.5e-20], [0.0, 0.0, 0.0], [1e-9, 0.0, 0.0]])
    q = np.asarray(Q.from_rotation_vector(phi))
    np.testing.assert_allclose(q[:, 0], 1.0, atol=1e-15)
    np.testing.assert_allclose(q[:, 1:], 0.5 * phi, rtol=1e-12, atol=1e-30)
    np.testing.assert_allclose(Q.to_rotation_vector(q), phi, rtol=1e-9, atol=1e-30)
    jac = jax.jacobian(Q.from_rotation_vector)(jnp.zeros(3))
    np.testing.assert_allclose(jac, np.vstack([np.zeros(3), 0.5 * np.eye(3)]), atol=1e-15)


@SETTINGS
@given(unit_quaternions(), vectors)
def test_rotate_and_rotate_inverse(q, v):
    w = Q.rotate(q, v)
    np.testing.assert_allclose(Q.rotate_inverse(q, w), v, atol=1e-10)
    np.testing.assert_allclose(w, np.einsum("kij,kj->ki", scipy_r(q), v), atol=1e-10)
    # rotation by the sandwich product q ⊗ [0, v] ⊗ q*
    pure = np.concatenate([np.zeros((8, 1)), v], axis=-1)
    sandwich = Q.multiply(Q.multiply(q, pure), Q.conjugate(q))
    np.testing.assert_allclose(sandwich[:, 1:], w, atol=1e-10)


@SETTINGS
@given(unit_quaternions(), arrays(np.float64, (8, 3), elements=st.floats(-5, 5)))
def test_omega_matrix_is_right_multiplication_by_body_rate(q, w):
    # q̇ = ½ Ω(ω) q must equal ½ q ⊗ [0, ω] for a body rate ω (eq. 13)
    lhs = 0.5 * np.einsum("kij,kj->ki", Q.omega_matrix(w), q)
    rhs = 0.5 * np.asarray(Q.multiply(q, np.concatenate([np.zeros((8, 1)), w], axis=-1)))
    np.testing.assert_allclose(lhs, rhs, atol=1e-12)


@pytest.mark.parametrize("long_axis", AXES)
def test_long_axis_matrix_is_a_rotation_onto_the_axis(long_axis):
    m = Q.long_axis_matrix(long_axis)
    np.testing.assert_allclose(m @ m.T, np.eye(3), atol=1e-15)
    assert np.linalg.det(m) == pytest.approx(1.0)
    np.testing.assert_array_equal(m[:, 2], signed_axis(long_axis))


@pytest.mark.parametrize("long_axis", AXES)
@settings(max_examples=30, deadline=None)
@given(phi=angle, theta=theta_ok, psi=angle)
def test_euler_round_trip_and_scipy_zxz(long_axis, phi, theta, psi):
    euler = np.array([phi, theta, psi])
    q = Q.quaternion_from_euler(euler, long_axis)
    back = np.asarray(Q.euler_from_quaternion(q, long_axis))
    np.testing.assert_allclose(wrap(back - euler), 0.0, atol=1e-9)
    # pile frame R(q) M equals the z-x-z composition Rz(φ) Rx(θ) Rz(ψ), computed by SciPy
    r_pile = np.asarray(Q.to_dcm(q)) @ Q.long_axis_matrix(long_axis)
    np.testing.assert_allclose(r_pile, Rotation.from_euler("ZXZ", euler).as_matrix(), atol=1e-12)


@pytest.mark.parametrize("long_axis", AXES)
@settings(max_examples=30, deadline=None)
@given(q=unit_quaternions())
def test_inclination_equals_euler_theta_and_axis_angle(long_axis, q):
    incl = np.asarray(Q.inclination(q, long_axis))
    np.testing.assert_allclose(incl, np.asarray(Q.euler_from_quaternion(q, long_axis))[:, 1])
    # independent: angle between the long axis in the navigation frame and +z
    up = np.einsum("kij,j->ki", scipy_r(q), signed_axis(long_axis))
    np.testing.assert_allclose(incl, np.arccos(np.clip(up[:, 2], -1, 1)), atol=1e-7)


@pytest.mark.parametrize("long_axis", AXES)
@settings(max_examples=30, deadline=None)
@given(phi=angle, theta=theta_ok, psi=angle)
def test_tilt_azimuth_is_precession_minus_quarter_turn(long_axis, phi, theta, psi):
    # the long axis R_pile e3 = [sin φ sin θ, -cos φ sin θ, cos θ] leans towards φ - π/2
    q = Q.quaternion_from_euler(jnp.array([phi, theta, psi]), long_axis)
    azimuth = float(Q.tilt_azimuth(q, long_axis))
    assert 0.0 <= azimuth < 2 * np.pi
    assert wrap(azimuth - (phi - np.pi / 2)) == pytest.approx(0.0, abs=1e-9)


@pytest.mark.parametrize("long_axis", AXES)
@settings(max_examples=20, deadline=None)
@given(phi=angle, theta=st.floats(0.0, np.pi / 2), psi=angle)
def test_rest_reading_is_plus_g_along_the_long_axis(long_axis, phi, theta, psi):
    # f_b = R^T (a_n - g_n) = R^T [0, 0, g] at rest: the long axis reads g cos θ, and +g
    # exactly when it points up
    q = Q.quaternion_from_euler(jnp.array([phi, theta, psi]), long_axis)
    f_b = np.asarray(Q.rotate_inverse(q, jnp.array([0.0, 0.0, G])))
    assert f_b @ signed_axis(long_axis) == pytest.approx(G * np.cos(theta), abs=1e-9)
    level = Q.quaternion_from_euler(jnp.array([phi, 0.0, psi]), long_axis)
    f_level = np.asarray(Q.rotate_inverse(level, jnp.array([0.0, 0.0, G])))
    np.testing.assert_allclose(f_level, G * signed_axis(long_axis), atol=1e-12)
    assert float(Q.inclination(level, long_axis)) == pytest.approx(0.0, abs=1e-7)


@pytest.mark.parametrize("long_axis", AXES)
def test_gradients_are_finite_at_exactly_vertical(long_axis):
    for spin in (0.0, 0.7):
        q = Q.quaternion_from_euler(jnp.array([0.3, 0.0, spin]), long_axis)
        for fn in (Q.inclination, Q.tilt_azimuth):
            grad = jax.grad(lambda q, fn=fn: fn(q, long_axis))(q)
            assert np.all(np.isfinite(grad)), (fn.__name__, grad)
        jac = jax.jacobian(lambda q: Q.euler_from_quaternion(q, long_axis))(q)
        assert np.all(np.isfinite(jac))


@pytest.mark.parametrize("long_axis", AXES)
def test_inclination_gradient_matches_finite_differences(long_axis):
    q = np.asarray(Q.quaternion_from_euler(jnp.array([0.4, 0.2, -1.1]), long_axis))
    grad = np.asarray(jax.grad(lambda q: Q.inclination(q, long_axis))(jnp.asarray(q)))
    h = 1e-6
    fd = np.array(
        [
            (
                float(Q.inclination(q + h * e, long_axis))
                - float(Q.inclination(q - h * e, long_axis))
            )
            / (2 * h)
            for e in np.eye(4)
        ]
    )
    np.testing.assert_allclose(grad, fd, atol=1e-7)


def test_paper_eq16_matrix_is_symmetric_and_not_a_rotation_example():
    # 30° about x: the printed matrix is [[1,0,0],[0,c,-s],[0,-s,c]], det = cos 60° = 0.5
    q = np.array([np.cos(np.pi / 12), np.sin(np.pi / 12), 0.0, 0.0])
    p = paper_eq16_matrix(q)
    np.testing.assert_allclose(p, p.T)
    assert np.linalg.det(p) == pytest.approx(0.5)
    assert np.abs(p @ p.T - np.eye(3)).max() > 0.8
    np.testing.assert_allclose(
        np.asarray(Q.to_dcm(q)), Rotation.from_euler("x", 30, degrees=True).as_matrix(), atol=1e-15
    )


@SETTINGS
@given(
    alpha=st.floats(0.1, np.pi - 0.1),
    axis=arrays(np.float64, (3,), elements=finite),
)
def test_paper_eq16_matrix_is_never_a_rotation(alpha, axis):
    """The printed eq. 16 block repeats R's upper triangle below the diagonal.

    It differs from R by exactly 2 sin α (Frobenius) and is never a proper rotation for
    α in (0, π): either it is not orthonormal, or (e.g. 90° about a coordinate axis) it is
    an orthonormal reflection with det -1.
    """
    if np.linalg.norm(axis) < 0.1:
        axis = np.array([0.3, -0.8, 0.2])
    n = axis / np.linalg.norm(axis)
    q = np.concatenate([[np.cos(alpha / 2)], np.sin(alpha / 2) * n])
    p, r = paper_eq16_matrix(q), paper_notes_r(q)
    np.testing.assert_allclose(p, p.T, atol=1e-15)
    assert np.linalg.norm(p - r) == pytest.approx(2 * np.sin(alpha), rel=1e-9)
    not_rotation = max(np.abs(p @ p.T - np.eye(3)).max(), abs(np.linalg.det(p) - 1))
    assert not_rotation > 1e-3


def test_rotation_and_quaternion_covariances_are_inverse():
    """``quaternion_covariance`` undoes ``rotation_covariance`` for a covariance in the
    tangent space at ``q`` (as the attitude filter keeps it), and the other way round."""
    rng = np.random.default_rng(3)
    q = np.asarray(Q.normalize(rng.normal(size=4)))
    A = rng.normal(size=(3, 3))
    rotation_P = A @ A.T
    P_q = np.asarray(Q.quaternion_covariance(q, rotation_P))
    np.testing.assert_allclose(P_q @ q, 0.0, atol=1e-14)
    np.testing.assert_allclose(Q.rotation_covariance(q, P_q), rotation_P, rtol=1e-12)


def test_numpy_forms_match_jax():
    """``xp=np`` (the host's form, which compiles nothing) gives JAX's numbers."""
    rng = np.random.default_rng(3)
    phi = rng.normal(size=(5, 3))
    phi[0] = 1e-12  # the Taylor branch
    v = rng.normal(size=3)
    q_np = Q.from_rotation_vector(phi, xp=np)
    assert isinstance(q_np, np.ndarray)
    np.testing.assert_allclose(q_np, Q.from_rotation_vector(phi), rtol=1e-12, atol=1e-15)
    p_np = Q.multiply(q_np[:4], q_np[1:], xp=np)
    np.testing.assert_allclose(p_np, Q.multiply(q_np[:4], q_np[1:]), rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(
        Q.rotate_inverse(p_np, v, xp=np), Q.rotate_inverse(p_np, v), rtol=1e-12, atol=1e-14
    )
