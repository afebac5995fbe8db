"""What the solvers minimise: F (or a regularised least-squares objective) over a flat vector y.

``y = [x (6), log_noise (one per learned noise field)]``: the six biases in scaled units
(``[eps (deg/h), nab (micro-g)]``, body axes) followed by the learned KF noise parameters in log
form (``log(arw rad/sqrt(s))``, ...; :data:`kfjax.objective.loss.LOG_NOISE_FIELDS`).
With ``model="accel"`` or ``"full"`` (:mod:`kfjax.objective.theta`) the six biases are followed
by the scale factors (ppm) and misalignments (arcsec) that model estimates, ``y = [theta (15 or
21)]`` (no learned noise), and F's navigation is compensated by all of them.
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
from kfjax.objective.theta import THETA_MODELS, theta_names, theta_units

#: Number of bias coordinates in y.
N_BIAS = 6


class Problem(eqx.Module):
    """F over a flat y; see the module docstring.

    **Fields:** ``data`` (:class:`~kfjax.LossData`), ``config`` (:class:`~kfjax.LossConfig`),
    ``noise_fields`` (names of the learned log-noise parameters, static), ``prior_mean`` (n,) and
    ``prior_sqrt_info`` (n, n) (None without a prior), ``residual_weight`` (k, m) applied to the
    navigation residual vector (None: unweighted, ``sum r^2 = F^2``), ``model`` (static: the
    theta layout, ``"biases"`` (6), ``"accel"`` (15), ``"full"`` (21);
    :mod:`kfjax.objective.theta`).
    """

    data: LossData
    config: LossConfig
    noise_fields: tuple[str, ...] = eqx.field(static=True, default=())
    prior_mean: jax.Array | None = None
    prior_sqrt_info: jax.Array | None = None
    residual_weight: jax.Array | None = None
    model: str = eqx.field(static=True, default="biases")

    def __check_init__(self):
        if self.model not in THETA_MODELS:
            raise ConfigError(f"model must be one of {', '.join(THETA_MODELS)}, got "
                              f"{self.model!r}")
        if self.model != "biases" and self.noise_fields:
            raise ConfigError(f"model {self.model!r}: learned noise is for the six-bias model only "
                              "(drop --learn-noise)")
        for k in self.noise_fields:
            if k not in LOG_NOISE_FIELDS:
                raise ConfigError(f"unknown noise field {k!r}; expected one of {LOG_NOISE_FIELDS}")

    @property
    def n_theta(self) -> int:
        """Length of theta (6, 15 or 21) at the start of y."""
        return THETA_MODELS[self.model]

    @property
    def size(self) -> int:
        return self.n_theta + len(self.noise_fields)

    def y0(self, x0=None) -> jax.Array:
        """The starting y: ``x0`` (default 0; for a larger model 6 biases, the rest 0, or its
        whole theta) and the data's own noise in log form."""
        n = self.n_theta
        if x0 is None:
            x = jnp.zeros(n)
        else:
            x = jnp.asarray(x0, jnp.float64).reshape(-1)
            if x.size == N_BIAS and n > N_BIAS:
                x = jnp.concatenate([x, jnp.zeros(n - N_BIAS)])
            if x.size != n:
                raise ConfigError(f"x0 has {x.size} values; model {self.model!r} has {n} "
                                  f"(or give the {N_BIAS} biases)")
        logs = [jnp.log(jnp.asarray(getattr(self.data.noise, k), jnp.float64)).reshape(1)
                for k in self.noise_fields]
        return jnp.concatenate([x, *logs]) if logs else x

    def theta(self, y):
        """y -> the ``theta`` pytree of :func:`kfjax.loss`."""
        if not self.noise_fields:
            return y[:self.n_theta]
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
        names = [f"{n} ({u})" for n, u in zip(theta_names(self.model), theta_units(self.model),
                                                  strict=True)]
        return names + [f"log {k}" for k in self.noise_fields]


@eqx.filter_jit
def nav_jacobian(problem: Problem, y) -> jax.Array:
    """(m, n): the forward-mode Jacobian of :meth:`Problem.nav_residuals` at y (m per unit)."""
    return jax.jacfwd(problem.nav_residuals)(y)


def problem_for(data: LossData, config: LossConfig, learn_noise=False,
                model: str = "biases") -> Problem:
    """A :class:`Problem` over the biases, plus KF noise parameters when ``learn_noise`` is True
    (``("arw", "vrw")``) or a tuple of names from :data:`kfjax.objective.loss.LOG_NOISE_FIELDS`;
    ``model`` ("biases", "accel", "full"): the theta layout (:mod:`kfjax.objective.theta`)."""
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
    return Problem(data=data, config=config, noise_fields=fields, model=model)
