"""IMU simulator: exact error-free physics, turntable kinematics, noise statistics, CLI.

External facts used: WGS-84 Earth rate 7.2921151467e-5 rad/s and normal gravity
(pyins' Somigliana gravity), the rotation composition of strapdown increments, the Allan deviation
of each noise type (IEEE 952; allantools as the reference estimator), Student-t kurtosis.
"""

from __future__ import annotations

import dataclasses
import json
import math

import allantools
import numpy as np
import pytest
import scipy.stats

from kfjax import cli
from kfjax.core.earth import normal_gravity
from kfjax.core.errors import ConfigError
from kfjax.core.rotation import dcm_from_euler, dcm_from_rotvec, quat_to_dcm, rotvec_from_dcm
from kfjax.core.units import ARCSEC, DEG, DEG_PER_H, DEG_PER_H_PER_SQRT_H, DEG_PER_SQRT_H, UG
from kfjax.sim import (
    ImuErrorModel,
    analytic_allan_deviation,
    bias_instability_components,
    gauss_markov_allan_variance,
    paper_error_model,
    psins_error_model,
    quantum_from_quantization,
    simulate_paper,
    simulate_psins_two_position,
    simulate_static,
    simulate_two_position,
)

OMEGA_IE = 7.2921151467e-5  # WGS-84, rad/s (external constant)
NONE = ImuErrorModel.none()


def _c_bn(roll, pitch, heading):
    return np.asarray(dcm_from_euler(roll * DEG, pitch * DEG, heading * DEG))


def _oadev(x, rate, taus):
    t, ad, _, _ = allantools.oadev(np.asarray(x), rate=rate, data_type="freq",
                                   taus=np.asarray(taus, dtype=float))
    assert np.allclose(t, taus)
    return ad


# --- error-free physics -------------------------------------------------------------------------


@pytest.mark.parametrize("kind", ["increment", "rate"])
def test_static_error_free_is_exact(kind):
    lat, roll, pitch, heading = 55.0, -5.0, 10.0, 110.0
    log = simulate_static(duration_s=20.0, rate_hz=10.0, latitude_deg=lat, longitude_deg=37.0,
                          height_m=150.0, roll_deg=roll, pitch_deg=pitch, heading_deg=heading,
                          errors=NONE, seed=1, sample_kind=kind)
    c = _c_bn(roll, pitch, heading)
    L = lat * DEG
    w = c.T @ np.array([0.0, OMEGA_IE * math.cos(L), OMEGA_IE * math.sin(L)])
    f = c.T @ np.array([0.0, 0.0, float(normal_gravity(L, 150.0))])
    scale = 0.1 if kind == "increment" else 1.0
    assert log.kind == kind and log.n_samples == 200 and log.gyro.dtype == np.float64
    np.testing.assert_allclose(log.gyro, np.broadcast_to(w * scale, (200, 3)), rtol=0,
                               atol=1e-15 * np.linalg.norm(w * scale))
    np.testing.assert_allclose(log.accel, np.broadcast_to(f * scale, (200, 3)), rtol=0,
                               atol=1e-15 * np.linalg.norm(f * scale))
    np.testing.assert_allclose(log.t_s, np.arange(1, 201) / 10.0, rtol=0, atol=1e-12)


def test_static_axes_and_gravity_external():
    # Heading 90 deg (body y east, body x south): Earth rate north component reads -W cos L on x.
    import pyins.earth

    log = simulate_static(duration_s=1.0, rate_hz=10.0, latitude_deg=40.0, height_m=0.0,
                          heading_deg=90.0, errors=NONE, seed=0, sample_kind="rate")
    L = 40.0 * DEG
    np.testing.assert_allclose(log.gyro[0], [-OMEGA_IE * math.cos(L), 0, OMEGA_IE * math.sin(L)],
                               rtol=0, atol=1e-18)
    np.testing.assert_allclose(log.accel[0], [0, 0, pyins.earth.gravity(40.0, 0.0)], rtol=1e-12,
                               atol=1e-14)
    eq = simulate_static(duration_s=1.0, rate_hz=10.0, latitude_deg=0.0, height_m=0.0,
                         errors=NONE, seed=0, sample_kind="rate")
    np.testing.assert_allclose(eq.accel[0], [0, 0, 9.7803253359], rtol=1e-15, atol=0)
    np.testing.assert_allclose(eq.gyro[0], [0, OMEGA_IE, 0], rtol=1e-15, atol=1e-20)


def _compose(log, c0):
    """Strapdown attitude from the increments: C_k = exp(-[w_ie^n x] dt) C_{k-1} exp([phi_k x]),
    phi_k = dtheta_k + dtheta_{k-1} x dtheta_k / 12 (two-sample coning), exact exponentials."""
    dth = log.gyro
    phi = dth.copy()
    phi[1:] += np.cross(dth[:-1], dth[1:]) / 12.0
    L = log.latitude_rad
    wn = np.array([0.0, OMEGA_IE * math.cos(L), OMEGA_IE * math.sin(L)])
    e_n = np.asarray(dcm_from_rotvec(-wn * log.dt_s))
    e_b = np.asarray(dcm_from_rotvec(phi))
    out = np.empty((log.n_samples, 3, 3))
    c = c0
    for k in range(log.n_samples):
        c = e_n @ c @ e_b[k]
        out[k] = c
    return out


def _angle(c_a, c_b):
    return float(np.linalg.norm(np.asarray(rotvec_from_dcm(c_a.T @ c_b))))


@pytest.mark.parametrize("axis", ["x", "y", "z", (1.0, -2.0, 0.5)])
def test_two_position_turn_composes_to_the_nominal_rotation(axis):
    rpy = (5.0, -10.0, 30.0)
    log = simulate_two_position(static1_s=2.0, rotation_s=4.0, static2_s=2.0, rotation_axis=axis,
                                rotation_angle_deg=180.0, rate_hz=50.0, latitude_deg=34.0,
                                roll_deg=rpy[0], pitch_deg=rpy[1], heading_deg=rpy[2],
                                errors=NONE, seed=0)
    a = {"x": [1, 0, 0], "y": [0, 1, 0], "z": [0, 0, 1]}.get(axis, axis)
    a = np.asarray(a, dtype=float) / np.linalg.norm(a)
    c0 = _c_bn(*rpy)
    c_end = c0 @ np.asarray(dcm_from_rotvec(np.pi * a))
    cs = _compose(log, c0)
    assert _angle(cs[-1], c_end) < 1e-9
    # the truth series (quaternion b->n) along the whole log
    idx = np.rint(log.truth.series_t_s * log.rate_hz).astype(int) - 1
    c_truth = np.asarray(quat_to_dcm(log.truth.series_quat_bn))
    assert max(_angle(c_truth[i], cs[k]) for i, k in enumerate(idx)) < 1e-9
    assert _angle(c_truth[-1], c_end) < 1e-12
    # rotation happened inside the rotation segment only (half way: 90 deg)
    seg = [s for s in log.segments if s.kind == "rotation"][0]
    assert (seg.start_s, seg.end_s, seg.angle_deg) == (2.0, 6.0, 180.0)
    k_mid = int(round(4.0 * log.rate_hz)) - 1
    assert abs(_angle(c0, cs[k_mid]) - np.pi / 2) < 1e-9
    # static segments match the static formula at their attitudes
    L = log.latitude_rad
    wn = np.array([0.0, OMEGA_IE * math.cos(L), OMEGA_IE * math.sin(L)])
    g = float(normal_gravity(L, log.height_m))
    s2 = log.segments[2]
    c2 = _c_bn(s2.roll_deg, s2.pitch_deg, s2.heading_deg)
    assert _angle(c2, c_end) < 1e-12
    for c, sl in ((c0, slice(0, 100)), (c_end, slice(300, 400))):
        np.testing.assert_allclose(log.gyro[sl], np.broadcast_to(c.T @ wn * 0.02, (100, 3)),
                                   rtol=0, atol=1e-13 * OMEGA_IE * 0.02)
        np.testing.assert_allclose(log.accel[sl], np.broadcast_to(c.T @ [0, 0, g] * 0.02, (100, 3)),
                                   rtol=0, atol=1e-13 * g * 0.02)


def test_turntable_specific_force_is_gravity_rotated():
    # Level, turn about z: the specific force stays [0, 0, g] to rounding; turn about y by 180 deg
    # turns the IMU upside down: the mean specific force of the second position is [0, 0, -g].
    log = simulate_two_position(static1_s=1.0, rotation_s=2.0, static2_s=1.0, rotation_axis="y",
                                rate_hz=20.0, errors=NONE, seed=0, sample_kind="rate")
    g = float(normal_gravity(34.0 * DEG, 480.0))
    np.testing.assert_allclose(log.accel[-1], [0, 0, -g], atol=1e-12)
    # |mean of a vector turning by dphi over the interval| = g sinc-like: g (1 - dphi^2 / 24 + ...)
    norm = np.linalg.norm(log.accel, axis=1)
    dphi = np.linalg.norm(log.gyro, axis=1) * log.dt_s
    assert np.all(norm <= g * (1 + 1e-15))
    np.testing.assert_allclose(norm, g * (1 - dphi**2 / 24), rtol=1e-6)
    # integral of the table rate: the y increments of the turn sum to pi (+ Earth rate part)
    inc = simulate_two_position(static1_s=0.0, rotation_s=2.0, static2_s=0.0, rotation_axis="y",
                                rate_hz=20.0, errors=NONE, seed=0)
    assert abs(inc.gyro[:, 1].sum() - np.pi) < 2 * OMEGA_IE * 2.0


# --- error model: biases, noise statistics --------------------------------------------------------


def test_constant_bias_is_the_mean_offset():
    bias = ImuErrorModel(gyro_bias_deg_per_h=(0.01, -0.02, 0.005), accel_bias_ug=(50, -100, 20))
    kw = dict(duration_s=10.0, rate_hz=10.0, roll_deg=3.0, pitch_deg=-4.0, heading_deg=200.0,
              seed=2)
    clean = simulate_static(errors=NONE, **kw)
    biased = simulate_static(errors=bias, **kw)
    dg = np.mean(biased.gyro - clean.gyro, axis=0) / biased.dt_s
    da = np.mean(biased.accel - clean.accel, axis=0) / biased.dt_s
    np.testing.assert_allclose(dg, np.array([0.01, -0.02, 0.005]) * math.pi / 180 / 3600,
                               rtol=1e-9)
    np.testing.assert_allclose(da, np.array([50, -100, 20]) * 1e-6 * 9.7803267715, rtol=1e-9)
    np.testing.assert_array_equal(biased.truth.gyro_bias_rad_per_s, bias.gyro_bias_rad_per_s)
    np.testing.assert_allclose(biased.truth.series_accel_bias_m_per_s2,
                               np.broadcast_to(bias.accel_bias_m_per_s2, (100, 3)), rtol=1e-15)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_white_noise_allan_arw_vrw(seed):
    m = ImuErrorModel(arw_deg_per_sqrt_h=0.01, vrw_ug_per_sqrt_hz=(20.0, 10.0, 40.0))
    log = simulate_static(duration_s=1800.0, rate_hz=20.0, errors=m, seed=seed)
    w, f = log.rates()
    for ax in range(3):
        arw = _oadev(w[:, ax], 20.0, [1.0])[0] / DEG_PER_SQRT_H  # sigma(1 s) = N
        assert abs(arw / 0.01 - 1) < 0.1
        vrw = _oadev(f[:, ax], 20.0, [1.0])[0] / UG
        assert abs(vrw / m.vrw_ug_per_sqrt_hz[ax] - 1) < 0.1


def test_gauss_markov_allan_formula():
    # limits: (2/3) s^2 x for small x, 2 s^2 / x for large x; continuity at the series switch
    assert gauss_markov_allan_variance(1e-6, 1.0, 2.0) == pytest.approx(4 / 3 * 1e-6, rel=1e-5)
    assert gauss_markov_allan_variance(1e4, 1.0, 2.0) == pytest.approx(2 * 2.0 / 1e4, rel=1e-3)
    # the closed form in 50-digit decimal arithmetic, across the small-x series switch
    import decimal

    decimal.getcontext().prec = 50
    for x in (1e-5, 1e-3, 0.0999, 0.1001, 0.3, 3.0, 30.0):
        d = decimal.Decimal(x)
        ref = 2 / d * (1 - (3 - 4 * (-d).exp() + (-2 * d).exp()) / (2 * d))
        assert gauss_markov_allan_variance(x, 1.0) == pytest.approx(float(ref), rel=1e-12)
    # Monte Carlo: an exact AR(1) discretisation (written here), allantools as the estimator
    rng = np.random.default_rng(7)
    dt, t_corr, n = 0.1, 5.0, 200_000
    a = math.exp(-dt / t_corr)
    x = np.empty(n)
    x[0] = rng.standard_normal()
    e = rng.standard_normal(n) * math.sqrt(1 - a * a)
    for k in range(1, n):
        x[k] = a * x[k - 1] + e[k]
    taus = np.array([1.0, 5.0, 10.0, 30.0])
    ad = _oadev(x, 1 / dt, taus)
    ref = np.sqrt(gauss_markov_allan_variance(taus, t_corr))
    np.testing.assert_allclose(ad, ref, rtol=0.1)


def test_bias_instability_analytic_floor_is_flat():
    for rng_s in [(10.0, 1e4), (1.0, 100.0), (3.0, 50.0)]:
        m = ImuErrorModel(gyro_bias_instability_deg_per_h=0.02, accel_bias_instability_ug=7.0,
                          bias_instability_tau_range_s=rng_s)
        taus = np.logspace(math.log10(rng_s[0]), math.log10(rng_s[1]), 40)
        ad = analytic_allan_deviation(m, taus)
        np.testing.assert_allclose(ad["gyro_deg_per_h"], 0.664 * 0.02, rtol=0.01)
        np.testing.assert_allclose(ad["accel_ug"], 0.664 * 7.0, rtol=0.01)
        times, weights = bias_instability_components(rng_s)
        assert np.all(weights >= 0) and times[0] < rng_s[0] and times[-1] == pytest.approx(rng_s[1])


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_bias_instability_and_rrw_allan(seed):
    bi = ImuErrorModel(gyro_bias_instability_deg_per_h=(0.01, 0.02, 0.005),
                       accel_bias_instability_ug=10.0, bias_instability_tau_range_s=(1.0, 100.0))
    log = simulate_static(duration_s=7200.0, rate_hz=10.0, errors=bi, seed=seed)
    w, f = log.rates()
    taus = [1, 2, 3, 5, 7, 10, 20, 30]
    for ax in range(3):
        b = np.mean(_oadev(w[:, ax], 10.0, taus)) / 0.664 / DEG_PER_H
        assert abs(b / bi.gyro_bias_instability_deg_per_h[ax] - 1) < 0.1
        b = np.mean(_oadev(f[:, ax], 10.0, taus)) / 0.664 / UG
        assert abs(b / 10.0 - 1) < 0.1
    rrw = ImuErrorModel(gyro_rrw_deg_per_h_per_sqrt_h=0.01, accel_rrw_ug_per_sqrt_s=1.0)
    log = simulate_static(duration_s=3600.0, rate_hz=10.0, errors=rrw, seed=seed)
    w, f = log.rates()
    taus = np.array([1.0, 2.0, 3.0, 5.0, 10.0])
    for ax in range(3):
        k = np.mean(_oadev(w[:, ax], 10.0, taus) / np.sqrt(taus / 3)) / DEG_PER_H_PER_SQRT_H
        assert abs(k / 0.01 - 1) < 0.1
        k = np.mean(_oadev(f[:, ax], 10.0, taus) / np.sqrt(taus / 3)) / UG
        assert abs(k / 1.0 - 1) < 0.1


def test_combined_model_matches_analytic_allan():
    m = ImuErrorModel(arw_deg_per_sqrt_h=0.005, gyro_bias_instability_deg_per_h=0.01,
                      gyro_rrw_deg_per_h_per_sqrt_h=0.02, vrw_ug_per_sqrt_hz=10.0,
                      accel_bias_instability_ug=3.0, accel_rrw_ug_per_sqrt_s=0.05,
                      gyro_quantization_arcsec=0.05, bias_instability_tau_range_s=(2.0, 200.0))
    log = simulate_static(duration_s=7200.0, rate_hz=10.0, errors=m, seed=11)
    w, f = log.rates()
    taus = np.array([0.2, 0.5, 1.0, 3.0, 10.0, 30.0, 100.0])
    ref = analytic_allan_deviation(m, taus)
    for ax in range(3):
        np.testing.assert_allclose(_oadev(w[:, ax], 10.0, taus) / DEG_PER_H,
                                   ref["gyro_deg_per_h"][:, ax], rtol=0.15)
        np.testing.assert_allclose(_oadev(f[:, ax], 10.0, taus) / UG, ref["accel_ug"][:, ax],
                                   rtol=0.15)


def test_heavy_tail_same_variance_higher_kurtosis():
    kw = dict(duration_s=20000.0, rate_hz=10.0, seed=5)
    gauss = simulate_static(errors=ImuErrorModel(arw_deg_per_sqrt_h=0.01), **kw)
    heavy = simulate_static(errors=ImuErrorModel(arw_deg_per_sqrt_h=0.01, heavy_tail_dof=6.0),
                            **kw)
    clean = simulate_static(errors=NONE, **kw)
    ng = (gauss.gyro - clean.gyro).ravel()
    nh = (heavy.gyro - clean.gyro).ravel()
    sigma = 0.01 * DEG_PER_SQRT_H * math.sqrt(0.1)  # increment noise sigma N sqrt(dt)
    assert np.std(ng) / sigma == pytest.approx(1.0, abs=0.01)
    assert np.std(nh) / sigma == pytest.approx(1.0, abs=0.03)
    assert scipy.stats.kurtosis(ng, fisher=False) == pytest.approx(3.0, abs=0.1)
    assert scipy.stats.kurtosis(nh, fisher=False) > 4.5  # Student-t nu = 6: 3 + 6/(nu-4) = 6


def test_quantisation_integer_quanta_and_carried_residual():
    q_g, q_a = 0.1, 2e-5  # IEEE Q: arcsec, m/s
    base = ImuErrorModel(arw_deg_per_sqrt_h=0.01, vrw_ug_per_sqrt_hz=20.0,
                         accel_bias_ug=(30.0, 0.0, 0.0))
    quant = dataclasses.replace(base, gyro_quantization_arcsec=q_g, accel_quantization_m_per_s=q_a)
    kw = dict(duration_s=600.0, rate_hz=20.0, roll_deg=10.0, heading_deg=45.0, seed=3)
    raw = simulate_static(errors=base, **kw)
    qnt = simulate_static(errors=quant, **kw)
    assert float(quantum_from_quantization(q_a)) == pytest.approx(math.sqrt(12) * q_a, rel=1e-15)
    for raw_x, q_x, q in ((raw.gyro, qnt.gyro, math.sqrt(12) * q_g * ARCSEC),
                          (raw.accel, qnt.accel, math.sqrt(12) * q_a)):
        counts = q_x / q
        np.testing.assert_allclose(counts, np.rint(counts), rtol=0, atol=1e-6)
        assert np.max(np.abs(counts)) > 1  # increments span several quanta
        drift = np.cumsum(q_x, axis=0) - np.cumsum(raw_x, axis=0)
        assert np.max(np.abs(drift)) <= q * (1 + 1e-6)
        assert np.max(np.abs(drift)) > 0.3 * q  # not trivially equal
    # The quantisation Allan term 3 Q^2 / tau^2 (IEEE 952) holds for a dithered input: white noise
    # with sigma = q / 2 per sample (Widrow); here it raises sigma(0.1 s) by 41 % over white alone.
    arw = 0.002
    sigma = arw * DEG_PER_SQRT_H * math.sqrt(0.1)
    q_coef = 2 * sigma / math.sqrt(12) / ARCSEC  # IEEE Q (arcsec) of a quantum 2 sigma
    only_q = ImuErrorModel(arw_deg_per_sqrt_h=arw, gyro_quantization_arcsec=q_coef)
    taus = [0.1, 0.2, 0.5]
    ref = analytic_allan_deviation(only_q, taus)["gyro_deg_per_h"] * DEG_PER_H
    white = analytic_allan_deviation(ImuErrorModel(arw_deg_per_sqrt_h=arw), taus)["gyro_deg_per_h"]
    assert ref[0, 0] / (white[0, 0] * DEG_PER_H) > 1.4
    log = simulate_static(duration_s=3600.0, rate_hz=10.0, heading_deg=33.0, errors=only_q, seed=4)
    for ax in range(3):
        np.testing.assert_allclose(_oadev(log.rates()[0][:, ax], 10.0, taus), ref[:, ax], rtol=0.05)


def test_reproducibility_and_independent_streams():
    m = paper_error_model(0)
    a = simulate_two_position(static1_s=5, rotation_s=2, static2_s=5, rate_hz=20, errors=m, seed=9)
    b = simulate_two_position(static1_s=5, rotation_s=2, static2_s=5, rate_hz=20, errors=m, seed=9)
    c = simulate_two_position(static1_s=5, rotation_s=2, static2_s=5, rate_hz=20, errors=m, seed=10)
    np.testing.assert_array_equal(a.gyro, b.gyro)
    np.testing.assert_array_equal(a.accel, b.accel)
    assert not np.any(a.gyro == c.gyro) and not np.any(a.accel == c.accel)
    # switching on an accelerometer term leaves the gyro noise unchanged
    d = simulate_two_position(static1_s=5, rotation_s=2, static2_s=5, rate_hz=20, seed=9,
                              errors=dataclasses.replace(m, accel_bias_instability_ug=5.0))
    np.testing.assert_array_equal(a.gyro, d.gyro)
    assert not np.array_equal(a.accel, d.accel)


# --- scenarios ----------------------------------------------------------------------------------


def test_paper_scenario_shared_biases_independent_noise():
    cal, nav = simulate_paper(4, rate_hz=10.0, navigation_duration_s=1200.0)
    m = paper_error_model(4)
    assert cal.n_samples == 12000 and cal.rate_hz == 10.0 and nav.n_samples == 12000
    assert [s.kind for s in cal.segments] == ["static", "rotation", "static"]
    assert [(s.start_s, s.end_s) for s in cal.segments] == [(0, 591), (591, 609), (609, 1200)]
    assert cal.segments[1].angle_deg == 180.0 and cal.segments[1].axis == "z"
    assert cal.segments[2].heading_deg == pytest.approx(180.0, abs=1e-9)
    for log in (cal, nav):
        np.testing.assert_array_equal(log.truth.gyro_bias_rad_per_s, m.gyro_bias_rad_per_s)
        np.testing.assert_array_equal(log.truth.accel_bias_m_per_s2, m.accel_bias_m_per_s2)
        assert log.truth.noise == m.to_dict()
    assert cal.extra["role"] == "calibration" and nav.extra["role"] == "navigation"
    clean_nav = simulate_static(duration_s=1200.0, rate_hz=10.0, latitude_deg=34.25,
                                longitude_deg=108.95, height_m=400.0, errors=NONE)
    noise_nav = nav.gyro[:, 0] - clean_nav.gyro[:, 0]
    noise_cal = cal.gyro[:6000, 0] - clean_nav.gyro[:6000, 0]
    assert abs(np.corrcoef(noise_nav[:6000], noise_cal)[0, 1]) < 0.05
    # the default noise: ARW 0.002 deg/sqrt(h) (increment sigma N sqrt(dt))
    sigma = 0.002 * DEG_PER_SQRT_H * math.sqrt(0.1)
    assert np.std(noise_nav) / sigma == pytest.approx(1.0, abs=0.05)
    # biases drawn at the spec sigma
    draws = np.array([paper_error_model(s).gyro_bias_deg_per_h for s in range(300)])
    assert np.std(draws) == pytest.approx(0.01, rel=0.1)
    draws = np.array([psins_error_model(s).accel_bias_ug for s in range(300)])
    assert np.std(draws) == pytest.approx(100.0, rel=0.1)


def test_psins_scenario():
    log = simulate_psins_two_position(3, rate_hz=10.0)
    assert log.rate_hz == 10.0 and log.n_samples == 3000
    assert [(s.start_s, s.end_s) for s in log.segments] == [(0, 140), (140, 160), (160, 300)]
    assert log.extra["psins_initial_attitude_error_deg"] == [0.1, 0.1, 0.5]
    assert (log.latitude_rad, log.longitude_rad, log.height_m) == (34 * DEG, 116 * DEG, 480.0)
    m = psins_error_model(3)
    assert log.truth.noise == m.to_dict()
    assert m.arw_deg_per_sqrt_h == 1e-4 and m.vrw_ug_per_sqrt_hz == 1.0
    assert simulate_psins_two_position(3).rate_hz == 100.0


def test_error_model_dict_roundtrip_and_allan_fit():
    m = ImuErrorModel(gyro_bias_deg_per_h=(0.01, 0.0, -0.02), accel_bias_ug=50,
                      arw_deg_per_sqrt_h=0.002, heavy_tail_dof=5, gyro_quantization_arcsec=0.1)
    d = json.loads(json.dumps(m.to_dict()))
    assert ImuErrorModel.from_dict(d) == m
    fit = {"arw_deg_per_sqrt_h": [0.001, 0.002, 0.003], "vrw_ug_per_sqrt_hz": [5, 6, 7],
           "gyro_bias_instability_deg_per_h": [0.003, None, 0.001],
           "gyro_rate_ramp_deg_per_h_per_h": [1, 1, 1], "method": "nnls", "unresolved": []}
    f = ImuErrorModel.from_allan_fit(fit)
    assert f.arw_deg_per_sqrt_h == (0.001, 0.002, 0.003)
    assert f.gyro_bias_instability_deg_per_h == (0.003, 0.0, 0.001)
    assert f.accel_bias_instability_ug == 0.0 and f.gyro_rrw_deg_per_h_per_sqrt_h == 0.0
    assert f.gyro_bias_deg_per_h == 0.0
    with pytest.raises(ConfigError, match="bogus"):
        ImuErrorModel.from_dict({"bogus": 1})
    with pytest.raises(ConfigError, match="arw_deg_per_sqrt_h"):
        ImuErrorModel(arw_deg_per_sqrt_h=-1.0)
    with pytest.raises(ConfigError, match="heavy_tail_dof"):
        ImuErrorModel(heavy_tail_dof=2.0)
    with pytest.raises(ConfigError, match="accel_bias_ug"):
        ImuErrorModel(accel_bias_ug=(1.0, 2.0))
    with pytest.raises(ConfigError, match="duration_s"):
        simulate_static(duration_s=1.05, rate_hz=10.0, errors=NONE)
    with pytest.raises(ConfigError, match="rotation_axis"):
        simulate_two_position(rotation_axis="w", errors=NONE)


# --- CLI ----------------------------------------------------------------------------------------


def test_cli_writes_files_that_read_back(tmp_path, capsys):
    from kfjax.io.mcap import read_log

    out = tmp_path / "s.mcap"
    rc = cli.main(["simulate", "static", "--out", str(out), "--seed", "2",
                   "--set", "duration_s=30",
                   "--set", "rate_hz=10", "--set", "errors=none", "--set",
                   "accel_bias_ug=0,100,0", "--set", "heading_deg=30"])
    assert rc == 0
    line = capsys.readouterr().out.strip().splitlines()
    assert len(line) == 1 and "300 samples" in line[0] and "[0, 100, 0] micro-g" in line[0]
    log = read_log(out)
    ref = simulate_static(duration_s=30.0, rate_hz=10.0, heading_deg=30.0, seed=2,
                          errors=ImuErrorModel(accel_bias_ug=(0.0, 100.0, 0.0)))
    np.testing.assert_array_equal(log.gyro, ref.gyro)
    np.testing.assert_array_equal(log.accel, ref.accel)
    np.testing.assert_allclose(log.truth.accel_bias_m_per_s2, [0, 100 * UG, 0], rtol=1e-15)

    folder = tmp_path / "paper"
    rc = cli.main(["simulate", "paper", "--out", str(folder), "--set", "rate_hz=5",
                   "--set", "navigation_duration_s=60", "--set", "calibration_duration_s=218"])
    assert rc == 0
    assert len(capsys.readouterr().out.strip().splitlines()) == 2
    cal, nav = read_log(folder / "calibration.mcap"), read_log(folder / "navigation.mcap")
    assert cal.n_samples == 218 * 5 and nav.n_samples == 300
    assert cal.segments[0].end_s == 100.0
    np.testing.assert_array_equal(cal.truth.gyro_bias_rad_per_s, nav.truth.gyro_bias_rad_per_s)

    fit = tmp_path / "fit.json"
    fit.write_text(json.dumps({"fit": {"arw_deg_per_sqrt_h": [0.5, 0.5, 0.5]}}))
    out2 = tmp_path / "n.mcap"
    assert cli.main(["simulate", "psins-two-position", "--out", str(out2), "--noise", str(fit),
                     "--set", "rate_hz=10", "--set", "vrw_ug_per_sqrt_hz=0"]) == 0
    log = read_log(out2)
    assert log.truth.noise["arw_deg_per_sqrt_h"] == [0.5, 0.5, 0.5]
    assert log.truth.noise["vrw_ug_per_sqrt_hz"] == 0.0
    np.testing.assert_array_equal(log.truth.accel_bias_m_per_s2,
                                  psins_error_model(0).accel_bias_m_per_s2)


@pytest.mark.parametrize("args, needle", [
    (["--set", "bogus=1"], "bogus"),
    (["--set", "arw_deg_per_sqrt_h=abc"], "arw_deg_per_sqrt_h"),
    (["--set", "gyro_bias_deg_per_h=1,2"], "gyro_bias_deg_per_h"),
    (["--set", "rotation_s=1"], "rotation_s"),  # not a key of 'static'
    (["--set", "heavy_tail_dof=1"], "heavy_tail_dof"),
])
def test_cli_bad_set_exits_2_with_one_line(tmp_path, capsys, args, needle):
    rc = cli.main(["simulate", "static", "--out", str(tmp_path / "x.mcap"), *args])
    err = capsys.readouterr().err.strip().splitlines()
    assert rc == 2 and len(err) == 1 and err[0].startswith("kfjax: ") and needle in err[0]
    assert not (tmp_path / "x.mcap").exists()
    if needle == "bogus":
        assert "valid keys" in err[0] and "duration_s" in err[0] and "accel_bias_ug" in err[0]


def test_first_order_gauss_markov_bias():
    # A single first-order GM bias: stationary variance sigma^2 and autocorrelation exp(-lag/T)
    # (the defining facts of the process), read off the error series of a noise-free-but-GM log.
    sigma, T, dt = 0.05, 20.0, 0.1
    err = ImuErrorModel(gyro_gm_sigma_deg_per_h=sigma, accel_gm_sigma_ug=30.0,
                        gm_correlation_time_s=T)
    log = simulate_static(duration_s=20000.0, rate_hz=1 / dt, errors=err, seed=5)
    perfect = simulate_static(duration_s=20000.0, rate_hz=1 / dt, errors=ImuErrorModel.none(),
                              seed=5)
    b = (log.gyro - perfect.gyro) / dt / DEG_PER_H  # deg/h, (n, 3): the GM bias itself
    # ~500 correlation times per axis: variance to ~6% per axis, pooled over 3 axes ~4%
    assert np.mean(b**2) == pytest.approx(sigma**2, rel=0.12)
    lag = int(T / dt)
    rho = np.mean(b[:-lag] * b[lag:]) / np.mean(b**2)
    assert rho == pytest.approx(np.exp(-1.0), abs=0.06)
    a = (log.accel - perfect.accel) / dt / UG
    assert np.sqrt(np.mean(a**2)) == pytest.approx(30.0, rel=0.06)
    # and the model's analytic Allan deviation carries it: peak ~0.62 sigma near tau = 1.9 T
    tau = np.logspace(0, 3, 200)
    adev = analytic_allan_deviation(err, tau)["gyro_deg_per_h"][:, 0]
    k = np.argmax(adev)
    assert adev[k] == pytest.approx(0.6178 * sigma, rel=0.01)
    assert tau[k] == pytest.approx(1.89 * T, rel=0.05)
