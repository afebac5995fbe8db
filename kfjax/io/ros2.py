"""ROS 2 ``sensor_msgs/msg/Imu`` in MCAP: :func:`import_ros2` and :func:`export_ros2`.

For other tools (rosbag2, Foxglove, rosbags, PlotJuggler); kfjax's own format stays the native
block MCAP of :mod:`kfjax.io.mcap`.

Messages are CDR (message encoding ``cdr``) with a ``ros2msg`` schema whose data is the full,
concatenated message definition (:data:`IMU_MSGDEF`: ``sensor_msgs/msg/Imu`` then
``std_msgs/Header``, ``builtin_interfaces/Time``, ``geometry_msgs/Quaternion`` and
``geometry_msgs/Vector3``, separated by ``=====`` lines with ``MSG:`` names, as rosbag2 writes).
Decoding and encoding go through ``mcap-ros2-support`` (``mcap_ros2``).

Conventions
-----------
* **Body frame.** ROS REP-103 body axes are FLU (x forward, y left, z up); many drivers publish
  FRD or their own chip axes.  Nothing is assumed: :func:`import_ros2` needs the file's frame
  (``body_frame="FLU"|"FRD"|"RFU"``) and converts to kfjax's RFU by
  :func:`kfjax.io.frames.to_rfu`; :func:`export_ros2` writes FLU by default (REP-103), or
  ``body_frame="RFU"`` (kfjax's axes as stored) or ``"FRD"``.  The frame written is stated in the
  file's ``kfjax.ros2_export`` metadata record.
* **Time.** ``t_s`` = ``header.stamp`` (``sec + nanosec / 1e9``, converted exactly from the
  integer nanoseconds, correctly rounded).  ``time_source="log_time"`` uses the MCAP log time
  instead (for publishers that leave the stamp unset); there is no silent fall-back: stamps
  that are all zero are refused with that advice.  Export writes
  ``log_time = publish_time = header.stamp`` = the sample time rounded to the nearest
  nanosecond (times on the nanosecond grid, e.g. ``k / 100`` s, come back bit-exactly).
* **Covariances.** ``covariance[0] == -1`` marks a field as absent (REP-145): absent orientation
  is normal (orientation is ignored on import, and export writes ``orientation_covariance[0] =
  -1`` with the identity quaternion); an absent ``angular_velocity`` or ``linear_acceleration``
  is refused.  Export writes zero (= unknown) rate and acceleration covariances.  NaN samples are
  refused by the validation, like any other NaN.
* **Rates only.** ``sensor_msgs/msg/Imu`` carries rad/s and m/s^2: import gives a ``rate`` log;
  an increment log is exported as rates (increments divided by the nominal period, as
  :meth:`ImuLog.rates`).
* **Rate.** ``rate_hz`` given, else the rate in the file's ``kfjax.ros2_export`` record (files
  kfjax wrote), else one over the mean stamp interval (gaps left out,
  :func:`kfjax.io.importers.rate_from_stamps`).  Site (latitude, longitude, height) likewise:
  given, else from that record; a ROS Imu message has no site, so the latitude is required
  otherwise.

* **Reading.** One CRC-validated pass in file order with ``mcap``'s ``StreamReader`` (chunks
  broken up with CRC checks, declared sizes bounded by
  :data:`kfjax.io.mcap_scan.MAX_CHUNK_BYTES`).  It is not kfjax's own scanner
  (:func:`kfjax.io.mcap_scan.scan_mcap`), which decodes zstd (what kfjax writes) and uncompressed
  chunks: a ROS 2 bag may hold lz4 chunks.  The streaming reader avoids the ``mcap`` behaviours
  :mod:`kfjax.io.mcap_scan` lists (it never seeks, so it reads a truncated file up to the
  damage, and it keeps file order).

The ``kfjax.ros2_export`` metadata record holds ``{"json": ...}`` with ``format`` =
"kfjax-ros2-export", ``topic``, ``body_frame``, ``frame_id``, ``latitude_deg``,
``longitude_deg``, ``height_m``, ``rate_hz``, ``source_sample_kind``, ``segments`` and
``n_samples``; it lets ``import_ros2`` return a kfjax export with its site and segments.
"""

from __future__ import annotations

import json
import math
import os
import struct
import warnings
from fractions import Fraction
from pathlib import Path
from typing import Any

import numpy as np

from kfjax.core.errors import ConfigError, DataError, FormatError, KfjaxWarning
from kfjax.core.units import DEG
from kfjax.io.data import ImuLog, Segment
from kfjax.io.files import atomic_output, jsonable
from kfjax.io.frames import body_frame_key, from_rfu, to_rfu
from kfjax.io.importers import rate_from_stamps
from kfjax.io.json_record import json_object
from kfjax.io.mcap import MAX_METADATA_BYTES, NS_PER_S
from kfjax.io.mcap_scan import MAX_CHUNK_BYTES
from kfjax.io.validate import validate_log

IMU_TYPE = "sensor_msgs/msg/Imu"
SCHEMA_ENCODING = "ros2msg"
MESSAGE_ENCODING = "cdr"
EXPORT_METADATA = "kfjax.ros2_export"
EXPORT_FORMAT = "kfjax-ros2-export"
#: REP-103 body axes (x forward, y left, z up): what ROS consumers expect.
ROS_BODY_FRAME = "FLU"
TIME_SOURCES = ("header", "log_time")
_INT32_MAX = 2**31 - 1
_SEP = "=" * 80

#: The full ``sensor_msgs/msg/Imu`` definition (ROS 2 Humble/Jazzy ``.msg`` files, comments
#: dropped), with its dependencies, in rosbag2's concatenated ``ros2msg`` form.
IMU_MSGDEF = "\n".join([
    "std_msgs/Header header",
    "geometry_msgs/Quaternion orientation",
    "float64[9] orientation_covariance",
    "geometry_msgs/Vector3 angular_velocity",
    "float64[9] angular_velocity_covariance",
    "geometry_msgs/Vector3 linear_acceleration",
    "float64[9] linear_acceleration_covariance",
    _SEP,
    "MSG: std_msgs/Header",
    "builtin_interfaces/Time stamp",
    "string frame_id",
    _SEP,
    "MSG: builtin_interfaces/Time",
    "int32 sec",
    "uint32 nanosec",
    _SEP,
    "MSG: geometry_msgs/Quaternion",
    "float64 x 0",
    "float64 y 0",
    "float64 z 0",
    "float64 w 1",
    _SEP,
    "MSG: geometry_msgs/Vector3",
    "float64 x",
    "float64 y",
    "float64 z",
]) + "\n"

_NO_COV = [0.0] * 9
_ABSENT_COV = [-1.0] + [0.0] * 8


def _one_line(exc: BaseException) -> str:
    return f"{type(exc).__name__}: {' '.join(str(exc).split())}"


def _frame(body_frame: str | None, what: str) -> str:
    if body_frame is None:
        raise ConfigError(f"{what}: state the file's body frame (--body-frame FLU|FRD|RFU): ROS "
                          "REP-103 is FLU (x forward, y left, z up), many drivers publish FRD; "
                          "kfjax converts it to RFU")
    return body_frame_key(body_frame)


# ------------------------------------------------------------------------------------ reading


def _scan(path: Path, src: str, recover: bool = False):
    """One CRC-validated pass in file order: (schemas, channels, messages by channel, metadata,
    damage).  ``damage`` is None, or (with ``recover``) what stopped the pass: the messages kept
    are those of the whole chunks before it (a chunk's records are handled only after its CRC
    check)."""
    import zstandard
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
    from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk

    size = path.stat().st_size
    if size == 0:
        raise FormatError(f"{src}: file is empty (0 bytes); give a ROS 2 MCAP file")
    schemas: dict[int, Any] = {}
    channels: dict[int, Any] = {}
    messages: dict[int, list] = {}
    metadata: dict[str, Any] = {}
    footer = False
    damage = None
    with open(path, "rb") as f:
        head = f.read(MAGIC_SIZE)
        if head != b"\x89MCAP0\r\n":
            raise FormatError(f"{src}: not an MCAP file (starts with {head[:8]!r}); a ROS 2 bag "
                              "in the sqlite3 format needs converting to MCAP first (ros2 bag "
                              "convert, or rosbags-convert)")
        f.seek(0)

        def handle(rec):
            if isinstance(rec, Message):
                if rec.channel_id in messages:
                    messages[rec.channel_id].append(rec)
            elif isinstance(rec, Channel):
                channels[rec.id] = rec
                sch = schemas.get(rec.schema_id)
                if sch is not None and sch.name == IMU_TYPE:
                    messages.setdefault(rec.id, [])
            elif isinstance(rec, Schema):
                schemas[rec.id] = rec

        try:
            reader = StreamReader(f, emit_chunks=True, validate_crcs=True,
                                  record_size_limit=size)
            for rec in reader.records:
                if isinstance(rec, Chunk):
                    if rec.uncompressed_size > MAX_CHUNK_BYTES:
                        raise FormatError(f"{src}: a chunk claims {rec.uncompressed_size} bytes "
                                          f"uncompressed (limit {MAX_CHUNK_BYTES}); the file is "
                                          "corrupted or hostile")
                    for r in breakup_chunk(rec, validate_crc=True):
                        handle(r)
                elif isinstance(rec, Metadata):
                    metadata.setdefault(rec.name, rec)
                elif isinstance(rec, Footer):
                    footer = True
                else:
                    handle(rec)
        except FormatError:
            raise
        except (McapError, ValueError, struct.error, EOFError, UnicodeDecodeError, KeyError,
                IndexError, OverflowError, MemoryError, RuntimeError,
                zstandard.ZstdError) as exc:
            what = "corrupted (CRC check failed)" if "crc" in str(exc).lower() else \
                "truncated or corrupted"
            if not recover:
                raise FormatError(f"{src}: MCAP file is {what} ({_one_line(exc)}); the data "
                                  "cannot be trusted: export it again from the original "
                                  "recording, or give --recover to keep the whole chunks before "
                                  "the damage") from None
            damage = f"MCAP file is {what} ({_one_line(exc)})"
    if not footer and damage is None:
        if not recover:
            raise FormatError(f"{src}: MCAP file is truncated (no footer); export it again from "
                              "the original recording, or give --recover to keep the whole "
                              "chunks before the damage")
        damage = "MCAP file is truncated (no footer)"
    return schemas, channels, messages, metadata, damage


def _export_record(metadata: dict, src: str) -> dict:
    md = metadata.get(EXPORT_METADATA)
    if md is None:
        return {}
    obj = json_object(md.metadata.get("json", ""), f"{src}: metadata record {EXPORT_METADATA!r}",
                      limit=MAX_METADATA_BYTES, fix="export the file again")
    if obj.get("format") != EXPORT_FORMAT:
        raise FormatError(f"{src}: metadata record {EXPORT_METADATA!r} is not a kfjax ROS 2 "
                          "export record; export the file again")
    return obj


def _schema_name(schemas: dict, channel) -> str:
    sch = schemas.get(channel.schema_id)
    return sch.name if sch is not None else "no schema"


def _choose_topic(schemas, channels, messages, topic: str | None, src: str) -> list[int]:
    """Channel ids of the chosen ``sensor_msgs/msg/Imu`` topic (clear errors otherwise)."""
    imu: dict[str, list[int]] = {}
    undecodable: list[str] = []
    for cid, ch in channels.items():
        sch = schemas.get(ch.schema_id)
        if sch is None or sch.name != IMU_TYPE:
            continue
        if sch.encoding != SCHEMA_ENCODING or ch.message_encoding != MESSAGE_ENCODING:
            undecodable.append(f"{ch.topic} (schema encoding {sch.encoding!r}, message "
                               f"encoding {ch.message_encoding!r})")
            continue
        imu.setdefault(ch.topic, []).append(cid)
    counts = {t: sum(len(messages.get(c, [])) for c in ids) for t, ids in imu.items()}
    listing = ", ".join(f"{t} ({n} messages)" for t, n in sorted(counts.items()))
    if not imu:
        others = sorted({f"{ch.topic} ({_schema_name(schemas, ch)})" for ch in channels.values()})
        if any(s.name == "kfjax.ImuBlock" for s in schemas.values()):
            hint = "; it is a native kfjax file: use it directly (or `kfjax import mcap`)"
        elif undecodable:
            hint = (f"; Imu channels {', '.join(undecodable)} are not ros2msg/cdr (ROS 1 or IDL "
                    "schemas are not read): convert the bag to ROS 2 first")
        else:
            hint = ""
        raise FormatError(f"{src}: no {IMU_TYPE} channel (ros2msg schema, cdr messages) in this "
                          f"MCAP file (channels: {', '.join(others) or 'none'}){hint}")
    if topic is not None:
        if topic not in imu:
            raise ConfigError(f"{src}: topic {topic!r} is not a {IMU_TYPE} topic of this file; "
                              f"its Imu topics are {listing}: give one of them with --topic")
        return imu[topic]
    if len(imu) > 1:
        raise ConfigError(f"{src}: {len(imu)} {IMU_TYPE} topics ({listing}): choose one with "
                          "--topic")
    return next(iter(imu.values()))


def import_ros2(
    path: str | os.PathLike,
    *,
    body_frame: str | None,
    topic: str | None = None,
    latitude_deg: float | None = None,
    longitude_deg: float | None = None,
    height_m: float | None = None,
    rate_hz: float | None = None,
    time_source: str = "header",
    recover: bool = False,
) -> ImuLog:
    """Read ``sensor_msgs/msg/Imu`` messages from a ROS 2 MCAP file into a validated rate log.

    **Arguments** (conventions in the module docstring):

    - ``body_frame`` (required): the messages' body axes, ``FLU`` (REP-103), ``FRD`` or ``RFU``;
      converted to RFU.
    - ``topic``: the Imu topic to read; ``None`` takes the only one (an error lists them when
      there are several, or when ``topic`` is not one of them).
    - ``latitude_deg``, ``longitude_deg``, ``height_m``: the static site (deg, deg, m);
      ``None`` takes it from a kfjax export record, else latitude is an error and the others 0.
    - ``rate_hz``: nominal sample rate, Hz (default: the export record's, else
      one over the mean stamp interval (gaps left out, :func:`kfjax.io.importers.rate_from_stamps`)).
    - ``time_source``: ``"header"`` (``header.stamp``, default) or ``"log_time"`` (MCAP log
      time).
    - ``recover``: read a truncated or corrupted file anyway, keeping the messages of its whole
      chunks before the damage (a warning says what was lost); otherwise such a file is refused.

    Raises :class:`FormatError` (not MCAP, truncated, corrupted, no Imu channel, undecodable or
    absent data), :class:`ConfigError` (topic, options) or :class:`DataError` (validation).
    """
    from mcap_ros2.decoder import DecoderFactory

    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    frame = _frame(body_frame, src)
    if time_source not in TIME_SOURCES:
        raise ConfigError(f"time source {time_source!r}: use one of {', '.join(TIME_SOURCES)}")
    schemas, channels, messages, metadata, damage = _scan(path, src, recover)
    ids = _choose_topic(schemas, channels, messages, topic, src)
    topic = channels[ids[0]].topic
    rec = _export_record(metadata, src)
    if rec and rec.get("topic") != topic:
        rec = {}
    if rec and rec.get("body_frame") not in (None, frame):
        raise ConfigError(f"{src}: its {EXPORT_METADATA} record says topic {topic} was written "
                          f"in body frame {rec['body_frame']}, but --body-frame {frame} was "
                          f"given: use --body-frame {rec['body_frame']}")
    msgs = _merge(messages, ids)
    n = len(msgs)
    if n == 0:
        raise DataError(f"{src}: topic {topic} has no messages (empty)"
                        + (f"; {damage} before any whole chunk" if damage else ""))
    if damage is not None:
        warnings.warn(f"{src}: {damage}; --recover kept the {n} messages of topic {topic} in "
                      "the whole chunks before the damage (the rest is lost)", KfjaxWarning,
                      stacklevel=2)

    factory = DecoderFactory()
    try:
        decoders = {cid: factory.decoder_for(MESSAGE_ENCODING, schemas[channels[cid].schema_id])
                    for cid in ids}
    except Exception as exc:  # noqa: BLE001  (the ros2msg parser raises several kinds)
        raise FormatError(f"{src}: topic {topic}: its {IMU_TYPE} schema text cannot be parsed "
                          f"as a ros2msg definition ({_one_line(exc)}); the file is corrupted "
                          "or was written with a broken definition") from None
    header_ns = [0] * n
    log_ns = [0] * n
    gyro = np.empty((n, 3), dtype=np.float64)
    accel = np.empty((n, 3), dtype=np.float64)
    first = None
    for k, m in enumerate(msgs):
        try:
            d = decoders[m.channel_id](m.data)
            st = d.header.stamp
            sec, nsec = int(st.sec), int(st.nanosec)
            w, a = d.angular_velocity, d.linear_acceleration
            gyro[k] = (w.x, w.y, w.z)
            accel[k] = (a.x, a.y, a.z)
            wc0 = d.angular_velocity_covariance[0]
            ac0 = d.linear_acceleration_covariance[0]
        except Exception as exc:  # noqa: BLE001  (CDR decoding of hostile bytes: many kinds)
            raise FormatError(f"{src}: topic {topic} message {k}: cannot decode it as {IMU_TYPE} "
                              f"CDR ({_one_line(exc)}); the file is corrupted or its schema "
                              "does not match its messages") from None
        if wc0 == -1.0 or ac0 == -1.0:
            field = "angular_velocity" if wc0 == -1.0 else "linear_acceleration"
            raise FormatError(f"{src}: topic {topic} message {k} (t = {sec + nsec * 1e-9:.9g} s): "
                              f"{field}_covariance[0] = -1 marks {field} as absent; kfjax needs "
                              "both angular velocity and linear acceleration in every message")
        if not 0 <= nsec < NS_PER_S:
            raise FormatError(f"{src}: topic {topic} message {k}: header.stamp.nanosec = {nsec} "
                              "is outside [0, 1e9); the stamp is malformed")
        header_ns[k] = sec * NS_PER_S + nsec
        log_ns[k] = m.log_time
        if first is None:
            first = d
    if time_source == "header":
        if not any(header_ns):
            raise FormatError(f"{src}: topic {topic}: header.stamp is zero in every message (the "
                              "publisher did not stamp them); use --time-source log_time to take "
                              "the MCAP log times instead")
        ns = header_ns
    else:
        ns = log_ns
    t = np.array([v / NS_PER_S for v in ns], dtype=np.float64)  # exact, correctly rounded

    rate_from = "given"
    if rate_hz is None and rec.get("rate_hz") is not None:
        rate_hz, rate_from = _rec_float(rec, "rate_hz", src), f"{EXPORT_METADATA} record"
    if rate_hz is None:
        rate_hz = rate_from_stamps(t, f"{src}: topic {topic} ({n} stamp(s))")
        rate_from = "mean stamp interval"
    rate_hz = float(rate_hz)
    if not (math.isfinite(rate_hz) and rate_hz > 0):
        raise ConfigError(f"sample rate {rate_hz} Hz must be positive")

    site_from = []
    if latitude_deg is None and "latitude_deg" in rec:
        latitude_deg = _rec_float(rec, "latitude_deg", src)
        site_from.append("latitude_deg")
    if latitude_deg is None:
        raise FormatError(f"{src}: latitude is missing: ROS Imu messages carry no site, and the "
                          "Earth-rate and gravity models need it; give --latitude-deg")
    if longitude_deg is None:
        longitude_deg = _rec_float(rec, "longitude_deg", src) if "longitude_deg" in rec else 0.0
        site_from += ["longitude_deg"] if "longitude_deg" in rec else []
    if height_m is None:
        height_m = _rec_float(rec, "height_m", src) if "height_m" in rec else 0.0
        site_from += ["height_m"] if "height_m" in rec else []
    try:
        segments = tuple(Segment.from_dict(s) for s in rec.get("segments", []))
    except (TypeError, AttributeError) as exc:
        raise FormatError(f"{src}: {EXPORT_METADATA} segments are malformed ({exc}); export the "
                          "file again") from None

    extra = {
        "importer": "ros2",
        "source_file": path.name,
        "ros2_topic": topic,
        "ros2_frame_id": str(first.header.frame_id),
        "ros2_body_frame": frame,
        "time_source": time_source,
        "rate_from": rate_from,
        "orientation": ("absent" if first.orientation_covariance[0] == -1.0
                        else "present (ignored)"),
        "ros2_angular_velocity_covariance": [float(v) for v in
                                             first.angular_velocity_covariance],
        "ros2_linear_acceleration_covariance": [float(v) for v in
                                                first.linear_acceleration_covariance],
    }
    if site_from:
        extra["from_file_metadata"] = site_from
    if damage is not None:
        extra["recovered"] = {"damage": damage, "messages_kept": n}
    log = ImuLog(t_s=t, gyro=to_rfu(gyro, frame), accel=to_rfu(accel, frame), kind="rate",
                 rate_hz=rate_hz, latitude_rad=float(latitude_deg) * DEG,
                 longitude_rad=float(longitude_deg) * DEG, height_m=float(height_m),
                 segments=segments, source=src, body_frame="RFU", extra=extra)
    return validate_log(log)


def _merge(messages: dict[int, list], ids: list[int]) -> list:
    if len(ids) == 1:
        return messages.get(ids[0], [])
    # several channels of one topic: merged by log time (file order among equal times)
    out = [m for cid in ids for m in messages.get(cid, [])]
    order = {id(m): i for i, m in enumerate(out)}
    return sorted(out, key=lambda m: (m.log_time, order[id(m)]))


def _rec_float(rec: dict, key: str, src: str) -> float:
    v = rec.get(key)
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{src}: {EXPORT_METADATA} {key!r} = {v!r} is not a number; export "
                          "the file again")
    return float(v)


# ------------------------------------------------------------------------------------ writing


def stamp_ns(t_s: float) -> int:
    """Nearest integer nanosecond of ``t_s`` (exact rational rounding, ties to even)."""
    return round(Fraction(float(t_s)) * NS_PER_S)


def export_ros2(
    path: str | os.PathLike,
    log: ImuLog,
    *,
    topic: str = "/imu",
    frame_id: str = "imu",
    body_frame: str = ROS_BODY_FRAME,
) -> int:
    """Write ``log`` as ``sensor_msgs/msg/Imu`` messages (CDR) in a ROS 2 MCAP file, atomically.

    One message per sample: ``header.stamp`` = ``log_time`` = ``publish_time`` = ``t_s``
    rounded to the nearest nanosecond; ``header.frame_id`` = ``frame_id``; angular velocity
    (rad/s) and linear acceleration (m/s^2) in ``body_frame`` (``FLU`` by default, REP-103;
    ``RFU`` writes kfjax's axes as stored); increments become rates; zero (unknown) covariances;
    no orientation (``orientation_covariance[0] = -1``).  The site, rate and segments go in the
    ``kfjax.ros2_export`` metadata record.  Returns the number of messages written.

    Raises :class:`ConfigError` for times before 0 or after 2038 (``int32`` seconds) and for an
    unknown frame.
    """
    from mcap_ros2.writer import Writer

    frame = _frame(body_frame, "export ros2")
    if not topic.startswith("/"):
        raise ConfigError(f"topic {topic!r}: a ROS 2 topic starts with '/', e.g. /imu")
    omega, f = log.rates()
    omega = from_rfu(omega, frame)
    f = from_rfu(f, frame)
    t = np.asarray(log.t_s, dtype=np.float64)
    n = t.shape[0]
    if n == 0:
        raise ConfigError(f"{log.source}: the log has no samples to export")
    if not np.all(np.isfinite(t)):
        raise ConfigError(f"{log.source}: non-finite time stamps cannot be written as ROS stamps")
    ns = [stamp_ns(v) for v in t.tolist()]
    if ns[0] < 0 or ns[-1] > _INT32_MAX * NS_PER_S or min(ns) < 0:
        raise ConfigError(f"{log.source}: sample times {t.min():.9g}..{t.max():.9g} s do not fit "
                          "ROS 2 stamps (0 to 2^31 - 1 s, MCAP log times >= 0): shift the times")
    record = {
        "format": EXPORT_FORMAT, "topic": topic, "body_frame": frame, "frame_id": frame_id,
        "latitude_deg": log.latitude_rad / DEG, "longitude_deg": log.longitude_rad / DEG,
        "height_m": float(log.height_m), "rate_hz": float(log.rate_hz),
        "source_sample_kind": log.kind, "segments": [s.to_dict() for s in log.segments],
        "n_samples": n,
    }
    try:
        record_json = json.dumps(jsonable(record), allow_nan=False)
    except ValueError as exc:
        raise ConfigError(f"{log.source}: the log's metadata is not finite ({exc})") from None
    w_rows = omega.tolist()
    f_rows = f.tolist()
    with atomic_output(path) as out:
        writer = Writer(out)
        schema = writer.register_msgdef(IMU_TYPE, IMU_MSGDEF)
        writer.add_metadata(EXPORT_METADATA, {"json": record_json})
        orientation = {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0}
        for k in range(n):
            v = ns[k]
            wk, fk = w_rows[k], f_rows[k]
            msg = {
                "header": {"stamp": {"sec": v // NS_PER_S, "nanosec": v % NS_PER_S},
                           "frame_id": frame_id},
                "orientation": orientation,
                "orientation_covariance": _ABSENT_COV,
                "angular_velocity": {"x": wk[0], "y": wk[1], "z": wk[2]},
                "angular_velocity_covariance": _NO_COV,
                "linear_acceleration": {"x": fk[0], "y": fk[1], "z": fk[2]},
                "linear_acceleration_covariance": _NO_COV,
            }
            writer.write_message(topic, schema, msg, log_time=v, publish_time=v, sequence=k)
        writer.finish()
    return n
