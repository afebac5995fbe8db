"""Shared pieces of ``kfjax calibrate`` / ``kfjax loss`` / ``kfjax align`` (noise options, truth)."""

from __future__ import annotations

import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.units import DEG_PER_H, UG
from kfjax.filter.kf_noise import choose_kalman_noise, describe_noise
from kfjax.filter.kf_noise import kalman_noise_for as kalman_noise_for

MEASUREMENTS_HELP = ("the calibration KF's measurements: velocity (the paper's zero-velocity "
                     "update; default) or velocity+earth-rate (also the static gyro output "
                     "against the known Earth rate, which resolves the vertical gyro of each "
                     "static position)")


def add_measurements_option(p) -> None:
    from kfjax.filter.kalman import MEASUREMENTS

    p.add_argument("--measurements", choices=MEASUREMENTS, default="velocity",
                   help=MEASUREMENTS_HELP)


MODEL_HELP = ("--method kf: the filter's error states: biases (the paper's 12-state filter, the "
              "default), accel (21: + accelerometer scale factors and six misalignments against "
              "the gyro triad), full (27: + gyro scale factors and six misalignments, the "
              "accelerometer's lower-triangular yx, zx, zy as PSINS). Scale factors and "
              "misalignments need rotations about several axes (kfjax observability --model). "
              "The optimisers of F but map: F's theta, the same components (6, 15 or 21; "
              "kfjax.objective.theta), the navigation log compensated by all of them (it must "
              "rotate to inform them)")


def add_model_option(p, analysis: bool = False) -> None:
    """``--model biases|accel|full`` (``full30`` too for the observability analysis)."""
    from kfjax.filter.systematic import ANALYSIS_MODELS, MODELS

    p.add_argument("--model", choices=ANALYSIS_MODELS if analysis else MODELS, default="biases",
                   help=MODEL_HELP + ("; full30: both triads with six misalignments, three "
                                      "directions of which are not separable" if analysis
                                      else ""))
    if not analysis:
        p.add_argument("--scale-prior", type=float, default=None, metavar="PPM",
                       help="--model accel|full: prior 1-sigma of the scale factors (ppm; "
                            "default 1000)")
        p.add_argument("--misalignment-prior", type=float, default=None, metavar="ARCSEC",
                       help="--model accel|full: prior 1-sigma of the misalignments (arcsec; "
                            "default 300)")


def systematic_prior_from_args(args):
    """The :class:`~kfjax.filter.systematic.SystematicPrior` of ``--scale-prior`` and
    ``--misalignment-prior``."""
    from kfjax.filter.systematic import (
        DEFAULT_MISALIGNMENT_PRIOR_ARCSEC,
        DEFAULT_SCALE_PRIOR_PPM,
        SystematicPrior,
    )

    s = DEFAULT_SCALE_PRIOR_PPM if args.scale_prior is None else args.scale_prior
    m = (DEFAULT_MISALIGNMENT_PRIOR_ARCSEC if args.misalignment_prior is None
         else args.misalignment_prior)
    if not (np.isfinite(s) and s > 0 and np.isfinite(m) and m > 0):
        raise ConfigError(f"--scale-prior {s} / --misalignment-prior {m}: both must be positive")
    return SystematicPrior(gyro_scale_ppm=s, accel_scale_ppm=s, gyro_misalignment_arcsec=m,
                           accel_misalignment_arcsec=m)


def _vel_noise(text: str):
    """``--vel-noise``: a positive number (m/s at 100 Hz) or ``auto``."""
    import argparse

    if text.strip().lower() == "auto":
        return "auto"
    try:
        v = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r}: give m/s at 100 Hz (e.g. 0.01) or 'auto'") \
            from None
    if not (np.isfinite(v) and v > 0):
        raise argparse.ArgumentTypeError(f"{text!r}: must be positive (m/s at 100 Hz)")
    return v


def add_align_option(p) -> None:
    """``--align-s``: the navigation's alignment window (one default for every command)."""
    from kfjax.filter.navigation import DEFAULT_ALIGN_WINDOW_S

    p.add_argument("--align-s", type=float, default=DEFAULT_ALIGN_WINDOW_S, metavar="S",
                   help="navigation alignment window for --init coarse|fine (s, default "
                        f"{DEFAULT_ALIGN_WINDOW_S:g}, at most the first static segment)")


def add_init_option(p, help: str) -> None:
    """``--init``: the initial attitude, one of :data:`kfjax.filter.navigation.INIT_CHOICES`
    (default None: the command chooses from the data; ``help`` says how)."""
    from kfjax.filter.navigation import INIT_CHOICES

    p.add_argument("--init", choices=INIT_CHOICES, default=None, help=help)


def add_F_options(p) -> None:
    """``--direct`` and ``--nav-rate-hz``: how F is evaluated (``loss`` and ``sweep``)."""
    p.add_argument("--direct", action="store_true", help="skip the calibration pass (ablation)")
    p.add_argument("--nav-rate-hz", type=float, default=10.0,
                   help="navigation rate (Hz; increments summed; default 10)")


def add_noise_options(p) -> None:
    add_measurements_option(p)
    p.add_argument("--kf-rate-hz", type=float, default=10.0,
                   help="KF rate (Hz; default 10): the nearest whole decimation of the IMU rate "
                        "is used (64.05 Hz gives 6 samples a step, 10.675 Hz) and reported")
    p.add_argument("--noise", metavar="FIT.json",
                   help="KF process noise from a 'kfjax allan --json' fit: its white noise plus "
                        "its quantisation as white noise of the same variance per KF step, "
                        "N^2 + q^2/(6 T) (default: from the data's static stretches)")
    p.add_argument("--arw", type=float, default=None, metavar="DEG_PER_SQRT_H",
                   help="gyro angle random walk for Q (deg/sqrt(h); default: from the data, "
                        "measured at the KF rate)")
    p.add_argument("--vrw", type=float, default=None, metavar="UG_PER_SQRT_HZ",
                   help="accelerometer velocity random walk for Q (micro-g/sqrt(Hz); default: "
                        "from the data, measured at the KF rate)")
    p.add_argument("--bias-prior", metavar="DEG_PER_H,UG", default=None,
                   help="1-sigma of the bias prior: gyro deg/h, accelerometer micro-g (default "
                        "0.1,1000; widen it for a tactical or MEMS IMU)")
    p.add_argument("--vel-noise", type=_vel_noise, default=None, metavar="M_PER_S|auto",
                   help="zero-velocity measurement noise: 'auto' (the calibration KF's default) "
                        "is a twentieth of the velocity noise the VRW puts into one KF step, "
                        "R = (0.05 VRW)^2 T_kf, which makes the filter's NIS and sigma consistent "
                        "on simulated static data; a number is m/s at 100 Hz, R = r^2 / T_kf "
                        "with r = vel_noise / sqrt(100 Hz) (density form; 0.01 is PSINS' "
                        "tolerance and the default of F's calibration pass: loss, sweep and the "
                        "optimisers)")


#: ``--vel-noise`` when not given: the calibration KF's (``calibrate --method kf``, the KF
#: estimate kept beside an optimiser result) and F's calibration pass's (``loss``, ``sweep``, the
#: optimisers, ``calibrate --nav``'s ``loss_m``).
KF_VEL_NOISE_DEFAULT = "auto"
F_VEL_NOISE_DEFAULT = 0.01


def noise_from_args(args, logs=None, *, quiet: bool = False,
                    vel_noise_default=KF_VEL_NOISE_DEFAULT):
    """``(KalmanNoise, info)`` of the ``--noise/--arw/--vrw/--vel-noise/--bias-prior`` options for
    ``logs`` (see :func:`kfjax.filter.kf_noise.choose_kalman_noise`: without options, from the data);
    without ``--vel-noise`` the zero-velocity noise is ``vel_noise_default``
    (:data:`KF_VEL_NOISE_DEFAULT` for the calibration KF, :data:`F_VEL_NOISE_DEFAULT` for F's
    calibration pass, the paper's objective); the choice is printed as one line unless ``quiet``."""
    from kfjax._commands._common import parse_floats

    bias_prior = None
    if getattr(args, "bias_prior", None):
        g, a = parse_floats(args.bias_prior, 2, "--bias-prior")
        if not (g > 0 and a > 0):
            raise ConfigError(f"--bias-prior {args.bias_prior}: both sigmas must be positive")
        bias_prior = (g, a)
    noise, info = choose_kalman_noise(
        logs, fit_path=getattr(args, "noise", None), arw=args.arw, vrw=args.vrw,
        vel_noise_m_per_s=vel_noise_of(args, vel_noise_default),
        kf_rate_hz=getattr(args, "kf_rate_hz", 10.0),
        bias_prior=bias_prior)
    if not quiet:
        print(describe_noise(info))
    return noise, info


def vel_noise_of(args, default=KF_VEL_NOISE_DEFAULT):
    """``--vel-noise`` as given, else ``default``."""
    v = getattr(args, "vel_noise", None)
    return default if v is None else v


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
