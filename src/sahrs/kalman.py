"""A tiny, pure Kalman-filter core shared by every filter in sahrs.

Two functions, compiled with numba so that they run equally from Python and from
inside other compiled kernels (the 9-state EKF, the 12-state calibration filter):

* :func:`predict` -- covariance time update ``P <- F P F^T + Q``;
* :func:`correct` -- measurement update with a chi-square gate, the gain from a
  Cholesky solve of the innovation covariance (never ``inv(S)``) and the Joseph
  form ``P <- (I - K H) P (I - K H)^T + K R K^T``, which keeps ``P`` symmetric
  positive definite under rounding and sub-optimal gains.

Both work in place on caller-owned state (``x``, ``P``) because that is what a
filter does every frame; they never touch other arguments. Error-state filters pass
the error state ``x`` (normally zero before the update) and fold it into their
nominal state afterwards.

Shapes: ``x`` (n,), ``P`` (n, n), ``F`` (n, n), ``Q`` (n, n), innovation ``y`` (m,),
``H`` (m, n), ``R`` (m, m). All float64, C-contiguous.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["predict", "correct", "cholesky_lower", "nis_from_cholesky"]


@njit(cache=True)
def predict(P, F, Q):
    """In-place covariance time update ``P <- F P F^T + Q`` (symmetrized).

    Parameters
    ----------
    P : ndarray, shape (n, n)
        Covariance, overwritten.
    F : ndarray, shape (n, n)
        State transition matrix of the discretized error dynamics.
    Q : ndarray, shape (n, n)
        Discrete process-noise covariance.
    """
    n = P.shape[0]
    FP = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            f = F[i, k]
            if f != 0.0:
                for j in range(n):
                    FP[i, j] += f * P[k, j]
    for i in range(n):
        for j in range(i, n):
            s = Q[i, j]
            for k in range(n):
                f = F[j, k]
                if f != 0.0:
                    s += FP[i, k] * f
            P[i, j] = s
            P[j, i] = s


@njit(cache=True)
def cholesky_lower(S, L):
    """Lower Cholesky factor ``L`` of ``S`` (``S = L L^T``), written into ``L``.

    Returns False (and leaves ``L`` partly written) if ``S`` is not positive definite.
    """
    m = S.shape[0]
    for i in range(m):
        for j in range(i + 1):
            s = S[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                if not (s > 0.0):
                    return False
                L[i, i] = np.sqrt(s)
            else:
                L[i, j] = s / L[j, j]
        for j in range(i + 1, m):
            L[i, j] = 0.0
    return True


@njit(cache=True)
def _forward(L, b, out):
    m = L.shape[0]
    for i in range(m):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * out[k]
        out[i] = s / L[i, i]


@njit(cache=True)
def nis_from_cholesky(L, y):
    """Normalized innovation squared ``y^T S^-1 y`` from the Cholesky factor of S."""
    w = np.empty(y.shape[0])
    _forward(L, y, w)
    return float(np.dot(w, w))


@njit(cache=True)
def correct(x, P, y, H, R, gate):
    """Gated Joseph-form measurement update, in place.

    Parameters
    ----------
    x : ndarray, shape (n,)
        (Error) state, updated in place: ``x <- x + K y``.
    P : ndarray, shape (n, n)
        Covariance, updated in place (Joseph form).
    y : ndarray, shape (m,)
        Innovation (measurement minus prediction), already wrapped for angles.
    H : ndarray, shape (m, n)
        Measurement Jacobian.
    R : ndarray, shape (m, m)
        Measurement-noise covariance.
    gate : float
        Chi-square bound on the normalized innovation squared; ``np.inf`` disables it.

    Returns
    -------
    nis : float
        ``y^T S^-1 y`` with ``S = H P H^T + R`` (NaN if ``S`` is not positive definite).
    used : bool
        True if the update was applied; False if gated out or ``S`` not PD.
    """
    n = P.shape[0]
    m = y.shape[0]
    # PHt = P H^T (n x m); S = H PHt + R
    PHt = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += P[i, k] * H[j, k]
            PHt[i, j] = s
    S = np.empty((m, m))
    for i in range(m):
        for j in range(m):
            s = R[i, j]
            for k in range(n):
                s += H[i, k] * PHt[k, j]
            S[i, j] = s
    for i in range(m):  # symmetrize against rounding
        for j in range(i):
            a = 0.5 * (S[i, j] + S[j, i])
            S[i, j] = a
            S[j, i] = a
    L = np.zeros((m, m))
    if not cholesky_lower(S, L):
        return np.nan, False
    nis = nis_from_cholesky(L, y)
    if not (nis <= gate):
        return nis, False
    # K^T = S^-1 (H P) = S^-1 PHt^T : solve L L^T K^T = PHt^T column by column.
    K = np.empty((n, m))
    col = np.empty(m)
    tmp = np.empty(m)
    for i in range(n):
        for j in range(m):
            col[j] = PHt[i, j]
        _forward(L, col, tmp)
        # backward: L^T z = tmp
        for j in range(m - 1, -1, -1):
            s = tmp[j]
            for k in range(j + 1, m):
                s -= L[k, j] * col[k]
            col[j] = s / L[j, j]
        for j in range(m):
            K[i, j] = col[j]
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += K[i, j] * y[j]
        x[i] += s
    # Joseph form: A = I - K H; P <- A P A^T + K R K^T
    A = np.zeros((n, n))
    for i in range(n):
        A[i, i] = 1.0
        for j in range(n):
            s = 0.0
            for k in range(m):
                s += K[i, k] * H[k, j]
            A[i, j] -= s
    AP = np.zeros((n, n))
    for i in range(n):
        for k in range(n):
            a = A[i, k]
            if a != 0.0:
                for j in range(n):
                    AP[i, j] += a * P[k, j]
    KR = np.zeros((n, m))
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(m):
                s += K[i, k] * R[k, j]
            KR[i, j] = s
    for i in range(n):
        for j in range(i, n):
            s = 0.0
            for k in range(n):
                s += AP[i, k] * A[j, k]
            for k in range(m):
                s += KR[i, k] * K[j, k]
            P[i, j] = s
            P[j, i] = s
    return nis, True
