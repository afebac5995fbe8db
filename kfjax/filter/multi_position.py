"""Multi-position analytic calibration from static poses with known nominal attitudes.

For a set of static poses p (imucal's Ferraris six-position layout: each body axis up, then down;
or any set of >= 6 poses) with means ``m_p`` of the specific force and angular rate and the
nominal up direction in body axes ``u_p = C_bn^T [0, 0, 1]`` (from the segment's roll and pitch;
the heading does not enter), the accelerometer model is

    f_meas = K f_true + b,    f_true = g u_p,

with ``K`` the scale-factor and cross-axis (misalignment) matrix (``K = I`` for a perfect sensor)
and ``b`` the bias, ``g`` the local normal gravity (WGS-84 Somigliana at the log's latitude and
height, or ``gravity_m_per_s2``).  It is solved in two steps:

1. **bias and scale per axis** (Ferraris et al. 1995): for body axis i, the poses in which that
   axis is near vertical (``|u_p[i]| >= cos 30 deg``, up and down both required) give the least
   squares line ``m_p[i] = s_i g u_p[i] + b_i``.  For the six-position layout this is
   ``b_i = (m_up[i] + m_down[i]) / 2`` and ``s_i = (m_up[i] - m_down[i]) / (2 g)``, imucal's
   ``b_a`` and the diagonal of imucal's ``K_a R_a``.  A pose placed by hand is off by a small tilt
   delta: an axis near vertical sees ``g cos delta`` (a second-order error), while an axis near
   horizontal sees ``g delta`` (first order).  That is why step 1 uses only the near-vertical poses
   of each axis: the plain least squares of the whole model over all poses, with the nominal
   attitudes taken as exact, moves imucal's annotated-session bias by 7-31 %.
2. **cross-axis matrix**: with ``b`` fixed, ``K`` from the least squares of ``m_p - b = K g u_p``
   over all poses (for the six-position layout column j is ``(m_jup - m_jdown) / (2 g)``, imucal's
   ``K_a R_a``; its row norms are imucal's ``K_a``).  With hand-placed poses the off-diagonal terms
   are sensor misalignment *plus* placement error: they are not separable from poses alone.

**Gyro bias**: the mean angular rate over all static samples (each sample one weight, as imucal)
minus the Earth rate projected with the nominal attitude.  The rule: a pose with a known heading
has the full Earth rate ``C_bn^T w_ie^n`` removed; a pose without one (imucal's poses, placed by
hand) only the vertical component ``W sin L u_p``, which needs roll and pitch alone: the horizontal
Earth rate, ``W cos L`` (10.7 deg/h at 45 deg latitude) in an unknown direction, is then inside
the bias (reported as ``earth_rate["left_in_bias_deg_per_h"]``).  Navigation-grade gyros need the
headings; for MEMS gyros (biases of 10^3 deg/h and more) the rule does not matter.

**Gyro scale** (when the log has rotation segments about body axes with a nominal angle, as
imucal's ``x_rot``, ``y_rot``, ``z_rot``): the bias-compensated rate integrated over each turn
divided by its nominal angle gives one column of the gyro matrix; its diagonal is the scale
factor.  The Earth rate during a turn (W T, ~1e-4 of 360 deg for a 10 s turn) and the gyro's
g-sensitivity are neglected.  Missing axes stay NaN.

All inputs and outputs inside are SI; :meth:`MultiPositionResult.to_dict` adds the human units
(micro-g, deg/h).
"""

from __future__ import annotations

import dataclasses
import math
import time

import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError, DataError
from kfjax.core.rotation import dcm_from_euler_np
from kfjax.core.units import DEG, DEG_PER_H, DEG_PER_S, UG
from kfjax.io.data import ImuLog

#: An axis counts as "near vertical" in a pose when |u_p[i]| >= this (cos 30 deg).
NEAR_VERTICAL_COS = math.cos(math.radians(30.0))
#: Fewest static poses.
MIN_POSES = 6
#: Fewest samples per pose.
MIN_POSE_SAMPLES = 10


@dataclasses.dataclass(frozen=True)
class Pose:
    """One static pose: its name, samples, means (SI, body axes), nominal up direction in body
    axes and, where the heading is known, the nominal ``C_bn``."""

    name: str
    n_samples: int
    accel_mean_m_per_s2: np.ndarray
    gyro_mean_rad_per_s: np.ndarray
    gyro_sum_rad_per_s: np.ndarray
    up_body: np.ndarray
    C_bn: np.ndarray | None
    source: str
    accel_std_m_per_s2: np.ndarray | None = None


@dataclasses.dataclass(frozen=True)
class MultiPositionResult:
    """Multi-position calibration (SI inside; see the module docstring for the model).

    ``accel_bias_m_per_s2`` (3,), ``accel_scale_factor`` (3,) (the per-axis ``s_i``; 1 = the
    nominal scale), ``accel_matrix`` (3, 3) ``K`` (step 2), ``accel_residual_m_per_s2`` (per pose,
    |m_p - K g u_p - b|), ``gyro_bias_rad_per_s`` (3,), ``earth_rate_removed_rad_per_s`` (3,) (the
    mean Earth rate taken out of the gyro bias), ``earth_rate_rule`` ("full", "vertical" or
    "mixed"), ``earth_rate_left_rad_per_s`` (the horizontal Earth rate magnitude left in the bias,
    0 when every heading is known), ``gyro_matrix`` / ``gyro_scale_factor`` (NaN without turns),
    ``gravity_m_per_s2``, the poses used and the rotation segments used;
    ``accel_scale_sigma`` (3,) and ``accel_matrix_sigma`` (3, 3): the 1-sigma of ``s`` and ``K``
    from the white noise of the pose means alone (each pose's sample standard deviation over
    the square root of its samples, propagated through the two linear steps; placement errors
    and bias drift are not in it); ``accel_bias_sigma_m_per_s2`` (3,) the same for ``b`` (not
    in the JSON: ``navigate --biases`` would hold the bias at it).

    In the convention of :mod:`kfjax.core.sensor_errors` (``y = (I + K') x + b``) the JSON also
    carries ``accel_scale_ppm`` ``= (s - 1) / ppm``, ``accel_misalignment_arcsec`` the
    off-diagonal terms of ``K`` in the order (xy, xz, yx, yz, zx, zy) (``K'[i, j] = K[i, j]``:
    the poses' nominal attitudes define the body frame) and their sigmas
    ``accel_scale_sigma_ppm``, ``accel_misalignment_sigma_arcsec``.
    """

    accel_bias_m_per_s2: np.ndarray
    accel_scale_factor: np.ndarray
    accel_matrix: np.ndarray
    accel_residual_m_per_s2: np.ndarray
    gyro_bias_rad_per_s: np.ndarray
    earth_rate_removed_rad_per_s: np.ndarray
    earth_rate_rule: str
    earth_rate_left_rad_per_s: float
    gyro_matrix: np.ndarray
    gyro_scale_factor: np.ndarray
    gravity_m_per_s2: float
    poses: tuple[Pose, ...]
    rotations: tuple[str, ...]
    wall_time_s: float = 0.0
    accel_scale_sigma: np.ndarray | None = None
    accel_matrix_sigma: np.ndarray | None = None
    accel_bias_sigma_m_per_s2: np.ndarray | None = None

    @property
    def gyro_bias_deg_per_h(self) -> np.ndarray:
        return self.gyro_bias_rad_per_s / DEG_PER_H

    @property
    def accel_bias_ug(self) -> np.ndarray:
        return self.accel_bias_m_per_s2 / UG

    def to_dict(self) -> dict:
        """JSON-able result; ``gyro_bias_deg_per_h`` and ``accel_bias_ug`` are what
        ``kfjax navigate --biases`` reads."""

        def lst(a):
            return [None if not np.isfinite(v) else float(v) for v in np.ravel(a)]

        def mat(a):
            return [lst(row) for row in np.asarray(a)]

        from kfjax.core.sensor_errors import MISALIGNMENT_ORDER, PPM
        from kfjax.core.units import ARCSEC

        conv = {
            "accel_scale_ppm": lst((self.accel_scale_factor - 1.0) / PPM),
            "accel_misalignment_arcsec": lst([self.accel_matrix[p] / ARCSEC
                                              for p in MISALIGNMENT_ORDER]),
        }
        if self.accel_scale_sigma is not None:
            conv["accel_scale_sigma_ppm"] = lst(self.accel_scale_sigma / PPM)
            conv["accel_misalignment_sigma_arcsec"] = lst(
                [self.accel_matrix_sigma[p] / ARCSEC for p in MISALIGNMENT_ORDER])
        return {
            "method": "multi-position",
            **conv,
            "gyro_bias_deg_per_h": lst(self.gyro_bias_deg_per_h),
            "accel_bias_ug": lst(self.accel_bias_ug),
            "gyro_bias_deg_per_s": lst(self.gyro_bias_rad_per_s / DEG_PER_S),
            "accel_bias_m_per_s2": lst(self.accel_bias_m_per_s2),
            "accel_scale_factor": lst(self.accel_scale_factor),
            "accel_scale_factor_error_ppm": lst((self.accel_scale_factor - 1.0) * 1e6),
            "accel_matrix": mat(self.accel_matrix),
            "accel_residual_rms_m_per_s2": float(np.sqrt(np.mean(
                self.accel_residual_m_per_s2 ** 2))),
            "gyro_scale_factor": lst(self.gyro_scale_factor),
            "gyro_matrix": mat(self.gyro_matrix),
            "earth_rate": {
                "rule": self.earth_rate_rule,
                "removed_deg_per_h": lst(self.earth_rate_removed_rad_per_s / DEG_PER_H),
                "left_in_bias_deg_per_h": self.earth_rate_left_rad_per_s / DEG_PER_H,
            },
            "gravity_m_per_s2": self.gravity_m_per_s2,
            "poses": [
                {"name": p.name, "n_samples": p.n_samples, "up_body": lst(p.up_body),
                 "heading_known": p.C_bn is not None,
                 "accel_residual_m_per_s2": float(r)}
                for p, r in zip(self.poses, self.accel_residual_m_per_s2, strict=True)
            ],
            "rotations": list(self.rotations),
            "wall_time_s": self.wall_time_s,
        }


def _as_logs(logs) -> list[ImuLog]:
    return [logs] if isinstance(logs, ImuLog) else list(logs)


def static_poses(logs, *, trim_s: float = 0.0) -> list[Pose]:
    """The static poses of ``logs`` (every static segment with a nominal roll and pitch), their
    sample means over ``(start + trim_s, end - trim_s]``."""
    out = []
    for lg in _as_logs(logs):
        for s in lg.static_segments():
            if s.roll_deg is None or s.pitch_deg is None:
                raise DataError(f"{lg.source}: static segment {s.name!r} has no nominal "
                                "roll/pitch: multi-position calibration needs each pose's "
                                "attitude in the segment metadata")
            sl = lg.slice_time(s.start_s + trim_s, s.end_s - trim_s)
            if sl.n_samples < MIN_POSE_SAMPLES:
                raise DataError(f"{lg.source}: pose {s.name!r} ({s.start_s:g}..{s.end_s:g} s) "
                                f"holds {sl.n_samples} samples after trimming {trim_s:g} s; a pose "
                                f"needs at least {MIN_POSE_SAMPLES}")
            w, f = sl.rates()
            w, f = np.asarray(w, np.float64), np.asarray(f, np.float64)
            heading = s.heading_deg
            C = dcm_from_euler_np(s.roll_deg * DEG, s.pitch_deg * DEG,
                                  (heading or 0.0) * DEG)
            up = C.T @ np.array([0.0, 0.0, 1.0])
            up[np.abs(up) < 1e-12] = 0.0
            out.append(Pose(name=s.name, n_samples=sl.n_samples,
                            accel_mean_m_per_s2=f.mean(0), gyro_mean_rad_per_s=w.mean(0),
                            gyro_sum_rad_per_s=w.sum(0), up_body=up,
                            C_bn=None if heading is None else C, source=lg.source,
                            accel_std_m_per_s2=f.std(0, ddof=1)))
    return out


def _rotation_columns(logs, gyro_bias):
    cols = {}
    used = []
    for lg in _as_logs(logs):
        for s in lg.segments:
            if s.kind != "rotation" or s.angle_deg is None or s.axis not in ("x", "y", "z"):
                continue
            j = "xyz".index(s.axis)
            if j in cols:
                continue
            sl = lg.slice_time(s.start_s, s.end_s)
            if sl.n_samples < MIN_POSE_SAMPLES:
                continue
            w, _ = sl.rates()
            # sum of rate x dt (for increments: the sum of the increments), as imucal integrates
            integral = (np.asarray(w, np.float64).sum(0) - gyro_bias * sl.n_samples) * sl.dt_s
            cols[j] = integral / (s.angle_deg * DEG)
            used.append(s.name)
    return cols, used


def calibrate_multi_position(logs, *, gravity_m_per_s2: float | None = None,
                             trim_s: float = 0.0) -> MultiPositionResult:
    """Multi-position analytic calibration of accelerometer bias, scale and cross-axis matrix
    and of the gyro bias (and, with turns in the segments, the gyro scale); see the module
    docstring.

    **Arguments:** ``logs`` (one log or several, with static segments carrying the nominal roll
    and pitch and optionally heading; the site of the first log), ``gravity_m_per_s2`` (default:
    normal gravity at the site; imucal uses 9.81), ``trim_s`` (seconds cut from both ends of
    every pose).

    **Returns:** :class:`MultiPositionResult`.  Raises :class:`DataError` when there are fewer
    than 6 poses or a body axis is never near vertical both up and down.
    """
    t0 = time.perf_counter()
    logs = _as_logs(logs)
    if not logs:
        raise ConfigError("multi-position calibration needs at least one log")
    lg0 = logs[0]
    poses = static_poses(logs, trim_s=trim_s)
    src = ", ".join(sorted({lg.source for lg in logs}))
    if len(poses) < MIN_POSES:
        raise DataError(f"{src}: {len(poses)} static pose(s) with a nominal attitude; "
                        f"multi-position calibration needs at least {MIN_POSES} (e.g. each body "
                        "axis up and down)")
    if gravity_m_per_s2 is None:
        g = float(earth.normal_gravity(lg0.latitude_rad, lg0.height_m))
    else:
        g = float(gravity_m_per_s2)
        if not (math.isfinite(g) and g > 0):
            raise ConfigError(f"gravity_m_per_s2 must be positive, got {gravity_m_per_s2}")
    U = np.array([p.up_body for p in poses])  # (P, 3)
    M = np.array([p.accel_mean_m_per_s2 for p in poses])  # (P, 3)

    for i in range(3):
        sel = np.abs(U[:, i]) >= NEAR_VERTICAL_COS
        if not (np.any(U[sel, i] > 0) and np.any(U[sel, i] < 0)):
            raise DataError(f"{src}: body axis {'xyz'[i]} is never near vertical both up and down "
                            f"in the poses {[p.name for p in poses]}: its bias and scale are not "
                            "separable; add poses with that axis up and down")
    b, s, K = _accel_solve(U, M, g)
    resid = np.linalg.norm(M - g * U @ K.T - b, axis=1)
    # 1-sigma from the noise of the pose means: the solution is linear in M
    var = np.array([(np.zeros(3) if p.accel_std_m_per_s2 is None else p.accel_std_m_per_s2) ** 2
                    / p.n_samples for p in poses])  # (P, 3)
    var_b, var_s, var_K = np.zeros(3), np.zeros(3), np.zeros((3, 3))
    for q in range(M.shape[0]):
        for i in range(3):
            dM = np.zeros_like(M)
            dM[q, i] = 1.0
            db, ds, dK = _accel_solve(U, M + dM, g)
            var_b += (db - b) ** 2 * var[q, i]
            var_s += (ds - s) ** 2 * var[q, i]
            var_K += (dK - K) ** 2 * var[q, i]

    # gyro bias: sample-weighted static mean minus the Earth rate known from the nominal attitude
    W = earth.OMEGA_IE_RAD_PER_S
    lat = float(lg0.latitude_rad)
    w_n = np.array([0.0, W * math.cos(lat), W * math.sin(lat)])
    n_tot = sum(p.n_samples for p in poses)
    known = np.zeros(3)
    kinds = set()
    for p in poses:
        if p.C_bn is not None:
            known += p.n_samples * (p.C_bn.T @ w_n)
            kinds.add("full")
        else:
            known += p.n_samples * (W * math.sin(lat)) * p.up_body
            kinds.add("vertical")
    removed = known / n_tot
    bg = np.sum([p.gyro_sum_rad_per_s for p in poses], axis=0) / n_tot - removed
    rule = kinds.pop() if len(kinds) == 1 else "mixed"
    left = 0.0 if rule == "full" else W * math.cos(lat)

    cols, used = _rotation_columns(logs, bg)
    Kg = np.full((3, 3), np.nan)
    for j, c in cols.items():
        Kg[:, j] = c
    return MultiPositionResult(
        accel_bias_m_per_s2=b, accel_scale_factor=s, accel_matrix=K,
        accel_residual_m_per_s2=resid, gyro_bias_rad_per_s=bg,
        earth_rate_removed_rad_per_s=removed, earth_rate_rule=rule,
        earth_rate_left_rad_per_s=left, gyro_matrix=Kg, gyro_scale_factor=np.diag(Kg).copy(),
        gravity_m_per_s2=g, poses=tuple(poses), rotations=tuple(used),
        wall_time_s=time.perf_counter() - t0, accel_scale_sigma=np.sqrt(var_s),
        accel_matrix_sigma=np.sqrt(var_K), accel_bias_sigma_m_per_s2=np.sqrt(var_b),
    )


def _accel_solve(U, M, g):
    """The two steps of the module docstring: ``(b (3,), s (3,), K (3, 3))`` from the nominal
    up directions ``U`` (P, 3) and the pose means ``M`` (P, 3), gravity ``g``."""
    b = np.empty(3)
    s = np.empty(3)
    for i in range(3):
        sel = np.abs(U[:, i]) >= NEAR_VERTICAL_COS
        A = np.column_stack([g * U[sel, i], np.ones(int(sel.sum()))])
        (s[i], b[i]), *_ = np.linalg.lstsq(A, M[sel, i], rcond=None)
    Kt, *_ = np.linalg.lstsq(g * U, M - b, rcond=None)
    return b, s, Kt.T
