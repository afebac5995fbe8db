"""Make the malformed-input corpus of kfjax: ``python tests/corpus/make_corpus.py [OUT_DIR]``.

Every file is derived from one small valid synthetic log (:func:`base_log`: 240 samples, 12 s at
20 Hz, a static navigation-grade IMU at 34 deg N, plain NumPy) so the corpus can be regenerated
bit for bit (``valid.mcap`` is that log itself).  :data:`CASES` lists each malformed file with a
keyword that kfjax's one-line error must contain (case-insensitive) and what is wrong;
``tests/test_corpus.py`` runs ``kfjax inspect`` and ``kfjax import mcap`` on each.

Byte-level damage (truncation, bit flips, hostile lengths) is placed by walking the MCAP records
here (opcode u8, length u64; the spec's framing), independently of kfjax's reader.
"""

from __future__ import annotations

import dataclasses
import json
import math
import struct
import sys
import zlib
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent

RATE_HZ = 20.0
N = 240
LAT_DEG = 34.0
W_IE = 7.2921151467e-5  # rad/s
G_LOCAL = 9.7966  # m/s^2, about normal gravity at 34 N
G0 = 9.80665  # m/s^2, the g of "--accel-unit g"
DEG = math.pi / 180.0
MAGIC = b"\x89MCAP0\r\n"


def base_log(n: int = N, seed: int = 0):
    """A valid static log: level, heading 30 deg, Earth rate and gravity plus small white noise."""
    from kfjax.io.data import ImuLog, Segment

    rng = np.random.default_rng(seed)
    lat = LAT_DEG * DEG
    h = 30.0 * DEG
    c_bn = np.array([[math.cos(h), math.sin(h), 0.0], [-math.sin(h), math.cos(h), 0.0],
                     [0.0, 0.0, 1.0]])  # Rz(-heading), level
    w_b = c_bn.T @ np.array([0.0, W_IE * math.cos(lat), W_IE * math.sin(lat)])
    f_b = c_bn.T @ np.array([0.0, 0.0, G_LOCAL])
    dt = 1.0 / RATE_HZ
    t = 100.0 + np.arange(1, n + 1) * dt
    return ImuLog(
        t_s=t, gyro=w_b + 1e-6 * rng.standard_normal((n, 3)),
        accel=f_b + 1e-3 * rng.standard_normal((n, 3)), kind="rate", rate_hz=RATE_HZ,
        latitude_rad=lat, longitude_rad=108.9 * DEG, height_m=380.0,
        segments=(Segment("level", "static", 100.0, float(t[-1]), 0.0, 0.0, 30.0),),
        source="corpus")


def _write(path: Path, log, **kw) -> None:
    from kfjax.io.mcap import write_log

    write_log(path, log, **kw)


def _replace(**changes) -> Callable[[Path], None]:
    """A case that writes the base log with some fields replaced (arrays as functions of it)."""

    def build(path: Path) -> None:
        log = base_log()
        kw = {k: (v(log) if callable(v) else v) for k, v in changes.items()}
        _write(path, dataclasses.replace(log, **kw))

    return build


def _with(array: str, fn) -> Callable:
    def f(log):
        a = np.array(getattr(log, array))
        fn(a)
        return a

    return f


# --- handmade files (what write_log would refuse to write) -------------------------------------

def _dataset(n: int, **over) -> dict:
    d = {"format": "kfjax-imu", "format_version": 1, "latitude_deg": LAT_DEG,
         "longitude_deg": 108.9, "height_m": 380.0, "rate_hz": RATE_HZ, "sample_kind": "rate",
         "body_frame": "RFU", "segments": [], "n_samples": n}
    d.update(over)
    return {k: v for k, v in d.items() if v is not None}


def _block(rows: np.ndarray, claimed_rows: int | None = None) -> bytes:
    rows = np.ascontiguousarray(rows, dtype="<f8")
    n = rows.shape[0] if claimed_rows is None else claimed_rows
    return struct.pack("<4sHHII", b"KFJB", 1, 7, n, 0) + rows.tobytes()


def _table() -> np.ndarray:
    log = base_log()
    return np.column_stack([log.t_s, log.gyro, log.accel])


def _handmade(dataset: dict, blocks: list[bytes] | None = None) -> Callable[[Path], None]:
    def build(path: Path) -> None:
        from mcap.writer import CompressionType, Writer

        bl = [_block(_table())] if blocks is None else blocks
        text = json.dumps(dataset)
        with open(path, "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD, enable_crcs=True,
                       enable_data_crcs=True)
            w.start(library="kfjax corpus")
            w.add_metadata("kfjax.dataset", {"json": text,
                                             "json_crc32": f"{zlib.crc32(text.encode()):08x}"})
            sid = w.register_schema("kfjax.ImuBlock", "kfjax-layout", b"{}")
            cid = w.register_channel("/imu", "kfjax-f64le", sid)
            for i, b in enumerate(bl):
                w.add_message(cid, log_time=i + 1, data=b, publish_time=i + 1, sequence=i)
            w.finish()

    return build


IMU_MSGDEF = """std_msgs/Header header
geometry_msgs/Quaternion orientation
float64[9] orientation_covariance
geometry_msgs/Vector3 angular_velocity
float64[9] angular_velocity_covariance
geometry_msgs/Vector3 linear_acceleration
float64[9] linear_acceleration_covariance
================================================================================
MSG: std_msgs/Header
builtin_interfaces/Time stamp
string frame_id
================================================================================
MSG: builtin_interfaces/Time
int32 sec
uint32 nanosec
================================================================================
MSG: geometry_msgs/Quaternion
float64 x 0
float64 y 0
float64 z 0
float64 w 1
================================================================================
MSG: geometry_msgs/Vector3
float64 x
float64 y
float64 z
"""


def _ros2_imu(path: Path) -> None:
    """A ROS 2 sensor_msgs/msg/Imu recording (FLU body axes) as other tools write it."""
    from mcap_ros2.writer import Writer

    log = base_log(n=60)
    with open(path, "wb") as f:
        w = Writer(f)
        schema = w.register_msgdef("sensor_msgs/msg/Imu", IMU_MSGDEF)
        for k in range(log.n_samples):
            ns = int(round(log.t_s[k] * 1e9))
            g, a = log.gyro[k], log.accel[k]
            msg = {"header": {"stamp": {"sec": ns // 10**9, "nanosec": ns % 10**9},
                              "frame_id": "imu_link"},
                   "orientation": {"x": 0.0, "y": 0.0, "z": 0.0, "w": 1.0},
                   "orientation_covariance": [-1.0] + [0.0] * 8,
                   "angular_velocity": {"x": g[1], "y": -g[0], "z": g[2]},
                   "angular_velocity_covariance": [0.0] * 9,
                   "linear_acceleration": {"x": a[1], "y": -a[0], "z": a[2]},
                   "linear_acceleration_covariance": [0.0] * 9}
            w.write_message("/imu/data", schema, msg, log_time=ns, publish_time=ns)
        w.finish()


def _ros2_string(path: Path) -> None:
    from mcap.writer import Writer

    with open(path, "wb") as f:
        w = Writer(f)
        w.start(profile="ros2", library="corpus")
        sid = w.register_schema("std_msgs/msg/String", "ros2msg", b"string data")
        cid = w.register_channel("/chatter", "cdr", sid)
        for i in range(5):
            w.add_message(cid, log_time=i + 1, data=b"\x00\x01\x00\x00\x03\x00\x00\x00hi\x00",
                          publish_time=i + 1)
        w.finish()


# --- byte-level damage ----------------------------------------------------------------------

def records(data: bytes) -> list[tuple[int, int, int]]:
    """``(offset, opcode, length)`` of each top-level record (MCAP framing, no validation)."""
    out, pos = [], len(MAGIC)
    while pos + 9 <= len(data) - len(MAGIC):
        op, length = struct.unpack_from("<BQ", data, pos)
        out.append((pos, op, length))
        if op == 0x02:  # footer
            break
        pos += 9 + length
    return out


def _multi_chunk_bytes() -> bytes:
    """The base log in 6 chunks of 40 samples (2 blocks of 20 each)."""
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "m.mcap"
        _write(p, base_log(), samples_per_message=20, chunk_bytes=2000)
        return p.read_bytes()


def _chunks(data: bytes) -> list[tuple[int, int, int]]:
    return [r for r in records(data) if r[1] == 0x06]


def _chunk_data_offset(data: bytes, rec: tuple[int, int, int]) -> int:
    pos = rec[0] + 9 + 8 + 8 + 8 + 4
    (clen,) = struct.unpack_from("<I", data, pos)
    return pos + 4 + clen + 8


def _damaged(fn: Callable[[bytes], bytes]) -> Callable[[Path], None]:
    def build(path: Path) -> None:
        path.write_bytes(fn(_multi_chunk_bytes()))

    return build


def _flip(data: bytes, pos: int, bit: int = 0) -> bytes:
    b = bytearray(data)
    b[pos] ^= 1 << bit
    return bytes(b)


def _put(data: bytes, pos: int, fmt: str, value: int) -> bytes:
    b = bytearray(data)
    struct.pack_into(fmt, b, pos, value)
    return bytes(b)


def _first(data: bytes, opcode: int) -> tuple[int, int, int]:
    return next(r for r in records(data) if r[1] == opcode)


def _data_end_stop(data: bytes) -> int:
    off, _op, length = _first(data, 0x0F)
    return off + 9 + length


def _in_json(data: bytes) -> int:
    """Offset of the latitude digit "4" inside the dataset metadata's JSON text."""
    return data.index(b'"latitude_deg": 34') + len(b'"latitude_deg": 3')


# --- the cases -------------------------------------------------------------------------------

@dataclasses.dataclass(frozen=True)
class Case:
    name: str
    keyword: str
    what: str
    build: Callable[[Path], None]


def _gap(log):
    keep = np.ones(log.n_samples, bool)
    keep[100:105] = False
    return keep


def _saturate(a):
    rng = np.random.default_rng(5)
    a[100:160] += rng.normal(0.0, 8.0, size=(60, 3))
    clip = 2.0 * G0
    np.clip(a, -clip, clip, out=a)
    a[120:135, 2] = clip


CASES: list[Case] = [
    # samples
    Case("nan.mcap", "NaN", "gyro sample 123 is NaN",
         _replace(gyro=_with("gyro", lambda g: g.__setitem__((123, 1), np.nan)))),
    Case("inf.mcap", "Inf", "accel sample 77 is +Inf",
         _replace(accel=_with("accel", lambda a: a.__setitem__((77, 2), np.inf)))),
    Case("nan_time.mcap", "NaN", "time stamp 5 is NaN",
         _replace(t_s=_with("t_s", lambda t: t.__setitem__(5, np.nan)))),
    Case("time_reversed.mcap", "backwards", "the samples in reverse time order",
         _replace(t_s=lambda g: g.t_s[::-1].copy(), gyro=lambda g: g.gyro[::-1].copy(),
                  accel=lambda g: g.accel[::-1].copy())),
    Case("blocks_out_of_order.mcap", "backwards",
         "the second half of the samples stored first (honest log times: a reader that sorts "
         "by log time would hide it)",
         _replace(t_s=lambda g: np.roll(g.t_s, 120), gyro=lambda g: np.roll(g.gyro, 120, 0),
                  accel=lambda g: np.roll(g.accel, 120, 0))),
    Case("duplicate_stamps.mcap", "duplicate", "sample 50 repeats the stamp of sample 49",
         _replace(t_s=_with("t_s", lambda t: t.__setitem__(50, t[49])))),
    Case("gap.mcap", "gap", "5 samples (0.25 s) missing before sample 100",
         _replace(t_s=lambda g: g.t_s[_gap(g)], gyro=lambda g: g.gyro[_gap(g)],
                  accel=lambda g: g.accel[_gap(g)])),
    Case("wrong_rate.mcap", "stated rate", "metadata says 25 Hz, the stamps are 20 Hz",
         _replace(rate_hz=25.0)),
    Case("gyro_in_deg_per_s.mcap", "deg/s",
         "navigation-grade gyro numbers in deg/s labelled rad/s (57 x Earth rate)",
         _replace(gyro=lambda g: g.gyro / DEG)),
    Case("gyro_in_deg_per_s_mems.mcap", "deg/s",
         "a MEMS gyro with a 0.7 deg/s bias, in deg/s labelled rad/s",
         _replace(gyro=lambda g: g.gyro / DEG + np.array([-0.6, -0.37, 0.06]))),
    Case("accel_in_g.mcap", "in g", "accelerometer in g labelled m/s^2",
         _replace(accel=lambda g: g.accel / G0)),
    Case("increments_labelled_as_rates.mcap", "increments",
         "angle/velocity increments per sample labelled as rates",
         _replace(gyro=lambda g: g.gyro / RATE_HZ, accel=lambda g: g.accel / RATE_HZ)),
    Case("rates_labelled_as_increments.mcap", "labelled as increments",
         "rates (rad/s, m/s^2) labelled as increments", _replace(kind="increment")),
    Case("saturation.mcap", "saturated", "vibration clipped at 2 g: 15 samples at the limit",
         _replace(accel=_with("accel", _saturate))),
    # metadata
    Case("missing_latitude.mcap", "latitude", "no latitude in the metadata",
         _handmade(_dataset(N, latitude_deg=None))),
    Case("missing_rate.mcap", "rate_hz", "no sample rate in the metadata",
         _handmade(_dataset(N, rate_hz=None))),
    Case("latitude_in_radians_out_of_range.mcap", "latitude", "latitude 120 deg",
         _handmade(_dataset(N, latitude_deg=120.0))),
    Case("body_frame_frd.mcap", "body frame", "body frame FRD stored as is (not converted)",
         _handmade(_dataset(N, body_frame="FRD"))),
    Case("segment_too_short.mcap", "too short to align", "a static segment of 0.2 s",
         _handmade(_dataset(N, segments=[{"name": "p1", "kind": "static", "start_s": 101.0,
                                          "end_s": 101.2}]))),
    Case("segment_outside_data.mcap", "outside the data", "a segment at 500..600 s",
         _handmade(_dataset(N, segments=[{"name": "p1", "kind": "static", "start_s": 500.0,
                                          "end_s": 600.0}]))),
    Case("sample_count_mismatch.mcap", "declares", "metadata declares 480 samples, 240 stored",
         _handmade(_dataset(2 * N))),
    Case("future_format_version.mcap", "version", "format_version 99",
         _handmade(_dataset(N, format_version=99))),
    Case("no_samples.mcap", "no samples", "a well-formed file holding 0 samples",
         _handmade(_dataset(0), blocks=[])),
    # files
    Case("empty.mcap", "empty", "0 bytes", lambda p: p.write_bytes(b"")),
    Case("not_mcap.mcap", "not an MCAP", "CSV text with a .mcap name",
         lambda p: p.write_text("t,gx,gy,gz,ax,ay,az\n0.05,0,0,0,0,0,9.8\n")),
    Case("foreign_schema.mcap", "kfjax import ros2",
         "a ROS 2 sensor_msgs/msg/Imu recording (no kfjax metadata)", _ros2_imu),
    Case("foreign_string.mcap", "not a kfjax data set", "a ROS 2 std_msgs/String recording",
         _ros2_string),
    Case("truncated_in_header.mcap", "truncated", "cut 12 bytes in, inside the header record",
         _damaged(lambda d: d[:12])),
    Case("truncated_in_metadata.mcap", "truncated", "cut inside the dataset metadata record",
         _damaged(lambda d: d[:_first(d, 0x0C)[0] + 40])),
    Case("truncated_in_first_chunk.mcap", "truncated", "cut inside the first chunk",
         _damaged(lambda d: d[:_chunks(d)[0][0] + 100])),
    Case("truncated_in_chunk_3.mcap", "truncated",
         "cut inside the 4th of 6 chunks: --recover keeps 3 chunks = 120 samples",
         _damaged(lambda d: d[:_chunks(d)[3][0] + 300])),
    Case("truncated_at_chunk_end.mcap", "truncated",
         "cut exactly after the 5th chunk record", _damaged(
             lambda d: d[:_chunks(d)[4][0] + 9 + _chunks(d)[4][2]])),
    Case("truncated_in_summary.mcap", "truncated", "cut inside the summary (index) section",
         _damaged(lambda d: d[:_data_end_stop(d) + 30])),
    Case("truncated_in_magic.mcap", "truncated", "the closing magic cut short",
         _damaged(lambda d: d[:-3])),
    Case("bitflip_chunk_payload.mcap", "CRC",
         "one bit flipped in the compressed data of chunk 2",
         _damaged(lambda d: _flip(d, _chunk_data_offset(d, _chunks(d)[2]) + 200, 3))),
    Case("bitflip_chunk_crc.mcap", "CRC", "one bit flipped in chunk 1's stored CRC",
         _damaged(lambda d: _flip(d, _chunks(d)[1][0] + 9 + 24, 0))),
    Case("bitflip_metadata.mcap", "CRC",
         "one bit flipped in the metadata JSON: latitude 34 -> 35 deg",
         _damaged(lambda d: _flip(d, _in_json(d), 0))),
    Case("bitflip_summary.mcap", "summary CRC", "one bit flipped in the summary section",
         _damaged(lambda d: _flip(d, _data_end_stop(d) + 40, 5))),
    Case("bitflip_magic.mcap", "not an MCAP", "one bit flipped in the opening magic",
         _damaged(lambda d: _flip(d, 1, 2))),
    Case("hostile_block_rows.mcap", "claims", "a block header claiming 2^31 samples",
         _handmade(_dataset(N), blocks=[_block(_table(), claimed_rows=2**31)])),
    Case("hostile_chunk_size.mcap", "uncompressed",
         "a chunk declaring 2^40 bytes uncompressed (CRCs otherwise intact)",
         _damaged(lambda d: _put(d, _chunks(d)[0][0] + 9 + 16, "<Q", 2**40))),
    Case("hostile_record_length.mcap", "declares",
         "a chunk record declaring 2^62 bytes", _damaged(
             lambda d: _put(d, _chunks(d)[1][0] + 1, "<Q", 2**62))),
]


def make_corpus(out: Path = HERE) -> list[Path]:
    """Write ``valid.mcap`` and every case of :data:`CASES` into ``out``; return the paths."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    paths = [out / "valid.mcap"]
    _write(paths[0], base_log())
    for case in CASES:
        p = out / case.name
        case.build(p)
        paths.append(p)
    return paths


if __name__ == "__main__":
    sys.path.insert(0, str(HERE.parents[1]))
    target = Path(sys.argv[1]) if len(sys.argv) > 1 else HERE
    for p in make_corpus(target):
        print(f"{p.stat().st_size:7d}  {p.name}")
