"""From logs to the filter's arrays: :class:`~kfjax.filter.kalman.CalData` built from one continuous
log or several separate static logs, the KF decimation for a wanted rate, the static-step flags.

This is the calibration layer beside the single loading path (:func:`kfjax.load_log`): the filter
(:mod:`kfjax.filter.kalman`) takes arrays only and knows nothing of :class:`~kfjax.ImuLog`.
"""

from __future__ import annotations

import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.rotation import dcm_from_euler_np
from kfjax.core.units import DEG
from kfjax.filter.kalman import CalData
from kfjax.io.data import ImuLog, increments_from_rates

#: Above this mean angular rate over a KF step (rad/s) a log without segment metadata counts as
#: rotating (0.5 deg/s: far above Earth rate, a navigation-grade bias and MEMS noise at 10 Hz).
ROTATION_DETECT_RAD_PER_S = 0.5 * DEG


def _relative_rotation(axis, angle_deg) -> np.ndarray:
    """``C_b1b2`` of a rotation of the body by ``angle_deg`` about its own ``axis`` ("x", "-y", or
    a 3-vector)."""
    if isinstance(axis, str):
        s = axis.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        s = s.lstrip("+-")
        if s not in ("x", "y", "z"):
            raise ConfigError(f"rotation axis must be x, y, z (optionally signed) or a 3-vector, "
                              f"got {axis!r}")
        a = sign * np.eye(3)[("x", "y", "z").index(s)]
    else:
        a = np.asarray(axis, np.float64).reshape(3)
        if not np.linalg.norm(a) > 0:
            raise ConfigError(f"rotation axis must be non-zero, got {axis!r}")
        a = a / np.linalg.norm(a)
    th = float(angle_deg) * DEG
    k = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
    return np.eye(3) + np.sin(th) * k + (1.0 - np.cos(th)) * (k @ k)


def _segment_dcm(seg) -> np.ndarray | None:
    if seg is None or seg.roll_deg is None or seg.pitch_deg is None or seg.heading_deg is None:
        return None
    return dcm_from_euler_np(seg.roll_deg * DEG, seg.pitch_deg * DEG, seg.heading_deg * DEG)


def hold_flags(log, kf_decimation: int, n_kf: int) -> np.ndarray:
    """(n_kf,) 1.0 for KF steps inside a static segment after its first step (see
    :class:`CalData`).  Without segment metadata, static steps are found from the gyro rate."""
    d = kf_decimation
    t = np.asarray(log.t_s, np.float64)[: n_kf * d].reshape(n_kf, d)
    t_end = t[:, -1]
    T = d * log.dt_s
    hold = np.zeros(n_kf)
    statics = [s for s in log.segments if s.kind == "static"]
    if statics:
        tol = 1e-6 * log.dt_s
        for s in statics:
            inside = (t_end - T >= s.start_s - tol) & (t_end <= s.end_s + tol)
            idx = np.flatnonzero(inside)
            if idx.size:
                hold[idx[1:]] = 1.0
        return hold
    dth, _ = log.increments()
    w = np.linalg.norm(np.asarray(dth[: n_kf * d]).reshape(n_kf, d, 3).sum(1), axis=-1) / T
    moving = w > ROTATION_DETECT_RAD_PER_S
    pad = max(1, int(round(1.0 / T)))  # dilate by ~1 s on each side
    if moving.any():
        moving = np.convolve(moving.astype(float), np.ones(2 * pad + 1), "same") > 0
    static = ~moving
    first = np.concatenate([[True], ~static[:-1]]) & static
    hold[static & ~first] = 1.0
    return hold


#: A given rotation is contradicted when the gravity direction it predicts for a static position
#: is this far (deg) from the measured one (an accelerometer bias of 50 milli-g tilts it by 3 deg).
ROTATION_GRAVITY_TOL_DEG = 15.0


def _up_axis(f) -> str:
    """The body axis nearest the measured 'up' (the specific force), e.g. ``+z``."""
    i = int(np.argmax(np.abs(f)))
    return f"{'+' if f[i] > 0 else '-'}{'xyz'[i]}"


def _mean_specific_force(log) -> np.ndarray:
    """The mean specific force (body axes, m/s^2) of a (static) log."""
    return np.asarray(log.rates()[1], np.float64).mean(axis=0)


#: How ``rotations`` is written (for the messages).
ROTATIONS_FORMAT = ("one (axis, angle_deg) per gap between consecutive logs: the body turned by "
                    "angle_deg about its own axis ('x', '-y', ... or a 3-vector), e.g. "
                    "[('y', 180.0)] or ['y,180']")


def normalise_rotations(rotations) -> list[tuple] | None:
    """``rotations`` as a list of ``(axis, angle_deg)``: each entry a pair ``(axis, angle_deg)``
    (``axis`` "x", "-y", ... or a 3-vector; ``angle_deg`` in degrees) or the command line's string
    ``"AXIS,ANGLE_DEG"`` (``"y,180"``).  None stays None.  Anything else raises
    :class:`ConfigError` saying how to write it (:data:`ROTATIONS_FORMAT`)."""
    if rotations is None:
        return None
    if isinstance(rotations, (str, bytes)) or not hasattr(rotations, "__len__"):
        raise ConfigError(f"rotations must be a list, {ROTATIONS_FORMAT}; got {rotations!r}")
    out = []
    for r in rotations:
        if isinstance(r, str):
            parts = [p.strip() for p in r.split(",")]
            if len(parts) != 2:
                raise ConfigError(f"rotation {r!r}: expected 'AXIS,ANGLE_DEG' (e.g. 'y,180')")
            axis, angle = parts
        else:
            try:
                axis, angle = r
            except (TypeError, ValueError):
                raise ConfigError(f"rotation {r!r}: expected {ROTATIONS_FORMAT}") from None
        try:
            angle = float(angle)
        except (TypeError, ValueError):
            raise ConfigError(f"rotation {r!r}: the angle must be a number (deg)") from None
        if not np.isfinite(angle):
            raise ConfigError(f"rotation {r!r}: the angle must be finite")
        _relative_rotation(axis, angle)  # checks the axis
        out.append((axis, angle))
    return out


def check_rotation_count(logs, rotations) -> list[tuple] | None:
    """``rotations`` normalised (:func:`normalise_rotations`); raise :class:`ConfigError` unless
    they (None, or one per gap between separate logs) fit ``logs``; the message says what to give
    instead."""
    rotations = normalise_rotations(rotations)
    if rotations is None or len(rotations) == len(logs) - 1:
        return rotations
    if len(logs) == 1:
        raise ConfigError(
            f"{logs[0].source}: --rotation is the turn between separate static logs; this is one "
            "continuous log, whose positions and the turn between them come from its segments "
            "(its metadata, or found in the data): omit --rotation (or split the log into one "
            "log per position and give one --rotation per gap)")
    raise ConfigError(f"{len(logs)} separate logs need {len(logs) - 1} --rotation (one per gap "
                      f"between consecutive logs, e.g. --rotation y,180), got {len(rotations)}")


#: The noise margin of :func:`static_bias_lower_bounds`, in white 1-sigma of a stretch's mean.
BOUND_NOISE_SIGMAS = 5.0


def static_bias_lower_bounds(logs) -> tuple[float, float]:
    """What the static data alone say about the size of the biases: ``(gyro_rad_per_s,
    accel_m_per_s2)``, lower bounds on the magnitude of the gyro and accelerometer bias vectors.

    At rest the gyro measures the Earth rate plus its bias and the accelerometer the local gravity
    plus its bias, whatever the attitude, so by the triangle inequality ``|bias| >= | |mean| -
    reference | - |noise of the mean|``.  Per static stretch the noise of the mean is bounded by
    :data:`BOUND_NOISE_SIGMAS` x its white 1-sigma (the samples' scatter over sqrt(n), all three axes;
    vibration and sway inflate the scatter and so the margin); the bound is the median over the
    stretches (a bias is in every stretch, motion only in some), floored at 0.  Evidence, not an
    estimate: it does not say which component."""
    from kfjax.core.earth import OMEGA_IE_RAD_PER_S, normal_gravity

    per = {"g": [], "a": []}
    for lg in ([logs] if isinstance(logs, ImuLog) else list(logs)):
        omega, f = (np.asarray(a, np.float64) for a in lg.rates())
        g = float(normal_gravity(float(lg.latitude_rad), float(lg.height_m)))
        stretches = [(seg.start_s, seg.end_s) for seg in lg.static_segments()]
        for a, b in stretches or [(float(lg.t_s[0]), float(lg.t_s[-1]))]:
            m = (lg.t_s >= a) & (lg.t_s <= b)
            n = int(m.sum())
            if n < 10:
                continue
            for key, x, ref in (("g", omega[m], OMEGA_IE_RAD_PER_S), ("a", f[m], g)):
                noise = BOUND_NOISE_SIGMAS * float(np.sqrt(np.sum(x.var(axis=0)) / n))
                per[key].append(abs(float(np.linalg.norm(x.mean(axis=0))) - ref) - noise)
    return tuple(max(0.0, float(np.median(v))) if v else 0.0 for v in (per["g"], per["a"]))


def check_rotation_against_gravity(f_first, f_k, R, given, first_source, source) -> float:
    """Raise :class:`ConfigError` when the relative rotation ``R`` (body of the first position to
    body of this one) contradicts the measured gravity: a static position's mean specific force
    ``f_k`` (body axes, m/s^2) must equal ``R^T f_first`` up to :data:`ROTATION_GRAVITY_TOL_DEG`.
    ``given``: the ``(axis, angle_deg)`` rotations that made ``R``, for the message (None: ``R``
    came from the logs' segment attitudes).  Returns the angle (deg) between the predicted and
    measured gravity directions."""
    a = np.asarray(f_first, np.float64) / np.linalg.norm(f_first)
    b = np.asarray(f_k, np.float64) / np.linalg.norm(f_k)
    pred = R.T @ a
    ang = float(np.degrees(np.arccos(np.clip(pred @ b, -1.0, 1.0))))
    if ang > ROTATION_GRAVITY_TOL_DEG:
        text = ("given rotation " + " then ".join(f"{ax},{float(deg):g}" for ax, deg in given)
                if given else "rotation from the logs' segment attitudes")
        raise ConfigError(
            f"{source}: the {text} does not match the data: the measured gravity "
            f"puts {_up_axis(a)} up in {first_source} and {_up_axis(b)} up here, where the "
            f"rotation predicts {_up_axis(pred)} up ({ang:.0f} deg from what the data show); "
            "give the rotation that turns the first position into this one (for 'x up, then x "
            "down': y,180)")
    return ang


def cal_data_from_logs(
    logs,
    kf_decimation: int,
    C_bn0,
    rotations=None,
    jump_sigma_deg: float = 0.0,
) -> CalData:
    """Build :class:`CalData` from one continuous log or several separate static logs.

    **Arguments:**

    - ``logs``: an :class:`~kfjax.ImuLog` or a sequence of them (one site; rates that agree to
      :data:`RATE_MATCH_REL_TOL`: the first log's sample interval is used for all).  Several logs
      are concatenated; at the first KF step of log j the body is rotated by the nominal relative
      rotation from log j-1.
    - ``kf_decimation``: IMU samples per KF step (each log is trimmed to a multiple).
    - ``C_bn0``: initial attitude estimate (3, 3) at the start of the first log.
    - ``rotations``: for several logs, ``[(axis, angle_deg), ...]`` (one per gap: the body rotated
      by ``angle_deg`` about its own axis); default: from the logs' static-segment nominal attitudes
      (``C_b1b2 = C_bn1^T C_bn2``).
    - ``jump_sigma_deg``: 1-sigma (deg, per axis) of the relative rotation, added to the attitude
      covariance at each jump.
    """
    if isinstance(logs, ImuLog):
        logs = [logs]
    logs = list(logs)
    if not logs:
        raise ConfigError("calibration needs at least one log")
    d = int(kf_decimation)
    base = logs[0]
    check_same_rate(logs)
    rotations = check_rotation_count(logs, rotations)
    dth_all, dv_all, hold_all, jump_all, jvar_all = [], [], [], [], []
    for j, lg in enumerate(logs):
        n_kf = lg.n_samples // d
        if n_kf < 2:
            raise ConfigError(f"{lg.source}: {lg.n_samples} samples are too short for the "
                              f"calibration filter at {d} samples per KF step")
        if lg.kind == "rate":  # one IMU, one sample interval: the first log's
            dth = increments_from_rates(lg.gyro, base.dt_s)
            dv = increments_from_rates(lg.accel, base.dt_s)
        else:
            dth, dv = lg.increments()
        dth_all.append(np.asarray(dth[: n_kf * d], np.float64))
        dv_all.append(np.asarray(dv[: n_kf * d], np.float64))
        hold = hold_flags(lg, d, n_kf)
        jump = np.broadcast_to(np.eye(3), (n_kf, 3, 3)).copy()
        jvar = np.zeros(n_kf)
        if j > 0:
            if rotations is not None:
                R = _relative_rotation(*rotations[j - 1])
                given = [rotations[j - 1]]
            else:
                given = None
                prev_s = [s for s in logs[j - 1].segments if s.kind == "static"]
                next_s = [s for s in lg.segments if s.kind == "static"]
                C1 = _segment_dcm(prev_s[-1] if prev_s else None)
                C2 = _segment_dcm(next_s[0] if next_s else None)
                if C1 is None or C2 is None:
                    raise ConfigError(
                        f"{lg.source}: no nominal relative rotation from {logs[j - 1].source} "
                        "(the logs carry no static-segment attitudes); give it, e.g. "
                        "--rotation y,180 for 'x axis up, then x axis down'"
                    )
                R = C1.T @ C2
            check_rotation_against_gravity(_mean_specific_force(logs[j - 1]),
                                           _mean_specific_force(lg), R, given,
                                           logs[j - 1].source, lg.source)
            jump[0] = R
            jvar[0] = (jump_sigma_deg * DEG) ** 2
            hold[0] = 0.0
        hold_all.append(hold)
        jump_all.append(jump)
        jvar_all.append(jvar)
    f = lambda a: jnp.asarray(np.concatenate(a), jnp.float64)  # noqa: E731
    return CalData(
        dtheta_rad=f(dth_all),
        dv_m_per_s=f(dv_all),
        dt_s=jnp.asarray(base.dt_s, jnp.float64),
        lat_rad=jnp.asarray(base.latitude_rad, jnp.float64),
        lon_rad=jnp.asarray(base.longitude_rad, jnp.float64),
        height_m=jnp.asarray(base.height_m, jnp.float64),
        C_bn0=jnp.asarray(C_bn0, jnp.float64),
        hold=f(hold_all),
        jump=f(jump_all),
        jump_phi_var_rad2=f(jvar_all),
    )


#: Separate logs of one IMU are accepted when their (estimated) rates agree to this relative
#: tolerance (time stamps of separate files give rates that differ in the 5th or 6th digit).
RATE_MATCH_REL_TOL = 1e-3


def kf_decimation_for(rate_hz: float, kf_rate_hz: float | None) -> int:
    """IMU samples per KF (or navigation) step for a wanted rate (None: the IMU rate): the nearest
    whole decimation ``max(1, round(rate_hz / kf_rate_hz))``, so any IMU rate works (64.05 Hz at a
    wanted 10 Hz gives 6 samples, 10.675 Hz); the rate used is :func:`rate_used_hz`."""
    if kf_rate_hz is None:
        return 1
    if not (kf_rate_hz > 0) or not np.isfinite(kf_rate_hz):
        raise ConfigError(f"KF rate must be a positive number of Hz, got {kf_rate_hz}")
    return max(1, int(round(rate_hz / kf_rate_hz)))


def rate_used_hz(rate_hz: float, decimation: int) -> float:
    """The step rate (Hz) an IMU rate gives at a whole ``decimation``."""
    return float(rate_hz) / int(decimation)


def check_same_rate(logs, what: str = "separate calibration logs") -> float:
    """The common rate (Hz) of ``logs`` (the first log's): rates that agree to
    :data:`RATE_MATCH_REL_TOL` relative are one IMU's; a larger mismatch raises, naming both."""
    base = logs[0]
    for lg in logs[1:]:
        if abs(lg.rate_hz - base.rate_hz) > RATE_MATCH_REL_TOL * base.rate_hz:
            raise ConfigError(
                f"{lg.source}: rate {lg.rate_hz:.6g} Hz differs from {base.source}'s "
                f"{base.rate_hz:.6g} Hz by {abs(lg.rate_hz / base.rate_hz - 1):.2g} relative "
                f"(more than {RATE_MATCH_REL_TOL:g}); {what} must come from one IMU at one rate")
    return float(base.rate_hz)
