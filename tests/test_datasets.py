"""The shipped data sets (kfjax.datasets), their names on the loading path, and the imucal importer.

External facts: the originals' sha256 (PROVENANCE.md), the PSINS header's heading (yaw -90.6 deg,
counter-clockwise = 90.6 deg clockwise from north, kfjax's convention), imucal's CSV rows
converted by hand.
"""

from __future__ import annotations

import gzip
import hashlib
import json
import math
from pathlib import Path

import numpy as np
import pytest

import kfjax
from kfjax import ConfigError, FormatError, cli
from kfjax.datasets import HERE, dataset_path, list_datasets
from kfjax.io.imucal import import_imucal

IMUCAL = HERE / "imucal_ferraris"
SHA256 = {  # of the original files (PROVENANCE.md)
    "psins_lasergyro/lasergyro.imu.gz":
        "5de921e75f690c91ce6b7d3e811e547e050c4f1d000f648f537a59521206ba4d",
    "imucal_ferraris/example_ferraris_session.csv.gz":
        "18a3b4f83b9526bc9ce9c32461c4e7c787ea239596ad091ce0d293662c0aae3d",
    "imucal_ferraris/annotated_session.csv.gz":
        "bd4b8f3b4b270d76327523d886d9b056c3b6da405420824b62267fbce30379ff",
}


# ----------------------------------------------------------------------------- the package


def test_list_datasets_with_licence_and_provenance():
    rows = list_datasets()
    assert [r["name"] for r in rows] == ["psins-lasergyro", "imucal-ferraris",
                                         "imucal-ferraris-annotated"]
    for r in rows:
        assert r["licence"] and r["description"]
        for key in ("file", "licence_file", "provenance_file"):
            assert Path(r[key]).is_file(), (r["name"], key)
        assert Path(r["file"]) == dataset_path(r["name"])
    lic = {r["name"]: Path(r["licence_file"]).read_text() for r in rows}
    assert "BSD 2-clause" in lic["psins-lasergyro"] and "Gongmin Yan" in lic["psins-lasergyro"]
    assert "MIT License" in lic["imucal-ferraris"] and "MaD-Lab" in lic["imucal-ferraris"]


@pytest.mark.parametrize("rel", sorted(SHA256))
def test_compressed_files_are_the_originals(rel):
    assert hashlib.sha256(gzip.decompress((HERE / rel).read_bytes())).hexdigest() == SHA256[rel]


def test_dataset_path_names():
    p = dataset_path("psins-lasergyro")
    assert p == HERE / "psins_lasergyro" / "lasergyro.imu.gz" and p.is_file()
    assert dataset_path("PSINS_LaserGyro") == p
    assert dataset_path("imucal-ferraris").suffix == ".mcap"
    assert dataset_path("no-such-data") is None
    with pytest.raises(FormatError, match="no-such-data: no such file"):
        kfjax.load_log("no-such-data")


def test_psins_loader_and_name_on_the_loading_path():
    log = kfjax.load_log("psins-lasergyro")
    same = kfjax.datasets.psins_lasergyro()
    assert log.n_samples == 184_718 and log.rate_hz == pytest.approx(100.0)
    assert log.kind == "increment" and log.source.endswith("lasergyro.imu.gz")
    assert np.array_equal(log.gyro, same.gyro) and np.array_equal(log.accel, same.accel)
    # PROVENANCE.md parse check: gyro mean [-12.271, 0.438, 8.357] deg/h, |f| 9.7955 m/s^2
    omega, f = log.rates()
    np.testing.assert_allclose(omega.mean(0) / kfjax.units.DEG_PER_H, [-12.271, 0.438, 8.357],
                               atol=1.5e-3)
    assert np.linalg.norm(f.mean(0)) == pytest.approx(9.7955, abs=1e-4)
    assert log.extra["psins_header"]["yaw0_deg"] == -90.6
    assert log.segments[0].heading_deg == pytest.approx(90.6)  # heading = -yaw, clockwise


def test_psins_heading_after_the_disturbed_start_matches_header():
    # The header's yaw -90.6 deg is PSINS' counter-clockwise yaw; kfjax's heading (README
    # "Conventions": clockwise from north, C_bn = Rz(-heading) ...) is then +90.6 deg.  Aligned by
    # gyrocompassing on the data alone (no heading given), after the first, most disturbed 300 s.
    log = kfjax.datasets.psins_lasergyro()
    start, window = 300.0, float(log.t_s[-1]) - 300.0
    coarse = kfjax.coarse_align_log(log, start, window)
    fine = kfjax.fine_align_log(log, start, window)
    print(f"coarse {coarse.heading_deg:.3f} +- {coarse.heading_sigma_deg:.3f} deg, "
          f"fine {fine.heading_deg:.3f} +- {fine.heading_sigma_deg:.3f} deg")
    assert abs(fine.heading_deg - 90.6) < 1.5
    assert abs(coarse.heading_deg - 90.6) < 3 * coarse.heading_sigma_deg
    assert abs(fine.roll_deg) < 2 and abs(fine.pitch_deg) < 2  # quasi-level vehicle


def test_imucal_shipped_mcap_equals_fresh_import():
    for session in ("example", "annotated"):
        a = kfjax.datasets.imucal_ferraris(session=session)
        b = kfjax.datasets.imucal_ferraris(session=session, from_csv=True)
        assert a.source.endswith(".mcap") and b.source.endswith(".csv.gz")
        for k in ("t_s", "gyro", "accel"):
            assert np.array_equal(getattr(a, k), getattr(b, k)), (session, k)
        assert a.metadata() == b.metadata()
    with pytest.raises(ConfigError, match="use 'example' or 'annotated'"):
        kfjax.datasets.imucal_ferraris(session="other")


def test_names_work_where_commands_take_a_file(tmp_path, capsys):
    assert cli.main(["import", "mcap", "imucal-ferraris"]) == 0
    assert "10376 samples" in capsys.readouterr().out
    out = tmp_path / "lg.mcap"
    assert cli.main(["import", "mcap", "psins-lasergyro", "--out", str(out)]) == 0
    assert np.array_equal(kfjax.load_log(out).gyro, kfjax.load_log("psins-lasergyro").gyro)


def test_damaged_gz_names_the_file(tmp_path):
    bad = tmp_path / "cut.imu.gz"
    bad.write_bytes(dataset_path("psins-lasergyro").read_bytes()[:5000])
    with pytest.raises(FormatError, match=r"cut\.imu\.gz: damaged gzip"):
        kfjax.load_log(bad)
    junk = tmp_path / "junk.imu.gz"
    junk.write_bytes(gzip.compress(b"% only a comment\n1 2 3\n"))
    with pytest.raises(FormatError, match=r"junk\.imu\.gz: fewer than 3 PSINS header"):
        kfjax.load_log(junk)


# ------------------------------------------------------------------------- imucal importer


def test_imucal_session_by_hand():
    log = import_imucal(IMUCAL / "example_ferraris_session.csv.gz",
                        session_list=IMUCAL / "example_ferraris_session_list.json",
                        rate_hz=102.4, latitude_deg=49.58)
    assert log.n_samples == 10_376 and log.kind == "rate" and log.rate_hz == 102.4
    # row 0 of the CSV: gyr 0 = -0.6103515625 deg/s, acc 0 = 10.332114257812501 m/s^2
    assert log.gyro[0, 0] == -0.6103515625 * math.pi / 180.0
    assert log.accel[0, 0] == 10.332114257812501
    assert log.t_s[0] == 1 / 102.4 and log.t_s[-1] == 10_376 / 102.4
    names = [s.name for s in log.segments]
    assert names == ["x_p", "x_a", "y_p", "y_a", "z_p", "z_a", "x_rot", "y_rot", "z_rot"]
    xp = log.segments[0]
    # section x_p is samples [540, 1271): the segment (540/rate, 1271/rate]
    assert (xp.start_s, xp.end_s) == (540 / 102.4, 1271 / 102.4)
    assert log.slice_time(xp.start_s, xp.end_s).n_samples == 1271 - 540
    assert (xp.roll_deg, xp.pitch_deg, xp.heading_deg) == (-90.0, 0.0, None)
    # the nominal attitude puts x up: the mean specific force of x_p lies along +x
    f = log.slice_time(xp.start_s, xp.end_s).accel.mean(0)
    C = kfjax.rotation.dcm_from_euler_np(math.radians(-90.0), 0.0, 0.0)
    assert np.argmax(C.T @ [0, 0, 1]) == 0 and f[0] > 9.0
    rot = log.segments[6]
    assert rot.kind == "rotation" and rot.axis == "x" and rot.angle_deg == -360.0


def test_imucal_annotated_layout():
    log = import_imucal(IMUCAL / "annotated_session.csv.gz", rate_hz=204.8, latitude_deg=49.58,
                        accel_counts_per_m_s2=2048 / 9.81, gyro_counts_per_deg_s=-16.4)
    assert log.n_samples == 9414
    secs = log.extra["imucal"]["sections_samples"]
    assert secs["x_p"] == [0, 1028] and secs["x_a"] == [1028, 2089] and secs["z_rot"][1] == 9414
    # the first row of the file is x_a sample 1028: acc_x -2052 counts
    k = int(np.searchsorted(log.t_s, 1029 / 204.8))
    assert log.accel[k, 0] == -2052.0 / (2048 / 9.81)
    assert log.gyro[k, 0] == pytest.approx(1.0 / -16.4 * math.pi / 180.0, rel=1e-15)


def test_imucal_errors(tmp_path):
    csv_gz = IMUCAL / "annotated_session.csv.gz"
    with pytest.raises(ConfigError, match="no time stamps: give the sample rate"):
        import_imucal(csv_gz, latitude_deg=49.58)
    with pytest.raises(FormatError, match="latitude is missing"):
        import_imucal(csv_gz, rate_hz=204.8)
    with pytest.raises(ConfigError, match="look like raw counts"):
        import_imucal(csv_gz, rate_hz=204.8, latitude_deg=49.58)
    with pytest.raises(ConfigError, match="drop --session-list"):
        import_imucal(csv_gz, rate_hz=204.8, latitude_deg=49.58, gyro_counts_per_deg_s=16.4,
                      accel_counts_per_m_s2=208.0, session_list={"x_p": {"start": 0, "end": 9}})
    ex = IMUCAL / "example_ferraris_session.csv.gz"
    with pytest.raises(FormatError, match="unknown imucal section 'w_p'"):
        import_imucal(ex, rate_hz=102.4, latitude_deg=49.58,
                      session_list={"w_p": {"start": 0, "end": 100}})
    with pytest.raises(FormatError, match="ends at sample 99999"):
        import_imucal(ex, rate_hz=102.4, latitude_deg=49.58,
                      session_list={"x_p": {"start": 0, "end": 99999}})
    bad = tmp_path / "list.json"
    bad.write_text("{not json")
    with pytest.raises(FormatError, match="list.json: not JSON"):
        import_imucal(ex, rate_hz=102.4, latitude_deg=49.58, session_list=bad)
    rows = tmp_path / "s.csv"
    rows.write_text("n_samples,gyr_x,gyr_y,gyr_z,acc_x,acc_y,acc_z\n0,0,0,0,0,0,9.8\n1,0,x,0,0,0,9.8\n")
    with pytest.raises(FormatError, match="line 3: not 7 numeric columns"):
        import_imucal(rows, rate_hz=100, latitude_deg=49.58)
    other = tmp_path / "o.csv"
    other.write_text("a,b\n1,2\n")
    with pytest.raises(FormatError, match="not an imucal session CSV"):
        import_imucal(other, rate_hz=100, latitude_deg=49.58)


def test_cli_import_imucal(tmp_path, capsys):
    out = tmp_path / "s.mcap"
    assert cli.main(["import", "imucal", str(IMUCAL / "example_ferraris_session.csv.gz"),
                     "--session-list", str(IMUCAL / "example_ferraris_session_list.json"),
                     "--rate-hz", "102.4", "--latitude-deg", "49.58", "--longitude-deg", "11.03",
                     "--height-m", "280", "--out", str(out)]) == 0
    assert "9 segment(s)" in capsys.readouterr().out
    back = kfjax.load_log(out)
    ref = kfjax.datasets.imucal_ferraris()
    assert np.array_equal(back.accel, ref.accel) and back.metadata() == ref.metadata()
    # bad input: one line, exit 2
    assert cli.main(["import", "imucal", str(IMUCAL / "annotated_session.csv.gz"),
                     "--rate-hz", "204.8", "--latitude-deg", "49.58", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("kfjax: ") and err.count("\n") == 1 and "raw counts" in err
    json.loads(json.dumps(back.metadata()))  # the segments are JSON-able


# ------------------------------------------------------------------------ kfjax demo --data


def test_demo_data_psins(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--data", "psins-lasergyro", "--out", str(out), "--no-plot"]) == 0
    text = capsys.readouterr().out
    assert "fine   alignment over 300..1847.18 s" in text
    d = json.loads((out / "demo_data.json").read_text())
    assert d["metadata_heading_deg"] == pytest.approx(90.6)
    assert abs(d["alignment"]["fine"]["heading_deg"] - 90.6) < 1.5
    assert d["navigation"]["nav_start_s"] == 300.0
    assert 500.0 < d["navigation"]["horizontal_max_m"] < 5000.0  # ~0.03 deg/h gyros: km in 25 min
    assert len(d["allan_fit"]["arw_deg_per_sqrt_h"]) == 3


def test_demo_data_imucal_is_multi_position(tmp_path, capsys):
    out = tmp_path / "demo"
    assert cli.main(["demo", "--data", "imucal-ferraris-annotated", "--out", str(out),
                     "--no-plot"]) == 0
    d = json.loads((out / "demo_data.json").read_text())
    mp = d["multi_position"]
    assert mp["method"] == "multi-position" and len(mp["poses"]) == 6
    assert "navigation" not in d
    assert cli.main(["demo", "--data", "no-such-data", "--out", str(out)]) == 2
    assert capsys.readouterr().err.startswith("kfjax: no-such-data: no such file")
