"""PSINS and CSV importers, the single loading path, and the `kfjax import` command."""

from __future__ import annotations

import math

import numpy as np
import pytest
from helpers import noisy_static_rates

from kfjax import cli
from kfjax.core.errors import ConfigError, DataError, FormatError
from kfjax.io.frames import to_rfu
from kfjax.io.importers import import_csv, import_psins
from kfjax.io.load import load_log
from kfjax.io.mcap import read_log

G_PSINS0 = 9.7803267715  # PSINS glv.g0, m/s^2

# --------------------------------------------------------------------------------- PSINS


def test_psins_real_log_matches_provenance_parse_check(psins_lasergyro_imu):
    log = import_psins(psins_lasergyro_imu)
    assert log.n_samples == 184_718 and log.rate_hz == pytest.approx(100.0)
    assert log.kind == "increment" and log.body_frame == "RFU"
    assert log.t_s[0] == pytest.approx(0.01) and log.duration_s == pytest.approx(1847.18)
    omega, f = log.rates()
    gyro_mean_deg_h = omega.mean(axis=0) * (180.0 / math.pi) * 3600.0
    np.testing.assert_allclose(gyro_mean_deg_h, [-12.271, 0.438, 8.357], atol=1.5e-3)
    assert np.linalg.norm(f.mean(axis=0)) == pytest.approx(9.7955, abs=1e-4)
    np.testing.assert_allclose(f.mean(axis=0), [-0.0612, 0.1585, 9.7940], atol=1e-4)
    assert math.degrees(log.latitude_rad) == pytest.approx(34.246048)
    assert math.degrees(log.longitude_rad) == pytest.approx(108.909664)
    assert log.height_m == 380.0
    (seg,) = log.segments
    assert seg.kind == "static" and seg.heading_deg == pytest.approx(90.6)  # heading = -yaw
    assert seg.roll_deg == 0.0 and seg.pitch_deg == 0.0
    assert log.extra["initial_attitude"] == "coarse"


def _psins_text(rows: str, *, dither=False, t0=5.0, ts_ms=10.0):
    z = " 0" if dither else ""
    return (
        "% PSINS-format SIMU log file.\n% comment\n\n"
        f"1.000000 2.000000 -30.000000 0.000000 0.000000 0.000000{z}\n"
        f"34.00000000 108.00000000 100.000 {t0:.8f} {ts_ms:.8f} 9.780327{z}\n"
        f"0.100000 0.100000 0.100000 125.000 125.000 125.000{z}\n\n" + rows
    )


def test_psins_scale_factors_by_hand(tmp_path):
    rows = "".join(f"{i % 3} {1} 2 {i % 2} -1 80\n" for i in range(300))
    p = tmp_path / "small.imu"
    p.write_text(_psins_text(rows))
    log = import_psins(p)
    # 1 count of gyro = 0.1 arcsec = 4.84813681109536e-7 rad; 80 counts of accel at 125 ug*s
    # and g = 9.780327: 80 * 125e-6 * 9.780327 = 0.0978032700 m/s
    assert log.gyro[1, 0] == pytest.approx(4.84813681109536e-7, rel=1e-12)
    assert log.gyro[0, 2] == pytest.approx(9.69627362219072e-7, rel=1e-12)
    assert log.accel[0, 2] == pytest.approx(0.09780327, rel=1e-12)
    assert log.accel[0, 1] == pytest.approx(-1.2225408750e-3, rel=1e-10)
    # first increment covers (t0, t0 + ts]: stamped t0 + ts (imufile.m)
    assert log.t_s[0] == pytest.approx(5.01) and log.t_s[-1] == pytest.approx(8.0)
    assert log.segments[0].heading_deg == pytest.approx(30.0)
    assert log.segments[0].pitch_deg == 1.0 and log.segments[0].roll_deg == 2.0


def test_psins_time_dither_column(tmp_path):
    rows = "".join(f"0 0 2 0 0 80 {1 if i == 10 else 0}\n" for i in range(200))
    p = tmp_path / "dither.imu"
    p.write_text(_psins_text(rows, dither=True, t0=0.0))
    log = import_psins(p)
    assert log.t_s[9] == pytest.approx(0.10)
    assert log.t_s[10] == pytest.approx(0.11 + 1e-6)  # dither in microseconds, accumulated


def test_psins_bad_files(tmp_path):
    p = tmp_path / "bad.imu"
    p.write_text(_psins_text("0 0 2 0 0 80\n0 0 x 0 0 80\n"))
    with pytest.raises(FormatError, match="not all numbers"):
        import_psins(p)
    p.write_text("% only comments\n1 2 3\n")
    with pytest.raises(FormatError, match="PSINS header"):
        import_psins(p)
    p.write_text(_psins_text(""))
    with pytest.raises(DataError, match="no samples"):
        import_psins(p)
    p.write_text(_psins_text("0 0 2 0 0 80\n0 0 2 0 80\n"))
    with pytest.raises(FormatError, match=str(p)):
        import_psins(p)


# ----------------------------------------------------------------------------------- CSV


def test_csv_imucal_example_units_by_hand(imucal_example_csv):
    log = import_csv(imucal_example_csv, columns={"gyro": "gyr_x,gyr_y,gyr_z",
                                        "accel": ["acc_x", "acc_y", "acc_z"]},
                     gyro_unit="deg/s", accel_unit="m/s^2", sample_kind="rate", rate_hz=102.4,
                     latitude_deg=49.57)
    assert log.n_samples == 10_376 and log.duration_s == pytest.approx(101.33, abs=0.01)
    # rows 0 and 2 of the file, converted by hand (deg/s * pi/180)
    d2r = math.pi / 180.0
    np.testing.assert_allclose(log.gyro[0], np.array([-0.6103515625, -0.30517578125,
                                                      0.06103515625]) * d2r, rtol=1e-15)
    np.testing.assert_allclose(log.accel[0], [10.332114257812501, -0.5795947265625,
                                              0.51732421875], rtol=1e-15)
    np.testing.assert_allclose(log.gyro[2], np.array([-0.54931640625, -0.3662109375,
                                                      0.06103515625]) * d2r, rtol=1e-15)
    assert log.t_s[0] == pytest.approx(1 / 102.4)
    # the same with automatic column names
    auto = import_csv(imucal_example_csv, gyro_unit="deg/s", accel_unit="m/s^2", rate_hz=102.4,
                      latitude_deg=49.57)
    assert np.array_equal(auto.gyro, log.gyro) and auto.extra["csv_columns"]["chosen"] == "auto"


def _static_rfu(n=3000, rate_hz=100.0, seed=0):
    return noisy_static_rates(n, rate_hz, seed=seed)  # level, heading 40 deg, latitude 34 deg


def _write_csv(path, header, cols):
    lines = [",".join(header)]
    for row in np.column_stack(cols):
        lines.append(",".join(repr(float(v)) for v in row))
    path.write_text("\n".join(lines) + "\n")


def test_body_frame_conversion_known_vector():
    v = np.array([[1.0, 2.0, 3.0]])
    # FRD (forward 1, right 2, down 3) is RFU (right 2, forward 1, up -3)
    np.testing.assert_array_equal(to_rfu(v, "FRD"), [[2.0, 1.0, -3.0]])
    # FLU (forward 1, left 2, up 3) is RFU (right -2, forward 1, up 3)
    np.testing.assert_array_equal(to_rfu(v, "FLU"), [[-2.0, 1.0, 3.0]])
    np.testing.assert_array_equal(to_rfu(v, "RFU"), v)
    with pytest.raises(ConfigError):
        to_rfu(v, "NED")


def test_csv_frd_file_comes_back_rfu(tmp_path):
    t, g, a = _static_rfu()
    frd = lambda x: np.column_stack([x[:, 1], x[:, 0], -x[:, 2]])  # noqa: E731
    p = tmp_path / "frd.csv"
    _write_csv(p, ["time", "gF", "gR", "gD", "aF", "aR", "aD"], [t, frd(g), frd(a)])
    log = import_csv(p, columns={"gyro": "gF,gR,gD", "accel": "aF,aR,aD"}, gyro_unit="rad/s",
                     accel_unit="m/s^2", sample_kind="rate", time_column="time",
                     latitude_deg=34.0, body_frame="FRD")
    assert np.array_equal(log.gyro, g) and np.array_equal(log.accel, a)
    assert log.accel[:, 2].mean() > 9.7  # z up again
    assert log.rate_hz == pytest.approx(100.0, rel=1e-9)


def test_csv_units_g_deg_h_increments_and_time_units(tmp_path):
    t, g, a = _static_rfu()
    p = tmp_path / "u.csv"
    deg_h = 180.0 / math.pi * 3600.0
    _write_csv(p, ["t_ms", "gx", "gy", "gz", "ax", "ay", "az"], [t * 1e3, g * deg_h, a / G_PSINS0])
    log = import_csv(p, columns="gyro=gx,gy,gz;accel=ax,ay,az", gyro_unit="deg/h",
                     accel_unit="g", sample_kind="rate", time_column="t_ms", time_unit="ms",
                     latitude_deg=34.0)
    np.testing.assert_allclose(log.gyro, g, rtol=1e-13)
    np.testing.assert_allclose(log.accel, a, rtol=1e-13)
    np.testing.assert_allclose(log.t_s, t, rtol=1e-14)
    dt = 0.01
    q = tmp_path / "inc.csv"
    _write_csv(q, ["gx", "gy", "gz", "ax", "ay", "az"], [g * dt * 180 / math.pi, a * dt])
    inc = import_csv(q, gyro_unit="deg", accel_unit="m/s", sample_kind="increment",
                     rate_hz=100.0, latitude_deg=34.0)
    assert inc.kind == "increment"
    np.testing.assert_allclose(inc.gyro, g * dt, rtol=1e-13)


def test_csv_rate_inferred_from_quantised_time_stamps(tmp_path):
    n = 4000
    t_ms = np.floor(np.arange(n) * 1000.0 / 102.4)  # 102.4 Hz stamped in whole ms
    _, g, a = _static_rfu(n=n)
    p = tmp_path / "q.csv"
    _write_csv(p, ["ms", "gx", "gy", "gz", "ax", "ay", "az"], [t_ms, g, a])
    log = import_csv(p, gyro_unit="rad/s", accel_unit="m/s^2", time_column="ms", time_unit="ms",
                     latitude_deg=34.0)
    assert log.rate_hz == pytest.approx(102.4, rel=1e-3)


def test_csv_option_errors(tmp_path):
    t, g, a = _static_rfu(n=200)
    p = tmp_path / "x.csv"
    _write_csv(p, ["gx", "gy", "gz", "ax", "ay", "az"], [g, a])
    base = dict(gyro_unit="rad/s", accel_unit="m/s^2", latitude_deg=34.0)
    with pytest.raises(FormatError, match="--rate-hz"):
        import_csv(p, **base)
    with pytest.raises(ConfigError, match="increment"):
        import_csv(p, **base, sample_kind="increment", rate_hz=100.0)
    with pytest.raises(ConfigError, match="unknown gyro unit"):
        import_csv(p, **{**base, "gyro_unit": "rpm"}, rate_hz=100.0)
    with pytest.raises(ConfigError, match="not in the CSV header"):
        import_csv(p, **base, rate_hz=100.0, columns={"gyro": "a,b,c", "accel": "ax,ay,az"})
    with pytest.raises(FormatError, match="latitude is missing"):
        import_csv(p, gyro_unit="rad/s", accel_unit="m/s^2", rate_hz=100.0)


# ---------------------------------------------------------------------------- load_log


def test_load_log_dispatch(tmp_path):
    t, g, a = _static_rfu(n=500)
    p = tmp_path / "x.csv"
    _write_csv(p, ["gx", "gy", "gz", "ax", "ay", "az"], [g, a])
    with pytest.raises(FormatError, match="kfjax import csv"):
        load_log(p)
    opts = dict(gyro_unit="rad/s", accel_unit="m/s^2", rate_hz=100.0, latitude_deg=34.0)
    assert load_log(p, **opts).n_samples == 500
    other = tmp_path / "x.dat"
    other.write_text("hello\n")
    with pytest.raises(FormatError, match="unknown file type"):
        load_log(other)
    with pytest.raises(FormatError, match="no such file"):
        load_log(tmp_path / "nope.mcap")


# --------------------------------------------------------------------------------- CLI


def _cli_error(capsys, argv, *needles):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("kfjax: ") and err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, (needle, err)


def _csv_args(p, out, *extra):
    return ["import", "csv", str(p), "--out", str(out), "--gyro-unit", "rad/s",
            "--accel-unit", "m/s^2", "--kind", "rate", *extra]


def test_cli_bad_inputs_exit_2_with_one_line(tmp_path, capsys):
    t, g, a = _static_rfu()
    out = tmp_path / "out.mcap"
    hdr = ["t", "gx", "gy", "gz", "ax", "ay", "az"]

    nan = tmp_path / "nan.csv"
    g2 = g.copy()
    g2[42, 0] = np.nan
    _write_csv(nan, hdr, [t, g2, a])
    _cli_error(capsys, _csv_args(nan, out, "--time-column", "t", "--latitude-deg", "34"),
               "nan.csv", "gyro sample 42", "NaN")

    back = tmp_path / "back.csv"
    t2 = t.copy()
    t2[100] = t2[98]
    _write_csv(back, hdr, [t2, g, a])
    _cli_error(capsys, _csv_args(back, out, "--time-column", "t", "--latitude-deg", "34"),
               "time goes backwards at sample 100")

    good = tmp_path / "good.csv"
    _write_csv(good, hdr, [t, g, a])
    _cli_error(capsys, _csv_args(good, out, "--time-column", "t"), "latitude is missing",
               "--latitude-deg")

    degs = tmp_path / "degs.csv"
    _write_csv(degs, hdr, [t, g * 180.0 / math.pi, a])
    _cli_error(capsys, _csv_args(degs, out, "--time-column", "t", "--latitude-deg", "34"),
               "in deg/s?", "--gyro-unit deg/s")
    assert not out.exists()  # nothing written on error

    assert cli.main(_csv_args(good, out, "--time-column", "t", "--latitude-deg", "34")) == 0
    summary = capsys.readouterr().out
    assert "3000 samples" in summary and "100 Hz" in summary and str(out) in summary
    data = out.read_bytes()

    trunc = tmp_path / "trunc.mcap"
    trunc.write_bytes(data[: len(data) // 2])
    _cli_error(capsys, ["import", "mcap", str(trunc)], "trunc.mcap", "truncated")

    foreign = tmp_path / "foreign.mcap"
    foreign.write_bytes(b"PK\x03\x04 this is a zip file, not MCAP")
    _cli_error(capsys, ["import", "mcap", str(foreign)], "not an MCAP file")

    assert cli.main(["import", "mcap", str(out)]) == 0
    assert "checked" in capsys.readouterr().out


def test_cli_import_psins(tmp_path, capsys, psins_lasergyro_imu):
    out = tmp_path / "lg.mcap"
    assert cli.main(["import", "psins", str(psins_lasergyro_imu), "--out", str(out)]) == 0
    line = capsys.readouterr().out
    assert "184718 samples" in line and "100 Hz" in line and "1847.2 s" in line
    direct = import_psins(psins_lasergyro_imu)
    back = load_log(out)
    assert np.array_equal(back.gyro, direct.gyro) and np.array_equal(back.t_s, direct.t_s)
    assert back.metadata() == direct.metadata()
    assert read_log(out).extra["initial_attitude"] == "coarse"


def test_cli_help(capsys):
    for argv in (["import", "--help"], ["import", "psins", "--help"],
                 ["import", "csv", "--help"], ["import", "mcap", "--help"]):
        with pytest.raises(SystemExit) as info:
            cli.main(argv)
        assert info.value.code == 0
        assert "usage: kfjax import" in capsys.readouterr().out


# --------------------------------------------------------------------------------- NPZ


def test_npz_entries_units_frames_and_options(tmp_path):
    from kfjax.io.importers import import_npz

    t, g, a = _static_rfu()
    frd = lambda x: np.column_stack([x[:, 1], x[:, 0], -x[:, 2]])  # noqa: E731
    p = tmp_path / "x.npz"
    np.savez(p, t_ms=t * 1e3, gyro=frd(g) * 180.0 / math.pi, accel=frd(a), rate_hz=100.0,
             kind="rate", latitude_deg=34.0, body_frame="FRD", gyro_unit="deg/s",
             accel_unit="m/s^2", notes="ignored")
    # no t_s entry ('t_ms' is not a documented name): stamps from the rate, (k + 1) / rate
    log = import_npz(p)
    np.testing.assert_allclose(log.gyro, g, rtol=1e-15)
    assert np.array_equal(log.accel, a) and log.accel[:, 2].mean() > 9.7
    assert np.array_equal(log.t_s, np.arange(1, 3001) / 100.0)
    assert log.extra["npz_entries_ignored"] == ["notes", "t_ms"]
    assert log.extra["rate_from"] == "file entry"
    # options stand in for missing entries; t_s in ms; rate from t_s
    q = tmp_path / "y.npz"
    np.savez(q, t_s=t * 1e3, gyro=g, accel=a)
    log = import_npz(q, gyro_unit="rad/s", accel_unit="m/s^2", latitude_deg=34.0, time_unit="ms")
    np.testing.assert_allclose(log.t_s, t, rtol=1e-15)
    assert log.rate_hz == pytest.approx(100.0, rel=1e-9) and log.extra["rate_from"] == "t_s"
    # an option that contradicts an entry is an error, an agreeing one is fine
    with pytest.raises(ConfigError, match="latitude_deg=35.0 was given but the file's entry"):
        import_npz(p, latitude_deg=35.0)
    assert import_npz(p, latitude_deg=34.0, body_frame="FRD").n_samples == 3000


def test_npz_bad_files(tmp_path, capsys):
    from kfjax.io.importers import import_npz

    t, g, a = _static_rfu(n=500)
    opts = dict(gyro_unit="rad/s", accel_unit="m/s^2", latitude_deg=34.0, rate_hz=100.0)
    p = tmp_path / "b.npz"
    np.savez(p, gyro=g)
    with pytest.raises(FormatError, match="lacks 'accel'"):
        import_npz(p, **opts)
    np.savez(p, gyro=g[:, :2], accel=a)
    with pytest.raises(FormatError, match=r"'gyro' has shape \(500, 2\), expected \(N, 3\)"):
        import_npz(p, **opts)
    np.savez(p, gyro=g, accel=a[:-1])
    with pytest.raises(FormatError, match="gyro has 500 rows but accel has 499"):
        import_npz(p, **opts)
    np.savez(p, gyro=g, accel=a, t_s=t[:10])
    with pytest.raises(FormatError, match=r"'t_s' has shape \(10,\), expected \(500,\)"):
        import_npz(p, **opts)
    np.savez(p, gyro=g, accel=a, rate_hz=np.array([100.0, 200.0]))
    with pytest.raises(FormatError, match="must be a scalar"):
        import_npz(p, gyro_unit="rad/s", accel_unit="m/s^2", latitude_deg=34.0)
    np.savez(p, gyro=np.array([[object()] * 3] * 5, dtype=object), accel=a)
    with pytest.raises(FormatError, match="without pickle"):
        import_npz(p, **opts)
    np.savez(p, gyro=g, accel=a)
    with pytest.raises(ConfigError, match="--gyro-unit and --accel-unit"):
        import_npz(p, latitude_deg=34.0, rate_hz=100.0)
    with pytest.raises(FormatError, match="latitude is missing"):
        import_npz(p, gyro_unit="rad/s", accel_unit="m/s^2", rate_hz=100.0)
    g2 = g.copy()
    g2[7, 1] = np.nan
    np.savez(p, gyro=g2, accel=a)
    with pytest.raises(DataError, match="gyro sample 7"):
        import_npz(p, **opts)
    np.save(tmp_path / "single.npy", g)
    (tmp_path / "single.npz").write_bytes((tmp_path / "single.npy").read_bytes())
    with pytest.raises(FormatError, match="not an .npz archive"):
        import_npz(tmp_path / "single.npz", **opts)
    junk = tmp_path / "junk.npz"
    junk.write_bytes(b"PK\x03\x04 broken zip")
    _cli_error(capsys, ["import", "npz", str(junk), "--out", str(tmp_path / "o.mcap"),
                        "--gyro-unit", "rad/s", "--accel-unit", "m/s^2", "--latitude-deg", "34",
                        "--rate-hz", "100"], "junk.npz", "not a readable NumPy .npz")
    assert not (tmp_path / "o.mcap").exists()


def test_csv_numpy_savetxt_header_and_comment_lines(tmp_path):
    t, g, a = _static_rfu(n=400)
    p = tmp_path / "savetxt.csv"
    np.savetxt(p, np.column_stack([t, g, a]), delimiter=",", fmt="%.17g",
               header="made by numpy\nt,gx,gy,gz,ax,ay,az")
    assert p.read_text().startswith("# made by numpy\n# t,gx,gy,gz,ax,ay,az\n")
    log = import_csv(p, gyro_unit="rad/s", accel_unit="m/s^2", time_column="t",
                     latitude_deg=34.0)
    assert np.array_equal(log.gyro, g) and np.array_equal(log.t_s, t)
    q = tmp_path / "comments.csv"
    q.write_text("# a note\n# another\nt,gx,gy,gz,ax,ay,az\n"
                 + "".join(",".join(repr(float(v)) for v in r) + "\n"
                           for r in np.column_stack([t, g, a])))
    log = import_csv(q, gyro_unit="rad/s", accel_unit="m/s^2", time_column="t",
                     latitude_deg=34.0)
    assert np.array_equal(log.accel, a) and log.n_samples == 400
