"""What the calibrations compare the detector with: the model field in body axes.

Both the in-flight filter and the ground calibration need, per sample, the reference
field in NED (IGRF at the aircraft's coarse position and date, or a surveyed local
field on a compass rose) and the INS attitude that rotates it into body axes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sahrs.errors import CalibrationError, InputError
from sahrs.rotation import dcm_from_euler, euler_from_dcm

__all__ = [
    "reference_field_n",
    "ins_attitude",
    "ResidualStats",
    "residual_stats",
    "ground_speed_m_s",
    "local_position_m",
    "attitude_sensitivity",
]

_EARTH_RADIUS_M = 6_371_000.0


def reference_field_n(sensors, field_n_nT=None, step_s: float = 1.0) -> np.ndarray:
    """Reference field in NED (nT) per sample, shape (N, 3).

    Parameters
    ----------
    sensors : SensorData
        Uses ``lat``, ``lon`` (rad), ``baro_alt_m`` and ``decimal_year``.
    field_n_nT : array_like, shape (3,) or (N, 3), optional
        A known local field (surveyed compass rose, or a test) used instead of IGRF.
    step_s : float
        IGRF is evaluated every ``step_s`` seconds and interpolated linearly in between
        (the field changes by a few nT per km: far below the noise).

    Raises
    ------
    CalibrationError
        Position or date missing where IGRF is needed.
    """
    n = len(sensors)
    if field_n_nT is not None:
        f = np.asarray(field_n_nT, dtype=float)
        if f.shape == (3,):
            f = np.broadcast_to(f, (n, 3)).copy()
        if f.shape != (n, 3) or not np.all(np.isfinite(f)):
            raise InputError(f"reference field must be finite, shape (3,) or ({n}, 3); got {f.shape}")
        return f
    from sahrs.igrf import field_ned  # lazily: the core works without it for given fields

    lat = np.asarray(sensors.lat, float)
    lon = np.asarray(sensors.lon, float)
    alt = np.asarray(sensors.baro_alt_m, float)
    year = np.asarray(sensors.decimal_year, float)
    ok = np.isfinite(lat) & np.isfinite(lon) & np.isfinite(year)
    if not np.any(ok):
        raise CalibrationError("no position/date in the record (lat, lon, date): cannot evaluate IGRF")
    t = np.asarray(sensors.time_s, float)
    idx = np.flatnonzero(ok)
    alt_f = np.where(np.isfinite(alt), alt, np.nanmedian(alt) if np.any(np.isfinite(alt)) else 0.0)
    # evaluate on a sparse grid of valid samples, interpolate per axis
    if len(idx) > 2:
        keep = [idx[0]]
        for i in idx[1:]:
            if t[i] - t[keep[-1]] >= step_s:
                keep.append(i)
        if keep[-1] != idx[-1]:
            keep.append(idx[-1])
        keep = np.asarray(keep)
    else:
        keep = idx
    f_sparse = np.asarray(field_ned(lat[keep], lon[keep], alt_f[keep], year[keep]), float).reshape(-1, 3)
    out = np.empty((n, 3))
    for a in range(3):
        out[:, a] = np.interp(t, t[keep], f_sparse[:, a])
    return out


def ins_attitude(ins, n: int):
    """INS body-to-NED matrices (N, 3, 3) and the per-sample validity (N,) bool.

    A sample is valid when the INS flags it valid and its three angles are finite.
    """
    if ins is None:
        raise CalibrationError(
            "the record has no INS attitude (columns ins_roll_deg, ins_pitch_deg, ins_heading_deg): "
            "the calibration needs the reference attitude (in flight: the INS; on a swing: the surveyed headings)"
        )
    roll = np.asarray(ins.roll, float)
    pitch = np.asarray(ins.pitch, float)
    heading = np.asarray(ins.heading, float)
    valid = np.asarray(ins.valid, bool) & np.isfinite(roll) & np.isfinite(pitch) & np.isfinite(heading)
    if roll.shape != (n,):
        raise InputError(f"INS data has {roll.shape[0]} rows, sensors {n}")
    C_bn = dcm_from_euler(np.where(valid, roll, 0.0), np.where(valid, pitch, 0.0), np.where(valid, heading, 0.0))
    return C_bn, valid


def local_position_m(sensors):
    """Horizontal position (m) north and east of the first fix, and altitude (m).

    Flat-earth local coordinates from the coarse position, NaN positions bridged
    linearly; altitude from ``baro_alt_m`` (bridged; zeros when absent). Returns
    ``(north, east, alt)``, each shape (N,), or None when fewer than two positions
    are known.
    """
    t = np.asarray(sensors.time_s, float)
    lat = np.asarray(sensors.lat, float)
    lon = np.asarray(sensors.lon, float)
    ok = np.isfinite(lat) & np.isfinite(lon)
    if np.count_nonzero(ok) < 2:
        return None
    la = np.interp(t, t[ok], lat[ok])
    lo = np.interp(t, t[ok], np.unwrap(lon[ok]))
    north = (la - la[0]) * _EARTH_RADIUS_M
    east = (lo - lo[0]) * _EARTH_RADIUS_M * np.cos(np.mean(la))
    alt = np.asarray(sensors.baro_alt_m, float)
    fa = np.isfinite(alt)
    alt = np.interp(t, t[fa], alt[fa]) if np.count_nonzero(fa) >= 2 else np.zeros_like(t)
    return north, east, alt


def ground_speed_m_s(sensors) -> np.ndarray:
    """Ground speed (m/s, shape (N,)) from the coarse position, smoothed over ~2 s.

    NaN positions are bridged; with no usable position the true airspeed is used.
    """
    t = np.asarray(sensors.time_s, float)
    n = len(t)
    pos = local_position_m(sensors)
    if pos is None:
        tas = np.asarray(sensors.tas_m_s, float)
        return np.where(np.isfinite(tas), tas, 0.0)
    north, east, _ = pos
    # central differences over a window of ~2 s
    dt_med = float(np.median(np.diff(t))) if n > 1 else 1.0
    w = max(1, int(round(1.0 / max(dt_med, 1e-6))))
    i0 = np.clip(np.arange(n) - w, 0, n - 1)
    i1 = np.clip(np.arange(n) + w, 0, n - 1)
    span = np.maximum(t[i1] - t[i0], 1e-9)
    v = np.hypot(north[i1] - north[i0], east[i1] - east[i0]) / span
    return v


def attitude_sensitivity(C_bn, field_n_nT) -> np.ndarray:
    """Derivative of the reference field in body axes, ``C_nb f``, with respect to the
    Euler angles (roll, pitch, heading) of ``C_bn``.

    Parameters
    ----------
    C_bn : ndarray, shape (N, 3, 3)
    field_n_nT : ndarray, shape (N, 3)

    Returns
    -------
    ndarray, shape (N, 3, 3), nT/rad: column j is d(C_nb f)/d(angle j). A constant INS
    attitude error ``e`` (rad) changes the reference by about ``D @ e``.
    """
    roll, pitch, heading = euler_from_dcm(C_bn)
    f = np.asarray(field_n_nT, float)
    base = np.einsum("nji,nj->ni", C_bn, f)
    eps = 1e-6
    out = np.empty(base.shape + (3,))
    for j in range(3):
        ang = [roll.copy(), pitch.copy(), heading.copy()]
        ang[j] = ang[j] + eps
        out[:, :, j] = (np.einsum("nji,nj->ni", dcm_from_euler(*ang), f) - base) / eps
    return out


@dataclass(frozen=True)
class ResidualStats:
    """Residual of a (calibrated) reading against a reference field, body axes.

    Attributes
    ----------
    rms_nT : ndarray, shape (3,)
        Per-axis rms (nT).
    rms_norm_nT : float
        rms of the residual vector's length (nT).
    max_norm_nT : float
        Largest residual length (nT).
    n_samples : int
    """

    rms_nT: np.ndarray
    rms_norm_nT: float
    max_norm_nT: float
    n_samples: int

    def to_dict(self) -> dict:
        return {
            "rms_x_nT": float(self.rms_nT[0]),
            "rms_y_nT": float(self.rms_nT[1]),
            "rms_z_nT": float(self.rms_nT[2]),
            "rms_norm_nT": float(self.rms_norm_nT),
            "max_norm_nT": float(self.max_norm_nT),
            "n_samples": int(self.n_samples),
        }


def residual_stats(residual_nT, mask=None) -> ResidualStats:
    """:class:`ResidualStats` of residual rows (N, 3) where ``mask`` (and finite)."""
    r = np.asarray(residual_nT, float)
    ok = np.all(np.isfinite(r), axis=1)
    if mask is not None:
        ok &= np.asarray(mask, bool)
    r = r[ok]
    if r.shape[0] == 0:
        return ResidualStats(np.full(3, np.nan), float("nan"), float("nan"), 0)
    norm = np.linalg.norm(r, axis=1)
    return ResidualStats(np.sqrt(np.mean(r**2, axis=0)), float(np.sqrt(np.mean(norm**2))), float(norm.max()), int(r.shape[0]))
