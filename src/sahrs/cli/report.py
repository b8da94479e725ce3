"""``sahrs report``: a self-contained HTML report (plots embedded) of one flight's estimates."""

from __future__ import annotations


def register(subparsers) -> None:
    from sahrs.cli.evaluate import add_reference_options

    p = subparsers.add_parser(
        "report",
        help="self-contained HTML report: flight profile, Figures 1-3, errors with sigma bands, biases, measurements, requirements",
        description=(
            "Write OUT/index.html, one page readable offline (plots embedded as PNG): the flight profile "
            "(with the maneuvers of a simulated record, from its .meta.json), estimated roll, "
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
    p.add_argument("--title", default=None, metavar="TITLE", help="page title")
    p.set_defaults(func=handler)


def _add_simulation_meta(record, reference) -> None:
    """A simulated record's ``<name>.meta.json`` (``sahrs simulate``) beside the reference:
    its maneuver schedule and sensor configuration label the flight profile and fill the
    sensor error budget. Absent or unreadable: the report goes without (a note on stderr)."""
    import json
    import sys

    path = reference.with_name(reference.stem + ".meta.json")
    if not path.is_file():
        return
    try:
        meta = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        print(f"sahrs: note: {path} ignored ({exc})", file=sys.stderr)
        return
    if isinstance(meta, dict):
        for key in ("trajectory", "sensors", "seed", "scenario", "true_calibration"):
            if key in meta and key not in record.meta:
                record.meta[key] = meta[key]


def handler(args) -> int:
    import json
    import shlex
    from pathlib import Path

    from sahrs.cli.compare import parse_peers
    from sahrs.cli.evaluate import check_reference_options, load_inputs, print_unchecked_note
    from sahrs.errors import InputError
    from sahrs.evaluation import evaluate
    from sahrs.evaluation.report import build_report, reproduction_section, write_report
    from sahrs.io.atomic import check_output_dir

    check_reference_options(args)
    check_output_dir(args.out, inputs=(args.estimates, args.reference, args.calibration))
    if args.peers and not args.compare:
        raise InputError("--peers chooses the peers of --compare: give --compare as well")
    peers = parse_peers(args.peers) if args.compare else None
    est, record = load_inputs(args)
    _add_simulation_meta(record, Path(args.reference))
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
    command = ["sahrs", "report", args.estimates, "--reference", args.reference, "--reference-kind", args.reference_kind,
               "--skip-s", f"{args.skip:g}", "--vertical-deg", f"{args.vertical_deg:g}", "--out", args.out]
    if args.date:
        command += ["--date", args.date]
    if args.calibration:
        command += ["--calibration", args.calibration]
    if args.compare:
        command += ["--compare"] + (["--peers", args.peers] if args.peers else [])
    sections.append(reproduction_section(
        [" ".join(shlex.quote(str(c)) for c in command)],
        seeds={"simulated flight": record.meta["seed"]} if "seed" in (record.meta or {}) else None,
        preset=str((record.meta or {}).get("sensors", {}).get("name", "")),
        title="how this report was made"))
    title = args.title or f"sahrs report: {Path(args.estimates).name}"
    page = write_report(args.out, sections, title=title, subtitle=f"reference {Path(args.reference).name}",
                        files={"evaluation.json": json.dumps(result.to_dict(), indent=2)})
    print(f"paper requirements: {'PASS' if result.paper_pass else 'FAIL'}   targets: {'PASS' if result.target_pass else 'FAIL'}")
    print(f"report written: {page}")
    print_unchecked_note(args)
    return 0
