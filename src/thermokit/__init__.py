"""thermokit — geometric thermal imaging.

Core layer: :mod:`thermokit.geometry`, :mod:`thermokit.camera`, :mod:`thermokit.thermal`,
:mod:`thermokit.io`. Every error raised on purpose derives from :class:`ThermokitError`.
"""

from importlib.metadata import PackageNotFoundError, version

from thermokit._errors import (
    CalibrationError,
    InvalidInputError,
    PatternNotFoundError,
    ThermokitError,
    ThermokitIOError,
)

try:
    __version__ = version("thermokit")
except PackageNotFoundError:  # pragma: no cover - running from a source tree
    __version__ = "0.0.0+unknown"

__all__ = [
    "CalibrationError",
    "InvalidInputError",
    "PatternNotFoundError",
    "ThermokitError",
    "ThermokitIOError",
    "__version__",
]
