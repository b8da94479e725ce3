"""Reading an input file the user named, with one-line errors naming it.

Every file sahrs reads (CSV tables, JSON configurations, calibration files) is opened
through :func:`read_input` (or :func:`open_input` and :func:`read_into`, for a reader
that goes through a large file a piece at a time), so that a missing file, a folder
given for a file, or an unreadable one gives the same message everywhere::

    flight record f.csv: no such file
    sensor config cfg: is a folder, not a file
    calibration file cal.json: cannot read (Permission denied)
"""

from __future__ import annotations

from pathlib import Path

from sahrs.errors import InputError

__all__ = ["read_input", "open_input", "read_into"]


def _error(label: str, exc: OSError) -> InputError:
    if isinstance(exc, FileNotFoundError):
        return InputError(f"{label}: no such file")
    if isinstance(exc, IsADirectoryError):
        return InputError(f"{label}: is a folder, not a file")
    return InputError(f"{label}: cannot read ({exc.strerror or exc})")


def read_input(path, what: str) -> bytes:
    """The bytes of the file ``path``; ``what`` names it in messages (``"flight record"``).

    Raises
    ------
    sahrs.errors.InputError
        ``<what> <path>: no such file``, ``... is a folder, not a file`` or
        ``... cannot read (<reason>)``.
    """
    try:
        return Path(path).read_bytes()
    except OSError as exc:
        raise _error(f"{what} {Path(path)}", exc) from None


def open_input(path, what: str):
    """The file ``path`` opened for reading bytes (a file object, to be closed by the
    caller), for readers that go through a large file a piece at a time; errors as
    :func:`read_input`'s."""
    path = Path(path)
    try:
        return open(path, "rb")
    except OSError as exc:
        raise _error(f"{what} {path}", exc) from None


def read_into(fh, view, path, what: str) -> int:
    """Read from the file object ``fh`` into the writable buffer ``view``; the number of
    bytes read (0 at the file's end); errors as :func:`read_input`'s."""
    try:
        return fh.readinto(view)
    except OSError as exc:
        raise _error(f"{what} {Path(path)}", exc) from None
