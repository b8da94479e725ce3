"""Crustal magnetic anomaly: a smooth, physically consistent field that IGRF does not model.

IGRF (degree 13) describes the core field only; magnetised rocks of the crust add an
anomaly of tens to hundreds of nT over the Fennoscandian shield (up to thousands over
ore bodies), with wavelengths of kilometres to hundreds of kilometres, weaker with
height. The simulated detector sees IGRF plus this anomaly, so that the estimator's
model of the field is never exactly the truth.

The anomaly is a potential field in the source-free air above the ground: a sum of K
harmonic plane waves of the local horizontal position (north x, east y, metres from
a reference point) decaying upwards,

    V = sum_k A_k cos(k_k . (x, y) + phase_k) exp(-|k_k| (h - h_ref)),

so that ``laplacian(V) = 0`` and ``b = -grad V`` is curl- and divergence-free, as a
real anomaly field is. In NED: ``b_N = -dV/dx``, ``b_E = -dV/dy``, ``b_D = +dV/dh``.
Wavelengths are drawn log-uniformly, directions uniformly, and the amplitudes scaled
so that the rms of the vertical component at ``h_ref`` is ``rms_nT`` (the horizontal
components are about 1/sqrt(2) of that).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["AnomalyConfig", "CrustalAnomaly"]

_EARTH_RADIUS_M = 6371000.0


@dataclass(frozen=True)
class AnomalyConfig:
    """Crustal anomaly settings.

    Attributes
    ----------
    rms_nT : float
        Rms of the vertical component at ``ref_alt_m`` (0: no anomaly).
    min_wavelength_km, max_wavelength_km : float
        Range of the horizontal wavelengths (log-uniform).
    n_waves : int
        Number of plane waves.
    ref_alt_m : float
        Altitude at which ``rms_nT`` holds; the field is weaker above, stronger below.
    """

    rms_nT: float = 150.0
    min_wavelength_km: float = 8.0
    max_wavelength_km: float = 120.0
    n_waves: int = 24
    ref_alt_m: float = 2000.0

    def __post_init__(self):
        if self.rms_nT < 0:
            raise ValueError("anomaly.rms_nT must be >= 0")
        if not 0 < self.min_wavelength_km <= self.max_wavelength_km:
            raise ValueError("anomaly wavelengths must satisfy 0 < min_wavelength_km <= max_wavelength_km")
        if self.n_waves < 1:
            raise ValueError("anomaly.n_waves must be >= 1")


class CrustalAnomaly:
    """One random anomaly field around a reference point.

    Parameters
    ----------
    config : AnomalyConfig
    rng : numpy.random.Generator
    lat0, lon0 : float
        Reference point (rad): horizontal positions are measured from it.
    """

    def __init__(self, config: AnomalyConfig, rng: np.random.Generator, lat0: float, lon0: float):
        self.config = config
        self.lat0 = float(lat0)
        self.lon0 = float(lon0)
        k = config.n_waves
        lam = np.exp(rng.uniform(np.log(config.min_wavelength_km), np.log(config.max_wavelength_km), k)) * 1e3
        direction = rng.uniform(0.0, 2 * np.pi, k)
        self.kx = 2 * np.pi / lam * np.cos(direction)
        self.ky = 2 * np.pi / lam * np.sin(direction)
        self.kk = 2 * np.pi / lam
        self.phase = rng.uniform(0.0, 2 * np.pi, k)
        weights = rng.rayleigh(1.0, k)
        # b_D amplitude of wave k is A_k |k|; rms of b_D = sqrt(sum (A_k |k|)^2 / 2).
        amp = weights * np.sqrt(2.0 / np.sum(weights**2)) * config.rms_nT
        self.A = amp / self.kk

    def field_n(self, lat, lon, alt_m) -> np.ndarray:
        """Anomaly field in NED (nT) at geodetic positions (rad, m); shape (..., 3)."""
        lat = np.asarray(lat, dtype=float)
        lon = np.asarray(lon, dtype=float)
        alt = np.asarray(alt_m, dtype=float)
        x = (lat - self.lat0) * _EARTH_RADIUS_M
        dlon = (lon - self.lon0 + np.pi) % (2 * np.pi) - np.pi
        y = dlon * _EARTH_RADIUS_M * np.cos(self.lat0)
        if self.config.rms_nT == 0:
            return np.zeros(np.broadcast(x, y, alt).shape + (3,))
        arg = x[..., None] * self.kx + y[..., None] * self.ky + self.phase
        decay = np.exp(-self.kk * (alt[..., None] - self.config.ref_alt_m))
        s = np.sin(arg) * decay * self.A
        c = np.cos(arg) * decay * self.A
        b_n = np.sum(s * self.kx, axis=-1)
        b_e = np.sum(s * self.ky, axis=-1)
        b_d = -np.sum(c * self.kk, axis=-1)
        return np.stack([b_n, b_e, b_d], axis=-1)

    def potential(self, lat, lon, alt_m) -> np.ndarray:
        """The scalar potential V (nT m), for tests (b = -grad V)."""
        lat = np.asarray(lat, dtype=float)
        lon = np.asarray(lon, dtype=float)
        alt = np.asarray(alt_m, dtype=float)
        x = (lat - self.lat0) * _EARTH_RADIUS_M
        y = ((lon - self.lon0 + np.pi) % (2 * np.pi) - np.pi) * _EARTH_RADIUS_M * np.cos(self.lat0)
        arg = x[..., None] * self.kx + y[..., None] * self.ky + self.phase
        decay = np.exp(-self.kk * (alt[..., None] - self.config.ref_alt_m))
        return np.sum(self.A * np.cos(arg) * decay, axis=-1)
