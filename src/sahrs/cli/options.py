"""The option-naming convention of every ``sahrs`` subcommand, and deprecated spellings.

The convention (docs/design.md, "Command-line options"):

* long options in lowercase kebab-case; a number that is not SI carries its unit as the
  last word, as in the project's names (``--duration-s``, ``--lat-deg``, ``--alt-m``,
  ``--tas-min-m-s``, ``--field-ned-nt``);
* a file argument's metavar names its kind and extension (``RECORD.csv``,
  ``ESTIMATES.csv``, ``CAL.json``, ``SETTINGS.json``, ``FIGURE.png``), a folder is ``DIR``,
  a number its unit (``S``, ``DEG``, ``M``) or ``N``; the input flight record is
  ``RECORD.csv`` wherever it appears (positional or ``--reference``);
* ``--quiet`` (no progress bars, no informational messages; results still printed) is the
  one switch for less output; ``--json`` is a flag (print JSON on stdout), a JSON file
  to write is ``--json-out FILE.json``; outputs are ``--out`` (``--record-out`` for a
  second one).

An older spelling stays accepted through :func:`add_deprecated`: it works as before,
prints one line ``sahrs: note: --old is deprecated; use --new`` on stderr, and is left out
of ``--help``. ``tests/cli/test_option_names.py`` walks every parser and checks all this.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_deprecated"]


class _DeprecatedOption(argparse.Action):
    """An old spelling of an option: stores into the new option's ``dest`` with a note."""

    def __init__(self, option_strings, dest, *, new: str, flag: bool = False, **kwargs):
        if flag:
            kwargs["nargs"] = 0
        kwargs["default"] = argparse.SUPPRESS  # the new option sets the default
        kwargs["help"] = argparse.SUPPRESS
        super().__init__(option_strings, dest, **kwargs)
        self.new = new
        self.flag = flag

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"sahrs: note: {option_string} is deprecated; use {self.new}", file=sys.stderr)
        setattr(namespace, self.dest, True if self.flag else values)


def add_deprecated(parser, old: str, new: str, *, dest: str, flag: bool = False, **kwargs) -> None:
    """Accept ``old`` as a deprecated spelling of ``new`` (same ``dest``).

    ``flag`` for a switch (``store_true``); otherwise ``kwargs`` (``type``, ``nargs``,
    ``metavar``) as for the new option, so the value is converted the same way.
    """
    parser.add_argument(old, dest=dest, action=_DeprecatedOption, new=new, flag=flag, **kwargs)


def deprecated_spellings(parser) -> dict[str, str]:
    """``{old: new}`` of a parser's deprecated options (for tests and documentation)."""
    return {s: a.new for a in parser._actions if isinstance(a, _DeprecatedOption) for s in a.option_strings}
