"""`kfjax calibrate --method <optimiser>`: the JSON keys the issue names, --holdout, --plot,
--fd, --direct, --learn-noise, and one-line errors (exit 2) on bad options."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kfjax.cli import main

PAPER_SHORT = ["--set", "rate_hz=10", "--set", "static1_s=141", "--set", "rotation_s=18",
               "--set", "static2_s=141", "--set", "navigation_duration_s=600"]


@pytest.fixture(scope="module")
def logs(tmp_path_factory):
    d = tmp_path_factory.mktemp("opt")
    assert main(["simulate", "paper", "--out", str(d / "a"), "--seed", "3", *PAPER_SHORT]) == 0
    # a second log of another site, and one of another rate, for the --holdout checks
    assert main(["simulate", "paper", "--out", str(d / "far"), "--seed", "3", *PAPER_SHORT,
                 "--set", "latitude_deg=50"]) == 0
    assert main(["simulate", "paper", "--out", str(d / "fast"), "--seed", "3",
                 *PAPER_SHORT[:-4], "--set", "rate_hz=20", "--set",
                 "navigation_duration_s=600"]) == 0
    return d


def _cal(d):
    return [str(d / "a" / "calibration.mcap"), "--nav", str(d / "a" / "navigation.mcap"),
            "--kf-rate-hz", "2"]


@pytest.mark.parametrize("method,extra", [("adagrad-fd", ["--fd", "sequential"]),
                                          ("levenberg-marquardt", []),
                                          ("map", [])])
def test_calibrate_optimiser_json(logs, tmp_path, method, extra, capsys):
    out, png = tmp_path / "r.json", tmp_path / "r.png"
    # the same IMU's own navigation log as the held-out one (same site and rate)
    rc = main(["calibrate", *_cal(logs), "--method", method, "--max-steps", "4", *extra,
               "--holdout", str(logs / "a" / "navigation.mcap"), "--json", str(out),
               "--plot", str(png)])
    assert rc == 0
    r = json.loads(out.read_text())
    for key in ("method", "gyro_bias_deg_per_h", "accel_bias_ug", "loss_m", "nav_rmse_m",
                "wall_time_s", "init", "truth", "loss_history_m", "evaluations", "iterations",
                "termination", "holdout_rmse_m"):
        assert key in r, key
    assert set(r["evaluations"]) == {"loss", "gradient", "jacobian"}
    assert r["method"] == method and r["iterations"] == len(r["loss_history_m"]) - 1
    assert r["iterations"] <= 4
    stdout = capsys.readouterr().out
    # --max-steps counts iterations (moves from the start) for every solver
    assert f"in {r['iterations']} iterations" in stdout
    if "max_steps" in r["termination"]:
        assert r["iterations"] == 4
    # the optimiser's own sigma (never the KF's), what F does not inform, what x is
    assert r["sigma_source"].startswith("the optimiser's own")
    assert set(r["uninformed"]) <= {"eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z"}
    assert "nab_z" in r["uninformed"] or method == "map"
    assert "x_meaning" in r and "1-sigma (the optimiser's own" in stdout
    # held out on the fitted log itself: the same number as nav_rmse_m
    assert r["holdout_rmse_m"] == pytest.approx(r["nav_rmse_m"], rel=1e-9)
    if method == "adagrad-fd":
        assert r["evaluations"]["loss"] == 7 * 4 + 1 and r["fd"] == "sequential"
    if method in ("levenberg-marquardt", "map"):
        assert r["jacobian"]["rank"] >= 1
    if method == "map":
        assert "prior_x" in r["map"] and "gyro_bias_sigma_deg_per_h" in r
        # the fit moves off its prior (the KF) where the navigation log informs a direction: the
        # result is not the iterate of least F (the start), which map's objective trades away
        x = np.array(r["gyro_bias_deg_per_h"] + r["accel_bias_ug"])
        moved = np.abs(x - np.array(r["map"]["prior_x"])) / np.array(r["map"]["prior_sigma"])
        assert moved.max() > 1e-3, moved
    assert png.stat().st_size > 10_000
    assert method in stdout
    # the result is what `kfjax navigate --biases` applies
    nav_json = tmp_path / "nav.json"
    assert main(["navigate", str(logs / "a" / "navigation.mcap"), "--biases", str(out),
                 "--json", str(nav_json)]) == 0
    nav_r = json.loads(nav_json.read_text())
    assert np.isfinite(nav_r["horizontal_rmse_m"])
    # the components F does not inform are not applied: the calibration KF's own estimate
    # stands where the KF resolves them (kf_estimate, written by the methods through the KF),
    # else 0
    withheld = [w.split(":")[0] for w in nav_r["biases"]["withheld"]]
    from_kf = nav_r["biases"]["from_kf_estimate"]
    assert set(r["uninformed"]) <= set(withheld) | set(from_kf)
    kf = r["kf_estimate"]
    kf_x = kf["gyro_bias_deg_per_h"] + kf["accel_bias_ug"]
    names = ("eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")
    applied = nav_r["biases"]["gyro_bias_deg_per_h"] + nav_r["biases"]["accel_bias_ug"]
    for n in r["uninformed"]:
        i = names.index(n)
        if n in from_kf:
            assert kf["resolved"][i] and applied[i] == pytest.approx(kf_x[i], rel=1e-12)
        else:
            assert applied[i] == 0.0 and not kf["resolved"][i]


def test_calibrate_direct_and_learn_noise(logs, tmp_path):
    out = tmp_path / "d.json"
    assert main(["calibrate", *_cal(logs), "--method", "gauss-newton", "--max-steps", "3",
                 "--direct", "--json", str(out)]) == 0
    assert json.loads(out.read_text())["direct"] is True
    out = tmp_path / "n.json"
    assert main(["calibrate", *_cal(logs), "--method", "adagrad", "--max-steps", "2",
                 "--learn-noise", "--json", str(out)]) == 0
    assert set(json.loads(out.read_text())["learned_log_noise"]) == {"arw", "vrw"}


@pytest.mark.parametrize("args,message", [
    (["--method", "newton"], "unknown --method"),
    (["--method", "gd", "--max-steps", "0"], "--max-steps"),
    (["--method", "adagrad", "--direct", "--learn-noise"], "--learn-noise"),
    (["--method", "map", "--holdout", "far"], "another site"),
    (["--method", "map", "--holdout", "fast"], "rate"),
])
def test_bad_options_one_line_exit_2(logs, capsys, args, message):
    args = [str(logs / a / "navigation.mcap") if a in ("far", "fast") else a for a in args]
    rc = main(["calibrate", *_cal(logs), *args])
    err = capsys.readouterr().err
    assert rc == 2
    assert err.startswith("kfjax: ") and err.count("\n") == 1 and message in err
    assert "Traceback" not in err


def test_optimiser_needs_nav(logs, capsys):
    assert main(["calibrate", str(logs / "a" / "calibration.mcap"), "--method", "bfgs"]) == 2
    assert "--nav" in capsys.readouterr().err


def test_negative_number_lists_are_values():
    """``--x -0.0063,...`` (a value that starts with a minus sign) is read as the value, as
    ``--x=-0.0063,...`` is, not refused with 'expected one argument'."""
    from kfjax.cli import build_parser

    args = build_parser().parse_args(["loss", "a.mcap", "b.mcap", "--x", "-0.0063,0.01,-0.02,1,2,3"])
    assert args.x == "-0.0063,0.01,-0.02,1,2,3"
    args = build_parser().parse_args(["sweep", "a.mcap", "b.mcap", "--axis", "0",
                                      "--span", "-0.02,0.02"])
    assert args.span == "-0.02,0.02"
