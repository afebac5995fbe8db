"""Native kfjax MCAP files: :func:`write_log` and :func:`read_log` (bit-exact round trip).

Layout of a native file (format ``kfjax-imu``, ``FORMAT_VERSION`` 1)
-------------------------------------------------------------------
* Metadata record ``"kfjax.dataset"``: ``{"json": <JSON text>}`` holding :meth:`ImuLog.metadata`
  (``latitude_deg``, ``longitude_deg``, ``height_m``, ``rate_hz``, ``sample_kind`` "rate" or
  "increment", ``body_frame`` (always "RFU" inside kfjax), ``segments``, optional ``extra``) plus
  ``format`` = "kfjax-imu", ``format_version``, ``n_samples``, ``n_blocks`` and ``imu_columns``.
* Channel ``"/imu"`` (schema ``"kfjax.ImuBlock"``, schema encoding ``"kfjax-layout"`` whose data is
  this layout as JSON text; message encoding ``"kfjax-f64le"``).  Each message is one *block* of
  samples: a 16-byte header ``<4s H H I I`` = (b"KFJB", version 1, n_cols, n_rows, 0), then
  ``n_rows x n_cols`` little-endian float64, row-major.  ``/imu`` has 7 columns
  ``t_s, gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z`` (SI: s; rad/s and m/s^2 for rate
  data, rad and m/s for increment data; body axes RFU).  ``log_time`` = ``publish_time`` = the
  block's first sample time in ns (clamped to >= 0), ``sequence`` = block index.
* For simulated data, metadata record ``"kfjax.truth"``: ``{"json": ...}`` with
  ``gyro_bias_rad_per_s``, ``accel_bias_m_per_s2`` (3 floats each), ``noise`` (dict),
  ``initial_roll_pitch_heading_deg`` and ``series_columns``; the optional truth series go in
  channel ``"/truth"`` (schema ``"kfjax.TruthBlock"``), blocks as above whose columns are
  ``t_s`` then, when present, ``q0 q1 q2 q3`` (scalar-first b->n), ``gyro_bias_x,y,z`` (rad/s),
  ``accel_bias_x,y,z`` (m/s^2), for moving logs ``lat_rad lon_rad height_m`` and
  ``vel_e vel_n vel_u`` (m/s, the reference trajectory), as listed in ``series_columns`` and the
  channel metadata (older files without them read as before).
* Chunks are zstd-compressed (lossless: the float64 bits come back unchanged); chunk CRCs, the
  data-section CRC and the summary CRC are written, and each metadata record also carries
  ``"json_crc32"`` (CRC-32 of its JSON text, 8 hex digits; optional on reading).  The metadata
  records come right after the header, before any chunk, so a truncated file keeps them.  Other
  topics in the file are ignored on reading.

JSON floats are written with Python's shortest round-trip ``repr``, so metadata numbers come back
bit-exactly too.

Reading is :func:`read_log` over :func:`kfjax.io.mcap_scan.scan_mcap`, kfjax's own strict pass
over the MCAP records in file order with every CRC of the file checked; :func:`read_log` checks
each metadata record's ``json_crc32`` as well.  Empty, truncated, corrupted and foreign files
raise :class:`FormatError` naming the byte offset and chunk of the damage and how many samples
lie before it; ``read_log(..., recover=True)`` keeps those samples and issues a
:class:`RecoveryWarning` instead.  No pickle or eval.
"""

from __future__ import annotations

import dataclasses
import json
import math
import os
import struct
import warnings
import zlib
from pathlib import Path
from typing import Any

import numpy as np

from kfjax.core.errors import ConfigError, FormatError, KfjaxWarning
from kfjax.core.units import DEG
from kfjax.io.data import ImuLog, Segment, Truth
from kfjax.io.files import atomic_output, jsonable
from kfjax.io.json_record import json_object
from kfjax.io.mcap_scan import REWRITE_ADVICE, McapScan, scan_mcap
from kfjax.io.validate import MIN_STATIC_SEGMENT_S

FORMAT_NAME = "kfjax-imu"
FORMAT_VERSION = 1
DATASET_METADATA = "kfjax.dataset"
TRUTH_METADATA = "kfjax.truth"
IMU_TOPIC = "/imu"
TRUTH_TOPIC = "/truth"
IMU_SCHEMA = "kfjax.ImuBlock"
TRUTH_SCHEMA = "kfjax.TruthBlock"
SCHEMA_ENCODING = "kfjax-layout"
MESSAGE_ENCODING = "kfjax-f64le"
IMU_COLUMNS = ("t_s", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")

_BLOCK_MAGIC = b"KFJB"
_BLOCK_HEADER = struct.Struct("<4sHHII")
_BLOCK_VERSION = 1
#: Largest block a reader accepts (samples per message).
MAX_SAMPLES_PER_MESSAGE = 10_000_000
#: Largest JSON metadata text a reader accepts (bytes).
MAX_METADATA_BYTES = 16 << 20
#: Seconds to nanoseconds (MCAP log_time unit).
NS_PER_S = 1_000_000_000
_U64_MAX = 2**64 - 1
#: Key of a metadata record's CRC-32 (8 hex digits) of its "json" text: the metadata records lie
#: outside the chunks, so without it only the data-section CRC would cover them.
JSON_CRC_KEY = "json_crc32"



def _layout_text(topic: str, columns: list[str]) -> bytes:
    return json.dumps(
        {
            "topic": topic,
            "header": "<4sHHII: magic 'KFJB', version, n_cols, n_rows, reserved",
            "payload": "n_rows x n_cols float64 little-endian, row-major",
            "columns": columns,
        }
    ).encode()


def _dumps(obj: Any, what: str) -> str:
    try:
        return json.dumps(jsonable(obj), allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ConfigError(f"cannot store {what} as JSON ({exc}): use finite numbers, strings, "
                          "lists and dicts only") from None


def _ns(t: float) -> int:
    if not math.isfinite(t) or t <= 0:
        return 0
    return min(int(round(t * NS_PER_S)), _U64_MAX)


def _add_blocks(writer, channel_id: int, table: np.ndarray, samples_per_message: int) -> None:
    """One message per block of ``samples_per_message`` rows; log time = the block's first t."""
    for b in range(-(-table.shape[0] // samples_per_message)):
        rows = table[b * samples_per_message:(b + 1) * samples_per_message]
        ns = _ns(float(rows[0, 0]))
        writer.add_message(channel_id, log_time=ns, data=_block_bytes(rows), publish_time=ns,
                           sequence=b)


def _block_bytes(rows: np.ndarray) -> bytes:
    rows = np.ascontiguousarray(rows, dtype="<f8")
    header = _BLOCK_HEADER.pack(_BLOCK_MAGIC, _BLOCK_VERSION, rows.shape[1], rows.shape[0], 0)
    return header + rows.tobytes()


def _truth_series(truth: Truth) -> tuple[list[str], np.ndarray | None]:
    parts = [
        ("quat_bn", ("q0", "q1", "q2", "q3"), truth.series_quat_bn, 4),
        ("gyro_bias", ("gyro_bias_x", "gyro_bias_y", "gyro_bias_z"),
         truth.series_gyro_bias_rad_per_s, 3),
        ("accel_bias", ("accel_bias_x", "accel_bias_y", "accel_bias_z"),
         truth.series_accel_bias_m_per_s2, 3),
        ("position_llh", ("lat_rad", "lon_rad", "height_m"), truth.series_position_llh, 3),
        ("vel_enu", ("vel_e", "vel_n", "vel_u"), truth.series_vel_enu_m_per_s, 3),
    ]
    present = [p for p in parts if p[2] is not None]
    if truth.series_t_s is None:
        if present:
            raise ConfigError("truth series given without series_t_s: set Truth.series_t_s")
        return [], None
    t = np.asarray(truth.series_t_s, dtype=np.float64).reshape(-1)
    columns = ["t_s"]
    arrays = [t[:, None]]
    for name, cols, arr, width in present:
        a = np.asarray(arr, dtype=np.float64)
        if a.shape != (t.shape[0], width):
            raise ConfigError(f"truth series {name} has shape {a.shape}, expected "
                              f"({t.shape[0]}, {width}) to match series_t_s")
        columns.extend(cols)
        arrays.append(a)
    return columns, np.concatenate(arrays, axis=1)


def _json_record(text: str) -> dict[str, str]:
    return {"json": text, JSON_CRC_KEY: f"{zlib.crc32(text.encode()):08x}"}


def write_log(path: str | os.PathLike, log: ImuLog, *, samples_per_message: int = 1000,
              chunk_bytes: int = 1 << 20) -> None:
    """Write ``log`` as a native kfjax MCAP file (layout in the module docstring), atomically.

    **Arguments:**

    - ``path``: output file (``.mcap``); written through a temporary file in the same folder and
      renamed, so a crash never leaves a half-written file under ``path``.
    - ``log``: the data set (SI units, body axes RFU).  It is stored as is; validate it first
      (the loaders do) if it came from outside.
    - ``samples_per_message``: samples per ``/imu`` block (1 to ``MAX_SAMPLES_PER_MESSAGE``).
    - ``chunk_bytes``: uncompressed bytes after which an MCAP chunk is closed (default 1 MiB);
      a truncated file keeps its whole chunks (``read_log(..., recover=True)``), so smaller
      chunks lose less.
    """
    from mcap.writer import CompressionType, Writer

    spm = int(samples_per_message)
    if not 1 <= spm <= MAX_SAMPLES_PER_MESSAGE:
        raise ConfigError(f"samples_per_message must be 1..{MAX_SAMPLES_PER_MESSAGE}, got {spm}")
    t = np.asarray(log.t_s, dtype=np.float64).reshape(-1)
    gyro = np.asarray(log.gyro, dtype=np.float64)
    accel = np.asarray(log.accel, dtype=np.float64)
    n = t.shape[0]
    if gyro.shape != (n, 3) or accel.shape != (n, 3):
        raise ConfigError(f"log arrays disagree: t_s {t.shape}, gyro {gyro.shape}, accel "
                          f"{accel.shape}; expected (N,), (N, 3), (N, 3)")
    table = np.empty((n, 7), dtype="<f8")
    table[:, 0] = t
    table[:, 1:4] = gyro
    table[:, 4:7] = accel
    n_blocks = -(-n // spm)

    dataset = dict(log.metadata())
    dataset.update(format=FORMAT_NAME, format_version=FORMAT_VERSION, n_samples=n,
                   n_blocks=n_blocks, imu_columns=list(IMU_COLUMNS))
    dataset_json = _dumps(dataset, "the dataset metadata")

    truth_json = None
    truth_cols: list[str] = []
    truth_table = None
    if log.truth is not None:
        tr = log.truth
        truth_cols, truth_table = _truth_series(tr)
        truth_json = _dumps(
            {
                "gyro_bias_rad_per_s": np.asarray(tr.gyro_bias_rad_per_s, np.float64).tolist(),
                "accel_bias_m_per_s2": np.asarray(tr.accel_bias_m_per_s2, np.float64).tolist(),
                "noise": tr.noise,
                "initial_roll_pitch_heading_deg": [float(v) for v in
                                                   tr.initial_roll_pitch_heading_deg],
                "series_columns": truth_cols,
                "series_n_samples": 0 if truth_table is None else int(truth_table.shape[0]),
            },
            "the truth",
        )

    with atomic_output(path) as f:
        w = Writer(f, compression=CompressionType.ZSTD, enable_crcs=True,
                   enable_data_crcs=True, chunk_size=max(1, int(chunk_bytes)))
        w.start(profile="", library=f"kfjax {FORMAT_NAME} v{FORMAT_VERSION}")
        # the metadata records come first, before any chunk: a truncated file keeps them
        w.add_metadata(DATASET_METADATA, _json_record(dataset_json))
        if truth_json is not None:
            w.add_metadata(TRUTH_METADATA, _json_record(truth_json))
        sid = w.register_schema(IMU_SCHEMA, SCHEMA_ENCODING,
                                _layout_text(IMU_TOPIC, list(IMU_COLUMNS)))
        cid = w.register_channel(IMU_TOPIC, MESSAGE_ENCODING, sid,
                                 {"columns": ",".join(IMU_COLUMNS),
                                  "sample_kind": str(log.kind)})
        _add_blocks(w, cid, table, spm)
        if truth_table is not None:
            tsid = w.register_schema(TRUTH_SCHEMA, SCHEMA_ENCODING,
                                     _layout_text(TRUTH_TOPIC, truth_cols))
            tcid = w.register_channel(TRUTH_TOPIC, MESSAGE_ENCODING, tsid,
                                      {"columns": ",".join(truth_cols)})
            _add_blocks(w, tcid, truth_table, spm)
        w.finish()


# ----------------------------------------------------------------------------------- reading


def _decode_block(data: bytes, n_cols: int, where: str) -> np.ndarray:
    if len(data) < _BLOCK_HEADER.size:
        raise FormatError(f"{where}: block of {len(data)} bytes is shorter than its "
                          f"{_BLOCK_HEADER.size}-byte header; {REWRITE_ADVICE}")
    magic, version, cols, rows, _ = _BLOCK_HEADER.unpack_from(data)
    if magic != _BLOCK_MAGIC or version != _BLOCK_VERSION:
        raise FormatError(f"{where}: block header {magic!r} v{version} is not a kfjax block "
                          f"(expected {_BLOCK_MAGIC!r} v{_BLOCK_VERSION}); {REWRITE_ADVICE}")
    if cols != n_cols:
        raise FormatError(f"{where}: block has {cols} columns, expected {n_cols}; {REWRITE_ADVICE}")
    if rows > MAX_SAMPLES_PER_MESSAGE:
        raise FormatError(f"{where}: block claims {rows} samples (limit "
                          f"{MAX_SAMPLES_PER_MESSAGE}); the file is corrupted or hostile")
    if len(data) != _BLOCK_HEADER.size + 8 * rows * cols:
        raise FormatError(f"{where}: block claims {rows} x {cols} samples but holds "
                          f"{len(data) - _BLOCK_HEADER.size} bytes; the file is corrupted")
    return np.frombuffer(data, dtype="<f8", offset=_BLOCK_HEADER.size).reshape(rows, cols)


def _load_json(md: dict, name: str, src: str) -> dict:
    text = md.get("json")
    if text is None:
        raise FormatError(f"{src}: metadata record {name!r} has no 'json' entry; {REWRITE_ADVICE}")
    stored = md.get(JSON_CRC_KEY)
    if stored is not None and len(text) <= MAX_METADATA_BYTES:
        crc = f"{zlib.crc32(text.encode()):08x}"
        if stored != crc:
            raise FormatError(f"{src}: metadata record {name!r} is corrupted (its CRC "
                              f"{stored!r} does not match {crc!r}); re-export the file from the "
                              "original recording")
    obj = json_object(text, f"{src}: metadata record {name!r}", limit=MAX_METADATA_BYTES,
                      fix=REWRITE_ADVICE)
    return obj


def _channel_blocks(topic, columns, channels, messages, src) -> list[np.ndarray] | None:
    """The decoded blocks (views) of channel ``topic``, in file order; None if no such channel."""
    ids = {cid for cid, ch in channels.items() if ch.topic == topic}
    if not ids:
        return None
    for cid in ids:
        ch = channels[cid]
        if ch.message_encoding != MESSAGE_ENCODING:
            raise FormatError(f"{src}: channel {topic} has message encoding "
                              f"{ch.message_encoding!r}, expected {MESSAGE_ENCODING!r}; "
                              f"{REWRITE_ADVICE}")
        if ch.metadata.get("columns") is not None and ch.metadata["columns"] != ",".join(columns):
            raise FormatError(f"{src}: channel {topic} has columns {ch.metadata['columns']!r}, "
                              f"expected {','.join(columns)!r}; {REWRITE_ADVICE}")
    return [
        _decode_block(data, len(columns), f"{src}: channel {topic} block {i}")
        for i, data in enumerate(d for cid, _seq, _lt, d in messages if cid in ids)
    ]


def _consecutive_blocks(messages, channels) -> tuple[list, list[str]]:
    """Recovering: each kfjax channel's blocks only as long as their sequence numbers run
    0, 1, 2, ... (``write_log`` numbers the blocks), so a block lost to damage that the
    data-section CRC found but could not place never leaves a hole in the data."""
    ours = {cid for cid, ch in channels.items() if ch.message_encoding == MESSAGE_ENCODING}
    seen: dict[int, int] = {}
    broken: set[int] = set()
    kept, notes = [], []
    for m in messages:
        cid, seq = m[0], m[1]
        if cid in ours:
            if cid in broken:
                continue
            k = seen.get(cid, 0)
            if seq != k:
                broken.add(cid)
                notes.append(f"{channels[cid].topic} block {k} is missing or out of place: its "
                             "blocks from there on are dropped")
                continue
            seen[cid] = k + 1
        kept.append(m)
    return kept, notes


def _read_channel(topic, columns, channels, messages, src) -> np.ndarray | None:
    blocks = _channel_blocks(topic, columns, channels, messages, src)
    if blocks is None:
        return None
    if not blocks:
        return np.empty((0, len(columns)), dtype=np.float64)
    return np.concatenate(blocks, axis=0).astype(np.float64, copy=False)


def _read_imu(channels, messages, src):
    """``(t_s, gyro, accel)`` of the /imu channel as contiguous float64 arrays, filled block by
    block (cache-friendly: no (N, 7) table and no strided column copies); None if no channel."""
    blocks = _channel_blocks(IMU_TOPIC, IMU_COLUMNS, channels, messages, src)
    if blocks is None:
        return None
    n = sum(b.shape[0] for b in blocks)
    t = np.empty(n)
    gyro = np.empty((n, 3))
    accel = np.empty((n, 3))
    i = 0
    for b in blocks:
        j = i + b.shape[0]
        t[i:j] = b[:, 0]
        gyro[i:j] = b[:, 1:4]
        accel[i:j] = b[:, 4:7]
        i = j
    return t, gyro, accel


def _foreign_hint(scan: McapScan) -> str:
    """What the user should do with an MCAP file that is not a kfjax data set."""
    rows = scan.channel_table()
    imu = [r for r in rows if (r["schema"] or "").replace("/msg/", "/") == "sensor_msgs/Imu"]
    if imu:
        topics = ", ".join(r["topic"] for r in imu)
        return (f"it holds ROS 2 sensor_msgs/msg/Imu messages on {topics}: convert it with "
                "`kfjax import ros2 FILE --out OUT.mcap` (choose --topic and --body-frame)")
    listed = ", ".join(f"{r['topic']} ({r['schema']})" for r in rows[:5]) or "no channels"
    return (f"its channels are {listed}: convert the data with `kfjax import ros2|csv|npz ...` "
            "first")


def _num(d: dict, key: str, src: str, *, required: bool = True, default=None) -> float:
    if key not in d or d[key] is None:
        if required:
            fix = {"latitude_deg": "give --latitude-deg when importing",
                   "rate_hz": "give --rate-hz when importing"}.get(key, REWRITE_ADVICE)
            raise FormatError(f"{src}: dataset metadata lacks {key!r}; {fix}")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{src}: dataset metadata {key!r} = {v!r} is not a number; "
                          f"{REWRITE_ADVICE}")
    return float(v)


class RecoveryWarning(KfjaxWarning):
    """``recover=True`` kept the whole chunks before damage in a file; the rest is lost."""


def _damage_message(src: str, scan: McapScan, n_kept: int, n_declared, t_kept) -> str:
    if scan.data_intact:
        return (f"{src}: MCAP file is {scan.damage} (the samples themselves are intact: all "
                f"{n_kept} of them lie before the damage); re-export it, or pass --recover to "
                f"keep the {n_kept} samples before the damage")
    of = f" of the {n_declared} its metadata declares" if isinstance(n_declared, int) else ""
    if n_kept == 0:
        return (f"{src}: MCAP file is {scan.damage}; no whole chunk of samples lies before the "
                "damage (0 samples reached), so nothing can be recovered: re-export it from the "
                "original recording")
    upto = f", up to t={t_kept:.6g} s" if t_kept is not None else ""
    return (f"{src}: MCAP file is {scan.damage}; {n_kept} samples{of} lie in whole chunks "
            f"before the damage ({scan.n_chunks} chunk(s){upto}): re-export it, or pass "
            f"--recover to keep the {n_kept} samples before the damage")


def _clip_segments(segments, t_end: float):
    """Segments of a recovered log: those starting after the last kept sample are dropped, one
    that straddles it ends there.  Returns (segments, names of the dropped/clipped ones)."""
    out, changed = [], []
    for s in segments:
        try:
            a, b = float(s.start_s), float(s.end_s)
        except (TypeError, ValueError):
            out.append(s)
            continue
        if a >= t_end:
            changed.append(f"{s.name} dropped")
        elif b > t_end:
            if s.kind == "static" and t_end - a < MIN_STATIC_SEGMENT_S:
                changed.append(f"{s.name} dropped (too short after the cut)")
                continue
            out.append(dataclasses.replace(s, end_s=t_end))
            changed.append(f"{s.name} cut at {t_end:.6g} s")
        else:
            out.append(s)
    return tuple(out), changed


def read_log(path: str | os.PathLike, *, recover: bool = False) -> ImuLog:
    """Read a native kfjax MCAP file written by :func:`write_log`; arrays come back bit-exactly.

    Every CRC is checked (chunks, data section, summary, metadata JSON), in one pass in *file
    order* (see :func:`scan_mcap`).  The result is *not* validated here (use
    :func:`kfjax.io.load.load_log`, which is).  Raises :class:`FormatError` with a one-line message
    for a missing, empty, truncated, corrupted or foreign file, or one whose sample count
    differs from the count its metadata declares.

    **Arguments:**

    - ``path``: the ``.mcap`` file.
    - ``recover``: for a truncated or corrupted file, keep the samples of the whole, CRC-checked
      chunks before the damage instead of refusing it: a :class:`RecoveryWarning` (one line:
      samples and seconds kept, what was lost) is issued, the declared sample count may exceed
      what is kept, segments beyond the kept data are dropped or cut, and a truth series is
      kept as far as it reaches.  A file damaged before its dataset metadata, or in its first
      chunk of samples, cannot be recovered (FormatError).
    """
    path = Path(path)
    src = str(path)
    scan = scan_mcap(path)
    damaged = scan.damage is not None
    if DATASET_METADATA not in scan.metadata:
        if damaged:
            raise FormatError(f"{src}: MCAP file is {scan.damage}, and no {DATASET_METADATA!r} "
                              "metadata record lies before the damage, so nothing can be "
                              "recovered: re-export it from the original recording")
        raise FormatError(f"{src}: MCAP file has no {DATASET_METADATA!r} metadata record, so it "
                          f"is not a kfjax data set (foreign schema); {_foreign_hint(scan)}")
    ds = _load_json(scan.metadata[DATASET_METADATA], DATASET_METADATA, src)
    if ds.get("format") != FORMAT_NAME:
        raise FormatError(f"{src}: metadata format is {ds.get('format')!r}, expected "
                          f"{FORMAT_NAME!r}; not a kfjax data set: {_foreign_hint(scan)}")
    version = ds.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise FormatError(f"{src}: kfjax format version {version!r} is not supported (this kfjax "
                          f"reads up to {FORMAT_VERSION}); upgrade kfjax")

    channels, messages = scan.channels, scan.messages
    seq_notes: list[str] = []
    if damaged:
        messages, seq_notes = _consecutive_blocks(messages, channels)
    imu = _read_imu(channels, messages, src)
    if imu is None and not damaged and ds.get("n_samples") != 0:
        raise FormatError(f"{src}: no {IMU_TOPIC} channel; {REWRITE_ADVICE}")
    if imu is None:
        imu = (np.empty(0), np.empty((0, 3)), np.empty((0, 3)))
    t_s, gyro, accel = imu
    n_declared = ds.get("n_samples")
    n_kept = int(t_s.shape[0])
    t_kept = float(t_s[-1]) if n_kept else None
    if damaged and (not recover or n_kept == 0):
        raise FormatError(_damage_message(src, scan, n_kept, n_declared, t_kept))
    if isinstance(n_declared, int) and (n_declared != n_kept if not damaged
                                        else n_kept > n_declared):
        raise FormatError(f"{src}: metadata declares {n_declared} samples but the file holds "
                          f"{n_kept}; the file is truncated or corrupted: {REWRITE_ADVICE}")

    kind = ds.get("sample_kind")
    if kind not in ("rate", "increment"):
        raise FormatError(f"{src}: dataset metadata sample_kind={kind!r}, expected 'rate' or "
                          f"'increment'; {REWRITE_ADVICE}")
    segs_raw = ds.get("segments", [])
    try:
        segments = tuple(Segment.from_dict(s) for s in segs_raw)
    except (TypeError, AttributeError) as exc:
        raise FormatError(f"{src}: dataset metadata segments are malformed ({exc}); "
                          f"{REWRITE_ADVICE}") from None
    extra = ds.get("extra", {})
    if not isinstance(extra, dict):
        raise FormatError(f"{src}: dataset metadata 'extra' is not an object; {REWRITE_ADVICE}")

    truth = None
    if TRUTH_METADATA in scan.metadata:
        truth = _read_truth(scan.metadata[TRUTH_METADATA], channels, messages, src, damaged)

    rate_hz = _num(ds, "rate_hz", src)
    if damaged:
        segments, changed = _clip_segments(segments, t_kept)
        lost = (f"{n_declared - n_kept} samples ({(n_declared - n_kept) / rate_hz:.1f} s at "
                f"{rate_hz:g} Hz) lost" if isinstance(n_declared, int) and rate_hz > 0
                else "the rest lost")
        segs = f"; segments {', '.join(changed)}" if changed else ""
        segs += "".join(f"; {note}" for note in seq_notes)
        warnings.warn(RecoveryWarning(
            f"{src}: recovered {n_kept} samples ({n_kept / rate_hz if rate_hz > 0 else 0:.1f} s, "
            f"up to t={t_kept:.6g} s) from {'the' if seq_notes else scan.n_chunks} whole "
            "chunk(s) before the damage "
            f"({scan.damage}); {lost}{segs}"), stacklevel=2)

    return ImuLog(
        t_s=t_s,
        gyro=gyro,
        accel=accel,
        kind=kind,
        rate_hz=rate_hz,
        latitude_rad=_num(ds, "latitude_deg", src) * DEG,
        longitude_rad=_num(ds, "longitude_deg", src, required=False, default=0.0) * DEG,
        height_m=_num(ds, "height_m", src, required=False, default=0.0),
        segments=segments,
        truth=truth,
        source=src,
        body_frame=str(ds.get("body_frame", "RFU")),
        extra=extra,
    )


def _read_truth(md, channels, messages, src, damaged: bool = False) -> Truth:
    d = _load_json(md, TRUTH_METADATA, src)
    try:
        gb = np.asarray(d["gyro_bias_rad_per_s"], dtype=np.float64)
        ab = np.asarray(d["accel_bias_m_per_s2"], dtype=np.float64)
        att = tuple(float(v) for v in d["initial_roll_pitch_heading_deg"])
        noise = d.get("noise", {})
        cols = list(d.get("series_columns", []))
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"{src}: truth metadata is malformed ({type(exc).__name__}: {exc}); "
                          f"{REWRITE_ADVICE}") from None
    if gb.shape != (3,) or ab.shape != (3,) or len(att) != 3 or not isinstance(noise, dict):
        raise FormatError(f"{src}: truth metadata has wrong shapes (biases need 3 values, "
                          f"attitude 3); {REWRITE_ADVICE}")
    series: dict[str, np.ndarray | None] = {}
    if cols:
        table = _read_channel(TRUTH_TOPIC, cols, channels, messages, src)
        if table is None and damaged:  # recovering: the truth series lay after the damage
            table = np.empty((0, len(cols)))
        if table is None:
            raise FormatError(f"{src}: truth metadata lists series {cols} but there is no "
                              f"{TRUTH_TOPIC} channel; {REWRITE_ADVICE}")
        n_declared = d.get("series_n_samples")
        if isinstance(n_declared, int) and (table.shape[0] > n_declared if damaged
                                            else n_declared != table.shape[0]):
            raise FormatError(f"{src}: truth declares {n_declared} series samples but the file "
                              f"holds {table.shape[0]}; the file is truncated or corrupted")
        if table.shape[0] == 0:  # recovering, nothing of the series survived
            cols = []
        idx = {c: i for i, c in enumerate(cols)}

        def grab(names):
            if names[0] not in idx:
                return None
            return np.ascontiguousarray(table[:, [idx[c] for c in names]])

        series["series_t_s"] = (np.ascontiguousarray(table[:, idx["t_s"]]) if "t_s" in idx
                                else None)
        series["series_quat_bn"] = grab(("q0", "q1", "q2", "q3"))
        series["series_gyro_bias_rad_per_s"] = grab(("gyro_bias_x", "gyro_bias_y",
                                                     "gyro_bias_z"))
        series["series_accel_bias_m_per_s2"] = grab(("accel_bias_x", "accel_bias_y",
                                                     "accel_bias_z"))
        series["series_position_llh"] = grab(("lat_rad", "lon_rad", "height_m"))
        series["series_vel_enu_m_per_s"] = grab(("vel_e", "vel_n", "vel_u"))
    return Truth(gyro_bias_rad_per_s=gb, accel_bias_m_per_s2=ab, noise=noise,
                 initial_roll_pitch_heading_deg=att, **series)
