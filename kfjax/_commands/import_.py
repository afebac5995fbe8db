"""``kfjax import``: convert PSINS ``.imu``, CSV, NumPy ``.npz`` or ROS 2 Imu MCAP logs into
native kfjax MCAP, or check a native file.

::

    kfjax import psins IN.imu --out OUT.mcap
    kfjax import csv IN.csv --out OUT.mcap --gyro-columns gx,gy,gz --accel-columns ax,ay,az \\
        --gyro-unit deg/s --accel-unit m/s^2 --kind rate --rate-hz 100 --latitude-deg 34.2
    kfjax import npz IN.npz --out OUT.mcap [--gyro-unit rad/s --accel-unit m/s^2 ...]
    kfjax import ros2 IN.mcap --out OUT.mcap --body-frame FLU --latitude-deg 34.2 [--topic /imu]
    kfjax import mcap IN.mcap [--out OUT.mcap]     # validate (and rewrite) a native file
    kfjax import imucal IN.csv --out OUT.mcap --rate-hz 102.4 --latitude-deg 49.58 [...]

Every input goes through the one validation (:func:`kfjax.io.validate.validate_log`); the output is
written atomically and a one-line summary is printed.  Mistakes are refused with exit status 2 and
one line naming the fix (:data:`_MISTAKES`): a gyro or accelerometer unit that makes the static
reading implausible against Earth rate or gravity (the likely unit named), time stamps in another
unit (``--time-unit``), a ``--rate-hz`` the stamps disagree with (both rates named), swapped
gyro/accelerometer columns, blank or non-numeric fields (file line and column, both from 1).
"""

from __future__ import annotations

import argparse
from pathlib import Path

from kfjax.core.units import G0_M_PER_S2
from kfjax.io.frames import BODY_FRAME_TO_RFU
from kfjax.io.importers import ACCEL_UNITS, GYRO_UNITS, TIME_UNITS

_EPILOG = "Bad input exits with status 2 and a one-line 'kfjax: ...' message naming the fix."
#: What the CSV/npz import help says it catches.
_MISTAKES = (
    "Mistakes caught (exit 2, one line naming the fix): a gyro unit that puts the static reading "
    "far from Earth rate (deg/s stated deg/h reads 1/3600 of it; the likely unit is named; a "
    "reading somewhat below Earth rate is a warning); an accelerometer unit that puts it far "
    "from gravity (g vs m/s^2); time stamps at no IMU rate (ms, us, ns read as s: give "
    "--time-unit); a --rate-hz the stamps disagree with (both rates named); swapped gyro and "
    "accelerometer columns; a blank, short or non-numeric field (refused like NaN, never filled "
    "in). Lines and columns count from 1, as an editor shows them; 'sample k' counts from 0. "
    + _EPILOG)


def _summary(log, out: Path | None) -> str:
    where = f"wrote {out}" if out is not None else f"checked {log.source}"
    return (f"{where}: {log.n_samples} samples, {log.rate_hz:g} Hz, {log.duration_s:.1f} s, "
            f"{log.kind} data, lat {log.metadata()['latitude_deg']:.6g} deg, "
            f"{len(log.segments)} segment(s)")


def _out_path(path: str) -> Path:
    from kfjax.core.errors import ConfigError

    p = Path(path)
    if p.suffix.lower() != ".mcap":
        raise ConfigError(f"--out {path}: the output must be a .mcap file")
    return p


def _same_file(a: str, b: Path) -> bool:
    try:
        return Path(a).resolve() == b.resolve()
    except OSError:
        return False


def _write(args, log, out: Path | None) -> int:
    """Write ``log`` to ``out`` (never over the input) and print the one-line summary."""
    from kfjax.core.errors import ConfigError
    from kfjax.io.mcap import write_log

    if out is not None:
        if _same_file(args.input, out):
            raise ConfigError("--out must differ from the input file (inputs are never modified)")
        write_log(out, log, samples_per_message=args.samples_per_message)
    print(_summary(log, out))
    return 0


def run_psins(args) -> int:
    from kfjax.io.importers import import_psins

    out = _out_path(args.out)
    return _write(args, import_psins(args.input), out)


def run_csv(args) -> int:
    from kfjax.core.errors import ConfigError
    from kfjax.io.importers import import_csv

    out = _out_path(args.out)
    columns = None
    if args.gyro_columns or args.accel_columns:
        if not (args.gyro_columns and args.accel_columns):
            raise ConfigError("give both --gyro-columns and --accel-columns (or neither, to use "
                              "the common names gyr_x/acc_x, gyro_x/accel_x, gx/ax)")
        columns = {"gyro": args.gyro_columns, "accel": args.accel_columns}
    log = import_csv(
        args.input, columns=columns, gyro_unit=args.gyro_unit, accel_unit=args.accel_unit,
        sample_kind=args.kind, rate_hz=args.rate_hz, latitude_deg=args.latitude_deg,
        longitude_deg=args.longitude_deg, height_m=args.height_m, time_column=args.time_column,
        time_unit=args.time_unit, body_frame=args.body_frame,
    )
    return _write(args, log, out)


def run_npz(args) -> int:
    from kfjax.io.importers import import_npz

    out = _out_path(args.out)
    log = import_npz(
        args.input, gyro_unit=args.gyro_unit, accel_unit=args.accel_unit, sample_kind=args.kind,
        rate_hz=args.rate_hz, latitude_deg=args.latitude_deg, longitude_deg=args.longitude_deg,
        height_m=args.height_m, time_unit=args.time_unit, body_frame=args.body_frame,
    )
    return _write(args, log, out)


def run_ros2(args) -> int:
    from kfjax.io.ros2 import import_ros2

    out = _out_path(args.out)
    log = import_ros2(
        args.input, body_frame=args.body_frame, topic=args.topic, latitude_deg=args.latitude_deg,
        longitude_deg=args.longitude_deg, height_m=args.height_m, rate_hz=args.rate_hz,
        time_source=args.time_source, recover=bool(getattr(args, "recover", False)),
    )
    return _write(args, log, out)


def _site_options(p: argparse.ArgumentParser, latitude_help: str) -> None:
    p.add_argument("--latitude-deg", type=float, metavar="L", help=latitude_help)
    p.add_argument("--longitude-deg", type=float, default=None, metavar="L",
                   help="site longitude, deg (default: from the file, else 0)")
    p.add_argument("--height-m", type=float, default=None, metavar="H",
                   help="site height above the ellipsoid, m (default: from the file, else 0)")


def run_mcap(args) -> int:
    from kfjax._commands._common import load_input

    log = load_input(args.input, args)
    return _write(args, log, None if args.out is None else _out_path(args.out))


def _common(p: argparse.ArgumentParser, out_required: bool = True) -> None:
    p.add_argument("--out", required=out_required, metavar="OUT.mcap",
                   help="native kfjax MCAP file to write (atomically)")
    p.add_argument("--samples-per-message", type=int, default=1000, metavar="N",
                   help="samples per MCAP message block (default 1000)")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "import",
        help="convert PSINS .imu, CSV, .npz or ROS 2 Imu MCAP logs to native kfjax MCAP (or "
        "check a native MCAP file)",
        description="Convert an IMU log into a native kfjax MCAP file (float64 sample blocks plus "
        "dataset metadata), validating it on the way.",
        epilog=_EPILOG,
    )
    sub = p.add_subparsers(dest="format", metavar="FORMAT")
    sub.required = True

    ps = sub.add_parser(
        "psins", help="PSINS .imu text log (integer increments, RFU)",
        description="Import a PSINS .imu text log: header attitude/site/scales, then integer "
        "angle and velocity increment counts; the header attitude becomes a static segment "
        "marked 'coarse'.", epilog=_EPILOG)
    ps.add_argument("input", metavar="IN.imu", help="PSINS .imu file")
    _common(ps)
    ps.set_defaults(func=run_psins)

    cs = sub.add_parser(
        "csv", help="CSV with a header row (you state columns, units, kind and site)",
        description="Import a CSV log with a header row.  Nothing is guessed silently: give the "
        "units, the sample kind and the latitude; without --time-column give --rate-hz.",
        epilog=_MISTAKES)
    cs.add_argument("input", metavar="IN.csv", help="CSV file with a header row")
    _common(cs)
    cs.add_argument("--gyro-columns", metavar="X,Y,Z",
                    help="gyro column names (default: gyr_x.. / gyro_x.. / gx.. if present)")
    cs.add_argument("--accel-columns", metavar="X,Y,Z",
                    help="accelerometer column names (default: acc_x.. / accel_x.. / ax..)")
    cs.add_argument("--gyro-unit", required=True, choices=list(GYRO_UNITS),
                    help="rad/s, deg/s, deg/h (rates) or rad, deg (increments)")
    cs.add_argument("--accel-unit", required=True, choices=list(ACCEL_UNITS),
                    help=f"m/s^2, g (rates; g = {G0_M_PER_S2} m/s^2) or m/s (increments)")
    cs.add_argument("--kind", choices=["rate", "increment"], default=None,
                    help="sample kind (default: from the units; must agree with them)")
    cs.add_argument("--time-column", metavar="NAME", help="time stamp column (end of interval)")
    cs.add_argument("--time-unit", choices=list(TIME_UNITS), default="s",
                    help="unit of the time column (default s; stamps that step at no IMU rate "
                    "in it are refused, naming the unit they look like)")
    cs.add_argument("--rate-hz", type=float, metavar="R",
                    help="nominal sample rate, Hz (required without --time-column; with one, "
                    "default the stamps' rate, and a rate they disagree with is refused)")
    _site_options(cs, "site latitude, deg (required unless the file's '# kfjax-metadata:' "
                  "comment line, written by `kfjax export csv`, has it)")
    cs.add_argument("--body-frame", choices=list(BODY_FRAME_TO_RFU), default="RFU",
                    help="the file's body axes; converted to RFU (default RFU)")
    cs.set_defaults(func=run_csv)

    nz = sub.add_parser(
        "npz", help="NumPy .npz with gyro, accel (N, 3) [+ t_s (N,)] arrays",
        description="Import a NumPy .npz archive (np.load with allow_pickle=False): arrays "
        "'gyro' and 'accel' of shape (N, 3), optional 't_s' (N,); optional scalar entries "
        "rate_hz, kind, latitude_deg, longitude_deg, height_m, gyro_unit, accel_unit, "
        "time_unit, body_frame stand in for the options of the same meaning (an option that "
        "contradicts an entry is an error); segments_json (JSON text) gives the segments.",
        epilog=_MISTAKES)
    nz.add_argument("input", metavar="IN.npz", help=".npz file")
    _common(nz)
    nz.add_argument("--gyro-unit", choices=list(GYRO_UNITS), default=None,
                    help="rad/s, deg/s, deg/h (rates) or rad, deg (increments); required unless "
                    "the file has a gyro_unit entry")
    nz.add_argument("--accel-unit", choices=list(ACCEL_UNITS), default=None,
                    help=f"m/s^2, g (rates; g = {G0_M_PER_S2} m/s^2) or m/s (increments); "
                    "required unless the file has an accel_unit entry")
    nz.add_argument("--kind", choices=["rate", "increment"], default=None,
                    help="sample kind (default: the 'kind' entry, else from the units)")
    nz.add_argument("--time-unit", choices=list(TIME_UNITS), default=None,
                    help="unit of t_s (default: the 'time_unit' entry, else s)")
    nz.add_argument("--rate-hz", type=float, metavar="R",
                    help="nominal sample rate, Hz (required without t_s or a rate_hz entry)")
    _site_options(nz, "site latitude, deg (required unless the file has a latitude_deg entry)")
    nz.add_argument("--body-frame", choices=list(BODY_FRAME_TO_RFU), default=None,
                    help="the arrays' body axes; converted to RFU (default: the 'body_frame' "
                    "entry, else RFU)")
    nz.set_defaults(func=run_npz)

    rs = sub.add_parser(
        "ros2", help="ROS 2 sensor_msgs/msg/Imu MCAP (CDR) from other tools",
        description="Import sensor_msgs/msg/Imu messages (ros2msg schema, CDR) from a ROS 2 MCAP "
        "file (rosbag2, Foxglove, `kfjax export ros2`).  Time is header.stamp (or the MCAP log "
        "time with --time-source log_time); the rate is one over the mean stamp interval unless "
        "--rate-hz is given; orientation is ignored; a message whose angular_velocity or "
        "linear_acceleration covariance[0] is -1 (field absent) is refused.", epilog=_EPILOG)
    rs.add_argument("input", metavar="IN.mcap", help="ROS 2 MCAP file")
    _common(rs)
    rs.add_argument("--topic", metavar="T",
                    help="the sensor_msgs/msg/Imu topic to read (default: the only one; an "
                    "error lists them when there are several)")
    rs.add_argument("--body-frame", required=True, choices=list(BODY_FRAME_TO_RFU),
                    help="the messages' body axes, converted to kfjax's RFU (required: ROS "
                    "REP-103 is FLU = x forward, y left, z up, but many drivers publish FRD or "
                    "chip axes; `kfjax export ros2` writes FLU unless told otherwise)")
    rs.add_argument("--time-source", choices=["header", "log_time"], default="header",
                    help="sample time: header.stamp (default) or the MCAP log time (for "
                    "publishers that leave the stamp unset)")
    rs.add_argument("--rate-hz", type=float, metavar="R",
                    help="nominal sample rate, Hz (default: 1 / mean stamp interval, or the "
                    "rate a kfjax export recorded)")
    _site_options(rs, "site latitude, deg (required: Imu messages carry no site; a file "
                  "written by `kfjax export ros2` carries it)")
    rs.set_defaults(func=run_ros2)

    _register_imucal(sub)

    mc = sub.add_parser(
        "mcap", help="check a native kfjax MCAP file (and optionally rewrite it)",
        description="Read a native kfjax MCAP file through the validated loading path and print "
        "a summary; with --out, write a fresh copy (e.g. with another block size).",
        epilog=_EPILOG)
    mc.add_argument("input", metavar="IN.mcap", help="native kfjax MCAP file")
    _common(mc, out_required=False)
    mc.set_defaults(func=run_mcap)


def run_imucal(args) -> int:
    """``kfjax import imucal``: imucal's Ferraris session CSVs (poses and turns as segments,
    :mod:`kfjax.io.imucal`) to native MCAP."""
    from kfjax.io.imucal import import_imucal

    out = _out_path(args.out)
    log = import_imucal(
        args.input, session_list=args.session_list, rate_hz=args.rate_hz,
        latitude_deg=args.latitude_deg, longitude_deg=args.longitude_deg, height_m=args.height_m,
        gyro_counts_per_deg_s=args.gyro_counts_per_deg_s,
        accel_counts_per_m_s2=args.accel_counts_per_m_s2,
        rotation_angle_deg=args.rotation_angle_deg,
    )
    return _write(args, log, out)


def _register_imucal(import_subparsers) -> None:
    """Add ``imucal`` to the format sub-parsers of ``kfjax import``."""
    p = import_subparsers.add_parser(
        "imucal", help="imucal Ferraris session CSV (6 static poses + 3 turns, MEMS)",
        description="Import an imucal Ferraris calibration session: the session CSV with its "
        "section-list JSON (--session-list), or an annotated CSV whose 'part' column labels the "
        "rows. Static poses (x_p, x_a, y_p, y_a, z_p, z_a) become static segments with their "
        "nominal roll/pitch (heading unknown), turns (x_rot, y_rot, z_rot) rotation segments. "
        "Columns are deg/s and m/s^2 unless nominal scales of raw counts are given.",
        epilog=_EPILOG)
    p.add_argument("input", metavar="IN.csv", help="imucal session CSV (.csv or .csv.gz)")
    _common(p)
    p.add_argument("--session-list", metavar="LIST.json",
                   help="imucal section list {name: {start, end}} (sample numbers, end "
                        "exclusive); not for an annotated CSV")
    p.add_argument("--rate-hz", type=float, required=True, metavar="R",
                   help="sample rate, Hz (imucal CSVs have no time column; its example 102.4, "
                        "its annotated session 204.8)")
    p.add_argument("--latitude-deg", type=float, required=True, metavar="L",
                   help="site latitude, deg (imucal does not record it)")
    p.add_argument("--longitude-deg", type=float, default=0.0, metavar="L",
                   help="site longitude, deg (default 0)")
    p.add_argument("--height-m", type=float, default=0.0, metavar="H",
                   help="site height, m (default 0)")
    p.add_argument("--gyro-counts-per-deg-s", type=float, default=None, metavar="S",
                   help="nominal gyro scale of raw counts, counts per deg/s (signed; default: "
                        "the columns are deg/s)")
    p.add_argument("--accel-counts-per-m-s2", type=float, default=None, metavar="S",
                   help="nominal accelerometer scale of raw counts, counts per m/s^2 (e.g. "
                        "2048 counts/g: 208.766; default: the columns are m/s^2)")
    p.add_argument("--rotation-angle-deg", type=float, default=-360.0, metavar="A",
                   help="nominal angle of each turn about its body axis, deg (imucal's default "
                        "-360: clockwise)")
    p.set_defaults(func=run_imucal)
