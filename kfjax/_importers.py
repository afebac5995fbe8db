"""Importers for the IMU formats users have: PSINS ``.imu`` text and CSV.

Both return a validated :class:`ImuLog` (SI units, body axes RFU) and never modify the input file.

PSINS ``.imu`` (Gongmin Yan's PSINS toolbox, ``imufile.m``): lines starting with ``%`` are
comments; then three header lines

1. ``pitch0 roll0 yaw0`` (deg), ``VE0 VN0 VU0`` (m/s)  (PSINS attitude order, yaw
   counter-clockwise from north, so heading = -yaw);
2. ``lat0 lon0`` (deg), ``h0`` (m), ``t0`` (s), ``ts`` (ms), ``g`` (m/s^2);
3. scale factors ``gf_x gf_y gf_z`` (arcsec per count), ``af_x af_y af_z`` (micro-g*s per count);

then rows of integer counts ``gx gy gz ax ay az`` (angle and velocity increments), optionally a 7th
column of sampling-time dither in microseconds.  ``dtheta[rad] = count * gf * arcsec`` and
``dv[m/s] = count * af * 1e-6 * g`` (g from the header, as PSINS does).  Time stamps follow
``imufile.m`` ("t0+ts = sampling time of the first IMU record"): sample k (0-based) is the increment
over ``(t0 + k ts, t0 + (k+1) ts]`` and carries ``t_s[k] = t0 + (k+1) ts`` (plus the accumulated
dither).  The header attitude becomes one static :class:`Segment` over the whole log with nominal
roll, pitch and heading, and ``log.extra["initial_attitude"] = "coarse"`` (it is the recorder's
rough guess, e.g. yaw -90.6 deg for ``lasergyro.imu``).  Body frame RFU, as PSINS.

CSV: one header row of column names, then numbers (``,`` ``;`` or tab separated).  The caller
states the columns, the units and the sample kind; nothing is guessed silently except the column
names when they are the common ``gyr_x``/``gyro_x``/``gx`` ... and ``acc_x``/``accel_x``/``ax``
(the choice is reported in ``log.extra``).
"""

from __future__ import annotations

import csv
import io
import math
import os
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from ._data import ImuLog, Segment
from ._errors import ConfigError, DataError, FormatError
from ._units import ARCSEC, DEG, DEG_PER_H, DEG_PER_S, G0_M_PER_S2
from ._validate import validate_log

#: Milliseconds, microseconds, nanoseconds to seconds.
MS_S = 1e-3
US_S = 1e-6
NS_S = 1e-9
#: "micro" prefix (PSINS accelerometer scale in micro-g*s per count).
MICRO = 1e-6

#: Gyro units: name -> (factor to SI, sample kind).
GYRO_UNITS: dict[str, tuple[float, str]] = {
    "rad/s": (1.0, "rate"),
    "deg/s": (DEG_PER_S, "rate"),
    "deg/h": (DEG_PER_H, "rate"),
    "rad": (1.0, "increment"),
    "deg": (DEG, "increment"),
}
#: Accelerometer units: name -> (factor to SI, sample kind).  "g" is G0_M_PER_S2 (PSINS g0).
ACCEL_UNITS: dict[str, tuple[float, str]] = {
    "m/s^2": (1.0, "rate"),
    "m/s2": (1.0, "rate"),
    "m/s**2": (1.0, "rate"),
    "g": (G0_M_PER_S2, "rate"),
    "m/s": (1.0, "increment"),
}
TIME_UNITS: dict[str, float] = {"s": 1.0, "ms": MS_S, "us": US_S, "ns": NS_S}

#: Rotations from other body frames to RFU: ``v_rfu = M @ v_frame``.
BODY_FRAME_TO_RFU: dict[str, np.ndarray] = {
    "RFU": np.eye(3),
    # FRD: x Forward, y Right, z Down  ->  RFU = (y, x, -z)
    "FRD": np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]),
    # FLU: x Forward, y Left, z Up     ->  RFU = (-y, x, z)
    "FLU": np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
}

_AUTO_GYRO = (("gyr_x", "gyr_y", "gyr_z"), ("gyro_x", "gyro_y", "gyro_z"), ("gx", "gy", "gz"),
              ("wx", "wy", "wz"))
_AUTO_ACCEL = (("acc_x", "acc_y", "acc_z"), ("accel_x", "accel_y", "accel_z"),
               ("ax", "ay", "az"), ("fx", "fy", "fz"))


def to_rfu(vectors: np.ndarray, body_frame: str) -> np.ndarray:
    """Rotate (N, 3) body-axis vectors from ``body_frame`` ("RFU", "FRD", "FLU") to RFU."""
    key = str(body_frame).upper()
    if key not in BODY_FRAME_TO_RFU:
        raise ConfigError(f"unknown body frame {body_frame!r}: use one of "
                          f"{', '.join(BODY_FRAME_TO_RFU)}")
    return np.asarray(vectors, dtype=np.float64) @ BODY_FRAME_TO_RFU[key].T


# ---------------------------------------------------------------------------------- PSINS


def _header_numbers(line: str, src: str, lineno: int, what: str) -> list[float]:
    try:
        vals = [float(v) for v in line.split()]
    except ValueError:
        raise FormatError(f"{src}: line {lineno}: PSINS header line ({what}) is not numbers: "
                          f"{line[:60]!r}; is this a PSINS .imu file?") from None
    if len(vals) not in (6, 7):
        raise FormatError(f"{src}: line {lineno}: PSINS header line ({what}) has {len(vals)} "
                          "numbers, expected 6 (or 7 with dither); is this a PSINS .imu file?")
    return vals


def import_psins(path: str | os.PathLike) -> ImuLog:
    """Read a PSINS ``.imu`` text log (format in the module docstring) into a validated log.

    Returns increments (``kind="increment"``: rad and m/s per sample) at ``1/ts`` Hz, body frame
    RFU, site from header line 2, one static segment with the header's coarse attitude.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    raw = path.read_bytes()
    if not raw.strip():
        raise FormatError(f"{src}: file is empty; give a PSINS .imu log")
    if b"\x00" in raw[:4096]:
        raise FormatError(f"{src}: binary file, not PSINS .imu text (an MCAP file needs the "
                          ".mcap suffix)")
    lines = raw.decode("utf-8", errors="replace").splitlines()
    header: list[tuple[int, str]] = []
    body_start = len(lines)
    for i, line in enumerate(lines):
        s = line.strip()
        if not s or s.startswith("%"):
            continue
        header.append((i + 1, s))
        if len(header) == 3:
            body_start = i + 1
            break
    if len(header) < 3:
        raise FormatError(f"{src}: fewer than 3 PSINS header lines; is this a PSINS .imu file?")
    att = _header_numbers(header[0][1], src, header[0][0], "pitch roll yaw VE VN VU")
    site = _header_numbers(header[1][1], src, header[1][0], "lat lon h t0 ts g")
    scales = _header_numbers(header[2][1], src, header[2][0], "gf_xyz af_xyz")
    pitch0, roll0, yaw0, ve0, vn0, vu0 = att[:6]
    lat_deg, lon_deg, h_m, t0_s, ts_ms, g_hdr = site[:6]
    gf = np.asarray(scales[0:3])
    af = np.asarray(scales[3:6])
    if not (math.isfinite(ts_ms) and ts_ms > 0):
        raise FormatError(f"{src}: line {header[1][0]}: sampling interval {ts_ms} ms must be "
                          "positive; fix the PSINS header")
    if not (math.isfinite(g_hdr) and g_hdr > 0):
        raise FormatError(f"{src}: line {header[1][0]}: g = {g_hdr} m/s^2 must be positive; "
                          "fix the PSINS header")
    ts_s = ts_ms * MS_S

    body = "\n".join(lines[body_start:])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # numpy warns on an empty body; handled below
            data = np.loadtxt(io.StringIO(body), dtype=np.float64, comments="%", ndmin=2)
    except ValueError as exc:
        msg = " ".join(str(exc).split())
        raise FormatError(f"{src}: PSINS data rows are not all numbers with the same column "
                          f"count ({msg}; row numbers count after the header, line "
                          f"{body_start} of the file); repair or cut the bad rows") from None
    if data.size == 0:
        raise DataError(f"{src}: PSINS log has a header but no samples (empty)")
    if data.shape[1] not in (6, 7):
        raise FormatError(f"{src}: PSINS data rows have {data.shape[1]} columns, expected 6 "
                          "(gx gy gz ax ay az) or 7 (with time dither)")
    n = data.shape[0]
    dtheta = data[:, 0:3] * (gf * ARCSEC)
    dv = data[:, 3:6] * (af * MICRO * g_hdr)
    t = t0_s + np.arange(1, n + 1, dtype=np.float64) * ts_s
    if data.shape[1] == 7:
        t = t + np.cumsum(data[:, 6]) * US_S
    heading = (-yaw0) % 360.0
    seg = Segment(name="static", kind="static", start_s=float(t0_s), end_s=float(t[-1]),
                  roll_deg=float(roll0), pitch_deg=float(pitch0), heading_deg=float(heading))
    extra = {
        "importer": "psins",
        "source_file": path.name,
        "initial_attitude": "coarse",
        "psins_header": {
            "pitch0_deg": pitch0, "roll0_deg": roll0, "yaw0_deg": yaw0,
            "vel0_enu_m_per_s": [ve0, vn0, vu0], "t0_s": t0_s, "ts_ms": ts_ms,
            "g_m_per_s2": g_hdr, "gyro_scale_arcsec": gf.tolist(),
            "accel_scale_ug_s": af.tolist(),
        },
    }
    log = ImuLog(t_s=t, gyro=dtheta, accel=dv, kind="increment", rate_hz=1.0 / ts_s,
                 latitude_rad=lat_deg * DEG, longitude_rad=lon_deg * DEG, height_m=h_m,
                 segments=(seg,), source=src, body_frame="RFU", extra=extra)
    return validate_log(log)


# ------------------------------------------------------------------------------------ CSV


def _parse_columns(columns, names: list[str], src: str) -> tuple[list[str], list[str], str]:
    def pick(spec, what):
        if isinstance(spec, str):
            spec = [c.strip() for c in spec.split(",") if c.strip()]
        spec = list(spec)
        if len(spec) != 3:
            raise ConfigError(f"{what} columns: expected 3 names (x,y,z), got {spec!r}")
        return [str(c) for c in spec]

    if columns is None:
        lower = {n.lower(): n for n in names}
        gy = next((c for c in _AUTO_GYRO if all(x in lower for x in c)), None)
        ac = next((c for c in _AUTO_ACCEL if all(x in lower for x in c)), None)
        if gy is None or ac is None:
            raise ConfigError(f"{src}: cannot tell the gyro/accel columns from the header "
                              f"{names}: give --gyro-columns a,b,c --accel-columns a,b,c")
        return [lower[c] for c in gy], [lower[c] for c in ac], "auto"
    if isinstance(columns, str):
        parts = {}
        for item in columns.split(";"):
            if "=" not in item:
                raise ConfigError(f"columns {columns!r}: expected 'gyro=a,b,c;accel=d,e,f'")
            k, v = item.split("=", 1)
            parts[k.strip()] = v
        columns = parts
    if not isinstance(columns, Mapping) or "gyro" not in columns or "accel" not in columns:
        raise ConfigError(f"columns must map 'gyro' and 'accel' to 3 column names each, got "
                          f"{columns!r}")
    return pick(columns["gyro"], "gyro"), pick(columns["accel"], "accel"), "given"


def _unit(table: dict, unit: str, what: str) -> tuple[float, str]:
    key = str(unit).strip()
    if key not in table:
        raise ConfigError(f"unknown {what} unit {unit!r}: use one of {', '.join(table)}")
    return table[key]


def import_csv(
    path: str | os.PathLike,
    *,
    columns: Mapping[str, Sequence[str] | str] | str | None = None,
    gyro_unit: str,
    accel_unit: str,
    sample_kind: str | None = None,
    rate_hz: float | None = None,
    latitude_deg: float | None = None,
    longitude_deg: float = 0.0,
    height_m: float = 0.0,
    time_column: str | None = None,
    time_unit: str = "s",
    body_frame: str = "RFU",
    delimiter: str | None = None,
) -> ImuLog:
    """Read IMU samples from a CSV file with a header row into a validated log.

    **Arguments:**

    - ``columns``: ``{"gyro": [x, y, z], "accel": [x, y, z]}`` (names or ``"a,b,c"`` strings), or
      ``"gyro=a,b,c;accel=d,e,f"``; ``None`` picks the common names (``gyr_x``, ``acc_x``, ...).
    - ``gyro_unit``: ``rad/s``, ``deg/s``, ``deg/h`` (rates) or ``rad``, ``deg`` (increments).
    - ``accel_unit``: ``m/s^2``, ``g`` (rates, g = ``G0_M_PER_S2``) or ``m/s`` (increments).
    - ``sample_kind``: ``"rate"`` or ``"increment"``; must agree with the units (``None``: from
      the units).
    - ``rate_hz``: nominal sample rate (Hz).  Required without a time column; with one it
      defaults to the time column's rate (mean interval over the samples without gaps).
    - ``latitude_deg`` (required), ``longitude_deg``, ``height_m``: the static site.
    - ``time_column``/``time_unit`` (``s``, ``ms``, ``us``, ``ns``): time stamps, taken as the end
      of each sample interval.  Without a time column ``t_s[k] = (k + 1) / rate_hz``.
    - ``body_frame``: the file's body axes, ``RFU``, ``FRD`` or ``FLU``; converted to RFU.
    - ``delimiter``: column separator (default: guessed from the header among ``,`` ``;`` tab).
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    g_fac, g_kind = _unit(GYRO_UNITS, gyro_unit, "gyro")
    a_fac, a_kind = _unit(ACCEL_UNITS, accel_unit, "accel")
    if g_kind != a_kind:
        raise ConfigError(f"gyro unit {gyro_unit!r} is a {g_kind} unit but accel unit "
                          f"{accel_unit!r} is a {a_kind} unit: give matching units")
    if sample_kind is None:
        sample_kind = g_kind
    if sample_kind not in ("rate", "increment"):
        raise ConfigError(f"sample kind {sample_kind!r}: use 'rate' or 'increment'")
    if sample_kind != g_kind:
        raise ConfigError(f"--kind {sample_kind} but the units {gyro_unit!r}/{accel_unit!r} are "
                          f"{g_kind} units: for rates use rad/s|deg/s|deg/h and m/s^2|g, for "
                          "increments rad|deg and m/s")
    if latitude_deg is None:
        raise FormatError(f"{src}: latitude is missing: the Earth-rate and gravity models need "
                          "the site; give --latitude-deg (latitude_deg=...)")
    frame = str(body_frame).upper()
    if frame not in BODY_FRAME_TO_RFU:
        raise ConfigError(f"unknown body frame {body_frame!r}: use one of "
                          f"{', '.join(BODY_FRAME_TO_RFU)}")
    if time_column is not None and time_unit not in TIME_UNITS:
        raise ConfigError(f"unknown time unit {time_unit!r}: use one of {', '.join(TIME_UNITS)}")

    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        first = f.readline()
        if not first.strip():
            raise FormatError(f"{src}: CSV file is empty (no header row)")
        if delimiter is None:
            counts = {d: first.count(d) for d in (",", ";", "\t")}
            delimiter = max(counts, key=counts.get)
            if counts[delimiter] == 0:
                raise FormatError(f"{src}: the first line has no ',', ';' or tab: not a CSV file "
                                  "with a header row")
        names = [c.strip() for c in next(csv.reader([first], delimiter=delimiter))]
        gyro_cols, accel_cols, how = _parse_columns(columns, names, src)
        wanted = gyro_cols + accel_cols + ([time_column] if time_column is not None else [])
        missing = [c for c in wanted if c not in names]
        if missing:
            raise ConfigError(f"{src}: column(s) {missing} not in the CSV header {names}")
        idx = [names.index(c) for c in wanted]
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # empty body warning; handled below
                data = np.loadtxt(f, dtype=np.float64, delimiter=delimiter, usecols=idx,
                                  ndmin=2)
        except ValueError as exc:
            msg = " ".join(str(exc).split())
            raise FormatError(f"{src}: CSV values are not all numbers ({msg}; rows count from "
                              "the first line after the header); repair or cut the bad rows, "
                              "write NaN for missing values") from None
    if data.shape[0] == 0:
        raise DataError(f"{src}: CSV has a header but no samples (empty)")

    gyro = to_rfu(data[:, 0:3] * g_fac, frame)
    accel = to_rfu(data[:, 3:6] * a_fac, frame)
    n = data.shape[0]
    if time_column is not None:
        t = data[:, 6] * TIME_UNITS[time_unit]
        if rate_hz is None:
            d = np.diff(t)
            good = np.isfinite(d) & (d > 0)
            if n < 2 or not good.any():
                raise FormatError(f"{src}: cannot infer the sample rate from time column "
                                  f"{time_column!r}: give --rate-hz")
            med = float(np.median(d[good]))
            ok = good & (d < 1.5 * med)
            rate_hz = 1.0 / float(np.mean(d[ok]))
            rate_from = "time column"
        else:
            rate_from = "given"
    else:
        if rate_hz is None:
            raise FormatError(f"{src}: no time column and no sample rate: give --rate-hz (or "
                              "--time-column)")
        rate_from = "given"
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"sample rate {rate_hz} Hz must be positive")
    if time_column is None:
        t = np.arange(1, n + 1, dtype=np.float64) / rate_hz
    extra = {
        "importer": "csv",
        "source_file": path.name,
        "csv_columns": {"gyro": gyro_cols, "accel": accel_cols, "time": time_column,
                        "chosen": how},
        "csv_units": {"gyro": gyro_unit, "accel": accel_unit, "time": time_unit},
        "csv_body_frame": frame,
        "rate_from": rate_from,
    }
    log = ImuLog(t_s=t, gyro=gyro, accel=accel, kind=sample_kind, rate_hz=rate_hz,
                 latitude_rad=float(latitude_deg) * DEG, longitude_rad=float(longitude_deg) * DEG,
                 height_m=float(height_m), source=src, body_frame="RFU", extra=extra)
    return validate_log(log)
