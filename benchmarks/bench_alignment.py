"""Fine against coarse alignment with the true biases, over seeds, on the field drives' static
lead-ins and on static logs.

Each seed simulates the paper's IMU (``kfjax.studies.study.IMUS["paper"]``: its biases drawn per
seed and its white noise) on the three field drives (``field-straight``, ``field-turns``,
``field-long``; 300 s static lead-in, 20 Hz) and on a 300 s static log.  The log is compensated by
the true biases and aligned over its static lead-in by the one alignment that ``navigate``, F and
the studies share (:func:`kfjax.filter.align.window_attitude` through ``navigate_log``'s window
rule).  The fine alignment holds the biases at the posterior 1-sigma of that seed's calibration
KF (the quick-scale two-position calibration of :mod:`kfjax.studies.study`), as F does, not at the
wide default prior (0.1 deg/h, 1000 micro-g), and takes that calibration's white noise (as F and
`kfjax navigate --biases RESULT.json` do), not the navigation-grade defaults.  Reported per case:
the rms over seeds of the heading error (deg) after coarse alignment, after the fine alignment
of F, ``navigate`` and the studies (``fine``: :data:`kfjax.filter.align.FINE_MEASUREMENTS`,
zero-velocity updates) and after the fine alignment with the Earth-rate measurement too (``fine+earth-rate``), and whether
fine is no worse than coarse.  "No worse" is a paired test over the seeds: the mean of
``e_fine^2 - e_coarse^2`` is not above twice its standard error (``fine_no_worse``); the plain
comparison of the two rms is ``fine_rms_below_coarse``.

    python benchmarks/bench_alignment.py [--seeds N] [--json OUT.json]

(default 5 seeds, ``benchmarks/results/bench_alignment.json``; about a minute on 2 cores).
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

CASES = ("field-straight", "field-turns", "field-long", "static")


def _heading_errors(log, truth_comp, window_s: float) -> dict:
    import jax.numpy as jnp
    import numpy as np

    from kfjax.core.errors import KfjaxWarning
    from kfjax.core.rotation import euler_from_dcm
    from kfjax.filter.align import initial_attitude
    from kfjax.filter.navigation import _window_alignment

    h_true = float(np.degrees(euler_from_dcm(jnp.asarray(initial_attitude(log, "truth")))[2]))
    out = {}
    for key, init, meas in (("coarse", "coarse", None), ("fine", "fine", None),
                            ("fine+earth-rate", "fine", "velocity+earth-rate")):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", KfjaxWarning)
            C, _ = _window_alignment(log, init, truth_comp, window_s, 10.0, measurements=meas)
        h = float(np.degrees(euler_from_dcm(C)[2]))
        out[key] = (h - h_true + 180.0) % 360.0 - 180.0
    return out


def run(seeds) -> dict:
    import jax.numpy as jnp
    import numpy as np

    from kfjax.core.units import DEG_PER_H, UG
    from kfjax.filter.align import white_noise_human
    from kfjax.filter.navigation import BiasCompensation
    from kfjax.objective.loss import calibrated_biases
    from kfjax.sim import simulate_field, simulate_static
    from kfjax.studies.study import IMUS, QUICK_SCALE, _Seed

    errs = {c: {"coarse": [], "fine": [], "fine+earth-rate": []} for c in CASES}
    sigmas = []
    for seed in seeds:
        sd = _Seed(seed, "paper", dict(QUICK_SCALE), "spec")
        _, _, sig = calibrated_biases(jnp.zeros(6), sd.data, sd.cfg, with_sigma=True)
        sig_h = np.asarray(sig) / np.array([DEG_PER_H] * 3 + [UG] * 3)
        sigmas.append(sig_h.tolist())
        x = np.asarray(sd.x_true)
        errors = IMUS["paper"](seed)
        comp = BiasCompensation(tuple(map(float, x[:3])), tuple(map(float, x[3:])),
                                sigma=tuple(map(float, sig_h)),
                                white_noise=white_noise_human(sd.data.noise))
        for case in CASES:
            if case == "static":
                log = simulate_static(errors=errors, seed=seed + 300_007, duration_s=300.0,
                                      rate_hz=20.0, heading_deg=35.0)
                window = 300.0
            else:
                log = simulate_field(case, errors=errors, seed=seed + 200_003, rate_hz=20.0)
                window = float(log.segments[0].end_s)
            e = _heading_errors(log, comp, window)
            for key, v in e.items():
                errs[case][key].append(v)
    cases = {}
    for case, d in errs.items():
        rms = {k: float(np.sqrt(np.mean(np.square(v)))) for k, v in d.items()}
        diff = np.square(d["fine"]) - np.square(d["coarse"])
        se = float(np.std(diff, ddof=1) / np.sqrt(len(diff))) if len(diff) > 1 else float("inf")
        cases[case] = {"heading_error_deg": d, "rms_heading_error_deg": rms,
                       "mean_sq_diff_fine_minus_coarse_deg2": float(np.mean(diff)),
                       "mean_sq_diff_se_deg2": se,
                       "fine_no_worse": bool(np.mean(diff) <= 2.0 * se),
                       "fine_rms_below_coarse": rms["fine"] <= rms["coarse"]}
    return {"cases": cases, "held_bias_sigma": sigmas}


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=5)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_alignment.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    from _machine import machine_info

    import kfjax  # noqa: F401 - sets the whole-loop option before jax starts

    t0 = time.perf_counter()
    res = run(range(args.seeds))
    report = {
        "benchmark": "alignment",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": machine_info(),
        "config": {"seeds": args.seeds, "imu": "paper", "rate_hz": 20.0, "window_s": 300.0,
                   "kf_rate_hz": 10.0, "biases": "true, held at the seed's calibration "
                                                  "posterior sigma",
                   "fine_alignment_white_noise": "the seed's calibration's"},
        **res,
        "fine_no_worse_everywhere": all(c["fine_no_worse"] for c in res["cases"].values()),
        "run_s": time.perf_counter() - t0,
    }
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(report, indent=2) + "\n")
    print(f"{'case':<16}{'coarse rms deg':>16}{'fine rms deg':>14}{'fine+ER rms deg':>19}"
          "  fine no worse (paired)")
    for case, c in res["cases"].items():
        r = c["rms_heading_error_deg"]
        print(f"{case:<16}{r['coarse']:>16.4f}{r['fine']:>14.4f}{r['fine+earth-rate']:>19.4f}"
              f"  {c['fine_no_worse']}")
    print(f"({args.seeds} seeds, {report['run_s']:.0f} s; {args.json})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
