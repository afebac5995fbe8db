"""Static-segment detection, attitudes, the white-noise estimate and ``kfjax inspect`` (NumPy
data with known attitudes and noise; no JAX compilation)."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from kfjax.cli import main
from kfjax.core.errors import ConfigError, DataError
from kfjax.core.units import DEG, DEG_PER_SQRT_H, UG_PER_SQRT_HZ
from kfjax.io.data import ImuLog, Segment, Truth
from kfjax.io.load import save_log
from kfjax.noise.static_detect import detect_static_segments, white_noise_estimate

W_IE = 7.2921151467e-5  # rad/s
LAT = 34.0 * DEG
G = 9.7966


def _c_bn(roll_deg, pitch_deg, heading_deg):
    """C_bn = Rz(-heading) Rx(pitch) Ry(roll) (ENU/RFU), written out independently."""
    r, p, h = np.radians([roll_deg, pitch_deg, heading_deg])
    rz = np.array([[np.cos(h), np.sin(h), 0], [-np.sin(h), np.cos(h), 0], [0, 0, 1]])
    rx = np.array([[1, 0, 0], [0, np.cos(p), -np.sin(p)], [0, np.sin(p), np.cos(p)]])
    ry = np.array([[np.cos(r), 0, np.sin(r)], [0, 1, 0], [-np.sin(r), 0, np.cos(r)]])
    return rz @ rx @ ry


def _static_part(att, n, rng, gyro_sigma, accel_sigma, gyro_bias=(0.0, 0.0, 0.0)):
    c = _c_bn(*att)
    w = c.T @ np.array([0.0, W_IE * math.cos(LAT), W_IE * math.sin(LAT)]) + np.asarray(gyro_bias)
    f = c.T @ np.array([0.0, 0.0, G])
    return (w + gyro_sigma * rng.standard_normal((n, 3)),
            f + accel_sigma * rng.standard_normal((n, 3)))


def two_position_log(rate_hz=100.0, static_s=40.0, turn_s=10.0, att1=(0.5, -1.0, 30.0),
                     att2=(5.0, -3.0, 300.0), gyro_sigma=1e-6, accel_sigma=1e-3,
                     gyro_bias=(0.0, 0.0, 0.0), seed=0, source="two.mcap"):
    """Static, a 10 s turn (9 deg/s about z plus a tilt), static again; rate samples, RFU."""
    rng = np.random.default_rng(seed)
    ns, nt = int(static_s * rate_hz), int(turn_s * rate_hz)
    g1, a1 = _static_part(att1, ns, rng, gyro_sigma, accel_sigma, gyro_bias)
    g2, a2 = _static_part(att2, ns, rng, gyro_sigma, accel_sigma, gyro_bias)
    s = np.linspace(0.0, 1.0, nt)[:, None]
    gt = g1[:1] + np.array([0.02, -0.01, 9.0 * DEG]) + gyro_sigma * rng.standard_normal((nt, 3))
    at = (1 - s) * a1[:1] + s * a2[:1] + accel_sigma * rng.standard_normal((nt, 3))
    gyro = np.concatenate([g1, gt, g2])
    accel = np.concatenate([a1, at, a2])
    n = gyro.shape[0]
    t = np.arange(1, n + 1) / rate_hz
    return ImuLog(t_s=t, gyro=gyro, accel=accel, kind="rate", rate_hz=rate_hz, latitude_rad=LAT,
                  longitude_rad=108.9 * DEG, height_m=380.0, source=source)


def test_two_static_positions_found_with_their_attitudes():
    log = two_position_log()
    segs = detect_static_segments(log)
    assert len(segs) == 2
    s1, s2 = segs
    # whole 1 s windows, the edge window next to the turn dropped
    assert s1.start_s == pytest.approx(0.0) and 38.0 <= s1.end_s <= 40.0
    assert 50.0 <= s2.start_s <= 52.0 and s2.end_s == pytest.approx(90.0)
    for seg, (roll, pitch, heading) in ((s1, (0.5, -1.0, 30.0)), (s2, (5.0, -3.0, 300.0))):
        assert seg.roll_deg == pytest.approx(roll, abs=0.01)
        assert seg.pitch_deg == pytest.approx(pitch, abs=0.01)
        assert seg.heading_deg == pytest.approx(heading, abs=0.2)
        assert 0 < seg.heading_sigma_deg < 0.2
        assert "Earth rate" in seg.heading_note


def test_heading_not_usable_with_a_mems_bias():
    log = two_position_log(gyro_sigma=5e-4, accel_sigma=5e-3, gyro_bias=(0.012, -0.006, 0.001))
    segs = detect_static_segments(log)
    assert len(segs) == 2
    for seg in segs:
        assert seg.heading_deg is None and seg.heading_sigma_deg is None
        assert "not usable" in seg.heading_note and "x Earth rate" in seg.heading_note
        assert math.isfinite(seg.roll_deg) and math.isfinite(seg.pitch_deg)


def test_min_length_and_noise_free_data():
    log = two_position_log(gyro_sigma=0.0, accel_sigma=0.0)
    assert len(detect_static_segments(log)) == 2
    assert detect_static_segments(log, min_length_s=45.0) == []


def test_white_noise_estimate_recovers_known_white_noise():
    arw, vrw = 0.05, 50.0  # deg/sqrt(h), ug/sqrt(Hz)
    rate = 100.0
    gs = arw * DEG_PER_SQRT_H * math.sqrt(rate)  # per-sample sigma, rad/s
    as_ = vrw * UG_PER_SQRT_HZ * math.sqrt(rate)  # m/s^2
    log = two_position_log(rate_hz=rate, static_s=200.0, gyro_sigma=gs, accel_sigma=as_)
    est = white_noise_estimate(log)
    assert set(est) >= {"arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz", "rate_hz", "n_samples",
                        "segments_used"}
    assert est["rate_hz"] == rate and len(est["segments_used"]) == 2
    assert np.allclose(est["arw_deg_per_sqrt_h"], arw, rtol=0.03)
    assert np.allclose(est["vrw_ug_per_sqrt_hz"], vrw, rtol=0.03)
    # white noise: the same density after decimation to 10 Hz (the KF's view)
    e10 = white_noise_estimate(log, rate_hz=10.0)
    assert e10["rate_hz"] == 10.0 and e10["decimation"] == 10
    assert e10["n_samples"] == pytest.approx(est["n_samples"] / 10, rel=0.01)
    assert np.allclose(e10["arw_deg_per_sqrt_h"], arw, rtol=0.1)
    assert np.allclose(e10["vrw_ug_per_sqrt_hz"], vrw, rtol=0.1)
    # given segments (pairs or Segment objects) are used as they are
    e = white_noise_estimate(log, [(0.0, 100.0), Segment("b", "static", 120.0, 200.0)])
    assert e["segments_used"] == [[0.0, 100.0], [120.0, 200.0]]


def test_quantisation_falls_off_after_decimation():
    """Dithered-RLG-like angle quantisation: increments of a quantised cumulative angle.  Its
    rate noise falls as 1/tau, so the 10 Hz density is ~1/sqrt(10) of the native one."""
    rate = 100.0
    log = two_position_log(rate_hz=rate, static_s=200.0, gyro_sigma=1e-7)
    dt = 1.0 / rate
    q = 2e-6  # rad, angle quantum (the white noise is much smaller)
    rng = np.random.default_rng(1)
    theta = np.cumsum(log.gyro * dt, axis=0) + rng.uniform(0, q, size=3)
    qtheta = np.floor(theta / q) * q
    dq = np.diff(np.concatenate([np.zeros((1, 3)), qtheta]), axis=0)
    dq[0] = log.gyro[0] * dt
    inc = dataclasses.replace(log, kind="increment", gyro=dq, accel=log.accel * dt)
    native = white_noise_estimate(inc)
    at10 = white_noise_estimate(inc, rate_hz=10.0)
    expected = q / math.sqrt(6) / dt * math.sqrt(dt) / DEG_PER_SQRT_H
    assert np.allclose(native["arw_deg_per_sqrt_h"], expected, rtol=0.15)
    ratio = np.asarray(at10["arw_deg_per_sqrt_h"]) / np.asarray(native["arw_deg_per_sqrt_h"])
    assert np.all(ratio < 0.45) and np.all(ratio > 0.2), ratio


def test_white_noise_estimate_errors():
    log = two_position_log()
    with pytest.raises(ConfigError, match="above the log's rate"):
        white_noise_estimate(log, rate_hz=1000.0)
    with pytest.raises(DataError, match="no static stretch"):
        white_noise_estimate(log, [(0.0, 0.02)])


def test_inspect_cli_table_and_json(tmp_path, capsys):
    log = two_position_log(rate_hz=64.05, static_s=30.0)
    rng = np.random.default_rng(2)
    log = dataclasses.replace(
        log, t_s=log.t_s + 1e-4 * log.dt_s * rng.standard_normal(log.n_samples),
        segments=(Segment("up", "static", 0.0, 30.0, 0.5, -1.0, 30.0),),
        truth=Truth(np.array([1e-7, 0, 0]), np.zeros(3), {"arw_deg_per_sqrt_h": 1e-3},
                    (0.5, -1.0, 30.0)))
    path = tmp_path / "jitter.mcap"
    save_log(path, log)
    out_json = tmp_path / "rep.json"
    assert main(["inspect", str(path), "--json", str(out_json)]) == 0
    out, err = capsys.readouterr()
    assert err == ""
    for needle in ("channel     /imu", "nominal 64.05 Hz", "static      2 segment(s)",
                   "heading 30.0", "heading 299.9", "ARW", "VRW", "at 10 Hz", "truth",
                   "segment     up static"):
        assert needle in out, needle
    rep = json.loads(out_json.read_text())
    assert rep["samples"] == log.n_samples and rep["kind"] == "rate"
    assert rep["channels"][0]["topic"] == "/imu"
    assert rep["channels"][0]["messages"] == -(-log.n_samples // 1000)
    assert rep["rate"]["nominal_hz"] == 64.05
    assert abs(rep["rate"]["relative_difference"]) < 1e-6
    assert 5e-5 < rep["rate"]["interval_jitter_rel"] < 3e-4
    assert rep["gaps"]["over_1_5_periods"] == 0
    assert [round(s["heading_deg"]) for s in rep["static_segments"]] == [30, 300]
    wn = rep["white_noise"]
    assert wn["native"]["rate_hz"] == 64.05
    assert wn["at_10_hz"]["rate_hz"] == pytest.approx(64.05 / 6)  # nearest whole decimation
    assert len(wn["native"]["arw_deg_per_sqrt_h"]) == 3
    assert rep["metadata"]["truth"]["gyro_bias_deg_per_h"][0] == pytest.approx(
        1e-7 / (DEG / 3600.0))
    assert rep["units"]["gyro_resolves_earth_rate"] is True


def test_inspect_refuses_bad_data(tmp_path, capsys):
    log = two_position_log()
    g = log.gyro.copy()
    g[100, 0] = np.nan
    path = tmp_path / "nan.mcap"
    save_log(path, dataclasses.replace(log, gyro=g))
    assert main(["inspect", str(path), "--json", str(tmp_path / "r.json")]) == 2
    out, err = capsys.readouterr()
    assert out == "" and err.startswith("kfjax: ") and "NaN" in err
    assert not (tmp_path / "r.json").exists()
