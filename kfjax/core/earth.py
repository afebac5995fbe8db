"""WGS-84 Earth model in JAX (float64): radii, normal gravity, Earth and transport rates, geodesy.

Frames: the navigation frame n is local-level East-North-Up (ENU).  Latitude and longitude are in
radians, height in metres above the ellipsoid, velocities in m/s (ENU).

References: NIMA TR8350.2 (WGS-84), Savage *Strapdown Analytics*, Groves *Principles of GNSS,
Inertial and Multisensor Integrated Navigation Systems* ch. 2.
"""

from __future__ import annotations

import jax.numpy as jnp

#: WGS-84 semi-major axis, m.
A_M = 6378137.0
#: WGS-84 flattening.
FLATTENING = 1.0 / 298.257223563
#: WGS-84 first eccentricity squared.
E2 = FLATTENING * (2.0 - FLATTENING)
#: WGS-84 semi-minor axis, m.
B_M = A_M * (1.0 - FLATTENING)
#: WGS-84 Earth rotation rate, rad/s.
OMEGA_IE_RAD_PER_S = 7.2921151467e-5
#: WGS-84 gravitational constant GM, m^3/s^2.
GM_M3_PER_S2 = 3.986004418e14
#: WGS-84 normal gravity at the equator, m/s^2.
GAMMA_E_M_PER_S2 = 9.7803253359
#: WGS-84 normal gravity at the poles, m/s^2.
GAMMA_P_M_PER_S2 = 9.8321849378
#: Somigliana's constant k = b gamma_p / (a gamma_e) - 1.
SOMIGLIANA_K = B_M * GAMMA_P_M_PER_S2 / (A_M * GAMMA_E_M_PER_S2) - 1.0
#: m = omega^2 a^2 b / GM (WGS-84 normal-gravity height correction).
_M_RATIO = OMEGA_IE_RAD_PER_S**2 * A_M**2 * B_M / GM_M3_PER_S2
#: Mean Earth radius sqrt(R_M R_N) is latitude dependent; this is the conventional 6371 km value used
#: only for rough textbook formulas (Schuler period), never inside the navigation.
R_MEAN_M = 6371000.0


def radii(lat_rad, height_m=0.0):
    """Meridian and prime-vertical radii of curvature ``(R_M, R_N)`` in metres at ``lat_rad``.

    ``R_M = a (1 - e^2) / (1 - e^2 sin^2 L)^(3/2)``, ``R_N = a / sqrt(1 - e^2 sin^2 L)``.
    ``height_m`` is accepted for symmetry but not added: use ``R_M + h`` yourself.
    """
    del height_m
    s2 = jnp.sin(lat_rad) ** 2
    w = 1.0 - E2 * s2
    r_n = A_M / jnp.sqrt(w)
    r_m = A_M * (1.0 - E2) / (w * jnp.sqrt(w))
    return r_m, r_n


def normal_gravity(lat_rad, height_m=0.0):
    """WGS-84 normal gravity magnitude in m/s^2 (Somigliana, with the second-order height correction).

    ``gamma(L) = gamma_e (1 + k sin^2 L) / sqrt(1 - e^2 sin^2 L)``;
    ``gamma(L, h) = gamma(L) [1 - 2/a (1 + f + m - 2 f sin^2 L) h + 3 h^2 / a^2]``.
    """
    s2 = jnp.sin(lat_rad) ** 2
    g0 = GAMMA_E_M_PER_S2 * (1.0 + SOMIGLIANA_K * s2) / jnp.sqrt(1.0 - E2 * s2)
    h = height_m
    return g0 * (
        1.0 - 2.0 / A_M * (1.0 + FLATTENING + _M_RATIO - 2.0 * FLATTENING * s2) * h
        + 3.0 * h**2 / A_M**2
    )


def gravity_n(lat_rad, height_m=0.0):
    """Normal gravity vector in ENU, ``[0, 0, -gamma]`` m/s^2."""
    g = normal_gravity(lat_rad, height_m)
    z = jnp.zeros_like(g)
    return jnp.stack([z, z, -g], axis=-1)


def earth_rate_n(lat_rad):
    """Earth rotation rate in ENU, ``w_ie^n = [0, W cos L, W sin L]`` rad/s."""
    lat = jnp.asarray(lat_rad)
    return jnp.stack(
        [jnp.zeros_like(lat), OMEGA_IE_RAD_PER_S * jnp.cos(lat), OMEGA_IE_RAD_PER_S * jnp.sin(lat)],
        axis=-1,
    )


def transport_rate_n(vel_enu_m_per_s, lat_rad, height_m):
    """Transport rate ``w_en^n = [-vN/(R_M+h), vE/(R_N+h), vE tan L/(R_N+h)]`` rad/s (ENU)."""
    r_m, r_n = radii(lat_rad)
    ve = vel_enu_m_per_s[..., 0]
    vn = vel_enu_m_per_s[..., 1]
    return jnp.stack(
        [-vn / (r_m + height_m), ve / (r_n + height_m), ve * jnp.tan(lat_rad) / (r_n + height_m)],
        axis=-1,
    )


def geodetic_to_ecef(lat_rad, lon_rad, height_m):
    """Geodetic (lat, lon in rad, h in m) to ECEF ``[x, y, z]`` in metres."""
    _, r_n = radii(lat_rad)
    cl, sl = jnp.cos(lat_rad), jnp.sin(lat_rad)
    x = (r_n + height_m) * cl * jnp.cos(lon_rad)
    y = (r_n + height_m) * cl * jnp.sin(lon_rad)
    z = (r_n * (1.0 - E2) + height_m) * sl
    return jnp.stack([x, y, z], axis=-1)


def ecef_to_geodetic(xyz_m, iterations: int = 6):
    """ECEF ``[x, y, z]`` (m) to geodetic ``(lat_rad, lon_rad, height_m)``.

    Fixed-point iteration on latitude (converges to < 1e-12 rad in 4-5 steps off the poles); a fixed
    iteration count keeps it jit- and vmap-friendly.
    """
    x, y, z = xyz_m[..., 0], xyz_m[..., 1], xyz_m[..., 2]
    lon = jnp.arctan2(y, x)
    p = jnp.hypot(x, y)
    lat = jnp.arctan2(z, p * (1.0 - E2))
    h = jnp.zeros_like(p)
    for _ in range(iterations):
        _, r_n = radii(lat)
        h = p / jnp.cos(lat) - r_n
        lat = jnp.arctan2(z, p * (1.0 - E2 * r_n / (r_n + h)))
    _, r_n = radii(lat)
    h = p / jnp.cos(lat) - r_n
    return lat, lon, h


def schuler_angular_frequency(lat_rad, height_m=0.0):
    """Schuler angular frequency ``sqrt(g / R)`` rad/s with ``R = sqrt(R_M R_N) + h``."""
    r_m, r_n = radii(lat_rad)
    return jnp.sqrt(normal_gravity(lat_rad, height_m) / (jnp.sqrt(r_m * r_n) + height_m))
