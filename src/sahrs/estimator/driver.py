"""Batch and streaming front ends of the SAHRS EKF; both run :func:`sahrs.estimator.ekf.run_frames`.

The estimator reads only :class:`sahrs.data.SensorData` (which has no INS field: the
attitude stays independent of the INS, paper §2), an optional stored magnetic
calibration (paper §5) and :class:`~sahrs.estimator.settings.Settings`.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass
from typing import NamedTuple

import numpy as np
from numba import njit

from sahrs.calibration.model import Calibration
from sahrs.data import SensorData
from sahrs.errors import InputError
from sahrs.estimator import ekf
from sahrs.validation import check_sample
from sahrs.estimator.settings import Settings

__all__ = ["Status", "MEASUREMENTS", "Estimates", "FrameEstimate", "Estimator", "run_batch", "reference_field"]

MEASUREMENTS = ("mag", "pitch", "roll")
"""Measurement groups, the columns of ``Estimates.status`` and ``Estimates.nis``."""


class Status(enum.IntEnum):
    """Why a measurement group was or was not used in a frame."""

    USED = 0
    """Used: the update was applied (pitch/roll: the sample entered the averaging block,
    or, on the frame that closes a block, the block's update was applied)."""
    NO_SAMPLE = 1
    """The sensor has no new sample in this frame (NaN, slower rate, dropout)."""
    CONDITIONS = 2
    """The measurement's assumptions do not hold (roll gating, vertical flight, fast
    rotation) or too few valid samples in the block."""
    CHI2 = 3
    """Rejected by the chi-square gate on its normalized innovation."""
    DISTURBANCE = 4
    """Magnetic sample rejected: strength or dip disagrees with IGRF."""
    INVALID = 5
    """Input NaN in part, out of range, or no reference field (position/date)."""
    ALIGNING = 6
    """Before alignment (initialization without INS still running)."""


@dataclass(frozen=True)
class Estimates:
    """Estimator output, one row per input frame (angles in rad, true heading).

    Attributes
    ----------
    time_s : (N,)
    roll, pitch, heading : (N,)
        ZYX Euler angles (paper §3.1 formulas); heading true, in [-pi, pi). NaN before
        the provisional attitude exists.
    mag_heading : (N,)
        Magnetic heading: heading minus the IGRF declination.
    roll_sigma, pitch_sigma, heading_sigma : (N,)
        1-sigma from the filter covariance (rad).
    C_bn : (N, 3, 3)
    gyro_bias_b : (N, 3)
        Gyro-bias estimate (rad/s).
    mag_bias_b_nT : (N, 3)
        Residual magnetic-bias estimate (nT).
    air_data_bias : (N, 4)
        Estimates of the air-data error states ``AIR_BIAS``: alpha-vane bias (rad),
        beta-vane bias (rad), lateral load-factor bias (g), relative error of the
        load-factor roll's numerator (docs/estimator.md section 3a); 0 for a state with
        zero prior sigma. NaN in files that do not have them.
    aligned : (N,) bool
    status : (N, 3) int8
        :class:`Status` per group of :data:`MEASUREMENTS`.
    nis : (N, 3)
        Normalized innovation squared when an update was formed (NaN otherwise).
    """

    time_s: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    heading: np.ndarray
    mag_heading: np.ndarray
    roll_sigma: np.ndarray
    pitch_sigma: np.ndarray
    heading_sigma: np.ndarray
    C_bn: np.ndarray
    gyro_bias_b: np.ndarray
    mag_bias_b_nT: np.ndarray
    aligned: np.ndarray
    status: np.ndarray
    nis: np.ndarray
    air_data_bias: np.ndarray

    def __len__(self) -> int:
        return int(self.time_s.shape[0])


class FrameEstimate(NamedTuple):
    """One frame of :class:`Estimates` (scalars; ``C_bn`` (3, 3), vectors (3,)); immutable."""

    time_s: float
    roll: float
    pitch: float
    heading: float
    mag_heading: float
    roll_sigma: float
    pitch_sigma: float
    heading_sigma: float
    C_bn: np.ndarray
    gyro_bias_b: np.ndarray
    mag_bias_b_nT: np.ndarray
    aligned: bool
    status: np.ndarray
    nis: np.ndarray
    air_data_bias: np.ndarray


# ------------------------------------------------------------------ reference field (IGRF)

_EARTH_RADIUS_M = 6371000.0


@njit(cache=True)
def _igrf_schedule(t, lat, lon, alt, year, sched, interval, distance, due, points):
    """Which frames need a new IGRF evaluation; ``sched`` holds (t, lat, lon, alt, year) of
    the last one (NaN: none) and the last valid alt and year; outputs ``due`` (N,) bool and
    the evaluation ``points`` (N, 4): lat, lon, alt, year where due.

    Position gaps hold the last position; evaluation happens at the first frame with a
    position and date, then when ``interval`` has passed or the position has moved
    ``distance`` (or the date changed by more than a day).
    """
    for k in range(t.shape[0]):
        if alt[k] == alt[k]:
            sched[5] = alt[k]
        if year[k] == year[k]:
            sched[6] = year[k]
        due[k] = False
        if not (lat[k] == lat[k] and lon[k] == lon[k] and sched[6] == sched[6]):
            continue
        a = sched[5] if sched[5] == sched[5] else 0.0
        if sched[0] != sched[0]:
            due[k] = True
        else:
            dlat = lat[k] - sched[1]
            dlon = (lon[k] - sched[2] + math.pi) % (2.0 * math.pi) - math.pi
            d = 6371000.0 * math.sqrt(dlat * dlat + (math.cos(lat[k]) * dlon) ** 2)
            if t[k] - sched[0] >= interval or d >= distance or abs(sched[6] - sched[4]) > 1.0 / 365.0:
                due[k] = True
        if due[k]:
            sched[0] = t[k]
            sched[1] = lat[k]
            sched[2] = lon[k]
            sched[3] = a
            sched[4] = sched[6]
            points[k, 0] = lat[k]
            points[k, 1] = lon[k]
            points[k, 2] = a
            points[k, 3] = sched[6]


def _new_schedule() -> np.ndarray:
    return np.full(7, np.nan)


def _field_at(point) -> np.ndarray:
    """IGRF at (lat, lon, alt_m, year), the single-point evaluator (same in batch and streaming)."""
    from sahrs.igrf import field_ned_point

    return np.asarray(field_ned_point(float(point[0]), float(point[1]), float(point[2]), float(point[3])), dtype=float)


def reference_field(sensors: SensorData, settings: Settings | None = None) -> np.ndarray:
    """IGRF field (N, 3) nT along the record as the estimator uses it (held between evaluations).

    Evaluated at the record's coarse position (``lat``, ``lon``), barometric altitude and
    ``decimal_year``, again only when ``settings.igrf_interval_s`` has passed or the
    position has moved ``settings.igrf_distance_m``; NaN before a position and date are
    known. The streaming :class:`Estimator` follows the same schedule.
    """
    settings = settings or Settings()
    n = len(sensors)
    due = np.zeros(n, dtype=np.bool_)
    sched = _new_schedule()
    points = np.full((n, 4), np.nan)
    _igrf_schedule(
        np.ascontiguousarray(sensors.time_s, float), np.ascontiguousarray(sensors.lat, float),
        np.ascontiguousarray(sensors.lon, float), np.ascontiguousarray(sensors.baro_alt_m, float),
        np.ascontiguousarray(sensors.decimal_year, float), sched,
        settings.igrf_interval_s, settings.igrf_distance_m, due, points,
    )  # fmt: skip
    idx = np.flatnonzero(due)
    field = np.full((n, 3), np.nan)
    if idx.size == 0:
        return field
    values = np.array([_field_at(points[k]) for k in idx])
    seg = np.searchsorted(idx, np.arange(n), side="right") - 1
    ok = seg >= 0
    field[ok] = values[seg[ok]]
    return field


# ------------------------------------------------------------------------------- batch


def _cal_vector(calibration: Calibration | None) -> np.ndarray:
    cal = np.zeros(ekf.N_CAL)
    if calibration is None:
        return cal
    if not isinstance(calibration, Calibration):
        raise TypeError(f"calibration must be a sahrs Calibration or None, not {type(calibration).__name__}")
    p = np.asarray(calibration.params, float)
    cov = np.asarray(calibration.covariance, float)
    cal[ekf.CAL_BIAS : ekf.CAL_BIAS + 3] = p[0:3]
    cal[ekf.CAL_M : ekf.CAL_M + 9] = calibration.M.ravel()
    # covariance of M's entries in M's row-major order (paper order x4..x12 -> (i, j)),
    # symmetrized, negative variances (round-off) clipped. It is the covariance of M
    # *given the bias*: the part of the matrix error that is aliased with the bias (in
    # level flight the z-column times the vertical field reads like a bias; the in-flight
    # filter's bias and z-column errors are strongly anti-correlated) is absorbed by the
    # residual magnetic-bias states, whose prior carries the bias variance; counting it
    # again as white reading noise made the heading sigma several times too large.
    from sahrs.calibration.model import _M_INDEX

    c_mm = 0.5 * (cov[3:, 3:] + cov[3:, 3:].T)
    c_mb = 0.5 * (cov[3:, :3] + cov[:3, 3:].T)
    c_bb = 0.5 * (cov[:3, :3] + cov[:3, :3].T)
    try:
        L = np.linalg.cholesky(c_bb)
        w = np.linalg.solve(L, c_mb.T)  # L^-1 C_bM
        c_mm = c_mm - w.T @ w
    except np.linalg.LinAlgError:
        pass  # no usable bias covariance: keep the marginal matrix covariance
    mcov = np.zeros((9, 9))
    for q, (i, j) in enumerate(_M_INDEX):
        for r, (k, m) in enumerate(_M_INDEX):
            mcov[3 * i + j, 3 * k + m] = 0.5 * (c_mm[q, r] + c_mm[r, q])
    d = np.diag(mcov).copy()
    bad = d < 0.0
    mcov[bad, :] = 0.0
    mcov[:, bad] = 0.0
    cal[ekf.CAL_MCOV : ekf.CAL_MCOV + 81] = mcov.ravel()
    cal[ekf.CAL_BVAR : ekf.CAL_BVAR + 3] = np.clip(np.diag(cov)[0:3], 0.0, None)
    return cal


def _check_sensors(sensors) -> int:
    if not isinstance(sensors, SensorData):
        hint = " (pass record.sensors)" if hasattr(sensors, "sensors") else ""
        raise TypeError(f"run_batch needs SensorData, not {type(sensors).__name__}{hint}")
    n = len(sensors)
    shapes = {
        "gyro_b": (n, 3), "mag_b_nT": (n, 3), "load_factor_b": (n, 3), "tas_m_s": (n,), "alpha": (n,),
        "beta": (n,), "baro_alt_m": (n,), "baro_alt_rate_m_s": (n,), "lat": (n,), "lon": (n,),
        "decimal_year": (n,),
    }  # fmt: skip
    for name, shape in shapes.items():
        got = np.shape(getattr(sensors, name))
        if got != shape:
            raise InputError(f"sensor array {name} has shape {got}, expected {shape}")
    t = np.asarray(sensors.time_s, float)
    if not np.all(np.isfinite(t)):
        raise InputError(f"time_s is not finite at row {int(np.flatnonzero(~np.isfinite(t))[0])}")
    if n > 1:
        bad = np.flatnonzero(np.diff(t) <= 0)
        if bad.size:
            raise InputError(f"time_s is not strictly increasing at row {int(bad[0]) + 1}")
    return n


def _inputs(sensors: SensorData, field: np.ndarray) -> np.ndarray:
    n = len(sensors)
    inp = np.empty((n, ekf.N_IN))
    inp[:, ekf.IN_T] = sensors.time_s
    inp[:, ekf.IN_GYRO : ekf.IN_GYRO + 3] = sensors.gyro_b
    inp[:, ekf.IN_MAG : ekf.IN_MAG + 3] = sensors.mag_b_nT
    inp[:, ekf.IN_TAS] = sensors.tas_m_s
    inp[:, ekf.IN_ALPHA] = sensors.alpha
    inp[:, ekf.IN_BETA] = sensors.beta
    inp[:, ekf.IN_ALT] = sensors.baro_alt_m
    inp[:, ekf.IN_ALT_RATE] = sensors.baro_alt_rate_m_s
    inp[:, ekf.IN_NF : ekf.IN_NF + 3] = sensors.load_factor_b
    inp[:, ekf.IN_FIELD : ekf.IN_FIELD + 3] = field
    return inp


def _estimates(time_s, out, C_out, status, nis) -> Estimates:
    n = time_s.shape[0]
    return Estimates(
        time_s=np.array(time_s, dtype=float),
        roll=out[ekf.O_ROLL],
        pitch=out[ekf.O_PITCH],
        heading=out[ekf.O_HEADING],
        mag_heading=out[ekf.O_MAG_HEADING],
        roll_sigma=out[ekf.O_ROLL_SIGMA],
        pitch_sigma=out[ekf.O_PITCH_SIGMA],
        heading_sigma=out[ekf.O_HEADING_SIGMA],
        C_bn=C_out.reshape(n, 3, 3),
        gyro_bias_b=np.ascontiguousarray(out[ekf.O_GYRO_BIAS : ekf.O_GYRO_BIAS + 3].T),
        mag_bias_b_nT=np.ascontiguousarray(out[ekf.O_MAG_BIAS : ekf.O_MAG_BIAS + 3].T),
        aligned=out[ekf.O_ALIGNED] == 1.0,
        status=status,
        nis=nis,
        air_data_bias=np.ascontiguousarray(out[ekf.O_AIR_BIAS : ekf.O_AIR_BIAS + ekf.N_AIR].T),
    )


def run_batch(
    sensors: SensorData,
    calibration: Calibration | None = None,
    settings: Settings | None = None,
    *,
    field_n_nT=None,
) -> Estimates:
    """Run the estimator over a whole record (paper §3); one estimate per input row.

    Parameters
    ----------
    sensors : SensorData
        The record's sensors (no INS field exists). NaN marks missing samples.
    calibration : Calibration or None
        Stored magnetic-detector calibration (paper §5) applied to the raw reading;
        its covariance enters the measurement noise and the residual-bias prior. None:
        the reading is used as it is.
    settings : Settings or None
        Tuning; defaults when None.
    field_n_nT : array_like (3,) or (N, 3), optional
        Reference field in NED (nT) instead of IGRF along the track (tests, or a user
        field model). NaN rows: no reference.

    Returns
    -------
    Estimates
    """
    settings = settings or Settings()
    if not isinstance(settings, Settings):
        raise TypeError(f"settings must be Settings or None, not {type(settings).__name__}")
    n = _check_sensors(sensors)
    if field_n_nT is None:
        field = reference_field(sensors, settings)
    else:
        field = np.broadcast_to(np.asarray(field_n_nT, dtype=float), (n, 3))
    inp = _inputs(sensors, field)
    out = np.empty((ekf.N_OUT, n))
    C_out = np.empty((n, 9))
    status = np.empty((n, 3), dtype=np.int8)
    nis = np.empty((n, 3))
    state = ekf.new_state()
    ekf.run_frames(inp, settings.to_params(), _cal_vector(calibration), state, out, C_out, status, nis, ekf.new_work())
    return _estimates(inp[:, ekf.IN_T], out, C_out, status, nis)


# --------------------------------------------------------------------------- streaming


class Estimator:
    """Streaming estimator: feed one frame, get one estimate (as an avionics computer does).

    Gives bit-identical numbers to :func:`run_batch` on the same frames (same compiled
    kernel, same state, same IGRF evaluation schedule).

    >>> est = Estimator()
    >>> fe = est.step(0.0, gyro_b=(0.0, 0.0, 0.0))
    >>> fe.aligned
    False
    """

    def __init__(self, settings: Settings | None = None, calibration: Calibration | None = None, *, field_n_nT=None):
        self.settings = settings or Settings()
        if not isinstance(self.settings, Settings):
            raise TypeError(f"settings must be Settings or None, not {type(self.settings).__name__}")
        self._prm = self.settings.to_params()
        self._cal = _cal_vector(calibration)
        self._state = ekf.new_state()
        self._sched = [math.nan] * 7
        self._interval = float(self.settings.igrf_interval_s)
        self._distance = float(self.settings.igrf_distance_m)
        self._field = np.full(3, np.nan)
        self._fixed_field = None if field_n_nT is None else np.asarray(field_n_nT, dtype=float).reshape(3)
        self._inp = np.full((1, ekf.N_IN), np.nan)
        self._out = np.empty((ekf.N_OUT, 1))
        self._C = np.empty((1, 9))
        self._status = np.empty((1, 3), dtype=np.int8)
        self._nis = np.empty((1, 3))
        self._due = np.zeros(1, dtype=np.bool_)
        self._points = np.full((1, 4), np.nan)
        self._row = self._inp[0]
        if self._fixed_field is not None:
            self._row[ekf.IN_FIELD : ekf.IN_FIELD + 3] = self._fixed_field
        self._work = ekf.new_work()
        self._t_view = self._inp[0, ekf.IN_T : ekf.IN_T + 1]
        self._alt_view = self._inp[0, ekf.IN_ALT : ekf.IN_ALT + 1]
        self._pos = np.full((3, 1), np.nan)
        assert (ekf.IN_GYRO, ekf.IN_MAG, ekf.IN_TAS, ekf.IN_NF, ekf.IN_FIELD, ekf.O_GYRO_BIAS, ekf.O_MAG_BIAS,
                ekf.O_ALIGNED) == (1, 4, 7, 12, 15, 7, 10, 13)  # the literal indices of step()
        self._last_t = -np.inf

    def _schedule_step(self, t, lat, lon, alt, year):
        """:func:`_igrf_schedule` for one frame in plain Python (same arithmetic, no dispatch)."""
        sc = self._sched
        if alt == alt:
            sc[5] = alt
        if year == year:
            sc[6] = year
        if not (lat == lat and lon == lon and sc[6] == sc[6]):
            return None
        a = sc[5] if sc[5] == sc[5] else 0.0
        if sc[0] == sc[0]:
            dlat = lat - sc[1]
            dlon = (lon - sc[2] + math.pi) % (2.0 * math.pi) - math.pi
            d = 6371000.0 * math.sqrt(dlat * dlat + (math.cos(lat) * dlon) ** 2)
            if not (t - sc[0] >= self._interval or d >= self._distance or abs(sc[6] - sc[4]) > 1.0 / 365.0):
                return None
        sc[0] = t
        sc[1] = lat
        sc[2] = lon
        sc[3] = a
        sc[4] = sc[6]
        return (lat, lon, a, sc[6])

    def step(
        self,
        time_s: float,
        gyro_b,
        mag_b_nT=None,
        tas_m_s: float = np.nan,
        alpha: float = np.nan,
        beta: float = np.nan,
        baro_alt_m: float = np.nan,
        baro_alt_rate_m_s: float = np.nan,
        load_factor_b=None,
        lat: float = np.nan,
        lon: float = np.nan,
        decimal_year: float = np.nan,
    ) -> FrameEstimate:
        """Process one frame. Missing samples: None or NaN. Units as :class:`SensorData`.

        A refused frame (:func:`sahrs.validation.check_sample`: time not
        increasing or jumping, value not finite or out of range, wrong shape) raises
        :class:`~sahrs.errors.InputError` and leaves the estimator unchanged.
        """
        t = check_sample(
            self._last_t, time_s, gyro_b=gyro_b, mag_b_nT=mag_b_nT, tas_m_s=tas_m_s, alpha=alpha, beta=beta,
            baro_alt_m=baro_alt_m, baro_alt_rate_m_s=baro_alt_rate_m_s, load_factor_b=load_factor_b, lat=lat,
            lon=lon, decimal_year=decimal_year,
        )  # fmt: skip
        row = self._row
        row[0] = t
        row[1:4] = gyro_b
        row[4:7] = np.nan if mag_b_nT is None else mag_b_nT
        row[7] = tas_m_s
        row[8] = alpha
        row[9] = beta
        row[10] = baro_alt_m
        row[11] = baro_alt_rate_m_s
        row[12:15] = np.nan if load_factor_b is None else load_factor_b
        if self._fixed_field is None:
            point = self._schedule_step(t, float(lat), float(lon), float(baro_alt_m), float(decimal_year))
            if point is not None:  # the row keeps the field between evaluations
                self._field = _field_at(point)
                row[15:18] = self._field
        out = np.empty((ekf.N_OUT, 1))
        C = np.empty((1, 9))
        status = np.empty((1, 3), dtype=np.int8)
        nis = np.empty((1, 3))
        ekf.run_frames(self._inp, self._prm, self._cal, self._state, out, C, status, nis, self._work)
        self._last_t = t
        o = out[:, 0]
        v = o.tolist()
        return FrameEstimate(
            t, v[0], v[1], v[2], v[3], v[4], v[5], v[6], C.reshape(3, 3), o[7:10], o[10:13], v[13] == 1.0,
            status[0], nis[0], o[ekf.O_AIR_BIAS : ekf.O_AIR_BIAS + ekf.N_AIR],
        )  # fmt: skip
