"""One strict pass over the records of an MCAP file (:func:`scan_mcap`), kfjax's own reader.

The pass goes over the MCAP records in *file order* (never sorted by log time, so out-of-order
blocks show up as time going backwards in :func:`kfjax.io.validate.validate_log`).  It does not
use ``mcap``'s readers because of their ``mcap`` 1.6 behaviours (``SeekingReader`` drops
``validate_crcs`` when it falls back to the non-seeking path, reads nothing of a truncated file,
``iter_messages`` sorts by log time).  Every CRC of the file is checked: each chunk's, the data
section's (bytes before ``DataEnd``) and the summary's (from the footer).  Each declared length
is checked against the bytes that remain before anything is read or allocated; a chunk's
declared uncompressed size must be at most :data:`MAX_CHUNK_BYTES` and is decompressed in steps,
so memory follows the real data.  A chunk's records are kept only when the whole chunk is
intact.  Damage does not raise: :attr:`McapScan.damage` says what and where, and the reader of
the format decides (:func:`kfjax.io.mcap.read_log` raises, or with ``recover=True`` keeps the
samples before it).  Chunks are zstd (what kfjax writes) or uncompressed.  No pickle or eval.
"""

from __future__ import annotations

import dataclasses
import os
import struct
import zlib
from pathlib import Path
from typing import Any

from kfjax.core.errors import FormatError

#: Largest decompressed chunk the reader accepts (bytes).
MAX_CHUNK_BYTES = 1 << 30
#: What a kfjax file that cannot be read should be done with.
REWRITE_ADVICE = "re-create it with `kfjax import ...` or kfjax.save_log"
#: The first (and last) 8 bytes of an MCAP file.
MCAP_MAGIC = b"\x89MCAP0\r\n"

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
                          f"failed; {REWRITE_ADVICE}")
    scan = McapScan(size=size, metadata={}, schemas={}, channels={}, messages=[])
    with open(path, "rb") as f:
        head = f.read(len(MCAP_MAGIC))
        if head != MCAP_MAGIC:
            raise FormatError(f"{src}: not an MCAP file (starts with {head[:8]!r}); give a "
                              "native kfjax .mcap, or import the data with `kfjax import "
                              "psins|csv|ros2 ...`")
        pos = len(MCAP_MAGIC)
        crc = zlib.crc32(MCAP_MAGIC)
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
                    tail = f.read(len(MCAP_MAGIC) + 1)
                    if len(tail) < len(MCAP_MAGIC):
                        raise _Damage("truncated", pos, f"truncated: the file ends at byte "
                                      f"{size}, inside its closing magic")
                    if tail != MCAP_MAGIC:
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
