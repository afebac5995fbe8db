"""The Earth-rate measurement against the paper's velocity-only KF, case by case, over seeds.

For each case (simulated, truth kept for scoring only; the KF's noise from the data, as a user's
default) both measurement sets calibrate the same logs:

- ``z-turn``: one continuous two-position log, 180 deg about z (the paper's turntable);
- ``y-turn``: the same about y (a horizontal axis);
- ``x-up-x-down``: two separate static logs, x axis up then down (``--rotation y,180``);
- ``one-position``: two static stretches with no turn between them (nothing to separate).

Per case and measurement set: the rms over seeds of each component's error (truth units), the
fraction of resolved (seed, component) pairs within 3 sigma, which components are resolved, and
for ``x-up-x-down`` the vertical gyro (x) against the analytic two-position estimate in units of
the KF's sigma.  A case is *worse* with the Earth rate when a component resolved by both has a
larger rms error, or the 3-sigma fraction drops.

    python benchmarks/bench_earth_rate.py [--seeds N] [--json OUT.json]

(default ``benchmarks/results/bench_earth_rate.json``; 10 seeds take a few minutes on 2 cores).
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

NAMES = ("eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z")
CASES = ("z-turn", "y-turn", "x-up-x-down", "one-position")
MEASUREMENTS = ("velocity", "velocity+earth-rate")


def _case_logs(case: str, seed: int, quick: bool):
    import numpy as np

    from kfjax.sim import ImuErrorModel, simulate_static, simulate_two_position

    rng = np.random.default_rng(1000 + seed)
    gb = tuple(rng.normal(size=3) * 0.01)  # deg/h: a navigation-grade IMU
    ab = tuple(rng.normal(size=3) * 50.0)  # micro-g
    err = ImuErrorModel(gyro_bias_deg_per_h=gb, accel_bias_ug=ab, arw_deg_per_sqrt_h=2e-3,
                        vrw_ug_per_sqrt_hz=10.0)
    static_s = 120.0 if quick else 300.0
    truth = np.concatenate([gb, ab])
    if case in ("z-turn", "y-turn"):
        log = simulate_two_position(errors=err, seed=seed, static1_s=static_s, rotation_s=18.0,
                                    static2_s=static_s, rotation_axis=case[0])
        return [log], None, truth
    roll = (90.0, -90.0) if case == "x-up-x-down" else (0.0, 0.0)
    logs = [simulate_static(errors=err, seed=10 * seed + k, duration_s=static_s,
                            roll_deg=roll[k], heading_deg=20.0) for k in range(2)]
    rot = [("y", 180.0)] if case == "x-up-x-down" else [("z", 0.0)]
    return logs, rot, truth


def run_case(case: str, seeds, quick: bool) -> dict:
    import numpy as np

    from kfjax.core.errors import KfjaxWarning
    from kfjax.filter.two_position import calibrate_analytic, calibrate_kf

    per = {m: {"error": [], "sigma": [], "resolved": []} for m in MEASUREMENTS}
    analytic_x, truth_x = [], []
    for seed in seeds:
        logs, rot, truth = _case_logs(case, seed, quick)
        truth_x.append(float(truth[0]))
        if case == "x-up-x-down":
            analytic_x.append(float(calibrate_analytic(logs, rot).gyro_bias_deg_per_h[0]))
        for m in MEASUREMENTS:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", KfjaxWarning)
                est = calibrate_kf(logs, rotations=rot, kf_rate_hz=10.0, measurements=m)
            d = est.to_dict()
            per[m]["error"].append((est.x_scaled - truth).tolist())
            per[m]["sigma"].append([np.nan if v is None else v for v in
                                    d["gyro_bias_sigma_deg_per_h"] + d["accel_bias_sigma_ug"]])
            per[m]["resolved"].append([d["resolution"][n] == "resolved" for n in NAMES])
    out = {}
    for m in MEASUREMENTS:
        e, s = np.asarray(per[m]["error"]), np.asarray(per[m]["sigma"])
        r = np.asarray(per[m]["resolved"])
        within = (np.abs(e) <= 3.0 * s) | ~r
        out[m] = {
            "rms_error": dict(zip(NAMES, np.sqrt(np.mean(e**2, axis=0)).tolist(), strict=True)),
            "mean_sigma": dict(zip(NAMES, np.nanmean(s, axis=0).tolist(), strict=True)),
            "resolved_fraction": dict(zip(NAMES, r.mean(axis=0).tolist(), strict=True)),
            "within_3sigma_of_resolved": float(within[r].mean()) if r.any() else None,
            "per_seed_error": e.tolist(),
        }
        if case == "x-up-x-down":
            kf_x = e[:, 0] + np.asarray(truth_x)
            out[m]["vertical_gyro_minus_analytic_over_sigma"] = (
                (kf_x - np.asarray(analytic_x)) / s[:, 0]).tolist()
    both = [n for i, n in enumerate(NAMES)
            if out["velocity"]["resolved_fraction"][n] == 1.0
            and out["velocity+earth-rate"]["resolved_fraction"][n] == 1.0]
    worse = [n for n in both if out["velocity+earth-rate"]["rms_error"][n]
             > 1.2 * out["velocity"]["rms_error"][n]]
    w_v = out["velocity"]["within_3sigma_of_resolved"]
    w_e = out["velocity+earth-rate"]["within_3sigma_of_resolved"]
    out["earth_rate_worse_components"] = worse
    out["earth_rate_worse"] = bool(worse) or (w_v is not None and w_e is not None
                                              and w_e < min(w_v, 0.95))
    return out


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--quick", action="store_true", help="120 s static positions (300 s default)")
    ap.add_argument("--json", default=str(HERE / "results" / "bench_earth_rate.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax  # noqa: F401 - sets the whole-loop option before jax starts

    t0 = time.perf_counter()
    cases = {}
    for case in CASES:
        t = time.perf_counter()
        cases[case] = run_case(case, range(args.seeds), args.quick)
        cases[case]["wall_s"] = time.perf_counter() - t
        print(f"[bench_earth_rate] {case}: {cases[case]['wall_s']:.0f} s", file=sys.stderr)
    report = {
        "benchmark": "earth_rate",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "config": {"seeds": args.seeds, "quick": args.quick, "kf_rate_hz": 10.0,
                   "imu": "gyro bias N(0, 0.01 deg/h), accel N(0, 50 micro-g), ARW 2e-3 "
                          "deg/sqrt(h), VRW 10 micro-g/sqrt(Hz), 100 Hz; KF noise from the data"},
        "cases": cases,
        "earth_rate_never_worse": not any(c["earth_rate_worse"] for c in cases.values()),
        "run_s": time.perf_counter() - t0,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(f"{'case':<14}{'measurements':<22}" + "".join(f"{n:>10}" for n in NAMES)
          + f"{'3-sigma':>9}")
    for case, c in cases.items():
        for m in MEASUREMENTS:
            r = c[m]
            cells = "".join(
                f"{r['rms_error'][n]:>9.4g}{'*' if r['resolved_fraction'][n] == 1.0 else ' '}"
                for n in NAMES)
            w = r["within_3sigma_of_resolved"]
            print(f"{case:<14}{m:<22}{cells}{'-' if w is None else f'{w:.2f}':>9}")
        if case == "x-up-x-down":
            v = c["velocity+earth-rate"]["vertical_gyro_minus_analytic_over_sigma"]
            print(f"  x-up-x-down, Earth rate: vertical gyro - analytic, in sigma: max "
                  f"|{max(abs(a) for a in v):.2f}|")
    print("rms error per component (deg/h, micro-g); * resolved in every seed; "
          f"Earth rate never worse: {report['earth_rate_never_worse']}")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
