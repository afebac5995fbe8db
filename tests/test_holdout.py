"""Held out, over 10 seeds, for a quiet (PSINS-class) IMU and for the paper's: the regularised
`map` fit is no worse than the KF alone on a second navigation log (the body rolled 90 deg:
another geometry) and on the error against the true biases; the unregularised least-squares fit
is measured beside them.  And learning the KF's noise through F, on irregular (Gauss-Markov,
Student-t) noise, does not save an unregularised fit held out."""

from __future__ import annotations

import numpy as np
import pytest

from kfjax.studies.study import IMU_BIAS_SIGMA, QUICK_SCALE, holdout_study, noise_learning_study

SEEDS = range(10)


def _normalised_error(rows, imu):
    g, a = IMU_BIAS_SIGMA[imu]
    spec = np.array([g] * 3 + [a] * 3)
    err = np.asarray(rows["error"]) / spec
    return float(np.mean(np.sum(err**2, axis=1)))


@pytest.mark.slow
@pytest.mark.parametrize("imu", ["psins", "paper"])
def test_map_no_worse_than_kf_held_out(imu):
    res = holdout_study(SEEDS, imu=imu, scale=QUICK_SCALE,
                        methods=("kf", "map", "levenberg-marquardt"), ls_max_steps=15)
    s, rows = res["summary"], res["per_seed"]
    e = {m: _normalised_error(rows[m], imu) for m in rows}
    for m in rows:
        print(f"{imu} {m:<20} in-sample {s[m]['mean_in_sample_m']:8.3f} m, held-out "
              f"{s[m]['mean_holdout_m']:8.3f} m, normalised bias error {e[m]:8.3f}")
    assert s["map"]["mean_holdout_m"] <= s["kf"]["mean_holdout_m"]
    assert e["map"] <= e["kf"]
    # the unregularised fit goes far below the noise floor in sample (it fits the noise) ...
    assert s["levenberg-marquardt"]["mean_in_sample_m"] < s["kf"]["mean_in_sample_m"]
    # ... and on the second log, tilted so that what the fitted log cannot see acts on it, it is
    # worse than the KF alone (measured: 5.9x the KF's RMSE for the PSINS-class IMU, 43x for the
    # paper's): it fits the log, not the IMU
    assert s["levenberg-marquardt"]["mean_holdout_m"] > s["kf"]["mean_holdout_m"]
    print(f"{imu}: unregularised LM held-out / KF held-out = "
          f"{s['levenberg-marquardt']['mean_holdout_m'] / s['kf']['mean_holdout_m']:.3f}, "
          f"bias error ratio {e['levenberg-marquardt'] / e['kf']:.3f}")


def test_noise_learning_does_not_rescue_an_unregularised_fit_held_out():
    """What the study shows (10 seeds in benchmarks/results/table3_study.json: held-out mean
    RMSE KF 27.6 m, LM 2764 m, LM learning the log noise 2822 m): on irregular noise the
    unregularised fit, with or without the learned noise, goes below the KF in sample and far
    above it held out.  Learning the noise through F is no substitute for a prior."""
    res = noise_learning_study(range(2), scale=QUICK_SCALE, max_steps=6)
    s = res["summary"]
    for v, row in s.items():
        print(v, row)
    for v in ("levenberg-marquardt", "levenberg-marquardt+noise"):
        assert s[v]["mean_in_sample_m"] < s["kf"]["mean_in_sample_m"], v
        assert s[v]["mean_holdout_m"] > 2.0 * s["kf"]["mean_holdout_m"], v
    learned = res["per_seed"]["levenberg-marquardt+noise"]["learned_log_noise"]
    assert all(set(d) == {"arw", "vrw"} for d in learned)
    # the noise did move from the nominal white-noise values
    assert any(abs(d["arw"] - res["nominal_log_noise"]["arw"]) > 1e-6 for d in learned)
