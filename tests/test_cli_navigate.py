"""End-to-end CLI: simulate -> navigate (JSON, series, plot, biases), the demo, bad input."""

from __future__ import annotations

import json
import os

import numpy as np
import pytest

from kfjax.cli import main
from kfjax.core import earth
from kfjax.core.units import DEG, UG


@pytest.fixture(scope="module")
def bias_only_log(tmp_path_factory):
    d = tmp_path_factory.mktemp("nav")
    path = d / "static.mcap"
    rc = main(["simulate", "static", "--out", str(path), "--set", "duration_s=600",
               "--set", "rate_hz=20", "--set", "latitude_deg=34", "--set", "heading_deg=0",
               "--set", "errors=none", "--set", "accel_bias_ug=0,100,0"])
    assert rc == 0
    return path


def test_navigate_json_series_and_plot(bias_only_log, tmp_path, capsys):
    out, png = tmp_path / "nav.json", tmp_path / "nav.png"
    rc = main(["navigate", str(bias_only_log), "--json", str(out), "--series", "--plot", str(png)])
    assert rc == 0
    res = json.loads(out.read_text())
    for key in ("horizontal_rmse_m", "horizontal_max_m", "final_position_error_m",
                "max_velocity_error_m_per_s", "duration_s", "series"):
        assert key in res
    assert res["duration_s"] == pytest.approx(600.0)
    # A 100 micro-g bias on body y (north at heading 0): after 10 min the north error is
    # R nab / g (1 - cos w_s t) (Schuler), to 1% (Foucault coupling is 0.04% here).
    lat = 34 * DEG
    r_m = float(earth.radii(lat)[0])
    g = float(earth.normal_gravity(lat, 480.0))
    w_s = np.sqrt(g / r_m)
    expected_north = r_m * 100 * UG / g * (1 - np.cos(w_s * 600))
    assert res["final_position_error_m"][1] == pytest.approx(expected_north, rel=1e-2)
    s = res["series"]
    assert len(s["t_s"]) == len(s["east_m"]) == len(s["north_m"])
    assert np.max(np.diff(s["t_s"])) <= 1.0 + 1e-9 and s["t_s"][-1] == pytest.approx(600.0)
    assert png.stat().st_size > 10_000
    # written atomically through a temporary file, yet with the usual permissions (not mkstemp's 0600)
    umask = os.umask(0)
    os.umask(umask)
    assert out.stat().st_mode & 0o777 == 0o666 & ~umask
    assert "horizontal RMSE" in capsys.readouterr().out


def test_navigate_with_biases_file(bias_only_log, tmp_path, capsys):
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"method": "manual", "gyro_bias_deg_per_h": [0, 0, 0],
                               "accel_bias_ug": [0, 100, 0]}))
    out = tmp_path / "nav.json"
    assert main(["navigate", str(bias_only_log), "--biases", str(cal), "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["horizontal_max_m"] < 1e-3  # compensated exactly: an error-free IMU again
    # aligned on the data as they are navigated (compensated): aligning on the raw data would
    # take the 100 micro-g for a 1e-4 rad tilt and drift ~40 m in the 300 s after the window
    assert main(["navigate", str(bias_only_log), "--biases", str(cal), "--init", "fine",
                 "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["nav_start_s"] == pytest.approx(300.0) and res["horizontal_max_m"] < 0.1
    # the file gives no 1-sigma: the fine alignment holds the biases at the wide default prior,
    # and says so (once, naming the components); with the sigma given it is silent
    err = capsys.readouterr().err
    assert err.count("gives no 1-sigma for eps_x, eps_y, eps_z, nab_x, nab_y, nab_z") == 1
    cal.write_text(json.dumps({"method": "manual", "gyro_bias_deg_per_h": [0, 0, 0],
                               "accel_bias_ug": [0, 100, 0],
                               "gyro_bias_sigma_deg_per_h": [0.001] * 3,
                               "accel_bias_sigma_ug": [1.0] * 3}))
    assert main(["navigate", str(bias_only_log), "--biases", str(cal), "--init", "fine",
                 "--json", str(out)]) == 0
    assert "1-sigma" not in capsys.readouterr().err


def test_navigate_bad_biases_file(bias_only_log, tmp_path, capsys):
    cal = tmp_path / "cal.json"
    cal.write_text(json.dumps({"gyro_bias_deg_per_h": [0, 0], "accel_bias_ug": [0, 0, 0]}))
    assert main(["navigate", str(bias_only_log), "--biases", str(cal)]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "gyro_bias_deg_per_h" in err


def test_navigate_missing_file(tmp_path, capsys):
    assert main(["navigate", str(tmp_path / "nope.mcap")]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("kfjax:") and "nope.mcap" in err and "\n" not in err


def test_demo_quick(tmp_path, capsys):
    assert main(["demo", "--quick", "--out", str(tmp_path / "demo")]) == 0
    res = json.loads((tmp_path / "demo" / "demo.json").read_text())
    nav = res["navigation"]
    assert set(nav) >= {"uncompensated (x = 0)", "two-position analytic", "KF estimate",
                        "true biases"}
    # the KF estimate of the observable accelerometer biases is within 3 sigma of the truth
    kf = res["calibration"]["kf"]
    err = np.abs(np.asarray(kf["accel_bias_ug"]) - res["truth"]["accel_bias_ug"])
    assert np.all(err < 3 * np.asarray(kf["accel_bias_sigma_ug"]))
    assert len(res["loss"]["gradient_at_zero"]) == 6 and res["loss"]["F_at_zero_m"] > 0
    # F(0) navigates with its calibration pass's estimate from x = 0 (the paper's single pass with
    # PSINS' 0.01 m/s zero-velocity noise), the KF estimate is calibrate's (one relinearisation,
    # zero-velocity noise 'auto'): two estimates of the same biases from the same log, whose
    # navigation agrees to tens of percent, not exactly (tests/test_one_alignment.py checks the
    # exact identity with the same filter)
    assert res["loss"]["F_at_zero_m"] == pytest.approx(nav["KF estimate"]["horizontal_rmse_m"],
                                                       rel=0.5)
    assert res["calibration"]["kf"]["noise"]["vel_noise_rule"] != "given"
    assert (tmp_path / "demo" / "demo.png").exists()
    assert (tmp_path / "demo" / "calibration.mcap").exists()
    # the optimisers, each judged in sample and on the second navigation log
    opt = res["optimisers"]
    assert set(opt) == {"KF (two-position)", "two-position analytic", "adagrad-fd", "adagrad",
                        "levenberg-marquardt", "map"}
    for row in opt.values():
        assert np.isfinite(row["in_sample_rmse_m"]) and np.isfinite(row["holdout_rmse_m"])
    assert opt["adagrad-fd"]["iterations"] == 20 and opt["adagrad-fd"]["evaluations"]["loss"] == 141
    # F after 20 AdaGrad-FD iterations has come down from F(0), the KF alone's in-sample RMSE
    assert opt["adagrad-fd"]["loss_history_m"][-1] < opt["KF (two-position)"]["in_sample_rmse_m"]
    assert (tmp_path / "demo" / "demo_optimisers.png").exists()


def test_navigate_real_psins_log_defaults_to_fine_alignment(tmp_path):
    # The real laser-gyro log has no truth: navigate aligns (fine, first 300 s) and navigates the
    # rest.  A navigation-grade IMU with ~0.03 deg/h gyros drifts a few km in 25 min; the coarse
    # gyrocompass under the vehicle's vibration is tens of km off (measured 43 km).
    out = tmp_path / "nav.json"
    assert main(["navigate", "psins-lasergyro", "--json", str(out)]) == 0  # shipped, by name
    res = json.loads(out.read_text())
    assert res["init"] == "fine" and res["nav_start_s"] == 300.0
    assert 500.0 < res["horizontal_max_m"] < 5000.0
