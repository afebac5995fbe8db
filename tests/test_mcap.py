"""Native MCAP files: bit-exact round trip, the documented layout, and bad files."""

from __future__ import annotations

import dataclasses
import json
import math
import os
import struct
import zlib

import numpy as np
import pytest
from helpers import noisy_static_log
from mcap.reader import make_reader
from mcap.writer import Writer

from kfjax.core.errors import ConfigError, DataError, FormatError
from kfjax.core.units import DEG
from kfjax.io.data import Segment, Truth
from kfjax.io.load import load_log, save_log
from kfjax.io.mcap import RecoveryWarning, read_log, scan_mcap, write_log


def _static(n=5000, rate_hz=200.0, kind="increment", seed=1):
    return noisy_static_log(n, rate_hz, kind=kind, seed=seed, att_deg=(0.0, 0.0, math.degrees(0.3)),
                            t0_s=100.0, lon_deg=116.0, height_m=480.0, source="mem")


def _full_log():
    log = _static()
    m = 37
    rng = np.random.default_rng(2)
    q = rng.standard_normal((m, 4))
    truth = Truth(
        gyro_bias_rad_per_s=np.array([1e-7, -2.5e-7, 3.3e-8]),
        accel_bias_m_per_s2=np.array([9.78e-4, -1e-4, 2e-5]),
        noise={"arw_deg_per_sqrt_h": 1e-4, "vrw_ug_per_sqrt_hz": 1.0, "seed": 7,
               "nested": {"a": [1, 2.5]}},
        initial_roll_pitch_heading_deg=(0.1, -0.2, 17.188733853924695),
        series_t_s=100.0 + np.linspace(0, 25, m),
        series_quat_bn=q / np.linalg.norm(q, axis=1, keepdims=True),
        series_gyro_bias_rad_per_s=rng.standard_normal((m, 3)) * 1e-7,
        series_accel_bias_m_per_s2=rng.standard_normal((m, 3)) * 1e-4,
    )
    segs = (
        Segment("pos1", "static", 100.0, 110.0, roll_deg=0.0, pitch_deg=0.0, heading_deg=17.2),
        Segment("turn", "rotation", 110.0, 115.0, axis="z", angle_deg=180.0),
        Segment("pos2", "static", 115.0, 125.0, roll_deg=0.0, pitch_deg=0.0, heading_deg=197.2),
    )
    return dataclasses.replace(log, truth=truth, segments=segs, extra={"note": "sim", "k": 1})


def test_round_trip_bit_exact(tmp_path):
    log = _full_log()
    path = tmp_path / "sim.mcap"
    write_log(path, log, samples_per_message=333)  # blocks that do not divide N
    back = read_log(path)
    for name in ("t_s", "gyro", "accel"):
        a, b = getattr(log, name), getattr(back, name)
        assert b.dtype == np.float64 and b.shape == a.shape
        assert np.array_equal(a, b)
        assert a.tobytes() == b.tobytes()  # bit-exact, -0.0 included
    assert back.metadata() == log.metadata()
    assert back.segments == log.segments
    assert back.kind == "increment" and back.rate_hz == log.rate_hz
    assert back.latitude_rad == log.latitude_rad and back.height_m == log.height_m
    assert back.source == str(path)
    for f in dataclasses.fields(Truth):
        a, b = getattr(log.truth, f.name), getattr(back.truth, f.name)
        if isinstance(a, np.ndarray):
            assert np.array_equal(a, b), f.name
        else:
            assert a == b, f.name
    assert load_log(path).n_samples == log.n_samples


def test_round_trip_without_truth_and_with_partial_series(tmp_path):
    log = _static(kind="rate")
    write_log(tmp_path / "a.mcap", log)
    back = read_log(tmp_path / "a.mcap")
    assert back.truth is None and back.segments == () and back.extra == {}
    assert np.array_equal(back.gyro, log.gyro)
    tr = Truth(np.zeros(3), np.ones(3), {}, (0.0, 0.0, 0.0), series_t_s=np.arange(3.0),
               series_accel_bias_m_per_s2=np.ones((3, 3)))
    write_log(tmp_path / "b.mcap", dataclasses.replace(log, truth=tr))
    bt = read_log(tmp_path / "b.mcap").truth
    assert bt.series_quat_bn is None and bt.series_gyro_bias_rad_per_s is None
    assert np.array_equal(bt.series_accel_bias_m_per_s2, np.ones((3, 3)))


def test_layout_as_documented_read_by_plain_mcap(tmp_path):
    """An independent decode with the mcap package and the documented block layout."""
    log = _full_log()
    path = tmp_path / "sim.mcap"
    write_log(path, log, samples_per_message=1000)
    with open(path, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        assert {c.compression for c in summary.chunk_indexes} == {"zstd"}
        md = {m.name: m.metadata for m in reader.iter_metadata()}
    meta = json.loads(md["kfjax.dataset"]["json"])
    assert meta["format"] == "kfjax-imu" and meta["format_version"] == 1
    assert meta["latitude_deg"] == pytest.approx(34.0) and meta["sample_kind"] == "increment"
    assert meta["n_samples"] == 5000 and meta["n_blocks"] == 5
    assert json.loads(md["kfjax.truth"]["json"])["noise"]["seed"] == 7
    with open(path, "rb") as f:
        msgs = list(make_reader(f).iter_messages(topics=["/imu"], log_time_order=False))
    assert len(msgs) == 5
    schema, channel, message = msgs[1]
    assert schema.name == "kfjax.ImuBlock" and channel.message_encoding == "kfjax-f64le"
    magic, version, n_cols, n_rows, _ = struct.unpack_from("<4sHHII", message.data)
    assert (magic, version, n_cols, n_rows) == (b"KFJB", 1, 7, 1000)
    rows = np.frombuffer(message.data, dtype="<f8", offset=16).reshape(n_rows, n_cols)
    assert np.array_equal(rows[:, 0], log.t_s[1000:2000])
    assert np.array_equal(rows[:, 1:4], log.gyro[1000:2000])
    assert np.array_equal(rows[:, 4:7], log.accel[1000:2000])
    assert message.log_time == round(log.t_s[1000] * 1e9) and message.sequence == 1


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    path = tmp_path / "x.mcap"
    log = _static()
    save_log(path, log)
    before = path.read_bytes()
    with pytest.raises(ConfigError, match="JSON"):
        write_log(path, dataclasses.replace(log, extra={"bad": object()}))
    assert path.read_bytes() == before
    assert sorted(os.listdir(tmp_path)) == ["x.mcap"]  # no temporary file left


def test_a_large_file_round_trips(tmp_path):
    """400,000 samples (its read speed lives in benchmarks/bench_io.py)."""
    n = 400_000
    log = _static(n=n)
    path = tmp_path / "big.mcap"
    write_log(path, log)
    back = read_log(path)
    assert back.n_samples == n
    np.testing.assert_array_equal(back.gyro, log.gyro)
    np.testing.assert_array_equal(back.accel, log.accel)
    np.testing.assert_array_equal(back.t_s, log.t_s)


def _raises_format(path, *needles):
    with pytest.raises(FormatError) as info:
        read_log(path)
    msg = str(info.value)
    assert str(path) in msg and "\n" not in msg
    for needle in needles:
        assert needle in msg, (needle, msg)
    return msg


def test_empty_and_foreign_files(tmp_path):
    empty = tmp_path / "empty.mcap"
    empty.write_bytes(b"")
    _raises_format(empty, "empty")
    text = tmp_path / "notes.mcap"
    text.write_text("time,gx,gy\n1,2,3\n")
    _raises_format(text, "not an MCAP file")
    _raises_format(tmp_path / "missing.mcap", "no such file")
    foreign = tmp_path / "foreign.mcap"
    with open(foreign, "wb") as f:
        w = Writer(f)
        w.start()
        sid = w.register_schema("std_msgs/String", "ros2msg", b"string data")
        cid = w.register_channel("/chatter", "cdr", sid)
        w.add_message(cid, log_time=1, data=b"\x00\x01\x00\x00hi", publish_time=1)
        w.finish()
    _raises_format(foreign, "not a kfjax data set")


def test_truncated_files(tmp_path):
    good = tmp_path / "good.mcap"
    write_log(good, _full_log(), samples_per_message=100)
    data = good.read_bytes()
    for cut in (8, 30, len(data) // 3, len(data) // 2, len(data) - 200, len(data) - 1):
        bad = tmp_path / f"cut{cut}.mcap"
        bad.write_bytes(data[:cut])
        msg = _raises_format(bad)
        assert "truncated" in msg or "corrupted" in msg


def test_corrupted_files(tmp_path):
    good = tmp_path / "good.mcap"
    write_log(good, _static(), samples_per_message=100)
    data = bytearray(good.read_bytes())
    for pos in (len(data) // 4, len(data) // 2):
        bad = tmp_path / f"flip{pos}.mcap"
        d = bytearray(data)
        d[pos] ^= 0x5A
        bad.write_bytes(bytes(d))
        msg = _raises_format(bad)
        assert "CRC" in msg or "corrupted" in msg or "truncated" in msg


def _handmade(path, dataset: dict, blocks: list[bytes], log_times: list[int]):
    with open(path, "wb") as f:
        w = Writer(f)
        w.start()
        w.add_metadata("kfjax.dataset", {"json": json.dumps(dataset)})
        sid = w.register_schema("kfjax.ImuBlock", "kfjax-layout", b"{}")
        cid = w.register_channel("/imu", "kfjax-f64le", sid)
        for i, (b, lt) in enumerate(zip(blocks, log_times)):
            w.add_message(cid, log_time=lt, data=b, publish_time=lt, sequence=i)
        w.finish()


def _block(rows, claimed_rows=None):
    rows = np.ascontiguousarray(rows, dtype="<f8")
    n = rows.shape[0] if claimed_rows is None else claimed_rows
    return struct.pack("<4sHHII", b"KFJB", 1, 7, n, 0) + rows.tobytes()


def _dataset(n, **over):
    d = {"format": "kfjax-imu", "format_version": 1, "latitude_deg": 34.0,
         "longitude_deg": 116.0, "height_m": 0.0, "rate_hz": 200.0, "sample_kind": "increment",
         "body_frame": "RFU", "segments": [], "n_samples": n}
    d.update(over)
    return d


def _table(log):
    return np.column_stack([log.t_s, log.gyro, log.accel])


def test_out_of_order_blocks_are_detected_not_sorted(tmp_path):
    log = _static(n=2000)
    tab = _table(log)
    a, b = tab[:1000], tab[1000:]
    path = tmp_path / "swapped.mcap"
    # second half first, with honest log times: a log-time-sorting reader would hide this
    _handmade(path, _dataset(2000), [_block(b), _block(a)],
              [round(b[0, 0] * 1e9), round(a[0, 0] * 1e9)])
    back = read_log(path)
    assert back.t_s[0] == b[0, 0]  # file order kept
    with pytest.raises(DataError, match="time goes backwards at sample 1000"):
        load_log(path)


def test_hostile_and_inconsistent_blocks(tmp_path):
    log = _static(n=1000)
    tab = _table(log)
    p1 = tmp_path / "absurd.mcap"
    _handmade(p1, _dataset(1000), [_block(tab, claimed_rows=2**31)], [1])
    _raises_format(p1, "claims 2147483648 samples")
    p2 = tmp_path / "short.mcap"
    _handmade(p2, _dataset(1000), [_block(tab, claimed_rows=999)], [1])
    _raises_format(p2, "claims 999 x 7")
    p3 = tmp_path / "count.mcap"
    _handmade(p3, _dataset(5000), [_block(tab)], [1])
    _raises_format(p3, "declares 5000 samples", "holds 1000")
    p4 = tmp_path / "nolat.mcap"
    ds = _dataset(1000)
    del ds["latitude_deg"]
    _handmade(p4, ds, [_block(tab)], [1])
    _raises_format(p4, "lacks 'latitude_deg'", "--latitude-deg")
    p5 = tmp_path / "nolat2.mcap"
    _handmade(p5, _dataset(1000, rate_hz=None), [_block(tab)], [1])
    _raises_format(p5, "lacks 'rate_hz'")
    p6 = tmp_path / "future.mcap"
    _handmade(p6, _dataset(1000, format_version=99), [_block(tab)], [1])
    _raises_format(p6, "version 99")


# ------------------------------------------------------------ robust reading and recovery


def _chunky(tmp_path, log=None):
    """The full log (with truth and segments) in many small chunks."""
    path = tmp_path / "chunky.mcap"
    write_log(path, _full_log() if log is None else log, samples_per_message=100,
              chunk_bytes=20_000)
    return path, path.read_bytes()


def _mcap_nonseeking_prefix(path):
    """How many /imu samples mcap's own NonSeekingReader(validate_crcs=True) yields before it
    stops at the damage (an independent reader of the same bytes)."""
    from mcap.reader import NonSeekingReader

    n = 0
    with open(path, "rb") as f:
        try:
            for _s, ch, msg in NonSeekingReader(f, validate_crcs=True).iter_messages(
                    log_time_order=False):
                if ch.topic == "/imu":
                    n += struct.unpack_from("<4sHHII", msg.data)[3]
        except Exception:  # noqa: BLE001  (mcap raises several types at damage)
            pass
    return n


def test_recover_keeps_whole_chunks_like_mcaps_nonseeking_reader(tmp_path):
    good, data = _chunky(tmp_path)
    full = read_log(good)
    for frac in (0.3, 0.55, 0.8):
        bad = tmp_path / f"cut{frac}.mcap"
        bad.write_bytes(data[:int(len(data) * frac)])
        with pytest.raises(FormatError, match="pass --recover to keep the") as info:
            read_log(bad)
        with pytest.warns(RecoveryWarning, match="recovered") as rec:
            back = read_log(bad, recover=True)
        n = back.n_samples
        assert f"--recover to keep the {n} samples" in str(info.value)
        assert f"recovered {n} samples ({n / 200:.1f} s" in str(rec[0].message)
        assert f"{5000 - n} samples ({(5000 - n) / 200:.1f} s at 200 Hz) lost" in str(
            rec[0].message)
        assert 0 < n < 5000 and n % 100 == 0
        assert n == _mcap_nonseeking_prefix(bad)
        assert back.t_s.tobytes() == full.t_s[:n].tobytes()
        assert back.accel.tobytes() == full.accel[:n].tobytes()
        # segments past the kept data are dropped, a straddling one is cut
        t_end = back.t_s[-1]
        assert all(s.end_s <= t_end for s in back.segments)
        assert back.truth is not None and back.truth.gyro_bias_rad_per_s.shape == (3,)
    # the seeking reader gives nothing at all for such a file (why kfjax reads on its own)
    from mcap.reader import make_reader

    bad = tmp_path / "cut0.55.mcap"
    with open(bad, "rb") as f:
        try:
            got = sum(1 for _ in make_reader(f).iter_messages())
        except Exception:  # noqa: BLE001
            got = 0
    assert got == 0


def test_recovered_log_passes_validation_and_keeps_metadata(tmp_path):
    _good, data = _chunky(tmp_path, _static(n=5000, kind="rate"))
    bad = tmp_path / "cut.mcap"
    bad.write_bytes(data[:len(data) // 2])
    with pytest.raises(FormatError):
        load_log(bad)
    with pytest.warns(RecoveryWarning):
        log = load_log(bad, recover=True)
    assert 0 < log.n_samples < 5000
    assert log.latitude_rad == 34.0 * DEG and log.rate_hz == 200.0 and log.height_m == 480.0


def test_every_crc_is_checked(tmp_path):
    good, data = _chunky(tmp_path)
    scan = scan_mcap(good)
    assert scan.damage is None and scan.n_chunks > 5
    # the metadata records come before the first chunk and carry their own CRC
    assert data.index(b"kfjax.dataset") < data.index(b"KFJB")
    md = scan.metadata["kfjax.dataset"]
    assert md["json_crc32"] == f"{zlib.crc32(md['json'].encode()):08x}"
    table = {r["topic"]: r for r in scan.channel_table()}
    assert table["/imu"]["messages"] == 50 and table["/imu"]["schema"] == "kfjax.ImuBlock"
    # a bit in the summary, in a chunk's stored CRC, in the closing magic
    summary = data.rindex(b"kfjax.ImuBlock")  # the schema repeated in the summary section
    for pos, needle in ((summary, "summary CRC"), (len(data) - 2, "closing magic")):
        d = bytearray(data)
        d[pos] ^= 0x10
        bad = tmp_path / "b.mcap"
        bad.write_bytes(bytes(d))
        msg = _raises_format(bad, needle)
        assert "samples themselves are intact" in msg
        with pytest.warns(RecoveryWarning, match="0 samples"):
            assert read_log(bad, recover=True).n_samples == 5000


def test_hostile_lengths_do_not_allocate(tmp_path):
    import tracemalloc

    good, data = _chunky(tmp_path)
    first_chunk = data.index(b"\x06", data.index(b"kfjax.truth"))  # a chunk record opcode
    scan_ok = scan_mcap(good)
    assert scan_ok.n_chunks > 0
    cases = []
    for field, value in ((1, 2**62), (9 + 16, 2**40), (9 + 16, 2**30 - 1)):
        d = bytearray(data)
        struct.pack_into("<Q", d, first_chunk + field, value)
        cases.append(bytes(d))
    for i, d in enumerate(cases):
        bad = tmp_path / f"h{i}.mcap"
        bad.write_bytes(d)
        tracemalloc.start()
        with pytest.raises(FormatError):
            read_log(bad, recover=True)
        peak = tracemalloc.get_traced_memory()[1]
        tracemalloc.stop()
        assert peak < 50e6, peak


def test_a_chunk_hidden_by_a_flipped_opcode_leaves_no_hole(tmp_path):
    """0x06 (Chunk) -> 0x07 (MessageIndex) is one bit: the chunk is skipped as an index record
    and only the data-section CRC notices.  Recovery keeps the blocks before it, no hole."""
    good, data = _chunky(tmp_path, _static(n=5000, kind="rate"))
    full = read_log(good)
    from corpus.make_corpus import records  # the MCAP framing, walked independently

    offsets = [off for off, op, _length in records(data) if op == 0x06]
    assert len(offsets) > 5
    k = offsets[len(offsets) // 2]
    d = bytearray(data)
    d[k] = 0x07
    bad = tmp_path / "hidden.mcap"
    bad.write_bytes(bytes(d))
    _raises_format(bad, "data-section CRC")
    with pytest.warns(RecoveryWarning, match="block .* is missing or out of place") as rec:
        back = read_log(bad, recover=True)
    n = back.n_samples
    assert 0 < n < 5000 and back.t_s.tobytes() == full.t_s[:n].tobytes()
    assert f"recovered {n} samples" in str(rec[0].message)
    assert np.all(np.diff(back.t_s) > 0)
    with pytest.warns(RecoveryWarning):
        assert load_log(bad, recover=True).n_samples == n  # and it passes validation
