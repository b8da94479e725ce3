"""Does the reported 1-sigma mean what it says? The normalized errors of one flight, judged.

The figure is the rms of ``z = error / reported sigma``: 1 when the sigma is right. The
project's band for it is :data:`LOWER`-:data:`UPPER` (1/4-2: the reported sigma is an
upper bound, docs/estimator.md section 6b, so it may be up to four times the rms error,
never less than half of it). On one flight that band alone misjudges: the errors of an
attitude estimator are correlated over minutes (one realization of the sensor biases per
flight), so a 6-minute calm flight holds only a few independent errors and a correct
sigma can give an rms of 0.3 or 2.5 there. The judgement therefore also accepts the
99 % interval that a correct sigma gives with the flight's number of independent errors:

* ``N_eff = N / (1 + 2 sum_k rho_k)`` with ``rho_k`` the autocorrelation of ``z`` about
  zero (a bias counts as correlation), summed up to its first drop below 0.05;
* the interval of the rms of ``N_eff`` independent N(0, 1) samples, from the chi-square
  quantiles with ``N_eff`` degrees of freedom (Wilson-Hilferty approximation).

A value inside ``[min(LOWER, lo), max(UPPER, hi)]`` passes. On a long flight (N_eff of
tens) the interval is narrower than the band and the band decides.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

__all__ = ["LOWER", "UPPER", "ConsistencyBand", "effective_samples", "rms_band", "consistency_band"]

LOWER = 0.25
"""Smallest rms of the normalized errors accepted: a reported sigma at most four times the
rms error (it is built as an upper bound for errors correlated over tens of seconds)."""
UPPER = 2.0
"""Largest rms of the normalized errors accepted: errors at most twice the reported sigma."""


def effective_samples(z) -> float:
    """Number of independent samples in the series ``z`` (N,): ``N / (1 + 2 sum rho_k)``
    with the autocorrelation ``rho_k`` about zero, summed up to its first drop below 0.05
    (FFT). At least 1 (for N >= 1); N when z is zero throughout."""
    z = np.asarray(z, dtype=float)
    n = z.size
    if n < 2:
        return float(n)
    f = np.fft.rfft(z, 2 * n)
    ac = np.fft.irfft(f * np.conj(f))[:n]
    if not ac[0] > 0.0:  # z == 0 throughout: no sign of correlation, and an impossible rms
        return float(n)
    rho = ac / ac[0]
    stop = int(np.argmax(rho < 0.05)) if np.any(rho < 0.05) else n
    tau = 1.0 + 2.0 * float(np.sum(rho[1:stop]))
    return float(max(1.0, n / tau))


def rms_band(n_eff: float, z_p: float = 2.576) -> tuple[float, float]:
    """Two-sided interval (99 % for the default ``z_p``) of the rms of ``n_eff`` independent
    N(0, 1) samples (Wilson-Hilferty approximation of the chi-square quantiles, lower end
    clamped at 0)."""
    k = max(float(n_eff), 1.0)
    a, b = 1.0 - 2.0 / (9.0 * k), z_p * math.sqrt(2.0 / (9.0 * k))
    return float(math.sqrt(max(a - b, 0.0) ** 3)), float(math.sqrt((a + b) ** 3))


@dataclass(frozen=True)
class ConsistencyBand:
    """The judgement of one axis: ``value`` (rms of z), ``n_eff``, the interval ``lo``-``hi``
    a correct sigma gives, and the accepted range ``lower``-``upper``."""

    value: float
    n_eff: float
    lo: float
    hi: float
    lower: float
    upper: float

    @property
    def passed(self) -> bool:
        return bool(self.lower <= self.value <= self.upper)


def consistency_band(z, lower: float = LOWER, upper: float = UPPER) -> ConsistencyBand:
    """Judge the normalized errors ``z`` (N,) of one flight (module docstring)."""
    z = np.asarray(z, dtype=float)
    if z.size == 0:
        return ConsistencyBand(math.nan, 0.0, math.nan, math.nan, lower, upper)
    value = float(np.sqrt(np.mean(z**2)))
    n_eff = effective_samples(z)
    lo, hi = rms_band(n_eff)
    return ConsistencyBand(value, n_eff, lo, hi, min(lower, lo), max(upper, hi))
