"""One naming convention for the options of every subcommand (docs/design.md, "Command-line
options"; sahrs.cli.options), checked on the real parsers, and the old spellings kept."""

from __future__ import annotations

import argparse
import re

import pytest

from sahrs.cli.main import build_parser, main
from sahrs.cli.options import deprecated_spellings

LONG = re.compile(r"^--[a-z0-9]+(-[a-z0-9]+)*$")
# a number's unit ("S", "DEG", "M", "M/S"), a count "N", a word ("DIR", "LIST", ...), or a file "KIND.ext"
METAVAR = re.compile(r"^([A-Z][A-Z0-9_]*(/[A-Z]+)?|[A-Z][A-Z0-9_-]*\.(csv|json|png)|YYYY-MM-DD)$")
UNIT_SUFFIXES = ("-s", "-deg", "-m", "-m-s", "-nt", "-g", "-hz")
FLOAT_WITHOUT_UNIT = {"--year"}  # a decimal year: the unit is the name
SAME_EVERYWHERE = {"--calibration": "CAL.json", "--date": "YYYY-MM-DD", "--estimates": "ESTIMATES.csv",
                   "--settings": "SETTINGS.json", "--faults": "FAULTS.json", "--reference": "RECORD.csv",
                   "--skip-s": "S", "--vertical-deg": "DEG", "--seed": "N", "--duration-s": "S"}
OLD = {"--no-progress": "--quiet", "--duration": "--duration-s", "--skip": "--skip-s", "--max-pitch-deg": "--vertical-deg",
       "--field-ned": "--field-ned-nt"}


def subparsers():
    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def visible(p):
    old = deprecated_spellings(p)
    for a in p._actions:
        if isinstance(a, argparse._HelpAction) or set(a.option_strings) & set(old):
            continue
        yield a


def test_every_subcommand_is_walked():
    assert {"run", "simulate", "evaluate", "report", "compare", "campaign", "monitor", "demo", "calibrate",
            "igrf", "replay", "info"} <= set(subparsers())


@pytest.mark.parametrize("name", sorted(subparsers()))
def test_options_follow_the_convention(name):
    p = subparsers()[name]
    for a in visible(p):
        for opt in a.option_strings:
            assert LONG.match(opt), f"sahrs {name} {opt}: long options are lowercase kebab-case"
            assert opt not in OLD, f"sahrs {name} {opt}: old spelling, use {OLD[opt]}"
        takes_value = a.nargs != 0 and not isinstance(a, (argparse._StoreTrueAction, argparse._VersionAction))
        if takes_value and a.choices is None:
            assert a.metavar is not None, f"sahrs {name} {a.option_strings or a.dest}: no explicit metavar"
            for mv in a.metavar if isinstance(a.metavar, tuple) else (a.metavar,):
                assert METAVAR.match(mv), f"sahrs {name} {a.option_strings or a.dest}: metavar {mv!r}"
        if a.type is float and a.option_strings:
            opt = max(a.option_strings, key=len)
            assert opt in FLOAT_WITHOUT_UNIT or opt.endswith(UNIT_SUFFIXES), \
                f"sahrs {name} {opt}: a number carries its unit in the name"
        for opt in a.option_strings:
            if opt in SAME_EVERYWHERE:
                assert a.metavar == SAME_EVERYWHERE[opt], f"sahrs {name} {opt}: metavar {a.metavar!r}"
        if a.option_strings == ["--json"]:
            assert a.nargs == 0, f"sahrs {name} --json is a flag (print JSON); a file to write is --json-out"
        if not a.option_strings and a.dest != "command":  # positional: the input record is RECORD.csv
            assert a.metavar in ("RECORD.csv", "ESTIMATES.csv", "LOG"), f"sahrs {name} positional {a.metavar!r}"
    opts = {o for a in visible(p) for o in a.option_strings}
    assert "--no-progress" not in opts


def test_old_spellings_still_work_with_a_note(capsys):
    found = {(name, old): new for name, p in subparsers().items() for old, new in deprecated_spellings(p).items()}
    assert ("demo", "--no-progress") in found and ("campaign", "--duration") in found and ("evaluate", "--skip") in found
    parser = build_parser()
    args = parser.parse_args(["evaluate", "e.csv", "--reference", "r.csv", "--skip", "30"])
    assert args.skip == 30.0
    assert capsys.readouterr().err == "sahrs: note: --skip is deprecated; use --skip-s\n"
    args = parser.parse_args(["evaluate", "e.csv", "--reference", "r.csv"])
    assert args.skip == 120.0 and capsys.readouterr().err == ""  # the default is the new option's
    args = parser.parse_args(["demo", "--no-progress"])
    assert args.no_progress is True and "--no-progress is deprecated; use --quiet" in capsys.readouterr().err
    args = parser.parse_args(["campaign", "--duration", "60", "--json", "x.json"])
    assert args.duration == 60.0 and args.json == "x.json"
    err = capsys.readouterr().err
    assert "--duration is deprecated; use --duration-s" in err and "--json is deprecated; use --json-out" in err
    args = parser.parse_args(["calibrate", "r.csv", "--out", "c.json", "--field-ned", "1", "2", "3"])
    assert args.field_ned == [1.0, 2.0, 3.0]


def test_old_spellings_are_not_in_help(capsys):
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    out = capsys.readouterr().out
    assert "--skip-s S" in out and "--skip S" not in out and "RECORD.csv" in out
