"""The 12-state in-flight calibration Kalman filter (paper §5), as a compiled kernel.

The error model of :mod:`sahrs.calibration.model` is linear in the twelve parameters:
with the pseudo-measurement ``y = b_r - C_nb b_ref`` and ``H = [I3 | D(b_r)]``
(:func:`sahrs.calibration.model.measurement_jacobian`) the paper's innovation is
``z = b_m(x) - C_nb b_ref = y - H x``. The parameters are constants with a small
random walk (slow drift), so the time update is ``P <- P + Q dt`` (``F = I``) and the
measurement update is the shared gated Joseph-form update of :mod:`sahrs.kalman`.

Optionally (the default of :class:`sahrs.calibration.CalibrationSettings`) the state
carries three more entries after the twelve parameters: the crustal anomaly in NED, a
first-order Gauss-Markov process along the track (``decay``, ``q_aug`` per step), with
``C_nb`` as its columns of ``H``. Two measurement-noise levels are used
(docs/calibration.md, "Noise model"):

* ``r_gate`` -- the per-sample variance of the residual (sensor noise plus crustal
  anomaly plus INS attitude error): the chi-square gate compares the innovation
  against ``S_gate = H P H^T + r_gate I``.
* ``r_update`` -- the variance used in the gain. The anomaly is correlated along
  the track; treating it as white at the frame rate would make the filter hundreds
  of times over-confident. With correlation time ``tau`` and sample interval
  ``dt`` the correlated part is inflated by ``2 tau / dt`` (equivalent number of
  independent samples), so that the covariance stays an honest bound.
"""

from __future__ import annotations

import numpy as np
from numba import njit

from sahrs.kalman import cholesky_lower, correct, nis_from_cholesky, predict

__all__ = ["run_filter", "USED", "NO_SAMPLE", "INS_INVALID", "FAULT", "CHI2", "REOPENED", "STATUS_NAMES"]

# Per-sample status codes of the calibration filter.
USED = 0
NO_SAMPLE = 1  # no detector reading (NaN) or no reference
INS_INVALID = 2  # INS flagged invalid (or NaN attitude): sample skipped
FAULT = 3  # detector fault detected on this sample (out of range, stuck)
CHI2 = 4  # rejected by the chi-square gate
REOPENED = 5  # failed the gate, but used: the gate re-opened after a sustained run of rejections
STATUS_NAMES = ("used", "no_sample", "ins_invalid", "fault", "chi2", "reopened")


@njit(cache=True)
def run_filter(x, P, y, H, dt, status, r_white, r_corr_gate, r_corr_update, q_diag, gate, x_hist, sigma_hist, nis_out,
               decay, q_aug, reopen_s=np.inf, reopen_var=np.zeros(12)):
    """Run the calibration filter over a flight, in place.

    Parameters
    ----------
    x : ndarray, shape (12,)
        Parameter estimate x1..x12, updated in place (start: prior mean).
    P : ndarray, shape (12, 12)
        Covariance, updated in place (start: prior covariance).
    y : ndarray, shape (N, 3)
        Pseudo-measurement ``b_r - C_nb b_ref`` (nT).
    H : ndarray, shape (N, 3, 12)
        Measurement Jacobian per sample.
    dt : ndarray, shape (N,)
        Time since the previous sample (s); ``dt[0]`` is ignored.
    status : ndarray, shape (N,), int8
        In: USED for samples to process, another code for samples to skip.
        Out: CHI2 where the gate rejected the sample.
    r_white : float
        Variance of the white part of the residual per axis (nT^2).
    r_corr_gate, r_corr_update : ndarray, shape (N,)
        Variance of the correlated part per axis, for the gate (true per-sample
        variance) and for the gain (inflated by 2 tau / dt), nT^2.
    q_diag : ndarray, shape (12,)
        Random-walk intensity per parameter (unit^2 / s).
    gate : float
        Chi-square bound (3 degrees of freedom) on the NIS.
    x_hist, sigma_hist : ndarray, shape (N, 12)
        Out: estimate and one-sigma after each sample.
    nis_out : ndarray, shape (N,)
        Out: normalized innovation squared against ``S_gate`` (NaN when skipped).
    decay, q_aug : ndarray, shape (N,)
        For states beyond the twelve parameters (the crustal-anomaly states, first-order
        Gauss-Markov along the track): transition factor ``exp(-d/L)`` and discrete
        process-noise variance per step. Unused when ``x`` has 12 states.
    reopen_s : float
        Gate re-opening: once consecutive processed samples have failed the gate for
        ``reopen_s`` seconds, ``reopen_var`` is added to the twelve parameters'
        variances (once per run: the filter's belief was wrong, so it re-acquires
        from a broad prior around its current estimate) and failing samples are used (status
        REOPENED) until one passes the gate on its own, which ends the run. A filter
        that converged to a wrong solution is thus not locked out for the rest of the
        flight. ``inf`` (default): never re-open.
    reopen_var : ndarray, shape (12,)
        Variances added to the parameters at re-opening (unit^2).
    """
    n = x.shape[0]
    n_par = 12
    N = y.shape[0]
    F = np.eye(n)
    Qd = np.zeros((n, n))
    Hk = np.empty((3, n))
    yk = np.empty(3)
    Ru = np.zeros((3, 3))
    S = np.empty((3, 3))
    L = np.zeros((3, 3))
    PHt = np.empty((n, 3))
    run_t = 0.0  # duration of the current run of gate failures (s)
    in_run = False
    reopened = False
    for k in range(N):
        if in_run and k > 0 and dt[k] > 0.0:
            run_t += dt[k]
        if k > 0 and dt[k] > 0.0:
            for i in range(n_par):
                Qd[i, i] = q_diag[i] * dt[k]
            for i in range(n_par, n):
                F[i, i] = decay[k]
                Qd[i, i] = q_aug[k]
                x[i] *= decay[k]
            predict(P, F, Qd)
        if status[k] == USED:
            for i in range(3):
                yk[i] = y[k, i]
                for j in range(n):
                    Hk[i, j] = H[k, i, j]
            # innovation z = y - H x
            for i in range(3):
                s = yk[i]
                for j in range(n):
                    s -= Hk[i, j] * x[j]
                yk[i] = s
            # gate against the true per-sample residual variance
            for i in range(n):
                for j in range(3):
                    s = 0.0
                    for m in range(n):
                        s += P[i, m] * Hk[j, m]
                    PHt[i, j] = s
            for i in range(3):
                for j in range(3):
                    s = 0.0
                    for m in range(n):
                        s += Hk[i, m] * PHt[m, j]
                    S[i, j] = s
                S[i, i] += r_white + r_corr_gate[k]
            for i in range(3):
                for j in range(i):
                    a = 0.5 * (S[i, j] + S[j, i])
                    S[i, j] = a
                    S[j, i] = a
            if cholesky_lower(S, L):
                nis = nis_from_cholesky(L, yk)
            else:
                nis = np.nan
            nis_out[k] = nis
            force = False
            if nis <= gate:
                in_run = False
                reopened = False
                run_t = 0.0
            else:
                if not in_run:
                    in_run = True
                    run_t = 0.0
                if run_t >= reopen_s and np.isfinite(nis):
                    if not reopened:
                        for i in range(n_par):
                            P[i, i] += reopen_var[i]
                        reopened = True
                    force = True
            if not (nis <= gate) and not force:
                status[k] = CHI2
            else:
                for i in range(3):
                    Ru[i, i] = r_white + r_corr_update[k]
                # the gate was applied above with the per-sample variance
                dx = np.zeros(n)
                nis_u, used = correct(dx, P, yk, Hk, Ru, np.inf)
                if used:
                    for i in range(n):
                        x[i] += dx[i]
                    if force:
                        status[k] = REOPENED
                else:
                    status[k] = CHI2
        else:
            nis_out[k] = np.nan
        for i in range(x_hist.shape[1]):
            x_hist[k, i] = x[i]
            sigma_hist[k, i] = np.sqrt(max(P[i, i], 0.0))
    return status
