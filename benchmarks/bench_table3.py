"""The full Table 3 study (the benchmark behind ``notebooks/02_table3.ipynb``).

1. Table 3 in sample: gradient descent, line search, AdaGrad-FD and AdaGrad-autodiff for
   ``--iterations`` (5000, the paper's) from x0 = 0 on one data set of the paper's IMU, with the
   least-squares solvers' iterations to AdaGrad-FD's final loss.
2. Held out over ``--seeds`` seeds, for the PSINS-class and the paper's IMU: KF-only, analytic,
   AdaGrad-FD, Gauss-Newton, Levenberg-Marquardt and ``map``: error against the true biases and the
   RMSE of a second, independent navigation log.
3. Learned noise on irregular noise (Gauss-Markov bias, Student-t white noise).

Scale: ``--scale full`` is the paper's durations (20 min calibration with an 18 s turn, 1 h
navigation) at 10 Hz with the KF and navigation at ``--kf-rate-hz`` (default 2 Hz: 5000 AdaGrad-FD
iterations then take minutes, not hours; F differs from 10 Hz by ~1%); ``--scale quick`` the
5 min + 10 min data of the tests; ``--scale paper`` the paper's own data rate as well (200 Hz, the
durations of ``full``), where by default the IMU is the irregular one (``--imu irregular``:
Student-t white noise and Gauss-Markov bias drift, the premise of the paper's Figure 3) and the
KF's white noise is taken from the data (``--noise data``, :func:`kfjax.choose_kalman_noise` with
the IMU's spec bias priors), not from the simulated truth (``--noise truth``, the default of the
other scales).  The JSON states the scale, the IMU and the noise.

Resumable: each finished part (``--parts``: ``table3``, ``holdout``, ``noise``) is written to the
JSON at once and skipped when the script is run again with the same options, and inside Table 3
each finished method is saved as well (``table3_partial``, dropped when the table is complete),
so a run of hours stopped at any point continues from the last method it finished (``--fresh``
starts over).  At the paper scale Table 3 alone takes hours on 2 cores.

    python benchmarks/bench_table3.py [--scale full|quick|paper] [--iterations 5000] [--seeds 10]
        [--imu paper|irregular] [--noise truth|data] [--parts table3,holdout,noise]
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
    ap.add_argument("--scale", choices=("full", "quick", "paper"), default="full")
    ap.add_argument("--imu", choices=("paper", "irregular"), default=None,
                    help="Table 3's IMU (default: paper; irregular at --scale paper)")
    ap.add_argument("--noise", choices=("truth", "data"), default=None,
                    help="Table 3's KF white noise: the simulated truth's or the data's (default: "
                         "truth; data at --scale paper)")
    ap.add_argument("--parts", default="table3,holdout,noise",
                    help="comma-separated parts to run (default all: table3,holdout,noise)")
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

    paper = args.scale == "paper"
    scale = dict(kfjax.QUICK_SCALE if args.scale == "quick" else kfjax.FULL_SCALE)
    if paper:
        scale["rate_hz"] = 200.0
    scale["kf_rate_hz"] = args.kf_rate_hz
    imu = args.imu or ("irregular" if paper else "paper")
    noise_from = args.noise or ("data" if paper else "truth")
    parts = args.parts.split(",")
    unknown = set(parts) - {"table3", "holdout", "noise"}
    if unknown:
        ap.error(f"unknown parts {sorted(unknown)}")
    options = {"scale": scale, "iterations": args.iterations, "seeds": args.seeds,
               "holdout_iterations": args.holdout_iterations}
    if imu != "paper" or noise_from != "truth":  # (older JSON files have neither key)
        options.update(imu=imu, noise=noise_from)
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
    if "table3" in parts and "table3" not in report:
        cal, nav, _, x_true = kfjax.simulate_study_data(0, imu, scale, holdout=False)
        if noise_from == "truth":
            noise = kfjax.study_noise(cal, imu)
        else:
            from kfjax.studies.study import IMU_BIAS_SIGMA

            noise, info = kfjax.choose_kalman_noise(cal, kf_rate_hz=args.kf_rate_hz,
                                                    bias_prior=IMU_BIAS_SIGMA[imu])
            report["table3_noise"] = info
        data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=args.kf_rate_hz,
                                          nav_rate_hz=args.kf_rate_hz, noise=noise)
        partial = report.setdefault("table3_partial", {})

        def on_run(method, run):
            partial[method] = {**run, "finished_after_s": time.perf_counter() - t0}
            save()
            print(f"[{time.perf_counter() - t0:6.0f} s] table 3: {method} done "
                  f"(F {run['loss_m']:.4f} m)", flush=True)

        if partial:
            print(f"table 3: resuming; done already: {', '.join(partial)}", flush=True)
        study = kfjax.table3_study(data, cfg, max_steps=args.iterations, ls_max_steps=50,
                                   progress=True, done=partial, on_run=on_run)
        report.pop("table3_partial", None)
        for r in study["runs"].values():  # keep the JSON small: histories thinned past 1000
            h = r["loss_history_m"]
            r["loss_history_m"] = h[:1000] + h[1000::10]
        study["x_true"] = x_true.tolist()
        report["table3"] = study
        report.setdefault("elapsed_s", {})["table3"] = sum(
            r["wall_time_s"] for r in study["runs"].values())
        save()
        print(f"[{time.perf_counter() - t0:6.0f} s] table 3 done", flush=True)
    for h_imu in ("psins", "paper"):
        key = f"holdout_{h_imu}"
        if "holdout" in parts and key not in report:
            t_part = time.perf_counter()
            report[key] = kfjax.holdout_study(range(args.seeds), imu=h_imu, scale=scale,
                                              max_steps=args.holdout_iterations,
                                              ls_max_steps=30)
            report.setdefault("elapsed_s", {})[key] = time.perf_counter() - t_part
            save()
            print(f"[{time.perf_counter() - t0:6.0f} s] held out ({h_imu}) done", flush=True)
    if "noise" in parts and "noise_learning" not in report:
        t_part = time.perf_counter()
        report["noise_learning"] = kfjax.noise_learning_study(range(args.seeds), scale=scale)
        report.setdefault("elapsed_s", {})["noise_learning"] = time.perf_counter() - t_part
        save()
        print(f"[{time.perf_counter() - t0:6.0f} s] noise learning done", flush=True)

    if "table3" in report:
        t3 = report["table3"]
        print(f"\nTable 3 in sample ({args.scale} scale, {imu} IMU, KF noise from the "
              f"{noise_from}, KF/navigation at {args.kf_rate_hz:g} Hz; the paper's numbers in "
              "brackets):")
        print(f"{'iterations':>10}" + "".join(f"{m:>24}" for m in t3["table"]))
        paper = kfjax.PAPER_TABLE3
        for i, k in enumerate(t3["checkpoints"]):
            cells = []
            for m in t3["table"]:
                p = paper.get(m)
                cells.append(f"{t3['table'][m][i]:>12.4f}"
                             + (f" [{p[i]:8.2f}]" if p else " " * 11))
            print(f"{k:>10}" + "".join(f"{c:>24}" for c in cells))
        if t3["target_m"] is not None:
            print(f"to reach AdaGrad-FD's final {t3['target_m']:.4f} m: " + ", ".join(
                f"{m} {v['iterations']} it" for m, v in t3["reach"].items() if v["reached"]))
    for h_imu in ("psins", "paper"):
        if f"holdout_{h_imu}" not in report:
            continue
        print(f"\nheld out ({h_imu} IMU, {args.seeds} seeds): mean in-sample / held-out RMSE "
              "(m), RMS error gyro (deg/h) | accel (micro-g)")
        for m, s in report[f"holdout_{h_imu}"]["summary"].items():
            e = s["rms_error"]
            print(f"  {m:<22}{s['mean_in_sample_m']:>9.3f}{s['mean_holdout_m']:>9.3f}   "
                  + " ".join(f"{v:.4f}" for v in e[:3]) + " | "
                  + " ".join(f"{v:.2f}" for v in e[3:]))
    if "noise_learning" in report:
        print("\nlearned noise (irregular IMU):")
        for v, s in report["noise_learning"]["summary"].items():
            print(f"  {v:<30}{s['mean_in_sample_m']:>9.3f}{s['mean_holdout_m']:>9.3f}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
