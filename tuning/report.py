"""The posterior report of a launch: how sure we are of the final tilt and the penetration.

:func:`posterior_report` chains four stages:

1. **The tuning optimum** (:func:`tuning.optimize.tune`, or a params file from
   ``jaxins tune``): the maximum a-posteriori noise levels of both blocks and their Laplace
   covariance.
2. **The posterior of the noise levels** of each block, both blocks at once, sampled with emcee
   (:func:`tuning.posterior.sample_posterior`): innovation log-likelihood of the block
   (:mod:`tuning.likelihood`) plus the documented priors of :mod:`tuning.parameters` — a
   Gaussian on the natural log of each level, centred on the Allan-variance value measured
   on the record's rests with σ = 0.25 for the white noises (``allan_prior_sd``), one
   decade (σ = ln 10) elsewhere.  The walkers start as draws from the Laplace
   approximation at the optimum.  The translation block is sampled conditionally on the
   attitude at the attitude block's optimum, as the open-loop cascade is tuned.
3. **The posterior predictive** of the quantities of interest: ``predictive`` retained
   samples of each block, one from each of as many cells of equal posterior mass
   (:func:`tuning.posterior.stratified_choice`), the blocks' paired at random, are pushed
   through the reconstruction
   (:func:`jaxins.reconstruct.reconstruct_core` with the RTS smoothers and
   :func:`jaxins.reconstruct.summarize_core`), each giving the final inclination, final
   depth and penetration with their filter σ; the equal-weight mixture of those Gaussians
   (:func:`tuning.posterior.mixture_intervals`) is the predictive distribution, so the
   spread from the uncertainty of Q and the spread from sensor noise both count.  The same
   mixture, time step by time step, gives the credible bands of the depth and inclination.
4. **Diagnostics**: acceptance fractions, integrated autocorrelation times, the chain's
   length in autocorrelation times and a warning when it is under 50.

Units: degrees for angles, metres for depths (positive down), seconds.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass, field
from functools import partial
from typing import TYPE_CHECKING, Any, NamedTuple

import jax
import jax.numpy as jnp
import numpy as np
from jax.scipy.special import ndtr

from jaxins import attitude as att
from jaxins import reconstruct as rc
from jaxins import translation as tr
from jaxins._aot import compiled
from jaxins.noise_levels import NoiseLevels, apply_noise_levels
from jaxins.record import ImuRecord
from tuning.likelihood import BlockProblem, with_parameters
from tuning.optimize import (
    BlockFit,
    FitOptions,
    TuneSettings,
    TuneSetup,
    translation_block,
    tune,
    tune_setup,
)
from tuning.parameters import ParameterSet
from tuning.params_file import MODEL_SETTINGS, ParamsFile
from tuning.posterior import (
    MIN_AUTOCORR_TIMES,
    Interval,
    PosteriorSamples,
    VectorizedLogProb,
    mixture_intervals,
    mixture_quantiles,
    ridged_covariance,
    sample_posterior,
    stratified_choice,
    walker_speedup,
)

if TYPE_CHECKING:
    from tuning.walker_by_walker import WalkerByWalker

__all__ = [
    "QUANTITIES",
    "BlockPosterior",
    "PosteriorReport",
    "Predictive",
    "ReportSettings",
    "chain_fraction",
    "posterior_report",
    "sample_blocks",
]

#: the quantities of interest, in the order of :attr:`Predictive.means`
QUANTITIES = ("final_inclination_deg", "final_depth_m", "penetration_m")

#: quantiles of the credible bands (95 % and 68 % central intervals and the median)
BAND_PROBABILITIES = (0.025, 0.16, 0.5, 0.84, 0.975)


@dataclass(frozen=True)
class ReportSettings:
    """Options of :func:`posterior_report`.

    Attributes:
        walkers: emcee walkers per block (at least twice the number of parameters).
        steps: the most steps per block; sampling stops once the chain is
            ``min_autocorr_times`` autocorrelation times long.
        min_autocorr_times: the chain length, in autocorrelation times, that ends sampling
            and below which the report warns.
        predictive: posterior samples pushed through the reconstruction.
        draws_per_sample: draws from each sample's Gaussian in the predictive mixture.
        seed: seeds the walkers' start, emcee and the predictive draws.
        workers: threads for the walkers and the predictive batches (default: the cores).
        hold_insensitive: hold at the optimum the levels the answers do not depend on
            (:func:`insensitive_levels`) instead of sampling them.
        tune: how the optimum and the likelihoods are set up; its ``model`` is the launch
            problem that is tuned, sampled and reconstructed (tolerance, long axis, ...).
    """

    walkers: int = 32
    steps: int = 2000
    min_autocorr_times: float = MIN_AUTOCORR_TIMES
    predictive: int = 48
    draws_per_sample: int = 200
    seed: int = 0
    workers: int | None = None
    hold_insensitive: bool = True
    tune: TuneSettings = field(default_factory=TuneSettings)

    def __post_init__(self) -> None:
        for name in ("walkers", "steps", "predictive", "draws_per_sample"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ValueError(f"{name} must be a positive whole number, got {value!r}")
        if not self.min_autocorr_times > 0:
            raise ValueError("min_autocorr_times must be positive")
        if self.tune.block != "both":
            raise ValueError("the report samples both blocks; tune settings must have block='both'")

    @property
    def reconstruct(self) -> rc.ReconstructSettings:
        """The launch problem's settings (``tune.model``)."""
        return self.tune.model


class BlockPosterior(NamedTuple):
    """One block's posterior.

    Attributes:
        block: ``"attitude"`` or ``"translation"``.
        parameters: the block's parameter set (which levels are free, their priors; its
            ``labels`` name the sampled coordinates, natural logs of the levels, SI units).
        center, covariance: the optimum and its Laplace covariance (the walkers' start).
        posterior: the emcee run.
        speedup: :func:`tuning.posterior.walker_speedup` on the ensemble.
        info: the likelihood's gating (updates used).
    """

    block: str
    parameters: ParameterSet
    center: np.ndarray
    covariance: np.ndarray
    posterior: PosteriorSamples
    speedup: dict[str, float]
    info: dict

    @property
    def labels(self) -> tuple[str, ...]:
        return self.parameters.labels

    def values(self) -> np.ndarray:
        """The retained samples as levels (``exp`` of the log coordinates), SI units."""
        return np.exp(self.posterior.samples)


class Predictive(NamedTuple):
    """The posterior predictive (see the module docstring).

    Attributes:
        draws: per block, the posterior samples pushed through the reconstruction ``(m, k)``
            (the sampled coordinates), one from each of ``m`` cells of equal posterior mass
            (:func:`tuning.posterior.stratified_choice`), the two blocks' paired at random.
        means, sigmas: per predictive sample, the smoother's value and 1σ of each of
            :data:`QUANTITIES` ``(m, 3)``.
        intervals: the mixture's median and 68 %/95 % intervals of each quantity (None
            where no sample gave a finite value), over the samples that did.
        pooled: per quantity, draws from its mixture ``(m_j · draws,)``.
        left_out: per quantity, the samples left out of its mixture because the
            reconstruction gave a non-finite value or σ for them.
        t: times of the bands, s from the record's first stamp.
        depth_band, inclination_band: the mixture's quantiles :data:`BAND_PROBABILITIES`
            at each time ``(5, len(t))``: depth (m, positive down) and inclination (deg).
    """

    draws: tuple[np.ndarray, ...]
    means: np.ndarray
    sigmas: np.ndarray
    intervals: list[Interval | None]
    pooled: list[np.ndarray]
    left_out: list[int]
    t: np.ndarray
    depth_band: np.ndarray
    inclination_band: np.ndarray


class PosteriorReport(NamedTuple):
    """What :func:`posterior_report` found.

    Attributes:
        intervals: per quantity of :data:`QUANTITIES`, its :class:`~tuning.posterior.Interval`
            (None where the reconstruction cannot estimate it, see ``notes``).
        p_inclination_over_tolerance: the predictive probability that the final inclination
            exceeds :attr:`tolerance_deg`.
        blocks: the two blocks' posteriors.
        predictive: the posterior predictive.
        reconstruction: the reconstruction at the optimum (events, trajectory).
        optimum: the levels at the optimum, per block (as in a params file, SI units).
        source: where the optimum came from (``"tuned"`` or the params file's path).
        warnings: why the result is not :attr:`trustworthy`, one sentence each.
        timing: seconds per stage.
        settings: the settings used.
        held: per block, the levels held at the optimum (:func:`insensitive_levels`), SI.
        tuning_notes: :func:`starts_check`'s notes.
    """

    intervals: dict[str, Interval | None]
    p_inclination_over_tolerance: float | None
    blocks: dict[str, BlockPosterior]
    predictive: Predictive
    reconstruction: rc.Reconstruction
    optimum: dict[str, dict[str, float | list[float]]]
    source: str
    warnings: tuple[str, ...]
    timing: dict[str, float]
    settings: ReportSettings
    held: dict[str, dict[str, float | list[float]]] | None = None
    tuning_notes: tuple[str, ...] = ()

    @property
    def tolerance_deg(self) -> float:
        """The verticality tolerance, deg."""
        return self.settings.reconstruct.tolerance_deg

    @property
    def trustworthy(self) -> bool:
        """Every chain is long enough and mixes, no predictive sample failed, and no
        tuning start reached an optimum the chains did not sample (:func:`starts_check`)."""
        return not self.warnings

    @property
    def notes(self) -> tuple[str, ...]:
        """Quantities the reconstruction could not estimate, and why, and what the tuning's
        starts found where they stopped apart inside the sampled posterior."""
        return self.reconstruction.notes + self.tuning_notes

    def to_json(self) -> dict[str, Any]:
        """The ``--json`` output: the intervals, the probability over the tolerance and the
        diagnostics."""
        out: dict[str, Any] = {}
        for key in QUANTITIES:
            interval = self.intervals[key]
            out[key] = None if interval is None else interval._asdict()
        out["p_inclination_over_tolerance"] = self.p_inclination_over_tolerance
        out["tolerance_deg"] = self.tolerance_deg
        out["trustworthy"] = self.trustworthy
        out["warnings"] = list(self.warnings)
        out["notes"] = list(self.notes)
        out["diagnostics"] = {
            name: {
                "labels": list(b.labels),
                "walkers": int(b.posterior.chain.shape[1]),
                "steps": int(b.posterior.chain.shape[0]),
                "proposal": b.posterior.proposal,
                "adaptation_steps": int(b.posterior.adaptation_steps),
                "acceptance_fraction": float(b.posterior.acceptance.mean()),
                "autocorr_time_steps": dict(
                    zip(b.labels, map(float, b.posterior.autocorr_time), strict=True)
                ),
                "chain_in_autocorr_times": float(b.posterior.chain_in_tau),
                "retained_samples": int(b.posterior.samples.shape[0]),
                "seconds": float(b.posterior.seconds),
                "vectorized_speedup": float(b.speedup["speedup"]),
                "vectorized_speedup_one_thread": float(b.speedup["speedup_one_thread"]),
                "walker_by_walker_process": b.speedup["walker_by_walker_process"],
                "vectorized_max_abs_difference": float(b.speedup["max_abs_difference"]),
            }
            for name, b in self.blocks.items()
        }
        out["optimum"] = self.optimum
        out["held_at_optimum"] = self.held or {}
        out["source"] = self.source
        out["timing_s"] = self.timing
        return out


# ------------------------------------------------------------------------------------------
# the optimum


def _settings_from_params(params: ParamsFile, base: TuneSettings) -> TuneSettings:
    """The tune settings a params file was written with (its ``meta``), over ``base``: the
    free and per-axis levels, their priors, the start and the launch problem's settings."""
    meta = params.meta
    s = meta.get("settings", {}) if isinstance(meta.get("settings"), dict) else {}
    free: dict[str, tuple[str, ...]] = {}
    per_axis: dict[str, tuple[str, ...]] = {}
    for block, labels in (meta.get("free") or {}).items():
        names = []
        for label in labels:
            name = label.split("[")[0]
            if name not in names:
                names.append(name)
            if "[" in label and name not in per_axis.get(block, ()):
                per_axis[block] = (*per_axis.get(block, ()), name)
        free[block] = tuple(names)
    prior_sd: dict[str, dict[str, float]] = {}
    for block, sds in (meta.get("prior_sd") or {}).items():
        prior_sd[block] = {label.split("[")[0]: float(sd) for label, sd in sds.items() if sd}
    replace: dict[str, Any] = {
        "free": free or base.free,
        "per_axis": per_axis or base.per_axis,
        "prior_sd": prior_sd or base.prior_sd,
    }
    for key in ("start", "allan_prior_sd"):
        if key in s:
            replace[key] = s[key]
    model = {k: v for k, v in (s.get("model") or {}).items() if k in MODEL_SETTINGS}
    options = s.get("model_options") or {}
    replace["model"] = dataclasses.replace(
        base.model,
        **model,
        attitude={**dict(options.get("attitude") or {}), **base.model.attitude},
        translation={**dict(options.get("translation") or {}), **base.model.translation},
    )
    return dataclasses.replace(base, **replace)


def _center_from_params(parameters: ParameterSet, params: ParamsFile, block: str) -> np.ndarray:
    """``u`` at the params file's levels."""
    values = params.levels[block]
    for p in parameters.free:
        if p.name not in values:
            raise ValueError(f"the params file has no {block} value of {p.name}")
    return parameters.coordinates(values)


def _start_covariance(problem: BlockProblem, params: ParamsFile, block: str) -> np.ndarray:
    """The walkers' start from the params file's standard errors of the logs (diagonal; 0.1
    where the file has none)."""
    stderr = ((params.meta.get("stderr_log") or {}).get(block)) or {}
    sd = [float(stderr.get(label) or 0.1) for label in problem.parameters.labels]
    return np.diag(np.square(sd))


# ------------------------------------------------------------------------------------------
# the predictive


@partial(jax.jit, static_argnames=("layouts", "smoothed", "subtract", "long_axis"))
def _predict_one(u_a, u_t, fixed, prep_params, inputs, summary_args, **static):
    """The reconstruction at one posterior sample (the blocks' coordinates ``u_a``, ``u_t``):
    its answers and their σ, the depth and inclination series with theirs (deg), and the
    :class:`~jaxins.reconstruct.CoreResult` and summary."""
    layout_a, layout_t = static["layouts"]
    attitude, translation = prep_params
    levels = NoiseLevels(layout_a.levels(u_a, fixed[0]), layout_t.levels(u_t, fixed[1]))
    pa, pt = apply_noise_levels(attitude, translation, levels)
    core = rc.reconstruct_core(
        pa, pt, inputs, smoothed=static["smoothed"], subtract_bias=static["subtract"]
    )
    summary = rc.summarize_core(core, inputs, *summary_args, long_axis=static["long_axis"])
    q = att.ATTITUDE_STATE.quaternion
    _, incl, incl_s, _ = rc.attitude_track(
        core.attitude_x[:, q], core.attitude_rotation_P, long_axis=static["long_axis"]
    )
    scalars = jnp.stack([summary[k] for k in QUANTITIES])
    sigmas = jnp.stack([summary[k + "_sigma"] for k in QUANTITIES])
    z = tr.TRANSLATION_STATE.depth
    depth = -core.translation_x[:, z]
    depth_s = jnp.sqrt(core.translation_variance[:, z])
    deg = 180.0 / math.pi
    return scalars, sigmas, depth, depth_s, incl * deg, incl_s * deg, core, summary


def _push_program(prep: rc.Prepared, parameters: Sequence[ParameterSet]):
    """:func:`_predict_one` compiled for ``parameters`` and the problem ``prep`` (its
    arguments other than the sample, and the executable), once per process.

    One sample a call, rows spread over a thread per core: under ``jax.vmap`` a batch of 8
    ran at the same CPU time per sample (157 against 159 ms on the bundled launch, compiled
    for the walker axis), but its trace took 2 to 3 s more (the batching of every scan) and
    a batch padded the screen's 11 samples to 16 and the optimum's one to 8."""
    s = prep.settings
    fixed = tuple({k: jnp.asarray(v) for k, v in p.fixed_values().items()} for p in parameters)
    static = {
        "layouts": tuple(p.layout() for p in parameters),
        "smoothed": s.smoothed,
        "subtract": s.subtract_accel_bias and s.accel_bias_states,
        "long_axis": s.long_axis,
    }
    args = (fixed, (prep.attitude, prep.translation), prep.inputs, prep.summary_args())
    row = tuple(jnp.zeros(p.size) for p in parameters)
    return args, compiled(_predict_one, row + args, static)


def _push(
    prep: rc.Prepared,
    parameters: Sequence[ParameterSet],
    rows: Sequence[np.ndarray],
    settings: ReportSettings,
    progress: Callable[[int], None] | None = None,
) -> list[np.ndarray]:
    """The reconstruction's answers at each row of ``rows`` (the two blocks' coordinates
    ``u``, ``(m, k)`` each, over ``parameters``): the :func:`_predict_one` outputs stacked
    (not the cores), one sample a call on a thread per core, one compilation.
    ``progress`` gets the samples done."""
    args, program = _push_program(prep, parameters)
    m = rows[0].shape[0]
    workers = max(1, settings.workers or os.cpu_count() or 1)

    def run(i):
        out = program(jnp.asarray(rows[0][i]), jnp.asarray(rows[1][i]), *args)[:6]
        return [np.asarray(o) for o in out]

    parts = []
    with ThreadPoolExecutor(workers) as pool:
        for part in pool.map(run, range(m)):
            parts.append(part)
            if progress is not None:
                progress(len(parts))
    return [np.stack([p[j] for p in parts]) for j in range(len(parts[0]))]


def optimum_reconstruction(
    record: ImuRecord,
    settings: rc.ReconstructSettings,
    parameters: Sequence[ParameterSet],
    rows: Sequence[np.ndarray],
) -> rc.Reconstruction:
    """What :func:`jaxins.reconstruct.reconstruct` gives for ``record`` with ``settings``
    (the optimum's levels), through the predictive's compiled program instead of compiling
    the filters and smoothers a second time: the launch problem is built with ``settings``,
    and the levels ``rows`` (per block, its coordinates over ``parameters``, the
    predictive's sets) are applied to it, as to every posterior sample."""
    clock = time.perf_counter()
    prep = rc.prepare(record, settings)
    rc.check_memory(prep)
    timing = {"events": time.perf_counter() - clock}
    clock = time.perf_counter()
    args, program = _push_program(prep, parameters)
    out = program(*(jnp.asarray(r, dtype=float) for r in rows), *args)
    core, summary = jax.tree.map(np.asarray, (out[6], out[7]))
    timing["run"] = time.perf_counter() - clock
    return rc.reconstruction_from(prep, core, summary, timing)


#: :func:`insensitive_levels` holds a level where, over its optimum ± ``HOLD_SPREAD``
#: standard errors, no answer's value nor its σ moves by ``HOLD_FRACTION`` of that σ
HOLD_SPREAD = 2.0
HOLD_FRACTION = 0.01


def insensitive_levels(
    prep: rc.Prepared,
    problems: Mapping[str, BlockProblem],
    centers: Mapping[str, np.ndarray],
    covariances: Mapping[str, np.ndarray],
    settings: ReportSettings,
) -> dict[str, tuple[str, ...]]:
    """Per block, the free (tied) levels that the answers of :data:`QUANTITIES` do not
    depend on: moved to their optimum ± :data:`HOLD_SPREAD` standard errors (Laplace), one
    at a time, each answer's value and σ move by less than :data:`HOLD_FRACTION` of its σ.
    Sampling such a level only costs chain length: on the bundled launch the ZUPT σ, bound
    by the data above and only by its prior below (a long tail that kept its chain at τ of
    6 to 9 steps), moves the final depth and the penetration by 0.2 mm against σ of 65 and
    82 mm over its whole posterior (e^-14.4 to e^-9.3 m/s).  A per-axis level is kept."""
    names = ("attitude", "translation")
    sets = [problems[n].parameters for n in names]
    moves: list[tuple[str, str]] = []
    rows = [[np.asarray(centers[n], dtype=float)] for n in names]
    for b, name in enumerate(names):
        for j, label in enumerate(sets[b].labels):
            if "[" in label:
                continue
            step = HOLD_SPREAD * math.sqrt(max(float(covariances[name][j, j]), 0.0))
            for sign in (-1.0, 1.0):
                moved = [r[0].copy() for r in rows]
                moved[b][j] += sign * step
                for k in range(2):
                    rows[k].append(moved[k])
            moves.append((name, label))
    if not moves:
        return {n: () for n in names}
    means, sigmas = _push(prep, sets, [np.stack(r) for r in rows], settings)[:2]
    base_mean, base_sigma = means[0], sigmas[0]
    known = np.isfinite(base_mean) & np.isfinite(base_sigma) & (base_sigma > 0)
    held: dict[str, list[str]] = {n: [] for n in names}
    for i, (name, label) in enumerate(moves):
        pair = slice(1 + 2 * i, 3 + 2 * i)
        shift = np.abs(means[pair] - base_mean) / np.where(known, base_sigma, 1.0)
        widen = np.abs(sigmas[pair] - base_sigma) / np.where(known, base_sigma, 1.0)
        change = np.maximum(shift, widen)[:, known]
        if known.any() and np.all(np.isfinite(change)) and change.max() < HOLD_FRACTION:
            held[name].append(label)
    return {n: tuple(v) for n, v in held.items()}


def _predictive(
    prep: rc.Prepared,
    blocks: Mapping[str, BlockPosterior],
    settings: ReportSettings,
    progress: Callable[[float, str], None],
    screened: Mapping[str, tuple[BlockProblem, np.ndarray, list[int]]] | None = None,
) -> Predictive:
    """The posterior predictive.  ``screened``: per block whose levels were held, the problem
    before holding, its optimum and the sampled coordinates' places in it: the samples are
    pushed in its set (the held coordinates at the optimum), so that the screen's
    compilation of :func:`_predict_one` serves here too."""
    rng = np.random.default_rng(settings.seed + 17)
    m = settings.predictive
    sets, picks, pushed = [], [], []
    for name in ("attitude", "translation"):
        samples = blocks[name].posterior.samples
        # stratified in each block's levels; the blocks' picks paired at random
        pick = samples[rng.permutation(stratified_choice(samples, m, rng))]
        pushed.append(pick)
        if screened and name in screened:
            free, center, keep = screened[name]
            rows = np.repeat(np.asarray(center, dtype=float)[None], m, axis=0)
            rows[:, keep] = pick
            sets.append(free.parameters)
            picks.append(rows)
        else:
            sets.append(blocks[name].parameters)
            picks.append(pick)
    means, sigmas, depth, depth_s, incl, incl_s = _push(
        prep, sets, picks, settings, lambda done: progress(done / m, f"{done} of {m} samples")
    )
    intervals: list[Interval | None] = []
    pooled: list[np.ndarray] = []
    left_out: list[int] = []
    for j in range(len(QUANTITIES)):
        ok = np.isfinite(means[:, j]) & np.isfinite(sigmas[:, j])
        left_out.append(int(m - ok.sum()))
        if not ok.any():
            intervals.append(None)
            pooled.append(np.zeros(0))
            continue
        (interval,), draws = mixture_intervals(
            means[ok, j : j + 1],
            sigmas[ok, j : j + 1],
            draws_per_sample=settings.draws_per_sample,
            seed=settings.seed,
        )
        intervals.append(interval)
        pooled.append(draws[:, 0])
    t = np.asarray(prep.inputs.t) - float(prep.inputs.t[0])
    stride = max(1, t.shape[0] // 2000)
    probs = jnp.asarray(BAND_PROBABILITIES)

    def band(values: np.ndarray, sigmas: np.ndarray) -> np.ndarray:
        v, e = values[:, ::stride], sigmas[:, ::stride]
        rows = np.all(np.isfinite(v) & np.isfinite(e), axis=1)  # whole series only
        if not rows.any():
            return np.full((len(BAND_PROBABILITIES), v.shape[1]), np.nan)
        return np.asarray(
            mixture_quantiles(jnp.asarray(v[rows]), jnp.asarray(e[rows] + 1e-12), probs)
        )

    # the two bands at once (each is one core's work for a second)
    with ThreadPoolExecutor(2) as pool:
        bands = list(pool.map(band, (depth, incl), (depth_s, incl_s)))
    return Predictive(
        tuple(pushed), means, sigmas, intervals, pooled, left_out, t[::stride], *bands
    )


# ------------------------------------------------------------------------------------------
# the report


def chain_evaluator(
    problem: BlockProblem,
    settings: ReportSettings,
    *,
    subspace: tuple[np.ndarray, Sequence[int]] | None = None,
) -> VectorizedLogProb:
    """The chain's log posterior of ``problem`` (:attr:`BlockProblem.log_posterior_fn`), over
    the coordinates ``keep`` of ``base`` (the others held) where ``subspace = (base, keep)``
    is given.  Its programs depend only on the problem's layout and shapes, so
    :func:`posterior_report` compiles them beside the tuning, before the screening decides
    which levels are held."""
    return VectorizedLogProb(
        problem.log_posterior_fn, (problem.data,), workers=settings.workers, subspace=subspace
    )


def _compile_chains_ahead(
    setup: TuneSetup, settings: ReportSettings, *, singles: bool = True
) -> None:
    """Compile both blocks' chain programs (batched, and walker by walker with
    ``singles``) for the tuning's layouts, the translation block's on the attitude's
    reference levels (its data's shapes do not depend on them)."""
    problem_t, _ = translation_block(setup, setup.attitude.parameters.reference)
    problems = (setup.attitude, problem_t)
    evaluators = [chain_evaluator(problem, settings) for problem in problems]
    try:
        # the batched programs first: the chains need them from their first step, the
        # walker-by-walker ones only at the end (the speed-up's timing)
        for single in (False, True) if singles else (False,):
            for problem, evaluate in zip(problems, evaluators, strict=True):
                evaluate.compile(problem.parameters.reference, single=single)
    finally:
        for evaluate in evaluators:
            evaluate.close()


def sample_blocks(
    problems: Mapping[str, BlockProblem],
    centers: Mapping[str, np.ndarray],
    covariances: Mapping[str, np.ndarray],
    settings: ReportSettings,
    progress: Callable[[str, float, str], None] | None = None,
    finished: Callable[[str, PosteriorSamples], None] | None = None,
    subspaces: Mapping[str, tuple[BlockProblem, np.ndarray, Sequence[int]]] | None = None,
    walker_by_walker: WalkerByWalker | None = None,
) -> dict[str, BlockPosterior]:
    """Sample each block's log posterior with emcee (:func:`tuning.posterior.sample_posterior`),
    the walkers drawn from ``N(center, covariance)``, all blocks at once on their own threads
    (each block's walkers are cut into chunks over ``settings.workers`` threads of its own;
    a block's half-ensemble is one chunk, so two blocks keep two cores busy where one alone
    would leave one idle).  Once every chain has ended, each block's vectorised
    log-probability is timed on a whole ensemble (the batch the frozen Student-t proposes)
    against walker-by-walker calls on a quarter of it, scaled to the whole.  ``progress``
    gets the block's name, the fraction done by its stopping rule (:func:`chain_fraction`)
    and a detail; ``finished`` the block's name and chain as each chain ends.
    ``subspaces``, per block whose ``problems`` entry holds some levels: the problem with
    them free, its optimum and the coordinates sampled, whose program then runs
    (:func:`chain_evaluator`).  ``walker_by_walker``: where the walker-by-walker calls are
    compiled and timed, for a process compiled for the walker axis (default: here)."""
    evaluators = {}
    for name, problem in problems.items():
        if subspaces and name in subspaces:
            free, base, keep = subspaces[name]
            evaluators[name] = chain_evaluator(free, settings, subspace=(base, keep))
        else:
            evaluators[name] = chain_evaluator(problem, settings)

    singles = []

    def chain(name: str) -> PosteriorSamples:
        tell = None if progress is None else partial(progress, name)
        evaluators[name].compile(centers[name])
        # the walker-by-walker function, timed below, compiles beside the chains (traced
        # after their programs: jaxins._aot traces one program at a time)
        if walker_by_walker is None:
            singles.append(pool.submit(evaluators[name].one, centers[name]))
        else:
            walker_by_walker.prepare(name, evaluators[name], centers[name])
        samples = sample_posterior(
            evaluators[name],
            centers[name],
            covariances[name],
            walkers=settings.walkers,
            steps=settings.steps,
            min_autocorr_times=settings.min_autocorr_times,
            seed=settings.seed,
            progress=None if tell is None else partial(_chain_progress, tell, settings),
        )
        if finished is not None:
            finished(name, samples)
        return samples

    try:
        with ThreadPoolExecutor(2 * len(problems)) as pool:
            chains = dict(zip(problems, pool.map(chain, problems), strict=True))
            for single in singles:
                single.result()
        rng = np.random.default_rng(settings.seed + 1)
        blocks = {}
        for name, problem in problems.items():
            L = np.linalg.cholesky(covariances[name])
            center = np.asarray(centers[name], dtype=float)
            probe = center + rng.standard_normal((settings.walkers, center.size)) @ L.T
            blocks[name] = BlockPosterior(
                block=name,
                parameters=problem.parameters,
                center=center,
                covariance=np.asarray(covariances[name], dtype=float),
                posterior=chains[name],
                speedup=walker_speedup(
                    evaluators[name],
                    probe,
                    repeat=2,
                    looped=settings.walkers // 4,
                    walker_by_walker=None
                    if walker_by_walker is None
                    else partial(walker_by_walker.calls, name),
                ),
                info=problem.info,
            )
    finally:
        for evaluate in evaluators.values():
            evaluate.close()
    return blocks


def chain_fraction(done: int, steps: int, tau: float, min_autocorr_times: float) -> float:
    """How far a chain is towards its end: the larger of its length against the most steps
    and its length in autocorrelation times against the length that stops it; 0 before the
    first estimate of τ (its length against the most steps alone would promise a time left
    tens of times too long)."""
    if not (math.isfinite(tau) and tau > 0):
        return 0.0
    return min(1.0, max(done / steps, done / (min_autocorr_times * tau)))


def _chain_progress(
    progress: Callable[[float, str], None],
    settings: ReportSettings,
    done: int,
    steps: int,
    tau: float,
) -> None:
    fraction = chain_fraction(done, steps, tau, settings.min_autocorr_times)
    known = math.isfinite(tau) and tau > 0
    length = (
        f"{done / tau:.0f} of {settings.min_autocorr_times:.0f} τ" if known else "τ not yet known"
    )
    progress(fraction, f"{done} steps, {length}")


def _covariance(cov: np.ndarray, k: int) -> np.ndarray:
    """The Laplace covariance as the walkers' start: symmetrised, its eigenvalues floored at
    1e-8 (only the start's spread; the posterior is not touched)."""
    cov = np.asarray(cov, dtype=float).reshape(k, k)
    cov = 0.5 * (cov + cov.T)
    w, V = np.linalg.eigh(cov)
    w = np.clip(w, 1e-8, None)
    return (V * w) @ V.T


#: a tuning start's optimum counts as a mode the chain missed where it lies farther than
#: this from the chain's samples (Mahalanobis distance from their mean, their covariance)...
UNSAMPLED_DISTANCE = 3.0
#: ... and its log posterior is within this of the best one (a mode lower by more holds
#: under e^-5, 0.7 %, of the best one's mass unless it is far wider)
MODE_DROP = 5.0


def _mahalanobis(L: np.ndarray, x: np.ndarray) -> float:
    """``√(xᵀ C⁻¹ x)`` for ``C = L Lᵀ`` (a solve with ``L``, no inverse)."""
    z = np.linalg.solve(L, x)
    return float(np.sqrt(z @ z))


def starts_check(
    fits: Mapping[str, BlockFit],
    blocks: Mapping[str, BlockPosterior],
    kept: Mapping[str, Sequence[int]] | None = None,
    *,
    agree_tol: float = FitOptions.agree_tol,
) -> tuple[list[str], list[str]]:
    """Warnings and notes on the tuning's starts (the reference levels x1, x3, x1/3) that
    stopped at different points (:attr:`tuning.optimize.BlockFit.agree` false).

    The chains start at the best optimum, and their proposals (a Student-t fitted to the
    walkers, or the ensemble's Gaussian and differential moves) reach wherever the sampled
    posterior has its mass, but not a second mode well outside it.  So a start's optimum
    farther than :data:`UNSAMPLED_DISTANCE` from the block's samples (in the coordinates
    sampled, ``kept`` per block where levels are held), with a log posterior within
    :data:`MODE_DROP` of the best, is a warning (the intervals may leave a mode out); starts
    that stopped apart but inside the sampled posterior (a flat direction, where the
    optimiser's gradient test stops on the shoulder) get a note; ``agree_tol``: the fit's
    own agreement tolerance (:attr:`tuning.optimize.FitOptions.agree_tol`).
    """
    warnings, notes = [], []
    for name, fit in fits.items():
        if fit is None or fit.agree or name not in blocks:
            continue
        samples = np.asarray(blocks[name].posterior.samples, dtype=float)
        keep = list(kept[name]) if kept and name in kept else list(range(fit.u.size))
        mean = samples.mean(axis=0)
        L = np.linalg.cholesky(ridged_covariance(np.cov(samples, rowvar=False)))
        lps = [st.log_posterior for st in fit.starts]
        best = max(lps)
        at = [np.asarray(st.u, dtype=float)[keep] for st in fit.starts]
        top = at[lps.index(best)]
        near, minor = [], []
        for u, lp in zip(at, lps, strict=True):
            d, drop = _mahalanobis(L, u - mean), best - lp
            where = f"log posterior {lp:.1f} against the best {best:.1f}"
            if d <= UNSAMPLED_DISTANCE:
                # apart from the best one by more than the fit's own agreement tolerance
                if _mahalanobis(L, u - top) > agree_tol:
                    near.append(d)
            elif drop < MODE_DROP:
                warnings.append(
                    f"{name} block: a tuning start reached another optimum ({where}) {d:.1f} "
                    "standard deviations from the sampled posterior, which the chain did not "
                    "reach: the posterior may have a second mode that the intervals leave out"
                )
            else:
                minor.append(f"{where}, {d:.1f} standard deviations away")
        if near:
            notes.append(
                f"{name} block: {len(near)} of the tuning's {len(fit.starts)} starts stopped "
                f"away from the best one but within {max(near):.1f} standard deviations of "
                "the sampled posterior: a flat direction of one mode, which the chain sampled"
            )
        notes.extend(
            f"{name} block: a tuning start stopped at a minor optimum ({m}): a density "
            f"below e^-{MODE_DROP:g} of the best one's, too little mass to move the intervals "
            "unless that mode is far wider"
            for m in minor
        )
    return warnings, notes


def posterior_report(
    record: ImuRecord,
    settings: ReportSettings | None = None,
    *,
    params: ParamsFile | None = None,
    params_source: str | None = None,
    say: Callable[[str, str], None] | None = None,
    progress: Callable[[float, str], None] | None = None,
    log: Callable[[str], None] | None = None,
    walker_by_walker: WalkerByWalker | None = None,
) -> PosteriorReport:
    """The posterior report of ``record`` (see the module docstring).

    Args:
        record: the launch record (canonical units).
        settings: the options.
        params: a params file (``jaxins tune --out``): its levels are the optimum and its
            standard errors the walkers' spread; without it the record is tuned first.
        params_source: the params file's path, for the report.
        say: called before each stage with its name (``tuning``, ``chains``,
            ``predictive``) and one sentence.
        progress: called as the current stage advances with the fraction done (by its
            stopping rule) and a short detail.
        log: called with one line as each block's chain ends (both blocks' chains run at
            once, in the stage ``chains``).
        walker_by_walker: where the speed-up's walker-by-walker calls are compiled and
            timed (:class:`tuning.walker_by_walker.WalkerByWalker`, for a process compiled
            for the walker axis); default: in this process.
    """
    # a side thread compiles what the later stages run while the earlier ones run
    with ThreadPoolExecutor(1) as side:
        return _posterior_report(
            record,
            ReportSettings() if settings is None else settings,
            params,
            params_source,
            say or (lambda _stage, _m: None),
            progress or (lambda _f, _d: None),
            log or (lambda _m: None),
            side,
            walker_by_walker,
        )


def _posterior_report(
    record: ImuRecord,
    s: ReportSettings,
    params: ParamsFile | None,
    params_source: str | None,
    tell: Callable[[str, str], None],
    advance: Callable[[float, str], None],
    log: Callable[[str], None],
    side: ThreadPoolExecutor,
    walker_by_walker: WalkerByWalker | None,
) -> PosteriorReport:
    timing: dict[str, float] = {}
    clock = time.perf_counter()
    ahead = chains_ahead = None
    if params is None:
        tell("tuning", "tuning the noise levels of both blocks (the posterior's starting point)")
        setup = tune_setup(record, s.tune)
        # the predictive's program (it also screens the levels below), then the chains'
        # programs: they depend only on the problem's layouts and shapes, and compile
        # beside the fits, which leave a core idle once their starts have converged but one
        if setup.translation is not None:
            full = (setup.attitude.parameters, setup.translation)
            ahead = side.submit(_push_program, setup.prepared, full)
            chains_ahead = side.submit(
                _compile_chains_ahead, setup, s, singles=walker_by_walker is None
            )
        tuned = tune(record, s.tune, setup=setup)
        if ahead is not None:
            ahead.result()
        fits = {"attitude": tuned.attitude, "translation": tuned.translation}
        problems = dict(tuned.problems)
        prep = tuned.prepared
        centers = {k: np.asarray(f.u) for k, f in fits.items()}
        covs = {k: _covariance(f.covariance, f.u.size) for k, f in fits.items()}
        source = "tuned"
    else:
        tell("tuning", "setting up the likelihoods at the params file's levels")
        tune_settings = _settings_from_params(params, s.tune)
        setup = tune_setup(record, tune_settings)
        prep = setup.prepared
        if setup.translation is None:
            raise ValueError("the record gives the translation block nothing to sample")
        problems = {"attitude": setup.attitude}
        centers = {"attitude": _center_from_params(setup.attitude.parameters, params, "attitude")}
        problems["translation"], _ = translation_block(setup, centers["attitude"])
        centers["translation"] = _center_from_params(setup.translation, params, "translation")
        covs = {k: _start_covariance(problems[k], params, k) for k in problems}
        s = dataclasses.replace(s, tune=tune_settings)
        source = params_source or "params file"
        fits = {}
    held: dict[str, dict[str, float | list[float]]] = {}
    # per block with levels held: the problem with them free, its optimum, the sampled places
    screened: dict[str, tuple[BlockProblem, np.ndarray, list[int]]] = {}
    if s.hold_insensitive:
        for name, labels in insensitive_levels(prep, problems, centers, covs, s).items():
            p = problems[name].parameters
            keep = [j for j, label in enumerate(p.labels) if label not in labels]
            if not labels or not keep:  # a block keeps at least one sampled level
                continue
            values = p.file_values(centers[name])
            held[name] = {label: values[label] for label in labels}
            screened[name] = (problems[name], np.asarray(centers[name]), keep)
            problems[name] = with_parameters(problems[name], p.held(centers[name], labels))
            centers[name] = np.asarray(centers[name])[keep]
            covs[name] = np.asarray(covs[name])[np.ix_(keep, keep)]
    timing["optimum"] = time.perf_counter() - clock
    for name, problem in problems.items():
        if 2 * problem.parameters.size > s.walkers:
            raise ValueError(
                f"the {name} block has {problem.parameters.size} free levels: give at least "
                f"{2 * problem.parameters.size} walkers"
            )

    names = ("attitude", "translation")
    optimum = {n: problems[n].parameters.file_values(centers[n]) for n in names}
    rs = dataclasses.replace(
        s.reconstruct,
        attitude={**s.reconstruct.attitude, **optimum["attitude"]},
        translation={**s.reconstruct.translation, **optimum["translation"]},
    )
    tell(
        "chains",
        f"sampling both blocks' noise levels at once ({s.walkers} walkers each) and "
        "reconstructing the launch at the optimum",
    )
    clock = time.perf_counter()
    done: dict[str, tuple[float, str]] = {}

    def chain_progress(name: str, fraction: float, detail: str) -> None:
        done[name] = (fraction, detail)
        advance(
            min(done.get(n, (0.0, ""))[0] for n in names),
            "; ".join(f"{n} {done[n][1]}" for n in names if n in done),
        )

    def chain_done(name: str, chain: PosteriorSamples) -> None:
        log(
            f"{name} chain done in {chain.seconds:.0f} s: {chain.chain.shape[0]} steps, "
            f"{chain.chain_in_tau:.0f} autocorrelation times"
        )

    # the predictive's parameter sets (a held level's full set) and the optimum in them
    sets = [(screened[n][0] if n in screened else problems[n]).parameters for n in names]
    rows = [screened[n][1] if n in screened else np.asarray(centers[n]) for n in names]
    with ThreadPoolExecutor(1) as beside:
        # the reconstruction needs only the optimum: it runs beside the chains (on a thread
        # of its own: the side thread may still be compiling the walker-by-walker programs)
        reconstructed = beside.submit(optimum_reconstruction, record, rs, sets, rows)
        blocks = sample_blocks(
            problems, centers, covs, s, chain_progress, chain_done, screened, walker_by_walker
        )
        recon = reconstructed.result()
    if chains_ahead is not None:
        chains_ahead.result()
    timing["chains"] = time.perf_counter() - clock
    for name in names:
        timing[f"sample_{name}"] = blocks[name].posterior.seconds

    clock = time.perf_counter()
    tell(
        "predictive",
        f"pushing {s.predictive} posterior samples through the filters and smoothers",
    )
    # the same launch problem as the likelihoods sampled (only the levels differ)
    predictive = _predictive(prep, blocks, s, advance, screened)
    timing["predictive"] = time.perf_counter() - clock

    intervals: dict[str, Interval | None] = {}
    kept = {name: screened[name][2] for name in screened}
    warnings, tuning_notes = starts_check(fits, blocks, kept, agree_tol=s.tune.fit.agree_tol)
    warnings += [f"{name} block: {w}" for name, b in blocks.items() for w in b.posterior.warnings]
    for j, key in enumerate(QUANTITIES):
        # what the reconstruction cannot estimate (no impact, ...) has a note already
        known = recon.values.get(key) is not None
        intervals[key] = predictive.intervals[j] if known else None
        if known and predictive.left_out[j]:
            warnings.append(
                f"{predictive.left_out[j]} of {s.predictive} posterior samples gave a "
                f"non-finite {key} and were left out of its interval"
            )
    tol = rs.tolerance_deg
    p_over = None
    if intervals["final_inclination_deg"] is not None:
        ok = np.isfinite(predictive.means[:, 0]) & np.isfinite(predictive.sigmas[:, 0])
        mu, sd = predictive.means[ok, 0], np.maximum(predictive.sigmas[ok, 0], 1e-12)
        p_over = float(np.mean(1.0 - np.asarray(ndtr((tol - mu) / sd))))
    return PosteriorReport(
        intervals=intervals,
        p_inclination_over_tolerance=p_over,
        blocks=blocks,
        predictive=predictive,
        reconstruction=recon,
        optimum=optimum,
        source=source,
        warnings=tuple(warnings),
        timing=timing,
        settings=s,
        held=held,
        tuning_notes=tuple(tuning_notes),
    )
