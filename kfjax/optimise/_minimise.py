"""The one entry point: :func:`minimise_loss` (method by name), and the Jacobian diagnostics."""

from __future__ import annotations

import dataclasses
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
    calibrated_theta,
    check_loss_inputs,
)
from kfjax.objective.theta import prior_sigma, theta_names
from kfjax.optimise._base import OptimiseResult, run_solver
from kfjax.optimise._problem import N_BIAS, Problem, nav_jacobian, problem_for
from kfjax.optimise.adagrad import AdaGrad
from kfjax.optimise.adagrad_fd import AdaGradFD
from kfjax.optimise.bfgs import BFGS
from kfjax.optimise.gauss_newton import GaussNewton
from kfjax.optimise.gd import GradientDescent
from kfjax.optimise.levenberg_marquardt import LevenbergMarquardt
from kfjax.optimise.line_search import SteepestDescentLineSearch
from kfjax.optimise.map import map_problem, noise_whitening
from kfjax.optimise.uncertainty import UNINFORMED_RCOND, laplace_report, prior_scale

#: Method names (the CLI's ``--method`` values beside ``kf`` and ``two-position-analytic``).
METHODS = ("adagrad-fd", "adagrad", "gd", "line-search", "bfgs", "gauss-newton",
           "levenberg-marquardt", "map")
#: Methods that are least-squares fits.
LEAST_SQUARES = ("gauss-newton", "levenberg-marquardt", "map")
#: Where an optimiser result's sigma come from (``extra["sigma_source"]``, the JSON's
#: ``sigma_source``); :mod:`kfjax.optimise.uncertainty`.
SIGMA_SOURCE = {
    "fit": "the optimiser's own: Laplace (Gauss-Newton) posterior of F's navigation residuals "
           "over the biases the navigation uses, whitened by the residual sigma with an "
           "effective sample count from the residuals' autocorrelation; no prior, no KF sigma; "
           "null where F does not inform the component (see uninformed)",
    "map": "the optimiser's own: Laplace (Gauss-Newton) posterior of map's objective, the "
           "navigation residuals whitened by their Monte-Carlo noise covariance plus the KF prior "
           "(the calibration KF's estimate and covariance); where F does not inform a component "
           "its sigma is the prior's",
}
#: Gauss-Newton's relative singular-value cut-off (y's units) for the larger models, unless
#: ``rcond`` is given: F's horizontal position does not see a common accelerometer scale factor
#: (it scales the specific force along gravity, the vertical channel), measured on a rotating
#: turntable-3axis log at 1.8e-9 of the largest singular value (the next 1.2e-5); the default
#: 1e-10 lets a full step send it to 3e6 ppm.
LARGE_MODEL_RCOND = 1e-7
#: What the result's ``x`` is (``extra["x_meaning"]``, the JSON's ``x_meaning``).
X_MEANING = {
    "through-kf": "x (deg/h x3, micro-g x3, body axes) is the optimiser's variable: the bias "
                  "compensation the calibration KF starts from; the reported biases "
                  "(gyro_bias_deg_per_h, accel_bias_ug) are the calibration pass's output from "
                  "it, x plus the KF's corrections, which is what the navigation uses",
    "direct": "x (deg/h x3, micro-g x3, body axes) is the optimiser's variable and the biases "
              "the navigation uses (direct form: no calibration pass); equal to the reported "
              "biases",
    "map": "x (deg/h x3, micro-g x3, body axes) is the optimiser's variable and the biases the "
           "navigation uses (map fits them directly, the KF's estimate as its prior); equal to "
           "the reported biases",
}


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


def jacobian_diagnostics(problem: Problem, y, n_runs: int = 64) -> dict:
    """What F informs about the biases the navigation uses at y, and their 1-sigma: the one
    Jacobian report of every optimiser result (:func:`kfjax.optimise.uncertainty.laplace_report`
    at ``b = calibrated_x(y)``: the whitened, prior-scaled singular values, the informed rank,
    the uninformed components, the Laplace sigma; ``map``'s problem adds its whitening and
    prior).  One forward-mode Jacobian of the navigation pass (6 columns) and, but for ``map``,
    ``n_runs`` Monte-Carlo navigation passes (:func:`kfjax.optimise.map.noise_whitening`)."""
    b = jnp.asarray(calibrated_x(problem.theta(jnp.asarray(y)), problem.data, problem.config))
    direct = Problem(data=problem.data, config=dataclasses.replace(problem.config, direct=True),
                     model=problem.model)
    J = np.asarray(nav_jacobian(direct, b))
    scale = prior_scale(problem.data.noise)
    labels = {}
    if problem.model != "biases":  # the larger theta: its names, the systematic KF's prior sigma
        scale = prior_sigma(problem.model, scale)
        labels = dict(names=theta_names(problem.model),
                      coordinates=problem.describe_y()[:problem.n_theta])
    if problem.residual_weight is not None:  # map: its own whitening (at its prior mean)
        weight = np.asarray(problem.residual_weight)
    else:
        weight, _, _ = noise_whitening(direct, b, n_runs=n_runs, jacobian=J, scale=scale,
                                       rcond=UNINFORMED_RCOND)
    prior = (None if problem.prior_sqrt_info is None
             else np.asarray(problem.prior_sqrt_info)[:N_BIAS, :N_BIAS])
    rep = laplace_report(J, weight, scale, np.asarray(b),
                         prior_sqrt_info=prior, **labels)
    rep["at"] = "the biases the navigation uses (calibrated_x)"
    return rep


_calibrated = eqx.filter_jit(calibrated_biases)
_calibrated_theta = eqx.filter_jit(calibrated_theta)


def calibrated_x(theta, data: LossData, config: LossConfig) -> np.ndarray:
    """The biases the navigation pass uses at ``theta`` (after the calibration pass; ``x`` itself
    in direct mode), (6,) in scaled units (deg/h, micro-g); for a theta of a larger model
    (:mod:`kfjax.objective.theta`) the whole theta the navigation uses (15 or 21, the biases
    calibrated, the scale factors and misalignments as given)."""
    if not hasattr(theta, "x") and np.shape(theta)[-1] != N_BIAS:  # LossParams: the biases
        return np.asarray(_calibrated_theta(theta, data, config))
    bg, ba = _calibrated(theta, data, config)
    return np.concatenate([np.asarray(bg), np.asarray(ba)]) / X_SCALE_SI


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
    diagnose: bool = True,
    map_options: dict | None = None,
    target_m: float | None = None,
    model: str = "biases",
    **solver_options,
) -> OptimiseResult:
    """Calibrate the biases by minimising F with ``method`` (:data:`METHODS`).

    **Arguments:** ``data``/``config`` (from :func:`kfjax.build_loss_data`; ``config.direct``
    selects F without the calibration pass), ``x0`` (start, scaled units; default 0 as the paper),
    ``max_steps`` (default 5000 for the first-order methods, 100 for the others), ``fd``
    ("vmap" or "sequential": ``adagrad-fd``'s 7 evaluations batched or one after the other),
    ``learn_noise`` (also fit the KF's ARW and VRW in log form, or a tuple of
    :data:`kfjax.objective.loss.LOG_NOISE_FIELDS`), ``progress`` (None: a bar on a terminal only),
    ``diagnose`` (the result's own uncertainty, :func:`jacobian_diagnostics`: one forward-mode
    Jacobian of the navigation pass; ``map`` always), ``map_options``
    (:func:`kfjax.optimise.map_problem` keywords), solver options (e.g. ``eta``, ``step_size``,
    ``rtol``), ``target_m`` (stop once F <= it), ``model`` (``"biases"``, the six; ``"accel"`` or
    ``"full"``: theta with the scale factors and misalignments of :mod:`kfjax.objective.theta`,
    F's navigation compensated by all of them; not with ``map`` or ``learn_noise``).
    **Returns:** :class:`OptimiseResult`; ``extra["calibrated_x"]`` the biases the navigation
    uses (after the calibration pass from the estimate; equal to ``x`` in direct mode),
    ``extra["map"]`` the prior and weighting, ``extra["x_meaning"]`` what ``x`` is
    (:data:`X_MEANING`); with ``diagnose``: ``extra["jacobian"]`` the report of
    :func:`jacobian_diagnostics`, ``extra["sigma_x"]`` its 1-sigma of the biases the navigation
    uses (6, deg/h and micro-g; None where F does not inform the component), ``extra["uninformed"]``
    the components F does not inform (names from eps_x ... nab_z) and ``extra["sigma_source"]``
    (:data:`SIGMA_SOURCE`).  No KF sigma is copied onto the result.  A larger ``model`` adds
    ``extra["model"]``, ``extra["theta"]`` (the estimate, 15 or 21 values in
    ``extra["theta_names"]``' units: deg/h, micro-g, ppm, arcsec; ``result.x`` stays its six
    biases) and ``calibrated_x``, ``sigma_x``, ``uninformed`` over all of theta.
    """
    t0 = time.perf_counter()
    if model != "biases" and method == "gauss-newton" and "rcond" not in solver_options:
        solver_options = dict(solver_options, rcond=LARGE_MODEL_RCOND)
    solver = make_solver(method, fd=fd, **solver_options)
    problem = problem_for(data, config, learn_noise, model=model)
    check_loss_inputs(problem.y0(x0)[:problem.n_theta], data)
    extra = {}
    if model != "biases":
        if method == "map":
            raise ConfigError(f"map fits the six biases with the KF's prior; model {model!r} is "
                              "for the other methods")
        extra["model"] = model
        extra["theta_names"] = list(theta_names(model))
    if method == "map":
        if problem.noise_fields:
            raise ConfigError("map fits the biases the navigation uses directly, with the KF's "
                              "estimate as prior; it does not learn noise (drop --learn-noise)")
        problem, extra["map"] = map_problem(problem, **(map_options or {}))
        if x0 is None:
            x0 = np.asarray(problem.prior_mean[:6])
    res = run_solver(solver, problem, problem.y0(x0), method=method, max_steps=max_steps,
                     progress=progress, target_m=target_m)
    extra["x_meaning"] = X_MEANING["map" if method == "map" else
                                   "direct" if config.direct else "through-kf"]
    if (diagnose or method == "map") and np.all(np.isfinite(res.y)):
        rep = jacobian_diagnostics(problem, res.y)
        res.evaluations["jacobian"] += 1
        extra["jacobian"] = rep
        extra["sigma_x"] = rep["sigma"]
        extra["uninformed"] = rep["uninformed"]
        extra["sigma_source"] = SIGMA_SOURCE["map" if method == "map" else "fit"]
    extra["calibrated_x"] = calibrated_x(problem.theta(jnp.asarray(res.y)), data,
                                         problem.config).tolist()
    if model != "biases":
        extra["theta"] = np.asarray(res.y[:problem.n_theta]).tolist()
    res.extra.update(extra)
    res.wall_time_s = time.perf_counter() - t0
    return res
