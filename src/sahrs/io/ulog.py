"""PX4 ULog (``.ulg``) files into flight records, through pyulog.

Topics used (the first one present with samples wins; docs/real-flights.md):

* IMU: ``sensor_combined`` (``gyro_rad``, ``accelerometer_m_s2``: averages over the
  sensor's integration interval), else ``vehicle_imu`` (``delta_angle`` /
  ``delta_angle_dt``, ``delta_velocity`` / ``delta_velocity_dt``), else
  ``sensor_gyro`` + ``sensor_accel`` (``x, y, z``). Body FRD.
* Magnetometer (gauss, body axes; 1 G = 1e5 nT): ``sensor_mag`` (raw, before PX4's
  calibration: sahrs calibrates it itself) or ``vehicle_magnetometer``, whichever
  instance has the most samples; old logs (2016-17) keep it in
  ``sensor_combined.magnetometer_ga``.
* Airspeed: ``airspeed_validated.true_airspeed_m_s``, else ``airspeed.true_airspeed_m_s``.
* Baro altitude: ``vehicle_air_data.baro_alt_meter``, else (old logs)
  ``sensor_combined.baro_alt_meter``; a baro that reads exactly 0 throughout ("no
  barometer found") is taken as absent.
* Position and date: ``vehicle_gps_position`` (``lat``/``lon`` in 1e-7 deg, ``fix_type``
  >= 3, ``time_utc_usec``).
* Reference: ``vehicle_attitude.q`` (body FRD to NED, Hamilton, scalar first).
* Motor interference signal: ``battery_status.current_a`` (instance with the most
  samples), else ``actuator_controls_0.control[3]`` (throttle), else (PX4 1.14 and later)
  the fixed-wing forward thrust ``vehicle_thrust_setpoint.xyz[0]`` (instance 0, 0-1).

Multi-instance topics are told apart by pyulog's ``multi_id``; instance 0 is used where
one must be chosen, unless another has more samples. Times are the ULog's microseconds
since boot.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sahrs.errors import InputError

__all__ = ["ULOG_MAGIC", "read_ulog", "TOPICS"]

ULOG_MAGIC = b"ULog\x01\x12\x35"
NT_PER_GAUSS = 1e5

TOPICS = (
    "sensor_combined", "vehicle_imu", "sensor_gyro", "sensor_accel", "sensor_mag", "vehicle_magnetometer",
    "airspeed", "airspeed_validated", "vehicle_air_data", "vehicle_gps_position", "vehicle_attitude",
    "battery_status", "actuator_controls_0", "vehicle_thrust_setpoint",
)  # fmt: skip
"""The topics pyulog is asked to parse (the others are skipped: faster)."""


def _topics(ulog) -> dict:
    out: dict = {}
    for d in ulog.data_list:
        if d.data["timestamp"].size:
            out.setdefault(d.name, []).append(d)
    return out


def _largest(instances):
    return max(instances, key=lambda d: (d.data["timestamp"].size, -d.multi_id))


def _vec(d, name):
    keys = [f"{name}[{i}]" for i in range(3)]
    if not all(k in d.data for k in keys):
        return None
    return np.column_stack([d.data[k].astype(float) for k in keys])


def _xyz(d):
    if not all(k in d.data for k in ("x", "y", "z")):
        return None
    return np.column_stack([d.data[k].astype(float) for k in ("x", "y", "z")])


def _time(d):
    return d.data["timestamp"].astype(float) * 1e-6


def _imu(topics, path):
    for d in topics.get("sensor_combined", []):
        gyro, acc = _vec(d, "gyro_rad"), _vec(d, "accelerometer_m_s2")
        if gyro is not None and acc is not None:
            return (_time(d), gyro, acc, None), "sensor_combined"
    for d in sorted(topics.get("vehicle_imu", []), key=lambda d: d.multi_id):
        da, dv = _vec(d, "delta_angle"), _vec(d, "delta_velocity")
        if da is None or dv is None or "delta_angle_dt" not in d.data:
            continue
        dt_a = d.data["delta_angle_dt"].astype(float) * 1e-6
        dt_v = d.data["delta_velocity_dt"].astype(float) * 1e-6
        ok = (dt_a > 0) & (dt_v > 0)
        t = d.data.get("timestamp_sample", d.data["timestamp"]).astype(float)[ok] * 1e-6
        return (t, da[ok] / dt_a[ok, None], dv[ok] / dt_v[ok, None], None), f"vehicle_imu[{d.multi_id}]"
    gyros, accels = topics.get("sensor_gyro", []), topics.get("sensor_accel", [])
    if gyros and accels:
        g, a = _largest(gyros), _largest(accels)
        tg, ta = _time(g), _time(a)
        acc = np.column_stack([np.interp(tg, ta, c) for c in _xyz(a).T])
        return (tg, _xyz(g), acc, None), f"sensor_gyro[{g.multi_id}] + sensor_accel[{a.multi_id}]"
    raise InputError(f"{path}: ULog has no IMU (sensor_combined, vehicle_imu or sensor_gyro + sensor_accel)")


def _mag(topics):
    candidates = []
    for name in ("sensor_mag", "vehicle_magnetometer"):
        for d in topics.get(name, []):
            v = _xyz(d) if name == "sensor_mag" else _vec(d, "magnetometer_ga")
            if v is not None:
                candidates.append((d.data["timestamp"].size, name == "sensor_mag", d, v, f"{name}[{d.multi_id}]"))
    for d in topics.get("sensor_combined", []):
        v = _vec(d, "magnetometer_ga")
        if v is not None:
            t = _time(d)
            if "magnetometer_timestamp_relative" in d.data:
                t = t + d.data["magnetometer_timestamp_relative"].astype(float) * 1e-6
            new = np.r_[True, np.any(np.diff(v, axis=0) != 0, axis=1)]  # held repeats
            return (t[new], v[new] * NT_PER_GAUSS), "sensor_combined.magnetometer_ga"
    if not candidates:
        return None, "none"
    _, _, d, v, label = max(candidates, key=lambda c: (c[0], c[1]))
    return (_time(d), v * NT_PER_GAUSS), label


def _baro(topics):
    for d in topics.get("vehicle_air_data", []):
        if "baro_alt_meter" in d.data:
            return (_time(d), d.data["baro_alt_meter"].astype(float)), "vehicle_air_data.baro_alt_meter"
    for d in topics.get("sensor_combined", []):
        if "baro_alt_meter" in d.data:
            alt = d.data["baro_alt_meter"].astype(float)
            if np.any(alt != 0):
                t = _time(d)
                if "baro_timestamp_relative" in d.data:
                    t = t + d.data["baro_timestamp_relative"].astype(float) * 1e-6
                new = np.r_[True, np.diff(alt) != 0]
                return (t[new], alt[new]), "sensor_combined.baro_alt_meter"
    return None, "none"


def _tas(topics):
    for name in ("airspeed_validated", "airspeed"):
        for d in topics.get(name, []):
            if "true_airspeed_m_s" in d.data:
                v = d.data["true_airspeed_m_s"].astype(float)
                return (_time(d), np.where(np.isfinite(v), v, np.nan)), f"{name}.true_airspeed_m_s"
    return None, "none"


def _gps(topics):
    for d in topics.get("vehicle_gps_position", []):
        if "lat" not in d.data:
            continue
        fix = d.data["fix_type"] >= 3 if "fix_type" in d.data else np.ones(d.data["lat"].size, bool)
        lat = np.where(fix, d.data["lat"].astype(float) * 1e-7, np.nan) * np.pi / 180.0
        lon = np.where(fix, d.data["lon"].astype(float) * 1e-7, np.nan) * np.pi / 180.0
        date = None
        if "time_utc_usec" in d.data:
            utc = d.data["time_utc_usec"][fix]
            utc = utc[utc > 1_000_000_000 * 10**6]  # after 2001: a real UTC time
            if utc.size:
                import datetime as dt

                date = dt.datetime.fromtimestamp(float(np.median(utc)) * 1e-6, dt.timezone.utc).date()
        return (_time(d), lat, lon), date
    return None, None


def _attitude(topics):
    from scipy.spatial.transform import Rotation

    from sahrs.rotation import euler_from_dcm

    for d in topics.get("vehicle_attitude", []):
        keys = [f"q[{i}]" for i in range(4)]
        if not all(k in d.data for k in keys):
            continue
        q = np.column_stack([d.data[k].astype(float) for k in keys])
        ok = np.all(np.isfinite(q), axis=1) & (np.linalg.norm(q, axis=1) > 0.5)
        if not np.any(ok):
            continue
        C_bn = Rotation.from_quat(q[ok][:, [1, 2, 3, 0]]).as_matrix()  # body -> NED
        r, p, h = euler_from_dcm(C_bn)
        return _time(d)[ok], r, p, h
    return None


def _motor(topics):
    batteries = [d for d in topics.get("battery_status", []) if "current_a" in d.data]
    if batteries:
        d = _largest(batteries)
        cur = d.data["current_a"].astype(float)
        ok = np.isfinite(cur) & (cur >= 0)
        if np.any(cur[ok] > 0):
            return _time(d)[ok], cur[ok], f"battery_status[{d.multi_id}].current_a (A)"
    for d in topics.get("actuator_controls_0", []):
        if "control[3]" in d.data:
            return _time(d), d.data["control[3]"].astype(float), "actuator_controls_0.control[3] (throttle)"
    for d in topics.get("vehicle_thrust_setpoint", []):  # PX4 1.14+: no actuator_controls
        if d.multi_id == 0 and "xyz[0]" in d.data and np.any(d.data["xyz[0]"] != 0):
            return _time(d), d.data["xyz[0]"].astype(float), "vehicle_thrust_setpoint.xyz[0] (throttle)"
    return None


def read_ulog(path, *, frame_rate_hz: float = 30.0, date=None):
    """Read a PX4 ULog into a :class:`sahrs.data.FlightRecord` (module docstring).

    Raises
    ------
    sahrs.errors.InputError
        Not a ULog, corrupt, or without IMU, GPS position or date (named in the message).
    """
    from pyulog import ULog

    from sahrs.io.logs import Samples, _require_file, build_record

    path = Path(path)
    _require_file(path, "ULog")
    try:
        ulog = ULog(str(path), message_name_filter_list=list(TOPICS), disable_str_exceptions=True)
    except Exception as exc:  # pyulog raises many kinds on a corrupt file
        raise InputError(f"{path}: not a readable ULog ({type(exc).__name__}: {exc})") from None
    topics = _topics(ulog)
    imu, imu_src = _imu(topics, path)
    mag, mag_src = _mag(topics)
    baro, baro_src = _baro(topics)
    tas, tas_src = _tas(topics)
    position, gps_date = _gps(topics)
    if position is None:
        raise InputError(f"{path}: ULog has no vehicle_gps_position (the geomagnetic model needs a position)")
    attitude = _attitude(topics)
    motor = _motor(topics)
    meta = {
        "reference": "PX4 vehicle_attitude (EKF2 or attitude estimator), heading true",
        "imu": imu_src,
        "magnetometer": mag_src,
        "airspeed": tas_src if tas is None else f"{tas_src}, used as TAS",
        "baro": baro_src,
        "alpha_beta": "not recorded",
        "firmware": ulog.msg_info_dict.get("ver_sw", ""),
    }
    return build_record(
        str(path), "ulog", imu, Samples(mag=mag, tas=tas, baro=baro, position=position, attitude=attitude, motor=motor),
        date=date if date is not None else gps_date, meta=meta, frame_rate_hz=frame_rate_hz,
    )  # fmt: skip
