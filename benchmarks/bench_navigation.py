"""Navigation throughput, forward and gradient time, and memory, with and without checkpointing.

Data: 1 h of a static, bias-carrying navigation-grade IMU at 200 Hz (720,000 samples), the
paper's navigation log size.  For each configuration it measures (median of ``--repeat`` runs after
one compile run):

* ``forward``: ``jit(navigate)`` -> horizontal RMSE (samples/s = 720,000 / time);
* ``grad``: ``jit(grad(RMSE wrt the 6 bias compensations))``, with ``checkpoint="auto"`` (nested
  sqrt(T)) and ``checkpoint=None`` (plain scan: reverse mode stores every step);
* ``jacfwd``: forward-mode Jacobian of the RMSE (6 tangents, no stored residuals);
* memory: XLA's compiled ``memory_analysis()`` temporary buffer size, and the peak RSS of a fresh
  subprocess that runs only that configuration (``resource.getrusage``; includes the ~0.3-0.5 GB of
  the Python/JAX runtime itself).

Usage: ``python benchmarks/bench_navigation.py [--quick] [--json PATH] [--repeat N]``.
Writes JSON (default ``benchmarks/results/bench_navigation.json``) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _child import emit, run_child  # noqa: E402

CONFIGS = {
    "forward": dict(mode="forward", checkpoint="auto", decimation=1),
    "forward_unroll2": dict(mode="forward", checkpoint="auto", decimation=1, unroll=2),
    "forward_decim20": dict(mode="forward", checkpoint="auto", decimation=20),
    "grad_checkpoint": dict(mode="grad", checkpoint="auto", decimation=1),
    "grad_no_checkpoint": dict(mode="grad", checkpoint=None, decimation=1),
    "jacfwd": dict(mode="jacfwd", checkpoint="auto", decimation=1),
    # reverse mode through 10^6 steps (5000 s at 200 Hz): memory stays bounded by checkpointing
    "grad_checkpoint_1M": dict(mode="grad", checkpoint="auto", decimation=1, seconds=5000.0),
}


def _build(seconds: float, rate_hz: float):
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    from kfjax import earth, static_state
    from kfjax.rotation import dcm_from_euler
    from kfjax.units import DEG, DEG_PER_H, UG

    dt = 1.0 / rate_hz
    n = int(round(seconds * rate_hz))
    lat = 34.25 * DEG
    C = dcm_from_euler(1 * DEG, -2 * DEG, 30 * DEG)
    w_b = C.T @ earth.earth_rate_n(lat) + jnp.array([0.01, -0.01, 0.005]) * DEG_PER_H
    f_b = C.T @ jnp.array([0.0, 0.0, earth.normal_gravity(lat)]) + jnp.array([50.0, -30, 10]) * UG
    rng = np.random.default_rng(0)
    noise = rng.standard_normal((n, 6)) * 1e-9
    dth = jnp.asarray(np.tile(np.asarray(w_b) * dt, (n, 1)) + noise[:, :3])
    dv = jnp.asarray(np.tile(np.asarray(f_b) * dt, (n, 1)) + noise[:, 3:])
    return dth, dv, dt, static_state(C, lat, 108.9 * DEG, 400.0), n


def run_one(name: str, seconds: float, rate_hz: float, repeat: int) -> dict:
    import jax
    import jax.numpy as jnp

    from kfjax import StrapdownConfig, horizontal_rmse_m, navigate
    from kfjax.units import DEG_PER_H, UG

    spec = CONFIGS[name]
    seconds = spec.get("seconds", seconds)
    dth, dv, dt, s0, n = _build(seconds, rate_hz)
    cfg = StrapdownConfig(decimation=spec["decimation"], checkpoint=spec["checkpoint"],
                          unroll=spec.get("unroll", 1))
    scale = jnp.array([DEG_PER_H] * 3 + [UG] * 3)

    def loss(x):
        b = x * scale
        _, h = navigate(dth, dv, dt, s0, b[:3], b[3:], cfg)
        return horizontal_rmse_m(h.pos_en_m)

    fn = {"forward": loss, "grad": jax.grad(loss), "jacfwd": jax.jacfwd(loss)}[spec["mode"]]
    fn = jax.jit(fn)
    x = jnp.zeros(6)
    t0 = time.perf_counter()
    compiled = fn.lower(x).compile()
    compile_s = time.perf_counter() - t0
    mem = compiled.memory_analysis()
    temp_mb = mem.temp_size_in_bytes / 1e6 if mem is not None else None
    jax.block_until_ready(compiled(x))
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        jax.block_until_ready(compiled(x))
        times.append(time.perf_counter() - t0)
    med = statistics.median(times)
    return {
        "name": name, **{k: v for k, v in spec.items()}, "samples": n, "rate_hz": rate_hz,
        "compile_s": compile_s, "time_s": med, "times_s": times,
        "samples_per_s": n / med, "xla_temp_mb": temp_mb,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="2 min of data instead of 1 h (smoke run)")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_navigation.json"))
    ap.add_argument("--only", help=argparse.SUPPRESS)  # run one configuration (subprocess mode)
    ap.add_argument("--seconds", type=float, default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    seconds = args.seconds or (120.0 if args.quick else 3600.0)
    if args.quick:
        CONFIGS["grad_checkpoint_1M"]["seconds"] = 2 * seconds
    if args.only:
        emit(run_one(args.only, seconds, 200.0, args.repeat))
        return 0

    from _machine import machine_info

    rows = []
    for name in CONFIGS:
        print(f"running {name} ...", file=sys.stderr, flush=True)
        env = dict(os.environ, PYTHONPATH=str(HERE.parent) + os.pathsep + os.environ.get("PYTHONPATH", ""))
        child_args = ["--only", name, "--seconds", seconds, "--repeat", args.repeat]
        res = run_child(__file__, child_args + (["--quick"] if args.quick else []), env=env)
        if "error" in res:
            print(res["error"], file=sys.stderr)
            raise SystemExit(f"configuration {name} failed")
        rows.append(res)
    by = {r["name"]: r for r in rows}
    ratios = {
        "grad_over_forward_time": by["grad_checkpoint"]["time_s"] / by["forward"]["time_s"],
        "checkpoint_time_overhead": by["grad_checkpoint"]["time_s"] / by["grad_no_checkpoint"]["time_s"],
        "no_checkpoint_over_checkpoint_xla_temp": by["grad_no_checkpoint"]["xla_temp_mb"]
        / by["grad_checkpoint"]["xla_temp_mb"],
        "jacfwd_over_forward_time": by["jacfwd"]["time_s"] / by["forward"]["time_s"],
        "decim20_speedup": by["forward"]["time_s"] / by["forward_decim20"]["time_s"],
        "xla_temp_1M_over_720k_checkpointed": by["grad_checkpoint_1M"]["xla_temp_mb"]
        / by["grad_checkpoint"]["xla_temp_mb"],
    }
    result = {"benchmark": "navigation",
              "data": f"{seconds:g} s static at 200 Hz (grad_checkpoint_1M: "
                      f"{by['grad_checkpoint_1M']['samples']} samples)",
              "machine": machine_info(), "results": rows, "ratios": ratios}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(result, indent=2) + "\n")

    print(f"\nnavigation benchmark: {result['data']}, {result['machine']['cpu_count']} CPUs, "
          f"jax {result['machine']['jax']} ({result['machine']['backend']})")
    print(f"{'config':<20} {'time s':>9} {'samples/s':>12} {'compile s':>10} {'XLA temp MB':>12} "
          f"{'peak RSS MB':>12}")
    for r in rows:
        print(f"{r['name']:<20} {r['time_s']:9.3f} {r['samples_per_s']:12.3g} {r['compile_s']:10.2f} "
              f"{r['xla_temp_mb']:12.1f} {r['peak_rss_mb']:12.0f}")
    for k, v in ratios.items():
        print(f"  {k:<40} {v:8.2f}")
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
