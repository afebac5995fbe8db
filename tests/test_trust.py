"""Results a user can trust: a --rotation the data contradict is refused (the gravity of each
static position against the rotation), and the Earth-rate measurement resolves what the analytic
method resolves (x up / x down: the vertical gyro), within its sigma over seeds."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from kfjax.cli import main
from kfjax.core.errors import ConfigError, KfjaxWarning
from kfjax.filter.two_position import calibrate_analytic, calibrate_kf
from kfjax.io.load import save_log
from kfjax.sim import ImuErrorModel, simulate_static


def _err(seed):
    rng = np.random.default_rng(500 + seed)
    return ImuErrorModel(gyro_bias_deg_per_h=tuple(rng.normal(size=3) * 0.01),
                         accel_bias_ug=tuple(rng.normal(size=3) * 50.0),
                         arw_deg_per_sqrt_h=2e-3, vrw_ug_per_sqrt_hz=10.0)


def _pair(seed, rolls=(90.0, -90.0), duration_s=120.0):
    err = _err(seed)
    return [simulate_static(errors=err, seed=10 * seed + k, duration_s=duration_s,
                            roll_deg=rolls[k], heading_deg=20.0) for k in range(2)], err


def test_a_rotation_the_gravity_contradicts_is_refused(tmp_path, capsys):
    """z up then z down (a turn about a horizontal axis): z,180 keeps z up and is refused,
    naming what was given and what the data show; y,180 and x,180 agree with gravity."""
    logs, _ = _pair(0, rolls=(0.0, 180.0), duration_s=60.0)
    with pytest.raises(ConfigError, match=r"z,180 does not match the data.*\+z up.*-z up here"):
        calibrate_analytic(logs, rotations=[("z", 180.0)])
    for ok in (("y", 180.0), ("x", 180.0)):
        calibrate_analytic(logs, rotations=[ok])
    a, b = tmp_path / "a.mcap", tmp_path / "b.mcap"
    save_log(a, logs[0])
    save_log(b, logs[1])
    assert main(["calibrate", str(a), str(b), "--method", "kf", "--rotation", "z,180"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "z,180 does not match the data" in err[0]


def test_rotations_are_written_as_pairs_or_strings_and_mistakes_are_named():
    """The library's ``rotations``: ``[("y", 180.0)]`` and the command line's ``["y,180"]`` give
    the same calibration; a string in place of the list, a pair too long, a bad axis or angle
    raise a ConfigError that says how to write it (not a TypeError from inside)."""
    logs, _ = _pair(0, rolls=(0.0, 180.0), duration_s=60.0)
    a = calibrate_analytic(logs, rotations=[("y", 180.0)])
    b = calibrate_analytic(logs, rotations=["y,180"])
    c = calibrate_analytic(logs, rotations=[(np.array([0.0, 1.0, 0.0]), "180")])
    np.testing.assert_array_equal(a.x_scaled, b.x_scaled)
    np.testing.assert_allclose(a.x_scaled, c.x_scaled, rtol=0, atol=1e-12)
    for bad, msg in (("y,180", "must be a list"), ([("y", 180.0, 1.0)], "per gap"),
                     (["y;180"], "AXIS,ANGLE_DEG"), ([("w", 180.0)], "rotation axis"),
                     ([("y", "half")], "must be a number"), ([("y", float("nan"))], "finite")):
        with pytest.raises(ConfigError, match=msg):
            calibrate_analytic(logs, rotations=bad)


def test_earth_rate_resolves_the_vertical_gyro_of_x_up_x_down():
    """Separate x-up / x-down logs: the velocity-only KF leaves the x gyro (vertical in both) at
    its prior; with the Earth-rate measurement it is resolved, within 2 sigma of the analytic
    estimate, and every resolved component is within 3 sigma of the truth (5 seeds)."""
    dev_analytic, z_truth = [], []
    for seed in range(5):
        logs, err = _pair(seed)
        truth = np.concatenate([err.gyro_bias_deg_per_h, err.accel_bias_ug])
        analytic = calibrate_analytic(logs, rotations=[("y", 180.0)]).gyro_bias_deg_per_h[0]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", KfjaxWarning)
            vel = calibrate_kf(logs, rotations=[("y", 180.0)], kf_rate_hz=10.0).to_dict()
            est = calibrate_kf(logs, rotations=[("y", 180.0)], kf_rate_hz=10.0,
                               measurements="velocity+earth-rate")
        d = est.to_dict()
        assert vel["resolution"]["eps_x"] == "not resolved"
        assert d["resolution"]["eps_x"] == "resolved"
        sig = np.concatenate([est.gyro_bias_sigma_deg_per_h, est.accel_bias_sigma_ug])
        dev_analytic.append((est.gyro_bias_deg_per_h[0] - analytic) / sig[0])
        resolved = np.array([d["resolution"][n] == "resolved" for n in d["resolution"]])
        z_truth.extend(((est.x_scaled - truth) / sig)[resolved].tolist())
    print("x gyro - analytic (sigma):", np.round(dev_analytic, 2))
    print("resolved components - truth (sigma): max", np.max(np.abs(z_truth)))
    assert np.all(np.abs(dev_analytic) <= 2.0)
    assert np.all(np.abs(z_truth) <= 3.0)


@pytest.mark.parametrize("axis", ["y", "z"])
def test_poses_the_metadata_do_not_link_still_count_as_positions(axis):
    """Static segments with roll and pitch but no heading and no rotation segment between them
    (imucal's poses placed by hand) cannot be linked from the metadata; the positions are then
    counted from the gyro's turn between them, or, with the turn cut out of the log, from the
    measured up direction.  Before, every such log was called "one static position"."""
    import dataclasses

    from kfjax.filter.positions import distinct_positions
    from kfjax.sim import simulate_two_position

    log = simulate_two_position(errors=_err(1), seed=1, static1_s=20.0, rotation_s=10.0,
                                static2_s=20.0, rotation_axis=axis, rate_hz=50.0)
    statics = [dataclasses.replace(s, heading_deg=None) for s in log.segments
               if s.kind == "static"]
    assert len(statics) == 2
    unlinked = dataclasses.replace(log, segments=tuple(statics))
    assert distinct_positions(unlinked) == 2
    # the turn cut out: the second pose follows the first at once (no rows for the gyro)
    a, b = (log.slice_time(s.start_s, s.end_s) for s in statics)
    shift = b.t_s[0] - a.t_s[-1] - log.dt_s
    cut = dataclasses.replace(
        log, t_s=np.concatenate([a.t_s, b.t_s - shift]),
        gyro=np.concatenate([a.gyro, b.gyro]), accel=np.concatenate([a.accel, b.accel]),
        segments=(dataclasses.replace(statics[0]),
                  dataclasses.replace(statics[1], start_s=statics[1].start_s - shift,
                                      end_s=statics[1].end_s - shift)))
    # about z the up direction does not change: with no turn left in the log, one position
    assert distinct_positions(cut) == (2 if axis == "y" else 1)
    # one pose held twice, unlinked: one position
    same = dataclasses.replace(log, segments=(statics[0], dataclasses.replace(
        statics[0], name="again", start_s=statics[0].start_s + 10.0)))
    assert distinct_positions(same) == 1
