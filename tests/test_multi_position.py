"""Multi-position analytic calibration (kfjax.filter.multi_position, ``calibrate --method
multi-position``).

External facts: imucal's published Ferraris calibration of its annotated session
(tests/snapshots/example_cal.json, MIT, mad-lab-fau/imucal) and a simulated six-position log
(kfjax's simulator) with a known bias, scale and cross-axis matrix applied.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from conftest import SNAPSHOTS

import kfjax
from kfjax import DataError, cli
from kfjax.core.units import DEG_PER_H, DEG_PER_S
from kfjax.datasets import (
    IMUCAL_ANNOTATED_ACCEL_COUNTS_PER_M_S2 as ACC_COUNTS,
)
from kfjax.datasets import (
    IMUCAL_ANNOTATED_GYRO_COUNTS_PER_DEG_S as GYR_COUNTS,
)
from kfjax.filter.multi_position import calibrate_multi_position

IMUCAL = json.loads((SNAPSHOTS / "example_cal.json").read_text())


@pytest.fixture(scope="module")
def annotated():
    return kfjax.datasets.imucal_ferraris(session="annotated")


def test_imucal_annotated_matches_published_calibration(annotated):
    # imucal's Ferraris solver uses g = 9.81 and works in raw counts; the shipped log is the raw
    # counts divided by the nominal scales, so counts = SI value x nominal scale.
    res = calibrate_multi_position(annotated, gravity_m_per_s2=9.81)
    assert [p.name for p in res.poses] == ["x_p", "x_a", "y_p", "y_a", "z_p", "z_a"]
    b_counts = res.accel_bias_m_per_s2 * ACC_COUNTS
    b_ref = np.array(IMUCAL["b_a"])
    print("accel bias (counts):", b_counts, "imucal b_a:", b_ref)
    np.testing.assert_allclose(b_counts, b_ref, rtol=0.01)  # the criterion, each axis
    # scale factors against K_a's diagonal: the per-axis scale is K_a R_a's diagonal (R_a's
    # diagonal is 0.9997-0.9999); the row norms of the full matrix are K_a itself
    K_a = np.diag(IMUCAL["K_a"])
    np.testing.assert_allclose(res.accel_scale_factor * ACC_COUNTS, K_a, rtol=1e-3)
    np.testing.assert_allclose(np.linalg.norm(res.accel_matrix, axis=1) * ACC_COUNTS, K_a,
                               rtol=1e-9)
    # imucal's R_a = K_a^-1 (K_a R_a): the normalised rows of the matrix
    R_a = res.accel_matrix / np.linalg.norm(res.accel_matrix, axis=1)[:, None]
    np.testing.assert_allclose(R_a, IMUCAL["R_a"], atol=1e-9)
    # gyro bias: imucal ignores the Earth rate; kfjax removes its vertical part (no headings)
    assert res.earth_rate_rule == "vertical"
    bg_counts = (res.gyro_bias_rad_per_s + res.earth_rate_removed_rad_per_s) / DEG_PER_S
    np.testing.assert_allclose(bg_counts * GYR_COUNTS, IMUCAL["b_g"], rtol=1e-3)
    # gyro scale from the three -360 deg turns, against K_g (imucal also removes the gyro's
    # g-sensitivity K_ga, which kfjax neglects: 1e-4 relative here)
    K_g = np.diag(IMUCAL["K_g"]) * np.abs(np.diag(IMUCAL["R_g"]))
    np.testing.assert_allclose(res.gyro_scale_factor * abs(GYR_COUNTS), K_g, rtol=5e-3)
    assert res.rotations == ("x_rot", "y_rot", "z_rot")


def test_imucal_annotated_plain_least_squares_would_miss():
    # Why the bias comes from each axis' near-vertical poses: the whole model's least squares
    # with the nominal attitudes taken as exact is 7-31 % off imucal's b_a on this session
    # (hand-placed poses are tilted; a horizontal axis sees g times the tilt).
    log = kfjax.datasets.imucal_ferraris(session="annotated")
    poses = [s for s in log.static_segments()]
    res = calibrate_multi_position(log, gravity_m_per_s2=9.81)
    X = np.array([np.r_[9.81 * p.up_body, 1.0] for p in res.poses])
    Y = np.array([p.accel_mean_m_per_s2 for p in res.poses])
    sol, *_ = np.linalg.lstsq(X, Y, rcond=None)
    rel = np.abs(sol[3] * ACC_COUNTS / np.array(IMUCAL["b_a"]) - 1.0)
    assert len(poses) == 6 and np.all(rel > 0.05)


def test_imucal_example_session():
    log = kfjax.datasets.imucal_ferraris()
    res = calibrate_multi_position(log)
    d = res.to_dict()
    # PROVENANCE.md's parse check: gyro bias about [-0.60, -0.37, 0.06] deg/s; turns of about
    # -372, -355, -359 deg, i.e. gyro scales ~1.03, 0.99, 1.00 after the bias is removed
    np.testing.assert_allclose(d["gyro_bias_deg_per_s"], [-0.60, -0.37, 0.06], atol=0.01)
    assert np.all(np.abs(np.array(d["gyro_scale_factor"]) - 1.0) < 0.05)
    # the MEMS sensor's large biases (about +-0.5 m/s^2) load and are estimated
    assert np.all(np.abs(res.accel_bias_m_per_s2) > 0.3)
    assert np.all(np.abs(res.accel_scale_factor - 1.0) < 0.05)
    assert d["accel_residual_rms_m_per_s2"] < 0.1


# six poses of the simulated IMU: each body axis up, then down (kfjax's Euler convention)
POSES = {"x_p": (-90.0, 0.0), "x_a": (90.0, 0.0), "y_p": (0.0, 90.0), "y_a": (0.0, -90.0),
         "z_p": (0.0, 0.0), "z_a": (180.0, 0.0)}
K_TRUE = np.array([[1.002, 3e-4, -5e-4], [-2e-4, 0.9985, 8e-4], [6e-4, -1e-4, 1.0011]])
B_TRUE = np.array([0.02, -0.035, 0.05])  # m/s^2
BG_TRUE_DEG_H = np.array([30.0, -45.0, 20.0])
VRW_UG, ARW = 100.0, 0.1  # micro-g/sqrt(Hz), deg/sqrt(h)
RATE, SECONDS = 100.0, 20.0


def _six_position_logs(heading_deg=37.0, seed=0):
    errors = kfjax.ImuErrorModel(gyro_bias_deg_per_h=tuple(BG_TRUE_DEG_H), arw_deg_per_sqrt_h=ARW,
                                 vrw_ug_per_sqrt_hz=VRW_UG)
    logs = []
    for k, (name, (roll, pitch)) in enumerate(POSES.items()):
        lg = kfjax.simulate_static(duration_s=SECONDS, rate_hz=RATE, roll_deg=roll,
                                   pitch_deg=pitch, heading_deg=heading_deg, errors=errors,
                                   seed=seed * 10 + k, sample_kind="rate")
        seg = dataclasses.replace(lg.segments[0], name=name)
        logs.append(dataclasses.replace(lg, accel=lg.accel @ K_TRUE.T + B_TRUE, segments=(seg,)))
    return logs


def test_simulated_six_positions_recover_bias_scale_and_matrix():
    logs = _six_position_logs()
    res = calibrate_multi_position(logs)
    n = int(RATE * SECONDS)
    sig_f = VRW_UG * 1e-6 * kfjax.units.G0_M_PER_S2 * math.sqrt(RATE)  # per sample, m/s^2
    g = res.gravity_m_per_s2
    sig_b = sig_f / math.sqrt(2 * n)  # two poses per axis
    sig_k = sig_f / (g * math.sqrt(2 * n))
    err_b = res.accel_bias_m_per_s2 - B_TRUE
    print("bias error / sigma:", err_b / sig_b)
    assert np.all(np.abs(err_b) < 4 * sig_b)
    assert np.all(np.abs(res.accel_scale_factor - np.diag(K_TRUE)) < 4 * sig_k)
    assert np.all(np.abs(res.accel_matrix - K_TRUE) < 4 * sig_k)
    # known heading: the full Earth rate is removed and the gyro bias comes back within noise
    assert res.earth_rate_rule == "full" and res.earth_rate_left_rad_per_s == 0.0
    sig_g = ARW / 60.0 * math.sqrt(RATE) / math.sqrt(6 * n)  # deg/s, all static samples
    err_g = res.gyro_bias_deg_per_h - BG_TRUE_DEG_H
    assert np.all(np.abs(err_g) < 4 * sig_g * 3600.0)
    # the noise is really there: the estimate is not exact
    assert np.max(np.abs(err_b)) > 0.05 * sig_b


def test_simulated_unknown_heading_leaves_horizontal_earth_rate_in_bias():
    logs = _six_position_logs(heading_deg=37.0, seed=1)
    blind = [dataclasses.replace(lg, segments=(dataclasses.replace(lg.segments[0],
                                                                   heading_deg=None),))
             for lg in logs]
    full = calibrate_multi_position(logs)
    vert = calibrate_multi_position(blind)
    assert vert.earth_rate_rule == "vertical"
    W, lat = kfjax.earth.OMEGA_IE_RAD_PER_S, logs[0].latitude_rad
    assert vert.earth_rate_left_rad_per_s == pytest.approx(W * math.cos(lat))
    # accelerometer results do not depend on the heading
    np.testing.assert_array_equal(vert.accel_bias_m_per_s2, full.accel_bias_m_per_s2)
    # the difference is the mean horizontal Earth rate over the poses, exactly
    C = [kfjax.rotation.dcm_from_euler_np(math.radians(r), math.radians(p), math.radians(37.0))
         for r, p in POSES.values()]
    w_n_h = np.array([0.0, W * math.cos(lat), 0.0])
    horiz = np.mean([c.T @ w_n_h for c in C], axis=0)
    np.testing.assert_allclose(vert.gyro_bias_rad_per_s - full.gyro_bias_rad_per_s, horiz,
                               atol=1e-15)
    assert np.max(np.abs(horiz)) / DEG_PER_H > 1.0  # deg/h: the rule matters for good gyros


def test_too_few_poses_and_unseparable_axes():
    logs = _six_position_logs()
    with pytest.raises(DataError, match="at least 6"):
        calibrate_multi_position(logs[:5])
    # six poses, but z never points down: z's bias and scale are not separable
    z_up_twice = logs[:5] + [logs[4]]
    with pytest.raises(DataError, match="axis z is never near vertical both up and down"):
        calibrate_multi_position(z_up_twice)


def test_cli_calibrate_multi_position(tmp_path, capsys):
    out = tmp_path / "mp.json"
    assert cli.main(["calibrate", "imucal-ferraris-annotated", "--method", "multi-position",
                           "--json", str(out)]) == 0
    line = capsys.readouterr().out
    assert "multi-position" in line
    d = json.loads(out.read_text())
    assert d["method"] == "multi-position" and len(d["poses"]) == 6
    assert d["earth_rate"]["rule"] == "vertical"
    # CLI uses local normal gravity (49.58 N: 9.8097 m/s^2), not imucal's 9.81: the bias is the
    # same, the scale differs by the gravity ratio
    lib = calibrate_multi_position(kfjax.datasets.imucal_ferraris(session="annotated"))
    np.testing.assert_allclose(d["accel_bias_m_per_s2"], lib.accel_bias_m_per_s2, rtol=1e-12)
    np.testing.assert_allclose(d["accel_scale_factor"], lib.accel_scale_factor, rtol=1e-12)
    assert cli.main(["calibrate", "imucal-ferraris", "--method", "multi-position", "--nav",
                     "psins-lasergyro"]) == 2
    assert "--nav do not apply" in capsys.readouterr().err
    # navigate --biases reads these keys
    assert len(d["gyro_bias_deg_per_h"]) == 3 and len(d["accel_bias_ug"]) == 3
