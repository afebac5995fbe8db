"""Unit conversions between human units and the SI units used inside kfjax.

Every converter is a named constant: multiply a value in the human unit by the constant to get SI,
divide to get back.  Inside kfjax all quantities are SI (rad, rad/s, m/s^2, m, s).

``G0_M_PER_S2`` is the g that defines micro-g: PSINS' ``glv.g0 = 9.7803267715`` m/s^2 (WGS-84 normal
gravity at the equator, rounded as PSINS does).  It is *not* local gravity.
"""

from __future__ import annotations

import math

#: Standard gravity used for micro-g and g conversions (PSINS glv.g0), m/s^2.
G0_M_PER_S2 = 9.7803267715

#: Degrees to radians.
DEG = math.pi / 180.0
#: Arc-seconds to radians.
ARCSEC = DEG / 3600.0
#: One hour in seconds.
HOUR_S = 3600.0

#: deg/h -> rad/s (gyro bias, bias instability).
DEG_PER_H = DEG / HOUR_S
#: deg/s -> rad/s.
DEG_PER_S = DEG
#: micro-g -> m/s^2 (accelerometer bias, bias instability).
UG = 1e-6 * G0_M_PER_S2
#: milli-g -> m/s^2.
MG = 1e-3 * G0_M_PER_S2
#: deg/sqrt(h) -> rad/sqrt(s) (angle random walk).  1 deg/sqrt(h) = (pi/180)/60 rad/sqrt(s).
DEG_PER_SQRT_H = DEG / math.sqrt(HOUR_S)
#: micro-g/sqrt(Hz) -> m/s^2/sqrt(Hz) = m/s/sqrt(s) (velocity random walk).
UG_PER_SQRT_HZ = UG
#: m/s/sqrt(h) -> m/s/sqrt(s) (velocity random walk, the other common unit).
M_PER_S_PER_SQRT_H = 1.0 / math.sqrt(HOUR_S)
#: deg/h/sqrt(h) -> rad/s/sqrt(s) (gyro rate random walk).
DEG_PER_H_PER_SQRT_H = DEG_PER_H / math.sqrt(HOUR_S)
#: micro-g*sqrt(Hz) -> m/s^2/sqrt(s)  (accelerometer rate random walk: micro-g per sqrt(s)).
UG_PER_SQRT_S = UG

#: Allan variance of flicker (bias-instability) noise over B^2, ``2 ln 2 / pi`` (IEEE 952).
FLICKER_AVAR_COEFF = 2.0 * math.log(2.0) / math.pi
#: The Allan-deviation floor of flicker bias instability B: ``sigma_min = 0.6643 B``.
FLICKER_FLOOR = math.sqrt(FLICKER_AVAR_COEFF)
