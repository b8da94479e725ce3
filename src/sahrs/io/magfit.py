"""Attitude-free magnetometer fits of one flight's own raw readings (``sahrs replay``).

:func:`fit_mag_sphere` fits the readings to a sphere or an ellipsoid scaled to the IGRF
strength; :func:`fit_mag_interference` regresses out the interference that follows the
motor current. Neither uses any attitude, so a replayed estimator stays independent of
the reference it is compared against. Bad input raises :class:`sahrs.errors.InputError`.
"""

from __future__ import annotations

import numpy as np

from sahrs.errors import InputError

__all__ = ["fit_mag_sphere", "fit_mag_interference"]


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


def fit_mag_interference(mag_b_nT, motor, field_strength_nT: float, *, iterations: int = 30):
    """Magnetic interference that follows the motor current, regressed out attitude-free.

    Model: ``b_raw = b_earth + c + k (I - mean I)`` with ``I`` the logged motor signal
    (battery current in A, or throttle) and ``k`` (3,) nT per unit. Without attitude the
    Earth field's direction in body axes is unknown, but its strength is not: each
    sample's deviation from the fitted sphere (centre ``c``, radius scaled to
    ``field_strength_nT``), taken along its radial direction, is regressed on the
    centred motor signal; the readings are corrected and the sphere refitted, a few
    times (at most ``iterations``, until ``k`` changes by less than 0.1 %).

    Returns
    -------
    (k (3,), corrected readings (N, 3), residual rms before, after) in nT
    """
    b = np.asarray(mag_b_nT, dtype=float)
    m = np.asarray(motor, dtype=float)
    ok = np.all(np.isfinite(b), axis=1) & np.isfinite(m)
    if np.count_nonzero(ok) < 20:
        raise InputError("magnetometer interference fit needs at least 20 samples with the motor signal")
    mc = m - np.mean(m[ok])
    k = np.zeros(3)

    def residual(bb):
        c, W = _fit_once(bb[ok], field_strength_nT, "sphere")
        d = bb[ok] - c
        radius = field_strength_nT / W[0, 0]
        norm = np.linalg.norm(d, axis=1)
        return c, radius, d, norm

    c, radius, d, norm = residual(b)
    before = float(np.sqrt(np.mean((norm - radius) ** 2)) * field_strength_nT / radius)
    corrected = b
    for _ in range(iterations):
        # radial deviation vectors of the current readings from the sphere
        r = (norm - radius)[:, None] * d / norm[:, None]
        step = (r.T @ mc[ok]) / float(mc[ok] @ mc[ok])
        k = k + step
        corrected = b - np.outer(np.where(np.isfinite(mc), mc, 0.0), k)
        c, radius, d, norm = residual(corrected)
        if np.linalg.norm(step) <= 1e-3 * np.linalg.norm(k):
            break
    after = float(np.sqrt(np.mean((norm - radius) ** 2)) * field_strength_nT / radius)
    return k, corrected, before, after
