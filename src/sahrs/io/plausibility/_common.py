"""What the plausibility checks share: the finding, unit factors and the statistics over a record."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class Finding:
    """One implausible column: its name(s), the message and the measured figure."""

    columns: tuple[str, ...]
    message: str
    figure: float


def _near(ratio: float, factor: float, tol: float) -> bool:
    """``ratio`` within a factor ``exp(tol)`` of ``factor`` (both positive)."""
    return ratio > 0 and math.isfinite(ratio) and abs(math.log(ratio / factor)) < tol


def _likely_unit(ratio: float, units: dict[str, float], tol: float = 0.15) -> str | None:
    if not (ratio > 0 and math.isfinite(ratio)):
        return None
    name, factor = min(units.items(), key=lambda item: abs(math.log(ratio / item[1])))  # the nearest
    return name if abs(math.log(ratio / factor)) < tol else None


def _running_mean(x: np.ndarray, m: int) -> np.ndarray:
    """Means of ``m`` consecutive rows (valid part only: ``len(x) - m + 1`` rows)."""
    c = np.cumsum(np.concatenate([np.zeros((1,) + x.shape[1:]), x], axis=0), axis=0)
    return (c[m:] - c[:-m]) / m


def _integral(x: np.ndarray, t: np.ndarray) -> np.ndarray:
    """Cumulative trapezoidal integral of ``x`` (N,) or (N, k) over ``t``, 0 at the first row."""
    x = np.asarray(x, float)
    # 0.5 (a + b) dt = (a + b) (0.5 dt) exactly: halving rounds nothing
    half_dt = (0.5 * np.diff(t)).reshape((-1,) + (1,) * (x.ndim - 1))
    step = x[1:] + x[:-1]
    step *= half_dt
    out = np.empty(x.shape)
    out[0] = 0.0
    np.cumsum(step, axis=0, out=out[1:])
    return out


def _robust_slope(x: np.ndarray, y: np.ndarray) -> tuple[float, float]:
    """Slope of ``y`` on ``x`` with an intercept, refitted without the points beyond 4 rms of
    the first fit's residual (a glitch; not median deviations: where most points are level
    flight their median deviation is the noise, and every climb would be cut), and the
    correlation of those kept (NaN, NaN where ``x`` or ``y`` does not vary)."""
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    for _ in range(2):
        if x.shape[0] < 3:
            return math.nan, math.nan
        x0, y0 = x - x.mean(), y - y.mean()
        sxx, syy = float(np.sum(x0 * x0)), float(np.sum(y0 * y0))
        if not (sxx > 0 and syy > 0):
            return math.nan, math.nan
        k = float(np.sum(x0 * y0) / sxx)
        res = y0 - k * x0
        keep = np.abs(res) <= 4.0 * float(np.sqrt(np.mean(res * res))) + 1e-12
        corr = float(np.sum(x0 * y0) / math.sqrt(sxx * syy))
        x, y = x[keep], y[keep]
    return k, corr
