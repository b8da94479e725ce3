"""``sahrs monitor``: INS cross-monitoring over a flight record.

Runs gyro voting, the sensor-health layer, the estimator (or takes ``--estimates``)
and the INS monitor; prints the alarms with their times and diagnosis; writes the
per-frame status table (columns in ``docs/monitor.md``).
"""

from __future__ import annotations

import math
import sys

_DEG = math.pi / 180.0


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
    p.add_argument("flight", help="flight record CSV (docs/flight-record.md)")
    p.add_argument("--out", required=True, help="per-frame monitor status CSV to write")
    p.add_argument("--estimates", help="existing estimates CSV of this flight (sahrs run): skip the estimator")
    p.add_argument("--calibration", help="magnetic detector calibration JSON for the estimator")
    p.add_argument("--date", help="flight date YYYY-MM-DD when the record has no decimal_year column")
    p.add_argument("--faults", help="fault configuration JSON to inject first (simulation bench; docs/monitor.md)")
    p.add_argument("--no-health", action="store_true", help="do not run the sensor-health layer")
    p.add_argument("--quiet", action="store_true", help="print only the summary")
    p.set_defaults(func=handler)


def monitor_table(result, time_s, fault=None) -> tuple[dict, dict]:
    """Columns of the monitor CSV (degrees at the edge) from a MonitoringResult.

    Returns ``(columns, decimals)`` for :func:`sahrs.io.table.write_table`; the columns
    are documented in ``docs/monitor.md``. ``fault``: per-frame fault labels or None.
    """
    import numpy as np

    from sahrs.monitor import SENSORS, Distrust, MonitorStatus, Reason, Source

    n = len(time_s)
    cols: dict = {"time_s": np.asarray(time_s, float)}
    est = result.estimates
    m = result.ins
    if m is not None:
        cols["monitor_status"] = np.array([MonitorStatus(int(v)).name.lower() for v in m.status], dtype=object)
        cols["alarm"] = (m.status == MonitorStatus.ALARM).astype(np.int8)
        cols["ins_failed"] = m.ins_failed.astype(np.int8)
        cols["source"] = np.array([Source(int(v)).name.lower() for v in m.source], dtype=object)
        cols["distrust"] = np.array([Distrust(int(v)).name.lower() for v in m.distrust], dtype=object)
        cols["reason"] = np.array([Reason(int(v)).name.lower() if v else "" for v in m.reason], dtype=object)
        for name in ("roll", "pitch", "heading", "attitude"):
            cols[f"diff_{name}_deg"] = getattr(m, f"diff_{name}") / _DEG
            cols[f"threshold_{name}_deg"] = getattr(m, f"threshold_{name}") / _DEG
        cols["jump_deg"] = m.jump / _DEG
        cols["threshold_jump_deg"] = m.threshold_jump / _DEG
        cols["sahrs_suspect"] = m.sahrs_suspect.astype(np.int8)
        cols["display_roll_deg"] = m.display_roll / _DEG
        cols["display_pitch_deg"] = m.display_pitch / _DEG
        cols["display_heading_deg"] = np.mod(m.display_heading / _DEG, 360.0)
    else:
        cols["source"] = np.full(n, "sahrs", dtype=object)
    cols["sahrs_roll_deg"] = np.asarray(est.roll) / _DEG
    cols["sahrs_pitch_deg"] = np.asarray(est.pitch) / _DEG
    cols["sahrs_heading_deg"] = np.mod(np.asarray(est.heading) / _DEG, 360.0)
    if result.vote is not None:
        v = result.vote
        cols["gyro_excluded"] = (v.excluded.astype(np.int16) + 1).astype(np.int8)  # 0 none, 1..3
        cols["gyro_channels_used"] = v.n_used
        cols["gyro_dual_disagree"] = v.dual_disagree.astype(np.int8)
    if result.health is not None:
        for name in SENSORS:
            cols[f"health_{name}"] = result.health.flags[name].astype(np.int8)
    if fault is not None:
        cols["fault"] = np.asarray(fault, dtype=object)
    events = np.full(n, "", dtype=object)

    def add(i, text):
        events[i] = text if not events[i] else events[i] + "; " + text

    if m is not None:
        for e in m.events:
            add(e.index, e.describe().split("  ", 1)[1])
    if result.vote is not None:
        for e in result.vote.events:
            add(e.index, e.describe().split("  ", 1)[1])
    if result.health is not None:
        t = np.asarray(time_s, float)
        for e in result.health.events:
            add(int(np.searchsorted(t, e.start_s)), e.describe().split("  ", 1)[1])
    cols["event"] = events
    decimals = {k: 3 for k in cols if k.endswith("_deg")}
    return cols, decimals


def handler(args) -> int:
    import numpy as np

    from sahrs.io.atomic import check_output
    from sahrs.errors import InputError
    from sahrs.io.record import read_record
    from sahrs.io.table import write_table
    from sahrs.monitor import MonitorSettings, run_monitoring

    check_output(args.out, inputs=(args.flight, args.estimates, args.calibration, args.faults))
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
        from sahrs.io.estimates import read_estimates

        estimates = read_estimates(args.estimates)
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
                            estimates=estimates)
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
