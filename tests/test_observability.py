"""The PWCS observability analysis (kfjax.filter.observability): the paper's Section 2 figures,
the rank against NumPy's SVD rank of the plain stripped observability matrix, the degree of
observability against the structure of the model, and the ``kfjax observability`` command."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kfjax.cli import main
from kfjax.core.errors import ConfigError
from kfjax.filter.observability import (
    STATE_NAMES,
    analyse_positions,
    observability_matrix,
    static_model,
)
from kfjax.filter.two_position import RESOLVED_SIGMA_RATIO

LAT = np.deg2rad(34.2)


def _rot(axis, deg):
    a = np.deg2rad(deg)
    c, s = np.cos(a), np.sin(a)
    i = "xyz".index(axis)
    R = np.eye(3)
    j, k = [m for m in range(3) if m != i]
    R[j, j], R[j, k], R[k, j], R[k, k] = c, -s, s, c
    return R


def test_one_position_the_papers_rank_and_unobservable_states():
    """Level, heading 0: the classic static model (horizontal velocity) has rank 7 (the paper's
    figure); the filter's full zero-velocity update adds dv_U and nab_U (rank 9).  The states the
    data leave inseparable are the paper's five: nab_E, nab_N, eps_E, eps_N, eps_U (body x, y, z
    at heading 0)."""
    horiz = analyse_positions([np.eye(3)], LAT, measurements="horizontal-velocity")
    full = analyse_positions([np.eye(3)], LAT, measurements="velocity")
    assert horiz.rank == 7 and horiz.rank_per_position == [7]
    assert full.rank == 9
    not_alone = {"eps_x", "eps_y", "eps_z", "nab_x", "nab_y"}
    assert not_alone <= set(full.unobservable)
    assert {"dv_E", "dv_N", "dv_U", "nab_z"}.isdisjoint(full.unobservable)
    assert set(full.degree_of_observability) == set(STATE_NAMES)


@pytest.mark.parametrize("measurements", ["velocity", "velocity+earth-rate"])
def test_two_positions_about_the_vertical(measurements):
    """180 deg about z: every state observable (rank 12); eps_z, whose only coupling is the Earth
    rate's slow rotation of the attitude error, is the weakest gyro bias (the paper: "11 except
    eps_U"); the x and y gyro biases separated."""
    C1 = _rot("z", 30.0)
    res = analyse_positions([C1, C1 @ _rot("z", 180.0)], LAT, measurements=measurements)
    assert res.rank == 12 and res.rank_per_position == [9, 9]
    d = res.degree_of_observability
    assert d["eps_z"] < min(d["eps_x"], d["eps_y"])
    assert all(v > 0.0 for v in d.values())


@pytest.mark.parametrize("seed", range(4))
def test_rank_equals_numpy_on_the_plain_matrix(seed):
    """The Krylov rank equals NumPy's SVD rank of the unscaled stripped observability matrix for
    random attitudes, one to three positions (where the plain SVD is well conditioned enough)."""
    rng = np.random.default_rng(seed)
    for n_pos in (1, 2, 3):
        Cs = []
        for _ in range(n_pos):
            q = rng.normal(size=4)
            q /= np.linalg.norm(q)
            w, x, y, z = q
            Cs.append(np.array(
                [[1 - 2 * (y * y + z * z), 2 * (x * y - w * z), 2 * (x * z + w * y)],
                 [2 * (x * y + w * z), 1 - 2 * (x * x + z * z), 2 * (y * z - w * x)],
                 [2 * (x * z - w * y), 2 * (y * z + w * x), 1 - 2 * (x * x + y * y)]]))
        for meas in ("velocity", "horizontal-velocity"):
            O = np.vstack([observability_matrix(*static_model(C, LAT, 0.0, meas)) for C in Cs])
            res = analyse_positions(Cs, LAT, measurements=meas)
            assert res.rank == np.linalg.matrix_rank(O), (n_pos, meas)


def test_bad_measurements():
    with pytest.raises(ConfigError, match="measurements"):
        analyse_positions([np.eye(3)], LAT, measurements="position")


def test_cli_scenario_json_and_separate_logs(tmp_path, capsys):
    out = tmp_path / "obs.json"
    assert main(["observability", "two-position", "--set", "rotation_axis=z", "--set",
                 "errors=none", "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["rank"] == 12 and res["rank_per_position"] == [9, 9]
    assert set(res["degree_of_observability"]) == set(STATE_NAMES)
    d = res["degree_of_observability"]
    assert d["eps_z"] < min(d["eps_x"], d["eps_y"])
    # one static log: one position
    static = tmp_path / "static.mcap"
    assert main(["simulate", "static", "--out", str(static), "--set", "duration_s=60",
                 "--set", "errors=none"]) == 0
    assert main(["observability", str(static), "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["rank"] == 9 and res["rank_per_position"] == [9]
    # two separate static logs, z up then z down, linked by --rotation y,180 (and z,180, which
    # the gravity of the second log contradicts, refused)
    flipped = tmp_path / "flipped.mcap"
    assert main(["simulate", "static", "--out", str(flipped), "--set", "duration_s=60",
                 "--set", "roll_deg=180", "--set", "errors=none"]) == 0
    assert main(["observability", str(static), str(flipped), "--rotation", "z,180"]) == 2
    assert main(["observability", str(static), str(flipped), "--rotation", "y,180",
                 "--json", str(out)]) == 0
    res = json.loads(out.read_text())
    assert res["rank"] == 12 and res["rank_per_position"] == [9, 9]
    printed = capsys.readouterr().out
    assert "rank 12 of 12" in printed
    with pytest.raises(SystemExit):
        main(["observability", str(static), "--measurements", "position"])


def test_kf_resolution_labels_and_the_one_position_warning():
    """calibrate_kf labels each component resolved / weak / not resolved from its posterior sigma
    over its prior (resolved: <= 0.25; observable_* = resolved): a turn about z resolves the x and
    y biases and leaves eps_z at its prior.  Two static logs with no turn between them are one
    position: the result warns and names what it does not resolve."""
    import warnings

    from kfjax.core.errors import KfjaxWarning
    from kfjax.filter.two_position import calibrate_kf
    from kfjax.sim import ImuErrorModel, simulate_static, simulate_two_position

    err = ImuErrorModel(gyro_bias_deg_per_h=(0.01, -0.02, 0.015), accel_bias_ug=(100, -50, 80),
                        arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=10.0)
    log = simulate_two_position(errors=err, seed=1, static1_s=100.0, rotation_s=18.0,
                                static2_s=100.0)
    with warnings.catch_warnings():
        warnings.simplefilter("error", KfjaxWarning)
        d = calibrate_kf(log, kf_rate_hz=10.0).to_dict()
    assert d["resolution"]["eps_x"] == "resolved" and d["resolution"]["nab_x"] == "resolved"
    assert d["resolution"]["eps_z"] == "not resolved"
    assert d["observable_gyro"] == [d["resolution"][n] == "resolved"
                                    for n in ("eps_x", "eps_y", "eps_z")]
    assert all((d["sigma_over_prior"][n] <= RESOLVED_SIGMA_RATIO)
               == (d["resolution"][n] == "resolved")
               for n in d["resolution"])
    static = simulate_static(errors=err, seed=2, duration_s=120.0)
    with pytest.warns(KfjaxWarning, match="one static position.*not resolved: .*eps_x"):
        calibrate_kf([static, static], rotations=[("z", 0.0)], kf_rate_hz=10.0)


# --------------------------------------------------------------------------------------------
# the systematic-calibration models (kfjax.filter.systematic) over rotation sequences


def _sequence(turns, C0=None):
    """Attitudes of the positions of a continuous sequence of body-axis turns."""
    Cs = [np.eye(3) if C0 is None else C0]
    for axis, deg in turns:
        Cs.append(Cs[-1] @ _rot(axis, deg))
    return Cs


THREE_AXIS_TURNS = [("x", 90), ("x", 90), ("y", 90), ("y", 90), ("z", 90), ("x", 90),
                    ("z", 180), ("y", 90), ("z", 90), ("x", 180)]


def test_two_positions_resolve_no_scale_factor_structurally():
    from kfjax.filter.observability import analyse_sequence

    for model in ("accel", "full"):
        res = analyse_sequence(_sequence([("z", 180)]), LAT, model=model)
        assert {"accel_scale_x", "accel_scale_y", "accel_scale_z"} <= set(res.unobservable)
        assert len(res.state_names) == {"accel": 21, "full": 27}[model]


def test_three_axis_resolves_every_state_and_full30_three_fewer():
    from kfjax.filter.observability import analyse_sequence

    Cs = _sequence(THREE_AXIS_TURNS)
    assert analyse_sequence(Cs, LAT, model="accel").unobservable == []
    assert analyse_sequence(Cs, LAT, model="full").unobservable == []
    r30 = analyse_sequence(Cs, LAT, model="full30")
    assert r30.rank == 27
    assert {"gyro_mis_xy", "gyro_mis_yx", "accel_mis_xy", "accel_mis_yx"} <= set(r30.unobservable)


def test_cli_model_option(tmp_path, capsys):
    out = tmp_path / "obs.json"
    assert main(["observability", "two-position", "--set", "rotation_axis=z", "--model", "accel",
                 "--json", str(out)]) == 0
    d = json.loads(out.read_text())
    assert d["model"] == "accel" and d["n_states"] == 21
    assert "accel_scale_z" in d["unobservable"]
    assert "model accel" in capsys.readouterr().out
