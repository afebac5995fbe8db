"""Small rotation schemes for the systematic-calibration tests: :func:`kfjax.sim.simulate_scheme`
of a :class:`kfjax.sim.RotationScheme` with short dwells (the built-in schemes' dwells are the
literature's, minutes long), errors in the convention of :mod:`kfjax.core.sensor_errors`.

A scheme here is a list of turns ``(axis, angle_deg)`` about body axes; every turn is preceded and
the last followed by a dwell.
"""

from __future__ import annotations

from kfjax.sim import ImuErrorModel, RotationScheme, RotationStep, simulate_scheme

#: Two positions (a 180 deg turn about the vertical, the paper's scheme).
TWO_POSITION = [("z", 180.0)]
#: Six positions: each body axis up and down (z up, z down, x up, x down, y up, y down) by turns
#: about body axes (the hand-held/imu_tk layout, here by turns the gyros see).
SIX_POSITION = [("y", 180.0), ("y", 90.0), ("y", 180.0), ("z", 90.0), ("z", 180.0)]
#: A three-axis scheme: 90 and 180 deg turns about x, y and z from several attitudes.
THREE_AXIS = [("x", 90.0), ("x", 90.0), ("y", 90.0), ("y", 90.0), ("z", 90.0), ("x", 90.0),
              ("z", 180.0), ("y", 90.0), ("z", 90.0), ("x", 180.0)]

LATITUDE_DEG = 45.0


def simulate(turns, *, dwell_s=20.0, turn_s=6.0, rate_hz=20.0, seed=0, heading_deg=30.0,
             **errors):
    """An increment log of the scheme ``turns`` (20 s dwells, 6 s turns, 20 Hz, latitude 45 deg,
    heading 30 deg) with the :class:`kfjax.sim.ImuErrorModel` fields ``errors``."""
    scheme = RotationScheme(
        name="test", initial_attitude_deg=(0.0, 0.0, heading_deg), initial_dwell_s=dwell_s,
        steps=tuple(RotationStep(axis=a, angle_deg=ang, turn_s=turn_s, dwell_s=dwell_s)
                    for a, ang in turns))
    return simulate_scheme(scheme, errors=ImuErrorModel(**errors), seed=seed, rate_hz=rate_hz,
                           latitude_deg=LATITUDE_DEG, longitude_deg=0.0, height_m=0.0)
