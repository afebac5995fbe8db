"""The calibration KF on continuous two-position logs turning about x, y, z and a skew axis, at KF
rates from 1 Hz to the IMU rate: the figures behind ``tests/test_turn_matrix.py``.

Each for two variants of the filter: ``calibrate``'s default (the latched linearisation,
``linearise="nominal"``, and one relinearisation: a second pass started from the first's estimate,
the prior's pull towards it removed; :mod:`kfjax.filter.kalman`) under the plain keys, and the
single pass of the paper and of F's calibration pass (``..._single_pass``; linearised at the
estimate where noise-free, the latched default where noisy).

1. Noise-free (biases 0.01, -0.02, 0.015 deg/h and 100, -50, 80 micro-g, no noise; the KF told
   of almost none: ARW 1e-6 deg/sqrt(h), VRW 0.01 micro-g/sqrt(Hz), zero-velocity noise 1e-4 m/s):
   per axis and KF rate, the largest error of the components the turn separates (those off the
   rotation axis; all six for the skew axis), gyro (deg/h) and accelerometer (micro-g), and
   whether every one of them is resolved (sigma below 1% of the prior).  The issue's bar: 1e-4
   deg/h and 0.1 micro-g.
2. Noisy (the PSINS IMU: ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz); biases drawn per seed,
   0.01 deg/h and 100 micro-g; the KF told that noise): per axis and KF rate, over ``--seeds``
   seeds, the resolved components (sigma <= 0.5 prior), the fraction of them within 3 sigma of
   the truth, the largest |z| and the rms z.

The PSINS demo geometry: 140 s static, a 20 s turn of 180 deg, 140 s static, 100 Hz.

    python benchmarks/bench_turn_matrix.py [--seeds 10] [--json OUT.json]

(default ``benchmarks/results/bench_turn_matrix.json``; a few minutes on 2 cores).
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

AXES = ("x", "y", "z", (1.0, -2.0, 0.5))
KF_RATES_HZ = (1.0, 10.0, 50.0, None)  # None: every IMU sample
GYRO_DPH = (0.01, -0.02, 0.015)
ACCEL_UG = (100.0, -50.0, 80.0)
PRIOR = (0.1,) * 3 + (1000.0,) * 3  # KalmanNoise.from_human's bias priors (deg/h, micro-g)
TIGHT = dict(arw_deg_per_sqrt_h=1e-6, vrw_ug_per_sqrt_hz=0.01, vel_noise_m_per_s=1e-4)


def _run(log, noise, kf_rate_hz, linearise, relinearisations=1):
    import numpy as np

    from kfjax.core.rotation import dcm_from_euler_np
    from kfjax.core.units import DEG, DEG_PER_H, UG
    from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for
    from kfjax.filter.kalman import KalmanConfig, kalman_filter_jit

    d = kf_decimation_for(log.rate_hz, kf_rate_hz)
    r, p, h = log.truth.initial_roll_pitch_heading_deg
    data = cal_data_from_logs(log, d, dcm_from_euler_np(r * DEG, p * DEG, h * DEG))
    res = kalman_filter_jit(data, noise, KalmanConfig(kf_decimation=d, linearise=linearise,
                                                      relinearisations=relinearisations))
    est = np.r_[np.asarray(res.gyro_bias_rad_per_s) / DEG_PER_H,
                np.asarray(res.accel_bias_m_per_s2) / UG]
    sig = np.r_[np.asarray(res.gyro_bias_sigma_rad_per_s) / DEG_PER_H,
                np.asarray(res.accel_bias_sigma_m_per_s2) / UG]
    return est, sig, int(res.bad_step)


def _separated(axis):
    import numpy as np

    off = np.array([c != axis for c in "xyz"]) if isinstance(axis, str) else np.ones(3, bool)
    return np.r_[off, off]


#: The filter variants: calibrate's default (the latched linearisation, one relinearisation) and
#: the single pass (the paper's; F's calibration pass), linearised at the estimate where noise-free.
VARIANTS = {"": ("nominal", 1), "_single_pass": ("estimated", 0)}


def run(seeds) -> dict:
    import numpy as np

    from kfjax import ImuErrorModel, KalmanNoise, simulate_two_position

    prior = np.asarray(PRIOR)
    truth = np.r_[GYRO_DPH, ACCEL_UG]
    tight = KalmanNoise.from_human(**TIGHT)
    noisy = KalmanNoise.from_human(arw_deg_per_sqrt_h=1e-4, vrw_ug_per_sqrt_hz=1.0)
    out = {f"noise_free{v}": {} for v in VARIANTS} | {f"noisy{v}": {} for v in VARIANTS}
    for axis in AXES:
        key = axis if isinstance(axis, str) else "skew(1,-2,0.5)"
        log = simulate_two_position(rotation_axis=axis, seed=0, rate_hz=100.0,
                                    errors=ImuErrorModel(gyro_bias_deg_per_h=GYRO_DPH,
                                                         accel_bias_ug=ACCEL_UG))
        sep = _separated(axis)
        for variant, (linearise, relin) in VARIANTS.items():
            for rate in KF_RATES_HZ:
                rk = "imu" if rate is None else f"{rate:g}"
                est, sig, bad = _run(log, tight, rate, linearise, relin)
                err = np.abs(est - truth)
                out[f"noise_free{variant}"][f"{key}@{rk}"] = {
                    "axis": key, "kf_rate_hz": 100.0 if rate is None else rate,
                    "linearise": linearise, "relinearisations": relin,
                    "separated": [n for n, s in zip(NAMES, sep) if s],
                    "max_gyro_error_deg_per_h": float(err[:3][sep[:3]].max()),
                    "max_accel_error_ug": float(err[3:][sep[3:]].max()),
                    "all_separated_resolved": bool(np.all(sig[sep] < 0.01 * prior[sep])),
                    "within_bar": bool(err[:3][sep[:3]].max() <= 1e-4
                                       and err[3:][sep[3:]].max() <= 0.1),
                    "bad_step": bad}
                print(f"noise-free{variant:<13}{key:>14} KF {rk:>4} Hz: gyro "
                      f"{err[:3][sep[:3]].max():.2e} deg/h, accel {err[3:][sep[3:]].max():.2e} "
                      "micro-g", flush=True)
        for variant, (_, relin) in VARIANTS.items():
            for rate in (1.0, 10.0, None):
                rk = "imu" if rate is None else f"{rate:g}"
                z = []
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    for seed in seeds:
                        rng = np.random.default_rng(1000 + seed)
                        gb, ab = rng.normal(0.0, 0.01, 3), rng.normal(0.0, 100.0, 3)
                        errors = ImuErrorModel(gyro_bias_deg_per_h=tuple(gb),
                                               accel_bias_ug=tuple(ab), arw_deg_per_sqrt_h=1e-4,
                                               vrw_ug_per_sqrt_hz=1.0)
                        lg = simulate_two_position(rotation_axis=axis, errors=errors, seed=seed,
                                                   rate_hz=100.0)
                        est, sig, _ = _run(lg, noisy, rate, "nominal", relin)
                        res = sig <= 0.5 * prior
                        z.extend(((est - np.r_[gb, ab]) / sig)[res])
                z = np.abs(np.asarray(z))
                out[f"noisy{variant}"][f"{key}@{rk}"] = {
                    "axis": key, "kf_rate_hz": 100.0 if rate is None else rate,
                    "linearise": "nominal", "relinearisations": relin,
                    "seeds": len(seeds), "resolved_components": int(z.size),
                    "within_3sigma_fraction": float(np.mean(z <= 3.0)),
                    "max_abs_z": float(z.max()), "rms_z": float(np.sqrt(np.mean(z**2)))}
                print(f"noisy{variant:<18}{key:>14} KF {rk:>4} Hz: {z.size} resolved, "
                      f"{np.mean(z <= 3):.3f} within 3 sigma, max |z| {z.max():.2f}", flush=True)
    return out


NAMES = ("eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_turn_matrix.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax  # noqa: F401 - sets the whole-loop option before jax starts

    t0 = time.perf_counter()
    res = run(range(args.seeds))
    report = {
        "benchmark": "turn_matrix",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "config": {"seeds": args.seeds, "imu_rate_hz": 100.0,
                   "geometry": "140 s static, 20 s 180 deg turn, 140 s static",
                   "noise_free_bar": {"gyro_deg_per_h": 1e-4, "accel_ug": 0.1},
                   "noisy_imu": "ARW 1e-4 deg/sqrt(h), VRW 1 micro-g/sqrt(Hz)",
                   "resolved": "posterior sigma <= 0.5 prior"},
        **res,
        "noise_free_all_within_bar": all(r["within_bar"] for r in res["noise_free"].values()),
        "noise_free_single_pass_all_within_bar": all(
            r["within_bar"] for r in res["noise_free_single_pass"].values()),
        "run_s": time.perf_counter() - t0,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    single = res["noise_free_single_pass"]
    print(f"\n{'noise-free':<24}{'gyro deg/h':>12}{'accel ug':>12}  resolved  within bar"
          f"   (single pass: gyro, accel)")
    for k, r in res["noise_free"].items():
        print(f"{k:<24}{r['max_gyro_error_deg_per_h']:>12.2e}{r['max_accel_error_ug']:>12.2e}"
              f"  {str(r['all_separated_resolved']):>8}  {str(r['within_bar']):>9}"
              f"   ({single[k]['max_gyro_error_deg_per_h']:.2e}, "
              f"{single[k]['max_accel_error_ug']:.2e})")
    for variant in VARIANTS:
        print(f"\n{'noisy' + variant:<24}{'resolved':>9}{'in 3 sigma':>12}{'max |z|':>9}"
              f"{'rms z':>7}")
        for k, r in res["noisy" + variant].items():
            print(f"{k:<24}{r['resolved_components']:>9}{r['within_3sigma_fraction']:>12.3f}"
                  f"{r['max_abs_z']:>9.2f}{r['rms_z']:>7.2f}")
    print(f"({args.seeds} seeds, {report['run_s']:.0f} s; {args.json})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
