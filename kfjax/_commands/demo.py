"""``kfjax demo``: the paper's pipeline on built-in simulated data, end to end."""

from __future__ import annotations

import argparse
import dataclasses
import time
from pathlib import Path

HELP = """Simulate the paper's setting (navigation-grade IMU: 0.01 deg/h gyros, 50 micro-g
accelerometers, 200 Hz; a 20 min two-position calibration log and a separate 1 h static navigation
log) as native MCAP files; calibrate the biases with the classical analytic two-position method and
with the paper's 12-state Kalman filter; evaluate the KF-based loss F (horizontal position RMSE of
the navigation log after the calibration pass, m) and its autodiff gradient; navigate the static log
compensated by each estimate; then calibrate by minimising F (the paper's AdaGrad on finite
differences, AdaGrad on the autodiff gradient, Levenberg-Marquardt and the KF-regularised map fit)
on quick-scale logs of the same IMU (5 min calibration, 10 min navigation, KF and navigation at
2 Hz) and judge every estimate in sample and on a second, independent navigation log with the
body rolled 90 deg (another geometry). Writes
OUT/calibration.mcap, OUT/navigation.mcap, OUT/opt_*.mcap, OUT/demo.json, OUT/demo.png and
OUT/demo_optimisers.png (about 2 min)."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the pipeline on built-in simulated data", description=HELP)
    p.add_argument("--out", default="kfjax-demo", metavar="DIR",
                   help="output folder (default ./kfjax-demo)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed (default 0)")
    p.add_argument("--quick", action="store_true",
                   help="short data (5 min calibration, 10 min navigation at 100 Hz) for a smoke run")
    from kfjax._commands._calib_common import add_measurements_option

    add_measurements_option(p)
    p.add_argument("--kf-rate-hz", type=float, default=10.0,
                   help="KF and F navigation rate (Hz, default 10; increments summed)")
    p.add_argument("--opt-steps", type=int, default=None, metavar="N",
                   help="AdaGrad iterations of the optimiser comparison (default 200, 20 with "
                        "--quick; the paper ran 5000, see benchmarks/bench_optimisers.py)")
    p.add_argument("--no-plot", action="store_true", help="skip the PNGs")
    p.add_argument("--data", metavar="NAME", default=None,
                   help="instead: the real-data steps on a shipped data set (psins-lasergyro: "
                        "alignment, Allan, static navigation; imucal-ferraris: multi-position "
                        "calibration) or any log file; writes OUT/demo_data.json")
    p.set_defaults(func=run)


def _fmt(v, nd):
    return "[" + ", ".join(f"{a:+.{nd}f}" for a in v) + "]"


def run(args) -> int:
    import jax.numpy as jnp
    import numpy as np

    from kfjax._commands._calib_common import truth_dict
    from kfjax._commands._common import save_figure, write_json
    from kfjax.filter.kf_noise import (
        DEFAULT_VEL_NOISE_M_PER_S,
        choose_kalman_noise,
        describe_noise,
        with_vel_noise,
    )
    from kfjax.filter.navigation import BiasCompensation, navigate_log, plot_navigation
    from kfjax.filter.two_position import calibrate_analytic, calibrate_kf
    from kfjax.io.load import load_log, save_log
    from kfjax.objective.loss import build_loss_data, evaluate
    from kfjax.sim import simulate_paper

    if getattr(args, "data", None):  # `kfjax demo --data NAME`: real data (see _demo_data.py)
        from kfjax._commands._demo_data import run_data_demo

        return run_data_demo(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t_start = time.perf_counter()

    def stamp():
        return f"[{time.perf_counter() - t_start:5.1f} s]"

    # 1. data
    kw = {}
    if args.quick:
        kw = dict(rate_hz=100.0, static1_s=141.0, rotation_s=18.0, static2_s=141.0,
                  navigation_duration_s=600.0)
    cal, nav = simulate_paper(args.seed, **kw)
    save_log(out / "calibration.mcap", cal)
    save_log(out / "navigation.mcap", nav)
    cal = load_log(out / "calibration.mcap")  # through the validated loading path, as a user would
    nav = load_log(out / "navigation.mcap")
    truth = truth_dict(nav)
    x_true = np.asarray(truth["gyro_bias_deg_per_h"] + truth["accel_bias_ug"])
    print(f"{stamp()} simulated the paper's data (seed {args.seed}): {out / 'calibration.mcap'} "
          f"({cal.duration_s / 60:.1f} min two-position), {out / 'navigation.mcap'} "
          f"({nav.duration_s / 60:.1f} min static), {nav.rate_hz:g} Hz")

    # 2. calibration: analytic baseline and the paper's KF
    # a user's defaults: the calibration KF's zero-velocity noise 'auto', F's PSINS' 0.01 m/s
    noise, noise_info = choose_kalman_noise(cal, kf_rate_hz=args.kf_rate_hz,
                                            vel_noise_m_per_s="auto")
    noise_F = with_vel_noise(noise, DEFAULT_VEL_NOISE_M_PER_S)
    print(f"{stamp()} {describe_noise(noise_info)}")
    analytic = calibrate_analytic([cal])
    kf = calibrate_kf([cal], init="truth", noise=noise, kf_rate_hz=args.kf_rate_hz,
                      measurements=args.measurements, noise_info=noise_info)
    print(f"{stamp()} calibrated (KF at {args.kf_rate_hz:g} Hz, {kf.wall_time_s:.1f} s)\n")
    print(f"  {'':<22} {'gyro bias (deg/h)':<34} {'accel bias (micro-g)':<28}")
    print(f"  {'truth':<22} {_fmt(x_true[:3], 4):<34} {_fmt(x_true[3:], 1):<28}")
    print(f"  {'two-position analytic':<22} {_fmt(analytic.gyro_bias_deg_per_h, 4):<34} "
          f"{_fmt(analytic.accel_bias_ug, 1):<28}")
    print(f"  {'KF estimate':<22} {_fmt(kf.gyro_bias_deg_per_h, 4):<34} "
          f"{_fmt(kf.accel_bias_ug, 1):<28}")
    print(f"  {'KF 1-sigma':<22} {_fmt(kf.gyro_bias_sigma_deg_per_h, 4):<34} "
          f"{_fmt(kf.accel_bias_sigma_ug, 1):<28}")
    print("  (eps_z, the up gyro, is unobservable in a turn about the vertical: it keeps its prior)")
    if kf.consistency.trusted:  # (an untrusted verdict was the library's warning)
        print(f"  {kf.consistency.message}")

    # 3. the KF-based loss F and its gradient
    data, cfg = build_loss_data(cal, nav, init="truth", kf_rate_hz=args.kf_rate_hz,
                                nav_rate_hz=args.kf_rate_hz, noise=noise_F,
                                measurements=args.measurements)
    t1 = time.perf_counter()
    F0, grad0 = evaluate(jnp.zeros(6), data, cfg, gradient=True)
    t_grad_first = time.perf_counter() - t1
    t1 = time.perf_counter()
    F0, grad0 = evaluate(jnp.zeros(6), data, cfg, gradient=True)
    t_grad = time.perf_counter() - t1
    F_kf, _ = evaluate(jnp.asarray(kf.x_scaled), data, cfg, gradient=False)
    F_true, _ = evaluate(jnp.asarray(x_true), data, cfg, gradient=False)
    print(f"\n{stamp()} KF-based loss F (KF and navigation at {args.kf_rate_hz:g} Hz):")
    print(f"  F(0)            = {F0:9.2f} m   (the paper reports 214 m for its F(0))")
    print(f"  F(KF estimate)  = {F_kf:9.2f} m")
    print(f"  F(true biases)  = {F_true:9.2f} m")
    print(f"  grad F(0)       = {_fmt(grad0[:3], 1)} m per deg/h, {_fmt(grad0[3:], 4)} m per "
          f"micro-g  ({t_grad:.2f} s; first call with compilation {t_grad_first:.1f} s)")

    # 4. navigation of the static log, compensated by each estimate (full rate)
    runs = {
        "uncompensated (x = 0)": BiasCompensation(),
        "two-position analytic": BiasCompensation(tuple(analytic.gyro_bias_deg_per_h),
                                                  tuple(analytic.accel_bias_ug)),
        "KF estimate": BiasCompensation(tuple(kf.gyro_bias_deg_per_h), tuple(kf.accel_bias_ug)),
        "true biases": BiasCompensation(tuple(x_true[:3]), tuple(x_true[3:])),
    }
    results, hists = {}, {}
    for label, biases in runs.items():
        hist, summary = navigate_log(nav, init="truth", biases=biases)
        hists[label] = hist
        results[label] = {**summary.to_dict(), "gyro_bias_deg_per_h": list(biases.gyro_bias_deg_per_h),
                          "accel_bias_ug": list(biases.accel_bias_ug)}
    print(f"\n{stamp()} navigation of {out / 'navigation.mcap'} at {nav.rate_hz:g} Hz, "
          "compensated directly:")
    print(f"  {'':<24} {'RMSE m':>10} {'max m':>10}")
    for label, r in results.items():
        print(f"  {label:<24} {r['horizontal_rmse_m']:10.1f} {r['horizontal_max_m']:10.1f}")
    print("\n  With the paper's angle random walk (0.002 deg/sqrt(h)) the noise alone drifts hundreds "
          "of metres in an hour,\n  so the true biases need not beat x = 0 on one log: judge a "
          "calibration on the truth.")

    # 5. calibration by minimising F, judged in sample and on a second navigation log
    opt = _optimisers(args, x_true, out, stamp)

    summary = {
        "seed": args.seed, "quick": bool(args.quick), "kf_rate_hz": args.kf_rate_hz,
        "truth": truth,
        "calibration": {"two-position-analytic": analytic.to_dict(),
                        "kf": {**kf.to_dict(), "noise": noise_info}},
        "loss": {"F_at_zero_m": F0, "F_at_kf_estimate_m": F_kf, "F_at_truth_m": F_true,
                 "gradient_at_zero": list(map(float, grad0)), "gradient_time_s": t_grad},
        "navigation": results,
        "optimisers": opt["table"],
        "wall_time_s": time.perf_counter() - t_start,
    }
    write_json(out / "demo.json", summary)
    if not args.no_plot:
        save_figure(plot_navigation(hists, "kfjax demo: static navigation of the paper's IMU, "
                                           "compensated by each calibration"), out / "demo.png")
    if not args.no_plot:
        from kfjax.optimise.plot import plot_optimisation

        save_figure(plot_optimisation(opt["results"], truth=truth,
                                      title="kfjax demo: minimising F (quick-scale logs, KF and "
                                            f"navigation at {opt['rate_hz']:g} Hz), bias "
                                            "estimates and loss"),
                    out / "demo_optimisers.png")
    print(f"\n{stamp()} wrote {out / 'demo.json'}"
          + ("" if args.no_plot else f", {out / 'demo.png'} and {out / 'demo_optimisers.png'}"))
    return 0


def _optimisers(args, x_true, out, stamp) -> dict:
    """Section 5 of the demo: minimise F with four methods on the same IMU's quick-scale logs
    (:data:`kfjax.QUICK_SCALE`: 5 min two-position calibration, 10 min static navigation at
    10 Hz, KF and navigation at 2 Hz, so that hundreds of iterations take seconds); every estimate,
    with the KF's and the analytic one, in sample and on a second navigation log (same IMU,
    independent noise)."""
    import jax.numpy as jnp
    import numpy as np

    from kfjax.filter.two_position import calibrate_analytic
    from kfjax.io.load import save_log
    from kfjax.objective.loss import build_loss_data, loss_jit
    from kfjax.optimise import calibrated_x, minimise_loss
    from kfjax.studies.study import QUICK_SCALE, simulate_study_data, study_noise

    if args.opt_steps is None:
        args.opt_steps = 20 if args.quick else 200
    if args.opt_steps < 1:
        from kfjax.core.errors import ConfigError

        raise ConfigError(f"--opt-steps must be a positive integer, got {args.opt_steps}")
    cal, nav, nav2, x_q = simulate_study_data(args.seed, "paper", QUICK_SCALE)
    assert np.allclose(x_q, x_true)  # the same IMU as the demo's logs
    for name, lg in (("opt_calibration", cal), ("opt_navigation", nav),
                     ("opt_navigation2", nav2)):
        save_log(out / f"{name}.mcap", lg)
    rate = QUICK_SCALE["kf_rate_hz"]
    common = dict(init="truth", kf_rate_hz=rate, nav_rate_hz=rate, noise=study_noise(cal, "paper"),
                  measurements=args.measurements)
    data, cfg = build_loss_data(cal, nav, **common)
    cfg_in = dataclasses.replace(cfg, direct=True)  # the in-sample log navigated with given biases
    data_out, cfg_out = build_loss_data(cal, nav2, direct=True, **common)
    ls_steps = 5 if args.quick else 20
    runs = (("adagrad-fd", args.opt_steps), ("adagrad", args.opt_steps),
            ("levenberg-marquardt", ls_steps), ("map", ls_steps))
    results = {}
    estimates = {"KF (two-position)": (calibrated_x(jnp.zeros(6), data, cfg), None),
                 "two-position analytic": (calibrate_analytic([cal]).x_scaled, None)}
    for method, steps in runs:
        r = minimise_loss(data, cfg, method, max_steps=steps)
        results[method] = r
        estimates[method] = (np.asarray(r.extra["calibrated_x"]), r)
    print(f"\n{stamp()} calibration by minimising F (x0 = 0) on quick-scale logs of the same IMU "
          f"({cal.duration_s / 60:.0f} min calibration, {nav.duration_s / 60:.0f} min "
          f"navigation, {cal.rate_hz:g} Hz, KF and navigation at {rate:g} Hz: "
          f"{out / 'opt_*.mcap'}); each estimate in sample and on a second navigation log "
          "(same IMU, independent noise, the body rolled 90 deg: x up):")
    print(f"  {'':<22} {'iter':>5} {'F evals':>8} {'time s':>7} {'in-sample m':>12} "
          f"{'held-out m':>11} {'max |gyro err|':>15} {'max |accel err|':>16}")
    table = {}
    for label, (b, r) in estimates.items():
        b = jnp.asarray(b)
        err = np.asarray(b) - x_true
        row = {
            "x": np.asarray(b).tolist(),
            "in_sample_rmse_m": float(loss_jit(b, data, cfg_in)),
            "holdout_rmse_m": float(loss_jit(b, data_out, cfg_out)),
            "error_vs_truth": err.tolist(),
        }
        if r is not None:
            row.update(iterations=r.iterations, evaluations=r.evaluations,
                       wall_time_s=r.wall_time_s, termination=r.termination,
                       loss_history_m=np.asarray(r.loss_history_m).tolist())
        table[label] = row
        it = "" if r is None else f"{r.iterations}"
        ev = "" if r is None else f"{r.evaluations['loss']}"
        tm = "" if r is None else f"{r.wall_time_s:.1f}"
        print(f"  {label:<22} {it:>5} {ev:>8} {tm:>7} {row['in_sample_rmse_m']:12.3f} "
              f"{row['holdout_rmse_m']:11.3f} {np.max(np.abs(err[:3])):9.4f} deg/h "
              f"{np.max(np.abs(err[3:])):9.2f} micro-g")
    print("  (six biases fitted to one noisy log can beat the truth in sample by fitting its noise: "
          "the held-out log and\n  the error against the truth judge them; the paper ran AdaGrad "
          "for 5000 iterations: --opt-steps, or benchmarks/bench_optimisers.py)")
    return {"results": results, "table": table, "rate_hz": rate}
