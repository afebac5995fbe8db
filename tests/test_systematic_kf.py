"""The systematic-calibration KF (:mod:`kfjax.filter.systematic`, ``kfjax calibrate --method kf
--model accel|full``) on simulated rotation schemes (``tests/_scheme_sim.py``: schemes of
:func:`kfjax.sim.simulate_scheme` with 20 s dwells and 6 s turns at 20 Hz, KF at 10 Hz; one compile
per model and log length, reused).

- noise-free, the filter told of almost no noise: on a three-axis scheme ``accel`` and ``full``
  recover the true scale factors to 1 ppm, misalignments to 0.3 arcsec, biases to 5e-3 deg/h and
  0.5 micro-g (measured: 0.22 ppm, 0.08 arcsec, 3.2e-3 deg/h, 0.12 micro-g with full, 0.14 ppm,
  0.05 arcsec, 4e-4 deg/h, 0.08 micro-g with accel; the gyro bias is the
  weakest state on 20 s dwells: the 12-state filter on the same log without scale factors is
  7e-4 deg/h off); ``full``'s truth is mapped to its frame (the accelerometer x axis and xy plane,
  :func:`lower_triangular_frame`);
- with noise (ARW 1e-3 deg/sqrt(h), VRW 10 micro-g/sqrt(Hz), noise from the data), three seeds:
  every component the filter calls resolved is within 3 sigma (10 seeds per scheme:
  ``benchmarks/bench_systematic.py``);
- the resolved set: the two-position scheme (20 s dwells) resolves none of the scale factors (the
  accelerometer's are structurally unobservable; on the 150 s dwells of ``kfjax.sim``'s
  two-position scheme the full model resolves the north gyro's through the horizontal Earth rate,
  which the turn reverses: ``benchmarks/bench_systematic.py``), the three-axis scheme all of them;
- item 6: on a six-position scheme the KF's accelerometer scale factors and misalignments and the
  least-squares multi-position method agree within 3 combined sigma;
- ``--model biases`` (the default) is the 12-state filter, its output unchanged.
"""

from __future__ import annotations

import json
import warnings

import jax.numpy as jnp
import numpy as np
import pytest
from _scheme_sim import SIX_POSITION, THREE_AXIS, TWO_POSITION, simulate

from kfjax.core.rotation import dcm_from_euler_np
from kfjax.core.sensor_errors import error_matrix, split_error_matrix
from kfjax.core.units import DEG, DEG_PER_H, UG
from kfjax.filter.cal_data import cal_data_from_logs
from kfjax.filter.kalman import KalmanNoise
from kfjax.filter.systematic import (
    SystematicConfig,
    SystematicPrior,
    calibrate_systematic,
    lower_triangular_frame,
    state_names,
    systematic_filter_jit,
)

BIAS = dict(gyro_bias_deg_per_h=(0.01, -0.02, 0.015), accel_bias_ug=(100.0, -50.0, 80.0))
ACCEL = dict(accel_scale_ppm=(300.0, -200.0, 150.0),
             accel_misalignment_arcsec=(20.0, -30.0, 40.0, 10.0, -25.0, 35.0))
GYRO = dict(gyro_scale_ppm=(200.0, -100.0, 300.0),
            gyro_misalignment_arcsec=(15.0, -10.0, 25.0, -20.0, 30.0, -5.0))
TIGHT = dict(arw_deg_per_sqrt_h=1e-6, vrw_ug_per_sqrt_hz=0.01, vel_noise_m_per_s=1e-4)
NOISE = dict(arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=10.0)


def _run(log, model, noise):
    r, p, h = log.truth.initial_roll_pitch_heading_deg
    C0 = dcm_from_euler_np(r * DEG, p * DEG, h * DEG)
    data = cal_data_from_logs(log, 2, C0)
    cfg = SystematicConfig(model=model, kf_decimation=2)
    res = systematic_filter_jit(data, noise, jnp.asarray(SystematicPrior().state_sigma(model)),
                                cfg)
    assert int(res.bad_step) == -1
    return res


@pytest.mark.parametrize("model", ["accel", "full"])
def test_noise_free_recovers_the_truth(model):
    errors = {**BIAS, **ACCEL, **(GYRO if model == "full" else {})}
    res = _run(simulate(THREE_AXIS, **errors), model, KalmanNoise.from_human(**TIGHT))
    Kg = error_matrix(errors.get("gyro_scale_ppm", (0,) * 3),
                      errors.get("gyro_misalignment_arcsec", (0,) * 6))
    Ka = error_matrix(errors["accel_scale_ppm"], errors["accel_misalignment_arcsec"])
    if model == "full":  # the truth in the frame the full model estimates in
        Kg, Ka, _ = lower_triangular_frame(Kg, Ka)
    for K_est, K_true in ((res.K_g, Kg), (res.K_a, Ka)):
        s, m = split_error_matrix(np.asarray(K_est))
        st, mt = split_error_matrix(K_true)
        assert np.max(np.abs(s - st)) < 1.0, (s, st)  # ppm
        assert np.max(np.abs(m - mt)) < 0.3, (m, mt)  # arcsec
    bg = np.asarray(res.gyro_bias_rad_per_s) / DEG_PER_H
    ba = np.asarray(res.accel_bias_m_per_s2) / UG
    assert np.max(np.abs(bg - BIAS["gyro_bias_deg_per_h"])) < 5e-3, bg
    assert np.max(np.abs(ba - BIAS["accel_bias_ug"])) < 0.5, ba


def test_full30_leaves_a_common_rotation_of_both_triads():
    """With six misalignments on both triads, the three-axis scheme resolves 27 of 30 states:
    the common rotation of the two triads is not separable (the analysis; the filter's
    ``full`` model fixes the accelerometer's upper terms)."""
    from kfjax.filter.observability import analyse_logs

    log = simulate(THREE_AXIS)
    r30 = analyse_logs(log, model="full30")
    assert r30.rank == 27
    assert all(n in r30.unobservable for n in ("gyro_mis_xy", "accel_mis_xy", "accel_mis_yz"))
    assert analyse_logs(log, model="full").rank == 27
    assert analyse_logs(log, model="accel").rank == 21


def _z_resolved(est, errors, model):
    """z-scores of the resolved components (biases, scale factors, misalignments)."""
    d = est.to_dict()
    truth = {"gyro_bias_deg_per_h": errors["gyro_bias_deg_per_h"],
             "accel_bias_ug": errors["accel_bias_ug"],
             "accel_scale_ppm": errors["accel_scale_ppm"],
             "accel_misalignment_arcsec": errors["accel_misalignment_arcsec"]}
    flags = {"gyro_bias_deg_per_h": d["observable_gyro"], "accel_bias_ug": d["observable_accel"],
             "accel_scale_ppm": d["observable_accel_scale"],
             "accel_misalignment_arcsec": d["observable_accel_misalignment"]}
    sig = {"gyro_bias_deg_per_h": "gyro_bias_sigma_deg_per_h",
           "accel_bias_ug": "accel_bias_sigma_ug", "accel_scale_ppm": "accel_scale_sigma_ppm",
           "accel_misalignment_arcsec": "accel_misalignment_sigma_arcsec"}
    z = []
    for k, tv in truth.items():
        for v, t, s, ok in zip(d[k], tv, d[sig[k]], flags[k], strict=True):
            if ok:
                z.append((v - t) / s)
    return np.asarray(z)


@pytest.fixture(scope="module")
def noisy_three_axis():
    errors = {**BIAS, **ACCEL}
    out = []
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        for seed in range(3):
            log = simulate(THREE_AXIS, seed=seed, **errors, **NOISE)
            out.append(calibrate_systematic(log, model="accel", init="truth"))
    return errors, out


def test_noisy_within_three_sigma_over_seeds(noisy_three_axis):
    errors, ests = noisy_three_axis
    z = np.concatenate([_z_resolved(e, errors, "accel") for e in ests])
    assert z.size >= 3 * 12
    assert np.all(np.abs(z) <= 3.0), np.round(np.sort(np.abs(z))[-5:], 2)


def test_three_axis_resolves_every_scale_factor(noisy_three_axis):
    d = noisy_three_axis[1][0].to_dict()
    assert all(d["observable_accel_scale"]) and all(d["observable_accel_misalignment"])
    for key in ("gyro_scale_ppm", "accel_scale_ppm", "gyro_misalignment_arcsec",
                "accel_misalignment_arcsec", "gyro_scale_sigma_ppm", "accel_scale_sigma_ppm",
                "gyro_misalignment_sigma_arcsec", "accel_misalignment_sigma_arcsec"):
        assert len(d[key]) == (3 if "scale" in key else 6), key
    # the accel model estimates no gyro scale or misalignment: zero, no sigma, not resolved
    assert d["gyro_scale_sigma_ppm"] == [None] * 3 and not any(d["observable_gyro_scale"])
    assert d["state_names"] == list(state_names("accel"))
    json.dumps(d)


def test_two_position_resolves_no_scale_factor():
    errors = {**BIAS, **ACCEL, **GYRO}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        log = simulate(TWO_POSITION, seed=0, **errors, **NOISE)
        for model in ("accel", "full"):
            d = calibrate_systematic(log, model=model, init="truth").to_dict()
            assert not any(d["observable_accel_scale"]), (model, d["sigma_over_prior"])
            assert not any(d["observable_gyro_scale"]), (model, d["sigma_over_prior"])


def test_kf_and_least_squares_agree_on_six_positions():
    """Item 6: the KF's accelerometer scale factors and misalignments against the least-squares
    multi-position method on the same six-position log, within 3 combined sigma (the same data:
    their difference is smaller than either error)."""
    from kfjax.filter.multi_position import calibrate_multi_position

    errors = {**BIAS, **ACCEL}
    log = simulate(SIX_POSITION, seed=4, **errors, **NOISE)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        kf = calibrate_systematic(log, model="accel", init="truth").to_dict()
    ls = calibrate_multi_position(log).to_dict()
    for key, unit in (("accel_scale", "ppm"), ("accel_misalignment", "arcsec")):
        a, b = np.asarray(kf[f"{key}_{unit}"]), np.asarray(ls[f"{key}_{unit}"])
        sa = np.asarray(kf[f"{key}_sigma_{unit}"], float)
        sb = np.asarray(ls[f"{key}_sigma_{unit}"], float)
        ok = np.asarray(kf[f"observable_{key}"])
        assert ok.sum() >= (3 if key == "accel_scale" else 4), (key, kf["sigma_over_prior"])
        comb = np.sqrt(sa**2 + sb**2)
        assert np.all(np.abs(a - b)[ok] <= 3.0 * comb[ok]), (key, a, b, comb)


def test_cli_model_option(tmp_path, capsys, monkeypatch):
    """``--model biases`` is the default and runs the 12-state filter (``calibrate_kf``, as
    without the option: its output unchanged); ``--model accel`` writes the new keys; ``--model``
    with another method is a ConfigError (exit 2)."""
    import kfjax.filter.two_position as tp
    from kfjax.cli import build_parser, main

    log = tmp_path / "six.mcap"
    assert main(["simulate", "multi-position", "--out", str(log), "--set", "scheme=six-position",
                 "--set", "rate_hz=10", "--set", "accel_scale_ppm=200,-100,50"]) == 0
    assert build_parser().parse_args(["calibrate", str(log), "--method", "kf"]).model == "biases"
    calls = []

    def fake_kf(*a, **k):
        calls.append({n: v for n, v in k.items() if n != "noise"})
        from kfjax.core.errors import ConfigError

        raise ConfigError("stop here: the 12-state filter was chosen")

    monkeypatch.setattr(tp, "calibrate_kf", fake_kf)
    for extra in ([], ["--model", "biases"]):
        assert main(["calibrate", str(log), "--method", "kf", *extra]) == 2
    monkeypatch.undo()
    assert len(calls) == 2 and calls[0] == calls[1]
    out = tmp_path / "accel.json"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["calibrate", str(log), "--method", "kf", "--model", "accel", "--json",
                     str(out)]) == 0
    a = json.loads(out.read_text())
    assert a["model"] == "accel" and len(a["accel_misalignment_arcsec"]) == 6
    assert all(a["observable_accel_scale"])
    assert np.allclose(a["accel_scale_ppm"], [200.0, -100.0, 50.0],
                       atol=3 * np.asarray(a["accel_scale_sigma_ppm"]) + 1.0)
    assert "accel scale [" in capsys.readouterr().out
    assert main(["calibrate", str(log), "--method", "two-position-analytic", "--model",
                 "accel"]) == 2
