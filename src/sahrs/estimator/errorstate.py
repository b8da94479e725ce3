"""The EKF's error state (paper §3.1): its covariance prediction, its prior, and folding it
into the nominal state.

Error state ``x`` (:mod:`sahrs.estimator.measurements`): attitude correction in body axes,
gyro-bias, residual magnetic-bias and air-data error corrections. Its dynamics are
``dx_att/dt = -[w]x x_att + x_bias + noise``, the biases random walks.
"""

from __future__ import annotations

import math

from numba import njit

from sahrs.estimator.measurements import I_AIR_BIAS, euler_jacobians
from sahrs.estimator.state import N_AIR, NX
from sahrs.kalman import joseph_with_gain
from sahrs.propagation import copy33, correction_rotation, inv3, matmul3, orthonormalize_inplace


@njit(cache=True, error_model="numpy")
def fold(st, wk):
    """Apply the error state ``wk.x`` and zero it: C <- C R(x), b <- b + x_b, m <- m + x_m,
    air-data errors likewise; the attitude and bias parts also enter ``st.xcum``.

    R(x) = exp(-[x]x) (:func:`sahrs.propagation.correction_rotation`), the exact form of
    the paper's correction matrix ``I - [x]x``.
    """
    x = wk.x
    correction_rotation(x[0], x[1], x[2], wk.R)
    matmul3(st.C, wk.R, wk.Ct)
    orthonormalize_inplace(wk.Ct)
    copy33(wk.Ct, st.C)
    for j in range(3):
        st.bias[j] += x[3 + j]
        st.mb[j] += x[6 + j]
    for j in range(N_AIR):
        st.air_bias[j] += x[I_AIR_BIAS + j]
    for j in range(6):
        st.xcum[j] += x[j]
    for j in range(NX):
        x[j] = 0.0


@njit(cache=True, error_model="numpy")
def _transition(w, dt, A, B, K):
    """A = exp(-[w]x dt), B = int_0^dt exp(-[w]x s) ds by their series to second order in
    |w| dt (the order of the RK2 propagation); K = [w dt]x."""
    wx, wy, wz = w[0] * dt, w[1] * dt, w[2] * dt
    K[0, 0] = 0.0
    K[0, 1] = -wz
    K[0, 2] = wy
    K[1, 0] = wz
    K[1, 1] = 0.0
    K[1, 2] = -wx
    K[2, 0] = -wy
    K[2, 1] = wx
    K[2, 2] = 0.0
    for i in range(3):
        for j in range(3):
            k2 = K[i, 0] * K[0, j] + K[i, 1] * K[1, j] + K[i, 2] * K[2, j]
            e = 1.0 if i == j else 0.0
            A[i, j] = e - K[i, j] + 0.5 * k2
            B[i, j] = dt * (e - 0.5 * K[i, j] + k2 / 6.0)


@njit(cache=True, error_model="numpy")
def air_bias_sigma(prm, i):
    """Prior 1-sigma of air-data error state i (alpha, beta vane bias; ny bias; roll scale)."""
    if i == 0:
        return prm.alpha_bias_sigma
    if i == 1:
        return prm.beta_bias_sigma
    if i == 2:
        return prm.ny_bias_sigma
    return prm.roll_scale_sigma


@njit(cache=True, error_model="numpy")
def predict(P, w, dt, prm, gap, wk):
    """P <- Phi P Phi^T + Q, Phi = [[A, B, 0], [0, I, 0], [0, 0, I]] (:func:`_transition`),
    Q the filter's model (:func:`_predict_with` with ``prm.scale_psd``, ``prm.misalign_psd``)."""
    _transition(w, dt, wk.Phi_a, wk.Phi_b, wk.M39)
    _predict_with(P, w, dt, prm, gap, wk, prm.scale_psd, prm.misalign_psd)


@njit(cache=True, error_model="numpy")
def _predict_with(P, w, dt, prm, gap, wk, qs, qm):
    """P <- Phi P Phi^T + Q with Phi's blocks already in ``wk.Phi_a``, ``wk.Phi_b``.

    Q: gyro white noise, scale factor (axis i: the density ``qs`` times its own rate squared)
    and misalignment (``qm`` times the other two rates squared), the held rate's
    uncertainty during a gyro gap, the bias random walks (Van Loan to first order in each
    noise; isotropic parts are rotation invariant). The densities are the filter's or the
    reported model's (:func:`predict_both`).
    """
    A = wk.Phi_a
    B = wk.Phi_b
    M = wk.M39
    # rows 0-2 of Phi P: T = A P[0:3, :] + B P[3:6, :]   (3 x NX), stored in M[0:3, :]
    for i in range(3):
        for j in range(NX):
            s = 0.0
            for k in range(3):
                s += A[i, k] * P[k, j] + B[i, k] * P[3 + k, j]
            M[i, j] = s
    # P_aa = T[:, 0:3] A^T + T[:, 3:6] B^T ; P_ab = T[:, 3:6] ; P_am = T[:, 6:9]
    for i in range(3):
        for j in range(i, 3):
            s = 0.0
            for k in range(3):
                s += M[i, k] * A[j, k] + M[i, 3 + k] * B[j, k]
            P[i, j] = s
            P[j, i] = s
        for j in range(3, NX):
            P[i, j] = M[i, j]
            P[j, i] = M[i, j]
    qg = prm.gyro_noise_psd
    qb = prm.gyro_bias_walk_psd
    w2 = w[0] * w[0] + w[1] * w[1] + w[2] * w[2]
    for i in range(3):
        qa = qg + qs * w[i] * w[i] + qm * (w2 - w[i] * w[i])
        if gap:
            qa += prm.gyro_gap_rate**2 * dt
        P[i, i] += qa * dt + qb * dt * dt * dt / 3.0
        P[i, 3 + i] += qb * dt * dt / 2.0
        P[3 + i, i] += qb * dt * dt / 2.0
        P[3 + i, 3 + i] += qb * dt
        P[6 + i, 6 + i] += prm.mag_bias_walk_psd * dt
    # air-data measurement biases: random walks whose variance grows to the prior's over
    # air_bias_time (slow changes: flight condition, wind); unused states stay at zero
    if prm.air_bias_time > 0.0:
        for i in range(N_AIR):
            if P[I_AIR_BIAS + i, I_AIR_BIAS + i] > 0.0:
                P[I_AIR_BIAS + i, I_AIR_BIAS + i] += air_bias_sigma(prm, i) ** 2 * dt / prm.air_bias_time


@njit(cache=True, error_model="numpy")
def reporting(prm):
    """True when the reported covariance ``st.P_rep`` differs from the filter's: its error
    model has longer correlations, or a gyro misalignment, that the filter's has not
    (docs/estimator.md section 6b)."""
    return (prm.rep_field_error_time != prm.field_error_time or prm.rep_scale_psd != prm.scale_psd
            or prm.rep_misalign_psd != prm.misalign_psd)


@njit(cache=True, error_model="numpy")
def predict_both(st, w, dt, prm, gap, wk):
    """The time update of the filter's covariance and, when :func:`reporting`, of the
    reported one (the same Phi; the reported model's rate-dependent densities
    ``prm.rep_scale_psd``, ``prm.rep_misalign_psd``)."""
    predict(st.P, w, dt, prm, gap, wk)
    if reporting(prm):
        _predict_with(st.P_rep, w, dt, prm, gap, wk, prm.rep_scale_psd, prm.rep_misalign_psd)


@njit(cache=True, error_model="numpy")
def sync_reported(st):
    """``P_rep <- P``: where the filter's covariance is set rather than propagated (an
    initialization, the heading set from the first magnetic sample) both models agree."""
    for i in range(NX):
        for j in range(NX):
            st.P_rep[i, j] = st.P[i, j]


@njit(cache=True, error_model="numpy")
def reported_update(st, prm, K, H, R, PHt, S, w):
    """The reported covariance through the update the filter has just made with gain K:
    ``P_rep <- (I - K H) P_rep (I - K H)^T + K R K^T`` with R the reported model's noise
    (:func:`sahrs.kalman.joseph_with_gain`; the work arrays PHt, S, w overwritten)."""
    if reporting(prm):
        joseph_with_gain(st.P_rep, K, H, R, PHt, S, w)


@njit(cache=True, error_model="numpy")
def bias_prior(st, prm, cal, j):
    """(mean, variance) of the gyro-bias prior on axis j in the kernel's bias state, which
    is the change from the gyro-bias memory's mean (subtracted from the gyros before the
    kernel): the memory's (mean 0, ``cal.gyro_var``), or, once a divergence has dropped the
    memory (``st.memory_off``), the settings' in-flight prior (absolute bias 0, so
    ``-cal.gyro_prior``, and ``gyro_bias_sigma_deg_s^2``). Without a memory both are the
    settings' prior."""
    if st.memory_off == 1.0:
        return -cal.gyro_prior[j], prm.gyro_bias_sigma**2
    return 0.0, cal.gyro_var[j]


@njit(cache=True, error_model="numpy")
def reset_prior(st, wk, prm, cal):
    """The prior at an initialization: zero error state, estimates and covariance, then the
    gyro-bias (:func:`bias_prior`), magnetic-bias (settings plus the calibration's bias variance) and air-data
    priors; ``wk.Mb`` (bias sensitivity of the attitude prior) zero."""
    for i in range(NX):
        wk.x[i] = 0.0
        for j in range(NX):
            st.P[i, j] = 0.0
    for i in range(3):
        st.bias[i], st.P[3 + i, 3 + i] = bias_prior(st, prm, cal, i)
        st.mb[i] = 0.0
        st.P[6 + i, 6 + i] = prm.mag_bias_sigma**2 + cal.bvar[i]
        for j in range(3):
            wk.Mb[i, j] = 0.0
    for j in range(N_AIR):
        st.air_bias[j] = 0.0
        st.P[I_AIR_BIAS + j, I_AIR_BIAS + j] = air_bias_sigma(prm, j) ** 2


@njit(cache=True, error_model="numpy")
def set_attitude_cov(st, wk):
    """P_att from the Euler-error covariance ``wk.var_e`` (3,) and its bias sensitivity
    ``wk.Mb`` (3, 3).

    Euler error e = Mb x_b + n, n ~ N(0, diag(var_e)); x_att = -J^-1 e with J the Euler
    Jacobian (x_att -> Euler), so P_att = J^-1 (Mb P_b Mb^T + N) J^-T, P_att,b = -J^-1 Mb P_b.
    """
    P, Mb, J, Jinv, T = st.P, wk.Mb, wk.J, wk.Jinv, wk.T33
    euler_jacobians(st.C, wk.Jr, wk.Jp, wk.Jh)
    for j in range(3):
        J[0, j] = wk.Jr[j]
        J[1, j] = wk.Jp[j]
        J[2, j] = wk.Jh[j]
    if not inv3(J, Jinv):
        return False
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += Mb[i, k] * P[3 + k, 3 + m] * Mb[j, m]
            T[i, j] = s + (wk.var_e[i] if i == j else 0.0)
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += Jinv[i, k] * T[k, m] * Jinv[j, m]
            P[i, j] = s
    # cross with bias: -Jinv Mb Pbb
    for i in range(3):
        for j in range(3):
            s = 0.0
            for k in range(3):
                for m in range(3):
                    s += Jinv[i, k] * Mb[k, m] * P[3 + m, 3 + j]
            P[i, 3 + j] = -s
            P[3 + j, i] = -s
        for j in range(6, NX):
            P[i, j] = 0.0
            P[j, i] = 0.0
    return True


@njit(cache=True, error_model="numpy")
def quad3(J, P):
    """J P[0:3,0:3] J^T for a (3,) row."""
    s = 0.0
    for i in range(3):
        for j in range(3):
            s += J[i] * P[i, j] * J[j]
    return s


@njit(cache=True, error_model="numpy")
def is_finite_state(st):
    """False on a numerical breakdown (NaN/inf in the estimate or a negative variance)."""
    C, P = st.C, st.P
    health = C[0, 0] + C[1, 1] + C[2, 2]
    for j in range(3):
        health += st.bias[j] + st.mb[j]
    for i in range(NX):
        if not (P[i, i] >= 0.0):
            return False
        health += P[i, i]
    return math.isfinite(health)
