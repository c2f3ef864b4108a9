"""Automatic tuning of the filters' noise levels by maximising the innovation likelihood.

The paper ends on "the filter demands a careful tuning, in this case, changing the process
noise covariance".  This package turns that knob into an estimate:

* :mod:`tuning.parameters`: which noise levels (:mod:`jaxins.noise_levels`) are free, tied
  or fixed; the unconstrained log-σ coordinates; the priors that keep unobservable
  directions in place.
* :mod:`tuning.likelihood`: each block's innovation log-likelihood, the reconstruction's own
  forward pass on the launch problem of :func:`jaxins.reconstruct.prepare`; NIS consistency.
* :mod:`tuning.optimize`: BFGS (optimistix) from several starts, Laplace standard errors,
  :func:`tune` for a whole record.
* :mod:`tuning.params_file`: the params file of a tuning result (the format, its one reader
  and writer are :mod:`jaxins.params_file`).
* :mod:`tuning.posterior`: emcee over the same log posterior, vectorised over the walkers.
* :mod:`tuning.report`: the posterior predictive of the final tilt, depth and penetration
  (``jaxins report``), rendered by :mod:`tuning.report_html`.

Units are SI throughout: gyro noise density rad/s/√Hz, gyro-bias walk rad/s/√s,
accelerometer σ m/s² per sample, accelerometer noise density m/s²/√Hz, bias walk m/s²/√s,
depth σ m per gauge sample, ZUPT σ m/s, position noise m/√s.
"""

from __future__ import annotations

from tuning.likelihood import (
    MEASUREMENTS,
    BlockData,
    BlockProblem,
    NisSummary,
    attitude_problem,
    chi2_interval,
    gated_updates,
    log_likelihood,
    log_posterior,
    nis_summary,
    smoothed_attitude,
    translation_problem,
)
from tuning.optimize import (
    IDENTIFIED_RATIO,
    BlockFit,
    Evaluator,
    FitOptions,
    StartResult,
    TuneResult,
    TuneSettings,
    TuneSetup,
    autodiff_hessian,
    finite_difference_gradient,
    fit_block,
    track_setup,
    translation_block,
    tune,
    tune_setup,
)
from tuning.parameters import (
    DEFAULT_FREE,
    TERMS,
    Parameter,
    ParameterSet,
    attitude_parameters,
    translation_parameters,
)
from tuning.params_file import (
    FORMAT,
    ParamsFile,
    params_document,
    read_params_file,
    write_params_file,
)

__all__ = [
    "DEFAULT_FREE",
    "FORMAT",
    "IDENTIFIED_RATIO",
    "MEASUREMENTS",
    "TERMS",
    "BlockData",
    "BlockFit",
    "BlockProblem",
    "Evaluator",
    "FitOptions",
    "NisSummary",
    "Parameter",
    "ParameterSet",
    "ParamsFile",
    "StartResult",
    "TuneResult",
    "TuneSettings",
    "TuneSetup",
    "attitude_parameters",
    "attitude_problem",
    "autodiff_hessian",
    "chi2_interval",
    "finite_difference_gradient",
    "fit_block",
    "gated_updates",
    "log_likelihood",
    "log_posterior",
    "nis_summary",
    "params_document",
    "read_params_file",
    "smoothed_attitude",
    "track_setup",
    "translation_block",
    "translation_parameters",
    "translation_problem",
    "tune",
    "tune_setup",
    "write_params_file",
]
