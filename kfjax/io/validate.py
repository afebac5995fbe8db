"""The one validation every loaded or imported log goes through: :func:`validate_log`.

Every error is one line naming the source file, the channel (gyro/accel/time/metadata), the sample
index and time where it applies, what is wrong and the fix.  Metadata
problems raise :class:`FormatError`; problems in the samples raise :class:`DataError`.  All checks
are O(N) NumPy (about 0.1 s for 10^6 samples).

Numbering: "sample k" is the index into ``t_s``/``gyro``/``accel``, counted from 0
(``log.gyro[k]``).  For a log read from a text file (CSV, PSINS ``.imu``) the message also names
the file's line, counted from 1 as an editor shows it ("sample 41 (t=0.656 s, line 43 of the
file)"); the importers' own messages name lines and columns the same way, both from 1.

Checks, in order:

1. metadata: ``sample kind`` "rate"/"increment"; ``rate_hz`` finite and > 0; latitude present
   (finite) and within +-90 deg; longitude and height finite; body frame "RFU" (other frames are
   converted by the importers, explicitly); segments with finite ``start_s < end_s`` that overlap
   the data;
2. shapes ``t_s`` (N,), ``gyro`` and ``accel`` (N, 3), numeric; N > 0 (an empty log is an error);
3. NaN/Inf in time, gyro or accel (the first bad sample is named);
4. time: strictly increasing (the first sample where time goes backwards or repeats is named);
   the rate the stamps show (one over the mean interval, gaps left out) agrees with ``rate_hz``
   within ``RATE_TOLERANCE`` (1 %): else one line naming both rates, not a gap per sample; no gap
   over ``GAP_FACTOR`` (1.5) nominal periods; the mean sample interval agrees with
   ``1/rate_hz`` within ``RATE_TOLERANCE``;
5. units, on per-second values (increments are divided by the nominal period), summarised by
   MEDIANS so that rotations and pose changes (a minority of a calibration log) do not move them:

   * accelerometer: median sample |f| near 1 (0.8-1.25) -> "in g?"; near ``g^2`` -> m/s^2
     labelled g ("in m/s^2?"); near ``g * dt`` -> velocity increments labelled as rates; near
     ``g / dt`` -> specific force labelled as increments; otherwise anything outside
     [0.5 g, 2 g] -> wrong unit or scale;
   * gyro, against the one thing every gyro at rest reads: Earth rate (plus its bias).  Measured
     as M, the ``GYRO_STATIC_QUANTILE`` (0.2) quantile, not the median, so a scheme that turns
     most of its time passes, over ``UNIT_WINDOW_S`` (10 s, shorter for short logs) window means of
     |omega| (noise averaged out), and whether those means keep Earth rate's angle to the
     specific force (cos = sin L within 0.15, and in every pose of a multi-pose log).  The
     "stated unit" is the one the importer was given (``extra["csv_units"]``/``["npz_units"]``,
     else SI), the alternatives the other units of the sample kind (rad/s, deg/s, deg/h; rad,
     deg); an alternative is *likely* when it makes M plausible (``GYRO_MIN_EARTH_RATE`` x Earth
     rate to 0.1 rad/s), *Earth-like* when it makes M Earth rate within ``EARTH_RATE_MATCH``
     (1.6) and the direction matches.  Refused, naming the likely unit ("in deg/s? ... import
     with --gyro-unit deg/s"), Earth-like ones first:

     - the ``GYRO_STATIC_QUANTILE`` quantile of sample |omega| > ``GYRO_MAX_MEDIAN_RAD_PER_S``
       (0.1 rad/s): too large for a
       calibration log (deg/h labelled deg/s is x3600; deg/s labelled rad/s is x57.3);
     - M < ``GYRO_MIN_EARTH_RATE`` (0.05) x Earth rate: below any gyro at rest (deg/s labelled
       deg/h is /3600, rad/s labelled deg/s /57.3; a MEMS bias of 0.5 deg/s read as deg/h is
       0.036 x Earth rate).  Only a bias that cancels Earth rate to 5 % on every axis reads
       that low, so this is refused; a gyro that reads exactly 0 is refused too;
     - M not within 1.6 of Earth rate while an alternative is Earth-like (navigation-grade deg/s
       labelled rad/s: 57.3 x Earth rate pointing like it; a MEMS bias of that size does not
       keep Earth rate's angle to gravity across poses, so multi-pose MEMS logs pass);

     and M between 0.05 and ``GYRO_LOW_EARTH_RATE`` (0.25) x Earth rate with a likely
     alternative is a :class:`KfjaxWarning` naming it (a tactical gyro whose bias partly cancels
     Earth rate can read that, so it is not refused).  What cannot be told apart is accepted:
     a MEMS gyro's rad/s labelled deg/s reads its bias / 57.3, still a plausible bias;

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
The unit checks pass every shipped data set (the PSINS laser gyro reads 1.0 x Earth rate, the
imucal MEMS sessions 90 and 4300 x) and every simulated scenario (1.0 x) without a warning.
"""

from __future__ import annotations

import contextvars
import dataclasses
import math
import warnings
from collections.abc import Callable

import numpy as np

from kfjax.core.earth import OMEGA_IE_RAD_PER_S
from kfjax.core.errors import DataError, FormatError, KfjaxWarning
from kfjax.core.units import DEG, DEG_PER_H, DEG_PER_S, G0_M_PER_S2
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
#: A gyro at rest reads Earth rate plus its bias.  Below this fraction of Earth rate (median of
#: the window means) the reading is refused: only a bias that cancels Earth rate to 5 % on every
#: axis gives it, while a unit mislabel (deg/s as deg/h, rad/s as deg/s) gives it routinely.
GYRO_MIN_EARTH_RATE = 0.05
#: Between GYRO_MIN_EARTH_RATE and this fraction a unit mislabel is possible but not certain (a
#: tactical gyro's bias can partly cancel Earth rate): a warning names the likely unit.
GYRO_LOW_EARTH_RATE = 0.25
#: "Like Earth rate": within this factor of its size (and pointing like it against gravity).
EARTH_RATE_MATCH = 1.6
#: The gyro units of each sample kind, name -> factor to SI (as in
#: :data:`kfjax.io.importers.GYRO_UNITS`).
GYRO_UNIT_FACTORS = {"rate": {"rad/s": 1.0, "deg/s": DEG_PER_S, "deg/h": DEG_PER_H},
                     "increment": {"rad": 1.0, "deg": DEG}}

#: Maps a sample index (from 0) to the 1-based line of the text file it was read from (set by
#: :func:`validate_log`'s ``line_of`` for the messages).
_LINE_OF: contextvars.ContextVar[Callable[[int], int | None] | None] = contextvars.ContextVar(
    "kfjax_validate_line_of", default=None)


def _src(log: ImuLog) -> str:
    return log.source or "<memory>"


def _t(log: ImuLog, k: int, line: bool = True) -> str:
    """``"<t> s"`` of sample ``k``, with ``", line L of the file"`` for a text file's sample."""
    try:
        t = f"{float(log.t_s[k]):.6g} s"
    except (IndexError, TypeError, ValueError):
        t = "?"
    line_of = _LINE_OF.get() if line else None
    where = None
    if line_of is not None:
        try:
            where = line_of(k)
        except Exception:  # noqa: BLE001 - a message helper must never raise
            where = None
    return t if where is None else f"{t}, line {where} of the file"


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
                        f"{_t(log, j, line=False)}): sort or repair the time stamps "
                        "(out-of-order or concatenated logs?)")
    # the rate the stamps show, gaps left out (intervals below 1.5 x their median, as
    # kfjax.io.importers.rate_from_stamps): a stated rate that disagrees is named as such, not
    # as thousands of gaps
    typical = d < 1.5 * float(np.median(d))
    step = float(np.mean(d[typical])) if typical.any() else float(np.median(d))
    if abs(step / dt_nom - 1.0) > RATE_TOLERANCE:
        raise DataError(f"{src}: time: the mean sample interval {step:.6g} s ({1.0 / step:.6g} "
                        "Hz, gaps left out) disagrees with the stated rate "
                        f"{float(log.rate_hz):g} Hz: fix --rate-hz or the time unit")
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


#: The gyro unit checks read this quantile of the per-sample (and per-window) angular-rate norms
#: instead of the median: a log must be at rest a fifth of its time, the rest may rotate (a
#: turntable scheme with short dwells turns most of the time; its median rate, 9 deg/s, read as
#: a unit mistake).
GYRO_STATIC_QUANTILE = 0.2
#: How the messages name that quantile ("20th percentile").
_AT_REST = f"{100 * GYRO_STATIC_QUANTILE:.0f}th percentile"


def _check_units(log: ImuLog, omega: np.ndarray, f: np.ndarray) -> None:
    src = _src(log)
    dt = 1.0 / float(log.rate_hz)
    n = log.n_samples
    # The median of the per-sample norms: robust to rotations and pose changes (less than half
    # of a calibration log), used for the accelerometer.
    f_med = float(np.median(_row_norms(f)))
    # the gyro's: a low quantile, not the median, so that a turntable scheme that turns most of
    # its time still reads its static part (a mislabelled unit scales every sample alike)
    om_rest = float(np.quantile(_row_norms(omega), GYRO_STATIC_QUANTILE))
    g = G0_M_PER_S2
    kind_fix = "re-import with the other --kind (rate/increment)"

    # --- accelerometer
    plausible = 0.5 * g <= f_med <= 2.0 * g
    if not plausible:
        hints = []
        if 0.8 <= f_med <= 1.25:
            hints.append("in g? the data look like g, not m/s^2: import with --accel-unit g")
        if log.kind == "rate" and 0.8 * g * g <= f_med <= 1.25 * g * g:
            hints.append(f"in m/s^2? the data look like m/s^2 labelled g ({g:.4g} times too "
                         "large): import with --accel-unit m/s^2")
        if log.kind == "rate" and 0.5 * g * dt <= f_med <= 2.0 * g * dt:
            hints.append("the data look like velocity increments (m/s per sample) labelled as "
                         f"rates: {kind_fix}")
        if log.kind == "increment" and 0.5 * g / dt <= f_med <= 2.0 * g / dt:
            hints.append("the data look like specific force (m/s^2) labelled as increments: "
                         f"{kind_fix}")
        for k, unit in ((1e3, "ms"), (1e6, "us"), (1e9, "ns")):
            # increments over an interval k times too short read k times gravity
            if log.kind == "increment" and 0.5 * g * k <= f_med <= 2.0 * g * k:
                hints.append(f"the increments give {k:g} x gravity over the {dt:.3g} s sample "
                             f"interval ({1.0 / dt:.6g} Hz), which looks {k:g} times too short: "
                             f"time stamps in s labelled {unit}? (then --time-unit s) or a "
                             f"--rate-hz {k:g} times too high")
        if not hints:
            hints.append("wrong unit or scale factor (raw counts? mg?); check --accel-unit")
        raw = f" (median sample {f_med * dt:.6g} m/s)" if log.kind == "increment" else ""
        raise DataError(f"{src}: accel: median specific force {f_med:.6g} m/s^2{raw} is not "
                        f"near gravity ({g:.4g} m/s^2): " + "; or ".join(hints))

    # --- gyro: window means (noise averaged out), their median over the windows (rotations and
    # pose changes are a minority), and whether they point like Earth rate against gravity
    w = max(1, min(int(round(UNIT_WINDOW_S / dt)), n // 20))
    om_w = _window_means(omega, w)
    f_w = _window_means(f, w)
    om_norm = np.linalg.norm(om_w, axis=1)
    om_win_rest = float(np.quantile(om_norm, GYRO_STATIC_QUANTILE))
    ratio = om_win_rest / OMEGA_IE_RAD_PER_S
    like_earth = _points_like_earth_rate(log, om_w, om_norm, f_w)
    label, table = _gyro_label(log)
    means = f"{w * dt:.3g} s means"
    alternatives = _gyro_alternatives(om_win_rest, label, table, like_earth)
    if om_rest > GYRO_MAX_MEDIAN_RAD_PER_S:
        raise DataError(f"{src}: gyro: angular rate at rest ({_AT_REST}) {om_rest:.6g} rad/s "
                        f"({om_rest / DEG:.4g} deg/s) is implausible for a calibration log "
                        f"(stated unit {label}): "
                        + _unit_hint(alternatives, label, "wrong unit or scale factor (raw "
                                     "counts?): check --gyro-unit"))
    if ratio < GYRO_LOW_EARTH_RATE:
        what = (f"{src}: gyro: the angular rate at rest ({means}, {_AT_REST}) is "
                f"{om_win_rest:.3g} rad/s, "
                f"{ratio:.3g} x Earth rate (stated unit {label}), but a gyro at rest reads "
                "Earth rate plus its bias")
        if om_win_rest == 0.0:
            raise DataError(f"{what}, and this one reads exactly 0: is the gyro channel empty or "
                            "the wrong columns?")
        if ratio < GYRO_MIN_EARTH_RATE:
            raise DataError(f"{what}, never far less: " + _unit_hint(
                alternatives, label, "wrong unit or scale factor, or the bias (Earth rate) "
                "subtracted? kfjax needs the gyro's own output: check --gyro-unit"))
        if alternatives:
            warnings.warn(f"{what}, rarely less (only a bias that cancels it): "
                          + _unit_hint(alternatives, label, ""), KfjaxWarning, stacklevel=3)
        return
    # Navigation-grade deg/s labelled rad/s (57.3 x Earth rate): another unit reads like Earth
    # rate in size and direction (a MEMS bias of that size does not keep Earth rate's angle to
    # gravity across poses, see _points_like_earth_rate)
    earth = [a for a in alternatives if a[2]]
    if earth and abs(math.log(ratio)) > math.log(EARTH_RATE_MATCH):
        raise DataError(f"{src}: gyro: angular rate at rest {om_win_rest:.4g} rad/s ({means}, "
                        f"{_AT_REST}) is "
                        f"{ratio:.3g} x Earth rate (stated unit {label}) and points like Earth "
                        "rate: " + _unit_hint(earth, label, ""))


def _points_like_earth_rate(log: ImuLog, om_w: np.ndarray, om_norm: np.ndarray,
                            f_w: np.ndarray) -> bool:
    """Whether the gyro window means keep Earth rate's angle to gravity (cos = sin L within
    0.15, median over the windows) and, with poses more than 30 deg apart, keep it in every
    pose (a body-fixed MEMS bias of a similar size does not)."""
    f_norm = np.linalg.norm(f_w, axis=1)
    ok = (om_norm > 0) & (f_norm > 0)
    if not ok.any():
        return False
    cosang = np.sum(om_w[ok] * f_w[ok], axis=1) / (om_norm[ok] * f_norm[ok])
    c_med = float(np.median(cosang))
    up = f_w[ok] / f_norm[ok, None]
    multi_pose = float(np.min(up @ np.median(up, axis=0))) < math.cos(math.radians(30))
    body_fixed = multi_pose and float(np.std(cosang)) > 0.1
    return abs(c_med - math.sin(float(log.latitude_rad))) < 0.15 and not body_fixed


def _gyro_label(log: ImuLog) -> tuple[str, dict[str, float]]:
    """The gyro unit the log's numbers were stated in (the importer's record in ``extra``, else
    the SI unit) and the units of its sample kind."""
    table = GYRO_UNIT_FACTORS.get(log.kind, GYRO_UNIT_FACTORS["rate"])
    extra = log.extra if isinstance(log.extra, dict) else {}
    for key in ("csv_units", "npz_units"):
        units = extra.get(key)
        if isinstance(units, dict) and units.get("gyro") in table:
            return units["gyro"], table
    return next(iter(table)), table


def _gyro_alternatives(mag: float, label: str, table: dict[str, float],
                       like_earth: bool) -> list[tuple[str, float, bool]]:
    """The other units of ``table`` that make the static magnitude ``mag`` (rad/s, read as
    ``label``) plausible: ``(unit, x Earth rate, like Earth rate)``, the ones that read like
    Earth rate (size and direction) first, then by closeness to Earth rate."""
    out = []
    if not (math.isfinite(mag) and mag > 0):
        return out
    for unit, fac in table.items():
        if unit == label:
            continue
        r = mag * fac / table[label] / OMEGA_IE_RAD_PER_S
        earth = like_earth and abs(math.log(r)) <= math.log(EARTH_RATE_MATCH)
        plausible = (GYRO_MIN_EARTH_RATE <= r
                     and r * OMEGA_IE_RAD_PER_S <= GYRO_MAX_MEDIAN_RAD_PER_S)
        if earth or plausible:
            out.append((unit, r, earth))
    out.sort(key=lambda c: (not c[2], abs(math.log(c[1]))))
    return out


def _unit_hint(alternatives: list[tuple[str, float, bool]], label: str, fallback: str) -> str:
    """``"in deg/s? the numbers look like deg/s labelled deg/h (...): import with --gyro-unit
    deg/s"`` for the best alternative (others named after it), else ``fallback``."""
    if not alternatives:
        return fallback
    unit, r, earth = alternatives[0]
    then = f"{r:.3g} x Earth rate" + (", pointing like it" if earth else "")
    per_s = unit if "/" in unit else f"{unit}/s"  # increments: deg -> "in deg/s?"
    msg = (f"in {per_s}? the numbers look like {unit} labelled {label} (then {then}): import "
           f"with --gyro-unit {unit}")
    others = [u for u, _, _ in alternatives[1:]]
    if others:
        msg += f" (or {' or '.join(others)})"
    return msg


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


def validate_log(log: ImuLog, *, line_of: Callable[[int], int | None] | None = None) -> ImuLog:
    """Check ``log`` for the bad-input cases of the module docstring; return it (float64).

    Raises :class:`FormatError` (metadata, shapes) or :class:`DataError` (samples) with a
    one-line message naming the source, channel, sample index and time, the problem and the fix.
    The returned log is ``log`` itself, or a copy with the arrays converted to float64.
    ``line_of`` (the text importers give it) maps a sample index (from 0) to the line of the
    file it was read from (from 1); the messages then name that line too.  A gyro that reads
    somewhat below Earth rate (see :data:`GYRO_LOW_EARTH_RATE`) gives a :class:`KfjaxWarning`.
    """
    token = _LINE_OF.set(line_of)
    try:
        return _validate(log)
    finally:
        _LINE_OF.reset(token)


def _validate(log: ImuLog) -> ImuLog:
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
