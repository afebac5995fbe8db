"""Moving-vehicle trajectories: a motion profile -> the true trajectory -> the ideal IMU by inverse
strapdown -> the IMU error model on top (NumPy, float64).

**Motion profile** (:class:`MotionSegment`): segments of constant along-track acceleration
``accel_m_per_s2`` and constant heading rate ``turn_rate_deg_per_s`` (clockwise from north
positive), with the speed held within ``[0, max_speed_m_per_s]``, and body pitch/roll offsets
``pitch_deg``/``roll_deg`` held over the segment.  The road is level and the height constant (the
vertical channel of kfjax's navigation is held), so the ENU velocity is
``s [sin psi, cos psi, 0]``; the body y axis (forward) points along the heading, tilted by pitch
and roll.  Pitch and roll are smoothed by two passes of a moving average of
``attitude_smoothing_s`` (continuous, piecewise-quadratic: no rate steps); the vehicle's own pitch
in acceleration (``pitch_per_accel_deg``, nose up when accelerating) and roll in turns
(``roll_per_lateral_accel_deg``) are added before smoothing.

**True trajectory**: speed ``s`` and heading ``psi`` at the sample instants ``t_k = k dt``
(``k = 0 .. N``), attitude ``C_bn(t_k) = Rz(-psi) Rx(pitch) Ry(roll)``, and the position integrated
from the velocity by *the forward mechanisation's own rule*
(:func:`kfjax.nav.strapdown.strapdown_update`: trapezoidal, ``dlat = T v_N / (R_M(lat_k) + h)``,
``dlon = T v_E / ((R_N(lat_mid) + h) cos lat_mid)``),
so position is not a second source of discretisation error.

**Inverse strapdown** (:func:`inverse_strapdown`): the increments ``(dtheta_k, dv_k)`` for which the
forward mechanisation at full rate (``decimation = 1``, exact attitude update, coning/sculling on)
reproduces ``C_bn``, ``v`` and the position at every sample instant, to rounding:

* attitude: ``C_{k+1} = exp(-[zeta x]) C_k exp([phi x])``, ``zeta = (w_ie(lat_k) + w_en(v_half)) T``
  with ``v_half = (v_k + v_{k+1}) / 2`` (the forward predicts it to ~1e-9 m/s at 100 Hz),
  so ``phi_k = log(C_k^T exp([zeta x]) C_{k+1})`` (rotation vector from the skew part, exact for
  angles < 90 deg); the coning term of the two-sample algorithm,
  ``phi = dtheta + dtheta_prev x dtheta / 12``, is undone by fixed-point iteration (contraction
  ``|dtheta| / 12``, converged to rounding in a few passes);
* velocity: ``v_{k+1} - v_k - (g - (2 w_ie + w_en) x v_half) T = (I - [zeta_0 x] / 2) C_k dv_sf``
  (``zeta_0`` with the transport rate at ``v_k``; solved in closed form), then the rotation and
  sculling terms, ``dv_sf = dv + h + dtheta x h / 3 + (dtheta_prev x dv + dv_prev x dtheta) / 12``
  with ``h = dtheta x dv / 2``, undone by fixed-point iteration.  The first sample's "previous"
  increment is itself (the default of :func:`kfjax.nav.strapdown.navigate`).

This is the discrete inverse of kfjax's mechanisation; the external check that it is also a
faithful IMU is pyins' sine-velocity case (``tests/test_trajectory.py``, pyins generates its own
IMU there).  Memory: about 1 kB per sample, computed in chunks of ``CHUNK`` samples.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kfjax.core import earth as _earth
from kfjax.core.errors import ConfigError
from kfjax.core.rotation import dcm_from_rotvec_batch
from kfjax.core.units import DEG
from kfjax.io.data import ImuLog, Segment, Truth
from kfjax.sim._error_model import ImuErrorModel, _measured_increments
from kfjax.sim._static import _x64

#: samples per chunk of the vectorised inverse (bounds memory at ~0.3 GB)
CHUNK = 262144


@dataclasses.dataclass(frozen=True)
class MotionSegment:
    """One segment of a motion profile (SI at the edges where named so).

    ``duration_s``: length (s); ``accel_m_per_s2``: along-track acceleration (speed clipped to
    ``[0, max_speed_m_per_s]``); ``turn_rate_deg_per_s``: heading rate (clockwise from north);
    ``pitch_deg``/``roll_deg``: body attitude offsets held over the segment (smoothed);
    ``name``: label for the log's segment list.
    """

    duration_s: float
    accel_m_per_s2: float = 0.0
    turn_rate_deg_per_s: float = 0.0
    pitch_deg: float = 0.0
    roll_deg: float = 0.0
    max_speed_m_per_s: float = math.inf
    name: str = "drive"


@dataclasses.dataclass(frozen=True)
class MotionProfile:
    """A static lead-in of ``static_s`` seconds then ``segments``; initial heading, site, rate and
    the attitude-dynamics constants (see the module docstring)."""

    segments: tuple[MotionSegment, ...]
    static_s: float = 300.0
    heading_deg: float = 0.0
    latitude_deg: float = 34.25
    longitude_deg: float = 108.95
    height_m: float = 400.0
    rate_hz: float = 100.0
    attitude_smoothing_s: float = 1.0
    pitch_per_accel_deg: float = 0.3
    roll_per_lateral_accel_deg: float = 0.5
    base_roll_deg: float = 0.0
    base_pitch_deg: float = 0.0


@dataclasses.dataclass
class TrueTrajectory:
    """The true state at the instants ``t_s[k] = k dt``, ``k = 0..N`` (N + 1 rows): ``lat_rad``,
    ``lon_rad``, ``height_m`` (constant), ``vel_enu_m_per_s`` (N+1, 3), ``roll_rad``,
    ``pitch_rad``, ``heading_rad`` (the kfjax Euler convention), ``speed_m_per_s``; ``n_static``:
    samples of the static lead-in."""

    t_s: np.ndarray
    lat_rad: np.ndarray
    lon_rad: np.ndarray
    height_m: float
    vel_enu_m_per_s: np.ndarray
    roll_rad: np.ndarray
    pitch_rad: np.ndarray
    heading_rad: np.ndarray
    speed_m_per_s: np.ndarray
    n_static: int
    rate_hz: float

    @property
    def n_samples(self) -> int:
        return self.t_s.shape[0] - 1

    def distance_m(self) -> float:
        return float(np.sum(0.5 * (self.speed_m_per_s[1:] + self.speed_m_per_s[:-1]))
                     / self.rate_hz)

    def C_bn(self, sl=slice(None)) -> np.ndarray:
        return dcm_from_euler_batch(self.roll_rad[sl], self.pitch_rad[sl], self.heading_rad[sl])

    def offset_en_m(self) -> np.ndarray:
        """[east, north] offset (m) from the first point, as :meth:`NavState.offset_en_m`."""
        r_m, r_n = radii(self.lat_rad[0])
        h = self.height_m
        e = (self.lon_rad - self.lon_rad[0]) * (r_n + h) * math.cos(self.lat_rad[0])
        n = (self.lat_rad - self.lat_rad[0]) * (r_m + h)
        return np.stack([e, n], axis=1)


# --- the Earth model (kfjax.core.earth in float64) and rotations in NumPy (kfjax.core.rotation's formulas)


def radii(lat):
    """``(R_M, R_N)`` (m) of :func:`kfjax.core.earth.radii`, as NumPy float64."""
    r_m, r_n = _x64(_earth.radii, lat)
    return r_m, r_n


def normal_gravity(lat, h):
    """:func:`kfjax.core.earth.normal_gravity` (m/s^2), as NumPy float64."""
    return _x64(_earth.normal_gravity, lat, h)


def earth_rate_n(lat):
    """:func:`kfjax.core.earth.earth_rate_n` (rad/s, ENU), as NumPy float64."""
    return _x64(_earth.earth_rate_n, lat)


def transport_rate_n(v, lat, h):
    """:func:`kfjax.core.earth.transport_rate_n` (rad/s, ENU), as NumPy float64."""
    return _x64(_earth.transport_rate_n, v, lat, h)


def rotvec_from_dcm_batch(m):
    """Rotation vector of rotation matrices (..., 3, 3) with angles < 90 deg, from the skew part
    (accurate for small angles, unlike the trace)."""
    s = 0.5 * np.stack([m[..., 2, 1] - m[..., 1, 2], m[..., 0, 2] - m[..., 2, 0],
                        m[..., 1, 0] - m[..., 0, 1]], -1)
    sn = np.linalg.norm(s, axis=-1)
    small = sn < 1e-6
    safe = np.where(small, 1.0, sn)
    scale = np.where(small, 1.0 + sn**2 / 6.0 + 3.0 * sn**4 / 40.0,
                     np.arcsin(np.minimum(safe, 1.0)) / safe)
    return s * scale[..., None]


def dcm_from_euler_batch(roll, pitch, heading):
    """``C_bn = Rz(-heading) Rx(pitch) Ry(roll)`` for arrays of angles (rad)."""
    cr, sr = np.cos(roll), np.sin(roll)
    cp, sp = np.cos(pitch), np.sin(pitch)
    ch, sh = np.cos(-heading), np.sin(-heading)
    o, z = np.ones_like(roll), np.zeros_like(roll)
    rz = np.stack([np.stack([ch, -sh, z], -1), np.stack([sh, ch, z], -1),
                   np.stack([z, z, o], -1)], -2)
    rx = np.stack([np.stack([o, z, z], -1), np.stack([z, cp, -sp], -1),
                   np.stack([z, sp, cp], -1)], -2)
    ry = np.stack([np.stack([cr, z, sr], -1), np.stack([z, o, z], -1),
                   np.stack([-sr, z, cr], -1)], -2)
    return rz @ rx @ ry


# --- profile -> trajectory ------------------------------------------------------------------------


def _samples(name, seconds, rate):
    n = float(seconds) * rate
    k = int(round(n))
    if not math.isfinite(n) or n < 0 or abs(n - k) > 1e-6 * max(1.0, n):
        raise ConfigError(f"{name} = {seconds} s is not a whole, non-negative number of samples "
                          f"at {rate} Hz; choose a multiple of {1.0 / rate} s")
    return k


def _smooth(x, width):
    if width <= 1:
        return x
    kern = np.ones(width) / width
    pad = width // 2
    for _ in range(2):
        xp = np.concatenate([np.full(pad, x[0]), x, np.full(width - 1 - pad, x[-1])])
        x = np.convolve(xp, kern, mode="valid")
    return x


def trajectory_from_profile(profile: MotionProfile) -> TrueTrajectory:
    """The true trajectory of ``profile`` at its sample instants (see the module docstring)."""
    rate = float(profile.rate_hz)
    if not (math.isfinite(rate) and rate > 0):
        raise ConfigError(f"rate_hz: must be a positive number, got {profile.rate_hz!r}")
    dt = 1.0 / rate
    n_static = _samples("static_s", profile.static_s, rate)
    counts = [_samples(f"segment {i} duration_s", s.duration_s, rate)
              for i, s in enumerate(profile.segments)]
    n = n_static + sum(counts)
    if n < 2:
        raise ConfigError("the motion profile has fewer than 2 samples: give positive durations")
    acc = np.zeros(n)
    turn = np.zeros(n)
    vmax = np.full(n, np.inf)
    pitch_off = np.zeros(n + 1)
    roll_off = np.zeros(n + 1)
    k = n_static
    for seg, c in zip(profile.segments, counts):
        acc[k:k + c] = seg.accel_m_per_s2
        turn[k:k + c] = seg.turn_rate_deg_per_s * DEG
        vmax[k:k + c] = seg.max_speed_m_per_s
        pitch_off[k + 1:k + c + 1] = seg.pitch_deg * DEG
        roll_off[k + 1:k + c + 1] = seg.roll_deg * DEG
        k += c
    speed = np.zeros(n + 1)
    s = 0.0
    # sequential clip (speed limits make it path-dependent); cheap: one float op per sample
    s_list = np.empty(n)
    a_dt = acc * dt
    for i in range(n):
        s = min(max(s + a_dt[i], 0.0), vmax[i])
        s_list[i] = s
    speed[1:] = s_list
    heading = profile.heading_deg * DEG + np.concatenate([[0.0], np.cumsum(turn * dt)])
    # vehicle dynamics on the body attitude (before smoothing)
    a_long = np.concatenate([[0.0], np.diff(speed) / dt])
    a_lat = speed * np.concatenate([[0.0], turn])
    pitch = profile.pitch_per_accel_deg * DEG * a_long + pitch_off
    roll = profile.roll_per_lateral_accel_deg * DEG * a_lat + roll_off
    w = max(1, int(round(profile.attitude_smoothing_s * rate)))
    pitch = profile.base_pitch_deg * DEG + _smooth(pitch, w)
    roll = profile.base_roll_deg * DEG + _smooth(roll, w)
    pitch[: n_static + 1] = profile.base_pitch_deg * DEG
    roll[: n_static + 1] = profile.base_roll_deg * DEG
    vel = np.stack([speed * np.sin(heading), speed * np.cos(heading), np.zeros(n + 1)], axis=1)
    lat, lon = _integrate_position(vel, profile.latitude_deg * DEG, profile.longitude_deg * DEG,
                                   float(profile.height_m), dt)
    return TrueTrajectory(
        t_s=np.arange(n + 1) * dt, lat_rad=lat, lon_rad=lon, height_m=float(profile.height_m),
        vel_enu_m_per_s=vel, roll_rad=roll, pitch_rad=pitch, heading_rad=heading,
        speed_m_per_s=speed, n_static=n_static, rate_hz=rate)


def _integrate_position(vel, lat0, lon0, h, dt):
    """The forward mechanisation's trapezoidal position rule, vectorised by fixed-point iteration
    on the latitude (the radii change by ~1e-5 relative over 100 km: converged in 4 passes)."""
    vmid = 0.5 * (vel[1:] + vel[:-1])
    lat = np.full(vel.shape[0], lat0)
    for _ in range(5):
        r_m, _ = radii(lat[:-1])
        dlat = dt * vmid[:, 1] / (r_m + h)
        new = np.concatenate([[0.0], np.cumsum(dlat)])
        lat = lat0 + new
    lat_mid = lat[:-1] + 0.5 * dlat
    _, r_n = radii(lat_mid)
    dlon = dt * vmid[:, 0] / ((r_n + h) * np.cos(lat_mid))
    lon = lon0 + np.concatenate([[0.0], np.cumsum(dlon)])
    return lat, lon


# --- inverse strapdown --------------------------------------------------------------------------


def _inverse_chunk(C, v, lat, h, dt, prev_th, prev_dv):
    """Increments of one chunk: ``C`` (m+1, 3, 3), ``v`` (m+1, 3), ``lat`` (m+1,)."""
    w_ie = earth_rate_n(lat[:-1])
    w_en0 = transport_rate_n(v[:-1], lat[:-1], h)  # at the step's start: the dv rotation term
    v_half = 0.5 * (v[:-1] + v[1:])  # the forward's predicted mid-step velocity, to ~1e-9 m/s
    w_en = transport_rate_n(v_half, lat[:-1], h)
    zeta = (w_ie + w_en) * dt
    m = np.swapaxes(C[:-1], -1, -2) @ dcm_from_rotvec_batch(zeta) @ C[1:]
    phi = rotvec_from_dcm_batch(m)
    th = phi.copy()
    for _ in range(6):
        pa = np.concatenate([th[:1] if prev_th is None else prev_th[None], th[:-1]])
        th = phi - np.cross(pa, th) / 12.0
    pa = np.concatenate([th[:1] if prev_th is None else prev_th[None], th[:-1]])
    g = np.zeros_like(v[:-1])
    g[:, 2] = -normal_gravity(lat[:-1], h)
    x = v[1:] - v[:-1] - (g - np.cross(2.0 * w_ie + w_en, v_half)) * dt
    a = 0.5 * (w_ie + w_en0) * dt  # (I - [a x])^-1 x = (x + a x x + a (a . x)) / (1 + |a|^2)
    y = (x + np.cross(a, x) + a * np.sum(a * x, -1, keepdims=True)) / (1.0 + np.sum(a * a, -1,
                                                                                  keepdims=True))
    dv_sf = np.einsum("kji,kj->ki", C[:-1], y)
    dv = dv_sf.copy()
    for _ in range(8):
        pv = np.concatenate([dv[:1] if prev_dv is None else prev_dv[None], dv[:-1]])
        half = 0.5 * np.cross(th, dv)
        dv = dv_sf - half - np.cross(th, half) / 3.0 - (np.cross(pa, dv) + np.cross(pv, th)) / 12.0
    return th, dv


def inverse_strapdown(traj: TrueTrajectory) -> tuple[np.ndarray, np.ndarray]:
    """Ideal increments ``(dtheta_rad, dv_m_per_s)``, shape (N, 3), of ``traj`` (see the module
    docstring)."""
    n = traj.n_samples
    dt = 1.0 / traj.rate_hz
    dth = np.empty((n, 3))
    dv = np.empty((n, 3))
    prev_th = prev_dv = None
    for a in range(0, n, CHUNK):
        b = min(n, a + CHUNK)
        sl = slice(a, b + 1)
        th, dvc = _inverse_chunk(traj.C_bn(sl), traj.vel_enu_m_per_s[sl], traj.lat_rad[sl],
                                 traj.height_m, dt, prev_th, prev_dv)
        dth[a:b], dv[a:b] = th, dvc
        prev_th, prev_dv = th[-1], dvc[-1]
    return dth, dv


# --- the IMU log ---------------------------------------------------------------------------------


def _quat_from_dcm_batch(c):
    """Scalar-first b->n quaternions of DCMs (..., 3, 3), Shepperd's method (any angle)."""
    c = np.asarray(c)
    tr = np.trace(c, axis1=-2, axis2=-1)
    d = np.stack([tr, c[..., 0, 0], c[..., 1, 1], c[..., 2, 2]], -1)
    i = np.argmax(d, axis=-1)
    q = np.empty(c.shape[:-2] + (4,))
    w = {0: (1.0 + tr), 1: (1.0 + 2 * c[..., 0, 0] - tr), 2: (1.0 + 2 * c[..., 1, 1] - tr),
         3: (1.0 + 2 * c[..., 2, 2] - tr)}
    a, b_, e = c[..., 2, 1] - c[..., 1, 2], c[..., 0, 2] - c[..., 2, 0], c[..., 1, 0] - c[..., 0, 1]
    f, g, h = c[..., 0, 1] + c[..., 1, 0], c[..., 0, 2] + c[..., 2, 0], c[..., 1, 2] + c[..., 2, 1]
    for j in range(4):
        m = i == j
        r = np.sqrt(np.maximum(w[j][m], 1e-300))
        s = 0.5 / r
        rows = {0: (0.5 * r, a[m] * s, b_[m] * s, e[m] * s),
                1: (a[m] * s, 0.5 * r, f[m] * s, g[m] * s),
                2: (b_[m] * s, f[m] * s, 0.5 * r, h[m] * s),
                3: (e[m] * s, g[m] * s, h[m] * s, 0.5 * r)}[j]
        q[m] = np.stack(rows, -1)
    return q * np.where(q[..., :1] < 0, -1.0, 1.0)


def imu_log_from_trajectory(traj: TrueTrajectory, errors: ImuErrorModel, ss, *,
                            sample_kind: str = "increment", truth_rate_hz: float = 10.0,
                            extra: dict | None = None, segments=None) -> ImuLog:
    """The simulated IMU log of ``traj``: ideal increments by :func:`inverse_strapdown`, then the
    errors of ``errors`` drawn from ``ss`` (a :class:`numpy.random.SeedSequence`), exactly as the
    static simulator applies them; the truth series (attitude, total biases, position and ENU
    velocity) at ``truth_rate_hz`` at the sample-end times."""
    if not isinstance(errors, ImuErrorModel):
        raise ConfigError(f"errors: expected an ImuErrorModel, got {type(errors).__name__}")
    if sample_kind not in ("increment", "rate"):
        raise ConfigError(f"sample_kind: expected 'increment' or 'rate', got {sample_kind!r}")
    dt = 1.0 / traj.rate_hz
    dth, dv = inverse_strapdown(traj)
    n = dth.shape[0]
    gyro, accel, bg, ba = _measured_increments(dth, dv, errors, dt, ss)
    if sample_kind == "rate":
        gyro, accel = gyro / dt, accel / dt
    t_s = np.arange(1, n + 1, dtype=np.float64) * dt
    decim = max(1, int(round(traj.rate_hz / float(truth_rate_hz))))
    idx = np.arange(decim - 1, n, decim)
    j = idx + 1  # trajectory rows at the sample ends
    truth = Truth(
        gyro_bias_rad_per_s=errors.gyro_bias_rad_per_s.copy(),
        accel_bias_m_per_s2=errors.accel_bias_m_per_s2.copy(),
        noise=errors.to_dict(),
        initial_roll_pitch_heading_deg=(float(traj.roll_rad[0] / DEG),
                                        float(traj.pitch_rad[0] / DEG),
                                        float(np.mod(traj.heading_rad[0] / DEG, 360.0))),
        series_t_s=t_s[idx],
        series_quat_bn=_quat_from_dcm_batch(traj.C_bn(j)),
        series_gyro_bias_rad_per_s=np.ascontiguousarray(bg[idx]),
        series_accel_bias_m_per_s2=np.ascontiguousarray(ba[idx]),
        series_position_llh=np.stack([traj.lat_rad[j], traj.lon_rad[j],
                                      np.full(j.size, traj.height_m)], axis=1),
        series_vel_enu_m_per_s=np.ascontiguousarray(traj.vel_enu_m_per_s[j]),
    )
    t_static = traj.n_static * dt
    if segments is None:
        segments = []
        if traj.n_static:
            segments.append(Segment("static", "static", 0.0, t_static,
                                    float(traj.roll_rad[0] / DEG), float(traj.pitch_rad[0] / DEG),
                                    float(np.mod(traj.heading_rad[0] / DEG, 360.0))))
    return ImuLog(
        t_s=t_s, gyro=np.ascontiguousarray(gyro), accel=np.ascontiguousarray(accel),
        kind=sample_kind,  # type: ignore[arg-type]
        rate_hz=traj.rate_hz, latitude_rad=float(traj.lat_rad[0]),
        longitude_rad=float(traj.lon_rad[0]), height_m=traj.height_m, segments=tuple(segments),
        truth=truth, source="<simulated>", extra=dict(extra or {}))
