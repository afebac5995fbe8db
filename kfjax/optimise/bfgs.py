"""``bfgs``: optimistix BFGS on the mean squared horizontal error ``F^2`` (m^2).

F^2 rather than F: it is smooth where F's root is not, and it is the sum of squares that the
least-squares solvers minimise too.  Backtracking Armijo line search (optimistix's default).
"""

from __future__ import annotations

import optimistix as optx

from kfjax.optimise._optimistix import OptimistixSolver


class BFGS(OptimistixSolver):
    """optimistix ``BFGS(rtol, atol)`` on ``F^2``."""

    least_squares = False
    rtol: float = 1e-8
    atol: float = 1e-8

    def solver(self):
        return optx.BFGS(rtol=self.rtol, atol=self.atol)
