"""Closing the loop (issue 4): an Allan fit configures the simulator and the KF's Q."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kfjax._commands._calib_common import kalman_noise_for
from kfjax.cli import main
from kfjax.core.units import DEG_PER_SQRT_H, UG_PER_SQRT_HZ
from kfjax.io.load import save_log
from kfjax.sim import ImuErrorModel, simulate_static, simulate_two_position


@pytest.fixture(scope="module")
def fit_json(tmp_path_factory):
    d = tmp_path_factory.mktemp("loop")
    err = ImuErrorModel(arw_deg_per_sqrt_h=0.003, vrw_ug_per_sqrt_hz=20.0)
    log = simulate_static(duration_s=2000.0, rate_hz=10.0, errors=err, seed=4)
    save_log(d / "static.mcap", log)
    assert main(["allan", str(d / "static.mcap"), "--json", str(d / "fit.json")]) == 0
    return d, d / "fit.json"


def test_fit_sets_the_kf_process_noise(fit_json):
    _, path = fit_json
    fit = json.loads(path.read_text())["fit"]
    noise = kalman_noise_for(None, fit_path=str(path))
    arw = np.sqrt(np.mean(np.square(fit["arw_deg_per_sqrt_h"])))
    vrw = np.sqrt(np.mean(np.square(fit["vrw_ug_per_sqrt_hz"])))
    assert float(noise.arw) == pytest.approx(arw * DEG_PER_SQRT_H, rel=1e-12)
    assert float(noise.vrw) == pytest.approx(vrw * UG_PER_SQRT_HZ, rel=1e-12)
    # and the fit recovered what was simulated (to 10%)
    assert arw == pytest.approx(0.003, rel=0.1)
    assert vrw == pytest.approx(20.0, rel=0.1)


def test_calibrate_and_simulate_take_the_fit(fit_json):
    d, path = fit_json
    cal = simulate_two_position(rate_hz=10.0, errors=ImuErrorModel(
        gyro_bias_deg_per_h=(0.01, 0.0, 0.0), accel_bias_ug=(50.0, -30.0, 0.0),
        arw_deg_per_sqrt_h=0.003, vrw_ug_per_sqrt_hz=20.0), seed=1)
    save_log(d / "cal.mcap", cal)
    out = d / "kf.json"
    assert main(["calibrate", str(d / "cal.mcap"), "--method", "kf", "--noise", str(path),
                 "--json", str(out)]) == 0
    r = json.loads(out.read_text())
    est = np.asarray(r["accel_bias_ug"])
    tru = np.asarray(r["truth"]["accel_bias_ug"])
    sig = np.asarray(r["accel_bias_sigma_ug"])
    assert np.all(np.abs(est - tru) < 4 * sig)
    twin = d / "twin.mcap"
    assert main(["simulate", "static", "--out", str(twin), "--noise", str(path),
                 "--set", "duration_s=100", "--set", "rate_hz=10"]) == 0
    assert twin.exists()
