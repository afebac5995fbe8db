"""``map``: a regularised least-squares fit: the KF's estimate and covariance as the prior, the
navigation residuals as the data term.

Objective (minimised with Levenberg-Marquardt on the stacked residual vector)::

    J(b) = |C^-1/2 J+ r(b)|^2  +  (b - b_kf)^T P_kf^-1 (b - b_kf)

over the biases ``b`` the navigation is compensated with (F's direct form, whatever the
``direct`` switch of the configuration says): through the calibration pass the KF re-estimates
every bias it observes whatever x is, so x could only act on the log through what the KF cannot
see, and a fit through it pushes those directions (eps_z) to absorb errors that lie in the others
(measured: eps_z 10 sigma off).  Fitting b itself lets the data and the prior meet on each
direction.

- **Prior**: ``y_kf`` the calibration KF's estimate from x = 0 (the paper's two-position result)
  and ``P_kf`` its 6x6 bias covariance (scaled units, correlations kept); along what the KF cannot
  observe (eps_z in a turn about the vertical) ``P_kf`` is still its prior, so the navigation log is
  free to inform it.  Learned log-noise parameters get a prior sigma of ln(10) around the data's
  values.
- **Residual weighting**: the navigation residuals of one static log are not n independent
  samples.  Their noise part is one realisation of a drift driven by angle and velocity random walk
  (a few slow modes below the Schuler frequency), correlated over the whole log and shaped much
  like the bias signatures themselves; weighting each sample as an independent observation (plain
  least squares with a per-sample sigma) makes the log n times more informative than it is, and
  the fit then follows the noise (measured: accelerometer guesses of 10^4 micro-g, F below its own
  noise floor).  So the residuals are projected onto the bias signatures and whitened by the
  noise's own covariance there: with ``J`` the Jacobian of the residuals at ``b_kf`` and ``J+`` its
  (truncated) pseudo-inverse, ``J+ r(b)`` is the least-squares estimate of ``b - b_ols`` and its
  noise covariance ``C = J+ Sigma J+^T`` is measured by Monte Carlo: ``n_runs`` draws of white
  noise of the KF's own ARW/VRW added to the log, navigated (the navigation pass only), projected.
  The data term is ``|C^-1/2 J+ r(b)|^2 = (b - b_ols)^T C^-1 (b - b_ols)``: no independence
  assumption, no truth needed (it holds on a user's log), and directions the log does not inform
  (rank of J) drop out and keep the prior.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.filter.kalman import kalman_filter
from kfjax.objective.loss import X_SCALE_SI, residual_vector
from kfjax.optimise._problem import Problem, nav_jacobian


@eqx.filter_jit
def kf_prior(problem: Problem):
    """``(y_kf (6,), P_kf (6, 6))``: the calibration KF's estimate from x = 0 and its bias
    covariance, scaled units (deg/h, micro-g)."""
    d, c = problem.data, problem.config
    res = kalman_filter(d.cal, d.noise, c.kalman, jnp.zeros(3), jnp.zeros(3))
    b = jnp.concatenate([res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2]) / X_SCALE_SI
    P = res.P[6:, 6:] / jnp.outer(X_SCALE_SI, X_SCALE_SI)
    return b, 0.5 * (P + P.T)


@eqx.filter_jit
def _noise_residuals(x, r0, data, cfg, key):
    """Residual vector of the log plus one draw of white ARW/VRW noise, minus that of the log."""
    k1, k2 = jax.random.split(key)
    shape = data.nav.dtheta_rad.shape
    sd = jnp.sqrt(data.nav.dt_s)
    nav = eqx.tree_at(
        lambda n: (n.dtheta_rad, n.dv_m_per_s), data.nav,
        (data.nav.dtheta_rad + data.noise.arw * sd * jax.random.normal(k1, shape),
         data.nav.dv_m_per_s + data.noise.vrw * sd * jax.random.normal(k2, shape)))
    return residual_vector(x, eqx.tree_at(lambda t: t.nav, data, nav), cfg) - r0


_residual_vector = eqx.filter_jit(residual_vector)


def noise_residual_draws(problem: Problem, x, n_runs: int = 64, seed: int = 0) -> np.ndarray:
    """(n_runs, m): the noise-driven part of the residual vector under the KF's white-noise model
    (the navigation of the log plus white ARW/VRW noise minus the navigation of the log,
    compensated by ``x``; the navigation pass only)."""
    d = problem.data
    cfg = dataclasses.replace(problem.config, direct=True)
    x = jnp.asarray(x, jnp.float64)
    r0 = _residual_vector(x, d, cfg)
    keys = jax.random.split(jax.random.PRNGKey(seed), n_runs)
    return np.stack([np.asarray(_noise_residuals(x, r0, d, cfg, k)) for k in keys])


def noise_whitening(direct: Problem, b, *, n_runs: int = 64, seed: int = 0,
                    rcond: float = 1e-10, jacobian=None,
                    scale=None) -> tuple[np.ndarray, np.ndarray, dict]:
    """``(weight (k, m), C (6, 6), info)``: the whitening of the navigation residuals on the bias
    signatures at ``b`` (module docstring): ``J+`` the truncated pseudo-inverse of the residuals'
    Jacobian at b (``rcond`` relative), ``C = cov(J+ r_noise)`` over ``n_runs`` Monte-Carlo
    draws of the KF's white ARW/VRW noise (scaled units^2: the sampling covariance of the
    least-squares biases under that noise), ``weight = C^-1/2 J+``.  ``direct``: a problem in F's
    direct form; ``jacobian``: its navigation Jacobian at b when already computed; ``scale`` (6,):
    work in the coordinates ``b / scale`` (rcond relative there; C then in those coordinates, and
    ``weight @ J * scale`` the whitened Jacobian over them), so that no unit dominates.  ``info``:
    ``noise_floor_m`` (the predicted noise-only RMSE), ``informed`` (6, bool: coordinates in J's
    row space), ``J``, ``draws``."""
    b = jnp.asarray(b, jnp.float64)
    J = np.asarray(nav_jacobian(direct, b) if jacobian is None else jacobian)
    if scale is not None:
        J = J * np.asarray(scale, np.float64)
    U, s, Vt = np.linalg.svd(J, full_matrices=False)
    keep = s > rcond * s[0]
    J_pinv = (Vt[keep].T / s[keep]) @ U[:, keep].T  # (6, m)
    draws = noise_residual_draws(direct, b, n_runs=n_runs, seed=seed)
    proj = draws @ J_pinv.T  # (n_runs, 6): noise-only least-squares bias estimates
    C = proj.T @ proj / n_runs
    wc, Vc = np.linalg.eigh(0.5 * (C + C.T))
    good = wc > 1e-12 * wc.max()
    whiten = (Vc[:, good] / np.sqrt(wc[good])).T  # (k, 6)
    info = {"noise_floor_m": float(np.sqrt(np.mean(np.sum(draws**2, axis=1)))),
            "informed": np.linalg.norm(Vt[keep], axis=0) > 1e-3, "rank": int(keep.sum()),
            "J": J}
    return whiten @ J_pinv, C, info


def map_problem(problem: Problem, *, n_runs: int = 64, seed: int = 0,
                rcond: float = 1e-10) -> tuple[Problem, dict]:
    """The regularised problem of the module docstring: ``(problem with prior and residual
    weight, info)``; ``info`` holds ``prior_x``, ``prior_sigma``, ``noise_floor_m`` (the predicted
    noise-only RMSE), ``data_sigma`` (the log's own 1-sigma on each bias, inf where it informs
    none) and the rule, for the JSON."""
    y_kf, P_kf = (np.asarray(a) for a in kf_prior(problem))
    # L^-1 with P = L L^T, through the eigen-decomposition (robust to a tiny eigenvalue)
    w, V = np.linalg.eigh(P_kf)
    w = np.maximum(w, 1e-30 * w.max())
    sqrt_info = (V / np.sqrt(w)).T
    direct = dataclasses.replace(problem, config=dataclasses.replace(problem.config, direct=True))
    weight, C, w_info = noise_whitening(direct, y_kf, n_runs=n_runs, seed=seed, rcond=rcond)
    out = dataclasses.replace(
        direct, prior_mean=jnp.asarray(y_kf),
        prior_sqrt_info=jnp.asarray(sqrt_info), residual_weight=jnp.asarray(weight))
    informed = w_info["informed"]
    data_sigma = np.where(informed, np.sqrt(np.maximum(np.diag(C), 0.0)), np.inf)
    info = {
        "prior_x": y_kf.tolist(),
        "prior_sigma": np.sqrt(np.diag(P_kf)).tolist(),
        "noise_floor_m": w_info["noise_floor_m"],
        "data_sigma": data_sigma.tolist(),
        "informed_rank": w_info["rank"],
        "n_runs": n_runs,
        "residual_weighting": "residuals projected on the bias signatures (J+ r) and whitened by "
                              "their Monte-Carlo noise covariance (KF's ARW/VRW): the log's "
                              "samples are correlated, not independent",
    }
    return out, info
