"""Initial alignment on a static base: coarse (analytic TRIAD) and fine (the calibration KF with the
bias states held).

Angles follow :mod:`kfjax.core.rotation`: ``C_bn = Rz(-heading) Rx(pitch) Ry(roll)`` (ENU navigation
frame, RFU body frame), heading clockwise from north in [0, 360) deg, pitch nose up, roll right side
down.

**Coarse alignment** (double-vector / TRIAD).  At rest the mean specific force and angular rate over a
window are ``f^b = C_bn^T [0, 0, g]`` and ``w^b = C_bn^T [0, W cos L, W sin L]``; with the orthonormal
triads ``N = [u, v, w]`` of ``(f^n, w^n)`` and ``B`` of ``(f^b, w^b)`` built the same way
(``u = f / |f|``, ``v = f x w / |f x w|``, ``w = u x v``), ``C_bn = N B^T``.  The heading needs gyros
that resolve Earth rate (navigation grade); for MEMS give the heading (metadata) with ``heading_deg``.
The 1-sigma is propagated (first order, exact Jacobian) from the white scatter of the window means and
from the bias priors (an accelerometer bias ``nab`` tilts the level by ``nab / g``, a gyro bias
``eps_E`` turns the heading by ``eps_E / (W cos L)``): the biases, not the noise, usually dominate.

**Fine alignment**: :func:`kfjax.filter.kalman.kalman_filter` over the window, started at the coarse
attitude, with ``estimate_biases=False``: the bias states are held (not updated) but keep their prior
covariance (a Schmidt consider filter), so the reported sigma includes the bias limit.  It updates on
zero velocity alone (:data:`FINE_MEASUREMENTS`), with the white noise of the calibration whose
estimate compensates the data (:func:`navigation_align_noise`; the navigation-grade defaults
without one).  Measured (``benchmarks/bench_alignment.py``, the paper's IMU with its true biases
held at the calibration's posterior, 5 seeds, rms heading error against coarse): with the
defaults' noise (ARW 1e-4 deg/sqrt(h) against the IMU's 0.002) 12-37 % above coarse on three of
four static lead-ins; with the calibration's noise no worse than coarse on all four by a paired
test over the seeds (field-straight 0.0337 against 0.0297 deg, field-turns 0.0266 / 0.0185,
field-long 0.0218 / 0.0200, static 0.0364 / 0.0363).  Adding the Earth-rate measurement
(``"velocity+earth-rate"``, its noise from the data's scatter) brings all four to coarse or
below (0.0296, 0.0183, 0.0200, 0.0360) and takes the shipped PSINS laser-gyro log's navigation
from 1.21 to 0.85 km maximum error, but a gyro whose bias is far beyond the held prior (MEMS)
would read it as attitude error (the level too, not only the heading); it is not the default.
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core import earth as earth
from kfjax.core.errors import DataError
from kfjax.core.rotation import dcm_from_euler, dcm_from_euler_np, dcm_from_rotvec, euler_from_dcm
from kfjax.core.units import DEG, DEG_PER_SQRT_H, UG_PER_SQRT_HZ
from kfjax.filter.cal_data import kf_decimation_for
from kfjax.filter.kalman import (
    CalData,
    KalmanConfig,
    KalmanNoise,
    check_finite,
    kalman_filter,
    kalman_filter_jit,
)

#: The shortest window (s) either alignment accepts.
MIN_ALIGN_WINDOW_S = 1.0
#: Fewest KF steps for a fine alignment.
MIN_FINE_KF_STEPS = 10


def _triad(a, b):
    u = a / jnp.linalg.norm(a)
    v = jnp.cross(a, b)
    v = v / jnp.linalg.norm(v)
    w = jnp.cross(u, v)
    return jnp.stack([u, v, w], axis=-1)


def coarse_align(f_b_m_per_s2, w_b_rad_per_s, lat_rad, height_m=0.0, heading_rad=None):
    """Analytic (TRIAD) alignment from the mean specific force (m/s^2) and angular rate (rad/s) in
    body axes; JAX, differentiable.  ``heading_rad`` (optional) replaces the gyro heading.
    Returns ``C_bn`` (3, 3)."""
    f_b = jnp.asarray(f_b_m_per_s2)
    w_b = jnp.asarray(w_b_rad_per_s)
    f_n = -earth.gravity_n(lat_rad, height_m)
    w_n = earth.earth_rate_n(lat_rad)
    C = _triad(f_n, w_n) @ _triad(f_b, w_b).T
    if heading_rad is not None:
        roll, pitch, _ = euler_from_dcm(C)
        C = dcm_from_euler(roll, pitch, jnp.asarray(heading_rad, jnp.float64))
    return C


def _euler_vec(C):
    r, p, h = euler_from_dcm(C)
    return jnp.stack([r, p, h])


@dataclasses.dataclass(frozen=True)
class AlignResult:
    """Alignment result: ``C_bn`` (NumPy 3x3), angles and their 1-sigma in degrees, the method, the
    window (s) and, for fine alignment, the KF's attitude covariance ``phi_cov_rad2`` (3x3, ENU)."""

    C_bn: np.ndarray
    roll_deg: float
    pitch_deg: float
    heading_deg: float
    roll_sigma_deg: float
    pitch_sigma_deg: float
    heading_sigma_deg: float
    method: str
    start_s: float
    window_s: float
    phi_cov_rad2: np.ndarray | None = None

    def to_dict(self) -> dict:
        d = {k: getattr(self, k) for k in (
            "method", "roll_deg", "pitch_deg", "heading_deg", "roll_sigma_deg",
            "pitch_sigma_deg", "heading_sigma_deg", "start_s", "window_s")}
        return d


def _window(log, start_s, window_s):
    t0 = float(log.t_s[0] - log.dt_s) if start_s is None else float(start_s)
    if window_s is None:
        statics = [s for s in log.segments if s.kind == "static" and s.end_s > t0]
        end = statics[0].end_s if statics else float(log.t_s[-1])
        window_s = end - max(t0, statics[0].start_s if statics else t0)
    window_s = float(window_s)
    w = log.slice_time(t0, t0 + window_s)
    if window_s < MIN_ALIGN_WINDOW_S or w.n_samples < 10:
        raise DataError(
            f"{log.source}: too short to align: the window {t0:g}..{t0 + window_s:g} s holds "
            f"{w.n_samples} samples; alignment needs at least {MIN_ALIGN_WINDOW_S:g} s of static "
            "data (use --start-s/--window-s on a static part of the log)"
        )
    return w, t0, window_s


def _angle_sigma(C, cov_rotvec_n):
    """1-sigma (deg) of (roll, pitch, heading) for an attitude error ``exp([phi x]) C`` with
    ``cov(phi) = cov_rotvec_n`` (ENU, rad^2)."""
    J = jax.jacfwd(lambda phi: _euler_vec(dcm_from_rotvec(phi) @ C))(jnp.zeros(3))
    cov = J @ cov_rotvec_n @ J.T
    return np.sqrt(np.maximum(np.diag(np.asarray(cov)), 0.0)) / DEG


def coarse_align_log(log, start_s=None, window_s=None, heading_deg=None,
                     noise: KalmanNoise | None = None) -> AlignResult:
    """Coarse alignment of an :class:`~kfjax.ImuLog` over ``[start_s, start_s + window_s]``
    (default: the first static segment, or the whole log).  ``noise`` supplies the bias priors of
    the sigma (default :meth:`KalmanNoise.from_human`)."""
    with jax.enable_x64(True):
        w, t0, window_s = _window(log, start_s, window_s)
        noise = KalmanNoise.from_human() if noise is None else noise
        om, f = w.rates()
        om, f = np.asarray(om, np.float64), np.asarray(f, np.float64)
        n = om.shape[0]
        f_m, w_m = f.mean(0), om.mean(0)
        var_f = f.var(0) / n + np.asarray(noise.accel_bias0_sigma_m_per_s2) ** 2
        var_w = om.var(0) / n + np.asarray(noise.gyro_bias0_sigma_rad_per_s) ** 2
        hd = None if heading_deg is None else heading_deg * DEG
        fn = lambda fw: _euler_vec(  # noqa: E731
            coarse_align(fw[:3], fw[3:], log.latitude_rad, log.height_m, hd))
        fw = jnp.asarray(np.concatenate([f_m, w_m]))
        C = coarse_align(fw[:3], fw[3:], log.latitude_rad, log.height_m, hd)
        J = jax.jacfwd(fn)(fw)
        cov = J @ jnp.diag(jnp.asarray(np.concatenate([var_f, var_w]))) @ J.T
        sig = np.sqrt(np.maximum(np.diag(np.asarray(cov)), 0.0)) / DEG
        if heading_deg is not None:
            sig[2] = 0.0
        r, p, h = (float(a) / DEG for a in euler_from_dcm(C))
        return AlignResult(np.asarray(C), r, p, h, float(sig[0]), float(sig[1]), float(sig[2]),
                           "coarse", t0, window_s)


def fine_align_log(log, start_s=None, window_s=None, heading_deg=None,
                   noise: KalmanNoise | None = None, kf_rate_hz: float | None = 10.0,
                   gyro_bias_rad_per_s=None, accel_bias_m_per_s2=None) -> AlignResult:
    """Fine alignment: the calibration KF with the bias states held, over the window, started at the
    coarse attitude (its sigma as the prior).  Biases given here are compensated first.  Returns the
    attitude at the end of the window (on a static base the attitude of the whole window)."""
    with jax.enable_x64(True):
        coarse = coarse_align_log(log, start_s, window_s, heading_deg, noise)
        w, t0, window_s = _window(log, start_s, window_s)
        noise = KalmanNoise.from_human() if noise is None else noise
        d = kf_decimation_for(log.rate_hz, min(kf_rate_hz, log.rate_hz) if kf_rate_hz else None)
        n_kf = w.n_samples // d
        if n_kf < MIN_FINE_KF_STEPS:
            raise DataError(
                f"{log.source}: too short to align: {w.n_samples} samples in the window give "
                f"{n_kf} KF steps; fine alignment needs at least {MIN_FINE_KF_STEPS}"
            )
        # A diffuse prior: the coarse error is itself ~nab/g and ~eps_E/(W cos L), i.e. correlated
        # with the (held) bias states; an independent tight prior would understate the sigma.
        sig_level = float(np.clip(10 * max(coarse.roll_sigma_deg, coarse.pitch_sigma_deg), 0.5, 5))
        sig_head = float(np.clip(3 * coarse.heading_sigma_deg, 0.5, 10.0))
        noise = eqx.tree_at(lambda m: m.phi0_sigma_rad, noise,
                            jnp.asarray([sig_level, sig_level, sig_head]) * DEG)
        dth, dv = w.increments()
        hold = np.ones(n_kf)
        hold[0] = 0.0
        data = CalData(
            dtheta_rad=jnp.asarray(dth[: n_kf * d], jnp.float64),
            dv_m_per_s=jnp.asarray(dv[: n_kf * d], jnp.float64),
            dt_s=jnp.asarray(log.dt_s, jnp.float64),
            lat_rad=jnp.asarray(log.latitude_rad, jnp.float64),
            lon_rad=jnp.asarray(log.longitude_rad, jnp.float64),
            height_m=jnp.asarray(log.height_m, jnp.float64),
            C_bn0=jnp.asarray(coarse.C_bn, jnp.float64),
            hold=jnp.asarray(hold),
            jump=jnp.broadcast_to(jnp.eye(3), (n_kf, 3, 3)),
            jump_phi_var_rad2=jnp.zeros(n_kf),
        )
        cfg = KalmanConfig(kf_decimation=d, estimate_biases=False, measurements=FINE_MEASUREMENTS)
        res = kalman_filter_jit(data, noise, cfg, gyro_bias_rad_per_s, accel_bias_m_per_s2)
        check_finite(res, data, cfg, where=f"{log.source}: fine alignment")
        C = res.C_bn
        P_phi = res.P[:3, :3]
        sig = _angle_sigma(C, P_phi)
        if heading_deg is not None:
            sig[2] = coarse.heading_sigma_deg
        r, p, h = (float(a) / DEG for a in euler_from_dcm(C))
        return AlignResult(np.asarray(C), r, p, h, float(sig[0]), float(sig[1]), float(sig[2]),
                           "fine", t0, window_s, np.asarray(P_phi))


#: The measurements of every fine alignment (``kfjax align``, ``navigate``, F and the studies):
#: zero velocity (:class:`kfjax.filter.kalman.KalmanConfig` ``measurements``; see the module
#: docstring for the Earth-rate measurement's trade-off).
FINE_MEASUREMENTS = "velocity"


#: The initial attitude of a log without truth, for every command and library entry point
#: (``navigate``, ``calibrate``, ``loss``): the fine alignment (on the vibrating PSINS laser-gyro
#: log a coarse start navigates to 43 km in 30 min, a fine one to 2.6 km).
DEFAULT_INIT = "fine"


def default_init(*logs) -> str:
    """``"truth"`` when every one of ``logs`` carries its truth (simulated), else
    :data:`DEFAULT_INIT`: a log without truth (a user's, or one exported and re-imported) never
    gets ``"truth"`` by default, whichever other logs of the run do."""
    if logs and all(getattr(lg, "truth", None) is not None for lg in logs):
        return "truth"
    return DEFAULT_INIT


def initial_attitude(log, init: str | None, window_s=None, noise=None,
                     kf_rate_hz=10.0) -> np.ndarray:
    """``C_bn`` at the start of ``log`` by ``init``: ``"truth"`` (simulated data), ``"coarse"`` or
    ``"fine"`` (over the first static segment or ``window_s``); None: :func:`default_init`."""
    from kfjax.core.errors import ConfigError

    if init is None:
        init = default_init(log)

    if init == "truth":
        if log.truth is None:
            raise ConfigError(f"{log.source}: --init truth needs simulated data with a truth "
                              "record; use --init coarse or fine")
        r, p, h = log.truth.initial_roll_pitch_heading_deg
        return dcm_from_euler_np(r * DEG, p * DEG, h * DEG)
    if init == "coarse":
        return coarse_align_log(log, None, window_s, noise=noise).C_bn
    if init == "fine":
        return fine_align_log(log, None, window_s, noise=noise, kf_rate_hz=kf_rate_hz).C_bn
    raise ConfigError(f"init must be truth, coarse or fine, got {init!r}")


# --------------------------------------------------------------------------------------------
# the alignment of a navigation: one function for navigate, F, calibrate --nav and the studies

#: Prior attitude 1-sigma (deg: level, level, heading) of a navigation's fine alignment, about the
#: coarse attitude it starts from.
NAV_FINE_PHI0_SIGMA_DEG = (0.5, 0.5, 1.0)


def alignment_samples(log, window_s: float, kf_decimation: int) -> int:
    """IMU samples of a navigation's alignment window: ``window_s`` (capped by the log's first
    static segment) at the log's rate, a whole number of fine-alignment KF steps.  Navigation
    starts at the next sample."""
    window = float(window_s)
    statics = log.static_segments()
    if statics:
        window = min(window, statics[0].end_s - (float(log.t_s[0]) - log.dt_s))
    d = int(kf_decimation)
    return int(round(window * log.rate_hz)) // d * d


def navigation_align_noise(nav_log, kf_rate_hz=None, white_noise=None) -> KalmanNoise:
    """The noise of a navigation's fine alignment, the same for `kfjax navigate` and F.

    ``white_noise``: the white noise of the calibration whose estimate compensates the log (the
    same IMU), a :class:`KalmanNoise` (its ``arw`` and ``vrw`` are taken) or ``(ARW
    deg/sqrt(h), VRW micro-g/sqrt(Hz))`` (:attr:`kfjax.filter.navigation.BiasCompensation.
    white_noise`, from the result file); the rest are the filter's defaults
    (:meth:`KalmanNoise.from_human`).  F's fine alignment takes its calibration pass's noise,
    `kfjax navigate --biases RESULT.json` the result's.  A filter told less noise than the IMU
    has fits a line to the tilt's random walk instead of taking its end points and aligns worse
    than the coarse gyrocompass (the paper's IMU, ARW 0.002 deg/sqrt(h), on the field-straight
    drive's static lead-in, 5 seeds: rms heading error 0.040 deg with the defaults' 1e-4 against
    coarse 0.030; 0.034 with its own noise, ``benchmarks/bench_alignment.py``).

    Without a calibration (None): the defaults, a navigation-grade IMU.  Not the noise from the
    navigation log's own data: on a real log vehicle sway and dither read as white noise (the
    PSINS laser-gyro log: 0.5 deg/sqrt(h) from the data, a fine alignment that navigates to 39
    km in 25 min against 2.6 km with the defaults)."""
    base = KalmanNoise.from_human()
    if white_noise is None:
        return base
    if isinstance(white_noise, KalmanNoise):
        arw, vrw = white_noise.arw, white_noise.vrw
    else:
        arw_h, vrw_h = white_noise
        given = KalmanNoise.from_human(arw_deg_per_sqrt_h=arw_h, vrw_ug_per_sqrt_hz=vrw_h)
        arw, vrw = given.arw, given.vrw
    return eqx.tree_at(lambda k: (k.arw, k.vrw), base, (arw, vrw))


def white_noise_human(noise: KalmanNoise) -> tuple[float, float]:
    """``(ARW deg/sqrt(h), VRW micro-g/sqrt(Hz))`` of a :class:`KalmanNoise` (the RMS over the axes
    where it has one value per axis), as
    :attr:`kfjax.filter.navigation.BiasCompensation.white_noise` holds it."""
    def rms(v):
        return float(np.sqrt(np.mean(np.square(np.asarray(v, np.float64)))))

    return rms(noise.arw) / DEG_PER_SQRT_H, rms(noise.vrw) / UG_PER_SQRT_HZ


def window_attitude(init: str, dtheta_rad, dv_m_per_s, dt_s, lat_rad, lon_rad, height_m,
                    n_align: int, fine_config: KalmanConfig, noise: KalmanNoise, bg, ba,
                    bias_sigma=None):
    """The attitude ``C_bn`` at the end of a navigation's alignment window (traceable; used by
    :func:`kfjax.filter.navigation.navigate_log` and by F alike, so both start from the same
    attitude for the same log, init and window).

    The window is the first ``n_align`` samples of the increments (N, 3), compensated by the biases
    ``bg`` (rad/s) and ``ba`` (m/s^2).  ``"coarse"``: TRIAD of the window's mean specific force and
    rate.  ``"fine"``: the KF over the window with the biases held (:data:`NAV_FINE_PHI0_SIGMA_DEG`
    about the coarse attitude as the attitude prior), ``noise`` its noise, and ``bias_sigma`` (6,)
    (SI: gyro rad/s, accelerometer m/s^2), when given, the 1-sigma the held biases keep (the
    calibration's posterior: the data were compensated by them), else ``noise``'s bias prior.
    """
    n = int(n_align)
    w = jnp.sum(dtheta_rad[:n], 0) / (n * dt_s) - bg
    f = jnp.sum(dv_m_per_s[:n], 0) / (n * dt_s) - ba
    C = coarse_align(f, w, lat_rad, height_m)
    if init == "coarse":
        return C
    d = fine_config.kf_decimation
    m = n // d
    hold = jnp.ones(m).at[0].set(0.0)
    cal = CalData(dtheta_rad=dtheta_rad[:n], dv_m_per_s=dv_m_per_s[:n], dt_s=dt_s,
                  lat_rad=lat_rad, lon_rad=lon_rad, height_m=height_m, C_bn0=C, hold=hold,
                  jump=jnp.broadcast_to(jnp.eye(3), (m, 3, 3)), jump_phi_var_rad2=jnp.zeros(m))
    noise = eqx.tree_at(lambda k: k.phi0_sigma_rad, noise,
                        jnp.asarray(NAV_FINE_PHI0_SIGMA_DEG) * DEG)
    if bias_sigma is not None:
        s = jnp.asarray(bias_sigma)
        noise = eqx.tree_at(lambda k: (k.gyro_bias0_sigma_rad_per_s, k.accel_bias0_sigma_m_per_s2),
                            noise, (s[:3], s[3:]))
    return kalman_filter(cal, noise, fine_config, bg, ba).C_bn


window_attitude_jit = eqx.filter_jit(window_attitude)
