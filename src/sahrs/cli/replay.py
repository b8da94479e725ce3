"""``sahrs replay``: replay a real flight log through the estimator; errors vs the autopilot.

Thin command line over :func:`sahrs.evaluation.replay.replay` (details and measured
figures: ``docs/real-flights.md``).
"""

from __future__ import annotations

import dataclasses
import json
import math

#: :data:`sahrs.io.logs.FORMATS` and :data:`sahrs.evaluation.replay.MAG_FITS`, repeated so that
#: ``sahrs --help`` imports no numpy (kept equal by a test).
LOG_FORMATS = ("ardupilot-mat", "px4-text", "onspeed-csv", "ulog", "dataflash", "tlog", "record")
MAG_FITS = ("sphere", "ellipsoid", "none")
#: :data:`sahrs.evaluation.profiles.PROFILE_NAMES`, repeated for the same reason (kept equal by a test).
PROFILE_NAMES = ("fighter", "transport", "light", "small-uav")

__all__ = ["register", "handler"]


def register(subparsers) -> None:
    from sahrs.cli.options import add_deprecated

    p = subparsers.add_parser(
        "replay",
        help="replay a real flight log through the estimator; errors vs the autopilot attitude",
        description=(
            "Replay a PX4 ULog, an ArduPilot DataFlash .bin, a MAVLink .tlog, an ArduPlane .mat, a PX4 "
            "2014 text folder, an OnSpeed .csv or any table through a column map (--map) through the "
            "SAHRS estimator (sensors only) under an airframe profile chosen from the data, and print "
            "the profile, the assumptions, the roll, pitch and heading errors against the log's own "
            "attitude (|pitch| > 60 deg left out), and how often each measurement was used or "
            "rejected. See docs/real-flights.md."
        ),
    )
    p.add_argument("log", metavar="LOG", help="log file, PX4 text folder, or the data (file or folder) of a column map")
    p.add_argument("--format", dest="fmt", choices=LOG_FORMATS, default=None,
                   help="log kind (detected from the content by default)")
    p.add_argument("--map", dest="colmap", default=None, metavar="MAP.json",
                   help="column map JSON naming the table columns of each quantity (docs/real-flights.md)")
    p.add_argument("--profile", choices=PROFILE_NAMES, default=None,
                   help="airframe profile (default: chosen from the data; the reason is printed)")
    p.add_argument("--out", default=None, metavar="ESTIMATES.csv", help="write the estimates CSV here")
    p.add_argument("--record-out", default=None, metavar="RECORD.csv", help="write the converted sahrs flight record CSV here")
    p.add_argument("--json", action="store_true", help="print the result as JSON")
    p.add_argument("--mag-fit", choices=MAG_FITS, default=None,
                   help="attitude-free calibration of the raw magnetometer from the log itself (default sphere)")
    p.add_argument("--calibration", default=None, metavar="CAL.json", help="use this stored calibration file instead of a fit")
    p.add_argument("--settings", default=None, metavar="SETTINGS.json", help="estimator settings file (JSON); defaults otherwise")
    p.add_argument("--vertical-deg", dest="max_pitch_deg", type=float, default=60.0, metavar="DEG",
                   help="leave out |reference pitch| above this")
    add_deprecated(p, "--max-pitch-deg", "--vertical-deg", dest="max_pitch_deg", type=float, metavar="DEG")
    p.add_argument("--skip-s", type=float, default=0.0, metavar="S", help="leave out the first seconds from the statistics")
    p.add_argument("--start-s", type=float, default=0.0, metavar="S",
                   help="switch the estimator on this many seconds after the log start (in-flight start)")
    p.add_argument("--assume-beta-zero", action="store_true",
                   help="also substitute beta = 0 where the log records no sideslip (beyond the profile)")
    p.add_argument("--assume-alpha-zero", action="store_true",
                   help="also substitute alpha = 0 where the log records no angle of attack (beyond the profile)")
    p.add_argument("--tas-min-m-s", type=float, default=None, metavar="M/S",
                   help="air-data validity bound (default: the profile's)")
    p.add_argument("--hold-air-data", action="store_true",
                   help="also deliver the latest air-data value every frame (beyond the profile)")
    p.add_argument("--no-motor-model", action="store_true",
                   help="do not regress out magnetic interference following the logged motor current")
    from sahrs.cli import gyrobias

    gyrobias.add_options(p)
    p.add_argument("--plot", default=None, metavar="FIGURE.png", help="save a figure (PNG) of estimate, reference and errors")
    p.set_defaults(func=handler)


def handler(args) -> int:
    from pathlib import Path

    from sahrs.errors import InputError
    from sahrs.evaluation.replay import plot_replay, replay
    from sahrs.io.logs import read_log

    from sahrs.io.atomic import check_output

    written = {}
    for name in ("out", "record_out", "plot", "gyro_bias_out"):
        path = getattr(args, name)
        if path is not None:
            option = "--" + name.replace("_", "-")
            memory_in = () if name == "gyro_bias_out" else (args.gyro_bias,)  # the memory may be updated in place
            check_output(path, inputs=(args.log, args.calibration, args.settings, args.colmap, *memory_in),
                         option=option)
            for other, other_path in written.items():
                if Path(path).resolve() == Path(other_path).resolve():
                    raise InputError(f"{option} and {other} name the same file {path}")
            written[option] = path
    if not (math.isfinite(args.max_pitch_deg) and 0 < args.max_pitch_deg <= 90):
        raise InputError(f"--vertical-deg must be in (0, 90], got {args.max_pitch_deg}")
    if not (math.isfinite(args.skip_s) and args.skip_s >= 0):
        raise InputError(f"--skip-s must be >= 0, got {args.skip_s}")
    if args.calibration and args.mag_fit is not None:
        raise InputError("--mag-fit and --calibration exclude each other: a stored calibration replaces the fit")
    if args.colmap and args.fmt:
        raise InputError("--map and --format exclude each other: a column map reads any table")
    from sahrs.cli import gyrobias

    gyro_bias = gyrobias.read_memory(args.gyro_bias)
    record = read_log(args.log, args.fmt, column_map=args.colmap)
    from sahrs.evaluation.profiles import PROFILES, choose_profile, profile_settings, settings_from_file

    profile = PROFILES[args.profile] if args.profile else None
    calibration = None
    if args.calibration:
        from sahrs.io.calfile import load_calibration

        calibration = load_calibration(args.calibration)
    # the substitutions beyond the profile are added to its assumptions (a profile chosen
    # from the data when not given), the air-data bound to its settings
    added = {k: True for k in ("assume_beta_zero", "assume_alpha_zero", "hold_air_data") if getattr(args, k)}
    if added:
        profile = dataclasses.replace(profile or choose_profile(record.sensors, record.meta)[0], **added)
    settings = None
    if args.settings:  # read on top of the profile's settings: the file's keys win
        settings = settings_from_file(args.settings, profile or choose_profile(record.sensors, record.meta)[0])
    if args.tas_min_m_s is not None:
        if not (math.isfinite(args.tas_min_m_s) and args.tas_min_m_s > 0):
            raise InputError(f"--tas-min-m-s must be > 0, got {args.tas_min_m_s}")
        base = settings or profile_settings(profile or choose_profile(record.sensors, record.meta)[0])
        settings = base.replace(tas_min_m_s=float(args.tas_min_m_s))
    result = replay(
        record,
        mag_fit=args.mag_fit or "sphere",
        calibration=calibration,
        settings=settings,
        max_pitch_deg=args.max_pitch_deg,
        skip_s=args.skip_s,
        start_s=args.start_s,
        profile=profile,
        motor_model=not args.no_motor_model,
        gyro_bias=gyro_bias,
    )
    from sahrs.io.estimates import record_fingerprint

    # of the converted record, as `sahrs run` does: `sahrs evaluate --reference` then accepts
    # that record (as --record-out or `sahrs import` writes it, to within the rounding of its
    # decimals) and refuses another
    fingerprint = record_fingerprint(record.sensors)
    if args.record_out:
        from sahrs.io.record import write_record

        write_record(args.record_out, record)
    if args.out:
        from sahrs.io.estimates import write_estimates

        write_estimates(args.out, result.estimates, fingerprint=fingerprint)
    if args.gyro_bias_out:
        from sahrs.estimator import gyro_bias_memory

        gyrobias.write_memory(args.gyro_bias_out, gyro_bias_memory(result.estimates), source=args.log,
                              end_time_s=gyrobias.last_known_time(result.estimates), command="replay",
                              quiet=args.json)
    if args.plot:
        plot_replay(result, args.plot)
    if args.json:
        print(json.dumps(result.to_dict(), indent=2, allow_nan=True))
    else:
        print(result.format_table())
    return 0
