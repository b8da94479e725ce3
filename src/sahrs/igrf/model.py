"""IGRF-14 field synthesis: public functions (paper §4, equations in ``docs/igrf.md``).

Inputs are SI: latitude and longitude in radians (geodetic, WGS84), height above the
ellipsoid in metres, time as a decimal year. Outputs are in nanotesla, in the local
geodetic North-East-Down frame (the frame ``n`` of :mod:`sahrs`).
"""

from __future__ import annotations

import datetime as _dt
import math
from dataclasses import dataclass

import numpy as np

from sahrs.errors import InputError
from sahrs.igrf import _kernels as _k
from sahrs.igrf.coefficients import MAX_DEGREE, check_years, coefficients_at, load_table

__all__ = [
    "MIN_ALTITUDE_M",
    "MagneticElements",
    "field_ned",
    "field_ned_point",
    "field_geocentric",
    "magnetic_elements",
    "potential",
    "decimal_year_from_date",
    "geocentric_from_geodetic",
    "geodetic_from_geocentric",
]

#: Lowest accepted height above the ellipsoid (m). The model describes the field of
#: the core on and above the Earth's surface; below -100 km it is meaningless.
MIN_ALTITUDE_M = -100_000.0
# Latitudes may exceed pi/2 by rounding (e.g. a conversion from degrees) only.
_LAT_LIMIT = math.pi / 2 + 1e-9
_LON_LIMIT = 1e6


@dataclass(frozen=True)
class MagneticElements:
    """The seven magnetic elements and their annual rates of change.

    Each attribute is a float for a single point, else an ndarray of the broadcast
    shape of the inputs.

    Attributes
    ----------
    X, Y, Z : nT
        North, East, Down components (geodetic frame).
    H, F : nT
        Horizontal intensity sqrt(X^2 + Y^2) and total intensity.
    D : rad
        Declination atan2(Y, X), positive east of true north.
    I : rad
        Inclination (dip) atan2(Z, H), positive downward.
    X_rate, Y_rate, Z_rate, H_rate, F_rate : nT/yr
        Secular variation of the components and intensities.
    D_rate, I_rate : rad/yr
        Secular variation of declination and inclination.
    """

    X: np.ndarray | float
    Y: np.ndarray | float
    Z: np.ndarray | float
    H: np.ndarray | float
    F: np.ndarray | float
    D: np.ndarray | float
    I: np.ndarray | float  # noqa: E741 - the geomagnetic name
    X_rate: np.ndarray | float
    Y_rate: np.ndarray | float
    Z_rate: np.ndarray | float
    H_rate: np.ndarray | float
    F_rate: np.ndarray | float
    D_rate: np.ndarray | float
    I_rate: np.ndarray | float


def _first_bad(ok: np.ndarray) -> str:
    if ok.ndim == 0:
        return ""
    return f" (at index {tuple(int(i) for i in np.argwhere(~ok)[0]) if ok.ndim > 1 else int(np.argmin(ok))})"


def _check_position(lat, lon, alt_m) -> None:
    ok = np.abs(lat) <= _LAT_LIMIT  # False for NaN
    if not ok.all():
        bad = lat[~ok].flat[0] if lat.ndim else lat
        raise InputError(
            f"latitude must be finite and within +-pi/2 rad (+-90 deg); got {float(bad)!r} rad{_first_bad(ok)}"
        )
    ok = np.abs(lon) < _LON_LIMIT
    if not ok.all():
        bad = lon[~ok].flat[0] if lon.ndim else lon
        raise InputError(f"longitude must be finite (radians); got {float(bad)!r}{_first_bad(ok)}")
    ok = (alt_m >= MIN_ALTITUDE_M) & (alt_m < np.inf)
    if not ok.all():
        bad = alt_m[~ok].flat[0] if alt_m.ndim else alt_m
        raise InputError(
            f"altitude must be finite metres above the WGS84 ellipsoid, >= {MIN_ALTITUDE_M:.0f} m; "
            f"got {float(bad)!r}{_first_bad(ok)}"
        )


def _one_date(year):
    """The single decimal year of ``year`` (array of equal values), or None."""
    if year.ndim == 0 or year.size == 1:
        return float(year.reshape(-1)[0]) if year.size else None
    first = year.reshape(-1)[0]
    return float(first) if np.all(year == first) else None


def _max_degree(max_degree):
    if max_degree is None:
        return MAX_DEGREE
    if not (1 <= int(max_degree) <= MAX_DEGREE):
        raise InputError(f"max_degree must be 1..{MAX_DEGREE}, got {max_degree}")
    return int(max_degree)


def _ned(la, lo, al, year, shape, allow_extrapolation, max_degree, rate):
    """Field (or its rate) (N, 3) at flattened points; ``year`` checked, broadcastable."""
    out = np.empty((la.shape[0], 3))
    single = _one_date(year)
    if single is not None or la.shape[0] == 0:
        gh, gh_rate, deg = coefficients_at(single if single is not None else 2000.0, allow_extrapolation, max_degree)
        _k.ned_batch(la, lo, al, gh_rate if rate else gh, deg, out)
    else:
        tab = load_table()
        e = len(tab.epochs)
        table = (tab.epochs, tab.gh.reshape(e, -1), tab.slope.reshape(e, -1), tab.interval_degree)
        _k.ned_years_batch(la, lo, al, _flat(year, shape), table, _max_degree(max_degree), rate, out)
    return out


def _per_date(year, shape, allow_extrapolation, max_degree, fill):
    """Call ``fill(gh, nmax, index)`` for each distinct date (index selects its points)."""
    single = _one_date(year)
    if single is not None:
        gh, _, deg = coefficients_at(single, allow_extrapolation, max_degree)
        fill(gh, deg, slice(None))
        return
    flat = _flat(year, shape)
    for y in np.unique(flat):
        gh, _, deg = coefficients_at(float(y), allow_extrapolation, max_degree)
        fill(gh, deg, np.flatnonzero(flat == y))


def _flat(a, shape):
    """1-D writable contiguous float64 view or copy (one kernel signature for all)."""
    if a.shape == shape and a.dtype == np.float64 and a.flags.c_contiguous and a.flags.writeable:
        return a.reshape(-1)
    return np.array(np.broadcast_to(a, shape).ravel(), dtype=np.float64)


def _as_float(name, value):
    try:
        return np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError(f"{name} must be numbers; got {value!r:.60}") from None


def _prepare(lat, lon, alt_m, year):
    lat = _as_float("lat", lat)
    lon = _as_float("lon", lon)
    alt_m = _as_float("alt_m", alt_m)
    try:
        shape = np.broadcast_shapes(lat.shape, lon.shape, alt_m.shape, np.shape(year))
    except ValueError:
        raise InputError(
            f"lat, lon, alt_m and year do not broadcast: shapes {lat.shape}, {lon.shape}, "
            f"{alt_m.shape}, {np.shape(year)}"
        ) from None
    _check_position(lat, lon, alt_m)
    return shape, _flat(lat, shape), _flat(lon, shape), _flat(alt_m, shape)


def field_ned(lat, lon, alt_m, year, *, allow_extrapolation: bool = False, max_degree: int | None = None):
    """Geomagnetic main field in geodetic North-East-Down (paper §4, b_IGRF^N).

    Parameters
    ----------
    lat, lon : float or array_like
        Geodetic latitude (WGS84) and longitude, radians. Longitude may be any finite
        angle (it is periodic); latitude within +-pi/2, poles included.
    alt_m : float or array_like
        Height above the WGS84 ellipsoid, metres (>= :data:`MIN_ALTITUDE_M`).
    year : float or array_like
        Decimal year (see :func:`decimal_year_from_date`) within ``VALID_SPAN``.
    allow_extrapolation : bool
        Accept years after 2030.0 up to ``EXTRAPOLATION_LIMIT`` (secular variation
        extrapolated beyond the model's validity; opt-in only).
    max_degree : int, optional
        Truncate the expansion at this degree (default: every degree of the table;
        10 reproduces the NOAA web calculator between 1995 and 2000).

    Returns
    -------
    ndarray, shape ``broadcast(lat, lon, alt_m, year).shape + (3,)``
        (X north, Y east, Z down) in nT.

    Raises
    ------
    OutOfRangeError
        Year outside the span.
    InputError
        NaN or out-of-range position, shapes that do not broadcast.

    Examples
    --------
    >>> import numpy as np
    >>> from sahrs.igrf import field_ned
    >>> b = field_ned(np.radians(58.4), np.radians(15.6), 3000.0, 2026.95)
    >>> b.shape, bool(45_000 < np.linalg.norm(b) < 55_000)
    ((3,), True)
    """
    if (max_degree is None and type(lat) in _SCALAR_TYPES and type(lon) in _SCALAR_TYPES
            and type(alt_m) in _SCALAR_TYPES and type(year) in _SCALAR_TYPES):
        # one point: the same kernel without the array machinery (a few microseconds)
        return field_ned_point(lat, lon, alt_m, year, allow_extrapolation)
    shape, la, lo, al = _prepare(lat, lon, alt_m, year)
    y = check_years(year, allow_extrapolation)
    return _ned(la, lo, al, y, shape, allow_extrapolation, max_degree, False).reshape(shape + (3,))


# Argument types of the single-point path of field_ned (exact types: bool, arrays and
# other numbers take the general path).
_SCALAR_TYPES = frozenset({float, int, np.float64})


# Single-point path: the interpolated coefficients of recent years, ready for the kernel.
_POINT_SETS: dict = {}
_POINT_SETS_EXTRAPOLATED: dict = {}
_POINT_CACHE_SIZE = 64


def _point_set(year, allow_extrapolation):
    cache = _POINT_SETS_EXTRAPOLATED if allow_extrapolation else _POINT_SETS
    try:
        y = float(year)
    except (TypeError, ValueError):
        raise InputError(f"year must be a decimal year (number); got {year!r}") from None
    gh, _, deg = coefficients_at(y, allow_extrapolation)
    if len(cache) >= _POINT_CACHE_SIZE:
        cache.clear()
    entry = (np.ascontiguousarray(gh), deg)
    cache[y] = entry
    return entry


def field_ned_point(lat, lon, alt_m, year, allow_extrapolation: bool = False):
    """Fast single-point :func:`field_ned` (a filter's per-sample call, about 1-2 us).

    Parameters
    ----------
    lat, lon : float
        Geodetic latitude and longitude (rad).
    alt_m : float
        Height above the WGS84 ellipsoid (m).
    year : float
        Decimal year. The interpolated coefficients of the last 64 distinct years
        are kept, so repeated calls with the same year do no time interpolation.
    allow_extrapolation : bool
        As in :func:`field_ned`.

    Returns
    -------
    ndarray (3,)
        (X, Y, Z) in nT, geodetic NED; a new array on each call.
    """
    if not (-_LAT_LIMIT <= lat <= _LAT_LIMIT):
        _check_position(np.asarray(float(lat)), np.asarray(0.0), np.asarray(0.0))
    if not (-_LON_LIMIT < lon < _LON_LIMIT and MIN_ALTITUDE_M <= alt_m < math.inf):
        _check_position(np.asarray(0.0), np.asarray(float(lon)), np.asarray(float(alt_m)))
    try:
        entry = (_POINT_SETS_EXTRAPOLATED if allow_extrapolation else _POINT_SETS).get(year)
    except TypeError:  # unhashable year, e.g. a 0-d array
        entry = None
    if entry is None:
        entry = _point_set(year, allow_extrapolation)
    out = np.empty(3)
    _k.ned_point_into(float(lat), float(lon), float(alt_m), entry[0], entry[1], out)
    return out


def field_geocentric(lat_gc, lon, radius_km, year, *, allow_extrapolation: bool = False, max_degree: int | None = None):
    """Field in the geocentric spherical frame (North, East, Down = -B_theta, B_phi, -B_r).

    The entry point of the official geocentric test values (IAGA reference code,
    Fortran ``itype = 2``).

    Parameters
    ----------
    lat_gc, lon : float or array_like
        Geocentric latitude (90 deg minus colatitude) and longitude, radians.
    radius_km : float or array_like
        Distance from the Earth's centre, km (> 0).
    year : float or array_like
        Decimal year.

    Returns
    -------
    ndarray (..., 3)
        Geocentric (North, East, Down) components in nT.
    """
    la = _as_float("lat_gc", lat_gc)
    lo = _as_float("lon", lon)
    rk = _as_float("radius_km", radius_km)
    try:
        shape = np.broadcast_shapes(la.shape, lo.shape, rk.shape, np.shape(year))
    except ValueError:
        raise InputError("lat_gc, lon, radius_km and year do not broadcast") from None
    _check_position(la, lo, np.zeros(()))
    ok = (rk > 0.0) & (rk < np.inf)
    if not ok.all():
        raise InputError(f"radius_km must be positive and finite{_first_bad(ok)}")
    y = check_years(year, allow_extrapolation)
    la, lo, rk = _flat(la, shape), _flat(lo, shape), _flat(rk, shape)
    out = np.empty((la.shape[0], 3))

    def fill(gh, nmax, i):
        if isinstance(i, slice):
            _k.geocentric_batch(la, lo, rk, gh, nmax, out)
        else:
            part = np.empty((i.shape[0], 3))
            _k.geocentric_batch(la[i], lo[i], rk[i], gh, nmax, part)
            out[i] = part

    _per_date(y, shape, allow_extrapolation, max_degree, fill)
    return out.reshape(shape + (3,))


def potential(lat, lon, alt_m, year, *, allow_extrapolation: bool = False, max_degree: int | None = None):
    """Scalar potential V of the main field (nT m), such that B = -grad V.

    Same inputs as :func:`field_ned`; returns an array of the broadcast shape.
    """
    shape, la, lo, al = _prepare(lat, lon, alt_m, year)
    y = check_years(year, allow_extrapolation)
    out = np.empty(la.shape[0])

    def fill(gh, nmax, i):
        if isinstance(i, slice):
            _k.potential_batch(la, lo, al, gh, nmax, out)
        else:
            part = np.empty(i.shape[0])
            _k.potential_batch(la[i], lo[i], al[i], gh, nmax, part)
            out[i] = part

    _per_date(y, shape, allow_extrapolation, max_degree, fill)
    return out.reshape(shape)


def magnetic_elements(lat, lon, alt_m, year, *, allow_extrapolation: bool = False, max_degree: int | None = None):
    """X, Y, Z, H, F, D, I and their annual rates of change (secular variation).

    Same inputs as :func:`field_ned`. The rates are the exact time derivatives of the
    model (piecewise linear coefficients: the slope of the current 5-year interval,
    the secular variation after 2025.0), at constant position.

    Returns
    -------
    MagneticElements
        Floats for scalar inputs, else arrays of the broadcast shape. Angles in
        radians, rates per year.
    """
    shape, la, lo, al = _prepare(lat, lon, alt_m, year)
    y = check_years(year, allow_extrapolation)
    b = _ned(la, lo, al, y, shape, allow_extrapolation, max_degree, False)
    db = _ned(la, lo, al, y, shape, allow_extrapolation, max_degree, True)
    x, y, z = b.T
    dx, dy, dz = db.T
    h = np.hypot(x, y)
    f = np.hypot(h, z)
    with np.errstate(divide="ignore", invalid="ignore"):
        dh = (x * dx + y * dy) / h
        df = (x * dx + y * dy + z * dz) / f
        dd = (x * dy - y * dx) / (h * h)
        di = (h * dz - z * dh) / (f * f)
    values = dict(
        X=x, Y=y, Z=z, H=h, F=f, D=np.arctan2(y, x), I=np.arctan2(z, h),
        X_rate=dx, Y_rate=dy, Z_rate=dz, H_rate=dh, F_rate=df, D_rate=dd, I_rate=di,
    )
    if shape == ():
        return MagneticElements(**{k: float(v[0]) for k, v in values.items()})
    return MagneticElements(**{k: v.reshape(shape) for k, v in values.items()})


def decimal_year_from_date(date) -> float:
    """Decimal year of a date (or date and time), as the NOAA and IAGA calculators.

    ``year + (day_of_year - 1 + seconds_of_day / 86400) / days_in_year``; e.g.
    2026-12-12 -> 2026.9452.

    Parameters
    ----------
    date : datetime.date, datetime.datetime or str
        A date, or an ISO 8601 string ``'YYYY-MM-DD'`` (optionally with a time
        ``'YYYY-MM-DDTHH:MM:SS'``; an aware datetime is converted to UTC).

    Raises
    ------
    InputError
        For a string that is not an ISO date.
    """
    if isinstance(date, str):
        text = date.strip()
        try:
            date = _dt.datetime.fromisoformat(text) if ("T" in text or " " in text) else _dt.date.fromisoformat(text)
        except ValueError:
            raise InputError(f"not a date (expected YYYY-MM-DD): {text!r}") from None
    if isinstance(date, _dt.datetime):
        if date.tzinfo is not None:
            date = date.astimezone(_dt.timezone.utc).replace(tzinfo=None)
        seconds = date.hour * 3600 + date.minute * 60 + date.second + date.microsecond * 1e-6
        day = date.date()
    elif isinstance(date, _dt.date):
        seconds = 0.0
        day = date
    else:
        raise InputError(f"not a date: {date!r}")
    start = _dt.date(day.year, 1, 1)
    days_in_year = (_dt.date(day.year + 1, 1, 1) - start).days
    return day.year + ((day - start).days + seconds / 86400.0) / days_in_year


def geocentric_from_geodetic(lat, alt_m):
    """Geodetic (WGS84) latitude and height to geocentric latitude and radius.

    Parameters
    ----------
    lat : float or array_like
        Geodetic latitude (rad).
    alt_m : float or array_like
        Height above the ellipsoid (m).

    Returns
    -------
    lat_gc, radius_m : ndarray (broadcast shape)
        Geocentric latitude (rad) and distance from the centre (m).
    """
    la = np.asarray(lat, dtype=np.float64)
    al = np.asarray(alt_m, dtype=np.float64)
    shape = np.broadcast_shapes(la.shape, al.shape)
    _check_position(la, np.zeros(()), al)
    out = np.empty((int(np.prod(shape, dtype=np.int64)), 2))
    _k.geocentric_from_geodetic_batch(_flat(la, shape), _flat(al, shape), out)
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)


def geodetic_from_geocentric(lat_gc, radius_m):
    """Geocentric latitude and radius to geodetic (WGS84) latitude and height.

    Inverse of :func:`geocentric_from_geodetic` (closed form plus Newton steps;
    round trip better than 1e-6 m for points more than 100 km from the centre).

    Returns
    -------
    lat, alt_m : ndarray (broadcast shape)
        Geodetic latitude (rad) and height above the ellipsoid (m).
    """
    la = np.asarray(lat_gc, dtype=np.float64)
    r = np.asarray(radius_m, dtype=np.float64)
    shape = np.broadcast_shapes(la.shape, r.shape)
    _check_position(la, np.zeros(()), np.zeros(()))
    if not np.all((r >= 1e5) & (r < np.inf)):
        raise InputError("radius_m must be finite and at least 100 km")
    out = np.empty((int(np.prod(shape, dtype=np.int64)), 2))
    _k.geodetic_from_geocentric_batch(_flat(la, shape), _flat(r, shape), out)
    return out[:, 0].reshape(shape), out[:, 1].reshape(shape)

