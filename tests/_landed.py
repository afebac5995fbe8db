"""The landed (pre-issue-9) scan bodies, kept as the reference of the fast paths (their
mechanisation of several samples a step is the plain sample-by-sample composition, the reference
of :mod:`kfjax.nav.preintegrate`).

``tests/test_fast_paths.py`` checks the fast KF and navigation steps of :mod:`kfjax.filter.kalman` and
:mod:`kfjax.nav.strapdown` against these, and ``benchmarks/bench_speed.py`` times both side by side.
Not part of the public API; do not optimise this file (it is the yardstick).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp

from kfjax.core import earth as earth
from kfjax.core.rotation import (
    dcm_first_order,
    dcm_from_rotvec,
    dcm_orthonormalize,
    rotvec_from_dcm,
    skew,
)
from kfjax.core.scan import checkpointed_scan
from kfjax.filter.kalman import (
    DV,
    EPS,
    N_STATES,
    NAB,
    PHI,
    CalData,
    KalmanConfig,
    KalmanNoise,
    KalmanResult,
    inv3_sym,
)
from kfjax.nav.preintegrate import preintegrate
from kfjax.nav.strapdown import (
    NavHistory,
    NavState,
    StrapdownConfig,
    _check_inputs,
    require_float64,
    static_state,
)


def accumulate_increments_ref(dtheta, dv, prev_dtheta, prev_dv, coning_sculling: bool = True):
    """Fold ``N`` samples of compensated increments (shape (N, 3)) into one update, sample by
    sample: each sample's two-sample terms, its rotation composed onto the body attitude relative
    to the interval's start and its velocity increment rotated by it (the plain reference of
    :mod:`kfjax.nav.preintegrate`, with the bias already subtracted exactly).

    **Returns:** ``(phi, dv_sf)``: the body rotation vector over the interval (rad) and the velocity
    increment in the body frame at its start (m/s).
    """

    def one(carry, inp):
        R, V, pa, pv = carry
        a, b = inp
        if coning_sculling:
            phi = a + jnp.cross(pa, a) / 12.0
            u = (b + 0.5 * jnp.cross(a, b) + jnp.cross(a, jnp.cross(a, b)) / 6.0
                 + (jnp.cross(pa, b) + jnp.cross(pv, a)) / 12.0)
        else:
            phi, u = a, b
        return (R @ dcm_from_rotvec(phi), V + R @ u, a, b), None

    init = (jnp.eye(3, dtype=dtheta.dtype), jnp.zeros(3, dtheta.dtype), prev_dtheta, prev_dv)
    (R, V, _, _), _ = jax.lax.scan(one, init, (dtheta, dv))
    return rotvec_from_dcm(R), V


def strapdown_update_ref(state: NavState, phi, dv_sf, interval_s, config: StrapdownConfig) -> NavState:
    """One navigation update over ``interval_s`` from the accumulated ``phi`` (rad) and
    ``dv_sf`` (m/s, body frame); see the module docstring for the equations."""
    T = interval_s
    C, v = state.C_bn, state.vel_enu_m_per_s
    lat, h = state.lat_rad, state.height_m
    w_ie = earth.earth_rate_n(lat)
    w_en0 = earth.transport_rate_n(v, lat, h)

    # velocity (transport rate and Coriolis at the predicted mid-step velocity)
    dv_n = C @ dv_sf
    if config.coning_sculling:
        dv_n = dv_n - 0.5 * jnp.cross((w_ie + w_en0) * T, dv_n)
    g_n = earth.gravity_n(lat, h)
    v_pred = v + dv_n + (g_n - jnp.cross(2.0 * w_ie + w_en0, v)) * T
    if config.vertical_channel == "hold":
        v_pred = v_pred.at[2].set(0.0)
    v_half = 0.5 * (v + v_pred)
    w_en = earth.transport_rate_n(v_half, lat, h)
    zeta = (w_ie + w_en) * T
    v_new = v + dv_n + (g_n - jnp.cross(2.0 * w_ie + w_en, v_half)) * T
    if config.vertical_channel == "hold":
        v_new = v_new.at[2].set(0.0)

    # attitude
    if config.attitude_update == "exact":
        C_new = dcm_from_rotvec(-zeta) @ C @ dcm_from_rotvec(phi)
        C_new = dcm_orthonormalize(C_new)
    else:
        C_new = C @ dcm_first_order(phi - C.T @ zeta)

    # position (trapezoidal)
    v_mid = 0.5 * (v + v_new)
    r_m, _ = earth.radii(lat)
    dlat = T * v_mid[1] / (r_m + h)
    lat_mid = lat + 0.5 * dlat
    _, r_n_mid = earth.radii(lat_mid)
    dlon = T * v_mid[0] / ((r_n_mid + h) * jnp.cos(lat_mid))
    h_new = h if config.vertical_channel == "hold" else h + T * v_mid[2]
    return NavState(
        C_new, v_new, state.lat0_rad, state.lon0_rad,
        state.dlat_rad + dlat, state.dlon_rad + dlon, h_new,
    )


def navigate_ref(
    dtheta_rad,
    dv_m_per_s,
    dt_s: float,
    initial: NavState,
    gyro_bias_rad_per_s=None,
    accel_bias_m_per_s2=None,
    config: StrapdownConfig = StrapdownConfig(),
    prev_increments=None,
) -> tuple[NavState, NavHistory]:
    """Pure-inertial navigation over a log of increments.

    **Arguments:**

    - ``dtheta_rad``, ``dv_m_per_s``: per-sample angle and velocity increments, shape (N, 3), body
      axes RFU, float64.  ``N`` is trimmed to a multiple of ``config.decimation``.
    - ``dt_s``: the IMU sample interval (s).
    - ``initial``: the :class:`NavState` at the start of the first sample.
    - ``gyro_bias_rad_per_s``, ``accel_bias_m_per_s2``: bias compensation (shape (3,), body axes),
      subtracted from every sample as ``b * dt``; differentiable.
    - ``config``: :class:`StrapdownConfig`.
    - ``prev_increments``: ``(dtheta, dv)`` of the sample before the first (for coning/sculling);
      default: the first sample itself.

    **Returns:** ``(final_state, history)`` where ``history`` has one row per navigation update
    (``N / decimation`` rows) -- see :class:`NavHistory`.
    """
    dtheta, dv, n = _check_inputs(dtheta_rad, dv_m_per_s, config.decimation)
    d = config.decimation
    zeros = jnp.zeros(3)
    bg = zeros if gyro_bias_rad_per_s is None else jnp.asarray(gyro_bias_rad_per_s)
    ba = zeros if accel_bias_m_per_s2 is None else jnp.asarray(accel_bias_m_per_s2)
    dtheta = dtheta[: n * d] - bg * dt_s
    dv = dv[: n * d] - ba * dt_s
    if prev_increments is None:
        prev = (dtheta[0], dv[0])
    else:
        prev = (jnp.asarray(prev_increments[0]) - bg * dt_s,
                jnp.asarray(prev_increments[1]) - ba * dt_s)
    blocks = (dtheta.reshape(n, d, 3), dv.reshape(n, d, 3))
    T = dt_s * d
    start_en = initial.offset_en_m()

    def step(carry, block):
        state, (pa, pv) = carry
        bth, bdv = block
        phi, dv_sf = accumulate_increments_ref(bth, bdv, pa, pv, config.coning_sculling)
        new = strapdown_update_ref(state, phi, dv_sf, T, config)
        pos = new.offset_en_m() - start_en
        out = (pos, new.vel_enu_m_per_s, new.C_bn if config.record_attitude else None)
        return (new, (bth[-1], bdv[-1])), out

    (final, _), (pos, vel, att) = checkpointed_scan(
        step, (initial, prev), blocks, chunk=config.checkpoint, unroll=config.unroll
    )
    t = T * jnp.arange(1, n + 1, dtype=jnp.float64)
    return final, NavHistory(t_s=t, pos_en_m=pos, vel_enu_m_per_s=vel, C_bn=att)


def error_dynamics_ref(C_bn, f_n, w_ie_n) -> jax.Array:
    """The continuous-time error-state matrix ``F`` (12, 12) of paper eq. 8."""
    F = jnp.zeros((N_STATES, N_STATES), C_bn.dtype)
    F = F.at[PHI, PHI].set(-skew(w_ie_n))
    F = F.at[PHI, EPS].set(-C_bn)
    F = F.at[DV, PHI].set(skew(f_n))
    F = F.at[DV, NAB].set(C_bn)
    return F


def transition_matrix_ref(F, T, order: str = "second-order") -> jax.Array:
    """``Phi = I + F T`` (first order) or ``I + F T + (F T)^2 / 2`` (second order)."""
    FT = F * T
    Phi = jnp.eye(F.shape[0], dtype=F.dtype) + FT
    if order == "second-order":
        Phi = Phi + 0.5 * FT @ FT
    return Phi


def kf_predict_ref(x, P, Phi, Qk):
    """``x <- Phi x``, ``P <- Phi P Phi^T + Q_k``."""
    return Phi @ x, Phi @ P @ Phi.T + Qk


def kf_update_velocity_ref(x, P, z, R, gain_mask=None):
    """Measurement update for ``z = x[3:6] + v``, ``cov(v) = R`` (3, 3), Joseph form, symmetrised.

    ``gain_mask`` (12,) multiplies the rows of the gain (0 holds a state: Schmidt consider filter).
    Returns ``(x, P, innovation, S)``.
    """
    PHt = P[:, DV]
    S = P[DV, DV] + R
    S = 0.5 * (S + S.T)
    K = PHt @ inv3_sym(S)
    if gain_mask is not None:
        K = K * gain_mask[:, None]
    y = z - x[DV]
    x = x + K @ y
    # Joseph form with H selecting the velocity block:
    # (I-KH) P (I-KH)^T + K R K^T = P - K P[DV,:] - P[:,DV] K^T + K S K^T
    KP = K @ P[DV, :]
    P = P - KP - KP.T + K @ S @ K.T
    P = 0.5 * (P + P.T)
    return x, P, y, S


def _finite_all_ref(*trees):
    ok = jnp.asarray(True)
    for t in trees:
        for leaf in jax.tree_util.tree_leaves(t):
            ok = ok & jnp.all(jnp.isfinite(leaf))
    return ok


def kalman_filter_ref(
    data: CalData,
    noise: KalmanNoise,
    config: KalmanConfig = KalmanConfig(),
    gyro_bias0_rad_per_s=None,
    accel_bias0_m_per_s2=None,
) -> KalmanResult:
    """Run the closed-loop two-position calibration filter over ``data`` (pure; jit/grad/vmap-able).

    **Arguments:**

    - ``data``: :class:`CalData` (increments, site, initial attitude, segment flags).
    - ``noise``: :class:`KalmanNoise` (densities and priors, SI).
    - ``config``: :class:`KalmanConfig` (static).
    - ``gyro_bias0_rad_per_s``, ``accel_bias0_m_per_s2``: the initial bias compensation x (3,) each
      (the prior mean of the biases); default zero.

    **Returns:** :class:`KalmanResult`.  Non-finite values do not raise here (this function is traced);
    ``bad_step`` says where; :func:`check_finite` raises :class:`NumericalError`.
    """
    require_float64(data.dtheta_rad, data.dv_m_per_s, data.C_bn0, what="calibration data")
    d = config.kf_decimation
    n_kf = data.hold.shape[0]
    dtheta = data.dtheta_rad.reshape(n_kf, d, 3)
    dv = data.dv_m_per_s.reshape(n_kf, d, 3)
    dt = data.dt_s
    T = dt * d
    sd = config.strapdown()
    zeros = jnp.zeros(3, jnp.float64)
    bg0 = zeros if gyro_bias0_rad_per_s is None else jnp.asarray(gyro_bias0_rad_per_s, jnp.float64)
    ba0 = zeros if accel_bias0_m_per_s2 is None else jnp.asarray(accel_bias0_m_per_s2, jnp.float64)
    bias0 = jnp.concatenate([bg0, ba0])

    nav0 = static_state(data.C_bn0, data.lat_rad, data.lon_rad, data.height_m)
    P0 = noise.initial_covariance()
    qdiag = noise.process_density()
    R = jnp.eye(3) * noise.vel_meas_density**2 / T
    gain_mask = None
    if not config.estimate_biases:
        gain_mask = jnp.concatenate([jnp.ones(6), jnp.zeros(6)])
    fb = float(config.feedback)
    prev0 = (dtheta[0, 0] - bg0 * dt, dv[0, 0] - ba0 * dt)
    phi_var_mask = jnp.concatenate([jnp.ones(3), jnp.zeros(9)])
    # the bias blocks of a turning step come from the increments' Jacobians (the mechanisation
    # itself is the sample-by-sample composition of accumulate_increments_ref)
    pre = preintegrate(data.dtheta_rad, data.dv_m_per_s, dt, d, None, config.coning_sculling)

    def step(carry, inp):
        nav, prev, x, P, bias, C_lin, k, bad, nis_sum = carry
        bth, bdv, hold, jump, jvar, pre_k = inp
        bth = bth - bias[:3] * dt
        bdv = bdv - bias[3:] * dt
        C_start = nav.C_bn @ jump
        nav = NavState(C_start, nav.vel_enu_m_per_s, nav.lat0_rad, nav.lon0_rad,
                       nav.dlat_rad, nav.dlon_rad, nav.height_m)
        phi_inc, dv_sf = accumulate_increments_ref(bth, bdv, prev[0], prev[1], config.coning_sculling)
        f_meas = C_start @ dv_sf / T
        nav = strapdown_update_ref(nav, phi_inc, dv_sf, T, sd)

        lat = nav.lat_rad
        w_ie = earth.earth_rate_n(lat)
        if config.linearise == "nominal":
            held = hold > 0.5
            C_lin = jnp.where(held, C_lin, nav.C_bn)
            f_nom = -earth.gravity_n(lat, nav.height_m)
            f_n = jnp.where(held, f_nom, f_meas)
        else:
            C_lin = nav.C_bn
            f_n = f_meas
        F = error_dynamics_ref(C_lin, f_n, w_ie)
        Phi = transition_matrix_ref(F, T, config.discretisation)
        if d > 1:
            turning = (hold < 0.5) | (config.linearise != "nominal")
            blocks = ((slice(0, 3), slice(6, 9), nav.C_bn @ pre_k.rot_jac_gyro_s),
                      (slice(3, 6), slice(9, 12), -C_start @ pre_k.dv_jac_accel_s),
                      (slice(3, 6), slice(6, 9), -C_start @ pre_k.dv_jac_gyro_m))
            for rows, cols, blk in blocks:
                Phi = Phi.at[rows, cols].set(jnp.where(turning, blk, Phi[rows, cols]))
        if config.discretisation == "second-order":
            Qc = jnp.diag(qdiag)
            Qk = 0.5 * T * (Phi @ Qc @ Phi.T + Qc)
        else:
            Qk = jnp.diag(qdiag * T)
        P = P + jnp.diag(phi_var_mask * jvar)
        x, P = kf_predict_ref(x, P, Phi, Qk)
        x, P, innov, S = kf_update_velocity_ref(x, P, nav.vel_enu_m_per_s, R, gain_mask)
        nis = innov @ inv3_sym(S) @ innov

        # feedback
        if fb > 0.0:
            u = fb * x
            C_new = dcm_from_rotvec(u[PHI]) @ nav.C_bn
            v_new = nav.vel_enu_m_per_s - u[DV]
            nav = NavState(C_new, v_new, nav.lat0_rad, nav.lon0_rad, nav.dlat_rad,
                           nav.dlon_rad, nav.height_m)
            bias = bias + u[6:]
            x = x - u
        ok = _finite_all_ref(x, P)
        bad = jnp.where((bad < 0) & ~ok, k, bad)
        new_prev = (bth[-1], bdv[-1])
        carry = (nav, new_prev, x, P, bias, C_lin, k + 1, bad, nis_sum + nis)
        if config.store_history:
            out = dict(
                bias=bias + x[6:],
                sigma=jnp.sqrt(jnp.abs(jnp.diagonal(P))),
                vel_enu_m_per_s=nav.vel_enu_m_per_s,
                nis=nis,
            )
        else:
            out = None
        return carry, out

    carry0 = (nav0, prev0, jnp.zeros(N_STATES), P0, bias0, nav0.C_bn,
              jnp.asarray(0), jnp.asarray(-1), jnp.zeros((), jnp.float64))
    xs = (dtheta, dv, data.hold, data.jump, data.jump_phi_var_rad2, pre)
    carry, hist = checkpointed_scan(step, carry0, xs, chunk=config.checkpoint,
                                    unroll=config.unroll)
    nav, _, x, P, bias, _, _, bad, nis_sum = carry
    total = bias + x[6:]
    sig = jnp.sqrt(jnp.abs(jnp.diagonal(P)))
    C_final = dcm_from_rotvec(x[PHI]) @ nav.C_bn
    if hist is not None:
        hist = dict(hist)
        hist["t_s"] = T * jnp.arange(1, n_kf + 1, dtype=jnp.float64)
    return KalmanResult(
        gyro_bias_rad_per_s=total[:3],
        accel_bias_m_per_s2=total[3:],
        gyro_bias_sigma_rad_per_s=sig[EPS],
        accel_bias_sigma_m_per_s2=sig[NAB],
        P=P,
        x=x,
        C_bn=C_final,
        vel_enu_m_per_s=nav.vel_enu_m_per_s - x[DV],
        bad_step=bad,
        history=hist,
        nis_sum=nis_sum,
        n_updates=jnp.asarray(n_kf),
    )


def loss_ref(theta, data, config):
    """The landed F (:func:`kfjax.objective.loss.loss`) built from the landed scan bodies above."""
    from kfjax.nav.strapdown import horizontal_rmse_m
    from kfjax.objective.loss import X_SCALE_SI, _apply_log_noise, _nav_attitude, _split_theta

    x, log_noise = _split_theta(theta)
    b0 = x * X_SCALE_SI
    if config.direct:
        bg, ba = b0[:3], b0[3:]
    else:
        noise = _apply_log_noise(data.noise, log_noise)
        res = kalman_filter_ref(data.cal, noise, config.kalman, b0[:3], b0[3:])
        bg, ba = res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2
    if config.init == "fine":
        raise NotImplementedError("loss_ref: init='fine' (use truth or coarse)")
    C0 = _nav_attitude(bg, ba, data, config)
    nav = data.nav
    initial = static_state(C0, nav.lat_rad, nav.lon_rad, nav.height_m)
    k = 0 if config.init == "truth" else config.align_samples
    prev = None if k == 0 else (nav.dtheta_rad[k - 1], nav.dv_m_per_s[k - 1])
    _, hist = navigate_ref(nav.dtheta_rad[k:], nav.dv_m_per_s[k:], nav.dt_s, initial, bg, ba,
                           config.nav, prev_increments=prev)
    r = hist.pos_en_m[config.residual_stride - 1 :: config.residual_stride]
    return horizontal_rmse_m(r)
