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

Reading (:func:`scan_mcap`, then :func:`read_log`) is one strict pass of kfjax's own over the
MCAP records in *file order* (never sorted by log time, so out-of-order blocks show up as time
going backwards in :func:`kfjax.io.validate.validate_log`).  It does not use ``mcap``'s readers
because of their ``mcap`` 1.6 behaviours (``SeekingReader`` drops ``validate_crcs`` when it falls
back to the non-seeking path, reads nothing of a truncated file, ``iter_messages`` sorts by log
time).  Every CRC is checked: each chunk's, the data section's (bytes before ``DataEnd``), the
summary's (from the footer) and the metadata JSON's.  Each declared length is checked against the
bytes that remain before anything is read or allocated; a chunk's declared uncompressed size must
be at most ``MAX_CHUNK_BYTES`` and is decompressed in steps, so memory follows the real data.  A
chunk's records are kept only when the whole chunk is intact.  Empty, truncated, corrupted and
foreign files raise :class:`FormatError` naming the byte offset and chunk of the damage and how
many samples lie before it; ``read_log(..., recover=True)`` keeps those samples and issues a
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
#: Largest decompressed chunk a reader accepts (bytes).
MAX_CHUNK_BYTES = 1 << 30
#: Largest JSON metadata text a reader accepts (bytes).
MAX_METADATA_BYTES = 16 << 20
#: Seconds to nanoseconds (MCAP log_time unit).
NS_PER_S = 1_000_000_000
_U64_MAX = 2**64 - 1
#: Key of a metadata record's CRC-32 (8 hex digits) of its "json" text: the metadata records lie
#: outside the chunks, so without it only the data-section CRC would cover them.
JSON_CRC_KEY = "json_crc32"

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


def _load_json(md: dict, name: str, src: str) -> dict:
    text = md.get("json")
    if text is None:
        raise FormatError(f"{src}: metadata record {name!r} has no 'json' entry; {_FIX_REWRITE}")
    stored = md.get(JSON_CRC_KEY)
    if stored is not None and len(text) <= MAX_METADATA_BYTES:
        crc = f"{zlib.crc32(text.encode()):08x}"
        if stored != crc:
            raise FormatError(f"{src}: metadata record {name!r} is corrupted (its CRC "
                              f"{stored!r} does not match {crc!r}); re-export the file from the "
                              "original recording")
    obj = json_object(text, f"{src}: metadata record {name!r}", limit=MAX_METADATA_BYTES,
                      fix=_FIX_REWRITE)
    return obj


_MAGIC = b"\x89MCAP0\r\n"
_REC_HEAD = struct.Struct("<BQ")
_MSG_HEAD = struct.Struct("<HIQQ")
_CHUNK_HEAD = struct.Struct("<QQQII")
_OPCODES = {1: "Header", 2: "Footer", 3: "Schema", 4: "Channel", 5: "Message", 6: "Chunk",
            7: "MessageIndex", 8: "ChunkIndex", 9: "Attachment", 10: "AttachmentIndex",
            11: "Statistics", 12: "Metadata", 13: "MetadataIndex", 14: "SummaryOffset",
            15: "DataEnd"}
_OP_HEADER, _OP_FOOTER, _OP_SCHEMA, _OP_CHANNEL, _OP_MESSAGE, _OP_CHUNK = 1, 2, 3, 4, 5, 6
_OP_METADATA, _OP_DATA_END = 12, 15
#: Bytes decompressed per step (a chunk's output grows only as its real data expand).
_DECOMPRESS_STEP = 16 << 20
#: Chunks up to this size whose zstd frame declares the same size are decompressed in one go.
_DIRECT_DECOMPRESS_BYTES = 64 << 20


class _Damage(Exception):
    """Internal: the scan stopped at damage (``kind`` "truncated" or "corrupted")."""

    def __init__(self, kind: str, offset: int, what: str):
        super().__init__(what)
        self.kind, self.offset, self.what = kind, offset, what


@dataclasses.dataclass
class McapScan:
    """What one strict pass over an MCAP file found (:func:`scan_mcap`).

    ``metadata``: name -> key/value map (first record of each name); ``schemas`` / ``channels``:
    by id (data section only); ``messages``: ``(channel_id, sequence, log_time_ns, data)`` in
    *file order*,
    only from whole, CRC-checked chunks (or records outside chunks) before any damage;
    ``n_chunks``: chunks kept.  ``damage``: ``None`` for an intact file, else a phrase saying
    what is wrong and where (byte offset, chunk); ``damage_kind`` "truncated" / "corrupted";
    ``damage_offset`` the byte offset; ``data_intact``: the data section ended with a matching
    CRC (the damage lies in the summary/index after it, so no sample is lost).
    """

    size: int
    metadata: dict[str, dict[str, str]]
    schemas: dict[int, Any]
    channels: dict[int, Any]
    messages: list[tuple[int, int, int, Any]]
    n_chunks: int = 0
    damage: str | None = None
    damage_kind: str | None = None
    damage_offset: int | None = None
    data_intact: bool = False

    def channel_table(self) -> list[dict]:
        """One dict a channel: topic, schema name and encoding, message encoding, messages."""
        counts: dict[int, int] = {}
        for cid, _seq, _lt, _d in self.messages:
            counts[cid] = counts.get(cid, 0) + 1
        rows = []
        for cid, ch in sorted(self.channels.items()):
            sc = self.schemas.get(ch.schema_id)
            rows.append({"topic": ch.topic, "schema": None if sc is None else sc.name,
                         "schema_encoding": None if sc is None else sc.encoding,
                         "message_encoding": ch.message_encoding,
                         "messages": counts.get(cid, 0)})
        return rows


def _parse(cls, body, what: str, offset: int):
    """An mcap record class read from a bounded in-memory body (hostile lengths read short)."""
    from io import BytesIO

    from mcap.data_stream import ReadDataStream

    try:
        return cls.read(ReadDataStream(BytesIO(body)))
    except Exception as exc:  # noqa: BLE001  (any parse failure of damaged bytes is damage)
        raise _Damage("corrupted", offset, f"a malformed {what} record at byte {offset} "
                      f"({type(exc).__name__})") from None


def _decompress(compression: str, data: bytes, size: int, where: str, offset: int) -> bytes:
    if compression == "":
        return data
    if compression != "zstd":
        raise _Damage("corrupted", offset, f"{where} uses compression {compression!r} (kfjax "
                      "files use zstd)")
    import io

    import zstandard

    try:
        if size <= _DIRECT_DECOMPRESS_BYTES and zstandard.frame_content_size(data) == size:
            # the frame declares the size the chunk declares: one allocation of a bounded size
            out = zstandard.ZstdDecompressor().decompress(data, max_output_size=size)
        else:
            buf = bytearray()
            with zstandard.ZstdDecompressor().stream_reader(io.BytesIO(data)) as r:
                while len(buf) <= size:
                    piece = r.read(min(_DECOMPRESS_STEP, size + 1 - len(buf)))
                    if not piece:
                        break
                    buf += piece
            out = bytes(buf)
    except zstandard.ZstdError as exc:
        raise _Damage("corrupted", offset, f"{where} does not decompress "
                      f"({' '.join(str(exc).split())})") from None
    if len(out) != size:
        raise _Damage("corrupted", offset, f"{where} declares {size} bytes uncompressed but "
                      f"holds {'more' if len(out) > size else len(out)}")
    return out


def _chunk_records(body: bytes, k: int, offset: int):
    """Records of chunk ``k`` (the record starting at byte ``offset``), CRC-checked."""
    from mcap.records import Channel, Schema

    where = f"chunk {k} (at byte {offset})"
    if len(body) < _CHUNK_HEAD.size:
        raise _Damage("corrupted", offset, f"{where} is too short")
    _t0, _t1, usize, ucrc, clen = _CHUNK_HEAD.unpack_from(body)
    p = _CHUNK_HEAD.size
    if clen > 64 or p + clen + 8 > len(body):
        raise _Damage("corrupted", offset, f"{where} has a malformed header")
    compression = bytes(body[p:p + clen]).decode("ascii", "replace")
    p += clen
    (dlen,) = struct.unpack_from("<Q", body, p)
    p += 8
    if p + dlen != len(body):
        raise _Damage("corrupted", offset, f"{where} declares {dlen} data bytes, its record "
                      f"holds {len(body) - p}")
    if usize > MAX_CHUNK_BYTES:
        raise _Damage("corrupted", offset, f"{where} claims {usize} bytes uncompressed (limit "
                      f"{MAX_CHUNK_BYTES}; corrupted or hostile)")
    data = _decompress(compression, body[p:], usize, where, offset)
    if ucrc != 0:
        crc = zlib.crc32(data)
        if crc != ucrc:
            raise _Damage("corrupted", offset, f"{where} fails its CRC check (stored "
                          f"{ucrc:08x}, computed {crc:08x})")
    out = []
    data = memoryview(data)
    q, n = 0, len(data)
    while q < n:
        if q + 9 > n:
            raise _Damage("corrupted", offset, f"{where} ends inside a record header")
        op, length = _REC_HEAD.unpack_from(data, q)
        q += 9
        if length > n - q:
            raise _Damage("corrupted", offset, f"{where} holds a record longer than the chunk")
        rec = data[q:q + length]
        q += length
        if op == _OP_MESSAGE:
            if length < _MSG_HEAD.size:
                raise _Damage("corrupted", offset, f"{where} holds a message shorter than its "
                              "header")
            cid, seq, log_time, _pub = _MSG_HEAD.unpack_from(rec)
            out.append(("m", (cid, seq, log_time, rec[_MSG_HEAD.size:])))
        elif op == _OP_SCHEMA:
            out.append(("s", _parse(Schema, rec, "schema", offset)))
        elif op == _OP_CHANNEL:
            out.append(("c", _parse(Channel, rec, "channel", offset)))
    return out


def scan_mcap(path: str | os.PathLike) -> McapScan:
    """One strict pass over an MCAP file, checking every CRC (chunks, data section, summary).

    Never raises for damage: it stops at the first damaged record and says what and where in
    :attr:`McapScan.damage` (only whole chunks before it are kept).  Raises :class:`FormatError`
    for a missing, empty or non-MCAP file.  Memory is bounded by the file size and
    ``MAX_CHUNK_BYTES`` (declared lengths are checked against the bytes that remain before
    anything is allocated); every step advances through the file, so it always ends.
    """
    from mcap.records import Channel, Metadata, Schema

    path = Path(path)
    src = str(path)
    if not path.is_file():
        raise FormatError(f"{src}: no such file")
    size = path.stat().st_size
    if size == 0:
        raise FormatError(f"{src}: file is empty (0 bytes): nothing was recorded or the copy "
                          f"failed; {_FIX_REWRITE}")
    scan = McapScan(size=size, metadata={}, schemas={}, channels={}, messages=[])
    with open(path, "rb") as f:
        head = f.read(len(_MAGIC))
        if head != _MAGIC:
            raise FormatError(f"{src}: not an MCAP file (starts with {head[:8]!r}); give a "
                              "native kfjax .mcap, or import the data with `kfjax import "
                              "psins|csv|ros2 ...`")
        pos = len(_MAGIC)
        crc = zlib.crc32(_MAGIC)
        in_data = True
        summary_crc = 0
        first = True
        try:
            while True:
                if pos == size:
                    what = (f"after {scan.n_chunks} whole chunk(s), before the end of its data"
                            if in_data else "before its footer (the index after the data is "
                            "cut)")
                    raise _Damage("truncated", pos, f"truncated: the file ends at byte {pos} "
                                  f"{what}")
                if size - pos < 9:
                    raise _Damage("truncated", pos, f"truncated at byte {size} inside a record "
                                  f"header starting at byte {pos}")
                head = f.read(9)
                op, length = _REC_HEAD.unpack(head)
                name = (f"chunk {scan.n_chunks}" if op == _OP_CHUNK and in_data else
                        f"a {_OPCODES.get(op, f'unknown (opcode {op})')} record")
                if length > size - pos - 9:
                    raise _Damage("truncated", pos, f"truncated at byte {size}: {name} (at byte "
                                  f"{pos}) declares {length} bytes but only {size - pos - 9} "
                                  "remain (or its length field is corrupted)")
                body = f.read(length)
                if first and op != _OP_HEADER:
                    raise _Damage("corrupted", pos, f"corrupted at byte {pos}: the first record "
                                  f"is {name}, not a Header")
                first = False
                if in_data:
                    if op == _OP_DATA_END:
                        if length < 4:
                            raise _Damage("corrupted", pos, f"corrupted: malformed DataEnd "
                                          f"record at byte {pos}")
                        (stored,) = struct.unpack_from("<I", body)
                        if stored != 0 and stored != crc:
                            raise _Damage("corrupted", pos, "corrupted: the data-section CRC "
                                          f"(bytes 0..{pos}) does not match (stored "
                                          f"{stored:08x}, computed {crc:08x})")
                        in_data = False
                        scan.data_intact = True
                        summary_crc = 0  # the summary section starts after DataEnd
                    else:
                        crc = zlib.crc32(head, crc)
                        crc = zlib.crc32(body, crc)
                        if op == _OP_CHUNK:
                            recs = _chunk_records(body, scan.n_chunks, pos)
                            for kind, r in recs:
                                if kind == "m":
                                    scan.messages.append(r)
                                elif kind == "s":
                                    scan.schemas.setdefault(r.id, r)
                                else:
                                    scan.channels.setdefault(r.id, r)
                            scan.n_chunks += 1
                        elif op == _OP_METADATA:
                            md = _parse(Metadata, body, "metadata", pos)
                            scan.metadata.setdefault(md.name, dict(md.metadata))
                        elif op == _OP_SCHEMA:
                            r = _parse(Schema, body, "schema", pos)
                            scan.schemas.setdefault(r.id, r)
                        elif op == _OP_CHANNEL:
                            r = _parse(Channel, body, "channel", pos)
                            scan.channels.setdefault(r.id, r)
                        elif op == _OP_MESSAGE:
                            if length < _MSG_HEAD.size:
                                raise _Damage("corrupted", pos, f"corrupted: malformed message "
                                              f"at byte {pos}")
                            cid, seq, log_time, _pub = _MSG_HEAD.unpack_from(body)
                            scan.messages.append((cid, seq, log_time, body[_MSG_HEAD.size:]))
                        elif op == _OP_FOOTER:
                            raise _Damage("corrupted", pos, f"corrupted: a Footer at byte {pos} "
                                          "before the end of the data section")
                    pos += 9 + length
                    continue
                # summary section: its records repeat what the data section said; only its CRC
                # (stored in the footer) is checked
                if op == _OP_FOOTER:
                    if length != 20:
                        raise _Damage("corrupted", pos, f"corrupted: malformed footer at byte "
                                      f"{pos}")
                    _ss, _sos, stored = struct.unpack("<QQI", body)
                    summary_crc = zlib.crc32(head, summary_crc)
                    summary_crc = zlib.crc32(body[:16], summary_crc)
                    if stored != 0 and stored != summary_crc:
                        raise _Damage("corrupted", pos, "corrupted: the summary CRC (the index "
                                      f"after the data, up to byte {pos}) does not match")
                    pos += 9 + length
                    tail = f.read(len(_MAGIC) + 1)
                    if len(tail) < len(_MAGIC):
                        raise _Damage("truncated", pos, f"truncated: the file ends at byte "
                                      f"{size}, inside its closing magic")
                    if tail != _MAGIC:
                        raise _Damage("corrupted", pos, f"corrupted: the closing magic at byte "
                                      f"{pos} is wrong or followed by extra bytes")
                    break
                summary_crc = zlib.crc32(head, summary_crc)
                summary_crc = zlib.crc32(body, summary_crc)
                pos += 9 + length
        except _Damage as d:
            what = d.what if d.what.startswith(d.kind) else f"{d.kind}: {d.what}"
            scan.damage, scan.damage_kind, scan.damage_offset = what, d.kind, d.offset
    return scan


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
                              f"{_FIX_REWRITE}")
        if ch.metadata.get("columns") is not None and ch.metadata["columns"] != ",".join(columns):
            raise FormatError(f"{src}: channel {topic} has columns {ch.metadata['columns']!r}, "
                              f"expected {','.join(columns)!r}; {_FIX_REWRITE}")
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
                   "rate_hz": "give --rate-hz when importing"}.get(key, _FIX_REWRITE)
            raise FormatError(f"{src}: dataset metadata lacks {key!r}; {fix}")
        return default
    v = d[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{src}: dataset metadata {key!r} = {v!r} is not a number; "
                          f"{_FIX_REWRITE}")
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
        raise FormatError(f"{src}: no {IMU_TOPIC} channel; {_FIX_REWRITE}")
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
                          f"{n_kept}; the file is truncated or corrupted: {_FIX_REWRITE}")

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
                          f"{_FIX_REWRITE}") from None
    if gb.shape != (3,) or ab.shape != (3,) or len(att) != 3 or not isinstance(noise, dict):
        raise FormatError(f"{src}: truth metadata has wrong shapes (biases need 3 values, "
                          f"attitude 3); {_FIX_REWRITE}")
    series: dict[str, np.ndarray | None] = {}
    if cols:
        table = _read_channel(TRUTH_TOPIC, cols, channels, messages, src)
        if table is None and damaged:  # recovering: the truth series lay after the damage
            table = np.empty((0, len(cols)))
        if table is None:
            raise FormatError(f"{src}: truth metadata lists series {cols} but there is no "
                              f"{TRUTH_TOPIC} channel; {_FIX_REWRITE}")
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
