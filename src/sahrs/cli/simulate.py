"""``sahrs simulate``: fly a scenario, simulate the sensors, write a flight record.

Writes the flight record CSV (sensors, INS and truth columns; docs/flight-record.md)
and, beside it, ``<name>.meta.json`` with the scenario, the seed, the sensor
configuration, the errors drawn (gyro biases, detector hard iron and matrix ...), the
true detector calibration x1..x12 and the achieved flight envelope.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "simulate",
        help="simulate a flight (JSBSim or kinematic truth + sensor error models) into a flight record",
        description=(
            "Fly a scenario (JSBSim F-16: calm, hard, mixed, long, hard-start; kinematic: level, turn, "
            "climb, roll, ground-swing, tour), apply the sensor error models and write a flight record "
            "CSV with INS and truth columns, plus <name>.meta.json. --sensors random draws the sensor "
            "errors, rates and place from the seed (the randomized sensor family, docs/flight-record.md)."
        ),
    )
    p.add_argument(
        "--scenario", required=True,
        help="calm, hard, mixed, long, hard-start, level, turn, climb, roll, ground-swing, tour",
    )
    p.add_argument("--seed", type=int, required=True, help="seed of every random draw (trajectory and sensors)")
    p.add_argument("--out", required=True, help="flight record CSV to write")
    p.add_argument("--duration-s", type=float, help="flight length in s (default: the scenario's)")
    p.add_argument(
        "--lat-deg", type=float, default=None,
        help="start latitude, deg (default 58.4, Linkoping; with --sensors random: the member's place)",
    )
    p.add_argument("--lon-deg", type=float, default=None, help="start longitude, deg (default 15.6, or the member's)")
    p.add_argument("--date", default="2026-06-01", help="flight date YYYY-MM-DD for IGRF (default 2026-06-01)")
    p.add_argument(
        "--sensors",
        default="default",
        help="sensor preset (default, uncalibrated, triplex, ideal), a JSON file, or the sensor family "
        "'random' (errors, rates and place drawn from --seed; docs/flight-record.md)",
    )
    p.add_argument(
        "--faults",
        metavar="FILE",
        help="fault configuration JSON to inject (INS, gyro channels, detector, air data; docs/monitor.md)",
    )
    p.add_argument("--no-meta", action="store_true", help="do not write <name>.meta.json")
    p.add_argument("--quiet", action="store_true", help="no progress bar and no summary")
    p.set_defaults(func=handler)


def meta_path(out: Path) -> Path:
    """``flight.csv`` -> ``flight.meta.json``."""
    return out.with_name(out.stem + ".meta.json")


def _fmt_range(values, unit, digits=1):
    lo, hi = values
    return f"{lo:.{digits}f} .. {hi:.{digits}f} {unit}"


def summary(record) -> list[str]:
    """Short human-readable summary lines of a simulated record."""
    meta = record.meta
    traj = meta.get("trajectory", {})
    t = record.sensors.time_s
    lines = [
        f"{meta.get('scenario', traj.get('scenario', '?'))}, seed {meta.get('seed')}, sensors "
        f"{meta.get('sensors', {}).get('name', '?')}: {t[-1] - t[0]:.1f} s, {len(t)} rows, "
        f"{traj.get('frame_rate_hz', 30.0):g} Hz",
    ]
    ranges = traj.get("ranges", {})
    for seg in ("all", "calm", "hard"):
        r = ranges.get(seg)
        if not r:
            continue
        lines.append(
            f"  {seg:4s} {r['duration_s']:7.1f} s  nz {_fmt_range(r['nz_g'], 'g', 2)}, bank <= {r['bank_deg']:.1f} deg, "
            f"pitch {_fmt_range(r['pitch_deg'], 'deg')}, alpha {_fmt_range(r['alpha_deg'], 'deg')}, "
            f"tas {_fmt_range(r['tas_m_s'], 'm/s', 0)}, alt {_fmt_range(r['alt_m'], 'm', 0)}"
        )
    return lines


def handler(args) -> int:
    from sahrs.bench.family import is_family
    from sahrs.bench.sensors import load_sensor_config
    from sahrs.bench.simulate import simulate
    from sahrs.io.atomic import atomic_write, check_output
    from sahrs.io.record import write_record

    family = is_family(args.sensors) and not Path(args.sensors).is_file()
    sensors_file = args.sensors if not family and Path(args.sensors).is_file() else None
    out = check_output(args.out, inputs=(sensors_file,))
    if not args.no_meta:
        check_output(meta_path(out), inputs=(sensors_file,), option="--out's metadata file")
    config = args.sensors if family else load_sensor_config(args.sensors)
    faults = None
    if args.faults:
        from sahrs.bench.faults import load_faults

        check_output(args.out, inputs=(args.faults,))
        faults = load_faults(args.faults)  # fail fast, before a long flight
    progress = (not args.quiet) and sys.stderr.isatty()
    record = simulate(
        args.scenario,
        args.seed,
        duration_s=args.duration_s,
        lat_deg=args.lat_deg,
        lon_deg=args.lon_deg,
        date=args.date,
        sensors=config,
        faults=faults,
        progress=progress,
    )
    meta_text = json.dumps(record.meta, indent=1, default=_json_default) + "\n"
    write_record(out, record)
    if not args.no_meta:
        try:
            with atomic_write(meta_path(out)) as fh:
                fh.write(meta_text)
        except BaseException:
            out.unlink(missing_ok=True)
            raise
    if not args.quiet:
        for line in summary(record):
            print(line)
        print(f"wrote {out}" + ("" if args.no_meta else f" and {meta_path(out)}"))
    return 0


def _json_default(obj):
    import numpy as np

    if isinstance(obj, np.generic):
        return obj.item()
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    raise TypeError(f"not JSON-able: {type(obj).__name__}")
