"""jaxins: aided-inertial reconstruction of torpedo-pile launches in JAX.

Importing jaxins changes no numerics: it imports no JAX and leaves ``jax_enable_x64`` as it
is.  The filters need float64 on long records, so call :func:`jaxins.enable_float64` before
building arrays (the ``jaxins`` command line does).  The one thing the import does is add
XLA:CPU options to ``XLA_FLAGS`` that compile each filter loop as one kernel (a speed
option, the same results; ``JAXINS_XLA_LOOPS=0`` turns it off, see :mod:`jaxins._xla`).

The submodules load on first use (``jaxins.reconstruct``, ``jaxins.ekf``, ...), so that the
command line starts fast.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

from jaxins._xla import compile_loops_as_kernels

compile_loops_as_kernels()

from jaxins._errors import RecordError  # noqa: E402
from jaxins.precision import enable_float64, float64_enabled  # noqa: E402

if TYPE_CHECKING:  # pragma: no cover
    from jaxins.record import ImuRecord
    from jaxins.records import read_record, write_record
    from jaxins.tracking import TrackResult, TrackSettings, track

_SUBMODULES = (
    "allan",
    "attitude",
    "cascade",
    "consistency",
    "ekf",
    "launch_summary",
    "noise_model",
    "outliers",
    "parameter_properties",
    "precision",
    "quaternion",
    "reconstruct",
    "records",
    "rest",
    "rest_noise",
    "sampling",
    "simulate",
    "stamps",
    "strapdown",
    "tracking",
    "translation",
)
_ATTRIBUTES = {
    "ImuRecord": "jaxins.record",
    "TrackResult": "jaxins.tracking",
    "TrackSettings": "jaxins.tracking",
    "track": "jaxins.tracking",
    "read_record": "jaxins.records",
    "write_record": "jaxins.records",
}

__all__ = [
    "ImuRecord",
    "RecordError",
    "TrackResult",
    "TrackSettings",
    "enable_float64",
    "float64_enabled",
    "read_record",
    "track",
    "write_record",
    *_SUBMODULES,
]
__version__ = "0.1.0"


def __getattr__(name: str) -> Any:
    if name in _SUBMODULES:
        return importlib.import_module(f"jaxins.{name}")
    if name in _ATTRIBUTES:
        return getattr(importlib.import_module(_ATTRIBUTES[name]), name)
    raise AttributeError(f"module 'jaxins' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(__all__)
