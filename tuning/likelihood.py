"""The innovation (prediction-error) log-likelihood of each filter block, differentiable in
the unconstrained tuning parameters.

For a filter whose model is right, the innovations ``ν_k = z_k - h(x⁻_k)`` are independent
Gaussians with covariance ``S_k = H P⁻ Hᵀ + R`` (eqs. 6 to 8), so the log-likelihood of the
record given the noise levels is the sum, over the updates made, of
``-½ (νᵀ S⁻¹ ν + log det S + m log 2π)``.  :func:`jaxins.ekf.filter` accumulates exactly this
(``store="final"`` keeps nothing else); ``jax.grad`` differentiates it through the
``lax.scan``.

**Gating** (what enters the likelihood), chosen so that the likelihood is a smooth function
of the parameters and the launch's non-stationary phases do not dominate it:

* attitude block: the gravity reading is used only at the *rests* (NaN rows elsewhere,
  ``gravity="rest"``, the default): during the fall and the penetration the pile's own
  acceleration, not sensor noise, is the error of the tilt measurement (PAPER-NOTES item 5),
  and near terminal velocity ``| |f| - g |`` is small although the reading is not gravity.
  ``gravity="gate"`` uses every sample with ``| |f| - g | < gravity_gate`` instead.  Both
  masks depend on the data only, so they are constants of the likelihood.  At the rests no
  ``| |f| - g |`` gate is applied on top: it would cut the tails of the accelerometer's own
  noise and bias its σ low (seen on launches with σ ≈ 0.14 m/s² per sample against the
  reconstruction's 0.3 m/s² gate: tuned 1 to 4 % low, 3 to 6 standard errors).  The gyro
  is integrated through the whole launch, so the rest after the launch tests the prediction
  across it.
* translation block: the depth gauge everywhere, zero-velocity updates (ZUPTs) at the rests.
* no innovation gate (``nis_gate = inf``): a gate that depends on the parameters makes the
  likelihood discontinuous (an update switches off where its NIS crosses the gate).
* the rests come from :func:`jaxins.rest.detect_rest` with strict settings scaled to the
  sensor's noise (:class:`RestSettings`).

**The translation block** is fitted conditionally on its inputs: the RTS-smoothed attitude of
the attitude block (at its tuned parameters), with the attitude block's accelerometer-bias
estimate removed from the specific force (:func:`translation_problem`).  The cascade is open
loop (the paper's Figure 2), so the two blocks' likelihoods are fitted one after the other.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import partial
from statistics import NormalDist
from typing import Any, Literal, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jaxtyping import Array, Bool, Float, PyTree

from jaxins import attitude as att
from jaxins import cascade, ekf
from jaxins import rest as rest_mod
from jaxins import translation as tr
from jaxins.noise_model import sigma_to_white
from jaxins.record import ImuRecord
from tuning.parameters import ParameterSet

__all__ = [
    "BlockData",
    "BlockProblem",
    "NisSummary",
    "RestSettings",
    "attitude_problem",
    "chi2_interval",
    "log_likelihood",
    "log_posterior",
    "nis_summary",
    "reference_values",
    "rest_mask",
    "smoothed_attitude",
    "translation_problem",
    "vertical_bias_sigma",
]

STANDARD_GRAVITY = 9.80665
EARTH_RATE = 7.2921159e-5  # rad/s


@dataclass(frozen=True)
class RestSettings:
    """Rest detection for tuning (:func:`jaxins.rest.detect_rest`): strict, so that only
    samples that are really still enter the gravity and zero-velocity updates.

    Attributes:
        gyro_threshold: largest ``|ω|`` at rest, rad/s; None: ``0.02 + 6 σ_ω`` with
            ``σ_ω`` the gyro's per-sample noise (robust, from the median absolute first
            difference), so that a noisy gyro at rest is not taken for motion.
        accel_threshold: largest ``| |f| - g |`` at rest, m/s²; None: ``0.3 + 6 σ_f``.
        window: the thresholds must hold over this centred window, s.
        min_duration: shorter rests are ignored, s.
    """

    gyro_threshold: float | None = None
    accel_threshold: float | None = None
    window: float = 0.5
    min_duration: float = 2.0


def _robust_sigma(x: np.ndarray) -> float:
    """Per-sample noise σ of the noisiest axis from the median absolute first difference
    (``MAD / 0.6745 / √2``), which motion in a minority of the samples does not move."""
    d = np.diff(np.asarray(x, dtype=float), axis=0)
    if d.shape[0] < 2:
        return 0.0
    mad = np.median(np.abs(d - np.median(d, axis=0)), axis=0)
    return float(np.max(mad) / 0.6745 / math.sqrt(2.0))


def rest_mask(
    record: ImuRecord, *, g: float = STANDARD_GRAVITY, settings: RestSettings | None = None
) -> Bool[np.ndarray, " n"]:
    """The samples at rest (see :class:`RestSettings`)."""
    s = RestSettings() if settings is None else settings
    gyro_threshold = s.gyro_threshold
    if gyro_threshold is None:
        gyro_threshold = 0.02 + 6.0 * _robust_sigma(record.gyro)
    accel_threshold = s.accel_threshold
    if accel_threshold is None:
        accel_threshold = 0.3 + 6.0 * _robust_sigma(record.accel)
    return rest_mod.detect_rest(
        record.t,
        record.gyro,
        record.accel,
        g=g,
        gyro_threshold=gyro_threshold,
        accel_threshold=accel_threshold,
        window=s.window,
        min_duration=s.min_duration,
    )


def _white_sigma(x: np.ndarray, rows: np.ndarray) -> np.ndarray | None:
    """Per-sample σ per column from consecutive pairs both in ``rows``: the Allan variance at
    the shortest τ (eq. 22 with clusters of one sample), ``½ ⟨(y_{k+1} - y_k)²⟩``, which a
    constant level (bias, gravity, a hanging depth) does not affect."""
    pairs = rows[1:] & rows[:-1]
    if pairs.sum() < 20:
        return None
    d = np.diff(x, axis=0)[pairs]
    return np.sqrt(0.5 * np.mean(d * d, axis=0))


def reference_values(
    record: ImuRecord,
    rest: Bool[np.ndarray, " n"],
    *,
    start: Literal["allan", "defaults"] = "allan",
) -> dict[str, dict[str, Any]]:
    """Data-based reference values of both blocks (SI units), keyed like the builders.

    Always: the initial gyro-bias estimate ``gyro_bias0`` = the gyro's mean over the first
    rest (rad/s; the state's prior is centred there, as in the reconstruction).  With
    ``start="allan"`` also the white-noise levels from the Allan variance at the shortest τ
    over the rests: gyro ``N = σ/√fs`` (``gyro_noise_density``), accelerometer ``σ``
    (``accel_sigma``, per sample) and ``N`` (``accel_noise_density``), depth gauge ``σ``
    (``depth_sigma``, per gauge sample), each tied over the axes as the root mean square;
    and the ZUPT's ``zupt_sigma = N √dt``, the velocity change one accelerometer sample's
    noise makes (a pile really at rest has no velocity at all, so the likelihood bounds
    ``zupt_sigma`` only from above; below this level its prior decides).
    With ``start="defaults"`` (or too little rest) the builders' defaults stand.
    """
    rest = np.asarray(rest, dtype=bool)
    out: dict[str, dict[str, Any]] = {"attitude": {}, "translation": {}}
    runs = rest_mod.intervals(rest)
    if runs:
        a, b = runs[0]
        out["attitude"]["gyro_bias0"] = tuple(float(v) for v in record.gyro[a:b].mean(axis=0))
    if start == "defaults":
        return out
    if start != "allan":
        raise ValueError(f"start must be 'allan' or 'defaults', got {start!r}")
    fs = record.sample_rate
    gyro = _white_sigma(record.gyro, rest)
    accel = _white_sigma(record.accel, rest)
    for what, sigma, option in (
        ("gyro", gyro, "attitude.gyro_noise_density"),
        ("accelerometer", accel, "attitude.accel_sigma"),
    ):
        if sigma is not None and not np.all(sigma > 0):
            raise ValueError(
                f"the {what} reads the same value on consecutive samples throughout the rests "
                "(no noise at all), so its white-noise level cannot be measured from the "
                f"record: give one with --set {option}=VALUE, or use --start defaults"
            )
    if gyro is not None:
        out["attitude"]["gyro_noise_density"] = float(
            sigma_to_white(float(np.sqrt(np.mean(gyro**2))), fs)
        )
    if accel is not None:
        sigma_a = float(np.sqrt(np.mean(accel**2)))
        out["attitude"]["accel_sigma"] = sigma_a
        out["translation"]["accel_noise_density"] = float(sigma_to_white(sigma_a, fs))
        out["translation"]["zupt_sigma"] = float(sigma_to_white(sigma_a, fs)) / math.sqrt(fs)
    if record.depth is not None:
        finite = np.isfinite(record.depth)
        depth = _white_sigma(record.depth[finite][:, None], rest[finite])
        if depth is not None:
            out["translation"]["depth_sigma"] = float(depth[0])
    return out


def vertical_bias_sigma(record: ImuRecord, rest: Bool[np.ndarray, " n"]) -> float | None:
    """Prior σ (rad/s) of the gyro bias along the vertical when its estimate is the gyro's
    mean over the first rest: that mean's own σ, ``σ_ω / √n``, and the Earth's rate (which
    the mean also holds), in quadrature.  None without a rest long enough.

    Gravity never sees that component, so with the datasheet σ (0.5 °/s) the heading
    variance grows as ``σ² t²`` to tens of rad² over a 10-minute record; the 10-state
    block's log-likelihood then stops being a smooth function of the noise levels (jumps of
    1 to 3 in log-likelihood for 0.5 % changes of the gyro noise density on
    ``data/bench.csv``), which defeats the optimiser and the finite-difference Hessian.  The
    reconstruction sets the same prior.
    """
    runs = rest_mod.intervals(np.asarray(rest, dtype=bool))
    if not runs:
        return None
    a, b = runs[0]
    rows = np.zeros(record.n, dtype=bool)
    rows[a:b] = True
    sigma = _white_sigma(record.gyro, rows)
    if sigma is None:
        return None
    return float(math.sqrt(np.mean(sigma**2) / (b - a) + EARTH_RATE**2))


# ------------------------------------------------------------------------------------------
# problems


class BlockData(NamedTuple):
    """The arrays of one block's likelihood (a pytree passed to the jitted functions).

    ``tuning`` holds the parameter set's numbers: ``fixed`` (every parameter's value per
    axis), ``reference`` and ``prior_sd`` (per coordinate of ``u``).
    """

    t: Float[Array, " n"]
    inputs: PyTree
    observations: tuple[Float[Array, "n _"], ...]
    base: ekf.EKFParams
    tuning: dict


def _tuning_arrays(parameters: ParameterSet) -> dict:
    return {
        "fixed": {k: jnp.asarray(v) for k, v in parameters.fixed_values().items()},
        "reference": jnp.asarray(parameters.reference, dtype=float),
        "prior_sd": jnp.asarray(parameters.prior_sd, dtype=float),
    }


@dataclass(frozen=True)
class BlockProblem:
    """One block's likelihood: the static models and parameter layout, and the data.

    ``parameters`` maps the unconstrained vector ``u`` into ``data.base``
    (:meth:`tuning.parameters.ParameterSet.apply`).  ``info`` records the gating.
    """

    parameters: ParameterSet
    dynamics: Any
    measurements: tuple
    data: BlockData
    info: dict

    @property
    def spec(self) -> tuple:
        """The hashable static part (for ``jax.jit``'s static arguments): the parameters'
        layout and the models."""
        return (self.parameters.layout(), self.dynamics, self.measurements)


def _params(u: Array, data: BlockData, layout: ParameterSet) -> ekf.EKFParams:
    return layout.apply(data.base, u, data.tuning["fixed"])


def _loglik(u: Array, data: BlockData, spec: tuple) -> Array:
    layout, dynamics, measurements = spec
    result = ekf.filter(
        dynamics,
        measurements,
        _params(u, data, layout),
        data.t,
        data.inputs,
        data.observations,
        store="final",
    )
    return result.loglik


def _log_posterior(u: Array, data: BlockData, spec: tuple) -> Array:
    prior = spec[0].log_prior(u, data.tuning["reference"], data.tuning["prior_sd"])
    return _loglik(u, data, spec) + prior


def log_likelihood(problem: BlockProblem, u: Float[Array, " k"]) -> Float[Array, ""]:
    """The block's innovation log-likelihood at ``u`` (differentiable)."""
    return _loglik(jnp.asarray(u, dtype=float), problem.data, problem.spec)


def log_posterior(problem: BlockProblem, u: Float[Array, " k"]) -> Float[Array, ""]:
    """Log-likelihood plus the parameters' log-prior (what the fit maximises)."""
    return _log_posterior(jnp.asarray(u, dtype=float), problem.data, problem.spec)


@partial(jax.jit, static_argnames=("accel_bias",))
def _attitude_base(q0, gyro_bias0, kw, *, accel_bias: bool) -> ekf.EKFParams:
    return att.attitude_params(
        q0=q0, gyro_bias0=gyro_bias0, accel_bias=accel_bias, nis_gate=math.inf, **kw
    )


def _first_rest(rest: np.ndarray, n: int, fs: float) -> slice:
    runs = rest_mod.intervals(rest)
    if runs:
        return slice(*runs[0])
    return slice(0, max(2, min(n, round(fs))))


def attitude_problem(
    record: ImuRecord,
    parameters: ParameterSet,
    *,
    rest: Bool[np.ndarray, " n"],
    gravity: Literal["rest", "gate"] = "rest",
    gravity_gate: float | None = None,
    g: float = STANDARD_GRAVITY,
    tilt_sigma0: float = math.radians(3.0),
    gyro_bias_sigma0: float = math.radians(0.5),
    vertical_bias_sigma0: float | None = None,
    accel_bias_sigma0: float = 0.005 * STANDARD_GRAVITY,
) -> BlockProblem:
    """The attitude block's likelihood on ``record`` (gyro rad/s, specific force m/s²).

    The initial attitude is levelled on the mean specific force over the first rest (the
    first second when there is none), heading 0 (the navigation x axis is defined by it, so
    ``heading_sigma0 = 0``); the prior σ of tilt, gyro biases and accelerometer biases are
    the arguments.  ``vertical_bias_sigma0`` (rad/s): the prior σ of the gyro-bias component
    along the vertical at the start (the up direction of the level specific force), instead
    of ``gyro_bias_sigma0`` (see :func:`vertical_bias_sigma`; give it when the initial
    bias is the rest mean).  Gravity enters as described in the module docstring; ``gravity="rest"``
    with no rest in the record falls back to the gate.  ``gravity_gate`` (m/s²): None gives
    no gate at the rests and 0.3 m/s² with ``gravity="gate"``.
    """
    if parameters.block != "attitude":
        raise ValueError("attitude_problem needs the attitude block's parameters")
    rest = np.asarray(rest, dtype=bool)
    if rest.shape != (record.n,):
        raise ValueError("the rest mask must have one entry per sample")
    if gravity not in ("rest", "gate"):
        raise ValueError(f"gravity must be 'rest' or 'gate', got {gravity!r}")
    used = gravity if (gravity == "gate" or rest.any()) else "gate"
    if gravity_gate is None:
        gravity_gate = math.inf if used == "rest" else 0.3
    accel = np.asarray(record.accel, dtype=float)
    accel_obs = np.where(rest[:, None], accel, np.nan) if used == "rest" else accel
    level = accel[_first_rest(rest, record.n, record.sample_rate)].mean(axis=0)
    q0 = att.level_quaternion(level)
    values = {p.name: p.value for p in parameters.parameters}
    kw = dict(
        tilt_sigma0=tilt_sigma0,
        heading_sigma0=0.0,
        gyro_bias_sigma0=gyro_bias_sigma0,
        accel_bias_sigma0=accel_bias_sigma0,
        g=g,
        gravity_gate=gravity_gate,
    )
    base = _attitude_base(
        q0,
        jnp.asarray(values.get("gyro_bias0", (0.0, 0.0, 0.0)), dtype=float),
        {k: jnp.asarray(v, dtype=float) for k, v in kw.items()},
        accel_bias=parameters.accel_bias,
    )
    if vertical_bias_sigma0 is not None:
        up = level / np.linalg.norm(level)
        block = gyro_bias_sigma0**2 * np.eye(3)
        block += (vertical_bias_sigma0**2 - gyro_bias_sigma0**2) * np.outer(up, up)
        base = base._replace(P0=base.P0.at[4:7, 4:7].set(jnp.asarray(block)))
    dynamics, measurements = cascade.attitude_models()
    near_g = np.abs(np.linalg.norm(accel, axis=1) - g) <= gravity_gate
    gravity_rows = (rest & near_g) if used == "rest" else near_g
    data = BlockData(
        t=jnp.asarray(record.t),
        inputs=jnp.asarray(record.gyro, dtype=float),
        observations=(jnp.asarray(accel_obs),),
        base=base,
        tuning=_tuning_arrays(parameters),
    )
    info = {
        "gravity": used,
        "gravity_gate": gravity_gate,
        "gravity_updates": int(gravity_rows.sum()),
        "rest_samples": int(rest.sum()),
        "samples": record.n,
        "states": 10 if parameters.accel_bias else 7,
        "vertical_bias_sigma0": vertical_bias_sigma0,
    }
    return BlockProblem(parameters, dynamics, measurements, data, info)


@partial(jax.jit, static_argnames=("spec",))
def _smoothed(u: Array, data: BlockData, spec: tuple) -> tuple[Array, ekf.FilterResult]:
    layout, dynamics, measurements = spec
    params = _params(u, data, layout)
    result = ekf.filter(
        dynamics, measurements, params, data.t, data.inputs, data.observations, store="full"
    )
    smoothed = ekf.smooth(dynamics, result)
    return smoothed.x, result._replace(P_prior=jnp.zeros(0), transition=None)


def smoothed_attitude(
    problem: BlockProblem, u: Float[Array, " k"]
) -> tuple[Float[Array, "n d"], ekf.FilterResult]:
    """RTS-smoothed attitude states at ``u`` and the forward run (its prior covariances and
    transition matrices dropped), for the translation block's inputs and for NIS."""
    if problem.parameters.block != "attitude":
        raise ValueError("smoothed_attitude needs the attitude block's problem")
    return _smoothed(jnp.asarray(u, dtype=float), problem.data, problem.spec)


@partial(jax.jit, static_argnames=("depth", "zupt"))
def _translation_base(position0, position_sigma0, kw, *, depth: bool, zupt: bool):
    return tr.translation_params(
        position0=position0,
        position_sigma0=position_sigma0,
        nis_gate=math.inf,
        depth=depth,
        zupt=zupt,
        **kw,
    )


def translation_problem(
    record: ImuRecord,
    parameters: ParameterSet,
    attitude_states: Float[Array, "n d"],
    *,
    rest: Bool[np.ndarray, " n"],
    g: float = STANDARD_GRAVITY,
    subtract_accel_bias: bool = True,
    velocity_sigma0: float = 0.01,
    accel_bias_sigma0: float | None = None,
) -> BlockProblem:
    """The translation block's likelihood, conditional on the attitude states (smoothed).

    Inputs: :func:`jaxins.cascade.translation_input` with the attitude block's accelerometer
    biases (10-state) removed from the specific force first (``subtract_accel_bias``), so
    the translation block's own bias states hold only the residual.  Initial position: depth
    from the first gauge sample with a loose prior σ (10 times the reference gauge σ), at
    rest (``velocity_sigma0``, m/s).  Depth updates where the gauge has a sample, ZUPTs at
    the rests (as :class:`tuning.parameters.ParameterSet` says: ``depth``/``zupt``).
    """
    if parameters.block != "translation":
        raise ValueError("translation_problem needs the translation block's parameters")
    rest = np.asarray(rest, dtype=bool)
    if parameters.depth and record.depth is None:
        raise ValueError("the record has no depth channel; tune the translation block without it")
    states = jnp.asarray(attitude_states)
    accel = jnp.asarray(record.accel, dtype=float)
    if subtract_accel_bias and states.shape[1] == 10:
        accel = accel - states[:, 7:10]
    inputs = cascade.translation_input(jnp.asarray(record.gyro), accel, states)
    values = {p.name: p.value for p in parameters.parameters}
    depth_ref = float(np.max(np.atleast_1d(values.get("depth_sigma", 1.6))))
    d0 = 0.0
    if record.depth is not None and np.isfinite(record.depth).any():
        d0 = float(record.depth[np.flatnonzero(np.isfinite(record.depth))[0]])
    kw = dict(velocity_sigma0=velocity_sigma0, g=g)
    if accel_bias_sigma0 is not None:
        kw["accel_bias_sigma0"] = accel_bias_sigma0
    base = _translation_base(
        jnp.array([0.0, 0.0, -d0]),
        jnp.asarray(10.0 * depth_ref),
        {k: jnp.asarray(v, dtype=float) for k, v in kw.items()},
        depth=parameters.depth,
        zupt=parameters.zupt,
    )
    dynamics, measurements = cascade.translation_models(
        depth=parameters.depth, zupt=parameters.zupt
    )
    observations = []
    if parameters.depth:
        observations.append(jnp.asarray(record.depth, dtype=float)[:, None])
    if parameters.zupt:
        observations.append(cascade.zero_velocity_observations(rest, dtype=accel.dtype))
    data = BlockData(
        t=jnp.asarray(record.t),
        inputs=inputs,
        observations=tuple(observations),
        base=base,
        tuning=_tuning_arrays(parameters),
    )
    info = {
        "depth_updates": 0 if record.depth is None else int(np.isfinite(record.depth).sum()),
        "zupt_updates": int(rest.sum()) if parameters.zupt else 0,
        "rest_samples": int(rest.sum()),
        "samples": record.n,
        "subtract_accel_bias": bool(subtract_accel_bias and states.shape[1] == 10),
    }
    return BlockProblem(parameters, dynamics, measurements, data, info)


# ------------------------------------------------------------------------------------------
# NIS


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


_MEASUREMENT_NAMES = {
    "GravityMeasurement": "gravity",
    "MagnetometerMeasurement": "magnetometer",
    "DepthMeasurement": "depth",
    "ZeroVelocityMeasurement": "zupt",
}


@partial(jax.jit, static_argnames=("spec",))
def _nis(u: Array, data: BlockData, spec: tuple):
    layout, dynamics, measurements = spec
    params = _params(u, data, layout)
    result = ekf.filter(
        dynamics,
        measurements,
        params,
        data.t,
        data.inputs,
        data.observations,
        store="marginal",
    )
    return tuple((info.nis, info.accepted) for info in result.measurements)


def nis_summary(
    problem: BlockProblem,
    u: Float[Array, " k"],
    *,
    probability: float = 0.99,
    filtered: ekf.FilterResult | None = None,
) -> list[NisSummary]:
    """NIS consistency of each of the block's measurement models at ``u``.

    ``filtered``: a forward run at ``u`` already made (e.g. by :func:`smoothed_attitude`),
    to save one.
    """
    if filtered is not None:
        per_model = [(i.nis, i.accepted) for i in filtered.measurements]
    else:
        per_model = _nis(jnp.asarray(u, dtype=float), problem.data, problem.spec)
    names = [
        _MEASUREMENT_NAMES.get(type(m).__name__, type(m).__name__) for m in problem.measurements
    ]
    out = []
    for name, (nis, accepted), z in zip(names, per_model, problem.data.observations, strict=True):
        nis = np.asarray(nis)
        accepted = np.asarray(accepted, dtype=bool)
        count = int(accepted.sum())
        dof = count * int(z.shape[1])
        mean = float(nis[accepted].sum() / dof) if dof else math.nan
        lo, hi = chi2_interval(dof, probability)
        out.append(NisSummary(name, count, dof, mean, lo, hi, probability))
    return out
