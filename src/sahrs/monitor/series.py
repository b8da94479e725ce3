"""Time-series primitives of the INS monitor (:mod:`sahrs.monitor.ins_monitor`).

A free-running body attitude integrated from body rates (only its increments are
used), a rotation path that fades with a time constant, and trailing windows over
frames: their first frame, the fraction of frames where a flag holds, and the time
since the current run of a flag began.
"""

from __future__ import annotations

import numpy as np
from numba import njit

__all__ = ["integrate_rates", "decayed_path", "window_start", "fraction_in_window", "run_duration"]


@njit(cache=True)
def integrate_rates(t, omega):
    """Free-running body attitude from body rates: ``Q[k] = Q[k-1] exp([omega[k] dt])``.

    Only increments ``Q[j]^T Q[k]`` are used (the absolute value drifts freely).
    Interval-averaged rates (sample k covers (t[k-1], t[k]]), as the sensors deliver.
    """
    n = t.shape[0]
    Q = np.empty((n, 3, 3))
    C = np.eye(3)
    Q[0] = C
    for k in range(1, n):
        dt = t[k] - t[k - 1]
        a = omega[k] * dt
        th = np.sqrt(a[0] ** 2 + a[1] ** 2 + a[2] ** 2)
        K = np.array([[0.0, -a[2], a[1]], [a[2], 0.0, -a[0]], [-a[1], a[0], 0.0]])
        if th < 1e-8:
            A = 1.0 - th * th / 6.0
            B = 0.5 - th * th / 24.0
        else:
            A = np.sin(th) / th
            B = (1.0 - np.cos(th)) / (th * th)
        R = np.eye(3) + A * K + B * (K @ K)
        C = C @ R
        # re-orthonormalize: C <- C - 0.5 C (C^T C - I)
        C = C - 0.5 * C @ (C.T @ C - np.eye(3))
        Q[k] = C
    return Q


@njit(cache=True)
def decayed_path(t, step, tau):
    """``P[k] = P[k-1] exp(-dt/tau) + step[k]``: recent rotation, fading with tau."""
    n = t.shape[0]
    P = np.empty(n)
    acc = 0.0
    for k in range(n):
        if k > 0:
            acc *= np.exp(-(t[k] - t[k - 1]) / tau)
        acc += step[k]
        P[k] = acc
    return P


def window_start(t, width):
    """Index of the first frame inside ``(t_k - width, t_k]`` for every k."""
    return np.searchsorted(t, t - width, side="right")


def fraction_in_window(flag, start):
    """Fraction of frames in ``[start_k, k]`` where ``flag`` holds."""
    cs = np.concatenate(([0], np.cumsum(flag, dtype=np.int64)))
    k = np.arange(flag.shape[0])
    n = k - start + 1
    return (cs[k + 1] - cs[start]) / n


def run_duration(flag, t):
    """Time since the start of the current run of True in ``flag`` (NaN outside runs)."""
    n = flag.shape[0]
    idx = np.where(~flag, np.arange(n), -1)
    last_false = np.maximum.accumulate(idx) if n else idx
    # run starts at last_false + 1
    start = last_false + 1
    dur = np.full(n, np.nan)
    on = flag & (start < n)
    dur[on] = t[np.arange(n)[on]] - t[start[on]]
    return dur
