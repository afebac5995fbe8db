"""The IMU's deterministic sensor errors beyond the biases: scale factors and misalignments.

One convention for the whole package (simulator, compensation, calibration filters, result files).
For each triad (gyro, accelerometer) the sensor reads, in body axes,

    y = (I + K) x + b + noise,        K = diag(s) + M,

with ``x`` the true angular rate (rad/s) or specific force (m/s^2), ``b`` the bias, ``s`` the
three scale-factor errors (dimensionless; in files and on the command line in ppm, parts per
million) and ``M`` the misalignment matrix, zero on its diagonal (in files in arcsec, small
angles).  ``M[i, j]`` is the sensitivity of sensor axis i to the true quantity along body axis j:
sensor axis i leans by the small angle ``M[i, j]`` towards body axis j.  The six off-diagonal
values are given in the order of :data:`MISALIGNMENT_ORDER`,

    (xy, xz, yx, yz, zx, zy),   i.e. M[0,1], M[0,2], M[1,0], M[1,2], M[2,0], M[2,1],

so ``gyro_misalignment_arcsec = (m_xy, m_xz, m_yx, m_yz, m_zx, m_zy)``.  A symmetric part of
``M`` is the non-orthogonality of the triad; an antisymmetric part is a common rotation of the
triad against the body frame, which a calibration without an external attitude reference cannot
tell from the attitude (in systematic calibration it is the gyro triad that defines the body frame,
so the accelerometer triad's rotation relative to it is observable but the gyros' is not).

The model is linear in ``x``: it holds for increments (``dtheta``, ``dv``) as for rates, with
``b dt`` in place of ``b``.  Compensation inverts it exactly: ``x = (I + K)^{-1} (y - b)``.

Everything here is NumPy float64 (and accepts JAX arrays where noted); nothing imports outside
:mod:`kfjax.core`.
"""

from __future__ import annotations

import numpy as np

from kfjax.core.units import ARCSEC

#: Parts per million, dimensionless.
PPM = 1e-6

#: The order of the six misalignment values: ``(row, column)`` of ``M``.
MISALIGNMENT_ORDER: tuple[tuple[int, int], ...] = ((0, 1), (0, 2), (1, 0), (1, 2), (2, 0), (2, 1))
#: Names of the six misalignment values, in :data:`MISALIGNMENT_ORDER`.
MISALIGNMENT_NAMES: tuple[str, ...] = ("xy", "xz", "yx", "yz", "zx", "zy")
#: The lower-triangular (3-term) misalignment positions, (yx, zx, zy): the accelerometer form of
#: systematic calibration, where the gyro triad defines the body frame.
LOWER_TRIANGULAR: tuple[tuple[int, int], ...] = ((1, 0), (2, 0), (2, 1))


def error_matrix(scale_ppm=(0.0, 0.0, 0.0), misalignment_arcsec=(0.0,) * 6) -> np.ndarray:
    """``K = diag(s) + M`` (3, 3), dimensionless, from scale-factor errors in ppm (3,) and the six
    misalignments in arcsec in :data:`MISALIGNMENT_ORDER`."""
    s = np.asarray(scale_ppm, np.float64).reshape(3)
    m = np.asarray(misalignment_arcsec, np.float64).reshape(6)
    K = np.diag(s * PPM)
    for (i, j), v in zip(MISALIGNMENT_ORDER, m):
        K[i, j] = v * ARCSEC
    return K


def split_error_matrix(K) -> tuple[np.ndarray, np.ndarray]:
    """The inverse of :func:`error_matrix`: ``(scale_ppm (3,), misalignment_arcsec (6,))``."""
    K = np.asarray(K, np.float64).reshape(3, 3)
    s = np.diag(K) / PPM
    m = np.array([K[i, j] for i, j in MISALIGNMENT_ORDER]) / ARCSEC
    return s, m


def apply_errors(x, K, b=None, dt=None):
    """The sensor's reading of the true ``x`` (..., 3): ``(I + K) x + b`` (``+ b dt`` when
    ``dt`` is given, for increments).  Works on NumPy and JAX arrays."""
    K = K if hasattr(x, "at") else np.asarray(K, np.float64)  # a JAX x keeps K traced
    y = x + x @ K.T
    if b is not None:
        y = y + (b if dt is None else b * dt)
    return y


def compensate(y, K, b=None, dt=None):
    """The exact inverse of :func:`apply_errors`: ``(I + K)^{-1} (y - b)`` (``b dt`` when ``dt``
    is given), for readings ``y`` (..., 3).  NumPy (a concrete ``K``)."""
    K = np.asarray(K, np.float64)
    if b is not None:
        y = y - (b if dt is None else b * dt)
    A_inv = np.linalg.inv(np.eye(3) + K)
    return y @ A_inv.T


def is_zero(scale_ppm=None, misalignment_arcsec=None) -> bool:
    """Whether both are absent or all zero (the six-bias model)."""
    vals = [v for v in (scale_ppm, misalignment_arcsec) if v is not None]
    return all(not np.any(np.asarray(v, np.float64)) for v in vals)
