"""Scale-factor and misalignment compensation in ``navigate --biases``: the result keys, the
resolved flags, and the exact inverse ``x = (I + K)^{-1} (y - b dt)`` on the increments.

External fact: the sensor model ``y = (I + K) x + b`` (kfjax.core.sensor_errors) is linear, so
its exact inverse applied to a log simulated with it gives back the error-free increments, and
navigating those gives the error-free navigation.
"""

from __future__ import annotations

import dataclasses
import json

import numpy as np
import pytest

from kfjax import cli, sim
from kfjax.core.errors import FormatError
from kfjax.filter.navigation import BiasCompensation, navigate_log
from kfjax.io.mcap import write_log
from kfjax.sim import ImuErrorModel

GYRO_B, ACCEL_B = (0.01, -0.02, 0.015), (50.0, -80.0, 30.0)
SENSOR = dict(gyro_scale_ppm=(300.0, -200.0, 150.0), accel_scale_ppm=(-250.0, 400.0, 100.0),
              gyro_misalignment_arcsec=(20.0, -15.0, 10.0, 30.0, -25.0, 5.0),
              accel_misalignment_arcsec=(-40.0, 12.0, 8.0, -6.0, 60.0, -30.0))
NAMES = ("gyro_scale_ppm", "accel_scale_ppm", "gyro_misalignment_arcsec",
         "accel_misalignment_arcsec")


@pytest.fixture(scope="module")
def logs():
    s = sim.scheme("turntable-3axis").with_times(dwell_s=2.0, initial_dwell_s=2.0)
    kw = dict(rate_hz=20.0, latitude_deg=40.0)
    biased = ImuErrorModel(gyro_bias_deg_per_h=GYRO_B, accel_bias_ug=ACCEL_B)
    return {"clean": sim.simulate_scheme(s, errors=ImuErrorModel.none(), **kw),
            "biased": sim.simulate_scheme(s, errors=biased, **kw),
            "sensor": sim.simulate_scheme(s, errors=dataclasses.replace(biased, **SENSOR), **kw)}


def _result(path, **extra):
    d = {"gyro_bias_deg_per_h": list(GYRO_B), "accel_bias_ug": list(ACCEL_B),
         **{k: list(v) for k, v in SENSOR.items()}, **extra}
    path.write_text(json.dumps(d))
    return path


def test_true_compensation_gives_the_error_free_navigation(logs, tmp_path):
    comp = BiasCompensation.from_json_file(_result(tmp_path / "r.json"))
    assert comp.withheld == () and comp.has_scale_or_misalignment
    assert comp.accel_misalignment_arcsec == SENSOR["accel_misalignment_arcsec"]
    ref, _ = navigate_log(logs["clean"], init="truth")
    comp_h, comp_s = navigate_log(logs["sensor"], init="truth", biases=comp)
    bias_only = BiasCompensation(GYRO_B, ACCEL_B)
    raw_h, raw_s = navigate_log(logs["sensor"], init="truth", biases=bias_only)
    # noise-free: the compensated navigation is the error-free one (measured 8.7e-12 m)
    dp = np.max(np.abs(np.asarray(comp_h.pos_en_m) - np.asarray(ref.pos_en_m)))
    dvel = np.max(np.abs(np.asarray(comp_h.vel_enu_m_per_s) - np.asarray(ref.vel_enu_m_per_s)))
    assert dp < 1e-9 and dvel < 1e-9, (dp, dvel)
    # without the scale/misalignment compensation it drifts far more: measured 120 m against
    # 6.1e-4 m (the 20 Hz mechanisation's own error) after the 186 s sequence
    assert raw_s.horizontal_max_m > 1e3 * max(comp_s.horizontal_max_m, 1e-6)
    assert raw_s.horizontal_max_m > 1.0


def test_the_increments_are_inverted_exactly(logs):
    comp = BiasCompensation(GYRO_B, ACCEL_B, **SENSOR)
    dth, dv, bg, ba = comp.compensated_increments(logs["sensor"])
    clean = logs["clean"]
    np.testing.assert_allclose(dth, clean.gyro, rtol=0, atol=1e-16)
    np.testing.assert_allclose(dv, clean.accel, rtol=0, atol=1e-15)
    assert not np.any(bg) and not np.any(ba)


def test_old_result_files_navigate_bit_for_bit(logs, tmp_path):
    p = tmp_path / "old.json"
    p.write_text(json.dumps({"gyro_bias_deg_per_h": list(GYRO_B), "accel_bias_ug": list(ACCEL_B),
                             "observable_accel": [True, True, False]}))
    comp = BiasCompensation.from_json_file(p)
    assert not comp.has_scale_or_misalignment and comp.sensor_error_sigma == {}
    assert comp == BiasCompensation(GYRO_B, (50.0, -80.0, 0.0), ("nab_z: not resolved",))
    log = logs["biased"]
    dth, dv, bg, ba = comp.compensated_increments(log)
    assert dth is log.gyro and dv is log.accel  # the same arrays: the bias goes to navigate
    np.testing.assert_array_equal(bg, comp.si()[0])
    # the navigation of the file and of the plain BiasCompensation (the code before K existed)
    a, _ = navigate_log(log, init="truth", biases=comp)
    b, _ = navigate_log(log, init="truth", biases=BiasCompensation(GYRO_B, (50.0, -80.0, 0.0)))
    for x, y in ((a.pos_en_m, b.pos_en_m), (a.vel_enu_m_per_s, b.vel_enu_m_per_s)):
        x, y = np.asarray(x), np.asarray(y)
        assert np.array_equal(x.view(np.uint64), y.view(np.uint64))


def test_unresolved_components_are_withheld(tmp_path):
    flags = {"observable_gyro_scale": [True, False, True],
             "observable_accel_misalignment": [True, True, False, True, True, True],
             "gyro_scale_sigma_ppm": [5.0, 900.0, 4.0],
             "accel_misalignment_sigma_arcsec": [1, 2, 3, 4, 5, 6]}
    p = _result(tmp_path / "f.json", **flags)
    data = json.loads(p.read_text())
    data["accel_scale_ppm"][2] = None  # not estimated (a model without it)
    p.write_text(json.dumps(data))
    comp = BiasCompensation.from_json_file(p)
    assert comp.gyro_scale_ppm == (300.0, 0.0, 150.0)
    assert comp.accel_scale_ppm == (-250.0, 400.0, 0.0)
    assert comp.accel_misalignment_arcsec[2] == 0.0 and comp.accel_misalignment_arcsec[0] == -40
    assert set(comp.withheld) == {"gyro_scale_y: not resolved", "accel_scale_z: no value",
                                  "accel_mis_yx: not resolved"}
    assert comp.sensor_error_sigma["gyro_scale_sigma_ppm"] == (5.0, None, 4.0)
    # --apply-all applies the flagged ones (not the missing value)
    every = BiasCompensation.from_json_file(p, apply_all=True)
    assert every.gyro_scale_ppm == SENSOR["gyro_scale_ppm"]
    assert every.withheld == ("accel_scale_z: no value",)
    # a diverged run applies nothing; an optimiser's uninformed names are withheld
    p2 = _result(tmp_path / "d.json", consistency={"verdict": "diverged"})
    assert not BiasCompensation.from_json_file(p2).has_scale_or_misalignment
    p3 = _result(tmp_path / "u.json", uninformed=["gyro_mis_zx"])
    c3 = BiasCompensation.from_json_file(p3)
    assert c3.gyro_misalignment_arcsec[4] == 0.0 and c3.withheld == (
        "gyro_mis_zx: not informed by the optimiser's F",)


@pytest.mark.parametrize("key, value", [("gyro_scale_ppm", [1, 2]),
                                        ("accel_misalignment_arcsec", [1, 2, 3]),
                                        ("gyro_misalignment_arcsec", "abc"),
                                        ("accel_scale_ppm", [1, True, 2])])
def test_malformed_keys(tmp_path, key, value):
    p = _result(tmp_path / "m.json")
    d = json.loads(p.read_text())
    d[key] = value
    p.write_text(json.dumps(d))
    with pytest.raises(FormatError, match=key):
        BiasCompensation.from_json_file(p)


def test_cli_navigate_applies_them(tmp_path, capsys):
    # a static tilted log (the loader's unit check reads the median rate: a log turning more than
    # half of the time, as the short-dwell fixture, is refused as "in deg/s?")
    m = ImuErrorModel(gyro_bias_deg_per_h=GYRO_B, accel_bias_ug=ACCEL_B, **SENSOR)
    log = sim.simulate_static(duration_s=60.0, rate_hz=10.0, roll_deg=20.0, pitch_deg=-35.0,
                              heading_deg=50.0, errors=m)
    write_log(tmp_path / "s.mcap", log)
    res = _result(tmp_path / "r.json")
    out = tmp_path / "n.json"
    assert cli.main(["navigate", str(tmp_path / "s.mcap"), "--biases", str(res), "--init",
                     "truth", "--json", str(out)]) == 0
    assert "scale factors and misalignments compensated" in capsys.readouterr().out
    d = json.loads(out.read_text())
    assert d["biases"]["gyro_scale_ppm"] == list(SENSOR["gyro_scale_ppm"])
    assert d["horizontal_max_m"] < 1e-3
