"""The KF-based loss F: noise-free recovery, gradient vs finite differences, jacfwd, finiteness over a
bias grid, vmap over theta and data sets, the paper-noise scale of F(0), bad input."""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from helpers import central_difference_gradient, richardson_central_difference

from kfjax.core.errors import DataError, PrecisionError
from kfjax.filter.kalman import KalmanNoise
from kfjax.objective.loss import (
    LossParams,
    build_loss_data,
    evaluate,
    jacfwd_jit,
    loss,
    loss_and_grad_jit,
    loss_jit,
    residual_vector_jit,
)
from kfjax.sim import ImuErrorModel, simulate_paper

TRUE_X = np.array([0.01, -0.02, 0.03, 50.0, -40.0, 30.0])  # deg/h, micro-g
SPEC_X = np.array([0.01, 0.01, 0.01, 50.0, 50.0, 50.0])


@pytest.fixture(scope="module")
def noise_free():
    """Paper geometry (20 min calibration with a 180 deg turn, 1 h static navigation) at 10 Hz,
    biases only (no noise); KF and navigation at 10 Hz."""
    err = ImuErrorModel(gyro_bias_deg_per_h=tuple(TRUE_X[:3]), accel_bias_ug=tuple(TRUE_X[3:]))
    cal, nav = simulate_paper(0, errors=err, rate_hz=10.0)
    data, cfg = build_loss_data(cal, nav, init="truth", kf_rate_hz=10.0, nav_rate_hz=10.0)
    data_d, cfg_d = build_loss_data(cal, nav, init="truth", kf_rate_hz=10.0, nav_rate_hz=10.0,
                                    direct=True)
    return cal, nav, data, cfg, data_d, cfg_d


def test_noise_free_true_biases_below_1m(noise_free):
    """Noise off and biases only: F(true) < 1 m, F(0) tens of metres (the KF calibrates
    the observable biases; eps_z stays unobservable), direct F(true) ~ 0, direct F(0) hundreds."""
    _, _, data, cfg, data_d, cfg_d = noise_free
    F0 = float(loss_jit(jnp.zeros(6), data, cfg))
    Ft = float(loss_jit(jnp.asarray(TRUE_X), data, cfg))
    Fd0 = float(loss_jit(jnp.zeros(6), data_d, cfg_d))
    Fdt = float(loss_jit(jnp.asarray(TRUE_X), data_d, cfg_d))
    print(f"noise-free: F(0) = {F0:.3f} m, F(true) = {Ft:.4f} m, direct F(0) = {Fd0:.1f} m, "
          f"direct F(true) = {Fdt:.2e} m")
    assert Ft < 1.0
    assert 10.0 < F0 < 1000.0
    assert Fdt < 1e-2
    assert Fd0 > 100.0
    r = np.asarray(residual_vector_jit(jnp.asarray(TRUE_X), data, cfg))
    np.testing.assert_allclose(np.sqrt(np.sum(r**2)), Ft, rtol=1e-12)


def test_grad_matches_central_difference_and_jacfwd(noise_free):
    """grad F == central finite difference to 1e-5 relative, in both modes, each with its own step.

    Direct mode: F is smooth down to round-off and strongly curved near the minimum, so the FD
    truncation error falls as h^2 (3e-5, 3e-7, 3e-9 at h = 1e-2, 1e-3, 1e-4 of the spec): h = 1e-4
    spec.  Through the calibration filter F carries float64 round-off of ~4e-8 m (measured: the std
    of F over 1e-9-spec perturbations, ~6e-9 relative, from 12,000 closed-loop KF steps), so a small
    step is noise-limited (5e-5 at 1e-2 spec); a plain central difference large enough to beat the
    noise is truncation-limited (1.4e-5 at 0.2 spec), so that mode uses the fourth-order
    (Richardson) central difference at h = 0.4 spec: 4e-8 to 3e-6 measured.  jacfwd == grad."""
    _, _, data, cfg, data_d, cfg_d = noise_free
    x0 = jnp.asarray(0.5 * TRUE_X)
    for d, c, h, fd_rule in ((data_d, cfg_d, 1e-4 * SPEC_X, central_difference_gradient),
                             (data, cfg, 0.4 * SPEC_X, richardson_central_difference)):
        val, g = loss_and_grad_jit(x0, d, c)
        g = np.asarray(g)
        fd = fd_rule(lambda z: loss_jit(jnp.asarray(z), d, c), np.asarray(x0), h)
        big = np.abs(g) * h > 1e-6 * float(val)  # change over the step well above round-off
        assert big.sum() >= 3
        np.testing.assert_allclose(fd[big], g[big], rtol=1e-5)
    jf = np.asarray(jacfwd_jit(x0, data, cfg))
    # forward and reverse mode round differently over ~5e4 scan steps: agree to ~1e-8
    np.testing.assert_allclose(jf, g, rtol=1e-7, atol=1e-12 * np.abs(g).max())


def test_finite_over_10x_spec_grid_and_vmap_theta(noise_free):
    _, _, data, cfg, _, _ = noise_free
    rng = np.random.default_rng(3)
    signs = rng.choice([-10.0, 0.0, 10.0], size=(6, 6))
    thetas = np.vstack([signs * SPEC_X, 10 * SPEC_X, -10 * SPEC_X])
    for th in thetas:
        v, g = loss_and_grad_jit(jnp.asarray(th), data, cfg)
        assert np.isfinite(float(v)) and np.all(np.isfinite(np.asarray(g))), th
    vm = jax.jit(jax.vmap(lambda t: loss(t, data, cfg)))(jnp.asarray(thetas[:3]))
    one = [float(loss_jit(jnp.asarray(t), data, cfg)) for t in thetas[:3]]
    # batched and single evaluations round differently; F is reproducible to ~1e-8 relative
    np.testing.assert_allclose(np.asarray(vm), one, rtol=1e-7)


def test_vmap_over_data_sets_and_noise_params():
    """vmap over two data sets of equal length; theta with KF noise parameters in log form."""
    err = ImuErrorModel(gyro_bias_deg_per_h=(0.01, 0.0, 0.0), accel_bias_ug=(20.0, 0.0, 0.0),
                        arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=5.0)
    ds = []
    for seed in (1, 2):
        cal, nav = simulate_paper(seed, errors=err, rate_hz=10.0, calibration_duration_s=218.0,
                                  navigation_duration_s=600.0)
        ds.append(build_loss_data(cal, nav, init="coarse", align_window_s=60.0))
    cfg = ds[0][1]
    stacked = jax.tree_util.tree_map(lambda a, b: jnp.stack([a, b]), ds[0][0], ds[1][0])
    x = jnp.zeros(6)
    vm = jax.jit(jax.vmap(lambda d: loss(x, d, cfg)))(stacked)
    one = [float(loss_jit(x, d, cfg)) for d, _ in ds]
    # batched and single evaluations round differently; F is reproducible to ~1e-8 relative
    np.testing.assert_allclose(np.asarray(vm), one, rtol=1e-7)
    theta = LossParams(x=x, log_noise={"vel_meas_density": jnp.log(jnp.asarray(1e-3))})
    v, g = loss_and_grad_jit(theta, ds[0][0], cfg)
    assert np.isfinite(float(v)) and np.isfinite(float(g.log_noise["vel_meas_density"]))
    assert np.all(np.isfinite(np.asarray(g.x)))


def test_paper_noise_scale():
    """With the paper's noise (ARW 0.002 deg/sqrt(h)) an hour of navigation drifts hundreds of metres
    from noise alone: F(0) is of the paper's order (it reports 214 m) and F(true) is not below it by
    much.  (20 Hz IMU, KF and navigation at 10 Hz, to keep the test short.)"""
    cal, nav = simulate_paper(0, rate_hz=20.0)
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    data, cfg = build_loss_data(cal, nav, init="truth", noise=noise)
    data_d, cfg_d = build_loss_data(cal, nav, init="truth", direct=True)
    tx = np.concatenate([cal.truth.gyro_bias_rad_per_s / (np.pi / 180 / 3600),
                         cal.truth.accel_bias_m_per_s2 / (9.7803267715e-6)])
    F0 = evaluate(jnp.zeros(6), data, cfg, gradient=False)[0]
    Ft = evaluate(jnp.asarray(tx), data, cfg, gradient=False)[0]
    floor = evaluate(jnp.asarray(tx), data_d, cfg_d, gradient=False)[0]
    print(f"paper noise: F(0) = {F0:.1f} m, F(true) = {Ft:.1f} m, direct floor = {floor:.1f} m")
    assert 50.0 < F0 < 3000.0
    assert 20.0 < floor < 3000.0  # noise alone drives tens to hundreds of metres
    # the claim itself: the true biases do not beat x = 0 by much (measured F(0) 390 m, F(true)
    # 415 m), and the calibration pass from the truth moves F by less than the noise does
    # (direct floor 280 m): both within a factor 2
    assert 0.5 < Ft / F0 < 2.0
    assert 0.5 < floor / Ft < 2.0


def _static_ins_position_variance(T_s, rate_hz, arw_deg_per_sqrt_h, vrw_ug_per_sqrt_hz, lat_rad,
                                  height_m):
    """E|dr_h(t)|^2 (m^2) at each navigation step of a static pure-inertial navigation started
    from the true state with exact bias compensation, from white gyro and accelerometer noise
    alone: the psi-angle error model (Benson 1975; Titterton & Weston, Strapdown Inertial
    Navigation Technology, 2nd ed., sec. 12.3), local level ENU, vertical channel held, states
    (dr_E, dr_N, dv_E, dv_N, psi_E, psi_N, psi_U):

        dr' = dv
        dv' = -psi x f^n - 2 Omega_ie^n x dv - (g / R) dr,    f^n = (0, 0, g)
        psi' = -Omega_ie^n x psi - (gyro noise),     dv' += accelerometer noise

    with the Schuler term from the gravity error of the position error.  Discretised exactly
    (Van Loan) at the navigation step and propagated as a covariance, independently of kfjax's
    mechanisation and of its filter's error model."""
    from scipy.linalg import expm

    w_ie, a, e2 = 7.292115e-5, 6378137.0, 6.69437999014e-3
    s2 = np.sin(lat_rad) ** 2
    r_m = a * (1 - e2) / (1 - e2 * s2) ** 1.5 + height_m
    r_n = a / np.sqrt(1 - e2 * s2) + height_m
    g = 9.7803253359 * (1 + 0.00193185265241 * s2) / np.sqrt(1 - e2 * s2) - 3.086e-6 * height_m
    wn, wu = w_ie * np.cos(lat_rad), w_ie * np.sin(lat_rad)
    A = np.zeros((7, 7))
    A[0, 2] = A[1, 3] = 1.0
    A[2, 5], A[3, 4] = -g, g
    A[2, 3], A[3, 2] = 2 * wu, -2 * wu
    A[2, 0], A[3, 1] = -g / r_n, -g / r_m
    A[4:, 4:] = -np.array([[0.0, -wu, wn], [wu, 0.0, 0.0], [-wn, 0.0, 0.0]])
    Qc = np.zeros((7, 7))
    Qc[2, 2] = Qc[3, 3] = (vrw_ug_per_sqrt_hz * 1e-6 * 9.80665) ** 2  # (m/s^2)^2 / Hz
    Qc[4, 4] = Qc[5, 5] = Qc[6, 6] = np.radians(arw_deg_per_sqrt_h / 60.0) ** 2  # rad^2 / s
    dt = 1.0 / rate_hz
    M = np.zeros((14, 14))
    M[:7, :7], M[:7, 7:], M[7:, 7:] = -A * dt, Qc * dt, A.T * dt
    E = expm(M)
    Phi = E[7:, 7:].T
    Qd = Phi @ E[:7, 7:]
    P, out = np.zeros((7, 7)), []
    for _ in range(int(round(T_s * rate_hz))):
        P = Phi @ P @ Phi.T + Qd
        out.append(P[0, 0] + P[1, 1])
    return np.asarray(out)


@pytest.mark.parametrize("noise", ["gyro", "accelerometer"])
def test_direct_F_at_the_truth_matches_the_error_propagation(noise):
    """F(true) against its expected value: with the biases compensated exactly and the attitude
    true, the direct F of an hour's static navigation is the navigation's noise floor, and over
    seeds the mean of F^2 equals the psi-angle model's mean E|dr_h(t)|^2 (within 3 standard
    errors of the Monte-Carlo mean).  Gyro noise (ARW 0.002 deg/sqrt(h)): the tilt random walk
    through g and the Schuler loop (without the Schuler term the model gives 5.2x the F^2);
    accelerometer noise (VRW 100 micro-g/sqrt(Hz), ARW 1e-5): the velocity random walk."""
    arw, vrw = (2e-3, 5.0) if noise == "gyro" else (1e-5, 100.0)
    err = ImuErrorModel(arw_deg_per_sqrt_h=arw, vrw_ug_per_sqrt_hz=vrw)
    T, rate, seeds = 3600.0, 4.0, 32
    ds = []
    for seed in range(seeds):
        cal, nav = simulate_paper(seed, errors=err, rate_hz=rate, static1_s=10.0,
                                  rotation_s=18.0, static2_s=10.0, navigation_duration_s=T)
        data, cfg = build_loss_data(cal, nav, init="truth", direct=True)
        ds.append(data)
    stacked = jax.tree_util.tree_map(lambda *a: jnp.stack(a), *ds)
    F = np.asarray(jax.jit(jax.vmap(lambda d: loss(jnp.zeros(6), d, cfg)))(stacked))
    expected = float(np.mean(_static_ins_position_variance(
        T, rate, arw, vrw, float(nav.latitude_rad), float(nav.height_m))))
    mean, se = float(np.mean(F**2)), float(np.std(F**2, ddof=1) / np.sqrt(seeds))
    print(f"{noise} noise: mean F^2 = {mean:.1f} +- {se:.1f} m^2 over {seeds} seeds, "
          f"expected {expected:.1f} m^2 (ratio {mean / expected:.3f})")
    assert abs(mean - expected) < 3 * se


def test_bad_input(noise_free):
    cal, nav, data, cfg, _, _ = noise_free
    with pytest.raises(DataError, match="too short to align"):
        build_loss_data(cal, nav, init="coarse", align_window_s=0.5)
    with pytest.raises(PrecisionError):
        evaluate(jnp.zeros(6, jnp.float32), data, cfg)


def test_direct_coarse_loss_equals_navigate_command_path():
    """F's navigation pass (direct, x = 0, coarse alignment over the first 60 s, then navigation from
    the end of that window) is the same computation as `kfjax navigate --init coarse --align-s 60`."""
    from kfjax.filter.navigation import navigate_log

    err = ImuErrorModel(gyro_bias_deg_per_h=(0.01, -0.01, 0.0), accel_bias_ug=(30.0, 20.0, 0.0),
                        arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=5.0)
    cal, nav = simulate_paper(3, errors=err, rate_hz=10.0, calibration_duration_s=218.0,
                              navigation_duration_s=600.0)
    data, cfg = build_loss_data(cal, nav, init="coarse", align_window_s=60.0, direct=True,
                                nav_rate_hz=None)
    F = float(loss_jit(jnp.zeros(6), data, cfg))
    _, summary = navigate_log(nav, init="coarse", align_window_s=60.0)
    assert summary.nav_start_s == 60.0
    assert F == pytest.approx(summary.horizontal_rmse_m, rel=1e-9)


def test_same_shapes_do_not_retrace(noise_free):
    """F compiled once serves new data of the same shapes and an equal, newly built
    configuration (another seed's logs, other x): no retracing across calls (issue 9)."""
    cal, nav, data, cfg, _, _ = noise_free
    loss_jit(jnp.zeros(6), data, cfg)
    n = loss_jit._cache_size()
    cal2, nav2 = simulate_paper(1, rate_hz=10.0)
    data2, cfg2 = build_loss_data(cal2, nav2, init="truth", kf_rate_hz=10.0, nav_rate_hz=10.0)
    assert cfg2 == cfg and cfg2 is not cfg
    for x in (jnp.asarray(TRUE_X), jnp.asarray(SPEC_X)):
        assert np.isfinite(float(loss_jit(x, data2, cfg2)))
    assert loss_jit._cache_size() == n
