"""Importers for the IMU formats users have: PSINS ``.imu`` text, CSV and NumPy ``.npz``.

(ROS 2 ``sensor_msgs/msg/Imu`` MCAP is in :mod:`kfjax.io.ros2`.)  All return a validated
:class:`ImuLog` (SI units, body axes RFU) and never modify the input file.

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
(the choice is reported in ``log.extra``).  Lines starting with ``#`` before the header row are
comments (when the line after them is numbers, the last of them is the header row, as
``numpy.savetxt(header=...)`` writes it); a comment line ``# kfjax-metadata: {JSON}`` (written by
``kfjax export csv``) supplies the site, the sample rate and the segments when the caller does not
give them, and the units and body frame it states must agree with the caller's.

Mistakes the importers catch (each a one-line :class:`DataError`/:class:`FormatError` naming the
fix; the units themselves are checked by :mod:`kfjax.io.validate`):

* time stamps that step at no IMU's rate (below :data:`MIN_RATE_HZ`, 5 Hz, or above
  :data:`MAX_RATE_HZ`, 100 kHz, in the stated ``time_unit``): ms, us or ns read as s ("the
  stamps step 15.625 s (0.064 Hz, read in s) ...: they look like ms (64 Hz): give --time-unit
  ms").  Nothing is converted silently.  (A log that really is that slow: leave the time column
  out and give ``rate_hz``);
* a stated ``rate_hz`` that the stamps disagree with (more than 1 %, gaps left out): one line
  naming both rates (and the time unit that reconciles them, if one does);
* swapped gyro and accelerometer columns (CSV) or arrays (npz): the accelerometer channel far
  from gravity while the gyro channel's numbers, read in the accelerometer's unit, are near it;
* a field that is blank, not a number, or missing from a short row (CSV), or a PSINS row that is
  not numbers or has another column count: the file line (from 1, as an editor counts) and the
  column (from 1, with its name).  A blank field is refused like NaN is (kfjax never fills in
  values): fill it in or cut the log; a sample the validation refuses names its file line too.

NumPy ``.npz`` (read with ``np.load(allow_pickle=False)``: no pickled objects): arrays ``gyro`` and
``accel`` of shape (N, 3) (required), ``t_s`` of shape (N,) (optional: without it
``t_s[k] = (k + 1) / rate_hz``), and optional 0-d (scalar) entries ``rate_hz``, ``kind``
("rate"/"increment"), ``latitude_deg``, ``longitude_deg``, ``height_m``, ``gyro_unit``,
``accel_unit``, ``time_unit``, ``body_frame`` (the same names and values as the keyword arguments
of :func:`import_npz`) and ``segments_json`` (JSON text: a list of :class:`Segment` dicts).  A
keyword argument given together with a different file entry is an error (never a silent choice);
other entries are ignored and listed in ``log.extra``.
"""

from __future__ import annotations

import csv
import io
import itertools
import json
import math
import os
import re
import warnings
from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np

from kfjax.core.errors import ConfigError, DataError, FormatError
from kfjax.core.units import ARCSEC, DEG, DEG_PER_H, DEG_PER_S, G0_M_PER_S2
from kfjax.io.data import ImuLog, Segment
from kfjax.io.frames import body_frame_key, to_rfu
from kfjax.io.json_record import json_object
from kfjax.io.validate import RATE_TOLERANCE, validate_log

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


_AUTO_GYRO = (("gyr_x", "gyr_y", "gyr_z"), ("gyro_x", "gyro_y", "gyro_z"), ("gx", "gy", "gz"),
              ("wx", "wy", "wz"))
_AUTO_ACCEL = (("acc_x", "acc_y", "acc_z"), ("accel_x", "accel_y", "accel_z"),
               ("ax", "ay", "az"), ("fx", "fy", "fz"))


def rate_from_stamps(t: np.ndarray, what: str) -> float:
    """Sample rate (Hz) from time stamps (s): one over the mean of the positive intervals below
    1.5 times their median (gaps left out; jitter averaged).  ``what`` names the stamps in the
    error raised when there are fewer than two usable stamps."""
    d = np.diff(np.asarray(t, np.float64))
    good = np.isfinite(d) & (d > 0)
    if not good.any():
        raise FormatError(f"{what}: cannot infer the sample rate from the time stamps: give "
                          "--rate-hz")
    med = float(np.median(d[good]))
    return 1.0 / float(np.mean(d[good & (d < 1.5 * med)]))


#: Sample rates an IMU log can have (Hz).  Time stamps that step slower or faster are in another
#: unit (ms, us or ns read as s ...): refused, naming the unit that gives a rate in
#: :data:`LIKELY_RATE_HZ`.  (A log that really is slower: drop the time column, give --rate-hz.)
MIN_RATE_HZ = 5.0
MAX_RATE_HZ = 100_000.0
LIKELY_RATE_HZ = (5.0, 20_000.0)


def _other_time_units(rate: float, time_unit: str, stated: float | None) -> list[tuple[str, float]]:
    """The time units other than ``time_unit`` under which stamps that step at ``rate`` Hz (read
    in ``time_unit``) give a likely IMU rate (or the ``stated`` rate, within
    :data:`~kfjax.io.validate.RATE_TOLERANCE`): ``(unit, rate)``, best first."""
    rates = [(unit, rate * TIME_UNITS[time_unit] / fac) for unit, fac in TIME_UNITS.items()
             if unit != time_unit]
    if stated is not None:
        match = [(u, r) for u, r in rates if abs(r / stated - 1.0) <= RATE_TOLERANCE]
        if match:
            return match
    return [(u, r) for u, r in rates if LIKELY_RATE_HZ[0] <= r <= LIKELY_RATE_HZ[1]]


def _times_and_rate(t, rate_hz, n: int, *, stamps: str, stamps_label: str, stated_label: str,
                    missing: str, time_unit: str = "s", stated_name: str | None = None):
    """``(t_s, rate_hz, rate_from)`` of an import: the stamps ``t`` (s, or None) and a stated
    ``rate_hz`` (or None).  Without a stated rate it comes from the stamps
    (:func:`rate_from_stamps`, ``stamps`` naming them in errors; ``rate_from = stamps_label``),
    with one it is kept (``stated_label``); neither is the error ``missing``.  Without stamps the
    times are ``k / rate_hz``, k = 1..n.

    With stamps, their rate must be an IMU's (:data:`MIN_RATE_HZ` to :data:`MAX_RATE_HZ`; else
    they are in another unit than ``time_unit``: a :class:`DataError` naming ``--time-unit``)
    and agree with a stated rate (``stated_name``, e.g. "--rate-hz 100") within
    :data:`~kfjax.io.validate.RATE_TOLERANCE` (else one line naming both rates)."""
    if rate_hz is None:
        if t is None:
            raise FormatError(missing)
        rate_hz, rate_from = rate_from_stamps(t, stamps), stamps_label
        _check_stamp_rate(rate_hz, None, stamps, time_unit, stated_name)
    else:
        rate_from = stated_label
        rate_hz = float(rate_hz)
        if t is not None and math.isfinite(rate_hz) and rate_hz > 0:
            try:
                from_stamps = rate_from_stamps(t, stamps)
            except FormatError:  # no usable intervals: the validation names the bad stamps
                from_stamps = None
            if from_stamps is not None:
                _check_stamp_rate(from_stamps, rate_hz, stamps, time_unit, stated_name)
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"sample rate {rate_hz} Hz must be positive")
    if t is None:
        t = np.arange(1, n + 1, dtype=np.float64) / rate_hz
    return t, rate_hz, rate_from


def _check_stamp_rate(rate: float, stated: float | None, stamps: str, time_unit: str,
                      stated_name: str | None) -> None:
    """Refuse stamps that step at no IMU's rate, or at another rate than the ``stated`` one."""
    step = f"the stamps step {1.0 / rate:.6g} s ({rate:.6g} Hz, read in {time_unit})"

    def unit_fix(others):
        if not others:
            return ""
        unit, r = others[0]
        return (f"they look like {unit} ({r:.6g} Hz): give --time-unit {unit}"
                + (f" (or {' or '.join(u for u, _ in others[1:])})" if others[1:] else ""))

    if not (MIN_RATE_HZ <= rate <= MAX_RATE_HZ):
        raise DataError(f"{stamps}: {step}, not an IMU rate ({MIN_RATE_HZ:g} Hz to "
                        f"{MAX_RATE_HZ:g} Hz): "
                        + (unit_fix(_other_time_units(rate, time_unit, stated))
                           or "check --time-unit (s, ms, us, ns)"))
    if stated is not None and abs(rate / stated - 1.0) > RATE_TOLERANCE:
        name = stated_name or f"the stated rate {stated:g} Hz"
        opt = "--rate-hz" if name.startswith("--rate-hz") else "that rate"
        match = [(u, r) for u, r in _other_time_units(rate, time_unit, stated)
                 if abs(r / stated - 1.0) <= RATE_TOLERANCE]
        raise DataError(f"{stamps}: {name} disagrees with the stamps, which step "
                        f"{1.0 / rate:.6g} s ({rate:.6g} Hz): "
                        + (unit_fix(match) or f"drop {opt} (the rate then comes from the "
                           "stamps) or give the rate they show"))


def _check_not_swapped(src: str, gyro_raw, accel_raw, g_fac: float, a_fac: float, kind: str,
                       rate_hz: float, fix: str) -> None:
    """Refuse gyro and accelerometer channels that are each other's: the accelerometer channel
    far from gravity (< 0.5 g) while the gyro channel's numbers, read in the accelerometer's
    unit, are near it (0.5 g to 2 g).  Correct data never get here (their accelerometer reads
    gravity), so no real log is refused by it; ``fix`` says what to give instead."""
    per_s = rate_hz if kind == "increment" else 1.0
    g = G0_M_PER_S2

    def med(x, fac):
        x = np.asarray(x, dtype=np.float64)
        with np.errstate(over="ignore", invalid="ignore"):
            norms = np.sqrt(np.einsum("ij,ij->i", x, x)) * (fac * per_s)
        norms = norms[np.isfinite(norms)]
        return float(np.median(norms)) if norms.size else math.nan

    f_accel = med(accel_raw, a_fac)
    if not (f_accel < 0.5 * g):
        return
    f_gyro = med(gyro_raw, a_fac)
    if 0.5 * g <= f_gyro <= 2.0 * g:
        raise DataError(f"{src}: the accelerometer channel reads {f_accel:.3g} m/s^2 (near 0, "
                        f"like a gyro) and the gyro channel's numbers, read in the "
                        f"accelerometer's unit, {f_gyro:.4g} m/s^2 (like gravity): the gyro and "
                        f"accelerometer columns are swapped? {fix}")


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
        raise FormatError(_bad_psins_row(lines, body_start, exc, src)) from None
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
    body_lines = lines[body_start:]
    return validate_log(log, line_of=_line_locator(
        lambda: ((body_start + 1 + j, text) for j, text in enumerate(body_lines)), "%"))


def _bad_psins_row(lines: list[str], body_start: int, exc: Exception, src: str) -> str:
    """The one-line message for the first PSINS data row :func:`numpy.loadtxt` could not read:
    its file line (from 1) and what is wrong."""
    ncols = None
    for j, text in enumerate(lines[body_start:]):
        fields = text.split("%", 1)[0].split()
        if not fields:
            continue
        lineno = body_start + 1 + j
        for c, v in enumerate(fields, start=1):
            try:
                float(v)
            except ValueError:
                return (f"{src}: line {lineno}: PSINS data rows are not all numbers: column {c} "
                        f"is {v[:40]!r}; repair or cut that row")
        if ncols is None:
            ncols = len(fields)
        elif len(fields) != ncols:
            return (f"{src}: line {lineno}: PSINS data rows are not all numbers with the same "
                    f"column count: {len(fields)} numbers, the rows before have {ncols}; repair "
                    "or cut that row")
    msg = " ".join(str(exc).split())
    return (f"{src}: PSINS data rows are not all numbers with the same column count ({msg}); "
            "repair or cut the bad rows")


# ------------------------------------------------------------------------------------ CSV

#: Comment line prefix that carries kfjax's own metadata (JSON) in an exported CSV.
CSV_METADATA_PREFIX = "# kfjax-metadata:"
#: At most this many leading ``#`` lines are read as comments (hostile files are bounded).
MAX_CSV_COMMENT_LINES = 1000
_MAX_CSV_METADATA_CHARS = 1 << 20


def _numbered_file_lines(path: Path, first_line: int):
    """``(line number, text)`` of the lines of ``path`` from line ``first_line`` on (lines count
    from 1, as an editor shows them)."""
    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        for lineno, text in enumerate(f, start=1):
            if lineno >= first_line:
                yield lineno, text


def _line_locator(numbered_lines, comment: str):
    """``line_of(k)``: the file line (from 1) of data row ``k`` (from 0, the sample index), where
    ``numbered_lines()`` yields ``(line number, text)`` of the body and lines that are blank or
    comments (from ``comment`` on) hold no row, as :func:`numpy.loadtxt` reads them.  Scans the
    file only when a message needs a line."""
    def line_of(k: int) -> int | None:
        i = -1
        for lineno, text in numbered_lines():
            if text.split(comment, 1)[0].strip():
                i += 1
                if i == k:
                    return lineno
        return None

    return line_of


def _bad_csv_row(path: Path, first_line: int, delimiter: str, names: list[str], idx: list[int],
                 exc: Exception, src: str) -> str:
    """The one-line message for the first CSV row :func:`numpy.loadtxt` could not read: its file
    line and column (both from 1, with the column's name) and what is wrong.  A blank field is
    refused like NaN (never filled in), and the message says so."""
    for lineno, text in _numbered_file_lines(path, first_line):
        body = text.split("#", 1)[0].rstrip("\r\n")
        if not body.strip():
            continue
        fields = body.split(delimiter)
        for i in idx:
            col = f"column {i + 1} ({names[i]!r})"
            if i >= len(fields):
                return (f"{src}: line {lineno} has {len(fields)} fields but the header has "
                        f"{len(names)}: {col} is missing; repair or cut that row")
            v = fields[i].strip()
            if not v:
                return (f"{src}: line {lineno}, {col} is blank: a missing value is refused, as "
                        "NaN is: fill it in (interpolate) or cut the log before or after that "
                        "line")
            try:
                float(v)
            except ValueError:
                return (f"{src}: line {lineno}, {col} is {v[:40]!r}, not a number: repair or "
                        "cut that row")
    msg = " ".join(str(exc).split())
    return f"{src}: CSV values are not all numbers ({msg}): repair or cut the bad rows"


def _is_numeric_row(line: str) -> bool:
    """True when ``line`` is separated numbers only (a data row, not a header row)."""
    parts = [v for v in re.split(r"[,;\t ]+", line.strip()) if v]
    try:
        [float(v) for v in parts]
    except ValueError:
        return False
    return bool(parts)


def _csv_file_metadata(comments: list[str], src: str) -> dict:
    """The JSON object of a ``# kfjax-metadata:`` comment line ({} when there is none)."""
    for line in comments:
        if line.startswith(CSV_METADATA_PREFIX):
            text = line[len(CSV_METADATA_PREFIX):].strip()
            return json_object(text, f"{src}: the kfjax-metadata comment",
                               limit=_MAX_CSV_METADATA_CHARS, unit="characters",
                               fix="delete that line or re-export the file",
                               too_large_fix="delete that line")
    return {}


def _meta_float(meta: dict, key: str, src: str, default: float | None = None) -> float:
    v = meta.get(key, default)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{src}: kfjax-metadata {key!r} = {v!r} is not a number; fix or delete "
                          "that comment line")
    return float(v)


def _meta_segments(meta: dict, src: str) -> tuple[Segment, ...]:
    raw = meta.get("segments", [])
    try:
        return tuple(Segment.from_dict(d) for d in raw)
    except (TypeError, AttributeError) as exc:
        raise FormatError(f"{src}: kfjax-metadata segments are malformed ({exc}); fix or delete "
                          "that comment line") from None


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
    longitude_deg: float | None = None,
    height_m: float | None = None,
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
    - ``latitude_deg`` (required), ``longitude_deg``, ``height_m`` (default 0): the static
      site.  ``None`` takes the value from a ``# kfjax-metadata:`` comment line when the file
      has one (``kfjax export csv`` writes it), as for ``rate_hz``.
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
    frame = body_frame_key(body_frame)
    if time_column is not None and time_unit not in TIME_UNITS:
        raise ConfigError(f"unknown time unit {time_unit!r}: use one of {', '.join(TIME_UNITS)}")

    with open(path, newline="", encoding="utf-8", errors="replace") as f:
        first = f.readline()
        comments: list[str] = []
        while first.startswith("#") and len(comments) < MAX_CSV_COMMENT_LINES:
            comments.append(first)
            first = f.readline()
        if not first.strip() and not comments:
            raise FormatError(f"{src}: CSV file is empty (no header row)")
        file_meta = _csv_file_metadata(comments, src)
        body_lines = f
        first_data_line = len(comments) + 2  # lines count from 1, as an editor shows them
        if comments and _is_numeric_row(first) and not comments[-1].startswith(
                CSV_METADATA_PREFIX):
            # numpy.savetxt(header=...) style: the header row is the last '#' line
            body_lines = itertools.chain([first], f)
            first = comments[-1].lstrip("#").strip()
            first_data_line -= 1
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
                data = np.loadtxt(body_lines, dtype=np.float64, delimiter=delimiter,
                                  usecols=idx, ndmin=2)
        except ValueError as exc:
            raise FormatError(_bad_csv_row(path, first_data_line, delimiter, names, idx, exc,
                                           src)) from None
    line_of = _line_locator(lambda: _numbered_file_lines(path, first_data_line), "#")
    if data.shape[0] == 0:
        raise DataError(f"{src}: CSV has a header but no samples (empty)")

    from_file = []
    for key, given, stated in (("gyro_unit", gyro_unit, file_meta.get("gyro_unit")),
                               ("accel_unit", accel_unit, file_meta.get("accel_unit")),
                               ("sample_kind", sample_kind, file_meta.get("sample_kind"))):
        if stated is not None and stated != given:
            raise ConfigError(f"{src}: its kfjax-metadata comment says {key} {stated!r} but "
                              f"{given!r} was given: state the file's own units and kind")
    if file_meta.get("body_frame") not in (None, frame):
        raise ConfigError(f"{src}: its kfjax-metadata comment says body frame "
                          f"{file_meta['body_frame']!r} but --body-frame {frame} was given: use "
                          f"--body-frame {file_meta['body_frame']}")
    if latitude_deg is None and file_meta.get("latitude_deg") is not None:
        latitude_deg = _meta_float(file_meta, "latitude_deg", src)
        from_file.append("latitude_deg")
    if latitude_deg is None:
        raise FormatError(f"{src}: latitude is missing: the Earth-rate and gravity models need "
                          "the site; give --latitude-deg (latitude_deg=...)")
    if longitude_deg is None:
        longitude_deg = _meta_float(file_meta, "longitude_deg", src, 0.0)
        from_file += ["longitude_deg"] if "longitude_deg" in file_meta else []
    if height_m is None:
        height_m = _meta_float(file_meta, "height_m", src, 0.0)
        from_file += ["height_m"] if "height_m" in file_meta else []
    if rate_hz is None and file_meta.get("rate_hz") is not None:
        rate_hz = _meta_float(file_meta, "rate_hz", src)
        from_file.append("rate_hz")
    segments = _meta_segments(file_meta, src)

    gyro = to_rfu(data[:, 0:3] * g_fac, frame)
    accel = to_rfu(data[:, 3:6] * a_fac, frame)
    n = data.shape[0]
    t, rate_hz, rate_from = _times_and_rate(
        None if time_column is None else data[:, 6] * TIME_UNITS[time_unit], rate_hz, n,
        stamps=f"{src}: time column {time_column!r}", stamps_label="time column",
        stated_label="file metadata" if "rate_hz" in from_file else "given",
        missing=f"{src}: no time column and no sample rate: give --rate-hz (or --time-column)",
        time_unit=time_unit,
        stated_name=(f"the kfjax-metadata rate_hz {rate_hz:g} Hz" if "rate_hz" in from_file
                     else None if rate_hz is None else f"--rate-hz {float(rate_hz):g}"))
    _check_not_swapped(src, data[:, 0:3], data[:, 3:6], g_fac, a_fac, sample_kind, rate_hz,
                       f"give --gyro-columns {','.join(accel_cols)} --accel-columns "
                       f"{','.join(gyro_cols)}")
    extra = {
        "importer": "csv",
        "source_file": path.name,
        "csv_columns": {"gyro": gyro_cols, "accel": accel_cols, "time": time_column,
                        "chosen": how},
        "csv_units": {"gyro": gyro_unit, "accel": accel_unit, "time": time_unit},
        "csv_body_frame": frame,
        "rate_from": rate_from,
    }
    if from_file:
        extra["from_file_metadata"] = from_file
    log = ImuLog(t_s=t, gyro=gyro, accel=accel, kind=sample_kind, rate_hz=rate_hz,
                 latitude_rad=float(latitude_deg) * DEG, longitude_rad=float(longitude_deg) * DEG,
                 height_m=float(height_m), segments=segments, source=src, body_frame="RFU",
                 extra=extra)
    return validate_log(log, line_of=line_of)


# ------------------------------------------------------------------------------------ NPZ

#: Array entries of a ``.npz`` log and the shapes they need (N samples).
NPZ_ARRAYS = {"t_s": "(N,)", "gyro": "(N, 3)", "accel": "(N, 3)"}
#: Scalar (0-d) entries of a ``.npz`` log: name -> "number" or "text".
NPZ_SCALARS = {"rate_hz": "number", "kind": "text", "latitude_deg": "number",
               "longitude_deg": "number", "height_m": "number", "gyro_unit": "text",
               "accel_unit": "text", "time_unit": "text", "body_frame": "text",
               "segments_json": "text"}
#: Largest ``.npz`` member a reader accepts (bytes, uncompressed); hostile sizes are bounded.
MAX_NPZ_MEMBER_BYTES = 8 << 30


def _npz_scalar(z, key: str, src: str):
    a = z[key]
    if a.shape != ():
        raise FormatError(f"{src}: entry {key!r} has shape {a.shape}; it must be a scalar (0-d "
                          f"array), e.g. np.savez(..., {key}=...)")
    if NPZ_SCALARS[key] == "number":
        if a.dtype.kind not in "iuf":
            raise FormatError(f"{src}: entry {key!r} is {a.dtype} {a.item()!r}, not a number")
        return float(a)
    if a.dtype.kind not in "US":
        raise FormatError(f"{src}: entry {key!r} is {a.dtype}, not text (e.g. {key}='...')")
    v = a.item()
    return v.decode("utf-8", "replace") if isinstance(v, bytes) else str(v)


def _npz_read(z, src: str):
    """(arrays, scalar entries, all names) of an open :class:`NpzFile`, sizes bounded."""
    import zipfile

    for info in z.zip.infolist():
        if info.file_size > MAX_NPZ_MEMBER_BYTES:
            raise FormatError(f"{src}: member {info.filename!r} is {info.file_size} bytes "
                              f"(limit {MAX_NPZ_MEMBER_BYTES}); the file is hostile or corrupted")
    keys = set(z.files)
    missing = [k for k in ("gyro", "accel") if k not in keys]
    if missing:
        raise FormatError(f"{src}: .npz lacks {' and '.join(map(repr, missing))} (it has "
                          f"{sorted(keys)}); save gyro=(N, 3) and accel=(N, 3) arrays "
                          "[+ t_s=(N,)]")
    try:
        arrays = {k: z[k] for k in NPZ_ARRAYS if k in keys}
        stated = {k: _npz_scalar(z, k, src) for k in NPZ_SCALARS if k in keys}
    except ValueError as exc:  # object arrays with allow_pickle=False, bad headers
        raise FormatError(f"{src}: an entry cannot be read without pickle ({exc}); store "
                          "plain numeric arrays and scalars (no object arrays)") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise FormatError(f"{src}: .npz archive is corrupted ({type(exc).__name__}: "
                          f"{' '.join(str(exc).split())})") from None
    return arrays, stated, keys


def import_npz(
    path: str | os.PathLike,
    *,
    gyro_unit: str | None = None,
    accel_unit: str | None = None,
    sample_kind: str | None = None,
    rate_hz: float | None = None,
    latitude_deg: float | None = None,
    longitude_deg: float | None = None,
    height_m: float | None = None,
    time_unit: str | None = None,
    body_frame: str | None = None,
) -> ImuLog:
    """Read a NumPy ``.npz`` IMU log (entries in the module docstring) into a validated log.

    Each keyword argument may instead be a scalar entry of the file (``kind`` for
    ``sample_kind``); giving both with different values is a :class:`ConfigError`.

    **Arguments:**

    - ``gyro_unit`` / ``accel_unit`` (required, here or in the file): as :func:`import_csv`
      (``rad/s``, ``deg/s``, ``deg/h``, ``rad``, ``deg``; ``m/s^2``, ``g``, ``m/s``).
    - ``sample_kind``: ``"rate"`` or ``"increment"`` (default: from the units).
    - ``rate_hz``: nominal rate, Hz (required without ``t_s``; with it, default the mean
      interval of ``t_s`` over the samples without gaps).
    - ``latitude_deg`` (required), ``longitude_deg``, ``height_m`` (default 0): the static site.
    - ``time_unit``: unit of ``t_s`` (``s``, ``ms``, ``us``, ``ns``; default ``s``).
    - ``body_frame``: ``RFU`` (default), ``FRD`` or ``FLU``; converted to RFU.

    The file is read with ``np.load(allow_pickle=False)``: object arrays are refused.
    """
    import zipfile

    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    with open(path, "rb") as fh:  # np.load leaks its own handle on a broken archive
        try:
            z = np.load(fh, allow_pickle=False)
        except (ValueError, OSError, EOFError, zipfile.BadZipFile) as exc:
            raise FormatError(f"{src}: not a readable NumPy .npz file ({type(exc).__name__}: "
                              f"{' '.join(str(exc).split())}); write it with np.savez") from None
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise FormatError(f"{src}: a single .npy array, not an .npz archive of named "
                              "arrays; write it with np.savez(path, t_s=..., gyro=..., "
                              "accel=...)")
        with z:
            arrays, stated, keys = _npz_read(z, src)
    ignored = sorted(keys - set(NPZ_ARRAYS) - set(NPZ_SCALARS))

    def choose(name: str, entry: str, given):
        if entry in stated:
            if given is not None and given != stated[entry]:
                raise ConfigError(f"{src}: {name}={given!r} was given but the file's entry "
                                  f"{entry!r} is {stated[entry]!r}: drop the option or fix the "
                                  "file")
            return stated[entry]
        return given

    gyro_unit = choose("gyro_unit", "gyro_unit", gyro_unit)
    accel_unit = choose("accel_unit", "accel_unit", accel_unit)
    sample_kind = choose("sample_kind", "kind", sample_kind)
    rate_hz = choose("rate_hz", "rate_hz", None if rate_hz is None else float(rate_hz))
    latitude_deg = choose("latitude_deg", "latitude_deg",
                          None if latitude_deg is None else float(latitude_deg))
    longitude_deg = choose("longitude_deg", "longitude_deg",
                           None if longitude_deg is None else float(longitude_deg))
    height_m = choose("height_m", "height_m", None if height_m is None else float(height_m))
    time_unit = choose("time_unit", "time_unit", time_unit) or "s"
    body_frame = choose("body_frame", "body_frame", body_frame) or "RFU"
    if gyro_unit is None or accel_unit is None:
        raise ConfigError(f"{src}: the units are not stated: give --gyro-unit and --accel-unit "
                          "(or store gyro_unit='rad/s', accel_unit='m/s^2' entries)")
    g_fac, g_kind = _unit(GYRO_UNITS, gyro_unit, "gyro")
    a_fac, a_kind = _unit(ACCEL_UNITS, accel_unit, "accel")
    if g_kind != a_kind:
        raise ConfigError(f"gyro unit {gyro_unit!r} is a {g_kind} unit but accel unit "
                          f"{accel_unit!r} is a {a_kind} unit: give matching units")
    sample_kind = sample_kind or g_kind
    if sample_kind not in ("rate", "increment"):
        raise ConfigError(f"{src}: sample kind {sample_kind!r}: use 'rate' or 'increment'")
    if sample_kind != g_kind:
        raise ConfigError(f"{src}: kind {sample_kind} but the units {gyro_unit!r}/{accel_unit!r} "
                          f"are {g_kind} units")
    if latitude_deg is None:
        raise FormatError(f"{src}: latitude is missing: the Earth-rate and gravity models need "
                          "the site; give --latitude-deg (or a latitude_deg entry)")
    if time_unit not in TIME_UNITS:
        raise ConfigError(f"unknown time unit {time_unit!r}: use one of {', '.join(TIME_UNITS)}")
    frame = body_frame_key(body_frame)

    for k, a in arrays.items():
        if a.dtype.kind not in "iuf":
            raise FormatError(f"{src}: entry {k!r} is {a.dtype}, not numbers; store float64")
    gyro, accel = arrays["gyro"], arrays["accel"]
    n = gyro.shape[0] if gyro.ndim == 2 else -1
    for k in ("gyro", "accel"):
        if arrays[k].ndim != 2 or arrays[k].shape[1] != 3:
            raise FormatError(f"{src}: entry {k!r} has shape {arrays[k].shape}, expected (N, 3) "
                              "(one row per sample, axes x, y, z)")
    if accel.shape[0] != n:
        raise FormatError(f"{src}: gyro has {n} rows but accel has {accel.shape[0]}; both need "
                          "one row per sample")
    if n == 0:
        raise DataError(f"{src}: .npz log has no samples (empty gyro and accel)")
    t = None
    if "t_s" in arrays:
        t = arrays["t_s"]
        if t.shape != (n,):
            raise FormatError(f"{src}: entry 't_s' has shape {t.shape}, expected ({n},) to match "
                              "gyro and accel")
        t = t.astype(np.float64) * TIME_UNITS[time_unit]
    t, rate_hz, rate_from = _times_and_rate(
        t, rate_hz, n, stamps=f"{src}: t_s", stamps_label="t_s",
        stated_label="file entry" if "rate_hz" in stated else "given",
        missing=f"{src}: no t_s entry and no sample rate: give --rate-hz (or store t_s or "
                "rate_hz)", time_unit=time_unit,
        stated_name=(f"the file's rate_hz entry {rate_hz:g} Hz" if "rate_hz" in stated
                     else None if rate_hz is None else f"--rate-hz {float(rate_hz):g}"))
    _check_not_swapped(src, gyro, accel, g_fac, a_fac, sample_kind, rate_hz,
                       "store the arrays under each other's names (gyro <-> accel)")
    extra = {
        "importer": "npz",
        "source_file": path.name,
        "npz_units": {"gyro": gyro_unit, "accel": accel_unit, "time": time_unit},
        "npz_body_frame": frame,
        "npz_entries_used": sorted(set(arrays) | set(stated)),
        "rate_from": rate_from,
    }
    if ignored:
        extra["npz_entries_ignored"] = ignored
    segments: tuple[Segment, ...] = ()
    if "segments_json" in stated:
        text = stated["segments_json"]
        try:
            raw = json.loads(text) if len(text) <= _MAX_CSV_METADATA_CHARS else None
        except ValueError:
            raw = None
        if not isinstance(raw, list):
            raise FormatError(f"{src}: entry 'segments_json' is not a JSON list of segments "
                              "(too long or malformed); fix or drop it")
        segments = _meta_segments({"segments": raw}, src)
    gyro = gyro.astype(np.float64) * g_fac if g_fac != 1.0 else gyro.astype(np.float64)
    accel = accel.astype(np.float64) * a_fac if a_fac != 1.0 else accel.astype(np.float64)
    log = ImuLog(t_s=np.ascontiguousarray(t, dtype=np.float64),
                 gyro=np.ascontiguousarray(to_rfu(gyro, frame)),
                 accel=np.ascontiguousarray(to_rfu(accel, frame)), kind=sample_kind,
                 rate_hz=rate_hz, latitude_rad=float(latitude_deg) * DEG,
                 longitude_rad=float(longitude_deg or 0.0) * DEG, height_m=float(height_m or 0.0),
                 segments=segments, source=src, body_frame="RFU", extra=extra)
    return validate_log(log)
