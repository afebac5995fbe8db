"""Peers of kfjax for ``benchmarks/run.py``: what a user would write or use instead.

- :mod:`numpy_f`: the KF-based loss F as a plain NumPy per-sample loop (the same pipeline);
- :mod:`pyins_nav`: python-ins (pyins) strapdown navigation (end to end and its numba kernel);
- :mod:`kf_peers`: the 12-state time-varying linear KF in filterpy's loop and in dynamax.

Every peer is optional: a missing package makes its function return ``None`` with a note.
"""
