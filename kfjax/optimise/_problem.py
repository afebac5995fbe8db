"""What the solvers minimise: F (or a regularised least-squares objective) over a flat vector y.

``y = [x (6), log_noise (one per learned noise field)]``: the six biases in scaled units
(``[eps (deg/h), nab (micro-g)]``, body axes) followed by the learned KF noise parameters in log
form (``log(arw rad/sqrt(s))``, ...; :data:`kfjax.objective.loss.LOG_NOISE_FIELDS`).
A flat vector keeps every solver (finite differences per coordinate, AdaGrad's per-coordinate
accumulator, a Jacobian of shape (m, n)) the same for both cases; :meth:`Problem.theta` turns it
back into the ``theta`` pytree that :func:`kfjax.loss` reads.

For the regularised fit (``map``) the problem also carries a Gaussian prior
``|L^-1 (y - prior_mean)|^2`` (``prior_sqrt_info = L^-1``) and a weight matrix applied to the
navigation residuals (:mod:`kfjax.optimise.map`); :meth:`Problem.residuals` then stacks both.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.objective.loss import (
    LOG_NOISE_FIELDS,
    LossConfig,
    LossData,
    LossParams,
    loss,
    residual_vector,
)

#: Number of bias coordinates in y.
N_BIAS = 6


class Problem(eqx.Module):
    """F over a flat y; see the module docstring.

    **Fields:** ``data`` (:class:`~kfjax.LossData`), ``config`` (:class:`~kfjax.LossConfig`),
    ``noise_fields`` (names of the learned log-noise parameters, static), ``prior_mean`` (n,) and
    ``prior_sqrt_info`` (n, n) (None without a prior), ``residual_weight`` (k, m) applied to the
    navigation residual vector (None: unweighted, ``sum r^2 = F^2``).
    """

    data: LossData
    config: LossConfig
    noise_fields: tuple[str, ...] = eqx.field(static=True, default=())
    prior_mean: jax.Array | None = None
    prior_sqrt_info: jax.Array | None = None
    residual_weight: jax.Array | None = None

    def __check_init__(self):
        for k in self.noise_fields:
            if k not in LOG_NOISE_FIELDS:
                raise ConfigError(f"unknown noise field {k!r}; expected one of {LOG_NOISE_FIELDS}")

    @property
    def size(self) -> int:
        return N_BIAS + len(self.noise_fields)

    def y0(self, x0=None) -> jax.Array:
        """The starting y: ``x0`` (default 0) and the data's own noise in log form."""
        x = jnp.zeros(N_BIAS) if x0 is None else jnp.asarray(x0, jnp.float64).reshape(N_BIAS)
        logs = [jnp.log(jnp.asarray(getattr(self.data.noise, k), jnp.float64)).reshape(1)
                for k in self.noise_fields]
        return jnp.concatenate([x, *logs]) if logs else x

    def theta(self, y):
        """y -> the ``theta`` pytree of :func:`kfjax.loss`."""
        if not self.noise_fields:
            return y[:N_BIAS]
        log_noise = {k: y[N_BIAS + i] for i, k in enumerate(self.noise_fields)}
        return LossParams(x=y[:N_BIAS], log_noise=log_noise)

    def loss(self, y) -> jax.Array:
        """F (m) at y: the horizontal position RMSE of the navigation log."""
        return loss(self.theta(y), self.data, self.config)

    def nav_residuals(self, y) -> jax.Array:
        """The navigation residual vector (``sum(r^2) = F^2``, m)."""
        return residual_vector(self.theta(y), self.data, self.config)

    def residuals(self, y) -> jax.Array:
        """What least squares minimises: the navigation residuals over ``residual_scale``, then
        the prior's ``L^-1 (y - prior_mean)`` when there is a prior."""
        r = self.nav_residuals(y)
        if self.residual_weight is not None:
            r = self.residual_weight @ r
        if self.prior_sqrt_info is None:
            return r
        return jnp.concatenate([r, self.prior_sqrt_info @ (y - self.prior_mean)])

    @property
    def weighted(self) -> bool:
        """Whether :meth:`residuals` is something else than the navigation residuals (then F is
        not its norm)."""
        return self.residual_weight is not None or self.prior_sqrt_info is not None

    def mean_square(self, y) -> jax.Array:
        """The smooth scalar objective of the minimisers: ``sum(residuals(y)^2)`` (``F^2``, m^2,
        for an unweighted problem)."""
        return jnp.sum(self.residuals(y) ** 2)

    def describe_y(self) -> list[str]:
        """Names of y's coordinates (with units)."""
        names = ["eps_x (deg/h)", "eps_y (deg/h)", "eps_z (deg/h)",
                 "nab_x (micro-g)", "nab_y (micro-g)", "nab_z (micro-g)"]
        return names + [f"log {k}" for k in self.noise_fields]


@eqx.filter_jit
def nav_jacobian(problem: Problem, y) -> jax.Array:
    """(m, n): the forward-mode Jacobian of :meth:`Problem.nav_residuals` at y (m per unit)."""
    return jax.jacfwd(problem.nav_residuals)(y)


def problem_for(data: LossData, config: LossConfig, learn_noise=False) -> Problem:
    """A :class:`Problem` over the biases, plus KF noise parameters when ``learn_noise`` is True
    (``("arw", "vrw")``) or a tuple of names from :data:`kfjax.objective.loss.LOG_NOISE_FIELDS`."""
    if learn_noise is True:
        fields = ("arw", "vrw")
    elif not learn_noise:
        fields = ()
    else:
        fields = tuple(learn_noise)
    if fields and config.direct:
        raise ConfigError("learned noise needs the calibration pass: drop direct (--direct)")
    for k in fields:
        if not np.all(np.asarray(getattr(data.noise, k)) > 0):
            raise ConfigError(f"cannot learn {k} in log form: the data's value is not positive")
    return Problem(data=data, config=config, noise_fields=fields)
