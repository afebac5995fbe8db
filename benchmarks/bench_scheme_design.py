"""A rotation scheme designed by gradient against the standard one (issue 18 item 5).

The standard: the literature ``nineteen-position`` scheme (Xie Bo et al. 2011, as PSINS runs it:
18 turns of 90 deg in 9 s, 20 s dwells, 9.0 min).  The design
(:func:`kfjax.filter.scheme_design.design_scheme`, model ``full``): the standard's axes without
the steps ``--drop`` (default the 14th turn, the first of the second +z pair, which an
unconstrained design shrinks to a few degrees: 18 positions), a shorter total time
(``--budget-s``), the turn angles and the dwells chosen by gradient descent
(``optax.adam`` on the exact gradient of the KF's predicted covariance) to reach the standard's
predicted sigma of every scale factor and misalignment (the smooth maximum of
``sigma_i / sigma_std,i``), turns at the standard's peak rate (20 deg/s).

Reported for both schemes: positions, total time, the predicted 1-sigma of every scale factor and
misalignment (``predicted_covariance`` on the filter's grid: SI converted to ppm and arcsec), and,
over ``--seeds`` simulated seeds (``kfjax.sim.simulate_scheme`` at 10 Hz, the IMU of
``benchmarks/bench_systematic.py``: biases, scale factors 300 ppm, misalignments 30 arcsec drawn
per seed, ARW 1e-3 deg/sqrt(h), VRW 10 micro-g/sqrt(Hz)), the systematic KF
(``calibrate_systematic``, model ``full``, the predicted covariance's noise, initial attitude the
truth): the fraction of the resolved components within 3 sigma of the truth (in the filter's
frame, ``lower_triangular_frame``) and the filter's sigma over the predicted one (median, max).

    python benchmarks/bench_scheme_design.py [--seeds 10] [--budget-s 520] [--drop 13] [--json OUT]

(default ``benchmarks/results/scheme_design.json``; the designed scheme is also written as a
scheme file, ``benchmarks/results/scheme_design_scheme.json``, for
``kfjax simulate multi-position --set scheme_file=PATH``).  A few minutes on 2 cores.
"""

from __future__ import annotations

import argparse
import datetime
import json
import sys
import time
import warnings
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

STANDARD = "nineteen-position"
MODEL = "full"
RATE_HZ = 10.0
SIGMA = dict(gyro_bias_deg_per_h=0.01, accel_bias_ug=100.0, scale_ppm=300.0,
             misalignment_arcsec=30.0)
NOISE = dict(arw_deg_per_sqrt_h=1e-3, vrw_ug_per_sqrt_hz=10.0)
DESIGN = dict(steps=300, learning_rate=0.05, sharpness=100.0, refine=1, target_fraction=0.97)


def _names():
    from kfjax.filter.systematic import state_names

    return list(state_names(MODEL)[12:])


def _units():
    from kfjax.core.units import ARCSEC

    return [1e-6 if "scale" in n else ARCSEC for n in _names()]


def simulate_check(sch, seeds: int, predicted_sigma_si) -> dict:
    """The systematic KF on ``seeds`` simulated logs of ``sch``: per component the fraction of
    the resolved seeds within 3 sigma, max |z|, and the filter's sigma over the predicted."""
    import numpy as np
    from bench_systematic import KEYS, _draw, _truth

    from kfjax.filter.scheme_design import default_noise
    from kfjax.filter.systematic import calibrate_systematic
    from kfjax.sim import ImuErrorModel, simulate_scheme

    names = _names()
    pred = dict(zip(names, np.asarray(predicted_sigma_si)[12:] / np.asarray(_units()),
                    strict=True))
    comp = {n: {"resolved": 0, "within_3_sigma": 0, "max_abs_z": 0.0, "sigma_over_predicted": []}
            for n in names}
    noise = default_noise()
    for seed in range(seeds):
        e = _draw(seed, MODEL)
        log = simulate_scheme(sch, errors=ImuErrorModel(**e, **NOISE), seed=seed,
                              rate_hz=RATE_HZ)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            d = calibrate_systematic(log, model=MODEL, init="truth", noise=noise,
                                     kf_rate_hz=RATE_HZ).to_dict()
        tr = _truth(e, MODEL)
        for key, (skey, okey, cnames) in KEYS.items():
            if "bias" in key:
                continue
            for nm, v, t, s, ok in zip(cnames, d[key], tr[key], d[skey], d[okey], strict=True):
                if nm not in comp or not s:
                    continue
                c = comp[nm]
                c["sigma_over_predicted"].append(s / pred[nm])
                if ok:
                    z = abs(v - t) / s
                    c["resolved"] += 1
                    c["within_3_sigma"] += int(z <= 3.0)
                    c["max_abs_z"] = max(c["max_abs_z"], round(float(z), 3))
    for c in comp.values():
        r = c.pop("sigma_over_predicted")
        c["fraction_within_3_sigma"] = (c["within_3_sigma"] / c["resolved"] if c["resolved"]
                                        else None)
        c["sigma_over_predicted_median"] = round(float(np.median(r)), 4) if r else None
        c["sigma_over_predicted_max"] = round(float(np.max(r)), 4) if r else None
    n_res = sum(c["resolved"] for c in comp.values())
    n_in = sum(c["within_3_sigma"] for c in comp.values())
    return {"components": comp, "fraction_within_3_sigma": n_in / n_res if n_res else None,
            "resolved": n_res}


def describe(sch, P) -> dict:
    import numpy as np

    sig = np.sqrt(np.diag(np.asarray(P)))
    return {"name": sch.name, "positions": sch.n_positions, "duration_s": round(sch.duration_s, 3),
            "predicted_sigma": {n: round(float(s), 4) for n, s in
                                zip(_names(), sig[12:] / np.asarray(_units()), strict=True)},
            "scheme": sch.to_dict()}


def start_scheme(drop):
    """The standard scheme without the steps ``drop`` (indices): one position fewer each."""
    import dataclasses

    from kfjax.sim import scheme

    std = scheme(STANDARD)
    if not drop:
        return std
    return dataclasses.replace(std, name=f"{STANDARD}-minus-{len(drop)}", steps=tuple(
        s for i, s in enumerate(std.steps) if i not in drop))


def run(seeds: int, budget_s: float, drop=()) -> dict:
    import jax
    import numpy as np

    jax.config.update("jax_enable_x64", True)
    from kfjax.filter.scheme_design import design_scheme, predicted_covariance
    from kfjax.sim import scheme

    std = scheme(STANDARD)
    t0 = time.perf_counter()
    P_std = predicted_covariance(std, MODEL)
    start = start_scheme(drop)
    r = design_scheme(start, MODEL, target_scheme=std, budget_s=budget_s,
                      name=f"designed-{start.n_positions}-position", **DESIGN)
    design_s = time.perf_counter() - t0
    P_des = predicted_covariance(r.scheme, MODEL)
    out = {"standard": describe(std, P_std), "designed": describe(r.scheme, P_des)}
    ratio = np.sqrt(np.diag(np.asarray(P_des)) / np.diag(np.asarray(P_std)))[12:]
    out["designed"]["sigma_over_standard"] = {
        n: round(float(v), 4) for n, v in zip(_names(), ratio, strict=True)}
    out["designed"]["max_sigma_over_standard"] = round(float(np.max(ratio)), 4)
    out["designed"]["design_iterations"] = r.steps
    out["designed"]["design_wall_s"] = round(design_s, 1)
    for key, sch, P in (("standard", std, P_std), ("designed", r.scheme, P_des)):
        t1 = time.perf_counter()
        out[key]["simulated"] = simulate_check(sch, seeds, np.sqrt(np.diag(np.asarray(P))))
        out[key]["simulated"]["wall_s"] = round(time.perf_counter() - t1, 1)
    return out


def print_table(out: dict) -> None:
    s, d = out["standard"], out["designed"]
    print(f"\n{'':<16}{s['name']:>22}{d['name']:>30}")
    print(f"{'positions':<16}{s['positions']:>22}{d['positions']:>30}")
    print(f"{'total time (s)':<16}{s['duration_s']:>22.1f}{d['duration_s']:>30.1f}")
    print(f"{'3-sigma frac.':<16}{s['simulated']['fraction_within_3_sigma']:>22.3f}"
          f"{d['simulated']['fraction_within_3_sigma']:>30.3f}")
    print("predicted 1-sigma (ppm / arcsec), 3-sigma fraction over seeds, KF sigma / predicted "
          "(median)")
    for n in s["predicted_sigma"]:
        cs, cd = s["simulated"]["components"][n], d["simulated"]["components"][n]

        def f(c):
            fr = c["fraction_within_3_sigma"]
            return f"{'-' if fr is None else f'{fr:.1f}':>4} {c['sigma_over_predicted_median']:.3f}"

        print(f"  {n:<14}{s['predicted_sigma'][n]:>10.3f} {f(cs):>11}"
              f"{d['predicted_sigma'][n]:>16.3f} ({d['sigma_over_standard'][n]:.3f}) {f(cd):>11}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--seeds", type=int, default=10)
    ap.add_argument("--budget-s", type=float, default=520.0)
    ap.add_argument("--drop", default="13",
                    help="steps of the standard scheme left out of the start (indices, comma "
                         "separated; '' for none): each one position fewer")
    ap.add_argument("--json", default=str(HERE / "results" / "scheme_design.json"))
    a = ap.parse_args()
    from _machine import machine_info

    t0 = time.perf_counter()
    drop = tuple(int(v) for v in a.drop.split(",") if v.strip())
    out = run(a.seeds, a.budget_s, drop)
    out.update(benchmark="scheme_design", standard=out.pop("standard"), seeds=a.seeds,
               budget_s=a.budget_s, drop=list(drop), model=MODEL, rate_hz=RATE_HZ, sigma=SIGMA,
               noise=NOISE,
               design=DESIGN, wall_s=round(time.perf_counter() - t0, 1), machine=machine_info(),
               date=datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
               command=(f"python benchmarks/bench_scheme_design.py --seeds {a.seeds} "
                        f"--budget-s {a.budget_s:g} --drop '{a.drop}'"))
    print_table(out)
    p = Path(a.json)
    p.parent.mkdir(parents=True, exist_ok=True)
    p.write_text(json.dumps(out, indent=1) + "\n")
    sp = p.with_name(p.stem + "_scheme.json")
    sp.write_text(json.dumps(out["designed"]["scheme"], indent=1) + "\n")
    print(f"wrote {p} and {sp}\n  kfjax simulate multi-position --set scheme_file={sp} "
          f"--out designed.mcap")


if __name__ == "__main__":
    main()
