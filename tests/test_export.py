"""`kfjax export csv|npz`: exact round trips through `kfjax import csv|npz`, the CSV layout, and
the one-line errors."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from kfjax import cli
from kfjax.core.errors import ConfigError
from kfjax.io.data import ImuLog, Segment
from kfjax.io.exporters import CSV_COLUMNS, export_csv
from kfjax.io.importers import import_csv, import_npz
from kfjax.io.mcap import read_log, write_log

W_IE = 7.2921151467e-5  # rad/s


def _rfu_log(n=1500, rate_hz=100.0, seed=0, kind="rate") -> ImuLog:
    rng = np.random.default_rng(seed)
    lat = math.radians(-33.9)
    h = math.radians(200.0)
    c = np.array([[math.cos(h), math.sin(h), 0.0], [-math.sin(h), math.cos(h), 0.0], [0, 0, 1]])
    w = c.T @ [0.0, W_IE * math.cos(lat), W_IE * math.sin(lat)]
    f = c.T @ [0.0, 0.0, 9.7966]
    gyro = w + 1e-6 * rng.standard_normal((n, 3))
    accel = f + 1e-3 * rng.standard_normal((n, 3))
    gyro[3] = [-0.0, 5e-324, 0.1 + 0.2 - 0.3]  # signed zero, a subnormal, a rounding residue
    t = np.arange(1, n + 1) / rate_hz + 1e-7 * rng.standard_normal(n)  # jittered stamps
    if kind == "increment":
        gyro, accel = gyro / rate_hz, accel / rate_hz
    seg = Segment(name="pose 1", kind="static", start_s=0.0, end_s=float(t[-1]), roll_deg=1.5,
                  pitch_deg=-0.25, heading_deg=200.0)
    return ImuLog(t_s=t, gyro=gyro, accel=accel, kind=kind, rate_hz=rate_hz, latitude_rad=lat,
                  longitude_rad=math.radians(18.4), height_m=12.5, segments=(seg,),
                  source="<test>")


def _same(a: ImuLog, b: ImuLog) -> None:
    for name in ("t_s", "gyro", "accel"):
        x, y = getattr(a, name), getattr(b, name)
        assert x.dtype == y.dtype == np.float64
        assert np.array_equal(x.view(np.uint64), y.view(np.uint64)), name  # bit for bit


def _cli_error(capsys, argv, *needles):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("kfjax: ") and err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, (needle, err)


def test_export_csv_layout(tmp_path):
    log = _rfu_log(n=300)
    p = tmp_path / "x.csv"
    assert export_csv(p, log) == 300
    lines = p.read_text().splitlines()
    comments = [ln for ln in lines if ln.startswith("#")]
    assert lines[: len(comments)] == comments and len(comments) == 3
    assert lines[len(comments)] == "t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z"
    assert CSV_COLUMNS == tuple(lines[len(comments)].split(","))
    assert len(lines) == len(comments) + 1 + 300
    meta = json.loads(comments[1].split(":", 1)[1])
    assert meta["sample_kind"] == "rate" and meta["gyro_unit"] == "rad/s"
    assert meta["accel_unit"] == "m/s^2" and meta["body_frame"] == "RFU"
    assert "rad/s" in comments[0] and "RFU" in comments[0]
    # row 4 (sample 3) holds the awkward values, written exactly
    assert lines[len(comments) + 1 + 3].split(",")[1:4] == ["-0.0", "5e-324",
                                                           "5.551115123125783e-17"]
    # every number parses back to the same double, by an independent parser (Python's float)
    rows = np.array([[float(v) for v in ln.split(",")] for ln in lines[len(comments) + 1:]])
    assert np.array_equal(rows[:, 0], log.t_s) and np.array_equal(rows[:, 1:4], log.gyro)
    assert np.array_equal(rows[:, 4:7], log.accel)


def test_export_csv_then_import_csv_is_bit_exact(tmp_path, capsys):
    log = _rfu_log(seed=2)
    native = tmp_path / "log.mcap"
    write_log(native, log)
    csv = tmp_path / "log.csv"
    assert cli.main(["export", "csv", str(native), "--out", str(csv)]) == 0
    assert "1500 samples" in capsys.readouterr().out
    back_mcap = tmp_path / "back.mcap"
    assert cli.main(["import", "csv", str(csv), "--out", str(back_mcap), "--gyro-unit", "rad/s",
                     "--accel-unit", "m/s^2", "--time-column", "t_s"]) == 0
    capsys.readouterr()
    orig, back = read_log(native), read_log(back_mcap)
    _same(orig, back)
    # site, rate and segments come from the kfjax-metadata comment line
    assert back.metadata()["latitude_deg"] == orig.metadata()["latitude_deg"]
    assert (back.rate_hz, back.height_m, back.segments) == (orig.rate_hz, orig.height_m,
                                                            orig.segments)
    assert back.extra["rate_from"] == "file metadata"
    # units that contradict the file are refused
    _cli_error(capsys, ["import", "csv", str(csv), "--out", str(tmp_path / "y.mcap"),
                        "--gyro-unit", "deg/s", "--accel-unit", "m/s^2", "--time-column", "t_s"],
               "gyro_unit 'rad/s'", "'deg/s' was given")
    _cli_error(capsys, ["import", "csv", str(csv), "--out", str(tmp_path / "y.mcap"),
                        "--gyro-unit", "rad/s", "--accel-unit", "m/s^2", "--time-column", "t_s",
                        "--body-frame", "FRD"], "body frame 'RFU'", "--body-frame RFU")


def test_import_csv_then_export_csv_reproduces_the_file(tmp_path):
    log = _rfu_log(n=800, seed=5)
    src = tmp_path / "in.csv"
    rows = np.column_stack([log.t_s, log.gyro, log.accel])
    src.write_text("time;wx;wy;wz;fx;fy;fz\n"
                   + "".join(";".join(repr(v) for v in r) + "\n" for r in rows.tolist()))
    imported = import_csv(src, gyro_unit="rad/s", accel_unit="m/s^2", time_column="time",
                          latitude_deg=-33.9)
    out = tmp_path / "out.csv"
    export_csv(out, imported)
    again = import_csv(out, gyro_unit="rad/s", accel_unit="m/s^2", time_column="t_s")
    _same(imported, again)
    assert again.rate_hz == imported.rate_hz and again.latitude_rad == imported.latitude_rad
    data_lines = [ln for ln in out.read_text().splitlines() if not ln.startswith("#")][1:]
    original_lines = src.read_text().splitlines()[1:]
    assert [ln.replace(";", ",") for ln in original_lines] == data_lines  # same text, too


def test_increment_logs_as_stored_or_as_rates(tmp_path, capsys):
    inc = _rfu_log(kind="increment", seed=4)
    native = tmp_path / "inc.mcap"
    write_log(native, inc)
    as_stored = tmp_path / "inc.csv"
    assert cli.main(["export", "csv", str(native), "--out", str(as_stored)]) == 0
    assert "increment data (rad, m/s per sample)" in capsys.readouterr().out
    back = import_csv(as_stored, gyro_unit="rad", accel_unit="m/s", time_column="t_s")
    assert back.kind == "increment"
    _same(inc, back)
    rates = tmp_path / "rates.csv"
    assert cli.main(["export", "csv", str(native), "--out", str(rates), "--rates"]) == 0
    capsys.readouterr()
    r = import_csv(rates, gyro_unit="rad/s", accel_unit="m/s^2", time_column="t_s")
    w, f = inc.rates()
    assert r.kind == "rate" and np.array_equal(r.gyro, w) and np.array_equal(r.accel, f)
    with pytest.raises(ConfigError, match="gyro_unit 'rad/s' but 'rad' was given"):
        import_csv(rates, gyro_unit="rad", accel_unit="m/s", time_column="t_s")


def test_export_npz_then_import_npz_is_bit_exact(tmp_path, capsys):
    for kind in ("rate", "increment"):
        log = _rfu_log(kind=kind, seed=7)
        native = tmp_path / f"{kind}.mcap"
        write_log(native, log)
        npz = tmp_path / f"{kind}.npz"
        assert cli.main(["export", "npz", str(native), "--out", str(npz)]) == 0
        out = tmp_path / f"{kind}_back.mcap"
        assert cli.main(["import", "npz", str(npz), "--out", str(out)]) == 0
        capsys.readouterr()
        orig, back = read_log(native), read_log(out)
        _same(orig, back)
        assert back.kind == kind and back.rate_hz == orig.rate_hz
        assert back.latitude_rad == orig.latitude_rad and back.height_m == orig.height_m
        assert back.segments == orig.segments and len(back.segments) == 1
        direct = import_npz(npz)
        _same(orig, direct)


def test_export_errors(tmp_path, capsys):
    log = _rfu_log(n=300)
    native = tmp_path / "log.mcap"
    write_log(native, log)
    _cli_error(capsys, ["export", "csv", str(native), "--out", str(tmp_path / "x.txt")],
               "must be a .csv file")
    _cli_error(capsys, ["export", "ros2", str(native), "--out", str(native)],
               "must differ from the input")
    _cli_error(capsys, ["export", "csv", str(tmp_path / "nope.mcap"), "--out",
                        str(tmp_path / "x.csv")], "no such file")
    _cli_error(capsys, ["export", "ros2", str(native), "--out", str(tmp_path / "r.mcap"),
                        "--topic", "imu"], "starts with '/'")
    assert not (tmp_path / "r.mcap").exists() and not (tmp_path / "x.csv").exists()


def test_bench_io_runs_at_a_tiny_size(tmp_path, capsys):
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "benchmarks" / "bench_io.py"
    spec = importlib.util.spec_from_file_location("bench_io", path)
    bench = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(bench)
    out = tmp_path / "b.json"
    assert bench.main(["--samples", "20000", "--text-samples", "2000", "--ros2-samples", "200",
                       "--repeat", "1", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    names = {r["name"] for r in res["results"]}
    assert {"native_read", "load_log", "native_write", "import_csv", "import_psins",
            "import_npz", "import_ros2", "export_csv", "export_ros2"} <= names
    assert all(r["samples_per_s"] > 0 for r in res["results"])
    assert {"platform", "cpu_count", "python", "numpy"} <= set(res["machine"]) and res["date"]
    assert "native read" in capsys.readouterr().out
