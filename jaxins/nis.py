"""Normalised innovation squared (NIS): is a filter as sure as its innovations say?

For a consistent filter the innovations ``ν_k`` of a measurement model are white with the
covariance ``S_k`` it claims, so ``Σ νᵀ S⁻¹ ν`` over ``count`` updates of dimension ``m`` is
χ² with ``m·count`` degrees of freedom.  :func:`summarize_nis` reduces one model's NIS
series to its mean per degree of freedom and the two-sided χ² interval it should lie in
(:func:`chi2_interval`); ``jaxins tune --nis`` and ``jaxins track`` report them per aid.
"""

from __future__ import annotations

import math
from statistics import NormalDist
from typing import NamedTuple

import numpy as np
from jaxtyping import Bool, Float
from numpy.typing import ArrayLike

__all__ = ["NisSummary", "chi2_interval", "summarize_nis"]


def chi2_interval(dof: int, probability: float = 0.99) -> tuple[float, float]:
    """Two-sided interval of a χ² variable with ``dof`` degrees of freedom divided by ``dof``
    (the Wilson-Hilferty cube-root normal approximation, relative error below 1e-3 for
    ``dof > 100``)."""
    if dof <= 0:
        return (math.nan, math.nan)
    z = NormalDist().inv_cdf(0.5 + 0.5 * probability)
    c = 2.0 / (9.0 * dof)
    lo = (1.0 - c - z * math.sqrt(c)) ** 3
    hi = (1.0 - c + z * math.sqrt(c)) ** 3
    return lo, hi


class NisSummary(NamedTuple):
    """NIS of one measurement model over a record.

    ``mean`` is the NIS summed over the accepted updates divided by ``dof = m·count``; for a
    consistent filter (white innovations with the covariance it claims) ``mean·dof`` is χ²
    with ``dof`` degrees of freedom, so ``mean`` lies in ``[lower, upper]`` with the stated
    probability.
    """

    measurement: str
    count: int
    dof: int
    mean: float
    lower: float
    upper: float
    probability: float

    @property
    def consistent(self) -> bool:
        return bool(self.lower <= self.mean <= self.upper)


def summarize_nis(
    measurement: str,
    nis: Float[ArrayLike, " n"],
    accepted: Bool[ArrayLike, " n"],
    dimension: int,
    *,
    probability: float = 0.99,
) -> NisSummary:
    """One measurement model's :class:`NisSummary` from its NIS per step and which steps
    made an update (``dimension``: the measurement's size)."""
    nis = np.asarray(nis, dtype=float)
    accepted = np.asarray(accepted, dtype=bool)
    count = int(accepted.sum())
    dof = count * int(dimension)
    mean = float(nis[accepted].sum() / dof) if dof else math.nan
    lo, hi = chi2_interval(dof, probability)
    return NisSummary(measurement, count, dof, mean, lo, hi, probability)
