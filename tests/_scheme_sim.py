"""A small exact simulator of rotation schemes for the systematic-calibration tests (until
``kfjax.sim.simulate_scheme`` is there): static dwells joined by smooth turns about body axes,
the true interval-mean rates from the analytic attitude (as :mod:`kfjax.sim._static` computes a
turn), the sensor errors of :mod:`kfjax.core.sensor_errors` (``y = (I + K) x + b dt + noise``) on
the increments.

A scheme is a list of turns ``(axis, angle_deg)`` (axis "x", "y", "z" in the body at the start
of the turn); every turn is preceded and the last followed by a dwell.
"""

from __future__ import annotations

import math

import numpy as np

from kfjax.core.earth import OMEGA_IE_RAD_PER_S
from kfjax.core.rotation import dcm_from_euler_np, dcm_from_rotvec_batch
from kfjax.core.sensor_errors import error_matrix
from kfjax.core.units import DEG, DEG_PER_H, DEG_PER_SQRT_H, UG, UG_PER_SQRT_HZ
from kfjax.io.data import ImuLog, Segment, Truth
from kfjax.sim import smooth_rotation_angle
from kfjax.sim._static import _euler_deg

#: Two positions (a 180 deg turn about the vertical, the paper's scheme).
TWO_POSITION = [("z", 180.0)]
#: Six positions: each body axis up and down (z up, z down, x up, x down, y up, y down) by turns
#: about body axes (the hand-held/imu_tk layout, here by turns the gyros see).
SIX_POSITION = [("y", 180.0), ("y", 90.0), ("y", 180.0), ("z", 90.0), ("z", 180.0)]
#: A three-axis scheme: 90 and 180 deg turns about x, y and z from several attitudes.
THREE_AXIS = [("x", 90.0), ("x", 90.0), ("y", 90.0), ("y", 90.0), ("z", 90.0), ("x", 90.0),
              ("z", 180.0), ("y", 90.0), ("z", 90.0), ("x", 180.0)]

LATITUDE_DEG = 45.0
GAUSS = np.polynomial.legendre.leggauss(5)


def simulate(turns, *, dwell_s=20.0, turn_s=6.0, rate_hz=20.0, seed=0, gyro_bias_deg_per_h=(0,) * 3,
             accel_bias_ug=(0,) * 3, gyro_scale_ppm=(0,) * 3, accel_scale_ppm=(0,) * 3,
             gyro_misalignment_arcsec=(0,) * 6, accel_misalignment_arcsec=(0,) * 6,
             arw_deg_per_sqrt_h=0.0, vrw_ug_per_sqrt_hz=0.0, heading_deg=30.0) -> ImuLog:
    """An increment log of the scheme ``turns`` with the given errors (see the module)."""
    dt = 1.0 / rate_hz
    lat = LATITUDE_DEG * DEG
    import jax

    from kfjax.core.earth import normal_gravity

    with jax.enable_x64(True):
        g = float(normal_gravity(lat, 0.0))
    w_n = np.array([0.0, OMEGA_IE_RAD_PER_S * math.cos(lat), OMEGA_IE_RAD_PER_S * math.sin(lat)])
    f_n = np.array([0.0, 0.0, g])
    C = dcm_from_euler_np(0.0, 0.0, heading_deg * DEG)
    C_start = C
    nd, nt = int(round(dwell_s * rate_hz)), int(round(turn_s * rate_hz))
    wg, fa, segs = [], [], []
    t = 0.0

    def dwell(C, t, k):
        wg.append(np.broadcast_to(C.T @ w_n, (nd, 3)))
        fa.append(np.broadcast_to(C.T @ f_n, (nd, 3)))
        r, p, h = _euler_deg(C)
        segs.append(Segment(f"position{k + 1}", "static", t, t + nd * dt, r, p, h))
        return t + nd * dt

    t = dwell(C, t, 0)
    for k, (axis, angle) in enumerate(turns):
        a = np.zeros(3)
        a["xyz".index(axis)] = 1.0
        A = angle * DEG
        T = nt * dt
        s0 = np.arange(nt) * dt
        s1 = s0 + dt
        nodes = 0.5 * (s0 + s1)[:, None] + 0.5 * dt * GAUSS[0][None, :]
        th = smooth_rotation_angle(nodes, T, A)
        wq = 0.5 * GAUSS[1][None, :]
        mc = np.sum(wq * np.cos(th), 1)[:, None]
        ms = np.sum(wq * np.sin(th), 1)[:, None]
        m1 = np.sum(wq * (1.0 - np.cos(th)), 1)[:, None]
        dth = (smooth_rotation_angle(s1, T, A) - smooth_rotation_angle(s0, T, A))[:, None]
        ug, ua = C.T @ w_n, C.T @ f_n
        wg.append(ug * mc - np.cross(a, ug) * ms + (a @ ug) * a * m1 + a * dth / dt)
        fa.append(ua * mc - np.cross(a, ua) * ms + (a @ ua) * a * m1)
        segs.append(Segment(f"turn{k + 1}", "rotation", t, t + T, axis=axis, angle_deg=angle))
        t += T
        C = C @ dcm_from_rotvec_batch((a * A)[None])[0]
        t = dwell(C, t, k + 1)
    w = np.concatenate(wg)
    f = np.concatenate(fa)
    rng = np.random.default_rng(seed)
    Kg = error_matrix(gyro_scale_ppm, gyro_misalignment_arcsec)
    Ka = error_matrix(accel_scale_ppm, accel_misalignment_arcsec)
    bg = np.asarray(gyro_bias_deg_per_h, float) * DEG_PER_H
    ba = np.asarray(accel_bias_ug, float) * UG
    sg = arw_deg_per_sqrt_h * DEG_PER_SQRT_H * math.sqrt(dt)
    sa = vrw_ug_per_sqrt_hz * UG_PER_SQRT_HZ * math.sqrt(dt)
    dth = (w @ (np.eye(3) + Kg).T + bg) * dt + sg * rng.standard_normal(w.shape)
    dvv = (f @ (np.eye(3) + Ka).T + ba) * dt + sa * rng.standard_normal(f.shape)
    n = dth.shape[0]
    r0, p0, h0 = _euler_deg(C_start)
    truth = Truth(gyro_bias_rad_per_s=bg, accel_bias_m_per_s2=ba,
                  noise={"arw_deg_per_sqrt_h": arw_deg_per_sqrt_h,
                         "vrw_ug_per_sqrt_hz": vrw_ug_per_sqrt_hz},
                  initial_roll_pitch_heading_deg=(r0, p0, h0))
    return ImuLog(t_s=np.arange(1, n + 1) * dt, gyro=dth, accel=dvv, kind="increment",
                  rate_hz=rate_hz, latitude_rad=lat, longitude_rad=0.0, height_m=0.0,
                  segments=tuple(segs), truth=truth, source="<scheme>")
