"""Two-position calibration of the six IMU biases from logs: the classical analytic method (the
baseline) and the Kalman-filter method (:mod:`kfjax.filter.kalman`), for both kinds of data.

**Kinds of data.**  (1) one continuous log: static position 1, a rotation (the INS tracks it through
the gyros), static position 2, with segment metadata; (2) two or more separate static logs whose
nominal relative rotation comes from their static-segment attitudes or is given as
``rotations=[(axis, angle_deg), ...]``, one per gap between consecutive logs (the body turned by
``angle_deg`` about its own ``axis``: "x", "-y", ... or a 3-vector; "x axis up, then x axis down"
is ``("y", 180)``, or the command line's string ``"y,180"``; see
:func:`kfjax.filter.cal_data.normalise_rotations`).

**Analytic method.**  In each static position k the mean outputs are
``m_k = R_k^T u_1 + b`` with ``u_1`` the reference vector in the body axes of position 1
(``C_bn1^T [0, 0, g]`` for the accelerometers, ``C_bn1^T w_ie^n`` for the gyros), ``R_k = C_b1bk``
the known relative rotation and ``b`` the bias.  Least squares over the positions gives ``u_1`` and
``b`` except along directions that no rotation changes (the rotation axis for two positions): those
bias components are *not separable* and are resolved with the known magnitude ``|u_1|`` (normal
gravity, Earth rate), which needs the Earth model and, for a gyro, the level attitude to be right.
With a 180 deg turn about z, x and y are separable: ``b_xy = (m_1 + m_2)_xy / 2``.
"""

from __future__ import annotations

import dataclasses
import time
import warnings

import jax
import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import ConfigError, DataError, KfjaxWarning
from kfjax.core.units import DEG_PER_H, DEG_PER_SQRT_H, UG, UG_PER_SQRT_HZ
from kfjax.filter.cal_data import (
    cal_data_from_logs,
    kf_decimation_for,
    rate_used_hz,
)
from kfjax.filter.consistency import Consistency, assess
from kfjax.filter.kalman import (
    BIAS_NAMES,
    KalmanConfig,
    KalmanNoise,
    check_finite,
    kalman_filter_jit,
)
from kfjax.filter.kf_noise import choose_kalman_noise
from kfjax.filter.positions import (
    DISTINCT_POSITION_DEG,
    as_log_list,
    distinct_positions,
    position_means,
    positions_from_data,
    static_positions,
)

#: A KF bias component is *resolved* by the data when its posterior sigma is at most this fraction
#: of its prior sigma (the data carry at least 15 times the prior's information about it);
#: ``observable_gyro``/``observable_accel`` flag the resolved components, and only those are
#: applied by ``navigate --biases`` unless told otherwise.  Measured on simulated two-position
#: logs (x, y, z turns, both measurement sets, KF consistent): the components a turn separates
#: come out at 0.0003-0.09 of the prior, the rest at 0.31 or above; the weak ones in between are
#: real but slow information, e.g. the accelerometer along the axis of a turn about a horizontal
#: axis, which only the Earth rate's coupling with the tilt informs (0.31-0.59 of the prior,
#: errors of 400-650 micro-g against the truth's 100): at the former 0.5 they were applied.
RESOLVED_SIGMA_RATIO = 0.25
#: ... *weak* when at most this fraction (the data say something, not enough to apply it), and
#: *not resolved* above it (e.g. eps_z and nab_z with a turn about z: at their prior).
WEAK_SIGMA_RATIO = 0.9
#: What ``observable_*`` means: resolved.
OBSERVABLE_SIGMA_RATIO = RESOLVED_SIGMA_RATIO
#: The six bias components, in the order of x.
COMPONENTS = BIAS_NAMES  # (kept: an older name of the same tuple)


def resolution(sigma_over_prior, unobservable=()) -> list[str]:
    """``"resolved"``, ``"weak"`` or ``"not resolved"`` per component from its posterior sigma over
    its prior sigma (:data:`RESOLVED_SIGMA_RATIO`, :data:`WEAK_SIGMA_RATIO`); a component named in
    ``unobservable`` (the structural analysis') is ``"not resolved"`` whatever its sigma."""
    out = []
    for name, r in zip(COMPONENTS, np.asarray(sigma_over_prior, np.float64), strict=True):
        out.append("not resolved" if name in unobservable else
                   "resolved" if r <= RESOLVED_SIGMA_RATIO else
                   "weak" if r <= WEAK_SIGMA_RATIO else "not resolved")
    return out



@dataclasses.dataclass(frozen=True)
class BiasEstimate:
    """Calibrated biases in body axes, human units: ``gyro_bias_deg_per_h`` (3,),
    ``accel_bias_ug`` (3,), their 1-sigma (None for the analytic method; ``inf`` where the KF's
    covariance does not describe its errors, see :mod:`kfjax.filter.consistency`), the method, which
    components the data separate (analytic), the wall time (s), extras (KF result, history), and
    for the KF its :class:`~kfjax.filter.consistency.Consistency`, the KF rate used (Hz) and the noise
    it assumed with its source; ``detected_segments``, the segments found in the data of a log whose
    metadata named none (:func:`kfjax.noise.static_detect.with_detected_segments`)."""

    method: str
    gyro_bias_deg_per_h: np.ndarray
    accel_bias_ug: np.ndarray
    gyro_bias_sigma_deg_per_h: np.ndarray | None = None
    accel_bias_sigma_ug: np.ndarray | None = None
    separable_gyro: np.ndarray | None = None
    separable_accel: np.ndarray | None = None
    wall_time_s: float = 0.0
    extra: dict = dataclasses.field(default_factory=dict)
    consistency: Consistency | None = None
    observable_gyro: np.ndarray | None = None
    observable_accel: np.ndarray | None = None
    kf_rate_hz: float | None = None
    noise: dict | None = None
    sigma_over_prior: np.ndarray | None = None
    detected_segments: tuple | None = None
    structurally_unobservable: tuple | None = None

    @property
    def x_scaled(self) -> np.ndarray:
        """The bias vector x = [eps (deg/h), nab (micro-g)] (6,)."""
        return np.concatenate([self.gyro_bias_deg_per_h, self.accel_bias_ug])

    def to_dict(self) -> dict:
        d = {
            "method": self.method,
            "gyro_bias_deg_per_h": np.asarray(self.gyro_bias_deg_per_h).tolist(),
            "accel_bias_ug": np.asarray(self.accel_bias_ug).tolist(),
        }
        if self.gyro_bias_sigma_deg_per_h is not None:
            # no sigma (null) where the filter's covariance says nothing about its errors
            for key in ("gyro_bias_sigma_deg_per_h", "accel_bias_sigma_ug"):
                d[key] = [float(v) if np.isfinite(v) else None
                          for v in np.asarray(getattr(self, key), np.float64)]
        if self.separable_gyro is not None:
            d["separable_gyro"] = np.asarray(self.separable_gyro).tolist()
            d["separable_accel"] = np.asarray(self.separable_accel).tolist()
        if self.observable_gyro is not None:
            d["observable_gyro"] = [bool(v) for v in self.observable_gyro]
            d["observable_accel"] = [bool(v) for v in self.observable_accel]
        if self.sigma_over_prior is not None:
            r = np.asarray(self.sigma_over_prior, np.float64)
            labels = resolution(r, self.structurally_unobservable or ())
            d["sigma_over_prior"] = dict(zip(COMPONENTS, (float(v) for v in r), strict=True))
            d["resolution"] = dict(zip(COMPONENTS, labels, strict=True))
            d["resolution_rule"] = (f"resolved: posterior sigma <= {RESOLVED_SIGMA_RATIO} of the "
                                    f"prior sigma; weak: <= {WEAK_SIGMA_RATIO}; not resolved "
                                    "above, or where the structural analysis of the positions "
                                    "(kfjax observability) finds the component unobservable, "
                                    "whatever its sigma (a sigma that shrank through the priors "
                                    "of coupled states); observable_* = resolved")
            if self.structurally_unobservable is not None:
                d["structurally_unobservable"] = list(self.structurally_unobservable)
        if self.detected_segments is not None:
            d["detected_segments"] = [seg.to_dict() for seg in self.detected_segments]
        if self.kf_rate_hz is not None:
            d["kf_rate_hz"] = self.kf_rate_hz
        if self.noise is not None:
            d["noise"] = self.noise
        if self.consistency is not None:
            d["consistency"] = self.consistency.to_dict()
        d["wall_time_s"] = self.wall_time_s
        return d


def _solve_positions(ms, Rs, magnitude):
    """Least squares ``m_k = R_k^T u + b``; non-separable directions resolved by ``|u| = magnitude``.
    Returns ``(b, u, separable mask (3,))``."""
    A = np.concatenate([np.hstack([R.T, np.eye(3)]) for R in Rs])
    y = np.concatenate(ms)
    U, s, Vt = np.linalg.svd(A)
    tol = 1e-9 * s[0]
    rank = int(np.sum(s > tol))
    sol = Vt[:rank].T @ ((U[:, :rank].T @ y) / s[:rank])
    null = Vt[rank:]  # rows: null-space directions (du, db) with db = -du
    u, b = sol[:3], sol[3:]
    sep = np.ones(3, bool)
    if null.shape[0]:
        if null.shape[0] > 1:
            raise DataError("the static positions leave more than one bias direction "
                            "unseparated; the positions must differ by a rotation")
        a = null[0, :3] / np.linalg.norm(null[0, :3])
        # u + t a with |u + t a| = magnitude; pick the root nearest the minimum-norm solution
        # sign that matches the data (the measurements include u)
        ua = u @ a
        disc = ua**2 - (u @ u - magnitude**2)
        disc = max(disc, 0.0)
        roots = np.array([-ua + np.sqrt(disc), -ua - np.sqrt(disc)])
        m_mean = np.mean([R @ m for R, m in zip(Rs, ms, strict=True)], axis=0)
        t = roots[np.argmin(np.abs((u + roots[:, None] * a) @ a - m_mean @ a))]
        u = u + t * a
        b = np.mean([m - R.T @ u for R, m in zip(Rs, ms, strict=True)], axis=0)
        sep = np.abs(a) < 1e-6
    return b, u, sep


def calibrate_analytic(logs, rotations=None) -> BiasEstimate:
    """The classical analytic two-position (multi-position) calibration; see the module docstring.

    **Arguments:** ``logs`` (one continuous log with two static segments, or several static logs),
    ``rotations`` (for several logs: ``[(axis, angle_deg), ...]``).
    **Returns:** :class:`BiasEstimate` (no sigma; ``separable_*`` says which components the
    rotations separate; the others rely on the Earth model's |g| and |w_ie|).
    """
    t0 = time.perf_counter()
    pos = static_positions(positions_from_data(as_log_list(logs)), rotations)
    lg0 = pos[0][0]
    with jax.enable_x64(True):
        g = float(earth.normal_gravity(lg0.latitude_rad, lg0.height_m))
    W = earth.OMEGA_IE_RAD_PER_S
    ws, fs, Rs = [], [], []
    for lg, seg, R in pos:
        w, f = position_means(lg, seg)
        ws.append(w)
        fs.append(f)
        Rs.append(R)
    bg, _, sep_g = _solve_positions(ws, Rs, W)
    ba, _, sep_a = _solve_positions(fs, Rs, g)
    return BiasEstimate(
        method="two-position-analytic",
        gyro_bias_deg_per_h=bg / DEG_PER_H,
        accel_bias_ug=ba / UG,
        separable_gyro=sep_g,
        separable_accel=sep_a,
        wall_time_s=time.perf_counter() - t0,
    )


#: How an untrusted run's message names the source of its noise.
NOISE_SOURCE_TEXT = {"data": "from the data", "allan-fit": "from the Allan fit",
                     "truth": "from the simulated truth", "options": "given",
                     "given": "given", "default": "the defaults"}


def noise_note(noise_info: dict) -> str:
    """The consistency message's account of the KF noise: ARW, VRW and where they came from
    (:data:`NOISE_SOURCE_TEXT`); empty when ``noise_info`` holds no ARW."""
    if "arw_deg_per_sqrt_h" not in noise_info:
        return ""
    return (f"ARW {noise_info['arw_deg_per_sqrt_h']:.3g} deg/sqrt(h), VRW "
            f"{noise_info['vrw_ug_per_sqrt_hz']:.3g} micro-g/sqrt(Hz) "
            f"({NOISE_SOURCE_TEXT.get(noise_info.get('source'), 'given')})")


def _structurally_unobservable(logs, rotations, measurements) -> list[str]:
    """The bias components the structural analysis of the positions
    (:func:`kfjax.filter.observability.analyse_logs`) finds unobservable; [] where the positions
    cannot be analysed (the filter's own sigma then decide alone)."""
    from kfjax.filter.observability import analyse_logs

    try:
        res = analyse_logs(logs, rotations, measurements)
    except (ConfigError, DataError, ValueError, np.linalg.LinAlgError):
        return []
    return [n for n in COMPONENTS if n in res.unobservable]


def _beyond_prior_evidence(logs, prior_mean, prior_sigma) -> str | None:
    """A phrase when the static data bound a bias beyond the prior, else None (see
    :func:`kfjax.filter.cal_data.static_bias_lower_bounds`: the bound on the vector over sqrt(3)
    bounds its largest component; compared with the widest prior of that sensor, around the
    prior mean)."""
    from kfjax.filter.cal_data import static_bias_lower_bounds
    from kfjax.filter.consistency import EVIDENCE_PRIOR_SIGMA

    lo_g, lo_a = static_bias_lower_bounds(logs)
    out = []
    for lo, scale, unit, name, sl in ((lo_g, DEG_PER_H, "deg/h", "a gyro", slice(0, 3)),
                                      (lo_a, UG, "micro-g", "an accelerometer", slice(3, 6))):
        comp = lo / scale / np.sqrt(3.0) - float(np.max(np.abs(prior_mean[sl])))
        sig = float(np.max(prior_sigma[sl]))
        if comp > EVIDENCE_PRIOR_SIGMA * sig:
            out.append(f"the static data put {name} bias component at >= {comp:.3g} {unit}, "
                       f"{comp / sig:.3g} times the prior sigma {sig:.3g} {unit}")
    return "; ".join(out) or None


def calibrate_kf(
    logs,
    init: str | None = None,
    noise: KalmanNoise | None = None,
    kf_rate_hz: float | None = 10.0,
    rotations=None,
    jump_sigma_deg: float = 0.0,
    feedback: float = 1.0,
    linearise: str = "nominal",
    history: bool = False,
    gyro_bias0_deg_per_h=None,
    accel_bias0_ug=None,
    measurements: str = "velocity",
    noise_info: dict | None = None,
    relinearisations: int = 1,
    vel_noise_m_per_s="auto",
) -> BiasEstimate:
    """Two-position calibration with the 12-state KF (:func:`kfjax.filter.kalman.kalman_filter`).

    **Arguments:** ``logs`` (either kind of data), ``init`` (initial attitude: "truth", "coarse",
    "fine" over the first static segment; None: truth for a simulated log, else fine),
    ``noise`` (:class:`KalmanNoise`; default: from the data, with the zero-velocity noise
    ``vel_noise_m_per_s``, default ``"auto"``: :func:`kfjax.filter.kf_noise.choose_kalman_noise`),
    ``kf_rate_hz`` (None: the IMU rate), ``rotations`` and
    ``jump_sigma_deg`` (separate logs), ``feedback`` (1 closed loop, 0 open loop), ``linearise``,
    ``history`` (keep per-step estimates in ``extra["history"]``), the initial bias compensation
    (the prior mean), ``measurements`` (``"velocity"``, the paper's, or ``"velocity+earth-rate"``,
    :class:`~kfjax.filter.kalman.KalmanConfig`).  ``noise=None`` takes the noise from the data's
    static stretches at the KF rate (:func:`kfjax.filter.kf_noise.choose_kalman_noise`);
    ``noise_info`` is the ``info`` of that function for a ``noise`` chosen by it (where the noise
    came from decides the advice of an untrusted run; without it a given ``noise`` counts as the
    caller's).  ``relinearisations``: further passes, each started from the previous one's
    estimate with the prior's pull towards it removed (default 1; 0 is the paper's single pass;
    :class:`~kfjax.filter.kalman.KalmanConfig`): the first pass linearises the mechanisation at
    the prior mean, and on a turn with gravity off the rotation axis at a low KF rate that leaves
    an error second order in the biases (a y turn at 1 Hz, noise-free: eps_z 7.7e-4 deg/h off in
    one pass, 4e-7 with one relinearisation; ``benchmarks/bench_turn_matrix.py``).
    Every run is checked for consistency
    (:mod:`kfjax.filter.consistency`): an inconsistent or diverged run warns (:class:`KfjaxWarning`)
    and reports no sigma, or a rescaled one.
    **Returns:** :class:`BiasEstimate` with 1-sigma; ``extra["result"]`` the :class:`KalmanResult`.
    Raises :class:`NumericalError` naming the KF step if the filter goes non-finite.
    """
    from kfjax.filter.align import initial_attitude

    t0 = time.perf_counter()
    given = as_log_list(logs)
    logs = positions_from_data(given)
    detected = logs[0].segments if logs[0] is not given[0] else None
    # one position (one static stretch) calibrates too: what it cannot resolve stays at its prior,
    # and the warning after the run names it
    if noise is not None and noise_info is None:
        noise_info = {"source": "given",
                      "arw_deg_per_sqrt_h": float(noise.arw) / DEG_PER_SQRT_H,
                      "vrw_ug_per_sqrt_hz": float(noise.vrw) / UG_PER_SQRT_HZ}
    if noise is None:
        noise, noise_info = choose_kalman_noise(logs, kf_rate_hz=kf_rate_hz,
                                                vel_noise_m_per_s=vel_noise_m_per_s)
    with jax.enable_x64(True):
        C0 = initial_attitude(logs[0], init, noise=noise)
        d = kf_decimation_for(logs[0].rate_hz, kf_rate_hz)
        data = cal_data_from_logs(logs, d, C0, rotations, jump_sigma_deg)
        cfg = KalmanConfig(kf_decimation=d, feedback=feedback, linearise=linearise,
                           store_history=history, measurements=measurements,
                           relinearisations=int(relinearisations))
        bg0 = None if gyro_bias0_deg_per_h is None else np.asarray(gyro_bias0_deg_per_h) * DEG_PER_H
        ba0 = None if accel_bias0_ug is None else np.asarray(accel_bias0_ug) * UG
        res = kalman_filter_jit(data, noise, cfg, bg0, ba0)
        check_finite(res, data, cfg, where=f"{logs[0].source}: calibration Kalman filter")
        extra = {"result": res}
        if history:
            extra["history"] = jax.tree_util.tree_map(np.asarray, res.history)
        est = np.concatenate([np.asarray(res.gyro_bias_rad_per_s) / DEG_PER_H,
                              np.asarray(res.accel_bias_m_per_s2) / UG])
        sig = np.concatenate([np.asarray(res.gyro_bias_sigma_rad_per_s) / DEG_PER_H,
                              np.asarray(res.accel_bias_sigma_m_per_s2) / UG])
        prior_mean = np.concatenate([np.zeros(3) if gyro_bias0_deg_per_h is None else
                                     np.broadcast_to(gyro_bias0_deg_per_h, 3),
                                     np.zeros(3) if accel_bias0_ug is None else
                                     np.broadcast_to(accel_bias0_ug, 3)]).astype(np.float64)
        prior_sig = np.concatenate([np.asarray(noise.gyro_bias0_sigma_rad_per_s) / DEG_PER_H,
                                    np.asarray(noise.accel_bias0_sigma_m_per_s2) / UG])
        note = noise_note(noise_info)
        cons = assess(res.nis_sum, res.n_updates, est, prior_mean, prior_sig, noise_note=note,
                      where=f"{logs[0].source}: calibration KF",
                      noise_source=noise_info.get("source"),
                      beyond_prior=_beyond_prior_evidence(logs, prior_mean, prior_sig))
        if not cons.trusted:
            warnings.warn(KfjaxWarning(cons.message), stacklevel=2)
        # resolved: posterior sigma at most RESOLVED_SIGMA_RATIO of the prior (before any
        # inflation of the sigma by the consistency check)
        ratio = sig / prior_sig
        unobs = _structurally_unobservable(logs, rotations, measurements)
        labels = resolution(ratio, unobs)
        observable = np.array([lab == "resolved" for lab in labels])
        n_pos = distinct_positions(logs, rotations)
        if n_pos == 1:  # e.g. two static stretches with no turn between them
            unresolved = [f"{n} ({lab}, sigma {r:.2f} of its prior)"
                          for n, lab, r in zip(COMPONENTS, labels, ratio, strict=True)
                          if lab != "resolved"]
            warnings.warn(KfjaxWarning(
                f"{logs[0].source}: the calibration data hold one static position (one static "
                f"stretch, or no turn of more than {DISTINCT_POSITION_DEG:g} deg between them): a "
                "single position cannot separate the horizontal biases from the attitude; "
                + (f"not resolved: {', '.join(unresolved)}" if unresolved else
                   "every component nevertheless reads as resolved, which one position cannot "
                   "give: check the noise and the segments")), stacklevel=2)
        sig = sig * cons.sigma_scale
        return BiasEstimate(
            method="kf",
            gyro_bias_deg_per_h=est[:3],
            accel_bias_ug=est[3:],
            gyro_bias_sigma_deg_per_h=sig[:3],
            accel_bias_sigma_ug=sig[3:],
            wall_time_s=time.perf_counter() - t0,
            extra=extra,
            consistency=cons,
            observable_gyro=observable[:3],
            observable_accel=observable[3:],
            sigma_over_prior=ratio,
            kf_rate_hz=rate_used_hz(logs[0].rate_hz, d),
            noise=noise_info,
            detected_segments=detected,
            structurally_unobservable=tuple(unobs),
        )
