"""Helpers shared by the CLI sub-commands: atomic JSON/PNG output, KEY=VALUE parsing."""

from __future__ import annotations

import json
import os
from pathlib import Path
from typing import Any

from kfjax.core.errors import ConfigError
from kfjax.core.plotting import pyplot as pyplot  # noqa: F401  (re-exported for the commands)
from kfjax.io.files import atomic_write_bytes, jsonable


def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically; NumPy/JAX arrays become lists."""
    atomic_write_bytes(path, (json.dumps(jsonable(obj), indent=2) + "\n").encode())


def save_figure(fig, path: str | os.PathLike) -> None:
    """Save a matplotlib figure atomically (format from the suffix, default PNG)."""
    import io

    buf = io.BytesIO()
    suffix = Path(path).suffix.lstrip(".") or "png"
    fig.savefig(buf, format=suffix, dpi=120, bbox_inches="tight")
    atomic_write_bytes(path, buf.getvalue())


def parse_floats(text: str, n: int | None, what: str) -> list[float]:
    """Parse ``"a,b,c"`` into floats (exactly ``n`` of them when ``n`` is given)."""
    try:
        vals = [float(v) for v in text.split(",") if v.strip() != ""]
    except ValueError:
        raise ConfigError(f"{what}: expected comma-separated numbers, got {text!r}") from None
    if n is not None and len(vals) != n:
        raise ConfigError(f"{what}: expected {n} comma-separated numbers, got {text!r}")
    return vals


def load_input(path, args=None, **options):
    """Load a command's input log through :func:`kfjax.load_log`, honouring the global
    ``--recover`` option (keep the whole MCAP chunks before damage) when ``args`` carries it."""
    from kfjax.io.load import load_log

    return load_log(path, recover=bool(getattr(args, "recover", False)), **options)
