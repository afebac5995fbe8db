"""The systematic-calibration models (:mod:`kfjax.filter.systematic`): which scale-factor and
misalignment terms each model estimates (:func:`model_terms`), its state names and count, the
Jacobian of ``dK w`` in the estimated terms, the continuous-time error rows of the dynamics
(:func:`error_rows`) and the priors of the new states (:class:`SystematicPrior`).  The filter
(:mod:`kfjax.filter.systematic`) and the observability analysis
(:mod:`kfjax.filter.observability`) both build on them.
"""

from __future__ import annotations

import dataclasses

import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.rotation import skew
from kfjax.core.sensor_errors import (
    LOWER_TRIANGULAR,
    MISALIGNMENT_NAMES,
    MISALIGNMENT_ORDER,
    PPM,
)
from kfjax.core.units import ARCSEC
from kfjax.filter.kalman import STATE_NAMES
from kfjax.nav.strapdown import _mm

#: The calibration models of ``kfjax calibrate --method kf --model``.
MODELS = ("biases", "accel", "full")
#: ... and those the observability analysis also knows (``full30``: both triads with all six
#: misalignments, to show the three directions that are not separable).
ANALYSIS_MODELS = MODELS + ("full30",)
#: The states of the bias-only filter, which every model extends.
BIAS_STATES = STATE_NAMES
_SCALE = ((0, 0), (1, 1), (2, 2))
_AXES = "xyz"


def model_terms(model: str) -> tuple[tuple, tuple]:
    """The ``(row, column)`` entries of ``K`` each model estimates: ``(gyro, accel)``, each a
    tuple of the scale-factor entries (diagonal) then the misalignment entries in
    :data:`~kfjax.core.sensor_errors.MISALIGNMENT_ORDER`."""
    if model not in ANALYSIS_MODELS:
        raise ConfigError(f"model must be one of {', '.join(ANALYSIS_MODELS)}, got {model!r}")
    full = _SCALE + MISALIGNMENT_ORDER
    lower = _SCALE + tuple(p for p in MISALIGNMENT_ORDER if p in LOWER_TRIANGULAR)
    return {"biases": ((), ()), "accel": ((), full), "full": (full, lower),
            "full30": (full, full)}[model]


def term_name(triad: str, ij) -> str:
    """The state name of entry ``ij`` of ``triad``'s error matrix (``gyro_scale_x``,
    ``accel_mis_yx``, ...)."""
    i, j = ij
    if i == j:
        return f"{triad}_scale_{_AXES[i]}"
    return f"{triad}_mis_{MISALIGNMENT_NAMES[MISALIGNMENT_ORDER.index(ij)]}"


def state_names(model: str) -> tuple[str, ...]:
    """The filter's state names for ``model``: the 12 of :mod:`kfjax.filter.kalman`, then
    ``gyro_scale_x`` ..., ``gyro_mis_xy`` ..., ``accel_scale_x`` ..., ``accel_mis_yx`` ...
    (each triad's scale factors, then its misalignments in the convention's order)."""
    g, a = model_terms(model)
    return BIAS_STATES + tuple(term_name("gyro", p) for p in g) + tuple(
        term_name("accel", p) for p in a)


def n_states(model: str) -> int:
    return len(state_names(model))


def _one_hot(terms):
    """``(E (3, n) rows one-hot in i, cols (n,) of j)`` for entries ``(i, j)``."""
    E = np.zeros((3, len(terms)))
    cols = np.zeros(len(terms), np.int32)
    for c, (i, j) in enumerate(terms):
        E[i, c] = 1.0
        cols[c] = j
    return E, cols


def term_jacobian(terms, v):
    """``J (3, n)`` with ``dK v = J theta`` for the entries ``terms`` (column ``(i, j)`` is
    ``e_i v_j``); ``v`` (3,) a rate (rad/s) or specific force (m/s^2).  NumPy or JAX."""
    E, cols = _one_hot(terms)
    if not terms:
        return jnp.zeros((3, 0), v.dtype) if hasattr(v, "at") else np.zeros((3, 0))
    return E * v[cols][None, :]


def matrix_from_terms(terms, theta):
    """``K (3, 3)`` from the values ``theta`` (n,) of the entries ``terms`` (others zero)."""
    E, cols = _one_hot(terms)
    sel = np.zeros((len(terms), 3))
    sel[np.arange(len(terms)), cols] = 1.0
    if not terms:
        return jnp.zeros((3, 3), theta.dtype) if hasattr(theta, "at") else np.zeros((3, 3))
    return (E * theta[None, :]) @ sel


def inv3(A):
    """Closed-form inverse of a general 3x3 matrix (adjugate / determinant; no LU)."""
    a, b, c = A[0, 0], A[0, 1], A[0, 2]
    d, e, f = A[1, 0], A[1, 1], A[1, 2]
    g, h, i = A[2, 0], A[2, 1], A[2, 2]
    co = jnp.array([[e * i - f * h, c * h - b * i, b * f - c * e],
                    [f * g - d * i, a * i - c * g, c * d - a * f],
                    [d * h - e * g, b * g - a * h, a * e - b * d]])
    det = a * co[0, 0] + b * co[1, 0] + c * co[2, 0]
    return co / det


# --------------------------------------------------------------------------------------------
# configuration, priors, result


#: Default prior 1-sigma of the scale factors (ppm) and misalignments (arcsec): a tactical / MEMS
#: IMU's (widen them for a consumer MEMS part).
DEFAULT_SCALE_PRIOR_PPM = 1000.0
DEFAULT_MISALIGNMENT_PRIOR_ARCSEC = 300.0


@dataclasses.dataclass(frozen=True)
class SystematicPrior:
    """Prior 1-sigma of the new states, human units: ``gyro_scale_ppm``, ``accel_scale_ppm``
    (scalars or (3,)), ``gyro_misalignment_arcsec``, ``accel_misalignment_arcsec`` (scalars or
    (6,), the convention's order), and the prior means (the initial compensation) ``K_g0``,
    ``K_a0`` as (3, 3) dimensionless or None (zero)."""

    gyro_scale_ppm: object = DEFAULT_SCALE_PRIOR_PPM
    accel_scale_ppm: object = DEFAULT_SCALE_PRIOR_PPM
    gyro_misalignment_arcsec: object = DEFAULT_MISALIGNMENT_PRIOR_ARCSEC
    accel_misalignment_arcsec: object = DEFAULT_MISALIGNMENT_PRIOR_ARCSEC

    def __post_init__(self):
        for f in dataclasses.fields(self):
            v = np.asarray(getattr(self, f.name), np.float64)
            if not (np.all(np.isfinite(v)) and np.all(v > 0)):
                raise ConfigError(f"prior {f.name} must be positive and finite, got {v.tolist()}")

    def sigma_matrices(self) -> tuple[np.ndarray, np.ndarray]:
        """The prior 1-sigma of every entry of ``K_g`` and ``K_a`` (3, 3) each, dimensionless."""
        out = []
        for s, m in ((self.gyro_scale_ppm, self.gyro_misalignment_arcsec),
                     (self.accel_scale_ppm, self.accel_misalignment_arcsec)):
            S = np.diag(np.broadcast_to(np.asarray(s, np.float64), 3) * PPM)
            mm = np.broadcast_to(np.asarray(m, np.float64), 6) * ARCSEC
            for (i, j), v in zip(MISALIGNMENT_ORDER, mm, strict=True):
                S[i, j] = v
            out.append(S)
        return out[0], out[1]

    def state_sigma(self, model: str) -> np.ndarray:
        """The prior 1-sigma of the new states of ``model`` (n - 12,), dimensionless."""
        g, a = model_terms(model)
        Sg, Sa = self.sigma_matrices()
        return np.array([Sg[p] for p in g] + [Sa[p] for p in a], np.float64)


def error_rows(model: str, C_bn, f_n, w_ie_n, w_b, f_b):
    """``(F11 (6, 6), F12 (6, n - 6))``: the first six rows of the continuous-time error dynamics
    (module docstring) at attitude ``C_bn``, specific force ``f_n`` (nav) and ``f_b`` (body),
    Earth rate ``w_ie_n`` and body rate ``w_b`` (rad/s)."""
    gt, at = model_terms(model)
    dt = C_bn.dtype
    z3 = jnp.zeros((3, 3), dt)
    F11 = jnp.concatenate([jnp.concatenate([-skew(w_ie_n), z3], axis=1),
                           jnp.concatenate([skew(f_n), z3], axis=1)], axis=0)
    ng, na = len(gt), len(at)
    top = [-C_bn, z3]
    mid = [z3, C_bn]
    if ng:
        top.append(-_mm(C_bn, term_jacobian(gt, w_b)))
        mid.append(jnp.zeros((3, ng), dt))
    if na:
        top.append(jnp.zeros((3, na), dt))
        mid.append(_mm(C_bn, term_jacobian(at, f_b)))
    F12 = jnp.concatenate([jnp.concatenate(top, axis=1), jnp.concatenate(mid, axis=1)], axis=0)
    return F11, F12
