"""JSON helpers shared by the command line, the experiments and the parameter files."""

from __future__ import annotations

import json
import math
import os
from typing import Any

import numpy as np

__all__ = ["json_ready", "read_json_document"]


def json_ready(value: Any) -> Any:
    """``value`` with NaN/inf floats as None (JSON has no NaN) and NumPy values as Python
    numbers and lists, recursively through dicts, lists and tuples."""
    if isinstance(value, np.ndarray):
        return json_ready(value.tolist())
    if isinstance(value, np.generic):
        return json_ready(value.item())
    if isinstance(value, float):
        return value if math.isfinite(value) else None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return value


def read_json_document(path: str | os.PathLike[str], fmt: str | tuple[str, ...]) -> dict[str, Any]:
    """The JSON object in ``path`` whose ``"format"`` entry is ``fmt`` (or one of them).

    Raises:
        ValueError: (one sentence) the file is not valid JSON, or not an object of that
            format.
    """
    path = os.fspath(path)
    with open(path, encoding="utf-8") as handle:
        try:
            data = json.load(handle)
        except json.JSONDecodeError as error:
            raise ValueError(
                f"{path} is not valid JSON ({error.msg}, line {error.lineno})"
            ) from None
    formats = (fmt,) if isinstance(fmt, str) else fmt
    if not isinstance(data, dict) or data.get("format") not in formats:
        raise ValueError(f'{path} is not a {formats[-1]} file (no "format": "{formats[-1]}")')
    return data
