"""Readers of autopilot logs (ULog, DataFlash, tlog) and column maps: exact values on
files the tests write, and every sample log of ../shared/logsamples read or refused.
"""

from __future__ import annotations

import datetime as dt
import json
import math
from pathlib import Path

import numpy as np
import pytest
from conftest import SHARED
from logwriters import write_dataflash, write_tlog, write_ulog

from sahrs.errors import InputError
from sahrs.io import logs
from sahrs.io.colmap import load_column_map, read_mapped
from sahrs.io.magfit import interference_problems

G0 = 9.80665
DEG = math.pi / 180
LOGSAMPLES = SHARED / "logsamples"
REPO = Path(__file__).resolve().parents[2]


# --------------------------------------------------------------------------- ULog


def _ulog_flight(path, *, old=False, n=2500, cut_bytes=0, thrust=False):
    """A 10 s ULog at 250 Hz: roll rate 0.1 rad/s, level specific force, a field of
    (0.2, 0, 0.4) G turning slowly, GPS at 5 Hz, attitude at 50 Hz (roll 30 deg)."""
    t_us = [int(1_000_000 + k * 4000) for k in range(n)]
    mag = [(0.2 * math.cos(1e-3 * k), 0.2 * math.sin(1e-3 * k), 0.4) for k in range(n)]
    imu_fields = [("uint64_t", "timestamp", 1), ("float", "gyro_rad", 3), ("float", "accelerometer_m_s2", 3)]
    rows = [(t,) + (0.1, 0.0, 0.0) + (0.0, 0.0, -G0) for t in t_us]
    if old:
        imu_fields += [("float", "magnetometer_ga", 3), ("float", "baro_alt_meter", 1)]
        rows = [r + m + (100.0 + 0.01 * k,) for k, (r, m) in enumerate(zip(rows, mag))]
    q30 = (math.cos(15 * DEG), math.sin(15 * DEG), 0.0, 0.0)
    topics = [
        ("sensor_combined", 0, imu_fields, rows),
        ("vehicle_gps_position", 0, [("uint64_t", "timestamp", 1), ("int32_t", "lat", 1), ("int32_t", "lon", 1),
                                     ("uint8_t", "fix_type", 1), ("uint64_t", "time_utc_usec", 1)],
         [(t, 473977000, 85455000, 3, 1_700_000_000_000_000) for t in t_us[::50]]),
        ("vehicle_attitude", 0, [("uint64_t", "timestamp", 1), ("float", "q", 4)], [(t,) + q30 for t in t_us[::5]]),
    ]  # fmt: skip
    if not old:
        mag_fields = [("uint64_t", "timestamp", 1), ("float", "x", 1), ("float", "y", 1), ("float", "z", 1)]
        topics += [
            ("sensor_mag", 0, mag_fields, [(t,) + m for t, m in zip(t_us[::10], mag[::10])]),
            ("sensor_mag", 1, mag_fields, [(t,) + m for t, m in zip(t_us[::25], mag[::25])]),  # fewer: not chosen
            ("airspeed_validated", 0, [("uint64_t", "timestamp", 1), ("float", "true_airspeed_m_s", 1)],
             [(t, 15.0) for t in t_us[::25]]),
            ("vehicle_air_data", 0, [("uint64_t", "timestamp", 1), ("float", "baro_alt_meter", 1)],
             [(t, 420.0) for t in t_us[::25]]),
            ("battery_status", 0, [("uint64_t", "timestamp", 1), ("float", "current_a", 1)],
             [(t, 5.0 + (k % 3)) for k, t in enumerate(t_us[::25])]),
        ]  # fmt: skip
    if thrust:  # PX4 1.14+: the fixed-wing throttle as forward thrust, 0-1
        topics.append(("vehicle_thrust_setpoint", 0, [("uint64_t", "timestamp", 1), ("float", "xyz", 3)],
                       [(t, 0.4 + 0.1 * (k % 3), 0.0, 0.0) for k, t in enumerate(t_us[::25])]))  # fmt: skip
    write_ulog(path, topics, cut_bytes=cut_bytes)
    return np.array(t_us) * 1e-6


def test_ulog_thrust_setpoint_is_the_throttle_without_a_battery_current(tmp_path):
    """No battery_status, no actuator_controls: the forward thrust setpoint is the motor
    signal, written as the flight record's throttle column."""
    from sahrs.io.record import read_record, write_record

    path = tmp_path / "thrust.ulg"
    _ulog_flight(path, old=True, thrust=True)
    rec = logs.read_log(path)
    motor = rec.meta["motor"]
    assert motor["label"] == "vehicle_thrust_setpoint.xyz[0] (throttle)" and motor["column"] == "throttle"
    held = motor["values"][np.isfinite(motor["values"])]
    assert held.size > 200 and set(np.round(held, 6)) <= {0.4, 0.5, 0.6}
    write_record(tmp_path / "r.csv", rec)
    back = read_record(tmp_path / "r.csv")
    assert back.meta["motor"]["column"] == "throttle"
    np.testing.assert_allclose(back.meta["motor"]["values"], motor["values"], atol=1e-4, equal_nan=True)


def test_throttle_in_percent_is_read_as_a_fraction():
    from sahrs.io.ardupilot import throttle_fraction

    np.testing.assert_allclose(throttle_fraction([0.0, 45.0, 100.0]), [0.0, 0.45, 1.0])
    np.testing.assert_allclose(throttle_fraction([0.0, 0.45, 1.0]), [0.0, 0.45, 1.0])


@pytest.mark.parametrize("old", [False, True], ids=["separate-topics", "old-sensor-combined"])
def test_ulog_reader_exact_values(tmp_path, old):
    path = tmp_path / "flight.bin"  # the extension says nothing: detection from the content
    t_imu = _ulog_flight(path, old=old)
    assert logs.detect_format(path) == "ulog"
    rec = logs.read_log(path)
    s = rec.sensors
    # frames span the IMU samples at 30 Hz
    assert s.time_s[0] == pytest.approx(t_imu[0]) and t_imu[-1] - 1 / 30 < s.time_s[-1] <= t_imu[-1]
    assert np.allclose(np.diff(s.time_s), 1 / 30)
    assert np.allclose(s.gyro_b, [0.1, 0, 0], atol=1e-6)
    assert np.allclose(s.load_factor_b, [0, 0, 1], atol=1e-6)  # level: n_z = +1
    f = s.mag_b_nT[np.all(np.isfinite(s.mag_b_nT), axis=1)]
    assert f.shape[0] > 50 and np.allclose(np.linalg.norm(f, axis=1), 1e5 * math.hypot(0.2, 0.4), rtol=1e-5)
    assert np.allclose(np.degrees(s.lat), 47.3977) and np.allclose(np.degrees(s.lon), 8.5455)
    assert rec.meta["date"] == "2023-11-14"  # time_utc_usec 1.7e15 us
    assert np.allclose(np.degrees(rec.ins.roll[rec.ins.valid]), 30.0, atol=1e-4)
    assert np.allclose(rec.ins.pitch, 0, atol=1e-6) and rec.meta["imu_rate_hz"] == pytest.approx(250.0)
    if old:
        assert rec.meta["magnetometer"] == "sensor_combined.magnetometer_ga"
        assert rec.meta["baro"] == "sensor_combined.baro_alt_meter"
        assert np.all(np.isnan(s.tas_m_s))
    else:
        assert rec.meta["magnetometer"] == "sensor_mag[0]"  # the instance with the most samples
        assert np.nanmedian(s.tas_m_s) == pytest.approx(15.0) and np.nanmedian(s.baro_alt_m) == pytest.approx(420.0)
        assert rec.meta["motor"]["label"].startswith("battery_status")


def test_ulog_cut_and_missing_topics(tmp_path):
    cut = tmp_path / "cut.ulg"
    t_imu = _ulog_flight(cut, cut_bytes=7)  # last message cut in the middle
    rec = logs.read_log(cut)
    assert rec.sensors.time_s[-1] > t_imu[-1] - 0.1
    bare = tmp_path / "bare.ulg"
    write_ulog(bare, [("vehicle_attitude", 0, [("uint64_t", "timestamp", 1), ("float", "q", 4)],
                       [(1000, 1.0, 0.0, 0.0, 0.0)])])  # fmt: skip
    with pytest.raises(InputError, match="no IMU") as exc:
        logs.read_log(bare)
    assert "\n" not in str(exc.value)
    junk = tmp_path / "junk.ulg"
    junk.write_bytes(b"ULog\x01\x12\x35\x01" + b"\xff" * 40)
    with pytest.raises(InputError, match="ULog"):
        logs.read_log(junk)


# --------------------------------------------------------------------------- DataFlash

_IMU_NEW = ("IMU", "QBffffff", "TimeUS,I,GyrX,GyrY,GyrZ,AccX,AccY,AccZ")
_GPS_NEW = ("GPS", "QBBIHLLe", "TimeUS,I,Status,GMS,GWk,Lat,Lng,Alt")
_ATT = ("ATT", "QccC", "TimeUS,Roll,Pitch,Yaw")
_MAG_NEW = ("MAG", "QBhhh", "TimeUS,I,MagX,MagY,MagZ")


def _dataflash_new(path, *, cut_bytes=0, units=True, mag_unit="G"):
    t = [1_000_000 + 20_000 * k for k in range(500)]  # 10 s at 50 Hz
    msgs = [
        (*_IMU_NEW, [(u, 0, 0.0, 0.05, 0.0, 0.0, 0.0, -G0) for u in t] + [(u, 1, 9.0, 9.0, 9.0, 0, 0, 0) for u in t]),
        (*_GPS_NEW, [(u, 0, 3, 345_600_000, 2290, -35.3632, 149.1652, 584.0) for u in t[::10]]),
        (*_ATT, [(u, 10.0, 5.0, 270.0) for u in t[::2]]),
        (*_MAG_NEW, [(u, 0, 200, 50, -400) for u in t[::5]]),
        ("BARO", "QBf", "TimeUS,I,Alt", [(u, 0, 4.0) for u in t[::5]]),
        ("ARSP", "QBf", "TimeUS,I,Airspeed", [(u, 0, 22.0) for u in t[::5]]),
        ("BAT", "QBf", "TimeUS,Instance,Curr", [(u, 0, 10.0 + k % 4) for k, u in enumerate(t[::5])]),
        ("AOA", "Qff", "TimeUS,AOA,SSA", [(u, 4.0, 0.5) for u in t[::5]]),
    ]
    ids = {"IMU": "s#EEEooo", "MAG": "s#" + mag_unit * 3, "ATT": "sddh", "GPS": "s#--sDUm", "BARO": "s#m",
           "ARSP": "s#n", "BAT": "s#A"}  # fmt: skip
    write_dataflash(path, msgs, units=ids if units else None, cut_bytes=cut_bytes)
    return np.array(t) * 1e-6


def test_dataflash_new_format_exact_values(tmp_path):
    path = tmp_path / "log.dat"
    t_imu = _dataflash_new(path)
    assert logs.detect_format(path) == "dataflash"
    rec = logs.read_log(path)
    s = rec.sensors
    assert s.time_s[0] == pytest.approx(t_imu[0]) and s.time_s[-1] > t_imu[-1] - 1 / 30
    assert np.allclose(s.gyro_b, [0, 0.05, 0], atol=1e-6)  # instance 0 only
    assert np.allclose(s.load_factor_b, [0, 0, 1], atol=1e-6)
    f = s.mag_b_nT[np.all(np.isfinite(s.mag_b_nT), axis=1)]
    assert np.allclose(f, [20_000, 5_000, -40_000])  # mGauss x 100
    assert np.nanmedian(s.tas_m_s) == pytest.approx(22.0)
    assert np.nanmedian(s.baro_alt_m) == pytest.approx(584.0)  # 4 m above home + GPS home 580 m
    assert rec.meta["date"] == str(dt.date(1980, 1, 6) + dt.timedelta(weeks=2290, milliseconds=345_600_000))
    assert np.allclose(np.degrees(rec.ins.roll), 10) and np.allclose(np.degrees(rec.ins.heading), 270)
    # ArduPlane's AOA is its own AHRS estimate: not put into the record
    assert np.all(np.isnan(s.alpha)) and "not used" in rec.meta["alpha_beta"]
    assert rec.meta["motor"]["label"] == "BAT.Curr (A)"


def test_dataflash_cut_mid_record_and_units(tmp_path):
    path = tmp_path / "cut.bin"
    t_imu = _dataflash_new(path, cut_bytes=9)
    rec = logs.read_log(path)
    assert rec.sensors.time_s[-1] > t_imu[-1] - 0.1  # ends at the last complete message
    bad = tmp_path / "units.bin"
    _dataflash_new(bad, mag_unit="E")  # MAG declared in rad/s
    with pytest.raises(InputError, match=r"MAG\.MagX is in 'rad/s', expected 'mGauss'"):
        logs.read_log(bad)


def test_dataflash_old_format_gps_time_of_week_is_not_boot_time(tmp_path):
    """ArduPlane 3.x: TimeMS since boot; GPS.TimeMS is the GPS time of week, GPS.T boot time."""
    path = tmp_path / "old.BIN"
    t_ms = [5000 + 100 * k for k in range(300)]  # 30 s at 10 Hz
    imu = ("IMU", "Iffffff", "TimeMS,GyrX,GyrY,GyrZ,AccX,AccY,AccZ",
           [(m, 0.0, 0.0, 0.02, 0.0, 0.0, -G0) for m in t_ms])  # fmt: skip
    gps = ("GPS", "BIHLLeI", "Status,TimeMS,Week,Lat,Lng,Alt,T",
           [(3, 388_800_000 + m, 1825, 42.85, -2.65, 520.0, m) for m in t_ms[::2]])  # fmt: skip
    att = ("ATT", "IccC", "TimeMS,Roll,Pitch,Yaw", [(m, 0.0, 2.0, 90.0) for m in t_ms])
    # GPS messages first in the file: a reader taking GPS TimeMS for boot time would break
    write_dataflash(path, [gps, imu, att])
    rec = logs.read_log(path)
    s = rec.sensors
    assert s.time_s[0] == pytest.approx(5.0) and s.time_s[-1] == pytest.approx(34.9, abs=1 / 30)
    assert np.allclose(np.degrees(s.lat), 42.85) and rec.meta["date"] == "2015-01-01"  # week 1825 + 4.5 days
    assert rec.meta["magnetometer"] == "none" and np.all(np.isnan(s.mag_b_nT))
    with pytest.raises(InputError, match="no IMU"):
        write_dataflash(tmp_path / "noimu.bin", [gps, att])
        logs.read_log(tmp_path / "noimu.bin")


# --------------------------------------------------------------------------- tlog


@pytest.mark.parametrize("imu", ["SCALED_IMU", "RAW_IMU"])
def test_tlog_reader(tmp_path, imu):
    path = tmp_path / "flight.tlog"
    t0 = 1_700_000_000.0
    msgs = []
    for k in range(300):  # 10 s at 30 Hz
        boot_ms = 60_000 + 33 * k
        t = t0 + boot_ms * 1e-3 + 0.05
        stamp = dict(time_boot_ms=boot_ms) if imu == "SCALED_IMU" else dict(time_usec=boot_ms * 1000)
        msgs.append((t, imu, dict(**stamp, xacc=0, yacc=0, zacc=-1000, xgyro=0, ygyro=0,
                                  zgyro=100, xmag=200, ymag=0, zmag=400)))  # fmt: skip
        msgs.append((t, "ATTITUDE", dict(time_boot_ms=boot_ms, roll=0.1, pitch=-0.05, yaw=1.0, rollspeed=0,
                                         pitchspeed=0, yawspeed=0.1)))  # fmt: skip
        if k % 6 == 0:
            msgs.append((t, "VFR_HUD", dict(airspeed=18.0, groundspeed=17.0, heading=57, throttle=60, alt=30.0,
                                            climb=0.0)))  # fmt: skip
            msgs.append((t, "SCALED_PRESSURE", dict(time_boot_ms=boot_ms, press_abs=1013.25, press_diff=0.0,
                                                    temperature=1500)))  # fmt: skip
            msgs.append((t, "GPS_RAW_INT", dict(time_usec=int(t * 1e6), fix_type=3, lat=473977000, lon=85455000,
                                                alt=500000, eph=100, epv=100, vel=1700, cog=0,
                                                satellites_visible=10)))  # fmt: skip
    write_tlog(path, msgs)
    assert logs.detect_format(path) == "tlog"
    rec = logs.read_log(path)
    s = rec.sensors
    assert s.time_s[0] == pytest.approx(60.0) and s.time_s[-1] == pytest.approx(60 + 0.033 * 299, abs=1 / 30)
    assert np.allclose(s.gyro_b, [0, 0, 0.1], atol=1e-9)  # mrad/s
    assert np.allclose(s.load_factor_b, [0, 0, 1], atol=1e-9)  # milli-g of specific force
    f = s.mag_b_nT[np.all(np.isfinite(s.mag_b_nT), axis=1)]
    assert np.allclose(f, [20_000, 0, 40_000])
    assert np.nanmedian(s.tas_m_s) == pytest.approx(18.0)
    assert abs(np.nanmedian(s.baro_alt_m)) < 0.1  # ISA pressure altitude of 1013.25 hPa
    assert np.allclose(rec.ins.roll[rec.ins.valid], 0.1, atol=1e-6) and rec.meta["date"] == "2023-11-14"


def test_unrecognized_content(tmp_path):
    junk = tmp_path / "flight.ulg"  # a ULog name, text content
    junk.write_text("time,a\n1,2\n")
    with pytest.raises(InputError, match="unrecognized log format"):
        logs.read_log(junk)


# --------------------------------------------------------------------------- the sample logs


def _imu_span(path):
    fmt = logs.detect_format(path)
    if fmt == "ulog":
        from pyulog import ULog

        d = ULog(str(path), message_name_filter_list=["sensor_combined"]).get_dataset("sensor_combined")
        t = d.data["timestamp"] * 1e-6
    else:
        from pymavlink import DFReader

        r = DFReader.DFReader_binary(str(path))
        ts = []
        while (m := r.recv_match(type="IMU")) is not None:
            if getattr(m, "I", 0) == 0:
                ts.append(m.TimeUS * 1e-6 if "TimeUS" in m.get_fieldnames() else m.TimeMS * 1e-3)
        t = np.array(ts)
    return float(t[0]), float(t[-1])


SAMPLES = sorted(p.name for p in LOGSAMPLES.glob("*") if p.suffix.lower() in (".ulg", ".bin")) if LOGSAMPLES.is_dir() else []


@pytest.mark.skipif(not SAMPLES, reason=f"sample logs not found at {LOGSAMPLES} (set SAHRS_SHARED)")
@pytest.mark.parametrize("name", SAMPLES)
def test_every_sample_log_read_or_refused_in_one_line(name):
    path = LOGSAMPLES / name
    try:
        rec = logs.read_log(path)
    except InputError as exc:
        msg = str(exc)
        assert "\n" not in msg and str(path) in msg
        assert any(w in msg for w in ("no IMU", "no GPS", "no vehicle_gps_position", "no date")), msg
        return
    t0, t1 = _imu_span(path)
    s = rec.sensors
    assert s.time_s[0] == pytest.approx(t0) and t1 - 1 / 30 < s.time_s[-1] <= t1 + 1e-9
    assert np.all(np.isfinite(s.gyro_b)) and np.all(np.isfinite(s.load_factor_b))
    # at rest or in level flight on average: |n| about 1 g
    assert abs(np.median(np.linalg.norm(s.load_factor_b, axis=1)) - 1.0) < 0.1


# --------------------------------------------------------------------------- column maps


def _write_map(tmp_path, doc) -> Path:
    p = tmp_path / "map.json"
    p.write_text(json.dumps(doc))
    return p


_GOOD = {
    "date": "2024-05-01",
    "position": {"lat_deg": 50.0, "lon_deg": 10.0},
    "sources": {"main": {"time": "t_ms", "time_unit": "ms"}},
    "columns": {
        "gyro_x": {"column": "p", "unit": "deg/s", "scale": -1},
        "gyro_y": {"column": "q", "unit": "deg/s"},
        "gyro_z": {"column": "r", "unit": "deg/s"},
        "nx": {"column": "ax", "unit": "g"},
        "ny": {"column": "ay", "unit": "g"},
        "nz": {"column": "az", "unit": "g"},
        "tas": {"column": "v", "unit": "kt"},
        "mag_x": {"column": "mz", "unit": "uT"},
        "mag_y": {"column": "my", "unit": "uT"},
        "mag_z": {"column": "mx", "unit": "uT", "scale": -1},
    },
}


def test_column_map_conversions(tmp_path):
    data = tmp_path / "daq.csv"
    rows = ["t_ms,p,q,r,ax,ay,az,v,mx,my,mz"]
    rows += [f"{100 * k},10,0,-5,0.1,0,1,100,-40,5,20" for k in range(60)]
    data.write_text("\n".join(rows) + "\n")
    rec = read_mapped(data, _write_map(tmp_path, _GOOD))
    s = rec.sensors
    assert s.time_s[0] == 0 and s.time_s[-1] == pytest.approx(5.9, abs=1 / 30)
    assert np.allclose(s.gyro_b, np.radians([-10, 0, -5]))  # sign flip
    assert np.allclose(s.load_factor_b, [0.1, 0, 1])  # load factor stays in g
    assert np.allclose(np.nanmedian(s.tas_m_s), 100 * 1852 / 3600)
    f = s.mag_b_nT[np.all(np.isfinite(s.mag_b_nT), axis=1)]
    assert np.allclose(f, [20_000, 5_000, 40_000])  # axis permutation, uT -> nT
    assert np.allclose(np.degrees(s.lat), 50.0) and rec.ins is None


@pytest.mark.parametrize(
    "change, message",
    [
        ({"colour": 1}, "unknown key 'colour'"),
        ({"date": 2024}, "'date' must be text"),
        ({"columns": {**_GOOD["columns"], "gyro_w": {"column": "w", "unit": "deg/s"}}}, "unknown quantity 'columns.gyro_w'"),
        ({"columns": {**_GOOD["columns"], "tas": {"column": "v", "unit": "furlong"}}}, "unknown unit 'furlong'"),
        ({"columns": {**_GOOD["columns"], "tas": {"column": "v", "unit": "deg"}}}, "'columns.tas.unit' 'deg' is not a unit of speed"),
        ({"columns": {**_GOOD["columns"], "tas": {"column": "v", "unit": "kt", "scale": "x"}}}, "'columns.tas.scale': must be a number"),
        ({"columns": {**_GOOD["columns"], "tas": {"column": "v", "unit": "kt", "sauce": 1}}}, "unknown key 'columns.tas.sauce'"),
        ({"columns": {k: v for k, v in _GOOD["columns"].items() if k != "mag_y"}}, "has mag_x but not mag_y"),
        ({"columns": {k: v for k, v in _GOOD["columns"].items() if k[0] != "n"}}, "accel_x/y/z (specific force) or nx/ny/nz"),
        ({"sources": {"main": {"time": "t_ms", "time_unit": "fortnight"}}}, "'time_unit' must be one of s, ms, us"),
        ({"position": None}, "lat/lon columns or a fixed 'position'"),
    ],
)  # fmt: skip
def test_column_map_errors_are_one_line(tmp_path, change, message):
    doc = {**_GOOD, **change}
    if change.get("position", 0) is None:
        del doc["position"]
    with pytest.raises(InputError) as exc:
        load_column_map(_write_map(tmp_path, doc))
    assert message in str(exc.value) and "\n" not in str(exc.value)


def test_column_map_missing_column_names_it(tmp_path):
    data = tmp_path / "daq.csv"
    data.write_text("t_ms,p,q,r,ax,ay,az,v,mx,my\n0,1,1,1,0,0,1,1,1,1\n")
    with pytest.raises(InputError, match="mz"):
        read_mapped(data, _write_map(tmp_path, _GOOD))


@pytest.mark.parametrize("name", ["dlr-attas.json", "mit-seaway-flight3.json"])
def test_docs_maps_are_valid(name):
    m = load_column_map(REPO / "docs" / "maps" / name)
    assert "gyro_x" in m.columns


def test_attas_map_against_its_ins(flightlogs):
    """ATTAS through docs/maps/dlr-attas.json: gyro integration tracks the INS attitude."""
    from sahrs.rotation import dcm_from_euler, dcm_from_rotvec, euler_from_dcm

    rec = read_mapped(flightlogs / "dlr-attas" / "fAttasAil1.mat", REPO / "docs" / "maps" / "dlr-attas.json")
    s, ins = rec.sensors, rec.ins
    assert abs(np.median(s.load_factor_b[:, 2]) - 1.0) < 0.1
    # 25 Hz samples in 30 Hz frames: about one frame in six has none
    assert 100 < np.nanmedian(s.tas_m_s) < 140 and 0.8 < np.mean(np.isfinite(s.alpha)) < 0.86
    errs, moves = [], []
    for k in range(0, len(s) - 30, 30):  # 1 s spans
        C = dcm_from_euler(ins.roll[k], ins.pitch[k], ins.heading[k])
        for j in range(k + 1, k + 31):
            C = C @ dcm_from_rotvec(s.gyro_b[j] * (s.time_s[j] - s.time_s[j - 1]))
        r, p, _ = euler_from_dcm(C)
        errs.append(max(abs(r - ins.roll[k + 30]), abs(p - ins.pitch[k + 30])))
        moves.append(abs(ins.roll[k + 30] - ins.roll[k]))
    assert np.degrees(np.median(errs)) < 0.5 and np.degrees(np.max(moves)) > 5.0


def test_motor_interference_refused_when_insignificant_or_implausible():
    """No interference in the readings: k not significant; an absurd one: implausible."""
    rng = np.random.default_rng(4)
    n = 3000
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    current = rng.uniform(0, 20, n)
    b = 50_000 * u + [3000, -1000, 500] + rng.normal(0, 50, (n, 3))
    fit = logs.fit_mag_interference(b, current, 50_000.0)
    assert any("not significant" in p for p in interference_problems(fit, current, 50_000.0))
    big = 50_000 * u + np.outer(current - current.mean(), [4000.0, 0.0, 0.0])  # 40,000 nT over +-10 A
    fit = logs.fit_mag_interference(big, current, 50_000.0)
    assert any("implausible" in p for p in interference_problems(fit, current, 50_000.0))


def test_motor_interference_regressed_out():
    """Readings = Earth field (random attitudes) + hard iron + k * current: k recovered."""
    rng = np.random.default_rng(3)
    n = 4000
    u = rng.normal(size=(n, 3))
    u /= np.linalg.norm(u, axis=1)[:, None]
    current = rng.uniform(0, 20, n)
    k = np.array([150.0, -80.0, 60.0])  # nT per A
    b = 50_000 * u + [3000, -1000, 500] + np.outer(current - current.mean(), k) + rng.normal(0, 50, (n, 3))
    fit = logs.fit_mag_interference(b, current, 50_000.0)
    assert np.allclose(fit.k_nT, k, atol=3.0)  # nT/A
    assert fit.before_nT > 500 and fit.after_nT < 80  # strength residual, nT rms (sensor noise 50 nT per axis)
    # the covariance is honest: the error within 4 sigma per axis, sigma a fraction of a nT/A
    assert np.all(np.abs(fit.k_nT - k) <= 4 * fit.k_sigma_nT) and np.all(fit.k_sigma_nT < 2.0)
    assert not interference_problems(fit, current, 50_000.0)
    # the corrected readings fit a sphere whose centre is the hard iron
    cal = logs.fit_mag_sphere(fit.corrected, 50_000.0)
    assert np.allclose(cal.provenance["center_nT"], [3000, -1000, 500], atol=30)


def test_build_record_samples_and_deprecated_keywords():
    """The series given as one Samples record, or (deprecated, with a warning) as keywords."""
    t = np.linspace(0.0, 2.0, 201)
    imu = (t, np.zeros((t.size, 3)), None, np.tile([0.0, 0.0, 1.0], (t.size, 1)))
    position = (t[:1], np.array([0.9]), np.array([0.2]))
    tas = (t[::10], np.full(t[::10].size, 50.0))
    rec = logs.build_record("x", "test", imu, logs.Samples(position=position, tas=tas), date="2025-01-01")
    with pytest.warns(DeprecationWarning, match="Samples"):
        old = logs.build_record("x", "test", imu, position=position, tas=tas, date="2025-01-01")
    for name in ("tas_m_s", "lat", "load_factor_b", "mag_b_nT"):
        np.testing.assert_array_equal(getattr(rec.sensors, name), getattr(old.sensors, name))
    assert np.nanmax(rec.sensors.tas_m_s) == 50.0
    with pytest.raises(TypeError, match="airspeed"):
        logs.build_record("x", "test", imu, airspeed=tas, position=position, date="2025-01-01")
