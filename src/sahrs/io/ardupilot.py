"""ArduPilot DataFlash (``.bin``) logs and MAVLink telemetry logs (``.tlog``), through pymavlink.

**DataFlash** (pymavlink's ``DFReader_binary``, whose index of message offsets is used
to decode only the messages needed; docs/real-flights.md):

* IMU: ``IMU`` (instance 0: the ``I`` field in 4.x logs; ``IMU`` rather than ``IMU2`` in
  older ones): ``GyrX/Y/Z`` rad/s, ``AccX/Y/Z`` specific force m/s^2, body FRD.
* Magnetometer: ``MAG`` instance 0, ``MagX/Y/Z`` mGauss (offsets applied), x100 -> nT.
* Airspeed: ``ARSP.Airspeed`` (EAS, used as TAS), else ``CTUN.As`` (4.x), else
  ``NTUN.Arspd`` (3.x).
* Baro altitude: ``BARO.Alt`` (m above the arming point) plus the home altitude from GPS
  (median of GPS minus baro altitude), only so that the geomagnetic model sees a
  plausible altitude.
* Angle of attack: ``AOA.AOA``/``AOA.SSA`` are ArduPlane's *estimates* from its own
  attitude and wind solution, not vanes: kept out of the record unless
  ``use_aoa=True`` (they would make the estimator depend on the autopilot it is
  compared with).
* Position, date: ``GPS`` (``Status`` >= 3; ``Lat/Lng`` deg; date from ``GWk``/``GMS`` or,
  in 3.x logs, ``Week``/``TimeMS`` where ``TimeMS`` is GPS time of week and the boot
  time is the ``T`` field).
* Reference: ``ATT.Roll/Pitch/Yaw`` deg (``Yaw`` true heading).
* Motor interference signal: ``BAT.Curr`` / ``CURR.Curr`` (A; 3.x logs: cA), else
  ``CTUN.ThO``/``ThrOut`` (throttle; ArduPlane logs it in percent, ArduCopter 0-1: read as
  percent when any value exceeds 1 in magnitude).

Time: ``TimeUS`` (4.x, 3.8: microseconds since boot) or ``TimeMS`` (3.x: milliseconds
since boot), read from the fields, never from pymavlink's GPS-derived clock. Units
metadata (``FMTU``, 4.x) are checked where the log carries them. A file cut in the
middle of a message ends at the last complete one (pymavlink's own behaviour).

**MAVLink telemetry logs** (``mavutil.mavlink_connection``): ``SCALED_IMU`` (else
``RAW_IMU``, ArduPilot's scaling: mrad/s, milli-g, mGauss), ``SCALED_PRESSURE``
(``press_abs`` hPa -> ISA pressure altitude), ``VFR_HUD.airspeed``, ``GPS_RAW_INT``,
``ATTITUDE``, ``SYS_STATUS.current_battery`` (cA; else ``VFR_HUD.throttle``, percent). Messages with a boot time
(``time_boot_ms``) use it; the others (``VFR_HUD``) are placed by the tlog's own
receive time, shifted onto the boot clock (median offset over the messages with both).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from sahrs.errors import InputError

__all__ = ["DATAFLASH_MAGIC", "read_dataflash", "read_tlog", "looks_like_tlog"]

DATAFLASH_MAGIC = b"\xa3\x95\x80"
_DEG = np.pi / 180.0

#: Expected FMTU units of the fields read (a log that says otherwise is refused).
_UNITS = {
    ("IMU", "GyrX"): "rad/s", ("IMU", "AccX"): "m/s/s", ("MAG", "MagX"): "mGauss", ("ARSP", "Airspeed"): "m/s",
    ("BARO", "Alt"): "m", ("ATT", "Roll"): "deg", ("ATT", "Yaw"): "degheading", ("BAT", "Curr"): "A",
    ("GPS", "Lat"): "deglatitude",
}  # fmt: skip


class _DataFlash:
    """The messages of one DataFlash log as column arrays (pymavlink's index and decoding)."""

    def __init__(self, path):
        import contextlib
        import io

        from pymavlink import DFReader

        self.path = path
        try:
            with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
                self.reader = DFReader.DFReader_binary(str(path), zero_time_base=True)
        except Exception as exc:  # pymavlink raises many kinds on a corrupt file
            raise InputError(f"{path}: not a readable DataFlash log ({type(exc).__name__}: {exc})") from None
        self._cache = {}

    def count(self, name) -> int:
        r = self.reader
        i = r.name_to_id.get(name)
        return 0 if i is None else int(r.counts[i])

    def fmt(self, name):
        return self.reader.formats[self.reader.name_to_id[name]]

    def load(self, names) -> None:
        """Decode every message of the types ``names`` in one pass over pymavlink's index."""
        import contextlib
        import io

        r = self.reader
        wanted = [n for n in names if n not in self._cache and self.count(n)]
        for n in names:
            if not self.count(n):
                self._cache[n] = {}
        if not wanted:
            return
        for name in wanted:
            fmt = self.fmt(name)
            for col in fmt.columns:
                unit = _UNITS.get((name, col))
                if unit and getattr(fmt, "units", None):
                    got = fmt.get_unit(col)
                    if got and got != unit:
                        raise InputError(f"{self.path}: {name}.{col} is in {got!r}, expected {unit!r}")
        rows = {n: [] for n in wanted}
        r._rewind()
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            while True:
                m = r.recv_match(type=wanted, strict=True)
                if m is None:
                    break
                rows[m.fmt.name].append(m._elements)
        for name in wanted:
            fmt = self.fmt(name)
            out = {}
            for j, col in enumerate(fmt.columns):
                values = [row[j] for row in rows[name]]
                if isinstance(values[0], (bytes, str)) or fmt.format[j] == "a":
                    continue  # text and arrays: not needed
                v = np.asarray(values, dtype=float)
                mult = fmt.msg_mults[j]
                out[col] = v * mult if mult is not None else v
            self._cache[name] = out

    def columns(self, name) -> dict:
        """``{field: ndarray}`` of every message ``name`` (multipliers applied)."""
        self.load([name])
        return self._cache[name]

    def instance0(self, name) -> dict:
        c = self.columns(name)
        if "I" in c and c["I"].size:
            keep = c["I"] == np.min(c["I"])
            c = {k: v[keep] for k, v in c.items()}
        return c

    def time_s(self, c, name):
        from sahrs.io.logs import _check_time

        if "TimeUS" in c:
            t = c["TimeUS"] * 1e-6
        elif "TimeMS" in c:
            t = c["TimeMS"] * 1e-3
        else:
            raise InputError(f"{self.path}: {name} has neither TimeUS nor TimeMS")
        return _check_time(t, f"{self.path}: {name}")


def read_dataflash(path, *, frame_rate_hz: float = 30.0, date=None, use_aoa: bool = False):
    """Read an ArduPilot DataFlash ``.bin`` into a :class:`sahrs.data.FlightRecord`.

    Raises
    ------
    sahrs.errors.InputError
        Not a DataFlash log, or without IMU, GPS fix or date (named in the message).
    """
    from sahrs.io.logs import Samples, _require_file, build_record

    path = Path(path)
    _require_file(path, "DataFlash log")
    log = _DataFlash(path)
    log.load(["IMU", "MAG", "GPS", "ARSP", "CTUN", "NTUN", "BARO", "AOA", "ATT", "BAT", "CURR"])
    if log.count("IMU") < 2:
        present = sorted(n for n in log.reader.name_to_id if log.count(n))
        raise InputError(
            f"{path}: DataFlash log has no IMU messages (LOG_BITMASK without IMU); it has {', '.join(present[:12])}"
            + (" ..." if len(present) > 12 else "")
        )
    imu = log.instance0("IMU")
    t_imu = log.time_s(imu, "IMU")
    gyro = np.column_stack([imu["GyrX"], imu["GyrY"], imu["GyrZ"]])
    acc = np.column_stack([imu["AccX"], imu["AccY"], imu["AccZ"]])
    meta = {"reference": "ArduPilot ATT Roll/Pitch/Yaw (AHRS/EKF), Yaw true heading", "imu": "IMU"}

    mag, meta["magnetometer"] = _df_mag(log)
    position, gps_alt, date = _df_gps(log, date)
    tas, meta["airspeed"] = _df_airspeed(log)
    baro, meta["baro"] = _df_baro(log, gps_alt)
    (alpha, beta), meta["alpha_beta"] = _df_alpha_beta(log, use_aoa)
    attitude = None
    if log.count("ATT"):
        c = log.columns("ATT")
        attitude = (log.time_s(c, "ATT"), c["Roll"] * _DEG, c["Pitch"] * _DEG, c["Yaw"] * _DEG)
    motor = _df_motor(log)
    params = getattr(log.reader, "params", {}) or {}
    if "COMPASS_DEC" in params:
        meta["compass_dec_deg"] = float(params["COMPASS_DEC"]) / _DEG
    return build_record(
        str(path), "dataflash", (t_imu, gyro, acc, None),
        Samples(mag=mag, tas=tas, baro=baro, alpha=alpha, beta=beta, position=position, attitude=attitude, motor=motor),
        date=date, meta=meta, frame_rate_hz=frame_rate_hz,
    )  # fmt: skip


def _df_mag(log):
    """(t_s, field_b_nT) of MAG instance 0 (offsets applied by the autopilot), and its note."""
    from sahrs.io.logs import NT_PER_MILLIGAUSS

    if not log.count("MAG"):
        return None, "none"
    c = log.instance0("MAG")
    return (log.time_s(c, "MAG"), np.column_stack([c["MagX"], c["MagY"], c["MagZ"]]) * NT_PER_MILLIGAUSS), \
        "MAG (offsets applied)"


def _df_gps(log, date):
    """Position (t_s, lat, lon; NaN without a 3-D fix), the fixes' (t_s, altitude), and
    ``date``, or where it is None the date of the first fix with a GPS week (None without)."""
    from sahrs.io.logs import gps_date

    gps = log.instance0("GPS") if log.count("GPS") else {}
    if not gps:
        return None, None, date
    fix = gps["Status"] >= 3
    lat = np.where(fix, gps["Lat"], np.nan) * _DEG
    lon = np.where(fix, gps["Lng"], np.nan) * _DEG
    if "TimeUS" in gps:
        t_gps = gps["TimeUS"] * 1e-6
    elif "T" in gps:  # 3.x: TimeMS is GPS time of week; T is the boot time
        t_gps = gps["T"] * 1e-3
    else:
        t_gps = np.full(lat.size, np.nan)
    if date is None:
        week, ms = ("GWk", "GMS") if "GWk" in gps else ("Week", "TimeMS")
        good = fix & (gps[week] > 0)
        if np.any(good):
            i = int(np.flatnonzero(good)[0])
            date = gps_date(gps[week][i], gps[ms][i])
    return (t_gps, lat, lon), (t_gps[fix], gps["Alt"][fix]), date


def _df_airspeed(log):
    """(t_s, airspeed m/s) from the first of ARSP, CTUN, NTUN that logs it, and its note."""
    for name, col in (("ARSP", "Airspeed"), ("CTUN", "As"), ("NTUN", "Arspd")):
        c = log.instance0(name) if log.count(name) else {}
        if col in c:
            return (log.time_s(c, name), c[col]), f"{name}.{col} (EAS), used as TAS"
    return None, "none"


def _df_baro(log, gps_alt):
    """(t_s, altitude m) of BARO, raised by the home altitude from GPS where known, and its note."""
    if not log.count("BARO"):
        return None, "none"
    c = log.instance0("BARO")
    t_b = log.time_s(c, "BARO")
    alt = c["Alt"].copy()
    home = 0.0
    if gps_alt is not None and gps_alt[0].size and np.all(np.isfinite(gps_alt[0])):
        home = float(np.median(gps_alt[1] - np.interp(gps_alt[0], t_b, alt)))
    return (t_b, alt + home), f"BARO.Alt + home altitude {home:.1f} m from GPS"


def _df_alpha_beta(log, use_aoa):
    """((t_s, alpha), (t_s, beta)) in rad from AOA when ``use_aoa``, else (None, None); and the note."""
    if not log.count("AOA"):
        return (None, None), "not recorded"
    if not use_aoa:
        return (None, None), "AOA/SSA logged but not used: ArduPlane's estimates from its own AHRS, not vanes"
    c = log.columns("AOA")
    t_a = log.time_s(c, "AOA")
    return ((t_a, c["AOA"] * _DEG), (t_a, c["SSA"] * _DEG)), \
        "AOA/SSA: ArduPlane's estimates from its own AHRS (not vanes)"


def _df_motor(log):
    """(t_s, values, label) of the first logged non-zero motor-current or throttle signal, or None."""
    for name, col, scale, label in (
        ("BAT", "Curr", 1.0, "BAT.Curr (A)"), ("CURR", "Curr", 0.01, "CURR.Curr (A)"),
        ("CTUN", "ThO", 1.0, "CTUN.ThO (throttle)"), ("CTUN", "ThrOut", 1.0, "CTUN.ThrOut (throttle)"),
    ):  # fmt: skip
        c = log.instance0(name) if log.count(name) else {}
        if col in c and np.any(c[col] != 0):
            values = np.asarray(c[col], dtype=float) * scale
            return (log.time_s(c, name), throttle_fraction(values) if name == "CTUN" else values, label)
    return None


def throttle_fraction(values):
    """A throttle as a fraction (1 full): percent when any value exceeds 1 in magnitude."""
    values = np.asarray(values, dtype=float)
    return values * 0.01 if np.nanmax(np.abs(values), initial=0.0) > 1.0 else values


# --------------------------------------------------------------------------- tlog


def looks_like_tlog(head: bytes) -> bool:
    """True if ``head`` starts as a MAVLink telemetry log: an 8-byte big-endian time stamp
    (microseconds since 1970, between 2000 and 2100) followed by a MAVLink 1 or 2 start byte."""
    if len(head) < 9 or head[8] not in (0xFE, 0xFD):
        return False
    t_us = int.from_bytes(head[:8], "big")
    return 946_684_800_000_000 <= t_us <= 4_102_444_800_000_000


_TLOG_TYPES = ("SCALED_IMU", "RAW_IMU", "SCALED_PRESSURE", "VFR_HUD", "GPS_RAW_INT", "ATTITUDE", "SYS_STATUS")


def read_tlog(path, *, frame_rate_hz: float = 30.0, date=None):
    """Read a MAVLink ``.tlog`` into a :class:`sahrs.data.FlightRecord` (module docstring)."""
    import contextlib
    import datetime as dt
    import io

    from pymavlink import mavutil

    from sahrs.io.logs import NT_PER_MILLIGAUSS, Samples, _require_file, build_record, pressure_altitude_m

    path = Path(path)
    _require_file(path, "MAVLink telemetry log")
    rows: dict = {k: [] for k in _TLOG_TYPES}
    try:
        with contextlib.redirect_stdout(io.StringIO()), contextlib.redirect_stderr(io.StringIO()):
            conn = mavutil.mavlink_connection(str(path), notimestamps=False)
            while True:
                m = conn.recv_match(type=list(_TLOG_TYPES))
                if m is None:
                    break
                rows[m.get_type()].append(m)
    except Exception as exc:
        raise InputError(f"{path}: not a readable MAVLink telemetry log ({type(exc).__name__}: {exc})") from None

    def arr(msgs, field):
        return np.array([getattr(m, field) for m in msgs], dtype=float)

    # boot clock from the receive time stamps: offset = median(receive - boot)
    offsets = [m._timestamp - m.time_boot_ms * 1e-3 for k in ("SCALED_IMU", "ATTITUDE", "SCALED_PRESSURE")
               for m in rows[k]]  # fmt: skip
    offset = float(np.median(offsets)) if offsets else None

    imu_msgs, imu_src = (rows["SCALED_IMU"], "SCALED_IMU") if rows["SCALED_IMU"] else (rows["RAW_IMU"], "RAW_IMU")
    if len(imu_msgs) < 2:
        raise InputError(f"{path}: telemetry log has no SCALED_IMU or RAW_IMU messages (no IMU)")
    if imu_src == "SCALED_IMU":
        t_imu = arr(imu_msgs, "time_boot_ms") * 1e-3
    else:
        t_imu = arr(imu_msgs, "time_usec") * 1e-6
        if offset is not None and np.median(t_imu) > 1e9:  # unix time: onto the boot clock
            t_imu = t_imu - offset
    gyro = np.column_stack([arr(imu_msgs, f"{a}gyro") for a in "xyz"]) * 1e-3
    n_b = -np.column_stack([arr(imu_msgs, f"{a}acc") for a in "xyz"]) * 1e-3  # milli-g of specific force
    mag_b = np.column_stack([arr(imu_msgs, f"{a}mag") for a in "xyz"]) * NT_PER_MILLIGAUSS
    mag = (t_imu, mag_b) if np.any(mag_b != 0) else None

    def recv_time(msgs):
        t = np.array([m._timestamp for m in msgs], dtype=float)
        return t - (offset if offset is not None else t[0] if t.size else 0.0)

    baro = None
    if rows["SCALED_PRESSURE"]:
        msgs = rows["SCALED_PRESSURE"]
        baro = (arr(msgs, "time_boot_ms") * 1e-3, pressure_altitude_m(arr(msgs, "press_abs") * 100.0))
    tas = (recv_time(rows["VFR_HUD"]), arr(rows["VFR_HUD"], "airspeed")) if rows["VFR_HUD"] else None
    position = None
    if rows["GPS_RAW_INT"]:
        msgs = rows["GPS_RAW_INT"]
        fix = arr(msgs, "fix_type") >= 3
        position = (recv_time(msgs), np.where(fix, arr(msgs, "lat") * 1e-7 * _DEG, np.nan),
                    np.where(fix, arr(msgs, "lon") * 1e-7 * _DEG, np.nan))  # fmt: skip
        if date is None and np.any(fix):
            t_unix = msgs[int(np.flatnonzero(fix)[0])]._timestamp
            date = dt.datetime.fromtimestamp(t_unix, dt.timezone.utc).date()
    attitude = None
    if rows["ATTITUDE"]:
        msgs = rows["ATTITUDE"]
        attitude = (arr(msgs, "time_boot_ms") * 1e-3, arr(msgs, "roll"), arr(msgs, "pitch"), arr(msgs, "yaw"))
    motor = None
    if rows["SYS_STATUS"]:
        cur = arr(rows["SYS_STATUS"], "current_battery")
        if np.any(cur > 0):
            motor = (recv_time(rows["SYS_STATUS"])[cur >= 0], cur[cur >= 0] * 0.01, "SYS_STATUS.current_battery (A)")
    if motor is None and rows["VFR_HUD"]:
        thr = arr(rows["VFR_HUD"], "throttle")  # percent
        if np.any(thr != 0):
            motor = (recv_time(rows["VFR_HUD"]), thr * 0.01, "VFR_HUD.throttle (throttle)")
    meta = {
        "reference": "MAVLink ATTITUDE (the autopilot's estimate), yaw true heading",
        "imu": f"{imu_src} (mrad/s, milli-g, mGauss)",
        "magnetometer": imu_src if mag is not None else "none",
        "airspeed": "VFR_HUD.airspeed, used as TAS" if tas is not None else "none",
        "baro": "SCALED_PRESSURE.press_abs (ISA pressure altitude)" if baro is not None else "none",
        "alpha_beta": "not recorded",
    }
    return build_record(
        str(path), "tlog", (t_imu, gyro, None, n_b),
        Samples(mag=mag, tas=tas, baro=baro, position=position, attitude=attitude, motor=motor),
        date=date, meta=meta, frame_rate_hz=frame_rate_hz,
    )  # fmt: skip
