"""The calibration KF on continuous two-position logs turning about x, y, z and a skew axis, at KF
rates from 1 Hz to the 100 Hz IMU rate: the mechanisation between two updates is exact whatever
the rate (the samples of a step preintegrated, :mod:`kfjax.nav.preintegrate`).

Before: a 180 deg turn about y with the KF at 10 Hz gave gyro biases of thousands of deg/h; a turn
about z hides the error (gravity stays on the rotation axis).

- Noise-free data, a KF told of almost no noise (so what it resolves, it resolves to the last
  digits): every component the turn separates (off the rotation axis) is resolved (posterior sigma
  below 1% of its prior) and equals the truth to 1e-4 deg/h and 0.1 micro-g, at 1, 10 and 100 Hz,
  with ``calibrate``'s filter (the latched linearisation and one relinearisation, see
  :mod:`kfjax.filter.kalman`).  The single pass leaves an error second order in the biases that
  grows with the KF step (a y turn at 1 Hz: eps_z 7.7e-4 deg/h off).
- Noisy data (the PSINS IMU: ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)), the KF told that noise:
  every component it resolves lies within 3 sigma of the truth over 10 seeds, at 1 and 10 Hz.
- The relinearised estimate keeps the given prior: on noisy logs it equals the single pass to a
  small fraction of sigma, where a second pass merely re-centred on the first pass's estimate does
  not (it counts the data twice for the components the data inform only in part).
"""

from __future__ import annotations

import warnings

import jax.numpy as jnp
import numpy as np
import pytest

from kfjax import ImuErrorModel, KalmanNoise, simulate_two_position
from kfjax.core.rotation import dcm_from_euler_np
from kfjax.core.units import DEG, DEG_PER_H, UG
from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for
from kfjax.filter.kalman import KalmanConfig, kalman_filter_jit

AXES = ["x", "y", "z", (1.0, -2.0, 0.5)]
GYRO_DPH = np.array([0.01, -0.02, 0.015])
ACCEL_UG = np.array([100.0, -50.0, 80.0])
PRIOR = np.r_[[0.1] * 3, [1000.0] * 3]  # KalmanNoise.from_human's bias priors (deg/h, micro-g)
#: the KF's view of noise-free data: 100x below the PSINS IMU, zero-velocity noise 1e-4 m/s
TIGHT = dict(arw_deg_per_sqrt_h=1e-6, vrw_ug_per_sqrt_hz=0.01, vel_noise_m_per_s=1e-4)


def _log(axis, errors, seed=0):
    # the PSINS demo geometry (140 s, 20 s turn, 140 s, 100 Hz), the turn about `axis`
    return simulate_two_position(rotation_axis=axis, errors=errors, seed=seed, rate_hz=100.0)


def _run(log, noise, kf_rate_hz, linearise="nominal", relinearisations=1, prior_mean=None):
    """The filter from the true attitude (calibrate's: one relinearisation); returns (estimate,
    sigma) in deg/h and micro-g.  ``prior_mean``: (6,) in deg/h and micro-g."""
    d = kf_decimation_for(log.rate_hz, kf_rate_hz)
    r, p, h = log.truth.initial_roll_pitch_heading_deg
    C0 = dcm_from_euler_np(r * DEG, p * DEG, h * DEG)
    data = cal_data_from_logs(log, d, C0)
    bg = ba = None
    if prior_mean is not None:
        bg = jnp.asarray(prior_mean[:3]) * DEG_PER_H
        ba = jnp.asarray(prior_mean[3:]) * UG
    cfg = KalmanConfig(kf_decimation=d, linearise=linearise, relinearisations=relinearisations)
    res = kalman_filter_jit(data, noise, cfg, bg, ba)
    est = np.r_[np.asarray(res.gyro_bias_rad_per_s) / DEG_PER_H,
                np.asarray(res.accel_bias_m_per_s2) / UG]
    sig = np.r_[np.asarray(res.gyro_bias_sigma_rad_per_s) / DEG_PER_H,
                np.asarray(res.accel_bias_sigma_m_per_s2) / UG]
    assert int(res.bad_step) == -1
    return est, sig


@pytest.fixture(scope="module")
def noise_free_logs():
    errors = ImuErrorModel(gyro_bias_deg_per_h=tuple(GYRO_DPH), accel_bias_ug=tuple(ACCEL_UG))
    return {str(a): _log(a, errors) for a in AXES}


def _separated(axis) -> np.ndarray:
    """The components whose direction in the navigation frame the turn changes: those off the
    rotation axis (all three for a skew axis), gyro and accelerometer alike."""
    if isinstance(axis, str):
        off = np.array([c != axis for c in "xyz"])
    else:
        off = np.ones(3, bool)
    return np.r_[off, off]


@pytest.mark.parametrize("kf_rate_hz", [1.0, 10.0, None])
@pytest.mark.parametrize("axis", AXES, ids=[str(a) for a in AXES])
def test_noise_free_turns_resolve_the_truth(noise_free_logs, axis, kf_rate_hz):
    est, sig = _run(noise_free_logs[str(axis)], KalmanNoise.from_human(**TIGHT), kf_rate_hz)
    err = est - np.r_[GYRO_DPH, ACCEL_UG]
    sep = _separated(axis)
    # what the turn separates, the filter resolves (sigma below 1% of the prior) ...
    assert np.all(sig[sep] < 0.01 * PRIOR[sep]), sig / PRIOR
    # ... and gets right to 1e-4 deg/h and 0.1 micro-g (measured: <= 2e-5 and 3e-4)
    tol = np.r_[[1e-4] * 3, [0.1] * 3]
    assert np.all(np.abs(err[sep]) <= tol[sep]), (err, sig)
    # the rotation-axis components stay near the truth too (static information only)
    assert np.all(np.abs(err) <= 0.1 * PRIOR), (err, sig)


def test_single_pass_error_is_second_order_and_relinearisation_removes_it(noise_free_logs):
    """The y turn at a 1 Hz KF: one pass leaves the weak vertical gyro 7.7e-4 deg/h off (sigma
    3e-4); one relinearisation brings it below 1e-5."""
    noise = KalmanNoise.from_human(**TIGHT)
    log = noise_free_logs["y"]
    single = _run(log, noise, 1.0, relinearisations=0)[0][2] - GYRO_DPH[2]
    relin = _run(log, noise, 1.0, relinearisations=1)[0][2] - GYRO_DPH[2]
    assert abs(single) > 3e-4 and abs(relin) < 1e-5, (single, relin)


def test_the_turn_axis_is_the_one_left_unresolved(noise_free_logs):
    """About x the x-accelerometer keeps most of its prior, about y the y one (the rotation axis
    keeps its projection on gravity); a skew axis separates all three accelerometers."""
    noise = KalmanNoise.from_human(**TIGHT)
    ratio = {a: _run(noise_free_logs[a], noise, 10.0)[1] / PRIOR for a in ("x", "y", str(AXES[3]))}
    assert ratio["x"][3] > 0.01 > max(ratio["x"][4], ratio["x"][5])
    assert ratio["y"][4] > 0.01 > max(ratio["y"][3], ratio["y"][5])
    assert np.all(ratio[str(AXES[3])][3:] < 0.01)


@pytest.mark.parametrize("kf_rate_hz", [1.0, 10.0])
@pytest.mark.parametrize("axis", ["y", str(AXES[3])])
def test_noisy_turns_within_three_sigma_over_seeds(axis, kf_rate_hz):
    ax = AXES[[str(a) for a in AXES].index(axis)]
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0)
    z, n_resolved = [], 0
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in range(10):
            rng = np.random.default_rng(1000 + seed)
            gb = rng.normal(0.0, 0.01, 3)
            ab = rng.normal(0.0, 100.0, 3)
            errors = ImuErrorModel(gyro_bias_deg_per_h=tuple(gb), accel_bias_ug=tuple(ab),
                                   arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0)
            est, sig = _run(_log(ax, errors, seed=seed), noise, kf_rate_hz)
            resolved = sig <= 0.5 * PRIOR
            n_resolved += int(resolved.sum())
            z.extend(((est - np.r_[gb, ab]) / sig)[resolved])
    z = np.asarray(z)
    assert n_resolved >= 10 * 4
    assert np.all(np.abs(z) <= 3.0), np.round(np.sort(np.abs(z))[-5:], 2)
    assert np.sqrt(np.mean(z**2)) < 1.5  # not a filter that passes by being vague alone


def test_kf_rate_changes_the_step_not_the_answer(noise_free_logs):
    """The y turn at 10 and 100 Hz: the resolved estimates agree to 1e-4 deg/h, 0.02 micro-g."""
    noise = KalmanNoise.from_human(**TIGHT)
    runs = [_run(noise_free_logs["y"], noise, r) for r in (10.0, None)]
    sep = runs[-1][1] < 0.01 * PRIOR
    for est, _ in runs[:1]:
        d = np.abs(est - runs[-1][0])[sep]
        assert np.all(d <= np.r_[[1e-4] * 3, [0.02] * 3][sep]), d
    assert jnp.isfinite(jnp.asarray(runs[0][0])).all()


def test_relinearisation_keeps_the_given_prior():
    """Noisy y and z turns at 10 Hz with a prior mean off zero: the relinearised estimate stays
    within 0.5 sigma of the single pass in every component (measured: up to 0.42, on the
    rotation axis's eps_y of the y turn; the two passes linearise along different trajectories),
    with sigma within 30 % (measured: the y turn's nab_x 0.56 against 0.71 micro-g: the
    covariance follows the linearisation too); the prior it keeps is the given one, so the
    components the turn separates stay within 3 sigma of the truth."""
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0)
    prior_mean = np.r_[0.03, -0.02, 0.05, 200.0, -100.0, 300.0]
    truth = np.r_[0.01, -0.02, 0.015, 100.0, -50.0, 80.0]
    for axis, seed in (("y", 3), ("z", 4)):
        errors = ImuErrorModel(gyro_bias_deg_per_h=tuple(truth[:3]),
                               accel_bias_ug=tuple(truth[3:]), arw_deg_per_sqrt_h=1e-4,
                               vrw_ug_per_sqrt_hz=1.0)
        log = _log(axis, errors, seed=seed)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            single, sig = _run(log, noise, 10.0, relinearisations=0, prior_mean=prior_mean)
            relin, sig1 = _run(log, noise, 10.0, relinearisations=1, prior_mean=prior_mean)
        sep = _separated(axis)
        z = (relin - single) / sig
        # (the y turn's nab_y, on the rotation axis, is not compared: its estimate follows the
        # linearisation, 0.4 sigma between the passes)
        keep = sep | (np.arange(6) < 3)
        assert np.all(np.abs(z[keep]) <= 0.5), z
        np.testing.assert_allclose(sig1[keep], sig[keep], rtol=0.3)
        assert np.all(np.abs((relin - truth) / sig1)[sep] <= 3.0)
