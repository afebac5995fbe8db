"""``kfjax align``: static alignment (coarse TRIAD and fine KF) of an IMU log."""

from __future__ import annotations

HELP = """Align a static IMU log: roll, pitch, heading (deg; C_bn = Rz(-heading) Rx(pitch) Ry(roll),
ENU navigation frame, RFU body frame, heading clockwise from north) with 1-sigma. Coarse: analytic
double-vector (TRIAD) from the mean specific force and angular rate over the window; fine
(default): the calibration KF with the bias states held over the window. The sigma includes the
bias priors (level ~ nab/g, heading ~ eps_E / (W cos L)). Heading needs navigation-grade gyros;
for MEMS give --heading-deg."""


def register(sub) -> None:
    p = sub.add_parser("align", help="static alignment: roll, pitch, heading and 1-sigma",
                       description=HELP)
    p.add_argument("log", metavar="FILE", help="IMU log (native .mcap or an importable format)")
    p.add_argument("--start-s", type=float, default=None, help="window start (s, log time)")
    p.add_argument("--window-s", type=float, default=None,
                   help="window length (s; default: the first static segment or the whole log)")
    p.add_argument("--method", choices=("coarse", "fine"), default="fine")
    p.add_argument("--heading-deg", type=float, default=None,
                   help="known heading (deg) instead of gyrocompassing (MEMS)")
    p.add_argument("--kf-rate-hz", type=float, default=10.0, help="fine alignment KF rate (Hz)")
    p.add_argument("--json", metavar="OUT.json")
    p.set_defaults(func=run)


def run(args) -> int:
    from kfjax._commands._common import load_input, write_json
    from kfjax.filter.align import coarse_align_log, fine_align_log

    log = load_input(args.log, args)
    coarse = coarse_align_log(log, args.start_s, args.window_s, args.heading_deg)
    res = coarse if args.method == "coarse" else fine_align_log(
        log, args.start_s, args.window_s, args.heading_deg, kf_rate_hz=args.kf_rate_hz)
    out = res.to_dict()
    out["coarse"] = coarse.to_dict()
    if log.truth is not None:
        r, p, h = log.truth.initial_roll_pitch_heading_deg
        out["truth"] = {"roll_deg": r, "pitch_deg": p, "heading_deg": h}
    print(f"{res.method}: roll {res.roll_deg:.5f} +- {res.roll_sigma_deg:.5f} deg, pitch "
          f"{res.pitch_deg:.5f} +- {res.pitch_sigma_deg:.5f} deg, heading {res.heading_deg:.4f} "
          f"+- {res.heading_sigma_deg:.4f} deg")
    if args.json:
        write_json(args.json, out)
    return 0
