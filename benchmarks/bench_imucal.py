"""kfjax against imucal's published Ferraris calibrations (issue 18 item 6), in kfjax's convention.

On both shipped imucal sessions (``imucal-ferraris-annotated``: imucal's regression snapshot
``tests/snapshots/example_cal.json``; ``imucal-ferraris``: the calibration recovered from imucal's
calibrated rows ``tests/ferraris_example.csv``; the published values, their source paths and
commits are typed in ``tests/test_imucal_comparison.py``, which this script imports) the
accelerometer scale factors (ppm), misalignments (arcsec, xy, xz, yx, yz, zx, zy) and biases
(micro-g) of imucal, of kfjax's least-squares multi-position method (``calibrate_multi_position``
with imucal's g = 9.81; its 1-sigma from the white noise of the pose means) and of the
systematic-calibration KF (``kfjax calibrate SESSION --method kf --model accel``, with priors
widened for a MEMS IMU), each difference from imucal and the difference over kfjax's sigma.

    python benchmarks/bench_imucal.py [--json OUT.json] [--no-kf]

(default ``benchmarks/results/imucal_comparison.json``; about 30 s on 2 cores, the KF runs
most of it; ``--model full`` is run too, its verdict recorded).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime
import io
import json
import math
import sys
import tempfile
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))
sys.path.insert(0, str(HERE.parent / "tests"))

#: The KF's priors for these MEMS sessions (gyro bias deg/h, accel bias micro-g; scale ppm;
#: misalignment arcsec): imucal's sessions have biases of 400-2200 deg/h and 3e3-6e4 micro-g,
#: scale errors to 3e4 ppm and misalignments to 5e3 arcsec; kfjax's defaults (0.1 deg/h, 1000
#: micro-g, 1000 ppm, 300 arcsec) are for a navigation-grade IMU.
KF_PRIORS = {"--bias-prior": "5000,50000", "--scale-prior": "50000",
             "--misalignment-prior": "10000"}


#: Why the KF does not run on each session (measured: the verdicts are in the JSON).
KF_NOTES = {
    "annotated": "imucal's annotated CSV holds only its nine labelled parts, back to back (46 s): "
                 "the turns from one pose to the next are cut out, so the log's attitude jumps "
                 "by 90-180 deg from one sample to the next with no gyro signal, which no "
                 "strapdown filter can follow (the least squares uses the pose means only).",
    "example": "the session is continuous (the hand motions between the poses are in it) and "
               "the poses and turns are labelled, yet the filter's innovations are far above "
               "its noise. Not the gyro scale alone (the accel model has none; this MEMS gyro's "
               "is 1-3 % off, imucal's turns integrating to -372, -355, -359 deg): with the gyro "
               "first compensated by kfjax's own multi-position gyro matrix and bias the mean "
               "NIS falls only from 536 to 385 (kf_accel_gyro_compensated); --model full "
               "diverges. Hand-held transitions of MEMS errors this large (0.5 m/s^2 biases, "
               "3 % scales) are outside the filter's small-error model; not diagnosed further.",
}


def gyro_compensated_example(path: Path) -> None:
    """The example session with its gyro compensated by kfjax's multi-position gyro matrix (from
    the three turns) and gyro bias, written to ``path``."""
    import dataclasses

    import numpy as np

    import kfjax
    from kfjax.filter.multi_position import calibrate_multi_position

    log = kfjax.datasets.imucal_ferraris()
    r = calibrate_multi_position(log, gravity_m_per_s2=9.81)
    w = (np.asarray(log.gyro) - r.gyro_bias_rad_per_s) @ np.linalg.inv(r.gyro_matrix).T
    kfjax.save_log(path, dataclasses.replace(log, gyro=w))


def run_kf(name: str, model: str = "accel") -> dict:
    """``kfjax calibrate NAME --method kf --model MODEL`` with :data:`KF_PRIORS`, in process: its
    result JSON, the command and the warnings it printed."""
    from kfjax import cli

    with tempfile.TemporaryDirectory() as d:
        out = Path(d) / "kf.json"
        args = ["calibrate", name, "--method", "kf", "--model", model,
                *[x for kv in KF_PRIORS.items() for x in kv], "--json", str(out)]
        so, se = io.StringIO(), io.StringIO()
        with contextlib.redirect_stdout(so), contextlib.redirect_stderr(se), \
                warnings.catch_warnings():
            warnings.simplefilter("ignore")
            rc = cli.main(args)
        res = json.loads(out.read_text()) if out.exists() else {}
    return {"command": "kfjax " + " ".join(args[:-2]), "exit_status": rc, "result": res,
            "stderr": se.getvalue().strip()}


def kf_rows(kf: dict, ref) -> list[dict]:
    import test_imucal_comparison as T

    r = kf["result"]
    vals = [*r["accel_scale_ppm"], *r["accel_misalignment_arcsec"], *r["accel_bias_ug"]]
    sig = [*r["accel_scale_sigma_ppm"], *r["accel_misalignment_sigma_arcsec"],
           *r["accel_bias_sigma_ug"]]
    rows = []
    for name, unit, a, v, s in zip(T.COMPONENTS, T.UNITS, ref, vals, sig, strict=True):
        ok = s is not None and math.isfinite(s)
        rows.append({"component": name, "unit": unit, "imucal": float(a), "kf": float(v),
                     "difference": float(v - a), "kf_sigma": s if ok else None,
                     "difference_over_sigma": float((v - a) / s) if ok else None})
    return rows


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--json", default=str(HERE / "results" / "imucal_comparison.json"))
    ap.add_argument("--no-kf", action="store_true", help="skip the systematic KF")
    a = ap.parse_args()
    import jax

    jax.config.update("jax_enable_x64", True)
    import numpy as np
    import test_imucal_comparison as T
    from _machine import machine_info

    import kfjax

    t0 = time.perf_counter()
    sessions = {}
    for session, name in T.SESSIONS.items():
        log = kfjax.datasets.imucal_ferraris(session=session)
        ref = T.imucal_annotated() if session == "annotated" else T.imucal_example(log)
        rows = T.comparison(session, log)
        vloc, _, resloc = T.kfjax_result(log, gravity_m_per_s2=None)
        if session == "annotated":
            src = {"path": T.ANNOTATED_SOURCE[0], "commit": T.ANNOTATED_SOURCE[1],
                   "how": "K_a R_a and b_a of imucal's Ferraris calibration info, counts divided "
                          "by kfjax's nominal 2048 counts/g (g = 9.81)"}
        else:
            _, _, resid = T.recover_example_calibration(log)
            src = {"path": T.EXAMPLE_SOURCE[0], "commit": T.EXAMPLE_SOURCE[1],
                   "how": "the affine map from the session's raw rows 0-7 to imucal's calibrated "
                          "rows 0-7, imucal's calibration of this session (it publishes no "
                          "calibration file for it)",
                   "recovery_residual_m_per_s2": resid}
        entry = {
            "dataset": name, "imucal_repo": T.IMUCAL_REPO, "imucal_source": src,
            "gravity_m_per_s2": T.IMUCAL_G,
            "poses": [p.name for p in resloc.poses],
            "rows": rows,
            "max_abs_difference": float(max(abs(r["difference"]) for r in rows)),
            "max_abs_difference_over_sigma": float(max(abs(r["difference_over_sigma"])
                                                       for r in rows)),
            "tolerance": T.TOL,
            "within_tolerance": bool(all(abs(r["difference"]) < T.TOL for r in rows)),
            "local_gravity": {
                "gravity_m_per_s2": resloc.gravity_m_per_s2,
                "scale_shift_ppm": [float(x) for x in vloc[:3] - np.array(
                    [r["kfjax"] for r in rows[:3]])],
                "note": "kfjax calibrate --method multi-position uses local normal gravity: the "
                        "scales (and misalignments) move by the ratio 9.81 / g, the bias not",
            },
        }
        if not a.no_kf:
            kf = run_kf(name)
            res = kf["result"]
            cons = res.get("consistency") or {}
            entry["kf_accel"] = {
                "command": kf["command"], "exit_status": kf["exit_status"],
                "verdict": cons.get("verdict"), "nis_mean": cons.get("nis_mean"),
                "nis_bounds": cons.get("nis_bounds"), "warning": kf["stderr"],
                "note": KF_NOTES[session], "rows": kf_rows(kf, ref) if res else [],
            }
            full = run_kf(name, "full")
            cf = full["result"].get("consistency") or {}
            entry["kf_full"] = {"command": full["command"], "verdict": cf.get("verdict"),
                                "nis_mean": cf.get("nis_mean"), "warning": full["stderr"]}
            if session == "example":
                with tempfile.TemporaryDirectory() as d:
                    p = Path(d) / "example_gyro_compensated.mcap"
                    gyro_compensated_example(p)
                    gc = run_kf(str(p))
                cg = gc["result"].get("consistency") or {}
                entry["kf_accel_gyro_compensated"] = {
                    "what": "the KF --model accel (same priors) on the session with its gyro "
                            "compensated by kfjax's multi-position gyro matrix and bias",
                    "verdict": cg.get("verdict"), "nis_mean": cg.get("nis_mean")}
        sessions[session] = entry
    out = {
        "benchmark": "imucal_comparison",
        "convention": "y = (I + K) x + b, K = diag(scale) + M (kfjax.core.sensor_errors); imucal "
                      "a_raw = K_a R_a a_true + b_a, so I + K = K_a R_a / nominal, b = b_a / "
                      "nominal",
        "sessions": sessions,
        "wall_s": round(time.perf_counter() - t0, 1),
        "machine": machine_info(),
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "command": "python benchmarks/bench_imucal.py" + (" --no-kf" if a.no_kf else ""),
    }
    for session, e in sessions.items():
        print(f"\n{e['dataset']} (imucal: {e['imucal_source']['path']} @ "
              f"{e['imucal_source']['commit'][:8]}; g = {e['gravity_m_per_s2']})")
        kf = {r["component"]: r for r in e.get("kf_accel", {}).get("rows", [])}
        print(f"{'component':16s} {'unit':8s} {'imucal':>14s} {'kfjax LS':>14s} {'diff':>10s} "
              f"{'sigma':>8s} {'diff/sig':>9s}" + (f" {'KF accel':>12s}" if kf else ""))
        for r in e["rows"]:
            line = (f"{r['component']:16s} {r['unit']:8s} {r['imucal']:14.4f} {r['kfjax']:14.4f} "
                    f"{r['difference']:10.1e} {r['kfjax_sigma']:8.2f} "
                    f"{r['difference_over_sigma']:9.1e}")
            if kf:
                line += f" {kf[r['component']]['kf']:12.1f}"
            print(line)
        if "kf_accel" in e:
            k = e["kf_accel"]
            print(f"KF --model accel: {k['verdict']} (mean NIS {k['nis_mean']:.3g}, 95% bounds "
                  f"{k['nis_bounds'][0]:.3g}-{k['nis_bounds'][1]:.3g}): no 1-sigma; --model "
                  f"full: {e['kf_full']['verdict']} (mean NIS {e['kf_full']['nis_mean']:.3g})")
    Path(a.json).write_text(json.dumps(out, indent=1) + "\n")
    print(f"\nwrote {a.json} ({out['wall_s']} s)")


if __name__ == "__main__":
    main()
