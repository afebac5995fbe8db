"""F and its gradient at W1: the landed scan bodies against the fast ones, side by side, one run.

W1 (issue 9): 20 min two-position calibration + 1 h static navigation at 200 Hz, KF and
navigation at 200 Hz (``simulate_paper(0)``, ``build_loss_data(cal, nav, init="truth",
kf_rate_hz=None, nav_rate_hz=None)``: 240k KF steps, 720k navigation steps).

- "landed": ``tests/_landed.py: loss_ref`` (the pre-issue-9 KF and navigation bodies, kept verbatim)
  under a plain ``jax.jit``, as ``kfjax.objective.loss.loss_jit`` was;
- "new": ``kfjax.objective.loss.loss_jit`` / ``loss_and_grad_jit`` (block-structured KF step, fused
  navigation step, ``kfjax.core.scan.CPU_COMPILER_OPTIONS``).

Every (implementation, F or grad) runs in a fresh subprocess: compile time of the first call
(``lower().compile()``), the fastest steady-state time of ``--repeat`` calls, peak RSS
(``ru_maxrss``: data + JAX + compilation + buffers) and XLA's temporary-buffer size.  One more
subprocess times the two passes separately (the KF pass alone, the navigation pass alone, per
step) and counts the kernels (XLA thunks: fusions, dots, copies) in each scan body -- the profile
that says what bounds a step on the CPU.

    python benchmarks/bench_speed.py [--quick] [--repeat N] [--json OUT.json]
"""

from __future__ import annotations

import argparse
import json
import os
import re
import sys
import tempfile
import time
from pathlib import Path

# the yardstick (the landed scan bodies) lives with the tests, not in the package
sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))
sys.path.insert(0, str(Path(__file__).resolve().parent))
from _child import emit, run_child  # noqa: E402

IMPLS = ("landed", "new")


def _setup(cal_path, nav_path):
    import jax

    jax.config.update("jax_enable_x64", True)
    import kfjax
    from kfjax.io.load import load_log

    cal, nav = load_log(cal_path), load_log(nav_path)
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=None, nav_rate_hz=None)
    return data, cfg


def _functions(impl, what):
    import jax

    from kfjax.objective.loss import loss_and_grad_jit, loss_jit
    from _landed import loss_ref

    if impl == "landed":
        f = loss_ref if what == "F" else jax.value_and_grad(loss_ref)
        return jax.jit(f, static_argnums=2)
    return loss_jit if what == "F" else loss_and_grad_jit


def _child_run(cal_path, nav_path, impl, what, repeat):
    import resource

    import jax
    import jax.numpy as jnp
    import numpy as np

    data, cfg = _setup(cal_path, nav_path)
    x = jnp.zeros(6)
    f = _functions(impl, what)
    t0 = time.perf_counter()
    compiled = f.lower(x, data, cfg).compile()
    compile_s = time.perf_counter() - t0
    try:
        temp_mib = compiled.memory_analysis().temp_size_in_bytes / 2**20
    except Exception:  # noqa: BLE001 - not every backend reports it
        temp_mib = None
    ts, val = [], None
    for _ in range(repeat):
        t0 = time.perf_counter()
        val = jax.block_until_ready(compiled(x, data))
        ts.append(time.perf_counter() - t0)
    out = {"impl": impl, "what": what, "compile_s": compile_s, "time_s": float(np.min(ts)),
           "times_s": ts, "xla_temp_mib": temp_mib,
           "peak_rss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if what == "F":
        out["F_m"] = float(val)
    else:
        out["F_m"] = float(val[0])
        out["grad"] = np.asarray(val[1]).tolist()
    emit(out)


def _body_kernels(hlo_text: str) -> list[dict]:
    """Kernel counts of every while-loop body in a compiled HLO module (innermost first)."""
    bodies = set(re.findall(r"body=(%[\w.\-]+)", hlo_text))
    out = []
    for name in bodies:
        m = re.search(re.escape(name) + r" \(.*?\n\}", hlo_text, re.S)
        if not m:
            continue
        ops = re.findall(r" = [^=]*? ([a-z][\w\-]*)\(", m.group(0))
        counts: dict[str, int] = {}
        for op in ops:
            counts[op] = counts.get(op, 0) + 1
        kernels = sum(v for k, v in counts.items()
                      if k not in ("get-tuple-element", "parameter", "tuple", "constant",
                                   "bitcast"))
        out.append({"kernels": kernels, "fusion": counts.get("fusion", 0),
                    "dot": counts.get("dot", 0), "copy": counts.get("copy", 0),
                    "while": counts.get("while", 0)})
    # the step body: the largest loop body without a loop inside (the chunk loops hold one)
    steps = [d for d in out if d["while"] == 0] or out
    return sorted(steps, key=lambda d: -d["kernels"])


def _child_passes(cal_path, nav_path, repeat):
    import jax
    import jax.numpy as jnp
    import numpy as np

    from kfjax.filter.kalman import kalman_filter
    from _landed import kalman_filter_ref, navigate_ref
    from kfjax.core.scan import CPU_COMPILER_OPTIONS
    from kfjax.nav.strapdown import navigate, static_state

    data, cfg = _setup(cal_path, nav_path)
    nav = data.nav
    init = static_state(nav.C_bn0, nav.lat_rad, nav.lon_rad, nav.height_m)
    b = jnp.zeros(3)
    opts = {"landed": None, "new": CPU_COMPILER_OPTIONS}
    kf_fn = {"landed": kalman_filter_ref, "new": kalman_filter}
    nav_fn = {"landed": navigate_ref, "new": navigate}
    out = {"n_kf_steps": int(data.cal.n_kf), "n_nav_steps": int(nav.dtheta_rad.shape[0])}
    fns = {}
    for impl in IMPLS:
        kf = jax.jit(lambda bg, ba, fn=kf_fn[impl]: fn(data.cal, data.noise, cfg.kalman, bg, ba)
                     .gyro_bias_rad_per_s, compiler_options=opts[impl])
        nv = jax.jit(lambda bg, ba, fn=nav_fn[impl]: fn(nav.dtheta_rad, nav.dv_m_per_s, nav.dt_s,
                                                        init, bg, ba, cfg.nav)[1].pos_en_m,
                     compiler_options=opts[impl])
        for key, f in (("kf", kf), ("nav", nv)):
            c = f.lower(b, b).compile()
            jax.block_until_ready(c(b, b))
            fns[(impl, key)] = c
            bodies = _body_kernels(c.as_text())
            out[f"{impl}_{key}_step_kernels"] = bodies[0] if bodies else None
    ts = {k: [] for k in fns}
    for _ in range(repeat):  # interleaved, min: the machine is shared
        for k, c in fns.items():
            t0 = time.perf_counter()
            jax.block_until_ready(c(b, b))
            ts[k].append(time.perf_counter() - t0)
    for (impl, key), t in ts.items():
        n = out["n_kf_steps"] if key == "kf" else out["n_nav_steps"]
        out[f"{impl}_{key}_pass_s"] = float(np.min(t))
        out[f"{impl}_{key}_us_per_step"] = float(np.min(t)) / n * 1e6
    emit(out)


def _spawn(args):
    res = run_child(__file__, args, env={**os.environ, "PYTHONWARNINGS": "ignore"})
    if "error" in res:
        print(res["error"], file=sys.stderr)
        raise SystemExit(f"bench_speed child {args} failed")
    return res


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true",
                    help="smoke run: 2 min calibration + 5 min navigation at 200 Hz")
    ap.add_argument("--json", default="benchmarks/results/bench_speed.json")
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--_run", nargs=4, help=argparse.SUPPRESS)
    ap.add_argument("--_passes", nargs=2, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._run:
        cp, np_, impl, what = args._run
        _child_run(cp, np_, impl, what, args.repeat)
        return 0
    if args._passes:
        _child_passes(*args._passes, args.repeat)
        return 0

    sys.path.insert(0, str(Path(__file__).resolve().parent))
    from _machine import machine_info

    from kfjax.io.load import save_log
    from kfjax.sim import simulate_paper

    kw = dict(calibration_duration_s=120.0, navigation_duration_s=300.0) if args.quick else {}
    cal, nav = simulate_paper(0, rate_hz=200.0, **kw)
    runs = {}
    with tempfile.TemporaryDirectory() as d:
        cp, np_ = os.path.join(d, "cal.mcap"), os.path.join(d, "nav.mcap")
        save_log(cp, cal)
        save_log(np_, nav)
        rep = ["--repeat", str(args.repeat)]
        for impl in IMPLS:
            for what in ("F", "grad"):
                runs[(impl, what)] = _spawn(rep + ["--_run", cp, np_, impl, what])
                r = runs[(impl, what)]
                print(f"{impl:>6} {what:<4}: {r['time_s']:.3f} s, compile {r['compile_s']:.2f} s, "
                      f"RSS {r['peak_rss_mib']:.0f} MiB", flush=True)
        passes = _spawn(rep + ["--_passes", cp, np_])
    res = {}
    for impl in IMPLS:
        F, G = runs[(impl, "F")], runs[(impl, "grad")]
        res[impl] = {
            "F_W1_s": F["time_s"], "grad_W1_s": G["time_s"],
            "grad_over_F_W1": G["time_s"] / F["time_s"],
            "compile_F_s": F["compile_s"], "compile_grad_s": G["compile_s"],
            "peak_rss_forward_mib": F["peak_rss_mib"], "peak_rss_grad_mib": G["peak_rss_mib"],
            "grad_peak_rss_over_forward": G["peak_rss_mib"] / F["peak_rss_mib"],
            "xla_temp_forward_mib": F["xla_temp_mib"], "xla_temp_grad_mib": G["xla_temp_mib"],
            "kf_us_per_step": passes[f"{impl}_kf_us_per_step"],
            "nav_us_per_step": passes[f"{impl}_nav_us_per_step"],
            "kf_pass_s": passes[f"{impl}_kf_pass_s"], "nav_pass_s": passes[f"{impl}_nav_pass_s"],
            "kf_step_kernels": passes[f"{impl}_kf_step_kernels"],
            "nav_step_kernels": passes[f"{impl}_nav_step_kernels"],
            "F_m": F["F_m"], "grad": G["grad"], "times_F_s": F["times_s"],
            "times_grad_s": G["times_s"],
        }
    lf, nw = res["landed"], res["new"]
    import numpy as np

    report = {
        "machine": machine_info(),
        "data": {"quick": args.quick, "calibration_s": cal.duration_s,
                 "navigation_s": nav.duration_s, "rate_hz": cal.rate_hz,
                 "n_kf_steps": passes["n_kf_steps"],
                 "n_nav_steps": passes["n_nav_steps"],
                 "repeat": args.repeat},
        "note": "landed = tests/_landed.py loss_ref (pre-issue-9 scan bodies) under jax.jit; "
                "new = kfjax.objective.loss.loss_jit / loss_and_grad_jit; one fresh subprocess per "
                "(impl, F/grad); "
                "time = min of repeat calls after compile (shared machine); *_us_per_step "
                "from the two passes run alone (min of repeat); *_step_kernels: XLA thunks in "
                "the innermost scan body",
        "F_W1_s": nw["F_W1_s"], "grad_over_F_W1": nw["grad_over_F_W1"],
        "compile_F_s": nw["compile_F_s"], "compile_grad_s": nw["compile_grad_s"],
        "grad_peak_rss_over_forward": nw["grad_peak_rss_over_forward"],
        "speedup_F_new_vs_landed": lf["F_W1_s"] / nw["F_W1_s"],
        "speedup_grad_new_vs_landed": lf["grad_W1_s"] / nw["grad_W1_s"],
        "F_relative_difference": abs(nw["F_m"] - lf["F_m"]) / abs(lf["F_m"]),
        "grad_relative_difference": float(np.max(np.abs(np.subtract(nw["grad"], lf["grad"])))
                                          / np.max(np.abs(lf["grad"]))),
        "results": res,
    }
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"{'':<8}{'F s':>8}{'grad s':>8}{'grad/F':>8}{'cmpF s':>8}{'cmpG s':>8}{'RSS g/F':>8}"
          f"{'KF us':>8}{'nav us':>8}{'KF krn':>8}{'nav krn':>8}")
    for impl in IMPLS:
        r = res[impl]
        print(f"{impl:<8}{r['F_W1_s']:>8.3f}{r['grad_W1_s']:>8.2f}{r['grad_over_F_W1']:>8.2f}"
              f"{r['compile_F_s']:>8.2f}{r['compile_grad_s']:>8.2f}"
              f"{r['grad_peak_rss_over_forward']:>8.2f}{r['kf_us_per_step']:>8.2f}"
              f"{r['nav_us_per_step']:>8.2f}{(r['kf_step_kernels'] or {}).get('kernels', -1):>8}"
              f"{(r['nav_step_kernels'] or {}).get('kernels', -1):>8}")
    print(f"F: {report['speedup_F_new_vs_landed']:.2f}x, grad: "
          f"{report['speedup_grad_new_vs_landed']:.2f}x faster; F differs by "
          f"{report['F_relative_difference']:.1e} relative, grad by "
          f"{report['grad_relative_difference']:.1e}; wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
