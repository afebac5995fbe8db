"""``gauss-newton``: optimistix Gauss-Newton on the residual vector r (``sum r^2 = F^2``).

The linear solve is a truncated SVD (lineax ``SVD(rcond)``): a direction whose singular value is
below ``rcond`` times the largest carries no information in this loss (the vertical accelerometer
bias in a static horizontal-position loss, a gyro the KF re-estimates anyway), and the minimum-norm
step leaves it where it is instead of sending it to 10^7 micro-g.  The Jacobian's singular values,
its rank at ``rcond`` and the informed directions are reported by
:func:`kfjax.optimise.jacobian_diagnostics`.
"""

from __future__ import annotations

import lineax as lx
import optimistix as optx

from kfjax.optimise._optimistix import OptimistixSolver

#: Relative singular-value cut-off of the Gauss-Newton step (and of the reported rank).
RCOND = 1e-10


class GaussNewton(OptimistixSolver):
    """optimistix ``GaussNewton`` with a truncated-SVD linear solve."""

    rtol: float = 1e-8
    atol: float = 1e-10
    rcond: float = RCOND

    def solver(self):
        return optx.GaussNewton(rtol=self.rtol, atol=self.atol,
                                linear_solver=lx.SVD(rcond=self.rcond))
