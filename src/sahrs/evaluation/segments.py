"""Calm and hard maneuvering: labels from the record, or a documented classification.

Simulated records carry a ``segment`` column (``calm``/``hard``) from the scenario. For
other records (real flights, INS references) :func:`classify_segments` labels each sample
by the rule below (thresholds in :class:`SegmentRule`):

1. Smooth the load factor and the measured body rates with a centred 1 s moving average
   (turbulence and sensor noise are not maneuvers).
2. A sample is *hard* when any of these holds:
   ``nz > 1.5 g`` or ``nz < 0.5 g`` (a 48 deg level turn is 1.5 g), ``|ny| > 0.2 g``,
   ``|p| > 30 deg/s``, ``|q| > 10 deg/s``, ``|r| > 10 deg/s``, and, when a reference
   attitude is given, ``|roll| > 60 deg`` or ``|pitch| > 45 deg``.
3. Hard stretches are widened by 2 s on each side, and calm gaps shorter than 10 s between
   two hard stretches become hard (one maneuver sequence, not several).

Everything else is *calm*. A sustained 30 deg coordinated turn (1.15 g, 1-3 deg/s of yaw
rate) is calm, as in the paper's "calm maneuvering".
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["SegmentRule", "classify_segments", "runs", "CALM", "HARD"]

CALM = "calm"
HARD = "hard"


@dataclass(frozen=True)
class SegmentRule:
    """Thresholds of the calm/hard classification (see the module docstring)."""

    smooth_s: float = 1.0
    nz_max_g: float = 1.5
    nz_min_g: float = 0.5
    ny_max_g: float = 0.2
    p_max_deg_s: float = 30.0
    q_max_deg_s: float = 10.0
    r_max_deg_s: float = 10.0
    roll_max_deg: float = 60.0
    pitch_max_deg: float = 45.0
    widen_s: float = 2.0
    merge_gap_s: float = 10.0


def runs(mask) -> list[tuple[int, int]]:
    """Contiguous runs of True in a boolean array, as ``(start, stop)`` index pairs.

    >>> runs(np.array([0, 1, 1, 0, 1], bool))
    [(1, 3), (4, 5)]
    """
    m = np.asarray(mask, dtype=bool).astype(np.int8)
    if m.size == 0:
        return []
    d = np.diff(np.r_[0, m, 0])
    starts = np.flatnonzero(d == 1)
    stops = np.flatnonzero(d == -1)
    return list(zip(starts.tolist(), stops.tolist()))


def _moving_average(x, window: int):
    """Centred moving average along axis 0, NaN-aware, same length."""
    x = np.asarray(x, dtype=float)
    if window <= 1:
        return x
    finite = np.isfinite(x)
    xz = np.where(finite, x, 0.0)
    kernel = np.ones(window)

    def conv(a):
        return np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, a)

    total = conv(xz)
    count = conv(finite.astype(float))
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(count > 0, total / np.maximum(count, 1.0), np.nan)


def classify_segments(time_s, load_factor_b, gyro_b, roll=None, pitch=None, rule: SegmentRule | None = None):
    """Label each sample ``"calm"`` or ``"hard"`` by the documented rule.

    Parameters
    ----------
    time_s : ndarray, shape (N,)
        Strictly increasing times (s).
    load_factor_b : ndarray, shape (N, 3)
        Load factor n = -(specific force)/g0, g.
    gyro_b : ndarray, shape (N, 3)
        Measured body rates, rad/s.
    roll, pitch : ndarray, shape (N,), optional
        Reference attitude (rad); adds the attitude criteria when given.
    rule : SegmentRule, optional

    Returns
    -------
    ndarray of str (object), shape (N,)
    """
    rule = rule or SegmentRule()
    t = np.asarray(time_s, dtype=float)
    n = len(t)
    if n == 0:
        return np.array([], dtype=object)
    dt = float(np.median(np.diff(t))) if n > 1 else 1.0
    dt = dt if dt > 0 else 1.0
    window = max(1, int(round(rule.smooth_s / dt)))
    nf = _moving_average(load_factor_b, window)
    w = np.degrees(_moving_average(gyro_b, window))
    with np.errstate(invalid="ignore"):
        hard = (
            (nf[:, 2] > rule.nz_max_g)
            | (nf[:, 2] < rule.nz_min_g)
            | (np.abs(nf[:, 1]) > rule.ny_max_g)
            | (np.abs(w[:, 0]) > rule.p_max_deg_s)
            | (np.abs(w[:, 1]) > rule.q_max_deg_s)
            | (np.abs(w[:, 2]) > rule.r_max_deg_s)
        )
        if roll is not None:
            hard |= np.abs(np.degrees(np.asarray(roll, float))) > rule.roll_max_deg
        if pitch is not None:
            hard |= np.abs(np.degrees(np.asarray(pitch, float))) > rule.pitch_max_deg
    # widen each hard stretch, then merge short calm gaps
    out = np.zeros(n, dtype=bool)
    for a, b in runs(hard):
        lo = np.searchsorted(t, t[a] - rule.widen_s, side="left")
        hi = np.searchsorted(t, t[b - 1] + rule.widen_s, side="right")
        out[lo:hi] = True
    hard_runs = runs(out)
    for (a0, b0), (a1, _b1) in zip(hard_runs[:-1], hard_runs[1:]):
        if t[a1] - t[b0 - 1] < rule.merge_gap_s:
            out[b0:a1] = True
    return np.where(out, HARD, CALM).astype(object)
