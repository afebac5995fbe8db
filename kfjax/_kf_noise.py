"""The calibration filter's noise for a log: from an Allan fit, a simulated log's truth, or the
defaults (shared by the library's studies and every command)."""

from __future__ import annotations

import json

import numpy as np

from ._errors import ConfigError


def kalman_noise_for(log=None, *, fit_path=None, arw=None, vrw=None, vel_noise_m_per_s=0.01):
    """KF noise for ``log``: ARW/VRW from an Allan fit JSON (``fit_path``), else from a simulated
    log's truth (RMS over axes), else the :meth:`KalmanNoise.from_human` defaults; ``arw``
    (deg/sqrt(h)) and ``vrw`` (micro-g/sqrt(Hz)) override; the zero-velocity measurement noise is
    ``vel_noise_m_per_s`` at 100 Hz (density form)."""
    from ._kalman import KalmanNoise

    kw = {}
    if fit_path:
        from ._allan import noise_for_kf

        try:
            with open(fit_path) as f:
                fit = json.load(f)
        except (OSError, ValueError) as exc:
            raise ConfigError(f"--noise {fit_path}: cannot read JSON ({exc})") from None
        nk = noise_for_kf(fit)
        kw["arw_deg_per_sqrt_h"] = nk["arw_deg_per_sqrt_h"]
        kw["vrw_ug_per_sqrt_hz"] = nk["vrw_ug_per_sqrt_hz"]
    elif log is not None and log.truth is not None and log.truth.noise:
        n = log.truth.noise
        for k in ("arw_deg_per_sqrt_h", "vrw_ug_per_sqrt_hz"):
            if k in n:
                v = float(np.sqrt(np.mean(np.square(np.asarray(n[k], float)))))
                if v > 0:
                    kw[k] = v
    if arw is not None:
        kw["arw_deg_per_sqrt_h"] = arw
    if vrw is not None:
        kw["vrw_ug_per_sqrt_hz"] = vrw
    return KalmanNoise.from_human(vel_noise_m_per_s=vel_noise_m_per_s, vel_noise_rate_hz=100.0,
                                  **kw)
