"""IMU simulator (NumPy, float64, reproducible by seed): error model and calibration scenarios.

Everything here is plain NumPy float64; nothing depends on ``jax_enable_x64`` (the few calls into
:mod:`kfjax._earth` and :mod:`kfjax._rotation` run inside ``jax.enable_x64(True)``).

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

**Sample layout** (:mod:`kfjax._data`): ``t_s[k] = (k + 1) / rate_hz`` is the end of interval k,
the log starts at t = 0 with the initial attitude.  ``sample_kind="increment"`` stores
``dtheta`` (rad) and ``dv`` (m/s) per interval; ``"rate"`` stores interval-mean rates
(increment / dt, rad/s and m/s^2), which is what an integrating IMU reports.

**The error model** (:class:`ImuErrorModel`, human units, each term one float for all axes or a
3-tuple per body axis).  Per sample k of length dt (SI):

    dtheta_k = true_dtheta_k + b_g,k dt + N_g sqrt(dt) w_k     (then quantised)
    dv_k     = true_dv_k     + b_a,k dt + N_a sqrt(dt) w'_k

with ``b_k = b_const + b_BI,k + b_RRW,k`` (total bias, held constant over the interval):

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
from collections.abc import Sequence
from typing import Any

import numpy as np

from ._data import ImuLog, Segment, Truth
from ._errors import ConfigError
from ._rotation import dcm_from_euler_np, dcm_from_rotvec, dcm_to_quat, quat_mul
from ._units import (
    ARCSEC,
    DEG,
    DEG_PER_H,
    DEG_PER_H_PER_SQRT_H,
    DEG_PER_SQRT_H,
    UG,
    UG_PER_SQRT_HZ,
    UG_PER_SQRT_S,
)

__all__ = [
    "ImuErrorModel",
    "analytic_allan_deviation",
    "gauss_markov_allan_variance",
    "bias_instability_components",
    "navigation_grade_error_model",
    "paper_error_model",
    "psins_error_model",
    "simulate_static",
    "simulate_two_position",
    "simulate_paper",
    "simulate_psins_two_position",
    "smooth_rotation_angle",
    "quantum_from_quantization",
]

#: Allan-deviation floor of flicker bias instability B is FLICKER_FLOOR * B (IEEE 952).
FLICKER_FLOOR = 0.664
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
)
_SIGNED_TERMS = ("gyro_bias_deg_per_h", "accel_bias_ug")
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

    def __post_init__(self):
        for name in _AXIS_TERMS:
            value = _norm_axis_value(name, getattr(self, name), name in _SIGNED_TERMS)
            object.__setattr__(self, name, value)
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


# ------------------------------------------------------------------------------------------------
# Geometry helpers (NumPy, float64)
# ------------------------------------------------------------------------------------------------


def _x64(fn, *args):
    import jax

    with jax.enable_x64(True):
        return np.asarray(fn(*args), dtype=np.float64)


def _euler_deg(c_bn) -> tuple[float, float, float]:
    from ._rotation import euler_from_dcm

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
    from ._earth import OMEGA_IE_RAD_PER_S, normal_gravity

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
    terms, q_streams = _error_terms(errors, n, dt, ss)
    gyro = rate_g * dt
    accel = rate_a * dt
    (bg, wg), (ba, wa) = terms["gyro"], terms["accel"]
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
    error_free = not any(np.any(errors.vector_si(x)) for x in _AXIS_TERMS)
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
#: Default navigation-grade white noise (PIPELINE.md 2.4 uses ARW 0.002 deg/sqrt(h)).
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
    ``pitch_deg``, ``heading_deg``: the :mod:`kfjax._rotation` Euler convention), ``errors`` (an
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
    """PSINS ``test_align_two_position.m`` (PIPELINE.md section 3): 100 Hz at 34 N, 116 E, 480 m;
    140 s static, a 180 deg yaw turn in 20 s (about body z, level attitude, heading 0), 140 s
    static.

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
