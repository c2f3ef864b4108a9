"""The paper's hand-derived matrices (eqs. 15, 17, 19, 20) against ``jax.jacfwd`` of the models.

These matrices live only here: the filters take their Jacobians from autodiff.  Where the
printed form is wrong (PAPER-NOTES items 0 to 3) the test shows the slip and checks the
corrected form.
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

import jaxins  # noqa: F401
from jaxins import quaternion as quat
from jaxins.attitude import AttitudeDynamics, GravityMeasurement, GravityTheta
from jaxins.translation import TranslationDynamics, TranslationInput, TranslationTheta

G = 9.80665
RNG = np.random.default_rng(7)


def _random_state():
    q = np.asarray(quat.normalize(RNG.normal(size=4)))
    bias = RNG.normal(size=3) * 0.01
    rates = RNG.normal(size=3)
    return q, bias, rates


def eq15(q, bias, rates, *, printed: bool) -> np.ndarray:
    """Eq. 15 as printed (``printed=True``) or with row 2, column 7 corrected to ``-c``."""
    a, b, c, d = q
    ex, ey, ez = bias - rates  # (bias_g - p), ...
    F = np.zeros((7, 7))
    F[:4] = [
        [0, ex, ey, ez, b, c, d],
        [-ex, 0, -ez, ey, -a, d, c if printed else -c],
        [-ey, ez, 0, -ex, -d, -a, b],
        [-ez, -ey, ex, 0, c, -b, -a],
    ]
    return 0.5 * F


@pytest.mark.parametrize("trial", range(5))
def test_eq15_corrected_is_the_jacobian_of_eq12(trial):
    q, bias, rates = _random_state()
    x = jnp.concatenate([jnp.asarray(q), jnp.asarray(bias)])
    F = jax.jacfwd(AttitudeDynamics().f)(x, jnp.asarray(rates), 0.0, None)
    np.testing.assert_allclose(F, eq15(q, bias, rates, printed=False), atol=1e-14)
    printed = eq15(q, bias, rates, printed=True)
    wrong = np.argwhere(~np.isclose(np.asarray(F), printed, atol=1e-12))
    assert wrong.tolist() == [[1, 6]]  # row 2, column 7 only


def test_eq19_and_eq20_corrected():
    q, _, _ = _random_state()
    a, b, c, d = q
    x = jnp.concatenate([jnp.asarray(q), jnp.zeros(3)])
    theta = GravityTheta(g=G)
    h = GravityMeasurement().h(x, None, theta)
    # our h is gravity in body axes with +g on the up axis: g R^T e_z
    np.testing.assert_allclose(h, G * np.asarray(quat.to_dcm(q)).T[:, 2], atol=1e-13)
    corrected19 = np.array(
        [2 * G * (a * c - b * d), -2 * G * (a * b + c * d), -G * (a * a - b * b - c * c + d * d)]
    )
    printed19 = np.array(
        [2 * G * (a * c - b * d), -2 * G * (a * b + b * c), -G * (a * a + b * b - c * c - d * d)]
    )
    np.testing.assert_allclose(h, -corrected19, atol=1e-13)
    assert not np.allclose(h, -printed19)
    eq20 = (
        2
        * G
        * np.array([[c, -d, a, -b, 0, 0, 0], [-b, -a, -d, -c, 0, 0, 0], [-a, b, c, -d, 0, 0, 0]])
    )
    H = jax.jacfwd(GravityMeasurement().h)(x, None, theta)
    # eq. 20 is the Jacobian of the corrected eq. 19 (and ours is its negative)
    np.testing.assert_allclose(H, -eq20, atol=1e-12)


def test_level_imu_reads_plus_g_on_its_up_axis():
    x = jnp.array([1.0, 0, 0, 0, 0, 0, 0])
    np.testing.assert_allclose(GravityMeasurement().h(x, None, GravityTheta(g=G)), [0, 0, G])


def _skew(w):
    return np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])


@pytest.mark.parametrize("paper_form", [False, True])
def test_eq17_against_autodiff(paper_form):
    q, _, rates = _random_state()
    a, b, c, d = q
    u = TranslationInput(
        accel=jnp.asarray(RNG.normal(size=3)),
        omega=jnp.asarray(rates),
        q_start=jnp.asarray(q),
        q_end=jnp.asarray(q),
    )
    x = jnp.asarray(RNG.normal(size=9))
    theta = TranslationTheta(g=G)
    F = np.asarray(jax.jacfwd(TranslationDynamics(paper_form=paper_form).f)(x, u, 0.5, theta))
    R = np.asarray(quat.to_dcm(q))
    expected = np.zeros((9, 9))
    expected[:3, 3:6] = R
    expected[3:6, 6:9] = -np.eye(3)
    if not paper_form:
        expected[3:6, 3:6] = -_skew(rates)  # the rotating-frame term eq. 16 leaves out
    np.testing.assert_allclose(F, expected, atol=1e-12)
    # the position block printed in eqs. 16 and 17 is symmetric, hence not R
    printed = np.array(
        [
            [a * a + b * b - c * c - d * d, 2 * (b * c - a * d), 2 * (b * d + a * c)],
            [2 * (b * c - a * d), a * a - b * b + c * c - d * d, 2 * (c * d - a * b)],
            [2 * (b * d + a * c), 2 * (c * d - a * b), a * a - b * b - c * c + d * d],
        ]
    )
    assert np.abs(printed @ printed.T - np.eye(3)).max() > 1e-3
    np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-12)
