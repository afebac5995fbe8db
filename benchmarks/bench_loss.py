"""Benchmark of the KF-based loss F: F, grad and jacfwd wall time and peak memory.

Paper scale (default): 20 min calibration (591 s static, 18 s turn, 591 s static) + 1 h static
navigation at 200 Hz, paper noise; configurations "kf200_nav200" (KF and navigation at the IMU rate)
and "kf10_nav10" (increments summed to 10 Hz), with the difference in F between them.

Each configuration runs in its own subprocess (so compiled code and buffers do not mix) and reports:
compile time and steady-state time (median of ``--repeat`` calls) of F, grad F and jacfwd F, the
process peak resident memory (``resource.getrusage(RUSAGE_SELF).ru_maxrss``, which includes the
data, JAX and compilation) and XLA's ``compiled.memory_analysis()`` temporary-buffer size per
function (the working memory of that computation, the number that checkpointing bounds).

    python benchmarks/bench_loss.py [--quick] [--json benchmarks/results/bench_loss.json]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from _child import emit, run_child  # noqa: E402

CONFIGS = {"kf200_nav200": (None, None), "kf10_nav10": (10.0, 10.0)}


def _child(cal_path, nav_path, name, repeat):
    import resource

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from kfjax import KalmanNoise, build_loss_data, load_log, loss

    cal, nav = load_log(cal_path), load_log(nav_path)
    kf, nv = CONFIGS[name]
    noise = KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    data, cfg = build_loss_data(cal, nav, init="truth", kf_rate_hz=kf, nav_rate_hz=nv,
                                noise=noise)
    x = jnp.zeros(6)
    out = {"name": name, "kf_rate_hz": kf or cal.rate_hz, "nav_rate_hz": nv or nav.rate_hz,
           "n_cal_samples": cal.n_samples, "n_nav_samples": nav.n_samples}
    funcs = {"F": jax.jit(loss, static_argnums=2), "grad": jax.jit(jax.grad(loss), static_argnums=2),
             "jacfwd": jax.jit(jax.jacfwd(loss), static_argnums=2)}
    for key, f in funcs.items():
        t0 = time.perf_counter()
        compiled = f.lower(x, data, cfg).compile()
        out[f"{key}_compile_s"] = time.perf_counter() - t0
        try:
            ma = compiled.memory_analysis()
            out[f"{key}_xla_temp_mib"] = ma.temp_size_in_bytes / 2**20
        except Exception:  # noqa: BLE001 - not every backend reports it
            out[f"{key}_xla_temp_mib"] = None
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            val = jax.block_until_ready(compiled(x, data))
            ts.append(time.perf_counter() - t0)
        out[f"{key}_s"] = float(np.median(ts))
        if key == "F":
            out["F_m"] = float(val)
        if key == "grad":
            out["grad"] = np.asarray(val).tolist()
        if key == "jacfwd":
            out["jacfwd"] = np.asarray(val).tolist()
    out["peak_rss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    emit(out)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 2 min calibration + 5 min navigation at 200 Hz")
    ap.add_argument("--json", default="benchmarks/results/bench_loss.json")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--_child", nargs=3, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._child:
        _child(*args._child, args.repeat)
        return 0

    import jax

    from kfjax import save_log, simulate_paper

    kw = dict(calibration_duration_s=120.0, navigation_duration_s=300.0) if args.quick else {}
    t0 = time.perf_counter()
    cal, nav = simulate_paper(0, rate_hz=200.0, **kw)
    sim_s = time.perf_counter() - t0
    results = []
    with tempfile.TemporaryDirectory() as d:
        cp, np_ = os.path.join(d, "cal.mcap"), os.path.join(d, "nav.mcap")
        save_log(cp, cal)
        save_log(np_, nav)
        for name in CONFIGS:
            res = run_child(__file__, ["--repeat", args.repeat, "--_child", cp, np_, name])
            if "error" in res:
                print(res["error"], file=sys.stderr)
                raise SystemExit(f"configuration {name} failed")
            results.append(res)
    report = {
        "machine": {"platform": platform.platform(), "python": platform.python_version(),
                    "cpu_count": os.cpu_count(), "jax": jax.__version__,
                    "backend": jax.default_backend()},
        "data": {"quick": args.quick, "calibration_s": cal.duration_s,
                 "navigation_s": nav.duration_s, "rate_hz": cal.rate_hz,
                 "simulate_s": sim_s},
        "memory_note": "peak_rss_mib: getrusage ru_maxrss of a fresh subprocess per configuration "
                       "(data + JAX + compilation + the three functions); *_xla_temp_mib: XLA "
                       "compiled.memory_analysis() temporary buffers of that one function",
        "results": results,
        "F_difference_m": results[0]["F_m"] - results[1]["F_m"],
        "F_relative_difference": (results[0]["F_m"] - results[1]["F_m"]) / results[0]["F_m"],
    }
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    hdr = f"{'config':<14}{'F (m)':>10}{'F s':>8}{'grad s':>8}{'jacfwd s':>9}" \
          f"{'compile s':>10}{'RSS MiB':>9}{'grad tmp MiB':>13}"
    print(f"data: {cal.duration_s:.0f} s calibration + {nav.duration_s:.0f} s navigation at "
          f"{cal.rate_hz:g} Hz; {report['machine']['platform']}, {os.cpu_count()} CPUs, "
          f"jax {jax.__version__}")
    print(hdr)
    for r in results:
        comp = r["F_compile_s"] + r["grad_compile_s"] + r["jacfwd_compile_s"]
        gt = r["grad_xla_temp_mib"]
        print(f"{r['name']:<14}{r['F_m']:>10.3f}{r['F_s']:>8.2f}{r['grad_s']:>8.2f}"
              f"{r['jacfwd_s']:>9.2f}{comp:>10.1f}{r['peak_rss_mib']:>9.0f}"
              f"{(gt if gt is not None else float('nan')):>13.1f}")
    print(f"F(200 Hz) - F(10 Hz) = {report['F_difference_m']:.4f} m "
          f"({100 * report['F_relative_difference']:.3f} %); wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
