"""The kfjax exception family.

Every error a user can cause derives from :class:`KfjaxError`.  Messages are one line and name the
file, channel, sample index or time, what is wrong and the fix.  The CLI prints ``kfjax: <message>``
and exits with status 2 (a traceback only with ``--debug``).
"""

from __future__ import annotations


class KfjaxError(Exception):
    """Base class of every error kfjax raises on bad input or a numerical fault."""


class DataError(KfjaxError, ValueError):
    """The samples themselves are wrong: NaN/Inf, time going backwards, gaps, wrong units, ..."""


class FormatError(KfjaxError, ValueError):
    """A file is not what it claims to be: foreign, truncated, corrupted, missing metadata."""


class ConfigError(KfjaxError, ValueError):
    """An option or parameter is invalid (unknown scenario, bad KEY=VALUE, wrong shape)."""


class NumericalError(KfjaxError, FloatingPointError):
    """A filter, loss or gradient went non-finite; the message says where."""


class PrecisionError(KfjaxError, TypeError):
    """A float32 navigation result would be returned; enable float64 (jax_enable_x64)."""


class KfjaxWarning(UserWarning):
    """A result that stands but should not be trusted blindly (an inconsistent filter, data
    recovered from a damaged file, an estimate not applied).  The CLI prints it as one line
    ``kfjax: warning: <message>``."""
