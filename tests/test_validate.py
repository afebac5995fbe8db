"""validate_log: every bad-input case gives a one-line, specific error."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from helpers import noisy_static_log

from kfjax.core.errors import DataError, FormatError
from kfjax.core.units import DEG, DEG_PER_S, G0_M_PER_S2
from kfjax.io.data import Segment
from kfjax.io.validate import validate_log

W_IE = 7.2921151467e-5  # WGS-84 Earth rate, rad/s
LAT_DEG = 34.0
G_LOCAL = 9.7966  # about normal gravity at 34 N (only the order of magnitude matters here)


def static_log(n=30_000, rate_hz=100.0, kind="rate", att=(1.0, -2.0, 30.0), gyro_noise=1e-6,
               accel_noise=1e-3, seed=0, source="static.mcap"):
    """A static IMU: C_bn^T [0, W cos L, W sin L] and C_bn^T [0, 0, g] plus white noise."""
    return noisy_static_log(n, rate_hz, kind=kind, att_deg=att, gyro_noise=gyro_noise,
                            accel_noise=accel_noise, seed=seed, source=source, lat_deg=LAT_DEG,
                            g=G_LOCAL)


def _raises(exc, log, *needles):
    with pytest.raises(exc) as info:
        validate_log(log)
    msg = str(info.value)
    assert "\n" not in msg
    for needle in needles:
        assert needle in msg, (needle, msg)
    return msg


def test_good_static_logs_pass():
    for kind in ("rate", "increment"):
        log = static_log(kind=kind)
        assert validate_log(log) is log


def test_noise_free_constant_log_passes():
    # every sample identical (a noise-free simulation): not "saturated", not wrong units
    log = static_log(gyro_noise=0.0, accel_noise=0.0)
    assert validate_log(log) is log


def test_integer_arrays_become_float64():
    log = static_log(n=500)
    log = dataclasses.replace(log, t_s=np.arange(1, 501, dtype=np.int64), rate_hz=1.0)
    out = validate_log(log)
    assert out.t_s.dtype == np.float64


def test_nan_and_inf_name_channel_sample_and_time():
    log = static_log()
    g = log.gyro.copy()
    g[1234, 1] = np.nan
    _raises(DataError, dataclasses.replace(log, gyro=g), "static.mcap", "gyro sample 1234",
            "t=12.35 s", "NaN")
    a = log.accel.copy()
    a[77, 2] = np.inf
    _raises(DataError, dataclasses.replace(log, accel=a), "accel sample 77", "Inf")
    t = log.t_s.copy()
    t[5] = np.nan
    _raises(DataError, dataclasses.replace(log, t_s=t), "time sample 5", "NaN")


def test_time_backwards_duplicate_and_gap():
    log = static_log()
    t = log.t_s.copy()
    t[500], t[501] = t[501], t[500]
    _raises(DataError, dataclasses.replace(log, t_s=t), "time goes backwards at sample 501",
            "t=5.01 s")
    t = log.t_s.copy()
    t[900] = t[899]
    _raises(DataError, dataclasses.replace(log, t_s=t), "duplicate time stamp at sample 900")
    keep = np.ones(log.n_samples, bool)
    keep[2000:2003] = False  # three samples missing: a 4-period gap
    gapped = dataclasses.replace(log, t_s=log.t_s[keep], gyro=log.gyro[keep],
                                 accel=log.accel[keep])
    _raises(DataError, gapped, "gap of 0.04 s", "before sample 2000")


def test_rate_inconsistent_with_time_stamps():
    log = static_log()
    _raises(DataError, dataclasses.replace(log, rate_hz=98.0), "disagrees with the stated rate",
            "98 Hz", "100 Hz")


def test_accel_in_g():
    log = static_log()
    _raises(DataError, dataclasses.replace(log, accel=log.accel / G0_M_PER_S2), "accel",
            "in g?", "--accel-unit g")


def test_rate_increment_mixups():
    log = static_log()
    dt = log.dt_s
    as_rates = dataclasses.replace(log, gyro=log.gyro * dt, accel=log.accel * dt)
    _raises(DataError, as_rates, "increments", "labelled as rates", "--kind")
    as_incr = dataclasses.replace(log, kind="increment")
    _raises(DataError, as_incr, "labelled as increments", "--kind")


def test_gyro_in_deg_per_s_navigation_grade():
    # deg/s numbers labelled rad/s: 57.3 x Earth rate, pointing like Earth rate
    log = static_log()
    msg = _raises(DataError, dataclasses.replace(log, gyro=log.gyro / DEG_PER_S), "gyro",
                  "in deg/s?", "--gyro-unit deg/s")
    assert "57" in msg
    # the same for increment data (per-second values are compared)
    inc = static_log(kind="increment")
    _raises(DataError, dataclasses.replace(inc, gyro=inc.gyro / DEG), "in deg/s?")


def test_gyro_in_deg_per_s_mems():
    # MEMS gyro with a 0.7 deg/s bias (imucal example) in deg/s labelled rad/s: > 0.1 rad/s
    log = static_log(gyro_noise=0.05)
    bias_deg_s = np.array([-0.60, -0.37, 0.06])
    _raises(DataError, dataclasses.replace(log, gyro=log.gyro / DEG + bias_deg_s), "in deg/s?",
            "implausible")


def test_mems_bias_like_earth_rate_in_one_pose_passes_on_a_multi_pose_log():
    # Six poses (x, y, z up and down). The body-fixed gyro bias is 57 x Earth rate and, in the
    # first pose, points like Earth rate against gravity: one pose alone reads as deg/s labelled
    # rad/s, but across poses its angle to gravity changes, which Earth rate's never does.
    poses = [(0.0, 0.0, 30.0), (180.0, 0.0, 30.0), (90.0, 0.0, 30.0), (-90.0, 0.0, 30.0),
             (0.0, 90.0, 30.0), (0.0, -90.0, 30.0)]
    first = static_log(n=3000, att=poses[0])
    bias = first.gyro.mean(axis=0) * 57.0  # earth rate direction of pose 1, 57 x its size
    parts = [static_log(n=3000, att=a, seed=k) for k, a in enumerate(poses)]
    gyro = np.concatenate([p.gyro for p in parts]) + bias
    accel = np.concatenate([p.accel for p in parts])
    t = np.arange(1, gyro.shape[0] + 1) / 100.0
    log = dataclasses.replace(first, t_s=t, gyro=gyro, accel=accel)
    _raises(DataError, dataclasses.replace(log, t_s=t[:3000], gyro=gyro[:3000],
                                           accel=accel[:3000]), "in deg/s?")
    validate_log(log)  # accepted
    # while true deg/s labelled rad/s keeps its angle to gravity in every pose: still refused
    true_deg = dataclasses.replace(log, gyro=np.concatenate([p.gyro for p in parts]) / DEG_PER_S)
    _raises(DataError, true_deg, "in deg/s?")


def test_short_turntable_rotation_and_mems_bias_pass():
    # 180 deg about z at 9 deg/s for 20 s inside a 300 s log (rad/s): must not look like deg/s
    log = static_log()
    g = log.gyro.copy()
    g[14_000:16_000, 2] += 9.0 * DEG_PER_S
    assert validate_log(dataclasses.replace(log, gyro=g)).n_samples == log.n_samples
    # a MEMS bias of 57 x Earth rate in a direction unlike Earth rate's (horizontal): rad/s data
    bias = 57.3 * W_IE * np.array([1.0, 0.0, 0.0])
    validate_log(dataclasses.replace(log, gyro=log.gyro + bias))


def test_saturated_run():
    log = static_log()
    rng = np.random.default_rng(3)
    a = log.accel.copy()
    a[10_000:12_000] += rng.normal(0.0, 8.0, size=(2000, 3))  # strong vibration
    clip = 2.0 * G0_M_PER_S2
    a = np.clip(a, -clip, clip)
    a[11_000:11_030, 2] = clip  # a clipped stretch
    _raises(DataError, dataclasses.replace(log, accel=a), "accel axis z is saturated",
            "consecutive samples", "clipped")
    # the same vibration without a clipped run passes
    b = log.accel.copy()
    b[10_000:12_000] += rng.normal(0.0, 8.0, size=(2000, 3))
    validate_log(dataclasses.replace(log, accel=b))


def test_metadata_errors():
    log = static_log()
    _raises(FormatError, dataclasses.replace(log, latitude_rad=math.nan), "latitude is missing",
            "--latitude-deg")
    _raises(FormatError, dataclasses.replace(log, latitude_rad=95 * DEG), "outside +-90 deg")
    _raises(FormatError, dataclasses.replace(log, rate_hz=math.nan), "sample rate")
    _raises(FormatError, dataclasses.replace(log, rate_hz=0.0), "sample rate", "--rate-hz")
    _raises(FormatError, dataclasses.replace(log, kind="counts"), "sample kind")
    _raises(FormatError, dataclasses.replace(log, body_frame="FRD"), "body frame", "RFU")


def test_empty_and_shapes():
    log = static_log()
    empty = dataclasses.replace(log, t_s=np.empty(0), gyro=np.empty((0, 3)),
                                accel=np.empty((0, 3)))
    _raises(DataError, empty, "no samples")
    _raises(FormatError, dataclasses.replace(log, gyro=log.gyro[:-1]), "shapes disagree")
    _raises(FormatError, dataclasses.replace(log, accel=log.accel[:, :2]), "shapes disagree")


def test_segments_checked():
    log = static_log()
    ok = dataclasses.replace(log, segments=(Segment("p1", "static", 0.0, 100.0, 0, 0, 0),))
    validate_log(ok)
    bad = dataclasses.replace(log, segments=(Segment("p1", "static", 500.0, 600.0),))
    _raises(FormatError, bad, "segment 'p1'", "outside the data")
    back = dataclasses.replace(log, segments=(Segment("p1", "static", 50.0, 10.0),))
    _raises(FormatError, back, "start < end")


def test_a_million_samples_pass_unchanged():
    """(Its time lives in benchmarks/bench_io.py, ``load_log``.)"""
    log = static_log(n=1_000_000)
    out = validate_log(log)
    assert out.gyro.dtype == np.float64 and out.n_samples == 1_000_000
    np.testing.assert_array_equal(out.accel, log.accel)


def test_non_integer_rate_with_jittery_stamps_passes():
    # 64.05 Hz, stamps with 1e-4 and 2e-2 of a period of jitter: no gap, no rate mismatch
    for jitter in (1e-4, 2e-2):
        log = static_log(n=20_000, rate_hz=64.05)
        rng = np.random.default_rng(4)
        t = log.t_s + jitter * log.dt_s * rng.standard_normal(log.n_samples)
        assert validate_log(dataclasses.replace(log, t_s=t)).n_samples == log.n_samples
    # a real gap (2 periods) in the same jittery log is still caught
    keep = np.ones(log.n_samples, bool)
    keep[5000] = False
    gapped = dataclasses.replace(log, t_s=log.t_s[keep], gyro=log.gyro[keep],
                                 accel=log.accel[keep])
    _raises(DataError, gapped, "gap", "before sample 5000", "64.05 Hz")


def test_static_segment_too_short_to_align():
    log = static_log()
    short = dataclasses.replace(log, segments=(Segment("p1", "static", 10.0, 10.5, 0, 0, 0),))
    _raises(DataError, short, "segment 'p1'", "too short to align", "50 samples")
    # a short rotation segment is fine
    rot = dataclasses.replace(log, segments=(Segment("r", "rotation", 10.0, 10.5, axis="z",
                                                     angle_deg=180.0),))
    validate_log(rot)


def test_absurd_finite_values_give_a_data_error_not_a_warning():
    log = static_log(n=2000)
    a = log.accel.copy()
    a[:1500] = 1e300
    _raises(DataError, dataclasses.replace(log, accel=a), "accel", "not near gravity")
