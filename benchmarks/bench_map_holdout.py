"""``map`` against the calibration KF, held out, over seeds, on a same-attitude and a rolled log.

For each seed (:func:`kfjax.holdout_study`, the quick scale of :data:`kfjax.studies.study.QUICK_SCALE`,
the paper's IMU: biases drawn per seed, its white noise; the KF told that noise with the spec bias
priors) the calibration KF and the ``map`` fit (the KF's estimate and covariance as the prior, the
navigation log's residuals as the data) calibrate the biases on one two-position log and one
navigation log; a second navigation log of the same IMU with independent noise is then navigated
with each method's biases.  Two held-out logs: at the fitted log's own attitude ((0, 0, 0)) and
rolled by 90 deg (:data:`kfjax.studies.study.HOLDOUT_ATTITUDE_DEG`), where the biases the fitted
log cannot see act too.

Reported per held-out attitude: the mean and median held-out RMSE of each method, the number of
seeds on which ``map`` is no worse than the KF, a paired test of the mean difference (``map`` no
worse when the mean of ``map - kf`` is not above twice its standard error), and per component the
rms over seeds of ``map - kf`` and of each method's error against the truth: where the log informs
a direction the KF does not (the vertical gyro of a turn about the vertical), ``map`` differs from
the KF and should be nearer the truth there.

    python benchmarks/bench_map_holdout.py [--seeds 10] [--json OUT.json]

Each twice: with the zero-velocity noise of F's calibration pass (PSINS' 0.01 m/s at 100 Hz:
``cases``) and with the calibration KF's default ``auto`` (``cases_vel_noise_auto``, whose sigma
are consistent, so ``map``'s prior is the KF's actual uncertainty rather than an upper bound).

(``benchmarks/results/map_holdout.json``; about 8 minutes for 10 seeds on 2 cores).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

COMPONENTS = ("eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")


def _compare(study: dict) -> dict:
    import numpy as np

    kf, mp = study["per_seed"]["kf"], study["per_seed"]["map"]
    d = np.asarray(mp["holdout_m"]) - np.asarray(kf["holdout_m"])
    se = float(np.std(d, ddof=1) / np.sqrt(len(d))) if len(d) > 1 else float("inf")
    diff_b = np.asarray(mp["biases"]) - np.asarray(kf["biases"])
    return {
        "mean_holdout_m": {"kf": float(np.mean(kf["holdout_m"])),
                           "map": float(np.mean(mp["holdout_m"]))},
        "median_holdout_m": {"kf": float(np.median(kf["holdout_m"])),
                             "map": float(np.median(mp["holdout_m"]))},
        "seeds_map_no_worse": int(np.sum(d <= 0.0)),
        "n_seeds": len(d),
        "mean_diff_map_minus_kf_m": float(np.mean(d)),
        "mean_diff_se_m": se,
        "map_no_worse": bool(np.mean(d) <= 2.0 * se),
        "rms_map_minus_kf": dict(zip(COMPONENTS, np.sqrt(np.mean(diff_b**2, axis=0)).tolist())),
        "rms_error_vs_truth": {m: dict(zip(COMPONENTS, study["summary"][m]["rms_error"]))
                               for m in ("kf", "map")},
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", default=str(HERE / "results" / "map_holdout.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax
    from kfjax.studies.study import HOLDOUT_ATTITUDE_DEG, QUICK_SCALE

    t0 = time.perf_counter()
    by_rule = {}
    for rule in (0.01, "auto"):
        cases = by_rule[rule] = {}
        for name, att in (("same-attitude", (0.0, 0.0, 0.0)), ("rolled", HOLDOUT_ATTITUDE_DEG)):
            t1 = time.perf_counter()
            st = kfjax.holdout_study(range(args.seeds), imu="paper", scale=dict(QUICK_SCALE),
                                     methods=("kf", "map"), holdout_attitude_deg=att,
                                     vel_noise_m_per_s=rule)
            cases[name] = {"holdout_attitude_deg": list(att), **_compare(st),
                           "per_seed": {m: st["per_seed"][m] for m in ("kf", "map")},
                           "run_s": time.perf_counter() - t1}
            print(f"{name} (zero-velocity noise {rule}): {time.perf_counter() - t1:.0f} s",
                  flush=True)
    report = {
        "benchmark": "map_holdout",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "config": {"seeds": args.seeds, "imu": "paper", "scale": dict(QUICK_SCALE),
                   "methods": ["kf", "map"], "bias_prior": "spec",
                   "vel_noise": {"cases": "0.01 m/s at 100 Hz (F's default, PSINS')",
                                 "cases_vel_noise_auto": "auto, R = (0.05 VRW)^2 T (the "
                                                         "calibration KF's default)"}},
        "units": "RMSE m; biases and errors deg/h (eps), micro-g (nab)",
        "cases": by_rule[0.01],
        "cases_vel_noise_auto": by_rule["auto"],
        "run_s": time.perf_counter() - t0,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    for rule, cases in by_rule.items():
        print(f"\nzero-velocity noise {rule}")
        print(f"{'held-out log':<15}{'KF mean m':>11}{'map mean m':>12}{'map<=KF seeds':>15}"
              f"{'map no worse (paired)':>23}")
        for name, c in cases.items():
            print(f"{name:<15}{c['mean_holdout_m']['kf']:>11.3f}"
                  f"{c['mean_holdout_m']['map']:>12.3f}"
                  f"{c['seeds_map_no_worse']:>9d} / {c['n_seeds']:<3d}"
                  f"{str(c['map_no_worse']):>23}")
        print("rms over seeds per component (deg/h, micro-g), same-attitude case:")
        print(f"  {'':<28}" + "".join(f"{k:>9}" for k in COMPONENTS))
        c = cases["same-attitude"]
        rows = [("map - kf", c["rms_map_minus_kf"]),
                ("kf error vs truth", c["rms_error_vs_truth"]["kf"]),
                ("map error vs truth", c["rms_error_vs_truth"]["map"])]
        for label, r in rows:
            print(f"  {label:<28}" + "".join(f"{r[k]:>9.4f}" for k in COMPONENTS))
    print(f"({args.seeds} seeds, {report['run_s']:.0f} s; {args.json})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
