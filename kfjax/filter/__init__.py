"""The calibration Kalman filter and what is built on it: the 12-state filter (``kalman``), its
arrays from logs (``cal_data``), its noise from the data (``kf_noise``), the innovation consistency
verdict (``consistency``), coarse and fine alignment (``align``), navigating a log from its
alignment with a bias compensation (``navigation``), two-position (``two_position``) and
multi-position (``multi_position``) calibration.

May import: ``kfjax.core``, ``kfjax.io``, ``kfjax.noise``, ``kfjax.nav``.
"""
