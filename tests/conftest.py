"""Test-suite set-up: float64 everywhere; the real data come from the package (kfjax.datasets),
never from a path outside the repository."""

from __future__ import annotations

import gzip
import os
import shutil
import tempfile
from pathlib import Path

import jax
import pytest

jax.config.update("jax_enable_x64", True)

REPO = Path(__file__).resolve().parents[1]
SNAPSHOTS = REPO / "tests" / "snapshots"

# Notebooks run in quick mode inside the test suite.
os.environ.setdefault("KFJAX_QUICK", "1")
# The suite does not write compiled programs into the user's cache folder (the CLI would:
# kfjax.core.compile_cache; tests/test_compile_cache.py tests it in a temporary folder).
os.environ.setdefault("KFJAX_COMPILE_CACHE", "0")
# One temporary compile cache for the whole session instead: the suite compiles the same programs
# (F, its gradient, each optimiser's loop on the quick-scale logs) in several tests, in the CLI's
# subprocesses and in the notebooks' kernels, and JAX's persistent cache lets the later ones load
# what the first one compiled (a cached program is the one XLA would compile: same results).  The
# first process makes the folder (the xdist workers and every subprocess inherit it) and removes
# it at the end of the session.
_SESSION_CACHE_ENV = "KFJAX_TEST_SESSION_JAX_CACHE"
_OWN_CACHE = _SESSION_CACHE_ENV not in os.environ
if _OWN_CACHE:
    os.environ[_SESSION_CACHE_ENV] = tempfile.mkdtemp(prefix="kfjax-tests-jax-cache-")
os.environ["JAX_COMPILATION_CACHE_DIR"] = os.environ[_SESSION_CACHE_ENV]
jax.config.update("jax_compilation_cache_dir", os.environ[_SESSION_CACHE_ENV])


def pytest_unconfigure(config):
    if _OWN_CACHE and not hasattr(config, "workerinput"):
        shutil.rmtree(os.environ[_SESSION_CACHE_ENV], ignore_errors=True)


def _gunzip_shipped(tmp_path_factory, relative: str) -> Path:
    """The shipped ``kfjax/datasets/<relative>.gz`` decompressed into a temporary file (for the
    tests of readers that take the original, uncompressed format)."""
    from kfjax.datasets import HERE

    src = HERE / f"{relative}.gz"
    out = tmp_path_factory.mktemp("datasets") / Path(relative).name
    out.write_bytes(gzip.decompress(src.read_bytes()))
    return out


@pytest.fixture(scope="session")
def psins_lasergyro_imu(tmp_path_factory) -> Path:
    """The original PSINS ``lasergyro.imu`` text file (decompressed from the package)."""
    return _gunzip_shipped(tmp_path_factory, "psins_lasergyro/lasergyro.imu")


@pytest.fixture(scope="session")
def imucal_example_csv(tmp_path_factory) -> Path:
    """imucal's original ``example_ferraris_session.csv`` (decompressed from the package)."""
    return _gunzip_shipped(tmp_path_factory, "imucal_ferraris/example_ferraris_session.csv")
