"""Monte-Carlo of the two-position KF (:func:`kfjax.montecarlo_kf`): 1000 PSINS seeds by default.

Each seed: :func:`kfjax.simulate_psins_two_position` (100 Hz, 140 s static, a 180 deg turn about
z in 20 s, 140 s static; biases drawn per seed), the 12-state KF at 10 Hz with the truth's white
noise and initial attitude, batched with ``jax.vmap`` over ``--chunk`` seeds (sharded over all
devices).  Reported under the issue's names: ``montecarlo_within_3sigma`` (target >= 0.99),
``montecarlo_nonfinite`` (target 0), ``montecarlo_non_psd`` (target 0), the NEES mean with its
95 % chi-square bounds, the per-component error spread against the mean sigma, and the time taken
(simulation and KF separately; the first chunk's KF time includes compilation).  The NEES is
judged two-sided (``montecarlo_nees_verdict``: consistent, conservative or optimistic).  The
zero-velocity noise is the calibration KF's default, ``"auto"`` (from the VRW; the
``montecarlo_vel_auto_*`` keys repeat it), and the same seeds run again with PSINS' fixed 0.01 m/s
at 100 Hz (``vel_noise_m_per_s=0.01``, the default before): ``montecarlo_vel_fixed_*``, side by
side.

Also measured: the simulator's time per log (generation is ~15 ms a log, so the logs are made by
the simulator itself, seed by seed, one chunk at a time).

Usage: ``python benchmarks/bench_montecarlo.py [--seeds N] [--chunk C] [--json PATH]`` (default
``benchmarks/results/bench_montecarlo.json``); about 2 minutes on 2 cores for 1000 seeds.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=1000)
    ap.add_argument("--chunk", type=int, default=100)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_montecarlo.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax

    t = time.perf_counter()
    for s in range(10):
        kfjax.simulate_psins_two_position(10_000 + s)
    sim_per_log = (time.perf_counter() - t) / 10

    t0 = time.perf_counter()
    r = kfjax.montecarlo_kf(args.seeds, "psins", chunk=args.chunk)
    wall = time.perf_counter() - t0
    d = r.to_dict()
    auto = d  # the default is "auto"
    fixed = kfjax.montecarlo_kf(args.seeds, "psins", chunk=args.chunk,
                                vel_noise_m_per_s=0.01).to_dict()
    out = {
        "benchmark": "montecarlo",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "load_average": list(os.getloadavg()),
        "config": {"seeds": args.seeds, "chunk": args.chunk, "scenario": "psins",
                   "kf_rate_hz": d["kf_rate_hz"]},
        "montecarlo_within_3sigma": d["within_3sigma"],
        "montecarlo_nonfinite": d["nonfinite"],
        "montecarlo_non_psd": d["non_psd"],
        "montecarlo_nees_mean": d["nees_mean"],
        "montecarlo_nees_dof": d["nees_dof"],
        "montecarlo_nees_bounds_95": d["nees_bounds_95"],
        "montecarlo_nees_verdict": d["nees_verdict"],
        "montecarlo_vel_auto_within_3sigma": auto["within_3sigma"],
        "montecarlo_vel_auto_nees_mean": auto["nees_mean"],
        "montecarlo_vel_auto_nees_verdict": auto["nees_verdict"],
        "montecarlo_vel_auto_nonfinite": auto["nonfinite"],
        "montecarlo_vel_fixed_within_3sigma": fixed["within_3sigma"],
        "montecarlo_vel_fixed_nees_mean": fixed["nees_mean"],
        "montecarlo_vel_fixed_nees_verdict": fixed["nees_verdict"],
        "montecarlo_vel_fixed_nonfinite": fixed["nonfinite"],
        "per_component_vel_fixed": fixed["per_component"],
        "targets_met": {"within_3sigma>=0.99": d["within_3sigma"] >= 0.99,
                        "nonfinite==0": d["nonfinite"] == 0, "non_psd==0": d["non_psd"] == 0},
        "per_component": d["per_component"],
        "noise": d["noise"],
        "simulate_s_per_log": sim_per_log,
        "timing_s": dict(d["timing_s"], wall=wall),
        "seeds_per_s": args.seeds / wall,
    }
    print(f"{args.seeds} seeds in {wall:.1f} s (simulate {d['timing_s']['simulate']:.1f} s, "
          f"KF {d['timing_s']['kf']:.1f} s; {sim_per_log * 1e3:.1f} ms per simulated log)")
    print(f"within 3 sigma {d['within_3sigma']:.4f}  NEES {d['nees_mean']:.3f} "
          f"(dof {d['nees_dof']}, 95% bounds {d['nees_bounds_95'][0]:.3f}-"
          f"{d['nees_bounds_95'][1]:.3f}: {d['nees_verdict']})  nonfinite {d['nonfinite']}  "
          f"non-PSD {d['non_psd']}")
    print(f"with --vel-noise 0.01 (PSINS' fixed): within 3 sigma {fixed['within_3sigma']:.4f}  "
          f"NEES {fixed['nees_mean']:.3f} ({fixed['nees_verdict']})  nonfinite "
          f"{fixed['nonfinite']}")
    print(f"{'component':10s} {'obs':>4s} {'err mean':>11s} {'err std':>11s} {'mean sigma':>11s} "
          f"{'std/sigma':>9s}")
    for k, v in d["per_component"].items():
        print(f"{k:10s} {str(v['observable'])[0]:>4s} {v['error_mean']:11.3g} "
              f"{v['error_std']:11.3g} {v['sigma_mean']:11.3g} {v['std_over_sigma']:9.3f} "
              f"{v['unit']}")
    from kfjax.io.files import atomic_write_bytes

    atomic_write_bytes(args.json, (json.dumps(out, indent=2) + "\n").encode())
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
