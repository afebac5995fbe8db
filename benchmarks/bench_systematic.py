"""The systematic-calibration KF over rotation schemes and seeds (issue 18 item 3, item 6).

For each built-in scheme of :func:`kfjax.sim.simulate_scheme` (two-position, six-position,
twelve-position, nineteen-position, turntable-3axis) and each model (``accel``: 21 states;
``full``: 27), every seed simulates an IMU with the biases, scale factors and misalignments drawn
per seed (gyro 0.01 deg/h, accelerometer 100 micro-g, scale 300 ppm, misalignment 30 arcsec,
1-sigma; ``accel`` without gyro scale and misalignment) and white noise (ARW 1e-3 deg/sqrt(h),
VRW 10 micro-g/sqrt(Hz)) at 20 Hz, and calibrates it with
:func:`kfjax.filter.systematic.calibrate_systematic` (noise from the data, initial attitude the
truth, KF at 10 Hz; at a 10 Hz IMU rate the strapdown's truncation during the 20 deg/s turns of
nineteen-position shows: one gyro misalignment of ten seeds at 4.4 sigma, measured).  ``full``'s
truth is mapped to its frame
(:func:`~kfjax.filter.systematic.lower_triangular_frame`).  Reported per scheme, model and
component: how many seeds call it resolved and the fraction of those within 3 sigma of the
truth; per scheme and model the resolved set (the components resolved in every seed), and on the
six-position scheme the agreement of the KF's accelerometer scale factors and misalignments with
the least-squares multi-position method (``|KF - LS| / sqrt(sigma_KF^2 + sigma_LS^2)``, max over
the resolved components and seeds).

    python benchmarks/bench_systematic.py [--seeds N] [--json OUT.json]

(default 10 seeds, ``benchmarks/results/systematic.json``; about 10 minutes on 2 cores).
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

SCHEMES = ("two-position", "six-position", "twelve-position", "nineteen-position",
           "turntable-3axis")
MODELS = ("accel", "full")
RATE_HZ = 20.0
KF_RATE_HZ = 10.0
SIGMA = dict(gyro_bias_deg_per_h=0.01, accel_bias_ug=100.0, scale_ppm=300.0,
             misalignment_arcsec=30.0)
NOISE = dict(arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=10.0)


def _draw(seed: int, model: str) -> dict:
    import numpy as np

    rng = np.random.default_rng(5000 + seed)
    e = dict(gyro_bias_deg_per_h=rng.normal(0, SIGMA["gyro_bias_deg_per_h"], 3),
             accel_bias_ug=rng.normal(0, SIGMA["accel_bias_ug"], 3),
             accel_scale_ppm=rng.normal(0, SIGMA["scale_ppm"], 3),
             accel_misalignment_arcsec=rng.normal(0, SIGMA["misalignment_arcsec"], 6))
    if model == "full":
        e["gyro_scale_ppm"] = rng.normal(0, SIGMA["scale_ppm"], 3)
        e["gyro_misalignment_arcsec"] = rng.normal(0, SIGMA["misalignment_arcsec"], 6)
    return {k: tuple(float(x) for x in v) for k, v in e.items()}


def _truth(e: dict, model: str) -> dict:
    """The truth as the model estimates it (full: in the accelerometer's frame)."""
    from kfjax.core.sensor_errors import error_matrix, split_error_matrix
    from kfjax.filter.systematic import lower_triangular_frame

    Kg = error_matrix(e.get("gyro_scale_ppm", (0,) * 3),
                      e.get("gyro_misalignment_arcsec", (0,) * 6))
    Ka = error_matrix(e["accel_scale_ppm"], e["accel_misalignment_arcsec"])
    if model == "full":
        Kg, Ka, _ = lower_triangular_frame(Kg, Ka)
    sg, mg = split_error_matrix(Kg)
    sa, ma = split_error_matrix(Ka)
    return {"gyro_bias_deg_per_h": e["gyro_bias_deg_per_h"], "accel_bias_ug": e["accel_bias_ug"],
            "gyro_scale_ppm": sg, "gyro_misalignment_arcsec": mg, "accel_scale_ppm": sa,
            "accel_misalignment_arcsec": ma}


#: result key -> (sigma key, observable key, component names)
KEYS = {
    "gyro_bias_deg_per_h": ("gyro_bias_sigma_deg_per_h", "observable_gyro",
                            ("eps_x", "eps_y", "eps_z")),
    "accel_bias_ug": ("accel_bias_sigma_ug", "observable_accel", ("nab_x", "nab_y", "nab_z")),
    "gyro_scale_ppm": ("gyro_scale_sigma_ppm", "observable_gyro_scale",
                       ("gyro_scale_x", "gyro_scale_y", "gyro_scale_z")),
    "accel_scale_ppm": ("accel_scale_sigma_ppm", "observable_accel_scale",
                        ("accel_scale_x", "accel_scale_y", "accel_scale_z")),
    "gyro_misalignment_arcsec": ("gyro_misalignment_sigma_arcsec", "observable_gyro_misalignment",
                                 tuple(f"gyro_mis_{n}" for n in
                                       ("xy", "xz", "yx", "yz", "zx", "zy"))),
    "accel_misalignment_arcsec": ("accel_misalignment_sigma_arcsec",
                                  "observable_accel_misalignment",
                                  tuple(f"accel_mis_{n}" for n in
                                        ("xy", "xz", "yx", "yz", "zx", "zy"))),
}


def run(seeds: int) -> dict:
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from kfjax.filter.multi_position import calibrate_multi_position
    from kfjax.filter.systematic import calibrate_systematic
    from kfjax.sim import ImuErrorModel, simulate_scheme

    results = []
    agreement = []
    for name in SCHEMES:
        for model in MODELS:
            t0 = time.perf_counter()
            comp: dict = {}
            resolved_all = None
            for seed in range(seeds):
                e = _draw(seed, model)
                log = simulate_scheme(name, errors=ImuErrorModel(**e, **NOISE), seed=seed,
                                      rate_hz=RATE_HZ)
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    d = calibrate_systematic(log, model=model, init="truth",
                                             kf_rate_hz=KF_RATE_HZ).to_dict()
                tr = _truth(e, model)
                res_here = set()
                for key, (skey, okey, names) in KEYS.items():
                    for nm, v, t, s, ok in zip(names, d[key], tr[key], d[skey], d[okey],
                                               strict=True):
                        c = comp.setdefault(nm, {"resolved": 0, "within_3_sigma": 0,
                                                 "max_abs_z": 0.0})
                        if ok and s:
                            z = abs(v - t) / s
                            c["resolved"] += 1
                            c["within_3_sigma"] += int(z <= 3.0)
                            c["max_abs_z"] = max(c["max_abs_z"], round(float(z), 3))
                            res_here.add(nm)
                resolved_all = res_here if resolved_all is None else resolved_all & res_here
                if name == "six-position" and model == "accel":
                    ls = calibrate_multi_position(log).to_dict()
                    for key, unit in (("accel_scale", "ppm"), ("accel_misalignment", "arcsec")):
                        a = np.asarray(d[f"{key}_{unit}"])
                        b = np.asarray(ls[f"{key}_{unit}"])
                        sa = np.asarray(d[f"{key}_sigma_{unit}"], float)
                        sb = np.asarray(ls[f"{key}_sigma_{unit}"], float)
                        ok = np.asarray(d[f"observable_{key}"])
                        r = np.abs(a - b) / np.sqrt(sa**2 + sb**2)
                        agreement.append({"seed": seed, "key": key,
                                          "max_ratio": float(np.max(r[ok])) if ok.any() else None,
                                          "kf_sigma": sa.tolist(), "ls_sigma": sb.tolist()})
            for c in comp.values():
                c["fraction_within_3_sigma"] = (c["within_3_sigma"] / c["resolved"]
                                                if c["resolved"] else None)
            order = [n for names in (v[2] for v in KEYS.values()) for n in names]
            results.append({"scheme": name, "model": model, "seeds": seeds,
                            "resolved_in_every_seed": [n for n in order if n in resolved_all],
                            "components": comp,
                            "wall_s": round(time.perf_counter() - t0, 1)})
            print(f"{name:<18} {model:<6} {results[-1]['wall_s']:7.1f} s", flush=True)
    return {"results": results, "kf_vs_least_squares_six_position": agreement}


def print_table(out: dict) -> None:
    for r in out["results"]:
        print(f"\n{r['scheme']} / {r['model']} ({r['seeds']} seeds): resolved in every seed: "
              f"{', '.join(r['resolved_in_every_seed']) or 'none'}")
        for nm, c in r["components"].items():
            if c["resolved"]:
                print(f"  {nm:<16} resolved {c['resolved']:>3}  within 3 sigma "
                      f"{c['fraction_within_3_sigma']:.2f}  max |z| {c['max_abs_z']:.2f}")
    ag = [a["max_ratio"] for a in out["kf_vs_least_squares_six_position"]
          if a["max_ratio"] is not None]
    if ag:
        print(f"\nsix-position, KF (accel) against least squares: max |KF - LS| / combined sigma "
              f"{max(ag):.2f} over {len(ag)} seed-keys")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--json", default=str(HERE / "results" / "systematic.json"))
    a = ap.parse_args()
    from _machine import machine_info

    t0 = time.perf_counter()
    out = run(a.seeds)
    out.update(benchmark="systematic", seeds=a.seeds, rate_hz=RATE_HZ, kf_rate_hz=KF_RATE_HZ,
               sigma=SIGMA, noise=NOISE,
               wall_s=round(time.perf_counter() - t0, 1), machine=machine_info(),
               date=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
               command="python benchmarks/bench_systematic.py --seeds " + str(a.seeds))
    print_table(out)
    Path(a.json).parent.mkdir(parents=True, exist_ok=True)
    Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    print(f"wrote {a.json}")


if __name__ == "__main__":
    main()
