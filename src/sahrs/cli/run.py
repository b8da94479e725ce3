"""``sahrs run``: the estimator over a flight record, writing an estimates CSV.

    sahrs run flight.csv --out estimates.csv [--calibration cal.json] [--date YYYY-MM-DD]
              [--settings settings.json] [--gyro-bias memory.json] [--gyro-bias-out memory.json]

The estimator reads only the sensor columns of the record (never the INS or truth
columns). One estimates row per input row (docs/estimator.md, sahrs.io.estimates).
"""

from __future__ import annotations

import sys
import time


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "run",
        help="run the SAHRS estimator (EKF of the paper, section 3) over a flight record",
        description=(
            "Run the SAHRS estimator over a flight record CSV and write the estimates CSV: "
            "roll, pitch, true and magnetic heading, their 1-sigma, bias estimates and, for each "
            "measurement, whether it was used and its normalized innovation. The INS columns "
            "are never read."
        ),
    )
    p.add_argument("record", metavar="RECORD.csv", help="flight record CSV (docs/flight-record.md)")
    p.add_argument("--out", required=True, metavar="ESTIMATES.csv", help="estimates CSV to write")
    p.add_argument("--calibration", metavar="CAL.json", help="stored magnetic calibration JSON (sahrs calibrate); default: none")
    p.add_argument("--date", metavar="YYYY-MM-DD", help="flight date YYYY-MM-DD when the record has no decimal_year column")
    p.add_argument("--settings", metavar="SETTINGS.json", help="estimator settings JSON (docs/estimator.md); default: built-in")
    p.add_argument("--profile", choices=("fighter", "transport", "light", "small-uav"), default=None,
                   help="airframe profile (default: chosen from the record; docs/real-flights.md)")
    from sahrs.cli import gyrobias

    gyrobias.add_options(p)
    p.add_argument("--no-health", action="store_true",
                   help="do not run gyro voting and the sensor-health layer before the estimator (docs/monitor.md)")
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.set_defaults(func=handler)


def handler(args) -> int:
    from sahrs.errors import InputError

    from sahrs.io.atomic import check_output

    t0 = time.perf_counter()
    # before any work: the output must be writable and must not be one of the inputs
    check_output(args.out, inputs=(args.record, args.calibration, args.settings, args.gyro_bias))
    from sahrs.cli import gyrobias

    gyrobias.check_memory_output(args.gyro_bias_out, out=args.out, inputs=(args.record, args.calibration, args.settings))
    settings = None
    if args.settings:
        from sahrs.io.settings import load_settings

        settings = load_settings(args.settings)
    gyro_bias = gyrobias.read_memory(args.gyro_bias, settings)
    calibration = None
    if args.calibration:
        try:
            from sahrs.io.calfile import load_calibration
        except ImportError:  # pragma: no cover - calibration files not available in this build
            raise InputError("this sahrs build cannot read calibration files; run without --calibration") from None
        calibration = load_calibration(args.calibration)
    from sahrs.io.record import read_record

    record = read_record(args.record, date=args.date, truth=False)  # the truth columns checked, not kept
    from sahrs.io.plausibility import check_alignable, missing_groups

    check_alignable(f"flight record {args.record}", record.sensors)
    for group, effect in missing_groups(record.sensors):  # announced even with --quiet: it changes the accuracy
        print(f"sahrs run: warning: no {group} in the record: {effect}", file=sys.stderr)
    from sahrs.estimator import MEASUREMENTS, Status
    from sahrs.estimator.missing import run_blocks_with_missing_groups
    from sahrs.io.estimates import record_fingerprint, write_estimates_blocks

    from sahrs.evaluation.profiles import profile_for_record

    time_all = record.sensors.time_s
    fingerprint = record_fingerprint(record.sensors)  # of the record as read, before any profile substitute
    sensors, settings, profile_note = profile_for_record(record, args.profile, args.settings)
    del record  # the INS columns go before the estimator runs
    if not args.quiet:
        print(f"sahrs run: {profile_note}", file=sys.stderr)
    if not args.no_health:  # gyro voting and the sensor-health layer before the estimator (docs/monitor.md)
        from sahrs.monitor.pipeline import clean_sensors

        sensors, vote, health = clean_sensors(sensors)
        if not args.quiet:
            events = [e.describe() for e in (vote.events if vote is not None else ())]
            events += [e.describe() for e in (health.events if health is not None else ())]
            print(f"sahrs run: sensor health: {len(events)} event(s)" + "".join(f"\n  {e}" for e in events),
                  file=sys.stderr)
        del vote, health  # their per-sample arrays go before the estimator runs
    # the estimates are written block by block as the estimator makes them (one block in memory)
    # absent groups: honest sigmas
    blocks, _ = run_blocks_with_missing_groups(sensors, calibration, settings, gyro_bias=gyro_bias)
    summary = _Summary(memory=bool(args.gyro_bias_out))
    write_estimates_blocks(args.out, summary.of(_padded(blocks, time_all, len(sensors))), fingerprint=fingerprint)
    if args.gyro_bias_out:
        memory, t_end = summary.memory or (None, None)
        gyrobias.write_memory(args.gyro_bias_out, memory, source=args.record, end_time_s=t_end, command="run",
                              quiet=args.quiet)
    if not args.quiet:
        import numpy as np

        n = time_all.shape[0]
        frames = summary.joined()
        aligned = np.flatnonzero(frames["aligned"])
        when = f"aligned at {time_all[aligned[0]] - time_all[0]:.1f} s" if aligned.size else "never aligned"
        used = ", ".join(
            f"{name} {100.0 * np.mean(frames['status'][:, g] == Status.USED):.0f}%" for g, name in enumerate(MEASUREMENTS)
        )
        from sahrs.estimator import Integrity

        flags = frames["integrity"].astype(int)

        def events(bit):  # runs of frames with the bit set
            on = (flags & bit) != 0
            return int(np.count_nonzero(on[1:] & ~on[:-1]) + (1 if on.size and on[0] else 0))

        integrity = (f"integrity: {events(Integrity.COAST)} gaps, {events(Integrity.REALIGN_GAP)} re-alignments after "
                     f"a gap, {events(Integrity.DIVERGED)} after a divergence, {events(Integrity.AIR_RESET)} "
                     f"air-data error resets, sigma widened on "
                     f"{100.0 * np.mean((flags & Integrity.WIDENED) != 0):.0f}% of frames")  # fmt: skip
        print(
            f"sahrs run: {n} frames, {when}; used: {used}; {integrity}; wrote {args.out} in "
            f"{time.perf_counter() - t0:.2f} s",
            file=sys.stderr,
        )
    return 0


class _Summary:
    """The per-frame flags of the estimates (aligned, status, integrity: a few bytes a
    frame) kept as the blocks go by, for the summary line."""

    _FIELDS = ("aligned", "status", "integrity")

    def __init__(self, *, memory: bool = False):
        self._parts = {name: [] for name in self._FIELDS}
        self._keep_memory = memory
        self.memory = None  # (the gyro-bias memory of the last known frame, its time), when kept

    def of(self, blocks):
        """The blocks, passed through, their flags and gyro-bias memory kept."""
        from sahrs.cli.gyrobias import last_known_time
        from sahrs.estimator import gyro_bias_memory

        for est in blocks:
            for name in self._FIELDS:
                self._parts[name].append(getattr(est, name))
            t_known = last_known_time(est) if self._keep_memory else None
            if t_known is not None:  # the memory is the last known frame's (None if it is re-aligning)
                self.memory = (gyro_bias_memory(est), t_known)
            yield est

    def joined(self) -> dict:
        import numpy as np

        return {name: np.concatenate(parts) for name, parts in self._parts.items()}


def _padded(blocks, time_all, n_run):
    """The estimates' blocks after blocks without an estimate for the first rows of the
    record's time axis ``time_all`` (the aircraft switched the estimator on in the air:
    only its last ``n_run`` rows were run; :meth:`Estimates.padded_before`)."""
    from sahrs.io.table import BLOCK_ROWS

    import numpy as np

    n_pad = time_all.shape[0] - n_run
    row = n_pad  # the record's row of the next block's first estimate
    for k, est in enumerate(blocks):
        if k == 0:
            none = est.rows(slice(0, 0))
            for i in range(0, n_pad, BLOCK_ROWS):
                yield none.padded_before(time_all[i : min(n_pad, i + BLOCK_ROWS)])
        if not np.array_equal(est.time_s, time_all[row : row + len(est)]):
            raise ValueError("_padded: the estimates' blocks do not end the record's time axis")
        row += len(est)
        yield est
