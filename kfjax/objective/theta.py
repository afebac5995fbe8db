"""The layout of F's theta beyond the six biases: scale factors and misalignments.

One flat float64 vector per model, in human (scaled) units, stated once here::

    theta = [eps_x, eps_y, eps_z (deg/h), nab_x, nab_y, nab_z (micro-g),
             gyro terms (ppm, arcsec), accel terms (ppm, arcsec)]

the bias part exactly the six-bias theta of :func:`kfjax.loss`, then the entries of the two error
matrices ``K = diag(s) + M`` of :mod:`kfjax.core.sensor_errors` (``y = (I + K) x + b``; scale
factors in ppm, misalignments in arcsec, ``M[i, j]`` named ``ij`` in the order xy, xz, yx, yz,
zx, zy) that each model estimates, named and ordered as the systematic-calibration KF's states
(:func:`kfjax.filter.systematic.state_names` after its 12 navigation/bias states):

- ``"biases"`` (6): the paper's six biases; F's original path, bit for bit.
- ``"accel"`` (6 + 9 = 15): ``accel_scale_x..z`` then ``accel_mis_xy, xz, yx, yz, zx, zy``.
- ``"full"`` (6 + 15 = 21): ``gyro_scale_x..z``, ``gyro_mis_xy ... zy`` (all six), then
  ``accel_scale_x..z`` and the accelerometer's lower triangle ``accel_mis_yx, zx, zy``: the gyro
  triad defines the body frame, so the three antisymmetric directions common to both triads (a
  rotation of the whole IMU against the body) are not estimated (PSINS' form; with a navigation
  started from an alignment they are the attitude, F cannot see them).

F selects its path from theta's length (static under ``jit``): 6 is the six-bias path, 15 and 21
the larger models (:func:`model_for_size`).  The navigation is then compensated by
``x = (I + K)^-1 (y - b dt)`` per triad (:func:`error_matrices`).
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.sensor_errors import PPM
from kfjax.core.units import ARCSEC, DEG_PER_H, UG
from kfjax.filter.kalman import BIAS_NAMES as BIAS_NAMES
from kfjax.filter.systematic_model import (
    DEFAULT_MISALIGNMENT_PRIOR_ARCSEC,
    DEFAULT_SCALE_PRIOR_PPM,
    MODELS,
    model_terms,
    term_name,
)

#: The ``(row, column)`` entries of ``K`` each model estimates: ``(gyro, accel)``
#: (:func:`kfjax.filter.systematic_model.model_terms`).
MODEL_TERMS = {m: model_terms(m) for m in MODELS}
#: Length of theta per model.
THETA_MODELS = {m: 6 + len(g) + len(a) for m, (g, a) in MODEL_TERMS.items()}
#: The prior 1-sigma of the new components (the systematic KF's defaults): the yardstick of the
#: uncertainty module's "uninformed" rule for them.
SCALE_PRIOR_PPM = DEFAULT_SCALE_PRIOR_PPM
MISALIGNMENT_PRIOR_ARCSEC = DEFAULT_MISALIGNMENT_PRIOR_ARCSEC


def _check(model: str) -> None:
    if model not in MODEL_TERMS:
        raise ConfigError(f"model must be one of {', '.join(MODELS)}, got {model!r}")


def theta_names(model: str) -> tuple[str, ...]:
    """The component names of theta for ``model`` (``eps_x`` ... ``nab_z``, then ``gyro_scale_x``
    ... as the systematic KF's states)."""
    _check(model)
    g, a = MODEL_TERMS[model]
    return BIAS_NAMES + tuple(term_name("gyro", p) for p in g) + tuple(
        term_name("accel", p) for p in a)


def theta_units(model: str) -> tuple[str, ...]:
    """The unit of each component: ``deg/h``, ``micro-g``, ``ppm`` (scale) or ``arcsec``."""
    out = ["deg/h"] * 3 + ["micro-g"] * 3
    for n in theta_names(model)[6:]:
        out.append("ppm" if "_scale_" in n else "arcsec")
    return tuple(out)


def theta_scale_si(model: str) -> np.ndarray:
    """(n,) each component's unit in SI: rad/s per deg/h, m/s^2 per micro-g, 1e-6 per ppm, rad
    per arcsec."""
    si = {"deg/h": DEG_PER_H, "micro-g": UG, "ppm": PPM, "arcsec": ARCSEC}
    return np.array([si[u] for u in theta_units(model)])


def prior_sigma(model: str, bias_prior) -> np.ndarray:
    """(n,) the prior 1-sigma in theta's units: ``bias_prior`` (6,) for the biases (the
    calibration KF's, :func:`kfjax.optimise.uncertainty.prior_scale`), :data:`SCALE_PRIOR_PPM` and
    :data:`MISALIGNMENT_PRIOR_ARCSEC` for the rest."""
    extra = [SCALE_PRIOR_PPM if u == "ppm" else MISALIGNMENT_PRIOR_ARCSEC
             for u in theta_units(model)[6:]]
    return np.concatenate([np.asarray(bias_prior, np.float64).reshape(6), extra])


def model_for_size(n: int) -> str:
    """The model of a theta of length ``n`` (6, 15 or 21); ConfigError otherwise."""
    for m, k in THETA_MODELS.items():
        if k == n:
            return m
    raise ConfigError(
        f"theta has {n} components; expected "
        + ", ".join(f"{k} ({m})" for m, k in THETA_MODELS.items())
        + " (kfjax.objective.theta)")


def _matrix(terms, values):
    K = jnp.zeros((3, 3), values.dtype)
    for c, (i, j) in enumerate(terms):
        K = K.at[i, j].set(values[c])
    return K


def error_matrices(theta):
    """``(K_g, K_a)`` (3, 3) each, dimensionless, from a theta of a larger model (JAX, traced and
    differentiable): the gyro and accelerometer error matrices ``diag(s) + M`` of
    :mod:`kfjax.core.sensor_errors`, zero where the model estimates nothing."""
    theta = jnp.asarray(theta)
    model = model_for_size(theta.shape[-1])
    g, a = MODEL_TERMS[model]
    scale = jnp.asarray(theta_scale_si(model))
    v = theta * scale
    return _matrix(g, v[6:6 + len(g)]), _matrix(a, v[6 + len(g):])


def from_sensor_errors(model: str, gyro_bias_deg_per_h=(0.0,) * 3, accel_bias_ug=(0.0,) * 3,
                       gyro_scale_ppm=(0.0,) * 3, gyro_misalignment_arcsec=(0.0,) * 6,
                       accel_scale_ppm=(0.0,) * 3, accel_misalignment_arcsec=(0.0,) * 6):
    """theta (n,) of ``model`` from the sensor-error values (the simulator's and result file's
    keys and units); the components the model does not estimate are dropped."""
    from kfjax.core.sensor_errors import error_matrix

    _check(model)
    g, a = MODEL_TERMS[model]
    Kg = error_matrix(gyro_scale_ppm, gyro_misalignment_arcsec)
    Ka = error_matrix(accel_scale_ppm, accel_misalignment_arcsec)
    scale = theta_scale_si(model)
    vals = [Kg[i, j] for i, j in g] + [Ka[i, j] for i, j in a]
    return np.concatenate([np.asarray(gyro_bias_deg_per_h, np.float64).reshape(3),
                           np.asarray(accel_bias_ug, np.float64).reshape(3),
                           np.asarray(vals, np.float64) / scale[6:]])


def to_sensor_errors(theta) -> dict:
    """The result-file keys of a theta (a NumPy (n,) of any model): ``gyro_bias_deg_per_h``,
    ``accel_bias_ug``, ``gyro_scale_ppm``, ``accel_scale_ppm``, ``gyro_misalignment_arcsec``,
    ``accel_misalignment_arcsec`` (zero where the model estimates nothing)."""
    from kfjax.core.sensor_errors import split_error_matrix

    theta = np.asarray(theta, np.float64)
    model = model_for_size(theta.size)
    out = {"gyro_bias_deg_per_h": theta[:3].tolist(), "accel_bias_ug": theta[3:6].tolist()}
    if model != "biases":
        Kg, Ka = (np.asarray(K) for K in error_matrices(jnp.asarray(theta)))
        for triad, K in (("gyro", Kg), ("accel", Ka)):
            s, m = split_error_matrix(K)
            out[f"{triad}_scale_ppm"] = s.tolist()
            out[f"{triad}_misalignment_arcsec"] = m.tolist()
    return out
