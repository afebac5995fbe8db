"""Shared test helpers: an exact error-free static IMU, finite differences."""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kfjax.core import earth
from kfjax.core.rotation import dcm_from_euler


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
