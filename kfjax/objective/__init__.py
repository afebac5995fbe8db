"""The KF-based loss F (``loss``): the calibration pass, then the navigation pass compensated by
the calibrated biases, and the horizontal position RMSE (m); jit-compiled and differentiable.

May import: ``kfjax.core``, ``kfjax.io``, ``kfjax.nav``, ``kfjax.filter``.
"""
