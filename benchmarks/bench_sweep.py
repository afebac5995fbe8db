"""The executions of a sweep and of a Monte-Carlo batch, side by side: which is fastest where.

    python benchmarks/bench_sweep.py [--batch 32] [--repeat 2] [--rounds 2] [--json OUT.json]

Measures :func:`kfjax.batched_map` (the engine of :func:`kfjax.sweep_loss` and
:func:`kfjax.montecarlo_kf`) with every execution of :mod:`kfjax.studies.execution`
(``vmap``, ``devices``, ``lax-map``, ``loop``) on two workloads:

- **F**: the loss F of ``--batch`` bias vectors on the quick workload of ``benchmarks/run.py``
  (:func:`kfjax.simulate_paper` seed 0, 120 s two-position calibration + 300 s static navigation
  at 200 Hz, the KF and the navigation at 200 Hz: 24k + 60k scan steps; ``init="truth"``);
- **kf**: the calibration KF alone (what :func:`kfjax.montecarlo_kf` batches) on ``--batch``
  PSINS seeds (:func:`kfjax.simulate_psins_two_position`, 60 + 20 + 60 s at 100 Hz, KF at 10 Hz).

in four configurations, each in its own process (both settings are process-wide): whole-loop
compilation (:mod:`kfjax.core.whole_loop`) on or off, times one CPU device or one host device per
core (``--xla_force_host_platform_device_count``).  Each process compiles every candidate once,
then times them interleaved (``--repeat`` rounds of all candidates and the single jitted
function); the configurations run ``--rounds`` times in turn.  Every figure is a median over all
its timings (this machine is shared: timings are noisy).  ``per_eval_over_single`` is the time per
element over one call of the jitted function in the same process (F, or one KF);
``max_rel_diff_vs_loop`` the largest elementwise relative difference of the first output from the
loop's (F; the KF's bias estimates, where an estimate near zero inflates it).  The rule derived
from it is :func:`kfjax.studies.execution.choose_execution` (its docstring cites the figures).

Writes ``benchmarks/results/sweep_execution.json`` (the machine, the raw timings, the medians, the
fastest execution per configuration and what :func:`kfjax.studies.execution.choose_execution`
picks there) and prints a table.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _child import emit, run_child  # noqa: E402

CANDIDATES = ("vmap", "devices", "lax-map", "loop")


def _child(spec) -> dict:
    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np

    import kfjax
    from kfjax.studies.execution import choose_execution, whole_loop_on
    from kfjax.studies.montecarlo import _kf_outputs
    from kfjax.studies.sweep import _loss_fn, batched_map, stack_trees

    n = spec["batch"]
    out = {"whole_loop": whole_loop_on(), "n_devices": jax.local_device_count(),
           "workloads": {}}
    # F
    cal, nav = kfjax.simulate_paper(0, rate_hz=200.0, calibration_duration_s=120.0,
                                    navigation_duration_s=300.0)
    noise = kfjax.KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", noise=noise)
    X = np.random.default_rng(0).normal(0.0, 1.0, (n, 6)) * np.array([0.01] * 3 + [50.0] * 3)
    fn_F = _loss_fn(cfg, False, "x")
    single_F = jax.jit(fn_F)
    # kf: PSINS seeds, as montecarlo_kf builds them
    from kfjax.filter.align import initial_attitude
    from kfjax.filter.cal_data import cal_data_from_logs, kf_decimation_for
    from kfjax.filter.kalman import KalmanConfig

    datas, noises = [], []
    for s in range(n):
        log = kfjax.simulate_psins_two_position(s, static1_s=60.0, rotation_s=20.0,
                                                static2_s=60.0)
        nz, _ = kfjax.choose_kalman_noise(log, use_truth=True, kf_rate_hz=10.0)
        d = kf_decimation_for(log.rate_hz, 10.0)
        datas.append(cal_data_from_logs([log], d, initial_attitude(log, "truth", noise=nz)))
        noises.append(nz)
    fn_kf = _kf_outputs(KalmanConfig(kf_decimation=d))
    batch_kf = (stack_trees(datas), stack_trees(noises))
    single_kf = jax.jit(fn_kf)
    work = {
        "F": (fn_F, jnp.asarray(X), (data,), lambda: single_F(jnp.asarray(X[0]), data),
              {"kf_steps": int(data.cal.hold.shape[0]),
               "nav_steps": int(data.nav.dtheta_rad.shape[0] // cfg.nav.decimation)}),
        "kf": (fn_kf, batch_kf, (), lambda: single_kf(jax.tree_util.tree_map(
            lambda a: a[0], batch_kf)), {"kf_steps": int(datas[0].hold.shape[0])}),
    }
    for name, (fn, batched, bc, single, shape) in work.items():
        cands = [c for c in CANDIDATES if not (c == "devices" and jax.local_device_count() == 1)]
        ref = None
        res = {"shape": shape, "compile_s": {}, "times_s": {c: [] for c in cands},
               "single_s": [], "max_rel_diff_vs_loop": {},
               "auto": choose_execution(n, workload=name)}
        vals = {}

        def run(c, fn=fn, batched=batched, bc=bc):
            return batched_map(fn, batched, bc, chunk=n, progress=False, execution=c,
                               workload=name)

        t0 = time.perf_counter()
        jax.block_until_ready(single())
        res["single_compile_s"] = time.perf_counter() - t0
        for c in cands:
            t0 = time.perf_counter()
            vals[c] = run(c)
            res["compile_s"][c] = time.perf_counter() - t0
        ref = vals["loop"]
        for c in cands:
            a = np.asarray(jax.tree_util.tree_leaves(vals[c])[0])
            b = np.asarray(jax.tree_util.tree_leaves(ref)[0])
            res["max_rel_diff_vs_loop"][c] = float(np.max(np.abs(a - b) / np.maximum(
                np.abs(b), 1e-300)))
        for _ in range(spec["repeat"]):
            t0 = time.perf_counter()
            jax.block_until_ready(single())
            res["single_s"].append(time.perf_counter() - t0)
            for c in cands:
                t0 = time.perf_counter()
                run(c)
                res["times_s"][c].append(time.perf_counter() - t0)
        out["workloads"][name] = res
    return out


def _run(config, spec):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    from kfjax.core import whole_loop

    flags = whole_loop.without_option(env.get("XLA_FLAGS", ""))
    flags = " ".join(p for p in flags.split()
                     if "xla_force_host_platform_device_count" not in p)
    if config["whole_loop"]:
        env.pop(whole_loop.ENV, None)
    else:
        env[whole_loop.ENV] = "0"
    if config["devices"] > 1:
        flags = f"{flags} --xla_force_host_platform_device_count={config['devices']}".strip()
    env["XLA_FLAGS"] = flags
    return run_child(__file__, ["--_child", json.dumps(spec)], env=env, timeout_s=3600)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--batch", type=int, default=32)
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--json", default=str(HERE / "results" / "sweep_execution.json"))
    ap.add_argument("--_child", default=None, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args._child:
        emit(_child(json.loads(args._child)))
        return 0
    import numpy as np
    from _machine import machine_info

    ncpu = os.cpu_count() or 1
    configs = [{"whole_loop": w, "devices": d} for w in (True, False)
               for d in sorted({1, ncpu})]
    spec = {"batch": args.batch, "repeat": args.repeat}
    t_run = time.perf_counter()
    raw = {}
    for r in range(args.rounds):
        for cfg in configs:
            key = f"whole_loop_{'on' if cfg['whole_loop'] else 'off'}_devices_{cfg['devices']}"
            print(f"[bench_sweep] round {r + 1}: {key} ...", file=sys.stderr, flush=True)
            raw.setdefault(key, {"config": cfg, "runs": []})["runs"].append(_run(cfg, spec))
    summary = {}
    for key, v in raw.items():
        runs = [x for x in v["runs"] if "error" not in x]
        if not runs:
            summary[key] = {"error": v["runs"][-1].get("error")}
            continue
        summary[key] = {}
        for w in runs[0]["workloads"]:
            single = float(np.median([t for x in runs for t in x["workloads"][w]["single_s"]]))
            row = {"single_s": single, "auto": runs[0]["workloads"][w]["auto"],
                   "per_eval_over_single": {}, "per_eval_s": {},
                   "max_rel_diff_vs_loop": runs[0]["workloads"][w]["max_rel_diff_vs_loop"]}
            for c in runs[0]["workloads"][w]["times_s"]:
                t = float(np.median([t for x in runs for t in x["workloads"][w]["times_s"][c]]))
                row["per_eval_s"][c] = t / args.batch
                row["per_eval_over_single"][c] = t / args.batch / single
            row["fastest"] = min(row["per_eval_s"], key=row["per_eval_s"].get)
            row["auto_over_fastest"] = (row["per_eval_s"][row["auto"]]
                                        / row["per_eval_s"][row["fastest"]])
            summary[key][w] = row
    report = {"benchmark": "bench_sweep.py (issue 16 item 3)", "machine": machine_info(),
              "batch": args.batch, "repeat": args.repeat, "rounds": args.rounds,
              "run_s": time.perf_counter() - t_run,
              "method": "each configuration in its own process, run --rounds times in turn; in "
                        "each, every candidate compiled once, then timed interleaved with the "
                        "single jitted call (--repeat times); medians over all timings; "
                        "per_eval_over_single = (batch time / batch) / single call time",
              "summary": summary, "raw": raw}
    path = Path(args.json)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(report, indent=2) + "\n")
    print(f"\nbatch {args.batch}; time per evaluation over one jitted call (median); "
          f"* fastest, auto = choose_execution's pick")
    print(f"{'configuration':<30}{'work':<5}{'single s':>10}"
          + "".join(f"{c:>10}" for c in CANDIDATES) + f"{'auto':>10}")
    for key, s in summary.items():
        if "error" in s:
            print(f"{key:<30}FAILED: {s['error'][:200]}")
            continue
        for w, row in s.items():
            cells = ""
            for c in CANDIDATES:
                v = row["per_eval_over_single"].get(c)
                cell = "-" if v is None else f"{v:.3f}" + ("*" if c == row["fastest"] else " ")
                cells += f"{cell:>10}"
            print(f"{key:<30}{w:<5}{row['single_s']:>10.4f}{cells}{row['auto']:>10}")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
