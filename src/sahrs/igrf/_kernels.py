"""Compiled kernels of the IGRF synthesis (numba, cached on disk).

Everything here works on scalars and plain arrays; validation, time interpolation
and shapes are handled by :mod:`sahrs.igrf.model`. Equations: ``docs/igrf.md``.

Legendre functions (Schmidt semi-normalized, argument cos(theta), theta the
geocentric colatitude) are generated order by order, m = 0 .. N, each by the
three-term recursion in degree

    P_n^m = K1[n, m] cos(theta) P_{n-1}^m - K2[n, m] P_{n-2}^m,

    K1 = (2n - 1) / sqrt(n^2 - m^2),   K2 = sqrt((n - 1)^2 - m^2) / sqrt(n^2 - m^2),

from the sectoral seeds P_1^1 = sin(theta), P_m^m = S[m] sin(theta) P_{m-1}^{m-1},
S[m] = sqrt((2m - 1) / (2m)). For m >= 1 the recursion runs on
A_n^m = P_n^m / sin(theta) (same recursion, seeds A_1^1 = 1,
A_m^m = S[m] sin(theta) A_{m-1}^{m-1}), which has no division and gives the East
component its exact limit at the geographic poles. The theta-derivative follows by
differentiating the recursion.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit, prange

from sahrs._numba import init_target

init_target()  # before the first kernel: numba's target without scipy (sahrs._numba)

__all__ = [
    "REFERENCE_RADIUS_KM",
    "WGS84_A_KM",
    "WGS84_INV_F",
    "WGS84_B_KM",
]

#: Reference radius of the IGRF expansion (km).
REFERENCE_RADIUS_KM = 6371.2
#: WGS84 semi-major axis (km) and inverse flattening.
WGS84_A_KM = 6378.137
WGS84_INV_F = 298.257223563
#: WGS84 semi-minor axis (km), exact from a and f.
WGS84_B_KM = WGS84_A_KM * (1.0 - 1.0 / WGS84_INV_F)
_A2 = WGS84_A_KM * WGS84_A_KM
_B2 = WGS84_B_KM * WGS84_B_KM
_NMAX = 13

# Recursion constants (frozen into the compiled code as constants).
_K1 = np.zeros((_NMAX + 1, _NMAX + 1))
_K2 = np.zeros((_NMAX + 1, _NMAX + 1))
for _n in range(1, _NMAX + 1):
    for _m in range(0, _n):
        _den = math.sqrt(_n * _n - _m * _m)
        _K1[_n, _m] = (2 * _n - 1) / _den
        _K2[_n, _m] = math.sqrt((_n - 1) ** 2 - _m * _m) / _den
_S = np.zeros(_NMAX + 1)
_S[1] = 1.0
for _m in range(2, _NMAX + 1):
    _S[_m] = math.sqrt((2 * _m - 1) / (2 * _m))
del _n, _m, _den
_N1 = np.arange(_NMAX + 1, dtype=np.float64) + 1.0  # n + 1 as floats

# Floating-point contraction (FMA) only: no value-changing reassociation, NaN kept.
_FM = {"contract"}


@njit(cache=True, fastmath=_FM, nogil=True)
def geocentric_from_geodetic_scalar(slat, clat, alt_km):
    """Geodetic (WGS84) to geocentric spherical coordinates, closed form.

    Parameters: sine and cosine of the geodetic latitude, height above the ellipsoid
    (km). Returns (cos(theta), sin(theta), r_km, cos(delta), sin(delta)): theta the
    geocentric colatitude, r the radius, delta = geodetic minus geocentric latitude
    (the angle that rotates geocentric North/Down into geodetic North/Down).
    """
    one = _A2 * clat * clat
    two = _B2 * slat * slat
    three = one + two
    rho = math.sqrt(three)  # sqrt(a^2 cos^2(lat) + b^2 sin^2(lat))
    r = math.sqrt(alt_km * (alt_km + 2.0 * rho) + (_A2 * one + _B2 * two) / three)
    cd = (alt_km + rho) / r
    sd = (_A2 - _B2) / rho * slat * clat / r
    ct = slat * cd - clat * sd
    st = clat * cd + slat * sd
    return ct, st, r, cd, sd


@njit(cache=True, fastmath=_FM, nogil=True)
def synth_geocentric(ct, st, clon, slon, ratio, gh, nmax):
    """Field (nT) in geocentric North, East, Down from -grad V.

    ct, st: cos and sin of the geocentric colatitude (st >= 0, poles included);
    clon, slon: cos and sin of longitude; ratio = a / r; gh (2, 14, 14) coefficients;
    nmax: highest degree summed.
    """
    # The recursions run on functions scaled by (a/r)^(n+2) (the radial factor of the
    # field), which folds the powers of a/r into the recursion constants:
    # P~_n = K1 (ratio cos) P~_{n-1} - K2 ratio^2 P~_{n-2}, seeds scaled by (a/r)^(m+2).
    x = 0.0
    y = 0.0
    z = 0.0
    r2 = ratio * ratio
    ctr = ct * ratio
    # Order m = 0: P~_n^0 and dP~_n^0/dtheta.
    p1 = r2
    p2 = 0.0
    d1 = 0.0
    d2 = 0.0
    str_ = st * ratio
    for n in range(1, nmax + 1):
        k1 = _K1[n, 0]
        k2r = _K2[n, 0] * r2
        p = k1 * ctr * p1 - k2r * p2
        d = k1 * ctr * d1 - (k1 * str_ * p1 + k2r * d2)  # short dependency chain on d1
        g = gh[0, n, 0]
        x += g * d
        z -= _N1[n] * g * p
        p2 = p1
        p1 = p
        d2 = d1
        d1 = d
    # Orders m >= 1: A~_n^m = (a/r)^(n+2) P_n^m / sin(theta) and dP~_n^m/dtheta.
    amm = r2 * ratio  # A~_1^1
    dmm = amm * ct  # dP~_1^1/dtheta
    cm = clon
    sm = slon
    sstr = st * st * ratio
    for m in range(1, nmax + 1):
        if m > 1:
            f = _S[m] * ratio
            dmm = f * (st * dmm + ct * st * amm)
            amm = f * st * amm
            c = cm * clon - sm * slon
            sm = sm * clon + cm * slon
            cm = c
        a1 = amm
        d1 = dmm
        a2 = 0.0
        d2 = 0.0
        g = gh[0, m, m]
        h = gh[1, m, m]
        xc = g * d1
        xs = h * d1
        yc = g * a1
        ys = h * a1
        zc = _N1[m] * yc
        zs = _N1[m] * ys
        for n in range(m + 1, nmax + 1):
            k1 = _K1[n, m]
            k2r = _K2[n, m] * r2
            a = k1 * ctr * a1 - k2r * a2
            d = k1 * ctr * d1 - (k1 * sstr * a1 + k2r * d2)
            g = gh[0, n, m]
            h = gh[1, n, m]
            xc += g * d
            xs += h * d
            ga = g * a
            ha = h * a
            yc += ga
            ys += ha
            zc += _N1[n] * ga
            zs += _N1[n] * ha
            a2 = a1
            a1 = a
            d2 = d1
            d1 = d
        x += cm * xc + sm * xs
        y += m * (sm * yc - cm * ys)
        z -= st * (cm * zc + sm * zs)
    return x, y, z


@njit(cache=True, fastmath=_FM, nogil=True)
def potential_geocentric_scalar(ct, st, clon, slon, ratio, gh, nmax):
    """Potential V / a (nT) at geocentric colatitude theta, longitude, ratio = a / r."""
    v = 0.0
    rn = ratio
    p1 = 1.0
    p2 = 0.0
    for n in range(1, nmax + 1):
        rn *= ratio  # (a/r)^(n+1)
        p = _K1[n, 0] * ct * p1 - _K2[n, 0] * p2
        v += gh[0, n, 0] * rn * p
        p2 = p1
        p1 = p
    pmm = st
    rm = ratio * ratio
    cm = clon
    sm = slon
    for m in range(1, nmax + 1):
        if m > 1:
            pmm = _S[m] * st * pmm
            rm *= ratio
            c = cm * clon - sm * slon
            sm = sm * clon + cm * slon
            cm = c
        rn = rm
        p1 = pmm
        p2 = 0.0
        vc = gh[0, m, m] * rn * p1
        vs = gh[1, m, m] * rn * p1
        for n in range(m + 1, nmax + 1):
            rn *= ratio
            p = _K1[n, m] * ct * p1 - _K2[n, m] * p2
            vc += gh[0, n, m] * rn * p
            vs += gh[1, n, m] * rn * p
            p2 = p1
            p1 = p
        v += cm * vc + sm * vs
    return v


@njit(cache=True, fastmath=_FM, nogil=True)
def ned_point(lat, lon, alt_m, gh, nmax):
    """Field (nT) in geodetic NED at geodetic lat, lon (rad), height alt_m (m)."""
    ct, st, r, cd, sd = geocentric_from_geodetic_scalar(math.sin(lat), math.cos(lat), alt_m * 1e-3)
    x, y, z = synth_geocentric(ct, st, math.cos(lon), math.sin(lon), REFERENCE_RADIUS_KM / r, gh, nmax)
    return x * cd + z * sd, y, z * cd - x * sd


@njit(cache=True, fastmath=_FM, nogil=True)
def ned_point_into(lat, lon, alt_m, gh, nmax, out):
    """Single-point entry: the geodetic-NED field (nT) into ``out`` (3,).

    The caller allocates ``out``: an array made by numpy costs a fraction of one
    returned by a compiled function (about 0.2 us against 1.7 us here).
    """
    x, y, z = ned_point(lat, lon, alt_m, gh, nmax)
    out[0] = x
    out[1] = y
    out[2] = z


@njit(cache=True, fastmath=_FM, nogil=True)
def _ned_serial(lat, lon, alt_m, gh, nmax, out):
    for i in range(lat.shape[0]):
        x, y, z = ned_point(lat[i], lon[i], alt_m[i], gh, nmax)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


@njit(cache=True, fastmath=_FM, nogil=True, parallel=True)
def _ned_parallel(lat, lon, alt_m, gh, nmax, out):
    for i in prange(lat.shape[0]):
        x, y, z = ned_point(lat[i], lon[i], alt_m[i], gh, nmax)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


#: Below this many points the serial loop wins (thread start-up costs ~10-50 us).
PARALLEL_THRESHOLD = 4096


def ned_batch(lat, lon, alt_m, gh, nmax, out):
    """Fill ``out`` (N, 3) with the geodetic-NED field of N points at one date.

    lat, lon, alt_m: (N,) float64 contiguous; gh (2, 14, 14) coefficients of the
    date (interpolated once), nmax their highest degree.
    """
    if lat.shape[0] >= PARALLEL_THRESHOLD:
        _ned_parallel(lat, lon, alt_m, gh, nmax, out)
    else:
        _ned_serial(lat, lon, alt_m, gh, nmax, out)
    return out


@njit(cache=True, fastmath=_FM, nogil=True)
def fill_coefficients(buf, year, epochs, base, slope, interval_degree, max_degree, rate):
    """Coefficients at ``year`` (or their rate) into ``buf`` (392,); return nmax.

    base, slope (E, 392): the table's ``gh`` and ``slope`` flattened; the same
    formula as :func:`sahrs.igrf.coefficients.coefficients_at`,
    gh = base[e] + (year - epochs[e]) * slope[e].
    """
    last = epochs.shape[0] - 1
    e = int(math.floor((year - epochs[0]) / 5.0))
    e = min(max(e, 0), last)
    if rate:
        for j in range(buf.shape[0]):
            buf[j] = slope[e, j]
    else:
        dt = year - epochs[e]
        for j in range(buf.shape[0]):
            buf[j] = base[e, j] + dt * slope[e, j]
    return min(interval_degree[e], max_degree)


@njit(cache=True, fastmath=_FM, nogil=True)
def _ned_years_range(lat, lon, alt_m, year, epochs, base, slope, interval_degree, max_degree, rate, out, start, stop):
    buf = np.zeros(2 * (_NMAX + 1) * (_NMAX + 1))
    gh = buf.reshape((2, _NMAX + 1, _NMAX + 1))
    current = np.nan
    nmax = 0
    for i in range(start, stop):
        if year[i] != current:  # runs of equal years interpolate once
            nmax = fill_coefficients(buf, year[i], epochs, base, slope, interval_degree, max_degree, rate)
            current = year[i]
        x, y, z = ned_point(lat[i], lon[i], alt_m[i], gh, nmax)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


@njit(cache=True, fastmath=_FM, nogil=True, parallel=True)
def _ned_years_parallel(lat, lon, alt_m, year, epochs, base, slope, interval_degree, max_degree, rate, out):
    n = lat.shape[0]
    chunks = 64
    size = (n + chunks - 1) // chunks
    for c in prange(chunks):
        _ned_years_range(lat, lon, alt_m, year, epochs, base, slope, interval_degree, max_degree, rate, out,
                         min(c * size, n), min((c + 1) * size, n))


def ned_years_batch(lat, lon, alt_m, year, epochs, base, slope, interval_degree, max_degree, rate, out):
    """Fill ``out`` (N, 3) with the field (``rate=False``) or its annual rate
    (``rate=True``) of N points, each at its own decimal year.

    The coefficients are interpolated in the kernel, point by point (once per run of
    equal years; 392 multiply-adds), so memory stays O(N) whatever the number of
    distinct dates. epochs (E,), base and slope (E, 392), interval_degree (E,): the
    parsed table (:class:`sahrs.igrf.coefficients.CoefficientTable`).
    """
    if lat.shape[0] >= PARALLEL_THRESHOLD:
        _ned_years_parallel(lat, lon, alt_m, year, epochs, base, slope, interval_degree, max_degree, rate, out)
    else:
        _ned_years_range(lat, lon, alt_m, year, epochs, base, slope, interval_degree, max_degree, rate, out,
                         0, lat.shape[0])
    return out


@njit(cache=True, fastmath=_FM, nogil=True)
def geocentric_batch(lat_gc, lon, r_km, gh, nmax, out):
    """Fill ``out`` (N, 3) with the field in geocentric North, East, Down (nT), one date."""
    for i in range(lat_gc.shape[0]):
        x, y, z = synth_geocentric(
            math.sin(lat_gc[i]), math.cos(lat_gc[i]), math.cos(lon[i]), math.sin(lon[i]),
            REFERENCE_RADIUS_KM / r_km[i], gh, nmax,
        )
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


@njit(cache=True, fastmath=_FM, nogil=True)
def potential_batch(lat, lon, alt_m, gh, nmax, out):
    """Fill ``out`` (N,) with the potential V (nT m) at geodetic points, one date."""
    for i in range(lat.shape[0]):
        ct, st, r, cd, sd = geocentric_from_geodetic_scalar(math.sin(lat[i]), math.cos(lat[i]), alt_m[i] * 1e-3)
        v = potential_geocentric_scalar(ct, st, math.cos(lon[i]), math.sin(lon[i]), REFERENCE_RADIUS_KM / r, gh, nmax)
        out[i] = v * (REFERENCE_RADIUS_KM * 1e3)


@njit(cache=True, fastmath=_FM, nogil=True)
def geocentric_from_geodetic_batch(lat, alt_m, out):
    """Fill ``out`` (N, 2) with geocentric latitude (rad) and radius (m)."""
    for i in range(lat.shape[0]):
        ct, st, r, cd, sd = geocentric_from_geodetic_scalar(math.sin(lat[i]), math.cos(lat[i]), alt_m[i] * 1e-3)
        out[i, 0] = math.atan2(ct, st)
        out[i, 1] = r * 1e3


@njit(cache=True, fastmath=_FM, nogil=True)
def geodetic_from_geocentric_batch(lat_gc, r_m, out):
    """Fill ``out`` (N, 2) with geodetic latitude (rad) and height (m) (WGS84).

    Closed form of Heikkinen (1982) followed by one Newton step on the exact
    relation, good to well below a micrometre for any point farther than 100 km
    from the Earth's centre.
    """
    a = WGS84_A_KM * 1e3
    b = WGS84_B_KM * 1e3
    e2 = 1.0 - (b * b) / (a * a)
    ep2 = (a * a) / (b * b) - 1.0
    for i in range(lat_gc.shape[0]):
        p = r_m[i] * math.cos(lat_gc[i])
        zz = r_m[i] * math.sin(lat_gc[i])
        if p < 0.0:
            p = 0.0
        f = 54.0 * b * b * zz * zz
        g = p * p + (1.0 - e2) * zz * zz - e2 * (a * a - b * b)
        c = e2 * e2 * f * p * p / (g * g * g)
        s = (1.0 + c + math.sqrt(c * c + 2.0 * c)) ** (1.0 / 3.0)
        k = s + 1.0 + 1.0 / s
        pp = f / (3.0 * k * k * g * g)
        q = math.sqrt(1.0 + 2.0 * e2 * e2 * pp)
        r0 = -(pp * e2 * p) / (1.0 + q) + math.sqrt(
            max(0.5 * a * a * (1.0 + 1.0 / q) - pp * (1.0 - e2) * zz * zz / (q * (1.0 + q)) - 0.5 * pp * p * p, 0.0)
        )
        u = math.sqrt((p - e2 * r0) ** 2 + zz * zz)
        v = math.sqrt((p - e2 * r0) ** 2 + (1.0 - e2) * zz * zz)
        z0 = b * b * zz / (a * v)
        lat = math.atan2(zz + ep2 * z0, p)
        h = u * (1.0 - b * b / (a * v))
        # Newton refinement of (lat, h) on p = (N + h) cos(lat), z = (N (1 - e2) + h) sin(lat).
        for _ in range(2):
            sl = math.sin(lat)
            cl = math.cos(lat)
            nn = a / math.sqrt(1.0 - e2 * sl * sl)
            h = p * cl + zz * sl - a * a / nn  # exact height for this latitude
            lat = math.atan2(zz * (nn + h), p * (nn * (1.0 - e2) + h))
        sl = math.sin(lat)
        cl = math.cos(lat)
        nn = a / math.sqrt(1.0 - e2 * sl * sl)
        out[i, 0] = lat
        out[i, 1] = p * cl + zz * sl - a * a / nn
