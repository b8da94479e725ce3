"""Attitude-free magnetometer fits of one flight's own raw readings (``sahrs replay``).

:func:`fit_mag_sphere` fits the readings to a sphere or an ellipsoid scaled to the IGRF
strength; :func:`fit_mag_interference` regresses out the interference that follows the
motor current (with its covariance; :func:`interference_problems` refuses a fit that is
not significant or not plausible). Neither uses any attitude, so a replayed estimator stays independent of
the reference it is compared against. Bad input raises :class:`sahrs.errors.InputError`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sahrs.errors import InputError

__all__ = ["fit_mag_sphere", "fit_mag_interference", "InterferenceFit", "interference_problems"]


def fit_mag_sphere(mag_b_nT, field_strength_nT: float, *, kind: str = "sphere", trim_iterations: int = 5):
    """Attitude-free magnetometer calibration from the raw readings of one flight.

    Fits the readings to a sphere (hard-iron bias + one scale: 4 parameters, the
    degrees of freedom of the paper's ground calibration) or to an ellipsoid (bias +
    symmetric soft-iron matrix: 9 parameters), scaled so that the calibrated strength
    equals ``field_strength_nT`` (IGRF). It uses **no attitude at all**, so the
    replayed estimator stays independent of the reference it is compared against.

    Parameters
    ----------
    mag_b_nT : ndarray (N, 3)
        Raw readings (NaN rows ignored).
    field_strength_nT : float
        Local total intensity F (nT).
    kind : {"sphere", "ellipsoid"}
    trim_iterations : int
        Refits that drop samples whose fitted strength is more than 3 scaled median
        absolute deviations from the median (magnetic disturbances); 0: plain fit.

    Returns
    -------
    sahrs.calibration.model.Calibration
        ``kind="ground"``, with ``params`` in the paper's x1..x12 layout
        (``b_m = b_r - x1..3 - M b_r``) and provenance giving the fit residual.
    """
    from sahrs.calibration.model import Calibration, params_from_matrix

    b_all = np.asarray(mag_b_nT, dtype=float)
    b_all = b_all[np.all(np.isfinite(b_all), axis=1)]
    if b_all.shape[0] < 20:
        raise InputError(f"magnetometer fit needs at least 20 samples, got {b_all.shape[0]}")
    if kind not in ("sphere", "ellipsoid"):
        raise ValueError(f"kind must be 'sphere' or 'ellipsoid', got {kind!r}")
    # Robust: refit without the samples whose calibrated strength is an outlier
    # (> 3 scaled MADs): magnetic disturbances (motor current at launch) would
    # otherwise pull the fit. Still attitude-free.
    keep = np.ones(b_all.shape[0], dtype=bool)
    for _ in range(trim_iterations + 1):
        c, W = _fit_once(b_all[keep], field_strength_nT, kind)
        strength = np.linalg.norm((b_all - c) @ W.T, axis=1)
        dev = strength - np.median(strength[keep])
        mad = 1.4826 * np.median(np.abs(dev[keep]))
        new_keep = np.abs(dev) <= 3.0 * max(mad, 1e-3 * field_strength_nT)
        if np.array_equal(new_keep, keep) or new_keep.sum() < 20:
            break
        keep = new_keep
    b = b_all[keep]
    # b_m = W (b_r - c) = b_r - W c - (I - W) b_r
    params = params_from_matrix(W @ c, np.eye(3) - W)
    resid = np.linalg.norm((b - c) @ W.T, axis=1) - field_strength_nT
    cov = np.diag(np.r_[np.full(3, max(float(np.std(resid)), 1.0) ** 2), np.full(9, 0.01**2)])
    prov = {
        "method": f"attitude-free robust {kind} fit of the flight's own raw magnetometer readings",
        "samples": int(b_all.shape[0]),
        "samples_used": int(b.shape[0]),
        "field_strength_nT": float(field_strength_nT),
        "residual_rms_nT": float(np.sqrt(np.mean(resid**2))),
        "center_nT": [float(v) for v in c],
    }
    return Calibration(params=params, covariance=cov, kind="ground", provenance=prov)


def _fit_once(b, field_strength_nT, kind):
    """Centre c (3,) and matrix W (3, 3) with |W (b - c)| ~ field_strength_nT."""
    if kind == "sphere":
        A = np.column_stack([2.0 * b, np.ones(len(b))])
        sol, *_ = np.linalg.lstsq(A, np.sum(b * b, axis=1), rcond=None)
        c = sol[:3]
        radius = float(np.sqrt(sol[3] + c @ c))
        W = np.eye(3) * (field_strength_nT / radius)
    elif kind == "ellipsoid":
        x, y, z = b.T
        D = np.column_stack([x * x, y * y, z * z, 2 * x * y, 2 * x * z, 2 * y * z, 2 * x, 2 * y, 2 * z])
        sol, *_ = np.linalg.lstsq(D, np.ones(len(b)), rcond=None)
        Q = np.array([[sol[0], sol[3], sol[4]], [sol[3], sol[1], sol[5]], [sol[4], sol[5], sol[2]]])
        try:
            c = -np.linalg.solve(Q, sol[6:9])
        except np.linalg.LinAlgError:
            raise InputError("magnetometer ellipsoid fit is singular (too little attitude variety)") from None
        k = 1.0 + c @ Q @ c
        S = Q / k
        w, V = np.linalg.eigh(S)
        if np.any(w <= 0) or w.max() / w.min() > 4.0:
            raise InputError(
                "magnetometer ellipsoid fit is ill-conditioned (too little attitude variety); use the sphere fit"
            )
        W = V @ np.diag(np.sqrt(w) * field_strength_nT) @ V.T
    return c, W


@dataclass(frozen=True)
class InterferenceFit:
    """The motor-following magnetic interference of one flight (:func:`fit_mag_interference`).

    ``k_nT`` (3,) is nT per unit of the motor signal (A, or throttle 0-1) in body axes,
    ``k_cov_nT2`` (3, 3) its covariance, ``signal_mean`` the signal's mean over the samples
    used (the interference is ``k (I - signal_mean)``: a constant part is the hard iron),
    ``corrected`` the readings with it removed, ``before_nT`` / ``after_nT`` the strength
    residual (rms) before and after, ``samples`` the samples used and ``effective_samples``
    their number corrected for the residual's correlation (what ``k_cov_nT2`` rests on).
    """

    k_nT: np.ndarray
    k_cov_nT2: np.ndarray
    signal_mean: float
    corrected: np.ndarray
    before_nT: float
    after_nT: float
    samples: int
    effective_samples: float

    @property
    def k_sigma_nT(self) -> np.ndarray:
        """1-sigma of each component of ``k_nT``."""
        return np.sqrt(np.clip(np.diag(self.k_cov_nT2), 0.0, None))

    def significance(self) -> float:
        """``k' C^-1 k``: chi-square with 3 degrees of freedom when there is no interference."""
        try:
            return float(self.k_nT @ np.linalg.solve(self.k_cov_nT2, self.k_nT))
        except np.linalg.LinAlgError:
            return 0.0

    def uncertainty_nT(self, signal) -> np.ndarray:
        """1-sigma per axis (N,) of the correction at each signal value: the propagated
        ``k`` covariance, ``|I - mean| sqrt(trace(C) / 3)``."""
        dev = np.asarray(signal, dtype=float) - self.signal_mean
        return np.abs(dev) * float(np.sqrt(max(np.trace(self.k_cov_nT2), 0.0) / 3.0))


#: ArduPilot's compassmot calls an interference above 60 % of the Earth field at full
#: throttle unacceptable (the magnetometer must be moved): a fitted ``k`` implying more over
#: the flight's own signal range is refused as implausible.
INTERFERENCE_MAX_SHARE = 0.6
#: 99 % point of chi-square with 3 degrees of freedom: below it ``k`` is not told from 0.
INTERFERENCE_CHI2_3DOF_99 = 11.345


def interference_problems(fit: InterferenceFit, signal, field_strength_nT: float) -> list[str]:
    """Why ``fit`` must not be applied (empty: plausible and significant).

    * not significant: ``k' C^-1 k`` below the 99 % point of chi-square(3) (the regression
      does not tell ``k`` from zero);
    * implausible: ``|k| * max|I - mean I|`` above :data:`INTERFERENCE_MAX_SHARE` of the
      Earth field (a magnetometer that disturbed is no magnetometer).
    """
    sig = np.asarray(signal, dtype=float)
    sig = sig[np.isfinite(sig)]
    out = []
    chi2 = fit.significance()
    if chi2 < INTERFERENCE_CHI2_3DOF_99:
        out.append(f"not significant (k' C^-1 k = {chi2:.1f} < {INTERFERENCE_CHI2_3DOF_99:g})")
    span = float(np.max(np.abs(sig - fit.signal_mean))) if sig.size else 0.0
    share = float(np.linalg.norm(fit.k_nT)) * span / float(field_strength_nT)
    if share > INTERFERENCE_MAX_SHARE:
        out.append(f"implausible: {100 * share:.0f} % of the Earth field over the signal's range "
                   f"(more than {100 * INTERFERENCE_MAX_SHARE:.0f} %)")  # fmt: skip
    return out


def _effective_samples(resid) -> float:
    """Samples corrected for correlation: ``N (1 - r1) / (1 + r1)`` with ``r1`` the lag-1
    autocorrelation of the residual (an AR(1) residual), at least 1."""
    e = np.asarray(resid, dtype=float) - np.mean(resid)
    n = e.size
    den = float(e @ e)
    r1 = float(e[1:] @ e[:-1]) / den if n > 2 and den > 0 else 0.0
    r1 = min(max(r1, 0.0), 0.999)
    return max(1.0, n * (1.0 - r1) / (1.0 + r1))


def fit_mag_interference(mag_b_nT, motor, field_strength_nT: float, *, iterations: int = 30) -> InterferenceFit:
    """Magnetic interference that follows the motor current, regressed out attitude-free.

    Model (ArduPilot's COMPASS_MOT compensation, ``mag_b -= k I``): ``b_raw = b_earth + c +
    k (I - mean I)`` with ``I`` the logged motor signal (battery current in A, or throttle
    0-1) and ``k`` (3,) nT per unit in body axes. Without attitude the Earth field's
    direction in body axes is unknown, but its strength is not: with ``d = b - c`` and
    ``u = d / |d|``, to first order ``|d| - R = u . k (I - mean I) + e``, one linear
    equation in ``k`` per sample. ``k`` is their least-squares solution, the readings are
    corrected, the sphere (``c``, ``R``) refitted and ``k`` solved again, until it changes
    by less than 0.1 % (at most ``iterations`` times). As the attitude turns ``u`` around,
    all three components are observed. The covariance is ``s^2 (A' A)^-1`` with ``s`` the
    rms strength residual, inflated by ``N / N_eff`` for the residual's correlation.

    Returns
    -------
    InterferenceFit
    """
    b = np.asarray(mag_b_nT, dtype=float)
    m = np.asarray(motor, dtype=float)
    ok = np.all(np.isfinite(b), axis=1) & np.isfinite(m)
    if np.count_nonzero(ok) < 20:
        raise InputError("magnetometer interference fit needs at least 20 samples with the motor signal")
    mean = float(np.mean(m[ok]))
    mc = np.where(np.isfinite(m), m - mean, 0.0)

    def sphere(bb):
        c, W = _fit_once(bb[ok], field_strength_nT, "sphere")
        d = bb[ok] - c
        radius = field_strength_nT / W[0, 0]
        return radius, d, np.linalg.norm(d, axis=1)

    radius, d, norm = sphere(b)
    scale = field_strength_nT / radius  # residuals in calibrated (IGRF-scaled) nT
    before = float(np.sqrt(np.mean((norm - radius) ** 2)) * scale)
    k = np.zeros(3)
    corrected = b
    A = np.zeros((int(np.count_nonzero(ok)), 3))
    for _ in range(iterations):
        # |b - k mc - c| - R ~ (|d| - R) - u . dk mc  with d = b - k mc - c: solve for dk
        A = (d / norm[:, None]) * mc[ok][:, None]
        step, *_ = np.linalg.lstsq(A, norm - radius, rcond=None)
        k = k + step
        corrected = b - np.outer(mc, k)
        radius, d, norm = sphere(corrected)
        if np.linalg.norm(step) <= 1e-3 * max(np.linalg.norm(k), 1e-9):
            break
    resid = norm - radius
    after = float(np.sqrt(np.mean(resid**2)) * (field_strength_nT / radius))
    n_eff = _effective_samples(resid)
    try:
        cov = float(np.mean(resid**2)) * np.linalg.inv(A.T @ A) * (resid.size / n_eff)
    except np.linalg.LinAlgError:
        cov = np.full((3, 3), np.inf)
    return InterferenceFit(k_nT=k, k_cov_nT2=cov, signal_mean=mean, corrected=corrected, before_nT=before,
                           after_nT=after, samples=int(resid.size), effective_samples=float(n_eff))  # fmt: skip
