"""Test-suite set-up: float64 everywhere, shared data paths."""

from __future__ import annotations

import os
from pathlib import Path

import jax

jax.config.update("jax_enable_x64", True)

REPO = Path(__file__).resolve().parents[1]
SHARED_DATA = REPO.parent / "shared" / "data"

# Notebooks run in quick mode inside the test suite.
os.environ.setdefault("KFJAX_QUICK", "1")
