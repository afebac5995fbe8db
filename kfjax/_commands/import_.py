"""``kfjax import``: convert PSINS ``.imu`` or CSV logs into native kfjax MCAP, or check one.

::

    kfjax import psins IN.imu --out OUT.mcap
    kfjax import csv IN.csv --out OUT.mcap --gyro-columns gx,gy,gz --accel-columns ax,ay,az \\
        --gyro-unit deg/s --accel-unit m/s^2 --kind rate --rate-hz 100 --latitude-deg 34.2
    kfjax import mcap IN.mcap [--out OUT.mcap]     # validate (and rewrite) a native file

Every input goes through the one validation (:func:`kfjax._validate.validate_log`); the output is
written atomically and a one-line summary is printed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from .._importers import ACCEL_UNITS, BODY_FRAME_TO_RFU, GYRO_UNITS, TIME_UNITS
from .._units import G0_M_PER_S2

_EPILOG = "Bad input exits with status 2 and a one-line 'kfjax: ...' message naming the fix."


def _summary(log, out: Path | None) -> str:
    where = f"wrote {out}" if out is not None else f"checked {log.source}"
    return (f"{where}: {log.n_samples} samples, {log.rate_hz:g} Hz, {log.duration_s:.1f} s, "
            f"{log.kind} data, lat {log.metadata()['latitude_deg']:.6g} deg, "
            f"{len(log.segments)} segment(s)")


def _out_path(path: str) -> Path:
    from .._errors import ConfigError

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
    from .._errors import ConfigError
    from .._mcap import write_log

    if out is not None:
        if _same_file(args.input, out):
            raise ConfigError("--out must differ from the input file (inputs are never modified)")
        write_log(out, log, samples_per_message=args.samples_per_message)
    print(_summary(log, out))
    return 0


def run_psins(args) -> int:
    from .._importers import import_psins

    out = _out_path(args.out)
    return _write(args, import_psins(args.input), out)


def run_csv(args) -> int:
    from .._errors import ConfigError
    from .._importers import import_csv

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


def run_mcap(args) -> int:
    from ._common import load_input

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
        help="convert PSINS .imu or CSV logs to native kfjax MCAP (or check an MCAP file)",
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
        epilog=_EPILOG)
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
                    help="unit of the time column (default s)")
    cs.add_argument("--rate-hz", type=float, metavar="R",
                    help="nominal sample rate, Hz (required without --time-column)")
    cs.add_argument("--latitude-deg", type=float, metavar="L", help="site latitude, deg "
                    "(required)")
    cs.add_argument("--longitude-deg", type=float, default=0.0, metavar="L",
                    help="site longitude, deg (default 0)")
    cs.add_argument("--height-m", type=float, default=0.0, metavar="H",
                    help="site height above the ellipsoid, m (default 0)")
    cs.add_argument("--body-frame", choices=list(BODY_FRAME_TO_RFU), default="RFU",
                    help="the file's body axes; converted to RFU (default RFU)")
    cs.set_defaults(func=run_csv)

    mc = sub.add_parser(
        "mcap", help="check a native kfjax MCAP file (and optionally rewrite it)",
        description="Read a native kfjax MCAP file through the validated loading path and print "
        "a summary; with --out, write a fresh copy (e.g. with another block size).",
        epilog=_EPILOG)
    mc.add_argument("input", metavar="IN.mcap", help="native kfjax MCAP file")
    _common(mc, out_required=False)
    mc.set_defaults(func=run_mcap)

    from . import _import_imucal

    _import_imucal.register(sub)
