"""thermokit — geometric thermal imaging.

Four layers, imports only going down (``docs/architecture.md``): core (:mod:`thermokit.geometry`,
:mod:`thermokit.camera`, :mod:`thermokit.thermal`, :mod:`thermokit.io`, :mod:`thermokit.boards`,
:mod:`thermokit.vehicle`, :mod:`thermokit.sim`), capabilities (``calib``, ``pano``, ``detect``,
``track``, ``localize``, ``sources``, ``rules``), apps (``apps.panotherm``) and interfaces
(``cli``, ``viz``). Importing this package loads none of them: only the errors. Every error
raised on purpose derives from :class:`ThermokitError`.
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
