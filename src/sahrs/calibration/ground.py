"""Ground calibration from a compass swing, before first flight (paper §5).

The aircraft stands level and is turned through headings; the INS (or a surveyed
compass rose) gives the attitude. From such a swing the stacked Jacobian of the
twelve-parameter model has rank 9, not 12 (docs/calibration.md, "Why four"): with
the vertical field constant in body axes, x6, x8 and x9 (the z-column of M times D)
are indistinguishable from the biases x3, x1, x2.

The paper's ground calibration has four degrees of freedom. Ours, chosen by the
observability and conditioning analysis of docs/calibration.md::

    theta = (x1, x2, x3, s)      x = T theta,  x4 = x5 = s

the three hard-iron biases (which absorb the aliased z-column terms at level) and
the horizontal isotropic scale ``s``. The heading misalignment (the antisymmetric
part of the horizontal block) is *not* chosen: against IGRF it is aliased with the
east component of the unknown site anomaly (``a_E / H`` ~ 1 deg) and with the INS
heading error, so a swing determines it no better than its prior; see the docs for
the figures. ``GroundSettings(dof=9)`` estimates all nine identifiable parameters
(our extension beyond the paper).

Parameters not estimated stay zero; their prior uncertainty, the site anomaly and the
INS attitude error are carried into the stored 12x12 covariance by linear propagation
("consider" covariance), so that the sigmas stay honest.

The estimate is robust least squares (samples with residuals beyond ``outlier_k``
robust sigmas are rejected, as the chi-square gate of the in-flight filter does),
with the same checks and the same file as in flight.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

import numpy as np

from sahrs.calibration.inflight import (
    CalibrationResult,
    CalibrationSettings,
    Excitation,
    _date_str,
    calibration_inputs,
    plausibility_problems,
)
from sahrs.calibration.model import N_PARAMS, PARAM_NAMES, Calibration, measurement_jacobian
from sahrs.calibration.reference import attitude_sensitivity, residual_stats
from sahrs.errors import InputError
from sahrs.rotation import euler_from_dcm
from sahrs.validation import check_settings

__all__ = ["GroundSettings", "ground_calibrate", "ground_transform", "GROUND_DOF", "GROUND_DOF_9"]

GROUND_DOF = ("x1_bias_x", "x2_bias_y", "x3_bias_z", "horizontal_scale")
"""The four ground degrees of freedom (paper §5): theta = (x1, x2, x3, s), x4 = x5 = s."""
GROUND_DOF_9 = ("x1_bias_x", "x2_bias_y", "x3_bias_z", "x4_scale_x", "x5_scale_y", "x7_M_xy", "x10_M_yx",
                "x11_M_zx", "x12_M_zy")
"""The extended ground calibration: all nine parameters a level swing identifies."""
_IDX_9 = (0, 1, 2, 3, 4, 6, 9, 10, 11)
_DEG = np.pi / 180.0


def ground_transform(dof: int = 4) -> np.ndarray:
    """T (12, dof): the twelve parameters from the ground degrees of freedom, x = T theta."""
    T = np.zeros((N_PARAMS, dof))
    if dof == 9:
        for j, k in enumerate(_IDX_9):
            T[k, j] = 1.0
        return T
    if dof != 4:
        raise ValueError(f"ground calibration has 4 or 9 degrees of freedom, not {dof}")
    T[0, 0] = T[1, 1] = T[2, 2] = 1.0
    T[3, 3] = T[4, 3] = 1.0  # x4 = x5 = s
    return T


def _complement(dof: int, s) -> tuple[np.ndarray, np.ndarray]:
    """U (12, 12 - dof) and the prior covariance of c, so that x = T theta + U c."""
    if dof == 9:
        U = np.zeros((N_PARAMS, 3))
        for j, k in enumerate((5, 7, 8)):  # x6, x8, x9
            U[k, j] = 1.0
        return U, np.diag([s.prior_scale_sigma**2, s.prior_misalign_sigma**2, s.prior_misalign_sigma**2])
    U = np.zeros((N_PARAMS, 8))
    U[3, 0], U[4, 0] = 1.0, -1.0  # anisotropic horizontal scale: x4 = s + c, x5 = s - c
    for j, k in enumerate((5, 6, 7, 8, 9, 10, 11)):
        U[k, 1 + j] = 1.0
    var = np.r_[s.prior_scale_sigma**2 / 2.0, s.prior_scale_sigma**2, np.full(6, s.prior_misalign_sigma**2)]
    return U, np.diag(var)


@dataclass(frozen=True)
class GroundSettings:
    """Ground-calibration tuning and checks (defaults in docs/calibration.md).

    ``dof``: 4 (paper; x1, x2, x3, horizontal scale) or 9 (all a level swing
    identifies). ``prior_scale_sigma``, ``prior_misalign_sigma``: uncertainty of the
    parameters not estimated (uncalibrated detector). ``sensor_noise_nT``;
    ``site_anomaly_sigma_nT``: unknown local anomaly when the reference is IGRF
    (``surveyed_field_sigma_nT`` when a surveyed field is given); ``ins_heading_sigma_deg``,
    ``ins_tilt_sigma_deg``: constant INS (or compass-rose) attitude errors.
    Checks: ``min_duration_s``, ``heading_sectors``/``min_heading_sectors``/
    ``min_sector_dwell_s``, ``max_tilt_deg`` (level ground), ``outlier_k``,
    ``max_rejected_fraction``, ``max_bias_sigma_nT`` and ``max_matrix_sigma`` (bounds
    on what the swing determines), ``max_ins_invalid_fraction``.
    """

    dof: int = 4
    prior_scale_sigma: float = 0.03
    prior_misalign_sigma: float = 0.02
    sensor_noise_nT: float = 50.0
    site_anomaly_sigma_nT: float = 300.0
    surveyed_field_sigma_nT: float = 30.0
    ins_heading_sigma_deg: float = 0.2
    ins_tilt_sigma_deg: float = 0.05
    min_duration_s: float = 60.0
    heading_sectors: int = 12
    min_heading_sectors: int = 8
    min_sector_dwell_s: float = 2.0
    max_tilt_deg: float = 5.0
    outlier_k: float = 5.0
    max_rejected_fraction: float = 0.05
    max_bias_sigma_nT: float = 600.0
    max_matrix_sigma: float = 0.03
    max_ins_invalid_fraction: float = 0.2

    def __post_init__(self):
        if self.dof not in (4, 9):
            raise InputError(f"ground calibration dof must be 4 (paper) or 9 (extended), got {self.dof}")
        check_settings(self, {f.name: ">=0" for f in fields(self) if f.name != "dof"} | dict.fromkeys(
            ("sensor_noise_nT", "outlier_k"), ">0") | {"heading_sectors": "count"})

    def to_dict(self) -> dict:
        return asdict(self)


def _reference_b(C_bn, field_n):
    return np.einsum("nji,nj->ni", C_bn, field_n)


def ground_calibrate(
    record,
    settings: GroundSettings | None = None,
    *,
    field_n_nT=None,
    previous: Calibration | None = None,
    plausibility: CalibrationSettings | None = None,
    swing: str | None = None,
) -> CalibrationResult:
    """4-DOF ground calibration from a swing record.

    Parameters
    ----------
    record : FlightRecord
        Raw detector readings and the attitude (``ins``: INS or compass-rose headings
        with the aircraft level) at the site's position and date.
    settings : GroundSettings, optional
    field_n_nT : array_like, shape (3,), optional
        Surveyed local field at the compass rose (NED, nT); IGRF otherwise.
    previous : Calibration, optional
        The calibration that stays if this one is refused (reported only).
    plausibility : CalibrationSettings, optional
        Bounds for the plausibility check (shared with the in-flight rule).
    swing : str, optional
        Name for the provenance.

    Returns
    -------
    CalibrationResult
        ``calibration.kind == "ground"``; ``trace`` is None.
    """
    s = settings or GroundSettings()
    sensors = record.sensors
    n = len(sensors)
    t, mag, C_bn, ins_valid, field_n, have, fault, fault_problems = calibration_inputs(
        record, field_n_nT, plausibility, min_samples=10, what="swing record"
    )
    ok = have & ~fault & ins_valid
    ref_b = _reference_b(C_bn, field_n)
    y = mag - ref_b
    H = measurement_jacobian(np.where(have[:, None], mag, 0.0))
    T = ground_transform(s.dof)
    A_all = H @ T  # (N, 3, dof)
    theta, use = _robust_fit(A_all, y, ok, s)
    n_use = int(np.count_nonzero(use))
    x = T @ theta
    sa = s.surveyed_field_sigma_nT if field_n_nT is not None else s.site_anomaly_sigma_nT
    cov, cov_theta = _covariance(A_all, H, T, C_bn[use], field_n[use], use, sa, s)

    cal = Calibration(params=x, covariance=cov, kind="ground", provenance={})
    res_raw = residual_stats(y, use)
    res_after = residual_stats(cal.apply(mag) - ref_b, use)
    res_prev = residual_stats(previous.apply(mag) - ref_b, use) if previous is not None else None
    exc, tilt = _excitation(t, C_bn, use, s)

    duration = float(t[-1] - t[0])
    n_ok = int(np.count_nonzero(ok))
    checks: dict = {"duration_s": duration, "ins_invalid_fraction": float(np.count_nonzero(~ins_valid) / n),
                    "max_tilt_deg": tilt, "rejected_fraction": (n_ok - n_use) / max(n_ok, 1)}
    reasons = _swing_problems(checks, exc, fault_problems, s)
    checks.update(exc.to_dict())
    reasons += _sigma_problems(checks, x, T, cov, cov_theta, s)
    reasons.extend(plausibility_problems(x, plausibility))
    provenance = _provenance(record, swing, s, (have, fault, ins_valid, ok, use), field_n_nT is not None,
                             checks, res_raw, res_after, exc)
    cal = Calibration(params=x, covariance=cov, kind="ground", provenance=provenance)
    return CalibrationResult(
        calibration=cal,
        stored=not reasons,
        reasons=tuple(reasons),
        previous=previous,
        residuals_raw=res_raw,
        residuals_previous=res_prev,
        residuals_after=res_after,
        excitation=exc,
        trace=None,
        checks=checks,
    )


def _provenance(record, swing, s: GroundSettings, masks, surveyed: bool, checks, res_raw, res_after, exc) -> dict:
    """What the calibration was made from; ``masks`` = (have, fault, ins_valid, ok, use)."""
    have, fault, ins_valid, ok, use = masks
    n_use = int(np.count_nonzero(use))
    n_ok = int(np.count_nonzero(ok))
    status_counts = {
        "used": n_use,
        "no_sample": int(np.count_nonzero(~have)),
        "ins_invalid": int(np.count_nonzero(have & ~fault & ~ins_valid)),
        "fault": int(np.count_nonzero(have & fault)),
        "outlier": n_ok - n_use,
    }
    provenance = {
        "method": (
            "ground swing, 4-DOF least squares (x1, x2, x3, horizontal scale; paper section 5)"
            if s.dof == 4
            else "ground swing, extended 9-DOF least squares (all a level swing identifies)"
        ),
        "flight": str(swing or record.meta.get("name") or record.meta.get("source") or "unnamed swing"),
        "flight_date": _date_str(record.sensors),
        "duration_s": checks["duration_s"],
        "samples": len(record.sensors),
        "samples_used": n_use,
        "status_counts": status_counts,
        "reference": "surveyed field" if surveyed else "IGRF",
        "dof": s.dof,
        "estimated": list(GROUND_DOF if s.dof == 4 else GROUND_DOF_9),
        "estimated_sigma": list(checks["sigma_estimated"]),
        "residuals_raw": res_raw.to_dict(),
        "residuals_after": res_after.to_dict(),
        "excitation": exc.to_dict(),
        "settings": s.to_dict(),
    }
    return provenance


def _robust_fit(A_all, y, ok, s: GroundSettings):
    """(theta (dof,), samples used (N,) bool): least squares, iteratively reweighted with
    hard rejection of the samples whose residual is beyond ``outlier_k`` robust sigmas."""
    dof = A_all.shape[2]
    use = ok.copy()
    theta = np.zeros(dof)
    for _ in range(8):
        if np.count_nonzero(use) < 10:
            break
        A = A_all[use].reshape(-1, dof)
        b = y[use].reshape(-1)
        theta, *_ = np.linalg.lstsq(A, b, rcond=None)
        r = y - np.einsum("nij,j->ni", A_all, theta)
        rn = np.linalg.norm(r, axis=1)
        med = np.median(rn[ok]) if np.any(ok) else 0.0
        sigma_r = max(1.4826 * np.median(np.abs(rn[ok] - med)) + med / 1.5, s.sensor_noise_nT)
        new_use = ok & (rn <= med + s.outlier_k * sigma_r)
        if np.array_equal(new_use, use):
            break
        use = new_use
    return theta, use


def _covariance(A_all, H, T, C_bn, field_n, use, sa: float, s: GroundSettings):
    """(covariance of the 12 parameters, of the estimated ``dof``): white noise, a constant
    site anomaly of 1-sigma ``sa`` (nT), constant INS attitude errors and the parameters
    not estimated (consider covariance), propagated linearly; NaN with under 10 samples.
    ``C_bn`` and ``field_n`` are of the samples used."""
    dof = A_all.shape[2]
    if np.count_nonzero(use) < 10:
        return np.full((N_PARAMS, N_PARAMS), np.nan), np.full((dof, dof), np.nan)
    A = A_all[use].reshape(-1, dof)
    AtA_inv = np.linalg.inv(A.T @ A)
    G = AtA_inv @ A.T  # theta error = G e (e stacked residual errors)
    cov_theta = s.sensor_noise_nT**2 * AtA_inv
    # constant NED anomaly a: e_k = -C_nb,k a
    Ca = -np.swapaxes(C_bn, 1, 2).reshape(-1, 3)
    Ga = G @ Ca
    cov_theta += sa**2 * Ga @ Ga.T
    # constant INS attitude errors: e_k = -d(C_nb f)/d(angle) * err
    D = attitude_sensitivity(C_bn, field_n)
    for which, sig in ((0, s.ins_tilt_sigma_deg), (1, s.ins_tilt_sigma_deg), (2, s.ins_heading_sigma_deg)):
        g = G @ (-D[:, :, which].reshape(-1))
        cov_theta += (sig * _DEG) ** 2 * np.outer(g, g)
    U, Sc = _complement(dof, s)
    HU = (H[use] @ U).reshape(-1, U.shape[1])
    Bc = T @ (G @ HU) - U  # x_hat - x = Bc c + T (G e)
    cov = Bc @ Sc @ Bc.T + T @ cov_theta @ T.T
    return 0.5 * (cov + cov.T), cov_theta


def _excitation(t, C_bn, use, s: GroundSettings):
    """(heading sectors held and attitude spread of the samples used, their largest tilt in deg)."""
    n_use = int(np.count_nonzero(use))
    roll, pitch, heading = euler_from_dcm(C_bn)
    dt = np.r_[0.0, np.diff(t)]
    sector = np.floor(np.mod(heading, 2 * np.pi) / (2 * np.pi / s.heading_sectors)).astype(int) % s.heading_sectors
    dwell = np.bincount(sector[use], weights=dt[use], minlength=s.heading_sectors) if n_use else np.zeros(s.heading_sectors)
    n_sec = int(np.count_nonzero(dwell >= s.min_sector_dwell_s))
    r_deg = roll[use] / _DEG if n_use else np.zeros(1)
    p_deg = pitch[use] / _DEG if n_use else np.zeros(1)
    exc = Excitation(n_sec, s.heading_sectors, float(np.ptp(r_deg)), float(np.ptp(p_deg)))
    return exc, float(np.max(np.hypot(r_deg, p_deg))) if n_use else 0.0


def _swing_problems(checks: dict, exc: Excitation, fault_problems, s: GroundSettings) -> list[str]:
    """Why the swing itself does not qualify: too short, INS invalid, sensor faults, not
    level, too many outliers, too few heading sectors."""
    reasons: list[str] = []
    duration, frac_ins = checks["duration_s"], checks["ins_invalid_fraction"]
    tilt, frac_rej = checks["max_tilt_deg"], checks["rejected_fraction"]
    if duration < s.min_duration_s:
        reasons.append(f"swing too short: {duration:.0f} s < {s.min_duration_s:.0f} s required")
    if frac_ins > s.max_ins_invalid_fraction:
        reasons.append(f"INS invalid {100 * frac_ins:.0f}% of the swing (max {100 * s.max_ins_invalid_fraction:.0f}%)")
    reasons.extend(fault_problems)
    if tilt > s.max_tilt_deg:
        reasons.append(f"aircraft not level: tilt up to {tilt:.1f} deg > {s.max_tilt_deg:g} deg (a ground swing is level)")
    if frac_rej > s.max_rejected_fraction:
        reasons.append(
            f"repeated innovation failures: {100 * frac_rej:.1f}% of the samples rejected as outliers "
            f"(max {100 * s.max_rejected_fraction:.0f}%)"
        )
    if exc.heading_sectors < s.min_heading_sectors:
        reasons.append(
            f"insufficient heading coverage: {exc.heading_sectors} of {s.heading_sectors} heading sectors held for "
            f">= {s.min_sector_dwell_s:g} s (need {s.min_heading_sectors})"
        )
    return reasons


def _sigma_problems(checks: dict, x, T, cov, cov_theta, s: GroundSettings) -> list[str]:
    """The sigmas into ``checks``; the parameters not determined well enough.

    Sigma bounds apply to what the swing determines (the four combinations, from
    noise, site anomaly and INS error); the stored covariance adds the prior of the
    eight parameters the swing cannot see."""
    dof = s.dof
    sig = np.sqrt(np.clip(np.diag(cov), 0, None)) if np.all(np.isfinite(cov)) else np.full(N_PARAMS, np.inf)
    sig_theta = np.sqrt(np.clip(np.diag(cov_theta), 0, None)) if np.all(np.isfinite(cov_theta)) else np.full(4, np.inf)
    checks["sigma"] = sig.tolist()
    checks["sigma_estimated"] = sig_theta.tolist()
    Cd = T @ cov_theta @ T.T if np.all(np.isfinite(cov_theta)) else np.full((N_PARAMS, N_PARAMS), np.inf)
    sig_det = np.sqrt(np.clip(np.diag(Cd), 0, None))
    if dof == 9:  # heading misalignment (antisymmetric part of the horizontal block)
        sig_delta = float(np.sqrt(max((Cd[6, 6] + Cd[9, 9] - 2 * Cd[6, 9]) / 4.0, 0.0))) if np.all(np.isfinite(Cd)) else np.inf
        checks["heading_misalignment_deg"] = float((x[6] - x[9]) / 2.0) / _DEG
        checks["heading_misalignment_sigma_deg"] = sig_delta / _DEG
    loose = [
        f"{PARAM_NAMES[k]} {sig_det[k]:.3g} nT > {s.max_bias_sigma_nT:g} nT"
        for k in range(3)
        if not sig_det[k] <= s.max_bias_sigma_nT
    ]
    names = GROUND_DOF if dof == 4 else GROUND_DOF_9
    for k in range(3, dof):
        if not sig_theta[k] <= s.max_matrix_sigma:
            loose.append(f"{names[k]} {sig_theta[k]:.3g} > {s.max_matrix_sigma:g}")
    if loose:
        return ["parameters not determined well enough (sigma above bound): " + ", ".join(loose)]
    return []
