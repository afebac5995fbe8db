"""kfjax: differentiable inertial-navigation calibration in JAX.

The pipeline runs in float64.  kfjax does not flip ``jax_enable_x64`` at import; public navigation
entry points raise :class:`PrecisionError` when handed float32.  The CLI enables x64 itself.
"""

from importlib.metadata import PackageNotFoundError, version

from . import _earth as earth
from . import _rotation as rotation
from . import _units as units
from ._data import ImuLog as ImuLog
from ._data import Segment as Segment
from ._data import Truth as Truth
from ._errors import ConfigError as ConfigError
from ._errors import DataError as DataError
from ._errors import FormatError as FormatError
from ._errors import KfjaxError as KfjaxError
from ._errors import NumericalError as NumericalError
from ._errors import PrecisionError as PrecisionError

try:
    __version__ = version("kfjax")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0"

__all__ = [
    "earth",
    "rotation",
    "units",
    "ImuLog",
    "Segment",
    "Truth",
    "KfjaxError",
    "DataError",
    "FormatError",
    "ConfigError",
    "NumericalError",
    "PrecisionError",
]
