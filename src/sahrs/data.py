"""Typed containers for the data that flows between the parts of sahrs.

Pure numpy, SI units and radians. The split is structural and deliberate:

* :class:`SensorData` is everything the estimator may read. It has **no INS field**,
  so the estimator cannot depend on the INS (paper §2: the attitude must be truly
  redundant).
* :class:`InsData` is read only by the in-flight calibration (paper §5) and the INS
  monitor.
* :class:`TruthData` exists only in simulation and is read only by evaluation.

Missing samples are NaN (a sensor slower than the frame, a dropout). Arrays are
(N,) or (N, 3), one row per frame; ``time_s`` is strictly increasing.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SensorData", "InsData", "TruthData", "FlightRecord", "hold_last"]


def hold_last(values, *, leading: str = "nan") -> np.ndarray:
    """Zero-order hold over missing samples (a sensor slower than the frame, a dropout).

    Each NaN sample takes the last finite sample before it; for a 2-D array a row is a
    sample, missing when any of its values is not finite. ``leading`` says what the
    samples before the first finite one get: ``"nan"`` (they stay NaN) or ``"first"``
    (the first finite sample). An array with no finite sample is returned as it is.
    Returns a new float array.

    >>> hold_last([np.nan, 1.0, np.nan, 3.0])
    array([nan,  1.,  1.,  3.])
    >>> hold_last([np.nan, 1.0, np.nan], leading="first")
    array([1., 1., 1.])
    """
    x = np.array(values, dtype=float)
    ok = np.all(np.isfinite(x), axis=-1) if x.ndim == 2 else np.isfinite(x)
    if not ok.any():
        return x
    idx = np.where(ok, np.arange(ok.shape[0]), 0)
    np.maximum.accumulate(idx, out=idx)
    first = int(np.argmax(ok))
    if leading == "first":
        idx[:first] = first
    elif leading != "nan":
        raise ValueError(f"leading must be 'nan' or 'first', not {leading!r}")
    out = x[idx]
    if leading == "nan":
        out[:first] = np.nan
    return out


@dataclass(frozen=True)
class SensorData:
    """Sensor samples the SAHRS estimator uses (paper §2).

    Attributes
    ----------
    time_s : ndarray, shape (N,)
        Frame times, strictly increasing (s).
    gyro_b : ndarray, shape (N, 3)
        Measured body rates (p, q, r), rad/s (voted rate when redundant channels exist).
    mag_b_nT : ndarray, shape (N, 3)
        Raw magnetic-detector reading in body axes, nT (before calibration). NaN rows:
        no sample.
    tas_m_s, alpha, beta : ndarray, shape (N,)
        True airspeed (m/s), angle of attack and sideslip (rad), air-relative.
    baro_alt_m : ndarray, shape (N,)
        Barometric altitude (m).
    baro_alt_rate_m_s : ndarray, shape (N,)
        Barometric altitude rate hdot (m/s); all NaN when the air data gives none.
    load_factor_b : ndarray, shape (N, 3)
        Load factor n = -(specific force)/g0 in g (level flight: nz = +1).
    lat, lon : ndarray, shape (N,)
        Coarse geodetic position for the geomagnetic model (rad), independent of the INS.
    decimal_year : ndarray, shape (N,)
        Date for the geomagnetic model.
    gyro_channels_b : ndarray, shape (N, K, 3) or None
        Redundant gyro channels (rad/s) before voting, when the record has them.
    """

    time_s: np.ndarray
    gyro_b: np.ndarray
    mag_b_nT: np.ndarray
    tas_m_s: np.ndarray
    alpha: np.ndarray
    beta: np.ndarray
    baro_alt_m: np.ndarray
    baro_alt_rate_m_s: np.ndarray
    load_factor_b: np.ndarray
    lat: np.ndarray
    lon: np.ndarray
    decimal_year: np.ndarray
    gyro_channels_b: np.ndarray | None = None

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


@dataclass(frozen=True)
class InsData:
    """INS attitude (rad) and validity: for calibration and monitoring only."""

    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    valid: np.ndarray  # bool, shape (N,)


@dataclass(frozen=True)
class TruthData:
    """Simulation truth, read only by evaluation.

    ``segment`` holds ``"calm"``/``"hard"`` labels (object array) or None.
    ``field_b_nT`` is the true local field in body axes (IGRF plus crustal anomaly) when
    the simulation provides it; ``gyro_bias_b`` the true gyro bias (rad/s).
    """

    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    segment: np.ndarray | None = None
    field_b_nT: np.ndarray | None = None
    gyro_bias_b: np.ndarray | None = None


@dataclass(frozen=True)
class FlightRecord:
    """A whole flight: sensors, and optionally INS and truth, on one time base."""

    sensors: SensorData
    ins: InsData | None = None
    truth: TruthData | None = None
    meta: dict = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.sensors)
