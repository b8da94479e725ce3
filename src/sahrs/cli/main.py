"""Entry point of the ``sahrs`` command.

Each subcommand lives in its own module ``sahrs.cli.<name>`` exposing
``register(subparsers)``, which adds its parser and sets ``func`` to a handler
``handler(args) -> int``. Handlers raise :class:`sahrs.errors.SahrsError` for user
errors; :func:`main` prints those as one line on stderr and returns exit status 2,
without a traceback.

What the environment causes is one line too (:func:`environment_message`): a full
disk, a symlink loop, a file the system refuses, memory exhausted, an input nested too
deeply for the parser, a CSV the csv module cannot split: exit status 2. Any other
exception is a defect of sahrs: one line ``sahrs: internal error: ...`` and exit status
:data:`EXIT_INTERNAL`; ``SAHRS_DEBUG=1`` in the environment shows its traceback.
"""

from __future__ import annotations

import argparse
import errno
import importlib
import os
import signal
import sys

from sahrs.errors import SahrsError

EXIT_USER = 2
"""Exit status of a user or environment error (one line on stderr, nothing written)."""
EXIT_INTERNAL = 70
"""Exit status of an unexpected exception (a defect of sahrs; EX_SOFTWARE of sysexits.h)."""

# Order as shown by ``sahrs --help``.
SUBCOMMANDS = (
    "info",
    "igrf",
    "simulate",
    "run",
    "calibrate",
    "evaluate",
    "report",
    "compare",
    "campaign",
    "monitor",
    "replay",
    "import_data",
    "demo",
)


class _Parser(argparse.ArgumentParser):
    def error(self, message):  # one line, exit 2, as for every user error
        self.print_usage(sys.stderr)
        self.exit(2, f"sahrs: error: {message}\n")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="sahrs",
        description="Synthetic Attitude and Heading Reference System (after the Saab Gripen SAHRS).",
    )
    from sahrs import __version__

    parser.add_argument("--version", action="version", version=f"sahrs {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", parser_class=_Parser)
    for name in SUBCOMMANDS:
        importlib.import_module(f"sahrs.cli.{name}").register(sub)
    return parser


def _one_line(text) -> str:
    return " ".join(str(text).split())


def environment_message(exc: BaseException) -> str | None:
    """The one-line message for an error the environment or the input's shape caused, else None.

    >>> environment_message(OSError(errno.ENOSPC, "No space left on device", "out.csv"))
    'out.csv: no space left on device (free some space and run again)'
    >>> environment_message(ValueError("a bug")) is None
    True
    """
    import csv

    if isinstance(exc, OSError):
        where = f"{exc.filename}: " if exc.filename else ""
        if exc.errno == errno.ENOSPC:
            return f"{where}no space left on device (free some space and run again)"
        if exc.errno == errno.EDQUOT:
            return f"{where}disk quota exceeded"
        if exc.errno == errno.ELOOP:
            return f"{where}symlink loop (too many levels of symbolic links)"
        reason = exc.strerror or _one_line(exc) or type(exc).__name__
        return f"{where}{reason[:1].lower()}{reason[1:]}"
    if isinstance(exc, MemoryError):
        detail = _one_line(exc)
        return "out of memory" + (f" ({detail})" if detail else "") + ": the input is too large for this machine"
    if isinstance(exc, RecursionError):
        return "input nested too deeply to read (recursion limit reached)"
    if isinstance(exc, csv.Error):
        return f"malformed CSV ({_one_line(exc)})"
    if isinstance(exc, RuntimeError) and "symlink loop" in str(exc).lower():
        return f"{_one_line(exc)} (too many levels of symbolic links)"
    if isinstance(exc, UnicodeError):
        return f"text that is not valid UTF-8 ({_one_line(exc)})"
    return None


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USER
    from sahrs.cli import compile_notice

    previous = _terminate_as_exit()
    notice = compile_notice.install(args)
    finished = False
    try:
        status = int(args.func(args) or 0)
        finished = True
        return status
    except SahrsError as exc:
        print(f"sahrs: error: {_one_line(exc)}", file=sys.stderr)
        return EXIT_USER
    except KeyboardInterrupt:
        print("sahrs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1
    except Exception as exc:  # noqa: BLE001 - the last line of defence: one line, never a traceback
        if os.environ.get("SAHRS_DEBUG"):
            raise
        message = environment_message(exc)
        if message is not None:
            print(f"sahrs: error: {message}", file=sys.stderr)
            return EXIT_USER
        print(
            f"sahrs: internal error: {type(exc).__name__}: {_one_line(exc)[:300]} "
            "(a defect of sahrs: please report it; SAHRS_DEBUG=1 shows the traceback)",
            file=sys.stderr,
        )
        return EXIT_INTERNAL
    finally:
        compile_notice.remove(notice, summary=finished)
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)


def _terminate_as_exit():
    """SIGTERM (``kill``, a job scheduler's stop) ends the command as an exception does, so that
    no temporary output is left behind; returns the handler it replaced (None off the main thread)."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        return None

    def stop(signum, frame):
        raise SystemExit(128 + signum)

    return signal.signal(signal.SIGTERM, stop)


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
