"""Navigation against a reference on simulated field drives: the CLI keys, compensated biases vs
a noise-only run, and the uncompensated growth of the paper's Table 2 (short-term propagation)."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kfjax.cli import main
from kfjax.core.earth import normal_gravity
from kfjax.core.rotation import dcm_from_euler_np
from kfjax.core.units import DEG, DEG_PER_H, UG
from kfjax.filter.navigation import BiasCompensation, navigate_log
from kfjax.nav.reference import reference_errors, reference_from_log
from kfjax.sim import ImuErrorModel, paper_error_model, simulate_field

KEYS = ("rms_velocity_error_m_per_s", "max_velocity_error_m_per_s", "rms_position_error_m",
        "max_position_error_m")


def _nav(log, biases=None, init="truth"):
    hist, summary = navigate_log(log, init=init, biases=biases)
    return reference_errors(log, hist, summary.nav_start_s, reference_from_log(log))


def test_cli_navigate_reference_keys_and_plot(tmp_path, capsys):
    log = tmp_path / "turns.mcap"
    assert main(["simulate", "field-turns", "--out", str(log), "--seed", "2",
                 "--set", "scale=0.3", "--set", "rate_hz=20"]) == 0
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    assert main(["navigate", str(log), "--reference", "truth", "--init", "coarse",
                 "--align-s", "60", "--json", str(out), "--plot", str(png)]) == 0
    r = json.loads(out.read_text())
    for k in KEYS:
        assert len(r[k]) == 2 and all(np.isfinite(r[k])), (k, r[k])
        if k.startswith("max"):  # signed max: at least as large as the RMS
            assert all(abs(m) >= s for m, s in zip(r[k], r["rms" + k[3:]]))
    assert r["nav_start_s"] == 60.0 and r["reference"] == "truth"
    assert png.stat().st_size > 10_000
    # a separate REF.mcap (here the same file) gives the same numbers
    out2 = tmp_path / "r2.json"
    assert main(["navigate", str(log), "--reference", str(log), "--init", "coarse",
                 "--align-s", "60", "--json", str(out2)]) == 0
    assert json.loads(out2.read_text())["rms_position_error_m"] == r["rms_position_error_m"]
    # a static log has no reference trajectory: one-line error, exit 2
    st = tmp_path / "s.mcap"
    assert main(["simulate", "static", "--out", str(st), "--set", "duration_s=20"]) == 0
    capsys.readouterr()
    assert main(["navigate", str(st), "--reference", "truth"]) == 2
    assert "no reference trajectory" in capsys.readouterr().err


def test_compensated_true_biases_equal_noise_only_run():
    """Same seed, same noise draw: the log with biases, compensated by the true biases, navigates
    like the noise-only log uncompensated (to rounding of b dt)."""
    full = paper_error_model(5)
    noise_only = full.with_biases(gyro_bias_deg_per_h=0.0, accel_bias_ug=0.0)
    kw = dict(seed=5, scale=0.3, rate_hz=50.0)
    log_b = simulate_field("field-straight", errors=full, **kw)
    log_n = simulate_field("field-straight", errors=noise_only, **kw)
    comp = BiasCompensation(tuple(full.gyro_bias_rad_per_s / DEG_PER_H),
                            tuple(full.accel_bias_m_per_s2 / UG))
    r_b = _nav(log_b, comp)
    r_n = _nav(log_n)
    r_0 = _nav(log_b)  # uncompensated: far worse
    for k in KEYS:
        np.testing.assert_allclose(r_b[k], r_n[k], rtol=1e-6, atol=1e-7)
    assert max(r_0["rms_position_error_m"]) > 20 * max(r_n["rms_position_error_m"])


def test_uncompensated_growth_follows_table2():
    """Bias-only IMU on the straight drive (constant heading), true initial attitude: position error
    after t (t << Schuler period) = the paper's Table 2 with the biases in the n frame,
    dp_E = nab_E t^2/2 + eps_N g t^3/6, dp_N = nab_N t^2/2 - eps_E g t^3/6."""
    gb = np.array([0.03, -0.02, 0.01])  # deg/h
    ab = np.array([80.0, -60.0, 40.0])  # micro-g
    errors = ImuErrorModel.none().with_biases(gyro_bias_deg_per_h=tuple(gb),
                                              accel_bias_ug=tuple(ab))
    log = simulate_field("field-straight", errors=errors, scale=0.5, rate_hz=50.0)
    res = _nav(log)
    s = res["series"]
    c = dcm_from_euler_np(0.0, 0.0, log.truth.initial_roll_pitch_heading_deg[2] * DEG)
    nab = c @ (ab * UG)
    eps = c @ (gb * DEG_PER_H)
    g = float(normal_gravity(log.latitude_rad, log.height_m))
    for frac in (0.5, 1.0):
        k = int(frac * (s["t_s"].size - 1))
        t = s["t_s"][k]
        terms_e = (nab[0] * t**2 / 2, eps[1] * g * t**3 / 6)
        terms_n = (nab[1] * t**2 / 2, -eps[0] * g * t**3 / 6)
        for got, terms in ((s["dp_e"][k], terms_e), (s["dp_n"][k], terms_n)):
            tol = 0.06 * sum(abs(x) for x in terms)  # Schuler/Earth-rate terms: ~3 % at 475 s
            assert got == pytest.approx(sum(terms), abs=tol), (t, got, terms)
    assert abs(s["dp_e"][-1]) + abs(s["dp_n"][-1]) > 50.0
