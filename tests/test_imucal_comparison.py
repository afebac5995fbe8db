"""kfjax's multi-position calibration against imucal's published Ferraris calibrations (issue 18
item 6), in kfjax's sensor-error convention (:mod:`kfjax.core.sensor_errors`:
``y = (I + K) x + b``, ``K = diag(s) + M``; scale ppm, misalignment arcsec, bias micro-g).

External facts, typed here from github.com/mad-lab-fau/imucal (MIT, "Copyright (c) 2018 MaD-Lab
Erlangen"):

* **annotated session** (``example_data/annotated_session.csv``, raw counts at 204.8 Hz; kfjax's
  ``imucal-ferraris-annotated``): imucal's regression snapshot ``tests/snapshots/example_cal.json``
  (last changed in commit ea4edf311de048a0c14cf887b3701d7dc9989af2, unchanged at HEAD
  8716e4c50bbb7044918b747f38b26cb0a6420910), which ``tests/test_calibration_calculation.py::
  test_example_calibration`` asserts equal to a fresh ``FerrarisCalibration().compute``:
  ``K_a``, ``R_a``, ``b_a`` below (counts; imucal's g = 9.81 m/s^2).
* **example session** (``example_data/example_ferraris_session.csv``, m/s^2 at 102.4 Hz; kfjax's
  ``imucal-ferraris``): imucal publishes no calibration file for it, but its snapshot
  ``tests/ferraris_example.csv`` (commit 8716e4c50bbb7044918b747f38b26cb0a6420910) holds the first
  50 rows of that session calibrated by ``examples/basic_ferraris.py`` (asserted by
  ``tests/test_examples.py::test_basic_ferraris_calibration``).  Its accelerometer columns are
  ``R_a^-1 K_a^-1 (a_raw - b_a)``, an affine map of the raw rows: the first 8 rows (typed below)
  and the same rows of the shipped session give it back exactly (12 unknowns, 24 equations; the
  fit reproduces the 8 rows to 4e-15 m/s^2 and a fit on any other 8 of the 50 rows agrees to
  1e-13 relative).

imucal's model (``FerrarisCalibrationInfo._calibrate_acc``): ``a_cal = R_a^-1 K_a^-1 (a_raw -
b_a)``, i.e. ``a_raw = T a_true + b_a`` with ``T = K_a R_a`` (Ferraris Eq. 22: column j of ``T`` is
``(m_jp - m_ja) / (2 g)``).  In kfjax's convention ``I + K = T / c`` with ``c`` the nominal scale
of the log (annotated: 2048 counts/g with g = 9.81, :data:`kfjax.datasets.
IMUCAL_ANNOTATED_ACCEL_COUNTS_PER_M_S2`; example: 1, already m/s^2), so ``s_i = T[i, i] / c - 1``,
``M[i, j] = T[i, j] / c`` (sensor axis i's sensitivity to body axis j, the poses defining the body)
and ``b = b_a / c``.

**Tolerance.** kfjax's multi-position method on six poses is the same closed form (its step 1 is
Ferraris Eq. 19-20 and 23's diagonal, step 2 Eq. 22) on the same samples, so with imucal's
g = 9.81 the two agree to floating-point round-off: imucal's JSON stores 17 significant digits
(1e-10 ppm); the example session's recovery is good to 1e-13 relative (1e-7 ppm, 3e-8 arcsec,
1e-7 micro-g).  The test asserts 1e-4 ppm / arcsec / micro-g, a thousand times the round-off and
below 2e-5 of kfjax's smallest 1-sigma (6.6 arcsec, 37 micro-g): the differences are not "within
sigma", they are zero.  kfjax's default gravity (local normal gravity, 9.8095 m/s^2 at the assumed
49.58 N) moves each scale by ``(1 + s_i)(9.81 / g - 1)`` (55 ppm), checked too.
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import kfjax
from kfjax.core.sensor_errors import (
    MISALIGNMENT_NAMES,
    MISALIGNMENT_ORDER,
    PPM,
    compensate,
    error_matrix,
)
from kfjax.core.units import ARCSEC, UG
from kfjax.datasets import IMUCAL_ANNOTATED_ACCEL_COUNTS_PER_M_S2 as ANNOTATED_COUNTS
from kfjax.filter.multi_position import calibrate_multi_position

IMUCAL_REPO = "github.com/mad-lab-fau/imucal"
IMUCAL_HEAD = "8716e4c50bbb7044918b747f38b26cb0a6420910"
#: imucal's Ferraris solver's gravity (``FerrarisCalibration(grav=9.81)``).
IMUCAL_G = 9.81

#: tests/snapshots/example_cal.json (commit ea4edf311de048a0c14cf887b3701d7dc9989af2): annotated
#: session, raw counts.
ANNOTATED_SOURCE = ("tests/snapshots/example_cal.json",
                    "ea4edf311de048a0c14cf887b3701d7dc9989af2")
K_A = np.diag([208.54567263762615, 208.0011341167055, 214.78455364603022])
R_A = np.array([
    [0.9999125214309234, 0.007122056140390757, -0.011145662922687352],
    [-0.007947378455060604, 0.9996887358297629, 0.023648903373787954],
    [0.021342900724016442, -0.010781879507682177, 0.9997140749549175],
])
B_A = np.array([-6.018868019671572, -48.287874016760156, -28.96636637224333])

#: tests/ferraris_example.csv (commit 8716e4c50bbb7044918b747f38b26cb0a6420910), rows 0-7 (samples
#: 0-7 of the example session), columns acc_x, acc_y, acc_z: imucal's calibrated output, m/s^2.
EXAMPLE_SOURCE = ("tests/ferraris_example.csv", IMUCAL_HEAD)
EXAMPLE_CALIBRATED_ACC = np.array([
    [9.827509503062053, -0.047742624123060955, -0.015169203751548592],
    [9.83252813884066, -0.02865391571213295, -0.02463628747426653],
    [9.789420432920876, -0.028319755286719935, -0.005338381293921712],
    [9.77497079505487, -0.023391692327397177, -0.019198492773494936],
    [9.789635835624473, 0.0004017374906584591, -0.0334845751933666],
    [9.823484974876678, 0.01444802006499719, -0.03396401137431489],
    [9.847299871214465, 0.004704416825328834, -0.043623920160352325],
    [9.798929293195055, -0.013987633715479899, -0.04762253082582894],
])

#: |kfjax - imucal| allowed, in ppm, arcsec and micro-g (see the module docstring).
TOL = 1e-4
#: session -> kfjax data-set name
SESSIONS = {"annotated": "imucal-ferraris-annotated", "example": "imucal-ferraris"}
COMPONENTS = ([f"accel_scale_{a}" for a in "xyz"]
              + [f"accel_mis_{n}" for n in MISALIGNMENT_NAMES]
              + [f"accel_bias_{a}" for a in "xyz"])
UNITS = ["ppm"] * 3 + ["arcsec"] * 6 + ["micro-g"] * 3


def convention(T, b, nominal: float = 1.0) -> np.ndarray:
    """imucal's ``a_raw = T a_true + b`` (nominal units ``nominal`` per m/s^2) as kfjax's twelve
    accelerometer components (:data:`COMPONENTS`: scale ppm, misalignment arcsec, bias
    micro-g)."""
    T = np.asarray(T, np.float64) / nominal
    scale = (np.diag(T) - 1.0) / PPM
    mis = np.array([T[p] for p in MISALIGNMENT_ORDER]) / ARCSEC
    return np.concatenate([scale, mis, np.asarray(b, np.float64) / nominal / UG])


def imucal_annotated() -> np.ndarray:
    """imucal's published calibration of the annotated session, kfjax's convention."""
    return convention(K_A @ R_A, B_A, ANNOTATED_COUNTS)


def recover_example_calibration(log=None):
    """``(T, b, max residual m/s^2)``: imucal's accelerometer calibration of the example session
    from its published calibrated rows and the same raw rows of the shipped session."""
    log = kfjax.datasets.imucal_ferraris() if log is None else log
    n = EXAMPLE_CALIBRATED_ACC.shape[0]
    raw = np.asarray(log.accel[:n], np.float64)
    X = np.column_stack([raw, np.ones(n)])
    sol, *_ = np.linalg.lstsq(X, EXAMPLE_CALIBRATED_ACC, rcond=None)
    resid = float(np.max(np.abs(X @ sol - EXAMPLE_CALIBRATED_ACC)))
    A, c = sol[:3].T, sol[3]  # a_cal = A a_raw + c = A (a_raw - b)
    T = np.linalg.inv(A)
    return T, -T @ c, resid


def imucal_example(log=None) -> np.ndarray:
    T, b, _ = recover_example_calibration(log)
    return convention(T, b)


def kfjax_result(log, gravity_m_per_s2: float | None = IMUCAL_G):
    """kfjax's multi-position result as ``(values, 1-sigmas, result)`` over :data:`COMPONENTS`
    (the sigmas from the white noise of the pose means, as the method reports them)."""
    res = calibrate_multi_position(log, gravity_m_per_s2=gravity_m_per_s2)
    d = res.to_dict()
    vals = np.concatenate([d["accel_scale_ppm"], d["accel_misalignment_arcsec"],
                           d["accel_bias_ug"]])
    sig = np.concatenate([d["accel_scale_sigma_ppm"], d["accel_misalignment_sigma_arcsec"],
                          res.accel_bias_sigma_m_per_s2 / UG])
    return vals, sig, res


def comparison(session: str, log=None) -> list[dict]:
    """Per component: imucal, kfjax (g = 9.81), difference, kfjax's 1-sigma, difference/sigma."""
    log = kfjax.datasets.imucal_ferraris(session=session) if log is None else log
    ref = imucal_annotated() if session == "annotated" else imucal_example(log)
    vals, sig, _ = kfjax_result(log)
    rows = []
    for name, unit, r, v, s in zip(COMPONENTS, UNITS, ref, vals, sig, strict=True):
        rows.append({"component": name, "unit": unit, "imucal": float(r), "kfjax": float(v),
                     "difference": float(v - r),
                     "kfjax_sigma": None if not math.isfinite(s) else float(s),
                     "difference_over_sigma": None if not math.isfinite(s)
                     else float((v - r) / s)})
    return rows


@pytest.fixture(scope="module", params=list(SESSIONS))
def session(request):
    return request.param, kfjax.datasets.imucal_ferraris(session=request.param)


def test_kfjax_agrees_with_imucal_published_calibration(session):
    name, log = session
    rows = comparison(name, log)
    for r in rows:
        print(f"{name:9s} {r['component']:16s} imucal {r['imucal']:14.6f} kfjax {r['kfjax']:14.6f}"
              f" diff {r['difference']:10.2e} {r['unit']:7s} sigma {r['kfjax_sigma']}")
    diff = np.array([r["difference"] for r in rows])
    assert np.all(np.abs(diff) < TOL), diff
    sig = np.array([r["kfjax_sigma"] for r in rows])
    assert np.all(sig > 0) and np.all(np.abs(diff) / sig < 2e-5)
    # the comparison is not vacuous: a MEMS sensor, scale and misalignment far from zero
    vals = np.array([r["imucal"] for r in rows])
    assert np.max(np.abs(vals[:3])) > 1e4 and np.max(np.abs(vals[3:9])) > 1e3


def test_example_calibration_recovered_exactly():
    log = kfjax.datasets.imucal_ferraris()
    T, b, resid = recover_example_calibration(log)
    assert resid < 1e-13
    # the recovered map, applied as kfjax's compensation, reproduces imucal's calibrated rows
    K = T - np.eye(3)
    out = compensate(np.asarray(log.accel[:8]), K, b)
    np.testing.assert_allclose(out, EXAMPLE_CALIBRATED_ACC, rtol=0, atol=1e-13)
    # imucal's row norms are K_a, the normalised rows R_a (its split of T): the matrix is real
    assert np.all(np.abs(np.linalg.norm(T, axis=1) - 1.0) > 1e-4)


def test_imucal_model_is_kfjax_compensation():
    # imucal's a_cal = R_a^-1 K_a^-1 (a_raw - b_a) is kfjax's (I + K)^-1 (y - b) with the
    # converted components (annotated session, counts divided by the nominal scale)
    log = kfjax.datasets.imucal_ferraris(session="annotated")
    raw_counts = np.asarray(log.accel[:100]) * ANNOTATED_COUNTS
    imucal_out = (np.linalg.inv(R_A) @ np.linalg.inv(K_A) @ (raw_counts - B_A).T).T
    c = imucal_annotated()
    K = error_matrix(c[:3], c[3:9])
    kf_out = compensate(np.asarray(log.accel[:100]), K, c[9:] * UG)
    np.testing.assert_allclose(kf_out, imucal_out, rtol=0, atol=1e-12)


def test_local_gravity_moves_scale_by_gravity_ratio():
    log = kfjax.datasets.imucal_ferraris(session="annotated")
    v81, _, _ = kfjax_result(log)
    vloc, _, res = kfjax_result(log, gravity_m_per_s2=None)
    g = res.gravity_m_per_s2
    assert abs(g - 9.8095) < 1e-3
    expect = (1.0 + v81[:3] * PPM) * (IMUCAL_G / g - 1.0) / PPM
    np.testing.assert_allclose(vloc[:3] - v81[:3], expect, rtol=1e-9)
    np.testing.assert_allclose(vloc[9:], v81[9:], rtol=1e-12)  # the bias does not move
