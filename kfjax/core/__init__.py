"""The foundations every other subpackage uses: the exception family (``errors``), unit converters
(``units``), rotations and the Euler convention (``rotation``), the WGS-84 Earth model (``earth``),
checkpointed scans and the compiler options of the scan programs (``scan``), the persistent compile
cache (``compile_cache``) and the plotting helpers (``plotting``).

May import: nothing of kfjax outside ``kfjax.core``.
"""
