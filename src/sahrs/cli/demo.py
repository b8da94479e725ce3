"""``sahrs demo``: calibrate, fly calm and hard, run, evaluate, compare and report, in one command."""

from __future__ import annotations


def register(subparsers) -> None:
    from sahrs.cli.options import add_deprecated

    p = subparsers.add_parser(
        "demo",
        help="the whole system on simulated flights (about half a minute of CPU; the first run after an "
             "install also compiles the kernels, about three times that): calibrate, run, evaluate, report",
        description=(
            "Simulate (JSBSim) a calibration flight with an uncalibrated magnetic detector, calibrate it in "
            "flight (paper §5), fly a calm and a hard-maneuvering flight with the same detector, run the "
            "estimator, evaluate against the truth, compare with common AHRS filters, and write OUT/index.html "
            "with the flight records, estimates and calibration file. Prints the requirement tables. "
            "Exit status 0 when both flights meet the paper's requirements, 1 if not, 2 on a user error."
        ),
    )
    p.add_argument("--out", default="sahrs-demo", metavar="DIR", help="output folder (default: sahrs-demo/)")
    p.add_argument("--seed", type=int, default=2026, metavar="N", help="seed of the flights (default 2026)")
    p.add_argument("--calm-s", type=float, default=420.0, metavar="S", help="length of the calm flight (default 420 s)")
    p.add_argument("--no-compare", action="store_true", help="skip the peer AHRS filters")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help="no progress bars")
    add_deprecated(p, "--no-progress", "--quiet", dest="no_progress", flag=True)
    p.set_defaults(func=handler)


def handler(args) -> int:
    from sahrs.errors import InputError
    from sahrs.evaluation.demo import DemoSettings, run_demo

    if args.seed < 0:
        raise InputError(f"--seed must be >= 0, not {args.seed}")
    if not 180.0 <= args.calm_s <= 86_400.0:
        raise InputError(
            f"--calm-s must be from 180 s (120 s of start-up are not counted) to 86400 s, not {args.calm_s:g}")
    settings = DemoSettings(seed=args.seed, calm_s=args.calm_s, compare=not args.no_compare)
    result = run_demo(args.out, settings, progress=not args.no_progress)
    return 0 if result.paper_pass else 1
