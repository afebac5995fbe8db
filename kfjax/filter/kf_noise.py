"""The calibration filter's noise for a log: from the data's own static segments (the default),
an Allan fit, a simulated log's truth, or given numbers (shared by the library and every command).

**From the data** (:func:`white_noise_at_rate`): the samples are averaged to the KF rate (the
nearest whole decimation) over every static stretch (the logs' static segments, else the KF steps
whose mean rate stays below 0.5 deg/s, in both cases only where the static detector of ``kfjax
inspect`` finds no motion), and the smaller of the variance of the step means about a line and
their Allan variance at the KF period ``T``, pooled, gives the density ``sqrt(var T)``
(:func:`kfjax.noise.static_detect.white_noise_estimate`) -- what the filter sees at its rate,
whatever the sensor does faster (a dithered ring-laser gyro's quantisation, white at the IMU rate,
falls off at the KF rate), and blind to what is slower (sway of the base, drift).  The KF's Q is
isotropic: the RMS over the axes.

**From an Allan fit** (``--noise FIT.json``): the fit's white-noise densities ``N`` plus its
quantisation ``q`` (the increment quantum, ``q = sqrt(12) Q``) as the white noise of the same
per-step variance at the KF period ``T``: a sum of quantised increments carries the error of its
two end points, variance ``2 Q^2 = q^2 / 6``, so ``N_kf^2 = N^2 + q^2 / (6 T)``.  A fit of a
quantisation-dominated short tau (``ARW = 0``) still gives the filter the white noise it needs.
"""

from __future__ import annotations

import json
import math

import numpy as np

from kfjax.core.errors import ConfigError, KfjaxWarning
from kfjax.core.units import ARCSEC, DEG_PER_SQRT_H, UG_PER_SQRT_HZ

#: Fewest KF steps in a static stretch that enters the white-noise estimate.
MIN_NOISE_STEPS = 20
#: The data-derived noise is floored at the navigation-grade defaults (the PSINS demo's ARW 1e-4
#: deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)): a filter with Q near 0 (noise-free simulated data, a
#: stretch of constant quantised counts) stops adapting and is numerically fragile.
DATA_NOISE_FLOOR = {"arw_deg_per_sqrt_h": 1e-4, "vrw_ug_per_sqrt_hz": 1.0}
#: Zero-velocity measurement noise of F's calibration pass (``loss``, ``sweep``, the optimisers)
#: and of this module's functions when not told otherwise: 0.01 m/s at 100 Hz (PSINS), in density
#: form.  The calibration KF (``calibrate --method kf``, :func:`kfjax.calibrate_kf`,
#: :func:`kfjax.montecarlo_kf`) defaults to ``"auto"`` (:data:`ZUPT_NOISE_FRACTION`).
DEFAULT_VEL_NOISE_M_PER_S = 0.01
#: ``vel_noise_m_per_s="auto"`` (``--vel-noise auto``, the calibration KF's default): the
#: zero-velocity measurement noise as this fraction of the velocity noise that the chosen VRW puts
#: into one KF step, ``R = (ZUPT_NOISE_FRACTION VRW)^2 T`` at every KF rate
#: (:meth:`~kfjax.filter.kalman.KalmanNoise.vel_meas_var`).  A static base's velocity is zero, so
#: the tolerance only has to stay below what the filter's own noise explains (it raises the
#: innovation variance by ``f^2``, 0.25 %); PSINS' fixed 0.01 m/s at 100 Hz is tens to thousands
#: of times that and makes the filter conservative by as much.  Measured
#: (``benchmarks/bench_zupt_noise.py``: simulated navigation-grade two-position logs turning about
#: x, y and z, KF at 1, 10 and 50 Hz, both measurement sets, 10 seeds, noise from the data): mean
#: NIS 2.99-3.05, inside its pooled 95 % bounds in every case (0.001-0.08 with 0.01 m/s), every
#: run "consistent", rms z of the resolved components 0.87-1.12 (0.70-1.14 with 0.01 m/s), 100 %
#: within 3 sigma; open loop (``feedback=0``) consistent too.  Not F's default: far from the KF's
#: prior F turns non-finite with R that small (the paper's AdaGrad-FD probes x = 50 scaled units at
#: its first step: eps_x 20-50 scaled units gives F 9e4-9e6 m with 0.01 m/s and NaN with this
#: rule, on a paper-class log at 2 Hz), and F is the paper's objective.
ZUPT_NOISE_FRACTION = 0.05


def kalman_noise_for(log=None, *, fit_path=None, arw=None, vrw=None, vel_noise_m_per_s=0.01):
    """KF noise for ``log``: ARW/VRW from an Allan fit JSON (``fit_path``), else from a simulated
    log's truth (RMS over axes), else the :meth:`KalmanNoise.from_human` defaults; ``arw``
    (deg/sqrt(h)) and ``vrw`` (micro-g/sqrt(Hz)) override; the zero-velocity measurement noise is
    ``vel_noise_m_per_s`` at 100 Hz (density form) or ``"auto"`` (:func:`with_vel_noise`)."""
    from kfjax.filter.kalman import KalmanNoise

    kw = {}
    if fit_path:
        from kfjax.noise.imu_noise import noise_for_kf

        nk = noise_for_kf(_read_fit(fit_path))
        kw["arw_deg_per_sqrt_h"] = nk["arw_deg_per_sqrt_h"]
        kw["vrw_ug_per_sqrt_hz"] = nk["vrw_ug_per_sqrt_hz"]
    elif log is not None:
        kw = _truth_white_noise(log)
    if arw is not None:
        kw["arw_deg_per_sqrt_h"] = arw
    if vrw is not None:
        kw["vrw_ug_per_sqrt_hz"] = vrw
    return with_vel_noise(KalmanNoise.from_human(**kw), vel_noise_m_per_s)


def with_vel_noise(noise, vel_noise_m_per_s):
    """``noise`` (:class:`~kfjax.filter.kalman.KalmanNoise`) with its zero-velocity measurement
    noise replaced, the rest kept: ``"auto"`` is the fraction :data:`ZUPT_NOISE_FRACTION` of the
    VRW's velocity noise per KF step (``R = (f VRW)^2 T`` at every rate; needs a positive VRW), a
    number is a tolerance in m/s at 100 Hz (``R = r^2 / T``, ``r = vel_noise / sqrt(100 Hz)``).
    One noise estimate serves the calibration KF (``"auto"``) and F's calibration pass (PSINS'
    0.01 m/s) without taking the noise from the data twice."""
    import equinox as eqx

    from kfjax.filter.kalman import _f64

    if vel_noise_m_per_s == "auto":
        if not (np.isfinite(float(noise.vrw)) and float(noise.vrw) > 0):
            raise ConfigError("--vel-noise auto needs a positive VRW")
        density, fraction = 0.0, ZUPT_NOISE_FRACTION
    else:
        v = float(vel_noise_m_per_s)
        if not (np.isfinite(v) and v > 0):
            raise ConfigError(f"--vel-noise {v}: must be positive (m/s at 100 Hz)")
        density, fraction = v / math.sqrt(100.0), 0.0
    return eqx.tree_at(lambda n: (n.vel_meas_density, n.vel_meas_vrw_fraction), noise,
                       (_f64(density), _f64(fraction)))


def _static_stretches_s(log, d: int, n_kf: int):
    """``(start_s, end_s]`` of the stretches the filter treats as static: the KF steps flagged by
    :func:`kfjax.filter.cal_data.hold_flags` (the static segments of the metadata, else the steps
    whose mean rate stays below 0.5 deg/s)."""
    from kfjax.filter.cal_data import hold_flags

    hold = hold_flags(log, d, n_kf) > 0.5
    edges = np.flatnonzero(np.diff(np.concatenate([[0], hold.astype(int), [0]])))
    t = np.asarray(log.t_s, np.float64)
    return [(float(t[a * d] - log.dt_s), float(t[b * d - 1]))
            for a, b in zip(edges[::2], edges[1::2]) if b - a >= MIN_NOISE_STEPS]


def _within_detected(log, stretches, min_s: float):
    """The parts of ``stretches`` that :func:`kfjax.noise.static_detect.detect_static_segments`
    also finds static (the detector that ``kfjax inspect`` uses: a segment named static in the
    metadata may hold motion), of at least ``min_s``; ``stretches`` when the detector finds none."""
    from kfjax.noise.static_detect import detect_static_segments

    found = detect_static_segments(log)
    if not found:
        return stretches
    out = []
    for a, b in stretches:
        for d in found:
            lo, hi = max(a, d.start_s), min(b, d.end_s)
            if hi - lo >= min_s:
                out.append((lo, hi))
    return out


def white_noise_at_rate(logs, kf_rate_hz: float | None = 10.0) -> dict | None:
    """White-noise densities (per axis) that a KF at ``kf_rate_hz`` sees in the static stretches
    of ``logs`` (one log or several of one IMU; the stretches the filter holds static, of at least
    :data:`MIN_NOISE_STEPS` KF steps; the statistics are
    :func:`kfjax.noise.static_detect.white_noise_estimate`'s, pooled over the logs by sample count).
    None when no stretch qualifies.  Returns ``arw_deg_per_sqrt_h`` (3,), ``vrw_ug_per_sqrt_hz``
    (3,), ``kf_rate_hz`` (the rate used), ``n_steps`` and ``n_stretches``.  The stretches are those
    parts of the filter's static steps that the static detector also finds static, so that this
    and ``kfjax inspect``'s ``white_noise`` (the same estimator over the detected stretches) agree
    on the same data."""
    from kfjax.core.errors import DataError
    from kfjax.filter.cal_data import kf_decimation_for, rate_used_hz
    from kfjax.io.data import ImuLog
    from kfjax.noise.static_detect import white_noise_estimate

    logs = [logs] if isinstance(logs, ImuLog) else list(logs)
    d = kf_decimation_for(logs[0].rate_hz, kf_rate_hz)
    var = np.zeros((2, 3))
    n_steps = n_str = 0
    for lg in logs:
        if not (np.all(np.isfinite(lg.gyro)) and np.all(np.isfinite(lg.accel))):
            continue  # left to the filter's own non-finite report
        n_kf = lg.n_samples // d
        stretches = _static_stretches_s(lg, d, n_kf) if n_kf >= MIN_NOISE_STEPS else []
        stretches = _within_detected(lg, stretches, MIN_NOISE_STEPS * d * float(lg.dt_s))
        if not stretches:
            continue
        try:
            est = white_noise_estimate(lg, segments=stretches, rate_hz=lg.rate_hz / d,
                                       as_the_kf_integrates=True)
        except DataError:
            continue
        dens = np.array([est["arw_deg_per_sqrt_h"], est["vrw_ug_per_sqrt_hz"]])
        var += est["n_samples"] * dens**2
        n_steps += est["n_samples"]
        n_str += len(est["segments_used"])
    if n_steps == 0:
        return None
    dens = np.sqrt(var / n_steps)
    return {
        "arw_deg_per_sqrt_h": dens[0].tolist(),
        "vrw_ug_per_sqrt_hz": dens[1].tolist(),
        "kf_rate_hz": rate_used_hz(logs[0].rate_hz, d),
        "n_steps": int(n_steps),
        "n_stretches": int(n_str),
    }


def _rms(v) -> float:
    return float(np.sqrt(np.mean(np.square(np.asarray(v, np.float64)))))


def _truth_white_noise(log) -> dict:
    """ARW / VRW (RMS over the axes) of a simulated log's truth, the nonzero ones ({} without)."""
    n = log.truth.noise if log.truth is not None and log.truth.noise else {}
    return {k: _rms(n[k]) for k in ("arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz")
            if k in n and _rms(n[k]) > 0}


def _read_fit(fit_path) -> dict:
    try:
        with open(fit_path) as f:
            fit = json.load(f)
    except (OSError, ValueError) as exc:
        raise ConfigError(f"--noise {fit_path}: cannot read JSON ({exc})") from None
    if not isinstance(fit, dict):
        raise ConfigError(f"--noise {fit_path}: not an Allan fit (expected a JSON object)")
    return fit


def fit_noise_at_rate(fit: dict, kf_period_s: float) -> dict:
    """ARW/VRW (RMS over axes) the KF needs at its period from an Allan fit: white noise plus the
    quantisation of the same per-step variance, ``N_kf^2 = N^2 + q^2 / (6 T)``."""
    from kfjax.noise.imu_noise import noise_for_kf

    nk = noise_for_kf(fit)
    f = fit["fit"] if isinstance(fit.get("fit"), dict) else fit
    T = float(kf_period_s)

    def quantum(key, scale):
        v = np.asarray(f.get(key, [0.0, 0.0, 0.0]), np.float64).reshape(-1)
        return _rms(v) * scale if v.size and np.all(np.isfinite(v)) else 0.0

    qg = quantum("gyro_quantization_arcsec", ARCSEC)  # rad
    qa = quantum("accel_quantization_m_per_s", 1.0)  # m/s
    arw = np.hypot(nk["arw_deg_per_sqrt_h"] * DEG_PER_SQRT_H, qg / np.sqrt(6.0 * T))
    vrw = np.hypot(nk["vrw_ug_per_sqrt_hz"] * UG_PER_SQRT_HZ, qa / np.sqrt(6.0 * T))
    return {"arw_deg_per_sqrt_h": float(arw / DEG_PER_SQRT_H),
            "vrw_ug_per_sqrt_hz": float(vrw / UG_PER_SQRT_HZ),
            "white_arw_deg_per_sqrt_h": nk["arw_deg_per_sqrt_h"],
            "white_vrw_ug_per_sqrt_hz": nk["vrw_ug_per_sqrt_hz"]}


def choose_kalman_noise(logs=None, *, fit_path=None, arw=None, vrw=None,
                        vel_noise_m_per_s=DEFAULT_VEL_NOISE_M_PER_S, kf_rate_hz=10.0,
                        bias_prior=None, use_truth=False):
    """The KF noise for a run and where it came from: ``(KalmanNoise, info)``.

    Sources, first that applies: ``arw`` **and** ``vrw`` given (``"options"``); an Allan fit
    ``fit_path`` (``"allan-fit"``, the quantisation rule of the module docstring at the KF rate);
    with ``use_truth`` a simulated log's truth (``"truth"``); the data's static stretches at the KF
    rate (``"data"``, :func:`white_noise_at_rate`, floored at :data:`DATA_NOISE_FLOOR`); the
    :meth:`KalmanNoise.from_human` defaults (``"default"``, with a warning, when the data hold no
    usable static stretch). A single ``arw`` or ``vrw`` overrides that component of the chosen
    source. The zero-velocity measurement noise is ``vel_noise_m_per_s`` at 100 Hz (density form;
    default PSINS' 0.01 m/s, the tolerance of a real static base) or, with ``"auto"``,
    :data:`ZUPT_NOISE_FRACTION` of the velocity noise the chosen VRW puts into one KF step
    (``info["vel_noise_rule"]`` says which).
    ``bias_prior`` = (gyro deg/h, accel micro-g) 1-sigma of the bias prior (scalars or 3 each;
    default 0.1 deg/h, 1000 micro-g).  ``info`` (JSON-able) holds ``source``, the ARW/VRW used,
    ``vel_noise_m_per_s``, ``kf_rate_hz`` and the source's details.
    """
    from kfjax.filter.cal_data import kf_decimation_for, rate_used_hz
    from kfjax.filter.kalman import KalmanNoise
    from kfjax.io.data import ImuLog

    logs = [] if logs is None else ([logs] if isinstance(logs, ImuLog) else list(logs))
    info: dict = {}
    rate_used = None
    if logs:
        rate_used = rate_used_hz(logs[0].rate_hz, kf_decimation_for(logs[0].rate_hz, kf_rate_hz))
    kw: dict = {}
    if arw is not None and vrw is not None:
        info["source"] = "options"
    elif fit_path:
        if rate_used is None:
            T = 1.0 / kf_rate_hz if kf_rate_hz else 0.1
        else:
            T = 1.0 / rate_used
        fn = fit_noise_at_rate(_read_fit(fit_path), T)
        kw = {k: fn[k] for k in ("arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz")}
        info.update(source="allan-fit", fit=str(fit_path), **{k: fn[k] for k in fn if k not in kw})
    elif use_truth and logs and logs[0].truth is not None and logs[0].truth.noise:
        kw = _truth_white_noise(logs[0])
        info["source"] = "truth"
    else:
        est = white_noise_at_rate(logs, kf_rate_hz) if logs else None
        if est is not None:
            kw = {k: max(_rms(est[k]), DATA_NOISE_FLOOR[k]) for k in DATA_NOISE_FLOOR}
            floored = [k for k in DATA_NOISE_FLOOR if _rms(est[k]) < DATA_NOISE_FLOOR[k]]
            if floored:
                info["floored"] = floored
            info.update(source="data", per_axis={k: est[k] for k in
                                                 ("arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz")},
                        n_steps=est["n_steps"], n_stretches=est["n_stretches"])
        else:
            info["source"] = "default"
            finite = all(np.all(np.isfinite(lg.gyro)) and np.all(np.isfinite(lg.accel))
                         for lg in logs)
            if logs and finite:  # (non-finite samples are the filter's to report)
                import warnings

                warnings.warn(KfjaxWarning(
                    f"{logs[0].source}: no static stretch of {MIN_NOISE_STEPS} KF steps to take "
                    "the KF noise from; using the defaults (ARW 1e-4 deg/sqrt(h), VRW 1 "
                    "micro-g/sqrt(Hz)): give --arw/--vrw or --noise FIT.json"), stacklevel=2)
    if arw is not None:
        kw["arw_deg_per_sqrt_h"] = float(arw)
    if vrw is not None:
        kw["vrw_ug_per_sqrt_hz"] = float(vrw)
    if bias_prior is not None:
        g, a = bias_prior
        kw["gyro_bias0_sigma_deg_per_h"] = np.broadcast_to(np.asarray(g, np.float64), 3)
        kw["accel_bias0_sigma_ug"] = np.broadcast_to(np.asarray(a, np.float64), 3)
    for k, v in kw.items():
        if not np.all(np.isfinite(v)) or np.any(np.asarray(v) < 0):
            raise ConfigError(f"KF noise {k} = {v} must be finite and non-negative")
    noise = with_vel_noise(KalmanNoise.from_human(**kw), vel_noise_m_per_s)
    if vel_noise_m_per_s == "auto":  # R = (f VRW)^2 T at every KF rate (KalmanNoise.vel_meas_var)
        T = 1.0 / (rate_used if rate_used is not None else (kf_rate_hz or 10.0))
        # the same R at this rate as a tolerance at 100 Hz, for the text
        quoted = ZUPT_NOISE_FRACTION * float(noise.vrw) * T * math.sqrt(100.0)
        info["vel_noise_rule"] = (f"{ZUPT_NOISE_FRACTION:g} x the velocity noise of a KF step "
                                  "(VRW sqrt(T))")
    else:
        quoted = float(vel_noise_m_per_s)
        info["vel_noise_rule"] = "given"
    info.update(
        arw_deg_per_sqrt_h=float(noise.arw) / DEG_PER_SQRT_H,
        vrw_ug_per_sqrt_hz=float(noise.vrw) / UG_PER_SQRT_HZ,
        vel_noise_m_per_s=float(quoted),
        kf_rate_hz=rate_used if rate_used is not None else kf_rate_hz,
    )
    return noise, info


def describe_noise(info: dict) -> str:
    """One line saying which KF noise a run uses and where it came from."""
    where = {"data": "from the data's static stretches", "allan-fit": f"from {info.get('fit')}",
             "truth": "from the simulated truth", "options": "as given",
             "default": "the defaults"}.get(info.get("source"), info.get("source", "?"))
    rate = info.get("kf_rate_hz")
    at = f" at {rate:.6g} Hz" if isinstance(rate, (int, float)) else ""
    return (f"KF noise {where}{at}: ARW {info['arw_deg_per_sqrt_h']:.3g} deg/sqrt(h), VRW "
            f"{info['vrw_ug_per_sqrt_hz']:.3g} micro-g/sqrt(Hz), zero-velocity noise "
            f"{info['vel_noise_m_per_s']:.3g} m/s at 100 Hz"
            + (" (from the VRW)" if info.get("vel_noise_rule", "given") != "given" else ""))
