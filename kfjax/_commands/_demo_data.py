"""``kfjax demo --data NAME``: the pipeline's real-data steps on a shipped (or any) log.

A log with at least 6 static poses carrying nominal attitudes (imucal's Ferraris sessions) gets
the multi-position calibration.  Any other log is taken as one static position (the PSINS
laser-gyro log): coarse and fine alignment over the log after its first ``SKIP_S`` (300) s (the
most disturbed part of a quasi-static vehicle log; the middle third of logs shorter than 900 s),
compared with the heading in its metadata; its Allan deviation and noise fit; and a static
navigation as ``kfjax navigate`` does it (fine alignment over the first 300 s, then pure-inertial
navigation of the rest, no bias compensation).  Writes ``OUT/demo_data.json`` and, unless
``--no-plot``, ``OUT/demo_data_allan.png`` and ``OUT/demo_data_navigation.png``.
"""

from __future__ import annotations

import time
from pathlib import Path

#: Seconds skipped at the start of a static log before aligning.
SKIP_S = 300.0


def run_data_demo(args) -> int:
    from kfjax._commands._common import load_input, save_figure, write_json
    from kfjax.filter.multi_position import MIN_POSES, calibrate_multi_position

    t0 = time.perf_counter()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    log = load_input(args.data, args)
    print(f"{args.data}: {log.source}: {log.n_samples} samples, {log.rate_hz:g} Hz, "
          f"{log.duration_s:.1f} s, {log.kind} data, {len(log.segments)} segment(s)")
    summary: dict = {"data": args.data, "source": log.source, "n_samples": log.n_samples,
                     "rate_hz": log.rate_hz, "duration_s": log.duration_s}
    poses = [s for s in log.static_segments() if s.roll_deg is not None and s.pitch_deg is not None]
    if len(poses) >= MIN_POSES:
        res = calibrate_multi_position(log)
        d = res.to_dict()
        summary["multi_position"] = d
        print(f"multi-position calibration of {len(res.poses)} poses "
              f"({', '.join(p.name for p in res.poses)}):")
        print(f"  accel bias {_v(d['accel_bias_m_per_s2'], 5)} m/s^2, scale "
              f"{_v(d['accel_scale_factor'], 6)}, residual {d['accel_residual_rms_m_per_s2']:.3g}"
              " m/s^2 rms")
        print(f"  gyro bias {_v(d['gyro_bias_deg_per_s'], 4)} deg/s (Earth rate: "
              f"{d['earth_rate']['rule']} part removed), gyro scale from turns "
              f"{_v(d['gyro_scale_factor'], 4)}")
    else:
        summary.update(_static_demo(args, log, out, save_figure))
    summary["wall_time_s"] = time.perf_counter() - t0
    write_json(out / "demo_data.json", summary)
    print(f"[{summary['wall_time_s']:5.1f} s] wrote {out / 'demo_data.json'}")
    return 0


def _v(values, nd) -> str:
    return "[" + ", ".join("nan" if v is None else f"{v:+.{nd}f}" for v in values) + "]"


def _static_demo(args, log, out: Path, save_figure) -> dict:
    from kfjax.filter.align import coarse_align_log, fine_align_log
    from kfjax.filter.navigation import navigate_log, plot_navigation
    from kfjax.noise.imu_noise import analyse_log, format_fit_table, plot_allan

    res: dict = {}
    t_first = float(log.t_s[0]) - log.dt_s
    skip = SKIP_S if log.duration_s >= 3 * SKIP_S else log.duration_s / 3
    start, window = t_first + skip, log.duration_s - skip
    if log.duration_s < 3 * SKIP_S:
        window = log.duration_s / 3
    meta = [s.heading_deg for s in log.static_segments() if s.heading_deg is not None]
    align = {}
    for fn in (coarse_align_log, fine_align_log):
        r = fn(log, start, window)
        align[r.method] = r.to_dict()
        line = (f"  {r.method:6s} alignment over {start:g}..{start + window:g} s: heading "
                f"{r.heading_deg:.3f} +- {r.heading_sigma_deg:.3f} deg, roll {r.roll_deg:+.3f}, "
                f"pitch {r.pitch_deg:+.3f} deg")
        if meta:
            line += f" (metadata heading {meta[0]:g} deg: {r.heading_deg - meta[0]:+.3f})"
        print(line)
    res["alignment"] = align
    if meta:
        res["metadata_heading_deg"] = meta[0]

    rep = analyse_log(log)
    res["allan_fit"] = rep.fit
    print("Allan deviation noise fit (upper bounds where real motion dominates):")
    print("  " + format_fit_table(rep.fit).replace("\n", "\n  "))

    hist, nav = navigate_log(log, init="fine")
    res["navigation"] = nav.to_dict()
    print(f"static navigation (fine alignment over the first {nav.nav_start_s:g} s, then "
          f"{nav.duration_s:.0f} s pure-inertial, uncompensated): max horizontal error "
          f"{nav.horizontal_max_m:.1f} m, RMSE {nav.horizontal_rmse_m:.1f} m")
    if not args.no_plot:
        save_figure(plot_allan(rep, title=f"kfjax demo --data {args.data}: Allan deviation"),
                    out / "demo_data_allan.png")
        save_figure(plot_navigation({"fine alignment, uncompensated": hist},
                                    f"kfjax demo --data {args.data}: static navigation"),
                    out / "demo_data_navigation.png")
    return res
