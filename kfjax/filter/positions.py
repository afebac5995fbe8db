"""The static positions of calibration data: which stretches the calibration holds, the rotation
of each from the first (:func:`static_positions`), the positions found in a log whose metadata
name none (:func:`positions_from_data`) and how many distinct ones there are
(:func:`distinct_positions`).  Used by the calibration KF, the analytic method, the systematic
KF and the observability analysis alike.
"""

from __future__ import annotations

import warnings

import numpy as np

from kfjax.core.errors import ConfigError, DataError, KfjaxWarning
from kfjax.filter.cal_data import (
    _relative_rotation,
    _segment_dcm,
    check_rotation_against_gravity,
    check_rotation_count,
)
from kfjax.io.data import ImuLog

#: Fewest samples per static position the analytic method accepts.
MIN_POSITION_SAMPLES = 10


def as_log_list(logs) -> list:
    """``logs`` as a list (one :class:`ImuLog` or a sequence of them)."""
    return [logs] if isinstance(logs, ImuLog) else list(logs)


def positions_from_data(logs: list) -> list:
    """One log whose metadata names fewer than two static segments: its positions found in the
    data (:func:`kfjax.noise.static_detect.with_detected_segments`), with a warning saying what was
    found."""
    if len(logs) != 1:
        return logs
    from kfjax.noise.static_detect import with_detected_segments

    log, msg = with_detected_segments(logs[0])
    if msg:
        warnings.warn(msg, KfjaxWarning, stacklevel=3)
    return [log]


def static_positions(logs, rotations=None):
    """The static positions of the data: a list of ``(log, segment_or_None, C_b1bk)``.

    For one log: its static segments (at least two), the relative rotations from their nominal
    attitudes (or the rotation segments' axis/angle).  For several logs: the first static segment
    of each (or the whole log), linked by ``rotations`` or the segment attitudes.
    """
    logs = as_log_list(logs)
    out = []
    if len(logs) == 1:
        lg = logs[0]
        statics = [s for s in lg.segments if s.kind == "static"]
        if len(statics) < 2:
            raise DataError(
                f"{lg.source}: no second position: the log has {len(statics)} static segment(s) "
                "and the data show fewer than two static stretches (kfjax inspect lists what it "
                "finds); two-position calibration needs a log with two static positions (and the "
                "rotation between them) or a second static log"
            )
        C1 = _segment_dcm(statics[0])
        R = np.eye(3)
        prev = statics[0]
        for k, s in enumerate(statics):
            if k > 0:
                Ck = _segment_dcm(s)
                if C1 is not None and Ck is not None:
                    R = C1.T @ Ck
                else:
                    rots = [r for r in lg.segments if r.kind == "rotation"
                            and r.start_s >= prev.end_s - 1e-9 and r.end_s <= s.start_s + 1e-9]
                    if not rots or rots[0].axis is None or rots[0].angle_deg is None:
                        raise ConfigError(f"{lg.source}: no nominal rotation between segments "
                                          f"{prev.name!r} and {s.name!r}")
                    for r in rots:
                        R = R @ _relative_rotation(r.axis, r.angle_deg)
            out.append((lg, s, R.copy()))
            prev = s
        return out
    rotations = check_rotation_count(logs, rotations)
    R = np.eye(3)
    prev_C = None
    f_first = None
    for j, lg in enumerate(logs):
        statics = [s for s in lg.segments if s.kind == "static"]
        seg = statics[0] if statics else None
        C = _segment_dcm(seg)
        if j > 0:
            if rotations is not None:
                R = R @ _relative_rotation(*rotations[j - 1])
            elif prev_C is not None and C is not None:
                R = R @ (prev_C.T @ C)
            else:
                raise ConfigError(
                    f"{lg.source}: no nominal relative rotation from {logs[j - 1].source}; give "
                    "it, e.g. --rotation y,180 for 'x axis up, then x axis down'"
                )
        if rotations is not None:
            f_k = position_means(lg, seg)[1]
            if j == 0:
                f_first = f_k
            else:
                check_rotation_against_gravity(f_first, f_k, R, rotations[:j], logs[0].source,
                                               lg.source)
        out.append((lg, seg, R.copy()))
        prev_C = C
    return out


def position_means(lg: ImuLog, seg):
    """``(mean gyro rad/s, mean specific force m/s^2)`` (3,) each over ``seg`` of ``lg`` (the
    whole log when ``seg`` is None); :class:`DataError` below :data:`MIN_POSITION_SAMPLES`."""
    sl = lg if seg is None else lg.slice_time(seg.start_s, seg.end_s)
    if sl.n_samples < MIN_POSITION_SAMPLES:
        name = "log" if seg is None else f"segment {seg.name!r}"
        raise DataError(f"{lg.source}: {name} has {sl.n_samples} samples; a static position "
                        f"needs at least {MIN_POSITION_SAMPLES}")
    w, f = sl.rates()
    return np.asarray(w, np.float64).mean(0), np.asarray(f, np.float64).mean(0)


#: Static positions whose attitudes differ by less than this (deg) count as one position.
DISTINCT_POSITION_DEG = 5.0


def _angle_deg(R) -> float:
    return float(np.degrees(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0))))


def _unlinked_positions(log: ImuLog) -> list:
    """``(C_b1bk, up_k)`` of each static segment of one continuous log whose segments the metadata
    do not link (no full attitude, no rotation between them, as with poses placed by hand): the
    body rotation its gyro measured since the first segment, and the unit mean specific force
    (the body's up) of the segment."""
    from kfjax.noise.static_detect import integrated_rotation

    statics = [s for s in log.segments if s.kind == "static"]
    out, R = [], np.eye(3)
    for k, s in enumerate(statics):
        if k:
            R = R @ integrated_rotation(log, statics[k - 1].end_s, s.start_s)
        f = position_means(log, s)[1]
        out.append((R.copy(), f / max(np.linalg.norm(f), 1e-12)))
    return out


def distinct_positions(logs, rotations=None) -> int:
    """How many distinct static positions the calibration data hold (attitudes more than
    :data:`DISTINCT_POSITION_DEG` apart), from :func:`static_positions`.  For one continuous log
    whose segments it cannot link, two segments are distinct when the rotation its gyro measured
    between them or the angle between their measured up directions exceeds that (a log cut to
    its static rows holds no turn for the gyro, but gravity still shows each pose)."""
    logs = as_log_list(logs)
    try:
        positions = [(R, None) for _, _, R in static_positions(logs, rotations)]
    except (DataError, ConfigError):
        if len(logs) != 1 or sum(s.kind == "static" for s in logs[0].segments) < 2:
            return 1
        try:
            positions = _unlinked_positions(logs[0])
        except DataError:  # a segment too short for its mean
            return 1
    kept: list = []
    for R, up in positions:
        if all(_angle_deg(K.T @ R) > DISTINCT_POSITION_DEG
               or (up is not None and np.degrees(np.arccos(np.clip(up @ u, -1.0, 1.0)))
                   > DISTINCT_POSITION_DEG)
               for K, u in kept):
            kept.append((R, up))
    return len(kept)
