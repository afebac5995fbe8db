"""``levenberg-marquardt``: optimistix Levenberg-Marquardt on the residual vector r.

The damping (a trust region on ``|J dy|``) keeps steps in directions F hardly informs small, which
an undamped Gauss-Newton step through the KF does not (measured: F 9e6 m after one step).
"""

from __future__ import annotations

import optimistix as optx

from kfjax.optimise._optimistix import OptimistixSolver


class LevenbergMarquardt(OptimistixSolver):
    """optimistix ``LevenbergMarquardt(rtol, atol)``."""

    rtol: float = 1e-8
    atol: float = 1e-10

    def solver(self):
        return optx.LevenbergMarquardt(rtol=self.rtol, atol=self.atol)
