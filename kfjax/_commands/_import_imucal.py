"""``kfjax import imucal IN.csv --out OUT.mcap``: imucal's Ferraris session CSVs to native MCAP.

::

    kfjax import imucal example_ferraris_session.csv \\
        --session-list example_ferraris_session_list.json \\
        --rate-hz 102.4 --latitude-deg 49.58 --out session.mcap
    kfjax import imucal annotated_session.csv --rate-hz 204.8 --latitude-deg 49.58 \\
        --accel-counts-per-m-s2 208.766 --gyro-counts-per-deg-s -16.4 --out annotated.mcap

The poses and turns become segments (see :mod:`kfjax.io.imucal`); ``register(import_subparsers)``
adds the ``imucal`` format to ``kfjax import``.
"""

from __future__ import annotations

_EPILOG = "Bad input exits with status 2 and a one-line 'kfjax: ...' message naming the fix."


def run(args) -> int:
    from kfjax._commands.import_ import _out_path, _write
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


def register(import_subparsers) -> None:
    """Add ``imucal`` to the format sub-parsers of ``kfjax import`` (once: a second call, e.g.
    from two merged call sites, adds nothing)."""
    if "imucal" in getattr(import_subparsers, "choices", {}):
        return
    p = import_subparsers.add_parser(
        "imucal", help="imucal Ferraris session CSV (6 static poses + 3 turns, MEMS)",
        description="Import an imucal Ferraris calibration session: the session CSV with its "
        "section-list JSON (--session-list), or an annotated CSV whose 'part' column labels the "
        "rows. Static poses (x_p, x_a, y_p, y_a, z_p, z_a) become static segments with their "
        "nominal roll/pitch (heading unknown), turns (x_rot, y_rot, z_rot) rotation segments. "
        "Columns are deg/s and m/s^2 unless nominal scales of raw counts are given.",
        epilog=_EPILOG)
    p.add_argument("input", metavar="IN.csv", help="imucal session CSV (.csv or .csv.gz)")
    p.add_argument("--out", required=True, metavar="OUT.mcap",
                   help="native kfjax MCAP file to write (atomically)")
    p.add_argument("--samples-per-message", type=int, default=1000, metavar="N",
                   help="samples per MCAP message block (default 1000)")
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
    p.set_defaults(func=run)
