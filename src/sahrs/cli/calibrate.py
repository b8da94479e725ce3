"""``sahrs calibrate``: magnetic detector calibration (paper §5).

In flight (needs the ``ins_*`` columns)::

    sahrs calibrate flight.csv --out cal.json [--previous old.json]

Ground swing, before first flight::

    sahrs calibrate --ground swing.csv --out cal.json [--field-ned N E D]

Prints the parameters with sigma, the residuals before and after, and the decision.
Exit status: 0 stored, 3 refused by the storage rule (reasons printed, the existing
file untouched), 2 user error (bad file, bad option).
"""

from __future__ import annotations

import sys

EXIT_STORED = 0
EXIT_REFUSED = 3


def register(subparsers) -> None:
    p = subparsers.add_parser(
        "calibrate",
        help="calibrate the magnetic detector from a flight (12 states) or a ground swing (4 DOF)",
        description=(
            "Calibrate the magnetic detector (paper section 5). In flight: the 12-state Kalman "
            "filter against the INS attitude and IGRF; the result is stored only if the storage "
            "rule accepts the flight, and is meant for the NEXT flight. With --ground: a 4-DOF "
            "least-squares fit (hard iron x1-x3 and the horizontal scale; --dof 9: all nine a level swing identifies) from a compass swing. "
            "Exit status 0 stored, 3 refused (the existing file stays), 2 user error."
        ),
    )
    p.add_argument("record", help="flight record CSV (docs/flight-record.md) with ins_* columns")
    p.add_argument("--out", required=True, help="calibration file to write (JSON); an existing one is kept as <out>.prev")
    p.add_argument("--previous", help="calibration in use (default: --out if it exists)")
    p.add_argument("--ground", action="store_true", help="the record is a ground swing: 4-DOF ground calibration")
    p.add_argument(
        "--dof", type=int, choices=(4, 9), default=4,
        help="ground calibration degrees of freedom: 4 (paper: x1-x3 and horizontal scale) or 9 "
        "(all a level swing identifies)",
    )
    p.add_argument("--date", help="flight date YYYY-MM-DD when the record has no decimal_year column")
    p.add_argument(
        "--field-ned", nargs=3, type=float, metavar=("N_NT", "E_NT", "D_NT"),
        help="surveyed local field (nT, NED) instead of IGRF (compass rose)",
    )
    p.add_argument("--name", help="flight/swing name for the provenance (default: the file name)")
    p.set_defaults(func=handler)


def _fmt_param(k, value, sigma):
    from sahrs.calibration.model import PARAM_NAMES

    if k < 3:
        return f"  {PARAM_NAMES[k]:<12} {value:+11.1f} nT   +- {sigma:8.1f} nT"
    return f"  {PARAM_NAMES[k]:<12} {value * 1e3:+11.3f} e-3  +- {sigma * 1e3:8.3f} e-3"


def _fmt_res(label, r):
    if r is None or r.n_samples == 0:
        return f"  {label:<18} (no samples)"
    x, y, z = r.rms_nT
    return f"  {label:<18} rms x {x:8.0f}  y {y:8.0f}  z {z:8.0f}  |b| {r.rms_norm_nT:8.0f}  max {r.max_norm_nT:8.0f} nT"


def handler(args) -> int:
    from pathlib import Path

    import numpy as np

    from sahrs.calibration import calibrate_inflight, ground_calibrate
    from sahrs.errors import InputError
    from sahrs.io.calfile import load_calibration, save_calibration
    from sahrs.io.record import read_record

    out = Path(args.out)
    if out.exists() and out.is_dir():
        raise InputError(f"--out is a folder: {out}")
    previous = None
    if args.previous:
        previous = load_calibration(args.previous)
    elif out.exists():
        previous = load_calibration(out)
    record = read_record(args.record, date=args.date)
    name = args.name or Path(args.record).name
    field = np.asarray(args.field_ned, float) if args.field_ned else None
    if args.ground:
        from sahrs.calibration import GroundSettings

        result = ground_calibrate(record, GroundSettings(dof=args.dof), field_n_nT=field, previous=previous, swing=name)
        title = f"ground calibration ({args.dof} degrees of freedom)"
    else:
        result = calibrate_inflight(record, previous, field_n_nT=field, flight=name)
        title = "in-flight calibration (12-state Kalman filter)"

    cal = result.calibration
    sig = np.sqrt(np.clip(np.diag(cal.covariance), 0, None))
    w = sys.stdout.write
    w(f"sahrs calibrate: {title}\n")
    w(f"  record {args.record}: {result.checks.get('duration_s', 0):.0f} s, "
      f"{cal.provenance.get('samples_used', 0)} of {cal.provenance.get('samples', 0)} samples used\n")
    w("parameters (b_m = b_r - x[1:3] - M b_r):\n")
    for k in range(12):
        w(_fmt_param(k, cal.params[k], sig[k]) + "\n")
    if args.ground:
        est = ", ".join(cal.provenance.get("estimated", ()))
        w(f"  estimated on the ground: {est}; the others stay 0 (their prior is in the covariance)\n")
        if "heading_misalignment_deg" in result.checks:
            w(f"  heading misalignment {result.checks['heading_misalignment_deg']:+.2f} deg "
              f"+- {result.checks['heading_misalignment_sigma_deg']:.2f} deg\n")
    ref = "surveyed field" if field is not None else "IGRF"
    w(f"residuals against {ref} in body axes (samples used):\n")
    w(_fmt_res("before (raw)", result.residuals_raw) + "\n")
    if result.residuals_previous is not None:
        w(_fmt_res("with previous", result.residuals_previous) + "\n")
    w(_fmt_res("after", result.residuals_after) + "\n")
    exc = result.excitation
    w(f"excitation: {exc.heading_sectors}/{exc.heading_sectors_total} heading sectors, "
      f"roll span {exc.roll_span_deg:.0f} deg, pitch span {exc.pitch_span_deg:.0f} deg\n")
    if result.stored:
        kept = save_calibration(out, cal)
        w(f"decision: STORED in {out}" + (f" (previous kept as {kept})" if kept else "") +
          "; use it from the next flight\n")
        return EXIT_STORED
    w("decision: NOT STORED, because:\n")
    for r in result.reasons:
        w(f"  - {r}\n")
    if out.exists():
        w(f"  {out} is unchanged (previous calibration stays in use)\n")
    elif previous is not None:
        w(f"  the previous calibration ({args.previous}) stays in use\n")
    else:
        w(f"  no calibration written ({out} not created)\n")
    return EXIT_REFUSED
