"""The sensor-health layer frame by frame, for the streaming :class:`sahrs.estimator.Estimator`.

:class:`StreamingHealth` keeps the last ``window_s`` seconds of frames in a buffer and
runs :func:`sahrs.monitor.health.check_sensors` (the same kernels, the same rules) over
it at every frame (from the first frame of the window it judged clean); the newest
frame's flags and cleaned values are the answer. A frame's
verdict therefore depends on the ``window_s`` before it only: with the window longer than
what a check remembers (the 20 s airspeed window plus its hold, a magnetic hold, the
300-sample noise estimate) it equals the batch verdict, frame for frame; a hold longer
than the window is released earlier than in the batch (``tests/unit/test_health_stream.py``
measures the agreement). Cost: one pass over the window per frame (the window's frames
times the seven checks).

:class:`MonitoredEstimator` cleans each frame so, then calls ``Estimator.step``.
"""

from __future__ import annotations

import numpy as np

from sahrs.data import SensorData
from sahrs.errors import InputError
from sahrs.monitor.health import SENSORS, SensorHealthSettings, check_sensors

__all__ = ["StreamingHealth", "MonitoredEstimator"]

# buffer columns
_T, _GYRO, _MAG, _TAS, _ALPHA, _BETA, _ALT, _ALT_RATE, _NF = 0, slice(1, 4), slice(4, 7), 7, 8, 9, 10, 11, slice(12, 15)
_NCOL = 15


def _vec(x, n=3):
    if x is None:
        return np.full(n, np.nan)
    v = np.asarray(x, dtype=float).reshape(-1)
    if v.shape[0] != n:
        raise InputError(f"expected {n} values, got {v.shape[0]}")
    return v


class StreamingHealth:
    """Per-frame sensor health (``check_sensors`` over a sliding window).

    Parameters
    ----------
    settings : SensorHealthSettings, optional
    window_s : float
        Seconds of past frames each verdict is based on (default 120).
    """

    def __init__(self, settings: SensorHealthSettings | None = None, window_s: float = 120.0):
        if not (np.isfinite(window_s) and window_s > 0):
            raise InputError(f"window_s must be a finite number > 0, got {window_s!r}")
        self.settings = settings or SensorHealthSettings()
        self.window_s = float(window_s)
        self._buf = np.full((1024, _NCOL), np.nan)
        self._flags = np.zeros((1024, len(SENSORS)), np.uint8)  # this stream's verdicts
        self._n = 0

    def _append(self, row):
        if self._n and not row[_T] > self._buf[self._n - 1, _T]:
            raise InputError(f"time {row[_T]} s does not increase (last frame at {self._buf[self._n - 1, _T]} s)")
        old = self._buf[:self._n, _T] < row[_T] - self.window_s
        if old.any():
            keep = self._n - int(np.flatnonzero(~old)[0]) if (~old).any() else 0
            self._buf[:keep] = self._buf[self._n - keep:self._n]
            self._flags[:keep] = self._flags[self._n - keep:self._n]
            self._n = keep
        if self._n == self._buf.shape[0]:
            self._buf = np.concatenate([self._buf, np.full_like(self._buf, np.nan)])
            self._flags = np.concatenate([self._flags, np.zeros_like(self._flags)])
        self._buf[self._n] = row
        self._flags[self._n] = 0
        self._n += 1

    def check(self, time_s, gyro_b, mag_b_nT=None, tas_m_s=np.nan, alpha=np.nan, beta=np.nan,
              baro_alt_m=np.nan, baro_alt_rate_m_s=np.nan, load_factor_b=None):
        """One frame (units as :class:`sahrs.data.SensorData`; missing: None or NaN).

        Returns
        -------
        cleaned : dict
            The frame's samples, keyword names as here, bad ones NaN.
        flags : dict str -> int
            :class:`sahrs.monitor.HealthFlag` bits of this frame per name in
            :data:`sahrs.monitor.SENSORS`.
        """
        row = np.empty(_NCOL)
        row[_T] = float(time_s)
        row[_GYRO] = _vec(gyro_b)
        row[_MAG] = _vec(mag_b_nT)
        row[[_TAS, _ALPHA, _BETA, _ALT, _ALT_RATE]] = (tas_m_s, alpha, beta, baro_alt_m, baro_alt_rate_m_s)
        row[_NF] = _vec(load_factor_b)
        self._append(row)
        # the window begins at a frame this stream judged clean for every sensor (a
        # check must not take a wild sample for its first reference)
        clean = np.flatnonzero(~self._flags[:self._n - 1].any(axis=1))
        b = self._buf[(clean[0] if clean.size else 0):self._n]
        nan = np.full(b.shape[0], np.nan)
        sensors = SensorData(
            time_s=b[:, _T], gyro_b=b[:, _GYRO], mag_b_nT=b[:, _MAG], tas_m_s=b[:, _TAS],
            alpha=b[:, _ALPHA], beta=b[:, _BETA], baro_alt_m=b[:, _ALT], baro_alt_rate_m_s=b[:, _ALT_RATE],
            load_factor_b=b[:, _NF], lat=nan, lon=nan, decimal_year=nan,
        )
        c, health = check_sensors(sensors, self.settings)
        cleaned = {
            "mag_b_nT": c.mag_b_nT[-1].copy(), "tas_m_s": float(c.tas_m_s[-1]), "alpha": float(c.alpha[-1]),
            "beta": float(c.beta[-1]), "baro_alt_m": float(c.baro_alt_m[-1]),
            "baro_alt_rate_m_s": float(c.baro_alt_rate_m_s[-1]), "load_factor_b": c.load_factor_b[-1].copy(),
        }
        flags = {name: int(health.flags[name][-1]) for name in SENSORS}
        self._flags[self._n - 1] = [flags[name] for name in SENSORS]
        return cleaned, flags


class MonitoredEstimator:
    """The streaming estimator behind the streaming health layer.

    >>> from sahrs.monitor.health_stream import MonitoredEstimator
    >>> m = MonitoredEstimator()
    >>> fe, flags = m.step(0.0, gyro_b=(0.0, 0.0, 0.0))
    >>> fe.aligned, flags["mag"]
    (False, 0)

    Parameters
    ----------
    settings : sahrs.estimator.Settings, optional
    calibration : sahrs.calibration.Calibration, optional
    health : SensorHealthSettings, optional
    window_s : float
        The health layer's window (:class:`StreamingHealth`).
    field_n_nT : optional
        As for ``Estimator``.
    """

    def __init__(self, settings=None, calibration=None, *, health: SensorHealthSettings | None = None,
                 window_s: float = 120.0, field_n_nT=None):
        from sahrs.estimator import Estimator

        self.health = StreamingHealth(health, window_s)
        kw = {} if field_n_nT is None else {"field_n_nT": field_n_nT}
        self.estimator = Estimator(settings, calibration, **kw)

    def step(self, time_s, gyro_b, mag_b_nT=None, tas_m_s=np.nan, alpha=np.nan, beta=np.nan,
             baro_alt_m=np.nan, baro_alt_rate_m_s=np.nan, load_factor_b=None,
             lat=np.nan, lon=np.nan, decimal_year=np.nan):
        """Clean one frame, then ``Estimator.step`` on it; returns (FrameEstimate, flags)."""
        cleaned, flags = self.health.check(time_s, gyro_b, mag_b_nT, tas_m_s, alpha, beta,
                                           baro_alt_m, baro_alt_rate_m_s, load_factor_b)
        fe = self.estimator.step(time_s, gyro_b, lat=lat, lon=lon, decimal_year=decimal_year, **cleaned)
        return fe, flags
