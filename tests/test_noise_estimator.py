"""Noise from the data that separates white noise from motion: per axis the smaller of the variance
of the KF-step means about a line and their Allan variance at the step period, over the stretches
the static detector finds (kfjax.noise.static_detect), the same for ``calibrate`` (JSON
``noise.per_axis``) and ``inspect`` (JSON ``white_noise``).

Before: the shipped laser-gyro log's one metadata segment (the whole 1847 s drive-side log,
disturbances included) gave ``calibrate`` ARW 0.33 / 0.78 / 0.29 deg/sqrt(h) against ``inspect``'s
0.10-0.15; and the variance of the step means read a swaying base as white noise.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import kfjax
from kfjax.core.units import DEG, DEG_PER_SQRT_H
from kfjax.datasets import psins_lasergyro
from kfjax.filter.kf_noise import choose_kalman_noise
from kfjax.noise.inspect import inspect_log
from kfjax.noise.static_detect import white_noise_estimate

TRUE_ARW, TRUE_VRW = 0.05, 50.0  # deg/sqrt(h), micro-g/sqrt(Hz)


def _swaying(seed: int, amplitude_deg: float, period_s: float):
    """A static log (300 s at 100 Hz, rate samples) whose base rocks about body x by
    ``amplitude_deg`` with ``period_s``: the gyro sees the rocking rate, the accelerometer the
    tilted gravity (first order)."""
    log = kfjax.simulate_static(errors=kfjax.ImuErrorModel(arw_deg_per_sqrt_h=TRUE_ARW,
                                                           vrw_ug_per_sqrt_hz=TRUE_VRW),
                                duration_s=300.0, seed=seed, sample_kind="rate")
    omega, f = (np.array(a, np.float64) for a in log.rates())
    w = 2.0 * np.pi / period_s
    angle = amplitude_deg * DEG * np.sin(w * log.t_s)
    omega[:, 0] += amplitude_deg * DEG * w * np.cos(w * log.t_s)
    g = np.linalg.norm(f.mean(axis=0))
    f[:, 1] += g * angle
    f[:, 2] -= 0.5 * g * angle**2
    return dataclasses.replace(log, gyro=omega, accel=f, truth=None)


def _plain_variance_density(log, k: int) -> np.ndarray:
    """The estimator this replaces: the variance of the k-sample means about a line, as a density
    (gyro deg/sqrt(h), 3)."""
    omega = np.asarray(log.rates()[0], np.float64)
    m = omega[: (omega.shape[0] // k) * k].reshape(-1, k, 3).mean(axis=1)
    t = np.arange(m.shape[0]) - (m.shape[0] - 1) / 2
    r = m - m.mean(axis=0)
    r -= np.outer(t, (t @ r) / (t @ t))
    return np.sqrt(r.var(axis=0) * k * log.dt_s) / DEG_PER_SQRT_H


@pytest.mark.parametrize("seed", range(3))
def test_sway_does_not_read_as_white_noise(seed):
    """Rocking of 0.001 deg at a 2 s period (a base on a soft floor): the estimate at 10 Hz
    stays within 8% of the true ARW on every axis; the variance of the means is 20% or more high on
    the rocking axis."""
    log = _swaying(seed, amplitude_deg=0.001, period_s=2.0)
    est = white_noise_estimate(log, segments=[(0.0, 300.0)], rate_hz=10.0)
    np.testing.assert_allclose(est["arw_deg_per_sqrt_h"], TRUE_ARW, rtol=0.08)
    np.testing.assert_allclose(est["vrw_ug_per_sqrt_hz"], TRUE_VRW, rtol=0.08)
    assert _plain_variance_density(log, 10)[0] > 1.2 * TRUE_ARW


def test_white_noise_is_unbiased_over_seeds():
    """No sway: the mean over 5 seeds within 2% of the truth (each 300 s at 10 Hz)."""
    arw = [white_noise_estimate(_swaying(s, 0.0, 2.0), segments=[(0.0, 300.0)],
                                rate_hz=10.0)["arw_deg_per_sqrt_h"] for s in range(5)]
    np.testing.assert_allclose(np.mean(arw, axis=0), TRUE_ARW, rtol=0.02)


def test_calibrate_and_inspect_agree_on_the_laser_gyro_log():
    log = psins_lasergyro()
    _, info = choose_kalman_noise(log, kf_rate_hz=10.0)
    shown = inspect_log(log)["white_noise"]["at_10_hz"]
    assert info["source"] == "data" and info["kf_rate_hz"] == 10.0
    for key in ("arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz"):
        np.testing.assert_allclose(info["per_axis"][key], shown[key], rtol=1e-12)
    # inside the static stretches the detector finds, not the metadata's whole log
    assert info["n_stretches"] > 10
    assert max(info["per_axis"]["arw_deg_per_sqrt_h"]) < 0.2
    assert max(info["per_axis"]["vrw_ug_per_sqrt_hz"]) < 1000.0
