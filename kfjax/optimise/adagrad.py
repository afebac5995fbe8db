"""``adagrad``: the update of the paper's Algorithm 1 on the exact (autodiff) gradient of F.

Same optax transformation, ``eta``, ``eps``, ``G_0 = 0`` and stop rule as
:mod:`kfjax.optimise.adagrad_fd`; the gradient is ``jax.value_and_grad`` of F (reverse mode
through both checkpointed scans): one gradient evaluation an iteration instead of 7 F evaluations.
"""

from __future__ import annotations

import jax

from kfjax.optimise._base import AbstractSolver, counts_of
from kfjax.optimise.adagrad_fd import adagrad_init, adagrad_update


class AdaGrad(AbstractSolver):
    """AdaGrad on ``jax.grad`` of F."""

    eta: float = 0.005
    eps: float = 1e-8
    gtol: float = 1e-8

    def init(self, problem, y0):
        return adagrad_init(self.eta, self.eps, y0)

    def step(self, problem, state):
        f, g = jax.value_and_grad(problem.loss)(state.y)
        new = adagrad_update(self.eta, self.eps, self.gtol, state, g, counts_of(gradient=1))
        return new, state.y, f
