"""``kfjax export``: write a log (native MCAP, or anything ``load_log`` reads) for other tools.

::

    kfjax export csv IN.mcap --out OUT.csv [--rates]
    kfjax export ros2 IN.mcap --out OUT.mcap [--topic /imu] [--frame-id imu] [--body-frame FLU]
    kfjax export npz IN.mcap --out OUT.npz

The input goes through the validated loading path; the output is written atomically and never
over the input; a one-line summary is printed.
"""

from __future__ import annotations

from pathlib import Path

_EPILOG = "Bad input exits with status 2 and a one-line 'kfjax: ...' message naming the fix."


def _out(args, suffix: str) -> Path:
    from kfjax.core.errors import ConfigError

    out = Path(args.out)
    if out.suffix.lower() != suffix:
        raise ConfigError(f"--out {args.out}: the output must be a {suffix} file")
    try:
        same = Path(args.input).resolve() == out.resolve()
    except OSError:
        same = False
    if same:
        raise ConfigError("--out must differ from the input file (inputs are never modified)")
    return out


def _done(out: Path, n: int, log, what: str) -> int:
    print(f"wrote {out}: {n} samples, {log.rate_hz:g} Hz, {log.duration_s:.1f} s, {what}")
    return 0


def run_csv(args) -> int:
    from kfjax._commands._common import load_input
    from kfjax.io.exporters import export_csv

    out = _out(args, ".csv")
    log = load_input(args.input, args)
    n = export_csv(out, log, rates=args.rates)
    kind = "rate" if (args.rates or log.kind == "rate") else "increment"
    units = "rad/s, m/s^2" if kind == "rate" else "rad, m/s per sample"
    return _done(out, n, log, f"{kind} data ({units}), body axes RFU")


def run_ros2(args) -> int:
    from kfjax._commands._common import load_input
    from kfjax.io.ros2 import export_ros2

    out = _out(args, ".mcap")
    log = load_input(args.input, args)
    n = export_ros2(out, log, topic=args.topic, frame_id=args.frame_id,
                    body_frame=args.body_frame)
    conv = " (increments converted to rates)" if log.kind == "increment" else ""
    return _done(out, n, log, f"sensor_msgs/msg/Imu on {args.topic}, body axes "
                 f"{args.body_frame}{conv}")


def run_npz(args) -> int:
    from kfjax._commands._common import load_input
    from kfjax.io.exporters import export_npz

    out = _out(args, ".npz")
    log = load_input(args.input, args)
    n = export_npz(out, log)
    return _done(out, n, log, f"{log.kind} data, body axes RFU")


def register(subparsers) -> None:

    p = subparsers.add_parser(
        "export",
        help="write a log as CSV, ROS 2 sensor_msgs/msg/Imu MCAP or .npz for other tools",
        description="Write a log (native kfjax MCAP, or any file `kfjax` reads) in a format "
        "other tools read, after the usual validation.",
        epilog=_EPILOG,
    )
    sub = p.add_subparsers(dest="format", metavar="FORMAT")
    sub.required = True

    cs = sub.add_parser(
        "csv", help="CSV: t_s, gyro_x..z, accel_x..z in SI units, RFU, with a header",
        description="Write CSV with the columns t_s, gyro_x, gyro_y, gyro_z, accel_x, accel_y, "
        "accel_z (SI units: s; rad/s and m/s^2 for rate logs; body axes RFU = x right, y "
        "forward, z up), every float in its shortest exact form, after leading '#' comment "
        "lines holding the metadata (JSON) that `kfjax import csv` reads back.  An increment "
        "log is written as increments (rad, m/s per sample; exact) unless --rates.",
        epilog=_EPILOG)
    cs.add_argument("input", metavar="IN.mcap", help="log to export")
    cs.add_argument("--out", required=True, metavar="OUT.csv", help="CSV file to write")
    cs.add_argument("--rates", action="store_true",
                    help="write an increment log as rates (rad/s, m/s^2: increments divided by "
                    "the nominal period)")
    cs.set_defaults(func=run_csv)

    rs = sub.add_parser(
        "ros2", help="ROS 2 MCAP of sensor_msgs/msg/Imu (CDR), one message per sample",
        description="Write sensor_msgs/msg/Imu messages (CDR, ros2msg schema with the full "
        "message definition) to an MCAP file that rosbag2, Foxglove and rosbags read: "
        "header.stamp = log_time = publish_time = the sample time (nearest ns), rad/s and "
        "m/s^2 (increment logs become rates), zero (unknown) covariances, no orientation "
        "(orientation_covariance[0] = -1).  Site, rate and segments go in a "
        "'kfjax.ros2_export' metadata record.", epilog=_EPILOG)
    rs.add_argument("input", metavar="IN.mcap", help="log to export")
    rs.add_argument("--out", required=True, metavar="OUT.mcap", help="ROS 2 MCAP file to write")
    rs.add_argument("--topic", default="/imu", metavar="T", help="topic name (default /imu)")
    rs.add_argument("--frame-id", default="imu", metavar="ID",
                    help="header.frame_id (default imu)")
    rs.add_argument("--body-frame", default="FLU", choices=["FLU", "RFU", "FRD"],
                    help="body axes to write: FLU (default: ROS REP-103, x forward, y left, z "
                    "up; converted from kfjax's RFU), RFU (as stored) or FRD")
    rs.set_defaults(func=run_ros2)

    nz = sub.add_parser(
        "npz", help="NumPy .npz with t_s, gyro, accel and scalar metadata entries",
        description="Write a NumPy .npz with arrays t_s (N,), gyro and accel (N, 3) as stored "
        "(SI, RFU) and scalar entries rate_hz, kind, latitude_deg, longitude_deg, height_m, "
        "gyro_unit, accel_unit, time_unit, body_frame, segments_json (JSON text): what `kfjax "
        "import npz` reads.",
        epilog=_EPILOG)
    nz.add_argument("input", metavar="IN.mcap", help="log to export")
    nz.add_argument("--out", required=True, metavar="OUT.npz", help=".npz file to write")
    nz.set_defaults(func=run_npz)
