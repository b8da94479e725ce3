"""Entry point of the ``sahrs`` command.

Each subcommand lives in its own module ``sahrs.cli.<name>`` exposing
``register(subparsers)``, which adds its parser and sets ``func`` to a handler
``handler(args) -> int``. Handlers raise :class:`sahrs.errors.SahrsError` for user
errors; :func:`main` prints those as one line on stderr and returns exit status 2,
without a traceback.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from sahrs.errors import SahrsError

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
        try:
            module = importlib.import_module(f"sahrs.cli.{name}")
        except ModuleNotFoundError as exc:
            if exc.name == f"sahrs.cli.{name}":
                continue  # subcommand not built (yet)
            raise
        module.register(sub)
    return parser


def main(argv=None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except SahrsError as exc:
        print(f"sahrs: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("sahrs: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
