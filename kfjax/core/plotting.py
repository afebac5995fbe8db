"""matplotlib for the library and the commands alike (the non-interactive Agg backend)."""

from __future__ import annotations


def pyplot():
    """matplotlib.pyplot with the non-interactive Agg backend (figures are saved, never shown)."""
    import matplotlib

    matplotlib.use("Agg", force=True)
    import matplotlib.pyplot as plt

    return plt
