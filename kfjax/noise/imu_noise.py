"""IMU noise characterisation: the Allan curves of an :class:`~kfjax.ImuLog`'s gyro and
accelerometer axes x, y, z (:func:`imu_allan`), their noise terms in human units
(:func:`fit_imu_noise`; deviations in deg/h and micro-g, :mod:`kfjax.core.units`), the white noise a
KF takes from a fit (:func:`noise_for_kf`), the report of a log (:func:`analyse_log`), its table
and its plot.  The estimators and the fit on plain arrays are :mod:`kfjax.noise.allan`.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from typing import Any, Literal

import numpy as np

from kfjax.core.errors import ConfigError, DataError
from kfjax.core.units import (
    ARCSEC,
    DEG_PER_H,
    DEG_PER_H_PER_SQRT_H,
    DEG_PER_SQRT_H,
    HOUR_S,
    UG,
    UG_PER_SQRT_HZ,
    UG_PER_SQRT_S,
)
from kfjax.io.data import ImuLog
from kfjax.noise.allan import (
    AXES,
    DEFAULT_PER_DECADE,
    ONE_SIGMA_CI,
    TERMS,
    AllanCurve,
    NoiseTerms,
    allan_deviation,
    avar_design,
    check_kind,
    fit_noise_terms,
)

#: Human units per SI unit for the noise terms of each sensor: (key, SI value of one human unit).
GYRO_TERM_UNITS = {
    "quantization": ("gyro_quantization_arcsec", ARCSEC),
    "white": ("arw_deg_per_sqrt_h", DEG_PER_SQRT_H),
    "bias_instability": ("gyro_bias_instability_deg_per_h", DEG_PER_H),
    "rrw": ("gyro_rrw_deg_per_h_per_sqrt_h", DEG_PER_H_PER_SQRT_H),
    "ramp": ("gyro_rate_ramp_deg_per_h_per_h", DEG_PER_H / HOUR_S),
}
ACCEL_TERM_UNITS = {
    "quantization": ("accel_quantization_m_per_s", 1.0),
    "white": ("vrw_ug_per_sqrt_hz", UG_PER_SQRT_HZ),
    "bias_instability": ("accel_bias_instability_ug", UG),
    "rrw": ("accel_rrw_ug_per_sqrt_s", UG_PER_SQRT_S),
    "ramp": ("accel_rate_ramp_ug_per_s", UG),
}
FIT_KEYS: tuple[str, ...] = tuple(v[0] for v in GYRO_TERM_UNITS.values()) + tuple(
    v[0] for v in ACCEL_TERM_UNITS.values()
)


@dataclasses.dataclass(frozen=True)
class ImuAllan:
    """Allan curves of an IMU log: ``gyro`` in rad/s and ``accel`` in m/s^2 (SI), 3 axes x, y, z.

    ``gyro_dev_deg_per_h`` / ``accel_dev_ug`` give them in human units (deg/h, micro-g).
    """

    gyro: AllanCurve
    accel: AllanCurve
    source: str
    duration_s: float

    @property
    def tau_s(self) -> np.ndarray:
        return self.gyro.tau_s

    @property
    def kind(self) -> str:
        return self.gyro.kind

    @property
    def gyro_deg_per_h(self) -> AllanCurve:
        return self.gyro.scaled(DEG_PER_H)

    @property
    def accel_ug(self) -> AllanCurve:
        return self.accel.scaled(UG)


def check_uniform_time(log: ImuLog) -> None:
    """Raise :class:`DataError` if the log's time stamps are not uniform at its nominal rate.

    Gaps over 1.5 sample periods, duplicate or backward stamps (what validation refuses) break the Allan
    analysis, which assumes uniform sampling.
    """
    t = np.asarray(log.t_s, dtype=np.float64)
    if t.size < 2:
        return
    if not np.all(np.isfinite(t)):
        k = int(np.argmax(~np.isfinite(t)))
        raise DataError(f"{log.source}: non-finite time stamp at sample {k}")
    dt = np.diff(t)
    nominal = 1.0 / log.rate_hz
    bad = (dt <= 0.5 * nominal) | (dt > 1.5 * nominal)
    if bad.any():
        k = int(np.argmax(bad))
        what = "gap" if dt[k] > 0 else ("duplicate" if dt[k] == 0 else "backward step")
        raise DataError(
            f"{log.source}: non-uniform time: {what} of {dt[k]:g} s at sample {k + 1} "
            f"(t = {t[k + 1]:g} s; nominal period {nominal:g} s); the Allan analysis needs "
            f"uniform samples: analyse the gap-free stretches separately (ImuLog.slice_time)"
        )


def imu_allan(
    log: ImuLog,
    *,
    kind: str = "oadev",
    taus=None,
    per_decade: float = DEFAULT_PER_DECADE,
    max_tau_s: float | None = None,
    ci: float = ONE_SIGMA_CI,
) -> ImuAllan:
    """Allan curves of the gyro and accelerometer channels of ``log`` (per body axis).

    Increment logs go in as phase (``log.increments()``), rate logs as rates.  Checks uniform time
    stamps (:func:`check_uniform_time`) and the samples (:func:`validate_samples`).
    """
    check_uniform_time(log)
    common = dict(
        kind=kind, taus=taus, per_decade=per_decade, max_tau_s=max_tau_s, ci=ci, source=log.source
    )
    if log.kind == "increment":
        g, a = log.increments()
        inp = "increment"
    else:
        g, a = log.rates()
        inp = "rate"
    gyro = allan_deviation(g, log.rate_hz, input=inp, names=[f"gyro {x}" for x in AXES], **common)
    accel = allan_deviation(a, log.rate_hz, input=inp, names=[f"accel {x}" for x in AXES], **common)
    return ImuAllan(gyro, accel, log.source, log.n_samples / log.rate_hz)


#: The reported quantisation is the quantum q of an increment (the simulator's
#: ``gyro_quantization_arcsec`` / ``accel_quantization_m_per_s``): q = sqrt(12) Q, so that
#: AVAR = 3 Q^2 / tau^2 = q^2 / (4 tau^2).
QUANTUM_PER_Q = math.sqrt(12.0)


def _human(terms: NoiseTerms, units: dict) -> dict[str, list[float]]:
    out = {}
    for t, (key, unit) in units.items():
        f = QUANTUM_PER_Q if t == "quantization" else 1.0
        out[key] = (getattr(terms, t) * f / unit).tolist()
    return out


def _bi_tau_range(terms: Sequence[NoiseTerms], tau_s: np.ndarray) -> list[float]:
    """Averaging-time band where the fitted bias-instability term holds >= 25 % of the AVAR
    (union over sensors and axes), widened to include the simulator's default (10, 10^4) s."""
    lo, hi = 10.0, 1.0e4
    i = TERMS.index("bias_instability")
    for t in terms:
        parts = avar_design(tau_s)[None, :, i] * t.bias_instability[:, None] ** 2
        total = t.avar(tau_s)
        dom = parts >= 0.25 * total
        if dom.any():
            ts = np.broadcast_to(tau_s, dom.shape)[dom]
            lo, hi = min(lo, float(ts.min())), max(hi, float(ts.max()))
    return [lo, max(hi, 2.0 * lo)]


def _unresolved(terms: NoiseTerms, units: dict, sensor: str) -> list[str]:
    out = []
    for i, (_, (key, _)) in enumerate(units.items()):
        for j, ax in enumerate(AXES):
            if not terms.resolved[j, i]:
                out.append(f"{key}[{ax}]")
    return out


def fit_imu_noise(allan: ImuAllan, *, method: Literal["nnls", "slope"] = "nnls") -> dict:
    """Noise terms of an IMU in human units, per axis (lists of 3, x, y, z), from OADEV curves.

    Keys: ``arw_deg_per_sqrt_h``, ``gyro_bias_instability_deg_per_h``,
    ``gyro_rrw_deg_per_h_per_sqrt_h``, ``gyro_quantization_arcsec``,
    ``gyro_rate_ramp_deg_per_h_per_h``, ``vrw_ug_per_sqrt_hz``, ``accel_bias_instability_ug``,
    ``accel_rrw_ug_per_sqrt_s``, ``accel_quantization_m_per_s``, ``accel_rate_ramp_ug_per_s``,
    plus ``bias_instability_tau_range_s`` ([lo, hi] s, where the fitted floor matters; read by
    ``ImuErrorModel.from_allan_fit``), ``method`` and ``unresolved`` (terms the slope method could
    not identify).  Quantisation is reported as the increment quantum q = sqrt(12) Q (arcsec, m/s),
    the simulator's convention.
    """
    if allan.kind not in ("oadev", "adev"):
        raise ConfigError(
            f"the noise-term relations hold for the Allan variance; got a {allan.kind} curve "
            f"(compute kind='oadev' for the fit)"
        )
    gt = fit_noise_terms(allan.tau_s, allan.gyro.dev, method=method, edf=allan.gyro.edf)
    at = fit_noise_terms(allan.tau_s, allan.accel.dev, method=method, edf=allan.accel.edf)
    out: dict[str, Any] = {}
    out.update(_human(gt, GYRO_TERM_UNITS))
    out.update(_human(at, ACCEL_TERM_UNITS))
    out["bias_instability_tau_range_s"] = _bi_tau_range((gt, at), allan.tau_s)
    out["method"] = method
    out["unresolved"] = _unresolved(gt, GYRO_TERM_UNITS, "gyro") + _unresolved(
        at, ACCEL_TERM_UNITS, "accel"
    )
    return out


def noise_terms_from_fit(fit: dict, sensor: Literal["gyro", "accel"]) -> NoiseTerms:
    """The SI :class:`NoiseTerms` (3 axes) of a human-unit fit dict (inverse of the conversion)."""
    units = GYRO_TERM_UNITS if sensor == "gyro" else ACCEL_TERM_UNITS
    vals = {
        t: np.broadcast_to(np.asarray(fit.get(key, 0.0), dtype=np.float64), (3,))
        * unit
        / (QUANTUM_PER_Q if t == "quantization" else 1.0)
        for t, (key, unit) in units.items()
    }
    return NoiseTerms(**vals, resolved=np.ones((3, len(TERMS)), dtype=bool), method=str(fit.get("method", "")))


def noise_for_kf(fit: dict, *, per_axis: bool = False) -> dict:
    """The Kalman filter's noise densities from an Allan fit, in human units.

    ``fit``: the ``fit`` dict of :func:`fit_imu_noise` (or the whole ``kfjax allan`` JSON, which
    holds it under ``"fit"``).  Returns ``arw_deg_per_sqrt_h`` and ``vrw_ug_per_sqrt_hz`` (the
    white-noise densities of the process noise Q), ``gyro_rrw_deg_per_h_per_sqrt_h`` and
    ``accel_rrw_ug_per_sqrt_s`` (bias random-walk densities, for bias states modelled as random
    walks), ``gyro_bias_instability_deg_per_h`` and ``accel_bias_instability_ug``.  With
    ``per_axis=False`` (default) each is one number, the RMS over the three axes (an isotropic Q
    with the mean variance); with ``per_axis=True`` lists of 3.
    """
    if "fit" in fit and isinstance(fit["fit"], dict):
        fit = fit["fit"]
    keys = (
        "arw_deg_per_sqrt_h",
        "vrw_ug_per_sqrt_hz",
        "gyro_rrw_deg_per_h_per_sqrt_h",
        "accel_rrw_ug_per_sqrt_s",
        "gyro_bias_instability_deg_per_h",
        "accel_bias_instability_ug",
    )
    out = {}
    for k in keys:
        if k not in fit:
            raise ConfigError(f"Allan fit lacks {k!r}; produce it with `kfjax allan DATA --json FIT.json`")
        v = np.asarray(fit[k], dtype=np.float64).reshape(-1)
        if v.size != 3 or not np.all(np.isfinite(v)) or np.any(v < 0):
            raise ConfigError(f"Allan fit {k!r} must be 3 finite non-negative numbers, got {fit[k]}")
        out[k] = v.tolist() if per_axis else float(np.sqrt(np.mean(v**2)))
    return out


@dataclasses.dataclass(frozen=True)
class AllanReport:
    """The result of :func:`analyse_log`: the curves shown (``allan``, of ``kind``), the OADEV
    curves the fit reads (``oadev``, the same object when kind is oadev), the reported ``fit``
    (NNLS) and the slope-rule cross-check ``fit_slope`` (human-unit dicts)."""

    allan: ImuAllan
    oadev: ImuAllan
    fit: dict
    fit_slope: dict

    def to_json(self) -> dict:
        """The ``kfjax allan --json`` layout (see :mod:`kfjax._commands.allan`)."""
        a = self.allan
        g, ac = a.gyro_deg_per_h, a.accel_ug
        return {
            "source": a.source,
            "kind": a.kind,
            "axes": list(AXES),
            "rate_hz": a.gyro.rate_hz,
            "n_samples": a.gyro.n_samples,
            "duration_s": a.duration_s,
            "ci": a.gyro.ci,
            "tau_s": a.tau_s.tolist(),
            "gyro_adev_deg_per_h": g.dev.tolist(),
            "gyro_adev_lo_deg_per_h": g.dev_lo.tolist(),
            "gyro_adev_hi_deg_per_h": g.dev_hi.tolist(),
            "accel_adev_ug": ac.dev.tolist(),
            "accel_adev_lo_ug": ac.dev_lo.tolist(),
            "accel_adev_hi_ug": ac.dev_hi.tolist(),
            "edf_gyro": a.gyro.edf.tolist(),
            "edf_accel": a.accel.edf.tolist(),
            "fit": self.fit,
            "fit_slope": self.fit_slope,
        }


def analyse_log(
    log: ImuLog,
    *,
    kind: str = "oadev",
    per_decade: float = DEFAULT_PER_DECADE,
    max_tau_s: float | None = None,
    ci: float = ONE_SIGMA_CI,
) -> AllanReport:
    """Allan curves of ``kind`` for display, and the noise fit (read from OADEV) of an IMU log."""
    check_kind(kind)
    oad = imu_allan(log, kind="oadev", per_decade=per_decade, max_tau_s=max_tau_s, ci=ci)
    if kind == "oadev":
        shown = oad
    else:
        shown = imu_allan(log, kind=kind, taus=oad.tau_s, ci=ci)
    return AllanReport(shown, oad, fit_imu_noise(oad, method="nnls"), fit_imu_noise(oad, method="slope"))


def format_fit_table(fit: dict) -> str:
    """A plain-text table of a human-unit fit (rows: terms; columns: x, y, z)."""
    rows = [f"{'term':38s} {'x':>11s} {'y':>11s} {'z':>11s}"]
    for key in FIT_KEYS:
        if key in fit:
            rows.append(f"{key:38s} " + " ".join(f"{v:11.4g}" for v in fit[key]))
    return "\n".join(rows)


_TERM_LABELS = {
    "quantization": "Q",
    "white": "N",
    "bias_instability": "B",
    "rrw": "K",
    "ramp": "R",
}


def plot_allan(report: AllanReport, *, title: str | None = None, show_fit: bool = True):
    """Log-log deviation per axis, gyro (deg/h) and accelerometer (micro-g) panels, with the
    confidence bands and the fitted noise terms as slope lines (the paper's Figure 3).
    Returns the matplotlib Figure."""
    import matplotlib.pyplot as plt

    a = report.allan
    tau = a.tau_s
    fig, axes = plt.subplots(1, 2, figsize=(12, 4.8))
    colors = ("tab:red", "tab:green", "tab:blue")
    panels = (
        ("gyro", a.gyro_deg_per_h, "deg/h", GYRO_TERM_UNITS, DEG_PER_H),
        ("accel", a.accel_ug, "micro-g", ACCEL_TERM_UNITS, UG),
    )
    for ax, (sensor, curve, unit, units, scale) in zip(axes, panels):
        for j, axis in enumerate(AXES):
            ax.loglog(tau, curve.dev[j], color=colors[j], lw=1.6, label=f"{sensor} {axis}")
            ax.fill_between(tau, curve.dev_lo[j], curve.dev_hi[j], color=colors[j], alpha=0.18, lw=0)
        if show_fit:
            terms = noise_terms_from_fit(report.fit, sensor)
            lo = float(np.nanmin(curve.dev)) / 3.0
            hi = float(np.nanmax(curve.dev)) * 3.0
            for t in TERMS:
                key, u = units[t]
                vals = np.asarray(report.fit[key])
                if not np.any(vals > 0):
                    continue
                line = terms.term_dev(t, tau) / scale
                mean_line = np.sqrt(np.mean(line**2, axis=0))
                ok = (mean_line >= lo) & (mean_line <= hi)
                if not ok.any():
                    continue
                val = float(np.sqrt(np.mean(vals**2)))
                ax.loglog(
                    tau[ok], mean_line[ok], "k--", lw=0.9,
                    label=f"{_TERM_LABELS[t]} ({t}) {val:.3g} {_pretty_unit(key)}",
                )
            model = np.sqrt(np.mean(terms.avar(tau), axis=0)) / scale
            ax.loglog(tau, model, color="0.4", lw=0.8, alpha=0.8, label="fitted model (rms of axes)")
        ax.set_xlabel("averaging time tau (s)")
        ax.set_ylabel(f"{a.kind.upper()} ({unit})")
        ax.set_title(f"{'Gyroscope' if sensor == 'gyro' else 'Accelerometer'} {a.kind}")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=7, loc="best")
    fig.suptitle(title or f"Allan analysis: {a.source}", fontsize=10)
    fig.tight_layout()
    return fig


def _pretty_unit(key: str) -> str:
    for suffix, txt in (
        ("_deg_per_sqrt_h", "deg/sqrt(h)"),
        ("_deg_per_h_per_sqrt_h", "deg/h/sqrt(h)"),
        ("_deg_per_h_per_h", "deg/h/h"),
        ("_deg_per_h", "deg/h"),
        ("_arcsec", "arcsec"),
        ("_ug_per_sqrt_hz", "ug/sqrt(Hz)"),
        ("_ug_per_sqrt_s", "ug/sqrt(s)"),
        ("_ug_per_s", "ug/s"),
        ("_ug", "ug"),
        ("_m_per_s", "m/s"),
    ):
        if key.endswith(suffix):
            return txt
    return ""
