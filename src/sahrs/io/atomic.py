"""Atomic file output: write to a temporary file beside the target, then rename.

Every file sahrs writes goes through :func:`atomic_write`, so that an error half-way
(bad row, interrupted run) never leaves a partial output behind and an existing file
is replaced only by a complete new one. Multi-file outputs (reports) go through
:func:`atomic_dir`, which replaces an existing folder only when sahrs wrote it (it
holds the marker file :data:`MARKER`), never a user's folder or a file.

:func:`check_output` and :func:`check_output_dir` make the same checks up front, so a
command refuses an impossible output path (missing or unwritable folder, a folder
where a file is wanted, the path of one of its own inputs) before it does any work.

A temporary file is named ``.<target>.<pid>.<random>.tmp``: a process killed half-way
(SIGKILL, power loss) leaves it behind, and the next :func:`atomic_write` of the same
target removes every such file whose process no longer runs (:func:`remove_stale_temps`).
:func:`locked` serializes read-modify-write sequences on one folder (``fcntl.flock``),
e.g. the calibration store, which keeps the file it replaces.
"""

from __future__ import annotations

import contextlib
import os
import re
import signal
import tempfile
import time
from pathlib import Path

__all__ = ["atomic_write", "atomic_dir", "check_output", "check_output_dir", "MARKER", "locked",
           "remove_stale_temps", "STALE_AFTER_S"]

STALE_AFTER_S = 86_400.0
"""A temporary file older than this is removed even if its process id is in use (ids are reused)."""

MARKER = ".sahrs-output"
"""File that :func:`atomic_dir` puts in every folder it writes (so it may replace it later)."""


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def _error(message: str):
    from sahrs.errors import InputError

    return InputError(message)


def _parent(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def _check_folder(directory: Path) -> None:
    if not directory.exists():
        raise _error(f"output folder does not exist: {directory}")
    if not directory.is_dir():
        raise _error(f"output folder {directory} is not a folder")
    if not os.access(directory, os.W_OK | os.X_OK):
        raise _error(f"cannot write in the output folder {directory} (permission denied)")


def _probe_folder(directory: Path) -> None:
    """Create and remove a temporary file: the only sure test (read-only mounts, /proc, root)."""
    try:
        fd, tmp = tempfile.mkstemp(prefix=".sahrs-probe.", suffix=".tmp", dir=directory)
    except OSError as exc:
        raise _error(f"cannot write in the output folder {directory} ({exc.strerror})") from None
    os.close(fd)
    os.unlink(tmp)


def _same_file(a: Path, b: Path) -> bool:
    try:
        return a.resolve() == b.resolve() or (a.exists() and b.exists() and os.path.samefile(a, b))
    except (OSError, RuntimeError):  # RuntimeError: a symlink loop (pathlib before Python 3.13)
        return False


def _check_file_name(path, option: str) -> Path:
    """``path`` as a Path, refusing a name that ends in a separator (``out/`` is a folder)."""
    text = os.fspath(path)
    if isinstance(text, str) and (text.endswith(os.sep) or (os.altsep and text.endswith(os.altsep))):
        raise _error(f"{option} {text} ends in {os.sep!r}, which names a folder; give a file name")
    return Path(path)


def _pid_alive(pid: int) -> bool:
    if pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # another user's live process
        return True
    return True


def remove_stale_temps(path) -> list[Path]:
    """Remove the temporary files that killed writers of ``path`` left (``.<name>.<pid>.*.tmp``).

    A file is stale when its process id no longer runs, or it is older than
    :data:`STALE_AFTER_S`. Returns the files removed; errors (a file removed by another
    process meanwhile, a folder not listable) are ignored: cleaning is best effort.
    """
    path = Path(path)
    directory = _parent(path)
    pattern = re.compile(r"\." + re.escape(path.name) + r"\.(\d+)\.[^/]*\.(tmp|old)$")
    removed = []
    try:
        entries = list(os.scandir(directory))
    except OSError:
        return removed
    now = time.time()
    for entry in entries:
        m = pattern.match(entry.name)
        if not m:
            continue
        try:
            old = now - entry.stat(follow_symlinks=False).st_mtime > STALE_AFTER_S
            if _pid_alive(int(m.group(1))) and not old:
                continue
            if entry.is_dir(follow_symlinks=False):
                import shutil

                shutil.rmtree(entry.path, ignore_errors=True)
            else:
                os.unlink(entry.path)
            removed.append(Path(entry.path))
        except OSError:
            continue
    return removed


@contextlib.contextmanager
def locked(path):
    """Hold an exclusive lock for writing ``path`` (``fcntl.flock`` on its folder).

    Writers that take it (the calibration store) run one after the other: a second one
    waits until the first has finished. The lock needs no lock file (nothing is left
    behind) and is released when the process ends, also when it is killed.
    """
    import fcntl

    directory = _parent(Path(path))
    _check_folder(directory)
    fd = os.open(directory, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        yield
    finally:
        os.close(fd)  # closing releases the lock


def check_output(path, *, inputs=(), option: str = "--out") -> Path:
    """Check that ``path`` can be written as a file, before any work is done.

    Parameters
    ----------
    path : str or Path
        The output file.
    inputs : iterable of str or Path or None
        Files the command reads; the output must not be one of them (writing it
        would destroy the input).
    option : str
        The option that named the path, for the message.

    Returns
    -------
    Path

    Raises
    ------
    sahrs.errors.InputError
        The folder does not exist or is not writable, ``path`` is a folder, or it is
        one of ``inputs``.
    """
    path = _check_file_name(path, option)
    _check_folder(_parent(path))
    if path.is_dir():
        raise _error(f"{option} {path} is a folder; give a file name")
    _probe_folder(_parent(path))
    for src in inputs:
        if src is not None and _same_file(path, Path(src)):
            raise _error(f"{option} {path} is also an input of this command; writing it would destroy it")
    return path


def _is_sahrs_dir(path: Path) -> bool:
    return (path / MARKER).is_file() or not any(path.iterdir())


def check_output_dir(path, *, inputs=(), option: str = "--out") -> Path:
    """Check that :func:`atomic_dir` may write the folder ``path`` (see :func:`check_output`).

    An existing ``path`` must be a folder that sahrs wrote (or an empty one): sahrs
    never replaces a file or a folder of the user's with its output.
    """
    path = Path(path)
    _check_folder(_parent(path))
    _probe_folder(_parent(path))
    if path.exists() and not path.is_dir():
        raise _error(f"{option} {path} is an existing file, not a folder; give a folder name")
    if path.is_dir() and not _is_sahrs_dir(path):
        raise _error(
            f"{option} {path} is an existing folder that sahrs did not write (no {MARKER} in it); "
            "give a new folder name or remove it"
        )
    for src in inputs:
        if src is None:
            continue
        src = Path(src)
        try:
            inside = src.resolve().is_relative_to(path.resolve())
        except OSError:
            inside = False
        if inside:
            raise _error(f"{option} {path} contains {src}, an input of this command; give another folder")
    return path


@contextlib.contextmanager
def _signals_held():
    """SIGTERM and SIGINT held back (delivered when the block ends) while a temporary file
    is created and its name stored: a signal in between would leave a file nobody removes."""
    held = {signal.SIGTERM, signal.SIGINT}
    try:
        previous = signal.pthread_sigmask(signal.SIG_BLOCK, held)
    except (AttributeError, OSError, ValueError):  # no POSIX signal masks on this platform
        yield
        return
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


@contextlib.contextmanager
def atomic_write(path, mode: str = "w", encoding: str | None = "utf-8", newline: str | None = None):
    """Context manager yielding a file object; on success it replaces ``path``.

    On any exception the temporary file is removed and ``path`` is left untouched.

    Raises
    ------
    sahrs.errors.InputError
        The folder does not exist or cannot be written, or ``path`` is a folder.
    """
    path = _check_file_name(path, "output")
    directory = _parent(path)
    _check_folder(directory)
    if path.is_dir():
        raise _error(f"output {path} is a folder; give a file name")
    remove_stale_temps(path)
    tmp = None
    try:
        with _signals_held():  # SIGTERM / Ctrl-C only once the name is known, so that it is removed
            try:
                fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=directory)
            except OSError as exc:
                raise _error(f"cannot write in the output folder {directory} ({exc.strerror})") from None
        kwargs = {} if "b" in mode else {"encoding": encoding, "newline": newline}
        with os.fdopen(fd, mode, **kwargs) as fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.chmod(tmp, 0o666 & ~_umask())  # mkstemp makes 0600; give the usual mode
        os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            with contextlib.suppress(FileNotFoundError):
                os.unlink(tmp)
        raise


@contextlib.contextmanager
def atomic_dir(path):
    """Context manager yielding a temporary folder that replaces ``path`` on success.

    Used for multi-file outputs (reports): the folder appears whole or not at all.
    An existing ``path`` is replaced only after the new one is complete, and only if
    sahrs wrote it (it holds :data:`MARKER`) or it is empty; a file or any other
    folder at ``path`` is an :class:`sahrs.errors.InputError` (nothing is written).
    """
    import shutil

    path = check_output_dir(path)
    parent = _parent(path)
    remove_stale_temps(path)
    tmp = None
    try:
        with _signals_held():  # SIGTERM / Ctrl-C only once the name is known, so that it is removed
            try:
                tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".tmp", dir=parent))
            except OSError as exc:
                raise _error(f"cannot write in the output folder {parent} ({exc.strerror})") from None
        yield tmp
        (tmp / MARKER).write_text("written by sahrs; sahrs may replace this folder with a new output\n",
                                  encoding="utf-8")
        os.chmod(tmp, 0o777 & ~_umask())
        if path.exists():
            check_output_dir(path)  # still ours (nothing else appeared there meanwhile)
            old = Path(tempfile.mkdtemp(prefix=f".{path.name}.{os.getpid()}.", suffix=".old", dir=parent))
            old.rmdir()
            os.replace(path, old)
            os.replace(tmp, path)
            shutil.rmtree(old, ignore_errors=True)
        else:
            os.replace(tmp, path)
    except BaseException:
        if tmp is not None:
            shutil.rmtree(tmp, ignore_errors=True)
        raise
