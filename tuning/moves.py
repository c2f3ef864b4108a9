"""The ensemble sampler's moves (emcee): :class:`EnsembleGaussianMove`, a Gaussian fitted to
the complementary half-ensemble; :class:`IndependenceMove`, a frozen Student-t mixture; and
:func:`default_moves`.  See :mod:`tuning.posterior` for how the sampler adapts and freezes
them.  A module of its own so that emcee (and the SciPy it imports, 1.3 s on a 2-core
machine) loads only where a chain runs, not where a log-probability is only evaluated (the
walker-by-walker worker of :mod:`tuning.walker_by_walker`, ``jaxins tune``).
"""

from __future__ import annotations

import math
from typing import Any

import emcee
import numpy as np

from tuning.posterior import ridged_covariance

__all__ = ["EnsembleGaussianMove", "IndependenceMove", "default_moves"]


class EnsembleGaussianMove(emcee.moves.RedBlueMove):
    """Independence proposal from a Gaussian fitted to the complementary half-ensemble.

    The proposal for each walker of one half is drawn from ``N(m, s² C)``, with ``m`` and
    ``C`` the mean and covariance of the other half and ``s`` the ``widen`` factor; the
    Metropolis-Hastings factor is ``log N(x) - log N(x')``.  Because the proposal depends only
    on the half that is held fixed, the red-blue update leaves the posterior invariant, as
    emcee's ``KDEMove`` does (this is its one-kernel form, without SciPy).  Efficient when the
    posterior is close to Gaussian; mix it with another move otherwise.
    """

    def __init__(self, widen: float = 1.3, **kwargs: Any):
        if not widen > 0:
            raise ValueError(f"widen must be positive, got {widen}")
        self.widen = float(widen)
        super().__init__(**kwargs)

    def get_proposal(self, s, c, random):
        c = np.concatenate(c, axis=0)
        k = c.shape[1]
        mean = c.mean(axis=0)
        # the ridge keeps a collapsed complement (all walkers equal) factorisable
        cov = ridged_covariance(np.atleast_2d(np.cov(c, rowvar=False)) * self.widen**2)
        L = np.linalg.cholesky(cov)
        q = mean + random.standard_normal((s.shape[0], k)) @ L.T

        def log_density(x: np.ndarray) -> np.ndarray:
            z = np.linalg.solve(L, (x - mean).T)
            return -0.5 * np.sum(z * z, axis=0)

        return q, log_density(s) - log_density(q)


class IndependenceMove(emcee.moves.MHMove):
    """Metropolis-Hastings with a fixed independence proposal, a mixture of Student-t's.

    Each walker proposes ``x' ~ q`` whatever its position and accepts with probability
    ``min(1, p(x') q(x) / (p(x) q(x')))``: an exact sampler of ``p`` for any fixed ``q``
    with full support, efficient when ``q`` is close to ``p``.  All walkers are proposed at
    once (one vectorised evaluation of the whole ensemble).

    Args:
        weights: ``(c,)`` component weights (normalised here).
        means: ``(c, k)`` component centres.
        scales: ``(c, k, k)`` scale matrices (a t's covariance is ``ν / (ν - 2)`` times it).
        dfs: ``(c,)`` degrees of freedom ν of each component.
    """

    def __init__(self, weights, means, scales, dfs):
        self.weights = np.asarray(weights, dtype=float) / np.sum(weights)
        self.means = np.atleast_2d(np.asarray(means, dtype=float))
        c, k = self.means.shape
        scales = np.asarray(scales, dtype=float).reshape(c, k, k)
        self.dfs = np.broadcast_to(np.asarray(dfs, dtype=float), (c,)).copy()
        if not np.all(self.dfs > 0) or not np.all(self.weights >= 0):
            raise ValueError("degrees of freedom must be positive and weights non-negative")
        self.L = np.linalg.cholesky(0.5 * (scales + np.swapaxes(scales, 1, 2)))
        half_log_det = np.sum(np.log(np.diagonal(self.L, axis1=1, axis2=2)), axis=1)
        nu = self.dfs
        self._log_norm = (
            np.array([math.lgamma((v + k) / 2) - math.lgamma(v / 2) for v in nu])
            - 0.5 * k * np.log(nu * math.pi)
            - half_log_det
        )
        super().__init__(self._propose, ndim=k)

    def log_density(self, x: np.ndarray) -> np.ndarray:
        """The proposal's normalised log density at the rows of ``x``."""
        x = np.atleast_2d(x)
        k = self.means.shape[1]
        terms = []
        for w, mean, L, nu, norm in zip(
            self.weights, self.means, self.L, self.dfs, self._log_norm, strict=True
        ):
            z = np.linalg.solve(L, (x - mean).T)
            r2 = np.sum(z * z, axis=0)
            terms.append(np.log(w) + norm - 0.5 * (nu + k) * np.log1p(r2 / nu))
        return np.logaddexp.reduce(np.stack(terms), axis=0)

    def _propose(self, x: np.ndarray, random: np.random.RandomState):
        n, k = x.shape
        which = random.choice(self.weights.size, size=n, p=self.weights)
        z = random.standard_normal((n, k))
        scale = np.sqrt(random.chisquare(self.dfs[which]) / self.dfs[which])
        q = self.means[which] + np.einsum("nij,nj->ni", self.L[which], z) / scale[:, None]
        return q, self.log_density(x) - self.log_density(q)

    @classmethod
    def fitted(
        cls, points: np.ndarray, *, df: float = 10.0, widen: float = 1.2, defensive: float = 0.05
    ) -> IndependenceMove:
        """The proposal fitted to ``points`` (``(m, k)``, draws near the posterior): a t with
        ``df`` degrees of freedom whose covariance is ``widen²`` times theirs, and a
        *defensive* component of weight ``defensive``, a t with 3 degrees of freedom and
        twice their spread, so that the ratio ``p / q`` stays bounded where the fit misses a
        tail.  A ridge of 1e-12 of the mean variance keeps a collapsed set factorisable.
        The defaults were chosen on the bundled launch's two blocks over seeds 0 to 4,
        among ν of 5 to 20, widening 1 to 1.2, defensive weights 0 to 0.1 and (no better)
        mixtures of 2 and 3 fitted components.
        """
        points = np.asarray(points, dtype=float)
        cov = ridged_covariance(np.cov(points, rowvar=False))
        mean = points.mean(axis=0)
        return cls(
            [1.0 - defensive, defensive],
            [mean, mean],
            [cov * widen**2 * (df - 2.0) / df, 4.0 * cov / 3.0],  # t₃: covariance 3 × scale
            [df, 3.0],
        )


def default_moves(walkers: int, dim: int) -> list[tuple[emcee.moves.Move, float]]:
    """The moves :func:`sample_posterior` uses by default (see the module docstring).

    The Gaussian fitted to a half-ensemble needs more members than dimensions to be of full
    rank; with fewer than ``2 dim + 1`` walkers per half, emcee's stretch and differential
    evolution moves are used instead.
    """
    if walkers // 2 >= 2 * dim + 1:
        return [(EnsembleGaussianMove(), 0.8), (emcee.moves.DEMove(), 0.2)]
    return [(emcee.moves.StretchMove(), 0.7), (emcee.moves.DEMove(), 0.3)]
