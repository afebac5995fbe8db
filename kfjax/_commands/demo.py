"""``kfjax demo``: the paper's pipeline on built-in simulated data, end to end."""

from __future__ import annotations

import argparse
import time
from pathlib import Path

HELP = """Simulate the paper's setting (navigation-grade IMU: 0.01 deg/h gyros, 50 micro-g
accelerometers, 200 Hz; a 20 min two-position calibration log and a separate 1 h static navigation
log), write both as native MCAP files, navigate the static log without and with bias compensation,
and report the horizontal position error of each. Writes OUT/calibration.mcap, OUT/navigation.mcap,
OUT/demo.json and OUT/demo.png."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("demo", help="run the pipeline on built-in simulated data", description=HELP)
    p.add_argument("--out", default="kfjax-demo", metavar="DIR",
                   help="output folder (default ./kfjax-demo)")
    p.add_argument("--seed", type=int, default=0, help="simulation seed (default 0)")
    p.add_argument("--quick", action="store_true",
                   help="short data (5 min calibration, 10 min navigation at 100 Hz) for a smoke run")
    p.add_argument("--no-plot", action="store_true", help="skip the PNG")
    p.set_defaults(func=run)


def run(args) -> int:
    import numpy as np

    from .._io import load_log, save_log
    from .._navigation import BiasCompensation, navigate_log, plot_navigation
    from .._simulate import simulate_paper
    from .._units import DEG_PER_H, UG
    from ._common import save_figure, write_json

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    kw = {}
    if args.quick:
        kw = dict(rate_hz=100.0, static1_s=141.0, rotation_s=18.0, static2_s=141.0,
                  navigation_duration_s=600.0)
    cal, nav = simulate_paper(args.seed, **kw)
    save_log(out / "calibration.mcap", cal)
    save_log(out / "navigation.mcap", nav)
    nav = load_log(out / "navigation.mcap")  # through the validated loading path, as a user would
    truth = nav.truth
    true_bias = BiasCompensation(
        tuple(np.asarray(truth.gyro_bias_rad_per_s) / DEG_PER_H),
        tuple(np.asarray(truth.accel_bias_m_per_s2) / UG),
    )
    print(f"simulated paper data (seed {args.seed}) in {time.perf_counter() - t0:.1f} s: "
          f"{out / 'calibration.mcap'} ({cal.duration_s / 60:.1f} min), "
          f"{out / 'navigation.mcap'} ({nav.duration_s / 60:.1f} min) at {nav.rate_hz:g} Hz")
    print("true biases: gyro " + ", ".join(f"{v:+.4f}" for v in true_bias.gyro_bias_deg_per_h)
          + " deg/h; accel " + ", ".join(f"{v:+.1f}" for v in true_bias.accel_bias_ug) + " micro-g")

    runs = {"uncompensated (x = 0)": BiasCompensation(), "true biases (direct floor)": true_bias}
    results, hists = {}, {}
    for label, biases in runs.items():
        t1 = time.perf_counter()
        hist, summary = navigate_log(nav, init="truth", biases=biases)
        hists[label] = hist
        results[label] = {**summary.to_dict(), "wall_time_s": time.perf_counter() - t1,
                          "gyro_bias_deg_per_h": list(biases.gyro_bias_deg_per_h),
                          "accel_bias_ug": list(biases.accel_bias_ug)}

    print(f"\n{'navigation of ' + str(out / 'navigation.mcap'):<44} {'RMSE m':>10} {'max m':>10} "
          f"{'time s':>8}")
    for label, r in results.items():
        print(f"  {label:<42} {r['horizontal_rmse_m']:10.1f} {r['horizontal_max_m']:10.1f} "
              f"{r['wall_time_s']:8.2f}")
    print("\n(With the paper's angle random walk the noise alone drifts hundreds of metres in an "
          "hour, so the true biases need not beat x = 0: see PIPELINE.md 2.4.)")
    write_json(out / "demo.json", {"seed": args.seed, "quick": bool(args.quick),
                                   "truth": {"gyro_bias_deg_per_h": true_bias.gyro_bias_deg_per_h,
                                             "accel_bias_ug": true_bias.accel_bias_ug},
                                   "navigation": results})
    if not args.no_plot:
        save_figure(plot_navigation(hists, "kfjax demo: static navigation, paper IMU"),
                    out / "demo.png")
    print(f"wrote {out / 'demo.json'}" + ("" if args.no_plot else f" and {out / 'demo.png'}")
          + f" ({time.perf_counter() - t0:.1f} s in all)")
    return 0
