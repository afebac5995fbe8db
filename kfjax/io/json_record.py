"""A JSON object embedded in a data file (an MCAP metadata record, a CSV comment line), read with a
size bound: :func:`json_object`.

Such text comes from files a user did not write by hand and may be damaged or hostile, so its
length is checked before it is parsed, and anything but a JSON object is refused with a
:class:`~kfjax.core.errors.FormatError` that names the record and says what to do.
"""

from __future__ import annotations

import json

from kfjax.core.errors import FormatError


def json_object(text: str, what: str, *, limit: int, fix: str, unit: str = "bytes",
                too_large_fix: str = "the file is corrupted or hostile") -> dict:
    """The JSON object in ``text``.

    ``what`` names the record in the messages (``"FILE: metadata record 'kfjax.dataset'"``);
    ``limit`` is the largest accepted ``len(text)``, counted in ``unit``; ``fix`` says what to do
    about invalid JSON or a value that is not an object, ``too_large_fix`` about text over the
    limit.  Raises :class:`FormatError` for each.
    """
    if len(text) > limit:
        raise FormatError(f"{what} is {len(text)} {unit} (limit {limit}); {too_large_fix}")
    try:
        obj = json.loads(text)
    except ValueError as exc:
        raise FormatError(f"{what} is not valid JSON ({exc}); {fix}") from None
    if not isinstance(obj, dict):
        raise FormatError(f"{what} is not a JSON object; {fix}")
    return obj
