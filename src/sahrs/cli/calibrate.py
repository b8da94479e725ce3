"""``sahrs calibrate``: magnetic detector calibration (paper §5).

In flight (needs the ``ins_*`` columns)::

    sahrs calibrate flight.csv --out cal.json [--previous old.json]

Ground swing, before first flight::

    sahrs calibrate --ground swing.csv --out cal.json [--field-ned-nt N E D]

Prints the parameters with sigma, the residuals before and after, and the decision.
Exit status: 0 stored, 3 refused by the storage rule (reasons printed, the existing
file untouched), 2 user error (bad file, bad option).
"""

from __future__ import annotations

import sys

EXIT_STORED = 0
EXIT_REFUSED = 3


def register(subparsers) -> None:
    from sahrs.cli.options import add_deprecated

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
    p.add_argument("record", metavar="RECORD.csv", help="flight record CSV (docs/flight-record.md) with ins_* columns")
    p.add_argument("--out", required=True, metavar="CAL.json",
                   help="calibration file to write (JSON); an existing one is kept as <out>.prev")
    p.add_argument("--previous", metavar="CAL.json", help="calibration in use (default: --out if it exists)")
    p.add_argument("--ground", action="store_true", help="the record is a ground swing: 4-DOF ground calibration")
    p.add_argument(
        "--dof", type=int, choices=(4, 9), default=4,
        help="ground calibration degrees of freedom: 4 (paper: x1-x3 and horizontal scale) or 9 "
        "(all a level swing identifies)",
    )
    p.add_argument("--date", metavar="YYYY-MM-DD", help="flight date YYYY-MM-DD when the record has no decimal_year column")
    p.add_argument(
        "--field-ned-nt", dest="field_ned", nargs=3, type=float, metavar=("N", "E", "D"),
        help="surveyed local field (nT, NED) instead of IGRF (compass rose)",
    )
    add_deprecated(p, "--field-ned", "--field-ned-nt", dest="field_ned", nargs=3, type=float, metavar=("N", "E", "D"))
    p.add_argument("--name", metavar="NAME", help="flight/swing name for the provenance (default: the file name)")
    p.add_argument("--plot", metavar="FIGURE.png", help="also write a figure: residuals before/after, sigma convergence")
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


#: Plausible strength of a surveyed field, nT (the Earth's is 22,000-67,000 nT at the surface).
FIELD_STRENGTH_NT = (15_000.0, 80_000.0)


def _field_option(values):
    """``--field-ned-nt`` as a (3,) array in nT, or None; InputError if not a plausible field."""
    import numpy as np

    from sahrs.errors import InputError

    if values is None:
        return None
    field = np.asarray(values, float)
    if not np.all(np.isfinite(field)):
        raise InputError(f"--field-ned-nt must be three finite numbers (nT), got {' '.join(f'{v:g}' for v in values)}")
    strength = float(np.linalg.norm(field))
    lo, hi = FIELD_STRENGTH_NT
    if not lo <= strength <= hi:
        hint = ""
        for unit, factor in (("microtesla", 1e3), ("gauss", 1e5)):
            if lo <= strength * factor <= hi:
                hint = f" (it looks like {unit}: give nT, i.e. multiply by {factor:g})"
        raise InputError(
            f"--field-ned-nt strength {strength:.6g} nT is not a plausible geomagnetic field "
            f"({lo:.0f}-{hi:.0f} nT){hint}"
        )
    return field


def handler(args) -> int:
    from pathlib import Path

    import numpy as np

    from sahrs.calibration import calibrate_inflight, ground_calibrate
    from sahrs.errors import InputError
    from sahrs.io.atomic import check_output
    from sahrs.io.calfile import load_calibration, save_calibration
    from sahrs.io.record import read_record

    # Every output path and option is checked before the (long) calibration runs.
    out = check_output(args.out, inputs=(args.record,))
    if args.plot:
        check_output(args.plot, inputs=(args.record, args.out, args.previous), option="--plot")
    if args.dof != 4 and not args.ground:
        raise InputError("--dof is for the ground calibration: give --ground as well (in flight all 12 are estimated)")
    field = _field_option(args.field_ned)
    previous = None
    seen = out.read_bytes() if out.exists() else None  # stored only if --out still holds this at the end
    if args.previous:
        previous = load_calibration(args.previous)
    elif out.exists():
        previous = load_calibration(out)
    record = read_record(args.record, date=args.date)
    name = args.name or Path(args.record).name
    if args.ground:
        from sahrs.calibration import GroundSettings

        result = ground_calibrate(record, GroundSettings(dof=args.dof), field_n_nT=field, previous=previous, swing=name)
        title = f"ground calibration ({args.dof} degrees of freedom)"
    else:
        from threadpoolctl import threadpool_limits

        # One BLAS thread: with the other cores busy, OpenBLAS's threads wait for each
        # other and the potential-field solve's factorisations take tens of times longer
        # (docs/calibration.md).
        with threadpool_limits(1, user_api="blas"):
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
    fs = result.checks.get("field_sigma_nT")
    if fs is not None and np.isfinite(fs):
        w(f"predicted error of the calibrated reading (1 sigma, this flight's attitudes): {fs:.0f} nT\n")
    exc = result.excitation
    field_sec = f" ({exc.field_sectors} of the field's azimuth in body axes)" if exc.field_sectors is not None else ""
    w(f"excitation: {exc.heading_sectors}/{exc.heading_sectors_total} heading sectors{field_sec}, "
      f"roll span {exc.roll_span_deg:.0f} deg, pitch span {exc.pitch_span_deg:.0f} deg\n")
    nm = result.calibration.provenance.get("noise_model") or {}
    if nm.get("anomaly_states") and nm.get("anomaly_sigma_nT") is not None:
        how = "adapted to this flight's residual" if nm.get("pass") == 2 else "configured"
        w(f"noise model: crustal anomaly sigma {nm['anomaly_sigma_nT']:.0f} nT ({how})\n")
        pf = nm.get("potential_field")
        if isinstance(pf, dict):
            w(f"final solve: anomaly as a potential field ({pf['waves']} waves, "
              f"{pf['wavelength_km'][0]:g}-{pf['wavelength_km'][1]:g} km, vertical sigma {pf['vertical_sigma_nT']:.0f} nT; "
              f"{pf['samples']} samples)\n")
        elif isinstance(pf, str):
            w(f"final solve: {pf}; the sequential filter's estimate is kept\n")
    if args.plot:
        _write_plot(args.plot, record, result, field)
        w(f"figure written to {args.plot}\n")
    if result.stored:
        kept = save_calibration(out, cal, expected=seen, expect_current=True)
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


def _write_plot(path, record, result, field) -> None:
    """The calibration figure (:func:`sahrs.evaluation.calibration_plot.calibration_figure`) as PNG."""
    try:
        from sahrs.evaluation.calibration_plot import calibration_figure
    except ImportError:
        from sahrs.errors import InputError

        raise InputError("--plot needs matplotlib (pip install sahrs[plot])") from None
    from sahrs.io.atomic import atomic_write

    fig = calibration_figure(record, result, field)
    with atomic_write(path, "wb") as fh:
        fig.savefig(fh, format="png", dpi=110)
