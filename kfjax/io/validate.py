"""The one validation every loaded or imported log goes through: :func:`validate_log`.

Every error is one line naming the source file, the channel (gyro/accel/time/metadata), the sample
index and time where it applies, what is wrong and the fix.  Metadata
problems raise :class:`FormatError`; problems in the samples raise :class:`DataError`.  All checks
are O(N) NumPy (about 0.1 s for 10^6 samples).

Checks, in order:

1. metadata: ``sample kind`` "rate"/"increment"; ``rate_hz`` finite and > 0; latitude present
   (finite) and within +-90 deg; longitude and height finite; body frame "RFU" (other frames are
   converted by the importers, explicitly); segments with finite ``start_s < end_s`` that overlap
   the data;
2. shapes ``t_s`` (N,), ``gyro`` and ``accel`` (N, 3), numeric; N > 0 (an empty log is an error);
3. NaN/Inf in time, gyro or accel (the first bad sample is named);
4. time: strictly increasing (the first sample where time goes backwards or repeats is named);
   no gap over ``GAP_FACTOR`` (1.5) nominal periods; the mean sample interval agrees with
   ``1/rate_hz`` within ``RATE_TOLERANCE`` (1 %);
5. units, on per-second values (increments are divided by the nominal period), summarised by
   MEDIANS so that rotations and pose changes (a minority of a calibration log) do not move them:

   * accelerometer: median sample |f| near 1 (0.8-1.25) -> "in g?"; near ``g * dt`` -> velocity
     increments labelled as rates; near ``g / dt`` -> specific force labelled as increments;
     otherwise anything outside [0.5 g, 2 g] -> wrong unit or scale;
   * gyro: median sample |omega| > ``GYRO_MAX_MEDIAN_RAD_PER_S`` (0.1 rad/s) -> "in deg/s?";
     the median over ``UNIT_WINDOW_S`` (10 s, shorter for short logs) window means of |omega|
     (noise averaged out) within a factor 1.6 of 57.3 x Earth rate *and* its angle to the
     specific force matching that of Earth rate (cos = sin L within 0.15) -> deg/s data
     labelled rad/s (a
     navigation-grade gyro sees Earth rate; the direction test keeps MEMS biases of a similar
     size from tripping it);

6. saturation: on any axis a run of ``SATURATION_RUN`` (10) or more consecutive samples exactly at
   that axis' largest |value|, where that value is beyond what a calibration log holds (accel
   > 1.5 g, gyro > 0.5 rad/s): the sensor clipped.

7. segments (with the metadata, before the units): finite ``start_s < end_s``, kind "static" or
   "rotation", inside the data; a static segment must hold at least ``MIN_STATIC_SEGMENT_S``
   (1 s) and ``MIN_STATIC_SEGMENT_SAMPLES`` (10) samples, the least the alignment accepts
   (:data:`kfjax.filter.align.MIN_ALIGN_WINDOW_S`): "too short to align".

The time checks hold on real, jittery stamps: a gap is an interval over 1.5 nominal periods, and
the rate check compares the *mean* interval, so jitter of a few per cent of a period and
non-integer rates (64.05 Hz) pass.  The alignment code still checks the window it is given.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kfjax.core.earth import OMEGA_IE_RAD_PER_S
from kfjax.core.errors import DataError, FormatError
from kfjax.core.units import DEG, G0_M_PER_S2
from kfjax.io.data import ImuLog

GAP_FACTOR = 1.5
RATE_TOLERANCE = 0.01
UNIT_WINDOW_S = 10.0
GYRO_MAX_MEDIAN_RAD_PER_S = 0.1
SATURATION_RUN = 10
#: Shortest static segment (s, samples) accepted: what the alignment needs at least.
MIN_STATIC_SEGMENT_S = 1.0
MIN_STATIC_SEGMENT_SAMPLES = 10
SATURATION_MIN_ACCEL_M_PER_S2 = 1.5 * G0_M_PER_S2
SATURATION_MIN_GYRO_RAD_PER_S = 0.5
#: deg/s data read as rad/s are this many times too large.
RAD_PER_DEG = 1.0 / DEG


def _src(log: ImuLog) -> str:
    return log.source or "<memory>"


def _t(log: ImuLog, k: int) -> str:
    try:
        return f"{float(log.t_s[k]):.6g} s"
    except (IndexError, TypeError, ValueError):
        return "?"


def _check_metadata(log: ImuLog) -> None:
    src = _src(log)
    if log.kind not in ("rate", "increment"):
        raise FormatError(f"{src}: metadata sample kind is {log.kind!r}: it must be 'rate' "
                          "(rad/s, m/s^2) or 'increment' (rad, m/s); give --kind when importing")
    try:
        rate = float(log.rate_hz)
    except (TypeError, ValueError):
        rate = math.nan
    if not (math.isfinite(rate) and rate > 0):
        raise FormatError(f"{src}: metadata sample rate is missing or invalid ({log.rate_hz!r}): "
                          "give --rate-hz (or a time column) when importing")
    try:
        lat = float(log.latitude_rad)
    except (TypeError, ValueError):
        lat = math.nan
    if not math.isfinite(lat):
        raise FormatError(f"{src}: metadata latitude is missing ({log.latitude_rad!r}): the "
                          "Earth-rate and gravity models need it; give --latitude-deg")
    if abs(lat) > math.pi / 2:
        raise FormatError(f"{src}: metadata latitude {lat / DEG:.6g} deg is outside +-90 deg: "
                          "give the latitude in degrees (--latitude-deg), not radians or "
                          "swapped with longitude")
    for name in ("longitude_rad", "height_m"):
        try:
            v = float(getattr(log, name))
        except (TypeError, ValueError):
            v = math.nan
        if not math.isfinite(v):
            raise FormatError(f"{src}: metadata {name} is not a finite number "
                              f"({getattr(log, name)!r}): give --longitude-deg/--height-m")
    if log.body_frame != "RFU":
        raise FormatError(f"{src}: body frame {log.body_frame!r}: kfjax works in RFU "
                          "(x Right, y Forward, z Up); import with --body-frame "
                          f"{log.body_frame} so the importer converts it")


def _check_arrays(log: ImuLog) -> ImuLog:
    src = _src(log)
    arrs = {}
    for name in ("t_s", "gyro", "accel"):
        a = np.asarray(getattr(log, name))
        if a.dtype.kind not in "fiu":
            raise FormatError(f"{src}: {name} has dtype {a.dtype}, expected numbers (float64)")
        arrs[name] = a
    t, g, a = arrs["t_s"], arrs["gyro"], arrs["accel"]
    if t.ndim != 1 or g.ndim != 2 or g.shape[1:] != (3,) or a.shape != g.shape or (
            g.shape[0] != t.shape[0]):
        raise FormatError(f"{src}: array shapes disagree: t_s {t.shape}, gyro {g.shape}, accel "
                          f"{a.shape}; expected (N,), (N, 3), (N, 3) with the same N")
    if t.shape[0] == 0:
        raise DataError(f"{src}: the log has no samples (empty): record or select some data")
    if t.dtype != np.float64 or g.dtype != np.float64 or a.dtype != np.float64:
        log = dataclasses.replace(log, t_s=t.astype(np.float64), gyro=g.astype(np.float64),
                                  accel=a.astype(np.float64))
    return log


def _check_finite(log: ImuLog) -> None:
    src = _src(log)
    for name, arr in (("time", log.t_s), ("gyro", log.gyro), ("accel", log.accel)):
        bad = ~np.isfinite(arr)
        if bad.ndim == 2:
            bad = bad.any(axis=1)
        if bad.any():
            k = int(np.argmax(bad))
            n_bad = int(bad.sum())
            val = arr[k]
            what = "NaN" if np.isnan(val).any() else "Inf"
            raise DataError(f"{src}: {name} sample {k} (t={_t(log, k)}) is {what} ({n_bad} bad "
                            f"samples in all): remove or repair them (cut the log, interpolate) "
                            "before use")


def _check_time(log: ImuLog) -> None:
    src = _src(log)
    t = log.t_s
    dt_nom = 1.0 / float(log.rate_hz)
    if t.shape[0] < 2:
        return
    d = np.diff(t)
    nonpos = d <= 0
    if nonpos.any():
        j = int(np.argmax(nonpos))
        k = j + 1
        if d[j] == 0:
            raise DataError(f"{src}: time: duplicate time stamp at sample {k} (t={_t(log, k)}, "
                            f"same as sample {j}): drop duplicated samples before import")
        raise DataError(f"{src}: time goes backwards at sample {k} (t={_t(log, k)} after "
                        f"{_t(log, j)}): sort or repair the time stamps (out-of-order or "
                        "concatenated logs?)")
    gaps = d > GAP_FACTOR * dt_nom
    if gaps.any():
        j = int(np.argmax(gaps))
        k = j + 1
        raise DataError(f"{src}: time: gap of {d[j]:.6g} s ({d[j] / dt_nom:.3g} nominal periods "
                        f"at {float(log.rate_hz):g} Hz) before sample {k} (t={_t(log, k)}), "
                        f"{int(gaps.sum())} gaps in all: samples are missing; cut the log at "
                        "the gap or check --rate-hz")
    mean_dt = (t[-1] - t[0]) / (t.shape[0] - 1)
    if abs(mean_dt / dt_nom - 1.0) > RATE_TOLERANCE:
        raise DataError(f"{src}: time: the mean sample interval {mean_dt:.6g} s "
                        f"({1.0 / mean_dt:.6g} Hz) disagrees with the stated rate "
                        f"{float(log.rate_hz):g} Hz: fix --rate-hz or the time unit")


def _row_norms(x: np.ndarray) -> np.ndarray:
    """|x_k| of each row of an (N, 3) array (half the time of ``np.linalg.norm(x, axis=1)``)."""
    return np.sqrt(np.einsum("ij,ij->i", x, x))


def _window_means(x: np.ndarray, w: int) -> np.ndarray:
    n = (x.shape[0] // w) * w
    return x[:n].reshape(-1, w, x.shape[1]).mean(axis=1)


def _check_units(log: ImuLog, omega: np.ndarray, f: np.ndarray) -> None:
    src = _src(log)
    dt = 1.0 / float(log.rate_hz)
    n = log.n_samples
    # Medians of the per-sample norms: robust to rotations and pose changes (less than half of
    # a calibration log), used for the accelerometer and the gross gyro check.
    f_med = float(np.median(_row_norms(f)))
    om_med = float(np.median(_row_norms(omega)))
    g = G0_M_PER_S2
    lab_g = "rad" if log.kind == "increment" else "rad/s"
    kind_fix = "re-import with the other --kind (rate/increment)"

    # --- accelerometer
    plausible = 0.5 * g <= f_med <= 2.0 * g
    if not plausible:
        hints = []
        if 0.8 <= f_med <= 1.25:
            hints.append("in g? the data look like g, not m/s^2: import with --accel-unit g")
        if log.kind == "rate" and 0.5 * g * dt <= f_med <= 2.0 * g * dt:
            hints.append("the data look like velocity increments (m/s per sample) labelled as "
                         f"rates: {kind_fix}")
        if log.kind == "increment" and 0.5 * g / dt <= f_med <= 2.0 * g / dt:
            hints.append("the data look like specific force (m/s^2) labelled as increments: "
                         f"{kind_fix}")
        if not hints:
            hints.append("wrong unit or scale factor (raw counts? mg?); check --accel-unit")
        raw = f" (median sample {f_med * dt:.6g} m/s)" if log.kind == "increment" else ""
        raise DataError(f"{src}: accel: median specific force {f_med:.6g} m/s^2{raw} is not "
                        f"near gravity ({g:.4g} m/s^2): " + "; or ".join(hints))

    # --- gyro
    if om_med > GYRO_MAX_MEDIAN_RAD_PER_S:
        raise DataError(f"{src}: gyro: median angular rate {om_med:.6g} rad/s "
                        f"({om_med / DEG:.4g} deg/s) is implausible for a calibration log "
                        f"(stated unit {lab_g}): in deg/s? if the numbers are deg/s, import "
                        "with --gyro-unit deg/s (deg for increments)")
    # Navigation-grade deg/s-as-rad/s test on window means (noise averaged out), median over
    # the windows, plus the direction of Earth rate relative to gravity.
    w = max(1, min(int(round(UNIT_WINDOW_S / dt)), n // 20))
    om_w = _window_means(omega, w)
    f_w = _window_means(f, w)
    om_norm = np.linalg.norm(om_w, axis=1)
    f_norm = np.linalg.norm(f_w, axis=1)
    om_win_med = float(np.median(om_norm))
    ratio = om_win_med / OMEGA_IE_RAD_PER_S
    if RAD_PER_DEG / 1.6 <= ratio <= RAD_PER_DEG * 1.6:
        ok = (om_norm > 0) & (f_norm > 0)
        if ok.any():
            cosang = np.sum(om_w[ok] * f_w[ok], axis=1) / (om_norm[ok] * f_norm[ok])
            c_med = float(np.median(cosang))
            # Earth rate keeps its angle to gravity in every pose; a body-fixed (MEMS) bias of
            # the same size does not: with poses more than 30 deg apart, the angle must hold
            up = f_w[ok] / f_norm[ok, None]
            multi_pose = float(np.min(up @ np.median(up, axis=0))) < math.cos(math.radians(30))
            body_fixed = multi_pose and float(np.std(cosang)) > 0.1
            if abs(c_med - math.sin(float(log.latitude_rad))) < 0.15 and not body_fixed:
                raise DataError(f"{src}: gyro: median angular rate {om_win_med:.4g} rad/s "
                                f"({UNIT_WINDOW_S:g} s means) is {ratio:.3g} x Earth rate and "
                                "points like Earth rate: the data look like deg/s labelled "
                                "rad/s (in deg/s?): import with --gyro-unit deg/s (deg for "
                                "increments)")


def _longest_run_start(mask: np.ndarray, min_run: int) -> tuple[int, int] | None:
    if mask.sum() < min_run:
        return None
    m = np.concatenate(([False], mask, [False])).astype(np.int8)
    dm = np.diff(m)
    starts = np.flatnonzero(dm == 1)
    ends = np.flatnonzero(dm == -1)
    lengths = ends - starts
    long = lengths >= min_run
    if not long.any():
        return None
    i = int(np.argmax(long))
    return int(starts[i]), int(lengths[i])


def _check_saturation(log: ImuLog, omega: np.ndarray, f: np.ndarray) -> None:
    src = _src(log)
    for name, arr, floor, unit in (("accel", f, SATURATION_MIN_ACCEL_M_PER_S2, "m/s^2"),
                                   ("gyro", omega, SATURATION_MIN_GYRO_RAD_PER_S, "rad/s")):
        absv = np.abs(arr)
        peak = absv.max(axis=0)
        for ax in range(3):
            if peak[ax] <= floor:
                continue
            hit = _longest_run_start(absv[:, ax] == peak[ax], SATURATION_RUN)
            if hit is not None:
                k, length = hit
                raise DataError(f"{src}: {name} axis {'xyz'[ax]} is saturated: {length} "
                                f"consecutive samples at the channel maximum {peak[ax]:.6g} "
                                f"{unit} from sample {k} (t={_t(log, k)}): the sensor clipped; "
                                "cut that stretch out or use a sensor range that fits")


def validate_log(log: ImuLog) -> ImuLog:
    """Check ``log`` for the bad-input cases of the module docstring; return it (float64).

    Raises :class:`FormatError` (metadata, shapes) or :class:`DataError` (samples) with a
    one-line message naming the source, channel, sample index and time, the problem and the fix.
    The returned log is ``log`` itself, or a copy with the arrays converted to float64.
    """
    _check_metadata(log)
    log = _check_arrays(log)
    _check_finite(log)
    _check_time(log)
    _check_segments(log)
    with np.errstate(over="ignore", invalid="ignore"):  # absurd but finite values: no warnings
        omega, f = log.rates()  # per-second values, computed once
        _check_units(log, omega, f)
        _check_saturation(log, omega, f)
    return log


def _check_segments(log: ImuLog) -> None:
    src = _src(log)
    t0 = float(log.t_s[0]) - log.dt_s
    t1 = float(log.t_s[-1])
    for s in log.segments:
        try:
            a, b = float(s.start_s), float(s.end_s)
        except (TypeError, ValueError):
            a = b = math.nan
        if not (math.isfinite(a) and math.isfinite(b) and a < b):
            raise FormatError(f"{src}: segment {s.name!r}: start {s.start_s!r} s / end "
                              f"{s.end_s!r} s must be finite with start < end: fix the segment "
                              "metadata")
        if s.kind not in ("static", "rotation"):
            raise FormatError(f"{src}: segment {s.name!r} has kind {s.kind!r}, expected "
                              "'static' or 'rotation': fix the segment metadata")
        if b <= t0 or a >= t1:
            raise FormatError(f"{src}: segment {s.name!r} ({a:g}..{b:g} s) lies outside the data "
                              f"({t0:g}..{t1:g} s): fix the segment times (same clock as t_s)")
        if s.kind == "static":
            n_in = int(np.count_nonzero((log.t_s > a) & (log.t_s <= b)))
            if (b - a) < MIN_STATIC_SEGMENT_S * (1 - 1e-9) or n_in < MIN_STATIC_SEGMENT_SAMPLES:
                raise DataError(f"{src}: static segment {s.name!r} ({a:g}..{b:g} s) holds "
                                f"{n_in} samples over {b - a:.6g} s: too short to align (at "
                                f"least {MIN_STATIC_SEGMENT_S:g} s and "
                                f"{MIN_STATIC_SEGMENT_SAMPLES} samples); fix the segment times "
                                "or record a longer static position")
