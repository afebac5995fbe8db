"""``gd``: fixed-step gradient descent on F (paper eq. 13, Table 3's first column).

``x <- x - step * grad F(x)`` with the paper's step 0.005 (scaled units) by default (optax
``sgd``); the gradient is autodiff's.  Where F is steep (~10^3 m per deg/h along an unobservable
gyro) a fixed step overshoots and the iterates oscillate: that is the behaviour Table 3 records.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import optax

from kfjax.optimise._base import AbstractSolver, counts_of, gradient_code, zero_counts


class GDState(eqx.Module):
    y: jax.Array
    opt_state: optax.OptState
    counts: jax.Array
    code: jax.Array


class GradientDescent(AbstractSolver):
    """Fixed-step gradient descent; ``step`` in scaled units per (m per scaled unit)."""

    step_size: float = 0.005
    gtol: float = 1e-8

    def init(self, problem, y0):
        return GDState(y=y0, opt_state=optax.sgd(self.step_size).init(y0), counts=zero_counts(),
                       code=jnp.array(0))

    def step(self, problem, state):
        f, g = jax.value_and_grad(problem.loss)(state.y)
        updates, opt_state = optax.sgd(self.step_size).update(g, state.opt_state)
        new = GDState(y=state.y + updates, opt_state=opt_state,
                      counts=state.counts + counts_of(gradient=1),
                      code=gradient_code(g, self.gtol))
        return new, state.y, f
