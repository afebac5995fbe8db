"""The full Table 3 study (the benchmark behind ``notebooks/02_table3.ipynb``).

1. Table 3 in sample: gradient descent, line search, AdaGrad-FD and AdaGrad-autodiff for
   ``--iterations`` (5000, the paper's) from x0 = 0 on one data set of the paper's IMU, with the
   least-squares solvers' iterations to AdaGrad-FD's final loss.
2. Held out over ``--seeds`` seeds, for the PSINS-class and the paper's IMU: KF-only, analytic,
   AdaGrad-FD, Gauss-Newton, Levenberg-Marquardt and ``map``: error against the true biases and the
   RMSE of a second, independent navigation log.
3. Learned noise on irregular noise (Gauss-Markov bias, Student-t white noise).
4. ``nav8h`` (the paper's Figures 11-14): an independent ``--nav8h-hours`` (8) static navigation
   log of the same IMU (same biases, new noise and Gauss-Markov drift), navigated from the true
   attitude at the Table 3 navigation rate with each estimate compensated: the two-position KF's
   own (x = 0), line search, AdaGrad-FD, AdaGrad and Levenberg-Marquardt from Table 3 (each
   also "as applied": as ``kfjax navigate --biases`` applies the result file, the components its
   own Laplace report calls uninformed taking the KF's own estimate where the KF resolves them,
   else 0), and the true biases.  East and north velocity
   and position error against time (every ``--nav8h-spacing-s``, 60 s) and their peaks.  Needs
   Table 3 (run in the same call or finished before).

Scale: ``--scale full`` is the paper's durations (20 min calibration with an 18 s turn, 1 h
navigation) at 10 Hz with the KF and navigation at ``--kf-rate-hz`` (default 2 Hz: 5000 AdaGrad-FD
iterations then take minutes, not hours; F differs from 10 Hz by ~1%); ``--scale quick`` the
5 min + 10 min data of the tests; ``--scale paper`` the paper's own data rate as well (200 Hz, the
durations of ``full``), where by default the IMU is the irregular one (``--imu irregular``:
Student-t white noise and Gauss-Markov bias drift, the premise of the paper's Figure 3) and the
KF's white noise is taken from the data (``--noise data``, :func:`kfjax.choose_kalman_noise` with
the IMU's spec bias priors), not from the simulated truth (``--noise truth``, the default of the
other scales).  The JSON states the scale, the IMU and the noise.

Resumable: each finished part (``--parts``: ``table3``, ``holdout``, ``noise``, ``nav8h``) is
written to the JSON at once and skipped when the script is run again with the same options, and
inside Table 3 each finished method is saved as well (``table3_partial``, dropped when the table
is complete), so a run of hours stopped at any point continues from the last method it finished
(``--fresh`` starts over).  At the paper scale Table 3 alone takes hours on 2 cores.

    python benchmarks/bench_table3.py [--scale full|quick|paper] [--iterations 5000] [--seeds 10]
        [--imu paper|irregular] [--noise truth|data]
        [--parts table3,holdout,noise,nav8h] [--nav8h-hours 8] [--nav8h-spacing-s 60]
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
    ap.add_argument("--parts", default="table3,holdout,noise,nav8h",
                    help="comma-separated parts to run (default all: table3,holdout,noise,nav8h)")
    ap.add_argument("--kf-rate-hz", type=float, default=2.0)
    ap.add_argument("--iterations", type=int, default=5000)
    ap.add_argument("--holdout-iterations", type=int, default=1000,
                    help="AdaGrad-FD iterations per seed in the held-out part (default 1000)")
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--nav8h-hours", type=float, default=8.0,
                    help="duration of the nav8h part's static navigation log, h (default 8)")
    ap.add_argument("--nav8h-spacing-s", type=float, default=60.0,
                    help="spacing of the nav8h part's saved error series, s (default 60)")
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
    unknown = set(parts) - {"table3", "holdout", "noise", "nav8h"}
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

    def table3_data():
        """Table 3's calibration and navigation data, its LossData/LossConfig and the truth."""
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
        return cal, data, cfg, x_true

    if "table3" in parts and "table3" not in report:
        _, data, cfg, x_true = table3_data()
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

    if "nav8h" in parts and "nav8h" not in report:
        if "table3" not in report:
            ap.error("--parts nav8h needs Table 3: run --parts table3 first (or with it)")
        t_part = time.perf_counter()
        report["nav8h"] = nav8h_part(kfjax, report["table3"], table3_data, imu, scale,
                                     args.kf_rate_hz, args.nav8h_hours, args.nav8h_spacing_s)
        report.setdefault("elapsed_s", {})["nav8h"] = time.perf_counter() - t_part
        save()
        print(f"[{time.perf_counter() - t0:6.0f} s] 8 h navigation done", flush=True)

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
    if "nav8h" in report:
        n8 = report["nav8h"]
        print(f"\n{n8['duration_h']:g} h static navigation, independent log, from the true "
              f"attitude at {n8['nav_rate_hz']:g} Hz: peak |error| east / north")
        print(f"  {'estimate':<32}{'vel E m/s':>11}{'vel N m/s':>11}{'pos E m':>11}"
              f"{'pos N m':>11}{'horiz m':>11}{'RMSE m':>10}")
        for m, r in n8["estimates"].items():
            pk = r["peak"]
            print(f"  {m:<32}{pk['vel_east_m_per_s']:>11.4f}{pk['vel_north_m_per_s']:>11.4f}"
                  f"{pk['pos_east_m']:>11.1f}{pk['pos_north_m']:>11.1f}"
                  f"{pk['horizontal_m']:>11.1f}{r['horizontal_rmse_m']:>10.1f}")
    print(f"wrote {path}")
    return 0


#: The estimates the nav8h part navigates with: the name in its JSON, the Table 3 run it comes
#: from (None: the two-position KF alone, x = 0; "truth": the simulated biases).
NAV8H_ESTIMATES = (("kf", None), ("line-search", "line-search"), ("adagrad-fd", "adagrad-fd"),
                   ("adagrad", "adagrad"), ("levenberg-marquardt", "levenberg-marquardt"),
                   ("truth", "truth"))


def nav8h_part(kfjax, t3, table3_data, imu, scale, nav_rate_hz, hours, spacing_s) -> dict:
    """The paper's Figures 11-14: each estimate compensated on an independent static log of
    ``hours``, navigated from the true attitude at ``nav_rate_hz``; error series and peaks."""
    import numpy as np

    from kfjax._commands._optimise_run import _kf_estimate
    from kfjax.filter.navigation import BiasCompensation, navigate_log
    from kfjax.nav.strapdown import StrapdownConfig
    from kfjax.optimise._minimise import calibrated_x, jacobian_diagnostics
    from kfjax.optimise._problem import Problem
    from kfjax.studies.study import IMUS

    _, data, cfg, x_true = table3_data()
    biases, uninformed, from_kf = {}, {}, {}
    kf_estimate = _kf_estimate(data, cfg)
    for name, run in NAV8H_ESTIMATES:
        if run is None:
            biases[name] = np.asarray(calibrated_x(np.zeros(6), data, cfg))
        elif run == "truth":
            biases[name] = np.asarray(x_true)
        elif run in t3["runs"]:
            biases[name] = np.asarray(t3["runs"][run]["calibrated_x"])
            # as `kfjax navigate --biases` applies an optimiser result: its uninformed components
            # (the result's own Laplace report) withheld, set to 0
            # (its uninformed components take the KF's own estimate where the KF resolves them,
            # else 0: the result file kfjax calibrate writes, read by BiasCompensation)
            rep = jacobian_diagnostics(Problem(data=data, config=cfg),
                                       np.asarray(t3["runs"][run]["x"]))
            uninformed[name] = rep["uninformed"]
            b = biases[name]
            comp = BiasCompensation.from_estimate({
                "method": run, "gyro_bias_deg_per_h": b[:3].tolist(),
                "accel_bias_ug": b[3:].tolist(), "uninformed": rep["uninformed"],
                "kf_estimate": kf_estimate})
            biases[f"{name} (as applied)"] = np.r_[comp.gyro_bias_deg_per_h, comp.accel_bias_ug]
            from_kf[name] = list(comp.from_kf)
            print(f"nav8h: {name}: uninformed {', '.join(rep['uninformed']) or 'none'}; "
                  f"the KF's own estimate for {', '.join(comp.from_kf) or 'none'}", flush=True)
    sim = {k: v for k, v in scale.items() if k != "kf_rate_hz"}
    sim["navigation_duration_s"] = hours * 3600.0
    print(f"nav8h: simulating {hours:g} h at {sim['rate_hz']:g} Hz", flush=True)
    nav = kfjax.simulate_paper(200_003, errors=IMUS[imu](0), **sim)[1]
    decimation = max(1, round(nav.rate_hz / nav_rate_hz))
    config = StrapdownConfig(decimation=decimation)
    out = {"duration_h": hours, "imu": imu, "rate_hz": nav.rate_hz,
           "nav_rate_hz": nav.rate_hz / decimation, "init": "truth", "spacing_s": spacing_s,
           "log": "independent of Table 3's (simulate_paper seed 200003, the same IMU errors "
                  "as Table 3's seed 0: same turn-on biases, new white noise and drift)",
           "estimates": {}}
    for name, x in biases.items():
        comp = BiasCompensation(gyro_bias_deg_per_h=tuple(map(float, x[:3])),
                                accel_bias_ug=tuple(map(float, x[3:])))
        hist, summary = navigate_log(nav, init="truth", biases=comp, config=config)
        t = np.asarray(hist.t_s)
        pos, vel = np.asarray(hist.pos_en_m), np.asarray(hist.vel_enu_m_per_s)
        step = max(1, round(spacing_s / (t[1] - t[0])))
        idx = np.unique(np.r_[0, np.arange(step - 1, t.size, step), t.size - 1])
        base = name.removesuffix(" (as applied)")
        out["estimates"][name] = {
            "gyro_bias_deg_per_h": x[:3].tolist(), "accel_bias_ug": x[3:].tolist(),
            **({"uninformed": uninformed[base]} if base in uninformed else {}),
            **({"withheld": [n for n in uninformed[base] if n not in from_kf[base]],
                "from_kf_estimate": from_kf[base]} if name != base else {}),
            "horizontal_rmse_m": summary.horizontal_rmse_m,
            "peak": {"vel_east_m_per_s": float(np.max(np.abs(vel[:, 0]))),
                     "vel_north_m_per_s": float(np.max(np.abs(vel[:, 1]))),
                     "pos_east_m": float(np.max(np.abs(pos[:, 0]))),
                     "pos_north_m": float(np.max(np.abs(pos[:, 1]))),
                     "horizontal_m": summary.horizontal_max_m},
            "series": {"t_s": t[idx].tolist(), "vel_east_m_per_s": vel[idx, 0].tolist(),
                       "vel_north_m_per_s": vel[idx, 1].tolist(),
                       "pos_east_m": pos[idx, 0].tolist(), "pos_north_m": pos[idx, 1].tolist()}}
        print(f"nav8h: {name} RMSE {summary.horizontal_rmse_m:.1f} m", flush=True)
    return out


if __name__ == "__main__":
    sys.exit(main())
