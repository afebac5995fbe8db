"""Imports that catch mistakes (issue 15 item 7): each mistake a user makes when importing a log
is refused by ``kfjax import ...`` (run in-process) with exit status 2 and one line
``kfjax: ...`` naming the likely unit or the fix, and the same data imported correctly are
accepted.  Negative numbers are values in every list-valued option.  No JAX compilation.

The logs are built by hand (a level static IMU at 34 deg N, heading 40 deg: gravity on z plus
Earth rate, white noise), a navigation-grade gyro and a MEMS one (a bias of half a deg/s), or
come from kfjax's simulator and the shipped data sets, which must still import.
"""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest
from helpers import noisy_static_rates

from kfjax import cli
from kfjax.core.units import DEG, G0_M_PER_S2

LAT_DEG = 34.0
G_LOCAL = 9.7966
RATE = 64.0
TO_DEG_S = 1.0 / DEG
TO_DEG_H = 3600.0 / DEG
#: A MEMS gyro's turn-on bias (rad/s): 0.54 deg/s, about 130 x Earth rate.
MEMS_BIAS = np.array([0.3, -0.4, 0.2]) * DEG
HEADER = ["t", "gx", "gy", "gz", "ax", "ay", "az"]


def _static(n=2000, rate_hz=RATE, grade="nav", seed=0):
    """``(t, gyro rad/s, accel m/s^2)`` of a level static IMU (RFU), stamps in s."""
    nav = grade == "nav"
    t, gyro, accel = noisy_static_rates(n, rate_hz, lat_deg=LAT_DEG, g=G_LOCAL, seed=seed,
                                        gyro_noise=1e-6 if nav else 0.05 * DEG,
                                        accel_noise=1e-3 if nav else 0.02)
    return t, gyro + (MEMS_BIAS if grade == "mems" else 0.0), accel


def _write_csv(path, t, gyro, accel, header=HEADER, edit=None, prefix=""):
    """Write the columns (``repr`` numbers); ``edit(rows)`` may change the text rows."""
    rows = [",".join(repr(float(v)) for v in r) for r in np.column_stack([t, gyro, accel])]
    if edit is not None:
        edit(rows)
    path.write_text(prefix + ",".join(header) + "\n" + "\n".join(rows) + "\n")
    return path


def _import_csv_argv(path, out, gyro_unit="rad/s", accel_unit="m/s^2", *extra,
                     time_column="t"):
    argv = ["import", "csv", str(path), "--out", str(out), "--gyro-unit", gyro_unit,
            "--accel-unit", accel_unit, "--latitude-deg", str(LAT_DEG)]
    if time_column is not None:
        argv += ["--time-column", time_column]
    return argv + list(extra)


def _refused(capsys, argv, *needles):
    """``kfjax ARGV`` exits 2 with one line ``kfjax: ...`` holding every needle."""
    assert cli.main(argv) == 2
    out, err = capsys.readouterr()
    assert err.startswith("kfjax: ") and err.count("\n") == 1, err
    assert "warning" not in err, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err.strip()


def _accepted(capsys, argv):
    """``kfjax ARGV`` exits 0, prints its summary and no warning."""
    assert cli.main(argv) == 0
    out, err = capsys.readouterr()
    assert out.startswith("wrote ") and err == "", (out, err)
    return out


# ------------------------------------------------------------------------------ gyro unit

#: (grade, the unit the numbers are in, the unit stated) -> the unit the message names.
GYRO_MISLABELS = [
    ("nav", "deg/s", "deg/h"),   # 1/3600: 0.00028 x Earth rate
    ("nav", "rad/s", "deg/s"),   # 1/57.3: 0.017 x Earth rate
    ("nav", "rad/s", "deg/h"),   # 1/206265
    ("nav", "deg/h", "deg/s"),   # x3600: 0.26 rad/s
    ("nav", "deg/h", "rad/s"),   # x206265: 15 rad/s
    ("nav", "deg/s", "rad/s"),   # x57.3, pointing like Earth rate
    ("mems", "deg/s", "deg/h"),  # 0.54 deg/h = 0.036 x Earth rate: below any gyro at rest
    ("mems", "deg/s", "rad/s"),  # 0.54 "rad/s": implausible at rest
]
_TO_UNIT = {"rad/s": 1.0, "deg/s": TO_DEG_S, "deg/h": TO_DEG_H}


@pytest.mark.parametrize("grade,true_unit,stated", GYRO_MISLABELS)
def test_gyro_unit_mislabel_refused_naming_the_unit(tmp_path, capsys, grade, true_unit, stated):
    t, g, a = _static(grade=grade)
    p = _write_csv(tmp_path / "g.csv", t, g * _TO_UNIT[true_unit], a)
    out = tmp_path / "o.mcap"
    err = _refused(capsys, _import_csv_argv(p, out, stated), "gyro", f"labelled {stated}",
                   f"--gyro-unit {true_unit}", f"stated unit {stated}")
    # the likely unit is the first one named
    assert err.index(f"--gyro-unit {true_unit}") == err.index("--gyro-unit")
    assert not out.exists()
    _accepted(capsys, _import_csv_argv(p, out, true_unit))  # the right unit imports


@pytest.mark.parametrize("grade", ["nav", "mems"])
@pytest.mark.parametrize("unit", ["rad/s", "deg/s", "deg/h"])
def test_gyro_right_unit_accepted(tmp_path, capsys, grade, unit):
    t, g, a = _static(grade=grade)
    p = _write_csv(tmp_path / "g.csv", t, g * _TO_UNIT[unit], a)
    _accepted(capsys, _import_csv_argv(p, tmp_path / "o.mcap", unit))


def test_gyro_increments_mislabelled(tmp_path, capsys):
    t, g, a = _static()
    dt = 1.0 / RATE
    p = _write_csv(tmp_path / "inc.csv", t, g * dt * TO_DEG_S, a * dt)  # deg per sample
    out = tmp_path / "o.mcap"
    _refused(capsys, _import_csv_argv(p, out, "rad", "m/s"), "labelled rad", "--gyro-unit deg")
    q = _write_csv(tmp_path / "inc_rad.csv", t, g * dt, a * dt)  # rad per sample
    _refused(capsys, _import_csv_argv(q, out, "deg", "m/s"), "labelled deg", "--gyro-unit rad")
    _accepted(capsys, _import_csv_argv(p, out, "deg", "m/s"))
    _accepted(capsys, _import_csv_argv(q, out, "rad", "m/s"))


def test_gyro_somewhat_below_earth_rate_warns_naming_the_unit(tmp_path, capsys):
    # a MEMS bias of 2 deg/s in deg/s, stated deg/h: 0.13 x Earth rate.  A tactical gyro whose
    # bias partly cancels Earth rate can read that much too, so it is a warning, not a refusal
    t, g, a = _static(grade="mems")
    g = g - MEMS_BIAS + np.array([1.2, -1.5, 0.5]) * DEG
    p = _write_csv(tmp_path / "g.csv", t, g * TO_DEG_S, a)
    assert cli.main(_import_csv_argv(p, tmp_path / "o.mcap", "deg/h")) == 0
    err = capsys.readouterr().err
    assert err.startswith("kfjax: warning: ") and err.count("\n") == 1, err
    assert "x Earth rate" in err and "--gyro-unit deg/s" in err


def test_gyro_reading_zero_is_refused(tmp_path, capsys):
    t, g, a = _static()
    p = _write_csv(tmp_path / "z.csv", t, np.zeros_like(g), a)
    _refused(capsys, _import_csv_argv(p, tmp_path / "o.mcap"), "reads exactly 0")


# ----------------------------------------------------------------------- accelerometer unit


def test_accel_unit_mislabels(tmp_path, capsys):
    t, g, a = _static()
    out = tmp_path / "o.mcap"
    in_g = _write_csv(tmp_path / "g.csv", t, g, a / G0_M_PER_S2)
    _refused(capsys, _import_csv_argv(in_g, out, "rad/s", "m/s^2"), "accel", "in g?",
             "--accel-unit g")
    _accepted(capsys, _import_csv_argv(in_g, out, "rad/s", "g"))
    in_si = _write_csv(tmp_path / "si.csv", t, g, a)
    _refused(capsys, _import_csv_argv(in_si, out, "rad/s", "g"), "accel", "in m/s^2?",
             "labelled g", "--accel-unit m/s^2")
    _accepted(capsys, _import_csv_argv(in_si, out, "rad/s", "m/s^2"))


# ------------------------------------------------------------------------------ time stamps


@pytest.mark.parametrize("unit,factor,offset", [("ms", 1e3, 0.0), ("us", 1e6, 5e6),
                                                ("ns", 1e9, 1.7e18)])
def test_time_column_in_other_units(tmp_path, capsys, unit, factor, offset):
    t, g, a = _static()
    p = _write_csv(tmp_path / "t.csv", offset + t * factor, g, a)
    out = tmp_path / "o.mcap"
    # without --time-unit (s): 64 Hz in ms reads as 0.064 Hz
    _refused(capsys, _import_csv_argv(p, out), "time column 't'", "not an IMU rate",
             f"they look like {unit} (64 Hz)", f"--time-unit {unit}")
    # with a stated rate too: the unit that reconciles them is named
    _refused(capsys, _import_csv_argv(p, out, "rad/s", "m/s^2", "--rate-hz", "64"),
             f"--time-unit {unit}")
    text = _accepted(capsys, _import_csv_argv(p, out, "rad/s", "m/s^2", "--time-unit", unit))
    assert "64 Hz" in text and "31.2 s" in text


def test_time_column_in_s_stated_ms(tmp_path, capsys):
    t, g, a = _static(rate_hz=200.0)
    p = _write_csv(tmp_path / "t.csv", t, g, a)
    _refused(capsys, _import_csv_argv(p, tmp_path / "o.mcap", "rad/s", "m/s^2", "--time-unit",
                                      "us"), "not an IMU rate", "--time-unit s")
    # 50 Hz increments with stamps in s stated as ms: 50 kHz is an IMU rate, so the increments
    # read 1000 x gravity; the time unit is named, not only the accelerometer's
    t, g, a = _static(rate_hz=50.0)
    p = _write_csv(tmp_path / "i.csv", t, g / 50.0, a / 50.0)
    _refused(capsys, _import_csv_argv(p, tmp_path / "o.mcap", "rad", "m/s", "--kind",
                                      "increment", "--time-unit", "ms"),
             "1000 x gravity", "time stamps in s labelled ms", "--time-unit s")
    _accepted(capsys, _import_csv_argv(p, tmp_path / "o.mcap", "rad", "m/s", "--kind",
                                       "increment"))


def test_rate_hz_against_stamps_is_one_line_naming_both(tmp_path, capsys):
    t, g, a = _static()
    p = _write_csv(tmp_path / "t.csv", t, g, a)
    out = tmp_path / "o.mcap"
    err = _refused(capsys, _import_csv_argv(p, out, "rad/s", "m/s^2", "--rate-hz", "100"),
                   "--rate-hz 100 disagrees", "(64 Hz)", "drop --rate-hz")
    assert "gap" not in err and "missing" not in err
    _accepted(capsys, _import_csv_argv(p, out, "rad/s", "m/s^2", "--rate-hz", "64"))


def test_any_log_with_a_rate_its_stamps_disagree_with_names_both_rates():
    # (ROS 2 and native MCAP imports reach only the validation)
    from kfjax.core.errors import DataError
    from kfjax.io.data import ImuLog
    from kfjax.io.validate import validate_log

    t, g, a = _static()
    log = ImuLog(t_s=t, gyro=g, accel=a, kind="rate", rate_hz=100.0,
                 latitude_rad=math.radians(LAT_DEG), longitude_rad=0.0, height_m=0.0,
                 source="x.mcap")
    with pytest.raises(DataError) as info:
        validate_log(log)
    msg = str(info.value)
    assert "(64 Hz, gaps left out) disagrees with the stated rate 100 Hz" in msg, msg
    assert "gaps in all" not in msg and "missing" not in msg


def test_non_integer_rate_with_jitter_accepted(tmp_path, capsys):
    t, g, a = _static(rate_hz=64.05)
    t = t + 2e-4 * np.random.default_rng(1).standard_normal(t.shape)  # 1.3 % of a period
    p = _write_csv(tmp_path / "t.csv", t, g, a)
    out = tmp_path / "o.mcap"
    assert "64.05 Hz" in _accepted(capsys, _import_csv_argv(p, out))
    for stated in ("64.05", "64"):  # 0.08 % off: within the 1 % the validation allows
        _accepted(capsys, _import_csv_argv(p, out, "rad/s", "m/s^2", "--rate-hz", stated))


def test_npz_time_unit_and_rate_checks(tmp_path, capsys):
    t, g, a = _static()
    p = tmp_path / "x.npz"
    np.savez(p, t_s=t * 1e3, gyro=g, accel=a)
    argv = ["import", "npz", str(p), "--out", str(tmp_path / "o.mcap"), "--gyro-unit", "rad/s",
            "--accel-unit", "m/s^2", "--latitude-deg", "34"]
    _refused(capsys, argv, "t_s", "--time-unit ms")
    _accepted(capsys, argv + ["--time-unit", "ms"])
    _refused(capsys, argv + ["--time-unit", "ms", "--rate-hz", "100"], "--rate-hz 100 disagrees",
             "(64 Hz)")
    np.savez(p, t_s=t, gyro=g, accel=a, rate_hz=100.0)
    _refused(capsys, argv, "the file's rate_hz entry 100 Hz disagrees", "(64 Hz)")


# -------------------------------------------------------------------------- swapped columns


@pytest.mark.parametrize("kind", ["rate", "increment"])
def test_swapped_gyro_and_accel_columns(tmp_path, capsys, kind):
    t, g, a = _static()
    units = ("rad/s", "m/s^2")
    if kind == "increment":
        g, a, units = g / RATE, a / RATE, ("rad", "m/s")
    p = _write_csv(tmp_path / "s.csv", t, a, g)  # the accelerometer in the gyro columns
    out = tmp_path / "o.mcap"
    err = _refused(capsys, _import_csv_argv(p, out, *units), "columns are swapped?",
                   "give --gyro-columns ax,ay,az --accel-columns gx,gy,gz")
    assert "--accel-unit" not in err
    _accepted(capsys, _import_csv_argv(p, out, *units, "--gyro-columns", "ax,ay,az",
                                       "--accel-columns", "gx,gy,gz"))


def test_swapped_npz_arrays(tmp_path, capsys):
    t, g, a = _static()
    p = tmp_path / "x.npz"
    np.savez(p, t_s=t, gyro=a, accel=g)
    _refused(capsys, ["import", "npz", str(p), "--out", str(tmp_path / "o.mcap"), "--gyro-unit",
                      "rad/s", "--accel-unit", "m/s^2", "--latitude-deg", "34"],
             "swapped?", "gyro <-> accel")


# ------------------------------------------------ blank fields, bad fields, line numbers


def _blank(k, col):
    def edit(rows):
        fields = rows[k].split(",")
        fields[col] = ""
        rows[k] = ",".join(fields)
    return edit


def test_blank_field_refused_with_line_and_column_like_nan(tmp_path, capsys):
    t, g, a = _static()
    out = tmp_path / "o.mcap"
    k = 41  # sample 41 (from 0) is line 43: line 1 is the header
    p = _write_csv(tmp_path / "b.csv", t, g, a, edit=_blank(k, 2))
    err = _refused(capsys, _import_csv_argv(p, out), "line 43, column 3 ('gy') is blank",
                   "refused, as NaN is")
    assert "write NaN" not in err
    # the same value as NaN: refused too, naming the same line
    g2 = g.copy()
    g2[k, 1] = np.nan
    q = _write_csv(tmp_path / "n.csv", t, g2, a)
    _refused(capsys, _import_csv_argv(q, out), "gyro sample 41", "line 43 of the file", "NaN")
    # a word and a short row
    r = _write_csv(tmp_path / "w.csv", t, g, a,
                   edit=lambda rows: rows.__setitem__(9, rows[9].replace(",", ",abc,", 1)))
    _refused(capsys, _import_csv_argv(r, out), "line 11", "'abc', not a number")
    s = _write_csv(tmp_path / "s.csv", t, g, a,
                   edit=lambda rows: rows.__setitem__(5, ",".join(rows[5].split(",")[:4])))
    _refused(capsys, _import_csv_argv(s, out), "line 7 has 4 fields but the header has 7",
             "column 5 ('ax') is missing")


def test_line_numbers_count_comments_and_blank_lines(tmp_path, capsys):
    t, g, a = _static()
    out = tmp_path / "o.mcap"
    t2 = t.copy()
    t2[100] = t2[98]  # time goes backwards at sample 100

    def edit(rows):
        rows.insert(50, "")  # a blank line: no row, but a line
    p = _write_csv(tmp_path / "c.csv", t2, g, a, edit=edit, prefix="# a note\n# another\n")
    # 2 comment lines, the header (line 3), samples 0..49 on lines 4..53, a blank line 54,
    # sample 100 on line 105
    _refused(capsys, _import_csv_argv(p, out), "time goes backwards at sample 100",
             "line 105 of the file")
    # numpy.savetxt style: the header is the last comment line
    q = tmp_path / "sv.csv"
    g3 = g.copy()
    g3[7, 2] = np.inf
    np.savetxt(q, np.column_stack([t, g3, a]), delimiter=",", fmt="%.17g",
               header="made by numpy\n" + ",".join(HEADER))
    _refused(capsys, _import_csv_argv(q, out), "gyro sample 7", "line 10 of the file", "Inf")


def test_psins_bad_row_names_its_line(tmp_path, capsys):
    header = ("% PSINS-format SIMU log file.\n\n"
              "1.0 2.0 -30.0 0.0 0.0 0.0\n"
              "34.0 108.0 100.0 5.0 10.0 9.780327\n"
              "0.1 0.1 0.1 125.0 125.0 125.0\n")
    rows = ["0 0 2 0 0 80"] * 300
    rows[20] = "0 0 x 0 0 80"
    p = tmp_path / "bad.imu"
    p.write_text(header + "\n".join(rows) + "\n")
    # 5 header lines (a comment, a blank line, 3 header rows): row 20 is line 26
    _refused(capsys, ["import", "psins", str(p), "--out", str(tmp_path / "o.mcap")], "line 26",
             "column 3 is 'x'")
    rows[20] = "0 0 2 0 0"
    p.write_text(header + "\n".join(rows) + "\n")
    _refused(capsys, ["import", "psins", str(p), "--out", str(tmp_path / "o.mcap")], "line 26",
             "5 numbers, the rows before have 6")


# ------------------------------------------------------------- real and simulated data pass


@pytest.mark.parametrize("name", ["psins-lasergyro", "imucal-ferraris",
                                  "imucal-ferraris-annotated"])
def test_shipped_datasets_import_without_warnings(name, capsys):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert cli.main(["import", "mcap", name]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("checked") and err == ""


def test_imucal_csv_and_psins_text_import(tmp_path, capsys, imucal_example_csv,
                                          psins_lasergyro_imu):
    _accepted(capsys, ["import", "csv", str(imucal_example_csv), "--out",
                       str(tmp_path / "a.mcap"), "--gyro-unit", "deg/s", "--accel-unit",
                       "m/s^2", "--rate-hz", "102.4", "--latitude-deg", "49.58"])
    _accepted(capsys, ["import", "psins", str(psins_lasergyro_imu), "--out",
                       str(tmp_path / "b.mcap")])


def _scenarios():
    from kfjax import sim

    mems = sim.paper_error_model().with_biases(gyro_bias_deg_per_h=[1100.0, -1400.0, 700.0],
                                               accel_bias_ug=[5000.0, -3000.0, 8000.0])
    yield "static", sim.simulate_static(duration_s=60.0, errors=sim.paper_error_model())
    yield "static-perfect", sim.simulate_static(duration_s=60.0, errors=sim.ImuErrorModel.none(),
                                                sample_kind="rate")
    yield "static-mems", sim.simulate_static(duration_s=60.0, errors=mems, roll_deg=90.0)
    for axis in ("x", "y", "z", "-y"):
        yield f"two-position-{axis}", sim.simulate_two_position(
            static1_s=40.0, rotation_s=10.0, static2_s=40.0, rotation_axis=axis,
            errors=sim.psins_error_model(), rate_hz=102.4)
    yield "two-position-mems", sim.simulate_two_position(
        static1_s=40.0, rotation_s=10.0, static2_s=40.0, rotation_axis="y", errors=mems)
    cal, nav = sim.simulate_paper(calibration_duration_s=100.0, navigation_duration_s=40.0)
    yield "paper-calibration", cal
    yield "paper-navigation", nav
    yield "psins-two-position", sim.simulate_psins_two_position(static1_s=40.0, static2_s=40.0)
    yield "field-long", sim.simulate_field("field-long", scale=0.05)


def test_simulated_scenarios_import_through_csv_and_npz(tmp_path, capsys):
    """Every simulated scenario, exported without kfjax's metadata (CSV: t_s in s, SI units;
    npz: arrays only) and imported with the units stated, is accepted, without a warning."""
    for name, log in _scenarios():
        units = ("rad/s", "m/s^2") if log.kind == "rate" else ("rad", "m/s")
        lat = f"{log.latitude_rad / DEG!r}"
        if log.n_samples <= 20_000:
            p = _write_csv(tmp_path / f"{name}.csv", log.t_s, log.gyro, log.accel)
            _accepted(capsys, ["import", "csv", str(p), "--out", str(tmp_path / "c.mcap"),
                               "--gyro-unit", units[0], "--accel-unit", units[1],
                               "--time-column", "t", "--latitude-deg", lat])
        q = tmp_path / f"{name}.npz"
        np.savez(q, t_s=log.t_s, gyro=log.gyro, accel=log.accel)
        text = _accepted(capsys, ["import", "npz", str(q), "--out", str(tmp_path / "n.mcap"),
                                  "--gyro-unit", units[0], "--accel-unit", units[1],
                                  "--latitude-deg", lat, "--rate-hz", f"{log.rate_hz!r}"])
        assert f"{log.n_samples} samples" in text, name


# ------------------------------------------------------------ negative numbers in options

NEGATIVE_VALUES = ["-0.0063,0.01,-0.02,1,2,3", "-0.02,0.02", "-1e-3,2E-3", "-.5,.5", "-5",
                   "-33.9", "-y,180", "-x,-90.5"]


def test_negative_values_are_values_in_every_leaf_parser():
    """In every sub-command's parser a value that starts with '-' and is a number, a list of
    numbers or a signed axis with numbers is read as a value, not as an option."""
    from kfjax.cli import NUMBER_LIST, _leaf_parsers, build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    leaves = [leaf for cmd in dict.fromkeys(sub.choices.values()) for leaf in _leaf_parsers(cmd)]
    assert len(leaves) > 15
    for leaf in leaves:
        assert leaf._negative_number_matcher is NUMBER_LIST, leaf.prog
        assert not leaf._has_negative_number_optionals, leaf.prog
        for v in NEGATIVE_VALUES:
            assert leaf._parse_optional(v) is None, (leaf.prog, v)  # None: a value
    for not_a_value in ("-h", "--x", "-y", "-", "--", "-1,a", "-inf"):
        assert not NUMBER_LIST.match(not_a_value), not_a_value


@pytest.mark.parametrize("argv,dest,value", [
    (["loss", "a.mcap", "b.mcap", "--x", "-0.0063,0.01,-0.02,1,2,3"], "x",
     "-0.0063,0.01,-0.02,1,2,3"),
    (["sweep", "a.mcap", "b.mcap", "--axis", "0", "--span", "-0.02,0.02"], "span", "-0.02,0.02"),
    (["sweep", "a.mcap", "b.mcap", "--axis", "0", "--span", "0,1", "--axis2", "1", "--span2",
      "-1e-3,2e-3"], "span2", "-1e-3,2e-3"),
    (["sweep", "a.mcap", "b.mcap", "--axis", "0", "--span", "0,1", "--x0",
      "-0.01,0,0,-100,0,0"], "x0", "-0.01,0,0,-100,0,0"),
    (["calibrate", "a.mcap", "--method", "kf", "--bias-prior", "-1,2"], "bias_prior", "-1,2"),
    (["calibrate", "a.mcap", "--method", "kf", "--rotation", "-y,180"], "rotation", ["-y,180"]),
    (["calibrate", "a.mcap", "b.mcap", "--method", "kf", "--rotation", "z,-90"], "rotation",
     ["z,-90"]),
    (["observability", "two-position", "--rotation", "-z,90"], "rotation", ["-z,90"]),
    (["observability", "two-position", "--set", "rotation_axis=-1,0,1"], "sets",
     ["rotation_axis=-1,0,1"]),
    (["simulate", "static", "--out", "s.mcap", "--set", "gyro_bias_deg_per_h=-1,2,-3"], "sets",
     ["gyro_bias_deg_per_h=-1,2,-3"]),
    (["import", "csv", "a.csv", "--out", "b.mcap", "--gyro-unit", "rad/s", "--accel-unit", "g",
      "--latitude-deg", "-33.9", "--longitude-deg", "-70.5", "--height-m", "-5"],
     "longitude_deg", -70.5),
])
def test_negative_values_in_each_list_option(argv, dest, value):
    from kfjax.cli import build_parser

    args = build_parser().parse_args(argv)
    assert getattr(args, dest) == value


def test_import_help_names_the_mistakes_it_catches(capsys):
    for fmt in ("csv", "npz"):
        with pytest.raises(SystemExit) as info:
            cli.main(["import", fmt, "--help"])
        assert info.value.code == 0
        text = " ".join(capsys.readouterr().out.split())
        for needle in ("Mistakes caught", "--time-unit", "swapped", "blank", "count from 1"):
            assert needle in text, (fmt, needle)
