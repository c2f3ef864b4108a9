"""The scripts of ``experiments/`` as modules, and the command line in a fresh process, for
the tests that share them."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path
from types import ModuleType

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = ROOT / "experiments"


def run_cli(*argv: str, timeout: float = 600, **env: str) -> subprocess.CompletedProcess:
    """``python -m jaxins.cli ARGV`` in a fresh process from the repository root (its own
    float64 choice, ``XLA_FLAGS`` and compilation cache), with ``env`` over the environment
    and the persistent compilation cache off unless ``env`` names it."""
    return subprocess.run(
        [sys.executable, "-m", "jaxins.cli", *argv],
        env={**os.environ, "JAXINS_CACHE_DIR": "off", **env},
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=ROOT,
    )


def load_experiment(name: str) -> ModuleType:
    """``experiments/NAME.py`` as the module ``NAME`` (registered in ``sys.modules``, where
    dataclasses look their module up)."""
    spec = importlib.util.spec_from_file_location(name, EXPERIMENTS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module
    spec.loader.exec_module(module)
    return module
