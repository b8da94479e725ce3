"""``sahrs import``: convert a log or a column-mapped table into a sahrs flight record.

    sahrs import DATA [--map map.json | --format KIND] --out flight.csv

DATA is any log ``sahrs replay`` reads (PX4 ULog, ArduPilot DataFlash, MAVLink tlog, ...;
detected from the content) or, with ``--map``, any CSV/text/MAT table (or folder of
tables) described by a column map (:mod:`sahrs.io.colmap`, docs/real-flights.md). The
record holds the data as recorded, resampled to the 30 Hz frames; every other command
(``sahrs run``, ``calibrate``, ``monitor``, ``evaluate``) reads it.
"""

from __future__ import annotations

import sys

from sahrs.cli.replay import LOG_FORMATS

__all__ = ["register", "handler"]


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "import",
        help="convert a ULog/DataFlash/tlog log or a column-mapped table into a flight record CSV",
        description=(
            "Read a log (kind detected from its content) or, with --map, any CSV, text or MAT table "
            "through a column map, and write it as a sahrs flight record (docs/flight-record.md)."
        ),
    )
    p.add_argument("data", metavar="LOG", help="log file, PX4 text folder, or the data (file or folder) of a column map")
    p.add_argument("--map", dest="colmap", default=None, metavar="MAP.json", help="column map JSON (docs/real-flights.md)")
    p.add_argument("--format", dest="fmt", choices=LOG_FORMATS, default=None,
                   help="log kind (detected from the content by default)")
    p.add_argument("--out", required=True, metavar="RECORD.csv", help="flight record CSV to write")
    p.add_argument("--quiet", action="store_true", help="no summary on stderr")
    p.set_defaults(func=handler)


def handler(args) -> int:
    from sahrs.errors import InputError
    from sahrs.io.atomic import check_output
    from sahrs.io.logs import read_log
    from sahrs.io.record import write_record

    check_output(args.out, inputs=(args.data, args.colmap))
    if args.colmap and args.fmt:
        raise InputError("--map and --format exclude each other: a column map reads any table")
    record = read_log(args.data, args.fmt, column_map=args.colmap)
    write_record(args.out, record)
    if not args.quiet:
        s = record.sensors
        m = record.meta
        have = [name for name, ok in (
            ("magnetometer", m.get("magnetometer", "none") != "none"),
            ("airspeed", m.get("airspeed", "none") != "none"),
            ("reference attitude", record.ins is not None),
        ) if ok]  # fmt: skip
        print(
            f"sahrs import: {m.get('format', '')} {args.data}: {len(s)} frames, "
            f"{s.time_s[-1] - s.time_s[0]:.1f} s, date {m.get('date', '')}; "
            f"with {', '.join(have) or 'IMU only'}; wrote {args.out}",
            file=sys.stderr,
        )
        motor = m.get("motor")
        print(f"sahrs import: motor signal {motor['label']} written as column {motor['column']} (sahrs replay fits "
              "the magnetic interference that follows it)" if motor else
              "sahrs import: no motor signal (battery current or throttle) in the log", file=sys.stderr)  # fmt: skip
    return 0
