"""jaxins: aided-inertial reconstruction of torpedo-pile launches in JAX.

Importing jaxins turns on JAX's float64 mode (``jax_enable_x64``), because the filters'
covariances need it.  Set the environment variable ``JAXINS_X64=0`` before the import to
leave JAX's setting alone (then pass float32 arrays; see the README for the accuracy cost).
"""

from __future__ import annotations

import os

import jax

if os.environ.get("JAXINS_X64", "1") != "0":
    jax.config.update("jax_enable_x64", True)

from jaxins import (
    allan,
    attitude,
    cascade,
    consistency,
    ekf,
    noise_model,
    outliers,
    parameter_properties,
    quaternion,
    records,
    rest,
    simulate,
    strapdown,
    translation,
)
from jaxins._errors import RecordError
from jaxins.record import ImuRecord
from jaxins.records import read_record, write_record

__all__ = [
    "ImuRecord",
    "RecordError",
    "allan",
    "attitude",
    "cascade",
    "consistency",
    "ekf",
    "noise_model",
    "outliers",
    "parameter_properties",
    "quaternion",
    "read_record",
    "records",
    "rest",
    "simulate",
    "strapdown",
    "translation",
    "write_record",
]
__version__ = "0.1.0"
