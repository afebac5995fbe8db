"""One benchmark command: kfjax's F, gradient, batching and compile time against its peers.

    python benchmarks/run.py [--quick] [--json OUT.json] [--parts NAME,...] [--all]

Workloads (simulated with :func:`kfjax.simulate_paper`, seed 0, the paper's IMU; KF noise ARW
0.002 deg/sqrt(h), VRW 5 micro-g/sqrt(Hz); ``init="truth"``; x = 0):

- **W1** (paper scale): 20 min two-position calibration (591 s static, 18 s turn, 591 s static) +
  1 h static navigation at 200 Hz, the KF and the navigation at 200 Hz (240k + 720k scan steps).
- **W2**: the same logs, the KF and the navigation at 10 Hz.
- **W3**: ``bench_optimisers.py`` (its reduced scale: AdaGrad-FD's 5000 iterations in minutes).

``--quick`` shrinks W1/W2 to 120 s calibration + 300 s navigation and runs W3 with 500 AdaGrad-FD
iterations (a few minutes on 2 cores).

Every measurement runs in its own fresh subprocess (``python run.py --_part NAME``), so compiled
code, caches and peak RSS do not mix:

- ``F`` / ``grad`` (per workload): ``jax.jit(kfjax.loss)`` / ``jax.jit(jax.grad(kfjax.loss))``;
  the first call's time minus a later call's is the compile time; the median of the later calls is
  the time; ``ru_maxrss`` at the end is the peak RSS (data + JAX + that one function); each runs
  twice, compiling into an empty persistent compilation cache, then loading from it
  (``*_cached``: the first-call overhead of a rerun, and the peak RSS without the compiler's);
- ``F_W1_entry`` / ``grad_W1_entry`` (with ``F`` / ``grad``): the same through kfjax's entry
  points (``loss_jit``, ``loss_and_grad_jit``), cold and warm (``*_cached``): with the compile
  cache on they also keep the traced program (:mod:`kfjax.core.export_cache`), so a warm first
  call neither traces nor compiles;
- ``compile_F_W1`` / ``compile_grad_W1`` (with ``F`` / ``grad``): where the compile time goes,
  tracing, lowering and XLA's compile timed alone through jax's ahead-of-time stages (``.trace``,
  ``.lower``, ``.compile``), cold and from a warm cache of their own (``*_cached``);
- ``batch`` (per workload): the 7 evaluations of one AdaGrad-FD step (x and x + h e_i) batched with
  ``jax.vmap`` (W1), 128 bias vectors batched (W2);
- ``passes`` (W1): ``kfjax.kalman_filter`` (the calibration pass) and ``kfjax.navigate`` (the
  navigation pass) alone, jitted;
- ``numpy`` (per workload): the plain NumPy per-sample loop of F (:mod:`peers.numpy_f`), checked
  equal to kfjax's F (1e-9 relative); on W1 it also records the calibration pass's linear model;
- ``kf_peers`` (W1's model): ``kfjax.linear_filter``, filterpy's loop, dynamax's ``lgssm_filter``;
- ``pyins`` (W1's navigation log): python-ins end to end and its numba kernel alone;
- ``montecarlo``: :func:`kfjax.montecarlo_kf` (the two-position KF over simulated seeds);
- ``distributed``: :func:`kfjax.studies.distributed_check.local_check`, 2 local ``jax.distributed``
  processes sweeping a tiny problem together against one process's loop (``distributed_equal``);
- ``optimisers`` (W3), ``io``: ``bench_optimisers.main``, ``bench_io.main``; with ``--all`` also
  ``loss``, ``navigation``, ``table3`` (``bench_loss``, ``bench_navigation``, ``bench_table3``:
  the older detailed scripts; ``table3`` at full scale takes hours).

A peer that is not installed is skipped with a note.  dynamax is looked for on the normal path
and then in ``--peer-site`` (default ``.bench-deps`` at the repository root, where
``pip install --no-deps --target .bench-deps dynamax tfp-nightly dm-tree six gast cloudpickle
decorator`` puts it without touching the project's jax).

The JSON (default ``benchmarks/results/run.json``; ``run_quick.json`` with ``--quick``) holds the
machine, the workloads, every part's raw numbers, the headline figures under the issue's names,
a ``targets`` table (name, value, target, met) and ``limits``: for each target not met, what
limits it, in words built from the run's own measurements (the passes timed alone, the compile
stages, the solvers' iterations).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tempfile
import time
from pathlib import Path

from kfjax.core import whole_loop

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from _child import emit, run_child  # noqa: E402

#: (name, comparison, threshold) of the speed issue's targets (issue 16 item 6; the names of issue
#: 9's that it does not restate keep their thresholds).  ``montecarlo_nees_verdict`` is the NEES
#: against its two-sided 95 % bounds: a conservative filter is reported as conservative, not met.
TARGETS = (
    ("speedup_F_vs_numpy", ">=", 100.0),
    ("F_W1_s", "<=", 0.5),
    ("grad_over_F_W1", "<=", 4.0),
    ("grad_peak_rss_over_forward", "<=", 1.5),
    ("grad_over_fd_vmap", "<=", 1.0),
    ("speedup_best_vs_adagrad_fd_vmap", ">=", 300.0),
    ("speedup_best_vs_adagrad_fd_seq", ">=", 1000.0),
    ("vmap128_per_eval_over_F", "<=", 0.1),
    ("speedup_kf_vs_dynamax", ">=", 3.0),
    ("speedup_kf_full_pass_vs_dynamax", ">=", 1.0),
    ("speedup_nav_vs_pyins", ">=", 3.0),
    ("speedup_nav_vs_pyins_kernel", ">=", 1.0),
    ("compile_F_s", "<=", 2.0),
    ("compile_grad_s", "<=", 6.0),
    ("compile_grad_cached_s", "<=", 1.0),
    ("montecarlo_within_3sigma", ">=", 0.99),
    ("montecarlo_nonfinite", "==", 0),
    ("montecarlo_nees_verdict", "==", "consistent"),
    ("sweep128_per_eval_over_F", "<=", 0.35),
    ("distributed_equal", "==", True),
)
WORKLOADS = {"W1": (None, None), "W2": (10.0, 10.0)}
DEFAULT_PARTS = ("F", "grad", "batch", "passes", "numpy", "kf_peers", "pyins", "montecarlo",
                 "distributed", "optimisers", "io")
EXTRA_PARTS = ("loss", "navigation", "table3")


# --------------------------------------------------------------------------------------------
# children (each in its own process)


def _setup(spec=None):
    import jax

    jax.config.update("jax_enable_x64", True)
    if spec and spec.get("cache_dir"):  # the persistent compilation cache (F and grad parts)
        jax.config.update("jax_compilation_cache_dir", spec["cache_dir"])
        jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.0)
    return jax


def _peak_rss_mib() -> float:
    import resource

    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def _load(spec):
    _setup(spec)
    import kfjax

    cal, nav = kfjax.load_log(spec["cal"]), kfjax.load_log(spec["nav"])
    kf, nv = WORKLOADS[spec["workload"]]
    noise = kfjax.KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)
    data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=kf, nav_rate_hz=nv,
                                      noise=noise)
    return data, cfg, cal, nav


def _first_and_later(call, repeat):
    """(first call s, later calls s list, last value): call() must block until ready."""
    t0 = time.perf_counter()
    val = call()
    first = time.perf_counter() - t0
    later = []
    for _ in range(max(1, repeat)):
        t0 = time.perf_counter()
        val = call()
        later.append(time.perf_counter() - t0)
    return first, later, val


def part_F(spec, grad=False):
    """F or its gradient on one workload: time, compile time, value, peak RSS."""
    data, cfg, _, _ = _load(spec)
    jax = _setup()
    import jax.numpy as jnp
    import numpy as np

    import kfjax

    if spec.get("entry") == "kfjax":
        # kfjax's own compiled entry points (what kfjax loss, calibrate --nav, the demo and
        # kfjax.objective.evaluate call): with the compile cache on, their traced program is kept
        # on disk too (kfjax.core.export_cache)
        from kfjax.objective.loss import loss_and_grad_jit, loss_jit

        def f(x, data, cfg):
            return loss_and_grad_jit(x, data, cfg)[1] if grad else loss_jit(x, data, cfg)
    else:
        fn = jax.grad(kfjax.loss) if grad else kfjax.loss
        f = jax.jit(fn, static_argnums=2)
    x = jnp.zeros(6)
    rss0 = _peak_rss_mib()
    first, later, val = _first_and_later(lambda: jax.block_until_ready(f(x, data, cfg)),
                                         spec["repeat"])
    peak = _peak_rss_mib()
    try:
        temp = f.lower(x, data, cfg).compile().memory_analysis().temp_size_in_bytes / 2**20
    except Exception:  # noqa: BLE001 - not every backend reports it
        temp = None
    out = {"workload": spec["workload"], "kf_steps": int(data.cal.hold.shape[0]),
           "nav_steps": int(data.nav.dtheta_rad.shape[0] // cfg.nav.decimation),
           "first_call_s": first, "later_calls_s": later,
           "time_s": float(np.median(later)), "compile_s": first - later[0],
           "peak_rss_before_call_mib": rss0, "peak_rss_mib": peak, "xla_temp_mib": temp,
           "compile_cache": "warm" if spec.get("cached") else "cold",
           "entry": spec.get("entry", "jax.jit")}
    if grad:
        out["grad"] = np.asarray(val).tolist()
    else:
        out["F_m"] = float(val)
    return out


def part_grad(spec):
    return part_F(spec, grad=True)


def part_batch(spec):
    """vmap-batched evaluations of F: the 7 of one AdaGrad-FD step, or 128 bias vectors."""
    data, cfg, _, _ = _load(spec)
    jax = _setup()
    import jax.numpy as jnp
    import numpy as np

    import kfjax

    n = spec["batch"]
    if n == 7:  # x and x + h e_i, as AdaGrad-FD evaluates them (h = 1e-3 scaled units)
        X = jnp.concatenate([jnp.zeros((1, 6)), 1e-3 * jnp.eye(6)])
    else:
        X = jnp.asarray(np.random.default_rng(0).normal(0.0, 1.0, (n, 6))
                        * np.array([0.01] * 3 + [50.0] * 3))
    f = jax.jit(jax.vmap(kfjax.loss, in_axes=(0, None, None)), static_argnums=2)
    first, later, val = _first_and_later(lambda: jax.block_until_ready(f(X, data, cfg)),
                                         spec["repeat"])
    t = float(np.median(later))
    return {"workload": spec["workload"], "batch": n, "time_s": t, "per_eval_s": t / n,
            "compile_s": first - later[0], "F0_m": float(val[0]),
            "peak_rss_mib": _peak_rss_mib()}


def part_sweep(spec):
    """``kfjax.sweep_loss`` over 128 bias vectors on the host's devices (the child is started
    with ``--xla_force_host_platform_device_count`` = the CPU count), the same vectors as
    ``batch``'s, with the execution ``"auto"`` picks (kfjax.studies.execution): what a user's
    batch sweep gets from this machine's cores."""
    data, cfg, _, _ = _load(spec)
    jax = _setup()
    import numpy as np

    import kfjax

    n = spec["batch"]
    X = np.random.default_rng(0).normal(0.0, 1.0, (n, 6)) * np.array([0.01] * 3 + [50.0] * 3)

    def call():
        return kfjax.sweep_loss(X, data, cfg, chunk=n, progress=False)

    first, later, val = _first_and_later(call, spec["repeat"])
    t = float(np.median(later))
    return {"workload": spec["workload"], "batch": n, "devices": len(jax.devices()),
            "time_s": t, "per_eval_s": t / n, "compile_s": first - later[0],
            "F0_m": float(val[0]), "execution": val.execution}


def part_distributed(spec):
    """2 local ``jax.distributed`` processes (gloo) sweep a tiny problem together; their F
    against this process's plain loop of the jitted F
    (kfjax.studies.distributed_check.local_check)."""
    _setup()
    from kfjax.studies.distributed_check import local_check

    return local_check(2, timeout_s=spec.get("timeout_s", 300))


def part_compile(spec):
    """Where the compile time of F or its gradient (W1) goes, in a fresh process: tracing to a
    jaxpr, lowering to StableHLO and XLA's compilation (or, from a warm persistent cache, its
    load), each timed alone through jax's ahead-of-time stages."""
    data, cfg, _, _ = _load(spec)
    jax = _setup()
    import jax.numpy as jnp

    import kfjax

    fn = jax.grad(kfjax.loss) if spec["program"] == "grad" else kfjax.loss
    f = jax.jit(fn, static_argnums=2)
    x = jnp.zeros(6)
    t0 = time.perf_counter()
    traced = f.trace(x, data, cfg)
    t1 = time.perf_counter()
    lowered = traced.lower()
    t2 = time.perf_counter()
    compiled = lowered.compile()
    t3 = time.perf_counter()
    jax.block_until_ready(compiled(x, data))  # (cfg is static: compiled in)
    return {"workload": spec["workload"], "program": spec["program"],
            "compile_cache": "warm" if spec.get("cached") else "cold",
            "trace_s": t1 - t0, "lower_s": t2 - t1, "xla_compile_s": t3 - t2,
            "total_s": t3 - t0, "stablehlo_chars": len(lowered.as_text())}


def part_passes(spec):
    """The calibration KF pass and the navigation pass of F alone (W1), jitted."""
    data, cfg, _, nav = _load(spec)
    jax = _setup()
    import numpy as np

    import kfjax

    kf = jax.jit(kfjax.kalman_filter, static_argnums=2)
    first_kf, later_kf, res = _first_and_later(
        lambda: jax.block_until_ready(kf(data.cal, data.noise, cfg.kalman)), spec["repeat"])
    d = data.nav
    s0 = kfjax.static_state(d.C_bn0, d.lat_rad, d.lon_rad, d.height_m)
    dt = float(d.dt_s)

    def nav_fn(dth, dv, s0):
        _, h = kfjax.navigate(dth, dv, dt, s0, config=cfg.nav)
        return kfjax.horizontal_rmse_m(h.pos_en_m)

    nf = jax.jit(nav_fn)
    first_nav, later_nav, rmse = _first_and_later(
        lambda: jax.block_until_ready(nf(d.dtheta_rad, d.dv_m_per_s, s0)), spec["repeat"])
    n_kf = int(data.cal.hold.shape[0])
    n_nav = int(d.dtheta_rad.shape[0] // cfg.nav.decimation)
    t_kf, t_nav = float(np.median(later_kf)), float(np.median(later_nav))
    return {"workload": spec["workload"], "kf_steps": n_kf, "nav_steps": n_nav,
            "kalman_filter_s": t_kf, "kalman_us_per_step": 1e6 * t_kf / n_kf,
            "kalman_compile_s": first_kf - later_kf[0],
            "navigate_s": t_nav, "navigate_us_per_step": 1e6 * t_nav / n_nav,
            "navigate_compile_s": first_nav - later_nav[0],
            "navigate_rmse_m_zero_bias": float(rmse),
            "kalman_bad_step": int(res.bad_step)}


def part_numpy(spec):
    """The NumPy per-sample loop of F (and, with ``model``, the calibration pass's linear model)."""
    data, cfg, _, _ = _load(spec)
    import numpy as np
    from peers.numpy_f import numpy_loss

    rec = {} if spec.get("model") else None
    t0 = time.perf_counter()
    val = numpy_loss(np.zeros(6), data, cfg, rec)
    t = time.perf_counter() - t0
    if rec is not None:
        np.savez(spec["model"], **rec)
    return {"workload": spec["workload"], "time_s": t, "F_m": val,
            "recorded_model": rec is not None,
            "note": "one call (a per-sample Python loop: no compilation, no warm-up needed)"
                    + ("; the linear model was recorded during it (two list appends a KF step)"
                       if rec is not None else "")}


def part_kf_peers(spec):
    """The calibration pass's linear model filtered by kfjax, filterpy and dynamax."""
    _setup()
    import numpy as np
    from peers import kf_peers

    with np.load(spec["model"]) as z:
        m = {k: z[k] for k in z.files}
    out = {"steps": int(m["Phis"].shape[0]), "kfjax": kf_peers.run_kfjax(m, spec["repeat"])}
    out["filterpy"] = kf_peers.run_filterpy(m, 1)
    out["dynamax"] = kf_peers.run_dynamax(m, spec["repeat"], spec.get("peer_site"))
    for k in ("filterpy", "dynamax"):
        if "x_final" in out[k]:
            out[k]["x_final_rel_diff_vs_kfjax"] = kf_peers.relative_difference(
                out["kfjax"]["x_final"], out[k]["x_final"])
            out[k]["P_diag_rel_diff_vs_kfjax"] = kf_peers.relative_difference(
                out["kfjax"]["P_final_diag"], out[k]["P_final_diag"])
    return out


def part_pyins(spec):
    """python-ins on W1's navigation log (zero bias compensation, like ``passes``' navigate)."""
    from peers import pyins_nav

    why = pyins_nav.available()
    if why:
        return {"skipped": why}
    data, cfg, _, nav = _load(spec)
    import numpy as np

    d = data.nav
    r = pyins_nav.run(np.asarray(d.dtheta_rad), np.asarray(d.dv_m_per_s), float(d.dt_s),
                      np.asarray(d.C_bn0), float(d.lat_rad), float(d.lon_rad),
                      float(d.height_m), repeat=spec["repeat"])
    import pyins

    r["version"] = getattr(pyins, "__version__", None)
    return r


def part_montecarlo(spec):
    _setup()
    import kfjax

    n = spec["seeds"]
    t0 = time.perf_counter()
    res = kfjax.montecarlo_kf(n, progress=False)
    t = time.perf_counter() - t0
    return {"seeds": n, "time_s": t, "within_3sigma": float(res.within_3sigma),
            "nonfinite": int(res.nonfinite), "non_psd": int(res.non_psd),
            "summary": res.to_dict()}


SCRIPTS = {"optimisers": "bench_optimisers", "io": "bench_io", "loss": "bench_loss",
           "navigation": "bench_navigation", "table3": "bench_table3"}


def part_script(spec):
    """One of the detailed scripts, through its ``main(argv)``; returns its JSON."""
    import importlib

    mod = importlib.import_module(SCRIPTS[spec["name"]])
    rc = mod.main(spec["argv"] + ["--json", spec["out"]])
    out = json.loads(Path(spec["out"]).read_text())
    out["returncode"] = rc
    return out


PARTS = {"F": part_F, "grad": part_grad, "compile": part_compile, "batch": part_batch,
         "passes": part_passes,
         "numpy": part_numpy, "kf_peers": part_kf_peers, "pyins": part_pyins,
         "montecarlo": part_montecarlo, "script": part_script, "sweep": part_sweep,
         "distributed": part_distributed}


# --------------------------------------------------------------------------------------------
# the parent


def _run_child(part, spec, timeout_s):
    env = dict(os.environ)
    env["PYTHONPATH"] = str(ROOT) + os.pathsep + env.get("PYTHONPATH", "")
    if spec.get("whole_loop") is False:  # the same part without whole-loop compilation
        env[whole_loop.ENV] = "0"
        env["XLA_FLAGS"] = whole_loop.without_option(env.get("XLA_FLAGS", ""))
    if spec.get("host_devices"):
        env["XLA_FLAGS"] = (env.get("XLA_FLAGS", "") + " --xla_force_host_platform_device_count="
                            f"{int(spec['host_devices'])}").strip()
    return run_child(__file__, ["--_part", part, json.dumps(spec)], env=env, timeout_s=timeout_s)


def _get(d, *keys):
    for k in keys:
        if not isinstance(d, dict) or k not in d or d[k] is None:
            return None
        d = d[k]
    return d


def _ratio(a, b):
    if a is None or b is None or b == 0:
        return None
    return a / b


def headline(parts) -> tuple[dict, dict]:
    """The issue's figures from the parts' raw numbers, and a note per figure left null."""
    F1, F2 = parts.get("F_W1"), parts.get("F_W2")
    g1, g2 = parts.get("grad_W1"), parts.get("grad_W2")
    notes = {}
    h = {
        "F_W1_s": _get(F1, "time_s"),
        "F_W2_s": _get(F2, "time_s"),
        "F_W1_m": _get(F1, "F_m"),
        "numpy_F_W1_s": _get(parts, "numpy_W1", "time_s"),
        "speedup_F_vs_numpy": _ratio(_get(parts, "numpy_W1", "time_s"), _get(F1, "time_s")),
        "speedup_F_vs_numpy_W2": _ratio(_get(parts, "numpy_W2", "time_s"), _get(F2, "time_s")),
        "grad_W1_s": _get(g1, "time_s"),
        "grad_over_F_W1": _ratio(_get(g1, "time_s"), _get(F1, "time_s")),
        "grad_over_F_W2": _ratio(_get(g2, "time_s"), _get(F2, "time_s")),
        "grad_peak_rss_over_forward": _ratio(_get(parts, "grad_W1_cached", "peak_rss_mib"),
                                             _get(parts, "F_W1_cached", "peak_rss_mib")),
        "grad_peak_rss_over_forward_with_compile": _ratio(_get(g1, "peak_rss_mib"),
                                                          _get(F1, "peak_rss_mib")),
        "grad_xla_temp_over_forward": _ratio(_get(g1, "xla_temp_mib"), _get(F1, "xla_temp_mib")),
        "compile_F_cached_s": _get(parts, "F_W1_entry_cached", "compile_s"),
        "compile_grad_cached_s": _get(parts, "grad_W1_entry_cached", "compile_s"),
        "compile_F_cached_plain_jit_s": _get(parts, "F_W1_cached", "compile_s"),
        "compile_grad_cached_plain_jit_s": _get(parts, "grad_W1_cached", "compile_s"),
        "fd_vmap_W1_s": _get(parts, "batch_W1", "time_s"),
        "grad_over_fd_vmap": _ratio(_get(g1, "time_s"), _get(parts, "batch_W1", "time_s")),
        "speedup_best_vs_adagrad_fd_vmap": _get(parts, "optimisers",
                                                "speedup_best_vs_adagrad_fd_vmap"),
        "speedup_best_vs_adagrad_fd_seq": _get(parts, "optimisers",
                                               "speedup_best_vs_adagrad_fd_seq"),
        "vmap128_per_eval_over_F": _ratio(_get(parts, "batch_W2", "per_eval_s"),
                                          _get(F2, "time_s")),
        "sweep128_sharded_per_eval_over_F": _ratio(_get(parts, "sweep_W2", "per_eval_s"),
                                                   _get(F2, "time_s")),
        "sweep_devices": _get(parts, "sweep_W2", "devices"),
        "sweep128_per_eval_over_F": _ratio(_get(parts, "sweep_W2", "per_eval_s"),
                                           _get(F2, "time_s")),
        "sweep_execution": _get(parts, "sweep_W2", "execution"),
        "distributed_equal": _get(parts, "distributed", "equal"),
        "distributed_max_rel_diff": _get(parts, "distributed", "max_rel_diff"),
        "speedup_kf_vs_dynamax": _ratio(_get(parts, "kf_peers", "dynamax", "time_s"),
                                        _get(parts, "kf_peers", "kfjax", "time_s")),
        "speedup_kf_full_pass_vs_dynamax": _ratio(
            _get(parts, "kf_peers", "dynamax", "time_s"),
            _get(parts, "passes_W1", "kalman_filter_s")),
        "speedup_kf_vs_filterpy": _ratio(_get(parts, "kf_peers", "filterpy", "time_s"),
                                         _get(parts, "kf_peers", "kfjax", "time_s")),
        "speedup_nav_vs_pyins": _ratio(_get(parts, "pyins", "end_to_end_s"),
                                       _get(parts, "passes_W1", "navigate_s")),
        "speedup_nav_vs_pyins_kernel": _ratio(_get(parts, "pyins", "kernel_s"),
                                              _get(parts, "passes_W1", "navigate_s")),
        "compile_F_s": _get(F1, "compile_s"),
        "compile_grad_s": _get(g1, "compile_s"),
        "compile_F_W2_s": _get(F2, "compile_s"),
        "compile_grad_W2_s": _get(g2, "compile_s"),
        "montecarlo_within_3sigma": _get(parts, "montecarlo", "within_3sigma"),
        "montecarlo_nonfinite": _get(parts, "montecarlo", "nonfinite"),
        "montecarlo_nees_mean": _get(parts, "montecarlo", "summary", "nees_mean"),
        "montecarlo_nees_bounds_95": _get(parts, "montecarlo", "summary", "nees_bounds_95"),
        "montecarlo_nees_verdict": _get(parts, "montecarlo", "summary", "nees_verdict"),
    }
    # whole-loop compilation on / off, side by side in this run (the *_plain parts: off)
    for w in ("W1", "W2"):
        for kind in ("F", "grad"):
            on, off = parts.get(f"{kind}_{w}"), parts.get(f"{kind}_{w}_plain")
            h[f"{kind}_{w}_whole_loop_off_s"] = _get(off, "time_s")
            h[f"whole_loop_speedup_{kind}_{w}"] = _ratio(_get(off, "time_s"), _get(on, "time_s"))
            h[f"compile_{kind}_{w}_whole_loop_off_s"] = _get(off, "compile_s")
        fj_off = _get(parts, f"F_{w}_plain", "F_m")
        fj_on = _get(parts, f"F_{w}", "F_m")
        h[f"whole_loop_F_relative_difference_{w}"] = (
            abs(fj_off - fj_on) / abs(fj_off) if fj_on is not None and fj_off is not None
            else None)
    for pas in ("kalman", "navigate"):
        h[f"whole_loop_speedup_{pas}_pass_W1"] = _ratio(
            _get(parts, "passes_W1_plain", f"{pas}_us_per_step" if pas == "kalman"
                 else "navigate_us_per_step"),
            _get(parts, "passes_W1", f"{pas}_us_per_step" if pas == "kalman"
                 else "navigate_us_per_step"))
    for w in ("W1", "W2"):
        fj, fn = _get(parts, f"F_{w}", "F_m"), _get(parts, f"numpy_{w}", "F_m")
        h[f"numpy_F_relative_difference_{w}"] = (abs(fn - fj) / abs(fj)
                                                 if fj is not None and fn is not None else None)
    why = {"speedup_kf_vs_dynamax": _get(parts, "kf_peers", "dynamax", "skipped"),
           "speedup_nav_vs_pyins": _get(parts, "pyins", "skipped"),
           "speedup_nav_vs_pyins_kernel": _get(parts, "pyins", "skipped"),
           "montecarlo_within_3sigma": _get(parts, "montecarlo", "skipped"),
           "montecarlo_nonfinite": _get(parts, "montecarlo", "skipped"),
           "montecarlo_nees_verdict": _get(parts, "montecarlo", "skipped"),
           "distributed_equal": (_get(parts, "distributed", "skipped")
                                 or _get(parts, "distributed", "error"))}
    for k, v in h.items():
        if v is None:
            notes[k] = why.get(k) or "the part it comes from was not run or failed (see parts)"
    return h, notes


def limits(h, parts, targets) -> dict:
    """For each target not met, what limits it, in words built from this run's own measurements
    (the passes timed alone, the compile stages, the solvers' iterations)."""
    unmet = {r["name"] for r in targets if r["met"] is False}
    threshold = {name: thr for name, _, thr in TARGETS}
    out = {}
    pw = parts.get("passes_W1") or {}
    if "F_W1_s" in unmet and "kalman_filter_s" in pw:
        need_us = 1e6 * (threshold["F_W1_s"] - pw["navigate_s"]) / pw["kf_steps"]
        out["F_W1_s"] = (
            f"F at W1 runs the calibration KF at 200 Hz ({pw['kf_steps']} steps x "
            f"{pw['kalman_us_per_step']:.2f} us = {pw['kalman_filter_s']:.3f} s) and the "
            f"navigation ({pw['nav_steps']} steps x {pw['navigate_us_per_step']:.2f} us = "
            f"{pw['navigate_s']:.3f} s), each pass timed alone; {threshold['F_W1_s']:g} s "
            "needs the KF step at "
            f"{need_us:.2f} us. Each pass is one hoisted loop, so its step costs its arithmetic "
            "(the 12-state covariance predict and update), not kernel launches")
    if "grad_over_F_W1" in unmet and h.get("grad_over_F_W1") is not None:
        out["grad_over_F_W1"] = (
            f"reverse mode: the gradient ({h['grad_W1_s']:.3f} s) runs the forward pass, "
            "recomputes each checkpointed stretch's forward, then the adjoint of every step: "
            f"{h['grad_over_F_W1']:.2f} F; benchmarks/bench_checkpoint.py measures the "
            "checkpoint levels (none it measured was faster than the default on this CPU)")
    for name, prog in (("compile_F_s", "F"), ("compile_grad_s", "grad"),
                       ("compile_grad_cached_s", "grad")):
        if name not in unmet:
            continue
        key = f"compile_{prog}_W1" + ("_cached" if name.endswith("cached_s") else "")
        if name == "compile_grad_cached_s":  # (the figure is the entry point's: no tracing)
            e = parts.get("grad_W1_entry_cached") or {}
            if "compile_s" in e:
                out[name] = (
                    f"kfjax's gradient at W1 from warm caches: {e['compile_s']:.2f} s of first "
                    "call over a later one, with no tracing or lowering (the program comes from "
                    "kfjax.core.export_cache): what remains is XLA's load of the executable "
                    "and the first run's dispatch")
                continue
        c = parts.get(key) or {}
        if "trace_s" in c:
            out[name] = (
                f"{prog} at W1 ({c['compile_cache']} cache), timed by stage: tracing "
                f"{c['trace_s']:.2f} s, lowering to StableHLO {c['lower_s']:.2f} s, XLA "
                + ("compile" if c["compile_cache"] == "cold" else "load from the cache")
                + f" {c['xla_compile_s']:.2f} s (total {c['total_s']:.2f} s); the target "
                "figure is the first call less a later one, so it also holds the first run's "
                "dispatch")
    if "vmap128_per_eval_over_F" in unmet and h.get("vmap128_per_eval_over_F") is not None:
        out["vmap128_per_eval_over_F"] = (
            f"a vmapped batch of 128 costs {h['vmap128_per_eval_over_F']:.2f} F an evaluation "
            "(the step's arithmetic grows with the batch; only launch overhead is shared); "
            f"sweep_loss chooses its execution by a measured rule ({h.get('sweep_execution')}: "
            f"{_fmt(h.get('sweep128_per_eval_over_F'))} F an evaluation)")
    opt = parts.get("optimisers") or {}
    if "speedup_best_vs_adagrad_fd_seq" in unmet and opt.get("best"):
        b = opt["solvers"][opt["best"]]
        fd = opt["adagrad_fd"]["sequential"]
        out["speedup_best_vs_adagrad_fd_seq"] = (
            f"the best solver ({opt['best']}) reaches AdaGrad-FD's final loss in "
            f"{b['iterations']} iteration(s), {b['wall_time_s']:.3f} s (one Jacobian of the "
            "residuals and its solve); the paper's sequential AdaGrad-FD is itself fast under "
            f"whole-loop compilation: {fd['per_iteration_ms']:.1f} ms an iteration of 7 F, "
            f"{fd['wall_time_s']:.1f} s for {fd['iterations']}")
    if "montecarlo_nees_verdict" in unmet and h.get("montecarlo_nees_mean") is not None:
        lo, hi = h["montecarlo_nees_bounds_95"]
        noise = _get(parts, "montecarlo", "summary", "noise") or {}
        vel, rule = noise.get("vel_noise_m_per_s"), noise.get("vel_noise_rule", "given")
        side = "below" if h["montecarlo_nees_mean"] < lo else "above"
        if rule == "given":
            why = (f"the filter's sigma are upper bounds, from PSINS' fixed zero-velocity "
                   f"tolerance ({_fmt(vel)} m/s at 100 Hz) on a simulated base that is exactly "
                   "still")
        else:
            why = (f"with the zero-velocity noise from the VRW ({rule}), what remains is the "
                   "filter's initial attitude prior (0.1, 0.1, 0.5 deg) on seeds started from "
                   "the true attitude: the sigma of the biases correlated with the attitude (the "
                   "east gyro) come out too large; told of 1e-3 deg every component's error "
                   "spread is 0.98-1.02 of its sigma but the vertical gyro's "
                   "(docs: sweeps guide, Monte-Carlo)")
        out["montecarlo_nees_verdict"] = (
            f"mean NEES {h['montecarlo_nees_mean']:.2f} {side} its 95 % bounds "
            f"{lo:.2f}-{hi:.2f}: {why}")
    return out


def targets_table(h) -> list[dict]:
    ops = {">=": lambda a, b: a >= b, "<=": lambda a, b: a <= b, "==": lambda a, b: a == b}
    rows = []
    for name, op, thr in TARGETS:
        v = h.get(name)
        shown = (str(thr).lower() if isinstance(thr, bool) else thr if isinstance(thr, str)
                 else format(thr, "g"))
        rows.append({"name": name, "value": v, "target": f"{op} {shown}",
                     "met": None if v is None else bool(ops[op](v, thr))})
    return rows


def _fmt(v):
    if v is None:
        return "null"
    if isinstance(v, float):
        return f"{v:.4g}" if (abs(v) >= 1e-3 or v == 0) else f"{v:.3e}"
    return str(v)


def _print_report(report):
    m = report["machine"]
    print(f"\nkfjax benchmark ({'quick' if report['quick'] else 'full'}): {m['cpu_model']}, "
          f"{m['cpu_count']} CPUs, python {m['python']}, jax {m['jax']}, numpy {m['numpy']}, "
          f"load {m['load_average_1_5_15min']} -> {report['load_average_end']}; "
          f"{report['run_s']:.0f} s")
    print(f"{'target':<34}{'value':>12}{'target':>12}{'met':>6}")
    for r in report["targets"]:
        met = "-" if r["met"] is None else ("yes" if r["met"] else "no")
        print(f"{r['name']:<34}{_fmt(r['value']):>12}{r['target']:>12}{met:>6}")
    print("other figures:")
    tnames = {t[0] for t in TARGETS}
    for k, v in report["figures"].items():
        if k not in tnames:
            print(f"  {k:<44}{_fmt(v):>12}")
    for k, v in report["notes"].items():
        print(f"  note {k}: {v}")
    for k, v in report.get("limits", {}).items():
        print(f"  limit {k}: {v}")
    for k, v in report["parts"].items():
        if isinstance(v, dict) and v.get("error"):
            print(f"  part {k} FAILED: {v['error'][:300]}")


def _write_json(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(json.dumps(obj, indent=2) + "\n")
    os.replace(tmp, path)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="small workloads (a few minutes)")
    ap.add_argument("--json", default=None,
                    help="output (default benchmarks/results/run.json, run_quick.json if --quick)")
    ap.add_argument("--parts", default=None,
                    help=f"comma-separated subset of {','.join(DEFAULT_PARTS + EXTRA_PARTS)} "
                         "(none: no part, the report's structure only)")
    ap.add_argument("--all", action="store_true",
                    help="also the older detailed scripts: " + ", ".join(EXTRA_PARTS))
    ap.add_argument("--peer-site", default=str(ROOT / ".bench-deps"),
                    help="extra package folder searched (after the normal path) for dynamax")
    ap.add_argument("--cal-s", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--nav-s", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--_part", nargs=2, help=argparse.SUPPRESS)
    ap.add_argument("--rebuild", metavar="REPORT.json",
                    help="recompute the figures, targets and limits of an earlier report from "
                         "its own parts (no measurement; after a change to how they are derived) "
                         "and write it back (or to --json)")
    args = ap.parse_args(argv)
    if args.rebuild:
        path = Path(args.rebuild)
        report = json.loads(path.read_text())
        report["figures"], report["notes"] = headline(report["parts"])
        report["targets"] = targets_table(report["figures"])
        report["limits"] = limits(report["figures"], report["parts"], report["targets"])
        out = Path(args.json) if args.json else path
        _write_json(out, report)
        _print_report(report)
        print(f"rebuilt {out} from its parts")
        return 0
    if args._part:
        res = PARTS[args._part[0]](json.loads(args._part[1]))
        if isinstance(res, dict):
            res["whole_loop"] = whole_loop.requested()
        emit(res)
        return 0

    _setup()
    from _machine import load_average, machine_info

    import kfjax

    t_run = time.perf_counter()
    machine = machine_info()
    parts_wanted = ([] if args.parts == "none" else args.parts.split(",") if args.parts
                    else list(DEFAULT_PARTS) + (list(EXTRA_PARTS) if args.all else []))
    unknown = set(parts_wanted) - set(DEFAULT_PARTS + EXTRA_PARTS)
    if unknown:
        ap.error(f"unknown parts {sorted(unknown)}")
    q = args.quick
    out_path = Path(args.json) if args.json else HERE / "results" / (
        "run_quick.json" if q else "run.json")
    if q:
        sim = dict(calibration_duration_s=args.cal_s or 120.0,
                   navigation_duration_s=args.nav_s or 300.0)
    else:
        sim = {}
        if args.cal_s:
            sim["calibration_duration_s"] = args.cal_s
        if args.nav_s:
            sim["navigation_duration_s"] = args.nav_s
    rep_F, rep_grad = (2, 1) if q else (3, 2)
    timeout = 1200 if q else 3600
    need_data = bool(set(parts_wanted) & {"F", "grad", "batch", "passes", "numpy", "kf_peers",
                                          "pyins"})
    parts = {}
    with tempfile.TemporaryDirectory(prefix="kfjax-bench-") as tmp:
        cp, npth = os.path.join(tmp, "cal.mcap"), os.path.join(tmp, "nav.mcap")
        t0 = time.perf_counter()
        if need_data:
            cal, nav = kfjax.simulate_paper(0, rate_hz=200.0, **sim)
            kfjax.save_log(cp, cal)
            kfjax.save_log(npth, nav)
            cal_s, nav_s = cal.duration_s, nav.duration_s
        else:  # nothing reads the logs: their nominal durations
            cal_s = sim.get("calibration_duration_s", 1200.0)
            nav_s = sim.get("navigation_duration_s", 3600.0)
        sim_s = time.perf_counter() - t0
        model = os.path.join(tmp, "model.npz")
        base = {"cal": cp, "nav": npth, "peer_site": args.peer_site}
        plan = []
        for w in WORKLOADS:
            # each twice: compiling into an empty persistent cache, then loading from it (a
            # rerun: its first call has no compilation, its peak RSS none of the compiler's)
            cache = {"cache_dir": os.path.join(tmp, f"jax-cache-{w}")}
            if "F" in parts_wanted:
                spec = {**base, **cache, "workload": w, "repeat": rep_F}
                plan.append((f"F_{w}", "F", spec))
                plan.append((f"F_{w}_cached", "F", {**spec, "cached": True}))
            if "grad" in parts_wanted:
                spec = {**base, **cache, "workload": w, "repeat": rep_grad}
                plan.append((f"grad_{w}", "grad", spec))
                plan.append((f"grad_{w}_cached", "grad", {**spec, "cached": True}))
            # the same through kfjax's entry points, whose traced programs the cache keeps too
            # (W1 only; a cache of its own, cold then warm)
            for prog in ("F", "grad"):
                if w == "W1" and prog in parts_wanted:
                    spec = {**base, "workload": w, "entry": "kfjax",
                            "repeat": rep_F if prog == "F" else rep_grad,
                            "cache_dir": os.path.join(tmp, f"jax-cache-entry-{prog}")}
                    plan.append((f"{prog}_{w}_entry", prog, spec))
                    plan.append((f"{prog}_{w}_entry_cached", prog, {**spec, "cached": True}))
            # where the compile time goes (W1 only): a cache of its own, cold then warm
            for prog in ("F", "grad"):
                if w == "W1" and prog in parts_wanted:
                    spec = {**base, "workload": w, "program": prog,
                            "cache_dir": os.path.join(tmp, f"jax-cache-compile-{prog}")}
                    plan.append((f"compile_{prog}_{w}", "compile", spec))
                    plan.append((f"compile_{prog}_{w}_cached", "compile",
                                 {**spec, "cached": True}))
            # the same without whole-loop compilation (kfjax.core.whole_loop), no cache
            if "F" in parts_wanted:
                plan.append((f"F_{w}_plain", "F", {**base, "workload": w, "repeat": rep_F,
                                                   "whole_loop": False}))
            if "grad" in parts_wanted:
                plan.append((f"grad_{w}_plain", "grad", {**base, "workload": w,
                                                         "repeat": rep_grad,
                                                         "whole_loop": False}))
        if "batch" in parts_wanted:
            plan.append(("batch_W1", "batch", {**base, "workload": "W1", "batch": 7,
                                               "repeat": rep_grad}))
            plan.append(("batch_W2", "batch", {**base, "workload": "W2", "batch": 128,
                                               "repeat": rep_grad}))
            plan.append(("sweep_W2", "sweep", {**base, "workload": "W2", "batch": 128,
                                               "repeat": rep_grad,
                                               "host_devices": os.cpu_count() or 1}))
        if "passes" in parts_wanted:
            plan.append(("passes_W1", "passes", {**base, "workload": "W1", "repeat": rep_F}))
            plan.append(("passes_W1_plain", "passes", {**base, "workload": "W1",
                                                       "repeat": rep_F, "whole_loop": False}))
        if "numpy" in parts_wanted or "kf_peers" in parts_wanted:
            plan.append(("numpy_W1", "numpy", {**base, "workload": "W1", "model": model}))
        if "numpy" in parts_wanted:
            plan.append(("numpy_W2", "numpy", {**base, "workload": "W2"}))
        if "kf_peers" in parts_wanted:
            plan.append(("kf_peers", "kf_peers", {**base, "model": model, "repeat": rep_F}))
        if "pyins" in parts_wanted:
            plan.append(("pyins", "pyins", {**base, "workload": "W1", "repeat": rep_F}))
        if "montecarlo" in parts_wanted:
            plan.append(("montecarlo", "montecarlo", {"seeds": 100 if q else 1000}))
        if "distributed" in parts_wanted:
            plan.append(("distributed", "distributed", {"timeout_s": 300}))
        script_argv = {
            "optimisers": ["--quick"] if q else [],
            "io": (["--samples", "200000", "--text-samples", "20000", "--ros2-samples", "5000",
                    "--repeat", "1"] if q else []),
            "loss": ["--quick"] if q else [],
            "navigation": ["--quick"] if q else [],
            "table3": (["--scale", "quick", "--iterations", "50", "--holdout-iterations", "20",
                        "--seeds", "1", "--fresh"] if q else []),
        }
        for name in SCRIPTS:
            if name in parts_wanted:
                plan.append((name, "script", {"name": name, "argv": script_argv[name],
                                              "out": os.path.join(tmp, f"{name}.json")}))
        for key, part, spec in plan:
            print(f"[run.py] {key} ...", file=sys.stderr, flush=True)
            res = _run_child(part, spec, timeout)
            parts[key] = res
            msg = res.get("error") or res.get("skipped") or f"{res.get('part_wall_s', 0):.1f} s"
            print(f"[run.py] {key}: {msg[:300]}", file=sys.stderr, flush=True)
    figures, notes = headline(parts)
    report = {
        "benchmark": "run.py (issue 9)",
        "quick": q,
        "machine": machine,
        "load_average_end": load_average(),
        "run_s": time.perf_counter() - t_run,
        "workloads": {
            "W1": {"calibration_s": cal_s, "navigation_s": nav_s,
                   "rate_hz": 200.0, "kf_rate_hz": 200.0, "nav_rate_hz": 200.0,
                   "x": [0.0] * 6, "init": "truth", "seed": 0, "simulate_s": sim_s},
            "W2": {"calibration_s": cal_s, "navigation_s": nav_s,
                   "rate_hz": 200.0, "kf_rate_hz": 10.0, "nav_rate_hz": 10.0},
            "W3": "bench_optimisers.py's scale (kfjax.QUICK_SCALE data, KF and navigation at "
                  "2 Hz); AdaGrad-FD 5000 iterations (500 with --quick)",
        },
        "method": {
            "times": "median of the later calls in a fresh process per part; compile = first "
                     "call minus a later call (same process)",
            "peak_rss": "grad_peak_rss_over_forward: ru_maxrss of the grad process over the F "
                        "process, both loading their program from the persistent compilation "
                        "cache (data + JAX + the compiled program + its run); *_with_compile: "
                        "the same of the processes that compiled them (the compiler's peak "
                        "included); grad_xla_temp_over_forward: XLA's temporary buffers",
            "compile_stages": "compile_F_W1 / compile_grad_W1 (parts): tracing, lowering and "
                              "XLA's compile (or, *_cached, its load from the persistent "
                              "cache) timed alone through jax's ahead-of-time stages, in a "
                              "fresh process with a cache of its own",
            "limits": "limits: for each target not met, what limits it, built from this run's "
                      "own measurements",
            "compile_cached": "compile_F_cached_s / compile_grad_cached_s: first call minus a "
                              "later call of kfjax's entry points (kfjax.objective.loss.loss_jit "
                              "and loss_and_grad_jit, which kfjax loss, calibrate --nav, the demo "
                              "and kfjax.objective.evaluate call) in a fresh process whose "
                              "caches a cold run filled: XLA's executable from the persistent "
                              "compilation cache, the traced and lowered program from "
                              "kfjax.core.export_cache (parts F_W1_entry*, grad_W1_entry*). "
                              "*_plain_jit_s: the same of a plain jax.jit(jax.grad(kfjax.loss)) "
                              "(parts F_W1_cached, grad_W1_cached), which the compile cache "
                              "alone serves (what remains is tracing and lowering)",
            "whole_loop": "every part runs with whole-loop compilation (kfjax.core.whole_loop, "
                          "set by import kfjax); the *_plain parts and the *_whole_loop_off_s "
                          "figures run the same code with KFJAX_WHOLE_LOOP=0, in the same run; "
                          "whole_loop_speedup_* = off / on",
            "grad_over_fd_vmap": "grad F (W1) over the 7 evaluations of one AdaGrad-FD step "
                                 "batched with vmap (W1)",
            "vmap128_per_eval_over_F": "128 bias vectors batched with vmap on W2, time per "
                                       "vector over one F of W2",
            "sweep128_sharded_per_eval_over_F": "the same 128 vectors through kfjax.sweep_loss "
                                                "on sweep_devices host devices (one per CPU "
                                                "core) with the execution auto picks "
                                                "(sweep_execution), time per vector over one F "
                                                "of W2; sweep128_per_eval_over_F the same",
            "distributed_equal": "kfjax.studies.distributed_check.local_check: 2 local "
                                 "jax.distributed processes (gloo) sweep 5 points of a tiny "
                                 "problem together; true when every process returns all 5 F "
                                 "within 1e-12 relative of one process's loop of the jitted F",
            "speedup_kf_vs_dynamax": "dynamax lgssm_filter over kfjax.linear_filter on the "
                                     "W1 calibration pass's recorded linear model (jit, both); "
                                     "speedup_kf_full_pass_vs_dynamax: over kfjax.kalman_filter "
                                     "(the whole closed-loop pass, strapdown included)",
            "speedup_nav_vs_pyins": "pyins end to end (pandas frame, increments, Integrator) "
                                    "and its numba kernel alone, over jit(kfjax.navigate) on "
                                    "W1's navigation log, zero bias compensation",
        },
        "figures": figures,
        "notes": notes,
        "targets": targets_table(figures),
        "parts": parts,
    }
    report["limits"] = limits(figures, parts, report["targets"])
    _write_json(out_path, report)
    _print_report(report)
    print(f"wrote {out_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
