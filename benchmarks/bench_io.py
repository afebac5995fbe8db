"""I/O throughput: native MCAP read/write, the importers and the exporters (samples/s).

Data: a synthetic static RFU rate log (100 Hz, navigation-grade noise).  Sizes (defaults):
``--samples`` 3,000,000 for the native MCAP and ``.npz`` paths, ``--text-samples`` 200,000 for
CSV and PSINS text, ``--ros2-samples`` 20,000 for ROS 2 (one CDR message per sample, encoded and
decoded in Python by ``mcap-ros2-support``).  Each timing is the median of ``--repeat`` runs
(files in a temporary folder; the OS file cache is warm after the first run); the best run is
recorded too (``best_s``, ``samples_per_s_best``), the better guide on a shared, loaded machine.

Measured:

* ``native_write``: :func:`kfjax.io.mcap.write_log` (zstd chunks, CRCs), 1000 samples/message;
* ``native_read``: :func:`kfjax.io.mcap.read_log` (CRC-validated single pass, no validation);
* ``load_log``: :func:`kfjax.load_log` = ``read_log`` + :func:`kfjax.validate_log`;
* ``native_read_spm10000``: ``read_log`` of the same data written with 10,000 samples/message;
* ``import_csv`` / ``import_psins`` / ``import_npz`` / ``import_ros2`` (each validates);
* ``export_csv`` / ``export_npz`` / ``export_ros2``;
* ``native_read_profile``: where ``read_log``'s time goes (cProfile, by function, and the file
  read and record scan alone), since the target is >= 5 million samples/s;
* ``native_read_what_ifs``: the parts of the read path timed alone, and ``read_log`` of the same
  data in uncompressed chunks (see :func:`_read_what_ifs`).

Usage: ``python benchmarks/bench_io.py [--samples N] [--repeat R] [--json PATH]``; writes JSON
(default ``benchmarks/results/bench_io.json``) and prints a table.  The default run takes about a
minute on 2 cores.
"""

from __future__ import annotations

import argparse
import cProfile
import datetime
import io
import json
import math
import os
import platform
import pstats
import statistics
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

import numpy as np  # noqa: E402

TARGET_READ_SAMPLES_PER_S = 5e6


def _log(n: int, seed: int = 0):
    from kfjax.io.data import ImuLog, Segment

    rng = np.random.default_rng(seed)
    lat = math.radians(34.25)
    w_ie = 7.2921151467e-5
    t = np.arange(1, n + 1) / 100.0
    gyro = np.array([0.0, w_ie * math.cos(lat), w_ie * math.sin(lat)]) \
        + 1e-5 * rng.standard_normal((n, 3))
    accel = np.array([0.0, 0.0, 9.7966]) + 1e-3 * rng.standard_normal((n, 3))
    seg = Segment(name="static", kind="static", start_s=0.0, end_s=float(t[-1]), roll_deg=0.0,
                  pitch_deg=0.0, heading_deg=0.0)
    return ImuLog(t_s=t, gyro=gyro, accel=accel, kind="rate", rate_hz=100.0, latitude_rad=lat,
                  longitude_rad=math.radians(108.9), height_m=380.0, segments=(seg,),
                  source="<bench>")


def _psins_file(path: Path, n: int, seed: int = 0) -> None:
    """A PSINS .imu text log of ``n`` static samples (integer counts, 100 Hz)."""
    rng = np.random.default_rng(seed)
    gyro = np.round(rng.normal([0.0, 0.2, 0.3], 2.0, (n, 3))).astype(np.int64)
    accel = np.round(rng.normal([0.0, 0.0, 80.0], 1.0, (n, 3))).astype(np.int64)
    head = ("% PSINS-format SIMU log file (kfjax benchmark)\n"
            "0.0 0.0 -30.0 0.0 0.0 0.0\n34.25 108.9 380.0 0.0 10.0 9.7803267715\n"
            "0.1 0.1 0.1 125.0 125.0 125.0\n")
    body = io.StringIO()
    np.savetxt(body, np.column_stack([gyro, accel]), fmt="%d")
    path.write_text(head + body.getvalue())


def _median_time(fn, repeat: int):
    times = []
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times), times, out


def _row(name: str, n: int, repeat: int, fn, note: str = "") -> dict:
    med, times, _ = _median_time(fn, repeat)
    best = min(times)
    return {"name": name, "samples": n, "time_s": med, "times_s": times, "best_s": best,
            "samples_per_s": n / med, "samples_per_s_best": n / best, "note": note}


def _profile_read(path: Path, n: int) -> dict:
    from kfjax.io import mcap as _mcap

    raw = path.read_bytes()
    t0 = time.perf_counter()
    with open(path, "rb") as f:
        f.read()
    file_read = time.perf_counter() - t0
    scan = None
    if hasattr(_mcap, "_scan_records"):  # private: the engine of read_log's record pass
        t0 = time.perf_counter()
        try:
            _mcap._scan_records(path, str(path))
            scan = time.perf_counter() - t0
        except TypeError:  # its signature changed
            scan = None
    prof = cProfile.Profile()
    t0 = time.perf_counter()
    prof.enable()
    _mcap.read_log(path)
    prof.disable()
    total = time.perf_counter() - t0
    stats = pstats.Stats(prof)
    rows = []
    for (file, line, func), (_cc, ncalls, tottime, _ct, _callers) in stats.stats.items():
        rows.append({"function": f"{Path(file).name}:{line}({func})", "calls": ncalls,
                     "tottime_s": tottime})
    rows.sort(key=lambda r: -r["tottime_s"])
    prof_total = sum(r["tottime_s"] for r in rows)
    for r in rows:
        r["share"] = r["tottime_s"] / prof_total if prof_total else 0.0
    return {"samples": n, "file_bytes": len(raw), "bytes_per_sample": len(raw) / n,
            "raw_bytes_per_sample": 56, "file_read_s": file_read, "scan_records_s": scan,
            "read_log_profiled_s": total, "top_functions": rows[:10]}


def _crc_time(data: bytes, repeat: int) -> float:
    import zlib

    return _median_time(lambda: zlib.crc32(data), repeat)[0]


def _read_what_ifs(path: Path, log, tmp: Path, repeat: int) -> dict:
    """Where ``read_log`` could gain: each part of its path timed alone, on the same data.

    Measurements only (``kfjax/_mcap.py`` is not changed): ``read_log`` of a copy written with
    *uncompressed* chunks (the writer's compression switched off for that one call), zstd
    decompression and ``zlib.crc32`` alone, and the sample assembly as ``read_log`` does it
    (concatenate the blocks, then three ``ascontiguousarray`` copies) against one pass that fills
    preallocated ``t_s``/``gyro``/``accel`` arrays from the blocks.
    """
    import mcap.writer as mcap_writer
    import zstandard
    from mcap.records import Chunk
    from mcap.stream_reader import StreamReader

    from kfjax.io import mcap as _mcap

    n = log.n_samples
    plain = tmp / "plain.mcap"
    orig_init = mcap_writer.Writer.__init__

    def no_compression(self, *a, **k):
        k["compression"] = mcap_writer.CompressionType.NONE
        orig_init(self, *a, **k)

    mcap_writer.Writer.__init__ = no_compression
    try:
        _mcap.write_log(plain, log)
    finally:
        mcap_writer.Writer.__init__ = orig_init
    out = {"samples": n, "plain_file_bytes": plain.stat().st_size,
           "zstd_file_bytes": path.stat().st_size}
    out["read_log_zstd_s"] = _median_time(lambda: _mcap.read_log(path), repeat)[0]
    out["read_log_uncompressed_s"] = _median_time(lambda: _mcap.read_log(plain), repeat)[0]
    with open(path, "rb") as f:
        chunks = [r for r in StreamReader(f, emit_chunks=True).records if isinstance(r, Chunk)]
    dec = zstandard.ZstdDecompressor()
    out["zstd_decompress_s"] = _median_time(
        lambda: [dec.decompress(c.data, max_output_size=c.uncompressed_size) for c in chunks],
        repeat)[0]
    out["crc32_one_pass_s"] = _crc_time(plain.read_bytes(), repeat)
    if hasattr(_mcap, "_scan_records") and hasattr(_mcap, "_read_channel"):
        try:
            _md, _sch, channels, messages = _mcap._scan_records(path, str(path))

            def as_now():
                tab = _mcap._read_channel(_mcap.IMU_TOPIC, _mcap.IMU_COLUMNS, channels,
                                          messages, str(path))
                return (np.ascontiguousarray(tab[:, 0]), np.ascontiguousarray(tab[:, 1:4]),
                        np.ascontiguousarray(tab[:, 4:7]))

            def one_pass():
                blocks = [np.frombuffer(m.data, dtype="<f8", offset=16).reshape(-1, 7)
                          for m in messages]
                total = sum(b.shape[0] for b in blocks)
                t, g, a = np.empty(total), np.empty((total, 3)), np.empty((total, 3))
                i = 0
                for b in blocks:
                    j = i + b.shape[0]
                    t[i:j], g[i:j], a[i:j] = b[:, 0], b[:, 1:4], b[:, 4:7]
                    i = j
                return t, g, a

            ref, alt = as_now(), one_pass()
            assert all(np.array_equal(x, y) for x, y in zip(ref, alt))
            out["assemble_as_read_log_s"] = _median_time(as_now, repeat)[0]
            out["assemble_one_pass_s"] = _median_time(one_pass, repeat)[0]
        except (TypeError, ValueError, AttributeError):  # private helpers changed
            pass
    for k in ("read_log_zstd_s", "read_log_uncompressed_s"):
        out[k.replace("_s", "_samples_per_s")] = n / out[k]
    return out


def run(samples: int, text_samples: int, ros2_samples: int, repeat: int) -> dict:
    from kfjax.io.exporters import export_csv, export_npz
    from kfjax.io.importers import import_csv, import_npz, import_psins
    from kfjax.io.load import load_log
    from kfjax.io.mcap import read_log, write_log
    from kfjax.io.ros2 import export_ros2, import_ros2

    results = []
    with tempfile.TemporaryDirectory(prefix="kfjax-bench-io-") as tmp:
        tmp = Path(tmp)
        big = _log(samples)
        native = tmp / "big.mcap"
        results.append(_row("native_write", samples, repeat, lambda: write_log(native, big),
                            "write_log, zstd, CRCs, 1000 samples/message"))
        results.append(_row("native_read", samples, repeat, lambda: read_log(native),
                            "read_log: CRC-validated pass, no validation"))
        results.append(_row("load_log", samples, repeat, lambda: load_log(native),
                            "read_log + validate_log"))
        native10k = tmp / "big10k.mcap"
        write_log(native10k, big, samples_per_message=10_000)
        results.append(_row("native_read_spm10000", samples, repeat,
                            lambda: read_log(native10k), "read_log, 10000 samples/message"))
        profile = _profile_read(native, samples)
        what_ifs = _read_what_ifs(native, big, tmp, repeat)

        npz_n = min(samples, 1_000_000)
        npz_log = _log(npz_n, seed=1)
        npz = tmp / "x.npz"
        results.append(_row("export_npz", npz_n, repeat, lambda: export_npz(npz, npz_log)))
        results.append(_row("import_npz", npz_n, repeat, lambda: import_npz(npz),
                            "np.load(allow_pickle=False) + validation"))

        small = _log(text_samples, seed=2)
        csv = tmp / "x.csv"
        results.append(_row("export_csv", text_samples, repeat, lambda: export_csv(csv, small),
                            "repr floats, 7 columns"))
        results.append(_row("import_csv", text_samples, repeat, lambda: import_csv(
            csv, gyro_unit="rad/s", accel_unit="m/s^2", time_column="t_s"),
            "np.loadtxt + validation"))
        imu = tmp / "x.imu"
        _psins_file(imu, text_samples)
        results.append(_row("import_psins", text_samples, repeat, lambda: import_psins(imu),
                            "integer counts text + validation"))

        ros_log = _log(ros2_samples, seed=3)
        ros = tmp / "ros.mcap"
        results.append(_row("export_ros2", ros2_samples, repeat,
                            lambda: export_ros2(ros, ros_log),
                            "one sensor_msgs/msg/Imu per sample, mcap_ros2 CDR encoder"))
        results.append(_row("import_ros2", ros2_samples, repeat,
                            lambda: import_ros2(ros, body_frame="FLU"),
                            "mcap_ros2 CDR decoder + validation"))

    read = next(r for r in results if r["name"] == "native_read")
    return {
        "benchmark": "io",
        "date": datetime.datetime.now(datetime.UTC).isoformat(timespec="seconds"),
        "machine": _machine(),
        "config": {"samples": samples, "text_samples": text_samples,
                   "ros2_samples": ros2_samples, "repeat": repeat, "rate_hz": 100.0},
        "target_native_read_samples_per_s": TARGET_READ_SAMPLES_PER_S,
        "native_read_meets_target": read["samples_per_s"] >= TARGET_READ_SAMPLES_PER_S,
        "load_average": [round(v, 2) for v in os.getloadavg()],
        "results": results,
        "native_read_profile": profile,
        "native_read_what_ifs": what_ifs,
    }


def _machine() -> dict:
    import mcap
    import mcap_ros2

    info = {"platform": platform.platform(), "processor": platform.processor()
            or platform.machine(), "cpu_count": os.cpu_count(),
            "python": platform.python_version(), "numpy": np.__version__,
            "mcap": getattr(mcap, "__version__", "?"),
            "mcap_ros2": getattr(mcap_ros2, "__version__", "?")}
    try:
        import zstandard

        info["zstandard"] = zstandard.__version__
    except ImportError:  # pragma: no cover
        pass
    return info


def _table(res: dict) -> str:
    lines = [f"kfjax I/O benchmark, {res['date']}, {res['machine']['platform']}, "
             f"{res['machine']['cpu_count']} CPUs, Python {res['machine']['python']}, "
             f"NumPy {res['machine']['numpy']}",
             f"{'path':<22} {'samples':>10} {'median s':>9} {'samples/s':>10} "
             f"{'best/s':>10}  note"]
    for r in res["results"]:
        lines.append(f"{r['name']:<22} {r['samples']:>10d} {r['time_s']:>9.3f} "
                     f"{r['samples_per_s']:>10.3g} {r['samples_per_s_best']:>10.3g}  {r['note']}")
    p = res["native_read_profile"]
    verdict = "meets" if res["native_read_meets_target"] else "is BELOW"
    lines.append(f"native read (median) {verdict} the {TARGET_READ_SAMPLES_PER_S:.0e} samples/s "
                 f"target (1-min load average at the end: {res['load_average'][0]}).")
    scan = "n/a" if p["scan_records_s"] is None else f"{p['scan_records_s']:.3f} s"
    lines.append(f"read_log profile ({p['samples']} samples, {p['file_bytes'] / 1e6:.0f} MB, "
                 f"{p['bytes_per_sample']:.1f} B/sample of 56 raw): file read "
                 f"{p['file_read_s']:.3f} s, record scan {scan}, read_log under cProfile "
                 f"{p['read_log_profiled_s']:.3f} s; by function:")
    for r in p["top_functions"][:8]:
        lines.append(f"  {r['share'] * 100:5.1f}%  {r['tottime_s']:.3f} s  {r['calls']:>7d} calls"
                     f"  {r['function']}")
    w = res["native_read_what_ifs"]
    lines.append(f"what-ifs on the same {w['samples']} samples (read_log unchanged): zstd file "
                 f"{w['read_log_zstd_s']:.3f} s ({w['read_log_zstd_samples_per_s']:.3g}/s), "
                 f"uncompressed-chunk file {w['read_log_uncompressed_s']:.3f} s "
                 f"({w['read_log_uncompressed_samples_per_s']:.3g}/s, "
                 f"{w['plain_file_bytes'] / w['zstd_file_bytes']:.2f}x the bytes); zstd "
                 f"decompress alone {w['zstd_decompress_s']:.3f} s; crc32 of the data once "
                 f"{w['crc32_one_pass_s']:.3f} s")
    if "assemble_one_pass_s" in w:
        lines.append(f"  sample assembly: concatenate + 3 ascontiguousarray copies "
                     f"{w['assemble_as_read_log_s']:.3f} s; one pass into preallocated arrays "
                     f"{w['assemble_one_pass_s']:.3f} s")
    return "\n".join(lines)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--samples", type=int, default=3_000_000)
    ap.add_argument("--text-samples", type=int, default=200_000)
    ap.add_argument("--ros2-samples", type=int, default=20_000)
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--json", default=str(HERE / "results" / "bench_io.json"))
    args = ap.parse_args(argv)
    res = run(args.samples, args.text_samples, args.ros2_samples, args.repeat)
    Path(args.json).parent.mkdir(parents=True, exist_ok=True)
    Path(args.json).write_text(json.dumps(res, indent=2) + "\n")
    print(_table(res))
    print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
