"""An optimiser result's own uncertainty: the Gauss-Newton / Laplace posterior of the biases the
navigation uses, and the directions F does not inform.

**What is estimated.**  Every optimiser reports ``b``: the six biases the navigation pass is
compensated with (``[eps (deg/h), nab (micro-g)]``, body axes; ``x`` itself in the direct form and
for ``map``, the calibration pass's output from ``x`` otherwise).  The posterior is taken over b,
with ``J = dr/db`` the forward-mode Jacobian of F's navigation residuals at b (the navigation pass
only: 6 columns), so its sigma sit beside the biases `kfjax navigate --biases` applies.  In the
form through the KF, the calibration log's information is not part of it: that form uses the KF as
a map from x to b, not as a prior, and no KF sigma is copied onto the result.

**Whitening.**  The residuals are the horizontal position errors ``r_k`` (m) of the navigation
pass, ``F^2 = sum r^2`` over the scaled vector (:func:`kfjax.objective.loss.residual_vector`).  A
Laplace posterior ``s^2 (J^T J)^-1`` with ``s^2 = |r|^2 / (m - p)`` assumes m independent
residuals; static-navigation position errors are correlated over the whole log (a drift and a
Schuler oscillation driven by angle and velocity random walk) and shaped much like the bias
signatures, so a fit absorbs most of the noise and the residual left says little about it
(measured on the paper's 10-minute navigation log at 2 Hz: Gauss-Newton in the direct form ends at
F = 0.015 m; with an effective sample count from the residuals' autocorrelation, sigma 10-20x too
small through the KF).  So the residuals are whitened as ``map`` whitens them
(:func:`kfjax.optimise.map.noise_whitening`): projected on the bias signatures (``J+ r``, the
least-squares biases) and whitened by the covariance ``C`` of that projection under the
calibration KF's white ARW/VRW noise, measured by Monte Carlo (64 navigation passes of the log
plus noise).  That is the sampling covariance of the least-squares biases: no independence
assumption and no truth, but the KF's noise model (white noise only: bias instability and
vibration are not in it, so with a noise model below the log's the sigma are too small)::

    Cov(b) = ((W J)^T (W J))^+ = C  over what F sees,   W = C^-1/2 J+,

and ``map`` adds its KF prior, ``Cov(b) = ((W J)^T (W J) + P_kf^-1)^-1``.

**Uninformed directions and components.**  The whitened information ``A^T A`` (A the whitened
Jacobian, stacked with the prior's square-root information for ``map``) is scaled by the
calibration KF's bias prior sigma ``D`` (``data.noise.gyro_bias0_sigma_rad_per_s``,
``accel_bias0_sigma_m_per_s2``); its singular values ``s_i`` are then 1 / (the posterior sigma
along direction i, in prior sigma).  A direction is uninformed when ``s_i < 1 /``
:data:`UNINFORMED_SIGMA_RATIO` (its sigma above half the prior: the KF's own "resolved" rule,
``kfjax.filter.two_position``); one with ``s_i <`` :data:`UNINFORMED_RCOND` ``* s_max`` is not seen
at all, and its sigma is taken as the larger of the prior and the estimate's own excursion along it
(F leaves the estimate anywhere there).  The covariance is the inverse over the directions seen
plus that term, so a component's marginal sigma includes what it shares with a weak direction (on
the paper's 10-minute static navigation log, eps_x and eps_y trade against eps_z through the
heading error: a fit that parks eps_z at 5 deg/h moves eps_x by 0.09 deg/h at an unchanged F).
A component (eps_x ... nab_z) is uninformed when its marginal sigma exceeds
:data:`UNINFORMED_SIGMA_RATIO` of its prior sigma (or at least :data:`UNINFORMED_SHARE` of it lies
in directions not seen at all: sigma null).  `kfjax navigate --biases` does not apply the
uninformed components unless ``--apply-all``.
"""

from __future__ import annotations

import numpy as np

from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.kalman import BIAS_NAMES as BIAS_NAMES

#: A direction is uninformed when its posterior sigma exceeds this fraction of the calibration
#: KF's bias prior sigma (whitened, prior-scaled singular value below 1 / 0.5 = 2).
UNINFORMED_SIGMA_RATIO = 0.5
#: ...or when its prior-scaled singular value is below this fraction of the largest one (a
#: direction F cannot see at all, whatever the noise: nab_z in a static horizontal-position loss).
UNINFORMED_RCOND = 1e-6
#: A component is uninformed when at least this share of it (squared loading, prior-scaled) lies
#: in the uninformed directions.
UNINFORMED_SHARE = 0.5
#: Scaled units (deg/h, micro-g) to SI.
_SCALE_SI = np.array([DEG_PER_H] * 3 + [UG] * 3)


def prior_scale(noise) -> np.ndarray:
    """(6,) the calibration KF's bias prior 1-sigma in scaled units (deg/h x3, micro-g x3): the
    yardstick of the uninformed rule."""
    return np.concatenate([np.asarray(noise.gyro_bias0_sigma_rad_per_s, np.float64),
                           np.asarray(noise.accel_bias0_sigma_m_per_s2, np.float64)]) / _SCALE_SI


def laplace_report(jacobian, weight, scale, b, *, prior_sqrt_info=None, names=None,
                   coordinates=None) -> dict:
    """The posterior of b and the uninformed components (module docstring).

    **Arguments:** ``jacobian`` (m, 6) ``dr/db`` of the scaled navigation residual vector (m per
    scaled unit), ``weight`` (k, m) the residuals' whitening (``C^-1/2 J+``,
    :func:`kfjax.optimise.map.noise_whitening`), ``scale`` (6,) the prior sigma yardstick
    (:func:`prior_scale`), ``b`` (6,) the estimate (scaled units); ``map``: ``prior_sqrt_info``
    (6, 6) its KF prior's ``L^-1`` (scaled units).  A theta of a larger model
    (:mod:`kfjax.objective.theta`: biases, scale factors in ppm, misalignments in arcsec): n
    columns, ``scale`` (n,) (:func:`kfjax.objective.theta.prior_sigma`), ``names`` (n,) its
    component names and ``coordinates`` (n,) their labels with units; the rule is the same.
    **Returns:** a dict (JSON-ready): ``sigma`` (6, scaled units; None for a component F does not
    see at all), ``sigma_over_prior``, ``covariance`` (6, 6, scaled units), ``uninformed``
    (names), ``singular_values`` (whitened, prior-scaled, strongest first: 1 / the sigma along
    each direction in prior sigma), ``direction_sigma_over_prior``, ``informed_directions`` /
    ``uninformed_directions`` (unit vectors over the prior-scaled biases), ``rank`` (informed
    directions), ``numerical_rank`` (directions seen at all), ``rcond``, ``sigma_ratio``,
    ``condition_number`` (of the whitened prior-scaled Jacobian), ``sensitivity_m_per_unit``
    (the norm of each column of J: metres of RMSE change per scaled unit, to first order),
    ``prior_scale``, ``rule``.
    """
    J = np.asarray(jacobian, np.float64)
    W = np.asarray(weight, np.float64)
    ok = np.all(np.isfinite(J), axis=1)
    J, W = J[ok], W[:, ok]
    scale = np.asarray(scale, np.float64)
    out = {"sensitivity_m_per_unit": np.linalg.norm(J, axis=0).tolist()}
    A = W @ J
    rule = ("Laplace posterior over the biases navigate applies: the navigation residuals "
            "projected on the bias signatures and whitened by their Monte-Carlo noise covariance "
            "(the KF's ARW/VRW)" + (", plus map's KF prior" if prior_sqrt_info is not None else
                                    ", no prior (no KF sigma)"))
    if prior_sqrt_info is not None:
        A = np.vstack([A, np.asarray(prior_sqrt_info, np.float64)])
    As = A * scale  # prior-scaled: singular values in 1 / (prior sigma)
    _, sv, Vt = np.linalg.svd(As, full_matrices=True)
    sv = np.concatenate([sv, np.zeros(Vt.shape[0] - sv.size)])  # fewer rows than 6: null ones
    numeric = sv > UNINFORMED_RCOND * sv[0] if sv[0] > 0 else np.zeros(sv.shape, bool)
    informed = numeric & (sv >= 1.0 / UNINFORMED_SIGMA_RATIO)
    Vn, Vz = Vt[numeric], Vt[~numeric]
    # the covariance in prior-scaled coordinates: the inverse over what F sees at all, plus, along
    # each direction it cannot see, the larger of the prior (1) and the estimate's own excursion
    exc = Vz @ (np.asarray(b, np.float64) / scale) if Vz.size else np.zeros(0)
    cov_s = Vn.T @ np.diag(1.0 / sv[numeric] ** 2) @ Vn \
        + Vz.T @ np.diag(np.maximum(1.0, exc**2)) @ Vz
    cov = cov_s * np.outer(scale, scale)
    sig = np.sqrt(np.diag(cov))
    null_share = np.sum(Vz**2, axis=0)
    names = BIAS_NAMES if names is None else tuple(names)
    n = len(names)
    uninformed = [names[i] for i in range(n)
                  if sig[i] > UNINFORMED_SIGMA_RATIO * scale[i]
                  or null_share[i] >= UNINFORMED_SHARE]
    sigma = [None if null_share[i] >= UNINFORMED_SHARE else float(sig[i]) for i in range(n)]
    if coordinates is None:
        coordinates = ["eps_x (deg/h)", "eps_y (deg/h)", "eps_z (deg/h)",
                       "nab_x (micro-g)", "nab_y (micro-g)", "nab_z (micro-g)"]
    out.update(
        coordinates=list(coordinates),
        sigma=sigma,
        sigma_over_prior=dict(zip(names, (sig / scale).tolist(), strict=True)),
        uninformed=uninformed,
        singular_values=sv.tolist(),
        direction_sigma_over_prior=[float(1.0 / v) if v > 0 else None for v in sv],
        condition_number=float(sv[0] / sv[-1]) if sv[-1] > 0 else float("inf"),
        rank=int(informed.sum()),
        numerical_rank=int(numeric.sum()),
        rcond=UNINFORMED_RCOND,
        sigma_ratio=UNINFORMED_SIGMA_RATIO,
        informed_directions=Vt[informed].tolist(),
        uninformed_directions=Vt[~informed].tolist(),
        covariance=cov.tolist(),
        prior_scale=scale.tolist(),
        rule=rule + (f"; a component is uninformed when its marginal sigma exceeds "
                     f"{UNINFORMED_SIGMA_RATIO} of the calibration KF's bias prior sigma, a "
                     f"direction when its sigma does (whitened prior-scaled singular value below "
                     f"{1 / UNINFORMED_SIGMA_RATIO:g}); directions below {UNINFORMED_RCOND:g} of "
                     "the largest singular value are not seen at all (sigma: the prior or the "
                     "estimate's excursion along them, whichever is larger; null for a component "
                     f">= {UNINFORMED_SHARE} in them)"),
    )
    return out
