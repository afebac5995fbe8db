"""The KF-based loss F as a plain NumPy per-sample loop: what a user writes today.

The same pipeline as :func:`kfjax.loss` with ``init="truth"`` and ``direct=False`` (read from
kfjax/_loss.py, _kalman.py, _strapdown.py, _preintegrate.py), one Python iteration per KF step
and per navigation step:

1. calibration pass: closed-loop 12-state KF; strapdown with two-sample coning/sculling, the
   samples of a step composed one by one in the body frame, Rodrigues attitude update with one
   orthonormalisation step, transport rate and Coriolis at the predicted mid-step velocity, free
   vertical channel; the nominal linearisation (``C_bn`` latched at the first step of a static
   segment and held, ``f^n = -g^n`` there; mechanised values elsewhere, with the exact bias blocks
   of a turning step by central differences); second-order ``Phi`` and
   ``Q_k = T/2 (Phi Qc Phi^T + Qc)``;
   velocity update with the closed-form 3x3 inverse and the Joseph form, symmetrised; full
   feedback (attitude, velocity, biases) after every update;
2. navigation pass from the truth attitude, compensated by the calibrated biases, vertical
   channel held; residuals = horizontal offset from the start;
3. ``F = sqrt(mean |r_k|^2)`` (m).

Inputs are the arrays of a :class:`kfjax.LossData` (converted to NumPy) and the static
:class:`kfjax.LossConfig`; only NumPy is used in the loops.
"""

from __future__ import annotations

import math

import numpy as np

# WGS-84 (the same constants as kfjax.earth)
A_M = 6378137.0
FLATTENING = 1.0 / 298.257223563
E2 = FLATTENING * (2.0 - FLATTENING)
B_M = A_M * (1.0 - FLATTENING)
OMEGA = 7.2921151467e-5
GM = 3.986004418e14
GAMMA_E = 9.7803253359
GAMMA_P = 9.8321849378
K_SOM = B_M * GAMMA_P / (A_M * GAMMA_E) - 1.0
M_RATIO = OMEGA**2 * A_M**2 * B_M / GM
from kfjax import units as _units  # noqa: E402  (constants only)

DEG_PER_H, UG = _units.DEG_PER_H, _units.UG


def radii(lat):
    s2 = math.sin(lat) ** 2
    w = 1.0 - E2 * s2
    return A_M * (1.0 - E2) / (w * math.sqrt(w)), A_M / math.sqrt(w)


def normal_gravity(lat, h):
    s2 = math.sin(lat) ** 2
    g0 = GAMMA_E * (1.0 + K_SOM * s2) / math.sqrt(1.0 - E2 * s2)
    return g0 * (1.0 - 2.0 / A_M * (1.0 + FLATTENING + M_RATIO - 2.0 * FLATTENING * s2) * h
                 + 3.0 * h * h / A_M**2)


def skew(v):
    return np.array([[0.0, -v[2], v[1]], [v[2], 0.0, -v[0]], [-v[1], v[0], 0.0]])


def cross(a, b):
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2],
                     a[0] * b[1] - a[1] * b[0]])


def dcm_from_rotvec(r):
    t2 = float(r @ r)
    if t2 < 1e-6:
        a = 1.0 - t2 / 6.0 + t2 * t2 / 120.0
        b = 0.5 - t2 / 24.0 + t2 * t2 / 720.0
    else:
        t = math.sqrt(t2)
        a = math.sin(t) / t
        half = math.sin(0.5 * t) / t
        b = 2.0 * half * half
    k = skew(r)
    return np.eye(3) + a * k + b * (k @ k)


def accumulate(dth, dv, pa, pv, coning_sculling=True):
    """The N samples of one update composed sample by sample (kfjax.nav.preintegrate): each sample's
    two-sample terms, its rotation composed onto the body attitude relative to the update's start.
    Returns ``(R, V)``: that attitude at the end (3, 3) and the velocity increment (m/s)."""
    R = np.eye(3)
    V = np.zeros(3)
    for m in range(dth.shape[0]):
        a, b = dth[m], dv[m]
        if coning_sculling:
            phi = a + cross(pa, a) / 12.0
            u = b + 0.5 * cross(a, b) + cross(a, cross(a, b)) / 6.0 + (cross(pa, b)
                                                                       + cross(pv, a)) / 12.0
        else:
            phi, u = a, b
        V = V + R @ u
        R = R @ dcm_from_rotvec(phi)
        pa, pv = a, b
    return R, V


def turning_blocks(dth, dv, pa, pv, dt, C_start, C_end, cs, h=1e-7):
    """The bias blocks of a turning step (kfjax.filter.kalman.turning_blocks) by central differences of
    :func:`accumulate` in the bias at zero bias, from the raw samples, as kfjax takes them:
    ``(C_end J_R, -C_start J_va, -C_start J_vg)``."""
    R0, _ = accumulate(dth, dv, pa, pv, cs)
    JR, Jv = np.zeros((3, 3)), np.zeros((3, 6))
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        out = []
        for sgn in (1.0, -1.0):
            db = sgn * e * dt
            out.append(accumulate(dth - db[:3], dv - db[3:], pa - db[:3], pv - db[3:], cs))
        (Rp, Vp), (Rm, Vm) = out
        Jv[:, j] = (Vp - Vm) / (2 * h)
        if j < 3:
            A = R0.T @ (Rp - Rm) / (2 * h)
            JR[:, j] = 0.5 * np.array([A[2, 1] - A[1, 2], A[0, 2] - A[2, 0], A[1, 0] - A[0, 1]])
    return C_end @ JR, -C_start @ Jv[:, 3:], -C_start @ Jv[:, :3]


class Nav:
    """Navigation state as kfjax.NavState: reference point plus offsets."""

    def __init__(self, C, lat0, lon0, h):
        self.C = np.array(C, float)
        self.v = np.zeros(3)
        self.lat0, self.lon0, self.h = float(lat0), float(lon0), float(h)
        self.dlat = 0.0
        self.dlon = 0.0

    def update(self, rot, dv_sf, T, hold_vertical, coning_sculling=True):
        lat, h, v, C = self.lat0 + self.dlat, self.h, self.v, self.C
        r_m, r_n = radii(lat)
        w_ie = np.array([0.0, OMEGA * math.cos(lat), OMEGA * math.sin(lat)])

        def transport(u):
            return np.array([-u[1] / (r_m + h), u[0] / (r_n + h),
                             u[0] * math.tan(lat) / (r_n + h)])

        w_en0 = transport(v)
        dv_n = C @ dv_sf
        if coning_sculling:
            dv_n = dv_n - 0.5 * cross((w_ie + w_en0) * T, dv_n)
        g_n = np.array([0.0, 0.0, -normal_gravity(lat, h)])
        v_pred = v + dv_n + (g_n - cross(2.0 * w_ie + w_en0, v)) * T
        if hold_vertical:
            v_pred[2] = 0.0
        v_half = 0.5 * (v + v_pred)
        w_en = transport(v_half)
        zeta = (w_ie + w_en) * T
        v_new = v + dv_n + (g_n - cross(2.0 * w_ie + w_en, v_half)) * T
        if hold_vertical:
            v_new[2] = 0.0
        Cn = dcm_from_rotvec(-zeta) @ C @ rot
        self.C = 0.5 * Cn @ (3.0 * np.eye(3) - Cn.T @ Cn)
        v_mid = 0.5 * (v + v_new)
        dlat = T * v_mid[1] / (r_m + h)
        lat_mid = lat + 0.5 * dlat
        _, r_n_mid = radii(lat_mid)
        dlon = T * v_mid[0] / ((r_n_mid + h) * math.cos(lat_mid))
        if not hold_vertical:
            self.h = h + T * v_mid[2]
        self.v = v_new
        self.dlat += dlat
        self.dlon += dlon

    def offset_en(self):
        r_m, r_n = radii(self.lat0)
        return np.array([self.dlon * (r_n + self.h) * math.cos(self.lat0),
                         self.dlat * (r_m + self.h)])


def inv3_sym(S):
    a, b, c, d, e, f = S[0, 0], S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 2]
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    D, E, Fm = a * f - c * c, b * c - a * e, a * d - b * b
    det = a * A + b * B + c * C
    return np.array([[A, B, C], [B, D, E], [C, E, Fm]]) / det


def kalman_pass(cal, noise, kcfg, bg0, ba0, record=None):
    """The closed-loop calibration KF; returns the calibrated biases (SI) ``(bg, ba)``.

    ``record``: a dict to fill with the linear model the filter ran (``Phis``, ``Qks``, ``zs``,
    ``R``, ``x0``, ``P0``) for the KF peers (:mod:`peers.kf_peers`)."""
    d = kcfg.kf_decimation
    n_kf = cal["hold"].shape[0]
    dth_all = cal["dtheta_rad"].reshape(n_kf, d, 3)
    dv_all = cal["dv_m_per_s"].reshape(n_kf, d, 3)
    dt = cal["dt_s"]
    T = dt * d
    cs = kcfg.coning_sculling
    nav = Nav(cal["C_bn0"], cal["lat_rad"], cal["lon_rad"], cal["height_m"])
    sig0 = np.concatenate([noise["phi0_sigma_rad"], noise["dv0_sigma_m_per_s"],
                           noise["gyro_bias0_sigma_rad_per_s"],
                           noise["accel_bias0_sigma_m_per_s2"]])
    P = np.diag(sig0**2)
    qdiag = np.concatenate([np.full(3, noise["arw"] ** 2), np.full(3, noise["vrw"] ** 2),
                            np.full(3, noise["gyro_bias_rw"] ** 2),
                            np.full(3, noise["accel_bias_rw"] ** 2)])
    Qc = np.diag(qdiag)
    R = np.eye(3) * noise["vel_meas_density"] ** 2 / T
    bias = np.concatenate([bg0, ba0])
    x = np.zeros(12)
    C_lin = nav.C.copy()
    pa, pv = dth_all[0, 0] - bg0 * dt, dv_all[0, 0] - ba0 * dt
    fb = float(kcfg.feedback)
    second = kcfg.discretisation == "second-order"
    nominal = kcfg.linearise == "nominal"
    I12 = np.eye(12)
    if record is not None:
        rec_phi, rec_q, rec_z = [], [], []
        record.update(R=R, x0=np.zeros(12), P0=P.copy())
    for k in range(n_kf):
        bth = dth_all[k] - bias[:3] * dt
        bdv = dv_all[k] - bias[3:] * dt
        nav.C = nav.C @ cal["jump"][k]
        C_start = nav.C.copy()
        rot, dv_sf = accumulate(bth, bdv, pa, pv, cs)
        f_meas = C_start @ dv_sf / T
        nav.update(rot, dv_sf, T, hold_vertical=False, coning_sculling=cs)
        lat = nav.lat0 + nav.dlat
        w_ie = np.array([0.0, OMEGA * math.cos(lat), OMEGA * math.sin(lat)])
        if nominal:
            if cal["hold"][k] > 0.5:
                f_n = np.array([0.0, 0.0, normal_gravity(lat, nav.h)])
            else:
                C_lin = nav.C
                f_n = f_meas
        else:
            C_lin, f_n = nav.C, f_meas
        F = np.zeros((12, 12))
        F[0:3, 0:3] = -skew(w_ie)
        F[0:3, 6:9] = -C_lin
        F[3:6, 0:3] = skew(f_n)
        F[3:6, 9:12] = C_lin
        FT = F * T
        Phi = I12 + FT
        if second:
            Phi = Phi + 0.5 * FT @ FT
        if d > 1 and (not nominal or cal["hold"][k] <= 0.5):
            # a turning step: the exact bias blocks (the raw samples at the running bias)
            b, dd, e = turning_blocks(dth_all[k], dv_all[k], pa + bias[:3] * dt,
                                      pv + bias[3:] * dt, dt, C_start, nav.C, cs)
            Phi[0:3, 6:9], Phi[3:6, 9:12], Phi[3:6, 6:9] = b, dd, e
        if second:
            Qk = 0.5 * T * (Phi @ Qc @ Phi.T + Qc)
        else:
            Qk = np.diag(qdiag * T)
        P[0:3, 0:3] += np.diag(np.full(3, cal["jump_phi_var_rad2"][k]))
        x = Phi @ x
        P = Phi @ P @ Phi.T + Qk
        # update: z = v (zero velocity), H selects the velocity block; Joseph form
        if record is not None:
            rec_phi.append(Phi)
            rec_q.append(Qk)
            rec_z.append(nav.v.copy())
        S = P[3:6, 3:6] + R
        S = 0.5 * (S + S.T)
        K = P[:, 3:6] @ inv3_sym(S)
        if not kcfg.estimate_biases:
            K[6:] = 0.0
        y = nav.v - x[3:6]
        x = x + K @ y
        KP = K @ P[3:6, :]
        P = P - KP - KP.T + K @ S @ K.T
        P = 0.5 * (P + P.T)
        if fb > 0.0:
            u = fb * x
            nav.C = dcm_from_rotvec(u[0:3]) @ nav.C
            nav.v = nav.v - u[3:6]
            bias = bias + u[6:]
            x = x - u
        pa, pv = bth[-1], bdv[-1]
    if record is not None:
        record.update(Phis=np.array(rec_phi), Qks=np.array(rec_q), zs=np.array(rec_z))
    total = bias + x[6:]
    return total[:3], total[3:]


def navigation_pass(nav_d, scfg, bg, ba):
    """Strapdown from the truth attitude; returns the residuals (n, 2) ``[east, north]`` (m)."""
    d = scfg.decimation
    dt = nav_d["dt_s"]
    n = nav_d["dtheta_rad"].shape[0] // d
    dth = nav_d["dtheta_rad"][: n * d] - bg * dt
    dv = nav_d["dv_m_per_s"][: n * d] - ba * dt
    pa, pv = dth[0], dv[0]
    dth = dth.reshape(n, d, 3)
    dv = dv.reshape(n, d, 3)
    nav = Nav(nav_d["C_bn0"], nav_d["lat_rad"], nav_d["lon_rad"], nav_d["height_m"])
    hold = scfg.vertical_channel == "hold"
    cs = scfg.coning_sculling
    T = dt * d
    out = np.empty((n, 2))
    for k in range(n):
        rot, dv_sf = accumulate(dth[k], dv[k], pa, pv, cs)
        nav.update(rot, dv_sf, T, hold_vertical=hold, coning_sculling=cs)
        out[k] = nav.offset_en()
        pa, pv = dth[k, -1], dv[k, -1]
    return out


def _np_tree(module) -> dict:
    import dataclasses  # noqa: F401  (equinox modules expose their fields as attributes)

    out = {}
    for name in type(module).__dataclass_fields__:
        v = getattr(module, name)
        out[name] = None if v is None else np.asarray(v, np.float64)
        if out[name] is not None and out[name].ndim == 0:
            out[name] = float(out[name])
    return out


def numpy_loss(x, data, config, record=None) -> float:
    """F (m) of :func:`kfjax.loss` for a (6,) ``x`` (deg/h, micro-g), in NumPy.

    Supports what the benchmark uses: ``config.init == "truth"``, ``direct`` either way,
    ``attitude_update="exact"``.  ``record``: see :func:`kalman_pass`.
    """
    if config.init != "truth":
        raise ValueError("the NumPy peer implements init='truth' only")
    if config.nav.attitude_update != "exact" or config.kalman.attitude_update != "exact":
        raise ValueError("the NumPy peer implements attitude_update='exact' only")
    scale = np.array([DEG_PER_H] * 3 + [UG] * 3)
    b0 = np.asarray(x, np.float64) * scale
    if config.direct:
        bg, ba = b0[:3], b0[3:]
    else:
        bg, ba = kalman_pass(_np_tree(data.cal), _np_tree(data.noise), config.kalman,
                             b0[:3], b0[3:], record)
    r = navigation_pass(_np_tree(data.nav), config.nav, bg, ba)
    r = r[config.residual_stride - 1 :: config.residual_stride]
    return float(np.sqrt(np.mean(np.sum(r * r, axis=1))))
