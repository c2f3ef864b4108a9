"""The innovation (prediction-error) log-likelihood of each filter block, differentiable in
the unconstrained tuning parameters, on the launch problem the reconstruction runs.

For a filter whose model is right, the innovations ``ν_k = z_k - h(x⁻_k)`` are independent
Gaussians with covariance ``S_k = H P⁻ Hᵀ + R`` (eqs. 6 to 8), so the log-likelihood of the
record given the noise levels is the sum, over the updates made, of
``-½ (νᵀ S⁻¹ ν + log det S + m log 2π)``.  :func:`jaxins.ekf.filter` accumulates exactly this
(``store="final"`` keeps nothing else); ``jax.grad`` differentiates it through the
``lax.scan``.

**One model.** The problems are built from :func:`jaxins.reconstruct.prepare`, and the
likelihood is the forward pass that ``jaxins reconstruct`` runs
(:func:`jaxins.reconstruct.attitude_filter`, :func:`jaxins.reconstruct.translation_filter`):
the same events and rests, priors, gravity rows (outside the launch, where
``| |f| - g |`` is below the gravity gate; the pile's own acceleration, not sensor noise, is
the error of the tilt measurement inside it, PAPER-NOTES item 5), depth samples and
zero-velocity updates at the rests.  The gyro is integrated through the whole launch, so the
rest after the launch tests the prediction across it.

**Gates open.** The one difference: the innovation gates (``nis_gate``, ``depth_gate``) are
open here, because a gate that depends on the parameters makes the likelihood discontinuous
(an update switches off where its NIS crosses the gate, as the optimiser's trial points at a
third of a level do).  Where the reconstruction's gates reject nothing at the tuned levels
(the bundled launch), the two log-likelihoods are the same number
(``tests/test_launch_problem.py``); :func:`gated_updates` counts the updates they would
reject.

**The translation block** is fitted conditionally on its inputs: the RTS-smoothed attitude of
the attitude block (at its tuned parameters), with the attitude block's accelerometer-bias
estimate removed from the specific force (as the reconstruction does).  The cascade is open
loop (the paper's Figure 2), so the two blocks' likelihoods are fitted one after the other.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass
from functools import cache, partial
from typing import Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Float

from jaxins import attitude as att
from jaxins import cascade, ekf
from jaxins import noise_levels as nl
from jaxins import reconstruct as rc
from jaxins.nis import NisSummary, chi2_interval, summarize_nis
from tuning.parameters import ParameterSet

__all__ = [
    "MEASUREMENTS",
    "BlockData",
    "BlockProblem",
    "NisSummary",
    "attitude_problem",
    "chi2_interval",
    "gated_updates",
    "log_likelihood",
    "log_posterior",
    "nis_summary",
    "smoothed_attitude",
    "translation_problem",
]

#: each block's measurement models, in the filter's order, with their dimensions
MEASUREMENTS = {"attitude": (("gravity", 3),), "translation": (("depth", 1), ("zupt", 3))}


# ------------------------------------------------------------------------------------------
# problems


class BlockData(NamedTuple):
    """The arrays of one block's likelihood (a pytree passed to the jitted functions).

    ``inputs``: the record's arrays (:class:`jaxins.reconstruct.CoreInputs`); ``base``: the
    block's parameters from :func:`jaxins.reconstruct.prepare`, gates open; ``attitude_x``,
    ``attitude_P0``: for the translation block, the smoothed attitude states and their first
    covariance (empty for the attitude block); ``tuning`` holds the parameter set's numbers:
    ``fixed`` (every level per axis), ``reference`` and ``prior_sd`` (per coordinate of
    ``u``).
    """

    inputs: rc.CoreInputs
    base: ekf.EKFParams
    attitude_x: Float[Array, "n da"]
    attitude_P0: Float[Array, "da da"]
    tuning: dict


def _tuning_arrays(parameters: ParameterSet) -> dict:
    return {
        "fixed": {k: jnp.asarray(v) for k, v in parameters.fixed_values().items()},
        "reference": jnp.asarray(parameters.reference, dtype=float),
        "prior_sd": jnp.asarray(parameters.prior_sd, dtype=float),
    }


@dataclass(frozen=True)
class BlockProblem:
    """One block's likelihood: the parameter layout, the data and (static) whether the
    attitude block's accelerometer bias is subtracted before the translation block.

    ``parameters`` maps the unconstrained vector ``u`` to the block's noise levels
    (:meth:`tuning.parameters.ParameterSet.levels`).  ``info`` records the updates used.
    """

    parameters: ParameterSet
    data: BlockData
    info: dict
    subtract_bias: bool = True

    @property
    def block(self) -> str:
        return self.parameters.block

    @property
    def spec(self) -> tuple:
        """The hashable static part (for ``jax.jit``'s static arguments)."""
        return (self.parameters.layout(), self.subtract_bias)

    @property
    def log_posterior_fn(self) -> Callable[[Array, BlockData], Array]:
        """``(u, data) -> log posterior`` (:func:`log_posterior`) as one function per
        :attr:`spec`: programs built on it (:class:`tuning.posterior.VectorizedLogProb`)
        are shared by every problem of that spec, whatever its data."""
        return _log_posterior_of(self.spec)


def _open_gates(params: ekf.EKFParams) -> ekf.EKFParams:
    return params._replace(
        measurements=tuple(m._replace(nis_gate=jnp.inf) for m in params.measurements)
    )


def _params(u: Array, data: BlockData, layout: ParameterSet) -> ekf.EKFParams:
    levels = layout.levels(u, data.tuning["fixed"])
    if layout.block == "attitude":
        return nl.apply_attitude_levels(data.base, levels)
    return nl.apply_translation_levels(data.base, levels)


def _run(params: ekf.EKFParams, data: BlockData, spec: tuple, store: str) -> ekf.FilterResult:
    layout, subtract = spec
    if layout.block == "attitude":
        return rc.attitude_filter(params, data.inputs, store=store)
    run, _ = rc.translation_filter(
        params, data.inputs, data.attitude_x, data.attitude_P0, subtract_bias=subtract, store=store
    )
    return run


def _loglik(u: Array, data: BlockData, spec: tuple) -> Array:
    return _run(_params(u, data, spec[0]), data, spec, "final").loglik


def _log_posterior(u: Array, data: BlockData, spec: tuple) -> Array:
    prior = spec[0].log_prior(u, data.tuning["reference"], data.tuning["prior_sd"])
    return _loglik(u, data, spec) + prior


@cache
def _log_posterior_of(spec: tuple) -> Callable[[Array, BlockData], Array]:
    return partial(_log_posterior, spec=spec)


def log_likelihood(problem: BlockProblem, u: Float[Array, " k"]) -> Float[Array, ""]:
    """The block's innovation log-likelihood at ``u`` (differentiable)."""
    return _loglik(jnp.asarray(u, dtype=float), problem.data, problem.spec)


def log_posterior(problem: BlockProblem, u: Float[Array, " k"]) -> Float[Array, ""]:
    """Log-likelihood plus the parameters' log-prior (what the fit maximises)."""
    return _log_posterior(jnp.asarray(u, dtype=float), problem.data, problem.spec)


def _gates(params: ekf.EKFParams) -> tuple[float, ...]:
    """The reconstruction's innovation gates, per measurement model (NIS; inf: none)."""
    return tuple(float(m.nis_gate) for m in params.measurements)


def with_parameters(problem: BlockProblem, parameters: ParameterSet) -> BlockProblem:
    """The same likelihood over another parameter set of the block (e.g. a level held at
    a value instead of free): the record's data are shared, the set's numbers replaced."""
    if parameters.block != problem.block:
        raise ValueError("with_parameters needs a parameter set of the same block")
    data = problem.data._replace(tuning=_tuning_arrays(parameters))
    return dataclasses.replace(problem, parameters=parameters, data=data)


def _info(prep: rc.Prepared) -> dict[str, Any]:
    inputs = prep.inputs
    return {
        "rest_samples": int(np.asarray(inputs.rest).sum()),
        "samples": int(inputs.t.shape[0]),
    }


def attitude_problem(prep: rc.Prepared, parameters: ParameterSet) -> BlockProblem:
    """The attitude block's likelihood on a prepared record: its parameters, gravity rows and
    priors are the reconstruction's (:func:`jaxins.reconstruct.prepare`), the noise levels
    ``parameters``'."""
    if parameters.block != "attitude":
        raise ValueError("attitude_problem needs the attitude block's parameters")
    states = prep.attitude.x0.shape[0]
    if att.ATTITUDE_STATE.has_accel_bias(prep.attitude.x0) != parameters.accel_bias:
        raise ValueError("the parameters and the prepared record differ in the attitude states")
    gravity = np.asarray(prep.inputs.gravity_rows)
    empty = jnp.zeros((0, 0))
    data = BlockData(
        prep.inputs, _open_gates(prep.attitude), empty, empty, _tuning_arrays(parameters)
    )
    info = {
        **_info(prep),
        "gravity_updates": int(gravity.sum()),
        "states": states,
        "gates": _gates(prep.attitude),
    }
    return BlockProblem(parameters, data, info)


def translation_problem(
    prep: rc.Prepared,
    parameters: ParameterSet,
    attitude_x: Float[Array, "n da"],
    attitude_P0: Float[Array, "da da"],
) -> BlockProblem:
    """The translation block's likelihood on a prepared record, conditional on the attitude
    states ``attitude_x`` (smoothed) and their first covariance ``attitude_P0``
    (:func:`smoothed_attitude`): the reconstruction's translation block
    (:func:`jaxins.reconstruct.translation_filter`), depth updates where the gauge has a
    sample, ZUPTs at the rests."""
    if parameters.block != "translation":
        raise ValueError("translation_problem needs the translation block's parameters")
    s = prep.settings
    data = BlockData(
        prep.inputs,
        _open_gates(prep.translation),
        jnp.asarray(attitude_x),
        jnp.asarray(attitude_P0),
        _tuning_arrays(parameters),
    )
    info = {
        **_info(prep),
        "depth_updates": int(np.isfinite(np.asarray(prep.inputs.depth)).sum()),
        "zupt_updates": int(np.asarray(prep.inputs.rest).sum()),
        "gates": _gates(prep.translation),
    }
    subtract = s.subtract_accel_bias and s.accel_bias_states
    return BlockProblem(parameters, data, info, subtract_bias=subtract)


@partial(jax.jit, static_argnames=("spec",))
def _smoothed(u: Array, data: BlockData, spec: tuple) -> tuple[Array, Array, ekf.FilterResult]:
    params = _params(u, data, spec[0])
    result = _run(params, data, spec, "full")
    dynamics, _ = cascade.attitude_models()
    smoothed = ekf.smooth(dynamics, result)
    return smoothed.x, smoothed.P[0], result._replace(P_prior=jnp.zeros(0), transition=None)


def smoothed_attitude(
    problem: BlockProblem, u: Float[Array, " k"]
) -> tuple[Float[Array, "n d"], Float[Array, "d d"], ekf.FilterResult]:
    """RTS-smoothed attitude states at ``u``, their first covariance, and the forward run
    (its prior covariances and transition matrices dropped), for the translation block's
    inputs and for NIS."""
    if problem.block != "attitude":
        raise ValueError("smoothed_attitude needs the attitude block's problem")
    return _smoothed(jnp.asarray(u, dtype=float), problem.data, problem.spec)


# ------------------------------------------------------------------------------------------
# NIS


@partial(jax.jit, static_argnames=("spec",))
def _nis(u: Array, data: BlockData, spec: tuple):
    result = _run(_params(u, data, spec[0]), data, spec, "marginal")
    return tuple((info.nis, info.accepted) for info in result.measurements)


def _per_model(problem: BlockProblem, u: Array, filtered: ekf.FilterResult | None):
    """Each measurement model's NIS and accepted steps at ``u``, from ``filtered`` (a forward
    run at ``u`` already made) or a run of the block's (gates open)."""
    if filtered is not None:
        return [(i.nis, i.accepted) for i in filtered.measurements]
    return _nis(jnp.asarray(u, dtype=float), problem.data, problem.spec)


def nis_summary(
    problem: BlockProblem,
    u: Float[Array, " k"],
    *,
    probability: float = 0.99,
    filtered: ekf.FilterResult | None = None,
) -> list[NisSummary]:
    """NIS consistency of each of the block's measurement models at ``u``.

    The depth's is over the samples at rest (the zero-velocity rows): in motion its noise
    holds the allowance for the gauge's unknown timing
    (:class:`jaxins.translation.DepthMeasurement`), which a gauge read at its stamp, as the
    simulator's is, does not use, so there its NIS is below 1 by design.

    ``filtered``: a forward run at ``u`` already made (e.g. by :func:`smoothed_attitude`),
    to save one.
    """
    per_model = _per_model(problem, u, filtered)
    rest = np.asarray(problem.data.inputs.rest, dtype=bool)
    return [
        summarize_nis(
            name,
            nis,
            np.asarray(accepted) & (rest if name == "depth" else True),
            m,
            probability=probability,
        )
        for (name, m), (nis, accepted) in zip(MEASUREMENTS[problem.block], per_model, strict=True)
    ]


def gated_updates(
    problem: BlockProblem, u: Float[Array, " k"], *, filtered: ekf.FilterResult | None = None
) -> dict[str, int]:
    """Per measurement model, how many updates the reconstruction's innovation gates would
    reject at ``u``: those whose NIS in the likelihood's run (gates open) exceeds the gate.
    All 0 means that ``jaxins reconstruct`` at these levels runs this very likelihood.
    ``filtered``: a forward run at ``u`` already made."""
    per_model = _per_model(problem, u, filtered)
    out = {}
    for (name, _), (nis, used), gate in zip(
        MEASUREMENTS[problem.block], per_model, problem.info["gates"], strict=True
    ):
        out[name] = int((np.asarray(used, dtype=bool) & (np.asarray(nis) > gate)).sum())
    return out
