"""``kfjax calibrate --method adagrad-fd|adagrad|gd|line-search|bfgs|gauss-newton|
levenberg-marquardt|map``: calibration by minimising F (the optimiser half of ``calibrate``)."""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from kfjax.core.errors import ConfigError


def check_holdout(nav, holdout) -> None:
    """A held-out navigation log must be of the same IMU rate and site as the fitted one."""
    if abs(holdout.rate_hz - nav.rate_hz) > 1e-3 * nav.rate_hz:
        raise ConfigError(f"--holdout {holdout.source}: rate {holdout.rate_hz:g} Hz differs from "
                          f"the navigation log's {nav.rate_hz:g} Hz; hold out a log of the same "
                          "IMU")
    d_lat = abs(holdout.latitude_rad - nav.latitude_rad)
    d_lon = abs(holdout.longitude_rad - nav.longitude_rad)
    if max(d_lat, d_lon) > np.deg2rad(1e-3) or abs(holdout.height_m - nav.height_m) > 100.0:
        raise ConfigError(f"--holdout {holdout.source}: another site than {nav.source} "
                          "(latitude/longitude differ by > 0.001 deg or height by > 100 m); "
                          "F compares position with the site, so hold out a log of the same site")


def _sensor_error_sigma(model: str, sig) -> dict:
    """The sigma keys of the scale factors and misalignments (``gyro_scale_sigma_ppm`` ...) from
    the optimiser's 1-sigma over theta (None where F does not inform or the model does not
    estimate the component)."""
    from kfjax.core.sensor_errors import MISALIGNMENT_NAMES
    from kfjax.objective.theta import theta_names

    by_name = dict(zip(theta_names(model), sig, strict=True))
    out = {}
    for triad in ("gyro", "accel"):
        out[f"{triad}_scale_sigma_ppm"] = [by_name.get(f"{triad}_scale_{c}") for c in "xyz"]
        out[f"{triad}_misalignment_sigma_arcsec"] = [by_name.get(f"{triad}_mis_{m}")
                                                     for m in MISALIGNMENT_NAMES]
    return out


def _kf_estimate(data, cfg, noise=None) -> dict:
    """The calibration KF's own estimate (x = 0) and its posterior 1-sigma, kept beside an
    optimiser result (never as its sigma): ``kfjax navigate --biases`` applies it to the
    components the optimiser leaves uninformed, where the KF resolves them.  ``noise``: the
    calibration KF's (``calibrate --method kf``'s zero-velocity noise, not F's); default the
    data's."""
    import equinox as eqx
    import jax.numpy as jnp

    from kfjax.core.units import DEG_PER_H, UG
    from kfjax.filter.two_position import RESOLVED_SIGMA_RATIO
    from kfjax.objective.loss import calibrated_biases
    from kfjax.optimise.uncertainty import prior_scale

    if noise is not None:
        data = eqx.tree_at(lambda d: d.noise, data, noise)
    bg, ba, sig = calibrated_biases(jnp.zeros(6), data, cfg, with_sigma=True)
    si = np.array([DEG_PER_H] * 3 + [UG] * 3)
    b = np.concatenate([np.asarray(bg), np.asarray(ba)]) / si
    s = np.asarray(sig) / si
    ok = np.isfinite(b) & np.isfinite(s)

    def vals(v, sl):
        return [float(a) if o else None for a, o in zip(v[sl], ok[sl], strict=True)]

    resolved = ok & (s <= RESOLVED_SIGMA_RATIO * prior_scale(data.noise))
    g, a = slice(0, 3), slice(3, 6)
    return {"gyro_bias_deg_per_h": vals(b, g), "accel_bias_ug": vals(b, a),
            "gyro_bias_sigma_deg_per_h": vals(s, g), "accel_bias_sigma_ug": vals(s, a),
            "resolved": [bool(r) for r in resolved],
            "meaning": "the calibration KF's own estimate (x = 0) and its posterior 1-sigma "
                       f"(resolved: sigma <= {RESOLVED_SIGMA_RATIO:g} of its prior); "
                       "'kfjax navigate --biases' applies it to the components this result "
                       "lists as uninformed, where it is resolved"}


def run_optimiser(args, t0: float) -> int:
    import jax.numpy as jnp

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
    from kfjax.objective.loss import build_loss_data, evaluate
    from kfjax.objective.theta import theta_names, to_sensor_errors
    from kfjax.optimise import minimise_loss

    if not args.nav:
        raise ConfigError(f"--method {args.method} minimises F over a navigation log: give "
                          "--nav NAV.mcap")
    if args.max_steps is not None and args.max_steps < 1:
        raise ConfigError(f"--max-steps must be a positive integer, got {args.max_steps}")
    if args.learn_noise and args.direct:
        raise ConfigError("--learn-noise fits the KF's noise through the calibration pass, "
                          "which --direct skips")
    logs = [load_input(p, args) for p in args.cal]
    nav = load_input(args.nav, args)
    holdout = load_input(args.holdout, args) if args.holdout else None
    if holdout is not None:
        check_holdout(nav, holdout)
    rotations = None if args.rotation is None else [parse_rotation(r) for r in args.rotation]
    init = args.init or default_init(*logs, nav, *([holdout] if holdout is not None else []))
    noise, noise_info = noise_from_args(args, logs, vel_noise_default=F_VEL_NOISE_DEFAULT)
    common = dict(init=init, noise=noise, rotations=rotations, kf_rate_hz=args.kf_rate_hz,
                  measurements=args.measurements,
                  nav_rate_hz=args.kf_rate_hz, align_window_s=args.align_s,
                  feedback=args.feedback)
    data, cfg = build_loss_data(logs, nav, direct=args.direct, **common)
    model = getattr(args, "model", "biases")
    res = minimise_loss(data, cfg, args.method, max_steps=args.max_steps, fd=args.fd,
                        learn_noise=args.learn_noise, model=model)
    b = np.asarray(res.extra["calibrated_x"])  # 6, or the larger theta (kfjax.objective.theta)
    out = {
        "method": args.method,
        "gyro_bias_deg_per_h": b[:3].tolist(),
        "accel_bias_ug": b[3:6].tolist(),
    }
    if model != "biases":  # the result keys of kfjax.core.sensor_errors, 0 where not estimated
        out.update(to_sensor_errors(b))
        out["model"] = model
        out["theta_names"] = res.extra["theta_names"]
    # the optimiser's own 1-sigma (kfjax.optimise.uncertainty; null where F does not inform the
    # component), never the KF's
    if "sigma_x" in res.extra:
        sig = list(res.extra["sigma_x"])
        out["gyro_bias_sigma_deg_per_h"] = sig[:3]
        out["accel_bias_sigma_ug"] = sig[3:6]
        if model != "biases":
            out.update(_sensor_error_sigma(model, sig))
        out["sigma_source"] = res.extra["sigma_source"]
        out["uninformed"] = list(res.extra["uninformed"])
    if not args.direct and model == "biases" and not args.learn_noise:
        # the calibration KF's own zero-velocity noise, on the same noise estimate
        kf_noise = with_vel_noise(noise, vel_noise_of(args, KF_VEL_NOISE_DEFAULT))
        out["kf_estimate"] = _kf_estimate(data, cfg, kf_noise)
    out.update(res.to_dict())
    out["x_meaning"] = res.extra["x_meaning"]
    out["method"] = args.method
    out["init"] = init
    out["noise"] = noise_info
    out["direct"] = bool(args.direct)
    if args.method == "adagrad-fd":
        out["fd"] = args.fd
    for key in ("map", "jacobian"):
        if key in res.extra:
            out[key] = res.extra[key]
    # the navigation logs compensated by the calibrated biases themselves (F's direct form: F at
    # the estimate equals this on any log, since F's navigation pass uses the calibrated biases)
    direct = dataclasses.replace(cfg, direct=True)  # the data do not depend on it
    out["nav_rmse_m"], _ = evaluate(jnp.asarray(b), data, direct, gradient=False)
    if holdout is not None:
        data_h, cfg_h = build_loss_data(logs, holdout, direct=True, **common)
        out["holdout_rmse_m"], _ = evaluate(jnp.asarray(b), data_h, cfg_h, gradient=False)
    out["wall_time_s"] = time.perf_counter() - t0
    tr = truth_dict(logs[0])
    if tr is not None:
        out["truth"] = tr
    print(f"{args.method}: gyro bias [{', '.join(f'{v:.5f}' for v in b[:3])}] deg/h, accel bias "
          f"[{', '.join(f'{v:.2f}' for v in b[3:6])}] micro-g; F {res.loss_history_m[0]:.3f} -> "
          f"{res.loss_m:.3f} m in {res.iterations} iterations ({res.termination}; "
          f"{res.evaluations['loss']} F, {res.evaluations['gradient']} gradient, "
          f"{res.evaluations['jacobian']} Jacobian evaluations, {res.wall_time_s:.1f} s)"
          + (f"; held out: {out['holdout_rmse_m']:.3f} m" if holdout is not None else ""))
    if "jacobian" in res.extra:
        j = res.extra["jacobian"]
        sig = res.extra["sigma_x"]
        names = theta_names(model)
        fmt = [".5f"] * 3 + [".2f"] * (len(names) - 3)
        print("  1-sigma (the optimiser's own, Laplace): "
              + ", ".join(f"{n} {'uninformed' if v is None else format(v, f)}"
                          for n, v, f in zip(names, sig, fmt, strict=True))
              + (" (deg/h, micro-g)" if model == "biases" else
                 " (deg/h, micro-g, ppm, arcsec)"))
        if model != "biases":
            print("  " + ", ".join(f"{n} {v:.2f}" for n, v in zip(names[6:], b[6:], strict=True))
                  + " (ppm, arcsec)")
        print(f"  F informs {j['rank']} of {len(names)} directions (posterior sigma <= "
              f"{j['sigma_ratio']:g} of the KF's bias prior); condition number "
              f"{j['condition_number']:.3g}")
        if res.extra["uninformed"]:
            import warnings

            from kfjax.core.errors import KfjaxWarning

            names = ", ".join(res.extra["uninformed"])
            warnings.warn(KfjaxWarning(
                f"{args.method}: F does not inform {names} (navigation log too short or "
                "without the motion that separates them): their values are not determined by "
                "this fit and 'kfjax navigate --biases' does not apply them: it applies the "
                "calibration KF's own estimate where the KF resolves them (the JSON's "
                "kf_estimate), else 0 (--apply-all applies the fit's)"),
                stacklevel=2)
    if args.json:
        write_json(args.json, out)
    if args.plot:
        from kfjax._commands._common import save_figure
        from kfjax.optimise.plot import plot_optimisation

        save_figure(plot_optimisation({args.method: res}, truth=tr), args.plot)
    return 0
