"""The path a user takes, as a matrix: simulated logs written as a user's CSV (deg/s and g, a time
column in s or ms, no kfjax metadata comments, so no truth, no segments, no site), imported with
``kfjax import csv``, calibrated with ``kfjax calibrate --method kf`` on the defaults, and judged
against the simulated truth that the CSV no longer carries.

Cases: continuous two-position logs turning about x, y and z; separate static logs with a turn
between them (about z; and x up, then x down); one position only; a non-integer IMU rate; stamps in
ms.  Each checks that the accelerometer biases the turn separates (those off the rotation axis) are
resolved and that every resolved component lies within 3 sigma of the truth.  The logs of the
integer-rate cases have one shape (220 s at 50 Hz), so the filter compiles once for them.
"""

from __future__ import annotations

import json
import warnings
from pathlib import Path

import numpy as np
import pytest

from kfjax import ImuErrorModel, simulate_static, simulate_two_position
from kfjax.cli import main
from kfjax.core.units import DEG, DEG_PER_H, G0_M_PER_S2, UG

RATE_HZ = 50.0
#: A navigation-grade IMU with some noise (ARW deg/sqrt(h), VRW micro-g/sqrt(Hz)).
NOISE = dict(arw_deg_per_sqrt_h=2e-3, vrw_ug_per_sqrt_hz=10.0)
NAMES = ("eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")


def _errors(seed: int) -> ImuErrorModel:
    rng = np.random.default_rng(100 + seed)
    return ImuErrorModel(gyro_bias_deg_per_h=tuple(rng.normal(size=3) * 0.01),
                         accel_bias_ug=tuple(rng.normal(size=3) * 100.0), **NOISE)


def _truth(log) -> np.ndarray:
    return np.concatenate([np.asarray(log.truth.gyro_bias_rad_per_s) / DEG_PER_H,
                           np.asarray(log.truth.accel_bias_m_per_s2) / UG])


def write_user_csv(path: Path, log, *, time_unit: str = "s") -> list[str]:
    """``log`` as a user's logger writes it: ``t,gx,gy,gz,ax,ay,az`` in s (or ms), deg/s and g,
    nothing else.  Returns the ``kfjax import csv`` options that read it."""
    omega, f = (np.asarray(a, np.float64) for a in log.rates())
    t = np.asarray(log.t_s, np.float64) * (1000.0 if time_unit == "ms" else 1.0)
    table = np.column_stack([t, omega / DEG, f / G0_M_PER_S2])
    np.savetxt(path, table, delimiter=",", fmt="%.17g", header="t,gx,gy,gz,ax,ay,az",
               comments="")
    return ["--gyro-columns", "gx,gy,gz", "--accel-columns", "ax,ay,az", "--gyro-unit", "deg/s",
            "--accel-unit", "g", "--time-column", "t", "--time-unit", time_unit,
            "--latitude-deg", f"{float(log.latitude_rad) / DEG:.12g}",
            "--longitude-deg", f"{float(log.longitude_rad) / DEG:.12g}",
            "--height-m", f"{float(log.height_m):.12g}"]


def _user_files(tmp_path: Path, logs, time_unit: str = "s") -> list[str]:
    out = []
    for k, log in enumerate(logs):
        csv = tmp_path / f"log{k}.csv"
        opts = write_user_csv(csv, log, time_unit=time_unit)
        assert "kfjax" not in csv.read_text()[:200]  # nothing of kfjax's metadata
        mcap = tmp_path / f"log{k}.mcap"
        assert main(["import", "csv", str(csv), "--out", str(mcap), *opts]) == 0
        out.append(str(mcap))
    return out


def _case(name: str, seed: int):
    """``(logs, calibrate options, accelerometer components the turn must separate)``."""
    err = _errors(seed)
    if name.startswith("turn-"):
        axis = name[-1]
        log = simulate_two_position(errors=err, seed=seed, static1_s=100.0, rotation_s=20.0,
                                    static2_s=100.0, rotation_axis=axis, rate_hz=RATE_HZ)
        off_axis = {"x": ("nab_y", "nab_z"), "y": ("nab_x", "nab_z"), "z": ("nab_x", "nab_y")}
        return [log], [], off_axis[axis]
    if name == "separate-z180":  # two static logs, heading 20 then 200 deg
        logs = [simulate_static(errors=err, seed=10 * seed + k, duration_s=110.0,
                                heading_deg=20.0 + 180.0 * k, rate_hz=RATE_HZ) for k in range(2)]
        return logs, ["--rotation", "z,180"], ("nab_x", "nab_y")
    if name == "x-up-x-down":  # roll -90 puts body x up, +90 down; y,180 turns one into the other
        logs = [simulate_static(errors=err, seed=10 * seed + k, duration_s=110.0,
                                roll_deg=(-90.0, 90.0)[k], heading_deg=20.0, rate_hz=RATE_HZ)
                for k in range(2)]
        return logs, ["--rotation", "y,180"], ("nab_x", "nab_z")
    if name == "one-position":
        return [simulate_static(errors=err, seed=seed, duration_s=220.0, rate_hz=RATE_HZ)], [], ()
    raise ValueError(name)


def _calibrate(tmp_path: Path, paths: list[str], opts: list[str], capsys) -> tuple[dict, str]:
    js = tmp_path / "result.json"
    assert main(["calibrate", *paths, "--method", "kf", *opts, "--json", str(js)]) == 0
    return json.loads(js.read_text()), capsys.readouterr().err


def _check_against_the_analysis(res: dict, paths: list[str], opts: list[str]) -> None:
    """What the KF calls resolved, the structural analysis of the same (stripped) data does not
    call unobservable (kfjax.filter.observability, positions found in the data as calibrate finds
    them)."""
    import kfjax
    from kfjax.filter.observability import analyse_logs
    from kfjax.filter.positions import positions_from_data

    logs = [kfjax.load_log(p) for p in paths]
    rot = [(opts[1].split(",")[0], float(opts[1].split(",")[1]))] if opts else None
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", kfjax.KfjaxWarning)
        found = positions_from_data(logs)
    unobservable = set(analyse_logs(found, rot).unobservable)
    resolved = {n for n in NAMES if res["resolution"][n] == "resolved"}
    assert not resolved & unobservable, (resolved, unobservable)


def _check_against_truth(res: dict, truth: np.ndarray, must_resolve) -> None:
    x = np.array(res["gyro_bias_deg_per_h"] + res["accel_bias_ug"])
    sig = res["gyro_bias_sigma_deg_per_h"] + res["accel_bias_sigma_ug"]
    assert res["init"] == "fine"  # no truth in the file: the user's default
    assert res["consistency"]["verdict"] in ("consistent", "conservative")
    for name in must_resolve:
        assert res["resolution"][name] == "resolved", (name, res["resolution"])
    resolved = [k for k, n in enumerate(NAMES) if res["resolution"][n] == "resolved"]
    assert resolved
    for k in resolved:
        assert abs(x[k] - truth[k]) <= 3.0 * sig[k], (NAMES[k], x[k], truth[k], sig[k])


@pytest.mark.parametrize("name", ["turn-x", "turn-y", "turn-z", "separate-z180", "x-up-x-down"])
def test_user_csv_calibrates_to_the_truth(name, tmp_path, capsys):
    logs, opts, must = _case(name, seed=len(name))
    paths = _user_files(tmp_path, logs)
    res, _ = _calibrate(tmp_path, paths, opts, capsys)
    _check_against_truth(res, _truth(logs[0]), must)
    _check_against_the_analysis(res, paths, opts)


def test_one_position_calibrates_with_a_warning_naming_what_it_cannot_resolve(tmp_path, capsys):
    logs, opts, _ = _case("one-position", seed=3)
    paths = _user_files(tmp_path, logs)
    res, err = _calibrate(tmp_path, paths, opts, capsys)
    _check_against_the_analysis(res, paths, opts)  # (nab_z: resolved, and observable)
    warned = [ln for ln in err.splitlines() if "one static position" in ln]
    assert len(warned) == 1
    unresolved = [n for n in NAMES if res["resolution"][n] != "resolved"]
    # one position cannot separate the horizontal accelerometer biases from the tilt
    assert {"nab_x", "nab_y"} <= set(unresolved)
    assert all(n in warned[0] for n in unresolved)
    _check_against_truth(res, _truth(logs[0]), ())


def test_non_integer_rate_and_ms_stamps(tmp_path, capsys):
    """64.05 Hz with its stamps in ms (the imucal logger's kind of rate)."""
    err = _errors(7)
    log = simulate_two_position(errors=err, seed=7, static1_s=100.0, rotation_s=20.0,
                                static2_s=100.0, rotation_axis="y", rate_hz=64.05)
    paths = _user_files(tmp_path, [log], time_unit="ms")
    res, _ = _calibrate(tmp_path, paths, [], capsys)
    assert res["kf_rate_hz"] == pytest.approx(64.05 / 6)
    _check_against_truth(res, _truth(log), ("nab_x", "nab_z"))


@pytest.mark.parametrize("name", ["turn-x", "turn-y", "turn-z"])
def test_vel_noise_auto_is_the_default_and_makes_the_nis_consistent(name, tmp_path, capsys):
    """The default zero-velocity noise (``auto``: R from the data's VRW) puts the mean NIS inside
    its 95 % bounds, the estimates within 3 sigma of the truth; PSINS' fixed 0.01 m/s at 100 Hz
    (``--vel-noise 0.01``) leaves the filter conservative (mean NIS near 0.01)."""
    logs, opts, must = _case(name, seed=len(name))
    paths = _user_files(tmp_path, logs)
    res, _ = _calibrate(tmp_path, paths, [*opts, "--vel-noise", "0.01"], capsys)
    assert res["consistency"]["verdict"] == "conservative"
    assert res["consistency"]["nis_mean"] < 0.1
    assert res["noise"]["vel_noise_rule"] == "given"
    auto, _ = _calibrate(tmp_path, paths, opts, capsys)
    lo, hi = auto["consistency"]["nis_bounds"]
    assert auto["consistency"]["verdict"] == "consistent" and lo <= auto["consistency"]["nis_mean"] <= hi
    assert auto["noise"]["vel_noise_rule"].startswith("0.05 x")
    _check_against_truth(auto, _truth(logs[0]), must)


def test_relinearisations_option(tmp_path, capsys):
    """``--relinearisations`` reaches the JSON (default 1); 0 is the paper's single pass, whose
    estimate of the resolved components agrees within a sigma on this noisy log; a negative
    count is refused by the parser."""
    logs, opts, must = _case("turn-y", seed=len("turn-y"))
    paths = _user_files(tmp_path, logs)
    res1, _ = _calibrate(tmp_path, paths, opts, capsys)
    res0, _ = _calibrate(tmp_path, paths, [*opts, "--relinearisations", "0"], capsys)
    assert (res1["relinearisations"], res0["relinearisations"]) == (1, 0)
    x1 = np.array(res1["gyro_bias_deg_per_h"] + res1["accel_bias_ug"])
    x0 = np.array(res0["gyro_bias_deg_per_h"] + res0["accel_bias_ug"])
    sig = np.array(res1["gyro_bias_sigma_deg_per_h"] + res1["accel_bias_sigma_ug"])
    for k in (NAMES.index(n) for n in must):
        assert abs(x1[k] - x0[k]) <= sig[k], (NAMES[k], x1[k], x0[k], sig[k])
    with pytest.raises(SystemExit):
        main(["calibrate", *paths, "--method", "kf", "--relinearisations", "-1"])
    assert "non-negative" in capsys.readouterr().err
