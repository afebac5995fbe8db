"""IMU simulator, part 2: the static calibration scenarios (static base, single-axis turntable).

The geometry and the increments are described in :mod:`kfjax.sim._error_model`'s docstring
(the model of the true IMU on a static base or a turntable, sample layout, random streams).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any

import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.rotation import dcm_from_euler_np, dcm_from_rotvec, dcm_to_quat, quat_mul
from kfjax.core.units import DEG
from kfjax.io.data import ImuLog, Segment, Truth
from kfjax.sim._error_model import (
    _AXIS_TERMS,
    _GL_NODES,
    _GL_WEIGHTS,
    ImuErrorModel,
    _measured_increments,
    _seed_sequence,
)

# ------------------------------------------------------------------------------------------------
# Geometry helpers (NumPy, float64)
# ------------------------------------------------------------------------------------------------


def _x64(fn, *args):
    import jax

    with jax.enable_x64(True):
        return np.asarray(fn(*args), dtype=np.float64)


def _euler_deg(c_bn) -> tuple[float, float, float]:
    from kfjax.core.rotation import euler_from_dcm

    r, p, h = _x64(lambda c: np.stack(euler_from_dcm(c)), c_bn)
    return float(r / DEG) + 0.0, float(p / DEG) + 0.0, float(h / DEG) + 0.0


_AXES = {"x": (1.0, 0.0, 0.0), "y": (0.0, 1.0, 0.0), "z": (0.0, 0.0, 1.0)}


def _parse_axis(axis) -> tuple[np.ndarray, Any]:
    """Unit body axis from "x"/"y"/"z" (optionally "-x" etc.) or a 3-vector; also the label kept
    in the segment metadata."""
    if isinstance(axis, str):
        s = axis.strip().lower()
        sign = -1.0 if s.startswith("-") else 1.0
        key = s.lstrip("+-")
        if key in _AXES:
            return sign * np.array(_AXES[key]), s
        try:
            vec = [float(v) for v in s.split(",")]
        except ValueError:
            vec = []
        if len(vec) != 3:
            raise ConfigError(
                f"rotation_axis: expected x, y, z (optionally signed) or 3 numbers, got {axis!r}"
            )
        axis = vec
    vec = np.asarray(axis, dtype=np.float64)
    if vec.shape != (3,) or not np.all(np.isfinite(vec)) or np.linalg.norm(vec) == 0:
        raise ConfigError(f"rotation_axis: expected a finite non-zero 3-vector, got {axis!r}")
    u = vec / np.linalg.norm(vec)
    return u, u.tolist()


def smooth_rotation_angle(t_s, duration_s: float, angle_rad: float):
    """Turntable angle profile ``theta(t) = A (u - sin(2 pi u) / (2 pi))``, ``u = t / T``, t
    clipped to [0, T]: zero rate and acceleration at both ends, mean rate ``A / T``, peak rate
    ``2 A / T``."""
    u = np.clip(np.asarray(t_s, dtype=np.float64) / duration_s, 0.0, 1.0)
    return angle_rad * (u - np.sin(2.0 * np.pi * u) / (2.0 * np.pi))


def _n_samples(name: str, seconds: float, rate_hz: float, allow_zero: bool) -> int:
    try:
        seconds = float(seconds)
    except (TypeError, ValueError):
        raise ConfigError(f"{name}: expected a number of seconds, got {seconds!r}") from None
    if not math.isfinite(seconds) or seconds < 0 or (seconds == 0 and not allow_zero):
        raise ConfigError(f"{name}: must be {'>= 0' if allow_zero else '> 0'} s, got {seconds!r}")
    n = seconds * rate_hz
    k = int(round(n))
    if abs(n - k) > 1e-6 * max(1.0, n):
        raise ConfigError(
            f"{name} = {seconds} s is not a whole number of samples at {rate_hz} Hz; "
            f"choose a multiple of {1.0 / rate_hz} s"
        )
    return k


def _check_rate(rate_hz) -> float:
    try:
        rate = float(rate_hz)
    except (TypeError, ValueError):
        rate = float("nan")
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"rate_hz: sample rate must be a positive number (Hz), got {rate_hz!r}")
    return rate


def _check_site(latitude_deg, longitude_deg, height_m) -> tuple[float, float, float]:
    vals = []
    for name, v in (("latitude_deg", latitude_deg), ("longitude_deg", longitude_deg),
                    ("height_m", height_m)):
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = float("nan")
        if not math.isfinite(f):
            raise ConfigError(f"{name}: expected a finite number, got {v!r}")
        vals.append(f)
    if abs(vals[0]) > 90.0:
        raise ConfigError(f"latitude_deg: must be within [-90, 90], got {latitude_deg!r}")
    if not -1e4 < vals[2] < 1e5:
        raise ConfigError(f"height_m: must be within (-10 km, 100 km), got {height_m!r}")
    return vals[0], vals[1], vals[2]


def _check_angles(**angles) -> None:
    for name, v in angles.items():
        try:
            f = float(v)
        except (TypeError, ValueError):
            f = float("nan")
        if not math.isfinite(f):
            raise ConfigError(f"{name}: expected a finite angle in degrees, got {v!r}")


# ------------------------------------------------------------------------------------------------
# The core generator
# ------------------------------------------------------------------------------------------------


def _generate(
    *,
    rate_hz: float,
    latitude_deg: float,
    longitude_deg: float,
    height_m: float,
    roll_deg: float,
    pitch_deg: float,
    heading_deg: float,
    n_static1: int,
    n_rot: int,
    n_static2: int,
    axis: np.ndarray | None,
    axis_label: Any,
    angle_rad: float,
    errors: ImuErrorModel,
    ss: np.random.SeedSequence,
    sample_kind: str,
    truth_rate_hz: float,
    segment_names: Sequence[str],
    extra: dict,
) -> ImuLog:
    from kfjax.core.earth import OMEGA_IE_RAD_PER_S, normal_gravity

    if not isinstance(errors, ImuErrorModel):
        raise ConfigError(f"errors: expected an ImuErrorModel, got {type(errors).__name__}")
    if sample_kind not in ("increment", "rate"):
        raise ConfigError(f"sample_kind: expected 'increment' or 'rate', got {sample_kind!r}")
    _check_angles(roll_deg=roll_deg, pitch_deg=pitch_deg, heading_deg=heading_deg)
    tr = _check_rate(truth_rate_hz)
    dt = 1.0 / rate_hz
    n = n_static1 + n_rot + n_static2
    if n == 0:
        raise ConfigError("the scenario has no samples: give a positive duration")
    lat = latitude_deg * DEG
    g = float(_x64(normal_gravity, lat, height_m))
    w_ie_n = np.array([0.0, OMEGA_IE_RAD_PER_S * math.cos(lat), OMEGA_IE_RAD_PER_S * math.sin(lat)])
    f_n = np.array([0.0, 0.0, g])
    c0 = dcm_from_euler_np(roll_deg * DEG, pitch_deg * DEG, heading_deg * DEG)
    c2 = c0 @ _x64(dcm_from_rotvec, axis * angle_rad) if n_rot else c0

    # True interval-mean rates (rad/s, m/s^2); static parts exactly C^T w and C^T f.
    rate_g = np.empty((n, 3))
    rate_a = np.empty((n, 3))
    rate_g[:n_static1] = c0.T @ w_ie_n
    rate_a[:n_static1] = c0.T @ f_n
    rate_g[n_static1 + n_rot:] = c2.T @ w_ie_n
    rate_a[n_static1 + n_rot:] = c2.T @ f_n
    rot_time = n_rot * dt
    if n_rot:
        s0 = np.arange(n_rot) * dt
        s1 = np.arange(1, n_rot + 1) * dt
        nodes = 0.5 * (s0 + s1)[:, None] + 0.5 * dt * _GL_NODES[None, :]
        th = smooth_rotation_angle(nodes, rot_time, angle_rad)
        wq = 0.5 * _GL_WEIGHTS[None, :]  # mean over the interval = sum(wq * f)
        mean_cos = np.sum(wq * np.cos(th), axis=1)[:, None]
        mean_sin = np.sum(wq * np.sin(th), axis=1)[:, None]
        mean_1mc = np.sum(wq * 2.0 * np.sin(0.5 * th) ** 2, axis=1)[:, None]
        dth = (smooth_rotation_angle(s1, rot_time, angle_rad)
               - smooth_rotation_angle(s0, rot_time, angle_rad))[:, None]
        u_g = c0.T @ w_ie_n
        u_a = c0.T @ f_n
        sl = slice(n_static1, n_static1 + n_rot)
        rate_g[sl] = (u_g * mean_cos - np.cross(axis, u_g) * mean_sin
                      + np.dot(axis, u_g) * axis * mean_1mc + axis * (dth / dt))
        rate_a[sl] = (u_a * mean_cos - np.cross(axis, u_a) * mean_sin
                      + np.dot(axis, u_a) * axis * mean_1mc)

    # Errors.
    gyro, accel, bg, ba = _measured_increments(rate_g * dt, rate_a * dt, errors, dt, ss)
    error_free = (not any(np.any(errors.vector_si(x)) for x in _AXIS_TERMS)
                  and not errors.has_scale_or_misalignment)
    if sample_kind == "rate":
        if error_free:
            gyro, accel = rate_g, rate_a
        else:
            gyro, accel = gyro / dt, accel / dt
    t_s = np.arange(1, n + 1, dtype=np.float64) / rate_hz

    # Truth series at ~truth_rate_hz (sample-end times).
    decim = max(1, int(round(rate_hz / tr)))
    idx = np.arange(decim - 1, n, decim)
    t_series = t_s[idx]
    q0 = _x64(dcm_to_quat, c0)
    if n_rot:
        theta = smooth_rotation_angle(t_series - n_static1 * dt, rot_time, angle_rad)
        q_rot = np.concatenate([np.cos(0.5 * theta)[:, None],
                                np.sin(0.5 * theta)[:, None] * axis[None, :]], axis=1)
        q_series = quat_mul(np.ascontiguousarray(np.broadcast_to(q0, q_rot.shape)), q_rot)
    else:
        q_series = np.broadcast_to(q0, (idx.size, 4)).copy()
    truth = Truth(
        gyro_bias_rad_per_s=errors.gyro_bias_rad_per_s.copy(),
        accel_bias_m_per_s2=errors.accel_bias_m_per_s2.copy(),
        noise=errors.to_dict(),
        initial_roll_pitch_heading_deg=(float(roll_deg), float(pitch_deg), float(heading_deg)),
        series_t_s=t_series,
        series_quat_bn=q_series,
        series_gyro_bias_rad_per_s=np.ascontiguousarray(bg[idx]),
        series_accel_bias_m_per_s2=np.ascontiguousarray(ba[idx]),
    )

    # Segments.
    segs = []
    t1 = n_static1 * dt
    if n_static1:
        segs.append(Segment(segment_names[0], "static", 0.0, t1, float(roll_deg), float(pitch_deg),
                            float(heading_deg)))
    if n_rot:
        segs.append(Segment(segment_names[1], "rotation", t1, t1 + rot_time, axis=axis_label,
                            angle_deg=angle_rad / DEG))
        if n_static2:
            r2, p2, h2 = _euler_deg(c2)
            segs.append(Segment(segment_names[2], "static", t1 + rot_time, n * dt, r2, p2, h2))
    return ImuLog(
        t_s=t_s,
        gyro=np.ascontiguousarray(gyro, dtype=np.float64),
        accel=np.ascontiguousarray(accel, dtype=np.float64),
        kind=sample_kind,  # type: ignore[arg-type]
        rate_hz=rate_hz,
        latitude_rad=lat,
        longitude_rad=longitude_deg * DEG,
        height_m=float(height_m),
        segments=tuple(segs),
        truth=truth,
        source="<simulated>",
        extra=extra,
    )


# ------------------------------------------------------------------------------------------------
# Default error models
# ------------------------------------------------------------------------------------------------

#: Paper (Wen et al. 2021): navigation-grade RLG 0.01 deg/h, accelerometer 50 micro-g (1 sigma).
PAPER_GYRO_BIAS_SIGMA_DEG_PER_H = 0.01
PAPER_ACCEL_BIAS_SIGMA_UG = 50.0
#: Default navigation-grade white noise (the paper's IMU: ARW 0.002 deg/sqrt(h)).
PAPER_ARW_DEG_PER_SQRT_H = 0.002
PAPER_VRW_UG_PER_SQRT_HZ = 5.0
#: PSINS test_align_two_position.m IMU errors.
PSINS_GYRO_BIAS_SIGMA_DEG_PER_H = 0.01
PSINS_ACCEL_BIAS_SIGMA_UG = 100.0
PSINS_ARW_DEG_PER_SQRT_H = 1e-4
PSINS_VRW_UG_PER_SQRT_HZ = 1.0

_BIAS_STREAM, _CAL_STREAM, _NAV_STREAM = 0, 1, 2


def _scenario_streams(seed) -> list[np.random.SeedSequence]:
    """(bias draw, calibration/first log noise, navigation/second log noise) streams of a seed."""
    return _seed_sequence(seed).spawn(3)


def _draw_biases(seed, gyro_sigma_deg_per_h: float, accel_sigma_ug: float):
    rng = np.random.default_rng(_scenario_streams(seed)[_BIAS_STREAM])
    gb = rng.standard_normal(3) * gyro_sigma_deg_per_h
    ab = rng.standard_normal(3) * accel_sigma_ug
    return tuple(gb.tolist()), tuple(ab.tolist())


def _model_with_drawn_biases(seed, gyro_bias, accel_bias, g_sigma, a_sigma, **noise):
    gb, ab = _draw_biases(seed, g_sigma, a_sigma)
    return ImuErrorModel(
        gyro_bias_deg_per_h=gb if gyro_bias is None else gyro_bias,
        accel_bias_ug=ab if accel_bias is None else accel_bias,
        **noise,
    )


def paper_error_model(
    seed: int = 0,
    *,
    gyro_bias_deg_per_h=None,
    accel_bias_ug=None,
    gyro_bias_sigma_deg_per_h: float = PAPER_GYRO_BIAS_SIGMA_DEG_PER_H,
    accel_bias_sigma_ug: float = PAPER_ACCEL_BIAS_SIGMA_UG,
) -> ImuErrorModel:
    """The paper's navigation-grade IMU: biases (deg/h, micro-g) drawn per axis from
    N(0, 0.01 deg/h) and N(0, 50 micro-g) with ``seed`` (or given), ARW 0.002 deg/sqrt(h),
    VRW 5 micro-g/sqrt(Hz), Gaussian white noise, no bias instability, RRW or quantisation."""
    return _model_with_drawn_biases(
        seed, gyro_bias_deg_per_h, accel_bias_ug, gyro_bias_sigma_deg_per_h, accel_bias_sigma_ug,
        arw_deg_per_sqrt_h=PAPER_ARW_DEG_PER_SQRT_H, vrw_ug_per_sqrt_hz=PAPER_VRW_UG_PER_SQRT_HZ,
    )


#: The generic navigation-grade default (used by the CLI for ``static`` and ``two-position``).
navigation_grade_error_model = paper_error_model


def psins_error_model(
    seed: int = 0,
    *,
    gyro_bias_deg_per_h=None,
    accel_bias_ug=None,
    gyro_bias_sigma_deg_per_h: float = PSINS_GYRO_BIAS_SIGMA_DEG_PER_H,
    accel_bias_sigma_ug: float = PSINS_ACCEL_BIAS_SIGMA_UG,
) -> ImuErrorModel:
    """PSINS ``test_align_two_position.m`` IMU: biases drawn per axis from N(0, 0.01 deg/h) and
    N(0, 100 micro-g) with ``seed`` (random sign and magnitude at the IMU level, or given),
    ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)."""
    return _model_with_drawn_biases(
        seed, gyro_bias_deg_per_h, accel_bias_ug, gyro_bias_sigma_deg_per_h, accel_bias_sigma_ug,
        arw_deg_per_sqrt_h=PSINS_ARW_DEG_PER_SQRT_H, vrw_ug_per_sqrt_hz=PSINS_VRW_UG_PER_SQRT_HZ,
    )


# ------------------------------------------------------------------------------------------------
# Scenarios
# ------------------------------------------------------------------------------------------------

#: Default site of ``static`` / ``two-position`` / PSINS (PSINS demo: 34 N, 116 E, 480 m).
PSINS_SITE = (34.0, 116.0, 480.0)
#: Default site of ``paper``: Xi'an (the paper's tests; nominal coordinates and height).
PAPER_SITE = (34.25, 108.95, 400.0)


def simulate_static(
    *,
    duration_s: float = 600.0,
    rate_hz: float = 100.0,
    latitude_deg: float = PSINS_SITE[0],
    longitude_deg: float = PSINS_SITE[1],
    height_m: float = PSINS_SITE[2],
    roll_deg: float = 0.0,
    pitch_deg: float = 0.0,
    heading_deg: float = 0.0,
    errors: ImuErrorModel,
    seed: int = 0,
    sample_kind: str = "increment",
    truth_rate_hz: float = 10.0,
) -> ImuLog:
    """A static IMU log.

    **Arguments:** ``duration_s`` (s, a whole number of samples), ``rate_hz`` (Hz), site
    (``latitude_deg``, ``longitude_deg`` in deg, ``height_m``), attitude (``roll_deg``,
    ``pitch_deg``, ``heading_deg``: the :mod:`kfjax.core.rotation` Euler convention), ``errors`` (an
    :class:`ImuErrorModel`; ``ImuErrorModel.none()`` for a perfect IMU), ``seed`` (int >= 0),
    ``sample_kind`` ("increment" or "rate"), ``truth_rate_hz`` (rate of the truth series).

    **Returns:** an :class:`ImuLog` with one static segment and :class:`Truth` filled.
    """
    rate = _check_rate(rate_hz)
    lat, lon, h = _check_site(latitude_deg, longitude_deg, height_m)
    n = _n_samples("duration_s", duration_s, rate, allow_zero=False)
    ss = _scenario_streams(seed)[_CAL_STREAM]
    return _generate(
        rate_hz=rate, latitude_deg=lat, longitude_deg=lon, height_m=h, roll_deg=roll_deg,
        pitch_deg=pitch_deg, heading_deg=heading_deg, n_static1=n, n_rot=0, n_static2=0, axis=None,
        axis_label=None, angle_rad=0.0, errors=errors, ss=ss, sample_kind=sample_kind,
        truth_rate_hz=truth_rate_hz, segment_names=("static",),
        extra={"scenario": "static", "seed": int(seed)},
    )


def simulate_two_position(
    *,
    static1_s: float = 140.0,
    rotation_s: float = 20.0,
    static2_s: float = 140.0,
    rotation_axis="z",
    rotation_angle_deg: float = 180.0,
    rate_hz: float = 100.0,
    latitude_deg: float = PSINS_SITE[0],
    longitude_deg: float = PSINS_SITE[1],
    height_m: float = PSINS_SITE[2],
    roll_deg: float = 0.0,
    pitch_deg: float = 0.0,
    heading_deg: float = 0.0,
    errors: ImuErrorModel,
    seed: int = 0,
    sample_kind: str = "increment",
    truth_rate_hz: float = 10.0,
) -> ImuLog:
    """One continuous two-position log: static, a turntable rotation about a BODY axis, static.

    **Arguments:** ``static1_s``, ``rotation_s`` (> 0), ``static2_s`` (s, whole numbers of samples;
    defaults are the PSINS demo's 140 / 20 / 140 s), ``rotation_axis`` ("x", "y", "z", optionally
    signed "-z", or a body 3-vector), ``rotation_angle_deg`` (deg, default 180, positive
    right-handed about the axis), the site, the initial attitude (roll/pitch/heading deg),
    ``errors``, ``seed``, ``sample_kind``, ``truth_rate_hz`` as in :func:`simulate_static`.

    The angle follows :func:`smooth_rotation_angle` (mean rate ``angle / rotation_s``, peak twice
    that); ``C_bn(t) = C_bn0 exp(theta(t) [a x])``.  Segments: "position1" (static, initial
    attitude), "rotation" (axis, angle), "position2" (static, attitude after the turn).
    """
    return _two_position(
        static1_s=static1_s, rotation_s=rotation_s, static2_s=static2_s,
        rotation_axis=rotation_axis, rotation_angle_deg=rotation_angle_deg, rate_hz=rate_hz,
        latitude_deg=latitude_deg, longitude_deg=longitude_deg, height_m=height_m,
        roll_deg=roll_deg, pitch_deg=pitch_deg, heading_deg=heading_deg, errors=errors, seed=seed,
        sample_kind=sample_kind, truth_rate_hz=truth_rate_hz,
        extra={"scenario": "two-position", "seed": int(seed)},
    )


def _two_position(*, static1_s, rotation_s, static2_s, rotation_axis, rotation_angle_deg, rate_hz,
                  latitude_deg, longitude_deg, height_m, roll_deg, pitch_deg, heading_deg, errors,
                  seed, sample_kind, truth_rate_hz, extra: dict) -> ImuLog:
    rate = _check_rate(rate_hz)
    lat, lon, h = _check_site(latitude_deg, longitude_deg, height_m)
    n1 = _n_samples("static1_s", static1_s, rate, allow_zero=True)
    nr = _n_samples("rotation_s", rotation_s, rate, allow_zero=False)
    n2 = _n_samples("static2_s", static2_s, rate, allow_zero=True)
    axis, label = _parse_axis(rotation_axis)
    try:
        angle = float(rotation_angle_deg)
    except (TypeError, ValueError):
        angle = float("nan")
    if not math.isfinite(angle):
        raise ConfigError(
            f"rotation_angle_deg: expected a finite angle, got {rotation_angle_deg!r}"
        )
    ss = _scenario_streams(seed)[_CAL_STREAM]
    return _generate(
        rate_hz=rate, latitude_deg=lat, longitude_deg=lon, height_m=h, roll_deg=roll_deg,
        pitch_deg=pitch_deg, heading_deg=heading_deg, n_static1=n1, n_rot=nr, n_static2=n2,
        axis=axis, axis_label=label, angle_rad=angle * DEG, errors=errors, ss=ss,
        sample_kind=sample_kind, truth_rate_hz=truth_rate_hz,
        segment_names=("position1", "rotation", "position2"), extra=extra,
    )


#: Paper scenario defaults (s): 591 s static, an 18 s 180 deg turn about body z (peak table rate
#: 2 A / T = 20 deg/s, the rate the paper sets), 591 s static: a 20 min calibration log.
PAPER_STATIC1_S = 591.0
PAPER_ROTATION_S = 18.0
PAPER_STATIC2_S = 591.0
PAPER_NAVIGATION_S = 3600.0


def simulate_paper(
    seed: int = 0,
    *,
    errors: ImuErrorModel | None = None,
    rate_hz: float = 200.0,
    static1_s: float = PAPER_STATIC1_S,
    rotation_s: float = PAPER_ROTATION_S,
    static2_s: float = PAPER_STATIC2_S,
    calibration_duration_s: float | None = None,
    rotation_axis="z",
    rotation_angle_deg: float = 180.0,
    navigation_duration_s: float = PAPER_NAVIGATION_S,
    latitude_deg: float = PAPER_SITE[0],
    longitude_deg: float = PAPER_SITE[1],
    height_m: float = PAPER_SITE[2],
    roll_deg: float = 0.0,
    pitch_deg: float = 0.0,
    heading_deg: float = 0.0,
    navigation_roll_deg: float = 0.0,
    navigation_pitch_deg: float = 0.0,
    navigation_heading_deg: float = 0.0,
    sample_kind: str = "increment",
    truth_rate_hz: float = 10.0,
) -> tuple[ImuLog, ImuLog]:
    """The paper's setting: ``(calibration_log, navigation_log)``.

    Navigation-grade IMU at 200 Hz (:func:`paper_error_model`: biases drawn from the seed with
    sigma 0.01 deg/h and 50 micro-g, ARW 0.002 deg/sqrt(h), VRW 5 micro-g/sqrt(Hz)) unless
    ``errors`` is given (then used verbatim, its biases included).

    - calibration log (20 min): ``static1_s`` = 591 s static at (roll, pitch, heading) =
      (0, 0, 0) deg, an ``rotation_s`` = 18 s turn of ``rotation_angle_deg`` = 180 deg about body
      ``rotation_axis`` = z (smooth profile, peak rate 20 deg/s as in the paper), ``static2_s`` =
      591 s static.  ``calibration_duration_s``, when given, sets both static parts to
      ``(calibration_duration_s - rotation_s) / 2``.
    - navigation log: a SEPARATE static log of ``navigation_duration_s`` = 3600 s at
      (``navigation_roll_deg``, ``navigation_pitch_deg``, ``navigation_heading_deg``) = (0, 0, 0);
      the same error model (same constant biases) with independent noise.

    Site: Xi'an, 34.25 N, 108.95 E, 400 m (nominal).  Both logs come from ``seed``; the bias draw,
    the calibration noise and the navigation noise use independent child streams.
    """
    if errors is None:
        errors = paper_error_model(seed)
    if calibration_duration_s is not None:
        try:
            half = (float(calibration_duration_s) - float(rotation_s)) / 2.0
        except (TypeError, ValueError):
            half = float("nan")
        if not (math.isfinite(half) and half >= 0):
            raise ConfigError(
                f"calibration_duration_s: must be >= rotation_s ({rotation_s} s), "
                f"got {calibration_duration_s!r}"
            )
        static1_s = static2_s = half
    common = dict(rate_hz=rate_hz, latitude_deg=latitude_deg, longitude_deg=longitude_deg,
                  height_m=height_m, errors=errors, seed=seed, sample_kind=sample_kind,
                  truth_rate_hz=truth_rate_hz)
    cal = _two_position(
        static1_s=static1_s, rotation_s=rotation_s, static2_s=static2_s,
        rotation_axis=rotation_axis, rotation_angle_deg=rotation_angle_deg, roll_deg=roll_deg,
        pitch_deg=pitch_deg, heading_deg=heading_deg,
        extra={"scenario": "paper", "role": "calibration", "seed": int(seed)}, **common,
    )
    rate = _check_rate(rate_hz)
    lat, lon, h = _check_site(latitude_deg, longitude_deg, height_m)
    n = _n_samples("navigation_duration_s", navigation_duration_s, rate, allow_zero=False)
    nav = _generate(
        rate_hz=rate, latitude_deg=lat, longitude_deg=lon, height_m=h,
        roll_deg=navigation_roll_deg, pitch_deg=navigation_pitch_deg,
        heading_deg=navigation_heading_deg, n_static1=n, n_rot=0, n_static2=0, axis=None,
        axis_label=None, angle_rad=0.0, errors=errors, ss=_scenario_streams(seed)[_NAV_STREAM],
        sample_kind=sample_kind, truth_rate_hz=truth_rate_hz, segment_names=("navigation",),
        extra={"scenario": "paper", "role": "navigation", "seed": int(seed)},
    )
    return cal, nav


#: PSINS demo: initial attitude error of the filter (deg) and velocity measurement noise (m/s).
PSINS_INITIAL_ATTITUDE_ERROR_DEG = (0.1, 0.1, 0.5)
PSINS_VELOCITY_NOISE_M_PER_S = 0.01


def simulate_psins_two_position(
    seed: int = 0,
    *,
    errors: ImuErrorModel | None = None,
    rate_hz: float = 100.0,
    static1_s: float = 140.0,
    rotation_s: float = 20.0,
    static2_s: float = 140.0,
    rotation_axis="z",
    rotation_angle_deg: float = 180.0,
    latitude_deg: float = PSINS_SITE[0],
    longitude_deg: float = PSINS_SITE[1],
    height_m: float = PSINS_SITE[2],
    roll_deg: float = 0.0,
    pitch_deg: float = 0.0,
    heading_deg: float = 0.0,
    sample_kind: str = "increment",
    truth_rate_hz: float = 10.0,
) -> ImuLog:
    """PSINS ``test_align_two_position.m`` (the scenario the PSINS comparison tests use): 100 Hz
    at 34 N, 116 E, 480 m; 140 s static, a 180 deg yaw turn in 20 s (about body z, level
    attitude, heading 0), 140 s static.

    ``errors`` default :func:`psins_error_model` (biases drawn from ``seed`` with sigma 0.01 deg/h
    and 100 micro-g, ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)).  The filter's initial attitude
    error [0.1, 0.1, 0.5] deg and the velocity measurement noise 0.01 m/s are properties of the
    filter, not of the data: they are stored in ``log.extra["psins_initial_attitude_error_deg"]``
    and ``log.extra["psins_velocity_noise_m_per_s"]``.
    """
    if errors is None:
        errors = psins_error_model(seed)
    extra = {
        "scenario": "psins-two-position",
        "seed": int(seed),
        "psins_initial_attitude_error_deg": list(PSINS_INITIAL_ATTITUDE_ERROR_DEG),
        "psins_velocity_noise_m_per_s": PSINS_VELOCITY_NOISE_M_PER_S,
    }
    return _two_position(
        static1_s=static1_s, rotation_s=rotation_s, static2_s=static2_s,
        rotation_axis=rotation_axis, rotation_angle_deg=rotation_angle_deg, rate_hz=rate_hz,
        latitude_deg=latitude_deg, longitude_deg=longitude_deg, height_m=height_m,
        roll_deg=roll_deg, pitch_deg=pitch_deg, heading_deg=heading_deg, errors=errors, seed=seed,
        sample_kind=sample_kind, truth_rate_hz=truth_rate_hz, extra=extra,
    )
