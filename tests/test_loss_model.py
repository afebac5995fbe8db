"""F over the larger theta (issue 18 item 4): biases, scale factors and misalignments.

External facts: the sensor model ``y = (I + K) x + b`` (kfjax.core.sensor_errors) is linear, so
its exact inverse applied to a noise-free log simulated with it gives the error-free increments
and F at the true theta equals F of the error-free log; a central difference of a smooth function
agrees with its derivative to O(h^2).  Logs are small (the turntable-3axis scheme with 2 s dwells
and 3 s turns at 10 Hz, 57 s the navigation from the true attitude in F's direct form.
"""

from __future__ import annotations

import dataclasses

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from kfjax import sim
from kfjax.core.errors import ConfigError
from kfjax.filter import systematic
from kfjax.filter.kalman import KalmanNoise
from kfjax.objective import theta as T
from kfjax.objective.loss import build_loss_data, loss, loss_and_grad_jit, loss_jit
from kfjax.optimise import minimise_loss
from kfjax.sim import ImuErrorModel

GYRO_B, ACCEL_B = (0.05, -0.08, 0.06), (50.0, -80.0, 30.0)
# representable in the full model: the accelerometer misalignment lower-triangular
SENSOR = dict(gyro_scale_ppm=(300.0, -200.0, 150.0), accel_scale_ppm=(-250.0, 400.0, 100.0),
              gyro_misalignment_arcsec=(20.0, -15.0, 10.0, 30.0, -25.0, 5.0),
              accel_misalignment_arcsec=(0.0, 0.0, 8.0, 0.0, 60.0, -30.0))
ARW_DEG_PER_SQRT_H, VRW_UG_PER_SQRT_HZ = 0.002, 5.0
TRUTH = T.from_sensor_errors("full", GYRO_B, ACCEL_B, **SENSOR)
KW = dict(rate_hz=10.0, latitude_deg=40.0)


def _scheme(turn_s=3.0):
    return sim.scheme("turntable-3axis").with_times(dwell_s=2.0, turn_s=turn_s, initial_dwell_s=2.0)


def _data(log):
    # the simulator's white noise as the KF's (the Laplace sigma rests on the noise model)
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=ARW_DEG_PER_SQRT_H,
                                   vrw_ug_per_sqrt_hz=VRW_UG_PER_SQRT_HZ)
    return build_loss_data(log, log, init="truth", kf_rate_hz=None, nav_rate_hz=None,
                           direct=True, checkpoint=None, noise=noise)


@pytest.fixture(scope="module")
def clean():
    s = _scheme()
    biased = ImuErrorModel(gyro_bias_deg_per_h=GYRO_B, accel_bias_ug=ACCEL_B)
    return (_data(sim.simulate_scheme(s, errors=ImuErrorModel.none(), **KW)),
            _data(sim.simulate_scheme(s, errors=dataclasses.replace(biased, **SENSOR), **KW)))


@pytest.fixture(scope="module")
def noisy():
    err = ImuErrorModel(gyro_bias_deg_per_h=GYRO_B, accel_bias_ug=ACCEL_B,
                        arw_deg_per_sqrt_h=ARW_DEG_PER_SQRT_H,
                        vrw_ug_per_sqrt_hz=VRW_UG_PER_SQRT_HZ, **SENSOR)
    # the scheme's own 9 s turns: the 3 s turns' mechanisation error at 10 Hz (7e-3 m of F, not in
    # the noise model) would bias a misalignment by 3.9 sigma
    return [_data(sim.simulate_scheme(_scheme(turn_s=9.0), errors=err, seed=k, **KW))
            for k in (1, 2)]


def test_layout_is_the_systematic_filters():
    assert T.THETA_MODELS == {"biases": 6, "accel": 15, "full": 21}
    for m in T.MODELS:
        assert T.theta_names(m)[6:] == systematic.state_names(m)[12:]
        assert len(T.theta_units(m)) == len(T.theta_scale_si(m)) == T.THETA_MODELS[m]
    back = T.to_sensor_errors(TRUTH)
    assert back["gyro_scale_ppm"] == pytest.approx(SENSOR["gyro_scale_ppm"], abs=1e-9)
    assert back["accel_misalignment_arcsec"] == pytest.approx(
        SENSOR["accel_misalignment_arcsec"], abs=1e-9)
    with pytest.raises(ConfigError, match="theta has 7 components"):
        T.model_for_size(7)


def test_zero_K_is_the_six_bias_F_and_the_true_theta_the_error_free_one(clean):
    (d0, cfg), (d1, _) = clean
    x6 = jnp.asarray(TRUTH[:6])
    for m in ("full",):
        th = jnp.concatenate([x6, jnp.zeros(T.THETA_MODELS[m] - 6)])
        assert abs(float(loss_jit(th, d1, cfg)) - float(loss_jit(x6, d1, cfg))) < 1e-12
    # noise-free: F at the true theta is F of the error-free log (the mechanisation's own error in
    # the 3 s turns at 10 Hz: 7.0e-3 m both); the biases alone leave the scale factors and
    # misalignments (4.3 m in the 57 s log)
    f_ref = float(loss_jit(jnp.zeros(6), d0, cfg))
    f_true = float(loss_jit(jnp.asarray(TRUTH), d1, cfg))
    assert abs(f_true - f_ref) < 1e-9, (f_true, f_ref)
    assert float(loss_jit(x6, d1, cfg)) > 300 * f_ref


def test_through_the_kf_with_zero_K_equals_the_six_bias_F(clean):
    (_, _), (d1, cfg) = clean
    cfg_kf = dataclasses.replace(cfg, direct=False)
    x6 = jnp.asarray(TRUTH[:6]) * 0.5
    f6 = float(loss_jit(x6, d1, cfg_kf))
    f21 = float(loss_jit(jnp.concatenate([x6, jnp.zeros(15)]), d1, cfg_kf))
    assert abs(f21 - f6) < 1e-9 * max(f6, 1.0), (f21, f6)


def test_gradient_against_central_differences(clean):
    (_, _), (d1, cfg) = clean
    th = jnp.asarray(0.5 * TRUTH)
    _, g = loss_and_grad_jit(th, d1, cfg)
    g = np.asarray(g)
    h = 1e-2  # scaled units (deg/h, micro-g, ppm, arcsec): F is smooth on that scale
    E = h * jnp.eye(th.size)
    f = np.asarray(jax.jit(jax.vmap(loss, in_axes=(0, None, None)), static_argnums=2)(
        jnp.concatenate([th + E, th - E]), d1, cfg))
    fd = (f[: th.size] - f[th.size:]) / (2 * h)
    err = np.abs(fd - g)
    # relative to the gradient's norm (components span 6 decades: nab against gyro_scale;
    # measured 5.3e-9 of it, per component 2.5e-10 to 1.5e-6 of its own value, nab_z the largest)
    assert np.max(err) < 1e-6 * np.linalg.norm(g), (err.max(), np.linalg.norm(g))


@pytest.fixture(scope="module")
def fits(noisy):
    (d1, cfg), _ = noisy
    return {m: minimise_loss(d1, cfg, "gauss-newton", model=m, max_steps=20,
                             diagnose=m == "full") for m in ("biases", "full")}


def test_gauss_newton_recovers_what_F_informs_and_generalises(noisy, fits):
    (_, cfg), (d2, _) = noisy
    full = fits["full"]
    th, sig = np.asarray(full.extra["theta"]), full.extra["sigma_x"]
    assert full.extra["theta_names"] == list(T.theta_names("full")) and len(th) == 21
    np.testing.assert_array_equal(full.x, th[:6])
    unin = set(full.extra["uninformed"])
    # a rotating log informs the gyro scale factors and all six gyro misalignments; the
    # accelerometer scale factors act along gravity (the vertical channel) but in the turns
    # (measured: uninformed the three accel scale factors; the gyro biases (prior 0.1 deg/h) at
    # 0.06-0.08 deg/h, above half their prior, in a 57 s log)
    assert {"accel_scale_x", "accel_scale_y", "accel_scale_z"} <= unin
    assert not unin & {n for n in T.theta_names("full") if n.startswith("gyro_")}
    informed = [i for i, n in enumerate(T.theta_names("full")) if n not in unin]
    z = np.array([(th[i] - TRUTH[i]) / sig[i] for i in informed])
    # each informed component within 3 sigma (measured max |z| 1.97, nab_x; the gyro scale
    # factors to 2-5 ppm, the misalignments to 0.3-0.9 arcsec)
    assert np.all(np.abs(z) < 3.0), dict(zip([T.theta_names("full")[i] for i in informed], z))
    # the held-out log (another noise seed): F of the full fit against the biases-only fit
    # (measured 0.049 m against 0.668 m; F at the true theta there 0.103 m)
    f_full = float(loss_jit(jnp.asarray(th), d2, cfg))
    f_bias = float(loss_jit(jnp.asarray(fits["biases"].x), d2, cfg))
    assert f_full < 0.5 * f_bias, (f_full, f_bias)


def test_levenberg_marquardt_and_the_accel_model(noisy, fits):
    (d1, cfg), (d2, _) = noisy
    res = minimise_loss(d1, cfg, "levenberg-marquardt", model="accel", max_steps=10,
                        diagnose=False)
    # the accel model (15) on a log with gyro scale factors and misalignments too: it cannot fit
    # those, F only decreases from the start
    assert len(res.extra["theta"]) == 15 and res.loss_m < 0.5 * res.loss_history_m[0]
    with pytest.raises(ConfigError, match="map fits the six biases"):
        minimise_loss(d1, cfg, "map", model="full")
    with pytest.raises(ConfigError, match="model must be one of"):
        minimise_loss(d1, cfg, "gauss-newton", model="full30")


def test_cli_model_option_for_the_optimisers(tmp_path):
    from kfjax.cli import main

    # --model is the KF's or F's theta; map and the closed-form methods refuse it (before reading)
    missing = str(tmp_path / "none.mcap")
    for method in ("map", "two-position-analytic", "multi-position"):
        assert main(["calibrate", missing, "--nav", missing, "--method", method,
                     "--model", "full"]) == 2
