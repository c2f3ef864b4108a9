"""Floating-point precision: float64 on request, never as a side effect of an import.

The filters' covariances need float64 over long records (a 54,000-sample record smoothed in
float32 reached covariance eigenvalues of ±1e28), so the ``jaxins`` command line turns JAX's
float64 mode on for its own process.  A library user does it explicitly, before building any
array::

    import jaxins
    jaxins.enable_float64()

Entry points that would be silently wrong in float32 check the precision they run in
(:func:`jaxins.reconstruct.reconstruct` checks its covariances with
:func:`covariance_health`; :func:`tuning.tune` refuses float32).
"""

from __future__ import annotations

import numpy as np

__all__ = ["covariance_health", "enable_float64", "float64_enabled", "health_rtol"]


def enable_float64(enable: bool = True) -> None:
    """Turn JAX's float64 mode (``jax_enable_x64``) on (or off) for the whole process.

    Call it before creating arrays: arrays built before keep their precision.
    """
    import jax

    jax.config.update("jax_enable_x64", bool(enable))


def float64_enabled() -> bool:
    """Whether JAX builds float64 arrays by default here."""
    import jax

    return bool(jax.config.read("jax_enable_x64"))


def health_rtol(dtype) -> float:
    """The health checks' tolerance for arrays of ``dtype``, relative to the largest
    variance: 1e3 machine epsilons, and no less than 1e-10 (1.2e-4 in float32, 1e-10 in
    float64).

    A smoothed covariance has directions known exactly by construction (the heading at the
    first sample, zero by the navigation frame's definition; the quaternion's norm): their
    eigenvalue is zero up to the round-off of the backward pass, which reached -3.1e-13 of
    the largest variance on a simulated launch with long axis y (refused with 1e3 epsilons,
    2.2e-13).  An eigenvalue of -1e-10 of the largest variance is a σ of 1e-5 of the
    largest σ, below every printed digit; the float32 breakdowns the checks are for reach
    ±1e28."""
    dtype = np.dtype(dtype) if np.dtype(dtype).kind == "f" else np.dtype(np.float64)
    return max(1e3 * float(np.finfo(dtype).eps), 1e-10)


def covariance_health(P: np.ndarray, *, rtol: float | None = None) -> tuple[int, str] | None:
    """The first covariance of a stack ``P`` (``(..., d, d)``, flattened over ``...``) that
    is not fit to use, as ``(index, why)``; None when all are healthy.

    Healthy means: every entry finite, symmetric to ``rtol`` of the largest diagonal entry,
    and no eigenvalue below ``-rtol`` times that entry.  ``rtol`` defaults to
    :func:`health_rtol` of ``P``'s dtype.
    """
    P = np.asarray(P)
    if P.size == 0:
        return None
    if rtol is None:
        rtol = health_rtol(P.dtype)
    P = P.reshape((-1, *P.shape[-2:])).astype(np.float64)
    finite = np.all(np.isfinite(P), axis=(1, 2))
    if not finite.all():
        return int(np.argmin(finite)), "non-finite entries"
    diagonal = np.abs(np.diagonal(P, axis1=1, axis2=2))
    scale = np.maximum(diagonal.max(axis=1), np.finfo(np.float64).tiny)
    asymmetry = np.max(np.abs(P - np.swapaxes(P, 1, 2)), axis=(1, 2)) / scale
    if np.any(asymmetry > rtol):
        k = int(np.argmax(asymmetry > rtol))
        return k, f"asymmetric by {asymmetry[k]:.2g} of its largest variance"
    lowest = np.linalg.eigvalsh(0.5 * (P + np.swapaxes(P, 1, 2)))[:, 0] / scale
    if np.any(lowest < -rtol):
        k = int(np.argmax(lowest < -rtol))
        return k, f"a negative eigenvalue, {lowest[k]:.2g} of its largest variance"
    return None
