"""Column maps: any CSV, whitespace-text or MATLAB table into a flight record.

A column map is a small JSON file that says, for each sahrs quantity, which column of
which table holds it, in what unit, with what scale (a sign flip is ``"scale": -1``; an
axis permutation is each axis naming its own source column), and the time base of each
table. Examples for real data: ``docs/maps/*.json`` (docs/real-flights.md)::

    {
      "date": "2023-05-03",
      "sources": {
        "rates": {"file": "flight3_vehicle_angular_velocity_0.csv", "time": "timestamp", "time_unit": "us"},
        "acc":   {"file": "flight3_vehicle_acceleration_0.csv", "time": "timestamp", "time_unit": "us"}
      },
      "columns": {
        "gyro_x": {"source": "rates", "column": "xyz[0]", "unit": "rad/s"},
        "accel_z": {"source": "acc", "column": "xyz[2]", "unit": "m/s2"}
      }
    }

``file`` is relative to the DATA argument when DATA is a folder (``""`` or absent: DATA
itself). Tables: CSV with one header row (``column`` is the header text), whitespace text
without a header (``"kind": "text"``; ``column`` is the 1-based column number), MATLAB
``.mat`` (``column`` a variable name, or a 1-based column number of the file's single
matrix, or of ``"variable"``). The file is checked with the conventions of every sahrs
configuration file (:mod:`sahrs.io.jsonconfig`): unknown keys, wrong types, unknown
units and missing axes give one-line errors naming the key.

Quantities (``columns`` keys; ``x, y, z`` body axes forward, right, down): ``gyro_x/y/z``
(body rates, required), ``accel_x/y/z`` (specific force) or ``nx/ny/nz`` (load factor),
``mag_x/y/z``, ``tas``, ``alpha``, ``beta``, ``baro_alt``, ``lat``, ``lon``, the
reference attitude ``roll``, ``pitch``, ``heading`` or ``q0..q3`` (body to NED, scalar
first), and ``motor`` (battery current or throttle, for the magnetometer's interference
model). Without ``lat``/``lon`` columns the map gives a fixed ``position``
(``{"lat_deg": .., "lon_deg": ..}``); ``date`` (YYYY-MM-DD) is required.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from sahrs.errors import InputError
from sahrs.io.jsonconfig import dataclass_from_dict, read_json

__all__ = ["UNITS", "QUANTITIES", "ColumnSpec", "SourceSpec", "ColumnMap", "load_column_map", "read_mapped"]

_DEG = math.pi / 180.0

UNITS = {
    "rad/s": ("rate", 1.0), "deg/s": ("rate", _DEG),
    "m/s2": ("accel", 1.0), "g": ("accel", 9.80665), "ft/s2": ("accel", 0.3048),
    "nT": ("field", 1.0), "uT": ("field", 1e3), "G": ("field", 1e5), "mG": ("field", 100.0),
    "m/s": ("speed", 1.0), "kt": ("speed", 1852.0 / 3600.0), "km/h": ("speed", 1.0 / 3.6), "ft/s": ("speed", 0.3048),
    "m": ("length", 1.0), "ft": ("length", 0.3048),
    "rad": ("angle", 1.0), "deg": ("angle", _DEG), "1e-7deg": ("angle", 1e-7 * _DEG),
    "A": ("other", 1.0), "1": ("other", 1.0),
}  # fmt: skip
"""Unit names -> (kind, factor to SI/rad). The load factor is in ``g`` of kind ``accel``
but not converted (it stays in g)."""

QUANTITIES = {
    "gyro_x": "rate", "gyro_y": "rate", "gyro_z": "rate",
    "accel_x": "accel", "accel_y": "accel", "accel_z": "accel",
    "nx": "load", "ny": "load", "nz": "load",
    "mag_x": "field", "mag_y": "field", "mag_z": "field",
    "tas": "speed", "alpha": "angle", "beta": "angle", "baro_alt": "length",
    "lat": "angle", "lon": "angle", "roll": "angle", "pitch": "angle", "heading": "angle",
    "q0": "other", "q1": "other", "q2": "other", "q3": "other", "motor": "other",
}  # fmt: skip
"""The sahrs quantities a map may fill, with the kind of unit each takes."""

TIME_UNITS = {"s": 1.0, "ms": 1e-3, "us": 1e-6}
KINDS = ("auto", "csv", "text", "mat")


@dataclass(frozen=True)
class SourceSpec:
    """One table: its file, kind and time column (``time_unit`` s, ms or us)."""

    file: str = ""
    kind: str = "auto"
    time: str | int = "time"
    time_unit: str = "s"
    variable: str = ""

    def __post_init__(self):
        if self.kind not in KINDS:
            raise ValueError(f"'kind' must be one of {', '.join(KINDS)}, got {self.kind!r}")
        if self.time_unit not in TIME_UNITS:
            raise ValueError(f"'time_unit' must be one of {', '.join(TIME_UNITS)}, got {self.time_unit!r}")
        _check_column(self.time, "time")


@dataclass(frozen=True)
class ColumnSpec:
    """One quantity: the source table, its column, unit, then ``value * scale + offset`` (SI)."""

    column: str | int
    unit: str
    source: str = "main"
    scale: float = 1.0
    offset: float = 0.0

    def __post_init__(self):
        _check_column(self.column, "column")
        if self.unit not in UNITS:
            raise ValueError(f"unknown unit {self.unit!r}; known: {', '.join(UNITS)}")


def _check_column(col, key):
    if isinstance(col, bool) or not isinstance(col, (str, int)):
        raise ValueError(f"'{key}' must be a column name or a 1-based column number, got {col!r}")
    if isinstance(col, int) and col < 1:
        raise ValueError(f"'{key}' column numbers start at 1, got {col}")


@dataclass(frozen=True)
class ColumnMap:
    date: str
    sources: dict = field(default_factory=dict)
    columns: dict = field(default_factory=dict)
    position: dict | None = None
    reference: str = "the table's own attitude"
    description: str = ""


def load_column_map(path) -> ColumnMap:
    """Read and check a column map JSON file (module docstring)."""
    import datetime as dt

    src = f"column map {path}"
    data = read_json(path, "column map")
    if not isinstance(data, dict):
        raise InputError(f"{src} must be a JSON object")
    known = ("date", "sources", "columns", "position", "reference", "description")
    for key in data:
        if key not in known and not str(key).startswith("_"):
            raise InputError(f"{src}: unknown key {key!r}; known keys: {', '.join(known)}")
    if "date" not in data:
        raise InputError(f"{src}: missing key 'date' (YYYY-MM-DD, for the geomagnetic model)")
    if not isinstance(data["date"], str):
        raise InputError(f"{src}: 'date' must be text YYYY-MM-DD, got {data['date']!r}")
    try:
        dt.date.fromisoformat(data["date"])
    except ValueError:
        raise InputError(f"{src}: 'date' must be YYYY-MM-DD, got {data['date']!r}") from None
    for key in ("reference", "description"):
        if key in data and not isinstance(data[key], str):
            raise InputError(f"{src}: {key!r} must be text, got {data[key]!r}")
    raw_sources = data.get("sources", {"main": {}})
    if not isinstance(raw_sources, dict) or not raw_sources:
        raise InputError(f"{src}: 'sources' must be a non-empty JSON object of tables")
    sources = {
        name: dataclass_from_dict(SourceSpec, spec, src, prefix=f"sources.{name}.") for name, spec in raw_sources.items()
    }
    raw_cols = data.get("columns")
    if not isinstance(raw_cols, dict) or not raw_cols:
        raise InputError(f"{src}: 'columns' must be a non-empty JSON object (sahrs quantity -> source column)")
    columns = {}
    for name, spec in raw_cols.items():
        if name.startswith("_"):
            continue
        if name not in QUANTITIES:
            raise InputError(f"{src}: unknown quantity 'columns.{name}'; known: {', '.join(QUANTITIES)}")
        c = dataclass_from_dict(ColumnSpec, spec, src, prefix=f"columns.{name}.")
        if c.source not in sources:
            raise InputError(f"{src}: 'columns.{name}.source' names {c.source!r}, not one of 'sources' "
                             f"({', '.join(sources)})")  # fmt: skip
        kind = UNITS[c.unit][0]
        want = QUANTITIES[name]
        if want == "load":
            ok = c.unit in ("g", "1")
        else:
            ok = kind == want or want == "other"
        if not ok:
            raise InputError(f"{src}: 'columns.{name}.unit' {c.unit!r} is not a unit of {want}")
        columns[name] = c
    groups = (("gyro_x", "gyro_y", "gyro_z"), ("accel_x", "accel_y", "accel_z"), ("nx", "ny", "nz"),
              ("mag_x", "mag_y", "mag_z"), ("roll", "pitch", "heading"), ("q0", "q1", "q2", "q3"), ("lat", "lon"))
    for g in groups:
        have = [q for q in g if q in columns]
        if have and len(have) != len(g):
            missing = next(q for q in g if q not in columns)
            raise InputError(f"{src}: 'columns' has {have[0]} but not {missing} ({', '.join(g)} go together)")
    if not all(q in columns for q in groups[0]):
        raise InputError(f"{src}: 'columns' needs gyro_x, gyro_y, gyro_z (the body rates)")
    if not (all(q in columns for q in groups[1]) or all(q in columns for q in groups[2])):
        raise InputError(f"{src}: 'columns' needs accel_x/y/z (specific force) or nx/ny/nz (load factor)")
    position = data.get("position")
    if position is not None:
        if (not isinstance(position, dict) or set(position) - {"lat_deg", "lon_deg"}
                or not all(isinstance(position.get(k), (int, float)) and not isinstance(position.get(k), bool)
                           for k in ("lat_deg", "lon_deg"))):  # fmt: skip
            raise InputError(f"{src}: 'position' must be {{\"lat_deg\": number, \"lon_deg\": number}}")
    elif "lat" not in columns:
        raise InputError(f"{src}: needs lat/lon columns or a fixed 'position' (the geomagnetic model needs one)")
    return ColumnMap(
        date=data["date"], sources=sources, columns=columns, position=position,
        reference=data.get("reference", ColumnMap.reference), description=data.get("description", ""),
    )  # fmt: skip


# --------------------------------------------------------------------------- tables


def _table_kind(path: Path, kind: str) -> str:
    if kind != "auto":
        return kind
    with open(path, "rb") as fh:
        head = fh.read(512)
    if head.startswith(b"MATLAB"):
        return "mat"
    first = head.split(b"\n", 1)[0]
    try:
        [float(v) for v in first.split()]
        return "text"
    except ValueError:
        return "csv"


class _Table:
    def __init__(self, path: Path, spec: SourceSpec, needed: list):
        self.path = path
        self.kind = _table_kind(path, spec.kind)
        self.spec = spec
        if self.kind == "csv":
            from sahrs.io.table import read_table

            names = [c for c in needed if isinstance(c, str)]
            if any(isinstance(c, int) for c in needed):
                raise InputError(f"{path}: a CSV table's columns are named by their header, not numbered")
            self.columns = read_table(path, required=names, name="table", columns=names)
        elif self.kind == "text":
            import warnings

            try:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    self.matrix = np.loadtxt(path, ndmin=2)
            except ValueError as exc:
                raise InputError(f"{path}: not a whitespace-separated numeric table ({exc})") from None
        else:
            import scipy.io

            try:
                mat = scipy.io.loadmat(str(path))
            except Exception as exc:
                raise InputError(f"{path}: not a readable MATLAB .mat file ({type(exc).__name__}: {exc})") from None
            self.mat = {k: v for k, v in mat.items() if not k.startswith("__")}
            if spec.variable:
                if spec.variable not in self.mat:
                    raise InputError(f"{path}: no variable {spec.variable!r} (has {', '.join(self.mat)})")
                self.matrix = np.asarray(self.mat[spec.variable], dtype=float)
            else:
                mats = [v for v in self.mat.values() if np.ndim(v) == 2 and min(np.shape(v)) > 1]
                self.matrix = np.asarray(mats[0], dtype=float) if len(mats) == 1 else None

    def get(self, col) -> np.ndarray:
        if self.kind == "csv":
            return np.asarray(self.columns[col], dtype=float)
        if isinstance(col, str):
            if self.kind == "mat" and col in self.mat:
                return np.ravel(np.asarray(self.mat[col], dtype=float))
            raise InputError(f"{self.path}: no column {col!r} (columns of this table are numbered from 1)")
        if self.matrix is None:
            raise InputError(f"{self.path}: several matrices; name one with the source's 'variable'")
        if col > self.matrix.shape[1]:
            raise InputError(f"{self.path}: column {col} asked, the table has {self.matrix.shape[1]}")
        return self.matrix[:, col - 1]


def read_mapped(data, colmap: ColumnMap | str | Path, *, frame_rate_hz: float = 30.0):
    """Read DATA (a file, or a folder of tables) through a column map into a FlightRecord."""
    from sahrs.io.logs import Samples, _check_time, build_record

    if not isinstance(colmap, ColumnMap):
        colmap = load_column_map(colmap)
    data = Path(data)
    if not data.exists():
        raise InputError(f"data not found: {data}")
    needed: dict = {name: [s.time] for name, s in colmap.sources.items()}
    for c in colmap.columns.values():
        needed[c.source].append(c.column)
    tables = {}
    for name, spec in colmap.sources.items():
        path = data / spec.file if spec.file else data
        if not path.is_file():
            raise InputError(f"column map source {name!r}: file not found: {path}")
        tables[name] = _Table(path, spec, needed[name])

    def series(q):
        c = colmap.columns[q]
        t = tables[c.source]
        spec = colmap.sources[c.source]
        kind, factor = UNITS[c.unit]
        if QUANTITIES[q] == "load":
            factor = 1.0
        time = t.get(spec.time) * TIME_UNITS[spec.time_unit]
        return time, t.get(c.column) * factor * c.scale + c.offset

    def vector(names):
        parts = [series(q) for q in names]
        t0 = parts[0][0]
        out = [parts[0][1]]
        for t, v in parts[1:]:
            out.append(v if t.shape == t0.shape and np.array_equal(t, t0) else np.interp(t0, t, v))
        return t0, np.column_stack(out)

    def ordered(t, *values):
        """Samples sorted in time with NaN times dropped (a table may hold blank rows)."""
        ok = np.isfinite(t)
        order = np.argsort(t[ok], kind="stable")
        return (t[ok][order],) + tuple(np.asarray(v)[ok][order] for v in values)

    cols = colmap.columns
    t_g, gyro = vector(("gyro_x", "gyro_y", "gyro_z"))
    src = str(data)
    t_g = _check_time(t_g, f"{src}: gyro time ({cols['gyro_x'].source})")
    if all(q in cols for q in ("accel_x", "accel_y", "accel_z")):
        t_a, acc = vector(("accel_x", "accel_y", "accel_z"))
        t_a, acc = ordered(t_a, acc)
        acc = np.column_stack([np.interp(t_g, t_a, a) for a in acc.T])
        imu = (t_g, gyro, acc, None)
    else:
        t_a, n_b = vector(("nx", "ny", "nz"))
        t_a, n_b = ordered(t_a, n_b)
        imu = (t_g, gyro, None, np.column_stack([np.interp(t_g, t_a, a) for a in n_b.T]))

    def scalar(q):
        return ordered(*series(q)) if q in cols else None

    mag = ordered(*vector(("mag_x", "mag_y", "mag_z"))) if "mag_x" in cols else None
    if "lat" in cols:
        t_p, lat = series("lat")
        _, lon = series("lon")
        position = ordered(t_p, lat, lon)
    else:
        p = colmap.position
        position = (np.array([t_g[0]]), np.array([p["lat_deg"] * _DEG]), np.array([p["lon_deg"] * _DEG]))
    attitude = None
    if "q0" in cols:
        from scipy.spatial.transform import Rotation

        from sahrs.rotation import euler_from_dcm

        t_q, q = ordered(*vector(("q0", "q1", "q2", "q3")))
        ok = np.all(np.isfinite(q), axis=1)
        r, pch, h = euler_from_dcm(Rotation.from_quat(q[ok][:, [1, 2, 3, 0]]).as_matrix())
        attitude = (t_q[ok], r, pch, h)
    elif "roll" in cols:
        t_r, rph = vector(("roll", "pitch", "heading"))
        attitude = ordered(t_r, rph[:, 0], rph[:, 1], rph[:, 2])
    motor = None
    if "motor" in cols:
        t_m, v = scalar("motor")
        motor = (t_m, v, f"{cols['motor'].column} ({cols['motor'].unit})")
    meta = {
        "reference": colmap.reference,
        "column_map": colmap.description,
        "airspeed": "mapped" if "tas" in cols else "none",
        "alpha_beta": ", ".join(q for q in ("alpha", "beta") if q in cols) or "not recorded",
        "magnetometer": "mapped" if mag is not None else "none",
    }
    return build_record(
        src, "column-map", imu,
        Samples(mag=mag, tas=scalar("tas"), baro=scalar("baro_alt"), alpha=scalar("alpha"), beta=scalar("beta"),
                position=position, attitude=attitude, motor=motor),
        date=colmap.date, meta=meta, frame_rate_hz=frame_rate_hz,
    )  # fmt: skip

