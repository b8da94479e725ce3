"""The figure of ``sahrs calibrate --plot``: residual against the reference field before and
after the calibration, and the filter's convergence (in flight) or the residual against
heading (ground). matplotlib, off-screen (no pyplot state).
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure

from sahrs.calibration.model import PARAM_NAMES
from sahrs.calibration.reference import ins_attitude, reference_field_n
from sahrs.rotation import euler_from_dcm

__all__ = ["calibration_figure"]


def calibration_figure(record, result, field=None) -> Figure:
    """Residual length against the reference before/after, and the sigma convergence
    (in flight) or the residual against heading (ground) of a CalibrationResult."""
    s = record.sensors
    n = len(s)
    C_bn, valid = ins_attitude(record.ins, n)
    ref_b = np.einsum("nji,nj->ni", C_bn, reference_field_n(s, field))
    mag = np.asarray(s.mag_b_nT, float)
    ok = np.all(np.isfinite(mag), axis=1) & valid
    t = np.asarray(s.time_s, float)[ok]
    raw = np.linalg.norm(mag[ok] - ref_b[ok], axis=1)
    after = np.linalg.norm(result.calibration.apply(mag[ok]) - ref_b[ok], axis=1)
    fig = Figure(figsize=(9, 7), layout="constrained")
    ax1, ax2 = fig.subplots(2, 1)
    ax1.plot(t, raw, lw=0.6, color="tab:red", label="raw")
    ax1.plot(t, after, lw=0.6, color="tab:blue", label="calibrated")
    ax1.set_yscale("log")
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("|reading - reference| (nT)")
    ax1.set_title("residual against the reference field, body axes")
    ax1.legend(loc="upper right")
    if result.trace is not None:
        tr = result.trace
        lines = []
        for k in range(3):
            lines += ax2.plot(tr.time_s, tr.sigma[:, k], lw=1.0, label=f"{PARAM_NAMES[k]} (nT)")
        for k in range(3, 12):
            lines += ax2.plot(tr.time_s, tr.sigma[:, k] * 1e4, lw=0.7, ls="--", label=f"{PARAM_NAMES[k]} (1e-4)")
        title = "convergence of the twelve parameters (sequential filter)"
        if isinstance((result.calibration.provenance.get("noise_model") or {}).get("potential_field"), dict):
            # the stored sigmas come from the final potential-field solve: one marker each
            # at the end, in the colour of its parameter's line
            sig = np.sqrt(np.diag(result.calibration.covariance)) * np.r_[np.ones(3), np.full(9, 1e4)]
            t_end = tr.time_s[-1] + 0.02 * (tr.time_s[-1] - tr.time_s[0])
            for k, line in enumerate(lines):
                ax2.plot([t_end], [sig[k]], "o", ms=4, color=line.get_color())
            title += "; dots: the stored sigmas (potential-field solve)"
        ax2.set_yscale("log")
        ax2.set_xlabel("time (s)")
        ax2.set_ylabel("1-sigma")
        ax2.set_title(title, fontsize=9)
        ax2.legend(ncol=4, fontsize=7, loc="upper right")
    else:
        heading = np.degrees(np.mod(euler_from_dcm(C_bn[ok])[2], 2 * np.pi))
        ax2.plot(heading, raw, ".", ms=1.5, color="tab:red", label="raw")
        ax2.plot(heading, after, ".", ms=1.5, color="tab:blue", label="calibrated")
        ax2.set_yscale("log")
        ax2.set_xlabel("heading (deg)")
        ax2.set_ylabel("|reading - reference| (nT)")
        ax2.set_title("ground swing: residual against heading")
        ax2.legend(loc="upper right")
    decision = "stored" if result.stored else "NOT stored: " + "; ".join(result.reasons)[:120]
    fig.suptitle(f"sahrs calibrate ({result.calibration.kind}): {decision}", fontsize=9)
    return fig
