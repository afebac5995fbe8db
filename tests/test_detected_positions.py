"""A two-position log without segment metadata (what a user's own logger records): its two
positions and the turn between them are found in the data, and the calibrations run on it as on
the same log with its metadata."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from kfjax.core.errors import DataError, KfjaxWarning
from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.two_position import calibrate_analytic, calibrate_kf
from kfjax.noise.static_detect import nominal_rotation, with_detected_segments
from kfjax.sim import ImuErrorModel, simulate_paper, simulate_static

TRUE_X = np.array([0.01, -0.02, 0.03, 50.0, -40.0, 30.0])


@pytest.fixture(scope="module")
def logs():
    """The paper's two-position log shortened (100 s, 18 s turn, 100 s) at 50 Hz; noise-free
    (biases only) and with the paper IMU's noise; each also bare (no segments, no truth)."""
    err = ImuErrorModel(gyro_bias_deg_per_h=tuple(TRUE_X[:3]), accel_bias_ug=tuple(TRUE_X[3:]))
    out = {}
    for name, kw in (("clean", {"errors": err}), ("noisy", {})):
        cal, _ = simulate_paper(4, rate_hz=50.0, static1_s=100.0, static2_s=100.0,
                                navigation_duration_s=10.0, **kw)
        out[name] = (cal, dataclasses.replace(cal, segments=(), truth=None, source="bare.mcap"))
    return out


def test_positions_and_turn_found_in_the_data(logs):
    cal, bare = logs["clean"]
    found, msg = with_detected_segments(bare)
    statics = [s for s in found.segments if s.kind == "static"]
    turns = [s for s in found.segments if s.kind == "rotation"]
    meta = [s for s in cal.segments if s.kind == "static"]
    assert len(statics) == 2 and len(turns) == 1
    assert turns[0].axis == "z" and turns[0].angle_deg == pytest.approx(180.0)
    for s, m in zip(statics, meta):  # inside the true static stretches, most of each
        assert m.start_s - 1e-9 <= s.start_s < s.end_s <= m.end_s + 1e-9
        assert s.end_s - s.start_s > 0.9 * (m.end_s - m.start_s)
    assert "bare.mcap" in msg and "2 found in the data" in msg and "180 deg about z" in msg
    assert with_detected_segments(cal) == (cal, None)  # metadata present: unchanged


def test_nominal_rotation_snaps_to_body_axes():
    from kfjax.filter.cal_data import _relative_rotation

    S, err = nominal_rotation(_relative_rotation("y", 180.0) @ _relative_rotation([1, 1, 0], 3.0))
    np.testing.assert_allclose(S, _relative_rotation("y", 180.0), atol=1e-12)
    assert err == pytest.approx(3.0, rel=1e-9)
    _, err = nominal_rotation(_relative_rotation("x", 45.0))
    assert err == pytest.approx(45.0, rel=1e-9)


def test_analytic_on_a_bare_log_equals_the_metadata_one(logs):
    cal, bare = logs["clean"]
    ref = calibrate_analytic(cal)
    with pytest.warns(KfjaxWarning, match="found in the data"):
        got = calibrate_analytic(bare)
    np.testing.assert_allclose(got.x_scaled, ref.x_scaled, rtol=1e-6, atol=1e-6)
    np.testing.assert_array_equal(got.separable_gyro, ref.separable_gyro)


def test_kf_on_a_bare_log_agrees_with_the_metadata_one(logs):
    """The noisy log: the KF on the bare copy is within a hundredth of a sigma of the KF on the log
    with its segments (same data; the detected stretches are a little shorter) and finds the
    true observable biases within 3 sigma."""
    cal, bare = logs["noisy"]
    with_meta = dataclasses.replace(cal, truth=None)
    ref = calibrate_kf(with_meta, init="fine")
    with pytest.warns(KfjaxWarning, match="found in the data"):
        got = calibrate_kf(bare, init="fine")
    sig = np.concatenate([ref.gyro_bias_sigma_deg_per_h, ref.accel_bias_sigma_ug])
    obs = np.concatenate([ref.observable_gyro, ref.observable_accel])
    assert obs.sum() >= 4
    assert np.all(np.abs(got.x_scaled - ref.x_scaled)[obs] < 0.01 * sig[obs])
    truth = np.concatenate([np.asarray(cal.truth.gyro_bias_rad_per_s) / DEG_PER_H,
                            np.asarray(cal.truth.accel_bias_m_per_s2) / UG])
    assert np.all(np.abs(got.x_scaled - truth)[obs] < 3 * sig[obs])


def test_one_static_log_calibrates_as_one_position():
    """A static log without segment metadata: the data show one static stretch; the KF
    calibrates it as one position and warns, naming what one position cannot resolve; the
    analytic method, which needs two, refuses."""
    one = simulate_static(duration_s=60.0, errors=ImuErrorModel.none())
    bare = dataclasses.replace(one, segments=())
    with pytest.warns(KfjaxWarning, match="one static position.*not resolved: eps_x"):
        calibrate_kf(bare)
    with pytest.raises(DataError, match="no second position.*fewer than two static"):
        calibrate_analytic(bare)
