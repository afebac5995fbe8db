"""Strapdown navigation: the mechanisation in ``lax.scan`` (``strapdown``), exact multi-sample
increments (``preintegrate``) and errors against a reference trajectory (``reference``).
Alignment and navigating a log from it use the Kalman filter, so they live in ``kfjax.filter``.

May import: ``kfjax.core``, ``kfjax.io``, ``kfjax.noise``.
"""
