"""Generated parts of the documentation (a mkdocs hook, ``hooks:`` in ``mkdocs.yml``).

- ``reference/cli.md``: every ``kfjax`` command's ``--help``, from the parsers of
  :func:`kfjax.cli.build_parser` (nothing typed by hand);
- ``reference/api/index.md``: every name of ``kfjax.__all__`` with its kind, summary line and a
  link to where the API reference renders it (a name the reference does not render fails the
  strict build: an unresolved cross-reference);
- the notebooks of ``notebooks/`` as pages (rendered by mkdocs-jupyter, not executed);
- the benchmark and paper-reproduction tables: a page holds a marker ``<!-- gen:NAME -->`` and
  :data:`TABLES` ``[NAME]`` renders it from ``benchmarks/results/*.json``.

``python docs/hooks.py [NAME ...]`` prints the same tables (all of them without a name), so they
can be looked at without building the site.
"""

from __future__ import annotations

import json
import logging
import math
import os
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results"
NOTEBOOKS = ROOT / "notebooks"
log = logging.getLogger("mkdocs.hooks.kfjax")

# ---------------------------------------------------------------------------------------------
# small helpers


def fmt(v, digits: int = 4) -> str:
    """A number as a table cell: 4 significant digits, ``-`` for null, yes/no for booleans."""
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            return str(v)
        if v == 0:
            return "0"
        if 1e-3 <= abs(v) < 1e6:
            s = f"{v:.{digits}g}"
            return s
        return f"{v:.{digits - 1}e}"
    if isinstance(v, (list, tuple)):
        return ", ".join(fmt(x, digits) for x in v)
    return str(v).replace("|", "\\|").replace("\n", " ")


def table(header: list[str], rows: list[list]) -> str:
    out = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    out += ["| " + " | ".join(c if isinstance(c, str) else fmt(c) for c in r) + " |" for r in rows]
    return "\n".join(out)


def load(name: str) -> dict | None:
    path = RESULTS / name
    if not path.exists():
        return None
    return json.loads(path.read_text())


def source(name: str, d: dict) -> str:
    """One line naming the JSON file and the machine it was measured on."""
    m = d.get("machine") or {}
    bits = [f"`benchmarks/results/{name}`"]
    cpu = m.get("cpu_model") or m.get("processor")
    if cpu or m.get("cpu_count"):
        bits.append(f"{m.get('cpu_count', '?')} x {cpu or 'CPU'}")
    for k in ("python", "jax"):
        if m.get(k):
            bits.append(f"{k} {m[k]}")
    date = d.get("date") or m.get("date_utc")
    if date:
        bits.append(str(date)[:10])
    return "*Source: " + ", ".join(bits) + ".*"


def missing(name: str) -> str:
    return f"*`benchmarks/results/{name}` is not in this checkout: no table.*"


def scalars(d: dict) -> list[tuple[str, object]]:
    return [(k, v) for k, v in d.items() if not isinstance(v, (dict, list)) or
            (isinstance(v, list) and all(isinstance(x, (int, float)) for x in v) and len(v) <= 6)]


# ---------------------------------------------------------------------------------------------
# the tables: each takes nothing and returns Markdown

TABLES: dict = {}


def gen(name: str):
    def register(fn):
        TABLES[name] = fn
        return fn

    return register


@gen("run-targets")
def _run_targets() -> str:
    d = load("run.json")
    if d is None:
        return missing("run.json")
    rows = [[f"`{t['name']}`", t.get("value"), t.get("target", ""), t.get("met")]
            for t in d.get("targets", [])]
    run_s = d.get("run_s")
    head = source("run.json", d) + (f" Total run time {fmt(run_s)} s." if run_s else "")
    return head + "\n\n" + table(["figure", "value", "target", "met"], rows)


@gen("run-figures")
def _run_figures() -> str:
    d = load("run.json")
    if d is None:
        return missing("run.json")
    notes = d.get("notes") or {}
    rows = [[f"`{k}`", v, fmt(notes.get(k, ""))] for k, v in d.get("figures", {}).items()]
    return source("run.json", d) + "\n\n" + table(["figure", "value", "note"], rows)


@gen("run-limits")
def _run_limits() -> str:
    d = load("run.json")
    if d is None:
        return missing("run.json")
    lim = d.get("limits") or {}
    if not lim:
        return source("run.json", d) + " Every target with a value is met."
    rows = [[f"`{k}`", fmt(v)] for k, v in lim.items()]
    return source("run.json", d) + "\n\n" + table(["target not met", "what limits it"], rows)


@gen("run-method")
def _run_method() -> str:
    d = load("run.json")
    if d is None:
        return missing("run.json")
    rows = [[f"`{k}`", fmt(v)] for k, v in (d.get("method") or {}).items()]
    return table(["what", "how it is measured"], rows)


@gen("whole-loop")
def _whole_loop() -> str:
    a, b = load("run_quick.json"), load("run_quick_whole_loop.json")
    if a is None or b is None:
        return missing("run_quick.json / run_quick_whole_loop.json")
    fa, fb = a.get("figures", {}), b.get("figures", {})
    rows = []
    for k, vb in fb.items():
        va = fa.get(k)
        if isinstance(va, (int, float)) and isinstance(vb, (int, float)) and not isinstance(
                va, bool) and k.endswith("_s"):
            rows.append([f"`{k}`", va, vb])
    return (source("run_quick.json", a) + " " + source("run_quick_whole_loop.json", b) + "\n\n"
            + table(["figure (--quick)", "run_quick.json", "run_quick_whole_loop.json"], rows))


def _result_rows(name: str, key: str, columns: list[str]) -> str:
    d = load(name)
    if d is None:
        return missing(name)
    rows = [[r.get(c) for c in columns] for r in d.get(key, [])]
    return source(name, d) + "\n\n" + table(columns, rows)


@gen("io")
def _io() -> str:
    return _result_rows("bench_io.json", "results",
                        ["name", "samples", "samples_per_s", "samples_per_s_best", "note"])


@gen("navigation")
def _navigation() -> str:
    d = load("bench_navigation.json")
    if d is None:
        return missing("bench_navigation.json")
    cols = ["name", "mode", "checkpoint", "decimation", "samples", "compile_s", "time_s",
            "samples_per_s", "xla_temp_mb", "peak_rss_mb"]
    rows = [[r.get(c) for c in cols] for r in d.get("results", [])]
    ratios = table(["ratio", "value"], [[f"`{k}`", v] for k, v in d.get("ratios", {}).items()])
    return source("bench_navigation.json", d) + "\n\n" + table(cols, rows) + "\n\n" + ratios


@gen("loss")
def _loss() -> str:
    d = load("bench_loss.json")
    if d is None:
        return missing("bench_loss.json")
    cols = ["name", "F_m", "F_s", "F_compile_s", "grad_s", "grad_compile_s", "jacfwd_s",
            "grad_xla_temp_mib", "peak_rss_mib"]
    rows = [[r.get(c) for c in cols] for r in d.get("results", [])]
    extra = [[f"`{k}`", v] for k, v in scalars(d)]
    return source("bench_loss.json", d) + "\n\n" + table(cols, rows) + "\n\n" + table(
        ["figure", "value"], extra)


@gen("optimisers")
def _optimisers() -> str:
    d = load("bench_optimisers.json")
    if d is None:
        return missing("bench_optimisers.json")
    rows = []
    for mode, r in d.get("adagrad_fd", {}).items():
        rows.append([f"adagrad-fd ({mode})", True, r.get("iterations"), r.get("wall_time_s"),
                     r.get("loss_m"), "-", "-", ""])
    for name, r in d.get("solvers", {}).items():
        rows.append([name, r.get("reached"), r.get("iterations"), r.get("wall_time_s"),
                     r.get("loss_m"), r.get("speedup_vs_adagrad_fd_vmap"),
                     r.get("speedup_vs_adagrad_fd_seq"), r.get("termination", "")])
    w = d.get("workload", {})
    head = (source("bench_optimisers.json", d) + f" Workload {w.get('name', '?')}: F(0) = "
            f"{fmt(w.get('F0_m'))} m; target = AdaGrad-FD's final loss {fmt(d.get('target_m'))} m.")
    return head + "\n\n" + table(["method", "reached", "iterations", "wall s", "F (m)",
                                  "speed-up vs FD vmap", "vs FD sequential", "termination"], rows)


def _speed(name: str) -> str:
    d = load(name)
    if d is None:
        return missing(name)
    res = d.get("results", {})
    keys = [k for k, v in res.get("new", {}).items() if isinstance(v, (int, float))]
    rows = [[f"`{k}`", res.get("landed", {}).get(k), res["new"][k]] for k in keys]
    top = [[f"`{k}`", v] for k, v in scalars(d) if k != "note"]
    return (source(name, d) + "\n\n" + table(["figure", "value"], top) + "\n\n"
            + table(["measurement", "landed (tests/_landed.py)", "kfjax"], rows))


@gen("speed")
def _speed_w1() -> str:
    return _speed("bench_speed.json")


@gen("speed-quick")
def _speed_quick() -> str:
    return _speed("bench_speed_quick.json")


@gen("gain-schedule")
def _gain_schedule() -> str:
    d = load("bench_gain_schedule_quick.json")
    if d is None:
        return missing("bench_gain_schedule_quick.json")
    out = [source("bench_gain_schedule_quick.json", d)]
    for w, r in d.get("workloads", {}).items():
        rows = [[e.get("direction"), e.get("offset"), e.get("F_exact_m"), e.get("F_replay_m"),
                 e.get("relative_error")] for e in r.get("F_error_vs_offset", [])]
        out.append(f"**{w}** (F = {fmt(r.get('F_m'))} m; held-gain gradient off by "
                   f"{fmt(r.get('grad_relative_difference'))} relative; times "
                   + ", ".join(f"{k} {fmt(v)} s" for k, v in r.get("times_s", {}).items()) + ")")
        out.append(table(["offset along", "offset", "F exact (m)", "F replayed (m)",
                          "relative error"], rows))
    return "\n\n".join(out)


@gen("montecarlo")
def _montecarlo() -> str:
    d = load("bench_montecarlo.json")
    if d is None:
        return missing("bench_montecarlo.json")
    top = [[f"`{k}`", v] for k, v in scalars(d) if k.startswith("montecarlo") or k == "seeds_per_s"]
    top += [[f"`config.{k}`", v] for k, v in d.get("config", {}).items()]
    top += [[f"`timing_s.{k}`", v] for k, v in d.get("timing_s", {}).items()]
    cols = ["unit", "observable", "error_mean", "error_std", "sigma_mean", "std_over_sigma"]
    rows = [[c] + [r.get(k) for k in cols] for c, r in d.get("per_component", {}).items()]
    return (source("bench_montecarlo.json", d) + "\n\n" + table(["figure", "value"], top)
            + "\n\n" + table(["component"] + cols, rows))


@gen("checkpoint")
def _checkpoint() -> str:
    d = load("bench_checkpoint.json")
    if d is None:
        return missing("bench_checkpoint.json")
    rows = []
    for name, r in d.get("variants", {}).items():
        if "error" in r:
            rows.append([name, "failed", "", "", "", ""])
            continue
        rows.append([name, r["F"]["run_s"], r["F"]["compile_s"], r["grad"]["run_s"],
                     r["grad"]["compile_s"], r.get("grad_rel_diff")])
    return (source("bench_checkpoint.json", d) + f" ({d.get('config', {}).get('workload')})\n\n"
            + table(["variant", "F run (s)", "F compile (s)", "grad run (s)", "grad compile (s)",
                     "grad relative difference"], rows))


@gen("alignment")
def _alignment() -> str:
    d = load("bench_alignment.json")
    if d is None:
        return missing("bench_alignment.json")
    rows = []
    for case, c in d.get("cases", {}).items():
        r = c.get("rms_heading_error_deg", {})
        rows.append([case, r.get("coarse"), r.get("fine"), r.get("fine+earth-rate"),
                     c.get("fine_no_worse")])
    return (source("bench_alignment.json", d) + "\n\n"
            + table(["case", "coarse rms (deg)", "fine rms (deg)",
                     "fine + Earth rate rms (deg)", "fine no worse (paired)"], rows))


@gen("turn-matrix")
def _turn_matrix() -> str:
    d = load("bench_turn_matrix.json")
    if d is None:
        return missing("bench_turn_matrix.json")
    single = d.get("noise_free_single_pass", {})
    a = [[r.get("axis"), r.get("kf_rate_hz"), r.get("max_gyro_error_deg_per_h"),
          r.get("max_accel_error_ug"), r.get("all_separated_resolved"), r.get("within_bar"),
          single.get(k, {}).get("max_gyro_error_deg_per_h"),
          single.get(k, {}).get("max_accel_error_ug")]
         for k, r in d.get("noise_free", {}).items()]
    b = [[r.get("axis"), r.get("kf_rate_hz"), r.get("resolved_components"),
          r.get("within_3sigma_fraction"), r.get("max_abs_z"), r.get("rms_z")]
         for r in d.get("noisy", {}).values()]
    return (source("bench_turn_matrix.json", d) + " Noise-free, the largest error of the "
            "components the turn separates, with calibrate's filter (one relinearisation) and "
            "with the single pass (the paper's, F's):\n\n"
            + table(["axis", "KF rate (Hz)", "gyro (deg/h)", "accel (micro-g)",
                     "all resolved", "within 1e-4 deg/h, 0.1 micro-g",
                     "single pass: gyro (deg/h)", "single pass: accel (micro-g)"], a)
            + f"\n\nNoisy (PSINS IMU, {d.get('config', {}).get('seeds', '?')} seeds), the "
            "components resolved (sigma <= 0.5 prior):\n\n"
            + table(["axis", "KF rate (Hz)", "resolved", "within 3 sigma", "max |z|", "rms z"],
                    b))


@gen("map-holdout")
def _map_holdout() -> str:
    d = load("map_holdout.json")
    if d is None:
        return missing("map_holdout.json")
    rows = []
    comps = ["eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z"]
    crow = []
    for key, rule in (("cases", "0.01 m/s (F's)"), ("cases_vel_noise_auto", "auto (the KF's)")):
        for case, c in d.get(key, {}).items():
            m = c.get("mean_holdout_m", {})
            rows.append([rule, case, m.get("kf"), m.get("map"),
                         f"{c.get('seeds_map_no_worse')} / {c.get('n_seeds')}",
                         c.get("map_no_worse")])
        c = d.get(key, {}).get("same-attitude", {})
        if c:
            crow.append([f"{rule}: map - KF (rms)"]
                        + [c.get("rms_map_minus_kf", {}).get(k) for k in comps])
            for meth in ("kf", "map"):
                e = c.get("rms_error_vs_truth", {}).get(meth, {})
                crow.append([f"{rule}: {meth} error vs truth (rms)"] + [e.get(k) for k in comps])
    out = table(["zero-velocity noise", "held-out log", "KF mean RMSE (m)", "map mean RMSE (m)",
                 "seeds map <= KF", "map no worse (paired)"], rows)
    return (source("map_holdout.json", d) + "\n\n" + out + "\n\n"
            + table(["same-attitude log, over seeds (deg/h, micro-g)"] + comps, crow))


@gen("zupt-noise")
def _zupt_noise() -> str:
    d = load("bench_zupt_noise.json")
    if d is None:
        return missing("bench_zupt_noise.json")
    rows = []
    for case, c in d.get("simulated", {}).items():
        f, a = c.get("fixed", {}), c.get("auto", {})
        lo, hi = a.get("nis_bounds_95", [None, None])
        rows.append([case, f.get("nis_mean"), a.get("nis_mean"), f"{lo:.3f}-{hi:.3f}"
                     if lo is not None else None, f.get("rms_z"), a.get("rms_z"),
                     a.get("within_3sigma_fraction"),
                     c.get("max_estimate_change_over_fixed_sigma")])
    out = table(["measurements / turn axis @ KF rate (Hz)", "NIS 0.01 m/s", "NIS auto",
                 "95 % bounds", "rms z 0.01 m/s", "rms z auto", "auto within 3 sigma",
                 "largest change (0.01 m/s sigma)"], rows)
    real = []
    for name, c in d.get("real", {}).items():
        for rule in ("fixed", "auto"):
            r = c.get(rule, {})
            real.append([name, rule, r.get("nis_mean"), r.get("verdict")])
    if real:
        out += "\n\nReal logs (KF at 10 Hz, noise from the data):\n\n" + table(
            ["log", "rule", "mean NIS", "verdict"], real)
    return source("bench_zupt_noise.json", d) + "\n\n" + out


@gen("earth-rate")
def _earth_rate() -> str:
    d = load("bench_earth_rate.json")
    if d is None:
        return missing("bench_earth_rate.json")
    comps = ["eps_x", "eps_y", "eps_z", "nab_x", "nab_y", "nab_z"]
    rows = []
    for case, c in d.get("cases", {}).items():
        for meas in ("velocity", "velocity+earth-rate"):
            r = c.get(meas)
            if not isinstance(r, dict):
                continue
            rms, res = r.get("rms_error", {}), r.get("resolved_fraction", {})
            rows.append([case, meas] + [f"{fmt(rms.get(k))} ({fmt(res.get(k))})" for k in comps]
                        + [r.get("within_3sigma_of_resolved")])
    cfg = d.get("config", {})
    return (source("bench_earth_rate.json", d) + f" {cfg.get('seeds', '?')} seeds; IMU: "
            f"{fmt(cfg.get('imu', ''))}. Cells: RMS error (deg/h, micro-g) and, in brackets, the "
            "fraction of seeds where the component is resolved.\n\n"
            + table(["case", "measurements"] + comps + ["within 3 sigma"], rows))


@gen("field-bench")
def _field_bench() -> str:
    d = load("bench_field.json")
    if d is None:
        return missing("bench_field.json")
    inv = d.get("inverse_forward", {})
    cols = ["samples", "distance_m", "max_speed_m_per_s", "max_position_error_m",
            "max_velocity_error_m_per_s", "trajectory_and_inverse_s", "forward_s"]
    a = table(["drive"] + cols, [[k] + [r.get(c) for c in cols] for k, r in inv.items()])
    py = d.get("pyins_sine_velocity_1h_100hz", {})
    cols2 = ["max_east_m", "max_north_m", "max_height_m", "max_ve_m_per_s", "max_vn_m_per_s",
             "wall_s"]
    b = table(["pyins sine-velocity, 1 h at 100 Hz"] + cols2,
              [[k] + [r.get(c) for c in cols2] for k, r in py.items()])
    return "*Source: `benchmarks/results/bench_field.json`.*\n\n" + a + "\n\n" + b


_NAMES = {"gd": "gradient descent", "line-search": "line search", "adagrad-fd": "AdaGrad-FD",
          "adagrad": "AdaGrad (autodiff)", "kf": "two-position KF", "none": "no compensation",
          "true": "true biases", "two-position-analytic": "analytic two-position",
          "gauss-newton": "Gauss-Newton", "levenberg-marquardt": "Levenberg-Marquardt",
          "map": "map", "bfgs": "BFGS"}


@gen("table3")
def _table3() -> str:
    d = load("table3_study.json")
    if d is None:
        return missing("table3_study.json")
    t = d["table3"]
    cps, paper = t.get("checkpoints", []), t.get("paper", {})
    rows = []
    for m, vals in t.get("table", {}).items():
        rows.append([f"{_NAMES.get(m, m)} (kfjax)"] + list(vals))
        if m in paper:
            rows.append([f"{_NAMES.get(m, m)} (paper)"] + list(paper[m]))
    o = d.get("options", {})
    sc = o.get("scale", {})
    head = (source("table3_study.json", d) + f" F (m) after each number of iterations; data "
            f"{fmt(sc.get('static1_s'))} + {fmt(sc.get('rotation_s'))} + "
            f"{fmt(sc.get('static2_s'))} s calibration, {fmt(sc.get('navigation_duration_s'))} s "
            f"navigation at {fmt(sc.get('rate_hz'))} Hz, KF and navigation at "
            f"{fmt(sc.get('kf_rate_hz'))} Hz (the paper: its full-length logs).")
    body = table(["method"] + [str(c) for c in cps], rows)
    reach = [[_NAMES.get(m, m), r.get("reached"), r.get("iterations"), r.get("wall_time_s")]
             for m, r in t.get("reach", {}).items()]
    return (head + "\n\n" + body + f"\n\nTo reach AdaGrad-FD's final loss "
            f"({fmt(t.get('target_m'))} m):\n\n"
            + table(["method", "reached", "iterations", "wall s"], reach))


@gen("table3-paper")
def _table3_paper() -> str:
    d = load("table3_paper.json")
    if d is None:
        return missing("table3_paper.json")
    t = d.get("table3")
    runs = t["runs"] if t else d.get("table3_partial", {})
    o, sc = d.get("options", {}), d.get("options", {}).get("scale", {})
    from kfjax.studies.study import PAPER_TABLE3 as paper

    cps = paper["iterations"]
    rows = []
    for m, r in runs.items():
        h = r.get("loss_history_m", [])
        it = (list(range(len(h))) if t is None else
              list(range(min(len(h), 1000))) + [1000 + 10 * i for i in range(len(h) - 1000)])
        vals = []
        for k in cps:
            j = next((i for i, v in enumerate(it) if v >= k), None)
            vals.append(h[j] if j is not None and it[j] == k else None)
        rows.append([f"{_NAMES.get(m, m)} (kfjax)"] + vals
                    + [r.get("iterations"), r.get("wall_time_s")])
        if m in paper:
            rows.append([f"{_NAMES.get(m, m)} (paper)"] + paper[m] + [None, None])
    state = ("complete" if t else f"**incomplete**: {len(runs)} method(s) finished "
             "(the same command resumes)")
    n = d.get("table3_noise", {})
    noise = (f" KF white noise from the data: ARW {fmt(n.get('arw_deg_per_sqrt_h'))} deg/sqrt(h), "
             f"VRW {fmt(n.get('vrw_ug_per_sqrt_hz'))} micro-g/sqrt(Hz)." if n else "")
    head = (source("table3_paper.json", d) + f" {state}. F (m) after each number of iterations; "
            f"data {fmt(sc.get('static1_s'))} + {fmt(sc.get('rotation_s'))} + "
            f"{fmt(sc.get('static2_s'))} s calibration, "
            f"{fmt(sc.get('navigation_duration_s'))} s navigation at {fmt(sc.get('rate_hz'))} Hz, "
            f"KF and navigation at {fmt(sc.get('kf_rate_hz'))} Hz; the {o.get('imu', 'paper')} "
            f"IMU.{noise}")
    out = head + "\n\n" + table(["method"] + [str(c) for c in cps] + ["iterations", "wall s"],
                                  rows)
    n8 = d.get("nav8h")
    if n8:
        rows8 = []
        for m, r in n8.get("estimates", {}).items():
            pk = r.get("peak", {})
            base = m.removesuffix(" (as applied)")
            kf_for = ", ".join(r.get("from_kf_estimate", [])) or "none"
            label = _NAMES.get(base, base) + (
                f" as applied (the KF's estimate for {kf_for}; "
                f"{', '.join(r.get('withheld', [])) or 'nothing'} withheld)"
                if base != m else "")
            rows8.append([label, r.get("horizontal_rmse_m"), pk.get("horizontal_m"),
                          pk.get("pos_east_m"), pk.get("pos_north_m"), pk.get("vel_east_m_per_s"),
                          pk.get("vel_north_m_per_s")])
        out += (f"\n\nThe {fmt(n8.get('duration_h'))} h static navigation (the paper's Figures "
                f"11-14; {n8.get('log')}; from the {n8.get('init')} attitude at "
                f"{fmt(n8.get('nav_rate_hz'))} Hz):\n\n"
                + table(["estimate", "RMSE (m)", "max horizontal (m)", "max east (m)",
                         "max north (m)", "max v east (m/s)", "max v north (m/s)"], rows8))
    return out


def _holdout(key: str) -> str:
    d = load("table3_study.json")
    if d is None:
        return missing("table3_study.json")
    h = d.get(key)
    if not h:
        return f"*`{key}` is not in `benchmarks/results/table3_study.json`.*"
    rows = []
    for m, s in h.get("summary", {}).items():
        rows.append([_NAMES.get(m, m), s.get("mean_in_sample_m"), s.get("mean_holdout_m"),
                     s.get("median_holdout_m"), fmt(s.get("rms_error"), 3)])
    seeds = h.get("seeds", [])
    att = h.get("holdout_attitude_deg")
    extra = f"; held-out log's roll, pitch, heading {fmt(att)} deg" if att else ""
    return (f"*Source: `benchmarks/results/table3_study.json` (`{key}`): IMU `{h.get('imu')}`, "
            f"{len(seeds)} seeds{extra}. Bias errors: {fmt(h.get('units', 'deg/h, micro-g'))}.*"
            "\n\n" + table(["method", "mean F in sample (m)", "mean RMSE held out (m)",
                            "median held out (m)", "RMS bias error (x, y, z gyro; x, y, z accel)"],
                           rows))


@gen("holdout-psins")
def _holdout_psins() -> str:
    return _holdout("holdout_psins")


@gen("holdout-paper")
def _holdout_paper() -> str:
    return _holdout("holdout_paper")


@gen("noise-learning")
def _noise_learning() -> str:
    return _holdout("noise_learning")


@gen("field-tables")
def _field_tables() -> str:
    d = load("field_study.json")
    if d is None:
        return missing("field_study.json")
    out = [f"*Source: `benchmarks/results/field_study.json`: IMU `{d.get('imu')}`, "
           f"{len(d.get('seeds', []))} seeds, drives at {fmt(d.get('field_rate_hz'))} Hz; "
           f"{fmt(d.get('units', ''))}. Each cell: kfjax (mean over the seeds) / the paper.*"]
    labels = {"dv_e": "dv east (m/s)", "dv_n": "dv north (m/s)", "dp_e": "dp east (m)",
              "dp_n": "dp north (m)"}
    for tname, t in d.get("tables", {}).items():
        rows_d = t.get("rows", {})
        methods = list(d.get("methods", []))
        header = ["", *[_NAMES.get(m, m) for m in methods]]
        rows = []
        for q, r in rows_d.items():
            ours, paper = r.get("ours", {}), r.get("paper", {})
            cells = []
            for m in methods:
                c = fmt(ours.get(m), 3)
                if m in paper:
                    c += " / " + fmt(paper[m], 3)
                cells.append(c)
            rows.append([labels.get(q, q), *cells])
        num = tname.replace("table", "Table ")
        out.append(f"**{num}**: `{t.get('scenario')}`, {t.get('stat')}")
        out.append(table(header, rows))
    return "\n\n".join(out)



_SCHEME_ORDER = ("two-position", "six-position", "twelve-position", "nineteen-position",
                 "turntable-3axis")


@gen("systematic")
def _systematic() -> str:
    d = load("systematic.json")
    if d is None:
        return missing("systematic.json")
    res = d.get("results", [])
    cols = [(r.get("scheme"), r.get("model")) for r in res]
    def kv(x):
        return ", ".join(f"{k} {fmt(v)}" for k, v in (x or {}).items())

    out = [source("systematic.json", d)[:-2] + f"; `{d.get('command', '')}`: "
           f"{d.get('seeds', '?')} seeds, IMU at {fmt(d.get('rate_hz'))} Hz, KF at "
           f"{fmt(d.get('kf_rate_hz'))} Hz; truth drawn per seed with 1-sigma "
           f"{kv(d.get('sigma'))}; noise {kv(d.get('noise'))}.*",
           "Cell: the seeds in which the component is resolved and within 3 sigma of the truth "
           "/ the seeds in which it is resolved (`-`: resolved in none)."]
    for model in ("accel", "full"):
        mine = [(i, sc) for i, (sc, m) in enumerate(cols) if m == model]
        mine.sort(key=lambda t: _SCHEME_ORDER.index(t[1]) if t[1] in _SCHEME_ORDER else 99)
        if not mine:
            continue
        names = []
        for i, _ in mine:
            names += [c for c in res[i].get("components", {}) if c not in names]
        rows = []
        for c in names:
            cells = []
            for i, _ in mine:
                r = res[i].get("components", {}).get(c)
                if not r or not r.get("resolved"):
                    cells.append("-")
                else:
                    cells.append(f"{r.get('within_3_sigma')}/{r.get('resolved')}")
            if any(x != "-" for x in cells):
                rows.append([f"`{c}`", *cells])
        tot_w = sum(r.get("within_3_sigma", 0) for i, _ in mine
                    for r in res[i].get("components", {}).values())
        tot_r = sum(r.get("resolved", 0) for i, _ in mine
                    for r in res[i].get("components", {}).values())
        out.append(f"**`--model {model}`**: {tot_w} of {tot_r} resolved components within "
                   "3 sigma (components resolved by no scheme are left out)")
        out.append(table(["component", *[sc for _, sc in mine]], rows))
    rs = []
    for sc in _SCHEME_ORDER:
        for r in res:
            if r.get("scheme") == sc:
                sets = r.get("resolved_in_every_seed", [])
                rs.append([sc, r.get("model"), len(sets),
                           ", ".join(f"`{x}`" for x in sets) or "none", r.get("wall_s")])
    out.append("Resolved in every seed, per scheme and model:")
    out.append(table(["scheme", "model", "count", "components", "wall s"], rs))
    kl = d.get("kf_vs_least_squares_six_position", [])
    if kl:
        by = {}
        for e in kl:
            by.setdefault(e.get("key"), []).append(e.get("max_ratio"))
        out.append("The KF (`--model accel`) against least-squares multi-position on "
                   "six-position, `|KF - LS| / sqrt(sigma_KF^2 + sigma_LS^2)`:")
        out.append(table(["quantity", "seeds", "max over seeds and axes"],
                         [[f"`{k}`", len(v), max(v)] for k, v in by.items()]))
    return "\n\n".join(out)


@gen("imucal")
def _imucal() -> str:
    d = load("imucal_comparison.json")
    if d is None:
        return missing("imucal_comparison.json")
    out = [source("imucal_comparison.json", d)[:-2] + f"; `{d.get('command', '')}`.*",
           f"Convention: {fmt(d.get('convention', ''))}."]
    for e in d.get("sessions", {}).values():
        src = e.get("imucal_source", {})
        kf = {r["component"]: r for r in (e.get("kf_accel") or {}).get("rows", [])}
        out.append(f"**`{e.get('dataset')}`**: imucal's values from `{src.get('path')}` at "
                   f"{e.get('imucal_repo')} commit `{str(src.get('commit'))[:12]}`: "
                   f"{fmt(src.get('how', ''))}; kfjax least squares (multi-position) with "
                   f"imucal's g = {fmt(e.get('gravity_m_per_s2'))} m/s^2 on poses "
                   f"{fmt(e.get('poses', []))}. Largest |difference| "
                   f"{fmt(e.get('max_abs_difference'), 2)}, largest |difference| / sigma "
                   f"{fmt(e.get('max_abs_difference_over_sigma'), 2)}.")
        header = ["component", "unit", "imucal", "kfjax", "difference", "kfjax 1-sigma",
                  "difference / sigma"]
        if kf:
            header.append("KF `--model accel`")
        rows = []
        for r in e.get("rows", []):
            row = [f"`{r['component']}`", r["unit"], fmt(r["imucal"], 7), fmt(r["kfjax"], 7),
                   fmt(r["difference"], 2), fmt(r["kfjax_sigma"], 3),
                   fmt(r["difference_over_sigma"], 2)]
            if kf:
                row.append(fmt(kf[r["component"]]["kf"], 4))
            rows.append(row)
        out.append(table(header, rows))
        k = e.get("kf_accel")
        if k:
            out.append(f"KF: `{k.get('command')}`: {k.get('verdict')} (mean NIS "
                       f"{fmt(k.get('nis_mean'), 3)}, 95% bounds {fmt(k.get('nis_bounds'), 3)}),"
                       f" so it reports no 1-sigma; `--model full`: "
                       f"{(e.get('kf_full') or {}).get('verdict')} (mean NIS "
                       f"{fmt((e.get('kf_full') or {}).get('nis_mean'), 3)}). Why: "
                       f"{fmt(k.get('note', ''))}")
            gc = e.get("kf_accel_gyro_compensated")
            if gc:
                out.append(f"Gyro compensated first: {gc.get('verdict')} (mean NIS "
                           f"{fmt(gc.get('nis_mean'), 3)}).")
        lg = e.get("local_gravity")
        if lg:
            out.append(f"With kfjax's default local normal gravity "
                       f"({fmt(lg.get('gravity_m_per_s2'), 6)} m/s^2) the scales move by "
                       f"{fmt(lg.get('scale_shift_ppm'), 3)} ppm, the bias not.")
    return "\n\n".join(out)

# ---------------------------------------------------------------------------------------------
# the CLI reference


def _leaves(parser, prefix):
    import argparse

    yield prefix, parser
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            for name, child in action.choices.items():
                yield from _leaves(child, f"{prefix} {name}")


def cli_reference() -> str:
    os.environ["COLUMNS"] = "100"  # argparse wraps help text to the terminal width
    from kfjax.cli import build_parser

    parser = build_parser()
    out = ["# Command-line reference", "",
           "Generated from the parsers of `kfjax.cli.build_parser` when the site is built: each "
           "block is what `--help` prints. Errors on bad input print one line `kfjax: ...` and "
           "exit with status 2; `kfjax --debug COMMAND` shows the traceback.", ""]
    seen = set()
    for name, p in _leaves(parser, "kfjax"):
        if id(p) in seen:
            continue
        seen.add(id(p))
        out += [f"## `{name}`" if name != "kfjax" else "## `kfjax`", "", "```text",
                p.format_help().rstrip(), "```", ""]
    return "\n".join(out)


# ---------------------------------------------------------------------------------------------
# the index of public names

API_PAGES = ["core", "io", "sim", "noise", "nav", "filter", "objective", "optimise", "studies",
             "datasets"]


def api_index() -> str:
    import kfjax

    pkg = _package()
    rows = []
    for name in sorted(kfjax.__all__, key=str.lower):
        if name == "__version__":
            rows.append(["`__version__`", "attribute", "-", "the installed version (a string)"])
            continue
        try:
            obj = pkg[name]
            target = obj.final_target if obj.is_alias else obj
            path, kind = target.path, target.kind.value
            doc = target.docstring.value if target.docstring else ""
        except Exception as exc:  # noqa: BLE001 - reported, fails the strict build
            log.warning("kfjax.%s: not found by griffe (%s)", name, exc)
            continue
        sub = path.split(".")[1] if path.count(".") >= 1 else ""
        if sub not in API_PAGES:
            log.warning("kfjax.%s is defined in %s, which no API page renders", name, path)
        summary = " ".join(doc.strip().split("\n\n")[0].split()) if doc else ""
        from griffe_rst import plain_roles  # docs/ is on sys.path (see on_config)

        summary = plain_roles(summary)
        if len(summary) > 160:
            summary = summary[:157].rsplit(" ", 1)[0] + " ..."
        if not summary:
            summary = "*(no docstring)*"
        rows.append([f"[`{name}`][{path}]", kind, f"`kfjax.{sub}`", summary.replace("|", "\\|")])
    return "\n".join([
        "# API reference", "",
        "Every public name of `kfjax` (its `__all__`), where it is defined and what it is; the "
        "link goes to its full entry (arguments with units and shapes, returns, examples where "
        "the docstring gives them). The pages below render each subpackage in full, in the order "
        "of the pipeline: " + ", ".join(f"[`kfjax.{p}`]({p}.md)" for p in API_PAGES) + ".",
        "", "Generated from `kfjax.__all__` when the site is built.", "",
        table(["name", "kind", "subpackage", "summary"], rows), ""])


def _package():
    import griffe
    from griffe_rst import SphinxRolesToCode  # docs/ is on sys.path (see on_config)

    return griffe.load("kfjax", search_paths=[str(ROOT)], resolve_aliases=True,
                       resolve_external=False,
                       extensions=griffe.load_extensions(SphinxRolesToCode()))


def public_members(sub) -> list[str]:
    """The public names of subpackage ``sub`` (a griffe module): its ``__all__`` where it has one,
    else every name without a leading underscore that it defines or imports from kfjax (its
    public submodules included)."""
    if sub.exports is not None:
        return [str(n) for n in sub.exports]
    names = []
    for name, m in sub.members.items():
        if name.startswith("_"):
            continue
        if m.is_alias and not str(m.target_path).startswith("kfjax."):
            continue  # ``from __future__ import annotations``, third-party imports
        names.append(name)
    return names


def api_pages() -> dict[str, str]:
    """One page per subpackage: its docstring, then every public member in full."""
    pkg = _package()
    pages = {}
    for sub in API_PAGES:
        members = public_members(pkg[sub])
        lines = [f"# `kfjax.{sub}`", "", f"::: kfjax.{sub}", "    options:",
                 "      show_root_heading: false", "      members:"]
        lines += [f"        - {n}" for n in members]
        pages[sub] = "\n".join(lines) + "\n"
    return pages


# ---------------------------------------------------------------------------------------------
# mkdocs events


def on_config(config):
    here = str(Path(__file__).parent)
    if here not in sys.path:
        sys.path.insert(0, here)
    if str(ROOT) not in sys.path:
        sys.path.insert(0, str(ROOT))
    return config


def _on_files(files, config):
    from mkdocs.structure.files import File

    for nb in sorted(NOTEBOOKS.glob("*.ipynb")):
        files.append(File(f"notebooks/{nb.name}", src_dir=str(ROOT), dest_dir=config["site_dir"],
                          use_directory_urls=config["use_directory_urls"]))
    files.append(File.generated(config, "reference/cli.md", content=cli_reference()))
    files.append(File.generated(config, "reference/api/index.md", content=api_index()))
    for sub, text in api_pages().items():
        files.append(File.generated(config, f"reference/api/{sub}.md", content=text))
    return files


_MARKER = re.compile(r"<!--\s*gen:([\w-]+)\s*-->")


def on_page_markdown(markdown, page, config, files):
    def render(m: re.Match) -> str:
        name = m.group(1)
        if name not in TABLES:
            log.warning("%s: unknown generated table %r", page.file.src_uri, name)
            return m.group(0)
        return TABLES[name]()

    return _MARKER.sub(render, markdown)


try:  # before mkdocs-jupyter's on_files, so that the notebooks it wraps include ours
    from mkdocs.plugins import event_priority

    on_files = event_priority(100)(_on_files)
except ImportError:  # running as a script without mkdocs
    on_files = _on_files


if __name__ == "__main__":
    for n in sys.argv[1:] or list(TABLES):
        print(f"<!-- {n} -->\n{TABLES[n]()}\n")
