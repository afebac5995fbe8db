"""Alignment (coarse TRIAD, fine KF), the analytic two-position baseline, and the calibrate / loss /
align commands."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kfjax.cli import main
from kfjax.core.errors import DataError
from kfjax.filter.align import coarse_align_log, fine_align_log
from kfjax.filter.two_position import calibrate_analytic
from kfjax.sim import ImuErrorModel, simulate_paper, simulate_static, simulate_two_position

GB = (0.01, -0.02, 0.03)
AB = (100.0, -50.0, 70.0)


def test_coarse_alignment_exact_on_perfect_imu():
    """pyins' stationary attitude (roll/pitch/heading -5/10/110 deg at 55 N): exact to 1e-9 deg."""
    log = simulate_static(duration_s=60.0, latitude_deg=55.0, longitude_deg=37.0, height_m=150.0,
                          roll_deg=-5.0, pitch_deg=10.0, heading_deg=110.0,
                          errors=ImuErrorModel.none())
    r = coarse_align_log(log)
    np.testing.assert_allclose([r.roll_deg, r.pitch_deg, r.heading_deg], [-5.0, 10.0, 110.0],
                               atol=1e-9)


def test_fine_alignment_within_sigma():
    err = ImuErrorModel(gyro_bias_deg_per_h=GB, accel_bias_ug=(40.0, -30.0, 20.0),
                        arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    log = simulate_static(duration_s=300.0, roll_deg=2.0, pitch_deg=-3.0, heading_deg=250.0,
                          errors=err, seed=4)
    for r in (coarse_align_log(log), fine_align_log(log)):
        d = np.array([r.roll_deg - 2.0, r.pitch_deg + 3.0, r.heading_deg - 250.0])
        s = np.array([r.roll_sigma_deg, r.pitch_sigma_deg, r.heading_sigma_deg])
        assert np.all(np.abs(d) < 3 * s), (r.method, d, s)
        # the sigma is the bias limit: level ~ 1000 micro-g prior / g, heading ~ eps_E / (W cos L)
        assert 0.03 < s[0] < 0.1 and 0.2 < s[2] < 1.5


def test_alignment_too_short():
    log = simulate_static(duration_s=10.0, errors=ImuErrorModel.none())
    with pytest.raises(DataError, match="too short to align"):
        coarse_align_log(log, window_s=0.5)
    with pytest.raises(DataError, match="too short to align"):
        fine_align_log(log, window_s=0.5, kf_rate_hz=10.0)


def _rel(est, true):
    return np.abs(np.asarray(est) - np.asarray(true)) / np.abs(np.asarray(true))


def test_analytic_two_position_noise_free_continuous_log():
    """180 deg about z: x and y separate exactly (1e-9 relative); z comes from |g| and |w_ie|."""
    err = ImuErrorModel(gyro_bias_deg_per_h=GB, accel_bias_ug=AB)
    log = simulate_two_position(errors=err, heading_deg=30.0, roll_deg=1.0, pitch_deg=-2.0)
    e = calibrate_analytic(log)
    np.testing.assert_array_equal(e.separable_gyro, [True, True, False])
    assert np.all(_rel(e.gyro_bias_deg_per_h[:2], GB[:2]) < 1e-9)
    assert np.all(_rel(e.accel_bias_ug[:2], AB[:2]) < 1e-9)
    assert _rel(e.accel_bias_ug[2], AB[2]) < 1e-6


def test_analytic_two_position_separate_logs_flip_about_y():
    """'x axis up, then x axis down' as two logs (roll 90 then -90: a 180 deg turn about y): the x
    and z biases separate to 1e-9; the rotation from metadata or given explicitly."""
    err = ImuErrorModel(gyro_bias_deg_per_h=GB, accel_bias_ug=AB)
    l1 = simulate_static(duration_s=20.0, roll_deg=90.0, errors=err)
    l2 = simulate_static(duration_s=20.0, roll_deg=-90.0, errors=err)
    for rot in (None, [("y", 180.0)]):
        e = calibrate_analytic([l1, l2], rotations=rot)
        np.testing.assert_array_equal(e.separable_accel, [True, False, True])
        assert np.all(_rel(e.gyro_bias_deg_per_h[[0, 2]], np.array(GB)[[0, 2]]) < 1e-9)
        assert np.all(_rel(e.accel_bias_ug[[0, 2]], np.array(AB)[[0, 2]]) < 1e-9)


def test_analytic_no_second_position():
    log = simulate_static(duration_s=20.0, errors=ImuErrorModel.none())
    with pytest.raises(DataError, match="no second position"):
        calibrate_analytic(log)


@pytest.fixture(scope="module")
def files(tmp_path_factory):
    from kfjax.io.load import save_log

    d = tmp_path_factory.mktemp("cal")
    err = ImuErrorModel(gyro_bias_deg_per_h=GB, accel_bias_ug=(40.0, -30.0, 20.0),
                        arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=5.0)
    cal, nav = simulate_paper(0, errors=err, rate_hz=10.0, calibration_duration_s=318.0,
                              navigation_duration_s=600.0)
    save_log(d / "cal.mcap", cal)
    save_log(d / "nav.mcap", nav)
    return d


def test_cli_calibrate_loss_align(files, capsys):
    d = files
    out = d / "kf.json"
    assert main(["calibrate", str(d / "cal.mcap"), "--nav", str(d / "nav.mcap"), "--method",
                 "kf", "--json", str(out), "--plot", str(d / "kf.png")]) == 0
    r = json.loads(out.read_text())
    for k in ("method", "gyro_bias_deg_per_h", "accel_bias_ug", "gyro_bias_sigma_deg_per_h",
              "accel_bias_sigma_ug", "loss_m", "wall_time_s", "truth"):
        assert k in r, k
    assert r["method"] == "kf" and len(r["accel_bias_ug"]) == 3
    est = np.array(r["accel_bias_ug"])
    tru = np.array(r["truth"]["accel_bias_ug"])
    sig = np.array(r["accel_bias_sigma_ug"])
    assert np.all(np.abs(est - tru) < 3 * sig)
    assert (d / "kf.png").stat().st_size > 1000
    # loss_m is F at the estimate: the same number `kfjax loss --x <estimate>` gives
    x = ",".join(repr(v) for v in r["gyro_bias_deg_per_h"] + r["accel_bias_ug"])
    assert main(["loss", str(d / "cal.mcap"), str(d / "nav.mcap"), "--x", x,
                 "--json", str(d / "lx.json")]) == 0
    assert json.loads((d / "lx.json").read_text())["loss_m"] == pytest.approx(r["loss_m"], rel=1e-9)
    assert r["nav_rmse_m"] > 0
    # the calibration JSON is what navigate --biases reads
    assert main(["navigate", str(d / "nav.mcap"), "--biases", str(out), "--json",
                 str(d / "nav.json")]) == 0
    assert json.loads((d / "nav.json").read_text())["horizontal_rmse_m"] > 0
    assert main(["calibrate", str(d / "cal.mcap"), "--method", "two-position-analytic",
                 "--json", str(d / "an.json")]) == 0
    a = json.loads((d / "an.json").read_text())
    assert a["method"] == "two-position-analytic" and "gyro_bias_sigma_deg_per_h" not in a
    assert main(["loss", str(d / "cal.mcap"), str(d / "nav.mcap"), "--x", "0,0,0,0,0,0",
                 "--json", str(d / "l.json")]) == 0
    lo = json.loads((d / "l.json").read_text())
    assert lo["loss_m"] > 0 and len(lo["gradient"]) == 6
    assert main(["align", str(d / "nav.mcap"), "--window-s", "120", "--json",
                 str(d / "a.json")]) == 0
    al = json.loads((d / "a.json").read_text())
    for k in ("roll_deg", "pitch_deg", "heading_deg", "roll_sigma_deg", "heading_sigma_deg"):
        assert k in al
    assert abs(al["heading_deg"] - 360.0 * round(al["heading_deg"] / 360.0)) < 3 * max(
        al["heading_sigma_deg"], 1e-3)
    capsys.readouterr()
    assert main(["calibrate", str(d / "nav.mcap"), "--method", "two-position-analytic"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("kfjax: ") and "no second position" in err and "\n" not in err
    # the KF calibrates one position, with one warning line naming what it cannot resolve
    assert main(["calibrate", str(d / "nav.mcap"), "--method", "kf"]) == 0
    cap = capsys.readouterr()
    warn = [ln for ln in cap.err.splitlines() if "one static position" in ln]
    assert len(warn) == 1 and warn[0].startswith("kfjax: warning: ")
    lines = [ln.strip() for ln in cap.out.splitlines() if ln.strip().startswith(("eps_", "nab_"))]
    assert len(lines) == 6 and any(": not resolved" in ln for ln in lines)
    assert next(ln for ln in lines if ln.startswith("nab_z")).startswith("nab_z: resolved")
