"""Trajectory simulator: motion profile -> true trajectory -> inverse strapdown, checked against
kfjax's forward mechanisation and against pyins' sine-velocity case (an independent generator)."""

from __future__ import annotations

import os
import sys

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kfjax.core.rotation import dcm_from_euler_np
from kfjax.io.load import load_log
from kfjax.io.mcap import write_log
from kfjax.nav.strapdown import navigate_jit, static_state
from kfjax.sim import (
    PAPER_TABLE4,
    ImuErrorModel,
    MotionProfile,
    MotionSegment,
    field_profile,
    inverse_strapdown,
    simulate_field,
    trajectory_from_profile,
)

sys.path.insert(0, os.path.dirname(__file__))


def _forward(traj, dth, dv):
    with jax.enable_x64(True):
        s0 = static_state(traj.C_bn(slice(0, 1))[0], traj.lat_rad[0], traj.lon_rad[0],
                          traj.height_m)
        _, hist = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), 1.0 / traj.rate_hz, s0)
        return np.asarray(hist.pos_en_m), np.asarray(hist.vel_enu_m_per_s)


def test_profile_kinematics_and_attitude_convention():
    segs = (MotionSegment(10.0, 1.5, max_speed_m_per_s=12.0), MotionSegment(10.0, 0.0, 9.0),
            MotionSegment(5.0, -1.0, pitch_deg=2.0, roll_deg=-1.0))
    tr = trajectory_from_profile(MotionProfile(segs, static_s=2.0, heading_deg=30.0, rate_hz=50))
    assert tr.n_samples == 27 * 50
    assert np.max(tr.speed_m_per_s) == pytest.approx(12.0)  # the speed limit holds
    assert tr.speed_m_per_s[-1] == pytest.approx(7.0)
    assert np.degrees(tr.heading_rad[-1]) == pytest.approx(30.0 + 90.0)
    k = 100 + 20 * 50 + 120  # in the last segment, after smoothing settled
    c = tr.C_bn(slice(k, k + 1))[0]
    ref = dcm_from_euler_np(tr.roll_rad[k], tr.pitch_rad[k], tr.heading_rad[k])
    np.testing.assert_allclose(c, ref, atol=1e-15)
    fwd = c @ np.array([0.0, 1.0, 0.0])  # body y (forward) along the velocity
    v = tr.vel_enu_m_per_s[k]
    np.testing.assert_allclose(fwd[:2] / np.linalg.norm(fwd[:2]), v[:2] / np.linalg.norm(v[:2]),
                               atol=1e-12)
    assert np.degrees(tr.pitch_rad[k]) > 1.0  # the held pitch offset, smoothed in


@pytest.mark.parametrize("name", ["field-straight", "field-turns"])
def test_field_scenarios_match_table4_and_invert_exactly(name):
    """Inverse then forward strapdown, error-free, returns the reference: bound 1e-2 m asked,
    measured ~1e-7 m (8 h field-long: 2e-6 m, benchmarks/bench_field.py)."""
    static_s, drive_s, dist_m, vmax = PAPER_TABLE4[name]
    prof = field_profile(name)
    tr = trajectory_from_profile(prof)
    assert prof.static_s == static_s
    assert sum(s.duration_s for s in prof.segments) == pytest.approx(drive_s, abs=1e-9)
    assert tr.distance_m() == pytest.approx(dist_m, rel=1e-3)
    assert np.max(tr.speed_m_per_s) == pytest.approx(vmax, rel=1e-9)
    assert np.all(tr.speed_m_per_s[: tr.n_static + 1] == 0.0)
    dth, dv = inverse_strapdown(tr)
    pos, vel = _forward(tr, dth, dv)
    err = np.abs(pos - tr.offset_en_m()[1:]).max()
    assert err < 1e-4, err
    assert np.abs(vel - tr.vel_enu_m_per_s[1:]).max() < 1e-8
    if name == "field-turns":  # the turns and the sharp turn are there
        turn = np.degrees(np.abs(np.diff(tr.heading_rad))) * tr.rate_hz
        assert turn.max() == pytest.approx(25.0) and np.sum(turn > 5.0) > 40 * tr.rate_hz


def test_coning_sculling_terms_matter_in_the_inverse():
    """Navigating the same increments without coning/sculling leaves a visible error: the inverse
    really contains those terms (so the test above can fail)."""
    from kfjax.nav.strapdown import StrapdownConfig

    prof = MotionProfile((MotionSegment(20.0, 1.0), MotionSegment(40.0, 0.0, 12.0,
                                                                  roll_deg=3.0)), static_s=1.0)
    tr = trajectory_from_profile(prof)
    dth, dv = inverse_strapdown(tr)
    with jax.enable_x64(True):
        s0 = static_state(tr.C_bn(slice(0, 1))[0], tr.lat_rad[0], tr.lon_rad[0], tr.height_m)
        _, h = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), 0.01, s0, None, None,
                            StrapdownConfig(coning_sculling=False))
    err = np.abs(np.asarray(h.pos_en_m) - tr.offset_en_m()[1:]).max()
    assert err > 1e-3, err


def test_reference_truth_round_trips_through_mcap(tmp_path):
    log = simulate_field("field-straight", errors=ImuErrorModel.none(), scale=0.3)
    p = tmp_path / "f.mcap"
    write_log(p, log)
    back = load_log(p)
    np.testing.assert_array_equal(back.truth.series_position_llh, log.truth.series_position_llh)
    np.testing.assert_array_equal(back.truth.series_vel_enu_m_per_s,
                                  log.truth.series_vel_enu_m_per_s)
    np.testing.assert_array_equal(back.gyro, log.gyro)
    assert back.extra["scenario"] == "field-straight"
    assert log.truth.series_position_llh.shape == (log.n_samples // 10, 3)


@pytest.mark.parametrize("sensor_type, bound_m", [("increment", 0.01), ("rate", 0.5)])
def test_pyins_sine_velocity_case(sensor_type, bound_m):
    """pyins' own case (1 h at 100 Hz in benchmarks/bench_field.py: 0.088 m increments, 6.1 m
    rates; pyins' thresholds 0.1 m / 10 m).  Here 600 s, bounds from the measured 0.0009 m /
    0.068 m with margin."""
    import _pyins_sine  # pyins is a test dependency (the dev extra): no skip

    r = _pyins_sine.run(600.0, sensor_type)
    assert max(r["max_east_m"], r["max_north_m"]) < bound_m, r
    assert max(r["max_ve_m_per_s"], r["max_vn_m_per_s"]) < bound_m / 10, r
