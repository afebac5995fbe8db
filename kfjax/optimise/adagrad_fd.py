"""``adagrad-fd``: the paper's Algorithm 1, AdaGrad on forward finite differences of F.

Per iteration k, with the accumulator ``G`` of the previous iterations (``G_0 = 0``):

1. the per-coordinate step ``h = eta / sqrt(G + eps)``;
2. forward differences ``g_i = [F(x + h_i e_i) - F(x)] / h_i``: 7 F evaluations (F(x) and one per
   coordinate), run one after the other (``fd="sequential"``, as the paper ran them, as a
   ``lax.map``) or batched in one ``jax.vmap`` (``fd="vmap"``);
3. ``G <- G + g^2`` and ``x <- x - eta / sqrt(G + eps) * g``.

Stop when ``max |g| < gtol`` (1e-8) or after 5000 iterations.  The paper writes
``G_k = G_{k-1} + g_k`` (its eq. 16 and Algorithm 1 line 4), which would take the root of a
negative number whenever a gradient is negative; standard AdaGrad (Duchi et al. 2011) accumulates
squares, which is what this does.  The update is optax's ``adagrad`` with
``initial_accumulator_value=0`` (Duchi's ``G_0 = 0``; optax's default 0.1 would shrink the
small-gradient coordinates ~300x) and the paper's unstated ``eps`` set to 1e-8.  With ``G_0 = 0``
the first difference step is ``eta / sqrt(eps)`` (50 scaled units at the defaults): a secant
rather than a derivative, as Algorithm 1 literally prescribes.  x is in scaled units (deg/h,
micro-g), x_0 = 0, eta = 0.005 (paper Section 3.1).
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import optax
from jax import lax

from kfjax.core.errors import ConfigError
from kfjax.optimise._base import AbstractSolver, counts_of, gradient_code, zero_counts


class AdaGradState(eqx.Module):
    y: jax.Array
    opt_state: optax.OptState
    counts: jax.Array
    code: jax.Array


def adagrad_transform(eta: float, eps: float) -> optax.GradientTransformation:
    """optax AdaGrad with Duchi's ``G_0 = 0``: ``update = -eta g / sqrt(G + eps)``, G updated
    first."""
    return optax.adagrad(eta, initial_accumulator_value=0.0, eps=eps)


def adagrad_init(eta, eps, y0):
    return AdaGradState(y=y0, opt_state=adagrad_transform(eta, eps).init(y0),
                        counts=zero_counts(), code=jnp.array(0))


def adagrad_update(eta, eps, gtol, state: AdaGradState, g, counts):
    """The AdaGrad step shared by ``adagrad-fd`` and ``adagrad``; the termination code."""
    tx = adagrad_transform(eta, eps)
    updates, opt_state = tx.update(g, state.opt_state)
    return AdaGradState(y=state.y + updates, opt_state=opt_state,
                        counts=state.counts + counts, code=gradient_code(g, gtol))


def accumulator(state: AdaGradState) -> jax.Array:
    """G, the sum of squared gradients so far."""
    return state.opt_state[0].sum_of_squares


def forward_difference(loss_fn, y, h, fd: str):
    """``(F(y), g)`` with ``g_i = [F(y + h_i e_i) - F(y)] / h_i``: the 1 + n evaluations one after
    the other (``"sequential"``) or batched (``"vmap"``)."""
    pts = jnp.concatenate([y[None], y[None] + jnp.diag(h)])
    if fd == "vmap":
        fs = jax.vmap(loss_fn)(pts)
    else:
        fs = lax.map(loss_fn, pts)
    return fs[0], (fs[1:] - fs[0]) / h


class AdaGradFD(AbstractSolver):
    """The paper's Algorithm 1 (see the module docstring).  ``fd``: "vmap" or "sequential"."""

    eta: float = 0.005
    eps: float = 1e-8
    gtol: float = 1e-8
    fd: str = "vmap"

    def __check_init__(self):
        if self.fd not in ("vmap", "sequential"):
            raise ConfigError(f"fd must be 'vmap' or 'sequential', got {self.fd!r}")

    def init(self, problem, y0):
        return adagrad_init(self.eta, self.eps, y0)

    def step(self, problem, state):
        h = self.eta / jnp.sqrt(accumulator(state) + self.eps)
        f, g = forward_difference(problem.loss, state.y, h, self.fd)
        n = state.y.shape[0]
        new = adagrad_update(self.eta, self.eps, self.gtol, state, g, counts_of(loss=n + 1))
        return new, state.y, f
