"""``line-search``: steepest descent with a backtracking (Armijo) line search and quadratic
interpolation (paper Section 3.2, Table 3's second column).

Each iteration: ``p = -grad F(x)``; trial steps from ``alpha = growth * alpha_previous`` (the
first from ``alpha0``, the paper's 0.005) until the Armijo condition
``F(x + alpha p) <= F(x) + c alpha grad F . p`` holds (bracketing: a step that fails is cut to the
minimiser of the quadratic through F(x), its slope and the failed trial, kept within
[0.1, 0.5] of the failed step); at most ``max_backtracks`` trials, each one F evaluation.  With no
acceptable step the solver stops ("line search found no decrease") at its last iterate.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
from jax import lax

from kfjax.optimise._base import (
    LINE_SEARCH_FAILED,
    AbstractSolver,
    counts_of,
    gradient_code,
    zero_counts,
)


class LineSearchState(eqx.Module):
    y: jax.Array
    alpha: jax.Array
    counts: jax.Array
    code: jax.Array


class SteepestDescentLineSearch(AbstractSolver):
    """Steepest descent with Armijo backtracking and interpolation (module docstring)."""

    alpha0: float = 0.005
    armijo_c: float = 1e-4
    growth: float = 2.0
    max_backtracks: int = 30
    gtol: float = 1e-8

    def init(self, problem, y0):
        return LineSearchState(y=y0, alpha=jnp.array(self.alpha0 / self.growth),
                               counts=zero_counts(), code=jnp.array(0))

    def step(self, problem, state):
        f, g = jax.value_and_grad(problem.loss)(state.y)
        p = -g
        slope = jnp.dot(g, p)  # < 0

        def cond(c):
            alpha, f_t, k, ok = c
            return (~ok) & (k < self.max_backtracks)

        def body(c):
            alpha, f_t, k, ok = c
            # cut the previous (failed) trial: quadratic interpolation, safeguarded
            a_q = -slope * alpha**2 / (2.0 * (f_t - f - slope * alpha))
            a_new = jnp.where(k == 0, alpha,
                              jnp.clip(jnp.where(jnp.isfinite(a_q), a_q, 0.5 * alpha),
                                       0.1 * alpha, 0.5 * alpha))
            f_new = problem.loss(state.y + a_new * p)
            ok = jnp.isfinite(f_new) & (f_new <= f + self.armijo_c * a_new * slope)
            return a_new, f_new, k + 1, ok

        alpha, f_t, k, ok = lax.while_loop(
            cond, body, (state.alpha * self.growth, jnp.array(jnp.inf), jnp.array(0),
                         jnp.array(False)))
        code = gradient_code(g, self.gtol)
        code = jnp.where(code == 0, jnp.where(ok, 0, LINE_SEARCH_FAILED), code)
        y_new = jnp.where(ok, state.y + alpha * p, state.y)
        new = LineSearchState(y=y_new, alpha=jnp.where(ok, alpha, state.alpha),
                              counts=state.counts + counts_of(loss=k, gradient=1), code=code)
        return new, state.y, f
