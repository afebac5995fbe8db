"""``kfjax allan DATA``: Allan deviation of the gyro and accelerometer channels and the noise fit."""

from __future__ import annotations

import argparse

from kfjax._commands._common import pyplot, save_figure, write_json

HELP = """Allan deviation (overlapping by default; modified or overlapping Hadamard with --kind) of
the gyro (deg/h) and accelerometer (micro-g) channels of an IMU log, per body axis, with 68%
chi-square confidence bounds, and the IEEE 952 noise terms (quantisation, ARW/VRW, bias
instability, rate random walk, rate ramp) fitted to the overlapping Allan variance.
JSON: tau_s [T]; gyro_adev_deg_per_h and accel_adev_ug as 3 lists [x, y, z] of T values (with
*_lo_* / *_hi_* bounds); fit {arw_deg_per_sqrt_h, gyro_bias_instability_deg_per_h,
gyro_rrw_deg_per_h_per_sqrt_h, vrw_ug_per_sqrt_hz, accel_bias_instability_ug,
accel_rrw_ug_per_sqrt_s, ... each [x, y, z]} (NNLS fit of the five-term Allan model, the reported
one); fit_slope (the classical slope-rule reading, a cross-check). The fit feeds
`kfjax simulate static --noise FIT.json` and `kfjax calibrate --noise FIT.json`."""


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "allan", help="Allan deviation and IMU noise terms of a log", description=HELP
    )
    p.add_argument("data", metavar="DATA", help="IMU log (native .mcap or PSINS .imu)")
    p.add_argument("--json", metavar="OUT.json", help="write curves and fit as JSON")
    p.add_argument("--plot", metavar="OUT.png", help="log-log plot with the fitted slope lines")
    p.add_argument(
        "--kind", choices=("oadev", "mdev", "hdev"), default="oadev",
        help="deviation shown and written: overlapping Allan (default), modified Allan, or "
        "overlapping Hadamard; the noise fit always reads the overlapping Allan variance",
    )
    p.add_argument(
        "--max-tau-s", type=float, default=None, metavar="T",
        help="largest averaging time in s (default: a tenth of the record)",
    )
    p.add_argument(
        "--per-decade", type=float, default=10.0, metavar="N",
        help="tau points per decade (default 10; 3.3 is an octave grid)",
    )
    p.set_defaults(func=run)


def run(args) -> int:
    from kfjax._commands._common import load_input
    from kfjax.noise.imu_noise import analyse_log, format_fit_table, plot_allan

    log = load_input(args.data, args)
    report = analyse_log(log, kind=args.kind, max_tau_s=args.max_tau_s, per_decade=args.per_decade)
    a = report.allan
    print(
        f"{log.source}: {a.gyro.n_samples} samples at {a.gyro.rate_hz:g} Hz "
        f"({a.duration_s:g} s), {a.kind}, tau {a.tau_s[0]:g} .. {a.tau_s[-1]:g} s "
        f"({a.tau_s.size} points)"
    )
    print("noise terms (NNLS fit of the Allan variance; per axis x, y, z):")
    print(format_fit_table(report.fit))
    if args.json:
        write_json(args.json, report.to_json())
    if args.plot:
        plt = pyplot()
        fig = plot_allan(report)
        save_figure(fig, args.plot)
        plt.close(fig)
    return 0
