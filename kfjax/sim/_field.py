"""The paper's field tests as simulated drives (Wen et al. 2021, Section 4.2, Table 4).

Each scenario is a static lead-in then a drive built from a *speed schedule*: a list of target
speeds reached at a fixed acceleration (``ACCEL_M_PER_S2``), each held for ``lambda * weight``
seconds, with turns inside the holds and one stop of ``s`` seconds; ``lambda`` and ``s`` are
solved so that the drive has exactly the paper's duration and distance, and the top speed is the
paper's maximum speed (:func:`schedule_profile`).

=================  =========  ==========  ===========  =============
scenario           static     driving     distance     maximum speed
=================  =========  ==========  ===========  =============
``field-straight``    300 s       651 s    3560.52 m      14.72 m/s
``field-turns``       300 s       768 s    5870.08 m      16.65 m/s
``field-long``        900 s     28800 s    267.98 km      30.65 m/s
=================  =========  ==========  ===========  =============

``field-straight`` keeps its heading; ``field-turns`` has four 90 deg turns and one sharp
150 deg turn at walking pace; ``field-long`` repeats a city/highway block with turns of both signs.
``scale`` (0 < scale <= 1) shortens every duration and distance by that factor (speeds kept) for
quick runs.
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np

from kfjax.core.errors import ConfigError
from kfjax.sim._error_model import ImuErrorModel
from kfjax.sim._static import (
    _CAL_STREAM,
    _NAV_STREAM,
    PAPER_SITE,
    _scenario_streams,
    paper_error_model,
)
from kfjax.sim._trajectory import (
    MotionProfile,
    MotionSegment,
    imu_log_from_trajectory,
    trajectory_from_profile,
)

ACCEL_M_PER_S2 = 0.8

#: The paper's Table 4: (static s, driving s, distance m, maximum speed m/s).
PAPER_TABLE4 = {
    "field-straight": (300.0, 651.0, 3560.52, 14.72),
    "field-turns": (300.0, 768.0, 5870.08, 16.65),
    "field-long": (900.0, 8 * 3600.0, 267980.0, 30.65),
}
FIELD_SCENARIOS = tuple(PAPER_TABLE4)


@dataclasses.dataclass(frozen=True)
class Leg:
    """Reach ``speed_m_per_s`` (at the schedule's acceleration), hold it ``weight`` units; the
    turns ``(angle_deg, rate_deg_per_s)`` are driven in the middle of the hold."""

    speed_m_per_s: float
    weight: float = 1.0
    turns: tuple[tuple[float, float], ...] = ()


def _schedule_segments(legs, lam, stop_s, stop_after, accel, rate_hz):
    dt = 1.0 / rate_hz
    q = lambda x: max(0.0, round(x * rate_hz) * dt)  # noqa: E731  (whole samples)
    segs = []
    v = 0.0
    for i, leg in enumerate(legs):
        dv = leg.speed_m_per_s - v
        if dv:
            ta = abs(dv) / accel
            # a whole number of samples at slightly adjusted acceleration, exact target speed
            ta_q = max(dt, q(ta))
            segs.append(MotionSegment(ta_q, math.copysign(abs(dv) / ta_q, dv),
                                      max_speed_m_per_s=max(v, leg.speed_m_per_s),
                                      name="accelerate" if dv > 0 else "brake"))
            v = leg.speed_m_per_s
        hold = lam * leg.weight
        turn_t = sum(abs(a) / r for a, r in leg.turns)
        if leg.turns and hold < turn_t:
            raise ConfigError(f"field schedule: leg {i} holds {hold:.1f} s, shorter than its "
                              f"turns ({turn_t:.1f} s); give it more weight")
        pre = q(0.5 * (hold - turn_t))
        if pre:
            segs.append(MotionSegment(pre, 0.0, max_speed_m_per_s=v, name="cruise"))
        for a, r in leg.turns:
            segs.append(MotionSegment(q(abs(a) / r), 0.0, math.copysign(r, a),
                                      max_speed_m_per_s=v, name="turn"))
        post = q(hold - turn_t - pre)
        if post:
            segs.append(MotionSegment(post, 0.0, max_speed_m_per_s=v, name="cruise"))
        if i == stop_after and stop_s > 0 and v == 0:
            segs.append(MotionSegment(q(stop_s), 0.0, max_speed_m_per_s=0.0, name="stop"))
    return segs


def schedule_profile(legs, *, duration_s, distance_m, static_s, heading_deg=0.0,
                     accel_m_per_s2=ACCEL_M_PER_S2, rate_hz=100.0, site=PAPER_SITE,
                     stop_leg=None) -> MotionProfile:
    """A :class:`MotionProfile` of ``legs`` (:class:`Leg`) with the drive lasting ``duration_s``
    and covering ``distance_m``: the hold scale ``lambda`` is solved from the distance, the stop
    (at the leg ``stop_leg``, which must have speed 0; default: none, the remaining time is
    added to the holds) from the duration.  The last leg should have speed 0."""
    v_prev = 0.0
    t_tr = d_tr = 0.0
    for leg in legs:
        ta = abs(leg.speed_m_per_s - v_prev) / accel_m_per_s2
        t_tr += ta
        d_tr += 0.5 * (leg.speed_m_per_s + v_prev) * ta
        v_prev = leg.speed_m_per_s
    sw = sum(leg.weight for leg in legs)
    swv = sum(leg.weight * leg.speed_m_per_s for leg in legs)
    lam = (distance_m - d_tr) / swv
    stop_s = duration_s - t_tr - lam * sw
    if lam <= 0 or (stop_leg is not None and stop_s < 0):
        raise ConfigError(f"field schedule: {distance_m} m in {duration_s} s is not reachable "
                          f"with these legs (hold scale {lam:.2f} s, stop {stop_s:.1f} s)")
    segs = _schedule_segments(legs, lam, stop_s, stop_leg, accel_m_per_s2, rate_hz)
    # pad/trim the last segment so the drive lasts exactly duration_s (whole samples)
    total = sum(s.duration_s for s in segs)
    rest = round((duration_s - total) * rate_hz) / rate_hz
    if rest > 0:
        segs.append(MotionSegment(rest, 0.0, max_speed_m_per_s=0.0, name="stop"))
    elif rest < 0:  # sample rounding overshot: shorten the longest stop
        i = max((j for j, sg in enumerate(segs) if sg.name == "stop"),
                key=lambda j: segs[j].duration_s, default=None)
        if i is None or segs[i].duration_s + rest < 0:
            raise ConfigError(f"field schedule: the drive overshoots {duration_s} s by {-rest} s")
        segs[i] = dataclasses.replace(segs[i], duration_s=round((segs[i].duration_s + rest)
                                                                * rate_hz) / rate_hz)
    return MotionProfile(segments=tuple(segs), static_s=static_s, heading_deg=heading_deg,
                         latitude_deg=site[0], longitude_deg=site[1], height_m=site[2],
                         rate_hz=rate_hz)


def field_legs(name: str):
    """The speed schedule of a field scenario: (legs, stop_leg, heading_deg)."""
    vmax = PAPER_TABLE4[name][3]
    if name == "field-straight":
        legs = [Leg(6.0, 1.0), Leg(vmax, 2.0), Leg(4.0, 1.0), Leg(10.0, 2.0), Leg(0.0, 0.0),
                Leg(8.0, 1.5), Leg(0.0, 0.0)]
        return legs, 4, 35.0
    if name == "field-turns":
        legs = [Leg(8.0, 1.0, ((90.0, 9.0),)), Leg(vmax, 2.0), Leg(10.0, 1.0, ((-90.0, 9.0),)),
                Leg(4.0, 1.0, ((150.0, 25.0),)),  # the sharp turn
                Leg(12.0, 1.5, ((90.0, 7.0),)), Leg(0.0, 0.0), Leg(9.0, 1.0, ((-90.0, 9.0),)),
                Leg(0.0, 0.0)]
        return legs, 5, 80.0
    if name == "field-long":
        block = [Leg(12.0, 1.0, ((90.0, 6.0),)), Leg(vmax, 4.0, ((20.0, 0.5),)),
                 Leg(20.0, 2.0, ((-45.0, 2.0),)), Leg(8.0, 1.0, ((-90.0, 9.0),)),
                 Leg(0.0, 0.0)]
        legs = block * 24
        return legs, 4, 200.0
    raise ConfigError(f"unknown field scenario {name!r}; choose one of "
                      f"{', '.join(FIELD_SCENARIOS)}")


def field_profile(name: str, *, scale: float = 1.0, rate_hz: float = 100.0,
                  site=PAPER_SITE) -> MotionProfile:
    """The :class:`MotionProfile` of a field scenario (``scale`` shortens durations/distances)."""
    if name not in PAPER_TABLE4:
        raise ConfigError(f"unknown field scenario {name!r}; choose one of "
                          f"{', '.join(FIELD_SCENARIOS)}")
    if not (0.0 < float(scale) <= 1.0):
        raise ConfigError(f"scale: must be in (0, 1], got {scale!r}")
    static_s, drive_s, dist_m, _ = PAPER_TABLE4[name]
    legs, stop_leg, heading = field_legs(name)
    if name == "field-long" and scale < 1.0:  # fewer blocks rather than shorter ones
        nb = max(1, int(round(24 * scale)))
        legs = legs[: 5 * nb]
        scale_d = nb / 24
    else:
        scale_d = scale
    q = lambda x: round(x * rate_hz) / rate_hz  # noqa: E731
    return schedule_profile(legs, duration_s=q(drive_s * scale_d), distance_m=dist_m * scale_d,
                            static_s=q(static_s * (1.0 if scale >= 1
                                                   else max(scale, 60.0 / static_s))),
                            heading_deg=heading, rate_hz=rate_hz, site=site, stop_leg=stop_leg)


def simulate_field(name: str, *, errors: ImuErrorModel | None = None, seed: int = 0,
                   scale: float = 1.0, rate_hz: float = 100.0, sample_kind: str = "increment",
                   truth_rate_hz: float = 10.0, noise_stream: str = "navigation"):
    """A simulated field drive shaped like the paper's Table 4 (module docstring).

    **Arguments:** ``name`` (``field-straight``, ``field-turns``, ``field-long``); ``errors`` (an
    :class:`ImuErrorModel`; default :func:`paper_error_model` of ``seed``); ``seed`` (int >= 0:
    the noise draw); ``scale`` (shorten, speeds kept); ``rate_hz``; ``sample_kind``;
    ``truth_rate_hz`` (rate of the stored reference trajectory); ``noise_stream``:
    ``"navigation"`` (default; the stream of the paper scenario's navigation log) or
    ``"calibration"``.

    **Returns:** an :class:`~kfjax.ImuLog` whose truth carries the reference position and ENU
    velocity (``Truth.series_position_llh``, ``series_vel_enu_m_per_s``).
    """
    profile = field_profile(name, scale=scale, rate_hz=rate_hz)
    if errors is None:
        errors = paper_error_model(seed)
    stream = {"navigation": _NAV_STREAM, "calibration": _CAL_STREAM}[noise_stream]
    ss = _scenario_streams(seed)[stream]
    traj = trajectory_from_profile(profile)
    log = imu_log_from_trajectory(
        traj, errors, ss, sample_kind=sample_kind, truth_rate_hz=truth_rate_hz,
        extra={"scenario": name, "seed": int(seed), "scale": float(scale),
               "static_s": profile.static_s, "distance_m": traj.distance_m(),
               "max_speed_m_per_s": float(np.max(traj.speed_m_per_s))})
    return log
