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

__all__ = ["covariance_health", "enable_float64", "float64_enabled"]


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


def covariance_health(P: np.ndarray, *, rtol: float | None = None) -> tuple[int, str] | None:
    """The first covariance of a stack ``P`` (``(..., d, d)``, flattened over ``...``) that
    is not fit to use, as ``(index, why)``; None when all are healthy.

    Healthy means: every entry finite, symmetric to ``rtol`` of the largest diagonal entry,
    and no eigenvalue below ``-rtol`` times that entry.  ``rtol`` defaults to 1e3 machine
    epsilons of ``P``'s dtype (1.2e-4 in float32, 2.2e-13 in float64).
    """
    P = np.asarray(P)
    if P.size == 0:
        return None
    if rtol is None:
        rtol = 1e3 * float(np.finfo(P.dtype if P.dtype.kind == "f" else np.float64).eps)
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
