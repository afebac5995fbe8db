"""Earth model against WGS-84 published values and pymap3d."""

import numpy as np
import pymap3d
import pymap3d.lox
import pymap3d.rcurve
import pytest

from kfjax.core import earth


def test_normal_gravity_equator_and_pole():
    # WGS-84 (NIMA TR8350.2) normal gravity: equator 9.7803253359, pole 9.8321849378 m/s^2.
    assert abs(float(earth.normal_gravity(0.0)) - 9.7803253359) < 1e-9
    assert abs(float(earth.normal_gravity(np.pi / 2)) - 9.8321849378) < 1e-9
    assert abs(float(earth.normal_gravity(-np.pi / 2)) - 9.8321849378) < 1e-9


def test_free_air_gradient():
    # Near the surface normal gravity falls by ~3.086e-6 m/s^2 per metre (free-air gradient).
    g0 = float(earth.normal_gravity(np.deg2rad(45.0), 0.0))
    g1 = float(earth.normal_gravity(np.deg2rad(45.0), 1000.0))
    assert (g0 - g1) / 1000.0 == pytest.approx(3.086e-6, rel=3e-3)


@pytest.mark.parametrize("lat_deg", [-89.0, -55.0, 0.0, 34.0, 55.0, 80.0])
def test_radii_against_pymap3d(lat_deg):
    lat = np.deg2rad(lat_deg)
    r_m, r_n = earth.radii(lat)
    assert float(r_n) == pytest.approx(pymap3d.rcurve.transverse(lat_deg), rel=1e-13)
    assert float(r_m) == pytest.approx(pymap3d.rcurve.meridian(lat_deg), rel=1e-13)
    if lat_deg <= 1.0:  # meridian_dist is an unsigned distance from the equator
        return
    # R_M again as the derivative of the meridian arc length, by central difference.
    d = 1e-6
    m_ref = (pymap3d.lox.meridian_dist(lat + d, deg=False) - pymap3d.lox.meridian_dist(lat - d, deg=False)) / (2 * d)
    assert float(r_m) == pytest.approx(m_ref, rel=1e-8)


def test_geodetic_ecef_against_pymap3d():
    rng = np.random.default_rng(0)
    lat = rng.uniform(-89, 89, 50)
    lon = rng.uniform(-180, 180, 50)
    h = rng.uniform(-400, 9000, 50)
    xyz = np.asarray(earth.geodetic_to_ecef(np.deg2rad(lat), np.deg2rad(lon), h))
    ref = np.stack(pymap3d.geodetic2ecef(lat, lon, h), axis=-1)
    np.testing.assert_allclose(xyz, ref, atol=1e-6)
    lat2, lon2, h2 = earth.ecef_to_geodetic(xyz)
    np.testing.assert_allclose(np.rad2deg(np.asarray(lat2)), lat, atol=1e-10)
    np.testing.assert_allclose(np.rad2deg(np.asarray(lon2)), lon, atol=1e-10)
    np.testing.assert_allclose(np.asarray(h2), h, atol=1e-5)


def test_earth_rate_and_schuler_period():
    lat = np.deg2rad(34.0)
    w = np.asarray(earth.earth_rate_n(lat))
    np.testing.assert_allclose(w, [0, 7.2921151467e-5 * np.cos(lat), 7.2921151467e-5 * np.sin(lat)])
    period_min = 2 * np.pi / float(earth.schuler_angular_frequency(lat)) / 60
    assert period_min == pytest.approx(84.4, abs=0.15)
