"""An optimiser result's own uncertainty (issue 15 item 6): the Laplace sigma of the biases the
navigation uses against the spread of estimates over seeds, not the KF's sigma; the components F
does not inform listed in ``uninformed`` and withheld by `navigate --biases`; ``max_steps`` counts
iterations for the optimistix solvers too."""

from __future__ import annotations

import json

import numpy as np
import pytest

from kfjax.filter.navigation import BiasCompensation
from kfjax.objective.loss import build_loss_data
from kfjax.optimise import minimise_loss
from kfjax.studies.study import QUICK_SCALE, simulate_study_data, study_noise

SEEDS = (0, 1, 2, 3)


@pytest.fixture(scope="module")
def fits():
    """Direct-form Gauss-Newton on the quick paper-IMU data of four seeds (each its own biases and
    noise; KF and navigation at 2 Hz): the estimate, its sigma and the truth."""
    out = []
    for seed in SEEDS:
        cal, nav, _, x_true = simulate_study_data(seed, "paper", QUICK_SCALE, holdout=False)
        data, cfg = build_loss_data(cal, nav, init="truth", kf_rate_hz=2.0, nav_rate_hz=2.0,
                                    noise=study_noise(cal, "paper"), direct=True)
        res = minimise_loss(data, cfg, "gauss-newton", max_steps=6)
        out.append((res, x_true))
    return out


def test_sigma_against_the_spread_over_seeds(fits):
    """The horizontal accelerometers (what a static horizontal navigation log informs best) are
    within their own sigma: the RMS of (estimate - truth) / sigma over the seeds is between 0.15
    and 2.5 (measured 0.30: conservative here, the Monte-Carlo whitening at Gauss-Newton's
    estimate, which parks the unseen nab_z far out; a residual-scaled Laplace sigma, which takes
    the time-correlated position errors as independent, gives RMS z above 10 on this data).
    nab_z, which a horizontal-position loss cannot see, is uninformed on every seed."""
    z = []
    for res, x_true in fits:
        sig = res.extra["sigma_x"]
        assert "nab_z" in res.extra["uninformed"]
        for i in (3, 4):
            assert "nab_" + "xy"[i - 3] not in res.extra["uninformed"]
            z.append((res.x[i] - x_true[i]) / sig[i])
    rms = float(np.sqrt(np.mean(np.square(z))))
    print("z", np.round(z, 2), "rms", rms)
    assert 0.15 < rms < 2.5


def test_sigma_is_its_own_not_the_kfs(fits):
    res, _ = fits[0]
    assert res.extra["sigma_source"].startswith("the optimiser's own")
    assert "no KF sigma" in res.extra["sigma_source"]
    # the KF's bias prior here is 0.01 deg/h, 50 micro-g; the optimiser's nab_x sigma is the
    # navigation log's, a few micro-g
    assert res.extra["sigma_x"][3] < 10.0
    assert res.extra["x_meaning"].startswith("x (deg/h x3, micro-g x3, body axes) is the "
                                             "optimiser's variable and the biases")


def test_navigate_takes_the_kf_estimate_for_uninformed_components(tmp_path):
    """With the calibration KF's own estimate in the result (``kf_estimate``), an uninformed
    component the KF resolves takes the KF's value and sigma; one it does not resolve stays
    withheld; ``apply_all`` applies the optimiser's values."""
    p = tmp_path / "r.json"
    p.write_text(json.dumps({"method": "levenberg-marquardt",
                             "gyro_bias_deg_per_h": [0.01, 0.02, 0.5],
                             "accel_bias_ug": [10.0, 20.0, 3000.0],
                             "gyro_bias_sigma_deg_per_h": [0.001, 0.001, 0.7],
                             "accel_bias_sigma_ug": [2.0, 2.0, None],
                             "uninformed": ["eps_z", "nab_z"],
                             "kf_estimate": {"gyro_bias_deg_per_h": [0.011, 0.019, 0.007],
                                             "accel_bias_ug": [9.0, 21.0, 400.0],
                                             "gyro_bias_sigma_deg_per_h": [0.002, 0.002, 0.004],
                                             "accel_bias_sigma_ug": [3.0, 3.0, 900.0],
                                             "resolved": [True, True, True, True, True,
                                                          False]}}))
    b = BiasCompensation.from_json_file(p)
    assert b.gyro_bias_deg_per_h == (0.01, 0.02, 0.007) and b.accel_bias_ug == (10.0, 20.0, 0.0)
    assert b.from_kf == ("eps_z",) and [w.split(":")[0] for w in b.withheld] == ["nab_z"]
    assert b.sigma[2] == 0.004 and b.sigma[5] is None
    a = BiasCompensation.from_json_file(p, apply_all=True)
    assert a.gyro_bias_deg_per_h[2] == 0.5 and not a.from_kf and not a.withheld


def test_navigate_withholds_uninformed(tmp_path):
    """A result's ``uninformed`` components are applied as 0 unless apply_all."""
    p = tmp_path / "r.json"
    p.write_text(json.dumps({"method": "levenberg-marquardt",
                             "gyro_bias_deg_per_h": [0.01, 0.02, 0.5],
                             "accel_bias_ug": [10.0, 20.0, 3000.0],
                             "gyro_bias_sigma_deg_per_h": [0.001, 0.001, 0.7],
                             "accel_bias_sigma_ug": [2.0, 2.0, None],
                             "uninformed": ["eps_z", "nab_z"]}))
    b = BiasCompensation.from_json_file(p)
    assert b.gyro_bias_deg_per_h == (0.01, 0.02, 0.0) and b.accel_bias_ug == (10.0, 20.0, 0.0)
    assert [w.split(":")[0] for w in b.withheld] == ["eps_z", "nab_z"]
    assert b.sigma[2] is None and b.sigma[0] == 0.001
    a = BiasCompensation.from_json_file(p, apply_all=True)
    assert a.gyro_bias_deg_per_h[2] == 0.5 and a.accel_bias_ug[2] == 3000.0 and not a.withheld
