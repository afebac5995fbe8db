"""Static stretches found in the data, their attitudes, and the white noise they show.

:func:`detect_static_segments` cuts a log into windows (``window_s``, at least
``MIN_WINDOW_SAMPLES`` samples), computes each window's per-axis mean and standard deviation of
the rates (rad/s, m/s^2), and calls a window static when

* every axis' std is at most ``STD_FACTOR`` (3) x that axis' median window std (the noise level;
  a static majority of windows is assumed, as in a calibration log), with tiny absolute floors
  so that noise-free simulations work; and
* the window's mean angular rate is within ``GYRO_MEAN_TOL_RAD_PER_S`` (0.5 deg/s) of the median
  window mean (a turntable turning at a constant rate has a low std but not a static mean).

Consecutive static windows are merged; a segment that borders motion loses its edge window
(transients); segments shorter than ``min_length_s`` are dropped.

Each segment's attitude comes from its mean specific force (roll, pitch) and mean angular rate
(heading, by the double-vector TRIAD of :mod:`kfjax.filter.align`, in NumPy).  The heading is only
*usable* when the gyro resolves Earth rate: the mean rate's norm is within 0.5..1.5 x Earth rate,
it points like Earth rate (its angle to the specific force has cos = sin L within 0.15), and the
white-noise 1-sigma of the heading is below 10 deg; otherwise ``heading_deg`` is ``None`` and
``heading_note`` says why (a MEMS gyro's bias swamps Earth rate).

:func:`white_noise_estimate` turns the sample standard deviation ``s`` of the rates in static
segments (per segment, about a straight-line fit; pooled over segments) into a white-noise
density ``s * sqrt(dt)``: gyro ARW in deg/sqrt(h), accelerometer VRW in micro-g/sqrt(Hz).  Given
``rate_hz`` it first block-averages the samples to that rate (a whole decimation, as a KF at
that rate sees the data): for white noise both give the same density, for a dithered ring-laser
gyro's quantisation (falling as 1/tau) the decimated one is lower -- the one a KF at that rate
needs.  Pure NumPy, O(N).
"""

from __future__ import annotations

import collections
import dataclasses
import math

import numpy as np

from kfjax.core.earth import OMEGA_IE_RAD_PER_S
from kfjax.core.errors import ConfigError, DataError
from kfjax.core.units import DEG, DEG_PER_SQRT_H, UG_PER_SQRT_HZ
from kfjax.io.data import ImuLog, Segment

#: Default detection window (s) and the fewest samples a window may hold.
WINDOW_S = 1.0
MIN_WINDOW_SAMPLES = 10
#: Default shortest static segment reported (s).
MIN_LENGTH_S = 5.0
#: A window is static when each axis' std is at most this many times the median window std.
STD_FACTOR = 3.0
#: ... and its mean angular rate is this close to the median window mean (rad/s).
GYRO_MEAN_TOL_RAD_PER_S = 0.5 * DEG
#: Absolute floors of the std thresholds (noise-free simulations): rad/s, m/s^2.
_STD_FLOOR = (1e-12, 1e-10)
#: Heading usable only when its white-noise 1-sigma is below this (deg).
MAX_HEADING_SIGMA_DEG = 10.0


@dataclasses.dataclass(frozen=True)
class StaticSegment:
    """A static stretch found in the data: ``start_s < t <= end_s`` (the log's clock).

    ``roll_deg`` / ``pitch_deg`` from the mean specific force; ``heading_deg`` from the mean
    angular rate, or ``None`` when the gyro does not resolve Earth rate (``heading_note`` says
    why); ``heading_sigma_deg`` its white-noise 1-sigma (bias not included).
    ``gyro_mean_rad_per_s`` / ``accel_mean_m_per_s2``: the segment means (body axes RFU).
    """

    start_s: float
    end_s: float
    n_samples: int
    roll_deg: float
    pitch_deg: float
    heading_deg: float | None
    heading_sigma_deg: float | None
    heading_note: str
    gyro_mean_rad_per_s: tuple[float, float, float]
    accel_mean_m_per_s2: tuple[float, float, float]

    @property
    def duration_s(self) -> float:
        return self.end_s - self.start_s

    def to_dict(self) -> dict:
        d = dataclasses.asdict(self)
        d["duration_s"] = self.duration_s
        d["gyro_mean_rad_per_s"] = list(self.gyro_mean_rad_per_s)
        d["accel_mean_m_per_s2"] = list(self.accel_mean_m_per_s2)
        return d


def _triad(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    u = a / np.linalg.norm(a)
    v = np.cross(a, b)
    v = v / np.linalg.norm(v)
    return np.stack([u, v, np.cross(u, v)], axis=-1)


def segment_attitude(f_mean: np.ndarray, w_mean: np.ndarray, lat_rad: float, n_samples: int,
                     gyro_std_rad_per_s: float) -> tuple[float, float, float | None, float | None,
                                                         str]:
    """``(roll_deg, pitch_deg, heading_deg or None, heading_sigma_deg or None, note)`` of a
    static stretch from its mean specific force (m/s^2) and angular rate (rad/s), body RFU.

    ``C_bn = Rz(-heading) Rx(pitch) Ry(roll)``: ``f^b / |f| = C_bn[2, :]`` gives
    ``pitch = asin(f_y / |f|)``, ``roll = atan2(-f_x, f_z)``; the heading is TRIAD's.
    """
    f = np.asarray(f_mean, np.float64)
    w = np.asarray(w_mean, np.float64)
    fn = float(np.linalg.norm(f))
    pitch = math.asin(max(-1.0, min(1.0, f[1] / fn)))
    roll = math.atan2(-f[0], f[2])
    w_ie = OMEGA_IE_RAD_PER_S
    w_h = w_ie * math.cos(lat_rad)
    wn = float(np.linalg.norm(w))
    sigma = gyro_std_rad_per_s / math.sqrt(max(n_samples, 1)) / max(w_h, 1e-30) / DEG
    ratio = wn / w_ie
    cos_ang = float(np.dot(w, f) / (wn * fn)) if wn > 0 else math.nan
    if not 0.5 <= ratio <= 1.5:
        return (roll / DEG, pitch / DEG, None, None,
                f"not usable: the mean angular rate is {ratio:.3g} x Earth rate (a gyro bias or "
                "motion swamps Earth rate): give the heading")
    if not abs(cos_ang - math.sin(lat_rad)) < 0.15:
        return (roll / DEG, pitch / DEG, None, None,
                "not usable: the mean angular rate does not point like Earth rate (gyro bias): "
                "give the heading")
    if not sigma < MAX_HEADING_SIGMA_DEG:
        return (roll / DEG, pitch / DEG, None, None,
                f"not usable: the gyro noise gives a heading 1-sigma of {sigma:.3g} deg over "
                "this segment: give the heading or use a longer segment")
    c = np.array([[0.0, 0.0, 1.0], [0.0, math.cos(lat_rad), math.sin(lat_rad)]])
    n_triad = _triad(c[0], c[1])
    c_bn = n_triad @ _triad(f, w).T
    heading = math.atan2(c_bn[0, 1], c_bn[1, 1]) % (2 * math.pi)
    return (roll / DEG, pitch / DEG, heading / DEG, sigma,
            "from Earth rate (gyrocompassing; gyro bias not included in the sigma)")


def _window_stats(x: np.ndarray, w: int) -> tuple[np.ndarray, np.ndarray]:
    m = (x.shape[0] // w) * w
    blocks = x[:m].reshape(-1, w, x.shape[1])
    return blocks.mean(axis=1), blocks.std(axis=1)


def detect_static_segments(log: ImuLog, *, window_s: float = WINDOW_S,
                           min_length_s: float = MIN_LENGTH_S) -> list[StaticSegment]:
    """Static stretches of ``log`` (see the module docstring), in time order.

    **Arguments:**

    - ``log``: a validated log (any rate, rate or increment samples).
    - ``window_s``: window length, s (at least ``MIN_WINDOW_SAMPLES`` samples are used).
    - ``min_length_s``: shortest segment reported, s.

    **Returns:** a list of :class:`StaticSegment` (empty when nothing is static long enough).
    """
    dt = float(log.dt_s)
    n = log.n_samples
    w = max(MIN_WINDOW_SAMPLES, int(round(float(window_s) / dt)))
    if n < w:
        return []
    omega, f = log.rates()
    x = np.concatenate([omega, f], axis=1)
    mean, std = _window_stats(x, w)
    ref = np.median(std, axis=0)
    floor = np.array([_STD_FLOOR[0]] * 3 + [_STD_FLOOR[1]] * 3)
    quiet = np.all(std <= STD_FACTOR * np.maximum(ref, floor), axis=1)
    g_med = np.median(mean[:, :3], axis=0)
    steady = np.linalg.norm(mean[:, :3] - g_med, axis=1) <= GYRO_MEAN_TOL_RAD_PER_S
    static = quiet & steady
    nwin = static.shape[0]
    segs = []
    k = 0
    while k < nwin:
        if not static[k]:
            k += 1
            continue
        j = k
        while j + 1 < nwin and static[j + 1]:
            j += 1
        a, b = k, j
        if a > 0:  # borders motion: drop the edge window (transients)
            a += 1
        if b < nwin - 1:
            b -= 1
        k = j + 1
        if b < a:
            continue
        i0, i1 = a * w, (b + 1) * w
        t_start = float(log.t_s[i0]) - dt
        t_end = float(log.t_s[i1 - 1])
        if t_end - t_start < float(min_length_s) * (1 - 1e-9):
            continue
        om_seg, f_seg = omega[i0:i1], f[i0:i1]
        w_mean, f_mean = om_seg.mean(axis=0), f_seg.mean(axis=0)
        g_std = float(np.sqrt(np.mean(np.var(om_seg, axis=0))))
        roll, pitch, heading, h_sigma, note = segment_attitude(
            f_mean, w_mean, float(log.latitude_rad), i1 - i0, g_std)
        segs.append(StaticSegment(t_start, t_end, i1 - i0, roll, pitch, heading, h_sigma, note,
                                  tuple(float(v) for v in w_mean),
                                  tuple(float(v) for v in f_mean)))
    return segs


#: A rotation integrated from the gyro between two detected positions is taken for the nearest
#: rotation by multiples of 90 deg about the body axes when it is within this angle of it (deg);
#: Earth rate and the gyro bias over a turn of seconds are far below it.
SNAP_TOL_DEG = 10.0


def integrated_rotation(log: ImuLog, t0_s: float, t1_s: float) -> np.ndarray:
    """``C_b1b2``: the body's rotation from ``t0_s`` to ``t1_s`` (the log's clock) integrated
    from its gyro increments (``C_bn(t1) = C_bn(t0) C_b1b2`` up to Earth rate, not removed)."""
    from kfjax.core.rotation import dcm_from_rotvec_batch

    dth, _ = log.increments()
    t = np.asarray(log.t_s, np.float64)
    R = np.eye(3)
    for step in dcm_from_rotvec_batch(np.asarray(dth, np.float64)[(t > t0_s) & (t <= t1_s)]):
        R = R @ step
    return R


def _right_angle_rotations() -> list[np.ndarray]:
    """The 24 rotations that map the body axes onto signed body axes."""
    import itertools

    out = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            M = np.zeros((3, 3))
            for i, (j, sg) in enumerate(zip(perm, signs)):
                M[i, j] = sg
            if np.linalg.det(M) > 0:
                out.append(M)
    return out


def nominal_rotation(R: np.ndarray) -> tuple[np.ndarray, float]:
    """The rotation by multiples of 90 deg about the body axes nearest to ``R`` and the angle
    between them (deg)."""
    best, err = None, np.inf
    for S in _right_angle_rotations():
        c = (np.trace(S.T @ R) - 1.0) / 2.0
        a = math.degrees(math.acos(max(-1.0, min(1.0, c))))
        if a < err:
            best, err = S, a
    return best, err


def _axis_angle(S: np.ndarray):
    """(axis, angle_deg) of a rotation matrix; the axis a signed body-axis name where it is one."""
    angle = math.degrees(math.acos(max(-1.0, min(1.0, (np.trace(S) - 1.0) / 2.0))))
    if angle < 1e-9:
        return "z", 0.0
    w = np.array([S[2, 1] - S[1, 2], S[0, 2] - S[2, 0], S[1, 0] - S[0, 1]])
    if np.linalg.norm(w) > 1e-9:
        axis = w / np.linalg.norm(w)
    else:  # 180 deg: the axis is the eigenvector of eigenvalue 1, a column of (S + I) / 2
        B = (S + np.eye(3)) / 2.0
        axis = B[:, int(np.argmax(np.linalg.norm(B, axis=0)))]
        axis = axis / np.linalg.norm(axis)
    i = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[i]) - 1.0) < 1e-9:
        return ("-" if axis[i] < 0 else "") + "xyz"[i], angle
    return tuple(float(v) for v in axis), angle


#: Up to this many detected static stretches the warning lists each; beyond, it summarises.
DETAIL_SEGMENTS = 4


def with_detected_segments(log: ImuLog) -> tuple[ImuLog, str | None]:
    """``log`` with its positions found in the data when its metadata names fewer than two.

    A log recorded by the user's own logger usually says nothing about its static stretches.
    When ``log`` has fewer than two static segments and :func:`detect_static_segments` finds at
    least two, the returned copy carries them (roll and pitch from the data, heading unknown) and,
    between each pair, the body rotation integrated from the gyro, taken for the nearest rotation
    by multiples of 90 deg about the body axes (``nominal_rotation``) when it is within
    :data:`SNAP_TOL_DEG` of it (none otherwise: give ``--rotation``).  Returns ``(log, message)``,
    the message (one line, for a warning) None when nothing was changed.
    """
    if sum(1 for s in log.segments if s.kind == "static") >= 2:
        return log, None
    found = detect_static_segments(log)
    if len(found) < 2:
        return log, None
    segs, turns = [], []
    for k, d in enumerate(found):
        if k:
            prev = found[k - 1]
            S, err = nominal_rotation(integrated_rotation(log, prev.end_s, d.start_s))
            if err <= SNAP_TOL_DEG:
                axis, angle = _axis_angle(S)
                segs.append(Segment(name=f"detected rotation {k}", kind="rotation",
                                    start_s=prev.end_s, end_s=d.start_s, axis=axis,
                                    angle_deg=round(angle, 6)))
                turns.append(f"{angle:.0f} deg about {axis if isinstance(axis, str) else list(axis)}"
                             f" ({err:.2f} deg from the gyro's)")
            else:
                turns.append(f"not a multiple of 90 deg about a body axis ({err:.1f} deg off)")
        segs.append(Segment(name=f"detected static {k + 1}", kind="static", start_s=d.start_s,
                            end_s=d.end_s, roll_deg=d.roll_deg, pitch_deg=d.pitch_deg))
    if len(found) <= DETAIL_SEGMENTS:
        spans = ", ".join(f"{d.start_s:.1f}-{d.end_s:.1f} s" for d in found)
        msg = (f"{log.source}: no static segments in its metadata; {len(found)} found in the "
               f"data ({spans}); rotations between them from the gyro: {'; '.join(turns)}")
    else:  # one short line; every span and turn is in the log's segments (the result JSON)
        kinds = collections.Counter(t.split(" (")[0] for t in turns)
        total = sum(d.end_s - d.start_s for d in found)
        msg = (f"{log.source}: no static segments in its metadata; {len(found)} found in the "
               f"data ({total:.0f} s static in all, {found[0].start_s:.1f}-{found[-1].end_s:.1f} "
               "s); turns between them from the gyro: "
               + ", ".join(f"{n} x {k}" for k, n in kinds.most_common())
               + " (each span and turn: detected_segments in the result JSON)")
    return dataclasses.replace(log, segments=tuple(segs)), msg


#: How :func:`white_noise_estimate` turns static samples into a white-noise density.
WHITE_NOISE_ESTIMATOR = "min(variance about a line, Allan variance) of the step means"


def _bounds(seg) -> tuple[float, float]:
    if isinstance(seg, (StaticSegment, Segment)):
        return float(seg.start_s), float(seg.end_s)
    a, b = seg
    return float(a), float(b)


def white_noise_estimate(log: ImuLog, segments=None, rate_hz: float | None = None, *,
                         as_the_kf_integrates: bool = False) -> dict:
    """White-noise densities from the sample statistics of static segments.

    **Arguments:**

    - ``log``: a validated log.
    - ``segments``: the static stretches to use: :class:`StaticSegment` or
      :class:`kfjax.Segment` objects or ``(start_s, end_s)`` pairs; ``None`` uses
      :func:`detect_static_segments`, or failing that the log's static metadata segments.
    - ``rate_hz``: evaluate at this rate: the samples are block-averaged by the nearest whole
      decimation ``k = round(log.rate_hz / rate_hz)`` (what a KF at that rate sees); ``None``
      keeps the log's rate.
    - ``as_the_kf_integrates``: for rate samples, the density of what the filter integrates: its
      trapezoidal increments (:func:`kfjax.io.data.increments_from_rates`) weigh the two end
      samples of a step by a half, so white rate noise carries ``(k - 1/2) / k`` of the variance
      of the plain means into a step (10 % less at 5 samples a step), and the variance is scaled
      by that.  No effect on increment samples.

    **Returns:** a dict with ``arw_deg_per_sqrt_h`` (3 floats, gyro x, y, z),
    ``vrw_ug_per_sqrt_hz`` (3 floats, accel x, y, z), ``rate_hz`` (the rate actually used, Hz),
    ``n_samples`` (samples at that rate that entered the statistics), ``segments_used``
    (``[start_s, end_s]`` pairs), ``decimation`` (k) and ``estimator``.

    **The estimator** (:data:`WHITE_NOISE_ESTIMATOR`), per axis, pooled over the segments: the
    smaller of two variances of the k-sample means ``m_j`` (period ``tau = k dt``), times ``tau``
    under the square root: the variance about a straight line per segment, and the Allan variance
    ``<(m_j+1 - m_j)^2> / 2``.  For white noise of density ``N`` both give ``N``.  Motion slower
    than ``tau`` -- a base that sways or rocks with period ``P``, thermal drift -- inflates the
    first by its whole variance and the second only by ``(pi tau / P)^2`` of it, so sway does not
    read as white noise.  Quantisation makes consecutive differences share an end-point error
    (the Allan variance 3/2 of the per-step variance the filter sees), where the first is right.
    Raises :class:`DataError` when no static data are found.
    """
    dt = float(log.dt_s)
    if rate_hz is None:
        k = 1
    else:
        r = float(rate_hz)
        if not (math.isfinite(r) and r > 0):
            raise ConfigError(f"white_noise_estimate: rate_hz must be > 0, got {rate_hz!r}")
        if r > float(log.rate_hz) * (1 + 1e-9):
            raise ConfigError(f"{log.source}: rate_hz {r:g} Hz is above the log's rate "
                              f"{float(log.rate_hz):g} Hz: give a lower rate")
        k = max(1, int(round(float(log.rate_hz) / r)))
    if segments is None:
        segments = detect_static_segments(log) or log.static_segments()
    omega, f = log.rates()
    x = np.concatenate([omega, f], axis=1)
    ss = np.zeros(6)
    ss_allan = np.zeros(6)
    dof = dof_allan = 0
    n_used = 0
    used = []
    for seg in segments:
        a, b = _bounds(seg)
        idx = np.flatnonzero((log.t_s > a) & (log.t_s <= b))
        m = (idx.size // k) * k
        if m // k < 3:
            continue
        xs = x[idx[0]:idx[0] + m].reshape(-1, k, 6).mean(axis=1)
        nb = xs.shape[0]
        tt = np.arange(nb, dtype=np.float64)
        tt -= tt.mean()
        resid = xs - xs.mean(axis=0)
        resid = resid - np.outer(tt, (tt @ resid) / (tt @ tt))
        ss += np.sum(resid * resid, axis=0)
        dof += nb - 2
        diff = np.diff(xs, axis=0)
        ss_allan += 0.5 * np.sum(diff * diff, axis=0)
        dof_allan += nb - 1
        n_used += nb
        used.append([a, b])
    if dof <= 0:
        raise DataError(f"{log.source}: no static stretch long enough for a white-noise estimate "
                        f"(found {len(used)} usable segment(s)): record a static part of a few "
                        "seconds or give the noise (--arw/--vrw)")
    var = np.minimum(ss / dof, ss_allan / dof_allan)
    if as_the_kf_integrates and log.kind == "rate":
        var = var * (k - 0.5) / k  # the trapezoid's half-weighted end samples
    density = np.sqrt(var) * math.sqrt(k * dt)
    return {
        "arw_deg_per_sqrt_h": [float(v) for v in density[:3] / DEG_PER_SQRT_H],
        "vrw_ug_per_sqrt_hz": [float(v) for v in density[3:] / UG_PER_SQRT_HZ],
        "rate_hz": float(log.rate_hz) / k,
        "n_samples": int(n_used),
        "segments_used": used,
        "decimation": int(k),
        "estimator": WHITE_NOISE_ESTIMATOR,
    }
