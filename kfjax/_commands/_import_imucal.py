"""``kfjax import imucal``: a stub, to be replaced by the imucal importer's own module.

:func:`register` is called by :mod:`kfjax._commands.import_` with the ``import`` format
sub-parsers object; the real module adds the ``imucal`` parser there.
"""

from __future__ import annotations


def register(sub) -> None:
    """Stub: adds nothing (the imucal importer replaces this module)."""
    return None
