"""Systematic calibration: a Kalman filter over rotation sequences that estimates the gyro and
accelerometer scale factors and misalignments besides the six biases.

**Models** (``kfjax calibrate LOG --method kf --model biases|accel|full``)::

    biases  the 12-state filter of :mod:`kfjax.filter.kalman`, unchanged (this module is not used)
    accel   12 + accelerometer scale (3) + accelerometer misalignment (6)              = 21 states
    full    12 + gyro scale (3) + gyro misalignment (6)
               + accelerometer scale (3) + accelerometer misalignment, lower form (3)  = 27 states
    full30  12 + gyro (3 + 6) + accelerometer (3 + 6)                                  = 30 states
            (for the observability analysis: three directions of it are not separable)

The error convention is :mod:`kfjax.core.sensor_errors`: each triad reads
``y = (I + K) x + b + noise``, ``K = diag(s) + M``, the six misalignments ordered
(xy, xz, yx, yz, zx, zy) = M[0,1], M[0,2], M[1,0], M[1,2], M[2,0], M[2,1].

**Which frame is the body.**  The filter has no attitude reference but its initial attitude: the
body frame is what the sensors define.  In ``accel`` the gyros carry no scale or misalignment
states, so the gyro triad is the body frame and all six accelerometer misalignments (the triad's
non-orthogonality *and* its rotation against the gyro triad) are estimated.  In ``full`` both
triads carry misalignments; a common small rotation ``delta`` of both triads against the body
(``M_g -> M_g + [delta x]``-type antisymmetric parts on both, attitude error ``C delta``) changes
no measurement, so 3 of the 12 misalignments are not separable (``full30`` shows it: the
observability analysis finds three unobservable directions and no misalignment resolved).  ``full``
therefore fixes the accelerometer's upper terms (xy, xz, yz) at zero, as PSINS' systematic
calibration does: the accelerometer x axis and the accelerometer xy plane define the body frame,
and the gyros keep all six.  Truth in another frame is mapped to this one by
:func:`lower_triangular_frame`.

**Error dynamics** (``phi`` and feedback as :mod:`kfjax.filter.kalman`; ``dK = K - K_hat`` the
remaining error of the running compensation ``x_hat = (I + K_hat)^-1 (y - b_hat)``)::

    phi' = -(w_ie^n x) phi - C_bn (eps + dK_g w_ib^b)
    dv'  =  (f^n x) phi    + C_bn (nab + dK_a f^b)
    eps' = nab' = dK' = 0

``dK w`` is linear in the estimated components: ``J(w) theta`` with column ``(i, j)`` equal to
``e_i w_j`` (a scale factor is ``(i, i)``).

**Mechanisation between updates.**  A KF step of ``d`` IMU samples is a scan over its samples:
each sample is compensated by the running estimate (biases and ``K``, exactly) and mechanised as a
one-sample strapdown update, so the body may turn between two updates about any axis.  The
transition of the step is the product of the per-sample second-order transitions,
``Phi_i = I + F_i dt + (F_i dt)^2 / 2`` with ``F_i`` at that sample's attitude, specific force and
rate (only its first six rows are carried: ``[A, B]``, the error parameters are constant).

**Where F is built** (``linearise="nominal"``, default, as :mod:`kfjax.filter.kalman`): inside a
static segment after its first KF step the attitude is held at its value at that step, with
``f^n = -g^n``, ``f^b = C^T f^n``, ``w^b = C^T w_ie^n``; during turns the mechanised attitude and
the compensated samples are used.

**Noise** as the 12-state filter (:class:`~kfjax.filter.kalman.KalmanNoise`, density form,
``R = r^2 / T_kf``); the priors of the new states come from :class:`SystematicPrior` (ppm,
arcsec).  Everything runs in one ``lax.scan`` (float64) and is jit-able.
"""

from __future__ import annotations

import dataclasses
import time
import warnings
from typing import Literal

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError, NumericalError
from kfjax.core.rotation import dcm_from_rotvec
from kfjax.core.scan import checkpointed_scan
from kfjax.core.sensor_errors import (
    MISALIGNMENT_NAMES,
    MISALIGNMENT_ORDER,
    PPM,
)
from kfjax.core.units import ARCSEC, DEG_PER_H, UG
from kfjax.filter.kalman import CalData, KalmanNoise, _finite_all, _update_velocity_fast
from kfjax.filter.systematic_model import (  # noqa: F401  (kfjax.filter.systematic.X keeps working)
    ANALYSIS_MODELS,
    BIAS_STATES,
    DEFAULT_MISALIGNMENT_PRIOR_ARCSEC,
    DEFAULT_SCALE_PRIOR_PPM,
    MODELS,
    SystematicPrior,
    error_rows,
    inv3,
    matrix_from_terms,
    model_terms,
    n_states,
    state_names,
    term_jacobian,
)
from kfjax.nav.strapdown import (
    NavState,
    StrapdownConfig,
    _mm,
    _mm3,
    _rodrigues,
    accumulate_increments,
    require_float64,
    static_state,
    strapdown_update,
)


class SystematicConfig(eqx.Module):
    """Static options of the systematic-calibration filter (changing one recompiles).

    - ``model``: ``"accel"``, ``"full"`` or ``"full30"`` (module docstring).
    - ``kf_decimation``: IMU samples per KF step (each mechanised on its own).
    - ``feedback``: fraction of the estimate fed back per step (1 closed loop).
    - ``linearise``: ``"nominal"`` or ``"estimated"`` (as
      :class:`~kfjax.filter.kalman.KalmanConfig`).
    - ``coning_sculling``: the two-sample terms of the per-sample update.
    - ``store_history``: per-step estimates and sigmas (n_states + 6 + ... floats a step).
    - ``checkpoint``, ``unroll``: see :func:`kfjax.core.scan.checkpointed_scan`.
    """

    model: str = eqx.field(static=True, default="accel")
    kf_decimation: int = eqx.field(static=True, default=1)
    feedback: float = eqx.field(static=True, default=1.0)
    linearise: Literal["nominal", "estimated"] = eqx.field(static=True, default="nominal")
    coning_sculling: bool = eqx.field(static=True, default=True)
    store_history: bool = eqx.field(static=True, default=False)
    checkpoint: int | str | None = eqx.field(static=True, default="auto")
    unroll: int = eqx.field(static=True, default=1)

    def __check_init__(self):
        if self.model not in ANALYSIS_MODELS or self.model == "biases":
            raise ConfigError(f"the systematic filter's model must be accel, full or full30, got "
                              f"{self.model!r} (biases is kfjax.filter.kalman's 12-state filter)")
        if not (isinstance(self.kf_decimation, int) and self.kf_decimation >= 1):
            raise ConfigError(f"kf_decimation must be a positive int, got {self.kf_decimation!r}")
        if not (0.0 <= float(self.feedback) <= 1.0):
            raise ConfigError(f"feedback must be in [0, 1], got {self.feedback!r}")
        if self.linearise not in ("nominal", "estimated"):
            raise ConfigError(f"linearise must be 'nominal' or 'estimated', got {self.linearise!r}")

    def strapdown(self) -> StrapdownConfig:
        return StrapdownConfig(attitude_update="exact", coning_sculling=self.coning_sculling,
                               vertical_channel="free", decimation=1, checkpoint=None)


class SystematicResult(eqx.Module):
    """Output of :func:`systematic_filter` (SI, body axes).

    ``gyro_bias_rad_per_s``/``accel_bias_m_per_s2`` (3,); ``K_g``/``K_a`` (3, 3) the calibrated
    error matrices (dimensionless, the convention's ``K``); ``sigma`` (n,) the 1-sigma of every
    state (SI: rad, m/s, rad/s, m/s^2, dimensionless); ``P`` (n, n) the final covariance; ``x``
    the remaining state; ``C_bn``, ``vel_enu_m_per_s`` the final navigation; ``bad_step`` the first
    non-finite KF step (-1 if none); ``nis_sum``/``n_updates`` (3 degrees of freedom per update);
    ``history``: per-step ``t_s``, ``theta`` (n_kf, n - 6) the calibrated parameters (biases then
    K terms), ``sigma`` (n_kf, n), or None.
    """

    gyro_bias_rad_per_s: jax.Array
    accel_bias_m_per_s2: jax.Array
    K_g: jax.Array
    K_a: jax.Array
    sigma: jax.Array
    P: jax.Array
    x: jax.Array
    C_bn: jax.Array
    vel_enu_m_per_s: jax.Array
    bad_step: jax.Array
    nis_sum: jax.Array
    n_updates: jax.Array
    history: dict | None = None


# --------------------------------------------------------------------------------------------
# the filter


def _rotated_body(nav: NavState, jump) -> NavState:
    return NavState(_mm3(nav.C_bn, jump), nav.vel_enu_m_per_s, nav.lat0_rad, nav.lon0_rad,
                    nav.dlat_rad, nav.dlon_rad, nav.height_m)


def systematic_filter(data: CalData, noise: KalmanNoise, prior_sigma,
                      config: SystematicConfig = SystematicConfig(), gyro_bias0_rad_per_s=None,
                      accel_bias0_m_per_s2=None, K_g0=None, K_a0=None) -> SystematicResult:
    """Run the closed-loop systematic-calibration filter over ``data`` (pure; jit-able).

    **Arguments:** ``data`` (:class:`~kfjax.filter.kalman.CalData`), ``noise``
    (:class:`~kfjax.filter.kalman.KalmanNoise`: densities, attitude/velocity/bias priors),
    ``prior_sigma`` (n - 12,): the new states' prior 1-sigma, dimensionless
    (:meth:`SystematicPrior.state_sigma`),
    ``config`` (:class:`SystematicConfig`), the initial compensation (prior mean): biases (3,)
    SI each and ``K_g0``/``K_a0`` (3, 3) (default zero).

    **Returns:** :class:`SystematicResult`.  Non-finite values do not raise here; ``bad_step``
    says where (:func:`check_finite_systematic` raises).
    """
    require_float64(data.dtheta_rad, data.dv_m_per_s, data.C_bn0, what="calibration data")
    model = config.model
    gt, at = model_terms(model)
    ng, na = len(gt), len(at)
    n = 12 + ng + na
    d = config.kf_decimation
    n_kf = data.hold.shape[0]
    dt = data.dt_s
    T = dt * d
    sd = config.strapdown()
    f64 = jnp.float64
    zeros = jnp.zeros(3, f64)
    bg0 = zeros if gyro_bias0_rad_per_s is None else jnp.asarray(gyro_bias0_rad_per_s, f64)
    ba0 = zeros if accel_bias0_m_per_s2 is None else jnp.asarray(accel_bias0_m_per_s2, f64)
    Kg0 = jnp.zeros((3, 3), f64) if K_g0 is None else jnp.asarray(K_g0, f64)
    Ka0 = jnp.zeros((3, 3), f64) if K_a0 is None else jnp.asarray(K_a0, f64)
    bias0 = jnp.concatenate([bg0, ba0])

    nav0 = static_state(data.C_bn0, data.lat_rad, data.lon_rad, data.height_m)
    sig0 = jnp.concatenate([noise.phi0_sigma_rad, noise.dv0_sigma_m_per_s,
                            noise.gyro_bias0_sigma_rad_per_s, noise.accel_bias0_sigma_m_per_s2,
                            jnp.asarray(prior_sigma, f64).reshape(n - 12)])
    P0 = jnp.diag(sig0**2)
    qdiag = jnp.concatenate([noise.process_density(), jnp.zeros(n - 12, f64)])
    half_q = jnp.diag(0.5 * T * qdiag)
    R = jnp.eye(3) * noise.vel_meas_var(T)
    fb = float(config.feedback)
    steps = (data.dtheta_rad.reshape(n_kf, d, 3), data.dv_m_per_s.reshape(n_kf, d, 3))
    eye6 = jnp.eye(6, dtype=f64)

    def compensate(bias, Kg, Ka, th, v):
        th = _mm(inv3(jnp.eye(3, dtype=f64) + Kg), th - bias[:3] * dt)
        v = _mm(inv3(jnp.eye(3, dtype=f64) + Ka), v - bias[3:] * dt)
        return th, v

    prev0 = compensate(bias0, Kg0, Ka0, data.dtheta_rad[0], data.dv_m_per_s[0])

    def step(carry, inp):
        nav, prev, x, P, bias, Kg, Ka, C_lin, k, bad, nis_sum = carry
        (th_raw, v_raw), hold, jump, jvar = inp
        nav = _rotated_body(nav, jump)
        held = (hold > 0.5) if config.linearise == "nominal" else jnp.asarray(False)
        Ainv_g = inv3(jnp.eye(3, dtype=f64) + Kg)
        Ainv_a = inv3(jnp.eye(3, dtype=f64) + Ka)

        def sample(c, s):
            nav, prev, A, B = c
            th = _mm(Ainv_g, s[0] - bias[:3] * dt)
            v = _mm(Ainv_a, s[1] - bias[3:] * dt)
            phi_inc, dv_sf = accumulate_increments(th[None], v[None], prev[0], prev[1],
                                                   config.coning_sculling)
            C = nav.C_bn
            lat = nav.lat_rad
            w_ie = earth.earth_rate_n(lat)
            f_nom = -earth.gravity_n(lat, nav.height_m)
            Cl = jnp.where(held, C_lin, C)
            f_n = jnp.where(held, f_nom, _mm(C, dv_sf) / dt)
            w_b = jnp.where(held, _mm(Cl.T, w_ie), th / dt)
            f_b = jnp.where(held, _mm(Cl.T, f_nom), v / dt)
            F11, F12 = error_rows(model, Cl, f_n, w_ie, w_b, f_b)
            a = F11 * dt
            Ai = eye6 + a + 0.5 * _mm(a, a)
            Bi = F12 * dt + 0.5 * _mm(a, F12 * dt)
            A = _mm(Ai, A)
            B = _mm(Ai, B) + Bi
            nav = strapdown_update(nav, phi_inc, dv_sf, dt, sd)
            return (nav, (th, v), A, B), None

        c0 = (nav, prev, eye6, jnp.zeros((6, n - 6), f64))
        (nav, new_prev, A, B), _ = jax.lax.scan(sample, c0, (th_raw, v_raw))
        C_lin = jnp.where(hold > 0.5, C_lin, nav.C_bn)
        # Phi = [[A, B], [0, I]]
        Phi = jnp.concatenate([jnp.concatenate([A, B], axis=1),
                               jnp.concatenate([jnp.zeros((n - 6, 6), f64),
                                                jnp.eye(n - 6, dtype=f64)], axis=1)], axis=0)
        P = P + jnp.diag(jnp.zeros(n, f64).at[:3].set(jvar))
        P = _mm(Phi, _mm(P + half_q, Phi.T)) + half_q
        x = _mm(Phi, x)
        x, P, innov, S, S_inv, _ = _update_velocity_fast(x, P, nav.vel_enu_m_per_s, R)
        nis = jnp.sum(innov * _mm(S_inv, innov))
        if fb > 0.0:
            u = fb * x
            C_new = _mm3(_rodrigues(u[0:3]), nav.C_bn)
            nav = NavState(C_new, nav.vel_enu_m_per_s - u[3:6], nav.lat0_rad, nav.lon0_rad,
                           nav.dlat_rad, nav.dlon_rad, nav.height_m)
            bias = bias + u[6:12]
            Kg = Kg + matrix_from_terms(gt, u[12:12 + ng])
            Ka = Ka + matrix_from_terms(at, u[12 + ng:])
            x = x - u
        ok = _finite_all(x, P)
        bad = jnp.where((bad < 0) & ~ok, k, bad)
        out = None
        if config.store_history:
            theta = jnp.concatenate([bias + x[6:12],
                                     jnp.array([Kg[p] for p in gt] + [Ka[p] for p in at],
                                               f64).reshape(-1) + x[12:]])
            out = dict(theta=theta, sigma=jnp.sqrt(jnp.abs(jnp.diagonal(P))))
        return (nav, new_prev, x, P, bias, Kg, Ka, C_lin, k + 1, bad, nis_sum + nis), out

    carry0 = (nav0, prev0, jnp.zeros(n, f64), P0, bias0, Kg0, Ka0, nav0.C_bn, jnp.asarray(0),
              jnp.asarray(-1), jnp.zeros((), f64))
    xs = (steps, data.hold, data.jump, data.jump_phi_var_rad2)
    carry, hist = checkpointed_scan(step, carry0, xs, chunk=config.checkpoint,
                                    unroll=config.unroll)
    nav, _, x, P, bias, Kg, Ka, _, _, bad, nis_sum = carry
    total = bias + x[6:12]
    Kg = Kg + matrix_from_terms(gt, x[12:12 + ng])
    Ka = Ka + matrix_from_terms(at, x[12 + ng:])
    if hist is not None:
        hist = dict(hist)
        hist["t_s"] = T * jnp.arange(1, n_kf + 1, dtype=f64)
    return SystematicResult(
        gyro_bias_rad_per_s=total[:3], accel_bias_m_per_s2=total[3:], K_g=Kg, K_a=Ka,
        sigma=jnp.sqrt(jnp.abs(jnp.diagonal(P))), P=P, x=x,
        C_bn=dcm_from_rotvec(x[0:3]) @ nav.C_bn, vel_enu_m_per_s=nav.vel_enu_m_per_s - x[3:6],
        bad_step=bad, nis_sum=nis_sum, n_updates=jnp.asarray(n_kf), history=hist)


systematic_filter_jit = eqx.filter_jit(systematic_filter)


def check_finite_systematic(result: SystematicResult, data: CalData, config: SystematicConfig,
                            where: str = "") -> None:
    """Raise :class:`NumericalError` naming the KF step if the filter went non-finite."""
    b = int(np.asarray(result.bad_step))
    if b >= 0:
        t = (b + 1) * config.kf_decimation * float(np.asarray(data.dt_s))
        raise NumericalError(
            f"{where or 'systematic-calibration Kalman filter'}: state or covariance became "
            f"non-finite at KF step {b} (t = {t:.3f} s after the start); check the input for "
            "NaN/Inf or huge values and the noise parameters")


def lower_triangular_frame(K_g, K_a, iterations: int = 3):
    """Truth in another body frame as the ``full`` model estimates it: the small rotation
    ``R = exp([delta x])`` of the body frame (``x_b = R x_b'``) that makes the accelerometer's
    upper misalignments (xy, xz, yz) zero, and the error matrices in that frame,
    ``K' = (I + K) R - I`` (NumPy (3, 3) each).  Returns ``(K_g', K_a', R)``;
    ``C_bn' = C_bn R`` is the attitude of the new frame."""
    Kg = np.asarray(K_g, np.float64)
    Ka = np.asarray(K_a, np.float64)
    I3 = np.eye(3)
    R = I3.copy()
    for _ in range(iterations):
        Kap = (I3 + Ka) @ R - I3
        delta = np.array([Kap[1, 2], -Kap[0, 2], Kap[0, 1]])
        R = R @ np.asarray(dcm_from_rotvec(jnp.asarray(delta)))
    return (I3 + Kg) @ R - I3, (I3 + Ka) @ R - I3, R


# --------------------------------------------------------------------------------------------
# calibration from logs


#: The human names and units of the result keys beyond the six biases.
RESULT_KEYS = ("gyro_scale_ppm", "accel_scale_ppm", "gyro_misalignment_arcsec",
               "accel_misalignment_arcsec")
#: What each model's accelerometer misalignment form is, for the result file.
ACCEL_FORM = {
    "accel": "six-term: all six accelerometer misalignments against the gyro triad, which "
             "defines the body frame (the gyros carry no scale or misalignment states)",
    "full": "lower-triangular: yx, zx, zy estimated; xy, xz, yz fixed at 0 (the accelerometer x "
            "axis and xy plane define the body frame, as PSINS; the gyros keep all six)",
    "full30": "six-term on both triads: three of the twelve misalignments are not separable "
              "(a common rotation of both triads); see kfjax observability --model full30",
}


@dataclasses.dataclass(frozen=True)
class SystematicEstimate:
    """A systematic calibration (human units): the :class:`~kfjax.filter.two_position.
    BiasEstimate` of its biases (``bias``: values, sigma, resolution of the six biases) and the
    scale factors (ppm, (3,)) and misalignments (arcsec, (6,), the convention's order) of both
    triads with their 1-sigma (NaN where the model does not estimate a component: it is then
    held at its prior mean) and resolved flags, the model and its state names, the posterior
    sigma over the prior of every new state, and the structurally unobservable names."""

    model: str
    bias: object
    gyro_scale_ppm: np.ndarray
    accel_scale_ppm: np.ndarray
    gyro_misalignment_arcsec: np.ndarray
    accel_misalignment_arcsec: np.ndarray
    gyro_scale_sigma_ppm: np.ndarray
    accel_scale_sigma_ppm: np.ndarray
    gyro_misalignment_sigma_arcsec: np.ndarray
    accel_misalignment_sigma_arcsec: np.ndarray
    observable_gyro_scale: np.ndarray
    observable_accel_scale: np.ndarray
    observable_gyro_misalignment: np.ndarray
    observable_accel_misalignment: np.ndarray
    sigma_over_prior: dict
    resolution: dict
    state_names: tuple

    # the BiasEstimate's fields read through (calibrate's printing, navigate, F)
    def __getattr__(self, name):
        if name == "bias":
            raise AttributeError(name)
        return getattr(self.bias, name)

    def to_dict(self) -> dict:
        d = self.bias.to_dict()
        d["model"] = self.model

        def lst(a):
            return [float(v) if np.isfinite(v) else None for v in np.asarray(a, np.float64)]

        for key in RESULT_KEYS:
            d[key] = lst(getattr(self, key))
            unit = key.rsplit("_", 1)[1]
            d[key.replace(f"_{unit}", f"_sigma_{unit}")] = lst(
                getattr(self, key.replace(f"_{unit}", f"_sigma_{unit}")))
        for key in ("observable_gyro_scale", "observable_accel_scale",
                    "observable_gyro_misalignment", "observable_accel_misalignment"):
            d[key] = [bool(v) for v in getattr(self, key)]
        d.setdefault("sigma_over_prior", {}).update(self.sigma_over_prior)
        d.setdefault("resolution", {}).update(self.resolution)
        d["accel_misalignment_form"] = ACCEL_FORM[self.model]
        d["misalignment_order"] = list(MISALIGNMENT_NAMES)
        d["error_convention"] = ("y = (I + K) x + b, K = diag(scale) + M; misalignments "
                                 "(xy, xz, yx, yz, zx, zy) = M[0,1], M[0,2], M[1,0], M[1,2], "
                                 "M[2,0], M[2,1] (kfjax.core.sensor_errors)")
        d["state_names"] = list(self.state_names)
        d["method"] = "kf"
        return d


def _split_terms(terms, values, fill):
    """``(scale (3,), misalignment (6,))`` of the values of ``terms``, ``fill`` elsewhere."""
    K = np.full((3, 3), fill, np.float64)
    for p, v in zip(terms, values, strict=True):
        K[p] = v
    return np.diag(K).copy(), np.array([K[p] for p in MISALIGNMENT_ORDER])


def calibrate_systematic(logs, model: str = "accel", init: str | None = None,
                         noise: KalmanNoise | None = None, prior: SystematicPrior | None = None,
                         kf_rate_hz: float | None = 10.0, rotations=None,
                         jump_sigma_deg: float = 0.0, feedback: float = 1.0,
                         linearise: str = "nominal", history: bool = False,
                         noise_info: dict | None = None) -> SystematicEstimate:
    """Systematic calibration of biases, scale factors and misalignments with
    :func:`systematic_filter` over the rotation sequence of ``logs`` (one continuous log with
    static and rotation segments, or separate static logs linked by ``rotations``).

    Arguments as :func:`kfjax.filter.two_position.calibrate_kf`, plus ``model`` (``"accel"``,
    ``"full"``, or ``"full30"``: module docstring) and ``prior`` (:class:`SystematicPrior`).
    A component is *resolved* (``observable_*``) when its posterior sigma is at most
    :data:`~kfjax.filter.two_position.RESOLVED_SIGMA_RATIO` of its prior and the structural
    analysis (:func:`kfjax.filter.observability.analyse_logs` with the same model) does not
    find it unobservable.  **Returns:** :class:`SystematicEstimate`.
    """
    from kfjax.core.errors import KfjaxWarning
    from kfjax.core.units import DEG_PER_SQRT_H, UG_PER_SQRT_HZ
    from kfjax.filter.align import initial_attitude
    from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for, rate_used_hz
    from kfjax.filter.consistency import assess
    from kfjax.filter.kf_noise import choose_kalman_noise
    from kfjax.filter.positions import as_log_list, positions_from_data
    from kfjax.filter.two_position import BiasEstimate, noise_note, resolution

    if model not in ANALYSIS_MODELS or model == "biases":
        raise ConfigError(f"calibrate_systematic: model must be accel, full or full30, got "
                          f"{model!r} (biases: kfjax.filter.two_position.calibrate_kf)")
    t0 = time.perf_counter()
    prior = SystematicPrior() if prior is None else prior
    logs = positions_from_data(as_log_list(logs))
    if noise is not None and noise_info is None:
        noise_info = {"source": "given",
                      "arw_deg_per_sqrt_h": float(noise.arw) / DEG_PER_SQRT_H,
                      "vrw_ug_per_sqrt_hz": float(noise.vrw) / UG_PER_SQRT_HZ}
    if noise is None:
        noise, noise_info = choose_kalman_noise(logs, kf_rate_hz=kf_rate_hz)
    names = state_names(model)
    gt, at = model_terms(model)
    with jax.enable_x64(True):
        C0 = initial_attitude(logs[0], init, noise=noise)
        d = kf_decimation_for(logs[0].rate_hz, kf_rate_hz)
        data = cal_data_from_logs(logs, d, C0, rotations, jump_sigma_deg)
        cfg = SystematicConfig(model=model, kf_decimation=d, feedback=feedback,
                               linearise=linearise, store_history=history)
        psig = prior.state_sigma(model)
        res = systematic_filter_jit(data, noise, jnp.asarray(psig), cfg)
        check_finite_systematic(res, data, cfg, where=f"{logs[0].source}: systematic KF")
        sig = np.asarray(res.sigma)
        est6 = np.concatenate([np.asarray(res.gyro_bias_rad_per_s) / DEG_PER_H,
                               np.asarray(res.accel_bias_m_per_s2) / UG])
        sig6 = np.concatenate([sig[6:9] / DEG_PER_H, sig[9:12] / UG])
        prior6 = np.concatenate([np.asarray(noise.gyro_bias0_sigma_rad_per_s) / DEG_PER_H,
                                 np.asarray(noise.accel_bias0_sigma_m_per_s2) / UG])
        note = noise_note(noise_info)
        cons = assess(res.nis_sum, res.n_updates, est6, np.zeros(6), prior6, noise_note=note,
                      where=f"{logs[0].source}: systematic calibration KF",
                      noise_source=noise_info.get("source"))
        if not cons.trusted:
            warnings.warn(KfjaxWarning(cons.message), stacklevel=2)
        unobs = _structurally_unobservable(logs, rotations, model)
        ratio6 = sig6 / prior6
        labels6 = resolution(ratio6, unobs)
        obs6 = np.array([lab == "resolved" for lab in labels6])
        scale = cons.sigma_scale
        bias = BiasEstimate(
            method="kf", gyro_bias_deg_per_h=est6[:3], accel_bias_ug=est6[3:],
            gyro_bias_sigma_deg_per_h=sig6[:3] * scale, accel_bias_sigma_ug=sig6[3:] * scale,
            wall_time_s=time.perf_counter() - t0,
            extra={"result": res, **({"history": jax.tree_util.tree_map(np.asarray, res.history)}
                                     if history else {})},
            consistency=cons, observable_gyro=obs6[:3], observable_accel=obs6[3:],
            sigma_over_prior=ratio6, kf_rate_hz=rate_used_hz(logs[0].rate_hz, d),
            noise=noise_info, structurally_unobservable=tuple(unobs))
    # the new states: values (ppm / arcsec), sigma, resolution
    new_names = names[12:]
    new_sig = sig[12:]
    ratio = new_sig / psig
    from kfjax.filter.two_position import RESOLVED_SIGMA_RATIO, WEAK_SIGMA_RATIO

    labels = ["not resolved" if n in unobs else "resolved" if r <= RESOLVED_SIGMA_RATIO else
              "weak" if r <= WEAK_SIGMA_RATIO else "not resolved"
              for n, r in zip(new_names, ratio, strict=True)]
    resolved = np.array([lab == "resolved" for lab in labels], bool)
    Kg, Ka = np.asarray(res.K_g), np.asarray(res.K_a)
    ng = len(gt)
    out = {}
    for triad, terms, K, sl in (("gyro", gt, Kg, slice(0, ng)),
                                ("accel", at, Ka, slice(ng, None))):
        unit = np.array([PPM if i == j else ARCSEC for i, j in terms])
        vals = [K[p] for p in terms] / unit if terms else np.zeros(0)
        s_val, m_val = _split_terms(terms, vals, 0.0)
        s_sig, m_sig = _split_terms(terms, new_sig[sl] / unit * scale if terms else [], np.nan)
        s_obs, m_obs = _split_terms(terms, resolved[sl].astype(float), 0.0)
        out[triad] = (s_val, m_val, s_sig, m_sig, s_obs > 0.5, m_obs > 0.5)
    return SystematicEstimate(
        model=model, bias=bias,
        gyro_scale_ppm=out["gyro"][0], gyro_misalignment_arcsec=out["gyro"][1],
        gyro_scale_sigma_ppm=out["gyro"][2], gyro_misalignment_sigma_arcsec=out["gyro"][3],
        accel_scale_ppm=out["accel"][0], accel_misalignment_arcsec=out["accel"][1],
        accel_scale_sigma_ppm=out["accel"][2], accel_misalignment_sigma_arcsec=out["accel"][3],
        observable_gyro_scale=out["gyro"][4], observable_gyro_misalignment=out["gyro"][5],
        observable_accel_scale=out["accel"][4], observable_accel_misalignment=out["accel"][5],
        sigma_over_prior=dict(zip(new_names, (float(v) for v in ratio), strict=True)),
        resolution=dict(zip(new_names, labels, strict=True)),
        state_names=names,
    )


def _structurally_unobservable(logs, rotations, model) -> list[str]:
    """The state names the structural analysis of the rotation sequence
    (:func:`kfjax.filter.observability.analyse_logs` with ``model``) finds unobservable; [] where
    it cannot be analysed."""
    from kfjax.core.errors import DataError
    from kfjax.filter.observability import analyse_logs

    try:
        res = analyse_logs(logs, rotations, "velocity", model=model)
    except (ConfigError, DataError, ValueError, np.linalg.LinAlgError):
        return []
    return [n for n in state_names(model)[6:] if n in res.unobservable]
