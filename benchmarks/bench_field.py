"""Field-test benchmark (issue 10): the checks too long for the suite.

1. pyins' sine-velocity case for the full hour at 100 Hz (increment and rate input; pyins'
   thresholds 0.1 m and 10 m);
2. inverse then forward strapdown, error-free, of every field scenario including the 8 h
   field-long drive (bound asked: 1e-2 m);
3. the field study (kfjax.studies.field_study.field_study) over >= 5 seeds when --study is given.

Writes benchmarks/results/bench_field.json (and field_study.json with --study).
Run: PYTHONPATH=$PWD python benchmarks/bench_field.py [--study] [--seeds 5]
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "tests"))


def inverse_forward(name):
    import jax
    import jax.numpy as jnp

    from kfjax.sim import field_profile, inverse_strapdown, trajectory_from_profile
    from kfjax.nav.strapdown import navigate_jit, static_state

    t = time.perf_counter()
    tr = trajectory_from_profile(field_profile(name))
    dth, dv = inverse_strapdown(tr)
    t_inv = time.perf_counter() - t
    with jax.enable_x64(True):
        s0 = static_state(tr.C_bn(slice(0, 1))[0], tr.lat_rad[0], tr.lon_rad[0], tr.height_m)
        t = time.perf_counter()
        _, h = navigate_jit(jnp.asarray(dth), jnp.asarray(dv), 1.0 / tr.rate_hz, s0)
        pos = np.asarray(h.pos_en_m)
        t_nav = time.perf_counter() - t
    return {"samples": tr.n_samples, "distance_m": tr.distance_m(),
            "max_speed_m_per_s": float(tr.speed_m_per_s.max()),
            "max_position_error_m": float(np.abs(pos - tr.offset_en_m()[1:]).max()),
            "max_velocity_error_m_per_s": float(np.abs(np.asarray(h.vel_enu_m_per_s)
                                                       - tr.vel_enu_m_per_s[1:]).max()),
            "trajectory_and_inverse_s": t_inv, "forward_s": t_nav}


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--study", action="store_true")
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--study-only", action="store_true")
    args = ap.parse_args()
    if args.study_only:
        return study(args.seeds)
    import _pyins_sine

    from kfjax.sim import FIELD_SCENARIOS

    out = {"pyins_sine_velocity_1h_100hz": {}, "inverse_forward": {}}
    for st in ("increment", "rate"):
        t = time.perf_counter()
        r = _pyins_sine.run(3600.0, st)
        r["wall_s"] = time.perf_counter() - t
        out["pyins_sine_velocity_1h_100hz"][st] = r
        print("pyins", st, r, flush=True)
    for name in FIELD_SCENARIOS:
        out["inverse_forward"][name] = r = inverse_forward(name)
        print(name, r, flush=True)
    path = os.path.join(HERE, "results", "bench_field.json")
    with open(path, "w") as f:
        json.dump(out, f, indent=1)
    if args.study:
        study(args.seeds)


def study(n_seeds):
    """The field study seed by seed; the JSON is rewritten after every seed (a cut-short run still
    leaves the seeds done)."""
    from kfjax.studies.field_study import field_study, field_tables, format_tables

    res = None
    for seed in range(n_seeds):
        t = time.perf_counter()
        r = field_study([seed], progress=lambda m: print(m, flush=True))
        if res is None:
            res = r
        else:
            res["seeds"] += r["seeds"]
            res["per_seed"] += r["per_seed"]
            res["tables"] = field_tables(res["per_seed"], res["methods"])
        print(f"seed {seed}: {time.perf_counter() - t:.0f} s", flush=True)
        with open(os.path.join(HERE, "results", "field_study.json"), "w") as f:
            json.dump(res, f, indent=1)
    print(format_tables(res["tables"]))


if __name__ == "__main__":
    main()
