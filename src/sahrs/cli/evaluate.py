"""``sahrs evaluate``: errors of an estimates file against a reference, and the requirement table.

Exit status: 0 when the paper's requirements (§6) hold (with ``--strict``: and our
targets), 1 when one fails, 2 for a user error (bad file, missing column, ...).
"""

from __future__ import annotations

EXIT_PASS = 0
EXIT_FAIL = 1


def add_reference_options(p, *, reference_required: bool = True) -> None:
    """Options shared by evaluate, report and compare."""
    from sahrs.cli.options import add_deprecated

    if reference_required:
        p.add_argument("--reference", required=True, metavar="RECORD.csv",
                       help="flight record with truth (true_roll_deg ...) or INS (ins_roll_deg ...) columns")
    p.add_argument("--reference-kind", choices=("auto", "truth", "ins"), default="auto",
                   help="which attitude of the reference to judge against (default: truth if present, else INS)")
    p.add_argument("--skip-s", dest="skip", type=float, default=120.0, metavar="S",
                   help="start-up not counted, seconds after the first sample (default 120)")
    add_deprecated(p, "--skip", "--skip-s", dest="skip", type=float, metavar="S")
    p.add_argument("--vertical-deg", type=float, default=60.0, metavar="DEG",
                   help="|pitch| above which roll and heading are replaced by the rotation angle (default 60)")
    p.add_argument("--date", default=None, metavar="YYYY-MM-DD",
                   help="flight date for IGRF when the record has no decimal_year column")


def check_reference_options(args) -> None:
    """The options of :func:`add_reference_options` in range (InputError naming the option)."""
    import math

    from sahrs.errors import InputError

    if not (math.isfinite(args.skip) and args.skip >= 0):
        raise InputError(f"--skip-s must be a finite number of seconds >= 0, not {args.skip:g}")
    if not (0 < args.vertical_deg <= 90):
        raise InputError(f"--vertical-deg must be in (0, 90] deg, not {args.vertical_deg:g}")


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "evaluate",
        help="errors of estimates against a reference; paper requirements and targets, PASS/FAIL",
        description=(
            "Align the estimates with the reference by time and print, per segment (calm/hard), "
            "rms and max errors of roll, pitch, heading and the rotation angle, the minute after each "
            "hard segment, the consistency of the reported sigmas, and the paper's requirements beside "
            "our targets. Exit status: 0 if the paper's requirements hold (with --strict: the targets "
            "too), 1 if not, 2 on a user error."
        ),
    )
    p.add_argument("estimates", metavar="ESTIMATES.csv", help="output of `sahrs run`")
    add_reference_options(p)
    p.add_argument("--json", action="store_true", help="print the result as JSON instead of tables")
    p.add_argument("--strict", action="store_true", help="exit 1 also when a target (not only a paper requirement) fails")
    p.set_defaults(func=handler)


def load_inputs(args):
    """(estimates, record) from the command line's files, with one-line errors.

    Estimates computed from another record than the reference are refused by their
    record fingerprint (sahrs.io.estimates); when it cannot be checked,
    ``args.unchecked_note`` says why (printed by :func:`print_unchecked_note` once the
    command has succeeded, so that an error stays the only line on stderr).
    """
    from sahrs.io.estimates import check_fingerprint, read_estimates, read_fingerprint
    from sahrs.io.record import read_record

    check_reference_options(args)
    est = read_estimates(args.estimates)
    record = read_record(args.reference, date=args.date)
    args.unchecked_note = None
    if not check_fingerprint(args.estimates, record):
        why = ("carries no record fingerprint (written by an older sahrs, or not by `sahrs run`)"
               if read_fingerprint(args.estimates) is None else "has a record fingerprint at no time of the reference")
        args.unchecked_note = (f"sahrs {args.command}: warning: {args.estimates} {why}: not checked that it was "
                               "computed from the reference")
    return est, record


def print_unchecked_note(args) -> None:
    """The warning of :func:`load_inputs`, if any, on stderr."""
    import sys

    if getattr(args, "unchecked_note", None):
        print(args.unchecked_note, file=sys.stderr)


def handler(args) -> int:
    import json
    from pathlib import Path

    from sahrs.evaluation import evaluate

    est, record = load_inputs(args)
    result = evaluate(
        est,
        record,
        skip_s=args.skip,
        reference_kind=args.reference_kind,
        vertical_deg=args.vertical_deg,
        name=Path(args.estimates).name,
    )
    if args.json:
        print(json.dumps(result.to_dict(), indent=2))
    else:
        print(result.format_table())
    print_unchecked_note(args)
    ok = result.passed("all" if args.strict else "paper")
    return EXIT_PASS if ok else EXIT_FAIL
