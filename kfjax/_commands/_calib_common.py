"""Shared pieces of ``kfjax calibrate`` / ``kfjax loss`` / ``kfjax align`` (noise options, truth)."""

from __future__ import annotations

import numpy as np

from .._errors import ConfigError
from .._kf_noise import kalman_noise_for as kalman_noise_for
from .._units import DEG_PER_H, UG


def add_noise_options(p) -> None:
    p.add_argument("--kf-rate-hz", type=float, default=10.0,
                   help="KF rate (Hz; increments summed; must divide the IMU rate; default 10)")
    p.add_argument("--noise", metavar="FIT.json",
                   help="KF process noise from a 'kfjax allan --json' fit (ARW, VRW)")
    p.add_argument("--arw", type=float, default=None, metavar="DEG_PER_SQRT_H",
                   help="gyro angle random walk for Q (deg/sqrt(h); default 1e-4, or --noise)")
    p.add_argument("--vrw", type=float, default=None, metavar="UG_PER_SQRT_HZ",
                   help="accelerometer velocity random walk for Q (micro-g/sqrt(Hz); default 1)")
    p.add_argument("--vel-noise", type=float, default=0.01, metavar="M_PER_S",
                   help="zero-velocity measurement noise (m/s) at 100 Hz; R = r^2 / T_kf with "
                        "r = vel_noise / sqrt(100 Hz) (density form; default 0.01)")


def noise_from_args(args, log=None):
    """The KF noise of the ``--noise/--arw/--vrw/--vel-noise`` options (see :func:`kalman_noise_for`)."""
    return kalman_noise_for(log, fit_path=getattr(args, "noise", None), arw=args.arw,
                            vrw=args.vrw, vel_noise_m_per_s=args.vel_noise)


def truth_dict(log):
    if log is None or log.truth is None:
        return None
    return {
        "gyro_bias_deg_per_h": (np.asarray(log.truth.gyro_bias_rad_per_s) / DEG_PER_H).tolist(),
        "accel_bias_ug": (np.asarray(log.truth.accel_bias_m_per_s2) / UG).tolist(),
    }


def parse_rotation(text: str):
    parts = [p.strip() for p in text.split(",")]
    if len(parts) != 2:
        raise ConfigError(f"--rotation {text!r}: expected AXIS,ANGLE_DEG (e.g. y,180)")
    try:
        return parts[0], float(parts[1])
    except ValueError:
        raise ConfigError(f"--rotation {text!r}: the angle must be a number (deg)") from None
