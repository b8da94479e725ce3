"""The flight record: the CSV file every part of sahrs reads (``docs/flight-record.md``).

One header row, one row per sample instant (normally the 30 Hz frame), column order
free, unknown columns ignored. Units are in the column names; the file holds degrees,
the :class:`sahrs.data.FlightRecord` returned by :func:`read_record` holds radians and SI.
An empty cell (or ``nan``) in a sensor column means "no new sample of that sensor at
this instant".

Reading validates: missing required column, non-numeric cell, NaN time or gyro,
time not strictly increasing and values outside physical ranges each give one
:class:`sahrs.errors.InputError` naming the file, the line and the column.

The column table :data:`COLUMNS` is the single source of truth for names, units,
ranges and readers; ``docs/flight-record.md`` lists the same.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from sahrs.data import FlightRecord, InsData, SensorData, TruthData, hold_last
from sahrs.errors import InputError
from sahrs.validation import (
    ALT_MAX_M,
    ALT_MIN_M,
    ALT_RATE_MAX_M_S,
    ANGLE_MAX_DEG,
    GYRO_MAX_DEG_S,
    MAG_MAX_NT,
    MAX_TIME_STEP_S,
    N_MAX_G,
    TAS_MAX_M_S,
)
from sahrs.igrf import VALID_SPAN
from sahrs.io import plausibility
from sahrs.io.table import Table, read_table, write_table

__all__ = ["read_record", "write_record", "COLUMNS", "Column", "REQUIRED", "record_columns", "motor_column"]

_DEG = np.pi / 180.0
MOTOR_CURRENT_MAX_A = 1000.0
"""Largest motor current a record may hold (A): above a small aircraft's battery current."""
MOTOR_COLUMNS = {"motor_current_a": "A", "throttle": "throttle"}
"""The motor-signal columns and the unit of their ``meta["motor"]`` label (the first present is read)."""


@dataclass(frozen=True)
class Column:
    """One flight-record column: name, unit, allowed range (file units), decimals written."""

    name: str
    unit: str
    meaning: str
    group: str  # "required", "sensor", "position", "ins", "truth"
    lo: float = -np.inf
    hi: float = np.inf
    decimals: int = 6


def _triple(prefix, suffix, unit, meaning, group, lo, hi, decimals):
    return tuple(
        Column(f"{prefix}{axis}{suffix}", unit, f"{meaning}, body {axis}", group, lo, hi, decimals)
        for axis in "xyz"
    )



COLUMNS: tuple[Column, ...] = (
    Column("time_s", "s", "sample time, strictly increasing", "required", decimals=6),
    *_triple("gyro_", "_deg_s", "deg/s", "body rate (p, q, r) from the flight-control gyros (voted)",
             "required", -GYRO_MAX_DEG_S, GYRO_MAX_DEG_S, 6),
    *(
        Column(f"gyro{k}_{axis}_deg_s", "deg/s", f"redundant gyro channel {k}, body {axis}", "sensor",
               -GYRO_MAX_DEG_S, GYRO_MAX_DEG_S, 6)
        for k in (1, 2, 3)
        for axis in "xyz"
    ),
    *_triple("mag_", "_nT", "nT", "raw magnetic-detector reading (before calibration)", "sensor",
             -MAG_MAX_NT, MAG_MAX_NT, 2),
    Column("tas_m_s", "m/s", "true airspeed", "sensor", 0.0, TAS_MAX_M_S, 4),
    Column("alpha_deg", "deg", "angle of attack (air-relative)", "sensor", -ANGLE_MAX_DEG, ANGLE_MAX_DEG, 5),
    Column("beta_deg", "deg", "angle of sideslip (air-relative)", "sensor", -ANGLE_MAX_DEG, ANGLE_MAX_DEG, 5),
    Column("baro_alt_m", "m", "barometric altitude", "sensor", ALT_MIN_M, ALT_MAX_M, 3),
    Column("baro_alt_rate_m_s", "m/s", "barometric altitude rate, positive up (optional)", "sensor",
           -ALT_RATE_MAX_M_S, ALT_RATE_MAX_M_S, 4),
    Column("motor_current_a", "A", "motor (battery) current, for the magnetometer's interference model (optional)",
           "sensor", -MOTOR_CURRENT_MAX_A, MOTOR_CURRENT_MAX_A, 3),
    Column("throttle", "1", "throttle, 1 full (negative: reverse), the interference model's signal when no current "
           "is logged (optional)", "sensor", -1.0, 1.0, 4),
    Column("nx", "g", "load factor -(specific force)/g0, body x", "sensor", -N_MAX_G, N_MAX_G, 6),
    Column("ny", "g", "load factor, body y", "sensor", -N_MAX_G, N_MAX_G, 6),
    Column("nz", "g", "load factor, body z (level flight: +1)", "sensor", -N_MAX_G, N_MAX_G, 6),
    Column("lat_deg", "deg", "geodetic latitude for the geomagnetic model (not from the INS)",
           "position", -90.0, 90.0, 7),
    Column("lon_deg", "deg", "longitude for the geomagnetic model (not from the INS)", "position",
           -360.0, 360.0, 7),
    Column("decimal_year", "year", "date for the geomagnetic model (else the date argument)",
           "position", VALID_SPAN[0], VALID_SPAN[1], 6),
    Column("ins_roll_deg", "deg", "INS roll (calibration and monitoring only)", "ins", -180.0, 180.0, 5),
    Column("ins_pitch_deg", "deg", "INS pitch", "ins", -90.0, 90.0, 5),
    Column("ins_heading_deg", "deg", "INS true heading", "ins", -360.0, 360.0, 5),
    Column("ins_valid", "1/0", "INS attitude valid flag (1 valid, 0 not)", "ins", decimals=0),
    Column("true_roll_deg", "deg", "true roll (simulation; evaluation only)", "truth", -180.0, 180.0, 6),
    Column("true_pitch_deg", "deg", "true pitch", "truth", -90.0, 90.0, 6),
    Column("true_heading_deg", "deg", "true heading (true north)", "truth", -360.0, 360.0, 6),
    Column("segment", "text", "'calm' or 'hard' (maneuvering class of the instant)", "truth"),
    Column("fault", "text", "injected faults active at the instant, '+'-joined labels (simulation; empty: none)",
           "truth"),
    *_triple("true_field_", "_nT", "nT", "true local field (IGRF + crustal anomaly)", "truth",
             -MAG_MAX_NT, MAG_MAX_NT, 2),
    *_triple("true_gyro_bias_", "_deg_s", "deg/s", "true gyro bias (turn-on bias + drift)", "truth",
             -GYRO_MAX_DEG_S, GYRO_MAX_DEG_S, 6),
)
_BY_NAME = {c.name: c for c in COLUMNS}
GYRO = ("gyro_x_deg_s", "gyro_y_deg_s", "gyro_z_deg_s")
GYRO_CHANNELS = tuple(f"gyro{k}_{a}_deg_s" for k in (1, 2, 3) for a in "xyz")
REQUIRED = ("time_s",) + GYRO
"""Required columns (the gyro columns may be replaced by all nine redundant channels)."""


_TEXT_COLUMNS = ("segment", "fault")
_LOAD = ("nx", "ny", "nz")


def record_columns() -> tuple[Column, ...]:
    """All known columns (for documentation and tools)."""
    return COLUMNS


# --------------------------------------------------------------------------- reading


def _decimal_year_from_date(date) -> float:
    from sahrs.igrf import decimal_year_from_date

    try:
        year = float(decimal_year_from_date(date))
    except InputError:
        raise
    except (ValueError, TypeError):
        raise InputError("expected YYYY-MM-DD") from None
    if not VALID_SPAN[0] <= year <= VALID_SPAN[1]:
        raise InputError(f"outside the span of the geomagnetic model, {VALID_SPAN[0]:g}-{VALID_SPAN[1]:g}")
    return year


def _first_bad(mask: np.ndarray) -> int:
    return int(np.argmax(mask))


def _check_range(table: Table, label: str, name: str, values: np.ndarray, lo: float, hi: float):
    with np.errstate(invalid="ignore"):
        bad = (values < lo) | (values > hi) | np.isinf(values)
    if bad.any():
        i = _first_bad(bad)
        unit = _BY_NAME[name].unit if name in _BY_NAME else ""
        raise InputError(
            f"{label}: {table.where(i, name)}: value {values[i]:g} {unit} outside the physical "
            f"range [{lo:g}, {hi:g}]"
        )


def _vector(table: Table, names, label, scale: float = 1.0) -> np.ndarray | None:
    """The columns ``names`` as one (N, k) array times ``scale``, taken out of ``table``
    (their memory goes as the array is made); None when none of them is present."""
    present = [n for n in names if n in table]
    if not present:
        return None
    if len(present) != len(names):
        missing = [n for n in names if n not in table]
        raise InputError(
            f"{label}: column {missing[0]!r} missing while {present[0]!r} is present "
            f"(the columns {', '.join(names)} go together)"
        )
    out = np.column_stack([table.pop(n) for n in names])
    if scale != 1.0:
        out *= scale
    return out


def read_record(path, date=None, *, truth: bool = True) -> FlightRecord:
    """Read and validate a flight record CSV.

    Parameters
    ----------
    path : str or Path
    date : datetime.date, str 'YYYY-MM-DD' or None
        Date of the flight for the geomagnetic model when the file has no
        ``decimal_year`` column. Given together with that column, both must agree to
        within a day.
    truth : bool
        False: the simulation truth (the ``true_*``, ``segment`` and ``fault`` columns) is
        checked as when read and left out (``truth`` None, no ``meta["fault"]``), its
        memory freed before the sensors are checked (``sahrs run`` never uses it).

    Returns
    -------
    FlightRecord
        ``sensors`` in SI units and radians (absent optional sensor columns are
        all-NaN; position and date hold their last value across empty cells);
        ``ins`` when the ``ins_*`` columns are present; ``truth`` when the ``true_*``
        attitude columns are present; ``meta`` with ``source``, ``date_source`` and
        ``unknown_columns``.

    Raises
    ------
    sahrs.errors.InputError
        Naming file, line and column: missing required column, non-numeric cell,
        NaN time or gyro, time not strictly increasing, value outside its physical
        range, incomplete vector (``mag_x_nT`` without ``mag_y_nT``), no date, no rows.
    """
    path = Path(path)
    label = "flight record"
    known = set(_BY_NAME)
    table = read_table(path, name=label, columns=known, strings=_TEXT_COLUMNS)
    label = f"{label} {path}"
    have_channels = _check_required(table, label)
    n = table.n_rows
    t = _checked_time(table, label)
    nan1 = np.full(n, np.nan)
    # The load factor may be partial (the paper uses only nz): missing axes are NaN.
    load = None
    if any(a in table for a in _LOAD):
        load = np.column_stack([table.pop(a) if a in table else nan1 for a in _LOAD])
    _check_values(table, label, load)
    gyro_b, channels = _gyro(table, label, have_channels)
    mag = _vector(table, ("mag_x_nT", "mag_y_nT", "mag_z_nT"), label)
    if mag is not None:
        plausibility.check_mag_unit(label, mag)
    years, date_source = _years(table, label, date, n)

    def col(name, scale=1.0):  # the table's column itself, scaled in place (the table is not used after)
        if name not in table:
            return nan1.copy()
        values = table.pop(name)
        if scale != 1.0:
            values *= scale
        return values

    sensors = SensorData(
        time_s=table.pop("time_s"),
        gyro_b=gyro_b,
        mag_b_nT=mag if mag is not None else np.full((n, 3), np.nan),
        tas_m_s=col("tas_m_s"),
        alpha=col("alpha_deg", _DEG),
        beta=col("beta_deg", _DEG),
        baro_alt_m=col("baro_alt_m"),
        baro_alt_rate_m_s=col("baro_alt_rate_m_s"),
        load_factor_b=load if load is not None else np.full((n, 3), np.nan),
        lat=hold_last(col("lat_deg", _DEG)),
        lon=hold_last(col("lon_deg", _DEG)),
        decimal_year=years,
        gyro_channels_b=channels,
    )
    ins = _ins_columns(table, label, t, gyro_b)
    if not truth:
        table.pop("fault", None)
    truth = _truth_columns(table, label, keep=truth)
    del nan1
    plausibility.check_record(label, sensors, ins)
    meta = {
        "source": str(path),
        "date_source": date_source,
        "unknown_columns": [c for c in table.header if c not in known],
    }
    for name, unit in MOTOR_COLUMNS.items():  # the magnetometer interference model's signal
        if name in table and np.isfinite(table[name]).any():
            meta["motor"] = {"label": f"{name} ({unit})", "values": hold_last(table[name]), "column": name}
            break
    if "fault" in table:  # injected-fault labels (simulation bench), for timelines
        meta["fault"] = np.array(["" if v is None else str(v) for v in table["fault"]], dtype=object)
    return FlightRecord(sensors=sensors, ins=ins, truth=truth, meta=meta)


def _check_required(table: Table, label: str) -> bool:
    """Time and the gyros present (voted, or the nine channels: True), rows present."""
    if "time_s" not in table:
        raise InputError(f"{label}: missing required column 'time_s'")
    have_channels = all(n in table for n in GYRO_CHANNELS)
    if not all(n in table for n in GYRO) and not have_channels:
        missing = [n for n in GYRO if n not in table]
        raise InputError(
            f"{label}: missing required column{'s' if len(missing) > 1 else ''} "
            + ", ".join(repr(m) for m in missing)
            + " (or the nine redundant channels gyro1_x_deg_s ... gyro3_z_deg_s)"
        )
    if table.n_rows == 0:
        raise InputError(f"{label}: no data rows after the header")
    return have_channels


def _checked_time(table: Table, label: str) -> np.ndarray:
    """The time column: finite, strictly increasing, without a clock jump."""
    t = table["time_s"]
    if not np.isfinite(t).all():
        i = _first_bad(~np.isfinite(t))
        raise InputError(f"{label}: {table.where(i, 'time_s')}: time is empty or not finite")
    if len(t) > 1:
        dt = np.diff(t)
        if not (dt > 0).all():
            i = _first_bad(~(dt > 0)) + 1
            raise InputError(
                f"{label}: {table.where(i, 'time_s')}: time not strictly increasing "
                f"({t[i]:.6f} s after {t[i - 1]:.6f} s)"
            )
        if float(np.median(dt)) <= 1.0 and (dt > MAX_TIME_STEP_S).any():
            i = _first_bad(dt > MAX_TIME_STEP_S) + 1
            raise InputError(
                f"{label}: {table.where(i, 'time_s')}: the time jumps by {dt[i - 1]:.6g} s ({t[i - 1]:.6f} s to "
                f"{t[i]:.6f} s), more than {MAX_TIME_STEP_S:g} s (a clock jump): split the record there"
            )
    return t


def _check_values(table: Table, label: str, load: np.ndarray | None) -> None:
    """The load factor's unit, every known numeric column's range, the INS flag's values.

    ``load`` is the load factor (N, 3) taken out of the table (NaN for an absent axis), or None.
    """
    # The load factor's unit from its median (a record in m/s^2 exceeds +-15 "g" only here and there).
    if load is not None:
        plausibility.check_load_factor(label, load)
    # Range checks on every known numeric column (NaN = no sample, allowed here).
    for col in COLUMNS:
        if col.name in _LOAD and load is not None:
            _check_range(table, label, col.name, load[:, _LOAD.index(col.name)], col.lo, col.hi)
        elif col.name in table and col.name not in _TEXT_COLUMNS:
            _check_range(table, label, col.name, table[col.name], col.lo, col.hi)
    if "ins_valid" in table:
        v = table["ins_valid"]
        bad = np.isfinite(v) & (v != 0) & (v != 1)
        if bad.any():
            i = _first_bad(bad)
            raise InputError(f"{label}: {table.where(i, 'ins_valid')}: must be 1 or 0, got {v[i]:g}")


def _gyro(table: Table, label: str, have_channels: bool):
    """(gyro rate (N, 3) rad/s, channels (N, 3, 3) rad/s or None), taken out of the
    table: the voted columns, or the mid-value of the three channels (in deg/s, then
    converted)."""
    channels = None
    if have_channels:
        channels = np.stack(
            [np.column_stack([table.pop(f"gyro{k}_{a}_deg_s") for a in "xyz"]) for k in (1, 2, 3)], axis=1
        )  # (N, 3 channels, 3 axes)
    if all(g in table for g in GYRO):
        gyro = np.column_stack([table.pop(g) for g in GYRO])
        bad = ~np.isfinite(gyro)
        if bad.any():
            i, a = np.argwhere(bad)[0]
            raise InputError(f"{label}: {table.where(int(i), GYRO[a])}: gyro rate is empty or NaN")
    else:
        usable = np.isfinite(channels).any(axis=1)  # (N, 3)
        if not usable.all():
            i, a = np.argwhere(~usable)[0]
            axis = "xyz"[a]
            raise InputError(
                f"{label}: {table.where(int(i), 'gyro1_' + axis + '_deg_s')}: all three gyro "
                f"channels of axis {axis} are empty"
            )
        with np.errstate(invalid="ignore"):
            gyro = np.nanmedian(channels, axis=1)
    gyro *= _DEG
    if channels is not None:
        channels *= _DEG
    return gyro, channels


def _years(table: Table, label: str, date, n: int):
    """(decimal year (N,), where it came from: ``"column"`` or ``"argument"``)."""
    date_year = None
    if date is not None:
        try:
            date_year = _decimal_year_from_date(date)
        except InputError as exc:
            raise InputError(f"date {date!r}: {exc}") from None
    if "decimal_year" not in table:
        if date_year is None:
            raise InputError(
                f"{label}: no date: the file has no 'decimal_year' column; give the flight date "
                "(--date YYYY-MM-DD)"
            )
        return np.full(n, date_year), "argument"
    years = hold_last(table["decimal_year"])
    if not np.isfinite(years).any():
        if date_year is None:
            raise InputError(f"{label}: column 'decimal_year' is empty and no date was given")
        return np.full(n, date_year), "argument"
    if np.isnan(years[0]):
        years[: np.argmax(np.isfinite(years))] = years[np.isfinite(years)][0]
    if date_year is not None and np.nanmax(np.abs(years - date_year)) > 1.0 / 365.25:
        raise InputError(
            f"{label}: the date given ({date}) disagrees with the file's decimal_year "
            f"({years[0]:.4f})"
        )
    return years, "column"


def _ins_columns(table: Table, label: str, t, gyro_b) -> InsData | None:
    """The INS attitude when its columns are present (valid: flag 1 and finite), taken
    out of the table."""
    ins_att = _vector(table, ("ins_roll_deg", "ins_pitch_deg", "ins_heading_deg"), label)
    if ins_att is None:
        if "ins_valid" in table:
            raise InputError(f"{label}: column 'ins_valid' without 'ins_roll_deg', 'ins_pitch_deg', 'ins_heading_deg'")
        return None
    valid_col = table.pop("ins_valid") if "ins_valid" in table else np.ones(table.n_rows)
    valid = (valid_col == 1) & np.isfinite(ins_att).all(axis=1)
    del valid_col
    att = ins_att
    att *= _DEG
    ins = InsData(roll=att[:, 0], pitch=att[:, 1], heading=att[:, 2], valid=valid)
    plausibility.check_gyro_unit(label, t, gyro_b, ins)
    return ins


def _truth_columns(table: Table, label: str, keep: bool = True) -> TruthData | None:
    """The simulation truth when the ``true_*`` attitude columns are present, taken out
    of the table; with ``keep`` False the columns are checked the same way and dropped
    (None)."""
    groups = (("true_roll_deg", "true_pitch_deg", "true_heading_deg"),
              ("true_field_x_nT", "true_field_y_nT", "true_field_z_nT"),
              ("true_gyro_bias_x_deg_s", "true_gyro_bias_y_deg_s", "true_gyro_bias_z_deg_s"))
    if keep:
        true_att, field, bias = (_vector(table, names, label, scale)
                                 for names, scale in zip(groups, (_DEG, 1.0, _DEG)))
    else:  # each made (the same checks) and dropped at once
        true_att, field, bias = (True if _vector(table, names, label) is not None else None for names in groups)
    if true_att is None:
        if field is not None or bias is not None or "segment" in table:
            raise InputError(
                f"{label}: truth columns present without 'true_roll_deg', 'true_pitch_deg', 'true_heading_deg'"
            )
        return None
    if not keep:
        table.pop("segment", None)
        return None
    return TruthData(
        roll=true_att[:, 0],
        pitch=true_att[:, 1],
        heading=true_att[:, 2],
        segment=table.get("segment"),
        field_b_nT=field,
        gyro_bias_b=bias,
    )


# --------------------------------------------------------------------------- writing


def motor_column(label: str) -> str:
    """The flight-record column of a motor signal from its label: ``motor_current_a`` for a
    current (label ending in ``(A)``), else ``throttle``."""
    return "motor_current_a" if label.rstrip().endswith("(A)") else "throttle"


def _deg(x):
    return np.asarray(x, dtype=float) / _DEG


def _heading_deg(x):
    return np.mod(_deg(x), 360.0)


def write_record(path, record: FlightRecord) -> None:
    """Write a :class:`FlightRecord` as a flight-record CSV (atomically).

    Sensor columns that are entirely NaN (a sensor the record does not have) are left
    out; ``decimal_year`` is always written so that the file is self-contained.
    Headings are written in [0, 360). Decimals per column as in :data:`COLUMNS`
    (e.g. 6 for deg/s, 2 for nT: far below every sensor's noise).

    Raises
    ------
    ValueError
        Arrays of inconsistent length (a programming error).
    sahrs.errors.InputError
        The output folder does not exist.
    """
    s = record.sensors
    n = len(s)
    cols: dict[str, np.ndarray] = {"time_s": np.asarray(s.time_s, dtype=float)}
    gyro = _deg(s.gyro_b)
    for a, name in enumerate(GYRO):
        cols[name] = gyro[:, a]
    if s.gyro_channels_b is not None:
        ch = _deg(s.gyro_channels_b)
        for k in range(3):
            for a, axis in enumerate("xyz"):
                cols[f"gyro{k + 1}_{axis}_deg_s"] = ch[:, k, a]

    def optional(name, values):
        values = np.asarray(values, dtype=float)
        if values.shape != (n,):
            raise ValueError(f"{name}: shape {values.shape}, expected ({n},)")
        if np.isfinite(values).any():
            cols[name] = values

    mag = np.asarray(s.mag_b_nT, dtype=float)
    if np.isfinite(mag).any():
        for a, axis in enumerate("xyz"):
            cols[f"mag_{axis}_nT"] = mag[:, a]
    optional("tas_m_s", s.tas_m_s)
    optional("alpha_deg", _deg(s.alpha))
    optional("beta_deg", _deg(s.beta))
    optional("baro_alt_m", s.baro_alt_m)
    optional("baro_alt_rate_m_s", s.baro_alt_rate_m_s)
    load = np.asarray(s.load_factor_b, dtype=float)
    for a, name in enumerate(("nx", "ny", "nz")):
        optional(name, load[:, a])
    optional("lat_deg", _deg(s.lat))
    optional("lon_deg", _deg(s.lon))
    cols["decimal_year"] = np.asarray(s.decimal_year, dtype=float)
    if record.ins is not None:
        cols["ins_roll_deg"] = _deg(record.ins.roll)
        cols["ins_pitch_deg"] = _deg(record.ins.pitch)
        cols["ins_heading_deg"] = _heading_deg(record.ins.heading)
        cols["ins_valid"] = np.asarray(record.ins.valid, dtype=bool)
    tr = record.truth
    if tr is not None:
        cols["true_roll_deg"] = _deg(tr.roll)
        cols["true_pitch_deg"] = _deg(tr.pitch)
        cols["true_heading_deg"] = _heading_deg(tr.heading)
        if tr.segment is not None:
            cols["segment"] = np.asarray(tr.segment, dtype=object)
        if tr.field_b_nT is not None:
            for a, axis in enumerate("xyz"):
                cols[f"true_field_{axis}_nT"] = np.asarray(tr.field_b_nT, dtype=float)[:, a]
        if tr.gyro_bias_b is not None:
            b = _deg(tr.gyro_bias_b)
            for a, axis in enumerate("xyz"):
                cols[f"true_gyro_bias_{axis}_deg_s"] = b[:, a]
    motor = record.meta.get("motor")
    if motor is not None:
        optional(motor.get("column") or motor_column(motor["label"]), motor["values"])
    fault = record.meta.get("fault")
    if fault is not None and any(fault):
        cols["fault"] = np.asarray(fault, dtype=object)
    for name, values in cols.items():
        if np.asarray(values).shape[0] != n:
            raise ValueError(f"{name}: {np.asarray(values).shape[0]} rows, expected {n}")
    decimals = {name: _BY_NAME[name].decimals for name in cols if np.asarray(cols[name]).dtype.kind == "f"}
    write_table(path, cols, decimals)
