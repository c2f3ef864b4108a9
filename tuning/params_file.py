"""The shared tuned-parameters file, format ``jaxins-params/1``.

Written by ``jaxins tune --out FILE``, read by ``jaxins reconstruct --params FILE`` and
``jaxins report --params FILE``.  One JSON object::

    {"format": "jaxins-params/1",
     "attitude":    {"gyro_noise_density": ..., "gyro_bias_walk": ..., "accel_sigma": ...,
                     "accel_bias_walk": ...},
     "translation": {"position_noise": ..., "accel_noise_density": ..., "accel_bias_walk": ...,
                     "depth_sigma": ..., "zupt_sigma": ...},
     "stderr": {"attitude": {...}, "translation": {...}},
     "meta": {...}}

``attitude`` and ``translation`` hold keyword arguments of
:func:`jaxins.attitude.attitude_params` and :func:`jaxins.translation.translation_params`
(:data:`FILE_NAMES`), scalars in SI units: every noise level of the tuned block, free or
fixed, at the values the tuned filter used (a level tuned per axis is written as its root
mean square over the axes, the per-axis values go to ``meta.per_axis``).  A block that was
not tuned is absent.  ``stderr`` has the same nesting for the free levels, in the same units
(delta method, ``se(σ) = σ·se(ln σ)``); ``meta.stderr_log`` holds the standard errors of
the natural logs, the coordinates of the fit.  ``meta`` also records the fit (log-likelihood
before and after, iterations, gradient norm, whether the starts agreed, which levels the
record identifies) and the settings.
"""

from __future__ import annotations

import json
import math
import os
from typing import Any, NamedTuple

import numpy as np

import jaxins
from jaxins._json import json_ready, read_json_document
from jaxins.parameter_properties import check_parameter

__all__ = [
    "FILE_NAMES",
    "FORMAT",
    "ParamsFile",
    "params_document",
    "read_params_file",
    "write_params_file",
]

FORMAT = "jaxins-params/1"

#: the builder keywords a params file may hold, per block (SI units)
FILE_NAMES: dict[str, tuple[str, ...]] = {
    "attitude": ("gyro_noise_density", "gyro_bias_walk", "accel_sigma", "accel_bias_walk"),
    "translation": (
        "position_noise",
        "accel_noise_density",
        "accel_bias_walk",
        "depth_sigma",
        "zupt_sigma",
    ),
}


class ParamsFile(NamedTuple):
    """A params file's contents: builder overrides per block, their standard errors, meta."""

    attitude: dict[str, float]
    translation: dict[str, float]
    stderr: dict[str, dict[str, float]]
    meta: dict[str, Any]


def params_document(result, *, source: str | None = None) -> dict[str, Any]:
    """The params-file object of a :class:`tuning.optimize.TuneResult`."""
    doc: dict[str, Any] = {"format": FORMAT}
    stderr: dict[str, dict[str, float]] = {}
    meta: dict[str, Any] = {
        "tool": "jaxins tune",
        "version": jaxins.__version__,
        "stderr_units": "SI, delta method se(sigma) = sigma * se(ln sigma)",
        "stderr_log": {},
        "free": {},
        "identified": {},
        "at_bound": {},
        "per_axis": {},
        "initial_state": {},
        "loglik_before": {},
        "loglik_after": {},
        "iterations": {},
        "evaluations": {},
        "grad_norm": {},
        "starts_agree": {},
        "gating": {},
    }
    if source:
        meta["source"] = source
    for fit in result.fits:
        block = fit.block
        doc[block] = fit.builder_kwargs()
        stderr[block] = fit.builder_stderr()
        meta["stderr_log"][block] = fit.stderr_u
        meta.setdefault("prior_sd", {})[block] = dict(
            zip(fit.labels, fit.parameters.prior_sd.tolist(), strict=True)
        )
        meta["free"][block] = list(fit.labels)
        meta["identified"][block] = fit.identified
        meta["at_bound"][block] = fit.at_bound
        values = fit.parameters.values(np.asarray(fit.u))
        meta["per_axis"][block] = {
            p.name: np.asarray(values[p.name]).tolist() for p in fit.parameters.free if p.per_axis
        }
        meta["initial_state"][block] = {
            name: np.asarray(v).tolist()
            for name, v in values.items()
            if fit.parameters.terms[name].kind == "linear"
        }
        meta["loglik_before"][block] = fit.loglik_before
        meta["loglik_after"][block] = fit.loglik_after
        meta["iterations"][block] = fit.iterations
        meta["evaluations"][block] = fit.evaluations
        meta["grad_norm"][block] = fit.grad_norm
        meta["starts_agree"][block] = fit.agree
        meta["gating"][block] = fit.info
    s = result.settings
    meta["settings"] = {
        "start": s.start,
        "accel_bias_states": s.accel_bias,
        "gravity": s.gravity,
        "gravity_gate": s.gravity_gate,
        "g": s.g,
        "rest": dict(s.rest.__dict__),
        "subtract_accel_bias": s.subtract_accel_bias,
        "start_factors": list(s.fit.start_factors),
        "allan_prior_sd": s.allan_prior_sd,
    }
    meta["seconds"] = result.seconds
    doc["stderr"] = stderr
    doc["meta"] = meta
    return json_ready(doc)


def write_params_file(
    path: str | os.PathLike[str], result, *, source: str | None = None
) -> dict[str, Any]:
    """Write :func:`params_document` of ``result`` to ``path`` (JSON); returns it."""
    doc = params_document(result, source=source)
    with open(os.fspath(path), "w", encoding="utf-8") as handle:
        json.dump(doc, handle, indent=2, allow_nan=False)
        handle.write("\n")
    return doc


def read_params_file(path: str | os.PathLike[str]) -> ParamsFile:
    """Read and check a params file.

    Raises:
        ValueError: (one sentence) not JSON, not ``jaxins-params/1``, an unknown block or
            parameter name, or a value that is not a positive finite number.
    """
    path = os.fspath(path)
    data = read_json_document(path, FORMAT)
    unknown = set(data) - {"format", "attitude", "translation", "stderr", "meta"}
    if unknown:
        raise ValueError(f"{path} has unknown entries: {', '.join(sorted(unknown))}")
    blocks: dict[str, dict[str, float]] = {}
    for block, known in FILE_NAMES.items():
        blocks[block] = _numbers(data.get(block, {}), known, f'"{block}" in {path}')
    stderr_raw = data.get("stderr", {})
    if not isinstance(stderr_raw, dict):
        raise ValueError(f'"stderr" in {path} must be an object')
    stderr = {}
    for block, values in stderr_raw.items():
        if block not in FILE_NAMES:
            raise ValueError(f'"stderr" in {path} has an unknown block {block!r}')
        stderr[block] = _numbers(
            values, FILE_NAMES[block], f'"stderr.{block}" in {path}', positive=False
        )
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f'"meta" in {path} must be an object')
    return ParamsFile(blocks["attitude"], blocks["translation"], stderr, meta)


def _numbers(
    values: Any, known: tuple[str, ...], where: str, *, positive: bool = True
) -> dict[str, float]:
    """The values of one block; ``positive``: noise levels, checked as physical quantities
    (:func:`jaxins.parameter_properties.check_parameter`), else standard errors (>= 0)."""
    if not isinstance(values, dict):
        raise ValueError(f"{where} must be an object of parameter values")
    out = {}
    for name, value in values.items():
        if name not in known:
            raise ValueError(f"{where}: unknown parameter {name!r}; known: {', '.join(known)}")
        if positive:
            check_parameter(name, value, where=f"{where}: {name}")
        elif isinstance(value, bool) or not isinstance(value, int | float):
            raise ValueError(f"{where}: {name} must be a number")
        elif not (math.isfinite(value) and value >= 0):
            raise ValueError(f"{where}: {name} must be a non-negative finite number, got {value}")
        out[name] = float(value)
    return out
