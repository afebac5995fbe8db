"""Strapdown navigation against external facts (WGS-84, the Schuler period) and against pyins."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference_gradient, static_increments

from kfjax.core import earth
from kfjax.core.errors import PrecisionError
from kfjax.core.rotation import dcm_from_euler, euler_from_dcm
from kfjax.core.units import DEG_PER_H, UG
from kfjax.io.data import increments_from_rates
from kfjax.nav.strapdown import (
    StrapdownConfig,
    history_lat_lon,
    horizontal_rmse_m,
    navigate,
    navigate_jit,
    static_state,
)


def test_error_free_static_pyins_case():
    # pyins' stationary test: 55 N, 37 E, 150 m, roll/pitch/heading -5/10/110 deg; here 1 h at
    # 100 Hz.  Thresholds: horizontal < 1e-3 m, velocity < 1e-6 m/s.
    dt, n = 0.01, 360_000
    C, dth, dv = static_increments(-5, 10, 110, 55.0, 150.0, dt, n)
    s0 = static_state(C, np.deg2rad(55.0), np.deg2rad(37.0), 150.0)
    final, hist = navigate_jit(dth, dv, dt, s0)
    assert hist.pos_en_m.shape == (n, 2)
    assert float(jnp.max(jnp.abs(hist.pos_en_m))) < 1e-3
    assert float(jnp.max(jnp.abs(hist.vel_enu_m_per_s))) < 1e-6
    r, p, h = euler_from_dcm(final.C_bn)
    np.testing.assert_allclose(np.rad2deg([r, p, h]), [-5, 10, 110], atol=1e-8)
    # the drift is really computed, not lost to rounding of an absolute latitude
    assert float(jnp.max(jnp.abs(hist.pos_en_m))) > 0.0


def _level_static(lat_deg, dt, n, gyro_bias_b=(0, 0, 0), accel_bias_b=(0, 0, 0)):
    C, dth, dv = static_increments(0, 0, 0, lat_deg, 0.0, dt, n)
    dth = dth + jnp.asarray(gyro_bias_b) * dt
    dv = dv + jnp.asarray(accel_bias_b) * dt
    return static_state(C, np.deg2rad(lat_deg), 0.0, 0.0), dth, dv


def _level_static_run(lat_deg, dt, minutes, **biases):
    """Navigate a level, north-facing (heading 0: x east, y north) static IMU carrying ``biases``;
    return the time, the [east, north] error, and R_M, g and the Schuler frequency at the site."""
    s0, dth, dv = _level_static(lat_deg, dt, int(minutes * 60 / dt), **biases)
    _, hist = navigate_jit(dth, dv, dt, s0)
    lat = np.deg2rad(lat_deg)
    r_m = float(earth.radii(lat)[0])
    g = float(earth.normal_gravity(lat))
    return np.asarray(hist.t_s), np.asarray(hist.pos_en_m), r_m, g, np.sqrt(g / r_m)


def test_schuler_oscillation_north_accel_bias():
    # A north accelerometer bias nab alone: north error R nab / g (1 - cos(w_s t)), peak 2 R nab / g
    # at half the Schuler period (84.4 min).  Earth-rate (Foucault) coupling turns the error vector
    # by W sin(L) t: at 34 N that is 0.05 rad after 20 min (cos: -0.12%) and lowers the peak by
    # ~0.13%, so: north component within 1% over 2-20 min, peak within 0.5% in size and time.
    nab = 100 * UG
    t, pos, r_m, g, w_s = _level_static_run(34.0, 0.1, 60, accel_bias_b=(0, nab, 0))
    expected = r_m * nab / g * (1 - np.cos(w_s * t))
    sel = (t >= 120) & (t <= 1200)
    np.testing.assert_allclose(pos[sel, 1], expected[sel], rtol=1e-2)
    mag = np.linalg.norm(pos, axis=1)
    k = np.argmax(mag)
    assert mag[k] == pytest.approx(2 * r_m * nab / g, rel=5e-3)
    assert t[k] == pytest.approx(np.pi / w_s, rel=5e-3)
    assert 1265 < mag[k] < 1275  # 1270.7 m measured at 34 N


def test_east_gyro_bias_short_term_growth():
    # Paper Table 2: an east gyro bias eps_E gives dL = -eps_E g t^3 / (6 R): in metres north
    # -eps_E g t^3 / 6.  This is the first term of -R eps (t - sin(w_s t) / w_s), whose relative
    # truncation error is (w_s t)^2 / 20 (0.7% at 5 min).
    eps = 0.01 * DEG_PER_H
    t, pos, r_m, g, w_s = _level_static_run(34.0, 0.1, 15, gyro_bias_b=(eps, 0, 0))
    north = pos[:, 1]
    short = -eps * g * t**3 / 6
    sel = (t >= 60) & (t <= 300)
    rel = np.abs(north[sel] / short[sel] - 1)
    assert np.all(rel <= (w_s * t[sel]) ** 2 / 20 * 1.2 + 1e-3)
    assert north[t == 300][0] < 0  # south, for a positive east gyro bias
    closed = -r_m * eps * (t - np.sin(w_s * t) / w_s)
    sel = t >= 60
    np.testing.assert_allclose(north[sel], closed[sel], rtol=2e-3)


def test_long_term_error_propagation_table1():
    """The paper's Table 1 (long-term static error propagation, Schuler, Foucault and Earth periods)
    against 8 h of navigation at 34 N, each bias alone, the bias-free run subtracted.

    The table as printed holds with its abbreviations read as e_L = sec L and t_L = tan L (c_ and
    s_ are cos and sin of w_s t, w_f t = W sin(L) t and W t).  The gyro entries hold to 1% of their
    peak (measured 0.2-0.7%).  The accelerometer entries drop the terms of order
    R nab / g * W / w_s (the Foucault and Earth-rate couplings of the tilt that cancels the bias:
    37.5 m here against peaks of 575 and 1266 m); they hold to 1.5 times that (measured 5.7, 20.9,
    20.8 and 45.5 m).  A wrong sign or a swapped entry is off by its whole peak."""
    lat_deg, dt, n = 34.0, 1.0, 8 * 3600
    lat = np.deg2rad(lat_deg)
    C, dth, dv = static_increments(0, 0, 0, lat_deg, 0.0, dt, n)
    s0 = static_state(C, lat, 0.0, 0.0)
    _, ref = navigate_jit(dth, dv, dt, s0)
    t = np.asarray(ref.t_s)
    r_m, r_n = (float(r) for r in earth.radii(lat)[:2])
    g = float(earth.normal_gravity(lat))
    w_ie = float(np.linalg.norm(earth.earth_rate_n(lat)))
    w_s, w_f = np.sqrt(g / r_m), w_ie * np.sin(lat)
    cs, ss, cf, sf = np.cos(w_s * t), np.sin(w_s * t), np.cos(w_f * t), np.sin(w_f * t)
    ce, se = np.cos(w_ie * t), np.sin(w_ie * t)
    cL, sL, eL, tL = np.cos(lat), np.sin(lat), 1 / np.cos(lat), np.tan(lat)
    nab, eps = 100 * UG, 0.01 * DEG_PER_H
    # bias (gyro, accel) in the level, north-facing body (x east, y north, z up); Table 1's
    # (dL, dlambda) in radians
    table1 = {
        "nab_E": ((0, 0, 0), (nab, 0, 0), nab / g * cs * sf, nab / g * eL * (1 - cs * cf)),
        "nab_N": ((0, 0, 0), (0, nab, 0), nab / g * (1 - cs * cf), -nab / g * eL * cs * sf),
        "eps_E": ((eps, 0, 0), (0, 0, 0), -eps * (se / w_ie - ss * cf / w_s),
                  -eps * eL * (sL / w_ie * (1 - ce) - ss * sf / w_s)),
        "eps_N": ((0, eps, 0), (0, 0, 0), -eps * (sL / w_ie * (1 - ce) - ss * sf / w_s),
                  eps * (cL * t + sL * tL / w_ie * se - eL / w_s * ss * cf)),
        "eps_U": ((0, 0, eps), (0, 0, 0), eps / w_ie * cL * (1 - ce), eps * sL * (t - se / w_ie)),
    }
    omitted_m = r_m * nab / g * w_ie / w_s
    for name, (gb, ab, d_lat, d_lon) in table1.items():
        _, hist = navigate_jit(dth + jnp.asarray(gb) * dt, dv + jnp.asarray(ab) * dt, dt, s0)
        err = np.asarray(hist.pos_en_m) - np.asarray(ref.pos_en_m)
        for axis, sim, formula in (("north", err[:, 1], d_lat * r_m),
                                   ("east", err[:, 0], d_lon * r_n * cL)):
            peak = np.max(np.abs(formula))
            tol = 1.5 * omitted_m if name.startswith("nab") else 0.01 * peak
            assert np.max(np.abs(sim - formula)) <= tol, (name, axis, peak)
            assert np.max(np.abs(sim)) > 500.0  # every entry moves the position by hundreds of m


@pytest.mark.parametrize("heading_deg", [0.0, 35.0])
def test_decimated_static_navigation_is_exact(heading_deg):
    """Error-free static navigation, 300 s at 100 Hz, in steps of 1, 10 and 100 samples: the
    velocity stays at zero to 1e-10 m/s and the position to 1e-8 m whatever the step (measured:
    1.5e-12 m/s at most, rounding).  Without the second-order term of the navigation frame's
    rotation over a step ([zeta x]^2 / 12) the 0.1 s and 1 s steps leave 5.9e-9 and 5.9e-7 m/s
    (growing as the step squared)."""
    dt, n = 0.01, 30_000
    C, dth, dv = static_increments(0, 0, heading_deg, 34.0, 0.0, dt, n)
    s0 = static_state(C, np.deg2rad(34.0), 0.0, 0.0)
    for d in (1, 10, 100):
        _, hist = navigate(dth, dv, dt, s0, config=StrapdownConfig(decimation=d))
        assert float(jnp.max(jnp.abs(hist.vel_enu_m_per_s))) < 1e-10, d
        assert float(jnp.max(jnp.abs(hist.pos_en_m))) < 1e-8, d


SWAP = np.array([[0, 1, 0], [1, 0, 0], [0, 0, -1.0]])  # NED<->ENU and FRD<->RFU


@pytest.fixture(scope="module")
def pyins_motion():
    from pyins import sim

    ref, imu = sim.generate_sine_velocity_motion(
        1e-2, 600, [55, 37, 1500], [5, -3, 0.0], velocity_change_amplitude=[1, 1, 0],
        sensor_type="increment",
    )
    ref_rate, imu_rate = sim.generate_sine_velocity_motion(
        1e-2, 600, [55, 37, 1500], [5, -3, 0.0], velocity_change_amplitude=[1, 1, 0],
        sensor_type="rate",
    )
    return {"increment": (ref, imu), "rate": (ref_rate, imu_rate)}


def _run_kfjax_on_pyins(ref, imu, sensor_type, dt):
    gyro = imu[["gyro_x", "gyro_y", "gyro_z"]].values @ SWAP.T
    accel = imu[["accel_x", "accel_y", "accel_z"]].values @ SWAP.T
    if sensor_type == "increment":  # pyins duplicates the first increment sample
        dth, dv = gyro[1:], accel[1:]
    else:  # rate samples: the trapezoid over the interval ending at each sample (ImuLog's rule)
        dth, dv = increments_from_rates(gyro, dt)[1:], increments_from_rates(accel, dt)[1:]
    r0 = ref.iloc[0]
    C0 = dcm_from_euler(*np.deg2rad([r0.roll, r0.pitch, r0.heading]))
    s0 = static_state(C0, np.deg2rad(r0.lat), np.deg2rad(r0.lon), r0.alt, [r0.VE, r0.VN, -r0.VD])
    _, hist = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), dt, s0,
                           config=StrapdownConfig(record_attitude=True))
    lat, lon = history_lat_lon(s0, hist)
    roll, pitch, heading = euler_from_dcm(hist.C_bn)
    return {
        "lat": np.rad2deg(np.asarray(lat)), "lon": np.rad2deg(np.asarray(lon)),
        "VE": np.asarray(hist.vel_enu_m_per_s[:, 0]), "VN": np.asarray(hist.vel_enu_m_per_s[:, 1]),
        "roll": np.rad2deg(np.asarray(roll)), "pitch": np.rad2deg(np.asarray(pitch)),
        "heading": np.rad2deg(np.asarray(heading)),
    }


def _differences(ours, ref):
    lat_ref = np.deg2rad(ref["lat"])
    r_m, r_n = earth.radii(lat_ref)
    ang = lambda a, b: np.abs((a - b + 180) % 360 - 180)
    return {
        "north": np.max(np.abs(np.deg2rad(ours["lat"] - ref["lat"]) * np.asarray(r_m))),
        "east": np.max(np.abs(np.deg2rad(ours["lon"] - ref["lon"]) * np.asarray(r_n) * np.cos(lat_ref))),
        "VN": np.max(np.abs(ours["VN"] - ref["VN"])), "VE": np.max(np.abs(ours["VE"] - ref["VE"])),
        "roll": np.max(ang(ours["roll"], ref["roll"])), "pitch": np.max(ang(ours["pitch"], ref["pitch"])),
        "heading": np.max(ang(ours["heading"], ref["heading"])),
    }


# pyins' own thresholds from its test_integrate_sine_velocity.
PYINS_THRESHOLDS = {
    "rate": {"north": 10.0, "east": 10.0, "VN": 1e-2, "VE": 1e-2, "roll": 1e-4, "pitch": 1e-4,
             "heading": 1e-4},
    "increment": {"north": 0.1, "east": 0.1, "VN": 1e-3, "VE": 1e-3, "roll": 1e-6, "pitch": 1e-6,
                  "heading": 1e-5},
}


@pytest.mark.parametrize("sensor_type", ["increment", "rate"])
def test_matches_pyins_reference_trajectory(pyins_motion, sensor_type):
    ref, imu = pyins_motion[sensor_type]
    ours = _run_kfjax_on_pyins(ref, imu, sensor_type, 1e-2)
    truth = {k: ref[k].values[1:] for k in ["lat", "lon", "VE", "VN", "roll", "pitch", "heading"]}
    diff = _differences(ours, truth)
    for key, thr in PYINS_THRESHOLDS[sensor_type].items():
        assert diff[key] < thr, (key, diff[key], thr)


def test_matches_pyins_integrator(pyins_motion):
    from pyins.strapdown import Integrator, compute_increments_from_imu

    ref, imu = pyins_motion["increment"]
    theirs = Integrator(ref.iloc[0], True).integrate(compute_increments_from_imu(imu, "increment"))
    ours = _run_kfjax_on_pyins(ref, imu, "increment", 1e-2)
    other = {k: theirs[k].values[1:] for k in ["lat", "lon", "VE", "VN", "roll", "pitch", "heading"]}
    diff = _differences(ours, other)
    for key, thr in PYINS_THRESHOLDS["increment"].items():
        assert diff[key] < thr, (key, diff[key], thr)


# --- differentiability -----------------------------------------------------------------------

_DT = 0.1
_N = 3000  # 5 min at 10 Hz


@pytest.fixture(scope="module")
def biased_static():
    true_g = jnp.array([0.02, -0.01, 0.03]) * DEG_PER_H
    true_a = jnp.array([80.0, -50.0, 20.0]) * UG
    C, dth, dv = static_increments(2, -3, 40, 45.0, 100.0, _DT, _N)
    s0 = static_state(C, np.deg2rad(45.0), np.deg2rad(7.0), 100.0)
    return s0, dth + true_g * _DT, dv + true_a * _DT


def _rmse_of_x(x_scaled, s0, dth, dv, config=StrapdownConfig()):
    _, hist = navigate(dth, dv, _DT, s0, x_scaled[:3] * DEG_PER_H, x_scaled[3:] * UG, config)
    return horizontal_rmse_m(hist.pos_en_m)


_rmse_jit = jax.jit(_rmse_of_x, static_argnames="config")
_grad_jit = jax.jit(jax.grad(_rmse_of_x), static_argnames="config")


def test_gradient_matches_central_difference(biased_static):
    x = np.array([0.0, 0.01, 0.0, 30.0, -20.0, 0.0])
    g = np.asarray(_grad_jit(jnp.asarray(x), *biased_static))
    fd = central_difference_gradient(lambda z: _rmse_jit(jnp.asarray(z), *biased_static), x,
                                     h=[1e-3] * 3 + [1e-1] * 3)
    np.testing.assert_allclose(g, fd, rtol=1e-5, atol=1e-5 * np.max(np.abs(fd)))
    jf = jax.jacfwd(_rmse_of_x)(jnp.asarray(x), *biased_static)
    np.testing.assert_allclose(jf, g, rtol=1e-10)


def test_checkpointing_gives_the_same_gradient(biased_static):
    x = jnp.array([0.01, 0.0, 0.0, 10.0, 0.0, 0.0])
    g_plain = _grad_jit(x, *biased_static, config=StrapdownConfig(checkpoint=None))
    g_ckpt = _grad_jit(x, *biased_static, config=StrapdownConfig(checkpoint=41))  # 3000 = 73*41+7
    np.testing.assert_allclose(g_ckpt, g_plain, rtol=1e-12)


def test_gradient_finite_at_zero_rotation():
    # zero increments: every attitude update has phi = 0 (the small-angle branch)
    z = jnp.zeros((200, 3))
    s0 = static_state(jnp.eye(3), 0.3, 0.0, 0.0)
    f = lambda b: jnp.sum(navigate(z, z, 0.01, s0, b, b)[1].pos_en_m ** 2)
    g = jax.grad(f)(jnp.zeros(3))
    assert np.all(np.isfinite(np.asarray(g)))


def test_vmap_over_biases(biased_static):
    xs = jnp.array([[0.0] * 6, [0.02, -0.01, 0.03, 80.0, -50.0, 20.0], [0.1] * 6])
    batched = jax.vmap(lambda x: _rmse_of_x(x, *biased_static))(xs)
    single = jnp.stack([_rmse_jit(x, *biased_static) for x in xs])
    np.testing.assert_allclose(batched, single, rtol=1e-12)
    assert float(batched[1]) < 1e-3 < float(batched[0])  # the true biases cancel the drift


def test_decimation_stays_within_one_percent():
    # Summing 10 samples per update on a static base keeps the position error within 1%.
    dt, n = 0.01, 180_000  # 30 min at 100 Hz
    s0, dth, dv = _level_static(34.0, dt, n, gyro_bias_b=(0.01 * DEG_PER_H, 0, 0),
                                accel_bias_b=(0, 50 * UG, 0))
    _, full = navigate_jit(dth, dv, dt, s0)
    _, dec = navigate_jit(dth, dv, dt, s0, config=StrapdownConfig(decimation=10))
    rm_full = float(horizontal_rmse_m(full.pos_en_m))
    rm_dec = float(horizontal_rmse_m(dec.pos_en_m))
    assert rm_dec == pytest.approx(rm_full, rel=1e-2)
    np.testing.assert_allclose(dec.pos_en_m[-1], full.pos_en_m[-1], rtol=1e-2)


def _turning_samples(n, dt, rng):
    """Increments of a body tumbling at ~0.3-0.5 rad/s about a moving axis with gravity-sized
    specific force (coning and sculling both present)."""
    t = np.arange(n) * dt
    w = np.stack([0.3 * np.cos(0.7 * t), 0.4 * np.sin(0.5 * t), 0.2 + 0.1 * np.cos(t)], 1)
    f = np.stack([np.sin(0.3 * t), 0.5 * np.cos(0.2 * t), 9.8 + 0.1 * np.sin(t)], 1)
    return w * dt + rng.normal(size=(n, 3)) * 1e-6, f * dt


def test_preintegration_equals_the_sample_by_sample_composition():
    """A step of N samples preintegrated (at zero bias, then the bias through the Jacobians)
    against the plain sample-by-sample composition with the bias subtracted exactly."""
    from _landed import accumulate_increments_ref
    from kfjax.core.rotation import dcm_from_rotvec
    from kfjax.nav.preintegrate import increments_at, preintegrate

    ref = jax.jit(accumulate_increments_ref)
    at = jax.jit(increments_at)
    rng = np.random.default_rng(3)
    dt = 0.01
    for d in (1, 2, 7, 20):
        n_steps = 5
        dth, dv = _turning_samples(n_steps * d, dt, rng)
        pre = jax.jit(lambda a, b, d=d: preintegrate(a, b, dt, d))(jnp.asarray(dth),
                                                                    jnp.asarray(dv))
        # with a bias the linearisation leaves its second-order cross term b_g b_a T^2 (2e-11 here)
        for bias, tol in ((np.zeros(6), 1e-13), (np.r_[[5e-7, -3e-7, 2e-7], [1e-3, -2e-3, 5e-4]],
                                                  1e-10)):
            b = jnp.asarray(bias)
            cth = dth - bias[:3] * dt
            cdv = dv - bias[3:] * dt
            for k in range(n_steps):
                sl = slice(k * d, (k + 1) * d)
                prev = (cth[0], cdv[0]) if k == 0 else (cth[k * d - 1], cdv[k * d - 1])
                phi_ref, v_ref = ref(jnp.asarray(cth[sl]), jnp.asarray(cdv[sl]),
                                     jnp.asarray(prev[0]), jnp.asarray(prev[1]))
                pre_k = jax.tree_util.tree_map(lambda a, k=k: a[k], pre)
                R, V = at(pre_k, b)
                np.testing.assert_allclose(R, dcm_from_rotvec(phi_ref), rtol=0, atol=tol)
                np.testing.assert_allclose(V, v_ref, rtol=0, atol=tol)


def test_preintegration_jacobians_match_finite_differences():
    from kfjax.core.rotation import rotvec_from_dcm
    from kfjax.nav.preintegrate import preintegrate

    rng = np.random.default_rng(4)
    dt, d = 0.01, 10
    dth, dv = _turning_samples(3 * d, dt, rng)
    pre_jit = jax.jit(lambda a, b: preintegrate(a, b, dt, d))
    pre = pre_jit(jnp.asarray(dth), jnp.asarray(dv))
    h = 1e-4
    for j in range(6):
        e = np.zeros(6)
        e[j] = h
        plus = pre_jit(jnp.asarray(dth - e[:3] * dt), jnp.asarray(dv - e[3:] * dt))
        minus = pre_jit(jnp.asarray(dth + e[:3] * dt), jnp.asarray(dv + e[3:] * dt))
        dV = (np.asarray(plus.dv_m_per_s) - np.asarray(minus.dv_m_per_s)) / (2 * h)
        jv = pre.dv_jac_gyro_m if j < 3 else pre.dv_jac_accel_s
        np.testing.assert_allclose(np.asarray(jv)[:, :, j % 3], dV, rtol=1e-6, atol=1e-12)
        if j < 3:  # R(+h) = R(0) exp([J_R h x]): the rotation vector of R(0)^T R(h) over h
            for k in range(3):
                rel_p = rotvec_from_dcm(pre.rot[k].T @ plus.rot[k])
                rel_m = rotvec_from_dcm(pre.rot[k].T @ minus.rot[k])
                np.testing.assert_allclose(pre.rot_jac_gyro_s[k][:, j],
                                           (np.asarray(rel_p) - np.asarray(rel_m)) / (2 * h),
                                           rtol=1e-6, atol=1e-12)


def test_sample_terms_integrate_a_constant_rate_to_third_order():
    """At a constant rate and specific force the exact increment is ``J_l(dtheta) dv`` (the left
    Jacobian of SO(3)); the one-sample terms match it to third order in the angle (what is left is
    the ``[dtheta x]^3 / 24`` term; the second-order terms alone would leave ``|dtheta|^2 / 6``)."""
    from kfjax.nav.preintegrate import two_sample_terms

    for ang in (1e-3, 1e-2, 5e-2):
        a = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8]) * ang
        b = np.array([0.01, -0.02, 0.098])
        th = np.linalg.norm(a)
        K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
        Jl = (np.eye(3) + (1 - np.cos(th)) / th**2 * K + (th - np.sin(th)) / th**3 * K @ K)
        phi, u = two_sample_terms(jnp.asarray(a), jnp.asarray(b), jnp.asarray(a), jnp.asarray(b))
        np.testing.assert_allclose(phi, a, atol=1e-18)  # parallel samples: no coning
        err = np.max(np.abs(np.asarray(u) - Jl @ b))
        assert err < ang**3 / 20 * np.linalg.norm(b)
        assert np.max(np.abs(b + 0.5 * np.cross(a, b) - Jl @ b)) > 50 * err


def test_decimated_navigation_equals_full_rate_while_turning():
    """Decimation changes the step rate, not the mechanisation: a tumbling, accelerating body
    (no static base) navigated at 1, 5 and 20 samples a step ends in the same place."""
    rng = np.random.default_rng(5)
    dt, n = 0.01, 4000
    dth, dv = _turning_samples(n, dt, rng)
    s0 = static_state(jnp.eye(3), 0.6, 0.2, 100.0)
    bg, ba = jnp.array([1e-6, -2e-6, 5e-7]), jnp.array([2e-3, -1e-3, 5e-4])
    ends = {}
    for d in (1, 5, 20):
        cfg = StrapdownConfig(decimation=d, vertical_channel="free", checkpoint=None)
        fin, hist = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), dt, s0, bg, ba, cfg)
        ends[d] = (np.asarray(hist.pos_en_m[-1]), np.asarray(fin.vel_enu_m_per_s),
                   np.asarray(fin.C_bn))
    for d in (5, 20):
        assert np.max(np.abs(ends[d][2] - ends[1][2])) < 1e-8  # 3e-9 measured at d = 20
        # m/s after 40 s, at up to 290 m/s (the transport rate inside a step: 6e-6 relative at
        # d = 20, measured)
        assert np.max(np.abs(ends[d][1] - ends[1][1])) < 1e-5 * np.abs(ends[1][1]).max()
        assert np.max(np.abs(ends[d][0] - ends[1][0])) < 1e-3 + 1e-4 * np.abs(ends[1][0]).max()


def test_float32_is_refused():
    z = np.zeros((10, 3), np.float32)
    s0 = static_state(jnp.eye(3), 0.3, 0.0, 0.0)
    with pytest.raises(PrecisionError, match="float64"):
        navigate(z, z, 0.01, s0)


def test_first_order_option_runs_and_differs():
    # The paper's first-order attitude update is an option; on a rotating input it is worse.
    dt, n = 0.01, 2000
    rate = 0.5  # rad/s about body z for 20 s
    dth = jnp.tile(jnp.array([0.0, 0.0, rate * dt]), (n, 1))
    dv = jnp.tile(jnp.array([0.0, 0.0, float(earth.normal_gravity(0.5)) * dt]), (n, 1))
    s0 = static_state(jnp.eye(3), 0.5, 0.0, 0.0)
    cfg = StrapdownConfig(attitude_update="first-order", coning_sculling=False, record_attitude=True)
    f_exact, h_exact = navigate_jit(dth, dv, dt, s0, config=StrapdownConfig(record_attitude=True))
    f_first, _ = navigate_jit(dth, dv, dt, s0, config=cfg)
    ortho = lambda C: float(jnp.max(jnp.abs(C.T @ C - jnp.eye(3))))
    assert ortho(f_exact.C_bn) < 1e-13
    assert ortho(f_first.C_bn) > 1e-4  # (I + w x) is not a rotation: it grows by (w dt)^2/2 a step


def test_gradient_with_respect_to_the_initial_state(biased_static):
    # d(position RMSE)/d(initial tilt, velocity) by autodiff equals central differences.
    from kfjax.core.rotation import dcm_from_rotvec

    s0, dth, dv = biased_static

    def rmse_of_init(p):  # p = [tilt_E, tilt_N, heading error (rad), v_E, v_N (m/s)]
        C0 = dcm_from_rotvec(p[:3]) @ s0.C_bn
        init = static_state(C0, s0.lat0_rad, s0.lon0_rad, s0.height_m,
                            jnp.stack([p[3], p[4], 0.0]))
        _, hist = navigate(dth, dv, _DT, init)
        return horizontal_rmse_m(hist.pos_en_m)

    p0 = np.array([1e-5, -2e-5, 3e-4, 0.01, -0.02])
    g = np.asarray(jax.jit(jax.grad(rmse_of_init))(jnp.asarray(p0)))
    f = jax.jit(rmse_of_init)
    fd = central_difference_gradient(lambda z: f(jnp.asarray(z)), p0, h=[1e-7] * 3 + [1e-4] * 2)
    np.testing.assert_allclose(g, fd, rtol=1e-5)
    jf = np.asarray(jax.jacfwd(rmse_of_init)(jnp.asarray(p0)))
    np.testing.assert_allclose(jf, g, rtol=1e-9)
