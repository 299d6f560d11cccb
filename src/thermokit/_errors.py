"""The exception hierarchy. Every message says what went wrong *and* what to do next."""

from __future__ import annotations


class ThermokitError(Exception):
    """Base class of every error thermokit raises on purpose."""


class InvalidInputError(ThermokitError, ValueError):
    """An argument has the wrong shape, dtype, range or is not finite."""


class CalibrationError(ThermokitError):
    """A calibration could not be computed or would be unreliable."""


class PatternNotFoundError(CalibrationError):
    """A calibration board or marker was not found (or failed geometric validation)."""


class ThermokitIOError(ThermokitError, OSError):
    """A file is missing, unreadable, malformed or of an unsupported format."""
