"""What is in an IMU log: :func:`inspect_log` (a JSON-able report) and :func:`format_report`.

The report (keys are a public interface, used by ``kfjax inspect --json``):

* ``file``, ``format`` ("kfjax-mcap", "psins-imu", ...), ``channels`` (MCAP: one entry per channel
  with ``topic``, ``schema``, ``schema_encoding``, ``message_encoding``, ``messages``);
* ``samples``, ``kind``, ``start_s``, ``end_s``, ``duration_s``;
* ``rate``: ``nominal_hz`` (metadata), ``estimated_hz`` (from the stamps: 1 / mean interval),
  ``relative_difference``, ``interval_jitter_rel`` (std of the intervals / nominal period);
* ``gaps``: ``max_interval_s``, ``max_interval_periods``, ``over_1_5_periods`` (a count: 0 for a
  log that passed validation) and ``threshold_periods``;
* ``static_segments``: :class:`kfjax.noise.static_detect.StaticSegment` dicts (start/end/duration,
  roll/pitch/heading in deg, heading sigma and note, means);
* ``units``: the verdict and the numbers behind it (median |f| in m/s^2 and g, static mean |omega|
  as a multiple of Earth rate, whether the gyro resolves Earth rate);
* ``white_noise``: ``native`` and ``at_10_hz`` = :func:`kfjax.noise.static_detect.white_noise_estimate`
  at the log's rate and decimated to 10 Hz (``null`` with a ``note`` when no static data);
* ``metadata``: site (lat/lon in deg, height m), ``body_frame``, ``segments`` (from the file),
  ``truth`` (biases in deg/h and micro-g, noise, initial attitude) when present, ``extra``.

The log given is expected to be validated (``kfjax inspect`` loads it through
:func:`kfjax.io.load.load_log`, so bad data exit 2 before any report).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from kfjax.core.earth import OMEGA_IE_RAD_PER_S
from kfjax.core.errors import DataError
from kfjax.core.units import DEG, DEG_PER_H, G0_M_PER_S2, UG
from kfjax.io.data import ImuLog
from kfjax.io.validate import GAP_FACTOR
from kfjax.noise.static_detect import detect_static_segments, white_noise_estimate

#: The rate the decimated white-noise estimate is given at (the KF's default rate).
KF_RATE_HZ = 10.0


def _format_of(path: Path | None) -> str:
    if path is None:
        return "memory"
    name = path.name.lower()
    for end, fmt in ((".imu.gz", "psins-imu (gzip)"), (".mcap", "kfjax-mcap"),
                     (".imu", "psins-imu"), (".csv", "csv")):
        if name.endswith(end):
            return fmt
    return "kfjax-mcap"


def _channels(path: Path | None) -> list[dict]:
    if path is None or not path.is_file():
        return []
    with open(path, "rb") as f:
        if f.read(8) != b"\x89MCAP0\r\n":
            return []
    from kfjax.io.mcap_scan import scan_mcap

    return scan_mcap(path).channel_table()


def _units(log: ImuLog, segments) -> dict:
    omega, f = log.rates()
    f_med = float(np.median(np.linalg.norm(f, axis=1)))
    out = {"accel_median_norm_m_per_s2": f_med, "accel_median_norm_g": f_med / G0_M_PER_S2,
           "gyro_unit": "rad" if log.kind == "increment" else "rad/s",
           "accel_unit": "m/s" if log.kind == "increment" else "m/s^2"}
    if segments:
        ratios = [float(np.linalg.norm(s.gyro_mean_rad_per_s)) / OMEGA_IE_RAD_PER_S
                  for s in segments]
        out["static_gyro_mean_over_earth_rate"] = ratios
        resolves = any(s.heading_deg is not None for s in segments)
    else:
        out["static_gyro_mean_over_earth_rate"] = []
        resolves = False
    out["gyro_resolves_earth_rate"] = resolves
    out["verdict"] = (
        f"SI units consistent: median |f| = {f_med:.6g} m/s^2 ({f_med / G0_M_PER_S2:.4g} g0)"
        + ("; static gyro means near Earth rate (navigation grade)" if resolves else
           "; the gyro does not resolve Earth rate here (MEMS-grade bias or no static data)"))
    return out


def _metadata(log: ImuLog) -> dict:
    md = {"latitude_deg": log.latitude_rad / DEG, "longitude_deg": log.longitude_rad / DEG,
          "height_m": log.height_m, "rate_hz": log.rate_hz, "sample_kind": log.kind,
          "body_frame": log.body_frame, "segments": [s.to_dict() for s in log.segments],
          "extra": dict(log.extra)}
    if log.truth is not None:
        tr = log.truth
        md["truth"] = {
            "gyro_bias_deg_per_h": [float(v) for v in np.asarray(tr.gyro_bias_rad_per_s)
                                    / DEG_PER_H],
            "accel_bias_ug": [float(v) for v in np.asarray(tr.accel_bias_m_per_s2) / UG],
            "noise": tr.noise,
            "initial_roll_pitch_heading_deg": [float(v) for v in
                                               tr.initial_roll_pitch_heading_deg],
            "has_series": tr.series_t_s is not None,
        }
    else:
        md["truth"] = None
    return md


def _noise(log: ImuLog, segments, rate_hz):
    try:  # at a KF rate: the samples as the filter integrates them
        return white_noise_estimate(log, segments, rate_hz=rate_hz,
                                    as_the_kf_integrates=rate_hz is not None)
    except DataError as exc:
        return {"note": str(exc)}


def inspect_log(log: ImuLog, path: str | None = None) -> dict:
    """The report described in the module docstring for a (validated) ``log``; ``path`` (the
    file it came from, default ``log.source``) is scanned for its MCAP channels."""
    p = Path(path if path is not None else log.source) if (path or log.source) else None
    if p is not None and not p.is_file():
        p = None
    t = log.t_s
    n = log.n_samples
    dt_nom = float(log.dt_s)
    if n >= 2:
        d = np.diff(t)
        mean_dt = float((t[-1] - t[0]) / (n - 1))
        est = 1.0 / mean_dt
        jitter = float(np.std(d)) / dt_nom
        max_dt = float(d.max())
        n_gaps = int(np.count_nonzero(d > GAP_FACTOR * dt_nom))
    else:  # one sample: nothing to estimate (JSON null)
        est, jitter, max_dt, n_gaps = None, None, None, 0
    segments = detect_static_segments(log)
    use = segments or None
    native = _noise(log, use, None)
    kf_rate = min(KF_RATE_HZ, float(log.rate_hz))
    decimated = _noise(log, use, kf_rate)
    return {
        "file": str(p) if p is not None else log.source,
        "format": _format_of(p),
        "channels": _channels(p),
        "samples": n,
        "kind": log.kind,
        "start_s": float(t[0] - dt_nom) if n else None,
        "end_s": float(t[-1]) if n else None,
        "duration_s": n * dt_nom,
        "rate": {"nominal_hz": float(log.rate_hz), "estimated_hz": est,
                 "relative_difference": None if est is None else est / float(log.rate_hz) - 1.0,
                 "interval_jitter_rel": jitter},
        "gaps": {"max_interval_s": max_dt,
                 "max_interval_periods": None if max_dt is None else max_dt / dt_nom,
                 "over_1_5_periods": n_gaps, "threshold_periods": GAP_FACTOR},
        "static_segments": [s.to_dict() for s in segments],
        "units": _units(log, segments),
        "white_noise": {"native": native, "at_10_hz": decimated},
        "metadata": _metadata(log),
    }


def _fmt3(v, spec=".4g") -> str:
    return " ".join(f"{x:{spec}}" for x in v)


def format_report(rep: dict) -> str:
    """The report as a human-readable table (what ``kfjax inspect`` prints)."""
    lines = [f"file        {rep['file']}  ({rep['format']})"]
    for ch in rep["channels"]:
        lines.append(f"channel     {ch['topic']}  schema {ch['schema']} ({ch['schema_encoding']})"
                     f"  encoding {ch['message_encoding']}  {ch['messages']} messages")
    r = rep["rate"]
    lines.append(f"samples     {rep['samples']} {rep['kind']} samples, {rep['start_s']:.6g} .. "
                 f"{rep['end_s']:.6g} s ({rep['duration_s']:.6g} s)")
    g = rep["gaps"]
    if r["estimated_hz"] is None:
        lines.append(f"rate        nominal {r['nominal_hz']:.8g} Hz (one sample: no estimate)")
    else:
        lines.append(f"rate        nominal {r['nominal_hz']:.8g} Hz, from the stamps "
                     f"{r['estimated_hz']:.8g} Hz ({r['relative_difference']:+.2e} relative), "
                     f"interval jitter {r['interval_jitter_rel']:.2e} of a period")
        lines.append(f"gaps        {g['over_1_5_periods']} over {g['threshold_periods']:g} "
                     f"periods; largest interval {g['max_interval_s']:.6g} s "
                     f"({g['max_interval_periods']:.3g} periods)")
    segs = rep["static_segments"]
    lines.append(f"static      {len(segs)} segment(s) found in the data")
    for k, s in enumerate(segs):
        head = ("heading n/a" if s["heading_deg"] is None else
                f"heading {s['heading_deg']:.3f} deg (1-sigma {s['heading_sigma_deg']:.2g})")
        lines.append(f"  [{k}] {s['start_s']:.6g} .. {s['end_s']:.6g} s ({s['duration_s']:.4g} s)"
                     f"  roll {s['roll_deg']:.3f}  pitch {s['pitch_deg']:.3f} deg  {head}")
        if s["heading_deg"] is None:
            lines.append(f"      heading {s['heading_note']}")
    lines.append(f"units       {rep['units']['verdict']}")
    for key, label in (("native", "native rate"), ("at_10_hz", "at 10 Hz")):
        wn = rep["white_noise"][key]
        if "arw_deg_per_sqrt_h" in wn:
            lines.append(f"noise       {label} ({wn['rate_hz']:.6g} Hz, {wn['n_samples']} samples):"
                         f" ARW {_fmt3(wn['arw_deg_per_sqrt_h'])} deg/sqrt(h); VRW "
                         f"{_fmt3(wn['vrw_ug_per_sqrt_hz'])} ug/sqrt(Hz)")
        else:
            lines.append(f"noise       {label}: n/a ({wn['note']})")
    md = rep["metadata"]
    lines.append(f"site        lat {md['latitude_deg']:.8g} deg, lon {md['longitude_deg']:.8g} "
                 f"deg, height {md['height_m']:.6g} m; body frame {md['body_frame']}")
    for s in md["segments"]:
        att = ", ".join(f"{k.replace('_deg', '')} {s[k]:g}" for k in
                        ("roll_deg", "pitch_deg", "heading_deg", "angle_deg") if k in s)
        axis = f", axis {s['axis']}" if "axis" in s else ""
        lines.append(f"segment     {s['name']} {s['kind']} {s['start_s']:.6g} .. "
                     f"{s['end_s']:.6g} s{': ' + att if att else ''}{axis}")
    if not md["segments"]:
        lines.append("segment     (none in the metadata)")
    tr = md["truth"]
    if tr is not None:
        lines.append(f"truth       gyro bias {_fmt3(tr['gyro_bias_deg_per_h'])} deg/h; accel bias "
                     f"{_fmt3(tr['accel_bias_ug'])} ug; initial roll/pitch/heading "
                     f"{_fmt3(tr['initial_roll_pitch_heading_deg'])} deg")
    if md["extra"]:
        lines.append(f"extra       {md['extra']}")
    return "\n".join(lines)
