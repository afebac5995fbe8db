"""The full Table 3 study (the benchmark behind ``notebooks/02_table3.ipynb``).

1. Table 3 in sample: gradient descent, line search, AdaGrad-FD and AdaGrad-autodiff for
   ``--iterations`` (5000, the paper's) from x0 = 0 on one data set of the paper's IMU, with the
   least-squares solvers' iterations to AdaGrad-FD's final loss.
2. Held out over ``--seeds`` seeds, for the PSINS-class and the paper's IMU: KF-only, analytic,
   AdaGrad-FD, Gauss-Newton, Levenberg-Marquardt and ``map``: error against the true biases and the
   RMSE of a second, independent navigation log.
3. Learned noise on irregular noise (Gauss-Markov bias, Student-t white noise).

Scale: ``--scale full`` is the paper's durations (20 min calibration with an 18 s turn, 1 h
navigation) with the KF and navigation at ``--kf-rate-hz`` (default 2 Hz: 5000 AdaGrad-FD
iterations then take minutes, not hours; F differs from 10 Hz by ~1%); ``--scale quick`` the
5 min + 10 min data of the tests.  The JSON states the scale.  Resumable: each finished part is
written to the JSON at once and skipped when the script is run again with the same options
(``--fresh`` starts over).

    python benchmarks/bench_table3.py [--scale full|quick] [--iterations 5000] [--seeds 10]
        [--json benchmarks/results/table3_study.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--scale", choices=("full", "quick"), default="full")
    ap.add_argument("--kf-rate-hz", type=float, default=2.0)
    ap.add_argument("--iterations", type=int, default=5000)
    ap.add_argument("--holdout-iterations", type=int, default=1000,
                    help="AdaGrad-FD iterations per seed in the held-out part (default 1000)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", default="benchmarks/results/table3_study.json")
    ap.add_argument("--fresh", action="store_true", help="ignore a previous partial JSON")
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import kfjax
    from _machine import machine_info

    scale = dict(kfjax.FULL_SCALE if args.scale == "full" else kfjax.QUICK_SCALE)
    scale["kf_rate_hz"] = args.kf_rate_hz
    options = {"scale": scale, "iterations": args.iterations, "seeds": args.seeds,
               "holdout_iterations": args.holdout_iterations}
    path = Path(args.json)
    report = {}
    if path.exists() and not args.fresh:
        report = json.loads(path.read_text())
        if report.get("options") != options:
            print(f"{path}: written with other options; starting over", flush=True)
            report = {}
    report.update(benchmark="bench_table3", options=options, machine=machine_info())

    def save():
        path.parent.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(report, indent=2) + "\n")
        tmp.replace(path)

    t0 = time.perf_counter()
    if "table3" not in report:
        cal, nav, _, x_true = kfjax.simulate_study_data(0, "paper", scale, holdout=False)
        data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=args.kf_rate_hz,
                                          nav_rate_hz=args.kf_rate_hz,
                                          noise=kfjax.study_noise(cal, "paper"))
        study = kfjax.table3_study(data, cfg, max_steps=args.iterations, ls_max_steps=50,
                                   progress=True)
        for r in study["runs"].values():  # keep the JSON small: histories thinned past 1000
            h = r["loss_history_m"]
            r["loss_history_m"] = h[:1000] + h[1000::10]
        study["x_true"] = x_true.tolist()
        report["table3"] = study
        save()
        print(f"[{time.perf_counter() - t0:6.0f} s] table 3 done", flush=True)
    for imu in ("psins", "paper"):
        key = f"holdout_{imu}"
        if key not in report:
            report[key] = kfjax.holdout_study(range(args.seeds), imu=imu, scale=scale,
                                              max_steps=args.holdout_iterations,
                                              ls_max_steps=30)
            save()
            print(f"[{time.perf_counter() - t0:6.0f} s] held out ({imu}) done", flush=True)
    if "noise_learning" not in report:
        report["noise_learning"] = kfjax.noise_learning_study(range(args.seeds), scale=scale)
        save()
        print(f"[{time.perf_counter() - t0:6.0f} s] noise learning done", flush=True)

    t3 = report["table3"]
    print(f"\nTable 3 in sample ({args.scale} scale, KF/navigation at {args.kf_rate_hz:g} Hz; "
          "the paper's numbers in brackets):")
    print(f"{'iterations':>10}" + "".join(f"{m:>24}" for m in t3["table"]))
    paper = kfjax.PAPER_TABLE3
    for i, k in enumerate(t3["checkpoints"]):
        cells = []
        for m in t3["table"]:
            p = paper.get(m)
            cells.append(f"{t3['table'][m][i]:>12.4f}" + (f" [{p[i]:8.2f}]" if p else " " * 11))
        print(f"{k:>10}" + "".join(f"{c:>24}" for c in cells))
    print(f"to reach AdaGrad-FD's final {t3['target_m']:.4f} m: " + ", ".join(
        f"{m} {v['iterations']} it" for m, v in t3["reach"].items() if v["reached"]))
    for imu in ("psins", "paper"):
        print(f"\nheld out ({imu} IMU, {args.seeds} seeds): mean in-sample / held-out RMSE (m), "
              "RMS error gyro (deg/h) | accel (micro-g)")
        for m, s in report[f"holdout_{imu}"]["summary"].items():
            e = s["rms_error"]
            print(f"  {m:<22}{s['mean_in_sample_m']:>9.3f}{s['mean_holdout_m']:>9.3f}   "
                  + " ".join(f"{v:.4f}" for v in e[:3]) + " | "
                  + " ".join(f"{v:.2f}" for v in e[3:]))
    print("\nlearned noise (irregular IMU):")
    for v, s in report["noise_learning"]["summary"].items():
        print(f"  {v:<30}{s['mean_in_sample_m']:>9.3f}{s['mean_holdout_m']:>9.3f}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
