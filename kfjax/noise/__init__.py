"""What the data say about themselves: Allan deviation and noise-term fits (``allan``), static
stretches found in a log (``static_detect``) and the inspection report (``inspect``).

May import: ``kfjax.core``, ``kfjax.io``.
"""
