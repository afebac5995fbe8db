"""optimistix solvers behind kfjax's solver interface.

The optimistix solver's own ``init`` / ``step`` / ``terminate`` are driven by
:func:`kfjax.optimise._base.run_solver` (as ``optimistix.minimise`` would drive them in its
``while_loop``), so every method shares one loop, history and stop handling.  After each step the
state's ``f_info`` holds the objective at the accepted point, which gives the reported F.  (A
weighted problem, ``map``, evaluates F at the accepted point separately: one loss evaluation a
step.)  The result is the best iterate seen (optimistix's ``BestSoFar`` policy: an undamped
Gauss-Newton step through the KF can increase F by orders of magnitude).  Each
step evaluates the objective once at a trial point: with its gradient for the minimisers (one
gradient evaluation), with its Jacobian for the least-squares solvers (``jax.linearize`` plus one
forward-mode tangent per coordinate: one Jacobian evaluation).
"""

from __future__ import annotations

from typing import ClassVar

import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from kfjax.optimise._base import (
    CONVERGED_TOLERANCE,
    SOLVER_FAILURE,
    AbstractSolver,
    counts_of,
    zero_counts,
)

_TAGS = frozenset()


def _residual_fn(y, problem):
    return problem.residuals(y), None


def _mean_square_fn(y, problem):
    return problem.mean_square(y), None


class OptxState(eqx.Module):
    y: jax.Array
    inner: eqx.Module
    counts: jax.Array
    code: jax.Array


class OptimistixSolver(AbstractSolver):
    """Adapter base: subclasses give :meth:`solver` and ``least_squares``."""

    final_eval: ClassVar[bool] = False
    return_best: ClassVar[bool] = True
    chunk: ClassVar[int] = 1
    default_max_steps: ClassVar[int] = 100
    #: optimistix's first step evaluates y0 and accepts it: it does not count as an iteration.
    start_steps: ClassVar[int] = 1
    least_squares: ClassVar[bool] = True

    def solver(self):  # pragma: no cover - abstract
        raise NotImplementedError

    def _fn(self):
        return _residual_fn if self.least_squares else _mean_square_fn

    def init(self, problem, y0):
        fn = self._fn()
        f_struct = jax.eval_shape(lambda y: fn(y, problem)[0], y0)
        inner = self.solver().init(fn, y0, problem, {}, f_struct, None, _TAGS)
        return OptxState(y=y0, inner=inner, counts=zero_counts(), code=jnp.array(0))

    def step(self, problem, state):
        fn, solver = self._fn(), self.solver()
        y, inner, _ = solver.step(fn, state.y, problem, {}, state.inner, _TAGS)
        done, result = solver.terminate(fn, y, problem, {}, inner, _TAGS)
        counts = counts_of(jacobian=1) if self.least_squares else counts_of(gradient=1)
        if problem.weighted:  # the objective is not F^2: evaluate F at the accepted point
            f = problem.loss(y)
            counts = counts + counts_of(loss=1)
        elif self.least_squares:
            f = jnp.sqrt(jnp.sum(inner.f_info.residual**2))
        else:
            f = jnp.sqrt(inner.f_info.f)
        code = jnp.where(result != optx.RESULTS.successful, SOLVER_FAILURE,
                         jnp.where(done, CONVERGED_TOLERANCE, 0))
        return OptxState(y=y, inner=inner, counts=state.counts + counts, code=code), y, f
