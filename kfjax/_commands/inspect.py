"""``kfjax inspect FILE [--json OUT.json]``: what is in an IMU log.

Loads the file through the validated loading path (bad data exit 2 with the one-line error) and
prints channels, duration, rates, gaps, the static segments found in the data with their
attitudes, the units verdict, a white-noise estimate (native and at 10 Hz) and the metadata
(:mod:`kfjax.noise.inspect`).
"""

from __future__ import annotations


def run(args) -> int:
    from kfjax._commands._common import load_input, write_json
    from kfjax.noise.inspect import format_report, inspect_log

    log = load_input(args.file, args)
    report = inspect_log(log)
    print(format_report(report))
    if args.json:
        write_json(args.json, report)
    return 0


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "inspect",
        help="show what is in an IMU log (channels, rate, gaps, static segments, units, noise)",
        description="Load an IMU log through the validated path and report its channels, "
        "duration, nominal and estimated rate, gaps, the static segments found in the data "
        "(with roll/pitch from the accelerometers and heading from the gyros where they resolve "
        "Earth rate), the units verdict, a white-noise estimate (ARW deg/sqrt(h), VRW "
        "ug/sqrt(Hz); native rate and decimated to 10 Hz) and the metadata.",
        epilog="Bad data exit with status 2 and a one-line 'kfjax: ...' message naming the fix.")
    p.add_argument("file", metavar="FILE", help="native .mcap, PSINS .imu, or a shipped data-set "
                   "name")
    p.add_argument("--json", metavar="OUT.json", help="also write the report as JSON (atomically)")
    p.set_defaults(func=run)
