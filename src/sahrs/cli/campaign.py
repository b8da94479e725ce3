"""``sahrs campaign``: Monte Carlo over seeds, percentiles (50/95/max) of every error figure.

Exit status: 0 when every run meets the paper's requirements, 1 when one does not (or
fails to run), 2 on a user error.
"""

from __future__ import annotations


def register(subparsers) -> None:
    from sahrs.cli.options import add_deprecated

    p = subparsers.add_parser(
        "campaign",
        help="Monte Carlo: simulate, run and evaluate many seeds; percentiles of each error figure",
        description=(
            "Simulate RUNS flights of SCENARIO (seeds SEED0, SEED0+1, ...), run the estimator on each, "
            "evaluate, and print the 50th and 95th percentiles and the maximum of each error figure "
            "beside the paper's requirements and our targets. Local process pool by default; "
            "--scheduler sends the runs to an existing Dask distributed cluster. Exit status 0 if "
            "every run meets the paper's requirements, 1 if not, 2 on a user error."
        ),
    )
    p.add_argument("--scenario", default="hard", metavar="SCENARIO",
                   help="JSBSim: calm, hard, mixed, long; kinematic: level, turn, climb, roll, tour ... (default hard)")
    p.add_argument("--runs", type=int, default=10, metavar="N", help="number of seeds (default 10)")
    p.add_argument("--seed0", type=int, default=0, metavar="N", help="first seed (default 0)")
    p.add_argument("--workers", type=int, default=None, metavar="N", help="local processes (default: number of CPUs)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS", help="Dask scheduler address, e.g. tcp://10.0.0.5:8786")
    p.add_argument("--duration-s", dest="duration", type=float, default=None, metavar="S",
                   help="flight length (default: the scenario's)")
    add_deprecated(p, "--duration", "--duration-s", dest="duration", type=float, metavar="S")
    p.add_argument("--calibration", default=None, metavar="CAL.json", help="magnetic calibration used by every run")
    p.add_argument("--sensors", default="default", metavar="PRESET",
                   help="sensor preset of the simulation, or a JSON file (default: default)")
    p.add_argument("--skip-s", dest="skip", type=float, default=120.0, metavar="S",
                   help="start-up not counted (default 120 s)")
    add_deprecated(p, "--skip", "--skip-s", dest="skip", type=float, metavar="S")
    p.add_argument("--json-out", dest="json", default=None, metavar="CAMPAIGN.json",
                   help="also write every run's figures and the percentiles as JSON")
    add_deprecated(p, "--json", "--json-out", dest="json", metavar="CAMPAIGN.json")
    p.add_argument("--quiet", dest="no_progress", action="store_true", help="no progress bar")
    add_deprecated(p, "--no-progress", "--quiet", dest="no_progress", flag=True)
    p.set_defaults(func=handler)


def handler(args) -> int:
    import json

    from sahrs.errors import InputError
    from sahrs.evaluation.campaign import run_campaign

    from sahrs.bench.simulate import SCENARIOS

    if args.scenario not in SCENARIOS:
        raise InputError(f"unknown scenario {args.scenario!r}; choose one of {', '.join(SCENARIOS)}")
    if args.json:
        from sahrs.io.atomic import check_output

        check_output(args.json, inputs=(args.calibration,), option="--json-out")
    cal = None
    if args.calibration:
        from sahrs.io.calfile import load_calibration

        cal = load_calibration(args.calibration)
    result = run_campaign(
        args.scenario,
        args.runs,
        seed0=args.seed0,
        workers=args.workers,
        scheduler=args.scheduler,
        duration_s=args.duration,
        calibration=cal,
        skip_s=args.skip,
        sensors=args.sensors,
        progress=not args.no_progress,
    )
    print(result.table())
    if args.json:
        from sahrs.io.atomic import atomic_write

        with atomic_write(args.json) as fh:
            json.dump(result.to_dict(), fh, indent=2)
        print(f"written: {args.json}")
    ok = all(r.paper_pass for r in result.runs)
    return 0 if ok else 1
