"""Monte-Carlo of the two-position KF (kfjax.studies.montecarlo): 20 short PSINS seeds batched,
each seed's estimate equal to the single-run :func:`kfjax.calibrate_kf`, and the statistics
(within 3 sigma, NEES, non-finite and non-PSD counts) on synthetic inputs with known answers."""

from __future__ import annotations

import warnings

import numpy as np
import pytest
from scipy.stats import chi2

import kfjax
from kfjax.core.units import DEG_PER_H, UG
from kfjax.studies.montecarlo import montecarlo_kf, simulate_scenario, summarise

SHORT = dict(static1_s=60.0, rotation_s=20.0, static2_s=60.0)


@pytest.fixture(scope="module")
def mc20():
    return montecarlo_kf(20, "psins", progress=False, chunk=20, **SHORT)


def test_montecarlo_20_seeds_consistent(mc20):
    """With the default zero-velocity noise (``"auto"``, R from the VRW) the mean NEES lies inside
    its two-sided 95 % bounds over 20 seeds, and the 3-sigma fraction holds."""
    r = mc20
    assert r.nonfinite == 0 and r.non_psd == 0
    # turn about z: eps_z is not observable, the other five are (calibrate_kf's 0.9 rule)
    np.testing.assert_array_equal(r.observable.all(0), [True, True, False, True, True, True])
    assert r.nees_dof == 5
    assert r.within_3sigma >= 0.95  # 100 pairs; a consistent filter misses ~0.3 of them
    lo, hi = r.nees_bounds
    assert r.nees_verdict == "consistent" and lo <= r.nees_mean <= hi, (r.nees_mean, lo, hi)
    d = r.to_dict()
    assert d["nees_verdict"] == "consistent" and d["nees_within_bounds"]
    assert d["per_component"]["nab_x"]["unit"] == "micro-g" and d["noise"]["source"] == "truth"
    assert d["noise"]["vel_noise_rule"].startswith("0.05 x")
    assert d["timing_s"]["total"] > 0


def test_montecarlo_with_psins_fixed_zupt_noise_is_reported_conservative():
    """PSINS' 0.01 m/s zero-velocity noise is far above the simulator's exact zero velocity: the
    filter is conservative (NEES below its two-sided bounds), and reported so, not as met."""
    r = montecarlo_kf(20, "psins", progress=False, chunk=20, vel_noise_m_per_s=0.01, **SHORT)
    assert r.nonfinite == 0 and r.within_3sigma >= 0.97
    assert 0 < r.nees_mean < r.nees_bounds[0] and r.nees_verdict == "conservative"
    d = r.to_dict()
    assert d["nees_verdict"] == "conservative" and not d["nees_within_bounds"]
    assert d["noise"]["vel_noise_rule"] == "given"


def test_montecarlo_seed_equals_single_run(mc20):
    # the batched run of seed 3 gives what calibrate_kf gives on the simulator's own log
    log = kfjax.simulate_psins_two_position(3, **SHORT)
    noise, _ = kfjax.choose_kalman_noise(log, use_truth=True, vel_noise_m_per_s="auto")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", kfjax.KfjaxWarning)
        est = kfjax.calibrate_kf(log, init="truth", noise=noise)
    truth = np.concatenate([log.truth.gyro_bias_rad_per_s / DEG_PER_H,
                            log.truth.accel_bias_m_per_s2 / UG])
    np.testing.assert_allclose(mc20.error[3], est.x_scaled - truth, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.asarray(log.gyro), simulate_scenario("psins", 3, **SHORT).gyro)


def test_summarise_counts_and_nees_on_synthetic_inputs():
    rng = np.random.default_rng(0)
    n = 400
    prior = np.full((n, 6), 10.0)
    sig = np.array([1.0, 2.0, 20.0, 0.5, 1.0, 2.5])  # component 2 unobservable (> 0.25 prior)
    P = np.tile(np.eye(12), (n, 1, 1))
    P[:, 6:, 6:] = np.diag(sig**2)
    truth = rng.standard_normal((n, 6))
    est = truth + rng.standard_normal((n, 6)) * sig
    x = np.zeros((n, 12))
    bad = -np.ones(n, int)
    P[5, 0, 0] = -1.0  # an indefinite covariance
    est[7, 0] = np.nan  # a non-finite state
    bad[9] = 17  # a KF step flagged bad
    s = summarise(est, truth, P, x, bad, prior)
    assert s["nonfinite"] == 2 and s["non_psd"] == 1
    assert s["nees_dof"] == 5
    assert s["observable"][0].tolist() == [True, True, False, True, True, True]
    lo, hi = s["nees_bounds"]
    assert lo == pytest.approx(chi2.ppf(0.025, 5 * 398) / 398)
    assert lo < s["nees_mean"] < hi and abs(s["nees_mean"] - 5) < 0.5
    assert 0.99 < s["within_3sigma"] <= 1.0
    # an over-confident filter (errors 3x its sigma) fails both
    est2 = truth + rng.standard_normal((n, 6)) * sig * 3
    s2 = summarise(est2, truth, np.tile(P[0], (n, 1, 1)), x, -np.ones(n, int), prior)
    assert s2["within_3sigma"] < 0.9 and s2["nees_mean"] > hi


def test_montecarlo_executions_give_the_same_seeds(mc20):
    """A forced execution (the plain loop of the jitted KF) gives the batched run's numbers for
    the same seeds (auto: lax.map of the whole-loop KF here), and says which ran."""
    assert mc20.execution in ("vmap", "lax-map") and mc20.n_processes == 1
    for ex in ("loop",):
        r = montecarlo_kf(3, "psins", progress=False, chunk=2, execution=ex, **SHORT)
        assert r.execution == ex and r.to_dict()["execution"] == ex
        np.testing.assert_allclose(r.error, mc20.error[:3], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(r.sigma, mc20.sigma[:3], rtol=1e-12, atol=0)
    with pytest.raises(kfjax.ConfigError, match="execution"):
        montecarlo_kf(2, "psins", execution="fast", **SHORT)
