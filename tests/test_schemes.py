"""Rotation schemes: the data, the file format, and the exact simulation of a sequence of turns.

External facts: a perfect static IMU reads ``C_bn^T [0, 0, g]`` (WGS-84 normal gravity); a
rotation about an Earth-fixed (local-level) axis ``a_n`` is the rotation about the body axis
``C_bn^T a_n``; the strapdown mechanisation of a turntable motion returns the attitude and a zero
velocity to the order of its coning/sculling truncation, which shrinks with the sample interval.
"""

from __future__ import annotations

import dataclasses
import json
import math

import jax.numpy as jnp
import numpy as np
import pytest

from kfjax import cli, sim
from kfjax.core.earth import normal_gravity
from kfjax.core.errors import ConfigError
from kfjax.core.rotation import dcm_from_euler, quat_to_dcm, rotvec_from_dcm
from kfjax.core.units import DEG
from kfjax.io.mcap import read_log
from kfjax.nav import strapdown as sd
from kfjax.sim import ImuErrorModel, RotationScheme, RotationStep

NONE = ImuErrorModel.none()
LAT = 45.0


def _c(seg):
    return np.asarray(dcm_from_euler(seg.roll_deg * DEG, seg.pitch_deg * DEG,
                                     seg.heading_deg * DEG))


def _angle(a, b):
    return float(np.linalg.norm(np.asarray(rotvec_from_dcm(a.T @ b))))


def test_the_builtin_schemes():
    assert set(sim.SCHEMES) >= {"turntable-3axis", "nineteen-position", "six-position",
                                "twelve-position", "two-position"}
    faces = {"+x", "-x", "+y", "-y", "+z", "-z"}
    want = {"turntable-3axis": 12, "nineteen-position": 19, "six-position": 6,
            "twelve-position": 12, "two-position": 2}
    for name, n in want.items():
        s = sim.scheme(name)
        assert s.name == name and s.n_positions == n == len(s.steps) + 1 and s.description
        ups = s.up_axes()
        if name != "two-position":
            assert faces <= set(ups), (name, ups)  # every axis up and down
        # the nominal attitudes are rotations, composed exactly
        for c in s.attitudes():
            np.testing.assert_allclose(c @ c.T, np.eye(3), atol=1e-15)
    assert sim.scheme("turntable-3axis").up_axes() == ["+z", "+z", "+y", "+y", "-z", "-z", "-y",
                                                       "-y", "-x", "-x", "+x", "+x"]
    assert sum(u.startswith("~") for u in sim.scheme("twelve-position").up_axes()) == 6
    # PSINS' 19-position scheme: att0 [pitch 0, roll -90, yaw -90] -> roll -90, heading 90;
    # 18 turns of 90 deg in 9 s
    s = sim.scheme("nineteen-position")
    assert s.initial_attitude_deg == (-90.0, 0.0, 90.0)
    assert all(abs(st.angle_deg) == 90 and st.turn_s == 9.0 for st in s.steps)
    assert s.duration_s == 20 + 18 * 29
    with pytest.raises(ConfigError, match="unknown scheme 'bogus'.*turntable-3axis"):
        sim.scheme("bogus")


@pytest.fixture(scope="module")
def turntable_log():
    s = sim.scheme("turntable-3axis").with_times(dwell_s=2.0, initial_dwell_s=2.0)
    return sim.simulate_scheme(s, errors=NONE, rate_hz=50.0, latitude_deg=LAT)


def _navigate(log):
    c0 = _c(log.segments[0])
    init = sd.static_state(jnp.asarray(c0), log.latitude_rad, log.longitude_rad, log.height_m)
    _, h = sd.navigate(jnp.asarray(log.gyro), jnp.asarray(log.accel), log.dt_s, init,
                       config=sd.StrapdownConfig(record_attitude=True, checkpoint=None))
    return np.asarray(h.C_bn), np.asarray(h.vel_enu_m_per_s)


def _check_navigation(log, vel_tol):
    c, v = _navigate(log)
    statics = log.static_segments()
    errs = [_angle(_c(seg), c[int(round(seg.end_s * log.rate_hz)) - 1]) for seg in statics]
    assert max(errs) < 1e-9, errs
    assert np.max(np.abs(v[-1])) < vel_tol
    return max(errs), float(np.max(np.abs(v[-1])))


def test_strapdown_returns_each_nominal_attitude_and_rest(turntable_log):
    # measured at 50 Hz: 1.6e-11 rad, 4.0e-7 m/s (100 Hz: 2.3e-12 rad, 5e-8 m/s; 20 Hz: 2.9e-10
    # rad, 6.4e-6 m/s)
    att, vel = _check_navigation(turntable_log, 1e-6)
    assert att < 1e-10


@pytest.mark.parametrize("name, rate_hz, dwell_s", [("nineteen-position", 100.0, 1.0),
                                                    ("six-position", 200.0, 1.0)])
def test_strapdown_on_other_schemes(name, rate_hz, dwell_s):
    s = sim.scheme(name).with_times(dwell_s=dwell_s, initial_dwell_s=dwell_s)
    log = sim.simulate_scheme(s, errors=NONE, rate_hz=rate_hz, latitude_deg=LAT)
    _check_navigation(log, 1e-6)


def test_hand_held_turn_error_is_the_mechanisation_truncation():
    # six-position's 90 deg turns in 2 s (90 deg/s peak): the velocity error after the sequence
    # falls ~8x per halving of the sample interval (measured 2.4e-5, 3.0e-6, 3.7e-7 m/s at 50, 100,
    # 200 Hz): the two-sample sculling's truncation, not an error of the simulated increments
    s = sim.scheme("six-position").with_times(dwell_s=1.0, initial_dwell_s=1.0)
    errs = []
    for rate in (50.0, 100.0):
        _, v = _navigate(sim.simulate_scheme(s, errors=NONE, rate_hz=rate, latitude_deg=LAT))
        errs.append(np.max(np.abs(v[-1])))
    assert 5.0 < errs[0] / errs[1] < 12.0


def test_segments_statics_and_truth(turntable_log):
    log = turntable_log
    kinds = [s.kind for s in log.segments]
    assert kinds == ["static", "rotation"] * 11 + ["static"]
    assert [s.name for s in log.segments[:3]] == ["position1", "rotation1", "position2"]
    ends = [s.end_s for s in log.segments]
    assert [s.start_s for s in log.segments[1:]] == ends[:-1] and ends[-1] == log.duration_s
    scheme = sim.scheme("turntable-3axis")
    for seg, step in zip(log.segments[1::2], scheme.steps):
        assert (seg.axis, seg.angle_deg) == (step.axis, step.angle_deg)
        assert seg.end_s - seg.start_s == step.turn_s
    g = float(normal_gravity(LAT * DEG, log.height_m))
    w = 7.2921151467e-5 * np.array([0.0, math.cos(LAT * DEG), math.sin(LAT * DEG)])
    for seg, c in zip(log.static_segments(), scheme.attitudes()):
        assert _angle(_c(seg), c) < 1e-14  # the Euler angles rebuild C_bn, y up/down included
        sl = (log.t_s > seg.start_s) & (log.t_s <= seg.end_s + 1e-9)
        dt = log.dt_s
        np.testing.assert_allclose(log.accel[sl], np.broadcast_to(c.T @ [0, 0, g] * dt,
                                   (sl.sum(), 3)), rtol=0, atol=1e-13 * g * dt)
        np.testing.assert_allclose(log.gyro[sl], np.broadcast_to(c.T @ w * dt, (sl.sum(), 3)),
                                   rtol=0, atol=1e-13 * 7.3e-5 * dt)
    # the truth series follows the attitude; the log carries the scheme
    c_truth = np.asarray(quat_to_dcm(log.truth.series_quat_bn))
    k_end = np.searchsorted(log.truth.series_t_s, log.static_segments()[3].end_s - 1e-9)
    assert _angle(c_truth[k_end], scheme.attitudes()[3]) < 1e-14
    assert log.extra["scenario"] == "multi-position"
    assert log.extra["scheme"]["name"] == "turntable-3axis"


def test_euler_at_the_gimbal_lock():
    for c in (np.array([[1.0, 0, 0], [0, 0, -1], [0, 1, 0]]),   # y up (pitch 90)
              np.array([[0.0, 0, 1], [-1, 0, 0], [0, -1, 0]])):  # y down, turned
        r, p, h = sim.euler_deg_from_dcm(c)
        assert abs(abs(p) - 90) < 1e-12
        rebuilt = np.asarray(dcm_from_euler(r * DEG, p * DEG, h * DEG))
        np.testing.assert_allclose(rebuilt, c, atol=1e-15)


def test_nav_axis_turns_are_body_turns():
    # level at heading 0, nav z (Up) = body z; nav x (East) = body x: the same logs
    kw = dict(errors=NONE, rate_hz=10.0, latitude_deg=LAT)
    steps = dict(turn_s=3.0, dwell_s=1.0)
    nav = RotationScheme("n", (0.0, 0.0, 0.0), 1.0, (RotationStep("z", 90.0, "nav", **steps),
                                                     RotationStep("x", 45.0, "nav", **steps)))
    # after the first turn (heading -90, i.e. 270), nav East is body -y
    body = RotationScheme("b", (0.0, 0.0, 0.0), 1.0, (RotationStep("z", 90.0, "body", **steps),
                                                      RotationStep("-y", 45.0, "body", **steps)))
    a, b = sim.simulate_scheme(nav, **kw), sim.simulate_scheme(body, **kw)
    np.testing.assert_allclose(a.gyro, b.gyro, rtol=0, atol=1e-16)
    np.testing.assert_allclose(a.accel, b.accel, rtol=0, atol=1e-15)
    assert a.segments[3].axis == "y" and a.segments[3].angle_deg == -45.0
    assert a.segments[-1].heading_deg == pytest.approx(270.0)


def test_errors_apply_to_scheme_logs():
    m = ImuErrorModel(accel_scale_ppm=(100.0, -200.0, 300.0),
                      accel_misalignment_arcsec=(10, 20, 30, 40, 50, 60), accel_bias_ug=50.0)
    s = sim.scheme("six-position").with_times(dwell_s=1.0, initial_dwell_s=1.0, turn_s=1.0)
    log = sim.simulate_scheme(s, errors=m, rate_hz=10.0, sample_kind="rate")
    g = float(normal_gravity(34.0 * DEG, 480.0))
    k = m.accel_error_matrix
    for seg in log.static_segments():
        i = int(round(seg.end_s * 10)) - 1
        want = (np.eye(3) + k) @ (_c(seg).T @ [0, 0, g]) + m.accel_bias_m_per_s2
        np.testing.assert_allclose(log.accel[i], want, rtol=0, atol=1e-12 * g)
    assert ImuErrorModel.from_dict(log.truth.noise) == m


def test_scheme_file_round_trip_and_defaults(tmp_path):
    s = sim.scheme("nineteen-position")
    p = tmp_path / "s.json"
    p.write_text(json.dumps(s.to_dict()))
    assert sim.load_scheme(p) == s
    p.write_text(json.dumps({"name": "mine", "initial_attitude_deg": [0, 0, 30],
                             "initial_dwell_s": 5, "turn_s": 2, "dwell_s": 3,
                             "steps": [{"axis": "z", "angle_deg": 180},
                                       {"axis": [1, 1, 0], "frame": "nav", "angle_deg": -90,
                                        "turn_s": 4}]}))
    m = sim.load_scheme(p)
    assert m.steps[0] == RotationStep("z", 180.0, "body", 2.0, 3.0)
    assert m.steps[1].turn_s == 4.0 and m.steps[1].dwell_s == 3.0 and m.steps[1].frame == "nav"
    assert m.duration_s == 5 + 5 + 7 and m.n_positions == 3
    log = sim.simulate_scheme(m, errors=NONE, rate_hz=10.0)
    assert isinstance(log.segments[3].axis, list)  # nav [1,1,0] is no body coordinate axis


@pytest.mark.parametrize("patch, needle", [
    ({"steps": [{"axis": "w", "angle_deg": 90}]}, r"steps\[0\]\.axis"),
    ({"steps": [{"axis": "x", "angle_deg": "a"}]}, r"steps\[0\]\.angle_deg"),
    ({"steps": [{"axis": "x", "angle_deg": 90, "frame": "earth"}]}, r"steps\[0\]\.frame"),
    ({"steps": [{"axis": "x", "angle_deg": 90, "turn_s": 0}]}, r"steps\[0\]\.turn_s"),
    ({"steps": [{"axis": "x", "angle_deg": 90, "dwell_s": -1}]}, r"steps\[0\]\.dwell_s"),
    ({"steps": [{"axis": [0, 0, 0], "angle_deg": 90}]}, r"steps\[0\]\.axis"),
    ({"steps": [{"axis": "x", "angle_deg": 90, "speed": 1}]}, r"steps\[0\]: unknown key.*speed"),
    ({"steps": [{"angle_deg": 90}]}, r"steps\[0\]: missing key 'axis'"),
    ({"steps": []}, "steps"),
    ({"initial_attitude_deg": [0, 0]}, "initial_attitude_deg"),
    ({"bogus": 1}, "unknown key.*bogus"),
    ({"name": ""}, "name"),
])
def test_bad_scheme_files_name_the_field(tmp_path, patch, needle):
    d = {"name": "x", "initial_attitude_deg": [0, 0, 0], "initial_dwell_s": 1,
         "steps": [{"axis": "x", "angle_deg": 90}], **patch}
    p = tmp_path / "bad.json"
    p.write_text(json.dumps(d))
    with pytest.raises(ConfigError, match=needle) as exc:
        sim.load_scheme(p)
    assert str(p) in str(exc.value)


def test_bad_files_and_durations(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        sim.load_scheme(tmp_path / "none.json")
    (tmp_path / "t.json").write_text("{not json")
    with pytest.raises(ConfigError, match="not a JSON file"):
        sim.load_scheme(tmp_path / "t.json")
    s = dataclasses.replace(sim.scheme("six-position"), initial_dwell_s=1.0)
    with pytest.raises(ConfigError, match=r"steps\[0\]\.turn_s"):
        sim.simulate_scheme(s.with_times(turn_s=1.05), errors=NONE, rate_hz=10.0)
    with pytest.raises(ConfigError, match="errors"):
        sim.simulate_scheme(s, errors=None, rate_hz=10.0)


def test_cli_multi_position(tmp_path, capsys):
    out = tmp_path / "m.mcap"
    assert cli.main(["simulate", "multi-position", "--out", str(out), "--seed", "2",
                     "--set", "scheme=twelve-position", "--set", "rate_hz=10",
                     "--set", "dwell_s=2", "--set", "initial_dwell_s=3", "--set", "heading_deg=40",
                     "--set", "gyro_scale_ppm=100"]) == 0
    assert "wrote" in capsys.readouterr().out
    log = read_log(out)
    want = sim.scheme("twelve-position").with_times(dwell_s=2.0, initial_dwell_s=3.0)
    want = dataclasses.replace(want, initial_attitude_deg=(0.0, 0.0, 40.0))
    ref = sim.simulate_scheme(want, seed=2, rate_hz=10.0,
                              errors=dataclasses.replace(sim.navigation_grade_error_model(2),
                                                         gyro_scale_ppm=100.0))
    np.testing.assert_array_equal(log.gyro, ref.gyro)
    assert len(log.static_segments()) == 12 and log.extra["scheme"]["name"] == "twelve-position"
    # a scheme file; the default scheme; errors name the key
    f = tmp_path / "s.json"
    f.write_text(json.dumps(sim.scheme("two-position").with_times(dwell_s=2, initial_dwell_s=2,
                                                                  turn_s=2).to_dict()))
    assert cli.main(["simulate", "multi-position", "--out", str(tmp_path / "f.mcap"),
                     "--set", f"scheme_file={f}", "--set", "rate_hz=10"]) == 0
    assert read_log(tmp_path / "f.mcap").n_samples == 60
    capsys.readouterr()
    for args, needle in ((["--set", "scheme=bogus"], "--set scheme: scheme: unknown scheme"),
                         (["--set", f"scheme_file={tmp_path / 'no.json'}"], "scheme_file"),
                         (["--set", "scheme=six-position", "--set", f"scheme_file={f}"],
                          "one of them")):
        rc = cli.main(["simulate", "multi-position", "--out", str(tmp_path / "x.mcap"), *args])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and needle in err[0], err
    with pytest.raises(SystemExit):
        cli.main(["simulate", "--help"])
    text = capsys.readouterr().out
    assert "multi-position" in text and all(n in text for n in sim.SCHEMES)


def test_a_scheme_that_turns_most_of_its_time_loads(tmp_path):
    """A turntable scheme with 2 s dwells and 9 s turns rotates 80 % of the time (median rate
    about 9 deg/s): the gyro unit check reads its static fifth, so the log loads (it was refused
    as 'in deg/h?'), while the same samples labelled in deg/h (x 3600 too large) are refused."""
    from kfjax.io.load import load_log
    from kfjax.io.validate import validate_log

    sch = sim.scheme("turntable-3axis").with_times(dwell_s=2.0, initial_dwell_s=2.0)
    log = sim.simulate_scheme(sch, seed=0, rate_hz=10.0, errors=ImuErrorModel())
    rates = np.linalg.norm(log.rates()[0], axis=1)
    assert np.median(rates) > 0.1  # the old rule's bound (rad/s)
    validate_log(log)
    out = tmp_path / "t.mcap"
    from kfjax.io.mcap import write_log

    write_log(out, log)
    assert load_log(out).n_samples == log.n_samples
    bad = dataclasses.replace(log, gyro=log.gyro * 3600.0)
    from kfjax.core.errors import DataError

    with pytest.raises(DataError, match="implausible"):
        validate_log(bad)
