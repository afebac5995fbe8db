"""The Allan variance family on plain arrays and the noise-term fit of a curve (IEEE Std 952 /
1554 slope rules).

On plain arrays (:func:`allan_deviation`): overlapping Allan deviation (``"oadev"``), modified
   (``"mdev"``), overlapping Hadamard (``"hdev"``) or the classic non-overlapping one (``"adev"``)
   of one or several channels of *rate* samples (any unit u: the deviation comes back in u) or
   *increment* samples (u*s per sample: angle or velocity increments; the deviation comes back in
   u).  The deviations come from :mod:`allantools` (``oadev``, ``mdev``, ``ohdev``, ``adev``) on
   phase data: the running sum of the mean-removed increments, which is exact and keeps float64
   precision for a large constant rate (Earth rate, gravity).  Each point has an equivalent number
   of degrees of freedom (Greenhall's algorithm, ``allantools.edf_greenhall``, with the noise type
   at that tau taken from the dominant term of the noise model fitted to the curve) and a
   chi-square confidence interval (``allantools.confidence_interval``; 68.3 % by default).

The IMU layer (an :class:`~kfjax.ImuLog`'s gyro and accelerometer axes, human units, the
report, the plot) is :mod:`kfjax.noise.imu_noise`.

Noise terms (Allan variance of each, tau in s; IEEE Std 952-1997 annex C):

=====================  ======================  ==========  ========================================
term                   AVAR(tau)               ADEV slope  gyro / accel unit reported
=====================  ======================  ==========  ========================================
quantisation Q         3 Q^2 / tau^2           -1          quantum q = sqrt(12) Q: arcsec / m/s
white noise N          N^2 / tau               -1/2        ARW deg/sqrt(h) / VRW micro-g/sqrt(Hz)
bias instability B     (2 ln 2 / pi) B^2       0           deg/h / micro-g   (floor = 0.664 B)
rate random walk K     K^2 tau / 3             +1/2        deg/h/sqrt(h) / micro-g/sqrt(s)
rate ramp R            R^2 tau^2 / 2           +1          deg/h/h / micro-g/s
=====================  ======================  ==========  ========================================

Two readings of the curve, both always computed:

* ``"fit"`` (**the reported one**, ``method="nnls"``): a least-squares fit of the sum of the five
  AVAR terms above, with non-negative coefficients each bounded so that its term alone stays
  within the 3-sigma upper confidence limit of every point (:func:`term_caps`; bounded least
  squares, ``scipy.optimize.lsq_linear``), each point weighted by 1/AVAR (a fit of relative
  error, so every tau counts alike on the log-log plot).  It accounts
  for the overlap of neighbouring terms, which biases the slope readings whenever the regions are
  not decades apart (e.g. the floor minimum also holds ARW and RRW: min sigma^2 = (0.664 B)^2 +
  2 N K / sqrt(3) for white noise plus RRW).
* ``"slope"`` (the classical IEEE 952 reading, reported as the cross-check ``fit_slope``): the
  local log-log slope of the curve (a line fit over +-1/6 decade); Q from sigma tau / sqrt(3) where
  the slope is nearest -1, N = sigma(tau) sqrt(tau) where it is nearest -1/2 (the -1/2 line read at
  tau = 1 s), B = (minimum of sigma where the slope is near 0) / 0.664, K = sigma(tau) sqrt(3 / tau)
  where the slope is nearest +1/2 (the +1/2 line read at tau = 3 s), R = sqrt(2) sigma / tau where
  it is nearest +1.  A term whose slope the curve never comes within 0.2 of is not resolved: it is
  reported as 0 and listed in ``unresolved``.

The Allan relations above hold for the (overlapping) Allan variance only, so the noise terms are
always read from the OADEV curve, whatever deviation is asked for display.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Literal

import numpy as np

from kfjax.core.errors import ConfigError, DataError
from kfjax.core.units import FLICKER_AVAR_COEFF, FLICKER_FLOOR

Kind = Literal["oadev", "mdev", "hdev", "adev"]
KINDS: tuple[str, ...] = ("oadev", "mdev", "hdev", "adev")

#: 1-sigma confidence level, erf(1/sqrt(2)).
ONE_SIGMA_CI = math.erf(1.0 / math.sqrt(2.0))

#: Default largest tau as a fraction of the record length (about ten independent clusters).
DEFAULT_MAX_TAU_FRACTION = 0.1
#: Default tau grid density (points per decade; an octave grid is about 3.3 per decade).
DEFAULT_PER_DECADE = 10

TERMS: tuple[str, ...] = ("quantization", "white", "bias_instability", "rrw", "ramp")
#: ADEV log-log slope of each term.
TERM_SLOPES = {"quantization": -1.0, "white": -0.5, "bias_instability": 0.0, "rrw": 0.5, "ramp": 1.0}
#: Noise type (exponent alpha of the frequency PSD f^alpha) of each term, for the edf.
TERM_ALPHA = {"quantization": 2, "white": 0, "bias_instability": -1, "rrw": -2, "ramp": -2}
#: Half-width of the slope window that identifies a term in the slope reading.
SLOPE_TOLERANCE = 0.2

AXES = ("x", "y", "z")
#: Cap on the edf used as fit weight (a 1.4 % relative standard error floor per point), so that
#: the very precise short-tau points do not swamp the fit where the model is only approximate.
EDF_WEIGHT_CAP = 1.0e4


# --------------------------------------------------------------------------------------------
# Plain-array layer
# --------------------------------------------------------------------------------------------


@dataclasses.dataclass(frozen=True)
class AllanCurve:
    """A deviation curve of ``C`` channels.

    ``tau_s`` (T,) averaging times (s); ``dev`` (C, T) the deviation in the input's rate unit;
    ``dev_lo``/``dev_hi`` (C, T) the confidence interval at level ``ci``; ``edf`` (C, T) the
    equivalent degrees of freedom; ``n_terms`` (T,) the number of terms in each estimator;
    ``kind`` the deviation (``"oadev"``, ``"mdev"``, ``"hdev"`` = overlapping Hadamard,
    ``"adev"``); ``rate_hz`` and ``n_samples`` the input's.
    """

    tau_s: np.ndarray
    dev: np.ndarray
    dev_lo: np.ndarray
    dev_hi: np.ndarray
    edf: np.ndarray
    n_terms: np.ndarray
    kind: str
    rate_hz: float
    n_samples: int
    ci: float = ONE_SIGMA_CI

    def scaled(self, factor: float) -> AllanCurve:
        """The same curve with the deviations divided by ``factor`` (a unit conversion)."""
        return dataclasses.replace(
            self, dev=self.dev / factor, dev_lo=self.dev_lo / factor, dev_hi=self.dev_hi / factor
        )


def max_m(n_samples: int, kind: str) -> int:
    """The largest averaging factor m (tau = m / rate) a deviation of ``kind`` can use.

    ``n_samples`` rate (or increment) samples give ``n_samples + 1`` phase points; OADEV needs
    ``2 m`` of them plus one, MDEV and the Hadamard deviation ``3 m`` plus one, the classic ADEV two
    whole clusters.
    """
    check_kind(kind)
    if kind in ("oadev", "adev"):
        return n_samples // 2
    return n_samples // 3


def tau_grid(
    n_samples: int,
    rate_hz: float,
    *,
    kind: str = "oadev",
    per_decade: float = DEFAULT_PER_DECADE,
    min_tau_s: float | None = None,
    max_tau_s: float | None = None,
    source: str = "<memory>",
) -> np.ndarray:
    """Log-spaced averaging times (s): unique multiples of the sample period.

    ``per_decade`` points per decade (10 by default; 3.3 is an octave grid), from ``min_tau_s``
    (default one sample period) to ``max_tau_s`` (default a tenth of the record,
    :data:`DEFAULT_MAX_TAU_FRACTION`).  Raises :class:`DataError` if the record is too short for
    ``max_tau_s``.
    """
    _check_rate(rate_hz)
    if not per_decade > 0:
        raise ConfigError(f"tau grid: per_decade must be positive, got {per_decade}")
    hard = max_m(n_samples, kind)
    duration = n_samples / rate_hz
    if max_tau_s is None:
        m_hi = max(1, int(math.floor(DEFAULT_MAX_TAU_FRACTION * n_samples)))
        m_hi = min(m_hi, hard)
    else:
        if not (max_tau_s > 0 and math.isfinite(max_tau_s)):
            raise ConfigError(f"max tau must be positive and finite, got {max_tau_s}")
        m_hi = int(math.floor(max_tau_s * rate_hz + 1e-9))
        if m_hi > hard:
            raise DataError(
                f"{source}: too short for tau = {max_tau_s:g} s: {n_samples} samples "
                f"({duration:g} s at {rate_hz:g} Hz) allow {kind} up to tau = {hard / rate_hz:g} s; "
                f"record longer data or lower the max tau"
            )
    m_lo = 1 if min_tau_s is None else max(1, int(round(min_tau_s * rate_hz)))
    if hard < 1 or m_hi < m_lo:
        raise DataError(
            f"{source}: too short: {n_samples} samples ({duration:g} s at {rate_hz:g} Hz) give no "
            f"{kind} averaging time in the requested range; record longer data"
        )
    n_pts = max(2, int(math.ceil(per_decade * math.log10(m_hi / m_lo))) + 1)
    m = np.unique(np.round(np.logspace(math.log10(m_lo), math.log10(m_hi), n_pts)).astype(np.int64))
    return m / rate_hz


def allan_deviation(
    data,
    rate_hz: float,
    *,
    input: Literal["rate", "increment"] = "rate",
    kind: str = "oadev",
    taus: Sequence[float] | np.ndarray | None = None,
    per_decade: float = DEFAULT_PER_DECADE,
    max_tau_s: float | None = None,
    ci: float = ONE_SIGMA_CI,
    names: Sequence[str] | None = None,
    source: str = "<memory>",
    alpha: np.ndarray | None = None,
) -> AllanCurve:
    """Allan-family deviation of one or several channels, with confidence intervals.

    **Arguments:**

    - ``data``: (N,) or (N, C) float samples.  ``input="rate"``: rates in a unit u (rad/s, m/s^2,
      deg/h, ...); ``input="increment"``: increments per sample in u*s (rad, m/s).
    - ``rate_hz``: the sample rate (Hz); tau0 = 1 / rate_hz.
    - ``kind``: ``"oadev"`` (overlapping Allan, default), ``"mdev"`` (modified Allan), ``"hdev"``
      (overlapping Hadamard), ``"adev"`` (non-overlapping Allan).
    - ``taus``: averaging times (s), rounded to multiples of tau0; default :func:`tau_grid` with
      ``per_decade`` and ``max_tau_s``.
    - ``ci``: confidence level of ``dev_lo``/``dev_hi`` (default 1 sigma, 0.683).
    - ``names``: channel names for error messages; ``source``: the data's origin (file).
    - ``alpha``: optional (C, T) integer noise types (PSD exponent) for the edf; default: from the
      dominant term of the :func:`fit_noise_terms` model of the OADEV-like curve.

    **Returns:** an :class:`AllanCurve` with ``dev`` in u (rate unit).

    Raises :class:`DataError` for NaN/Inf samples, a constant channel, or a record too short for
    the requested taus.
    """
    import allantools

    check_kind(kind)
    _check_rate(rate_hz)
    if input not in ("rate", "increment"):
        raise ConfigError(f"input must be 'rate' or 'increment', got {input!r}")
    x = np.asarray(data, dtype=np.float64)
    if x.ndim == 1:
        x = x[:, None]
    if x.ndim != 2:
        raise ConfigError(f"{source}: data must be (N,) or (N, C), got shape {np.shape(data)}")
    n, c = x.shape
    names = list(names) if names is not None else [f"channel {i}" for i in range(c)]
    validate_samples(x, names=names, source=source)

    if taus is None:
        tau = tau_grid(n, rate_hz, kind=kind, per_decade=per_decade, max_tau_s=max_tau_s, source=source)
    else:
        tau_req = np.atleast_1d(np.asarray(taus, dtype=np.float64))
        if tau_req.size == 0 or not np.all(np.isfinite(tau_req)) or np.any(tau_req <= 0):
            raise ConfigError(f"{source}: taus must be positive and finite, got {tau_req}")
        m = np.unique(np.round(tau_req * rate_hz).astype(np.int64))
        if m[0] < 1:
            raise ConfigError(
                f"{source}: tau {tau_req.min():g} s is below the sample period {1 / rate_hz:g} s"
            )
        hard = max_m(n, kind)
        if m[-1] > hard:
            raise DataError(
                f"{source}: too short for tau = {m[-1] / rate_hz:g} s: {n} samples "
                f"({n / rate_hz:g} s at {rate_hz:g} Hz) allow {kind} up to tau = {hard / rate_hz:g} s; "
                f"record longer data or lower the max tau"
            )
        tau = m / rate_hz

    inc = x if input == "increment" else x / rate_hz
    func = {
        "oadev": allantools.oadev,
        "mdev": allantools.mdev,
        "hdev": allantools.ohdev,
        "adev": allantools.adev,
    }[kind]
    dev = np.empty((c, tau.size))
    nterms = None
    for j in range(c):
        # Phase = running sum of the mean-removed increments (a constant rate has zero Allan
        # variance, and removing it keeps the running sum small: float64 precision is kept).
        phase = np.concatenate(([0.0], np.cumsum(inc[:, j] - inc[:, j].mean())))
        t_out, d, _, ns = func(phase, rate=rate_hz, data_type="phase", taus=tau)
        if t_out.size != tau.size or not np.allclose(t_out, tau):
            raise DataError(f"{source}: {names[j]}: too short for the requested taus")  # pragma: no cover
        dev[j] = d
        nterms = np.asarray(ns, dtype=np.int64)
    if np.any(~np.isfinite(dev)) or np.any(dev <= 0):
        bad = int(np.argwhere(~(dev > 0))[0][0])
        raise DataError(
            f"{source}: {names[bad]}: zero or non-finite Allan deviation (constant or degenerate "
            f"signal?); check the channel"
        )
    if alpha is None:
        alpha = noise_type_alpha(tau, dev)
    alpha = np.broadcast_to(np.asarray(alpha, dtype=np.int64), dev.shape)
    edf = equivalent_dof(alpha, tau, rate_hz, n, kind)
    lo, hi = chi2_interval(dev, edf, ci)
    return AllanCurve(tau, dev, lo, hi, edf, nterms, kind, float(rate_hz), int(n), float(ci))


def validate_samples(x: np.ndarray, *, names: Sequence[str], source: str = "<memory>") -> None:
    """Raise :class:`DataError` for NaN/Inf samples, too few samples or a constant channel."""
    n = x.shape[0]
    if n < 3:
        raise DataError(f"{source}: too short: {n} samples; the Allan deviation needs at least 3")
    bad = ~np.isfinite(x)
    if bad.any():
        k, j = np.argwhere(bad)[0]
        raise DataError(
            f"{source}: {names[j]}: non-finite value {x[k, j]} at sample {k}; remove or repair "
            f"the samples before the Allan analysis"
        )
    for j in range(x.shape[1]):
        if np.all(x[:, j] == x[0, j]):
            raise DataError(
                f"{source}: {names[j]} is constant ({x[0, j]:g}, zero variance): no noise to "
                f"analyse; is the channel dead or saturated?"
            )


def noise_type_alpha(tau_s: np.ndarray, dev: np.ndarray) -> np.ndarray:
    """Noise type (PSD exponent alpha) at each tau: that of the term dominating the fitted AVAR."""
    dev = np.atleast_2d(dev)
    out = np.empty(dev.shape, dtype=np.int64)
    alphas = np.array([TERM_ALPHA[t] for t in TERMS])
    for j in range(dev.shape[0]):
        coef = _nnls_coefficients(tau_s, dev[j] ** 2)
        parts = avar_design(tau_s) * coef**2
        out[j] = alphas[np.argmax(parts, axis=1)]
    return out


def equivalent_dof(alpha: np.ndarray, tau_s: np.ndarray, rate_hz: float, n_samples: int, kind: str):
    """Equivalent degrees of freedom (Greenhall 2004 via ``allantools.edf_greenhall``), (C, T)."""
    from allantools import ci as aci

    d = 3 if kind == "hdev" else 2
    overlapping = kind != "adev"
    modified = kind == "mdev"
    m = np.round(np.asarray(tau_s) * rate_hz).astype(np.int64)
    out = np.empty(alpha.shape)
    cache: dict[tuple[int, int], float] = {}
    for idx in np.ndindex(alpha.shape):
        a = int(alpha[idx])
        mm = int(m[idx[-1]])
        key = (a, mm)
        if key not in cache:
            try:
                e = float(aci.edf_greenhall(a, d, mm, n_samples + 1, overlapping, modified))
            except (AssertionError, ValueError, ZeroDivisionError, FloatingPointError):
                e = float("nan")
            if not (e > 0 and math.isfinite(e)):
                e = float(aci.edf_simple(n_samples + 1, mm, a))
            cache[key] = max(e, 1.0)
        out[idx] = cache[key]
    return out


def chi2_interval(dev: np.ndarray, edf: np.ndarray, ci: float = ONE_SIGMA_CI):
    """Chi-square confidence interval of a deviation with ``edf`` degrees of freedom (SP1065 (45)).

    The same formula as ``allantools.confidence_interval``, vectorised.
    """
    from scipy.stats import chi2

    if not 0 < ci < 1:
        raise ConfigError(f"confidence level must be in (0, 1), got {ci}")
    lo_q = (1.0 - ci) / 2.0
    chi_l = chi2.ppf(lo_q, edf)
    chi_h = chi2.ppf(1.0 - lo_q, edf)
    return dev * np.sqrt(edf / chi_h), dev * np.sqrt(edf / chi_l)


# --------------------------------------------------------------------------------------------
# Noise-term fit (unit-agnostic: tau in s, sigma in any rate unit u)
# --------------------------------------------------------------------------------------------


def avar_design(tau_s: np.ndarray) -> np.ndarray:
    """AVAR = design @ [Q^2, N^2, B^2, K^2, R^2] (columns in :data:`TERMS` order)."""
    t = np.asarray(tau_s, dtype=np.float64)
    return np.stack(
        [3.0 / t**2, 1.0 / t, np.full_like(t, FLICKER_AVAR_COEFF), t / 3.0, t**2 / 2.0], axis=1
    )


#: The confidence level of the per-term cap of the fit (:func:`term_caps`): 3-sigma, so that on a
#: curve the model does describe the cap binds on none of its ~40 points by chance (at 1-sigma it
#: cut a white-noise ARW by 18 %).
CAP_CI = 0.9973
#: Without an edf, the slack of the cap over the measured AVAR.
CAP_SLACK_NO_EDF = 3.0


def term_caps(tau_s: np.ndarray, avar: np.ndarray, edf=None) -> np.ndarray:
    """The largest square coefficient (5,) of each noise term that the curve allows: every term of
    the model adds to AVAR, so none can alone exceed the measured AVAR anywhere; the bound is the
    :data:`CAP_CI` upper confidence limit of each point (:func:`chi2_interval`, with ``edf``) or
    :data:`CAP_SLACK_NO_EDF` times the point."""
    avar = np.asarray(avar, dtype=np.float64)
    if edf is None:
        hi = CAP_SLACK_NO_EDF * avar
    else:
        hi = chi2_interval(np.sqrt(avar), np.asarray(edf, dtype=np.float64), CAP_CI)[1] ** 2
    return np.min(hi[:, None] / avar_design(tau_s), axis=0)


def _nnls_coefficients(tau_s: np.ndarray, avar: np.ndarray, terms=TERMS, edf=None) -> np.ndarray:
    """[Q, N, B, K, R] >= 0 from a weighted, bounded least-squares fit of AVAR.

    Weights 1/AVAR (relative error), times sqrt(edf / 2) when ``edf`` is given (the inverse
    relative standard error of each AVAR point, capped at :data:`EDF_WEIGHT_CAP`).  Each term is
    bounded by :func:`term_caps`: on a curve the five terms do not describe (a vibration hump, no
    flat floor) an unbounded fit trades one region against another and can put a term above the
    curve itself (the PSINS laser-gyro log: a flicker floor 0.664 B of 3.3 deg/h where the
    measured deviation falls to 1.1 deg/h); bounded, no term exceeds what the data show.
    """
    from scipy.optimize import lsq_linear

    w = 1.0 / avar
    if edf is not None:
        w = w * np.sqrt(np.minimum(np.asarray(edf, dtype=np.float64), EDF_WEIGHT_CAP) / 2.0)
    a = avar_design(tau_s) * w[:, None]
    use = np.array([t in terms for t in TERMS])
    a = a[:, use]
    scale = np.linalg.norm(a, axis=0)
    cap = term_caps(tau_s, avar, edf)[use] * scale
    sol = lsq_linear(a / scale, avar * w, bounds=(np.zeros(use.sum()), cap), method="bvls").x
    coef2 = np.zeros(len(TERMS))
    coef2[use] = np.clip(sol, 0.0, cap) / scale
    return np.sqrt(coef2)


def local_slope(tau_s: np.ndarray, dev: np.ndarray, half_width_decades: float = 1.0 / 6.0):
    """Log-log slope d log(sigma) / d log(tau) by a line fit over +-``half_width_decades``."""
    lt = np.log10(tau_s)
    ld = np.log10(dev)
    out = np.empty_like(lt)
    for i in range(lt.size):
        sel = np.abs(lt - lt[i]) <= half_width_decades + 1e-12
        if sel.sum() < 2:
            lo, hi = max(0, i - 1), min(lt.size, i + 2)
            sel = np.zeros_like(sel)
            sel[lo:hi] = True
        x, y = lt[sel], ld[sel]
        xm = x - x.mean()
        den = float(np.sum(xm**2))
        out[i] = float(np.sum(xm * (y - y.mean())) / den) if den > 0 else 0.0
    return out


def _slope_coefficients(tau_s: np.ndarray, dev: np.ndarray):
    """IEEE 952 slope readings [Q, N, B, K, R] and a 'resolved' mask."""
    slope = local_slope(tau_s, dev)
    coef = np.zeros(len(TERMS))
    resolved = np.zeros(len(TERMS), dtype=bool)
    for i, term in enumerate(TERMS):
        s = TERM_SLOPES[term]
        dist = np.abs(slope - s)
        region = dist <= SLOPE_TOLERANCE
        if not region.any():
            continue
        resolved[i] = True
        if term == "bias_instability":
            coef[i] = float(np.min(dev[region])) / FLICKER_FLOOR
            continue
        k = int(np.argmin(np.where(region, dist, np.inf)))
        sig, t = dev[k], tau_s[k]
        if term == "quantization":
            coef[i] = sig * t / math.sqrt(3.0)
        elif term == "white":
            coef[i] = sig * math.sqrt(t)  # the -1/2 line through this point, read at tau = 1 s
        elif term == "rrw":
            coef[i] = sig * math.sqrt(3.0 / t)  # the +1/2 line, read at tau = 3 s
        else:
            coef[i] = math.sqrt(2.0) * sig / t
    return coef, resolved


@dataclasses.dataclass(frozen=True)
class NoiseTerms:
    """Noise-term coefficients per channel, in the unit u of the curve (tau in s).

    ``quantization`` u*s; ``white`` u*sqrt(s); ``bias_instability`` u; ``rrw`` u/sqrt(s);
    ``ramp`` u/s; each (C,).  ``resolved`` (C, 5): whether the term was identified (slope
    method; the NNLS fit resolves every term, a zero meaning "not present").
    """

    quantization: np.ndarray
    white: np.ndarray
    bias_instability: np.ndarray
    rrw: np.ndarray
    ramp: np.ndarray
    resolved: np.ndarray
    method: str

    def avar(self, tau_s) -> np.ndarray:
        """Model AVAR (C, T) in u^2."""
        coef = np.stack([getattr(self, t) for t in TERMS], axis=1)
        return (coef**2) @ avar_design(np.asarray(tau_s)).T

    def term_dev(self, term: str, tau_s) -> np.ndarray:
        """One term's ADEV line (C, T) in u."""
        i = TERMS.index(term)
        return np.sqrt(getattr(self, term)[:, None] ** 2 * avar_design(np.asarray(tau_s))[:, i][None, :])


def fit_noise_terms(
    tau_s,
    dev,
    *,
    method: Literal["nnls", "slope"] = "nnls",
    terms: Sequence[str] = TERMS,
    edf=None,
) -> NoiseTerms:
    """Noise terms of OADEV curves ``dev`` (C, T) or (T,) at ``tau_s`` (T,) (see module doc).

    ``method="nnls"``: non-negative least squares on AVAR over ``terms``, weighted by 1/AVAR and,
    when ``edf`` (C, T) is given, by sqrt(edf / 2) (each point's inverse relative standard error);
    ``method="slope"``: the IEEE 952 slope readings.  Units follow the curve (u).
    """
    tau = np.asarray(tau_s, dtype=np.float64)
    d = np.atleast_2d(np.asarray(dev, dtype=np.float64))
    edf2 = None if edf is None else np.broadcast_to(np.atleast_2d(edf), d.shape)
    if d.shape[1] != tau.size:
        raise ConfigError(f"fit: dev has {d.shape[1]} points, tau {tau.size}")
    if tau.size < 3:
        raise DataError(f"fit: {tau.size} tau points; the noise fit needs at least 3")
    if np.any(~np.isfinite(d)) or np.any(d <= 0):
        raise DataError("fit: non-finite or non-positive deviations")
    unknown = set(terms) - set(TERMS)
    if unknown:
        raise ConfigError(f"fit: unknown terms {sorted(unknown)}; choose from {TERMS}")
    coefs, res = [], []
    for j, row in enumerate(d):
        if method == "nnls":
            coefs.append(_nnls_coefficients(tau, row**2, terms, None if edf2 is None else edf2[j]))
            res.append(np.array([t in terms for t in TERMS]))
        elif method == "slope":
            cf, rs = _slope_coefficients(tau, row)
            coefs.append(cf)
            res.append(rs)
        else:
            raise ConfigError(f"fit method must be 'nnls' or 'slope', got {method!r}")
    c = np.array(coefs)
    return NoiseTerms(*(c[:, i] for i in range(len(TERMS))), resolved=np.array(res), method=method)


def check_kind(kind: str) -> None:
    """Raise :class:`ConfigError` unless ``kind`` is one of :data:`KINDS`."""
    if kind not in KINDS:
        raise ConfigError(f"unknown deviation kind {kind!r}; choose from {', '.join(KINDS)}")


def _check_rate(rate_hz: float) -> None:
    if not (isinstance(rate_hz, (int, float, np.floating)) and rate_hz > 0 and math.isfinite(rate_hz)):
        raise ConfigError(f"sample rate must be positive and finite, got {rate_hz}")
