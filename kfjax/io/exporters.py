"""Exporters from an :class:`ImuLog` to files other tools read: CSV and NumPy ``.npz``.

(ROS 2 ``sensor_msgs/msg/Imu`` MCAP is :func:`kfjax.io.ros2.export_ros2`.)  Outputs are written
atomically; the round trips through :func:`kfjax.io.importers.import_csv` and
:func:`kfjax.io.importers.import_npz` give the same float64 arrays back, bit for bit.

CSV layout (``export_csv``)::

    # kfjax export csv: ...one line in words: sample kind, units, time convention, body axes...
    # kfjax-metadata: {"format": "kfjax-csv", "sample_kind": ..., "gyro_unit": ..., ...}
    # read back with: kfjax import csv FILE --out FILE.mcap --gyro-unit ... --time-column t_s
    t_s,gyro_x,gyro_y,gyro_z,accel_x,accel_y,accel_z
    0.01,-1.2e-05,...

* Columns exactly ``t_s, gyro_x, gyro_y, gyro_z, accel_x, accel_y, accel_z``; every number is
  Python's shortest round-trip ``repr`` of the float64, so parsing gives the same bits back.
* SI units, body axes RFU (x right, y forward, z up), ``t_s`` in s at the end of each sample
  interval (the :class:`ImuLog` convention).  A rate log is written in rad/s and m/s^2; an
  increment log is written *as stored*, in rad and m/s per sample (exact; the comment lines say
  so), or with ``rates=True`` as rates (increments divided by the nominal period, as
  :meth:`ImuLog.rates`; not bit-exact against the increments).
* The ``# kfjax-metadata:`` line is JSON: ``format`` "kfjax-csv", ``sample_kind``, the units,
  ``body_frame``, ``rate_hz``, ``latitude_deg``, ``longitude_deg``, ``height_m``, ``segments``,
  ``n_samples``, ``source``; ``import_csv`` takes the site, rate and segments from it when not
  given, and refuses units that contradict it.

``.npz`` layout (``export_npz``): the entries :func:`kfjax.io.importers.import_npz` reads: arrays
``t_s`` (N,), ``gyro`` and ``accel`` (N, 3) as stored (SI, RFU), and the scalars ``rate_hz``,
``kind``, ``latitude_deg``, ``longitude_deg``, ``height_m``, ``gyro_unit``, ``accel_unit``,
``time_unit`` = "s", ``body_frame`` = "RFU" and ``segments_json`` (the segments as JSON text).

Exports carry the samples and the dataset metadata; a simulated log's truth stays in its native
file.
"""

from __future__ import annotations

import json
import os

import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.core.units import DEG
from kfjax.io.data import ImuLog
from kfjax.io.files import atomic_output, jsonable
from kfjax.io.importers import CSV_METADATA_PREFIX

CSV_COLUMNS = ("t_s", "gyro_x", "gyro_y", "gyro_z", "accel_x", "accel_y", "accel_z")
#: SI units of the columns by sample kind: (gyro, accel).
UNITS_BY_KIND = {"rate": ("rad/s", "m/s^2"), "increment": ("rad", "m/s")}
_ROWS_PER_WRITE = 65536


def _arrays(log: ImuLog, rates: bool) -> tuple[str, np.ndarray, np.ndarray]:
    if log.kind not in UNITS_BY_KIND:
        raise ConfigError(f"{log.source}: sample kind {log.kind!r} is neither rate nor increment")
    if rates and log.kind == "increment":
        g, a = log.rates()
        return "rate", g, a
    return log.kind, np.asarray(log.gyro, np.float64), np.asarray(log.accel, np.float64)


def _site(log: ImuLog) -> dict:
    return {"rate_hz": float(log.rate_hz), "latitude_deg": log.latitude_rad / DEG,
            "longitude_deg": log.longitude_rad / DEG, "height_m": float(log.height_m)}


def export_csv(path: str | os.PathLike, log: ImuLog, *, rates: bool = False) -> int:
    """Write ``log`` as CSV (layout in the module docstring), atomically; returns rows written.

    **Arguments:**

    - ``path``: the ``.csv`` file to write.
    - ``log``: the data set (SI units, body axes RFU), as loaded.
    - ``rates``: for an increment log, write rates (rad/s, m/s^2) instead of the increments
      (rad, m/s per sample).  No effect on a rate log.
    """
    kind, gyro, accel = _arrays(log, rates)
    gu, au = UNITS_BY_KIND[kind]
    t = np.asarray(log.t_s, np.float64)
    n = t.shape[0]
    if gyro.shape != (n, 3) or accel.shape != (n, 3):
        raise ConfigError(f"{log.source}: log arrays disagree: t_s {t.shape}, gyro {gyro.shape}, "
                          f"accel {accel.shape}")
    meta = {"format": "kfjax-csv", "sample_kind": kind, "gyro_unit": gu, "accel_unit": au,
            "time_unit": "s", "body_frame": "RFU", **_site(log),
            "segments": [s.to_dict() for s in log.segments], "n_samples": n,
            "source": str(log.source)}
    if rates and log.kind == "increment":
        meta["converted_from"] = "increment"
    try:
        meta_json = json.dumps(jsonable(meta), allow_nan=False)
    except ValueError as exc:
        raise ConfigError(f"{log.source}: the log's metadata is not finite ({exc})") from None
    what = ("rates: gyro rad/s, accel m/s^2" if kind == "rate"
            else "increments per sample: gyro rad, accel m/s")
    head = [
        f"# kfjax export csv: {n} samples, {what}; t_s in s at the end of each sample interval; "
        "body axes RFU (x right, y forward, z up)",
        f"{CSV_METADATA_PREFIX} {meta_json}",
        f"# read back with: kfjax import csv FILE --out FILE.mcap --gyro-unit {gu} "
        f"--accel-unit {au} --time-column t_s",
        ",".join(CSV_COLUMNS),
    ]
    cols = [t, *gyro.T, *accel.T]
    with atomic_output(path) as f:
        f.write(("\n".join(head) + "\n").encode())
        for start in range(0, n, _ROWS_PER_WRITE):
            parts = [map(repr, c[start:start + _ROWS_PER_WRITE].tolist()) for c in cols]
            f.write(("\n".join(map(",".join, zip(*parts))) + "\n").encode())
    return n


def export_npz(path: str | os.PathLike, log: ImuLog) -> int:
    """Write ``log`` as a NumPy ``.npz`` (entries in the module docstring), atomically.

    Returns the number of samples written.  Arrays are stored as float64, unchanged.
    """
    kind, gyro, accel = _arrays(log, False)
    gu, au = UNITS_BY_KIND[kind]
    with atomic_output(path) as f:
        np.savez(f, t_s=np.asarray(log.t_s, np.float64), gyro=gyro, accel=accel,
                 kind=np.array(kind), gyro_unit=np.array(gu), accel_unit=np.array(au),
                 time_unit=np.array("s"), body_frame=np.array("RFU"),
                 segments_json=np.array(json.dumps([sg.to_dict() for sg in log.segments])),
                 **{k: np.array(v, dtype=np.float64) for k, v in _site(log).items()})
    return int(np.asarray(log.t_s).shape[0])
