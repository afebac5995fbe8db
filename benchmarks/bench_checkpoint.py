"""Checkpointing and XLA optimisation level of F and its gradient under whole-loop compilation.

Issue 16 item 2 asks to retune the checkpointing for hoisted loops (``kfjax.core.whole_loop``)
and to compile with the cheapest optimisation level that keeps run time.  Each variant runs in its
own fresh subprocess (no compile cache), on ``benchmarks/run.py``'s W1 workload (20 min
two-position calibration + 1 h static navigation, KF and navigation at 200 Hz; ``--quick``: 120 s
+ 300 s), whole-loop compilation on, and records F's and the gradient's compile time (first call
minus a later one), run time (median of the later calls) and value:

- ``default``: ``checkpoint="auto"`` (nested sqrt(n) chunks) with every step rematerialised
  (``kfjax.core.scan.checkpointed_scan``'s ``step_checkpoint=True``), XLA's default level;
- ``no-step-checkpoint``: the chunks alone (the backward pass stores each step's residuals);
- ``opt-level-1`` / ``opt-level-0``: the default checkpointing compiled with
  ``xla_backend_optimization_level`` 1 / 0 (``jax.jit(compiler_options=...)``).

    python benchmarks/bench_checkpoint.py [--quick] [--repeat 3] [--rounds 1]
        [--variants default,opt-level-1,...] [--json OUT.json]

(default ``benchmarks/results/bench_checkpoint.json``; W1 takes about 5 minutes on 2 cores).
"""

from __future__ import annotations

import argparse
import datetime
import functools
import json
import os
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
from _child import emit, run_child  # noqa: E402

VARIANTS = {
    "default": {},
    "no-step-checkpoint": {"step_checkpoint": False},
    "opt-level-1": {"opt_level": 1},
    "opt-level-0": {"opt_level": 0},
}


def _child(spec: dict) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    import kfjax
    from kfjax.objective.loss import loss

    if spec.get("step_checkpoint") is False:
        import kfjax.filter.kalman as kalman
        import kfjax.nav.strapdown as strapdown
        from kfjax.core.scan import checkpointed_scan

        patched = functools.partial(checkpointed_scan, step_checkpoint=False)
        kalman.checkpointed_scan = strapdown.checkpointed_scan = patched
    cal, nav = kfjax.load_log(spec["cal"]), kfjax.load_log(spec["nav"])
    noise = kfjax.KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=None, nav_rate_hz=None,
                                      noise=noise)
    opts = None if spec.get("opt_level") is None else {
        "xla_backend_optimization_level": int(spec["opt_level"])}
    x = jax.numpy.zeros(6)
    from kfjax.core import whole_loop

    out = {"whole_loop": whole_loop.STATUS}
    for key, fn in (("F", loss), ("grad", jax.grad(loss))):
        f = jax.jit(fn, static_argnums=2, compiler_options=opts)

        def call(f=f):
            return jax.block_until_ready(f(x, data, cfg))

        t0 = time.perf_counter()
        val = call()
        first = time.perf_counter() - t0
        later = []
        for _ in range(spec["repeat"]):
            t0 = time.perf_counter()
            val = call()
            later.append(time.perf_counter() - t0)
        run = statistics.median(later)
        out[key] = {"run_s": run, "compile_s": first - run, "first_call_s": first,
                    "value": [float(v) for v in jax.numpy.atleast_1d(val)]}
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--variants", default=",".join(VARIANTS),
                   help="comma-separated subset of " + ", ".join(VARIANTS))
    p.add_argument("--rounds", type=int, default=1,
                   help="run the variants this many times, interleaved; each figure is the "
                        "median over the rounds (the spread is in the JSON)")
    p.add_argument("--json", default=str(HERE / "results" / "bench_checkpoint.json"))
    p.add_argument("--_child", help=argparse.SUPPRESS)
    args = p.parse_args(argv)
    if args._child:
        emit(_child(json.loads(args._child)))
        return 0
    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax

    t_start = time.perf_counter()
    kw = dict(static1_s=51.0, rotation_s=18.0, static2_s=51.0, navigation_duration_s=300.0) \
        if args.quick else {}
    cal, nav = kfjax.simulate_paper(0, rate_hz=200.0, **kw)
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        paths = {"cal": str(Path(tmp) / "cal.mcap"), "nav": str(Path(tmp) / "nav.mcap")}
        kfjax.save_log(paths["cal"], cal)
        kfjax.save_log(paths["nav"], nav)
        names = [v.strip() for v in args.variants.split(",") if v.strip()]
        unknown = [v for v in names if v not in VARIANTS]
        if unknown or "default" not in names:
            p.error(f"--variants: unknown {unknown}" if unknown else
                    "--variants must include default (the ratios' base)")
        runs = {name: [] for name in names}
        for rnd in range(max(1, args.rounds)):
            for name in names:
                spec = {**paths, "repeat": args.repeat, **VARIANTS[name]}
                env = {k: v for k, v in os.environ.items() if k != "JAX_COMPILATION_CACHE_DIR"}
                env["KFJAX_COMPILE_CACHE"] = "0"
                r = run_child(__file__, ["--_child", json.dumps(spec)], env=env, timeout_s=3000)
                if "error" in r:
                    print(f"{name}: failed\n{r['error']}", file=sys.stderr)
                    runs[name].append(r)
                    continue
                runs[name].append(r)
                print(f"round {rnd}: {name}: F {r['F']['run_s']:.3f} s, grad "
                      f"{r['grad']['run_s']:.3f} s", file=sys.stderr, flush=True)
        for name, rs in runs.items():
            ok = [r for r in rs if "error" not in r]
            if not ok:
                rows[name] = rs[-1]
                continue
            row = {**VARIANTS[name], "rounds": ok, "whole_loop": ok[0]["whole_loop"]}
            for key in ("F", "grad"):
                row[key] = {m: statistics.median(r[key][m] for r in ok)
                            for m in ("run_s", "compile_s", "first_call_s")}
                row[key]["value"] = ok[0][key]["value"]
            rows[name] = row
    base = rows.get("default", {})
    for name, row in rows.items():
        if "error" in row or "error" in base:
            continue
        row["F_value_rel_diff"] = abs(row["F"]["value"][0] - base["F"]["value"][0]) \
            / abs(base["F"]["value"][0])
        g, g0 = row["grad"]["value"], base["grad"]["value"]
        row["grad_rel_diff"] = max(abs(a - b) for a, b in zip(g, g0)) / max(abs(b) for b in g0)
        for key in ("F", "grad"):
            row[f"{key}_run_over_default"] = row[key]["run_s"] / base[key]["run_s"]
            row[f"{key}_compile_over_default"] = row[key]["compile_s"] / base[key]["compile_s"]
    out = {"benchmark": "checkpoint",
           "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
           "machine": machine_info(),
           "config": {"workload": "W1 quick" if args.quick else "W1",
                      "rate_hz": 200.0, "repeat": args.repeat, "rounds": args.rounds,
                      "cal_samples": cal.n_samples, "nav_samples": nav.n_samples},
           "variants": rows, "run_s": time.perf_counter() - t_start}
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=1))
    print(f"{'variant':<20} {'F run s':>9} {'F compile s':>12} {'grad run s':>11} "
          f"{'grad compile s':>15} {'grad rel diff':>14}")
    for name, row in rows.items():
        if "error" in row:
            print(f"{name:<20} failed")
            continue
        print(f"{name:<20} {row['F']['run_s']:9.3f} {row['F']['compile_s']:12.2f} "
              f"{row['grad']['run_s']:11.3f} {row['grad']['compile_s']:15.2f} "
              f"{row.get('grad_rel_diff', float('nan')):14.1e}")
    print(f"({out['config']['workload']}, {out['run_s']:.0f} s; {args.json})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
