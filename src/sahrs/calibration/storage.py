"""The storage rule of the in-flight calibration (paper §5): decide whether to keep it.

The estimate (:func:`sahrs.calibration.calibrate_inflight`'s filter passes) is judged
here, separately: the flight long enough, the INS valid, the detector healthy, few
innovation failures, enough excitation, the parameters determined well enough and
plausible (:func:`sahrs.calibration.model.plausibility_problems`). Every failed check
gives one line of reasons; ``checks`` holds every measured value.
"""

from __future__ import annotations

import numpy as np

from sahrs.calibration import filter as _kf
from sahrs.calibration.model import N_PARAMS, PARAM_NAMES, plausibility_problems

__all__ = ["storage_rule", "predicted_field_sigma"]


def predicted_field_sigma(covariance, H) -> float:
    """Predicted rms length (nT) of the calibrated-reading error ``H dx`` over samples.

    ``sqrt(mean_k trace(H_k P H_k^T))`` for Jacobians ``H`` (K, 3, 12).
    """
    H = np.asarray(H, float)
    if H.ndim == 2:
        H = H[None]
    P = np.asarray(covariance, float)
    # trace(H P H^T) = sum_ij (H P)_ij H_ij
    tr = np.einsum("kij,jl,kil->k", H, P, H)
    return float(np.sqrt(np.mean(np.clip(tr, 0, None))))


def _runs(mask, t):
    """(start, stop) index pairs of True runs in mask, stop exclusive."""
    m = np.asarray(mask, bool)
    if not np.any(m):
        return []
    d = np.diff(np.r_[0, m.astype(np.int8), 0])
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts, stops))


def _longest_run_s(mask, t):
    best, where = 0.0, None
    n = len(t)
    for a, b in _runs(mask, t):
        t0 = t[a - 1] if a > 0 else t[a]
        t1 = t[b] if b < n else t[b - 1]
        if t1 - t0 > best:
            best, where = float(t1 - t0), float(t[a])
    return best, where


def _ins_checks(s, t, ins_valid, reasons, checks):
    ins_bad = ~ins_valid
    frac_ins = float(np.count_nonzero(ins_bad) / len(t))
    gap_ins, at_ins = _longest_run_s(ins_bad, t)
    checks.update(ins_invalid_fraction=frac_ins, ins_longest_gap_s=gap_ins)
    if frac_ins > s.max_ins_invalid_fraction:
        reasons.append(
            f"INS invalid {100 * frac_ins:.0f}% of the flight (max {100 * s.max_ins_invalid_fraction:.0f}%)"
        )
    elif gap_ins > s.max_ins_gap_s:
        reasons.append(f"INS invalid for {gap_ins:.0f} s in a row from t={at_ins:.0f} s (max {s.max_ins_gap_s:g} s)")


def _rejections(s, t, status, reasons, checks):
    failed = (status == _kf.CHI2) | (status == _kf.REOPENED)  # failed the gate (REOPENED: used anyway)
    processed = (status == _kf.USED) | failed
    n_proc = int(np.count_nonzero(processed))
    n_rej = int(np.count_nonzero(failed))
    frac_rej = n_rej / max(n_proc, 1)
    # runs of consecutive rejected readings (the detector may be slower than the frame)
    idx_proc = np.flatnonzero(processed)
    run_rej, at_rej = _longest_run_s(failed[idx_proc], t[idx_proc]) if idx_proc.size else (0.0, None)
    checks.update(rejected_fraction=frac_rej, longest_rejection_s=run_rej)
    if frac_rej > s.max_rejected_fraction:
        reasons.append(
            f"repeated innovation failures: {100 * frac_rej:.1f}% of the samples rejected by the chi-square gate "
            f"(max {100 * s.max_rejected_fraction:.0f}%)"
        )
    elif run_rej > s.max_rejection_run_s:
        reasons.append(
            f"repeated innovation failures: rejected for {run_rej:.1f} s in a row from t={at_rej:.0f} s "
            f"(max {s.max_rejection_run_s:g} s)"
        )


def _excitation_checks(s, exc, reasons, checks):
    checks.update(exc.to_dict())
    # Coverage: headings, or else the field's direction in body axes (what separates the
    # twelve parameters; a maneuvering flight turns it by rolling and looping as much as a
    # calm one by turning). The sigma bounds below apply in every case.
    if exc.heading_sectors < s.min_heading_sectors and exc.field_sectors < s.min_heading_sectors:
        reasons.append(
            f"insufficient heading coverage: {exc.heading_sectors} of {exc.heading_sectors_total} heading sectors "
            f"flown for >= {s.min_sector_dwell_s:g} s, and {exc.field_sectors} of the field's azimuth in body "
            f"axes (need {s.min_heading_sectors} of either)"
        )
    if exc.roll_span_deg < s.min_roll_span_deg:
        reasons.append(f"insufficient attitude excitation: roll span {exc.roll_span_deg:.1f} deg < {s.min_roll_span_deg:g} deg")
    if exc.pitch_span_deg < s.min_pitch_span_deg:
        reasons.append(
            f"insufficient attitude excitation: pitch span {exc.pitch_span_deg:.1f} deg < {s.min_pitch_span_deg:g} deg"
        )


def _sigma_checks(s, calibration, H_used, reasons, checks):
    sig = np.sqrt(np.clip(np.diag(calibration.covariance), 0, None))
    checks["sigma"] = sig.tolist()
    loose = []
    for k in range(N_PARAMS):
        bound = s.max_bias_sigma_nT if k < 3 else s.max_matrix_sigma
        if sig[k] > bound:
            loose.append(f"{PARAM_NAMES[k]} {sig[k]:.3g} > {bound:g}")
    if loose:
        reasons.append("parameters not determined well enough (sigma above bound): " + ", ".join(loose))
    field_sigma = predicted_field_sigma(calibration.covariance, H_used) if len(H_used) else float("inf")
    checks["field_sigma_nT"] = field_sigma
    if not field_sigma <= s.max_field_sigma_nT:
        reasons.append(
            f"calibrated field not determined well enough: predicted rms error {field_sigma:.0f} nT "
            f"> {s.max_field_sigma_nT:g} nT"
        )


def storage_rule(s, t, ins_valid, fault_problems, status, exc, calibration, H_used) -> tuple[list, dict]:
    """(reasons, checks) of the storage rule for the estimate ``calibration`` of a flight.

    ``s`` :class:`sahrs.calibration.CalibrationSettings`; ``t`` (N,) s; ``ins_valid`` (N,);
    ``fault_problems`` the detector-fault messages; ``status`` (N,) the filter's codes;
    ``exc`` the :class:`~sahrs.calibration.Excitation`; ``H_used`` (K, 3, 12) the Jacobians
    of the samples used. Stored when ``reasons`` is empty.
    """
    reasons: list[str] = []
    duration = float(t[-1] - t[0])
    checks: dict = {"duration_s": duration}
    if duration < s.min_duration_s:
        reasons.append(f"flight too short: {duration:.0f} s < {s.min_duration_s:.0f} s required")
    _ins_checks(s, t, ins_valid, reasons, checks)
    reasons.extend(fault_problems)
    checks["detector_fault"] = bool(fault_problems)
    _rejections(s, t, status, reasons, checks)
    _excitation_checks(s, exc, reasons, checks)
    _sigma_checks(s, calibration, H_used, reasons, checks)
    reasons.extend(plausibility_problems(calibration.params, s))
    return reasons, checks
