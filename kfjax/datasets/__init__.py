"""Real IMU data sets shipped with kfjax (placeholder: filled in by the datasets work)."""

from __future__ import annotations

from pathlib import Path


def dataset_path(name: str) -> Path | None:
    """The file of the shipped data set ``name``, or None when no data set has that name."""
    return None
