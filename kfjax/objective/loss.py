"""The KF-based numerical function F of the paper (Section 3.4, Algorithm 2).

``F(theta; D_cal, D_nav, config)`` -> horizontal position RMSE (m):

1. **Calibration pass** over ``D_cal``: the bias compensation starts at ``x`` (theta's six biases in
   scaled units, ``[eps (deg/h), nab (micro-g)]``, body axes) and the closed-loop two-position KF
   (:func:`kfjax.filter.kalman.kalman_filter`) runs over the data; ``b(theta) = x + KF corrections``.
   Skipped in the ``direct`` ablation (``b = x``).
2. **Navigation pass** over ``D_nav``: the initial attitude by ``init`` -- ``"truth"`` (given),
   ``"coarse"`` (TRIAD over the first ``align_samples`` samples, compensated by ``b``) or ``"fine"``
   (the KF with biases held over that window, compensated by ``b``) -- then pure strapdown
   navigation (:func:`kfjax.nav.strapdown.navigate`) compensated by ``b`` from the known static position
   (from the first sample with ``"truth"``, from the end of the alignment window otherwise);
   the residuals ``r_k = [dp_E, dp_N]`` (m) at every ``residual_stride``-th navigation step.
3. ``F = sqrt(mean_k |r_k|^2)`` (our reading of the garbled eq. 17; what the paper's tables report).

theta is a pytree: a (6,) array (or (15,), (21,): biases, scale factors and misalignments, the
larger models of :mod:`kfjax.objective.theta`, the navigation then compensated by
``(I + K)^-1 (y - b dt)``), or :class:`LossParams` with the biases and optional KF noise
parameters in log form (``log_noise = {"arw": log(rad/sqrt(s)), "vrw": ..., "vel_meas_density": ...,
"gyro_bias_rw": ..., "accel_bias_rw": ...}``, replacing those fields of the data's
:class:`~kfjax.filter.kalman.KalmanNoise`), so noise stays positive by construction.

Data are arrays (:class:`LossData`, a pytree: ``jax.vmap`` over data sets of equal length with
``in_axes``), the configuration is static (:class:`LossConfig`).  ``loss`` is jit-able end to end,
differentiable with ``jax.grad`` (both scans are checkpointed, nested sqrt(T)) and ``jax.jacfwd``.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError, NumericalError
from kfjax.core.scan import jit_scan_program
from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.align import (
    FINE_MEASUREMENTS,
    alignment_samples,
    navigation_align_noise,
    window_attitude,
)
from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for
from kfjax.filter.kalman import (
    CalData,
    KalmanConfig,
    KalmanNoise,
    kalman_filter,
)
from kfjax.nav.strapdown import (
    StrapdownConfig,
    horizontal_rmse_m,
    navigate,
    require_float64,
    static_state,
)

#: Noise fields theta may carry in log form.
LOG_NOISE_FIELDS = ("arw", "vrw", "vel_meas_density", "gyro_bias_rw", "accel_bias_rw")
#: Scale of x: deg/h (gyro) and micro-g (accelerometer) to SI.
X_SCALE_SI = np.array([DEG_PER_H] * 3 + [UG] * 3)


class LossParams(eqx.Module):
    """theta: ``x`` (6,) biases in scaled units (deg/h, micro-g) and optional ``log_noise``."""

    x: jax.Array
    log_noise: dict | None = None


class NavData(eqx.Module):
    """Navigation data as arrays: increments (N, 3), ``dt_s``, the site, ``C_bn0`` (the truth
    attitude for ``init="truth"``; ignored otherwise)."""

    dtheta_rad: jax.Array
    dv_m_per_s: jax.Array
    dt_s: jax.Array
    lat_rad: jax.Array
    lon_rad: jax.Array
    height_m: jax.Array
    C_bn0: jax.Array


class LossData(eqx.Module):
    """Everything F reads: ``cal`` (:class:`CalData`), ``nav`` (:class:`NavData`), ``noise``
    (:class:`KalmanNoise` of the calibration pass), ``align_noise`` (the noise of the navigation's
    fine alignment, :func:`kfjax.filter.align.navigation_align_noise`: the calibration pass's white
    noise, the defaults if direct; `kfjax navigate --biases RESULT.json` uses the result's; None:
    ``noise``)."""

    cal: CalData
    nav: NavData
    noise: KalmanNoise
    align_noise: KalmanNoise | None = None


class LossConfig(eqx.Module):
    """Static configuration of F: ``kalman`` (:class:`KalmanConfig`), ``nav``
    (:class:`StrapdownConfig`, its ``decimation`` the navigation rate), ``init`` ("truth", "coarse",
    "fine"), ``direct`` (skip the calibration pass), ``align_samples`` (IMU samples of the
    navigation alignment window), ``residual_stride`` (keep every n-th navigation step),
    ``fine_kalman`` (:class:`KalmanConfig` of the fine alignment)."""

    kalman: KalmanConfig = KalmanConfig(kf_decimation=20)
    nav: StrapdownConfig = StrapdownConfig(decimation=20)
    init: str = eqx.field(static=True, default="truth")
    direct: bool = eqx.field(static=True, default=False)
    align_samples: int = eqx.field(static=True, default=0)
    residual_stride: int = eqx.field(static=True, default=1)
    fine_kalman: KalmanConfig = KalmanConfig(kf_decimation=20, estimate_biases=False)

    def __check_init__(self):
        if self.init not in ("truth", "coarse", "fine"):
            raise ConfigError(f"init must be truth, coarse or fine, got {self.init!r}")
        if self.init != "truth" and self.align_samples < 2:
            raise ConfigError("init coarse/fine needs align_samples >= 2 (the alignment window)")


def _split_theta(theta):
    if isinstance(theta, LossParams):
        return jnp.asarray(theta.x), theta.log_noise
    return jnp.asarray(theta), None


def _apply_log_noise(noise: KalmanNoise, log_noise) -> KalmanNoise:
    if not log_noise:
        return noise
    for k, v in log_noise.items():
        if k not in LOG_NOISE_FIELDS:
            raise ConfigError(f"log_noise: unknown field {k!r}; expected one of {LOG_NOISE_FIELDS}")
        noise = eqx.tree_at(lambda m, k=k: getattr(m, k), noise, jnp.exp(v))
    return noise


def _sensor_compensation(x, log_noise, data: LossData, config: LossConfig):
    """The larger models (:mod:`kfjax.objective.theta`): ``(A_g, A_a, bg, ba, sig)`` with
    ``A = (I + K)^-1`` (3, 3) per triad and ``bg``, ``ba`` (3,) SI the biases in the compensated
    frame, ``(I + K)^-1 b``, so that ``A y - b' dt = (I + K)^-1 (y - b dt)``; ``sig`` their
    posterior 1-sigma (6,) SI (None if direct).  Through the calibration pass, the calibration
    increments are compensated by ``A`` and the 12-state KF runs from ``b'(x)`` on them (its
    biases are then those of the compensated frame)."""
    from kfjax.objective.theta import error_matrices

    Kg, Ka = error_matrices(x)
    eye = jnp.eye(3, dtype=x.dtype)
    Ag, Aa = jnp.linalg.inv(eye + Kg), jnp.linalg.inv(eye + Ka)
    b0 = x[:6] * X_SCALE_SI
    bg, ba = Ag @ b0[:3], Aa @ b0[3:]
    if config.direct:
        return Ag, Aa, bg, ba, None
    noise = _apply_log_noise(data.noise, log_noise)
    cal = eqx.tree_at(lambda c: (c.dtheta_rad, c.dv_m_per_s), data.cal,
                      (data.cal.dtheta_rad @ Ag.T, data.cal.dv_m_per_s @ Aa.T))
    res = kalman_filter(cal, noise, config.kalman, bg, ba)
    sig = jnp.concatenate([res.gyro_bias_sigma_rad_per_s, res.accel_bias_sigma_m_per_s2])
    return Ag, Aa, res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2, sig


def calibrated_theta(theta, data: LossData, config: LossConfig) -> jax.Array:
    """The theta the navigation pass uses (scaled units, the layout of
    :mod:`kfjax.objective.theta`): theta with its six biases replaced by the calibration pass's
    (``theta`` itself if direct), the biases in the convention ``x = (I + K)^-1 (y - b dt)``."""
    x, _ = _split_theta(theta)
    bg, ba = calibrated_biases(theta, data, config)
    return jnp.concatenate([jnp.concatenate([bg, ba]) / X_SCALE_SI, x[6:]])


def calibrated_biases(theta, data: LossData, config: LossConfig, with_sigma: bool = False):
    """``b(theta)``: the biases (SI, (3,), (3,)) after the calibration pass (or ``x`` if direct).
    ``with_sigma``: also their posterior 1-sigma (6,) SI (None if direct).  For a theta of a
    larger model (:mod:`kfjax.objective.theta`) the biases of the convention ``y = (I + K) x + b``
    (``(I + K) b'`` of the compensated frame)."""
    x, log_noise = _split_theta(theta)
    if x.shape[-1] != 6:
        Ag, Aa, bg, ba, sig = _sensor_compensation(x, log_noise, data, config)
        if config.direct:
            b0 = x[:6] * X_SCALE_SI
            bg, ba = b0[:3], b0[3:]
        else:
            bg, ba = jnp.linalg.solve(Ag, bg), jnp.linalg.solve(Aa, ba)
        return (bg, ba, sig) if with_sigma else (bg, ba)
    b0 = x * X_SCALE_SI
    if config.direct:
        return (b0[:3], b0[3:], None) if with_sigma else (b0[:3], b0[3:])
    noise = _apply_log_noise(data.noise, log_noise)
    res = kalman_filter(data.cal, noise, config.kalman, b0[:3], b0[3:])
    if with_sigma:
        sig = jnp.concatenate([res.gyro_bias_sigma_rad_per_s, res.accel_bias_sigma_m_per_s2])
        return res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2, sig
    return res.gyro_bias_rad_per_s, res.accel_bias_m_per_s2


def _nav_attitude(bg, ba, data: LossData, config: LossConfig, bias_sigma=None):
    """The navigation pass's initial attitude: :func:`kfjax.filter.align.window_attitude` (the
    one `kfjax navigate` uses), its fine alignment holding the biases at ``bias_sigma`` (the
    calibration's posterior) and with the alignment noise `kfjax navigate` uses
    (``data.align_noise``, :func:`kfjax.filter.align.navigation_align_noise`)."""
    nav = data.nav
    if config.init == "truth":
        return nav.C_bn0
    noise = data.noise if data.align_noise is None else data.align_noise
    return window_attitude(config.init, nav.dtheta_rad, nav.dv_m_per_s, nav.dt_s, nav.lat_rad,
                           nav.lon_rad, nav.height_m, config.align_samples, config.fine_kalman,
                           noise, bg, ba, bias_sigma)


def residuals(theta, data: LossData, config: LossConfig) -> jax.Array:
    """Horizontal position errors ``r_k = [east, north]`` (m), shape (n_kept, 2).

    A theta of 6 components (or :class:`LossParams` with 6) is the six-bias path; of 15 or 21
    (:mod:`kfjax.objective.theta`) the navigation (and its alignment window) reads the increments
    compensated by ``(I + K)^-1 (y - b dt)`` per triad, differentiable in K."""
    x, log_noise = _split_theta(theta)
    if x.shape[-1] != 6:
        Ag, Aa, bg, ba, sig = _sensor_compensation(x, log_noise, data, config)
        nav = eqx.tree_at(lambda n: (n.dtheta_rad, n.dv_m_per_s), data.nav,
                          (data.nav.dtheta_rad @ Ag.T, data.nav.dv_m_per_s @ Aa.T))
        data = eqx.tree_at(lambda d: d.nav, data, nav)
    else:
        bg, ba, sig = calibrated_biases(theta, data, config, with_sigma=True)
    C0 = _nav_attitude(bg, ba, data, config, sig)
    nav = data.nav
    initial = static_state(C0, nav.lat_rad, nav.lon_rad, nav.height_m)
    # coarse/fine: navigate from the end of the alignment window, as `kfjax navigate` does (a real
    # quasi-static IMU's attitude averaged over the window is not its attitude at the start)
    k = 0 if config.init == "truth" else config.align_samples
    prev = None if k == 0 else (nav.dtheta_rad[k - 1], nav.dv_m_per_s[k - 1])
    _, hist = navigate(nav.dtheta_rad[k:], nav.dv_m_per_s[k:], nav.dt_s, initial, bg, ba,
                       config.nav, prev_increments=prev)
    return hist.pos_en_m[config.residual_stride - 1 :: config.residual_stride]


def residual_vector(theta, data: LossData, config: LossConfig) -> jax.Array:
    """The residuals flattened and scaled by ``1/sqrt(n_kept)``, so ``sum(r^2) = F^2`` (m)."""
    r = residuals(theta, data, config)
    return r.reshape(-1) / jnp.sqrt(r.shape[0])


def loss(theta, data: LossData, config: LossConfig) -> jax.Array:
    """The KF-based loss F: the horizontal position RMSE (m) of the navigation pass.

    **Arguments:** ``theta``, the six biases ``x = [eps (deg/h), nab (micro-g)]`` (6,), body
    axes (or a :class:`LossParams` with learned noise); ``data``, the :class:`LossData` of a
    calibration and a navigation log (:func:`build_loss_data`); ``config``, the static
    :class:`LossConfig`.  **Returns:** a float64 scalar (m).

    F runs the calibration pass (the closed-loop two-position KF started from the compensation
    ``x``; skipped with ``config.direct``), aligns the navigation log by ``config.init`` and
    navigates it compensated by the calibrated biases, and takes the RMS of the east/north
    position error against the known static position.  Differentiable in ``theta``
    (``jax.grad``, ``jax.jacfwd``); jit it with ``config`` static (:data:`loss_jit`).

    Example::

        data, cfg = kfjax.build_loss_data(cal_log, nav_log, kf_rate_hz=10.0, nav_rate_hz=10.0)
        F = kfjax.loss(jnp.zeros(6), data, cfg)
    """
    return horizontal_rmse_m(residuals(theta, data, config))


# jit with the scan-program compiler options (kfjax.core.scan.CPU_COMPILER_OPTIONS); the configuration
# (argument 2) is static, theta and the data are traced
# and, while the compile cache is on, their traced programs kept on disk
# (kfjax.core.export_cache: a warm start of the gradient needs no tracing)
loss_jit = jit_scan_program(loss, static_argnums=2, cache_name="loss",
                            out_structure=lambda theta, data, config: jax.tree_util.tree_structure(0.0))
loss_and_grad_jit = jit_scan_program(
    jax.value_and_grad(loss), static_argnums=2, cache_name="loss_and_grad",
    out_structure=lambda theta, data, config: jax.tree_util.tree_structure((0.0, theta)))
jacfwd_jit = jit_scan_program(jax.jacfwd(loss), static_argnums=2)
residual_vector_jit = jit_scan_program(residual_vector, static_argnums=2)


def build_loss_data(
    cal_logs,
    nav_log,
    init: str | None = None,
    kf_rate_hz: float | None = 10.0,
    nav_rate_hz: float | None = 10.0,
    noise: KalmanNoise | None = None,
    rotations=None,
    jump_sigma_deg: float = 0.0,
    align_window_s: float = 300.0,
    direct: bool = False,
    residual_stride: int = 1,
    feedback: float = 1.0,
    cal_init: str | None = None,
    checkpoint="auto",
    measurements: str = "velocity",
) -> tuple[LossData, LossConfig]:
    """Arrays and static configuration of F from logs.

    **Arguments:** ``cal_logs`` (one continuous two-position log or several static logs),
    ``nav_log`` (a static navigation log), ``init`` (navigation initial attitude: "truth",
    "coarse", "fine"; None: truth when every log is simulated, else fine,
    :func:`kfjax.filter.align.default_init`),
    ``kf_rate_hz`` / ``nav_rate_hz`` (None: the IMU rate), ``noise`` (KF noise,
    default: from the calibration data's static stretches at the KF rate,
    :func:`kfjax.filter.kf_noise.choose_kalman_noise`), ``rotations``/``jump_sigma_deg`` (separate logs),
    ``align_window_s`` (navigation alignment window, s), ``direct``, ``residual_stride``,
    ``feedback``, ``cal_init`` (initial attitude of the calibration pass, default ``init``),
    ``checkpoint`` (both scans), ``measurements`` (the calibration KF's: ``"velocity"``, the
    paper's, or ``"velocity+earth-rate"``).
    """
    from kfjax.filter.align import default_init, initial_attitude
    from kfjax.io.data import ImuLog

    logs = [cal_logs] if isinstance(cal_logs, ImuLog) else list(cal_logs)
    init = default_init(*logs, nav_log) if init is None else init
    if noise is None:
        from kfjax.filter.kf_noise import choose_kalman_noise

        noise = choose_kalman_noise(logs, kf_rate_hz=kf_rate_hz)[0]
    cal_init = init if cal_init is None else cal_init
    with jax.enable_x64(True):
        C_cal = initial_attitude(logs[0], cal_init, noise=noise)
        d_kf = kf_decimation_for(logs[0].rate_hz, kf_rate_hz)
        cal = cal_data_from_logs(logs, d_kf, C_cal, rotations, jump_sigma_deg)
        d_nav = kf_decimation_for(nav_log.rate_hz, nav_rate_hz)
        dth, dv = nav_log.increments()
        n = (nav_log.n_samples // d_nav) * d_nav
        # the truth attitude (only read by init="truth", which raises without a truth record)
        has_truth = nav_log.truth is not None or init == "truth"
        C_nav = initial_attitude(nav_log, "truth") if has_truth else np.eye(3)
        nav = NavData(
            dtheta_rad=jnp.asarray(dth[:n], jnp.float64),
            dv_m_per_s=jnp.asarray(dv[:n], jnp.float64),
            dt_s=jnp.asarray(nav_log.dt_s, jnp.float64),
            lat_rad=jnp.asarray(nav_log.latitude_rad, jnp.float64),
            lon_rad=jnp.asarray(nav_log.longitude_rad, jnp.float64),
            height_m=jnp.asarray(nav_log.height_m, jnp.float64),
            C_bn0=jnp.asarray(C_nav, jnp.float64),
        )
        align_samples = 0
        align_noise = None
        d_fine = kf_decimation_for(nav_log.rate_hz, kf_rate_hz)
        if init != "truth":
            align_samples = alignment_samples(nav_log, align_window_s, d_fine)
            if align_samples < 10 * d_fine or align_samples > n - 10 * d_nav:
                from kfjax.core.errors import DataError

                raise DataError(
                    f"{nav_log.source}: too short to align and navigate: the {align_window_s:g} s "
                    f"alignment window holds {align_samples} of {n} samples (need >= "
                    f"{10 * d_fine}, and >= {10 * d_nav} samples left to navigate after it)"
                )
            if init == "fine":  # the calibration pass's white noise (none if direct)
                align_noise = navigation_align_noise(nav_log, kf_rate_hz,
                                                     None if direct else noise)
    config = LossConfig(
        kalman=KalmanConfig(kf_decimation=d_kf, feedback=feedback, checkpoint=checkpoint,
                            measurements=measurements),
        nav=StrapdownConfig(decimation=d_nav, checkpoint=checkpoint),
        init=init,
        direct=direct,
        align_samples=align_samples,
        residual_stride=residual_stride,
        fine_kalman=KalmanConfig(kf_decimation=d_fine, estimate_biases=False,
                                 checkpoint=checkpoint, measurements=FINE_MEASUREMENTS),
    )
    return LossData(cal=cal, nav=nav, noise=noise, align_noise=align_noise), config


def check_loss_inputs(theta, data: LossData) -> None:
    """Precision checks of F's inputs (PrecisionError on float32 or x64 off; ConfigError on a
    theta of another length than 6, 15 or 21)."""
    from kfjax.objective.theta import model_for_size

    x, _ = _split_theta(theta)
    model_for_size(x.shape[-1])
    require_float64(x, data.cal.dtheta_rad, data.nav.dtheta_rad, what="loss F input")


def evaluate(theta, data: LossData, config: LossConfig, gradient: bool = True):
    """F and (optionally) its gradient with respect to ``x``, checked for finiteness.

    Returns ``(loss_m, gradient (6,) or None)``; raises :class:`NumericalError` if either is
    non-finite, naming the parameter.
    """
    check_loss_inputs(theta, data)
    if gradient:
        val, g = loss_and_grad_jit(theta, data, config)
        g = np.asarray(g.x if isinstance(g, LossParams) else g)
    else:
        val, g = loss_jit(theta, data, config), None
    val = float(val)
    x, _ = _split_theta(theta)
    if not np.isfinite(val) or (g is not None and not np.all(np.isfinite(g))):
        raise NumericalError(
            f"loss F at x = {np.asarray(x).tolist()} (deg/h, micro-g) is non-finite "
            f"(F = {val}, gradient = {None if g is None else g.tolist()}): the calibration "
            "filter or navigation diverged; check the data and x"
        )
    return val, g
