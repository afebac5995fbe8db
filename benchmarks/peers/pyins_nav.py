"""python-ins (pyins) strapdown navigation of a static log, end to end and its numba kernel alone.

pyins works in NED and a forward-right-down body frame; kfjax's RFU increments become FRD as
``[y, x, -z]`` and the attitude ``C_nb(NED <- FRD) = T C_bn(ENU <- RFU) T`` with the same swap
``T``.  The log is compensated by the given biases (SI, body RFU) first, as kfjax's navigation
pass does; altitude is held (``with_altitude=False``, like kfjax's ``vertical_channel="hold"``).

- ``end_to_end``: arrays -> pandas IMU frame -> ``compute_increments_from_imu(..., "increment")``
  (coning/sculling) -> ``Integrator(pva, with_altitude=False).integrate`` (trajectory frame);
- ``kernel``: ``pyins._numba_integrate.integrate`` on prepared contiguous arrays (after one
  call that compiles it).

Returns ``None`` (with the reason) when pyins is not installed.
"""

from __future__ import annotations

import math
import time

import numpy as np

T_SWAP = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])


def available() -> str | None:
    """None when pyins imports, else the reason."""
    try:
        import pyins  # noqa: F401
        import pyins.strapdown  # noqa: F401
    except Exception as e:  # noqa: BLE001 - any import failure means "skip"
        return f"pyins not importable: {type(e).__name__}: {e}"
    return None


def _offsets_en(lat_deg, lon_deg, lat0_rad, h):
    from kfjax import earth

    r_m, r_n = (float(v) for v in earth.radii(lat0_rad))
    north = np.radians(lat_deg - lat_deg[0]) * (r_m + h)
    east = np.radians(lon_deg - lon_deg[0]) * (r_n + h) * math.cos(lat0_rad)
    return np.stack([east, north], axis=1)


def run(dtheta, dv, dt, C_bn0, lat_rad, lon_rad, h, bg=None, ba=None, repeat=3) -> dict:
    """Time pyins on the log (increments (N, 3), RFU, SI); returns times and the RMSE (m)."""
    import pandas as pd
    from pyins import strapdown, transform
    from pyins._numba_integrate import integrate

    bg = np.zeros(3) if bg is None else np.asarray(bg)
    ba = np.zeros(3) if ba is None else np.asarray(ba)
    mat_nb0 = T_SWAP @ np.asarray(C_bn0) @ T_SWAP
    rph0 = transform.mat_to_rph(mat_nb0)
    pva = pd.Series({"lat": math.degrees(lat_rad), "lon": math.degrees(lon_rad), "alt": h,
                     "VN": 0.0, "VE": 0.0, "VD": 0.0, "roll": rph0[0], "pitch": rph0[1],
                     "heading": rph0[2]})
    n = dtheta.shape[0]

    def end_to_end():
        g = (dtheta - bg * dt) @ T_SWAP  # RFU -> FRD (T_SWAP is symmetric)
        a = (dv - ba * dt) @ T_SWAP
        g = np.vstack([g[:1], g])  # the "before" sample pyins asks for (kfjax: the first sample)
        a = np.vstack([a[:1], a])
        imu = pd.DataFrame(np.hstack([g, a]), index=dt * np.arange(n + 1),
                           columns=["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y",
                                    "accel_z"])
        inc = strapdown.compute_increments_from_imu(imu, "increment")
        integ = strapdown.Integrator(pva, with_altitude=False)
        return integ.integrate(inc)

    traj = end_to_end()  # compiles the numba kernel
    ts = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        traj = end_to_end()
        ts.append(time.perf_counter() - t0)
    pos = _offsets_en(traj.lat.to_numpy()[1:], traj.lon.to_numpy()[1:], lat_rad, h)
    pos = np.vstack([pos]) - 0.0
    # kernel alone, on the increments end_to_end computed (prepared once, outside the timing)
    g = np.vstack([((dtheta - bg * dt) @ T_SWAP)[:1], (dtheta - bg * dt) @ T_SWAP])
    a = np.vstack([((dv - ba * dt) @ T_SWAP)[:1], (dv - ba * dt) @ T_SWAP])
    imu = pd.DataFrame(np.hstack([g, a]), index=dt * np.arange(n + 1),
                       columns=["gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z"])
    inc = strapdown.compute_increments_from_imu(imu, "increment")
    theta = np.ascontiguousarray(inc[["theta_x", "theta_y", "theta_z"]].to_numpy())
    dvi = np.ascontiguousarray(inc[["dv_x", "dv_y", "dv_z"]].to_numpy())
    dts = np.ascontiguousarray(inc["dt"].to_numpy())
    lla = np.empty((n + 1, 3))
    vel = np.empty((n + 1, 3))
    mat = np.empty((n + 1, 3, 3))
    kt = []
    for _ in range(repeat + 1):
        lla[0] = [math.degrees(lat_rad), math.degrees(lon_rad), h]
        vel[0] = 0.0
        mat[0] = mat_nb0
        t0 = time.perf_counter()
        integrate(dts, lla, vel, mat, theta, dvi, 0, False)
        kt.append(time.perf_counter() - t0)
    kpos = _offsets_en(lla[1:, 0], lla[1:, 1], lat_rad, h)
    return {
        "samples": n,
        "end_to_end_s": float(np.median(ts)),
        "kernel_s": float(np.median(kt[1:])),
        "kernel_us_per_step": 1e6 * float(np.median(kt[1:])) / n,
        "rmse_m": float(np.sqrt(np.mean(np.sum(pos**2, axis=1)))),
        "kernel_rmse_m": float(np.sqrt(np.mean(np.sum(kpos**2, axis=1)))),
        "note": "pyins keeps latitude/longitude in absolute degrees (float64 ulp ~1e-14 deg = "
                "1 nm a step at 200 Hz), kfjax offsets from a reference point: their RMSE agree "
                "to the navigation drift's size, not to rounding",
    }
