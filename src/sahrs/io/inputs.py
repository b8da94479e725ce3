"""Reading an input file the user named, with one-line errors naming it.

Every file sahrs reads (CSV tables, JSON configurations, calibration files) is opened
through :func:`read_input`, so that a missing file, a folder given for a file, or an
unreadable one gives the same message everywhere::

    flight record f.csv: no such file
    sensor config cfg: is a folder, not a file
    calibration file cal.json: cannot read (Permission denied)
"""

from __future__ import annotations

from pathlib import Path

from sahrs.errors import InputError

__all__ = ["read_input"]


def read_input(path, what: str) -> bytes:
    """The bytes of the file ``path``; ``what`` names it in messages (``"flight record"``).

    Raises
    ------
    sahrs.errors.InputError
        ``<what> <path>: no such file``, ``... is a folder, not a file`` or
        ``... cannot read (<reason>)``.
    """
    label = f"{what} {Path(path)}"
    try:
        return Path(path).read_bytes()
    except FileNotFoundError:
        raise InputError(f"{label}: no such file") from None
    except IsADirectoryError:
        raise InputError(f"{label}: is a folder, not a file") from None
    except OSError as exc:
        raise InputError(f"{label}: cannot read ({exc.strerror or exc})") from None
