"""A tiny, pure Kalman-filter core shared by every filter in sahrs.

Compiled with numba so that it runs equally from Python and from inside other compiled
kernels (the SAHRS EKF, the in-flight calibration filter):

* :func:`predict` -- covariance time update ``P <- F P F^T + Q``;
* :func:`correct` -- measurement update with a chi-square gate, the gain from a
  Cholesky solve of the innovation covariance (never ``inv(S)``) and the Joseph
  form ``P <- (I - K H) P (I - K H)^T + K R K^T``, which keeps ``P`` symmetric
  positive definite under rounding and sub-optimal gains; it allocates its work arrays
  (the calibration filter's use);
* :func:`correct_work` -- the same with caller-owned work arrays (the EKF, every frame);
* :func:`correct3_gated_by` -- three measurements gated against one covariance and
  updated with another (the EKF's per-sample magnetic gate);
* :func:`joseph_with_gain` -- the covariance of an update made with a given gain (the
  EKF's reported covariance, docs/estimator.md section 6b);
* :func:`cholesky_lower`, :func:`nis_from_cholesky` -- the factorization and the
  normalized innovation squared behind the gates;
* :func:`reopen_due` -- the gate re-opening rule after a sustained run of rejections.

The updates work in place on caller-owned state (``x``, ``P``) because that is what a
filter does every frame; they never touch other arguments. Error-state filters pass
the error state ``x`` (normally zero before the update) and fold it into their
nominal state afterwards.

Shapes: ``x`` (n,), ``P`` (n, n), ``F`` (n, n), ``Q`` (n, n), innovation ``y`` (m,),
``H`` (m, n), ``R`` (m, m). All float64, C-contiguous.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["predict", "correct", "correct_work", "correct3_gated_by", "joseph_with_gain", "cholesky_lower", "nis_from_cholesky", "reopen_due"]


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
    s = 0.0
    for i in range(w.shape[0]):  # a loop, not np.dot: numba's dot loads scipy's BLAS at the first call
        s += w[i] * w[i]
    return s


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
    if m == 3:
        return _correct3(x, P, y, H, R, gate, PHt, S, L, K, w)
    _innovation_cov(P, H, R, PHt, S)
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
    _joseph(P, K, PHt, S, w)
    return nis, True


@njit(cache=True)
def _innovation_cov(P, H, R, PHt, S):
    """``PHt = P H^T`` and ``S = H P H^T + R`` (symmetrized), any number of measurements."""
    n = P.shape[0]
    m = H.shape[0]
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


@njit(cache=True)
def _joseph(P, K, PHt, S, w):
    """``P <- P - K PHt^T - PHt K^T + K S K^T``, the Joseph form for any gain K given
    ``PHt = P H^T`` and ``S = H P H^T + R`` of this P; ``w`` (m,) is overwritten."""
    n = P.shape[0]
    m = K.shape[1]
    # (K S)[i, :] computed on the fly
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


@njit(cache=True, error_model="numpy")  # divisions by L's diagonal, > 0 once factored
def _correct3(x, P, y, H, R, gate, PHt, S, L, K, w):
    """:func:`correct_work` for three measurements (the magnetic vector, every tenth of a
    second): the same operations with the loops over the measurements written out, so
    that the three sums run side by side instead of one after the other (twice as fast;
    equal to the general loop to rounding, tested)."""
    n = P.shape[0]
    _innovation_cov3(P, H, R, PHt, S)
    if not cholesky_lower(S, L):
        return np.nan, False
    _forward(L, y, w)
    nis = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    if not (nis <= gate):
        return nis, False
    # K = PHt S^-1 (row i: forward then back substitution with L), x += K y
    l00, l10, l11, l20, l21, l22 = L[0, 0], L[1, 0], L[1, 1], L[2, 0], L[2, 1], L[2, 2]
    for i in range(n):
        a0 = PHt[i, 0] / l00
        a1 = (PHt[i, 1] - l10 * a0) / l11
        a2 = (PHt[i, 2] - l20 * a0 - l21 * a1) / l22
        k2 = a2 / l22
        k1 = (a1 - l21 * k2) / l11
        k0 = (a0 - l10 * k1 - l20 * k2) / l00
        K[i, 0] = k0
        K[i, 1] = k1
        K[i, 2] = k2
        x[i] += k0 * y[0] + k1 * y[1] + k2 * y[2]
    _joseph3(P, K, PHt, S)
    return nis, True


@njit(cache=True, error_model="numpy")
def _innovation_cov3(P, H, R, PHt, S):
    """:func:`_innovation_cov` for three measurements, the three sums side by side."""
    n = P.shape[0]
    for i in range(n):
        s0 = 0.0
        s1 = 0.0
        s2 = 0.0
        for k in range(n):
            p = P[i, k]
            s0 += p * H[0, k]
            s1 += p * H[1, k]
            s2 += p * H[2, k]
        PHt[i, 0] = s0
        PHt[i, 1] = s1
        PHt[i, 2] = s2
    # S = H PHt + R, its six entries in one pass (symmetrized like the general path)
    a00 = a01 = a02 = a11 = a12 = a22 = 0.0
    for k in range(n):
        h0, h1, h2 = H[0, k], H[1, k], H[2, k]
        p0, p1, p2 = PHt[k, 0], PHt[k, 1], PHt[k, 2]
        a00 += h0 * p0
        a11 += h1 * p1
        a22 += h2 * p2
        a01 += 0.5 * (h0 * p1 + h1 * p0)
        a02 += 0.5 * (h0 * p2 + h2 * p0)
        a12 += 0.5 * (h1 * p2 + h2 * p1)
    S[0, 0] = R[0, 0] + a00
    S[1, 1] = R[1, 1] + a11
    S[2, 2] = R[2, 2] + a22
    S[0, 1] = S[1, 0] = 0.5 * (R[0, 1] + R[1, 0]) + a01
    S[0, 2] = S[2, 0] = 0.5 * (R[0, 2] + R[2, 0]) + a02
    S[1, 2] = S[2, 1] = 0.5 * (R[1, 2] + R[2, 1]) + a12


@njit(cache=True, error_model="numpy")
def _joseph3(P, K, PHt, S):
    """:func:`_joseph` for three measurements."""
    n = P.shape[0]
    # P <- P - K PHt^T - D K^T, D = PHt - K S (the Joseph form's identity, any K)
    s00, s01, s02, s11, s12, s22 = S[0, 0], S[0, 1], S[0, 2], S[1, 1], S[1, 2], S[2, 2]
    for i in range(n):
        k0, k1, k2 = K[i, 0], K[i, 1], K[i, 2]
        d0 = PHt[i, 0] - (k0 * s00 + k1 * s01 + k2 * s02)
        d1 = PHt[i, 1] - (k0 * s01 + k1 * s11 + k2 * s12)
        d2 = PHt[i, 2] - (k0 * s02 + k1 * s12 + k2 * s22)
        for j in range(i, n):
            v = P[i, j] - (k0 * PHt[j, 0] + k1 * PHt[j, 1] + k2 * PHt[j, 2])
            v -= d0 * K[j, 0] + d1 * K[j, 1] + d2 * K[j, 2]
            P[i, j] = v
            P[j, i] = v


@njit(cache=True)
def joseph_with_gain(P, K, H, R, PHt, S, w):
    """Covariance of an update made with a given gain, in place:
    ``P <- (I - K H) P (I - K H)^T + K R K^T``.

    The error covariance of any linear update ``x <- x + K (z - H x)`` whose measurement
    noise has covariance ``R``, for a gain K computed elsewhere (a suboptimal or
    "consider" covariance analysis: the gain from a filter's model, ``P`` and ``R`` from
    another). Work arrays as :func:`correct_work`: ``PHt`` (n, m), ``S`` (m, m), ``w``
    (m,), overwritten; ``K`` (n, m), ``H`` and ``R`` are only read.
    """
    if H.shape[0] == 3:
        _innovation_cov3(P, H, R, PHt, S)
        _joseph3(P, K, PHt, S)
    else:
        _innovation_cov(P, H, R, PHt, S)
        _joseph(P, K, PHt, S, w)


@njit(cache=True)
def correct3_gated_by(x, P, y, H, R, R_gate, gate, PHt, S, L, K, w):
    """Three-measurement update whose gate and gain see different noise.

    The chi-square gate compares ``y`` with ``H P H^T + R_gate``, the innovation's
    per-sample covariance; the gain uses ``R``. They differ for a slowly varying error
    (a crustal anomaly, a calibration error): its per-sample variance is what one
    innovation can show, but the gain must count it inflated (the correlation time over
    the sample interval), because many samples of one error are one sample's worth of
    information. Gating on the inflated ``R`` would let a sudden offset of several
    per-sample sigmas through.

    Same work arrays as :func:`correct_work` (``K`` and ``w`` overwritten). Returns
    ``(nis_gate, nis, used)``: the normalized innovation squared against the gate's
    covariance and against the gain's ``H P H^T + R`` (NaN if that covariance is not
    positive definite), and whether the update was applied. Built from two calls of the
    ordinary update (the first, with a gate that rejects everything, only measures).
    """
    nis_gate, _ = _correct3(x, P, y, H, R_gate, -np.inf, PHt, S, L, K, w)
    if nis_gate != nis_gate:
        return np.nan, np.nan, False
    nis, used = _correct3(x, P, y, H, R, np.inf if nis_gate <= gate else -np.inf, PHt, S, L, K, w)
    return nis_gate, nis, used


@njit(cache=True)
def reopen_due(run_start, now, wait):
    """The gate re-opening rule every filter of sahrs follows: a run of chi-square
    rejections that began at ``run_start`` (s) re-opens the gate once it has lasted
    ``wait`` (s), so that a filter whose belief went wrong is not locked out."""
    return now - run_start >= wait
