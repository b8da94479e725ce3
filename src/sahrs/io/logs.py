"""Readers for real recorded flight logs (ArduPlane, PX4, OnSpeed) into flight records.

Each reader turns one kind of log into a :class:`sahrs.data.FlightRecord` on a common
frame time base, in SI units and radians (see ``docs/real-flights.md`` for every
conversion and the reasons behind it):

* **Frames** are driven by the IMU: a uniform grid at ``frame_rate_hz`` (30 Hz by
  default) spanning the IMU samples. Body rates and specific force are **averaged over
  each frame interval** ``(t[k-1], t[k]]`` as an integrating sensor delivers them (the
  convention of :mod:`sahrs.bench.trajectory`): each IMU sample is taken as the average
  over its own preceding sample interval, and the piecewise-constant signal is
  integrated exactly over the frame. An IMU gap longer than :data:`IMU_GAP_S` (1 s) gets
  no frames: the time steps over it, and the estimator's supervisor coasts or re-aligns
  (frames inside it would carry the single sample after the hole as the rate of the whole
  hole, and the attitude would be integrated through it).
* **Slower sensors** (magnetometer, air data) are placed at their own instants: a sample
  at time ``t`` goes into the frame ``k`` with ``t[k-1] < t <= t[k]`` (the mean when
  several fall into one frame), and frames without a sample are NaN.
* **Position** (lat/lon from GPS, coarse, for the geomagnetic model only) is held
  between fixes. The estimator never uses GPS for attitude; the record carries no GPS
  velocity or course.
* **Load factor** ``n = -(specific force) / g0`` in g, so that level flight gives
  ``n_z = +1``.
* **Reference attitude**: the autopilot's own estimate (``InsData``), interpolated to the
  frame times by spherical-linear interpolation of the attitude (so that Euler-angle
  flips in loops and rolls do not produce spurious values). It is *not* an INS: expect a
  few degrees of reference error.

Public functions: :func:`read_log` (with :func:`detect_format`), one reader per kind
(:func:`read_ardupilot_mat`, :func:`read_px4_text`, :func:`read_onspeed_csv`; PX4 ULog in
:mod:`sahrs.io.ulog`, ArduPilot DataFlash and MAVLink telemetry in :mod:`sahrs.io.ardupilot`,
column-mapped tables in :mod:`sahrs.io.colmap`, all resampled by :func:`build_record` from a
:class:`Samples`), and the attitude-free magnetometer fits used by ``sahrs replay``
(:func:`fit_mag_sphere`, :func:`fit_mag_interference`, from :mod:`sahrs.io.magfit`).
Every user error (missing or corrupt file, missing message or column, time running
backwards) raises :class:`sahrs.errors.InputError` with a one-line message.
"""

from __future__ import annotations

import dataclasses
import datetime as _dt
import warnings
from pathlib import Path
from typing import NamedTuple

import numpy as np

from sahrs.data import FlightRecord, InsData, SensorData
from sahrs.errors import InputError
from sahrs.rotation import dcm_from_euler, euler_from_dcm, wrap_2pi
from sahrs import G0
from sahrs.io.magfit import fit_mag_interference, fit_mag_sphere

__all__ = [
    "FORMATS",
    "G0",
    "NT_PER_MILLIGAUSS",
    "detect_format",
    "read_log",
    "read_ardupilot_mat",
    "read_px4_text",
    "read_onspeed_csv",
    "frame_times",
    "interval_average",
    "place_samples",
    "hold_samples",
    "interpolate_attitude",
    "Samples",
    "build_record",
    "fit_mag_sphere",
    "fit_mag_interference",
]

FORMATS = ("ardupilot-mat", "px4-text", "onspeed-csv", "ulog", "dataflash", "tlog", "record")
"""Log kinds understood by :func:`read_log` (the ``--format`` choices of ``sahrs replay``)."""

"""Standard gravity (m/s^2): load factor n = -(specific force) / G0."""

NT_PER_MILLIGAUSS = 100.0
"""1 mG = 1e-7 T = 100 nT."""

KNOT_M_S = 1852.0 / 3600.0
FOOT_M = 0.3048
DEG = np.pi / 180.0

PX4_DEFAULT_DATE = "2014-02-15"
"""SOURCES.md gives "Feb 2014" only: mid-month, at most ~0.04 year off (IGRF secular
change there is ~0.1 deg/year in declination: negligible)."""

ONSPEED_DEFAULT_DATE = "2025-11-15"
"""The OnSpeed file carries only minutes:seconds of UTC; its source (the fixture's
README) says "a calibration flight (late 2025)". The date matters only for the
geomagnetic model, and the OnSpeed log has no magnetometer."""


# --------------------------------------------------------------------------- helpers


def _decimal_year(date) -> float:
    """Decimal year of a ``datetime.date`` or ``'YYYY-MM-DD'`` (sahrs.igrf's definition)."""
    from sahrs.igrf import decimal_year_from_date

    return float(decimal_year_from_date(date))


def _require_file(path: Path, what: str) -> None:
    if not path.exists():
        raise InputError(f"{what} not found: {path}")
    if not path.is_file():
        raise InputError(f"{path}: is a folder, not a file ({what} expected)")


def _check_time(t, name):
    t = np.asarray(t, dtype=float)
    if t.size == 0:
        raise InputError(f"{name}: no samples")
    if not np.all(np.isfinite(t)):
        raise InputError(f"{name}: time stamp is not a number at sample {int(np.argmin(np.isfinite(t)))}")
    back = np.flatnonzero(np.diff(t) < 0)
    if back.size:
        i = int(back[0]) + 1
        raise InputError(f"{name}: time runs backwards at sample {i} ({t[i - 1]:.3f} s -> {t[i]:.3f} s)")
    return t


IMU_GAP_S = 1.0
"""An IMU gap longer than this (s) gets no frames inside it: the record's time steps over
it, so that the estimator sees the hole (its supervisor coasts or re-aligns) instead of
frames carrying the one sample that follows the hole as the rate of the whole hole."""


def frame_times(t_imu_s, frame_rate_hz: float = 30.0, max_gap_s: float = IMU_GAP_S) -> np.ndarray:
    """Uniform frame grid from the first to the last IMU sample (s), shape (N,), without
    the grid points strictly inside IMU gaps longer than ``max_gap_s``."""
    if not (np.isfinite(frame_rate_hz) and frame_rate_hz > 0):
        raise InputError(f"frame rate must be positive, got {frame_rate_hz}")
    t = np.asarray(t_imu_s, dtype=float)
    n = int(np.floor((t[-1] - t[0]) * frame_rate_hz + 1e-9)) + 1
    if n < 2:
        raise InputError(f"log too short: IMU spans {t[-1] - t[0]:.3f} s")
    grid = t[0] + np.arange(n) / frame_rate_hz
    gaps = np.flatnonzero(np.diff(t) > max_gap_s)
    if gaps.size:
        keep = np.ones(n, dtype=bool)
        for i in gaps:
            keep &= ~((grid > t[i]) & (grid < t[i + 1]))
        grid = grid[keep]
    return grid


def interval_average(t_s, x, t_frame) -> np.ndarray:
    """Average of an integrating sensor's samples over each frame interval.

    Sample ``i`` at ``t_s[i]`` is the average of the signal over ``(t_s[i-1], t_s[i]]``
    (sample 0 over one median interval before it). The piecewise-constant signal is
    integrated exactly over ``(t_frame[k-1], t_frame[k]]``; frame 0 gets the signal's
    value at ``t_frame[0]``.

    Parameters
    ----------
    t_s : ndarray (M,)
        Sample times (s), non-decreasing.
    x : ndarray (M,) or (M, C)
        Samples.
    t_frame : ndarray (N,)
        Frame times (s), increasing, inside ``[t_s[0] - dt, t_s[-1]]``.

    Returns
    -------
    ndarray (N,) or (N, C)
    """
    t_s = np.asarray(t_s, dtype=float)
    x = np.asarray(x, dtype=float)
    squeeze = x.ndim == 1
    x2 = x[:, None] if squeeze else x
    dt = np.diff(t_s)
    dt0 = float(np.median(dt)) if dt.size else 1.0
    knots = np.r_[t_s[0] - dt0, t_s]
    widths = np.diff(knots)
    cum = np.vstack([np.zeros((1, x2.shape[1])), np.cumsum(x2 * widths[:, None], axis=0)])
    # np.interp needs strictly increasing knots; zero-width samples contribute nothing.
    keep = np.r_[True, widths > 0]
    knots, cum = knots[keep], cum[keep]
    integ = np.column_stack([np.interp(t_frame, knots, cum[:, c]) for c in range(x2.shape[1])])
    out = np.empty((t_frame.size, x2.shape[1]))
    out[1:] = np.diff(integ, axis=0) / np.diff(t_frame)[:, None]
    i0 = min(int(np.searchsorted(t_s, t_frame[0], side="left")), t_s.size - 1)
    out[0] = x2[i0]
    return out[:, 0] if squeeze else out


def place_samples(t_s, x, t_frame) -> np.ndarray:
    """Put samples into the frames that contain their instants; NaN elsewhere.

    A sample at ``t`` goes to frame ``k`` with ``t_frame[k-1] < t <= t_frame[k]``
    (frame 0: within one frame interval before ``t_frame[0]``); several samples in one
    frame are averaged; samples outside the frames are dropped. NaN samples are ignored.

    Returns
    -------
    ndarray (N,) or (N, C)
    """
    t_s = np.asarray(t_s, dtype=float)
    x = np.asarray(x, dtype=float)
    squeeze = x.ndim == 1
    x2 = x[:, None] if squeeze else x
    n = t_frame.size
    dtf = t_frame[1] - t_frame[0] if n > 1 else 1.0
    k = np.searchsorted(t_frame, t_s, side="left")
    ok = (k < n) & (t_s > t_frame[0] - dtf) & np.all(np.isfinite(x2), axis=1)
    total = np.zeros((n, x2.shape[1]))
    count = np.zeros(n)
    np.add.at(total, k[ok], x2[ok])
    np.add.at(count, k[ok], 1.0)
    with np.errstate(invalid="ignore", divide="ignore"):
        out = total / count[:, None]
    out[count == 0] = np.nan
    return out[:, 0] if squeeze else out


def hold_samples(t_s, x, t_frame) -> np.ndarray:
    """Sample-and-hold: the latest finite sample at or before each frame time.

    Frames before the first sample take the first sample. Used for the coarse position
    the geomagnetic model needs.
    """
    t_s = np.asarray(t_s, dtype=float)
    x = np.asarray(x, dtype=float)
    squeeze = x.ndim == 1
    x2 = x[:, None] if squeeze else x
    good = np.all(np.isfinite(x2), axis=1)
    if not np.any(good):
        out = np.full((t_frame.size, x2.shape[1]), np.nan)
    else:
        t_g, x_g = t_s[good], x2[good]
        idx = np.clip(np.searchsorted(t_g, t_frame, side="right") - 1, 0, t_g.size - 1)
        out = x_g[idx]
    return out[:, 0] if squeeze else out


def interpolate_attitude(t_s, roll, pitch, heading, t_frame, max_gap_s: float = 0.5):
    """Reference Euler angles (rad) at the frame times by slerp of the attitude.

    Returns ``(roll, pitch, heading, valid)``: heading in [0, 2 pi); ``valid`` is False
    outside the reference's time span and inside gaps longer than ``max_gap_s``.
    """
    from scipy.spatial.transform import Rotation, Slerp

    t_s = np.asarray(t_s, dtype=float)
    keep = np.r_[True, np.diff(t_s) > 0]  # Slerp needs strictly increasing times
    t_s = t_s[keep]
    C = dcm_from_euler(np.asarray(roll)[keep], np.asarray(pitch)[keep], np.asarray(heading)[keep])
    slerp = Slerp(t_s, Rotation.from_matrix(C))
    tq = np.clip(t_frame, t_s[0], t_s[-1])
    r, p, h = euler_from_dcm(slerp(tq).as_matrix())
    j = np.clip(np.searchsorted(t_s, t_frame, side="left"), 1, t_s.size - 1)
    gap = t_s[j] - t_s[j - 1]
    valid = (t_frame >= t_s[0]) & (t_frame <= t_s[-1]) & (gap <= max_gap_s)
    return r, p, wrap_2pi(h), valid


def _sensor_data(t_frame, gyro_b, mag_b_nT, tas, baro_alt, load_factor_b, lat, lon, year, alpha=None):
    n = t_frame.size
    nan = np.full(n, np.nan)
    return SensorData(
        time_s=t_frame,
        gyro_b=gyro_b,
        mag_b_nT=mag_b_nT,
        tas_m_s=tas,
        alpha=nan.copy() if alpha is None else alpha,
        beta=nan.copy(),
        baro_alt_m=baro_alt,
        baro_alt_rate_m_s=nan.copy(),
        load_factor_b=load_factor_b,
        lat=lat,
        lon=lon,
        decimal_year=np.full(n, float(year)),
    )


def pressure_altitude_m(pressure_pa):
    """ISA pressure altitude (m) of a static pressure (Pa), below 11 km."""
    return 44330.77 * (1.0 - (np.asarray(pressure_pa, dtype=float) / 101325.0) ** 0.190263)


def gps_date(week, ms_of_week):
    """Calendar date of a GPS week and milliseconds into it (leap seconds ignored)."""
    gps_epoch = _dt.datetime(1980, 1, 6)
    return (gps_epoch + _dt.timedelta(weeks=float(week), milliseconds=float(ms_of_week))).date()


class Samples(NamedTuple):
    """The time-stamped sample series of one log besides the IMU, each ``None`` where the
    log does not hold it (the shapes are those of :func:`build_record`)."""

    mag: tuple | None = None
    tas: tuple | None = None
    baro: tuple | None = None
    alpha: tuple | None = None
    beta: tuple | None = None
    position: tuple | None = None
    attitude: tuple | None = None
    motor: tuple | None = None


def build_record(
    source: str,
    fmt: str,
    imu,
    samples: Samples | None = None,
    *,
    date=None,
    meta=None,
    frame_rate_hz: float = 30.0,
    **series,
) -> FlightRecord:
    """A flight record on the IMU-driven frame grid from time-stamped samples.

    The readers of autopilot logs (:mod:`sahrs.io.ulog`, :mod:`sahrs.io.ardupilot`) and of
    column-mapped tables (:mod:`sahrs.io.colmap`) all end here, so that every format is
    resampled the same way (module docstring).

    Parameters
    ----------
    source, fmt : str
        File and kind, for messages and ``meta``.
    imu : (t_s (M,), gyro_b (M, 3) rad/s, specific_force_b (M, 3) m/s^2 or None, load_factor_b (M, 3) g or None)
        Exactly one of specific force and load factor is given.
    samples : Samples, optional
        The other series, fields as follows (each optional).
    mag : (t_s, field_b_nT (K, 3))
    tas, baro, alpha, beta : (t_s, values)
        m/s, m, rad, rad; placed at their instants.
    position : (t_s, lat_rad, lon_rad)
        NaN where there is no fix; held between fixes. Required by the estimator: a log
        without it is refused (the geomagnetic model needs a position).
    date : datetime.date or 'YYYY-MM-DD'
        Required (the geomagnetic model).
    attitude : (t_s, roll, pitch, heading) rad
        The log's own attitude (reference); slerp to the frames.
    motor : (t_s, values, label)
        A signal that follows the motor current (battery current in A, label ending in
        ``(A)``; or throttle, 1 full), held to the frames and kept in ``meta["motor"]``
        (written as the flight record's ``motor_current_a`` or ``throttle`` column) for the
        magnetometer's interference model (``sahrs replay``).
    **series
        Deprecated: the fields of ``samples`` as keywords (``mag=...``); a DeprecationWarning.
    """
    samples = _legacy_samples(samples, series)
    mag, tas, baro, alpha, beta, position, attitude, motor = samples
    t_imu = _check_time(imu[0], f"{source}: IMU")
    if t_imu.size < 2:
        raise InputError(f"{source}: IMU has {t_imu.size} sample(s); at least 2 are needed")
    t = frame_times(t_imu, frame_rate_hz)
    gyro = interval_average(t_imu, imu[1], t)
    if imu[2] is not None:
        n_b = -interval_average(t_imu, imu[2], t) / G0
    else:
        n_b = interval_average(t_imu, imu[3], t)
    nan = np.full(t.size, np.nan)

    def placed(sample):
        if sample is None:
            return nan.copy()
        ts = np.asarray(sample[0], dtype=float)
        order = np.argsort(ts, kind="stable")
        return place_samples(ts[order], np.asarray(sample[1], dtype=float)[order], t)

    mag_b = np.full((t.size, 3), np.nan) if mag is None else placed(mag)
    if position is None:
        raise InputError(f"{source}: no GPS position with a 3-D fix (the geomagnetic model needs one)")
    t_pos, lat, lon = (np.asarray(v, dtype=float) for v in position)
    fix = np.isfinite(lat) & np.isfinite(lon)
    if not np.any(fix):
        raise InputError(f"{source}: no GPS position with a 3-D fix (the geomagnetic model needs one)")
    if t_pos.size and np.all(np.isfinite(t_pos)):
        latlon = hold_samples(t_pos[fix], np.column_stack([lat[fix], lon[fix]]), t)
    else:  # fixes without a boot-time stamp: the median position (coarse, for IGRF only)
        latlon = np.tile([np.median(lat[fix]), np.median(lon[fix])], (t.size, 1))
    if date is None:
        raise InputError(f"{source}: no date (GPS time) in the log; the geomagnetic model needs one")
    tas_f = placed(tas)
    # a pitot at rest reads its noise, of either sign; airspeed is >= 0 (the flight record's range)
    tas_f = np.where(tas_f < 0, 0.0, tas_f)
    sensors = _sensor_data(
        t, gyro, mag_b, tas_f, placed(baro), n_b, latlon[:, 0], latlon[:, 1], _decimal_year(date),
        alpha=None if alpha is None else placed(alpha),
    )
    if beta is not None:
        sensors = dataclasses.replace(sensors, beta=placed(beta))
    ins = None
    if attitude is not None and np.asarray(attitude[0]).size >= 2:
        t_att = _check_time(attitude[0], f"{source}: attitude")
        ins = InsData(*interpolate_attitude(t_att, attitude[1], attitude[2], attitude[3], t))
    meta = {"source": str(source), "format": fmt, "date": str(date),
            "imu_rate_hz": float((t_imu.size - 1) / max(t_imu[-1] - t_imu[0], 1e-9)), **(meta or {})}  # fmt: skip
    if motor is not None and np.asarray(motor[0]).size:
        meta["motor"] = held_motor(motor, t)
    return FlightRecord(sensors=sensors, ins=ins, meta=meta)


def held_motor(motor, t) -> dict:
    """``meta["motor"]`` of a record on the frames ``t`` from ``(t_s, values, label)``: the
    signal held between its samples (NaN before the first), its label and its flight-record
    column (:func:`sahrs.io.record.motor_column`)."""
    from sahrs.io.record import motor_column

    ts = np.asarray(motor[0], dtype=float)
    order = np.argsort(ts, kind="stable")
    held = hold_samples(ts[order], np.asarray(motor[1], dtype=float)[order], t)
    return {"label": motor[2], "values": held, "column": motor_column(motor[2])}


def _legacy_samples(samples, series) -> Samples:
    """``samples`` with the deprecated per-series keywords of :func:`build_record` folded in."""
    samples = Samples() if samples is None else samples
    if not series:
        return samples
    unknown = sorted(set(series) - set(Samples._fields))
    if unknown:
        raise TypeError(f"build_record() got unexpected keyword argument(s) {', '.join(unknown)}")
    warnings.warn(
        f"build_record({', '.join(f'{k}=' for k in series)}...) is deprecated; pass samples=Samples(...)",
        DeprecationWarning,
        stacklevel=3,
    )
    return samples._replace(**series)


def _changed(x):
    """True where a held (repeated) sample changes: keeps only new sensor samples."""
    x = np.asarray(x, dtype=float)
    x2 = x[:, None] if x.ndim == 1 else x
    return np.r_[True, np.any(np.diff(x2, axis=0) != 0, axis=1)]


# --------------------------------------------------------------------------- ArduPlane


def _mat_message(mat, name, columns, path):
    if name not in mat or f"{name}_label" not in mat:
        raise InputError(f"{path}: ArduPilot log has no {name} message")
    labels = [str(np.ravel(v)[0]) if np.size(v) else "" for v in np.ravel(mat[f"{name}_label"])]
    data = np.asarray(mat[name])
    if data.ndim != 2 or data.shape[0] == 0 or data.shape[1] != len(labels):
        raise InputError(f"{path}: ArduPilot {name} message is empty or malformed")
    out = {}
    for c in columns:
        if c not in labels:
            raise InputError(f"{path}: ArduPilot {name} message has no {c} field")
        out[c] = data[:, labels.index(c)].astype(float)
    return out


def _mat_params(mat, path) -> dict:
    if "PARM" not in mat:
        raise InputError(f"{path}: ArduPilot log has no PARM message")
    params = {}
    for row in np.asarray(mat["PARM"]):
        try:
            params[str(np.ravel(row[0])[0])] = float(np.ravel(row[1])[0])
        except (IndexError, TypeError, ValueError):
            continue
    return params


def read_ardupilot_mat(path, *, frame_rate_hz: float = 30.0, date=None) -> FlightRecord:
    """Read an ArduPlane DataFlash log converted to MATLAB (``scipy.io.loadmat``).

    Messages used: IMU (50 Hz: GyrX/Y/Z rad/s, AccX/Y/Z specific force m/s^2, body FRD),
    MAG (10 Hz, mG, body axes, offsets applied), NTUN (10 Hz: Arspd m/s, Alt m relative
    to home), GPS (5 Hz: Lat/Lng deg, Alt m, Week and TimeMS of week for the date),
    ATT (50 Hz: Roll/Pitch/Yaw deg, the reference), PARM (COMPASS_DEC), and the motor
    signal for the magnetometer's interference model: CURR.Curr (cA) where logged, else
    CTUN.ThrOut (throttle, percent).

    ``ATT.Yaw`` is a **true** heading: ArduPilot's DCM filter adds the declination
    COMPASS_DEC to the compass heading (0.192 rad = 11.0 deg E here, IGRF gives
    ~11.6 deg E near Melbourne in 2013). Airspeed is ArduPilot's equivalent airspeed,
    taken as TAS (at ~100 m above sea level TAS/EAS ~ 1.005). Baro altitude (relative to
    home) is shifted by the home altitude from GPS (median ``Alt - RelAlt``), only so
    that the geomagnetic model sees a plausible altitude. The date comes from the GPS
    week and time of week (2013-11-29 for TestLog2) unless ``date`` is given.

    Returns
    -------
    FlightRecord
        Times in seconds since boot; ``meta`` holds the source, COMPASS_DEC and notes.
    """
    path = Path(path)
    _require_file(path, "ArduPilot log")
    try:
        import scipy.io

        mat = scipy.io.loadmat(str(path))
    except Exception as exc:  # scipy raises many kinds for a corrupt file
        raise InputError(f"{path}: not a readable MATLAB .mat file ({type(exc).__name__}: {exc})") from None

    imu = _mat_message(mat, "IMU", ("TimeMS", "GyrX", "GyrY", "GyrZ", "AccX", "AccY", "AccZ"), path)
    mag = _mat_message(mat, "MAG", ("TimeMS", "MagX", "MagY", "MagZ"), path)
    ntun = _mat_message(mat, "NTUN", ("TimeMS", "Arspd", "Alt"), path)
    att = _mat_message(mat, "ATT", ("TimeMS", "Roll", "Pitch", "Yaw"), path)
    gps = _mat_message(mat, "GPS", ("Status", "TimeMS", "Week", "Lat", "Lng", "RelAlt", "Alt", "T"), path)
    params = _mat_params(mat, path)

    t_imu = _check_time(imu["TimeMS"] / 1000.0, f"{path}: IMU")
    t = frame_times(t_imu, frame_rate_hz)
    gyro = interval_average(t_imu, np.column_stack([imu["GyrX"], imu["GyrY"], imu["GyrZ"]]), t)
    f_b = interval_average(t_imu, np.column_stack([imu["AccX"], imu["AccY"], imu["AccZ"]]), t)

    t_mag = _check_time(mag["TimeMS"] / 1000.0, f"{path}: MAG")
    mag_b = place_samples(t_mag, np.column_stack([mag["MagX"], mag["MagY"], mag["MagZ"]]) * NT_PER_MILLIGAUSS, t)

    t_ntun = _check_time(ntun["TimeMS"] / 1000.0, f"{path}: NTUN")
    fix = gps["Status"] >= 3
    if not np.any(fix):
        raise InputError(f"{path}: GPS message has no 3-D fix (no position for the geomagnetic model)")
    home_alt = float(np.median((gps["Alt"] - gps["RelAlt"])[fix]))
    tas = place_samples(t_ntun, ntun["Arspd"], t)
    baro = place_samples(t_ntun, ntun["Alt"] + home_alt, t)

    t_gps = _check_time(gps["T"] / 1000.0, f"{path}: GPS")
    lat = np.where(fix, gps["Lat"] * DEG, np.nan)
    lon = np.where(fix, gps["Lng"] * DEG, np.nan)
    latlon = hold_samples(t_gps, np.column_stack([lat, lon]), t)

    if date is None:
        i = int(np.flatnonzero(fix & (gps["Week"] > 0))[0])
        gps_epoch = _dt.datetime(1980, 1, 6)
        date = (gps_epoch + _dt.timedelta(weeks=float(gps["Week"][i]), milliseconds=float(gps["TimeMS"][i]))).date()
    year = _decimal_year(date)

    t_att = _check_time(att["TimeMS"] / 1000.0, f"{path}: ATT")
    r, p, h, valid = interpolate_attitude(t_att, att["Roll"] * DEG, att["Pitch"] * DEG, att["Yaw"] * DEG, t)

    sensors = _sensor_data(t, gyro, mag_b, tas, baro, -f_b / G0, latlon[:, 0], latlon[:, 1], year)
    motor = _mat_motor(mat, path)
    meta = {
        "source": str(path),
        "format": "ardupilot-mat",
        "date": str(date),
        "reference": "ArduPilot DCM (GPS-aided) ATT Roll/Pitch/Yaw; Yaw is true heading (COMPASS_DEC applied)",
        "compass_dec_deg": params.get("COMPASS_DEC", float("nan")) / DEG,
        "airspeed": "ArduPilot airspeed (EAS), used as TAS",
        "alpha_beta": "not recorded",
    }
    if motor is not None:
        meta["motor"] = held_motor(motor, t)
    return FlightRecord(sensors=sensors, ins=InsData(r, p, h, valid), meta=meta)


def _mat_motor(mat, path):
    """``(t_s, values, label)``: ``CURR.Curr`` (cA) where it is not all zero, else the
    throttle ``CTUN.ThrOut`` (percent -> 1 full), else None."""
    from sahrs.io.ardupilot import throttle_fraction

    for name, col, label in (("CURR", "Curr", "CURR.Curr (A)"), ("CTUN", "ThrOut", "CTUN.ThrOut (throttle)")):
        try:
            m = _mat_message(mat, name, ("TimeMS", col), path)
        except InputError:
            continue
        if np.any(m[col] != 0):
            values = m[col] * 0.01 if name == "CURR" else throttle_fraction(m[col])
            return _check_time(m["TimeMS"] / 1000.0, f"{path}: {name}"), values, label
    return None


# --------------------------------------------------------------------------- PX4 text


def _load_txt(folder, name, min_cols):
    f = Path(folder) / name
    if not f.is_file():
        raise InputError(f"PX4 log folder {folder} has no {name}")
    try:
        import warnings

        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            a = np.loadtxt(f, ndmin=2)
    except ValueError as exc:
        raise InputError(f"{f}: not a whitespace-separated numeric table ({exc})") from None
    if a.shape[0] == 0:
        raise InputError(f"{f}: empty")
    if a.shape[1] < min_cols:
        raise InputError(f"{f}: has {a.shape[1]} columns, expected at least {min_cols}")
    return a


def read_px4_text(folder, *, frame_rate_hz: float = 30.0, date=PX4_DEFAULT_DATE) -> FlightRecord:
    """Read the PX4 2014 fixed-wing text logs (IMU, MAG, NTUN, ATT, GPS ``.txt``).

    Column 0 is time in ms. IMU: 2-4 p, q, r (rad/s), 5-7 specific force (m/s^2, body
    FRD), ~136 Hz. MAG: 2-4 field (mG, body axes), logged beside each IMU row; repeated
    (held) values are dropped so that only new magnetometer samples remain. NTUN: 7
    equivalent airspeed (m/s; taken as TAS, ~2 % low at 450 m), 8 baro altitude (m).
    ATT: 2-4 roll, pitch, yaw (deg) of the 2014 onboard estimator (the reference;
    heading taken as true: see docs/real-flights.md). GPS: 1 fix type, 6/7 lat/lon (deg).
    """
    folder = Path(folder)
    if not folder.exists():
        raise InputError(f"PX4 log folder not found: {folder}")
    if not folder.is_dir():
        raise InputError(f"{folder}: not a folder (a PX4 text log is a folder of IMU.txt, MAG.txt, ... files)")
    imu = _load_txt(folder, "IMU.txt", 8)
    mag = _load_txt(folder, "MAG.txt", 5)
    ntun = _load_txt(folder, "NTUN.txt", 9)
    att = _load_txt(folder, "ATT.txt", 5)
    gps = _load_txt(folder, "GPS.txt", 9)

    t_imu = _check_time(imu[:, 0] / 1000.0, f"{folder}/IMU.txt")
    t = frame_times(t_imu, frame_rate_hz)
    gyro = interval_average(t_imu, imu[:, 2:5], t)
    f_b = interval_average(t_imu, imu[:, 5:8], t)

    t_mag = _check_time(mag[:, 0] / 1000.0, f"{folder}/MAG.txt")
    new = _changed(mag[:, 2:5])
    mag_b = place_samples(t_mag[new], mag[new, 2:5] * NT_PER_MILLIGAUSS, t)

    t_ntun = _check_time(ntun[:, 0] / 1000.0, f"{folder}/NTUN.txt")
    tas = place_samples(t_ntun, ntun[:, 7], t)
    baro = place_samples(t_ntun, ntun[:, 8], t)

    t_gps = _check_time(gps[:, 0] / 1000.0, f"{folder}/GPS.txt")
    fix = gps[:, 1] >= 3
    if not np.any(fix):
        raise InputError(f"{folder}/GPS.txt: no 3-D fix (no position for the geomagnetic model)")
    latlon = hold_samples(t_gps, np.where(fix[:, None], gps[:, 6:8] * DEG, np.nan), t)

    t_att = _check_time(att[:, 0] / 1000.0, f"{folder}/ATT.txt")
    r, p, h, valid = interpolate_attitude(t_att, att[:, 2] * DEG, att[:, 3] * DEG, att[:, 4] * DEG, t)

    sensors = _sensor_data(t, gyro, mag_b, tas, baro, -f_b / G0, latlon[:, 0], latlon[:, 1], _decimal_year(date))
    meta = {
        "source": str(folder),
        "format": "px4-text",
        "date": str(date),
        "reference": "PX4 2014 onboard attitude estimator ATT roll/pitch/yaw (heading taken as true)",
        "airspeed": "PX4 equivalent airspeed, used as TAS",
        "alpha_beta": "not recorded",
    }
    return FlightRecord(sensors=sensors, ins=InsData(r, p, h, valid), meta=meta)


# --------------------------------------------------------------------------- OnSpeed

_ONSPEED_COLUMNS = (
    "timeStamp", "TAS", "Palt", "AngleofAttack", "VerticalG", "LateralG", "ForwardG",
    "RollRate", "PitchRate", "YawRate", "vnRoll", "vnPitch", "vnYaw", "vnGnssLat", "vnGnssLon",
)  # fmt: skip


def read_onspeed_csv(path, *, frame_rate_hz: float = 30.0, date=ONSPEED_DEFAULT_DATE) -> FlightRecord:
    """Read an OnSpeed Gen3 csv log (50 Hz; manned aircraft; no magnetometer).

    Conversions (signs checked against the VN-300's own body rates and accelerations,
    see docs/real-flights.md):

    * ``p = -RollRate``: the log's roll rate is positive left wing down (it
      anti-correlates, r = -0.97, with the VN-300 roll rate and with the derivative of
      vnRoll, while PitchRate and YawRate correlate positively); deg/s -> rad/s;
    * ``n_x = -ForwardG`` (ForwardG is the accelerometer's specific force in g),
      ``n_y = -LateralG``, ``n_z = VerticalG`` (already +1 g in level flight);
    * TAS kt -> m/s; Palt ft -> m; ``AngleofAttack`` deg -> alpha (rad).

    Sideslip is not measured (NaN); there is no magnetometer (all NaN). Reference: the
    VN-300 GNSS/INS ``vnRoll/vnPitch/vnYaw`` (true heading).
    """
    path = Path(path)
    _require_file(path, "OnSpeed log")
    cols = _read_csv_columns(path, _ONSPEED_COLUMNS)
    t_s = _check_time(cols["timeStamp"] / 1000.0, f"{path}: timeStamp")
    t = frame_times(t_s, frame_rate_hz)
    gyro = interval_average(t_s, np.column_stack([-cols["RollRate"], cols["PitchRate"], cols["YawRate"]]) * DEG, t)
    n_b = interval_average(t_s, np.column_stack([-cols["ForwardG"], -cols["LateralG"], cols["VerticalG"]]), t)
    new_air = _changed(np.column_stack([cols["TAS"], cols["Palt"]]))
    tas = place_samples(t_s[new_air], cols["TAS"][new_air] * KNOT_M_S, t)
    baro = place_samples(t_s[new_air], cols["Palt"][new_air] * FOOT_M, t)
    alpha = place_samples(t_s, cols["AngleofAttack"] * DEG, t)
    latlon = hold_samples(t_s, np.column_stack([cols["vnGnssLat"], cols["vnGnssLon"]]) * DEG, t)
    mag = np.full((t.size, 3), np.nan)
    r, p, h, valid = interpolate_attitude(t_s, cols["vnRoll"] * DEG, cols["vnPitch"] * DEG, cols["vnYaw"] * DEG, t)
    sensors = _sensor_data(t, gyro, mag, tas, baro, n_b, latlon[:, 0], latlon[:, 1], _decimal_year(date), alpha=alpha)
    meta = {
        "source": str(path),
        "format": "onspeed-csv",
        "date": str(date),
        "reference": "VectorNav VN-300 GNSS/INS vnRoll/vnPitch/vnYaw (true heading)",
        "airspeed": "OnSpeed TAS",
        "alpha_beta": "alpha measured (OnSpeed AngleofAttack); beta not recorded",
        "magnetometer": "none",
    }
    return FlightRecord(sensors=sensors, ins=InsData(r, p, h, valid), meta=meta)


def _read_csv_columns(path, names) -> dict:
    import csv

    try:
        with open(path, newline="", encoding="utf-8-sig") as fh:
            reader = csv.reader(fh)
            header = [h.strip() for h in next(reader, [])]
            rows = [r for r in reader if r and any(c.strip() for c in r)]
    except UnicodeDecodeError:
        raise InputError(f"{path}: not a text csv file") from None
    missing = [n for n in names if n not in header]
    if missing:
        raise InputError(f"{path}: missing column {missing[0]!r} (not an OnSpeed log?)")
    if not rows:
        raise InputError(f"{path}: no data rows")
    out = {}
    for name in names:
        j = header.index(name)
        vals = np.empty(len(rows))
        for i, row in enumerate(rows):
            try:
                vals[i] = float(row[j]) if row[j].strip() else np.nan
            except (ValueError, IndexError):
                cell = row[j] if j < len(row) else ""
                raise InputError(f"{path}: line {i + 2}, column {name!r}: not a number: {cell!r}") from None
        out[name] = vals
    return out


# --------------------------------------------------------------------------- dispatch


def detect_format(path) -> str:
    """Kind of log at ``path``: one of :data:`FORMATS`; InputError if unknown."""
    path = Path(path)
    if not path.exists():
        raise InputError(f"log not found: {path}")
    if path.is_dir():
        if (path / "IMU.txt").is_file() and (path / "ATT.txt").is_file():
            return "px4-text"
        raise InputError(f"{path}: folder is not a PX4 text log (no IMU.txt/ATT.txt); use --format")
    with open(path, "rb") as fh:
        head = fh.read(512)
    from sahrs.io.ardupilot import DATAFLASH_MAGIC, looks_like_tlog
    from sahrs.io.ulog import ULOG_MAGIC

    if head.startswith(ULOG_MAGIC):
        return "ulog"
    if head.startswith(DATAFLASH_MAGIC):
        return "dataflash"
    if looks_like_tlog(head):
        return "tlog"
    if head.startswith(b"MATLAB"):
        return "ardupilot-mat"
    first_line = head.split(b"\n", 1)[0]
    if b"timeStamp" in first_line and b"AngleofAttack" in first_line:
        return "onspeed-csv"
    if b"time_s" in first_line and b"gyro_x_deg_s" in first_line:
        return "record"
    raise InputError(
        f"{path}: unrecognized log format; use --format ({', '.join(FORMATS)}) or a column map (--map, docs/real-flights.md)"
    )


def read_log(path, fmt: str | None = None, *, frame_rate_hz: float = 30.0, column_map=None) -> FlightRecord:
    """Read any supported log (``fmt`` one of :data:`FORMATS`, auto-detected from the content
    when None), or any table through a column map (:mod:`sahrs.io.colmap`)."""
    if column_map is not None:
        from sahrs.io.colmap import read_mapped

        return read_mapped(path, column_map, frame_rate_hz=frame_rate_hz)
    fmt = detect_format(path) if fmt is None else fmt
    if fmt == "ardupilot-mat":
        return read_ardupilot_mat(path, frame_rate_hz=frame_rate_hz)
    if fmt == "px4-text":
        return read_px4_text(path, frame_rate_hz=frame_rate_hz)
    if fmt == "onspeed-csv":
        return read_onspeed_csv(path, frame_rate_hz=frame_rate_hz)
    if fmt == "record":
        from sahrs.io.record import read_record

        record = read_record(path)
        year = float(record.sensors.decimal_year[0])
        meta = {"reference": "the record's ins_* columns", **record.meta, "format": "record", "source": str(path),
                "date": record.meta.get("date") or f"decimal year {year:.3f}"}  # fmt: skip
        return dataclasses.replace(record, meta=meta)
    if fmt == "ulog":
        from sahrs.io.ulog import read_ulog

        return read_ulog(path, frame_rate_hz=frame_rate_hz)
    if fmt == "dataflash":
        from sahrs.io.ardupilot import read_dataflash

        return read_dataflash(path, frame_rate_hz=frame_rate_hz)
    if fmt == "tlog":
        from sahrs.io.ardupilot import read_tlog

        return read_tlog(path, frame_rate_hz=frame_rate_hz)
    raise InputError(f"unknown log format {fmt!r}; expected one of {', '.join(FORMATS)}")
