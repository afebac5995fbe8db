"""The one entry point: :func:`minimise_loss` (method by name), and the Jacobian diagnostics."""

from __future__ import annotations

import time

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.objective.loss import (
    X_SCALE_SI,
    LossConfig,
    LossData,
    calibrated_biases,
    check_loss_inputs,
)
from kfjax.optimise._base import OptimiseResult, run_solver
from kfjax.optimise._problem import Problem, nav_jacobian, problem_for
from kfjax.optimise.adagrad import AdaGrad
from kfjax.optimise.adagrad_fd import AdaGradFD
from kfjax.optimise.bfgs import BFGS
from kfjax.optimise.gauss_newton import RCOND, GaussNewton
from kfjax.optimise.gd import GradientDescent
from kfjax.optimise.levenberg_marquardt import LevenbergMarquardt
from kfjax.optimise.line_search import SteepestDescentLineSearch
from kfjax.optimise.map import map_problem

#: Method names (the CLI's ``--method`` values beside ``kf`` and ``two-position-analytic``).
METHODS = ("adagrad-fd", "adagrad", "gd", "line-search", "bfgs", "gauss-newton",
           "levenberg-marquardt", "map")
#: Methods that are least-squares fits (their Jacobian diagnostics are reported by default).
LEAST_SQUARES = ("gauss-newton", "levenberg-marquardt", "map")


def make_solver(method: str, fd: str = "vmap", **options):
    """The solver object of ``method`` (options are its fields: ``eta``, ``eps``, ``gtol``,
    ``step_size``, ``alpha0``, ``rtol``, ``atol``, ``rcond``, ...)."""
    table = {
        "adagrad-fd": lambda: AdaGradFD(fd=fd, **options),
        "adagrad": lambda: AdaGrad(**options),
        "gd": lambda: GradientDescent(**options),
        "line-search": lambda: SteepestDescentLineSearch(**options),
        "bfgs": lambda: BFGS(**options),
        "gauss-newton": lambda: GaussNewton(**options),
        "levenberg-marquardt": lambda: LevenbergMarquardt(**options),
        "map": lambda: LevenbergMarquardt(**options),
    }
    if method not in table:
        raise ConfigError(f"unknown method {method!r}; expected one of {', '.join(METHODS)}")
    try:
        return table[method]()
    except TypeError as exc:
        raise ConfigError(f"method {method!r}: bad option ({exc})") from None


def jacobian_diagnostics(problem: Problem, y, rcond: float = RCOND, jacobian=None) -> dict:
    """What F informs at y: the singular values of the navigation residuals' Jacobian (scaled
    units), its condition number, its rank at ``rcond`` (relative), the informed directions (unit
    vectors over y's coordinates, strongest first) and each coordinate's sensitivity (the norm of
    its Jacobian column: metres of RMSE change per unit, to first order).  ``jacobian``: that
    Jacobian at y when already computed (:func:`nav_jacobian`)."""
    J = np.asarray(nav_jacobian(problem, jnp.asarray(y)) if jacobian is None else jacobian)
    J = J[np.all(np.isfinite(J), axis=1)]
    _, s, Vt = np.linalg.svd(J, full_matrices=False)
    rank = int(np.sum(s > rcond * s[0])) if s.size and s[0] > 0 else 0
    return {
        "coordinates": problem.describe_y(),
        "singular_values": s.tolist(),
        "condition_number": float(s[0] / s[-1]) if s[-1] > 0 else float("inf"),
        "rank": rank,
        "rcond": rcond,
        "informed_directions": Vt[:rank].tolist(),
        "uninformed_directions": Vt[rank:].tolist(),
        "sensitivity_m_per_unit": np.linalg.norm(J, axis=0).tolist(),
    }


_calibrated = eqx.filter_jit(calibrated_biases)


def calibrated_x(theta, data: LossData, config: LossConfig) -> np.ndarray:
    """The biases the navigation pass uses at ``theta`` (after the calibration pass; ``x`` itself
    in direct mode), (6,) in scaled units (deg/h, micro-g)."""
    bg, ba = _calibrated(theta, data, config)
    return np.concatenate([np.asarray(bg), np.asarray(ba)]) / X_SCALE_SI


@eqx.filter_jit
def _kf_sigma(problem: Problem, y):
    """1-sigma (6,) of the calibrated biases from the calibration pass at y (scaled units)."""
    from kfjax.filter.kalman import kalman_filter
    from kfjax.objective.loss import _apply_log_noise, _split_theta

    x, log_noise = _split_theta(problem.theta(y))
    b0 = x * X_SCALE_SI
    noise = _apply_log_noise(problem.data.noise, log_noise)
    res = kalman_filter(problem.data.cal, noise, problem.config.kalman, b0[:3], b0[3:])
    return jnp.concatenate([res.gyro_bias_sigma_rad_per_s, res.accel_bias_sigma_m_per_s2]) \
        / X_SCALE_SI


def posterior_sigma(problem: Problem, jacobian) -> np.ndarray:
    """The regularised fit's 1-sigma of y (Gauss-Newton approximation): the square roots of the
    diagonal of ``(A^T A)^-1``, A the Jacobian of the stacked residuals, ``[W J; L^-1]`` with
    ``jacobian`` = J, the navigation residuals' Jacobian at y (the residuals are linear in r)."""
    A = np.vstack([np.asarray(problem.residual_weight) @ np.asarray(jacobian),
                   np.asarray(problem.prior_sqrt_info)])
    return np.sqrt(np.diag(np.linalg.inv(A.T @ A)))


def minimise_loss(
    data: LossData,
    config: LossConfig,
    method: str = "adagrad-fd",
    *,
    x0=None,
    max_steps: int | None = None,
    fd: str = "vmap",
    learn_noise=False,
    progress: bool | None = None,
    diagnose: bool | None = None,
    map_options: dict | None = None,
    target_m: float | None = None,
    **solver_options,
) -> OptimiseResult:
    """Calibrate the biases by minimising F with ``method`` (:data:`METHODS`).

    **Arguments:** ``data``/``config`` (from :func:`kfjax.build_loss_data`; ``config.direct``
    selects F without the calibration pass), ``x0`` (start, scaled units; default 0 as the paper),
    ``max_steps`` (default 5000 for the first-order methods, 100 for the others), ``fd``
    ("vmap" or "sequential": ``adagrad-fd``'s 7 evaluations batched or one after the other),
    ``learn_noise`` (also fit the KF's ARW and VRW in log form, or a tuple of
    :data:`kfjax.objective.loss.LOG_NOISE_FIELDS`), ``progress`` (None: a bar on a terminal only),
    ``diagnose`` (report the Jacobian's conditioning and informed directions; default for the
    least-squares methods), ``map_options`` (:func:`kfjax.optimise.map_problem` keywords), solver
    options (e.g. ``eta``, ``step_size``, ``rtol``), ``target_m`` (stop once F <= it).
    **Returns:** :class:`OptimiseResult`; ``extra["calibrated_x"]`` the biases the navigation
    uses (after the calibration pass from the estimate; equal to ``x`` in direct mode),
    ``extra["map"]`` the prior and weighting, ``extra["jacobian"]`` the diagnostics.
    """
    t0 = time.perf_counter()
    solver = make_solver(method, fd=fd, **solver_options)
    problem = problem_for(data, config, learn_noise)
    check_loss_inputs(problem.y0(x0)[:6], data)
    extra = {}
    if method == "map":
        if problem.noise_fields:
            raise ConfigError("map fits the biases the navigation uses directly, with the KF's "
                              "estimate as prior; it does not learn noise (drop --learn-noise)")
        problem, extra["map"] = map_problem(problem, **(map_options or {}))
        if x0 is None:
            x0 = np.asarray(problem.prior_mean[:6])
    res = run_solver(solver, problem, problem.y0(x0), method=method, max_steps=max_steps,
                     progress=progress, target_m=target_m)
    diagnose = method in LEAST_SQUARES if diagnose is None else diagnose
    J = None
    if (diagnose and np.all(np.isfinite(res.y))) or method == "map":
        J = np.asarray(nav_jacobian(problem, jnp.asarray(res.y)))
        res.evaluations["jacobian"] += 1
    if diagnose and np.all(np.isfinite(res.y)):
        extra["jacobian"] = jacobian_diagnostics(problem, res.y, jacobian=J)
    if method == "map":
        extra["sigma_x"] = posterior_sigma(problem, J)[:6].tolist()
    elif not config.direct:
        extra["sigma_x"] = np.asarray(_kf_sigma(problem, jnp.asarray(res.y))).tolist()
    extra["calibrated_x"] = calibrated_x(problem.theta(jnp.asarray(res.y)), data,
                                         problem.config).tolist()
    res.extra.update(extra)
    res.wall_time_s = time.perf_counter() - t0
    return res
