"""The tuned-parameters file: one reader, one writer.

Written by ``jaxins tune --out FILE``; read by ``jaxins reconstruct --params FILE`` and
``jaxins report --params FILE``.  Format ``jaxins-params/2``, one JSON object::

    {"format": "jaxins-params/2",
     "attitude":    {"gyro_noise_density": ..., "gyro_bias_walk": ..., "accel_sigma": ...,
                     "accel_bias_walk": ...},
     "translation": {"position_noise": ..., "accel_noise_density": ..., "accel_bias_walk": ...,
                     "depth_sigma": ..., "zupt_sigma": ...},
     "stderr": {"attitude": {...}, "translation": {...}},
     "meta": {...}}

``attitude`` and ``translation`` hold noise levels of the declaration
(:mod:`jaxins.noise_levels`) in SI units: one number, or one per axis for a level tuned per
axis.  ``stderr`` has the same nesting for the free levels (delta method,
``se(σ) = σ·se(ln σ)``).  ``meta`` is free-form: what wrote the file, the fit and its
settings (:func:`tuning.params_file.params_document`).

Files of the first format, ``jaxins-params/1`` (one number per level, a level tuned per axis
written as its root mean square with the per-axis values in ``meta.per_axis``), are read
too, their per-axis values restored from ``meta.per_axis``.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Mapping
from typing import Any, NamedTuple

from jaxins import noise_levels
from jaxins._json import json_ready, read_json_document
from jaxins.parameter_properties import check_parameter

__all__ = [
    "FORMAT",
    "READABLE",
    "ParamsFile",
    "params_document",
    "read_params_file",
    "write_params_file",
]

FORMAT = "jaxins-params/2"
#: the formats :func:`read_params_file` reads
READABLE = ("jaxins-params/1", FORMAT)

Value = float | list[float]


class ParamsFile(NamedTuple):
    """A params file's contents: noise levels per block, their standard errors, meta."""

    attitude: dict[str, Value]
    translation: dict[str, Value]
    stderr: dict[str, dict[str, Value]]
    meta: dict[str, Any]

    @property
    def model(self) -> str:
        """The model the levels were tuned on: ``"track"`` (``jaxins tune --track``, for
        ``jaxins track --params``) or ``"launch"`` (the launch problem)."""
        settings = self.meta.get("settings")
        return "track" if isinstance(settings, dict) and settings.get("track") else "launch"

    def require_launch(self, path: str) -> None:
        """Refuse, in one sentence, levels tuned on the track's model for a launch command."""
        if self.model == "track":
            raise ValueError(
                f"{path} was tuned on jaxins track's model (jaxins tune --track), whose gravity "
                "σ is that of readings in motion: use it with jaxins track --params, or tune "
                "the launch without --track"
            )

    @property
    def levels(self) -> dict[str, dict[str, Value]]:
        """``{block: {name: value}}``, for
        :func:`jaxins.noise_levels.levels_from_mapping`."""
        return {"attitude": dict(self.attitude), "translation": dict(self.translation)}


def params_document(
    levels: Mapping[str, Mapping[str, Value]],
    *,
    stderr: Mapping[str, Mapping[str, Value]] | None = None,
    meta: Mapping[str, Any] | None = None,
) -> dict[str, Any]:
    """The params-file object (``jaxins-params/2``) of noise levels ``{block: {name: v}}``
    (SI units, one number or one per axis), their standard errors and ``meta``."""
    doc: dict[str, Any] = {"format": FORMAT}
    for block, values in levels.items():
        _numbers(values, block, f'the "{block}" levels')
        doc[block] = dict(values)
    doc["stderr"] = {block: dict(v) for block, v in (stderr or {}).items()}
    doc["meta"] = dict(meta or {})
    return json_ready(doc)


def write_params_file(path: str | os.PathLike[str], document: Mapping[str, Any]) -> None:
    """Write a :func:`params_document` to ``path`` (JSON, no NaN or infinity)."""
    with open(os.fspath(path), "w", encoding="utf-8") as handle:
        json.dump(document, handle, indent=2, allow_nan=False)
        handle.write("\n")


def read_params_file(path: str | os.PathLike[str]) -> ParamsFile:
    """Read and check a params file (:data:`READABLE` formats).

    Raises:
        ValueError: (one sentence) not JSON, not a params file, an unknown block or noise
            level, or a value that is not a plausible positive number
            (:func:`jaxins.parameter_properties.check_parameter`).
    """
    path = os.fspath(path)
    data = read_json_document(path, READABLE)
    unknown = set(data) - {"format", "attitude", "translation", "stderr", "meta"}
    if unknown:
        raise ValueError(f"{path} has unknown entries: {', '.join(sorted(unknown))}")
    meta = data.get("meta", {})
    if not isinstance(meta, dict):
        raise ValueError(f'"meta" in {path} must be an object')
    blocks: dict[str, dict[str, Value]] = {}
    for block in noise_levels.BLOCKS:
        values = dict(_numbers(data.get(block, {}), block, f'"{block}" in {path}'))
        if data["format"] == "jaxins-params/1":
            per_axis = (meta.get("per_axis") or {}).get(block) or {}
            for name, axes in per_axis.items():
                if name in values:
                    values[name] = _numbers({name: axes}, block, f'"meta.per_axis" in {path}')[name]
        blocks[block] = values
    stderr_raw = data.get("stderr", {})
    if not isinstance(stderr_raw, dict):
        raise ValueError(f'"stderr" in {path} must be an object')
    stderr = {}
    for block, values in stderr_raw.items():
        if block not in noise_levels.BLOCKS:
            raise ValueError(f'"stderr" in {path} has an unknown block {block!r}')
        stderr[block] = _numbers(values, block, f'"stderr.{block}" in {path}', levels=False)
    return ParamsFile(blocks["attitude"], blocks["translation"], stderr, meta)


def _numbers(values: Any, block: str, where: str, *, levels: bool = True) -> dict[str, Value]:
    """One block's values: noise levels of the declaration, one number or one per axis;
    ``levels``: checked as physical quantities, else standard errors (>= 0)."""
    if not isinstance(values, Mapping):
        raise ValueError(f"{where} must be an object of noise levels")
    axes = noise_levels.level_axes(block)
    out: dict[str, Value] = {}
    for name, value in values.items():
        if name not in axes:
            raise ValueError(
                f"{where}: unknown parameter {name!r}; the {block} block's noise levels are "
                f"{', '.join(axes)}"
            )
        items = noise_levels.axis_items(value, axes[name], what=f"{where}: {name}")
        for item in items:
            if levels:
                check_parameter(name, item, where=f"{where}: {name}")
            elif isinstance(item, bool) or not isinstance(item, int | float):
                raise ValueError(f"{where}: {name} must be a number")
            elif not (math.isfinite(item) and item >= 0):
                raise ValueError(
                    f"{where}: {name} must be a non-negative finite number, got {item}"
                )
        numbers = [float(v) for v in items]
        out[name] = numbers[0] if len(numbers) == 1 else numbers
    return out
