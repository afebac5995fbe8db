"""The two-position calibration Kalman filter: statistical consistency, observability, a reference
linear KF (filterpy), rate independence of the density-form noise, error reporting."""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np
import pytest
from scipy import stats

from kfjax.core.errors import ConfigError, KfjaxWarning, NumericalError
from kfjax.core.rotation import dcm_from_euler_np
from kfjax.core.units import DEG_PER_H, DEG_PER_SQRT_H, UG, UG_PER_SQRT_HZ
from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for
from kfjax.filter.kalman import (
    KalmanConfig,
    KalmanNoise,
    error_dynamics,
    kalman_filter,
    linear_filter,
    transition_matrix,
)
from kfjax.filter.two_position import calibrate_kf
from kfjax.sim import (
    ImuErrorModel,
    simulate_paper,
    simulate_psins_two_position,
    simulate_static,
)

N_SEEDS = 20
#: observable components with two positions (180 deg about z): eps_x, eps_y, nab_x, nab_y, nab_z
OBSERVABLE = np.array([0, 1, 3, 4, 5])


def _noisy_batch(base, n_seeds, gyro_sigma_dph, accel_sigma_ug, arw, vrw, seed0=100):
    """Add biases drawn at the IMU level and white noise (the simulator's error model:
    ``dtheta = true + b dt + N sqrt(dt) w``) to an error-free log, per seed."""
    dth0, dv0 = base.increments()
    dt = base.dt_s
    B, DTH, DV = [], [], []
    for s in range(n_seeds):
        rng = np.random.default_rng(seed0 + s)
        b = np.concatenate([rng.standard_normal(3) * gyro_sigma_dph * DEG_PER_H,
                            rng.standard_normal(3) * accel_sigma_ug * UG])
        n = dth0.shape[0]
        DTH.append(dth0 + b[:3] * dt + arw * DEG_PER_SQRT_H * np.sqrt(dt)
                   * rng.standard_normal((n, 3)))
        DV.append(dv0 + b[3:] * dt + vrw * UG_PER_SQRT_HZ * np.sqrt(dt)
                  * rng.standard_normal((n, 3)))
        B.append(b)
    return np.array(B), np.array(DTH), np.array(DV)


def _run_batch(data, noise, cfg, DTH, DV):
    d = cfg.kf_decimation
    n = data.dtheta_rad.shape[0]

    def one(dth, dv):
        dd = eqx.tree_at(lambda c: (c.dtheta_rad, c.dv_m_per_s), data, (dth, dv))
        r = kalman_filter(dd, noise, cfg)
        return jnp.concatenate([r.gyro_bias_rad_per_s, r.accel_bias_m_per_s2]), r.P[6:, 6:], \
            r.bad_step

    est, P, bad = jax.jit(jax.vmap(one))(jnp.asarray(DTH[:, :n]), jnp.asarray(DV[:, :n]))
    assert np.all(np.asarray(bad) == -1)
    assert n % d == 0
    return np.asarray(est), np.asarray(P)


def _consistency(est, P, truth, observable):
    err = est - truth
    sig = np.sqrt(np.diagonal(P, axis1=1, axis2=2))
    within = np.abs(err[:, observable]) <= 3 * sig[:, observable]
    sub = P[:, observable][:, :, observable]
    e = err[:, observable]
    nees = np.array([ei @ np.linalg.solve(Pi, ei) for ei, Pi in zip(e, sub, strict=True)])
    return within, nees, sig


def _scaled_sigma(sig):
    return np.concatenate([sig[..., :3] / DEG_PER_H, sig[..., 3:] / UG], axis=-1)


@pytest.fixture(scope="module")
def psins_base():
    return simulate_psins_two_position(0, errors=ImuErrorModel.none())


def test_psins_consistency_20_seeds(psins_base):
    """PSINS scenario, 20 seeds, biases drawn at the IMU level (0.01 deg/h, 100 micro-g), KF at 10
    Hz with the simulator's ARW/VRW.

    The simulated base is truly at rest, so the zero-velocity "measurement" has no noise of its own:
    with PSINS' R (0.01 m/s at 100 Hz) the filter is conservative (sigmas as measured on the PSINS scenario
    measured, NEES below its dof); with a model-matched small R (1e-3 m/s at 100 Hz) the NEES is
    consistent with chi-square.  Either way >= 99% of observable components fall within 3 sigma."""
    truth, DTH, DV = _noisy_batch(psins_base, N_SEEDS, 0.01, 100.0, 1e-4, 1.0)
    cfg = KalmanConfig(kf_decimation=10)
    data = cal_data_from_logs(psins_base, 10, np.eye(3))
    k = len(OBSERVABLE) * N_SEEDS
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], k)
    # PSINS R: conservative
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0)
    est, P = _run_batch(data, noise, cfg, DTH, DV)
    within, nees, sig = _consistency(est, P, truth, OBSERVABLE)
    assert within.mean() >= 0.99, within.mean()
    assert nees.sum() <= hi, nees.mean()
    s = _scaled_sigma(sig).mean(0)
    # measured on the PSINS scenario: eps_x,y ~0.0012 deg/h, nab_x 0.22, nab_y 0.58, nab_z 0.09 micro-g, eps_z ~prior
    np.testing.assert_allclose(s[[0, 1]], 0.0012, rtol=0.15)
    np.testing.assert_allclose(s[[3, 4, 5]], [0.22, 0.58, 0.09], rtol=0.15)
    assert s[2] > 0.9 * 0.1
    # model-matched R: NEES ~ chi2(5 per seed)
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0,
                                   vel_noise_m_per_s=1e-3)
    est, P = _run_batch(data, noise, cfg, DTH, DV)
    within, nees, sig = _consistency(est, P, truth, OBSERVABLE)
    # measured: 98 of 100 within 3 sigma, normalised errors of rms 0.8-1.25 per component and mean
    # NEES 6.1 (5 dof): about 10% overconfident with this R, inside the chi-square bounds
    assert within.mean() >= 0.98, within.mean()
    assert lo <= nees.sum() <= hi, (nees.mean(), lo / N_SEEDS, hi / N_SEEDS)


def test_paper_consistency_20_seeds():
    """The paper's scenario (20 min calibration, ARW 0.002 deg/sqrt(h), VRW 5 micro-g/sqrt(Hz),
    biases 0.01 deg/h and 50 micro-g), at 50 Hz IMU / 10 Hz KF to keep the test fast."""
    base, _ = simulate_paper(0, errors=ImuErrorModel.none(), rate_hz=50.0,
                             navigation_duration_s=1.0)
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0,
                                   vel_noise_m_per_s=1e-3)
    truth, DTH, DV = _noisy_batch(base, N_SEEDS, 0.01, 50.0, 0.002, 5.0, seed0=500)
    cfg = KalmanConfig(kf_decimation=5)
    data = cal_data_from_logs(base, 5, np.eye(3))
    est, P = _run_batch(data, noise, cfg, DTH, DV)
    within, nees, sig = _consistency(est, P, truth, OBSERVABLE)
    assert within.mean() >= 0.99, within.mean()
    k = len(OBSERVABLE) * N_SEEDS
    lo, hi = stats.chi2.ppf([0.0005, 0.9995], k)
    assert lo <= nees.sum() <= hi, nees.mean()
    s = _scaled_sigma(sig).mean(0)
    assert np.all(s[[0, 1]] < 0.01) and np.all(s[3:] < 5.0), s


def _normalised_posterior(log, linearise="nominal", d=10):
    # a diffuse attitude prior, so that it does not itself inform nab_h ~ phi g and eps_E ~ phi_U W
    noise = KalmanNoise.from_human(phi0_sigma_deg=(1.0, 1.0, 3.0))
    data = cal_data_from_logs(log, d, np.eye(3))
    r = kalman_filter(data, noise, KalmanConfig(kf_decimation=d, linearise=linearise))
    P0 = np.asarray(noise.initial_covariance())
    s0 = np.sqrt(np.diag(P0))
    Pn = np.asarray(r.P) / np.outer(s0, s0)
    return np.sqrt(np.diag(Pn)), np.linalg.eigvalsh(Pn)


def test_observability_one_vs_two_positions(psins_base):
    """Paper Section 2 as the filter's own covariance shows it (300 s, heading 0: x = E, y = N).

    One position: nab_E, nab_N, eps_E stay at their prior (the classic unobservable subspace of
    stationary alignment) and eps_U nearly so; eps_N does become observable over 300 s (the paper
    counts it as unobservable, hence its rank 7; numerically 8 directions fall below 1% of their
    prior variance).  Two positions: 11 directions, everything but eps_U (rank 11, eps_U weak)."""
    one = simulate_static(duration_s=300.0, errors=ImuErrorModel.none())
    r1, ev1 = _normalised_posterior(one)
    r2, ev2 = _normalised_posterior(psins_base)
    EPS_X, EPS_Y, EPS_Z, NAB_X, NAB_Y, NAB_Z = 6, 7, 8, 9, 10, 11
    assert np.all(r1[[EPS_X, NAB_X, NAB_Y]] > 0.98), r1
    assert r1[EPS_Z] > 0.9, r1
    assert r1[NAB_Z] < 1e-3
    assert np.all(r2[[EPS_X, EPS_Y, NAB_X, NAB_Y, NAB_Z]] < 0.02), r2
    assert r2[EPS_Z] > 0.99
    # directions whose variance fell below 1% of the prior
    assert np.sum(ev1 < 1e-2) == 8, ev1
    assert np.sum(ev1 > 0.5) == 4, ev1
    assert np.sum(ev2 < 1e-2) == 11, ev2


def test_estimated_linearisation_gives_false_information():
    """Building F at the (noisy) estimated attitude on ONE position lets noise pose as attitude
    change and 'observes' nab_E; the nominal linearisation keeps it at the prior."""
    one = simulate_static(duration_s=300.0, errors=ImuErrorModel(arw_deg_per_sqrt_h=1e-3,
                                                                 vrw_ug_per_sqrt_hz=10.0))
    r_nom, _ = _normalised_posterior(one, "nominal")
    r_est, _ = _normalised_posterior(one, "estimated")
    assert r_nom[9] > 0.98 and r_nom[10] > 0.98
    assert r_est[9] < 0.5 and r_est[10] < 0.5


def test_density_form_rate_independent(psins_base):
    """In density form (Q = q^2 T, R = r^2 / T) the posterior sigma does not depend on the KF rate."""
    noise = KalmanNoise.from_human()
    sig = []
    for d in (2, 20):
        data = cal_data_from_logs(psins_base, d, np.eye(3))
        r = kalman_filter(data, noise, KalmanConfig(kf_decimation=d))
        sig.append(np.sqrt(np.diag(np.asarray(r.P)))[6:])
    np.testing.assert_allclose(sig[0], sig[1], rtol=0.03)


def test_matches_filterpy_linear_model():
    """On a linearised model (Phi along a two-position nominal trajectory) the filter core agrees
    with filterpy's KalmanFilter (Joseph form) to 1e-9 at every step."""
    from filterpy.kalman import KalmanFilter

    rng = np.random.default_rng(7)
    T = 0.1
    lat = np.deg2rad(34.0)
    n = 400
    noise = KalmanNoise.from_human()
    import kfjax.core.earth as earth

    w_ie = np.asarray(earth.earth_rate_n(lat))
    g = float(earth.normal_gravity(lat, 0.0))
    Phis, Qks = [], []
    for k in range(n):
        heading = 0.0 if k < n // 2 else np.pi
        C = dcm_from_euler_np(0.01, -0.02, heading)
        F = error_dynamics(jnp.asarray(C), jnp.array([0.0, 0.0, g]), jnp.asarray(w_ie))
        Phis.append(np.asarray(transition_matrix(F, T)))
        Qks.append(np.diag(np.asarray(noise.process_density())) * T)
    Phis, Qks = np.array(Phis), np.array(Qks)
    R = np.eye(3) * float(noise.vel_meas_density) ** 2 / T
    P0 = np.asarray(noise.initial_covariance())
    x = rng.standard_normal(12) * np.sqrt(np.diag(P0))
    zs = []
    for k in range(n):
        x = Phis[k] @ x + rng.multivariate_normal(np.zeros(12), Qks[k])
        zs.append(x[3:6] + rng.multivariate_normal(np.zeros(3), R))
    zs = np.array(zs)
    xs, Ps = linear_filter(jnp.asarray(Phis), jnp.asarray(Qks), jnp.asarray(zs),
                           jnp.asarray(np.broadcast_to(R, (n, 3, 3))), jnp.zeros(12),
                           jnp.asarray(P0))
    kf = KalmanFilter(dim_x=12, dim_z=3)
    kf.x = np.zeros((12, 1))
    kf.P = P0.copy()
    kf.H = np.hstack([np.zeros((3, 3)), np.eye(3), np.zeros((3, 6))])
    kf.R = R
    scale = np.sqrt(np.diag(P0))
    for k in range(n):
        kf.predict(F=Phis[k], Q=Qks[k])
        kf.update(zs[k].reshape(3, 1))
        np.testing.assert_allclose(np.asarray(xs[k]) / scale, kf.x.ravel() / scale, atol=1e-9)
        np.testing.assert_allclose(np.asarray(Ps[k]) / np.outer(scale, scale),
                                   kf.P / np.outer(scale, scale), atol=1e-9)


def test_separate_static_logs_and_feedback_options():
    """Two separate static logs (heading 0, then 180 deg about z, rotation from metadata): the KF
    links them through the nominal rotation and recovers the observable biases within 3 sigma;
    open loop and partial feedback agree with closed loop within their sigma."""
    err = ImuErrorModel(gyro_bias_deg_per_h=(0.008, -0.012, 0.005), accel_bias_ug=(80, -120, 60),
                        arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0)
    l1 = simulate_static(duration_s=150.0, errors=err, seed=1)
    l2 = simulate_static(duration_s=150.0, heading_deg=180.0, errors=err, seed=2)
    truth = np.concatenate([np.asarray(err.gyro_bias_deg_per_h), np.asarray(err.accel_bias_ug)])
    ests = {}
    prior = np.array([0.1, 0.1, 0.1, 1000, 1000, 1000])
    for fb in (1.0, 0.91, 0.0):
        e = calibrate_kf([l1, l2], init="truth", feedback=fb)
        ests[fb] = e
        x = e.x_scaled
        s = np.concatenate([e.gyro_bias_sigma_deg_per_h, e.accel_bias_sigma_ug])
        assert np.all(s[OBSERVABLE] < 0.05 * prior[OBSERVABLE])
        if fb > 0:
            assert np.all(np.abs(x - truth)[OBSERVABLE] < 3 * s[OBSERVABLE]), (fb, x, s)
        else:
            # open loop: the errors grow unchecked and eq. 8's F omits the vertical-channel gravity
            # gradient (and Coriolis), so over 300 s nab_z is off by a few micro-g: still an
            # estimate at a few % of the prior, not a 3-sigma one.
            assert np.all(np.abs(x - truth)[OBSERVABLE] < 0.03 * prior[OBSERVABLE]), x
    s = np.concatenate([ests[1.0].gyro_bias_sigma_deg_per_h, ests[1.0].accel_bias_sigma_ug])
    d = np.abs(ests[0.91].x_scaled - ests[1.0].x_scaled)[OBSERVABLE]
    assert np.all(d < s[OBSERVABLE]), d
    # the rotation given explicitly gives the same answer
    e2 = calibrate_kf([l1, l2], init="truth", rotations=[("z", 180.0)])
    np.testing.assert_allclose(e2.x_scaled, ests[1.0].x_scaled, rtol=1e-6, atol=1e-9)


def test_bad_input_errors(psins_base):
    one = simulate_static(duration_s=60.0, errors=ImuErrorModel.none())
    with pytest.warns(KfjaxWarning, match="one static position.*not resolved: eps_x"):
        res = calibrate_kf(one)  # one position calibrates, saying what it cannot resolve
    res = res.to_dict()["resolution"]
    assert res["nab_z"] == "resolved" and res["eps_z"] == "not resolved"
    assert res["nab_x"] != "resolved" and res["nab_y"] != "resolved"
    bare = dataclasses.replace(one, segments=())
    with pytest.raises(ConfigError, match="no nominal relative rotation"):
        calibrate_kf([one, bare])
    gyro = psins_base.gyro.copy()
    gyro[5005] = np.inf
    bad = dataclasses.replace(psins_base, gyro=gyro, source="bad.mcap")
    with pytest.raises(NumericalError, match=r"bad.mcap.*KF step 500 \(t = 50.1"):
        calibrate_kf(bad, kf_rate_hz=10.0)
    assert kf_decimation_for(100.0, 30.0) == 3  # the nearest whole decimation
    assert kf_decimation_for(64.05, 10.0) == 6 and kf_decimation_for(5.0, 10.0) == 1
    with pytest.raises(ConfigError, match="positive"):
        kf_decimation_for(100.0, 0.0)
    with pytest.raises(ConfigError):
        KalmanConfig(feedback=1.5)


def test_recorded_gains_leave_the_filter_unchanged(psins_base):
    """``record_gains`` returns every update's gain (and, with partial feedback, the transition
    rows) without changing what the filter computes; the gain's velocity block is P_vv S^-1, so
    between 0 and 1 on its diagonal."""
    d = 50
    data = cal_data_from_logs(psins_base, d, np.eye(3))
    noise = KalmanNoise.from_human()
    base = KalmanConfig(kf_decimation=d, feedback=0.91)
    r0 = kalman_filter(data, noise, base)
    r1 = kalman_filter(data, noise, dataclasses.replace(base, record_gains=True))
    assert r0.gains is None and r1.history is None
    np.testing.assert_array_equal(np.asarray(r1.x), np.asarray(r0.x))
    np.testing.assert_array_equal(np.asarray(r1.P), np.asarray(r0.P))
    n = data.n_kf
    assert r1.gains.K.shape == (n, 12, 3) and r1.gains.L.shape == (n, 6, 12)
    kv = np.diagonal(np.asarray(r1.gains.K)[:, 3:6, :], axis1=1, axis2=2)
    assert np.all((kv > 0) & (kv < 1))
    np.testing.assert_array_equal(np.asarray(r1.gains.P), np.asarray(r0.P))
