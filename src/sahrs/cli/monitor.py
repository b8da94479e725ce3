"""``sahrs monitor``: INS cross-monitoring over a flight record.

Runs gyro voting, the sensor-health layer, the estimator (or takes ``--estimates``)
and the INS monitor; prints the alarms with their times and diagnosis; writes the
per-frame status table (columns in ``docs/monitor.md``).
"""

from __future__ import annotations

import sys


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "monitor",
        help="cross-monitor the INS against the SAHRS; gyro voting and sensor health",
        description=(
            "Cross-monitor the INS attitude of a flight record against the SAHRS estimate: "
            "vote the redundant gyros, flag stuck/spiking/missing sensors, run the estimator "
            "(or read --estimates), compare every frame, print the alarms and write the "
            "per-frame status."
        ),
    )
    p.add_argument("flight", metavar="RECORD.csv", help="flight record CSV (docs/flight-record.md)")
    p.add_argument("--out", required=True, metavar="MONITOR.csv", help="per-frame monitor status CSV to write")
    p.add_argument("--estimates", metavar="ESTIMATES.csv",
                   help="existing estimates CSV of this flight (sahrs run): skip the estimator")
    p.add_argument("--calibration", metavar="CAL.json", help="magnetic detector calibration JSON for the estimator")
    from sahrs.cli import gyrobias

    gyrobias.add_options(p, output=False)
    p.add_argument("--date", metavar="YYYY-MM-DD", help="flight date YYYY-MM-DD when the record has no decimal_year column")
    p.add_argument("--faults", metavar="FAULTS.json",
                   help="fault configuration JSON to inject first (simulation bench; docs/monitor.md)")
    p.add_argument("--no-health", action="store_true", help="do not run the sensor-health layer")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=handler)


def handler(args) -> int:
    import numpy as np

    from sahrs.io.atomic import check_output
    from sahrs.errors import InputError
    from sahrs.io.record import read_record
    from sahrs.io.table import write_table
    from sahrs.monitor import MonitorSettings, run_monitoring
    from sahrs.monitor.table import monitor_table

    check_output(args.out, inputs=(args.flight, args.estimates, args.calibration, args.faults, args.gyro_bias))
    if args.gyro_bias and args.estimates:
        raise InputError("--gyro-bias and --estimates exclude each other: with --estimates the estimator is not run")
    from sahrs.cli.gyrobias import read_memory

    gyro_bias = read_memory(args.gyro_bias)
    record = read_record(args.flight, date=args.date)
    fault = record.meta.get("fault")  # a simulated record's injected-fault labels, for the timeline
    if args.faults:
        from sahrs.bench.faults import apply_faults, load_faults

        faults = load_faults(args.faults)
        t_rec = record.sensors.time_s
        for f in faults:  # a fault outside the record would silently test nothing
            if not f.active(t_rec).any():
                print(f"sahrs monitor: warning: fault {f.kind} (start_s {f.start_s:g} s) never fires: the record "
                      f"spans {t_rec[0]:g}-{t_rec[-1]:g} s", file=sys.stderr)
        record = apply_faults(record, faults)
        if fault is not None:
            from sahrs.bench.faults import fault_labels

            new = fault_labels(record.sensors.time_s, faults)
            fault = np.array([(a + "+" + b) if (a and b) else (a or b) for a, b in zip(fault, new)], dtype=object)
        else:
            fault = record.meta["fault"]
    estimates = None
    if args.estimates:
        from sahrs.io.estimates import check_fingerprint, read_estimates

        estimates = read_estimates(args.estimates)
        check_fingerprint(args.estimates, record)  # estimates of another flight: one line, exit 2
        if len(estimates.time_s) != len(record) or not np.allclose(
                estimates.time_s, record.sensors.time_s, atol=1e-3):
            raise InputError(
                f"estimates {args.estimates} do not match the flight record's frames "
                f"({len(estimates.time_s)} rows, record {len(record)})")
    calibration = None
    if args.calibration:
        from sahrs.io.calfile import load_calibration

        calibration = load_calibration(args.calibration)
    settings = MonitorSettings(check_health=not args.no_health)
    if args.estimates is None and not args.quiet:
        print(f"sahrs monitor: running the estimator over {len(record)} frames ...", file=sys.stderr)
    result = run_monitoring(record.sensors, record.ins, calibration=calibration, settings=settings,
                            estimates=estimates, gyro_bias=gyro_bias)
    cols, decimals = monitor_table(result, record.sensors.time_s, fault)
    write_table(args.out, cols, decimals)

    lines = []
    if result.ins is not None:
        lines += [e.describe() for e in result.ins.events]
    if result.vote is not None:
        lines += [e.describe() for e in result.vote.events]
    if result.health is not None:
        lines += [e.describe() for e in result.health.events]
    lines.sort(key=lambda s: float(s.split("s", 1)[0].split("=")[1]))
    if not args.quiet:
        for line in lines:
            print(line)
    n_alarm = 0 if result.ins is None else sum(e.kind == "alarm" for e in result.ins.events)
    failed = float("nan") if result.ins is None else result.ins.first_failure_s
    summary = (
        f"{len(record)} frames: {n_alarm} INS alarm(s)"
        + (f", INS declared failed at t={failed:.2f} s" if np.isfinite(failed) else "")
        + ("" if result.ins is not None else " (no INS in the record: not monitored)")
        + (f", gyro channel {result.vote.events[0].channel + 1} excluded"
           if result.vote is not None and any(e.kind == "excluded" for e in result.vote.events) else "")
        + (f", {len(result.health.events)} sensor-health event(s)" if result.health is not None else "")
        + f"; wrote {args.out}"
    )
    print(summary)
    return 0
