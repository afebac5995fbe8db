"""IMU simulator, part 1: the IMU error model (NumPy, float64, reproducible by seed).

The static scenarios live in :mod:`kfjax.sim._static`, the moving-vehicle trajectories in
:mod:`kfjax.sim._trajectory`; :mod:`kfjax.sim` re-exports all of them.

Everything here is plain NumPy float64; nothing depends on ``jax_enable_x64`` (the few calls into
:mod:`kfjax.core.earth` and :mod:`kfjax.core.rotation` run inside ``jax.enable_x64(True)``).

**The true (error-free) IMU** sits on a static base or a single-axis turntable fixed to the Earth.
The navigation frame n is local-level ENU at the site, the body frame b is RFU.  On a static base
``w_ib^b = C_bn^T w_ie^n`` with ``w_ie^n = [0, W cos L, W sin L]`` and
``f^b = C_bn^T [0, 0, g(L, h)]`` (WGS-84 normal gravity), so the increments are exactly ``w dt``
and ``f dt``.  During a turntable rotation about the body axis ``a`` (unit vector),
``C_bn(t) = C_bn0 exp(theta(t) [a x])``; this is exact relative to the Earth-fixed n frame, and
Earth rotation enters only through ``w_ie^b``:

    w_ib^b(t) = C_bn(t)^T w_ie^n + theta'(t) a,     f^b(t) = C_bn(t)^T [0, 0, g].

The angle profile is ``theta(t) = A (u - sin(2 pi u) / (2 pi))``, ``u = t / T`` (T the rotation
duration, A the angle): rate and angular acceleration are zero at both ends, the mean rate is
``A / T`` and the peak rate ``2 A / T`` (at ``u = 1/2``).  The increments over each sample interval
are the exact integrals of ``w_ib^b`` and ``f^b``: the table part
``a (theta(t_k) - theta(t_{k-1}))`` in closed form, the Earth-rate and gravity parts via
``exp(-theta [a x]) u = u cos(theta) - sin(theta) (a x u) + (1 - cos(theta)) (a . u) a`` with the
integrals of ``cos theta``, ``sin theta`` and ``2 sin^2(theta/2)`` by 6-node Gauss-Legendre
quadrature (segment boundaries fall on sample boundaries, so every interval is inside one smooth
piece; the quadrature error is far below float64 rounding).

**Sample layout** (:mod:`kfjax.io.data`): ``t_s[k] = (k + 1) / rate_hz`` is the end of interval k,
the log starts at t = 0 with the initial attitude.  ``sample_kind="increment"`` stores
``dtheta`` (rad) and ``dv`` (m/s) per interval; ``"rate"`` stores interval-mean rates
(increment / dt, rad/s and m/s^2), which is what an integrating IMU reports.

**The error model** (:class:`ImuErrorModel`, human units, each term one float for all axes or a
3-tuple per body axis).  Per sample k of length dt (SI):

    dtheta_k = (I + K_g) true_dtheta_k + b_g,k dt + N_g sqrt(dt) w_k     (then quantised)
    dv_k     = (I + K_a) true_dv_k     + b_a,k dt + N_a sqrt(dt) w'_k

with ``b_k = b_const + b_BI,k + b_RRW,k`` (total bias, held constant over the interval):

* scale factors and misalignments ``K = diag(s) + M`` (:mod:`kfjax.core.sensor_errors`):
  ``gyro_scale_ppm``, ``accel_scale_ppm`` (ppm) and ``gyro_misalignment_arcsec``,
  ``accel_misalignment_arcsec`` (six values, arcsec, order xy, xz, yx, yz, zx, zy), applied to the
  true increments first (the model is linear, so increments and rates alike);
* constant turn-on bias ``gyro_bias_deg_per_h``, ``accel_bias_ug`` (body axes);
* white noise ``arw_deg_per_sqrt_h`` / ``vrw_ug_per_sqrt_hz`` (density N; the rate noise sigma is
  ``N / sqrt(dt)``); with ``heavy_tail_dof = nu`` the white noise is drawn from a Student-t with nu
  degrees of freedom scaled to unit variance (kurtosis ``3 + 6 / (nu - 4)`` for nu > 4): the paper's
  "irregular noise", with the same variance and Allan deviation as the Gaussian;
* bias instability B (``gyro_bias_instability_deg_per_h``, ``accel_bias_instability_ug``) in the
  flicker convention of IEEE 952: the Allan deviation has a flat floor of ``0.664 B``.  Flicker
  noise is approximated by a sum of first-order Gauss-Markov processes with correlation times one
  per half decade from ``lo / sqrt(10)`` to ``hi`` (``bias_instability_tau_range_s = (lo, hi)``),
  with non-negative weights fitted (NNLS) so that the analytic Allan deviation equals ``0.664 B``
  within 0.5 % for ``lo <= tau <= hi``.  A GM process with stationary variance s^2 and
  correlation time T has ``AVAR(tau) = (2 s^2 / x) [1 - (3 - 4 e^-x + e^-2x) / (2 x)]``,
  ``x = tau / T``; it is discretised exactly,
  ``b_{k+1} = e^{-dt/T} b_k + s sqrt(1 - e^{-2 dt/T}) w_k``, and started from its stationary
  distribution (so the log has no transient);
* rate random walk K (``gyro_rrw_deg_per_h_per_sqrt_h``, ``accel_rrw_ug_per_sqrt_s``):
  ``b_RRW,k = sum_{j<=k} K sqrt(dt) w_j`` (zero before the first sample; ``AVAR = K^2 tau / 3``);
* quantisation (``gyro_quantization_arcsec``, ``accel_quantization_m_per_s``): the IEEE 952
  quantisation-noise coefficient Q (``AVAR = 3 Q^2 / tau^2``, the convention and key names of
  ``kfjax allan``'s fit).  The increment quantum (the LSB: angle or velocity per count) is
  ``q = sqrt(12) Q`` (:func:`quantum_from_quantization`); the accumulated measured increments are
  rounded to whole quanta and differenced, so the residual is carried from sample to sample (true
  quantisation noise, error variance ``q^2 / 12 = Q^2``); the counter starts at a random phase in
  ``[-q/2, q/2)``, so the quantised running sum stays within one quantum of the unquantised one.
  The ``3 Q^2 / tau^2`` law assumes a busy (dithered) input, e.g. white noise of at least q/2 per
  sample; a quiet static input gives a correlated sawtooth error instead, as a real sensor does.

**Random streams.**  ``seed`` (an int >= 0) feeds a :class:`numpy.random.SeedSequence`; every noise
term has its own child stream, so switching one term on or off leaves the others' draws unchanged.
A scenario's seed spawns three streams: the bias draw (of :func:`paper_error_model` /
:func:`psins_error_model`), the first (calibration) log's noise, the navigation log's noise.

**Speed**: 720,000 samples x 6 channels take ~0.3 s with white noise and biases, ~2 s with
every term on (8 GM processes per channel for bias instability).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from typing import Any

import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.sensor_errors import MISALIGNMENT_NAMES, PPM, apply_errors, error_matrix
from kfjax.core.units import (
    ARCSEC,
    DEG_PER_H,
    DEG_PER_H_PER_SQRT_H,
    DEG_PER_SQRT_H,
    FLICKER_FLOOR,
    UG,
    UG_PER_SQRT_HZ,
    UG_PER_SQRT_S,
)

_GL_NODES, _GL_WEIGHTS = np.polynomial.legendre.leggauss(6)

# ------------------------------------------------------------------------------------------------
# Error model
# ------------------------------------------------------------------------------------------------

_AXIS_TERMS = (
    "gyro_bias_deg_per_h",
    "accel_bias_ug",
    "arw_deg_per_sqrt_h",
    "vrw_ug_per_sqrt_hz",
    "gyro_bias_instability_deg_per_h",
    "accel_bias_instability_ug",
    "gyro_rrw_deg_per_h_per_sqrt_h",
    "accel_rrw_ug_per_sqrt_s",
    "gyro_quantization_arcsec",
    "accel_quantization_m_per_s",
    "gyro_gm_sigma_deg_per_h",
    "accel_gm_sigma_ug",
    "gyro_scale_ppm",
    "accel_scale_ppm",
)
_SIGNED_TERMS = ("gyro_bias_deg_per_h", "accel_bias_ug", "gyro_scale_ppm", "accel_scale_ppm")
#: The six-valued misalignment terms (arcsec, :data:`kfjax.core.sensor_errors.MISALIGNMENT_ORDER`).
_MISALIGNMENT_TERMS = ("gyro_misalignment_arcsec", "accel_misalignment_arcsec")
#: SI factor of each per-axis term (multiply the human value by it).
_SI_FACTOR = {
    "gyro_bias_deg_per_h": DEG_PER_H,
    "accel_bias_ug": UG,
    "arw_deg_per_sqrt_h": DEG_PER_SQRT_H,
    "vrw_ug_per_sqrt_hz": UG_PER_SQRT_HZ,
    "gyro_bias_instability_deg_per_h": DEG_PER_H,
    "accel_bias_instability_ug": UG,
    "gyro_rrw_deg_per_h_per_sqrt_h": DEG_PER_H_PER_SQRT_H,
    "accel_rrw_ug_per_sqrt_s": UG_PER_SQRT_S,
    "gyro_quantization_arcsec": ARCSEC,
    "accel_quantization_m_per_s": 1.0,
    "gyro_gm_sigma_deg_per_h": DEG_PER_H,
    "accel_gm_sigma_ug": UG,
    "gyro_scale_ppm": PPM,
    "accel_scale_ppm": PPM,
}
#: Keys of the ``fit`` object of ``kfjax allan --json`` read by ``ImuErrorModel.from_allan_fit``.
ALLAN_FIT_KEYS = (
    "arw_deg_per_sqrt_h",
    "gyro_bias_instability_deg_per_h",
    "gyro_rrw_deg_per_h_per_sqrt_h",
    "vrw_ug_per_sqrt_hz",
    "accel_bias_instability_ug",
    "accel_rrw_ug_per_sqrt_s",
    "gyro_quantization_arcsec",
    "accel_quantization_m_per_s",
)

Axis = float | tuple[float, float, float]
Six = tuple[float, float, float, float, float, float]


def _norm_axis_value(name: str, value: Any, signed: bool) -> Axis:
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.ndim > 1 or (arr.ndim == 1 and arr.shape[0] != 3):
        raise ConfigError(f"{name}: expected one number or 3 numbers (x, y, z), got {value!r}")
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: values must be finite, got {value!r}")
    if not signed and np.any(arr < 0):
        raise ConfigError(f"{name}: a noise magnitude must be >= 0, got {value!r}")
    if arr.ndim == 0:
        return float(arr)
    return (float(arr[0]), float(arr[1]), float(arr[2]))


def _norm_misalignment(name: str, value: Any) -> Six:
    arr = np.asarray(value, dtype=float) if not isinstance(value, str) else None
    if arr is None or arr.shape not in ((), (6,)):
        raise ConfigError(
            f"{name}: expected 6 numbers (arcsec, in the order {', '.join(MISALIGNMENT_NAMES)}) "
            f"or 0, got {value!r}"
        )
    if arr.ndim == 0:
        if arr != 0:
            raise ConfigError(f"{name}: expected 6 numbers (arcsec, in the order "
                              f"{', '.join(MISALIGNMENT_NAMES)}); one number only as 0, "
                              f"got {value!r}")
        arr = np.zeros(6)
    if not np.all(np.isfinite(arr)):
        raise ConfigError(f"{name}: values must be finite, got {value!r}")
    return tuple(float(v) for v in arr)  # type: ignore[return-value]


@dataclasses.dataclass(frozen=True)
class ImuErrorModel:
    """IMU error model in human units; every per-axis term is one float (all axes) or an (x, y, z)
    tuple in body axes.  See the module docstring for the equations.

    **Fields** (all default 0 = absent):

    - ``gyro_bias_deg_per_h``: constant (turn-on) gyro bias, deg/h.
    - ``accel_bias_ug``: constant accelerometer bias, micro-g (g = ``G0_M_PER_S2``).
    - ``arw_deg_per_sqrt_h``: angle random walk (gyro white rate noise density), deg/sqrt(h).
    - ``vrw_ug_per_sqrt_hz``: velocity random walk (accel white noise density), micro-g/sqrt(Hz).
    - ``gyro_bias_instability_deg_per_h``, ``accel_bias_instability_ug``: bias instability B
      (flicker convention: Allan floor 0.664 B), deg/h and micro-g.
    - ``bias_instability_tau_range_s``: ``(lo, hi)`` seconds, the averaging-time band where the
      Allan deviation is flat at 0.664 B (default (10, 10000)); the GM correlation times span
      ``lo / sqrt(10)`` .. ``hi``.
    - ``gyro_rrw_deg_per_h_per_sqrt_h``: gyro rate random walk K, deg/h/sqrt(h).
    - ``accel_rrw_ug_per_sqrt_s``: accelerometer rate random walk K, micro-g/sqrt(s).
    - ``gyro_quantization_arcsec``: quantisation-noise coefficient Q (IEEE 952, AVAR = 3 Q^2 /
      tau^2), arcsec; the angle-increment quantum is sqrt(12) Q.
    - ``accel_quantization_m_per_s``: the same for velocity increments, m/s.
    - ``heavy_tail_dof``: None (Gaussian white noise) or nu > 2: unit-variance Student-t white
      noise.
    - ``gyro_gm_sigma_deg_per_h``, ``accel_gm_sigma_ug``: a single first-order Gauss-Markov bias
      (stationary 1-sigma, deg/h and micro-g) with correlation time ``gm_correlation_time_s``
      (default 100 s): ``b' = -b / T + w``, the classical Kalman-filter model of bias instability
      (its Allan deviation peaks at ~0.62 sigma near tau = 1.9 T), beside the flat-floor ``B``.
    - ``gyro_scale_ppm``, ``accel_scale_ppm``: scale-factor errors ``s`` (ppm, one value or x,y,z).
    - ``gyro_misalignment_arcsec``, ``accel_misalignment_arcsec``: the six misalignments ``M``
      (arcsec, order ``xy, xz, yx, yz, zx, zy`` = ``M[0,1], M[0,2], M[1,0], M[1,2], M[2,0],
      M[2,1]``; 0 for none).

    Scale factors and misalignments follow :mod:`kfjax.core.sensor_errors`: the sensor reads
    ``(I + K) x`` of the true increment ``x``, ``K = diag(s) + M``, before the bias and the noise
    are added (:attr:`gyro_error_matrix`, :attr:`accel_error_matrix`).
    """

    gyro_bias_deg_per_h: Axis = 0.0
    accel_bias_ug: Axis = 0.0
    arw_deg_per_sqrt_h: Axis = 0.0
    vrw_ug_per_sqrt_hz: Axis = 0.0
    gyro_bias_instability_deg_per_h: Axis = 0.0
    accel_bias_instability_ug: Axis = 0.0
    bias_instability_tau_range_s: tuple[float, float] = (10.0, 10000.0)
    gyro_rrw_deg_per_h_per_sqrt_h: Axis = 0.0
    accel_rrw_ug_per_sqrt_s: Axis = 0.0
    gyro_quantization_arcsec: Axis = 0.0
    accel_quantization_m_per_s: Axis = 0.0
    heavy_tail_dof: float | None = None
    gyro_gm_sigma_deg_per_h: Axis = 0.0
    accel_gm_sigma_ug: Axis = 0.0
    gm_correlation_time_s: float = 100.0
    gyro_scale_ppm: Axis = 0.0
    accel_scale_ppm: Axis = 0.0
    gyro_misalignment_arcsec: Six = (0.0,) * 6
    accel_misalignment_arcsec: Six = (0.0,) * 6

    def __post_init__(self):
        for name in _AXIS_TERMS:
            value = _norm_axis_value(name, getattr(self, name), name in _SIGNED_TERMS)
            object.__setattr__(self, name, value)
        for name in _MISALIGNMENT_TERMS:
            object.__setattr__(self, name, _norm_misalignment(name, getattr(self, name)))
        rng = self.bias_instability_tau_range_s
        try:
            lo, hi = (float(v) for v in rng)
        except (TypeError, ValueError):
            raise ConfigError(
                f"bias_instability_tau_range_s: expected two numbers (lo, hi) in s, got {rng!r}"
            ) from None
        if not (math.isfinite(lo) and math.isfinite(hi) and 0 < lo and hi >= 2 * lo):
            raise ConfigError(
                f"bias_instability_tau_range_s: need 0 < lo and hi >= 2 lo (seconds), got {rng!r}"
            )
        object.__setattr__(self, "bias_instability_tau_range_s", (lo, hi))
        try:
            t_gm = float(self.gm_correlation_time_s)
        except (TypeError, ValueError):
            t_gm = float("nan")
        if not (t_gm > 0 and math.isfinite(t_gm)):
            raise ConfigError(f"gm_correlation_time_s: expected a positive time in s, got "
                              f"{self.gm_correlation_time_s!r}")
        object.__setattr__(self, "gm_correlation_time_s", t_gm)
        nu = self.heavy_tail_dof
        if nu is not None:
            try:
                nu = float(nu)
            except (TypeError, ValueError):
                nu = float("nan")
            if not (nu > 2 and math.isfinite(nu)):
                raise ConfigError(
                    f"heavy_tail_dof: Student-t degrees of freedom must be a finite number > 2 "
                    f"(finite variance) or None, got {self.heavy_tail_dof!r}"
                )
            object.__setattr__(self, "heavy_tail_dof", nu)

    # -- constructors ------------------------------------------------------------------------
    @classmethod
    def none(cls) -> ImuErrorModel:
        """The error-free IMU (every term zero)."""
        return cls()

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in dataclasses.fields(cls))

    def to_dict(self) -> dict:
        """JSON-able dict in human units (3-tuples become lists)."""
        out = {}
        for name in self.field_names():
            v = getattr(self, name)
            out[name] = list(v) if isinstance(v, tuple) else v
        return out

    @classmethod
    def from_dict(cls, d: dict) -> ImuErrorModel:
        """Inverse of :meth:`to_dict`; missing keys take defaults, unknown keys are an error."""
        if not isinstance(d, dict):
            raise ConfigError(f"IMU error model: expected a dict, got {type(d).__name__}")
        names = cls.field_names()
        unknown = sorted(set(d) - set(names))
        if unknown:
            raise ConfigError(
                f"IMU error model: unknown key(s) {', '.join(unknown)}; valid: {', '.join(names)}"
            )
        kw = {k: (tuple(v) if isinstance(v, list) else v) for k, v in d.items()}
        return cls(**kw)

    @classmethod
    def from_allan_fit(cls, fit: dict, **overrides) -> ImuErrorModel:
        """Noise terms from the ``fit`` object of ``kfjax allan --json``.

        Reads ``arw_deg_per_sqrt_h``, ``gyro_bias_instability_deg_per_h``,
        ``gyro_rrw_deg_per_h_per_sqrt_h``, ``vrw_ug_per_sqrt_hz``, ``accel_bias_instability_ug``
        (and, when present, ``accel_rrw_ug_per_sqrt_s``, ``gyro_quantization_arcsec``,
        ``accel_quantization_m_per_s``, ``bias_instability_tau_range_s``), each a list of 3 per body
        axis or one number.  A missing key, ``null`` or NaN (a term the fit did not identify) is 0;
        other keys are ignored.  Biases are not part of an Allan fit and stay 0 unless given in
        ``overrides`` (any field name).
        """
        if not isinstance(fit, dict):
            raise ConfigError(f"Allan fit: expected a JSON object, got {type(fit).__name__}")
        kw: dict[str, Any] = {}
        for key in ALLAN_FIT_KEYS:
            v = fit.get(key)
            if v is None:
                continue
            if isinstance(v, (list, tuple)):
                v = [0.0 if (x is None or (isinstance(x, float) and math.isnan(x))) else x
                     for x in v]
                v = tuple(v)
            elif isinstance(v, float) and math.isnan(v):
                continue
            kw[key] = v
        if fit.get("bias_instability_tau_range_s") is not None:
            kw["bias_instability_tau_range_s"] = tuple(fit["bias_instability_tau_range_s"])
        kw.update(overrides)
        return cls(**kw)

    # -- SI views ---------------------------------------------------------------------------
    def vector_si(self, name: str) -> np.ndarray:
        """The per-axis term ``name`` as a float64 (3,) array in SI units."""
        value = np.broadcast_to(np.asarray(getattr(self, name), dtype=np.float64), (3,))
        return value * _SI_FACTOR[name]

    @property
    def gyro_bias_rad_per_s(self) -> np.ndarray:
        return self.vector_si("gyro_bias_deg_per_h")

    @property
    def accel_bias_m_per_s2(self) -> np.ndarray:
        return self.vector_si("accel_bias_ug")

    @property
    def gyro_error_matrix(self) -> np.ndarray:
        """The gyro triad's ``K = diag(s) + M`` (3, 3), dimensionless
        (:func:`kfjax.core.sensor_errors.error_matrix`)."""
        return error_matrix(np.broadcast_to(np.asarray(self.gyro_scale_ppm, np.float64), (3,)),
                            self.gyro_misalignment_arcsec)

    @property
    def accel_error_matrix(self) -> np.ndarray:
        """The accelerometer triad's ``K = diag(s) + M`` (3, 3), dimensionless."""
        return error_matrix(np.broadcast_to(np.asarray(self.accel_scale_ppm, np.float64), (3,)),
                            self.accel_misalignment_arcsec)

    @property
    def has_scale_or_misalignment(self) -> bool:
        """Whether any scale-factor or misalignment term is non-zero."""
        return bool(np.any(self.gyro_error_matrix) or np.any(self.accel_error_matrix))

    def with_biases(self, gyro_bias_deg_per_h=None, accel_bias_ug=None) -> ImuErrorModel:
        """A copy with new constant biases (None keeps the current value)."""
        kw = {}
        if gyro_bias_deg_per_h is not None:
            kw["gyro_bias_deg_per_h"] = tuple(np.broadcast_to(gyro_bias_deg_per_h, (3,)).tolist())
        if accel_bias_ug is not None:
            kw["accel_bias_ug"] = tuple(np.broadcast_to(accel_bias_ug, (3,)).tolist())
        return dataclasses.replace(self, **kw)


# ------------------------------------------------------------------------------------------------
# Allan variance of the model
# ------------------------------------------------------------------------------------------------


#: Series of the GM Allan variance for small x: sum_{n>=3} (-1)^(n+1) (2^n - 4) / n! x^(n-2).
_GM_SERIES = tuple((-1) ** (n + 1) * (2**n - 4) / math.factorial(n) for n in range(3, 13))


def gauss_markov_allan_variance(tau_s, correlation_time_s, variance=1.0):
    """Allan variance of a first-order Gauss-Markov rate with stationary ``variance``.

    ``AVAR(tau) = (2 s^2 / x) [1 - (3 - 4 e^-x + e^-2x) / (2 x)]``, ``x = tau / T``
    (-> ``(2/3) s^2 x`` for small x, ``2 s^2 / x`` for large x).  For x < 0.1 the Taylor series
    ``s^2 (2x/3 - x^2/2 + 7x^3/30 - ...)`` (10 terms) replaces the cancelling closed form; both
    are accurate to ~1e-13.  Units: ``variance``'s.
    """
    x = np.asarray(tau_s, dtype=np.float64) / correlation_time_s
    small = x < 0.1
    xs = np.where(small, 1.0, x)
    big = 2.0 / xs * (1.0 - (3.0 - 4.0 * np.exp(-xs) + np.exp(-2.0 * xs)) / (2.0 * xs))
    series = np.zeros_like(x)
    for c in reversed(_GM_SERIES):
        series = series * x + c
    return variance * np.where(small, series * x, big)


@functools.lru_cache(maxsize=64)
def _bi_components(lo: float, hi: float) -> tuple[tuple[float, ...], tuple[float, ...]]:
    from scipy.optimize import nnls

    log_lo, log_hi = math.log10(lo) - 0.5, math.log10(hi)
    n = max(3, int(math.ceil(2.0 * (log_hi - log_lo) - 1e-9)) + 1)
    times = np.logspace(log_lo, log_hi, n)
    taus = np.logspace(math.log10(lo), math.log10(hi), 200)
    a = np.stack([gauss_markov_allan_variance(taus, t) for t in times], axis=1)
    weights, _ = nnls(a / FLICKER_FLOOR**2, np.ones_like(taus))
    return tuple(times.tolist()), tuple(weights.tolist())


def bias_instability_components(tau_range_s=(10.0, 10000.0)):
    """``(correlation_times_s, variance_weights)`` of the GM sum that models bias instability.

    A bias instability B is the sum of GM processes with correlation times ``T_j`` and stationary
    variances ``weights_j * B^2``; their summed Allan deviation is ``0.664 B`` within 0.5 % for
    ``tau_range_s[0] <= tau <= tau_range_s[1]``.
    """
    lo, hi = (float(v) for v in tau_range_s)
    times, weights = _bi_components(lo, hi)
    return np.array(times), np.array(weights)


def analytic_allan_deviation(model: ImuErrorModel, tau_s, rate_hz: float | None = None) -> dict:
    """Model Allan deviation per body axis at averaging times ``tau_s`` (s).

    Returns ``{"tau_s": (M,), "gyro_deg_per_h": (M, 3), "accel_ug": (M, 3)}`` (the Allan deviation
    of the rate / specific force, in deg/h and micro-g).  Sum of white (``N^2/tau``), bias
    instability (the GM sum), rate random walk (``K^2 tau/3``) and quantisation (``3 Q^2/tau^2``)
    terms; constant biases do not enter.  Continuous-time formulas: valid for tau a few samples or
    longer (``rate_hz`` is accepted for future discrete-time corrections and ignored).
    """
    del rate_hz
    tau = np.atleast_1d(np.asarray(tau_s, dtype=np.float64))
    times, weights = bias_instability_components(model.bias_instability_tau_range_s)
    gm = sum(w * gauss_markov_allan_variance(tau, t) for t, w in zip(times, weights))
    gm1 = gauss_markov_allan_variance(tau, model.gm_correlation_time_s)
    out = {"tau_s": tau}
    for sensor, white, bi, rrw, quant, gm_sig, unit in (
        ("gyro", "arw_deg_per_sqrt_h", "gyro_bias_instability_deg_per_h",
         "gyro_rrw_deg_per_h_per_sqrt_h", "gyro_quantization_arcsec", "gyro_gm_sigma_deg_per_h",
         DEG_PER_H),
        ("accel", "vrw_ug_per_sqrt_hz", "accel_bias_instability_ug", "accel_rrw_ug_per_sqrt_s",
         "accel_quantization_m_per_s", "accel_gm_sigma_ug", UG),
    ):
        n, b, k, q, s = (model.vector_si(x) for x in (white, bi, rrw, quant, gm_sig))
        t = tau[:, None]
        avar = (n**2 / t + gm[:, None] * b**2 + k**2 * t / 3.0 + 3.0 * q**2 / t**2
                + gm1[:, None] * s**2)
        key = "gyro_deg_per_h" if sensor == "gyro" else "accel_ug"
        out[key] = np.sqrt(avar) / unit
    return out


# ------------------------------------------------------------------------------------------------
# Noise generation
# ------------------------------------------------------------------------------------------------

# Child-stream indices of the SeedSequence (fixed: adding terms never reshuffles the others).
_S_GYRO_WHITE, _S_ACCEL_WHITE, _S_GYRO_BI, _S_ACCEL_BI = 0, 1, 2, 3
_S_GYRO_RRW, _S_ACCEL_RRW, _S_GYRO_Q, _S_ACCEL_Q = 4, 5, 6, 7
_S_GYRO_GM, _S_ACCEL_GM = 8, 9  # appended: the earlier streams (and their draws) are unchanged
_N_STREAMS = 10


def _seed_sequence(seed) -> np.random.SeedSequence:
    if isinstance(seed, np.random.SeedSequence):
        return seed
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ConfigError(f"seed: expected an integer >= 0, got {seed!r}")
    return np.random.SeedSequence(int(seed))


def _white(rng: np.random.Generator, n: int, nu: float | None) -> np.ndarray:
    if nu is None:
        return rng.standard_normal((n, 3))
    return rng.standard_t(nu, (n, 3)) * math.sqrt((nu - 2.0) / nu)


def _gauss_markov(rng: np.random.Generator, n: int, dt: float, t_corr: float) -> np.ndarray:
    """A stationary unit-variance first-order Gauss-Markov process, shape (n, 3), exactly
    discretised: ``y[k+1] = e^(-dt/T) y[k] + sqrt(1 - e^(-2 dt/T)) w[k]``, ``y[-1] ~ N(0, 1)``."""
    from scipy.signal import lfilter

    a = math.exp(-dt / t_corr)
    c = math.sqrt(-math.expm1(-2.0 * dt / t_corr))
    y0 = rng.standard_normal(3)  # stationary start, unit variance
    x = rng.standard_normal((n, 3))
    return lfilter([c], [1.0, -a], x, axis=0, zi=(a * y0)[None, :])[0]


def _gm_sum(rng: np.random.Generator, n: int, dt: float, sigma_b: np.ndarray,
            tau_range) -> np.ndarray:
    """Sum of stationary GM processes (rate units of ``sigma_b``), shape (n, 3)."""
    times, weights = bias_instability_components(tau_range)
    total = np.zeros((n, 3))
    for t_corr, w in zip(times, weights):
        if w <= 0:
            continue
        total += _gauss_markov(rng, n, dt, t_corr) * (math.sqrt(w) * sigma_b)
    return total


def _error_terms(errors: ImuErrorModel, n: int, dt: float, ss: np.random.SeedSequence):
    """Per-sensor ``(bias_series (n,3) rad/s or m/s^2, white increment noise (n,3))``."""
    streams = ss.spawn(_N_STREAMS)
    nu = errors.heavy_tail_dof
    out = {}
    for sensor, bias, white, bi, rrw, gm, s_w, s_bi, s_rrw, s_gm in (
        ("gyro", "gyro_bias_deg_per_h", "arw_deg_per_sqrt_h", "gyro_bias_instability_deg_per_h",
         "gyro_rrw_deg_per_h_per_sqrt_h", "gyro_gm_sigma_deg_per_h", _S_GYRO_WHITE, _S_GYRO_BI,
         _S_GYRO_RRW, _S_GYRO_GM),
        ("accel", "accel_bias_ug", "vrw_ug_per_sqrt_hz", "accel_bias_instability_ug",
         "accel_rrw_ug_per_sqrt_s", "accel_gm_sigma_ug", _S_ACCEL_WHITE, _S_ACCEL_BI,
         _S_ACCEL_RRW, _S_ACCEL_GM),
    ):
        b = np.broadcast_to(errors.vector_si(bias), (n, 3)).copy()
        sig_gm = errors.vector_si(gm)
        if np.any(sig_gm > 0):
            b += _gauss_markov(np.random.default_rng(streams[s_gm]), n, dt,
                               errors.gm_correlation_time_s) * sig_gm
        sig_bi = errors.vector_si(bi)
        if np.any(sig_bi > 0):
            b += _gm_sum(np.random.default_rng(streams[s_bi]), n, dt, sig_bi,
                         errors.bias_instability_tau_range_s)
        k = errors.vector_si(rrw)
        if np.any(k > 0):
            steps = np.random.default_rng(streams[s_rrw]).standard_normal((n, 3))
            b += np.cumsum(steps * (k * math.sqrt(dt)), axis=0)
        dens = errors.vector_si(white)
        if np.any(dens > 0):
            w = _white(np.random.default_rng(streams[s_w]), n, nu) * (dens * math.sqrt(dt))
        else:
            w = None
        out[sensor] = (b, w)
    q_streams = {"gyro": streams[_S_GYRO_Q], "accel": streams[_S_ACCEL_Q]}
    return out, q_streams


def _measured_increments(dtheta, dv, errors: ImuErrorModel, dt: float,
                         ss: np.random.SeedSequence):
    """The measured increments of ideal ``dtheta`` (rad) and ``dv`` (m/s), (n, 3) each: scale
    factors and misalignments applied (``(I + K) x``, :mod:`kfjax.core.sensor_errors`), the bias
    series and white noise of :func:`_error_terms` added, then quantised.  Returns ``(gyro, accel,
    gyro_bias_series, accel_bias_series)`` (the series (n, 3), rad/s and m/s^2, for the truth)."""
    terms, q_streams = _error_terms(errors, dtheta.shape[0], dt, ss)
    (bg, wg), (ba, wa) = terms["gyro"], terms["accel"]
    gyro, accel = dtheta, dv
    # scale factors and misalignments on the true increments (linear: as on rates), first; skipped
    # when zero so that a six-bias model's log is bit for bit what it was before they existed
    k_g, k_a = errors.gyro_error_matrix, errors.accel_error_matrix
    if np.any(k_g):
        gyro = apply_errors(gyro, k_g)
    if np.any(k_a):
        accel = apply_errors(accel, k_a)
    if np.any(bg):
        gyro = gyro + bg * dt
    if wg is not None:
        gyro = gyro + wg
    if np.any(ba):
        accel = accel + ba * dt
    if wa is not None:
        accel = accel + wa
    gyro = _quantize(gyro, errors.vector_si("gyro_quantization_arcsec"), q_streams["gyro"])
    accel = _quantize(accel, errors.vector_si("accel_quantization_m_per_s"), q_streams["accel"])
    return gyro, accel, bg, ba


def quantum_from_quantization(q_coefficient):
    """Increment quantum (LSB) ``sqrt(12) Q`` of the IEEE quantisation coefficient Q (same unit)."""
    return math.sqrt(12.0) * np.asarray(q_coefficient, dtype=np.float64)


def _quantize(inc: np.ndarray, q_coefficient: np.ndarray, ss: np.random.SeedSequence) -> np.ndarray:
    """Quantise increments with the residual carried (running sum rounded to whole quanta)."""
    quantum = quantum_from_quantization(q_coefficient)
    if not np.any(quantum > 0):
        return inc
    phase = np.random.default_rng(ss).uniform(-0.5, 0.5, 3)
    out = inc.copy()
    for i in range(3):
        q = quantum[i]
        if q <= 0:
            continue
        counts = np.rint(np.cumsum(inc[:, i]) / q + phase[i]).astype(np.int64)
        out[:, i] = np.diff(counts, prepend=np.int64(0)) * q
    return out
