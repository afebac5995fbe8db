"""The KF that says when it does not fit the data (issue 8): innovation consistency, noise from the
data, non-integer rates, separate logs of one IMU, estimates that are not applied.

Judged against simulated truth over several seeds, on the user's path (the truth stripped).
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import kfjax
from kfjax import ImuErrorModel, KalmanNoise, KfjaxWarning
from kfjax.cli import main
from kfjax.filter.consistency import assess, nis_bounds
from kfjax.filter.kf_noise import choose_kalman_noise, fit_noise_at_rate, white_noise_at_rate
from kfjax.filter.navigation import BiasCompensation

#: 1000x the KF's default noise (ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)); near the real
#: ring-laser-gyro log of the issue (0.35 deg/sqrt(h), 420 micro-g/sqrt(Hz))
NOISY = dict(arw_deg_per_sqrt_h=0.1, vrw_ug_per_sqrt_hz=1000.0)
BIASES = dict(gyro_bias_deg_per_h=(0.05, -0.03, 0.02), accel_bias_ug=(100.0, -80.0, 50.0))
SEEDS = range(5)


def _truth_x(log):
    return np.concatenate([np.asarray(log.truth.gyro_bias_rad_per_s) / kfjax.units.DEG_PER_H,
                           np.asarray(log.truth.accel_bias_m_per_s2) / kfjax.units.UG])


@pytest.fixture(scope="module")
def noisy_logs():
    """Five two-position logs (140 s, a turn about z, 140 s; 100 Hz) of a noisy IMU."""
    em = ImuErrorModel(**BIASES, **NOISY)
    return [kfjax.simulate_two_position(errors=em, seed=s, rotation_axis="z") for s in SEEDS]


@pytest.fixture(scope="module")
def runs(noisy_logs):
    """Per seed: the default run on the stripped log (noise from the data) and one forced to the
    default Q (1000x too small)."""
    out = {"data": [], "forced": []}
    for log in noisy_logs:
        user = dataclasses.replace(log, truth=None)
        out["data"].append(kfjax.calibrate_kf(user, init="fine"))
        with pytest.warns(KfjaxWarning, match="(inconsistent|diverged)"):
            out["forced"].append(kfjax.calibrate_kf(log, init="truth",
                                                    noise=KalmanNoise.from_human()))
    return out


def test_noise_from_the_data_matches_the_simulated_density(noisy_logs):
    for log in noisy_logs[:2]:
        est = white_noise_at_rate(dataclasses.replace(log, truth=None), 10.0)
        assert est["kf_rate_hz"] == 10.0 and est["n_stretches"] == 2
        np.testing.assert_allclose(est["arw_deg_per_sqrt_h"], NOISY["arw_deg_per_sqrt_h"],
                                   rtol=0.06)
        np.testing.assert_allclose(est["vrw_ug_per_sqrt_hz"], NOISY["vrw_ug_per_sqrt_hz"],
                                   rtol=0.06)


def test_default_run_takes_noise_from_data_and_recovers_biases_within_3_sigma(noisy_logs, runs):
    for log, est in zip(noisy_logs, runs["data"]):
        assert est.noise["source"] == "data"
        assert est.consistency.trusted, est.consistency.message
        sig = np.concatenate([est.gyro_bias_sigma_deg_per_h, est.accel_bias_sigma_ug])
        assert np.all(np.isfinite(sig))
        err = est.x_scaled - _truth_x(log)
        assert np.all(np.abs(err) < 3 * sig), (err, sig)
        d = est.to_dict()
        assert d["consistency"]["verdict"] in ("consistent", "conservative")
        assert d["kf_rate_hz"] == 10.0
        # a turn about z leaves eps_z undetermined (and, at 0.1 deg/sqrt(h) over 280 s static,
        # the others barely move from their 0.1 deg/h prior); nab_x, nab_y are observed
        assert d["observable_gyro"][2] is False
        assert d["observable_accel"][:2] == [True, True]


def test_forced_wrong_q_is_flagged_and_never_reports_a_sigma_below_the_spread(noisy_logs, runs):
    forced = runs["forced"]
    X = np.array([e.x_scaled for e in forced])
    spread = X.std(axis=0, ddof=1)
    for est in forced:
        c = est.consistency
        assert c.verdict in ("inconsistent", "diverged")
        assert c.nis_mean > c.nis_upper
        sig = np.concatenate([est.gyro_bias_sigma_deg_per_h, est.accel_bias_sigma_ug])
        assert np.all(sig >= spread)  # inf: no sigma reported
        d = est.to_dict()
        assert d["gyro_bias_sigma_deg_per_h"] == [None, None, None]
        json.dumps(d["consistency"])


def test_consistency_verdicts_and_bounds():
    lo, hi = nis_bounds(1000)
    assert lo < 3.0 < hi and hi - lo < 0.5
    prior = np.ones(6)
    assert assess(3.0 * 1000, 1000, np.zeros(6), np.zeros(6), prior).verdict == "consistent"
    assert assess(1.0 * 1000, 1000, np.zeros(6), np.zeros(6), prior).verdict == "conservative"
    mild = assess(4.0 * 1000, 1000, np.zeros(6), np.zeros(6), prior)
    assert mild.verdict == "inconsistent" and mild.sigma_scale == pytest.approx(math.sqrt(4 / 3))
    severe = assess(400.0 * 1000, 1000, np.zeros(6), np.zeros(6), prior)
    assert severe.verdict == "inconsistent" and math.isinf(severe.sigma_scale)
    far = np.array([0, 0, 0, 0, 0, 20.0])
    div = assess(3.0 * 1000, 1000, far, np.zeros(6), prior)
    assert div.verdict == "diverged" and "nab_z" in div.message and "--bias-prior" in div.message
    assert assess(np.nan, 1000, np.zeros(6), np.zeros(6), prior).verdict == "diverged"


def test_allan_fit_with_quantisation_still_gives_white_noise_at_the_kf_rate(tmp_path):
    # a dithered-RLG-like fit: no white noise, quantisation only
    fit = {"fit": {"arw_deg_per_sqrt_h": [0, 0, 0], "vrw_ug_per_sqrt_hz": [0, 0, 0],
                   "gyro_rrw_deg_per_h_per_sqrt_h": [0, 0, 0], "accel_rrw_ug_per_sqrt_s": [0, 0, 0],
                   "gyro_bias_instability_deg_per_h": [0, 0, 0],
                   "accel_bias_instability_ug": [0, 0, 0],
                   "gyro_quantization_arcsec": [1.0, 1.0, 1.0],
                   "accel_quantization_m_per_s": [1e-3, 1e-3, 1e-3]}}
    out = fit_noise_at_rate(fit, 0.1)
    q = 1.0 * kfjax.units.ARCSEC
    assert out["arw_deg_per_sqrt_h"] * kfjax.units.DEG_PER_SQRT_H == pytest.approx(
        q / math.sqrt(6 * 0.1), rel=1e-12)
    assert out["vrw_ug_per_sqrt_hz"] > 0
    # ... and it is what the data estimator measures, on average, on quantised increments at that
    # rate (a quantised constant has step variance p (1 - p) q^2, p the fractional count per step:
    # q^2 / 6 on average over p; pooled here over 4 logs at random attitudes and 3 axes).
    # The simulator takes the IEEE coefficient Q; the fit reports the quantum q = sqrt(12) Q.
    em = ImuErrorModel(gyro_quantization_arcsec=1.0 / math.sqrt(12.0),
                       accel_quantization_m_per_s=1e-3 / math.sqrt(12.0))
    rng = np.random.default_rng(3)
    arw, vrw = [], []
    for seed in range(4):
        r, p, h = rng.uniform(-60, 60, 3)
        log = kfjax.simulate_static(duration_s=100.0, rate_hz=100.0, errors=em, seed=seed,
                                    roll_deg=r, pitch_deg=p, heading_deg=h)
        est = white_noise_at_rate(log, 10.0)
        arw += est["arw_deg_per_sqrt_h"]
        vrw += est["vrw_ug_per_sqrt_hz"]
    assert np.sqrt(np.mean(np.square(arw))) == pytest.approx(out["arw_deg_per_sqrt_h"], rel=0.25)
    assert np.sqrt(np.mean(np.square(vrw))) == pytest.approx(out["vrw_ug_per_sqrt_hz"], rel=0.25)
    path = tmp_path / "fit.json"
    path.write_text(json.dumps(fit))
    noise, info = choose_kalman_noise(log, fit_path=str(path), kf_rate_hz=10.0)
    assert info["source"] == "allan-fit" and float(noise.arw) > 0


@pytest.fixture(scope="module")
def rlg_pair(tmp_path_factory):
    """Two separate 300 s static logs of one IMU at 64.05 Hz (x up, then x down), stamps with
    jitter and rates that differ by 4e-6 (as estimated from separate files), no truth, no
    segments: what `kfjax import csv` makes of a real two-position session."""
    d = tmp_path_factory.mktemp("rlg")
    em = ImuErrorModel(gyro_bias_deg_per_h=(0.02, -0.01, 0.015), accel_bias_ug=(60.0, -40.0, 30.0),
                       arw_deg_per_sqrt_h=0.05, vrw_ug_per_sqrt_hz=200.0)
    rng = np.random.default_rng(7)
    paths, truth = [], None
    for j, (roll, rate) in enumerate(((-90.0, 64.05), (90.0, 64.05 * (1 + 4e-6)))):
        log = kfjax.simulate_static(duration_s=300.0, rate_hz=64.05, roll_deg=roll, errors=em,
                                    seed=11 + j)
        truth = _truth_x(log)
        t = log.t_s + rng.normal(0.0, 1e-4 / 64.05, log.n_samples)
        user = dataclasses.replace(log, truth=None, segments=(), t_s=t, rate_hz=rate,
                                   source=f"pos{j}.mcap")
        p = d / f"pos{j}.mcap"
        kfjax.save_log(p, user)
        paths.append(str(p))
    return d, paths, truth


def test_separate_logs_at_a_non_integer_rate_calibrate_at_the_default_kf_rate(rlg_pair, capsys):
    d, paths, truth = rlg_pair
    out = d / "kf.json"
    assert main(["calibrate", *paths, "--method", "kf", "--rotation", "y,180",
                 "--json", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "KF noise from the data's static stretches at 10.675 Hz" in printed
    r = json.loads(out.read_text())
    assert r["kf_rate_hz"] == pytest.approx(64.05 / 6, rel=1e-12)  # the decimation used
    assert r["noise"]["source"] == "data" and r["init"] == "fine"
    assert r["consistency"]["verdict"] in ("consistent", "conservative")
    est = np.array(r["gyro_bias_deg_per_h"] + r["accel_bias_ug"])
    sig = np.array(r["gyro_bias_sigma_deg_per_h"] + r["accel_bias_sigma_ug"])
    # x flips with the turn about y: eps_x, eps_z... are separable; all within 3 sigma
    assert np.all(np.abs(est - truth) < 3 * sig), (est - truth, sig)


def test_rate_mismatch_beyond_1e_3_names_both_files(rlg_pair, tmp_path, capsys):
    d, paths, _ = rlg_pair
    log = kfjax.load_log(paths[1])
    off = dataclasses.replace(log, rate_hz=64.05 * 1.01)
    p = tmp_path / "off.mcap"
    kfjax.save_log(p, off)
    assert main(["calibrate", paths[0], str(p), "--method", "kf", "--rotation", "y,180"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "off.mcap" in err and "pos0.mcap" in err and "0.001" in err


def test_strict_exits_2_on_a_forced_wrong_q(rlg_pair, capsys):
    _, paths, _ = rlg_pair
    status = main(["calibrate", *paths, "--method", "kf", "--rotation", "y,180", "--arw", "1e-4",
                   "--vrw", "1", "--strict"])
    captured = capsys.readouterr()
    assert status == 2
    assert "kfjax: warning:" in captured.err and "NIS" in captured.err
    assert "no 1-sigma" in captured.out
    # without --strict the run stands (status 0), still with the warning
    assert main(["calibrate", *paths, "--method", "kf", "--rotation", "y,180", "--arw", "1e-4",
                 "--vrw", "1"]) == 0
    assert "kfjax: warning:" in capsys.readouterr().err


def test_navigate_does_not_apply_what_the_result_marks_undetermined(tmp_path):
    res = {"gyro_bias_deg_per_h": [1.0, 2.0, 3.0], "accel_bias_ug": [10.0, 20.0, 13931.0],
           "separable_gyro": [True, True, True], "separable_accel": [True, True, False]}
    p = tmp_path / "analytic.json"
    p.write_text(json.dumps(res))
    b = BiasCompensation.from_json_file(p)
    assert b.accel_bias_ug == (10.0, 20.0, 0.0) and b.withheld == ("nab_z: not separable",)
    assert BiasCompensation.from_json_file(p, apply_all=True).accel_bias_ug[2] == 13931.0
    res = {"gyro_bias_deg_per_h": [1.0, 2.0, 3.0], "accel_bias_ug": [10.0, 20.0, 30.0],
           "observable_gyro": [True, True, False], "observable_accel": [True, True, True],
           "consistency": {"verdict": "conservative"}}
    p.write_text(json.dumps(res))
    b = BiasCompensation.from_json_file(p)
    assert b.gyro_bias_deg_per_h == (1.0, 2.0, 0.0) and b.withheld == ("eps_z: not resolved",)
    res["consistency"]["verdict"] = "diverged"
    p.write_text(json.dumps(res))
    b = BiasCompensation.from_json_file(p)
    assert b.gyro_bias_deg_per_h == (0.0, 0.0, 0.0) and b.accel_bias_ug == (0.0, 0.0, 0.0)
    assert len(b.withheld) == 6


def test_vel_noise_auto_is_the_same_fraction_of_the_vrw_at_every_kf_rate():
    """``--vel-noise auto`` keeps ``R = (f VRW)^2 T`` at whatever KF period the noise is run at (the
    rule lives in :class:`KalmanNoise`, not in a tolerance fixed at the rate it was chosen for),
    and the tolerance it quotes (m/s at 100 Hz) gives the same R at the rate it was chosen for."""
    from kfjax.filter.kf_noise import ZUPT_NOISE_FRACTION

    log = kfjax.simulate_psins_two_position(0, static1_s=40.0, rotation_s=10.0, static2_s=40.0)
    for rate in (1.0, 10.0, 50.0):
        noise, info = kfjax.choose_kalman_noise(log, use_truth=True, kf_rate_hz=rate,
                                                vel_noise_m_per_s="auto")
        vrw = float(noise.vrw)
        for T in (1.0, 0.1, 0.02):
            np.testing.assert_allclose(float(noise.vel_meas_var(T)),
                                       (ZUPT_NOISE_FRACTION * vrw) ** 2 * T, rtol=1e-12)
        quoted = KalmanNoise.from_human(vel_noise_m_per_s=info["vel_noise_m_per_s"])
        np.testing.assert_allclose(float(quoted.vel_meas_var(1.0 / rate)),
                                   float(noise.vel_meas_var(1.0 / rate)), rtol=1e-12)
        assert info["vel_noise_rule"] != "given"
    fixed, info = kfjax.choose_kalman_noise(log, use_truth=True, vel_noise_m_per_s=0.01)
    np.testing.assert_allclose(float(fixed.vel_meas_var(0.1)), 0.01**2 / 100.0 / 0.1, rtol=1e-12)
    assert info["vel_noise_rule"] == "given"
