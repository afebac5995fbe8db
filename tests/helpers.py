"""Shared test helpers: static IMUs (exact, or with white noise, as a user's logger would record
them), finite differences."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kfjax.core import earth
from kfjax.core.rotation import dcm_from_euler
from kfjax.io.data import ImuLog

#: WGS-84 Earth rate (rad/s) and a gravity near normal gravity at 34 N (m/s^2), typed here so the
#: noisy static logs do not lean on kfjax's own Earth model.
W_IE = 7.2921151467e-5
G_34N = 9.7966


def c_bn_np(roll_deg, pitch_deg, heading_deg):
    """C_bn = Rz(-heading) Rx(pitch) Ry(roll) (ENU navigation, RFU body), plain NumPy."""
    r, p, h = np.radians([roll_deg, pitch_deg, heading_deg])
    rz = np.array([[np.cos(-h), -np.sin(-h), 0], [np.sin(-h), np.cos(-h), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(r), 0, np.sin(r)], [0, 1, 0], [-np.sin(r), 0, np.cos(r)]])
    return rz @ rx @ ry


def noisy_static_rates(n, rate_hz, *, att_deg=(0.0, 0.0, 40.0), lat_deg=34.0, g=G_34N,
                       gyro_noise=1e-6, accel_noise=1e-3, seed=0):
    """``(t_s, gyro rad/s, accel m/s^2)`` of a static IMU (RFU) at attitude ``att_deg`` (roll,
    pitch, heading): ``C_bn^T [0, W cos L, W sin L]`` and ``C_bn^T [0, 0, g]`` plus white noise
    of 1-sigma ``gyro_noise`` (rad/s) and ``accel_noise`` (m/s^2) per sample, gyro drawn first;
    stamps ``k / rate_hz``, k = 1..n."""
    rng = np.random.default_rng(seed)
    lat = np.radians(lat_deg)
    c = c_bn_np(*att_deg)
    w = c.T @ np.array([0.0, W_IE * np.cos(lat), W_IE * np.sin(lat)])
    f = c.T @ np.array([0.0, 0.0, g])
    gyro = w + gyro_noise * rng.standard_normal((n, 3))
    accel = f + accel_noise * rng.standard_normal((n, 3))
    return np.arange(1, n + 1) / rate_hz, gyro, accel


def noisy_static_log(n, rate_hz, *, kind="rate", t0_s=0.0, lat_deg=34.0, lon_deg=108.9,
                     height_m=380.0, segments=(), source="<test>", **rates_kw) -> ImuLog:
    """:func:`noisy_static_rates` as an :class:`ImuLog` (``kind`` "rate", or "increment": the
    samples times ``1 / rate_hz``), its stamps shifted by ``t0_s``."""
    t, gyro, accel = noisy_static_rates(n, rate_hz, lat_deg=lat_deg, **rates_kw)
    if kind == "increment":
        gyro, accel = gyro / rate_hz, accel / rate_hz
    return ImuLog(t_s=t0_s + t, gyro=gyro, accel=accel, kind=kind, rate_hz=rate_hz,
                  latitude_rad=np.radians(lat_deg), longitude_rad=np.radians(lon_deg),
                  height_m=height_m, segments=tuple(segments), source=source)


def static_increments(roll_deg, pitch_deg, heading_deg, lat_deg, height_m, dt_s, n):
    """Exact increments of a perfect static IMU (C_bn^T w_ie^n and C_bn^T [0,0,g]).

    Returns ``(C_bn, dtheta (n,3), dv (n,3))`` as float64 JAX arrays.
    """
    lat = np.deg2rad(lat_deg)
    C = dcm_from_euler(*np.deg2rad([roll_deg, pitch_deg, heading_deg]))
    w_b = C.T @ earth.earth_rate_n(lat)
    f_b = C.T @ jnp.array([0.0, 0.0, earth.normal_gravity(lat, height_m)])
    return C, jnp.tile(w_b * dt_s, (n, 1)), jnp.tile(f_b * dt_s, (n, 1))


def central_difference_gradient(f, x, h):
    """Central finite-difference gradient of scalar ``f`` at ``x`` with per-coordinate step ``h``."""
    x = np.asarray(x, dtype=float)
    h = np.broadcast_to(np.asarray(h, dtype=float), x.shape)
    g = np.zeros_like(x)
    for i in range(x.size):
        e = np.zeros_like(x)
        e.flat[i] = h.flat[i]
        g.flat[i] = (float(f(x + e)) - float(f(x - e))) / (2 * h.flat[i])
    return g


def richardson_central_difference(f, x, h):
    """Fourth-order central difference ``(4 D(h/2) - D(h)) / 3`` (Richardson extrapolation of
    :func:`central_difference_gradient`): its truncation error is O(h^4), so a step large enough to
    rise above the round-off noise of ``f`` can be used."""
    h = np.asarray(h, dtype=float)
    return (4 * central_difference_gradient(f, x, h / 2) - central_difference_gradient(f, x, h)) / 3
