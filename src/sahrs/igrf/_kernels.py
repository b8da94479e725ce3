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


#: Points per block of the batch kernels. The block's recursions run with the points
#: innermost, so that each step is a few independent vector operations (AVX2: two of
#: four doubles) instead of one long scalar dependency chain.
_B = 32
# Rows of a block's work vector (row r is w[r * _B : (r + 1) * _B]); constant offsets
# into one array let the compiler keep the rows apart and vectorize across points.
(_CT, _ST, _CD, _SD, _RATIO, _R2, _CTR, _STR, _SSTR, _CST, _CLON, _SLON, _CM, _SM, _AMM, _DMM,
 _X, _Y, _Z, _P1, _P2, _D1, _D2, _XC, _XS, _YC, _YS, _ZC, _ZS) = [r * _B for r in range(29)]
_W_SIZE = 29 * _B


@njit(cache=True, fastmath=_FM, nogil=True)
def _block_geometry(lat, lon, alt_m, start, w):
    """Per-point geometry of the points start .. start + _B - 1 into the rows of w."""
    for j in range(_B):
        i = start + j
        ct, st, r, cd, sd = geocentric_from_geodetic_scalar(math.sin(lat[i]), math.cos(lat[i]), alt_m[i] * 1e-3)
        ratio = REFERENCE_RADIUS_KM / r
        w[_CT + j] = ct
        w[_ST + j] = st
        w[_CD + j] = cd
        w[_SD + j] = sd
        w[_RATIO + j] = ratio
        w[_R2 + j] = ratio * ratio
        w[_CTR + j] = ct * ratio
        w[_STR + j] = st * ratio
        w[_SSTR + j] = st * st * ratio
        w[_CST + j] = ct * st
        w[_CLON + j] = math.cos(lon[i])
        w[_SLON + j] = math.sin(lon[i])


@njit(cache=True, fastmath=_FM, nogil=True)
def _block_zonal(gh, nmax, w):
    """Order m = 0 of :func:`synth_geocentric` for a block: rows X and Z started."""
    for j in range(_B):
        w[_P1 + j] = w[_R2 + j]
        w[_P2 + j] = 0.0
        w[_D1 + j] = 0.0
        w[_D2 + j] = 0.0
        w[_X + j] = 0.0
        w[_Y + j] = 0.0
        w[_Z + j] = 0.0
    for n in range(1, nmax + 1):
        k1 = _K1[n, 0]
        k2 = _K2[n, 0]
        g = gh[0, n, 0]
        gn = _N1[n] * g
        for j in range(_B):
            k2r = k2 * w[_R2 + j]
            p1 = w[_P1 + j]
            d1 = w[_D1 + j]
            p = k1 * w[_CTR + j] * p1 - k2r * w[_P2 + j]
            d = k1 * w[_CTR + j] * d1 - (k1 * w[_STR + j] * p1 + k2r * w[_D2 + j])
            w[_X + j] += g * d
            w[_Z + j] -= gn * p
            w[_P2 + j] = p1
            w[_P1 + j] = p
            w[_D2 + j] = d1
            w[_D1 + j] = d


@njit(cache=True, fastmath=_FM, nogil=True)
def _block_order(gh, nmax, m, w):
    """Order m >= 1 of :func:`synth_geocentric` for a block, added to rows X, Y, Z.

    Rows AMM, DMM, CM, SM hold the sectoral seeds and cos/sin(m lon) of order m.
    """
    g = gh[0, m, m]
    h = gh[1, m, m]
    nm = _N1[m]
    for j in range(_B):
        a1 = w[_AMM + j]
        d1 = w[_DMM + j]
        w[_P1 + j] = a1
        w[_D1 + j] = d1
        w[_P2 + j] = 0.0
        w[_D2 + j] = 0.0
        w[_XC + j] = g * d1
        w[_XS + j] = h * d1
        yc = g * a1
        ys = h * a1
        w[_YC + j] = yc
        w[_YS + j] = ys
        w[_ZC + j] = nm * yc
        w[_ZS + j] = nm * ys
    for n in range(m + 1, nmax + 1):
        k1 = _K1[n, m]
        k2 = _K2[n, m]
        g = gh[0, n, m]
        h = gh[1, n, m]
        nn = _N1[n]
        for j in range(_B):
            k2r = k2 * w[_R2 + j]
            a1 = w[_P1 + j]
            d1 = w[_D1 + j]
            a = k1 * w[_CTR + j] * a1 - k2r * w[_P2 + j]
            d = k1 * w[_CTR + j] * d1 - (k1 * w[_SSTR + j] * a1 + k2r * w[_D2 + j])
            w[_XC + j] += g * d
            w[_XS + j] += h * d
            ga = g * a
            ha = h * a
            w[_YC + j] += ga
            w[_YS + j] += ha
            w[_ZC + j] += nn * ga
            w[_ZS + j] += nn * ha
            w[_P2 + j] = a1
            w[_P1 + j] = a
            w[_D2 + j] = d1
            w[_D1 + j] = d
    for j in range(_B):
        cm = w[_CM + j]
        sm = w[_SM + j]
        w[_X + j] += cm * w[_XC + j] + sm * w[_XS + j]
        w[_Y + j] += m * (sm * w[_YC + j] - cm * w[_YS + j])
        w[_Z + j] -= w[_ST + j] * (cm * w[_ZC + j] + sm * w[_ZS + j])


@njit(cache=True, fastmath=_FM, nogil=True)
def _ned_block(lat, lon, alt_m, gh, nmax, out, start, w):
    """The geodetic-NED field (nT) of the points start .. start + _B - 1 into ``out``.

    The same arithmetic, in the same order, as :func:`ned_point` point by point.
    """
    _block_geometry(lat, lon, alt_m, start, w)
    _block_zonal(gh, nmax, w)
    for j in range(_B):
        amm = w[_R2 + j] * w[_RATIO + j]  # A~_1^1
        w[_AMM + j] = amm
        w[_DMM + j] = amm * w[_CT + j]  # dP~_1^1/dtheta
        w[_CM + j] = w[_CLON + j]
        w[_SM + j] = w[_SLON + j]
    for m in range(1, nmax + 1):
        if m > 1:
            s = _S[m]
            for j in range(_B):
                f = s * w[_RATIO + j]
                st = w[_ST + j]
                amm = w[_AMM + j]
                w[_DMM + j] = f * (st * w[_DMM + j] + w[_CST + j] * amm)
                w[_AMM + j] = f * st * amm
                cm = w[_CM + j]
                sm = w[_SM + j]
                clon = w[_CLON + j]
                slon = w[_SLON + j]
                w[_CM + j] = cm * clon - sm * slon
                w[_SM + j] = sm * clon + cm * slon
        _block_order(gh, nmax, m, w)
    for j in range(_B):
        x = w[_X + j]
        z = w[_Z + j]
        cd = w[_CD + j]
        sd = w[_SD + j]
        out[start + j, 0] = x * cd + z * sd
        out[start + j, 1] = w[_Y + j]
        out[start + j, 2] = z * cd - x * sd


@njit(cache=True, fastmath=_FM, nogil=True)
def _ned_range(lat, lon, alt_m, gh, nmax, out, start, stop):
    """Points start .. stop - 1 at one date into ``out``: full blocks, then point by point."""
    w = np.empty(_W_SIZE)
    i = start
    while i + _B <= stop:
        _ned_block(lat, lon, alt_m, gh, nmax, out, i, w)
        i += _B
    _ned_points(lat, lon, alt_m, gh, nmax, out, i, stop)


@njit(cache=True, fastmath=_FM, nogil=True)
def _ned_points(lat, lon, alt_m, gh, nmax, out, start, stop):
    """Points start .. stop - 1 at one date into ``out``, one by one."""
    for i in range(start, stop):
        x, y, z = ned_point(lat[i], lon[i], alt_m[i], gh, nmax)
        out[i, 0] = x
        out[i, 1] = y
        out[i, 2] = z


#: Chunks of a parallel batch (each a serial range on one thread).
_CHUNKS = 64


@njit(cache=True, fastmath=_FM, nogil=True, parallel=True)
def _ned_parallel(lat, lon, alt_m, gh, nmax, out):
    n = lat.shape[0]
    size = (n + _CHUNKS - 1) // _CHUNKS
    for c in prange(_CHUNKS):
        _ned_range(lat, lon, alt_m, gh, nmax, out, min(c * size, n), min((c + 1) * size, n))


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
        _ned_range(lat, lon, alt_m, gh, nmax, out, 0, lat.shape[0])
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
def _ned_years_range(lat, lon, alt_m, year, table, max_degree, rate, out, start, stop):
    """Points start .. stop - 1, each at its own year, block by block into ``out``.

    table: (epochs, base, slope, interval_degree) of :func:`ned_years_batch`. A run
    of equal years interpolates once; a run of at least _B points goes by blocks, a
    shorter one (years that change from point to point) point by point.
    """
    epochs, base, slope, interval_degree = table
    buf = np.zeros(2 * (_NMAX + 1) * (_NMAX + 1))
    gh = buf.reshape((2, _NMAX + 1, _NMAX + 1))
    w = np.empty(_W_SIZE)
    current = np.nan
    nmax = 0
    i = start
    while i < stop:
        if year[i] != current:
            nmax = fill_coefficients(buf, year[i], epochs, base, slope, interval_degree, max_degree, rate)
            current = year[i]
        end = i + 1
        while end < stop and year[end] == current:
            end += 1
        while i + _B <= end:
            _ned_block(lat, lon, alt_m, gh, nmax, out, i, w)
            i += _B
        _ned_points(lat, lon, alt_m, gh, nmax, out, i, end)
        i = end


@njit(cache=True, fastmath=_FM, nogil=True, parallel=True)
def _ned_years_parallel(lat, lon, alt_m, year, table, max_degree, rate, out):
    n = lat.shape[0]
    size = (n + _CHUNKS - 1) // _CHUNKS
    for c in prange(_CHUNKS):
        _ned_years_range(lat, lon, alt_m, year, table, max_degree, rate, out,
                         min(c * size, n), min((c + 1) * size, n))


def ned_years_batch(lat, lon, alt_m, year, table, max_degree, rate, out):
    """Fill ``out`` (N, 3) with the field (``rate=False``) or its annual rate
    (``rate=True``) of N points, each at its own decimal year.

    The coefficients are interpolated in the kernel, point by point (once per run of
    equal years; 392 multiply-adds), so memory stays O(N) whatever the number of
    distinct dates. table: the tuple (epochs (E,), base (E, 392), slope (E, 392),
    interval_degree (E,)) of the parsed table
    (:class:`sahrs.igrf.coefficients.CoefficientTable`).
    """
    if lat.shape[0] >= PARALLEL_THRESHOLD:
        _ned_years_parallel(lat, lon, alt_m, year, table, max_degree, rate, out)
    else:
        _ned_years_range(lat, lon, alt_m, year, table, max_degree, rate, out, 0, lat.shape[0])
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
