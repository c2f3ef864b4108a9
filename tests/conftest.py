"""Shared test fixtures (keep small)."""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Iterator
from pathlib import Path

import jax
import numpy as np
import pytest

from jaxins.record import ImuRecord

# the tests run in float64, set here: importing jaxins changes no numerics
jax.config.update("jax_enable_x64", True)

G = 9.80665
SHARED = Path(__file__).resolve().parents[1].parent / "shared"
XIO_WALK = SHARED / "data" / "real" / "motion" / "xio_gait_short_walk" / "short_walk.csv"


@pytest.fixture
def shared_dir() -> Path:
    """``../shared`` beside the repository; skips the test when it is absent."""
    if not SHARED.is_dir():
        pytest.skip(f"{SHARED} is absent")
    return SHARED


@pytest.fixture
def compilations() -> Callable[[], contextlib.AbstractContextManager[list[float]]]:
    """``with compilations() as compiled:``: the XLA compilations made inside the block (a
    list of their durations, s), from JAX's monitoring events."""

    @contextlib.contextmanager
    def count() -> Iterator[list[float]]:
        seconds: list[float] = []

        def listen(event: str, duration: float, **_) -> None:
            if event == "/jax/core/compile/backend_compile_duration":
                seconds.append(duration)

        jax.monitoring.register_event_duration_secs_listener(listen)
        try:
            yield seconds
        finally:
            jax.monitoring.unregister_event_duration_listener(listen)

    return count


@pytest.fixture
def make_record() -> Callable[..., ImuRecord]:
    """Factory for small synthetic records of an IMU at rest (SI units, body axes).

    ``make_record(n=400, rate=100.0, tilt_deg=0.0, depth_every=4, temp=False, seed=0)``:
    specific force ``g [0, sin θ, cos θ]`` (tilted by θ about body x) plus 1 mg noise, gyro
    0.01 rad/s bias plus noise, depth a slow ramp measured on every ``depth_every``-th sample
    (NaN elsewhere; ``None`` for no depth column), time stamps ``k / rate``.
    """

    def make(
        n: int = 400,
        rate: float = 100.0,
        *,
        tilt_deg: float = 0.0,
        depth_every: int | None = 4,
        temp: bool = False,
        seed: int = 0,
    ) -> ImuRecord:
        rng = np.random.default_rng(seed)
        t = np.arange(n) / rate
        th = np.radians(tilt_deg)
        accel = G * np.array([0.0, np.sin(th), np.cos(th)]) + 1e-3 * G * rng.normal(size=(n, 3))
        gyro = 0.01 + 1e-3 * rng.normal(size=(n, 3))
        depth = None
        if depth_every is not None:
            depth = np.full(n, np.nan)
            depth[::depth_every] = 0.5 * t[::depth_every] + 1.0
        return ImuRecord(
            t=t,
            gyro=gyro,
            accel=accel,
            depth=depth,
            temp=20.0 + 0.01 * t if temp else None,
            source="synthetic",
        )

    return make


#: the test files that take longest (minutes on a 2-core machine), run first: pytest-xdist
#: (``--dist loadfile``, pyproject.toml) hands the files to its workers in collection order,
#: and a long file handed out last keeps one worker busy after the other has finished
_LONGEST_FILES = ("test_report.py", "test_impact.py", "test_reconstruct.py", "test_precision.py")


def pytest_collection_modifyitems(config: pytest.Config, items: list[pytest.Item]) -> None:
    items.sort(key=lambda item: item.path.name not in _LONGEST_FILES)
