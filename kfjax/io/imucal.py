"""Importer for imucal's Ferraris calibration sessions (github.com/mad-lab-fau/imucal, MIT).

imucal records a Ferraris calibration as one continuous session: six static poses, each body axis
pointing up then down (``x_p``, ``x_a``, ``y_p``, ``y_a``, ``z_p``, ``z_a``; "p" = the axis measures
+1 g, "a" = -1 g), and three 360 deg turns about the vertical body axis (``x_rot`` in the ``x_p``
pose, ``y_rot`` in ``y_p``, ``z_rot`` in ``z_p``; imucal's default ``expected_angle`` is -360 deg:
clockwise seen from above, the gyro reading negative).  It stores the data in two CSV layouts,
both read here (plain or ``.gz``):

* **session + section list** (``example_ferraris_session.csv``): columns ``n_samples``,
  ``gyr_x..z``, ``acc_x..z``; the sections come from a JSON file ``{"x_p": {"start": s, "end":
  e}, ...}`` of sample ranges (``start`` inclusive, ``end`` exclusive, as ``DataFrame.iloc``),
  ``session_list=``.  imucal's example is already converted with nominal factors (deg/s, m/s^2).
* **annotated session** (``annotated_session.csv``): columns ``part`` (the section label of every
  row), ``samples`` (the sample number), ``acc_x..z``, ``gyr_x..z``, raw sensor counts ("a.u.").

Units: the gyro columns are deg/s and the accelerometer columns m/s^2 unless a nominal scale is
given: ``gyro_counts_per_deg_s`` / ``accel_counts_per_m_s2`` divide raw counts into deg/s and
m/s^2 (a signed number: a negative gyro scale flips the gyro axes' sign).  Nothing is guessed:
raw counts without a scale fail validation ("median specific force ... not near gravity").  For
imucal's annotated session :mod:`kfjax.datasets` uses 2048 counts/g with imucal's g = 9.81 m/s^2
(a BMI160-class sensor at +-16 g, 208.77 counts per m/s^2) and -16.4 counts per deg/s (+-2000
deg/s; the minus sign as imucal's published gyro rotation R_g ~ -I for that session says).

The axes are taken as given (imucal's sensor frame, right-handed; kfjax calls it RFU).  Time:
``t_s[k] = (n_k + 1) / rate_hz`` with ``n_k`` the sample number (end of the sample interval), so a
section of samples ``[s, e)`` is the segment ``(s / rate_hz, e / rate_hz]``.  Static poses become
static :class:`Segment`\\ s with the nominal roll/pitch of :data:`POSE_ATTITUDES` and no heading
(imucal's poses are placed by hand: the heading is unknown); turns become rotation segments about
the body axis with ``rotation_angle_deg`` (default -360).  The log is validated like every load.
"""

from __future__ import annotations

import csv
import gzip
import io
import json
import math
import os
from pathlib import Path

import numpy as np

from kfjax.core.errors import ConfigError, FormatError
from kfjax.core.units import DEG, DEG_PER_S
from kfjax.io.data import ImuLog, Segment
from kfjax.io.validate import validate_log

#: Nominal (roll, pitch) in degrees of imucal's six static poses, kfjax's Euler convention
#: (``C_bn = Rz(-heading) Rx(pitch) Ry(roll)``): the body axis named points up ("_p") or down
#: ("_a"); ``C_bn^T [0, 0, 1]`` is then +-that axis whatever the heading.
POSE_ATTITUDES: dict[str, tuple[float, float]] = {
    "x_p": (-90.0, 0.0),
    "x_a": (90.0, 0.0),
    "y_p": (0.0, 90.0),
    "y_a": (0.0, -90.0),
    "z_p": (0.0, 0.0),
    "z_a": (180.0, 0.0),
}
#: imucal's rotations: section name -> body axis.
ROTATIONS: dict[str, str] = {"x_rot": "x", "y_rot": "y", "z_rot": "z"}
#: imucal's default expected rotation angle (deg): clockwise, the gyro reads negative.
IMUCAL_ROTATION_DEG = -360.0

_GYRO = ("gyr_x", "gyr_y", "gyr_z")
_ACCEL = ("acc_x", "acc_y", "acc_z")


def _read_text(path: Path) -> str:
    raw = path.read_bytes()
    if raw[:2] == b"\x1f\x8b":
        try:
            raw = gzip.decompress(raw)
        except (OSError, EOFError) as exc:
            raise FormatError(f"{path}: damaged gzip file ({exc}); get a fresh copy") from None
    if not raw.strip():
        raise FormatError(f"{path}: file is empty; give an imucal session CSV")
    if b"\x00" in raw[:4096]:
        raise FormatError(f"{path}: binary file, not an imucal session CSV")
    return raw.decode("utf-8", errors="replace")


def _sections_from_list(session_list, src: str) -> dict[str, tuple[int, int]]:
    if isinstance(session_list, (str, os.PathLike)):
        p = Path(session_list)
        if not p.is_file():
            raise FormatError(f"{p}: no such file (the imucal section list JSON)")
        try:
            session_list = json.loads(_read_text(p))
        except json.JSONDecodeError as exc:
            raise FormatError(f"{p}: not JSON ({exc.msg} at line {exc.lineno}): give imucal's "
                              "section list {\"x_p\": {\"start\": s, \"end\": e}, ...}") from None
    if not isinstance(session_list, dict):
        raise FormatError(f"{src}: the section list must map names to {{start, end}}, got "
                          f"{type(session_list).__name__}")
    out = {}
    for name, v in session_list.items():
        try:
            s, e = int(v["start"]), int(v["end"])
        except (TypeError, KeyError, ValueError):
            raise FormatError(f"{src}: section {name!r} of the section list needs integer "
                              f"'start' and 'end', got {v!r}") from None
        if not 0 <= s < e:
            raise FormatError(f"{src}: section {name!r}: start {s} / end {e} must satisfy "
                              "0 <= start < end (sample numbers, end exclusive)")
        out[str(name)] = (s, e)
    return out


def _segments(sections: dict[str, tuple[int, int]], rate_hz: float, rotation_angle_deg: float,
              src: str) -> tuple[Segment, ...]:
    segs = []
    for name, (s, e) in sorted(sections.items(), key=lambda kv: kv[1][0]):
        start_s, end_s = s / rate_hz, e / rate_hz
        if name in POSE_ATTITUDES:
            roll, pitch = POSE_ATTITUDES[name]
            segs.append(Segment(name=name, kind="static", start_s=start_s, end_s=end_s,
                                roll_deg=roll, pitch_deg=pitch, heading_deg=None))
        elif name in ROTATIONS:
            segs.append(Segment(name=name, kind="rotation", start_s=start_s, end_s=end_s,
                                axis=ROTATIONS[name], angle_deg=float(rotation_angle_deg)))
        else:
            raise FormatError(f"{src}: unknown imucal section {name!r}: expected "
                              f"{', '.join([*POSE_ATTITUDES, *ROTATIONS])}")
    return tuple(segs)


def import_imucal(
    path: str | os.PathLike,
    *,
    session_list: str | os.PathLike | dict | None = None,
    rate_hz: float | None = None,
    latitude_deg: float | None = None,
    longitude_deg: float = 0.0,
    height_m: float = 0.0,
    gyro_counts_per_deg_s: float | None = None,
    accel_counts_per_m_s2: float | None = None,
    rotation_angle_deg: float = IMUCAL_ROTATION_DEG,
) -> ImuLog:
    """Read an imucal Ferraris session CSV (either layout; see the module docstring).

    **Arguments:**

    - ``path``: the session CSV (``.csv`` or ``.csv.gz``).
    - ``session_list``: imucal's section-list JSON (path or dict) for the session layout; ignored
      (must be None) for the annotated layout, whose ``part`` column labels the rows.  Without
      it a session becomes a log with no segments.
    - ``rate_hz``: the sample rate, Hz (required: imucal's CSVs carry no time stamps; 102.4 for
      imucal's example session, 204.8 for its annotated session).
    - ``latitude_deg`` (required), ``longitude_deg``, ``height_m``: the site (gravity and Earth
      rate models; imucal does not record it).
    - ``gyro_counts_per_deg_s``, ``accel_counts_per_m_s2``: nominal scales of raw-count data
      (None: the columns are already deg/s and m/s^2).
    - ``rotation_angle_deg``: the nominal angle of each turn about its body axis (right-handed,
      deg; imucal's default -360).

    **Returns:** a validated rate log (rad/s, m/s^2) with the poses and turns as segments and
    ``extra["imucal"]`` (layout, units and scales used, the sections in sample numbers).
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    if rate_hz is None:
        raise ConfigError(f"{src}: imucal CSV has no time stamps: give the sample rate "
                          "(--rate-hz / rate_hz=; imucal's example session 102.4, its annotated "
                          "session 204.8)")
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"rate_hz must be positive, got {rate_hz}")
    if latitude_deg is None:
        raise FormatError(f"{src}: latitude is missing: the Earth-rate and gravity models need "
                          "the site; give --latitude-deg (latitude_deg=...)")
    for name, v in (("gyro_counts_per_deg_s", gyro_counts_per_deg_s),
                    ("accel_counts_per_m_s2", accel_counts_per_m_s2)):
        if v is not None and not (math.isfinite(float(v)) and float(v) != 0.0):
            raise ConfigError(f"{name} must be a finite non-zero number, got {v}")

    text = _read_text(path)
    rows = list(csv.reader(io.StringIO(text)))
    header = [c.strip() for c in rows[0]]
    body = [r for r in rows[1:] if r and any(c.strip() for c in r)]
    if not body:
        raise FormatError(f"{src}: imucal CSV has a header but no samples (empty)")
    missing = [c for c in (*_GYRO, *_ACCEL) if c not in header]
    if missing:
        raise FormatError(f"{src}: column(s) {missing} not in the header {header}: not an imucal "
                          "session CSV (expected gyr_x..z, acc_x..z)")
    annotated = "part" in header
    count_col = "samples" if annotated else "n_samples"
    num_cols = [*_GYRO, *_ACCEL] + ([count_col] if count_col in header else [])
    idx = [header.index(c) for c in num_cols]
    try:
        data = np.array([[float(r[i]) for i in idx] for r in body], dtype=np.float64)
    except (ValueError, IndexError):
        bad = next(k for k, r in enumerate(body)
                   if len(r) <= max(idx) or not _all_float(r[i] for i in idx))
        raise FormatError(f"{src}: line {bad + 2}: not {len(header)} numeric columns "
                          f"({','.join(body[bad])[:80]!r}); repair or cut the row") from None
    if count_col in header:
        n = data[:, 6]
        if not np.all(n == np.round(n)):
            raise FormatError(f"{src}: column {count_col!r} holds non-integer sample numbers")
    else:
        n = np.arange(data.shape[0], dtype=np.float64)

    if annotated:
        if session_list is not None:
            raise ConfigError(f"{src}: annotated session (a 'part' column labels the rows): "
                              "no section list is needed; drop --session-list")
        labels = [r[header.index("part")].strip() for r in body]
        order = np.argsort(n, kind="stable")
        data, n = data[order], n[order]
        labels = [labels[i] for i in order]
        sections: dict[str, tuple[int, int]] = {}
        k = 0
        while k < len(labels):
            j = k
            while j + 1 < len(labels) and labels[j + 1] == labels[k]:
                j += 1
            name = labels[k]
            if name in sections:
                raise FormatError(f"{src}: part {name!r} appears in two separate runs of rows "
                                  f"(sample {int(n[k])}): each section must be one stretch")
            sections[name] = (int(n[k]), int(n[j]) + 1)
            k = j + 1
        layout = "annotated"
    else:
        sections = {} if session_list is None else _sections_from_list(session_list, src)
        layout = "session"
        last = int(n[-1])
        for name, (s, e) in sections.items():
            if e > last + 1:
                raise FormatError(f"{src}: section {name!r} ends at sample {e}, after the last "
                                  f"sample {last}: wrong section list for this session?")

    if accel_counts_per_m_s2 is None:
        f_med = float(np.median(np.linalg.norm(data[:, 3:6], axis=1)))
        if f_med > 100.0:  # |f| ~ 2000: raw counts (imucal's "a.u."), not m/s^2
            raise ConfigError(f"{src}: accel: median |acc| {f_med:.6g} is not m/s^2: the columns "
                              "look like raw counts; give their nominal scales "
                              "(--accel-counts-per-m-s2, e.g. 208.766 for 2048 counts/g, and "
                              "--gyro-counts-per-deg-s)")
    gyro = data[:, 0:3] / (1.0 if gyro_counts_per_deg_s is None else float(gyro_counts_per_deg_s))
    accel = data[:, 3:6] / (1.0 if accel_counts_per_m_s2 is None else float(accel_counts_per_m_s2))
    t = (n + 1.0) / rate_hz
    segs = _segments(sections, rate_hz, rotation_angle_deg, src)
    extra = {
        "importer": "imucal",
        "source_file": path.name,
        "imucal": {
            "layout": layout,
            "gyro_unit_in": "deg/s" if gyro_counts_per_deg_s is None else "counts",
            "accel_unit_in": "m/s^2" if accel_counts_per_m_s2 is None else "counts",
            "gyro_counts_per_deg_s": gyro_counts_per_deg_s,
            "accel_counts_per_m_s2": accel_counts_per_m_s2,
            "sections_samples": {k: list(v) for k, v in sections.items()},
            "heading": "unknown (poses placed by hand)",
        },
    }
    log = ImuLog(t_s=t, gyro=gyro * DEG_PER_S, accel=accel, kind="rate", rate_hz=rate_hz,
                 latitude_rad=float(latitude_deg) * DEG, longitude_rad=float(longitude_deg) * DEG,
                 height_m=float(height_m), segments=segs, source=src, body_frame="RFU",
                 extra=extra)
    return validate_log(log)


def _all_float(values) -> bool:
    try:
        for v in values:
            float(v)
    except ValueError:
        return False
    return True
