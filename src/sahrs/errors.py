"""Exceptions that carry a user-facing, one-line message.

Everything a user can cause (bad file, wrong unit, value out of range) raises a
:class:`SahrsError` subclass; the CLI prints its message and exits non-zero with no
traceback. Programming errors stay ordinary exceptions.
"""

__all__ = ["SahrsError", "InputError", "OutOfRangeError", "CalibrationError"]


class SahrsError(Exception):
    """Base class of user-facing errors: ``str(err)`` is the message to show."""


class InputError(SahrsError, ValueError):
    """An input (file, column, argument) is missing, malformed or out of range."""


class OutOfRangeError(InputError):
    """A value lies outside the validity span of a model (e.g. IGRF dates)."""


class CalibrationError(SahrsError):
    """A calibration file or result is corrupt, implausible or refused."""
