"""Gain-scheduled F (issue 9, item 3, optional): the Riccati recursion once, its gains replayed.

When only the biases are optimised, the calibration KF's covariance recursion could run once, at a
reference x, and F at other x could replay the recorded gains (``KalmanConfig(record_gains=True)``
records them) with only the state recursion, the strapdown and the feedback per step.  The issue
keeps such a mode only where it agrees with the exact F to 1e-4 relative.  This script measures
whether it does:

- the replayed F at x = x_ref + offset against the exact F (relative), offsets along the gyro and
  the accelerometer biases;
- the gradient of the replayed F (gains held) against the exact gradient at x_ref;
- how much the recorded gains themselves move with x (max over the KF steps of |dK| / max|K|);
- the time of the KF pass, exact and replayed, and of F.

    python benchmarks/bench_gain_schedule.py [--quick] [--json OUT.json]

Measured (2-core CPU, quick W1 and W2, ``results/bench_gain_schedule_quick.json``): the replayed
F equals the exact one at x_ref (1e-12), is within 1e-4 up to about 0.003 deg/h and 100 micro-g
away, and 2-7e-4 off at 0.01-0.1 deg/h; the held-gain gradient is 3.5-4.6% off the exact one.  The
gains during the turn move by 1% per 0.001 deg/h of gyro-bias compensation (linearly, down to
1e-6 deg/h): in the first position the tilt and the horizontal accelerometer biases are
inseparable (each sigma stays near its prior while their combination is known to micro-g), and
the turn that separates them does so through a covariance that tiny attitude differences reshape.
The replay makes the W1 KF pass 1.8x faster (0.083 -> 0.047 s; 2.7x against the KF step before
its products were fused) and F 1.4x (0.166 -> 0.122 s), but with its
agreement confined to a few thousandths of a deg/h around the recording, and a gradient that
points 3-5% off, the mode is not in the package.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))


def replay_filter(data, gains, config, bg0, ba0):
    """The calibration KF's state recursion with recorded gains (full feedback): per step the
    strapdown on the compensated increments, ``x = K_k v``, and the feedback of ``x``.  Returns the
    calibrated biases (bg, ba), SI."""
    import jax.numpy as jnp

    from kfjax.filter.kalman import feed_back, mechanise_step
    from kfjax.core.scan import checkpointed_scan
    from kfjax.nav.strapdown import static_state

    if float(config.feedback) != 1.0:
        raise SystemExit("the replay here is written for full feedback (the state is zero before "
                         "every predict)")
    d = config.kf_decimation
    n_kf = data.hold.shape[0]
    dtheta = data.dtheta_rad.reshape(n_kf, d, 3)
    dv = data.dv_m_per_s.reshape(n_kf, d, 3)
    dt = data.dt_s
    T = dt * d
    sd = config.strapdown()
    bias0 = jnp.concatenate([bg0, ba0])
    nav0 = static_state(data.C_bn0, data.lat_rad, data.lon_rad, data.height_m)
    prev0 = (dtheta[0, 0] - bg0 * dt, dv[0, 0] - ba0 * dt)

    def step(carry, inp):
        nav, prev, bias = carry
        bth, bdv, jump, K = inp
        nav, _, prev = mechanise_step(nav, prev, bias, bth, bdv, jump, dt, T, sd,
                                      config.coning_sculling)
        nav, bias = feed_back(nav, bias, K @ nav.vel_enu_m_per_s)
        return (nav, prev, bias), None

    (_, _, bias), _ = checkpointed_scan(step, (nav0, prev0, bias0),
                                        (dtheta, dv, data.jump, gains.K), chunk=config.checkpoint)
    return bias[:3], bias[3:]


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="120 s calibration + 300 s navigation")
    ap.add_argument("--json", default=str(HERE / "results" / "bench_gain_schedule.json"))
    args = ap.parse_args(argv)

    import jax

    jax.config.update("jax_enable_x64", True)
    import jax.numpy as jnp
    import numpy as np
    from _machine import machine_info

    import kfjax
    from kfjax.filter.kalman import kalman_filter
    from kfjax.objective.loss import X_SCALE_SI, _nav_attitude
    from kfjax.core.scan import jit_scan_program
    from kfjax.nav.strapdown import horizontal_rmse_m, navigate, static_state

    sim = dict(calibration_duration_s=120.0, navigation_duration_s=300.0) if args.quick else {}
    cal, nav = kfjax.simulate_paper(0, rate_hz=200.0, **sim)
    noise = kfjax.KalmanNoise.from_human(arw_deg_per_sqrt_h=0.002, vrw_ug_per_sqrt_hz=5.0)

    def best(f, *a, repeat=3):
        jax.block_until_ready(f(*a))
        ts = []
        for _ in range(repeat):
            t0 = time.perf_counter()
            r = jax.block_until_ready(f(*a))
            ts.append(time.perf_counter() - t0)
        return min(ts), r

    out = {"benchmark": "bench_gain_schedule.py", "quick": args.quick, "machine": machine_info(),
           "workloads": {}}
    for name, rate in (("W1", None), ("W2", 10.0)):
        data, cfg = kfjax.build_loss_data(cal, nav, init="truth", kf_rate_hz=rate,
                                          nav_rate_hz=rate, noise=noise)
        rec = dataclasses.replace(cfg.kalman, record_gains=True)

        def record(x):
            b = x * X_SCALE_SI
            return kalman_filter(data.cal, data.noise, rec, b[:3], b[3:]).gains

        record_jit = jit_scan_program(record)

        def nav_F(bg, ba):
            C0, d = _nav_attitude(bg, ba, data, cfg), data.nav
            s0 = static_state(C0, d.lat_rad, d.lon_rad, d.height_m)
            _, h = navigate(d.dtheta_rad, d.dv_m_per_s, d.dt_s, s0, bg, ba, cfg.nav)
            return horizontal_rmse_m(h.pos_en_m)

        def F_replay(x, gains):
            b = x * X_SCALE_SI
            return nav_F(*replay_filter(data.cal, gains, cfg.kalman, b[:3], b[3:]))

        F_exact = jit_scan_program(kfjax.loss, static_argnums=2)
        F_rep = jit_scan_program(F_replay)
        g_exact = jit_scan_program(jax.grad(kfjax.loss), static_argnums=2)
        g_rep = jit_scan_program(jax.grad(F_replay))
        kf_exact = jit_scan_program(
            lambda c: kalman_filter(c, data.noise, cfg.kalman).gyro_bias_rad_per_s)
        kf_rep = jit_scan_program(
            lambda c, g: replay_filter(c, g, cfg.kalman, jnp.zeros(3), jnp.zeros(3))[0])

        x0 = jnp.zeros(6)
        K0 = record_jit(x0)
        f0 = float(F_exact(x0, data, cfg))
        w = {"kf_steps": int(data.cal.hold.shape[0]), "F_m": f0,
             "F_replay_at_reference_rel": abs(float(F_rep(x0, K0)) - f0) / f0}
        errs = []
        for axis, unit in (("gyro_deg_per_h", np.array([1, -1, 1, 0, 0, 0.0])),
                           ("accel_ug", np.array([0, 0, 0, 1, 1, -1.0]) * 5000.0)):
            for s in (0.001, 0.003, 0.01, 0.03, 0.1):
                x = jnp.asarray(s * unit)
                fe = float(F_exact(x, data, cfg))
                errs.append({"direction": axis, "offset": float(s * np.abs(unit).max()),
                             "F_exact_m": fe, "F_replay_m": float(F_rep(x, K0)),
                             "relative_error": abs(float(F_rep(x, K0)) - fe) / fe})
        w["F_error_vs_offset"] = errs
        ge, gr = np.asarray(g_exact(x0, data, cfg)), np.asarray(g_rep(x0, K0))
        w["grad_exact"], w["grad_held_gains"] = ge.tolist(), gr.tolist()
        w["grad_relative_difference"] = float(np.linalg.norm(gr - ge) / np.linalg.norm(ge))
        Ka = np.asarray(K0.K)
        sens = {}
        for s in (1e-6, 1e-3, 1e-2):
            Kb = np.asarray(record_jit(jnp.array([s, 0, 0, 0, 0, 0.0])).K)
            r = np.abs(Kb - Ka).max(axis=(1, 2)) / np.abs(Ka).max(axis=(1, 2))
            sens[f"{s:g}"] = {"max_relative_gain_change": float(r.max()), "at_step": int(r.argmax()),
                              "step_in_turn": bool(np.asarray(data.cal.hold)[r.argmax()] < 0.5)}
        w["gain_change_vs_gyro_x_offset_deg_per_h"] = sens
        t_kf, _ = best(kf_exact, data.cal)
        t_rep, _ = best(kf_rep, data.cal, K0)
        t_F, _ = best(F_exact, x0, data, cfg)
        t_Fr, _ = best(F_rep, x0, K0)
        w["times_s"] = {"kf_pass_exact": t_kf, "kf_pass_replay": t_rep, "F_exact": t_F,
                        "F_replay": t_Fr}
        out["workloads"][name] = w
        print(f"{name}: {w['kf_steps']} KF steps; F {f0:.4f} m; replay at x_ref rel "
              f"{w['F_replay_at_reference_rel']:.1e}; held-gain gradient off by "
              f"{w['grad_relative_difference']:.1e}; KF pass {t_kf:.3f} s exact, {t_rep:.3f} s "
              f"replayed; F {t_F:.3f} / {t_Fr:.3f} s")
        print(f"  {'direction':<16}{'offset':>8}{'rel error':>12}")
        for e in errs:
            print(f"  {e['direction']:<16}{e['offset']:>8g}{e['relative_error']:>12.2e}")
        for k, v in sens.items():
            print(f"  gyro-x offset {k} deg/h: gains move by {v['max_relative_gain_change']:.1e} "
                  f"(step {v['at_step']}, in the turn: {v['step_in_turn']})")
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(out, indent=2))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
