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
  ``accel_bias_x,y,z`` (m/s^2), as listed in ``series_columns`` and the channel metadata.
* Chunks are zstd-compressed (lossless: the float64 bits come back unchanged), chunk CRCs and the
  data-section CRC are written; other topics in the file are ignored on reading.

JSON floats are written with Python's shortest round-trip ``repr``, so metadata numbers come back
bit-exactly too.  Reading goes once through the file with ``mcap``'s :class:`StreamReader` (the
engine of ``NonSeekingReader``) with CRC validation, in *file order* (never sorted by log time, so
out-of-order blocks show up as time going backwards in :func:`kfjax._validate.validate_log`), and
checks that the footer is reached and that the declared sample count arrived: empty, truncated,
corrupted and foreign files raise :class:`FormatError`.  No pickle or eval; record, chunk and
block sizes are bounded by the file size and fixed limits.
"""

from __future__ import annotations

import json
import math
import os
import struct
from pathlib import Path
from typing import Any

import numpy as np

from ._data import ImuLog, Segment, Truth
from ._errors import ConfigError, FormatError
from ._files import atomic_output, jsonable
from ._units import DEG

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
#: Largest decompressed chunk a reader accepts (bytes).
MAX_CHUNK_BYTES = 1 << 30
#: Largest JSON metadata text a reader accepts (bytes).
MAX_METADATA_BYTES = 16 << 20
#: Seconds to nanoseconds (MCAP log_time unit).
NS_PER_S = 1_000_000_000
_U64_MAX = 2**64 - 1

_FIX_REWRITE = "re-create it with `kfjax import ...` or kfjax.save_log"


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


def write_log(path: str | os.PathLike, log: ImuLog, *, samples_per_message: int = 1000) -> None:
    """Write ``log`` as a native kfjax MCAP file (layout in the module docstring), atomically.

    **Arguments:**

    - ``path``: output file (``.mcap``); written through a temporary file in the same folder and
      renamed, so a crash never leaves a half-written file under ``path``.
    - ``log``: the data set (SI units, body axes RFU).  It is stored as is; validate it first
      (the loaders do) if it came from outside.
    - ``samples_per_message``: samples per ``/imu`` block (1 to ``MAX_SAMPLES_PER_MESSAGE``).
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
                   enable_data_crcs=True)
        w.start(profile="", library=f"kfjax {FORMAT_NAME} v{FORMAT_VERSION}")
        w.add_metadata(DATASET_METADATA, {"json": dataset_json})
        if truth_json is not None:
            w.add_metadata(TRUTH_METADATA, {"json": truth_json})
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
                          f"{_BLOCK_HEADER.size}-byte header; {_FIX_REWRITE}")
    magic, version, cols, rows, _ = _BLOCK_HEADER.unpack_from(data)
    if magic != _BLOCK_MAGIC or version != _BLOCK_VERSION:
        raise FormatError(f"{where}: block header {magic!r} v{version} is not a kfjax block "
                          f"(expected {_BLOCK_MAGIC!r} v{_BLOCK_VERSION}); {_FIX_REWRITE}")
    if cols != n_cols:
        raise FormatError(f"{where}: block has {cols} columns, expected {n_cols}; {_FIX_REWRITE}")
    if rows > MAX_SAMPLES_PER_MESSAGE:
        raise FormatError(f"{where}: block claims {rows} samples (limit "
                          f"{MAX_SAMPLES_PER_MESSAGE}); the file is corrupted or hostile")
    if len(data) != _BLOCK_HEADER.size + 8 * rows * cols:
        raise FormatError(f"{where}: block claims {rows} x {cols} samples but holds "
                          f"{len(data) - _BLOCK_HEADER.size} bytes; the file is corrupted")
    return np.frombuffer(data, dtype="<f8", offset=_BLOCK_HEADER.size).reshape(rows, cols)


def _load_json(md, name: str, src: str) -> dict:
    text = md.metadata.get("json")
    if text is None:
        raise FormatError(f"{src}: metadata record {name!r} has no 'json' entry; {_FIX_REWRITE}")
    if len(text) > MAX_METADATA_BYTES:
        raise FormatError(f"{src}: metadata record {name!r} is {len(text)} bytes (limit "
                          f"{MAX_METADATA_BYTES}); the file is corrupted or hostile")
    try:
        obj = json.loads(text)
    except ValueError as exc:
        raise FormatError(f"{src}: metadata record {name!r} is not valid JSON ({exc}); "
                          f"{_FIX_REWRITE}") from None
    if not isinstance(obj, dict):
        raise FormatError(f"{src}: metadata record {name!r} is not a JSON object; {_FIX_REWRITE}")
    return obj


def _scan_records(path: Path, src: str):
    """One CRC-validated pass: (metadata by name, channels by id, messages in file order)."""
    import zstandard  # noqa: F401  (mcap's dependency; errors below)
    from mcap.exceptions import McapError
    from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
    from mcap.stream_reader import MAGIC_SIZE, StreamReader, breakup_chunk

    size = path.stat().st_size
    if size == 0:
        raise FormatError(f"{src}: file is empty (0 bytes); {_FIX_REWRITE}")
    with open(path, "rb") as f:
        head = f.read(MAGIC_SIZE)
        if head != b"\x89MCAP0\r\n":
            raise FormatError(f"{src}: not an MCAP file (starts with {head[:8]!r}); give a native "
                              "kfjax .mcap, or import the data with `kfjax import psins|csv`")
        f.seek(0)
        metadata: dict[str, Any] = {}
        schemas: dict[int, Any] = {}
        channels: dict[int, Any] = {}
        messages: list[Any] = []
        footer = False
        try:
            reader = StreamReader(f, emit_chunks=True, validate_crcs=True,
                                  record_size_limit=size)

            def handle(rec):
                if isinstance(rec, Schema):
                    schemas[rec.id] = rec
                elif isinstance(rec, Channel):
                    channels[rec.id] = rec
                elif isinstance(rec, Message):
                    messages.append(rec)

            for rec in reader.records:
                if isinstance(rec, Chunk):
                    if rec.uncompressed_size > MAX_CHUNK_BYTES:
                        raise FormatError(f"{src}: a chunk claims {rec.uncompressed_size} bytes "
                                          f"uncompressed (limit {MAX_CHUNK_BYTES}); the file is "
                                          "corrupted or hostile")
                    for r in breakup_chunk(rec, validate_crc=True):
                        handle(r)
                elif isinstance(rec, Metadata):
                    if rec.name not in metadata:
                        metadata[rec.name] = rec
                elif isinstance(rec, Footer):
                    footer = True
                else:
                    handle(rec)
        except FormatError:
            raise
        except (McapError, ValueError, struct.error, EOFError, UnicodeDecodeError, KeyError,
                IndexError, OverflowError, MemoryError, RuntimeError, zstandard.ZstdError) as exc:
            kind = type(exc).__name__
            what = ("corrupted (CRC check failed)" if "crc" in str(exc).lower() or "CRC" in kind
                    else "truncated or corrupted")
            raise FormatError(f"{src}: MCAP file is {what} ({kind}: {' '.join(str(exc).split())}"
                              f"); the data cannot be trusted: {_FIX_REWRITE} from the original "
                              "recording") from None
        if not footer:
            raise FormatError(f"{src}: MCAP file is truncated (no footer); {_FIX_REWRITE}")
    return metadata, schemas, channels, messages


def _read_channel(topic, columns, channels, messages, src) -> np.ndarray | None:
    ids = {cid for cid, ch in channels.items() if ch.topic == topic}
    if not ids:
        return None
    for cid in ids:
        ch = channels[cid]
        if ch.message_encoding != MESSAGE_ENCODING:
            raise FormatError(f"{src}: channel {topic} has message encoding "
                              f"{ch.message_encoding!r}, expected {MESSAGE_ENCODING!r}; "
                              f"{_FIX_REWRITE}")
        if ch.metadata.get("columns") is not None and ch.metadata["columns"] != ",".join(columns):
            raise FormatError(f"{src}: channel {topic} has columns {ch.metadata['columns']!r}, "
                              f"expected {','.join(columns)!r}; {_FIX_REWRITE}")
    blocks = [
        _decode_block(m.data, len(columns), f"{src}: channel {topic} block {i}")
        for i, m in enumerate(mm for mm in messages if mm.channel_id in ids)
    ]
    if not blocks:
        return np.empty((0, len(columns)), dtype=np.float64)
    return np.concatenate(blocks, axis=0).astype(np.float64, copy=False)


def _num(d: dict, key: str, src: str, *, required: bool = True, default=None) -> float:
    if key not in d or d[key] is None:
        if required:
            fix = {"latitude_deg": "give --latitude-deg when importing",
                   "rate_hz": "give --rate-hz when importing"}.get(key, _FIX_REWRITE)
            raise FormatError(f"{src}: dataset metadata lacks {key!r}; {fix}")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{src}: dataset metadata {key!r} = {v!r} is not a number; "
                          f"{_FIX_REWRITE}")
    return float(v)


def read_log(path: str | os.PathLike, *, recover: bool = False) -> ImuLog:
    """Read a native kfjax MCAP file written by :func:`write_log`; arrays come back bit-exactly.

    The result is *not* validated here (use :func:`kfjax._io.load_log`, which is).  Raises
    :class:`FormatError` for a missing, empty, truncated, corrupted (CRC) or foreign file, or one
    whose sample count differs from the count its metadata declares.
    """
    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    metadata, _schemas, channels, messages = _scan_records(path, src)
    if DATASET_METADATA not in metadata:
        raise FormatError(f"{src}: MCAP file has no {DATASET_METADATA!r} metadata record, so it "
                          "is not a kfjax data set; convert it (e.g. `kfjax import ...`) first")
    ds = _load_json(metadata[DATASET_METADATA], DATASET_METADATA, src)
    if ds.get("format") != FORMAT_NAME:
        raise FormatError(f"{src}: metadata format is {ds.get('format')!r}, expected "
                          f"{FORMAT_NAME!r}; not a kfjax data set")
    version = ds.get("format_version")
    if not isinstance(version, int) or version > FORMAT_VERSION:
        raise FormatError(f"{src}: kfjax format version {version!r} is not supported (this kfjax "
                          f"reads up to {FORMAT_VERSION}); upgrade kfjax")

    table = _read_channel(IMU_TOPIC, IMU_COLUMNS, channels, messages, src)
    if table is None:
        raise FormatError(f"{src}: no {IMU_TOPIC} channel; {_FIX_REWRITE}")
    n_declared = ds.get("n_samples")
    if isinstance(n_declared, int) and n_declared != table.shape[0]:
        raise FormatError(f"{src}: metadata declares {n_declared} samples but the file holds "
                          f"{table.shape[0]}; the file is truncated or corrupted: {_FIX_REWRITE}")

    kind = ds.get("sample_kind")
    if kind not in ("rate", "increment"):
        raise FormatError(f"{src}: dataset metadata sample_kind={kind!r}, expected 'rate' or "
                          f"'increment'; {_FIX_REWRITE}")
    segs_raw = ds.get("segments", [])
    try:
        segments = tuple(Segment.from_dict(s) for s in segs_raw)
    except (TypeError, AttributeError) as exc:
        raise FormatError(f"{src}: dataset metadata segments are malformed ({exc}); "
                          f"{_FIX_REWRITE}") from None
    extra = ds.get("extra", {})
    if not isinstance(extra, dict):
        raise FormatError(f"{src}: dataset metadata 'extra' is not an object; {_FIX_REWRITE}")

    truth = None
    if TRUTH_METADATA in metadata:
        truth = _read_truth(metadata[TRUTH_METADATA], channels, messages, src)

    return ImuLog(
        t_s=np.ascontiguousarray(table[:, 0]),
        gyro=np.ascontiguousarray(table[:, 1:4]),
        accel=np.ascontiguousarray(table[:, 4:7]),
        kind=kind,
        rate_hz=_num(ds, "rate_hz", src),
        latitude_rad=_num(ds, "latitude_deg", src) * DEG,
        longitude_rad=_num(ds, "longitude_deg", src, required=False, default=0.0) * DEG,
        height_m=_num(ds, "height_m", src, required=False, default=0.0),
        segments=segments,
        truth=truth,
        source=src,
        body_frame=str(ds.get("body_frame", "RFU")),
        extra=extra,
    )


def _read_truth(md, channels, messages, src) -> Truth:
    d = _load_json(md, TRUTH_METADATA, src)
    try:
        gb = np.asarray(d["gyro_bias_rad_per_s"], dtype=np.float64)
        ab = np.asarray(d["accel_bias_m_per_s2"], dtype=np.float64)
        att = tuple(float(v) for v in d["initial_roll_pitch_heading_deg"])
        noise = d.get("noise", {})
        cols = list(d.get("series_columns", []))
    except (KeyError, TypeError, ValueError) as exc:
        raise FormatError(f"{src}: truth metadata is malformed ({type(exc).__name__}: {exc}); "
                          f"{_FIX_REWRITE}") from None
    if gb.shape != (3,) or ab.shape != (3,) or len(att) != 3 or not isinstance(noise, dict):
        raise FormatError(f"{src}: truth metadata has wrong shapes (biases need 3 values, "
                          f"attitude 3); {_FIX_REWRITE}")
    series: dict[str, np.ndarray | None] = {}
    if cols:
        table = _read_channel(TRUTH_TOPIC, cols, channels, messages, src)
        if table is None:
            raise FormatError(f"{src}: truth metadata lists series {cols} but there is no "
                              f"{TRUTH_TOPIC} channel; {_FIX_REWRITE}")
        n_declared = d.get("series_n_samples")
        if isinstance(n_declared, int) and n_declared != table.shape[0]:
            raise FormatError(f"{src}: truth declares {n_declared} series samples but the file "
                              f"holds {table.shape[0]}; the file is truncated or corrupted")
        idx = {c: i for i, c in enumerate(cols)}

        def grab(names):
            if names[0] not in idx:
                return None
            return np.ascontiguousarray(table[:, [idx[c] for c in names]])

        series["series_t_s"] = np.ascontiguousarray(table[:, idx["t_s"]]) if "t_s" in idx else None
        series["series_quat_bn"] = grab(("q0", "q1", "q2", "q3"))
        series["series_gyro_bias_rad_per_s"] = grab(("gyro_bias_x", "gyro_bias_y",
                                                     "gyro_bias_z"))
        series["series_accel_bias_m_per_s2"] = grab(("accel_bias_x", "accel_bias_y",
                                                     "accel_bias_z"))
    return Truth(gyro_bias_rad_per_s=gb, accel_bias_m_per_s2=ab, noise=noise,
                 initial_roll_pitch_heading_deg=att, **series)
