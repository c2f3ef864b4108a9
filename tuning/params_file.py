"""The params file of a tuning result: :func:`params_document` builds the
``jaxins-params/2`` object (:mod:`jaxins.params_file`, the one reader and writer) of a
:class:`tuning.optimize.TuneResult`.

``attitude`` and ``translation`` hold every noise level of each tuned block at the values
the tuned filter used, free or fixed (one number, or one per axis for a level tuned per
axis); ``stderr`` the free ones' standard errors in SI units (delta method,
``se(σ) = σ·se(ln σ)``).  ``meta`` records the fit: the standard errors of the natural logs
(``stderr_log``, the fit's coordinates), the free levels and which the record identifies,
the log-likelihood before and after, iterations, gradient norm, whether the starts agreed,
the updates the reconstruction's gates would reject at the optimum (with ``--nis``), and the
settings (the launch problem's among them, so that ``jaxins report`` rebuilds it).
"""

from __future__ import annotations

import os
from typing import Any

import jaxins
from jaxins.params_file import (
    FORMAT,
    ParamsFile,
    read_params_file,
)
from jaxins.params_file import write_params_file as _write

__all__ = ["FORMAT", "ParamsFile", "params_document", "read_params_file", "write_params_file"]

#: the model settings a params file records (fields of ReconstructSettings)
MODEL_SETTINGS = (
    "long_axis",
    "g",
    "accel_bias_states",
    "subtract_accel_bias",
    "gravity_in_motion",
    "residual_bias_floor",
)

#: the track settings a params file of ``jaxins tune --track`` records (TrackSettings fields;
#: ``jaxins track --params`` should be run with the same)
TRACK_SETTINGS = (
    "long_axis",
    "g",
    "zupt",
    "depth",
    "stances",
    "accel_bias_states",
    "accel_motion_sigma",
    "gyro_motion_factor",
    "gyro_scale_noise",
    "accel_scale_noise",
    "gravity_gate",
    "gravity_correlation",
    "quasi_static_rate",
)


def params_document(result, *, source: str | None = None) -> dict[str, Any]:
    """The params-file object of a :class:`tuning.optimize.TuneResult`."""
    from jaxins.params_file import params_document as document

    meta: dict[str, Any] = {
        "tool": "jaxins tune",
        "version": jaxins.__version__,
        "stderr_units": "SI, delta method se(sigma) = sigma * se(ln sigma)",
    }
    if source:
        meta["source"] = source
    fields = (
        "stderr_log",
        "free",
        "identified",
        "at_bound",
        "prior_sd",
        "loglik_before",
        "loglik_after",
        "iterations",
        "evaluations",
        "grad_norm",
        "starts_agree",
        "updates",
    )
    meta.update({key: {} for key in fields})
    levels, stderr = {}, {}
    for fit in result.fits:
        block = fit.block
        levels[block] = fit.file_values()
        stderr[block] = fit.file_stderr()
        meta["stderr_log"][block] = fit.stderr_u
        meta["prior_sd"][block] = dict(
            zip(fit.labels, fit.parameters.prior_sd.tolist(), strict=True)
        )
        meta["free"][block] = list(fit.labels)
        meta["identified"][block] = fit.identified
        meta["at_bound"][block] = fit.at_bound
        meta["loglik_before"][block] = fit.loglik_before
        meta["loglik_after"][block] = fit.loglik_after
        meta["iterations"][block] = fit.iterations
        meta["evaluations"][block] = fit.evaluations
        meta["grad_norm"][block] = fit.grad_norm
        meta["starts_agree"][block] = fit.agree
        meta["updates"][block] = {k: v for k, v in fit.info.items() if k != "gates"}
    if result.gated is not None:
        meta["gated_at_optimum"] = result.gated
    s = result.settings
    model = s.model
    meta["settings"] = {
        "start": s.start,
        "allan_prior_sd": s.allan_prior_sd,
        "start_factors": list(s.fit.start_factors),
        "model": {name: getattr(model, name) for name in MODEL_SETTINGS},
        "model_options": {
            "attitude": {
                k: v for k, v in model.attitude.items() if k not in levels.get("attitude", {})
            },
            "translation": {
                k: v for k, v in model.translation.items() if k not in levels.get("translation", {})
            },
        },
    }
    track = getattr(result, "track", None)
    if track is not None:  # the model of jaxins track (jaxins tune --track)
        meta["settings"]["track"] = {name: getattr(track, name) for name in TRACK_SETTINGS}
    meta["seconds"] = result.seconds
    return document(levels, stderr=stderr, meta=meta)


def write_params_file(
    path: str | os.PathLike[str], result, *, source: str | None = None
) -> dict[str, Any]:
    """Write :func:`params_document` of ``result`` to ``path`` (JSON); returns it."""
    doc = params_document(result, source=source)
    _write(path, doc)
    return doc
