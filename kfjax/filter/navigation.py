"""Navigating a whole :class:`~kfjax.ImuLog`: initial state, bias compensation, error summary.

This is the layer between the strapdown kernel (:mod:`kfjax.nav.strapdown`) and the commands: it
chooses the initial attitude (``"truth"`` from a simulated log's metadata, ``"coarse"`` from an
analytic alignment over the first static window, or a given ``C_bn``), applies a bias compensation
and summarises the horizontal position error against the known static site.
"""

from __future__ import annotations

import dataclasses
import json
import math
from pathlib import Path

import jax.numpy as jnp
import numpy as np

from kfjax.core.errors import ConfigError, FormatError
from kfjax.core.sensor_errors import MISALIGNMENT_NAMES, compensate, error_matrix
from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.kalman import BIAS_NAMES
from kfjax.io.data import ImuLog
from kfjax.nav.strapdown import NavHistory, StrapdownConfig, navigate_jit, static_state

INIT_CHOICES = ("truth", "coarse", "fine")

#: The scale-factor and misalignment keys of a result file (:mod:`kfjax.core.sensor_errors`): key,
#: number of values, its sigma key, its resolved-flag key, the component names (as the
#: systematic-calibration filter's state names).
SENSOR_ERROR_KEYS = tuple(
    (key, n, sigma_key, flag_key, tuple(f"{triad}_{part}_{c}" for c in comps))
    for key, n, sigma_key, flag_key, triad, part, comps in (
        ("gyro_scale_ppm", 3, "gyro_scale_sigma_ppm", "observable_gyro_scale", "gyro", "scale",
         "xyz"),
        ("accel_scale_ppm", 3, "accel_scale_sigma_ppm", "observable_accel_scale", "accel",
         "scale", "xyz"),
        ("gyro_misalignment_arcsec", 6, "gyro_misalignment_sigma_arcsec",
         "observable_gyro_misalignment", "gyro", "mis", MISALIGNMENT_NAMES),
        ("accel_misalignment_arcsec", 6, "accel_misalignment_sigma_arcsec",
         "observable_accel_misalignment", "accel", "mis", MISALIGNMENT_NAMES),
    ))


@dataclasses.dataclass(frozen=True)
class BiasCompensation:
    """Gyro bias (deg/h) and accelerometer bias (micro-g) in body axes, subtracted from the IMU;
    optionally the scale factors (ppm) and misalignments (arcsec) of :mod:`kfjax.core.sensor_errors`
    (``y = (I + K) x + b``, ``K = diag(s) + M``, the six misalignments in the order xy, xz, yx, yz,
    zx, zy), inverted exactly: ``x = (I + K)^{-1} (y - b dt)`` on the increments.  With the four
    at zero (the default, and every result file without them) the compensation is the bias
    subtraction alone, bit for bit as before they existed."""

    gyro_bias_deg_per_h: tuple[float, float, float] = (0.0, 0.0, 0.0)
    accel_bias_ug: tuple[float, float, float] = (0.0, 0.0, 0.0)
    #: components of the result file not applied (set to 0), with the reason, e.g.
    #: ``("nab_z: not separable",)``
    withheld: tuple[str, ...] = ()
    #: the 1-sigma of each applied component (deg/h x3, micro-g x3) from the result file, None
    #: where unknown (a withheld component, a result without sigma): a fine alignment of the
    #: compensated data holds the biases at these
    sigma: tuple | None = None
    #: scale factors (ppm, x y z) and misalignments (arcsec, xy xz yx yz zx zy) applied; 0 where
    #: absent or withheld
    gyro_scale_ppm: tuple = (0.0, 0.0, 0.0)
    accel_scale_ppm: tuple = (0.0, 0.0, 0.0)
    gyro_misalignment_arcsec: tuple = (0.0,) * 6
    accel_misalignment_arcsec: tuple = (0.0,) * 6
    #: their 1-sigma from the result file (ppm, arcsec; None where unknown or withheld), keyed as
    #: in the file (``gyro_scale_sigma_ppm`` ...); empty when the file has none
    sensor_error_sigma: dict = dataclasses.field(default_factory=dict, hash=False)
    #: the white noise of the calibration that produced the compensation, ``(ARW deg/sqrt(h),
    #: VRW micro-g/sqrt(Hz))`` (the result file's ``noise.arw_deg_per_sqrt_h`` and
    #: ``noise.vrw_ug_per_sqrt_hz``), None when unknown: a fine alignment of the compensated data
    #: (the same IMU) uses it (:func:`kfjax.filter.align.navigation_align_noise`)
    white_noise: tuple | None = None
    #: components of an optimiser result that it leaves uninformed and that take the calibration
    #: KF's own estimate instead (the result's ``kf_estimate``, where the KF resolves them)
    from_kf: tuple[str, ...] = ()

    @property
    def gyro_error_matrix(self) -> np.ndarray:
        """The gyro triad's ``K`` (3, 3), dimensionless."""
        return error_matrix(self.gyro_scale_ppm, self.gyro_misalignment_arcsec)

    @property
    def accel_error_matrix(self) -> np.ndarray:
        """The accelerometer triad's ``K`` (3, 3), dimensionless."""
        return error_matrix(self.accel_scale_ppm, self.accel_misalignment_arcsec)

    @property
    def has_scale_or_misalignment(self) -> bool:
        """Whether any scale factor or misalignment is applied (non-zero)."""
        return bool(np.any(self.gyro_error_matrix) or np.any(self.accel_error_matrix))

    def compensated_increments(self, log: ImuLog):
        """``(dtheta, dv, gyro_bias, accel_bias)`` for the navigation of ``log``: without scale
        factors and misalignments, the log's increments and :meth:`si` (the navigation subtracts
        ``b dt``, as always); with them, the increments compensated here,
        ``(I + K)^{-1} (y - b dt)`` per triad, and zero biases (already removed)."""
        dth, dv = log.increments()
        if not self.has_scale_or_misalignment:
            bg, ba = self.si()
            return dth, dv, bg, ba
        bg, ba = self.si()
        dth = compensate(dth, self.gyro_error_matrix, bg, log.dt_s)
        dv = compensate(dv, self.accel_error_matrix, ba, log.dt_s)
        return dth, dv, np.zeros(3), np.zeros(3)

    def sigma_si(self, default_sigma_si):
        """The biases' 1-sigma (6,) SI: :attr:`sigma` where known (finite), ``default_sigma_si``
        (6,) elsewhere (an untrusted KF run reports no sigma: infinite in the library)."""
        out = np.asarray(default_sigma_si, np.float64).copy()
        if self.sigma is not None:
            scale = np.array([DEG_PER_H] * 3 + [UG] * 3)
            for i, v in enumerate(self.sigma):
                if v is not None and np.isfinite(float(v)):
                    out[i] = float(v) * scale[i]
        return out

    def si(self):
        """``(gyro rad/s, accel m/s^2)`` as float64 arrays."""
        return (np.asarray(self.gyro_bias_deg_per_h, float) * DEG_PER_H,
                np.asarray(self.accel_bias_ug, float) * UG)

    @classmethod
    def from_json_file(cls, path, *, apply_all: bool = False) -> BiasCompensation:
        """Read the calibration result JSON (``kfjax calibrate --json``): keys
        ``gyro_bias_deg_per_h`` and ``accel_bias_ug`` (3 numbers each).

        Unless ``apply_all``, the components the result itself marks as not determined are
        applied as 0 and listed in ``withheld``: ``separable_gyro``/``separable_accel`` false (the
        analytic method), ``observable_gyro``/``observable_accel`` false (the KF: posterior sigma
        above 0.25 of the prior, :data:`kfjax.filter.two_position.RESOLVED_SIGMA_RATIO`), and
        every component of a KF run whose ``consistency`` verdict is ``diverged``, and the
        components an optimiser result lists in ``uninformed`` (names eps_x ... nab_z: directions
        its objective F does not inform, :mod:`kfjax.optimise.uncertainty`), unless the result
        carries the calibration KF's own estimate (``kf_estimate``, written by the optimisers
        through the KF) and the KF resolves the component: then that estimate and its sigma are
        applied instead, listed in :attr:`from_kf`.  The result's
        1-sigma (``gyro_bias_sigma_deg_per_h``, ``accel_bias_sigma_ug``) of the applied
        components is kept as :attr:`sigma`, the calibration's white noise (``noise`` with
        ``arw_deg_per_sqrt_h`` and ``vrw_ug_per_sqrt_hz``, as ``kfjax calibrate --json`` writes
        it) as :attr:`white_noise`.

        Scale factors and misalignments (a systematic calibration's result), when present:
        ``gyro_scale_ppm``, ``accel_scale_ppm`` (3 numbers), ``gyro_misalignment_arcsec``,
        ``accel_misalignment_arcsec`` (6 numbers, order xy, xz, yx, yz, zx, zy), each with its
        sigma (``gyro_scale_sigma_ppm`` ... ``accel_misalignment_sigma_arcsec``) and resolved flags
        (``observable_gyro_scale``, ``observable_accel_scale``, ``observable_gyro_misalignment``,
        ``observable_accel_misalignment``), withheld by the same rules as the biases (a flag
        false, a diverged run, a name in ``uninformed`` such as ``accel_mis_yx``) and where the
        value is null; the components are named ``gyro_scale_x`` ... ``accel_mis_zy``.  A file
        without these keys reads as before (no scale or misalignment compensation)."""
        path = Path(path)
        try:
            data = json.loads(path.read_text())
        except FileNotFoundError:
            raise ConfigError(f"{path}: biases file not found") from None
        except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
            raise FormatError(f"{path}: not a readable JSON calibration result ({exc})") from None
        return cls._from_mapping(data, path, apply_all)

    @classmethod
    def from_estimate(cls, estimate, *, apply_all: bool = False) -> BiasCompensation:
        """The compensation of a calibration result in Python (a
        :class:`kfjax.filter.two_position.BiasEstimate`, or the dict its ``to_dict()`` and
        ``kfjax calibrate --json`` write), by the rules of :meth:`from_json_file`: unresolved
        components withheld unless ``apply_all``, the sigma and the white noise kept."""
        data = estimate.to_dict() if hasattr(estimate, "to_dict") else estimate
        return cls._from_mapping(data, f"{getattr(estimate, 'method', 'calibration')} result",
                                 apply_all)

    @classmethod
    def _from_mapping(cls, data, path, apply_all: bool) -> BiasCompensation:
        vals = {}
        for key in ("gyro_bias_deg_per_h", "accel_bias_ug"):
            v = data.get(key) if isinstance(data, dict) else None
            ok = isinstance(v, list) and len(v) == 3
            if not ok or not all(isinstance(a, (int, float)) and math.isfinite(a) for a in v):
                raise FormatError(
                    f"{path}: key {key!r} must be a list of 3 finite numbers (as written by "
                    "'kfjax calibrate --json')"
                )
            vals[key] = tuple(float(a) for a in v)
        if not isinstance(data, dict):
            return cls(**vals)
        sensor = _read_sensor_errors(path, data, apply_all) if isinstance(data, dict) else {}
        if apply_all:
            data = {k: v for k, v in data.items()
                    if k not in ("separable_gyro", "separable_accel", "observable_gyro",
                                 "observable_accel", "consistency", "uninformed")}
        names = BIAS_NAMES
        keep = np.ones(6, bool)
        why = [""] * 6
        for mask_key, reason, sl in (("separable_gyro", "not separable", slice(0, 3)),
                                     ("separable_accel", "not separable", slice(3, 6)),
                                     ("observable_gyro", "not resolved", slice(0, 3)),
                                     ("observable_accel", "not resolved", slice(3, 6))):
            m = data.get(mask_key)
            if isinstance(m, list) and len(m) == 3:
                for i, ok in zip(range(6)[sl], m):
                    if ok is False:
                        keep[i] = False
                        why[i] = why[i] or reason
        uninformed = data.get("uninformed")
        if isinstance(uninformed, list):
            for name in uninformed:
                if name in names:
                    i = names.index(name)
                    keep[i] = False
                    why[i] = why[i] or "not informed by the optimiser's F"
        verdict = (data.get("consistency") or {}).get("verdict") \
            if isinstance(data.get("consistency"), dict) else None
        if verdict == "diverged":
            for i in range(6):
                keep[i] = False
                why[i] = why[i] or "the filter diverged"
        x = np.concatenate([vals["gyro_bias_deg_per_h"], vals["accel_bias_ug"]])
        x = np.where(keep, x, 0.0)
        sig = _read_sigma(data)
        sig = [s if keep[i] else None for i, s in enumerate(sig)]
        # an optimiser result's uninformed components: the calibration KF's own estimate where it
        # resolves them (the result's kf_estimate), else withheld
        kf = _read_kf_estimate(data)
        from_kf = []
        if kf is not None and verdict != "diverged":
            kx, ks, kres = kf
            for i in range(6):
                if not keep[i] and why[i] == "not informed by the optimiser's F" and kres[i]:
                    x[i], sig[i], keep[i] = kx[i], ks[i], True
                    from_kf.append(names[i])
        withheld = tuple(f"{names[i]}: {why[i]}" for i in range(6) if not keep[i])
        withheld = withheld + sensor.pop("withheld", ())
        return cls(tuple(float(v) for v in x[:3]), tuple(float(v) for v in x[3:]), withheld,
                   tuple(sig) if any(s is not None for s in sig) else None, **sensor,
                   white_noise=_read_white_noise(data), from_kf=tuple(from_kf))


def _read_sigma(data: dict) -> list:
    """The result's 1-sigma of the six biases (deg/h x3, micro-g x3), None where absent."""
    sig = []
    for key in ("gyro_bias_sigma_deg_per_h", "accel_bias_sigma_ug"):
        v = data.get(key)
        v = v if isinstance(v, list) and len(v) == 3 else [None] * 3
        sig += [float(a) if isinstance(a, (int, float)) and math.isfinite(a) and a > 0
                else None for a in v]
    return sig


def _read_kf_estimate(data: dict):
    """An optimiser result's ``kf_estimate`` (the calibration KF's own estimate, sigma and
    resolved flags) as ``(values (6,), sigma (6,), resolved (6,))``; None when absent or
    malformed (then nothing falls back on it)."""
    kf = data.get("kf_estimate")
    if not isinstance(kf, dict):
        return None
    vals = []
    for key in ("gyro_bias_deg_per_h", "accel_bias_ug"):
        v = kf.get(key)
        if not (isinstance(v, list) and len(v) == 3):
            return None
        vals += [float(a) if isinstance(a, (int, float)) and math.isfinite(a) else None
                 for a in v]
    res = kf.get("resolved")
    if not (isinstance(res, list) and len(res) == 6):
        return None
    sig = _read_sigma(kf)
    ok = [r is True and v is not None and s is not None for r, v, s in zip(res, vals, sig)]
    return vals, sig, ok


def _read_white_noise(data: dict) -> tuple | None:
    """``(ARW deg/sqrt(h), VRW micro-g/sqrt(Hz))`` from a result file's ``noise`` section; None
    unless both are finite positive numbers."""
    noise = data.get("noise")
    if not isinstance(noise, dict):
        return None
    vals = [noise.get(k) for k in ("arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz")]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0
           for v in vals):
        return tuple(float(v) for v in vals)
    return None


def _read_sensor_errors(path, data: dict, apply_all: bool) -> dict:
    """The scale-factor and misalignment fields of :class:`BiasCompensation` from a result file
    (see :meth:`BiasCompensation.from_json_file`): ``{field: tuple, "sensor_error_sigma": dict,
    "withheld": tuple}``; {} when the file has none of the keys."""
    if not any(key in data for key, *_ in SENSOR_ERROR_KEYS):
        return {}
    diverged = (not apply_all and isinstance(data.get("consistency"), dict)
                and data["consistency"].get("verdict") == "diverged")
    uninformed = data.get("uninformed") if not apply_all else None
    uninformed = set(uninformed) if isinstance(uninformed, list) else set()
    out: dict = {}
    sigmas: dict = {}
    withheld: list[str] = []
    for key, n, sigma_key, flag_key, names in SENSOR_ERROR_KEYS:
        v = data.get(key)
        if v is None:
            continue
        if not (isinstance(v, list) and len(v) == n and all(
                a is None or (isinstance(a, (int, float)) and not isinstance(a, bool)) for a in v)):
            raise FormatError(f"{path}: key {key!r} must be a list of {n} numbers (null where "
                              "not estimated), as written by 'kfjax calibrate --json'")
        flags = data.get(flag_key) if not apply_all else None
        flags = flags if isinstance(flags, list) and len(flags) == n else [None] * n
        s = data.get(sigma_key)
        s = s if isinstance(s, list) and len(s) == n else [None] * n
        vals, sig = [], []
        for i, a in enumerate(v):
            why = ("no value" if a is None or not math.isfinite(float(a)) else
                   "not resolved" if flags[i] is False else
                   "not informed by the optimiser's F" if names[i] in uninformed else
                   "the filter diverged" if diverged else "")
            if why:
                withheld.append(f"{names[i]}: {why}")
                vals.append(0.0)
                sig.append(None)
                continue
            vals.append(float(a))
            si = s[i]
            sig.append(float(si) if isinstance(si, (int, float)) and not isinstance(si, bool)
                       and math.isfinite(si) and si > 0 else None)
        out[key] = tuple(vals)
        sigmas[sigma_key] = tuple(sig)
    out["sensor_error_sigma"] = sigmas
    out["withheld"] = tuple(withheld)
    return out


def initial_C_bn(log: ImuLog, init: str, *, window_s: float | None = None):
    """Initial attitude ``C_bn`` for navigating ``log``: ``"truth"`` (the simulator's true initial
    attitude; a :class:`ConfigError` if the log has none), ``"coarse"`` (analytic alignment) or
    ``"fine"`` (the KF with the biases held) over the first static segment or ``window_s``.
    See :func:`kfjax.filter.align.initial_attitude`."""
    from kfjax.filter.align import initial_attitude

    if init not in INIT_CHOICES:
        raise ConfigError(f"unknown initialisation {init!r}; choose one of {', '.join(INIT_CHOICES)}")
    return jnp.asarray(initial_attitude(log, init, window_s=window_s), jnp.float64)


@dataclasses.dataclass(frozen=True)
class NavigationSummary:
    """Horizontal error of a static navigation (m), against the known site."""

    horizontal_rmse_m: float
    horizontal_max_m: float
    final_position_error_m: tuple[float, float]
    max_velocity_error_m_per_s: float
    duration_s: float
    nav_rate_hz: float
    nav_start_s: float = 0.0

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)


#: Default alignment window (s) for ``init="coarse"|"fine"``: long enough for a gyrocompass
#: heading on a navigation-grade IMU, short enough that a quasi-static vehicle has not re-settled.
DEFAULT_ALIGN_WINDOW_S = 300.0


def navigate_log(
    log: ImuLog,
    *,
    init: str | None = None,
    C_bn0=None,
    biases: BiasCompensation | None = None,
    config: StrapdownConfig = StrapdownConfig(),
    align_window_s: float = DEFAULT_ALIGN_WINDOW_S,
    kf_rate_hz: float | None = 10.0,
) -> tuple[NavHistory, NavigationSummary]:
    """Pure-inertial navigation over a static ``log`` from rest at its site.

    ``init=None`` is truth for a simulated log, else fine (:func:`kfjax.filter.align.default_init`).
    ``init="truth"`` (or a given ``C_bn0``) navigates from the first sample.  ``"coarse"`` and
    ``"fine"`` first align over ``align_window_s`` seconds at the start of the log (at most the
    first static segment) and navigate from the *end* of that window: on a real, quasi-static
    vehicle the attitude settles by milliradians over half an hour, so an attitude averaged over a
    long window is not the attitude at the start (measured on the PSINS laser-gyro log: fine
    alignment over the first 300 s gives 2.4 km after 25 min, the whole-log window tens of km).
    The alignment is F's (:func:`kfjax.filter.align.window_attitude`: the window's samples
    compensated by ``biases``, the fine KF at ``kf_rate_hz`` with the calibration result's white
    noise, ``biases.white_noise``, else the filter's default noise, and the biases held at their
    1-sigma from the result file, ``biases.sigma``, else the default prior),
    so `kfjax navigate` and F start from the same attitude for the same log, init and window.

    Returns the per-update history (times from the navigation start) and its error summary
    (horizontal position error against the start, velocity error against zero), whose
    ``nav_start_s`` says where navigation began.
    """
    from kfjax.filter.align import default_init

    init = default_init(log) if init is None else init
    start_s = 0.0
    k = 0  # first sample navigated
    compensated = (biases or BiasCompensation()).compensated_increments(log)
    if C_bn0 is not None:
        C0 = jnp.asarray(C_bn0, jnp.float64)
    elif init == "truth":
        C0 = initial_C_bn(log, init)
    else:
        C0, k = _window_alignment(log, init, biases, align_window_s, kf_rate_hz,
                                  compensated=compensated)
        start_s = k * log.dt_s
    dth, dv, bg, ba = compensated
    prev = None if k == 0 else (jnp.asarray(dth[k - 1]), jnp.asarray(dv[k - 1]))
    dth, dv = dth[k:], dv[k:]
    if dth.shape[0] < max(2, config.decimation):
        raise ConfigError(f"{log.source}: {dth.shape[0]} samples are too few to navigate"
                          + (f" after the {start_s:g} s alignment window" if start_s else ""))
    s0 = static_state(C0, log.latitude_rad, log.longitude_rad, log.height_m)
    _, hist = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), log.dt_s, s0,
                           jnp.asarray(bg), jnp.asarray(ba), config, prev)
    return hist, summarise(hist, log.dt_s * config.decimation, start_s)


def _window_alignment(log, init, biases, align_window_s, kf_rate_hz, measurements=None,
                      compensated=None):
    """``(C_bn, k)``: the attitude at the end of the alignment window and the number of samples
    it holds (navigation starts at sample ``k``), exactly as F computes them; ``measurements``,
    the fine alignment's (None: :data:`kfjax.filter.align.FINE_MEASUREMENTS`, as F;
    ``benchmarks/bench_alignment.py`` compares the velocity-only one); ``compensated``, the log's
    ``biases.compensated_increments(log)`` when the caller has them already."""
    from kfjax.core.errors import DataError
    from kfjax.filter.align import (
        FINE_MEASUREMENTS,
        alignment_samples,
        navigation_align_noise,
        window_attitude_jit,
    )
    from kfjax.filter.cal_data import kf_decimation_for

    if init not in INIT_CHOICES:
        raise ConfigError(f"unknown initialisation {init!r}; choose one of {', '.join(INIT_CHOICES)}")
    d_fine = kf_decimation_for(log.rate_hz, kf_rate_hz)
    k = alignment_samples(log, align_window_s, d_fine)
    if k < 10 * d_fine:
        raise DataError(f"{log.source}: too short to align: the {float(align_window_s):g} s "
                        f"alignment window holds {k} samples (need >= {10 * d_fine})")
    biases = biases or BiasCompensation()
    if compensated is None:
        compensated = biases.compensated_increments(log)
    dth, dv, bg, ba = compensated
    noise = navigation_align_noise(log, kf_rate_hz, biases.white_noise)
    sig = None
    if init == "fine":
        prior = np.concatenate([np.asarray(noise.gyro_bias0_sigma_rad_per_s),
                                np.asarray(noise.accel_bias0_sigma_m_per_s2)])
        sig = jnp.asarray(biases.sigma_si(prior))
    from kfjax.filter.kalman import KalmanConfig

    measurements = FINE_MEASUREMENTS if measurements is None else measurements
    C = window_attitude_jit(init, jnp.asarray(dth[:k]), jnp.asarray(dv[:k]),
                            jnp.asarray(log.dt_s, jnp.float64),
                            jnp.asarray(log.latitude_rad, jnp.float64),
                            jnp.asarray(log.longitude_rad, jnp.float64),
                            jnp.asarray(log.height_m, jnp.float64), k,
                            KalmanConfig(kf_decimation=d_fine, estimate_biases=False,
                                         measurements=measurements),
                            noise, jnp.asarray(bg), jnp.asarray(ba), sig)
    return C, k


def summarise(hist: NavHistory, nav_dt_s: float, nav_start_s: float = 0.0) -> NavigationSummary:
    pos = np.asarray(hist.pos_en_m)
    vel = np.asarray(hist.vel_enu_m_per_s)
    horiz = np.linalg.norm(pos, axis=1)
    return NavigationSummary(
        horizontal_rmse_m=float(np.sqrt(np.mean(horiz**2))),
        horizontal_max_m=float(np.max(horiz)),
        final_position_error_m=(float(pos[-1, 0]), float(pos[-1, 1])),
        max_velocity_error_m_per_s=float(np.max(np.linalg.norm(vel, axis=1))),
        duration_s=float(np.asarray(hist.t_s)[-1]),
        nav_rate_hz=1.0 / nav_dt_s,
        nav_start_s=nav_start_s,
    )


def series_at(hist: NavHistory, max_spacing_s: float = 1.0) -> dict:
    """The position error series decimated to at most ``max_spacing_s`` between points."""
    t = np.asarray(hist.t_s)
    dt = t[1] - t[0] if t.size > 1 else 1.0
    step = max(1, int(math.floor(max_spacing_s / dt + 1e-9)))
    idx = np.arange(step - 1, t.size, step)
    if idx.size == 0 or idx[-1] != t.size - 1:
        idx = np.append(idx, t.size - 1)
    pos = np.asarray(hist.pos_en_m)
    return {"t_s": t[idx].tolist(), "east_m": pos[idx, 0].tolist(),
            "north_m": pos[idx, 1].tolist()}


def plot_navigation(hists: dict[str, NavHistory], title: str):
    """Figure: east/north error vs time, the ground track, and speed, one line per history."""
    from kfjax.core.plotting import pyplot

    plt = pyplot()
    fig, axes = plt.subplots(1, 3, figsize=(15, 4.2))
    for label, h in hists.items():
        t_min = np.asarray(h.t_s) / 60
        pos = np.asarray(h.pos_en_m)
        vel = np.asarray(h.vel_enu_m_per_s)
        step = max(1, t_min.size // 4000)
        axes[0].plot(t_min[::step], np.linalg.norm(pos, axis=1)[::step], label=label)
        axes[1].plot(pos[::step, 0], pos[::step, 1], label=label)
        axes[2].plot(t_min[::step], np.linalg.norm(vel[:, :2], axis=1)[::step], label=label)
    axes[0].set(xlabel="time (min)", ylabel="horizontal position error (m)")
    axes[1].set(xlabel="east error (m)", ylabel="north error (m)", title="ground track")
    axes[1].set_aspect("equal", adjustable="datalim")
    axes[2].set(xlabel="time (min)", ylabel="horizontal speed error (m/s)")
    for ax in axes:
        ax.grid(True, alpha=0.3)
    axes[0].legend()
    fig.suptitle(title)
    fig.tight_layout()
    return fig
