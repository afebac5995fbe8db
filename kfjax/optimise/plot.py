"""Figures of solver runs: the bias estimates against iteration (the paper's Figures 5-6) and the
loss history (Table 3 as curves).  Built on :class:`matplotlib.figure.Figure` directly, so they
work in a notebook and in a script without touching the pyplot backend."""

from __future__ import annotations

import numpy as np

_NAMES = ["eps_x (deg/h)", "eps_y (deg/h)", "eps_z (deg/h)",
          "nab_x (micro-g)", "nab_y (micro-g)", "nab_z (micro-g)"]


def plot_optimisation(results: dict, truth: dict | None = None, title: str | None = None):
    """One figure: six panels of the bias coordinates of x against iteration (one line per run;
    the truth dashed when given as ``{"gyro_bias_deg_per_h": [...], "accel_bias_ug": [...]}``)
    and a panel of F (m, log scale) against iteration.  ``results``: ``{label: OptimiseResult}``.
    Returns the :class:`~matplotlib.figure.Figure`."""
    from matplotlib.figure import Figure

    fig = Figure(figsize=(15, 7), layout="constrained")
    axes = fig.subplots(2, 4)
    bias_axes = [axes[0, 0], axes[0, 1], axes[0, 2], axes[1, 0], axes[1, 1], axes[1, 2]]
    x_true = None
    if truth is not None:
        x_true = np.concatenate([truth["gyro_bias_deg_per_h"], truth["accel_bias_ug"]])
    for label, res in results.items():
        yh = np.asarray(res.y_history)
        it = np.arange(yh.shape[0])
        for i, ax in enumerate(bias_axes):
            ax.plot(it, yh[:, i], label=label)
        axes[0, 3].semilogy(np.arange(len(res.loss_history_m)), res.loss_history_m, label=label)
    for i, ax in enumerate(bias_axes):
        if x_true is not None:
            ax.axhline(x_true[i], color="k", ls="--", lw=1, label="truth")
        ax.set_title(_NAMES[i])
        ax.set_xlabel("iteration")
    axes[0, 3].set_title("F: horizontal position RMSE (m)")
    axes[0, 3].set_xlabel("iteration")
    axes[0, 3].legend(fontsize=8)
    axes[1, 3].axis("off")
    lines = [f"{label}: F {r.loss_history_m[0]:.3g} -> {r.loss_m:.3g} m, {r.iterations} it, "
             f"{r.termination}" for label, r in results.items()]
    axes[1, 3].text(0.0, 1.0, "\n".join(lines), va="top", fontsize=8, wrap=True)
    bias_axes[0].legend(fontsize=8)
    fig.suptitle(title or "bias estimates x (theta) against iteration, and the loss F")
    return fig
