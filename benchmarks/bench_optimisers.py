"""Benchmark of the optimisers: time for every solver to reach AdaGrad-FD's 5000-iteration loss.

Workload W3 (small enough that AdaGrad-FD's 5000 iterations take minutes): the paper's IMU
(0.01 deg/h, 50 micro-g, ARW 0.002 deg/sqrt(h), VRW 5 micro-g/sqrt(Hz)) in the paper's geometry at
reduced scale: 141 s static, an 18 s turn, 141 s static, then a 10 min static navigation log, 10 Hz
data, the KF and the navigation at 2 Hz, x0 = 0, the KF noise matched to the log (bias priors at
the IMU's spec).

1. AdaGrad-FD (the paper's Algorithm 1) for 5000 iterations with its 7 evaluations batched with
   ``vmap`` and one after the other (``sequential``, as the paper ran it): wall time, final loss.
2. Every other solver from x0 = 0 until its F reaches AdaGrad-FD's final (vmap) loss (``target_m``)
   or its iteration limit: iterations, evaluations and wall time.
3. Speed-ups of each against AdaGrad-FD with vmap and with sequential differences.

Each solver is first run for a few iterations so that compilation is excluded from every time
(both stated in the JSON).  All in one process, one after the other, on one machine.

    python benchmarks/bench_optimisers.py [--quick] [--json benchmarks/results/bench_optimisers.json]
"""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

METHODS = ("adagrad", "gd", "line-search", "bfgs", "gauss-newton", "levenberg-marquardt", "map")
LIMITS = {"adagrad": 5000, "gd": 5000, "line-search": 5000, "bfgs": 200, "gauss-newton": 50,
          "levenberg-marquardt": 100, "map": 100}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="500 AdaGrad-FD iterations, not 5000 (and at most 500 for every solver)")
    ap.add_argument("--json", default="benchmarks/results/bench_optimisers.json")
    ap.add_argument("--seed", type=int, default=0)
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import kfjax
    from _machine import machine_info

    n_fd = 500 if args.quick else 5000
    scale = dict(kfjax.QUICK_SCALE)
    cal, nav, _, x_true = kfjax.simulate_study_data(args.seed, "paper", scale, holdout=False)
    noise = kfjax.study_noise(cal, "paper")
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=scale["kf_rate_hz"],
                                      nav_rate_hz=scale["kf_rate_hz"], noise=noise)

    def timed(method, steps, **kw):
        kfjax.minimise_loss(data, cfg, method, max_steps=2, diagnose=False, **kw)  # compile
        t0 = time.perf_counter()
        r = kfjax.minimise_loss(data, cfg, method, max_steps=steps, diagnose=False, **kw)
        return r, time.perf_counter() - t0

    fd = {}
    for mode in ("vmap", "sequential"):
        r, t = timed("adagrad-fd", n_fd, fd=mode)
        fd[mode] = {"wall_time_s": t, "loss_m": r.loss_m, "iterations": r.iterations,
                    "evaluations": r.evaluations, "per_iteration_ms": 1e3 * t / r.iterations}
        print(f"adagrad-fd ({mode}): {r.iterations} iterations in {t:.1f} s, F "
              f"{r.loss_history_m[0]:.3f} -> {r.loss_m:.4f} m", flush=True)
    target = fd["vmap"]["loss_m"]
    rows = {}
    # --quick: the first-order solvers get as many iterations as AdaGrad-FD had (not 5000)
    limits = {m: min(v, n_fd) for m, v in LIMITS.items()}
    for m in METHODS:
        r, t = timed(m, limits[m], target_m=target)
        reached = r.termination == kfjax.TERMINATION[8]
        rows[m] = {"reached": reached, "iterations": r.iterations, "wall_time_s": t,
                   "loss_m": r.loss_m, "evaluations": r.evaluations,
                   "termination": r.termination,
                   "speedup_vs_adagrad_fd_vmap": fd["vmap"]["wall_time_s"] / t if reached else None,
                   "speedup_vs_adagrad_fd_seq": (fd["sequential"]["wall_time_s"] / t
                                                 if reached else None)}
        print(f"{m}: {'reached' if reached else 'did not reach'} {target:.4f} m in "
              f"{r.iterations} iterations, {t:.2f} s ({r.termination})", flush=True)
    reached = {m: v for m, v in rows.items() if v["reached"]}
    best = min(reached, key=lambda m: reached[m]["wall_time_s"]) if reached else None
    report = {
        "benchmark": "bench_optimisers",
        "machine": machine_info(),
        "workload": {"name": "W3", "imu": "paper", "seed": args.seed, **scale,
                     "adagrad_fd_iterations": n_fd,
                     "F0_m": float(kfjax.loss(jax.numpy.zeros(6), data, cfg)),
                     "x_true": x_true.tolist()},
        "timing": "wall time after a 2-iteration warm-up run (compilation excluded)",
        "adagrad_fd": fd,
        "target_m": target,
        "solvers": rows,
        "best": best,
        "speedup_best_vs_adagrad_fd_vmap": rows[best]["speedup_vs_adagrad_fd_vmap"] if best else None,
        "speedup_best_vs_adagrad_fd_seq": rows[best]["speedup_vs_adagrad_fd_seq"] if best else None,
        "fd_seq_over_vmap": fd["sequential"]["wall_time_s"] / fd["vmap"]["wall_time_s"],
    }
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\ntarget: AdaGrad-FD's {n_fd}-iteration loss {target:.4f} m "
          f"(vmap {fd['vmap']['wall_time_s']:.1f} s, sequential "
          f"{fd['sequential']['wall_time_s']:.1f} s)")
    print(f"{'solver':<22}{'reached':>8}{'iter':>7}{'time s':>9}{'x vmap':>9}{'x seq':>9}")
    for m, v in rows.items():
        sv = v["speedup_vs_adagrad_fd_vmap"]
        ss = v["speedup_vs_adagrad_fd_seq"]
        print(f"{m:<22}{str(v['reached']):>8}{v['iterations']:>7}{v['wall_time_s']:>9.2f}"
              f"{(f'{sv:.0f}' if sv else '-'):>9}{(f'{ss:.0f}' if ss else '-'):>9}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
