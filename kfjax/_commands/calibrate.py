"""``kfjax calibrate``: two-position bias calibration (the analytic baseline or the 12-state KF)."""

from __future__ import annotations

import sys
import time

import numpy as np

from kfjax.core.errors import ConfigError

HELP = """Estimate the six IMU biases from two-position calibration data: one continuous log with a
rotation between two static positions, or several static logs (the relative rotation from their
metadata or --rotation). --method kf runs the paper's 12-state Kalman filter (closed loop, zero
velocity updates) and reports 1-sigma; two-position-analytic is the classical baseline;
multi-position calibrates accelerometer bias, scale and cross-axis matrix and the gyro bias from
>= 6 static poses with nominal attitudes in the segments (imucal's Ferraris layout). The other
methods minimise F over the biases (they need --nav; with --model accel|full, but for map, over
the biases, scale factors and misalignments of kfjax.objective.theta, the JSON then with the
sensor-error keys and sigmas that 'kfjax navigate --biases' applies): adagrad-fd is the paper's Algorithm 1
(AdaGrad on forward differences, eta 0.005, from x = 0), adagrad the same on the autodiff gradient,
gd fixed-step gradient descent, line-search steepest descent with an Armijo line search, bfgs,
gauss-newton and levenberg-marquardt (optimistix), map a least-squares fit regularised by the KF's
estimate and covariance; their JSON adds loss_history_m, evaluations, iterations, termination and,
with --holdout, holdout_rmse_m (F on a second navigation log of the same IMU). With --nav,
also reports loss_m, the KF-based loss F at the estimate (the calibration pass started from the
estimate, then the navigation log compensated by the calibrated biases: horizontal position RMSE,
m), and nav_rmse_m, the RMSE of the navigation log compensated by the estimate itself (F's "direct"
ablation). The JSON (gyro_bias_deg_per_h, accel_bias_ug) is what 'kfjax navigate --biases' reads."""


def _non_negative_int(text: str) -> int:
    import argparse

    try:
        n = int(text)
    except ValueError:
        n = -1
    if n < 0:
        raise argparse.ArgumentTypeError(f"expected a non-negative whole number, got {text!r}")
    return n


def register(sub) -> None:
    from kfjax._commands._calib_common import (
        add_align_option,
        add_init_option,
        add_model_option,
        add_noise_options,
    )
    from kfjax.optimise._minimise import METHODS

    p = sub.add_parser("calibrate", help="bias calibration: two-position KF or analytic, or an "
                                         "optimiser of F (the paper's AdaGrad and others)",
                       description=HELP)
    p.add_argument("cal", nargs="+", metavar="CAL.mcap", help="calibration log(s)")
    p.add_argument("--nav", metavar="NAV.mcap", help="static navigation log: report loss_m")
    add_init_option(p, "initial attitude of the calibration and navigation passes (default truth "
                       "when every log is simulated, else fine: the one default of navigate, "
                       "calibrate and loss)")
    p.add_argument("--method", required=True, metavar="METHOD",
                   help="kf | two-position-analytic | multi-position | " + " | ".join(METHODS))
    p.add_argument("--max-steps", type=int, default=None, metavar="N",
                   help="iteration limit of an optimiser (default 5000 first-order, 100 others)")
    p.add_argument("--fd", choices=("vmap", "sequential"), default="vmap",
                   help="adagrad-fd: its 7 F evaluations batched with vmap or one by one (paper)")
    p.add_argument("--direct", action="store_true",
                   help="optimisers: F without the calibration pass (as 'kfjax loss --direct')")
    p.add_argument("--learn-noise", action="store_true",
                   help="optimisers: also fit the KF's ARW and VRW (log form) through F")
    p.add_argument("--holdout", metavar="NAV2.mcap",
                   help="optimisers: a second static navigation log of the same IMU and site: "
                        "report holdout_rmse_m, its RMSE navigated with the calibrated biases")
    p.add_argument("--rotation", action="append", default=None, metavar="AXIS,ANGLE_DEG",
                   help="relative rotation between consecutive separate logs (body axis, deg), "
                        "e.g. y,180 for 'x up, then x down'; once per gap")
    p.add_argument("--feedback", type=float, default=1.0,
                   help="KF feedback fraction per step (1 closed loop, 0 open loop)")
    p.add_argument("--relinearisations", type=_non_negative_int, default=1, metavar="N",
                   help="--method kf: further passes of the KF, each started from the previous "
                        "one's estimate with the prior's pull towards it removed (default 1; 0: "
                        "the paper's single pass). The first pass linearises at the prior mean, "
                        "which on a turn about a horizontal axis at a low KF rate leaves an error "
                        "second order in the biases")
    add_align_option(p)
    add_noise_options(p)
    add_model_option(p)
    p.add_argument("--strict", action="store_true",
                   help="exit with status 2 when the KF is inconsistent or diverged (the JSON "
                        "is still written, with its 'consistency' verdict)")
    p.add_argument("--json", metavar="OUT.json", help="write the result as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="plot the KF bias estimates and 1-sigma")
    p.set_defaults(func=run)


def run(args) -> int:
    from kfjax._commands._calib_common import (
        F_VEL_NOISE_DEFAULT,
        KF_VEL_NOISE_DEFAULT,
        noise_from_args,
        parse_rotation,
        truth_dict,
        vel_noise_of,
    )
    from kfjax._commands._common import load_input, write_json
    from kfjax.filter.align import default_init
    from kfjax.filter.kf_noise import with_vel_noise
    from kfjax.filter.two_position import calibrate_analytic, calibrate_kf
    from kfjax.optimise._minimise import METHODS

    t0 = time.perf_counter()
    model = getattr(args, "model", "biases")
    if model != "biases" and args.method in ("two-position-analytic", "multi-position", "map"):
        raise ConfigError(f"--model {model} is a model of the calibration KF (--method kf) or of "
                          "F's theta (the optimisers but map: biases, scale factors and "
                          f"misalignments, kfjax.objective.theta); not of --method {args.method}")
    if model != "biases" and args.method == "kf" and (
            args.nav or args.plot or args.measurements != "velocity"):
        raise ConfigError(f"--model {model}: --nav, --plot and --measurements "
                          "velocity+earth-rate are for the 12-state filter (--model biases)")
    if args.method == "multi-position":  # static poses with nominal attitudes (>= 6)
        from kfjax._commands._multi_position_run import run_multi_position

        return run_multi_position(args, t0)
    if args.method not in ("kf", "two-position-analytic", *METHODS):
        raise ConfigError(f"unknown --method {args.method!r}; expected kf, two-position-analytic, "
                          "multi-position, " + ", ".join(METHODS))
    if args.method not in ("kf", "two-position-analytic"):
        from kfjax._commands._optimise_run import run_optimiser

        return run_optimiser(args, t0)
    logs = [load_input(p, args) for p in args.cal]
    nav = load_input(args.nav, args) if args.nav else None
    rotations = None if args.rotation is None else [parse_rotation(r) for r in args.rotation]
    init = args.init or default_init(*logs, *([nav] if nav is not None else []))
    noise = noise_info = None
    if args.method == "kf" or args.nav:
        # the 12-state KF's zero-velocity noise defaults to 'auto' (consistent NIS and sigma on
        # simulated logs, benchmarks/bench_zupt_noise.py); the systematic filter keeps PSINS'
        kf12 = args.method == "kf" and model == "biases"
        noise, noise_info = noise_from_args(
            args, logs, vel_noise_default=KF_VEL_NOISE_DEFAULT if kf12 else F_VEL_NOISE_DEFAULT)
    if args.method == "kf" and model != "biases":
        from kfjax._commands._calib_common import systematic_prior_from_args
        from kfjax.filter.systematic import calibrate_systematic

        est = calibrate_systematic(logs, model=model, init=init, noise=noise,
                                   prior=systematic_prior_from_args(args),
                                   kf_rate_hz=args.kf_rate_hz, noise_info=noise_info,
                                   rotations=rotations, feedback=args.feedback)
    elif args.method == "kf":
        est = calibrate_kf(logs, init=init, noise=noise, kf_rate_hz=args.kf_rate_hz,
                           measurements=args.measurements, noise_info=noise_info,
                           rotations=rotations, feedback=args.feedback, history=bool(args.plot),
                           relinearisations=args.relinearisations)
    else:
        est = calibrate_analytic(logs, rotations)
    out = est.to_dict()
    if noise_info is not None:
        out["noise"] = noise_info
    out["init"] = init
    if args.method == "kf" and model == "biases":
        out["relinearisations"] = args.relinearisations
    if args.nav:
        import jax.numpy as jnp

        from kfjax.objective.loss import build_loss_data, evaluate

        # F's calibration pass takes F's zero-velocity noise (as `kfjax loss`), not the KF's
        noise = with_vel_noise(noise, vel_noise_of(args, F_VEL_NOISE_DEFAULT))
        x = jnp.asarray(est.x_scaled)
        for key, direct in (("loss_m", False), ("nav_rmse_m", True)):
            data, cfg = build_loss_data(logs, nav, init=init, noise=noise, rotations=rotations,
                                        kf_rate_hz=args.kf_rate_hz, nav_rate_hz=args.kf_rate_hz,
                                        measurements=args.measurements,
                                        align_window_s=args.align_s, direct=direct)
            out[key], _ = evaluate(x, data, cfg, gradient=False)
    out["wall_time_s"] = time.perf_counter() - t0
    tr = truth_dict(logs[0])
    if tr is not None:
        out["truth"] = tr
    g, a = np.asarray(out["gyro_bias_deg_per_h"]), np.asarray(out["accel_bias_ug"])
    line = (f"{args.method}: gyro bias [{', '.join(f'{v:.5f}' for v in g)}] deg/h, accel bias "
            f"[{', '.join(f'{v:.2f}' for v in a)}] micro-g")
    if est.consistency is not None and not np.all(np.isfinite(est.gyro_bias_sigma_deg_per_h)):
        line += f" (no 1-sigma: the filter is {est.consistency.verdict})"
    elif "gyro_bias_sigma_deg_per_h" in out:
        line += (f" (1-sigma [{', '.join(f'{v:.5f}' for v in out['gyro_bias_sigma_deg_per_h'])}]"
                 f" deg/h, [{', '.join(f'{v:.2f}' for v in out['accel_bias_sigma_ug'])}] micro-g)")
    if "loss_m" in out:
        line += f"; F = {out['loss_m']:.3f} m (navigation compensated by it: {out['nav_rmse_m']:.3f} m)"
    print(line)
    if model != "biases":
        for key, unit in (("gyro_scale", "ppm"), ("accel_scale", "ppm"),
                          ("gyro_misalignment", "arcsec"), ("accel_misalignment", "arcsec")):
            v, sg = out[f"{key}_{unit}"], out[f"{key}_sigma_{unit}"]
            print(f"{key.replace('_', ' ')} [{', '.join(f'{a:.2f}' for a in v)}] {unit} "
                  f"(1-sigma [{', '.join('-' if b is None else f'{b:.2f}' for b in sg)}])")
    if "resolution" in out:  # one line per component: resolved, weak or not resolved
        for name, lab in out["resolution"].items():
            print(f"  {name}: {lab} (posterior sigma {out['sigma_over_prior'][name]:.3g} of "
                  "the prior)")
    if est.consistency is not None and est.consistency.trusted:
        # (an untrusted verdict is the library's warning, printed once as 'kfjax: warning: ...')
        print(f"consistency: {est.consistency.message}")
    if args.json:
        write_json(args.json, out)
    if args.plot:
        _plot(args.plot, est, tr)
    if getattr(args, "strict", False) and est.consistency is not None \
            and not est.consistency.trusted:
        print(f"kfjax: --strict: the calibration filter is {est.consistency.verdict}; "
              "the result above is not to be used", file=sys.stderr)
        return 2
    return 0


def _plot(path, est, truth) -> None:
    from kfjax._commands._common import pyplot, save_figure
    from kfjax.core.units import DEG_PER_H, UG
    from kfjax.filter.kalman import BIAS_NAMES

    plt = pyplot()
    fig, axes = plt.subplots(2, 3, figsize=(12, 6), sharex=True)
    h = est.extra.get("history")
    names = BIAS_NAMES
    for i, ax in enumerate(axes.ravel()):
        scale = DEG_PER_H if i < 3 else UG
        unit = "deg/h" if i < 3 else "micro-g"
        if h is not None:
            t = h["t_s"]
            b = h["bias"][:, i] / scale
            s = h["sigma"][:, 6 + i] / scale
            ax.plot(t, b, label="estimate")
            ax.fill_between(t, b - s, b + s, alpha=0.3, label="1-sigma")
        else:
            ax.axhline(est.x_scaled[i], label="estimate")
        if truth is not None:
            tv = (truth["gyro_bias_deg_per_h"] + truth["accel_bias_ug"])[i]
            ax.axhline(tv, color="k", ls="--", label="truth")
        ax.set_title(f"{names[i]} ({unit})")
        ax.set_xlabel("t (s)")
    axes[0, 0].legend(fontsize=8)
    fig.suptitle(f"kfjax calibrate --method {est.method}")
    save_figure(fig, path)
