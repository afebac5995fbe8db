"""Schemes designed by gradient (:mod:`kfjax.filter.scheme_design`, issue 18 item 5).

- the predicted covariance on the filter's own grid equals the systematic KF's final covariance
  on a noise-free log of the same scheme (six-position, 50 Hz, KF at 10 Hz, model ``full``):
  every sigma to 1e-4 relative (measured 1.3e-5; 1.8e-3 at 10 Hz, where the hand-held 90 deg/s
  turns make the per-sample quadrature of the filter and of the prediction differ);
- the design's gradient (design grid: turn angles, dwell shares) against central finite
  differences of the same cost, to 1e-4 relative;
- design steps lower the cost and the result is a scheme that round-trips through the scheme
  file.
"""

from __future__ import annotations

import json

import jax.numpy as jnp
import numpy as np
import pytest

from kfjax.core.errors import ConfigError
from kfjax.core.units import DEG
from kfjax.filter import scheme_design as sd
from kfjax.filter.cal_data import cal_data_from_logs
from kfjax.filter.systematic import SystematicConfig, SystematicPrior, systematic_filter_jit
from kfjax.sim import PSINS_SITE, ImuErrorModel, load_scheme, scheme, simulate_scheme

GRID = (3, 3, 2)


def test_predicted_covariance_equals_the_filters():
    sch = scheme("six-position")
    noise = sd.default_noise()
    prior = SystematicPrior()
    rate = 50.0
    log = simulate_scheme(sch, errors=ImuErrorModel.none(), rate_hz=rate)
    data = cal_data_from_logs([log], 5, jnp.asarray(sch.attitudes()[0]))
    res = systematic_filter_jit(data, noise, jnp.asarray(prior.state_sigma("full")),
                                SystematicConfig(model="full", kf_decimation=5))
    s_kf = np.sqrt(np.diag(np.asarray(res.P)))
    s_pred = np.sqrt(np.diag(np.asarray(
        sd.predicted_covariance(sch, "full", noise, prior, imu_rate_hz=rate))))
    np.testing.assert_allclose(s_pred, s_kf, rtol=1e-4)
    # the scale and misalignment states moved well below their prior (the check is not vacuous)
    assert np.max(s_pred[12:] / prior.state_sigma("full")) < 0.5


def _small():
    base = scheme("six-position")
    return base.with_times(dwell_s=6.0, initial_dwell_s=12.0)


def test_gradient_against_finite_differences():
    # the design's own compiled cost and gradient (shared with the next test): d cost / d u of
    # the turn angles and the dwells' shares, against central differences of the same cost
    start = _small()
    layout, p = sd.scheme_params(start)
    b = sd._Bounds(budget_s=start.duration_s, min_dwell_s=2.0, min_initial_dwell_s=10.0,
                   min_turn_s=1.0, max_rate=90.0 * DEG, design_angles=True)
    psig = jnp.asarray(SystematicPrior().state_sigma("accel"))
    vg = sd._value_and_grad(None, p.angle_rad, layout.C0, layout.axes, layout.frames, b, "accel",
                            sd.default_noise(), psig, None, 20.0, GRID, 10.0, PSINS_SITE[0],
                            PSINS_SITE[2])
    u = {"angle": p.angle_rad + 0.1, "share": jnp.linspace(-0.5, 0.5, len(start.steps) + 1)}
    c, g = vg(u)
    for key, i, h in (("angle", 0, 1e-5), ("angle", 3, 1e-5), ("share", 0, 1e-4),
                      ("share", 4, 1e-4)):
        def at(d, key=key, i=i):
            return float(vg({**u, key: u[key].at[i].add(d)})[0])
        fd = (at(h) - at(-h)) / (2 * h)
        an = float(g[key][i])
        assert an != 0.0
        assert abs(an - fd) <= 1e-4 * abs(fd), (key, i, an, fd)


def test_design_lowers_the_cost_and_exports(tmp_path):
    start = _small()
    r = sd.design_scheme(start, "accel", steps=8, learning_rate=0.1, grid=GRID, refine=0,
                         budget_s=start.duration_s, max_rate_deg_s=90.0)
    assert r.cost_history[-1] < r.cost_history[0]
    assert min(r.cost_history) < 0.98 * r.cost_history[0]
    assert r.scheme.n_positions == start.n_positions
    assert abs(r.scheme.duration_s - start.duration_s) < 0.1 * len(start.steps) + 0.2
    path = tmp_path / "designed.json"
    path.write_text(json.dumps(r.scheme.to_dict()))
    back = load_scheme(path)
    assert back == r.scheme
    log = simulate_scheme(back, errors=ImuErrorModel.none(), rate_hz=10.0)
    assert log.n_samples == round(back.duration_s * 10)
    with pytest.raises(ConfigError, match="budget_s"):
        sd.design_scheme(start, "accel", steps=1, grid=GRID, budget_s=20.0, max_rate_deg_s=90.0)
    with pytest.raises(ConfigError, match="model"):
        sd.predicted_covariance(start, "biases")
    with pytest.raises(ConfigError, match="whole number of KF steps"):
        sd.predicted_covariance(start.with_times(dwell_s=6.05), "accel")
