"""A tiny, pure Kalman-filter core shared by every filter in sahrs.

Two functions, compiled with numba so that they run equally from Python and from
inside other compiled kernels (the SAHRS EKF, the in-flight calibration filter):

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

__all__ = ["predict", "correct", "correct_work", "cholesky_lower", "nis_from_cholesky"]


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
    return correct_work(
        x, P, y, H, R, gate,
        np.empty((n, m)), np.empty((m, m)), np.zeros((m, m)), np.empty((n, m)), np.empty(m),
    )


@njit(cache=True)
def correct_work(x, P, y, H, R, gate, PHt, S, L, K, w):
    """Allocation-free :func:`correct` for per-frame use inside compiled filters.

    Same arguments, result and Joseph-form covariance as :func:`correct`, plus caller-
    owned work arrays ``PHt`` (n, m), ``S`` (m, m), ``L`` (m, m), ``K`` (n, m) and
    ``w`` (m,) that are overwritten. The Joseph form is evaluated through the identity
    ``(I - K H) P (I - K H)^T + K R K^T = P - K (P H^T)^T - (P H^T) K^T + K S K^T``,
    exact for any gain K, in O(n^2 m) instead of O(n^3) operations.
    """
    n = P.shape[0]
    m = y.shape[0]
    for i in range(n):
        for j in range(m):
            s = 0.0
            for k in range(n):
                s += P[i, k] * H[j, k]
            PHt[i, j] = s
    for i in range(m):
        for j in range(i + 1):
            s = 0.5 * (R[i, j] + R[j, i])
            for k in range(n):
                s += 0.5 * (H[i, k] * PHt[k, j] + H[j, k] * PHt[k, i])
            S[i, j] = s
            S[j, i] = s
    if not cholesky_lower(S, L):
        return np.nan, False
    _forward(L, y, w)
    nis = 0.0
    for j in range(m):
        nis += w[j] * w[j]
    if not (nis <= gate):
        return nis, False
    # K = PHt S^-1, row by row: solve L L^T k = PHt[i]
    for i in range(n):
        for j in range(m):
            s = PHt[i, j]
            for k in range(j):
                s -= L[j, k] * w[k]
            w[j] = s / L[j, j]
        for j in range(m - 1, -1, -1):
            s = w[j]
            for k in range(j + 1, m):
                s -= L[k, j] * K[i, k]
            K[i, j] = s / L[j, j]
    for i in range(n):
        s = 0.0
        for j in range(m):
            s += K[i, j] * y[j]
        x[i] += s
    # P <- P - K PHt^T - PHt K^T + K S K^T ; (K S)[i, :] computed on the fly
    for i in range(n):
        for a in range(m):
            s = 0.0
            for b in range(m):
                s += K[i, b] * S[b, a]
            w[a] = s
        for j in range(i, n):
            s = P[i, j]
            for a in range(m):
                s += -K[i, a] * PHt[j, a] - PHt[i, a] * K[j, a] + w[a] * K[j, a]
            P[i, j] = s
            P[j, i] = s
    return nis, True
