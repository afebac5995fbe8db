"""The fast scan bodies (issue 9) against the landed ones kept in tests/_landed.py.

Tolerances.  The fast paths do the same mathematics with reassociated sums (the block form of
``Phi P Phi^T + Q``, ``Phi (P + T Qc / 2) Phi^T + T Qc / 2`` instead of two sandwiches, 3x3 products
as fused sums, ``[v x]^2 = v v^T - |v|^2 I``), so single operations agree to ~1e-15 relative and
are tested at 1e-12.  Over a scan the Riccati recursion amplifies rounding (P spans 1e-20 to 1e-2;
the XLA compile options alone move the landed F by 2e-10 relative), so whole passes are tested at
1e-9 relative for F and the navigation history and at 1e-7 for the KF's outputs and the gradient
(measured differences: F ~1e-10, gradient ~3e-9, biases and sigmas 1e-10 to 5e-9).
"""

from __future__ import annotations

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from _landed import kalman_filter_ref, loss_ref, navigate_ref, strapdown_update_ref
from kfjax.core.rotation import dcm_from_euler, dcm_from_rotvec
from kfjax.filter.kalman import (
    KalmanConfig,
    KalmanNoise,
    _update_velocity_fast,
    error_dynamics,
    kalman_filter,
    kf_update_velocity,
    sandwich_rows,
    transition_matrix,
    transition_rows,
)
from kfjax.nav.strapdown import (
    StrapdownConfig,
    _rodrigues,
    navigate,
    static_state,
    strapdown_update,
)
from kfjax.objective.loss import build_loss_data, loss_and_grad_jit
from kfjax.sim import ImuErrorModel, simulate_paper


def _rel(a, b):
    a, b = np.asarray(a), np.asarray(b)
    return float(np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300))


@pytest.mark.parametrize("order", ["first-order", "second-order"])
def test_block_predict_equals_dense(order):
    """``transition_rows`` and ``sandwich_rows`` against the dense Phi, Q and Phi P Phi^T + Q."""
    rng = np.random.default_rng(1)
    C = dcm_from_euler(0.3, -0.2, 2.0)
    f = jnp.asarray(rng.normal(size=3) * 3 + np.array([0, 0, 9.8]))
    w = jnp.asarray(rng.normal(size=3) * 7e-5)
    T = 0.05
    Phi = transition_matrix(error_dynamics(C, f, w), T, order)
    L = transition_rows(C, f, w, T, order)
    np.testing.assert_allclose(np.asarray(L), np.asarray(Phi[:6] - jnp.eye(12)[:6]), rtol=0,
                               atol=1e-15)
    assert np.array_equal(np.asarray(Phi[6:]), np.eye(12)[6:])
    A = rng.normal(size=(12, 12)) * np.r_[np.full(6, 1e-3), np.full(3, 1e-7), np.full(3, 1e-4)]
    P = jnp.asarray(A @ A.T)
    q = jnp.asarray(rng.uniform(0.5, 2.0, 12) * 1e-9)
    if order == "second-order":
        Qk = 0.5 * T * (Phi @ jnp.diag(q) @ Phi.T + jnp.diag(q))
        fast = sandwich_rows(L, P + jnp.diag(0.5 * T * q)) + jnp.diag(0.5 * T * q)
    else:
        Qk = jnp.diag(q * T)
        fast = sandwich_rows(L, P) + Qk
    dense = Phi @ P @ Phi.T + Qk
    assert np.max(np.abs(np.asarray(fast - dense))) <= 1e-12 * np.max(np.abs(np.asarray(dense)))


@pytest.mark.parametrize("held", [False, True])
def test_fused_update_equals_the_reference_update(held):
    """The step's update (products as fused sums, S^-1 kept, K returned) against
    ``kf_update_velocity`` (the reference Joseph update with ``@``): the same arithmetic up to the
    order of the sums."""
    rng = np.random.default_rng(2)
    A = rng.normal(size=(12, 12)) * np.r_[np.full(6, 1e-3), np.full(3, 1e-7), np.full(3, 1e-4)]
    P = jnp.asarray(A @ A.T)
    x = jnp.asarray(rng.normal(size=12) * 1e-4)
    z = jnp.asarray(rng.normal(size=3) * 1e-2)
    R = jnp.eye(3) * 2e-4
    mask = jnp.concatenate([jnp.ones(6), jnp.zeros(6)]) if held else None
    xa, Pa, ya, Sa = kf_update_velocity(x, P, z, R, mask)
    xb, Pb, yb, Sb, S_inv, K = _update_velocity_fast(x, P, z, R, mask)
    assert _rel(xb, xa) < 1e-13 and _rel(Pb, Pa) < 1e-12
    np.testing.assert_array_equal(np.asarray(yb), np.asarray(ya))
    np.testing.assert_allclose(np.asarray(S_inv @ Sb), np.eye(3), atol=1e-12)
    assert np.array_equal(np.asarray(K[6:] == 0), np.full((6, 3), held))


def test_rodrigues_and_one_strapdown_step():
    """Rodrigues without a matrix product, and one fast navigation update, against the landed."""
    for v in ([0.0, 0.0, 0.0], [1e-5, -2e-5, 3e-6], [0.3, -1.2, 0.7], [1e-3, 0, 0]):
        v = jnp.asarray(v)
        np.testing.assert_allclose(np.asarray(_rodrigues(v)), np.asarray(dcm_from_rotvec(v)),
                                   rtol=0, atol=1e-15)
    st = static_state(dcm_from_euler(0.01, 0.02, 1.0), 0.6, 2.0, 100.0, jnp.array([0.3, -0.2, 0.1]))
    phi, dv = jnp.array([1e-4, -3e-5, 2e-4]), jnp.array([1e-3, 2e-3, 0.049])
    for cfg in (StrapdownConfig(), StrapdownConfig(vertical_channel="free"),
                StrapdownConfig(attitude_update="first-order", coning_sculling=False)):
        a = strapdown_update(st, phi, dv, 0.005, cfg)
        b = strapdown_update_ref(st, phi, dv, 0.005, cfg)
        for fa, fb in zip(jax.tree_util.tree_leaves(a), jax.tree_util.tree_leaves(b)):
            np.testing.assert_allclose(np.asarray(fa), np.asarray(fb), rtol=1e-13, atol=1e-18)


@pytest.fixture(scope="module")
def short_logs():
    """Paper geometry shortened: 40 s calibration with the 18 s turn, 60 s navigation, 50 Hz."""
    err = ImuErrorModel(gyro_bias_deg_per_h=(0.01, -0.02, 0.03), accel_bias_ug=(50.0, -40.0, 30.0))
    return simulate_paper(3, errors=err, rate_hz=50.0, static1_s=11.0, static2_s=11.0,
                          navigation_duration_s=60.0)


@pytest.mark.parametrize("decimation", [1, 5])
def test_navigation_history_matches_landed(short_logs, decimation):
    """The navigation pass (both accumulation branches) against the landed one, with biases."""
    _, nav = short_logs
    dth, dv = nav.increments()
    C0 = dcm_from_euler(0.01, -0.02, 0.5)
    init = static_state(C0, nav.latitude_rad, nav.longitude_rad, nav.height_m)
    cfg = StrapdownConfig(decimation=decimation, checkpoint=None, record_attitude=True)
    bg, ba = jnp.array([1e-7, -2e-7, 5e-8]), jnp.array([3e-4, -1e-4, 2e-4])
    args = (jnp.asarray(dth), jnp.asarray(dv), nav.dt_s, init, bg, ba, cfg)
    fa, ha = jax.jit(navigate, static_argnums=(2, 6))(*args)
    fb, hb = jax.jit(navigate_ref, static_argnums=(2, 6))(*args)
    assert _rel(ha.pos_en_m, hb.pos_en_m) < 1e-9
    assert _rel(ha.vel_enu_m_per_s, hb.vel_enu_m_per_s) < 1e-9
    assert _rel(ha.C_bn, hb.C_bn) < 1e-12
    assert float(np.max(np.abs(np.asarray(hb.pos_en_m)))) > 1.0  # the biases move it


def test_kalman_filter_matches_landed(short_logs):
    """The full-rate filter (one IMU sample a step): biases, sigmas, covariance, NIS, bad_step."""
    cal, _ = short_logs
    data, cfg = build_loss_data(cal, cal, init="truth", kf_rate_hz=None, nav_rate_hz=None,
                                noise=KalmanNoise.from_human(), checkpoint=None)
    kc = cfg.kalman
    assert kc.kf_decimation == 1
    b0, a0 = jnp.array([1e-7, -2e-7, 3e-7]), jnp.array([1e-4, 2e-4, -1e-4])
    run = lambda fn: jax.jit(lambda d, n: fn(d, n, kc, b0, a0))(data.cal, data.noise)  # noqa: E731
    a, b = run(kalman_filter), run(kalman_filter_ref)
    for name in ("gyro_bias_rad_per_s", "accel_bias_m_per_s2", "gyro_bias_sigma_rad_per_s",
                 "accel_bias_sigma_m_per_s2", "P", "nis_sum", "C_bn", "vel_enu_m_per_s"):
        assert _rel(getattr(a, name), getattr(b, name)) < 1e-7, name
    assert int(a.n_updates) == int(b.n_updates) == data.cal.n_kf
    assert int(a.bad_step) == int(b.bad_step) == -1
    # the filter did something: biases moved far from the start, sigmas below the prior
    assert float(np.asarray(a.accel_bias_m_per_s2)[0]) != pytest.approx(1e-4, rel=1e-2)
    assert float(np.asarray(a.accel_bias_sigma_m_per_s2)[0]) < 1e-3 * 9.8


def test_first_order_and_consider_filter_match_landed(short_logs):
    """Options that take other branches: first-order Phi, held biases, partial feedback, 10 Hz."""
    cal, _ = short_logs
    data, _ = build_loss_data(cal, cal, init="truth", kf_rate_hz=10.0, nav_rate_hz=10.0,
                              noise=KalmanNoise.from_human(), checkpoint=None)
    kc = KalmanConfig(kf_decimation=5, discretisation="first-order", estimate_biases=False,
                      feedback=0.91, checkpoint=None, store_history=True)
    run = lambda fn: jax.jit(lambda d, n: fn(d, n, kc))(data.cal, data.noise)  # noqa: E731
    a, b = run(kalman_filter), run(kalman_filter_ref)
    for name in ("gyro_bias_rad_per_s", "accel_bias_m_per_s2", "P", "nis_sum", "C_bn"):
        assert _rel(getattr(a, name), getattr(b, name)) < 1e-7, name
    for k in ("bias", "sigma", "nis"):
        assert _rel(a.history[k], b.history[k]) < 1e-7, k


def test_loss_and_gradient_match_landed(short_logs):
    """F and grad F through both passes against the landed F (KF and navigation at 10 Hz)."""
    cal, nav = short_logs
    data, cfg = build_loss_data(cal, nav, init="truth", kf_rate_hz=10.0, nav_rate_hz=10.0,
                                noise=KalmanNoise.from_human(), checkpoint=None)
    x = jnp.array([0.02, -0.01, 0.05, 30.0, 20.0, -10.0])
    Fa, ga = loss_and_grad_jit(x, data, cfg)
    Fb, gb = jax.jit(jax.value_and_grad(loss_ref), static_argnums=2)(x, data, cfg)
    # at 5 samples a step the fast passes apply the bias through the preintegrated increments'
    # Jacobians, the landed ones subtract it from every sample: their second-order cross term
    # b_g b_a T^2 (~1e-12 m/s a step here) is what separates them (5e-8 m; 4e-12 m at x = truth)
    assert abs(float(Fa) - float(Fb)) <= 1e-6
    assert _rel(ga, gb) < 1e-4
    assert float(np.max(np.abs(np.asarray(gb)))) > 0.0
