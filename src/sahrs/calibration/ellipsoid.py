"""A standard ellipsoid fit of raw magnetometer readings (for comparison only).

The usual attitude-free calibration of hobby AHRS: fit the quadric
``b^T Q b + 2 u^T b = 1`` to the raw readings by least squares, take the centre
``c = -Q^-1 u`` as hard iron and the symmetric square root of the normalized shape
matrix as soft iron, and scale to the field magnitude::

    b_m = W (b_r - c),   W = |F| sqrtm(Q / (1 + c^T Q c))

In the paper's model this is ``M = I - W``, ``x[0:3] = W c``. It needs no attitude
reference but cannot see a rotation of the detector (W is symmetric), and it fits
the magnitude only: docs/calibration.md compares it with the 12-state filter.
"""

from __future__ import annotations

import numpy as np

from sahrs.calibration.model import N_PARAMS, Calibration, params_from_matrix
from sahrs.errors import CalibrationError

__all__ = ["ellipsoid_fit"]


def ellipsoid_fit(mag_raw_nT, field_magnitude_nT: float, shape: str = "full") -> Calibration:
    """Ellipsoid-fit calibration of raw readings (N, 3) to a field magnitude (nT).

    ``shape``: ``"full"`` (general ellipsoid: 9 coefficients), ``"diagonal"``
    (axis-aligned: hard iron and three scales) or ``"sphere"`` (hard iron only).

    Raises
    ------
    CalibrationError
        Fewer than 9 readings or the fitted quadric is not an ellipsoid (readings
        cover too few directions).
    """
    b = np.asarray(mag_raw_nT, float)
    b = b[np.all(np.isfinite(b), axis=1)]
    if b.shape[0] < 9:
        raise CalibrationError(f"ellipsoid fit needs at least 9 readings, got {b.shape[0]}")
    s = float(np.median(np.linalg.norm(b, axis=1)))  # condition the design matrix
    x, y, z = (b / s).T
    one, zero = np.ones_like(x), np.zeros_like(x)
    if shape == "full":
        D = np.column_stack([x * x, y * y, z * z, 2 * y * z, 2 * x * z, 2 * x * y, 2 * x, 2 * y, 2 * z])
        v, *_ = np.linalg.lstsq(D, one, rcond=None)
    elif shape == "diagonal":
        D = np.column_stack([x * x, y * y, z * z, 2 * x, 2 * y, 2 * z])
        w6, *_ = np.linalg.lstsq(D, one, rcond=None)
        v = np.r_[w6[:3], 0.0, 0.0, 0.0, w6[3:]]
    elif shape == "sphere":
        D = np.column_stack([x * x + y * y + z * z, 2 * x, 2 * y, 2 * z])
        w4, *_ = np.linalg.lstsq(D, one, rcond=None)
        v = np.r_[w4[0], w4[0], w4[0], 0.0, 0.0, 0.0, w4[1:]]
    else:
        raise ValueError(f"shape must be 'full', 'diagonal' or 'sphere', got {shape!r}")
    del zero
    Q = np.array([[v[0], v[5], v[4]], [v[5], v[1], v[3]], [v[4], v[3], v[2]]])
    u = v[6:9]
    try:
        c = -np.linalg.solve(Q, u)
    except np.linalg.LinAlgError:
        raise CalibrationError("ellipsoid fit failed: singular quadric (readings cover too few directions)") from None
    k = 1.0 + c @ Q @ c
    A = Q / k
    w, V = np.linalg.eigh(A)
    if not np.all(w > 0):
        raise CalibrationError("ellipsoid fit failed: the fitted quadric is not an ellipsoid (too few directions)")
    W = float(field_magnitude_nT) * (V @ np.diag(np.sqrt(w)) @ V.T) / s
    c = c * s
    params = params_from_matrix(W @ c, np.eye(3) - W)
    return Calibration(params=params, covariance=np.zeros((N_PARAMS, N_PARAMS)), kind="identity",
                       provenance={"method": f"ellipsoid fit, {shape} (comparison)"})
