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

from typing import NamedTuple

import numpy as np
from numba import njit

from sahrs.kalman import cholesky_lower, correct_work, nis_from_cholesky, reopen_due

__all__ = [
    "filter_flight", "FilterNoise", "FilterGate", "FilterHistory", "FilterAugment", "run_filter", "USED", "NO_SAMPLE",
    "INS_INVALID", "FAULT", "CHI2", "REOPENED", "STATUS_NAMES",
]  # fmt: skip

# Per-sample status codes of the calibration filter.
USED = 0
NO_SAMPLE = 1  # no detector reading (NaN) or no reference
INS_INVALID = 2  # INS flagged invalid (or NaN attitude): sample skipped
FAULT = 3  # detector fault detected on this sample (out of range, stuck)
CHI2 = 4  # rejected by the chi-square gate
REOPENED = 5  # failed the gate, but used: the gate re-opened after a sustained run of rejections
STATUS_NAMES = ("used", "no_sample", "ins_invalid", "fault", "chi2", "reopened")


class FilterNoise(NamedTuple):
    """Noise of the calibration filter: ``r_white`` (float, per axis, nT^2), the correlated
    part for the gate (``r_corr_gate``, the true per-sample variance) and for the gain
    (``r_corr_update``, inflated by 2 tau / dt), (N,) nT^2, and the random-walk intensity
    ``q_diag`` (12,) per parameter (unit^2 / s)."""

    r_white: float
    r_corr_gate: np.ndarray
    r_corr_update: np.ndarray
    q_diag: np.ndarray


class FilterGate(NamedTuple):
    """Chi-square bound (3 dof) on the NIS, and the re-opening: once consecutive processed
    samples have failed the gate for ``reopen_s`` seconds (:func:`sahrs.kalman.reopen_due`),
    ``reopen_var`` (12,) is added to the twelve parameters' variances (once per run: the
    filter's belief was wrong, so it re-acquires from a broad prior around its current
    estimate) and failing samples are used (status REOPENED) until one passes the gate on
    its own, which ends the run. ``reopen_s = inf``: never re-open."""

    chi2: float
    reopen_s: float
    reopen_var: np.ndarray


class FilterHistory(NamedTuple):
    """Outputs per sample: estimate and one-sigma (N, 12) after each sample, and the NIS
    against the gate's covariance (N,) (NaN when skipped)."""

    x: np.ndarray
    sigma: np.ndarray
    nis: np.ndarray


class FilterAugment(NamedTuple):
    """States beyond the twelve parameters (the crustal anomaly, first-order Gauss-Markov
    along the track): transition factor ``exp(-d/L)`` and process-noise variance per step
    (N,). Unused when ``x`` has 12 states."""

    decay: np.ndarray
    q_aug: np.ndarray


@njit(cache=True)
def _predict_step(x, P, f, q, q_diag, dt, decay, q_aug):
    """Time update over dt: random walk of the parameters, decay of the augmented states.

    The transition is diagonal (``f``: 1 for the parameters, ``decay`` for the
    augmented states) and so is the process noise (``q``), so ``P <- F P F^T + Q`` is
    ``P[i, j] <- Q[i, j] + (f_i P[i, j]) f_j``, symmetrized from the upper triangle:
    the arithmetic of :func:`sahrs.kalman.predict` for a diagonal F, without its
    (n, n) products and work array.
    """
    n_par = 12
    n = x.shape[0]
    for i in range(n_par):
        f[i] = 1.0
        q[i] = q_diag[i] * dt
    for i in range(n_par, n):
        f[i] = decay
        q[i] = q_aug
        x[i] *= decay
    for i in range(n):
        for j in range(i, n):
            v = f[i] * P[i, j] * f[j]
            if i == j:
                v = q[i] + v
            P[i, j] = v
            P[j, i] = v


@njit(cache=True)
def _innovation_nis(x, P, yk, Hk, r, PHt, S, L):
    """Innovation ``yk <- yk - Hk x`` (in place) and its NIS against ``Hk P Hk^T + r I``."""
    n = x.shape[0]
    for i in range(3):
        s = yk[i]
        for j in range(n):
            s -= Hk[i, j] * x[j]
        yk[i] = s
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
        S[i, i] += r
    for i in range(3):
        for j in range(i):
            a = 0.5 * (S[i, j] + S[j, i])
            S[i, j] = a
            S[j, i] = a
    if cholesky_lower(S, L):
        return nis_from_cholesky(L, yk)
    return np.nan


@njit(cache=True)
def filter_flight(x, P, y, H, dt, status, noise, gate, hist, aug):
    """Run the calibration filter over a flight, in place.

    ``x`` (12,) or (15,) estimate and ``P`` covariance (start: the prior), updated in place;
    ``y`` (N, 3) pseudo-measurement ``b_r - C_nb b_ref`` (nT); ``H`` (N, 3, n) Jacobian;
    ``dt`` (N,) time since the previous sample (``dt[0]`` ignored); ``status`` (N,) int8:
    in, USED for samples to process, another code for samples to skip; out, CHI2 where
    the gate rejected the sample, REOPENED where a failing sample was used. ``noise``
    :class:`FilterNoise`, ``gate`` :class:`FilterGate`, ``hist`` :class:`FilterHistory`
    (outputs), ``aug`` :class:`FilterAugment`. Returns ``status``.
    """
    n = x.shape[0]
    n_par = 12
    f = np.ones(n)  # diagonal of the transition
    q = np.zeros(n)  # diagonal of the process noise
    Hk = np.empty((3, n))
    yk = np.empty(3)
    Ru = np.zeros((3, 3))
    S = np.empty((3, 3))
    L = np.zeros((3, 3))
    PHt = np.empty((n, 3))
    dx = np.empty(n)
    K = np.empty((n, 3))
    w3 = np.empty(3)
    run_t = 0.0  # duration of the current run of gate failures (s)
    in_run = False
    reopened = False
    for k in range(y.shape[0]):
        if in_run and k > 0 and dt[k] > 0.0:
            run_t += dt[k]
        if k > 0 and dt[k] > 0.0:
            _predict_step(x, P, f, q, noise.q_diag, dt[k], aug.decay[k], aug.q_aug[k])
        hist.nis[k] = np.nan
        if status[k] == USED:
            for i in range(3):
                yk[i] = y[k, i]
                for j in range(n):
                    Hk[i, j] = H[k, i, j]
            # gate against the true per-sample residual variance
            nis = _innovation_nis(x, P, yk, Hk, noise.r_white + noise.r_corr_gate[k], PHt, S, L)
            hist.nis[k] = nis
            force = False
            if nis <= gate.chi2:
                in_run = False
                reopened = False
                run_t = 0.0
            else:
                if not in_run:
                    in_run = True
                    run_t = 0.0
                if reopen_due(0.0, run_t, gate.reopen_s) and np.isfinite(nis):
                    if not reopened:
                        for i in range(n_par):
                            P[i, i] += gate.reopen_var[i]
                        reopened = True
                    force = True
            if not (nis <= gate.chi2) and not force:
                status[k] = CHI2
            else:
                for i in range(3):
                    Ru[i, i] = noise.r_white + noise.r_corr_update[k]
                # the gate was applied above with the per-sample variance
                dx[:] = 0.0
                _, used = correct_work(dx, P, yk, Hk, Ru, np.inf, PHt, S, L, K, w3)
                if used:
                    for i in range(n):
                        x[i] += dx[i]
                    if force:
                        status[k] = REOPENED
                else:
                    status[k] = CHI2
        for i in range(hist.x.shape[1]):
            hist.x[k, i] = x[i]
            hist.sigma[k, i] = np.sqrt(max(P[i, i], 0.0))
    return status


def run_filter(x, P, y, H, dt, status, *args, **kwargs):
    """Deprecated: :func:`filter_flight` with the noise, gate, history and augmented-state
    arguments grouped. Old order after ``status``: r_white, r_corr_gate, r_corr_update,
    q_diag, gate, x_hist, sigma_hist, nis_out, decay, q_aug, reopen_s=inf, reopen_var=0."""
    import warnings

    warnings.warn("sahrs.calibration.filter.run_filter is deprecated; use filter_flight", DeprecationWarning, 2)
    names = ("r_white", "r_corr_gate", "r_corr_update", "q_diag", "gate", "x_hist", "sigma_hist", "nis_out", "decay",
             "q_aug", "reopen_s", "reopen_var")  # fmt: skip
    a = dict(zip(names, args), **kwargs)
    a.setdefault("reopen_s", np.inf)
    a.setdefault("reopen_var", np.zeros(12))
    return filter_flight(
        x, P, y, H, dt, status,
        FilterNoise(float(a["r_white"]), a["r_corr_gate"], a["r_corr_update"], a["q_diag"]),
        FilterGate(float(a["gate"]), float(a["reopen_s"]), np.asarray(a["reopen_var"], float)),
        FilterHistory(a["x_hist"], a["sigma_hist"], a["nis_out"]), FilterAugment(a["decay"], a["q_aug"]),
    )  # fmt: skip
