"""ROS 2 sensor_msgs/msg/Imu: `kfjax export ros2` checked by an independent reader (rosbags), and
`kfjax import ros2` of files another tool (rosbags' rosbag2 writer) wrote; frames, stamps,
covariance conventions and the one-line errors."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
from helpers import noisy_static_log

# rosbags (a dev dependency, the independent ROS 2 reader and writer) is required, not skipped
from rosbags.highlevel import AnyReader
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.typesys import Stores, get_typestore

from kfjax import cli
from kfjax.core.errors import ConfigError, DataError, FormatError, KfjaxWarning
from kfjax.io.data import ImuLog, Segment
from kfjax.io.mcap import read_log, write_log
from kfjax.io.ros2 import IMU_MSGDEF, IMU_TYPE, export_ros2, import_ros2, stamp_ns

TS = get_typestore(Stores.ROS2_HUMBLE)


def _rfu_log(n=2000, rate_hz=100.0, seed=0, kind="rate") -> ImuLog:
    """A level static RFU log at latitude 34 deg, heading 40 deg, with white noise."""
    seg = Segment(name="level", kind="static", start_s=0.0, end_s=n / rate_hz, roll_deg=0.0,
                  pitch_deg=0.0, heading_deg=40.0)
    return noisy_static_log(n, rate_hz, kind=kind, seed=seed, segments=(seg,))


def _flu(v):  # RFU (right, forward, up) -> FLU (forward, left, up), written out by hand
    return np.column_stack([v[:, 1], -v[:, 0], v[:, 2]])


def _frd(v):  # RFU -> FRD (forward, right, down)
    return np.column_stack([v[:, 1], v[:, 0], -v[:, 2]])


def _imu_msg(sec, nanosec, w, a, *, wcov0=0.0, acov0=0.0, ocov0=-1.0, quat=(0.0, 0.0, 0.0, 1.0),
             frame_id="imu_link"):
    t = TS.types
    cov = lambda c0: np.array([c0] + [0.0] * 8)  # noqa: E731
    return t["sensor_msgs/msg/Imu"](
        header=t["std_msgs/msg/Header"](stamp=t["builtin_interfaces/msg/Time"](
            sec=int(sec), nanosec=int(nanosec)), frame_id=frame_id),
        orientation=t["geometry_msgs/msg/Quaternion"](*quat),
        orientation_covariance=cov(ocov0),
        angular_velocity=t["geometry_msgs/msg/Vector3"](*map(float, w)),
        angular_velocity_covariance=cov(wcov0),
        linear_acceleration=t["geometry_msgs/msg/Vector3"](*map(float, a)),
        linear_acceleration_covariance=cov(acov0))


def _foreign_bag(folder: Path, topics: dict[str, list], extra_string_topic=False) -> Path:
    """A ROS 2 bag written by rosbags' rosbag2 writer (MCAP storage): {topic: [(ns, msg)]}."""
    with Writer(folder, version=8, storage_plugin=StoragePlugin.MCAP) as w:
        for topic, items in topics.items():
            conn = w.add_connection(topic, IMU_TYPE, typestore=TS)
            for ns, msg in items:
                w.write(conn, ns, TS.serialize_cdr(msg, IMU_TYPE))
        if extra_string_topic:
            conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=TS)
            w.write(conn, 1, TS.serialize_cdr(TS.types["std_msgs/msg/String"](data="hi"),
                                              "std_msgs/msg/String"))
    (mcap,) = folder.glob("*.mcap")
    return mcap


def _items_from(log: ImuLog, to_frame, t0_ns=1_700_000_000 * 10**9, **kw):
    """(log_time ns, Imu message) per sample: stamps t0 + t_s, data rotated by ``to_frame``."""
    g, a = to_frame(log.gyro), to_frame(log.accel)
    out = []
    for k, t in enumerate(log.t_s):
        ns = t0_ns + stamp_ns(t)
        out.append((ns, _imu_msg(ns // 10**9, ns % 10**9, g[k], a[k], **kw)))
    return out


def _cli_error(capsys, argv, *needles):
    assert cli.main(argv) == 2
    err = capsys.readouterr().err
    assert err.startswith("kfjax: ") and err.count("\n") == 1, err
    for needle in needles:
        assert needle in err, (needle, err)
    return err


# ------------------------------------------------------------------------- export -> rosbags


def test_export_ros2_decoded_by_rosbags_gives_the_same_numbers_and_stamps(tmp_path, capsys):
    log = _rfu_log()
    native = tmp_path / "log.mcap"
    write_log(native, log)
    out = tmp_path / "ros.mcap"
    assert cli.main(["export", "ros2", str(native), "--out", str(out), "--topic", "/sensors/imu",
                     "--frame-id", "imu_link"]) == 0
    assert "2000 samples" in capsys.readouterr().out

    # an empty type store: rosbags must build the types from the file's own definition text
    with AnyReader([out], default_typestore=get_typestore(Stores.EMPTY)) as reader:
        (conn,) = reader.connections
        assert conn.topic == "/sensors/imu" and conn.msgtype == IMU_TYPE
        rows = [(c, t, reader.deserialize(raw, c.msgtype)) for c, t, raw in reader.messages()]
    assert len(rows) == 2000
    stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for _, _, m in rows]
    log_times = [t for _, t, _ in rows]
    # 100 Hz: sample k (1-based) is at k * 10 ms, exactly
    assert stamps == [k * 10_000_000 for k in range(1, 2001)] and log_times == stamps
    w = np.array([[m.angular_velocity.x, m.angular_velocity.y, m.angular_velocity.z]
                  for _, _, m in rows])
    a = np.array([[m.linear_acceleration.x, m.linear_acceleration.y, m.linear_acceleration.z]
                  for _, _, m in rows])
    assert np.array_equal(w, _flu(log.gyro)) and np.array_equal(a, _flu(log.accel))
    m0 = rows[0][2]
    assert m0.header.frame_id == "imu_link"
    assert m0.orientation_covariance[0] == -1.0  # no orientation
    assert not np.any(m0.angular_velocity_covariance) and not np.any(
        m0.linear_acceleration_covariance)


def test_export_ros2_schema_and_times_in_the_raw_mcap(tmp_path):
    from mcap.reader import make_reader

    log = _rfu_log(n=300)
    out = tmp_path / "r.mcap"
    export_ros2(out, log, body_frame="RFU")
    with open(out, "rb") as f:
        reader = make_reader(f)
        summary = reader.get_summary()
        (schema,) = summary.schemas.values()
        (channel,) = summary.channels.values()
        msgs = list(reader.iter_messages(log_time_order=False))
    assert (schema.name, schema.encoding, channel.message_encoding) == (IMU_TYPE, "ros2msg",
                                                                         "cdr")
    assert summary.statistics.message_count == 300  # a summary section: other tools seek it
    # the definition text is rosbags' own full definition (ROS 2 defaults aside)
    ref, _ = TS.generate_msgdef(IMU_TYPE, ros_version=2)
    mine = re.sub(r"^(float64 [xyzw]) [01]$", r"\1", schema.data.decode(), flags=re.M)
    assert mine == ref and schema.data.decode() == IMU_MSGDEF
    for k, (_, _, m) in enumerate(msgs):
        d = TS.deserialize_cdr(m.data, IMU_TYPE)
        ns = d.header.stamp.sec * 10**9 + d.header.stamp.nanosec
        assert m.log_time == m.publish_time == ns == (k + 1) * 10_000_000
        assert m.sequence == k
    d = TS.deserialize_cdr(msgs[7][2].data, IMU_TYPE)
    assert [d.angular_velocity.x, d.angular_velocity.y, d.angular_velocity.z] == \
        log.gyro[7].tolist()  # RFU as stored


def test_export_ros2_increments_become_rates(tmp_path):
    inc = _rfu_log(n=500, kind="increment")
    out = tmp_path / "inc.mcap"
    export_ros2(out, inc)
    back = import_ros2(out, body_frame="FLU")
    assert back.kind == "rate"
    w, f = inc.rates()
    assert np.array_equal(back.gyro, w) and np.array_equal(back.accel, f)


def test_stamp_rounding_is_exact_to_the_nanosecond():
    assert stamp_ns(0.01) == 10_000_000 and stamp_ns(1234.5678) == 1_234_567_800_000
    # exact rational rounding: the double nearest 1.5e-9 lies just below 1.5 ns (a float product
    # 1.5e-9 * 1e9 would give exactly 1.5 and round to 2); 2**-31 s = 0.4657 ns
    assert 1.5e-9 * 1e9 == 1.5 and stamp_ns(1.5e-9) == 1 and stamp_ns(2.0**-31) == 0
    t = np.arange(1, 20001) / 64.05  # not on the ns grid: nearest ns, within 0.5 ns
    ns = np.array([stamp_ns(v) for v in t], dtype=np.float64)
    assert np.max(np.abs(ns - t * 1e9)) <= 0.5 + 1e-6


# ------------------------------------------------------------------- export -> kfjax import


@pytest.mark.parametrize("frame", ["FLU", "RFU", "FRD"])
def test_export_then_import_gives_the_original_back(tmp_path, capsys, frame):
    log = _rfu_log(seed=3)
    native = tmp_path / "log.mcap"
    write_log(native, log)
    orig = read_log(native)
    ros = tmp_path / "ros.mcap"
    assert cli.main(["export", "ros2", str(native), "--out", str(ros), "--body-frame",
                     frame]) == 0
    back_path = tmp_path / "back.mcap"
    assert cli.main(["import", "ros2", str(ros), "--out", str(back_path), "--body-frame",
                     frame]) == 0
    capsys.readouterr()
    back = read_log(back_path)
    for name in ("t_s", "gyro", "accel"):
        assert np.array_equal(getattr(back, name), getattr(orig, name)), name
    assert back.body_frame == "RFU" and back.kind == "rate"
    assert (back.rate_hz, back.latitude_rad, back.longitude_rad, back.height_m) == (
        orig.rate_hz, orig.latitude_rad, orig.longitude_rad, orig.height_m)
    assert back.segments == orig.segments
    assert back.extra["ros2_body_frame"] == frame
    # the wrong frame for a kfjax export is caught from its record
    other = "RFU" if frame != "RFU" else "FLU"
    _cli_error(capsys, ["import", "ros2", str(ros), "--out", str(tmp_path / "x.mcap"),
                        "--body-frame", other], f"--body-frame {frame}")


# --------------------------------------------------------- files written by another tool


@pytest.mark.parametrize("frame,to_frame", [("FLU", _flu), ("FRD", _frd)])
def test_foreign_bag_in_flu_or_frd_imports_as_the_rfu_original(tmp_path, capsys, frame,
                                                               to_frame):
    log = _rfu_log(seed=1)
    mcap = _foreign_bag(tmp_path / "bag", {"/imu/data": _items_from(log, to_frame)})
    out = tmp_path / "out.mcap"
    assert cli.main(["import", "ros2", str(mcap), "--out", str(out), "--body-frame", frame,
                     "--latitude-deg", "34"]) == 0
    assert "2000 samples" in capsys.readouterr().out
    back = read_log(out)
    assert np.array_equal(back.gyro, log.gyro) and np.array_equal(back.accel, log.accel)
    # Unix-epoch stamps: float64 seconds are as exact as the double allows (~0.24 us there)
    np.testing.assert_allclose(back.t_s - 1.7e9, log.t_s, rtol=0, atol=3e-7)
    assert back.rate_hz == pytest.approx(100.0, rel=1e-6)  # mean stamp interval
    assert back.extra["rate_from"] == "mean stamp interval"
    assert back.extra["ros2_frame_id"] == "imu_link"
    assert math.degrees(back.latitude_rad) == pytest.approx(34.0) and back.segments == ()
    # --rate-hz wins
    given = import_ros2(mcap, body_frame=frame, latitude_deg=34.0, rate_hz=100.0)
    assert given.rate_hz == 100.0


def test_orientation_is_ignored_and_log_time_option(tmp_path):
    log = _rfu_log(n=600)
    items = _items_from(log, _flu, ocov0=0.01, quat=(0.1, 0.2, 0.3, 0.927))
    mcap = _foreign_bag(tmp_path / "b", {"/imu": items})
    back = import_ros2(mcap, body_frame="FLU", latitude_deg=34.0)
    assert back.extra["orientation"] == "present (ignored)"
    assert np.array_equal(back.gyro, log.gyro)
    # unstamped messages (stamp 0): refused with advice; the log time then works
    zero = [(ns, _imu_msg(0, 0, _flu(log.gyro)[k], _flu(log.accel)[k]))
            for k, (ns, _) in enumerate(items)]
    mcap0 = _foreign_bag(tmp_path / "z", {"/imu": zero})
    with pytest.raises(FormatError, match="--time-source log_time"):
        import_ros2(mcap0, body_frame="FLU", latitude_deg=34.0)
    lt = import_ros2(mcap0, body_frame="FLU", latitude_deg=34.0, time_source="log_time")
    np.testing.assert_allclose(lt.t_s - 1.7e9, log.t_s, rtol=0, atol=3e-7)
    assert lt.extra["time_source"] == "log_time"


# ------------------------------------------------------------------------------- errors


def test_topic_choice_and_errors(tmp_path, capsys):
    log = _rfu_log(n=400)
    mcap = _foreign_bag(tmp_path / "two", {"/imu/a": _items_from(log, _flu),
                                           "/imu/b": _items_from(log, _flu)},
                        extra_string_topic=True)
    out = str(tmp_path / "o.mcap")
    base = ["import", "ros2", str(mcap), "--out", out, "--body-frame", "FLU",
            "--latitude-deg", "34"]
    _cli_error(capsys, base, "2 sensor_msgs/msg/Imu topics", "/imu/a (400 messages)",
               "/imu/b (400 messages)", "--topic")
    _cli_error(capsys, base + ["--topic", "/chatter"], "'/chatter' is not a",
               "/imu/a (400 messages), /imu/b (400 messages)")
    assert cli.main(base + ["--topic", "/imu/b"]) == 0
    assert read_log(out).extra["ros2_topic"] == "/imu/b"
    capsys.readouterr()

    # not an Imu file at all
    with Writer(tmp_path / "str", version=8, storage_plugin=StoragePlugin.MCAP) as w:
        conn = w.add_connection("/chatter", "std_msgs/msg/String", typestore=TS)
        w.write(conn, 1, TS.serialize_cdr(TS.types["std_msgs/msg/String"](data="x"),
                                          "std_msgs/msg/String"))
    (strf,) = (tmp_path / "str").glob("*.mcap")
    _cli_error(capsys, ["import", "ros2", str(strf), "--out", out, "--body-frame", "FLU",
                        "--latitude-deg", "34"], "no sensor_msgs/msg/Imu channel",
               "/chatter (std_msgs/msg/String)")
    # a native kfjax file
    native = tmp_path / "native.mcap"
    write_log(native, log)
    _cli_error(capsys, ["import", "ros2", str(native), "--out", out, "--body-frame", "FLU",
                        "--latitude-deg", "34"], "native kfjax file")
    # not MCAP, truncated
    txt = tmp_path / "t.mcap"
    txt.write_text("hello")
    _cli_error(capsys, ["import", "ros2", str(txt), "--out", out, "--body-frame", "FLU",
                        "--latitude-deg", "34"], "not an MCAP file")
    data = mcap.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) * 2 // 3])
    _cli_error(capsys, ["import", "ros2", str(cut), "--out", out, "--body-frame", "FLU",
                        "--latitude-deg", "34", "--topic", "/imu/a"], "truncated")
    # no latitude
    _cli_error(capsys, base[:-2] + ["--topic", "/imu/a"], "latitude is missing")
    # the body frame is never assumed
    with pytest.raises(SystemExit) as info:
        cli.main(["import", "ros2", str(mcap), "--out", out, "--latitude-deg", "34"])
    assert info.value.code == 2 and "--body-frame" in capsys.readouterr().err
    with pytest.raises(ConfigError, match="REP-103 is FLU"):
        import_ros2(mcap, body_frame=None, latitude_deg=34.0)


@pytest.mark.parametrize("field", ["angular_velocity", "linear_acceleration"])
def test_absent_covariance_is_refused(tmp_path, capsys, field):
    log = _rfu_log(n=300)
    kw = {"wcov0": -1.0} if field == "angular_velocity" else {"acov0": -1.0}
    items = _items_from(log, _flu)
    items[5:] = _items_from(log, _flu, **kw)[5:]
    mcap = _foreign_bag(tmp_path / "cov", {"/imu": items})
    _cli_error(capsys, ["import", "ros2", str(mcap), "--out", str(tmp_path / "o.mcap"),
                        "--body-frame", "FLU", "--latitude-deg", "34"], "message 5",
               f"{field}_covariance[0] = -1", "absent")
    assert not (tmp_path / "o.mcap").exists()


def test_nan_and_time_errors_are_refused_by_validation(tmp_path, capsys):
    log = _rfu_log(n=500)
    items = _items_from(log, _flu)
    bad_w = _flu(log.gyro)[42].copy()
    bad_w[1] = np.nan
    ns = items[42][0]
    items[42] = (ns, _imu_msg(ns // 10**9, ns % 10**9, bad_w, _flu(log.accel)[42]))
    mcap = _foreign_bag(tmp_path / "nan", {"/imu": items})
    err = _cli_error(capsys, ["import", "ros2", str(mcap), "--out", str(tmp_path / "o.mcap"),
                              "--body-frame", "FLU", "--latitude-deg", "34"], "NaN")
    assert "42" in err
    with pytest.raises(DataError):
        import_ros2(mcap, body_frame="FLU", latitude_deg=34.0)


def test_help_mentions_rep103(capsys):
    with pytest.raises(SystemExit) as info:
        cli.main(["import", "ros2", "--help"])
    assert info.value.code == 0
    text = " ".join(capsys.readouterr().out.split())
    assert "REP-103 is FLU" in text and "--body-frame" in text
    for argv in (["export", "--help"], ["export", "ros2", "--help"], ["export", "csv", "--help"],
                 ["import", "npz", "--help"]):
        with pytest.raises(SystemExit) as info:
            cli.main(argv)
        assert info.value.code == 0
        assert "usage: kfjax" in capsys.readouterr().out


def test_corrupted_export_is_refused(tmp_path, capsys):
    out = tmp_path / "r.mcap"
    export_ros2(out, _rfu_log(n=400))
    data = bytearray(out.read_bytes())
    for offset in (len(data) // 3, len(data) // 2):
        bad = bytearray(data)
        bad[offset] ^= 0x10
        p = tmp_path / f"flip{offset}.mcap"
        p.write_bytes(bytes(bad))
        with pytest.raises(FormatError, match="corrupted|truncated"):
            import_ros2(p, body_frame="FLU")
    assert cli.main(["import", "ros2", str(out), "--out", str(tmp_path / "ok.mcap"),
                     "--body-frame", "FLU"]) == 0
    capsys.readouterr()


def test_undecodable_message_is_a_format_error(tmp_path, capsys):
    from mcap.writer import Writer as McapWriter

    good = TS.serialize_cdr(_imu_msg(1, 0, [0.0, 0.0, 0.0], [0.0, 0.0, 9.8]), IMU_TYPE)
    p = tmp_path / "short.mcap"
    with open(p, "wb") as f:
        w = McapWriter(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(IMU_TYPE, "ros2msg", IMU_MSGDEF.encode())
        cid = w.register_channel("/imu", "cdr", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=good)
        w.add_message(cid, log_time=2, publish_time=2, data=good[:40])  # cut short
        w.finish()
    _cli_error(capsys, ["import", "ros2", str(p), "--out", str(tmp_path / "o.mcap"),
                        "--body-frame", "FLU", "--latitude-deg", "34"], "message 1",
               "cannot decode it as sensor_msgs/msg/Imu")


def test_broken_schema_text_is_a_format_error(tmp_path):
    from mcap.writer import Writer as McapWriter

    p = tmp_path / "schema.mcap"
    with open(p, "wb") as f:
        w = McapWriter(f)
        w.start(profile="ros2", library="test")
        sid = w.register_schema(IMU_TYPE, "ros2msg", b"this is not ~ a message definition\n")
        cid = w.register_channel("/imu", "cdr", sid)
        w.add_message(cid, log_time=1, publish_time=1, data=b"\x00\x01\x00\x00" + bytes(40))
        w.finish()
    with pytest.raises(FormatError, match="schema text cannot be parsed"):
        import_ros2(p, body_frame="FLU", latitude_deg=34.0)


def test_recover_keeps_the_whole_chunks_before_the_damage(tmp_path, capsys):
    log = _rfu_log(n=6000)
    out = tmp_path / "r.mcap"
    export_ros2(out, log)  # ~2.6 MB: three 1 MiB chunks
    data = out.read_bytes()
    cut = tmp_path / "cut.mcap"
    cut.write_bytes(data[: len(data) // 2])
    _cli_error(capsys, ["import", "ros2", str(cut), "--out", str(tmp_path / "o.mcap"),
                        "--body-frame", "FLU"], "truncated", "--recover")
    with pytest.warns(KfjaxWarning, match="--recover kept the .* messages of topic /imu"):
        part = import_ros2(cut, body_frame="FLU", recover=True)
    assert 0 < part.n_samples < log.n_samples
    assert part.extra["recovered"]["messages_kept"] == part.n_samples
    k = part.n_samples
    assert np.array_equal(part.gyro, log.gyro[:k]) and np.array_equal(part.t_s, log.t_s[:k])
    # the CLI prints the warning as one line and writes the part it kept
    kept = tmp_path / "kept.mcap"
    assert cli.main(["import", "ros2", str(cut), "--out", str(kept), "--body-frame", "FLU",
                     "--recover"]) == 0
    err = capsys.readouterr().err
    assert err.startswith("kfjax: warning: ") and err.count("\n") == 1, err
    assert read_log(kept).n_samples == k
