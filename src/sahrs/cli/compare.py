"""``sahrs compare``: sahrs and common AHRS filters on the same record, the same error table for each."""

from __future__ import annotations


#: The peers of :data:`sahrs.evaluation.compare.PEERS` (kept equal by a test).
PEER_NAMES = ("imufusion", "vqf", "ahrs-madgwick", "ahrs-mahony")


def parse_peers(text):
    """Peer names from a comma-separated list (None: all)."""
    from sahrs.errors import InputError
    from sahrs.evaluation.compare import PEERS

    if not text:
        return tuple(PEERS)
    names = tuple(n.strip() for n in text.split(",") if n.strip())
    if not names:
        raise InputError(f"--peers {text!r} names no peer; choose from {', '.join(PEERS)}")
    for n in names:
        if n not in PEERS:
            raise InputError(f"unknown peer {n!r}; choose from {', '.join(PEERS)}")
    return names


def register(subparsers) -> None:
    from sahrs.cli.evaluate import add_reference_options

    from sahrs.cli.options import add_deprecated

    PEERS = PEER_NAMES  # noqa: N806 - no heavy import for `sahrs --help`
    p = subparsers.add_parser(
        "compare",
        help="run sahrs and peer AHRS filters (imufusion, vqf, ahrs Madgwick/Mahony) on one record",
        description=(
            "Run sahrs and each peer on RECORD.csv (gyros, load factor as accelerometer, magnetometer "
            "calibrated like sahrs' when --calibration is given) and print the same error table for "
            f"each, judged against the record's truth or INS attitude. Peers: {', '.join(PEERS)} "
            "(optional extra sahrs[peers]; a peer not installed is skipped with a note). "
            "Exit status 0 when done, 2 on a user error."
        ),
    )
    p.add_argument("flight", metavar="RECORD.csv", help="flight record with sensors and truth or INS columns")
    add_reference_options(p, reference_required=False)
    p.add_argument("--calibration", default=None, metavar="CAL.json", help="magnetic calibration for sahrs and the peers")
    p.add_argument("--estimates", default=None, metavar="ESTIMATES.csv", help="sahrs estimates of this flight (else computed)")
    p.add_argument("--peers", default=None, metavar="LIST", help=f"comma-separated subset of {','.join(PEERS)}")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--report", default=None, metavar="DIR", help="also write an HTML report with the comparison")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help="no progress bar")
    add_deprecated(p, "--no-progress", "--quiet", dest="no_progress", flag=True)
    p.set_defaults(func=handler)


def handler(args) -> int:
    import json
    from pathlib import Path

    from sahrs.cli.evaluate import check_reference_options
    from sahrs.evaluation.compare import compare
    from sahrs.io.record import read_record

    check_reference_options(args)
    if args.report:
        from sahrs.io.atomic import check_output_dir

        check_output_dir(args.report, inputs=(args.flight, args.calibration, args.estimates), option="--report")
    peers = parse_peers(args.peers)
    record = read_record(args.flight, date=args.date)
    cal = None
    if args.calibration:
        from sahrs.io.calfile import load_calibration

        cal = load_calibration(args.calibration)
    est = None
    if args.estimates:
        from sahrs.io.estimates import check_fingerprint, read_estimates

        est = read_estimates(args.estimates)
        check_fingerprint(args.estimates, record)  # estimates of another flight: one line, exit 2
    cmp = compare(record, calibration=cal, estimates=est, peers=peers,
                  reference_kind=args.reference_kind, skip_s=args.skip, progress=not (args.json or args.no_progress))
    if args.json:
        print(json.dumps(cmp.to_dict(), indent=2))
    else:
        print(f"comparison on {Path(args.flight).name} (errors in deg, from {args.skip:g} s; "
              f"reference {cmp.results['sahrs'].reference_kind})")
        print(cmp.table())
        print("filter run times: " + ", ".join(f"{k} {v:.2f} s" for k, v in cmp.seconds.items()))
    if args.report:
        from sahrs.evaluation.report import build_report, write_report

        res = cmp.results["sahrs"]
        sections = build_report(cmp.estimates["sahrs"], record, res, calibration=cal,
                                comparison=cmp.results, comparison_notes=cmp.notes)
        page = write_report(args.report, sections, title=f"sahrs comparison: {Path(args.flight).name}",
                            files={"comparison.json": json.dumps(cmp.to_dict(), indent=2)})
        if not args.json:
            print(f"report written: {page}")
    return 0
