"""The calibration KF's zero-velocity measurement noise: PSINS' fixed tolerance (0.01 m/s at
100 Hz) against the rule ``--vel-noise auto``, the default (a twentieth of the velocity noise the
VRW puts into one KF step, ``R = (0.05 VRW)^2 T``), on simulated two-position logs with the noise
taken from the data, and on the shipped real logs.

Simulated (the navigation-grade IMU of ``kfjax simulate two-position``: biases drawn per seed, its
white noise; continuous logs turning 180 deg about x, y and z; KF at 1, 10 and 50 Hz; both
measurement sets; one relinearisation, ``calibrate``'s default; the initial attitude the truth;
the KF's noise from the data's static stretches, as ``calibrate`` takes it): per case and rule,
over ``--seeds`` seeds, the mean NIS against its 95 % bounds (pooled over the seeds), the verdicts,
the resolved components (sigma <= 0.25 prior, ``calibrate``'s rule), the fraction of them within 3 sigma of the truth and
their rms z (1 for a filter whose sigma can be believed; well below 1 for a conservative one), the
rms error against the truth, and the largest change of an estimate between the rules in units of
the fixed rule's sigma.

Real (``kfjax.datasets``: the PSINS ring-laser-gyro log and the imucal Ferraris six-position
pair, where shipped): mean NIS, verdict and estimates under each rule.

    python benchmarks/bench_zupt_noise.py [--seeds 10] [--json OUT.json]

(default ``benchmarks/results/bench_zupt_noise.json``; about 10 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

AXES = ("x", "y", "z")
KF_RATES_HZ = (1.0, 10.0, 50.0)
MEASUREMENTS = ("velocity", "velocity+earth-rate")
RULES = {"fixed": 0.01, "auto": "auto"}
NAMES = ("eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")


def _calibrate(logs, rule, kf_rate_hz, measurements, init):
    import numpy as np

    from kfjax.filter.kf_noise import choose_kalman_noise
    from kfjax.filter.two_position import calibrate_kf

    noise, info = choose_kalman_noise(logs, kf_rate_hz=kf_rate_hz, vel_noise_m_per_s=rule)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        est = calibrate_kf(logs, init=init, noise=noise, noise_info=info, kf_rate_hz=kf_rate_hz,
                           measurements=measurements)
    c = est.consistency
    res = est.extra["result"]
    return {
        "estimate": np.r_[est.gyro_bias_deg_per_h, est.accel_bias_ug],
        "sigma": np.r_[est.gyro_bias_sigma_deg_per_h, est.accel_bias_sigma_ug],
        "ratio": np.asarray(est.sigma_over_prior),
        "nis_sum": float(res.nis_sum), "n_updates": int(res.n_updates),
        "verdict": c.verdict, "nis_mean": c.nis_mean,
        "vel_noise_m_per_s": info["vel_noise_m_per_s"],
    }


def _rms_resolved(err, resolved) -> dict:
    """Per component, the rms error over the seeds where it is resolved (None where never)."""
    import numpy as np

    e, m = np.asarray(err), np.asarray(resolved)
    return {n: (float(np.sqrt(np.mean(e[m[:, i], i] ** 2))) if m[:, i].any() else None)
            for i, n in enumerate(NAMES)}


def simulated(seeds) -> dict:
    import numpy as np

    from kfjax import simulate_two_position
    from kfjax.core.units import DEG_PER_H, UG
    from kfjax.filter.consistency import nis_bounds
    from kfjax.filter.two_position import RESOLVED_SIGMA_RATIO
    from kfjax.sim._static import navigation_grade_error_model

    out = {}
    logs = {(a, s): simulate_two_position(rotation_axis=a, seed=s, rate_hz=100.0,
                                          errors=navigation_grade_error_model(seed=s))
            for a in AXES for s in seeds}
    for meas in MEASUREMENTS:
        for axis in AXES:
            for rate in KF_RATES_HZ:
                key = f"{meas}/{axis}@{rate:g}"
                case = {}
                runs = {}
                for rule, value in RULES.items():
                    z, err, res_mask, verdicts, nis, n = [], [], [], [], 0.0, 0
                    runs[rule] = []
                    for s in seeds:
                        lg = logs[(axis, s)]
                        truth = np.r_[np.asarray(lg.truth.gyro_bias_rad_per_s) / DEG_PER_H,
                                      np.asarray(lg.truth.accel_bias_m_per_s2) / UG]
                        r = _calibrate(lg, value, rate, meas, "truth")
                        runs[rule].append(r)
                        resolved = r["ratio"] <= RESOLVED_SIGMA_RATIO
                        zz = (r["estimate"] - truth) / r["sigma"]
                        z.extend(zz[resolved])
                        err.append(r["estimate"] - truth)
                        res_mask.append(resolved)
                        verdicts.append(r["verdict"])
                        nis += r["nis_sum"]
                        n += r["n_updates"]
                    z = np.abs(np.asarray(z))
                    lo, hi = nis_bounds(n)
                    case[rule] = {
                        "nis_mean": nis / n, "nis_bounds_95": [lo, hi],
                        "nis_pooled_within_bounds": bool(lo <= nis / n <= hi),
                        "verdicts": {v: verdicts.count(v) for v in sorted(set(verdicts))},
                        "resolved_components": int(z.size),
                        "within_3sigma_fraction": float(np.mean(z <= 3.0)) if z.size else None,
                        "rms_z": float(np.sqrt(np.mean(z**2))) if z.size else None,
                        "rms_error_resolved": _rms_resolved(err, res_mask),
                        "vel_noise_m_per_s_at_100hz": runs[rule][0]["vel_noise_m_per_s"],
                    }
                shift = max(float(np.max(np.abs(a["estimate"] - f["estimate"]) / f["sigma"]))
                            for a, f in zip(runs["auto"], runs["fixed"]))
                case["max_estimate_change_over_fixed_sigma"] = shift
                out[key] = case
                f, a = case["fixed"], case["auto"]
                print(f"{key:<32} NIS fixed {f['nis_mean']:8.4f} auto {a['nis_mean']:6.3f} "
                      f"[{a['nis_bounds_95'][0]:.3f}, {a['nis_bounds_95'][1]:.3f}]  rms z fixed "
                      f"{f['rms_z']:.2f} auto {a['rms_z']:.2f}  in 3 sigma "
                      f"{a['within_3sigma_fraction']:.3f}  shift {shift:.2f} sigma", flush=True)
    return out


def real() -> dict:
    from kfjax import datasets

    out = {}
    for name, loader in (("psins-lasergyro", datasets.psins_lasergyro),):
        try:
            logs = loader()
        except Exception as exc:  # noqa: BLE001 - a dataset not shipped is reported, not fatal
            out[name] = {"skipped": str(exc)}
            continue
        case = {}
        for rule, value in RULES.items():
            r = _calibrate(logs, value, 10.0, "velocity", None)
            case[rule] = {"nis_mean": r["nis_mean"], "verdict": r["verdict"],
                          "estimate": dict(zip(NAMES, r["estimate"].tolist())),
                          "sigma": dict(zip(NAMES, r["sigma"].tolist())),
                          "vel_noise_m_per_s_at_100hz": r["vel_noise_m_per_s"]}
            print(f"{name}: {rule}: NIS {r['nis_mean']:.3f} ({r['verdict']})", flush=True)
        out[name] = case
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_zupt_noise.json"))
    ap.add_argument("--no-real", action="store_true")
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax  # noqa: F401 - sets the whole-loop option before jax starts
    from kfjax.filter.two_position import RESOLVED_SIGMA_RATIO

    t0 = time.perf_counter()
    sim = simulated(range(args.seeds))
    rl = {} if args.no_real else real()
    report = {
        "benchmark": "zupt_noise",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "config": {"seeds": args.seeds, "imu": "navigation grade (kfjax simulate two-position)",
                   "geometry": "140 s static, 20 s 180 deg turn, 140 s static, 100 Hz",
                   "rules": {"fixed": "0.01 m/s at 100 Hz", "auto": "R = (0.05 VRW)^2 T"},
                   "noise": "from the data's static stretches", "init": "truth",
                   "relinearisations": 1, "resolved": f"posterior sigma <= {RESOLVED_SIGMA_RATIO:g} prior"},
        "simulated": sim,
        "real": rl,
        "run_s": time.perf_counter() - t0,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(f"({args.seeds} seeds, {report['run_s']:.0f} s; {args.json})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
