"""Scale factors and misalignments: the simulator applies ``y = (I + K) x + b + noise``
(kfjax.core.sensor_errors) to the true increments, keeps the model in its truth, and a six-bias
model's log is unchanged.

External facts: WGS-84 Earth rate 7.2921151467e-5 rad/s and normal gravity (a perfect static IMU
reads ``C_bn^T [0, W cos L, W sin L]`` and ``C_bn^T [0, 0, g]``), 1 arcsec = pi / 648000 rad.
"""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

from kfjax import cli
from kfjax.core.earth import normal_gravity
from kfjax.core.errors import ConfigError
from kfjax.core.rotation import dcm_from_euler
from kfjax.core.units import DEG
from kfjax.io.mcap import read_log, write_log
from kfjax.sim import ImuErrorModel, paper_error_model, simulate_static, simulate_two_position
from kfjax.sim import _error_model as em

OMEGA_IE = 7.2921151467e-5  # WGS-84, rad/s
ARCSEC = math.pi / 648000.0
SCALE_G = (300.0, -150.0, 80.0)  # ppm
SCALE_A = (-200.0, 120.0, 500.0)
MIS_G = (20.0, -15.0, 10.0, 30.0, -25.0, 5.0)  # arcsec, xy xz yx yz zx zy
MIS_A = (-40.0, 12.0, 8.0, -6.0, 60.0, -30.0)
SENSOR = ImuErrorModel(gyro_scale_ppm=SCALE_G, accel_scale_ppm=SCALE_A,
                       gyro_misalignment_arcsec=MIS_G, accel_misalignment_arcsec=MIS_A)


def _k(scale, mis):
    """K = diag(s) + M from first principles (ppm, arcsec; the documented order)."""
    k = np.diag(np.asarray(scale) * 1e-6)
    for (i, j), v in zip(((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1)), mis):
        k[i, j] = v * ARCSEC
    return k


@pytest.mark.parametrize("kind", ["increment", "rate"])
@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (-5.0, 10.0, 110.0), (180.0, 0.0, 30.0),
                                 (0.0, 90.0, 0.0), (90.0, 0.0, 250.0), (35.0, -60.0, 10.0)])
def test_noise_free_static_reads_the_scaled_misaligned_truth(rpy, kind):
    lat, h = 55.0, 150.0
    log = simulate_static(duration_s=2.0, rate_hz=10.0, latitude_deg=lat, longitude_deg=37.0,
                          height_m=h, roll_deg=rpy[0], pitch_deg=rpy[1], heading_deg=rpy[2],
                          errors=SENSOR, sample_kind=kind)
    c = np.asarray(dcm_from_euler(*(np.asarray(rpy) * DEG)))
    g = float(normal_gravity(lat * DEG, h))
    f_b = c.T @ [0.0, 0.0, g]
    w_b = c.T @ [0.0, OMEGA_IE * math.cos(lat * DEG), OMEGA_IE * math.sin(lat * DEG)]
    scale = 1.0 if kind == "rate" else log.dt_s
    want_a = (np.eye(3) + _k(SCALE_A, MIS_A)) @ f_b * scale
    want_g = (np.eye(3) + _k(SCALE_G, MIS_G)) @ w_b * scale
    np.testing.assert_allclose(log.accel, np.broadcast_to(want_a, log.accel.shape), rtol=0,
                               atol=1e-12 * g * scale)
    np.testing.assert_allclose(log.gyro, np.broadcast_to(want_g, log.gyro.shape), rtol=0,
                               atol=1e-12 * OMEGA_IE * scale)
    # and the error is visible: it is not the error-free reading
    assert np.max(np.abs(log.accel[0] - f_b * scale)) > 1e-5 * g * scale


def test_error_matrices_follow_the_convention():
    np.testing.assert_array_equal(SENSOR.gyro_error_matrix, _k(SCALE_G, MIS_G))
    np.testing.assert_array_equal(SENSOR.accel_error_matrix, _k(SCALE_A, MIS_A))
    one = ImuErrorModel(gyro_scale_ppm=100.0)
    np.testing.assert_allclose(one.gyro_error_matrix, np.eye(3) * 1e-4, rtol=1e-15, atol=0)
    assert one.has_scale_or_misalignment and not ImuErrorModel().has_scale_or_misalignment
    assert ImuErrorModel(accel_misalignment_arcsec=0).accel_misalignment_arcsec == (0.0,) * 6
    for bad in ((1.0, 2.0, 3.0), 5.0, "abc", (0, 0, 0, 0, 0, math.nan)):
        with pytest.raises(ConfigError, match="gyro_misalignment_arcsec"):
            ImuErrorModel(gyro_misalignment_arcsec=bad)
    with pytest.raises(ConfigError, match="accel_scale_ppm"):
        ImuErrorModel(accel_scale_ppm=(1.0, 2.0))


def test_scale_and_misalignment_come_before_bias_and_noise():
    # the same seed with and without K: the difference is exactly K times the true increments
    base = paper_error_model(2)
    with_k = dataclasses.replace(base, gyro_scale_ppm=SCALE_G, accel_misalignment_arcsec=MIS_A)
    kw = dict(static1_s=2.0, rotation_s=2.0, static2_s=2.0, rotation_axis="y", rate_hz=20.0,
              heading_deg=40.0, seed=5)
    a = simulate_two_position(errors=base, **kw)
    b = simulate_two_position(errors=with_k, **kw)
    ideal = simulate_two_position(errors=ImuErrorModel.none(), **kw)
    np.testing.assert_allclose(b.gyro - a.gyro, ideal.gyro @ _k(SCALE_G, (0,) * 6).T, rtol=0,
                               atol=1e-16)  # rounding of increments up to 0.16 rad
    np.testing.assert_allclose(b.accel - a.accel, ideal.accel @ _k((0,) * 3, MIS_A).T, rtol=0,
                               atol=1e-15)


def test_zero_defaults_leave_the_log_bit_for_bit(monkeypatch):
    # a six-bias model never enters the new code path (so its samples are what they were before
    # scale factors existed: checked once against the previous commit, see the report) ...
    def boom(*a, **k):
        raise AssertionError("apply_errors called for a zero K")

    monkeypatch.setattr(em, "apply_errors", boom)
    m = paper_error_model(3)
    kw = dict(static1_s=2.0, rotation_s=2.0, static2_s=2.0, rotation_axis="x", rate_hz=20.0, seed=1)
    a = simulate_two_position(errors=m, **kw)
    # ... and zeros given explicitly, in any form, are the same model and the same log
    z = dataclasses.replace(m, gyro_scale_ppm=(0.0, 0.0, 0.0), accel_scale_ppm=0,
                            gyro_misalignment_arcsec=(0,) * 6, accel_misalignment_arcsec=0.0)
    assert not z.has_scale_or_misalignment
    b = simulate_two_position(errors=z, **kw)
    for x, y in ((a.gyro, b.gyro), (a.accel, b.accel)):
        assert np.array_equal(x.view(np.uint64), y.view(np.uint64))
    # the noise-free rate log of a zero model is the exact rate (not increments / dt)
    r = simulate_static(duration_s=1.0, rate_hz=10.0, errors=ImuErrorModel(), sample_kind="rate")
    g = float(normal_gravity(34.0 * DEG, 480.0))
    assert np.all(r.accel[:, 2] == g)


def test_truth_round_trips_through_mcap_and_old_files_read_as_before(tmp_path):
    m = dataclasses.replace(paper_error_model(1), accel_scale_ppm=SCALE_A,
                            gyro_misalignment_arcsec=MIS_G)
    log = simulate_static(duration_s=1.0, rate_hz=10.0, errors=m, seed=1)
    assert log.truth.noise["accel_scale_ppm"] == list(SCALE_A)
    assert log.truth.noise["gyro_misalignment_arcsec"] == list(MIS_G)
    write_log(tmp_path / "k.mcap", log)
    back = read_log(tmp_path / "k.mcap")
    assert back.truth.noise == log.truth.noise
    assert ImuErrorModel.from_dict(back.truth.noise) == m
    np.testing.assert_array_equal(ImuErrorModel.from_dict(back.truth.noise).accel_error_matrix,
                                  m.accel_error_matrix)
    # an old file: its truth has none of the four keys; it reads as a zero-K model
    new_keys = ("gyro_scale_ppm", "accel_scale_ppm", "gyro_misalignment_arcsec",
                "accel_misalignment_arcsec")
    m0 = paper_error_model(1)
    log0 = simulate_static(duration_s=1.0, rate_hz=10.0, errors=m0, seed=1)
    old_noise = {k: v for k, v in log0.truth.noise.items() if k not in new_keys}
    old = dataclasses.replace(log0, truth=dataclasses.replace(log0.truth, noise=old_noise))
    write_log(tmp_path / "old.mcap", old)
    back0 = read_log(tmp_path / "old.mcap")
    assert back0.truth.noise == old_noise
    assert ImuErrorModel.from_dict(back0.truth.noise) == m0
    np.testing.assert_array_equal(back0.gyro, log0.gyro)
    np.testing.assert_array_equal(back0.accel, log0.accel)
    assert json.loads(json.dumps(m.to_dict())) == m.to_dict()


def test_cli_set_keys(tmp_path, capsys):
    out = tmp_path / "s.mcap"
    rc = cli.main(["simulate", "two-position", "--out", str(out), "--set", "errors=none",
                   "--set", "rate_hz=10", "--set", "static1_s=2", "--set", "rotation_s=2",
                   "--set", "static2_s=2", "--set", "gyro_scale_ppm=300,-150,80",
                   "--set", "accel_scale_ppm=50",
                   "--set", "gyro_misalignment_arcsec=20,-15,10,30,-25,5",
                   "--set", "accel_misalignment_arcsec=-40,12,8,-6,60,-30"])
    assert rc == 0
    capsys.readouterr()
    log = read_log(out)
    m = ImuErrorModel.from_dict(log.truth.noise)
    assert m == ImuErrorModel(gyro_scale_ppm=SCALE_G, accel_scale_ppm=50.0,
                              gyro_misalignment_arcsec=MIS_G, accel_misalignment_arcsec=MIS_A)
    ref = simulate_two_position(static1_s=2, rotation_s=2, static2_s=2, rate_hz=10, errors=m)
    np.testing.assert_array_equal(log.gyro, ref.gyro)
    for bad, needle in (("gyro_misalignment_arcsec=1,2,3", "gyro_misalignment_arcsec"),
                        ("accel_scale_ppm=1,2", "accel_scale_ppm")):
        rc = cli.main(["simulate", "static", "--out", str(tmp_path / "x.mcap"), "--set", bad])
        err = capsys.readouterr().err.strip().splitlines()
        assert rc == 2 and len(err) == 1 and needle in err[0]
    with pytest.raises(SystemExit):
        cli.main(["simulate", "--help"])
    text = capsys.readouterr().out
    assert "gyro_misalignment_arcsec" in text and "(ppm)" in text and "(arcsec)" in text
