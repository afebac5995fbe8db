"""The calibration Kalman filter and what is built on it: the 12-state filter (``kalman``), its
arrays from logs (``cal_data``), its noise from the data (``kf_noise``), the innovation consistency
verdict (``consistency``), coarse and fine alignment (``align``), navigating a log from its
alignment with a bias compensation (``navigation``), the static positions of calibration data
(``positions``), two-position (``two_position``) and multi-position (``multi_position``)
calibration, the systematic calibration of scale factors and misalignments (its models
``systematic_model``, the filter ``systematic``, the analysis ``observability``) and rotation
schemes designed through its covariance (``scheme_design``, which reads the schemes of
:mod:`kfjax.sim`).

May import: ``kfjax.core``, ``kfjax.io``, ``kfjax.sim``, ``kfjax.noise``, ``kfjax.nav``.
"""
