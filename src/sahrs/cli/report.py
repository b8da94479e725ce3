"""``sahrs report``: a self-contained HTML report (plots embedded) of one flight's estimates."""

from __future__ import annotations


def register(subparsers) -> None:
    from sahrs.cli.evaluate import add_reference_options

    p = subparsers.add_parser(
        "report",
        help="self-contained HTML report: Figures 1-3, errors with sigma bands, biases, measurements, requirements",
        description=(
            "Write OUT/index.html, one page readable offline (plots embedded as PNG): estimated roll, "
            "pitch and heading against the reference (the paper's Figures 1-3), errors with their "
            "reported 1-sigma and 3-sigma bands, gyro-bias and magnetic-bias estimates, the timeline of "
            "used and rejected measurements, the requirement table, and optionally the calibration "
            "summary and the comparison with peer AHRS filters. OUT/evaluation.json holds the figures. "
            "The folder is written atomically. Exit status 0 when written, 2 on a user error."
        ),
    )
    p.add_argument("estimates", metavar="ESTIMATES.csv", help="output of `sahrs run`")
    add_reference_options(p)
    p.add_argument("--out", default="report", metavar="DIR", help="output folder (default: report/)")
    p.add_argument("--calibration", default=None, metavar="CAL.json", help="calibration file to summarize (and to feed the peers)")
    p.add_argument("--compare", action="store_true", help="also run the peer AHRS filters on the reference record and add their table")
    p.add_argument("--peers", default=None, metavar="LIST", help="comma-separated peers for --compare (default: all)")
    p.add_argument("--title", default=None, help="page title")
    p.set_defaults(func=handler)


def handler(args) -> int:
    import json
    from pathlib import Path

    from sahrs.cli.compare import parse_peers
    from sahrs.cli.evaluate import check_reference_options, load_inputs
    from sahrs.errors import InputError
    from sahrs.evaluation import evaluate
    from sahrs.evaluation.report import build_report, write_report
    from sahrs.io.atomic import check_output_dir

    check_reference_options(args)
    check_output_dir(args.out, inputs=(args.estimates, args.reference, args.calibration))
    if args.peers and not args.compare:
        raise InputError("--peers chooses the peers of --compare: give --compare as well")
    peers = parse_peers(args.peers) if args.compare else None
    est, record = load_inputs(args)
    cal = None
    if args.calibration:
        from sahrs.io.calfile import load_calibration

        cal = load_calibration(args.calibration)
    result = evaluate(est, record, skip_s=args.skip, reference_kind=args.reference_kind,
                      vertical_deg=args.vertical_deg, name=Path(args.estimates).name)
    comparison = None
    notes = ()
    if args.compare:
        from sahrs.evaluation.compare import compare

        cmp = compare(record, calibration=cal, estimates=est, peers=peers,
                      reference_kind=args.reference_kind, skip_s=args.skip, progress=True)
        comparison, notes = cmp.results, cmp.notes
    sections = build_report(est, record, result, calibration=cal, comparison=comparison, comparison_notes=notes)
    title = args.title or f"sahrs report: {Path(args.estimates).name}"
    page = write_report(args.out, sections, title=title, subtitle=f"reference {Path(args.reference).name}",
                        files={"evaluation.json": json.dumps(result.to_dict(), indent=2)})
    print(f"paper requirements: {'PASS' if result.paper_pass else 'FAIL'}   targets: {'PASS' if result.target_pass else 'FAIL'}")
    print(f"report written: {page}")
    return 0
